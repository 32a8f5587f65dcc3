"""URDF import, tags, errors, export round trip, and inserting a base joint after loading."""

import warnings

import numpy as np
import pytest

import kineverse.math as km
from helpers import evaluate
from kineverse.errors import HistoryError, UrdfError
from kineverse.kinematics import (
    DiffDriveJoint,
    ForwardKinematics,
    Frame,
    Mesh,
    PackageResolver,
    ScrewJoint,
    insert_joint,
    load_urdf,
    to_urdf,
)
from kineverse.model import Create, Model, Path
from robots import DATA, URDFS


def load(source, prefix="robot", **kwargs):
    m = Model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        path = load_urdf(m, source, prefix=prefix, **kwargs)
    return m, path


def test_operations_carry_the_design_tags():
    m, _ = load(URDFS["microwave"], prefix="microwave")
    assert m.tags[0] == "create microwave"
    assert "create microwave/links/door" in m.tags
    assert "create microwave/joints/door_joint" in m.tags
    parent = m.get("microwave/joints/door_joint").parent
    assert f"connect {parent} microwave/links/door" in m.tags


def test_testbot_left_finger_mirrors_right_and_both_keep_their_limits():
    m, _path = load(URDFS["testbot"], prefix="testbot")
    right, left = (m.get(f"testbot/joints/{n}_finger_joint") for n in ("right", "left"))
    q = right.symbol()
    assert left.mimic is not None and left.mimic.multiplier == -1.0
    assert left.dofs() == ()
    pose_r, pose_l = (m.get(f"testbot/links/{n}_finger_link/pose") for n in ("right", "left"))
    for v in (0.0, 0.02, 0.05):
        others = {s: 0.0 for s in km.free_symbols(pose_r) if s is not q}
        pr, pl = evaluate(pose_r, {**others, q: v}), evaluate(pose_l, {**others, q: v})
        np.testing.assert_allclose(pl[:3, 3] - pr[:3, 3], -2 * v * pr[:3, 1], atol=1e-12)
    assert m.bounds(q) == (0.0, 0.05)  # the right finger's own limits only
    assert (left.limits.lower, left.limits.upper) == (-0.05, 0.0)  # kept, as data
    assert left.constraints == {}


def test_fetch_on_a_differential_drive_inserted_after_loading():
    m, path = load(URDFS["fetch"], prefix="fetch")
    m.insert_before("create fetch", "create world", Create("world", Frame()))
    base = DiffDriveJoint(
        "fetch/joints/base",
        "world",
        "fetch/links/base_link",
        wheel_radius=0.06,
        wheel_separation=0.3748,
    )
    insert_joint(m, "fetch/joints/base", base, after="create fetch/links/base_link")
    assert "connect world fetch/links/base_link" in m.tags
    assert m.stats.rerun > 25  # every connect downstream of the base re-ran
    gripper = km.position_of(m.get("fetch/links/gripper_link/pose"))
    wl, wr = base.wheels
    values = {s: 0.3 for s in km.free_symbols(gripper)}
    for axis in (0, 1):  # thesis eq. 4.9: the wheels move the gripper in x and y ...
        g = km.gradient(gripper[axis])
        assert abs(evaluate(g[wl], values)[0, 0]) > 1e-3
        assert abs(evaluate(g[wr], values)[0, 0]) > 1e-3
    gz = km.gradient(gripper[2])  # ... but never in z
    assert wl not in gz and wr not in gz
    fk = ForwardKinematics(m, path, backend="casadi")
    assert set(base.dofs()) <= set(fk.symbols)


@pytest.mark.parametrize("name", ["pr2", "fetch", "kitchen", "testbot"])
def test_import_export_import_gives_identical_forward_kinematics(name, tmp_path):
    m1, p1 = load(URDFS[name], prefix=name)
    text = to_urdf(m1, p1)  # mesh URIs stay as written: resolve them from the same place
    m2, p2 = load(text, prefix=name, base_dir=URDFS[name].parent)
    assert m2.get(p2).links.keys() == m1.get(p1).links.keys()
    fk1 = ForwardKinematics(m1, p1, backend="casadi")
    fk2 = ForwardKinematics(m2, p2, backend="casadi")
    assert fk1.symbols == fk2.symbols
    qs = np.random.default_rng(3).uniform(-1, 1, (20, len(fk1.symbols)))
    np.testing.assert_allclose(fk1.batch(qs), fk2.batch(qs), atol=1e-12)
    assert m2.constraints.keys() == m1.constraints.keys()


def test_export_names_the_joint_urdf_cannot_express():
    m, path = load(URDFS["microwave"], prefix="mw")
    joint = m.get("mw/joints/door_joint")
    m.replace(
        "create mw/joints/door_joint",
        Create(
            "mw/joints/door_joint",
            ScrewJoint(joint.name, joint.parent, joint.child, joint.origin, pitch=0.01),
        ),
    )
    with pytest.raises(UrdfError, match="joint 'door_joint': a ScrewJoint cannot be expressed"):
        to_urdf(m, path)


def test_xacro_files_load():
    m, path = load(DATA / "iai_kitchen/urdf_obj/iai_kitchen_python.urdf.xacro", prefix="k")
    assert len(m.get(path).links) > 100


def test_package_uris_resolve_through_maps_ros_package_path_and_ancestors(tmp_path, monkeypatch):
    urdf = URDFS["fetch"]
    r = PackageResolver(base_dir=urdf.parent)
    assert r.resolve("package://fetch_description/meshes/l_wheel_link.STL").is_file()
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(DATA))
    assert PackageResolver().resolve("package://iai_kitchen/package.xml").is_file()
    explicit = PackageResolver({"fetch_description": tmp_path})
    assert explicit.resolve("package://fetch_description/x.stl") == tmp_path / "x.stl"
    assert PackageResolver().resolve("package://unknown_pkg/x.stl") is None
    m, _path = load(urdf, prefix="fetch")
    mesh = m.get("fetch/links/l_wheel_link").collisions[0].geometry
    assert isinstance(mesh, Mesh) and mesh.uri.startswith("package://")


ROBOT = """<robot name="r">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j2" type="fixed"><parent link="b"/><child link="c"/></joint>
</robot>"""

MALFORMED = [
    (
        ROBOT.replace('<parent link="a"/>', '<parent link="ghost"/>'),
        "joint 'j1': unknown parent link 'ghost'",
    ),
    (
        ROBOT.replace('<link name="c"/>', '<link name="c"/><link name="c"/>'),
        "link 'c': duplicate link name",
    ),
    (ROBOT.replace('name="j2"', 'name="j1"'), "joint 'j1': duplicate joint name"),
    (ROBOT.replace('lower="-1"', 'lower="-one"'), r"joint 'j1' <limit> lower: '-one'"),
    (ROBOT.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0"/>'), "joint 'j1' <axis xyz>"),
    (ROBOT.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>'), "must not be zero"),
    (ROBOT.replace('type="fixed"', 'type="hinge"'), "joint 'j2': unknown type 'hinge'"),
    (
        ROBOT.replace('<parent link="b"/><child link="c"/>', '<parent link="b"/><child link="a"/>'),
        "joints 'j1', 'j2' form a loop",
    ),
    (ROBOT.replace('<child link="c"/>', '<child link="b"/>'), "already has the parent joint"),
    (ROBOT.replace('<link name="c"/>', '<link name="c"/><link name="d"/>'), "one root link"),
    (
        ROBOT.replace(
            '<link name="a"/>',
            '<link name="a"><collision><geometry><mesh '
            'filename="package://nowhere/x.stl"/></geometry></collision></link>',
        ),
        "link 'a' <collision> 0: mesh file 'package://nowhere/x.stl' not found",
    ),
    (
        ROBOT.replace(
            '<link name="a"/>',
            '<link name="a"><visual><geometry><box size="1 -1 1"/></geometry></visual></link>',
        ),
        "link 'a' <visual> 0: box: y must be",
    ),
    (
        ROBOT.replace(
            '<link name="a"/>',
            '<link name="a"><visual><geometry><cone/></geometry></visual></link>',
        ),
        "unknown geometry <cone>",
    ),
    (ROBOT.replace("</robot>", ""), "not well-formed XML"),
    ("<sdf/>", "expected <robot>"),
]


@pytest.mark.parametrize("text,match", MALFORMED)
def test_malformed_urdf_gives_a_typed_error_naming_the_element(text, match):
    m = Model()
    m.append("keep", Create("keep", 1))
    before = (m.operations, m.data)
    with pytest.raises(UrdfError, match=match):
        load_urdf(m, text)
    assert (m.operations, m.data) == before  # nothing half-loaded


def test_missing_visual_meshes_warn_unless_strict():
    text = ROBOT.replace(
        '<link name="a"/>',
        '<link name="a"><visual><geometry><mesh '
        'filename="missing.dae"/></geometry></visual></link>',
    )
    with pytest.warns(RuntimeWarning, match=r"missing\.dae"):
        load_urdf(Model(), text)
    with pytest.raises(UrdfError, match=r"missing\.dae"):
        load_urdf(Model(), text, strict_meshes=True)


def test_visuals_can_be_copied_into_missing_collisions():
    m, _ = load(URDFS["kitchen"], prefix="k", copy_visuals_to_collisions=True)
    body = m.get("k/links/sink_area_left_upper_drawer_handle")
    assert body.collisions and body.collisions == body.visuals
    m2, _ = load(URDFS["kitchen"], prefix="k")
    assert m2.get("k/links/sink_area_left_upper_drawer_handle").collisions == ()


def test_loading_twice_under_one_prefix_is_rejected_atomically():
    m, _ = load(ROBOT, prefix="r")
    before = m.operations
    with pytest.raises(HistoryError, match="duplicate tag 'create r'"):
        load_urdf(m, ROBOT, prefix="r")
    assert m.operations == before


def test_names_that_are_no_path_parts_are_escaped_and_restored():
    text = ROBOT.replace('name="c"', 'name="cam/optical"').replace('link="c"', 'link="cam/optical"')
    m, path = load(text, prefix="r")
    assert "cam%2Foptical" in m.get(path).links
    assert 'name="cam/optical"' in to_urdf(m, path)
    assert Path("r/links/cam%2Foptical") in m.paths("r/links", depth=1)


@pytest.mark.parametrize("name", ["testbot", "fetch"])
def test_a_loaded_robot_saves_and_loads_to_identical_kinematics(name):
    import json

    m1, path = load(URDFS[name], prefix=name)
    m2 = Model.load(json.loads(json.dumps(m1.save())))
    assert m2.tags == m1.tags and m2.constraints.keys() == m1.constraints.keys()
    fk1 = ForwardKinematics(m1, path, backend="casadi")
    fk2 = ForwardKinematics(m2, path, backend="casadi")
    qs = np.random.default_rng(5).uniform(-1, 1, (10, len(fk1.symbols)))
    np.testing.assert_allclose(fk1.batch(qs), fk2.batch(qs), atol=1e-12)
    snapshot = Model.read_snapshot(json.loads(json.dumps(m1.snapshot(path))))
    assert snapshot.links.keys() == m1.get(path).links.keys()
