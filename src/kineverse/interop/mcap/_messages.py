"""The ROS 2 messages of a recording (tf2_msgs/TFMessage, sensor_msgs/JointState,
std_msgs/String) through rosbags' type store: message definitions and CDR encoding.

Kept here, apart from :mod:`kineverse.interop.ros2` (which speaks DDS): a recording needs
only the definitions and the CDR bytes, not a DDS stack.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

__all__ = [
    "JOINT_STATE",
    "STRING",
    "TF_MESSAGE",
    "decode",
    "encode",
    "joint_state",
    "message_definition",
    "stamp_of",
    "string",
    "tf_message",
    "transforms_of",
]

TF_MESSAGE = "tf2_msgs/msg/TFMessage"
JOINT_STATE = "sensor_msgs/msg/JointState"
STRING = "std_msgs/msg/String"


@functools.cache
def typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def message_definition(typename: str) -> str:
    """The ``ros2msg`` schema text of ``typename`` with its dependencies, as rosbag2
    stores it in MCAP files."""
    text, _ = typestore().generate_msgdef(typename, ros_version=2)
    return text


def encode(message: Any, typename: str) -> bytes:
    """CDR bytes (little endian, with the encapsulation header) of a message."""
    return bytes(typestore().serialize_cdr(message, typename))


def decode(data: bytes, typename: str) -> Any:
    return typestore().deserialize_cdr(data, typename)


def _time(stamp_ns: int) -> Any:
    return typestore().types["builtin_interfaces/msg/Time"](
        sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000)
    )


def _header(stamp_ns: int, frame_id: str) -> Any:
    return typestore().types["std_msgs/msg/Header"](stamp=_time(stamp_ns), frame_id=frame_id)


def tf_message(stamp_ns: int, transforms: Iterable[tuple[str, str, np.ndarray]]) -> Any:
    """A TFMessage of (parent frame, child frame, row ``x y z qx qy qz qw``)."""
    types = typestore().types
    Vector3, Quaternion = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Quaternion"]
    Transform = types["geometry_msgs/msg/Transform"]
    Stamped = types["geometry_msgs/msg/TransformStamped"]
    items = []
    for parent, child, p in transforms:
        x, y, z, qx, qy, qz, qw = (float(v) for v in p)
        items.append(
            Stamped(
                header=_header(stamp_ns, parent),
                child_frame_id=child,
                transform=Transform(
                    translation=Vector3(x=x, y=y, z=z),
                    rotation=Quaternion(x=qx, y=qy, z=qz, w=qw),
                ),
            )
        )
    return types[TF_MESSAGE](transforms=items)


def joint_state(stamp_ns: int, names: Sequence[str], positions: Sequence[float]) -> Any:
    empty = np.zeros(0, dtype=np.float64)
    return typestore().types[JOINT_STATE](
        header=_header(stamp_ns, ""),
        name=list(names),
        position=np.asarray(positions, dtype=np.float64),
        velocity=empty,
        effort=empty,
    )


def string(text: str) -> Any:
    return typestore().types[STRING](data=text)


def stamp_of(header: Any) -> int:
    """Nanoseconds of a message header's stamp."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def transforms_of(message: Any) -> list[tuple[str, str, np.ndarray]]:
    """(parent, child, ``x y z qx qy qz qw``) of a decoded TFMessage."""
    out = []
    for t in message.transforms:
        tr, q = t.transform.translation, t.transform.rotation
        row = np.array([tr.x, tr.y, tr.z, q.x, q.y, q.z, q.w])
        out.append((t.header.frame_id, t.child_frame_id, row))
    return out
