"""Numeric position limits of symbols, from a model's constraints on the symbols themselves:
what a controller on measured states clips values into (a joint a contact pushed beyond
its limit makes the limit row demand a return within one step, which may be infeasible)."""

from __future__ import annotations

from collections.abc import Iterable

from .. import math as km
from ..model import Model

__all__ = ["position_limits"]


def position_limits(model: Model, symbols: Iterable[km.Symbol]) -> dict[str, tuple[float, float]]:
    """(lower, upper) by DoF name for the position symbols among ``symbols`` that a model
    constraint bounds directly with numbers (the others are left out)."""
    wanted = {s for s in symbols if s.order == 0}
    out: dict[str, tuple[float, float]] = {}
    for c in model.constraints_affecting(wanted).values():
        if isinstance(c.expr, km.Symbol) and c.expr in wanted:
            try:
                out[c.expr.dof] = (float(c.lower), float(c.upper))
            except (TypeError, ValueError):
                continue
    return out
