"""Articulation estimation from observed poses (issue 18)."""

import numpy as np
import pytest

from kineverse.errors import EstimationError
from kineverse.estimation import Noise, estimate_articulation
from kineverse.estimation._se3 import rodrigues, rotvec_matrix, screw_poses, slide_poses

NOISE = Noise(position=0.005, rotation=np.radians(2.0))


def pose(rotvec=(0, 0, 0), t=(0, 0, 0)):
    out = np.eye(4)
    out[:3, :3] = rotvec_matrix(np.asarray(rotvec, dtype=float))
    out[:3, 3] = t
    return out


def noisy(poses, rng, noise=NOISE, outliers=0.0):
    out = poses.copy()
    for k in range(len(out)):
        if rng.random() < outliers:
            out[k] = out[k] @ pose(rng.normal(size=3), rng.normal(scale=0.3, size=3))
            continue
        out[k] = out[k] @ pose(
            rng.normal(scale=noise.rotation, size=3), rng.normal(scale=noise.position, size=3)
        )
    return out


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def open_close(lo, hi, n, slot, slots=3):
    """Joint values over n steps: still at lo except in its ``slot`` of the time, where
    the joint opens to hi and closes again (one joint moves at a time)."""
    q = np.full(n, float(lo))
    m = n // slots
    half = np.linspace(lo, hi, m // 2)
    q[slot * m : slot * m + 2 * len(half)] = np.concatenate([half, half[::-1]])
    return q


def scene(rng, outliers=0.1, n=150, noise=NOISE):
    """A cabinet in the world with a revolute door, a prismatic drawer, a screw lid and
    a handle fixed to the door."""
    base = pose((0.1, -0.2, 0.4), (1.0, 0.5, 0.2))
    door_axis, door_c = unit([0.1, 0.05, 1.0]), np.array([0.3, -0.2, 0.0])
    door = base @ screw_poses(
        door_axis, door_c, 0.0, pose((0, 0, 0.3), (0.7, 0.1, 0.4)), open_close(0, 1.4, n, 0)
    )
    drawer_axis = unit([1.0, 0.2, -0.1])
    drawer = base @ slide_poses(
        drawer_axis, pose((0.2, 0, 0), (0.2, 0.4, 0.1)), open_close(0, 0.4, n, 1)
    )
    lid_axis = unit([0.0, 0.3, 1.0])
    lid = base @ screw_poses(
        lid_axis,
        np.array([0.0, 0.5, 0.8]),
        0.02,
        pose((0, 0, 0), (0.1, 0.6, 0.9)),
        open_close(0, 6.0, n, 2),
    )
    handle = door @ pose((0, 0.2, 0), (0.05, 0.3, 0.0))
    truth = {
        "door": ("revolute", door_axis),
        "drawer": ("prismatic", drawer_axis),
        "lid": ("screw", lid_axis),
        "handle": ("fixed", None),
    }
    obs = {
        "base": base[None].repeat(n, 0),
        "door": door,
        "drawer": drawer,
        "lid": lid,
        "handle": handle,
    }
    return {k: noisy(v, rng, noise, outliers) for k, v in obs.items()}, truth


def axis_error_deg(a, b):
    return float(np.degrees(np.arccos(min(1.0, abs(float(np.dot(a, b)))))))


@pytest.fixture(scope="module")
def cabinet():
    obs, truth = scene(np.random.default_rng(1))
    return obs, truth, estimate_articulation(obs, noise=NOISE, root="base")


def test_structure_is_the_tree_of_the_true_joints(cabinet):
    _, _, result = cabinet
    edges = {frozenset((e.parent, e.child)) for e in result.edges}
    assert len(result.edges) == 4 and result.root == "base"
    assert frozenset(("door", "handle")) in edges  # they move together: one fixed edge
    assert frozenset(("base", "drawer")) in edges and frozenset(("base", "lid")) in edges
    # the door's hinge connects the base to the door or (equivalently) to its handle
    assert edges & {frozenset(("base", "door")), frozenset(("base", "handle"))}
    fixed = [e for e in result.edges if e.family == "fixed"]
    assert [frozenset((e.parent, e.child)) for e in fixed] == [frozenset(("door", "handle"))]


def test_families_axes_and_pitch_are_recovered_with_noise_and_outliers(cabinet):
    _, truth, result = cabinet
    for e in result.edges:
        assert e.identifiable, e.reason
        assert e.fit.inliers.mean() > 0.75
    hinge = next(e for e in result.edges if e.parent == "base" and e.child in ("door", "handle"))
    assert hinge.family == "revolute"
    assert axis_error_deg(hinge.fit.axis, truth["door"][1]) < 2.0
    drawer, lid = result.edge("drawer"), result.edge("lid")
    assert (
        drawer.family == "prismatic" and axis_error_deg(drawer.fit.axis, truth["drawer"][1]) < 4.0
    )
    assert lid.family == "screw" and axis_error_deg(lid.fit.axis, truth["lid"][1]) < 2.0
    # the axis may come out reversed; the pitch's sign then flips with the joint value
    assert abs(abs(lid.fit.pitch) - 0.02) < 0.005
    assert set(lid.fit.std) == {"axis_deg", "origin_m", "pitch"}
    # joint values: 0 at rest, the observed range of the motion (outliers' values are junk)
    assert np.ptp(hinge.fit.values[hinge.fit.inliers]) == pytest.approx(1.4, abs=0.2)
    q_true, q = open_close(0, 0.4, 150, 1), np.abs(drawer.fit.values)
    assert np.sqrt(np.mean((q - q_true)[drawer.fit.inliers] ** 2)) < 0.03
    assert np.ptp(lid.fit.values[lid.fit.inliers]) == pytest.approx(6.0, abs=0.3)
    assert drawer.fit.residuals.shape == (150, 2)


def test_nearly_exact_observations_give_exact_joints():
    obs, truth = scene(np.random.default_rng(2), outliers=0.0, noise=Noise(1e-5, 1e-5))
    result = estimate_articulation(obs, noise=Noise(1e-4, 1e-4), root="base")
    for child in ("drawer", "lid"):
        fit = result.edge(child).fit
        assert axis_error_deg(fit.axis, truth[child][1]) < 0.01
        assert fit.residuals[:, 0].max() < 1e-3 and fit.residuals[:, 1].max() < 1e-3
    assert abs(abs(result.edge("lid").fit.pitch) - 0.02) < 1e-4
    assert (
        np.abs(np.abs(result.edge("drawer").fit.values) - open_close(0, 0.4, 150, 1)).max() < 1e-3
    )


def test_a_reversed_pair_is_the_inverse_articulation(cabinet):
    _, _, result = cabinet
    from kineverse.estimation._estimate import _invert

    lid = result.pairs[("base", "lid")]
    back = _invert(lid)
    fwd, rev = lid.fit.poses(), back.fit.poses()
    assert np.allclose(np.linalg.inv(fwd), rev, atol=1e-9)


def test_parts_that_do_not_move_are_fixed_not_a_made_up_joint():
    rng = np.random.default_rng(3)
    a = noisy(np.repeat(pose((0.2, 0, 0), (0.5, 0, 0))[None], 40, 0), rng)
    b = noisy(np.repeat(pose((0, 0.3, 0), (0.5, 0.2, 0.1))[None], 40, 0), rng)
    result = estimate_articulation({"a": a, "b": b}, noise=NOISE)
    assert result.edges[0].family == "fixed"


def test_only_moving_families_on_still_parts_is_not_identifiable():
    rng = np.random.default_rng(4)
    still = noisy(np.repeat(np.eye(4)[None], 40, 0), rng)
    other = noisy(np.repeat(pose(t=(0.3, 0, 0))[None], 40, 0), rng)
    result = estimate_articulation({"a": still, "b": other}, families=("revolute",), noise=NOISE)
    edge = result.edges[0]
    assert not edge.identifiable and edge.fit is None and edge.family is None
    assert edge.reason


def test_random_motion_is_not_identifiable():
    rng = np.random.default_rng(5)
    n = 60
    a = np.repeat(np.eye(4)[None], n, 0)
    b = np.stack([pose(rng.normal(size=3), rng.normal(scale=0.5, size=3)) for _ in range(n)])
    result = estimate_articulation({"a": a, "b": b}, noise=NOISE)
    assert not result.edges[0].identifiable


def test_quaternion_rows_are_accepted():
    from kineverse.estimation import as_poses

    t = as_poses([[1, 2, 3, 0, 0, np.sin(0.25), np.cos(0.25)]], "p")
    assert np.allclose(t[0, :3, 3], [1, 2, 3])
    assert np.allclose(t[0, :3, :3], rodrigues(np.array([0, 0, 1.0]), np.array([0.5]))[0])


@pytest.mark.parametrize(
    ("observations", "match"),
    [
        ({"a": np.repeat(np.eye(4)[None], 10, 0)}, "at least two part"),
        ({"a": np.repeat(np.eye(4)[None], 3, 0), "b": np.repeat(np.eye(4)[None], 3, 0)}, "too few"),
        (
            {"a": np.repeat(np.eye(4)[None], 10, 0), "b": np.repeat(np.eye(4)[None], 9, 0)},
            "lengths differ",
        ),
        ({"a": np.full((10, 4, 4), np.nan), "b": np.repeat(np.eye(4)[None], 10, 0)}, "NaN"),
        (
            {"a": np.repeat((2 * np.eye(4))[None], 10, 0), "b": np.repeat(np.eye(4)[None], 10, 0)},
            "bottom row|orthonormal",
        ),
        (
            {
                "a": np.repeat(np.diag([2.0, 1, 1, 1])[None], 10, 0),
                "b": np.repeat(np.eye(4)[None], 10, 0),
            },
            "orthonormal",
        ),
        (
            {
                "a": np.repeat(np.diag([-1.0, 1, 1, 1])[None], 10, 0),
                "b": np.repeat(np.eye(4)[None], 10, 0),
            },
            "determinant",
        ),
        ({"a": np.zeros((10, 7)), "b": np.repeat(np.eye(4)[None], 10, 0)}, "quaternion"),
        ({"a": np.zeros((10, 3)), "b": np.repeat(np.eye(4)[None], 10, 0)}, "shape"),
        ({"a": [["x"] * 7] * 10, "b": np.repeat(np.eye(4)[None], 10, 0)}, "not numbers"),
    ],
)
def test_bad_observations_raise_a_typed_error(observations, match):
    with pytest.raises(EstimationError, match=match):
        estimate_articulation(observations)


def test_bad_timestamps_unknown_families_and_root_raise():
    obs = {"a": np.repeat(np.eye(4)[None], 10, 0), "b": np.repeat(np.eye(4)[None], 10, 0)}
    with pytest.raises(EstimationError, match="increasing"):
        estimate_articulation(obs, timestamps=[0, 1, 2, 3, 3, 4, 5, 6, 7, 8])
    with pytest.raises(EstimationError, match="unknown families"):
        estimate_articulation(obs, families=("revolute", "spline"))
    with pytest.raises(EstimationError, match="root") as err:
        estimate_articulation(obs, root="c")
    assert err.value.part == "c"


def test_the_learned_model_is_operations_whose_fk_reproduces_the_observations(cabinet):
    from kineverse.estimation import add_articulation, relative_poses
    from kineverse.kinematics import ForwardKinematics
    from kineverse.model import Model

    obs, _, result = cabinet
    model = Model()
    add_articulation(model, result, "cabinet")
    tags = model.tags
    assert "create cabinet/links/door" in tags and "create cabinet/joints/drawer" in tags
    fk = ForwardKinematics(model, "cabinet", backend="casadi")
    assert set(result.parts) <= set(fk.links)
    for edge in result.edges:
        if edge.family == "fixed":
            continue
        q = edge.fit.values
        rel = relative_poses(obs[edge.parent], obs[edge.child])
        for k in np.flatnonzero(edge.fit.inliers)[::10]:
            values = {f"cabinet/joints/{edge.child}": q[k]}
            poses = fk.poses(fk.vector(values))
            got = np.linalg.inv(poses[edge.parent]) @ poses[edge.child]
            assert np.allclose(got, edge.fit.poses(q[k : k + 1])[0], atol=1e-6)
            assert np.linalg.norm(got[:3, 3] - rel[k, :3, 3]) < 0.2
    assert "connect cabinet/links/base cabinet/links/drawer" in tags
    assert Model.load(model.save()).tags == tags  # saved and replayed like a URDF object


def test_pairs_that_never_move_or_move_as_two_joints_in_turn_are_not_fitted_in_full(cabinet):
    obs, _, result = cabinet
    compound = {p for p, e in result.pairs.items() if "compound" in e.reason}
    # e.g. door-drawer: the door turns, later the drawer slides; never one joint
    assert frozenset(("door", "drawer")) in {frozenset(p) for p in compound}
    assert all(
        not result.pairs[p].identifiable and not result.pairs[p].candidates for p in compound
    )
    assert set(result.pairs[("door", "handle")].candidates) == {"fixed"}  # never moves
    # the structure is the one that fitting every pair in full finds
    full = estimate_articulation(obs, noise=NOISE, root="base", prune=False)
    assert {(e.parent, e.child, e.family) for e in full.edges} == {
        (e.parent, e.child, e.family) for e in result.edges
    }
