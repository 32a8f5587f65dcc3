"""Estimation under the tracker's noise and outliers: the pair's full covariance in every
test, short strokes, outliers at the ends of a series, the families' prior odds and the
spanning tree's weights (issue 18, item 1)."""

import numpy as np
import pytest

from kineverse.estimation import Noise, estimate_articulation
from kineverse.estimation._noise import pair_noise, score, whitening
from kineverse.estimation._pairs import wild_steps
from kineverse.estimation._se3 import screw_poses, vee
from test_estimation import NOISE, noisy, pose, unit


def test_noise_from_rms_lengths_is_per_axis():
    noise = Noise.from_rms(0.01, np.radians(5.0))
    assert noise.position == pytest.approx(0.01 / np.sqrt(3))
    assert noise.rotation == pytest.approx(np.radians(5.0) / np.sqrt(3))


def test_the_score_is_the_whitened_length_and_chi2_with_6_dof():
    rng = np.random.default_rng(3)
    n = 20000
    a, b = pose((0.3, -0.2, 0.5), (0.2, 0.1, 0.0)), pose((0.1, 0.4, -0.3), (0.9, -0.4, 0.3))
    truth = np.linalg.inv(a) @ b
    obs = np.linalg.inv(noisy(a[None].repeat(n, 0), rng)) @ noisy(b[None].repeat(n, 0), rng)
    noise = pair_noise(NOISE, obs)
    s = score(truth[None].repeat(n, 0), obs, noise)
    res = np.concatenate([obs[:, :3, 3] - truth[:3, 3], vee(truth[:3, :3].T @ obs[:, :3, :3])], 1)
    white, _ = whitening(obs, noise)(res, np.zeros((n, 6, 1)))
    # the same up to vee (sin θ · axis) against the rotation vector (θ · axis)
    assert np.allclose(s, (white**2).sum(axis=1), rtol=0.05)
    assert s.mean() == pytest.approx(6.0, rel=0.05)  # the lever arm is in the covariance


def test_outliers_at_the_first_and_last_steps_are_wild():
    rng = np.random.default_rng(4)
    n = 40
    door = screw_poses(np.array([0, 0, 1.0]), np.zeros(3), 0.0, pose(t=(0.5, 0, 0)),
                       np.linspace(0, 1.2, n))  # fmt: skip
    obs = noisy(door, rng)
    jumped = np.array([0, n - 2])  # (two outliers in a row at an end: not told apart)
    for k, j in enumerate(jumped):
        obs[j] = obs[j] @ pose((0.4, 0.2 * k, 0), (0.1, -0.1 * k, 0.05))
    wild = wild_steps(obs, NOISE)
    assert wild[jumped].all() and wild.sum() <= len(jumped) + 1


@pytest.mark.parametrize("seed", range(4))
def test_a_door_swinging_all_the_time_is_revolute(seed):
    """20 observations, 0 → 90° → 0: the pose that explains the most is the middle of
    the swing, and no stretch of five steps is away from it (once taken as fixed)."""
    rng = np.random.default_rng(seed)
    q = np.concatenate([np.linspace(0, np.pi / 2, 10), np.linspace(np.pi / 2, 0, 10)])
    hinge = np.array([0.0, 0.3, 0.0])
    cabinet = pose((0, 0, 0.4), (1.0, 0.2, 0.5))
    door = cabinet @ screw_poses(np.array([0, 0, 1.0]), hinge, 0.0, pose(t=(0.3, 0, 0)), q)
    obs = {"cabinet": cabinet[None].repeat(20, 0), "door": door}
    obs = {k: noisy(v, rng, outliers=0.1) for k, v in obs.items()}
    edge = estimate_articulation(obs, noise=NOISE).edges[0]
    assert edge.family == "revolute", edge.reason


def test_a_revolute_joint_is_not_taken_for_a_screw_or_planar_joint():
    """The richer families contain the revolute one; at prior odds 1 : 100 their extra
    parameters must buy more than noise and outliers do."""
    chosen = []
    for seed in range(12):
        rng = np.random.default_rng(100 + seed)
        n = 20 if seed % 2 else 100
        q = np.sin(np.linspace(0, np.pi, n)) * 1.5
        axis = unit(rng.normal(size=3))
        knob = screw_poses(axis, rng.normal(size=3) * 0.02, 0.0, pose(t=(0.02, 0, 0)), q)
        obs = {"panel": np.eye(4)[None].repeat(n, 0), "knob": knob}
        obs = {k: noisy(v, rng, outliers=0.1) for k, v in obs.items()}
        chosen.append(estimate_articulation(obs, noise=NOISE).edges[0].family)
    assert chosen == ["revolute"] * 12


@pytest.mark.parametrize("seed", range(3))
def test_the_kitchen_sink_area_under_the_tracker_noise(seed):
    """The sink cabinet's four parallel drawers (any two of them slide relative to each
    other like one prismatic joint), observed with the tracker's noise model at
    10 mm + 5° and 10 % outliers: each drawer's joint and the tree are right."""
    from kineverse.demos._estimation_eval import FULL, Level, run_scene
    from kineverse.demos._estimation_scenes import kitchen_subtrees

    scene = next(s for s in kitchen_subtrees(20) if s.name == "sink_area")
    row = run_scene(scene, Level(10.0, 5.0, 0.1), FULL, seed=seed)
    assert [j["family"] for j in row["joints"]] == ["prismatic"] * 4
    assert row["structure"] == [4, 4]
    assert max(j["axis_deg"] for j in row["joints"]) < 5.0
