"""The scene's broad phase: bodies in a fixed order, their bounding volumes updated for the
bodies that moved, and a vectorised box test over cached sets of allowed pairs."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..model import Path
from ._pairs import Boxes, Layout

if TYPE_CHECKING:
    from ._subworld import Body

__all__ = ["Index"]


@dataclass
class Index:
    """The scene's bodies in a fixed order, the pairs never queried (``skip``: itself,
    the kinematic parent, user exclusions), the pairs the collision rules skip
    (``rules``), each object's shape pose and local box; and the current poses and world
    bounding volumes (:meth:`refresh`)."""

    layout: Layout
    entries: list[Body]
    where: dict[Path, int]
    skip: np.ndarray
    rules: np.ndarray
    owner: np.ndarray  # body index of each object
    T_shape: np.ndarray  # (objects, 4, 4): T_body_shape
    centre: np.ndarray  # (objects, 3): local AABB centre, in the shape's frame
    half: np.ndarray  # (objects, 3): local AABB half extents
    radius: np.ndarray  # (objects,): radius of the sphere around the local AABB
    reach: np.ndarray = field(init=False)  # (bodies,): radius around the origin holding all
    stamps: np.ndarray = field(init=False)
    T: np.ndarray = field(init=False)  # (bodies, 4, 4): T_world_body
    boxes: Boxes = field(init=False)  # world bounding volumes per object
    lo: np.ndarray = field(init=False)  # (bodies, 3): world box per body
    hi: np.ndarray = field(init=False)
    _sets: dict[tuple, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n, objects = len(self.entries), len(self.owner)
        self.stamps = np.full(n, -1, dtype=np.int64)
        self.T = np.zeros((n, 4, 4))
        self.boxes = Boxes(np.zeros((objects, 3)), np.zeros((objects, 3)), self.radius)
        self.lo, self.hi = np.zeros((n, 3)), np.zeros((n, 3))
        centre = np.einsum("kij,kj->ki", self.T_shape[:, :3, :3], self.centre)
        centre += self.T_shape[:, :3, 3]  # each object's box centre in its body's frame
        self.reach = np.zeros(n)
        np.maximum.at(self.reach, self.owner, np.linalg.norm(centre, axis=1) + self.radius)

    @property
    def paths(self) -> list[Path]:
        return self.layout.paths

    def refresh(self) -> None:
        """Take the bodies' current poses; recompute the bounding volumes of those that
        moved (the local box rotated: centre R c + t, half extents |R| h, a superset of
        coal's own box; the sphere around the local box)."""
        stamps = np.array([e.stamp for e in self.entries], dtype=np.int64)
        moved = np.nonzero(stamps != self.stamps)[0]
        if not len(moved):
            return
        self.stamps = stamps
        entries = self.entries
        self.T[moved] = np.stack([entries[i].T_world_body for i in moved.tolist()])
        mask = np.zeros(len(stamps), dtype=bool)
        mask[moved] = True
        o = np.nonzero(mask[self.owner])[0]  # their objects, body after body
        if not len(o):
            return
        T_body = self.T[self.owner[o]]
        R = T_body[:, :3, :3] @ self.T_shape[o, :3, :3]  # (matmul: faster than einsum)
        t = np.einsum("kij,kj->ki", T_body[:, :3, :3], self.T_shape[o, :3, 3]) + T_body[:, :3, 3]
        centre = np.einsum("kij,kj->ki", R, self.centre[o]) + t
        half = np.einsum("kij,kj->ki", np.abs(R), self.half[o])
        self.boxes.centre[o], self.boxes.half[o] = centre, half
        counts = self.layout.counts[moved]
        starts = np.cumsum(counts) - counts
        self.lo[moved] = np.minimum.reduceat(centre - half, starts)  # per body, over its shapes
        self.hi[moved] = np.maximum.reduceat(centre + half, starts)

    def near(
        self, distance: float, key: tuple, allowed: Callable[[], np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray]:
        """The pairs (ii, jj) of the allowed set ``key`` (``allowed()`` makes its (n, n)
        mask the first time; pairs i < j) whose world boxes are closer than ``distance``
        (Euclidean box distance)."""
        found = self._sets.get(key)
        if found is None:
            if len(self._sets) > 64:
                self._sets.clear()
            ii, jj = np.nonzero(np.triu(allowed(), k=1))
            found = self._sets[key] = (ii, jj)
        ii, jj = found
        gap = np.maximum(self.lo[ii] - self.hi[jj], self.lo[jj] - self.hi[ii])
        np.maximum(gap, 0.0, out=gap)
        keep = np.einsum("ki,ki->k", gap, gap) < distance * distance
        return ii[keep], jj[keep]

    def group(self, prefixes: Sequence[Path]) -> np.ndarray:
        """Which bodies are below one of ``prefixes``."""
        return np.array([any(g.is_prefix_of(p) for g in prefixes) for p in self.paths], bool)
