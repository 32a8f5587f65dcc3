"""ROS 2 topics in rmw_zenoh's wire format (``--rmw zenoh``), after rmw_zenoh's design.

- Data key expression ``<domain>/<topic without the leading />/<DDS type name>/<type
  hash>``, e.g. ``0/tf/tf2_msgs::msg::dds_::TFMessage_/RIHS01_e369…``; payload: the CDR
  sample with its 4-byte encapsulation header, as on DDS.
- Attachment of every sample: zenoh-ext serialization of the sequence number (int64),
  the source timestamp (int64 ns) and the publisher's 16-byte GID (as a sequence: a
  length byte 16, then the bytes) — 33 bytes.
- Liveliness tokens for the ROS graph: ``@ros2_lv/<domain>/<zid>/<node id>/<entity
  id>/<NN|MP|MS>/<enclave>/<namespace>/<node>`` and, for publishers and subscriptions,
  ``/<topic>/<type>/<type hash>/<qos>``; every ``/`` inside a name becomes ``%``, an
  empty name is ``%``. The QoS part lists reliability, durability, history, depth,
  deadline, lifespan and liveliness, each left empty when it is ROS 2's default
  (``::,:,:,:,,`` for reliable, volatile, keep last 10).
- Transient local publishers are zenoh-ext advanced publishers with a cache of ``depth``
  samples and publisher detection, whose history late joiners query.

Checked against that published design at the format level only; **untested against a
real rmw_zenoh node** (no rmw_zenoh wheel exists for the test peer).
"""

from __future__ import annotations

import hashlib
import itertools
import struct
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from cyclonedds.idl import IdlStruct

from ...errors import KineverseError
from ._msgs import dds_type_name, ros_type_name
from ._qos import PROFILES, Profile
from ._type_hash import type_hash

__all__ = [
    "ZenohTransport",
    "attachment",
    "liveliness_token",
    "parse_attachment",
    "qos_keyexpr",
    "ros_zenoh_session",
    "topic_keyexpr",
]

_DEFAULT = (1, 2, 1, 10)  # ROS 2's default profile in rmw's enums (see _rmw_qos)


def _rmw_qos(profile: Profile) -> tuple[int, int, int, int]:
    """(reliability, durability, history, depth) in rmw's enum values: reliability 1
    reliable / 2 best effort; durability 1 transient local / 2 volatile; history 1 keep
    last."""
    reliable, latched, depth = PROFILES[profile]
    return (1 if reliable else 2, 1 if latched else 2, 1, depth)


def _mangle(name: str) -> str:
    return name.replace("/", "%") or "%"


def topic_keyexpr(domain_id: int, topic: str, message: type) -> str:
    """``<domain>/<topic>/<type>/<hash>`` of a ROS topic (``/tf`` → ``0/tf/...``)."""
    if not topic.startswith("/"):
        raise KineverseError(f"ROS topic names here are absolute, got {topic!r}")
    return (
        f"{int(domain_id)}/{topic[1:]}/{dds_type_name(ros_type_name(message))}/{type_hash(message)}"
    )


def qos_keyexpr(profile: Profile) -> str:
    """The QoS part of a liveliness token (empty fields are ROS 2's defaults)."""
    values = _rmw_qos(profile)
    rel, dur, hist, depth = (
        str(v) if v != d else "" for v, d in zip(values, _DEFAULT, strict=True)
    )
    return f"{rel}:{dur}:{hist},{depth}:,:,:,,"


def liveliness_token(
    domain_id: int,
    zid: str,
    node_id: int,
    entity_id: int,
    kind: str,
    node_name: str,
    *,
    namespace: str = "",
    enclave: str = "/",
    topic: str | None = None,
    message: type | None = None,
    profile: Profile = "default",
) -> str:
    """An rmw_zenoh liveliness token key: ``kind`` NN (node), MP (publisher), MS
    (subscription); publishers and subscriptions name their topic, type and QoS."""
    if kind not in ("NN", "MP", "MS"):
        raise KineverseError(f"entity kind must be NN, MP or MS, got {kind!r}")
    parts = [
        "@ros2_lv",
        str(int(domain_id)),
        zid,
        str(node_id),
        str(entity_id),
        kind,
        _mangle(enclave),
        _mangle(namespace),
        _mangle(node_name),
    ]
    if kind != "NN":
        if topic is None or message is None:
            raise KineverseError(f"a {kind} token needs the topic and the message type")
        parts += [
            _mangle(topic),
            dds_type_name(ros_type_name(message)),
            type_hash(message),
            qos_keyexpr(profile),
        ]
    return "/".join(parts)


def attachment(sequence_number: int, timestamp_ns: int, gid: bytes) -> bytes:
    """The attachment of one sample (33 bytes, little endian)."""
    if len(gid) != 16:
        raise KineverseError(f"a GID has 16 bytes, got {len(gid)}")
    return struct.pack("<qqB", sequence_number, timestamp_ns, 16) + bytes(gid)


def parse_attachment(data: bytes) -> tuple[int, int, bytes]:
    """(sequence number, source timestamp [ns], GID) of an attachment."""
    if len(data) != 33 or data[16] != 16:
        raise KineverseError(f"not an rmw_zenoh attachment ({len(data)} bytes)")
    seq, stamp = struct.unpack_from("<qq", data)
    return seq, stamp, bytes(data[17:])


def ros_zenoh_session(*, connect: Sequence[str] = (), listen: Sequence[str] = ()) -> Any:
    """A Zenoh peer session as rmw_zenoh's nodes open one: timestamping on (transient
    local publishers need it), multicast scouting off, the given endpoints (rmw_zenoh's
    router ``rmw_zenohd`` listens on ``tcp/127.0.0.1:7447``)."""
    from ...network import open_session

    return open_session(listen=listen, connect=connect, timestamping=True)


class _Writer:
    def __init__(self, publisher: Any, gid: bytes) -> None:
        self.publisher, self.gid, self.sequence = publisher, gid, 0
        self._lock = threading.Lock()

    def write(self, msg: Any) -> None:
        with self._lock:
            self.sequence += 1
            extra = attachment(self.sequence, time.time_ns(), self.gid)
            self.publisher.put(msg.serialize(), attachment=extra)


class ZenohTransport:
    """ROS 2 writers and readers in rmw_zenoh's format on a Zenoh ``session`` (the ROS
    side's: rmw_zenoh peers normally meet through a router, ``rmw_zenohd``)."""

    name = "zenoh"

    def __init__(self, session: Any, domain_id: int = 0, *, node_name: str = "kineverse_bridge"):
        import zenoh

        self._zenoh = zenoh
        self.session, self.domain_id, self.node_name = session, int(domain_id), node_name
        self.zid = str(session.info.zid())
        self._ids = itertools.count(1)
        self._gids: set[bytes] = set()  # of this transport's writers
        self._entities: list[Any] = [
            session.liveliness().declare_token(
                liveliness_token(self.domain_id, self.zid, 0, 0, "NN", node_name)
            )
        ]

    def _token(self, kind: str, topic: str, message: type, profile: Profile) -> str:
        key = liveliness_token(
            self.domain_id,
            self.zid,
            0,
            next(self._ids),
            kind,
            self.node_name,
            topic=topic,
            message=message,
            profile=profile,
        )
        self._entities.append(self.session.liveliness().declare_token(key))
        return key

    def writer(self, topic: str, message: type, profile: Profile) -> _Writer:
        key = topic_keyexpr(self.domain_id, topic, message)
        token = self._token("MP", topic, message, profile)
        if PROFILES[profile][1]:  # transient local
            from zenoh.ext import CacheConfig, declare_advanced_publisher

            try:
                publisher = declare_advanced_publisher(
                    self.session,
                    key,
                    cache=CacheConfig(max_samples=PROFILES[profile][2]),
                    publisher_detection=True,
                )
            except self._zenoh.ZError as exc:
                raise KineverseError(
                    f"{topic}: a transient local publisher needs a Zenoh session with "
                    "timestamping enabled (as rmw_zenoh's): open it with ros_zenoh_session()"
                ) from exc
        else:
            publisher = self.session.declare_publisher(key)
        self._entities.append(publisher)
        gid = hashlib.sha256(token.encode()).digest()[:16]
        self._gids.add(gid)
        return _Writer(publisher, gid)

    def reader(
        self,
        topic: str,
        message: type[IdlStruct],
        profile: Profile,
        callback: Callable[[Any], None],
    ) -> Any:
        """A subscriber decoding ``message`` samples; this transport's own are ignored."""
        key = topic_keyexpr(self.domain_id, topic, message)
        self._token("MS", topic, message, profile)

        def on_sample(sample: Any) -> None:
            try:
                if sample.attachment is not None:
                    if parse_attachment(sample.attachment.to_bytes())[2] in self._gids:
                        return
                callback(message.deserialize(sample.payload.to_bytes()))
            except Exception:  # a malformed sample must not stop the subscriber
                return

        subscriber = self.session.declare_subscriber(key, on_sample)
        self._entities.append(subscriber)
        return subscriber

    def close(self) -> None:
        """Undeclare every publisher, subscriber and liveliness token (session stays)."""
        entities, self._entities = self._entities, []
        for entity in reversed(entities):
            entity.undeclare()
