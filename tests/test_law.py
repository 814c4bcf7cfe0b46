"""The law of Eqs. 10, 11, 22 and the validation of GainProblem."""

from __future__ import annotations

import math

import numpy as np
import pytest

from boundtrack.core.angles import wrap, wrap_array
from boundtrack.core.law import GainProblem
from boundtrack.core.reference import from_segments
from boundtrack.sim.plants import EulerPlant
from conftest import law_terms, random_problem

OK = dict(pose=(0.0, 0.0, 0.0), ref=((0.0, 0.0), (0.03, 0.0), (0.06, 0.0)), sample_time=0.1, v_max=0.5,
          w_max=0.45)


@pytest.mark.parametrize("field,value", [
    ("pose", (math.nan, 0.0, 0.0)), ("pose", (0.0, math.inf, 0.0)), ("pose", (0.0, 0.0, -math.inf)),
    ("ref", ((math.nan, 0.0), (0.03, 0.0), (0.06, 0.0))), ("ref", ((0.0, 0.0), (0.03, math.inf), (0.06, 0.0))),
    ("ref", ((0.0, 0.0), (0.03, 0.0), (0.06, math.nan))),
    ("sample_time", 0.0), ("sample_time", -0.1), ("sample_time", math.nan), ("v_max", 0.0),
    ("v_max", -1.0), ("v_max", math.inf), ("w_max", 0.0), ("w_max", -0.45),
])
def test_gain_problem_rejects_bad_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        GainProblem(**{**OK, field: value})


@pytest.mark.parametrize("lo,hi", [("kv_min", "kv_max"), ("kw_min", "kw_max")])
def test_gain_problem_rejects_inverted_gain_bounds(lo, hi):
    with pytest.raises(ValueError, match=lo):
        GainProblem(**OK, **{lo: 0.99, hi: 0.95})


def test_gain_problem_rejects_unknown_lookahead():
    with pytest.raises(ValueError, match="heading_lookahead"):
        GainProblem(**OK, heading_lookahead="future")


@pytest.mark.parametrize("mode", ["predict", "previous", "same"])
def test_commands_match_independent_formula(mode):
    rng = np.random.default_rng(3)
    for _ in range(50):
        p = random_problem(rng, mode)
        kv, kw = rng.uniform(0.92, 1.0), rng.uniform(0.94, 1.0)
        a, b, r = law_terms(p, np.array([kv]))
        v, w = p.commands(kv, kw)
        assert v == pytest.approx(r[0] / p.sample_time, rel=1e-12)
        assert w == pytest.approx((a[0] + (1 - kw) * b[0]) / p.sample_time, rel=1e-9, abs=1e-12)
        assert v >= 0.0


def test_wrap_range_and_identity():
    a = np.linspace(-50, 50, 10001)
    w = wrap_array(a)
    assert np.all(w >= -math.pi) and np.all(w < math.pi)
    assert np.allclose(np.cos(w), np.cos(a)) and np.allclose(np.sin(w), np.sin(a))
    assert wrap(math.pi) == -math.pi and wrap(0.3) == pytest.approx(0.3)


def test_exact_heading_gives_geometric_error_decay():
    """With the robot heading = th_ez, one Euler step gives e(n+1) = kv e(n) (Eq. 11's design)."""
    rng = np.random.default_rng(5)
    plant = EulerPlant(0.1)
    for _ in range(30):
        p = random_problem(rng, "same")
        kv = rng.uniform(0.92, 1.0)
        th_ez = p.heading(kv)
        p = GainProblem(pose=(p.pose[0], p.pose[1], th_ez), ref=p.ref, sample_time=0.1, v_max=0.5, w_max=0.45)
        v, _ = p.commands(kv, 0.97)
        x, y, _ = plant.step(p.pose, v, 0.0)
        e0 = np.subtract(p.ref[0], p.pose[:2])
        e1 = np.subtract(p.ref[1], (x, y))
        assert np.allclose(e1, kv * e0, atol=1e-14)


def test_predict_mode_heading_error_contracts_by_kw_on_euler():
    """th_ez(n+1) - th(n+1) = kw (th_ez(n) - th(n)) exactly on the Euler plant (``predict``, docs/design.md)."""
    ref = from_segments((0.2, 0.2), [(0.3, 0.25, 20.0)], 0.1)
    plant = EulerPlant(0.1)
    rng = np.random.default_rng(9)
    checked = 0
    for _ in range(60):
        n = int(rng.integers(0, len(ref) - 3))
        pd0 = ref.point(n)
        state = (pd0[0] - rng.uniform(-0.3, 0.3), pd0[1] - rng.uniform(-0.3, 0.3), rng.uniform(-1, 1))
        kv, kw = rng.uniform(0.92, 1.0), rng.uniform(0.94, 1.0)
        p = GainProblem(pose=state, ref=ref.window(n), sample_time=0.1, v_max=10, w_max=10)
        v, w = p.commands(kv, kw)
        nxt = plant.step(state, v, w)
        p1 = GainProblem(pose=nxt, ref=ref.window(n + 1), sample_time=0.1, v_max=10, w_max=10)
        before = wrap(p.heading(kv) - state[2])
        after = wrap(p1.heading(kv) - nxt[2])
        if abs(before) > 2.5:  # keep away from the wrap seam, where kw*(+-pi) is ambiguous
            continue
        assert after == pytest.approx(kw * before, abs=1e-9)
        checked += 1
    assert checked >= 40


def test_previous_mode_first_sample_is_pure_p_law():
    """At n = 0 th_ez_prev := th_ez, so a = 0 and W = (1 - kw) wrap(th_ez - th) / T0 (``previous``, docs/design.md)."""
    p = GainProblem(pose=(0.0, 0.0, 0.5), ref=((0.1, 0.1), (0.13, 0.1), (0.16, 0.1)), sample_time=0.1,
                    v_max=0.5, w_max=0.45, heading_lookahead="previous")
    kv, kw = 0.95, 0.96
    v, w = p.commands(kv, kw)
    assert w == pytest.approx((1 - kw) * wrap(p.heading(kv) - 0.5) / 0.1, rel=1e-12)


def test_robot_on_reference_with_stopped_reference_keeps_heading():
    """|Delta| < 1e-12: th_ez keeps th(n) (atan2(0, 0) is undefined), V = 0 and W = 0."""
    p = GainProblem(pose=(1.0, 2.0, 0.7), ref=((1.0, 2.0), (1.0, 2.0), (1.0, 2.0)), sample_time=0.1,
                    v_max=0.5, w_max=0.45)
    assert p.heading(0.95) == 0.7
    assert p.commands(0.95, 0.95) == (0.0, 0.0)
