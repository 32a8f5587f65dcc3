"""Recordings of a model's motion as MCAP files in the ROS 2 encoding: the URDF on
``/robot_description``, fixed relations on ``/tf_static``, moving ones on ``/tf`` and the
configuration on ``/joint_states`` — what Foxglove and ``ros2 bag play`` read."""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from ... import math as km
from ...errors import KineverseError
from ...kinematics import FramePoses
from ...model import Model, PathLike
from . import _messages as msg
from ._tree import FrameTree

__all__ = ["TOPICS", "McapRecorder", "write_recording"]

#: topic → message type of a recording.
TOPICS = {
    "/robot_description": msg.STRING,
    "/tf_static": msg.TF_MESSAGE,
    "/tf": msg.TF_MESSAGE,
    "/joint_states": msg.JOINT_STATE,
}

_FOREVER = "{sec: 2147483647, nsec: 4294967295}"


def _qos(durability: int) -> str:
    """rosbag2's offered_qos_profiles (reliable; 1 = transient local, 2 = volatile)."""
    return (
        f"- history: 1\n  depth: 1\n  reliability: 1\n  durability: {durability}\n"
        f"  deadline: {_FOREVER}\n  lifespan: {_FOREVER}\n  liveliness: 1\n"
        f"  liveliness_lease_duration: {_FOREVER}\n  avoid_ros_namespace_conventions: false\n"
    )


def _ns(stamp: float) -> int:
    return round(stamp * 1e9)


class McapRecorder:
    """Write a recording of the frames at or below ``root`` of a model to ``path``.

    Call :meth:`record_model` first and again whenever the model changes (it writes the
    URDF and the fixed transforms, both latched as ROS does), then :meth:`record` per
    sample with the configuration. Stamps are seconds (simulated time or wall clock).
    Use as a context manager or call :meth:`close`.

    Example::

        with McapRecorder("run.mcap") as rec:
            rec.record_model(model, stamp=0.0)
            for t, values in samples:
                rec.record(t, values)
    """

    def __init__(self, path: str | FilePath, *, root: PathLike = "", name: str = "kineverse"):
        from mcap.writer import Writer

        self.path = FilePath(path)
        self.root = root
        self.name = name
        try:
            self._file = open(self.path, "wb")
        except OSError as exc:
            raise KineverseError(f"cannot write the recording {path}: {exc}") from None
        self._writer = Writer(self._file)
        self._writer.start(profile="ros2", library="kineverse")
        self._channels: dict[str, int] = {}
        schemas: dict[str, int] = {}
        for topic, typename in TOPICS.items():
            if typename not in schemas:
                schemas[typename] = self._writer.register_schema(
                    typename, "ros2msg", msg.message_definition(typename).encode()
                )
            latched = topic in ("/robot_description", "/tf_static")
            self._channels[topic] = self._writer.register_channel(
                topic, "cdr", schemas[typename], {"offered_qos_profiles": _qos(1 if latched else 2)}
            )
        self._sequence = 0
        self.tree: FrameTree | None = None
        #: Number of samples written by :meth:`record`.
        self.samples = 0
        self._closed = False

    def _write(self, topic: str, message: Any, stamp_ns: int) -> None:
        data = msg.encode(message, TOPICS[topic])
        self._sequence += 1
        self._writer.add_message(self._channels[topic], stamp_ns, data, stamp_ns, self._sequence)

    def record_model(self, model: Model, *, stamp: float | None = None) -> FrameTree:
        """Write the model's frames as a URDF and its fixed transforms; later samples use
        this model's frames. Returns the TF tree."""
        stamp_ns = _ns(time.time() if stamp is None else stamp)
        self.tree = FrameTree(FramePoses(model, self.root))
        self._write("/robot_description", msg.string(self.tree.urdf(self.name)), stamp_ns)
        static = self.tree.static
        rows: Any = _rows(np.stack([T for _, _, T in static])) if static else []
        transforms = [(p, c, r) for (p, c, _), r in zip(self.tree.static, rows, strict=True)]
        self._write("/tf_static", msg.tf_message(stamp_ns, transforms), stamp_ns)
        return self.tree

    def record(self, stamp: float | None, values: Mapping[km.Symbol, float]) -> None:
        """Write one sample: the joint states (every DoF the poses depend on, and the other
        position symbols in ``values``) and the moving transforms at ``values``."""
        if self.tree is None:
            raise KineverseError("record_model() must come before record()")
        stamp_ns = _ns(time.time() if stamp is None else stamp)
        symbols = list(self.tree.poses.symbols)
        symbols += sorted(
            (s for s in values if s.order == 0 and s not in self.tree.poses.symbols),
            key=lambda s: s.name,
        )
        positions = [float(values.get(s, 0.0)) for s in symbols]
        self._write(
            "/joint_states",
            msg.joint_state(stamp_ns, [s.dof for s in symbols], positions),
            stamp_ns,
        )
        if self.tree.moving:
            rows = _rows(self.tree.relative_poses(values))
            transforms = [(p, c, r) for (p, c, _, _), r in zip(self.tree.moving, rows, strict=True)]
            self._write("/tf", msg.tf_message(stamp_ns, transforms), stamp_ns)
        self.samples += 1

    def close(self) -> None:
        """Finish the file (summary and index; idempotent)."""
        if not self._closed:
            self._closed = True
            self._writer.finish()
            self._file.close()

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, *_: Any) -> None:
        self.close()


def _rows(T: np.ndarray) -> np.ndarray:
    return km.poses_from_matrices(T)


def write_recording(
    path: str | FilePath,
    model: Model,
    samples: Iterable[tuple[float, Mapping[km.Symbol, float]]],
    *,
    root: PathLike = "",
) -> int:
    """Write a whole run at once: the model, then each ``(stamp [s], {symbol: value})``
    sample. The helper experiments call; returns the number of samples."""
    samples = iter(samples)
    first = next(samples, None)
    with McapRecorder(path, root=root) as recorder:
        recorder.record_model(model, stamp=first[0] if first is not None else 0.0)
        if first is not None:
            recorder.record(*first)
        for stamp, values in samples:
            recorder.record(stamp, values)
        return recorder.samples
