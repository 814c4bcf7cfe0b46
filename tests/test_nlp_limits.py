"""Acceleration and wheel-speed limits held inside the per-sample NLP (docs/robot-limits-nlp.md).

Every check is against the limits written out from their formulas (tests/judge.py: ``inside_limits``,
``v_limits``, ``w_limits``), never against the kernel's own window code: the command sent satisfies every enabled
limit to 1e-12 whatever the state (through ``exact.solve`` and through ``ConstrainedController.step`` in a closed
loop); exact is never beaten by SLSQP or a grid by more than 1e-12 on random instances of every status; a status
names a limit that is active at the optimum.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from boundtrack.control import ConstrainedController
from boundtrack.core.law import GainProblem
from boundtrack.core.params import GainBounds, Limits
from boundtrack.core.reference import from_velocities
from boundtrack.sim import make_plant
from boundtrack.solvers import exact, solve_gains
from boundtrack.spec.models import ConstrainedSpec
from judge import LIMIT_STATUSES, grid_competitor, inside_limits, point_competitor, random_instance, v_limits, w_limits
from test_solvers import problems

TOL = 1e-12
FEASIBLE = ("interior", "v_bound", "w_bound", "accel_v", "accel_w", "wheel")
#: A Pioneer 3-DX: track width 0.381 m (Adept MobileRobots' datasheet: 381 mm between the wheels' centres).
PIONEER_TRACK = 0.381


@st.composite
def limited_problems(draw):
    """test_solvers' extreme states with random robot limits and a previous command inside them."""
    p = draw(problems())
    t0, v_max, w_max = p.sample_time, p.v_max, p.w_max
    frac = st.floats(1e-3, 2.0)
    a_max = draw(st.one_of(st.none(), frac.map(lambda f: f * v_max / t0)))
    alpha_max = draw(st.one_of(st.none(), frac.map(lambda f: f * w_max / t0)))
    wheel = draw(st.one_of(st.none(), st.tuples(st.floats(0.05, 2.0).map(lambda f: f * v_max),
                                                 st.floats(0.05, 1.0))))
    direction = draw(st.sampled_from(["forward", "reverse"]))
    v_lo = 0.0 if direction == "forward" else -v_max
    v_prev = draw(st.one_of(st.just(0.0), st.floats(v_lo, v_max)))
    w_prev = draw(st.one_of(st.just(0.0), st.floats(-w_max, w_max)))
    if wheel is not None:
        f = (abs(v_prev) + 0.5 * wheel[1] * abs(w_prev)) / wheel[0]
        if f > 1.0:
            v_prev, w_prev = v_prev / f, w_prev / f
    return GainProblem(pose=p.pose, ref=p.ref, sample_time=t0, v_max=v_max, w_max=w_max, kv_min=p.kv_min,
                       kw_min=p.kw_min, kv_max=p.kv_max, kw_max=p.kw_max, heading_lookahead=p.heading_lookahead,
                       th_ez_prev=p.th_ez_prev, speed_law=draw(st.sampled_from(["paper", "projected"])),
                       direction=direction, backward=direction == "reverse" and draw(st.booleans()), a_max=a_max,
                       alpha_max=alpha_max, wheel_speed_max=None if wheel is None else wheel[0],
                       track_width=None if wheel is None else wheel[1], v_prev=v_prev, w_prev=w_prev)


def check_limited(p: GainProblem, sol) -> None:
    """What docs/robot-limits-nlp.md promises of one solution with robot limits."""
    assert inside_limits(p, sol.v, sol.w, TOL), (sol, p)
    t0 = p.sample_time
    if sol.status not in FEASIBLE:
        return
    # A feasible status: the law's own output at the chosen gains is (to rounding) what is sent.
    scale = 1e-9 * (1.0 + abs(sol.v_cmd) + abs(sol.w_cmd))
    assert abs(sol.v - sol.v_cmd) <= scale and abs(sol.w - sol.w_cmd) <= scale, sol
    tol = 1e-7 * max(p.v_max, p.w_max, 1.0)
    if sol.status == "accel_v":  # V at v_prev -+ a_max T0
        assert abs(abs(sol.v_cmd - p.v_prev) - p.a_max * t0) <= tol, (sol, p)
    elif sol.status in ("accel_w", "wheel"):
        if sol.status == "accel_w":  # W at w_prev -+ alpha_max T0
            gap = abs(abs(sol.w_cmd - p.w_prev) - p.alpha_max * t0)
        else:  # one wheel at its limit (W at the wheels' edge, or V at +-u)
            gap = abs(abs(sol.v_cmd) + 0.5 * p.track_width * abs(sol.w_cmd) - p.wheel_speed_max)
        if gap > tol:
            # The optimum at a discontinuity of the law (a wrap jump of a or b, kw = kw_min): W leaves its window
            # just beyond it (kv a hair smaller), and the status names the window's edge nearest to W.
            assert sol.kw == pytest.approx(p.kw_min, abs=1e-12), (sol, p)
            v2, w2 = p.commands(sol.kv - 1e-9, sol.kw)
            lo, hi = w_limits(p, np.array([v2]))
            assert not lo[0] <= w2 <= hi[0], (sol, p)  # just below the optimum's kv, W is outside its window
            # ... by a jump, not a slope: on the feasible side W barely moves (hypothesis found a jump of 20
            # rad/s in a window 21 wide, at the law's |Delta| ~ 0 branch, which an earlier width test refused).
            if sol.kv + 1e-9 <= p.kv_max:
                _, w3 = p.commands(sol.kv + 1e-9, sol.kw)
                assert abs(w3 - sol.w_cmd) < 1e-2 * abs(w2 - sol.w_cmd), (sol, p)


#: Found by hypothesis in CI (2026-12-15): the robot 1e-9 m from a standing reference, W jumps from -20 rad/s to 0
#: at the optimum's kv, inside an alpha window of +-10.5 rad/s.
JUMP_AT_REST = GainProblem(pose=(-1e-09, 0.0, 2.0), ref=((0.0, 0.0), (0.0, 0.0), (0.0, 0.0)), sample_time=0.1,
                           v_max=0.001, w_max=14.0, kv_min=0.92, kw_min=0.0, kv_max=1.0, kw_max=1.0,
                           heading_lookahead="predict", alpha_max=105.0)


@settings(max_examples=400)
@given(limited_problems(), st.booleans())
@example(JUMP_AT_REST, False)
def test_sent_command_satisfies_every_enabled_limit(p, keep_curvature):
    sol = exact.solve(p, keep_curvature=keep_curvature)
    assert sol.status in exact.STATUSES
    if keep_curvature:
        assert inside_limits(p, sol.v, sol.w, TOL), (sol, p)
    else:
        check_limited(p, sol)


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(["paper", "projected"]), st.sampled_from(["forward", "reverse"]),
       st.floats(0.05, 2.0), st.floats(0.2, 5.0), st.one_of(st.none(), st.floats(0.3, 1.0)),
       st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.floats(-math.pi, math.pi), st.integers(0, 2**31))
def test_closed_loop_commands_satisfy_every_limit_from_rest(law, direction, a_max, alpha_max, wheel, x, y, th,
                                                            seed):
    """ConstrainedController.step on the unicycle from a random start along a random reference: every command
    within 1e-12 of every limit, the accelerations measured from the previous command sent (from rest at the
    first sample, and again after reset())."""
    t0 = 0.1
    lim = Limits(0.5, 0.45, a_max=a_max, alpha_max=alpha_max, wheel_speed_max=wheel,
                     track_width=None if wheel is None else PIONEER_TRACK)
    ctrl = ConstrainedController(lim, t0, speed_law=law, direction=direction)
    rng = np.random.default_rng(seed)
    ref = from_velocities((0.0, 0.0), rng.uniform(0.0, 0.45, 60), rng.uniform(-0.6, 0.6, 60), t0)
    plant = make_plant("arc", t0)
    probe = GainProblem(pose=(0.0, 0.0, 0.0), ref=((0, 0), (0, 0), (0, 0)), sample_time=t0, v_max=0.5,
                        w_max=0.45, direction=direction, a_max=a_max, alpha_max=alpha_max, wheel_speed_max=wheel,
                        track_width=lim.track_width)
    for _ in range(2):
        ctrl.reset()
        pose = (x, y, th)
        prev = (0.0, 0.0)
        for n in range(len(ref) - 2):
            cmd = ctrl.step(pose, ref, n)
            here = GainProblem(**{**_fields(probe), "v_prev": prev[0], "w_prev": prev[1]})
            assert inside_limits(here, cmd.v, cmd.w, TOL), (n, cmd, prev)
            prev = (cmd.v, cmd.w)
            pose = plant.step(pose, cmd.v, cmd.w)


def _fields(p: GainProblem) -> dict:
    return {k: getattr(p, k) for k in GainProblem.__dataclass_fields__}


def test_exact_is_never_beaten_by_slsqp_or_a_grid_with_the_robot_limits_and_every_status_occurs():
    """1500 instances of tests/judge.py's generator with the options and the robot limits: no SLSQP point or
    4001-value grid point (each made exactly feasible, no tolerance) beats exact by more than 1e-12, or is
    feasible where exact says infeasible; SLSQP's own command is inside the limits too; every status occurs."""
    rng = np.random.default_rng(909)
    statuses: Counter[str] = Counter()
    beaten: list[str] = []
    judged = 0
    for i in range(1500):
        p = random_instance(rng, options=bool(i % 2), limits=True)
        ex = exact.solve(p)
        statuses[ex.status] += 1
        check_limited(p, ex)
        sq = solve_gains(p, "slsqp")
        assert inside_limits(p, sq.v, sq.w, TOL), (sq, p)
        for name, comp in (("slsqp", point_competitor(p, sq.kv)), ("grid", grid_competitor(p, 4001))):
            if comp is None:
                continue
            judged += 1
            if ex.status not in FEASIBLE or ex.objective > comp[0] + TOL:
                beaten.append(f"{name} {comp} vs exact {ex.status} {ex.objective!r}: {p!r}")
    assert not beaten, "\n".join(beaten[:5])
    assert set(statuses) == set(LIMIT_STATUSES), statuses
    assert min(statuses.values()) >= 10, statuses
    assert judged >= 900, judged


def test_trust_constr_solves_the_same_extended_nlp():
    """A few instances (trust-constr ~50 ms a call): its command inside every limit, exact never worse."""
    rng = np.random.default_rng(12)
    n_feasible = 0
    for _ in range(12):
        p = random_instance(rng, limits=True)
        ex, tc = exact.solve(p), solve_gains(p, "trust-constr")
        assert inside_limits(p, tc.v, tc.w, TOL), (tc, p)
        v, w = p.commands(tc.kv, tc.kw)
        wl, wh = w_limits(p, np.array([v]))
        vl, vh = v_limits(p)
        if (p.kv_min <= tc.kv <= p.kv_max and p.kw_min <= tc.kw <= p.kw_max and vl <= v <= vh
                and wl[0] <= w <= wh[0]):
            n_feasible += 1
            assert ex.status in FEASIBLE and ex.objective <= tc.objective + 1e-9, (ex, tc, p)
    assert n_feasible >= 3


def test_limits_that_never_bind_give_the_paper_answer():
    """Acceleration limits far above anything one sample can ask: the same gains and commands as without them
    (the window is [-c, c] clipped by nothing), on 300 instances of every status."""
    rng = np.random.default_rng(4)
    for _ in range(300):
        p = random_instance(rng, options=True)
        q = GainProblem(**{**_fields(p), "a_max": 1e12, "alpha_max": 1e12})
        a, b = exact.solve(p), exact.solve(q)
        assert (a.kv, a.kw, a.v, a.w, a.status) == (b.kv, b.kw, b.v, b.w, b.status)


def test_first_sample_starts_from_rest_and_the_fallback_stays_inside_every_limit():
    """Scenario 4.4's far start (robot 2.5 m from pd(0)): the law asks V ~ 0.3 m/s at every kv of the box, but
    from rest a = 0.5 m/s^2 allows 0.05 m/s: no gain is V-feasible (infeasible_v) and V = a_max T0 is sent."""
    p = GainProblem(pose=(0.0, 0.0, 0.0), ref=((1.5, 2.0), (1.53, 2.0), (1.56, 2.0)), sample_time=0.1, v_max=0.5,
                    w_max=0.45, a_max=0.5, alpha_max=1.5, wheel_speed_max=0.6, track_width=PIONEER_TRACK)
    sol = exact.solve(p)
    assert sol.status == "infeasible_v"
    assert sol.v == pytest.approx(0.05, abs=1e-15)
    assert abs(sol.w) <= 0.15 + 1e-15  # alpha_max T0 from W = 0
    assert inside_limits(p, sol.v, sol.w, 0.0)


def test_deceleration_limit_splits_the_paper_law_into_two_kv_intervals():
    """Paper law, V = |Delta| / T0 with V >= v_prev - a_max T0 > 0: the kv where |Delta| is too small are cut out
    of the V interval (two intervals); the exact answer matches the grid over both."""
    # Robot just behind pd(n), heading along the reference: |Delta| = |d + s e| is smallest inside the box.
    p = GainProblem(pose=(0.0, 0.0, 0.0), ref=((0.1, 0.0), (0.08, 0.0), (0.06, 0.0)), sample_time=0.1,
                    v_max=0.5, w_max=0.45, kv_min=0.0, kw_min=0.0, a_max=0.5, v_prev=0.2, heading_lookahead="same")
    from judge import v_intervals_kv
    ivs = v_intervals_kv(p)
    assert len(ivs) == 2, ivs
    sol = exact.solve(p)
    grid = grid_competitor(p, 200001)
    assert sol.status in FEASIBLE and sol.objective <= grid[0] + TOL, (sol, grid)
    assert sol.v >= 0.15 - 1e-12


@pytest.mark.parametrize("kwargs, field", [
    ({"a_max": -1.0}, "a_max"), ({"alpha_max": 0.0}, "alpha_max"), ({"wheel_speed_max": 0.6}, "track_width"),
    ({"track_width": 0.381}, "wheel_speed_max"), ({"v_prev": 0.7}, "v_prev"), ({"w_prev": math.nan}, "w_prev"),
    ({"v_prev": -0.1}, "v_prev"), ({"w_prev": 0.5}, "w_prev"),
    ({"wheel_speed_max": 0.3, "track_width": 0.4, "v_prev": 0.25, "w_prev": 0.4}, "v_prev"),
])
def test_bad_limits_are_refused_with_the_field_named(kwargs, field):
    base = {"pose": (0.0, 0.0, 0.0), "ref": ((0.0, 0.0), (0.03, 0.0), (0.06, 0.0)), "sample_time": 0.1,
            "v_max": 0.5, "w_max": 0.45}
    with pytest.raises(ValueError, match=f"^{field}: "):
        GainProblem(**base, **kwargs)


def test_controller_reset_restores_rest_and_the_spec_passes_the_robot_limits():
    lim = Limits(0.5, 0.45, a_max=0.5, alpha_max=1.5, wheel_speed_max=0.6, track_width=PIONEER_TRACK)
    ctrl = ConstrainedSpec().build(lim, 0.1)
    assert isinstance(ctrl, ConstrainedController) and ctrl.robot_limits == lim
    ref = from_velocities((0.0, 0.0), [0.4] * 30, [0.0] * 30, 0.1)
    for n in range(20):
        cmd = ctrl.step((-0.2 + 0.04 * n, 0.0, 0.0), ref, n)
    assert cmd.v > 0.3
    ctrl.reset()
    assert ctrl.step((0.0, 0.0, 0.0), ref, 0).v <= 0.05 + 1e-15  # from rest again
    # The paper's Limits (or a Limits with no robot limit): the NLP is the paper's.
    assert ConstrainedController(Limits(0.5, 0.45), 0.1).robot_limits is None
    assert ConstrainedController(Limits(0.5, 0.45), 0.1, gains=GainBounds()).robot_limits is None


def test_every_kernel_status_is_a_named_status():
    # summary.json counts Status.ALL: a kernel status missing there would vanish from the counts.
    from boundtrack.control.base import Status
    from boundtrack.solvers.exact import STATUSES

    assert set(STATUSES) <= set(Status.ALL)
