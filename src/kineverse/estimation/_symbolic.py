"""The families' residuals and Jacobians as Kineverse expressions, compiled once per family.

A family predicts the relative pose T(q) = (R, t) of an observation from its parameters
and the observation's joint value(s) q. The residual is r = (t_obs − t, vee(Rᵀ R_obs)),
6 numbers. Parameters are optimised as small steps δ around the current estimate (the axis
tilts by δ₁e₁ + δ₂e₂ in its normal plane, the rest pose rotates by I + [δ_w]×): the
compiled function returns r and ∂r/∂(δ, q) at δ = 0 for a batch of observations, so one
function serves every iteration. The current estimate enters as numeric inputs (axis, its
basis e₁ e₂, origin, pitch, rest rotation and translation).
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np

from .. import math as km
from ._se3 import basis, reference

__all__ = ["CONSTANTS", "DOFS", "PARAMS", "residual_function"]

PARAMS = {"prismatic": 8, "revolute": 10, "screw": 11, "planar": 5}
"""The number of parameters (steps δ) each family is refined over."""
DOFS = {"prismatic": 1, "revolute": 1, "screw": 1, "planar": 3}
"""Joint values per observation."""
CONSTANTS = 25
"""axis (3), e₁ (3), e₂ (3), origin (3), pitch (1), rest rotation (9, row-major), rest
translation (3): the current estimate, the same layout for every family."""
_OBS = 12  # the observed rotation (9, row-major) and translation (3)


def _symbols(prefix: str, n: int) -> list[km.Symbol]:
    return [km.Position(f"estimation/{prefix}{i}") for i in range(n)]


def _vec(items: list[Any]) -> Any:
    return km.vector(items)


def _skew(w: Any) -> Any:
    return km.matrix([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def _unit(v: Any) -> Any:
    return v / km.sqrt(km.dot(v, v))


def _rotation(axis: Any, angle: Any) -> Any:
    return km.axis_angle(axis, angle)[0:3, 0:3]


def _model(family: str, d: list[Any], q: list[Any], c: list[Any]) -> tuple[Any, Any]:
    """The predicted (R, t) of ``family`` at steps ``d`` and joint values ``q``."""
    axis0, e1, e2 = _vec(c[0:3]), _vec(c[3:6]), _vec(c[6:9])
    origin0, pitch0 = _vec(c[9:12]), c[12]
    rot0 = km.matrix([c[13:16], c[16:19], c[19:22]])
    trans0 = _vec(c[22:25])
    axis = _unit(axis0 + d[0] * e1 + d[1] * e2)
    if family == "planar":  # q = (x, y, θ); δ = (tilt 2, height along the normal, rotation 2)
        # the plane's axes as PlanarJoint.plane_axes makes them, from a fixed reference
        # vector (passed in the origin's place), so x and y keep their meaning across steps
        u = _unit(origin0 - km.dot(origin0, axis) * axis)
        v = km.cross(axis, u)
        tilt = _skew(d[3] * e1 + d[4] * e2)
        rot = _rotation(axis, q[2]) @ (tilt + np.eye(3)) @ rot0
        return rot, trans0 + d[2] * axis0 + q[0] * u + q[1] * v
    k = 2 if family == "prismatic" else 4
    trans = trans0 + _vec(d[k : k + 3])
    rot = rot0 @ (_skew(d[k + 3 : k + 6]) + np.eye(3))
    if family == "prismatic":
        return rot, trans + q[0] * axis
    origin = origin0 + d[2] * e1 + d[3] * e2
    turn = _rotation(axis, q[0])
    t = turn @ (trans - origin) + origin
    if family == "screw":
        t = t + (pitch0 + d[10]) * q[0] * axis
    return turn @ rot, t


@cache
def residual_function(family: str) -> km.CompiledFunction:
    """The compiled residual of ``family``: a batch row is (δ = 0 (k), q (d), constants
    (:data:`CONSTANTS`), observation (12)); the outputs are ``r`` (6) and ``J`` (6 × (k + d))
    = ∂r/∂(δ, q). Compiled to C once per process (cached on disk by content)."""
    k, n_q = PARAMS[family], DOFS[family]
    d, q = _symbols(f"{family}/d", k), _symbols(f"{family}/q", n_q)
    c, o = _symbols("c", CONSTANTS), _symbols("o", _OBS)
    rot, t = _model(family, list(d), list(q), list(c))
    rot_obs = km.matrix([o[0:3], o[3:6], o[6:9]])
    dp = _vec(o[9:12]) - t
    e = rot.T @ rot_obs
    dr = 0.5 * _vec([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
    r = km.vstack([dp, dr])
    jac = km.jacobian(r, [s.derivative() for s in (*d, *q)])
    return km.compile({"r": r, "J": jac}, [*d, *q, *c, *o], backend="c", name=f"kv_{family}")


def constants(
    family: str, axis: np.ndarray, origin: np.ndarray | None, pitch: float, offset: np.ndarray
) -> np.ndarray:
    """The constant inputs for the current estimate (see :data:`CONSTANTS`)."""
    e1, e2 = basis(axis)
    if family == "planar":
        o = reference(axis) if origin is None else origin  # the plane's reference vector
    else:
        o = np.zeros(3) if origin is None else origin
    return np.concatenate([axis, e1, e2, o, [pitch], offset[:3, :3].reshape(-1), offset[:3, 3]])


def observation_rows(obs: np.ndarray) -> np.ndarray:
    """(n, 12): each observed pose's rotation (row-major) and translation."""
    return np.concatenate([obs[:, :3, :3].reshape(len(obs), 9), obs[:, :3, 3]], axis=1)
