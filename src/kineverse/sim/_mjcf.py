"""MJCF generated from the Kineverse model: the body tree of each articulated object,
joints with their limits, velocity actuators for robots, damping for passive objects,
meshes as assets and per-object collision masks (no contacts within one object)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from typing import Literal

import numpy as np

from ..kinematics import (
    ArticulatedObject,
    ContinuousJoint,
    DiffDriveJoint,
    FixedJoint,
    Joint,
    OmniBaseJoint,
    PrismaticJoint,
    RevoluteJoint,
    RigidBody,
)
from ..model import Model, Path, PathLike, find_instances
from ._meshes import MeshAssets, MeshFiles
from ._mjcf_parts import (
    base_drive,
    base_joints,
    fmt,
    geom,
    inertial,
    numeric,
    placement,
    unsupported,
)
from ._types import BaseDrive, MjcfScene, SimJoint, SimulationError

__all__ = ["articulated_objects", "build_mjcf"]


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
        mesh_files: MeshFiles | None,
    ) -> None:
        self.model = model  # of the object being added
        self.damping, self.frictionloss, self.part_mass = damping, frictionloss, part_mass
        self.kv, self.fill = kv, fill_collisions
        self.meshes = MeshAssets(mesh_files)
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
    def add_object(
        self, model: Model, path: Path, obj: ArticulatedObject, bit: int, robot: bool
    ) -> None:
        self.model = model
        children: dict[Path, list[Joint]] = {}
        incoming: Joint | None = None
        root = path / "links" / obj.root
        for joint in obj.joints.values():
            children.setdefault(joint.parent, []).append(joint)
            if joint.child == root:
                incoming = joint
        if incoming is None:
            pose = numeric(self.model.get(root).pose)
        else:  # a base joint from a frame outside the object (world)
            pose = numeric(self.model.get(incoming.parent).pose) @ incoming.origin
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
            parent_el, "body", {"name": str(link_path), **placement(T_parent_body)}
        )
        link = self.model.get(link_path)
        if joint is not None:
            self._joint(body, obj, joint, robot)
        inertial(body, link, robot=robot, movable=joint is not None, part_mass=self.part_mass)
        if isinstance(link, RigidBody):
            for k, shape in enumerate(link.visuals):
                name = f"{link_path}/visual/{k}"
                geom(body, name, shape, self.meshes, visual=True, bit=bit)
            shapes = link.collisions or (link.visuals if self.fill else ())
            for k, shape in enumerate(shapes):
                name = f"{link_path}/collision/{k}"
                geom(body, name, shape, self.meshes, visual=False, bit=bit)
        for child_joint in children.get(link_path, ()):
            self._body(
                body, obj, child_joint.child, child_joint.origin, child_joint, children, bit, robot
            )

    def _joint(self, body: ET.Element, obj: Path, joint: Joint, robot: bool) -> None:
        if isinstance(joint, FixedJoint):
            return
        if isinstance(joint, (OmniBaseJoint, DiffDriveJoint)):
            for sim_joint in base_joints(body, obj, joint):
                self.joints[sim_joint.name] = sim_joint
            self.bases[joint.name] = base_drive(obj, joint)
            return
        if not isinstance(joint, (RevoluteJoint, PrismaticJoint)):
            raise SimulationError(
                f"joint {joint.name}: a {type(joint).__name__} cannot be simulated"
            )
        kind: Literal["hinge", "slide"] = "slide" if isinstance(joint, PrismaticJoint) else "hinge"
        lim = joint.limits
        lower, upper = lim.lower, lim.upper
        if lower is not None and lim.soft_lower is not None:  # a safety controller's limits:
            lower = max(lower, lim.soft_lower)  # the real robot keeps its joints inside them
        if upper is not None and lim.soft_upper is not None:
            upper = min(upper, lim.soft_upper)
        limited = lower is not None and upper is not None and not isinstance(joint, ContinuousJoint)
        attrs = {"name": joint.name, "type": kind, "axis": fmt(joint.axis), "armature": "0.01"}
        if limited and lower is not None and upper is not None:
            attrs |= {"limited": "true", "range": fmt((lower, upper))}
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
            coefficients = fmt((m.offset, m.multiplier, 0, 0, 0))
            ET.SubElement(
                self.equality,
                "joint",
                {"joint1": joint.name, "joint2": m.joint, "polycoef": coefficients},
            )
        elif actuated:
            act = {"name": joint.name, "joint": joint.name, "kv": f"{self.kv:g}"}
            if lim.effort:
                act |= {"forcelimited": "true", "forcerange": fmt((-lim.effort, lim.effort))}
            ET.SubElement(self.actuators, "velocity", act)

    def xml(self) -> str:
        for name, (file, scale) in self.meshes.meshes.items():
            ET.SubElement(self.asset, "mesh", name=name, file=file, scale=fmt(scale))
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
    local: Model | None = None,
    skip_unsupported: bool = False,
    mesh_files: MeshFiles | None = None,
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

    ``local``: a second model whose objects are simulated too (and shadow ``model``'s
    objects of the same path) — objects only the simulator knows, e.g. a cabinet whose
    articulation the robot has to learn. With ``skip_unsupported`` an object with a joint
    MuJoCo cannot stand for is left out (named in ``skipped_objects``) instead of raising.
    ``mesh_files`` caches the mesh files between builds.
    """
    found = {p: (model, o) for p, o in articulated_objects(model).items()}
    if local is not None:
        found |= {p: (local, o) for p, o in articulated_objects(local).items()}
    chosen = [Path(p) for p in objects] if objects is not None else list(found)
    robot_paths = tuple(Path(r) for r in robots)
    for p in (*chosen, *robot_paths):
        if p not in found:
            have = ", ".join(map(str, found))
            raise SimulationError(f"{p} is not an articulated object of the model (have: {have})")
    chosen = [p for p in robot_paths if p not in chosen] + chosen
    skipped: dict[str, str] = {}
    for p in list(chosen):
        why = unsupported(found[p][1])
        if why is not None:
            if not skip_unsupported or p in robot_paths:
                raise SimulationError(why)
            skipped[str(p)] = why
            chosen.remove(p)
    if len(chosen) > 30:
        raise SimulationError(f"at most 30 objects can be simulated, got {len(chosen)}")
    b = _Builder(
        model,
        damping=damping,
        frictionloss=frictionloss,
        part_mass=part_mass,
        kv=kv,
        timestep=timestep,
        fill_collisions=fill_collisions,
        mesh_files=mesh_files,
    )
    for bit, path in enumerate(chosen):
        owner, obj = found[path]
        b.add_object(owner, path, obj, bit, robot=path in robot_paths)
    return MjcfScene(
        xml=b.xml(),
        assets=b.meshes.assets,
        joints=b.joints,
        bases=b.bases,
        robots=robot_paths,
        objects=tuple(chosen),
        mimics=b.mimics,
        skipped_meshes=b.meshes.skipped,
        skipped_objects=skipped,
    )
