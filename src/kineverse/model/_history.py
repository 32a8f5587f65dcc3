"""The operation history and its incremental rebuild.

The model is the result of applying the tagged operation sequence to the empty tree. The
history keeps, for each position, the tree after that operation (a persistent tree, so
consecutive versions share everything they do not change) and, for each operation, the
values it read and wrote when it last ran.

A change rebuilds from the first position it touches. Each later operation is **re-run**
only if a value it reads differs (by identity; unchanged subtrees keep their identity)
from what it read last time; otherwise its recorded writes are **re-applied** to the new
state, which costs a few dictionary copies and never calls the operation. Hence the
invariant — the model equals a replay of the current sequence from the empty model, each
operation reading the state at its own position — holds by construction, while only the
operations that depend on the change, transitively, are executed.

A change is computed on copies and committed only if every operation succeeds, so a
rejected change leaves the history exactly as it was.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import HistoryError, KineverseError, LimitError, OperationError, PathError
from ._events import OperationEvent
from ._operation import Operation
from ._path import Path
from ._tree import MISSING, lookup, set_owned

__all__ = [
    "Append",
    "Change",
    "ChangeStats",
    "Delete",
    "History",
    "InsertAfter",
    "InsertBefore",
    "Replace",
]


@dataclass(frozen=True)
class Append:
    """Append ``op`` under a new ``tag``."""

    tag: str
    op: Operation


@dataclass(frozen=True)
class InsertBefore:
    """Insert ``op`` under a new ``tag`` right before the operation tagged ``ref``."""

    ref: str
    tag: str
    op: Operation


@dataclass(frozen=True)
class InsertAfter:
    """Insert ``op`` under a new ``tag`` right after the operation tagged ``ref``."""

    ref: str
    tag: str
    op: Operation


@dataclass(frozen=True)
class Replace:
    """Replace the operation of ``tag`` by ``op`` (at the same position)."""

    tag: str
    op: Operation


@dataclass(frozen=True)
class Delete:
    """Remove the operation tagged ``tag``."""

    tag: str


Change = Append | InsertBefore | InsertAfter | Replace | Delete


@dataclass(frozen=True)
class ChangeStats:
    """What the last accepted change cost."""

    rerun: int  #: operations executed
    reused: int  #: operations whose recorded result was re-applied without running
    rerun_tags: tuple[str, ...]  #: tags of the executed operations, in order
    start: int  #: first position rebuilt


@dataclass
class _Entry:
    tag: str
    op: Operation
    reads: tuple[Path, ...]
    inputs: tuple[Any, ...]
    outputs: dict[Path, Any]


_SIMPLE = (int, str, bool, type(None))
_NO_CHECK = Operation.check  # the default precondition: none
#: Every CHECKPOINT-th state is kept (and the last); the others are rebuilt from the one
#: before by re-applying recorded writes when a change starts there. Between checkpoints
#: writes mutate the containers they copied themselves, so a batch of n sibling writes
#: (a URDF's links) costs O(n) and memory holds n/CHECKPOINT copies of big dicts, not n.
CHECKPOINT = 256
_EMPTY: dict[str, Any] = {}  # the empty model; never mutated (writes copy)


def _same(a: Any, b: Any) -> bool:
    """The same value for reuse: identical, or equal plain data of one type; floats
    compare bitwise (0.0 and −0.0 differ — atan2 tells them apart —, NaN equals NaN)."""
    if a is b:
        return True
    kind = type(a)
    if kind is not type(b):
        return False
    if kind is float:
        return (a == b and math.copysign(1.0, a) == math.copysign(1.0, b)) or (a != a and b != b)
    return kind in _SIMPLE and a == b


def _same_tree(a: Any, b: Any) -> bool:
    """:func:`_same`, looking into containers whose identity differs: re-applying a write
    copies the containers above it, which changes nothing. Costs only the differing spine
    (unchanged subtrees keep their identity)."""
    if _same(a, b):
        return True
    kind = type(a)
    if kind is not type(b):
        return False
    if kind is dict:
        return a.keys() == b.keys() and all(_same_tree(v, b[k]) for k, v in a.items())
    if kind in (list, tuple):
        return len(a) == len(b) and all(_same_tree(u, v) for u, v in zip(a, b, strict=True))
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        return all(
            _same_tree(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a)
        )
    return False


def _check_tag(tag: Any) -> str:
    if not isinstance(tag, str) or not tag:
        raise HistoryError(f"tags must be non-empty strings, got {tag!r}", tag=tag)
    return tag


def plan(
    sequence: Sequence[tuple[str, Operation]],
    changes: Iterable[Change],
    tags: set[str] | None = None,
    deadline: float | None = None,
) -> tuple[list[tuple[str, Operation]], set[str], int]:
    """The sequence after ``changes`` (applied in order), its tag set and the first
    position that differs from ``sequence``; validates tags and references. ``tags``: the
    tags of ``sequence`` if the caller has them; ``deadline``: see :meth:`History.change`."""
    seq = list(sequence)
    first = len(seq)
    tags = {t for t, _ in seq} if tags is None else set(tags)
    order: list[str] | None = None  # tags in sequence order, built on first lookup

    def position(tag: str, role: str) -> int:
        nonlocal order
        if tag not in tags:
            raise HistoryError(f"{role}: unknown tag {tag!r}", tag=tag)
        if order is None:
            order = [t for t, _ in seq]
        return order.index(tag)

    def new(tag: str, op: Any, role: str) -> None:
        _check_tag(tag)
        if tag in tags:
            raise HistoryError(f"{role}: duplicate tag {tag!r}", tag=tag)
        if not isinstance(op, Operation):
            raise HistoryError(f"{role} {tag!r}: {op!r} is not an Operation", tag=tag)

    for count, change in enumerate(changes):
        if deadline is not None and not count % 1024 and time.monotonic() > deadline:
            _overdue(f"while checking its changes, at change {count}", change)
        if isinstance(change, Append):
            new(change.tag, change.op, "append")
            first = min(first, len(seq))
            seq.append((change.tag, change.op))
            if order is not None:
                order.append(change.tag)
            tags.add(change.tag)
        elif isinstance(change, (InsertBefore, InsertAfter)):
            role = "insert before" if isinstance(change, InsertBefore) else "insert after"
            at = position(change.ref, f"{role} {change.ref!r}")
            new(change.tag, change.op, role)
            at = at if isinstance(change, InsertBefore) else at + 1
            first = min(first, at)
            seq.insert(at, (change.tag, change.op))
            assert order is not None
            order.insert(at, change.tag)
            tags.add(change.tag)
        elif isinstance(change, Replace):
            at = position(change.tag, "replace")
            if not isinstance(change.op, Operation):
                raise HistoryError(
                    f"replace {change.tag!r}: {change.op!r} is not an Operation", tag=change.tag
                )
            seq[at] = (change.tag, change.op)
            first = min(first, at)
        elif isinstance(change, Delete):
            at = position(change.tag, "remove")
            seq.pop(at)
            first = min(first, at)
            assert order is not None
            order.pop(at)
            tags.discard(change.tag)
        else:
            raise HistoryError(f"unknown change {change!r}")
    return seq, tags, first


class History:
    """The tagged operation sequence with per-position states (see the module docs)."""

    def __init__(self) -> None:
        self._entries: list[_Entry] = []
        self._states: list[dict[str, Any] | None] = []  # kept states, None in between
        self._sequence: list[tuple[str, Operation]] = []
        self._tags: set[str] = set()
        self.stats = ChangeStats(0, 0, (), 0)

    @property
    def state(self) -> dict[str, Any]:
        """The current data tree (the state after the last operation)."""
        last = self._states[-1] if self._states else _EMPTY
        assert last is not None  # the last state is always kept
        return last

    @property
    def sequence(self) -> list[tuple[str, Operation]]:
        return list(self._sequence)

    def __len__(self) -> int:
        return len(self._entries)

    def change(
        self, changes: Iterable[Change], deadline: float | None = None
    ) -> tuple[set[Path], list[OperationEvent]]:
        """Apply ``changes`` atomically; returns the changed paths and operation events.

        The bookkeeping outside the re-run part is list slicing (no per-operation Python
        work), so appending to a long history costs what the new operations cost.
        ``deadline`` (a ``time.monotonic()`` value): the change is abandoned at the first
        operation boundary after it, so it overruns by at most one operation.

        Raises:
            HistoryError: naming the tag, operation and path at fault; nothing changed.
            LimitError: ``deadline`` passed (``limit="batch_seconds"``); nothing changed.
        """
        old_seq = self._sequence
        seq, tags, k = plan(old_seq, changes, self._tags, deadline)  # seq[:k] == old_seq[:k]
        old_entries, old_states = self._entries, self._states
        records = {e.tag: e for e in old_entries[k:]}
        entries, states = old_entries[:k], old_states[:k]
        owned: dict[tuple, Any] = {}  # containers this change copied (see set_owned)
        state = self._state_at(k - 1, owned)
        last = len(seq) - 1
        if 0 < k <= last and k % CHECKPOINT:
            states[k - 1] = None  # kept only as the last state: now between checkpoints
        rerun: list[str] = []
        ran: set[Path] = set()  # what re-run operations wrote
        for position, (tag, op) in enumerate(seq[k:], start=k):
            if deadline is not None and time.monotonic() > deadline:
                _overdue(f"after {position - k} of its {len(seq) - k} operations", tag)
            entry = self._reuse(records.get(tag), op, state) if records else None
            if entry is None:
                entry = self._run(tag, op, state)
                rerun.append(tag)
                ran.update(entry.outputs)
                if entry.reads and any(p in owned for p in entry.reads):
                    owned.clear()  # it holds a container we would mutate: freeze them all
            state = self._apply(entry, state, owned)
            entries.append(entry)
            if (position + 1) % CHECKPOINT and position != last:
                states.append(None)
            else:  # kept
                states.append(state)
                owned.clear()
        if states and states[-1] is None:  # the sequence was cut: its new end is kept
            states[-1] = state
        old_final = old_states[-1] if old_states else _EMPTY
        self._entries, self._states = entries, states
        self._sequence, self._tags = seq, tags
        self.stats = ChangeStats(len(rerun), len(seq) - k - len(rerun), tuple(rerun), k)
        candidates = {p for e in old_entries[k:] for p in e.outputs}
        candidates.update(p for e in entries[k:] for p in e.outputs)
        ran.update(p for e in old_entries[k:] if e.tag not in tags for p in e.outputs)
        above: set[Any] = set()  # ran paths and their ancestors, made when first needed
        new_final = self.state
        changed = {p for p in candidates if not _unchanged(p, old_final, new_final, ran, above)}
        # the first k positions are the same (tag, op) before and after
        return changed, _operation_events(old_seq[k:], seq[k:])

    def _state_at(self, position: int, owned: dict[tuple, Any]) -> Any:
        """The state after ``position`` (−1: empty): kept, or rebuilt from the kept one
        before it by re-applying the recorded writes (no operation runs)."""
        if position < 0:
            return _EMPTY
        start = position
        while start >= 0 and self._states[start] is None:
            start -= 1
        state = self._states[start] if start >= 0 else _EMPTY
        for entry in self._entries[start + 1 : position + 1]:
            for path, value in entry.outputs.items():
                state = set_owned(state, path, value, owned)
        return state

    @staticmethod
    def _reuse(record: _Entry | None, op: Operation, state: Any) -> _Entry | None:
        if record is None or record.op is not op:
            return None
        for path, old in zip(record.reads, record.inputs, strict=True):
            if not _same(lookup(state, path), old):
                return None
        return record

    @staticmethod
    def _run(tag: str, op: Operation, state: Any) -> _Entry:
        reads = op.reads()
        values = []
        for path in reads:
            value = lookup(state, path)
            if value is MISSING:
                raise HistoryError(
                    f"operation {tag!r} ({type(op).__name__}) reads {path}, which nothing "
                    f"before it writes",
                    tag=tag,
                    path=path,
                )
            values.append(value)
        try:
            outputs = op.run(dict(zip(reads, values, strict=True)) if reads else {})
        except KineverseError as exc:
            raise HistoryError(
                f"operation {tag!r} ({type(op).__name__}) failed: {exc}", tag=tag, cause=exc
            ) from exc
        except Exception as exc:
            raise HistoryError(
                f"operation {tag!r} ({type(op).__name__}) raised {type(exc).__name__}: {exc}",
                tag=tag,
                cause=exc,
            ) from exc
        writes = op.writes()
        if not (
            isinstance(outputs, dict)
            and (
                (len(writes) == 1 and len(outputs) == 1 and writes[0] in outputs)
                or outputs.keys() == set(writes)
            )
        ):
            raise HistoryError(
                f"operation {tag!r} ({type(op).__name__}) must write exactly "
                f"{sorted(map(str, op.writes()))}, it returned "
                f"{sorted(map(str, outputs)) if isinstance(outputs, dict) else outputs!r}",
                tag=tag,
            )
        return _Entry(tag, op, reads, tuple(values), outputs)

    @staticmethod
    def _apply(entry: _Entry, state: Any, owned: dict[tuple, Any]) -> Any:
        if type(entry.op).check is not _NO_CHECK:

            def at(path: Path) -> Any:
                return lookup(state, path)

            try:
                entry.op.check(at)
            except OperationError as exc:
                raise HistoryError(
                    f"operation {entry.tag!r}: {exc}", tag=entry.tag, cause=exc
                ) from exc
        for path, value in entry.outputs.items():
            try:
                state = set_owned(state, path, value, owned)
            except PathError as exc:
                raise HistoryError(
                    f"operation {entry.tag!r} ({type(entry.op).__name__}): {exc}",
                    tag=entry.tag,
                    path=path,
                    cause=exc,
                ) from exc
        return state


def _unchanged(path: Path, old_final: Any, new_final: Any, ran: set[Path], above: set[Any]) -> bool:
    """The value at ``path`` is the same: identical, or — where no re-run or removed
    operation wrote at, above or below it — equal after re-applied writes copied its
    containers (an upstream change re-applying ``g/h`` unchanged does not change ``g``).
    ``above``: the ran paths and their ancestors, filled when first needed."""
    old = lookup(old_final, path)
    if old is MISSING:  # created (a URDF's every path), unless removed again
        return lookup(new_final, path) is MISSING
    new = lookup(new_final, path)
    if _same(old, new):
        return True
    if new is MISSING:
        return False
    if not above:
        above.update(q[:i] for q in ran for i in range(len(q) + 1))
    touched = path in above or any(path[:i] in ran for i in range(len(path)))
    return not touched and _same_tree(old, new)


def _overdue(when: str, before: Any) -> None:
    tag = getattr(before, "tag", before)
    raise LimitError(
        f"the batch ran out of time {when} (before {tag!r}); it is rolled back: split it "
        "or raise the limit (batch_seconds)",
        limit="batch_seconds",
        value=when,
    )


def _operation_events(
    old: Sequence[tuple[str, Operation]], new: Sequence[tuple[str, Operation]]
) -> list[OperationEvent]:
    before, after = dict(old), dict(new)
    events = [OperationEvent("removed", t) for t in before if t not in after]
    for tag, op in after.items():
        if tag not in before:
            events.append(OperationEvent("added", tag))
        elif before[tag] is not op:
            events.append(OperationEvent("replaced", tag))
    return events


def dependencies(sequence: Sequence[tuple[str, Operation]], paths: Iterable[Path]) -> list[str]:
    """Tags of the operations that the values at ``paths`` depend on, in sequence order.

    Walks backwards: an operation is needed if it writes a path overlapping a needed one;
    then what it reads and the parents of what it writes are needed too. Overlaps are
    looked up by prefix (O(depth) per path, not O(needed paths): a history request
    naming 1,000 paths of a 2,000-operation model took 12 s).
    """
    needed: set[tuple[str, ...]] = set()
    below: set[tuple[str, ...]] = set()  # every prefix of a needed path

    def need(path: Path) -> None:
        if path not in needed:
            needed.add(path)
            below.update(path[:i] for i in range(len(path) + 1))

    def overlaps(path: Path) -> bool:  # one of the two is a prefix of the other
        return path in below or any(path[:i] in needed for i in range(len(path)))

    for p in paths:
        need(p)
    keep: list[str] = []
    for tag, op in reversed(sequence):
        writes = op.writes()
        if any(overlaps(w) for w in writes):
            keep.append(tag)
            for r in op.reads():
                need(r)
            for w in writes:
                if len(w) > 1:
                    need(w.parent)
    return keep[::-1]
