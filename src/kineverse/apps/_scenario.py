"""The full kitchen system's scenario (thesis §4.2.4, experiments.md §7): the IAI kitchen
and a robot on a base joint at the world origin, with the links and poses the programs
need."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

from .. import assets
from ..demos._pushing_world import LINKS, TUCKED, _pr2_urdf
from ..errors import KineverseError
from ..kinematics import DiffDriveJoint, Frame, OmniBaseJoint, find_wheels, insert_joint, load_urdf
from ..model import Append, Create, Model, Path

__all__ = ["KITCHEN", "ROBOTS", "RobotSetup", "robot_setup", "scenario_model"]

KITCHEN = "iai_kitchen"
ROBOTS = ("pr2", "fetch", "fetch-omni")


@dataclass(frozen=True)
class RobotSetup:
    """What the programs need to know of a robot: its model path, base joint and kind,
    the link that pushes, the camera link and its view axis, the resting pose (joint
    names → q) and the waiting pose (x, y, θ) of the idle behaviour."""

    name: str
    prefix: str
    base_kind: str
    contact_link: str
    camera: str
    camera_axis: tuple[float, float, float]
    rest: dict[str, float] = field(default_factory=dict)
    waiting: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def base(self) -> str:
        return f"{self.prefix}/joints/base"


def robot_setup(robot: str) -> RobotSetup:
    """``pr2`` (omni base), ``fetch`` (differential drive) or ``fetch-omni``."""
    if robot not in ROBOTS:
        raise KineverseError(f"unknown robot {robot!r}; choose one of {', '.join(ROBOTS)}")
    name = "pr2" if robot == "pr2" else "fetch"
    link, camera, axis = LINKS[name]
    rest = {k: v for k, v in TUCKED[name].items()}
    kind = "diff-drive" if robot == "fetch" else "omni"
    return RobotSetup(name, name, kind, link, camera, axis, rest)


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
        urdf = _pr2_urdf() if setup.name == "pr2" else assets.urdf("fetch")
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
