"""Benchmark of ``boundtrack ros2 node``: /odom received -> /cmd_vel sent, at 50 Hz over loopback DDS.

The node runs as its own process (T0 = 0.02 s, the paper's bounds, the constrained controller) with Cyclone on
127.0.0.1 only (``loopback_config``). This process is the robot: it sends paper-4.4-nlp's reference as a
stamped /plan, then every 20 ms integrates the arc plant with the latest /cmd_vel and publishes /odom.
Two numbers per sample:

* **in the node**: odometry arrival (its reader's callback) -> command written, as the node reports it in
  ``/boundtrack/status`` (``latency``);
* **round trip**: /odom written here -> the answering /cmd_vel received here (two DDS hops and both processes'
  scheduling: an upper bound of the first).

Targets (2 cores, 50 Hz): median <= 2 ms, p99 <= 10 ms. ``python benchmarks/bench_ros2.py [SECONDS]``.
"""

from __future__ import annotations

import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from boundtrack.integrations.ros2 import msgs
from boundtrack.integrations.ros2.dds import Bus, loopback_config, take
from boundtrack.integrations.ros2.sim import plan_message
from boundtrack.sim.plants import make_plant
from boundtrack.spec import load_spec

T0 = 0.02
SECONDS = 30.0
WARMUP = 2.0  # s of the run left out (the node locks onto the odometry's phase)
DOMAIN = 211


def measure(seconds: float = SECONDS) -> dict[str, np.ndarray]:
    """Latencies (s) of every sample after the warm-up: ``node`` and ``round_trip``."""
    env = {**os.environ, "CYCLONEDDS_URI": loopback_config()}
    os.environ["CYCLONEDDS_URI"] = env["CYCLONEDDS_URI"]  # this process too
    with tempfile.TemporaryDirectory() as tmp:
        params = Path(tmp) / "node.yaml"
        params.write_text(f"boundtrack:\n  ros__parameters:\n    sample_time: {T0}\n")
        node = subprocess.Popen([sys.executable, "-m", "boundtrack", "ros2", "node", "--params", str(params),
                                 "--domain-id", str(DOMAIN)], env=env, stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            assert node.stderr is not None
            said = ""
            while "ready" not in said:  # a first run may say first that it compiles the solver
                line = node.stderr.readline()
                if not line:
                    raise RuntimeError(f"the node did not start: {said}")
                said += line
            return _drive(seconds)
        finally:
            node.send_signal(signal.SIGTERM)
            node.communicate(timeout=15)


def _drive(seconds: float) -> dict[str, np.ndarray]:
    with Bus(DOMAIN) as bus:
        return _drive_on(bus, seconds)


def _drive_on(bus: Bus, seconds: float) -> dict[str, np.ndarray]:
    lock = threading.Lock()
    cmds: list[tuple[float, float, float]] = []  # arrival, v, w
    node_lat: list[float] = []

    def on_cmd(reader) -> None:
        now = time.monotonic()
        for m in take(reader):
            with lock:
                cmds.append((now, m.linear.x, m.angular.z))

    def on_status(reader) -> None:
        for m in take(reader):
            s = json.loads(m.data)
            if s.get("latency") is not None and s.get("state") == "tracking":
                with lock:
                    node_lat.append(float(s["latency"]))

    bus.reader("/cmd_vel", msgs.Twist, on_cmd)
    bus.reader("/boundtrack/status", msgs.String, on_status)
    odom = bus.writer("/odom", msgs.Odometry)
    plan = bus.writer("/plan", msgs.Path)
    end = time.monotonic() + 30
    while not (plan.get_matched_subscriptions() and odom.get_matched_subscriptions()):
        if time.monotonic() > end:
            raise RuntimeError("the node's readers did not match in 30 s")
        time.sleep(0.02)
    spec = load_spec("paper-4.4-nlp")
    plant = make_plant("arc", T0)
    state = plant.initial((0.0, 0.0, 0.0))
    writes: list[float] = []
    t_start = time.monotonic()
    nxt = t_start
    sent_plan = False
    while True:
        now = time.monotonic()
        if now - t_start > seconds:
            break
        if not sent_plan and now - t_start > 0.5:
            plan.write(plan_message(spec.build_reference(), "odom", time.time_ns()))
            sent_plan = True
        with lock:
            v, w = (cmds[-1][1], cmds[-1][2]) if cmds else (0.0, 0.0)
        state = plant.step(state, v, w)
        message = msgs.Odometry(msgs.Header(msgs.Time.from_ns(time.time_ns()), "odom"), "base_link",
                                msgs.PoseWithCovariance(msgs.planar_pose(state[0], state[1], state[2])))
        writes.append(time.monotonic())  # before write(): Cyclone delivers on loopback inside the call
        odom.write(message)
        nxt += T0
        time.sleep(max(0.0, nxt - time.monotonic()))
    time.sleep(0.1)
    with lock:
        arrivals = np.array([c[0] for c in cmds])
        lat_node = np.array(node_lat)
    w = np.array(writes)
    # Round trip of write k: to the first command that arrives after it (an upper bound: when the node answers
    # only the next odometry, that answer is counted from write k)
    idx = np.searchsorted(arrivals, w)
    ok = (w > t_start + WARMUP) & (idx < arrivals.size)
    rt = arrivals[idx[ok]] - w[ok]
    late = int(np.sum(rt[:-1] >= np.diff(w[ok])))
    n_node = int(round(lat_node.size * (1 - WARMUP / seconds)))
    return {"round_trip": rt, "node": lat_node[-n_node:] if n_node else lat_node,
            "late": np.array([late]), "samples": np.array([int(np.sum(ok))])}


def markdown(res: dict[str, np.ndarray], seconds: float = SECONDS) -> str:
    def row(name: str, x: np.ndarray) -> str:
        ms = 1e3 * x
        return (f"| {name} | {x.size} | {np.median(ms):.3f} | {np.percentile(ms, 99):.3f} | {np.max(ms):.3f} |")

    lines = ["## ROS 2 node latency: /odom received -> /cmd_vel sent (50 Hz, loopback DDS)", "",
             f"Python {platform.python_version()}, cyclonedds {_version()}, {platform.machine()}, "
             f"{os.cpu_count()} CPUs; {seconds:g} s at T0 = {T0} s (the first {WARMUP:g} s left out), "
             "paper-4.4-nlp's reference as a stamped /plan, the robot (arc plant) in the benchmark's process.", "",
             "| latency | samples | median ms | p99 ms | max ms |", "|---|---|---|---|---|",
             row("in the node (odometry arrival -> command written)", res["node"]),
             row("round trip (/odom written -> /cmd_vel received)", res["round_trip"]), "",
             f"Odometry messages answered only after the next one was written: {int(res['late'][0])} of "
             f"{int(res['samples'][0])}. Targets: median <= 2 ms, p99 <= 10 ms (`python benchmarks/bench_ros2.py`)."]
    return "\n".join(lines)


def _version() -> str:
    from importlib.metadata import version

    return version("cyclonedds")


def main() -> str:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 and __name__ == "__main__" else SECONDS
    return markdown(measure(seconds), seconds)


if __name__ == "__main__":
    print(main())
