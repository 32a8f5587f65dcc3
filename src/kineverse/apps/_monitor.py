"""Deciding that a part is open from a noisy tracked configuration: the tracker's
uncertainty and hysteresis in value and time, so noise alone never triggers a push."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

__all__ = ["OpenMonitor"]


@dataclass
class OpenMonitor:
    """A DoF is *open* once q − z·σ > ``open_above`` has held for ``hold`` s (σ the
    tracker's standard deviation, z = ``confidence``), and *closed* again once q̄ <
    ``closed_below`` has held for ``hold`` s, q̄ being q averaged exponentially over
    ``smoothing`` s (a single noisy estimate below the threshold ends no push; the
    threshold is below the thesis' closed test, q < 0.02, so a push ends with the part
    really closed). Between the two thresholds a DoF keeps its state (hysteresis).

    ``update(stamp, values, sd)`` takes one tracked configuration; ``open()`` lists the
    open DoF in the order they were given at construction.
    """

    dofs: Iterable[str]
    open_above: float = 0.05
    closed_below: float = 0.01
    confidence: float = 2.0
    hold: float = 0.3
    smoothing: float = 0.5
    _order: list[str] = field(init=False)
    _state: dict[str, bool] = field(init=False)
    _since: dict[str, float | None] = field(init=False)

    def __post_init__(self) -> None:
        self._order = list(self.dofs)
        self._state = dict.fromkeys(self._order, False)
        self._since = dict.fromkeys(self._order, None)
        self._mean: dict[str, tuple[float, float]] = {}  # dof: (stamp, q̄)

    def update(
        self, stamp: float, values: Mapping[str, float], sd: Mapping[str, float] | None = None
    ) -> list[str]:
        """Feed one estimate; returns the DoF that changed state."""
        changed = []
        for dof, q in values.items():
            if dof not in self._state:
                continue
            s = self.confidence * (sd or {}).get(dof, 0.0)
            last = self._mean.get(dof)
            if last is None or self.smoothing <= 0:
                mean = q
            else:
                mean = last[1] + -math.expm1(-max(stamp - last[0], 0.0) / self.smoothing) * (
                    q - last[1]
                )
            self._mean[dof] = (stamp, mean)
            flip = (mean < self.closed_below) if self._state[dof] else (q - s > self.open_above)
            if not flip:
                self._since[dof] = None
                continue
            since = self._since[dof]
            if since is None:
                self._since[dof] = stamp
            elif stamp - since >= self.hold:
                self._state[dof] = not self._state[dof]
                self._since[dof] = None
                changed.append(dof)
        return changed

    def add(self, dofs: Iterable[str]) -> None:
        """Decide these DoF too (closed until they show open), e.g. of an object that
        appeared after the start; DoF already known keep their state."""
        for dof in dofs:
            if dof not in self._state:
                self._order.append(dof)
                self._state[dof], self._since[dof] = False, None

    def is_open(self, dof: str) -> bool:
        return self._state[dof]

    def open(self) -> list[str]:
        return [d for d in self._order if self._state[d]]

    def force_closed(self, dof: str) -> None:
        """Treat ``dof`` as closed (a push gave up on it); it must re-open to trigger."""
        self._state[dof] = False
        self._since[dof] = None
