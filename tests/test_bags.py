"""ROS 2 bags out and in, through the real CLI and two independent readers.

Every bag written from a real run is decoded by ``rosbags`` and by the independent ``mcap`` + ``mcap_ros2``
reader (for sqlite3 storage: Python's ``sqlite3`` + ``mcap_ros2``'s CDR decoder on the bag's own message
definitions), and every field of every message is compared with the run's CSV, parsed with ``float()``,
for exact equality. Stamps are checked against an exact decimal rounding of ``t`` to the nanosecond.
"""

from __future__ import annotations

import csv
import dataclasses
import decimal
import json
import math
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

pytest.importorskip("rosbags")
pytest.importorskip("mcap_ros2")

from mcap.reader import make_reader  # noqa: E402
from mcap.records import Schema  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from boundtrack.casestudy import builtin, run_episode  # noqa: E402
from boundtrack.cli.main import main  # noqa: E402
from boundtrack.experiments.reach import make_config, write_episode_data  # noqa: E402
from boundtrack.experiments.run import execute  # noqa: E402
from boundtrack.io.bags import read_reference_bag, stamp_ns  # noqa: E402
from boundtrack.sim.loop import COLUMNS  # noqa: E402
from boundtrack.spec import load_spec  # noqa: E402
from conftest import default_signals  # noqa: E402

SCENARIO = "paper-4.1-line-circle"
REACH = ("--world", "room", "--seed", "1", "--time-limit", "10")


# -- independent helpers --------------------------------------------------------------------------------------

def exact_ns(t: float) -> int:
    """Nearest integer nanosecond of the float ``t``, by exact decimal arithmetic (ties to even)."""
    with decimal.localcontext() as ctx:
        ctx.prec = 200
        return int((decimal.Decimal(t) * 1_000_000_000).to_integral_value(rounding=decimal.ROUND_HALF_EVEN))


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def f(row: dict[str, str], key: str) -> float:
    return float(row[key])


def by_topic(items) -> dict[str, list[tuple[int, object]]]:
    out: dict[str, list[tuple[int, object]]] = {}
    for topic, log_ns, msg in items:
        out.setdefault(topic, []).append((log_ns, msg))
    return out


def read_with_rosbags(path: Path) -> dict[str, list[tuple[int, object]]]:
    with AnyReader([path]) as reader:
        return by_topic((c.topic, ns, reader.deserialize(raw, c.msgtype)) for c, ns, raw in reader.messages())


def read_with_mcap(path: Path) -> dict[str, list[tuple[int, object]]]:
    """The mcap library's reader and mcap_ros2's decoder on the MCAP file (inside a rosbag2 folder or alone)."""
    file = path if path.is_file() else next(path.glob("*.mcap"))
    with file.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        return by_topic((ch.topic, m.log_time, d) for _, ch, m, d in reader.iter_decoded_messages())


def read_with_sqlite(path: Path) -> dict[str, list[tuple[int, object]]]:
    """Python's sqlite3 on the rosbag2 .db3 and mcap_ros2's CDR decoder fed the bag's own message definitions."""
    file = path if path.is_file() else next(path.glob("*.db3"))
    con = sqlite3.connect(f"file:{file}?mode=ro", uri=True)
    try:
        defs = {name: text for name, text in con.execute(
            "SELECT topic_type, encoded_message_definition FROM message_definitions")}
        topics = {i: (name, typ) for i, name, typ in con.execute("SELECT id, name, type FROM topics")}
        factory = DecoderFactory()
        decoders = {i: factory.decoder_for("cdr", Schema(id=i, name=typ, encoding="ros2msg",
                                                           data=defs[typ].encode()))
                    for i, (_, typ) in topics.items()}
        rows = con.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id").fetchall()
    finally:
        con.close()
    return by_topic((topics[i][0], ns, decoders[i](bytes(data))) for i, ns, data in rows)


def assert_stamp(msg, log_ns: int, t: float, frame: str) -> None:
    ns = exact_ns(t)
    assert log_ns == ns
    assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == ns
    assert 0 <= msg.header.stamp.nanosec < 1_000_000_000
    assert msg.header.frame_id == frame


def assert_pose(pose, x: float, y: float, th: float) -> None:
    """Planar pose, exact: position (x, y, 0), yaw quaternion (0, 0, sin(th/2), cos(th/2))."""
    p, q = pose.position, pose.orientation
    assert (p.x, p.y, p.z) == (x, y, 0.0)
    assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, math.sin(th / 2), math.cos(th / 2))
    # ... which is the heading itself, to rounding:
    assert abs(math.remainder(2 * math.atan2(q.z, q.w) - th, 2 * math.pi)) <= 1e-15 * max(1.0, abs(th))


def assert_twist(tw, v: float, w: float) -> None:
    assert (tw.linear.x, tw.linear.y, tw.linear.z) == (v, 0.0, 0.0)
    assert (tw.angular.x, tw.angular.y, tw.angular.z) == (0.0, 0.0, w)


READERS = {"rosbags": read_with_rosbags, "mcap": read_with_mcap}


# -- fixtures: real runs through the CLI ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    d = tmp_path_factory.mktemp("sim")
    assert main(["run", SCENARIO, "--out", str(d), "--no-figures", "--bag", str(d / "run.mcap")]) == 0
    run_dir = d / SCENARIO
    assert main(["export", str(run_dir), "--to", str(d / "run_bag")]) == 0
    assert main(["export", str(run_dir), "--to", str(d / "run_sqlite"), "--storage", "sqlite3"]) == 0
    return d, run_dir, read_csv(run_dir / "timeseries.csv")


@pytest.fixture(scope="module")
def reach(tmp_path_factory):
    d = tmp_path_factory.mktemp("reach")
    assert main(["reach", *REACH, "--name", "ep", "--out", str(d), "--bag", str(d / "ep.mcap")]) == 0
    assert main(["export", str(d / "ep"), "--to", str(d / "ep_sqlite.db3")]) == 0
    return d, d / "ep", read_csv(d / "ep" / "timeseries.csv")


# -- bags out -------------------------------------------------------------------------------------------------

def test_the_csv_holds_every_float_of_the_run_bit_for_bit(sim):
    """The premise of 'bag == CSV': the CSV writer round-trips floats exactly (the run is deterministic)."""
    _, _, rows = sim
    run, _ = execute(load_spec(SCENARIO))
    assert len(rows) == len(run)
    for c in COLUMNS:
        if c in ("status", "solve_time_us"):  # text; wall-clock time
            continue
        assert [f(r, c) for r in rows] == run[c].tolist(), c
    assert [r["status"] for r in rows] == run["status"].tolist()


def check_sim_bag(topics: dict[str, list[tuple[int, object]]], rows: list[dict[str, str]]) -> None:
    n = len(rows)
    assert {k: len(v) for k, v in topics.items()} == {"/reference": 1, "/tf": n, "/odom": n, "/cmd_vel": n,
                                                      "/reference_pose": n}
    (log0, path), = topics["/reference"]
    assert_stamp(path, log0, f(rows[0], "t"), "odom")
    assert len(path.poses) == n
    for k, r in enumerate(rows):
        t = f(r, "t")
        ps = path.poses[k]
        assert_stamp(ps, exact_ns(t), t, "odom")
        assert_pose(ps.pose, f(r, "x_ref"), f(r, "y_ref"), f(r, "theta_ref"))
        log_ns, m = topics["/odom"][k]
        assert_stamp(m, log_ns, t, "odom")
        assert m.child_frame_id == "base_link"
        assert_pose(m.pose.pose, f(r, "x"), f(r, "y"), f(r, "theta"))
        assert_twist(m.twist.twist, f(r, "v_applied"), f(r, "w_applied"))
        log_ns, m = topics["/cmd_vel"][k]
        assert_stamp(m, log_ns, t, "base_link")
        assert_twist(m.twist, f(r, "v"), f(r, "w"))
        log_ns, m = topics["/reference_pose"][k]
        assert_stamp(m, log_ns, t, "odom")
        assert_pose(m.pose, f(r, "x_ref"), f(r, "y_ref"), f(r, "theta_ref"))
        log_ns, m = topics["/tf"][k]
        (tf,) = m.transforms
        assert_stamp(tf, log_ns, t, "odom")
        assert tf.child_frame_id == "base_link"
        tr, q = tf.transform.translation, tf.transform.rotation
        assert (tr.x, tr.y, tr.z) == (f(r, "x"), f(r, "y"), 0.0)
        assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, math.sin(f(r, "theta") / 2), math.cos(f(r, "theta") / 2))


@pytest.mark.parametrize("reader", READERS)
@pytest.mark.parametrize("name", ["run.mcap", "run_bag"])
def test_run_bag_equals_the_csv_in_both_readers(sim, reader, name):
    d, _, rows = sim
    check_sim_bag(READERS[reader](d / name), rows)


@pytest.mark.parametrize("reader", [read_with_rosbags, read_with_sqlite])
def test_sqlite3_bag_equals_the_csv(sim, reader):
    d, _, rows = sim
    assert (d / "run_sqlite" / "run_sqlite.db3").is_file() and (d / "run_sqlite" / "metadata.yaml").is_file()
    check_sim_bag(reader(d / "run_sqlite"), rows)


def check_reach_bag(topics, rows, run_dir: Path) -> None:
    n = len(rows)
    with np.load(run_dir / "episode.npz") as z:
        ranges, valid, angles, pose_cov, t_npz = z["ranges"], z["valid"], z["angles"], z["pose_cov"], z["t"]
        r_min, r_max = float(z["range_min"]), float(z["range_max"])
    assert t_npz.tolist() == [f(r, "t") for r in rows]
    detected = [k for k, r in enumerate(rows) if r["detected"] == "true"]
    assert 0 < len(detected) < n
    assert {k: len(v) for k, v in topics.items()} == {"/tf": n, "/odom": n, "/cmd_vel": n, "/estimate": n,
                                                      "/scan": n, "/person": len(detected), "/map_markers": 1}
    for k, r in enumerate(rows):
        t = f(r, "t")
        log_ns, m = topics["/odom"][k]
        assert_stamp(m, log_ns, t, "odom")
        assert_pose(m.pose.pose, f(r, "x"), f(r, "y"), f(r, "theta"))
        assert_twist(m.twist.twist, f(r, "v"), f(r, "w"))
        log_ns, m = topics["/cmd_vel"][k]
        assert_stamp(m, log_ns, t, "base_link")
        assert_twist(m.twist, f(r, "v"), f(r, "w"))
        log_ns, m = topics["/tf"][k]
        assert_stamp(m.transforms[0], log_ns, t, "odom")
        log_ns, m = topics["/estimate"][k]
        assert_stamp(m, log_ns, t, "odom")
        assert_pose(m.pose.pose, f(r, "x_est"), f(r, "y_est"), f(r, "theta_est"))
        P = pose_cov[k]
        want = [0.0] * 36  # ROS order (x, y, z, roll, pitch, yaw), row-major
        for i, a in enumerate((0, 1, 5)):
            for j, b in enumerate((0, 1, 5)):
                want[6 * a + b] = float(P[i, j])
        assert list(m.pose.covariance) == want
        assert [math.sqrt(P[i, i]) for i in range(3)] == [f(r, "sd_x"), f(r, "sd_y"), f(r, "sd_theta")]
        log_ns, m = topics["/scan"][k]
        assert_stamp(m, log_ns, t, "base_link")
        # LaserScan's numbers are float32 by the message type: the float32 rounding of the stored values.
        f32 = [float(np.float32(v)) for v in (angles[0], angles[-1], r_min, r_max, 0.2)]
        assert [m.angle_min, m.angle_max, m.range_min, m.range_max, m.scan_time] == f32
        assert abs(m.angle_min + (len(angles) - 1) * m.angle_increment - m.angle_max) < 1e-6
        want_r = [float(np.float32(x)) if ok else math.inf for x, ok in zip(ranges[k], valid[k], strict=True)]
        assert [float(x) for x in m.ranges] == want_r
    for (log_ns, m), k in zip(topics["/person"], detected, strict=True):
        assert_stamp(m, log_ns, f(rows[k], "t"), "odom")
        assert (m.point.x, m.point.y, m.point.z) == (f(rows[k], "det_x"), f(rows[k], "det_y"), 0.0)
    (log_ns, m), = topics["/map_markers"]
    feats = json.loads((run_dir / "map.json").read_text())["features"]
    walls = {f_["id"]: f_["ends"] for f_ in feats if f_["kind"] == "line" and f_["ends"] is not None}
    corners = {f_["id"]: (f_["x"], f_["y"]) for f_ in feats if f_["kind"] != "line"}
    assert walls and len(m.markers) == len(walls) + len(corners)
    for mk in m.markers:
        assert_stamp(mk, log_ns, f(rows[-1], "t"), "odom")
        if mk.ns == "walls":
            assert mk.type == 4 and [[p.x, p.y] for p in mk.points] == walls[mk.id]
        else:
            assert mk.ns == "corners" and mk.type == 2
            assert (mk.pose.position.x, mk.pose.position.y) == corners[mk.id]


@pytest.mark.parametrize("reader", READERS)
def test_case_study_bag_equals_the_csv_in_both_readers(reach, reader):
    d, run_dir, rows = reach
    check_reach_bag(READERS[reader](d / "ep.mcap"), rows, run_dir)


@pytest.mark.parametrize("reader", [read_with_rosbags, read_with_sqlite])
def test_case_study_sqlite3_file_equals_the_csv(reach, reader):
    d, run_dir, rows = reach
    check_reach_bag(reader(d / "ep_sqlite.db3"), rows, run_dir)


def test_case_study_map_json_is_the_filter_map(reach):
    """map.json holds the episode's final SLAM map exactly (the same seeded episode, run in-process)."""
    _, run_dir, rows = reach
    res = run_episode(builtin("room"), np.random.default_rng(1), make_config(time_limit=10.0))
    assert len(rows) == res.arrays["t"].size
    feats = json.loads((run_dir / "map.json").read_text())["features"]
    assert [f_["kind"] for f_ in feats] == list(res.map_kinds)
    for j, f_ in enumerate(feats):
        a, b = res.map_mu[2 * j: 2 * j + 2].tolist()
        assert (f_["rho"], f_["alpha"]) == (a, b) if f_["kind"] == "line" else (f_["x"], f_["y"]) == (a, b)


@given(st.floats(min_value=0.0, max_value=1e7, allow_nan=False))
def test_stamp_is_the_nearest_nanosecond(t):
    ns = stamp_ns(t)
    assert ns == exact_ns(t)
    assert abs(decimal.Decimal(ns) - decimal.Decimal(t) * 1_000_000_000) <= decimal.Decimal("0.5")


def test_stamp_rejects_negative_and_nan():
    for bad in (-1e-9, math.nan, math.inf):
        with pytest.raises(ValueError, match="t: a bag time"):
            stamp_ns(bad)


# -- export: bad input, atomicity -----------------------------------------------------------------------------

def one_error_line(capsys, *needles: str) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("boundtrack: error: ")
    for s in needles:
        assert s in err, (s, err)
    return err


def test_export_bad_run_dir_and_target(sim, tmp_path, capsys):
    d, run_dir, _ = sim
    assert main(["export", str(tmp_path / "nope"), "--to", str(tmp_path / "b.mcap")]) == 2
    one_error_line(capsys, "RUN_DIR", "no such folder")
    (tmp_path / "empty").mkdir()
    assert main(["export", str(tmp_path / "empty"), "--to", str(tmp_path / "b.mcap")]) == 2
    one_error_line(capsys, "RUN_DIR", "timeseries.csv")
    keep = tmp_path / "results"
    keep.mkdir()
    (keep / "precious.txt").write_text("x")
    assert main(["export", str(run_dir), "--to", str(keep)]) == 2
    one_error_line(capsys, "--to", "not a rosbag2 folder")
    assert (keep / "precious.txt").read_text() == "x"
    assert main(["export", str(run_dir), "--to", str(tmp_path / "b.mcap"), "--storage", "sqlite3"]) == 2
    one_error_line(capsys, "--to", "mcap file")
    assert main(["run", SCENARIO, "--out", str(tmp_path), "--bag", str(keep)]) == 2  # checked before the run
    assert "not a rosbag2 folder" in capsys.readouterr().err
    assert not (tmp_path / SCENARIO).exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty", "results"]


def test_export_replaces_a_previous_bag_whole(sim, reach, tmp_path):
    d, run_dir, rows = sim
    target = tmp_path / "bag"
    assert main(["export", str(reach[1]), "--to", str(target)]) == 0
    assert "/scan" in read_with_rosbags(target)
    assert main(["export", str(run_dir), "--to", str(target)]) == 0
    check_sim_bag(read_with_mcap(target), rows)
    assert sorted(p.name for p in target.iterdir()) == ["bag.mcap", "metadata.yaml"]
    assert [p.name for p in tmp_path.iterdir()] == ["bag"]


def long_case_study(folder: Path, samples: int) -> Path:
    """A case-study run folder of ``samples`` samples: a real episode, repeated end to end."""
    res = run_episode(builtin("free"), np.random.default_rng(3), make_config(time_limit=10.0))
    idx = np.arange(samples) % res.arrays["t"].size
    arrays = {k: v[idx] for k, v in res.arrays.items()}
    arrays["t"] = res.config.sample_time * np.arange(samples)
    folder.mkdir(parents=True)
    write_episode_data(folder, dataclasses.replace(res, arrays=arrays), seed=3)
    return folder


@pytest.mark.slow
@pytest.mark.parametrize("name", ["big.mcap", "big_bag"])
def test_ctrl_c_leaves_nothing_and_keeps_the_previous_bag(sim, tmp_path, name):
    """SIGINT to a real ``boundtrack export`` mid-way: exit 130, no temporary left, the old bag intact."""
    d, run_dir, rows = sim
    big = long_case_study(tmp_path / "big_run", 10_000)
    out = tmp_path / "out"
    out.mkdir()
    target = out / name
    assert main(["export", str(run_dir), "--to", str(target)]) == 0
    before = sorted((p.name, p.read_bytes()) for p in ([target] if target.is_file() else target.iterdir()))
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "boundtrack", "export", str(big), "--to", str(target)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=default_signals)
    deadline = time.monotonic() + 120
    while not any(p.name.startswith(".") for p in out.iterdir()):  # its staging sibling: the bag is being written
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.005)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    assert sorted(p.name for p in out.iterdir()) == [name]
    after = sorted((p.name, p.read_bytes()) for p in ([target] if target.is_file() else target.iterdir()))
    assert after == before


def test_missing_extra_is_named(tmp_path):
    """Without rosbags the commands say which extra to install (exit 3), never a traceback."""
    code = ("import sys; sys.modules['rosbags'] = None\n"
            "from boundtrack.cli.main import main\n"
            f"sys.exit(main(['export', {str(tmp_path)!r}, '--to', {str(tmp_path / 'b.mcap')!r}]))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 3, p.stderr
    assert p.stderr.strip().splitlines() == [p.stderr.strip()]
    assert "pip install 'boundtrack[bags]'" in p.stderr


# -- bags in --------------------------------------------------------------------------------------------------

def test_odom_round_trip_gives_back_the_run_path(sim):
    d, _, rows = sim
    ref = read_reference_bag(d / "run.mcap", "/odom", 0.1)
    assert len(ref) == len(rows)
    xy = np.array([[f(r, "x"), f(r, "y")] for r in rows])
    th = np.array([f(r, "theta") for r in rows])
    # Stamps are whole nanoseconds, the CSV's t the float n*T0: the resampling moves a point by <= v * 1e-16 s.
    np.testing.assert_allclose(ref.xy, xy, rtol=0, atol=1e-12)
    assert np.max(np.abs(np.remainder(ref.theta - th + np.pi, 2 * np.pi) - np.pi)) <= 1e-12
    np.testing.assert_allclose(ref.t, [f(r, "t") for r in rows], rtol=0, atol=1e-12)


def test_pose_stamped_topic_is_the_reference(sim):
    d, _, rows = sim
    ref = read_reference_bag(d / "run_sqlite", "/reference_pose", 0.1)
    np.testing.assert_allclose(ref.xy, [[f(r, "x_ref"), f(r, "y_ref")] for r in rows], rtol=0, atol=1e-12)


def test_run_tracks_a_recorded_odometry(sim, tmp_path, capsys):
    """``run --reference-bag`` tracks the first run's true path; its reference is that path, stated."""
    d, _, rows = sim
    assert main(["run", "--reference-bag", str(d / "run.mcap"), "--topic", "/odom", "--out", str(tmp_path),
                 "--no-figures"]) == 0
    out = tmp_path / "run"
    s = json.loads((out / "summary.json").read_text())
    assert s["spec"]["reference"] == {"kind": "bag", "path": str(d / "run.mcap"), "topic": "/odom"}
    assert "nav_msgs/msg/Odometry timed by header.stamp" in s["description"]
    new = read_csv(out / "timeseries.csv")
    assert len(new) == len(rows)
    gap = [abs(f(a, "x_ref") - f(b, "x")) + abs(f(a, "y_ref") - f(b, "y")) for a, b in zip(new, rows, strict=True)]
    assert max(gap) < 1e-12
    assert (f(new[0], "x"), f(new[0], "y")) == (f(rows[0], "x"), f(rows[0], "y"))  # starts on the reference
    assert s["max_abs_v"] <= 0.5 and s["error_after_convergence_max"] < 0.05


def write_bag(path: Path, topic: str, msgtype: str, msgs: list[tuple[int, object]],
              storage=StoragePlugin.MCAP) -> Path:
    ts = get_typestore(Stores.ROS2_HUMBLE)  # another distro's definitions than the export's: read from the bag
    with Writer(path, version=9, storage_plugin=storage) as w:
        conn = w.add_connection(topic, msgtype, typestore=ts)
        for ns, msg in msgs:
            w.write(conn, ns, ts.serialize_cdr(msg, msgtype))
    return path


def path_msg(points: list[tuple[float, float]]):
    T = get_typestore(Stores.ROS2_HUMBLE).types
    h = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="map")
    q = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    poses = [T["geometry_msgs/msg/PoseStamped"](header=h, pose=T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0), orientation=q)) for x, y in points]
    return T["nav_msgs/msg/Path"](header=h, poses=poses)


def test_path_is_walked_at_constant_speed(tmp_path, capsys):
    """An L-shaped path (2 m along x, then 1 m along y), walked at 0.8 v_max = 0.4 m/s, T0 = 0.1 s: by hand,
    sample k is at arc length 0.04 k, i.e. (0.04 k, 0) up to the corner and (2, 0.04 k - 2) after it."""
    bag = write_bag(tmp_path / "plan", "/plan", "nav_msgs/msg/Path",
                    [(5, path_msg([(9.0, 9.0)])), (7, path_msg([(0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (2.0, 0.0),
                                                                (2.0, 1.0)]))])
    ref = read_reference_bag(bag, "/plan", 0.1, v_max=0.5)
    s = 0.04 * np.arange(76)
    want = np.where(s[:, None] <= 2.0, np.column_stack((s, 0 * s)), np.column_stack((2 + 0 * s, s - 2)))
    np.testing.assert_allclose(ref.xy, want, rtol=0, atol=1e-12)
    assert np.all(np.hypot(*np.diff(ref.xy, axis=0).T) <= 0.04 + 1e-12)
    # A run times the path within its limits (from_path: it slows for the corner), not at constant speed.
    assert main(["run", "--reference-bag", str(bag), "--out", str(tmp_path / "o"), "--no-figures"]) == 0
    s = json.loads((tmp_path / "o" / "plan" / "summary.json").read_text())
    assert "timed by from_path" in s["description"] and "last message" in s["description"]
    assert s["spec"]["reference"]["topic"] == "/plan"  # the only reference topic, found
    assert s["samples"] > 76 and s["violations"] == 0


def test_pose_with_covariance_and_zero_stamps_use_log_time(tmp_path):
    T = get_typestore(Stores.ROS2_HUMBLE).types
    h = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="map")

    def msg(x: float):
        pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=1.0, z=0.0),
                                           orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
        return T["geometry_msgs/msg/PoseWithCovarianceStamped"](
            header=h, pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)))

    bag = write_bag(tmp_path / "amcl", "/amcl_pose", "geometry_msgs/msg/PoseWithCovarianceStamped",
                    [(10**9 * (100 + k), msg(0.3 * k)) for k in range(3)], storage=StoragePlugin.SQLITE3)
    ref = read_reference_bag(bag, "/amcl_pose", 0.5)
    np.testing.assert_allclose(ref.xy, [[0.15 * k, 1.0] for k in range(5)], rtol=0, atol=1e-12)
    assert ref.t[0] == 0.0


def test_bad_bags_exit_2_with_one_line(sim, tmp_path, capsys):
    d, _, _ = sim
    T = get_typestore(Stores.ROS2_HUMBLE).types
    empty = write_bag(tmp_path / "empty_bag", "/odom", "nav_msgs/msg/Odometry", [])
    text = tmp_path / "notes.mcap"
    text.write_text("not a bag\n")
    data = (d / "run.mcap").read_bytes()
    trunc = tmp_path / "cut.mcap"
    trunc.write_bytes(data[: len(data) // 2])
    one = write_bag(tmp_path / "one", "/pose", "geometry_msgs/msg/PoseStamped", [(1, T["geometry_msgs/msg/PoseStamped"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="map"),
        pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                                         orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))))])
    cases = [
        ((tmp_path / "missing.mcap", "/odom"), ("no such file",)),
        ((text, "/odom"), ("not a ROS 2 bag",)),
        ((tmp_path, "/odom"), ("not a ROS 2 bag",)),  # a folder without metadata.yaml
        ((d / "run.mcap", "/odometry"), ("no topic /odometry", "topics: /cmd_vel (geometry_msgs/msg/TwistStamped)",
                                         "/odom (nav_msgs/msg/Odometry)")),
        ((d / "run.mcap", "/cmd_vel"), ("/cmd_vel is geometry_msgs/msg/TwistStamped", "expected one of")),
        ((empty, "/odom"), ("/odom has no messages",)),
        ((trunc, "/odom"), ("damaged or truncated",)),
        ((one, "/pose"), ("at least 2 messages",)),
    ]
    for (bag, topic), needles in cases:
        rc = main(["run", "--reference-bag", str(bag), "--topic", topic, "--out", str(tmp_path / "o")])
        assert rc == 2, (bag, topic)
        one_error_line(capsys, "--reference-bag", str(bag), *needles)
    assert main(["run", "--reference-bag", str(d / "run.mcap"), "--out", str(tmp_path / "o")]) == 2
    one_error_line(capsys, "--topic", "required", "3 topics")  # /odom, /reference, /reference_pose
    assert main(["run", SCENARIO, "--topic", "/odom", "--out", str(tmp_path / "o")]) == 2
    one_error_line(capsys, "--topic", "--reference-bag")
    assert not (tmp_path / "o").exists()


def test_scenario_file_with_a_bag_reference(sim, tmp_path):
    """``[reference] kind = "bag"`` in a TOML, the bag path relative to the file: the same reference."""
    d, _, rows = sim
    (tmp_path / "track.toml").write_text(f'name = "track"\nstart = [0.0, 0.0, 0.0]\n[reference]\nkind = "bag"\n'
                                         f'path = "{os.path.relpath(d / "run_bag", tmp_path)}"\n'
                                         'topic = "/reference_pose"\n')
    ref = load_spec(tmp_path / "track.toml").build_reference()
    np.testing.assert_allclose(ref.xy, [[f(r, "x_ref"), f(r, "y_ref")] for r in rows], rtol=0, atol=1e-12)


def test_old_case_study_folder_exports_what_it_has(reach, tmp_path, capsys):
    """A case-study folder without episode.npz / map.json: no /scan, no /map_markers, said so; /estimate's
    covariance is the diagonal of the CSV's standard deviations."""
    _, run_dir, rows = reach
    old = tmp_path / "old"
    old.mkdir()
    for name in ("timeseries.csv", "summary.json"):
        (old / name).write_bytes((run_dir / name).read_bytes())
    assert main(["export", str(old), "--to", str(tmp_path / "old.mcap")]) == 0
    out = capsys.readouterr().out
    assert "note: no episode.npz" in out and "note: no map.json" in out
    topics = read_with_mcap(tmp_path / "old.mcap")
    assert sorted(topics) == ["/cmd_vel", "/estimate", "/odom", "/person", "/tf"]
    for (_, m), r in zip(topics["/estimate"], rows, strict=True):
        c = list(m.pose.covariance)
        assert (c[0], c[7], c[35]) == (f(r, "sd_x") ** 2, f(r, "sd_y") ** 2, f(r, "sd_theta") ** 2)
        assert sum(v != 0 for v in c) <= 3
