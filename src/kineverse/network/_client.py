"""The data mirror of a model server (:class:`ModelClient`; the operations mirror is in
``_operations.py``, what both share in ``_peer.py``).

It subscribes first, then asks for a snapshot with its version and applies only the
updates newer than it — no gap, no duplicate, in order. It watches the server's
liveliness token and resynchronises when it comes back.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from .. import math as km
from ..errors import KineverseError
from ..model import (
    DEFAULT_REGISTRY,
    Constraint,
    Model,
    Path,
    PathLike,
    Registry,
    tree_get,
    tree_remove,
    tree_set,
)
from ..model._constraint import ConstraintIndex, find_constraints
from ..model._tree import MISSING, lookup
from ._peer import Peer
from ._protocol import decode_value

__all__ = ["ModelClient"]


_DELETED = object()


class ModelClient(Peer):
    """Mirrors the data at ``root`` of the model served under ``kineverse/<world>``.

    Meshes in the mirrored data name files inside this machine's package roots only
    (``packages``, ``ROS_PACKAGE_PATH``, the shipped and installed packages); the others
    are dropped (see :attr:`meshes`)."""

    def __init__(
        self,
        session: Any,
        world: str = "default",
        *,
        root: PathLike = "",
        registry: Registry = DEFAULT_REGISTRY,
        timeout: float = 5.0,
        packages: Mapping[str, str | os.PathLike[str]] | None = None,
    ) -> None:
        super().__init__(session, world, registry, timeout, packages)
        self.root = Path(root)
        self._snapshot_version = -1
        self._data: dict[str, Any] = {}
        self._constraints: ConstraintIndex | None = None  # built when first asked for
        self._callbacks: list[tuple[Path, Callable[[Path], Any]]] = []
        self._constraint_callbacks: list[tuple[frozenset[km.Symbol], Callable[..., Any]]] = []
        self._path_versions: dict[Path, int] = {}
        # one subscriber (``root/**`` matches ``root`` too): Zenoh delivers one
        # subscriber's samples in order, two subscribers' samples in any order
        self._subscribers = [
            session.declare_subscriber(self.keys.subtree(self.root), self._receive)
        ]
        self._start()

    def resync(self) -> None:
        """Take a fresh snapshot, then the updates after it."""
        with self._lock:
            self._pending = []
        reply, server = self._query(self.keys.snapshot, {"root": str(self.root)})
        snap = reply.get("snapshot")
        data = Model.read_snapshot(snap, registry=self.registry) if snap else None
        data = self.meshes(data, str(self.root))
        with self._lock:
            self._snapshot_version = int(reply["version"])
            self._path_versions = {}
            self._data = _build(self.root, data) if data is not None else {}
            self._constraints = None
            if self._constraint_callbacks:
                self._index()  # callbacks need to know which constraints an update touches
            self.server = server
            self._notice(self._snapshot_version, exact=True)
            for doc in self._adopt_pending(server):
                self._apply(doc)

    def _apply(self, doc: dict) -> None:
        if doc["version"] <= self._snapshot_version:
            return  # already in the snapshot
        changed = Path(doc["path"])
        if doc.get("deleted"):
            value: Any = _DELETED
        else:
            value = Model.read_snapshot(doc["snapshot"], registry=self.registry)
            value = self.meshes(value, str(changed))
        path = changed
        if len(changed) < len(self.root):  # an ancestor replaced in one piece: our part
            path = self.root
            if value is not _DELETED:
                value = lookup(value, self.root.relative_to(changed))
                value = _DELETED if value is MISSING else value
        touched: set[km.Symbol] = set()
        index = self._constraints
        if index is not None:
            for p, c in find_constraints(lookup(self._data, path), path):
                index.discard(p)
                touched |= c.symbols
        try:
            self._data = _set(self._data, path, value)
        except KineverseError:  # its parent is not in the mirror: something was missed
            self._pending = [(self.server, doc)]
            self._background_resync()
            return
        if index is not None:
            for p, c in find_constraints(lookup(self._data, path), path):
                index.add(p, c)
                touched |= c.symbols
        self._path_versions[changed] = int(doc["version"])
        self._notice(int(doc["version"]))
        covered = [Path(p) for p in doc.get("changed", [])] or [changed]
        for registered, callback in list(self._callbacks):
            for p in covered:
                if registered.overlaps(p):
                    callback(p)
        for symbols, on_constraints in list(self._constraint_callbacks):
            if symbols & touched:
                on_constraints(self._index().affecting(symbols))

    def _index(self) -> ConstraintIndex:
        """The constraint index of the mirror (built on first use, then kept current)."""
        with self._lock:
            if self._constraints is None:
                self._constraints = ConstraintIndex()
                for path, c in find_constraints(self._data, Path()):
                    self._constraints.add(path, c)
            return self._constraints

    def _reflects(self, version: int, changed: list[str]) -> bool:
        """Whether the updates of batch ``version`` (its ``changed`` paths) are here."""
        if self._snapshot_version >= version:
            return True
        seen = self._path_versions
        return all(  # an update of p or of an ancestor of p (which covers it) is here
            any(seen.get(Path(p[:n]), -1) >= version for n in range(len(p), 0, -1))
            for p in map(Path, changed)
            if self.root.overlaps(p)
        )

    def _wait_reflected(self, reply: dict[str, Any]) -> None:
        version, changed = int(reply["version"]), reply.get("changed", [])
        with self._applied:
            if self._applied.wait_for(lambda: self._reflects(version, changed), self.timeout):
                return
        self.resync()  # an update did not come: take the server's word for it

    # -- use -----------------------------------------------------------------------------------
    def get(self, path: PathLike) -> Any:
        """The mirrored value at ``path``; raises PathError naming the missing part."""
        with self._lock:
            return tree_get(self._data, Path(path))

    def has(self, path: PathLike) -> bool:
        return lookup(self._data, Path(path)) is not MISSING

    @property
    def data(self) -> dict[str, Any]:
        """The mirrored data tree (read only)."""
        return self._data

    def constraints_affecting(self, symbols: Iterable[km.Symbol]) -> dict[Path, Constraint]:
        """The mirrored constraints mentioning any of ``symbols``."""
        with self._lock:
            return self._index().affecting(symbols)

    def on_path(self, path: PathLike, callback: Callable[[Path], Any]) -> None:
        """Call ``callback(changed_path)`` for updates at, below or above ``path``."""
        self._callbacks.append((Path(path), callback))

    def on_constraints(
        self, symbols: Iterable[km.Symbol], callback: Callable[[dict[Path, Constraint]], Any]
    ) -> None:
        """Call ``callback(constraints_affecting(symbols))`` when an update touches them."""
        self._index()
        self._constraint_callbacks.append((frozenset(symbols), callback))

    def paths(self, root: PathLike = "", depth: int | None = None) -> list[Path]:
        """The server's paths below ``root`` down to ``depth`` levels (a query)."""
        reply = self.query(self.keys.paths, {"root": str(Path(root)), "depth": depth})
        return [Path(p) for p in reply["paths"]]

    def server_constraints(self, symbols: Iterable[km.Symbol] | None = None) -> dict:
        """The server's constraints affecting ``symbols`` (all if None), a query."""
        request = {} if symbols is None else {"symbols": [s.name for s in symbols]}
        found = decode_value(
            self.query(self.keys.constraints, request)["constraints"], self.registry
        )
        return {Path(p): c for p, c in found.items()}


def _set(tree: dict, path: Path, value: Any) -> dict:
    if value is _DELETED:
        try:
            return tree_remove(tree, path)
        except KineverseError:
            return tree
    return tree_set(tree, path, value)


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
