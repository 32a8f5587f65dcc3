"""Fitting one joint family to the relative poses of a pair of parts.

Every family is T(q) = M(q) · F with F the pose at q = 0: fixed (M = I), prismatic
(translation q · axis), revolute (rotation q about the line axis through origin) and screw
(the revolute motion plus translation pitch · q along the axis). Fitting is sample
consensus on minimal samples (MSAC: truncated cost), then least squares over the family's
parameters and every joint value with a robust (Cauchy) loss, numerically differentiated
with the problem's sparsity (each observation's residual depends on its own joint value).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._refine import refine
from ._se3 import angles, basis, screw_poses, slide_poses, vee

__all__ = ["FAMILIES", "TRUNCATION", "FamilyFit", "Noise", "chi2", "errors", "fit_family"]

FAMILIES = ("fixed", "prismatic", "revolute", "screw")
"""The joint families :func:`fit_family` knows."""

_PARAMS = {"fixed": 6, "prismatic": 8, "revolute": 10, "screw": 11}
TRUNCATION = 22.46
"""χ²₆ at 0.999: an observation whose normalised squared error exceeds this is an outlier."""
_SAMPLES = 30


@dataclass(frozen=True)
class Noise:
    """Standard deviations of the observation noise of a relative pose: ``position`` [m]
    and ``rotation`` [rad]."""

    position: float = 0.005
    rotation: float = float(np.radians(2.0))


@dataclass(frozen=True, eq=False)
class FamilyFit:
    """One family fitted to the relative poses T_parent_child of a pair.

    ``axis`` (unit, parent frame; None for fixed), ``origin`` (a point on the axis, parent
    frame; revolute and screw only, the point nearest the parent's origin), ``pitch``
    [m/rad] (screw), ``offset`` (T at q = 0), ``values`` (q per observation, 0 at the
    first observation; m or rad), ``residuals`` ((n, 2): position [m], rotation [rad]
    error per observation), ``inliers``, ``cost`` (−2 log-likelihood up to a constant,
    outliers truncated at χ²₆(0.999); for a moving family each observation that the rest
    pose q = 0 does not explain pays log n for its joint value), ``bic`` (cost + the
    family's parameter count · log n) and ``std`` (1σ of ``axis_deg``, ``origin_m``,
    ``pitch``, from the least-squares covariance).
    """

    family: str
    offset: np.ndarray
    values: np.ndarray
    residuals: np.ndarray
    inliers: np.ndarray
    cost: float
    bic: float
    axis: np.ndarray | None = None
    origin: np.ndarray | None = None
    pitch: float = 0.0
    std: dict[str, float] = field(default_factory=dict)

    def poses(self, values: np.ndarray | None = None) -> np.ndarray:
        """(n, 4, 4) relative poses the fit predicts at ``values`` (default: its own)."""
        q = self.values if values is None else np.asarray(values, dtype=float)
        return _predict(self.family, self.axis, self.origin, self.pitch, self.offset, q)


def _predict(family, axis, origin, pitch, offset, q):
    if family == "fixed":
        return np.repeat(offset[None], len(q), axis=0)
    if family == "prismatic":
        return slide_poses(axis, offset, q)
    return screw_poses(axis, origin, pitch if family == "screw" else 0.0, offset, q)


def errors(pred: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """(n, 2): position [m] and rotation [rad] error of each of the poses ``obs`` from
    the predicted ``pred``."""
    dp = np.linalg.norm(obs[:, :3, 3] - pred[:, :3, 3], axis=1)
    dr = angles(np.swapaxes(pred[:, :3, :3], 1, 2) @ obs[:, :3, :3])
    return np.stack([dp, dr], axis=1)


def chi2(err: np.ndarray, noise: Noise) -> np.ndarray:
    """(n,): the squared errors ``err`` (from :func:`errors`) in units of ``noise``."""
    return (err[:, 0] / noise.position) ** 2 + (err[:, 1] / noise.rotation) ** 2


def _values(family, axis, origin, pitch, offset, obs, noise):
    """Joint values explaining each observation best for fixed family parameters."""
    if family == "prismatic":
        return (obs[:, :3, 3] - offset[:3, 3]) @ axis
    rel = obs[:, :3, :3] @ offset[:3, :3].T
    q_rot = np.arctan2(vee(rel) @ axis, (np.trace(rel, axis1=1, axis2=2) - 1) / 2)
    u, v = basis(axis)
    r0 = offset[:3, 3] - origin
    radius = float(np.hypot(r0 @ u, r0 @ v))
    if radius < 1e-9:
        return _unwrap(q_rot)
    r = obs[:, :3, 3] - origin
    q_pos = np.arctan2(r @ v, r @ u) - np.arctan2(r0 @ v, r0 @ u)
    q_pos = q_rot + np.angle(np.exp(1j * (q_pos - q_rot)))
    w_rot, w_pos = noise.rotation**-2, (radius / noise.position) ** 2
    return _unwrap((w_rot * q_rot + w_pos * q_pos) / (w_rot + w_pos))


def _unwrap(q: np.ndarray) -> np.ndarray:
    """Angles of a time series made continuous (a joint may turn beyond ±π); each is
    taken nearest to the median of the three before it, so a single outlier does not
    shift all that follow by 2π."""
    if len(q) < 2 or np.abs(np.diff(q)).max() < np.pi:
        return q
    out = [float(q[0])]
    for value in q[1:].tolist():
        ref = sorted(out[-3:])[len(out[-3:]) // 2]
        out.append(value + 2 * np.pi * round((ref - value) / (2 * np.pi)))
    return np.array(out)


def _candidate(family, obs, i, j, noise):
    """Axis, origin, pitch from the motion between observations i and j, or None."""
    ti, tj = obs[i], obs[j]
    if family == "prismatic":
        d = tj[:3, 3] - ti[:3, 3]
        n = float(np.linalg.norm(d))
        return None if n < 3 * noise.position else (d / n, None, 0.0)
    rel = tj[:3, :3] @ ti[:3, :3].T
    theta = float(angles(rel[None])[0])
    if theta < 3 * noise.rotation or theta > np.pi - 1e-3:
        return None
    axis = vee(rel[None])[0] / np.sin(theta)
    axis /= np.linalg.norm(axis)
    t = tj[:3, 3] - rel @ ti[:3, 3]
    along = float(t @ axis)
    origin = np.linalg.lstsq(np.eye(3) - rel, t - along * axis, rcond=1e-6)[0]
    origin -= (origin @ axis) * axis
    return axis, origin, along / theta if family == "screw" else 0.0


def _fit_fixed(obs: np.ndarray, noise: Noise, rng: np.random.Generator) -> tuple:
    best, best_cost = obs[0], np.inf
    for i in rng.choice(len(obs), size=min(_SAMPLES, len(obs)), replace=False):
        cost = np.minimum(
            chi2(errors(obs[i : i + 1].repeat(len(obs), 0), obs), noise), TRUNCATION
        ).sum()
        if cost < best_cost:
            best, best_cost = obs[i], cost
    inl = chi2(errors(np.repeat(best[None], len(obs), 0), obs), noise) < TRUNCATION
    u, _, vt = np.linalg.svd(obs[inl, :3, :3].sum(axis=0))
    offset = np.eye(4)
    offset[:3, :3] = u @ np.diag([1, 1, np.linalg.det(u @ vt)]) @ vt
    offset[:3, 3] = obs[inl, :3, 3].mean(axis=0)
    return offset, {}


def _fit_moving(
    family: str, obs: np.ndarray, noise: Noise, rng: np.random.Generator
) -> tuple | None:
    best, best_cost = None, np.inf
    n = len(obs)
    for _ in range(_SAMPLES):
        i, j = rng.choice(n, size=2, replace=False)
        cand = _candidate(family, obs, i, j, noise)
        if cand is None:
            continue
        axis, origin, pitch = cand
        offset = obs[i]
        q = _values(family, axis, origin, pitch, offset, obs, noise)
        err = errors(_predict(family, axis, origin, pitch, offset, q), obs)
        cost = np.minimum(chi2(err, noise), TRUNCATION).sum()
        if cost < best_cost:
            best, best_cost = (axis, origin, pitch, offset, q), cost
            inliers = chi2(err, noise) < TRUNCATION
    if best is None:
        return None
    # least squares on the consensus set, then once more on the inliers of that fit
    axis, origin, pitch, offset, _, std = refine(family, obs[inliers], noise, *best, _values)
    q = _values(family, axis, origin, pitch, offset, obs, noise)
    err = errors(_predict(family, axis, origin, pitch, offset, q), obs)
    inliers = chi2(err, noise) < TRUNCATION
    if inliers.sum() < 3:
        return None
    start = (axis, origin, pitch, offset, q)
    axis, origin, pitch, offset, _, std = refine(family, obs[inliers], noise, *start, _values)
    return (
        axis,
        origin,
        pitch,
        offset,
        _values(family, axis, origin, pitch, offset, obs, noise),
        std,
    )


def fit_family(family: str, obs: np.ndarray, noise: Noise, seed: int = 0) -> FamilyFit | None:
    """Fit ``family`` to the (n, 4, 4) relative poses ``obs``; None if no minimal sample
    shows enough motion for it (e.g. a revolute joint on observations that do not turn)."""
    rng = np.random.default_rng(seed)
    if family == "fixed":
        offset, std = _fit_fixed(obs, noise, rng)
        axis = origin = None
        pitch, q = 0.0, np.zeros(len(obs))
    else:
        found = _fit_moving(family, obs, noise, rng)
        if found is None:
            return None
        axis, origin, pitch, offset, q, std = found
        # joint value 0 at the first inlier: F ← M(q₀) F
        err = errors(_predict(family, axis, origin, pitch, offset, q), obs)
        first = int(np.argmax(chi2(err, noise) < TRUNCATION))
        offset = _predict(family, axis, origin, pitch, offset, q[first : first + 1])[0]
        q = q - q[first]
    err = errors(_predict(family, axis, origin, pitch, offset, q), obs)
    sq = chi2(err, noise)
    rho = np.minimum(sq, TRUNCATION)
    log_n = float(np.log(len(obs)))
    if family != "fixed":
        # an observation's own joint value costs log n, paid only where the rest pose
        # (q = 0) does not explain it: noise alone does not buy a moving joint
        rest = chi2(errors(np.repeat(offset[None], len(obs), 0), obs), noise)
        rho = np.minimum(np.minimum(rest, TRUNCATION), rho + log_n)
    cost = float(rho.sum())
    k = _PARAMS[family]
    return FamilyFit(
        family=family,
        offset=offset,
        values=q,
        residuals=err,
        inliers=sq < TRUNCATION,
        cost=cost,
        bic=cost + k * log_n,
        axis=axis,
        origin=origin,
        pitch=float(pitch),
        std=std,
    )
