"""Plants: arc against a fine RK4 of Eq. 1, Euler exactness, Pioneer equilibrium, actuator limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from boundtrack.sim.plants import ARC_EPS, ActuatorLimits, ArcPlant, EulerPlant, PioneerPlant, make_plant


def rk4_unicycle(state, v, w, t, n=2000):
    x, y, th = state
    h = t / n
    f = lambda th: (v * math.cos(th), v * math.sin(th), w)  # noqa: E731
    for _ in range(n):
        k1 = f(th)
        k2 = f(th + 0.5 * h * k1[2])
        k3 = f(th + 0.5 * h * k2[2])
        k4 = f(th + h * k3[2])
        x += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        y += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        th += h / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
    return x, y, th


@pytest.mark.parametrize("w", [0.45, -0.3, 2.0, 1e-3, 0.0, 0.5e-9 / 0.1, 2e-9 / 0.1, -5e-9])
def test_arc_matches_fine_rk4_on_both_branches(w):
    plant = ArcPlant(0.1)
    for state in [(0.0, 0.0, 0.0), (1.0, -2.0, 2.5), (-3.0, 0.5, -1.2)]:
        for v in (0.5, -0.2, 1.7):
            got = plant.step(state, v, w)
            ref = rk4_unicycle(state, v, w, 0.1)
            assert np.allclose(got, ref, atol=1e-12, rtol=0), (state, v, w)


def test_arc_continuous_across_straight_line_threshold():
    plant = ArcPlant(0.1)
    state = (0.3, -0.4, 0.9)
    w_edge = ARC_EPS / 0.1
    below = plant.step(state, 0.5, w_edge * (1 - 1e-6))
    above = plant.step(state, 0.5, w_edge * (1 + 1e-6))
    assert np.allclose(below, above, atol=1e-14, rtol=0)


def test_euler_is_eq2_exactly():
    plant = EulerPlant(0.05)
    x, y, th = plant.step((1.0, 2.0, 0.3), 0.4, -0.2)
    assert (x, y, th) == (1.0 + 0.05 * 0.4 * math.cos(0.3), 2.0 + 0.05 * 0.4 * math.sin(0.3), 0.3 - 0.05 * 0.2)


@pytest.mark.parametrize("name", ["pioneer", "pioneer-p3dx"])
def test_pioneer_steady_state_matches_model_equilibrium(name):
    plant = make_plant(name, 0.1)
    t1, t2, t3, t4, t5, t6 = plant.params
    v_ref, w_ref = 0.4, 0.3
    state = plant.initial((0.0, 0.0, 0.0))
    for _ in range(300):  # 30 s, ~100 time constants
        state = plant.step(state, v_ref, w_ref)
    u, om = state[3], state[4]
    # Equilibrium of udot = 0, wdot = 0: t4 u = v_ref + t3 om^2, om (t5 u + t6) = w_ref (fixed point).
    ue, oe = v_ref / t4, w_ref / t6
    for _ in range(100):
        ue = (v_ref + t3 * oe * oe) / t4
        oe = w_ref / (t5 * ue + t6)
    assert u == pytest.approx(ue, rel=1e-9)
    assert om == pytest.approx(oe, rel=1e-9)


def test_pioneer_starts_at_rest_and_lags():
    plant = PioneerPlant(0.1)
    s0 = plant.initial((0.0, 0.0, 0.0))
    assert s0[3:] == (0.0, 0.0)
    s1 = plant.step(s0, 0.5, 0.0)
    assert 0.0 < s1[3] < 0.5  # first-order lag: not there yet after one sample
    assert s1[0] < 0.5 * 0.1


def test_actuator_limits_clip():
    lim = ActuatorLimits(0.7, 2.44)
    assert lim.apply(1.0, -3.0) == (0.7, -2.44)
    assert lim.apply(-1.0, 3.0) == (-0.7, 2.44)
    assert lim.apply(0.3, 0.1) == (0.3, 0.1)
    with pytest.raises(ValueError, match="v_max"):
        ActuatorLimits(0.0, 1.0)


def test_unknown_plant_rejected():
    with pytest.raises(ValueError, match="plant"):
        make_plant("segway", 0.1)
