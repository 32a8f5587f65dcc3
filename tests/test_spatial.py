import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import kineverse.math as km
from helpers import evaluate

rng = np.random.default_rng(42)
ROTATIONS = Rotation.random(40, random_state=7)
r_, p_, y_ = km.Position("r"), km.Position("p"), km.Position("y")
q = [km.Position(f"q{i}") for i in range(4)]
m = [[km.Position(f"m{i}{j}") for j in range(3)] for i in range(3)]


def sym_rotation():
    """A 4×4 transform whose rotation entries are symbols (to test symbolic extraction)."""
    return km.matrix([[*m[i], 0] for i in range(3)] + [[0, 0, 0, 1]])


def rot_values(rot):
    mat = rot.as_matrix()
    return {m[i][j]: mat[i, j] for i in range(3) for j in range(3)}


def as4(rot):
    t = np.eye(4)
    t[:3, :3] = rot.as_matrix()
    return t


def symbolic(fn, args, vals):
    """fn applied to symbols, evaluated at vals (must equal fn on numbers)."""
    return evaluate(fn(*args), dict(zip(args, vals, strict=True)))


@pytest.mark.parametrize(
    "fn,axis", [(km.rotation_x, "x"), (km.rotation_y, "y"), (km.rotation_z, "z")]
)
def test_axis_rotations_match_scipy(fn, axis):
    for angle in rng.uniform(-4, 4, 10):
        expected = as4(Rotation.from_euler(axis, angle))
        np.testing.assert_allclose(fn(angle), expected, atol=1e-12)
        np.testing.assert_allclose(symbolic(fn, [r_], [angle]), expected, atol=1e-12)


def test_rpy_is_the_urdf_convention():
    for rot in ROTATIONS:
        roll, pitch, yaw = rot.as_euler("xyz")
        np.testing.assert_allclose(km.rpy(roll, pitch, yaw), as4(rot), atol=1e-12)
        np.testing.assert_allclose(
            symbolic(km.rpy, [r_, p_, y_], [roll, pitch, yaw]), as4(rot), atol=1e-12
        )
        np.testing.assert_allclose(
            km.rotation_z(yaw) @ km.rotation_y(pitch) @ km.rotation_x(roll), as4(rot), atol=1e-12
        )


def test_axis_angle_is_rodrigues():
    for rot in ROTATIONS:
        rv = rot.as_rotvec()
        angle = np.linalg.norm(rv)
        np.testing.assert_allclose(km.axis_angle(rv / angle * 3.0, angle), as4(rot), atol=1e-12)
        axis = km.vector([q[0], q[1], q[2]])
        got = evaluate(
            km.axis_angle(axis, q[3]),
            {q[0]: rv[0] / angle, q[1]: rv[1] / angle, q[2]: rv[2] / angle, q[3]: angle},
        )
        np.testing.assert_allclose(got, as4(rot), atol=1e-12)


def test_quaternion_is_xyzw_both_ways():
    for rot in ROTATIONS:
        xyzw = rot.as_quat()
        np.testing.assert_allclose(km.quaternion(*xyzw), as4(rot), atol=1e-12)
        np.testing.assert_allclose(km.quaternion(*(2.5 * xyzw)), as4(rot), atol=1e-12)
        np.testing.assert_allclose(symbolic(km.quaternion, q, xyzw), as4(rot), atol=1e-12)
        canonical = xyzw if xyzw[3] >= 0 else -xyzw
        np.testing.assert_allclose(km.quaternion_from_matrix(as4(rot)), canonical, atol=1e-12)
        got = evaluate(km.quaternion_from_matrix(sym_rotation()), rot_values(rot)).ravel()
        np.testing.assert_allclose(got, canonical, atol=1e-12)


@pytest.mark.parametrize("axis", [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -2, 3]])
@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-4, 0.5, np.pi / 2, 3.0, np.pi - 1e-6, np.pi])
def test_matrix_to_axis_angle_near_identity_and_near_pi(axis, angle):
    unit = np.array(axis, float) / np.linalg.norm(axis)
    rot = Rotation.from_rotvec(unit * angle)
    for source in ("numeric", "symbolic"):
        if source == "numeric":
            got_axis, got_angle = km.axis_angle_from_matrix(as4(rot))
        else:
            ax, an = km.axis_angle_from_matrix(sym_rotation())
            got_axis = evaluate(ax, rot_values(rot)).ravel()
            got_angle = evaluate(an, rot_values(rot))[0, 0]
        got_axis = np.asarray(got_axis, float)
        assert np.all(np.isfinite(got_axis))
        assert float(got_angle) == pytest.approx(angle, abs=1e-9)
        assert np.linalg.norm(got_axis) == pytest.approx(1.0)
        if angle > 1e-6:
            if angle > np.pi - 1e-5:  # at π both axis signs describe the same rotation
                assert abs(got_axis @ unit) == pytest.approx(1.0, abs=1e-6)
            else:
                np.testing.assert_allclose(got_axis, unit, atol=1e-6)
        # the result always rebuilds the rotation
        np.testing.assert_allclose(km.axis_angle(got_axis, float(got_angle)), as4(rot), atol=1e-8)


def test_rpy_from_matrix_round_trips_including_gimbal_lock():
    cases = [rot.as_euler("xyz") for rot in ROTATIONS] + [
        [0.3, np.pi / 2, 0.0],
        [-0.4, -np.pi / 2, 0.0],
    ]
    for roll, pitch, yaw in cases:
        t = km.rpy(roll, pitch, yaw)
        got = km.rpy_from_matrix(t)
        np.testing.assert_allclose(km.rpy(*got), t, atol=1e-9)
        sym = evaluate(
            km.rpy_from_matrix(sym_rotation()), rot_values(Rotation.from_matrix(t[:3, :3]))
        ).ravel()
        np.testing.assert_allclose(km.rpy(*sym), t, atol=1e-9)


def test_inverse_and_extraction():
    for rot in ROTATIONS[:10]:
        t = km.translation(*rng.normal(size=3)) @ as4(rot)
        np.testing.assert_allclose(km.inverse(t) @ t, np.eye(4), atol=1e-12)
        np.testing.assert_allclose(km.translation_of(t) @ km.rotation_of(t), t, atol=1e-12)
        np.testing.assert_allclose(km.position_of(t), [*t[:3, 3], 1])
        for fn, col in ((km.x_axis, 0), (km.y_axis, 1), (km.z_axis, 2)):
            np.testing.assert_allclose(fn(t), [*t[:3, col], 0])
    sym = km.translation(q[0], q[1], q[2]) @ km.rotation_z(q[3])
    vals = {q[0]: 1.0, q[1]: -2.0, q[2]: 0.5, q[3]: 0.7}
    np.testing.assert_allclose(evaluate(km.inverse(sym) @ sym, vals), np.eye(4), atol=1e-12)


def test_points_move_and_vectors_only_rotate():
    t = km.translation(1, 2, 3) @ km.rotation_z(np.pi / 2)
    np.testing.assert_allclose(t @ km.point3(1, 0, 0), [1, 3, 3, 1], atol=1e-12)
    np.testing.assert_allclose(t @ km.vector3(1, 0, 0), [0, 1, 0, 0], atol=1e-12)


def test_norm_dot_cross_on_numbers_and_symbols():
    u, v = rng.normal(size=3), rng.normal(size=3)
    assert km.dot(u, v) == pytest.approx(u @ v)
    assert km.norm(u) == pytest.approx(np.linalg.norm(u))
    np.testing.assert_allclose(km.cross(u, v), np.cross(u, v))
    np.testing.assert_allclose(km.cross(km.vector3(*u), km.vector3(*v)), [*np.cross(u, v), 0])
    su = km.vector([q[0], q[1], q[2]])
    vals = dict(zip(q[:3], u, strict=True))
    assert evaluate(km.norm(su), vals)[0, 0] == pytest.approx(np.linalg.norm(u))
    assert evaluate(km.dot(su, v), vals)[0, 0] == pytest.approx(u @ v)
    np.testing.assert_allclose(evaluate(km.cross(su, v), vals).ravel(), np.cross(u, v))


def test_rotation_vector_is_the_exponential_map_also_near_zero():
    vectors = [rot.as_rotvec() for rot in ROTATIONS] + [
        np.zeros(3),
        np.array([1e-6, 0, 2e-7]),
        np.array([0.0, 0.0, np.pi]),
    ]
    for rv in vectors:
        expected = as4(Rotation.from_rotvec(rv))
        np.testing.assert_allclose(km.rotation_vector(*rv), expected, atol=1e-12)
        np.testing.assert_allclose(symbolic(km.rotation_vector, q[:3], rv), expected, atol=1e-12)
    # the gradient at 0 is finite: d/drz of R[1, 0] is 1
    g = km.gradient(km.rotation_vector(*q[:3])[1, 0])
    assert evaluate(g[q[2].derivative()], {s: 0.0 for s in q[:3]})[0, 0] == pytest.approx(1.0)
