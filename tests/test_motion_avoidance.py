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
    assert active.sum() == len(rows.pairs) == 5  # the nearest five rows, of more pairs
    assert all(cp.distance < rows.query_distance for cp in rows.pairs)
    nearest = rows.pairs[0].distance  # row 0: its witness points
    assert values[0, -1] == pytest.approx(min(0.5 * (0.02 - nearest) / 0.05, rows.max_speed))
    # the rows are the nearest candidates (witness points, the robot's vertices near the
    # witness plane): farther ones demand less
    assert (np.diff(values[:, -1]) <= 1e-12).all()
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


def test_a_tilted_plate_over_a_floor_gets_rows_at_its_low_corners():
    """A plate whose face is nearly parallel to the floor: besides the witness point, its
    corners near the floor get rows, each at the corner's true height (exact for a
    floor), so a rotation cannot bring an unwatched corner down."""
    from kineverse.geometry import CollisionScene
    from kineverse.kinematics import Box, RigidBody, Shape
    from kineverse.model import Create, Model

    z, tilt = km.Position("plate/z"), km.Position("plate/tilt")
    m = Model()
    m.append("world", Create("world", {}))
    m.append("floor", Create("world/floor", RigidBody(collisions=(Shape(Box((2, 2, 0.1))),))))
    pose = km.translation(0, 0, z) @ km.rotation_x(tilt)
    plate = RigidBody(pose=pose, collisions=(Shape(Box((0.2, 0.1, 0.01))),))
    m.append("plate", Create("world/plate", plate))
    scene = CollisionScene(m)
    assert len(scene.vertices("world/plate")) == 8 and len(scene.vertices("world/floor")) == 8
    rows = CollisionAvoidance(scene, [z.derivative(), tilt.derivative()], "world/plate")
    state = {z: 0.08, tilt: 0.01}
    scene.update(state)
    values = rows.parameter_values(state, 0.05).reshape(rows.max_rows, -1)
    pairs = scene.pair_arrays(rows.query_distance)
    T = scene.body_poses(np.concatenate([pairs.first, pairs.second]))
    rows._candidates.forget()
    _, height = rows._candidates(pairs, T[:1], T[1:])
    T = scene.pose("world/plate")
    corners = scene.vertices("world/plate") @ T[:3, :3].T + T[:3, 3]
    low = np.sort(corners[:, 2] - 0.05)[:4]  # the floor's top is at z = 0.05
    for h in low:  # every low corner has a row at its height (the witness may be one)
        assert np.abs(height - h).min() < 1e-9
    assert (values[:, -1] > -1e8).sum() >= 4  # the witness and the other low corners
