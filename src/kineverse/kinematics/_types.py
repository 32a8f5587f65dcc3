"""Kinematic data types stored in the model: geometry, frames, rigid bodies, articulated
objects. All are frozen dataclasses registered for persistence."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import math as km
from ..errors import GeometryError
from ..model import DEFAULT_REGISTRY, Path

__all__ = [
    "ArticulatedObject",
    "Box",
    "Capsule",
    "Cylinder",
    "Frame",
    "Geometry",
    "Inertial",
    "Mesh",
    "RigidBody",
    "Shape",
    "Sphere",
]


_HUGE = 2**1024  # above every finite float; an int beyond it would overflow as a float


def _positive(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (type(value) is float and 0.0 < value < math.inf) and not (
            isinstance(value, (int, float)) and 0 < value < _HUGE
        ):
            raise GeometryError(f"{owner}: {name} must be a positive number, got {value!r}")


class Geometry:
    """Base of the geometric primitives."""


@dataclass(frozen=True)
class Box(Geometry):
    """An axis-aligned box centred at its origin; ``size`` = (x, y, z) edge lengths [m]."""

    size: tuple[float, float, float]

    def __post_init__(self) -> None:
        size = tuple(float(v) for v in self.size)
        object.__setattr__(self, "size", size)
        if len(size) != 3 or not all(0.0 < v < math.inf for v in size):
            _positive("box", **dict(zip("xyz", size, strict=True)))


@dataclass(frozen=True)
class Cylinder(Geometry):
    """A cylinder along its z axis, centred at its origin [m]."""

    radius: float
    length: float

    def __post_init__(self) -> None:
        _positive("cylinder", radius=self.radius, length=self.length)


@dataclass(frozen=True)
class Capsule(Geometry):
    """A capsule along its z axis: a cylinder of ``length`` with hemispherical caps [m]."""

    radius: float
    length: float

    def __post_init__(self) -> None:
        _positive("capsule", radius=self.radius, length=self.length)


@dataclass(frozen=True)
class Sphere(Geometry):
    """A sphere centred at its origin [m]."""

    radius: float

    def __post_init__(self) -> None:
        _positive("sphere", radius=self.radius)


@dataclass(frozen=True)
class Mesh(Geometry):
    """A mesh file (``filename``: resolved local path; ``uri``: as written in the source)."""

    filename: str
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    uri: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "scale", tuple(float(v) for v in self.scale))
        if len(self.scale) != 3:
            raise GeometryError(f"mesh {self.uri or self.filename}: scale needs 3 numbers")


@dataclass(frozen=True, eq=False)
class Shape:
    """A geometry placed in a link: ``T_link_shape`` is its pose in the link frame."""

    geometry: Geometry
    T_link_shape: np.ndarray = field(default_factory=lambda: np.eye(4))
    name: str = ""


@dataclass(frozen=True, eq=False)
class Inertial:
    """Mass [kg], centre-of-mass frame ``T_link_com`` and inertia (ixx ixy ixz iyy iyz izz)
    [kg m²] about the centre of mass."""

    mass: float
    T_link_com: np.ndarray = field(default_factory=lambda: np.eye(4))
    inertia: tuple[float, float, float, float, float, float] = (0.0,) * 6


@dataclass(frozen=True, eq=False)
class Frame:
    """A coordinate frame: ``parent`` frame path (None for a root), ``T_parent_frame`` and
    ``pose`` = T_root_frame, the pose in the model's root frame (expressions)."""

    parent: Path | None = None
    T_parent_frame: Any = field(default_factory=lambda: np.eye(4))
    pose: Any = field(default_factory=lambda: np.eye(4))

    @property
    def symbols(self) -> frozenset[km.Symbol]:
        """The symbols the pose depends on."""
        return km.free_symbols(self.pose) if km.is_symbolic(self.pose) else frozenset()


@dataclass(frozen=True, eq=False)
class RigidBody(Frame):
    """A frame with geometry (visual and collision shapes) and optional inertia."""

    visuals: tuple[Shape, ...] = ()
    collisions: tuple[Shape, ...] = ()
    inertial: Inertial | None = None


@dataclass(frozen=True, eq=False)
class ArticulatedObject:
    """A named group of links and joints (a robot, a kitchen); its ``root`` link name."""

    name: str
    links: dict[str, RigidBody] = field(default_factory=dict)
    joints: dict[str, Any] = field(default_factory=dict)
    root: str = ""


for _cls in (
    Box,
    Capsule,
    Cylinder,
    Sphere,
    Mesh,
    Shape,
    Inertial,
    Frame,
    RigidBody,
    ArticulatedObject,
):
    DEFAULT_REGISTRY.add_type(_cls)
