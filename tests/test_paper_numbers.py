"""The paper's claims of Sections 4.1-4.4: one test per row of the claims table that ``boundtrack reproduce``
reports (boundtrack.experiments.claims, docs/claims.md). Each row names its source and the reason of its tolerance.

The runs are those of ``reproduce`` (the shipped scenarios through the default solver path, no switch); a separate
test checks that the shipped scenarios encode Sections 4.1-4.4 (and the choices the paper leaves open: the square's
side, the circle's duration; docs/design.md), with references built directly from boundtrack.core.reference.
The tolerances that come from the calibration are re-measured here, so a reason written in the table cannot go
stale.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from boundtrack.core.reference import from_segments
from boundtrack.experiments import claims as cl
from boundtrack.experiments.reproduce import paper_scenario
from boundtrack.experiments.run import execute
from boundtrack.sim.metrics import table1_cost
from boundtrack.spec import PAPER_SCENARIOS, with_changes
from conftest import LINE_CIRCLE, T0, V_MAX, W_MAX

DOCS = Path(__file__).resolve().parents[1] / "docs" / "claims.md"


@pytest.fixture(scope="module")
def paper_runs():
    return {(n, p): execute(paper_scenario(n, p))[0] for p in ("arc", "pioneer") for n in PAPER_SCENARIOS}


#: Claims that fail with our numbers (a finding, never a reason to loosen the table): key -> the measured value and
#: why. Each becomes xfail(strict=True), so the test fails again once the claim holds. Empty: every row holds.
KNOWN_FAILURES: dict[str, str] = {}


@pytest.mark.parametrize("claim", [
    pytest.param(c, id=c.key, marks=[pytest.mark.xfail(strict=True, reason=KNOWN_FAILURES[c.key])]
                 if c.key in KNOWN_FAILURES else []) for c in cl.CLAIMS])
def test_claim(claim: cl.Claim, paper_runs) -> None:
    out = claim.evaluate(paper_runs)
    assert claim.low <= out.value <= claim.high, (
        f"{claim.key} ({claim.source}): ours {out.ours}, accepted {claim.accepted}; tolerance: {claim.tolerance}")


def test_every_claim_is_measured_on_the_reproduce_runs(paper_runs) -> None:
    outs = cl.evaluate(paper_runs)
    assert [o.claim.key for o in outs] == [c.key for c in cl.CLAIMS]
    t = cl.tally(outs)
    # Every origin is counted apart, and only the paper's own claims count as independent.
    assert {o: n for o, (_, n) in t.counts.items()} == {
        o: sum(c.origin == o for c in cl.CLAIMS) for o in cl.ORIGINS}
    assert t.paper[1] == sum(c.independent for c in cl.CLAIMS) and t.total == len(cl.CLAIMS)
    assert str(t).startswith(f"{t.paper[1]} of {len(cl.CLAIMS)} claims take their expected value from the paper")
    # Table I's three numbers are the calibration (the fixed gains and the circle's duration are fitted to it).
    assert {c.key for c in cl.CLAIMS if c.fitted} == {"table1-c1", "table1-c2", "table1-ratio"}
    # The values the paper does not print, taken from the project's prototype, never pass for the paper's.
    proto = {"v-at-vmax", "kv-start", "error-arc", "error-pioneer"}
    assert all(c.origin == "prototype" and "prototype" in c.expected for c in cl.CLAIMS if c.key in proto)


def test_every_claim_says_where_its_expected_value_comes_from() -> None:
    for c in cl.CLAIMS:
        assert c.origin in cl.ORIGINS and c.source and c.expected, c.key
        if c.origin == "paper":  # the paper's words, quoted, and where they are
            assert '"' in c.expected and "Sec" in c.source, c.key


def _with_column(run, name: str, change):
    cols = {k: np.array(run[k]) for k in run.columns}
    change(cols[name])
    return dataclasses.replace(run, columns=cols)


@pytest.mark.parametrize("claim", [c for c in cl.CLAIMS if c.key.startswith("bounds-")], ids=lambda c: c.key)
def test_bounds_claims_measure_the_nlp_solution_not_the_clamp(claim: cl.Claim, paper_runs) -> None:
    # A gain the NLP could not have chosen: at the first sample of 4.4 the robot is 2.5 m away and kv sits near
    # 0.99 so that V = Vmax; kv = 0.92 asks |Delta| / T0 = 2.2 m/s. The sent command (the run's v, w) is left
    # inside the bounds, as the final clamp would leave it: the claim must fail on the law's value alone.
    plant = claim.needs[0][1]
    key = ("paper-4.4-nlp", plant)
    runs = dict(paper_runs)
    runs[key] = _with_column(paper_runs[key], "kv", lambda kv: kv.__setitem__(0, cl.KV_MIN))
    assert np.max(np.abs(runs[key]["v"])) <= cl.V_MAX
    out = claim.evaluate(runs)
    assert out.value == 1 and not out.holds, out.ours


def test_law_commands_agree_with_what_the_controller_logged(paper_runs) -> None:
    # The claims recompute Eq. 11 at the logged gains through GainProblem; the controller's kernel logged its own
    # v_cmd, w_cmd: the two agree to rounding (a few ulps of |Delta| / T0 and of the wrapped angles / T0).
    for name in cl.NLP_SCENARIOS:
        run = paper_runs[(name, "arc")]
        v, w = cl.law_commands(run)
        np.testing.assert_allclose(v, run["v_cmd"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(w, run["w_cmd"], rtol=0, atol=1e-12)


def test_eq26_steady_error_by_hand() -> None:
    # 0.1 Vd T0 / (1 - kv) with Vd = 0.3 m/s, kv = 0.92: 0.003 / 0.08 at T0 = 0.1 s, half of it at 0.05 s.
    assert cl.eq26_steady_error(0.1) == pytest.approx(0.0375, rel=1e-12)
    assert cl.eq26_steady_error(0.05) == pytest.approx(0.01875, rel=1e-12)


@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_shipped_scenarios_encode_the_paper_scenarios(name: str, ref_41, ref_44, ref_square) -> None:
    # Source: the scenarios of docs/design.md, written again here from boundtrack.core.reference (conftest), not
    # from the TOML.
    scn = paper_scenario(name, "arc")
    expected = {"paper-4.1-square": ref_square, "paper-4.4-nlp": ref_44, "paper-4.4-fixed": ref_44}.get(name, ref_41)
    t0 = 0.05 if name == "paper-4.3-disturbance-T0-0.05" else T0
    ref = scn.build_reference()
    assert scn.sample_time == t0 and scn.start == (0.0, 0.0, 0.0)
    assert (scn.limits.v_max, scn.limits.w_max) == (V_MAX, W_MAX)
    if t0 != T0:  # Eq. 12 at the scenario's own sample time
        expected = from_segments((0.2, 0.2), LINE_CIRCLE, t0)
    np.testing.assert_allclose(ref.xy, expected.xy, rtol=0, atol=1e-12)
    assert scn.controller.kind == ("fixed" if name == "paper-4.4-fixed" else "constrained")
    assert scn.disturbance.kind == ("eq26" if "disturbance" in name else "none")


def test_c1_tolerance_is_the_resolution_of_the_fitted_gains() -> None:
    # table1-c1's reason: the fixed gains are fitted to 2 decimals, so C1 is pinned only to what half a step
    # (0.005) of the gain moves it by; re-measured here on either side of 0.94.
    base = paper_scenario("paper-4.4-fixed", "arc")
    c = {k: execute(with_changes(base, {("controller", "kv"): k, ("controller", "kw"): k}))[1]["cost"]
         for k in (0.935, 0.94, 0.945)}
    step = max(abs(c[0.935] - c[0.94]), abs(c[0.945] - c[0.94]))
    assert step == pytest.approx(cl.C1_PER_HALF_GAIN_STEP, abs=0.005)


def test_c2_tolerance_is_half_a_sample_of_the_fitted_duration() -> None:
    # table1-c2's reason: one more sample of the circle adds its cost, 0.5 (Vd^2 + Wd^2) = 0.07625 (hand
    # derivation); the robot is converged there, so the measured increment matches to the tracking error's share.
    base = paper_scenario("paper-4.4-nlp", "arc")
    longer = with_changes(base, {("reference", "segments"): [base.reference.segments[0], (0.3, 0.25, 53.0)]})
    r0, r1 = execute(base)[0], execute(longer)[0]
    extra = table1_cost(r1["v"], r1["w"]) - table1_cost(r0["v"], r0["w"])
    assert len(r1) == len(r0) + 1
    assert extra == pytest.approx(cl.SAMPLE_COST, rel=0.02)


def test_docs_hold_the_table_verbatim() -> None:
    assert cl.table_markdown() in DOCS.read_text(encoding="utf-8")
