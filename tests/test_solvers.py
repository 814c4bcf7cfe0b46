"""The gain solvers of Section 3.2: bounds always held, statuses consistent, exact never beaten.

The brute-force references are the independent vectorised helpers of conftest.py (Eq. 11's formulas) and the
judges of judge.py (SLSQP's point and a grid, each made exactly feasible before they count). The same check on
10^5 instances of every status is ``make exactness`` (benchmarks/exactness.py).
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from boundtrack.core.law import LOOKAHEADS, GainProblem
from boundtrack.solvers import solve_gains
from conftest import grid_best, random_problem, v_tol, w_tol
from judge import STATUSES, grid_competitor, point_competitor, random_instance

FEASIBLE = ("interior", "v_bound", "w_bound")

# ---------------------------------------------------------------------------------------------------------
# Strategies: finite states and references, extreme ones included.

coord = st.one_of(st.floats(-5.0, 5.0), st.floats(-1e3, 1e3), st.sampled_from([0.0, 1e3, -1e3]))
# Robot offset from pd(n): exactly on it, tiny, ordinary, 1 km away.
offset_len = st.one_of(st.sampled_from([0.0, 1e-13, 1e-9]), st.floats(0.0, 2.0), st.floats(1e2, 1e3))
angle = st.floats(-10.0, 10.0)  # unwrapped headings are legal inputs
# Turn of the reference between its two steps: straight, 90 degree corners, reversed, anything.
turn = st.one_of(st.sampled_from([0.0, math.pi / 2, -math.pi / 2, math.pi]), st.floats(-math.pi, math.pi))
t0s = st.sampled_from([1e-4, 1e-2, 0.05, 0.1, 1.0])
limit = st.one_of(st.sampled_from([1e-3, 0.45, 0.5, 1e3]), st.floats(1e-3, 1e3))


@st.composite
def problems(draw, modes=LOOKAHEADS):
    t0 = draw(t0s)
    v_max, w_max = draw(limit), draw(limit)
    x0, y0 = draw(coord), draw(coord)
    th_d = draw(angle)
    # Step length as a fraction of T0 v_max: up to 1.3 so that some references are too fast.
    step = draw(st.one_of(st.just(0.0), st.floats(0.0, 1.3))) * t0 * v_max
    x1, y1 = x0 + step * math.cos(th_d), y0 + step * math.sin(th_d)
    th2 = th_d + draw(turn)
    step2 = step * draw(st.sampled_from([1.0, 0.0, 0.5, 2.0]))
    x2, y2 = x1 + step2 * math.cos(th2), y1 + step2 * math.sin(th2)
    el, ea = draw(offset_len), draw(angle)
    x, y = x0 - el * math.cos(ea), y0 - el * math.sin(ea)
    kv_min = draw(st.sampled_from([0.92, 0.0, 0.5, 1.0]))
    kw_min = draw(st.sampled_from([0.94, 0.0, 0.5, 1.0]))
    kv_max = draw(st.sampled_from([1.0, kv_min, min(1.0, kv_min + 0.05)]))
    kw_max = draw(st.sampled_from([1.0, kw_min, min(1.0, kw_min + 0.03)]))
    mode = draw(st.sampled_from(modes))
    prev = draw(st.one_of(st.none(), angle))
    return GainProblem(pose=(x, y, draw(angle)), ref=((x0, y0), (x1, y1), (x2, y2)), sample_time=t0,
                       v_max=v_max, w_max=w_max, kv_min=kv_min, kw_min=kw_min, kv_max=kv_max, kw_max=kw_max,
                       heading_lookahead=mode, th_ez_prev=prev)


def min_speed_over_box(p: GainProblem) -> float:
    """min over kv in the box of |d + (1 - kv) e| / T0 (projection of a point on a segment)."""
    (x0, y0), (x1, y1), _ = p.ref
    x, y, _ = p.pose
    e = np.array([x0 - x, y0 - y])
    d = np.array([x1 - x0, y1 - y0])
    s_lo, s_hi = 1.0 - p.kv_max, 1.0 - p.kv_min
    ee = float(e @ e)
    s = s_hi if ee == 0.0 else min(max(-float(d @ e) / ee, s_lo), s_hi)
    return float(np.hypot(*(d + s * e))) / p.sample_time


def _ulps(k: float, n: int = 2) -> list[float]:
    out = [k]
    lo = hi = k
    for _ in range(n):
        lo, hi = math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)
        out += [lo, hi]
    return out


def speed_range_over_box(p: GainProblem) -> tuple[float, float]:
    """Projected law (Eq. 7): min and max over kv in the box of ``(d + (1 - kv) e) . u / T0`` (affine in kv)."""
    (x0, y0), (x1, y1), _ = p.ref
    x, y, th = p.pose
    u = np.array([math.cos(th), math.sin(th)])
    ends = [float((np.array([x1 - x0, y1 - y0]) + s * np.array([x0 - x, y0 - y])) @ u) / p.sample_time
            for s in (1.0 - p.kv_max, 1.0 - p.kv_min)]
    return min(ends), max(ends)


def check_solution(p: GainProblem, sol) -> None:
    """Everything docs/design.md (and docs/speed-laws.md for the options) promises of one solution."""
    v_lo = 0.0 if p.direction == "forward" else -p.v_max
    # The sent command: never outside the bounds, whatever the status.
    assert v_lo <= sol.v <= p.v_max
    assert -p.w_max <= sol.w <= p.w_max
    assert p.kv_min - 1e-12 <= sol.kv <= p.kv_max + 1e-12
    assert p.kw_min - 1e-12 <= sol.kw <= p.kw_max + 1e-12
    # v_cmd, w_cmd are the law's output at the chosen gains, up to the rounding of the reported gains
    # (kv = 1 - s loses the low bits of s): they must match the law at gains within 2 ulps of kv, kw.
    vs, ws = [], []
    for kv in _ulps(sol.kv):
        for kw in _ulps(sol.kw):
            v_law, w_law = p.commands(kv, kw)
            vs.append(v_law)
            ws.append(w_law)
    assert min(vs) - v_tol(p) <= sol.v_cmd <= max(vs) + v_tol(p)
    assert min(ws) - w_tol(p) <= sol.w_cmd <= max(ws) + w_tol(p)
    if sol.status in FEASIBLE:
        assert v_lo - v_tol(p) <= sol.v_cmd <= p.v_max + v_tol(p)
        assert abs(sol.w_cmd) <= p.w_max + w_tol(p)
        assert sol.v == pytest.approx(sol.v_cmd, rel=0, abs=v_tol(p))
        assert sol.w == pytest.approx(sol.w_cmd, rel=0, abs=w_tol(p))
    if sol.status == "interior":
        assert math.isclose(sol.kv, p.kv_min, abs_tol=1e-15)
        assert math.isclose(sol.kw, p.kw_min, abs_tol=1e-15)
    elif sol.status == "v_bound":
        assert math.isclose(sol.kw, p.kw_min, abs_tol=1e-15)
        assert sol.kv > p.kv_min
        # |V| at v_max, or (forward, projected law) V at 0: a bound of V is active.
        assert (abs(abs(sol.v_cmd) - p.v_max) <= v_tol(p)
                or (p.speed_law == "projected" and p.direction == "forward" and abs(sol.v_cmd) <= v_tol(p)))
    elif sol.status == "w_bound":
        # The W bound shaped the answer: kw_min was not feasible at the smallest V-feasible kv, so the
        # pair cannot be the all-lower-bounds one. (|W| need not sit at w_max: the optimum can be at a
        # discontinuity of the law, e.g. where |Delta| drops below 1e-12 and th_ez := th.)
        assert not (sol.kv == p.kv_min and sol.kw == p.kw_min)
        v0, w0 = p.commands(p.kv_min, p.kw_min)
        assert not v_lo <= v0 <= p.v_max or abs(w0) > p.w_max
    elif sol.status == "infeasible_v":
        if p.speed_law == "paper":
            assert min_speed_over_box(p) > p.v_max * (1 - 1e-9)
        else:  # the projection is above v_max (or, reverse, below -v_max) over the whole box
            lo, hi = speed_range_over_box(p)
            assert lo > p.v_max * (1 - 1e-9) or (p.direction == "reverse" and hi < -p.v_max * (1 - 1e-9))
        assert abs(sol.v) == p.v_max
    elif sol.status == "stop":
        # Forward, projected law, the reference behind the robot: V = 0 is sent, the robot turns.
        assert p.speed_law == "projected" and p.direction == "forward"
        assert speed_range_over_box(p)[1] < v_tol(p)
        assert sol.v == 0.0
    elif sol.status == "infeasible_w":
        assert abs(sol.w) == p.w_max
        assert abs(sol.w_cmd) >= p.w_max * (1 - 1e-9)
    else:
        pytest.fail(f"unknown status {sol.status!r}")


@settings(max_examples=250)
@given(problems())
# Found by exploration: 512 m from the origin at T0 = 1e-4 s, the window edge's root sat inside a fixed 1e-12
# slack in q, which is 1e-8 rad/s in W there (now the slack is a few ulps of the edge: _best_q).
@example(GainProblem(pose=(-1.0, 512.0, 1.0), ref=((0.0, 512.0),) * 3, sample_time=1e-4, v_max=0.45,
                     w_max=0.001, kv_min=0.92, kw_min=1.0))
def test_exact_sent_command_inside_bounds_and_status_consistent(p):
    sol = solve_gains(p)
    check_solution(p, sol)
    assert sol.method == "exact"


@settings(max_examples=120)
@given(problems(), st.booleans())
def test_exact_never_infeasible_when_a_coarse_grid_finds_a_point(p, keep_curvature):
    sol = solve_gains(p, keep_curvature=keep_curvature)
    assert 0.0 <= sol.v <= p.v_max and abs(sol.w) <= p.w_max
    if sol.status in FEASIBLE:  # the NLP's solution itself, Eq. 11 at the gains before the final clamp
        v_law, w_law = p.commands(sol.kv, sol.kw)
        assert -v_tol(p) <= v_law <= p.v_max + v_tol(p) and abs(w_law) <= p.w_max + w_tol(p)
    if sol.status.startswith("infeasible"):
        assert grid_best(p, nv=201, nw=41) is None, f"exact said {sol.status} but a grid point is feasible"
    if keep_curvature and sol.status == "infeasible_w" and sol.w_cmd != 0.0:
        # Scaling V by W's saturation factor keeps the curvature V/W of the law's output.
        assert sol.v * sol.w_cmd == pytest.approx(min(sol.v_cmd, p.v_max) * sol.w, rel=1e-9, abs=1e-300)


@settings(max_examples=25)
@given(problems())
def test_slsqp_sent_command_inside_bounds(p):
    sol = solve_gains(p, "slsqp")
    assert 0.0 <= sol.v <= p.v_max and -p.w_max <= sol.w <= p.w_max
    assert sol.status in FEASIBLE + ("infeasible_w", "infeasible_v")
    if sol.status in FEASIBLE:
        # A feasible status is a claim about SLSQP's point before the clamp: Eq. 11 at its gains is inside the
        # bounds up to the tolerance it is classified with (1e-7 of the bound, solvers/api.py) and the rounding.
        v_law, w_law = p.commands(sol.kv, sol.kw)
        assert -1e-7 * p.v_max - v_tol(p) <= v_law <= p.v_max * (1 + 1e-7) + v_tol(p)
        assert abs(w_law) <= p.w_max * (1 + 1e-7) + w_tol(p)


@pytest.mark.parametrize("mode", LOOKAHEADS)
def test_exact_beats_dense_grid(mode):
    """Exact objective <= best feasible grid point + 1e-9, on 100 random instances per mode.

    Tolerance: the grid's points are exact (feasibility evaluated independently, in float64); the solver
    brackets window edges to ~1e-15 in kv and polishes smooth minima to ~1e-10 in kv, where the objective's
    slope is <= ~4, so it can trail the true optimum by < 1e-9 (measured: it never trailed the grid at all).
    The grid (2001 x 401) resolves kv to 4e-5, finer than the ~1e-3 windows of ``predict`` mode.
    """
    rng = np.random.default_rng(20240 + LOOKAHEADS.index(mode))
    statuses: Counter[str] = Counter()
    for i in range(100):
        p = random_problem(rng, mode)
        sol = solve_gains(p)
        statuses[sol.status] += 1
        best = grid_best(p)
        if best is None:
            continue
        assert sol.status in FEASIBLE, f"instance {i}: grid feasible at {best} but exact says {sol.status}: {p}"
        check_solution(p, sol)
        assert sol.objective <= best[0] + 1e-9, f"instance {i}: exact {sol.objective} > grid {best}: {p}"
    # The generator must exercise the 1-D search, or the test would pass vacuously.
    if mode != "previous":
        assert statuses["w_bound"] >= 40, statuses
    else:
        assert statuses["w_bound"] >= 12, statuses


def test_exact_finds_the_kw_min_kink_of_predict_mode():
    """Regression: the optimum sits where kw = kw_min stops being feasible (kv ~ 0.99958), far from the
    best sampled point of the 1-D search; the solver once returned kv 0.9398, kw 1 (objective worse by 4.7e-4)."""
    p = GainProblem(pose=(1.2701547616980569, -0.8763130968053061, 1.9909802726520913),
                    ref=((1.555299990687162, -0.3915332986795695), (1.5545389465941257, -0.3849041231093477),
                         (1.5539504906818769, -0.37825740388166024)), sample_time=0.1, v_max=0.5, w_max=0.45)
    sol = solve_gains(p)
    best = grid_best(p, nv=8001, nw=401)
    assert sol.status == "w_bound"
    assert sol.objective <= best[0] + 1e-9
    assert sol.kw == pytest.approx(0.94, abs=1e-12)
    assert sol.kv == pytest.approx(0.99958, abs=1e-4)


def test_exact_is_never_beaten_by_slsqp_or_a_grid_on_random_instances_of_every_status():
    """2000 instances of every status and heading mode: the number of instances where SLSQP's point or the best
    point of a 4001-value grid over kv (each made exactly feasible, judge.py) beats exact by more than 1e-12 in
    the objective, or is feasible where exact says infeasible, is 0. (Before the end-of-piece polish and the
    refinement of wrap-jump cells, the same generator gave 10 such instances in 3000.)"""
    rng = np.random.default_rng(2025)
    statuses: Counter[str] = Counter()
    judged = Counter()
    beaten: list[str] = []
    for _ in range(2000):
        p = random_instance(rng)
        ex = solve_gains(p)
        statuses[ex.status] += 1
        sq = solve_gains(p, "slsqp")
        for name, comp in (("slsqp", point_competitor(p, sq.kv)), ("grid", grid_competitor(p, 4001))):
            if comp is None:
                continue
            judged[name] += 1
            if ex.status not in FEASIBLE or ex.objective > comp[0] + 1e-12:
                beaten.append(f"{name} {comp} vs exact {ex.status} {ex.objective!r}: {p!r}")
    assert len(beaten) == 0, "\n".join(beaten[:5])
    assert min(statuses[s] for s in STATUSES) >= 100, statuses  # every status exercised
    assert judged["slsqp"] >= 1000 and judged["grid"] >= 1100, judged


def test_minimum_just_inside_the_window_edge_is_found():
    """Regression: exact returned kv = 0.92 (the end of the V interval), f = 1.7507874, where SLSQP found
    kv = 0.92056, f = 1.7507867: the minimum is inside the last cell of the search, next to its end."""
    p = GainProblem(pose=(-2.8765195519860645, -2.9697451936338677, -1.457046829717547),
                    ref=((-2.87548435217006, -2.9685958236213854), (-2.878635856795259, -2.9801146124245523),
                         (-2.8817528689466183, -2.991642782797291)), sample_time=0.1, v_max=0.5, w_max=0.45)
    sol = solve_gains(p)
    assert sol.status == "w_bound"
    # SLSQP's point (f = 1.7507867461613), and the best of a fine grid made exactly feasible.
    assert sol.objective <= 1.7507867461614 + 1e-12
    grid = grid_competitor(p, 200001)
    assert sol.objective <= grid[0] + 1e-12
    assert sol.kv == pytest.approx(0.9205565, abs=2e-7)
    check_solution(p, sol)


# Instances the search once got wrong (random_instance, seed 0), with what it returned then: a minimum at a wrap
# jump of b never located; windows next to a fast-turning heading (robot near pd(n+1) - kv e) in cells that were
# never refined, one of them the only feasible window (then reported infeasible_w); a minimum just inside a
# window's edge.
_MISSED = {
    "wrap-jump minimum (was 4.2e-4 above the grid)": GainProblem(
        pose=(-0.5047768193561212, 0.4606972664648322, -2.6923843929355353),
        ref=((-0.7741137959104165, 1.2503190963983666), (-0.7245184861914018, 1.2518491517696002),
             (-0.6749126623884245, 1.252988476302823)), sample_time=0.1, v_max=0.5, w_max=0.45),
    "only window unrefined (was infeasible_w)": GainProblem(
        pose=(-1.5975715157412615, 1.8713223124493157, -0.8128214117133712),
        ref=((-2.061406521434262, 1.8518420093370789), (-2.0409397302873606, 1.852807886309811),
             (-2.0208118152507444, 1.856640573938106)), sample_time=0.05, v_max=0.5, w_max=0.45),
    "window unrefined (was 9.4e-3 above the grid)": GainProblem(
        pose=(-0.5757995880164468, 1.9300930541946317, 0.35243269842902203),
        ref=((-0.9150702948266867, 1.1846618874772614), (-0.9150646089769682, 1.1846770467170769),
             (-0.9150591597738866, 1.1846922926222512)), sample_time=0.01, v_max=0.5, w_max=0.45),
    "inside a window's edge (was 2.3e-7 above the grid)": GainProblem(
        pose=(-1.291461571492508, 0.18941400025301033, -2.5360202213912846),
        ref=((-1.3225960134900177, 0.09036839143053488), (-1.3218567457814083, 0.0814214085975704),
             (-1.321121567407804, 0.07247408881356032)), sample_time=0.1, v_max=0.5, w_max=0.45),
}


@pytest.mark.parametrize("name", sorted(_MISSED))
def test_once_missed_minima_are_found(name):
    p = _MISSED[name]
    sol = solve_gains(p)
    grid = grid_competitor(p, 200001)  # kv spacing 4e-7, each with its exactly feasible best kw
    assert sol.status == "w_bound", sol
    assert sol.objective <= grid[0] + 1e-12, (sol, grid)
    check_solution(p, sol)


def test_smooth_minimum_is_polished_until_its_bracket_is_small():
    """Regression (make exactness, 1 instance in 5 x 10^5): the polish stopped when the parabola's vertex fell on
    the current point, with the bracket still 1.7e-3 wide and the minimum 2.2e-7 away in kv (f'' ~ 300 there):
    SLSQP beat exact by 7.5e-12. Brent's method stops on the bracket's width."""
    p = GainProblem(pose=(1.1060925565973005, 1.8964856891353175, 5.628271993767195),
                    ref=((1.3081285574507404, 0.6640381105517229), (1.2804270871159804, 0.6842932088364587),
                         (1.2522997013055455, 0.7039525738491655)), sample_time=0.1, v_max=0.5, w_max=0.45)
    sol = solve_gains(p)
    slsqp = point_competitor(p, 0.9841896552491961)  # SLSQP's kv of that run, made exactly feasible
    assert sol.status == "w_bound"
    assert sol.objective <= slsqp[0] + 1e-12
    assert sol.kv == pytest.approx(0.98418966, abs=1e-8)


def test_exact_never_worse_than_trust_constr():
    """A few instances (trust-constr costs ~50 ms a call); measured: it lands ~1e-5 above the optimum."""
    rng = np.random.default_rng(11)
    for i in range(5):
        p = random_problem(rng, "predict")
        ex = solve_gains(p)
        tc = solve_gains(p, "trust-constr")
        assert 0.0 <= tc.v <= p.v_max and abs(tc.w) <= p.w_max
        v, w = p.commands(tc.kv, tc.kw)
        in_box = p.kv_min - 1e-7 <= tc.kv <= p.kv_max + 1e-7 and p.kw_min - 1e-7 <= tc.kw <= p.kw_max + 1e-7
        if in_box and v <= p.v_max + 1e-7 and abs(w) <= p.w_max + 1e-7:
            assert ex.status in FEASIBLE
            assert ex.objective <= tc.objective + 1e-9, f"instance {i}: {p}"


def test_closed_form_path_is_the_global_optimum_when_kw_min_fits():
    """Robot on a straight reference, behind it: both gains at their lower bounds (status interior)."""
    p = GainProblem(pose=(-0.05, 0.0, 0.0), ref=((0.0, 0.0), (0.03, 0.0), (0.06, 0.0)), sample_time=0.1,
                    v_max=0.5, w_max=0.45)
    sol = solve_gains(p)
    assert sol.status == "interior"
    assert (sol.kv, sol.kw) == (pytest.approx(0.92, abs=1e-15), pytest.approx(0.94, abs=1e-15))
    # Far behind: V binds; kv is the root of |d + (1-kv) e| = T0 v_max.
    p = GainProblem(pose=(-2.0, 0.0, 0.0), ref=((0.0, 0.0), (0.03, 0.0), (0.06, 0.0)), sample_time=0.1,
                    v_max=0.5, w_max=0.45)
    sol = solve_gains(p)
    assert sol.status == "v_bound"
    assert sol.kv == pytest.approx(1.0 - (0.05 - 0.03) / 2.0, abs=1e-12)
    assert sol.v == pytest.approx(0.5, abs=1e-12)


def test_too_fast_reference_is_infeasible_v_and_saturated():
    p = GainProblem(pose=(0.0, 0.0, 0.0), ref=((0.0, 0.0), (0.08, 0.0), (0.16, 0.0)), sample_time=0.1,
                    v_max=0.5, w_max=0.45)
    sol = solve_gains(p)
    assert sol.status == "infeasible_v"
    assert sol.v == 0.5 and sol.v_cmd == pytest.approx(0.8)


def test_unknown_method_rejected():
    p = GainProblem(pose=(0.0, 0.0, 0.0), ref=((0.0, 0.0), (0.03, 0.0), (0.06, 0.0)), sample_time=0.1,
                    v_max=0.5, w_max=0.45)
    with pytest.raises(ValueError, match="method"):
        solve_gains(p, "fmincon")
