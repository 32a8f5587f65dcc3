"""``kineverse sim`` on a robot without a camera link fails at once, naming ``--camera``
and the robot's links (it used to wait for the server for ``--timeout`` s); with no
objects it says so. A real model server on 127.0.0.1, the real UR5 URDF, MuJoCo."""

from __future__ import annotations

import subprocess
import sys

import pytest

pytest.importorskip("mujoco")

from kineverse.kinematics import load_urdf
from kineverse.model import Append, Model
from kineverse.network import ModelClient
from robots import URDFS
from test_network import net  # noqa: F401 - the fixture


def sim(endpoint: str, *extra: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "kineverse", "sim", "--robot", "ur5", "--world", "test"]
    cmd += ["--connect", endpoint, "--timeout", "60", "--duration", "0.2", *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=240)


def test_sim_without_a_camera_link_names_the_option_and_the_links(net):  # noqa: F811
    _, _, cs, endpoint, _ = net
    scratch = Model()
    load_urdf(scratch, URDFS["ur5"], prefix="ur5")
    ModelClient(cs, "test").submit([Append(t, op) for t, op in scratch.operations])
    failed = sim(endpoint)
    assert failed.returncode != 0
    assert "waiting for the server" not in failed.stderr  # a setup error is not retried
    assert "--camera LINK" in failed.stderr and "wrist_3_link" in failed.stderr
    ran = sim(endpoint, "--camera", "tool0")
    assert ran.returncode == 0, ran.stderr
    assert "simulating ur5 with no objects (camera ur5/links/tool0" in ran.stderr
