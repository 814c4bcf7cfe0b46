"""ROS 2 bags out and in, through the pure-Python ``rosbags`` library (no ROS installation; extra ``bags``).

**Out** — :func:`export_run` turns a run folder (``timeseries.csv`` + ``summary.json`` of ``boundtrack run``,
or of ``boundtrack reach`` with its ``episode.npz`` and ``map.json``) into a rosbag2, MCAP storage by default,
sqlite3 on request. Topics, types and frames (docs/ros2.md):

==================  ====================================  ============================================
topic               type                                  content
==================  ====================================  ============================================
``/tf``             tf2_msgs/msg/TFMessage                ``odom -> base_link``, the true pose
``/odom``           nav_msgs/msg/Odometry                 true pose; twist = the applied V, W
``/cmd_vel``        geometry_msgs/msg/TwistStamped        V, W sent (``base_link``)
``/reference``      nav_msgs/msg/Path                     the whole reference, once, at the first sample
``/reference_pose`` geometry_msgs/msg/PoseStamped         the reference pose of each sample
``/estimate``       nav_msgs/msg/Odometry                 case study: the EKF pose and its covariance
``/scan``           sensor_msgs/msg/LaserScan             case study: the raw scan (``base_link``)
``/person``         geometry_msgs/msg/PointStamped        case study: the detected person, when detected
``/map_markers``    visualization_msgs/msg/MarkerArray    case study: the final SLAM walls and corners, once
==================  ====================================  ============================================

Every message of sample n carries ``header.stamp`` = the bag's log time = ``t(n)`` of the run's clock (the
``t`` column) to the nearest nanosecond (:func:`stamp_ns`). Poses are planar: ``z = 0`` and the orientation is
the yaw quaternion ``(0, 0, sin(theta/2), cos(theta/2))`` (``math.sin``/``math.cos``). Every float of the CSV
is carried bit for bit (LaserScan ranges are float32 by the message type: the float32 rounding of the
stored range; beams without a valid return are ``+inf``, REP 117).

**In** — :func:`read_reference_bag` turns a recorded topic into a :class:`~boundtrack.core.reference.Reference`:
``nav_msgs/msg/Odometry``, ``geometry_msgs/msg/PoseStamped`` or ``PoseWithCovarianceStamped`` (timed by their
``header.stamp``, resampled at T0 by :func:`~boundtrack.core.reference.from_samples`), or ``nav_msgs/msg/Path``
(untimed: timed by :func:`boundtrack.core.path.from_path` within the run's limits, or, without limits, walked
at a constant ``0.8 v_max``, :func:`boundtrack.core.path.time_path`).
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import os
import struct
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from boundtrack._version import __version__
from boundtrack.core.params import Limits
from boundtrack.core.path import time_path
from boundtrack.core.reference import Reference, from_samples
from boundtrack.io.atomic import check_output_parent, staged_dir
from boundtrack.io.tables import read_columns
from boundtrack.sim.loop import COLUMNS as RUN_COLUMNS

#: Storage plugins of rosbag2 that :func:`export_run` writes.
STORAGES: tuple[str, ...] = ("mcap", "sqlite3")
#: Single-file targets: a ``--to`` ending so is written as that one storage file, without metadata.yaml.
SUFFIXES: dict[str, str] = {".mcap": "mcap", ".db3": "sqlite3"}
#: Message definitions used when writing (ROS 2 Jazzy, the current LTS; embedded in the bag).
TYPESTORE = "ros2_jazzy"
WORLD_FRAME = "odom"
ROBOT_FRAME = "base_link"
#: Message types ``read_reference_bag`` accepts, timed ones first.
TIMED_TYPES: tuple[str, ...] = ("nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseStamped",
                                "geometry_msgs/msg/PoseWithCovarianceStamped")
PATH_TYPE = "nav_msgs/msg/Path"
REFERENCE_TYPES: tuple[str, ...] = (*TIMED_TYPES, PATH_TYPE)
#: An untimed nav_msgs/Path is walked at this fraction of v_max (:func:`boundtrack.core.path.time_path`).
PATH_SPEED_FRACTION = 0.8
#: Case-study columns the export needs (the full list is ``boundtrack.experiments.reach.TIMESERIES_COLUMNS``).
CASE_COLUMNS: tuple[str, ...] = ("t", "x", "y", "theta", "x_est", "y_est", "theta_est", "v", "w", "detected",
                                 "det_x", "det_y", "sd_x", "sd_y", "sd_theta")

_INSTALL = "ROS 2 bags need the optional dependency rosbags: pip install 'boundtrack[bags]'"


def _rosbags() -> Any:
    """The ``rosbags`` modules, imported on first use (a clear ImportError when the extra is missing)."""
    try:
        import rosbags.highlevel
        import rosbags.interfaces
        import rosbags.rosbag2
        import rosbags.typesys
    except ImportError as exc:
        raise ImportError(f"{_INSTALL} ({exc})") from None
    return rosbags


@functools.lru_cache(maxsize=1)
def _typestore() -> Any:
    rb = _rosbags()
    return rb.typesys.get_typestore(rb.typesys.Stores(TYPESTORE))


def require() -> None:
    """Raise ImportError (with the install command) if the ``bags`` extra is not installed."""
    _rosbags()


def stamp_ns(t: float) -> int:
    """``t`` (s, finite, >= 0) as integer nanoseconds, rounded to the nearest (exactly, ties to even)."""
    t = float(t)
    if not math.isfinite(t) or t < 0:
        raise ValueError(f"t: a bag time must be finite and >= 0 s, got {t}")
    return round(Fraction(t) * 1_000_000_000)


# --------------------------------------------------------------------------------------------------------------
# Bags out
# --------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ExportResult:
    """What :func:`export_run` wrote: the bag ``path``, its ``storage``, the run ``kind`` (``run`` or
    ``case-study``), the number of ``samples``, ``topics`` ``{name: (type, message count)}`` and ``notes``
    (topics left out and why)."""

    path: Path
    storage: str
    kind: str
    samples: int
    topics: dict[str, tuple[str, int]]
    notes: tuple[str, ...] = ()


def _is_bag_dir(path: Path) -> bool:
    return path.is_dir() and (path / "metadata.yaml").is_file()


def check_target(to: str | Path, storage: str | None = None, *, option: str = "--to") -> tuple[Path, str]:
    """Validate a bag target before any work; return it and its storage.

    A target ending in ``.mcap`` or ``.db3`` is written as that single storage file; any other name is a
    rosbag2 folder (``metadata.yaml`` + one storage file). An existing target is replaced only if it is a
    bag of that form; anything else there is refused. Requires the ``bags`` extra.
    """
    require()
    path = Path(to)
    if storage is not None and storage not in STORAGES:
        raise ValueError(f"--storage: expected one of {', '.join(STORAGES)}, got {storage!r}")
    single = SUFFIXES.get(path.suffix.lower())
    if single is not None and storage is not None and storage != single:
        raise ValueError(f"{option}: {path} names a {single} file, but --storage is {storage}")
    storage = storage or single or "mcap"
    if not path.name or path.name in (".", ".."):
        raise ValueError(f"{option}: expected a bag name, got {str(to)!r}")
    if path.exists():
        if single is not None and not path.is_file():
            raise ValueError(f"{option}: {path} exists and is not a {single} file; refusing to replace it")
        if single is None and not _is_bag_dir(path):
            raise ValueError(f"{option}: {path} exists and is not a rosbag2 folder (no metadata.yaml); "
                             "refusing to replace it")
    check_output_parent(option, path)  # a missing parent folder is an error, never created
    return path, storage


@dataclass(frozen=True, eq=False)
class _RunData:
    kind: str
    name: str
    sample_time: float
    cols: dict[str, np.ndarray]
    npz: dict[str, np.ndarray] | None
    features: list[dict[str, Any]] | None
    notes: tuple[str, ...]


def _floats(cells: list[str], name: str, where: Path) -> np.ndarray:
    try:
        return np.array([float(c) for c in cells], dtype=float)
    except ValueError:
        bad = next(i for i, c in enumerate(cells) if not _is_float(c))
        raise ValueError(f"RUN_DIR: {where}: row {bad + 2}, column {name}: not a number: {cells[bad]!r}") from None


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _read_run(run_dir: str | Path) -> _RunData:
    folder = Path(run_dir)
    if not folder.is_dir():
        raise ValueError(f"RUN_DIR: {folder}: no such folder")
    csv_path, summary_path = folder / "timeseries.csv", folder / "summary.json"
    for p in (csv_path, summary_path):
        if not p.is_file():
            raise ValueError(f"RUN_DIR: {folder}: no {p.name}; expected a folder written by boundtrack run or reach")
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"RUN_DIR: {summary_path}: not JSON ({exc})") from None
    raw = read_columns(csv_path, option="RUN_DIR")
    if "x_ref" in raw:
        kind, wanted = "run", RUN_COLUMNS
        t0 = (summary.get("spec") or {}).get("sample_time")
    elif "x_est" in raw:
        kind, wanted = "case-study", CASE_COLUMNS
        t0 = summary.get("sample_time")
    else:
        raise ValueError(f"RUN_DIR: {csv_path}: neither a run (x_ref) nor a case study (x_est) time series")
    missing = [c for c in wanted if c not in raw]
    if missing:
        raise ValueError(f"RUN_DIR: {csv_path}: missing column(s) {', '.join(missing)}")
    n = len(raw["t"])
    if n < 1:
        raise ValueError(f"RUN_DIR: {csv_path}: no rows")
    cols: dict[str, np.ndarray] = {}
    for c in wanted:
        if c == "status":
            cols[c] = np.array(raw[c], dtype=str)
        elif c == "detected":
            bad = [i for i, v in enumerate(raw[c]) if v not in ("true", "false")]
            if bad:
                raise ValueError(f"RUN_DIR: {csv_path}: row {bad[0] + 2}, column detected: expected true/false")
            cols[c] = np.array([v == "true" for v in raw[c]])
        else:
            cols[c] = _floats(raw[c], c, csv_path)
    t = cols["t"]
    if not np.all(np.isfinite(t)) or t[0] < 0 or np.any(np.diff(t) <= 0):
        raise ValueError(f"RUN_DIR: {csv_path}: column t must be finite, >= 0 and strictly increasing")
    if not (isinstance(t0, (int, float)) and t0 > 0):
        t0 = float(t[1] - t[0]) if n > 1 else 0.0
    npz = features = None
    notes: list[str] = []
    if kind == "case-study":
        npz_path, map_path = folder / "episode.npz", folder / "map.json"
        if npz_path.is_file():
            try:
                with np.load(npz_path) as z:
                    npz = {k: z[k] for k in ("t", "ranges", "valid", "angles", "range_min", "range_max", "pose_cov")}
            except (OSError, ValueError, KeyError) as exc:
                raise ValueError(f"RUN_DIR: {npz_path}: unreadable ({str(exc).splitlines()[0]})") from None
            if npz["ranges"].shape[0] != n or not np.array_equal(npz["t"], t):
                raise ValueError(f"RUN_DIR: {npz_path}: its samples do not match {csv_path.name}")
        else:
            notes.append("no episode.npz: /scan left out, /estimate covariance from sd_x, sd_y, sd_theta only")
        if map_path.is_file():
            try:
                features = json.loads(map_path.read_text(encoding="utf-8"))["features"]
            except (UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as exc:
                raise ValueError(f"RUN_DIR: {map_path}: not a map ({exc})") from None
        else:
            notes.append("no map.json: /map_markers left out")
    return _RunData(kind, str(summary.get("name") or folder.name), float(t0), cols, npz, features, tuple(notes))


class _Builder:
    """Message constructors of the typestore, for planar poses."""

    def __init__(self) -> None:
        self.ts = _typestore()
        names = ("builtin_interfaces/msg/Time", "builtin_interfaces/msg/Duration", "std_msgs/msg/Header",
                 "std_msgs/msg/ColorRGBA", "geometry_msgs/msg/Point", "geometry_msgs/msg/Quaternion",
                 "geometry_msgs/msg/Pose", "geometry_msgs/msg/Vector3", "geometry_msgs/msg/Twist",
                 "geometry_msgs/msg/PoseWithCovariance", "geometry_msgs/msg/TwistWithCovariance",
                 "geometry_msgs/msg/Transform", "geometry_msgs/msg/TransformStamped",
                 "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/TwistStamped", "geometry_msgs/msg/PointStamped",
                 "nav_msgs/msg/Odometry", "nav_msgs/msg/Path", "tf2_msgs/msg/TFMessage", "sensor_msgs/msg/LaserScan",
                 "sensor_msgs/msg/CompressedImage", "visualization_msgs/msg/Marker",
                 "visualization_msgs/msg/MarkerArray", "visualization_msgs/msg/MeshFile")
        #: Constructors by short name (``T["Odometry"]``).
        self.T = {n.rsplit("/", 1)[1]: self.ts.types[n] for n in names}
        self.zero36 = np.zeros(36)

    def header(self, frame: str, ns: int) -> Any:
        T = self.T
        return T["Header"](stamp=T["Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=frame)

    def quat(self, theta: float) -> Any:
        return self.T["Quaternion"](x=0.0, y=0.0, z=math.sin(0.5 * theta), w=math.cos(0.5 * theta))

    def pose(self, x: float, y: float, theta: float) -> Any:
        return self.T["Pose"](position=self.T["Point"](x=x, y=y, z=0.0), orientation=self.quat(theta))

    def twist(self, v: float, w: float) -> Any:
        V = self.T["Vector3"]
        return self.T["Twist"](linear=V(x=v, y=0.0, z=0.0), angular=V(x=0.0, y=0.0, z=w))

    def cmd_vel(self, ns: int, v: float, w: float) -> Any:
        return self.T["TwistStamped"](header=self.header(ROBOT_FRAME, ns), twist=self.twist(v, w))

    def odometry(self, ns: int, x: float, y: float, theta: float, v: float, w: float,
                 cov: np.ndarray | None = None) -> Any:
        T = self.T
        return T["Odometry"](
            header=self.header(WORLD_FRAME, ns), child_frame_id=ROBOT_FRAME,
            pose=T["PoseWithCovariance"](pose=self.pose(x, y, theta),
                                         covariance=self.zero36 if cov is None else cov),
            twist=T["TwistWithCovariance"](twist=self.twist(v, w), covariance=self.zero36))

    def tf(self, ns: int, x: float, y: float, theta: float) -> Any:
        T = self.T
        tr = T["Transform"](translation=T["Vector3"](x=x, y=y, z=0.0), rotation=self.quat(theta))
        return T["TFMessage"](transforms=[T["TransformStamped"](header=self.header(WORLD_FRAME, ns),
                                                                child_frame_id=ROBOT_FRAME, transform=tr)])

    def pose_stamped(self, ns: int, x: float, y: float, theta: float) -> Any:
        return self.T["PoseStamped"](header=self.header(WORLD_FRAME, ns), pose=self.pose(x, y, theta))

    def marker(self, ns: int, space: str, ident: int, kind: int, *, points: Sequence[tuple[float, float]] = (),
               at: tuple[float, float] = (0.0, 0.0), scale: tuple[float, float, float],
               color: tuple[float, float, float]) -> Any:
        T = self.T
        return T["Marker"](
            header=self.header(WORLD_FRAME, ns), ns=space, id=ident, type=kind, action=0,
            pose=self.pose(at[0], at[1], 0.0), scale=T["Vector3"](x=scale[0], y=scale[1], z=scale[2]),
            color=T["ColorRGBA"](r=color[0], g=color[1], b=color[2], a=1.0),
            lifetime=T["Duration"](sec=0, nanosec=0), frame_locked=False,
            points=[T["Point"](x=px, y=py, z=0.0) for px, py in points], colors=[], texture_resource="",
            texture=T["CompressedImage"](header=self.header("", 0), format="", data=np.zeros(0, np.uint8)),
            uv_coordinates=[], text="", mesh_resource="",
            mesh_file=T["MeshFile"](filename="", data=np.zeros(0, np.uint8)), mesh_use_embedded_materials=False)


def _latched_qos() -> list[Any]:
    """Offered QoS of topics written once (``/reference``, ``/map_markers``): transient local, depth 1, so
    ``ros2 bag play`` republishes them to late subscribers (rviz)."""
    i = _rosbags().interfaces
    zero = i.QosTime(sec=0, nsec=0)
    return [i.Qos(history=i.QosHistory.KEEP_LAST, depth=1, reliability=i.QosReliability.RELIABLE,
                  durability=i.QosDurability.TRANSIENT_LOCAL, deadline=zero, lifespan=zero,
                  liveliness=i.QosLiveliness.SYSTEM_DEFAULT, liveliness_lease_duration=zero,
                  avoid_ros_namespace_conventions=False)]


def _messages(run: _RunData, b: _Builder, wrap_iter: Callable[[Iterable[int]], Iterable[int]]
              ) -> Iterator[tuple[str, int, Any]]:
    """``(topic, log time ns, message)`` in time order."""
    c = {k: v.tolist() for k, v in run.cols.items()}
    n = len(c["t"])
    stamps = [stamp_ns(t) for t in c["t"]]
    if run.kind == "run":
        yield "/reference", stamps[0], b.T["Path"](
            header=b.header(WORLD_FRAME, stamps[0]),
            poses=[b.pose_stamped(stamps[k], c["x_ref"][k], c["y_ref"][k], c["theta_ref"][k]) for k in range(n)])
        for k in wrap_iter(range(n)):
            ns, x, y, th = stamps[k], c["x"][k], c["y"][k], c["theta"][k]
            yield "/tf", ns, b.tf(ns, x, y, th)
            yield "/odom", ns, b.odometry(ns, x, y, th, c["v_applied"][k], c["w_applied"][k])
            yield "/cmd_vel", ns, b.cmd_vel(ns, c["v"][k], c["w"][k])
            yield "/reference_pose", ns, b.pose_stamped(ns, c["x_ref"][k], c["y_ref"][k], c["theta_ref"][k])
        return
    z = run.npz
    if z is not None:
        cov6 = np.zeros((n, 6, 6))
        idx = np.array([0, 1, 5])  # x, y, yaw in ROS's (x, y, z, roll, pitch, yaw)
        cov6[:, idx[:, None], idx[None, :]] = z["pose_cov"]
        covs = cov6.reshape(n, 36)
        ranges = np.where(z["valid"], z["ranges"], np.inf).astype(np.float32)
        ang = z["angles"]
        a_min, a_max = float(ang[0]), float(ang[-1])
        a_inc = (a_max - a_min) / (ang.size - 1)
        r_min, r_max = float(z["range_min"]), float(z["range_max"])
        no_intensity = np.zeros(0, np.float32)
    else:
        covs = np.zeros((n, 36))
        for i, col in ((0, "sd_x"), (7, "sd_y"), (35, "sd_theta")):
            covs[:, i] = run.cols[col] ** 2
    for k in wrap_iter(range(n)):
        ns, x, y, th, v, w = stamps[k], c["x"][k], c["y"][k], c["theta"][k], c["v"][k], c["w"][k]
        yield "/tf", ns, b.tf(ns, x, y, th)
        yield "/odom", ns, b.odometry(ns, x, y, th, v, w)
        yield "/cmd_vel", ns, b.cmd_vel(ns, v, w)
        yield "/estimate", ns, b.odometry(ns, c["x_est"][k], c["y_est"][k], c["theta_est"][k], v, w, covs[k])
        if z is not None:
            yield "/scan", ns, b.T["LaserScan"](
                header=b.header(ROBOT_FRAME, ns), angle_min=a_min, angle_max=a_max, angle_increment=a_inc,
                time_increment=0.0, scan_time=run.sample_time, range_min=r_min, range_max=r_max,
                ranges=ranges[k], intensities=no_intensity)
        if c["detected"][k]:
            yield "/person", ns, b.T["PointStamped"](header=b.header(WORLD_FRAME, ns),
                                                     point=b.T["Point"](x=c["det_x"][k], y=c["det_y"][k], z=0.0))
    if run.features is not None:
        ns = stamps[-1]
        markers = []
        for f in run.features:
            if f["kind"] == "line":
                if f.get("ends") is None:
                    continue
                (x0, y0), (x1, y1) = f["ends"]
                markers.append(b.marker(ns, "walls", int(f["id"]), 4, points=[(x0, y0), (x1, y1)],
                                        scale=(0.05, 0.0, 0.0), color=(1.0, 0.55, 0.0)))
            else:
                markers.append(b.marker(ns, "corners", int(f["id"]), 2, at=(f["x"], f["y"]),
                                        scale=(0.15, 0.15, 0.15), color=(0.8, 0.2, 0.0)))
        yield "/map_markers", ns, b.T["MarkerArray"](markers=markers)


_TOPIC_TYPES: dict[str, str] = {
    "/reference": "nav_msgs/msg/Path", "/tf": "tf2_msgs/msg/TFMessage", "/odom": "nav_msgs/msg/Odometry",
    "/cmd_vel": "geometry_msgs/msg/TwistStamped", "/reference_pose": "geometry_msgs/msg/PoseStamped",
    "/estimate": "nav_msgs/msg/Odometry", "/scan": "sensor_msgs/msg/LaserScan",
    "/person": "geometry_msgs/msg/PointStamped", "/map_markers": "visualization_msgs/msg/MarkerArray",
}
_LATCHED = ("/reference", "/map_markers")


def _topics(run: _RunData) -> tuple[str, ...]:
    if run.kind == "run":
        return ("/reference", "/tf", "/odom", "/cmd_vel", "/reference_pose")
    out = ["/tf", "/odom", "/cmd_vel", "/estimate"]
    if run.npz is not None:
        out.append("/scan")
    out.append("/person")
    if run.features is not None:
        out.append("/map_markers")
    return tuple(out)


def export_run(run_dir: str | Path, to: str | Path, *, storage: str | None = None,
               wrap_iter: Callable[[Iterable[int]], Iterable[int]] | None = None) -> ExportResult:
    """Write the run folder ``run_dir`` as a ROS 2 bag at ``to`` (see the module docstring for the topics).

    ``storage``: ``mcap`` (default) or ``sqlite3``; a ``to`` ending in ``.mcap`` / ``.db3`` is written as that
    single file. The bag is built beside the target under a temporary name and renamed into place at the end:
    on an error or Ctrl-C nothing is left and a previous bag at ``to`` stays intact. ``wrap_iter`` wraps the
    loop over samples (a progress bar). Raises ``ValueError`` naming ``RUN_DIR`` or ``--to`` on bad input.
    """
    path, storage = check_target(to, storage)
    run = _read_run(run_dir)
    rb = _rosbags()
    b = _Builder()
    plugin = rb.rosbag2.StoragePlugin.MCAP if storage == "mcap" else rb.rosbag2.StoragePlugin.SQLITE3
    wrap = wrap_iter or (lambda it: it)
    counts: dict[str, int] = {}

    def write(inner: Path) -> None:
        with rb.rosbag2.Writer(inner, version=9, storage_plugin=plugin) as writer:
            writer.set_custom_data("boundtrack.version", __version__)
            writer.set_custom_data("boundtrack.run", run.name)
            writer.set_custom_data("boundtrack.kind", run.kind)
            conns = {t: writer.add_connection(t, _TOPIC_TYPES[t], typestore=b.ts,
                                              offered_qos_profiles=_latched_qos() if t in _LATCHED else ())
                     for t in _topics(run)}
            counts.update(dict.fromkeys(conns, 0))
            serialize = b.ts.serialize_cdr
            for topic, ns, msg in _messages(run, b, wrap):
                writer.write(conns[topic], ns, serialize(msg, _TOPIC_TYPES[topic]))
                counts[topic] += 1

    if path.suffix.lower() in SUFFIXES:
        # One storage file: built in a temporary folder beside the target, then renamed onto it (atomic).
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix=f".{path.name}.", suffix=".partial", dir=path.parent) as tmp:
            inner = Path(tmp) / path.stem
            write(inner)
            os.replace(inner / f"{path.stem}{path.suffix.lower()}", path)
    else:
        with staged_dir(path) as staged:  # the folder replaces the target whole, or nothing is left
            inner = staged / path.name
            write(inner)
            for p in list(inner.iterdir()):
                p.rename(staged / p.name)
            inner.rmdir()
    return ExportResult(path, storage, run.kind, len(run.cols["t"]),
                        {t: (_TOPIC_TYPES[t], counts[t]) for t in counts}, run.notes)


# --------------------------------------------------------------------------------------------------------------
# Bags in
# --------------------------------------------------------------------------------------------------------------


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


# What rosbags and its storage back-ends raise on a file that is not a bag, or a damaged one.
def _read_errors() -> tuple[type[BaseException], ...]:
    rb = _rosbags()
    import sqlite3

    return (rb.highlevel.AnyReaderError, rb.rosbag2.ReaderError, rb.typesys.TypesysError, OSError,
            sqlite3.Error, struct.error, EOFError, ValueError, KeyError, IndexError, AssertionError)


@contextlib.contextmanager
def _open_bag(path: str | Path, option: str) -> Iterator[Any]:
    p = Path(path)
    if not p.exists():
        raise ValueError(f"{option}: {p}: no such file or folder")
    if p.is_dir() and not (p / "metadata.yaml").is_file():
        raise ValueError(f"{option}: {p}: not a ROS 2 bag (a rosbag2 folder holds a metadata.yaml)")
    if p.is_file() and p.suffix.lower() not in (".mcap", ".db3"):
        raise ValueError(f"{option}: {p}: not a ROS 2 bag (expected a .mcap or .db3 file, or a rosbag2 folder)")
    rb = _rosbags()
    errors = _read_errors()
    try:
        reader = rb.highlevel.AnyReader([p], default_typestore=_typestore())
        reader.open()
    except errors:  # the decoder's own words name its internals, not the problem: say what the file is not
        what = "its metadata.yaml is not rosbag2 metadata" if p.is_dir() else \
            f"not a readable {p.suffix.lower()} storage file"
        raise ValueError(f"{option}: {p}: not a ROS 2 bag, or a damaged or truncated one ({what})") from None
    try:
        yield reader
    finally:
        with contextlib.suppress(*errors):
            reader.close()


def _topic_list(reader: Any) -> str:
    items = sorted(reader.topics.items())
    return ", ".join(f"{t} ({i.msgtype})" for t, i in items) or "none"


def _resolve_topic(reader: Any, p: Path, topic: str | None, option: str) -> tuple[str, str, int]:
    topics = reader.topics
    if topic is None:
        fit = [t for t, i in sorted(topics.items()) if i.msgtype in REFERENCE_TYPES]
        if len(fit) != 1:
            raise ValueError(f"--topic: required, {p} has {len(fit) or 'no'} topics of a reference type "
                             f"({', '.join(REFERENCE_TYPES)}); topics: {_topic_list(reader)}")
        topic = fit[0]
    if topic not in topics:
        raise ValueError(f"{option}: {p} has no topic {topic}; topics: {_topic_list(reader)}")
    info = topics[topic]
    if info.msgtype not in REFERENCE_TYPES:
        raise ValueError(f"{option}: {p}: topic {topic} is {info.msgtype}; expected one of "
                         f"{', '.join(REFERENCE_TYPES)}")
    return topic, info.msgtype, int(info.msgcount)


def reference_bag_section(path: str | Path, topic: str | None = None, *, option: str = "--reference-bag"
                          ) -> tuple[dict[str, str], str]:
    """The scenario ``[reference]`` section (``kind = "bag"``) for ``topic`` of the bag at ``path``, checked
    (topic present, of a reference type, not empty), and a one-line description of how it is timed.

    ``topic=None`` picks the bag's only topic of a reference type (an error lists them if there are several).
    """
    p = Path(path)
    with _open_bag(p, option) as reader:
        topic, msgtype, count = _resolve_topic(reader, p, topic, option)
    if count == 0:
        raise ValueError(f"{option}: {p}: topic {topic} has no messages")
    if msgtype == PATH_TYPE:
        how = (f"{PATH_TYPE} has no time: {'its last message' if count > 1 else 'the path'} timed by from_path "
               "within the run's limits")
    else:
        how = f"{msgtype} timed by header.stamp, resampled at T0"
    return {"kind": "bag", "path": str(p), "topic": topic}, f"reference: {topic} of {p} ({how})"


def _yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def read_reference_bag(path: str | Path, topic: str | None, sample_time: float, *, v_max: float | None = None,
                       speed: float | None = None, limits: Limits | None = None,
                       option: str = "--reference-bag") -> Reference:
    """Read a reference from ``topic`` of a ROS 2 bag (a rosbag2 folder, or one ``.mcap`` / ``.db3`` file).

    Timed types (:data:`TIMED_TYPES`): position and yaw of each message at its ``header.stamp`` (the log time
    if every stamp is zero), time re-based to 0, resampled at ``sample_time`` s by linear interpolation
    (:func:`~boundtrack.core.reference.from_samples`). ``nav_msgs/msg/Path`` (untimed; the last message if
    there are several): with ``limits``, timed by :func:`boundtrack.core.path.from_path` (the fastest
    reference within every limit: what a run does); else walked at ``speed`` m/s, default
    ``PATH_SPEED_FRACTION * v_max`` (:func:`boundtrack.core.path.time_path`).

    Raises ``ValueError`` with one line naming ``option``, the bag and the problem: missing, not a bag,
    damaged or truncated, missing topic (the topics present are listed), wrong message type, too few
    messages, times not increasing.
    """
    p = Path(path)
    errors = _read_errors()
    with _open_bag(p, option) as reader:
        topic, msgtype, count = _resolve_topic(reader, p, topic, option)
        conns = [c for c in reader.connections if c.topic == topic]
        stamps: list[int] = []
        logs: list[int] = []
        pts: list[tuple[float, float, float]] = []
        try:
            for conn, log_ns, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                if msgtype == PATH_TYPE:
                    pts = [(ps.pose.position.x, ps.pose.position.y, 0.0) for ps in msg.poses]
                    stamps.append(log_ns)
                    continue
                pose = msg.pose if msgtype == "geometry_msgs/msg/PoseStamped" else msg.pose.pose
                stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
                logs.append(log_ns)
                pts.append((pose.position.x, pose.position.y, _yaw(pose.orientation)))
        except errors:  # the decoder's words name its internals: say where it stopped
            raise ValueError(f"{option}: {p}: damaged or truncated bag (message {len(stamps) + 1} of topic {topic} "
                             "cannot be read)") from None
    where = f"{option}: {p}: topic {topic}"
    if not stamps:
        raise ValueError(f"{where} has no messages")
    data = np.array(pts, dtype=float).reshape(-1, 3)
    if not np.all(np.isfinite(data)):
        k = int(np.flatnonzero(~np.all(np.isfinite(data), axis=1))[0])
        raise ValueError(f"{where}: NaN or inf in {'pose' if msgtype != PATH_TYPE else 'path point'} {k}")
    try:
        if msgtype == PATH_TYPE and limits is not None:
            from boundtrack.core.path import from_path

            return from_path(data[:, :2], sample_time, limits)  # from_path drops repeated points
        if msgtype == PATH_TYPE:
            if speed is None:
                if v_max is None:
                    raise ValueError("an untimed nav_msgs/Path needs limits, v_max or a speed")
                speed = PATH_SPEED_FRACTION * v_max
            return time_path(data[:, :2], sample_time, speed)
        if len(stamps) < 2:
            raise ValueError(f"needs at least 2 messages, has {len(stamps)}")
        ns = np.array(stamps if any(stamps) else logs, dtype=np.int64)
        bad = np.flatnonzero(np.diff(ns) <= 0)
        if bad.size:
            k = int(bad[0]) + 1
            raise ValueError(f"header.stamp must increase: message {k} at {ns[k]} ns after {ns[k - 1]} ns")
        t = (ns - ns[0]) / 1e9
        return from_samples(t, data[:, :2], sample_time, theta=data[:, 2])
    except ValueError as exc:
        raise ValueError(f"{where}: {_first_line(exc)}") from None
