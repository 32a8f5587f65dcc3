"""Collision-avoidance settings for controllers that build their own QP."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from .. import math as km
from ..model import PathLike
from ._avoidance import CollisionAvoidance

__all__ = ["AvoidanceOptions"]


@dataclass(frozen=True)
class AvoidanceOptions:
    """Collision avoidance for a controller that builds its own QP (``PushingController(
    avoid=...)``): the robot bodies (default: all the robot's links) keep ``d_min`` from
    every body below ``against``; the other fields are :class:`CollisionAvoidance`'s.
    ``contact_link``: also rows for the controller's contact link (off by default: it must
    reach the object, and closing a drawer takes it flush with the cabinet's front)."""

    against: PathLike | tuple[PathLike, ...]
    bodies: PathLike | tuple[PathLike, ...] | None = None
    d_min: float = 0.02
    query_distance: float = 0.1
    max_rows: int = 16
    weight: float | None = None
    gain: float = 0.5
    max_speed: float = 0.1
    contact_link: bool = False
    ignore: tuple[PathLike, ...] = ()

    def rows(
        self,
        scene: Any,
        controlled: Sequence[km.Symbol],
        robot: PathLike,
        ignore: Iterable[PathLike] = (),
    ) -> CollisionAvoidance:
        """The rows for ``controlled`` velocities (``robot``: the default bodies'
        prefix; ``ignore``: more bodies without rows, e.g. the pushed part)."""
        return CollisionAvoidance(
            scene,
            controlled,
            self.bodies if self.bodies is not None else robot,
            d_min=self.d_min,
            query_distance=self.query_distance,
            max_rows=self.max_rows,
            weight=self.weight,
            gain=self.gain,
            max_speed=self.max_speed,
            ignore=(*self.ignore, *ignore),
            against=self.against,
            name="pushing_avoidance",
        )
