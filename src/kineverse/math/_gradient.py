"""Augmented gradients, tangents, free symbols and substitution.

The augmented gradient ∇e maps next-order symbols to expressions of the shape of ``e``:

* **default entries** ``ẋ: ∂e/∂x`` for every typed symbol ``x`` in the value of ``e``,
  derived lazily with CasADi's AD when asked for;
* **extra entries** for symbols that do not occur in ``e`` (a differential drive's base
  pose gains entries for the wheel velocities);
* **overridden entries** that replace a default one (differentiable logic).

Custom entries live on scalar custom nodes (:class:`CustomNode`): a placeholder symbol in
the graph whose gradient is given. ∇e is then the chain rule through the graph with the
placeholders as inner variables:

    ∇e = Σ_x ∂e/∂x · ẋ  +  Σ_p ∂e/∂p · ∇p

so extra and overridden entries propagate through every operation exactly as true
derivatives do, and an expression without custom nodes pays nothing for them.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import casadi as ca

from ..errors import ShapeError, SymbolError
from ._expr import CustomNode, Expr, ExprLike, Nodes, _make, _merge, _unwrap, as_expr
from ._pretty import Gradient
from ._symbols import Symbol, symbol_from_sx

__all__ = ["augment", "free_symbols", "gradient", "jacobian", "subs", "tangent"]


def _typed(symbols: Iterable[ca.SX], skip: Mapping[int, Any] | None = None) -> list[Symbol]:
    found = []
    for s in symbols:
        key = s.element_hash()
        if skip is not None and key in skip:
            continue
        sym = symbol_from_sx(s)
        if sym is None:
            raise SymbolError(
                f"free symbol {s.name()!r} is not a Kineverse typed symbol; create symbols "
                "with Position('name'), Velocity('name'), ..."
            )
        found.append(sym)
    return found


def _sort_key(s: Symbol) -> tuple[str, int]:
    return (s.dof, s.order)


def free_symbols(e: ExprLike) -> frozenset[Symbol]:
    """V(e): the set of typed symbols that the value of ``e`` depends on.

    Raises:
        SymbolError: if the expression contains a CasADi symbol that is not a typed symbol.
    """
    e = as_expr(e)
    return e._cached("free", lambda: _free_symbols(e))


def _free_symbols(e: Expr) -> frozenset[Symbol]:
    if isinstance(e, Symbol):
        return frozenset((e,))
    if not e.nodes and e.sx.is_constant():  # a number: no walk of the graph (symvar)
        return frozenset()
    return frozenset(_typed(ca.symvar(e.value_sx)))


def _columns(e: Expr, wrt: Sequence[ca.SX]) -> list[Expr]:
    """∂e/∂w for every scalar symbol w, each shaped like e (chain-rule through placeholders)."""
    if not wrt:
        return []
    rows, cols = e.shape
    jac = ca.jacobian(ca.vec(e.sx), ca.vertcat(*wrt))
    return [_make(ca.reshape(jac[:, j], rows, cols), e.nodes) for j in range(len(wrt))]


def _node_gradient(node: CustomNode) -> dict[Symbol, Expr]:
    if node._gradient is None:
        base = gradient(node.base if node.base is not None else node.value)
        node._gradient = {**base, **node.entries}
    return node._gradient


def _compute_gradient(e: Expr) -> dict[Symbol, Expr]:
    nodes = e.nodes or {}
    inner = ca.symvar(e.sx)
    symbols = _typed(inner, skip=nodes)
    placeholders = [nodes[s.element_hash()] for s in inner if s.element_hash() in nodes]
    columns = _columns(e, [s.sx for s in symbols] + [n.placeholder for n in placeholders])
    n = len(symbols)
    result: dict[Symbol, Expr] = {s.derivative(): columns[i] for i, s in enumerate(symbols)}
    for node, col in zip(placeholders, columns[n:], strict=True):
        for key, entry in _node_gradient(node).items():
            term = col * entry
            result[key] = result[key] + term if key in result else term
    return Gradient({k: result[k] for k in sorted(result, key=_sort_key)})


def gradient(e: ExprLike) -> dict[Symbol, Expr]:
    """The augmented gradient ∇e: next-order symbol → expression shaped like ``e``.

    Keys are ordered by DoF name, then order. The result is cached on the expression
    (expressions are immutable); do not mutate the returned dict.
    """
    e = as_expr(e)
    return e._cached("gradient", lambda: _compute_gradient(e))


def tangent(e: ExprLike) -> Expr:
    """The tangent (velocity expression) ė = Σ_k ∇e[k] · k.

    The symbols shift up one order: tangent(a − 2ḃ + c²) = ȧ − 2b̈ + 2cċ.
    """
    e = as_expr(e)
    total: Expr = _make(ca.SX.zeros(*e.shape), None)
    for key, entry in gradient(e).items():
        total = total + entry * key
    return total


def jacobian(e: ExprLike, wrt: Sequence[Symbol]) -> Expr:
    """The augmented Jacobian: row i, column j is ∇(e_i)[wrt_j].

    ``e`` is flattened row-major (a vector keeps its order); ``wrt`` are next-order keys,
    e.g. the velocities a QP controls. Symbols absent from ∇e give zero columns.
    """
    e = as_expr(e)
    flat = e.reshape(e.shape[0] * e.shape[1], 1) if e.shape[1] != 1 else e
    if not flat.nodes:
        # Fast path: only default entries; differentiate directly w.r.t. the integrals.
        integrals = [k.integral().sx if k.order > 0 else ca.SX.sym("_zero") for k in wrt]
        if not integrals:
            return _make(ca.SX(flat.shape[0], 0), None)
        return _make(ca.jacobian(flat.sx, ca.vertcat(*integrals)), None)
    grad = gradient(flat)
    zero = _make(ca.SX.zeros(flat.shape[0], 1), None)
    columns = [grad.get(k, zero) for k in wrt]
    nodes: Nodes | None = None
    for c in columns:
        nodes = _merge(nodes, c.nodes)
    if not columns:
        return _make(ca.SX(flat.shape[0], 0), None)
    return _make(ca.horzcat(*[c.sx for c in columns]), nodes)


def augment(
    value: ExprLike,
    entries: Mapping[Symbol, ExprLike] | None = None,
    *,
    gradient_of: ExprLike | None = None,
) -> Expr:
    """An expression with the value of ``value`` and a custom augmented gradient.

    ∇result = {**∇(gradient_of or value), **entries}: keys of ``entries`` missing from the
    base gradient are extra entries, the others override the default entry. For a matrix
    value each element gets its own custom node; entries are then matrices of the same shape
    (or scalars, which broadcast).

    Example — the x coordinate of a differential-drive base:
        ``augment(Position('x'), {Velocity('wl'): r/2*cos(th), Velocity('wr'): r/2*cos(th)})``
    """
    value = as_expr(value)
    base = None if gradient_of is None else as_expr(gradient_of)
    if base is not None and base.shape != value.shape:
        raise ShapeError(f"gradient_of has shape {base.shape}, the value {value.shape}")
    custom = {k: as_expr(v) for k, v in (entries or {}).items()}
    for key, entry in custom.items():
        if not isinstance(key, Symbol):
            raise SymbolError(f"gradient keys must be typed symbols, got {key!r}")
        if entry.shape not in ((1, 1), value.shape):
            raise ShapeError(f"entry for {key} has shape {entry.shape}, the value {value.shape}")
    rows, cols = value.shape
    nodes: dict[int, CustomNode] = {}
    elements = []
    for i in range(rows):
        row = []
        for j in range(cols):
            node = CustomNode(
                value[i, j],
                None if base is None else base[i, j],
                {k: (v if v.shape == (1, 1) else v[i, j]) for k, v in custom.items()},
            )
            nodes[node.key] = node
            row.append(node.placeholder)
        elements.append(ca.horzcat(*row))
    return _make(ca.vertcat(*elements), nodes)


def subs(e: ExprLike, assignment: Mapping[Symbol, ExprLike]) -> Expr:
    """Substitute values (numbers or expressions) for symbols; a partial assignment is fine.

    Substitution reaches into custom gradient entries too. The default entries of the
    result are the true derivatives of the substituted value (an assigned symbol has none
    left); custom entries are kept, with the assignment substituted into them, because they
    describe how the value moves, not what it is.
    """
    e = as_expr(e)
    if not assignment:
        return e
    keys, values, value_nodes = [], [], None
    for sym, val in assignment.items():
        if not isinstance(sym, Symbol):
            raise SymbolError(f"substitution keys must be typed symbols, got {sym!r}")
        vsx, vn = _unwrap(as_expr(val))
        if vsx.shape != (1, 1):
            raise ShapeError(f"value for {sym} must be a scalar, got shape {vsx.shape}")
        keys.append(sym.sx)
        values.append(vsx)
        value_nodes = _merge(value_nodes, vn)
    return _subs(e, keys, values, value_nodes, {})


def _subs(
    e: Expr, keys: list[ca.SX], values: list[ca.SX], value_nodes: Nodes | None, memo: dict
) -> Expr:
    if not e.nodes:
        return _make(ca.substitute(e.sx, ca.vertcat(*keys), ca.vertcat(*values)), value_nodes)
    new_nodes: dict[int, CustomNode] = {}
    old_ph, new_ph = [], []
    for node in e.nodes.values():
        fresh = memo.get(id(node))
        if fresh is None:
            fresh = CustomNode(
                _subs(node.value, keys, values, value_nodes, memo),
                None if node.base is None else _subs(node.base, keys, values, value_nodes, memo),
                {k: _subs(v, keys, values, value_nodes, memo) for k, v in node.entries.items()},
            )
            memo[id(node)] = fresh
        new_nodes[fresh.key] = fresh
        old_ph.append(node.placeholder)
        new_ph.append(fresh.placeholder)
    sx = ca.substitute(e.sx, ca.vertcat(*keys, *old_ph), ca.vertcat(*values, *new_ph))
    return _make(sx, _merge(new_nodes, value_nodes))
