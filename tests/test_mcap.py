"""MCAP recordings in the ROS 2 encoding, read back with an independent reader (rosbags'
AnyReader and its CDR deserializer) and checked against the project's forward kinematics."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("mcap")
pytest.importorskip("rosbags")

from rosbags.highlevel import AnyReader

import kineverse.math as km
from kineverse.errors import KineverseError
from kineverse.interop.mcap import McapRecorder, frame_names, read_recording
from kineverse.kinematics import ForwardKinematics, Frame, OmniBaseJoint, insert_joint, load_urdf
from kineverse.model import Create, Model, Path, unescape_part
from kineverse.network import matrices_from_poses
from robots import URDFS


def read_independently(path):
    """{topic: [(log time, message)]} and {topic: message type} through rosbags alone."""
    out, types = {}, {}
    with AnyReader([pathlib.Path(path)]) as reader:
        for c in reader.connections:
            types[c.topic] = c.msgtype
        for c, t, raw in reader.messages():
            out.setdefault(c.topic, []).append((t, reader.deserialize(raw, c.msgtype)))
    return out, types


def compose(static_msgs, tf_msg):
    """{frame: T_root_frame} from TFMessages (as a TF buffer would)."""
    rel = {}
    for m in [*static_msgs, tf_msg]:
        for t in m.transforms:
            tr, q = t.transform.translation, t.transform.rotation
            row = np.array([[tr.x, tr.y, tr.z, q.x, q.y, q.z, q.w]])
            rel[t.child_frame_id] = (t.header.frame_id, matrices_from_poses(row)[0])

    def pose(name):
        if name not in rel:
            return np.eye(4)
        parent, T = rel[name]
        return pose(parent) @ T

    return {name: pose(name) for name in rel}


def pr2_on_omni_base():
    model = Model()
    model.append("create world", Create("world", Frame()))
    prefix = load_urdf(model, URDFS["pr2"])
    root = prefix / "links" / model.get(prefix).root
    joint = OmniBaseJoint(str(prefix / "joints" / "base"), Path("world"), root)
    insert_joint(model, prefix / "joints" / "base", joint, after=f"create {root}")
    return model, prefix


def test_a_pr2_recording_read_by_rosbags_matches_the_projects_fk(tmp_path):
    model, prefix = pr2_on_omni_base()
    fk = ForwardKinematics(model, prefix, backend="casadi")
    rng = np.random.default_rng(3)
    qs = rng.uniform(-0.5, 0.5, (20, len(fk.symbols)))
    path = tmp_path / "pr2.mcap"
    with McapRecorder(path) as rec:
        tree = rec.record_model(model, stamp=0.0)
        for k, q in enumerate(qs):
            rec.record(0.1 * k, dict(zip(fk.symbols, q, strict=True)))

    messages, types = read_independently(path)
    assert types == {
        "/robot_description": "std_msgs/msg/String",
        "/tf_static": "tf2_msgs/msg/TFMessage",
        "/tf": "tf2_msgs/msg/TFMessage",
        "/joint_states": "sensor_msgs/msg/JointState",
    }
    assert [len(messages[t]) for t in types] == [1, 1, 20, 20]
    names = frame_names(list(tree.poses.frames))
    static = [m for _, m in messages["/tf_static"]]
    worst = 0.0
    for k, (stamp, tf) in enumerate(messages["/tf"]):
        assert stamp == round(0.1 * k * 1e9)
        poses = compose(static, tf)
        expected = fk.poses(qs[k])
        for link, T in expected.items():
            got = poses[names[prefix / "links" / link]]
            worst = max(worst, float(np.abs(got - T).max()))
        state = messages["/joint_states"][k][1]
        assert set(state.name) == {s.dof for s in fk.symbols}
        by_name = dict(zip(state.name, state.position, strict=True))
        assert all(by_name[s.dof] == q for s, q in zip(fk.symbols, qs[k], strict=True))
    assert worst < 1e-9
    # the base moves on /tf, the world is the TF root
    moving = {t.child_frame_id for t in messages["/tf"][0][1].transforms}
    assert "pr2/base_footprint" in moving and tree.root == "world"
    # the URDF names exactly the TF frames and loads again
    urdf = messages["/robot_description"][0][1].data
    again = Model()
    obj = again.get(load_urdf(again, urdf, prefix="again"))
    assert {unescape_part(key) for key in obj.links} == {"world", *names.values()}


def test_own_reader_sees_model_changes_and_the_latest_transforms(tmp_path):
    model = Model()
    load_urdf(model, URDFS["testbot"], prefix="bot")
    fk = ForwardKinematics(model, "bot", backend="casadi")
    elbow = km.Position("bot/joints/elbow_joint")
    path = tmp_path / "change.mcap"
    with McapRecorder(path) as rec:
        rec.record_model(model, stamp=1.0)
        rec.record(1.0, {elbow: 0.0})
        rec.record(2.0, {elbow: 1.0})
        load_urdf(model, URDFS["panda"], prefix="panda")
        rec.record_model(model, stamp=3.0)
        rec.record(3.0, {elbow: 1.0})
    recording = read_recording(path)
    assert [t for t, _ in recording.descriptions] == [1_000_000_000, 3_000_000_000]
    assert recording.description_at(2_500_000_000) == 0
    assert recording.description_at(3_000_000_000) == 1
    poses = recording.world_poses(2_000_000_000)
    T = fk.poses(fk.vector({elbow: 1.0}))
    for link, expected in T.items():
        assert np.allclose(poses[f"bot/{link}"], expected, atol=1e-12)
    assert "panda/panda_link0" not in poses
    assert "panda/panda_link0" in recording.world_poses(3_000_000_000)
    assert recording.joint_states[1]["bot/joints/elbow_joint"] == 1.0


def test_recorder_and_reader_errors_are_typed(tmp_path):
    with (
        McapRecorder(tmp_path / "a.mcap") as rec,
        pytest.raises(KineverseError, match="record_model"),
    ):
        rec.record(0.0, {})
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(KineverseError, match=r"junk\.mcap"):
        read_recording(tmp_path / "junk.mcap")
    with pytest.raises(KineverseError, match=r"missing\.mcap"):
        read_recording(tmp_path / "missing.mcap")
    with pytest.raises(KineverseError, match="cannot write"):
        McapRecorder(tmp_path / "no" / "such" / "dir.mcap")


def test_kineverse_record_writes_a_live_world_with_its_joint_states(tmp_path):
    from kineverse.model import Append
    from kineverse.network import ModelClient, ModelServer, joint_state_message, open_session
    from test_network import free_endpoint

    endpoint = free_endpoint()
    server_session = open_session(listen=[endpoint])
    client_session = open_session(connect=[endpoint])
    server = ModelServer(server_session, "rec")
    proc = None
    try:
        scratch = Model()
        load_urdf(scratch, URDFS["testbot"], prefix="bot")
        client = ModelClient(client_session, "rec")
        client.submit([Append(t, op) for t, op in scratch.operations])
        client.close()
        out = tmp_path / "run.mcap"
        cmd = [
            sys.executable,
            "-m",
            "kineverse",
            "record",
            "--world",
            "rec",
            "--connect",
            endpoint,
            "--out",
            str(out),
            "--duration",
            "3",
            "--rate",
            "20",
        ]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert "recording world" in proc.stdout.readline()
        publisher = client_session.declare_publisher("kineverse/rec/joint_states")
        elbow = km.Position("bot/joints/elbow_joint")
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            publisher.put(joint_state_message({"bot/joints/elbow_joint": 0.7}))
            time.sleep(0.05)
        stdout, stderr = proc.communicate(timeout=30)
        assert proc.returncode == 0, stderr
        assert json.loads(stdout.strip().splitlines()[-1])["samples"] >= 20
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        server.close()
        client_session.close()
        server_session.close()
    messages, _ = read_independently(out)
    last = messages["/joint_states"][-1][1]
    assert dict(zip(last.name, last.position, strict=True))[elbow.dof] == 0.7
    fk = ForwardKinematics(scratch, "bot", backend="casadi")
    poses = compose([m for _, m in messages["/tf_static"]], messages["/tf"][-1][1])
    for link, T in fk.poses(fk.vector({elbow: 0.7})).items():
        assert np.allclose(poses[f"bot/{link}"], T, atol=1e-9)


def test_the_lockbox_run_replays_its_lid_and_bolts(tmp_path):
    pytest.importorskip("daqp")
    from kineverse.demos import lockbox

    _, _, recorder = lockbox.solve(dt=0.19, iterations=200)
    path = tmp_path / "lockbox.mcap"
    assert lockbox.write_run(path, recorder, 0.19) == len(recorder.data["a"])
    recording = read_recording(path)
    last = recording.times[-1]
    assert last == round(0.19 * (len(recorder.data["a"]) - 1) * 1e9)
    poses = recording.world_poses(last)
    a, f = recorder.data["a"][-1], recorder.data["f"][-1]
    lid = poses["lockbox/bodies/lid"]
    assert a > 1.19 and np.isclose(np.arctan2(lid[2, 1], lid[1, 1]), -a, atol=1e-9)
    bolt_f = poses["lockbox/bodies/bolt_f"][:3, 3]
    bolt_f_start = recording.world_poses(recording.times[0])["lockbox/bodies/bolt_f"][:3, 3]
    assert np.isclose(bolt_f[0] - bolt_f_start[0], 0.15 * f, atol=1e-9)
    assert recording.joint_states[-1]["lockbox/a"] == a


def test_the_tracker_records_ground_truth_beside_its_estimate(tmp_path):
    from kineverse.demos import tracker

    summary = tracker.main(
        samples=3, noise_steps=2, urdf=URDFS["testbot"], out=tmp_path, progress=False,
        record=True, backend="casadi",
    )  # fmt: skip
    recording = read_recording(summary["recording"])
    assert len(recording.times) == 6  # 2 noise levels × 3 samples
    state = recording.joint_states[0]
    truth = {k[len("truth/") :]: v for k, v in state.items() if k.startswith("truth/")}
    estimate = {k[len("estimate/") :]: v for k, v in state.items() if k.startswith("estimate/")}
    assert truth.keys() == estimate.keys() and len(truth) >= 5
    assert max(abs(truth[k] - estimate[k]) for k in truth) < 1e-3  # no noise at level 0
    poses = recording.world_poses(recording.times[0])
    offset = poses["estimate/base_link"][:3, 3] - poses["truth/base_link"][:3, 3]
    assert offset[1] > 1.0 and abs(offset[0]) < 1e-12  # side by side along y
