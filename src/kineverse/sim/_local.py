"""Objects only the simulator knows: URDF files loaded into a model of their own, each
root fixed to the world at a pose, simulated and observed but never sent to the server
(e.g. a cabinet whose articulation the robot has to learn)."""

from __future__ import annotations

import re
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path as FilePath

import numpy as np

from ..kinematics import FixedJoint, Frame, insert_joint, load_urdf
from ..model import Create, Model, Path
from ._types import SimulationError

__all__ = ["LocalObject", "local_model", "parse_local_object"]


@dataclass(frozen=True)
class LocalObject:
    """URDF ``file`` at model path ``prefix``, its root at (``x``, ``y``) [m] turned by
    ``yaw`` [rad] about the world's z axis."""

    file: str
    prefix: str
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    @property
    def pose(self) -> np.ndarray:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        T = np.eye(4)
        T[:2, :2] = [[c, -s], [s, c]]
        T[:2, 3] = (self.x, self.y)
        return T


_SPEC = re.compile(r"^(?P<file>[^=@]+)(=(?P<prefix>[^=@/\s]+))?(@(?P<pose>[^@]+))?$")


def parse_local_object(text: str) -> LocalObject:
    """``FILE[=PREFIX][@X,Y,YAW]`` (PREFIX: the file's stem by default; pose in m, rad)."""
    m = _SPEC.match(text.strip())
    pose: list[float] = []
    if m is not None and m["pose"]:
        try:
            pose = [float(v) for v in m["pose"].split(",")]
        except ValueError:
            pose = []
    if m is None or (m["pose"] and (len(pose) != 3 or not np.isfinite(pose).all())):
        raise SimulationError(
            f"local object {text!r} is not FILE[=PREFIX][@X,Y,YAW] "
            "(e.g. cabinet.urdf=cabinet@1.65,2.95,3.1416)"
        )
    file = m["file"]
    if not FilePath(file).is_file():
        raise SimulationError(f"local object {text!r}: no file {file}")
    return LocalObject(file, m["prefix"] or FilePath(file).stem, *(pose or (0.0, 0.0, 0.0)))


def local_model(objects: Sequence[LocalObject], packages: Mapping[str, str] | None = None) -> Model:
    """A model of ``objects`` (with a ``world`` frame), each loaded from its URDF (its
    ``package://`` meshes found in ``packages`` first) and its root fixed to the world at
    its pose (joint ``<prefix>/joints/place``)."""
    model = Model()
    model.append("create world", Create("world", Frame()))
    for o in objects:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # e.g. visual meshes missing
            prefix = load_urdf(model, o.file, prefix=o.prefix, packages=packages)
        root = prefix / "links" / model.get(prefix).root
        place = FixedJoint(str(prefix / "joints" / "place"), Path("world"), root, origin=o.pose)
        insert_joint(model, place.name, place, after=f"create {root}")
    return model
