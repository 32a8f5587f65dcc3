"""Driving a differential-drive base to a pose: the base cannot move sideways, so a goal
beside or behind it is reached by turning towards it, driving, and turning to the goal's
heading at the end (a unicycle's go-to-pose law), not by per-coordinate velocity goals
(which leave any sideways error for ever and turn the base with the gaze)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .. import math as km
from ..errors import KineverseError
from ..kinematics import bodies_moving_with

__all__ = ["Approach", "UnicycleGoal", "approach_pose", "part_front", "wrap"]


def wrap(angle: float) -> float:
    """``angle`` in [−π, π)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


class UnicycleGoal:
    """Forward speed and turn rate goals [m/s, rad/s] that take a unicycle at ``pose``
    (x, y, θ) to ``goal``: farther than ``reach`` [m], turn towards the goal's position
    (driving backwards when it is behind) and drive at ``gain``·distance, slowed by the
    heading error; nearer, hold the position along the heading and turn to the goal's
    θ. ``leave`` > ``reach``: the hysteresis of the two phases (no chattering at the
    edge). Speeds are capped at ``speed`` and ``turn_speed``. A goal behind the base and
    nearer than ``back_off`` [m] is reached backwards: after a push the base backs away
    from the cabinet instead of turning in place in front of it."""

    def __init__(
        self,
        *,
        gain: float = 1.0,
        reach: float = 0.05,
        leave: float = 0.15,
        speed: float = 0.4,
        turn_speed: float = 0.8,
        back_off: float = 2.0,
    ) -> None:
        self.gain, self.reach, self.leave, self.back_off = gain, reach, leave, back_off
        self.speed, self.turn_speed = speed, turn_speed
        self.near = False

    def __call__(self, pose: Sequence[float], goal: Sequence[float]) -> tuple[float, float]:
        x, y, theta = (float(v) for v in pose)
        dx, dy = float(goal[0]) - x, float(goal[1]) - y
        distance = math.hypot(dx, dy)
        self.near = distance < (self.leave if self.near else self.reach)
        along = dx * math.cos(theta) + dy * math.sin(theta)
        if self.near:
            forward = self.gain * along
            turn = self.gain * wrap(float(goal[2]) - theta)
        else:
            error = wrap(math.atan2(dy, dx) - theta)
            sign = 1.0
            if abs(error) > math.pi / 2 + 0.3 and distance < self.back_off:
                sign, error = -1.0, wrap(error + math.pi)  # short way back: reverse
            forward = sign * 2 * self.gain * distance * max(0.0, math.cos(error)) ** 2
            turn = 2 * self.gain * error
        forward = float(np.clip(forward, -self.speed, self.speed))
        return forward, float(np.clip(turn, -self.turn_speed, self.turn_speed))

    def reached(self, pose: Sequence[float], goal: Sequence[float], *, angle: float = 0.1) -> bool:
        """Within ``reach`` of the goal's position and ``angle`` [rad] of its heading."""
        near = math.hypot(goal[0] - pose[0], goal[1] - pose[1]) < self.reach
        return near and abs(wrap(float(goal[2]) - float(pose[2]))) < angle


def approach_pose(
    front: np.ndarray, closing: np.ndarray, standoff: float
) -> tuple[float, float, float]:
    """The base pose (x, y, θ) ``standoff`` [m] in front of the point ``front`` of a part,
    facing its horizontal closing direction ``closing`` (a push then drives forward)."""
    c = np.array([closing[0], closing[1]], dtype=float)
    norm = float(np.linalg.norm(c))
    if norm < 1e-9:
        raise ValueError("a part that closes vertically has no approach heading")
    c /= norm
    x, y = np.asarray(front[:2], dtype=float) - standoff * c
    return float(x), float(y), math.atan2(c[1], c[0])


def part_front(model: Any, dof: str, q: float, step: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """The point of the part ``dof`` that faces the robot at ``q`` — the origin of its
    body that leads the opening motion (a drawer's handle) — and the direction it moves
    while closing (from ``q`` towards ``q − step``)."""
    symbol = km.Position(dof)
    bodies = bodies_moving_with(model, [symbol])
    if not bodies:
        raise KineverseError(f"no body moves with {dof}")

    def origins(value: float) -> np.ndarray:
        out = []
        for b in bodies:
            pose = km.as_expr(model.get(b).pose)
            values = {s: value if s == symbol else 0.0 for s in km.free_symbols(pose)}
            out.append(np.asarray(km.subs(pose, values).to_numpy(), float)[:3, 3])
        return np.array(out)

    now, closer = origins(q), origins(q - step)
    closing = (closer - now).mean(axis=0)
    lead = int(np.argmin(now @ closing))  # the farthest against the closing direction
    return now[lead], closing / max(float(np.linalg.norm(closing)), 1e-12)


class Approach:
    """A differential-drive robot's way to a part before it pushes: the base drives to
    :func:`approach_pose` ``standoff`` [m] in front of the part's :func:`part_front` (with
    the idle controller, looking at the part) and the push starts once the pose is
    reached or after ``timeout`` s."""

    def __init__(
        self, model: Any, dof: str, q: float, stamp: float, *, standoff: float, timeout: float
    ) -> None:
        self.front, closing = part_front(model, dof, q)
        self.goal = approach_pose(self.front, closing, standoff)
        self.since, self.timeout = stamp, timeout

    def command(self, idle: Any, state: dict, stamp: float, dt: float) -> dict | None:
        """The idle controller's command towards the pose; None: arrived (or timed out)."""
        if idle.drive is None or stamp - self.since > self.timeout:
            return None
        if idle.drive.reached(idle.base_pose(state), self.goal):
            return None
        return idle.step(state, stamp, dt, goal=self.goal, look_at=self.front)
