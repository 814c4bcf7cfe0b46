"""The drift observer (boundtrack.control.observer): its estimate, its effect, and the bounds it keeps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from boundtrack.control.observer import DriftObserver
from boundtrack.control.tracker import ConstrainedController
from boundtrack.core.params import GainBounds, Limits
from boundtrack.experiments.run import execute
from boundtrack.spec.files import load_spec, spec_from_dict, with_changes


@given(cx=st.floats(-0.05, 0.05), cy=st.floats(-0.05, 0.05), gain=st.floats(0.05, 0.9),
       v=st.floats(-0.5, 0.5), th=st.floats(-math.pi, math.pi))
def test_drift_converges_geometrically_to_a_constant_drift(cx, cy, gain, v, th):
    # A robot that moves as the Euler model says plus a constant (cx, cy) per sample: the estimate's error
    # shrinks by (1 - gain) per sample (the filter's definition), from (cx, cy) at the first prediction.
    t0 = 0.1
    obs = DriftObserver(gain, t0)
    x, y, h = 1.0, -2.0, th
    w, ch = 0.3, 0.02  # the robot turns by T0 w + ch per sample
    obs.update(x, y, h)
    assert obs.drift == (0.0, 0.0) and obs.heading_drift == 0.0  # the first sample has nothing to compare with
    for k in range(1, 30):
        obs.record(x, y, h, v, w)
        x, y, h = x + t0 * v * math.cos(h) + cx, y + t0 * v * math.sin(h) + cy, h + t0 * w + ch
        obs.update(x, y, h)
        want = 1.0 - (1.0 - gain) ** k
        assert obs.drift[0] == pytest.approx(cx * want, abs=1e-12)
        assert obs.drift[1] == pytest.approx(cy * want, abs=1e-12)
        assert obs.heading_drift == pytest.approx(ch * want, abs=1e-12)


def test_shift_moves_the_look_ahead_by_one_and_two_drifts():
    obs = DriftObserver(0.5, 0.1)
    obs._bx, obs._by = 0.01, -0.02  # noqa: SLF001 - the shift's definition, independent of the filter
    assert obs.shift(((0.0, 0.0), (1.0, 1.0), (2.0, 2.0))) == ((0.0, 0.0), (0.99, 1.02), (1.98, 2.04))


def test_on_its_own_model_the_observer_sees_no_drift():
    # The Euler plant is exactly the law's model: every prediction is right, so every sample is the paper's.
    base = {("plant", "kind"): "euler"}
    off = execute(with_changes(load_spec("paper-4.1-line-circle"), base))[0]
    on = execute(with_changes(load_spec("paper-4.1-line-circle"), {**base, ("controller", "observer"): 0.5}))[0]
    for col in ("x", "y", "theta", "v", "w"):
        np.testing.assert_allclose(on[col], off[col], rtol=0, atol=1e-12)


@pytest.mark.parametrize("name, t0_error", [("paper-4.2-disturbance", 0.037), ("paper-4.3-disturbance-T0-0.05", 0.019)])
def test_observer_removes_the_steady_error_of_eq26_on_the_line(name, t0_error):
    # Section 4.2: with Eq. 26 the paper's law keeps a steady error of ~0.1 Vd T0 / (1 - kv) (0.037 m at T0 = 0.1,
    # 0.019 m at T0 = 0.05). On the straight part (t in 20-30 s: W_d = 0, so Eq. 26 is a constant drift along
    # the path) the observer's integral action removes it, inside the same bounds.
    def line_error(changes):
        run, summary = execute(with_changes(load_spec(name), changes))
        t = run["t"]
        return float(np.mean(run["error"][(t > 20.0) & (t < 30.0)])), summary["violations"]

    paper, _ = line_error({})
    assert paper == pytest.approx(t0_error, rel=0.1)
    observed, violations = line_error({("controller", "observer"): 0.3})
    assert observed < 0.02 * paper
    assert violations == 0


def test_observer_removes_the_steady_error_of_eq26_on_the_circle():
    # On the circle (t in 40-80 s) Eq. 26 also slows the turn (W - 0.1 W_d): the heading drift estimate takes it
    # out of the law's a. The paper's law keeps ~0.036 m there (0.1 V_d T0 / (1 - kv) again). The
    # lateral part of the error is corrected through the heading, at the pace kw allows: a wider kw interval
    # (kw_min = 0.6) lets the observer remove most of it.
    def circle_error(changes):
        run, summary = execute(with_changes(load_spec("paper-4.2-disturbance"), changes))
        t = run["t"]
        return float(np.mean(run["error"][(t > 40.0) & (t < 80.0)])), summary["violations"]

    paper, _ = circle_error({})
    assert paper == pytest.approx(0.037, rel=0.1)
    observed, violations = circle_error({("controller", "observer"): 0.3, ("controller", "kw_min"): 0.6})
    assert observed < 0.2 * paper
    assert violations == 0
    unobserved, _ = circle_error({("controller", "kw_min"): 0.6})
    assert unobserved == pytest.approx(paper, rel=0.05)  # the wider interval alone does not do it


def test_heading_drift_is_subtracted_from_a():
    # angular_terms' definition: only a moves, by exactly the drift, in every look-ahead mode.
    from boundtrack.core.law import angular_terms

    args = (0.05, 0.1, -0.2, 0.3, 0.0, 0.0, 0.03, 0.0, 0.06, 0.001)  # s, pose, window
    for mode in ("predict", "previous", "same"):
        a0, b0, r0, t0 = angular_terms(*args, mode, 0.2)
        a1, b1, r1, t1 = angular_terms(*args, mode, 0.2, heading_drift=0.013)
        assert (b1, r1, t1) == (b0, r0, t0)
        assert a1 == pytest.approx(a0 - 0.013, abs=1e-15)


@settings(max_examples=25, deadline=None)
@given(gain=st.floats(0.0, 0.95), kv=st.floats(0.3, 0.97), factor=st.floats(-0.5, 0.5),
       law=st.sampled_from(["paper", "projected"]), direction=st.sampled_from(["forward", "reverse"]),
       x0=st.floats(-1.0, 1.0), th0=st.floats(-math.pi, math.pi))
def test_commands_stay_in_bounds_with_the_observer(gain, kv, factor, law, direction, x0, th0):
    spec = spec_from_dict({
        "name": "obs", "sample_time": 0.1, "start": [x0, 0.3, th0], "limits": {"v_max": 0.5, "w_max": 0.45},
        "reference": {"kind": "square", "side": 2.0, "speed": 0.3, "laps": 1},
        "allow_infeasible_reference": True,
        "controller": {"kind": "constrained", "kv_min": kv, "observer": gain, "speed_law": law,
                       "direction": direction},
        "plant": {"kind": "arc"}, "disturbance": {"kind": "eq26", "factor": factor}})
    run = execute(spec)[0]
    lo = 0.0 if direction == "forward" else -0.5
    assert np.all((run["v"] >= lo) & (run["v"] <= 0.5))
    assert np.all(np.abs(run["w"]) <= 0.45)


def test_bad_gain_is_refused_by_name():
    with pytest.raises(ValueError, match=r"controller\.observer"):
        with_changes(load_spec("paper-4.1-line-circle"), {("controller", "observer"): 1.0})
    with pytest.raises(ValueError, match="observer"):
        ConstrainedController(Limits(0.5, 0.45), 0.1, gains=GainBounds(), observer=-0.1)
