"""The QoS profiles of the ROS 2 tools, as Cyclone DDS QoS.

- ``default``: reliable, volatile, keep last 10 (``rclpy``'s depth 10 publishers and
  subscriptions, joint_state_publisher).
- ``tf``: reliable, volatile, keep last 100 (tf2_ros' TransformBroadcaster and listener).
- ``latched``: reliable, transient local, keep last 1 (tf2_ros' StaticTransformBroadcaster,
  robot_state_publisher's ``/robot_description``): late joiners get the last message.
- ``states_in``: best effort, volatile, keep last 10, for subscribing to ``/joint_states``:
  a best-effort reader matches reliable and best-effort publishers alike (robot drivers
  use either).

Every writer and reader also announces ``typehash=RIHS01_…;`` in its user data, as the
ROS 2 RMWs do, so ``ros2 topic info -v`` shows the type hash.
"""

from __future__ import annotations

from typing import Literal

from cyclonedds.core import Policy, Qos
from cyclonedds.util import duration

from ...errors import KineverseError
from ._type_hash import type_hash

__all__ = ["PROFILES", "Profile", "qos"]

Profile = Literal["default", "tf", "latched", "states_in"]

_BLOCKING = duration(milliseconds=100)


#: profile → (reliable, transient local, keep-last depth)
PROFILES: dict[str, tuple[bool, bool, int]] = {
    "default": (True, False, 10),
    "tf": (True, False, 100),
    "latched": (True, True, 1),
    "states_in": (False, False, 10),
}


def qos(profile: Profile, message: type | None = None, *, ignore_local: bool = False) -> Qos:
    """The Cyclone QoS of a ROS 2 ``profile`` (see the module docstring); with
    ``message``, the user data carries its type hash."""
    if profile not in PROFILES:
        raise KineverseError(f"unknown QoS profile {profile!r}; profiles: {', '.join(PROFILES)}")
    reliable, latched, depth = PROFILES[profile]
    policies = [
        Policy.Reliability.Reliable(_BLOCKING) if reliable else Policy.Reliability.BestEffort,
        Policy.Durability.TransientLocal if latched else Policy.Durability.Volatile,
        Policy.History.KeepLast(depth),
    ]
    if message is not None:
        policies.append(Policy.Userdata(f"typehash={type_hash(message)};".encode()))
    if ignore_local:
        policies.append(Policy.IgnoreLocal.Participant)
    return Qos(*policies)
