"""The base of the publishers that mirror a served model and publish at a fixed rate."""

from __future__ import annotations

import threading
import time
import warnings
from collections.abc import Mapping
from typing import Any

from .. import math as km
from ..errors import KineverseError

__all__ = ["PeriodicPublisher"]


class PeriodicPublisher:
    """What the frame publisher and the ROS 2 bridge share: configuration values by
    symbol, a rebuild flag set when the mirrored model changes, a thread calling
    :meth:`publish` ``rate`` times a second (after a stall it skips the missed periods
    instead of publishing them in a burst), and each kind of failure warned once.

    A subclass calls ``super().__init__(rate)`` first, sets up what it publishes, then
    :meth:`_start`; it implements :meth:`publish` (and rebuilds when ``_dirty``), and its
    ``close()`` begins with ``if not self._stop_loop(): return``.
    """

    #: Named in the warning when a publish fails.
    label = "publisher"

    def __init__(self, rate: float) -> None:
        if not rate > 0:
            raise KineverseError(f"rate must be positive, got {rate}")
        self.rate = float(rate)
        #: Current configuration values by symbol (0 when not given).
        self.values: dict[km.Symbol, float] = {}
        #: Number of messages published.
        self.published = 0
        self._lock = threading.Lock()
        self._dirty = True
        self._warned: set[str] = set()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def publish(self) -> None:
        """Publish now (the loop does this at ``rate``)."""
        raise NotImplementedError

    def set_values(self, values: Mapping[km.Symbol, float]) -> None:
        """Set configuration values directly (as a joint-state message would)."""
        with self._lock:
            self.values.update({s: float(v) for s, v in values.items()})

    def _mark(self, _paths: Any = None) -> None:
        self._dirty = True

    def _warn_once(self, key: str, message: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            warnings.warn(message, RuntimeWarning, stacklevel=2)

    def _start(self, name: str) -> None:
        self._thread = threading.Thread(target=self._loop, daemon=True, name=name)
        self._thread.start()

    def _loop(self) -> None:
        period, next_time = 1.0 / self.rate, time.monotonic()
        while not self._stop.is_set():
            try:
                self.publish()
            except Exception as exc:  # keep publishing; say what went wrong once
                self._warn_once(f"publish {type(exc).__name__}", f"{self.label}: {exc}")
            next_time = max(next_time + period, time.monotonic() - period)
            self._stop.wait(max(0.0, next_time - time.monotonic()))

    def _stop_loop(self) -> bool:
        """End the loop; False if it had been stopped already (close is idempotent)."""
        if self._stop.is_set():
            return False
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        return True
