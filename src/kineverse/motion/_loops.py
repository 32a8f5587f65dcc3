"""Kinematic loops: loop-closure constraints and a configuration solver that projects a
configuration onto them (Gauss–Newton on the residuals)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .. import math as km
from ..errors import KineverseError
from ..model import Constraint

__all__ = ["ConfigurationSolver", "loop_closure"]


def loop_closure(a: Any, b: Any, *, coordinates: Sequence[int] = (0, 1, 2)) -> list[Constraint]:
    """Equality constraints a_i = b_i for two points (or the origins of two poses)."""
    pa, pb = (km.position_of(p) if km.as_expr(p).shape == (4, 4) else km.as_expr(p) for p in (a, b))
    return [Constraint(0.0, 0.0, pa[i] - pb[i]) for i in coordinates]


class ConfigurationSolver:
    """Solves residuals r(q) = 0 for the ``unknowns``, the other symbols held fixed.

    The residuals and their Jacobian are one compiled function; :meth:`solve` iterates
    q ← q − J⁺ r (least squares, so redundant closure equations are fine) from the given
    state until ‖r‖∞ ≤ ``tolerance``.
    """

    def __init__(
        self, residuals: Sequence[Any] | Sequence[Constraint], unknowns: Sequence[km.Symbol]
    ) -> None:
        exprs = [
            km.as_expr(r.expr) - km.as_expr(r.lower) if isinstance(r, Constraint) else km.as_expr(r)
            for r in residuals
        ]
        r = km.vstack(exprs)
        self.unknowns = tuple(unknowns)
        jac = km.jacobian(r, [u.derivative() for u in self.unknowns])
        used: set[km.Symbol] = set(self.unknowns)
        used |= km.free_symbols(r)
        self.symbols = tuple(sorted(used, key=lambda s: s.name))
        self._index = [self.symbols.index(u) for u in self.unknowns]
        self._function = km.compile({"r": r, "J": jac}, self.symbols)
        self._n_res = len(exprs)

    def residual(self, state: Mapping[km.Symbol, float]) -> np.ndarray:
        x = np.array([state.get(s, 0.0) for s in self.symbols])
        return np.atleast_1d(self._function(x)["r"])

    def solve(
        self,
        state: Mapping[km.Symbol, float],
        *,
        tolerance: float = 1e-12,
        max_iterations: int = 50,
    ) -> dict[km.Symbol, float]:
        """``state`` with the unknowns moved onto the constraints.

        Raises:
            KineverseError: if the residual does not fall below ``tolerance``.
        """
        x = np.array([state.get(s, 0.0) for s in self.symbols])
        norm = np.inf
        for _ in range(max_iterations):
            out = self._function(x)
            r = np.atleast_1d(out["r"])
            norm = float(np.max(np.abs(r))) if r.size else 0.0
            if norm <= tolerance:
                break
            jac = np.asarray(out["J"]).reshape(self._n_res, len(self.unknowns))
            step = np.linalg.lstsq(jac, -r, rcond=None)[0]
            x[self._index] += step
        else:
            raise KineverseError(
                f"the loop does not close: residual {norm:.3g} after {max_iterations} iterations"
            )
        result = dict(state)
        result.update({u: float(x[i]) for u, i in zip(self.unknowns, self._index, strict=True)})
        return result
