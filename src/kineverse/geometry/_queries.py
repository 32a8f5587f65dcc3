"""The scene's queries: closest points, pairs within a distance, contacts, broad phase."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import coal
import numpy as np

from ..model import Path, PathLike
from ._pairs import ClosestPoints, Contact, Layout, PairQueries, object_pairs
from ._rules import rule_mask

if TYPE_CHECKING:
    from ..model import Model
    from ._subworld import Body

__all__ = ["SceneQueries"]

Between = tuple[PathLike, PathLike] | None


@dataclass(frozen=True)
class _Index:
    """The scene's bodies in a fixed order, the pairs never queried (itself, the
    kinematic parent, user exclusions) and the pairs the collision rules skip."""

    layout: Layout
    where: dict[Path, int]
    skip: np.ndarray
    rules: np.ndarray
    owner: np.ndarray  # body index of each object
    T_shape: np.ndarray  # (objects, 4, 4): T_body_shape
    centre: np.ndarray  # (objects, 3): local AABB centre, in the shape's frame
    half: np.ndarray  # (objects, 3): local AABB half extents

    @property
    def paths(self) -> list[Path]:
        return self.layout.paths


class SceneQueries:
    """The query half of :class:`CollisionScene` (which provides the bodies)."""

    model: Model
    exclude: set[frozenset[Path]]
    errors: dict[Path, str]
    _bodies: dict[Path, Body]

    def __init__(self) -> None:
        self._queries = PairQueries()
        self._layout: _Index | None = None

    def _entry(self, body: PathLike) -> Body:
        raise NotImplementedError

    def _sample_poses(self, paths: Sequence[Path], samples: int = 4) -> np.ndarray:
        raise NotImplementedError

    def _index(self) -> _Index:
        if self._layout is None:
            paths = list(self._bodies)
            where = {p: i for i, p in enumerate(paths)}
            skip = np.eye(len(paths), dtype=bool)
            for i, p in enumerate(paths):
                parent = self._bodies[p].body.parent
                if parent in where:  # kinematic parent and child touch by construction
                    skip[i, where[parent]] = skip[where[parent], i] = True
            for pair in self.exclude:
                members = tuple(pair)  # one member if a body was excluded with itself
                a, b = members[0], members[-1]
                if a in where and b in where:
                    skip[where[a], where[b]] = skip[where[b], where[a]] = True
            objects = [o for p in paths for o, _ in self._bodies[p].objects]
            counts = np.array([len(self._bodies[p].objects) for p in paths], dtype=int)
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(int)
            mask = rule_mask(
                self.model,
                paths,
                {p: self._bodies[p].body for p in paths},
                lambda: self._sample_poses(paths),
            )
            for key in [k for k in self.errors if k[-1:] and k[-1].endswith(".collision_rules")]:
                del self.errors[key]
            self.errors.update(mask.errors)
            layout = Layout(paths, objects, starts, counts)
            shapes = [(o, t) for p in paths for o, t in self._bodies[p].objects]
            boxes = [o.collisionGeometry().aabb_local for o, _ in shapes]
            lo = np.array([b.min_ for b in boxes]).reshape(-1, 3)
            hi = np.array([b.max_ for b in boxes]).reshape(-1, 3)
            self._layout = _Index(
                layout,
                where,
                skip,
                mask.skip,
                np.repeat(np.arange(len(paths)), counts),
                np.array([t for _, t in shapes], dtype=float).reshape(-1, 4, 4),
                (lo + hi) / 2,
                (hi - lo) / 2,
            )
        return self._layout

    def rules_skip(self, a: PathLike, b: PathLike) -> bool:
        """True if the collision rules (defaults and the model's) skip the pair a, b."""
        index = self._index()
        i, j = index.where.get(Path(a)), index.where.get(Path(b))
        if i is None or j is None:
            self._entry(a if i is None else b)  # raises, naming the body
        assert i is not None and j is not None
        return bool(index.rules[i, j])

    def _aabbs(self) -> tuple[np.ndarray, np.ndarray]:
        """World AABBs of every object, from the poses in numpy (the local box rotated:
        centre R c + t, half extents |R| h; a superset of coal's own box)."""
        index = self._index()
        if not len(index.owner):
            return np.zeros((0, 3)), np.zeros((0, 3))
        T_body = np.stack(self._poses())[index.owner]
        R = np.einsum("kij,kjl->kil", T_body[:, :3, :3], index.T_shape[:, :3, :3])
        t = np.einsum("kij,kj->ki", T_body[:, :3, :3], index.T_shape[:, :3, 3]) + T_body[:, :3, 3]
        centre = np.einsum("kij,kj->ki", R, index.centre) + t
        half = np.einsum("kij,kj->ki", np.abs(R), index.half)
        return centre - half, centre + half

    def _near(
        self, distance: float, ignore_rules: bool = False
    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """Pairs whose world AABBs are closer than ``distance`` and not skipped, and the
        per-object AABBs it used."""
        index = self._index()
        lo_obj, hi_obj = self._aabbs()
        lo = np.minimum.reduceat(lo_obj, index.layout.starts)  # per body, over its shapes
        hi = np.maximum.reduceat(hi_obj, index.layout.starts)
        gap = np.maximum(lo[:, None, :] - hi[None, :, :], lo[None, :, :] - hi[:, None, :])
        near = np.all(gap < distance, axis=2) & ~index.skip
        if not ignore_rules:
            near &= ~index.rules
        return near, (lo_obj, hi_obj)

    def _poses(self) -> list[np.ndarray]:
        return [self._bodies[p].T_world_body for p in self._index().paths]

    def closest_points(self, a: PathLike, b: PathLike) -> ClosestPoints:
        """The closest points of bodies ``a`` and ``b`` (over all their shapes), whatever
        the rules say."""
        self._entry(a), self._entry(b)  # raise, naming the body
        index = self._index()
        ii, jj = np.array([index.where[Path(a)]]), np.array([index.where[Path(b)]])
        oa, ob, k, _ = object_pairs(index.layout, ii, jj)
        d, pa, pb, normal = self._queries.exact(index.layout.objects, oa, ob, k, 1)
        # rigid: the inverse is Rᵀ(p − t)
        ta, tb = self._entry(a).T_world_body, self._entry(b).T_world_body
        return ClosestPoints(
            Path(a),
            Path(b),
            float(d[0]),
            pa[0],
            pb[0],
            normal[0],
            (pa[0] - ta[:3, 3]) @ ta[:3, :3],
            (pb[0] - tb[:3, 3]) @ tb[:3, :3],
        )

    def closest_to(
        self, body: PathLike, within: float, *, ignore_rules: bool = False
    ) -> list[ClosestPoints]:
        """Every other body closer than ``within`` to ``body``, nearest first (pairs the
        collision rules skip are left out unless ``ignore_rules``)."""
        index = self._index()
        i = index.where.get(Path(body))
        if i is None:
            self._entry(body)  # raises, naming the reason
        assert i is not None
        near, aabbs = self._near(within, ignore_rules)
        others = np.nonzero(near[i])[0]
        ii = np.full(len(others), i)
        return self._queries.query(index.layout, self._poses(), ii, others, within, aabbs)

    def pairs_within(
        self,
        distance: float,
        *,
        between: Between = None,
        ignore_rules: bool = False,
        bodies: Iterable[PathLike] | None = None,
    ) -> list[ClosestPoints]:
        """All body pairs closer than ``distance``, nearest first.

        ``between=(prefix_a, prefix_b)`` keeps only pairs with one body below each prefix
        (``("pr2", "kitchen")``: robot–environment; ``("pr2", "pr2")``: self-distances);
        ``bodies`` only pairs with at least one of these bodies (e.g. an arm's links).
        Pairs the collision rules skip are left out unless ``ignore_rules``.
        Candidates come from an axis-aligned box test over coal's world AABBs (vectorised;
        the Python bindings of coal 3 expose no usable broadphase callback), then every
        candidate gets an exact distance query (of a body of several convex parts, only the
        parts whose boxes are that close) — except pairs whose relative pose did not
        change since their last query (e.g. furniture while only the robot moves), which
        reuse it.
        """
        ii, jj, aabbs = self._candidates(distance, between, ignore_rules, bodies)
        return self._queries.query(self._index().layout, self._poses(), ii, jj, distance, aabbs)

    def _candidates(
        self,
        distance: float,
        between: Between,
        ignore_rules: bool,
        bodies: Iterable[PathLike] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
        index = self._index()
        if len(index.paths) < 2:
            return np.zeros(0, dtype=int), np.zeros(0, dtype=int), None
        near, aabbs = self._near(distance, ignore_rules)
        if between is not None:
            ga, gb = (np.array([Path(g).is_prefix_of(p) for p in index.paths]) for g in between)
            near &= (ga[:, None] & gb[None, :]) | (gb[:, None] & ga[None, :])
        if bodies is not None:
            chosen = np.zeros(len(index.paths), dtype=bool)
            chosen[[index.where[Path(b)] for b in bodies if Path(b) in index.where]] = True
            near &= chosen[:, None] | chosen[None, :]
        ii, jj = np.nonzero(np.triu(near, k=1))
        return ii, jj, aabbs

    def candidates(
        self, distance: float, *, between: Between = None, ignore_rules: bool = False
    ) -> list[tuple[Path, Path]]:
        """The broadphase's answer: body pairs whose world AABBs are closer than
        ``distance`` (kinematic parent–child, excluded pairs and, unless ``ignore_rules``,
        pairs the collision rules skip left out)."""
        paths = self._index().paths
        ii, jj, _ = self._candidates(distance, between, ignore_rules)
        return [(paths[i], paths[j]) for i, j in zip(ii.tolist(), jj.tolist(), strict=True)]

    def objects(self, body: PathLike) -> list[Any]:
        """The coal ``CollisionObject`` of each collision shape (or convex part) of
        ``body``, placed at the current configuration (for queries of your own; do not
        move them)."""
        return [obj for obj, _ in self._entry(body).objects]

    def contacts(self, a: PathLike, b: PathLike, *, max_contacts: int = 4) -> list[Contact]:
        """The contacts of two penetrating bodies (empty if they do not touch)."""
        pa, pb = Path(a), Path(b)
        request = coal.CollisionRequest()
        request.num_max_contacts = max_contacts
        request.enable_contact = True
        out = []
        for oa, _ in self._entry(pa).objects:
            for ob, _ in self._entry(pb).objects:
                result = coal.CollisionResult()
                if coal.collide(oa, ob, request, result):
                    for c in result.getContacts():
                        normal = -np.array(c.normal, dtype=float)
                        out.append(
                            Contact(
                                pa,
                                pb,
                                abs(float(c.penetration_depth)),
                                np.array(c.pos, dtype=float),
                                normal,
                            )
                        )
        return out
