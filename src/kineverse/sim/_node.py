"""The simulator as a network node: builds the scene from the served model, takes velocity
commands, publishes joint states, pose observations and the ground truth."""

from __future__ import annotations

import json
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import KineverseError
from ..model import Model, Path, PathLike
from ..network import PROTOCOL_VERSION, OperationsClient
from ._disturb import Opening, random_openings
from ._messages import SimKeys, observation_message, read_command, state_message
from ._mjcf import articulated_objects
from ._observe import PoseObserver
from ._physics import Simulation
from ._types import MjcfScene, SetupError, SimulationError

__all__ = ["SimulatorNode"]

CAMERAS = ("head_mount_link", "head_camera_link", "head_plate_frame")


class SimulatorNode:
    """Simulates the served model's ``robot`` among its other articulated objects.

    Publishes (stamps are sim time [s]) the robot's joint states at ``rate`` Hz on
    ``…/joint_states`` (the frame publisher's format plus ``stamp`` and ``velocity``), the
    passive objects' true configuration on ``…/sim/truth`` at the same rate, and the
    noisy poses of their links in ``camera``'s view cone at ``observation_rate`` Hz on
    ``…/observations``. Takes velocity commands from ``…/commands/<robot>``. Runs
    ``realtime_factor`` × real time (0: as fast as it can). ``timeout``: how long to
    wait for the robot's model (the mirror's queries get at least 10 s).

    When the host stalls, the node falls behind its clock. A lag up to ``max_lag`` s
    (wall time) is caught up (scheduling jitter: the mean rate stays exact); a longer
    one *slips* the clock: sim time pauses with the stall and continues at the real-time
    pace from there, as a real robot's time would, instead of publishing the missed
    periods as a burst of states (which a 50 Hz consumer answers late or drops). The
    slips are counted in ``…/sim/status`` (``clock_slip_s``, ``slips``) and in
    :meth:`run`'s summary. ``max_lag=None``: never slip (sim time kept at
    ``realtime_factor`` × wall time, in bursts after a stall).

    With ``follow`` the scene follows the served model: an object uploaded, removed or
    changed while the node runs is rebuilt into the scene at the next joint-state period,
    the rest keeping its state (:meth:`Simulation.adopt`); an object MuJoCo cannot
    simulate is left out with a warning. Each rebuild is announced on ``…/sim/status``
    (``"event": "rebuilt"``) and kept in :attr:`rebuilds`. ``local``: a model of objects
    only the simulator knows (simulated, observed, never sent to the server; they shadow
    served objects of the same path). ``packages`` (``{name: directory}``): where this
    machine keeps the packages the received models' mesh URIs name; the mirror resolves
    meshes only inside them, ``ROS_PACKAGE_PATH`` and the shipped packages (see
    :class:`~kineverse.network.OperationsClient`).
    """

    def __init__(
        self,
        session: Any,
        world: str = "default",
        *,
        robot: PathLike,
        objects: Sequence[PathLike] | None = None,
        camera: str | None = None,
        alpha: float = 0.01,
        rate: float = 50.0,
        observation_rate: float = 30.0,
        realtime_factor: float = 1.0,
        max_lag: float | None = 0.1,
        openings: Iterable[Opening] = (),
        random: int = 0,
        seed: int = 0,
        opening_interval: float = 20.0,
        start: Mapping[str, float] | None = None,
        timeout: float = 10.0,
        follow: bool = True,
        local: Model | None = None,
        packages: Mapping[str, str] | None = None,
        fov: float = np.radians(54.0),
        near: float = 0.4,
        far: float = 6.0,
        **options: Any,
    ) -> None:
        if not (rate > 0 and observation_rate > 0 and realtime_factor >= 0 and alpha >= 0):
            raise SetupError("rates must be positive, realtime factor and noise ≥ 0")
        if max_lag is not None and not max_lag >= 0:
            raise SetupError(f"max_lag must be ≥ 0 s or None, got {max_lag}")
        self.keys = SimKeys(world)
        self.robot = Path(robot)
        self.rate, self.observation_rate = float(rate), float(observation_rate)
        self.realtime_factor = float(realtime_factor)
        self.max_lag = None if max_lag is None else float(max_lag)
        self.clock_slip = 0.0  # wall s the clock slipped (stalls not caught up)
        self.slips = 0
        self.mirror = OperationsClient(
            session, world, timeout=max(timeout, 10.0), packages=packages
        )
        self.local = local
        self._objects = None if objects is None else [Path(o) for o in objects]
        try:
            self._wait_for(self.robot, self._objects, timeout)
            built_at = self.mirror.version
            self.sim = Simulation(
                self.mirror.model,
                robots=[self.robot],
                objects=self._objects,
                local=local,
                **options,
            )
        except BaseException:
            self.mirror.close()
            raise
        self.passive = tuple(o for o in self.sim.scene.objects if o != self.robot)
        self._camera_name = camera
        self.camera = self._camera(camera)
        self.observer = PoseObserver(fov=fov, near=near, far=far, alpha=alpha, seed=seed)
        if start:
            self.sim.set_positions(start)
        chosen = list(openings)
        if random:
            parts = self.sim.parts()
            chosen += random_openings(parts, random, seed=seed, interval=opening_interval)
        self.openings = self.sim.schedule(chosen)
        mimics = self.sim.scene.mimics  # their positions follow from the others
        self._published = [n for n in self.sim.robot_dofs() if n not in mimics]
        self._lock = threading.Lock()
        self._pending: dict[str, float] = {}
        self.commands = 0
        self.lag = 0.0
        self._states = session.declare_publisher(self.keys.joint_states)
        self._truth = session.declare_publisher(self.keys.truth)
        self._observations = session.declare_publisher(self.keys.observations)
        self._status = session.declare_publisher(self.keys.status)
        name = str(self.robot).rsplit("/", 1)[-1]
        self._commands = session.declare_subscriber(self.keys.commands(name), self._on_command)
        self._stop = threading.Event()
        self.rebuilds: list[dict[str, Any]] = []
        self._next_scene: tuple[MjcfScene, int] | None = None
        self._watch = self.mirror.model.on_path("", self._on_model) if follow else None
        if follow and self.mirror.version != built_at:  # changed while the scene was built
            self._on_model(None)

    def _wait_for(self, robot: Path, objects: Sequence[Path] | None, timeout: float) -> None:
        mine = articulated_objects(self.local) if self.local is not None else {}
        wanted = [p for p in (robot, *(objects or ())) if p not in mine]
        deadline = time.monotonic() + timeout
        while not all(self.mirror.model.has(p) for p in wanted):
            if time.monotonic() > deadline:
                missing = [str(p) for p in wanted if not self.mirror.model.has(p)]
                raise SimulationError(
                    f"the server's model has no {', '.join(missing)} after {timeout:g} s: "
                    "upload it first (kineverse upload FILE --prefix NAME)"
                )
            time.sleep(0.05)

    def _camera(self, camera: str | None) -> Path:
        links = self.sim.link_poses([self.robot])
        names = [camera] if camera else list(CAMERAS)
        for n in names:
            for candidate in (str(n), f"{self.robot}/links/{n}"):
                if candidate in links:
                    return Path(candidate)
        prefix = f"{self.robot}/links/"
        short = [str(p)[len(prefix) :] for p in links if str(p).startswith(prefix)]
        liked = [n for n in short if any(w in n for w in ("camera", "head", "optical", "rgb"))]
        shown = liked or short
        more = f", … ({len(shown) - 12} more)" if len(shown) > 12 else ""
        raise SetupError(
            f"camera link {camera or ' or '.join(CAMERAS)} not found in {self.robot}: "
            f"name one with --camera LINK (links: {', '.join(shown[:12]) + more or 'none'})"
        )

    # -- following the model ------------------------------------------------------------------
    def _on_model(self, _paths: Any) -> None:
        """A model change (in the mirror's thread, the model consistent): build its scene;
        the loop adopts it at its next period."""
        objects = self._objects
        if objects is not None:  # a named object removed from the server is left out
            have = set(articulated_objects(self.mirror.model))
            have |= set(articulated_objects(self.local)) if self.local is not None else set()
            objects = [o for o in objects if o in have]
        try:
            scene = self.sim.build(self.mirror.model, objects=objects, skip_unsupported=True)
        except KineverseError as exc:  # e.g. the robot was removed: keep the last scene
            self._announce({"event": "rebuild failed", "reason": str(exc)})
            warnings.warn(f"sim: keeping the current scene: {exc}", RuntimeWarning, stacklevel=1)
            return
        with self._lock:
            self._next_scene = (scene, self.mirror.version)

    def _adopt_pending(self) -> None:
        with self._lock:
            pending, self._next_scene = self._next_scene, None
        if pending is None or pending[0].xml == self.sim.scene.xml:
            return
        scene, version = pending
        change = self.sim.adopt(scene)
        self.passive = tuple(o for o in scene.objects if o != self.robot)
        self._published = [n for n in self.sim.robot_dofs() if n not in scene.mimics]
        try:
            self.camera = self._camera(self._camera_name)
        except SimulationError as exc:
            warnings.warn(f"sim: keeping camera {self.camera}: {exc}", RuntimeWarning, stacklevel=1)
        for name, why in scene.skipped_objects.items():
            warnings.warn(f"sim: not simulating {name}: {why}", RuntimeWarning, stacklevel=1)
        event = {"event": "rebuilt", "stamp": change.time, "version": version,
                 **{k: list(v) for k, v in change.__dict__.items() if k != "time"},
                 "skipped": scene.skipped_objects}  # fmt: skip
        self.rebuilds.append(event)
        self._announce(event)

    def _announce(self, event: dict[str, Any]) -> None:
        self._status.put(json.dumps({"v": PROTOCOL_VERSION, **event}))

    # -- network -------------------------------------------------------------------------------
    def _on_command(self, sample: Any) -> None:
        try:
            values = read_command(sample.payload.to_bytes())
        except Exception as exc:
            warnings.warn(f"ignoring a malformed command: {exc}", RuntimeWarning, stacklevel=2)
            return
        with self._lock:
            self._pending.update(values)
            self.commands += 1

    def publish(self) -> None:
        """Joint states and ground truth now."""
        sim = self.sim
        q = sim.positions(self._published)
        self._states.put(state_message(q, stamp=sim.time, velocities=sim.velocities(q)))
        truth = sim.positions(p.name for p in sim.parts())
        self._truth.put(state_message(truth, stamp=sim.time))

    def observe(self) -> int:
        """Publish one observation; returns the number of frames seen."""
        poses = self.sim.link_poses(self.passive)
        seen, sigma = self.observer.observe(self.sim.body_pose(self.camera), poses)
        self._observations.put(
            observation_message(seen, sigma, stamp=self.sim.time, camera=str(self.camera))
        )
        return len(seen)

    # -- the loop ------------------------------------------------------------------------------
    def run(
        self,
        duration: float | None = None,
        *,
        on_tick: Callable[[SimulatorNode], None] | None = None,
    ) -> dict[str, Any]:
        """Simulate until ``duration`` s of sim time (None: until :meth:`stop`); returns a
        summary. ``on_tick`` is called after every joint-state period."""
        sim = self.sim
        period = 1.0 / self.rate
        steps = max(1, round(period / sim.timestep))
        next_observation = sim.time
        start = wall0 = time.monotonic()  # wall0: the pace's origin, moved on by slips
        sim0 = sim.time
        ticks = 0
        while not self._stop.is_set() and (duration is None or sim.time - sim0 < duration):
            self._adopt_pending()
            with self._lock:
                pending, self._pending = self._pending, {}
            if pending:
                sim.command(pending)
            sim.step(steps)
            self.publish()
            if sim.time + 1e-9 >= next_observation:
                self.observe()
                next_observation += 1.0 / self.observation_rate
            ticks += 1
            if on_tick is not None:
                on_tick(self)
            if ticks % round(self.rate) == 0:
                self._status.put(self._status_message(start, sim0))
            if self.realtime_factor > 0:
                ahead = wall0 + (sim.time - sim0) / self.realtime_factor - time.monotonic()
                self.lag = max(0.0, -ahead)
                if self.max_lag is not None and self.lag > self.max_lag:
                    wall0 += self.lag  # slip: the stall is not made up in a burst
                    self.clock_slip += self.lag
                    self.slips += 1
                    self.lag = 0.0
                elif ahead > 0:
                    self._stop.wait(ahead)
        wall = time.monotonic() - start
        return {
            "sim_time_s": round(sim.time - sim0, 3),
            "wall_time_s": round(wall, 3),
            "realtime_factor": round((sim.time - sim0) / wall, 3) if wall > 0 else None,
            "commands": self.commands,
            "clock_slip_s": round(self.clock_slip, 3),
            "slips": self.slips,
            "instabilities": self.sim.instabilities,
            "openings": [o.__dict__ for o in self.openings],
        }

    def _status_message(self, start: float, sim0: float) -> str:
        wall = time.monotonic() - start
        return json.dumps(
            {
                "v": PROTOCOL_VERSION,
                "stamp": self.sim.time,
                "realtime_factor": (self.sim.time - sim0) / wall if wall > 0 else 0.0,
                "commands": self.commands,
                "instabilities": self.sim.instabilities,
                "lag_s": round(self.lag, 4),
                "clock_slip_s": round(self.clock_slip, 4),
                "slips": self.slips,
            }
        )

    def stop(self) -> None:
        """Make :meth:`run` return after its current step."""
        self._stop.set()

    def close(self) -> None:
        self._stop.set()
        if self._watch is not None:
            self._watch.remove()
        for thing in (self._states, self._truth, self._observations, self._status, self._commands):
            thing.undeclare()
        self.mirror.close()
