"""The server's promise: an acknowledged change survives any crash, an error reply means
nothing changed. Journal damage (torn, changed, deleted, undecodable lines) and failures
between applying and acknowledging a batch. Real Zenoh sessions on loopback."""

import logging
import os

import pytest

from kineverse.errors import KineverseError
from kineverse.model import Append, Apply, Set
from kineverse.network import ModelClient, ModelServer, ServerError
from test_network import net  # noqa: F401 - the fixture


def fill(client, n=20):
    for i in range(n):
        client.submit([Append(f"op{i}", Set(f"k{i}", i))])


def restart(server, session, journal, **kwargs):
    server.close()
    return ModelServer(session, "test", journal=journal, **kwargs)


def test_a_batch_acknowledged_after_a_torn_last_line_survives_the_next_restart(net):  # noqa: F811
    server, ss, cs, _, tmp = net
    journal = tmp / "journal.jsonl"
    fill(ModelClient(cs, "test"))
    server.close()
    raw = journal.read_bytes()
    last = raw.rstrip(b"\n").rfind(b"\n") + 1
    journal.write_bytes(raw[: last + (len(raw) - last) // 2])  # the last line cut in half
    with pytest.warns(RuntimeWarning, match="torn last line"):
        reborn = ModelServer(ss, "test", journal=journal)
    try:
        assert reborn.model.tags == [f"op{i}" for i in range(19)]
        ModelClient(cs, "test").submit([Append("after", Set("after", 1))])  # acknowledged
        # what a SIGKILL leaves: the file as written (every acknowledged line fsync'd)
        again = restart(reborn, ss, journal)
        assert again.model.tags[-1] == "after" and again.model.get("after") == 1
        again.close()
    finally:
        reborn.close()


@pytest.mark.parametrize(
    "damage, found",
    [
        (lambda lines: lines[4].replace(b"4", b"5", 1), "line 5 is corrupt.*checksum"),
        (lambda lines: None, "line 5 is corrupt.*missing"),  # line 5 deleted
        (lambda lines: lines[4][:-30] + b"\xff\xfe" + lines[4][-28:], "line 5 is corrupt"),
    ],
    ids=["changed", "deleted", "not-utf8"],
)
def test_a_damaged_middle_line_is_reported_with_file_and_line(net, damage, found):  # noqa: F811
    server, ss, _, _, tmp = net
    journal = tmp / "journal.jsonl"
    fill(ModelClient(net[2], "test"), 10)
    server.close()
    lines = journal.read_bytes().split(b"\n")
    replaced = damage(lines)
    lines[4:5] = [] if replaced is None else [replaced]
    journal.write_bytes(b"\n".join(lines))
    with pytest.raises(KineverseError, match=found) as info:
        ModelServer(ss, "test", journal=journal)
    assert str(journal) in str(info.value)


def test_recovering_starts_from_the_last_good_line_and_logs_it(net, caplog):  # noqa: F811
    server, ss, cs, _, tmp = net
    journal = tmp / "journal.jsonl"
    fill(ModelClient(cs, "test"), 10)
    server.close()
    lines = journal.read_bytes().split(b"\n")
    lines[6] = lines[6].replace(b"6", b"7", 1)
    journal.write_bytes(b"\n".join(lines))
    with caplog.at_level(logging.WARNING, logger="kineverse.network"):
        reborn = ModelServer(ss, "test", journal=journal, recover=True)
    try:
        assert reborn.model.tags == [f"op{i}" for i in range(6)]
        assert "line 7 is corrupt" in caplog.text and "6 good lines" in caplog.text
        kept = [p for p in tmp.iterdir() if ".corrupt-" in p.name]
        assert len(kept) == 1 and kept[0].read_bytes().startswith(lines[6])
        ModelClient(cs, "test").submit([Append("next", Set("next", 1))])
        again = restart(reborn, ss, journal)  # the recovered journal is whole again
        assert again.model.tags[-1] == "next" and len(again.model.tags) == 7
        again.close()
    finally:
        reborn.close()


def test_a_batch_whose_update_cannot_be_encoded_changes_nothing(net):  # noqa: F811
    server, ss, cs, _, tmp = net
    client = ModelClient(cs, "test")
    client.submit([Append("a", Set("a", 1))])
    before = (server.model.operations, server.model.data, server.model.version)
    with pytest.raises(ServerError):  # (-8) ** 0.5 is a complex number: not encodable
        client.submit([Append("c", Apply("c", "pow", (-8, 0.5)))])
    assert (server.model.operations, server.model.data, server.model.version) == before
    late = ModelClient(cs, "test")  # new clients can still join
    assert late.get("a") == 1 and not late.has("c")
    assert client.submit([Append("c", Set("c", 2))]) == before[2] + 1  # no duplicate tag
    again = restart(server, ss, tmp / "journal.jsonl")
    assert again.model.tags == ["a", "c"] and again.model.get("c") == 2
    again.close()


def test_a_failed_journal_write_changes_nothing_and_the_retry_succeeds(net, monkeypatch):  # noqa: F811
    server, ss, cs, _, tmp = net
    client = ModelClient(cs, "test", timeout=2.0)
    client.submit([Append("a", Set("a", 1))])
    before = (server.model.operations, server.model.data, server.model.version)

    def full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(ServerError, match="No space left"):
        client.submit([Append("b", Set("b", 2))])
    assert (server.model.operations, server.model.data, server.model.version) == before
    monkeypatch.undo()
    assert client.submit([Append("b", Set("b", 2))]) == before[2] + 1  # not "duplicate tag"
    again = restart(server, ss, tmp / "journal.jsonl")
    assert again.model.tags == ["a", "b"]
    again.close()


def test_a_failing_callback_of_the_servers_model_does_not_fail_a_committed_batch(net):  # noqa: F811
    server, _, cs, _, _ = net

    def broken(_paths):
        raise RuntimeError("a bug in a callback")

    server.model.on_path("a", broken)
    client = ModelClient(cs, "test")
    assert client.submit([Append("a", Set("a", 1))]) == 1  # acknowledged: it is committed
    assert server.model.get("a") == 1 and client.get("a") == 1


def test_a_rollback_restores_data_sequence_constraints_version_and_events():
    import kineverse.math as km
    from kineverse.model import Model, Path, Replace, SetConstraint

    q = km.Position("q")
    model = Model()
    model.change([Append("a", Set("a", 1)), Append("lim", SetConstraint("c", -1.0, 1.0, q))])
    model.dispatch_events()
    seen = []
    model.on_path("a", seen.append)
    before = (model.operations, model.data, model.version)
    constraints = model.constraints
    checkpoint = model.checkpoint()
    model.change([Replace("a", Set("a", 2)), Replace("lim", SetConstraint("c", -2.0, 2.0, q))])
    model.change([Append("b", Set("b", 3))])
    assert model.pending_paths >= {Path("a"), Path("b"), Path("c")}
    model.rollback(checkpoint)
    assert (model.operations, model.version) == before[::2] and model.data is before[1]
    assert {p: c for p, c in model.constraints.items()} == constraints  # the same objects
    assert model.bounds(q) == (-1.0, 1.0) and model.pending_paths == frozenset()
    assert model.dispatch_events() == 0 and not seen
