"""The model client: mirrors a model (or a subtree) from a server.

A late joiner subscribes first, then asks for a snapshot with its version and applies
only the updates newer than it — no gap, no duplicate, in order.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from typing import Any

from ..errors import KineverseError
from ..model import (
    DEFAULT_REGISTRY,
    Change,
    Model,
    Path,
    PathLike,
    Registry,
    tree_get,
    tree_remove,
    tree_set,
)
from ._protocol import PROTOCOL_VERSION, Keys, encode_changes, parse

__all__ = ["ModelClient"]


def _set(tree: dict, path: Path, value: Any) -> dict:
    if value is _DELETED:
        try:
            return tree_remove(tree, path)
        except KineverseError:
            return tree
    return tree_set(tree, path, value)


_DELETED = object()


class ModelClient:
    """Mirrors ``root`` of the model served under ``kineverse/<world>``."""

    def __init__(
        self,
        session: Any,
        world: str = "default",
        *,
        root: PathLike = "",
        registry: Registry = DEFAULT_REGISTRY,
        timeout: float = 5.0,
    ) -> None:
        self.session = session
        self.keys = Keys(world)
        self.root = Path(root)
        self.registry = registry
        self.timeout = timeout
        self.version = -1
        self._snapshot_version = -1
        self._data: dict[str, Any] = {}
        self._lock = threading.Lock()
        self._pending: list[dict] | None = []
        self._callbacks: list[tuple[Path, Callable[[Path], Any]]] = []
        keys = [self.keys.subtree(self.root)]
        if self.root:
            keys.append(self.keys.model(self.root))
        self._subscribers = [session.declare_subscriber(k, self._on_update) for k in keys]
        #: True while the server's liveliness token is seen.
        self.connected = False
        self.resync()
        self.connected = True
        self._liveliness = session.liveliness().declare_subscriber(
            self.keys.alive, self._on_liveliness, history=True
        )

    # -- synchronisation -----------------------------------------------------------------------
    def resync(self) -> None:
        """Take a fresh snapshot, then the updates after it."""
        with self._lock:
            self._pending = []
        reply = self._query(self.keys.snapshot, {"v": PROTOCOL_VERSION, "root": str(self.root)})
        snap = reply.get("snapshot")
        data = Model.read_snapshot(snap, registry=self.registry) if snap else None
        with self._lock:
            self.version = self._snapshot_version = int(reply["version"])
            tree: dict[str, Any] = {}
            if data is not None:
                tree = _build(self.root, data)
            self._data = tree
            pending, self._pending = self._pending or [], None
            for doc in sorted(pending, key=lambda d: d["version"]):
                self._apply(doc)

    def _on_liveliness(self, sample: Any) -> None:
        import zenoh

        if sample.kind == zenoh.SampleKind.DELETE:
            self.connected = False  # the server is gone: keep the mirror, wait for it
        elif not self.connected:
            # back (e.g. restarted from its journal): resynchronise outside Zenoh's thread
            threading.Thread(target=self._reconnect, daemon=True).start()

    def _reconnect(self) -> None:
        try:
            self.resync()
            self.connected = True
        except Exception:  # a background thread: the next liveliness change
            pass  # (the server coming back) tries again; a closed session ends it

    def _on_update(self, sample: Any) -> None:
        try:
            doc = parse(sample.payload.to_bytes())
        except Exception:
            return  # not ours or malformed: ignore, the server's snapshot stays the truth
        with self._lock:
            if self._pending is not None:
                self._pending.append(doc)
                return
            self._apply(doc)

    def _apply(self, doc: dict) -> None:
        if doc["version"] <= self._snapshot_version:
            return  # already in the snapshot
        path = Path(doc["path"])
        value = (
            _DELETED
            if doc.get("deleted")
            else Model.read_snapshot(doc["snapshot"], registry=self.registry)
        )
        self._data = _set(self._data, path, value)
        self.version = max(self.version, int(doc["version"]))
        for registered, callback in list(self._callbacks):
            if registered.overlaps(path):
                callback(path)

    def _query(self, key: str, doc: dict) -> dict:
        """Ask the server; retried until ``timeout`` (its queryables may still be on their
        way to this session, e.g. right after it started)."""
        payload = json.dumps(doc)
        deadline = time.monotonic() + self.timeout
        while True:
            remaining = max(0.05, deadline - time.monotonic())
            for r in self.session.get(key, payload=payload, timeout=remaining):
                if r.ok is not None:
                    answer = parse(r.ok.payload.to_bytes())
                    if not answer.get("ok"):
                        err = answer.get("error", {})
                        raise KineverseError(f"server: {err.get('type')}: {err.get('message')}")
                    return answer
            if time.monotonic() >= deadline:
                raise KineverseError(
                    f"no server answered {key} within {self.timeout} s; "
                    "is `kineverse serve` running and reachable?"
                )
            time.sleep(0.05)

    # -- use -----------------------------------------------------------------------------------
    def get(self, path: PathLike) -> Any:
        with self._lock:
            return tree_get(self._data, Path(path))

    @property
    def data(self) -> dict[str, Any]:
        return self._data

    def on_path(self, path: PathLike, callback: Callable[[Path], Any]) -> None:
        """Call ``callback(changed_path)`` for updates at, below or above ``path``."""
        self._callbacks.append((Path(path), callback))

    def submit(self, changes: list[Change]) -> int:
        """Send a batch to the server; returns the model version it produced."""
        reply = self._query(self.keys.change, encode_changes(changes, self.registry))
        return int(reply["version"])

    def close(self) -> None:
        for s in self._subscribers:
            s.undeclare()
        self._liveliness.undeclare()


def _build(root: Path, data: Any) -> dict[str, Any]:
    """A tree holding ``data`` at ``root`` (with plain dicts for the ancestors)."""
    if not root:
        return data if isinstance(data, dict) else {}
    tree: dict[str, Any] = {}
    node = tree
    for part in root[:-1]:
        node[part] = {}
        node = node[part]
    node[root[-1]] = data
    return tree
