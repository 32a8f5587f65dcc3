"""Change requests on the wire: a batch of changes (append, insert, replace, remove of
tagged operations) as a protocol message and back. See ``docs/protocol.md``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..errors import LimitError, SerializationError
from ..model import (
    Append,
    Change,
    Decoder,
    Delete,
    Encoder,
    InsertAfter,
    InsertBefore,
    Registry,
    Replace,
)
from ._protocol import PROTOCOL_VERSION, ProtocolError

__all__ = ["decode_changes", "encode_changes"]


_KINDS = {
    "append": Append,
    "insert_before": InsertBefore,
    "insert_after": InsertAfter,
    "replace": Replace,
    "remove": Delete,
}


def encode_changes(changes: list[Change], registry: Registry) -> dict[str, Any]:
    """A change request: ``{"v": 2, "changes": [...], "exprs": table}``."""
    enc = Encoder(registry)
    out = []
    for c in changes:
        kind = next(k for k, cls in _KINDS.items() if type(c) is cls)
        item: dict[str, Any] = {"kind": kind, "tag": c.tag}
        if isinstance(c, (InsertBefore, InsertAfter)):
            item["ref"] = c.ref
        if not isinstance(c, Delete):
            item["op"] = {
                "type": registry.name_of_operation(type(c.op)),
                "params": {k: enc.encode(v, f"{c.tag}/{k}") for k, v in c.op.params().items()},
            }
        out.append(item)
    return {"v": PROTOCOL_VERSION, "changes": out, "exprs": enc.expr_table()}


_ITEM_KEYS = {"kind", "tag", "ref", "op"}


def decode_changes(
    doc: Mapping[str, Any], registry: Registry, *, max_changes: int | None = None
) -> list[Change]:
    """The changes of a request; only registered operation types are constructed.

    Raises:
        ProtocolError: naming the change at fault.
        LimitError: more than ``max_changes`` changes.
    """
    raw = doc.get("changes")
    if not isinstance(raw, list):
        raise ProtocolError("'changes' must be a list")
    if max_changes is not None and len(raw) > max_changes:
        raise LimitError(
            f"a batch of {len(raw)} changes exceeds the limit of {max_changes} "
            "(batch_changes); split it",
            limit="batch_changes",
            value=len(raw),
        )
    try:
        dec = Decoder(registry, doc.get("exprs"))
    except SerializationError as exc:
        raise ProtocolError(f"exprs: {exc}") from None
    changes: list[Change] = []
    for i, item in enumerate(raw):
        where = f"changes[{i}]"
        if not isinstance(item, dict) or item.get("kind") not in _KINDS:
            raise ProtocolError(f"{where}: 'kind' must be one of {', '.join(_KINDS)}")
        if not _ITEM_KEYS.issuperset(item):
            raise ProtocolError(f"{where}: unknown keys {sorted(set(item) - _ITEM_KEYS)}")
        tag = item.get("tag")
        if not isinstance(tag, str) or not tag:
            raise ProtocolError(f"{where}: 'tag' must be a non-empty string")
        kind = item["kind"]
        if "ref" in item and kind not in ("insert_before", "insert_after"):
            raise ProtocolError(f"{where}: 'ref' belongs to insert_before/insert_after only")
        if kind == "remove":
            if "op" in item:
                raise ProtocolError(f"{where}: a remove has no 'op'")
            changes.append(Delete(tag))
            continue
        op_doc = item.get("op")
        if not (
            isinstance(op_doc, dict)
            and set(op_doc) == {"type", "params"}
            and isinstance(op_doc.get("type"), str)
            and isinstance(op_doc.get("params"), dict)
        ):
            raise ProtocolError(f"{where}: 'op' needs 'type' and 'params'")
        try:
            cls = registry.get_operation(op_doc["type"])
            params = {k: dec.decode(v, f"{where}/{k}") for k, v in op_doc["params"].items()}
            op = cls(**params)
        except LimitError:
            raise
        except SerializationError as exc:
            raise ProtocolError(f"{where}: {exc}") from None
        except Exception as exc:
            raise ProtocolError(f"{where} ({op_doc['type']}): {exc}") from None
        if kind in ("insert_before", "insert_after"):
            ref = item.get("ref")
            if not isinstance(ref, str):
                raise ProtocolError(f"{where}: 'ref' must be a tag")
            changes.append(_KINDS[kind](ref, tag, op))
        else:
            changes.append(_KINDS[kind](tag, op))
    return changes
