"""ROS 2 without a ROS install: a bridge from a model server's world to ROS 2 over Cyclone
DDS (ROS 2's DDS conventions) or in rmw_zenoh's format. Needs the ``ros2`` extra
(cyclonedds). See docs/ros2.md."""

from ..._extras import require as _require

_require("kineverse.interop.ros2", "ros2", "cyclonedds", "zenoh")

from ._bridge import Ros2Bridge as Ros2Bridge
from ._config import FASTDDS_VENDOR as FASTDDS_VENDOR
from ._config import bridge_config as bridge_config
from ._config import cyclone_config as cyclone_config
from ._config import fastdds_profile as fastdds_profile
from ._dds import DdsTransport as DdsTransport
from ._dds import dds_topic_name as dds_topic_name
from ._msgs import MESSAGES as MESSAGES
from ._msgs import Header as Header
from ._msgs import JointState as JointState
from ._msgs import Quaternion as Quaternion
from ._msgs import String as String
from ._msgs import TFMessage as TFMessage
from ._msgs import Time as Time
from ._msgs import Transform as Transform
from ._msgs import TransformStamped as TransformStamped
from ._msgs import Vector3 as Vector3
from ._msgs import dds_type_name as dds_type_name
from ._msgs import ros_type_name as ros_type_name
from ._names import Naming as Naming
from ._names import robot_description as robot_description
from ._qos import qos as qos
from ._rmw_zenoh import ZenohTransport as ZenohTransport
from ._rmw_zenoh import attachment as attachment
from ._rmw_zenoh import liveliness_token as liveliness_token
from ._rmw_zenoh import parse_attachment as parse_attachment
from ._rmw_zenoh import qos_keyexpr as qos_keyexpr
from ._rmw_zenoh import ros_zenoh_session as ros_zenoh_session
from ._rmw_zenoh import topic_keyexpr as topic_keyexpr
from ._type_hash import type_description as type_description
from ._type_hash import type_hash as type_hash

__all__ = [name for name in dir() if not name.startswith("_")]
