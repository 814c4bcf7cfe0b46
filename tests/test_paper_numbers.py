"""The paper's claims of Sections 4.1-4.4 (SPEC §5), each with its source and a justified tolerance.

Scenarios are built directly from boundtrack.core.reference (not from the TOML files).
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from boundtrack.control import ConstrainedController, FixedGainController
from boundtrack.core.params import Limits
from boundtrack.core.reference import from_segments
from boundtrack.sim import make_plant, simulate
from boundtrack.sim.disturbance import ProportionalToReference
from boundtrack.sim.metrics import first_time_at_bound, table1_cost
from conftest import LINE_CIRCLE, T0, V_MAX, W_MAX

LIM = Limits(V_MAX, W_MAX)
BOUNDS_TOL = 1e-9  # bounds are on the sent command; 1e-9 covers only float formatting of the limits


def run(ref, controller=None, plant="arc", **kw):
    ctrl = controller or ConstrainedController(LIM, ref.sample_time)
    return simulate(ctrl, make_plant(plant, ref.sample_time), ref, (0.0, 0.0, 0.0), **kw)


@pytest.fixture(scope="module")
def nlp_44(ref_44):
    return run(ref_44)


@pytest.fixture(scope="module")
def fixed_44(ref_44):
    return run(ref_44, FixedGainController(T0))


def assert_bounds_without_saturation(r):
    assert np.all(np.abs(r["v"]) <= V_MAX) and np.all(np.abs(r["w"]) <= W_MAX)
    # No saturation needed: the law's own output is inside the bounds, statuses only interior / v_bound.
    assert np.all(r["v_cmd"] <= V_MAX * (1 + BOUNDS_TOL)) and np.all(np.abs(r["w_cmd"]) <= W_MAX * (1 + BOUNDS_TOL))
    assert set(r["status"].tolist()) <= {"interior", "v_bound"}


def test_41_bounds_held_without_saturation(ref_41):
    # Source: paper Section 4.1, Fig. 5 (|V| <= 0.5, |W| <= 0.45); SPEC §5 [measured]: no saturation needed.
    assert_bounds_without_saturation(run(ref_41))


def test_44_bounds_and_v_at_bound_while_kv_falls(nlp_44):
    # Source: paper Section 4.4, Fig. 13b/c; SPEC §5 [measured]: V at Vmax ~8.7 s, kv 0.99 -> 0.92.
    assert_bounds_without_saturation(nlp_44)
    t_at = first_time_at_bound(nlp_44, V_MAX)
    assert 8.2 <= t_at <= 9.2  # +-0.5 s: a few samples either side of the measured 8.7 s
    kv = nlp_44["kv"]
    assert 0.985 <= kv[0] <= 0.995
    k_end = int(round(t_at / T0))
    assert kv[k_end - 1] <= 0.93 and np.all(np.diff(kv[:k_end]) <= 1e-12)  # kv falls monotonically
    assert np.all(nlp_44["kv"][k_end + 5:] == pytest.approx(0.92, abs=1e-12))


def test_table1_costs(nlp_44, fixed_44):
    # Source: paper Table I, C1 = 72.165 (original), C2 = 61.583 (NLP), C2/C1 = 0.853. Tolerances: C2 within
    # 0.5 % of the paper (the start heading and reference durations are SPEC choices); C1 in SPEC's 71-72
    # (the paper's fixed gains are unknown; kv = kw = 0.94 is fitted, SPEC §2).
    c2 = table1_cost(nlp_44["v"], nlp_44["w"])
    c1 = table1_cost(fixed_44["v"], fixed_44["w"])
    assert c2 == pytest.approx(61.583, rel=5e-3)
    assert 71.0 <= c1 <= 72.0
    assert 0.853 <= c2 / c1 <= 0.87


def test_fixed_gains_exceed_the_bounds(fixed_44):
    # Source: paper Fig. 13a (saturation of the original controller); SPEC §5: V up to ~1.7, |W| ~0.83.
    assert np.max(np.abs(fixed_44["v"])) == pytest.approx(1.7, abs=0.05)
    assert np.max(np.abs(fixed_44["w"])) == pytest.approx(0.83, abs=0.03)
    assert set(fixed_44["status"].tolist()) == {"fixed"}


def test_error_after_convergence_on_arc(nlp_44, ref_41):
    # Source: paper Section 4.4 (< 0.06 m on the real robot); SPEC §5 [measured] ~0.01 m on the arc plant.
    for r in (nlp_44, run(ref_41)):
        e = r["error"][r["t"] > 40]
        assert e.max() < 0.06
        assert 0.005 <= e.max() <= 0.015


@pytest.mark.parametrize("t0,expected", [(0.1, 0.037), (0.05, 0.019)])
def test_eq26_steady_error_shrinks_with_t0(t0, expected):
    # Source: paper Sections 4.2-4.3 (Eq. 26 disturbance); SPEC §5: steady error ~ 0.1 Vd T0 / (1 - kv)
    # = 0.1 * 0.3 * T0 / 0.08. Tolerance 10 %: the arc plant's own model error adds ~0.01 m off-phase.
    ref = from_segments((0.2, 0.2), LINE_CIRCLE, t0)
    r = run(ref, disturbance=ProportionalToReference(0.1))
    steady = r["error"][r["t"] > 40].mean()
    assert steady == pytest.approx(0.1 * 0.3 * t0 / (1 - 0.92), rel=0.1)
    assert steady == pytest.approx(expected, rel=0.1)
    assert np.all(np.abs(r["v"]) <= V_MAX) and np.all(np.abs(r["w"]) <= W_MAX)


def test_square_corners_infeasible_and_error_recovers(ref_square):
    # Source: paper Section 4.1, Figs. 3-4 (square); SPEC §5: corner errors unavoidable with Wmax 0.45
    # (a 90-degree turn takes 3.5 s), error returns near zero between corners of the 4 m square.
    r = run(ref_square)
    counts = Counter(r["status"].tolist())
    assert counts["infeasible_w"] > 0
    assert np.all(np.abs(r["v"]) <= V_MAX) and np.all(np.abs(r["w"]) <= W_MAX)
    side_time = 4.0 / 0.3
    t = r["t"]
    for k in range(2, 8):  # corners after the initial approach
        before = (t > k * side_time - 1.0) & (t < k * side_time - 0.1)  # the last second before corner k
        assert r["error"][before].max() < 0.015, k  # recovered from corner k-1 (which cost > 0.1 m)
        near_corner = (t > k * side_time) & (t < k * side_time + 4)
        assert r["error"][near_corner].max() > 0.1  # the corner itself costs an error


def test_pioneer_plant_bounds_and_error(ref_41, ref_44):
    # Source: SPEC §5 [measured]: on the pioneer plant the bounds still hold, error after convergence
    # ~0.003-0.010 m.
    for ref in (ref_41, ref_44):
        r = run(ref, plant="pioneer")
        assert np.all(np.abs(r["v"]) <= V_MAX) and np.all(np.abs(r["w"]) <= W_MAX)
        e = r["error"][r["t"] > 20]
        assert 0.003 <= e.max() <= 0.010
