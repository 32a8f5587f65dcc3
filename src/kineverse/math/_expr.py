"""Symbolic expressions: a thin, immutable wrapper around CasADi SX.

An :class:`Expr` holds a CasADi ``SX`` graph (a scalar or a matrix) and, only when custom
gradient entries are involved, a table of *custom nodes*. A custom node is a scalar
placeholder symbol inside the graph that stands for a value whose augmented gradient is not
the true derivative of that value (extra entries, overridden entries). The common case —
forward kinematics without custom entries — carries no table at all, so an operation costs
one CasADi operation plus one small Python object.

Operators follow numpy: ``*`` is elementwise, ``@`` is the matrix product, scalars
broadcast. Plain numbers, numpy arrays and CasADi matrices mix with expressions in any
order.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Union

import casadi as ca
import numpy as np

from ..errors import ExpressionError, ShapeError

if TYPE_CHECKING:  # pragma: no cover
    from ._symbols import Symbol

__all__ = ["Expr", "ExprLike", "as_expr", "is_symbolic"]

#: Anything that converts to an expression: numbers, numpy arrays, CasADi matrices, Exprs.
ExprLike = Union["Expr", float, int, np.ndarray, ca.SX, ca.DM]

Nodes = Mapping[int, "CustomNode"]


class CustomNode:
    """A scalar value whose augmented gradient is given explicitly.

    The augmented gradient of the node is ``{**∇(base), **entries}`` where ``base`` defaults
    to ``value``: entries for keys absent from ``∇(base)`` are *extra* entries, entries for
    keys present are *overridden* ones, and a ``base`` different from ``value`` replaces the
    default gradient as a whole (differentiable logic: ``∇gt(a, b) := ∇(a − b)``).
    """

    __slots__ = ("_gradient", "base", "entries", "placeholder", "value")

    def __init__(
        self,
        value: Expr,
        base: Expr | None,
        entries: Mapping[Symbol, Expr],
        *,
        placeholder: ca.SX | None = None,
    ) -> None:
        self.placeholder: ca.SX = ca.SX.sym("_custom") if placeholder is None else placeholder
        self.value = value
        self.base = base
        self.entries = dict(entries)
        self._gradient: dict[Symbol, Expr] | None = None

    @property
    def key(self) -> int:
        return self.placeholder.element_hash()


def _merge(a: Nodes | None, b: Nodes | None) -> Nodes | None:
    if a is None or a is b:
        return b
    if b is None:
        return a
    return {**a, **b}


def _make(sx: ca.SX, nodes: Nodes | None) -> Expr:
    e = object.__new__(Expr)
    e.sx = sx
    e.nodes = nodes
    e._cache = None
    return e


def _to_sx(value: Any) -> ca.SX:
    """Convert a constant (number, nested list, numpy array, DM) to an SX matrix."""
    if isinstance(value, ca.SX):
        return value
    if isinstance(value, (ca.DM, float, int, np.floating, np.integer)):
        return ca.SX(value)
    arr = np.asarray(value)
    if arr.dtype == object:
        raise ExpressionError(
            f"cannot convert {type(value).__name__} to an expression; build matrices that "
            "contain expressions with kineverse.math.matrix"
        )
    if arr.ndim > 2:
        raise ShapeError(f"expressions are at most 2-D, got an array of shape {arr.shape}")
    return ca.SX(ca.DM(arr.astype(float)))


def _unwrap(value: Any) -> tuple[Any, Nodes | None]:
    """Split an operand into something CasADi accepts and its custom-node table."""
    if isinstance(value, Expr):
        return value.sx, value.nodes
    if isinstance(value, (float, int, ca.SX)):
        return value, None
    return _to_sx(value), None


def as_expr(value: ExprLike) -> Expr:
    """Return ``value`` as an :class:`Expr` (an Expr is returned unchanged)."""
    if isinstance(value, Expr):
        return value
    if type(value) is float and value == value:  # limits: few values, Exprs are immutable
        key = (value, math.copysign(1.0, value))  # 0.0 and -0.0 differ
        found = _CONSTANTS.get(key)
        if found is None:
            found = _make(ca.SX(value), None)
            if len(_CONSTANTS) < 4096:
                _CONSTANTS[key] = found
        return found
    return _make(_to_sx(value), None)


_CONSTANTS: dict[tuple[float, float], Expr] = {}


def is_symbolic(value: Any) -> bool:
    """True for Exprs and CasADi SX, i.e. operands that need the symbolic code path."""
    return isinstance(value, (Expr, ca.SX))


def _binary(op: Callable[[Any, Any], ca.SX], name: str, a: Any, b: Any) -> Expr:
    asx, an = _unwrap(a)
    bsx, bn = _unwrap(b)
    try:
        result = op(asx, bsx)
    except (RuntimeError, NotImplementedError) as exc:
        raise ShapeError(
            f"cannot {name} operands of shapes {_shape_of(asx)} and {_shape_of(bsx)}"
        ) from exc
    return _make(result, _merge(an, bn))


def _shape_of(value: Any) -> tuple[int, ...]:
    return tuple(value.shape) if hasattr(value, "shape") else ()


class Expr:
    """An immutable symbolic scalar or matrix expression (CasADi SX based).

    Construct from a number, a nested list or array of numbers, or a CasADi matrix.
    Build expressions that contain symbols with the operators, the elementwise functions of
    :mod:`kineverse.math` and :func:`kineverse.math.matrix`.
    """

    __slots__ = ("__weakref__", "_cache", "nodes", "sx")
    __array_ufunc__ = None  # numpy defers to our reflected operators
    __array_priority__ = 1000

    sx: ca.SX
    nodes: Nodes | None
    _cache: dict[str, Any] | None

    def __init__(self, value: ExprLike = 0.0) -> None:
        if isinstance(value, Expr):
            self.sx, self.nodes = value.sx, value.nodes
        else:
            self.sx, self.nodes = _to_sx(value), None
        self._cache = None

    # -- structure ---------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, columns)``; a scalar is ``(1, 1)``, a column vector ``(n, 1)``."""
        return self.sx.shape

    @property
    def is_scalar(self) -> bool:
        return self.sx.shape == (1, 1)

    @property
    def is_constant(self) -> bool:
        """True when the expression contains no symbols at all."""
        return self.value_sx.is_constant()

    @property
    def has_custom_gradient(self) -> bool:
        """True when some part of the expression carries custom gradient entries."""
        return bool(self.nodes)

    @property
    def T(self) -> Expr:
        return _make(self.sx.T, self.nodes)

    def _cached(self, key: str, compute: Callable[[], Any]) -> Any:
        if self._cache is None:
            self._cache = {}
        try:
            return self._cache[key]
        except KeyError:
            value = self._cache[key] = compute()
            return value

    @property
    def value_sx(self) -> ca.SX:
        """The plain CasADi graph of the value, with every custom node resolved."""
        if not self.nodes:
            return self.sx
        return self._cached("value", self._resolve)

    def _resolve(self) -> ca.SX:
        nodes = list((self.nodes or {}).values())
        return ca.substitute(
            self.sx,
            ca.vertcat(*[n.placeholder for n in nodes]),
            ca.vertcat(*[n.value.value_sx for n in nodes]),
        )

    # -- conversion --------------------------------------------------------------------------
    def to_numpy(self) -> np.ndarray:
        """The value of a constant expression as a 2-D numpy array.

        Raises:
            ExpressionError: if the expression still contains symbols.
        """
        value = self.value_sx
        if not value.is_constant():
            names = ", ".join(sorted(str(s) for s in ca.symvar(value)))
            raise ExpressionError(
                f"expression is not constant, it still depends on {names}; substitute values "
                "for them first (Expr.subs) or compile it (kineverse.math.compile)"
            )
        return np.array(ca.evalf(value), dtype=float).reshape(value.shape)

    def __float__(self) -> float:
        if not self.is_scalar:
            raise ShapeError(f"only a 1x1 expression converts to float, this one is {self.shape}")
        return float(self.to_numpy()[0, 0])

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        arr = self.to_numpy()
        return arr if dtype is None else arr.astype(dtype)

    def __bool__(self) -> bool:
        raise ExpressionError(
            "the truth value of an expression is undefined; use kineverse.math.gt/lt for "
            "differentiable logic or float(expr) for a constant"
        )

    def __repr__(self) -> str:
        text = str(self.value_sx)
        if len(text) > 400:
            text = text[:400] + "..."
        return f"Expr({text})"

    def __str__(self) -> str:
        return str(self.value_sx)

    # -- element access -------------------------------------------------------------------------
    def __getitem__(self, key: Any) -> Expr:
        rows, cols = self.sx.shape
        if not isinstance(key, tuple) and rows != 1 and cols != 1:
            raise ShapeError(
                f"a {rows}x{cols} matrix needs two indices, e.g. expr[i, j] or expr[i, :]"
            )
        try:
            return _make(self.sx[key], self.nodes)
        except (RuntimeError, IndexError) as exc:
            raise ShapeError(f"index {key!r} is out of range for shape {self.shape}") from exc

    def __len__(self) -> int:
        rows, cols = self.sx.shape
        if rows != 1 and cols != 1:
            raise ShapeError(f"len() is defined for vectors only, this is {rows}x{cols}")
        return rows * cols

    def __iter__(self) -> Iterator[Expr]:
        for i in range(len(self)):
            yield self[i]

    def reshape(self, rows: int, cols: int) -> Expr:
        """Row-major reshape, as numpy does."""
        try:
            return _make(ca.reshape(self.sx.T, cols, rows).T, self.nodes)
        except RuntimeError as exc:
            raise ShapeError(f"cannot reshape {self.shape} to ({rows}, {cols})") from exc

    # -- arithmetic ----------------------------------------------------------------------------
    def __add__(self, other: ExprLike) -> Expr:
        return _binary(ca.plus, "add", self, other)

    def __radd__(self, other: ExprLike) -> Expr:
        return _binary(ca.plus, "add", other, self)

    def __sub__(self, other: ExprLike) -> Expr:
        return _binary(ca.minus, "subtract", self, other)

    def __rsub__(self, other: ExprLike) -> Expr:
        return _binary(ca.minus, "subtract", other, self)

    def __mul__(self, other: ExprLike) -> Expr:
        return _binary(ca.times, "multiply", self, other)

    def __rmul__(self, other: ExprLike) -> Expr:
        return _binary(ca.times, "multiply", other, self)

    def __truediv__(self, other: ExprLike) -> Expr:
        return _binary(ca.rdivide, "divide", self, other)

    def __rtruediv__(self, other: ExprLike) -> Expr:
        return _binary(ca.rdivide, "divide", other, self)

    def __pow__(self, other: ExprLike) -> Expr:
        return _binary(ca.power, "raise to the power of", self, other)

    def __rpow__(self, other: ExprLike) -> Expr:
        return _binary(ca.power, "raise to the power of", other, self)

    def __matmul__(self, other: ExprLike) -> Expr:
        return _binary(_mtimes, "matrix-multiply", self, _column(other))

    def __rmatmul__(self, other: ExprLike) -> Expr:
        return _binary(_mtimes, "matrix-multiply", other, self)

    def __neg__(self) -> Expr:
        return _make(-self.sx, self.nodes)

    def __pos__(self) -> Expr:
        return self

    def __abs__(self) -> Expr:
        return _make(ca.fabs(self.sx), self.nodes)

    # -- symbolic services (implemented in _gradient) --------------------------------------------
    @property
    def free_symbols(self) -> frozenset[Symbol]:
        """V(e): the typed symbols the value depends on."""
        from ._gradient import free_symbols

        return free_symbols(self)

    def gradient(self) -> dict[Symbol, Expr]:
        """The augmented gradient ∇e (see :func:`kineverse.math.gradient`)."""
        from ._gradient import gradient

        return gradient(self)

    def tangent(self) -> Expr:
        """ė = Σ_k ∇e[k]·k (see :func:`kineverse.math.tangent`)."""
        from ._gradient import tangent

        return tangent(self)

    def subs(self, assignment: Mapping[Symbol, ExprLike]) -> Expr:
        """Substitute values for symbols (see :func:`kineverse.math.subs`)."""
        from ._gradient import subs

        return subs(self, assignment)

    def is_identical(self, other: ExprLike) -> bool:
        """Structural identity: the same graph, constants and custom gradient entries.

        Linear in the size of the (shared) graph, unlike a tree comparison.
        """
        from ._serialize import to_json

        return to_json(self) == to_json(as_expr(other))


def _mtimes(a: Any, b: Any) -> Any:
    """``ca.mtimes(a, b)``; for two dense SX matrices as ``ca.mac(a, b, zeros)``, which is
    what mtimes computes then (the same graph) without its overload dispatch (~10 µs of a
    4×4 product's ~35: URDF loading multiplies one per link)."""
    if type(a) is ca.SX and type(b) is ca.SX:
        rows, inner = a.shape
        if inner == b.size1() and rows > 1 and inner > 1 and a.is_dense() and b.is_dense():
            cols = b.size2()
            zeros = _ZEROS.get((rows, cols))
            if zeros is None:
                zeros = ca.SX.zeros(rows, cols)
                if len(_ZEROS) < 64:
                    _ZEROS[(rows, cols)] = zeros
            return ca.mac(a, b, zeros)
    return ca.mtimes(a, b)


_ZEROS: dict[tuple[int, int], ca.SX] = {}  # never mutated: mac copies its third operand


def _column(value: Any) -> Any:
    """1-D numpy arrays multiply as column vectors in ``@``."""
    if isinstance(value, np.ndarray) and value.ndim == 1:
        return value.reshape(-1, 1)
    return value


def matrix_from(rows: Sequence[Sequence[Any]]) -> Expr:
    """Build a matrix Expr from rows of scalars (numbers or scalar expressions)."""
    nodes: Nodes | None = None
    sx_rows = []
    for row in rows:
        items = []
        for item in row:
            sx, n = _unwrap(item)
            if n is not None:
                nodes = _merge(nodes, n)
            items.append(sx if isinstance(sx, ca.SX) else ca.SX(sx))
        try:
            sx_rows.append(ca.horzcat(*items))
        except RuntimeError as exc:
            raise ShapeError(f"matrix rows must hold scalars of matching shape: {row!r}") from exc
    try:
        return _make(ca.vertcat(*sx_rows), nodes)
    except RuntimeError as exc:
        raise ShapeError("matrix rows differ in length") from exc


def stack(parts: Sequence[Any], *, horizontal: bool = False) -> Expr:
    """Concatenate expressions vertically (default) or horizontally."""
    nodes: Nodes | None = None
    sxs = []
    for part in parts:
        sx, n = _unwrap(_column(part))
        nodes = _merge(nodes, n)
        sxs.append(sx if isinstance(sx, ca.SX) else ca.SX(sx))
    cat = ca.horzcat if horizontal else ca.vertcat
    try:
        return _make(cat(*sxs), nodes)
    except RuntimeError as exc:
        shapes = [_shape_of(s) for s in sxs]
        raise ShapeError(f"cannot concatenate parts of shapes {shapes}") from exc
