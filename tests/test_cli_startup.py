"""Network commands fail fast and clearly when there is no server or the port is taken,
and `publish-frames --wait` waits for a server instead."""

from __future__ import annotations

import subprocess
import sys

from test_network import free_endpoint
from test_network_processes import serve, stop


def kv(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "kineverse", *args], capture_output=True, text=True, timeout=timeout
    )


def test_commands_without_a_server_fail_at_once_naming_the_endpoint():
    endpoint = free_endpoint()
    for command in (["list"], ["publish-frames"], ["show", "a"]):
        # a 600 s timeout that is not sat out (kv gives up after 120 s)
        result = kv(*command, "--connect", endpoint, "--timeout", "600", timeout=120)
        assert result.returncode == 1, command
        assert f"nothing listens at {endpoint}" in result.stderr
        assert "Traceback" not in result.stderr


def test_a_second_server_on_the_same_port_says_what_to_do():
    endpoint = free_endpoint()
    first = serve(endpoint, "w1")
    try:
        assert "serving" in first.stdout.readline()
        result = kv("serve", "--world", "w2", "--listen", endpoint)
        assert result.returncode == 1
        assert "already in use" in result.stderr and "--listen" in result.stderr
        assert "Traceback" not in result.stderr
    finally:
        stop(first)


def test_publish_frames_waits_for_a_late_server_when_asked():
    endpoint = free_endpoint()
    cmd = [sys.executable, "-m", "kineverse", "publish-frames", "--wait", "--connect", endpoint]
    publisher = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    server = None
    try:
        assert "waiting for a server" in publisher.stderr.readline()
        server = serve(endpoint, "default")
        assert "serving" in server.stdout.readline()
        assert "publishing the frames" in publisher.stdout.readline()
    finally:
        stop(publisher)
        if server is not None:
            stop(server)


def test_listing_a_path_that_does_not_exist_fails():
    endpoint = free_endpoint()
    server = serve(endpoint, "default")
    try:
        assert "serving" in server.stdout.readline()
        result = kv("list", "nope", "--connect", endpoint)
        assert result.returncode == 1 and "nothing at 'nope'" in result.stderr
    finally:
        stop(server)
