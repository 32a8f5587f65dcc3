"""Bodies of the scene and the compiled function that moves them."""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import math as km
from ..kinematics import RigidBody
from ..model import Path

if TYPE_CHECKING:
    from ._scene import CollisionScene

__all__ = ["Subworld"]


#: Pose stamps: unique over the process, a new one with every move of a body.
STAMPS = itertools.count(1)


@dataclass(eq=False)
class Body:
    body: RigidBody
    pose: Any  # T_world_body, an expression or a constant array
    objects: list[tuple[Any, np.ndarray]] = field(default_factory=list)  # (coal object, T)
    symbols: frozenset[km.Symbol] = frozenset()
    T_world_body: np.ndarray = field(default_factory=lambda: np.eye(4))
    stamp: int = field(default_factory=lambda: next(STAMPS))  # changes with T_world_body


def set_pose(obj: Any, t: np.ndarray) -> None:
    obj.setRotation(np.ascontiguousarray(t[:3, :3]))
    obj.setTranslation(np.ascontiguousarray(t[:3, 3]))
    obj.computeAABB()


class Subworld:
    """The bodies whose pose depends on some symbols, with their poses in one compiled
    function; :meth:`update` evaluates it once and pushes every pose into coal."""

    def __init__(
        self, scene: CollisionScene, bodies: Sequence[Path], symbols: Sequence[km.Symbol]
    ) -> None:
        self.scene = scene
        self.bodies = tuple(bodies)
        self.symbols = tuple(symbols)
        self._entries = [scene._bodies[b] for b in self.bodies]
        self._objects = [obj for e in self._entries for obj, _ in e.objects]
        counts = [len(e.objects) for e in self._entries]
        self._first = np.concatenate([[0], np.cumsum(counts)]).astype(int).tolist()
        self._depends = np.array(
            [[sym in e.symbols for sym in self.symbols] for e in self._entries], dtype=bool
        ).reshape(len(self._entries), len(self.symbols))
        self._last: np.ndarray | None = None
        self.function = None
        if self._entries:
            placed = [e.pose @ t for e in self._entries for _, t in e.objects]
            # one output array (the compiled function's fastest call): the top 3×4 of
            # every body pose, then of every coal object's pose
            self.function = km.compile(
                [km.as_expr(p)[:3, :] for p in [e.pose for e in self._entries] + placed],
                self.symbols,
                backend=scene.backend,
            )

    def poses(self, out: np.ndarray) -> np.ndarray:
        """The body poses T_world_body (n, 4, 4) from the function's output ``out``
        (…, n + objects, 3, 4)."""
        n = len(self._entries)
        T = np.zeros((*out.shape[:-3], n, 4, 4))
        T[..., :3, :] = out[..., :n, :, :]
        T[..., 3, 3] = 1.0
        return T

    def update(self, state: Mapping[km.Symbol, float] | Sequence[float] | np.ndarray) -> None:
        """Evaluate the poses for ``state`` (a mapping or a vector ordered like
        :attr:`symbols`) and move the coal objects."""
        if self.function is None:
            return
        if isinstance(state, Mapping):
            state = [state.get(s, 0.0) for s in self.symbols]
        values = np.asarray(state, dtype=float)
        out = self.function(values)
        T = self.poses(out)
        placed = out[len(self._entries) :]
        moving = None if self._last is None else self._depends[:, values != self._last].any(1)
        self._last = values.copy()
        if moving is None or moving.all():
            for entry, t in zip(self._entries, T, strict=True):
                entry.T_world_body = t
                entry.stamp = next(STAMPS)
            for obj, t in zip(self._objects, placed, strict=True):
                obj.setRotation(t[:, :3])
                obj.setTranslation(t[:, 3])
                obj.computeAABB()
            return
        # only bodies depending on a changed value: the others keep their pose
        for e in np.nonzero(moving)[0].tolist():
            self._entries[e].T_world_body = T[e]
            self._entries[e].stamp = next(STAMPS)
            for o in range(self._first[e], self._first[e + 1]):
                t = placed[o]
                obj = self._objects[o]
                obj.setRotation(t[:, :3])
                obj.setTranslation(t[:, 3])
                obj.computeAABB()
