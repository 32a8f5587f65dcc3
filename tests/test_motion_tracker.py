"""The configuration tracker on models nobody tuned it for: noise-free observations of all
links give back the configuration; selective updates; bad input leaves the estimate."""

import warnings

import numpy as np
import pytest

import kineverse.math as km
from kineverse.demos import gallery
from kineverse.errors import TrackerError
from kineverse.kinematics import load_urdf
from kineverse.model import Model
from kineverse.motion import ConfigurationTracker, TrackerEstimate
from kineverse.motion._tracker_methods import thesis_controller
from robots import DATA, URDFS


def _load(file, prefix=None):
    model = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # missing visual meshes
        root = load_urdf(model, file, prefix=prefix)
    return model, [root / "links" / name for name in model[root].links]


def _poses(model, frames, values):
    """Ground-truth poses of ``frames`` at ``values`` (symbol -> number)."""
    out = {}
    for f in frames:
        pose = getattr(model[f], "pose", model[f])
        if km.is_symbolic(pose):
            syms = sorted(km.free_symbols(pose), key=lambda s: s.name)
            pose = km.compile(pose, syms)(np.array([values[s] for s in syms]))
        out[f] = np.asarray(pose, dtype=float)
    return out


def _sample(model, tracker, rng, cap=1.5):
    """Uniform within the DoF's bounds (and ±cap), rejecting samples outside the model's
    other constraints (a ball joint's cone)."""
    lo, hi = [], []
    for s in tracker.symbols:
        a, b = model.bounds(s)
        lo.append(max(a, -cap))
        hi.append(min(b, cap))
    checks = [
        km.compile(km.vstack([c.lower - c.expr, c.expr - c.upper]), tracker.symbols)
        for c in tracker.problem.constraints.values()
    ]
    while True:
        q = rng.uniform(lo, hi)
        if all((np.asarray(f(q)) <= 0).all() for f in checks):
            return q


def _recovers(model, frames, *, samples=3, seed=0, method="default", **kwargs):
    tracker = ConfigurationTracker(model, frames, method=method, backend="casadi", **kwargs)
    rng = np.random.default_rng(seed)
    for _ in range(samples):
        q = _sample(model, tracker, rng)
        tracker.reset()
        est = tracker.update(_poses(model, frames, dict(zip(tracker.symbols, q, strict=True))))
        assert isinstance(est, TrackerEstimate)
        assert est.iterations <= 10
        assert np.abs(tracker.vector - q).max() <= 1e-6, (est, q)
    return tracker


@pytest.mark.parametrize("robot", ["panda", "testbot", "fetch_gripper", "ur5"])
def test_noise_free_observations_of_all_links_give_q_back_on_other_robots(robot):
    file = DATA / "kineverse_experiment_world/urdf/fetch_gripper.urdf"
    model, frames = _load(URDFS[robot] if robot in URDFS else file)
    tracker = _recovers(model, frames)
    assert tracker.symbols


@pytest.mark.parametrize("build", ["crank_slider", "screw_and_ball", "four_bar", "gripper_mimic"])
def test_gallery_mechanisms_whose_observations_determine_q(build):
    model, _, _ = getattr(gallery, build)()
    root = next(iter(model.data))
    frames = [p for p in model.paths(f"{root}/links", depth=1) if p != model.paths(root)[0]]
    frames = [p for p in frames if hasattr(model[p], "pose")]
    _recovers(model, frames)


def test_kitchen_noise_free_both_methods_and_the_giskard_form():
    model, frames = _load(URDFS["kitchen"])
    thesis = ConfigurationTracker(model, frames, method="thesis", backend="casadi")
    assert len(thesis.symbols) == 23 and len(thesis.frames) == 41
    assert len(thesis.static_frames) == 19
    rng = np.random.default_rng(3)
    q = _sample(model, thesis, rng)
    obs = _poses(model, frames, dict(zip(thesis.symbols, q, strict=True)))
    est = thesis.update(obs)
    assert est.reason == "converged" and est.sd is None
    assert np.abs(thesis.vector - q).max() < 2e-3  # the thesis' rule stops at 1e-3
    # one step of the condensed QP is the Giskard QP's command (slacks eliminated)
    qp = thesis_controller(thesis.problem, backend="casadi")
    start = dict(zip(thesis.symbols, np.zeros(23), strict=True))
    params = thesis._params
    command = qp.solve(start, parameters=params)
    q1, _, _ = thesis._solver.iterate(np.zeros(23), params, 1, -1.0)
    assert np.allclose(q1, [command[s.derivative()] for s in thesis.symbols], atol=1e-7)
    default = _recovers(model, frames, samples=2)
    est = default.update(obs)
    assert all(0 < sd < 0.1 for sd in est.sd.values())


def test_frames_not_observed_take_no_part():
    model, frames = _load(URDFS["testbot"])
    tracker = ConfigurationTracker(model, frames, backend="casadi")
    q = _sample(model, tracker, np.random.default_rng(1))
    obs = _poses(model, frames, dict(zip(tracker.symbols, q, strict=True)))
    tip = tracker.frames[0]
    moved = {s for s in km.free_symbols(model[tip].pose)}
    est = tracker.update({tip: obs[tip]})
    for s, v in est.values.items():
        if s not in moved:
            assert v == 0.0 and est.sd[s] == np.inf
    tracker.update(obs)
    assert np.abs(tracker.vector - q).max() <= 1e-6
    tracker.reset({tracker.symbols[0]: 0.25})
    assert tracker.vector[0] == 0.25 and not tracker.vector[1:].any()


@pytest.mark.parametrize(
    "pose, match",
    [
        (np.full((4, 4), np.nan), "NaN"),
        (np.eye(3), "shape"),
        (np.diag([1.0, 2.0, 1.0, 1.0]), "orthonormal"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), "orthonormal"),
        ("a pose", "numeric"),
    ],
)
def test_bad_observations_are_typed_errors_naming_the_frame(pose, match):
    model, frames = _load(URDFS["testbot"])
    tracker = ConfigurationTracker(model, frames, backend="casadi")
    tracker.reset({tracker.symbols[0]: 0.1})
    before = tracker.vector
    good = {f: np.eye(4) for f in tracker.frames}
    frame = tracker.frames[-1]
    with pytest.raises(TrackerError, match=match) as info:
        tracker.update({**good, frame: pose})
    assert info.value.frame == str(frame) and str(frame) in str(info.value)
    assert np.array_equal(tracker.vector, before)
    with pytest.raises(TrackerError, match="not a frame of this tracker") as info:
        tracker.update({"testbot/links/nowhere": np.eye(4)})
    assert info.value.frame == "testbot/links/nowhere"
    assert np.array_equal(tracker.vector, before)


def test_bad_construction_is_a_typed_error():
    model, frames = _load(URDFS["testbot"])
    with pytest.raises(TrackerError, match="no frame"):
        ConfigurationTracker(model, ["testbot/links/nowhere"])
    with pytest.raises(TrackerError, match="twice"):
        ConfigurationTracker(model, [frames[1], frames[1]])
    with pytest.raises(TrackerError, match="nothing to track"):
        ConfigurationTracker(model, [frames[0]])
    with pytest.raises(TrackerError, match="not a frame"):
        ConfigurationTracker(model, ["testbot/joints"])
    with pytest.raises(TrackerError, match="method"):
        ConfigurationTracker(model, frames, method="magic")  # type: ignore[arg-type]
    with pytest.raises(TrackerError, match="loss"):
        ConfigurationTracker(model, frames, loss="l7")
    with pytest.raises(TrackerError, match="> 0"):
        ConfigurationTracker(model, frames, position_sigma=0.0)
    with pytest.raises(TrackerError, match="at least 1"):
        ConfigurationTracker(model, frames, max_iterations=0)
    tracker = ConfigurationTracker(model, frames, backend="casadi")
    with pytest.raises(TrackerError, match="not a DoF"):
        tracker.reset({"testbot/joints/nowhere": 1.0})


def test_a_knob_observed_half_a_turn_away_is_not_left_at_the_other_limit():
    # the rotation metric is flat near 180°, and the short way round is blocked by the
    # limit at 0: without basin hopping the estimate stays at 0 (an error of π)
    model, _ = _load(URDFS["kitchen"])
    knob = "iai_oven_area/links/oven_area_oven_knob_oven"
    tracker = ConfigurationTracker(model, [knob], backend="casadi")
    (symbol,) = tracker.symbols
    assert model.bounds(symbol) == pytest.approx((0.0, np.pi))
    observed = _poses(model, [knob], {symbol: 3.2})  # beyond the limit, as noise makes it
    est = tracker.update(observed)
    assert est.values[symbol] == pytest.approx(np.pi, abs=1e-6)
