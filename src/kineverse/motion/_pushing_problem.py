"""The robot's side of a pushing problem: controlled values, weights, model constraints."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import math as km
from ..errors import KineverseError
from ..kinematics import DiffDriveJoint, OmniBaseJoint, frame_symbols, frames
from ..model import Constraint, Model, PathLike
from ._qp import ControlledValue

__all__ = ["PushResult", "robot_problem"]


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
