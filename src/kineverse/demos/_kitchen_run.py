"""Running the full kitchen system as separate processes (server, simulator, tracker,
tidy-up behaviour) and recording what goes over the network."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Any

from ..errors import KineverseError

__all__ = ["Fault", "Processes", "Recording", "parse_fault"]


@dataclass(frozen=True)
class Fault:
    """At sim time ``t``: SIGKILL ``process`` (server, tracker or tidy), restart it after
    ``downtime`` s."""

    process: str
    t: float
    downtime: float = 2.0


def parse_fault(text: str) -> Fault:
    """``PROCESS@T`` (PROCESS: server, tracker or tidy)."""
    name, _, t = text.partition("@")
    try:
        when = float(t)
    except ValueError:
        when = -1.0
    if name not in ("server", "tracker", "tidy") or when < 0:
        raise KineverseError(f"fault {text!r} is not PROCESS@T with PROCESS server|tracker|tidy")
    return Fault(name, when)


class Processes:
    """The programs of one run, each a ``python -m kineverse`` process with its log; all
    of them are ended (SIGTERM, then SIGKILL) by :meth:`stop`, also on errors."""

    def __init__(self, directory: FilePath, endpoint: str, world: str) -> None:
        self.directory, self.endpoint, self.world = directory, endpoint, world
        self.commands: dict[str, list[str]] = {}
        self.running: dict[str, subprocess.Popen[str]] = {}
        self.restarts: dict[str, int] = {}

    def start(self, name: str, *args: str, connect: bool = True) -> subprocess.Popen[str]:
        where = ["--connect", self.endpoint] if connect else ["--listen", self.endpoint]
        command = [sys.executable, "-m", "kineverse", *args, "--world", self.world, *where]
        self.commands[name] = command
        return self._spawn(name)

    def _spawn(self, name: str) -> subprocess.Popen[str]:
        log = (self.directory / f"{name}.log").open("a")
        proc = subprocess.Popen(
            self.commands[name], stdout=log, stderr=subprocess.STDOUT, text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )  # fmt: skip
        log.close()
        self.running[name] = proc
        return proc

    def kill(self, name: str) -> None:
        proc = self.running.get(name)
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)

    def restart(self, name: str) -> None:
        self.kill(name)
        self.restarts[name] = self.restarts.get(name, 0) + 1
        self._spawn(name)

    def alive(self, name: str) -> bool:
        proc = self.running.get(name)
        return proc is not None and proc.poll() is None

    def stop(self, timeout: float = 10.0) -> dict[str, int | None]:
        for proc in self.running.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout
        codes: dict[str, int | None] = {}
        for name, proc in self.running.items():
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
            codes[name] = proc.returncode
        return codes


@dataclass
class Recording:
    """What one run published: truth, estimates, commands and behaviour events, each with
    its sim-time stamp (lists of (stamp, ...) rows)."""

    truth: list[tuple[float, dict[str, float]]] = field(default_factory=list)
    estimates: list[tuple[float, dict[str, float], list[float]]] = field(default_factory=list)
    commands: list[tuple[float, float]] = field(default_factory=list)  # stamp, solve ms
    events: list[dict[str, Any]] = field(default_factory=list)
    robot: list[tuple[float, dict[str, float]]] = field(default_factory=list)
    tidy: dict[str, Any] = field(default_factory=dict)  # the behaviour's last statistics
    sim: dict[str, Any] = field(default_factory=dict)  # the simulator's last status

    def __post_init__(self) -> None:
        self._lock = threading.Lock()
        self._subscribers: list[Any] = []

    def listen(self, session: Any, world: str, robot: str, obj: str) -> None:
        from ..sim import SimKeys, read_state

        keys = SimKeys(world)

        def on_state(sample: Any) -> None:
            values, doc = read_state(sample.payload.to_bytes())
            stamp = float(doc.get("stamp", 0.0))
            with self._lock:
                if "sigma" in doc and any(n.startswith(f"{obj}/") for n in values):
                    self.estimates.append((stamp, values, list(doc["sigma"])))
                elif any(n.startswith(f"{robot}/") for n in values):
                    self.robot.append((stamp, values))

        def on_truth(sample: Any) -> None:
            values, doc = read_state(sample.payload.to_bytes())
            with self._lock:
                self.truth.append((float(doc.get("stamp", 0.0)), values))

        def on_command(sample: Any) -> None:
            doc = json.loads(sample.payload.to_bytes())
            with self._lock:
                self.commands.append((float(doc.get("stamp", 0.0)), float(doc.get("solve_ms", 0))))

        def on_status(sample: Any) -> None:
            doc = json.loads(sample.payload.to_bytes())
            with self._lock:
                if "event" in doc:
                    self.events.append(doc)
                elif "commands" in doc:
                    self.tidy = doc

        def on_sim_status(sample: Any) -> None:
            doc = json.loads(sample.payload.to_bytes())
            if "realtime_factor" in doc:
                with self._lock:
                    self.sim = doc

        self._subscribers = [
            session.declare_subscriber(keys.status, on_sim_status),
            session.declare_subscriber(keys.joint_states, on_state),
            session.declare_subscriber(keys.truth, on_truth),
            session.declare_subscriber(keys.commands(robot), on_command),
            session.declare_subscriber(f"{keys.root}/tidy/status", on_status),
        ]

    @property
    def sim_time(self) -> float:
        with self._lock:
            return self.truth[-1][0] if self.truth else 0.0

    def close(self) -> None:
        for s in self._subscribers:
            s.undeclare()
        self._subscribers = []
