"""Lock exploration (thesis Algorithm 1): from one goal, find the constraints that block
every direction of its gradient and add sub-goals that open their symbolic bounds,
recursively — with no knowledge of the mechanism beyond its constraints."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import casadi as ca

from .. import math as km
from ..model import Constraint
from ._qp import SoftConstraint

__all__ = ["explore_goals"]

_BLOCKED = 1e-6


def _value(expr: Any, state: Mapping[km.Symbol, float]) -> float:
    e = km.as_expr(expr)
    return float(km.subs(e, {s: state.get(s, 0.0) for s in km.free_symbols(e)}))


def _open_value(bound: km.Expr) -> float | None:
    """The bound with every logic (custom) node set to true = 1: how far it opens."""
    if not bound.nodes:
        return None
    nodes = list(bound.nodes.values())
    opened = ca.substitute(
        bound.sx, ca.vertcat(*[n.placeholder for n in nodes]), ca.DM.ones(len(nodes))
    )
    return float(ca.evalf(opened)) if opened.is_constant() else None


def explore_goals(
    goal: SoftConstraint,
    constraints: Mapping[Any, Constraint],
    state: Mapping[km.Symbol, float],
    *,
    weight: float | None = None,
) -> list[SoftConstraint]:
    """The goal plus one unlock goal per velocity bound that blocks progress.

    For an unsatisfied goal, every velocity v in its gradient is checked against the
    velocity constraints on v: a bound that is (numerically) zero in the direction the goal
    needs, but symbolic, blocks it; the sub-goal asks that bound to open to half of its
    value with all its logic conditions true. Sub-goals are explored the same way.
    """
    weight = goal.weight if weight is None else weight
    by_velocity: dict[km.Symbol, list[tuple[Any, Constraint]]] = {}
    for name, c in constraints.items():
        e = km.as_expr(c.expr)
        if not e.nodes and e.sx.is_symbolic():
            sym = next(iter(km.free_symbols(e)))
            if sym.order == 1:
                by_velocity.setdefault(sym, []).append((name, c))
    goals = [goal]
    queue = [goal]
    opened: set[tuple[int, str]] = set()
    while queue:
        g = queue.pop(0)
        value = _value(g.expr, state)
        lower, upper = _value(g.lower, state), _value(g.upper, state)
        need = 1.0 if value < lower else -1.0 if value > upper else 0.0
        if need == 0.0:
            continue
        for key, entry in km.gradient(g.expr).items():
            slope = _value(entry, state)
            if abs(slope) < 1e-12:
                continue
            direction = need * slope
            for name, c in by_velocity.get(key, []):
                side = "upper" if direction > 0 else "lower"
                bound = km.as_expr(getattr(c, side))
                if abs(_value(bound, state)) > _BLOCKED or not km.free_symbols(bound):
                    continue
                if (id(c), side) in opened:
                    continue
                opened.add((id(c), side))
                full = _open_value(bound)
                level = 0.5 * (abs(full) if full else 1e-2)
                sub = SoftConstraint(
                    f"unlock {name} ({side})",
                    level if side == "upper" else -km.DEFAULT_SHARPNESS,
                    km.DEFAULT_SHARPNESS if side == "upper" else -level,
                    bound,
                    weight,
                )
                goals.append(sub)
                queue.append(sub)
    return goals
