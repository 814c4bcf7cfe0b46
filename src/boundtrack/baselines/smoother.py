"""The velocity-smoother stage people put after a controller (Nav2's ``velocity_smoother``), with wheel speeds."""

from __future__ import annotations

import math

from boundtrack.control.base import Command, Controller, Pose, SampleOrder, Status
from boundtrack.core.limits import AT_REST, SampleSteps, pull_inside_wheels, rate_limit, wheel_scale
from boundtrack.core.params import Limits
from boundtrack.core.reference import Reference


def smooth(prev: tuple[float, float], v: float, w: float, limits: Limits, sample_time: float
           ) -> tuple[float, float, str | None]:
    """One command through the smoother's three stages, in this order:

    1. **clip** each axis to ``|V| <= v_max``, ``|W| <= w_max``;
    2. **rate-limit** each axis from the previous output ``prev``: ``|dV| <= a_max T0``, ``|dW| <= alpha_max T0``
       (Nav2's velocity smoother, open loop);
    3. **scale to the wheel-speed limit** ``|V +- W b/2| <= wheel_speed_max``: both divided by one factor (the
       curvature kept); if that scaling would break the deceleration limit of stage 2 (a turn-rate step while
       braking), the command is instead pulled back towards ``prev`` onto the wheel limit
       (:func:`~boundtrack.core.limits.pull_inside_wheels`), so the output is inside **every** limit.

    Returns ``(v, w, stage)``: ``stage`` names the last stage that changed the command (``"clip"``, ``"rate"``,
    ``"wheels"``) or is None. Limits not given are skipped.
    """
    lim = SampleSteps.of(limits, sample_time)
    v1 = min(max(v, -limits.v_max), limits.v_max)
    w1 = min(max(w, -limits.w_max), limits.w_max)
    stage = "clip" if (v1, w1) != (v, w) else None
    v2, w2 = rate_limit(prev[0], prev[1], v1, w1, lim.dv, lim.dw)
    if (v2, w2) != (v1, w1):
        stage = "rate"
    if math.isfinite(lim.u):
        v3, w3 = wheel_scale(v2, w2, lim.u, lim.half_track)
        if abs(v3 - prev[0]) > lim.dv or abs(w3 - prev[1]) > lim.dw:
            v3, w3 = pull_inside_wheels(prev[0], prev[1], v2, w2, lim.u, lim.half_track)
        if (v3, w3) != (v2, w2):
            stage = "wheels"
        v2, w2 = v3, w3
    return v2, w2, stage


class VelocitySmoother:
    """``inner``'s command passed through :func:`smooth` (clip, rate-limit, wheel scaling) before it is sent.

    What a Nav2 user gets from ``controller_server`` followed by ``velocity_smoother``: the controller never
    sees the limits the smoother enforces. The previous output starts at rest (:data:`AT_REST`) after
    :meth:`reset`. The returned :class:`~boundtrack.control.base.Command` keeps ``inner``'s law output
    (``v_cmd, w_cmd``) and gains; its status is ``inner``'s when the smoother left the command alone,
    ``clipped`` when a clip or the rate limit changed it, ``scaled`` when the wheel scaling did.

    Source: S. Macenski et al., Nav2 ``nav2_velocity_smoother`` (open-loop feedback mode); the wheel-speed stage
    is our addition [choice].

    Parameters
    ----------
    inner : the controller whose commands are smoothed (its sample time is the smoother's).
    limits : every limit (:class:`~boundtrack.core.params.Limits`; the ones not given are skipped).
    """

    def __init__(self, inner: Controller, limits: Limits) -> None:
        self.inner = inner
        self.robot_limits = limits
        self.limits = inner.limits
        self.name = inner.name
        self.sample_time = inner.sample_time
        self._order = SampleOrder()
        self._prev = AT_REST

    def reset(self) -> None:
        """Forget the previous output (back at rest) and reset ``inner``."""
        self._order.reset()
        self.inner.reset()
        self._prev = AT_REST

    def warmup(self) -> None:
        """Nothing to build ahead of the first sample."""

    def step(self, pose: Pose, reference: Reference, n: int) -> Command:
        """``inner``'s command for sample ``n``, smoothed."""
        self._order.check(reference, n)
        cmd = self.inner.step(pose, reference, n)
        v, w, stage = smooth(self._prev, cmd.v, cmd.w, self.robot_limits, self.sample_time)
        self._prev = (v, w)
        if stage is None:
            return cmd
        status = Status.SCALED if stage == "wheels" else Status.CLIPPED
        return Command(v, w, cmd.v_cmd, cmd.w_cmd, cmd.kv, cmd.kw, status)
