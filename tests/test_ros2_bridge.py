"""The ROS 2 bridge against a real ROS 2 node (rclpy, Fast DDS, from the unofficial wheels
in a cached venv of their own) and a plain DDS subscriber decoding with rosbags' CDR.
Everything on 127.0.0.1 with multicast off, in a random ROS domain per run."""

from __future__ import annotations

import json
import pathlib
import sys
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest

pytest.importorskip("cyclonedds")
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "bench"))

from cyclonedds.domain import DomainParticipant
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from rosbags.typesys import Stores, get_typestore

from _ros2_peer import RclpyPeer, random_domain, rclpy_python
from kineverse.cli import main
from kineverse.interop.ros2 import (
    JointState,
    Ros2Bridge,
    TFMessage,
    cyclone_config,
    qos,
    type_hash,
)
from kineverse.kinematics import ForwardKinematics, frames
from kineverse.network import (
    FrameListener,
    FramePublisher,
    ModelServer,
    joint_state_message,
    open_session,
)
from robots import URDFS
from test_network import free_endpoint, wait_for

if sys.version_info[:2] != (3, 11):
    pytest.skip(
        "the ROS 2 wheels of the rclpy peer exist for Python 3.11 only", allow_module_level=True
    )

WORLD = "ros2test"


@pytest.fixture(scope="module")
def world():
    endpoint = free_endpoint()
    session = open_session(listen=[endpoint])
    server = ModelServer(session, WORLD)
    try:
        assert (
            main(
                [
                    "upload",
                    str(URDFS["testbot"]),
                    "--connect",
                    endpoint,
                    "--world",
                    WORLD,
                    "--base",
                    "omni",
                ]
            )
            == 0
        )
        yield session, endpoint
    finally:
        server.close()
        session.close()


@pytest.fixture(scope="module")
def domain():
    rclpy_python()  # build (or find) the cached peer venv before anything starts
    return random_domain()


@pytest.fixture(scope="module")
def bridge(world, domain):
    session, _ = world
    b = Ros2Bridge(session, WORLD, domain_id=domain, dds_config=cyclone_config(), rate=20)
    try:
        assert wait_for(lambda: b.published > 3, 10)
        yield b
    finally:
        b.close()


@pytest.fixture
def peer(domain, tmp_path):
    p = RclpyPeer(domain, tmp_path)
    try:
        yield p
    finally:
        p.close()


def _stream(session, values):
    session.put(f"kineverse/{WORLD}/joint_states", joint_state_message(values))


def test_rclpy_receives_joint_states_and_late_joins_robot_description(world, bridge, peer):
    session, _ = world
    _stream(session, {"elbow_joint": 0.5, "wrist_flex_joint": -0.25})
    peer.send(
        op="sub", topic="/robot_description", type="String", durability="transient_local", depth=1
    )
    peer.send(op="sub", topic="/joint_states", type="JointState")
    # the bridge published the description long before this node existed: a late joiner
    urdf = peer.wait_for(lambda e: e.get("topic") == "/robot_description", 20)["data"]["data"]
    robot = ET.fromstring(urdf)
    links = {el.get("name") for el in robot.findall("link")}
    source = ET.parse(URDFS["testbot"]).getroot()
    assert {el.get("name") for el in source.findall("link")} <= links
    assert robot.get("name") == "testbot"

    def states(e):
        d = e.get("data", {})
        return (
            e.get("topic") == "/joint_states"
            and dict(zip(d["name"], d["position"], strict=True)).get("elbow_joint") == 0.5
        )

    state = dict(
        zip(*(peer.wait_for(states, 10)["data"][k] for k in ("name", "position")), strict=True)
    )
    assert state["wrist_flex_joint"] == -0.25 and state["shoulder_joint"] == 0.0
    assert {"base/x", "base/y", "base/theta", "x_rail_joint"} <= set(state)

    peer.send(op="info", topic="/joint_states")
    info = peer.wait_for(lambda e: e.get("event") == "info", 10)
    assert type_hash(JointState) in {p["hash"] for p in info["publishers"]}
    assert ["kineverse_bridge", "/"] in info["nodes"]  # ros2 node list shows the bridge


def test_ros_joint_states_move_the_kineverse_frames_like_fk(world, bridge, peer):
    session, _ = world
    publisher = FramePublisher(session, WORLD)
    listener = FrameListener(session, WORLD)
    try:
        q = {"shoulder_joint": 0.3, "elbow_joint": -0.7, "x_rail_joint": 0.1}
        fk = ForwardKinematics(bridge.mirror.model, "testbot")
        expected = fk.poses(fk.vector({f"testbot/joints/{k}": v for k, v in q.items()}))

        def follows():
            peer.send(
                op="pub",
                topic="/joint_states",
                type="JointState",
                msg={"name": list(q), "position": list(q.values())},
            )
            got = listener.poses.get("testbot/links/gripper_link")
            return got is not None and np.allclose(got, expected["gripper_link"], atol=1e-9)

        assert wait_for(follows, 15)
        for link, pose in expected.items():
            assert np.allclose(listener.poses[f"testbot/links/{link}"], pose, atol=1e-9), link
        assert bridge.received > 0
    finally:
        listener.close()
        publisher.close()


class _Bytes(bytes):
    """Received CDR bytes (Cyclone attaches ``sample_info``)."""


class _Raw:
    """Stands in for a topic's data type: hands out the received CDR bytes undecoded."""

    @staticmethod
    def deserialize(data, **_):
        return _Bytes(data)

    deserialize_key = deserialize


def _raw_reader(participant, topic, profile):
    t = Topic(participant, "rt" + topic, TFMessage)
    reader = DataReader(participant, t, qos=qos(profile))
    t.data_type = _Raw
    return reader


def _matrix(transform):
    p, r = transform.translation, transform.rotation
    x, y, z, w = r.x, r.y, r.z, r.w
    T = np.eye(4)
    T[:3, 3] = p.x, p.y, p.z
    T[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    return T


def _take(reader, timeout):
    deadline, got = time.monotonic() + timeout, []
    while time.monotonic() < deadline and not got:
        got = [s for s in reader.take(N=100) if isinstance(s, bytes)]
        time.sleep(0.02)
    return got


def test_tf_and_tf_static_decoded_by_rosbags_on_a_plain_dds_subscriber(world, bridge, domain):
    session, endpoint = world
    store = get_typestore(Stores.ROS2_KILTED)
    participant = DomainParticipant(domain)
    try:
        values = {"elbow_joint": 0.4, "base/x": 1.5, "base/theta": 0.3}
        _stream(session, values)
        tf = _raw_reader(participant, "/tf", "tf")
        static = _raw_reader(participant, "/tf_static", "latched")  # a late joiner
        model = bridge.mirror.model
        fk = ForwardKinematics(model, "testbot")
        poses = {}

        def transforms(raw_messages):
            assert raw_messages[0][:2] == b"\x00\x01"  # CDR, little endian
            seen = {}
            for raw in raw_messages:
                for t in store.deserialize_cdr(raw, "tf2_msgs/msg/TFMessage").transforms:
                    assert (
                        abs(t.header.stamp.sec + t.header.stamp.nanosec * 1e-9 - time.time()) < 60
                    )
                    seen[t.child_frame_id] = (t.header.frame_id, _matrix(t.transform))
            return seen

        def latest_tf():
            return transforms(_take(tf, 5)[-1:])

        assert wait_for(lambda: abs(latest_tf()["base_link"][1][0, 3] - 1.5) < 1e-12, 5)
        poses.update(fk.poses(fk.vector(dict(bridge.values))), world=np.eye(4))
        moving = latest_tf()
        assert {"base_link", "forearm_link", "rail_link", "right_finger_link"} <= set(moving)
        for child, (parent, T) in moving.items():
            assert np.allclose(poses[parent] @ T, poses[child], atol=1e-9), child
        first = _take(static, 5)
        assert len(first) == 1  # keep last 1: the one latest message
        assert not set(transforms(first)) & set(moving)

        # a model change republishes /tf_static; a new late joiner gets only the latest
        assert (
            main(
                [
                    "upload",
                    str(URDFS["microwave"]),
                    "--connect",
                    endpoint,
                    "--world",
                    WORLD,
                    "--base",
                    "fixed",
                    "--prefix",
                    "microwave",
                ]
            )
            == 0
        )
        assert wait_for(lambda: bridge.mirror.model.has("microwave"), 60)
        got = []

        def republished():  # a new late joiner each time, until the bridge republished
            got[:] = _take(_raw_reader(participant, "/tf_static", "latched"), 5)
            return bool(got) and "body" in transforms(got)

        assert wait_for(republished, 60)
        assert len(got) == 1
        fixed = transforms(got)
        by_id = {bridge._naming.frame_id(p): f for p, f in frames(bridge.mirror.model).items()}
        assert "body" in fixed  # the microwave on its fixed base
        for child, (parent, T) in fixed.items():
            assert by_id[child].parent is not None
            assert bridge._naming.frame_id(by_id[child].parent) == parent
            assert np.allclose(np.asarray(by_id[child].T_parent_frame, float), T, atol=1e-9)
        every = {c for c, f in by_id.items() if f.parent is not None}
        assert set(fixed) | set(latest_tf()) == every
    finally:
        participant.__del__()


def test_type_hashes_equal_the_ones_ros2_generated(domain):
    share = rclpy_python().parents[1] / "share"
    from kineverse.interop.ros2 import MESSAGES

    checked = 0
    for ros_type, cls in MESSAGES.items():
        pkg, _, name = ros_type.split("/")
        path = share / pkg / "msg" / f"{name}.json"
        if path.exists():  # no tf2_msgs wheel: TFMessage is computed the same way
            reference = json.loads(path.read_text())["type_hashes"][0]["hash_string"]
            assert type_hash(cls) == reference, ros_type
            checked += 1
    assert checked >= 8


def test_the_dds_structs_are_the_types_recordings_write():
    """The messages are written down twice for a reason (the DDS structs need Cyclone's
    annotations, recordings must not need Cyclone): every DDS struct has the type hash
    of the definition the MCAP writer stores, and of ROS 2's own (above)."""
    from kineverse.interop.mcap._messages import typestore
    from kineverse.interop.ros2 import MESSAGES

    assert {"tf2_msgs/msg/TFMessage", "sensor_msgs/msg/JointState"} <= set(MESSAGES)
    for ros_type, cls in MESSAGES.items():
        assert type_hash(cls) == typestore().hash_rihs01(ros_type), ros_type
