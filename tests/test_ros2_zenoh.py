"""``--rmw zenoh``: rmw_zenoh's wire format, checked at the format level (key expressions,
attachments against zenoh-ext's own serializer, liveliness tokens, type hashes, transient
local through zenoh-ext's advanced publisher/subscriber) on real Zenoh sessions on
loopback. Not tested against a real rmw_zenoh node (none is installable here)."""

from __future__ import annotations

import time

import pytest

pytest.importorskip("cyclonedds")

from rosbags.typesys import Stores, get_typestore
from zenoh.ext import HistoryConfig, Int64, declare_advanced_subscriber, z_serialize

from kineverse.cli import main
from kineverse.errors import KineverseError
from kineverse.interop.ros2 import (
    JointState,
    Ros2Bridge,
    String,
    TFMessage,
    attachment,
    liveliness_token,
    parse_attachment,
    qos_keyexpr,
    ros_zenoh_session,
    topic_keyexpr,
    type_hash,
)
from kineverse.network import ModelServer, open_session
from robots import URDFS
from test_network import free_endpoint, wait_for

TF_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"


def test_topic_key_expressions_name_domain_topic_dds_type_and_type_hash():
    assert topic_keyexpr(3, "/tf", TFMessage) == f"3/tf/tf2_msgs::msg::dds_::TFMessage_/{TF_HASH}"
    assert topic_keyexpr(0, "/robot/joint_states", JointState) == (
        "0/robot/joint_states/sensor_msgs::msg::dds_::JointState_/"
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
    )
    with pytest.raises(KineverseError):
        topic_keyexpr(0, "tf", TFMessage)


def test_qos_parts_leave_ros2_defaults_empty():
    assert qos_keyexpr("default") == "::,:,:,:,,"  # reliable, volatile, keep last 10
    assert qos_keyexpr("tf") == "::,100:,:,:,,"
    assert qos_keyexpr("latched") == ":1:,1:,:,:,,"  # transient local, depth 1
    assert qos_keyexpr("states_in") == "2::,:,:,:,,"  # best effort


def test_liveliness_tokens_mangle_names_and_carry_type_and_qos():
    node = liveliness_token(7, "abc123", 0, 0, "NN", "kineverse_bridge")
    assert node == "@ros2_lv/7/abc123/0/0/NN/%/%/kineverse_bridge"
    pub = liveliness_token(
        7,
        "abc123",
        0,
        4,
        "MP",
        "kineverse_bridge",
        topic="/tf_static",
        message=TFMessage,
        profile="latched",
    )
    assert pub.split("/") == [
        "@ros2_lv",
        "7",
        "abc123",
        "0",
        "4",
        "MP",
        "%",
        "%",
        "kineverse_bridge",
        "%tf_static",
        "tf2_msgs::msg::dds_::TFMessage_",
        TF_HASH,
        ":1:,1:,:,:,,",
    ]
    with pytest.raises(KineverseError):
        liveliness_token(0, "z", 0, 1, "MP", "n")  # no topic
    with pytest.raises(KineverseError):
        liveliness_token(0, "z", 0, 1, "XX", "n")


def test_attachment_is_zenoh_ext_serialization_of_sequence_stamp_and_gid():
    gid = bytes(range(16))
    data = attachment(42, 1_700_000_000_123_456_789, gid)
    assert data == z_serialize((Int64(42), Int64(1_700_000_000_123_456_789), gid)).to_bytes()
    assert parse_attachment(data) == (42, 1_700_000_000_123_456_789, gid)
    with pytest.raises(KineverseError):
        attachment(1, 2, b"short")
    with pytest.raises(KineverseError):
        parse_attachment(data[:-1])


@pytest.fixture
def zenoh_world():
    endpoint = free_endpoint()
    session = open_session(listen=[endpoint])
    server = ModelServer(session, "zw")
    ros_endpoint = free_endpoint()
    ros = ros_zenoh_session(listen=[ros_endpoint])
    peer = ros_zenoh_session(connect=[ros_endpoint])  # the "ROS node" of the test
    try:
        assert (
            main(
                [
                    "upload",
                    str(URDFS["microwave"]),
                    "--connect",
                    endpoint,
                    "--world",
                    "zw",
                    "--base",
                    "fixed",
                ]
            )
            == 0
        )
        yield session, ros, peer
    finally:
        peer.close()
        ros.close()
        server.close()
        session.close()


def test_the_bridge_speaks_rmw_zenoh_on_a_zenoh_session(zenoh_world):
    session, ros, peer = zenoh_world
    store = get_typestore(Stores.ROS2_KILTED)
    tokens, samples = set(), []
    liveliness = peer.liveliness().declare_subscriber(
        "@ros2_lv/5/**", lambda s: tokens.add(str(s.key_expr)), history=True
    )
    tf = peer.declare_subscriber(topic_keyexpr(5, "/tf", TFMessage), samples.append)
    # the bridge's first /tf sample must reach the subscriber: wait until the bridge's
    # session knows it (on a loaded machine that takes a while after connecting)
    probe = ros.declare_publisher(topic_keyexpr(5, "/tf", TFMessage))
    assert wait_for(lambda: probe.matching_status.matching, 30)
    probe.undeclare()
    bridge = Ros2Bridge(session, "zw", rmw="zenoh", ros_session=ros, domain_id=5, rate=20)
    try:
        assert wait_for(lambda: len(samples) > 3, 60)
        zid = str(ros.info.zid())

        def kinds():
            return {(t.split("/")[5], t.split("/")[9]) for t in tokens if t.count("/") > 9}

        expected = {
            ("MP", "%tf"),
            ("MP", "%tf_static"),
            ("MP", "%robot_description"),
            ("MP", "%joint_states"),
            ("MS", "%joint_states"),
        }
        node = f"@ros2_lv/5/{zid}/0/0/NN/%/%/kineverse_bridge"
        assert wait_for(lambda: node in tokens and kinds() >= expected, 30), tokens  # async
        assert kinds() == expected
        for t in tokens:
            if t.count("/") > 9:
                assert t.split("/")[11].startswith("RIHS01_")

        sequence = [parse_attachment(s.attachment.to_bytes()) for s in samples]
        assert [s for s, _, _ in sequence] == list(range(1, len(sequence) + 1))
        assert all(abs(stamp * 1e-9 - time.time()) < 60 for _, stamp, _ in sequence)
        assert len({gid for _, _, gid in sequence}) == 1
        msg = store.deserialize_cdr(samples[-1].payload.to_bytes(), "tf2_msgs/msg/TFMessage")
        assert {t.child_frame_id for t in msg.transforms} == {"door", "button"}

        # a late joiner gets /tf_static and /robot_description from the publishers' caches
        late = []
        for topic, message in (("/tf_static", TFMessage), ("/robot_description", String)):
            late.append(
                declare_advanced_subscriber(
                    peer,
                    topic_keyexpr(5, topic, message),
                    history=HistoryConfig(detect_late_publishers=True, max_samples=1),
                )
            )
        static = late[0].recv()
        children = store.deserialize_cdr(static.payload.to_bytes(), "tf2_msgs/msg/TFMessage")
        assert {t.child_frame_id for t in children.transforms} == {"body"}
        assert "<robot" in String.deserialize(late[1].recv().payload.to_bytes()).data
        for sub in late:
            sub.undeclare()

        # an rmw_zenoh publisher's /joint_states reach the Kineverse stream
        forwarded = []
        stream = session.declare_subscriber("kineverse/zw/joint_states", forwarded.append)
        joint = next(n for n in bridge._naming.symbols)
        payload = JointState(name=[joint], position=[0.75]).serialize()
        key = topic_keyexpr(5, "/joint_states", JointState)

        def sent():
            peer.put(key, payload, attachment=attachment(1, time.time_ns(), b"\x01" * 16))
            return bridge.values

        assert wait_for(sent, 30)
        assert list(bridge.values.values()) == [0.75]
        assert wait_for(lambda: forwarded, 30)
        stream.undeclare()
        assert type_hash(JointState) in key
    finally:
        bridge.close()
        tf.undeclare()
        liveliness.undeclare()
