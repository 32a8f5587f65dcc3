"""The tracker node (thesis §4.2.2 online mode, experiments.md §5.6): mirrors an object's
model, estimates its configuration from pose observations and publishes it as joint
states (with the tracker's per-DoF standard deviation)."""

from __future__ import annotations

import json
import math
import threading
import time
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from .. import math as km
from ..errors import KineverseError
from ..kinematics import frames as model_frames
from ..model import Path
from ..network import PROTOCOL_VERSION, OperationsClient
from ..sim import SimKeys, read_observation, state_message
from ._tidy import _wait

__all__ = ["TrackerNode", "moving_links"]

_UNKNOWN_SD = 1e6  # JSON has no ∞: a DoF no observation informs


def moving_links(model: Any, obj: str) -> list[str]:
    """The links of ``obj`` whose pose depends on a symbol."""
    found = model_frames(model, Path(obj) / "links")
    return [str(p) for p, f in found.items() if km.is_symbolic(f.pose) and f.symbols]


class TrackerNode:
    """Tracks ``object`` from the observations on ``…/observations``.

    Each update takes the latest observation (older ones not yet processed are dropped),
    runs at most ``iterations`` tracker iterations from the kept estimate and publishes the
    estimate on ``…/joint_states`` (names: the DoF, ``sigma``: their standard deviation,
    ``stamp``: the observation's). At most ``rate`` updates per second (wall time).
    """

    def __init__(
        self,
        session: Any,
        world: str = "default",
        *,
        object: str = "iai_kitchen",
        frames: Sequence[str] | None = None,
        iterations: int = 3,
        method: str = "default",
        rate: float = 30.0,
        timeout: float = 10.0,
        backend: Any = "c",
    ) -> None:
        from ..motion import ConfigurationTracker

        if not rate > 0 or iterations < 1:
            raise KineverseError("the rate must be positive and iterations at least 1")
        self.keys = SimKeys(world)
        self.object, self.rate = str(object), float(rate)
        self.mirror = OperationsClient(session, world, timeout=max(timeout, 10.0))
        try:
            _wait(self.mirror, [self.object], timeout)
            model = self.mirror.model
            chosen = [self._frame(f) for f in frames] if frames else moving_links(model, object)
            self.tracker = ConfigurationTracker(
                model,
                chosen,
                method=method,  # type: ignore[arg-type]
                max_iterations=iterations,
                backend=backend,
            )
        except BaseException:
            self.mirror.close()
            raise
        self._accepted = {str(f) for f in (*self.tracker.frames, *self.tracker.static_frames)}
        self.names = [s.dof for s in self.tracker.symbols]
        self.updates = 0
        self.update_ms: list[float] = []
        self._latest: tuple[float, dict[Any, np.ndarray]] | None = None
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._states = session.declare_publisher(self.keys.joint_states)
        self._status = session.declare_publisher(f"{self.keys.root}/tracker/status")
        self._observations = session.declare_subscriber(
            self.keys.observations, self._on_observation
        )
        self._thread = threading.Thread(target=self._loop, daemon=True, name="tracker")
        self._thread.start()

    def _frame(self, name: str) -> str:
        return name if "/" in name else f"{self.object}/links/{name}"

    def _on_observation(self, sample: Any) -> None:
        try:
            stamp, poses, _sigma = read_observation(sample.payload.to_bytes())
        except KineverseError as exc:
            warnings.warn(f"tracker: ignoring an observation: {exc}", RuntimeWarning, stacklevel=1)
            return
        mine = {k: T for k, T in poses.items() if k in self._accepted}
        with self._lock:
            self._latest = (stamp, mine)
        self._wake.set()

    def _loop(self) -> None:
        """Update on the newest observation, at most ``rate`` times a second: the next
        update is due one period after the last one was due (absolute deadlines, so the
        time an update takes is not added to the period)."""
        period, due = 1.0 / self.rate, time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if now < due:
                self._stop.wait(due - now)
                continue
            if not self._wake.wait(0.2):
                continue
            due = max(due + period, time.monotonic() - period)
            self._wake.clear()
            with self._lock:
                latest, self._latest = self._latest, None
            if latest is None:
                continue
            try:
                self.update(*latest)
            except KineverseError as exc:
                warnings.warn(f"tracker: {exc}", RuntimeWarning, stacklevel=1)

    def update(self, stamp: float, poses: dict[Any, np.ndarray]) -> dict[str, float]:
        """One tracker update from observed poses; publishes and returns the estimate."""
        start = time.perf_counter()
        estimate = self.tracker.update(poses)
        self.update_ms.append((time.perf_counter() - start) * 1e3)
        values = {s.dof: v for s, v in estimate.values.items()}
        sd = estimate.sd or {}
        sigma = [
            float(min(sd.get(s, 0.0), _UNKNOWN_SD))
            if math.isfinite(sd.get(s, 0.0))
            else _UNKNOWN_SD
            for s in estimate.values
        ]
        self._states.put(
            state_message(values, stamp=stamp, sigma=sigma, iterations=estimate.iterations)
        )
        self.updates += 1
        if self.updates % 30 == 0:
            ms = np.array(self.update_ms[-1000:])
            status = {"updates": self.updates, "update_ms": {"p50": float(np.median(ms)),
                      "p99": float(np.percentile(ms, 99))}}  # fmt: skip
            self._status.put(json.dumps({"v": PROTOCOL_VERSION, **status}))
        return values

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        for thing in (self._states, self._status, self._observations):
            thing.undeclare()
        self.mirror.close()
