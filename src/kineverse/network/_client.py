"""Clients of a model server: a data mirror (:class:`ModelClient`) and an operations
mirror that rebuilds the model locally (:class:`OperationsClient`).

Both subscribe first, then ask for a snapshot with its version and apply only the
updates newer than it — no gap, no duplicate, in order. Both watch the server's
liveliness token and resynchronise when it comes back.
"""

from __future__ import annotations

import json
import threading
import time
import uuid
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Any

import zenoh

from .. import math as km
from ..errors import KineverseError
from ..model import (
    DEFAULT_REGISTRY,
    Append,
    Change,
    Constraint,
    Delete,
    Encoder,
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
from ._protocol import (
    PROTOCOL_VERSION,
    Keys,
    decode_changes,
    decode_value,
    encode_changes,
    loads,
    parse,
)

__all__ = ["ConflictError", "ModelClient", "OperationsClient", "ServerError"]

#: every reply (the parts of a large answer share one key; Zenoh's default keeps one)
_ALL = zenoh.ConsolidationMode.NONE

#: The largest answer reassembled from parts (a malicious server cannot make a client
#: hold more).
MAX_ANSWER_CHARS = 1 << 30


class ServerError(KineverseError):
    """The server rejected a request; ``kind`` is the server's error type, ``tag`` the
    offending operation's tag (if any)."""

    def __init__(self, kind: str, message: str, tag: str | None = None) -> None:
        super().__init__(f"server: {kind}: {message}")
        self.kind, self.tag = kind, tag


class ConflictError(ServerError):
    """The server rejected a batch computed at an older version (``expected_version``):
    read again and resubmit."""


def _raise(error: Any) -> None:
    err = error if isinstance(error, dict) else {}
    kind = str(err.get("type"))
    cls = ConflictError if kind == "ConflictError" else ServerError
    raise cls(kind, str(err.get("message")), err.get("tag"))


def _answer(replies: list[Any]) -> dict[str, Any] | None:
    """The answer among a query's replies: one message, or one reassembled from the
    ``part``/``parts``/``chunk`` replies of a large one."""
    docs = [parse(r.ok.payload.to_bytes(), strict=False) for r in replies if r.ok is not None]
    if not docs:
        return None
    first = docs[0]
    if not first.get("ok") or "parts" not in first:
        return first
    count = first["parts"]
    chunks = {d.get("part"): d.get("chunk") for d in docs if d.get("version") == first["version"]}
    if type(count) is not int or set(chunks) != set(range(count)):
        raise KineverseError(f"an answer in {count} parts came incomplete ({len(chunks)} parts)")
    if not all(isinstance(c, str) for c in chunks.values()):
        raise KineverseError("an answer part has no 'chunk' text")
    text = "".join(str(chunks[i]) for i in range(count))
    if len(text) > MAX_ANSWER_CHARS:
        raise KineverseError(f"an answer of {len(text)} characters exceeds {MAX_ANSWER_CHARS}")
    doc = loads(text, strict=False)
    if not isinstance(doc, dict):
        raise KineverseError("a reassembled answer is not a JSON object")
    return doc


class _Peer:
    """What both clients share: queries with retries, submission, liveliness."""

    def __init__(self, session: Any, world: str, registry: Registry, timeout: float) -> None:
        self.session = session
        self.keys = Keys(world)
        self.registry = registry
        self.timeout = timeout
        #: The server's model version this mirror reflects.
        self.version = -1
        #: True while the server's liveliness token is seen.
        self.connected = False
        self._lock = threading.RLock()
        self._staged: list[Change] = []
        self._subscribers: list[Any] = []
        # messages held back while a snapshot or history is on its way (None: none is)
        self._pending: list[tuple[str | None, dict]] | None = []
        self._applied = threading.Condition(self._lock)
        #: The Zenoh id of the server this mirror synced with; updates from any other
        #: source are ignored (counted in :attr:`rejected`).
        self.server: str | None = None
        self.rejected = 0

    def _start(self) -> None:
        self.resync()
        self.connected = True
        self._liveliness = self.session.liveliness().declare_subscriber(
            self.keys.alive, self._on_liveliness, history=True
        )

    def resync(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def _apply(self, doc: dict) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def _receive(self, sample: Any) -> None:
        """A published message: held back while a snapshot is on its way, else applied
        if it comes from the server this mirror synced with."""
        try:
            doc = parse(sample.payload.to_bytes(), strict=False)
            if type(doc["version"]) is not int:
                return
        except Exception:
            return  # not ours or malformed: ignore, the server's snapshot stays the truth
        info = sample.source_info
        source = str(info.source_id.zid) if info is not None else None
        with self._lock:
            if self._pending is not None:
                self._pending.append((source, doc))
                return
            if source is None or source != self.server:
                self.rejected += 1
                return
            if doc.get("resync"):  # too large to publish: take a snapshot (in parts)
                self._pending = []
                self._background_resync()
                return
            self._apply(doc)

    def _adopt_pending(self, server: str | None) -> list[dict]:
        """Take the messages held back during a resync: those of ``server``, in order."""
        pending, self._pending = self._pending or [], None
        mine = [d for source, d in pending if source is not None and source == server]
        self.rejected += len(pending) - len(mine)
        if any(d.get("resync") for d in mine):
            resync_after = max(d["version"] for d in mine if d.get("resync"))
            if resync_after > self.version:
                self._pending = []
                self._background_resync()
                return []
        return sorted((d for d in mine if not d.get("resync")), key=lambda d: d["version"])

    def _on_liveliness(self, sample: Any) -> None:
        if sample.kind == zenoh.SampleKind.DELETE:
            self.connected = False  # the server is gone: keep the mirror, wait for it
        elif not self.connected:
            # back (e.g. restarted from its journal): resynchronise outside Zenoh's thread
            self._background_resync()

    def _reconnect(self) -> None:
        try:
            self.resync()
            self.connected = True
        except Exception:  # a background thread: the next liveliness change
            pass  # (the server coming back) tries again; a closed session ends it

    def _background_resync(self) -> None:
        threading.Thread(target=self._reconnect, daemon=True).start()

    def query(self, key: str, doc: dict[str, Any]) -> dict[str, Any]:
        """Ask the server; retried until ``timeout``: while no queryable answers (e.g.
        right after it started), and, for a change request (which carries an ``id`` the
        server answers retries of with the original result), after a reply timed out.

        Raises:
            ServerError: the server answered with an error (ConflictError: stale).
            KineverseError: no server answered in time.
        """
        answer, _ = self._query(key, doc)
        return answer

    def _query(self, key: str, doc: dict[str, Any]) -> tuple[dict[str, Any], str | None]:
        """The answer and the Zenoh id of the server that gave it."""
        payload = json.dumps({"v": PROTOCOL_VERSION, **doc}, allow_nan=False)
        deadline = time.monotonic() + self.timeout
        retry_taken = "id" in doc
        taken = False
        while True:
            remaining = max(0.05, deadline - time.monotonic())
            asked = time.monotonic()
            replies = list(
                self.session.get(key, payload=payload, timeout=remaining, consolidation=_ALL)
            )
            answer = _answer(replies)
            if answer is not None:
                if not answer.get("ok"):
                    _raise(answer.get("error"))
                rid = next((r.replier_id for r in replies if r.ok is not None), None)
                return answer, str(rid.zid) if rid is not None else None
            # no queryable yet returns at once: retry. A server that took the query and
            # did not answer in time is asked again only with the same request id.
            now = time.monotonic()
            taken = taken or now - asked >= 0.5 * remaining
            if now >= deadline or (taken and not retry_taken):
                again = (
                    f"; submit it again with request_id={doc['id']!r}: it is applied at most once"
                    if retry_taken
                    else ""
                )
                raise KineverseError(
                    f"a server took {key} but did not answer within {self.timeout} s (a "
                    f"change may still have been applied{again}; raise timeout= / --timeout)"
                    if taken
                    else f"no server answered {key} within {self.timeout} s; is "
                    f"`kineverse serve` running and reachable?{again}"
                )
            time.sleep(0.05)

    def _wait_reflected(self, reply: dict[str, Any]) -> None:
        if not self.wait_for(int(reply["version"])):
            self.resync()  # an update did not come: take the server's word for it

    def _notice(self, version: int, *, exact: bool = False) -> None:
        self.version = version if exact else max(self.version, version)
        self._applied.notify_all()

    def wait_for(self, version: int, timeout: float | None = None) -> bool:
        """Wait until this mirror reflects model ``version``; False on timeout."""
        with self._applied:
            return self._applied.wait_for(
                lambda: self.version >= version, self.timeout if timeout is None else timeout
            )

    # -- submitting ---------------------------------------------------------------------------
    def submit(
        self,
        changes: Iterable[Change],
        *,
        wait: bool = True,
        expected_version: int | None = None,
        expected_paths: Iterable[PathLike] | None = None,
        request_id: str | None = None,
    ) -> int:
        """Send a batch to the server, which decides its place in the order, applies it
        atomically and journals it. Returns the model version it produced; with ``wait``
        the mirror reflects it when this returns.

        The request carries an id (``request_id``, a fresh UUID if None): retried after
        a timeout, it is answered with the original result, never applied twice.
        ``expected_version``: the version the batch was computed at — it is rejected if
        the model moved on since (if ``expected_paths`` are given: if any of them, or
        what is above or below them, changed after it).

        Raises:
            ConflictError: the batch is stale (nothing changed); read again, resubmit.
            ServerError: the batch was rejected (nothing changed); ``tag`` names the call.
        """
        doc = encode_changes(list(changes), self.registry)
        doc["id"] = request_id or uuid.uuid4().hex
        if expected_version is not None:
            doc["expect"] = {"version": expected_version}
            if expected_paths is not None:
                doc["expect"]["paths"] = [str(Path(p)) for p in expected_paths]
        elif expected_paths is not None:
            raise KineverseError("expected_paths needs the expected_version they are from")
        reply = self.query(self.keys.change, doc)
        if wait:
            self._wait_reflected(reply)
        return int(reply["version"])

    def stage(self, changes: Iterable[Change]) -> None:
        """Buffer changes locally; :meth:`flush` sends them as one batch."""
        self._staged.extend(changes)

    @property
    def staged(self) -> list[Change]:
        return list(self._staged)

    def flush(self, *, wait: bool = True) -> int | None:
        """Submit the staged changes as one atomic batch (None if there are none). On a
        rejection they stay staged."""
        if not self._staged:
            return None
        version = self.submit(self._staged, wait=wait)
        self._staged = []
        return version

    @contextmanager
    def buffered(self) -> Iterator[None]:
        """``with client.buffered(): client.stage(...)`` — flushed at the end of the block,
        discarded if it raises."""
        before = len(self._staged)
        try:
            yield
        except BaseException:
            del self._staged[before:]
            raise
        self.flush()

    def close(self) -> None:
        """Stop mirroring (idempotent); the session stays open."""
        for s in self._subscribers:
            s.undeclare()
        self._subscribers = []
        if getattr(self, "_liveliness", None) is not None:
            self._liveliness.undeclare()
            self._liveliness = None


_DELETED = object()


class ModelClient(_Peer):
    """Mirrors the data at ``root`` of the model served under ``kineverse/<world>``."""

    def __init__(
        self,
        session: Any,
        world: str = "default",
        *,
        root: PathLike = "",
        registry: Registry = DEFAULT_REGISTRY,
        timeout: float = 5.0,
    ) -> None:
        super().__init__(session, world, registry, timeout)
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
        value = (
            _DELETED
            if doc.get("deleted")
            else Model.read_snapshot(doc["snapshot"], registry=self.registry)
        )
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


class OperationsClient(_Peer):
    """Mirrors the operation sequence of the server (all of it, or what ``paths`` depend
    on) and rebuilds the model locally in :attr:`model`, a full :class:`Model` whose
    events fire as the server's model changes.

    A batch published by the server is applied locally as it was applied there; a gap in
    the versions (a lost message) or a filtered mirror triggers a fresh history query.
    """

    def __init__(
        self,
        session: Any,
        world: str = "default",
        *,
        paths: Iterable[PathLike] | None = None,
        registry: Registry = DEFAULT_REGISTRY,
        timeout: float = 5.0,
    ) -> None:
        super().__init__(session, world, registry, timeout)
        self.paths = None if paths is None else [str(Path(p)) for p in paths]
        #: The locally rebuilt model (its own ``version`` counts local changes).
        self.model = Model(registry=registry)
        self._resyncing = threading.Lock()
        self._subscribers = [session.declare_subscriber(self.keys.ops, self._receive)]
        self._start()

    def resync(self) -> None:
        """Fetch the (filtered) history and bring the local model to it."""
        with self._resyncing:
            with self._lock:
                if self._pending is None:
                    self._pending = []  # messages from now on wait for the history
            request = {} if self.paths is None else {"paths": self.paths}
            reply, server = self._query(self.keys.history, request)
            fresh = Model.load(reply["model"], registry=self.registry)
            with self._lock:
                self._adopt(fresh.operations)
                self.server = server
                self._notice(int(reply["version"]), exact=True)
                for doc in self._adopt_pending(server):
                    self._apply(doc)

    def _adopt(self, sequence: list[tuple[str, Any]]) -> None:
        """Make the local sequence ``sequence``: keep the shared prefix, redo the rest."""
        mine = self.model.operations
        k = 0
        encode = self.registry.name_of_operation
        while (
            k < min(len(mine), len(sequence))
            and mine[k][0] == sequence[k][0]
            and encode(type(mine[k][1])) == encode(type(sequence[k][1]))
            and _same_params(mine[k][1], sequence[k][1], self.registry)
        ):
            k += 1
        changes: list[Change] = [Delete(t) for t, _ in mine[k:]]
        changes += [Append(t, op) for t, op in sequence[k:]]
        if changes:
            self.model.change(changes)
            self.model.dispatch_events()

    def _apply(self, doc: dict) -> None:
        version = int(doc["version"])
        if version <= self.version:
            return  # already in
        if self.paths is None and version == self.version + 1:
            try:
                self.model.change(decode_changes(doc, self.registry))
            except KineverseError:
                pass  # cannot happen if in sync; the server's history is the truth
            else:
                self._notice(version)
                self.model.dispatch_events()
                return
        # filtered: what our paths depend on may have changed anywhere; a gap: a message
        # was lost. Either way, ask for the history (once; later messages wait for it).
        if self._pending is None:
            self._pending = []
            self._background_resync()
        self._pending.append((self.server, doc))

    @property
    def operations(self) -> list[tuple[str, Any]]:
        return self.model.operations


def _same_params(a: Any, b: Any, registry: Registry) -> bool:
    """Whether two operations encode to the same document."""
    if a is b:
        return True
    ea, eb = Encoder(registry), Encoder(registry)
    pa = {k: ea.encode(v) for k, v in a.params().items()}
    pb = {k: eb.encode(v) for k, v in b.params().items()}
    return pa == pb and ea.expr_table() == eb.expr_table()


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
