"""Xacro arguments (``<xacro:arg>``): ``load_urdf(..., xacro_args=)`` and
``--xacro-arg NAME:=VALUE`` on the commands that read URDF. A real xacro file compiled by
xacrodoc; a bad form or arguments for a plain URDF are clear errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytest.importorskip("xacrodoc")

from kineverse.errors import UrdfError
from kineverse.kinematics import load_urdf
from kineverse.model import Model
from robots import URDFS

XACRO = """<?xml version="1.0"?>
<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="arm">
  <xacro:arg name="ur_type" default="ur5"/>
  <xacro:arg name="reach" default="0.5"/>
  <xacro:property name="reach" value="$(arg reach)"/>
  <link name="$(arg ur_type)_base"/>
  <link name="tool"/>
  <joint name="lift" type="prismatic">
    <parent link="$(arg ur_type)_base"/><child link="tool"/>
    <origin xyz="0 0 ${reach}"/>
    <axis xyz="0 0 1"/><limit lower="0" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>
"""


@pytest.fixture
def xacro_file(tmp_path):
    path = tmp_path / "arm.urdf.xacro"
    path.write_text(XACRO)
    return path


def test_load_urdf_passes_xacro_arguments(xacro_file):
    default, given = Model(), Model()
    assert load_urdf(default, xacro_file).name == "arm"
    assert default.get("arm").root == "ur5_base"
    load_urdf(given, xacro_file, xacro_args={"ur_type": "ur5e", "reach": "0.25"})
    assert given.get("arm").root == "ur5e_base"
    assert given.has("arm/links/ur5e_base") and not given.has("arm/links/ur5_base")
    with pytest.raises(UrdfError, match="not a xacro file"):
        load_urdf(Model(), URDFS["ur5"], xacro_args={"ur_type": "ur5e"})


def kineverse(*args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "kineverse", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def test_the_commands_take_xacro_arg(xacro_file):
    done = kineverse("inspect", str(xacro_file), "--json", "--xacro-arg", "ur_type:=ur5e")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["root"] == "ur5e_base"
    fk = kineverse("fk", str(xacro_file), "--json", "--xacro-arg", "reach:=0.25")
    assert fk.returncode == 0, fk.stderr
    assert "0.25" in fk.stdout
    bad = kineverse("inspect", str(xacro_file), "--xacro-arg", "ur_type=ur5e")
    assert bad.returncode != 0 and "NAME:=VALUE" in bad.stderr
    for command in ("upload", "view"):
        assert "--xacro-arg" in kineverse(command, "--help").stdout
