"""The QP controller of the thesis (Giskard-style).

Decision vector: the controlled velocities u, then one slack per soft constraint.
minimise uᵀW u + sᵀS s subject to box bounds on u and

* position-level constraints ``lower ≤ e ≤ upper``:  (lower − e)/Δt ≤ J u ≤ (upper − e)/Δt,
  J the augmented Jacobian of e w.r.t. the controlled symbols (so a differential drive's
  wheel velocities and differentiable logic's overridden gradients take part);
* velocity-level constraints (e mentions a controlled velocity): lower ≤ e ≤ upper as is,
  ``lower − e|u=0 ≤ (∂e/∂u) u ≤ upper − e|u=0``; a bound on a controlled symbol itself
  tightens its box;
* soft constraints: the same rows plus their slack.

Every matrix of one cycle comes from one compiled function of the state and of the
``parameters`` (symbols whose values change per cycle without being part of the state, e.g.
observed poses or contact points); the problem's shape is fixed, so DAQP warm-starts from
the previous cycle and new parameter values need no recompilation. Δt is an input of the
compiled function too (``solve(state, dt=...)``): a closed loop may run at any period.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from .. import math as km
from ..errors import QPError
from ..model import Constraint
from ._qp_rows import DT, Row, constraint_rows, velocity_level
from ._solvers import make_solver

__all__ = ["ControlledValue", "QPController", "SoftConstraint", "collect_problem"]

_BIG = 1e9  # "unbounded" for the solver


@dataclass(frozen=True, eq=False)
class ControlledValue:
    """A velocity the QP commands, with its bounds (numbers or expressions) and weight."""

    symbol: km.Symbol
    lower: Any = -_BIG
    upper: Any = _BIG
    weight: float = 1.0


@dataclass(frozen=True, eq=False)
class SoftConstraint:
    """``lower ≤ expr ≤ upper`` that may be violated at the cost ``weight``·slack²."""

    name: str
    lower: Any
    upper: Any
    expr: Any
    weight: float = 100.0


@dataclass
class QPController:
    """Builds the QP once (one compiled function) and solves it per cycle (DAQP by default).

    Args:
        controlled: the controlled values.
        constraints: hard constraints by name (e.g. ``model.constraints_affecting(...)``).
        soft: soft constraints (goals).
        dt: the default time step Δt [s] (``solve``/``matrices`` take another one).
        solver: ``"daqp"`` (default), ``"proxsuite"`` or ``"osqp"``.
        backend: how the matrices are compiled (C by default, cached on disk).
        parameters: symbols given per call as a vector (``parameters=`` of :meth:`solve`,
            :meth:`matrices`, :meth:`violation`, ordered like this sequence) instead of
            being read from the state; the compiled function takes the state symbols,
            then these.
    """

    controlled: Sequence[ControlledValue]
    constraints: Mapping[Any, Constraint]
    soft: Sequence[SoftConstraint] = ()
    dt: float = 0.1
    solver: str = "daqp"
    backend: Literal["casadi", "c"] = "c"
    parameters: Sequence[km.Symbol] = ()
    rows: list[str] = field(init=False)
    state_symbols: tuple[km.Symbol, ...] = field(init=False)

    def __post_init__(self) -> None:
        self.controlled = list(self.controlled)
        symbols = [c.symbol for c in self.controlled]
        cset = frozenset(symbols)
        lower = {c.symbol: km.as_expr(c.lower) for c in self.controlled}
        upper = {c.symbol: km.as_expr(c.upper) for c in self.controlled}
        rows: list[Row] = []
        for name, c in self.constraints.items():
            rows.extend(
                constraint_rows(
                    str(name), c.lower, c.upper, c.expr, symbols, cset, lower, upper, None
                )
            )
        for sc in self.soft:
            rows.extend(
                constraint_rows(
                    sc.name, sc.lower, sc.upper, sc.expr, symbols, cset, lower, upper, sc.weight
                )
            )
        hard = [r for r in rows if r.soft is None]
        soft = [r for r in rows if r.soft is not None]
        ordered = hard + soft
        self.rows = [r.name for r in ordered]
        n_u, n_s = len(symbols), len(soft)
        weights = [c.weight for c in self.controlled] + [r.soft for r in soft]
        a_rows = []
        for i, r in enumerate(ordered):
            slack = [0.0] * n_s
            if r.soft is not None:
                slack[i - len(hard)] = 1.0
            a_rows.append([*r.grad, *slack])
        outputs = {
            "lb": km.vstack([lower[s] for s in symbols] + [km.as_expr(-_BIG)] * n_s),
            "ub": km.vstack([upper[s] for s in symbols] + [km.as_expr(_BIG)] * n_s),
            "A": km.matrix(a_rows) if a_rows else km.as_expr(np.zeros((0, n_u + n_s))),
            "lA": km.vstack([km.as_expr(r.lower) for r in ordered])
            if ordered
            else km.as_expr(np.zeros((0, 1))),
            "uA": km.vstack([km.as_expr(r.upper) for r in ordered])
            if ordered
            else km.as_expr(np.zeros((0, 1))),
        }
        self.parameters = tuple(self.parameters)
        params = frozenset(self.parameters)
        used: set[km.Symbol] = set()
        for e in outputs.values():
            used |= km.free_symbols(e)
        self.state_symbols = tuple(sorted(used - params - {DT}, key=lambda s: s.name))
        self._function = km.compile(
            outputs, (*self.state_symbols, *self.parameters, DT), backend=self.backend
        )
        # how far each position-level soft goal is from being met (for the stopping rule)
        gaps = []
        for sc in self.soft:
            e = km.as_expr(sc.expr)
            if not velocity_level(e, cset):
                gaps.append(
                    km.maximum(km.maximum(km.as_expr(sc.lower) - e, e - km.as_expr(sc.upper)), 0.0)
                )
        goal_syms: set[km.Symbol] = set()
        for g in gaps:
            goal_syms |= km.free_symbols(g)
        self._gap_args = tuple(sorted(goal_syms - params, key=lambda s: s.name))
        self._gaps = km.compile(km.vstack(gaps), self._gap_args + self.parameters) if gaps else None
        self._H = np.diag(np.asarray(weights, dtype=float))
        self._n = n_u + n_s
        self._m = len(ordered)
        self._solver: Any = None
        self.last_slack = np.zeros(n_s)
        self.last_matrices: dict[str, np.ndarray] = {}

    def _arguments(
        self, symbols: tuple[km.Symbol, ...], state: Mapping[km.Symbol, float], parameters: Any
    ) -> np.ndarray:
        values = [state.get(s, 0.0) for s in symbols]
        if not self.parameters:
            return np.array(values, dtype=float)
        if parameters is None:
            raise QPError(f"this QP has {len(self.parameters)} parameters: pass parameters=")
        if isinstance(parameters, Mapping):
            parameters = [parameters[s] for s in self.parameters]
        p = np.asarray(parameters, dtype=float).ravel()
        if p.shape != (len(self.parameters),):
            raise QPError(f"expected {len(self.parameters)} parameter values, got {p.shape}")
        return np.concatenate([np.array(values, dtype=float), p])

    def violation(self, state: Mapping[km.Symbol, float], *, parameters: Any = None) -> float:
        """The largest amount by which a (position-level) soft goal is unmet at ``state``."""
        if self._gaps is None:
            return 0.0
        return float(np.max(self._gaps(self._arguments(self._gap_args, state, parameters))))

    def matrices(
        self,
        state: Mapping[km.Symbol, float],
        *,
        parameters: Any = None,
        dt: float | None = None,
    ) -> dict[str, np.ndarray]:
        """The QP's matrices at ``state`` (missing symbols count as 0) and ``parameters``
        (a vector ordered like :attr:`parameters`, or a mapping symbol → value) for the
        time step ``dt`` (default :attr:`dt`)."""
        if dt is None:
            dt = self.dt
        elif not dt > 0:
            raise QPError(f"the time step must be positive, not {dt}")
        x = self._arguments(self.state_symbols, state, parameters)
        return self._function(np.append(x, dt))

    def solve(
        self,
        state: Mapping[km.Symbol, float],
        *,
        parameters: Any = None,
        dt: float | None = None,
    ) -> dict[km.Symbol, float]:
        """The commanded velocities for ``state`` (and ``parameters``, see :meth:`matrices`)
        over the step ``dt`` (default :attr:`dt`). The matrices used stay in
        :attr:`last_matrices`.

        Raises:
            QPError: with the solver status and the names of rows whose bounds cross.
        """
        m = self.last_matrices = self.matrices(state, parameters=parameters, dt=dt)
        A = np.ascontiguousarray(m["A"].reshape(self._m, self._n))
        upper = np.concatenate([m["ub"].ravel(), m["uA"].ravel()])
        lower = np.concatenate([m["lb"].ravel(), m["lA"].ravel()])
        crossed = np.nonzero(lower > upper + 1e-9)[0]
        if len(crossed):
            labels = (
                [c.symbol.name for c in self.controlled]
                + [f"slack {i}" for i in range(self._n - len(self.controlled))]
                + self.rows
            )
            bad = tuple(labels[i] for i in crossed)
            raise QPError(f"infeasible: lower > upper for {', '.join(bad)}", status=-1, rows=bad)
        if self._solver is None:
            self._solver = make_solver(self.solver)
        x, status, ok = self._solver.solve(self._H, A, lower, upper)
        if not ok:
            self._solver = None  # start afresh next cycle
            raise QPError(
                f"{self.solver} failed with status {status}", status=status, rows=tuple(self.rows)
            )
        x = np.asarray(x, dtype=float)
        self.last_slack = x[len(self.controlled) :]
        return {c.symbol: float(v) for c, v in zip(self.controlled, x, strict=False)}


def collect_problem(
    model: Any, goals: Iterable[Any], *, weight: float = 1.0, default_speed: float = 1.0
) -> tuple[list[ControlledValue], dict[Any, Constraint]]:
    """For goal expressions: the velocities of their symbols as controlled values and the
    model constraints that affect those symbols (position and velocity level)."""
    positions: set[km.Symbol] = set()
    for g in goals:
        positions |= {s for s in km.free_symbols(g) if s.order == 0}
    constraints: dict[Any, Constraint] = {}
    frontier = set(positions)
    while frontier:  # constraints can pull in further symbols (a lock's condition)
        found = model.constraints_affecting(frontier | {s.derivative() for s in frontier})
        new = {s for c in found.values() for s in c.symbols if s.order == 0} - positions
        constraints.update(found)
        positions |= new
        frontier = new
    values = [
        ControlledValue(p.derivative(), -default_speed, default_speed, weight)
        for p in sorted(positions, key=lambda s: s.name)
    ]
    return values, constraints
