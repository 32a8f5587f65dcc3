"""Differentiable logic (thesis §3): True = 1, False = 0, with gradients that say which way
to move to change a truth value.

* ``gt(a, b) = (1 + tanh((a − b)·R)) / 2`` with ∇gt := ∇a − ∇b, ``lt(a, b) = gt(b, a)``
* ``logic_not(a) = 1 − a`` (∇ = −∇a, the true derivative)
* ``logic_and(a, b) = a·b`` with ∇ := ∇a + ∇b
* ``logic_or(a, b) = not(and(not a, not b))`` (De Morgan), so ∇ = ∇a + ∇b

The overridden gradients are what lock-exploration needs: the true derivative of the
steep tanh is 0 almost everywhere and huge at the threshold, the override is not.
"""

from __future__ import annotations

from typing import Any

from ._expr import is_symbolic
from ._functions import tanh
from ._gradient import augment

__all__ = ["DEFAULT_SHARPNESS", "gt", "logic_and", "logic_not", "logic_or", "lt"]

#: R of ``gt``: the steepness of the tanh step (the original system used 1e10 as well).
DEFAULT_SHARPNESS = 1e10


def gt(a: Any, b: Any, *, sharpness: float = DEFAULT_SHARPNESS) -> Any:
    """≈1 where a > b, ≈0 where a < b, 1/2 at a = b; ∇gt(a, b) = ∇a − ∇b."""
    value = (1 + tanh((a - b) * sharpness)) / 2
    if not (is_symbolic(a) or is_symbolic(b)):
        return value
    return augment(value, gradient_of=a - b)


def lt(a: Any, b: Any, *, sharpness: float = DEFAULT_SHARPNESS) -> Any:
    """≈1 where a < b: ``gt(b, a)``."""
    return gt(b, a, sharpness=sharpness)


def logic_not(a: Any) -> Any:
    """1 − a."""
    return 1 - a


def logic_and(a: Any, b: Any) -> Any:
    """a·b with ∇ := ∇a + ∇b."""
    value = a * b
    if not (is_symbolic(a) or is_symbolic(b)):
        return value
    return augment(value, gradient_of=a + b)


def logic_or(a: Any, b: Any) -> Any:
    """not(and(not a, not b)) = 1 − (1 − a)(1 − b); ∇ = ∇a + ∇b."""
    return logic_not(logic_and(logic_not(a), logic_not(b)))
