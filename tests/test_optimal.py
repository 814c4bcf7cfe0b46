"""The limit: open-loop optimal tracking, its bound property, its checks and its cache.

Every expected number here comes from outside the solver: a reference the robot can follow exactly (IAE 0 by
construction), a straight line faster than v_max (IAE derived by hand), or a closed-loop controller's own run
through the real simulator (the bound property). Problems are short (N = 100-200 samples) to keep CI fast.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("casadi")

from boundtrack.control import ConstrainedController  # noqa: E402
from boundtrack.core.limits import violations  # noqa: E402
from boundtrack.core.params import Limits  # noqa: E402
from boundtrack.core.reference import (  # noqa: E402
    Reference,
    from_samples,
    from_segments,
    from_velocities,
    random_smooth,  # noqa: E402
    square,
)
from boundtrack.experiments.compare import (
    make_controller,  # noqa: E402
)
from boundtrack.io.optimal_cache import OptimalCache  # noqa: E402
from boundtrack.optimal import SOLVED, cache_key, optimal_for_scenario, optimal_tracking  # noqa: E402
from boundtrack.optimal import scenario as optimal_scenario  # noqa: E402
from boundtrack.sim import make_plant, simulate  # noqa: E402
from boundtrack.sim.disturbance import GaussianNoise, ProportionalToReference, WheelSlip  # noqa: E402
from boundtrack.sim.metrics import summarize  # noqa: E402
from boundtrack.sim.plants import ActuatorPlant  # noqa: E402

T0 = 0.1
PAPER = Limits(0.5, 0.45)  # Section 4.1
#: Two starts and no hops, where the answer does not depend on finding the best of several local optima.
FEW = {"starts": ("boundtrack", "reference"), "hops": 0}


@dataclasses.dataclass(frozen=True)
class Scn:
    """A scenario as the comparison has them (reference, start, limits)."""

    name: str
    reference: Reference
    start: tuple[float, float, float]
    limits: Limits = PAPER


def hand_iae(reference: Reference, plant: str, start, v, w, disturbance=None) -> float:
    """IAE = T0 sum_{n=0}^{N-1} |pd(n) - p(n)| (sim/metrics.py ``summarize``), by rolling the commands through
    the plant's ``step`` here, independently of the optimal package's own replay."""
    p = make_plant(plant, reference.sample_time)
    state = p.initial(start)
    err = []
    for n in range(len(reference)):
        err.append(math.hypot(reference.xy[n, 0] - state[0], reference.xy[n, 1] - state[1]))
        va, wa = float(v[n]), float(w[n])
        if disturbance is not None:
            va, wa = disturbance.apply(n, va, wa, reference)
        state = p.step(state, va, wa)
    return reference.sample_time * float(np.sum(err))


def closed_loop_iae(sc: Scn, controller: str, plant: str = "arc", disturbance=None) -> float:
    run = simulate(make_controller(controller, sc.limits, T0), make_plant(plant, T0), sc.reference, sc.start,
                   disturbance=disturbance)
    return float(summarize(run, v_max=sc.limits.v_max, w_max=sc.limits.w_max)["iae"])


def assert_bounds(res, limits: Limits) -> None:
    # Exact: the returned commands are never outside the bounds. (They are clipped, but a solution outside
    # them would also fail the replay check, since clipping would change its IAE.)
    assert np.all(np.abs(res.v) <= limits.v_max) and np.all(np.abs(res.w) <= limits.w_max)
    assert res.v.shape == res.w.shape == (res.states.shape[0] - 1,)
    assert res.states.shape[1] == 3


# --- (a) IAE ~ 0 where the robot can follow exactly ---------------------------------------------------------
def test_zero_iae_on_a_reference_the_euler_plant_follows_exactly():
    # Eq. 12 *is* the euler plant: V = vd, W = wd from pd(0) with theta_d(0) tracks with zero error.
    n = 150
    k = np.arange(n - 1)
    ref = from_velocities((0.5, -0.2), 0.3 + 0.1 * np.sin(0.05 * k), 0.3 * np.sin(0.03 * k), T0, theta0=0.2)
    res = optimal_tracking(ref, (0.5, -0.2, 0.2), "euler", PAPER, **FEW)
    assert res.success and res.status in SOLVED
    assert res.iae < 1e-6
    assert_bounds(res, PAPER)


def test_zero_iae_on_a_circle_the_arc_plant_follows_exactly():
    # Exact samples of a circle R = 2 m at V = 0.3 m/s (W = 0.15 rad/s): constant commands on the arc plant
    # (exact zero-order-hold integration) stay on it, so the optimum is 0 and the commands are (0.3, 0.15).
    n = 150
    t = T0 * np.arange(n)
    xy = np.column_stack((2.0 * np.sin(0.15 * t), 2.0 * (1.0 - np.cos(0.15 * t))))
    ref = from_samples(t, xy, T0, theta=0.15 * t)
    res = optimal_tracking(ref, (0.0, 0.0, 0.0), "arc", PAPER, **FEW)
    assert res.success
    assert res.iae < 1e-6
    np.testing.assert_allclose(res.v[:-1], 0.3, atol=1e-6)
    np.testing.assert_allclose(res.w[:-1], 0.15, atol=1e-6)


# --- (c) hand-derived: a reference faster than v_max ---------------------------------------------------------
@pytest.fixture(scope="module")
def too_fast():
    # pd(n) = (s n T0, 0) with s = 0.8 > v_max = 0.5, robot at (0, 0, 0). After n steps the robot is at most
    # v_max n T0 from its start (an arc's chord is never longer than the arc), so |pd(n) - p(n)| >=
    # (s - v_max) n T0, with equality only by driving straight at v_max. Hence
    # IAE_opt = T0 sum_{n=0}^{N-1} (s - v_max) n T0 = T0^2 (s - v_max) N (N - 1) / 2.
    s = 0.8
    ref = from_segments((0.0, 0.0), [(s, 0.0, 15.0)], T0)
    return ref, s, optimal_tracking(ref, (0.0, 0.0, 0.0), "arc", PAPER, **FEW)


def test_hand_derived_optimum_of_a_reference_faster_than_v_max(too_fast):
    ref, s, res = too_fast
    n = len(ref)
    expected = T0 * T0 * (s - PAPER.v_max) * n * (n - 1) / 2
    assert res.success
    # IPOPT's tolerance 1e-10 on a problem of ~900 variables: 1e-8 relative is ample and still tight.
    assert res.iae == pytest.approx(expected, rel=1e-8)
    np.testing.assert_allclose(res.v[:-1], PAPER.v_max, atol=1e-8)
    np.testing.assert_allclose(res.w[:-1], 0.0, atol=1e-6)


def test_reported_iae_is_the_comparison_metric_of_the_commands(too_fast):
    ref, _, res = too_fast
    assert res.iae == pytest.approx(hand_iae(ref, "arc", (0.0, 0.0, 0.0), res.v, res.w), rel=1e-12)
    assert res.iae == pytest.approx(T0 * float(np.sum(res.error)), rel=1e-12)
    np.testing.assert_allclose(res.error, np.hypot(*(ref.xy - res.states[:-1, :2]).T), atol=1e-12)
    assert res.iae == pytest.approx(res.iae_nlp, rel=1e-6)


# --- (b), (d) the bound property, and the bounds -------------------------------------------------------------
def _short_scenarios() -> list[Scn]:
    rng = np.random.default_rng(np.random.SeedSequence(12_03))
    rnd = random_smooth(rng, PAPER, T0, 15.0, start=(0.6, -0.4), theta0=1.0)
    line = from_segments((0.0, 0.0), [(0.3, 0.0, 8.0), (0.3, 0.25, 8.0)], T0)
    th = float(line.theta[0])
    return [
        Scn("random", rnd, (0.0, 0.0, -2.0)),
        Scn("reversed", line, (0.0, -1.5, th + math.pi)),  # 1.5 m to the right of pd(0), heading reversed
        Scn("corner", square((0.0, 0.0), 2.0, 0.3, T0, laps=0.4), (0.0, 0.0, 0.0)),
    ]


SHORT = _short_scenarios()


@pytest.fixture(scope="module")
def solved():
    return {sc.name: optimal_tracking(sc.reference, sc.start, "arc", sc.limits) for sc in SHORT}


@pytest.mark.parametrize("sc", SHORT, ids=[s.name for s in SHORT])
def test_optimum_is_below_every_closed_loop_controller(sc, solved):
    res = solved[sc.name]
    assert res.success, res.message
    assert res.iae < 0.95 * closed_loop_iae(sc, "boundtrack")  # warm start, but not the kept candidate
    assert res.iae <= closed_loop_iae(sc, "kanayama-scale")  # not a warm start at all
    assert res.iae <= closed_loop_iae(sc, "kanayama-clip")
    assert_bounds(res, sc.limits)
    assert res.iae == pytest.approx(hand_iae(sc.reference, "arc", sc.start, res.v, res.w), rel=1e-12)


def test_optimum_under_the_eq26_disturbance_is_below_the_controllers():
    sc = SHORT[0]
    d = ProportionalToReference()
    res = optimal_tracking(sc.reference, sc.start, "arc", sc.limits, disturbance=d)
    assert res.success, res.message
    assert res.iae <= closed_loop_iae(sc, "boundtrack", disturbance=d)
    assert res.iae <= closed_loop_iae(sc, "kanayama-scale", disturbance=d)
    assert res.iae == pytest.approx(hand_iae(sc.reference, "arc", sc.start, res.v, res.w, d), rel=1e-12)
    assert_bounds(res, sc.limits)


@pytest.mark.parametrize("plant", ["euler", "pioneer"])
def test_other_plants_are_solved_on_their_own_model(plant):
    # The replay through the real plant matches the NLP's objective only if the NLP integrates the same model
    # (for the pioneer, the dynamic model by RK4 with the simulator's inner step).
    sc = Scn("r", from_segments((0.0, 0.0), [(0.3, 0.2, 8.0)], T0), (0.0, -0.3, 0.3))
    res = optimal_tracking(sc.reference, sc.start, plant, sc.limits, disturbance=WheelSlip(), **FEW)
    assert res.success, res.message
    assert res.iae <= closed_loop_iae(sc, "boundtrack", plant, WheelSlip())
    assert res.iae == pytest.approx(hand_iae(sc.reference, plant, sc.start, res.v, res.w, WheelSlip()), rel=1e-12)


def test_driving_backwards_is_found_when_the_reference_is_behind():
    # The robot at (0, 0) facing +x; the reference leaves from 1 m behind it along -x at 0.3 m/s. Driving
    # backwards at once needs no turn, so the optimum beats every forward-driving run.
    ref = from_segments((-1.0, 0.0), [(0.3, 0.0, 10.0)], T0, theta0=math.pi)
    res = optimal_tracking(ref, (0.0, 0.0, 0.0), "arc", PAPER)
    assert res.success
    assert np.all(res.v[:-1] <= 1e-9)  # backwards all along
    # Lower bound by hand: |p(n) - p(0)| <= v_max n T0 and the reference moves away from p(0) at 0.3 m/s:
    # error(n) >= 1 + 0.3 n T0 - 0.5 n T0 while that is positive, i.e. for n T0 < 5 s.
    n = np.arange(len(ref))
    lower = T0 * np.sum(np.maximum(0.0, 1.0 + (0.3 - 0.5) * n * T0))
    assert res.iae >= lower * (1 - 1e-9)
    assert res.iae == pytest.approx(lower, rel=1e-6)  # attained: straight back at v_max, then on it
    assert res.iae < closed_loop_iae(Scn("behind", ref, (0.0, 0.0, 0.0)), "boundtrack")


@settings(max_examples=30)
@given(st.lists(st.tuples(st.floats(-0.5, 0.5), st.floats(-0.45, 0.45)), min_size=1, max_size=30),
       st.floats(-math.pi, math.pi), st.sampled_from(["arc", "euler"]))
def test_reversed_starts_rest_on_the_plants_symmetry(cmds, th, plant):
    # The "-reversed" warm starts use: a robot at th + pi sending (-V, W) moves exactly as one at th sending
    # (V, W). Checked on the simulator's plants themselves.
    p = make_plant(plant, T0)
    a, b = p.initial((0.3, -0.2, th)), p.initial((0.3, -0.2, th + math.pi))
    for v, w in cmds:
        a, b = p.step(a, v, w), p.step(b, -v, w)
        assert math.hypot(a[0] - b[0], a[1] - b[1]) <= 1e-12 and abs(b[2] - a[2] - math.pi) <= 1e-12


def test_same_seed_same_result(too_fast):
    ref = too_fast[0]
    runs = [optimal_tracking(ref, (0.0, 0.3, 0.5), "arc", PAPER, starts=("reference",), hops=1, seed=3)
            for _ in range(2)]
    assert [a.start for a in runs[0].attempts] == ["reference", "hop-1"]
    assert np.array_equal(runs[0].v, runs[1].v) and np.array_equal(runs[0].w, runs[1].w)
    assert runs[0].iae == runs[1].iae


# --- (e) failures are reported ------------------------------------------------------------------------------
def test_iteration_limit_is_a_reported_failure(too_fast):
    ref = too_fast[0]
    res = optimal_tracking(ref, (0.0, 0.0, 0.0), "arc", PAPER, max_iter=1, starts=("boundtrack", "reference"),
                           hops=1)
    assert not res.success
    assert res.status == "Maximum_Iterations_Exceeded"
    assert [a.status for a in res.attempts] == ["Maximum_Iterations_Exceeded"] * 3
    assert "Maximum_Iterations_Exceeded" in res.message
    assert_bounds(res, PAPER)  # even a failed solve returns commands the robot may send


def test_a_solution_the_replay_does_not_confirm_is_a_failure(too_fast):
    # Relaxing IPOPT's bounds (2 %) lets the NLP drive faster than v_max: IPOPT reports success, but the commands
    # sent (clipped to 0.5) give a larger IAE than the NLP's objective, so the result is flagged.
    ref = too_fast[0]
    res = optimal_tracking(ref, (0.0, 0.0, 0.0), "arc", PAPER, ipopt_options={"bound_relax_factor": 0.02}, **FEW)
    assert res.status in SOLVED
    assert not res.success
    assert all(not a.verified for a in res.attempts)
    assert res.iae > res.iae_nlp * (1 + 1e-4)  # 100 x VERIFY_RTOL
    assert "replay differs" in res.message


def test_bad_input_raises_value_error_naming_the_field(too_fast):
    ref = too_fast[0]
    with pytest.raises(ValueError, match="plant"):
        optimal_tracking(ref, (0, 0, 0), "segway", PAPER)
    with pytest.raises(ValueError, match="disturbance"):
        optimal_tracking(ref, (0, 0, 0), "arc", PAPER,
                         disturbance=GaussianNoise(0.01, 0.01, np.random.default_rng(0)))
    with pytest.raises(ValueError, match="starts"):
        optimal_tracking(ref, (0, 0, 0), "arc", PAPER, starts=("nope",))
    with pytest.raises(ValueError, match="warm_start"):
        optimal_tracking(ref, (0, 0, 0), "arc", PAPER, warm_start={"mine": (np.zeros(3), np.zeros(3))})
    with pytest.raises(ValueError, match="hops"):
        optimal_tracking(ref, (0, 0, 0), "arc", PAPER, hops=-1)
    with pytest.raises(ValueError, match="pose"):
        optimal_tracking(ref, (0, math.nan, 0), "arc", PAPER)


def test_a_given_warm_start_is_tried_and_named(too_fast):
    ref = too_fast[0]
    n = len(ref)
    res = optimal_tracking(ref, (0.0, 0.0, 0.0), "arc", PAPER, starts=(), hops=0,
                           warm_start={"stop": (np.zeros(n), np.zeros(n))})
    assert res.success and res.start == "given:stop"
    assert [a.start for a in res.attempts] == ["given:stop"]


# --- (f) the cache ------------------------------------------------------------------------------------------
def test_cache_hit_returns_identical_arrays_without_solving(tmp_path, monkeypatch):
    sc = Scn("c", from_segments((0.0, 0.0), [(0.3, 0.1, 6.0)], T0), (0.0, 0.2, 0.0))
    cache = OptimalCache(tmp_path / "optimal")
    first = optimal_for_scenario(sc, "arc", cache=cache, **FEW)
    assert first.success
    assert len(list((tmp_path / "optimal").iterdir())) == 1

    def no_solve(*args, **kwargs):
        raise AssertionError("a cache hit must not solve again")

    monkeypatch.setattr(optimal_scenario, "optimal_tracking", no_solve)
    again = optimal_for_scenario(sc, "arc", cache=OptimalCache(tmp_path / "optimal"), **FEW)
    for name in ("v", "w", "states", "error"):
        a, b = getattr(first, name), getattr(again, name)
        assert a.dtype == b.dtype and np.array_equal(a, b)
    for f in ("iae", "iae_nlp", "status", "success", "iterations", "start", "message", "plant", "sample_time",
              "limits", "attempts"):
        assert getattr(first, f) == getattr(again, f)
    # A different problem (another plant) is a miss: it would have to be solved.
    with pytest.raises(AssertionError, match="must not solve"):
        optimal_for_scenario(sc, "euler", cache=cache, **FEW)
    with pytest.raises(AssertionError, match="must not solve"):  # other solver options: another problem
        optimal_for_scenario(sc, "arc", cache=cache, starts=("boundtrack",), hops=0)


# --- robot limits (acceleration, wheel speeds) on the applied commands ---------------------------------------

ROBOT = Limits(0.5, 0.45, a_max=0.3, alpha_max=0.5, wheel_speed_max=0.45, track_width=0.33)


@pytest.mark.parametrize("plant", ["arc", "pioneer"])
def test_robot_limits_hold_and_tighten_the_bound(plant):
    # A reference that starts at 0.4 m/s while turning at 0.3 rad/s: from rest, a_max = 0.3 m/s^2 needs 1.3 s
    # to reach its speed, and 0.4 + 0.3 * 0.165 = 0.45 m/s is the outer wheel's bound.
    sc = Scn("robot", from_segments((0.0, 0.0), [(0.4, 0.3, 6.0)], T0), (0.0, 0.0, 0.0))
    d = ProportionalToReference()
    res = optimal_tracking(sc.reference, sc.start, plant, ROBOT, disturbance=d, **FEW)
    free = optimal_tracking(sc.reference, sc.start, plant, PAPER, disturbance=d, **FEW)
    assert res.success, res.message
    assert res.limits == ROBOT
    applied = np.array([d.apply(n, v, w, sc.reference) for n, (v, w) in enumerate(zip(res.v, res.w, strict=True))])
    bad = violations(applied[:, 0], applied[:, 1], ROBOT, T0)
    assert all(b["count"] == 0 for b in bad.values()), bad  # the applied commands hold every limit
    assert res.iae > free.iae * (1 + 1e-3)  # the limits cost IAE here: the relaxation is a looser bound
    # Every controller's run through the actuators is a feasible point of the problem.
    ctl = ConstrainedController(ROBOT, T0)
    run = simulate(ctl, ActuatorPlant(make_plant(plant, T0), ROBOT), sc.reference, sc.start, disturbance=d)
    assert res.iae <= float(summarize(run)["iae"])


def test_cache_keeps_robot_limits(tmp_path):
    sc = Scn("c", from_segments((0.0, 0.0), [(0.3, 0.1, 4.0)], T0), (0.0, 0.2, 0.0), limits=ROBOT)
    cache = OptimalCache(tmp_path)
    first = optimal_for_scenario(sc, "arc", cache=cache, **FEW)
    again = optimal_for_scenario(sc, "arc", cache=OptimalCache(tmp_path), **FEW)
    assert again.limits == ROBOT and np.array_equal(first.v, again.v)
    k = [cache_key(sc.reference, sc.start, "arc", lim) for lim in (PAPER, ROBOT, Limits(0.5, 0.45),
                                                                     dataclasses.replace(ROBOT, a_max=0.31))]
    assert k[0] == k[2]  # no robot limit: the key of the bounds alone (cached optima stay valid)
    assert len({k[0], k[1], k[3]}) == 3


def test_cache_key_changes_with_every_input():
    ref = from_segments((0.0, 0.0), [(0.3, 0.1, 3.0)], T0)
    base = dict(reference=ref, start=(0.0, 0.0, 0.0), plant_name="arc", limits=PAPER)
    k0 = cache_key(**base)
    assert k0 == cache_key(**base)
    xy = ref.xy.copy()
    xy[5, 0] = np.nextafter(xy[5, 0], 1.0)  # one ulp of one sample
    nudged = Reference(ref.sample_time, ref.t, xy, ref.theta, ref.v, ref.w)
    slow = from_segments((0.0, 0.0), [(0.3, 0.1, 3.0)], 0.05)
    variants = [
        dict(base, reference=nudged), dict(base, reference=slow), dict(base, start=(0.0, 0.0, 1e-12)),
        dict(base, plant_name="euler"), dict(base, limits=Limits(0.5, 0.46)),
        dict(base, disturbance=ProportionalToReference()), dict(base, disturbance=ProportionalToReference(0.2)),
        dict(base, options={"max_iter": 10}),
    ]
    keys = {cache_key(**v) for v in variants}
    assert k0 not in keys and len(keys) == len(variants)


def test_unreadable_cache_entry_is_a_miss(tmp_path):
    cache = OptimalCache(tmp_path)
    key = "ab" * 32
    (tmp_path / key).mkdir()
    (tmp_path / key / "result.json").write_text("{not json", encoding="utf-8")
    assert cache.get(key) is None
    with pytest.raises(ValueError, match="key"):
        cache.get("../escape")


def _tamper_json(change):
    def edit(entry):
        meta = json.loads((entry / "result.json").read_text())
        change(meta)
        (entry / "result.json").write_text(json.dumps(meta))
    return edit


def _tamper_npz(entry):
    with np.load(entry / "result.npz") as data:
        arrays = {k: np.array(data[k]) for k in data.files}
    arrays["v"][3] += 1e-3
    np.savez(entry / "result.npz", **arrays)


@pytest.mark.parametrize("edit, why", [
    (_tamper_json(lambda m: m.update(iae=m["iae"] * 0.5)), "does not match its digest"),
    (_tamper_json(lambda m: m.update(iae=None)), "does not match its digest"),  # NaN is stored as null
    (_tamper_json(lambda m: m.pop("digest")), "does not match its digest"),  # an entry without a digest
    (_tamper_json(lambda m: m.pop("attempts")), "does not match its digest"),
    (_tamper_npz, "does not match its digest"),
    (lambda e: (e / "result.json").write_text((e / "result.json").read_text()[:50]), "cannot be read"),
    (lambda e: (e / "result.npz").write_bytes((e / "result.npz").read_bytes()[:100]), "cannot be read"),
], ids=["iae-changed", "iae-nan", "no-digest", "key-removed", "array-changed", "json-truncated", "npz-truncated"])
def test_a_tampered_cache_entry_is_solved_again_and_named(tmp_path, edit, why):
    sc = Scn("c", from_segments((0.0, 0.0), [(0.3, 0.1, 3.0)], T0), (0.0, 0.2, 0.0))
    first = optimal_for_scenario(sc, "arc", cache=OptimalCache(tmp_path), **FEW)
    (entry,) = list(tmp_path.iterdir())
    edit(entry)
    cache = OptimalCache(tmp_path)
    assert cache.get(entry.name) is None
    assert len(cache.rejected) == 1 and cache.rejected[0].startswith(f"{entry}: ") and why in cache.rejected[0]
    again = optimal_for_scenario(sc, "arc", cache=cache, **FEW)  # solved again, and the entry rewritten
    assert again.iae == first.iae and np.array_equal(again.v, first.v)
    fresh = OptimalCache(tmp_path)
    assert np.array_equal(fresh.get(entry.name).v, first.v) and fresh.rejected == []


# --- the dynamic plants: a compiled step and a start from the kinematic optimum ------------------------------


def test_compiled_pioneer_step_is_the_interpreted_one():
    # The Pioneer's step compiled to C must be the same function as CasADi's interpreted one, derivatives too
    # (the NLP's Jacobian and Hessian come from them); values agree to rounding.
    import casadi as ca

    from boundtrack.optimal import _nlp

    plant = make_plant("pioneer", T0)
    compiled, nx = _nlp._symbolic_step(ca, plant)
    assert nx == 5
    q, u = ca.SX.sym("q", 5), ca.SX.sym("u", 2)
    plain = _plain_pioneer_step(ca, plant)
    assert plain is not compiled
    rng = np.random.default_rng(7)
    jac_c = ca.Function("jc", [q, u], [ca.jacobian(compiled(q, u), ca.vertcat(q, u))])
    jac_p = ca.Function("jp", [q, u], [ca.jacobian(plain(q, u), ca.vertcat(q, u))])
    for _ in range(20):
        qv = rng.uniform(-1, 1, 5)
        uv = rng.uniform(-0.5, 0.5, 2)
        np.testing.assert_allclose(np.asarray(compiled(qv, uv)), np.asarray(plain(qv, uv)), rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(np.asarray(jac_c(qv, uv)), np.asarray(jac_p(qv, uv)), rtol=1e-12, atol=1e-14)
    # And it is the simulator's step.
    qv, uv = np.array([0.1, -0.2, 0.3, 0.2, 0.1]), np.array([0.4, 0.2])
    np.testing.assert_allclose(np.asarray(compiled(qv, uv)).ravel(), plant.step(tuple(qv), *uv), rtol=1e-13)


def test_compiled_pioneer_step_leaves_the_working_directory_alone(tmp_path, monkeypatch):
    # CasADi writes the C source and objects to the working directory unless told otherwise, and they live as
    # long as the compiled function (the whole process): a run killed then left them in the user's folder.
    import casadi as ca

    from boundtrack.optimal import _nlp

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(_nlp, "_COMPILED", {})  # compile anew, whatever this process compiled before
    compiled, _ = _nlp._symbolic_step(ca, make_plant("pioneer", T0))
    np.testing.assert_allclose(np.asarray(compiled(np.zeros(5), np.zeros(2))).ravel(), np.zeros(5), atol=0)
    assert list(tmp_path.iterdir()) == []


def _plain_pioneer_step(ca, plant):
    """The interpreted step (what _symbolic_step compiles), with the compile switched off."""
    from boundtrack.optimal import _nlp

    saved = dict(_nlp._COMPILED)
    _nlp._COMPILED.clear()
    real = _nlp._pioneer_step
    try:
        _nlp._pioneer_step = lambda ca_, plant_, step: step  # type: ignore[assignment]
        f, _ = _nlp._symbolic_step(ca, plant)
    finally:
        _nlp._pioneer_step = real  # type: ignore[assignment]
        _nlp._COMPILED.update(saved)
    return f


class _DictCache:
    def __init__(self):
        self.store = {}

    def get(self, key):
        return self.store.get(key)

    def put(self, key, result):
        self.store[key] = result


def test_pioneer_optimum_starts_from_the_kinematic_one_and_matches_every_start():
    # The dynamic plant's optimum from the arc plant's optimum (one start, the hops) reaches what every
    # built-in start reaches; the arc problem is solved once and kept in the cache.
    sc = Scn("k", from_segments((0.0, 0.0), [(0.3, 0.25, 6.0), (0.3, -0.3, 6.0)], T0), (0.0, -0.4, 0.5))
    cache = _DictCache()
    fast = optimal_for_scenario(sc, "pioneer", cache=cache, hops=1)
    assert fast.success, fast.message
    assert [a.start for a in fast.attempts] == ["given:kinematic", "hop-1"]
    assert len(cache.store) == 2  # the arc twin and the pioneer problem
    arc = optimal_for_scenario(sc, "arc", cache=cache, hops=1)
    assert len(cache.store) == 2  # a hit
    assert arc.success
    full = optimal_for_scenario(sc, "pioneer", hops=1, kinematic_start=False)
    assert full.success, full.message
    assert len(full.attempts) > 3
    assert fast.iae <= full.iae * (1 + 1e-6)
    assert fast.iae <= closed_loop_iae(sc, "boundtrack", "pioneer")


def test_a_pioneer_group_is_cached_only_when_its_own_problem_was(tmp_path):
    # The comparison's optimum task says "cached" only when the group's own problem was found, not when only
    # its kinematic twin (solved by the arc group before it) was.
    from boundtrack.experiments.compare.catalogue import Scenario
    from boundtrack.experiments.compare.optimum import optimal_task
    from boundtrack.spec import spec_from_dict

    spec = spec_from_dict({"name": "short", "start": [0.0, -0.3, 0.4],
                           "reference": {"kind": "segments", "segments": [[0.3, 0.2, 5.0]], "start": [0.0, 0.0]}})
    sc = Scenario(spec, "user")
    opts = {"hops": 0, "seed": 0, "max_iter": 3000, "tol": 1e-10, "starts": ["boundtrack"]}
    arc = optimal_task(sc, "arc", "none", str(tmp_path), options=opts)
    assert arc["success"] and not arc["cached"]
    first = optimal_task(sc, "pioneer", "none", str(tmp_path), options=opts)
    assert first["success"] and not first["cached"] and first["seconds"] > 0
    again = optimal_task(sc, "pioneer", "none", str(tmp_path), options=opts)
    assert again["cached"] and again["seconds"] == 0.0 and again["iae"] == first["iae"]


@pytest.mark.parametrize("heading", [0.5, 0.5 + math.pi])
def test_the_comparisons_two_starts_reach_what_every_start_and_hop_reach(heading):
    # The comparison solves from `boundtrack` and `boundtrack-reversed` only, without hops (OPTIMAL_OPTIONS,
    # chosen from a full run's attempts); on a short group facing the reference and one facing away (where
    # driving backwards wins) that reaches the best of all seven starts and two hops.
    from boundtrack.experiments.compare.optimum import OPTIMAL_OPTIONS

    sc = Scn("two", from_segments((0.0, 0.0), [(0.3, 0.25, 6.0), (0.3, -0.3, 6.0)], T0), (0.4, -0.6, heading))
    two = optimal_for_scenario(sc, "arc", **OPTIMAL_OPTIONS)
    assert two.success, two.message
    assert [a.start for a in two.attempts] == ["boundtrack", "boundtrack-reversed"]
    every = optimal_for_scenario(sc, "arc", hops=2)
    assert every.success, every.message
    assert len(every.attempts) >= 6
    assert two.iae <= every.iae * (1 + 1e-6)
