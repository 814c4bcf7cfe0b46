"""The paper's claims of Sections 4.1-4.4: one test per row of the claims table that ``boundtrack reproduce``
reports (boundtrack.experiments.claims, docs/claims.md). Each row names its source and the reason of its tolerance.

The runs are those of ``reproduce`` (the shipped scenarios through the default solver path, no switch); a separate
test checks that the shipped scenarios encode Sections 4.1-4.4, with references built directly from
boundtrack.core.reference. The tolerances that come from the calibration are re-measured here, so a reason
written in the table cannot go stale.
"""

from __future__ import annotations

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
    # Table I's three numbers are the calibration (fitted gains and duration); every other row is independent evidence.
    assert (t.fitted_total, t.independent_total) == (3, len(cl.CLAIMS) - 3)
    assert {c.key for c in cl.CLAIMS if c.fitted} == {"table1-c1", "table1-c2", "table1-ratio"}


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
