"""URDF import: parse, validate completely, then build the model from tagged operations.

Tags (docs/design.md §4): ``create <prefix>`` (the articulated object), ``create
<prefix>/links/<link>``, ``create <prefix>/joints/<joint>`` and ``connect <parent link
path> <child link path>``, in breadth-first order from the root link, so that a user can
insert operations among them (e.g. connect the root link to ``world`` right after
``create <prefix>/links/<root>``). The whole robot is one atomic batch: a malformed file
raises :class:`~kineverse.errors.UrdfError` before anything reaches the model.
"""

from __future__ import annotations

import os
import warnings
import xml.etree.ElementTree as ET
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from .. import math as km
from .._extras import install_hint
from ..errors import GeometryError, KineverseError, UrdfError
from ..model import Append, Change, Create, Model, Path, escape_part
from ._connect import Connect
from ._joints import (
    ContinuousJoint,
    FixedJoint,
    FloatingJoint,
    Joint,
    Limits,
    Mimic,
    PlanarJoint,
    PrismaticJoint,
    RevoluteJoint,
)
from ._packages import PackageResolver
from ._types import ArticulatedObject, Box, Cylinder, Inertial, Mesh, RigidBody, Shape, Sphere

__all__ = ["UrdfRobot", "load_urdf", "parse_urdf", "read_urdf_text", "urdf_operations"]

_JOINT_TYPES = {"fixed", "revolute", "continuous", "prismatic", "floating", "planar"}


@dataclass
class _JointSpec:
    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: tuple[float, ...]
    limits: Limits
    mimic: tuple[str, float, float] | None


@dataclass
class UrdfRobot:
    """A parsed and validated URDF robot (before it becomes operations)."""

    name: str
    root: str
    links: dict[str, RigidBody] = field(default_factory=dict)
    joints: list[_JointSpec] = field(default_factory=list)  # breadth-first from the root


def _floats(
    text: str | None, n: int, where: str, default: tuple[float, ...] | None = None
) -> tuple[float, ...]:
    if text is None:
        if default is None:
            raise UrdfError(f"{where}: missing", element=where)
        return default
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError:
        values = ()
    if len(values) != n or not all(np.isfinite(values)):
        raise UrdfError(f"{where}: {text!r} is not {n} finite number(s)", element=where)
    return values


def _number(el: ET.Element | None, attr: str, where: str) -> float | None:
    if el is None or el.get(attr) is None:
        return None
    return _floats(el.get(attr), 1, f"{where} {attr}")[0]


def _origin(el: ET.Element | None, where: str) -> np.ndarray:
    if el is None:
        return np.eye(4)
    xyz = _floats(el.get("xyz"), 3, f"{where} <origin xyz>", (0.0, 0.0, 0.0))
    rpy = _floats(el.get("rpy"), 3, f"{where} <origin rpy>", (0.0, 0.0, 0.0))
    return np.asarray(km.translation(*xyz) @ km.rpy(*rpy))


class _Reader:
    def __init__(self, resolver: PackageResolver, strict_meshes: bool) -> None:
        self.resolver = resolver
        self.strict_meshes = strict_meshes

    def geometry(self, el: ET.Element | None, where: str, *, collision: bool) -> Any:
        if el is None or len(el) == 0:
            raise UrdfError(f"{where}: <geometry> is missing or empty", element=where)
        g = el[0]
        try:
            if g.tag == "box":
                return Box(_floats(g.get("size"), 3, f"{where} <box size>"))  # type: ignore[arg-type]
            if g.tag == "cylinder":
                return Cylinder(
                    _floats(g.get("radius"), 1, f"{where} <cylinder radius>")[0],
                    _floats(g.get("length"), 1, f"{where} <cylinder length>")[0],
                )
            if g.tag == "sphere":
                return Sphere(_floats(g.get("radius"), 1, f"{where} <sphere radius>")[0])
        except GeometryError as exc:
            raise UrdfError(f"{where}: {exc}", element=where) from exc
        if g.tag == "mesh":
            uri = g.get("filename")
            if not uri:
                raise UrdfError(f"{where}: <mesh> has no filename", element=where)
            scale = _floats(g.get("scale"), 3, f"{where} <mesh scale>", (1.0, 1.0, 1.0))
            path = self.resolver.resolve(uri)
            if path is None or not path.is_file():
                message = (
                    f"{where}: mesh file {uri!r} not found"
                    + ("" if path is None else f" (looked at {path})")
                    + "; set ROS_PACKAGE_PATH or pass packages={name: dir}"
                )
                if collision or self.strict_meshes:
                    raise UrdfError(message, element=where)
                warnings.warn(
                    message + " — the visual is kept but cannot be drawn",
                    RuntimeWarning,
                    stacklevel=6,
                )
            return Mesh(str(path) if path is not None else uri, scale, uri)  # type: ignore[arg-type]
        raise UrdfError(f"{where}: unknown geometry <{g.tag}>", element=where)

    def shapes(self, link: ET.Element, tag: str, where: str) -> tuple[Shape, ...]:
        out = []
        for i, el in enumerate(link.findall(tag)):
            at = f"{where} <{tag}> {el.get('name') or i}"
            out.append(
                Shape(
                    self.geometry(el.find("geometry"), at, collision=tag == "collision"),
                    _origin(el.find("origin"), at),
                    el.get("name") or "",
                )
            )
        return tuple(out)

    def link(self, el: ET.Element, where: str, copy_visuals: bool) -> RigidBody:
        inertial = None
        ie = el.find("inertial")
        if ie is not None:
            at = f"{where} <inertial>"
            mass = _number(ie.find("mass"), "value", at) or 0.0
            ine = ie.find("inertia")
            inertia = (
                tuple(
                    _number(ine, k, at) or 0.0 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
                )
                if ine is not None
                else (0.0,) * 6
            )
            inertial = Inertial(mass, _origin(ie.find("origin"), at), inertia)  # type: ignore[arg-type]
        visuals = self.shapes(el, "visual", where)
        collisions = self.shapes(el, "collision", where)
        if copy_visuals and not collisions:
            collisions = visuals
        return RigidBody(visuals=visuals, collisions=collisions, inertial=inertial)

    def joint(self, el: ET.Element, where: str) -> _JointSpec:
        jtype = el.get("type")
        if jtype not in _JOINT_TYPES:
            raise UrdfError(
                f"{where}: unknown type {jtype!r}; URDF joint types are "
                f"{', '.join(sorted(_JOINT_TYPES))}",
                element=where,
            )
        parent, child = el.find("parent"), el.find("child")
        if parent is None or not parent.get("link") or child is None or not child.get("link"):
            raise UrdfError(f"{where}: needs <parent link=...> and <child link=...>", element=where)
        axis_el = el.find("axis")
        axis = _floats(
            None if axis_el is None else axis_el.get("xyz"),
            3,
            f"{where} <axis xyz>",
            (0.0, 0.0, 1.0) if jtype == "planar" else (1.0, 0.0, 0.0),
        )
        if (
            jtype in ("revolute", "continuous", "prismatic", "planar")
            and np.linalg.norm(axis) < 1e-12
        ):
            raise UrdfError(f"{where}: <axis xyz> must not be zero", element=where)
        lim, safety = el.find("limit"), el.find("safety_controller")
        limits = Limits(
            lower=_number(lim, "lower", f"{where} <limit>") if jtype != "continuous" else None,
            upper=_number(lim, "upper", f"{where} <limit>") if jtype != "continuous" else None,
            velocity=_number(lim, "velocity", f"{where} <limit>"),
            effort=_number(lim, "effort", f"{where} <limit>"),
            soft_lower=_number(safety, "soft_lower_limit", f"{where} <safety_controller>"),
            soft_upper=_number(safety, "soft_upper_limit", f"{where} <safety_controller>"),
        )
        if limits.lower is not None and limits.upper is not None and limits.lower > limits.upper:
            raise UrdfError(
                f"{where}: <limit> lower {limits.lower} > upper {limits.upper}", element=where
            )
        mimic = None
        me = el.find("mimic")
        if me is not None:
            if not me.get("joint"):
                raise UrdfError(f"{where}: <mimic> needs joint=...", element=where)
            mult = _number(me, "multiplier", f"{where} <mimic>")
            off = _number(me, "offset", f"{where} <mimic>")
            mimic = (
                me.get("joint", ""),
                1.0 if mult is None else mult,
                0.0 if off is None else off,
            )
        return _JointSpec(
            el.get("name", ""),
            jtype,
            parent.get("link", ""),
            child.get("link", ""),
            _origin(el.find("origin"), where),
            axis,
            limits,
            mimic,
        )


def parse_urdf(
    text: str,
    *,
    base_dir: str | os.PathLike[str] | None = None,
    packages: Mapping[str, str | os.PathLike[str]] | None = None,
    copy_visuals_to_collisions: bool = False,
    strict_meshes: bool = False,
) -> UrdfRobot:
    """Parse and validate URDF text.

    Raises:
        UrdfError: naming the element at fault (unknown parent link, loops, several roots,
            duplicate names, bad numbers, unknown joint types, missing collision mesh
            files — and missing visual meshes with ``strict_meshes``).
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise UrdfError(f"not well-formed XML: {exc}", element="document") from exc
    if root.tag != "robot":
        raise UrdfError(f"the root element is <{root.tag}>, expected <robot>", element="robot")
    name = root.get("name") or "robot"
    reader = _Reader(PackageResolver(packages, base_dir), strict_meshes)
    links: dict[str, RigidBody] = {}
    for el in root.findall("link"):
        lname = el.get("name") or ""
        where = f"link {lname!r}"
        if not lname:
            raise UrdfError("a <link> has no name", element="link")
        if lname in links:
            raise UrdfError(f"{where}: duplicate link name", element=where)
        links[lname] = reader.link(el, where, copy_visuals_to_collisions)
    specs: dict[str, _JointSpec] = {}
    parent_of: dict[str, str] = {}
    for el in root.findall("joint"):
        jname = el.get("name") or ""
        where = f"joint {jname!r}"
        if not jname:
            raise UrdfError("a <joint> has no name", element="joint")
        if jname in specs:
            raise UrdfError(f"{where}: duplicate joint name", element=where)
        spec = reader.joint(el, where)
        for role, link in (("parent", spec.parent), ("child", spec.child)):
            if link not in links:
                raise UrdfError(f"{where}: unknown {role} link {link!r}", element=where)
        if spec.child in parent_of:
            raise UrdfError(
                f"{where}: link {spec.child!r} already has the parent joint "
                f"{parent_of[spec.child]!r}",
                element=where,
            )
        specs[jname] = spec
        parent_of[spec.child] = jname
    for spec in specs.values():
        if spec.mimic is not None and spec.mimic[0] not in specs:
            warnings.warn(
                f"joint {spec.name!r}: <mimic> names unknown joint "
                f"{spec.mimic[0]!r}; the joint is made independent",
                RuntimeWarning,
                stacklevel=3,
            )
            spec.mimic = None
    roots = [n for n in links if n not in parent_of]
    if not links:
        return UrdfRobot(name, "", {}, [])
    if len(roots) != 1:
        if not roots:
            raise UrdfError("the joints form a loop: every link has a parent", element="robot")
        raise UrdfError(
            f"links {', '.join(map(repr, roots))} have no parent joint; a URDF "
            "is a tree with one root link",
            element="robot",
        )
    children: dict[str, list[_JointSpec]] = {}
    for spec in specs.values():
        children.setdefault(spec.parent, []).append(spec)
    ordered: list[_JointSpec] = []
    queue = deque([roots[0]])
    while queue:
        for spec in children.get(queue.popleft(), []):
            ordered.append(spec)
            queue.append(spec.child)
    if len(ordered) != len(specs):
        stuck = sorted(set(specs) - {s.name for s in ordered})
        raise UrdfError(f"joints {', '.join(map(repr, stuck))} form a loop", element="robot")
    return UrdfRobot(name, roots[0], links, ordered)


def _mimic_root(spec: _JointSpec, specs: dict[str, _JointSpec]) -> tuple[str, float, float]:
    """Follow mimic chains to the independent joint: q = m·q_root + o."""
    assert spec.mimic is not None
    name, mult, off = spec.mimic
    seen = {spec.name}
    while specs[name].mimic is not None:
        if name in seen:
            raise UrdfError(
                f"joint {spec.name!r}: mimic joints form a cycle", element=f"joint {spec.name!r}"
            )
        seen.add(name)
        inner, m2, o2 = specs[name].mimic  # type: ignore[misc]
        name, mult, off = inner, mult * m2, mult * o2 + off
    return name, mult, off


def _link(prefix: Path, name: str) -> Path:
    return prefix / "links" / escape_part(name)


def _joint_path(prefix: Path, name: str) -> Path:
    return prefix / "joints" / escape_part(name)


def _axis3(axis: tuple[float, ...]) -> tuple[float, float, float]:
    return (axis[0], axis[1], axis[2])


def _joint(spec: _JointSpec, prefix: Path, specs: dict[str, _JointSpec]) -> Joint:
    common: dict[str, Any] = {
        "name": str(_joint_path(prefix, spec.name)),
        "parent": _link(prefix, spec.parent),
        "child": _link(prefix, spec.child),
        "origin": spec.origin,
    }
    if spec.type == "fixed":
        return FixedJoint(**common)
    if spec.type == "floating":
        return FloatingJoint(**common)
    if spec.type == "planar":
        return PlanarJoint(**common, axis=_axis3(spec.axis))
    mimic = None
    if spec.mimic is not None:
        target, mult, off = _mimic_root(spec, specs)
        mimic = Mimic(str(_joint_path(prefix, target)), mult, off)
    cls = {"revolute": RevoluteJoint, "continuous": ContinuousJoint, "prismatic": PrismaticJoint}[
        spec.type
    ]
    return cls(**common, axis=_axis3(spec.axis), limits=spec.limits, mimic=mimic)


def urdf_operations(robot: UrdfRobot, prefix: Path) -> list[Change]:
    """The tagged operations that build ``robot`` under ``prefix``."""
    specs = {s.name: s for s in robot.joints}
    root = escape_part(robot.root) if robot.root else ""
    changes: list[Change] = [
        Append(f"create {prefix}", Create(prefix, ArticulatedObject(robot.name, root=root)))
    ]
    if robot.root:
        changes.append(
            Append(
                f"create {_link(prefix, robot.root)}",
                Create(_link(prefix, robot.root), robot.links[robot.root]),
            )
        )
    for spec in robot.joints:
        child, joint_path = _link(prefix, spec.child), _joint_path(prefix, spec.name)
        changes.append(Append(f"create {child}", Create(child, robot.links[spec.child])))
        changes.append(
            Append(f"create {joint_path}", Create(joint_path, _joint(spec, prefix, specs)))
        )
        parent = _link(prefix, spec.parent)
        changes.append(Append(f"connect {parent} {child}", Connect(joint_path, parent, child)))
    return changes


def read_urdf_text(source: str | os.PathLike[str]) -> tuple[str, FilePath | None]:
    """The URDF text of a file, a xacro file or a string, and the file's directory."""
    if isinstance(source, str) and source.lstrip().startswith("<"):
        return source, None
    path = FilePath(source)
    if not path.is_file():
        raise UrdfError(f"no such URDF file: {path}", element="document")
    if path.suffix == ".xacro" or path.name.endswith(".urdf.xacro"):
        try:
            from xacrodoc import XacroDoc
        except ImportError as exc:  # pragma: no cover - depends on the installation
            raise UrdfError(
                f"reading xacro files needs xacrodoc: {install_hint('urdf')}",
                element="document",
            ) from exc
        try:
            return XacroDoc.from_file(str(path)).to_urdf_string(), path.parent
        except Exception as exc:
            raise UrdfError(f"xacro {path}: {exc}", element="document") from exc
    return path.read_text(), path.parent


def load_urdf(
    model: Model,
    source: str | os.PathLike[str],
    *,
    prefix: str | None = None,
    packages: Mapping[str, str | os.PathLike[str]] | None = None,
    copy_visuals_to_collisions: bool = False,
    strict_meshes: bool = False,
    base_dir: str | os.PathLike[str] | None = None,
) -> Path:
    """Load a URDF (file, xacro file or XML string) into ``model`` under ``prefix``.

    ``prefix`` defaults to the robot's name. Relative mesh paths and package lookups start
    from the file's directory, or ``base_dir`` for a string. Missing visual meshes warn
    (``strict_meshes`` makes them errors); missing collision meshes are errors. Returns
    the path of the articulated object.

    Raises:
        UrdfError: the document is malformed (the model is unchanged).
        HistoryError: the operations conflict with the model (e.g. the prefix exists).
    """
    text, file_dir = read_urdf_text(source)
    robot = parse_urdf(
        text,
        base_dir=file_dir if file_dir is not None else base_dir,
        packages=packages,
        copy_visuals_to_collisions=copy_visuals_to_collisions,
        strict_meshes=strict_meshes,
    )
    try:
        path = Path(prefix) if prefix is not None else Path(escape_part(robot.name))
    except KineverseError as exc:
        raise UrdfError(
            f"robot name {robot.name!r} is not a valid model path; pass prefix=", element="robot"
        ) from exc
    model.change(urdf_operations(robot, path))
    return path
