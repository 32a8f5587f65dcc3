"""DDS configuration: Cyclone DDS for the bridge, a Fast DDS profile for ROS 2 peers.

``//Compatibility/IgnoreTypeInformation`` with vendor id ``1.15`` (eProsima) makes Cyclone
match Fast DDS 3.x endpoints by type name (as ROS 2 does) instead of rejecting the XTypes
type objects those announce for ROS 2 types (Cyclone logs "ddsi_xt_type_add_typeobj with
invalid type object" and never matches the writer or reader otherwise). Every
configuration the bridge uses carries it.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from xml.sax.saxutils import quoteattr

__all__ = ["FASTDDS_VENDOR", "bridge_config", "cyclone_config", "fastdds_profile"]

#: RTPS vendor id of eProsima Fast DDS.
FASTDDS_VENDOR = "1.15"

_COMPAT = (
    "<CycloneDDS><Domain><Compatibility><IgnoreTypeInformation>"
    f"{FASTDDS_VENDOR}</IgnoreTypeInformation></Compatibility></Domain></CycloneDDS>"
)


def cyclone_config(
    *,
    interface: str = "127.0.0.1",
    peers: Sequence[str] = ("127.0.0.1",),
    multicast: bool = False,
    max_participant_index: int = 32,
) -> str:
    """A Cyclone DDS XML configuration bound to ``interface``, discovering ``peers`` by
    unicast (multicast off by default): the counterpart of ROS 2's
    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` for the defaults. Participants take the
    well-known ports of a participant index, so unicast peers find each other."""
    peer_xml = "".join(f"<Peer address={quoteattr(p)}/>" for p in peers)
    return (
        '<CycloneDDS><Domain id="any"><General><Interfaces>'
        f"<NetworkInterface address={quoteattr(interface)}/></Interfaces>"
        f"<AllowMulticast>{'true' if multicast else 'false'}</AllowMulticast></General>"
        "<Compatibility><IgnoreTypeInformation>"
        f"{FASTDDS_VENDOR}</IgnoreTypeInformation></Compatibility>"
        "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
        f"<MaxAutoParticipantIndex>{int(max_participant_index)}</MaxAutoParticipantIndex>"
        f"<Peers>{peer_xml}</Peers></Discovery></Domain></CycloneDDS>"
    )


def bridge_config(config: str | None = None) -> str:
    """The Cyclone configuration the bridge opens its domain with: ``config`` (XML text or
    a ``file://`` URI; default: the ``CYCLONEDDS_URI`` environment variable, if set) plus
    the Fast DDS compatibility setting."""
    base = config if config is not None else os.environ.get("CYCLONEDDS_URI", "")
    if base and not base.lstrip().startswith("<") and "://" not in base:
        base = "file://" + os.path.abspath(base)
    return f"{base},{_COMPAT}" if base else _COMPAT


def fastdds_profile(*, interface: str = "127.0.0.1", peers: Sequence[str] = ("127.0.0.1",)) -> str:
    """A Fast DDS XML profile (``FASTDDS_DEFAULT_PROFILES_FILE``) for a ROS 2 peer: UDPv4 on
    ``interface`` only (no shared memory, no other interface) and ``peers`` as initial
    peers."""
    peer_xml = "".join(f"<locator><udpv4><address>{p}</address></udpv4></locator>" for p in peers)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<dds xmlns="http://www.eprosima.com"><profiles>'
        "<transport_descriptors><transport_descriptor><transport_id>kineverse_udp</transport_id>"
        f"<type>UDPv4</type><interfaceWhiteList><address>{interface}</address>"
        "</interfaceWhiteList></transport_descriptor></transport_descriptors>"
        '<participant profile_name="kineverse_peer" is_default_profile="true"><rtps>'
        "<userTransports><transport_id>kineverse_udp</transport_id></userTransports>"
        "<useBuiltinTransports>false</useBuiltinTransports>"
        f"<builtin><initialPeersList>{peer_xml}</initialPeersList></builtin>"
        "</rtps></participant></profiles></dds>\n"
    )
