"""The tidy-up behaviour's idle controller (experiments.md §7): tuck the arms, return to
the waiting pose, keep the camera tilted down and sweep the gaze along the kitchen."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .. import math as km
from ..kinematics import DiffDriveJoint, OmniBaseJoint, frame_symbols, frames
from ..model import Constraint, Model, Path
from ..motion import ControlledValue, QPController, SoftConstraint, rate
from ._scenario import RobotSetup

__all__ = ["IdleController", "robot_controls", "robot_positions"]


def robot_positions(model: Model, setup: RobotSetup) -> set[km.Symbol]:
    """The position symbols that move the robot's frames (base and joints)."""
    positions: set[km.Symbol] = set()
    for path in frames(model, setup.prefix):
        positions |= frame_symbols(model, path)
    return positions


def robot_controls(
    model: Model, setup: RobotSetup
) -> tuple[list[ControlledValue], dict[Any, Constraint], Any]:
    """The robot's controlled velocities (joints; omni ẋ, ẏ, θ̇ or diff-drive wheels), the
    model's constraints on them (an omni base's ẋ² + ẏ² ≤ v² as the box |ẋ|, |ẏ| ≤ v/√2,
    a row the QP can linearise; safety-controller soft limits left out) and the base
    joint."""
    base = model.get(setup.base)
    positions = robot_positions(model, setup)
    extra: list[km.Symbol] = []
    if isinstance(base, DiffDriveJoint):
        positions -= set(base.dofs())
        extra = [w for w in base.wheels if w.integral() not in positions]
    ordered = sorted(positions, key=lambda s: s.name)
    velocities = [s.derivative() for s in ordered] + extra
    constraints: dict[Any, Constraint] = {  # a safety controller's soft limits: not hard
        k: c
        for k, c in model.constraints_affecting(set(ordered) | set(velocities)).items()
        if not str(k).endswith("soft_position")
    }
    controlled = []
    for v in velocities:
        weight = 0.05 if isinstance(base, OmniBaseJoint) and v.integral() in base.dofs() else 0.01
        controlled.append(ControlledValue(v, weight=0.001 if v in extra else weight))
    if isinstance(base, OmniBaseJoint) and base.linear_speed:
        constraints = {k: c for k, c in constraints.items() if not str(k).endswith("linear_speed")}
        vx, vy, _ = (s.derivative() for s in base.dofs())
        box = base.linear_speed / math.sqrt(2)
        constraints[f"{setup.base}/vx"] = Constraint(-box, box, vx)
        constraints[f"{setup.base}/vy"] = Constraint(-box, box, vy)
    return controlled, constraints, base


class IdleController:
    """Velocity goals with gain ``gain`` [1/s]: every resting-pose joint to its value, the
    base to the waiting pose, the camera's view axis to a z component of
    ``camera_z`` and its gaze on a point sweeping along the kitchen,
    (1.5, 0.5 + 2 cos(ω t), 0.5) m (the original's), with ω = ``sweep`` rad/s."""

    def __init__(
        self,
        model: Model,
        setup: RobotSetup,
        *,
        gain: float = 1.0,
        camera_z: float = -0.2,
        sweep: float = 0.3,
        dt: float = 0.02,
        backend: Any = "c",
    ) -> None:
        self.sweep = sweep
        controlled, constraints, base = robot_controls(model, setup)
        u = [c.symbol for c in controlled]
        soft: list[SoftConstraint] = []
        joints = model.get(setup.prefix).joints
        for name, p in setup.rest.items():
            for s in joints[name].dofs():
                goal = gain * (p - s)
                soft.append(SoftConstraint(f"tuck {name}", goal, goal, rate(s, u), weight=1.0))
        coordinates = base.coordinates() if isinstance(base, DiffDriveJoint) else base.dofs()
        for k, e in enumerate(coordinates):
            goal = gain * (setup.waiting[k] - base.dofs()[k])
            soft.append(SoftConstraint(f"waiting {k}", goal, goal, rate(e, u), weight=0.5))
        cam = km.as_expr(model.get(Path(setup.prefix) / "links" / setup.camera / "pose"))
        view = cam[:3, :3] @ km.vector(list(setup.camera_axis))
        z = view[2]
        soft.append(
            SoftConstraint("camera tilt", gain * (camera_z - z), gain * (camera_z - z),
                           rate(z, u), weight=0.5)
        )  # fmt: skip
        self.poi = tuple(km.Position(f"idle/poi/{c}") for c in "xyz")
        c2o = km.vector(list(self.poi)) - km.position_of(cam)[:3]
        gaze = 1 - km.dot(c2o, view) / km.norm(c2o)
        soft.append(SoftConstraint("gaze", -5 * gaze, -5 * gaze, rate(gaze, u), weight=1.0))
        self.qp = QPController(
            controlled, constraints, soft, dt=dt, backend=backend, parameters=self.poi
        )

    def point_of_interest(self, t: float) -> np.ndarray:
        return np.array([1.5, 0.5 + 2.0 * math.cos(self.sweep * t), 0.5])

    def step(self, state: dict[km.Symbol, float], t: float, dt: float) -> dict[km.Symbol, float]:
        """Velocity commands at ``state`` and time ``t`` [s] over the period ``dt``."""
        return self.qp.solve(state, parameters=self.point_of_interest(t), dt=dt)
