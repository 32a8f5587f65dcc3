"""MJCF generated from the Kineverse model: the body tree of each articulated object,
joints with their limits, velocity actuators for robots, damping for passive objects,
meshes as assets and per-object collision masks (no contacts within one object)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from typing import Any, Literal

import numpy as np

from .. import math as km
from ..kinematics import (
    ArticulatedObject,
    Box,
    Capsule,
    ContinuousJoint,
    Cylinder,
    DiffDriveJoint,
    FixedJoint,
    Geometry,
    Joint,
    Mesh,
    OmniBaseJoint,
    PrismaticJoint,
    RevoluteJoint,
    RigidBody,
    Shape,
    Sphere,
)
from ..model import Model, Path, PathLike, find_instances
from ..network import poses_from_matrices
from ._meshes import MeshAssets
from ._types import BaseDrive, MjcfScene, SimJoint, SimulationError

__all__ = ["articulated_objects", "build_mjcf"]

_ALL = 0x7FFFFFFF


def _fmt(values: Iterable[float]) -> str:
    return " ".join(f"{float(v):.17g}" for v in values)


def _placement(T: np.ndarray) -> dict[str, str]:
    x, y, z, qx, qy, qz, qw = poses_from_matrices(np.asarray(T, dtype=float))[0]
    return {"pos": _fmt((x, y, z)), "quat": _fmt((qw, qx, qy, qz))}


def _numeric(value: Any) -> np.ndarray:
    """A pose at the zero configuration (a frame outside the simulated objects may move)."""
    if km.is_symbolic(value):
        value = km.subs(value, {s: 0.0 for s in km.free_symbols(value)}).to_numpy()
    return np.asarray(value, dtype=float).reshape(4, 4)


class _Builder:
    def __init__(
        self,
        model: Model,
        *,
        damping: float,
        frictionloss: float,
        part_mass: float,
        kv: float,
        timestep: float,
        fill_collisions: bool,
    ) -> None:
        self.model = model
        self.damping, self.frictionloss, self.part_mass = damping, frictionloss, part_mass
        self.kv, self.fill = kv, fill_collisions
        self.meshes = MeshAssets()
        self.joints: dict[str, SimJoint] = {}
        self.bases: dict[str, BaseDrive] = {}
        self.mimics: dict[str, tuple[str, float, float]] = {}
        self.root = ET.Element("mujoco", model="kineverse")
        ET.SubElement(
            self.root,
            "compiler",
            angle="radian",
            inertiafromgeom="false",
            balanceinertia="true",
            boundmass="0.001",
            boundinertia="1e-6",
        )
        # No gravity: real robots' controllers compensate it, and the kitchen's horizontally
        # hinged doors are held by springs, which URDF does not describe.
        ET.SubElement(
            self.root,
            "option",
            timestep=f"{timestep:g}",
            integrator="implicitfast",
            gravity="0 0 0",
        )
        visual = ET.SubElement(self.root, "visual")
        ET.SubElement(visual, "global", offwidth="1280", offheight="960")
        self.asset = ET.SubElement(self.root, "asset")
        ET.SubElement(
            self.asset,
            "texture",
            name="grid",
            type="2d",
            builtin="checker",
            width="512",
            height="512",
            rgb1=".82 .82 .80",
            rgb2=".72 .72 .70",
        )
        ET.SubElement(self.asset, "material", name="grid", texture="grid", texrepeat="8 8")
        self.world = ET.SubElement(self.root, "worldbody")
        ET.SubElement(self.world, "light", pos="0 0 4", dir="0 0 -1", directional="true")
        ET.SubElement(
            self.world,
            "geom",
            name="floor",
            type="plane",
            size="10 10 0.1",
            material="grid",
            contype="0",
            conaffinity="0",
            group="0",
        )
        self.actuators = ET.SubElement(self.root, "actuator")
        self.equality = ET.SubElement(self.root, "equality")

    # -- objects -------------------------------------------------------------------------------
    def add_object(self, path: Path, obj: ArticulatedObject, bit: int, robot: bool) -> None:
        children: dict[Path, list[Joint]] = {}
        incoming: Joint | None = None
        root = path / "links" / obj.root
        for joint in obj.joints.values():
            children.setdefault(joint.parent, []).append(joint)
            if joint.child == root:
                incoming = joint
        if incoming is None:
            pose = _numeric(self.model.get(root).pose)
        else:  # a base joint from a frame outside the object (world)
            pose = _numeric(self.model.get(incoming.parent).pose) @ incoming.origin
        self._body(self.world, path, root, pose, incoming, children, bit, robot)

    def _body(
        self,
        parent_el: ET.Element,
        obj: Path,
        link_path: Path,
        T_parent_body: np.ndarray,
        joint: Joint | None,
        children: dict[Path, list[Joint]],
        bit: int,
        robot: bool,
    ) -> None:
        body = ET.SubElement(
            parent_el, "body", {"name": str(link_path), **_placement(T_parent_body)}
        )
        link = self.model.get(link_path)
        if joint is not None:
            self._joint(body, obj, joint, robot)
        self._inertial(body, link, robot, movable=joint is not None)
        if isinstance(link, RigidBody):
            for k, shape in enumerate(link.visuals):
                self._geom(body, f"{link_path}/visual/{k}", shape, visual=True, bit=bit)
            shapes = link.collisions or (link.visuals if self.fill else ())
            for k, shape in enumerate(shapes):
                self._geom(body, f"{link_path}/collision/{k}", shape, visual=False, bit=bit)
        for child_joint in children.get(link_path, ()):
            self._body(
                body, obj, child_joint.child, child_joint.origin, child_joint, children, bit, robot
            )

    def _joint(self, body: ET.Element, obj: Path, joint: Joint, robot: bool) -> None:
        if isinstance(joint, FixedJoint):
            return
        if isinstance(joint, (OmniBaseJoint, DiffDriveJoint)):
            self._base(body, obj, joint)
            return
        if not isinstance(joint, (RevoluteJoint, PrismaticJoint)):
            raise SimulationError(
                f"joint {joint.name}: a {type(joint).__name__} cannot be simulated (supported: "
                "fixed, revolute, continuous, prismatic, mimic, omni and diff-drive bases)"
            )
        kind: Literal["hinge", "slide"] = "slide" if isinstance(joint, PrismaticJoint) else "hinge"
        lim = joint.limits
        lower, upper = lim.lower, lim.upper
        if lower is not None and lim.soft_lower is not None:  # a safety controller's limits:
            lower = max(lower, lim.soft_lower)  # the real robot keeps its joints inside them
        if upper is not None and lim.soft_upper is not None:
            upper = min(upper, lim.soft_upper)
        limited = lower is not None and upper is not None and not isinstance(joint, ContinuousJoint)
        attrs = {"name": joint.name, "type": kind, "axis": _fmt(joint.axis), "armature": "0.01"}
        if limited and lower is not None and upper is not None:
            attrs |= {"limited": "true", "range": _fmt((lower, upper))}
        else:
            attrs["limited"] = "false"
            lower = upper = None
        if robot:
            attrs["damping"] = "0.1"
        else:
            attrs |= {"damping": f"{self.damping:g}", "frictionloss": f"{self.frictionloss:g}"}
        ET.SubElement(body, "joint", attrs)
        actuated = robot and joint.mimic is None
        self.joints[joint.name] = SimJoint(
            joint.name, obj, kind, actuated, lower, upper, velocity_limit=lim.velocity
        )
        if joint.mimic is not None:
            m = joint.mimic
            self.mimics[joint.name] = (m.joint, m.multiplier, m.offset)
            coefficients = _fmt((m.offset, m.multiplier, 0, 0, 0))
            ET.SubElement(
                self.equality,
                "joint",
                {"joint1": joint.name, "joint2": m.joint, "polycoef": coefficients},
            )
        elif actuated:
            act = {"name": joint.name, "joint": joint.name, "kv": f"{self.kv:g}"}
            if lim.effort:
                act |= {"forcelimited": "true", "forcerange": _fmt((-lim.effort, lim.effort))}
            ET.SubElement(self.actuators, "velocity", act)

    def _base(self, body: ET.Element, obj: Path, joint: OmniBaseJoint | DiffDriveJoint) -> None:
        """x, y, θ as slide, slide, hinge joints, set kinematically by the simulation."""
        x, y, theta = (s.dof for s in joint.dofs())
        kinds: tuple[Literal["slide", "hinge"], ...] = ("slide", "slide", "hinge")
        for dof, kind, axis in zip((x, y, theta), kinds, ("1 0 0", "0 1 0", "0 0 1"), strict=True):
            attrs = {"name": dof, "type": kind, "axis": axis, "limited": "false", "armature": "1"}
            ET.SubElement(body, "joint", attrs)
            self.joints[dof] = SimJoint(dof, obj, kind, actuated=False)
        if isinstance(joint, OmniBaseJoint):
            self.bases[joint.name] = BaseDrive(
                joint.name,
                obj,
                "omni",
                (x, y, theta),
                linear_speed=joint.linear_speed,
                angular_speed=joint.angular_speed,
            )
        else:
            self.bases[joint.name] = BaseDrive(
                joint.name,
                obj,
                "diff-drive",
                (x, y, theta),
                wheel_radius=joint.wheel_radius,
                wheel_separation=joint.wheel_separation,
                wheel_speed=joint.wheel_speed,
                wheels=joint.wheel_joints,
            )

    def _inertial(self, body: ET.Element, link: Any, robot: bool, movable: bool) -> None:
        inertial = getattr(link, "inertial", None)
        if inertial is not None and inertial.mass > 0:
            ixx, ixy, ixz, iyy, iyz, izz = inertial.inertia
            T = np.asarray(inertial.T_link_com, dtype=float)
            R = T[:3, :3]  # MJCF takes a full inertia only in the body's axes
            inertia = R @ np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]) @ R.T
            ET.SubElement(
                body,
                "inertial",
                mass=f"{inertial.mass:g}",
                pos=_fmt(T[:3, 3]),
                fullinertia=_fmt(inertia[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]),
            )
            return
        mass = 0.05 if robot else self.part_mass
        if movable or not robot:
            ET.SubElement(
                body, "inertial", pos="0 0 0", mass=f"{mass:g}", diaginertia=_fmt([0.01 * mass] * 3)
            )

    def _geom(self, body: ET.Element, name: str, shape: Shape, *, visual: bool, bit: int) -> None:
        attrs = self._shape(shape.geometry)
        if attrs is None:
            return
        attrs |= {"name": name, **_placement(shape.T_link_shape)}
        if visual:
            attrs |= {"contype": "0", "conaffinity": "0", "group": "1", "rgba": ".7 .7 .72 1"}
        else:
            attrs |= {
                "contype": str(1 << bit),
                "conaffinity": str(_ALL & ~(1 << bit)),
                "group": "3",
                "rgba": ".9 .3 .3 .3",
            }
        ET.SubElement(body, "geom", attrs)

    def _shape(self, g: Geometry) -> dict[str, str] | None:
        if isinstance(g, Box):
            return {"type": "box", "size": _fmt(np.asarray(g.size) / 2)}
        if isinstance(g, Sphere):
            return {"type": "sphere", "size": _fmt((g.radius,))}
        if isinstance(g, Cylinder):
            return {"type": "cylinder", "size": _fmt((g.radius, g.length / 2))}
        if isinstance(g, Capsule):
            return {"type": "capsule", "size": _fmt((g.radius, g.length / 2))}
        if isinstance(g, Mesh):
            name = self.meshes.name(g)
            return None if name is None else {"type": "mesh", "mesh": name}
        return None

    def xml(self) -> str:
        for name, (file, scale) in self.meshes.meshes.items():
            ET.SubElement(self.asset, "mesh", name=name, file=file, scale=_fmt(scale))
        ET.indent(self.root)
        return ET.tostring(self.root, encoding="unicode")


def articulated_objects(model: Model) -> dict[Path, ArticulatedObject]:
    """Every articulated object of the model by path."""
    return dict(find_instances(model.get(""), Path(""), ArticulatedObject))


def build_mjcf(
    model: Model,
    *,
    objects: Sequence[PathLike] | None = None,
    robots: Sequence[PathLike] = (),
    damping: float = 20.0,
    frictionloss: float = 0.5,
    part_mass: float = 2.0,
    kv: float = 200.0,
    timestep: float = 0.002,
    fill_collisions: bool = True,
) -> MjcfScene:
    """The MJCF scene of ``objects`` (default: every articulated object in the model).

    ``robots`` get velocity actuators (gain ``kv``, force range = URDF effort) on their
    joints; every other object is passive, its joints with ``damping`` [N·s/m or
    N·m·s/rad], ``frictionloss`` and their position limits, bodies without inertia
    ``part_mass`` [kg]. Bodies without collision shapes collide with their visuals if
    ``fill_collisions`` (what the original's ``urdf_filler`` did for the kitchen). Geoms
    of one object never collide with each other (one contype bit per object).
    """
    found = articulated_objects(model)
    chosen = [Path(p) for p in objects] if objects is not None else list(found)
    robot_paths = tuple(Path(r) for r in robots)
    for p in (*chosen, *robot_paths):
        if p not in found:
            have = ", ".join(map(str, found))
            raise SimulationError(f"{p} is not an articulated object of the model (have: {have})")
    if len(chosen) > 30:
        raise SimulationError(f"at most 30 objects can be simulated, got {len(chosen)}")
    chosen = [p for p in robot_paths if p not in chosen] + chosen
    b = _Builder(
        model,
        damping=damping,
        frictionloss=frictionloss,
        part_mass=part_mass,
        kv=kv,
        timestep=timestep,
        fill_collisions=fill_collisions,
    )
    for bit, path in enumerate(chosen):
        b.add_object(path, found[path], bit, robot=path in robot_paths)
    return MjcfScene(
        xml=b.xml(),
        assets=b.meshes.assets,
        joints=b.joints,
        bases=b.bases,
        robots=robot_paths,
        objects=tuple(chosen),
        mimics=b.mimics,
        skipped_meshes=b.meshes.skipped,
    )
