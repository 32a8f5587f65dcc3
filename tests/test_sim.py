"""The MuJoCo simulation: scene equal to the model's kinematics, velocity control,
kinematic bases, real pushing, disturbances, observations and the network node."""

from __future__ import annotations

import json
import threading
import time
import warnings

import numpy as np
import pytest

import kineverse.math as km
from kineverse.errors import KineverseError
from kineverse.kinematics import (
    DiffDriveJoint,
    Frame,
    OmniBaseJoint,
    ScrewJoint,
    insert_joint,
    load_urdf,
)
from kineverse.model import Append, Create, Model
from kineverse.network import ModelServer, OperationsClient, open_session
from kineverse.sim import (
    Opening,
    PoseObserver,
    Renderer,
    SimKeys,
    Simulation,
    SimulationError,
    SimulatorNode,
    build_mjcf,
    command_message,
    noise_sigma,
    parse_opening,
    random_openings,
    read_command,
    read_observation,
    read_state,
)
from robots import URDFS
from test_network import free_endpoint, wait_for

DRAWER = "iai_kitchen/joints/sink_area_left_upper_drawer_main_joint"


def kitchen_with(robot: str) -> Model:
    model = Model()
    model.append("create world", Create("world", Frame()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Fetch's missing base_link.dae
        load_urdf(model, URDFS["kitchen"], prefix="iai_kitchen")
        load_urdf(model, URDFS[robot], prefix=robot)
    root = model.get(robot).root
    if robot == "pr2":
        base = OmniBaseJoint(
            f"{robot}/joints/base", "world", f"{robot}/links/{root}",
            linear_speed=1.0, angular_speed=0.6,
        )  # fmt: skip
    else:
        base = DiffDriveJoint(
            f"{robot}/joints/base", "world", f"{robot}/links/{root}",
            wheel_radius=0.06, wheel_separation=0.3748, wheel_speed=17.4,
        )  # fmt: skip
    insert_joint(model, f"{robot}/joints/base", base, after=f"create {robot}/links/{root}")
    return model


@pytest.fixture(scope="module")
def pr2_kitchen():
    return kitchen_with("pr2")


@pytest.fixture
def sim(pr2_kitchen):
    return Simulation(pr2_kitchen, robots=["pr2"])


def model_poses(model: Model, sim: Simulation, obj: str) -> tuple[dict, dict]:
    q = sim.positions()
    want, got = {}, sim.link_poses([obj])
    for path in got:
        pose = model.get(f"{path}/pose")
        if km.is_symbolic(pose):
            pose = km.subs(pose, {s: q[s.dof] for s in km.free_symbols(pose)}).to_numpy()
        want[path] = np.asarray(pose, dtype=float)
    return want, got


@pytest.mark.parametrize("robot", ["pr2", "fetch"])
def test_the_mujoco_scene_has_the_models_kinematics(robot, pr2_kitchen):
    model = pr2_kitchen if robot == "pr2" else kitchen_with(robot)
    sim = Simulation(model, robots=[robot])
    rng = np.random.default_rng(3)
    values = {}
    for name, j in sim.joints.items():
        if name not in sim.scene.mimics:
            lo, hi = (j.lower, j.upper) if j.lower is not None else (-1.5, 1.5)
            values[name] = rng.uniform(lo, hi)
    sim.set_positions(values)
    for obj in (robot, "iai_kitchen"):
        want, got = model_poses(model, sim, obj)
        assert len(got) == len(model.get(obj).links)
        worst = max(np.abs(want[p] - got[p]).max() for p in got)
        assert worst < 1e-9, (obj, worst)


def test_robot_joints_follow_velocity_commands_and_stop_without_them(sim):
    elbow = "pr2/joints/r_elbow_flex_joint"
    sim.set_positions({elbow: -1.0})
    for _ in range(25):  # 0.5 s of commands at 50 Hz
        sim.command({elbow: 0.4})
        sim.advance(0.02)
    moved = sim.positions([elbow])[elbow] + 1.0
    assert moved == pytest.approx(0.2, abs=0.02)
    sim.advance(1.5)  # no commands: the last one holds for command_timeout, then a stop
    assert abs(sim.velocities([elbow])[elbow]) < 1e-3
    coasted = 0.4 * sim.command_timeout
    assert sim.positions([elbow])[elbow] + 1.0 == pytest.approx(moved + coasted, abs=0.03)


def test_an_omni_base_integrates_its_commands_within_its_speed_limits(sim):
    for _ in range(50):
        sim.command({"pr2/joints/base/x": 0.3, "pr2/joints/base/theta": 2.0})  # ω limit 0.6
        sim.advance(0.02)
    q = sim.positions(["pr2/joints/base/x", "pr2/joints/base/theta"])
    assert q["pr2/joints/base/x"] == pytest.approx(0.3, abs=1e-9)
    assert q["pr2/joints/base/theta"] == pytest.approx(0.6, abs=1e-9)


def test_a_differential_drive_moves_like_a_unicycle():
    model = kitchen_with("fetch")
    sim = Simulation(model, robots=["fetch"], objects=["fetch"])
    wl, wr, T = 2.0, 3.0, 0.4
    for _ in range(20):
        sim.command({"fetch/joints/base/wheel_left": wl, "fetch/joints/base/wheel_right": wr})
        sim.advance(0.02)
    v, w = 0.06 / 2 * (wl + wr), 0.06 / 0.3748 * (wr - wl)
    q = sim.positions([f"fetch/joints/base/{c}" for c in "x y theta".split()])
    expected = (v / w * np.sin(w * T), v / w * (1 - np.cos(w * T)), w * T)
    assert np.allclose(list(q.values()), expected, atol=5e-4)


def test_a_drawer_moves_only_when_the_robot_pushes_it(sim):
    sim.set_positions({"pr2/joints/base/y": 0.87, "pr2/joints/torso_lift_joint": 0.1})
    [opening] = sim.schedule([Opening("sink_area_left_upper_drawer_main", 0.3, 0.1)])
    assert opening.part == DRAWER
    sim.advance(2.0)
    assert sim.positions([DRAWER])[DRAWER] == pytest.approx(0.3, abs=1e-6)  # damped, at rest
    for _ in range(300):  # drive the base (arms stretched forward) into the drawer's front
        sim.command({"pr2/joints/base/x": 0.2})
        sim.advance(0.02)
        if sim.positions([DRAWER])[DRAWER] < 0.1:
            break
    assert sim.positions([DRAWER])[DRAWER] < 0.1
    assert sim.data.ncon > 0


def test_openings_parse_resolve_and_fail_with_typed_errors(sim):
    assert parse_opening("iai_fridge_door=1.2@3.5") == Opening("iai_fridge_door", 1.2, 3.5)
    for bad in ("fridge", "fridge=1@", "fridge=a@1", "fridge=1@-2", "fridge=nan@1"):
        with pytest.raises(SimulationError):
            parse_opening(bad)
    with pytest.raises(SimulationError, match="sink_area_trash_drawer_main_joint"):
        sim.schedule([Opening("no_such_drawer", 0.2, 1.0)])
    parts = sim.parts()
    first = random_openings(parts, 6, seed=4)
    assert first == random_openings(parts, 6, seed=4)
    assert len({o.part for o in first}) == 6
    assert [o.t for o in first] == [2.0 + 20.0 * k for k in range(6)]
    with pytest.raises(SimulationError):
        random_openings(parts, 100, seed=0)


def test_unsupported_joints_and_unknown_objects_are_named():
    model = Model()
    model.append("create world", Create("world", Frame()))
    load_urdf(model, URDFS["microwave"], prefix="microwave")
    root = f"microwave/links/{model.get('microwave').root}"
    screw = ScrewJoint("microwave/joints/screw", "world", root, pitch=0.01)
    insert_joint(model, "microwave/joints/screw", screw, after=f"create {root}")
    with pytest.raises(SimulationError, match=r"microwave/joints/screw.*ScrewJoint"):
        build_mjcf(model)
    with pytest.raises(SimulationError, match="no_robot"):
        build_mjcf(model, robots=["no_robot"])


def test_noise_follows_table_4_3_and_the_view_cone():
    assert noise_sigma(0.01, 1.0) == pytest.approx(0.0069, abs=1e-4)
    assert noise_sigma(0.03, 2.0) == pytest.approx(0.043, abs=1e-3)
    assert noise_sigma(0.06, 3.0) == pytest.approx(0.13, abs=5e-3)
    observer = PoseObserver(alpha=0.3, seed=1)
    cam = np.eye(4)
    poses = {
        "ahead": km.translation(3.0, 0.0, 0.0),
        "edge_in": km.translation(2.0, 2.0 * np.tan(np.radians(26)), 0.0),
        "edge_out": km.translation(2.0, 2.0 * np.tan(np.radians(28)), 0.0),
        "near": km.translation(0.3, 0.0, 0.0),
        "far": km.translation(6.5, 0.0, 0.0),
        "behind": km.translation(-2.0, 0.0, 0.0),
    }
    seen, sigma = observer.observe(cam, poses)
    assert set(seen) == {"ahead", "edge_in"}
    assert sigma["ahead"] == pytest.approx(2 ** (0.3 * 3) - 1)
    # the translation's length is N(0, σ): its RMS over many draws is σ
    shifts = [observer.observe(cam, {"a": poses["ahead"]})[0]["a"][:3, 3] for _ in range(2000)]
    rms = np.sqrt(np.mean(np.sum((np.array(shifts) - [3, 0, 0]) ** 2, axis=1)))
    assert rms == pytest.approx(sigma["ahead"], rel=0.1)
    exact, _ = PoseObserver(alpha=0.0).observe(cam, poses)
    assert np.array_equal(exact["ahead"], poses["ahead"])


def test_messages_round_trip_and_reject_malformed_input():
    assert read_command(command_message({"a": 1.0}, stamp=2.0)) == {"a": 1.0}
    bad = [
        "{}",
        '{"v": 1, "name": ["a"], "velocity": [1, 2]}',
        '{"v": 1, "name": ["a"], "velocity": [NaN]}',
        '{"v": 1, "name": ["a"], "velocity": ["x"]}',
        "not json",
    ]
    for text in bad:
        with pytest.raises(KineverseError):
            read_command(text)


def test_the_renderer_draws_the_scene(sim):
    renderer = Renderer(sim, width=160, height=120)
    picture = renderer.render()
    renderer.close()
    assert picture.shape == (120, 160, 3) and picture.std() > 5


@pytest.fixture
def served(pr2_kitchen, tmp_path):
    endpoint = free_endpoint()
    server_session = open_session(listen=[endpoint])
    client_session = open_session(connect=[endpoint])
    server = ModelServer(server_session, "simtest")
    writer = OperationsClient(client_session, "simtest", timeout=10.0)
    try:
        writer.submit([Append(t, op) for t, op in pr2_kitchen.operations])
        yield client_session
    finally:
        writer.close()
        server.close()
        client_session.close()
        server_session.close()


def test_the_node_publishes_states_observations_and_takes_commands(served):
    session = served
    keys = SimKeys("simtest")
    got: dict[str, list] = {"states": [], "truth": [], "observations": []}
    subscribers = [
        session.declare_subscriber(keys.joint_states, lambda s: got["states"].append(s)),
        session.declare_subscriber(keys.truth, lambda s: got["truth"].append(s)),
        session.declare_subscriber(keys.observations, lambda s: got["observations"].append(s)),
    ]
    node = SimulatorNode(
        session, "simtest", robot="pr2", realtime_factor=2.0, alpha=0.01,
        start={"pr2/joints/head_tilt_joint": 0.5},
        openings=[Opening("sink_area_left_upper_drawer_main", 0.3, 0.2)],
    )  # fmt: skip
    commands = session.declare_publisher(keys.commands("pr2"))
    runner = threading.Thread(target=node.run, kwargs={"duration": 30.0})
    runner.start()
    try:
        assert wait_for(lambda: len(got["observations"]) > 5, timeout=20)
        deadline = time.monotonic() + 10
        while node.sim.time < 2.0 and time.monotonic() < deadline:
            commands.put(command_message({"pr2/joints/torso_lift_joint": 0.05}, stamp=0.0))
            time.sleep(0.02)
    finally:
        node.stop()
        runner.join(timeout=10)
        node.close()
        for s in subscribers:
            s.undeclare()
    assert not runner.is_alive()
    q, doc = read_state(got["states"][-1].payload.to_bytes())
    assert "pr2/joints/base/x" in q and len(doc["velocity"]) == len(q)
    assert q["pr2/joints/torso_lift_joint"] > 0.02
    truth, _ = read_state(got["truth"][-1].payload.to_bytes())
    assert truth[DRAWER] == pytest.approx(0.3, abs=1e-3)
    stamp, poses, sigma = read_observation(got["observations"][-1].payload.to_bytes())
    assert stamp > 0 and poses and all(p.startswith("iai_kitchen/links/") for p in poses)
    assert all(0 < s < 0.05 for s in sigma.values())


def test_the_node_says_what_to_upload_when_the_robot_is_missing(served):
    with pytest.raises(SimulationError, match="upload"):
        SimulatorNode(served, "simtest", robot="tiago", timeout=1.0)


def test_kineverse_sim_has_help(capsys):
    from kineverse.cli import main

    with pytest.raises(SystemExit):
        main(["sim", "--help"])
    assert "--random-openings" in capsys.readouterr().out
    assert json.dumps  # the summary is JSON (run end to end by the kitchen test)


@pytest.mark.parametrize("max_lag", [0.1, None])
def test_a_host_stall_slips_the_sim_clock_instead_of_bursting(served, max_lag):
    session = served
    statuses: list[dict] = []
    listener = session.declare_subscriber(
        SimKeys("simtest").status, lambda s: statuses.append(json.loads(s.payload.to_bytes()))
    )
    node = SimulatorNode(session, "simtest", robot="pr2", rate=20.0, max_lag=max_lag)

    def stall(node: SimulatorNode) -> None:  # the host stops this process once for 0.5 s
        if abs(node.sim.time - 0.5) < 1e-6:
            time.sleep(0.5)

    try:
        summary = node.run(1.5, on_tick=stall)
    finally:
        node.close()
        listener.undeclare()
    assert summary["sim_time_s"] == pytest.approx(1.5, abs=0.06)
    if max_lag is None:  # caught up: sim time kept to wall time by a burst
        assert summary["slips"] == 0 and summary["clock_slip_s"] == 0
    else:
        assert summary["slips"] >= 1 and summary["clock_slip_s"] >= 0.45
        assert wait_for(lambda: any(s.get("slips", 0) >= 1 for s in statuses), timeout=5)
        assert any(s["clock_slip_s"] >= 0.45 for s in statuses)


def test_an_unstable_step_is_restored_not_reset(sim):
    sim.set_positions({DRAWER: 0.2})
    sim.step(5)
    t = sim.time
    sim.data.qvel[sim._vadr[DRAWER]] = 1e30  # what a deep kinematic penetration can cause
    with pytest.warns(RuntimeWarning, match="unstable"):
        sim.step(3)
    # MuJoCo would have reset time and every joint to 0
    assert sim.instabilities == 1 and sim.time == pytest.approx(t + 3 * sim.timestep)
    assert sim.positions([DRAWER])[DRAWER] == pytest.approx(0.2, abs=1e-3)
    sim.data.qpos[sim._qadr[DRAWER]] = -15.0  # a blow-up that began before MuJoCo saw it
    sim.data.qvel[sim._vadr[DRAWER]] = 1e30
    sim.step(2)
    assert sim.instabilities == 2 and sim.positions([DRAWER])[DRAWER] == pytest.approx(0.0)


def test_mujoco_imported_first_without_a_display_falls_back_instead_of_aborting(tmp_path):
    """MuJoCo imported before kineverse.sim, no MUJOCO_GL, no display: MuJoCo chose GLFW,
    whose context aborts the process; the renderer falls back to the top view and says why."""
    import os
    import subprocess
    import sys

    code = (
        "import mujoco\n"
        "from kineverse.kinematics import load_urdf\n"
        "from kineverse.model import Model\n"
        "from kineverse.sim import Renderer, Simulation\n"
        "from robots import URDFS\n"
        "m = Model(); load_urdf(m, URDFS['ur5'], prefix='ur5')\n"
        "r = Renderer(Simulation(m, robots=['ur5']), width=40, height=30)\n"
        "print(r.backend, r.render().shape); print(r.reason)\n"
    )
    unset = ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")
    env = {k: v for k, v in os.environ.items() if k not in unset}
    env["PYTHONPATH"] = os.pathsep.join([os.path.dirname(__file__), env.get("PYTHONPATH", "")])
    cmd = [sys.executable, "-c", code]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("model (30, 40, 3)")
    assert "MUJOCO_GL=egl" in done.stdout
