"""The pushing controller with collision-avoidance rows: the finger goes around a post
in its way to the lid (exact distances every cycle), the pushed part and, by default, the
contact link get no rows, and without ``avoid`` nothing changes."""

import numpy as np
import pytest

import kineverse.math as km
from kineverse.geometry import CollisionScene
from kineverse.kinematics import Box, RigidBody, Shape, Sphere
from kineverse.model import Create, Model, Path, SetConstraint
from kineverse.motion import AvoidanceOptions, PushingController

A, B, X = km.Position("bot/a"), km.Position("bot/b"), km.Position("box/x")
FINGER, ELBOW, POST = "bot/links/finger", "bot/links/elbow", "wall/links/post"


@pytest.fixture(scope="module")
def world():
    """A finger (with an elbow 0.25 m behind it) moving in x and y, a lid closing (x → 0)
    away from it in +x, and a post (a sphere) between them, across the straight path."""
    m = Model()
    m.append("create bot", Create("bot", {"links": {}, "constraints": {}}))
    finger = RigidBody(pose=km.translation(A, B, 0), collisions=(Shape(Box((0.04,) * 3)),))
    m.append("finger", Create(FINGER, finger))
    elbow = RigidBody(pose=km.translation(A - 0.25, B, 0), collisions=(Shape(Sphere(0.03)),))
    m.append("elbow", Create(ELBOW, elbow))
    m.append("create box", Create("box", {"links": {}, "constraints": {}}))
    lid = RigidBody(pose=km.translation(1.37 - X, 0, 0), collisions=(Shape(Box((0.1, 0.3, 0.3))),))
    m.append("lid", Create("box/links/lid", lid))
    m.append("create wall", Create("wall", {"links": {}, "constraints": {}}))
    post = RigidBody(pose=km.translation(0.45, 0.03, 0), collisions=(Shape(Sphere(0.05)),))
    m.append("post", Create(POST, post))
    m.append("limit", SetConstraint("box/constraints/x", 0.0, 0.48, X))
    m.append("speed a", SetConstraint("bot/constraints/a", -0.5, 0.5, A.derivative()))
    m.append("speed b", SetConstraint("bot/constraints/b", -0.5, 0.5, B.derivative()))
    return m, CollisionScene(m)


def push(world, avoid, steps=400, dt=0.05):
    m, scene = world
    c = PushingController(m, scene, robot="bot", contact_link=FINGER, target=X, avoid=avoid)
    state = {A: 0.0, B: 0.0, X: 0.4}
    clearance, named = [], set()
    for _ in range(steps):
        command = c.step(state, dt)
        if c.avoidance is not None:
            named |= {str(b) for cp in c.avoidance.pairs for b in (cp.body_a, cp.body_b)}
        state = {s: v + dt * command.get(s.derivative(), 0.0) for s, v in state.items()}
        scene.update(state)
        clearance.append(min(scene.closest_points(b, POST).distance for b in (FINGER, ELBOW)))
        if c.closed(state):
            break
    return c, state, np.array(clearance), named


def test_the_finger_goes_around_the_post_and_still_closes_the_lid(world):
    _, _, free, _ = push(world, None)
    assert free.min() < 0  # the straight push runs through the post
    avoid = AvoidanceOptions(against="wall", d_min=0.02, contact_link=True)
    c, state, clearance, named = push(world, avoid)
    assert c.closed(state)
    assert clearance.min() >= 0.02 - 1e-4  # exact distances, every cycle
    assert named == {FINGER, ELBOW, POST}  # never the lid: it is pushed


def test_by_default_the_contact_link_gets_no_rows_but_the_rest_of_the_robot_does(world):
    c, _, _, named = push(world, AvoidanceOptions(against="wall"), steps=60)
    assert FINGER not in named and "box/links/lid" not in named
    assert Path(ELBOW) in c.avoidance.bodies and Path(FINGER) in c.avoidance.ignore
    assert len(c.qp.parameters) == len(c.parameters) + len(c.avoidance.parameters)
