"""The spherical family (a ball joint's 3 DoF about a point) and the nested-family rule
(a screw without a significant pitch is a revolute)."""

import json

import numpy as np
import pytest

from kineverse.cli import main
from kineverse.estimation import Noise, add_articulation, estimate_articulation, write_observations
from kineverse.estimation._se3 import rotvec_matrix, screw_poses
from kineverse.kinematics import BallJoint, ForwardKinematics
from kineverse.model import Model

NOISE = Noise(position=0.003, rotation=np.radians(1.5))
CENTRE = np.array([0.4, -0.1, 0.25])


def pose(rotvec=(0, 0, 0), t=(0, 0, 0)):
    out = np.eye(4)
    out[:3, :3] = rotvec_matrix(np.asarray(rotvec, dtype=float))
    out[:3, 3] = t
    return out


def noisy(poses, rng, outliers=0.0):
    out = poses.copy()
    for k in range(len(out)):
        if rng.random() < outliers:
            out[k] = out[k] @ pose(rng.normal(size=3), rng.normal(scale=0.3, size=3))
        else:
            out[k] = out[k] @ pose(
                rng.normal(scale=NOISE.rotation, size=3), rng.normal(scale=NOISE.position, size=3)
            )
    return out


def ball_scene(rng, n=80, outliers=0.0):
    """A base turned in the world and a part on a ball joint at CENTRE wobbling in all
    three DoF; the part's frame sits 5 cm off the centre."""
    base = pose((0.2, -0.1, 0.3), (1.0, 0.5, 0.2))
    t = np.linspace(0, 2 * np.pi, n)
    w = np.c_[0.5 * np.sin(t), 0.5 * np.sin(2 * t + 1), 0.6 * np.sin(3 * t)]
    rest = pose((0, 0, 0.4), CENTRE + np.array([0.05, 0, 0]))
    part = np.stack([pose(v, CENTRE) @ pose((0, 0, 0), -CENTRE) @ rest for v in w])
    obs = {"base": noisy(np.repeat(base[None], n, 0), rng, outliers)}
    obs["part"] = noisy(base @ part, rng, outliers)
    return obs


@pytest.mark.parametrize("outliers", [0.0, 0.1])
def test_a_ball_joint_is_spherical_about_its_centre(outliers):
    obs = ball_scene(np.random.default_rng(3), outliers=outliers)
    result = estimate_articulation(obs, root="base", noise=NOISE)
    edge = result.edge("part")
    assert edge.family == "spherical"
    assert np.linalg.norm(edge.fit.origin - CENTRE) < 0.01
    assert edge.fit.std["center_m"] < 0.01
    assert edge.fit.values.shape == (80, 3) and edge.fit.inliers.mean() > 0.95 - 2 * outliers
    # the baseline's families cannot explain it: nothing identifiable, no made-up joint
    base = estimate_articulation(obs, ("fixed", "prismatic", "revolute"), root="base", noise=NOISE)
    assert not base.edge("part").identifiable


@pytest.mark.parametrize("root", ["base", "part"])
def test_the_ball_is_written_as_a_ball_joint_that_replays_the_fit(root):
    obs = ball_scene(np.random.default_rng(4))
    result = estimate_articulation(obs, root=root, noise=NOISE)
    (edge,) = result.edges
    model = Model()
    add_articulation(model, result, "obj")
    ball = model["obj/joints/" + edge.child]
    assert isinstance(ball, BallJoint) and 0 < ball.cone_limit < np.pi
    fk = ForwardKinematics(model, "obj")
    predicted = edge.fit.poses()
    for i in range(0, 80, 9):
        q = fk.vector(dict(zip(fk.symbols, edge.fit.values[i], strict=True)))
        poses = dict(zip(fk.links, fk(q), strict=True))
        rel = np.linalg.inv(poses[edge.parent]) @ poses[edge.child]
        assert np.allclose(rel, predicted[i], atol=1e-9)
    if root == "part":  # seen from the part, the centre is in the part's frame
        rest = np.linalg.inv(obs["base"][0]) @ obs["part"][0]
        centre_in_part = np.linalg.inv(rest) @ np.r_[CENTRE, 1.0]
        assert np.linalg.norm(edge.fit.origin - centre_in_part[:3]) < 0.02


def test_a_revolute_joint_is_never_spherical_nor_a_screw():
    """On revolute motions (the baseline's kind) the richer families must not win: over
    a dozen draws the hinge stays revolute."""
    axis, centre = np.array([0.0, 0.0, 1.0]), np.array([0.3, 0.0, 0.0])
    q = np.r_[np.linspace(0, 1.4, 30), np.linspace(1.4, 0, 30)]
    door = screw_poses(axis, centre, 0.0, pose((0, 0, 0), (0.7, 0.0, 0.0)), q)
    for seed in range(12):
        rng = np.random.default_rng(seed)
        obs = {"frame": noisy(np.repeat(np.eye(4)[None], 60, 0), rng, 0.1)}
        obs["door"] = noisy(door, rng, 0.1)
        edge = estimate_articulation(obs, root="frame", noise=NOISE).edge("door")
        assert edge.family == "revolute", (seed, {f: c.bic for f, c in edge.candidates.items()})


def test_kineverse_estimate_reports_and_saves_a_ball_joint(tmp_path, capsys):
    obs = ball_scene(np.random.default_rng(5))
    path = tmp_path / "ball.jsonl"
    write_observations(path, obs, np.arange(80) * 0.1)
    argv = ["estimate", str(path), "--sigma-position", "0.003", "--sigma-deg", "1.5"]
    assert main([*argv, "--json", "--out", str(tmp_path / "ball.json")]) == 0
    (edge,) = json.loads(capsys.readouterr().out)["edges"]
    assert edge["family"] == "spherical" and len(edge["values"][0]) == 3
    assert np.linalg.norm(np.array(edge["origin"]) - CENTRE) < 0.01
    model = Model.load(json.loads((tmp_path / "ball.json").read_text()))
    assert isinstance(model["ball/joints/part"], BallJoint)
    assert main(argv) == 0
    assert "base -> part: spherical, about [0.4" in capsys.readouterr().out
