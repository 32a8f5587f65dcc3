"""The model server: holds the model, applies change batches atomically, journals them
before acknowledging, publishes the data and operation changes and answers queries.

A batch goes through: parse and validate → decode (only registered types) → retried id?
answer the original result → stale (``expect``)? reject → apply on the model → encode
every message it causes (updates, operations) → journal (fsync) → commit: events,
publish, reply. A failure before the commit rolls the model back completely, so an error
reply always means nothing changed.
"""

from __future__ import annotations

import json
import logging
import os
import threading
import time
from collections import OrderedDict
from typing import Any

import zenoh

from ..errors import KineverseError, LimitError
from ..math import MAX_DEPTH
from ..model import DEFAULT_REGISTRY, Model, Path, Registry
from ._changes import decode_changes, encode_changes
from ._journal import Journal, JournalError, Record
from ._limits import Limits
from ._protocol import (
    CHANGE_KEYS,
    MAX_MESSAGE_BYTES,
    PROTOCOL_VERSION,
    Keys,
    ProtocolError,
    StaleError,
    parse,
    request_id,
)
from ._versions import PathVersions, check_expected
from ._view import READ_KEYS, View

__all__ = ["ModelServer"]

log = logging.getLogger("kineverse.network")
_BLOCK = zenoh.CongestionControl.BLOCK


def _error(exc: BaseException) -> str:
    kind = exc.kind if isinstance(exc, StaleError) else type(exc).__name__
    error = {"type": kind, "message": str(exc), "tag": getattr(exc, "tag", None)}
    if isinstance(exc, LimitError):
        error["limit"] = exc.limit
    return json.dumps({"v": PROTOCOL_VERSION, "ok": False, "error": error})


def _payload(query: Any) -> bytes:
    return query.payload.to_bytes() if query.payload is not None else b""


def _nesting(value: Any) -> int:
    """How deep JSON containers nest in ``value`` (a scalar: 0)."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict):
            item = item.values()
        elif not isinstance(item, list):
            continue
        deepest = max(deepest, depth)
        stack.extend((v, depth + 1) for v in item if isinstance(v, (dict, list)))
    return deepest


def _dumps(doc: dict[str, Any]) -> str:
    try:
        return json.dumps(doc, allow_nan=False, separators=(",", ":"))
    except ValueError as exc:  # NaN or infinity in a value: not JSON, clients reject it
        raise ProtocolError(f"a value the batch produces cannot be sent: {exc}") from None


class ModelServer:
    """Serves a model under ``kineverse/<world>`` on a Zenoh ``session``.

    Every accepted batch is appended to ``journal`` (checksummed JSON lines, fsync'd)
    before the reply; on start the journal is replayed (``recover=True``: from its last
    good line if it is corrupt). Rejected batches change nothing and are answered with a
    typed error; the server keeps serving. ``limits`` bounds what a request may cost.
    """

    def __init__(
        self,
        session: Any,
        world: str = "default",
        *,
        journal: str | os.PathLike[str] | None = None,
        recover: bool = False,
        registry: Registry = DEFAULT_REGISTRY,
        limits: Limits | None = None,
    ) -> None:
        self.session = session
        self.keys = Keys(world)
        self.registry = registry
        self.limits = limits or Limits()
        self.model = Model(registry=registry)
        self._lock = threading.Lock()  # writers only; readers use the committed view
        self._results: OrderedDict[str, str] = OrderedDict()  # request id -> reply
        self._remembered = 0  # characters in _results
        self._versions = PathVersions()
        self._journal = Journal(journal, recover=recover) if journal is not None else None
        if self._journal is not None:
            self._replay(self._journal)
        self.model.dispatch_events()
        self._view = self._commit_view()
        self._ops = session.declare_publisher(self.keys.ops, congestion_control=_BLOCK)
        self._sn = 0
        self._queryables = [session.declare_queryable(self.keys.change, self._on_change)]
        self._queryables += [
            session.declare_queryable(getattr(self.keys, name), self._reader(name))
            for name in READ_KEYS
        ]
        self._token = session.liveliness().declare_token(self.keys.alive)

    @property
    def zid(self) -> str:
        """The Zenoh id of the server's session: clients accept updates only from it."""
        return str(self.session.info.zid())

    def _replay(self, journal: Journal) -> None:
        records = journal.take()
        canonical = []
        for r in records:
            where = f"journal {journal.path} line {r.seq}"
            try:
                changes = decode_changes(r.batch, self.registry)
                self.model.change(changes)
            except KineverseError as exc:
                raise JournalError(f"{where} no longer applies: {exc}") from exc
            if not journal.legacy and self.model.version != r.version:
                raise JournalError(
                    f"{where}: version {r.version}, replay gives {self.model.version}"
                )
            changed = sorted(map(str, self.model.pending_paths))
            self.model.dispatch_events()
            self._versions.update(changed, self.model.version)
            if r.id is not None:
                self._remember(r.id, self._ok(self.model.version, changed))
            if journal.legacy:
                batch = encode_changes(changes, self.registry)
                canonical.append(Record(r.seq, None, self.model.version, changed, batch))
        if journal.legacy:
            journal.upgrade(canonical)

    def _commit_view(self) -> View:
        return View(self.model.version, self.model.data, self.model.operations, self.registry)

    # -- changes ------------------------------------------------------------------------------
    def _on_change(self, query: Any) -> None:
        try:
            doc = parse(_payload(query), CHANGE_KEYS)
            rid = request_id(doc)
            with self._lock:
                text = self._results.get(rid) if rid is not None else None
                if text is None:  # not a retry of an answered request
                    text = self._change(doc, rid)
        except Exception as exc:  # typed errors, and never let a request take the server down
            text = _error(exc)
        query.reply(query.key_expr, text)
        query.drop()  # finalize now: a logged traceback may keep the object (and the
        # client's get, waiting for the end of the replies) alive

    def _change(self, doc: dict[str, Any], rid: str | None) -> str:
        changes = decode_changes(doc, self.registry, max_changes=self.limits.batch_changes)
        check_expected(doc.get("expect"), self.model.version, self._versions)
        if not changes:  # nothing to do: no new version, nothing journalled or published
            return self._remember(rid, self._ok(self.model.version, []))
        batch = encode_changes(changes, self.registry)  # what is sent on: rebuilt, validated
        checkpoint = self.model.checkpoint()
        started = time.monotonic()
        try:
            self.model.change(changes, deadline=started + self.limits.batch_seconds)
            took = time.monotonic() - started
            if took > self.limits.batch_seconds:
                raise LimitError(
                    f"the batch took {took:.1f} s to apply, more than the limit of "
                    f"{self.limits.batch_seconds} s (batch_seconds); split it",
                    limit="batch_seconds",
                    value=took,
                )
            version = self.model.version
            changed = sorted(map(str, self.model.pending_paths))
            messages = self._updates(changed, version)
            ops = _dumps({"v": PROTOCOL_VERSION, "version": version, **batch})
            if len(ops) > MAX_MESSAGE_BYTES:
                ops = _dumps({"v": PROTOCOL_VERSION, "version": version, "resync": True})
            if self._journal is not None:
                seq = self._journal.next_seq
                self._journal.append(Record(seq, rid, version, changed, batch))
        except BaseException:
            self.model.rollback(checkpoint)
            raise
        # committed: from here on the batch is acknowledged
        try:
            self.model.dispatch_events()
        except Exception:  # a callback of the server's model: its fault, not the batch's
            log.exception("a model callback failed at version %d", version)
        self._versions.update(changed, version)
        self._view = self._commit_view()
        self._publish(messages, ops)
        return self._remember(rid, self._ok(version, changed))

    def _ok(self, version: int, changed: list[str]) -> str:
        return json.dumps(
            {"v": PROTOCOL_VERSION, "ok": True, "version": version, "changed": changed}
        )

    def _remember(self, rid: str | None, text: str) -> str:
        if rid is not None:
            old = self._results.pop(rid, None)
            self._remembered -= len(old) if old is not None else 0
            self._results[rid] = text
            self._remembered += len(text)
            limits = self.limits
            while len(self._results) > limits.remembered_ids or (
                self._remembered > limits.remembered_chars and len(self._results) > 1
            ):
                self._remembered -= len(self._results.popitem(last=False)[1])
        return text

    def _updates(self, changed: list[str], version: int) -> list[tuple[str, str]]:
        """The (key, message) of one update per topmost changed path (its value holds
        every change below it), listing the changed paths it covers; parents first. An
        update over the message limit tells clients to take a snapshot instead."""
        paths = [Path(p) for p in changed]
        known = set(paths)
        tops = [p for p in paths if not any(Path(p[:n]) in known for n in range(1, len(p)))]
        out = []
        for top in sorted(tops, key=len):
            found = self.model.has(top)
            doc: dict[str, Any] = {
                "v": PROTOCOL_VERSION,
                "version": version,
                "path": str(top),
                "deleted": not found,
                "changed": [str(p) for p in paths if top.is_prefix_of(p)],
            }
            if found:
                snapshot = self.model.snapshot(top)
                self._check_depth(top, snapshot["data"])
                text = _dumps({**doc, "snapshot": snapshot})
                if len(text) > MAX_MESSAGE_BYTES:
                    text = _dumps({**doc, "resync": True})
            else:
                text = _dumps(doc)
            out.append((self.keys.model(top), text))
        return out

    def _check_depth(self, top: Path, data: Any) -> None:
        """A new client decodes the root snapshot, nested at most MAX_DEPTH deep: a batch
        nesting the data deeper (through a deep path) would make the world unjoinable.
        Each container above ``top`` adds at most 3 levels; only a possibly deep update
        costs the root snapshot's exact check."""
        if 3 * len(top) + _nesting(data) <= MAX_DEPTH:
            return
        if _nesting(self.model.snapshot()["data"]) > MAX_DEPTH:
            raise LimitError(
                f"the batch nests the model's data (at {top}) deeper than MAX_DEPTH = "
                f"{MAX_DEPTH} levels, which no client could read; store it flatter",
                limit="MAX_DEPTH",
                value=str(top),
            )

    def _publish(self, updates: list[tuple[str, str]], ops: str) -> None:
        try:
            for key, text in updates:  # BLOCK: a burst waits for the link, is not dropped
                self.session.put(key, text, congestion_control=_BLOCK, source_info=self._source())
            self._ops.put(ops, source_info=self._source())
        except Exception:  # committed already: clients that miss it resync on their timeout
            log.exception("publishing version %d failed", self.model.version)

    def _source(self) -> zenoh.SourceInfo:
        self._sn += 1
        return zenoh.SourceInfo(self._ops.id, self._sn)

    # -- read queries -------------------------------------------------------------------------
    def _reader(self, name: str) -> Any:
        keys, make = READ_KEYS[name], getattr(View, name)

        def handle(query: Any) -> None:
            try:
                payload = _payload(query)
                doc = parse(payload, keys) if payload else {"v": PROTOCOL_VERSION}
                texts = self._view.answer(name, doc, make)
            except Exception as exc:
                texts = [_error(exc)]
            for text in texts:
                query.reply(query.key_expr, text)
            query.drop()

        return handle

    def close(self) -> None:
        """Stop serving (idempotent); the session stays open."""
        if self._queryables:
            for q in self._queryables:
                q.undeclare()
            self._ops.undeclare()
            self._token.undeclare()
            self._queryables = []
            if self._journal is not None:
                self._journal.close()
