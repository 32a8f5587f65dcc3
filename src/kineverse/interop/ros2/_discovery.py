"""The ROS 2 graph over DDS: ``ros_discovery_info`` (rmw_dds_common), through which
``ros2 node list`` and ``ros2 topic info -v`` learn which node owns which endpoints.

Each ROS 2 context publishes one ``ParticipantEntitiesInfo`` (its participant's GID and,
per node, the GIDs of the node's readers and writers) on the DDS topic
``ros_discovery_info`` (no ``rt/`` prefix), reliable and transient local with depth 1,
and republishes it whenever its endpoints change. A GID is the 16-byte DDS GUID.
"""

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from cyclonedds.core import Policy, Qos
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, uint8
from cyclonedds.util import duration

if TYPE_CHECKING:  # at run time ``sequence[T]`` is Annotated[Sequence[T], …] for Cyclone
    from collections.abc import Sequence as sequence
else:
    from cyclonedds.idl.types import sequence

__all__ = ["DISCOVERY_TOPIC", "Gid", "NodeEntitiesInfo", "ParticipantEntitiesInfo", "gid_of"]

DISCOVERY_TOPIC = "ros_discovery_info"


@dataclass
class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    data: array[uint8, 16] = field(default_factory=lambda: [0] * 16)  # type: ignore[type-arg, assignment, valid-type]


@dataclass
class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    node_namespace: str = "/"
    node_name: str = ""
    reader_gid_seq: sequence[Gid] = field(default_factory=list)
    writer_gid_seq: sequence[Gid] = field(default_factory=list)


@dataclass
class ParticipantEntitiesInfo(
    IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"
):
    gid: Gid = field(default_factory=Gid)
    node_entities_info_seq: sequence[NodeEntitiesInfo] = field(default_factory=list)


def gid_of(entity: Any) -> Gid:
    """The GID (DDS GUID) of a Cyclone entity."""
    return Gid(list(entity.guid.bytes))  # type: ignore[arg-type]


def discovery_qos() -> Qos:
    return Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.TransientLocal,
        Policy.History.KeepLast(1),
    )
