"""The parts of a pushing problem around its controller: the robot's side (controlled
values, weights, model constraints), the goals (reach, close, look at) and the offline
run that integrates the commands (:class:`PushResult`)."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import math as km
from ..errors import KineverseError
from ..kinematics import DiffDriveJoint, OmniBaseJoint, frame_symbols, frames
from ..model import Constraint, Model, PathLike
from ._contact import ContactModel, Navigation, rate
from ._integrator import Integrator
from ._qp import ControlledValue, SoftConstraint

if TYPE_CHECKING:
    from ._pushing import PushingController

__all__ = ["PushResult", "push_goals", "push_offline", "robot_problem"]


def _polygon(base: OmniBaseJoint, sides: int = 8) -> dict[str, Constraint]:
    """‖(ẋ, ẏ)‖ ≤ v as the inscribed regular polygon: |ẋ cos φ + ẏ sin φ| ≤ v cos(π/sides)."""
    x, y, _ = (s.derivative() for s in base.dofs())
    v = float(base.linear_speed or 0.0) * math.cos(math.pi / sides)
    out = {}
    for k in range(sides // 2):
        phi = 2 * math.pi * k / sides
        out[f"{base.name}/linear_speed_{k}"] = Constraint(
            -v, v, math.cos(phi) * x + math.sin(phi) * y
        )
    return out


def robot_problem(
    model: Model,
    scene: Any,
    *,
    robot: PathLike,
    base: PathLike | None,
    joints: Sequence[km.Symbol] | None,
    target: km.Symbol,
    exp_factor: float,
    wheel_weight: float,
) -> tuple[list[ControlledValue], dict[Any, Constraint], dict[km.Symbol, Any]]:
    """The controlled values (robot joints — all that move the robot's frames unless
    ``joints`` — the base, the target; weights 0.01·max(1, N)^exp_factor, N the collision
    bodies a symbol moves, wheels ``wheel_weight``), the model constraints on them (an omni
    base's quadratic speed bound as an 8-gon) and the integration rules of positions that
    no velocity commands (a differential drive's pose)."""
    joint = model.get(base) if base is not None else None
    if joint is not None and not isinstance(joint, OmniBaseJoint | DiffDriveJoint):
        raise KineverseError(f"{base} is a {type(joint).__name__}, not a base joint")
    positions = set(joints) if joints is not None else set()
    if joints is None:
        for path in frames(model, robot):
            positions |= frame_symbols(model, path)
    rules: dict[km.Symbol, Any] = {}
    wheels: tuple[km.Symbol, ...] = ()
    if isinstance(joint, DiffDriveJoint):
        positions -= set(joint.dofs())  # and the wheels' joints of the URDF, if driven
        positions -= {w.integral() for w in joint.wheels}
        wheels = joint.wheels
        rules = {s: km.tangent(e) for s, e in zip(joint.dofs(), joint.coordinates(), strict=True)}
    positions.add(target)
    ordered = sorted(positions, key=lambda s: s.name)
    velocities = [s.derivative() for s in ordered] + list(wheels)
    constraints: dict[Any, Constraint] = dict(
        model.constraints_affecting(set(ordered) | set(velocities))
    )
    if isinstance(joint, OmniBaseJoint):
        constraints = {
            k: c
            for k, c in constraints.items()
            if not str(k).startswith(f"{base}/") or not str(k).endswith("linear_speed")
        }
        constraints.update(_polygon(joint) if joint.linear_speed else {})
    moved = [frame_symbols(model, b) for b in scene.bodies]
    controlled = [
        ControlledValue(
            s.derivative(), weight=0.01 * max(1, sum(s in m for m in moved)) ** exp_factor
        )
        for s in ordered
    ] + [ControlledValue(w, weight=wheel_weight) for w in wheels]
    return controlled, constraints, rules


def push_goals(
    contact: ContactModel,
    target: km.Symbol,
    goal: float,
    u: Sequence[km.Symbol],
    *,
    navigation: Navigation,
    hold_navigation: bool,
    ki_reach: float,
    ki_close: float,
    camera: Any,
    camera_axis: Sequence[float],
    object_pose: Any,
) -> tuple[list[SoftConstraint], dict[str, Any], tuple[km.Symbol, km.Symbol]]:
    """The soft goals of a push — reach the object (the navigation term plus ``ki_reach``
    times its integral), close the DoF to ``goal`` (plus ``ki_close`` times its integral),
    with a ``camera`` pose: keep its ``camera_axis`` on the object — the terms reported
    per step (distance, in_contact, navigation, gaze) and the two integral symbols."""
    i_reach = km.Position("contact/reach_integral")
    i_close = km.Position("contact/close_integral")
    g = contact.navigation(navigation, hold_in_contact=hold_navigation)
    reach = -(g + ki_reach * i_reach)
    close = -(target - goal) - ki_close * i_close
    soft = [
        SoftConstraint("reach", reach, reach, rate(g, u), weight=1.0),
        SoftConstraint("close", close, close, target.derivative(), weight=1.0),
    ]
    terms = {
        "distance": contact.distance,
        "in_contact": contact.in_contact,
        "navigation": g,
        "gaze": km.as_expr(0.0),
    }
    if camera is not None:
        c2o = km.position_of(object_pose) - km.position_of(camera)
        view = km.as_expr(camera)[:3, :3] @ km.vector(list(camera_axis))
        gaze = 1 - km.dot(c2o[:3], view) / km.norm(c2o[:3])
        soft.append(SoftConstraint("look_at", -gaze, -gaze, rate(gaze, u), weight=1.0))
        terms["gaze"] = gaze
    return soft, terms, (i_reach, i_close)


@dataclass(frozen=True)
class PushResult:
    """How a push ended: solves run, the final state, why it stopped, each iteration's
    wall time [s] (geometry, matrices, solve, integration) and its geometry part, and
    whether it closed."""

    iterations: int
    state: dict[km.Symbol, float]
    reason: str
    seconds: np.ndarray
    geometry_seconds: np.ndarray
    closed: bool


def push_offline(
    controller: PushingController,
    state: Mapping[km.Symbol, float],
    *,
    dt: float,
    iterations: int,
    on_step: Any,
    tolerance: float,
) -> PushResult:
    """:meth:`PushingController.run <kineverse.motion.PushingController.run>`: step,
    integrate, until the thesis' stopping rule or ``iterations`` solves."""
    integrator = Integrator(dt, controller.rules)
    current = dict(state)
    accu = np.zeros(len(controller.controlled))
    times, geometry = [], []
    reason = "iteration limit"
    controller.reset()
    for i in range(1, iterations + 1):
        start = time.perf_counter()
        command = controller.step(current, dt)
        u = np.fromiter(command.values(), float, len(command))
        accu = 0.5 * accu + u * dt
        stop = controller.at_rest(tolerance) or float(np.max(np.abs(accu))) <= tolerance
        if not stop:
            current = integrator.step(current, command)
        times.append(time.perf_counter() - start)
        geometry.append(controller.last_geometry_seconds)
        if on_step is not None:
            on_step(i, current, command)
        if stop:
            reason = "at rest"
            break
    return PushResult(
        len(times), current, reason, np.array(times), np.array(geometry), controller.closed(current)
    )
