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
from typing import Any

import numpy as np

from ..errors import GeometryError, HistoryError, KineverseError, UrdfError
from ..model import Append, Change, Create, Model, Path, escape_part
from ..model._codec import gc_paused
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
    prepare_transforms,
)
from ._packages import PackageResolver
from ._types import ArticulatedObject, Box, Cylinder, Inertial, Mesh, RigidBody, Shape, Sphere
from ._urdf_text import floats as _floats
from ._urdf_text import is_file, read_urdf_text, xml_text
from ._urdf_text import number as _number
from ._urdf_text import origin as _origin

__all__ = ["UrdfRobot", "load_urdf", "parse_urdf", "read_urdf_text", "urdf_operations"]

_JOINT_TYPES = {"fixed", "revolute", "continuous", "prismatic", "floating", "planar"}
_ONE_DOF = ("revolute", "continuous", "prismatic")  # the joint types that can mimic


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


class _Reader:
    def __init__(
        self, resolver: PackageResolver, strict_meshes: bool, missing_meshes: str = "error"
    ) -> None:
        self.missing_meshes = missing_meshes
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
            if 0.0 in scale:
                raise UrdfError(
                    f"{where}: <mesh scale> {g.get('scale')!r} has a zero factor (the mesh would "
                    "be flat); use 1 to keep an axis, -1 to mirror it",
                    element=where,
                )
            try:
                path = self.resolver.resolve(uri)
            except UrdfError as exc:  # outside the package roots of a confined resolver
                raise UrdfError(f"{where}: {exc}", element=where) from None
            if self.missing_meshes != "ignore" and (path is None or not is_file(path)):
                message = (
                    f"{where}: mesh file {uri[:300]!r} not found"
                    + ("" if path is None else f" (looked at {str(path)[:300]})")
                    + "; set ROS_PACKAGE_PATH or pass packages={name: dir}"
                )
                if (collision and self.missing_meshes == "error") or self.strict_meshes:
                    raise UrdfError(message, element=where)
                kept = "collision is kept but cannot be checked" if collision else "visual is kept"
                warnings.warn(
                    message + f" — the {kept}" + ("" if collision else " but cannot be drawn"),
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
            mass = _number(ie.find("mass"), "value", f"{at} <mass>") or 0.0
            ine = ie.find("inertia")
            inertia = (
                tuple(
                    _number(ine, k, f"{at} <inertia>") or 0.0
                    for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
                )
                if ine is not None
                else (0.0,) * 6
            )
            _check_inertia(mass, inertia, at)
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
        if jtype in ("revolute", "continuous", "prismatic", "planar"):
            axis = _unit_axis(axis, where)
        lim, safety = el.find("limit"), el.find("safety_controller")
        limits = Limits(
            lower=_number(lim, "lower", f"{where} <limit>") if jtype != "continuous" else None,
            upper=_number(lim, "upper", f"{where} <limit>") if jtype != "continuous" else None,
            velocity=_number(lim, "velocity", f"{where} <limit>"),
            effort=_number(lim, "effort", f"{where} <limit>"),
            soft_lower=_number(safety, "soft_lower_limit", f"{where} <safety_controller>"),
            soft_upper=_number(safety, "soft_upper_limit", f"{where} <safety_controller>"),
        )
        _check_limits(limits, where)
        mimic = None
        me = el.find("mimic")
        if me is not None:
            if not me.get("joint"):
                raise UrdfError(f"{where}: <mimic> needs joint=...", element=where)
            if jtype not in _ONE_DOF:  # urdfdom ignores it too (Talos' grippers have one)
                warnings.warn(
                    f"{where}: <mimic> on a {jtype} joint is ignored; only "
                    f"{', '.join(_ONE_DOF)} joints have one position to follow",
                    RuntimeWarning,
                    stacklevel=4,
                )
                me = None
        if me is not None:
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


def _unit_axis(axis: tuple[float, ...], where: str) -> tuple[float, ...]:
    """``axis`` normalised without overflow (``1e308 1e308 1e308`` is a direction too)."""
    big = max(abs(a) for a in axis)
    if big < 1e-12:
        raise UrdfError(f"{where} <axis xyz>: must not be zero", element=where)
    if big == 1.0 and sum(a * a for a in axis) == 1.0:  # a unit axis (the usual case)
        return tuple(float(a) for a in axis)
    scaled = np.asarray(axis) / big
    return tuple(float(a) for a in scaled / np.linalg.norm(scaled))


def _check_limits(limits: Limits, where: str) -> None:
    for name in ("velocity", "effort"):
        value = getattr(limits, name)
        if value is not None and value < 0:
            raise UrdfError(
                f"{where} <limit>: {name} {value} is negative; it is a magnitude "
                f"(|q̇| ≤ velocity, |τ| ≤ effort)",
                element=where,
            )
    for tag, lo, hi, names in (
        ("<limit>", limits.lower, limits.upper, "lower/upper"),
        ("<safety_controller>", limits.soft_lower, limits.soft_upper, "soft_lower/soft_upper"),
    ):
        if lo is not None and hi is not None and lo > hi:
            raise UrdfError(f"{where} {tag}: {names} limits cross ({lo} > {hi})", element=where)


def _check_inertia(mass: float, inertia: tuple[float, ...], where: str) -> None:
    """Negative mass or moments of inertia are errors (beyond rounding). Inertia matrices
    that are not positive semi-definite are left alone: TIAGo's and iCub's URDFs have them."""
    if mass < 0:
        raise UrdfError(f"{where} <mass>: mass {mass} is negative", element=where)
    moments = (("ixx", inertia[0]), ("iyy", inertia[3]), ("izz", inertia[5]))
    rounding = 1e-15 + 1e-9 * max(abs(v) for _, v in moments)  # iCub: ixx = -5.4e-20
    for name, value in moments:
        if value < -rounding:
            raise UrdfError(
                f"{where} <inertia>: {name} = {value} is a negative moment of inertia",
                element=where,
            )


def parse_urdf(
    text: str | bytes,
    *,
    base_dir: str | os.PathLike[str] | None = None,
    packages: Mapping[str, str | os.PathLike[str]] | None = None,
    copy_visuals_to_collisions: bool = False,
    strict_meshes: bool = False,
    confine_meshes: bool = False,
    missing_meshes: str = "error",
) -> UrdfRobot:
    """Parse and validate URDF text (bytes: UTF-8).

    ``missing_meshes``: what a missing *collision* mesh file is — ``"error"`` (default),
    ``"warn"``, or ``"ignore"`` (no file is looked for, as check_urdf does).
    ``confine_meshes``: resolve mesh URIs only inside the package roots (``packages``,
    ``ROS_PACKAGE_PATH``, ``base_dir``); see :class:`PackageResolver`. Use it for URDFs
    that arrive over the network.

    Raises:
        UrdfError: naming the element at fault (unknown parent link, loops, several roots,
            duplicate names, bad numbers, crossing or negative limits, negative mass or
            inertia, unknown joint types, mimics of joints without one position, encodings
            other than UTF-8, missing collision mesh files — and missing visual meshes with
            ``strict_meshes``, meshes outside the roots with ``confine_meshes``).
    """
    try:
        root = ET.fromstring(xml_text(text))
    except (ET.ParseError, ValueError) as exc:
        if isinstance(exc, UrdfError):
            raise
        raise UrdfError(f"not well-formed XML: {exc}", element="document") from exc
    if root.tag != "robot":
        raise UrdfError(f"the root element is <{root.tag}>, expected <robot>", element="robot")
    name = root.get("name") or "robot"
    if missing_meshes not in ("error", "warn", "ignore"):
        raise UrdfError(
            f"missing_meshes={missing_meshes!r}: choose 'error', 'warn' or 'ignore'",
            element="document",
        )
    reader = _Reader(
        PackageResolver(packages, base_dir, confined=confine_meshes), strict_meshes, missing_meshes
    )
    links: dict[str, RigidBody] = {}
    for el in root.findall("link"):
        lname = el.get("name") or ""
        where = f"link {lname!r}"
        if not lname:
            raise UrdfError("a <link> has no name", element="link")
        if lname in links:
            raise UrdfError(f"{where}: duplicate link name", element=where)
        links[lname] = reader.link(el, where, copy_visuals_to_collisions)
    if not links:  # check_urdf refuses it too
        raise UrdfError(
            f"robot {name!r} defines no links (a xacro file may define only macros: load the "
            "file that calls them)",
            element="robot",
        )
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
        elif spec.mimic is not None and specs[spec.mimic[0]].type not in _ONE_DOF:
            where = f"joint {spec.name!r}"
            raise UrdfError(
                f"{where} <mimic>: mimics {spec.mimic[0]!r}, a "
                f"{specs[spec.mimic[0]].type} joint without one position to follow",
                element=where,
            )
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


def _mimic_roots(specs: dict[str, _JointSpec]) -> dict[str, tuple[str, float, float]]:
    """For every mimic joint, the independent joint at the end of its mimic chain and the
    composed ``q = m·q_root + o``. Each joint is resolved once (a chain of n mimics: O(n),
    not O(n²)); a joint's result composes its own factors with its target's."""
    roots: dict[str, tuple[str, float, float]] = {}
    for spec in specs.values():
        chain, name = [], spec.name
        while specs[name].mimic is not None and name not in roots:
            if name in chain:
                where = f"joint {name!r}"
                raise UrdfError(f"{where}: mimic joints form a cycle", element=where)
            chain.append(name)
            name = specs[name].mimic[0]  # type: ignore[index]
        for link in reversed(chain):
            target, mult, off = specs[link].mimic  # type: ignore[misc]
            if target in roots:  # q = mult·(m·q_root + o) + off
                root, m, o = roots[target]
                target, mult, off = root, mult * m, mult * o + off
            roots[link] = (target, mult, off)
    return roots


def _link(prefix: Path, name: str) -> Path:
    return prefix / "links" / escape_part(name)


def _joint_path(prefix: Path, name: str) -> Path:
    return prefix / "joints" / escape_part(name)


def _axis3(axis: tuple[float, ...]) -> tuple[float, float, float]:
    return (axis[0], axis[1], axis[2])


def _joint(
    spec: _JointSpec,
    prefix: Path,
    roots: dict[str, tuple[str, float, float]],
    links: dict[str, Path],
) -> Joint:
    common: dict[str, Any] = {
        "name": str(_joint_path(prefix, spec.name)),
        "parent": links[spec.parent],
        "child": links[spec.child],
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
        target, mult, off = roots[spec.name]
        mimic = Mimic(str(_joint_path(prefix, target)), mult, off)
    cls = {"revolute": RevoluteJoint, "continuous": ContinuousJoint, "prismatic": PrismaticJoint}[
        spec.type
    ]
    return cls(**common, axis=_axis3(spec.axis), limits=spec.limits, mimic=mimic)


def urdf_operations(robot: UrdfRobot, prefix: Path) -> list[Change]:
    """The tagged operations that build ``robot`` under ``prefix``."""
    roots = _mimic_roots({s.name: s for s in robot.joints})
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
    joints = []
    links = {name: _link(prefix, name) for name in robot.links}
    for spec in robot.joints:
        child, joint_path = links[spec.child], _joint_path(prefix, spec.name)
        changes.append(Append(f"create {child}", Create(child, robot.links[spec.child])))
        try:
            joint = _joint(spec, prefix, roots, links)
        except KineverseError as exc:  # the joint type's own validation
            where = f"joint {spec.name!r}"
            raise UrdfError(f"{where}: {exc}", element=where) from exc
        joints.append(joint)
        changes.append(Append(f"create {joint_path}", Create(joint_path, joint)))
        parent = links[spec.parent]
        changes.append(Append(f"connect {parent} {child}", Connect(joint_path, parent, child)))
    prepare_transforms(joints)  # all transforms in a few CasADi calls (issue 17: 10k links)
    return changes


def load_urdf(
    model: Model,
    source: str | os.PathLike[str],
    *,
    prefix: str | None = None,
    packages: Mapping[str, str | os.PathLike[str]] | None = None,
    copy_visuals_to_collisions: bool = False,
    strict_meshes: bool = False,
    confine_meshes: bool = False,
    base_dir: str | os.PathLike[str] | None = None,
    missing_meshes: str = "error",
    xacro_args: Mapping[str, str] | None = None,
) -> Path:
    """Load a URDF (file, xacro file or XML string) into ``model`` under ``prefix``.

    ``prefix`` defaults to the robot's name. Relative mesh paths and package lookups start
    from the file's directory, or ``base_dir`` for a string. Missing visual meshes warn
    (``strict_meshes`` makes them errors); missing collision meshes are errors
    (``missing_meshes="warn"`` or ``"ignore"``: see :func:`parse_urdf`).
    ``confine_meshes`` resolves mesh URIs only inside the package roots (``packages``,
    ``ROS_PACKAGE_PATH``, the file's directory): for URDFs from the network; a user's own
    files load with the default (absolute paths and ``file://`` allowed). Returns the path
    of the articulated object. ``xacro_args`` {name: value} set a xacro file's
    ``<xacro:arg>`` values (``ur_type:=ur5e`` on the xacro command line).

    Raises:
        UrdfError: the document is malformed (the model is unchanged).
        HistoryError: the operations conflict with the model (e.g. the prefix exists).
    """
    text, file_dir = read_urdf_text(source, xacro_args)
    with gc_paused():  # thousands of small acyclic objects: collections would cost ~20%
        try:
            robot = parse_urdf(
                text,
                base_dir=file_dir if file_dir is not None else base_dir,
                packages=packages,
                copy_visuals_to_collisions=copy_visuals_to_collisions,
                strict_meshes=strict_meshes,
                confine_meshes=confine_meshes,
                missing_meshes=missing_meshes,
            )
        except UrdfError as exc:  # name the file (a string source has none)
            if file_dir is None or str(source) in str(exc):
                raise
            raise UrdfError(f"{source}: {exc}", element=exc.element) from exc
        try:
            path = Path(prefix) if prefix is not None else Path(escape_part(robot.name))
        except KineverseError as exc:
            raise UrdfError(
                f"robot name {robot.name!r} is not a valid model path; pass prefix=",
                element="robot",
            ) from exc
        try:
            model.change(urdf_operations(robot, path))
        except HistoryError as exc:
            if "duplicate tag" not in str(exc):
                raise
            raise HistoryError(
                f"{exc}: the model has {path} already (loaded twice?); pass prefix= to load "
                "another copy under another name",
                tag=exc.tag,
                path=exc.path,
                cause=exc,
            ) from exc
    return path
