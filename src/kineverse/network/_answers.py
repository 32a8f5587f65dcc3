"""What a client makes of the server's replies: the typed errors of an error reply, and
the answer of a query (one message, or one reassembled from the parts of a large one:
see :func:`kineverse.network._view.parts`)."""

from __future__ import annotations

from typing import Any, NoReturn

from ..errors import KineverseError
from ._protocol import loads, parse

__all__ = ["MAX_ANSWER_CHARS", "ConflictError", "ServerError", "answer_of", "raise_error"]

#: The largest answer reassembled from parts (a malicious server cannot make a client
#: hold more).
MAX_ANSWER_CHARS = 1 << 30


class ServerError(KineverseError):
    """The server rejected a request; ``kind`` is the server's error type, ``tag`` the
    offending operation's tag (if any), ``limit`` the limit exceeded (a LimitError)."""

    def __init__(
        self, kind: str, message: str, tag: str | None = None, limit: str | None = None
    ) -> None:
        super().__init__(f"server: {kind}: {message}")
        self.kind, self.tag, self.limit = kind, tag, limit


class ConflictError(ServerError):
    """The server rejected a batch computed at an older version (``expected_version``):
    read again and resubmit."""


def raise_error(error: Any) -> NoReturn:
    """Raise the typed error of a server's ``error`` reply."""
    err = error if isinstance(error, dict) else {}
    kind = str(err.get("type"))
    cls = ConflictError if kind == "ConflictError" else ServerError
    raise cls(kind, str(err.get("message")), err.get("tag"), err.get("limit"))


def answer_of(replies: list[Any]) -> dict[str, Any] | None:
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
