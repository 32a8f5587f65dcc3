"""Reading a recording back: its URDFs, its TF tree over time and its joint states."""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from pathlib import Path as FilePath

import numpy as np

from ...errors import KineverseError
from . import _messages as msg

__all__ = ["Recording", "read_recording"]


@dataclass
class Recording:
    """What an MCAP recording holds, stamps in nanoseconds.

    ``descriptions``: (stamp, URDF text) per ``/robot_description`` message;
    ``static``: (stamp, {child: (parent, row)}) per ``/tf_static`` message;
    ``tf_times`` / ``tf``: the ``/tf`` messages as {child: (parent, row)}; rows are
    ``x y z qx qy qz qw``; ``joint_times`` / ``joint_states``: {name: position}.
    """

    path: FilePath
    descriptions: list[tuple[int, str]] = field(default_factory=list)
    static: list[tuple[int, dict[str, tuple[str, np.ndarray]]]] = field(default_factory=list)
    tf_times: list[int] = field(default_factory=list)
    tf: list[dict[str, tuple[str, np.ndarray]]] = field(default_factory=list)
    joint_times: list[int] = field(default_factory=list)
    joint_states: list[dict[str, float]] = field(default_factory=list)

    @property
    def times(self) -> list[int]:
        """The sample stamps: of ``/tf``, or of ``/joint_states`` if nothing moves."""
        return self.tf_times or self.joint_times

    def description_at(self, stamp: int) -> int:
        """Index of the URDF in force at ``stamp`` (-1 before the first)."""
        return bisect.bisect_right([t for t, _ in self.descriptions], stamp) - 1

    def transforms_at(self, stamp: int) -> dict[str, tuple[str, np.ndarray]]:
        """{child: (parent, T_parent_child 4×4)}: the latest static transforms and the
        latest moving ones at ``stamp``, as a TF buffer holds them."""
        from ...network import matrices_from_poses

        out: dict[str, tuple[str, np.ndarray]] = {}
        k = bisect.bisect_right([t for t, _ in self.static], stamp) - 1
        if k >= 0:
            out.update(self.static[k][1])
        i = bisect.bisect_right(self.tf_times, stamp) - 1
        if i >= 0:  # each /tf message holds every moving relation of its model
            out.update(self.tf[i])
        names = list(out)
        if not names:
            return {}
        T = matrices_from_poses(np.stack([out[n][1] for n in names]))
        return {n: (out[n][0], T[j]) for j, n in enumerate(names)}

    def world_poses(self, stamp: int) -> dict[str, np.ndarray]:
        """{frame: T_root_frame} at ``stamp``, composed along the TF tree."""
        relations = self.transforms_at(stamp)
        poses: dict[str, np.ndarray] = {}

        def pose(name: str, depth: int = 0) -> np.ndarray:
            found = poses.get(name)
            if found is not None:
                return found
            if name not in relations or depth > 10_000:
                poses[name] = np.eye(4)  # the root (or a cycle's end)
                return poses[name]
            parent, T = relations[name]
            poses[name] = result = pose(parent, depth + 1) @ T
            return result

        for name in relations:
            pose(name)
        return poses


def read_recording(path: str | FilePath) -> Recording:
    """Read an MCAP recording written by :class:`McapRecorder` (or by ROS 2 tools with
    these topics).

    Raises:
        KineverseError: the file is missing or not an MCAP file.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    path = FilePath(path)
    recording = Recording(path)
    try:
        with open(path, "rb") as f:
            for schema, channel, message in make_reader(f).iter_messages(
                topics=["/robot_description", "/tf_static", "/tf", "/joint_states"]
            ):
                if schema is None or schema.encoding != "ros2msg":
                    continue
                decoded = msg.decode(message.data, schema.name)
                _add(recording, channel.topic, message.log_time, decoded)
    except (OSError, McapError, ValueError) as exc:
        raise KineverseError(f"cannot read the recording {path}: {exc}") from None
    return recording


def _add(recording: Recording, topic: str, stamp: int, decoded: object) -> None:
    if topic == "/robot_description":
        recording.descriptions.append((stamp, decoded.data))  # type: ignore[attr-defined]
    elif topic in ("/tf", "/tf_static"):
        found = {c: (p, row) for p, c, row in msg.transforms_of(decoded)}
        if topic == "/tf":
            recording.tf_times.append(stamp)
            recording.tf.append(found)
        else:
            recording.static.append((stamp, found))
    else:
        names, positions = decoded.name, decoded.position  # type: ignore[attr-defined]
        recording.joint_times.append(stamp)
        recording.joint_states.append(dict(zip(names, map(float, positions), strict=False)))
