"""The compiled kernel of the exact solver (numba, optional) gives the pure-Python solver's answers.

Compared on random instances of all three heading modes (w_bound, infeasible_w and infeasible_v ones
included), on the extreme instances of test_solvers' strategy (robot on the reference, 1 km away, tiny T0,
degenerate gain boxes), and in closed loop. Skipped without numba, or with ``BOUNDTRACK_NO_JIT=1``.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from collections import Counter

import numpy as np
import pytest
from hypothesis import given, settings

from boundtrack.core.law import LOOKAHEADS, GainProblem
from boundtrack.solvers import exact
from boundtrack.solvers.api import GainSolution
from conftest import examples, random_problem
from test_solvers import check_solution, problems

pytest.importorskip("numba")

if os.environ.get("BOUNDTRACK_NO_JIT", "").strip() not in ("", "0"):
    pytest.skip("BOUNDTRACK_NO_JIT is set: the kernel is disabled", allow_module_level=True)


@pytest.fixture(autouse=True)
def _kernel_restored():
    yield
    exact.use_kernel(True)


def _args(p: GainProblem, keep_curvature: bool = False) -> tuple:
    return (*p.flat, p.sample_time, p.v_max, p.w_max, p.kv_min, p.kw_min, p.kv_max, p.kw_max,
            p.heading_lookahead, p.th_ez_prev, keep_curvature)


def both(p: GainProblem, keep_curvature: bool = False) -> tuple[GainSolution, GainSolution]:
    """(kernel, python) solutions of ``p``."""
    args = _args(p, keep_curvature)
    assert exact.use_kernel(True) == "numba"
    k = exact.solve(*args)
    py = exact.solve_python(*args)
    return GainSolution(*k, method="exact"), GainSolution(*py, method="exact")


def assert_agree(p: GainProblem, k: GainSolution, py: GainSolution, *, gains_tol: float | None = None) -> None:
    assert k.status == py.status, (k, py, p)
    assert abs(k.objective - py.objective) <= 1e-9, (k, py, p)
    if gains_tol is not None:
        assert abs(k.kv - py.kv) <= gains_tol and abs(k.kw - py.kw) <= gains_tol, (k, py, p)
    # The kernel's sent command: inside the bounds, whatever the status.
    assert 0.0 <= k.v <= p.v_max and -p.w_max <= k.w <= p.w_max, (k, p)


def test_kernel_is_active_when_numba_is_installed():
    assert exact.KERNEL == "numba"
    assert exact.kernel_info()["kernel"] == "numba"
    assert exact.use_kernel(False) == "python" and exact.KERNEL == "python"
    assert exact.use_kernel(True) == "numba" and exact.KERNEL == "numba"


@pytest.mark.parametrize("mode", LOOKAHEADS)
def test_kernel_agrees_with_python_on_random_instances(mode):
    """600 random instances per mode at four sample times (w_bound-heavy; T0 = 1e-4 gives infeasible_w)."""
    rng = np.random.default_rng(31 + LOOKAHEADS.index(mode))
    statuses: Counter[str] = Counter()
    bit_identical = 0
    for i in range(600):
        p = random_problem(rng, mode, t0=(0.1, 0.01, 1e-4, 1.0)[i % 4])
        keep = bool(i % 2)
        k, py = both(p, keep_curvature=keep)
        statuses[py.status] += 1
        # Same algorithm, same order of operations: the gains agree to the solver's own tolerances (the
        # smooth-minimum polish stops at 1e-10 in s, where the objective is flat), most of them to the bit.
        assert_agree(p, k, py, gains_tol=1e-7)
        bit_identical += (k.kv, k.kw, k.v, k.w, k.status) == (py.kv, py.kw, py.v, py.w, py.status)
        if not keep:  # check_solution expects V saturated alone
            check_solution(p, k)
    assert statuses["w_bound"] >= 100, statuses
    assert bit_identical >= 500, bit_identical


def test_kernel_agrees_on_infeasible_v_and_extreme_instances():
    """Too-fast references, the robot exactly on the reference, 1 km away, tiny and large T0."""
    rng = np.random.default_rng(5)
    statuses: Counter[str] = Counter()
    for i in range(300):
        mode = LOOKAHEADS[i % 3]
        t0 = (1e-4, 0.1, 1.0)[(i // 3) % 3]
        th_d = rng.uniform(-math.pi, math.pi)
        speed = rng.uniform(0.3, 0.8)  # v_max is 0.5: a third of the references are too fast
        p0 = rng.normal(0.0, 1e3 if i % 5 == 0 else 1.0, 2)
        p1 = p0 + speed * t0 * np.array([math.cos(th_d), math.sin(th_d)])
        p2 = p1 + speed * t0 * np.array([math.cos(th_d + 0.3), math.sin(th_d + 0.3)])
        offset = (0.0, 1e-13, 0.3, 1e3)[i % 4]
        ea = rng.uniform(-math.pi, math.pi)
        x, y = p0[0] - offset * math.cos(ea), p0[1] - offset * math.sin(ea)
        prev = None if i % 7 == 0 else th_d + rng.uniform(-0.5, 0.5)
        p = GainProblem(pose=(float(x), float(y), th_d + rng.uniform(-3.0, 3.0)), ref=(tuple(p0), tuple(p1), tuple(p2)),
                        sample_time=t0, v_max=0.5, w_max=0.45, heading_lookahead=mode, th_ez_prev=prev)
        keep = bool(i % 2)
        k, py = both(p, keep_curvature=keep)
        statuses[py.status] += 1
        assert_agree(p, k, py)
        if not keep:
            check_solution(p, k)
    assert statuses["infeasible_v"] >= 30 and statuses["infeasible_w"] >= 20 and statuses["w_bound"] >= 20, statuses


@settings(max_examples=examples(300))
@given(problems())
def test_kernel_agrees_on_hypothesis_instances(p):
    k, py = both(p)
    assert_agree(p, k, py)
    check_solution(p, k)


def test_uncompiled_kernel_source_agrees_with_python():
    """The kernel's source run as plain Python (how it is debugged) gives the compiled kernel's answers."""
    from boundtrack.solvers import _kernel

    rng = np.random.default_rng(3)
    for i in range(60):
        p = random_problem(rng, LOOKAHEADS[i % 3])
        args = _args(p)
        first = p.heading_lookahead == "previous" and p.th_ez_prev is None  # n = 0 of "previous": the P law
        mode = _kernel.SAME if first else _kernel.MODES[p.heading_lookahead]
        tp = 0.0 if p.th_ez_prev is None else p.th_ez_prev
        plain = _kernel.solve(*args[:16], mode, tp, False)
        k = exact.solve(*args)
        assert plain[:6] == pytest.approx(k[:6], rel=0, abs=1e-12) and exact.STATUSES[plain[6]] == k[6], (plain, k)


def test_kernel_agrees_in_closed_loop():
    """Scenario 4.4 and the square (90-degree corners: infeasible_w samples), both look-aheads."""
    from boundtrack.control import ConstrainedController
    from boundtrack.core.params import Limits
    from boundtrack.core.reference import from_segments, square
    from boundtrack.sim import make_plant, simulate

    cases = [(from_segments((1.5, 2.0), [(0.3, 0.0, 30.0), (0.3, 0.25, 52.9)], 0.1), "predict"),
             (square((1.0, 1.0), 4.0, 0.3, 0.1, laps=1), "predict"),
             (square((1.0, 1.0), 4.0, 0.3, 0.1, laps=1), "previous")]
    for ref, mode in cases:
        runs = []
        for kern in (True, False):
            exact.use_kernel(kern)
            ctrl = ConstrainedController(Limits(0.5, 0.45), 0.1, heading_lookahead=mode)
            runs.append(simulate(ctrl, make_plant("arc", 0.1), ref, (0.0, 0.0, 0.0)))
        a, b = runs
        assert list(a["status"]) == list(b["status"])
        for col in ("x", "y", "theta", "v", "w", "kv", "kw"):
            np.testing.assert_allclose(a[col], b[col], rtol=0, atol=1e-9, err_msg=f"{mode} {col}")


def test_no_jit_env_var_keeps_numba_out():
    """``BOUNDTRACK_NO_JIT=1``: nothing compiled, numba not even imported, the pure-Python solver runs."""
    code = ("import sys; from boundtrack.solvers import exact, solve_gains; "
            "from boundtrack.core.law import GainProblem; "
            "p = GainProblem(pose=(0.0, 0.0, 0.0), ref=((0.0, 0.0), (0.03, 0.0), (0.06, 0.0)), sample_time=0.1, "
            "v_max=0.5, w_max=0.45); solve_gains(p); print(exact.KERNEL, 'numba' in sys.modules)")
    env = {**os.environ, "BOUNDTRACK_NO_JIT": "1"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["python", "False"], out
