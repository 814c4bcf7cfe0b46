"""Pure pursuit for a unicycle on a time-parameterized reference (Coulter 1992), with the limits applied."""

from __future__ import annotations

import math
from dataclasses import dataclass

from boundtrack.baselines._common import PathLength, check_limit_mode, check_pose, check_reference, enforce
from boundtrack.control.base import Command, Pose
from boundtrack.core.params import Limits, check_finite, check_positive
from boundtrack.core.reference import Reference

#: Below this chord (m) to the goal point the arc is undefined: the robot is on it, drive straight.
CHORD_EPS = 1e-9
#: |phi| is capped below pi (rad) so that the arc length to a goal straight behind stays finite.
PHI_CAP = math.pi - 1e-3


@dataclass(frozen=True, slots=True)
class PurePursuitParams:
    """``lookahead_time`` (s, > 0): the goal is the reference point that far ahead in *time*;
    ``speed_gain`` (dimensionless, >= 0): how strongly the speed corrects the along-track error.
    """

    lookahead_time: float = 1.0
    speed_gain: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "lookahead_time", check_positive("lookahead_time", self.lookahead_time))
        g = check_finite("speed_gain", self.speed_gain)
        if g < 0:
            raise ValueError(f"speed_gain: must be >= 0, got {g}")
        object.__setattr__(self, "speed_gain", g)


class PurePursuitController:
    """Pure pursuit of the point ``L = round(lookahead_time / T0)`` samples ahead on the reference.

    With the goal ``g = pd(n + L)`` in the robot frame ``(g_x, g_y)``, chord ``c = |g|`` and bearing
    ``phi = atan2(g_y, g_x)``, the arc tangent to the robot heading through the goal has (Coulter 1992)::

        kappa = 2 g_y / c^2            (1/m)
        s_arc = c phi / sin(phi)       (m, arc length to the goal; |phi| capped at pi - 1e-3)

    The reference is time-parameterized, so the speed must also keep up with it: with ``s_ref`` the reference's
    own path length from pd(n) to pd(n + L)::

        v = max(0, s_ref / t_L + speed_gain (s_arc - s_ref) / t_L),     w = kappa v,    t_L = L T0

    On a circle with the robot on it this is ``v = v_r``, ``w = v_r / R``: zero error. Pure pursuit only drives
    forwards (v >= 0). The limits are then applied by ``limit_mode``: ``scale`` (default: v and w divided by the
    same factor, which keeps the pursued arc, as regulated pure pursuit does) or ``clip`` (per axis).
    ``kv``/``kw`` of the :class:`~boundtrack.control.base.Command` are NaN.

    Source: R. C. Coulter, "Implementation of the pure pursuit path tracking algorithm", Carnegie Mellon
    University, CMU-RI-TR-92-01, 1992; the speed regulation on a timed reference is our addition [choice],
    in the spirit of S. Macenski et al., "Regulated pure pursuit for robot path tracking", Autonomous
    Robots 47, 2023.

    Parameters
    ----------
    limits : bounds (m/s, rad/s); None sends the law's output as is.
    sample_time : T0, s.
    params : :class:`PurePursuitParams`.
    limit_mode : ``scale`` or ``clip``.
    """

    def __init__(self, limits: Limits | None, sample_time: float, *,
                 params: PurePursuitParams = PurePursuitParams(), limit_mode: str = "scale",
                 name: str = "pure-pursuit") -> None:
        self.limits = limits
        self.sample_time = check_positive("sample_time", sample_time)
        self.params = params
        self.limit_mode = check_limit_mode(limit_mode)
        self.name = name
        self.lookahead = max(1, int(round(params.lookahead_time / self.sample_time)))
        self._length = PathLength()

    def reset(self) -> None:
        """Forget the cached path length of the last reference."""
        self._length = PathLength()

    def _path_length(self, reference: Reference, n0: int, n1: int) -> float:
        """Reference path length from sample n0 to n1 (m), the last step extended past the end."""
        return self._length.between(reference, n0, n1)

    def law(self, pose: Pose, reference: Reference, n: int) -> tuple[float, float]:
        """The unconstrained pure-pursuit command ``(v m/s, w rad/s)`` at sample n."""
        x, y, th = check_pose(pose)
        m = n + self.lookahead
        gx_w, gy_w = reference.point(m)
        dx, dy = gx_w - x, gy_w - y
        c, s = math.cos(th), math.sin(th)
        gx, gy = c * dx + s * dy, -s * dx + c * dy
        chord = math.hypot(gx, gy)
        t_l = self.lookahead * self.sample_time
        s_ref = self._path_length(reference, n, m)
        if chord < CHORD_EPS:
            return s_ref / t_l, 0.0
        phi = min(max(math.atan2(gy, gx), -PHI_CAP), PHI_CAP)
        s_arc = chord if abs(phi) < 1e-9 else chord * phi / math.sin(phi)
        kappa = 2.0 * gy / (chord * chord)
        v = max(0.0, (s_ref + self.params.speed_gain * (s_arc - s_ref)) / t_l)
        return v, kappa * v

    def warmup(self) -> None:
        """Nothing to build ahead of the first sample."""

    def step(self, pose: Pose, reference: Reference, n: int) -> Command:
        """Command for sample ``n`` with the robot at ``pose`` (x m, y m, theta rad)."""
        check_reference(reference, self.sample_time)
        v, w = self.law(pose, reference, int(n))
        return enforce(v, w, self.limits, self.limit_mode)
