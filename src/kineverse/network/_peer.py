"""What both clients of a model server share: queries with retries and answers in parts,
submission with request ids and ``expect``, liveliness, and taking published messages only
from the server the mirror synced with."""

from __future__ import annotations

import json
import os
import threading
import time
import uuid
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from typing import Any

import zenoh

from ..errors import KineverseError
from ..model import Change, Path, PathLike, Registry
from ._answers import answer_of, raise_error
from ._changes import encode_changes
from ._meshes import MeshGuard
from ._protocol import PROTOCOL_VERSION, Keys, parse

__all__ = ["Peer"]

#: every reply (the parts of a large answer share one key; Zenoh's default keeps one)
_ALL = zenoh.ConsolidationMode.NONE


class Peer:
    """What both clients share: queries with retries, submission, liveliness."""

    def __init__(
        self,
        session: Any,
        world: str,
        registry: Registry,
        timeout: float,
        packages: Mapping[str, str | os.PathLike[str]] | None = None,
    ) -> None:
        self.session = session
        self.keys = Keys(world)
        self.registry = registry
        self.timeout = timeout
        #: Re-resolves the meshes of what arrives inside this machine's package roots
        #: (``packages`` first); ``meshes.refused`` tells which were dropped and why.
        self.meshes = MeshGuard(packages)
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
            answer = answer_of(replies)
            if answer is not None:
                if not answer.get("ok"):
                    raise_error(answer.get("error"))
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
