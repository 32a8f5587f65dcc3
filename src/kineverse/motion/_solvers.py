"""QP solver back ends behind one call: minimise ½xᵀHx s.t. lower ≤ [I; A]x ≤ upper (the
first n bounds are box bounds). Each keeps its workspace so the next cycle warm-starts."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._extras import install_hint
from ..errors import QPError

__all__ = ["SOLVERS", "make_solver"]


class _Daqp:
    def __init__(self) -> None:
        import daqp

        self._daqp = daqp
        self._model: Any = None

    def solve(
        self, H: np.ndarray, A: np.ndarray, lower: np.ndarray, upper: np.ndarray
    ) -> tuple[np.ndarray, int, bool]:
        f = np.zeros(H.shape[0])
        if self._model is None:
            self._model = self._daqp.Model()
            self._model.setup(H, f, A, upper, lower, np.zeros(len(upper), dtype=np.int32))
        else:
            self._model.update(A=A, bupper=upper, blower=lower)
        x, _, status, _ = self._model.solve()
        if status < 0:
            self._model = None
        return np.asarray(x, dtype=float), int(status), status >= 0


class _Proxsuite:
    def __init__(self) -> None:
        import proxsuite

        self._px = proxsuite
        self._qp: Any = None

    def solve(
        self, H: np.ndarray, A: np.ndarray, lower: np.ndarray, upper: np.ndarray
    ) -> tuple[np.ndarray, int, bool]:
        n = H.shape[0]
        # the box bounds go in as identity rows: updating proxsuite's separate box bounds
        # through its Python update() is not possible
        C = np.vstack([np.eye(n), A])
        if self._qp is None:
            qp = self._px.proxqp.dense.QP(n, 0, C.shape[0], False)
            qp.settings.eps_abs = 1e-9
            qp.settings.verbose = False
            # WARM_START_WITH_PREVIOUS_RESULT returned the previous solution after updates of
            # the bounds here; the default initial guess solves correctly
            qp.init(H, np.zeros(n), None, None, C, lower, upper)
            self._qp = qp
        else:
            # (passing H and g along is needed: an update of C, l, u alone was ignored here)
            self._qp.update(H, np.zeros(n), None, None, C, lower, upper)
        self._qp.solve()
        status = self._qp.results.info.status
        ok = status == self._px.proxqp.QPSolverOutput.PROXQP_SOLVED
        return np.array(self._qp.results.x, dtype=float), int(status.value), ok


class _Osqp:
    def __init__(self) -> None:
        import osqp
        from scipy import sparse

        self._osqp = osqp
        self._sparse = sparse
        self._prob: Any = None

    def solve(
        self, H: np.ndarray, A: np.ndarray, lower: np.ndarray, upper: np.ndarray
    ) -> tuple[np.ndarray, int, bool]:
        n = H.shape[0]
        full = np.vstack([np.eye(n), A])
        pattern = self._sparse.csc_matrix(np.ones_like(full))  # fixed, dense pattern
        data = full.ravel(order="F")
        if self._prob is None:
            pattern.data = data.copy()
            self._prob = self._osqp.OSQP()
            self._prob.setup(
                P=self._sparse.csc_matrix(np.triu(H)),
                q=np.zeros(n),
                A=pattern,
                l=np.maximum(lower, -1e20),
                u=np.minimum(upper, 1e20),
                verbose=False,
                warm_starting=True,
                eps_abs=1e-7,
                eps_rel=1e-7,
                polishing=True,
            )
        else:
            self._prob.update(Ax=data, l=lower, u=upper)
        res = self._prob.solve(raise_error=False)
        status = int(res.info.status_val)
        return np.asarray(res.x, dtype=float), status, status in (1, 2)


SOLVERS = {"daqp": _Daqp, "proxsuite": _Proxsuite, "osqp": _Osqp}


def make_solver(name: str) -> Any:
    try:
        cls = SOLVERS[name]
    except KeyError:
        raise QPError(f"unknown QP solver {name!r}; choose {', '.join(SOLVERS)}") from None
    try:
        return cls()
    except ImportError as exc:
        extra = "motion" if name == "daqp" else "solvers"
        raise QPError(f"the QP solver {name!r} is not installed: {install_hint(extra)}") from exc
