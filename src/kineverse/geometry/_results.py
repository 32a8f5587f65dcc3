"""The results of pair queries, and the record of every pair's last exact result."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..model import Path

__all__ = ["ClosestPoints", "Contact", "Records"]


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
        self.local = np.zeros((0, 3, 3))
        self.world = np.zeros((0, 3, 3))
        self.cp: list[ClosestPoints | None] = []

    def _select(self, rows: np.ndarray, key: np.ndarray) -> None:
        """Keep ``rows`` with new keys ``key`` (one per row), sorted again."""
        order = np.argsort(key, kind="stable")
        rows = rows[order]
        self.key = key[order]
        self.stamp, self.rel, self.dist = self.stamp[rows], self.rel[rows], self.dist[rows]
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

    def reuse(self, slots: np.ndarray, within: float) -> tuple[np.ndarray, list[ClosestPoints]]:
        """The records' results closer than ``within``: distances and closest points."""
        near = slots[self.dist[slots] < within]
        out = []
        n = len(self.paths)
        for s in near.tolist():
            cp = self.cp[s]
            if cp is None:  # the arrays are copies: the records change in place later
                k = int(self.key[s])
                (pa, pb, normal), (la, lb, _) = self.world[s].copy(), self.local[s].copy()
                cp = ClosestPoints(
                    self.paths[k // n], self.paths[k % n], float(self.dist[s]), pa, pb,
                    normal, la, lb,
                )  # fmt: skip
                self.cp[s] = cp
            out.append(cp)
        return self.dist[near], out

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
    ) -> list[ClosestPoints]:
        """Record new results of the pairs (ii, jj) (their records ``slots``; rows of
        ``rel`` that are NaN keep the record's relative pose, rows not ``exact`` drop the
        record) and return the closest points of those closer than ``within``, in order.
        ``local`` and ``world`` must be fresh arrays: the results keep views of them."""
        near = np.nonzero(exact & (dist < within))[0]
        paths = self.paths
        rows = (local[:, 0], local[:, 1], world[:, 0], world[:, 1], world[:, 2])
        la, lb, pa, pb, normal = (list(a) for a in rows)
        cps = [
            ClosestPoints(paths[i], paths[j], d, pa[k], pb[k], normal[k], la[k], lb[k])
            for i, j, d, k in zip(
                ii[near].tolist(), jj[near].tolist(), dist[near].tolist(), near.tolist(),
                strict=True,
            )
        ]  # fmt: skip
        hit = slots >= 0
        kept = hit & exact
        s = slots[kept]
        self.stamp[s, 0], self.stamp[s, 1] = stamps[ii[kept]], stamps[jj[kept]]
        new_rel = kept & ~np.isnan(rel[:, 0, 0])
        self.rel[slots[new_rel]] = rel[new_rel]
        self.dist[s], self.local[s], self.world[s] = dist[kept], local[kept], world[kept]
        for r in s.tolist():
            self.cp[r] = None
        for k, cp in zip(near.tolist(), cps, strict=True):
            if hit[k]:
                self.cp[int(slots[k])] = cp
        gone = slots[hit & ~exact]  # only known to be farther than within: no result
        self.stamp[gone], self.rel[gone] = -1, np.nan
        add = np.nonzero(~hit & exact)[0]
        if len(add):
            made: dict[int, ClosestPoints] = dict(zip(near.tolist(), cps, strict=True))
            before = len(self.key)
            self.key = np.concatenate([self.key, ii[add].astype(np.int64) * len(paths) + jj[add]])
            stamp = np.stack([stamps[ii[add]], stamps[jj[add]]], axis=1)
            self.stamp = np.concatenate([self.stamp, stamp])
            self.rel = np.concatenate([self.rel, rel[add]])
            self.dist = np.concatenate([self.dist, dist[add]])
            self.local = np.concatenate([self.local, local[add]])
            self.world = np.concatenate([self.world, world[add]])
            self.cp.extend(made.get(k) for k in add.tolist())
            self._select(np.arange(before + len(add)), self.key)
        return cps
