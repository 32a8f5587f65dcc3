"""What a request may cost: sizes of numbers and arrays, the time of a batch, reads that
never wait behind a long write, typed errors naming the limit, snapshots larger than the
message limit. Real Zenoh sessions on loopback."""

import json
import threading
import time
from dataclasses import dataclass

import numpy as np
import pytest

from kineverse.errors import LimitError
from kineverse.model import (
    DEFAULT_REGISTRY,
    Append,
    Apply,
    Create,
    Model,
    Operation,
    Output,
    Path,
    Replace,
    Set,
    operation_type,
)
from kineverse.network import (
    Limits,
    ModelClient,
    ModelServer,
    OperationsClient,
    ServerError,
    encode_changes,
)
from test_network import net, raw_query, wait_for  # noqa: F401 - the fixture

GATE = threading.Event()
REGISTRY = DEFAULT_REGISTRY.copy()


@operation_type(registry=REGISTRY, name="test.Gate")
@dataclass(frozen=True)
class Gate(Operation):
    """Writes 1 once the test opens the gate (a long write, made deterministic)."""

    out: Output

    def compute(self) -> int:
        GATE.wait(20.0)
        return 1


@operation_type(registry=REGISTRY, name="test.Slow")
@dataclass(frozen=True)
class Slow(Operation):
    """Writes 1 after 20 ms (at least: sleeping never ends early)."""

    out: Output

    def compute(self) -> int:
        time.sleep(0.02)
        return 1


def test_a_model_change_stops_at_the_first_operation_boundary_after_its_deadline():
    model = Model(registry=REGISTRY)
    model.change([Append("a", Set("a", 0))])
    start = time.monotonic()
    with pytest.raises(LimitError, match=r"after \d+ of its 50 operations") as info:
        model.change([Append(f"s{i}", Slow(f"s{i}")) for i in range(50)], deadline=start + 0.1)
    # 20 ms each: the 6th operation starts at least 100 ms in, so at most 6 of 50 ran
    done = int(str(info.value).split("after ")[1].split(" of")[0])
    assert info.value.limit == "batch_seconds" and done <= 6
    assert model.tags == ["a"] and model.version == 1  # rolled back whole
    model.change([Append("b", Slow("b"))], deadline=time.monotonic() + 60.0)
    assert model.get("b") == 1


def test_a_server_abandons_a_slow_batch_between_its_operations(net):  # noqa: F811
    _, ss, cs, _, _ = net
    limited = ModelServer(ss, "slow", registry=REGISTRY, limits=Limits(batch_seconds=0.1))
    try:
        client = ModelClient(cs, "slow", registry=REGISTRY, timeout=20.0)
        batch = [Append(f"s{i}", Slow(f"s{i}")) for i in range(200)]  # 4 s if it all ran
        with pytest.raises(ServerError, match=r"after \d+ of its 200 operations") as info:
            client.submit(batch)
        assert info.value.kind == "LimitError" and info.value.limit == "batch_seconds"
        done = int(info.value.args[0].split("after ")[1].split(" of")[0])
        assert done <= 6  # not the 200 a check after the batch would have waited for
        assert limited.model.tags == [] and limited.model.version == 0
        assert client.submit([Append("quick", Set("quick", 1))]) == 1
    finally:
        limited.close()


@pytest.mark.parametrize(
    "args, limit",
    [
        ((7, 10**7), "int_bits"),
        ((2, 64), "int_bits"),
        ((np.ones((1, 4000)), np.ones((4000, 1))), "MAX_ELEMENTS"),
    ],
    ids=["pow-7-10**7", "pow-2-64", "broadcast-16M"],
)
def test_apply_results_beyond_the_size_limits_are_refused_before_computing(args, limit):
    fn = "pow" if isinstance(args[0], int) else "add"
    model = Model()
    with pytest.raises(Exception) as info:
        model.change([Append("big", Apply("big", fn, args))])
    assert isinstance(info.value.__cause__, LimitError) and info.value.__cause__.limit == limit
    assert model.tags == []


def test_a_costly_request_gets_a_limit_error_naming_the_limit(net):  # noqa: F811
    server, _, cs, _, _ = net
    client = ModelClient(cs, "test")
    with pytest.raises(ServerError, match="int_bits") as info:
        client.submit([Append("c", Apply("c", "pow", (7, 10**7)))])
    assert info.value.kind == "HistoryError"  # the operation failed: a LimitError inside
    assert client.submit([Append("d", Apply("d", "pow", (7, 20)))]) == 1
    assert server.model.get("d") == 7**20


def test_batch_limits_name_the_limit(net):  # noqa: F811
    _, ss, cs, _, _ = net
    limited = ModelServer(ss, "small", limits=Limits(batch_changes=3, batch_seconds=0.0))
    try:
        doc = encode_changes([Append(f"a{i}", Set(f"a{i}", i)) for i in range(4)], REGISTRY)
        answer = raw_query(cs, limited.keys.change, json.dumps(doc))
        assert answer["error"]["type"] == "LimitError"
        assert answer["error"]["limit"] == "batch_changes"
        client = ModelClient(cs, "small")
        with pytest.raises(ServerError, match="batch_seconds") as info:  # any batch takes > 0 s
            client.submit([Append("a", Set("a", 1))])
        assert info.value.kind == "LimitError" and info.value.limit == "batch_seconds"
        assert limited.model.tags == [] and limited.model.version == 0
    finally:
        limited.close()


def test_reads_do_not_wait_behind_a_long_write(net):  # noqa: F811
    _, ss, cs, _, _ = net
    server = ModelServer(ss, "gate", registry=REGISTRY)
    writer = ModelClient(cs, "gate", registry=REGISTRY, timeout=20.0)
    reader = ModelClient(cs, "gate", registry=REGISTRY, timeout=5.0)
    writer.submit([Append("a", Set("a", 1))])
    GATE.clear()
    done = threading.Event()
    thread = threading.Thread(
        target=lambda: (writer.submit([Append("g", Gate("g"))], wait=False), done.set())
    )
    thread.start()
    try:
        assert wait_for(lambda: server._lock.locked(), timeout=5.0)  # the write is running
        answer = reader.query(reader.keys.snapshot, {})  # answered meanwhile
        assert answer["version"] == 1 and not done.is_set()
        assert reader.paths() == [Path("a")]
        history = reader.query(reader.keys.history, {})["model"]["operations"]
        assert [op["tag"] for op in history] == ["a"]
    finally:
        GATE.set()
        thread.join(timeout=20.0)
        for c in (reader, writer):
            c.close()
        server.close()
    assert done.is_set()


def test_values_larger_than_the_message_limit_keep_the_world_joinable(net):  # noqa: F811
    _, _, cs, _, _ = net
    writer = ModelClient(cs, "test", timeout=60.0)
    big = "x" * (9 * 1024 * 1024)  # each request under 16 MiB, the snapshot over it
    writer.submit([Append("one", Set("one", big))])
    writer.submit([Append("two", Set("two", big))])
    late = ModelClient(cs, "test", timeout=60.0)
    assert late.get("one") == big and late.get("two") == big
    ops = OperationsClient(cs, "test", timeout=60.0)
    assert ops.model.tags == ["one", "two"]
    writer.submit([Append("small", Set("small", 1))])
    assert wait_for(lambda: late.has("small") and "small" in ops.model.tags, timeout=20.0)
    for c in (ops, late, writer):
        c.close()


def test_an_update_larger_than_the_message_limit_makes_mirrors_resync(net):  # noqa: F811
    server, _, cs, _, _ = net
    writer = ModelClient(cs, "test", timeout=60.0)
    mirror = ModelClient(cs, "test", timeout=60.0)
    ops = OperationsClient(cs, "test", timeout=60.0)
    half = "y" * (9 * 1024 * 1024)
    writer.submit([Append("root", Set("r", {"a": 0}))])
    writer.submit([Append("a", Set("r/a", half))])
    writer.submit([Append("b", Set("r/b", half))])
    # a change of r itself: its update would carry both halves (> 16 MiB)
    writer.submit([Replace("root", Set("r", {"a": 1}))])
    assert wait_for(lambda: mirror.version == server.model.version, timeout=30.0)
    assert mirror.get("r/a") == half and mirror.get("r/b") == half
    assert wait_for(lambda: ops.model.version >= 1 and ops.version == server.model.version)
    for c in (ops, mirror, writer):
        c.close()


def test_reads_naming_many_paths_or_unknown_symbols_stay_cheap(net):  # noqa: F811
    """A history request naming 2,000 paths was O(paths × operations) (1,000 paths of a
    2,000-operation model: 12 s); a constraints request made a symbol, living as long as
    the server, for every name it listed."""
    from kineverse.math import _symbols
    from kineverse.model import SetConstraint

    _, _, cs, _, _ = net
    writer = OperationsClient(cs, "test", timeout=30.0)
    q = __import__("kineverse.math").math.Position("robot/q")
    writer.submit([Append("robot", Set("robot", {"limits": {}}))])
    writer.submit([Append(f"v{i}", Set(f"v{i}", float(i))) for i in range(2000)])
    writer.submit([Append("limit", SetConstraint("robot/limits/q", -1.0, 1.0, q))])
    wanted = ["v7", "robot/limits/q"] + [f"nothing/{i}" for i in range(2000)]
    reply = raw_query(cs, "kineverse/test/rpc/history", json.dumps({"v": 2, "paths": wanted}))
    tags = [op["tag"] for op in reply["model"]["operations"]]
    assert tags == ["robot", "v7", "limit"]  # what those paths depend on, nothing else
    before = len(_symbols._by_key)
    names = [f"stranger{i}__position" for i in range(5000)] + [q.name]
    reply = raw_query(cs, "kineverse/test/rpc/constraints", json.dumps({"v": 2, "symbols": names}))
    assert list(reply["constraints"]["data"]) == ["robot/limits/q"]
    assert len(_symbols._by_key) == before  # unknown names appear in no constraint
    bad = raw_query(cs, "kineverse/test/rpc/constraints", json.dumps({"v": 2, "symbols": ["q"]}))
    assert bad["ok"] is False and bad["error"]["type"] == "SymbolError"
    writer.close()


def nested_creates(base, levels):
    path, changes = base, [Append(base, Create(base, {}))]
    for i in range(levels):
        path += "/a"
        changes.append(Append(f"{base} {i}", Create(path, {})))
    return changes


def test_data_nested_deeper_than_a_client_can_read_is_refused(net):  # noqa: F811
    """Paths nested 121 levels deep were accepted, then no new client could decode the
    snapshot (MAX_DEPTH); 1,000 levels made the server's own snapshot fail (RecursionError)
    and writes at depth 600 took seconds per part."""

    _, _, cs, _, _ = net
    writer = OperationsClient(cs, "test", timeout=30.0)
    writer.submit(nested_creates("flat", 60))  # deep, but readable
    with pytest.raises(ServerError, match="MAX_DEPTH") as info:
        writer.submit(nested_creates("deep", 120))
    assert info.value.limit == "MAX_DEPTH"
    deep = "/".join(["x"] * 200)  # more parts than a path may have
    op = {"type": "Create", "params": {"path": deep, "value": 1}}
    doc = {"v": 2, "changes": [{"kind": "append", "tag": "deep", "op": op}]}
    reply = raw_query(cs, "kineverse/test/rpc/change", json.dumps(doc))
    assert reply["ok"] is False and "MAX_PARTS" in reply["error"]["message"]
    late = ModelClient(cs, "test", timeout=30.0)  # the world stays joinable
    assert late.has("flat/" + "/".join(["a"] * 60)) and not late.has("deep")
    late.close()
    writer.close()


def test_remembered_retry_results_are_bounded_in_size(tmp_path):
    """Replies kept for retries list the paths their batch changed: bounded by characters
    too, not only by count (100,000 replies of 100,000-path batches would be gigabytes)."""
    from kineverse.network import free_endpoint, open_session

    endpoint = free_endpoint()
    ss, cs = open_session(listen=[endpoint]), open_session(connect=[endpoint])
    server = ModelServer(ss, "test", limits=Limits(remembered_chars=4000))
    writer = OperationsClient(cs, "test", timeout=30.0)
    try:
        for k in range(20):
            changes = [Append(f"s{k}/{i}", Set(f"v{k}_{i}", 1.0)) for i in range(20)]
            writer.submit(changes, request_id=f"batch-{k}")
        assert 1 <= len(server._results) < 20
        assert server._remembered == sum(map(len, server._results.values())) <= 4000
        version = server.model.version
        again = [Append("s19/0", Set("v19_0", 2.0))]  # the newest id: still answered
        assert writer.submit(again, request_id="batch-19") == version
        assert server.model.version == version and server.model.get("v19_0") == 1.0
    finally:
        writer.close()
        server.close()
        cs.close()
        ss.close()
