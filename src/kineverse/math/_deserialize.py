"""Reading the ``kineverse.expr`` JSON form (docs/serialization.md) back into expressions,
with every malformed or oversized input a typed error naming where it is."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import casadi as ca

from ..errors import LimitError, SerializationError, SymbolError
from . import _serialize as _limits  # the limits are read at call time (tests lower them)
from ._expr import CustomNode, Expr, _make
from ._serialize import _OPS, FORMAT, VERSION, check_depth, check_int
from ._symbols import Symbol, symbol_from_name

__all__ = ["from_json", "gradient_from_json"]


def _const_in(value: Any, where: str) -> float:
    if isinstance(value, str) and value in ("inf", "-inf", "nan"):
        return float(value)
    if isinstance(value, int) and not isinstance(value, bool):
        return float(check_int(value, where))
    if isinstance(value, float):
        return value
    raise SerializationError(f"{where}: constant must be a number or 'inf'/'-inf'/'nan'")


def _field(doc: Mapping, key: str, kind: type, where: str) -> Any:
    if key not in doc:
        raise SerializationError(f"{where}: missing field {key!r}")
    value = doc[key]
    if not isinstance(value, kind):
        raise SerializationError(f"{where}: field {key!r} must be a {kind.__name__}")
    return value


def _index(value: Any, limit: int, where: str) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value < limit:
        raise SerializationError(f"{where}: {value!r} is not an index below {limit}")
    return value


def from_json(doc: Mapping[str, Any]) -> Any:
    """Read a document written by :func:`to_json` back into expressions.

    Raises:
        SerializationError: naming the node, expression or field that is malformed.
    """
    if not isinstance(doc, Mapping):
        raise SerializationError("an expression document must be a JSON object")
    if doc.get("format") != FORMAT:
        raise SerializationError(f"not a {FORMAT!r} document (format={doc.get('format')!r})")
    if doc.get("version") != VERSION:
        raise SerializationError(
            f"unsupported {FORMAT} version {doc.get('version')!r}; "
            f"this Kineverse reads version {VERSION}"
        )
    raw_nodes = _field(doc, "nodes", list, "document")
    raw_exprs = _field(doc, "exprs", list, "document")
    raw_customs = _field(doc, "customs", list, "document")
    if len(raw_nodes) > _limits.MAX_NODES:
        raise LimitError(
            f"document: {len(raw_nodes)} nodes exceed MAX_NODES = {_limits.MAX_NODES}",
            limit="MAX_NODES",
            value=len(raw_nodes),
        )
    _check_shapes(raw_exprs)
    placeholders = [ca.SX.sym("_custom") for _ in raw_customs]
    sx_nodes = _read_nodes(raw_nodes, placeholders)

    shapes: list[tuple[int, int]] = []
    elements: list[int] = []
    n_nodes = len(sx_nodes)
    for j, raw in enumerate(raw_exprs):  # objects with valid shapes (_check_shapes)
        where = f"exprs[{j}]"
        shape = raw["shape"]
        data = _field(raw, "data", list, where)
        if len(data) != shape[0] * shape[1]:
            raise SerializationError(f"{where}: {len(data)} elements for shape {shape}")
        if not all(type(d) is int and 0 <= d < n_nodes for d in data):
            for d in data:
                _index(d, n_nodes, where)  # raises, naming the bad element
        shapes.append((shape[0], shape[1]))
        elements.extend(data)
    # every element in one concatenation, split per expression; row-major elements are
    # reshaped column-major and transposed
    offsets = [0]
    for r, c in shapes:
        offsets.append(offsets[-1] + r * c)
    column = ca.vertcat(*[sx_nodes[d] for d in elements]) if elements else ca.SX(0, 1)
    pieces = ca.vertsplit(column, offsets) if shapes else []
    matrices: list[ca.SX] = [
        ca.reshape(piece, c, r).T if r * c else ca.SX(r, c)
        for piece, (r, c) in zip(pieces, shapes, strict=True)
    ]

    key_of = {p.element_hash(): k for k, p in enumerate(placeholders)}
    built: dict[int, CustomNode] = {}
    building: list[int] = []  # the custom nodes being built, outermost first

    def expr(j: int) -> Expr:
        sx = matrices[j]
        if not key_of:
            return _make(sx, None)
        found = [key_of[s.element_hash()] for s in ca.symvar(sx) if s.element_hash() in key_of]
        nodes = {placeholders[k].element_hash(): custom(k) for k in found}
        return _make(sx, nodes or None)

    def custom(k: int) -> CustomNode:
        if k in built:
            return built[k]
        where = f"customs[{k}]"
        if k in building:
            raise SerializationError(f"{where}: custom nodes refer to each other in a cycle")
        check_depth(len(building) + 1, where)
        building.append(k)
        raw = raw_customs[k]
        if not isinstance(raw, Mapping):
            raise SerializationError(f"{where}: must be an object")
        value = expr(_index(raw.get("value"), len(matrices), where))
        base = raw.get("base")
        base_expr = None if base is None else expr(_index(base, len(matrices), where))
        entries = {}
        for item in _field(raw, "entries", list, where):
            if not (isinstance(item, list) and len(item) == 2 and isinstance(item[0], str)):
                raise SerializationError(f"{where}: entries must be [symbol name, expr index]")
            try:
                sym = symbol_from_name(item[0])
            except SymbolError as exc:
                raise SerializationError(f"{where}: {exc}") from exc
            entries[sym] = expr(_index(item[1], len(matrices), where))
        node = CustomNode(value, base_expr, entries, placeholder=placeholders[k])
        built[k] = node
        building.pop()
        return node

    def tree(value: Any, where: str, depth: int) -> Any:
        if isinstance(value, (Mapping, list)):
            check_depth(depth + 1, where)
        if isinstance(value, Mapping):
            return {key: tree(sub, f"{where}.{key}", depth + 1) for key, sub in value.items()}
        if isinstance(value, list):
            return [tree(sub, f"{where}[{i}]", depth + 1) for i, sub in enumerate(value)]
        return expr(_index(value, len(matrices), where))

    if "root" not in doc:
        raise SerializationError("document: missing field 'root'")
    for k in range(len(raw_customs)):  # validate every record, referenced or not
        custom(k)
    return tree(doc["root"], "root", 0)


def _check_shapes(raw_exprs: list) -> None:
    """Reject malformed shapes and a total size beyond MAX_ELEMENTS before allocating."""
    total = 0
    for j, raw in enumerate(raw_exprs):
        where = f"exprs[{j}]"
        if not isinstance(raw, Mapping):
            raise SerializationError(f"{where}: must be an object")
        shape = _field(raw, "shape", list, where)
        if len(shape) != 2 or not all(type(s) is int and s >= 0 for s in shape):
            raise SerializationError(f"{where}: shape must be two non-negative integers")
        rows, cols = shape
        if rows > _limits.MAX_ELEMENTS or cols > _limits.MAX_ELEMENTS:  # keeps the product small
            total = _limits.MAX_ELEMENTS + 1
        else:
            total += rows * cols + rows + cols
        if total > _limits.MAX_ELEMENTS:
            raise LimitError(
                f"{where}: shape {shape} brings the matrices' size beyond "
                f"MAX_ELEMENTS = {_limits.MAX_ELEMENTS}",
                limit="MAX_ELEMENTS",
                value=shape,
            )


def _read_nodes(raw_nodes: list, placeholders: list[ca.SX]) -> list[ca.SX]:
    out: list[ca.SX] = []
    unary, binary = ca.SX.unary, ca.SX.binary
    for i, raw in enumerate(raw_nodes):
        where = f"nodes[{i}]"
        if not isinstance(raw, list) or not raw or not isinstance(raw[0], str):
            raise SerializationError(f"{where}: must be a list [op, args...]")
        op, args = raw[0], raw[1:]
        if op == "sym":
            if len(args) != 1 or not isinstance(args[0], str):
                raise SerializationError(f"{where}: 'sym' takes one symbol name")
            try:
                out.append(symbol_from_name(args[0]).sx)
            except SymbolError as exc:
                raise SerializationError(f"{where}: {exc}") from exc
        elif op == "const":
            if len(args) != 1:
                raise SerializationError(f"{where}: 'const' takes one number")
            out.append(ca.SX(_const_in(args[0], where)))
        elif op == "custom":
            if len(args) != 1:
                raise SerializationError(f"{where}: 'custom' takes one index")
            out.append(placeholders[_index(args[0], len(placeholders), where)])
        elif op in _OPS:
            code, arity = _OPS[op]
            if len(args) != arity:
                raise SerializationError(f"{where}: {op!r} takes {arity} argument(s)")
            if not all(type(a) is int and 0 <= a < i for a in args):
                for a in args:
                    _index(a, i, where)  # raises, naming the bad operand
            out.append(
                unary(code, out[args[0]])
                if arity == 1
                else binary(code, out[args[0]], out[args[1]])
            )
        else:
            raise SerializationError(
                f"{where}: unknown operation {op!r}; known: sym, const, custom, " + ", ".join(_OPS)
            )
    return out


def gradient_from_json(doc: Mapping[str, Any]) -> dict[Symbol, Expr]:
    """Read an augmented gradient serialized as ``to_json({sym.name: expr})``."""
    raw = from_json(doc)
    if not isinstance(raw, dict):
        raise SerializationError("a gradient document's root must be an object")
    try:
        return {symbol_from_name(k): v for k, v in raw.items()}
    except SymbolError as exc:
        raise SerializationError(f"gradient key: {exc}") from exc
