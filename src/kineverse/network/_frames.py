"""The frame publisher (the robot_state_publisher of Kineverse) and a frame listener.

The publisher mirrors a model through an :class:`OperationsClient`, takes configuration
values from joint-state messages and publishes the poses of all frames at a fixed rate;
the frames that depend on no symbol are published once per model change on a separate
key and answered to late joiners by a queryable.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np
import zenoh

from .. import math as km
from ..errors import KineverseError, SymbolError
from ..math import matrices_from_poses, poses_from_matrices
from ..model import DEFAULT_REGISTRY, Model, Path, PathLike, Registry
from ._operations import OperationsClient
from ._periodic import PeriodicPublisher
from ._protocol import PROTOCOL_VERSION, Keys, field, parse, strings

__all__ = [
    "FrameListener",
    "FramePublisher",
    "joint_state_message",
    "matrices_from_poses",
    "poses_from_matrices",
]


def joint_state_message(values: Mapping[Any, float], *, source: str | None = None) -> str:
    """A joint-state message ``{"v": 2, "name": [...], "position": [...]}`` from
    {joint path, DoF symbol or joint name: position}; ``source`` (e.g. a viewer's id, so
    it can skip its own messages) is added as ``"source"``."""
    names = [k.name if isinstance(k, km.Symbol) else str(k) for k in values]
    doc: dict[str, Any] = {
        "v": PROTOCOL_VERSION,
        "name": names,
        "position": [float(v) for v in values.values()],
    }
    if source is not None:
        doc["source"] = source
    return json.dumps(doc)


class FramePublisher(PeriodicPublisher):
    """Publishes T_world_frame of every frame at or below ``root`` of the served model.

    Configuration values arrive as joint-state messages on ``kineverse/<world>/joint_states``
    (names: a joint's path, a symbol name such as ``pr2/joints/x__position``, or a joint's
    own name when it is unambiguous; values not given stay 0). Poses go to
    ``…/frames`` at ``rate`` Hz and, for the frames that depend on no symbol, once per
    model change to ``…/frames_static`` (also answered as a query for late joiners).
    Model changes are followed live: the pose function is rebuilt when a frame changes.
    ``published`` counts the frames messages.
    """

    label = "frame publisher"

    def __init__(
        self,
        session: Any,
        world: str = "default",
        *,
        root: PathLike = "",
        rate: float = 30.0,
        backend: Literal["casadi", "c"] = "casadi",
        registry: Registry = DEFAULT_REGISTRY,
        timeout: float = 5.0,
    ) -> None:
        super().__init__(rate)
        self.session = session
        self.keys = Keys(world)
        self.root = Path(root)
        self.backend = backend
        self._static_text = json.dumps({"v": PROTOCOL_VERSION, "ok": True, "frames": {}})
        self._dynamic: tuple[list[str], Any, tuple[km.Symbol, ...]] = ([], None, ())
        self._by_short: dict[str, km.Symbol | None] = {}
        self.mirror = OperationsClient(session, world, registry=registry, timeout=timeout)
        self.mirror.model.on_path(self.root, self._mark)
        self._frames = session.declare_publisher(self.keys.frames)
        self._static = session.declare_publisher(
            self.keys.frames_static, congestion_control=zenoh.CongestionControl.BLOCK
        )
        self._static_queryable = session.declare_queryable(
            self.keys.frames_static, self._answer_static
        )
        self._joint_states = session.declare_subscriber(self.keys.joint_states, self._on_state)
        self._start("frame-publisher")

    # -- the pose function ---------------------------------------------------------------------
    def _rebuild(self) -> None:
        from ..kinematics import frames

        model: Model = self.mirror.model
        found = frames(model, self.root) if model.has(self.root) or not self.root else {}
        static: dict[str, Any] = {}
        dynamic_names: list[str] = []
        dynamic: list[Any] = []
        for path, frame in found.items():
            if km.is_symbolic(frame.pose) and frame.symbols:
                dynamic_names.append(str(path))
                dynamic.append(frame.pose)
            else:
                static[str(path)] = np.asarray(frame.pose, dtype=float)
        symbols: tuple[km.Symbol, ...] = ()
        function = None
        if dynamic:
            used: set[km.Symbol] = set()
            for pose in dynamic:
                used |= km.free_symbols(pose)
            symbols = tuple(sorted(used, key=lambda s: s.name))
            function = km.compile(dynamic, symbols, backend=self.backend)
        short: dict[str, km.Symbol | None] = {}
        for s in symbols:
            name = s.dof.rsplit("/", 1)[-1]
            short[name] = None if name in short else s  # None: ambiguous
        names = list(static)
        text = self._message(names, [static[n] for n in names], ok=True)
        with self._lock:
            self._dynamic = (dynamic_names, function, symbols)
            self._by_short = short
            self._static_text = text
        self._static.put(text)

    def _answer_static(self, query: Any) -> None:
        query.reply(query.key_expr, self._static_text)

    # -- configuration -------------------------------------------------------------------------
    def _symbol(self, name: str) -> km.Symbol | None:
        if "__" in name:
            try:
                return km.symbol_from_name(name)
            except SymbolError:
                return None
        found = self._by_short.get(name)
        if found is not None:
            return found
        try:
            return km.Position(name)
        except SymbolError:
            return None

    def _on_state(self, sample: Any) -> None:
        try:
            doc = parse(sample.payload.to_bytes())
            names = strings(doc, "name") or []
            positions = field(doc, "position", list, [])
            if len(positions) != len(names) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in positions
            ):
                raise KineverseError("'position' must be numbers, one per name")
        except Exception as exc:
            self._warn_once("malformed", f"ignoring a malformed joint state: {exc}")
            return
        with self._lock:
            used = set(self._dynamic[2])
            for name, value in zip(names, positions, strict=True):
                symbol = self._symbol(name)
                if symbol is None:
                    self._warn_once(name, f"ignoring joint state {name!r}: not a joint or symbol")
                    continue
                if symbol not in used:  # kept: a later model change may bring its frames
                    self._warn_once(name, f"joint state {name!r}: no frame depends on it (yet)")
                self.values[symbol] = float(value)

    # -- publishing ----------------------------------------------------------------------------
    def publish(self) -> None:
        """Publish the dynamic frames now (the loop does this at ``rate``)."""
        if self._dirty:
            self._dirty = False
            self._rebuild()
        with self._lock:
            names, function, symbols = self._dynamic
            q = np.array([self.values.get(s, 0.0) for s in symbols])
        poses = function(q) if function is not None else []
        self._frames.put(self._message(names, poses, stamp=time.time()))
        self.published += 1

    def _message(self, names: list[str], poses: Any, **extra: Any) -> str:
        """A frames message: ``names`` with their 4×4 poses as ``x y z qx qy qz qw``."""
        rows = poses_from_matrices(np.asarray(poses)) if len(names) else np.zeros((0, 7))
        frames = {n: list(map(float, r)) for n, r in zip(names, rows, strict=True)}
        doc = {"v": PROTOCOL_VERSION, "version": self.mirror.version, **extra, "frames": frames}
        return json.dumps(doc)

    def close(self) -> None:
        """Stop publishing (idempotent); the session stays open."""
        if not self._stop_loop():
            return
        for thing in (self._frames, self._static, self._static_queryable, self._joint_states):
            thing.undeclare()
        self.mirror.close()


class FrameListener:
    """The latest frame poses published under ``kineverse/<world>``: ``poses[path]`` is a
    4×4 T_world_frame; static frames are queried on start and followed afterwards."""

    def __init__(self, session: Any, world: str = "default", *, timeout: float = 5.0) -> None:
        self.keys = Keys(world)
        self.poses: dict[str, np.ndarray] = {}
        #: Model version and stamp of the latest dynamic frames message.
        self.version = -1
        self.stamp = 0.0
        self.received = 0
        self._lock = threading.Lock()
        self._subscribers = [
            session.declare_subscriber(self.keys.frames, self._on_frames),
            session.declare_subscriber(self.keys.frames_static, self._on_frames),
        ]
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            replies = [r for r in session.get(self.keys.frames_static, timeout=0.5) if r.ok]
            if replies:
                self._read(parse(replies[0].ok.payload.to_bytes(), strict=False), dynamic=False)
                break
            time.sleep(0.05)

    def _on_frames(self, sample: Any) -> None:
        try:
            doc = parse(sample.payload.to_bytes(), strict=False)
        except Exception:
            return
        self._read(doc, dynamic=str(sample.key_expr) == self.keys.frames)

    def _read(self, doc: Mapping[str, Any], *, dynamic: bool) -> None:
        frames = doc.get("frames")
        if not isinstance(frames, dict) or not frames:
            return
        names = list(frames)
        try:
            T = matrices_from_poses(np.array([frames[n] for n in names], dtype=float))
        except (ValueError, TypeError):
            return
        with self._lock:
            self.poses.update(zip(names, T, strict=True))
            if dynamic:
                self.version = int(doc.get("version", -1))
                self.stamp = float(doc.get("stamp", 0.0))
                self.received += 1

    def close(self) -> None:
        for s in self._subscribers:
            s.undeclare()
        self._subscribers = []
