"""The linear-algebra tracking law of Eqs. 10, 11 and 22, and the per-sample gain problem of Section 3.2.

Notation (docs/design.md), with ``s = 1 - kv`` and ``q = 1 - kw``::

    e = pd(n) - p(n),  d = pd(n+1) - pd(n)
    Delta(kv) = d + s e,    th_ez = atan2(Delta),    V = |Delta| / T0          (Eqs. 10-11)
    W = [a + q b] / T0                                                          (Eq. 11)

``a`` and ``b`` depend on the heading look-ahead:

* ``predict`` (default): ``a = wrap(th_ez1 - th_ez)``, ``b = wrap(th_ez - th)`` with th_ez1 the heading of
  ``Delta1 = (pd(n+2) - pd(n+1)) + s (pd(n+1) - p_hat(n+1))`` and ``p_hat(n+1) = p + T0 V (cos th, sin th)``;
  exact ``th_ez(n+1) - th(n+1) = kw (th_ez(n) - th(n))`` on the Euler model.
* ``previous``: causal, ``a = wrap(th_ez - th_ez_prev)``, ``b = wrap(th_ez_prev - th)``.
* ``same``: ``a = 0``, ``b = wrap(th_ez - th)``, a pure P law (ablation only).

Beyond the paper (``docs/speed-laws.md``), two options change V and the heading target:

* ``speed_law``: ``paper`` (Eq. 11, ``T0 V = |Delta|``) or ``projected`` (Eq. 7, ``T0 V = Delta . u`` with
  ``u = (cos th, sin th)``: slows down when the heading is wrong). ``r = T0 V`` is signed.
* ``direction``: ``forward`` (V in [0, v_max]) or ``reverse`` (V in [-v_max, v_max]). A sample driven
  backwards (``backward``, chosen per sample by :func:`choose_backward`) aims the robot's back along Delta: the
  heading target is ``th_ez + pi`` wherever it is compared with ``th`` (in ``b``), and the paper law's V is
  ``-|Delta| / T0``. ``a`` (a difference of two th_ez) is unchanged.

The scalar functions here are written on plain floats because they run once per sample in a control loop.
The exact solver (:mod:`boundtrack.solvers.exact`) compiles its own copy of :func:`angular_terms` into its numba
kernel (numba's disk cache only notices edits to the kernel's own file), and is tested to agree bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

from boundtrack.core.angles import TWO_PI
from boundtrack.core.params import (
    FEASIBILITY_RTOL,
    PAPER_KV_MIN,
    PAPER_KW_MIN,
    GainBounds,
    Limits,
    check_finite,
    check_positive,
)

HeadingLookahead = Literal["predict", "previous", "same"]
LOOKAHEADS: tuple[str, ...] = ("predict", "previous", "same")
SpeedLaw = Literal["paper", "projected"]
SPEED_LAWS: tuple[str, ...] = ("paper", "projected")
Direction = Literal["forward", "reverse"]
DIRECTIONS: tuple[str, ...] = ("forward", "reverse")

#: Hysteresis of the driving direction (rad): a sample switches to backwards when the reference direction is
#: more than pi/2 + REVERSE_BAND behind the heading, and back to forwards when it is less than pi/2 - REVERSE_BAND.
REVERSE_BAND = 0.35

#: Below this |Delta| (m) the heading is undefined; th_ez keeps the robot heading.
DELTA_EPS = 1e-12

_PI = math.pi


def angular_terms(
    s: float, x: float, y: float, th: float,
    x0: float, y0: float, x1: float, y1: float, x2: float, y2: float,
    mode: str, th_prev: float, law: str = "paper", backward: bool = False, heading_drift: float = 0.0,
) -> tuple[float, float, float, float]:
    """Return ``(a, b, r, th_ez)`` at ``s = 1 - kv``: W = (a + q b)/T0 and ``r = T0 V`` (m, signed).

    ``r`` is ``|Delta|`` (``law="paper"``; ``-|Delta|`` if ``backward``) or ``Delta . (cos th, sin th)``
    (``law="projected"``, Eq. 7). ``backward``: the heading target is th_ez + pi (see module docstring).
    ``th_prev`` is used by the ``previous`` mode only (pass th_ez of the previous sample). ``heading_drift``
    (rad per sample): the heading the robot will turn by itself during the step, beyond T0 W (a drift observer's
    estimate); ``a`` is reduced by it, so that ``T0 W = a + q b`` still reaches the law's heading.
    """
    dx = (x1 - x0) + s * (x0 - x)
    dy = (y1 - y0) + s * (y0 - y)
    h = math.hypot(dx, dy)
    if h >= DELTA_EPS:
        tez = math.atan2(dy, dx)
    else:
        tez = th + _PI if backward else th
    if law == "paper":
        r = -h if backward else h
    else:
        r = dx * math.cos(th) + dy * math.sin(th)
    tgt = tez + _PI if backward else tez  # the heading the robot is turned to
    if mode == "predict":
        px = x + r * math.cos(th)
        py = y + r * math.sin(th)
        ux = (x2 - x1) + s * (x1 - px)
        uy = (y2 - y1) + s * (y1 - py)
        tez1 = math.atan2(uy, ux) if math.hypot(ux, uy) >= DELTA_EPS else tez
        a = (tez1 - tez + _PI) % TWO_PI - _PI - heading_drift
        b = (tgt - th + _PI) % TWO_PI - _PI
    elif mode == "previous":
        a = (tez - th_prev + _PI) % TWO_PI - _PI - heading_drift
        b = ((th_prev + _PI if backward else th_prev) - th + _PI) % TWO_PI - _PI
    else:  # "same"
        a = 0.0 - heading_drift
        b = (tgt - th + _PI) % TWO_PI - _PI
    return a, b, r, tez


def choose_backward(
    x: float, y: float, th: float, x0: float, y0: float, x1: float, y1: float, s: float,
    backward_prev: bool | None,
) -> bool:
    """The driving direction of one sample when reversing is allowed: True drives backwards.

    Backwards when the reference's direction of travel ``atan2(d)``, ``d = pd(n+1) - pd(n)``, is behind the
    robot, ``|wrap(atan2(d) - th)| > pi/2``, with the hysteresis :data:`REVERSE_BAND`: the previous sample's
    direction ``backward_prev`` is kept while the angle is within ``pi/2 +- REVERSE_BAND`` (``None``: first
    sample, no band). Where the reference stands still (``|d| < DELTA_EPS``) the direction of ``Delta = d + s e``
    (at the given ``s``; the controller passes ``1 - kv_min``) decides, and ``|Delta| < DELTA_EPS`` keeps the
    previous direction (forwards on the first sample).

    The reference's travel, not Delta, decides because a robot that overshoots a corner sees Delta behind it for
    a while: reversing there drove whole stretches of a forward path backwards (tuning reference
    ``tune-random-04``: IAE 6.90 m s with Delta's direction, 4.11 with the travel's; docs/speed-laws.md).
    """
    dx = x1 - x0
    dy = y1 - y0
    if math.hypot(dx, dy) < DELTA_EPS:
        dx += s * (x0 - x)
        dy += s * (y0 - y)
        if math.hypot(dx, dy) < DELTA_EPS:
            return bool(backward_prev)
    off = abs((math.atan2(dy, dx) - th + _PI) % TWO_PI - _PI)
    if backward_prev is None:
        return off > 0.5 * _PI
    if backward_prev:
        return off > 0.5 * _PI - REVERSE_BAND
    return off > 0.5 * _PI + REVERSE_BAND


def _point(name: str, p: Any) -> tuple[float, float]:
    try:
        px, py = p
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a point (x, y), got {p!r}") from None
    return check_finite(f"{name}.x", px), check_finite(f"{name}.y", py)


@dataclass(frozen=True, slots=True)
class GainProblem:
    """The NLP of Section 3.2 at one sample (Eqs. 20-25)::

        minimise kv^2 + kw^2  s.t. V(kv) in [v_lo, v_max], |W(kv, kw)| <= w_max, kv in [kv_min, kv_max],
                                   kw in [kw_min, kw_max]

    with ``v_lo = 0`` (``direction="forward"``) or ``-v_max`` (``"reverse"``); see :attr:`v_range`. The optional
    robot limits (``docs/robot-limits-nlp.md``) add, from the command ``(v_prev, w_prev)`` sent at n-1::

        |V - v_prev| <= a_max T0,  |W - w_prev| <= alpha_max T0,  |V| + |W| track_width / 2 <= wheel_speed_max

    (the windows: :func:`boundtrack.solvers.exact.windows`).

    Parameters
    ----------
    pose : (x m, y m, theta rad), the robot at sample n.
    ref : (pd(n), pd(n+1), pd(n+2)), three reference points (m).
    sample_time : T0, s.
    v_max, w_max : bounds, m/s and rad/s.
    kv_min, kw_min, kv_max, kw_max : gain intervals (Eqs. 23-24, closed).
    heading_lookahead : "predict" | "previous" | "same" (docs/design.md).
    th_ez_prev : th_ez of the previous sample (rad), for ``previous``; None means "first sample".
    speed_law : "paper" (Eq. 11, T0 V = |Delta|) or "projected" (Eq. 7, T0 V = Delta . (cos th, sin th)).
    direction : "forward" (V >= 0) or "reverse" (V may be negative).
    backward : drive this sample backwards (heading target th_ez + pi); only with ``direction="reverse"``.
    a_max, alpha_max : linear (m/s^2) and angular (rad/s^2) acceleration limits, or None (off).
    wheel_speed_max, track_width : the wheel-speed limit u (m/s) of a differential drive with track width b (m),
        ``|V +- W b/2| <= u``; both or neither.
    v_prev, w_prev : the command sent at n-1 (m/s, rad/s); (0, 0) at n = 0 (the robot starts at rest). It must
        be inside the limits (V in the direction's range, |W| <= w_max, the wheel limit; ``FEASIBILITY_RTOL``
        relative slack).
    heading_drift : rad per sample the robot turns beyond T0 W (a drift observer's estimate; 0: the paper's
        model): ``a`` becomes ``a - heading_drift`` (:func:`angular_terms`).
    """

    pose: tuple[float, float, float]
    ref: tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
    sample_time: float
    v_max: float
    w_max: float
    kv_min: float = PAPER_KV_MIN
    kw_min: float = PAPER_KW_MIN
    kv_max: float = 1.0
    kw_max: float = 1.0
    heading_lookahead: str = "predict"
    th_ez_prev: float | None = None
    speed_law: str = "paper"
    direction: str = "forward"
    backward: bool = False
    a_max: float | None = None
    alpha_max: float | None = None
    wheel_speed_max: float | None = None
    track_width: float | None = None
    v_prev: float = 0.0
    w_prev: float = 0.0
    heading_drift: float = 0.0

    def __post_init__(self) -> None:
        self._validate()

    def _validate(self) -> None:
        """Check every field, raising ``ValueError`` naming the first one that is wrong; normalise to floats."""
        try:
            x, y, th = self.pose
        except (TypeError, ValueError):
            raise ValueError(f"pose: expected (x, y, theta), got {self.pose!r}") from None
        pose = (check_finite("pose.x", x), check_finite("pose.y", y), check_finite("pose.theta", th))
        try:
            p0, p1, p2 = self.ref
        except (TypeError, ValueError):
            raise ValueError(f"ref: expected three points (pd(n), pd(n+1), pd(n+2)), got {self.ref!r}") from None
        ref = (_point("ref[0]", p0), _point("ref[1]", p1), _point("ref[2]", p2))
        object.__setattr__(self, "pose", pose)
        object.__setattr__(self, "ref", ref)
        for name in ("sample_time", "v_max", "w_max"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        gains = GainBounds(self.kv_min, self.kw_min, self.kv_max, self.kw_max)  # validates and orders
        for name in ("kv_min", "kw_min", "kv_max", "kw_max"):
            object.__setattr__(self, name, getattr(gains, name))
        if self.heading_lookahead not in LOOKAHEADS:
            raise ValueError(
                f"heading_lookahead: expected one of {', '.join(LOOKAHEADS)}, got {self.heading_lookahead!r}")
        if self.th_ez_prev is not None:
            object.__setattr__(self, "th_ez_prev", check_finite("th_ez_prev", self.th_ez_prev))
        if self.speed_law not in SPEED_LAWS:
            raise ValueError(f"speed_law: expected one of {', '.join(SPEED_LAWS)}, got {self.speed_law!r}")
        if self.direction not in DIRECTIONS:
            raise ValueError(f"direction: expected one of {', '.join(DIRECTIONS)}, got {self.direction!r}")
        if self.backward not in (False, True):
            raise ValueError(f"backward: expected True or False, got {self.backward!r}")
        if self.backward and self.direction == "forward":
            raise ValueError("backward: True needs direction='reverse' (forward driving never reverses)")
        object.__setattr__(self, "backward", bool(self.backward))
        # The robot limits: Limits validates each (positive or None) and the wheel pair.
        lim = Limits(self.v_max, self.w_max, self.a_max, self.alpha_max, self.wheel_speed_max,
                         self.track_width)
        for name in ("a_max", "alpha_max", "wheel_speed_max", "track_width"):
            object.__setattr__(self, name, getattr(lim, name))
        v_prev = check_finite("v_prev", self.v_prev)
        w_prev = check_finite("w_prev", self.w_prev)
        v_lo, v_hi = self.v_range
        slack = FEASIBILITY_RTOL
        if not v_lo - slack * self.v_max <= v_prev <= v_hi * (1.0 + slack):
            raise ValueError(f"v_prev: the previous command {v_prev} m/s is outside the speed range [{v_lo}, {v_hi}]")
        if abs(w_prev) > self.w_max * (1.0 + slack):
            raise ValueError(f"w_prev: the previous command {w_prev} rad/s is outside [-{self.w_max}, {self.w_max}]")
        if (lim.wheel_speed_max is not None and lim.track_width is not None
                and abs(v_prev) + 0.5 * lim.track_width * abs(w_prev) > lim.wheel_speed_max * (1.0 + slack)):
            raise ValueError(f"v_prev: the previous command ({v_prev}, {w_prev}) exceeds the wheel-speed limit")
        object.__setattr__(self, "v_prev", v_prev)
        object.__setattr__(self, "w_prev", w_prev)
        object.__setattr__(self, "heading_drift", check_finite("heading_drift", self.heading_drift))

    @property
    def limited(self) -> bool:
        """True if any robot limit (acceleration, wheel speed) is on."""
        return self.a_max is not None or self.alpha_max is not None or self.wheel_speed_max is not None

    def at_sample(self, pose: tuple[float, float, float],
            ref: tuple[tuple[float, float], tuple[float, float], tuple[float, float]],
            th_ez_prev: float | None, backward: bool = False, v_prev: float = 0.0,
            w_prev: float = 0.0, heading_drift: float = 0.0) -> GainProblem:
        """This problem at another sample of the same run: the same settings (T0, bounds, gains, look-ahead,
        options, robot limits) with this sample's pose, reference window and state."""
        return dataclasses.replace(self, pose=pose, ref=ref, th_ez_prev=th_ez_prev, backward=backward,
                                   v_prev=v_prev, w_prev=w_prev, heading_drift=heading_drift)

    @property
    def v_range(self) -> tuple[float, float]:
        """``(v_lo, v_max)``, m/s: the interval V must lie in (``v_lo`` 0 forward, ``-v_max`` reverse)."""
        return (0.0 if self.direction == "forward" else -self.v_max), self.v_max

    @property
    def flat(self) -> tuple[float, float, float, float, float, float, float, float, float]:
        """``(x, y, th, x0, y0, x1, y1, x2, y2)`` as plain floats."""
        x, y, th = self.pose
        (x0, y0), (x1, y1), (x2, y2) = self.ref
        return x, y, th, x0, y0, x1, y1, x2, y2

    def _prev(self, s: float) -> float:
        if self.th_ez_prev is not None:
            return self.th_ez_prev
        # First sample of the causal mode: th_ez_prev := th_ez (no earlier th_ez).
        return angular_terms(s, *self.flat, "same", 0.0, self.speed_law, self.backward)[3]

    def terms(self, kv: float) -> tuple[float, float, float, float]:
        """``(a, b, T0 V, th_ez)`` at gain ``kv`` (see module docstring)."""
        s = 1.0 - kv
        return angular_terms(s, *self.flat, self.heading_lookahead, self._prev(s), self.speed_law, self.backward,
                             self.heading_drift)

    def heading(self, kv: float) -> float:
        """``th_ez(n)`` of Eq. 10 at gain ``kv``, rad."""
        return self.terms(kv)[3]

    def commands(self, kv: float, kw: float) -> tuple[float, float]:
        """``(V m/s, W rad/s)`` of Eq. 11 (V of Eq. 7 for ``projected``) for the given gains, before any
        saturation."""
        a, b, r, _ = self.terms(kv)
        return r / self.sample_time, (a + (1.0 - kw) * b) / self.sample_time

    def objective(self, kv: float, kw: float) -> float:
        """Eq. 25: ``kv^2 + kw^2``."""
        return kv * kv + kw * kw
