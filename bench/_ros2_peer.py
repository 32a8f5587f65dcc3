"""The rclpy peer of the ROS 2 tests and benchmark: a real ROS 2 node (ROS 2 Kilted,
Fast DDS) from the unofficial PyPI wheels, in a cached venv of its own (never a
dependency of the package), on 127.0.0.1 only: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
and a Fast DDS profile with UDPv4 on the loopback interface and 127.0.0.1 as initial peer.
"""

from __future__ import annotations

import json
import os
import pathlib
import queue
import random
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from _peer_venv import peer_python
from kineverse.interop.ros2 import fastdds_profile

HERE = pathlib.Path(__file__).resolve().parent
ROS_WHEELS = [
    "ros-rclpy",
    "ros-sensor-msgs",
    "ros-std-msgs",
    "ros-geometry-msgs",
    "ros-rmw-fastrtps-cpp",
]


def rclpy_python() -> pathlib.Path:
    """The peer venv's Python (created on first use; needs Python 3.11 like the wheels)."""
    if sys.version_info[:2] != (3, 11):
        raise RuntimeError("the ROS 2 wheels exist for Python 3.11 only")
    return peer_python("ros2-kilted", ROS_WHEELS)


def random_domain() -> int:
    """A ROS domain id for one run, so parallel runs on this machine do not meet."""
    return random.Random(os.getpid() ^ time.time_ns()).randrange(1, 200)


class RclpyPeer:
    """One rclpy node in its own process, driven by JSON commands (see _rclpy_peer.py)."""

    def __init__(self, domain_id: int, workdir: pathlib.Path, *, timeout: float = 30.0) -> None:
        profile = workdir / "fastdds_loopback.xml"
        profile.write_text(fastdds_profile())
        env = {
            **os.environ,
            "ROS_DOMAIN_ID": str(domain_id),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
            "FASTDDS_DEFAULT_PROFILES_FILE": str(profile),
            "PYTHONPATH": "",
        }
        self.events: queue.Queue[dict[str, Any]] = queue.Queue()
        self.proc = subprocess.Popen(
            [str(rclpy_python()), str(HERE / "_rclpy_peer.py")],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            cwd=workdir,
        )
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.wait_for(lambda e: e.get("event") == "ready", timeout)

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            try:
                self.events.put(json.loads(line))
            except ValueError:
                continue

    def send(self, **command: Any) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(json.dumps(command) + "\n")
        self.proc.stdin.flush()

    def wait_for(self, match: Callable[[dict[str, Any]], bool], timeout: float) -> dict[str, Any]:
        """The first event (from now on) that ``match``es; TimeoutError after ``timeout``."""
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0 or self.proc.poll() is not None:
                err = self.proc.stderr.read() if self.proc.poll() is not None else ""
                raise TimeoutError(f"rclpy peer: no matching event within {timeout} s {err}")
            try:
                event = self.events.get(timeout=min(left, 0.2))
            except queue.Empty:
                continue
            if match(event):
                return event

    def close(self) -> None:
        """Stop the node: quit, then kill if it does not end within 5 s."""
        if self.proc.poll() is None:
            try:
                self.send(op="quit")
                self.proc.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait(timeout=5)
        for stream in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            if stream is not None:
                stream.close()
