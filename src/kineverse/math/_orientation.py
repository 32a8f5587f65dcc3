"""The rotation part of a transform in other parametrisations: axis and angle, unit
quaternion, roll-pitch-yaw. Like everything in :mod:`._spatial`, each works on numbers
and on expressions alike, and is well defined (value and gradient) across its branches."""

from __future__ import annotations

from typing import Any

from ._functions import atan2, greater_equal, if_else, less, maximum, sqrt, vector
from ._spatial import _TINY

__all__ = ["axis_angle_from_matrix", "quaternion_from_matrix", "rpy_from_matrix"]


def _rotation_rows(T: Any) -> list[list[Any]]:
    """The 3×3 rotation part of T as rows of elements."""
    return [[T[i, j] for j in range(3)] for i in range(3)]


def axis_angle_from_matrix(T: Any) -> tuple[Any, Any]:
    """(axis, angle) of the rotation part of T, angle in [0, π], axis a unit 3-vector.

    Well defined everywhere: near the identity the axis comes from the skew part (and is
    (0, 0, 1) at the identity itself), near π from the symmetric part, so neither branch
    divides by a vanishing sin θ.
    """
    r = _rotation_rows(T)
    c = (r[0][0] + r[1][1] + r[2][2] - 1) / 2
    v = [r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]]  # 2 sin θ · axis
    v_norm = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    angle = atan2(v_norm / 2, c)
    # skew branch (θ ≤ π/2): axis = v / ‖v‖, (0, 0, 1) at the identity
    tiny = less(v_norm, _TINY)
    safe = maximum(v_norm, _TINY)
    skew = [
        if_else(tiny, 0.0, v[0] / safe),
        if_else(tiny, 0.0, v[1] / safe),
        if_else(tiny, 1.0, v[2] / safe),
    ]
    # symmetric branch (θ > π/2): aaᵀ = (S − cI)/(1 − c), take the largest diagonal column
    k = maximum(1 - c, _TINY)
    m = [[((r[i][j] + r[j][i]) / 2 - (c if i == j else 0)) / k for j in range(3)] for i in range(3)]
    cols = [[m[i][j] / sqrt(maximum(m[j][j], _TINY)) for i in range(3)] for j in range(3)]
    first = greater_equal(m[0][0], m[1][1]) * greater_equal(m[0][0], m[2][2])
    second = greater_equal(m[1][1], m[2][2])
    sym = [if_else(first, cols[0][i], if_else(second, cols[1][i], cols[2][i])) for i in range(3)]
    flip = if_else(less(sym[0] * v[0] + sym[1] * v[1] + sym[2] * v[2], 0), -1.0, 1.0)
    use_skew = greater_equal(c, 0)
    axis = vector([if_else(use_skew, skew[i], flip * sym[i]) for i in range(3)])
    return axis, angle


def quaternion_from_matrix(T: Any) -> Any:
    """The unit quaternion (x, y, z, w) of the rotation part of T, with w ≥ 0.

    Shepperd's method: the branch of the largest of (trace, R00, R11, R22) keeps every
    square root away from zero.
    """
    r = _rotation_rows(T)
    tr = r[0][0] + r[1][1] + r[2][2]

    def branch(d: Any) -> tuple[Any, Any]:
        s = sqrt(maximum(d, _TINY)) * 2  # s = 4·q_k; the max guards the branches not taken
        return s, 1 / s

    s_w, i_w = branch(1 + tr)
    q_w = [(r[2][1] - r[1][2]) * i_w, (r[0][2] - r[2][0]) * i_w, (r[1][0] - r[0][1]) * i_w, s_w / 4]
    s_x, i_x = branch(1 + r[0][0] - r[1][1] - r[2][2])
    q_x = [s_x / 4, (r[0][1] + r[1][0]) * i_x, (r[0][2] + r[2][0]) * i_x, (r[2][1] - r[1][2]) * i_x]
    s_y, i_y = branch(1 - r[0][0] + r[1][1] - r[2][2])
    q_y = [(r[0][1] + r[1][0]) * i_y, s_y / 4, (r[1][2] + r[2][1]) * i_y, (r[0][2] - r[2][0]) * i_y]
    s_z, i_z = branch(1 - r[0][0] - r[1][1] + r[2][2])
    q_z = [(r[0][2] + r[2][0]) * i_z, (r[1][2] + r[2][1]) * i_z, s_z / 4, (r[1][0] - r[0][1]) * i_z]
    d = [tr, r[0][0], r[1][1], r[2][2]]
    use_w = greater_equal(d[0], d[1]) * greater_equal(d[0], d[2]) * greater_equal(d[0], d[3])
    use_x = greater_equal(d[1], d[2]) * greater_equal(d[1], d[3])
    use_y = greater_equal(d[2], d[3])
    q = [
        if_else(use_w, q_w[i], if_else(use_x, q_x[i], if_else(use_y, q_y[i], q_z[i])))
        for i in range(4)
    ]
    flip = if_else(less(q[3], 0), -1.0, 1.0)
    return vector([qi * flip for qi in q])


def rpy_from_matrix(T: Any) -> Any:
    """(roll, pitch, yaw) with T's rotation = Rz(yaw)·Ry(pitch)·Rx(roll), pitch in [−π/2, π/2].

    At gimbal lock (|pitch| = π/2) yaw is 0 and roll carries the whole rotation about z.
    """
    r = _rotation_rows(T)
    cp = sqrt(r[0][0] * r[0][0] + r[1][0] * r[1][0])
    pitch = atan2(-r[2][0], cp)
    lock = less(cp, 1e-9)
    yaw = if_else(lock, 0.0, atan2(r[1][0], r[0][0]))
    roll = if_else(lock, atan2(-r[1][2], r[1][1]), atan2(r[2][1], r[2][2]))
    return vector([roll, pitch, yaw])
