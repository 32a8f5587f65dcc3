"""The pushing contact model and controller (thesis §4.2.3) on a small world of boxes and
on the kitchen with a Fetch; coal gives the contacts."""

import numpy as np
import pytest

import kineverse.math as km
from kineverse.demos import pushing
from kineverse.errors import KineverseError
from kineverse.geometry import CollisionScene
from kineverse.kinematics import Box, RigidBody, Shape
from kineverse.model import Create, Model, SetConstraint
from kineverse.motion import PushingController, contact_model

A, B, X = km.Position("bot/a"), km.Position("bot/b"), km.Position("box/x")


@pytest.fixture(scope="module")
def boxes():
    """A finger moving in x and y (a, b) and a lid that closes (x → 0) by moving away
    from it in +x: at x = 0.4 its face is 0.5 m in front of the finger."""
    m = Model()
    finger = Shape(Box((0.04, 0.04, 0.04)), np.eye(4))
    lid = Shape(Box((0.1, 0.3, 0.3)), np.eye(4))
    m.append("create bot", Create("bot", {"links": {}, "constraints": {}}))
    m.append(
        "finger",
        Create("bot/links/finger", RigidBody(pose=km.translation(A, B, 0), collisions=(finger,))),
    )
    m.append("create box", Create("box", {"links": {}, "constraints": {}}))
    m.append(
        "lid",
        Create("box/links/lid", RigidBody(pose=km.translation(1.37 - X, 0, 0), collisions=(lid,))),
    )
    m.append("limit", SetConstraint("box/constraints/x", 0.0, 0.48, X))
    m.append("speed", SetConstraint("bot/constraints/a", -0.5, 0.5, A.derivative()))
    return m, CollisionScene(m)


def controller(boxes, **kwargs):
    m, scene = boxes
    return PushingController(
        m, scene, robot="bot", contact_link="bot/links/finger", target=X, **kwargs
    )


def euler(c, state, dt, steps, log=None):
    """Drive the controller from outside: its commands integrated here."""
    for _ in range(steps):
        cmd = c.step(state, dt)
        state = {s: v + dt * cmd.get(s.derivative(), 0.0) for s, v in state.items()}
        if log is not None:
            log.append((dict(state), dict(c.last_terms)))
        if c.closed(state):
            break
    return state


def test_the_object_moves_only_in_contact_and_is_never_pulled_or_penetrated(boxes):
    c = controller(boxes)
    log = []
    state = euler(c, {A: 0.0, B: 0.1, X: 0.4}, 0.1, 300, log)
    assert c.closed(state)
    xs = np.array([s[X] for s, _ in log])
    gaps = np.array([t["distance"] for _, t in log])
    assert np.all(np.diff(xs) <= 1e-9)  # no pull: x only decreases (the lid moves away)
    first = int(np.argmax(xs < 0.4 - 1e-9))  # the first step that moved the lid
    assert first > 10 and np.allclose(xs[:first], 0.4, rtol=0, atol=1e-9)  # inanimate
    assert gaps[first] < 0.01 <= gaps[first - 1]  # it moves from the step in contact on
    # the gap (measured before each step) never goes below zero: impenetrability
    assert gaps.min() > -1e-6


@pytest.mark.parametrize("dt", [0.02, 0.25])
def test_the_closed_loop_works_with_any_period(boxes, dt):
    c = controller(boxes)
    state = euler(c, {A: 0.0, B: 0.0, X: 0.4}, dt, int(60 / dt))
    assert c.closed(state)
    assert c.last_terms["distance"] > -1e-6


@pytest.mark.parametrize("navigation", ["cross", "linear", "cubic"])
def test_every_navigation_variant_closes_the_lid(boxes, navigation):
    for hold in (False, True):
        c = controller(boxes, navigation=navigation, hold_navigation=hold)
        assert c.run({A: 0.0, B: 0.1, X: 0.4}).closed


def test_runs_are_deterministic(boxes):
    a = controller(boxes).run({A: 0.0, B: 0.05, X: 0.4})
    b = controller(boxes).run({A: 0.0, B: 0.05, X: 0.4})
    assert a.closed and a.iterations == b.iterations
    assert a.state == b.state


def test_the_contact_gap_is_the_distance_of_coals_witness_points(boxes):
    c = controller(boxes)
    state = {A: 0.3, B: 0.02, X: 0.2}
    c.step(state, 0.1)
    cp = c.last_contact
    assert cp.distance == pytest.approx(np.linalg.norm(cp.point_a - cp.point_b), abs=1e-12)
    assert c.last_terms["distance"] == pytest.approx(cp.distance, abs=1e-12)
    assert cp.distance == pytest.approx(1.37 - 0.2 - 0.05 - 0.3 - 0.02, abs=1e-9)


def test_bad_inputs_are_named(boxes):
    m, scene = boxes
    with pytest.raises(KineverseError, match="navigation"):
        controller(boxes, navigation="spiral")
    with pytest.raises(KineverseError, match="moves with"):
        PushingController(
            m,
            scene,
            robot="bot",
            contact_link="bot/links/finger",
            target=km.Position("box/nothing"),
        )
    with pytest.raises(KineverseError, match="base joint"):
        controller(boxes, base="box/constraints/x")
    with pytest.raises(KineverseError, match="controlled"):
        contact_model(np.eye(4), np.eye(4), X, [A.derivative()])


@pytest.fixture(scope="module")
def fetch_kitchen():
    return pushing.build("fetch-omni")


@pytest.mark.parametrize("part", ["sink_area_left_upper_drawer_handle", "iai_fridge_door_handle"])
def test_exact_contacts_need_no_offset_in_the_kitchen(fetch_kitchen, part):
    w = fetch_kitchen
    x = w.target(part)
    # the measured normal (the default smooths it in contact), no offset
    c = pushing.controller(w, part, offset=0.0, normal_smoothing=0.0)
    gaps = []

    def check(i, state, command):
        cp = c.last_contact
        apart = np.linalg.norm(cp.point_a - cp.point_b)
        gaps.append((cp.distance, apart, c.last_terms["distance"]))

    result = c.run({**w.start, x: 0.4}, on_step=check)
    assert result.closed and result.state[x] < 0.02
    d, apart, term = np.array(gaps).T
    positive = d > 0
    assert positive.sum() > 10
    # coal's gap is the distance of its witness points, and the contact model's d is it
    assert np.allclose(d[positive], apart[positive], atol=1e-9)
    assert np.allclose(term, d, atol=1e-9)
    assert d.min() > -0.01  # never more than a centimetre into the handle


def test_a_smoothed_normal_never_overstates_the_gap(fetch_kitchen):
    w = fetch_kitchen
    part = "oven_area_oven_door_handle"
    x = w.target(part)
    c = pushing.controller(w, part)
    gaps = []
    result = c.run(
        {**w.start, x: 0.4},
        on_step=lambda i, s, u: gaps.append((c.last_contact.distance, c.last_terms["distance"])),
    )
    assert result.closed and result.reason == "at rest"
    d, term = np.array(gaps).T
    assert np.all(term <= d + 1e-9)
