"""Robust least squares over a family's parameters and every observation's joint values.

Levenberg–Marquardt on the compiled residuals and Jacobians of :mod:`._symbolic`. Each
observation's residual depends on the k family parameters and on its own d joint values,
so the normal equations are an arrow matrix: the joint values are eliminated per
observation (Schur complement, d × d blocks) and only a k × k system is solved. The loss
is Cauchy on each observation's squared normalised error s: ρ(s) = c² log(1 + s/c²),
minimised by reweighting (w = ρ′(s)).

The covariance of the parameters is the Gauss–Newton one on the inliers, with the joint
values eliminated the same way, scaled by the inliers' residual variance
σ̂² = Σ s / (6 n − k − d n) (1 when the stated noise is right).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ._consensus import TRUNCATION
from ._noise import whitening
from ._se3 import basis, reference, rotvec_matrix
from ._symbolic import DOFS, PARAMS, constants, observation_rows, residual_function

__all__ = ["Refined", "covariance", "refine", "solve"]

_C2 = 16.0  # Cauchy scale c² of an observation's squared normalised error (6 dof: mean 6)


@dataclass(frozen=True)
class Refined:
    """A refined estimate: the family's parameters, joint values ``q`` (n, d), squared
    normalised errors ``s`` (n,), parameter covariance ``cov`` (k × k, in the steps'
    coordinates) and the inliers' residual variance ``scale`` (σ̂²)."""

    axis: np.ndarray
    origin: np.ndarray | None
    pitch: float
    offset: np.ndarray
    q: np.ndarray
    s: np.ndarray
    cov: np.ndarray
    scale: float

    def std(self, family: str) -> dict[str, float]:
        """1σ of ``axis_deg`` (the axis' or plane normal's direction), ``origin_m`` (the
        axis line's position, revolute and screw) and ``pitch`` (screw)."""
        var = np.maximum(np.diag(self.cov), 0.0)
        std = {"axis_deg": float(np.degrees(np.sqrt(var[0] + var[1])))}
        if family in ("revolute", "screw"):
            std["origin_m"] = float(np.sqrt(var[2] + var[3]))
        if family == "screw":
            std["pitch"] = float(np.sqrt(var[10]))
        return std


class _Problem:
    """One family's residuals on one set of observations."""

    def __init__(self, family: str, obs: np.ndarray, noise) -> None:
        self.family, self.n = family, len(obs)
        self.k, self.d = PARAMS[family], DOFS[family]
        self.fn = residual_function(family)
        self.x = np.zeros((self.n, self.k + self.d + 25 + 12))
        self.x[:, self.k + self.d + 25 :] = observation_rows(obs)
        self.whiten = whitening(obs, noise)

    def evaluate(self, state: tuple, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k, d = self.k, self.d
        self.x[:, k : k + d] = q
        self.x[:, k + d : k + d + 25] = constants(self.family, *state)
        out = self.fn.batch(self.x)
        return self.whiten(out["r"], out["J"])

    def step(self, state: tuple, dx: np.ndarray) -> tuple:
        axis, origin, pitch, offset = state
        e1, e2 = basis(axis)
        new_axis = axis + dx[0] * e1 + dx[1] * e2
        new_axis = new_axis / np.linalg.norm(new_axis)
        offset = offset.copy()
        if self.family == "planar":
            offset[:3, 3] += dx[2] * axis
            offset[:3, :3] = rotvec_matrix(dx[3] * e1 + dx[4] * e2) @ offset[:3, :3]
            return new_axis, origin, pitch, offset
        k = 2 if self.family == "prismatic" else 4
        if k == 4:
            origin = origin + dx[2] * e1 + dx[3] * e2
        if self.family == "screw":
            pitch = pitch + float(dx[10])
        offset[:3, 3] += dx[k : k + 3]
        offset[:3, :3] = offset[:3, :3] @ rotvec_matrix(dx[k + 3 : k + 6])
        return new_axis, origin, pitch, offset


def _blocks(r: np.ndarray, jac: np.ndarray, w: np.ndarray, k: int):
    """The normal equations' blocks: A = Σ w JxᵀJx, per observation B = w JxᵀJq and
    C = w JqᵀJq, gradients gx = Σ w Jxᵀr and gq = w Jqᵀr. (Stacked small products,
    not one BLAS call: a multi-threaded BLAS on a loaded machine spends 20× longer.)"""
    jx, jq = jac[:, :, :k], jac[:, :, k:]
    wjx = jx * w[:, None, None]
    wjq = jq * w[:, None, None]
    a = (wjx.transpose(0, 2, 1) @ jx).sum(axis=0)
    return (
        a,
        np.einsum("nik,nil->nkl", wjx, jq),
        np.einsum("nik,nil->nkl", wjq, jq),
        np.einsum("nik,ni->k", wjx, r),
        np.einsum("nik,ni->nk", wjq, r),
    )


def _reduce(b: np.ndarray, c_inv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """B C⁻¹ per observation and Σ B C⁻¹ Bᵀ."""
    bc = np.einsum("nkd,nde->nke", b, c_inv)
    return bc, (bc @ b.transpose(0, 2, 1)).sum(axis=0)


def _cauchy(s: np.ndarray) -> float:
    return float(_C2 * np.log1p(s / _C2).sum())


def solve(prob: Any, state: Any, q: np.ndarray, iterations: int = 25) -> tuple:
    """Levenberg–Marquardt with the joint values eliminated per observation: ``prob``
    has ``k``, ``d``, ``n``, ``evaluate(state, q) → (r, J)`` (normalised residuals
    (n, 6) and their Jacobian (n, 6, k + d)) and ``step(state, dx)``. Returns the final
    state, q (n, d), r, J and the squared errors s (n,)."""
    k, d = prob.k, prob.d
    q = np.asarray(q, dtype=float).reshape(prob.n, d).copy()
    r, jac = prob.evaluate(state, q)
    s = np.einsum("ni,ni->n", r, r)
    cost, lam = _cauchy(s), 1e-3
    eye_k, eye_d = np.eye(k), np.eye(d)
    for _ in range(iterations):
        a, b, c, gx, gq = _blocks(r, jac, 1.0 / (1.0 + s / _C2), k)
        c_inv = np.linalg.inv(c + lam * (c * eye_d) + 1e-9 * eye_d)
        bc, reduced = _reduce(b, c_inv)
        schur = a + lam * np.diag(np.diag(a)) + 1e-9 * eye_k - reduced
        dx = np.linalg.solve(schur, -(gx - np.einsum("nkd,nd->k", bc, gq)))
        dq = -np.einsum("nde,ne->nd", c_inv, gq + np.einsum("nkd,k->nd", b, dx))
        trial = prob.step(state, dx)
        q_trial = prob.clip(q + dq) if hasattr(prob, "clip") else q + dq
        r_t, jac_t = prob.evaluate(trial, q_trial)
        s_t = np.einsum("ni,ni->n", r_t, r_t)
        cost_t = _cauchy(s_t)
        if cost_t < cost:
            done = cost - cost_t < 1e-2 + 3e-5 * cost  # in χ²: steps well below 1σ
            state, q, r, jac, s, cost = trial, q_trial, r_t, jac_t, s_t, cost_t
            lam = max(lam / 3, 1e-9)
            if done:
                break
        else:
            lam *= 5
            if lam > 1e8:
                break
    return state, q, r, jac, s


def refine(
    family: str,
    obs: np.ndarray,
    noise,
    axis: np.ndarray,
    origin: np.ndarray | None,
    pitch: float,
    offset: np.ndarray,
    q: np.ndarray,
    iterations: int = 15,
) -> Refined:
    """Refine a sample-consensus start (``axis``, ``origin``, ``pitch``, ``offset`` = the
    pose at q = 0, joint values ``q``) of ``family`` on the (n, 4, 4) relative poses
    ``obs`` by robust Levenberg–Marquardt."""
    prob = _Problem(family, obs, noise)
    k, d = prob.k, prob.d
    ref = reference(axis)
    if family == "planar":
        origin = ref  # the plane axes' reference vector, fixed for the run
    elif origin is not None:
        origin = origin - (origin @ axis) * axis
    state, q, r, jac, s = solve(prob, (axis, origin, float(pitch), offset), q, iterations)
    cov, scale = covariance(r, jac, s, k, d)
    axis, origin, pitch, offset = state
    if family == "planar":
        q = _planar_values(axis, ref, q)
        origin = None
    return Refined(axis, origin, pitch, offset, q if d > 1 else q[:, 0], s, cov, scale)


def covariance(r, jac, s, k, d) -> tuple[np.ndarray, float]:
    """Gauss–Newton covariance of the parameters on the inliers, joint values eliminated,
    scaled by the inliers' residual variance."""
    inl = s < TRUNCATION
    n = int(inl.sum())
    dof = 6 * n - k - d * n
    if dof <= 0:
        return np.full((k, k), np.inf), np.inf
    a, b, c, _, _ = _blocks(r[inl], jac[inl], np.ones(n), k)
    schur = a - _reduce(b, np.linalg.pinv(c))[1]
    scale = float(s[inl].sum() / dof)
    return np.linalg.pinv(schur) * scale, scale


def _planar_values(axis: np.ndarray, ref: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(x, y, θ) re-expressed in the plane axes of the final normal (PlanarJoint's)."""
    u = ref - (ref @ axis) * axis
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    p = q[:, :1] * u + q[:, 1:2] * v
    e1, e2 = basis(axis)
    return np.stack([p @ e1, p @ e2, q[:, 2]], axis=1)
