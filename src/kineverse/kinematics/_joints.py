"""Joints: how a child frame moves relative to its parent.

A joint is data stored in the model (``<object>/joints/<name>``). Its transform is
``T_parent_child = origin · motion(q)``; its limits become the constraints it carries
(``<joint>/constraints/<kind>``), which the model indexes. The :class:`Connect` operation
applies a joint to a child frame. A new joint type implements :meth:`Joint.motion` (and
:meth:`Joint.dofs` / :meth:`Joint.limit_constraints` if it has degrees of freedom).

The DoF symbols of a one-DoF joint are ``Position(<joint path>)``; multi-DoF joints use
``<joint path>/<coordinate>`` (``x``, ``y``, ``theta``, ``rx`` ...).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from .. import math as km
from ..errors import KineverseError
from ..math._axis import axis_factors, axis_transforms
from ..model import DEFAULT_REGISTRY, PATH_METADATA, Constraint, Path

__all__ = [
    "BallJoint",
    "ContinuousJoint",
    "FixedJoint",
    "FloatingJoint",
    "Joint",
    "Limits",
    "Mimic",
    "PlanarJoint",
    "PrismaticJoint",
    "RevoluteJoint",
    "ScrewJoint",
]


@dataclass(frozen=True)
class Limits:
    """Joint limits as URDF states them: position [lower, upper] (m or rad), ``velocity``
    and ``effort`` magnitudes, and the safety controller's soft position limits. None: no
    limit."""

    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None
    effort: float | None = None
    soft_lower: float | None = None
    soft_upper: float | None = None


@dataclass(frozen=True)
class Mimic:
    """This joint's position is ``multiplier · q(joint) + offset`` (``joint``: its path)."""

    joint: str = field(metadata=PATH_METADATA)
    multiplier: float = 1.0
    offset: float = 0.0


def _unit(axis: Any, owner: str) -> tuple[float, float, float]:
    if type(axis) is tuple and len(axis) == 3 and all(type(v) is float for v in axis):
        n = math.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
        if n == 1.0:  # a URDF's axes arrive normalised
            return axis
    a = np.asarray(axis, dtype=float).reshape(-1)
    n = float(np.linalg.norm(a)) if a.shape == (3,) else 0.0
    if not np.isfinite(n) or n < 1e-12:
        raise KineverseError(f"{owner}: axis must be a non-zero 3-vector, got {axis!r}")
    return tuple(float(v) for v in a / n)  # type: ignore[return-value]


@dataclass(frozen=True, eq=False)
class Joint:
    """Base of all joints: ``name`` (its model path, also its DoF name), the ``parent`` and
    ``child`` frame paths and ``origin`` = T_parent_joint (a 4×4 array)."""

    name: str = field(metadata=PATH_METADATA)
    parent: Path
    child: Path
    origin: Any = field(default_factory=lambda: np.eye(4))
    constraints: dict[str, Constraint] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "parent", Path(self.parent))
        object.__setattr__(self, "child", Path(self.child))
        object.__setattr__(self, "constraints", self.limit_constraints())

    # -- the seams a joint type implements ------------------------------------------------------
    def motion(self) -> Any:
        """T_joint_child as a function of the DoF symbols (identity for a fixed joint)."""
        return np.eye(4)

    def dofs(self) -> tuple[km.Symbol, ...]:
        """The joint's own position symbols (none for fixed and mimic joints)."""
        return ()

    def limit_constraints(self) -> dict[str, Constraint]:
        """The constraints this joint's limits impose."""
        return {}

    # -- derived -----------------------------------------------------------------------------
    def transform(self) -> Any:
        """T_parent_child = origin · motion (made once: a joint is immutable)."""
        found = self.__dict__.get("_transform")
        if found is None:
            kind = _axis_motion(self)
            if kind is None:
                found = self.origin @ self.motion()
            else:  # one expression from the numeric factors (see kineverse.math._axis)
                factors = axis_factors(kind, self.origin, self.axis)  # type: ignore[attr-defined]
                found = axis_transforms(kind, [factors], [self.position])[0]  # type: ignore[attr-defined]
            object.__setattr__(self, "_transform", found)
        return found

    def symbol(self, coordinate: str | None = None, order: int = 0) -> km.Symbol:
        """The symbol of this joint's DoF (or of one ``coordinate`` of a multi-DoF joint)."""
        dof = self.name if coordinate is None else f"{self.name}/{coordinate}"
        return km.Symbol.of(dof, order)


@dataclass(frozen=True, eq=False)
class FixedJoint(Joint):
    """No motion: the child is rigidly attached."""


def _bounded(lo: float | None, hi: float | None, expr: Any) -> Constraint | None:
    if lo is None and hi is None:
        return None
    return Constraint(-np.inf if lo is None else lo, np.inf if hi is None else hi, expr)


@dataclass(frozen=True, eq=False)
class _AxisJoint(Joint):
    """A one-DoF joint along or about ``axis`` (in the joint frame), optionally mimicking."""

    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    limits: Limits = field(default_factory=Limits)
    mimic: Mimic | None = None
    has_position_limits = True
    #: the motion about or along ``axis`` (see :func:`prepare_transforms`)
    axis_motion: ClassVar[str | None] = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "axis", _unit(self.axis, f"joint {self.name}"))
        super().__post_init__()

    @property
    def position(self) -> Any:
        """q, or ``multiplier · q(mimicked) + offset`` for a mimic joint."""
        if self.mimic is None:
            return self.symbol()
        return self.mimic.multiplier * km.Position(self.mimic.joint) + self.mimic.offset

    def dofs(self) -> tuple[km.Symbol, ...]:
        return () if self.mimic is not None else (self.symbol(),)

    def limit_constraints(self) -> dict[str, Constraint]:
        # A mimic joint's limits are data only: as constraints they would restrict the
        # mimicked joint (with multiplier −1 they could even contradict its own limits).
        if self.mimic is not None:
            return {}
        q, lim = self.symbol(), self.limits
        found = {
            "position": _bounded(lim.lower, lim.upper, q) if self.has_position_limits else None,
            "velocity": None
            if lim.velocity is None
            else _bounded(-lim.velocity, lim.velocity, q.derivative()),
            "soft_position": _bounded(lim.soft_lower, lim.soft_upper, q),
        }
        return {k: c for k, c in found.items() if c is not None}


@dataclass(frozen=True, eq=False)
class RevoluteJoint(_AxisJoint):
    """Rotation by q about ``axis``."""

    axis_motion = "rotation"

    def motion(self) -> Any:
        return km.axis_angle(self.axis, self.position)


@dataclass(frozen=True, eq=False)
class ContinuousJoint(RevoluteJoint):
    """An unlimited revolute joint (velocity and soft limits still apply)."""

    has_position_limits = False


@dataclass(frozen=True, eq=False)
class PrismaticJoint(_AxisJoint):
    """Translation by q along ``axis``."""

    axis_motion = "translation"

    def motion(self) -> Any:
        q = self.position
        return km.translation(self.axis[0] * q, self.axis[1] * q, self.axis[2] * q)


@dataclass(frozen=True, eq=False)
class ScrewJoint(_AxisJoint):
    """Rotation by q about ``axis`` with translation ``pitch · q`` along it [m/rad]."""

    pitch: float = 0.0

    def motion(self) -> Any:
        q = self.position
        d = self.pitch * q
        return km.translation(self.axis[0] * d, self.axis[1] * d, self.axis[2] * d) @ km.axis_angle(
            self.axis, q
        )


@dataclass(frozen=True, eq=False)
class PlanarJoint(Joint):
    """Motion in the plane perpendicular to ``axis``: translation (x, y) in the plane, then
    rotation θ about the axis. For the default axis z the plane axes are x and y."""

    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "axis", _unit(self.axis, f"joint {self.name}"))
        super().__post_init__()

    def plane_axes(self) -> tuple[np.ndarray, np.ndarray]:
        a = np.array(self.axis)
        e = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = e - (e @ a) * a
        u /= np.linalg.norm(u)
        return u, np.cross(a, u)

    def dofs(self) -> tuple[km.Symbol, ...]:
        return tuple(self.symbol(c) for c in ("x", "y", "theta"))

    def motion(self) -> Any:
        x, y, theta = self.dofs()
        u, v = self.plane_axes()
        p = [u[i] * x + v[i] * y for i in range(3)]
        return km.translation(*p) @ km.axis_angle(self.axis, theta)


@dataclass(frozen=True, eq=False)
class FloatingJoint(Joint):
    """Six DoF: translation (x, y, z), then rotation by the rotation vector (rx, ry, rz)."""

    def dofs(self) -> tuple[km.Symbol, ...]:
        return tuple(self.symbol(c) for c in ("x", "y", "z", "rx", "ry", "rz"))

    def motion(self) -> Any:
        x, y, z, rx, ry, rz = self.dofs()
        return km.translation(x, y, z) @ km.rotation_vector(rx, ry, rz)


@dataclass(frozen=True, eq=False)
class BallJoint(Joint):
    """Three rotational DoF (rotation vector rx, ry, rz); ``cone_limit`` [rad] bounds the
    angle between the child's and the joint frame's z axes (constraint ``cone``)."""

    cone_limit: float | None = None

    def dofs(self) -> tuple[km.Symbol, ...]:
        return tuple(self.symbol(c) for c in ("rx", "ry", "rz"))

    def motion(self) -> Any:
        return km.rotation_vector(*self.dofs())

    def limit_constraints(self) -> dict[str, Constraint]:
        if self.cone_limit is None:
            return {}
        # the child's z axis in the joint frame is column 2; its z component is cos(angle)
        return {"cone": Constraint(float(np.cos(self.cone_limit)), 1.0, self.motion()[2, 2])}


def _axis_motion(joint: Joint) -> str | None:
    """ "rotation" or "translation" if ``joint``'s transform is built from numeric factors:
    a revolute or prismatic motion (not overridden) and a numeric origin."""
    kind = getattr(type(joint), "axis_motion", None)
    if kind is None or type(joint).motion is not _MOTIONS[kind]:
        return None
    origin = joint.origin
    if not isinstance(origin, np.ndarray) or origin.shape != (4, 4) or origin.dtype != float:
        return None
    return kind


def prepare_transforms(joints: Iterable[Joint]) -> None:
    """Make the transforms of many joints at once (a URDF's): the same expressions as
    :meth:`Joint.transform` makes one by one, in a few CasADi calls for all of them."""
    groups: dict[str, list[Joint]] = {}
    for joint in joints:
        kind = _axis_motion(joint)
        if kind is not None and "_transform" not in joint.__dict__:
            groups.setdefault(kind, []).append(joint)
    for kind, members in groups.items():
        factors = [axis_factors(kind, j.origin, j.axis) for j in members]  # type: ignore[attr-defined]
        angles = [j.position for j in members]  # type: ignore[attr-defined]
        for joint, transform in zip(members, axis_transforms(kind, factors, angles), strict=True):
            object.__setattr__(joint, "_transform", transform)


_MOTIONS = {"rotation": RevoluteJoint.motion, "translation": PrismaticJoint.motion}

for _cls in (
    Limits,
    Mimic,
    FixedJoint,
    RevoluteJoint,
    ContinuousJoint,
    PrismaticJoint,
    ScrewJoint,
    PlanarJoint,
    FloatingJoint,
    BallJoint,
):
    DEFAULT_REGISTRY.add_type(_cls)
