"""The model server and client over real Zenoh sessions on loopback (no multicast)."""

import json
import socket
import threading
import time

import pytest

import kineverse.math as km
from kineverse.errors import KineverseError
from kineverse.model import DEFAULT_REGISTRY, Append, Apply, Model, Path, Set, SetConstraint
from kineverse.network import ModelClient, ModelServer, encode_changes, open_session


def free_endpoint():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return f"tcp/127.0.0.1:{port}"


@pytest.fixture
def net(tmp_path):
    endpoint = free_endpoint()
    server_session = open_session(listen=[endpoint])
    client_session = open_session(connect=[endpoint])
    time.sleep(0.3)  # let the peers connect
    server = ModelServer(server_session, "test", journal=tmp_path / "journal.jsonl")
    yield server, server_session, client_session, endpoint, tmp_path
    server.close()
    client_session.close()
    server_session.close()


def wait_for(condition, timeout=5.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.01)
    return condition()


def operations(n):
    changes = [Append("robot", Set("robot", {"limits": {}}))]
    for i in range(n - 1):
        if i % 5 == 0:
            q = km.Position(f"robot/q{i}")
            changes.append(Append(f"limit {i}", SetConstraint(f"robot/limits/q{i}", -1.0, 1.0, q)))
        else:
            changes.append(Append(f"v{i}", Set(f"robot/v{i}", float(i))))
    return changes


def test_a_late_client_mirrors_500_operations_including_constraints(net):
    server, _, cs, _, _ = net
    writer = ModelClient(cs, "test")
    for start in range(0, 500, 100):
        writer.submit(operations(500)[start : start + 100])
    assert len(server.model.tags) == 500
    late = ModelClient(cs, "test")
    assert late.version == server.model.version
    assert late.get("robot/v3") == 3.0
    mine = late.get("robot/limits/q5")
    theirs = server.model.get("robot/limits/q5")
    assert mine.expr.is_identical(theirs.expr) and float(mine.upper) == 1.0
    assert set(late.get("robot")) == set(server.model.get("robot"))
    subtree = ModelClient(cs, "test", root="robot/limits")
    assert set(subtree.data) == {"robot"} and set(subtree.data["robot"]) == {"limits"}


def test_updates_after_the_snapshot_arrive_in_order_with_callbacks(net):
    _, _, cs, _, _ = net
    client = ModelClient(cs, "test")
    seen = []
    client.on_path("a", seen.append)
    client.submit([Append("a", Set("a", 1))])
    client.submit([Append("b", Apply("a", "add", (Path("a"), 1)))])
    assert wait_for(lambda: client.data.get("a") == 2)
    assert seen and all(p == Path("a") for p in seen)


@pytest.mark.parametrize(
    "payload",
    [
        b"not json",
        b"[]",
        json.dumps({"v": 99}).encode(),
        json.dumps({"v": 1, "changes": "x"}).encode(),
        json.dumps({"v": 1, "changes": [{"kind": "explode", "tag": "t"}]}).encode(),
        json.dumps(
            {
                "v": 1,
                "changes": [
                    {"kind": "append", "tag": "t", "op": {"type": "os.system", "params": {}}}
                ],
            }
        ).encode(),
        b"x" * (16 * 1024 * 1024 + 1),
    ],
)
def test_malformed_requests_get_errors_and_change_nothing(net, payload):
    server, _, cs, _, _ = net
    client = ModelClient(cs, "test")
    client.submit([Append("a", Set("a", 1))])
    before = (server.model.operations, server.model.version)
    replies = list(cs.get(server.keys.change, payload=payload, timeout=5.0))
    answer = json.loads(replies[0].ok.payload.to_bytes())
    assert answer["ok"] is False and answer["error"]["message"]
    assert (server.model.operations, server.model.version) == before
    assert client.submit([Append("b", Set("b", 2))]) == before[1] + 1  # still serving


def test_a_rejected_batch_names_the_offending_call(net):
    server, _, cs, _, _ = net
    client = ModelClient(cs, "test")
    with pytest.raises(KineverseError, match=r"'bad'.*reads nowhere"):
        client.submit(
            [Append("ok", Set("x", 1)), Append("bad", Apply("y", "identity", (Path("nowhere"),)))]
        )
    assert server.model.tags == []


def test_four_concurrent_writers_each_operation_applied_once(net):
    server, _, cs, _, _ = net
    clients = [ModelClient(cs, "test") for _ in range(4)]
    errors = []

    def write(k, client):
        try:
            for i in range(25):
                client.submit([Append(f"w{k}/{i}", Set(f"w{k}_{i}", i))])
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=write, args=(k, c)) for k, c in enumerate(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    tags = server.model.tags
    assert len(tags) == len(set(tags)) == 100
    assert wait_for(lambda: all(c.version == server.model.version for c in clients))
    assert all(c.data == clients[0].data for c in clients)


def test_a_restarted_server_rebuilds_from_its_journal(net):
    server, ss, cs, _, tmp_path = net
    client = ModelClient(cs, "test")
    for i in range(20):
        client.submit([Append(f"op{i}", Set(f"k{i}", i))])
    tags, data = server.model.tags, dict(server.model.data)
    server.close()
    reborn = ModelServer(ss, "test", journal=tmp_path / "journal.jsonl")
    try:
        assert reborn.model.tags == tags and dict(reborn.model.data) == data
        fresh = Model.load(server.model.save())
        assert fresh.tags == tags
    finally:
        reborn.close()  # the fixture closes the first server again: close() is idempotent


def test_the_client_notices_a_lost_server_and_resynchronises(net):
    server, ss, cs, _, tmp_path = net
    client = ModelClient(cs, "test")
    client.submit([Append("a", Set("a", 1))])
    assert client.connected
    server.close()
    start = time.monotonic()
    assert wait_for(lambda: not client.connected, timeout=2.0)
    lost_after = time.monotonic() - start
    assert lost_after < 0.5  # on loopback this is well under 100 ms (see the notes)
    # a batch the client never saw, accepted while it was away
    with (tmp_path / "journal.jsonl").open("a") as f:
        f.write(json.dumps(encode_changes([Append("b", Set("b", 2))], DEFAULT_REGISTRY)) + "\n")
    reborn = ModelServer(ss, "test", journal=tmp_path / "journal.jsonl")
    try:
        assert wait_for(lambda: client.connected and client.data.get("b") == 2, timeout=5.0)
    finally:
        reborn.close()


def test_kineverse_serve_runs_as_its_own_process_and_journals(tmp_path):
    import subprocess
    import sys

    endpoint = free_endpoint()
    journal = tmp_path / "j.jsonl"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "kineverse.cli._main",
            "serve",
            "--world",
            "proc",
            "--listen",
            endpoint,
            "--journal",
            str(journal),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    session = open_session(connect=[endpoint])
    try:
        client = ModelClient(session, "proc", timeout=20.0)
        assert client.submit([Append("a", Set("a", 41))]) == 1
        assert wait_for(lambda: client.data.get("a") == 41)
        proc.kill()  # SIGKILL: the acknowledged batch must be in the journal
        proc.wait(timeout=10)
        assert '"tag":"a"' in journal.read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
        session.close()


def test_a_torn_last_journal_line_is_dropped_and_the_rest_replayed(tmp_path):
    journal = tmp_path / "j.jsonl"
    journal.write_text(
        json.dumps(encode_changes([Append("a", Set("a", 1))], DEFAULT_REGISTRY))
        + "\n"
        + '{"v": 1, "changes": [{"kind": "app'
    )
    session = open_session(listen=[free_endpoint()])
    try:
        with pytest.warns(RuntimeWarning, match="torn last line"):
            server = ModelServer(session, "torn", journal=journal)
        assert server.model.tags == ["a"]
        server.close()
    finally:
        session.close()
