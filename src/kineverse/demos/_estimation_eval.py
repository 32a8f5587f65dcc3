"""Scoring an estimated articulation against a scene's truth: per joint the family, the
axis angle and position errors, the pitch error and the joint-value RMS; per scene the
structure (tree edges right) and the time."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..estimation import FAMILIES, Articulation, Noise, estimate_articulation
from ._estimation_truth import BASELINE_KINDS, Relation, Scene
from ._tracker_protocol import noise as noise_transforms

__all__ = ["BASELINE", "FULL", "Level", "observe", "run_scene"]

FULL = tuple(FAMILIES)  # every family Kineverse fits
BASELINE = BASELINE_KINDS  # Sturm et al.'s parametric models
_FLOOR = 1e-4  # the noise the estimator is told where the observations have none


@dataclass(frozen=True)
class Level:
    """Observation noise: ``mm`` and ``deg`` (1σ of the tracker's noise model: the length
    of a translation along a random direction and the angle of a rotation about a random
    axis) and the share of ``outliers`` (poses replaced by a random one)."""

    mm: float
    deg: float
    outliers: float = 0.0

    @property
    def label(self) -> str:
        text = f"{self.mm:g} mm + {self.deg:g}°"
        return text + (f" + {self.outliers:.0%} outliers" if self.outliers else "")

    @property
    def noise(self) -> Noise:
        """The estimator's :class:`~kineverse.estimation.Noise`, which is per axis: the
        tracker's σ spread over three axes, σ/√3 each (its RMS length is σ)."""
        per_axis = 1 / np.sqrt(3.0)
        rotation = max(float(np.radians(self.deg)) * per_axis, _FLOOR)
        return Noise(position=max(self.mm * 1e-3 * per_axis, _FLOOR), rotation=rotation)


def observe(
    scene: Scene, level: Level, rng: np.random.Generator
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Noisy observations of every part (the tracker's noise model, in the part's frame)
    and the (n,) mask of time steps where some part's pose is an outlier."""
    out, bad = {}, None
    for part, clean in scene.poses.items():
        n = len(clean)
        obs = clean @ noise_transforms(rng, n, level.mm * 1e-3, np.radians(level.deg), False)
        wild = rng.random(n) < level.outliers
        if wild.any():  # a random pose: up to ~1 rad and ~0.3 m away
            obs[wild] = obs[wild] @ noise_transforms(rng, int(wild.sum()), 0.3, 1.0, False)
        out[part] = obs
        bad = wild if bad is None else bad | wild
    assert bad is not None
    return out, bad


def _line_distance(point: np.ndarray, origin: np.ndarray, axis: np.ndarray) -> float:
    d = point - origin
    return float(np.linalg.norm(d - (d @ axis) * axis))


def _value_rms(est: np.ndarray, truth: np.ndarray, use: np.ndarray, turn: bool) -> float | None:
    """RMS of the joint values against the truth up to the offset and the sign (the axis
    may come out reversed); ``turn``: angles of a revolute joint, compared modulo 2π."""
    if use.sum() < 2:
        return None
    e, t = est[use], truth[use]
    best = np.inf
    for sign in (1.0, -1.0):
        r = t - sign * e
        if turn:
            r = np.angle(np.exp(1j * (r - np.angle(np.mean(np.exp(1j * r))))))
        else:
            r = r - r.mean()
        best = min(best, float(np.sqrt(np.mean(r**2))))
    return best


def score_joint(result: Articulation, rel: Relation, outliers: np.ndarray) -> dict[str, Any]:
    """One joint's metrics from the pair's own estimate (whatever the tree chose)."""
    key = (rel.a, rel.b) if (rel.a, rel.b) in result.pairs else (rel.b, rel.a)
    edge = result.pairs[key]
    fit, family = edge.fit, edge.family
    correct = rel.describes(family)
    # honest: right, or reported not identifiable (never a wrong joint)
    row: dict[str, Any] = {"pair": f"{rel.a}-{rel.b}", "truth": rel.family,
                           "family": family or "none", "correct": bool(correct),
                           "honest": bool(correct or family is None)}  # fmt: skip
    if fit is not None and correct and rel.family == "spherical" and fit.origin is not None:
        centre = rel.point_a if edge.parent == rel.a else rel.point_b
        row["centre_m"] = float(np.linalg.norm(fit.origin - centre))
    if fit is None or not correct or rel.axis_a is None:
        return row
    forward = edge.parent == rel.a
    axis, point = (rel.axis_a, rel.point_a) if forward else (rel.axis_b, rel.point_b)
    assert fit.axis is not None and rel.values is not None
    row["axis_deg"] = float(np.degrees(np.arccos(min(1.0, abs(float(fit.axis @ axis))))))
    if fit.origin is not None and point is not None:
        row["axis_m"] = _line_distance(point, fit.origin, fit.axis)
    if rel.family == "screw":
        row["pitch_error"] = abs(abs(fit.pitch) - abs(rel.pitch))
    rms = _value_rms(fit.values, rel.values, fit.inliers & ~outliers, rel.family == "revolute")
    if rms is not None:
        unit = "value_rms_m" if rel.family == "prismatic" else "value_rms_deg"
        row[unit] = rms if rel.family == "prismatic" else float(np.degrees(rms))
    return row


def _structure(scene: Scene, result: Articulation) -> tuple[int, int]:
    """Tree edges right: those that are one of the scene's joints (whatever family was
    found for it) and identifiable. In a closed chain any spanning tree of its joints is
    right; an edge across the loop (a 1-DoF path) or between parts two joints apart is
    wrong even where it is reported not identifiable (the tree then has a hole)."""
    right = 0
    for e in result.edges:
        rel = scene.truth.get(frozenset((e.parent, e.child)))
        right += int(rel is not None and rel.joint and e.identifiable)
    return right, len(result.edges)


def _loops(scene: Scene, result: Articulation) -> tuple[int, int]:
    """The joints that close a loop (not in the tree) whose pair has the right family."""
    tree = {frozenset((e.parent, e.child)) for e in result.edges}
    closing = [r for k, r in scene.truth.items() if r.joint and r.evaluated and k not in tree]
    right = 0
    for rel in closing:
        key = (rel.a, rel.b) if (rel.a, rel.b) in result.pairs else (rel.b, rel.a)
        right += int(rel.describes(result.pairs[key].family))
    return right, len(closing)


def run_scene(scene: Scene, level: Level, families: tuple[str, ...], seed: int) -> dict[str, Any]:
    """Observe ``scene`` at ``level`` (the same observations for every ``families`` given
    the same ``seed``), estimate, score."""
    obs, outliers = observe(scene, level, np.random.default_rng(seed))
    start = time.perf_counter()
    result = estimate_articulation(obs, families, root=scene.root, noise=level.noise)
    seconds = time.perf_counter() - start
    right, edges = _structure(scene, result)
    return {
        "scene": scene.name,
        "group": scene.group,
        "observations": len(outliers),
        "pairs": len(result.pairs),
        "seconds": seconds,
        "structure": [right, edges],
        "loops": list(_loops(scene, result)),
        "joints": [score_joint(result, rel, outliers) for rel in scene.joints],
    }
