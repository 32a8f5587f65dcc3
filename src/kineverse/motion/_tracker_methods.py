"""The two estimation methods behind :class:`ConfigurationTracker`.

Both compile one function of (q, observation parameters) that returns residual rows r,
their augmented Jacobian J and the model's constraint rows, and take per iteration the
step Δ of one small QP

    minimise μ‖Δ‖² + Σ_k w_k (J_k Δ + r_k)²   s.t.   the model's constraints, linearised.

``thesis`` (eq. 4.22–4.24, exactly): rows r = (dᵢ, ΔRᵢ) — the position distance and the
9-D rotation metric of every observed frame — weight 1, μ = 0.01 (the controlled
velocities' weight), limits scaled by λ: the thesis' QP with its slacks eliminated
(s = −r − J q̇, the same minimiser; ``thesis_controller`` builds the Giskard form for
comparison), q ← q + λ·q̇, the original stopping rule.

``default``: robust Gauss–Newton on the residual *vectors* T(q) − T̃ (3 position and 9
rotation entries per frame, in units of the noise scales): Cauchy loss per frame part by
iteratively reweighted least squares, μ small (Levenberg–Marquardt), q ← q + Δ; per-DoF
standard deviations sqrt(diag((JᵀWJ)⁻¹)).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import casadi as ca
import daqp
import numpy as np

from .. import math as km
from ..errors import QPError
from ._qp import ControlledValue, QPController, SoftConstraint
from ._tracker_problem import TrackerProblem, safe_norm

__all__ = ["RobustMethod", "ThesisMethod", "thesis_controller"]

_BIG = 1e9


class _LinearisedMethod:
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
        self.function = km.compile(outputs, (*problem.dofs, *problem.parameters), backend=backend)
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


class ThesisMethod(_LinearisedMethod):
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


class RobustMethod(_LinearisedMethod):
    """Robust damped Gauss–Newton (see the module docstring).

    Args:
        position_sigma: the observations' position noise scale [m].
        rotation_sigma: their rotation noise scale [rad].
        loss: ``"cauchy"`` (ρ(s) = c²·log(1 + s/c²) of the squared normalised norm s of a
            frame's position or rotation residual) or ``"squared"`` (ρ(s) = s).
        cauchy_scale: c, in units of the noise scale.
        damping: Levenberg–Marquardt damping μ.
    """

    def __init__(
        self,
        problem: TrackerProblem,
        *,
        position_sigma: float,
        rotation_sigma: float,
        loss: str,
        cauchy_scale: float,
        damping: float,
        backend: Literal["casadi", "c"],
    ) -> None:
        if loss not in ("cauchy", "squared"):
            raise QPError(f"unknown tracker loss {loss!r}; choose cauchy or squared")
        rows: list[Any] = []
        for i in range(len(problem.keys)):
            pos, rot = problem.residual_parts(i)
            # ‖R − R̃‖_F ≈ √2·θ for a small rotation θ: in units of rotation_sigma
            rows += [p / position_sigma for p in pos]
            rows += [r / (math.sqrt(2.0) * rotation_sigma) for r in rot]
        c2 = cauchy_scale**2
        frames = len(problem.keys)

        def squares(r: ca.SX) -> ca.SX:  # per frame: ‖position‖², ‖rotation‖²
            per = ca.reshape(r * r, 12, frames)
            return ca.vertcat(ca.sum1(per[:3, :]), ca.sum1(per[3:, :]))  # 2 × frames

        def weights(r: ca.SX) -> ca.SX:  # IRLS: ρ'(s) per row
            w = 1.0 / (1.0 + squares(r) / c2)
            return ca.vec(ca.vertcat(ca.repmat(w[0, :], 3, 1), ca.repmat(w[1, :], 9, 1)))

        def cost(r: ca.SX) -> ca.SX:  # Σρ(s)
            if loss == "squared":
                return ca.sumsqr(r)
            return c2 * ca.sum2(ca.sum1(ca.log1p(squares(r) / c2)))

        super().__init__(
            problem,
            rows,
            backend,
            weights=weights if loss == "cauchy" else None,
            keep={"cost": cost},
        )
        self.damping = damping

    def iterate(
        self, q: np.ndarray, params: np.ndarray, max_iterations: int, tolerance: float
    ) -> tuple[np.ndarray, int, str]:
        """At most ``max_iterations`` Levenberg–Marquardt steps (QP solves) from ``q``: a
        step that raises the robust cost is taken back and the damping raised; stops when
        an accepted step is at most ``tolerance`` in every DoF."""
        q = q.copy()
        self._x[self._n :] = params
        out = self._evaluate(q)
        scale = self.damping
        reason, iterations = "iteration limit", max_iterations
        for i in range(1, max_iterations + 1):
            H = out["H"]
            mu = scale * max(float(np.diag(H).max(initial=0.0)), 1e-12)
            step = self._step(H, out["g"], mu, self._bounds(q, out))
            trial = self._evaluate(q + step)
            if trial["cost"] <= out["cost"] * (1 + 1e-12) + 1e-300:
                q += step
                out = trial
                scale = max(scale / 10.0, 1e-12)
                if np.abs(step).max(initial=0.0) <= tolerance:
                    reason, iterations = "converged", i
                    break
            else:
                scale = min(scale * 10.0, 1e8)
        self.uncertainty = _standard_deviations(out["H"], self._n)
        return q, iterations, reason


def _standard_deviations(information: np.ndarray | None, n: int) -> np.ndarray:
    """sqrt(diag(I⁻¹)) over the DoF that the observations inform; ∞ for the others."""
    sd = np.full(n, np.inf)
    if information is None:
        return sd
    seen = np.diag(information) > 1e-12
    if seen.any():
        sub = information[np.ix_(seen, seen)]
        try:
            sd[seen] = np.sqrt(np.maximum(np.diag(np.linalg.inv(sub)), 0.0))
        except np.linalg.LinAlgError:
            sd[seen] = np.sqrt(np.maximum(np.diag(np.linalg.pinv(sub)), 0.0))
    return sd
