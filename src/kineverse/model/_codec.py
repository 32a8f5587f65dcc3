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
import json
import math
from collections.abc import Iterator
from typing import Any

import numpy as np

from .. import math as km
from ..errors import KineverseError, LimitError, SerializationError
from ..math import _serialize as _ser
from ._path import Path
from ._registry import Registry

__all__ = ["Decoder", "Encoder", "read_json"]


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
            array = value.astype(float)
            bad = ~np.isfinite(array)
            if bad.any():  # JSON has no inf/nan: write them as strings
                items = array.astype(object)
                items[bad] = array[bad].astype(str)
                return {"$array": items.tolist()}
            return {"$array": array.tolist()}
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
    third of the decoding time.

    At the end the young objects join the oldest generation (``gc.freeze()`` then
    ``gc.unfreeze()``, two list splices) instead of being scanned at once by the collection
    that re-enabling would trigger (a 10k-link URDF: 600k objects, ~10% of its load
    time); the next full collection scans them as usual. Skipped while the process keeps
    frozen objects of its own (``gc.get_freeze_count()``), which unfreezing would release.
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            if not gc.get_freeze_count():
                gc.freeze()
                gc.unfreeze()
            gc.enable()


class Decoder:
    """Decodes what :class:`Encoder` wrote, given the document's expression table.

    Every tagged object has exactly one ``$`` key (``$type`` also its ``fields``); values
    nest at most :data:`~kineverse.math.MAX_DEPTH` deep, integers fit 64 bits, arrays hold
    at most :data:`~kineverse.math.MAX_ELEMENTS` numbers (LimitError otherwise).
    """

    def __init__(self, registry: Registry, expr_table: Any) -> None:
        self.registry = registry
        exprs = km.from_json(expr_table) if expr_table is not None else []
        if not isinstance(exprs, list):
            raise SerializationError("the expression table's root must be a list")
        self._exprs: list[km.Expr] = exprs

    def decode(self, value: Any, where: str = "value", depth: int = 0) -> Any:
        if value is None or isinstance(value, (bool, str, float)):
            return value
        if isinstance(value, int):
            return _ser.check_int(value, where)
        _ser.check_depth(depth + 1, where)
        if isinstance(value, list):
            return [self.decode(v, f"{where}[{i}]", depth + 1) for i, v in enumerate(value)]
        if not isinstance(value, dict):
            raise SerializationError(f"{where}: unexpected JSON value {value!r:.80}")
        tags = [k for k in value if isinstance(k, str) and k.startswith("$")]
        if not tags:
            return {k: self.decode(v, f"{where}/{k}", depth + 1) for k, v in value.items()}
        tag = tags[0]
        allowed = {tag, "fields"} if tag == "$type" else {tag}
        if len(tags) > 1 or not set(value) <= allowed:
            raise SerializationError(
                f"{where}: a tagged object has exactly one '$' key"
                + (" and 'fields'" if tag == "$type" else "")
                + f", got keys {sorted(value)}"
            )
        try:
            return self._tagged(tag, value, where, depth + 1)
        except (SerializationError, LimitError):
            raise
        except KineverseError as exc:  # a registered constructor's own validation
            raise SerializationError(f"{where}: cannot decode {tag}: {exc}") from exc
        except Exception as exc:  # constructor rejections of other kinds
            raise SerializationError(
                f"{where}: cannot decode {tag}: {type(exc).__name__}: {exc}"
            ) from exc

    def _tagged(self, tag: str, value: dict, where: str, depth: int) -> Any:
        body = value[tag]
        if tag == "$path":
            return Path(_body(body, str, where, tag))
        if tag == "$symbol":
            return km.symbol_from_name(_body(body, str, where, tag))
        if tag == "$expr":
            if type(body) is not int or not 0 <= body < len(self._exprs):
                raise SerializationError(
                    f"{where}: expression index {body!r} is not an index below {len(self._exprs)}"
                )
            return self._exprs[body]
        if tag == "$float":
            if body not in ("inf", "-inf", "nan"):
                raise SerializationError(f"{where}: bad float {body!r}; 'inf', '-inf' or 'nan'")
            return float(body)
        if tag == "$tuple":
            items = _body(body, list, where, tag)
            return tuple(self.decode(v, f"{where}[{i}]", depth) for i, v in enumerate(items))
        if tag == "$array":
            return _array(body, where)
        if tag == "$dict":
            out = {}
            for i, item in enumerate(_body(body, list, where, tag)):
                if not (isinstance(item, list) and len(item) == 2):
                    raise SerializationError(f"{where}: $dict[{i}] must be a [key, value] pair")
                key = self.decode(item[0], f"{where}: $dict[{i}] key", depth)
                try:
                    hash(key)
                except TypeError:
                    raise SerializationError(
                        f"{where}: $dict[{i}] key is a {type(key).__name__}, not hashable"
                    ) from None
                out[key] = self.decode(item[1], f"{where}/{key}", depth)
            return out
        if tag == "$type":
            cls = self.registry.get_type(_body(body, str, where, tag))
            fields = value.get("fields")
            if not isinstance(fields, dict):
                raise SerializationError(f"{where}: 'fields' must be an object")
            return cls(**{k: self.decode(v, f"{where}/{k}", depth) for k, v in fields.items()})
        raise SerializationError(
            f"{where}: unknown tag {tag!r}; known: $path $symbol $expr $float $tuple $array "
            "$dict $type"
        )


def _body(body: Any, kind: type, where: str, tag: str) -> Any:
    if not isinstance(body, kind):
        raise SerializationError(f"{where}: {tag} takes a {kind.__name__}, got {body!r:.60}")
    return body


def _array(body: Any, where: str) -> np.ndarray:
    """A float array from nested lists of numbers (non-finite ones as 'inf'/'-inf'/'nan')."""
    count = 0
    stack = [(body, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, list):
            _ser.check_depth(depth, where)
            stack.extend((v, depth + 1) for v in item)
            continue
        count += 1
        if not (
            (isinstance(item, (int, float)) and not isinstance(item, bool))
            or item in ("inf", "-inf", "nan")
        ):
            raise SerializationError(
                f"{where}: $array holds {item!r:.40}; numbers or 'inf', '-inf', 'nan' only"
            )
        if isinstance(item, int):
            _ser.check_int(item, where)
    if count > _ser.MAX_ELEMENTS:
        raise LimitError(
            f"{where}: $array of {count} numbers exceeds MAX_ELEMENTS = {_ser.MAX_ELEMENTS}",
            limit="MAX_ELEMENTS",
            value=count,
        )
    if not isinstance(body, list):
        raise SerializationError(f"{where}: $array takes a list")
    try:
        return np.array(body, dtype=float)
    except ValueError as exc:  # ragged
        raise SerializationError(f"{where}: $array is not rectangular: {exc}") from None


def read_json(text: str | bytes) -> Any:
    """Parse a JSON document (bytes as strict UTF-8) with typed errors.

    Raises:
        SerializationError: not UTF-8, not JSON, or bare ``NaN``/``Infinity`` (not JSON;
            Kineverse writes ``{"$float": "nan"}``).
        LimitError: nested too deep for the parser (``MAX_DEPTH``).
    """
    if isinstance(text, (bytes, bytearray)):
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise SerializationError(f"not UTF-8: {exc}") from None

    def constant(name: str) -> Any:
        raise SerializationError(f'not valid JSON: bare {name} (write {{"$float": "nan"}})')

    try:
        return json.loads(text, parse_constant=constant)
    except RecursionError:
        raise LimitError(
            f"JSON nested deeper than MAX_DEPTH = {_ser.MAX_DEPTH}", limit="MAX_DEPTH"
        ) from None
    except ValueError as exc:  # JSONDecodeError; too many digits in an integer
        raise SerializationError(f"not valid JSON: {exc}") from None
