"""Collision avoidance rows: the PR2 reaches into an open drawer of the kitchen without
touching it (exact distances every cycle); without the rows the same reach touches."""

import numpy as np
import pytest

import kineverse.math as km
from kineverse.demos import drawer_reach
from kineverse.errors import KineverseError
from kineverse.motion import CollisionAvoidance


@pytest.fixture(scope="module")
def world():
    return drawer_reach.world(rule_samples=300)


def test_the_pr2_reaches_into_the_open_drawer_without_touching_it(world):
    model, scene, state = world
    d_min = 0.02
    free = drawer_reach.reach(model, scene, state, avoid=False, iterations=150, d_min=d_min)
    guarded = drawer_reach.reach(model, scene, state, avoid=True, iterations=150, d_min=d_min)
    assert min(free["min_distance"]) < 0  # the plain reach hits the drawer
    clearance = np.array(guarded["min_distance"])
    # every cycle, exact queries (robot hulls against the kitchen's BVHs): d_min kept up
    # to the rows' first-order error (it was 1.2 mm with one witness pair per body pair,
    # whenever the witness jumped between the corners of a finger's face)
    assert clearance.min() > d_min - 2e-4
    assert np.median(clearance[50:]) >= d_min - 1e-4
    assert guarded["goal_error"][-1] < 0.06  # it gets into the drawer, as far as it may


def test_rows_have_a_fixed_shape_and_inactive_rows_when_nothing_is_near(world):
    _, scene, state = world
    controlled = [km.Position(f"pr2/joints/{j}").derivative() for j in drawer_reach.ARM]
    rows = CollisionAvoidance(
        scene, controlled, "pr2/links", against="kitchen", max_rows=5, query_distance=0.3
    )
    assert len(rows.parameters) == 5 * (len(controlled) + 1) and len(rows.constraints) == 5
    scene.update(state)
    values = rows.parameter_values(state, 0.05).reshape(5, -1)
    active = values[:, -1] > -1e8
    assert active.sum() == len(rows.pairs) == 5  # the nearest five of more
    for cp, row in zip(rows.pairs, values, strict=False):
        assert cp.distance < rows.query_distance
        assert row[-1] == pytest.approx(min(0.5 * (0.02 - cp.distance) / 0.05, rows.max_speed))
    inactive = CollisionAvoidance(scene, controlled, "pr2/links", against="kitchen", max_rows=5)
    values = inactive.parameter_values(state, 0.05).reshape(5, -1)  # nothing within 0.1 m
    assert not inactive.pairs and (values[:, :-1] == 0).all() and (values[:, -1] < -1e8).all()
    with pytest.raises(KineverseError, match="d_min < query_distance"):
        CollisionAvoidance(scene, controlled, "pr2/links", d_min=0.2, query_distance=0.1)
    with pytest.raises(KineverseError, match="no body"):
        CollisionAvoidance(scene, controlled, "nothing/here")


def test_a_row_predicts_the_distance_change_of_a_small_step(world):
    """ḋ = nᵀ(J_a l_a − J_b l_b)·u matches the exact distance after a small motion."""
    _, scene, state = world
    controlled = [km.Position(f"pr2/joints/{j}").derivative() for j in drawer_reach.ARM]
    rows = CollisionAvoidance(
        scene, controlled, "pr2/links", against="kitchen", max_rows=3, query_distance=0.3
    )
    scene.update(state)
    values = rows.parameter_values(state, 0.05).reshape(3, -1)
    cp = rows.pairs[0]
    u = np.random.default_rng(0).uniform(-1, 1, len(controlled))
    h = 1e-5
    moved = dict(state)
    for s, v in zip(controlled, u, strict=True):
        moved[s.integral()] = moved.get(s.integral(), 0.0) + h * v
    scene.update(moved)
    after = scene.closest_points(cp.body_a, cp.body_b).distance
    scene.update(state)
    assert (after - cp.distance) / h == pytest.approx(values[0, :-1] @ u, rel=1e-3, abs=1e-6)
