"""The mobile-base joints of the thesis: omnidirectional and differential drive."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .. import math as km
from ..model import DEFAULT_REGISTRY, PATH_METADATA, Constraint
from ._joints import Joint

__all__ = ["DiffDriveJoint", "OmniBaseJoint"]


@dataclass(frozen=True, eq=False)
class OmniBaseJoint(Joint):
    """An omnidirectional base on the floor: T(x, y, 0)·Rz(θ).

    ``linear_speed`` [m/s] bounds ẋ² + ẏ² ≤ v² (smooth and well defined at every pose,
    unlike a bound on the norm, whose gradient is undefined at rest); ``angular_speed``
    [rad/s] bounds |θ̇|.
    """

    linear_speed: float | None = None
    angular_speed: float | None = None

    def dofs(self) -> tuple[km.Symbol, ...]:
        return tuple(self.symbol(c) for c in ("x", "y", "theta"))

    def motion(self) -> Any:
        x, y, theta = self.dofs()
        return km.translation(x, y, 0) @ km.rotation_z(theta)

    def limit_constraints(self) -> dict[str, Constraint]:
        x, y, theta = (s.derivative() for s in self.dofs())
        found = {}
        if self.linear_speed is not None:
            found["linear_speed"] = Constraint(0.0, self.linear_speed**2, x * x + y * y)
        if self.angular_speed is not None:
            found["angular_speed"] = Constraint(-self.angular_speed, self.angular_speed, theta)
        return found


@dataclass(frozen=True, eq=False)
class DiffDriveJoint(Joint):
    """A differential-drive base: T(x, y, 0)·Rz(θ) driven by two wheels.

    The pose coordinates carry augmented gradients with the wheel velocities ω_l, ω_r
    (``symbol("wheel_left", 1)``, ``symbol("wheel_right", 1)``) as extra entries:
    ẋ = r/2 (ω_l + ω_r) cos θ, ẏ = r/2 (ω_l + ω_r) sin θ, θ̇ = r/L (ω_r − ω_l), with
    ``wheel_radius`` r and ``wheel_separation`` L [m]. ``wheel_speed`` [rad/s] bounds
    both wheel velocities. With ``wheel_joints`` (the model paths of the robot's own
    (left, right) wheel joints, see :func:`find_wheels`) their velocities drive the base,
    so commanding them also turns the wheel links.
    """

    wheel_radius: float = 0.05
    wheel_separation: float = 0.4
    wheel_speed: float | None = None
    wheel_joints: tuple[str, str] | None = field(default=None, metadata=PATH_METADATA)

    def __post_init__(self) -> None:
        if self.wheel_joints is not None:
            object.__setattr__(self, "wheel_joints", tuple(str(j) for j in self.wheel_joints))
        super().__post_init__()

    def dofs(self) -> tuple[km.Symbol, ...]:
        return tuple(self.symbol(c) for c in ("x", "y", "theta"))

    @property
    def wheels(self) -> tuple[km.Symbol, km.Symbol]:
        """The (left, right) wheel velocity symbols."""
        if self.wheel_joints is not None:
            return km.Velocity(self.wheel_joints[0]), km.Velocity(self.wheel_joints[1])
        return self.symbol("wheel_left", 1), self.symbol("wheel_right", 1)

    def coordinates(self) -> tuple[km.Expr, km.Expr, km.Expr]:
        """x, y, θ with the wheel entries in their gradients."""
        x, y, theta = self.dofs()
        wl, wr = self.wheels
        half, turn = self.wheel_radius / 2, self.wheel_radius / self.wheel_separation
        c, s = km.cos(theta), km.sin(theta)
        return (
            km.augment(x, {wl: half * c, wr: half * c}),
            km.augment(y, {wl: half * s, wr: half * s}),
            km.augment(theta, {wl: -turn, wr: turn}),
        )

    def motion(self) -> Any:
        x, y, theta = self.coordinates()
        return km.translation(x, y, 0) @ km.rotation_z(theta)

    def limit_constraints(self) -> dict[str, Constraint]:
        if self.wheel_speed is None:
            return {}
        return {
            f"wheel_{side}": Constraint(-self.wheel_speed, self.wheel_speed, w)
            for side, w in zip(("left", "right"), self.wheels, strict=True)
        }


for _cls in (OmniBaseJoint, DiffDriveJoint):
    DEFAULT_REGISTRY.add_type(_cls)
