"""Language-neutral JSON form of expressions (format ``kineverse.expr``, version 1).

The format is specified in ``docs/serialization.md``: a node table in which every shared
sub-expression appears once (``["sin", 3]``, ``["add", 4, 5]``, ``["sym", "a__position"]``,
``["const", 2.0]``, ``["custom", k]``), matrices as row-major lists of node indices, custom
gradient nodes as records of expression indices, and a root mirroring the structure.
This module writes it and holds the format's limits; ``_deserialize`` reads it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import casadi as ca

from ..errors import LimitError, SerializationError
from ._expr import CustomNode, Expr, as_expr
from ._symbols import Symbol, symbol_from_sx

__all__ = [
    "FORMAT",
    "MAX_DEPTH",
    "MAX_ELEMENTS",
    "MAX_INT",
    "MAX_NODES",
    "VERSION",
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
