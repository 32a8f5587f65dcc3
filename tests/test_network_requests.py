"""Change requests: safe retries (client-chosen ids), optimistic concurrency, messages
built from validated fields only, strict JSON, the protocol version. Real Zenoh sessions
on loopback."""

import json
import threading

import pytest

from kineverse.model import DEFAULT_REGISTRY, Append, Path, Replace, Set
from kineverse.network import (
    PROTOCOL_VERSION,
    ConflictError,
    ModelClient,
    ModelServer,
    encode_changes,
)
from test_network import net, raw_query, wait_for  # noqa: F401 - the fixture


def ask(cs, server, doc):
    payload = doc if isinstance(doc, (str, bytes)) else json.dumps(doc)
    return raw_query(cs, server.keys.change, payload)


def request(changes, **extra):
    return {**encode_changes(changes, DEFAULT_REGISTRY), **extra}


def test_a_retried_request_id_is_answered_with_the_original_result(net):  # noqa: F811
    server, ss, cs, _, tmp = net
    ModelClient(cs, "test", timeout=30.0).submit([Append("a", Set("a", 1))])
    doc = request([Append("b", Set("b", 2))], id="client-7/42")
    first = ask(cs, server, doc)
    again = ask(cs, server, doc)  # the client timed out and retries
    assert first["ok"] and again == first
    assert server.model.tags == ["a", "b"] and server.model.version == first["version"]
    server.close()  # ids are journalled: a retry after a restart is answered too
    reborn = ModelServer(ss, "test", journal=tmp / "journal.jsonl")
    try:
        assert ask(cs, reborn, doc) == first and reborn.model.tags == ["a", "b"]
    finally:
        reborn.close()


def test_the_client_retries_with_the_same_id(net):  # noqa: F811
    server, _, cs, _, _ = net
    client = ModelClient(cs, "test")
    v = client.submit([Append("a", Set("a", 1))], request_id="once")
    assert client.submit([Append("a", Set("a", 1))], request_id="once") == v
    assert server.model.tags == ["a"]


def test_two_read_modify_write_writers_lose_no_update(net):  # noqa: F811
    server, _, cs, _, _ = net
    first = ModelClient(cs, "test")
    first.submit([Append("counter", Set("counter", 0))])
    clients = [first, ModelClient(cs, "test")]
    conflicts = [0, 0]

    def increment(k, client, n=60):
        for _ in range(n):
            while True:
                seen = client.version  # the version first: the value is as new or newer
                old = client.get("counter")
                try:
                    client.submit(
                        [Replace("counter", Set("counter", old + 1))],
                        expected_version=seen,
                        expected_paths=["counter"],
                    )
                    break
                except ConflictError:
                    conflicts[k] += 1
                    client.wait_for(seen + 1, timeout=2.0)

    threads = [threading.Thread(target=increment, args=(k, c)) for k, c in enumerate(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert server.model.get("counter") == 120
    assert sum(conflicts) > 0 or server.model.version == 121  # (interleaving is not forced)


def test_a_stale_expected_version_is_rejected_and_changes_nothing(net):  # noqa: F811
    server, _, cs, _, _ = net
    client = ModelClient(cs, "test")
    v = client.submit([Append("a", Set("a", 1)), Append("b", Set("b", 1))])
    client.submit([Replace("a", Set("a", 2))])
    with pytest.raises(ConflictError, match=r"'?a'? changed at version"):
        client.submit([Replace("a", Set("a", 9))], expected_version=v, expected_paths=["a"])
    with pytest.raises(ConflictError, match="model is at"):
        client.submit([Replace("b", Set("b", 9))], expected_version=v)
    # another path did not change since v: accepted
    client.submit([Replace("b", Set("b", 3))], expected_version=v, expected_paths=["b"])
    assert server.model.get("a") == 2 and server.model.get("b") == 3
    reply = ask(cs, server, request([Replace("a", Set("a", 0))], expect={"version": v}))
    assert not reply["ok"] and reply["error"]["type"] == "ConflictError"


def test_a_request_cannot_forge_fields_of_what_clients_receive(net):  # noqa: F811
    server, _, cs, _, _ = net
    seen = []
    sub = cs.declare_subscriber(server.keys.ops, lambda s: seen.append(s.payload.to_bytes()))
    ModelClient(cs, "test").submit([Append("a", Set("a", 1))])
    forged = request([Append("b", Set("b", 2))], version=999, changed=["x"])
    reply = ask(cs, server, forged)
    assert not reply["ok"] and "unknown keys" in reply["error"]["message"]
    good = ask(cs, server, request([Append("b", Set("b", 2))]))
    assert good["ok"]
    assert wait_for(lambda: len(seen) == 2)
    assert [json.loads(m)["version"] for m in seen] == [1, 2]
    sub.undeclare()


def setting(value: str) -> str:
    """A change request setting ``n`` to the JSON text ``value``."""
    op = '{"type": "Set", "params": {"path": {"$path": "n"}, "value": ' + value + "}}"
    return message('[{"kind": "append", "tag": "n", "op": ' + op + "}]")


def message(changes: str, v: str = str(PROTOCOL_VERSION), extra: str = "") -> str:
    return '{"v": ' + v + ', "changes": ' + changes + extra + "}"


@pytest.mark.parametrize(
    "text, found",
    [
        (message("[]", v="true"), "protocol version"),
        (message("[]", extra=', "x": 1'), "unknown keys"),
        (setting("NaN"), "NaN"),
        (setting("-Infinity"), "Infinity"),
        (setting("1e999"), "overflows"),
        (setting(str(10**30)), "64 bits"),
        (message('[{"kind": "remove", "tag": "a", "op": {}}]'), "no 'op'"),
    ],
    ids=["v-true", "unknown-key", "nan", "infinity", "overflow", "big-int", "remove-op"],
)
def test_requests_outside_the_schema_are_rejected(net, text, found):  # noqa: F811
    server, _, cs, _, _ = net
    ModelClient(cs, "test").submit([Append("a", Set("a", 1))])
    before = (server.model.operations, server.model.version)
    reply = ask(cs, server, text)
    assert not reply["ok"] and found in reply["error"]["message"]
    assert (server.model.operations, server.model.version) == before


def test_an_empty_batch_does_not_bump_the_version(net):  # noqa: F811
    server, _, cs, _, _ = net
    client = ModelClient(cs, "test")
    v = client.submit([Append("a", Set("a", 1))])
    reply = ask(cs, server, request([]))
    assert reply["ok"] and reply["version"] == v and reply["changed"] == []
    assert server.model.version == v


def test_an_old_client_is_told_to_update(net):  # noqa: F811
    server, _, cs, _, _ = net
    old = json.dumps({"v": 1, "changes": []})
    reply = ask(cs, server, old)
    assert not reply["ok"] and "too old" in reply["error"]["message"]
    assert f"version {PROTOCOL_VERSION}" in reply["error"]["message"]
    for key in (server.keys.snapshot, server.keys.history):
        answer = raw_query(cs, key, old)
        assert not answer["ok"] and "too old" in answer["error"]["message"]


def test_path_versions_see_changes_above_and_below(net):  # noqa: F811
    server, _, cs, _, _ = net
    client = ModelClient(cs, "test")
    v = client.submit([Append("r", Set("r", {"a": {"b": 1}, "c": 2}))])
    w = client.submit([Append("b", Set("r/a/b", 5))])
    assert server._versions.of(Path("r/a")) == w  # below
    assert server._versions.of(Path("r/a/b/x")) == w  # at an ancestor of it
    assert server._versions.of(Path("r/c")) == v
