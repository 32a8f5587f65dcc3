"""URDF export of the part of a model that URDF can express."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from .. import math as km
from ..errors import UrdfError
from ..model import Model, Path, PathLike, unescape_part
from ._joints import (
    ContinuousJoint,
    FixedJoint,
    FloatingJoint,
    Joint,
    PlanarJoint,
    PrismaticJoint,
    RevoluteJoint,
)
from ._types import ArticulatedObject, Box, Cylinder, Frame, Mesh, RigidBody, Shape, Sphere

__all__ = ["frames_urdf", "to_urdf", "urdf_type"]

# exact classes only: a subclass (a screw joint is a kind of revolute one) is not URDF
_TYPES: dict[type, str] = {
    FixedJoint: "fixed",
    RevoluteJoint: "revolute",
    ContinuousJoint: "continuous",
    PrismaticJoint: "prismatic",
    FloatingJoint: "floating",
    PlanarJoint: "planar",
}


def urdf_type(joint: Joint) -> str | None:
    """The URDF type name of ``joint`` ("revolute", ...), None if URDF cannot express it."""
    return _TYPES.get(type(joint))


def _num(x: float) -> str:
    return repr(float(x))


def _nums(xs: Any) -> str:
    return " ".join(_num(x) for x in xs)


def _origin(parent: ET.Element, transform: Any, what: str) -> None:
    if km.is_symbolic(transform):
        e = km.as_expr(transform)
        if not e.is_constant:
            raise UrdfError(
                f"{what}: its origin depends on symbols; URDF origins are constant", element=what
            )
        transform = e.to_numpy()
    t = np.asarray(transform, dtype=float)
    if np.allclose(t, np.eye(4), atol=0, rtol=0):
        return
    ET.SubElement(parent, "origin", xyz=_nums(t[:3, 3]), rpy=_nums(km.rpy_from_matrix(t)))


def _geometry(parent: ET.Element, shape: Shape, what: str, file_uris: bool = False) -> None:
    g = ET.SubElement(parent, "geometry")
    geo = shape.geometry
    if isinstance(geo, Box):
        ET.SubElement(g, "box", size=_nums(geo.size))
    elif isinstance(geo, Cylinder):
        ET.SubElement(g, "cylinder", radius=_num(geo.radius), length=_num(geo.length))
    elif isinstance(geo, Sphere):
        ET.SubElement(g, "sphere", radius=_num(geo.radius))
    elif isinstance(geo, Mesh):
        uri = FilePath(geo.filename).resolve().as_uri() if file_uris else geo.uri or geo.filename
        attrs = {"filename": uri}
        if geo.scale != (1.0, 1.0, 1.0):
            attrs["scale"] = _nums(geo.scale)
        ET.SubElement(g, "mesh", attrs)
    else:
        raise UrdfError(f"{what}: URDF has no geometry like {type(geo).__name__}", element=what)


def _link(robot: ET.Element, name: str, body: RigidBody, file_uris: bool = False) -> None:
    what = f"link {name!r}"
    el = ET.SubElement(robot, "link", name=name)
    if body.inertial is not None:
        ie = ET.SubElement(el, "inertial")
        _origin(ie, body.inertial.T_link_com, what)
        ET.SubElement(ie, "mass", value=_num(body.inertial.mass))
        ET.SubElement(
            ie,
            "inertia",
            dict(
                zip(
                    ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"),
                    map(_num, body.inertial.inertia),
                    strict=True,
                )
            ),
        )
    for tag, shapes in (("visual", body.visuals), ("collision", body.collisions)):
        for shape in shapes:
            se = ET.SubElement(el, tag, {"name": shape.name} if shape.name else {})
            _origin(se, shape.T_link_shape, what)
            _geometry(se, shape, what, file_uris)


def _link_name(path: Path, prefix: Path, what: str) -> str:
    links = prefix / "links"
    if len(path) != len(links) + 1 or not links.is_prefix_of(path):
        raise UrdfError(f"{what}: connects {path}, which is not a link of {prefix}", element=what)
    return unescape_part(path.name)


def _joint(robot: ET.Element, name: str, joint: Joint, prefix: Path) -> None:
    what = f"joint {name!r}"
    jtype = urdf_type(joint)
    if jtype is None:
        raise UrdfError(
            f"{what}: a {type(joint).__name__} cannot be expressed in URDF "
            f"(URDF joints: {', '.join(sorted(set(_TYPES.values())))})",
            element=what,
        )
    el = ET.SubElement(robot, "joint", name=name, type=jtype)
    _origin(el, joint.origin, what)
    ET.SubElement(el, "parent", link=_link_name(joint.parent, prefix, what))
    ET.SubElement(el, "child", link=_link_name(joint.child, prefix, what))
    axis = getattr(joint, "axis", None)
    if axis is not None:
        ET.SubElement(el, "axis", xyz=_nums(axis))
    limits = getattr(joint, "limits", None)
    if limits is not None:
        attrs = {
            k: _num(v)
            for k, v in (
                ("lower", limits.lower),
                ("upper", limits.upper),
                ("effort", limits.effort),
                ("velocity", limits.velocity),
            )
            if v is not None
        }
        if attrs or jtype in ("revolute", "prismatic"):
            attrs.setdefault("effort", "0.0")
            attrs.setdefault("velocity", "0.0")
            ET.SubElement(el, "limit", attrs)
        soft = {
            k: _num(v)
            for k, v in (
                ("soft_lower_limit", limits.soft_lower),
                ("soft_upper_limit", limits.soft_upper),
            )
            if v is not None
        }
        if soft:
            ET.SubElement(el, "safety_controller", soft)
    mimic = getattr(joint, "mimic", None)
    if mimic is not None:
        ET.SubElement(
            el,
            "mimic",
            joint=unescape_part(Path(mimic.joint).name),
            multiplier=_num(mimic.multiplier),
            offset=_num(mimic.offset),
        )


def to_urdf(model: Model, root: PathLike) -> str:
    """The URDF text of the articulated object at ``root``.

    Raises:
        UrdfError: naming the joint (or link) that URDF cannot express: screw, ball and
            mobile-base joints, symbolic origins, connections outside the object.
    """
    prefix = Path(root)
    obj = model.get(prefix)
    if not isinstance(obj, ArticulatedObject):
        raise UrdfError(
            f"{prefix} holds a {type(obj).__name__}, not an articulated object", element=str(prefix)
        )
    robot = ET.Element("robot", name=obj.name)
    for key, body in obj.links.items():
        _link(robot, unescape_part(key), body)
    for key, joint in obj.joints.items():
        _joint(robot, unescape_part(key), joint, prefix)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def frames_urdf(
    name: str,
    links: Mapping[str, Frame],
    joints: Iterable[tuple[str, str, Any]],
) -> str:
    """A URDF drawing any set of frames: a link per frame (a rigid body's geometry, mesh
    files as absolute ``file://`` URIs) and per ``(parent, child, T_parent_child)`` a
    joint named ``child``: fixed at T_parent_child, or ``floating`` where it is None (its
    pose then comes from elsewhere, e.g. ``/tf``). For recordings and viewers, which take
    every moving pose from TF; :func:`to_urdf` writes a robot's real joints."""
    robot = ET.Element("robot", name=name)
    for link, frame in links.items():
        if isinstance(frame, RigidBody):
            _link(robot, link, frame, file_uris=True)
        else:
            ET.SubElement(robot, "link", name=link)
    for parent, child, origin in joints:
        el = ET.SubElement(
            robot, "joint", name=child, type="fixed" if origin is not None else "floating"
        )
        if origin is not None:
            _origin(el, origin, f"joint {child!r}")
        ET.SubElement(el, "parent", link=parent)
        ET.SubElement(el, "child", link=child)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"
