"""The model server: holds the model, applies change batches atomically, journals them
before acknowledging, publishes the data changes and answers snapshot queries."""

from __future__ import annotations

import json
import os
import threading
import warnings
from pathlib import Path as FilePath
from typing import Any

from ..errors import KineverseError
from ..model import DEFAULT_REGISTRY, Model, Path, Registry
from ._protocol import PROTOCOL_VERSION, Keys, ProtocolError, decode_changes, parse

__all__ = ["ModelServer"]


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
        self._snapshots: dict[tuple[int, Path], str] = {}
        self.model.on_path("", lambda paths: self._changed.update(paths))
        if self._journal is not None and self._journal.exists():
            self._replay()
        self.model.dispatch_events()
        self._changed.clear()
        self._queryables = [
            session.declare_queryable(self.keys.change, self._on_change),
            session.declare_queryable(self.keys.snapshot, self._on_snapshot),
        ]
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

    # -- handlers -----------------------------------------------------------------------------
    def _on_change(self, query: Any) -> None:
        try:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            with self._lock:
                doc = parse(payload)
                self.model.change(decode_changes(doc, self.registry))
                if self._journal is not None:
                    with self._journal.open("a") as f:
                        f.write(json.dumps(doc, separators=(",", ":")) + "\n")
                        f.flush()
                        os.fsync(f.fileno())
                self.model.dispatch_events()
                changed, self._changed = self._changed, set()
                version = self.model.version
                self._publish(changed, version)
            query.reply(
                query.key_expr, json.dumps({"v": PROTOCOL_VERSION, "ok": True, "version": version})
            )
        except (KineverseError, ProtocolError) as exc:
            query.reply(query.key_expr, _error(exc))
        except Exception as exc:  # never let a bad request take the server down
            query.reply(query.key_expr, _error(exc))

    def _publish(self, changed: set[Path], version: int) -> None:
        for path in sorted(changed, key=len):  # parents before children
            found = self.model.has(path)
            doc: dict[str, Any] = {
                "v": PROTOCOL_VERSION,
                "version": version,
                "path": str(path),
                "deleted": not found,
            }
            if found:
                doc["snapshot"] = self.model.snapshot(path)
            self.session.put(self.keys.model(path), json.dumps(doc))

    def _on_snapshot(self, query: Any) -> None:
        try:
            payload = query.payload.to_bytes() if query.payload is not None else b"{}"
            doc: dict[str, Any] = parse(payload) if payload else {"v": PROTOCOL_VERSION}
            root = Path(str(doc.get("root", "")))
            with self._lock:
                key = (self.model.version, root)
                text = self._snapshots.get(key)
                if text is None:  # encoded once per model version and root
                    snap = self.model.snapshot(root) if self.model.has(root) or not root else None
                    text = json.dumps(
                        {
                            "v": PROTOCOL_VERSION,
                            "ok": True,
                            "version": self.model.version,
                            "root": str(root),
                            "snapshot": snap,
                        }
                    )
                    self._snapshots = {
                        k: v for k, v in self._snapshots.items() if k[0] == self.model.version
                    }
                    self._snapshots[key] = text
            query.reply(query.key_expr, text)
        except Exception as exc:
            query.reply(query.key_expr, _error(exc))

    def close(self) -> None:
        """Stop serving (idempotent); the session stays open."""
        if self._queryables:
            for q in self._queryables:
                q.undeclare()
            self._token.undeclare()
            self._queryables = []
