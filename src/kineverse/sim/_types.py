"""What the simulation is made of: the MuJoCo joints standing for the model's DoF, the
kinematic base drives, the generated scene, and the layer's error."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from .. import math as km
from ..errors import KineverseError
from ..model import Path

__all__ = ["BaseDrive", "MjcfScene", "SceneChange", "SetupError", "SimJoint", "SimulationError"]


class SimulationError(KineverseError):
    """The model cannot be simulated as asked (an unsupported joint type, an unknown
    object or part, a bad disturbance); the message names it."""


class SetupError(SimulationError):
    """A setup that waiting cannot fix (e.g. no camera link): the message names the
    option to change. ``kineverse sim`` fails at once on it instead of retrying."""


@dataclass(frozen=True)
class SimJoint:
    """A MuJoCo joint standing for one Kineverse DoF (``name`` = the DoF, e.g. the joint's
    path or ``<base>/x``); ``actuated`` robot joints take velocity commands."""

    name: str
    object: Path
    kind: Literal["hinge", "slide"]
    actuated: bool
    lower: float | None = None
    upper: float | None = None
    velocity_limit: float | None = None

    @property
    def symbol(self) -> km.Symbol:
        return km.Position(self.name)


@dataclass(frozen=True)
class BaseDrive:
    """A mobile base moved kinematically from its commands: omni from (ẋ, ẏ, θ̇) in the
    parent frame, differential drive from the wheel velocities (ω_l, ω_r) with radius r
    and separation L. ``dofs`` are the x, y, θ DoF names (also MuJoCo joint names)."""

    joint: str
    object: Path
    kind: Literal["omni", "diff-drive"]
    dofs: tuple[str, str, str]
    wheel_radius: float = 0.0
    wheel_separation: float = 0.0
    linear_speed: float | None = None
    angular_speed: float | None = None
    wheel_speed: float | None = None
    wheels: tuple[str, str] | None = None

    @property
    def inputs(self) -> tuple[str, ...]:
        """The DoF names whose velocities command this base: x, y, θ of an omni base; the
        (left, right) wheels of a diff drive (its URDF wheel joints if it names them)."""
        if self.kind == "omni":
            return self.dofs
        return self.wheels or (f"{self.joint}/wheel_left", f"{self.joint}/wheel_right")


@dataclass
class MjcfScene:
    """The generated MJCF text with its mesh assets and what stands for what."""

    xml: str
    assets: dict[str, bytes]
    joints: dict[str, SimJoint]
    bases: dict[str, BaseDrive]
    robots: tuple[Path, ...]
    objects: tuple[Path, ...]
    mimics: dict[str, tuple[str, float, float]] = field(default_factory=dict)
    skipped_meshes: dict[str, str] = field(default_factory=dict)
    skipped_objects: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class SceneChange:
    """What a rebuilt scene changed at sim ``time``: objects and DoF ``added`` /
    ``removed`` (DoF by name; an object whose joints changed keeps its name)."""

    added: tuple[str, ...]
    removed: tuple[str, ...]
    added_dofs: tuple[str, ...]
    removed_dofs: tuple[str, ...]
    time: float
