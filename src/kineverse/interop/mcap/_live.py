"""Recording a live world: the model mirrored from its server, the configuration from
the joint-state stream, sampled at a fixed rate into an MCAP file."""

from __future__ import annotations

import threading
import time
from pathlib import Path as FilePath
from typing import Any

from ... import math as km
from ...errors import KineverseError
from ...model import PathLike
from .._joint_states import read_joint_state
from ._writer import McapRecorder

__all__ = ["WorldRecorder"]


class WorldRecorder:
    """Record the model served in ``world`` (frames at or below ``root``) to ``path``:
    the URDF and fixed transforms on start and after every model change, joint states
    and moving transforms ``rate`` times a second (wall-clock stamps). :meth:`close`
    finishes the file."""

    def __init__(
        self,
        session: Any,
        world: str,
        path: str | FilePath,
        *,
        root: PathLike = "",
        rate: float = 30.0,
        timeout: float = 5.0,
    ) -> None:
        from ...network import OperationsClient

        if not rate > 0:
            raise KineverseError(f"rate must be positive, got {rate}")
        self.rate = float(rate)
        self.mirror = OperationsClient(session, world, timeout=timeout)
        self.recorder = McapRecorder(path, root=root, name=world)
        self.values: dict[km.Symbol, float] = {}
        self._lock = threading.Lock()
        self._changed = True
        self._handle = self.mirror.model.on_path(root, self._mark)
        self._subscriber = session.declare_subscriber(self.mirror.keys.joint_states, self._on_state)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True, name="kineverse-record")
        self._thread.start()

    @property
    def samples(self) -> int:
        return self.recorder.samples

    def _mark(self, _paths: Any = None) -> None:
        self._changed = True

    def _on_state(self, sample: Any) -> None:
        tree = self.recorder.tree
        symbols = tree.poses.symbols if tree is not None else ()
        values = read_joint_state(sample.payload.to_bytes(), symbols)
        with self._lock:
            self.values.update(values)

    def _loop(self) -> None:
        period = 1.0 / self.rate
        next_time = time.monotonic()
        while not self._stop.is_set():
            self.sample()
            next_time += period
            self._stop.wait(max(0.0, next_time - time.monotonic()))

    def sample(self) -> None:
        """Write one sample now (after the model, if it changed)."""
        with self._lock:
            if self._changed:
                self._changed = False
                self.recorder.record_model(self.mirror.model)
            self.recorder.record(None, dict(self.values))

    def close(self) -> None:
        """Stop sampling and finish the file (idempotent)."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._handle.remove()
        self._subscriber.undeclare()
        self.mirror.close()
        with self._lock:
            self.recorder.close()
