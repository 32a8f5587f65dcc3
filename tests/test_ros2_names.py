"""ROS names of frames and joints, and the /robot_description URDF (no DDS needed)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

pytest.importorskip("cyclonedds")

from kineverse.errors import KineverseError
from kineverse.interop.ros2 import Naming, robot_description
from kineverse.kinematics import Frame, OmniBaseJoint, frames, insert_joint, load_urdf
from kineverse.model import Create, Model, Path
from robots import URDFS


def _world(*prefixes, base=True):
    model = Model()
    model.append("create world", Create("world", Frame()))
    for prefix in prefixes:
        obj = load_urdf(model, URDFS["testbot"], prefix=prefix)
        if base:
            root = obj / "links" / model.get(obj).root
            insert_joint(
                model,
                obj / "joints" / "base",
                OmniBaseJoint(str(obj / "joints" / "base"), Path("world"), root),
                after=f"create {root}",
            )
    return model


def test_a_prefix_goes_in_front_of_every_link_frame_and_joint_name():
    model = _world("r1")
    naming = Naming(model, Path("r1"), frames(model, "r1"), "r1_")
    assert naming.frame_id(Path("r1/links/gripper_link")) == "r1_gripper_link"
    assert naming.frame_id(Path("world")) == "world"  # not a link: its path
    assert {"r1_elbow_joint", "r1_base/x", "r1_base/theta"} <= set(naming.symbols)
    assert naming.symbol("elbow_joint") is naming.symbol("r1_elbow_joint")  # prefix optional
    assert naming.symbol("nonsense") is None

    robot = ET.fromstring(robot_description(model, Path("r1"), naming))
    links = {el.get("name") for el in robot.findall("link")}
    assert "r1_gripper_link" in links and "world" in links
    joints = {el.get("name"): el for el in robot.findall("joint")}
    assert joints["r1_base"].get("type") == "floating"  # the omni base, moved through /tf
    assert joints["r1_base"].find("parent").get("link") == "world"
    for joint in joints.values():
        for end in ("parent", "child"):
            assert joint.find(end).get("link") in links


def test_link_names_used_by_two_objects_are_qualified_with_a_warning():
    model = _world("a", "b")
    with pytest.warns(RuntimeWarning, match="several objects"):
        naming = Naming(model, Path(""), frames(model), "")
    assert naming.frame_id(Path("a/links/base_link")) == "a/base_link"
    assert naming.frame_id(Path("b/links/base_link")) == "b/base_link"
    robot = ET.fromstring(robot_description(model, Path(""), naming))
    roots = {el.get("name") for el in robot.findall("link")} - {
        el.find("child").get("link") for el in robot.findall("joint")
    }
    assert roots == {"world"}  # one tree, as urdfdom and RViz2 need


def test_no_description_without_an_articulated_object():
    model = Model()
    model.append("create world", Create("world", Frame()))
    with pytest.raises(KineverseError, match="no articulated object"):
        robot_description(model, Path(""), Naming(model, Path(""), frames(model), ""))
