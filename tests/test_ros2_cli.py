"""``kineverse ros2`` as its own process and bench/ros2_bench.py on small settings, against
the same loopback world and rclpy peer venv as test_ros2_bridge.py."""

from __future__ import annotations

import json
import pathlib
import signal
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

pytest.importorskip("cyclonedds")

import test_ros2_bridge
from kineverse.interop.ros2 import DdsTransport, String, cyclone_config
from test_network import wait_for

BENCH = pathlib.Path(__file__).resolve().parents[1] / "bench"
WORLD = test_ros2_bridge.WORLD
world = test_ros2_bridge.world  # the module fixture: server with the testbot on an omni base
random_domain = test_ros2_bridge.random_domain


def test_the_benchmark_prints_exactly_the_issues_keys():
    """bench/ros2_bench.py on small settings (the figures are not asserted: timing)."""
    out = subprocess.run(
        [sys.executable, str(BENCH / "ros2_bench.py"), "--json", "--pings", "20", "--seconds", "1"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    result = json.loads(out.stdout)
    assert set(result) == {
        "joint_state_roundtrip_us",
        "rclpy_roundtrip_us",
        "tf_rate_hz",
        "tf_rate_requested_hz",
        "frames_per_message",
    }
    assert (
        set(result["joint_state_roundtrip_us"])
        == set(result["rclpy_roundtrip_us"])
        == {"p50", "p99"}
    )
    assert result["tf_rate_hz"] > 0 and result["frames_per_message"] > 40


def test_kineverse_ros2_command_publishes_the_description_and_stops_on_sigterm(world):
    _, endpoint = world
    domain = random_domain()
    transport = DdsTransport(domain, config=cyclone_config(), node_name="test_listener")
    got = []
    transport.reader("/robot_description", String, "latched", got.append)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "kineverse",
            "ros2",
            "--connect",
            endpoint,
            "--world",
            WORLD,
            "--root",
            "testbot",
            "--domain-id",
            str(domain),
            "--localhost",
            "--prefix",
            "tb_",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert wait_for(lambda: got or proc.poll() is not None, 30), "no /robot_description"
        assert got, proc.stderr.read() if proc.poll() is not None else ""
        links = {el.get("name") for el in ET.fromstring(got[-1].data).findall("link")}
        assert "tb_gripper_link" in links
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=15) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        proc.stdout.close()
        proc.stderr.close()
        transport.close()
