"""The ``default`` method of :class:`ConfigurationTracker`: robust Levenberg–Marquardt.

Residual *vectors* T(q) − T̃ (3 position and 9 rotation entries per frame, in units of
the noise scales), a Cauchy loss per frame part by iteratively reweighted least squares,
the model's constraints as linearised hard rows, a step that raises the robust cost taken
back with more damping, basin hopping for DoF at a limit whose frames are turned by more
than 90°; per-DoF standard deviations sqrt(diag((JᵀWJ)⁻¹)) scaled by the residuals.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import casadi as ca
import numpy as np

from .. import math as km
from ._tracker_methods import LinearisedMethod
from ._tracker_problem import TrackerProblem

__all__ = ["RobustMethod"]

_GNC_START = 1e5  # the squared Cauchy scale of the 1st iteration is 1e4x wider (about squared) ...
_GNC_FACTOR = 0.1  # ... and narrows 10x per iteration (from the 5th it is cauchy_scale²)


class RobustMethod(LinearisedMethod):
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
        rows: list[Any] = []
        for i in range(len(problem.keys)):
            pos, rot = problem.residual_parts(i)
            # ‖R − R̃‖_F ≈ √2·θ for a small rotation θ: in units of rotation_sigma
            rows += [p / position_sigma for p in pos]
            rows += [r / (math.sqrt(2.0) * rotation_sigma) for r in rot]
        # the Cauchy scale is an argument: it starts wide (graduated non-convexity: nearly
        # least squares far from the solution) and narrows to cauchy_scale
        c2_symbol = km.Position(f"{problem.active[0].dof}_cauchy_c2")
        c2 = c2_symbol.sx
        self._c2 = cauchy_scale**2
        frames = len(problem.keys)

        def squares(r: ca.SX) -> ca.SX:  # per frame: ‖position‖², ‖rotation‖²
            per = ca.reshape(r * r, 12, frames)
            return ca.vertcat(ca.sum1(per[:3, :]), ca.sum1(per[3:, :]))  # 2 × frames

        def weights(r: ca.SX) -> ca.SX:  # IRLS: ρ'(s) per row
            w = 1.0 / (1.0 + squares(r) / c2)
            return ca.vec(ca.vertcat(ca.repmat(w[0, :], 3, 1), ca.repmat(w[1, :], 9, 1)))

        def wrss(r: ca.SX) -> ca.SX:  # Σ w r², for the residual scale
            return ca.sumsqr(r) if loss == "squared" else ca.sum1(weights(r) * r * r)

        def cost(r: ca.SX) -> ca.SX:  # Σρ(s)
            if loss == "squared":
                return ca.sumsqr(r)
            return c2 * ca.sum2(ca.sum1(ca.log1p(squares(r) / c2)))

        super().__init__(
            problem,
            rows,
            backend,
            weights=weights if loss == "cauchy" else None,
            keep={"cost": cost, "wrss": wrss, "rotation": lambda r: squares(r)[1, :]},
            extra=(c2_symbol,),
        )
        self.damping = damping
        # a frame turned by more than 90° from its observation (‖R − R̃‖²_F > 4) is in the
        # wrong basin of the rotation metric, whatever the noise: see _escape
        self._gross = 4.0 / (2.0 * rotation_sigma**2)
        self._frame_dofs = [
            [j for j, s in enumerate(problem.dofs) if s in km.free_symbols(pose)]
            for pose in problem.poses
        ]

    def iterate(
        self, q: np.ndarray, params: np.ndarray, max_iterations: int, tolerance: float
    ) -> tuple[np.ndarray, int, str]:
        """At most ``max_iterations`` Levenberg–Marquardt steps (QP solves) from ``q``: a
        step that raises the robust cost is taken back and the damping raised; stops when
        an accepted step is at most ``tolerance`` in every DoF."""
        q = q.copy()
        self._x[self._n : -1] = params
        c2 = self._x[-1] = self._c2 * _GNC_START
        out = self._evaluate(q)
        scale = self.damping
        reason, iterations = "iteration limit", max_iterations
        tried: set[int] = set()
        for i in range(1, max_iterations + 1):
            if c2 > self._c2:  # narrow the loss; the cost is re-evaluated with it
                c2 = self._x[-1] = max(c2 * _GNC_FACTOR, self._c2)
                out = self._evaluate(q)
            q, out = self._escape(q, out, tried)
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
        self._uncertainty(out, params)
        return q, iterations, reason

    def _escape(
        self, q: np.ndarray, out: dict[str, np.ndarray], tried: set[int]
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Basin hopping for rotations: for each DoF at a limit (which blocks the way
        round) or without limits that moves a frame turned by more than 90° from its
        observation (the metric's gradient vanishes toward 180°), try 8 values within
        half a turn in bounds and keep the one of least cost. Once per DoF and update."""
        gross = np.nonzero(np.ravel(out["rotation"]) > self._gross)[0]
        for f in gross:
            for j in self._frame_dofs[f]:
                at_limit = min(abs(q[j] - self.lower[j]), abs(q[j] - self.upper[j])) < 1e-6
                unlimited = not (np.isfinite(self.lower[j]) or np.isfinite(self.upper[j]))
                if j in tried or not (at_limit or unlimited):
                    continue
                tried.add(j)
                # within half a turn either way (never a full turn: the same pose), in bounds
                lo = max(self.lower[j], q[j] - np.pi + 1e-3)
                hi = min(self.upper[j], q[j] + np.pi - 1e-3)
                values = np.linspace(lo, hi, 8)
                for v in values:
                    trial_q = q.copy()
                    trial_q[j] = v
                    trial = self._evaluate(trial_q)
                    if trial["cost"] < out["cost"]:
                        q, out = trial_q, trial
        return q, out

    def _uncertainty(self, out: dict[str, np.ndarray], params: np.ndarray) -> None:
        # the residual scale from the data: 6 DoF (3 position, 3 rotation) per observed frame
        redundancy = 6.0 * float(params[-self._frames :].sum()) - self._n
        scale2 = float(out["wrss"]) / redundancy if redundancy > 0 else 1.0
        self.uncertainty = _standard_deviations(out["H"], self._n) * np.sqrt(max(scale2, 1e-30))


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
