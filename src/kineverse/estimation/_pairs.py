"""Cheap tests that spare pairs of parts the full fitting.

Each pair's motion is summarised by *when* it moves: the observations whose relative
pose differs significantly from the pair's rest pose (the fixed fit). Time steps where
either part's pose leaves the path between its neighbours in time are outliers and take
their neighbours' verdict, and the series is median-filtered over nine time steps, so
that outliers do not count as motion. Then

* a pair that is not away from its rest pose in two steps out of three anywhere (three
  steps at least) is fixed (only the fixed family is fitted);
* a pair (a, b) that moves when a–c or c–b moves, and only then (the runs of motion of
  one that overlap the other's hold 80 % of its moving steps), for some third part c,
  while a–c and c–b move at different times (overlap ≤ 10 %), is a *compound* of those
  two motions. In the spanning tree its edge is never needed: it closes the cycle
  a–c–b and explains more motion than either of the other two, so its BIC per
  observation is the largest. It is reported as not identifiable with that reason
  instead of being fitted.

Both tests look only at the time series, so they cost one fixed fit per pair.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence

import numpy as np

from ._consensus import TRUNCATION
from ._noise import score

__all__ = ["compound_pairs", "moving", "wild_steps"]

_WINDOW = 9  # at 10 % outliers per part (19 % per pair) five of nine are rarely wild
_COVER = 0.8  # share of a pair's motion that another pair's must overlap


def moving(
    rel: np.ndarray,
    rest: np.ndarray,
    noise,
    ignore: np.ndarray | None = None,
    window: int = _WINDOW,
) -> np.ndarray:
    """(n,) bool: where the (n, 4, 4) relative poses ``rel`` move away from ``rest``
    beyond the noise, median-filtered over ``window`` (odd) time steps (the ends padded
    by reflection: repeating an end would make one outlier there a run of motion); steps in
    ``ignore`` (outliers) take their neighbours' verdict."""
    far = score(np.repeat(rest[None], len(rel), 0), rel, noise) > TRUNCATION
    values = far.astype(float)
    if ignore is not None and ignore.any() and not ignore.all():
        values[ignore] = np.nan
    pad = window // 2
    windows = np.lib.stride_tricks.sliding_window_view(np.pad(values, pad, mode="reflect"), window)
    if not np.isnan(values).any():
        return np.median(windows, axis=1) > 0.5
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN window: not moving
        return np.nan_to_num(np.nanmedian(windows, axis=1)) > 0.5


def wild_steps(poses: np.ndarray, noise) -> np.ndarray:
    """(n,) bool: the time steps where a part's (n, 4, 4) observed ``poses`` leave the
    path between their neighbours: for k = 1 and 2 steps on each side, the detour
    d(t−k, t) + d(t, t+k) − d(t−k, t+k) exceeds twice the outlier distance (d: the
    noise-normalised distance √χ²). Smooth motion makes no detour, a turn-around a
    small one, an outlier one of twice its jump. The first and last two steps have
    neighbours on one side only: there, the step is farther from the nearer of the next
    two inward than those two are from each other, by more than the outlier distance."""
    n = len(poses)
    wild = np.zeros(n, dtype=bool)
    if n < 5:
        return wild
    twice = type(noise)(position=noise.position * np.sqrt(2), rotation=noise.rotation * np.sqrt(2))

    def dist(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.sqrt(score(x, y, twice))

    limit = 2 * np.sqrt(TRUNCATION)
    both = np.ones(n - 4, dtype=bool)
    mid = poses[2:-2]
    for k in (1, 2):
        before, after = poses[2 - k : n - 2 - k], poses[2 + k : n - 2 + k]
        both &= dist(before, mid) + dist(mid, after) - dist(before, after) > limit
    wild[2:-2] = both
    ends = np.array([0, 1, n - 2, n - 1])
    step = np.array([1, 1, -1, -1])
    t, near, far = poses[ends], poses[ends + step], poses[ends + 2 * step]
    jump = np.minimum(dist(t, near), dist(t, far)) - dist(near, far)
    wild[ends] = jump > limit / 2
    return wild


def compound_pairs(
    parts: Sequence[str], masks: Mapping[tuple[str, str], np.ndarray], min_moving: int
) -> dict[tuple[str, str], str]:
    """The pairs whose motion is two other pairs' motions one after the other, each with
    the reason (naming the third part). ``masks`` holds :func:`moving` of every pair
    (a, b) with a before b in ``parts``."""

    def mask(a: str, b: str) -> np.ndarray:
        return masks[(a, b)] if (a, b) in masks else masks[(b, a)]

    found = {}
    for (a, b), m_ab in masks.items():
        if m_ab.sum() < 2 * min_moving:
            continue
        for c in parts:
            if c in (a, b):
                continue
            m_ac, m_cb = mask(a, c), mask(c, b)
            small = min(int(m_ac.sum()), int(m_cb.sum()))
            if small < min_moving or (m_ac & m_cb).sum() > max(3, 0.1 * small):
                continue
            either = m_ac | m_cb
            if _touches(m_ab, either) and _touches(m_ac, m_ab) and _touches(m_cb, m_ab):
                found[(a, b)] = (
                    f"{a} -> {b} moves as {a} -> {c} and {c} -> {b} at different times: "
                    "a compound of two joints, not one"
                )
                break
    return found


def _touches(x: np.ndarray, y: np.ndarray) -> bool:
    """The runs of True in ``x`` that overlap ``y`` (within two steps) hold at least
    :data:`_COVER` of x's True steps: the same motions, whatever the noise threshold
    trims off their ends, and whatever short run an undetected outlier adds."""
    grown = y.copy()
    for shift in (1, 2):
        grown[shift:] |= y[:-shift]
        grown[:-shift] |= y[shift:]
    edges = np.flatnonzero(np.diff(np.r_[0, x.astype(np.int8), 0]))
    runs = zip(edges[::2], edges[1::2], strict=True)
    covered = sum(end - start for start, end in runs if grown[start:end].any())
    return covered >= _COVER * x.sum()
