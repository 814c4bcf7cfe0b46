"""Corner preview: the reference averaged where it turns faster than w_max, untouched elsewhere."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from boundtrack.control import ConstrainedController
from boundtrack.control.preview import PreviewController
from boundtrack.core.law import GainProblem
from boundtrack.core.params import Limits
from boundtrack.core.preview import corner_preview, turn_windows
from boundtrack.core.reference import from_segments, square
from boundtrack.experiments.run import execute
from boundtrack.spec import load_spec, with_changes
from conftest import v_tol, w_tol

T0 = 0.1
W_MAX = 0.45


def test_a_reference_within_the_turn_rate_is_left_exactly_as_it_is():
    ref = from_segments((0.2, 0.2), [(0.3, 0.0, 30.0), (0.3, 0.25, 52.9)], T0)  # Sec. 4.1: W = 0.25 < 0.45
    assert corner_preview(ref, W_MAX) is ref
    assert not turn_windows(ref.theta, W_MAX, T0).any()


def test_square_corners_are_cut_within_the_turn_rate_and_time_is_kept():
    ref = square((1.0, 1.0), 4.0, 0.3, T0, laps=2.0)
    prev = corner_preview(ref, W_MAX, margin=0.5)
    assert len(prev) == len(ref) and np.array_equal(prev.t, ref.t)
    # The heading's rate, measured here from the previewed positions: within w_max at every sample (the
    # square's own corners ask 15.7 rad/s), and the corner cut stays inside the square.
    th = np.unwrap(np.arctan2(np.diff(prev.xy[:, 1]), np.diff(prev.xy[:, 0])))
    assert np.max(np.abs(np.diff(th))) / T0 <= W_MAX
    assert np.max(np.abs(np.diff(np.unwrap(ref.theta)))) / T0 > 15.0
    lo, hi = ref.xy.min(axis=0), ref.xy.max(axis=0)
    assert np.all(prev.xy >= lo - 1e-9) and np.all(prev.xy <= hi + 1e-9)
    # With the shorter windows of margin 1, the middle of each side (far from the corners) is untouched.
    wide = corner_preview(ref, W_MAX, margin=1.0)
    mid = np.argmin(np.abs(ref.t - 4.0 / 0.3 / 2))
    assert np.array_equal(wide.xy[mid], ref.xy[mid]) and not np.array_equal(wide.xy, ref.xy)


def test_turn_windows_by_hand():
    # One 90 degree step at sample 10, robot at 0.5 * 0.45 rad/s: the turn needs pi/2 / (0.225 * 0.1) ~ 69.8
    # samples, so the half-window h with 2 h >= 69.8 is 35.
    th = np.where(np.arange(100) > 10, np.pi / 2, 0.0)
    h = turn_windows(th, W_MAX, T0, margin=0.5)
    assert h[10] == 35 and h[11] == 35 and h[0] == 0 and h[50] == 0


@given(x=st.floats(-3, 3), y=st.floats(-3, 3), th=st.floats(-np.pi, np.pi), n=st.integers(0, 500),
       margin=st.floats(0.2, 2.0))
def test_previewed_commands_stay_inside_the_bounds(x, y, th, n, margin):
    lim = Limits(0.5, W_MAX)
    ctl = PreviewController(ConstrainedController(lim, T0), W_MAX, margin=margin)
    ref = square((1.0, 1.0), 4.0, 0.3, T0, laps=1.0)
    cmd = ctl.step((x, y, th), ref, n)
    assert abs(cmd.v) <= lim.v_max * (1 + 1e-12) and abs(cmd.w) <= lim.w_max * (1 + 1e-12)
    # The sent command is saturated at the end of every solve, so the lines above hold for any gains. The NLP's
    # own solution is Eq. 11 at the chosen gains, before that clamp, recomputed here on the previewed reference
    # the controller tracked: inside the bounds (up to the feasibility tolerance) whenever gains exist.
    prob = GainProblem((x, y, th), ctl.previewed(ref).window(n), T0, lim.v_max, lim.w_max)
    v_law, w_law = prob.commands(cmd.kv, cmd.kw)
    assert v_law == pytest.approx(cmd.v_cmd, rel=0, abs=v_tol(prob))
    assert w_law == pytest.approx(cmd.w_cmd, rel=0, abs=w_tol(prob))
    if cmd.status in ("interior", "v_bound", "w_bound"):
        assert -v_tol(prob) <= v_law <= lim.v_max + v_tol(prob)
        assert abs(w_law) <= lim.w_max + w_tol(prob)
    else:  # no gains satisfy the W bound (a corner): the law's W is beyond it, the sent W saturated
        assert cmd.status == "infeasible_w" and abs(w_law) >= lim.w_max * (1 - 1e-9) and abs(cmd.w) == lim.w_max


def test_preview_shrinks_the_loops_at_the_square_s_corners():
    base = load_spec("paper-4.1-square")
    errs = {}
    for pv in (None, 1.0):
        run, summary = execute(with_changes(base, {("controller", "preview"): pv}))
        assert summary["violations"] == 0
        e = run["error"]
        errs[pv] = float(e[len(e) // 2:].max())  # after the first of the two laps
    # Measured 0.856 m (the paper's law) and 0.250 m (previewed) on this machine; the point is the factor.
    assert errs[None] > 0.8 and errs[1.0] < 0.4 * errs[None]


def test_margin_is_checked():
    ref = square((0.0, 0.0), 4.0, 0.3, T0)
    with pytest.raises(ValueError, match="margin: must lie in"):
        corner_preview(ref, W_MAX, margin=0.0)
    with pytest.raises(ValueError, match=r"margin: must lie in \(0, 2\]"):
        corner_preview(ref, W_MAX, margin=2.5)
