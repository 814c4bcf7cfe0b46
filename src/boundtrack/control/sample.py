"""One sample of the constrained controller: the one implementation that
:meth:`~boundtrack.control.tracker.ConstrainedController.step` runs in Python and the batched engine
(:mod:`boundtrack.sim.batch`) compiles for many robots.

:func:`step` decides, in this order, what sample ``n`` of a reference whose last sample is ``end`` is:

1. past the end (``n > end``): the arrival at the last point (:func:`boundtrack.control.arrival.arrive`);
2. the reference turning in place at the robot's point (``pd(n+1) = pd(n)`` to :data:`STILL_STEP`, its heading
   changing, the robot within ``restart_tolerance``): ``V = 0``, W to the new heading
   (:func:`boundtrack.control.arrival.turn_command`; status ``turn``);
3. else Eq. 11 with the gains of the NLP: the drift observer's update and window shift
   (:mod:`boundtrack.control.observer`), the driving direction (:func:`boundtrack.core.law.choose_backward`),
   the gain problem (``solve``: the exact solver's kernel, or a reference solver), then the record of the
   command for the next sample.

With the ``plan`` setting (beyond the paper; a window in s, 0: off), while the robot is more than
:data:`PLAN_ERROR` from the reference, the floor ``kv_min`` of Eq. 23 is chosen at every sample among the
configured one and :data:`PLAN_FLOORS` by a rollout of this sample itself over the window, on the exact unicycle
(:func:`boundtrack.core.unicycle.arc_step`) from the measured pose and the controller's state: the floor whose
rollout has the smallest sum of position errors (the IAE over the window) is the one of this sample
(:func:`plan_floor`), and stays in use until the next planning sample. ``docs/plan.md``.

Everything a sample carries to the next is one mutable sequence of :data:`STATE_SIZE` floats (:func:`reset`
fills it): a float64 array in the batched engine, a list in the controller (the interpreter reads a list's
floats several times faster than an array's, and the compiled solver takes them without conversion);
the controller's settings are one tuple of floats (:func:`options`, built once from its
:data:`boundtrack.solvers.exact.SETTINGS` record); the functions are plain Python on floats, so numba compiles
them unchanged (``register_jitable``) and the interpreter runs them with the solver compiled.
"""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from boundtrack.control import arrival, observer
from boundtrack.control.arrival import ARRIVAL_RESET, arrive, turn_command
from boundtrack.control.observer import observe, shift_window
from boundtrack.core import law, limits, unicycle
from boundtrack.core.law import choose_backward
from boundtrack.core.limits import pull_inside_wheels, rate_limit
from boundtrack.core.status import Status
from boundtrack.core.unicycle import arc_step

#: A reference step shorter than this (m) does not move: with a heading change, it turns in place.
STILL_STEP = 1e-9

#: The floors of kv tried beside the configured ``kv_min`` by the ``plan`` setting (:func:`plan_floor`).
PLAN_FLOORS: tuple[float, float] = (0.7, 0.5)
#: The ``plan`` setting plans while the robot is farther than this (m) from the reference point of the sample.
PLAN_ERROR = 0.02

#: Status codes of :func:`step`: indices into this table (the solver's codes first, as it returns them).
CODES: tuple[str, ...] = Status.ALL
_TURN, _APPROACH, _ARRIVED = (CODES.index(s) for s in (Status.TURN, Status.APPROACH, Status.ARRIVED))

# The state, one float64 array: th_ez of the previous sample (NaN: none), the previous driving direction
# (-1: none, 0: forwards, 1: backwards), the command the solver sees as sent at n-1 (only with robot limits;
# else at rest), the command sent at n-1, the observer's drift (bx, by, bth), its record of the previous
# sample (x, y, th, v, w) and whether it has one, the arrival's state (ARRIVAL_RESET), and the floor of kv the
# floor planning chose last (NaN: none yet).
(TH_PREV, BACKWARD, V_PREV, W_PREV, SENT_V, SENT_W, BX, BY, BTH, LX, LY, LTH, LV, LW, HAS_LAST, CAPTURED, ARRIVED,
 ARR_BACKWARD, PLAN_KV) = range(19)
#: Length of the state array.
STATE_SIZE = 19

# The options tuple (options()): T0 s, the observer's gain, the s at which choose_backward looks at Delta,
# reverse (0/1), robot limits held (0/1), v_max, w_max, the robot limits' steps dv, dw, u, half track (inf / 0
# when off), a_max, alpha_max (inf when off), the arrival's settings, the plan's window (samples; 0: off) and
# the configured kv_min.
(O_T0, O_GAIN, O_SMIN, O_REVERSE, O_LIMITED, O_VMAX, O_WMAX, O_DV, O_DW, O_U, O_HALF, O_AMAX, O_ALPHA, O_GOAL,
 O_RESTART, O_GHEAD, O_HTOL, O_PLAN, O_KVMIN) = range(19)


def options(cfg: Any) -> tuple[float, ...]:
    """The settings :func:`step` reads, from one :data:`boundtrack.solvers.exact.SETTINGS` record ``cfg``
    (robot limits that are off are ``inf``), as a tuple of 19 floats (layout ``O_*``)."""
    t0 = cfg["sample_time"]
    a_max, alpha_max, u = cfg["a_max"], cfg["alpha_max"], cfg["wheel_speed_max"]
    limited = a_max < math.inf or alpha_max < math.inf or u < math.inf
    return (t0, cfg["observer"], 1.0 - cfg["kv_min"], 1.0 if cfg["direction"] == 1 else 0.0,
            1.0 if limited else 0.0, cfg["v_max"], cfg["w_max"], a_max * t0, alpha_max * t0, u,
            0.5 * cfg["track_width"] if u < math.inf else 0.0, a_max, alpha_max, cfg["goal_tolerance"],
            cfg["restart_tolerance"], 1.0 if cfg["goal_heading"] else 0.0, cfg["heading_tolerance"],
            float(round(cfg["plan"] / t0)), cfg["kv_min"])


def reset(st: Any) -> None:
    """``st`` as before a run's first sample: no previous heading or direction, at rest, no drift."""
    for i in range(STATE_SIZE):
        st[i] = 0.0
    st[TH_PREV] = math.nan
    st[PLAN_KV] = math.nan
    st[BACKWARD] = -1.0
    reset_arrival(st)


def reset_arrival(st: Any) -> None:
    """Forget the arrival (a new reference)."""
    st[CAPTURED], st[ARRIVED], st[ARR_BACKWARD] = ARRIVAL_RESET[0], ARRIVAL_RESET[1], ARRIVAL_RESET[2]


def new_state() -> list[float]:
    """A reset state, as the list the controller keeps."""
    st = [0.0] * STATE_SIZE
    reset(st)
    return st


def _observer_update(st: Any, o: tuple[float, ...], x: float, y: float, th: float) -> None:
    if st[HAS_LAST] != 0.0:  # the first sample has no prediction to check
        bx, by, bth = observe(o[O_GAIN], o[O_T0], st[BX], st[BY], st[BTH], st[LX], st[LY], st[LTH], st[LV], st[LW],
                              x, y, th)
        st[BX] = bx
        st[BY] = by
        st[BTH] = bth


def _sent(st: Any, o: tuple[float, ...], x: float, y: float, th: float, v: float, w: float) -> None:
    """Record the command ``(v, w)`` sent at this sample, at the pose ``(x, y, th)``."""
    if o[O_LIMITED] != 0.0:
        st[V_PREV] = v
        st[W_PREV] = w
    if o[O_GAIN] != 0.0:
        st[LX] = x
        st[LY] = y
        st[LTH] = th
        st[LV] = v
        st[LW] = w
        st[HAS_LAST] = 1.0
    st[SENT_V] = v
    st[SENT_W] = w


def step(st: Any, o: tuple[float, ...], x: float, y: float, th: float, n: int, end: int, x0: float,
         y0: float, x1: float, y1: float, x2: float, y2: float, theta: Any, goal: tuple[float, float, float],
         solve: Any, cfg: Any, pts: Any) -> tuple[float, float, float, float, float, float, int]:
    """Sample ``n`` (the module docstring's three cases), updating the state ``st`` in place.

    ``pts``: the points of the reference the window is read from (m, shape (N, 2), N > end), read by the
    ``plan`` setting only. The other arguments and the return value are :func:`sample`'s. With ``plan`` on
    (``o[O_PLAN] > 0``) and the robot farther than :data:`PLAN_ERROR` from ``(x0, y0)``, with the whole window
    before the last sample, :func:`plan_floor` chooses the floor of kv (kept in the state, ``PLAN_KV``); the
    sample runs with the last floor chosen (``cfg["kv_min"]`` is set for it and restored after it), the
    configured one until the first choice.
    """
    h = o[O_PLAN]
    if h > 0.0:
        if n + h + 1.0 <= end and np.hypot(x0 - x, y0 - y) > PLAN_ERROR:
            st[PLAN_KV] = plan_floor(st, o, x, y, th, n, end, pts, theta, goal, solve, cfg)
        if not math.isnan(st[PLAN_KV]):  # the last choice holds until the next planning sample
            cfg["kv_min"] = st[PLAN_KV]
            out = sample(st, o, x, y, th, n, end, x0, y0, x1, y1, x2, y2, theta, goal, solve, cfg)
            cfg["kv_min"] = o[O_KVMIN]
            return out
    return sample(st, o, x, y, th, n, end, x0, y0, x1, y1, x2, y2, theta, goal, solve, cfg)


def plan_floor(st: Any, o: tuple[float, ...], x: float, y: float, th: float, n: int, end: int, pts: Any,
               theta: Any, goal: tuple[float, float, float], solve: Any, cfg: Any) -> float:
    """The floor of kv for sample ``n``: of the configured ``kv_min`` (``o[O_KVMIN]``) and
    :data:`PLAN_FLOORS`, the one whose rollout over the next ``o[O_PLAN]`` samples has the smallest sum of
    position errors ``|pd(k) - p(k)|``, k = n..n+H-1 (m; ties: the earlier, the configured floor first).

    A rollout is :func:`sample` on a copy of the state ``st``, from ``(x, y, th)``, on the exact unicycle
    (:func:`boundtrack.core.unicycle.arc_step`), with the window read from ``pts`` (m, shape (N, 2);
    ``n + H + 1 <= end``). ``cfg["kv_min"]`` is changed during the rollouts and restored; ``st`` is unchanged.
    A rollout stops once its sum passes the best so far (the choice is the same).
    """
    h = int(o[O_PLAN])
    t0 = o[O_T0]
    trial = st.copy()
    best, best_sum = o[O_KVMIN], math.inf
    for i in range(len(PLAN_FLOORS) + 1):
        floor = o[O_KVMIN] if i == 0 else PLAN_FLOORS[i - 1]
        cfg["kv_min"] = floor
        for j in range(STATE_SIZE):
            trial[j] = st[j]
        px, py, pth = x, y, th
        total = 0.0
        for k in range(n, n + h):
            total += np.hypot(pts[k, 0] - px, pts[k, 1] - py)  # as the metrics' error
            if total >= best_sum:
                break
            v, w, _, _, _, _, _ = sample(trial, o, px, py, pth, k, end, pts[k, 0], pts[k, 1], pts[k + 1, 0],
                                         pts[k + 1, 1], pts[k + 2, 0], pts[k + 2, 1], theta, goal, solve, cfg)
            px, py, pth = arc_step(px, py, pth, t0, v, w)
        if total < best_sum:
            best, best_sum = floor, total
    cfg["kv_min"] = o[O_KVMIN]
    return best


def sample(st: Any, o: tuple[float, ...], x: float, y: float, th: float, n: int, end: int, x0: float,
           y0: float, x1: float, y1: float, x2: float, y2: float, theta: Any, goal: tuple[float, float, float],
           solve: Any, cfg: Any) -> tuple[float, float, float, float, float, float, int]:
    """Sample ``n`` (the module docstring's three cases) with the floors of ``cfg``, updating the state ``st``
    in place.

    ``o``: :func:`options`; ``(x, y, th)``: the robot's pose (m, m, rad); ``end``: the reference's last
    sample N-1; ``(x0, y0), (x1, y1), (x2, y2)``: its window ``pd(n), pd(n+1), pd(n+2)`` (m; the previewed
    reference's, if any; not read past the end); ``theta``: that reference's headings (rad, shape (N,));
    ``goal``: its last point and heading ``(gx m, gy m, gth rad)`` (read past the end only); ``solve(x, y,
    th, x0, y0, x1, y1, x2, y2, th_prev, backward, v_prev, w_prev, heading_drift, cfg)``: the gain problem's
    solver, as
    :func:`boundtrack.solvers.exact.jitable`, with its settings ``cfg``.

    Returns ``(v, w, v_cmd, w_cmd, kv, kw, code)``: the command sent (m/s, rad/s), the law's before
    saturation (for the turn and the arrival: what they asked before the limits), the gains (NaN where no NLP
    ran) and the status code (:data:`CODES`).
    """
    if n > end:
        gx, gy, gth = goal
        v, w, v_want, w_want, rest, cap, arr, back = arrive(
            x, y, th, gx, gy, gth, st[SENT_V], st[SENT_W], st[CAPTURED], st[ARRIVED], st[ARR_BACKWARD],
            o[O_GOAL], o[O_RESTART], o[O_GHEAD] != 0.0, o[O_HTOL], o[O_VMAX], o[O_WMAX], o[O_AMAX], o[O_ALPHA],
            o[O_DV], o[O_DW], o[O_U], o[O_HALF], o[O_T0], o[O_REVERSE] != 0.0)
        st[CAPTURED] = cap
        st[ARRIVED] = arr
        st[ARR_BACKWARD] = back
        st[SENT_V] = v
        st[SENT_W] = w
        if o[O_LIMITED] != 0.0:
            st[V_PREV] = v
            st[W_PREV] = w
        return v, w, v_want, w_want, math.nan, math.nan, _ARRIVED if rest else _APPROACH
    if n < end and abs(x1 - x0) <= STILL_STEP and abs(y1 - y0) <= STILL_STEP:
        target = theta[n + 1]
        # Within restart_tolerance the robot counts as on the point (as at the arrival): it turns where it is.
        if target != theta[n] and np.hypot(x0 - x, y0 - y) <= o[O_RESTART]:
            if o[O_GAIN] != 0.0:
                _observer_update(st, o, x, y, th)
            v, w, w_want = turn_command(th, target, st[SENT_V], st[SENT_W], o[O_VMAX], o[O_WMAX], o[O_DV], o[O_DW],
                                        o[O_U], o[O_HALF], o[O_T0], o[O_REVERSE] != 0.0)
            st[TH_PREV] = th + w * o[O_T0]  # the heading this command aims at, for 'previous'
            _sent(st, o, x, y, th, v, w)
            return v, w, 0.0, w_want, math.nan, math.nan, _TURN
    drift = 0.0
    if o[O_GAIN] != 0.0:  # update, shift the window, subtract the heading drift
        _observer_update(st, o, x, y, th)
        x1, y1, x2, y2 = shift_window(st[BX], st[BY], x1, y1, x2, y2)
        drift = st[BTH]
    backward = False
    if o[O_REVERSE] != 0.0:
        if st[BACKWARD] < 0.0:
            backward = choose_backward(x, y, th, x0, y0, x1, y1, o[O_SMIN], None)
        else:
            backward = choose_backward(x, y, th, x0, y0, x1, y1, o[O_SMIN], st[BACKWARD] > 0.0)
        st[BACKWARD] = 1.0 if backward else 0.0
    kv, kw, v, w, v_cmd, w_cmd, code, tez = solve(x, y, th, x0, y0, x1, y1, x2, y2, st[TH_PREV], backward,
                                                  st[V_PREV], st[W_PREV], drift, cfg)
    st[TH_PREV] = tez
    _sent(st, o, x, y, th, v, w)
    return v, w, v_cmd, w_cmd, kv, kw, code


@functools.cache
def jitable() -> Callable[..., tuple[Any, ...]]:
    """:func:`step` and everything it calls but the solver (this module, the arrival's numerics, the drift
    observer, the driving direction, the robot limits' projections), registered once per process with
    ``numba.extending.register_jitable``, for numba code that runs the controller per sample
    (:mod:`boundtrack.sim.batch`). ImportError without numba."""
    from numba.extending import register_jitable

    for fn in (options, reset, reset_arrival, _observer_update, _sent, sample, plan_floor, step, *arrival.JITABLE,
               observe, shift_window, choose_backward, rate_limit, pull_inside_wheels, arc_step):
        register_jitable(fn)
    return step


#: The modules whose code :func:`jitable` compiles in (a compiled cache of it must notice their edits).
SOURCES = (sys.modules[__name__], arrival, observer, law, limits, unicycle)

__all__ = ["STILL_STEP", "PLAN_FLOORS", "PLAN_ERROR", "CODES", "STATE_SIZE", "options", "reset", "reset_arrival",
           "new_state", "step", "plan_floor", "sample", "jitable"]
