"""The operations mirror of a model server (:class:`OperationsClient`): it rebuilds the
model locally from the server's operation sequence: it subscribes first, then asks for
the history with its version and applies only the batches newer than it."""

from __future__ import annotations

import os
import threading
from collections.abc import Iterable, Mapping
from typing import Any

from ..errors import KineverseError
from ..model import (
    DEFAULT_REGISTRY,
    Append,
    Change,
    Delete,
    Encoder,
    Model,
    Path,
    PathLike,
    Registry,
)
from ._changes import decode_changes
from ._peer import Peer

__all__ = ["OperationsClient"]


class OperationsClient(Peer):
    """Mirrors the operation sequence of the server (all of it, or what ``paths`` depend
    on) and rebuilds the model locally in :attr:`model`, a full :class:`Model` whose
    events fire as the server's model changes.

    A batch published by the server is applied locally as it was applied there; a gap in
    the versions (a lost message) or a filtered mirror triggers a fresh history query.
    The operations' meshes are re-resolved inside this machine's package roots first
    (``packages``, ``ROS_PACKAGE_PATH``, the shipped and installed packages); the others are
    dropped (see :attr:`meshes`), so nothing built on :attr:`model` (a collision scene, a
    viewer, a simulator) reads a file a remote peer named.
    """

    def __init__(
        self,
        session: Any,
        world: str = "default",
        *,
        paths: Iterable[PathLike] | None = None,
        registry: Registry = DEFAULT_REGISTRY,
        timeout: float = 5.0,
        packages: Mapping[str, str | os.PathLike[str]] | None = None,
    ) -> None:
        super().__init__(session, world, registry, timeout, packages)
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
                self._adopt([(t, self.meshes(op, t)) for t, op in fresh.operations])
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
                changes = decode_changes(doc, self.registry)
                self.model.change([self.meshes(c, getattr(c, "tag", "")) for c in changes])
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
