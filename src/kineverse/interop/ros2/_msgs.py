"""The ROS 2 messages the bridge speaks, as Cyclone DDS IDL structs.

Each struct carries the DDS type name of ROS 2's RMW convention
(``<pkg>::msg::dds_::<Type>_``) and serializes to plain CDR (XCDR1, little endian), the
encoding of every ROS 2 RMW. The same definitions give the ROS 2 type descriptions and
type hashes (:mod:`._type_hash`), so the wire types and their hashes cannot drift apart.
(Annotations are evaluated, not postponed: Cyclone resolves them at run time.)

Recordings (:mod:`kineverse.interop.mcap`) take the same types from rosbags' stock ROS 2
definitions instead, so that they need no DDS stack; the tests check that every struct
here has the type hash of that definition and of ROS 2's own generated one.
"""

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, uint32

if TYPE_CHECKING:  # at run time ``sequence[T]`` is Annotated[Sequence[T], …] for Cyclone
    from collections.abc import Sequence as sequence
else:
    from cyclonedds.idl.types import sequence

__all__ = [
    "MESSAGES",
    "Header",
    "JointState",
    "Quaternion",
    "String",
    "TFMessage",
    "Time",
    "Transform",
    "TransformStamped",
    "Vector3",
    "dds_type_name",
    "ros_type_name",
]


def dds_type_name(ros_type: str) -> str:
    """``sensor_msgs/msg/JointState`` → ``sensor_msgs::msg::dds_::JointState_``."""
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def ros_type_name(cls: type) -> str:
    """The ROS 2 type name (``pkg/msg/Type``) of one of the message structs."""
    return str(cls.__dict__["ROS_TYPE"])


@dataclass
class Time(IdlStruct, typename=dds_type_name("builtin_interfaces/msg/Time")):
    sec: int32 = 0
    nanosec: uint32 = 0

    @classmethod
    def from_seconds(cls, t: float) -> "Time":
        sec = int(t // 1)
        return cls(sec, min(round((t - sec) * 1e9), 999_999_999))

    def to_seconds(self) -> float:
        return self.sec + self.nanosec * 1e-9


@dataclass
class Header(IdlStruct, typename=dds_type_name("std_msgs/msg/Header")):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class String(IdlStruct, typename=dds_type_name("std_msgs/msg/String")):
    data: str = ""


@dataclass
class Vector3(IdlStruct, typename=dds_type_name("geometry_msgs/msg/Vector3")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename=dds_type_name("geometry_msgs/msg/Quaternion")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Transform(IdlStruct, typename=dds_type_name("geometry_msgs/msg/Transform")):
    translation: Vector3 = field(default_factory=Vector3)
    rotation: Quaternion = field(default_factory=Quaternion)


@dataclass
class TransformStamped(IdlStruct, typename=dds_type_name("geometry_msgs/msg/TransformStamped")):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    transform: Transform = field(default_factory=Transform)


@dataclass
class TFMessage(IdlStruct, typename=dds_type_name("tf2_msgs/msg/TFMessage")):
    transforms: sequence[TransformStamped] = field(default_factory=list)


@dataclass
class JointState(IdlStruct, typename=dds_type_name("sensor_msgs/msg/JointState")):
    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)


#: ROS 2 type name → message struct.
MESSAGES: dict[str, type] = {}
for _cls in (
    Time,
    Header,
    String,
    Vector3,
    Quaternion,
    Transform,
    TransformStamped,
    TFMessage,
    JointState,
):
    _ros = _cls.__idl_typename__[:-1].replace("::dds_::", "/").replace("::", "/")
    type.__setattr__(_cls, "ROS_TYPE", _ros)
    MESSAGES[_ros] = _cls
