"""The rows of the QP controller: each constraint or soft goal as bounds on its augmented
Jacobian times the controlled velocities (see :mod:`._qp` for the problem they make)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca

from .. import math as km

__all__ = ["DT", "Row", "constraint_rows", "velocity_level"]

DT = km.Position("kineverse/qp/dt")  # Δt, the compiled matrices' last input


@dataclass
class Row:
    """One constraint row: ``lower ≤ grad·u (+ slack) ≤ upper``."""

    name: str
    grad: list[Any]
    lower: Any
    upper: Any
    soft: float | None = None


def velocity_level(expr: km.Expr, controlled: frozenset[km.Symbol]) -> bool:
    """Whether ``expr`` mentions a controlled velocity (else it is a position-level
    constraint, differentiated over Δt)."""
    return bool(km.free_symbols(expr) & controlled)


def constraint_rows(
    name: str,
    lower: Any,
    upper: Any,
    expr: Any,
    symbols: list[km.Symbol],
    cset: frozenset[km.Symbol],
    box_lo: dict,
    box_hi: dict,
    soft: float | None,
) -> list[Row]:
    """The QP rows of ``lower ≤ expr ≤ upper`` (none for a bound on a controlled velocity
    itself: it tightens that velocity's box ``box_lo``/``box_hi`` instead); ``soft``: the
    weight of its slack, None for a hard constraint."""
    e = km.as_expr(expr)
    if velocity_level(e, cset):
        if soft is None and e.sx.is_symbolic() and not e.nodes:
            sym = next(iter(km.free_symbols(e)))
            if sym in box_lo and km.free_symbols(e) == {sym}:  # a bound on u itself
                box_lo[sym] = km.maximum(box_lo[sym], lower)
                box_hi[sym] = km.minimum(box_hi[sym], upper)
                return []
        usx = ca.vertcat(*[s.sx for s in symbols])
        grad = km.as_expr(ca.jacobian(e.value_sx, usx))
        at_zero = km.subs(e, {s: 0.0 for s in symbols})
        return [
            Row(
                name,
                [grad[0, j] for j in range(len(symbols))],
                km.as_expr(lower) - at_zero,
                km.as_expr(upper) - at_zero,
                soft,
            )
        ]
    jac = km.jacobian(e, symbols)
    return [
        Row(
            name,
            [jac[0, j] for j in range(len(symbols))],
            (km.as_expr(lower) - e) / DT,
            (km.as_expr(upper) - e) / DT,
            soft,
        )
    ]
