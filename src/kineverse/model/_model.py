"""The articulation model: data tree, constraints, events and operation history in one."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any

from .. import math as km
from ..errors import SerializationError
from ._codec import Decoder, Encoder, gc_paused
from ._constraint import Constraint, ConstraintIndex, find_constraints
from ._events import Events, Handle, OperationEvent
from ._history import (
    Append,
    Change,
    ChangeStats,
    Delete,
    History,
    InsertAfter,
    InsertBefore,
    Replace,
    dependencies,
)
from ._operation import Operation
from ._path import Path, PathLike
from ._registry import DEFAULT_REGISTRY, Registry
from ._tree import MISSING, get, iter_paths, lookup

__all__ = ["MODEL_FORMAT", "SNAPSHOT_FORMAT", "Checkpoint", "Model", "save_sequence"]

MODEL_FORMAT = "kineverse.model"
SNAPSHOT_FORMAT = "kineverse.snapshot"
_VERSION = 1


class Checkpoint:
    """What :meth:`Model.rollback` restores: the history, the version and the queued
    events of the moment :meth:`Model.checkpoint` was called."""

    __slots__ = ("events", "history", "version")

    def __init__(self, history: dict[str, Any], version: int, events: tuple[Any, ...]):
        self.history, self.version, self.events = history, version, events


class Model:
    """An articulation model built from a sequence of tagged operations.

    Invariant: after every accepted change the model equals a replay of its operation
    sequence from the empty model; a rejected change (:class:`~kineverse.errors.HistoryError`)
    leaves it exactly as it was. ``stats`` tells what the last change re-ran.

    Stored values are treated as immutable: never mutate what :meth:`get` returns, write
    through operations instead.
    """

    def __init__(self, *, registry: Registry = DEFAULT_REGISTRY) -> None:
        self.registry = registry
        self._history = History()
        self._constraints = ConstraintIndex()
        self._events = Events()
        self._batch: list[Change] | None = None
        #: Incremented by every accepted change.
        self.version = 0

    # -- changing the history ------------------------------------------------------------------
    def change(self, changes: Iterable[Change], *, deadline: float | None = None) -> ChangeStats:
        """Apply a batch of changes atomically (all or nothing).

        ``deadline`` (a ``time.monotonic()`` value): the batch is abandoned, and nothing
        changes, at the first operation boundary after it (a server's ``batch_seconds``);
        it is not checked inside :meth:`batch`, whose changes are applied at its end.

        Raises:
            HistoryError: naming the operation, tag and path at fault; nothing changed.
            LimitError: ``deadline`` passed before the last operation ran; nothing changed.
        """
        changes = list(changes)
        if self._batch is not None:
            self._batch.extend(changes)
            return self._history.stats
        old_state = self._history.state
        changed, op_events = self._history.change(changes, deadline)
        self.version += 1
        touched = self._update_constraints(old_state, changed)
        self._events.queue(changed, touched, op_events)
        return self._history.stats

    def checkpoint(self) -> Checkpoint:
        """A point to :meth:`rollback` to: accepted changes after it can be undone (a
        server applies a batch, then encodes and journals it, and undoes it if that fails).
        Cheap: the history's states are persistent and a change replaces, never mutates,
        the history's fields."""
        return Checkpoint(dict(vars(self._history)), self.version, self._events.saved())

    def rollback(self, checkpoint: Checkpoint) -> None:
        """Undo every change since ``checkpoint`` (data, sequence, constraints, version,
        queued events): the model is exactly as it was then."""
        changed = self._events.pending_paths  # every path changed since (and some before)
        state = self._history.state
        vars(self._history).clear()
        vars(self._history).update(checkpoint.history)
        self._update_constraints(state, set(changed))
        self.version = checkpoint.version
        self._events.restore(checkpoint.events)

    @property
    def pending_paths(self) -> frozenset[Path]:
        """The paths changed since the last :meth:`dispatch_events`."""
        return self._events.pending_paths

    def append(self, tag: str, op: Operation) -> ChangeStats:
        return self.change([Append(tag, op)])

    def insert_before(self, ref: str, tag: str, op: Operation) -> ChangeStats:
        return self.change([InsertBefore(ref, tag, op)])

    def insert_after(self, ref: str, tag: str, op: Operation) -> ChangeStats:
        return self.change([InsertAfter(ref, tag, op)])

    def replace(self, tag: str, op: Operation) -> ChangeStats:
        return self.change([Replace(tag, op)])

    def remove(self, tag: str) -> ChangeStats:
        return self.change([Delete(tag)])

    @contextlib.contextmanager
    def batch(self) -> Iterator[list[Change]]:
        """Collect the changes made inside the block and apply them as one atomic batch.

        If the block raises, nothing is applied.
        """
        if self._batch is not None:
            raise RuntimeError("batches do not nest")
        pending: list[Change] = []
        self._batch = pending
        try:
            yield pending
        except BaseException:
            self._batch = None
            raise
        self._batch = None
        self.change(pending)

    @property
    def stats(self) -> ChangeStats:
        """Statistics of the last accepted change."""
        return self._history.stats

    @property
    def operations(self) -> list[tuple[str, Operation]]:
        """The (tag, operation) sequence."""
        return self._history.sequence

    @property
    def tags(self) -> list[str]:
        return [t for t, _ in self._history.sequence]

    def operation(self, tag: str) -> Operation:
        for t, op in self._history.sequence:
            if t == tag:
                return op
        raise KeyError(f"no operation tagged {tag!r}")

    # -- data ----------------------------------------------------------------------------------
    @property
    def data(self) -> Mapping[str, Any]:
        """The root of the data tree (read only)."""
        return self._history.state

    def get(self, path: PathLike) -> Any:
        """The value at ``path``; raises PathError naming the missing part."""
        return get(self._history.state, Path(path))

    def __getitem__(self, path: PathLike) -> Any:
        return self.get(path)

    def has(self, path: PathLike) -> bool:
        return lookup(self._history.state, Path(path)) is not MISSING

    def __contains__(self, path: object) -> bool:
        return isinstance(path, (str, tuple)) and self.has(path)

    def paths(self, root: PathLike = "", depth: int | None = None) -> list[Path]:
        """The paths below ``root`` (excluded) down to ``depth`` levels (None: all)."""
        return list(iter_paths(self._history.state, Path(root), depth))

    # -- constraints ---------------------------------------------------------------------------
    @property
    def constraints(self) -> dict[Path, Constraint]:
        """Every constraint in the model, by the path it is stored at."""
        return dict(self._constraints.items())

    def constraints_affecting(self, symbols: Iterable[km.Symbol]) -> dict[Path, Constraint]:
        """The constraints whose lower bound, upper bound or expression mention ``symbols``."""
        return self._constraints.affecting(symbols)

    def bounds(self, symbol: km.Symbol) -> tuple[float, float]:
        """The tightest constant bounds on ``symbol`` itself, (−inf, inf) if none.

        ``bounds(Position(j))`` are position limits, ``bounds(Velocity(j))`` velocity limits.
        """
        return self._constraints.bounds(symbol)

    def _update_constraints(self, old_state: Any, changed: set[Path]) -> set[km.Symbol]:
        # the topmost changed paths: none of their ancestors changed (O(depth) each)
        roots = [p for p in changed if not any(p[:i] in changed for i in range(len(p)))]
        touched: set[km.Symbol] = set()
        for root in roots:
            for path, c in find_constraints(lookup(old_state, root), root):
                self._constraints.discard(path)
                touched |= c.symbols
            for path, c in find_constraints(lookup(self._history.state, root), root):
                self._constraints.add(path, c)
                touched |= c.symbols
        return touched

    # -- events --------------------------------------------------------------------------------
    def on_path(self, path: PathLike, callback: Callable[[frozenset[Path]], Any]) -> Handle:
        """Call ``callback(changed_paths)`` on changes at, below or above ``path``."""
        return self._events.on_path(Path(path), callback)

    def on_constraints(
        self, symbols: Iterable[km.Symbol], callback: Callable[[dict[Path, Constraint]], Any]
    ) -> Handle:
        """Call ``callback(constraints_affecting(symbols))`` when that set changes."""
        symbols = frozenset(symbols)
        return self._events.on_constraints(
            symbols, lambda _touched: callback(self.constraints_affecting(symbols))
        )

    def on_operations(
        self, pattern: str, callback: Callable[[list[OperationEvent]], Any]
    ) -> Handle:
        """Call ``callback(events)`` when operations whose tag matches ``pattern`` (fnmatch
        syntax, e.g. ``"create pr2/*"``) are added, replaced or removed."""
        return self._events.on_operations(pattern, callback)

    def dispatch_events(self) -> int:
        """Deliver the changes queued since the last dispatch; returns the callbacks called."""
        return self._events.dispatch()

    # -- persistence ---------------------------------------------------------------------------
    def dependencies(self, paths: Iterable[PathLike]) -> list[str]:
        """Tags of the operations the values at ``paths`` depend on, in order."""
        return dependencies(self._history.sequence, [Path(p) for p in paths])

    def save(self, *, paths: Iterable[PathLike] | None = None) -> dict[str, Any]:
        """The operation sequence (or only what ``paths`` depend on) as a JSON-ready dict."""
        return save_sequence(self._history.sequence, self.registry, paths=paths)

    @classmethod
    def load(cls, doc: Mapping[str, Any], *, registry: Registry = DEFAULT_REGISTRY) -> Model:
        """Rebuild a model from :meth:`save` output; only registered types are constructed.

        Raises:
            SerializationError: for a malformed document or unknown names.
            HistoryError: if the operation sequence itself is invalid.
        """
        _check_header(doc, MODEL_FORMAT)
        with gc_paused():
            return cls._load(doc, registry)

    @classmethod
    def _load(cls, doc: Mapping[str, Any], registry: Registry) -> Model:
        dec = Decoder(registry, doc.get("exprs"))
        raw = doc.get("operations")
        if not isinstance(raw, list):
            raise SerializationError("'operations' must be a list")
        changes: list[Change] = []
        for i, item in enumerate(raw):
            where = f"operations[{i}]"
            if not (
                isinstance(item, dict)
                and isinstance(item.get("tag"), str)
                and isinstance(item.get("type"), str)
                and isinstance(item.get("params"), dict)
            ):
                raise SerializationError(f"{where}: needs 'tag', 'type' and 'params'")
            op_cls = registry.get_operation(item["type"])
            params = {k: dec.decode(v, f"{where}/{k}") for k, v in item["params"].items()}
            try:
                op = op_cls(**params)
            except Exception as exc:
                raise SerializationError(f"{where} ({item['type']}): {exc}") from exc
            changes.append(Append(item["tag"], op))
        model = cls(registry=registry)
        model.change(changes)
        return model

    def snapshot(self, root: PathLike = "") -> dict[str, Any]:
        """The data at ``root`` (default: all) as JSON, stamped with the model version."""
        enc = Encoder(self.registry)
        data = enc.encode(get(self._history.state, Path(root)), str(Path(root)) or "<root>")
        return {
            "format": SNAPSHOT_FORMAT,
            "version": _VERSION,
            "model_version": self.version,
            "root": str(Path(root)),
            "data": data,
            "exprs": enc.expr_table(),
        }

    @staticmethod
    def read_snapshot(doc: Mapping[str, Any], *, registry: Registry = DEFAULT_REGISTRY) -> Any:
        """The data of a :meth:`snapshot` document."""
        _check_header(doc, SNAPSHOT_FORMAT)
        with gc_paused():
            return Decoder(registry, doc.get("exprs")).decode(doc.get("data"), "data")

    def replay(self) -> Model:
        """A fresh model built by replaying the current sequence from the empty model."""
        model = Model(registry=self.registry)
        model.change([Append(t, op) for t, op in self._history.sequence])
        return model


def save_sequence(
    sequence: list[tuple[str, Operation]],
    registry: Registry,
    *,
    paths: Iterable[PathLike] | None = None,
) -> dict[str, Any]:
    """A ``kineverse.model`` document of ``sequence`` (or of what ``paths`` depend on)."""
    if paths is not None:
        keep = set(dependencies(sequence, [Path(p) for p in paths]))
        sequence = [(t, op) for t, op in sequence if t in keep]
    enc = Encoder(registry)
    ops = [
        {
            "tag": tag,
            "type": registry.name_of_operation(type(op)),
            "params": {k: enc.encode(v, f"{tag}/{k}") for k, v in op.params().items()},
        }
        for tag, op in sequence
    ]
    return {
        "format": MODEL_FORMAT,
        "version": _VERSION,
        "operations": ops,
        "exprs": enc.expr_table(),
    }


def _check_header(doc: Any, fmt: str) -> None:
    if isinstance(doc, (str, bytes, os.PathLike)):  # a file name or its text, not the document
        raise SerializationError(
            f"not a {fmt!r} document but {type(doc).__name__} {str(doc)[:60]!r}: load takes the "
            "parsed document; for a file: Model.load(read_json(Path(file).read_bytes())) "
            "(read_json from kineverse.model)"
        )
    if not isinstance(doc, Mapping) or doc.get("format") != fmt:
        raise SerializationError(f"not a {fmt!r} document")
    if doc.get("version") != _VERSION:
        raise SerializationError(f"unsupported {fmt} version {doc.get('version')!r}")
