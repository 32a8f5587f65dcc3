"""Stepping a state with commanded velocities, recording expressions, the run loop."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from .. import math as km
from ._qp import QPController

__all__ = ["Integrator", "Recorder", "RunResult", "run"]


class Integrator:
    """x ← x + Δt·ẋ: a position advances with the command of its velocity; ``rules`` map
    a position symbol to its rate as an expression of state and commands (e.g. a
    differential drive's x from the wheel velocities: ``tangent(x)``)."""

    def __init__(self, dt: float, rules: Mapping[km.Symbol, Any] | None = None) -> None:
        self.dt = dt
        self.rules = dict(rules or {})
        self._rates: km.CompiledFunction | None = None
        self._rate_args: tuple[km.Symbol, ...] = ()
        if self.rules:
            exprs = [km.as_expr(e) for e in self.rules.values()]
            used: set[km.Symbol] = set()
            for e in exprs:
                used |= km.free_symbols(e)
            self._rate_args = tuple(sorted(used, key=lambda s: s.name))
            self._rates = km.compile(km.vstack(exprs), self._rate_args)

    def step(
        self, state: Mapping[km.Symbol, float], command: Mapping[km.Symbol, float]
    ) -> dict[km.Symbol, float]:
        new = dict(state)
        for v, u in command.items():
            if v.order > 0 and v.integral() not in self.rules:
                p = v.integral()
                new[p] = new.get(p, 0.0) + self.dt * u
        if self._rates is not None:
            values = {**state, **command}
            rates = np.atleast_1d(
                self._rates(np.array([values.get(s, 0.0) for s in self._rate_args]))
            )
            for p, r in zip(self.rules, rates, strict=True):
                new[p] = new.get(p, 0.0) + self.dt * float(r)
        return new


@dataclass
class Recorder:
    """Values of named expressions over time."""

    expressions: Mapping[str, Any]
    data: dict[str, list[float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        exprs = {k: km.as_expr(v) for k, v in self.expressions.items()}
        used: set[km.Symbol] = set()
        for e in exprs.values():
            used |= km.free_symbols(e)
        self._args = tuple(sorted(used, key=lambda s: s.name))
        self._names = list(exprs)
        self._function = km.compile(km.vstack(list(exprs.values())), self._args)
        self.data = {k: [] for k in self._names}

    def record(self, state: Mapping[km.Symbol, float]) -> None:
        values = np.atleast_1d(self._function(np.array([state.get(s, 0.0) for s in self._args])))
        for k, v in zip(self._names, values, strict=True):
            self.data[k].append(float(v))

    def plot(
        self,
        out: str | FilePath,
        *,
        title: str = "",
        groups: Sequence[Sequence[str]] = (),
        xlabel: str = "iteration",
        ylabels: Sequence[str] = (),
    ) -> FilePath:
        """Line plots of the recorded series (one panel per group, ``ylabels`` naming each
        panel's quantity and unit) into a PNG."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        panels = list(groups) or [self._names]
        fig, axes = plt.subplots(len(panels), 1, figsize=(9, 3.2 * len(panels)), squeeze=False)
        for i, (ax, names) in enumerate(zip(axes[:, 0], panels, strict=True)):
            if i < len(ylabels):
                ax.set_ylabel(ylabels[i])
            for name in names:
                ax.plot(self.data[name], label=name)
            ax.grid(True, alpha=0.3)
            ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
        axes[-1, 0].set_xlabel(xlabel)
        if title:
            axes[0, 0].set_title(title)
        fig.tight_layout()
        path = FilePath(out)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path


@dataclass(frozen=True)
class RunResult:
    """How a controller run ended."""

    iterations: int
    state: dict[km.Symbol, float]
    reason: str  # "goals met", "no progress" or "iteration limit"


def run(
    controller: QPController,
    state: Mapping[km.Symbol, float],
    *,
    iterations: int,
    integrator: Integrator | None = None,
    recorder: Recorder | None = None,
    tolerance: float = 1e-3,
    parameters: Any = None,
) -> RunResult:
    """Solve and integrate until the soft goals are met within ``tolerance``, the
    accumulated command falls below it, or ``iterations`` run out (the thesis' rule).
    ``parameters`` go to the controller's :meth:`~QPController.solve` unchanged."""
    integrator = integrator or Integrator(controller.dt)
    current = dict(state)
    if recorder is not None:
        recorder.record(current)
    for i in range(1, iterations + 1):
        command = controller.solve(current, parameters=parameters)
        current = integrator.step(current, command)
        if recorder is not None:
            recorder.record(current)
        if controller.violation(current, parameters=parameters) <= tolerance:
            return RunResult(i, current, "goals met")
        if sum(abs(u) for u in command.values()) * controller.dt < tolerance:
            return RunResult(i, current, "no progress")
    return RunResult(iterations, current, "iteration limit")
