"""A drift observer for the law of Eqs. 10-11: integral action of the same family (beyond the paper).

The law is dead-beat on its own model, the Euler step of Eq. 3::

    p(n+1) = p(n) + T0 V(n) (cos th(n), sin th(n))

and reaches ``pd(n+1) - p(n+1) = kv (pd(n) - p(n))`` when the robot moves as the model says. A robot that
does not (Eq. 26's constant disturbance, a slower actuator, the arc of a turn) leaves a steady error of
``drift / (1 - kv)`` (about 0.037 m at T0 = 0.1 under Eq. 26, Section 4.2). The observer measures, at every
sample, the model's prediction error (m, world frame)::

    eps(n) = p(n) - [p(n-1) + T0 V(n-1) (cos th(n-1), sin th(n-1))]

and low-pass filters it, ``beta(n) = beta(n-1) + gain (eps(n) - beta(n-1))``, as the drift per sample that the
next step will also see. The law then aims for where the reference would be without that drift: the window
``(pd(n), pd(n+1), pd(n+2))`` becomes ``(pd(n), pd(n+1) - beta, pd(n+2) - 2 beta)``, so that ``Delta`` of Eq. 10
is ``d - beta + s e`` and the predicted error at n+1 is exact again if the drift is constant.

The heading is observed the same way: ``eps_th(n) = wrap(th(n) - th(n-1) - T0 W(n-1))`` filtered into
``beta_th`` (rad per sample), which the NLP subtracts from the law's ``a`` (``W = (a - beta_th + q b) / T0``,
:func:`boundtrack.core.law.angular_terms`), so that the heading reached is the law's again.

Nothing else of the NLP changes: the gains, bounds and statuses are the same problem on the shifted window and
``a``, so the command is as bounded as ever. ``gain = 0`` is the paper's law.
"""

from __future__ import annotations

import math

from boundtrack.core.params import check_finite

Window = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]


def observe(gain: float, sample_time: float, bx: float, by: float, bth: float, lx: float, ly: float, lth: float,
            lv: float, lw: float, x: float, y: float, th: float) -> tuple[float, float, float]:
    """One update of the drift estimate ``(bx, by, bth)`` (m, m, rad per sample) from the pose ``(x, y, th)``
    at sample n and the pose ``(lx, ly, lth)`` and command ``(lv, lw)`` of sample n - 1 (module docstring)."""
    step = sample_time * lv
    bx += gain * (x - (lx + step * math.cos(lth)) - bx)
    by += gain * (y - (ly + step * math.sin(lth)) - by)
    bth += gain * ((th - lth - sample_time * lw + math.pi) % (2.0 * math.pi) - math.pi - bth)
    return bx, by, bth


def shift_window(bx: float, by: float, x1: float, y1: float, x2: float, y2: float
                 ) -> tuple[float, float, float, float]:
    """``pd(n+1) - beta`` and ``pd(n+2) - 2 beta`` as ``(x1, y1, x2, y2)`` (m; ``pd(n)`` is kept)."""
    return x1 - bx, y1 - by, x2 - 2.0 * bx, y2 - 2.0 * by


class DriftObserver:
    """The drift estimate ``beta`` (m per sample, world frame) of the module docstring, and the window shift.

    Parameters
    ----------
    gain : the filter's gain in [0, 1): 0 never moves beta (the paper's law), larger follows faster.
    sample_time : T0, s.
    """

    __slots__ = ("gain", "sample_time", "_bx", "_by", "_bth", "_last")

    def __init__(self, gain: float, sample_time: float) -> None:
        gain = check_finite("observer", gain)
        if not 0.0 <= gain < 1.0:
            raise ValueError(f"observer: expected a gain in [0, 1), got {gain!r}")
        self.gain = gain
        self.sample_time = float(sample_time)
        self.reset()

    def reset(self) -> None:
        """Forget the drift and the previous sample (before a new run)."""
        self._bx = 0.0
        self._by = 0.0
        self._bth = 0.0
        self._last: tuple[float, float, float, float, float] | None = None

    @property
    def drift(self) -> tuple[float, float]:
        """``beta`` (m per sample, world frame)."""
        return self._bx, self._by

    @property
    def heading_drift(self) -> float:
        """``beta_th`` (rad per sample)."""
        return self._bth

    def update(self, x: float, y: float, th: float) -> None:
        """Take the robot's pose at sample n (m, m, rad); the first sample of a run has no prediction to check."""
        if self._last is None:
            return
        self._bx, self._by, self._bth = observe(self.gain, self.sample_time, self._bx, self._by, self._bth,
                                                *self._last, x, y, th)

    def shift(self, window: Window) -> Window:
        """``(pd(n), pd(n+1) - beta, pd(n+2) - 2 beta)``."""
        (x0, y0), (x1, y1), (x2, y2) = window
        x1, y1, x2, y2 = shift_window(self._bx, self._by, x1, y1, x2, y2)
        return (x0, y0), (x1, y1), (x2, y2)

    def record(self, x: float, y: float, th: float, v: float, w: float) -> None:
        """The pose at sample n (m, m, rad) and the command sent there (m/s, rad/s), for the next prediction."""
        self._last = (x, y, th, v, w)
