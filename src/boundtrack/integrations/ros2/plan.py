"""A ROS 2 ``nav_msgs/Path`` as a boundtrack reference (extra ``ros2``); pure conversion, no DDS.

* Pose stamps strictly increasing: a **timed** reference, ``t = stamp - first stamp`` (s), resampled at T0 by
  :func:`boundtrack.core.reference.from_samples` (heading from the orientations, or the direction of motion
  when they are all the same, e.g. left at the identity).
* Pose stamps all equal (all zero, or all the path's stamp, as planners leave them): a **geometric** path,
  timed as the fastest reference within the limits by :func:`boundtrack.core.path.from_path`.

Anything else is refused with :class:`PlanRefused` (one line: empty, non-finite, another frame, stamps that
go back). A timed plan that asks more than the limits is accepted; :attr:`Plan.exceeds` says where, and the
controller keeps its commands bounded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from boundtrack.core.params import Limits
from boundtrack.core.path import CORNER_TOLERANCE, TimedPath, from_path
from boundtrack.core.reference import LimitViolation, Reference, from_samples


class PlanRefused(ValueError):
    """A plan the node cannot track; the message says why (one line)."""


@dataclass(frozen=True)
class Plan:
    """An accepted plan: the reference at T0, whether it was timed by its stamps, and its first excess of the
    limits (None: within every limit)."""

    reference: Reference
    timed: bool
    poses: int
    exceeds: LimitViolation | None
    #: A geometric plan's largest distance from the polyline of its poses, m (None for a timed plan).
    deviation: float | None = None


def plan_arrays(path: object) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """``(stamps_ns (M,) int, xy (M, 2) m, quaternions (M, 4) xyzw, frames)`` of a ``nav_msgs/Path``."""
    poses = list(path.poses)  # type: ignore[attr-defined]
    stamps = np.array([p.header.stamp.sec * 1_000_000_000 + p.header.stamp.nanosec for p in poses], dtype=np.int64)
    xy = np.array([(p.pose.position.x, p.pose.position.y) for p in poses], dtype=float).reshape(-1, 2)
    quat = np.array([(p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z, p.pose.orientation.w)
                     for p in poses], dtype=float).reshape(-1, 4)
    return stamps, xy, quat, [p.header.frame_id for p in poses]


def reference_from_plan(path: object, frame_id: str, sample_time: float, limits: Limits, *,
                        corners: str = "blend", corner_tolerance: float = CORNER_TOLERANCE,
                        start_heading: float | None = None) -> Plan:
    """The reference of a ``nav_msgs/Path`` message at T0 = ``sample_time`` s (module docstring).

    ``frame_id``: the frame the plan must be in (the odometry's); a pose may leave its own frame empty.
    ``corners``, ``corner_tolerance`` (m), ``start_heading`` (rad, the robot's): how a geometric plan is timed
    (:func:`boundtrack.core.path.from_path`). Raises :class:`PlanRefused`.
    """
    frame = path.header.frame_id  # type: ignore[attr-defined]
    if frame != frame_id:
        raise PlanRefused(f"plan: in frame {frame!r}, expected {frame_id!r} (the odometry's; no tf here)")
    stamps, xy, quat, frames = plan_arrays(path)
    if xy.shape[0] < 2:
        raise PlanRefused(f"plan: needs at least 2 poses, got {xy.shape[0]}")
    other = next((f for f in frames if f not in ("", frame_id)), None)
    if other is not None:
        raise PlanRefused(f"plan: a pose in frame {other!r}, expected {frame_id!r}")
    bad = np.flatnonzero(~np.all(np.isfinite(np.hstack((xy, quat))), axis=1))
    if bad.size:
        raise PlanRefused(f"plan: pose {bad[0]} is not finite")
    yaw = np.arctan2(2.0 * (quat[:, 3] * quat[:, 2] + quat[:, 0] * quat[:, 1]),
                     1.0 - 2.0 * (quat[:, 1] ** 2 + quat[:, 2] ** 2))
    dt = np.diff(stamps)
    try:
        if np.all(dt == 0):
            timed: TimedPath = from_path(xy, sample_time, limits, corners=corners, corner_tolerance=corner_tolerance,
                                         start_heading=start_heading)
            return Plan(timed, False, xy.shape[0], None, timed.deviation)
        if np.all(dt > 0):
            same = bool(np.all(quat == quat[0]))
            ref = from_samples((stamps - stamps[0]) * 1e-9, xy, sample_time, theta=None if same else yaw)
            return Plan(ref, True, xy.shape[0], ref.first_violation(limits))
    except (ValueError, RuntimeError) as exc:
        raise PlanRefused(f"plan: {exc}") from None
    k = int(np.flatnonzero(dt <= 0)[0]) + 1
    raise PlanRefused(f"plan: pose stamps must all be equal (a path) or increase (a trajectory); pose {k} at "
                      f"{stamps[k] * 1e-9:.9f} s is not after pose {k - 1} at {stamps[k - 1] * 1e-9:.9f} s")

