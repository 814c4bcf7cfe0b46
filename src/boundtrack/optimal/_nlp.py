"""Open-loop optimal tracking with full preview: the lowest IAE any controller could reach.

The problem, for a reference ``pd(0..N-1)``, a start pose ``p(0)``, sample time ``T0`` and bounds
``|V| <= v_max``, ``|W| <= w_max`` (see ``docs/optimal.md``)::

    minimise    IAE = T0 * sum_{n=0}^{N-1} |pd(n) - p(n)|           (the comparison's ``iae``)
    over        V(0..N-2), W(0..N-2)
    subject to  q(n+1) = f(q(n), d_n(V(n), W(n)))                  (the simulator's plant, zero-order hold)
                |V(n)| <= v_max, |W(n)| <= w_max, q(0) = the plant's initial state at the start pose

where ``q`` is the plant state (its first three entries the pose ``p, theta``) and ``d_n`` the (deterministic)
disturbance on the applied velocities. With robot limits (a :class:`~boundtrack.core.params.Limits` with
``a_max``, ``alpha_max`` or ``wheel_speed_max``), the applied commands ``a_n = d_n(V(n), W(n))`` also hold them,
as linear constraints from the robot at rest (``a_{-1} = (0, 0)``)::

                |a_n,V - a_{n-1},V| <= a_max T0,  |a_n,W - a_{n-1},W| <= alpha_max T0,
                |a_n,V +- a_n,W b/2| <= wheel_speed_max

so the actuators of the ``actuator`` plant (which hold them for every controller) pass the commands unchanged,
and the replay runs through that plant. The last command ``V(N-1), W(N-1)`` moves the robot to ``p(N)``, which
no IAE sample sees; it is set to ``V(N-2), W(N-2)``.

The non-smooth ``|.|`` is replaced by an exact smooth lifting: a slack ``e_n >= 0`` and a direction
``(c_n, s_n)`` in the unit disc with ``p(n) - pd(n) = e_n (c_n, s_n)``, minimising ``sum e_n``. Any feasible
``e_n`` is ``>= |pd(n) - p(n)|`` and the minimum pushes it onto that value, so the optimum is that of the IAE.
(The second-order cone written as ``e_n^2 >= dx^2 + dy^2`` is equivalent but has no KKT point where the robot
is exactly on the reference: its multiplier ``1 / (2 e_n)`` diverges and IPOPT stalls there; the lifted form
keeps the constraint Jacobian of full rank and the multipliers bounded.) Direct transcription: the plant
states of samples 1..N-1 are decision variables and each step of the plant is an equality constraint
(multiple shooting with one sample per interval). IPOPT runs with ``bound_relax_factor = 0``, so the bounds
and ``e_n >= 0`` hold exactly rather than within IPOPT's default relaxation of 1e-8.

IPOPT is a local method and the problem is not convex (headings, the bilinear lifting, a non-linear plant),
so the result is an **upper estimate** of the true optimum: several warm starts (:data:`STARTS`: forwards and
backwards, turning either way) and a few seeded basin hops are solved and the best verified one kept.

Every solution is **verified**: its commands are replayed through the real simulator
(:func:`boundtrack.sim.simulate` with :func:`boundtrack.sim.make_plant`) and the IAE recomputed by
:func:`boundtrack.sim.metrics.summarize`; that value is reported, and a solution whose replayed IAE differs
from the NLP's objective by more than :data:`VERIFY_RTOL` (relative, with an absolute floor of
:data:`VERIFY_ATOL` m times the duration) is flagged as a failure.

The optimum is **non-causal**: every command is chosen knowing the whole reference (and the disturbance) in
advance. It is a bound on what a controller can reach, not a controller.

CasADi (with IPOPT) is an optional dependency, ``pip install 'boundtrack[optimal]'``, imported when a solve
starts.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from boundtrack.control.base import Command, Pose, Status, check_pose
from boundtrack.control.tracker import ConstrainedController
from boundtrack.core.params import Limits, check_positive
from boundtrack.core.reference import Reference
from boundtrack.sim.disturbance import Disturbance, ProportionalToReference, WheelSlip
from boundtrack.sim.loop import simulate
from boundtrack.sim.metrics import summarize
from boundtrack.sim.plants import ActuatorPlant, ArcPlant, EulerPlant, PioneerPlant, make_plant, pioneer_steps

#: IPOPT return statuses that count as solved (anything else is a failure, reported as such).
SOLVED: frozenset[str] = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level"})
#: Built-in warm starts, in the order they are tried (see :func:`optimal_tracking`).
STARTS: tuple[str, ...] = ("boundtrack", "reference", "turn-left", "turn-right", "boundtrack-reversed",
                           "turn-left-reversed", "turn-right-reversed")
#: Perturbation of the incumbent in a hop, as fractions of (v_max, w_max): i.i.d. normal per sample.
HOP_SCALE: tuple[float, float] = (0.2, 0.4)
#: Relative tolerance between the NLP's objective and the IAE of the replayed commands.
VERIFY_RTOL = 1e-6
#: Absolute floor of that tolerance: this mean position error (m), times the duration (s).
VERIFY_ATOL = 1e-9
#: Below this half-turn |W T0| / 2 (rad) the arc plant's sin(h)/h is evaluated by its Taylor series.
SINC_SERIES_MAX = 0.5
#: Bump when the formulation changes: part of every cache key, so old cached optima are never reused.
FORMULATION_VERSION = 1


def _import_casadi() -> Any:
    try:
        import casadi
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise ImportError("the optimal-control bound needs casadi: pip install 'boundtrack[optimal]'") from exc
    return casadi


@dataclass(frozen=True, slots=True)
class Attempt:
    """One IPOPT solve from one warm start.

    ``warm_iae`` is the IAE (m s) of the warm start itself; ``iae`` that of the solution replayed through
    the simulator, ``iae_nlp`` the NLP's objective; ``verified`` says they agree (:data:`VERIFY_RTOL`);
    ``success`` is ``status in SOLVED and verified``; ``seconds`` the IPOPT wall time.
    """

    start: str
    status: str
    success: bool
    verified: bool
    iae: float
    iae_nlp: float
    warm_iae: float
    iterations: int
    seconds: float


@dataclass(frozen=True, eq=False)
class OptimalResult:
    """The best solve of :func:`optimal_tracking` (an upper estimate of the optimum; see the module doc).

    Attributes
    ----------
    v, w : (N,) arrays, m/s and rad/s: the commands, inside the bounds (the last repeats the one before).
    states : (N+1, 3) array: the pose ``(x m, y m, theta rad)`` at samples 0..N, replayed through the plant.
    error : (N,) array, m: ``|pd(n) - p(n)|`` of the replay, the samples of the IAE.
    iae : the IAE (m s) of the replay, by :func:`boundtrack.sim.metrics.summarize` (the comparison's metric).
    iae_nlp : the NLP's objective (m s) at the solution.
    status : IPOPT's return status of the kept solve; ``success`` is True only when it is in :data:`SOLVED`
        *and* the replay verified the objective; ``message`` explains a failure.
    iterations : IPOPT iterations of the kept solve; ``solve_seconds`` wall time of the whole call (s).
    start : name of the warm start that gave the kept solve; ``attempts`` every solve, in order.
    plant, sample_time, limits : what the problem was solved for (``limits`` as given: a ``Limits`` when
        robot limits were held).
    """

    v: np.ndarray
    w: np.ndarray
    states: np.ndarray
    error: np.ndarray
    iae: float
    iae_nlp: float
    status: str
    success: bool
    iterations: int
    solve_seconds: float
    start: str
    attempts: tuple[Attempt, ...]
    message: str
    plant: str
    sample_time: float
    limits: Limits


class _Replay:
    """An open-loop 'controller' that sends given commands: so the simulator itself replays a solution."""

    name = "optimal"
    limits = None  # the solution is inside them already; the run is judged against the scenario's

    def __init__(self, v: np.ndarray, w: np.ndarray, sample_time: float) -> None:
        self._v, self._w = v.tolist(), w.tolist()
        self.sample_time = sample_time

    def reset(self) -> None:
        pass

    def warmup(self) -> None:
        """Nothing to build ahead of the first sample."""

    def step(self, pose: Pose, reference: Reference, n: int) -> Command:
        v, w = self._v[n], self._w[n]
        return Command(v, w, v, w, math.nan, math.nan, Status.FREE)


def robot_limits_of(limits: Limits) -> Limits | None:
    """``limits`` when it is a :class:`Limits` with a robot limit (acceleration, wheel speeds), else None."""
    return limits if limits.has_robot_limits else None


def _sim_plant(plant_name: str, sample_time: float, limits: Limits) -> Any:
    """The simulator's plant of the problem: ``plant_name``, inside the actuators when robot limits are held."""
    base = make_plant(plant_name, sample_time)
    robot = robot_limits_of(limits)
    return base if robot is None else ActuatorPlant(base, robot)


def _check_disturbance(disturbance: Disturbance | None) -> None:
    if disturbance is not None and not isinstance(disturbance, (ProportionalToReference, WheelSlip)):
        raise ValueError(f"disturbance: the optimum needs a deterministic one (eq26, slip), got "
                         f"{getattr(disturbance, 'name', type(disturbance).__name__)!r}")


#: The Pioneer's step compiled to C, by (T0, inner step, parameters): one compile per process (see
#: :func:`_pioneer_step`). CasADi keeps a function's derivatives only while something uses them, so the last
#: solver built on each is kept too (else every new problem compiles them again).
_COMPILED: dict[tuple[float, ...], Any] = {}
_IN_USE: dict[tuple[float, ...], Any] = {}
#: C compiler flags of that compile.
JIT_FLAGS: tuple[str, ...] = ("-O2",)


def _pioneer_step(ca: Any, plant: PioneerPlant, step: Any) -> Any:
    """``step`` (the Pioneer's SX step) and its derivatives compiled to C by the system's C compiler.

    The NLP of a Pioneer group evaluates 20 RK4 sub-steps per sample and their second derivatives at every
    IPOPT iteration; CasADi's interpreter takes ~0.25 s an iteration for 600 samples, the compiled step ~0.03 s.
    The compile (~20 s, first solve of a process) is kept for the process. Without a working compiler the
    interpreted ``step`` is returned: the same function, only slower."""
    key = _pioneer_key(plant)
    if key not in _COMPILED:
        # The C source and objects go to the system's temporary directory, not the caller's working directory
        # (CasADi's default), where a run killed mid-compile would leave them.
        flags = {"flags": list(JIT_FLAGS), "verbose": False, "directory": tempfile.gettempdir() + os.sep}
        opts = {"jit": True, "compiler": "shell", "jit_options": flags, "jit_temp_suffix": True,
                "der_options": {"jit": True, "compiler": "shell", "jit_options": flags}}
        q, u = ca.SX.sym("q", 5), ca.SX.sym("u", 2)
        try:
            _COMPILED[key] = ca.Function("pioneer_step", [q, u], [step(q, u)], opts)
        except RuntimeError:  # no C compiler (or it failed): interpret
            _COMPILED[key] = step
    return _COMPILED[key]


def _pioneer_key(plant: PioneerPlant) -> tuple[float, ...]:
    return (plant.sample_time, plant.inner_step, *plant.params)


def _symbolic_step(ca: Any, plant: EulerPlant | ArcPlant | PioneerPlant) -> tuple[Any, int]:
    """The plant's ``step`` as a CasADi function ``F(q, u) -> q+`` and the state size (same maths as sim)."""
    t0 = plant.sample_time
    if isinstance(plant, PioneerPlant):
        nx = 5
        q = ca.SX.sym("q", nx)
        u = ca.SX.sym("u", 2)
        t1, t2, t3, t4, t5, t6 = plant.params
        k = pioneer_steps(plant.sample_time, plant.inner_step)
        h = plant.sample_time / k

        def f(s: Any) -> Any:
            th, sp, om = s[2], s[3], s[4]
            return ca.vertcat(sp * ca.cos(th), sp * ca.sin(th), om,
                              (t3 / t1) * om * om - (t4 / t1) * sp + u[0] / t1,
                              -(t5 / t2) * sp * om - (t6 / t2) * om + u[1] / t2)

        s = q
        for _ in range(k):  # RK4 with the simulator's inner step
            a = f(s)
            b = f(s + 0.5 * h * a)
            c = f(s + 0.5 * h * b)
            d = f(s + h * c)
            s = s + h / 6 * (a + 2 * b + 2 * c + d)
        return _pioneer_step(ca, plant, ca.Function("step", [q, u], [s])), nx
    nx = 3
    q = ca.SX.sym("q", nx)
    u = ca.SX.sym("u", 2)
    x, y, th, v, w = q[0], q[1], q[2], u[0], u[1]
    if isinstance(plant, EulerPlant):
        nxt = ca.vertcat(x + t0 * v * ca.cos(th), y + t0 * v * ca.sin(th), th + t0 * w)
    else:
        # Arc: chord v T0 sin(h)/h along the mid-heading, h = W T0 / 2. sin(h)/h is smooth but 0/0 at h = 0:
        # below SINC_SERIES_MAX its Taylor series to h^12 (remainder < 0.5^14 / 15! ~ 5e-17), above it
        # sin(h)/h with a denominator kept away from 0 in the branch not taken (if_else evaluates both, and
        # a NaN in the unused branch would still poison the derivatives).
        half = 0.5 * t0 * w
        h2 = half * half
        series = 1.0
        term = 1.0
        for j in range(1, 7):
            term = -term / ((2 * j) * (2 * j + 1))
            series = series + term * h2 ** j
        small = ca.fabs(half) < SINC_SERIES_MAX
        safe = ca.if_else(small, 1.0, half)
        sinc = ca.if_else(small, series, ca.sin(safe) / safe)
        c = v * t0 * sinc
        nxt = ca.vertcat(x + c * ca.cos(th + half), y + c * ca.sin(th + half), th + 2 * half)
    return ca.Function("step", [q, u], [nxt]), nx


def _rollout(plant: Any, start: tuple[float, float, float], v: np.ndarray, w: np.ndarray,
             reference: Reference, disturbance: Disturbance | None) -> np.ndarray:
    """Full plant states (len(v)+1, nx) under the commands, through the simulator's own ``plant.step``."""
    state = plant.initial(start)
    out = [state]
    for n in range(v.size):
        va, wa = float(v[n]), float(w[n])
        if disturbance is not None:
            va, wa = disturbance.apply(n, va, wa, reference)
        state = plant.step(state, va, wa)
        out.append(state)
    return np.asarray(out, dtype=float)


def _replay(v: np.ndarray, w: np.ndarray, reference: Reference, start: tuple[float, float, float], plant_name: str,
            limits: Limits, disturbance: Disturbance | None) -> tuple[float, np.ndarray, np.ndarray]:
    """IAE (m s) by ``summarize``, error (N,) and poses (N+1, 3) of the commands run through ``simulate`` (in
    the actuators when robot limits are held: they pass commands that hold the limits unchanged)."""
    t0 = reference.sample_time
    run = simulate(_Replay(v, w, t0), _sim_plant(plant_name, t0, limits), reference, start,
                   disturbance=disturbance, name="optimal-replay")
    iae = float(summarize(run, v_max=limits.v_max, w_max=limits.w_max)["iae"])
    final = np.asarray(run.meta["final_state"], dtype=float)[:3]
    poses = np.vstack((np.column_stack((run["x"], run["y"], run["theta"])), final))
    return iae, np.asarray(run["error"], dtype=float), poses


class _Problem:
    """The transcribed NLP for one (reference, start, plant, limits, disturbance); solved from many starts."""

    def __init__(self, reference: Reference, start: tuple[float, float, float], plant_name: str,
                 limits: Limits, disturbance: Disturbance | None, options: Mapping[str, Any]) -> None:
        ca = _import_casadi()
        self.ca = ca
        self.reference, self.start, self.limits, self.disturbance = reference, start, limits, disturbance
        self.plant_name = plant_name
        self.plant = make_plant(plant_name, reference.sample_time)
        step, nx = _symbolic_step(ca, self.plant)
        n = len(reference)
        m = n - 1  # commands 0..N-2 and states/errors of samples 1..N-1 matter
        self.n, self.m, self.nx = n, m, nx
        # The disturbance per sample, in SX (cheap element-wise), as one function of all commands.
        usx = ca.SX.sym("u", 2, m)
        cols = []
        for k in range(m):
            va, wa = usx[0, k], usx[1, k]
            if disturbance is not None:
                va, wa = disturbance.apply(k, va, wa, reference)
            cols.append(ca.vertcat(va, wa))
        apply = ca.Function("applied", [usx], [ca.horzcat(*cols)])
        # The NLP in MX around one mapped plant step: its derivatives stay those of one sample's function
        # (the pioneer's 20 RK4 sub-steps are not inlined N times); arc and euler are then expanded to SX.
        q = ca.MX.sym("q", nx, m)
        u = ca.MX.sym("u", 2, m)
        e = ca.MX.sym("e", m)
        dirs = ca.MX.sym("c", 2, m)
        q0 = ca.DM(list(self.plant.initial(start)))
        prev = ca.horzcat(q0, q[:, :-1]) if m > 1 else q0
        applied = apply(u)
        dyn = q - step.map(m)(prev, applied)
        ref = reference.xy[1:]
        # |pd - p| <= e as p - pd = e (c, s), c^2 + s^2 <= 1, e >= 0 (see the module doc).
        lift = q[0:2, :] - ca.DM(ref.T) - ca.repmat(e.T, 2, 1) * dirs
        disc = ca.sum1(dirs * dirs).T
        z = ca.vertcat(ca.vec(q), ca.vec(u), e, ca.vec(dirs))
        rows, lo, hi = self._robot_rows(ca, applied, m, reference.sample_time)
        g = ca.vertcat(ca.vec(dyn), ca.vec(lift), disc, *rows)
        self.e0 = float(np.hypot(*(reference.xy[0] - np.asarray(start[:2]))))
        opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                "expand": not isinstance(self.plant, PioneerPlant)}
        opts.update({f"ipopt.{k}": val for k, val in options.items()})
        self.solver = ca.nlpsol("optimal_tracking", "ipopt", {"x": z, "f": ca.sum1(e), "g": g}, opts)
        if isinstance(self.plant, PioneerPlant):
            _IN_USE[_pioneer_key(self.plant)] = self.solver
        inf = math.inf
        self.lbz = np.concatenate((np.full(nx * m, -inf), np.tile([-limits.v_max, -limits.w_max], m),
                                   np.zeros(m), np.full(2 * m, -inf)))
        self.ubz = np.concatenate((np.full(nx * m, inf), np.tile([limits.v_max, limits.w_max], m),
                                   np.full(3 * m, inf)))
        self.lbg = np.concatenate((np.zeros((nx + 2) * m), np.full(m, -inf), *lo))
        self.ubg = np.concatenate((np.zeros((nx + 2) * m), np.ones(m), *hi))

    def _robot_rows(self, ca: Any, applied: Any, m: int, t0: float) -> tuple[list[Any], list[Any], list[Any]]:
        """The robot limits on the applied commands (2, m) as constraint rows and their bounds (module doc)."""
        robot = robot_limits_of(self.limits)
        rows: list[Any] = []
        lo: list[np.ndarray] = []
        hi: list[np.ndarray] = []
        if robot is None:
            return rows, lo, hi
        prev = ca.horzcat(ca.DM.zeros(2, 1), applied[:, :-1]) if m > 1 else ca.DM.zeros(2, 1)
        step = applied - prev  # from the robot at rest before sample 0
        for k, bound in ((0, robot.a_max), (1, robot.alpha_max)):
            if bound is not None:
                rows.append(step[k, :].T)
                lo.append(np.full(m, -bound * t0))
                hi.append(np.full(m, bound * t0))
        if robot.wheel_speed_max is not None and robot.track_width is not None:
            half = 0.5 * robot.track_width
            for sign in (1.0, -1.0):
                rows.append((applied[0, :] + sign * half * applied[1, :]).T)
                lo.append(np.full(m, -robot.wheel_speed_max))
                hi.append(np.full(m, robot.wheel_speed_max))
        return rows, lo, hi

    def solve(self, name: str, v: np.ndarray, w: np.ndarray) -> tuple[Attempt, np.ndarray, np.ndarray]:
        """Solve from the warm start ``(v, w)`` (N,) (clipped to the bounds); returns the attempt and (v, w)."""
        lim, ref, t0, m = self.limits.bounds(), self.reference, self.reference.sample_time, self.m
        v = np.clip(np.asarray(v, dtype=float), -lim.v_max, lim.v_max)
        w = np.clip(np.asarray(w, dtype=float), -lim.w_max, lim.w_max)
        states = _rollout(self.plant, self.start, v[:m], w[:m], ref, self.disturbance)  # warm start: may break
        # a robot limit (IPOPT starts from infeasible points); the replay below runs through the actuators
        err = np.hypot(ref.xy[1:, 0] - states[1:, 0], ref.xy[1:, 1] - states[1:, 1])
        warm_iae = t0 * (self.e0 + float(np.sum(err)))
        e0 = err + 1e-3
        d0 = (states[1:, :2] - ref.xy[1:]) / e0[:, None]
        z0 = np.concatenate((states[1:].ravel(), np.column_stack((v[:m], w[:m])).ravel(), e0, d0.ravel()))
        tic = time.perf_counter()
        sol = self.solver(x0=z0, lbx=self.lbz, ubx=self.ubz, lbg=self.lbg, ubg=self.ubg)
        seconds = time.perf_counter() - tic
        stats = self.solver.stats()
        status = str(stats.get("return_status", "unknown"))
        zs = np.asarray(sol["x"]).ravel()
        uz = zs[self.nx * m: self.nx * m + 2 * m].reshape(m, 2)
        vs = np.clip(np.append(uz[:, 0], uz[-1, 0]), -lim.v_max, lim.v_max)
        ws = np.clip(np.append(uz[:, 1], uz[-1, 1]), -lim.w_max, lim.w_max)
        iae_nlp = t0 * (self.e0 + float(np.asarray(sol["f"]).item()))
        if not np.all(np.isfinite(zs)):  # IPOPT diverged: keep the (clipped, feasible) warm start's commands
            vs, ws = v, w
        iae, _, _ = _replay(vs, ws, ref, self.start, self.plant_name, self.limits, self.disturbance)
        tol = VERIFY_RTOL * abs(iae) + VERIFY_ATOL * self.n * t0
        verified = bool(math.isfinite(iae) and math.isfinite(iae_nlp) and abs(iae - iae_nlp) <= tol)
        att = Attempt(start=name, status=status, success=status in SOLVED and verified, verified=verified,
                      iae=iae, iae_nlp=iae_nlp, warm_iae=warm_iae, iterations=int(stats.get("iter_count", -1)),
                      seconds=seconds)
        return att, vs, ws


def _builtin_start(name: str, reference: Reference, start: tuple[float, float, float], plant_name: str,
                   limits: Limits,
                   disturbance: Disturbance | None) -> tuple[np.ndarray, np.ndarray] | None:
    """The warm start ``name`` of :data:`STARTS` as commands (N,), or None when it would repeat another."""
    t0 = reference.sample_time
    if name.endswith("-reversed") and name in STARTS:
        # Driving backwards: the same start for a robot turned by pi, with V negated. A robot at heading
        # th - pi sending (-V, W) moves exactly as one at th sending (V, W) (Eq. 1 and the arc are symmetric).
        x, y, th = start
        cmd = _builtin_start(name.removesuffix("-reversed"), reference, (x, y, th + math.pi), plant_name, limits,
                             disturbance)
        return None if cmd is None else (-cmd[0], cmd[1])
    if name == "boundtrack":  # the constrained controller's own closed-loop run (feasible by construction)
        return _closed_loop(reference, start, plant_name, limits, disturbance, 0)
    if name == "reference":  # the reference's own velocities (Eqs. 13-14), open loop, clipped to the bounds
        return reference.v.copy(), reference.w.copy()
    if name in ("turn-left", "turn-right"):
        # Turn on the spot at +-w_max until facing pd(0), then the constrained controller from there: the two
        # ways round, which the first two starts cannot both represent (a source of distinct local optima).
        bearing = math.atan2(reference.xy[0, 1] - start[1], reference.xy[0, 0] - start[0])
        ccw = (bearing - start[2]) % (2 * math.pi)
        angle, sign = (ccw, 1.0) if name == "turn-left" else (2 * math.pi - ccw, -1.0)
        k = int(math.ceil(angle / (limits.w_max * t0) - 1e-9))
        if k <= 0 or k >= len(reference) - 2:
            return None
        pose = (float(start[0]), float(start[1]), float(start[2]) + sign * limits.w_max * t0 * k)
        v, w = _closed_loop(reference, pose, plant_name, limits, disturbance, k)
        return np.concatenate((np.zeros(k), v)), np.concatenate((np.full(k, sign * limits.w_max), w))
    raise ValueError(f"starts: expected names from {', '.join(STARTS)}, got {name!r}")


def _closed_loop(reference: Reference, start: tuple[float, float, float], plant_name: str,
                 limits: Limits, disturbance: Disturbance | None, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Commands of the constrained controller run from sample ``k`` on (the disturbance shifted with it)."""
    t0 = reference.sample_time
    ref = reference if k == 0 else reference.shifted(k)
    dist = disturbance
    if disturbance is not None and k:
        dist = _Shifted(disturbance, reference, k)
    # With robot limits the controller holds them in its NLP (and starts at rest, like the actuators).
    run = simulate(ConstrainedController(limits, t0), _sim_plant(plant_name, t0, limits), ref, start,
                   disturbance=dist,
                   name="optimal-warm-start")
    return np.asarray(run["v"], dtype=float), np.asarray(run["w"], dtype=float)


@dataclass(frozen=True)
class _Shifted:
    """``disturbance`` as seen by a run that starts at sample ``k`` of ``reference``."""

    inner: Disturbance
    reference: Reference
    k: int

    @property
    def name(self) -> str:
        return self.inner.name

    def apply(self, n: int, v: float, w: float, reference: Reference) -> tuple[float, float]:
        return self.inner.apply(n + self.k, v, w, self.reference)


def optimal_tracking(
    reference: Reference, start: Sequence[float], plant_name: str, limits: Limits, *,
    disturbance: Disturbance | None = None, warm_start: Mapping[str, tuple[Any, Any]] | None = None,
    starts: Sequence[str] = STARTS, hops: int = 2, seed: int = 0, max_iter: int = 3000, tol: float = 1e-10,
    ipopt_options: Mapping[str, Any] | None = None,
) -> OptimalResult:
    """The open-loop optimal commands with full preview and their IAE: a bound for every controller.

    Parameters
    ----------
    reference : the N samples ``pd(n)`` (m) at T0 = ``reference.sample_time`` (s).
    start : the robot's pose at sample 0, ``(x m, y m, theta rad)``.
    plant_name : a plant of :func:`boundtrack.sim.make_plant` (``arc``, ``euler``, ``pioneer``,
        ``pioneer-p3dx``); the NLP integrates exactly the same model.
    limits : ``|V| <= v_max`` (m/s), ``|W| <= w_max`` (rad/s) on every command; a
        :class:`~boundtrack.core.params.Limits` with robot limits adds them on the applied commands (module
        doc), and the replay runs through the ``actuator`` plant.
    disturbance : applied to the commands as in :func:`boundtrack.sim.simulate`; only deterministic ones
        (:class:`~boundtrack.sim.disturbance.ProportionalToReference`, :class:`~boundtrack.sim.disturbance.WheelSlip`).
    warm_start : extra named warm starts ``{name: (v (N,), w (N,))}`` (clipped to the bounds), tried after
        ``starts``.
    starts : built-in warm starts from :data:`STARTS`: ``boundtrack`` (the constrained controller's
        closed-loop run on the same plant), ``reference`` (the reference's velocities, clipped, open loop),
        ``turn-left`` / ``turn-right`` (turn on the spot at +-w_max until facing pd(0), then the constrained
        controller; skipped when that turn is empty), and the ``-reversed`` variants of ``boundtrack`` and the
        turns (the same for the robot turned by pi, V negated: driving backwards).
    hops, seed : after the starts, ``hops`` rounds of basin hopping: the best solution so far, perturbed by
        i.i.d. normal noise of :data:`HOP_SCALE` x (v_max, w_max) per sample from
        ``numpy.random.default_rng(seed)``, is solved again and kept if better.
    max_iter, tol : IPOPT's iteration limit and tolerance; ``ipopt_options`` any other IPOPT option.

    Returns
    -------
    OptimalResult
        The verified solve with the lowest IAE; if none succeeded, the attempt with the lowest replayed IAE,
        with ``success=False`` and every status in ``attempts`` and ``message``.

    Notes
    -----
    IPOPT is local: the IAE is an **upper estimate** of the true optimum (the best of the starts), exact for
    the problem as posed only up to that. The commands are **non-causal** (chosen knowing the whole future);
    see ``docs/optimal.md``. Raises ``ValueError`` on bad input, ``ImportError`` without casadi.
    """
    tic = time.perf_counter()
    pose = check_pose(tuple(start))  # type: ignore[arg-type]
    if not isinstance(limits, Limits):
        raise ValueError(f"limits: expected a boundtrack Limits or Limits, got {type(limits).__name__}")
    bounds = limits.bounds()
    _check_disturbance(disturbance)
    if int(max_iter) != max_iter or max_iter < 0:
        raise ValueError(f"max_iter: must be an integer >= 0, got {max_iter!r}")
    check_positive("tol", tol)
    if int(hops) != hops or hops < 0:
        raise ValueError(f"hops: must be an integer >= 0, got {hops!r}")
    make_plant(plant_name, reference.sample_time)  # validates the name
    names = list(starts)
    for s in names:
        if s not in STARTS:
            raise ValueError(f"starts: expected names from {', '.join(STARTS)}, got {s!r}")
    extra = dict(warm_start or {})
    n = len(reference)
    for key, pair in extra.items():
        if len(pair) != 2 or np.shape(pair[0]) != (n,) or np.shape(pair[1]) != (n,):
            raise ValueError(f"warm_start[{key!r}]: expected (v, w), two arrays of shape ({n},)")
        if not (np.all(np.isfinite(pair[0])) and np.all(np.isfinite(pair[1]))):
            raise ValueError(f"warm_start[{key!r}]: contains NaN or inf")
    if not names and not extra:
        raise ValueError("starts: at least one warm start is needed")
    options = {"max_iter": int(max_iter), "tol": float(tol), "bound_relax_factor": 0.0, **dict(ipopt_options or {})}
    prob = _Problem(reference, pose, plant_name, limits, disturbance, options)

    candidates = []
    for s in names:
        cmd = _builtin_start(s, reference, pose, plant_name, limits, disturbance)
        if cmd is not None:
            candidates.append((s, *cmd))
    candidates += [(f"given:{k}", np.asarray(v, dtype=float), np.asarray(w, dtype=float))
                   for k, (v, w) in extra.items()]
    attempts: list[Attempt] = []
    best: tuple[Attempt, np.ndarray, np.ndarray] | None = None
    for name, v0, w0 in candidates:
        att, vs, ws = prob.solve(name, v0, w0)
        attempts.append(att)
        if best is None or _better(att, best[0]):
            best = (att, vs, ws)
    rng = np.random.default_rng(seed)
    for i in range(int(hops)):
        assert best is not None
        noise = rng.standard_normal((2, n))
        att, vs, ws = prob.solve(f"hop-{i + 1}", best[1] + HOP_SCALE[0] * bounds.v_max * noise[0],
                                 best[2] + HOP_SCALE[1] * bounds.w_max * noise[1])
        attempts.append(att)
        if _better(att, best[0]):
            best = (att, vs, ws)
    assert best is not None
    att, vs, ws = best
    iae, error, poses = _replay(vs, ws, reference, pose, plant_name, limits, disturbance)
    if att.success:
        message = f"solved from the {att.start!r} start"
    else:
        message = "no start solved and verified: " + "; ".join(
            f"{a.start}: {a.status}{'' if a.verified else ' (replay differs from the NLP objective)'}"
            for a in attempts)
    return OptimalResult(
        v=vs, w=ws, states=poses, error=error, iae=iae, iae_nlp=att.iae_nlp, status=att.status,
        success=att.success, iterations=att.iterations, solve_seconds=time.perf_counter() - tic,
        start=att.start, attempts=tuple(attempts), message=message, plant=plant_name,
        sample_time=reference.sample_time, limits=limits)


def _better(a: Attempt, b: Attempt) -> bool:
    """Successful beats failed; then the lower replayed IAE (NaN last)."""
    if a.success != b.success:
        return a.success
    ai = a.iae if math.isfinite(a.iae) else math.inf
    bi = b.iae if math.isfinite(b.iae) else math.inf
    return ai < bi
