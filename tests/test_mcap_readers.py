"""Recordings read by what users open them with, none of it the writer's library:
Foxglove's own TypeScript libraries (@mcap/core's reader, @foxglove/rosmsg's ros2msg
parser, @foxglove/rosmsg2-serialization's CDR reader; run with Node.js) and mcap's ROS 2
decoder (mcap-ros2-support), each checked against the project's FK; and the layout
rosbag2's MCAP storage plugin reads (profile, encodings, schema names, QoS). PyPI has no
rosbag2 wheels (only rclpy and message packages), so ``ros2 bag play`` itself is not run.
"""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("mcap")
pytest.importorskip("rosbags")

from kineverse.interop.mcap import McapRecorder, frame_names
from kineverse.kinematics import ForwardKinematics
from test_mcap import compose, pr2_on_omni_base

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "bench"))
from _peer_npm import have_node, peer_folder

FOXGLOVE = [
    "@mcap/core@2.2.2",
    "@mcap/support@1.1.0",
    "@foxglove/rosmsg@5.0.5",
    "@foxglove/rosmsg2-serialization@3.1.0",
]
TYPES = {
    "/robot_description": "std_msgs/msg/String",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/joint_states": "sensor_msgs/msg/JointState",
}


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A PR2 on an omni base, 12 random configurations, and what FK says about them."""
    model, prefix = pr2_on_omni_base()
    fk = ForwardKinematics(model, prefix, backend="casadi")
    qs = np.random.default_rng(5).uniform(-0.5, 0.5, (12, len(fk.symbols)))
    path = tmp_path_factory.mktemp("readers") / "pr2.mcap"
    with McapRecorder(path) as rec:
        tree = rec.record_model(model, stamp=0.0)
        for k, q in enumerate(qs):
            rec.record(0.1 * k, dict(zip(fk.symbols, q, strict=True)))
    names = frame_names(list(tree.poses.frames))
    return SimpleNamespace(path=path, fk=fk, qs=qs, prefix=prefix, names=names)


def check_against_fk(recording, messages):
    """``messages``: {topic: [(log time ns, message with attributes)]}."""
    assert [len(messages[t]) for t in TYPES] == [1, 1, len(recording.qs), len(recording.qs)]
    static = [m for _, m in messages["/tf_static"]]
    worst = 0.0
    for k, (stamp, tf) in enumerate(messages["/tf"]):
        assert stamp == round(0.1 * k * 1e9)
        poses = compose(static, tf)
        for link, T in recording.fk.poses(recording.qs[k]).items():
            got = poses[recording.names[recording.prefix / "links" / link]]
            worst = max(worst, float(np.abs(got - T).max()))
        state = messages["/joint_states"][k][1]
        by_name = dict(zip(state.name, state.position, strict=True))
        assert [by_name[s.dof] for s in recording.fk.symbols] == list(recording.qs[k])
    assert worst < 1e-9
    assert "<robot" in messages["/robot_description"][0][1].data


def attributes(value):
    if isinstance(value, dict):
        return SimpleNamespace(**{k: attributes(v) for k, v in value.items()})
    if isinstance(value, list):
        return [attributes(v) for v in value]
    return value


def test_foxglove_s_own_libraries_read_every_message_and_the_poses_match_fk(recording):
    if not have_node():
        pytest.skip("Node.js and npm are not installed")
    folder = peer_folder("foxglove-mcap", FOXGLOVE)
    script = folder / "foxglove_reader.mjs"
    script.write_bytes((pathlib.Path(__file__).parent / "foxglove_reader.mjs").read_bytes())
    done = subprocess.run(
        ["node", str(script), str(recording.path)], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    lines = [json.loads(line) for line in done.stdout.splitlines()]
    channels = {x["channel"]: x for x in lines if "channel" in x}
    assert {t: c["schema"] for t, c in channels.items()} == TYPES
    assert all(c["profile"] == "ros2" for c in channels.values())
    messages: dict = {}
    for x in lines:
        if "topic" in x:
            messages.setdefault(x["topic"], []).append(
                (int(x["log_time"]), attributes(x["message"]))
            )
    check_against_fk(recording, messages)


def test_mcaps_ros2_decoder_reads_the_layout_rosbag2_expects(recording):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(recording.path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            assert (schema.encoding, channel.message_encoding) == ("ros2msg", "cdr")
            assert schema.name == TYPES[channel.topic]
            text = channel.metadata["offered_qos_profiles"]  # a YAML list of one profile
            assert text.startswith("- history:") and text.count("\n- ") == 0
            qos = dict(line.strip(" -").split(": ", 1) for line in text.splitlines())
            qos = {k: int(v) for k, v in qos.items() if v.isdigit()}
            latched = channel.topic in ("/robot_description", "/tf_static")
            assert (qos["reliability"], qos["durability"]) == (1, 1 if latched else 2)
        messages: dict = {}
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            messages.setdefault(channel.topic, []).append((message.log_time, decoded))
    check_against_fk(recording, messages)
