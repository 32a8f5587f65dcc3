"""Sample consensus for the parametric families: candidates from minimal samples, each
observation's best joint values in closed form, and the predicted poses.

Every family is T(q) = M(q) · F with F the pose at q = 0: prismatic (translation q · axis),
revolute (rotation q about the line ``axis`` through ``origin``), screw (that rotation plus
translation pitch · q along the axis) and planar (q = (x, y, θ): rotation θ about the
plane's normal, translation x u + y v with (u, v) = :func:`~._se3.basis` of the normal).
"""

from __future__ import annotations

import math

import numpy as np

from ._noise import score
from ._se3 import angles, basis, rodrigues, screw_poses, slide_poses, vee

__all__ = ["TRUNCATION", "consensus", "errors", "predict", "values"]

TRUNCATION = 22.46
"""χ²₆ at 0.999: an observation whose normalised squared error exceeds this is an outlier."""
_SAMPLES = 30  # at most
_MIN_SAMPLES = 8  # at least: both kinds of guided sample (see consensus) get their turns
_CONFIDENCE = 0.999  # that some sample drawn is all inliers (adaptive termination)
_SCORED = 64  # observations a sample is scored on (the best is then scored on all)


def errors(pred: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """(n, 2): position [m] and rotation [rad] error of each of the poses ``obs`` from
    the predicted ``pred``."""
    dp = np.linalg.norm(obs[:, :3, 3] - pred[:, :3, 3], axis=1)
    dr = angles(np.swapaxes(pred[:, :3, :3], 1, 2) @ obs[:, :3, :3])
    return np.stack([dp, dr], axis=1)


def predict(family, axis, origin, pitch, offset, q) -> np.ndarray:
    """(n, 4, 4): the poses ``family`` predicts at joint values ``q``."""
    if family == "fixed":
        return np.repeat(offset[None], len(q), axis=0)
    if family == "prismatic":
        return slide_poses(axis, offset, q)
    if family == "planar":
        u, v = basis(axis)
        out = np.repeat(offset[None], len(q), axis=0)
        out[:, :3, :3] = rodrigues(axis, q[:, 2]) @ offset[:3, :3]
        out[:, :3, 3] += q[:, :1] * u + q[:, 1:2] * v
        return out
    return screw_poses(axis, origin, pitch if family == "screw" else 0.0, offset, q)


def _turn(axis: np.ndarray, offset: np.ndarray, obs: np.ndarray) -> np.ndarray:
    rel = obs[:, :3, :3] @ offset[:3, :3].T
    return np.arctan2(vee(rel) @ axis, (np.trace(rel, axis1=1, axis2=2) - 1) / 2)


def values(family, axis, origin, pitch, offset, obs, noise) -> np.ndarray:
    """Joint values explaining each observation best for fixed family parameters."""
    if family == "prismatic":
        return (obs[:, :3, 3] - offset[:3, 3]) @ axis
    q_rot = _turn(axis, offset, obs)
    u, v = basis(axis)
    if family == "planar":
        p = obs[:, :3, 3] - offset[:3, 3]
        return np.stack([p @ u, p @ v, q_rot], axis=1)
    r0 = offset[:3, 3] - origin
    radius = float(np.hypot(r0 @ u, r0 @ v))
    if radius < 1e-9:
        return _unwrap(q_rot)
    r = obs[:, :3, 3] - origin
    q_pos = np.arctan2(r @ v, r @ u) - np.arctan2(r0 @ v, r0 @ u)
    q_pos = q_rot + (q_pos - q_rot + np.pi) % (2 * np.pi) - np.pi  # the nearest turn
    w_rot, w_pos = noise.rotation**-2, (radius / noise.position) ** 2
    return _unwrap((w_rot * q_rot + w_pos * q_pos) / (w_rot + w_pos))


def _unwrap(q: np.ndarray) -> np.ndarray:
    """Angles of a time series made continuous (a joint may turn beyond ±π); each is
    taken nearest to the median of the three before it, so a single outlier does not
    shift all that follow by 2π."""
    if len(q) < 2 or np.abs(np.diff(q)).max() < np.pi:
        return q
    out = q.tolist()  # plain floats: this loop runs in every consensus sample
    a = b = c = out[0]
    two_pi = 2 * math.pi
    for i in range(1, len(out)):
        ref = (a if a > c else c if b > c else b) if a < b else (b if b > c else c if a > c else a)
        value = out[i]
        value += two_pi * round((ref - value) / two_pi)
        out[i], a, b, c = value, b, c, value
    return np.array(out)


def _rotation_axis(ti: np.ndarray, tj: np.ndarray, noise) -> tuple | None:
    rel = tj[:3, :3] @ ti[:3, :3].T
    theta = float(angles(rel[None])[0])
    if theta < 3 * noise.rotation or theta > np.pi - 1e-3:
        return None
    axis = vee(rel[None])[0] / np.sin(theta)
    return rel, theta, axis / np.linalg.norm(axis)


def _candidate(family, obs, sample, noise):
    """Axis, origin, pitch from the motion within a minimal sample, or None."""
    ti, tj, tk = obs[sample[0]], obs[sample[1]], obs[sample[2]]
    if family == "prismatic":
        d = tj[:3, 3] - ti[:3, 3]
        n = float(np.linalg.norm(d))
        return None if n < 3 * noise.position else (d / n, None, 0.0)
    turn = _rotation_axis(ti, tj, noise)
    if family == "planar":
        if turn is not None:
            return turn[2], None, 0.0
        a, b = tj[:3, 3] - ti[:3, 3], tk[:3, 3] - ti[:3, 3]
        normal = np.cross(a, b)
        size = float(np.linalg.norm(normal))
        if size < 3 * noise.position * (np.linalg.norm(a) + np.linalg.norm(b)):
            return None
        return normal / size, None, 0.0
    if turn is None:
        return None
    rel, theta, axis = turn
    t = tj[:3, 3] - rel @ ti[:3, 3]
    along = float(t @ axis)
    origin = np.linalg.lstsq(np.eye(3) - rel, t - along * axis, rcond=1e-6)[0]
    origin -= (origin @ axis) * axis
    return axis, origin, along / theta if family == "screw" else 0.0


def consensus(
    family: str,
    obs: np.ndarray,
    noise,
    rng: np.random.Generator,
    moving: np.ndarray | None = None,
    rest: np.ndarray | None = None,
) -> tuple | None:
    """MSAC: the (axis, origin, pitch, offset, q) of the minimal sample whose truncated
    cost is lowest, or None if no sample shows enough motion.

    A joint that moves in a small share of the observations (one drawer among twenty
    parts) would rarely be sampled: with ``moving`` (indices of observations away from
    the rest pose) every other sample takes its second and third pose from those, and
    every other of those its first from ``rest`` if given (the fixed fit's, averaged over
    the observations at rest: a single observation's noise in the offset F is in every
    prediction). Samples are scored on a subset: at most 64 observations, half of them
    moving ones. Sampling stops once a sample of only inliers has been drawn with 99.9 %
    probability, at the best sample's inlier share w (among the moving observations if
    guided): after log(0.001) / log(1 − wᵐ) samples (of the guided ones if guided; m: the
    poses a candidate depends on, 2; 3 for a plane from translations), at least 8, at
    most 30."""
    n = len(obs)
    focus = moving if moving is not None and len(moving) >= 2 else None
    subset = rng.choice(n, size=min(_SCORED, n), replace=False)
    if focus is not None:
        subset = np.union1d(
            subset[: _SCORED // 2], rng.choice(focus, min(_SCORED // 2, len(focus)))
        )
    subset = np.sort(subset)
    part = obs[subset]
    # the share that counts for termination: of the moving observations, if guided (the
    # rest pose alone explains the others)
    judged = np.isin(subset, focus) if focus is not None else np.ones(len(subset), bool)
    pool = obs if rest is None else np.concatenate([obs, rest[None]])
    best, best_cost, needed = None, np.inf, _SAMPLES
    m = 3 if family == "planar" else 2
    for s in range(_SAMPLES):
        if s >= max(needed, _MIN_SAMPLES):
            break
        if focus is not None and s % 2 == 0:
            # index n: the rest pose (every other time: it may lie off the motion's path)
            first = n if rest is not None and s % 4 == 0 else rng.integers(n)
            sample = np.r_[first, rng.choice(focus, size=2, replace=len(focus) < 3)]
            if sample[0] in sample[1:] or sample[1] == sample[2]:
                continue
        else:
            sample = rng.choice(n, size=3, replace=False)
        cand = _candidate(family, pool, sample, noise)
        if cand is None:
            continue
        axis, origin, pitch = cand
        offset = pool[sample[0]]
        q = values(family, axis, origin, pitch, offset, part, noise)
        pred = predict(family, axis, origin, pitch, offset, q)
        sq = score(pred, part, noise)
        cost = np.minimum(sq, TRUNCATION).sum()
        if cost < best_cost:
            best, best_cost = (axis, origin, pitch, offset), cost
            w = float(np.mean(sq[judged] < TRUNCATION)) if judged.any() else 0.0
            if w**m > 1 - 1e-9:
                needed = 0
            elif w > 0:
                needed = math.ceil(math.log(1 - _CONFIDENCE) / math.log(1 - w**m))
                needed *= 1 if focus is None else 2  # every other sample is guided
    if best is None:
        return None
    return (*best, values(family, *best, obs, noise))
