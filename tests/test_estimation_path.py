"""Estimation: the generic 1-DoF path family and its PathJoint (issue 18, item 1)."""

import numpy as np
import pytest

from kineverse.estimation import add_articulation, estimate_articulation
from kineverse.estimation._estimate import _invert
from kineverse.kinematics import ForwardKinematics, PathJoint
from kineverse.model import Model
from test_estimation import NOISE, noisy, open_close, pose


def curve_scene(seed=3, outliers=0.1, n=150):
    """A part that moves along a curve no parametric family explains: its position on an
    arc of an ellipse while it tilts about two changing axes."""
    s = open_close(0, 1.0, n, 1, slots=3)
    curve = np.stack(
        [
            pose(
                (0.4 * x * x, 0, 0.6 * x), (0.3 * np.cos(2 * x), 0.15 * np.sin(2 * x), 0.1 * x * x)
            )
            for x in s
        ]
    )
    base = pose((0.1, 0.2, 0.3), (1, 0, 0))
    rng = np.random.default_rng(seed)
    obs = {"ground": base[None].repeat(n, 0), "coupler": base @ curve}
    return {k: noisy(v, rng, outliers=outliers) for k, v in obs.items()}


@pytest.fixture(scope="module")
def curve():
    obs = curve_scene()
    return obs, estimate_articulation(obs, noise=NOISE)


def test_a_curved_motion_is_a_path_fitted_to_the_noise(curve):
    _, result = curve
    edge = result.edges[0]
    assert edge.identifiable and edge.family == "path", edge.reason
    fit = edge.fit
    # every parametric family explains it worse, even the 3-DoF planar one
    assert fit.bic < min(f.bic for name, f in edge.candidates.items() if name != "path")
    inl = fit.inliers
    assert inl.mean() > 0.7
    # residuals at the noise level: per axis √2 · 5 mm and √2 · 2° for a pair
    assert np.sqrt(np.mean(fit.residuals[inl, 0] ** 2)) < 0.02
    assert np.degrees(np.sqrt(np.mean(fit.residuals[inl, 1] ** 2))) < 6.0
    assert fit.values.min() >= 0.0 and fit.values.max() <= 1.0


def test_parametric_motions_do_not_become_paths():
    from test_estimation import scene

    obs, _ = scene(np.random.default_rng(1))
    result = estimate_articulation(obs, noise=NOISE, root="base")
    assert "path" not in {e.family for e in result.edges}


def test_a_path_edge_is_a_path_joint_whose_fk_reproduces_the_fit_both_ways(curve):
    _, result = curve
    for name, articulation in (("fwd", result), ("back", _reversed(result))):
        model = Model()
        add_articulation(model, articulation, name)
        joint = model[f"{name}/joints/{articulation.edges[0].child}"]
        assert isinstance(joint, PathJoint) and joint.reverse == (name == "back")
        fk = ForwardKinematics(model, name, backend="casadi")
        edge = articulation.edges[0]
        for k in (0, 60, 75, 90):
            s = edge.fit.values[k]
            poses = fk.poses(fk.vector({joint.name: s}))
            got = np.linalg.inv(poses[edge.parent]) @ poses[edge.child]
            assert np.allclose(got, edge.fit.poses(np.array([s]))[0], atol=1e-9)
        assert Model.load(model.save()).tags == model.tags


def _reversed(result):
    from kineverse.estimation import Articulation

    edge = _invert(result.edges[0])
    return Articulation(edge.parent, result.parts, (edge,), result.pairs, result.noise)


def test_a_path_joint_rejects_coefficients_that_do_not_fit_its_breaks():
    from kineverse.errors import KineverseError

    with pytest.raises(KineverseError, match="4 \\+ 1 coefficient rows"):
        PathJoint("j", "a", "b", breaks=(0.5,), coefficients=((0.0,) * 6,) * 4)
