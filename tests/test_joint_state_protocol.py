"""One joint-state builder (the network's): the viewer's slider messages are read by the
frame publisher under the server's strict protocol (``"v": 2``). Real Zenoh sessions on
127.0.0.1, a real viser server. The ROS 2 bridge's forwarding is covered by
tests/test_ros2_bridge.py (ROS joint states move the Kineverse frames)."""

from __future__ import annotations

import warnings

import pytest

import kineverse.math as km
from kineverse.kinematics import load_urdf
from kineverse.model import Append, Model
from kineverse.network import FramePublisher, ModelClient, joint_state_message
from kineverse.network._protocol import PROTOCOL_VERSION, parse
from robots import URDFS
from test_network import net, wait_for  # noqa: F401 - the fixture


def test_a_message_with_a_source_passes_the_strict_parser():
    doc = parse(joint_state_message({"a/joints/j": 0.5}, source="viewer-1"))
    assert doc["v"] == PROTOCOL_VERSION and doc["source"] == "viewer-1"
    assert doc["name"] == ["a/joints/j"] and doc["position"] == [0.5]
    assert "source" not in parse(joint_state_message({"j": 1}))


def test_the_viewers_sliders_move_the_frame_publisher(net):  # noqa: F811
    pytest.importorskip("viser")
    from kineverse.viewer import LiveViewer

    _, ss, cs, _, _ = net
    scratch = Model()
    load_urdf(scratch, URDFS["panda"], prefix="panda")
    ModelClient(cs, "test").submit([Append(t, op) for t, op in scratch.operations])
    publisher = FramePublisher(ss, "test", rate=20.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        viewer = LiveViewer(cs, "test", port=0)
    try:
        joint = km.Position("panda/joints/panda_joint2")
        value = [0.25]

        def moved() -> bool:  # a stream: puts before the subscription reached it are lost
            value[0] += 0.01
            viewer._slider_moved(joint, value[0])  # what a slider does
            return abs(publisher.values.get(joint, 0.0) - value[0]) < 1e-9

        assert wait_for(moved, timeout=30.0)
        assert "malformed" not in publisher._warned  # (v 1 was: 'ignoring a malformed …')
    finally:
        viewer.close()
        publisher.close()
