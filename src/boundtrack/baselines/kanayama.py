"""Kanayama's tracking law (Kanayama, Kimura, Miyazaki, Noguchi 1990) with the limits clipped or scaled."""

from __future__ import annotations

import math
from dataclasses import dataclass

from boundtrack.baselines._common import (
    check_limit_mode,
    check_pose,
    check_reference,
    enforce,
    reference_state,
    robot_frame_error,
)
from boundtrack.control.base import Command, Pose
from boundtrack.core.params import Limits, check_positive
from boundtrack.core.reference import Reference


@dataclass(frozen=True, slots=True)
class KanayamaGains:
    """Gains of Kanayama's law: ``kx`` (1/s), ``ky`` (1/m^2), ``kth`` (1/m), all > 0.

    Defaults are a moderate, critically damped choice for T0 = 0.1 s (``ky = kth^2 / 4``, Kanayama et al.'s
    damping condition); the comparison campaign tunes them (``boundtrack.experiments.compare``). The 1990 paper's
    own example used ``kx = 10, ky = 64, kth = 16`` for a 1 m/s robot.
    """

    kx: float = 1.0
    ky: float = 4.0
    kth: float = 4.0

    def __post_init__(self) -> None:
        for name in ("kx", "ky", "kth"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))


class KanayamaController:
    """Kanayama et al.'s stable tracking law, errors in the robot frame, feed-forward from the reference.

    With the error posture ``(e_x, e_y, e_th)`` of the reference in the robot frame
    (:func:`~boundtrack.baselines._common.robot_frame_error`) and the reference's velocities ``v_r, w_r``
    (Eqs. 13-14 of the paper)::

        v = v_r cos(e_th) + kx e_x
        w = w_r + v_r (ky e_y + kth sin(e_th))

    The limits are then enforced by ``limit_mode``: ``clip`` (each axis saturated: the textbook choice, what a
    motor driver does) or ``scale`` (v and w divided by the same factor, keeping the curvature).
    ``kv``/``kw`` of the returned :class:`~boundtrack.control.base.Command` are NaN.

    Source: Y. Kanayama, Y. Kimura, F. Miyazaki, T. Noguchi, "A stable tracking control method for an
    autonomous mobile robot", Proc. IEEE ICRA 1990, pp. 384-389.

    Parameters
    ----------
    limits : bounds |v| <= v_max (m/s), |w| <= w_max (rad/s); None sends the law's output as is.
    sample_time : T0, s (must equal the reference's).
    gains : :class:`KanayamaGains`.
    limit_mode : ``clip`` or ``scale``.
    """

    def __init__(self, limits: Limits | None, sample_time: float, *, gains: KanayamaGains = KanayamaGains(),
                 limit_mode: str = "clip", name: str | None = None) -> None:
        self.limits = limits
        self.sample_time = check_positive("sample_time", sample_time)
        self.gains = gains
        self.limit_mode = check_limit_mode(limit_mode)
        self.name = name if name is not None else f"kanayama-{limit_mode}"

    def reset(self) -> None:
        """Stateless law: nothing to forget."""

    def law(self, pose: Pose, reference: Reference, n: int) -> tuple[float, float]:
        """The unconstrained law ``(v m/s, w rad/s)`` at sample n."""
        x, y, th = check_pose(pose)
        xd, yd, thd, vr, wr = reference_state(reference, n)
        ex, ey, eth = robot_frame_error(x, y, th, xd, yd, thd)
        g = self.gains
        return vr * math.cos(eth) + g.kx * ex, wr + vr * (g.ky * ey + g.kth * math.sin(eth))

    def warmup(self) -> None:
        """Nothing to build ahead of the first sample."""

    def step(self, pose: Pose, reference: Reference, n: int) -> Command:
        """Command for sample ``n`` with the robot at ``pose`` (x m, y m, theta rad)."""
        check_reference(reference, self.sample_time)
        v, w = self.law(pose, reference, int(n))
        return enforce(v, w, self.limits, self.limit_mode)
