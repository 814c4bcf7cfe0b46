"""``boundtrack ros2 node``: a controller of boundtrack as a ROS 2 node on Cyclone DDS (extra ``ros2``).

The node subscribes ``/odom`` (``nav_msgs/msg/Odometry``) and ``/plan`` (``nav_msgs/msg/Path``) and publishes,
once per sample time T0, ``/cmd_vel`` (``geometry_msgs/msg/Twist``, or ``TwistStamped`` with
``cmd_vel_stamped``), the reference point it tracks (``geometry_msgs/msg/PoseStamped`` on
``/boundtrack/reference``) and its status (``std_msgs/msg/String``, one JSON object, on ``/boundtrack/status``).
The command is the controller's :meth:`step` for the latest odometry, as in :func:`boundtrack.sim.simulate`:
this module moves messages, the numerics are the library's.

Timing. Commands come from a T0 timer. When the odometry arrives at the controller's rate (its period within
:data:`LOCK_TOLERANCE` of T0), the timer locks onto it: a command is computed as soon as a new odometry
message arrives, so no command waits up to a period on a pose that is already there, and the timer is only
a watchdog (``1 + LOCK_TOLERANCE`` periods); odometry that comes early (jitter) is answered at once too.
The sample index of a plan follows the odometry while locked (one message, one sample; a watchdog command repeats
the sample whose odometry is late), and the wall clock since the plan's first command otherwise or when the two
part by more than a sample: a late robot or node never slows the reference down for long.

Safety. No plan, no odometry, odometry older than ``odom_timeout`` (s, measured from its arrival on this
node's clock), odometry in another frame, a refused plan: the command is zero (V = W = 0), and the status says
why. On shutdown (:meth:`TrackingNode.close`) a last zero command is sent and acknowledged.
"""

from __future__ import annotations

import json
import math
import re
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

from boundtrack.control.base import Controller
from boundtrack.core.params import Limits, check_positive
from boundtrack.core.path import CORNER_TOLERANCE
from boundtrack.integrations.ros2 import msgs
from boundtrack.integrations.ros2.dds import Bus, dds_topic, ros_distro, take
from boundtrack.integrations.ros2.plan import Plan, PlanRefused, reference_from_plan

#: Relative tolerance on the odometry's period within which the timer locks onto it.
LOCK_TOLERANCE = 0.25
#: Weight of the newest odometry interval in the running estimate of its period.
_PERIOD_WEIGHT = 0.2
#: Seconds to wait for the readers of the last zero command to acknowledge it.
FINAL_ACK_TIMEOUT = 1.0
_NODE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")  # rcl's node-name rule
_DISTRO = re.compile(r"[a-z]+")


@dataclass(frozen=True)
class NodeOptions:
    """The node's own parameters (beside the run specification's ``sample_time``, ``controller``, ``limits``).

    ``odom_timeout``: s after the latest odometry's arrival at which the command becomes zero.
    ``cmd_vel_stamped``: publish ``TwistStamped`` (Nav2 on Jazzy) instead of ``Twist``.
    ``frame_id``: the frame of the odometry's pose and of every plan (REP 105's ``odom``).
    ``base_frame_id``: the frame of a ``TwistStamped`` command (the robot's).
    ``corners``, ``corner_tolerance`` (m): how a plan without stamps is timed, as a ``path`` reference
    (:func:`boundtrack.core.path.from_path`: corners blended within the tolerance, or stop and turn in place).
    ``*_topic``: the ROS 2 topic names.
    ``node_name``: the ROS 2 node's name in the node graph (``ros2 node list`` shows ``/boundtrack``).
    ``ros_distro``: the ROS 2 distribution of the robot (``humble``, ``jazzy``, ...), for the node-graph
    message's layout; ``auto``: ``$ROS_DISTRO``, else ``jazzy``.
    """

    odom_timeout: float = 0.5
    cmd_vel_stamped: bool = False
    frame_id: str = "odom"
    base_frame_id: str = "base_link"
    corners: str = "blend"
    corner_tolerance: float = CORNER_TOLERANCE
    odom_topic: str = "/odom"
    plan_topic: str = "/plan"
    cmd_vel_topic: str = "/cmd_vel"
    reference_topic: str = "/boundtrack/reference"
    status_topic: str = "/boundtrack/status"
    node_name: str = "boundtrack"
    ros_distro: str = "auto"

    def __post_init__(self) -> None:
        if isinstance(self.odom_timeout, bool) or not isinstance(self.odom_timeout, (int, float)):
            raise ValueError(f"odom_timeout: expected seconds > 0, got {self.odom_timeout!r}")
        check_positive("odom_timeout", float(self.odom_timeout))
        if self.corners not in ("blend", "stop"):
            raise ValueError(f"corners: expected blend or stop, got {self.corners!r}")
        if isinstance(self.corner_tolerance, bool) or not isinstance(self.corner_tolerance, (int, float)):
            raise ValueError(f"corner_tolerance: expected metres > 0, got {self.corner_tolerance!r}")
        check_positive("corner_tolerance", float(self.corner_tolerance))
        if not isinstance(self.node_name, str) or not _NODE_NAME.fullmatch(self.node_name):
            raise ValueError(f"node_name: expected a ROS 2 node name (letters, digits, _; not starting with a "
                             f"digit), got {self.node_name!r}")
        if not isinstance(self.ros_distro, str) or not _DISTRO.fullmatch(self.ros_distro):
            raise ValueError(f"ros_distro: expected auto or a distribution's name (humble, jazzy, ...), "
                             f"got {self.ros_distro!r}")
        if not isinstance(self.cmd_vel_stamped, bool):
            raise ValueError(f"cmd_vel_stamped: expected true or false, got {self.cmd_vel_stamped!r}")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name.endswith("_topic"):
                if not isinstance(value, str):
                    raise ValueError(f"{f.name}: expected a topic name, got {value!r}")
                try:
                    dds_topic(value)
                except ValueError as exc:
                    raise ValueError(f"{f.name}: {str(exc).partition(': ')[2]}") from None
            elif f.name.endswith("frame_id") and (not isinstance(value, str) or not value.strip()):
                raise ValueError(f"{f.name}: expected a frame name, got {value!r}")

    @classmethod
    def names(cls) -> list[str]:
        """The option names, in order."""
        return [f.name for f in fields(cls)]


def stamp_now(clock: Callable[[], int] = time.time_ns) -> msgs.Time:
    """The wall-clock time as ``builtin_interfaces/Time`` (ROS 2's system time)."""
    return msgs.Time.from_ns(clock())


@dataclass
class _Odom:
    pose: tuple[float, float, float]
    frame: str
    arrival: float  # node clock, s


class TrackingNode:
    """The node: a controller, the limits it is judged against, T0, and :class:`NodeOptions` on one DDS bus.

    Parameters
    ----------
    controller : any :class:`~boundtrack.control.base.Controller` at ``sample_time`` (e.g. a run
        specification's ``build_controller()``).
    limits : the bounds of the commands and the robot limits a plan is checked against and a geometric plan is
        timed within (:func:`boundtrack.core.path.from_path`).
    sample_time : T0, s.
    options : topics, frames, ``odom_timeout``.
    domain_id : the DDS domain (ROS 2's ``ROS_DOMAIN_ID``).
    clock : the node's monotonic clock, s.

    :meth:`spin` runs the loop in the calling thread until :meth:`stop`; :meth:`close` sends the last zero
    command. Readers' callbacks run in Cyclone's threads and only store what arrived.
    """

    def __init__(self, controller: Controller, limits: Limits, sample_time: float, options: NodeOptions, *,
                 domain_id: int, clock: Callable[[], float] = time.monotonic) -> None:
        self.controller = controller
        self.limits = limits
        self.sample_time = check_positive("sample_time", sample_time)
        self.options = options
        self.clock = clock
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._odom: _Odom | None = None
        self._odom_fresh = False
        self._odom_period: float | None = None
        self._raw_plan: Any = None
        self._plan: Plan | None = None
        self._plan_note: str = "no plan yet"
        self._anchor: float | None = None
        self._n: int | None = None
        self._need_reset = True
        self._last_send = -math.inf
        self._last_by_odom = False
        self.ticks = 0
        #: Odometry messages ignored because their pose is not finite.
        self.odom_rejected = 0
        o = options
        self.bus = Bus(domain_id)
        self._cmd_type = msgs.TwistStamped if o.cmd_vel_stamped else msgs.Twist
        self.cmd_writer = self.bus.writer(o.cmd_vel_topic, self._cmd_type)
        self.reference_writer = self.bus.writer(o.reference_topic, msgs.PoseStamped)
        self.status_writer = self.bus.writer(o.status_topic, msgs.String)
        self.odom_reader = self.bus.reader(o.odom_topic, msgs.Odometry, self._on_odom)
        self.plan_reader = self.bus.reader(o.plan_topic, msgs.Path, self._on_plan)
        self.bus.announce(o.node_name, ros_distro(o.ros_distro))

    # -- readers (Cyclone's threads) -------------------------------------------------------------------
    def _on_odom(self, reader: Any) -> None:
        samples = take(reader)
        if not samples:
            return
        m = samples[-1]
        now = self.clock()
        p = m.pose.pose
        pose = (float(p.position.x), float(p.position.y), float(p.orientation.yaw()))
        if not all(math.isfinite(c) for c in pose):  # never a command from it: counted, and it ages out
            with self._lock:
                self.odom_rejected += 1
            return
        with self._lock:
            prev = self._odom
            if prev is not None:
                dt = now - prev.arrival
                est = self._odom_period
                self._odom_period = dt if est is None else est + _PERIOD_WEIGHT * (dt - est)
            self._odom = _Odom(pose, m.header.frame_id, now)
            self._odom_fresh = True
        self._wake.set()

    def _on_plan(self, reader: Any) -> None:
        samples = take(reader)
        if samples:
            with self._lock:
                self._raw_plan = samples[-1]
            self._wake.set()

    # -- the loop --------------------------------------------------------------------------------------
    def _locked(self, now: float) -> bool:
        odom, period, t0 = self._odom, self._odom_period, self.sample_time
        return (odom is not None and period is not None and abs(period - t0) <= LOCK_TOLERANCE * t0
                and now - odom.arrival <= (1.0 + 2 * LOCK_TOLERANCE) * t0)

    def _deadline(self, now: float) -> float:
        """When the next command is due without new odometry: the period (or the watchdog when locked), or the
        moment the odometry turns ``odom_timeout`` old, whichever is first."""
        t0 = self.sample_time
        due = self._last_send + (t0 * (1.0 + LOCK_TOLERANCE) if self._locked(now) else t0)
        odom = self._odom
        if odom is not None:
            expiry = odom.arrival + self.options.odom_timeout + 1e-4
            if self._last_send < expiry:  # no command since the odometry expired: one is due then
                due = min(due, expiry)
        return due

    def stop(self) -> None:
        """Make :meth:`spin` return (from any thread or a signal handler)."""
        self._stop.set()
        self._wake.set()

    def spin(self, until: Callable[[], bool] | None = None) -> None:
        """Run the loop until :meth:`stop` (or ``until()`` is true after a command)."""
        while not self._stop.is_set():
            now = self.clock()
            with self._lock:
                deadline = self._deadline(now)
            if now < deadline:
                self._wake.wait(deadline - now)
            self._wake.clear()
            if self._stop.is_set():
                break
            self._take_plan()
            now = self.clock()
            with self._lock:
                fresh = self._odom_fresh
                by_odom = fresh and self._locked(now)
                due = by_odom or now >= self._deadline(now) - 1e-6
            if due:
                self.tick(now, by_odom=by_odom)
                if until is not None and until():
                    break

    def _take_plan(self) -> None:
        with self._lock:
            raw, self._raw_plan = self._raw_plan, None
        if raw is None:
            return
        odom, o = self._odom, self.options
        try:
            plan = reference_from_plan(raw, o.frame_id, self.sample_time, self.limits, corners=o.corners,
                                       corner_tolerance=float(o.corner_tolerance),
                                       start_heading=None if odom is None else odom.pose[2])
        except PlanRefused as exc:
            self._plan, self._plan_note = None, f"refused: {exc}"
            self._publish_status({"state": "plan_refused", "plan": self._plan_note, "v": 0.0, "w": 0.0})
            return
        self._plan, self._anchor, self._n, self._need_reset = plan, None, None, True
        kind = "timed by its stamps" if plan.timed else (
            f"a path, timed within the limits, within {plan.deviation:.3f} m of its poses")
        note = f"accepted: {plan.poses} poses, {len(plan.reference)} samples, {kind}"
        if plan.exceeds is not None:
            note += f"; asks more than the limits ({plan.exceeds}): tracked with bounded commands"
        self._plan_note = note

    def _sample(self, now: float, by_odom: bool) -> int:
        """The plan's sample index for a command at ``now`` (module docstring, "Timing").

        Locked onto the odometry, each new odometry message is the next sample and a watchdog command repeats
        the sample whose odometry is late; the wall clock since the plan's first command takes over when the
        two differ by more than a sample, and whenever the timer runs on its own.
        """
        t0, prev = self.sample_time, self._n
        if prev is None or self._anchor is None:
            self._anchor, n = now, 0
        else:
            wall = (now - self._anchor) / t0
            if by_odom:
                n = prev + 1 if abs(prev + 1 - wall) <= 1.0 else int(round(wall))
            elif self._last_by_odom and now - self._last_send < (1.0 + 2 * LOCK_TOLERANCE) * t0:
                n = prev
            else:
                n = int(round(wall))
            n = max(n, prev)
        self._n = n
        return n

    def tick(self, now: float, *, by_odom: bool = False) -> tuple[float, float]:
        """One command, with the reference point and the status; returns ``(v, w)`` sent (m/s, rad/s)."""
        with self._lock:
            odom = self._odom
            self._odom_fresh = False
        plan = self._plan
        status: dict[str, Any] = {"plan": self._plan_note}
        age = None if odom is None else now - odom.arrival
        v = w = 0.0
        n = None
        if plan is None:
            status["state"] = "plan_refused" if self._plan_note.startswith("refused") else "no_plan"
        elif odom is None:
            status["state"] = "no_odom"
        elif age is not None and age > self.options.odom_timeout:
            status["state"] = "odom_timeout"
        elif odom.frame != self.options.frame_id:
            status["state"] = "odom_frame"
            status["message"] = f"odometry in frame {odom.frame!r}, expected {self.options.frame_id!r}"
        else:
            if self._need_reset:
                self.controller.reset()  # the robot was sent zero: it starts from rest
                self._need_reset = False
            n = self._sample(now, by_odom)
            cmd = self.controller.step(odom.pose, plan.reference, n)
            v, w = float(cmd.v), float(cmd.w)
            ref = plan.reference.state(n)
            status.update(state="tracking" if n < len(plan.reference) else "holding", n=n, constraint=cmd.status,
                          pose=list(odom.pose), reference=[ref.x, ref.y, ref.theta],
                          error=math.hypot(ref.x - odom.pose[0], ref.y - odom.pose[1]))
            if plan.exceeds is not None:
                status["exceeds"] = str(plan.exceeds)
            self._publish_reference(ref.x, ref.y, ref.theta)
        if n is None:
            self._need_reset = True
        self._publish_cmd(v, w)
        sent = self.clock()
        self._last_send, self._last_by_odom = now, by_odom
        self.ticks += 1
        # latency: odometry arrival -> command written, s (only for a command the odometry triggered)
        if self.odom_rejected:
            status["odom_rejected"] = self.odom_rejected
        status.update(v=v, w=w, odom_age=age,
                      latency=sent - odom.arrival if (odom is not None and by_odom) else None)
        self._publish_status(status)
        return v, w

    # -- writers ---------------------------------------------------------------------------------------
    def _publish_cmd(self, v: float, w: float) -> None:
        tw = msgs.twist(v, w)
        if self.options.cmd_vel_stamped:
            self.cmd_writer.write(msgs.TwistStamped(msgs.Header(stamp_now(), self.options.base_frame_id), tw))
        else:
            self.cmd_writer.write(tw)

    def _publish_reference(self, x: float, y: float, theta: float) -> None:
        self.reference_writer.write(msgs.PoseStamped(msgs.Header(stamp_now(), self.options.frame_id),
                                                     msgs.planar_pose(x, y, theta)))

    def _publish_status(self, status: dict[str, Any]) -> None:
        self.status_writer.write(msgs.String(json.dumps(status, separators=(",", ":"))))

    def close(self) -> None:
        """Send the last zero command and a ``stopped`` status; wait (at most :data:`FINAL_ACK_TIMEOUT` s in all)
        for the readers to acknowledge them; then leave the DDS domain (:meth:`Bus.close`)."""
        self._publish_cmd(0.0, 0.0)
        self._publish_status({"state": "stopped", "v": 0.0, "w": 0.0, "plan": self._plan_note})
        from cyclonedds.util import duration

        end = time.monotonic() + FINAL_ACK_TIMEOUT
        for writer in (self.cmd_writer, self.status_writer):  # a reader that died never acknowledges: bounded
            left = max(0.0, end - time.monotonic())
            try:
                writer.wait_for_acks(duration(seconds=left))
            except Exception:  # noqa: BLE001  (an unacknowledged last message must not hide the exit)
                pass
        self.bus.close()
