"""The pushing experiment's world (thesis §4.2.3, experiments.md §6): a robot on a base
joint at the world origin and the IAI kitchen, with the collision scene."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import assets
from .. import math as km
from ..errors import KineverseError
from ..kinematics import DiffDriveJoint, Frame, OmniBaseJoint, insert_joint, load_urdf
from ..model import Create, Model, Path

ROBOTS = ("pr2", "fetch-omni", "fetch-diff")

#: the 12 handles of experiments.md §6.2, in order (9 drawers, 3 doors)
PARTS = (
    "iai_fridge_door_handle",
    "fridge_area_lower_drawer_handle",
    "oven_area_area_left_drawer_handle",
    "oven_area_area_middle_lower_drawer_handle",
    "oven_area_area_middle_upper_drawer_handle",
    "oven_area_area_right_drawer_handle",
    "oven_area_oven_door_handle",
    "sink_area_dish_washer_door_handle",
    "sink_area_left_bottom_drawer_handle",
    "sink_area_left_middle_drawer_handle",
    "sink_area_left_upper_drawer_handle",
    "sink_area_trash_drawer_handle",
)


@dataclass
class World:
    """Model, collision scene and the names a pushing controller needs."""

    robot: str
    model: Model
    scene: Any
    prefix: Path
    base: Path
    contact_link: Path
    camera: Path
    camera_axis: tuple[float, float, float]
    start: dict[km.Symbol, float]

    def target(self, part: str) -> km.Symbol:
        """The DoF that moves a kitchen part (a handle link's name)."""
        body = self.model.get(Path("kitchen/links") / part)
        found = sorted(body.symbols, key=lambda s: s.name)
        if len(found) != 1:
            raise KineverseError(f"{part} moves with {len(found)} DoFs, not one")
        return found[0]


def build(robot: str, *, base_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> World:
    """The robot (``pr2``, ``fetch-omni`` or ``fetch-diff``) at ``base_pose`` (x, y, yaw)
    with tucked arms, and the kitchen with every DoF at 0."""
    from ..geometry import CollisionScene

    if robot not in ROBOTS:
        raise KineverseError(f"unknown robot {robot!r}; choose {', '.join(ROBOTS)}")
    name = "pr2" if robot == "pr2" else "fetch"
    model = Model()
    model.append("create world", Create("world", Frame()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        prefix = load_urdf(model, assets.urdf(name), prefix=name)
        load_urdf(
            model, assets.urdf("iai_kitchen"), prefix="kitchen", copy_visuals_to_collisions=True
        )
    root = prefix / "links" / model.get(prefix).root
    base = prefix / "joints" / "base"
    joint: Any
    if robot == "fetch-diff":
        joint = DiffDriveJoint(
            str(base),
            Path("world"),
            root,
            wheel_radius=0.06,
            wheel_separation=0.3748,
            wheel_speed=17.4,
        )
    else:
        joint = OmniBaseJoint(str(base), Path("world"), root, linear_speed=1.0, angular_speed=0.6)
    insert_joint(model, base, joint, after=f"create {root}")
    scene = CollisionScene(model, on_error="warn")
    x, y, yaw = joint.dofs()
    start = {x: base_pose[0], y: base_pose[1], yaw: base_pose[2]}
    joints = model.get(prefix).joints
    from ..apps import robot_setup  # here: the CLI reads PARTS without the motion extra

    setup = robot_setup("pr2" if name == "pr2" else "fetch-omni")  # tucked, links, camera
    for jname, value in setup.rest.items():
        for s in joints[jname].dofs():
            start[s] = value
    link, camera, axis = setup.contact_link, setup.camera, setup.camera_axis
    return World(
        robot,
        model,
        scene,
        prefix,
        base,
        prefix / "links" / link,
        prefix / "links" / camera,
        axis,
        start,
    )


def pose(model: Model, frame: Path, state: dict[km.Symbol, float]) -> np.ndarray:
    """A frame's numeric pose at ``state``."""
    e = km.as_expr(model.get(frame / "pose"))
    return km.subs(e, {s: state.get(s, 0.0) for s in km.free_symbols(e)}).to_numpy()
