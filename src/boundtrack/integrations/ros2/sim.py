"""``boundtrack ros2 sim``: one of boundtrack's plants as a ROS 2 robot on Cyclone DDS (extra ``ros2``).

Every T0 (its own timer, in real time) the robot applies the latest ``/cmd_vel`` it received for one sample
(:func:`boundtrack.sim.make_plant`'s ``step``) and publishes ``/odom`` (``nav_msgs/msg/Odometry``: pose in
``frame_id``, the applied twist in ``base_frame_id``). A command older than ``cmd_timeout`` s is treated as
zero, as a robot base's watchdog does. Optionally it publishes a plan once a ``/plan`` reader has matched
(:meth:`SimRobot.publish_plan`), so the whole loop of ``boundtrack ros2 node`` runs across processes.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

from boundtrack.core.params import check_positive
from boundtrack.core.reference import Reference
from boundtrack.integrations.ros2 import msgs
from boundtrack.integrations.ros2.dds import Bus, take
from boundtrack.integrations.ros2.node import NodeOptions, stamp_now
from boundtrack.sim.plants import Plant


def plan_message(reference: Reference, frame_id: str, start_ns: int) -> msgs.Path:
    """``reference`` as a timed ``nav_msgs/Path``: pose n stamped ``start_ns + round(t(n) - t(0)) ns``."""
    t = reference.t - reference.t[0]
    poses = [msgs.PoseStamped(msgs.Header(msgs.Time.from_ns(start_ns + int(round(float(tn) * 1e9))), frame_id),
                              msgs.planar_pose(x, y, th))
             for tn, (x, y), th in zip(t.tolist(), reference.xy.tolist(), reference.theta.tolist(), strict=True)]
    return msgs.Path(msgs.Header(msgs.Time.from_ns(start_ns), frame_id), poses)  # type: ignore[arg-type]


class SimRobot:
    """A simulated robot: ``plant`` from pose ``start`` (x m, y m, theta rad), driven by ``/cmd_vel``.

    ``options``: the node's topics and frames (``cmd_vel_stamped`` decides the command's type).
    :meth:`spin` steps it every T0 until :meth:`stop`.
    """

    def __init__(self, plant: Plant, start: tuple[float, float, float], options: NodeOptions, *, domain_id: int,
                 cmd_timeout: float = 0.5, clock: Callable[[], float] = time.monotonic) -> None:
        self.plant = plant
        self.sample_time = plant.sample_time
        self.options = options
        self.cmd_timeout = check_positive("cmd_timeout", cmd_timeout)
        self.clock = clock
        self.state = plant.initial(start)
        self.steps = 0
        self._cmd: tuple[float, float, float] | None = None  # v, w, arrival
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.bus = Bus(domain_id)
        self.odom_writer = self.bus.writer(options.odom_topic, msgs.Odometry)
        self.plan_writer = self.bus.writer(options.plan_topic, msgs.Path)
        cmd_type = msgs.TwistStamped if options.cmd_vel_stamped else msgs.Twist
        self.cmd_reader = self.bus.reader(options.cmd_vel_topic, cmd_type, self._on_cmd)
        self._applied = (0.0, 0.0)

    def _on_cmd(self, reader: Any) -> None:
        samples = take(reader)
        if samples:
            m = samples[-1]
            tw = m.twist if self.options.cmd_vel_stamped else m
            with self._lock:
                self._cmd = (float(tw.linear.x), float(tw.angular.z), self.clock())

    def command(self, now: float) -> tuple[float, float]:
        """The command applied over the next sample: the latest received, zero if none or older than
        ``cmd_timeout``."""
        with self._lock:
            cmd = self._cmd
        if cmd is None or now - cmd[2] > self.cmd_timeout:
            return 0.0, 0.0
        return cmd[0], cmd[1]

    def publish_odom(self) -> None:
        """The current pose and the twist applied over the last sample as ``/odom``."""
        x, y, th = self.state[0], self.state[1], self.state[2]
        o = self.options
        v, w = self._applied
        self.odom_writer.write(msgs.Odometry(
            msgs.Header(stamp_now(), o.frame_id), o.base_frame_id,
            msgs.PoseWithCovariance(msgs.planar_pose(x, y, th)),
            msgs.TwistWithCovariance(msgs.twist(v, w))))

    def wait_for_plan_reader(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s for a reader of ``/plan`` to match; True if one did."""
        end = self.clock() + timeout
        while not self._stop.is_set():
            if self.plan_writer.get_matched_subscriptions():
                return True
            if self.clock() >= end:
                return False
            time.sleep(0.02)
        return False

    def publish_plan(self, reference: Reference) -> None:
        """``reference`` as a timed ``/plan`` (:func:`plan_message`, stamped from now)."""
        self.plan_writer.write(plan_message(reference, self.options.frame_id, time.time_ns()))

    def stop(self) -> None:
        """Make :meth:`spin` return."""
        self._stop.set()

    def close(self) -> None:
        """Leave the DDS domain (:meth:`Bus.close`)."""
        self.bus.close()

    def spin(self, on_step: Callable[[SimRobot], None] | None = None) -> None:
        """Publish the start pose, then step every T0 (on an absolute schedule) until :meth:`stop`."""
        t0 = self.sample_time
        self.publish_odom()
        nxt = self.clock() + t0
        while not self._stop.is_set():
            delay = nxt - self.clock()
            if delay > 0 and self._stop.wait(delay):
                break
            now = self.clock()
            v, w = self.command(now)
            self.state = self.plant.step(self.state, v, w)
            self._applied = (v, w)
            self.steps += 1
            self.publish_odom()
            if on_step is not None:
                on_step(self)
            nxt += t0
            if nxt < now:  # fell behind by more than a period: restart the schedule, never burst
                nxt = now + t0
