"""From observation rows of an unknown object to an accepted articulation and the
operations that upload it: parts seen together, the root, the estimate, when a part has
moved and come to rest, the joints' zero and direction, the root's place and the parts'
shapes."""

from __future__ import annotations

import dataclasses
import warnings
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..kinematics import Connect, FixedJoint, Frame, RigidBody, load_urdf
from ..model import Append, Change, Create, InsertAfter, Model, Path

__all__ = ["Learned", "LearnedModel", "learned_changes", "part_shapes"]

Rows = Sequence[tuple[float, Mapping[str, np.ndarray], float]]  # stamp, part poses, σ


@dataclass(frozen=True, eq=False)
class Learned:
    """An estimate of one object: the ``articulation`` (joints zeroed and directed; None
    while no motion is seen), the root's world pose, how many observations it used, and
    why it is not accepted yet (``waiting``, '' if it is)."""

    articulation: Any
    T_world_root: np.ndarray
    observations: int
    waiting: str = ""

    def summary(self) -> list[dict[str, Any]]:
        """Per tree edge: parent, child, family, axis, pitch and observed range."""
        out = []
        for e in self.articulation.edges if self.articulation is not None else ():
            fit = e.fit
            q = fit.values[fit.inliers]
            out.append({
                "parent": e.parent, "child": e.child, "family": fit.family,
                "axis": None if fit.axis is None else [round(float(a), 4) for a in fit.axis],
                "pitch": fit.pitch, "range": [round(float(q.min()), 4), round(float(q.max()), 4)],
            })  # fmt: skip
        return out


def _zeroed(edge: Any, first: np.ndarray) -> Any:
    """The edge with q = 0 where its part rested when first seen (the median of the
    ``first`` observations' q, not one noisy observation) and q pointing towards where
    it moved: the same motion, re-parametrised (offset ← M(q₀)·offset; axis and q negated
    if needed)."""
    fit = edge.fit
    if fit is None or fit.axis is None:
        return edge
    early = fit.values[first & fit.inliers]
    if len(early):
        q0 = float(np.median(early))
        fit = dataclasses.replace(fit, offset=fit.poses(np.array([q0]))[0], values=fit.values - q0)
    q = fit.values[fit.inliers]
    if abs(float(q.min())) > abs(float(q.max())):
        fit = dataclasses.replace(fit, axis=-fit.axis, values=-fit.values)
    return dataclasses.replace(edge, fit=fit)


def _mean_pose(poses: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(poses[:, :3, :3].sum(axis=0))
    T = np.eye(4)
    T[:3, :3] = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    T[:3, 3] = poses[:, :3, 3].mean(axis=0)
    return T


@dataclass(frozen=True)
class LearnedModel:
    """When an estimate of observed parts is accepted (see :class:`LearnerNode`)."""

    min_observations: int = 30
    min_motion: float = 0.05
    min_rotation: float = 0.15
    rest: float = 1.0
    families: tuple[str, ...] = ()

    def _together(self, rows: Rows) -> tuple[list[str], list[int]]:
        """The parts seen together most often, and the rows that show them all."""
        counts = Counter(p for _, parts, _ in rows for p in parts)
        chosen = [p for p, n in counts.most_common() if n >= self.min_observations]
        while len(chosen) >= 2:
            use = [i for i, (_, parts, _) in enumerate(rows) if all(p in parts for p in chosen)]
            if len(use) >= self.min_observations:
                return chosen, use
            chosen.pop()
        return [], []

    def estimate(self, rows: Rows) -> Learned | None:
        """The estimate from the rows, None if too few parts were seen together. It is
        fitted to the observations around the motion only: from ``rest`` s before a
        part first moved away from where it was first seen to ``rest`` s after the
        last part settled (so that neither rest pose outnumbers the motion)."""
        from ..estimation import Noise, estimate_articulation

        parts, use = self._together(rows)
        if not parts:
            return None
        stamps = np.array([rows[i][0] for i in use])
        keep = np.r_[True, np.diff(stamps) > 0]  # strictly increasing times
        use, stamps = [u for u, k in zip(use, keep, strict=True) if k], stamps[keep]
        poses = {p: np.array([rows[i][1][p] for i in use]) for p in parts}
        sigma = float(np.median([rows[i][2] for i in use]))
        window, why = self._window(poses, stamps, sigma)
        if window is None:
            return Learned(None, np.eye(4), len(use), waiting=why)
        poses, stamps = {p: P[window] for p, P in poses.items()}, stamps[window]
        root = min(parts, key=lambda p: float(poses[p][:, :3, 3].std(axis=0).sum()))
        noise = Noise(position=max(sigma, 1e-3), rotation=max(sigma, np.radians(0.1)))
        art = estimate_articulation(poses, self.families, root=root, noise=noise, timestamps=stamps)
        first = stamps <= stamps[0] + self.rest
        art = dataclasses.replace(art, edges=tuple(_zeroed(e, first) for e in art.edges))
        return Learned(art, _mean_pose(poses[root]), len(stamps), self._waiting(art))

    def _window(
        self, poses: Mapping[str, np.ndarray], stamps: np.ndarray, sigma: float
    ) -> tuple[np.ndarray | None, str]:
        """The observations around the motion, or None and why there are none yet. A
        part is *away* from a pose when its position or rotation differs by more than
        4σ (at least a third of ``min_motion`` / ``min_rotation``), median-filtered over
        five observations."""
        k = max(1, min(10, len(stamps) // 3))
        tol_p, tol_r = max(4 * sigma, self.min_motion / 3), max(4 * sigma, self.min_rotation / 3)

        def away(P: np.ndarray, ref: np.ndarray) -> np.ndarray:
            d = np.linalg.norm(P[:, :3, 3] - ref[:3, 3], axis=1)
            c = (np.einsum("nij,ij->n", P[:, :3, :3], ref[:3, :3]) - 1) / 2
            far = ((d > tol_p) | (np.arccos(np.clip(c, -1, 1)) > tol_r)).astype(float)
            padded = np.pad(far, 2, mode="edge")
            return np.median(np.lib.stride_tricks.sliding_window_view(padded, 5), axis=1) > 0.5

        moved = np.any([away(P, _mean_pose(P[:k])) for P in poses.values()], axis=0)
        if not moved.any():
            return None, "no part has moved yet"
        unsettled = np.flatnonzero(np.any([away(P, _mean_pose(P[-k:])) for P in poses.values()], 0))
        onset = int(np.argmax(moved))
        last = max(onset, int(unsettled[-1]) + 1 if len(unsettled) else 0)
        settled = stamps[min(last, len(stamps) - 1)]
        if stamps[-1] - settled < self.rest:
            return None, "a part is still moving"
        return (stamps >= stamps[onset] - self.rest) & (stamps <= settled + self.rest), ""

    def _waiting(self, art: Any) -> str:
        for e in art.edges:
            if not e.identifiable:
                return f"not identifiable yet: {e.reason}"
        for e in art.edges:
            if e.fit.axis is not None:
                q = e.fit.values[e.fit.inliers]
                least = self.min_motion if e.fit.family == "prismatic" else self.min_rotation
                if float(q.max() - q.min()) >= least:
                    return ""
        return "no joint moved enough (the motion looks fixed or unexplained)"


def part_shapes(urdf: str) -> dict[str, tuple[tuple[Any, ...], tuple[Any, ...]]]:
    """Link name → (visuals, collisions; visuals where it has none) of a URDF's links.
    Only the links' shapes are read; its joints play no part."""
    model = Model()
    model.append("create world", Create("world", Frame()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        prefix = load_urdf(model, urdf, prefix="shapes")
    out = {}
    for name in model.get(prefix).links:
        body = model.get(prefix / "links" / name)
        if isinstance(body, RigidBody):
            out[name] = (body.visuals, body.collisions or body.visuals)
    return out


def learned_changes(
    found: Learned, prefix: str, shapes: Mapping[str, tuple[tuple[Any, ...], tuple[Any, ...]]]
) -> list[Change]:
    """The operations of the learned model under ``prefix`` (see
    :func:`kineverse.estimation.articulation_operations`), its root fixed to ``world`` at
    its observed pose, its links with ``shapes`` by name."""
    from ..estimation import articulation_operations

    prefix_path = Path(prefix)
    changes: list[Change] = []
    for change in articulation_operations(found.articulation, prefix_path):
        op = getattr(change, "op", None)
        if isinstance(change, Append) and isinstance(op, Create) and type(op.value) is RigidBody:
            name = Path(op.path)[-1]
            if name in shapes:
                visuals, collisions = shapes[name]
                body = dataclasses.replace(op.value, visuals=visuals, collisions=collisions)
                change = Append(change.tag, Create(op.path, body))
        changes.append(change)
    root = prefix_path / "links" / found.articulation.root
    place = FixedJoint(str(prefix_path / "joints" / "place"), Path("world"), root,
                       origin=found.T_world_root)  # fmt: skip
    create, connect = f"create {place.name}", f"connect world {root}"
    changes += [
        InsertAfter(f"create {root}", create, Create(place.name, place)),
        InsertAfter(create, connect, Connect(place.name, "world", root)),
    ]
    return changes
