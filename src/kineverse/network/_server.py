"""The model server: holds the model, applies change batches atomically, journals them
before acknowledging, publishes the data and operation changes and answers queries."""

from __future__ import annotations

import json
import os
import threading
import warnings
from collections.abc import Callable
from pathlib import Path as FilePath
from typing import Any

import zenoh

from .. import math as km
from ..errors import KineverseError
from ..model import DEFAULT_REGISTRY, Model, Path, Registry
from ._protocol import (
    PROTOCOL_VERSION,
    Keys,
    ProtocolError,
    decode_changes,
    encode_value,
    field,
    parse,
    strings,
)

__all__ = ["ModelServer"]

_BLOCK = zenoh.CongestionControl.BLOCK


def _error(exc: BaseException) -> str:
    return json.dumps(
        {
            "v": PROTOCOL_VERSION,
            "ok": False,
            "error": {
                "type": type(exc).__name__,
                "message": str(exc),
                "tag": getattr(exc, "tag", None),
            },
        }
    )


def _payload(query: Any) -> bytes:
    return query.payload.to_bytes() if query.payload is not None else b""


class ModelServer:
    """Serves a model under ``kineverse/<world>`` on a Zenoh ``session``.

    Every accepted batch is appended to ``journal`` (JSON lines, fsync'd) before the
    reply; on start the journal is replayed. Rejected batches change nothing and are
    answered with a typed error; the server keeps serving.
    """

    def __init__(
        self,
        session: Any,
        world: str = "default",
        *,
        journal: str | os.PathLike[str] | None = None,
        registry: Registry = DEFAULT_REGISTRY,
    ) -> None:
        self.session = session
        self.keys = Keys(world)
        self.registry = registry
        self.model = Model(registry=registry)
        self._lock = threading.Lock()
        self._journal = FilePath(journal) if journal is not None else None
        self._changed: set[Path] = set()
        self._answers: dict[tuple[int, str, str], str] = {}
        self.model.on_path("", lambda paths: self._changed.update(paths))
        if self._journal is not None and self._journal.exists():
            self._replay()
        self.model.dispatch_events()
        self._changed.clear()
        reads: dict[str, Callable[[dict[str, Any]], dict[str, Any]]] = {
            self.keys.snapshot: self._snapshot,
            self.keys.paths: self._paths,
            self.keys.constraints: self._constraints,
            self.keys.history: self._history,
        }
        self._queryables = [session.declare_queryable(self.keys.change, self._on_change)]
        self._queryables += [
            session.declare_queryable(key, self._reader(key, answer))
            for key, answer in reads.items()
        ]
        self._ops = session.declare_publisher(self.keys.ops, congestion_control=_BLOCK)
        self._token = session.liveliness().declare_token(self.keys.alive)

    def _replay(self) -> None:
        assert self._journal is not None
        lines = self._journal.read_text().splitlines()
        for number, line in enumerate(lines, start=1):
            if not line.strip():
                continue
            try:
                doc = parse(line)
            except ProtocolError as exc:
                if number == len(lines):
                    # a torn last line: written when the server died before fsync and
                    # reply, so never acknowledged — dropping it loses nothing promised
                    warnings.warn(
                        f"journal {self._journal}: ignoring a torn last line",
                        RuntimeWarning,
                        stacklevel=2,
                    )
                    break
                raise KineverseError(f"journal {self._journal} line {number}: {exc}") from exc
            self.model.change(decode_changes(doc, self.registry))

    # -- changes ------------------------------------------------------------------------------
    def _on_change(self, query: Any) -> None:
        try:
            with self._lock:
                doc = parse(_payload(query))
                self.model.change(decode_changes(doc, self.registry))
                line = json.dumps(doc, separators=(",", ":"))
                if self._journal is not None:
                    with self._journal.open("a") as f:
                        f.write(line + "\n")
                        f.flush()
                        os.fsync(f.fileno())
                self.model.dispatch_events()
                changed, self._changed = self._changed, set()
                version = self.model.version
                self._publish(changed, version)
                # the accepted batch as it was sent, stamped with the version it made
                self._ops.put(f'{{"version":{version},{line[1:]}')
            reply = {
                "v": PROTOCOL_VERSION,
                "ok": True,
                "version": version,
                "changed": sorted(map(str, changed)),
            }
            query.reply(query.key_expr, json.dumps(reply))
        except Exception as exc:  # typed errors, and never let a request take the server down
            query.reply(query.key_expr, _error(exc))

    def _publish(self, changed: set[Path], version: int) -> None:
        """One update per topmost changed path (its value holds every change below it),
        listing the changed paths it covers; parents before children."""
        tops = [p for p in changed if not any(Path(p[:n]) in changed for n in range(1, len(p)))]
        for top in sorted(tops, key=len):
            found = self.model.has(top)
            doc: dict[str, Any] = {
                "v": PROTOCOL_VERSION,
                "version": version,
                "path": str(top),
                "deleted": not found,
                "changed": sorted(str(p) for p in changed if top.is_prefix_of(p)),
            }
            if found:
                doc["snapshot"] = self.model.snapshot(top)
            # BLOCK: a burst of updates waits for the link instead of being dropped
            self.session.put(self.keys.model(top), json.dumps(doc), congestion_control=_BLOCK)

    # -- read queries -------------------------------------------------------------------------
    def _reader(self, key: str, answer: Callable[[dict[str, Any]], dict[str, Any]]) -> Any:
        """A query handler: the answer of ``answer(request)``, encoded once per model
        version and request (late joiners asking for the same snapshot share it)."""

        def handle(query: Any) -> None:
            try:
                payload = _payload(query)
                doc = parse(payload) if payload else {"v": PROTOCOL_VERSION}
                request = json.dumps(doc, sort_keys=True)
                with self._lock:
                    version = self.model.version
                    text = self._answers.get((version, key, request))
                    if text is None:
                        reply = {"v": PROTOCOL_VERSION, "ok": True, "version": version}
                        reply.update(answer(doc))
                        text = json.dumps(reply)
                        if any(k[0] != version for k in self._answers):
                            self._answers.clear()
                        if len(self._answers) < 64:
                            self._answers[(version, key, request)] = text
                query.reply(query.key_expr, text)
            except Exception as exc:
                query.reply(query.key_expr, _error(exc))

        return handle

    def _root(self, doc: dict[str, Any]) -> Path:
        return Path(field(doc, "root", str, ""))

    def _snapshot(self, doc: dict[str, Any]) -> dict[str, Any]:
        root = self._root(doc)
        snap = self.model.snapshot(root) if self.model.has(root) or not root else None
        return {"root": str(root), "snapshot": snap}

    def _paths(self, doc: dict[str, Any]) -> dict[str, Any]:
        root = self._root(doc)
        depth = field(doc, "depth", int, None)
        if depth is not None and depth < 0:
            raise ProtocolError("'depth' must be a non-negative integer")
        found = self.model.paths(root, depth) if self.model.has(root) else []
        return {"root": str(root), "paths": [str(p) for p in found]}

    def _constraints(self, doc: dict[str, Any]) -> dict[str, Any]:
        names = strings(doc, "symbols")
        if names is None:
            found = self.model.constraints
        else:
            found = self.model.constraints_affecting(km.symbol_from_name(n) for n in names)
        return {"constraints": encode_value({str(p): c for p, c in found.items()}, self.registry)}

    def _history(self, doc: dict[str, Any]) -> dict[str, Any]:
        paths = strings(doc, "paths")
        return {"model": self.model.save(paths=paths)}

    def close(self) -> None:
        """Stop serving (idempotent); the session stays open."""
        if self._queryables:
            for q in self._queryables:
                q.undeclare()
            self._ops.undeclare()
            self._token.undeclare()
            self._queryables = []
