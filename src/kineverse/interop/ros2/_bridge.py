"""The ROS 2 bridge: a model server's world as ``/tf``, ``/tf_static``,
``/robot_description`` and ``/joint_states``, and ROS ``/joint_states`` into Kineverse."""

from __future__ import annotations

import json
import threading
import time
from typing import Any, Literal

import numpy as np

from ... import math as km
from ...errors import KineverseError
from ...kinematics import frames
from ...model import DEFAULT_REGISTRY, Path, PathLike, Registry
from ...network import (
    Keys,
    OperationsClient,
    PeriodicPublisher,
    joint_state_message,
    poses_from_matrices,
)
from ._msgs import (
    Header,
    JointState,
    Quaternion,
    String,
    TFMessage,
    Time,
    Transform,
    TransformStamped,
    Vector3,
)
from ._names import Naming, robot_description

__all__ = ["Ros2Bridge"]


def _tf_message(pairs: list[tuple[str, str]], T: np.ndarray, stamp: Time) -> TFMessage:
    """A TFMessage of (parent, child) frame ids with their T_parent_child (N, 4, 4)."""
    rows = poses_from_matrices(T) if len(pairs) else np.zeros((0, 7))
    return TFMessage(
        [
            TransformStamped(
                Header(stamp, parent),
                child,
                Transform(Vector3(*map(float, r[:3])), Quaternion(*map(float, r[3:]))),
            )
            for (parent, child), r in zip(pairs, rows, strict=True)
        ]
    )


def _symbol_named(name: str) -> km.Symbol | None:
    try:
        return km.symbol_from_name(name) if "__" in name else None
    except KineverseError:
        return None


class Ros2Bridge(PeriodicPublisher):
    """Bridges world ``world`` of a model server to ROS 2.

    Publishes, for the frames at or below ``root``: ``/tf`` (frames whose transform from
    their parent moves, at ``rate`` Hz), ``/tf_static`` (fixed transforms; reliable +
    transient local, republished when the model changes), ``/robot_description`` (URDF,
    transient local) and ``/joint_states`` (the DoF, at ``rate``). Configuration values
    come from the Kineverse joint-state stream ``kineverse/<world>/joint_states``; ROS
    ``/joint_states`` (e.g. a robot driver) are forwarded into that stream, so the frame
    publisher and every other Kineverse consumer follow the ROS robot. DoF driven from
    ROS are not echoed back on ``/joint_states``.

    Args:
        session: Zenoh session reaching the model server.
        root: model subtree to publish ("" = the whole world).
        prefix: prepended to every link frame id and joint name (several robots).
        rmw: ``"dds"`` (Cyclone DDS, ROS 2's default RMWs) or ``"zenoh"`` (rmw_zenoh's
            format on ``ros_session``; untested against a real rmw_zenoh node).
        domain_id: the ROS domain (``ROS_DOMAIN_ID``).
        dds_config: Cyclone XML or file (default ``CYCLONEDDS_URI``).
        ros_session: Zenoh session of the ROS side for ``rmw="zenoh"``, with timestamping
            enabled (:func:`ros_zenoh_session`).
    """

    label = "ROS 2 bridge"

    def __init__(
        self,
        session: Any,
        world: str = "default",
        *,
        root: PathLike = "",
        rate: float = 30.0,
        prefix: str = "",
        rmw: Literal["dds", "zenoh"] = "dds",
        domain_id: int = 0,
        dds_config: str | None = None,
        ros_session: Any = None,
        node_name: str = "kineverse_bridge",
        backend: Literal["casadi", "c"] = "casadi",
        registry: Registry = DEFAULT_REGISTRY,
        timeout: float = 5.0,
    ) -> None:
        super().__init__(rate)
        self.session, self.keys, self.root = session, Keys(world), Path(root)
        self.prefix, self.backend = prefix, backend
        #: ROS joint-state messages received (``published`` counts the /tf messages).
        self.received = 0
        self._from_ros: set[km.Symbol] = set()
        self._naming: Naming | None = None
        self._moving: tuple[list[tuple[str, str]], Any, tuple[km.Symbol, ...]] = ([], None, ())
        self._stream: Any = None  # set below; ROS joint states before it are not forwarded
        self._stream_lock = threading.Lock()
        self.transport = t = self._open_transport(
            rmw, domain_id, dds_config, ros_session, node_name
        )
        try:
            self._tf = t.writer("/tf", TFMessage, "tf")
            self._tf_static = t.writer("/tf_static", TFMessage, "latched")
            self._description = t.writer("/robot_description", String, "latched")
            self._states_out = t.writer("/joint_states", JointState, "default")
            self._states_in = t.reader("/joint_states", JointState, "states_in", self._on_ros_state)
            self.mirror = OperationsClient(session, world, registry=registry, timeout=timeout)
        except BaseException:  # e.g. no server: leave no DDS participant behind
            t.close()
            raise
        self.mirror.model.on_path(self.root, self._mark)
        self._stream = session.declare_publisher(self.keys.joint_states)
        self._stream_in = session.declare_subscriber(self.keys.joint_states, self._on_stream)
        self._start("ros2-bridge")

    @staticmethod
    def _open_transport(
        rmw: str, domain_id: int, config: str | None, ros_session: Any, node_name: str
    ) -> Any:
        if rmw == "dds":
            from ._dds import DdsTransport

            return DdsTransport(domain_id, config=config, node_name=node_name)
        if rmw == "zenoh":
            from ._rmw_zenoh import ZenohTransport

            if ros_session is None:
                raise KineverseError(
                    "rmw 'zenoh' needs ros_session: a Zenoh session on the ROS side's network "
                    "with timestamping, e.g. ros_zenoh_session(connect=['tcp/127.0.0.1:7447'])"
                )
            return ZenohTransport(ros_session, domain_id, node_name=node_name)
        raise KineverseError(f"unknown rmw {rmw!r}: choose 'dds' or 'zenoh'")

    # -- model changes --------------------------------------------------------------------
    def _rebuild(self) -> None:
        model = self.mirror.model
        found = frames(model, self.root) if not self.root or model.has(self.root) else {}
        naming = Naming(model, self.root, found, self.prefix)
        stamp = Time.from_seconds(time.time())
        static, moving, poses = [], [], []
        for path, frame in found.items():
            if frame.parent is None:
                continue
            ids = (naming.frame_id(frame.parent), naming.frame_id(path))
            T = frame.T_parent_frame
            if km.is_symbolic(T) and km.free_symbols(T):
                moving.append(ids)
                poses.append(T)
            else:
                static.append((ids, np.asarray(T, dtype=float)))
        function, symbols = None, tuple[km.Symbol, ...]()
        if poses:
            used: set[km.Symbol] = set()
            for T in poses:
                used |= km.free_symbols(T)
            symbols = tuple(sorted(used, key=lambda s: s.name))
            function = km.compile(poses, symbols, backend=self.backend)
        with self._lock:
            self._naming, self._moving = naming, (moving, function, symbols)
        self._tf_static.write(
            _tf_message([ids for ids, _ in static], np.array([T for _, T in static]), stamp)
        )
        try:
            urdf = robot_description(model, self.root, naming)
        except KineverseError as exc:
            self._warn_once(f"urdf {exc}", f"no /robot_description: {exc}")
        else:
            self._description.write(String(urdf))

    # -- configuration in -----------------------------------------------------------------
    def _on_stream(self, sample: Any) -> None:
        try:
            doc = json.loads(sample.payload.to_bytes())
            names, positions = doc["name"], doc["position"]
            if not (isinstance(names, list) and isinstance(positions, list)):
                raise TypeError("'name' and 'position' must be lists")
            pairs = [(str(n), float(v)) for n, v in zip(names, positions, strict=True)]
        except (ValueError, TypeError, KeyError) as exc:
            self._warn_once("malformed", f"ignoring a malformed joint state: {exc}")
            return
        with self._lock:
            naming = self._naming
            for name, value in pairs:
                symbol = naming.symbol(name) if naming is not None else _symbol_named(name)
                if symbol is not None:
                    self.values[symbol] = value

    def _on_ros_state(self, msg: JointState) -> None:
        with self._lock:
            naming = self._naming
        if naming is None or len(msg.position) != len(msg.name):
            return
        values = {}
        for name, value in zip(msg.name, msg.position, strict=True):
            symbol = naming.symbol(name)
            if symbol is None:
                self._warn_once(name, f"ROS joint state {name!r}: no such joint below the root")
                continue
            values[symbol] = float(value)
        with self._lock:
            self.values.update(values)
            self._from_ros |= set(values)
            self.received += 1
        if values:
            with self._stream_lock:  # a Zenoh publisher is used from one thread at a time
                if self._stream is not None and not self._stop.is_set():
                    self._stream.put(joint_state_message(values))

    # -- publishing -----------------------------------------------------------------------
    def publish(self) -> None:
        """Publish ``/tf`` and ``/joint_states`` now (the loop does this at ``rate``)."""
        if self._dirty:
            self._dirty = False
            self._rebuild()
        stamp = Time.from_seconds(time.time())
        with self._lock:
            (moving, function, symbols), naming = self._moving, self._naming
            q = np.array([self.values.get(s, 0.0) for s in symbols])
            dofs = (
                []
                if naming is None
                else [(n, s) for n, s in naming.symbols.items() if s not in self._from_ros]
            )
            positions = [self.values.get(s, 0.0) for _, s in dofs]
        if function is not None:
            self._tf.write(_tf_message(moving, np.asarray(function(q)).reshape(-1, 4, 4), stamp))
            self.published += 1
        if dofs:
            self._states_out.write(JointState(Header(stamp, ""), [n for n, _ in dofs], positions))

    def close(self) -> None:
        """Stop the bridge (idempotent); the Zenoh session stays open."""
        if not self._stop_loop():
            return
        self.transport.close()  # the ROS readers first: their callbacks write to the stream
        self._stream_in.undeclare()
        with self._stream_lock:
            self._stream.undeclare()
        self.mirror.close()

    def __enter__(self) -> Ros2Bridge:
        return self

    def __exit__(self, *_: Any) -> None:
        self.close()
