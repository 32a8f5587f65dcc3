"""Spatial types: 4×4 homogeneous transforms, points and vectors.

Conventions (docs/conventions.md): ``T_parent_child`` maps child coordinates to parent
coordinates, ``p_parent = T_parent_child @ p_child``; points have w = 1, vectors w = 0;
quaternions are ordered (x, y, z, w); RPY is the URDF convention Rz(yaw)·Ry(pitch)·Rx(roll);
angles in radians, lengths in metres.

Every function works on numbers (returning numpy arrays: 4×4 matrices, 1-D vectors) and on
expressions (returning Exprs: 4×4 matrices, (n, 1) columns) alike.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ._expr import as_expr, is_symbolic
from ._functions import (
    cos,
    if_else,
    less,
    matrix,
    maximum,
    sin,
    sqrt,
    vector,
)

__all__ = [
    "axis_angle",
    "cross",
    "dot",
    "inverse",
    "norm",
    "point3",
    "position_of",
    "quaternion",
    "rotation_of",
    "rotation_vector",
    "rotation_x",
    "rotation_y",
    "rotation_z",
    "rpy",
    "translation",
    "translation_of",
    "vector3",
    "x_axis",
    "y_axis",
    "z_axis",
]

_TINY = 1e-12


def translation(x: Any = 0.0, y: Any = 0.0, z: Any = 0.0) -> Any:
    """T(x, y, z): a pure translation."""
    if type(x) is float and type(y) is float and type(z) is float:  # URDF origins
        return np.array([[1.0, 0.0, 0.0, x], [0.0, 1.0, 0.0, y], [0.0, 0.0, 1.0, z], _W])
    return matrix([[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]])


_W = [0.0, 0.0, 0.0, 1.0]


def rotation_x(angle: Any) -> Any:
    """Rotation about the x axis by ``angle``."""
    c, s = cos(angle), sin(angle)
    return matrix([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def rotation_y(angle: Any) -> Any:
    """Rotation about the y axis by ``angle``."""
    c, s = cos(angle), sin(angle)
    return matrix([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1]])


def rotation_z(angle: Any) -> Any:
    """Rotation about the z axis by ``angle``."""
    c, s = cos(angle), sin(angle)
    return matrix([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


def axis_angle(axis: Sequence[Any] | Any, angle: Any) -> Any:
    """Rotation by ``angle`` about ``axis`` (Rodrigues): R = cI + s[a]× + (1 − c)aaᵀ.

    A numeric axis is normalised; a symbolic axis must already be a unit vector.
    """
    if not is_symbolic(axis):
        axis = np.asarray(axis, dtype=float).reshape(-1)[:3]
        length = float(np.linalg.norm(axis))
        if length < _TINY:
            raise ValueError(f"rotation axis {axis.tolist()} has zero length")
        axis = axis / length
        if is_symbolic(angle):  # R = aaᵀ + (I − aaᵀ)·c + [a]×·s in three matrix operations
            return _numeric_axis_rotation(axis, angle)
    x, y, z = axis[0], axis[1], axis[2]
    c, s = cos(angle), sin(angle)
    t = 1 - c
    return matrix(
        [
            [c + x * x * t, x * y * t - z * s, x * z * t + y * s, 0],
            [y * x * t + z * s, c + y * y * t, y * z * t - x * s, 0],
            [z * x * t - y * s, z * y * t + x * s, c + z * z * t, 0],
            [0, 0, 0, 1],
        ]
    )


_AXIS_MATRICES: dict[tuple[float, ...], tuple[Any, Any, Any]] = {}


def _numeric_axis_rotation(a: np.ndarray, angle: Any) -> Any:
    """Rodrigues' formula for a numeric unit axis and a symbolic angle: a handful of
    CasADi calls instead of one per element (URDF loading builds one per joint); the three
    constant matrices are made once per axis."""
    key = tuple(float(v) for v in a)
    found = _AXIS_MATRICES.get(key)
    if found is None:
        outer = np.zeros((4, 4))
        outer[:3, :3] = np.outer(a, a)
        outer[3, 3] = 1.0
        rest = np.zeros((4, 4))
        rest[:3, :3] = np.eye(3) - np.outer(a, a)
        skew = np.zeros((4, 4))
        skew[:3, :3] = [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]]
        found = (as_expr(outer), as_expr(rest), as_expr(skew))
        if len(_AXIS_MATRICES) < 4096:  # URDFs use few distinct axes
            _AXIS_MATRICES[key] = found
    outer_e, rest_e, skew_e = found
    return outer_e + rest_e * cos(angle) + skew_e * sin(angle)


def rotation_vector(rx: Any, ry: Any, rz: Any) -> Any:
    """Rotation by the rotation vector r = θ·axis (the exponential map of so(3)).

    R = I + (sin θ/θ)[r]× + ((1 − cos θ)/θ²)[r]×², with Taylor coefficients below
    θ = 1e-4, so value and gradient are well defined at r = 0 too.
    """
    s = rx * rx + ry * ry + rz * rz
    theta = sqrt(maximum(s, 1e-8))
    small = less(s, 1e-8)
    a = if_else(small, 1 - s / 6, sin(theta) / theta)
    b = if_else(small, 0.5 - s / 24, (1 - cos(theta)) / (theta * theta))
    return matrix(
        [
            [1 - b * (ry * ry + rz * rz), b * rx * ry - a * rz, b * rx * rz + a * ry, 0],
            [b * rx * ry + a * rz, 1 - b * (rx * rx + rz * rz), b * ry * rz - a * rx, 0],
            [b * rx * rz - a * ry, b * ry * rz + a * rx, 1 - b * (rx * rx + ry * ry), 0],
            [0, 0, 0, 1],
        ]
    )


def rpy(roll: Any, pitch: Any, yaw: Any) -> Any:
    """Rotation from roll, pitch, yaw in the URDF convention Rz(yaw)·Ry(pitch)·Rx(roll)."""
    if type(roll) is float and type(pitch) is float and type(yaw) is float:  # URDF origins
        return _numeric_rpy(roll, pitch, yaw)
    return rotation_z(yaw) @ rotation_y(pitch) @ rotation_x(roll)


def _numeric_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rz(yaw)·Ry(pitch)·Rx(roll) multiplied out (one array instead of three and two
    products: URDF loading makes one per origin)."""
    if roll == 0.0 and pitch == 0.0 and yaw == 0.0:
        return np.eye(4)
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr, 0.0],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr, 0.0],
            [-sp, cp * sr, cp * cr, 0.0],
            _W,
        ]
    )


def quaternion(x: Any, y: Any, z: Any, w: Any) -> Any:
    """Rotation from a quaternion (x, y, z, w); a non-unit quaternion is normalised."""
    s = 2 / (x * x + y * y + z * z + w * w)
    return matrix(
        [
            [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w), 0],
            [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w), 0],
            [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y), 0],
            [0, 0, 0, 1],
        ]
    )


def point3(x: Any, y: Any, z: Any) -> Any:
    """A point (x, y, z, 1)."""
    return vector([x, y, z, 1])


def vector3(x: Any, y: Any, z: Any) -> Any:
    """A free vector (x, y, z, 0)."""
    return vector([x, y, z, 0])


def _el(m: Any, i: int, j: int) -> Any:
    return m[i, j]


def inverse(T: Any) -> Any:
    """The inverse of a rigid transform: [Rᵀ, −Rᵀp]."""
    r = [[_el(T, i, j) for j in range(3)] for i in range(3)]
    p = [_el(T, i, 3) for i in range(3)]
    rows = [
        [r[0][i], r[1][i], r[2][i], -(r[0][i] * p[0] + r[1][i] * p[1] + r[2][i] * p[2])]
        for i in range(3)
    ]
    return matrix([*rows, [0, 0, 0, 1]])


def position_of(T: Any) -> Any:
    """The origin of the child frame as a point (x, y, z, 1)."""
    return point3(_el(T, 0, 3), _el(T, 1, 3), _el(T, 2, 3))


def translation_of(T: Any) -> Any:
    """The translation part of T as a 4×4 transform."""
    return translation(_el(T, 0, 3), _el(T, 1, 3), _el(T, 2, 3))


def rotation_of(T: Any) -> Any:
    """The rotation part of T as a 4×4 transform."""
    r = [[_el(T, i, j) for j in range(3)] for i in range(3)]
    return matrix([[*row, 0] for row in r] + [[0, 0, 0, 1]])


def x_axis(T: Any) -> Any:
    """The child's x axis in the parent frame, as a vector (w = 0)."""
    return vector3(_el(T, 0, 0), _el(T, 1, 0), _el(T, 2, 0))


def y_axis(T: Any) -> Any:
    """The child's y axis in the parent frame, as a vector (w = 0)."""
    return vector3(_el(T, 0, 1), _el(T, 1, 1), _el(T, 2, 1))


def z_axis(T: Any) -> Any:
    """The child's z axis in the parent frame, as a vector (w = 0)."""
    return vector3(_el(T, 0, 2), _el(T, 1, 2), _el(T, 2, 2))


def _items(v: Any) -> list[Any]:
    if is_symbolic(v):
        return [v[i] for i in range(v.shape[0] * v.shape[1])]
    return list(np.asarray(v, dtype=float).reshape(-1))


def dot(a: Any, b: Any) -> Any:
    """Σ a_i b_i over all components."""
    xs, ys = _items(a), _items(b)
    if len(xs) != len(ys):
        raise ValueError(f"dot of vectors of length {len(xs)} and {len(ys)}")
    total = xs[0] * ys[0]
    for x, y in zip(xs[1:], ys[1:], strict=True):
        total = total + x * y
    return total


def norm(v: Any) -> Any:
    """The Euclidean norm ‖v‖ (a vector's w = 0 does not contribute)."""
    return sqrt(dot(v, v))


def cross(a: Any, b: Any) -> Any:
    """a × b of the first three components; 4-vectors give a vector (w = 0)."""
    x, y = _items(a), _items(b)
    c = [x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]]
    return vector3(*c) if len(x) == 4 else vector(c)
