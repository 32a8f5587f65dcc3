"""Model events: callbacks on paths, on the constraints of symbols, and on operations.

Changes are queued as the history changes and delivered by :meth:`Events.dispatch`. A path
callback fires when something changes at its path, below it, or at an ancestor (which
replaces it) — at most once per dispatch, never for a sibling. Callbacks may register and
remove callbacks while being dispatched: removed ones are not called any more, new ones
first hear of later changes.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Literal

from .. import math as km
from ._path import Path

__all__ = ["Events", "Handle", "OperationEvent"]


@dataclass(frozen=True)
class OperationEvent:
    """An operation was added, replaced or removed."""

    kind: Literal["added", "replaced", "removed"]
    tag: str


class Handle:
    """A registered callback; ``remove()`` unregisters it (idempotent)."""

    __slots__ = ("_events", "active", "callback", "key", "kind")

    def __init__(self, events: Events, kind: str, key: Any, callback: Callable[..., Any]):
        self._events = events
        self.kind = kind
        self.key = key
        self.callback = callback
        self.active = True

    def remove(self) -> None:
        if self.active:
            self.active = False
            self._events._drop(self)


class Events:
    """Registrations and the queue of undelivered changes."""

    def __init__(self) -> None:
        self._paths: dict[Path, list[Handle]] = {}
        self._below: dict[Path, set[Path]] = {}  # prefix -> registered paths at/below it
        self._symbols: list[Handle] = []
        self._operations: list[Handle] = []
        self._pending_paths: set[Path] = set()
        self._pending_symbols: set[km.Symbol] = set()
        self._pending_ops: list[OperationEvent] = []

    # -- registration ------------------------------------------------------------------------------
    def on_path(self, path: Path, callback: Callable[[frozenset[Path]], Any]) -> Handle:
        handle = Handle(self, "path", path, callback)
        self._paths.setdefault(path, []).append(handle)
        for prefix in path.prefixes():
            self._below.setdefault(prefix, set()).add(path)
        return handle

    def on_constraints(
        self, symbols: Iterable[km.Symbol], callback: Callable[[frozenset[km.Symbol]], Any]
    ) -> Handle:
        handle = Handle(self, "symbols", frozenset(symbols), callback)
        self._symbols.append(handle)
        return handle

    def on_operations(
        self, pattern: str, callback: Callable[[list[OperationEvent]], Any]
    ) -> Handle:
        handle = Handle(self, "operations", pattern, callback)
        self._operations.append(handle)
        return handle

    def _drop(self, handle: Handle) -> None:
        if handle.kind == "path":
            handles = self._paths.get(handle.key, [])
            if handle in handles:
                handles.remove(handle)
            if not handles:
                self._paths.pop(handle.key, None)
                for prefix in handle.key.prefixes():
                    below = self._below.get(prefix)
                    if below is not None:
                        below.discard(handle.key)
                        if not below:
                            del self._below[prefix]
        else:
            table = self._symbols if handle.kind == "symbols" else self._operations
            if handle in table:
                table.remove(handle)

    # -- queueing ---------------------------------------------------------------------------------
    def queue(
        self,
        paths: Iterable[Path],
        symbols: Iterable[km.Symbol],
        operations: Iterable[OperationEvent],
    ) -> None:
        self._pending_paths.update(paths)
        self._pending_symbols.update(symbols)
        self._pending_ops.extend(operations)

    def saved(self) -> tuple[Any, ...]:
        """The queue as it is now, for :meth:`restore`."""
        return set(self._pending_paths), set(self._pending_symbols), list(self._pending_ops)

    def restore(self, saved: tuple[Any, ...]) -> None:
        paths, symbols, ops = saved
        self._pending_paths, self._pending_symbols, self._pending_ops = (
            set(paths),
            set(symbols),
            list(ops),
        )

    @property
    def pending_paths(self) -> frozenset[Path]:
        return frozenset(self._pending_paths)

    @property
    def pending(self) -> bool:
        return bool(self._pending_paths or self._pending_symbols or self._pending_ops)

    # -- delivery ---------------------------------------------------------------------------------
    def dispatch(self) -> int:
        """Deliver the queued changes; returns the number of callbacks called."""
        paths, symbols, ops = self._pending_paths, self._pending_symbols, self._pending_ops
        self._pending_paths, self._pending_symbols, self._pending_ops = set(), set(), []
        calls: list[tuple[Handle, Any]] = []
        hits: dict[Path, set[Path]] = {}  # registered path -> changed paths concerning it
        for changed in paths:
            for prefix in changed.prefixes():  # registrations at or above the change
                if prefix in self._paths:
                    hits.setdefault(prefix, set()).add(changed)
            for registered in self._below.get(changed, ()):  # registrations below it
                hits.setdefault(registered, set()).add(changed)
        for registered, changes in hits.items():
            frozen = frozenset(changes)
            calls.extend((h, frozen) for h in list(self._paths.get(registered, ())))
        for h in list(self._symbols):
            touched = h.key & symbols
            if touched:
                calls.append((h, frozenset(touched)))
        for h in list(self._operations):
            matching = [e for e in ops if fnmatch.fnmatchcase(e.tag, h.key)]
            if matching:
                calls.append((h, matching))
        called = 0
        for handle, argument in calls:
            if handle.active:  # removed by an earlier callback of this dispatch
                handle.callback(argument)
                called += 1
        return called
