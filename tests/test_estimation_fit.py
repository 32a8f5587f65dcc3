"""Estimation: the families' symbolic Jacobians, the planar family, calibrated
uncertainties and inputs that identify nothing (issue 18, items 1 and 4)."""

import numpy as np
import pytest

from kineverse.errors import EstimationError
from kineverse.estimation import add_articulation, estimate_articulation, fit_family
from kineverse.estimation._refine import PARAMS, _Problem
from kineverse.estimation._se3 import reference, screw_poses, slide_poses
from test_estimation import NOISE, axis_error_deg, noisy, open_close, pose, unit


@pytest.mark.parametrize("family", sorted(PARAMS))
def test_the_compiled_jacobians_match_finite_differences(family):
    rng = np.random.default_rng(0)
    axis = unit(rng.normal(size=3))
    offset = pose(rng.normal(size=3), rng.normal(size=3))
    obs = (offset @ pose(rng.normal(size=3) * 0.3, (0.1, 0.2, 0.0)))[None]
    problem = _Problem(family, obs, NOISE)
    origin = reference(axis) if family == "planar" else rng.normal(size=3)
    state = (axis, origin, 0.03, offset)
    q = rng.normal(size=(1, problem.d))
    r, jac = problem.evaluate(state, q)
    eps = 1e-7
    for i in range(problem.k + problem.d):
        if i < problem.k:
            step = np.zeros(problem.k)
            step[i] = eps
            moved, _ = problem.evaluate(problem.step(state, step), q)
        else:
            dq = q.copy()
            dq[0, i - problem.k] += eps
            moved, _ = problem.evaluate(state, dq)
        assert np.allclose((moved - r) / eps, jac[:, :, i], rtol=1e-4, atol=1e-3 * abs(jac).max())


def sliding_box(rng, n=150, outliers=0.1):
    """A box pushed around on a tilted table: x, y and θ about the table's normal (its
    z axis, returned), along a path that covers the plane (no 1-D curve explains it)."""
    table = pose((0.2, -0.1, 0.3), (0.5, 0.2, 0.7))
    t = np.linspace(0, 1, n)
    x, y = 0.3 * np.sin(6 * np.pi * t), 0.2 * np.sin(10 * np.pi * t)
    theta = 0.6 * np.sin(4 * np.pi * t)
    rest = pose((0, 0, 0.4), (0.1, 0.0, 0.05))
    local = np.stack(
        [pose((0, 0, th), (xi, yi, 0)) @ rest for xi, yi, th in zip(x, y, theta, strict=True)]
    )
    obs = {"table": table[None].repeat(n, 0), "box": table @ local}
    return {k: noisy(v, rng, NOISE, outliers) for k, v in obs.items()}, np.array([0, 0, 1.0])


def test_a_box_sliding_on_a_table_is_planar_with_the_tables_normal():
    obs, normal = sliding_box(np.random.default_rng(6))
    result = estimate_articulation(obs, noise=NOISE, root="table")
    edge = result.edges[0]
    assert edge.identifiable and edge.family == "planar", edge.reason
    assert axis_error_deg(edge.fit.axis, normal) < 2.0
    assert edge.fit.values.shape == (150, 3) and edge.fit.std["axis_deg"] < 2.0
    # the planar fit is better than any 1-DoF family by far; θ spans the turns of 1.2 rad
    assert edge.fit.bic < min(f.bic for n, f in edge.candidates.items() if n != "planar")
    assert np.ptp(edge.fit.values[edge.fit.inliers, 2]) == pytest.approx(1.2, abs=0.1)
    from kineverse.estimation._estimate import _invert

    back = _invert(edge)
    assert np.allclose(np.linalg.inv(edge.fit.poses()), back.fit.poses(), atol=1e-9)


def test_a_planar_edge_becomes_a_planar_joint_whose_fk_reproduces_the_fit():
    from kineverse.kinematics import ForwardKinematics
    from kineverse.model import Model

    obs, _ = sliding_box(np.random.default_rng(7), outliers=0.0)
    result = estimate_articulation(obs, noise=NOISE, root="table")
    model = Model()
    add_articulation(model, result, "box")
    fk = ForwardKinematics(model, "box", backend="casadi")
    fit = result.edges[0].fit
    for k in (0, 40, 90, 149):
        x, y, th = fit.values[k]
        j = "box/joints/box"
        poses = fk.poses(fk.vector({f"{j}/x": x, f"{j}/y": y, f"{j}/theta": th}))
        got = np.linalg.inv(poses["table"]) @ poses["box"]
        assert np.allclose(got, fit.poses(fit.values[k : k + 1])[0], atol=1e-6)


def _z_scores(family, seeds):
    """|error| / 1σ of the axis (and pitch) over fits to synthetic data with the stated
    noise."""
    axis_z, pitch_z = [], []
    for seed in seeds:
        rng = np.random.default_rng(100 + seed)
        axis = unit(rng.normal(size=3))
        origin = rng.normal(size=3) * 0.3
        offset = pose(rng.normal(size=3) * 0.3, rng.normal(size=3) * 0.3)
        q = open_close(0, 0.4, 120, 0, slots=2)
        if family == "prismatic":
            truth = slide_poses(axis, offset, q)
        else:
            truth = screw_poses(axis, origin, 0.03 if family == "screw" else 0.0, offset, 3 * q)
        fit = fit_family(family, noisy(truth, rng), NOISE)
        axis_z.append(axis_error_deg(fit.axis, axis) / fit.std["axis_deg"])
        if family == "screw":
            pitch_z.append((abs(fit.pitch) - 0.03) / fit.std["pitch"])
    return np.array(axis_z), np.array(pitch_z)


@pytest.mark.parametrize("family", ["prismatic", "revolute", "screw"])
def test_the_stated_uncertainties_match_the_errors(family):
    axis_z, pitch_z = _z_scores(family, range(24))
    # the axis error is 2-D: E[(error / σ)²] = 1 when σ is right; 24 fits give ±0.3
    assert 0.6 < np.sqrt(np.mean(axis_z**2)) < 1.5
    assert (axis_z > 3.5).sum() <= 1
    if family == "screw":
        assert 0.6 < np.sqrt(np.mean(pitch_z**2)) < 1.5


def test_observations_in_part_frames_with_outliers_keep_the_uncertainty_honest():
    """Each part observed in the world with its own noise (the parent's rotation noise
    moves the child by the lever arm) and 10 % outliers."""
    z = []
    for seed in range(12):
        rng = np.random.default_rng(200 + seed)
        axis, n = unit(rng.normal(size=3)), 120
        base = pose(rng.normal(size=3) * 0.3, rng.normal(size=3))
        drawer = base @ slide_poses(
            axis, pose(t=rng.normal(size=3) * 0.3), open_close(0, 0.4, n, 0)
        )
        obs = {
            "base": noisy(base[None].repeat(n, 0), rng, outliers=0.1),
            "drawer": noisy(drawer, rng, outliers=0.1),
        }
        fit = estimate_articulation(obs, noise=NOISE).edges[0].fit
        assert fit.family == "prismatic"
        z.append(axis_error_deg(fit.axis, axis) / fit.std["axis_deg"])
    assert 0.5 < np.sqrt(np.mean(np.square(z))) < 1.7


def _still(n=40, seed=8):
    rng = np.random.default_rng(seed)
    return {
        "a": noisy(np.repeat(pose((0.2, 0, 0), (0.5, 0, 0))[None], n, 0), rng),
        "b": noisy(np.repeat(pose((0, 0.3, 0), (0.5, 0.2, 0.1))[None], n, 0), rng),
    }


@pytest.mark.parametrize(
    ("timestamps", "match"),
    [
        (np.arange(39.0), "40 finite"),
        (np.r_[np.arange(39.0), np.nan], "40 finite"),
        (np.r_[np.arange(20.0), np.arange(20.0)], "strictly increasing"),
        ("soon", "40 finite"),
        ({"a": np.arange(40.0), "b": np.arange(40.0) + 0.5}, "'b' was observed at other times"),
        ({"a": np.arange(40.0)}, "exactly the observed parts"),
        ({"a": np.arange(40.0), "b": np.arange(40.0)[::-1]}, "part 'b'"),
    ],
)
def test_inconsistent_timestamps_raise_a_typed_error(timestamps, match):
    with pytest.raises(EstimationError, match=match):
        estimate_articulation(_still(), timestamps=timestamps)


def test_per_part_timestamps_that_agree_are_accepted():
    t = np.linspace(0, 2, 40)
    result = estimate_articulation(_still(), noise=NOISE, timestamps={"a": t, "b": t + 1e-9})
    assert result.edges[0].family == "fixed"


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        (lambda p: p[:5], "too few"),
        (lambda p: p.__setitem__((3, 0, 3), np.nan) or p, "NaN"),
        (lambda p: p.__setitem__((3, slice(0, 3), 0), p[3, :3, 0] * 1.01) or p, "orthonormal"),
    ],
)
def test_bad_poses_of_one_part_raise_naming_the_part(bad, match):
    obs = _still()
    obs["b"] = bad(obs["b"].copy())
    if match == "too few":
        obs["a"] = obs["a"][:5]
    with pytest.raises(EstimationError, match=match) as err:
        estimate_articulation(obs)
    if match != "too few":
        assert err.value.part == "b"


def test_a_joint_seen_moving_in_two_observations_is_not_made_up():
    rng = np.random.default_rng(9)
    n = 30
    q = np.zeros(n)
    q[10:12] = 0.8  # two observations of an open door among 28 closed ones
    door = screw_poses(np.array([0, 0, 1.0]), np.zeros(3), 0.0, pose(t=(0.5, 0, 0)), q)
    obs = {"base": noisy(np.repeat(np.eye(4)[None], n, 0), rng), "door": noisy(door, rng)}
    edge = estimate_articulation(obs, noise=NOISE).edges[0]
    assert edge.family in (None, "fixed")  # never a revolute joint from two poses
    only = estimate_articulation(obs, families=("revolute",), noise=NOISE).edges[0]
    assert not only.identifiable and only.fit is None and "motion" in only.reason


def test_motion_below_the_noise_is_fixed():
    rng = np.random.default_rng(10)
    n = 80
    q = open_close(0, 0.002, n, 0, slots=1)  # a 2 mm slide under 5 mm noise
    drawer = slide_poses(np.array([1.0, 0, 0]), pose(t=(0.3, 0, 0)), q)
    obs = {"base": noisy(np.repeat(np.eye(4)[None], n, 0), rng), "drawer": noisy(drawer, rng)}
    assert estimate_articulation(obs, noise=NOISE).edges[0].family == "fixed"


def test_many_parts_moving_in_turn_keep_their_structure_and_skip_most_pairs():
    """Seven drawers and doors opened one after the other, 10 % outliers per part: only
    the base–part pairs and a few others are fitted in full."""
    rng = np.random.default_rng(11)
    joints, per = 7, 30
    n = joints * per
    base = pose((0, 0, 0.3), (1, 2, 0))
    obs, truth = {"base": base[None].repeat(n, 0)}, {}
    for j in range(joints):
        rest = pose(rng.normal(size=3) * 0.2, rng.uniform(-0.5, 0.5, size=3))
        q = open_close(0, 1.0, n, j, slots=joints)
        if j % 2:
            axis = unit(rng.normal(size=3) * 0.1 + [1, 0, 0])
            obs[f"p{j}"] = base @ slide_poses(axis, rest, 0.4 * q)
            truth[f"p{j}"] = "prismatic"
        else:
            axis = unit(rng.normal(size=3) * 0.1 + [0, 0, 1])
            hinge = rest[:3, 3] + rng.normal(size=3) * 0.2
            obs[f"p{j}"] = base @ screw_poses(axis, hinge, 0.0, rest, 1.4 * q)
            truth[f"p{j}"] = "revolute"
    obs = {k: noisy(v, rng, outliers=0.1) for k, v in obs.items()}
    result = estimate_articulation(obs, noise=NOISE, root="base")
    assert {(e.parent, e.child, e.family) for e in result.edges} == {
        ("base", p, f) for p, f in truth.items()
    }
    compound = [e for e in result.pairs.values() if "compound" in e.reason]
    assert len(compound) >= 15  # of the 21 pairs of moving parts


def test_the_relative_pose_covariance_matches_simulated_noise():
    """The covariance `whitening` assumes for T_a⁻¹ T_b (lever arm and its correlation
    with the rotation error) is the one two noisy part observations produce."""
    from kineverse.estimation._noise import pair_noise, whitening
    from kineverse.estimation._se3 import vee

    rng = np.random.default_rng(12)
    n = 20000
    a, b = pose((0.3, -0.2, 0.5), (0.2, 0.1, 0.0)), pose((0.1, 0.4, -0.3), (0.9, -0.4, 0.3))
    truth = np.linalg.inv(a) @ b
    obs_a, obs_b = noisy(a[None].repeat(n, 0), rng), noisy(b[None].repeat(n, 0), rng)
    rel = np.linalg.inv(obs_a) @ obs_b
    res = np.concatenate(
        [rel[:, :3, 3] - truth[:3, 3], vee(truth[:3, :3].T @ rel[:, :3, :3])], axis=1
    )
    white, _ = whitening(truth[None], pair_noise(NOISE, truth[None]))(res, np.zeros((n, 6, 1)))
    # whitened residuals have unit covariance (to the Monte-Carlo error and 2nd order)
    assert np.allclose(np.cov(white.T), np.eye(6), atol=0.06)


def test_weighing_by_the_full_covariance_beats_a_scalar_noise():
    from kineverse.estimation import Noise
    from kineverse.estimation._noise import pair_noise

    full, scalar = [], []
    for seed in range(8):
        rng = np.random.default_rng(300 + seed)
        axis, n = unit(rng.normal(size=3)), 120
        base = pose(rng.normal(size=3) * 0.3, rng.normal(size=3))
        rest = pose(t=unit(rng.normal(size=3)) * 0.8)  # the lever arm: 0.8 m
        drawer = base @ slide_poses(axis, rest, open_close(0, 0.3, n, 0, slots=2))
        rel = np.linalg.inv(noisy(base[None].repeat(n, 0), rng)) @ noisy(drawer, rng)
        noise = pair_noise(NOISE, rel)
        plain = Noise(position=noise.position, rotation=noise.rotation)
        full.append(axis_error_deg(fit_family("prismatic", rel, noise).axis, axis))
        scalar.append(axis_error_deg(fit_family("prismatic", rel, plain).axis, axis))
    assert np.mean(full) < 0.8 * np.mean(scalar)
