"""The base of both estimation methods behind :class:`ConfigurationTracker`, and the
thesis method.

Both compile one function of (q, observation parameters) that returns residual rows r,
their augmented Jacobian J and the model's constraint rows, and take per iteration the
step Δ of one small QP

    minimise μ‖Δ‖² + Σ_k w_k (J_k Δ + r_k)²   s.t.   the model's constraints, linearised.

``thesis`` (eq. 4.22–4.24, exactly): rows r = (dᵢ, ΔRᵢ) — the position distance and the
9-D rotation metric of every observed frame — weight 1, μ = 0.01 (the controlled
velocities' weight), limits scaled by λ: the thesis' QP with its slacks eliminated
(s = −r − J q̇, the same minimiser; ``thesis_controller`` builds the Giskard form for
comparison), q ← q + λ·q̇, the original stopping rule.

``default``: see ``_tracker_robust``.
"""

from __future__ import annotations

from typing import Any, Literal

import casadi as ca
import daqp
import numpy as np

from .. import math as km
from ..errors import QPError
from ._qp import ControlledValue, QPController, SoftConstraint
from ._tracker_problem import TrackerProblem, safe_norm

__all__ = ["LinearisedMethod", "ThesisMethod", "thesis_controller"]

_BIG = 1e9


class LinearisedMethod:
    """The compiled normal equations, constraints and the QP step shared by both methods.

    The compiled function returns the Gauss–Newton information H = JᵀWJ and gradient
    g = JᵀWr (built on J's sparsity inside the function: the dense J never leaves it),
    the rows ``keep`` asks for, and the constraint rows.
    """

    uncertainty: np.ndarray | None = None

    def __init__(
        self,
        problem: TrackerProblem,
        rows: list[Any],
        backend: Literal["casadi", "c"],
        *,
        weights: Any = None,
        keep: dict[str, Any] | None = None,
        extra: tuple[km.Symbol, ...] = (),
    ) -> None:
        self.dofs = problem.dofs
        vel = [q.derivative() for q in problem.dofs]
        residual = km.vstack(rows)
        r = residual.value_sx
        J = km.jacobian(residual, vel).value_sx  # augmented: custom entries resolved
        w = None if weights is None else weights(r)
        Jw = J if w is None else J * ca.repmat(w, 1, len(vel))
        outputs: dict[str, Any] = {
            "H": km.as_expr(ca.mtimes(Jw.T, J)),
            "g": km.as_expr(ca.mtimes(Jw.T, r)),
        }
        outputs.update({k: km.as_expr(f(r)) for k, f in (keep or {}).items()})
        self.lower, self.upper, rest = problem.simple_bounds()
        self._general = bool(rest)
        if rest:
            g = km.vstack([km.as_expr(c.expr) for c in rest.values()])
            outputs["c"], outputs["C"] = g, km.jacobian(g, vel)
            outputs["cl"] = km.vstack([km.as_expr(c.lower) for c in rest.values()])
            outputs["cu"] = km.vstack([km.as_expr(c.upper) for c in rest.values()])
        args = (*problem.dofs, *problem.parameters, *extra)
        self.function = km.compile(outputs, args, backend=backend)
        self._n = len(problem.dofs)
        self._frames = len(problem.keys)
        self._x = np.zeros(len(self.function.args))
        self._eye = np.eye(self._n)
        self._no_rows = np.zeros((0, self._n))

    def _evaluate(self, q: np.ndarray) -> dict[str, np.ndarray]:
        self._x[: self._n] = q
        out = self.function(self._x)
        n = self._n
        out["H"] = out["H"].reshape(n, n)  # 1×1 and one column come out 0-d / 1-D
        out["g"] = np.atleast_1d(out["g"])
        if self._general:
            out["C"] = out["C"].reshape(-1, n)
            for key in ("c", "cl", "cu"):
                out[key] = np.atleast_1d(out[key])
        return out

    def _bounds(self, q: np.ndarray, out: dict[str, np.ndarray]) -> tuple[Any, Any, Any]:
        """Lower and upper bounds of Δ (simple, then general rows) and the rows' matrix."""
        lo = np.maximum(self.lower - q, -_BIG)
        hi = np.minimum(self.upper - q, _BIG)
        if not self._general:
            return lo, hi, self._no_rows
        lo = np.concatenate([lo, out["cl"] - out["c"]])
        hi = np.concatenate([hi, out["cu"] - out["c"]])
        return lo, hi, out["C"]

    def _step(
        self, information: np.ndarray, gradient: np.ndarray, damping: float, bounds: Any
    ) -> np.ndarray:
        lo, hi, A = bounds
        H = information + damping * self._eye
        step, _, status, _ = daqp.solve(H, gradient, A, hi, lo)
        if status < 0:
            raise QPError(f"daqp failed with status {status} in a tracker step", status=status)
        return np.asarray(step, dtype=float)


class ThesisMethod(LinearisedMethod):
    """The tracker of thesis §4.2.2 (see the module docstring)."""

    def __init__(
        self,
        problem: TrackerProblem,
        *,
        integration_factor: float,
        backend: Literal["casadi", "c"],
    ) -> None:
        super().__init__(problem, _thesis_rows(problem), backend, keep={"r": lambda r: r})
        self.dt = integration_factor

    def iterate(
        self, q: np.ndarray, params: np.ndarray, max_iterations: int, tolerance: float
    ) -> tuple[np.ndarray, int, str]:
        """At most ``max_iterations`` QP solves from ``q``. Per iteration (the original
        integrator): solve for q̇, accumulate accu ← accu/2 + λq̇, stop when no bound is
        violated by more than ``tolerance`` or |accu| ≤ ``tolerance`` (the last command is
        then not applied), else q ← q + λq̇."""
        q = q.copy()
        dt = self.dt
        accu = np.zeros(self._n)
        self._x[self._n :] = params
        for i in range(1, max_iterations + 1):
            out = self._evaluate(q)
            r = np.atleast_1d(out["r"])
            lo, hi, A = self._bounds(q, out)
            u = self._step(out["H"], out["g"], 0.01, (lo / dt, hi / dt, A))
            accu = 0.5 * accu + dt * u
            if (
                r.max(initial=0.0) <= tolerance
                and (lo <= tolerance).all()
                and (hi >= -tolerance).all()
            ):
                return q, i, "converged"
            if np.abs(accu).max(initial=0.0) <= tolerance:
                return q, i, "no progress"
            q += dt * u
        return q, max_iterations, "iteration limit"


def _thesis_rows(problem: TrackerProblem) -> list[Any]:
    rows = []
    for i in range(len(problem.keys)):
        pos, rot = problem.residual_parts(i)
        rows += [safe_norm(pos), safe_norm(rot)]
    return rows


def thesis_controller(problem: TrackerProblem, *, backend: Literal["casadi", "c"] = "c") -> Any:
    """The thesis method's QP in its Giskard form (controlled velocities and one slack per
    soft constraint) as a :class:`QPController` with Δt = λ = 1, for comparison."""
    soft = []
    for key, (d, r) in zip(problem.keys, _pairs(_thesis_rows(problem)), strict=True):
        soft.append(SoftConstraint(f"{key} align position", 0.0, 0.0, d, 1.0))
        soft.append(SoftConstraint(f"{key} align rotation", 0.0, 0.0, r, 1.0))
    controlled = [ControlledValue(q.derivative(), -_BIG, _BIG, 0.01) for q in problem.dofs]
    return QPController(
        controlled,
        problem.constraints,
        soft,
        dt=1.0,
        backend=backend,
        parameters=problem.parameters,
    )


def _pairs(rows: list[Any]) -> list[tuple[Any, Any]]:
    return list(zip(rows[::2], rows[1::2], strict=True))
