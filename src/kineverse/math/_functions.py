"""Elementwise functions and matrix builders that work on numbers and expressions alike.

Each function returns a numpy result for numeric arguments (numbers, numpy arrays) and an
:class:`~kineverse.math.Expr` as soon as one argument is symbolic, so code written with them
(the spatial types, joint models) serves both numeric and symbolic use. For the absolute
value use the builtin ``abs()``, which works on both.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import casadi as ca
import numpy as np

from ._expr import Expr, _binary, _make, is_symbolic, matrix_from, stack

__all__ = [
    "acos",
    "acosh",
    "asin",
    "asinh",
    "atan",
    "atan2",
    "atanh",
    "ceil",
    "clip",
    "cos",
    "cosh",
    "exp",
    "eye",
    "floor",
    "hstack",
    "if_else",
    "log",
    "matrix",
    "maximum",
    "minimum",
    "power",
    "sign",
    "sin",
    "sinh",
    "sqrt",
    "tan",
    "tanh",
    "vector",
    "vstack",
    "zeros",
]


def _numeric(value: Any) -> Any:
    return np.asarray(value, dtype=float) if isinstance(value, (ca.DM, list, tuple)) else value


def _unary(np_f: Callable, ca_f: Callable, name: str) -> Callable[[Any], Any]:
    def f(x: Any) -> Any:
        if isinstance(x, Expr):
            return _make(ca_f(x.sx), x.nodes)
        if isinstance(x, ca.SX):
            return _make(ca_f(x), None)
        return np_f(_numeric(x))

    f.__name__ = f.__qualname__ = name
    f.__doc__ = f"Elementwise {name}; numpy for numeric input, an Expr for symbolic input."
    return f


sin = _unary(np.sin, ca.sin, "sin")
cos = _unary(np.cos, ca.cos, "cos")
tan = _unary(np.tan, ca.tan, "tan")
asin = _unary(np.arcsin, ca.asin, "asin")
acos = _unary(np.arccos, ca.acos, "acos")
atan = _unary(np.arctan, ca.atan, "atan")
sinh = _unary(np.sinh, ca.sinh, "sinh")
cosh = _unary(np.cosh, ca.cosh, "cosh")
tanh = _unary(np.tanh, ca.tanh, "tanh")
asinh = _unary(np.arcsinh, ca.asinh, "asinh")
acosh = _unary(np.arccosh, ca.acosh, "acosh")
atanh = _unary(np.arctanh, ca.atanh, "atanh")
exp = _unary(np.exp, ca.exp, "exp")
log = _unary(np.log, ca.log, "log")
sqrt = _unary(np.sqrt, ca.sqrt, "sqrt")
sign = _unary(np.sign, ca.sign, "sign")
floor = _unary(np.floor, ca.floor, "floor")
ceil = _unary(np.ceil, ca.ceil, "ceil")


def _binary_fn(np_f: Callable, ca_f: Callable, name: str) -> Callable[[Any, Any], Any]:
    def f(a: Any, b: Any) -> Any:
        if is_symbolic(a) or is_symbolic(b):
            return _binary(ca_f, name, a, b)
        return np_f(_numeric(a), _numeric(b))

    f.__name__ = f.__qualname__ = name
    f.__doc__ = f"Elementwise {name}; numpy for numeric input, an Expr for symbolic input."
    return f


atan2 = _binary_fn(np.arctan2, ca.atan2, "atan2")
"""atan2(y, x), the angle of the point (x, y)."""
power = _binary_fn(np.power, ca.power, "power")
minimum = _binary_fn(np.minimum, ca.fmin, "minimum")
greater_equal = _binary_fn(np.greater_equal, ca.ge, "greater_equal")
less = _binary_fn(np.less, ca.lt, "less")
maximum = _binary_fn(np.maximum, ca.fmax, "maximum")


def clip(x: Any, lower: Any, upper: Any) -> Any:
    """min(max(x, lower), upper), elementwise."""
    return minimum(maximum(x, lower), upper)


def if_else(condition: Any, then: Any, otherwise: Any) -> Any:
    """``then`` where ``condition`` is non-zero, else ``otherwise`` (elementwise).

    Both branches are evaluated; guard divisions and roots in the branch not taken.
    """
    if not (is_symbolic(condition) or is_symbolic(then) or is_symbolic(otherwise)):
        return np.where(_numeric(condition) != 0, _numeric(then), _numeric(otherwise))
    cond = condition if is_symbolic(condition) else _make(ca.SX(condition), None)
    picked = _binary(lambda c, t: ca.if_else(c, t, 0.0), "select", cond, then)
    rest = _binary(lambda c, o: ca.if_else(c, 0.0, o), "select", cond, otherwise)
    return picked + rest


def matrix(rows: Sequence[Sequence[Any]]) -> Any:
    """A matrix from rows of scalars: numpy if all are numbers, else an Expr."""
    if any(is_symbolic(item) for row in rows for item in row):
        return matrix_from(rows)
    return np.array(rows, dtype=float)


def vector(items: Sequence[Any]) -> Any:
    """A vector: a 1-D numpy array if all items are numbers, else an (n, 1) Expr."""
    if any(is_symbolic(item) for item in items):
        return matrix_from([[item] for item in items])
    return np.array(items, dtype=float)


def vstack(parts: Sequence[Any]) -> Any:
    """Vertical concatenation (1-D numpy parts count as columns)."""
    if any(is_symbolic(p) for p in parts):
        return stack(parts)
    return np.concatenate([np.asarray(p, dtype=float) for p in parts], axis=0)


def hstack(parts: Sequence[Any]) -> Any:
    """Horizontal concatenation."""
    if any(is_symbolic(p) for p in parts):
        return stack(parts, horizontal=True)
    return np.hstack([np.asarray(p, dtype=float) for p in parts])


def eye(n: int) -> np.ndarray:
    """The n×n identity (numeric; mixes with expressions in any operation)."""
    return np.eye(n)


def zeros(rows: int, cols: int | None = None) -> np.ndarray:
    """A numeric zero vector (``cols`` omitted) or matrix."""
    return np.zeros(rows if cols is None else (rows, cols))
