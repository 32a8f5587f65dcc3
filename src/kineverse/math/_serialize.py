"""Language-neutral JSON form of expressions (format ``kineverse.expr``, version 1).

The format is specified in ``docs/serialization.md``: a node table in which every shared
sub-expression appears once (``["sin", 3]``, ``["add", 4, 5]``, ``["sym", "a__position"]``,
``["const", 2.0]``, ``["custom", k]``), matrices as row-major lists of node indices, custom
gradient nodes as records of expression indices, and a root mirroring the structure.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import casadi as ca

from ..errors import LimitError, SerializationError, SymbolError
from ._expr import CustomNode, Expr, _make, as_expr
from ._symbols import Symbol, symbol_from_name, symbol_from_sx

__all__ = [
    "FORMAT",
    "MAX_DEPTH",
    "MAX_ELEMENTS",
    "MAX_INT",
    "MAX_NODES",
    "VERSION",
    "from_json",
    "gradient_from_json",
    "to_json",
]

FORMAT = "kineverse.expr"
VERSION = 1

# Limits of what reading a document may cost (docs/serialization.md, "Limits"): an input
# beyond one raises LimitError naming it, before anything of its size is allocated.
#: Entries of a node table.
MAX_NODES = 5_000_000
#: Cost of all matrices of a document: the sum of rows·columns + rows + columns (CasADi
#: allocates per column even for an empty matrix, so a 0×N shape costs N).
MAX_ELEMENTS = 10_000_000
#: Nesting of a root, of decoded values, and of custom nodes inside custom nodes.
MAX_DEPTH = 100
#: Largest magnitude of an integer (64-bit signed), in constants and in model data.
MAX_INT = 2**63 - 1

_UNARY = (
    "neg exp log sqrt sq twice sin cos tan asin acos atan floor ceil fabs sign not erf "
    "inv sinh cosh tanh asinh acosh atanh erfinv log1p expm1"
).split()
_BINARY = (
    "add sub mul div pow constpow lt le eq ne and or if_else_zero fmin fmax atan2 "
    "copysign fmod hypot remainder"
).split()
_OPS: dict[str, tuple[int, int]] = {
    **{n: (getattr(ca, "OP_" + n.upper()), 1) for n in _UNARY},
    **{n: (getattr(ca, "OP_" + n.upper()), 2) for n in _BINARY},
}
_NAMES = {code: name for name, (code, _) in _OPS.items()}


def _const_out(value: float) -> Any:
    return value if math.isfinite(value) else str(value)


def check_int(value: int, where: str) -> int:
    """``value`` if its magnitude is at most :data:`MAX_INT`, else LimitError."""
    if -MAX_INT - 1 <= value <= MAX_INT:
        return value
    raise LimitError(
        f"{where}: integer of {value.bit_length()} bits exceeds MAX_INT (64-bit)",
        limit="MAX_INT",
        value=value.bit_length(),
    )


def check_depth(depth: int, where: str) -> None:
    if depth > MAX_DEPTH:
        raise LimitError(
            f"{where}: nested deeper than MAX_DEPTH = {MAX_DEPTH}", limit="MAX_DEPTH", value=depth
        )


def _const_in(value: Any, where: str) -> float:
    if isinstance(value, str) and value in ("inf", "-inf", "nan"):
        return float(value)
    if isinstance(value, int) and not isinstance(value, bool):
        return float(check_int(value, where))
    if isinstance(value, float):
        return value
    raise SerializationError(f"{where}: constant must be a number or 'inf'/'-inf'/'nan'")


# -- writing ---------------------------------------------------------------------------------------
def to_json(tree: Any) -> dict[str, Any]:
    """Serialize an expression, or a list/dict (str keys) of them, to a JSON-ready dict.

    Augmented gradients serialize as ``{symbol.name: expr}``; read them back with
    :func:`gradient_from_json`.
    """
    exprs: list[Expr] = []

    def walk(value: Any) -> Any:
        if isinstance(value, Mapping):
            out = {}
            for key, sub in value.items():
                if not isinstance(key, str):
                    key = key.name if isinstance(key, Symbol) else None
                    if key is None:
                        raise SerializationError("object keys must be strings or typed symbols")
                out[key] = walk(sub)
            return out
        if isinstance(value, (list, tuple)):
            return [walk(v) for v in value]
        exprs.append(as_expr(value))
        return len(exprs) - 1

    root = walk(tree)
    records, custom_index = _customs(exprs)
    nodes, data = _node_table(exprs, custom_index)
    return {
        "format": FORMAT,
        "version": VERSION,
        "nodes": nodes,
        "exprs": [{"shape": list(e.shape), "data": d} for e, d in zip(exprs, data, strict=True)],
        "customs": [
            {"value": v, "base": b, "entries": [list(x) for x in ent]} for v, b, ent in records
        ],
        "root": root,
    }


def _customs(
    exprs: list[Expr],
) -> tuple[list[tuple[int, int | None, list[tuple[str, int]]]], dict[int, int]]:
    """The custom nodes the graphs of ``exprs`` really contain (CasADi may have folded a
    placeholder away while the node table kept it), numbered canonically: round by round
    of nesting, in the order CasADi lists the placeholders of the graph. Appends each
    node's value, base and entries to ``exprs``; returns the records and placeholder key →
    custom index, so that equal structures give equal documents."""
    records: list[tuple[int, int | None, list[tuple[str, int]]]] = []
    index: dict[int, int] = {}
    fresh = list(range(len(exprs)))
    while fresh:
        table: dict[int, CustomNode] = {}
        for j in fresh:
            table.update(exprs[j].nodes or {})
        if not table:
            break
        graph = [ca.vec(exprs[j].sx) for j in fresh]
        found = [n for n in map(table.get, _keys(ca.vertcat(*graph))) if n is not None]
        fresh = []
        for node in found:
            if node.key in index:
                continue
            index[node.key] = len(records)
            first = len(exprs)
            exprs.append(node.value)
            if node.base is not None:
                exprs.append(node.base)
            entries = []
            for sym, entry in node.entries.items():
                entries.append((sym.name, len(exprs)))
                exprs.append(entry)
            records.append((first, None if node.base is None else first + 1, entries))
            fresh.extend(range(first, len(exprs)))
    return records, index


def _keys(sx: ca.SX) -> list[int]:
    return [s.element_hash() for s in ca.symvar(sx)]


def _node_table(exprs: list[Expr], custom_index: dict[int, int]) -> tuple[list, list[list[int]]]:
    if not exprs:
        return [], []
    flat = [ca.densify(ca.vec(e.sx.T)) for e in exprs]  # row-major elements
    out = ca.vertcat(*flat) if flat else ca.SX(0, 1)
    inputs = ca.symvar(out)
    f = ca.Function(
        "serialize",
        [ca.vertcat(*inputs) if inputs else ca.SX(0, 1)],
        [out],
        {"live_variables": False},
    )
    nodes: list[list[Any]] = []
    slot: dict[int, int] = {}  # work index -> node index
    elements: list[int] = [0] * out.numel()
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        if op == ca.OP_OUTPUT:
            elements[f.instruction_output(k)[1]] = slot[f.instruction_input(k)[0]]
            continue
        target = f.instruction_output(k)[0]
        if op == ca.OP_INPUT:
            sym = inputs[f.instruction_input(k)[1]]
            key = sym.element_hash()
            if key in custom_index:
                nodes.append(["custom", custom_index[key]])
            else:
                typed = symbol_from_sx(sym)
                if typed is None:
                    raise SerializationError(
                        f"symbol {sym.name()!r} is not a typed symbol and cannot be serialized"
                    )
                nodes.append(["sym", typed.name])
        elif op == ca.OP_CONST:
            nodes.append(["const", _const_out(float(f.instruction_constant(k)))])
        elif op in _NAMES:
            args = f.instruction_input(k)
            arity = _OPS[_NAMES[op]][1]
            nodes.append([_NAMES[op], *[slot[a] for a in args[:arity]]])
        else:
            raise SerializationError(f"CasADi operation code {op} has no serialized form")
        slot[target] = len(nodes) - 1
    data, start = [], 0
    for e in exprs:
        n = e.shape[0] * e.shape[1]
        data.append(elements[start : start + n])
        start += n
    return nodes, data


# -- reading ---------------------------------------------------------------------------------------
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
    if len(raw_nodes) > MAX_NODES:
        raise LimitError(
            f"document: {len(raw_nodes)} nodes exceed MAX_NODES = {MAX_NODES}",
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
        if rows > MAX_ELEMENTS or cols > MAX_ELEMENTS:  # keeps the product small
            total = MAX_ELEMENTS + 1
        else:
            total += rows * cols + rows + cols
        if total > MAX_ELEMENTS:
            raise LimitError(
                f"{where}: shape {shape} brings the matrices' size beyond "
                f"MAX_ELEMENTS = {MAX_ELEMENTS}",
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
