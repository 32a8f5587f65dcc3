"""ROS 2 topics over Cyclone DDS with the conventions of the ROS 2 DDS RMWs.

A ROS topic ``/name`` is the DDS topic ``rt/name``, its type the struct of
:mod:`._msgs` (DDS type name ``<pkg>::msg::dds_::<Type>_``, plain CDR), its QoS a profile
of :mod:`._qos`. The participant announces ``enclave=/;`` in its user data like a ROS 2
context does, and announces the node and its endpoints on ``ros_discovery_info``
(:mod:`._discovery`), so ``ros2 node list`` shows it.
"""

from __future__ import annotations

import threading
import warnings
from collections.abc import Callable
from typing import Any

from cyclonedds.core import DDSException, Listener, Policy, Qos
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from ...errors import KineverseError
from ._config import bridge_config
from ._discovery import (
    DISCOVERY_TOPIC,
    NodeEntitiesInfo,
    ParticipantEntitiesInfo,
    discovery_qos,
    gid_of,
)
from ._qos import Profile, qos

__all__ = ["DdsTransport", "dds_topic_name"]


_domains: dict[int, list[Any]] = {}  # domain id → [Domain or None, users]
_domains_lock = threading.Lock()


def _open_domain(domain_id: int, config: str) -> Any:
    """The process' Cyclone domain ``domain_id``, created with ``config`` by its first
    user; later users share it (its configuration is the first one's)."""
    with _domains_lock:
        entry = _domains.get(domain_id)
        if entry is None:
            try:
                entry = [Domain(domain_id, config), 0]
            except DDSException:  # created implicitly by a participant outside the bridge
                warnings.warn(
                    f"DDS domain {domain_id} already exists in this process: its configuration "
                    "is used (the bridge's, incl. the Fast DDS compatibility setting, is not)",
                    RuntimeWarning,
                    stacklevel=3,
                )
                entry = [None, 0]
            _domains[domain_id] = entry
        entry[1] += 1
        return entry[0]


def _close_domain(domain_id: int) -> None:
    with _domains_lock:
        entry = _domains[domain_id]
        entry[1] -= 1
        if entry[1] == 0:
            del _domains[domain_id]
            if entry[0] is not None:
                entry[0].__del__()


def dds_topic_name(topic: str) -> str:
    """``/joint_states`` → ``rt/joint_states`` (ROS 2's prefix for topics)."""
    if not topic.startswith("/"):
        raise KineverseError(f"ROS topic names here are absolute, got {topic!r}")
    return "rt" + topic


class DdsTransport:
    """One DDS participant in ``domain_id`` with ROS 2 writers and readers.

    ``config``: Cyclone XML or a file (default: ``CYCLONEDDS_URI``); the Fast DDS
    compatibility setting is always added (:func:`bridge_config`).
    """

    name = "dds"

    def __init__(
        self,
        domain_id: int = 0,
        *,
        config: str | None = None,
        node_name: str = "kineverse_bridge",
        namespace: str = "/",
    ) -> None:
        if not 0 <= int(domain_id) <= 232:
            raise KineverseError(f"ROS domain id must be 0…232, got {domain_id}")
        self.domain_id = int(domain_id)
        self._domain = _open_domain(self.domain_id, bridge_config(config))
        self.participant = DomainParticipant(
            self.domain_id, qos=Qos(Policy.Userdata(b"enclave=/;"))
        )
        self._topics: dict[str, Topic] = {}
        self._entities: list[Any] = []
        self._lock = threading.Lock()
        self._node = NodeEntitiesInfo(namespace, node_name)
        self._graph = DataWriter(
            self.participant,
            Topic(self.participant, DISCOVERY_TOPIC, ParticipantEntitiesInfo),
            qos=discovery_qos(),
        )
        self._announce()

    def _announce(self) -> None:
        """(Re)publish this node's endpoints on ``ros_discovery_info``."""
        self._graph.write(ParticipantEntitiesInfo(gid_of(self.participant), [self._node]))

    def _topic(self, topic: str, message: type) -> Topic:
        with self._lock:
            if topic not in self._topics:
                self._topics[topic] = Topic(self.participant, dds_topic_name(topic), message)
            return self._topics[topic]

    def writer(self, topic: str, message: type, profile: Profile) -> Any:
        """A DDS writer of ``message`` on ROS topic ``topic``; ``.write(msg)`` publishes."""
        w = DataWriter(self.participant, self._topic(topic, message), qos=qos(profile, message))
        self._entities.append(w)
        self._node.writer_gid_seq = [*self._node.writer_gid_seq, gid_of(w)]
        self._announce()
        return w

    def reader(
        self, topic: str, message: type, profile: Profile, callback: Callable[[Any], None]
    ) -> Any:
        """A DDS reader calling ``callback(msg)`` for every sample (on a DDS thread);
        samples of this participant's own writers are ignored."""

        def on_data(reader: DataReader) -> None:
            for sample in reader.take(N=64):
                if isinstance(sample, message):  # not an InvalidSample (writer gone)
                    callback(sample)

        r = DataReader(
            self.participant,
            self._topic(topic, message),
            qos=qos(profile, message, ignore_local=True),
            listener=Listener(on_data_available=on_data),
        )
        self._entities.append(r)
        self._node.reader_gid_seq = [*self._node.reader_gid_seq, gid_of(r)]
        self._announce()
        return r

    def close(self) -> None:
        """Delete the readers, writers, topics, the participant and the domain (Cyclone's
        Python entities live until deleted explicitly)."""
        entities = [self._graph, *self._entities, *self._topics.values(), self.participant]
        self._entities, self._topics = [], {}
        for entity in entities:
            entity.__del__()
        _close_domain(self.domain_id)
