"""The tidy-up behaviour (thesis §4.2.4, Fig. 4.28): monitor the tracked configuration of
an object; when a part is open, push it closed with the pushing controller; otherwise run
the idle controller. Commands go to the simulator at the robot's joint-state rate."""

from __future__ import annotations

import json
import threading
import time
import warnings
from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np

from .. import math as km
from ..errors import KineverseError, QPError
from ..model import Path
from ..motion import AvoidanceOptions, position_limits
from ..network import PROTOCOL_VERSION, OperationsClient
from ..sim import SimKeys, command_message, read_state
from ._drive import Approach
from ._idle import IdleController, robot_positions
from ._monitor import OpenMonitor
from ._scenario import RobotSetup, part_bodies

__all__ = ["TidyBehaviour"]


def _clip(value: float, bounds: tuple[float, float] | None) -> float:
    return value if bounds is None else float(np.clip(value, *bounds))


def _wait(mirror: OperationsClient, paths: list[str], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not all(mirror.model.has(p) for p in paths):
        if time.monotonic() > deadline:
            missing = [p for p in paths if not mirror.model.has(p)]
            raise KineverseError(f"the server has no {', '.join(missing)}: upload it first")
        time.sleep(0.05)


class TidyBehaviour:
    """Keeps ``object`` closed with ``setup``'s robot (a network node).

    Robot states and the tracked configuration both arrive on ``…/joint_states`` (the
    simulator's robot DoF with ``stamp``; the tracker's object DoF with ``sigma``). On every
    robot state the behaviour computes one command: the pushing controller's for the
    current target, else the idle controller's; Δt is the difference of the states' stamps.
    Events (open, trigger, closed, gave up, failed) and statistics go to ``…/tidy/status``;
    ``monitor`` holds :class:`OpenMonitor` options (thresholds, confidence, hold time).
    With ``prepare`` every DoF's pushing controller is built before the behaviour starts
    (else at a DoF's first trigger, which then waits for its compilation). A push drives
    its part ``push_past`` beyond the closed limit (against the stop); it ends closed,
    after ``push_timeout`` s ("gave up") or after ``fail_after`` s of failed solves
    ("failed"), and a part that gave up or failed is tried again after the other open
    ones. Every robot state is answered in arrival order (one that waited behind another
    too); only states more than ``backlog`` behind the newest are dropped. :meth:`stats`
    holds the loop's figures (commands, dropped states, times).
    ``watch``: objects that may appear on the server later (e.g. one the robot learns);
    when one does, :meth:`add_object` keeps its parts closed too.
    """

    def __init__(
        self,
        session: Any,
        world: str,
        setup: RobotSetup,
        *,
        object: str = "iai_kitchen",
        monitor: dict[str, float] | None = None,
        push_timeout: float = 60.0,
        push_past: float = 0.05,
        fail_after: float = 1.0,
        backlog: int = 25,
        timeout: float = 10.0,
        backend: Any = "c",
        prepare: bool = False,
        watch: Sequence[str] = (),
    ) -> None:
        from ..geometry import CollisionScene

        self.keys = SimKeys(world)
        self.setup, self.object = setup, Path(object)
        self.push_timeout, self.push_past, self.fail_after = push_timeout, push_past, fail_after
        self.mirror = OperationsClient(session, world, timeout=max(timeout, 10.0))
        try:
            _wait(self.mirror, [setup.prefix, str(object)], timeout)
            self.model = self.mirror.model
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                self.scene = CollisionScene(self.model, on_error="warn")
            avoid = None
            if setup.base_kind == "diff-drive":  # it turns next to open parts
                avoid = AvoidanceOptions(str(object), weight=10.0)
            self.idle = IdleController(
                self.model, setup, backend=backend, scene=self.scene, avoid=avoid
            )
        except BaseException:
            self.mirror.close()
            raise
        joints = self.model.get(self.object).joints.values()
        self.dofs = [s for j in joints for s in j.dofs()]
        # a tracked value outside the limits is noise, a measured joint beyond them was
        # pushed there by a contact: both are clipped into the limits
        self._range = position_limits(self.model, self.dofs)
        self._robot_range = position_limits(self.model, robot_positions(self.model, setup))
        self.monitor = OpenMonitor([s.dof for s in self.dofs], **(monitor or {}))
        self.objects = [str(self.object)]
        self._pushers: dict[str, Any] = {}
        self._others: dict[str, dict[str, list[Path]]] = {}  # per pushed DoF: other parts
        self._ignored: dict[str, set[Path]] = {}  # per pushed DoF: bodies never avoided
        self._building = threading.Lock()
        self.backend = backend
        self._backends: dict[str, Any] = {}  # per DoF, where not ``backend``
        self.robot: dict[km.Symbol, float] = {}
        self.tracked: dict[str, float] = {}
        self.target: str | None = None
        self._target_since = 0.0
        self._failing_since: float | None = None
        self._approach: Approach | None = None
        self._opened_at: dict[str, float] = {}
        self._attempts: dict[str, int] = {}
        self.events: list[dict[str, Any]] = []
        self.solve_ms: list[float] = []
        self.commands = 0
        self._stamp: float | None = None
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        # robot states in arrival order, each answered in turn (a state that waited behind
        # another is still answered: the sim's joint-state rate is the command rate)
        self._pending: deque[tuple[float, dict[str, float], float]] = deque()
        self.backlog = backlog
        self.dropped = 0  # states older than ``backlog`` newer ones, never answered
        self._gaps: deque[float] = deque(maxlen=5000)  # between robot states' arrivals [ms]
        self._arrived = 0.0
        self._latency: deque[float] = deque(maxlen=5000)  # state arrival → tick [ms]
        self._cycle: deque[float] = deque(maxlen=5000)  # tick → command sent [ms]
        name = setup.prefix.rsplit("/", 1)[-1]
        self._commands = session.declare_publisher(self.keys.commands(name))
        self._status = session.declare_publisher(f"{self.keys.root}/tidy/status")
        self._states = session.declare_subscriber(self.keys.joint_states, self._on_state)
        if prepare:
            self.prepare()
        self._thread = threading.Thread(target=self._loop, daemon=True, name="tidy")
        self._thread.start()
        self._watches = [self.model.on_path(w, self._watcher(w)) for w in watch]
        for w in watch:
            self._appeared(w)

    def _watcher(self, path: str) -> Any:
        return lambda _changed: self._appeared(path)

    def _appeared(self, path: str) -> None:
        if str(Path(path)) not in self.objects and self.model.has(path):
            self.add_object(path)

    def add_object(self, path: str) -> None:
        """Keep the parts of the served object ``path`` closed too (e.g. one that appeared
        after the start); its pushing controllers are built in the background, with
        CasADi's interpreted functions (ready in about a second where generating C code
        takes 10–30 s here, and as fast per step for one pushed part: 0.14 vs 0.16 ms)."""
        dofs = [s for j in self.model.get(path).joints.values() for s in j.dofs()]
        limits = position_limits(self.model, dofs)
        self._backends.update((s.dof, "casadi") for s in dofs)
        with self._lock:
            self.objects.append(str(Path(path)))
            self.dofs += dofs
            self._range.update(limits)
            self.monitor.add(s.dof for s in dofs)
        self._event("object added", str(Path(path)), self._stamp or 0.0, 0.0)
        worker = threading.Thread(target=self.prepare, args=([s.dof for s in dofs],), daemon=True)
        worker.start()

    # -- inputs ----------------------------------------------------------------------------
    def _on_state(self, sample: Any) -> None:
        try:
            values, doc = read_state(sample.payload.to_bytes())
        except Exception:
            return
        stamp = float(doc.get("stamp", 0.0))
        if any(n.startswith(f"{self.setup.prefix}/") for n in values):
            now = time.perf_counter()
            with self._lock:
                if self._arrived:
                    self._gaps.append((now - self._arrived) * 1e3)
                self._arrived = now
                self._pending.append((stamp, values, now))
                while len(self._pending) > self.backlog:
                    self._pending.popleft()
                    self.dropped += 1
            self._wake.set()
        elif any(n.startswith(f"{o}/") for o in self.objects for n in values):
            sd = dict(zip(values, doc.get("sigma") or [0.0] * len(values), strict=False))
            with self._lock:
                self.tracked.update(values)
                for dof in self.monitor.update(stamp, values, sd):
                    if self.monitor.is_open(dof):
                        self._opened_at[dof] = stamp
                        self._event("open", dof, stamp, values[dof], sd.get(dof, 0.0))

    def _event(self, kind: str, dof: str, stamp: float, q: float, sd: float = 0.0) -> None:
        event = {"event": kind, "dof": dof, "stamp": stamp, "q": q, "sd": sd}
        self.events.append(event)
        self._status.put(json.dumps({"v": PROTOCOL_VERSION, **event}))

    # -- the loop --------------------------------------------------------------------------
    def _loop(self) -> None:
        while not self._stop.is_set():
            if not self._wake.wait(0.2):
                continue
            self._wake.clear()
            while not self._stop.is_set():
                with self._lock:
                    if not self._pending:
                        break
                    stamp, values, arrived = self._pending.popleft()
                self._latency.append((time.perf_counter() - arrived) * 1e3)
                try:
                    self._tick(stamp, values)
                except Exception as exc:  # keep serving; say what went wrong
                    what = f"{type(exc).__name__}: {exc}"
                    warnings.warn(f"tidy: {what}", RuntimeWarning, stacklevel=1)

    def _tick(self, stamp: float, values: dict[str, float]) -> None:
        begin = time.perf_counter()
        self.robot = {km.Position(n): _clip(v, self._robot_range.get(n)) for n, v in values.items()}
        dt = 0.02 if self._stamp is None else float(np.clip(stamp - self._stamp, 1e-3, 0.1))
        self._stamp = stamp
        with self._lock:
            tracked = dict(self.tracked)
            triggered = self._choose(stamp, tracked)
            target = self.target
        if triggered and target is not None:  # built outside the lock: it may compile
            self._approach = self._approach_to(target, stamp, tracked)
            if self._approach is None:
                self._pusher(target).reset()
            else:  # built while the base drives there
                threading.Thread(target=self._pusher, args=(target,), daemon=True).start()
        start = time.perf_counter()
        command = None
        if target is not None and self._approach is not None:
            command = self._approach.command(self.idle, self._with_parts(tracked), stamp, dt)
            if command is None:  # there: push
                self._approach = None
                self._event("approached", target, stamp, tracked.get(target, 0.0))
                self._pusher(target).reset()
        if command is None and target is not None:
            command = self._push(target, stamp, dt, tracked)
        elif command is None:
            command = self.idle.step(self._with_parts(tracked), stamp, dt)
        solve_ms = (time.perf_counter() - start) * 1e3
        self.solve_ms.append(solve_ms)
        prefix = f"{self.setup.prefix}/"
        out = {s.name: v for s, v in command.items() if s.dof.startswith(prefix)}
        self._commands.put(command_message(out, stamp=stamp, solve_ms=solve_ms))
        self._cycle.append((time.perf_counter() - begin) * 1e3)
        self.commands += 1
        if self.commands % 50 == 0:
            self._status.put(json.dumps({"v": PROTOCOL_VERSION, **self.stats()}))

    def _with_parts(self, tracked: dict[str, float]) -> dict[km.Symbol, float]:
        """The robot's state with the parts' tracked values (clipped into their limits):
        where avoidance rows see them."""
        parts: dict[km.Symbol, float] = {
            km.Position(d): _clip(q, self._range.get(d)) for d, q in tracked.items()
        }
        return {**parts, **self.robot}

    def _push(
        self, target: str, stamp: float, dt: float, tracked: dict[str, float]
    ) -> dict[km.Symbol, float]:
        """One pushing command. A failed solve stops the robot for this cycle; failures
        for ``fail_after`` s in a row end the push ("failed"). In contact, the value the
        pusher corrected from touch goes to the monitor too (the robot feels the part)."""
        pusher = self._pusher(target)
        state = dict(self.robot)
        if pusher.avoidance is not None:  # the other parts where tracked, closed ones ignored
            state = self._with_parts(tracked)
            shut = self.monitor.open_above
            closed = {b for d, found in self._others[target].items()
                      if state.get(km.Position(d), 0.0) < shut for b in found}  # fmt: skip
            pusher.avoidance.ignore = self._ignored[target] | closed
        state[km.Position(target)] = _clip(tracked.get(target, 0.0), self._range.get(target))
        try:
            command = pusher.step(state, dt)
        except QPError as exc:
            if self._failing_since is None:
                self._failing_since = stamp
            elif stamp - self._failing_since > self.fail_after:
                with self._lock:
                    self._finish("failed", target, stamp, tracked, str(exc))
            return dict.fromkeys((c.symbol for c in pusher.controlled), 0.0)
        self._failing_since = None
        if pusher.last_correction:
            felt = state[km.Position(target)] + pusher.last_correction
            with self._lock:
                self.monitor.update(stamp, {target: felt})
        return command

    def _approach_to(self, dof: str, stamp: float, tracked: dict[str, float]) -> Approach | None:
        """A diff drive's way to the part first (:class:`Approach`), else None."""
        if self.setup.approach is None:
            return None
        q = _clip(tracked.get(dof, 0.0), self._range.get(dof))
        try:
            return Approach(self.model, dof, q, stamp, standoff=self.setup.approach, timeout=15.0)
        except (KineverseError, ValueError):
            return None

    def _choose(self, stamp: float, tracked: dict[str, float]) -> bool:
        """End the current push if it is over; pick the next target: the open DoF tried
        least often, then the one open longest. True: a new one."""
        if self.target is not None:
            if not self.monitor.is_open(self.target):
                self._finish("closed", self.target, stamp, tracked)
            elif stamp - self._target_since > self.push_timeout:
                self._finish("gave up", self.target, stamp, tracked)
        if self.target is None:
            candidates = self.monitor.open()
            if candidates:
                key = {d: (self._attempts.get(d, 0), self._opened_at.get(d, 0.0), k)
                       for k, d in enumerate(candidates)}  # fmt: skip
                self.target, self._target_since = min(candidates, key=key.__getitem__), stamp
                self._failing_since = None
                self._event("trigger", self.target, stamp, tracked.get(self.target, 0.0))
                return True
        return False

    def _finish(self, kind: str, dof: str, stamp: float, tracked: dict, why: str = "") -> None:
        """End the push of ``dof``; one that gave up or failed stays open and is tried
        again after the other open parts."""
        self._event(kind, dof, stamp, tracked.get(dof, 0.0))
        if kind == "closed":
            self._attempts.pop(dof, None)
        else:
            self._attempts[dof] = self._attempts.get(dof, 0) + 1
            if why:
                warnings.warn(f"tidy: push of {dof} {kind}: {why}", RuntimeWarning, stacklevel=2)
        self.target, self._approach = None, None

    def _pusher(self, dof: str) -> Any:
        with self._building:
            return self._pushers.get(dof) or self._build(dof)

    def _build(self, dof: str) -> Any:
        lower = self._range.get(dof, (0.0, 0.0))[0]  # pushed against the closed stop:
        goal = lower - self.push_past  # it ends closed, not creeping towards it
        found = self._pushers[dof] = self.setup.pushing_controller(
            self.model, self.scene, dof, goal=goal, backend=self._backends.get(dof, self.backend)
        )
        if found.avoidance is not None:
            self._others[dof] = part_bodies(self.model, dof)
            self._ignored[dof] = set(found.avoidance.ignore)
        return found

    def prepare(self, dofs: list[str] | None = None) -> None:
        """Build the pushing controllers now (each compiles its QP once) instead of at the
        first trigger."""
        for dof in dofs if dofs is not None else [s.dof for s in self.dofs]:
            if self._stop.is_set():
                return
            try:
                self._pusher(dof)
            except KineverseError as exc:
                warnings.warn(f"tidy: cannot push {dof}: {exc}", RuntimeWarning, stacklevel=2)

    def stats(self) -> dict[str, Any]:
        """Commands sent, robot states dropped (more than ``backlog`` newer ones came
        first), and p50/p99 [ms] of the solve, of a state's wait for the loop, of the
        whole cycle and of the gaps between the robot states' arrivals."""

        def p(values: Any) -> dict[str, float]:
            ms = np.array(values) if len(values) else np.zeros(1)
            return {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99))}

        return {
            "commands": self.commands,
            "dropped": self.dropped,
            "solve_ms": p(self.solve_ms[-5000:]),
            "latency_ms": p(self._latency),
            "arrival_gap_ms": p(self._gaps) | {"max": max(self._gaps, default=0.0)},
            "cycle_ms": p(self._cycle),
            "target": self.target,
            "triggers": sum(e["event"] == "trigger" for e in self.events),
        }

    def close(self) -> None:
        self._stop.set()
        for handle in self._watches:
            handle.remove()
        self._thread.join(timeout=5.0)
        for thing in (self._states, self._commands, self._status):
            thing.undeclare()
        self.mirror.close()
