"""The poses of every frame below a model path, compiled into one function."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal

import numpy as np

from .. import math as km
from ..model import Model, Path, PathLike
from ._connect import frames
from ._types import Frame

__all__ = ["FramePoses"]


class FramePoses:
    """T_root_frame of every frame (and rigid body) at or below ``root`` of ``model``.

    The frames whose pose depends on symbols are evaluated by one compiled function of
    :attr:`symbols` (sorted by name); the others are constant. Unlike
    :class:`ForwardKinematics` this covers any model, not one articulated object: several
    objects, free frames, base joints. Build a new one after the model changes.
    """

    def __init__(
        self, model: Model, root: PathLike = "", *, backend: Literal["casadi", "c"] = "casadi"
    ) -> None:
        self.root = Path(root)
        found = frames(model, self.root) if (not self.root or model.has(self.root)) else {}
        #: The frames by path, as they were in the model.
        self.frames: dict[Path, Frame] = found
        self.static: dict[Path, np.ndarray] = {}
        dynamic: list[tuple[Path, Any]] = []
        used: set[km.Symbol] = set()
        for path, frame in found.items():
            symbols = frame.symbols
            if symbols:
                dynamic.append((path, frame.pose))
                used |= symbols
            else:
                self.static[path] = _numeric(frame.pose)
        self.dynamic: tuple[Path, ...] = tuple(p for p, _ in dynamic)
        #: The symbols the poses depend on, sorted by name (the argument order).
        self.symbols: tuple[km.Symbol, ...] = tuple(sorted(used, key=lambda s: s.name))
        self._function = (
            km.compile([e for _, e in dynamic], self.symbols, backend=backend) if dynamic else None
        )

    def vector(self, values: Mapping[km.Symbol, float]) -> np.ndarray:
        """The argument vector from {symbol: value}; symbols not given are 0."""
        return np.array([float(values.get(s, 0.0)) for s in self.symbols])

    def dynamic_poses(self, q: Any) -> np.ndarray:
        """(len(dynamic), 4, 4) poses of the moving frames for the argument vector ``q``."""
        if self._function is None:
            return np.zeros((0, 4, 4))
        return np.asarray(self._function(np.asarray(q, dtype=float))).reshape(-1, 4, 4)

    def __call__(self, values: Mapping[km.Symbol, float]) -> dict[Path, np.ndarray]:
        """{frame path: T_root_frame} for the configuration ``values``."""
        out = dict(self.static)
        out.update(zip(self.dynamic, self.dynamic_poses(self.vector(values)), strict=True))
        return out


def _numeric(pose: Any) -> np.ndarray:
    if km.is_symbolic(pose):
        return km.as_expr(pose).to_numpy().astype(float)
    return np.asarray(pose, dtype=float)
