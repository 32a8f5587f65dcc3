"""The configuration tracker (thesis §4.2.2): the configuration q of an articulated model
from observed poses of its parts, for any model — it asks only for the frames' pose
expressions, their free symbols and the constraints on those."""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .. import math as km
from ..errors import TrackerError
from ..model import Path, PathLike
from ._tracker_methods import ThesisMethod
from ._tracker_problem import OBS, TrackerProblem
from ._tracker_robust import RobustMethod

__all__ = ["ConfigurationTracker", "TrackerEstimate"]

_ids = itertools.count()
#: observed poses by frame path (Path or str)
Observations = Mapping[Path, Any] | Mapping[str, Any]
_ORTHONORMAL_TOL = 1e-6


@dataclass(frozen=True)
class TrackerEstimate:
    """The result of one :meth:`ConfigurationTracker.update`.

    Attributes:
        values: the estimated position of every tracked DoF.
        iterations: solver iterations used (QP solves for ``thesis``).
        reason: ``"converged"``, ``"no progress"`` or ``"iteration limit"``.
        sd: per-DoF standard deviation (``default`` method; ∞ for DoF no observed frame
            informs), ``None`` for the thesis method.
    """

    values: dict[km.Symbol, float]
    iterations: int
    reason: str
    sd: dict[km.Symbol, float] | None = None


class ConfigurationTracker:
    """Estimates q from observed poses T̃ᵢ (4×4, in the model's root frame) of frames xᵢ.

    Every frame whose pose has free symbols is tracked; the DoF are the union of those
    symbols (ordered by name); the model's position constraints on them are hard. The
    observations are parameters of one compiled function: an update writes them, runs at
    most ``max_iterations`` iterations from the kept estimate (warm start) and returns the
    new estimate. Frames not observed in an update take no part in it.

    Args:
        model: the model holding the frames.
        frames: paths of rigid bodies, frames or 4×4 pose expressions.
        method: ``"default"`` (robust Gauss–Newton with per-DoF uncertainty) or
            ``"thesis"`` (eq. 4.22–4.24 and the original stopping rule, exactly).
        max_iterations: k, iterations per update.
        tolerance: the stopping threshold; thesis: no bound violated by more than it, or
            accumulated command below it (default 1e-3); default: largest step (1e-6).
        integration_factor: λ of the thesis method (q ← q + λ·q̇).
        position_sigma, rotation_sigma: noise scales of the default method [m], [rad].
        loss: the default method's ``"cauchy"`` (robust) or ``"squared"`` loss.
        cauchy_scale: the Cauchy loss' scale c in units of the noise scales.
        damping: the default method's initial Levenberg–Marquardt damping (relative to
            the largest diagonal entry of JᵀWJ).
        backend: how the function is compiled (``"c"``, cached on disk, or ``"casadi"``).

    Raises:
        TrackerError: for an unknown frame, a path that holds no pose, a frame listed
            twice, no frame that moves, or an unknown method or loss.
    """

    def __init__(
        self,
        model: Any,
        frames: Iterable[PathLike],
        *,
        method: Literal["default", "thesis"] = "default",
        max_iterations: int = 10,
        tolerance: float | None = None,
        integration_factor: float = 1.0,
        position_sigma: float = 0.05,
        rotation_sigma: float = 0.05,
        loss: str = "cauchy",
        cauchy_scale: float = 1.0,
        damping: float = 1e-3,
        backend: Literal["casadi", "c"] = "c",
    ) -> None:
        if method not in ("default", "thesis"):
            raise TrackerError(f"unknown tracker method {method!r}; choose default or thesis")
        if max_iterations < 1:
            raise TrackerError(f"max_iterations must be at least 1, got {max_iterations}")
        if loss not in ("cauchy", "squared"):
            raise TrackerError(f"unknown tracker loss {loss!r}; choose cauchy or squared")
        if not min(position_sigma, rotation_sigma, cauchy_scale) > 0:
            raise TrackerError("position_sigma, rotation_sigma and cauchy_scale must be > 0")
        self.problem = TrackerProblem.build(model, frames, f"__tracker_{next(_ids)}")
        self.method = method
        self.max_iterations = max_iterations
        self._solver: ThesisMethod | RobustMethod
        if method == "thesis":
            self.tolerance = 1e-3 if tolerance is None else tolerance
            self._solver = ThesisMethod(
                self.problem, integration_factor=integration_factor, backend=backend
            )
        else:
            self.tolerance = 1e-6 if tolerance is None else tolerance
            self._solver = RobustMethod(
                self.problem,
                position_sigma=position_sigma,
                rotation_sigma=rotation_sigma,
                loss=loss,
                cauchy_scale=cauchy_scale,
                damping=damping,
                backend=backend,
            )
        n = len(self.problem.keys)
        self._params = np.zeros(n * OBS + n)
        self._slot = {key: i for i, key in enumerate(self.problem.keys)}
        self._q = np.zeros(len(self.problem.dofs))

    @property
    def frames(self) -> tuple[Path, ...]:
        """The tracked frames (those that move with a DoF), in the order given."""
        return self.problem.keys

    @property
    def static_frames(self) -> tuple[Path, ...]:
        """Frames given that no DoF moves: accepted in observations and ignored."""
        return self.problem.static

    @property
    def symbols(self) -> tuple[km.Symbol, ...]:
        """The estimated DoF (position symbols), ordered by name."""
        return self.problem.dofs

    @property
    def estimate(self) -> dict[km.Symbol, float]:
        """The current estimate (kept between updates)."""
        return dict(zip(self.problem.dofs, self._q.tolist(), strict=True))

    @property
    def vector(self) -> np.ndarray:
        """The current estimate ordered like :attr:`symbols` (a copy)."""
        return self._q.copy()

    def reset(self, values: Mapping[km.Symbol | str, float] | None = None) -> None:
        """Set the estimate: DoF given by symbol or DoF name take the value, the others 0.

        Raises:
            TrackerError: for a DoF this tracker does not estimate.
        """
        q = np.zeros(len(self.problem.dofs))
        index: dict[km.Symbol | str, int] = {s: j for j, s in enumerate(self.problem.dofs)}
        index.update({s.dof: j for j, s in enumerate(self.problem.dofs)})
        for key, value in (values or {}).items():
            if key not in index:
                raise TrackerError(f"{key} is not a DoF of this tracker", frame=None)
            q[index[key]] = float(value)
        self._q = q

    def update(self, observations: Observations) -> TrackerEstimate:
        """Track: frames observed here take part, each with its 4×4 pose T̃ (in the root
        frame of the model's poses); the others do not. Returns the new estimate.

        Raises:
            TrackerError: naming the frame, for an unknown frame, a pose that is not a
                4×4 rigid transform (NaN/inf, orthonormal rotation within 1e-6, last row
                0 0 0 1); nothing changes then.
        """
        slots, T = self._read(observations)
        n = len(self.problem.keys)
        params = self._params.copy()
        params[n * OBS :] = 0.0
        block = params[: n * OBS].reshape(n, OBS)
        block[slots, :9] = T[:, :3, :3].reshape(-1, 9)
        block[slots, 9:] = T[:, :3, 3]
        params[n * OBS + slots] = 1.0
        q, iterations, reason = self._solver.iterate(
            self._q, params, self.max_iterations, self.tolerance
        )
        self._params, self._q = params, q
        sd = self._solver.uncertainty
        return TrackerEstimate(
            self.estimate,
            iterations,
            reason,
            None if sd is None else dict(zip(self.problem.dofs, sd.tolist(), strict=True)),
        )

    def _read(self, observations: Observations) -> tuple[np.ndarray, np.ndarray]:
        """The slots and poses (k × 4 × 4) of the tracked frames observed, all checked."""
        slots: list[int] = []
        poses: list[np.ndarray] = []
        keys: list[Path] = []
        for key, pose in observations.items():
            path = key if isinstance(key, Path) else Path(key)
            slot = self._slot.get(path)
            if slot is None:
                if path in self.problem.static:
                    continue
                shown = ", ".join(map(str, self.problem.keys[:4]))
                raise TrackerError(
                    f"{path} is not a frame of this tracker; it tracks {shown}"
                    + (" ..." if len(self.problem.keys) > 4 else ""),
                    frame=str(path),
                )
            try:
                T = np.asarray(pose, dtype=float)
            except (TypeError, ValueError):
                raise TrackerError(
                    f"the observation of {path} is not numeric", frame=str(path)
                ) from None
            if T.shape != (4, 4):
                raise TrackerError(
                    f"the observation of {path} has shape {T.shape}, expected a 4×4 transform",
                    frame=str(path),
                )
            slots.append(slot)
            poses.append(T)
            keys.append(path)
        if not poses:
            return np.zeros(0, dtype=int), np.zeros((0, 4, 4))
        T = np.stack(poses)
        bad = _not_rigid(T)
        if bad is not None:
            index, what = bad
            raise TrackerError(f"the observation of {keys[index]} {what}", frame=str(keys[index]))
        return np.asarray(slots, dtype=int), T


def _not_rigid(T: np.ndarray) -> tuple[int, str] | None:
    """The first pose of the stack that is not a rigid transform, and why."""
    finite = np.isfinite(T).all(axis=(1, 2))
    if not finite.all():
        return int(np.argmin(finite)), "contains NaN or inf"
    R = T[:, :3, :3]
    deviation = np.abs(R @ R.transpose(0, 2, 1) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(R)
    wrong = (deviation > _ORTHONORMAL_TOL) | (det < 0)
    if wrong.any():
        i = int(np.argmax(wrong))
        return i, (
            f"has a rotation that is not orthonormal with det +1 (|RRᵀ − I| = "
            f"{deviation[i]:.2e}, det {det[i]:.3f})"
        )
    last = np.abs(T[:, 3] - (0.0, 0.0, 0.0, 1.0)).max(axis=1) > _ORTHONORMAL_TOL
    if last.any():
        return int(np.argmax(last)), "does not end in the row 0 0 0 1"
    return None
