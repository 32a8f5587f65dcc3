"""The gallery's robot examples: the thesis' Fetch files (chain, tree, mimic gripper, the
differential drive) and example-robot-data's PR2."""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np

from .. import assets
from .. import math as km
from ..kinematics import DiffDriveJoint, Frame, frames, insert_joint, load_urdf
from ..model import Create, Model, Path
from ._gallery_draw import numeric, symbols_of

DATA = assets.ROOT


def _urdf(file: str, prefix: str) -> Model:
    m = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        load_urdf(m, DATA / file, prefix=prefix)
    return m


def _fk_close(m: Model, state: dict) -> bool:
    return all(np.all(np.isfinite(numeric(f.pose, state))) for f in frames(m).values())


def fetch_chain() -> tuple[Model, dict, Callable[[], bool]]:
    m = _urdf("kineverse_experiment_world/urdf/fetch_arm_no_gripper.urdf", "arm")
    state = {s: 0.4 for f in frames(m).values() for s in symbols_of(f.pose)}
    return m, state, lambda: _fk_close(m, state)


def fetch_tree() -> tuple[Model, dict, Callable[[], bool]]:
    m = _urdf("kineverse_experiment_world/urdf/fetch_arm_head_torso_no_gripper.urdf", "fetch")
    state = {s: 0.3 for f in frames(m).values() for s in symbols_of(f.pose)}
    return m, state, lambda: _fk_close(m, state)


def gripper_mimic() -> tuple[Model, dict, Callable[[], bool]]:
    m = _urdf("kineverse_experiment_world/urdf/fetch_gripper.urdf", "gripper")
    obj = m.get("gripper")
    dofs = [s for j in obj.joints.values() for s in j.dofs()]
    state = {s: 0.03 for s in dofs}

    def check() -> bool:  # one DoF drives both fingers
        return (
            len(dofs) == 1 and len({s for f in frames(m).values() for s in symbols_of(f.pose)}) == 1
        )

    return m, state, check


def fetch_diffdrive() -> tuple[Model, dict, Callable[[], bool]]:
    m = _urdf("fetch_description/robots/fetch.urdf", "fetch")
    m.insert_before("create fetch", "create world", Create("world", Frame()))
    base = DiffDriveJoint(
        "fetch/joints/base",
        Path("world"),
        Path("fetch/links/base_link"),
        wheel_radius=0.06,
        wheel_separation=0.3748,
    )
    insert_joint(m, "fetch/joints/base", base, after="create fetch/links/base_link")
    gripper = km.position_of(m.get("fetch/links/gripper_link/pose"))
    state = {s: 0.2 for s in symbols_of(gripper)}

    def check() -> bool:  # eq. 4.9: wheels move the gripper in x and y, never in z
        wl, _ = base.wheels
        return wl in km.gradient(gripper[0]) and wl not in km.gradient(gripper[2])

    return m, state, check


def pr2() -> tuple[Model, dict, Callable[[], bool]]:
    m = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        load_urdf(m, assets.urdf("pr2"), prefix="pr2")
    state = {s: 0.1 for f in frames(m).values() for s in symbols_of(f.pose)}
    return m, state, lambda: _fk_close(m, state)
