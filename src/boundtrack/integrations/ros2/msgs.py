"""The ROS 2 message types boundtrack's node speaks, as Cyclone DDS IDL structs (extra ``ros2``).

Each struct is laid out field for field as the ROS 2 ``.msg`` definition (Jazzy; the same on Humble for every
type here) and carries the DDS type name ``rmw_cyclonedds_cpp`` gives it, ``<pkg>::msg::dds_::<Type>_``.
All are *final* structs without optional members, so Cyclone serialises them as plain CDR (XCDR1, the
representation ROS 2 uses), little-endian, behind the 4-byte encapsulation header ``00 01 00 00``.
A ``float64`` is a Python float, ``int32``/``uint32`` an int, a ``string`` a str, a fixed array a list.
(No ``from __future__ import annotations`` here: cyclonedds resolves the field annotations at run time;
mypy does not know its ``array``/``sequence`` annotations, hence the ignores.)
"""

import math
from dataclasses import dataclass, field
from functools import cache
from typing import Any

try:
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import array, bounded_str, float64, int32, sequence, uint8, uint32
except ImportError as exc:  # the optional extra: one line from the CLI, exit 3
    raise ImportError("the ROS 2 node needs the optional dependency cyclonedds: "
                      "pip install 'boundtrack[ros2]'") from exc

#: The ROS 2 type names of the messages used, by DDS type name (``nav_msgs::msg::dds_::Odometry_``).
ROS_TYPES: dict[str, str] = {}


def _dds(ros_type: str) -> str:
    """The DDS type name of a ROS 2 type ``pkg/msg/Type``: ``pkg::msg::dds_::Type_`` (rmw_cyclonedds_cpp)."""
    pkg, kind, name = ros_type.split("/")
    dds = f"{pkg}::{kind}::dds_::{name}_"
    ROS_TYPES[dds] = ros_type
    return dds


@dataclass
class Time(IdlStruct, typename=_dds("builtin_interfaces/msg/Time")):
    """``builtin_interfaces/msg/Time``: seconds and nanoseconds (``0 <= nanosec < 10^9``)."""

    sec: int32 = 0
    nanosec: uint32 = 0

    @classmethod
    def from_ns(cls, ns: int) -> "Time":
        """The time ``ns`` nanoseconds after the epoch (or after zero)."""
        sec, nanosec = divmod(int(ns), 1_000_000_000)
        return cls(sec, nanosec)

    def to_ns(self) -> int:
        """Nanoseconds."""
        return int(self.sec) * 1_000_000_000 + int(self.nanosec)


@dataclass
class Header(IdlStruct, typename=_dds("std_msgs/msg/Header")):
    """``std_msgs/msg/Header``: ``stamp`` and ``frame_id``."""

    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class String(IdlStruct, typename=_dds("std_msgs/msg/String")):
    """``std_msgs/msg/String``."""

    data: str = ""


@dataclass
class Vector3(IdlStruct, typename=_dds("geometry_msgs/msg/Vector3")):
    """``geometry_msgs/msg/Vector3``."""

    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Point(IdlStruct, typename=_dds("geometry_msgs/msg/Point")):
    """``geometry_msgs/msg/Point`` (m)."""

    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename=_dds("geometry_msgs/msg/Quaternion")):
    """``geometry_msgs/msg/Quaternion`` (ROS's default is the identity, ``w = 1``)."""

    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0

    @classmethod
    def from_yaw(cls, yaw: float) -> "Quaternion":
        """The rotation by ``yaw`` rad about z: ``(0, 0, sin(yaw/2), cos(yaw/2))``."""
        return cls(0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))

    def yaw(self) -> float:
        """The rotation about z, rad in (-pi, pi] (the z-y-x Euler yaw)."""
        return math.atan2(2.0 * (self.w * self.z + self.x * self.y), 1.0 - 2.0 * (self.y * self.y + self.z * self.z))


@dataclass
class Pose(IdlStruct, typename=_dds("geometry_msgs/msg/Pose")):
    """``geometry_msgs/msg/Pose``."""

    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseStamped(IdlStruct, typename=_dds("geometry_msgs/msg/PoseStamped")):
    """``geometry_msgs/msg/PoseStamped``."""

    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


@dataclass
class PoseWithCovariance(IdlStruct, typename=_dds("geometry_msgs/msg/PoseWithCovariance")):
    """``geometry_msgs/msg/PoseWithCovariance``: covariance row-major 6x6 (x, y, z, rot x, rot y, rot z)."""

    pose: Pose = field(default_factory=Pose)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)  # type: ignore[type-arg, valid-type, assignment]


@dataclass
class Twist(IdlStruct, typename=_dds("geometry_msgs/msg/Twist")):
    """``geometry_msgs/msg/Twist``: ``linear`` (m/s) and ``angular`` (rad/s) in the child frame."""

    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class TwistStamped(IdlStruct, typename=_dds("geometry_msgs/msg/TwistStamped")):
    """``geometry_msgs/msg/TwistStamped``."""

    header: Header = field(default_factory=Header)
    twist: Twist = field(default_factory=Twist)


@dataclass
class TwistWithCovariance(IdlStruct, typename=_dds("geometry_msgs/msg/TwistWithCovariance")):
    """``geometry_msgs/msg/TwistWithCovariance``."""

    twist: Twist = field(default_factory=Twist)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)  # type: ignore[type-arg, valid-type, assignment]


@dataclass
class Odometry(IdlStruct, typename=_dds("nav_msgs/msg/Odometry")):
    """``nav_msgs/msg/Odometry``: pose in ``header.frame_id``, twist in ``child_frame_id``."""

    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)
    twist: TwistWithCovariance = field(default_factory=TwistWithCovariance)


@dataclass
class Path(IdlStruct, typename=_dds("nav_msgs/msg/Path")):
    """``nav_msgs/msg/Path``: poses in order of travel (Nav2's ``/plan``)."""

    header: Header = field(default_factory=Header)
    poses: sequence[PoseStamped] = field(default_factory=list)  # type: ignore[type-arg, assignment]


def twist(v: float, w: float) -> Twist:
    """A planar command: forward ``v`` m/s (``linear.x``), yaw rate ``w`` rad/s (``angular.z``)."""
    return Twist(Vector3(float(v), 0.0, 0.0), Vector3(0.0, 0.0, float(w)))


def planar_pose(x: float, y: float, yaw: float) -> Pose:
    """The pose ``(x m, y m, z = 0)`` with heading ``yaw`` rad."""
    return Pose(Point(float(x), float(y), 0.0), Quaternion.from_yaw(float(yaw)))


#: Distributions whose ``rmw_dds_common/msg/Gid`` is 24 bytes (a DDS GUID and 8 zero bytes); 16 from Iron on.
GID24_DISTROS = frozenset({"foxy", "galactic", "humble"})


@cache
def discovery_types(distro: str) -> tuple[type[Any], type[Any], type[Any]]:
    """``(Gid, NodeEntitiesInfo, ParticipantEntitiesInfo)`` of ``rmw_dds_common/msg`` on ROS 2 ``distro``: the
    node-graph message ROS 2 nodes publish on ``ros_discovery_info`` (``ros2 node list`` reads it).
    ``Gid.data`` is an entity's DDS GUID (16 bytes), zero-padded to 24 bytes on Humble and before."""
    size = 24 if distro in GID24_DISTROS else 16

    @dataclass
    class Gid(IdlStruct, typename=_dds("rmw_dds_common/msg/Gid")):
        data: array[uint8, size] = field(default_factory=lambda: [0] * size)  # type: ignore[type-arg, valid-type, assignment]

    @dataclass
    class NodeEntitiesInfo(IdlStruct, typename=_dds("rmw_dds_common/msg/NodeEntitiesInfo")):
        node_namespace: bounded_str[256] = "/"  # type: ignore[type-arg, valid-type, assignment]
        node_name: bounded_str[256] = ""  # type: ignore[type-arg, valid-type, assignment]
        reader_gid_seq: sequence[Gid] = field(default_factory=list)  # type: ignore[type-arg, assignment]
        writer_gid_seq: sequence[Gid] = field(default_factory=list)  # type: ignore[type-arg, assignment]

    @dataclass
    class ParticipantEntitiesInfo(IdlStruct, typename=_dds("rmw_dds_common/msg/ParticipantEntitiesInfo")):
        gid: Gid = field(default_factory=Gid)
        node_entities_info_seq: sequence[NodeEntitiesInfo] = field(default_factory=list)  # type: ignore[type-arg, assignment]

    return Gid, NodeEntitiesInfo, ParticipantEntitiesInfo


#: Every message type a node or the simulated robot publishes or reads.
MESSAGES: tuple[type[IdlStruct], ...] = (Time, Header, String, Vector3, Point, Quaternion, Pose, PoseStamped,
                                         PoseWithCovariance, Twist, TwistStamped, TwistWithCovariance, Odometry,
                                         Path)
