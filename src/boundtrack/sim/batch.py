"""The batched closed loop: N robots through the exact gain solver and the plant, compiled with numba.

Each robot is the closed loop of :func:`boundtrack.sim.loop.simulate` with a
:class:`~boundtrack.control.tracker.ConstrainedController` (``method="exact"``, no preview) on a kinematic
plant (``euler``: Eq. 2, or ``arc``: exact Eq. 1), optionally with a deterministic disturbance (``eq26``:
Eq. 26, or ``slip``) and actuator clipping. Robots differ in start, reference, limits, gain intervals, heading
look-ahead, ``keep_curvature``, plant and disturbance; references may have different lengths (each robot runs
``len(reference)`` samples, as ``simulate`` does by default).

**Exactness.** The kernel runs the same operations in the same order as the scalar loop: the gain problem is
solved by the exact solver's one source (:func:`boundtrack.solvers.exact.jitable`, i.e. ``_solve``), the plant
by the same functions as the plant classes (:func:`~boundtrack.sim.plants.euler_step`,
:func:`~boundtrack.sim.plants.arc_step`), the metrics by the definitions of
:func:`boundtrack.sim.metrics.summarize` with numpy's pairwise summation reproduced (:func:`_pairwise`).
Every logged command, pose and metric is bit-identical to the scalar loop's (``tests/test_batch.py`` checks
it with ``==``), and every command sent is inside the bounds (the solver saturates).

**Order.** The robots are independent, so the kernel gives each thread blocks of robots and advances each robot
through all of its samples (``prange`` over blocks): the same numbers as advancing them all sample by sample,
without a barrier between threads at every sample.

**Numba's disk cache** sees edits to this file only, not to the solver or the plants it compiles in; the
kernel therefore carries a stamp of the three sources (:data:`_STAMP`), and a cached kernel with another stamp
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

from boundtrack.control.base import Status
from boundtrack.core.params import Limits
from boundtrack.core.reference import Reference
from boundtrack.sim import plants
from boundtrack.sim.loop import RunResult
from boundtrack.sim.metrics import reach_bound
from boundtrack.sim.plants import arc_step, euler_step
from boundtrack.solvers import exact
from boundtrack.solvers.exact import MODES, PAPER, PREVIOUS, SAME, STATUSES

#: Plant kinds the engine integrates, by code.
PLANTS: dict[str, int] = {"euler": 0, "arc": 1}
#: Disturbance kinds the engine applies, by code (``eq26``: factor; ``slip``: slip_v, slip_w).
DISTURBANCES: dict[str, int] = {"none": 0, "eq26": 1, "slip": 2}

# Columns of the per-robot float parameters (Fleet.floats) and int parameters (Fleet.ints). A new solver
# argument is one column here, one in Fleet.build and one in the call of _solve in _robot.
(_F_T0, _F_VMAX, _F_WMAX, _F_KVMIN, _F_KWMIN, _F_KVMAX, _F_KWMAX, _F_D0, _F_D1, _F_AV, _F_AW, _F_THR,
 _F_STEADY) = range(13)
_I_MODE, _I_KEEP, _I_PLANT, _I_DIST = range(4)
# Rows of a robot's log (the float columns of RunResult, in this order) and of the metrics.
LOG_COLUMNS: tuple[str, ...] = ("x", "y", "theta", "v_cmd", "w_cmd", "v", "w", "v_applied", "w_applied", "kv",
                                "kw", "error")
_L_X, _L_Y, _L_TH, _L_VC, _L_WC, _L_V, _L_W, _L_VA, _L_WA, _L_KV, _L_KW, _L_ERR = range(12)
#: The metrics the kernel computes (definitions of :func:`boundtrack.sim.metrics.summarize`).
METRICS: tuple[str, ...] = (
    "samples", "duration", "cost", "cost_v", "cost_w", "cost_law", "cost_applied", "max_abs_v", "max_abs_w",
    "max_abs_v_cmd", "max_abs_w_cmd", "max_abs_v_applied", "max_abs_w_applied", "violations", "iae", "max_error",
    "max_abs_error_x", "max_abs_error_y", "convergence_time", "steady_after", "error_after_convergence_max",
    "error_after_convergence_mean", *(f"status_{s}" for s in STATUSES),
)
_N_METRICS = len(METRICS)
_PW_BLOCK = 128  # numpy's PW_BLOCKSIZE


# ---------------------------------------------------------------------------------------------------------
# The kernel (plain Python on floats and arrays; numba compiles it, see _kernel)


def _leaf(a, lo, n):
    """numpy's pairwise_sum for ``n <= 128`` values ``a[lo:lo+n]``: eight running sums, then a tree."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


def _pairwise(a, lo, n):
    """``np.sum(a[lo:lo+n])`` bit for bit: numpy's pairwise summation (halves cut at multiples of 8 down to
    blocks of 128), as an explicit post-order walk of its tree."""
    if n <= _PW_BLOCK:
        return _leaf(a, lo, n)
    s_lo = np.empty(64, dtype=np.int64)
    s_n = np.empty(64, dtype=np.int64)
    s_stage = np.zeros(64, dtype=np.int64)  # 0: new, 1: left child running, 2: right child running
    s_left = np.empty(64)
    s_lo[0], s_n[0], s_stage[0] = lo, n, 0
    sp = 1
    val = 0.0
    while sp > 0:
        t = sp - 1
        m = s_n[t]
        if s_stage[t] == 0 and m > _PW_BLOCK:
            half = m // 2
            half -= half % 8
            s_stage[t] = 1
            s_lo[sp], s_n[sp], s_stage[sp] = s_lo[t], half, 0
            sp += 1
            continue
        if s_stage[t] == 0:
            val = _leaf(a, s_lo[t], m)
            sp -= 1
        # deliver val upwards: a left child's value waits for the right child, a right child's completes
        while sp > 0:
            p = sp - 1
            if s_stage[p] == 1:
                half = s_n[p] // 2
                half -= half % 8
                s_left[p] = val
                s_stage[p] = 2
                s_lo[sp], s_n[sp], s_stage[sp] = s_lo[p] + half, s_n[p] - half, 0
                sp += 1
                break
            val = s_left[p] + val
            sp -= 1
    return val


def _sum_sq(buf, row, n, tmp):
    """``np.sum(np.square(buf[row, :n]))``."""
    for k in range(n):
        tmp[k] = buf[row, k] * buf[row, k]
    return _pairwise(tmp, 0, n)


def _max_abs(buf, row, lo, n):
    m = abs(buf[row, lo])
    for k in range(lo + 1, n):
        v = abs(buf[row, k])
        if v > m:
            m = v
    return m


def _robot(pts, ref_v, ref_w, n_steps, t_ref, t_first, x, y, th, f, ip, buf, status, tmp, out):
    """One robot's run (``simulate``'s loop, sample by sample) into ``buf`` (12 x n_steps) and ``status``, and
    its metrics (``summarize``'s definitions) into ``out``."""
    mode0, keep, plant, dist = ip[_I_MODE], ip[_I_KEEP] != 0, ip[_I_PLANT], ip[_I_DIST]
    t0 = f[_F_T0]  # the controller's and plant's T0; t_ref: the reference's (the log's time axis)
    th_prev = 0.0
    last_above = -1
    for n in range(n_steps):
        mode = SAME if (n == 0 and mode0 == PREVIOUS) else mode0  # th_ez_prev := th_ez at n = 0 (no earlier th_ez)
        x0, y0 = pts[n, 0], pts[n, 1]
        kv, kw, v, w, v_cmd, w_cmd, code, tez = _SOLVE(
            x, y, th, x0, y0, pts[n + 1, 0], pts[n + 1, 1], pts[n + 2, 0], pts[n + 2, 1], t0, f[_F_VMAX],
            f[_F_WMAX], f[_F_KVMIN], f[_F_KWMIN], f[_F_KVMAX], f[_F_KWMAX], mode, th_prev, keep,
            PAPER, False, False, 0.0, 0.0, _INF, _INF, _INF, 1.0, 0.0)  # the paper's law, forward, no robot limits
        th_prev = tez
        va, wa = v, w
        if dist == 1:  # ProportionalToReference.apply (Eq. 26)
            va, wa = va - f[_F_D0] * ref_v[n], wa - f[_F_D0] * ref_w[n]
        elif dist == 2:  # WheelSlip.apply
            va, wa = (1.0 - f[_F_D0]) * va, (1.0 - f[_F_D1]) * wa
        va = min(max(va, -f[_F_AV]), f[_F_AV])  # ActuatorLimits.apply (inf: no clipping)
        wa = min(max(wa, -f[_F_AW]), f[_F_AW])
        err = np.hypot(x0 - x, y0 - y)
        buf[_L_X, n], buf[_L_Y, n], buf[_L_TH, n] = x, y, th
        buf[_L_VC, n], buf[_L_WC, n], buf[_L_V, n], buf[_L_W, n] = v_cmd, w_cmd, v, w
        buf[_L_VA, n], buf[_L_WA, n], buf[_L_KV, n], buf[_L_KW, n], buf[_L_ERR, n] = va, wa, kv, kw, err
        status[n] = code
        if err >= f[_F_THR]:
            last_above = n
        if plant == 0:
            x, y, th = euler_step(x, y, th, t0, va, wa)
        else:
            x, y, th = arc_step(x, y, th, t0, va, wa)
    # --- metrics, as summarize() computes them from the log
    t_0 = t_first + t_ref * 0.0  # t[n] = reference.t[0] + T0 n (the reference's T0)
    sv, sw = _sum_sq(buf, _L_V, n_steps, tmp), _sum_sq(buf, _L_W, n_steps, tmp)
    out[0] = n_steps
    out[1] = (t_first + t_ref * (n_steps - 1)) - t_0
    out[2] = 0.5 * sv + 0.5 * sw
    out[3] = 0.5 * sv + 0.5 * 0.0
    out[4] = 0.5 * 0.0 + 0.5 * sw
    out[5] = 0.5 * _sum_sq(buf, _L_VC, n_steps, tmp) + 0.5 * _sum_sq(buf, _L_WC, n_steps, tmp)
    out[6] = 0.5 * _sum_sq(buf, _L_VA, n_steps, tmp) + 0.5 * _sum_sq(buf, _L_WA, n_steps, tmp)
    for j, row in enumerate((_L_V, _L_W, _L_VC, _L_WC, _L_VA, _L_WA)):
        out[7 + j] = _max_abs(buf, row, 0, n_steps)
    tol = 1e-9
    vb, wb = f[_F_VMAX] * (1 + tol), f[_F_WMAX] * (1 + tol)
    viol = 0
    for k in range(n_steps):
        if abs(buf[_L_V, k]) > vb or abs(buf[_L_W, k]) > wb:
            viol += 1
    out[13] = viol
    out[14] = _pairwise(buf[_L_ERR], 0, n_steps) * t_ref
    out[15] = _max_abs(buf, _L_ERR, 0, n_steps)
    mx, my = 0.0, 0.0
    for k in range(n_steps):
        mx = max(mx, abs(pts[k, 0] - buf[_L_X, k]))
        my = max(my, abs(pts[k, 1] - buf[_L_Y, k]))
    out[16], out[17] = mx, my
    # convergence_time: from the first sample after the last one at or above the threshold; NaN: never
    if last_above < 0:
        tc = 0.0
    elif last_above + 1 >= n_steps:
        tc = math.nan
    else:
        tc = (t_first + t_ref * (last_above + 1)) - t_0
    out[18] = tc
    steady = f[_F_STEADY]
    if math.isnan(steady):
        steady = tc if not math.isnan(tc) else 0.5 * out[1]
    out[19] = steady
    k0 = n_steps - 1  # the steady window: t - t[0] >= steady_after (a suffix), else the last sample
    for k in range(n_steps):
        if (t_first + t_ref * k) - t_0 >= steady:
            k0 = k
            break
    out[20] = _max_abs(buf, _L_ERR, k0, n_steps)
    out[21] = _pairwise(buf[_L_ERR], k0, n_steps - k0) / (n_steps - k0)
    for c in range(len(STATUSES)):
        out[22 + c] = 0.0
    for k in range(n_steps):
        out[22 + status[k]] += 1.0


def _batch(pts, ref_v, ref_w, ref_len, ref_time, ref_of, start, floats, ints, blocks, logs, log, log_status,
           metrics):
    """Every robot, blocks of robots in parallel (``prange``); returns :data:`_STAMP` (see :func:`_kernel`)."""
    n_robots = ref_of.shape[0]
    n_blocks = blocks.shape[0] - 1
    width = pts.shape[1] - 2
    for b in _prange(n_blocks):
        buf = np.empty((len(LOG_COLUMNS), width))
        status = np.empty(width, dtype=np.int8)
        tmp = np.empty(width)
        for i in range(blocks[b], min(blocks[b + 1], n_robots)):
            r = ref_of[i]
            rb = log[i] if logs else buf
            rs = log_status[i] if logs else status
            _robot(pts[r], ref_v[r], ref_w[r], ref_len[r], ref_time[r, 1], ref_time[r, 0], start[i, 0], start[i, 1],
                   start[i, 2], floats[i], ints[i], rb, rs, tmp, metrics[i])
    return _STAMP


def _source_stamp() -> int:
    """A 60-bit hash of the sources compiled into the kernel (the solver, the plants, this module)."""
    h = hashlib.sha256()
    for mod in (exact, plants):
        h.update(Path(str(mod.__file__)).read_bytes())
    h.update(Path(__file__).read_bytes())
    return int(h.hexdigest()[:15], 16)


#: The stamp compiled into the kernel as a constant: a kernel loaded from numba's cache that returns another
#: one was built from other sources.
_STAMP = _source_stamp()
_INF = math.inf  # a robot limit that is off
_SOLVE: Any = None  # exact._solve, set by _kernel() (a global: numba compiles it in as a function)
_prange: Callable[..., Any] = range  # numba.prange, set by _kernel()


@functools.cache
def _kernel() -> Callable[..., int] | None:
    """The compiled batch kernel (compiled once per machine, then loaded from numba's disk cache), or None
    (with a one-time ``RuntimeWarning``) if numba cannot compile it."""
    global _SOLVE, _prange
    try:
        with warnings.catch_warnings():  # numba may warn on import, compilation, caching or its thread pool
            warnings.simplefilter("ignore")
            import numba
            from numba.extending import register_jitable

            _SOLVE = exact.jitable()
            _prange = numba.prange
            for fn in (euler_step, arc_step, _leaf, _pairwise, _sum_sq, _max_abs, _robot):
                register_jitable(fn)
            f8, i8, i1, b1 = numba.types.float64, numba.types.int64, numba.types.int8, numba.types.boolean
            arr = numba.types.Array
            sig = i8(arr(f8, 3, "C"), arr(f8, 2, "C"), arr(f8, 2, "C"), arr(i8, 1, "C"), arr(f8, 2, "C"),
                     arr(i8, 1, "C"), arr(f8, 2, "C"), arr(f8, 2, "C"), arr(i8, 2, "C"), arr(i8, 1, "C"), b1,
                     arr(f8, 3, "C"), arr(i1, 2, "C"), arr(f8, 2, "C"))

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

    ``reference (N,)``: index of each robot's reference; ``start (N, 3)``: pose (m, m, rad); ``floats (N, 13)``
    and ``ints (N, 4)``: the per-robot settings in the kernel's layout.
    """

    reference: np.ndarray
    start: np.ndarray
    floats: np.ndarray
    ints: np.ndarray

    def __len__(self) -> int:
        return int(self.reference.shape[0])

    @classmethod
    def build(
        cls, reference: Sequence[int] | np.ndarray, start: Any, *, limits: Any = (0.5, 0.45),
        gains: Any = (0.92, 0.94, 1.0, 1.0), heading_lookahead: str | Sequence[str] = "predict",
        keep_curvature: Any = False, sample_time: Any = math.nan, plant: str | Sequence[str] = "arc",
        disturbance: str | Sequence[str] = "none",
        disturbance_params: Any = (0.0, 0.0), actuator: Any = (math.inf, math.inf), threshold: Any = 0.05,
        steady_after: Any = math.nan,
    ) -> Fleet:
        """Validate and pack. Each setting is one value for every robot or one per robot.

        Parameters
        ----------
        reference : (N,) index of each robot's reference in the list given to :func:`simulate_batch`.
        start : (N, 3) start poses (x m, y m, theta rad).
        limits : (2,) or (N, 2): ``v_max`` m/s, ``w_max`` rad/s (Eqs. 23-25).
        gains : (4,) or (N, 4): ``kv_min, kw_min, kv_max, kw_max`` (Eqs. 23-24).
        heading_lookahead : ``predict``, ``previous`` or ``same`` (docs/design.md), or one per robot.
        keep_curvature : bool or (N,).
        sample_time : T0 of the controller and plant, s (NaN: the reference's; ``simulate`` requires them to
            agree to 1e-12).
        plant : ``euler`` or ``arc`` (or one per robot).
        disturbance : ``none``, ``eq26`` (params: factor) or ``slip`` (params: slip_v, slip_w).
        disturbance_params : (2,) or (N, 2).
        actuator : (2,) or (N, 2): clipping of what is applied, m/s and rad/s (inf: none).
        threshold : convergence threshold, m.
        steady_after : start of the steady window, s (NaN: summarize's default).
        """
        ref = np.asarray(reference, dtype=np.int64).reshape(-1)
        n = ref.shape[0]
        st = _column("start", start, n, float, 3)
        lim = _column("limits", limits, n, float, 2)
        gn = _column("gains", gains, n, float, 4)
        dp = _column("disturbance_params", disturbance_params, n, float, 2)
        act = _column("actuator", actuator, n, float, 2)
        thr = _column("threshold", threshold, n, float)
        steady = _column("steady_after", steady_after, n, float)
        t0 = _column("sample_time", sample_time, n, float)
        for name, a in (("start", st), ("limits", lim), ("gains", gn), ("disturbance_params", dp),
                        ("threshold", thr)):
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name}: must be finite")
        if np.any((t0 <= 0) | np.isinf(t0)) or np.any(lim <= 0) or np.any(act <= 0) or np.any(thr <= 0) \
                or np.any(steady < 0):
            raise ValueError("sample_time, limits, actuator, threshold: must be > 0; steady_after: >= 0")
        if np.any((gn < 0) | (gn > 1)) or np.any(gn[:, 0] > gn[:, 2]) or np.any(gn[:, 1] > gn[:, 3]):
            raise ValueError("gains: expected 0 <= kv_min <= kv_max <= 1 and 0 <= kw_min <= kw_max <= 1")
        if np.any(ref < 0):
            raise ValueError("reference: indices must be >= 0")
        floats = np.column_stack((t0, lim, gn, dp, act, thr, steady))
        ints = np.column_stack((
            _codes("heading_lookahead", heading_lookahead, MODES, n),
            _column("keep_curvature", keep_curvature, n, bool).astype(np.int64),
            _codes("plant", plant, PLANTS, n), _codes("disturbance", disturbance, DISTURBANCES, n)))
        return cls(ref, st, np.ascontiguousarray(floats, dtype=float), np.ascontiguousarray(ints, dtype=np.int64))


@dataclass(frozen=True, eq=False)
class BatchResult:
    """What :func:`simulate_batch` returns.

    ``metrics``: :data:`METRICS` by name, arrays of shape (N,) (``convergence_time`` NaN where the run never
    converges). ``log (N, 12, L)`` and ``status (N, L)`` (status codes of ``exact.STATUSES``): every robot's
    time series, padded to the longest reference (None in metrics-only mode). ``wall_s``: the kernel's wall
    time; ``robot_samples``: the samples it simulated.
    """

    fleet: Fleet
    references: list[Reference]
    metrics: dict[str, np.ndarray]
    wall_s: float
    robot_samples: int
    log: np.ndarray | None = None
    status: np.ndarray | None = None
    _reach: dict[int, float | None] = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return len(self.fleet)

    @property
    def us_per_sample(self) -> float:
        """Wall time per robot-sample, microseconds (what ``solve_time_us`` holds for batched runs)."""
        return 1e6 * self.wall_s / self.robot_samples if self.robot_samples else math.nan

    def summary(self, i: int) -> dict[str, Any]:
        """Robot ``i``'s summary: the keys and values of :func:`boundtrack.sim.metrics.summarize`, except that
        the ``solve_time_us_*`` entries hold the batch's wall time per robot-sample (:attr:`us_per_sample`)."""
        m = {k: float(v[i]) for k, v in self.metrics.items()}
        ref = self.references[int(self.fleet.reference[i])]
        tc = None if math.isnan(m["convergence_time"]) else m["convergence_time"]
        start = (float(self.fleet.start[i, 0]), float(self.fleet.start[i, 1]))
        v_max = float(self.fleet.floats[i, _F_VMAX])
        n = int(m["samples"])
        t = ref.t[0] + ref.sample_time * np.arange(n)
        bound = reach_bound(t, ref.xy[:n], start, v_max)
        us = self.us_per_sample
        out: dict[str, Any] = {"samples": n, "sample_time": ref.sample_time}
        for k in ("duration", "cost", "cost_v", "cost_w", "cost_law", "cost_applied", "max_abs_v", "max_abs_w",
                  "max_abs_v_cmd", "max_abs_w_cmd", "max_abs_v_applied", "max_abs_w_applied"):
            out[k] = m[k]
        out.update({
            "violations": int(m["violations"]), "iae": m["iae"], "max_error": m["max_error"],
            "max_abs_error_x": m["max_abs_error_x"], "max_abs_error_y": m["max_abs_error_y"],
            "convergence_threshold": float(self.fleet.floats[i, _F_THR]), "convergence_time": tc,
            "reach_bound": bound, "convergence_ratio": None if (tc is None or not bound) else tc / bound,
            "steady_after": m["steady_after"], "error_after_convergence_max": m["error_after_convergence_max"],
            "error_after_convergence_mean": m["error_after_convergence_mean"],
            "status_counts": {s: int(m[f"status_{s}"]) for s in Status.ALL if m.get(f"status_{s}", 0.0)},
            "solve_time_us_median": us, "solve_time_us_p99": us, "solve_time_us_max": us,
        })
        return out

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
        cols["status"] = np.array(STATUSES, dtype=str)[self.status[i, :n]]
        cols["solve_time_us"] = np.full(n, self.us_per_sample)
        f = self.fleet.floats[i]
        plant = next(k for k, v in PLANTS.items() if v == self.fleet.ints[i, _I_PLANT])
        dist = next(k for k, v in DISTURBANCES.items() if v == self.fleet.ints[i, _I_DIST])
        x, y, th = cols["x"][-1], cols["y"][-1], cols["theta"][-1]
        # The state after the last sample: one more plant step from the last pose with the last command.
        step = euler_step if plant == "euler" else arc_step
        t0 = float(f[_F_T0]) if not math.isnan(f[_F_T0]) else ref.sample_time
        final = step(float(x), float(y), float(th), t0, float(cols["v_applied"][-1]),
                     float(cols["w_applied"][-1]))
        meta: dict[str, object] = {"controller": "boundtrack", "plant": plant,
                                   "disturbance": None if dist == "none" else dist, "final_state": list(final)}
        return RunResult(name=name, sample_time=ref.sample_time, columns=cols, reference=ref, meta=meta,
                         limits=Limits(float(f[_F_VMAX]), float(f[_F_WMAX])))


def _pack(references: Sequence[Reference]) -> tuple[np.ndarray, ...]:
    """The references as padded arrays: points with the law's two look-ahead points (Reference.window),
    Vd, Wd, lengths, and (t[0], T0)."""
    width = max(len(r) for r in references)
    m = len(references)
    pts = np.zeros((m, width + 2, 2))
    rv = np.zeros((m, width))
    rw = np.zeros((m, width))
    for j, r in enumerate(references):
        n = len(r)
        pts[j, :n] = r.xy
        pts[j, n:n + 2] = r.window(n - 1)[1:]
        rv[j, :n], rw[j, :n] = r.v, r.w
    lens = np.array([len(r) for r in references], dtype=np.int64)
    times = np.array([(float(r.t[0]), float(r.sample_time)) for r in references]).reshape(m, 2)
    return pts, rv, rw, lens, times


def _blocks(n: int, threads: int) -> np.ndarray:
    """Robot index bounds of the blocks the threads share (about 8 blocks a thread, for balance)."""
    size = max(1, -(-n // max(1, 8 * threads)))
    return np.arange(0, n + size, size, dtype=np.int64) if n else np.zeros(1, dtype=np.int64)


def _run(kernel: Any, fleet: Fleet, references: Sequence[Reference], *, logs: bool,
         threads: int = 1) -> tuple[int, dict[str, np.ndarray], np.ndarray | None, np.ndarray | None]:
    pts, rv, rw, lens, times = _pack(references)
    n = len(fleet)
    width = pts.shape[1] - 2
    log = np.empty((n, len(LOG_COLUMNS), width)) if logs else np.empty((0, len(LOG_COLUMNS), 1))
    status = np.zeros((n, width), dtype=np.int8) if logs else np.zeros((0, 1), dtype=np.int8)
    metrics = np.empty((n, _N_METRICS))
    floats = fleet.floats.copy()
    unset = np.isnan(floats[:, _F_T0])
    floats[unset, _F_T0] = times[fleet.reference[unset], 1]
    stamp = kernel(pts, rv, rw, lens, times, fleet.reference, fleet.start, floats, fleet.ints,
                   _blocks(n, threads), logs, log, status, metrics)
    return int(stamp), {k: metrics[:, j] for j, k in enumerate(METRICS)}, (log if logs else None), \
        (status if logs else None)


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
    if len(fleet) and int(fleet.reference.max()) >= len(refs):
        raise ValueError(f"reference: index {int(fleet.reference.max())} out of range for {len(refs)} references")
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
        _, metrics, log, status = _run(kernel, fleet, refs, logs=logs, threads=use)
        wall = time.perf_counter() - tic
    finally:
        numba.set_parallel_chunksize(chunk)
        numba.set_num_threads(saved)
    samples = int(np.sum(metrics["samples"])) if len(fleet) else 0
    return BatchResult(fleet, refs, metrics, wall, samples, log, status)


_WARM_REF = Reference(0.1, np.array([0.0, 0.1]), np.array([[0.0, 0.0], [0.01, 0.0]]), np.zeros(2), np.zeros(2),
                      np.zeros(2))

__all__ = ["PLANTS", "DISTURBANCES", "METRICS", "LOG_COLUMNS", "Fleet", "BatchResult", "simulate_batch",
           "available"]
