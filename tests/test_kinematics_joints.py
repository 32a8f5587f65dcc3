"""Each joint type's transform against its closed form, limits as constraints, base joints."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import kineverse.math as km
from helpers import evaluate
from kineverse.kinematics import (
    BallJoint,
    Connect,
    ContinuousJoint,
    DiffDriveJoint,
    FixedJoint,
    FloatingJoint,
    Frame,
    Limits,
    Mimic,
    OmniBaseJoint,
    PlanarJoint,
    PrismaticJoint,
    RevoluteJoint,
    RigidBody,
    ScrewJoint,
    bodies_moving_with,
    frame_pose,
    frame_symbols,
)
from kineverse.model import Create, Model, Path

ORIGIN = km.translation(0.1, -0.2, 0.3) @ km.rpy(0.3, -0.2, 0.1)
AXIS = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
J = "robot/joints/j"


def joint_kwargs(**extra):
    return {
        "name": J,
        "parent": "robot/links/a",
        "child": "robot/links/b",
        "origin": ORIGIN,
        **extra,
    }


def rot(axis, angle):
    t = np.eye(4)
    t[:3, :3] = Rotation.from_rotvec(np.asarray(axis) * angle).as_matrix()
    return t


def value(joint, **coords):
    vals = {joint.symbol(c if c != "q" else None): v for c, v in coords.items()}
    return evaluate(joint.transform(), vals)


def test_fixed_joint_is_its_origin():
    np.testing.assert_allclose(FixedJoint(**joint_kwargs()).transform(), ORIGIN)


@pytest.mark.parametrize("q", [-2.0, 0.0, 0.7])
def test_revolute_continuous_prismatic_and_screw_closed_forms(q):
    np.testing.assert_allclose(
        value(RevoluteJoint(**joint_kwargs(axis=AXIS)), q=q), ORIGIN @ rot(AXIS, q), atol=1e-12
    )
    np.testing.assert_allclose(
        value(ContinuousJoint(**joint_kwargs(axis=AXIS)), q=q), ORIGIN @ rot(AXIS, q), atol=1e-12
    )
    np.testing.assert_allclose(
        value(PrismaticJoint(**joint_kwargs(axis=AXIS)), q=q),
        ORIGIN @ km.translation(*(AXIS * q)),
        atol=1e-12,
    )
    screw = ScrewJoint(**joint_kwargs(axis=AXIS, pitch=0.01))
    np.testing.assert_allclose(
        value(screw, q=q), ORIGIN @ km.translation(*(AXIS * 0.01 * q)) @ rot(AXIS, q), atol=1e-12
    )


def test_planar_joint_moves_in_the_plane_perpendicular_to_its_axis():
    planar = PlanarJoint(**joint_kwargs(axis=(0, 0, 1)))
    got = value(planar, x=0.3, y=-0.4, theta=0.5)
    np.testing.assert_allclose(
        got, ORIGIN @ km.translation(0.3, -0.4, 0) @ km.rotation_z(0.5), atol=1e-12
    )
    tilted = PlanarJoint(**joint_kwargs(axis=AXIS))
    t = np.linalg.inv(ORIGIN) @ value(tilted, x=0.3, y=-0.4, theta=0.5)
    assert t[:3, 3] @ AXIS == pytest.approx(0.0, abs=1e-12)  # stays in the plane
    assert np.linalg.norm(t[:3, 3]) == pytest.approx(0.5)
    np.testing.assert_allclose(t[:3, :3], rot(AXIS, 0.5)[:3, :3], atol=1e-12)


def test_floating_and_ball_joints_use_rotation_vectors():
    floating = FloatingJoint(**joint_kwargs())
    rv = np.array([0.3, -0.2, 0.9])
    got = value(floating, x=1, y=2, z=3, rx=rv[0], ry=rv[1], rz=rv[2])
    np.testing.assert_allclose(got, ORIGIN @ km.translation(1, 2, 3) @ rot(rv, 1.0), atol=1e-12)
    ball = BallJoint(**joint_kwargs(cone_limit=0.5))
    np.testing.assert_allclose(
        value(ball, rx=rv[0], ry=rv[1], rz=rv[2]), ORIGIN @ rot(rv, 1.0), atol=1e-12
    )
    cone = ball.constraints["cone"]
    tilt = {ball.symbol("rx"): 0.4, ball.symbol("ry"): 0.0, ball.symbol("rz"): 0.0}
    assert evaluate(cone.expr, tilt)[0, 0] >= float(cone.lower)  # 0.4 rad inside the cone
    tilt[ball.symbol("rx")] = 0.6
    assert evaluate(cone.expr, tilt)[0, 0] < float(cone.lower)  # 0.6 rad outside


@pytest.mark.parametrize("cls", [RevoluteJoint, ContinuousJoint, PrismaticJoint])
def test_mimic_with_multiplier_and_offset_on_each_joint_type(cls):
    leader = cls(**joint_kwargs(axis=AXIS, limits=Limits(-1, 1, 2.0)))
    follower = cls(
        name="robot/joints/f",
        parent="robot/links/a",
        child="robot/links/c",
        origin=ORIGIN,
        axis=AXIS,
        limits=Limits(0.0, 0.01, 0.1),
        mimic=Mimic(J, multiplier=-2.0, offset=0.1),
    )
    assert follower.dofs() == ()
    q = leader.symbol()
    got = evaluate(follower.transform(), {q: 0.3})
    np.testing.assert_allclose(got, evaluate(leader.transform(), {q: -2.0 * 0.3 + 0.1}), atol=1e-12)
    # the follower keeps its limits as data but they constrain nothing
    assert follower.limits.upper == 0.01 and follower.constraints == {}
    assert set(leader.constraints) == (
        {"position", "velocity"} if cls is not ContinuousJoint else {"velocity"}
    )


def test_limits_become_constraints_on_position_and_velocity_symbols():
    joint = RevoluteJoint(**joint_kwargs(axis=AXIS, limits=Limits(-1.0, 2.0, 0.5, 10.0, -0.9, 1.9)))
    q = joint.symbol()
    c = joint.constraints
    assert c["position"].expr.is_identical(q) and float(c["position"].upper) == 2.0
    assert c["velocity"].expr.is_identical(q.derivative()) and float(c["velocity"].lower) == -0.5
    assert float(c["soft_position"].lower) == -0.9
    assert joint.limits.effort == 10.0  # effort has no symbol order: kept as data


def test_omni_base_speed_limits_are_well_defined_at_the_origin():
    base = OmniBaseJoint(**joint_kwargs(origin=np.eye(4), linear_speed=0.5, angular_speed=1.0))
    lin = base.constraints["linear_speed"]
    vx, vy, _ = (s.derivative() for s in base.dofs())
    for vals in ({vx: 0.0, vy: 0.0}, {vx: 0.3, vy: -0.3}):
        grad = km.gradient(lin.expr)
        assert all(np.isfinite(evaluate(g, vals)).all() for g in grad.values())
        assert np.isfinite(evaluate(lin.expr, vals)).all()
    assert float(lin.upper) == pytest.approx(0.25)
    np.testing.assert_allclose(
        value(base, x=1, y=2, theta=0.3), km.translation(1, 2, 0) @ km.rotation_z(0.3), atol=1e-12
    )


def test_diff_drive_wheels_enter_the_gradients_not_swapped():
    base = DiffDriveJoint(
        **joint_kwargs(
            origin=np.eye(4), wheel_radius=0.06, wheel_separation=0.3748, wheel_speed=17.0
        )
    )
    wl, wr = base.wheels
    x, _y, theta = base.coordinates()
    th = base.symbol("theta")
    g = km.gradient(theta)
    assert evaluate(g[wr], {})[0, 0] == pytest.approx(0.06 / 0.3748)
    assert evaluate(g[wl], {})[0, 0] == pytest.approx(-0.06 / 0.3748)
    assert evaluate(km.gradient(x)[wl], {th: 0.0})[0, 0] == pytest.approx(0.03)
    assert set(base.constraints) == {"wheel_left", "wheel_right"}
    assert base.constraints["wheel_left"].expr.is_identical(wl)


def small_model():
    m = Model()
    m.append("create robot", Create("robot", {"links": {}, "joints": {}}))
    m.append("create world", Create("world", Frame()))
    for name in ("a", "b"):
        m.append(f"create robot/links/{name}", Create(f"robot/links/{name}", RigidBody()))
    m.append(
        "create j0",
        Create(
            "robot/joints/j0",
            DiffDriveJoint(
                "robot/joints/j0", "world", "robot/links/a", wheel_radius=0.1, wheel_separation=0.5
            ),
        ),
    )
    m.append("connect world robot/links/a", Connect("robot/joints/j0", "world", "robot/links/a"))
    m.append("create j", Create(J, RevoluteJoint(**joint_kwargs(axis=(0, 0, 1)))))
    m.append("connect robot/links/a robot/links/b", Connect(J, "robot/links/a", "robot/links/b"))
    return m


def test_queries_pose_relative_symbols_and_moving_bodies():
    m = small_model()
    q = km.Position(J)
    base = m.get("robot/joints/j0")
    assert frame_symbols(m, "robot/links/b") == {*base.dofs(), q}
    rel = frame_pose(m, "robot/links/b", relative_to="robot/links/a")
    vals = {q: 0.4, **{s: 0.2 for s in base.dofs()}}
    np.testing.assert_allclose(
        evaluate(rel, vals), evaluate(ORIGIN @ km.rotation_z(q), vals), atol=1e-12
    )
    assert bodies_moving_with(m, [q]) == [Path("robot/links/b")]
    assert set(bodies_moving_with(m, [base.symbol("x")])) == {
        Path("robot/links/a"),
        Path("robot/links/b"),
    }


def test_connect_rejects_mismatched_joints():
    m = small_model()
    with pytest.raises(Exception, match="connects robot/links/a to robot/links/b"):
        m.append("bad", Connect(J, "world", "robot/links/b"))
