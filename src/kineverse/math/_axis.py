"""Transforms of one-DoF motions about or along numeric axes, many built at once.

``T = O · M(θ)`` with a numeric origin ``O`` and a numeric unit axis ``a``:

* rotation by θ about ``a`` (Rodrigues): ``M = aaᵀ + (I − aaᵀ)·cos θ + [a]×·sin θ``;
* translation by θ along ``a``: ``M = I + [[0, a], [0, 0]]·θ``.

The numeric factors ``K0 = O·M0``, ``K1 = O·M1``, ``K2 = O·M2`` are multiplied out with
numpy first, so ``T = (K0 + K1·cos θ) + K2·sin θ`` (rotation) or ``K0 + K1·θ``
(translation): one CasADi node per symbolic entry and term. For n transforms (a URDF's
joints) the factors are converted, multiplied and split in a constant number of CasADi
calls, since each call through CasADi's Python interface costs 10–40 µs whatever its size.
One transform or many give the same expression graph.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from ..errors import ShapeError
from ._expr import Expr, Nodes, _make, _unwrap

__all__ = ["axis_factors", "axis_transforms"]

ROTATION, TRANSLATION = "rotation", "translation"
_MOTIONS: dict[tuple[str, float, float, float], np.ndarray] = {}


def _motion(kind: str, axis: Sequence[float]) -> np.ndarray:
    """``[M0 M1 M2]`` (rotation) or ``[M0 M1]`` (translation) side by side; cached per
    axis (URDFs use few distinct axes)."""
    key = (kind, float(axis[0]), float(axis[1]), float(axis[2]))
    found = _MOTIONS.get(key)
    if found is None:
        a = np.array(key[1:])
        if kind == TRANSLATION:
            found = np.zeros((4, 8))
            found[:, :4] = np.eye(4)
            found[:3, 7] = a
        else:
            found = np.zeros((4, 12))
            found[:3, :3] = np.outer(a, a)
            found[3, 3] = 1.0
            found[:3, 4:7] = np.eye(3) - np.outer(a, a)
            found[:3, 8:11] = [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]]
        if len(_MOTIONS) < 4096:
            _MOTIONS[key] = found
    return found


def axis_factors(kind: str, origin: Any, axis: Sequence[float]) -> np.ndarray:
    """``[K0 K1 K2]`` of a rotation, ``[K0 K1]`` of a translation, side by side (4×12 or
    4×8; see the module) for a numeric 4×4 ``origin`` and unit ``axis``."""
    o = np.asarray(origin, dtype=float)
    if o.shape != (4, 4):
        raise ShapeError(f"an origin must be a 4x4 matrix, got shape {o.shape}")
    return o @ _motion(kind, axis)


def axis_transforms(kind: str, factors: Sequence[np.ndarray], angles: Sequence[Any]) -> list[Expr]:
    """The transforms ``T_i = O_i · M(θ_i)`` from :func:`axis_factors` ``factors[i]`` and
    the scalar expressions ``angles[i]`` (symbols, or ``m·q + o`` of a mimic joint)."""
    n = len(angles)
    if n != len(factors):
        raise ShapeError(f"{len(factors)} factor sets for {n} angles")
    if n == 0:
        return []
    sxs: list[ca.SX] = []
    nodes: list[Nodes | None] = []
    for angle in angles:
        sx, table = _unwrap(angle)
        sxs.append(sx if isinstance(sx, ca.SX) else ca.SX(sx))
        nodes.append(table)
    theta = sxs[0] if n == 1 else ca.vertcat(*sxs)
    if kind == TRANSLATION:
        terms = [theta]
    else:
        terms = [ca.SX.unary(ca.OP_COS, theta), ca.SX.unary(ca.OP_SIN, theta)]
    k = len(terms) + 1
    # per factor K_t the (4, 4n) matrix [K_t of joint 0, K_t of joint 1, ...] in CasADi's
    # column-major order (entry = 16·joint + 4·column + row)
    flat = np.asarray(factors, dtype=float).reshape(n, 4, k, 4).transpose(2, 0, 3, 1)
    flat = flat.reshape(k, 16 * n)
    total = ca.SX(ca.DM(ca.Sparsity.dense(4, 4 * n), flat[0]))
    for term, values in zip(terms, flat[1:], strict=True):
        moving = np.flatnonzero(values)  # only the entries that move: (K0 + K1·cos) + K2·sin
        if len(moving):
            where = moving.tolist()
            spread = term[(moving // 16).tolist(), 0]  # θ of each moving entry's joint
            product = ca.SX.binary(ca.OP_MUL, ca.SX(ca.DM(values[moving])), spread)
            total.nz[where] = ca.SX.binary(ca.OP_ADD, total.nz[where], product)
    parts = [total] if n == 1 else ca.horzsplit(total, 4)
    return [_make(sx, table) for sx, table in zip(parts, nodes, strict=True)]
