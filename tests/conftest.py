"""Shared fixtures and helpers of the core test suite.

The helpers here are written from the formulas of Eqs. 11, 20-25 (docs/design.md) directly (numpy, vectorised) and never
call the solver's internals, so the solver is checked against an independent implementation.
"""

from __future__ import annotations

import math
import os
import secrets

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from boundtrack.core.law import GainProblem
from boundtrack.core.reference import from_segments, square

# Hypothesis profiles. `ci` (HYPOTHESIS_PROFILE=ci, or whenever CI is set; .ci/run sets it): SCALE x the examples
# each test asks for, derandomized, so a submission's CI never passes or fails by luck; every failing example
# found by exploration is kept as an @example. `explore` (`make explore`): the same number of examples from a
# fresh random seed per run, printed in pytest's header (rerun with --hypothesis-seed=N), the failing example's
# @reproduce_failure blob printed. `dev` (default): Hypothesis's defaults, the example database replays failures.
# No deadline in any: a deadline is a timing check, and this machine is shared (speed targets live in benchmarks/).
settings.register_profile("ci", max_examples=300, derandomize=True, database=None, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("explore", max_examples=300, derandomize=False, print_blob=True, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", deadline=None)
PROFILE = os.environ.get("HYPOTHESIS_PROFILE") or ("ci" if os.environ.get("CI") else "dev")
settings.load_profile(PROFILE)
SCALE = 3 if PROFILE in ("ci", "explore") else 1


def examples(n: int) -> int:
    """``max_examples`` for a property test that asks for ``n`` in the dev profile (``SCALE`` x ``n`` in ci)."""
    return n * SCALE


@pytest.hookimpl(tryfirst=True)
def pytest_configure(config: pytest.Config) -> None:
    # Before Hypothesis's own plugin reads --hypothesis-seed: in explore, draw the run's seed here to print it.
    if PROFILE == "explore" and config.getoption("hypothesis_seed", None) is None:
        config.option.hypothesis_seed = str(secrets.randbelow(2**32))


def pytest_report_header(config: pytest.Config) -> str:
    seed = config.getoption("hypothesis_seed", None)
    if PROFILE == "ci":
        return "hypothesis profile 'ci': derandomized (make explore draws fresh seeds)"
    if seed is None:
        return f"hypothesis profile {PROFILE!r}: random seeds, failures replayed from .hypothesis/"
    return (f"hypothesis profile {PROFILE!r}, seed {seed}: rerun with "
            f"HYPOTHESIS_PROFILE={PROFILE} pytest --hypothesis-seed={seed}")

EPS = 2.220446049250313e-16

#: The paper's T0, Vmax, Wmax (Section 4.1) and line-circle (fitted durations, docs/design.md).
T0, V_MAX, W_MAX = 0.1, 0.5, 0.45
LINE_CIRCLE = [(0.3, 0.0, 30.0), (0.3, 0.25, 52.9)]


def wrap(a: np.ndarray) -> np.ndarray:
    return np.mod(np.asarray(a, dtype=float) + np.pi, 2.0 * np.pi) - np.pi


def law_terms(prob: GainProblem, kv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``a(kv), b(kv), T0 V(kv)`` of Eq. 11, vectorised over ``kv``, independent of boundtrack.core.law.

    ``T0 V`` is ``|Delta|`` (Eq. 11) or the projection ``Delta . (cos th, sin th)`` (Eq. 7, ``projected``); a
    sample driven backwards (``prob.backward``) turns the robot's back along Delta (heading target
    th_ez + pi) and the paper law's speed is ``-|Delta|`` (docs/speed-laws.md). A heading drift (the drift
    observer's, rad per sample) is the turn the robot makes beyond T0 W: W must make up for it, so ``a`` is
    smaller by it (docs/speed-laws.md, observer).
    """
    x, y, th = prob.pose
    (x0, y0), (x1, y1), (x2, y2) = prob.ref
    s = 1.0 - np.asarray(kv, dtype=float)
    dx = (x1 - x0) + s * (x0 - x)
    dy = (y1 - y0) + s * (y0 - y)
    length = np.sqrt(dx * dx + dy * dy)
    flip = np.pi if prob.backward else 0.0  # heading target = direction of Delta + flip
    tez = np.where(length >= 1e-12, np.arctan2(dy, dx), th + flip)
    if prob.speed_law == "projected":
        r = dx * np.cos(th) + dy * np.sin(th)
    else:
        r = -length if prob.backward else length
    mode = prob.heading_lookahead
    if mode == "predict":
        px, py = x + r * np.cos(th), y + r * np.sin(th)  # p_hat(n+1) = p + T0 V (cos th, sin th), V signed
        ux, uy = (x2 - x1) + s * (x1 - px), (y2 - y1) + s * (y1 - py)
        tez1 = np.where(np.sqrt(ux * ux + uy * uy) >= 1e-12, np.arctan2(uy, ux), tez)
        a, b = wrap(tez1 - tez), wrap(tez + flip - th)
    elif mode == "previous" and prob.th_ez_prev is not None:
        a, b = wrap(tez - prob.th_ez_prev), wrap(prob.th_ez_prev + flip - th) + 0.0 * s
    else:  # "same", or "previous" at its first sample (th_ez_prev := th_ez)
        a, b = 0.0 * s, wrap(tez + flip - th)
    return a - prob.heading_drift, b, r


def commands_bulk(prob: GainProblem, kv: np.ndarray, kw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """V (nv,), W (nv, nw) of Eq. 11 on the grid ``kv (nv,) x kw (nw,)``."""
    a, b, r = law_terms(prob, kv)
    t0 = prob.sample_time
    return r / t0, (a[:, None] + (1.0 - np.asarray(kw))[None, :] * b[:, None]) / t0


def grid_best(prob: GainProblem, nv: int = 2001, nw: int = 401) -> tuple[float, float, float] | None:
    """Best feasible ``(kv^2 + kw^2, kv, kw)`` on a dense grid over the gain box, or None if none is feasible."""
    kv = np.linspace(prob.kv_min, prob.kv_max, nv)
    kw = np.linspace(prob.kw_min, prob.kw_max, nw)
    v, w = commands_bulk(prob, kv, kw)
    v_lo = 0.0 if prob.direction == "forward" else -prob.v_max
    feas = (v[:, None] <= prob.v_max) & (v[:, None] >= v_lo) & (np.abs(w) <= prob.w_max)
    if not feas.any():
        return None
    obj = np.where(feas, kv[:, None] ** 2 + kw[None, :] ** 2, np.inf)
    i, j = np.unravel_index(int(np.argmin(obj)), obj.shape)
    return float(obj[i, j]), float(kv[i]), float(kw[j])


def random_problem(rng: np.random.Generator, mode: str = "predict", *, t0: float = T0) -> GainProblem:
    """A random sample near a feasible reference: speed 0.05-0.48 m/s, turn rate +-0.5 rad/s, position error
    up to ~0.6 m and heading error up to 1.2 rad. About 2/3 of these need the 1-D search in ``predict``."""
    speed = rng.uniform(0.05, 0.48)
    th_d = rng.uniform(-math.pi, math.pi)
    wd = rng.uniform(-0.5, 0.5)
    p0 = rng.normal(0.0, 1.0, 2)
    p1 = p0 + speed * t0 * np.array([math.cos(th_d), math.sin(th_d)])
    th2 = th_d + wd * t0
    p2 = p1 + speed * t0 * np.array([math.cos(th2), math.sin(th2)])
    err = rng.uniform(0.0, 0.6) * rng.normal(0.0, 1.0, 2)
    x, y = p0 - err
    th = th_d + rng.uniform(-1.2, 1.2)
    prev = None
    if mode == "previous":
        prev = th + rng.uniform(-0.3, 0.3)
    return GainProblem(pose=(float(x), float(y), float(th)), ref=(tuple(p0), tuple(p1), tuple(p2)),
                       sample_time=t0, v_max=V_MAX, w_max=W_MAX, heading_lookahead=mode, th_ez_prev=prev)


def v_tol(prob: GainProblem) -> float:
    """Tolerance on |V| <= v_max for the law's own output: 1e-9 relative, plus the rounding of
    ``Delta = d + s e`` (a few ulps of |d| + |e|, divided by T0), which dominates 1 km from the reference."""
    (x0, y0), (x1, y1), _ = prob.ref
    x, y, _ = prob.pose
    scale = math.hypot(x1 - x0, y1 - y0) + math.hypot(x0 - x, y0 - y)
    return 1e-9 * prob.v_max + 16 * EPS * scale / prob.sample_time


def w_tol(prob: GainProblem) -> float:
    """Tolerance on |W| <= w_max: 1e-9 relative plus a few ulps of the wrapped angles (<= pi) over T0."""
    return 1e-9 * prob.w_max + 64 * EPS * math.pi / prob.sample_time


@pytest.fixture(scope="session")
def ref_41():
    """Reference of Sections 4.1-4.4: line 30 s then circle 52.9 s at 0.3 m/s, from (0.2, 0.2) (docs/design.md)."""
    return from_segments((0.2, 0.2), LINE_CIRCLE, T0)


@pytest.fixture(scope="session")
def ref_44():
    """As ``ref_41`` but starting at (1.5, 2) (Section 4.4)."""
    return from_segments((1.5, 2.0), LINE_CIRCLE, T0)


@pytest.fixture(scope="session")
def ref_square():
    """Square of Section 4.1: side 4 m, 0.3 m/s, counter-clockwise, 2 laps from (1, 1) (docs/design.md)."""
    return square((1.0, 1.0), 4.0, 0.3, T0, laps=2)


def default_signals() -> None:
    """``preexec_fn`` for a child that is sent SIGINT or SIGTERM: the default dispositions a user's shell gives
    it. A test runner started as a background job has SIGINT ignored, and Python then never raises
    KeyboardInterrupt in its children."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
