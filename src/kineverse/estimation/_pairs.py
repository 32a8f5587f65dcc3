"""Cheap tests that spare pairs of parts the full fitting.

Each pair's motion is summarised by *when* it moves: the observations whose relative
pose differs significantly from the pair's rest pose (the fixed fit), median-filtered
over five time steps so that isolated outliers do not count as motion. Then

* a pair that never moves is fixed (only the fixed family is fitted);
* a pair (a, b) that moves when a–c or c–b moves (and only then; 20 % tolerance), for
  some third part c, while a–c and c–b move at different times (overlap ≤ 10 %), is a
  *compound* of those two motions. In the
  spanning tree its edge is never needed: it closes the cycle a–c–b and explains more
  motion than either of the other two, so its BIC per observation is the largest. It is
  reported as not identifiable with that reason instead of being fitted.

Both tests look only at the time series, so they cost one fixed fit per pair.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ._consensus import TRUNCATION, chi2, errors

__all__ = ["compound_pairs", "moving"]

_WINDOW = 5


def moving(rel: np.ndarray, rest: np.ndarray, noise) -> np.ndarray:
    """(n,) bool: where the (n, 4, 4) relative poses ``rel`` move away from ``rest``
    beyond the noise, median-filtered over :data:`_WINDOW` time steps."""
    far = (chi2(errors(np.repeat(rest[None], len(rel), 0), rel), noise) > TRUNCATION).astype(float)
    pad = _WINDOW // 2
    padded = np.pad(far, pad, mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded, _WINDOW)
    return np.median(windows, axis=1) > 0.5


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
        size = int(m_ab.sum())
        if size < 2 * min_moving:
            continue
        # tolerances: motion onsets cross the noise threshold a few steps apart per pair
        overlap, mismatch = max(3, int(0.1 * size)), max(3, int(0.2 * size))
        for c in parts:
            if c in (a, b):
                continue
            m_ac, m_cb = mask(a, c), mask(c, b)
            if m_ac.sum() < min_moving or m_cb.sum() < min_moving:
                continue
            if (m_ac & m_cb).sum() > overlap or (m_ab ^ (m_ac | m_cb)).sum() > mismatch:
                continue
            found[(a, b)] = (
                f"{a} -> {b} moves as {a} -> {c} and {c} -> {b} at different times: "
                "a compound of two joints, not one"
            )
            break
    return found
