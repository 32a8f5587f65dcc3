"""The results of pair queries, and the record of every pair's last exact result."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..model import Path

__all__ = ["ClosestPoints", "Contact", "PairArrays", "Records"]


class ClosestPoints(NamedTuple):
    """The closest points of two bodies. ``distance`` is signed (negative: penetration
    depth); ``normal`` is the unit vector from body b to body a (zero where it is undefined:
    two meshes touching in a point); points are in the world frame, ``local_a``/``local_b``
    in the bodies' own frames. Immutable; equal only to itself."""

    body_a: Path
    body_b: Path
    distance: float
    point_a: np.ndarray
    point_b: np.ndarray
    normal: np.ndarray
    local_a: np.ndarray
    local_b: np.ndarray

    def __eq__(self, other: object) -> bool:
        return self is other

    def __ne__(self, other: object) -> bool:
        return self is not other

    def __hash__(self) -> int:
        return id(self)


class Contact(NamedTuple):
    """A contact of two penetrating bodies: ``depth`` ≥ 0, a ``point`` in the world frame
    and the ``normal`` from body b to body a. Immutable; equal only to itself."""

    body_a: Path
    body_b: Path
    depth: float
    point: np.ndarray
    normal: np.ndarray

    def __eq__(self, other: object) -> bool:
        return self is other

    def __ne__(self, other: object) -> bool:
        return self is not other

    def __hash__(self) -> int:
        return id(self)


class PairArrays(NamedTuple):
    """Pair results as arrays, nearest first: ``first``/``second`` are body indices (in
    ``paths``, the scene's body order, the same list object until the scene's bodies
    change), the rest as in :class:`ClosestPoints` (world points and normal, points in
    the bodies' frames); ``slot``: the records' rows."""

    paths: list[Path]
    slot: np.ndarray
    first: np.ndarray
    second: np.ndarray
    distance: np.ndarray
    point_a: np.ndarray
    point_b: np.ndarray
    normal: np.ndarray
    local_a: np.ndarray
    local_b: np.ndarray


class Records:
    """The last exact result of every body pair queried, as arrays sorted by the pair's
    key ``i·n + j`` (body indices of :attr:`paths`): the bodies' pose stamps at the time,
    T_a⁻¹T_b (3×4) of the exact query, the distance, witness points and normal in the
    bodies' frames (``local``: a's point, b's point, normal in a's frame) and in the world
    (``world``), and the :class:`ClosestPoints` handed out for it (made when asked)."""

    def __init__(self) -> None:
        self.paths: list[Path] = []
        self.key = np.zeros(0, dtype=np.int64)
        self.stamp = np.zeros((0, 2), dtype=np.int64)
        self.rel = np.zeros((0, 3, 4))
        self.dist = np.zeros(0)
        self.bound = np.zeros(0, dtype=bool)  # dist is only a lower bound (no witnesses)
        self.local = np.zeros((0, 3, 3))
        self.world = np.zeros((0, 3, 3))
        self.cp: list[ClosestPoints | None] = []

    def _select(self, rows: np.ndarray, key: np.ndarray) -> None:
        """Keep ``rows`` with new keys ``key`` (one per row), sorted again."""
        order = np.argsort(key, kind="stable")
        rows = rows[order]
        self.key = key[order]
        self.stamp, self.rel, self.dist = self.stamp[rows], self.rel[rows], self.dist[rows]
        self.bound = self.bound[rows]
        self.local, self.world = self.local[rows], self.world[rows]
        self.cp = [self.cp[r] for r in rows.tolist()]

    def follow(self, paths: list[Path]) -> None:
        """Renumber the records for a new body order (pairs of bodies gone are dropped)."""
        if paths is self.paths:
            return
        if len(self.key):
            where = {p: i for i, p in enumerate(paths)}
            index = np.array([where.get(p, -1) for p in self.paths], dtype=np.int64)
            n = len(self.paths)
            i, j = index[self.key // n], index[self.key % n]
            rows = np.nonzero((i >= 0) & (j >= 0))[0]
            self._select(rows, (i * len(paths) + j)[rows])
        self.paths = paths

    def keep(self, bodies: set[Path]) -> None:
        """Drop every record with a body not in ``bodies``."""
        if len(self.key):
            n = len(self.paths)
            ok = np.array([p in bodies for p in self.paths])
            rows = np.nonzero(ok[self.key // n] & ok[self.key % n])[0]
            self._select(rows, self.key[rows])

    def find(
        self, ii: np.ndarray, jj: np.ndarray, stamps: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each pair's record (−1: none) and whether neither body moved since."""
        if not len(self.key):
            return np.full(len(ii), -1), np.zeros(len(ii), dtype=bool)
        key = ii.astype(np.int64) * len(self.paths) + jj
        pos = np.minimum(np.searchsorted(self.key, key), len(self.key) - 1)
        hit = self.key[pos] == key
        stamp = self.stamp[pos]
        unmoved = hit & (stamp[:, 0] == stamps[ii]) & (stamp[:, 1] == stamps[jj])
        return np.where(hit, pos, -1), unmoved

    def same(self, slots: np.ndarray, rel: np.ndarray) -> np.ndarray:
        """Whether each pair's relative pose is its record's (to 1e-12)."""
        out = slots >= 0
        if out.any():
            out[out] = np.abs(self.rel[slots[out]] - rel[out]).max(axis=(1, 2)) < 1e-12
        return out

    def store(
        self,
        ii: np.ndarray,
        jj: np.ndarray,
        slots: np.ndarray,
        stamps: np.ndarray,
        rel: np.ndarray,
        dist: np.ndarray,
        local: np.ndarray,
        world: np.ndarray,
        exact: np.ndarray,
        within: float,
    ) -> np.ndarray:
        """Record new results of the pairs (ii, jj) (their records ``slots``, −1: new;
        rows of ``rel`` that are NaN keep the record's relative pose; rows not ``exact``
        record ``dist`` as a lower bound only); returns the keys of those closer than
        ``within``."""
        hit = slots >= 0
        s = slots[hit]
        self.stamp[s, 0], self.stamp[s, 1] = stamps[ii[hit]], stamps[jj[hit]]
        new_rel = hit & ~np.isnan(rel[:, 0, 0])
        self.rel[slots[new_rel]] = rel[new_rel]
        self.dist[s], self.local[s], self.world[s] = dist[hit], local[hit], world[hit]
        self.bound[s] = ~exact[hit]
        for r in s.tolist():
            self.cp[r] = None
        add = np.nonzero(~hit)[0]
        near = exact & (dist < within)
        keys = ii[near].astype(np.int64) * len(self.paths) + jj[near]
        if not len(add):
            return keys
        before = len(self.key)
        key = ii[add].astype(np.int64) * len(self.paths) + jj[add]
        self.key = np.concatenate([self.key, key])
        stamp = np.stack([stamps[ii[add]], stamps[jj[add]]], axis=1)
        self.stamp = np.concatenate([self.stamp, stamp])
        self.rel = np.concatenate([self.rel, rel[add]])
        self.dist = np.concatenate([self.dist, dist[add]])
        self.bound = np.concatenate([self.bound, ~exact[add]])
        self.local = np.concatenate([self.local, local[add]])
        self.world = np.concatenate([self.world, world[add]])
        self.cp.extend([None] * len(add))
        self._select(np.arange(before + len(add)), self.key)
        return keys

    def arrays(self, slots: np.ndarray) -> PairArrays:
        """The records ``slots`` as :class:`PairArrays` (copies)."""
        n = max(len(self.paths), 1)
        key = self.key[slots]
        local, world = self.local[slots], self.world[slots]
        return PairArrays(
            self.paths, slots, key // n, key % n, self.dist[slots], world[:, 0], world[:, 1],
            world[:, 2], local[:, 0], local[:, 1],
        )  # fmt: skip

    def closest_points(self, slots: np.ndarray) -> list[ClosestPoints]:
        """The results of the records ``slots`` (made once per record and result; their
        arrays are copies, the records change in place later)."""
        cps, paths, n = self.cp, self.paths, len(self.paths)
        todo = [s for s in slots.tolist() if cps[s] is None]
        if todo:
            rows = np.array(todo, dtype=np.int64)
            world, local = self.world[rows], self.local[rows]  # copies
            pa, pb, normal = list(world[:, 0]), list(world[:, 1]), list(world[:, 2])
            la, lb = list(local[:, 0]), list(local[:, 1])
            keys, dist = self.key[rows].tolist(), self.dist[rows].tolist()
            for r, s in enumerate(todo):
                k = keys[r]
                cps[s] = ClosestPoints(
                    paths[k // n], paths[k % n], dist[r], pa[r], pb[r], normal[r], la[r], lb[r]
                )
        return [cps[s] for s in slots.tolist()]
