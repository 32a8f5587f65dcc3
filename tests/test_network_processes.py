"""The network layer across processes: ``kineverse serve`` in its own process, writer
processes, SIGKILL and restart, malformed messages, the command-line tools end to end.
Real Zenoh sessions on 127.0.0.1, multicast scouting off."""

from __future__ import annotations

import json
import subprocess
import sys
import threading

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kineverse.cli import main
from kineverse.model import Append, Set
from kineverse.network import FrameListener, ModelClient, OperationsClient, open_session
from robots import URDFS
from test_network import free_endpoint, serving, wait_for


def serve(endpoint: str, world: str, journal=None) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "kineverse", "serve", "--world", world, "--listen", endpoint]
    if journal is not None:
        cmd += ["--journal", str(journal)]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait(timeout=10)


WRITER = """
import json, sys
from kineverse.model import Append, Set
from kineverse.network import OperationsClient, open_session
endpoint, k, n, total = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
session = open_session(connect=[endpoint])
client = OperationsClient(session, "procs", timeout=20.0)
versions = [client.submit([Append(f"w{k}/{i}", Set(f"w{k}_{i}", i))]) for i in range(n)]
# every writer waits until its mirror holds all writers' operations
import time
deadline = time.monotonic() + 60
while len(client.model.tags) < total and time.monotonic() < deadline:
    time.sleep(0.02)
print(json.dumps({"versions": versions, "tags": client.model.tags,
                  "data": {k: v for k, v in client.model.data.items()}}))
client.close()
session.close()
"""


def test_four_writer_processes_each_operation_applied_exactly_once(tmp_path):
    endpoint = free_endpoint()
    server = serve(endpoint, "procs", tmp_path / "journal.jsonl")
    try:
        session = open_session(connect=[endpoint])
        ModelClient(session, "procs", timeout=20.0).close()  # the server is up
        writers = [
            subprocess.Popen(
                [sys.executable, "-c", WRITER, endpoint, str(k), "250", "1000"],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            for k in range(4)
        ]
        results = []
        for w in writers:
            out, err = w.communicate(timeout=240)
            assert w.returncode == 0, err
            results.append(json.loads(out.strip().splitlines()[-1]))
        versions = [v for r in results for v in r["versions"]]
        assert sorted(versions) == list(range(1, 1001))  # each batch once, one version each
        for r in results:
            assert r["tags"] == results[0]["tags"] and r["data"] == results[0]["data"]
            assert r["versions"] == sorted(r["versions"])  # a writer's own order is kept
        tags = results[0]["tags"]
        assert len(tags) == len(set(tags)) == 1000
        late = OperationsClient(session, "procs", timeout=20.0)
        assert late.model.tags == tags
        late.close()
        session.close()
    finally:
        stop(server)


def test_sigkill_during_a_burst_loses_no_acknowledged_operation(tmp_path):
    endpoint, journal = free_endpoint(), tmp_path / "journal.jsonl"
    server = serve(endpoint, "burst", journal)
    session = open_session(connect=[endpoint])
    try:
        writer = ModelClient(session, "burst", timeout=20.0)
        mirror = ModelClient(session, "burst", timeout=20.0)
        ops_mirror = OperationsClient(session, "burst", timeout=20.0)
        writer.timeout = 2.0
        acknowledged: list[str] = []

        def burst() -> None:
            for i in range(1000):
                try:
                    writer.submit(
                        [Append(f"op{i}", Set(f"k{i}", i))], wait=False, request_id=f"burst-{i}"
                    )
                except Exception:
                    return  # the server is gone
                acknowledged.append(f"op{i}")

        thread = threading.Thread(target=burst)
        thread.start()
        assert wait_for(lambda: len(acknowledged) >= 200, timeout=60.0)
        server.kill()  # SIGKILL in the middle of the burst
        server.wait(timeout=10)
        thread.join(timeout=30)
        assert 200 <= len(acknowledged) < 1000
        assert wait_for(lambda: not mirror.connected and not ops_mirror.connected, timeout=5.0)

        server = serve(endpoint, "burst", journal)  # rebuilt from the journal
        assert wait_for(lambda: mirror.connected and ops_mirror.connected, timeout=30.0)
        check = OperationsClient(session, "burst", timeout=20.0)
        tags = check.model.tags
        assert tags[: len(acknowledged)] == acknowledged  # every acknowledged one, in order
        assert len(tags) <= len(acknowledged) + 1  # at most the one in flight besides
        # the writer retries the one in flight with its id: applied exactly once
        n = len(acknowledged)
        writer.timeout = 20.0
        writer.submit([Append(f"op{n}", Set(f"k{n}", n))], wait=False, request_id=f"burst-{n}")
        again = OperationsClient(session, "burst", timeout=20.0)
        tags = again.model.tags
        again.close()
        assert tags == [*acknowledged, f"op{n}"]
        # the clients resynchronised by themselves
        assert wait_for(lambda: ops_mirror.model.tags == tags, timeout=10.0)
        assert wait_for(lambda: mirror.version == check.version, timeout=10.0)
        assert all(mirror.get(f"k{i}") == i for i in range(len(acknowledged)))
        for c in (check, ops_mirror, mirror, writer):
            c.close()
    finally:
        session.close()
        stop(server)


# -- malformed messages -----------------------------------------------------------------------
json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=8),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=20,
)
kinds = st.sampled_from(["append", "insert_before", "insert_after", "replace", "remove", "x"])
op_types = st.sampled_from(["Set", "Apply", "Create", "os.system", "builtins.eval", "Remove"])
changes = st.fixed_dictionaries(
    {"kind": kinds, "tag": json_values | st.text(min_size=1, max_size=5)},
    optional={
        "ref": json_values,
        "op": st.fixed_dictionaries(
            {"type": op_types | json_values, "params": json_values},
        )
        | json_values,
    },
)
requests = st.one_of(
    json_values,
    st.fixed_dictionaries(
        {"v": st.just(1) | json_values, "changes": st.lists(changes, max_size=3) | json_values},
        optional={"exprs": json_values},
    ),
)


@pytest.fixture(scope="module")
def live_server():
    with serving("fuzz", [Append("base", Set("a", {"b": 1}))]) as served:
        yield served


@settings(
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(request=requests)
def test_malformed_messages_are_answered_and_change_nothing(live_server, request):
    server, cs, _ = live_server
    before = (server.model.operations, server.model.data)
    replies = list(cs.get(server.keys.change, payload=json.dumps(request), timeout=5.0))
    answer = json.loads(replies[0].ok.payload.to_bytes())
    if answer["ok"]:  # e.g. {"v": 1, "changes": []}: a valid, empty batch
        assert request["changes"] == [] and server.model.data is before[1]
    else:
        assert answer["error"]["type"] and answer["error"]["message"]
        assert server.model.operations == before[0] and server.model.data is before[1]


def test_the_fuzzed_server_still_serves(live_server):
    server, _, client = live_server
    version = client.submit([Append("after fuzz", Set("c", 3))])
    assert version == server.model.version and client.get("c") == 3


# -- the command line, end to end -------------------------------------------------------------
def test_the_command_line_tools_end_to_end(tmp_path, capsys):
    first, second = free_endpoint(), free_endpoint()
    a, b = serve(first, "cli"), serve(second, "cli")
    try:
        assert "serving" in a.stdout.readline() and "serving" in b.stdout.readline()
        on_a = ["--world", "cli", "--connect", first, "--timeout", "20"]
        on_b = ["--world", "cli", "--connect", second, "--timeout", "20"]
        urdf = str(URDFS["fetch"])
        assert main(["upload", urdf, "--prefix", "fetch", "--base", "diff-drive", *on_a]) == 0
        upload = json.loads(capsys.readouterr().out)
        assert upload["version"] == 1 and upload["operations"] > 50
        assert main(["list", *on_a]) == 0
        assert capsys.readouterr().out.split() == ["world", "fetch"]
        assert main(["list", "fetch/joints", "--depth", "1", *on_a]) == 0
        joints = capsys.readouterr().out.split()
        assert "fetch/joints/base" in joints and "fetch/joints/torso_lift_joint" in joints
        assert main(["show", "fetch/joints/base", *on_a]) == 0
        shown = capsys.readouterr().out
        assert shown.startswith("DiffDriveJoint") and "wheel_radius: 0.0603" in shown
        saved = tmp_path / "fetch.json"
        assert main(["save", str(saved), *on_a]) == 0
        assert main(["load", str(saved), *on_b]) == 0
        assert json.loads(capsys.readouterr().out)["operations"] == upload["operations"]
        again = tmp_path / "again.json"
        assert main(["save", str(again), *on_b]) == 0
        assert json.loads(again.read_text()) == json.loads(saved.read_text())
        # other bases: the server's world frame is reused, not created again
        for prefix, base, kind in (
            ("bot", "omni", "OmniBaseJoint"),
            ("arm", "fixed", "FixedJoint"),
        ):
            testbot = str(URDFS["testbot"])
            assert main(["upload", testbot, "--prefix", prefix, "--base", base, *on_b]) == 0
            capsys.readouterr()
            assert main(["show", f"{prefix}/joints/base", *on_b]) == 0
            assert capsys.readouterr().out.startswith(kind)
        part = tmp_path / "part.json"
        assert main(["save", str(part), "--path", "fetch/links/base_link", *on_b]) == 0
        assert len(json.loads(part.read_text())["operations"]) < upload["operations"]
        # the frame publisher as its own process, on the uploaded robot
        publisher = subprocess.Popen(
            [sys.executable, "-m", "kineverse", "publish-frames", "--rate", "20", *on_a],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        session = open_session(connect=[first])
        try:
            listener = FrameListener(session, "cli", timeout=20.0)
            gripper = "fetch/links/gripper_link"
            assert wait_for(lambda: gripper in listener.poses, timeout=30.0)
            listener.close()
        finally:
            publisher.terminate()
            publisher.wait(timeout=10)
            session.close()
        # errors say what is wrong, with a non-zero status
        assert main(["show", "fetch/nothing", *on_a]) == 1
        assert "nothing at 'fetch/nothing'" in capsys.readouterr().err
        assert main(["load", str(saved), *on_b]) == 0  # all there already: reused
        assert json.loads(capsys.readouterr().out)["operations"] == 0
    finally:
        stop(a)
        stop(b)
