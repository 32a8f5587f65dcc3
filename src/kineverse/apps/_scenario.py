"""The full kitchen system's scenario (thesis §4.2.4, experiments.md §7): the IAI kitchen
and a robot on a base joint at the world origin, with the links and poses the programs
need."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

from .. import assets
from .. import math as km
from ..errors import KineverseError
from ..kinematics import DiffDriveJoint, Frame, OmniBaseJoint, find_wheels, insert_joint, load_urdf
from ..model import Append, Create, Model, Path

__all__ = ["KITCHEN", "ROBOTS", "RobotSetup", "part_bodies", "robot_setup", "scenario_model"]

KITCHEN = "iai_kitchen"
ROBOTS = ("pr2", "fetch", "fetch-omni")

#: tucked arms (experiments.md §6.3), by URDF joint name
_TUCKED = {
    "pr2": {
        "l_elbow_flex_joint": -2.1213,
        "r_elbow_flex_joint": -2.1213,
        "l_shoulder_lift_joint": 1.2963,
        "r_shoulder_lift_joint": 1.2963,
        "l_wrist_flex_joint": -1.05,
        "r_wrist_flex_joint": -1.05,
        "torso_lift_joint": 0.16825,
    },
    "fetch": {
        "torso_lift_joint": 0.2,
        "shoulder_pan_joint": 1.32,
        "shoulder_lift_joint": 1.4,
        "upperarm_roll_joint": -0.2,
        "elbow_flex_joint": 1.72,
        "forearm_roll_joint": 0.0,
        "wrist_flex_joint": 1.66,
        "wrist_roll_joint": 0.0,
    },
}

#: contact link, camera link and its view axis (PR2: head_plate_frame's +x stands in
#: for the thesis' head_mount_link, which example-robot-data's PR2 does not have)
_LINKS = {
    "pr2": ("r_gripper_r_finger_tip_link", "head_plate_frame", (1.0, 0.0, 0.0)),
    "fetch": ("gripper_link", "head_camera_link", (1.0, 0.0, 0.0)),
}


#: links next to the contact link that touch the part with it (no avoidance rows)
_HAND = {"fetch": ("l_gripper_finger_link", "r_gripper_finger_link", "wrist_roll_link")}


def part_bodies(model: Model, target: str) -> dict[str, list[Path]]:
    """The bodies of each of the other parts (by DoF) of ``target``'s object."""
    from ..kinematics import bodies_moving_with

    obj = target.split("/joints/", 1)[0]
    mine = set(bodies_moving_with(model, [km.Position(target)]))
    out: dict[str, list[Path]] = {}
    for joint in model.get(obj).joints.values():
        for s in joint.dofs():
            if s.dof != target:
                out[s.dof] = [b for b in bodies_moving_with(model, [s]) if b not in mine]
    return {d: b for d, b in out.items() if b}


@dataclass(frozen=True)
class RobotSetup:
    """What the programs need to know of a robot: its model path, base joint and kind,
    the link that pushes, the camera link and its view axis, the resting pose (joint
    names → q) and the waiting pose (x, y, θ) of the idle behaviour; ``approach``: for a
    base that cannot move sideways, the distance [m] in front of a part the base drives
    to before it pushes (None: push from where it stands)."""

    name: str
    prefix: str
    base_kind: str
    contact_link: str
    camera: str
    camera_axis: tuple[float, float, float]
    rest: dict[str, float] = field(default_factory=dict)
    waiting: tuple[float, float, float] = (0.0, 0.0, 0.0)
    approach: float | None = None  # a diff drive's standoff in front of a part to push [m]

    @property
    def base(self) -> str:
        return f"{self.prefix}/joints/base"

    def pushing_controller(
        self, model: Model, scene: Any, target: str, *, goal: float, backend: Any = "c"
    ) -> Any:
        """A :class:`~kineverse.motion.PushingController` that drives the DoF ``target``
        to ``goal`` with this robot's pushing link, looking at it with its camera, for a
        closed loop at 50 Hz on measured robot states and a tracked (lagging, noisy)
        ``target``: the robot follows its push (``follow_rate`` 1/s) and its touch
        corrects the tracked value (``contact_correction``). A differential drive turns
        where it may sweep the object's other parts or drive into it: its links (but the
        hand) get soft avoidance rows against the object (the tidy-up behaviour takes
        the closed parts out of them per cycle, ``avoidance.ignore``, so a closed
        drawer's front beside the pushed one does not hold the arm off)."""
        from ..motion import AvoidanceOptions, PushingController

        avoid = None
        if self.base_kind == "diff-drive":  # it turns where it may sweep other parts
            hand = tuple(f"{self.prefix}/links/{n}" for n in _HAND.get(self.name, ()))
            part_of = target.split("/joints/", 1)[0]  # the pushed part's object
            avoid = AvoidanceOptions(part_of, weight=10.0, ignore=hand)
        return PushingController(
            model,
            scene,
            robot=self.prefix,
            contact_link=f"{self.prefix}/links/{self.contact_link}",
            target=km.Position(target),
            goal=goal,
            base=self.base,
            camera=f"{self.prefix}/links/{self.camera}",
            camera_axis=self.camera_axis,
            follow_rate=1.0,
            contact_correction=True,
            avoid=avoid,
            backend=backend,
            dt=0.02,
        )


def robot_setup(robot: str) -> RobotSetup:
    """``pr2`` (omni base), ``fetch`` (differential drive) or ``fetch-omni``."""
    if robot not in ROBOTS:
        raise KineverseError(f"unknown robot {robot!r}; choose one of {', '.join(ROBOTS)}")
    name = "pr2" if robot == "pr2" else "fetch"
    link, camera, axis = _LINKS[name]
    rest = {k: v for k, v in _TUCKED[name].items()}
    kind = "diff-drive" if robot == "fetch" else "omni"
    approach = None
    return RobotSetup(name, name, kind, link, camera, axis, rest, approach=approach)


def scenario_model(robot: str) -> Model:
    """A model holding the world frame, the kitchen at ``iai_kitchen`` (visuals copied to
    collisions, as the original's ``urdf_filler``) and the robot on its base joint."""
    setup = robot_setup(robot)
    model = Model()
    model.append("create world", Create("world", Frame()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # Fetch's missing base_link.dae
        load_urdf(
            model, assets.urdf("iai_kitchen"), prefix=KITCHEN, copy_visuals_to_collisions=True
        )
        urdf = assets.urdf("pr2" if setup.name == "pr2" else "fetch")
        prefix = load_urdf(model, urdf, prefix=setup.prefix)
    root = prefix / "links" / model.get(prefix).root
    joint: OmniBaseJoint | DiffDriveJoint
    if setup.base_kind == "omni":  # the thesis' limits (experiments.md §2.3)
        joint = OmniBaseJoint(setup.base, Path("world"), root, linear_speed=1.0, angular_speed=0.6)
    else:
        wheels = find_wheels(model, prefix)
        joint = DiffDriveJoint(
            setup.base,
            Path("world"),
            root,
            wheel_radius=wheels.radius,
            wheel_separation=wheels.separation,
            wheel_speed=17.4,
            wheel_joints=(str(wheels.left), str(wheels.right)),
        )
    insert_joint(model, setup.base, joint, after=f"create {root}")
    return model


def upload_changes(robot: str) -> list[Append]:
    """The scenario's operations as one batch for a model server."""
    return [Append(tag, op) for tag, op in scenario_model(robot).operations]
