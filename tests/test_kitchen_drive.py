"""A differential drive in the tidy-up behaviour: its base cannot move sideways, so it is
driven to poses (turn, drive, turn) and to a pose in front of a part before it pushes."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from kineverse import math as km
from kineverse.apps import robot_setup, scenario_model
from kineverse.apps._drive import UnicycleGoal, approach_pose, part_front, wrap
from kineverse.apps._idle import IdleController
from kineverse.motion import Integrator

BOTTOM = "iai_kitchen/joints/sink_area_left_bottom_drawer_main_joint"


@pytest.mark.parametrize("start", [(0.0, 0.8, 0.0), (0.5, -0.4, 2.5), (-0.3, 0.0, 0.0)])
def test_a_unicycle_reaches_a_goal_beside_or_behind_it(start):
    goal, drive, dt = (0.0, 0.0, 0.3), UnicycleGoal(), 0.02
    x, y, theta = start
    for _ in range(1500):
        v, w = drive((x, y, theta), goal)
        x, y = x + v * math.cos(theta) * dt, y + v * math.sin(theta) * dt
        theta += w * dt
        if drive.reached((x, y, theta), goal):
            break
    assert drive.reached((x, y, theta), goal), (x, y, theta)
    assert wrap(3 * math.pi) == pytest.approx(-math.pi)


def test_the_approach_pose_faces_the_part_from_its_front():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        model = scenario_model("fetch")
    front, closing = part_front(model, BOTTOM, 0.3)
    # the handle leads the drawer (0.33 m before its body's origin), closing along +x
    assert front == pytest.approx([1.193 - 0.3, 0.87, 0.34], abs=0.01)
    assert closing == pytest.approx([1.0, 0.0, 0.0], abs=1e-6)
    assert approach_pose(front, closing, 0.8) == pytest.approx((0.093, 0.87, 0.0), abs=0.01)
    with pytest.raises(ValueError):
        approach_pose(front, np.array([0.0, 0.0, 1.0]), 0.8)


def test_the_idle_controller_drives_a_differential_drive_back_to_its_waiting_pose():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        model = scenario_model("fetch")
    setup = robot_setup("fetch")
    idle = IdleController(model, setup, backend="casadi")
    base = model.get(setup.base)
    x, y, theta = base.dofs()
    state = {km.Position(f"fetch/joints/{n}"): q for n, q in setup.rest.items()}
    state |= {x: 0.6, y: 0.7, theta: 2.0 + 2 * math.pi}  # a sideways error, a turn too many
    rules = {s: km.tangent(e) for s, e in zip(base.dofs(), base.coordinates(), strict=True)}
    integrator = Integrator(0.02, rules)
    for k in range(750):
        state = integrator.step(state, idle.step(state, k * 0.02, 0.02))
    assert math.hypot(state[x], state[y]) < 0.06
    assert abs(wrap(state[theta])) < 0.1
