"""The model server and client over real Zenoh sessions on loopback (no multicast)."""

import contextlib
import json
import threading
import time

import pytest

import kineverse.math as km
from kineverse.errors import KineverseError
from kineverse.kinematics import Frame
from kineverse.model import (
    DEFAULT_REGISTRY,
    Append,
    Apply,
    Create,
    Model,
    Path,
    Replace,
    Set,
    SetConstraint,
)
from kineverse.network import (
    FrameListener,
    FramePublisher,
    ModelClient,
    ModelServer,
    OperationsClient,
    ServerError,
    encode_changes,
    free_endpoint,
    joint_state_message,
    open_session,
)
from kineverse.network._journal import Journal, Record


def listening_session():
    """A session listening on a free loopback port, and its endpoint. The port is free
    when picked, but another process may take it before Zenoh binds it: then another."""
    for attempt in range(5):
        endpoint = free_endpoint()
        try:
            return open_session(listen=[endpoint]), endpoint
        except Exception:
            if attempt == 4:
                raise
    raise AssertionError("unreachable")


def connected(a, b, timeout=30.0):
    """Wait until sessions ``a`` and ``b`` see each other as peers (bounded)."""
    za, zb = str(a.info.zid()), str(b.info.zid())
    return wait_for(
        lambda: (
            zb in {str(z) for z in a.info.peers_zid()}
            and za in {str(z) for z in b.info.peers_zid()}
        ),
        timeout,
    )


@contextlib.contextmanager
def serving(world, changes):
    """A server of ``world`` and a client that submitted ``changes``, in two sessions that
    see each other: ``(server, client_session, client)``; all closed afterwards."""
    server_session, endpoint = listening_session()
    client_session = open_session(connect=[endpoint])
    assert connected(server_session, client_session)
    server = ModelServer(server_session, world)
    client = ModelClient(client_session, world)
    try:
        client.submit(changes)
        yield server, client_session, client
    finally:
        client.close()
        server.close()
        client_session.close()
        server_session.close()


@pytest.fixture
def net(tmp_path):
    server_session, endpoint = listening_session()
    client_session = open_session(connect=[endpoint])
    assert connected(server_session, client_session)  # not a fixed sleep: a loaded machine
    server = ModelServer(server_session, "test", journal=tmp_path / "journal.jsonl")
    yield server, server_session, client_session, endpoint, tmp_path
    server.close()
    client_session.close()
    server_session.close()


def wait_for(condition, timeout=30.0):
    """Whether ``condition()`` became true within ``timeout`` s (polled; returns at once
    when it holds: the bound is for failures, generous for a loaded machine)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.01)
    return condition()


def raw_query(session, key, payload, timeout=30.0):
    """The first answer to a raw query, parsed; retried while no queryable answers (a
    server just started may not be known to ``session`` yet). ``timeout`` bounds the
    whole wait: it returns as soon as an answer comes, and a loaded machine (eight test
    suites on two cores) may take seconds to route the first query to a new server."""
    deadline = time.monotonic() + timeout
    while True:  # a query a server took is not sent again (a change might apply twice)
        attempt = max(1.0, deadline - time.monotonic())
        replies = [r for r in session.get(key, payload=payload, timeout=attempt) if r.ok]
        if replies or time.monotonic() > deadline:
            assert replies, f"no answer to {key}"
            return json.loads(replies[0].ok.payload.to_bytes())
        time.sleep(0.05)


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


def test_a_subtree_client_sees_its_ancestor_replaced_in_one_piece(net):
    _, _, cs, _, _ = net
    writer = ModelClient(cs, "test")
    writer.submit([Append("robot", Set("robot", {"limits": {"q0": 1.0}, "name": "r"}))])
    sub = ModelClient(cs, "test", root="robot/limits")
    assert sub.get("robot/limits/q0") == 1.0
    seen = []
    sub.on_path("robot/limits", seen.append)
    writer.submit([Replace("robot", Set("robot", {"limits": {"q1": 2.0}, "name": "r"}))])
    assert wait_for(lambda: sub.has("robot/limits/q1"))
    assert not sub.has("robot/limits/q0") and not sub.has("robot/name")  # only its part
    assert seen
    writer.submit([Replace("robot", Set("robot", {"name": "r"}))])  # its root is gone
    assert wait_for(lambda: not sub.has("robot/limits"))
    sub.close()
    writer.close()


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
    answer = raw_query(cs, server.keys.change, payload)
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
    # bounded wait, no timing assertion: network_bench measures how fast (server_loss_*)
    assert wait_for(lambda: not client.connected)
    # a batch the client never saw, accepted while it was away
    journal = Journal(tmp_path / "journal.jsonl")
    batch = encode_changes([Append("b", Set("b", 2))], DEFAULT_REGISTRY)
    journal.append(Record(journal.next_seq, None, server.model.version + 1, ["b"], batch))
    journal.close()
    reborn = ModelServer(ss, "test", journal=tmp_path / "journal.jsonl")
    try:
        assert wait_for(lambda: client.connected and client.data.get("b") == 2)
    finally:
        reborn.close()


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


def test_the_operations_client_rebuilds_the_model_and_follows_changes(net):
    server, _, cs, _, _ = net
    writer = ModelClient(cs, "test")
    writer.submit(operations(300))
    ops = OperationsClient(cs, "test")
    assert ops.model.tags == server.model.tags and ops.version == server.model.version
    seen = []
    ops.model.on_path("robot/v1", seen.append)
    writer.submit([Append("late", Set("robot/v1", 42.0))])  # waits for its own mirror only
    assert ops.wait_for(server.model.version, timeout=30.0)
    assert ops.model.get("robot/v1") == 42.0 and seen
    # a rebuild from the operations equals the server's model, constraints included
    assert set(ops.model.constraints) == set(server.model.constraints)
    assert ops.model.paths() == server.model.paths()
    ops.close()


def test_a_filtered_operations_client_holds_what_its_paths_depend_on(net):
    _, _, cs, _, _ = net
    writer = ModelClient(cs, "test")
    writer.submit(
        [
            Append("a", Set("a", 1)),
            Append("b", Set("b", 2)),
            Append("c", Apply("c", "add", (Path("a"), 1))),
        ]
    )
    ops = OperationsClient(cs, "test", paths=["c"])
    assert ops.model.tags == ["a", "c"] and ops.model.get("c") == 2
    writer.submit([Replace("a", Set("a", 10)), Append("d", Set("d", 0))])
    assert wait_for(lambda: ops.model.get("c") == 11)
    assert ops.model.tags == ["a", "c"] and not ops.model.has("d")
    ops.close()


def test_buffered_submission_is_one_atomic_batch(net):
    server, _, cs, _, _ = net
    ops = OperationsClient(cs, "test")
    with ops.buffered():
        ops.stage([Append("x", Set("x", 1))])
        ops.stage([Append("y", Apply("y", "add", (Path("x"), 1)))])
        assert server.model.tags == []  # nothing sent yet
    assert server.model.tags == ["x", "y"] and ops.model.get("y") == 2
    ops.stage([Append("bad", Apply("z", "identity", (Path("nowhere"),)))])
    with pytest.raises(ServerError) as info:
        ops.flush()
    assert info.value.tag == "bad" and len(ops.staged) == 1  # kept for the user to fix
    assert server.model.tags == ["x", "y"]
    ops.close()


def test_queries_for_paths_constraints_and_history(net):
    server, _, cs, _, _ = net
    client = ModelClient(cs, "test")
    client.submit(operations(11))
    assert client.paths("robot", depth=1) == server.model.paths("robot", 1)
    q0 = km.Position("robot/q0")
    found = client.server_constraints([q0])
    assert list(found) == [Path("robot/limits/q0")]
    assert found[Path("robot/limits/q0")].expr.is_identical(q0)
    assert set(client.constraints_affecting([q0])) == {Path("robot/limits/q0")}
    hits = []
    client.on_constraints([q0], hits.append)
    client.submit([Append("tight", SetConstraint("robot/limits/q0", -0.5, 0.5, q0))])
    assert hits and float(hits[-1][Path("robot/limits/q0")].upper) == 0.5
    doc = client.query(client.keys.history, {"paths": ["robot/limits/q5"]})["model"]
    tags = [o["tag"] for o in doc["operations"]]
    assert tags == server.model.dependencies(["robot/limits/q5"]) and "v3" not in tags
    with pytest.raises(ServerError, match="depth"):
        client.query(client.keys.paths, {"depth": "deep"})


def test_the_frame_publisher_equals_local_forward_kinematics(net):
    import numpy as np

    from kineverse.kinematics import ForwardKinematics, load_urdf
    from robots import URDFS

    _, ss, cs, _, _ = net
    scratch = Model()
    load_urdf(scratch, URDFS["panda"], prefix="panda")
    ModelClient(cs, "test").submit([Append(t, op) for t, op in scratch.operations])
    publisher = FramePublisher(ss, "test", rate=50.0)
    listener = FrameListener(cs, "test")
    try:
        fk = ForwardKinematics(scratch, "panda", backend="casadi")
        values = {"panda_joint1": 0.3, "panda_joint4": -1.2, "panda/joints/panda_joint6": 1.0}
        poses = fk.poses(
            fk.vector({"panda_joint1": 0.3, "panda_joint4": -1.2, "panda_joint6": 1.0})
        )
        hand = "panda/links/panda_hand"

        def streamed() -> bool:  # joint states are a stream: a put before the publisher's
            cs.put(listener.keys.joint_states, joint_state_message(values))  # subscription
            return hand in listener.poses and np.allclose(  # reached this session is lost
                listener.poses[hand], poses["panda_hand"], atol=1e-6
            )

        assert wait_for(streamed)
        for name, T in poses.items():
            assert np.abs(listener.poses[f"panda/links/{name}"] - T).max() < 1e-12
        # static frames (the root link) come once, and late joiners get them by query
        late = FrameListener(cs, "test")
        assert np.allclose(late.poses["panda/links/panda_link0"], np.eye(4))
        # model changes are followed live
        ModelClient(cs, "test").submit([Append("extra", Create("marker", Frame(pose=np.eye(4))))])
        assert wait_for(lambda: "marker" in listener.poses)
        late.close()
    finally:
        listener.close()
        publisher.close()
