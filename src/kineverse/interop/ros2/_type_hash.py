"""ROS 2 type descriptions and type hashes (REP 2011, ``RIHS01_<sha256>``).

ROS 2 (Iron and later) identifies a message type by the SHA-256 of a JSON form of its
``type_description_interfaces/msg/TypeDescription``: the type's fields and every type it
references (sorted by name), each field as ``{"name", "type": {"type_id", "capacity",
"string_capacity", "nested_type_name"}}`` without default values, dumped with
``", "`` / ``": "`` separators in that key order. DDS RMWs announce it in the endpoints'
user data (``typehash=RIHS01_…;``), rmw_zenoh puts it in every key expression. The
descriptions here are derived from the message structs of :mod:`._msgs`.
"""

from __future__ import annotations

import hashlib
import json
import typing
from functools import cache
from typing import Any

from cyclonedds.idl.types import sequence

__all__ = ["type_description", "type_hash"]

# type_description_interfaces/msg/FieldType ids
_PRIMITIVES = {"int32": 6, "uint32": 7, "float64": 11, "uint8": 3, "int64": 8, "uint64": 9}
_NESTED, _STRING = 1, 17
_UNBOUNDED_SEQUENCE = 144  # offset added to the element's id


def _ros_name(cls: type) -> str:
    return str(cls.__dict__["ROS_TYPE"])


def _field_type(annotation: Any) -> tuple[int, str, type | None]:
    """(type id, nested type name, nested struct) of one annotation."""
    meta = getattr(annotation, "__metadata__", ())
    if meta and isinstance(meta[0], sequence):
        if meta[0].max_length:
            raise NotImplementedError("bounded sequences are not used by these messages")
        tid, nested, cls = _field_type(meta[0].subtype)
        return tid + _UNBOUNDED_SEQUENCE, nested, cls
    if meta and isinstance(meta[0], str):
        return _PRIMITIVES[meta[0]], "", None
    if annotation is str:
        return _STRING, "", None
    if isinstance(annotation, type) and "ROS_TYPE" in annotation.__dict__:
        return _NESTED, _ros_name(annotation), annotation
    raise NotImplementedError(f"no ROS 2 field type for {annotation!r}")


def _individual(cls: type) -> tuple[dict[str, Any], list[type]]:
    fields, nested = [], []
    for name, annotation in typing.get_type_hints(cls, include_extras=True).items():
        tid, nested_name, sub = _field_type(annotation)
        if sub is not None:
            nested.append(sub)
        fields.append(
            {
                "name": name,
                "type": {
                    "type_id": tid,
                    "capacity": 0,
                    "string_capacity": 0,
                    "nested_type_name": nested_name,
                },
                "default_value": "",
            }
        )
    return {"type_name": _ros_name(cls), "fields": fields}, nested


def type_description(cls: type) -> dict[str, Any]:
    """The ``TypeDescription`` of a message struct as ROS 2 serializes it to JSON:
    ``{"type_description": …, "referenced_type_descriptions": [… sorted by name]}``."""
    main, todo = _individual(cls)
    referenced: dict[str, dict[str, Any]] = {}
    while todo:
        sub = todo.pop()
        if _ros_name(sub) in referenced:
            continue
        description, more = _individual(sub)
        referenced[description["type_name"]] = description
        todo.extend(more)
    return {
        "type_description": main,
        "referenced_type_descriptions": [referenced[k] for k in sorted(referenced)],
    }


@cache
def type_hash(cls: type) -> str:
    """``RIHS01_<hex sha256>`` of a message struct, as ``ros2 topic info -v`` shows it."""
    doc = type_description(cls)
    for description in (doc["type_description"], *doc["referenced_type_descriptions"]):
        for f in description["fields"]:
            del f["default_value"]
    text = json.dumps(doc, ensure_ascii=True, allow_nan=False, separators=(", ", ": "))
    return "RIHS01_" + hashlib.sha256(text.encode("utf-8")).hexdigest()
