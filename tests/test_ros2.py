"""The live ROS 2 node (``boundtrack ros2 node`` / ``sim``) on Cyclone DDS.

Wire format: every message type is checked against the independent ``rosbags`` CDR serializer, and so is every
message the node and the simulated robot publish in the two-process runs (their raw payloads, as received).
The loop: node and sim as two real processes, Cyclone confined to 127.0.0.1 (no multicast, unicast discovery
to 127.0.0.1 only: ``loopback_config``), one domain id per test.
"""

from __future__ import annotations

import json
import math
import os
import select
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

pytest.importorskip("cyclonedds")  # the 'ros2' extra (in the 'test' extra)
from cyclonedds._clayer import ddspy_take  # the payload as received, before deserialisation  # noqa: E402
from cyclonedds.core import InstanceState, SampleState, ViewState  # noqa: E402
from cyclonedds.qos import Policy  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from boundtrack.cli.main import main  # noqa: E402
from boundtrack.cli.ros2 import load_params  # noqa: E402
from boundtrack.core.params import Limits  # noqa: E402
from boundtrack.experiments.run import execute  # noqa: E402
from boundtrack.integrations.ros2 import msgs  # noqa: E402
from boundtrack.integrations.ros2.dds import Bus, dds_topic, loopback_config, take  # noqa: E402
from boundtrack.integrations.ros2.plan import PlanRefused, reference_from_plan  # noqa: E402
from boundtrack.integrations.ros2.sim import plan_message  # noqa: E402
from boundtrack.spec import load_spec  # noqa: E402

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
ANY_SAMPLE = SampleState.Any | ViewState.Any | InstanceState.Any
#: Seconds a node may take to start (the solver's compiled kernel is loaded from numba's cache, or compiled).
START_TIMEOUT = 240.0


# --- the message types against rosbags -------------------------------------------------------------------
def to_rosbags(obj: Any) -> Any:
    """The rosbags message with the same field values as a boundtrack IDL struct (recursively)."""
    cls = TYPESTORE.types[msgs.ROS_TYPES[type(obj).__idl_typename__]]
    values = {}
    for f in fields(obj):
        v = getattr(obj, f.name)
        if is_dataclass(v):
            v = to_rosbags(v)
        elif isinstance(v, list) and v and is_dataclass(v[0]):
            v = [to_rosbags(x) for x in v]
        elif isinstance(v, list):
            v = np.array(v, dtype=np.float64)
        values[f.name] = v
    return cls(**values)


def rosbags_bytes(obj: Any) -> bytes:
    """rosbags' CDR of ``obj`` (little-endian, with the encapsulation header)."""
    return bytes(TYPESTORE.serialize_cdr(to_rosbags(obj), msgs.ROS_TYPES[type(obj).__idl_typename__]))


def padded(data: bytes) -> bytes:
    """``data`` zero-padded to a multiple of 4 bytes, as a DDS payload is sent."""
    return data + b"\0" * (-len(data) % 4)


floats = st.floats(allow_nan=False, width=64)
names = st.text(st.characters(codec="utf-8", exclude_characters="\0"), max_size=12)
times = st.builds(msgs.Time, st.integers(-2**31, 2**31 - 1), st.integers(0, 999_999_999))
headers = st.builds(msgs.Header, times, names)
points = st.builds(msgs.Point, floats, floats, floats)
quats = st.builds(msgs.Quaternion, floats, floats, floats, floats)
poses = st.builds(msgs.Pose, points, quats)
vectors = st.builds(msgs.Vector3, floats, floats, floats)
twists = st.builds(msgs.Twist, vectors, vectors)
covariances = st.lists(floats, min_size=36, max_size=36)
pose_stampeds = st.builds(msgs.PoseStamped, headers, poses)
MESSAGES = st.one_of(
    st.builds(msgs.String, names), twists, st.builds(msgs.TwistStamped, headers, twists), pose_stampeds,
    st.builds(msgs.Odometry, headers, names, st.builds(msgs.PoseWithCovariance, poses, covariances),
              st.builds(msgs.TwistWithCovariance, twists, covariances)),
    st.builds(msgs.Path, headers, st.lists(pose_stampeds, max_size=4)),
)


@given(MESSAGES)
def test_every_message_type_serialises_as_rosbags(message: Any) -> None:
    """Cyclone's CDR of each IDL struct is byte for byte rosbags' CDR of the ROS 2 message (Jazzy definitions),
    and rosbags decodes it back to the same values."""
    ours = message.serialize()
    assert ours[:4] == b"\x00\x01\x00\x00"  # CDR little-endian (XCDR1), no options
    assert ours == rosbags_bytes(message)
    typename = msgs.ROS_TYPES[type(message).__idl_typename__]
    back = TYPESTORE.deserialize_cdr(ours, typename)
    assert bytes(TYPESTORE.serialize_cdr(back, typename)) == ours


def test_type_and_topic_names_are_rmw_cyclonedds() -> None:
    """``pkg::msg::dds_::Type_`` for every type, ``rt/<name>`` for every topic (rmw_cyclonedds_cpp)."""
    assert msgs.Odometry.__idl_typename__ == "nav_msgs::msg::dds_::Odometry_"
    assert msgs.Twist.__idl_typename__ == "geometry_msgs::msg::dds_::Twist_"
    for dds, ros in msgs.ROS_TYPES.items():
        pkg, _, name = ros.split("/")
        assert dds == f"{pkg}::msg::dds_::{name}_"
        assert ros in TYPESTORE.types
    assert dds_topic("/odom") == "rt/odom" and dds_topic("boundtrack/status") == "rt/boundtrack/status"
    with pytest.raises(ValueError, match="topic"):
        dds_topic("/a b")


@pytest.mark.parametrize("store", [Stores.ROS2_HUMBLE, Stores.ROS2_IRON, Stores.ROS2_KILTED])
def test_the_definitions_are_the_same_on_other_distributions(store: Stores) -> None:
    """Every message used has Jazzy's definition on Humble, Iron and Kilted too: one layout serves them all."""
    other = get_typestore(store)
    for cls in msgs.MESSAGES:
        ros = msgs.ROS_TYPES[cls.__idl_typename__]
        assert other.generate_msgdef(ros) == TYPESTORE.generate_msgdef(ros), ros


guids = st.binary(min_size=16, max_size=16)
node_names = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,20}", fullmatch=True)


@pytest.mark.parametrize("distro, store, size", [("humble", Stores.ROS2_HUMBLE, 24), ("jazzy", Stores.ROS2_JAZZY, 16),
                                                 ("kilted", Stores.ROS2_KILTED, 16)])
@given(participant=guids, node=node_names, readers=st.lists(guids, max_size=4), writers=st.lists(guids, max_size=4))
def test_the_node_graph_message_is_rosbags_on_each_distribution(distro: str, store: Stores, size: int,
                                                                participant: bytes, node: str,
                                                                readers: list[bytes], writers: list[bytes]) -> None:
    """``ros_discovery_info``'s ParticipantEntitiesInfo, GUIDs zero-padded to the distribution's Gid (24 bytes on
    Humble, 16 after): byte for byte rosbags' CDR of that distribution's definition."""
    gid_t, node_t, info_t = msgs.discovery_types(distro)
    store_types = get_typestore(store)
    r_gid, r_node, r_info = (store_types.types[f"rmw_dds_common/msg/{n}"]
                             for n in ("Gid", "NodeEntitiesInfo", "ParticipantEntitiesInfo"))

    def ours(g: bytes) -> Any:
        return gid_t(list(g.ljust(size, b"\0")))

    def theirs(g: bytes) -> Any:
        return r_gid(np.frombuffer(g.ljust(size, b"\0"), dtype=np.uint8))

    message = info_t(ours(participant), [node_t("/", node, [ours(g) for g in readers], [ours(g) for g in writers])])
    expected = r_info(theirs(participant), [r_node("/", node, [theirs(g) for g in readers],
                                                   [theirs(g) for g in writers])])
    typename = "rmw_dds_common/msg/ParticipantEntitiesInfo"
    assert message.serialize() == bytes(store_types.serialize_cdr(expected, typename))


def test_quaternion_yaw_round_trip() -> None:
    for yaw in np.linspace(-math.pi + 1e-9, math.pi, 17):
        assert msgs.Quaternion.from_yaw(float(yaw)).yaw() == pytest.approx(yaw, abs=1e-12)


# --- plans ---------------------------------------------------------------------------------------------
def test_a_stamped_plan_is_the_scenarios_reference() -> None:
    """paper-4.4-nlp's reference as a stamped /plan (stamps from 1.7e9 s) comes back as the same samples."""
    spec = load_spec("paper-4.4-nlp")
    ref = spec.build_reference()
    plan = reference_from_plan(plan_message(ref, "odom", 1_700_000_000_123_456_789), "odom", 0.1,
                               spec.limits.build())
    assert plan.timed and plan.exceeds is None and len(plan.reference) == len(ref)
    # stamps are whole nanoseconds: positions agree to the speed times 1 ns
    np.testing.assert_allclose(plan.reference.xy, ref.xy, atol=1e-9)
    np.testing.assert_allclose(plan.reference.theta, ref.theta, atol=1e-9)


def _path(xy: list[tuple[float, float]], *, stamps: list[int] | None = None, frame: str = "odom") -> msgs.Path:
    stamps = stamps or [0] * len(xy)
    return msgs.Path(msgs.Header(msgs.Time(), frame),
                     [msgs.PoseStamped(msgs.Header(msgs.Time.from_ns(s), frame), msgs.planar_pose(x, y, 0.0))
                      for (x, y), s in zip(xy, stamps, strict=True)])


def test_an_unstamped_plan_is_timed_within_the_limits() -> None:
    limits = Limits(0.5, 0.45, a_max=0.5, alpha_max=1.5)
    plan = reference_from_plan(_path([(0, 0), (1, 0), (2, 0.5), (3, 0.5)]), "odom", 0.1, limits)
    assert not plan.timed and plan.exceeds is None
    assert plan.reference.first_violation(limits) is None
    assert plan.deviation is not None and plan.deviation <= 0.05  # the default corner_tolerance
    square = _path([(0, 0), (2, 0), (2, 2), (0, 2), (0, 0)])
    stop = reference_from_plan(square, "odom", 0.1, limits, corners="stop", corner_tolerance=0.01, start_heading=1.0)
    assert stop.deviation is not None and stop.deviation <= 0.01
    assert stop.reference.first_violation(limits) is None


@pytest.mark.parametrize("path, message", [
    (_path([]), "at least 2 poses"),
    (_path([(0, 0)]), "at least 2 poses"),
    (_path([(0, 0), (1, 0)], frame="map"), "frame 'map'"),
    (_path([(0, 0), (math.nan, 0)]), "pose 1 is not finite"),
    (_path([(0, 0), (1, 0), (2, 0)], stamps=[0, 2, 1]), "pose 2"),
])
def test_an_untrackable_plan_is_refused_in_one_line(path: msgs.Path, message: str) -> None:
    with pytest.raises(PlanRefused, match=message) as info:
        reference_from_plan(path, "odom", 0.1, Limits(0.5, 0.45))
    assert "\n" not in str(info.value)


def test_a_plan_faster_than_the_limits_is_accepted_and_says_so() -> None:
    stamps = [int(1e9 * k) for k in range(5)]  # 1 m/s, above v_max = 0.5
    plan = reference_from_plan(_path([(k, 0) for k in range(5)], stamps=stamps), "odom", 0.1, Limits(0.5, 0.45))
    assert plan.timed and plan.exceeds is not None and plan.exceeds.limit == "v_max"


# --- parameters ----------------------------------------------------------------------------------------
def test_parameter_file_maps_onto_the_run_specification(tmp_path: Path) -> None:
    f = tmp_path / "p.yaml"
    f.write_text("boundtrack:\n  ros__parameters:\n    sample_time: 0.05\n    odom_timeout: 0.3\n"
                 "    cmd_vel_stamped: true\n    limits.v_max: 0.7\n    limits:\n      w_max: 1.0\n"
                 "    controller:\n      kv_min: 0.9\n")
    spec, options = load_params(f)
    assert (spec.sample_time, spec.limits.v_max, spec.limits.w_max) == (0.05, 0.7, 1.0)
    assert spec.controller.kind == "constrained" and spec.controller.kv_min == 0.9
    assert options.odom_timeout == 0.3 and options.cmd_vel_stamped
    default, _ = load_params(None)
    assert (default.sample_time, default.limits.v_max, default.limits.w_max) == (0.1, 0.5, 0.45)


def test_the_example_parameter_file_is_every_default(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``boundtrack ros2 params`` prints the shipped example; it loads to the defaults, as its comment says."""
    assert main(["ros2", "params"]) == 0
    f = tmp_path / "boundtrack.yaml"
    f.write_text(capsys.readouterr().out)
    spec, options = load_params(f)
    default_spec, default_options = load_params(None)
    assert spec == default_spec and options == default_options


@pytest.mark.parametrize("body, message", [
    ("boundtrack:\n  ros__parameters:\n    controller: {kv: 0.3}\n",
     "controller.kv: not an option of controller kind 'constrained'"),
    ("boundtrack:\n  ros__parameters:\n    limits: {v_max: -1}\n", "limits.v_max: must be > 0"),
    ("boundtrack:\n  ros__parameters:\n    odom_timout: 1\n", "odom_timout: not a parameter of the node"),
    ("boundtrack:\n  ros__parameters:\n    odom_timeout: 0\n", "odom_timeout"),
    ("boundtrack:\n  ros__parameters:\n    cmd_vel_topic: 'a b'\n", "cmd_vel_topic"),
    ("boundtrack:\n  ros__parameters:\n    corners: round\n", "corners: expected blend or stop"),
    ("boundtrack:\n  ros__parameters:\n    node_name: 2fast\n", "node_name: expected a ROS 2 node name"),
    ("boundtrack:\n  ros__parameters:\n    ros_distro: Jazzy 24\n", "ros_distro: expected auto or"),
    ("other_node:\n  ros__parameters: {}\n", "expected 'boundtrack:'"),
    ("boundtrack: [\n", "malformed YAML"),
])
def test_a_bad_parameter_file_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str], body: str,
                                                 message: str) -> None:
    f = tmp_path / "p.yaml"
    f.write_text(body)
    assert main(["ros2", "node", "--params", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and str(f) in err


def test_bad_domain_id_or_dds_config_is_one_line_exit_2(capsys: pytest.CaptureFixture[str],
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    assert main(["ros2", "node", "--domain-id", "300"]) == 2
    assert "--domain-id: expected an integer 0..232" in capsys.readouterr().err
    for args, message in ((["--cmd-timeout", "0"], "--cmd-timeout: expected seconds > 0"),
                          (["--plan-delay", "nan"], "--plan-delay: expected seconds >= 0"),
                          (["--scenario", "no-such"], "unknown scenario 'no-such'")):
        assert main(["ros2", "sim", *args]) == 2
        assert message in capsys.readouterr().err
    monkeypatch.setenv("ROS_DOMAIN_ID", "seven")
    assert main(["ros2", "sim"]) == 2
    assert "ROS_DOMAIN_ID: expected an integer 0..232, got 'seven'" in capsys.readouterr().err
    monkeypatch.delenv("ROS_DOMAIN_ID")
    monkeypatch.setenv("CYCLONEDDS_URI", "<CycloneDDS><Domain><General><NoSuchOption/></General></Domain></CycloneDDS>")
    assert main(["ros2", "sim", "--domain-id", "103"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "CYCLONEDDS_URI" in err


def test_without_cyclonedds_one_line_names_the_extra(monkeypatch: pytest.MonkeyPatch,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    for mod in [m for m in sys.modules if m.startswith("boundtrack.integrations.ros2") or m == "cyclonedds"
                or m.startswith("cyclonedds.")]:
        monkeypatch.delitem(sys.modules, mod)
    monkeypatch.setitem(sys.modules, "cyclonedds", None)
    assert main(["ros2", "node"]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'boundtrack[ros2]'" in err


# --- two processes over loopback -----------------------------------------------------------------------
class Recorder:
    """A participant in the test process that records the raw payloads of ROS 2 topics, with arrival times."""

    def __init__(self, domain: int, topics: dict[str, type]) -> None:
        self.bus = Bus(domain)
        self.types = topics
        self.lock = threading.Lock()
        self.got: dict[str, list[tuple[float, bytes]]] = {t: [] for t in topics}
        for topic, cls in topics.items():
            self.bus.reader(topic, cls, self._on(topic))

    def close(self) -> None:
        self.bus.close()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _on(self, topic: str):
        def cb(reader: Any) -> None:
            now = time.monotonic()
            for data, info in ddspy_take(reader._ref, ANY_SAMPLE, 64):
                if info.valid_data:
                    with self.lock:
                        self.got[topic].append((now, bytes(data)))
        return cb

    def messages(self, topic: str) -> list[tuple[float, Any]]:
        """``(arrival s, rosbags-decoded message)`` of every sample of ``topic`` so far."""
        typename = msgs.ROS_TYPES[self.types[topic].__idl_typename__]
        with self.lock:
            got = list(self.got[topic])
        return [(t, TYPESTORE.deserialize_cdr(data, typename)) for t, data in got]

    def check_wire_format(self) -> int:
        """Every payload is rosbags' CDR of the message it decodes to; returns the number checked."""
        count = 0
        for topic, cls in self.types.items():
            typename = msgs.ROS_TYPES[cls.__idl_typename__]
            with self.lock:
                got = list(self.got[topic])
            for _, data in got:
                assert data[:4] == b"\x00\x01\x00\x00", topic
                back = TYPESTORE.deserialize_cdr(data, typename)
                assert padded(bytes(TYPESTORE.serialize_cdr(back, typename))) == data, topic
                count += 1
        return count

    def statuses(self) -> list[dict[str, Any]]:
        return [json.loads(m.data) for _, m in self.messages("/boundtrack/status")]

    def wait(self, what, timeout: float, step: float = 0.05) -> None:
        end = time.monotonic() + timeout
        while not what():
            if time.monotonic() > end:
                raise AssertionError(f"timed out after {timeout} s waiting for {what.__doc__ or what}")
            time.sleep(step)


@pytest.fixture(autouse=True)
def loopback(monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """Cyclone on 127.0.0.1 only, for this process and its children: every test of this module, before any
    participant (a test that tries a bad configuration sets its own)."""
    monkeypatch.setenv("CYCLONEDDS_URI", loopback_config())
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    return dict(os.environ)


@pytest.fixture
def recorder(loopback: dict[str, str]) -> Iterator[Callable[[int, dict[str, type]], Recorder]]:
    """``recorder(domain, topics)``: a :class:`Recorder`, closed after the test (its listeners stop before the
    interpreter does)."""
    made: list[Recorder] = []

    def make(domain: int, topics: dict[str, type]) -> Recorder:
        made.append(Recorder(domain, topics))
        return made[-1]

    yield make
    for rec in made:
        rec.close()


def test_take_drops_a_gone_writers_notice_and_close_stops_the_listener(loopback: dict[str, str]) -> None:
    """A writer that leaves gives its reader a sample without data: :func:`take` drops it. After
    :meth:`Bus.close` the listener is never called again (Cyclone's thread must not call into an interpreter that
    is shutting down)."""
    calls: list[list[Any]] = []
    got = threading.Event()

    def on_data(reader: Any) -> None:
        calls.append(take(reader))
        got.set()

    with Bus(103) as near:
        near.reader("/chatter", msgs.String, on_data)
        far = Bus(103)
        writer = far.writer("/chatter", msgs.String)
        end = time.monotonic() + 30
        while not writer.get_matched_subscriptions():
            assert time.monotonic() < end, "no match on loopback in 30 s"
            time.sleep(0.02)
        writer.write(msgs.String("one"))
        assert got.wait(10)
        got.clear()
        far.close()  # the writer goes: the reader is told, without data
        assert got.wait(10)
        time.sleep(0.2)
        assert [m.data for batch in calls for m in batch] == ["one"]
        n = len(calls)
        far = Bus(103)
        writer = far.writer("/chatter", msgs.String)
        while not writer.get_matched_subscriptions():
            assert time.monotonic() < end, "no match on loopback in 30 s"
            time.sleep(0.02)
    for k in range(5):
        writer.write(msgs.String(f"after close {k}"))
    time.sleep(0.3)
    far.close()
    assert len(calls) == n


def start(args: list[str], env: dict[str, str]) -> subprocess.Popen[str]:
    """``boundtrack ARGS`` as a child process, returned once it says it is ready (on stderr)."""
    proc = subprocess.Popen([sys.executable, "-m", "boundtrack", *args], env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    end, said = time.monotonic() + START_TIMEOUT, ""
    while "ready" not in said:  # a first run on a machine may say first that it compiles the solver
        readable, _, _ = select.select([proc.stderr], [], [], max(0.0, end - time.monotonic()))
        line = proc.stderr.readline() if readable else ""
        if not line:
            proc.kill()
            raise AssertionError(f"boundtrack {' '.join(args)} did not start: {said}{proc.stderr.read()}")
        said += line
    return proc


def stop(proc: subprocess.Popen[str], sig: int = signal.SIGTERM) -> tuple[int, str]:
    """Send ``sig``, wait for the exit; ``(exit code, rest of stderr)``."""
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    return proc.returncode, err


NODE_TOPICS = {"/cmd_vel": msgs.Twist, "/boundtrack/reference": msgs.PoseStamped, "/boundtrack/status": msgs.String,
               "/odom": msgs.Odometry, "/plan": msgs.Path}
#: Samples of paper-4.4-nlp run over DDS (20 s of real time): the far start and the convergence (Figs. 12-14).
LOOP_SAMPLES = 200


@pytest.mark.slow
def test_node_drives_the_simulated_robot_on_paper_44(loopback: dict[str, str], recorder) -> None:
    """``ros2 node`` + ``ros2 sim --scenario paper-4.4-nlp`` in two processes: the loop converges with the IAE
    of the in-process ``boundtrack run`` (within 10 %, over the first 20 s), every command inside the bounds,
    every message rosbags' bytes, and SIGTERM leaves a last zero command and exit 0."""
    domain = 101
    rec = recorder(domain, NODE_TOPICS)
    node = start(["ros2", "node", "--domain-id", str(domain)], loopback)
    sim = None
    try:
        sim = start(["ros2", "sim", "--scenario", "paper-4.4-nlp", "--domain-id", str(domain)], loopback)

        def tracked() -> bool:
            """the node to track LOOP_SAMPLES samples"""
            return any(s.get("n", -1) >= LOOP_SAMPLES for s in rec.statuses())

        rec.wait(tracked, timeout=LOOP_SAMPLES * 0.1 + 30)
        code, err = stop(node)
        assert code == 0, err
        assert "last command zero" in err
    finally:
        if node.poll() is None:
            node.kill()
        if sim is not None:
            code_sim, _ = stop(sim)
            assert code_sim == 0
    time.sleep(0.2)
    cmds = rec.messages("/cmd_vel")
    assert (cmds[-1][1].linear.x, cmds[-1][1].angular.z) == (0.0, 0.0)  # the last command
    assert max(abs(m.linear.x) for _, m in cmds) <= 0.5 and max(abs(m.angular.z) for _, m in cmds) <= 0.45
    assert len(rec.messages("/plan")) == 1
    assert rec.check_wire_format() > 3 * LOOP_SAMPLES

    # IAE = T0 sum |pd(n) - p(n)| over n < LOOP_SAMPLES, p(n) the odometry each command used, pd(n) the scenario's own
    # reference built here: the node's conversion of /plan is checked with the loop.
    spec = load_spec("paper-4.4-nlp")
    run, _ = execute(spec)
    used: dict[int, list[float]] = {}
    for s in rec.statuses():
        if s.get("state") == "tracking" and s["n"] < LOOP_SAMPLES:
            used.setdefault(s["n"], s["pose"])  # a sample ticked twice (re-locking) counts once
    # Wall time sets the sample index: a command late by more than half a period (a loaded machine) skips a
    # sample, as it would on a robot. The IAE is compared over the samples the node commanded.
    ns = np.array(sorted(used))
    assert ns[0] == 0 and ns.size >= 0.97 * LOOP_SAMPLES, f"{LOOP_SAMPLES - ns.size} samples skipped"
    p = np.array([used[n][:2] for n in ns])
    ref = spec.build_reference().xy[ns]
    iae_dds = 0.1 * float(np.sum(np.hypot(*(ref - p).T)))
    iae_run = 0.1 * float(np.sum(run["error"][ns]))
    print(f"IAE over {ns.size} of the first {LOOP_SAMPLES} samples: DDS loop {iae_dds:.4f} m s, in-process run "
          f"{iae_run:.4f} m s, {100 * (iae_dds / iae_run - 1):+.2f} %")
    assert iae_dds == pytest.approx(iae_run, rel=0.10)
    assert np.hypot(*(ref[-1] - p[-1])) < 0.05  # converged (the paper's threshold)


class FakeRobot:
    """The test as the robot: publishes /odom (a fixed pose) at 10 Hz from a thread until :meth:`halt`."""

    def __init__(self, bus: Bus, pose: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.writer = bus.writer("/odom", msgs.Odometry)
        self.pose = pose
        self.last_write = math.nan
        self._halt = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self._halt.wait(0.1):
            x, y, th = self.pose
            self.writer.write(msgs.Odometry(msgs.Header(msgs.Time.from_ns(time.time_ns()), "odom"), "base_link",
                                            msgs.PoseWithCovariance(msgs.planar_pose(x, y, th))))
            self.last_write = time.monotonic()

    def halt(self) -> float:
        self._halt.set()
        self.thread.join()
        return self.last_write


def test_node_safety_refusals_timeout_and_sigint(loopback: dict[str, str], tmp_path: Path, recorder) -> None:
    """Refused plans stop the robot with a status; a plan above the limits is tracked with bounded commands and
    said so; odometry that stops gives a zero command within odom_timeout + one period; SIGINT leaves a last
    zero command and exit 0. Commands as TwistStamped (rosbags' bytes too)."""
    domain = 102
    params = tmp_path / "node.yaml"
    params.write_text("boundtrack:\n  ros__parameters:\n    odom_timeout: 0.3\n    cmd_vel_stamped: true\n")
    topics = {**NODE_TOPICS, "/cmd_vel": msgs.TwistStamped}
    del topics["/odom"], topics["/plan"]
    rec = recorder(domain, topics)
    plans = rec.bus.writer("/plan", msgs.Path)
    node = start(["ros2", "node", "--params", str(params), "--domain-id", str(domain)], loopback)
    try:
        robot = FakeRobot(rec.bus)

        def state(expected: str, plan_text: str = ""):
            def check() -> bool:
                s = rec.statuses()
                return bool(s) and s[-1].get("state") == expected and plan_text in s[-1].get("plan", "")
            check.__doc__ = f"status {expected} {plan_text}"
            return check

        rec.wait(state("no_plan"), timeout=30)
        rec.wait(lambda: plans.get_matched_subscriptions(), timeout=30)
        for bad, why in ((_path([(0, 0), (1, 0)], frame="map"), "frame 'map'"),
                         (_path([(0, 0), (math.nan, 1)]), "not finite"), (_path([(1, 1)]), "at least 2 poses")):
            plans.write(bad)
            rec.wait(state("plan_refused", why), timeout=5)
        cmds = rec.messages("/cmd_vel")
        assert all((m.twist.linear.x, m.twist.angular.z) == (0.0, 0.0) for _, m in cmds)
        assert cmds[-1][1].header.frame_id == "base_link"

        # 1 m/s along x for 20 s: twice v_max
        plans.write(_path([(float(k), 0.0) for k in range(21)], stamps=[int(1e9 * k) for k in range(21)]))
        rec.wait(state("tracking", "asks more than the limits"), timeout=5)
        time.sleep(1.0)
        tracking = [s for s in rec.statuses() if s.get("state") == "tracking"]
        assert "v_max" in tracking[-1]["exceeds"]
        cmds = rec.messages("/cmd_vel")
        assert max(m.twist.linear.x for _, m in cmds) == pytest.approx(0.5)  # at the bound, never above
        assert max(abs(m.twist.linear.x) for _, m in cmds) <= 0.5
        assert max(abs(m.twist.angular.z) for _, m in cmds) <= 0.45

        robot.pose = (math.nan, 0.0, 0.0)  # a broken pose never makes a command: it ages out like silence
        rec.wait(state("odom_timeout"), timeout=5)
        assert rec.statuses()[-1]["odom_rejected"] >= 1
        robot.pose = (0.0, 0.0, 0.0)
        rec.wait(state("tracking"), timeout=5)

        last_odom = robot.halt()
        rec.wait(state("odom_timeout"), timeout=5)
        zero_at = next(t for t, m in rec.messages("/cmd_vel")
                       if t > last_odom and (m.twist.linear.x, m.twist.angular.z) == (0.0, 0.0))
        print(f"odometry stopped -> zero command after {zero_at - last_odom:.3f} s (odom_timeout 0.3 s, T0 0.1 s)")
        assert zero_at - last_odom <= 0.3 + 0.1

        robot = FakeRobot(rec.bus)  # odometry back: tracking again, then SIGINT while it drives
        rec.wait(state("tracking"), timeout=5)
        code, err = stop(node, signal.SIGINT)
        robot.halt()
        assert code == 0, err
    finally:
        if node.poll() is None:
            node.kill()
    time.sleep(0.2)
    cmds = rec.messages("/cmd_vel")
    assert (cmds[-1][1].twist.linear.x, cmds[-1][1].twist.angular.z) == (0.0, 0.0)
    assert rec.statuses()[-1]["state"] == "stopped"
    assert rec.check_wire_format() > 20


def test_the_node_is_in_the_ros2_node_graph(loopback: dict[str, str], tmp_path: Path) -> None:
    """As ``rmw_cyclonedds_cpp`` does, the node's participant says it is a ROS 2 context (user data
    ``enclave=/;``) and publishes on ``ros_discovery_info`` (transient local: a late reader gets it) its node name
    with the GUIDs of its readers and writers, as DDS discovery sees them, in the layout of the distribution
    asked for (here Humble: 24-byte Gids). This is what ``ros2 node list`` reads."""
    from cyclonedds.builtin import (
        BuiltinDataReader,
        BuiltinTopicDcpsParticipant,
        BuiltinTopicDcpsPublication,
        BuiltinTopicDcpsSubscription,
    )
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from boundtrack.integrations.ros2.dds import DISCOVERY_TOPIC, discovery_qos

    domain = 104
    params = tmp_path / "node.yaml"
    params.write_text("boundtrack:\n  ros__parameters:\n    node_name: tracker\n    ros_distro: humble\n")
    node = start(["ros2", "node", "--params", str(params), "--domain-id", str(domain)], loopback)
    try:
        with Bus(domain) as bus:
            _, _, info_t = msgs.discovery_types("humble")
            graph = DataReader(bus.participant, Topic(bus.participant, DISCOVERY_TOPIC, info_t, qos=discovery_qos()),
                               qos=discovery_qos())
            found: list[Any] = []
            end = time.monotonic() + 30
            while not found:
                assert time.monotonic() < end, "no ros_discovery_info from the node in 30 s"
                found = take(graph)
                time.sleep(0.05)
            info = found[-1]
            assert len(info.gid.data) == 24 and bytes(info.gid.data[16:]) == bytes(8)
            guid = bytes(info.gid.data[:16])
            [entry] = info.node_entities_info_seq
            assert (entry.node_namespace, entry.node_name) == ("/", "tracker")

            def endpoints(topic: Any) -> dict[str, bytes]:
                got: dict[str, bytes] = {}
                reader = BuiltinDataReader(bus.participant, topic)
                while time.monotonic() < end and len(got) < 3:
                    got.update({s.topic_name: s.key.bytes for s in take(reader, 64)
                                if s.participant_key.bytes == guid})
                    time.sleep(0.05)
                return got

            writers, readers = endpoints(BuiltinTopicDcpsPublication), endpoints(BuiltinTopicDcpsSubscription)
            assert set(writers) == {"rt/cmd_vel", "rt/boundtrack/reference", "rt/boundtrack/status",
                                    DISCOVERY_TOPIC}
            assert set(readers) == {"rt/odom", "rt/plan"}
            assert sorted(bytes(g.data[:16]) for g in entry.writer_gid_seq) == sorted(
                v for k, v in writers.items() if k != DISCOVERY_TOPIC)  # the graph's own writer is not listed
            assert sorted(bytes(g.data[:16]) for g in entry.reader_gid_seq) == sorted(readers.values())
            participants = [s for s in take(BuiltinDataReader(bus.participant, BuiltinTopicDcpsParticipant), 64)
                            if s.key.bytes == guid]
            assert participants and participants[0].qos[Policy.Userdata].data == b"enclave=/;"
        code, err = stop(node)
        assert code == 0, err
    finally:
        if node.poll() is None:
            node.kill()
