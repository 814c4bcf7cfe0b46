"""Cyclone DDS as ``rmw_cyclonedds_cpp`` uses it: topic names, QoS, one participant per process (extra ``ros2``).

A ROS 2 topic ``/odom`` is the DDS topic ``rt/odom``; its type is the DDS name of
:mod:`boundtrack.integrations.ros2.msgs`; its QoS is ROS 2's default profile (``rmw_qos_profile_default``):
reliable, volatile, keep last 10, and the XCDR1 data representation ROS 2 writes. A ROS 2 node on the same
domain id (``ROS_DOMAIN_ID``) with ``RMW_IMPLEMENTATION=rmw_cyclonedds_cpp`` matches these readers and writers
as it matches another ROS 2 node's.

The network set-up is Cyclone's own: the ``CYCLONEDDS_URI`` environment variable (an XML file or string), as
for any ROS 2 node on Cyclone. :func:`loopback_config` is the configuration that keeps every packet on
127.0.0.1 (the tests and the benchmark use it).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

from cyclonedds.core import DDSException, Entity, Listener, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.internal import InvalidSample
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from boundtrack.integrations.ros2 import msgs  # noqa: F401  (raises the one-line ImportError without cyclonedds)

#: ROS 2's default ``max_blocking_time`` of a reliable writer whose history is full, ms (rmw_cyclonedds_cpp).
MAX_BLOCKING_MS = 100
#: ROS 2's node-graph topic (``rmw_dds_common``): a DDS name outside ROS's topic names, so no ``rt/`` prefix.
DISCOVERY_TOPIC = "ros_discovery_info"
#: The participant's user data that marks it a ROS 2 context (its security enclave, ``/`` without security).
ENCLAVE_USER_DATA = b"enclave=/;"


def ros_qos(depth: int = 10) -> Qos:
    """ROS 2's default QoS profile: reliable, volatile, keep last ``depth``, XCDR1 data representation."""
    return Qos(Policy.Reliability.Reliable(duration(milliseconds=MAX_BLOCKING_MS)), Policy.Durability.Volatile,
               Policy.History.KeepLast(depth), Policy.DataRepresentation(use_cdrv0_representation=True))


def discovery_qos() -> Qos:
    """The QoS of ``ros_discovery_info`` in ``rmw_cyclonedds_cpp``: reliable, transient local, keep last 1 (a
    reader that joins later gets the latest message)."""
    return Qos(Policy.Reliability.Reliable(duration(milliseconds=MAX_BLOCKING_MS)), Policy.Durability.TransientLocal,
               Policy.History.KeepLast(1), Policy.DataRepresentation(use_cdrv0_representation=True))


def ros_distro(name: str) -> str:
    """``name``, or with ``auto`` the ``ROS_DISTRO`` of the environment (set by a ROS 2 set-up script), else
    ``jazzy``."""
    return (os.environ.get("ROS_DISTRO") or "jazzy").strip().lower() if name == "auto" else name


def dds_topic(ros_topic: str) -> str:
    """The DDS topic of a ROS 2 topic: ``/odom`` -> ``rt/odom`` (a relative name is taken from the root)."""
    name = ros_topic.strip()
    if not name or name == "/" or any(c.isspace() for c in name) or "//" in name or name.endswith("/"):
        raise ValueError(f"topic: not a ROS 2 topic name: {ros_topic!r}")
    return "rt/" + name.lstrip("/")


def domain_id_from_env(value: int | None = None) -> int:
    """The domain id: ``value``, else ``$ROS_DOMAIN_ID``, else 0 (ROS 2's rule); ValueError naming it."""
    if value is None:
        text = os.environ.get("ROS_DOMAIN_ID", "").strip()
        if not text:
            return 0
        try:
            value = int(text)
        except ValueError:
            raise ValueError(f"ROS_DOMAIN_ID: expected an integer 0..232, got {text!r}") from None
        where = "ROS_DOMAIN_ID"
    else:
        where = "--domain-id"
    if not 0 <= int(value) <= 232:  # UDP port arithmetic of the RTPS spec (ROS 2's documented range)
        raise ValueError(f"{where}: expected an integer 0..232, got {value}")
    return int(value)


def loopback_config(*, peers: int = 0) -> str:
    """A ``CYCLONEDDS_URI`` value that keeps Cyclone on the loopback interface: no multicast, discovery by
    unicast to 127.0.0.1 only. ``peers``: the highest participant index probed (0: Cyclone's default, 9)."""
    index = f"<MaxAutoParticipantIndex>{peers}</MaxAutoParticipantIndex>" if peers else ""
    return ("<CycloneDDS><Domain Id=\"any\"><General>"
            "<Interfaces><NetworkInterface address=\"127.0.0.1\"/></Interfaces>"
            "<AllowMulticast>false</AllowMulticast></General>"
            "<Discovery><ParticipantIndex>auto</ParticipantIndex>" + index +
            "<Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery></Domain></CycloneDDS>")


def take(reader: DataReader[Any], n: int = 16) -> list[Any]:
    """Up to ``n`` samples of ``reader`` that carry data, oldest first. A writer that goes away leaves an
    instance-state notice without data (``InvalidSample``); it is taken and dropped."""
    return [s for s in reader.take(N=n) if not isinstance(s, InvalidSample)]


class Bus:
    """One DDS participant on ``domain_id`` with ROS 2 named, typed, QoS'd writers and readers.

    :meth:`close` (or leaving a ``with`` block) deletes them while Python still runs: a listener that Cyclone's
    thread calls during interpreter shutdown crashes or hangs the process."""

    def __init__(self, domain_id: int) -> None:
        self.domain_id = int(domain_id)
        try:
            self.participant = DomainParticipant(self.domain_id, qos=Qos(Policy.Userdata(ENCLAVE_USER_DATA)))
        except DDSException as exc:  # a bad CYCLONEDDS_URI, or no usable network interface
            uri = os.environ.get("CYCLONEDDS_URI")
            where = f"CYCLONEDDS_URI ({' '.join(uri.split())[:80]!r})" if uri else "Cyclone DDS's default configuration"
            raise ValueError(f"DDS: no participant on domain {self.domain_id} with {where}: "
                             f"{' '.join(str(exc).split())}") from None
        self._topics: dict[str, Topic[Any]] = {}
        self._keep: list[object] = []
        self._graph: list[Entity] = []  # the node-graph writer and its topic (:meth:`announce`)

    def _topic(self, ros_topic: str, msg_type: type) -> Topic[Any]:
        name = dds_topic(ros_topic)
        topic = self._topics.get(name)
        if topic is None:
            topic = self._topics[name] = Topic(self.participant, name, msg_type, qos=ros_qos())
        elif topic.data_type is not msg_type:
            raise ValueError(f"topic {ros_topic}: used with two types, {topic.data_type.__name__} and "
                             f"{msg_type.__name__}")
        return topic

    def writer(self, ros_topic: str, msg_type: type) -> DataWriter[Any]:
        """A writer of ``msg_type`` on the ROS 2 topic ``ros_topic`` (ROS 2's default QoS)."""
        w: DataWriter[Any] = DataWriter(self.participant, self._topic(ros_topic, msg_type), qos=ros_qos())
        self._keep.append(w)
        return w

    def reader(self, ros_topic: str, msg_type: type,
               on_data: Callable[[DataReader[Any]], None] | None = None) -> DataReader[Any]:
        """A reader of ``msg_type`` on ``ros_topic``; ``on_data(reader)`` runs in Cyclone's delivery thread when
        samples arrive (keep it short: take, store, signal)."""
        listener = Listener(on_data_available=on_data) if on_data is not None else None
        r: DataReader[Any] = DataReader(self.participant, self._topic(ros_topic, msg_type), qos=ros_qos(),
                                        listener=listener)
        self._keep.append(r)
        self._keep.append(listener)
        return r

    def announce(self, node_name: str, distro: str, namespace: str = "/") -> None:
        """Say on ``ros_discovery_info``, as ``rmw_cyclonedds_cpp`` does, that this participant holds the ROS 2
        node ``namespace`` + ``node_name`` with the readers and writers made so far (``ros2 node list``,
        ``ros2 node info``). ``distro`` picks the message's layout (:func:`msgs.discovery_types`). Call it once
        every reader and writer exists."""
        gid_type, node_type, info_type = msgs.discovery_types(distro)
        size = len(gid_type().data)

        def gid(entity: Entity) -> Any:
            return gid_type(list(entity.guid.bytes.ljust(size, b"\0")))

        entities = [e for e in self._keep if isinstance(e, (DataReader, DataWriter))]
        info = info_type(gid(self.participant), [node_type(
            namespace, node_name, [gid(e) for e in entities if isinstance(e, DataReader)],
            [gid(e) for e in entities if isinstance(e, DataWriter)])])
        if not self._graph:
            topic = Topic(self.participant, DISCOVERY_TOPIC, info_type, qos=discovery_qos())
            self._graph = [topic, DataWriter(self.participant, topic, qos=discovery_qos())]
        writer = self._graph[1]
        assert isinstance(writer, DataWriter)
        writer.write(info)

    def close(self) -> None:
        """Delete the readers (so no listener runs after this returns), the writers, the topics and the
        participant. Idempotent."""
        # cyclonedds-python has no public delete: an entity's ``__del__`` is the library's own (idempotent)
        # dds_delete, which waits for a listener call in progress to return.
        for entity in [*reversed(self._keep), *reversed(self._graph), *self._topics.values(), self.participant]:
            if isinstance(entity, Entity):
                entity.__del__()
        self._keep.clear()
        self._graph.clear()
        self._topics.clear()

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
