"""`kineverse fk`: link selection, xyz + quaternion, several values per --q, limit warnings,
multi-DoF coordinates, no negative zeros."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kineverse import KineverseError, assets
from kineverse.cli import main
from kineverse.kinematics import ForwardKinematics, Frame, OmniBaseJoint, insert_joint, load_urdf
from kineverse.model import Create, Model, Path

BOT = str(assets.urdf("testbot"))


def test_several_values_after_one_flag_one_link_as_xyz_and_quaternion(capsys):
    assert (
        main(
            [
                "fk",
                BOT,
                "--q",
                "elbow_joint=0.5",
                "shoulder_joint=0.1",
                "--link",
                "gripper_link",
                "--format",
                "xyzquat",
                "--json",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)["xyz_quat"]
    assert list(out) == ["gripper_link"] and len(out["gripper_link"]) == 7
    model = Model()
    bot = load_urdf(model, BOT, prefix="robot")
    fk = ForwardKinematics(model, bot, backend="casadi")
    T = fk.poses(fk.vector({"elbow_joint": 0.5, "shoulder_joint": 0.1}))["gripper_link"]
    assert np.allclose(out["gripper_link"][:3], T[:3, 3], atol=1e-12)
    assert np.linalg.norm(out["gripper_link"][3:]) == pytest.approx(1.0)


def test_values_beyond_the_limits_warn_and_no_negative_zero_is_printed(capsys):
    assert main(["fk", BOT, "--q", "elbow_joint=3"]) == 0
    captured = capsys.readouterr()
    assert "kineverse: warning: elbow_joint=3 is beyond its limits [0, 1.57]" in captured.err
    assert "-0.000000" not in captured.out


def test_unknown_links_and_dofs_are_named_with_the_valid_ones(capsys):
    assert main(["fk", BOT, "--link", "nope"]) == 1
    assert "no link 'nope'; links: base_link, rail_link" in capsys.readouterr().err
    assert main(["fk", BOT, "--q", "nope=1"]) == 1
    assert "DoFs: x_rail_joint, y_rail_joint" in capsys.readouterr().err


def test_a_multi_dof_joints_coordinates_are_set_by_joint_slash_coordinate():
    model = Model()
    model.append("create world", Create("world", Frame()))
    bot = load_urdf(model, BOT, prefix="robot")
    base = OmniBaseJoint("robot/joints/base", Path("world"), Path("robot/links/base_link"))
    insert_joint(model, "robot/joints/base", base, after="create robot/links/base_link")
    fk = ForwardKinematics(model, bot, backend="casadi")
    assert {"base/x", "base/y", "base/theta", "x_rail_joint"} <= set(fk.dof_names())
    poses = fk.poses(fk.vector({"base/x": 1.5, "base/theta": np.pi / 2}))
    assert np.allclose(poses["base_link"][:3, 3], [1.5, 0, 0])
    assert np.allclose(poses["base_link"][:2, 0], [0, 1])
    with pytest.raises(KineverseError, match=r"DoFs: .*base/x, base/y, base/theta"):
        fk.vector({"base/z": 1.0})


MISSING_MESH = """<robot name="m">
  <link name="base"><collision><geometry><mesh filename="gone.stl"/></geometry></collision></link>
  <link name="arm"/>
  <joint name="j" type="revolute"><parent link="base"/><child link="arm"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
</robot>"""


def test_inspect_warns_about_a_missing_collision_mesh_fk_needs_no_meshes(tmp_path, capsys):
    urdf = tmp_path / "m.urdf"
    urdf.write_text(MISSING_MESH)
    assert main(["inspect", str(urdf)]) == 0
    err = capsys.readouterr().err
    assert "kineverse: warning:" in err and "gone.stl' not found" in err
    assert main(["inspect", str(urdf), "--no-meshes"]) == 0
    assert "warning" not in capsys.readouterr().err
    assert main(["fk", str(urdf)]) == 0  # poses need no meshes (nor does Pinocchio's FK)
    err = capsys.readouterr().err
    assert "kineverse: warning:" in err and "gone.stl" in err and "--package NAME=DIR" in err
    assert main(["fk", str(urdf), "--no-meshes", "--q", "j=0.5"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_a_file_of_another_kind_says_which_command_reads_it(tmp_path, capsys):
    saved, observations = tmp_path / "saved.json", tmp_path / "obs.jsonl"
    saved.write_text('{"format": "kineverse.model", "version": 1, "operations": []}')
    observations.write_text('{"part": "a", "t": 0, "xyz": [0, 0, 0], "quat": [0, 0, 0, 1]}\n')
    urdf = tmp_path / "m.urdf"
    urdf.write_text(MISSING_MESH)
    for command in ("fk", "inspect"):
        assert main([command, str(saved)]) == 1
        assert f"{saved} is not a URDF" in (err := capsys.readouterr().err)
        assert "'kineverse load'" in err
        assert main([command, str(observations)]) == 1
        assert "'kineverse estimate'" in capsys.readouterr().err
    for file in (urdf, observations):  # load reads the file before it connects
        assert main(["load", str(file), "--timeout", "0.1"]) == 1
        err = capsys.readouterr().err
        assert f"{file} is not a saved model" in err
        assert ("kineverse upload" if file == urdf else "kineverse estimate") in err
