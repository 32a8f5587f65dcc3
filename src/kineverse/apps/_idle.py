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
from ._drive import UnicycleGoal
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


def _subworld(model: Model, scene: Any, avoidance: Any) -> Any:
    """The scene's bodies the rows look at, moved by the robot's and the objects' DoF."""
    from ..geometry import Subworld

    bodies = sorted(avoidance.bodies | avoidance.others)
    symbols: set[km.Symbol] = set()
    for b in bodies:
        symbols |= frame_symbols(model, b)
    return Subworld(scene, bodies, sorted(symbols, key=lambda s: s.name))


class IdleController:
    """Velocity goals with gain ``gain`` [1/s]: every resting-pose joint to its value, the
    base to the waiting pose, the camera's view axis to a z component of
    ``camera_z`` and its gaze on a point sweeping along the kitchen,
    (1.5, 0.5 + 2 cos(ω t), 0.5) m (the original's), with ω = ``sweep`` rad/s.

    A differential drive gets its base goals as a forward speed and a turn rate from
    :class:`UnicycleGoal` (turn towards the pose, drive, turn to its heading), weighted
    above the gaze so the head, not the base, follows the sweep. ``avoid``
    (:class:`~kineverse.motion.AvoidanceOptions`) with the collision ``scene``: rows that
    keep the robot's links clear of the objects while it tucks, turns and drives."""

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
        scene: Any = None,
        avoid: Any = None,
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
        self.waiting, self.base = tuple(setup.waiting), base
        self.drive: UnicycleGoal | None = None
        self._drive_goals: tuple[km.Symbol, ...] = ()
        if isinstance(base, DiffDriveJoint):  # forward speed and turn rate goals
            self.drive = UnicycleGoal(gain=gain)
            self._drive_goals = (km.Position("idle/drive/forward"), km.Position("idle/drive/turn"))
            x, y, theta = base.coordinates()
            th = base.dofs()[2]
            forward = km.cos(th) * rate(x, u) + km.sin(th) * rate(y, u)
            for name, e, g in zip(("forward", "turn"), (forward, rate(theta, u)),
                                  self._drive_goals, strict=True):  # fmt: skip
                soft.append(SoftConstraint(f"drive {name}", g, g, e, weight=2.0))
        else:
            for k, e in enumerate(base.dofs()):
                goal = gain * (setup.waiting[k] - e)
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
        self.avoidance, self._subworld = None, None
        if avoid is not None and scene is not None:
            self.avoidance = avoid.rows(scene, u, setup.prefix)
            constraints = {**constraints, **self.avoidance.constraints}
            soft.extend(self.avoidance.soft)
            self._subworld = _subworld(model, scene, self.avoidance)
        rows = self.avoidance.parameters if self.avoidance is not None else ()
        self.qp = QPController(
            controlled, constraints, soft, dt=dt, backend=backend,
            parameters=(*self.poi, *self._drive_goals, *rows),
        )  # fmt: skip

    def point_of_interest(self, t: float) -> np.ndarray:
        return np.array([1.5, 0.5 + 2.0 * math.cos(self.sweep * t), 0.5])

    def base_pose(self, state: dict[km.Symbol, float]) -> tuple[float, float, float]:
        x, y, theta = (state.get(s, 0.0) for s in self.base.dofs())
        return x, y, theta

    def step(
        self,
        state: dict[km.Symbol, float],
        t: float,
        dt: float,
        *,
        goal: tuple[float, float, float] | None = None,
        look_at: np.ndarray | None = None,
    ) -> dict[km.Symbol, float]:
        """Velocity commands at ``state`` and time ``t`` [s] over the period ``dt``;
        ``goal``: a base pose other than the waiting pose (a differential drive's only;
        e.g. in front of a part to push), ``look_at``: a point to look at instead of the
        sweep. With avoidance rows, ``state`` holds the avoided objects' DoF too (their
        tracked values: an open drawer is avoided where it is)."""
        poi = self.point_of_interest(t) if look_at is None else np.asarray(look_at, float)
        parameters = [poi]
        if self.drive is not None:
            parameters.append(np.array(self.drive(self.base_pose(state), goal or self.waiting)))
        if self.avoidance is not None and self._subworld is not None:
            self._subworld.update(state)
            parameters.append(self.avoidance.parameter_values(state, dt))
        return self.qp.solve(state, parameters=np.concatenate(parameters), dt=dt)
