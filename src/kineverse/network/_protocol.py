"""The wire protocol (version 2): key space and JSON messages. See ``docs/protocol.md``."""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from ..errors import KineverseError, LimitError, SerializationError
from ..model import Decoder, Encoder, Path, Registry

__all__ = [
    "CHANGE_KEYS",
    "MAX_INT",
    "MAX_MESSAGE_BYTES",
    "PROTOCOL_VERSION",
    "Keys",
    "ProtocolError",
    "StaleError",
    "decode_value",
    "encode_value",
    "field",
    "loads",
    "parse",
    "request_id",
    "strings",
]

PROTOCOL_VERSION = 2
MAX_MESSAGE_BYTES = 16 * 1024 * 1024
#: Integers in messages are 64-bit signed: a bigger one is answered with a LimitError.
MAX_INT = 2**63 - 1
#: The top-level keys of a change request.
CHANGE_KEYS = frozenset({"v", "id", "expect", "changes", "exprs"})


class ProtocolError(SerializationError):
    """A message is oversized, not JSON, of another version or violates the schema."""


class StaleError(KineverseError):
    """A change computed at an older version was rejected (``expect``): ``version`` is
    the model's version now, ``path`` the path that changed since (if one was named).
    Replied as a ``ConflictError`` (what clients raise)."""

    kind = "ConflictError"

    def __init__(self, message: str, *, version: int, path: str | None = None) -> None:
        super().__init__(message)
        self.version, self.path = version, path


def request_id(doc: Mapping[str, Any]) -> str | None:
    """A change request's client-chosen ``id`` (a retried id is answered with the
    original result)."""
    rid = doc.get("id")
    if rid is not None and (not isinstance(rid, str) or not 0 < len(rid) <= 128):
        raise ProtocolError("'id' must be a string of 1 to 128 characters")
    return rid


class Keys:
    """The key space of one world: ``kineverse/<world>/...``."""

    def __init__(self, world: str) -> None:
        if not world or any(c in world for c in "/*$?# "):
            raise KineverseError(f"invalid world name {world!r}")
        self.root = f"kineverse/{world}"
        self.change = f"{self.root}/rpc/change"
        self.snapshot = f"{self.root}/rpc/snapshot"
        self.ops = f"{self.root}/ops"
        self.paths = f"{self.root}/rpc/paths"
        self.constraints = f"{self.root}/rpc/constraints"
        self.history = f"{self.root}/rpc/history"
        self.alive = f"{self.root}/server"
        self.joint_states = f"{self.root}/joint_states"
        self.frames = f"{self.root}/frames"
        self.frames_static = f"{self.root}/frames_static"

    def model(self, path: Path) -> str:
        """The key expression an update of ``path`` is published on: ``…/model/<path>/**``,
        so it reaches the subscribers of ``path``'s ancestors *and* of its descendants (a
        value replaced in one piece changes everything below it)."""
        return f"{self.root}/model/{path}/**" if path else f"{self.root}/model/**"

    def subtree(self, path: Path) -> str:
        """The key expression of a subtree's updates."""
        return f"{self.root}/model/**" if not path else f"{self.root}/model/{path}/**"


def field(doc: Mapping[str, Any], name: str, kind: type | tuple[type, ...], default: Any) -> Any:
    """``doc[name]`` checked to be a ``kind`` (``default`` if absent); else ProtocolError."""
    value = doc.get(name, default)
    if value is default:
        return value
    if not isinstance(value, kind) or (isinstance(value, bool) and bool not in _tuple(kind)):
        raise ProtocolError(f"{name!r} must be {_names(kind)}, got {type(value).__name__}")
    return value


def _tuple(kind: type | tuple[type, ...]) -> tuple[type, ...]:
    return kind if isinstance(kind, tuple) else (kind,)


def _names(kind: type | tuple[type, ...]) -> str:
    return " or ".join(k.__name__ for k in _tuple(kind))


def strings(doc: Mapping[str, Any], name: str) -> list[str] | None:
    """``doc[name]`` as a list of strings, None if absent."""
    value = field(doc, name, list, None)
    if value is not None and not all(isinstance(v, str) for v in value):
        raise ProtocolError(f"{name!r} must be a list of strings")
    return value


def encode_value(value: Any, registry: Registry) -> dict[str, Any]:
    """Any model value (with expressions) as ``{"data": ..., "exprs": table}``."""
    enc = Encoder(registry)
    data = enc.encode(value)
    return {"data": data, "exprs": enc.expr_table()}


def decode_value(doc: Any, registry: Registry) -> Any:
    """The value of an :func:`encode_value` document."""
    if not isinstance(doc, Mapping):
        raise ProtocolError("an encoded value must be an object")
    return Decoder(registry, doc.get("exprs")).decode(doc.get("data"), "data")


def _reject_constant(name: str) -> Any:
    raise ProtocolError(f"{name} is not JSON (numbers must be finite)")


def _int(text: str) -> int:
    if len(text) > 20 or abs(value := int(text)) > MAX_INT:
        raise LimitError(
            f"integer {text[:24]}{'...' if len(text) > 24 else ''} exceeds 64 bits",
            limit="message_integer",
            value=len(text),
        )
    return value


def _float(text: str) -> float:
    value = float(text)
    if value in (float("inf"), float("-inf")):
        raise ProtocolError(f"number {text[:24]} overflows a float")
    return value


def loads(payload: bytes | str, *, strict: bool = True) -> Any:
    """Strict JSON: no NaN/Infinity, integers within 64 bits, finite floats. Without
    ``strict`` only NaN/Infinity are refused (for what the server sent: it writes no
    others, and the number hooks cost a Python call per number)."""
    if not strict:
        return json.loads(payload, parse_constant=_reject_constant)
    return json.loads(payload, parse_constant=_reject_constant, parse_int=_int, parse_float=_float)


def parse(
    payload: bytes | str, keys: frozenset[str] | None = None, *, strict: bool = True
) -> dict[str, Any]:
    """A message as a dict, checked for size, JSON (``strict``: see :func:`loads`),
    version and (if ``keys`` is given) its top-level keys.

    Raises:
        ProtocolError: naming what is wrong; an older client's version is named as such.
        LimitError: the message or one of its numbers is too large.
    """
    if len(payload) > MAX_MESSAGE_BYTES:
        raise LimitError(
            f"message of {len(payload)} bytes exceeds {MAX_MESSAGE_BYTES}",
            limit="message_bytes",
            value=len(payload),
        )
    try:
        doc = loads(payload, strict=strict)
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:
        if isinstance(exc, KineverseError):
            raise
        raise ProtocolError(f"message is not JSON: {exc}") from None
    if not isinstance(doc, dict):
        raise ProtocolError("a message must be a JSON object")
    v = doc.get("v")
    if type(v) is not int or v != PROTOCOL_VERSION:
        if type(v) is int and v < PROTOCOL_VERSION:
            raise ProtocolError(
                f"protocol version {v} is too old: this server speaks version "
                f"{PROTOCOL_VERSION} (docs/protocol.md); update the client"
            )
        raise ProtocolError(f"protocol version {v!r} is not {PROTOCOL_VERSION}")
    if keys is not None and not keys.issuperset(doc):
        unknown = sorted(set(doc) - keys)
        raise ProtocolError(
            f"unknown keys {unknown} (a request may have {', '.join(sorted(keys))})"
        )
    return doc
