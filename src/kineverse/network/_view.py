"""What read queries see: the committed state of the server's model (data tree, operation
sequence, version), an immutable value swapped in when a batch commits. Reads never take
the write lock, so they never wait behind a long batch, and never see a batch that is
still being applied (or rolled back)."""

from __future__ import annotations

import json
import threading
from collections.abc import Callable
from typing import Any

from ..math._symbols import known_symbol
from ..model import Encoder, Operation, Path, Registry, save_sequence
from ..model._constraint import ConstraintIndex, find_constraints
from ..model._model import SNAPSHOT_FORMAT
from ..model._tree import MISSING, get, iter_paths, lookup
from ._protocol import MAX_MESSAGE_BYTES, PROTOCOL_VERSION, ProtocolError, field, strings

__all__ = ["PART_CHARS", "View", "parts"]

#: Read answers longer than this are sent as several replies (see :func:`parts`).
PART_CHARS = 4 * 1024 * 1024
#: Characters of the answers one version keeps for late joiners asking the same again.
CACHE_CHARS = 256 * 1024 * 1024


class View:
    """The committed model at one version; answers the read queries."""

    def __init__(
        self,
        version: int,
        state: Any,
        sequence: list[tuple[str, Operation]],
        registry: Registry,
    ) -> None:
        self.version, self.state, self.sequence, self.registry = (
            version,
            state,
            sequence,
            registry,
        )
        self._index: ConstraintIndex | None = None
        self._answers: dict[tuple[str, str], list[str]] = {}
        self._cached = 0  # characters in _answers
        self._lock = threading.Lock()

    def answer(
        self, key: str, doc: dict[str, Any], make: Callable[[View, dict[str, Any]], dict]
    ) -> list[str]:
        """The reply texts (one, or the parts of a large one) of a read request, encoded
        once per version and request (late joiners asking for the same snapshot share
        it)."""
        request = (key, json.dumps(doc, sort_keys=True))
        with self._lock:
            texts = self._answers.get(request)
        if texts is None:
            reply = {"v": PROTOCOL_VERSION, "ok": True, "version": self.version}
            reply.update(make(self, doc))
            texts = parts(json.dumps(reply, allow_nan=False), self.version)
            size = sum(map(len, texts))
            with self._lock:  # a few answers, not many copies of a large model
                if len(self._answers) < 64 and self._cached + size <= CACHE_CHARS:
                    self._answers[request] = texts
                    self._cached += size
        return texts

    # -- the read queries ---------------------------------------------------------------------
    def snapshot(self, doc: dict[str, Any]) -> dict[str, Any]:
        root = Path(field(doc, "root", str, ""))
        if root and lookup(self.state, root) is MISSING:
            return {"root": str(root), "snapshot": None}
        enc = Encoder(self.registry)
        data = enc.encode(get(self.state, root), str(root) or "<root>")
        snap = {
            "format": SNAPSHOT_FORMAT,
            "version": 1,
            "model_version": self.version,
            "root": str(root),
            "data": data,
            "exprs": enc.expr_table(),
        }
        return {"root": str(root), "snapshot": snap}

    def paths(self, doc: dict[str, Any]) -> dict[str, Any]:
        root = Path(field(doc, "root", str, ""))
        depth = field(doc, "depth", int, None)
        if depth is not None and depth < 0:
            raise ProtocolError("'depth' must be a non-negative integer")
        found = (
            iter_paths(self.state, root, depth) if lookup(self.state, root) is not MISSING else []
        )
        return {"root": str(root), "paths": [str(p) for p in found]}

    def constraints(self, doc: dict[str, Any]) -> dict[str, Any]:
        names = strings(doc, "symbols")
        if self._index is None:
            index = ConstraintIndex()
            for path, c in find_constraints(self.state, Path()):
                index.add(path, c)
            self._index = index
        if names is None:
            found = dict(self._index.items())
        else:
            known = (known_symbol(n) for n in names)  # unknown ones appear in no model
            found = self._index.affecting(s for s in known if s is not None)
        enc = Encoder(self.registry)
        data = enc.encode({str(p): c for p, c in found.items()})
        return {"constraints": {"data": data, "exprs": enc.expr_table()}}

    def history(self, doc: dict[str, Any]) -> dict[str, Any]:
        paths = strings(doc, "paths")
        return {"model": save_sequence(self.sequence, self.registry, paths=paths)}


#: The top-level keys of each read request.
READ_KEYS = {
    "snapshot": frozenset({"v", "root"}),
    "paths": frozenset({"v", "root", "depth"}),
    "constraints": frozenset({"v", "symbols"}),
    "history": frozenset({"v", "paths"}),
}


def parts(text: str, version: int) -> list[str]:
    """``text`` as it is, or, if longer than :data:`PART_CHARS`, as replies
    ``{"v", "ok": true, "version", "part": i, "parts": k, "chunk": "..."}`` whose chunks
    joined give ``text`` (each reply stays below the message limit)."""
    if len(text) <= PART_CHARS:
        return [text]
    chunks = [text[i : i + PART_CHARS] for i in range(0, len(text), PART_CHARS)]
    out = []
    for i, chunk in enumerate(chunks):
        part: dict[str, object] = {"v": PROTOCOL_VERSION, "ok": True, "version": version}
        part.update({"part": i, "parts": len(chunks), "chunk": chunk})
        out.append(json.dumps(part))
        assert len(out[-1]) <= MAX_MESSAGE_BYTES  # an escaped ASCII chunk at most doubles
    return out
