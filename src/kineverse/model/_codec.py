"""JSON encoding of model data and operation parameters.

Plain JSON values stay as they are; everything else is a tagged object:

* ``{"$path": "a/b"}`` a :class:`Path`; ``{"$symbol": "a__position"}`` a typed symbol;
* ``{"$expr": i}`` expression ``i`` of the document's shared expression table (the
  ``kineverse.expr`` format, so sub-expressions shared between values stay shared);
* ``{"$tuple": [...]}``, ``{"$array": [...]}`` (float numpy array), ``{"$float": "inf"}``;
* ``{"$dict": [[key, value], ...]}`` a dict whose keys are not all plain strings;
* ``{"$type": name, "fields": {...}}`` an instance of a registered dataclass (its
  constructor fields; fields with ``init=False`` are derived and recomputed).

Only registered types are constructed when decoding; data never names code to import.
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import math
from collections.abc import Iterator
from typing import Any

import numpy as np

from .. import math as km
from ..errors import SerializationError
from ._path import Path
from ._registry import Registry

__all__ = ["Decoder", "Encoder"]


class Encoder:
    """Encodes values, collecting expressions into one shared table."""

    def __init__(self, registry: Registry) -> None:
        self.registry = registry
        self._exprs: list[km.Expr] = []
        self._index: dict[int, int] = {}

    def expr_table(self) -> dict[str, Any]:
        return km.to_json(self._exprs)

    def encode(self, value: Any, where: str = "value") -> Any:
        if value is None or isinstance(value, (bool, str, int)):
            return value
        if isinstance(value, float):
            return float(value) if math.isfinite(value) else {"$float": str(float(value))}
        if isinstance(value, Path):
            return {"$path": str(value)}
        if isinstance(value, km.Symbol):
            return {"$symbol": value.name}
        if isinstance(value, km.Expr):
            key = id(value)
            if key not in self._index:
                self._index[key] = len(self._exprs)
                self._exprs.append(value)
            return {"$expr": self._index[key]}
        if isinstance(value, (np.floating, np.integer)):
            return self.encode(value.item(), where)
        if isinstance(value, np.ndarray):
            return {"$array": value.astype(float).tolist()}
        if isinstance(value, list):
            return [self.encode(v, f"{where}[{i}]") for i, v in enumerate(value)]
        if isinstance(value, tuple):
            return {"$tuple": [self.encode(v, f"{where}[{i}]") for i, v in enumerate(value)]}
        if isinstance(value, dict):
            if all(isinstance(k, str) and not k.startswith("$") for k in value):
                return {k: self.encode(v, f"{where}/{k}") for k, v in value.items()}
            return {
                "$dict": [
                    [self.encode(k, where), self.encode(v, f"{where}/{k}")]
                    for k, v in value.items()
                ]
            }
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            name = self.registry.name_of_type(type(value))
            if name is not None:
                return {
                    "$type": name,
                    "fields": {
                        f.name: self.encode(getattr(value, f.name), f"{where}/{f.name}")
                        for f in dataclasses.fields(value)
                        if f.init  # init=False fields are derived and recomputed
                    },
                }
        raise SerializationError(
            f"{where}: cannot serialize a {type(value).__name__}; register its dataclass with "
            "Registry.add_type or store plain data"
        )


@contextlib.contextmanager
def gc_paused() -> Iterator[None]:
    """Pause the cyclic garbage collector while a large document is decoded: building
    thousands of small acyclic objects otherwise triggers full collections that cost a
    third of the decoding time."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


class Decoder:
    """Decodes what :class:`Encoder` wrote, given the document's expression table."""

    def __init__(self, registry: Registry, expr_table: Any) -> None:
        self.registry = registry
        exprs = km.from_json(expr_table) if expr_table is not None else []
        if not isinstance(exprs, list):
            raise SerializationError("the expression table's root must be a list")
        self._exprs: list[km.Expr] = exprs

    def decode(self, value: Any, where: str = "value") -> Any:
        if value is None or isinstance(value, (bool, str, int, float)):
            return value
        if isinstance(value, list):
            return [self.decode(v, f"{where}[{i}]") for i, v in enumerate(value)]
        if not isinstance(value, dict):
            raise SerializationError(f"{where}: unexpected JSON value {value!r:.80}")
        tags = [k for k in value if k.startswith("$")]
        if not tags:
            return {k: self.decode(v, f"{where}/{k}") for k, v in value.items()}
        tag = tags[0]
        body = value[tag]
        try:
            if tag == "$path":
                return Path(body)
            if tag == "$symbol":
                return km.symbol_from_name(body)
            if tag == "$expr":
                if not isinstance(body, int) or not 0 <= body < len(self._exprs):
                    raise SerializationError(f"expression index {body!r} out of range")
                return self._exprs[body]
            if tag == "$float":
                if body not in ("inf", "-inf", "nan"):
                    raise SerializationError(f"bad float {body!r}")
                return float(body)
            if tag == "$tuple":
                return tuple(self.decode(v, f"{where}[{i}]") for i, v in enumerate(body))
            if tag == "$array":
                return np.array(body, dtype=float)
            if tag == "$dict":
                return {self.decode(k, where): self.decode(v, f"{where}/{k}") for k, v in body}
            if tag == "$type":
                cls = self.registry.get_type(body)
                fields = value.get("fields")
                if not isinstance(fields, dict):
                    raise SerializationError("'fields' must be an object")
                return cls(**{k: self.decode(v, f"{where}/{k}") for k, v in fields.items()})
        except SerializationError as exc:
            raise SerializationError(f"{where}: {exc}") from None
        except Exception as exc:  # malformed bodies, constructor rejections
            raise SerializationError(f"{where}: cannot decode {tag}: {exc}") from exc
        raise SerializationError(f"{where}: unknown tag {tag!r}")
