"""The batched closed loop: N robots through the exact gain solver and the plant, compiled with numba.

Each robot is the closed loop of :func:`boundtrack.sim.loop.simulate` with a
:class:`~boundtrack.control.tracker.ConstrainedController` (``method="exact"``, any of its options) on a
plant (``euler``: Eq. 2, ``arc``: exact Eq. 1, ``pioneer`` and ``pioneer-p3dx``: the dynamic model; each
inside the actuators of the ``actuator`` plant or not), optionally with a deterministic disturbance
(``eq26``: Eq. 26, or ``slip``) and actuator clipping. Robots differ in start, reference, their controller's
settings (one :data:`boundtrack.solvers.exact.SETTINGS` record each: bounds, gain intervals, heading look-ahead,
speed law, direction, ``keep_curvature``, robot limits, the drift observer, the arrival), the reference their
controller tracks (a corner preview of theirs), plant and disturbance; references may have different lengths
(each robot runs ``len(reference)`` samples; a controller reference shorter than the robot's ends earlier, and
past its end the controller arrives at its last point, as ``simulate`` does with ``steps`` past the end of a
reference that holds its last point).

**One source.** The kernel is the scalar loop's parts run over many robots: the controller's sample is
:func:`boundtrack.control.sample.step`, the function :meth:`ConstrainedController.step` runs (the arrival, the
turn in place, the observer, the direction, then the gain problem, solved by the exact solver's one source
(:func:`boundtrack.solvers.exact.jitable`, i.e. ``_solve``, on the robot's settings record)), the plant by the
plant classes' functions (:func:`~boundtrack.core.unicycle.euler_step`,
:func:`~boundtrack.core.unicycle.arc_step`), the disturbances and the actuator clipping by the functions their
classes call (:func:`~boundtrack.sim.disturbance.eq26_step`, :func:`~boundtrack.sim.disturbance.slip_step`,
:func:`~boundtrack.sim.plants.clip_command`), the metrics by the function
:func:`~boundtrack.sim.metrics.summarize` runs (:func:`boundtrack.sim.metrics.jitable`) on the robot's logs.
Every logged command, pose and metric is bit-identical to the scalar loop's (``tests/test_batch.py`` checks it
with ``==``), and every command sent is inside the limits (the solver saturates).

**Order.** The robots are independent, so the kernel gives each thread blocks of robots and advances each robot
through all of its samples (``prange`` over blocks): the same numbers as advancing them all sample by sample,
without a barrier between threads at every sample.

**Numba's disk cache** sees edits to this file only, not to the solver, plants or metrics it compiles in; the
kernel therefore carries a stamp of those sources (:data:`_STAMP`), and a cached kernel with another stamp
is discarded and compiled again (:func:`_kernel`).
"""

from __future__ import annotations

import functools
import hashlib
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from boundtrack.control import sample
from boundtrack.control.sample import CODES, O_DV, O_DW, O_HALF, O_U, STATE_SIZE
from boundtrack.core import status as status_module
from boundtrack.core.limits import wheel_scale
from boundtrack.core.params import Limits
from boundtrack.core.reference import Reference
from boundtrack.sim import disturbance as disturbances
from boundtrack.sim import metrics, plants
from boundtrack.sim.loop import RunResult
from boundtrack.sim.metrics import METRICS, path_following, reach_bound, summary_dict
from boundtrack.sim.plants import (
    PIONEER_INNER_STEP,
    PIONEER_PARAMS,
    actuate,
    arc_step,
    clip_command,
    euler_step,
    pioneer_step,
    pioneer_steps,
)
from boundtrack.solvers import exact
from boundtrack.solvers.exact import SETTINGS

#: Plant kinds the engine integrates, by code.
PLANTS: dict[str, int] = {"euler": 0, "arc": 1, "pioneer": 2, "pioneer-p3dx": 3}
#: The Pioneer models' parameters theta1..theta6, by plant code.
_PIONEER = {PLANTS[name]: PIONEER_PARAMS[key] for name, key in (("pioneer", "p3dx-laser"), ("pioneer-p3dx", "p3dx"))}
#: Disturbance kinds the engine applies, by code (``eq26``: factor; ``slip``: slip_v, slip_w).
DISTURBANCES: dict[str, int] = {"none": 0, "eq26": 1, "slip": 2}

# Columns of the per-robot float parameters of the loop (Fleet.floats) and int parameters (Fleet.ints); the
# controller's settings are the robot's SETTINGS record (Fleet.settings).
_F_D0, _F_D1, _F_AV, _F_AW, _F_THR, _F_STEADY, _F_P1, _F_P2, _F_P3, _F_P4, _F_P5, _F_P6, _F_INNER = range(13)
_I_PLANT, _I_DIST, _I_ACT = range(3)
#: Length of a robot's final state (:attr:`BatchResult.final`): pose, the Pioneer's (u, omega), the applied command.
_N_FINAL = 7
# Rows of a robot's log (the float columns of RunResult, in this order).
LOG_COLUMNS: tuple[str, ...] = ("x", "y", "theta", "v_cmd", "w_cmd", "v", "w", "v_applied", "w_applied", "kv",
                                "kw", "error")
_L_X, _L_Y, _L_TH, _L_VC, _L_WC, _L_V, _L_W, _L_VA, _L_WA, _L_KV, _L_KW, _L_ERR = range(12)
_N_OUT = len(METRICS) + len(CODES)  # the metrics, then one count per status code


# ---------------------------------------------------------------------------------------------------------
# The kernel (plain Python on floats and arrays; numba compiles it, see _kernel)


def _robot(pts, ctl, th_ref, th_ctl, ref_v, ref_w, n_steps, end, t_ref, t_first, x, y, th, cfg, f, ip, buf, status,
           tt, lim, tmp, out, st, final):
    """One robot's run (``simulate``'s loop, sample by sample: the controller's sample is
    :func:`boundtrack.control.sample.step`, as :meth:`ConstrainedController.step` runs it) into ``buf``
    (12 x n_steps) and ``status``, and its metrics (``summarize``'s, :func:`boundtrack.sim.metrics.jitable`)
    into ``out``, its state after the last sample into ``final``. ``end``: the last sample of the controller's
    reference ``ctl`` (past it, the arrival)."""
    plant, dist, actuated = ip[_I_PLANT], ip[_I_DIST], ip[_I_ACT] != 0
    o = _OPTIONS(cfg)
    t0 = cfg["sample_time"]  # the controller's and plant's T0; t_ref: the reference's (the log's time axis)
    _RESET(st)
    goal = (pts[end, 0], pts[end, 1], th_ref[end])  # the reference's last point and heading
    cx0, cy0, x1, y1, x2, y2 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0  # the controller's window (not read past the end)
    u, om = 0.0, 0.0  # the Pioneer's velocities (at rest)
    pv, pw = 0.0, 0.0  # the command the actuators applied at n-1 (at rest)
    k, h = 1, t0  # the Pioneer's RK4 steps of a sample
    if plant >= 2:
        k = pioneer_steps(t0, f[_F_INNER])
        h = t0 / k
    for n in range(n_steps):
        x0, y0 = pts[n, 0], pts[n, 1]
        if n <= end:
            cx0, cy0, x1, y1, x2, y2 = ctl[n, 0], ctl[n, 1], ctl[n + 1, 0], ctl[n + 1, 1], ctl[n + 2, 0], ctl[n + 2, 1]
        v, w, v_cmd, w_cmd, kv, kw, code = _STEP(st, o, x, y, th, n, end, cx0, cy0, x1, y1, x2, y2, th_ctl, goal,
                                                 _SOLVE, cfg, ctl)
        va, wa = v, w
        if dist == 1:
            va, wa = _EQ26(va, wa, f[_F_D0], ref_v[n], ref_w[n])
        elif dist == 2:
            va, wa = _SLIP(va, wa, f[_F_D0], f[_F_D1])
        va, wa = clip_command(va, wa, f[_F_AV], f[_F_AW])  # inf: no clipping
        if actuated:  # the robot limits of the settings, enforced on what is applied
            va, wa = actuate(pv, pw, va, wa, o[O_DV], o[O_DW], o[O_U], o[O_HALF])
            pv, pw = va, wa
        err = np.hypot(x0 - x, y0 - y)
        buf[_L_X, n], buf[_L_Y, n], buf[_L_TH, n] = x, y, th
        buf[_L_VC, n], buf[_L_WC, n], buf[_L_V, n], buf[_L_W, n] = v_cmd, w_cmd, v, w
        buf[_L_VA, n], buf[_L_WA, n], buf[_L_KV, n], buf[_L_KW, n], buf[_L_ERR, n] = va, wa, kv, kw, err
        status[n] = code
        tt[n] = t_first + t_ref * n  # t[n] = reference.t[0] + T0 n (the reference's T0), as simulate logs it
        if plant == 0:
            x, y, th = euler_step(x, y, th, t0, va, wa)
        elif plant == 1:
            x, y, th = arc_step(x, y, th, t0, va, wa)
        else:
            x, y, th, u, om = pioneer_step(x, y, th, u, om, va, wa, f[_F_P1], f[_F_P2], f[_F_P3], f[_F_P4], f[_F_P5],
                                           f[_F_P6], k, h)
    final[0], final[1], final[2], final[3], final[4], final[5], final[6] = x, y, th, u, om, pv, pw
    lim[0], lim[1], lim[2], lim[3] = cfg["v_max"], cfg["w_max"], cfg["a_max"], cfg["alpha_max"]
    lim[4], lim[5] = cfg["wheel_speed_max"], cfg["track_width"]
    _FILL(n_steps, tt, buf[_L_X], buf[_L_Y], pts[:, 0], pts[:, 1], buf[_L_V], buf[_L_W], buf[_L_VC], buf[_L_WC],
          buf[_L_VA], buf[_L_WA], buf[_L_ERR], status, lim, t_ref, f[_F_THR], f[_F_STEADY], tmp, out)


def _batch(pts, theta, ref_v, ref_w, ref_len, ref_time, ref_of, ctl_of, start, settings, floats, ints, blocks, logs,
           log, log_status, out, final):
    """Every robot, blocks of robots in parallel (``prange``); returns :data:`_STAMP` (see :func:`_kernel`)."""
    n_robots = ref_of.shape[0]
    n_blocks = blocks.shape[0] - 1
    width = pts.shape[1] - 2
    for b in _prange(n_blocks):
        buf = np.empty((len(LOG_COLUMNS), width))
        status = np.empty(width, dtype=np.int8)
        tt = np.empty(width)
        lim = np.empty(6)
        tmp = np.empty(width)
        st = np.empty(STATE_SIZE)
        for i in range(blocks[b], min(blocks[b + 1], n_robots)):
            r, c = ref_of[i], ctl_of[i]
            rb = log[i] if logs else buf
            rs = log_status[i] if logs else status
            _robot(pts[r], pts[c], theta[r], theta[c], ref_v[r], ref_w[r], ref_len[r], ref_len[c] - 1,
                   ref_time[r, 1], ref_time[r, 0], start[i, 0], start[i, 1], start[i, 2], settings[i], floats[i],
                   ints[i], rb, rs, tt, lim, tmp, out[i], st, final[i])
    return _STAMP


def _source_stamp() -> int:
    """A 60-bit hash of the sources compiled into the kernel (the solver, plants, disturbances, metrics, this
    module)."""
    h = hashlib.sha256()
    for mod in (exact, plants, disturbances, metrics, *sample.SOURCES, status_module):
        h.update(Path(str(mod.__file__)).read_bytes())
    h.update(Path(__file__).read_bytes())
    return int(h.hexdigest()[:15], 16)


#: The stamp compiled into the kernel as a constant: a kernel loaded from numba's cache that returns another
#: one was built from other sources.
_STAMP = _source_stamp()
_INF = math.inf  # a robot limit that is off
_SOLVE: Any = None  # exact._solve, set by _kernel() (a global: numba compiles it in as a function)
_FILL: Any = None  # the metrics (metrics.jitable()), likewise
_EQ26: Any = None  # disturbance.ProportionalToReference's step, likewise
_SLIP: Any = None  # disturbance.WheelSlip's step, likewise
_STEP: Any = None  # the controller's sample (control.sample.step), likewise
_OPTIONS: Any = None  # its settings tuple (control.sample.options)
_RESET: Any = None  # its state's reset (control.sample.reset)
_prange: Callable[..., Any] = range  # numba.prange, set by _kernel()


@functools.cache
def _kernel() -> Callable[..., int] | None:
    """The compiled batch kernel (compiled once per machine, then loaded from numba's disk cache), or None
    (with a one-time ``RuntimeWarning``) if numba cannot compile it."""
    global _SOLVE, _FILL, _EQ26, _SLIP, _STEP, _OPTIONS, _RESET, _prange
    try:
        with warnings.catch_warnings():  # numba may warn on import, compilation, caching or its thread pool
            warnings.simplefilter("ignore")
            import numba
            from numba.extending import register_jitable

            _SOLVE = exact.jitable()
            _FILL, _EQ26, _SLIP = metrics.jitable(), disturbances.eq26_step, disturbances.slip_step
            _STEP, _OPTIONS, _RESET = sample.jitable(), sample.options, sample.reset
            _prange = numba.prange
            for fn in (euler_step, clip_command, _EQ26, _SLIP, pioneer_step, plants.pioneer_rates,
                       pioneer_steps, wheel_scale, actuate, _robot):
                register_jitable(fn)
            f8, i8, i1, b1 = numba.types.float64, numba.types.int64, numba.types.int8, numba.types.boolean
            arr = numba.types.Array
            sig = i8(arr(f8, 3, "C"), arr(f8, 2, "C"), arr(f8, 2, "C"), arr(f8, 2, "C"), arr(i8, 1, "C"),
                     arr(f8, 2, "C"),
                     arr(i8, 1, "C"), arr(i8, 1, "C"), arr(f8, 2, "C"), arr(numba.from_dtype(SETTINGS), 1, "C"),
                     arr(f8, 2, "C"),
                     arr(i8, 2, "C"), arr(i8, 1, "C"), b1, arr(f8, 3, "C"), arr(i1, 2, "C"), arr(f8, 2, "C"),
                     arr(f8, 2, "C"))

            def build() -> Any:
                try:
                    return numba.njit(sig, parallel=True, cache=True, error_model="numpy")(_batch)
                except RuntimeError as exc:  # no writable cache location: compile for this process only
                    if "cannot cache" not in str(exc):
                        raise
                    return numba.njit(sig, parallel=True, error_model="numpy")(_batch)

            kernel = build()
            if not isinstance(kernel, numba.core.dispatcher.Dispatcher):  # NUMBA_DISABLE_JIT=1
                raise RuntimeError("numba's JIT is disabled (NUMBA_DISABLE_JIT)")
            if _run(kernel, Fleet.build([], np.zeros((0, 3))), [_WARM_REF], logs=False)[0] != _STAMP:
                cache = getattr(kernel, "_cache", None)  # stale: built from other sources of the solver/plants
                if cache is not None:
                    cache.flush()
                kernel = build()
                _run(kernel, Fleet.build([], np.zeros((0, 3))), [_WARM_REF], logs=False)
    except Exception as exc:  # ImportError, a numba typing or lowering error, no usable compiler
        warnings.warn(f"boundtrack: numba could not compile the batched engine ({type(exc).__name__}: {exc}); "
                      "batched runs are not available (the scalar loop runs instead).", RuntimeWarning, stacklevel=3)
        return None
    return kernel


def entry_point() -> Callable[..., int]:
    """The Python function the batched engine compiles (its numba cache is keyed by it)."""
    return _batch


def available() -> bool:
    """True if the batched engine is compiled (numba works here); builds or loads it on the first call."""
    return _kernel() is not None


# ---------------------------------------------------------------------------------------------------------
# The API


def _column(name: str, value: Any, n: int, dtype: Any, width: int | None = None) -> np.ndarray:
    shape = (n,) if width is None else (n, width)
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=dtype), shape)
    except (ValueError, TypeError):
        raise ValueError(f"{name}: expected one value or one per robot, shape {shape}, got "
                         f"{np.shape(value)}") from None
    return np.array(arr, dtype=dtype, order="C")  # a writable copy (numba refuses read-only views)


def _codes(name: str, value: Any, table: dict[str, int], n: int) -> np.ndarray:
    vals = [value] * n if isinstance(value, str) else list(value)
    if len(vals) != n:
        raise ValueError(f"{name}: expected one value or one per robot ({n}), got {len(vals)}")
    bad = next((v for v in vals if v not in table), None)
    if bad is not None:
        raise ValueError(f"{name}: expected one of {', '.join(table)}, got {bad!r}")
    return np.array([table[v] for v in vals], dtype=np.int64)


@dataclass(frozen=True, eq=False)
class Fleet:
    """N robots for :func:`simulate_batch`: one row per robot (build with :meth:`build`).

    ``reference (N,)``: index of each robot's reference; ``control (N,)``: index of the reference its controller
    tracks (a corner preview of it, or the same; shorter: it ends there and the arrival follows); ``start (N,
    3)``: pose (m, m, rad); ``settings (N,)``: each robot's controller settings
    (:data:`boundtrack.solvers.exact.SETTINGS` records; ``sample_time`` NaN: the reference's); ``floats (N, 6)``
    and ``ints (N, 2)``: the loop's settings (disturbance, actuator, metrics; plant, disturbance kind) in the
    kernel's layout.
    """

    reference: np.ndarray
    start: np.ndarray
    settings: np.ndarray
    floats: np.ndarray
    ints: np.ndarray
    control: np.ndarray

    def __len__(self) -> int:
        return int(self.reference.shape[0])

    @classmethod
    def build(
        cls, reference: Sequence[int] | np.ndarray, start: Any, *, limits: Any = None, gains: Any = None,
        sample_time: Any = math.nan, plant: str | Sequence[str] = "arc", disturbance: str | Sequence[str] = "none",
        disturbance_params: Any = (0.0, 0.0), actuator: Any = (math.inf, math.inf), threshold: Any = 0.05,
        steady_after: Any = math.nan, observer: Any = 0.0, control_reference: Sequence[int] | np.ndarray | None = None,
        actuated: Any = False, **settings: Any,
    ) -> Fleet:
        """Validate and pack. Each setting is one value for every robot or one per robot.

        Parameters
        ----------
        reference : (N,) index of each robot's reference in the list given to :func:`simulate_batch`.
        start : (N, 3) start poses (x m, y m, theta rad).
        limits : (2,) or (N, 2): ``v_max`` m/s, ``w_max`` rad/s (Eqs. 23-25); default (0.5, 0.45).
        gains : (4,) or (N, 4): ``kv_min, kw_min, kv_max, kw_max`` (Eqs. 23-24); default the paper's.
        sample_time : T0 of the controller and plant, s (NaN: the reference's; ``simulate`` requires them to
            agree to 1e-12).
        plant : ``euler``, ``arc``, ``pioneer`` or ``pioneer-p3dx`` (:func:`boundtrack.sim.plants.make_plant`'s;
            or one per robot).
        actuated : the plant inside the actuators of :class:`~boundtrack.sim.plants.ActuatorPlant`, which
            enforce the robot's robot limits (its settings' ``a_max``, ``alpha_max``, ``wheel_speed_max``) on
            what is applied (the ``actuator`` plant kind); one or one per robot.
        disturbance : ``none``, ``eq26`` (params: factor) or ``slip`` (params: slip_v, slip_w).
        disturbance_params : (2,) or (N, 2).
        actuator : (2,) or (N, 2): clipping of what is applied, m/s and rad/s (inf: none).
        threshold : convergence threshold, m.
        steady_after : start of the steady window, s (NaN: summarize's default).
        observer : the drift observer's gain in [0, 1) (0: off; :class:`boundtrack.control.observer.DriftObserver`).
        control_reference : (N,) index of the reference each controller tracks in place of its robot's (the
            corner preview of :class:`~boundtrack.control.preview.PreviewController`; or the robot's reference
            without the held samples that follow it, which the controller then arrives through); None: the
            robot's own.
        **settings : any other setting of the controller by its name in
            :data:`boundtrack.solvers.exact.SETTINGS` (``heading_lookahead``, ``keep_curvature``, ``speed_law``,
            ``direction``, ``a_max``, ``alpha_max``, ``wheel_speed_max``, ``track_width``; None: off; the
            arrival's ``goal_tolerance``, ``restart_tolerance``, ``goal_heading``, ``heading_tolerance``), one or
            one per robot.
        """
        ref = np.asarray(reference, dtype=np.int64).reshape(-1)
        n = ref.shape[0]
        st = _column("start", start, n, float, 3)
        dp = _column("disturbance_params", disturbance_params, n, float, 2)
        act = _column("actuator", actuator, n, float, 2)
        thr = _column("threshold", threshold, n, float)
        steady = _column("steady_after", steady_after, n, float)
        values = dict(settings, sample_time=_column("sample_time", sample_time, n, float),
                      observer=_column("observer", observer, n, float))
        for group, names, given in (("limits", ("v_max", "w_max"), limits),
                                    ("gains", ("kv_min", "kw_min", "kv_max", "kw_max"), gains)):
            if given is not None:
                cols = _column(group, given, n, float, len(names))
                values.update({k: cols[:, j] for j, k in enumerate(names)})
        values.setdefault("v_max", 0.5)
        values.setdefault("w_max", 0.45)
        cfg = exact.settings(n, **values)
        for name, a in (("start", st), ("limits", np.column_stack((cfg["v_max"], cfg["w_max"]))),
                        ("gains", np.column_stack([cfg[k] for k in ("kv_min", "kw_min", "kv_max", "kw_max")])),
                        ("disturbance_params", dp), ("threshold", thr)):
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name}: must be finite")
        t0 = cfg["sample_time"]
        if np.any((t0 <= 0) | np.isinf(t0)) or np.any(cfg["v_max"] <= 0) or np.any(cfg["w_max"] <= 0) \
                or np.any(act <= 0) or np.any(thr <= 0) or np.any(steady < 0):
            raise ValueError("sample_time, limits, actuator, threshold: must be > 0; steady_after: >= 0")
        kv0, kw0, kv1, kw1 = (cfg[k] for k in ("kv_min", "kw_min", "kv_max", "kw_max"))
        if np.any((kv0 < 0) | (kw0 < 0) | (kv1 > 1) | (kw1 > 1) | (kv0 > kv1) | (kw0 > kw1)):
            raise ValueError("gains: expected 0 <= kv_min <= kv_max <= 1 and 0 <= kw_min <= kw_max <= 1")
        if np.any(ref < 0):
            raise ValueError("reference: indices must be >= 0")
        if np.any(~((cfg["observer"] >= 0.0) & (cfg["observer"] < 1.0))):
            raise ValueError("observer: expected a gain in [0, 1)")
        if np.any(~(cfg["plan"] >= 0.0) | np.isinf(cfg["plan"])):
            raise ValueError("plan: expected a window >= 0 s (0: off)")
        goal, restart, heading = cfg["goal_tolerance"], cfg["restart_tolerance"], cfg["heading_tolerance"]
        if np.any(~(goal > 0) | ~(restart > goal) | ~(heading > 0) | ~(heading < math.pi)):
            raise ValueError("goal_tolerance, restart_tolerance, heading_tolerance: expected 0 < goal_tolerance < "
                             "restart_tolerance and 0 < heading_tolerance < pi")
        ctl = ref if control_reference is None else np.asarray(control_reference, dtype=np.int64).reshape(-1)
        if ctl.shape != ref.shape or np.any(ctl < 0):
            raise ValueError(f"control_reference: expected {n} indices >= 0, got shape {ctl.shape}")
        for name in ("a_max", "alpha_max", "wheel_speed_max", "track_width"):
            if np.any(~(cfg[name] > 0)):
                raise ValueError(f"{name}: must be > 0 (None: off)")
        if np.any(~np.isinf(cfg["wheel_speed_max"])) and "track_width" not in settings:
            raise ValueError("track_width: required with wheel_speed_max (wheel speeds are V +- W track_width/2)")
        codes = _codes("plant", plant, PLANTS, n)
        model = np.array([_PIONEER.get(int(c), (0.0,) * 6) for c in codes], dtype=float).reshape(n, 6)
        inner = np.full(n, PIONEER_INNER_STEP)
        acts = _column("actuated", actuated, n, bool)
        limited = ~np.isinf(cfg["a_max"]) | ~np.isinf(cfg["alpha_max"]) | ~np.isinf(cfg["wheel_speed_max"])
        if np.any(acts & ~limited):
            raise ValueError("actuated: the actuators enforce a_max, alpha_max, wheel_speed_max; set at least one")
        floats = np.column_stack((dp, act, thr, steady, model, inner))
        ints = np.column_stack((codes, _codes("disturbance", disturbance, DISTURBANCES, n), acts.astype(np.int64)))
        return cls(ref, st, cfg, np.ascontiguousarray(floats, dtype=float), np.ascontiguousarray(ints, dtype=np.int64),
                   np.ascontiguousarray(ctl))

    def limits(self, i: int) -> Limits:
        """Robot ``i``'s limits (its bounds and robot limits)."""
        c = self.settings[i]
        opt = {k: (None if math.isinf(c[k]) else float(c[k])) for k in ("a_max", "alpha_max", "wheel_speed_max")}
        track = float(c["track_width"]) if opt["wheel_speed_max"] is not None else None
        return Limits(float(c["v_max"]), float(c["w_max"]), track_width=track, **opt)


@dataclass(frozen=True, eq=False)
class BatchResult:
    """What :func:`simulate_batch` returns.

    ``metrics``: :data:`boundtrack.sim.metrics.METRICS` and ``status_<name>`` counts by name, arrays of shape
    (N,) (``convergence_time`` NaN where the run never converges). ``log (N, 12, L)`` and ``status (N, L)``
    (status codes of :data:`boundtrack.control.sample.CODES`): every robot's time series, padded to the longest
    reference (None in metrics-only mode). ``wall_s``: the kernel's wall time; ``robot_samples``: the samples it
    simulated. ``final (N, 7)``: each robot's state after its last sample (pose, the Pioneer's ``u, omega``,
    the actuators' last applied command).
    """

    fleet: Fleet
    references: list[Reference]
    metrics: dict[str, np.ndarray]
    wall_s: float
    robot_samples: int
    log: np.ndarray | None = None
    status: np.ndarray | None = None
    final: np.ndarray | None = None
    _reach: dict[int, float | None] = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return len(self.fleet)

    @property
    def us_per_sample(self) -> float:
        """Wall time per robot-sample, microseconds (what ``solve_time_us`` holds for batched runs)."""
        return 1e6 * self.wall_s / self.robot_samples if self.robot_samples else math.nan

    def summary(self, i: int) -> dict[str, Any]:
        """Robot ``i``'s summary: :func:`boundtrack.sim.metrics.summarize`'s, from the same metrics, except that
        the ``solve_time_us_*`` entries hold the batch's wall time per robot-sample (:attr:`us_per_sample`).
        The path-following figures (:func:`~boundtrack.sim.metrics.path_following`) need the logs
        (``logs=True``); in metrics-only mode they are left out."""
        values = np.array([self.metrics[k][i] for k in METRICS] + [self.metrics[f"status_{s}"][i] for s in CODES])
        ref = self.references[int(self.fleet.reference[i])]
        start = (float(self.fleet.start[i, 0]), float(self.fleet.start[i, 1]))
        lim = self.fleet.limits(i)
        n = int(values[0])
        t = ref.t[0] + ref.sample_time * np.arange(n)
        bound = reach_bound(t, ref.xy[:n], start, lim.v_max)
        us = self.us_per_sample
        threshold = float(self.fleet.floats[i, _F_THR])
        path = None
        if self.log is not None:
            log = self.log[i]
            path = path_following(t, log[_L_X, :n], log[_L_Y, :n], log[_L_V, :n], log[_L_W, :n], ref.xy[:n],
                                  ref.sample_time, threshold)
        return summary_dict(values, CODES, sample_time=ref.sample_time, limits=lim, reach=bound,
                            threshold=threshold, solve_us=(us, us, us), path=path)

    def run(self, i: int, name: str = "run") -> RunResult:
        """Robot ``i``'s run as the scalar loop's :class:`~boundtrack.sim.loop.RunResult` (needs ``logs=True``)."""
        if self.log is None or self.status is None:
            raise ValueError("logs: this batch ran in metrics-only mode (simulate_batch(..., logs=True) keeps them)")
        ref = self.references[int(self.fleet.reference[i])]
        n = int(self.metrics["samples"][i])
        k_ref = np.minimum(np.arange(n), len(ref) - 1)
        cols: dict[str, np.ndarray] = {"t": ref.t[0] + ref.sample_time * np.arange(n)}
        for c, key in enumerate(LOG_COLUMNS[:3]):
            cols[key] = self.log[i, c, :n].copy()
        cols["x_ref"], cols["y_ref"], cols["theta_ref"] = ref.xy[k_ref, 0], ref.xy[k_ref, 1], ref.theta[k_ref]
        for c, key in enumerate(LOG_COLUMNS[3:], start=3):
            cols[key] = self.log[i, c, :n].copy()
        cols["status"] = np.array(CODES, dtype=str)[self.status[i, :n]]
        cols["solve_time_us"] = np.full(n, self.us_per_sample)
        plant = next(k for k, v in PLANTS.items() if v == self.fleet.ints[i, _I_PLANT])
        dist = next(k for k, v in DISTURBANCES.items() if v == self.fleet.ints[i, _I_DIST])
        # The plant's state after the last sample, as the plant classes hold it.
        end = [float(v) for v in self.final[i]] if self.final is not None else []
        state = end[:5] if PLANTS[plant] >= 2 else end[:3]
        actuated = bool(self.fleet.ints[i, _I_ACT])
        if actuated:
            state += end[5:7]
        meta: dict[str, object] = {"controller": "boundtrack", "plant": "actuator" if actuated else plant,
                                   "disturbance": None if dist == "none" else dist, "final_state": state}
        return RunResult(name=name, sample_time=ref.sample_time, columns=cols, reference=ref, meta=meta,
                         limits=self.fleet.limits(i))


def _pack(references: Sequence[Reference]) -> tuple[np.ndarray, ...]:
    """The references as padded arrays: points with the law's two look-ahead points (Reference.window),
    headings, Vd, Wd, lengths, and (t[0], T0)."""
    width = max(len(r) for r in references)
    m = len(references)
    pts = np.zeros((m, width + 2, 2))
    theta = np.zeros((m, width))
    rv = np.zeros((m, width))
    rw = np.zeros((m, width))
    for j, r in enumerate(references):
        n = len(r)
        pts[j, :n] = r.xy
        pts[j, n:n + 2] = r.window(n - 1)[1:]
        theta[j, :n], rv[j, :n], rw[j, :n] = r.theta, r.v, r.w
    lens = np.array([len(r) for r in references], dtype=np.int64)
    times = np.array([(float(r.t[0]), float(r.sample_time)) for r in references]).reshape(m, 2)
    return pts, theta, rv, rw, lens, times


def _blocks(n: int, threads: int) -> np.ndarray:
    """Robot index bounds of the blocks the threads share (about 8 blocks a thread, for balance)."""
    size = max(1, -(-n // max(1, 8 * threads)))
    return np.arange(0, n + size, size, dtype=np.int64) if n else np.zeros(1, dtype=np.int64)


def _run(kernel: Any, fleet: Fleet, references: Sequence[Reference], *, logs: bool,
         threads: int = 1) -> tuple[int, dict[str, np.ndarray], np.ndarray | None, np.ndarray | None, np.ndarray]:
    pts, theta, rv, rw, lens, times = _pack(references)
    n = len(fleet)
    width = pts.shape[1] - 2
    log = np.empty((n, len(LOG_COLUMNS), width)) if logs else np.empty((0, len(LOG_COLUMNS), 1))
    status = np.zeros((n, width), dtype=np.int8) if logs else np.zeros((0, 1), dtype=np.int8)
    out = np.empty((n, _N_OUT))
    final = np.empty((n, _N_FINAL))
    cfg = fleet.settings.copy()
    unset = np.isnan(cfg["sample_time"])
    cfg["sample_time"][unset] = times[fleet.reference[unset], 1]
    stamp = kernel(pts, theta, rv, rw, lens, times, fleet.reference, fleet.control, fleet.start, cfg, fleet.floats,
                   fleet.ints, _blocks(n, threads), logs, log, status, out, final)
    names = (*METRICS, *(f"status_{s}" for s in CODES))
    return int(stamp), {k: out[:, j] for j, k in enumerate(names)}, (log if logs else None), \
        (status if logs else None), final


def simulate_batch(fleet: Fleet, references: Sequence[Reference], *, logs: bool = False,
                   threads: int | None = None) -> BatchResult:
    """Run every robot of ``fleet`` on its reference, ``len(reference)`` samples, in one compiled call.

    Parameters
    ----------
    fleet : the robots (:meth:`Fleet.build`); ``fleet.reference[i]`` indexes ``references``.
    references : the distinct references (any lengths; the same sample time as the robots' T0 is theirs).
    logs : keep every robot's time series (``N x 12 x L`` floats); False: only the metrics (no N x L arrays).
    threads : numba threads for this call (None: numba's default, the machine's cores).

    Returns
    -------
    BatchResult : per-robot metrics, and logs if asked; :meth:`BatchResult.run` gives the scalar loop's
    :class:`RunResult` of a robot, :meth:`BatchResult.summary` its ``summarize`` dict.

    Raises ValueError on a reference index out of range; RuntimeError if numba cannot compile the engine
    (:func:`available` says so beforehand).
    """
    refs = list(references)
    if not refs:
        raise ValueError("references: give at least one")
    for name, idx in (("reference", fleet.reference), ("control_reference", fleet.control)):
        if len(fleet) and int(idx.max()) >= len(refs):
            raise ValueError(f"{name}: index {int(idx.max())} out of range for {len(refs)} references")
    if len(fleet) and np.any(np.array([len(r) for r in refs])[fleet.control]
                             > np.array([len(r) for r in refs])[fleet.reference]):
        raise ValueError("control_reference: a robot's controller reference is longer than its reference")
    kernel = _kernel()
    if kernel is None:
        raise RuntimeError("the batched engine is not available (numba cannot compile it); use the scalar loop")
    import numba

    saved = numba.get_num_threads()
    use = saved if threads is None else max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
    # At least 16 robots a thread: below that, waking a second thread (on a loaded machine, waiting for it to
    # get a core) costs more than it brings.
    use = max(1, min(use, len(fleet) // 16))
    numba.set_num_threads(use)
    # Dynamic scheduling, one block at a time: on a shared machine a thread that loses its core does not hold
    # back the others (numba's default splits the blocks evenly between the threads up front).
    chunk = numba.set_parallel_chunksize(1)
    try:
        tic = time.perf_counter()
        _, metrics, log, status, final = _run(kernel, fleet, refs, logs=logs, threads=use)
        wall = time.perf_counter() - tic
    finally:
        numba.set_parallel_chunksize(chunk)
        numba.set_num_threads(saved)
    samples = int(np.sum(metrics["samples"])) if len(fleet) else 0
    return BatchResult(fleet, refs, metrics, wall, samples, log, status, final)


_WARM_REF = Reference(0.1, np.array([0.0, 0.1]), np.array([[0.0, 0.0], [0.01, 0.0]]), np.zeros(2), np.zeros(2),
                      np.zeros(2))

__all__ = ["PLANTS", "DISTURBANCES", "METRICS", "LOG_COLUMNS", "Fleet", "BatchResult", "simulate_batch",
           "available"]
