"""The exact solver's one source, compiled by numba and interpreted through ``.py_func``: same answers.

The interpreted path (``exact._solve_one``, the compiled dispatcher's ``.py_func``) is what runs when numba cannot
compile; here it is compared with the compiled kernel on random instances of every status and heading mode, on
the extreme instances of test_solvers' strategy, and in closed loop. The fallback itself (a compile failure) is
provoked by making numba's ``njit`` raise.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import warnings
from collections import Counter

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from boundtrack.core.law import LOOKAHEADS, SPEED_LAWS, GainProblem, angular_terms
from boundtrack.solvers import exact
from boundtrack.solvers.result import GainSolution
from judge import OPTION_STATUSES, STATUSES, random_instance
from test_solvers import check_solution, problems


def _args(p: GainProblem, keep_curvature: bool = False) -> tuple:
    return (*p.flat, math.nan if p.th_ez_prev is None else p.th_ez_prev, p.backward, p.v_prev, p.w_prev,
            p.heading_drift, exact.settings_of(p, keep_curvature=keep_curvature))


def interpreted(p: GainProblem, keep_curvature: bool = False) -> GainSolution:
    """``p`` solved by the kernel's source run by the interpreter (the dispatcher's ``.py_func``)."""
    r = exact._kernel().py_func(*_args(p, keep_curvature))
    return GainSolution(*r[:6], exact.STATUSES[r[6]], r[7], "exact")


def assert_same(p: GainProblem, k: GainSolution, py: GainSolution) -> None:
    """Compiled and interpreted runs of one source: the same status and objective (within 1e-12).

    The gains agree to 1e-7, most of them to the bit: numba's libm (atan2, hypot) and LLVM's fused multiply-adds
    can differ from CPython's by an ulp, and where the optimum is a smooth minimum the objective is flat, so
    the polish may stop ~1e-9 apart in kv with the same objective.
    """
    assert k.status == py.status, (k, py, p)
    assert abs(k.objective - py.objective) <= 1e-12, (k, py, p)
    assert abs(k.kv - py.kv) <= 1e-7 and abs(k.kw - py.kw) <= 1e-7, (k, py, p)
    v_lo, v_hi = p.v_range
    assert v_lo <= k.v <= v_hi and -p.w_max <= k.w <= p.w_max, (k, p)
    assert type(py.kv) is float and type(py.v) is float  # the interpreted path returns plain floats too


def test_kernel_is_compiled_in_the_default_install():
    assert exact.compiled()
    assert exact._kernel().py_func is exact._solve_one


def test_compiled_and_interpreted_agree_on_random_instances():
    """3000 instances of every status and mode (tests/judge.py's generator), half with keep_curvature."""
    rng = np.random.default_rng(31)
    statuses: Counter[str] = Counter()
    identical = 0
    for i in range(3000):
        p = random_instance(rng)
        keep = bool(i % 2)
        k, py = exact.solve(p, keep_curvature=keep), interpreted(p, keep)
        statuses[k.status] += 1
        assert_same(p, k, py)
        identical += (k.kv, k.kw, k.v, k.w) == (py.kv, py.kw, py.v, py.w)
        if not keep:  # check_solution expects V saturated alone
            check_solution(p, k)
    assert min(statuses[s] for s in STATUSES) >= 200, statuses
    assert identical >= 2900, identical


def test_compiled_and_interpreted_agree_with_the_speed_law_and_direction_options():
    """1500 instances with the speed law, direction and driving direction drawn too: every status, stop included."""
    rng = np.random.default_rng(32)
    statuses: Counter[str] = Counter()
    for i in range(1500):
        p = random_instance(rng, options=True)
        keep = bool(i % 2)
        k, py = exact.solve(p, keep_curvature=keep), interpreted(p, keep)
        statuses[k.status] += 1
        assert_same(p, k, py)
        if not keep:
            check_solution(p, k)
    assert set(statuses) == set(OPTION_STATUSES), statuses
    assert min(statuses.values()) >= 40, statuses


@settings(max_examples=60)  # each example runs the interpreted solver (slow on extreme instances)
@given(problems())
def test_compiled_and_interpreted_agree_on_extreme_instances(p):
    """Robot on the reference, 1 km away, T0 = 1e-4, degenerate gain boxes (test_solvers' strategy)."""
    k, py = exact.solve(p), interpreted(p)
    assert_same(p, k, py)
    check_solution(p, k)


@settings(max_examples=600)
@given(st.floats(-1.0, 2.0), st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-20.0, 20.0),
       st.lists(st.floats(-1e3, 1e3), min_size=6, max_size=6), st.sampled_from(LOOKAHEADS), st.floats(-20.0, 20.0),
       st.sampled_from(SPEED_LAWS), st.booleans(), st.one_of(st.just(0.0), st.floats(-0.1, 0.1)))
def test_kernel_law_is_the_core_law_bit_for_bit(s, x, y, th, ref, mode, th_prev, law, backward, drift):
    """The kernel compiles its own copy of Eq. 10-11's terms (see core/law.py): it must be the same function,
    for both speed laws, both driving directions and any heading drift."""
    P = (x, y, th, *ref, th_prev, 0.045, 0.0, 0.06, math.cos(th), math.sin(th), float(exact.LAWS[law]),
         1.0 if backward else 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, drift)
    assert exact._terms(s, P, exact.MODES[mode]) == angular_terms(s, x, y, th, *ref, mode, th_prev, law, backward,
                                                                  drift)


def test_compiled_and_interpreted_agree_in_closed_loop(monkeypatch):
    """Scenario 4.4 and the square (90-degree corners: infeasible_w samples), both causal look-aheads."""
    from boundtrack.control import ConstrainedController
    from boundtrack.core.params import Limits
    from boundtrack.core.reference import from_segments, square
    from boundtrack.sim import make_plant, simulate

    cases = [(from_segments((1.5, 2.0), [(0.3, 0.0, 30.0), (0.3, 0.25, 52.9)], 0.1), "predict"),
             (square((1.0, 1.0), 4.0, 0.3, 0.1, laps=1), "predict"),
             (square((1.0, 1.0), 4.0, 0.3, 0.1, laps=1), "previous")]
    for ref, mode in cases:
        runs = []
        for kernel in (exact._kernel(), exact._solve_one):
            monkeypatch.setattr(exact, "_kernel", lambda k=kernel: k)
            ctrl = ConstrainedController(Limits(0.5, 0.45), 0.1, heading_lookahead=mode)
            runs.append(simulate(ctrl, make_plant("arc", 0.1), ref, (0.0, 0.0, 0.0)))
        monkeypatch.undo()
        a, b = runs
        assert list(a["status"]) == list(b["status"])
        for col in ("x", "y", "theta", "v", "w", "kv", "kw"):
            np.testing.assert_allclose(a[col], b[col], rtol=0, atol=1e-9, err_msg=f"{mode} {col}")


def test_failed_compile_falls_back_to_py_func_and_warns_once(monkeypatch):
    """numba failing to compile: the interpreted source runs, with one RuntimeWarning, and compiled() is False."""
    import numba

    def broken(*args, **kwargs):
        raise numba.core.errors.TypingError("simulated compile failure")

    p = GainProblem(pose=(-0.3, 0.2, 1.2), ref=((0.0, 0.0), (0.03, 0.0), (0.06, 0.0)), sample_time=0.1, v_max=0.5,
                    w_max=0.45)
    expected = exact.solve(p)
    monkeypatch.setattr(numba, "njit", broken)
    exact._kernel.cache_clear()
    try:
        with pytest.warns(RuntimeWarning, match="could not compile") as record:
            first = exact.solve(p)
        assert len(record) == 1
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # told once: no second warning
            second = exact.solve(p)
            assert not exact.compiled()
        assert first == second
        assert (first.status, first.kv, first.kw) == (expected.status, expected.kv, expected.kw)
    finally:
        monkeypatch.undo()
        exact._kernel.cache_clear()
    assert exact.compiled()


def test_disabled_jit_is_reported_as_interpreted():
    """``NUMBA_DISABLE_JIT=1`` (numba's own switch, for debugging): the solver says it runs interpreted."""
    code = ("import warnings; from boundtrack.solvers import exact, solve_gains; "
            "from boundtrack.core.law import GainProblem\n"
            "with warnings.catch_warnings(record=True) as w:\n"
            "    warnings.simplefilter('always')\n"
            "    s = solve_gains(GainProblem(pose=(0.0, 0.0, 1.0), ref=((0.0, 0.0), (0.03, 0.0), (0.06, 0.0)), "
            "sample_time=0.1, v_max=0.5, w_max=0.45))\n"
            "print(exact.compiled(), s.status, sum(issubclass(x.category, RuntimeWarning) for x in w))")
    out = subprocess.run([sys.executable, "-c", code], env={**os.environ, "NUMBA_DISABLE_JIT": "1"},
                         capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "w_bound", "1"], out


def test_compiled_and_interpreted_agree_with_the_robot_limits():
    """1000 instances with the options and the acceleration / wheel-speed limits (every status, the new ones
    included), half with keep_curvature: the same source compiled and interpreted gives the same answers."""
    rng = np.random.default_rng(33)
    statuses: Counter[str] = Counter()
    for i in range(1000):
        p = random_instance(rng, options=bool(i % 2), limits=True)
        keep = bool(i % 3 == 0)
        k, py = exact.solve(p, keep_curvature=keep), interpreted(p, keep)
        statuses[k.status] += 1
        assert_same(p, k, py)
        assert abs(k.v - py.v) <= 1e-9 and abs(k.w - py.w) <= 1e-9, (k, py, p)
    assert set(statuses) == set(exact.STATUSES), statuses
