"""The pieces of the generated MJCF: number formatting, placements, inertia, geoms, and
which joints MuJoCo can stand for."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable
from typing import Any, Literal

import numpy as np

from .. import math as km
from ..kinematics import (
    ArticulatedObject,
    Box,
    Capsule,
    Cylinder,
    DiffDriveJoint,
    FixedJoint,
    Geometry,
    Mesh,
    OmniBaseJoint,
    PrismaticJoint,
    RevoluteJoint,
    Shape,
    Sphere,
)
from ..model import Path
from ._meshes import MeshAssets
from ._types import BaseDrive, SimJoint

__all__ = [
    "base_drive",
    "base_joints",
    "fmt",
    "geom",
    "inertial",
    "numeric",
    "placement",
    "unsupported",
]

ALL = 0x7FFFFFFF
_SIMULATED = (FixedJoint, OmniBaseJoint, DiffDriveJoint, RevoluteJoint, PrismaticJoint)


def fmt(values: Iterable[float]) -> str:
    return " ".join(f"{float(v):.17g}" for v in values)


def placement(T: np.ndarray) -> dict[str, str]:
    x, y, z, qx, qy, qz, qw = km.poses_from_matrices(np.asarray(T, dtype=float))[0]
    return {"pos": fmt((x, y, z)), "quat": fmt((qw, qx, qy, qz))}


def numeric(value: Any) -> np.ndarray:
    """A pose at the zero configuration (a frame outside the simulated objects may move)."""
    if km.is_symbolic(value):
        value = km.subs(value, {s: 0.0 for s in km.free_symbols(value)}).to_numpy()
    return np.asarray(value, dtype=float).reshape(4, 4)


def unsupported(obj: ArticulatedObject) -> str | None:
    """Why ``obj`` cannot be simulated (its first joint MuJoCo cannot stand for), or None."""
    for joint in obj.joints.values():
        if not isinstance(joint, _SIMULATED):
            return (
                f"joint {joint.name}: a {type(joint).__name__} cannot be simulated (supported: "
                "fixed, revolute, continuous, prismatic, mimic, omni and diff-drive bases)"
            )
    return None


def inertial(body: ET.Element, link: Any, *, robot: bool, movable: bool, part_mass: float) -> None:
    """The link's inertia; a passive link without one gets ``part_mass``."""
    found = getattr(link, "inertial", None)
    if found is not None and found.mass > 0:
        ixx, ixy, ixz, iyy, iyz, izz = found.inertia
        T = np.asarray(found.T_link_com, dtype=float)
        R = T[:3, :3]  # MJCF takes a full inertia only in the body's axes
        inertia = R @ np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]) @ R.T
        ET.SubElement(
            body,
            "inertial",
            mass=f"{found.mass:g}",
            pos=fmt(T[:3, 3]),
            fullinertia=fmt(inertia[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]),
        )
        return
    mass = 0.05 if robot else part_mass
    if movable or not robot:
        ET.SubElement(
            body, "inertial", pos="0 0 0", mass=f"{mass:g}", diaginertia=fmt([0.01 * mass] * 3)
        )


def geom(
    body: ET.Element, name: str, shape: Shape, meshes: MeshAssets, *, visual: bool, bit: int
) -> None:
    """A visual geom (no contacts) or a collision geom of object ``bit``."""
    attrs = _shape(shape.geometry, meshes)
    if attrs is None:
        return
    attrs |= {"name": name, **placement(shape.T_link_shape)}
    if visual:
        attrs |= {"contype": "0", "conaffinity": "0", "group": "1", "rgba": ".7 .7 .72 1"}
    else:
        attrs |= {
            "contype": str(1 << bit),
            "conaffinity": str(ALL & ~(1 << bit)),
            "group": "3",
            "rgba": ".9 .3 .3 .3",
        }
    ET.SubElement(body, "geom", attrs)


def _shape(g: Geometry, meshes: MeshAssets) -> dict[str, str] | None:
    if isinstance(g, Box):
        return {"type": "box", "size": fmt(np.asarray(g.size) / 2)}
    if isinstance(g, Sphere):
        return {"type": "sphere", "size": fmt((g.radius,))}
    if isinstance(g, Cylinder):
        return {"type": "cylinder", "size": fmt((g.radius, g.length / 2))}
    if isinstance(g, Capsule):
        return {"type": "capsule", "size": fmt((g.radius, g.length / 2))}
    if isinstance(g, Mesh):
        name = meshes.name(g)
        return None if name is None else {"type": "mesh", "mesh": name}
    return None


def base_joints(
    body: ET.Element, obj: Path, joint: OmniBaseJoint | DiffDriveJoint
) -> list[SimJoint]:
    """A base's x, y, θ as slide, slide, hinge joints (set kinematically by the simulation)."""
    dofs = [s.dof for s in joint.dofs()]
    kinds: tuple[Literal["slide", "hinge"], ...] = ("slide", "slide", "hinge")
    out = []
    for dof, kind, axis in zip(dofs, kinds, ("1 0 0", "0 1 0", "0 0 1"), strict=True):
        attrs = {"name": dof, "type": kind, "axis": axis, "limited": "false", "armature": "1"}
        ET.SubElement(body, "joint", attrs)
        out.append(SimJoint(dof, obj, kind, actuated=False))
    return out


def base_drive(obj: Path, joint: OmniBaseJoint | DiffDriveJoint) -> BaseDrive:
    """How the simulation moves the base from its commands."""
    x, y, theta = (s.dof for s in joint.dofs())
    if isinstance(joint, OmniBaseJoint):
        return BaseDrive(
            joint.name, obj, "omni", (x, y, theta),
            linear_speed=joint.linear_speed, angular_speed=joint.angular_speed,
        )  # fmt: skip
    return BaseDrive(
        joint.name, obj, "diff-drive", (x, y, theta),
        wheel_radius=joint.wheel_radius, wheel_separation=joint.wheel_separation,
        wheel_speed=joint.wheel_speed, wheels=joint.wheel_joints,
    )  # fmt: skip
