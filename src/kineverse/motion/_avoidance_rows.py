"""The row candidates of collision avoidance: each pair's witness points, the witness
points it had in recent cycles, and the robot side's vertices close to the witness plane."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from ..model import Path

__all__ = ["RowCandidates"]


class RowCandidates:
    """Row candidates for the pairs of one cycle (see :meth:`__call__`).

    Args:
        scene: the collision scene (its ``vertices(body)``).
        bodies: the robot bodies (the side whose vertices get rows).
        witnesses: how many witness point pairs per body pair (the current one and the
            most recent other ones).
        vertex_rows: how many of the robot side's vertices per pair.
        band: vertices farther than this above the pair's distance get no row [m].
    """

    def __init__(
        self,
        scene: Any,
        bodies: Iterable[Path],
        *,
        witnesses: int = 3,
        vertex_rows: int = 4,
        band: float = 0.005,
    ) -> None:
        self.scene = scene
        self.witnesses, self.vertex_rows, self.band = witnesses, vertex_rows, band
        found = {b: np.asarray(scene.vertices(b), dtype=float) for b in bodies}
        found = {b: v for b, v in found.items() if len(v)}
        self._slot = {b: i for i, b in enumerate(found)}
        size = max((len(v) for v in found.values()), default=1)
        self._vertices = np.full((len(found), size, 3), np.nan)  # NaN: padding
        for b, v in found.items():
            self._vertices[self._slot[b], : len(v)] = v
        self._paths: list[Path] | None = None
        self._slot_of = np.zeros(0, dtype=int)
        self._memory: tuple[np.ndarray, np.ndarray, np.ndarray]
        self.forget()

    def __call__(
        self, pairs: Any, T_a: np.ndarray, T_b: np.ndarray
    ) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
        """The row candidates of ``pairs`` (the scene's ``PairArrays``; ``T_a``/``T_b``:
        the poses of their bodies): (pair index, l_a, l_b, world normal) and their
        distances along the normal — each pair's witness points, its remembered other
        ones (carried with the bodies, measured along the carried normal), and the robot
        side's vertices nearest to the plane through the other side's witness point
        normal to n (a vertex's height above that plane; below the distance of the
        vertex to a convex other side). Updates the memory."""
        if pairs.paths is not self._paths:  # the scene's bodies changed: renumber
            self._paths = pairs.paths
            self._slot_of = np.array([self._slot.get(p, -1) for p in pairs.paths], dtype=int)
            self.forget()
        la, lb, normal, distance = pairs.local_a, pairs.local_b, pairs.normal, pairs.distance
        keys = pairs.first * len(pairs.paths) + pairs.second
        parts: list[tuple[np.ndarray, ...]] = [(np.arange(len(keys)), la, lb, normal, distance)]
        parts.append(self._remembered(keys, la, lb, normal, T_a, T_b))
        slot_a, slot_b = self._slot_of[pairs.first], self._slot_of[pairs.second]
        if self.vertex_rows and len(self._vertices):
            on_a = slot_a >= 0
            on_b = ~on_a & (slot_b >= 0)
            geometry = (la, lb, normal, distance, T_a, T_b)
            parts.append(self._vertex_rows(True, on_a, slot_a, *geometry))
            parts.append(self._vertex_rows(False, on_b, slot_b, *geometry))
        joined = [np.concatenate([p[i] for p in parts]) for i in range(5)]
        return (joined[0], joined[1], joined[2], joined[3]), joined[4]

    def _vertex_rows(
        self,
        a_side: bool,
        use: np.ndarray,
        slot: np.ndarray,
        la: np.ndarray,
        lb: np.ndarray,
        normal: np.ndarray,
        distance: np.ndarray,
        T_a: np.ndarray,
        T_b: np.ndarray,
    ) -> tuple[np.ndarray, ...]:
        """Rows for the vertices of the robot body on side a (``a_side``; ``slot``: its
        vertex slot) or b of the pairs ``use``."""
        k = np.nonzero(use)[0]
        if not len(k):
            return _empty()
        T_own, T_other = (T_a[k], T_b[k]) if a_side else (T_b[k], T_a[k])
        l_own, l_other = (la[k], lb[k]) if a_side else (lb[k], la[k])
        n = normal[k] if a_side else -normal[k]  # towards the robot side
        R = T_own[:, :3, :3]
        other = np.einsum("kij,kj->ki", T_other[:, :3, :3], l_other) + T_other[:, :3, 3]
        n_own = np.einsum("kji,kj->ki", R, n)  # Rᵀ n
        q = np.einsum("kji,kj->ki", R, other - T_own[:, :3, 3])  # the plane's point
        V = self._vertices[slot[k]]  # (k, V, 3)
        h = np.einsum("kvi,ki->kv", V, n_own) - np.einsum("ki,ki->k", q, n_own)[:, None]
        offset = V - l_own[:, None]
        apart = np.einsum("kvi,kvi->kv", offset, offset) > 1e-6  # not the witness itself
        ok = apart & (h < distance[k, None] + self.band)  # NaN padding is never ok
        h = np.where(ok, h, np.inf)
        best = np.argsort(h, axis=1, kind="stable")[:, : self.vertex_rows]
        chosen = np.take_along_axis(h, best, axis=1)
        row, col = np.nonzero(np.isfinite(chosen))
        pk, vk = k[row], best[row, col]
        vertex = V[row, vk]
        la_rows = vertex if a_side else la[pk]
        lb_rows = lb[pk] if a_side else vertex
        return pk, la_rows, lb_rows, normal[pk], chosen[row, col]

    def _remembered(
        self,
        keys: np.ndarray,
        la: np.ndarray,
        lb: np.ndarray,
        normal: np.ndarray,
        T_a: np.ndarray,
        T_b: np.ndarray,
    ) -> tuple[np.ndarray, ...]:
        """The remembered other witness points of each pair (more than 1 mm apart on a
        body from the current ones), most recent first; the memory moves on: each pair's
        current witness points, then its remembered ones, up to :attr:`witnesses`."""
        normal_a = np.einsum("kji,kj->ki", T_a[:, :3, :3], normal)  # Rᵀ n
        current = np.concatenate([la, lb, normal_a], axis=1)  # (k, 9)
        previous_keys, rows, _ = self._memory
        o = np.zeros(0, dtype=int)
        if len(previous_keys) and len(keys):
            by_key = np.argsort(keys)
            at = np.minimum(np.searchsorted(keys[by_key], previous_keys), len(keys) - 1)
            found = keys[by_key][at] == previous_keys
            o, rows = by_key[at][found], rows[found]
            moved = rows - current[o]
            other = np.maximum(np.abs(moved[:, :3]).max(1), np.abs(moved[:, 3:6]).max(1)) > 1e-3
            o, rows = o[other], rows[other]
            order = np.argsort(o, kind="stable")  # per pair, most recent first
            o, rows = o[order], rows[order]
            keep = np.arange(len(o)) - np.searchsorted(o, o) < self.witnesses - 1
            o, rows = o[keep], rows[keep]
        owner = np.concatenate([np.arange(len(keys)), o])
        self._memory = (keys[owner], np.concatenate([current, rows if len(o) else rows[:0]]), owner)
        if not len(o):
            return _empty()
        mla, mlb, mna = rows[:, :3], rows[:, 3:6], rows[:, 6:]
        Ra, Rb = T_a[o, :3, :3], T_b[o, :3, :3]
        mn = np.einsum("kij,kj->ki", Ra, mna)
        gap = np.einsum("kij,kj->ki", Ra, mla) + T_a[o, :3, 3]
        gap -= np.einsum("kij,kj->ki", Rb, mlb) + T_b[o, :3, 3]
        return o, mla, mlb, mn, np.einsum("ki,ki->k", mn, gap)

    def forget(self) -> None:
        """Forget every remembered witness point."""
        self._memory = (np.zeros(0, dtype=np.int64), np.zeros((0, 9)), np.zeros(0, dtype=int))


def _empty() -> tuple[np.ndarray, ...]:
    three = np.zeros((0, 3))
    return np.zeros(0, dtype=int), three, three, three, np.zeros(0)
