"""Pushing in a closed loop on measured states, as the tidy-up behaviour does: MuJoCo moves
the drawer only as fast as the robot really pushes it, and the drawer's value comes from
an estimate that lags behind. The contact rows must make the robot follow its own push
(``follow_rate``) and the touch must correct a lagging estimate (``contact_correction``)."""

from __future__ import annotations

import collections
import warnings

import pytest

from kineverse import math as km
from kineverse.apps import robot_positions, robot_setup, scenario_model
from kineverse.motion import contact_model, position_limits

DRAWER = "iai_kitchen/joints/sink_area_left_upper_drawer_main_joint"


def test_a_follow_rate_bounds_the_gap_opening_by_velocity_not_by_the_step():
    x, u = km.Position("x"), [km.Velocity("x"), km.Velocity("r")]
    link = km.translation(km.Position("r"), 0.0, 0.0)
    obj = km.translation(x + 1.0, 0.0, 0.0)
    for follow, expected in ((None, 0.005 / 0.02), (1.0, 0.005)):
        c = contact_model(link, obj, x, u, threshold=0.01, keep_contact=True, follow_rate=follow)
        row = c.constraints["contact/impenetrability"]
        # touching (link at 1, object face at x + 1, n = −x, d = 0), Δt = 0.02: the gap
        # may open by at most this velocity
        values = {s: 0.0 for s in c.parameters}
        values |= {c.parameters[6]: -1.0, c.parameters[10]: 0.02, x: 0.0, km.Position("r"): 1.0}
        upper = km.subs(km.as_expr(row.upper), values).to_numpy()
        assert float(upper.ravel()[0]) == pytest.approx(expected)


def _closed_loop(robot: str, lag: int, seconds: float) -> tuple[float, float | None]:
    """Push the drawer from 0.3 in MuJoCo with the drawer's value ``lag`` cycles old;
    returns the final q and the sim time it fell below 0.02 (None: never)."""
    from kineverse.geometry import CollisionScene
    from kineverse.sim import Simulation

    setup, model = robot_setup(robot), scenario_model(robot)
    sim = Simulation(model, robots=[setup.prefix])
    sim.set_positions({f"{setup.prefix}/joints/{n}": q for n, q in setup.rest.items()})
    sim.set_positions({DRAWER: 0.3})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        scene = CollisionScene(model, on_error="warn")
    pusher = setup.pushing_controller(model, scene, DRAWER, goal=-0.05)
    # measured joints a contact pushed beyond their limits count as at the limit
    limits = position_limits(model, robot_positions(model, setup))
    seen = collections.deque([0.3] * (lag + 1), maxlen=lag + 1)
    dofs, closed_at, x = sim.robot_dofs(), None, 0.3
    for k in range(round(seconds / 0.02)):
        x = sim.positions([DRAWER])[DRAWER]
        seen.append(x)
        state = {
            km.Position(n): min(max(v, limits[n][0]), limits[n][1]) if n in limits else v
            for n, v in sim.positions(dofs).items()
        }
        state[km.Position(DRAWER)] = seen[0]
        command = pusher.step(state, 0.02)
        sim.command({s.name: v for s, v in command.items() if s.dof.startswith(setup.prefix)})
        sim.advance(0.02)
        if closed_at is None and x < 0.02:
            closed_at = k * 0.02
    return x, closed_at


def test_a_push_on_a_lagging_estimate_follows_through_to_closed():
    x, closed_at = _closed_loop("pr2", lag=3, seconds=14.0)
    assert closed_at is not None and closed_at < 12.0, (x, closed_at)


def test_fetch_on_its_differential_drive_closes_the_drawer_on_a_lagging_estimate():
    # the URDF's wheel joints are the diff drive's wheels: controlled once, not twice
    x, closed_at = _closed_loop("fetch", lag=3, seconds=16.0)
    assert closed_at is not None and closed_at < 14.0, (x, closed_at)
