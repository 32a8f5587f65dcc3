"""The spherical family: rotation in three DoF about a fixed point (a ball joint).

T(w) = Trans(c) · Exp(w) · Trans(−c) · F: c is the centre (parent frame), F the pose at
w = 0 (the rest) and the joint values w ∈ R³ a rotation vector per observation (the
rx, ry, rz of :class:`~kineverse.kinematics.BallJoint`). With p = F⁻¹ c, the centre in the
child's frame, an observation (R, t) is explained exactly when t = c − R p: the centre is
the one point that the two parts share. The BIC counts 9 parameters (F and c, as the
revolute counts F, the axis and a point on it) and 3 joint values per moving observation.

Start: sample consensus on triples of observations: c and p solve R_i p − c = −t_i (9
linear equations in 6 unknowns; a triple whose rotations do not differ about two
independent axes leaves the centre undetermined and is skipped), each candidate scored by
the truncated error of the centre. Then robust least squares over c, p and every
observation's rotation R_i = R_obs,i · Exp(δ_i) on the compiled residual
r = (t_obs − (c − R p), vee(Rᵀ R_obs)), weighed by each relative pose's full covariance.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np

from .. import math as km
from ._consensus import TRUNCATION
from ._noise import score, whitening
from ._refine import covariance, solve
from ._se3 import rotation_vectors, rotvec_matrix
from ._symbolic import observation_rows

__all__ = ["fit_spherical", "invert", "rebase", "spherical_poses"]

_SAMPLES = 30


def _exp(w: np.ndarray) -> np.ndarray:
    return np.stack([rotvec_matrix(v) for v in np.atleast_2d(w)])


def spherical_poses(center: np.ndarray, offset: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(n, 4, 4): Trans(c) · Exp(w) · Trans(−c) · F for (n, 3) rotation vectors ``w``."""
    rot = _exp(np.asarray(w, dtype=float).reshape(-1, 3))
    out = np.repeat(offset[None], len(rot), axis=0)
    out[:, :3, :3] = rot @ offset[:3, :3]
    out[:, :3, 3] = center + np.einsum("nij,j->ni", rot, offset[:3, 3] - center)
    return out


def rebase(w: np.ndarray, w_rest: np.ndarray) -> np.ndarray:
    """The joint values ``w`` re-expressed with the rest moved to ``w_rest``:
    Exp(w') = Exp(w) Exp(w_rest)ᵀ."""
    return rotation_vectors(_exp(w) @ _exp(w_rest)[0].T)


def invert(center: np.ndarray, offset: np.ndarray, w: np.ndarray) -> tuple:
    """The same motion seen from the child, T⁻¹(w) = Trans(c') Exp(w') Trans(−c') F⁻¹:
    (F⁻¹, c' = F⁻¹ c, w' = −F_Rᵀ w)."""
    inv = np.linalg.inv(offset)
    return inv, inv[:3, :3] @ center + inv[:3, 3], -(w @ offset[:3, :3])


def _centre(obs: np.ndarray, sample: np.ndarray, noise: Any) -> tuple | None:
    """(c, p) solving R_i p − c = −t_i over ``sample``, None if undetermined."""
    a = np.concatenate([np.concatenate([obs[i, :3, :3], -np.eye(3)], axis=1) for i in sample])
    b = np.concatenate([-obs[i, :3, 3] for i in sample])
    u, s, vt = np.linalg.svd(a, full_matrices=False)
    if s[-1] < 3 * noise.rotation:  # the rotations turn about one axis only (or not at all)
        return None
    x = vt.T @ ((u.T @ b) / s)
    return x[3:], x[:3]


def _centre_error(obs: np.ndarray, c: np.ndarray, p: np.ndarray, noise: Any) -> np.ndarray:
    """χ² of each observation's centre t + R p against c (rotations taken as observed)."""
    d = obs[:, :3, 3] + np.einsum("nij,j->ni", obs[:, :3, :3], p) - c
    return np.einsum("ni,ni->n", d, d) / noise.position**2


def _consensus(obs: np.ndarray, noise: Any, rng: np.random.Generator, moving: np.ndarray):
    n, best, best_cost = len(obs), None, np.inf
    pool = moving if len(moving) >= 3 else np.arange(n)
    for s in range(_SAMPLES):
        sample = rng.choice(n, size=3, replace=False)
        if s % 2 == 0 and len(pool) >= 2:  # half the samples from the moving observations
            sample = np.r_[sample[0], rng.choice(pool, size=2, replace=len(pool) < 3)]
            if len(set(sample.tolist())) < 3:
                continue
        found = _centre(obs, sample, noise)
        if found is None:
            continue
        cost = np.minimum(_centre_error(obs, found[0], found[1], noise), TRUNCATION).sum()
        if cost < best_cost:
            best, best_cost = found, cost
    return best


@cache
def _residual() -> km.CompiledFunction:
    """r (6) and ∂r/∂(Δc, Δp, δ) (6 × 9) of one observation; inputs: the steps Δc, Δp (at
    0), the rotation correction δ, the current c and p, and the observation (12)."""
    sym = [km.Position(f"estimation/spherical/x{i}") for i in range(9)]
    const = [km.Position(f"estimation/spherical/c{i}") for i in range(6)]
    o = [km.Position(f"estimation/o{i}") for i in range(12)]
    rot_obs = km.matrix([o[0:3], o[3:6], o[6:9]])
    rot = rot_obs @ km.rotation_vector(sym[6], sym[7], sym[8])[0:3, 0:3]
    c = km.vector([const[i] + sym[i] for i in range(3)])
    p = km.vector([const[3 + i] + sym[3 + i] for i in range(3)])
    dp = km.vector(o[9:12]) - (c - rot @ p)
    e = rot.T @ rot_obs
    dr = 0.5 * km.vector([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
    r = km.vstack([dp, dr])
    jac = km.jacobian(r, [s.derivative() for s in sym])
    return km.compile({"r": r, "J": jac}, [*sym, *const, *o], backend="c", name="kv_spherical")


class _Problem:
    k, d = 6, 3

    def __init__(self, obs: np.ndarray, noise: Any) -> None:
        self.n = len(obs)
        self.x = np.zeros((self.n, 27))
        self.x[:, 15:] = observation_rows(obs)
        self.whiten = whitening(obs, noise)

    def evaluate(self, state: tuple, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.x[:, 6:9] = q
        self.x[:, 9:15] = np.r_[state[0], state[1]]
        out = _residual().batch(self.x)
        return self.whiten(out["r"], out["J"])

    def step(self, state: tuple, dx: np.ndarray) -> tuple:
        return state[0] + dx[:3], state[1] + dx[3:]


def fit_spherical(
    obs: np.ndarray, noise: Any, rest: np.ndarray, rng: np.random.Generator, moving: np.ndarray
) -> tuple | None:
    """Fit the spherical family to the (n, 4, 4) relative poses ``obs``; ``rest`` is the
    pair's rest pose (the fixed fit), ``moving`` the indices of observations away from it.
    Returns (centre, F, w (n, 3), std) with F at ``rest``'s rotation, or None if no
    sample determines a centre."""
    start = _consensus(obs, noise, rng, moving)
    if start is None:
        return None
    c, p = start
    inliers = _centre_error(obs, c, p, noise) < TRUNCATION
    delta = np.zeros((len(obs), 3))
    for _ in range(2):
        if inliers.sum() < 6:
            return None
        prob = _Problem(obs[inliers], noise)
        (c, p), d_in, r, jac, s = solve(prob, (c, p), delta[inliers])
        delta[:] = 0.0
        delta[inliers] = d_in
        offset = np.eye(4)
        offset[:3, :3] = rest[:3, :3]
        offset[:3, 3] = c - rest[:3, :3] @ p
        rot = obs[:, :3, :3] @ _exp(delta)
        w = rotation_vectors(rot @ offset[:3, :3].T)
        now = score(spherical_poses(c, offset, w), obs, noise) < TRUNCATION
        if (now == inliers).all():
            break
        inliers = now
    cov, _ = covariance(r, jac, s, prob.k, prob.d)
    std = {"center_m": float(np.sqrt(max(float(np.trace(cov[:3, :3])), 0.0)))}
    return c, offset, w, std
