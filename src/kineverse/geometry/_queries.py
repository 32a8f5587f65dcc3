"""The scene's queries: closest points, pairs within a distance, contacts, broad phase."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

import coal
import numpy as np

from ..model import Path, PathLike
from ._broadphase import Index
from ._pairs import Layout, PairQueries
from ._results import ClosestPoints, Contact, PairArrays
from ._rules import rule_mask

if TYPE_CHECKING:
    from ..model import Model
    from ._subworld import Body

__all__ = ["SceneQueries"]

Between = tuple[PathLike, PathLike] | None


class SceneQueries:
    """The query half of :class:`CollisionScene` (which provides the bodies)."""

    model: Model
    exclude: set[frozenset[Path]]
    errors: dict[Path, str]
    _bodies: dict[Path, Body]

    def __init__(self) -> None:
        self._queries = PairQueries()
        self._layout: Index | None = None

    def _entry(self, body: PathLike) -> Body:
        raise NotImplementedError

    def _sample_poses(self, paths: Sequence[Path], samples: int = 4) -> np.ndarray:
        raise NotImplementedError

    def _index(self) -> Index:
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
            self._layout = Index(
                layout,
                [self._bodies[p] for p in paths],
                where,
                skip,
                mask.skip,
                np.repeat(np.arange(len(paths)), counts),
                np.array([t for _, t in shapes], dtype=float).reshape(-1, 4, 4),
                (lo + hi) / 2,
                (hi - lo) / 2,
                np.linalg.norm((hi - lo) / 2, axis=1),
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

    def _pairs_near(
        self,
        distance: float,
        ignore_rules: bool = False,
        between: Between = None,
        bodies: Iterable[PathLike] | None = None,
    ) -> tuple[Index, np.ndarray, np.ndarray]:
        """The pairs i < j whose world boxes are closer than ``distance`` (Euclidean),
        not skipped, and (if given) between the two subtrees / with one of ``bodies``."""
        index = self._index()
        index.refresh()
        groups = None if between is None else (Path(between[0]), Path(between[1]))
        chosen = None if bodies is None else frozenset(Path(b) for b in bodies)

        def allowed() -> np.ndarray:
            mask = ~index.skip if ignore_rules else ~(index.skip | index.rules)
            if groups is not None:
                ga, gb = index.group([groups[0]]), index.group([groups[1]])
                mask &= (ga[:, None] & gb[None, :]) | (gb[:, None] & ga[None, :])
            if chosen is not None:
                one = np.zeros(len(index.paths), dtype=bool)
                one[[index.where[b] for b in chosen if b in index.where]] = True
                mask &= one[:, None] | one[None, :]
            return mask

        ii, jj = index.near(distance, (ignore_rules, groups, chosen), allowed)
        return index, ii, jj

    def closest_points(self, a: PathLike, b: PathLike) -> ClosestPoints:
        """The closest points of bodies ``a`` and ``b`` (over all their shapes), whatever
        the rules say."""
        self._entry(a), self._entry(b)  # raise, naming the body
        index = self._index()
        ii, jj = np.array([index.where[Path(a)]]), np.array([index.where[Path(b)]])
        index.refresh()
        d, pa, pb, normal, _, _ = self._queries.exact(index.layout, ii, jj, index.boxes)
        # rigid: the inverse is Rᵀ(p − t)
        ta, tb = index.T[ii[0]], index.T[jj[0]]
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
        index, ii, jj = self._pairs_near(within, ignore_rules, bodies=(index.paths[i],))
        others = np.where(ii == i, jj, ii)
        ii = np.full(len(others), i)
        found = self._queries.arrays(
            index.layout, index.T, index.stamps, ii, others, within, index.boxes, index.reach
        )
        return self._queries.records.closest_points(found.slot)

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
        Candidates come from a vectorised test of the bodies' world boxes (Euclidean box
        distance; the Python bindings of coal 3 expose no usable broadphase callback);
        then a branch and bound over each candidate's object pairs (convex parts): in
        the order of their bounding volumes' distance (boxes and spheres), an object pair
        gets an exact query only if its bound is below both ``distance`` and the pair's
        best so far. Pairs whose relative pose did not change since their last query
        (e.g. furniture while only the robot moves) reuse it.
        """
        found = self.pair_arrays(
            distance, between=between, ignore_rules=ignore_rules, bodies=bodies
        )
        return self._queries.records.closest_points(found.slot)

    def pair_arrays(
        self,
        distance: float,
        *,
        between: Between = None,
        ignore_rules: bool = False,
        bodies: Iterable[PathLike] | None = None,
    ) -> PairArrays:
        """:meth:`pairs_within` as arrays (for vectorised use, e.g. one row per pair):
        ``first``/``second`` index ``paths`` (the scene's bodies), then distances, world
        witness points and normals, and the witness points in the bodies' frames,
        nearest first."""
        index, ii, jj = self._pairs_near(distance, ignore_rules, between, bodies)
        return self._queries.arrays(
            index.layout, index.T, index.stamps, ii, jj, distance, index.boxes, index.reach
        )

    def body_poses(self, indices: np.ndarray) -> np.ndarray:
        """T_world_body of the bodies ``indices`` (in :class:`PairArrays`' ``paths``),
        (k, 4, 4)."""
        index = self._index()
        index.refresh()
        return index.T[indices]

    def candidates(
        self, distance: float, *, between: Between = None, ignore_rules: bool = False
    ) -> list[tuple[Path, Path]]:
        """The broadphase's answer: body pairs whose world AABBs are closer than
        ``distance`` (kinematic parent–child, excluded pairs and, unless ``ignore_rules``,
        pairs the collision rules skip left out)."""
        index, ii, jj = self._pairs_near(distance, ignore_rules, between)
        paths = index.paths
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
