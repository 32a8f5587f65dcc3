"""Generating an object's collision rules the way MoveIt's setup assistant does."""

from __future__ import annotations

from collections.abc import Mapping

import coal
import numpy as np

from ..errors import GeometryError
from ..kinematics import ArticulatedObject, CollisionRules, RigidBody
from ..model import Model, Path, PathLike
from ._meshes import MeshMode
from ._rules import link_of, rigid_pairs

__all__ = ["collision_rules"]


def collision_rules(
    model: Model,
    object: PathLike,
    *,
    samples: int = 1000,
    always: float = 0.95,
    margin: float = 0.0,
    seed: int = 0,
    mesh_modes: Mapping[PathLike, MeshMode] | None = None,
    progress: bool = False,
) -> CollisionRules:
    """The pairs of ``object``'s links that need no collision checks.

    As MoveIt's setup assistant: ``adjacent`` links (a joint connects them, also across
    links without collision geometry), ``rigid`` pairs (no DoF moves them relative to each
    other), pairs in collision in the ``default`` configuration (every position at 0,
    clipped into its limits), and over ``samples`` random configurations within the
    position limits (±π where there are none) the pairs in collision in at least the
    fraction ``always`` of them and those ``never`` in collision. "In collision" means
    closer than ``margin`` [m]. Store the result with
    ``model.append(f"collision rules {object}", SetCollisionRules(object, rules))``.
    """
    from ._scene import CollisionScene

    obj = Path(object)
    value = model.get(obj) if model.has(obj) else None
    if not isinstance(value, ArticulatedObject):
        raise GeometryError(f"collision rules: {obj} is not an articulated object")
    scene = CollisionScene(model, obj, mesh_modes=mesh_modes)
    try:
        index = scene._index()
        paths = index.paths
        names = link_of(model, paths)
        n = len(paths)
        reason: dict[tuple[int, int], str] = {}
        for i, p in enumerate(paths):  # adjacent: the nearest ancestor with geometry
            parent = scene._bodies[p].body.parent
            while parent is not None and parent not in index.where:
                above = model.get(parent) if model.has(parent) else None
                parent = above.parent if isinstance(above, RigidBody) else None
            if parent is not None:
                j = index.where[parent]
                reason[(min(i, j), max(i, j))] = "adjacent"
        rigid = rigid_pairs(scene._sample_poses(paths))
        for i, j in zip(*np.nonzero(np.triu(rigid, k=1)), strict=True):
            reason.setdefault((int(i), int(j)), "rigid")
        symbols = scene.symbols
        bounds = np.array([model.bounds(s) for s in symbols]).reshape(len(symbols), 2)
        lo = np.where(np.isfinite(bounds[:, 0]), bounds[:, 0], -np.pi)
        hi = np.where(np.isfinite(bounds[:, 1]), bounds[:, 1], np.pi)
        open_pairs = [(i, j) for i in range(n) for j in range(i + 1, n) if (i, j) not in reason]
        request = coal.CollisionRequest()
        request.security_margin = margin
        result = coal.CollisionResult()
        objects = [scene.objects(p) for p in paths]

        def colliding(state: np.ndarray, pairs: list[tuple[int, int]]) -> list[tuple[int, int]]:
            scene.update(state)
            index.refresh()
            box_lo, box_hi = index.lo, index.hi
            ii, jj = np.array(pairs, dtype=int).reshape(-1, 2).T
            gap = np.maximum(box_lo[ii] - box_hi[jj], box_lo[jj] - box_hi[ii]).max(axis=1)
            hits = []
            for k in np.nonzero(gap < margin)[0].tolist():
                i, j = pairs[k]
                if any(_collide(a, b, request, result) for a in objects[i] for b in objects[j]):
                    hits.append((i, j))
            return hits

        default = np.clip(0.0, lo, hi)
        for pair in colliding(default, open_pairs):
            reason[pair] = "default"
        open_pairs = [p for p in open_pairs if p not in reason]
        counts = dict.fromkeys(open_pairs, 0)
        rng = np.random.default_rng(seed)
        steps = range(samples)
        if progress:
            from tqdm import tqdm

            steps = tqdm(steps, desc=f"collision rules {obj}", unit="sample")
        for _ in steps:
            for pair in colliding(rng.uniform(lo, hi), open_pairs):
                counts[pair] += 1
        for pair, hits in counts.items():
            if hits == 0:
                reason[pair] = "never"
            elif hits >= always * samples:
                reason[pair] = "always"
        return CollisionRules(
            tuple((names[paths[i]][1], names[paths[j]][1], why) for (i, j), why in reason.items())
        )
    finally:
        scene.close()


def _collide(a: object, b: object, request: object, result: object) -> bool:
    result.clear()  # type: ignore[attr-defined]
    return bool(coal.collide(a, b, request, result))
