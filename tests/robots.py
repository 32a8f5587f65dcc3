"""Locations of the robot and environment descriptions used by the tests."""

from __future__ import annotations

import pathlib
import sysconfig

from kineverse import assets

DATA = assets.ROOT  # the data the project ships (kineverse.assets), one folder per package


def _erd_root() -> pathlib.Path:
    for key in ("purelib", "platlib"):
        root = pathlib.Path(sysconfig.get_paths()[key]) / "cmeel.prefix" / "share"
        if (root / "example-robot-data").is_dir():
            return root / "example-robot-data" / "robots"
    raise RuntimeError("example-robot-data is not installed: pip install -e '.[test]'")


ERD = _erd_root()

URDFS = {
    "pr2": ERD / "pr2_description/urdf/pr2.urdf",
    "tiago": ERD / "tiago_description/robots/tiago.urdf",
    "panda": ERD / "panda_description/urdf/panda.urdf",
    "ur5": ERD / "ur_description/urdf/ur5_robot.urdf",
    "fetch": DATA / "fetch_description/robots/fetch.urdf",
    "kitchen": DATA / "iai_kitchen/urdf_obj/IAI_kitchen.urdf",
    "testbot": DATA / "kineverse/urdf/testbot.urdf",
    "microwave": DATA / "kineverse/urdf/microwave.urdf",
    "fetch_thesis": DATA / "kineverse_experiment_world/urdf/fetch.urdf",
}
