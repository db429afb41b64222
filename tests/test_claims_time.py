"""Tests of omr_freq.claims_time: contract ids and keys, and verdicts that follow the numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omr_freq.claims import VERDICTS, Claim
from omr_freq.claims_time import (
    PAPER_TABLE2,
    PAPER_TABLE3,
    TIME_DOMAIN_CLAIM_IDS,
    TIME_DOMAIN_CLAIMS,
)
from omr_freq.metrics import estimation_indices
from omr_freq.scenarios import run_scenario

CONTRACT_IDS = (
    "fig6-no-posture-peaking",
    "fig7-seso-almost-no-peaking",
    "fig6-7-faster-convergence",
    "fig8-accuracy-50pct",
    "fig9-stochastic",
    "theorem1-bound",
    "theorem2-bound",
    "table2-circle",
    "table3-square",
    "npd-contribution",
    "fig11-teso-initial-peaking",
)


@pytest.fixture(scope="module")
def ledger() -> dict[str, Claim]:
    """Every time-domain claim, evaluated once for the module."""
    return {c.id: c for c in (f() for f in TIME_DOMAIN_CLAIMS)}


def test_ids_are_the_contract(ledger: dict[str, Claim]) -> None:
    """The eleven contracted ids, in order, each from its own callable."""
    assert TIME_DOMAIN_CLAIM_IDS == CONTRACT_IDS, f"ids: {TIME_DOMAIN_CLAIM_IDS}"
    assert tuple(ledger) == CONTRACT_IDS, f"callables return ids {tuple(ledger)}"


def test_claims_well_formed(ledger: dict[str, Claim]) -> None:
    """Verdict, text fields and finite numbers in every claim."""
    for c in ledger.values():
        assert isinstance(c, Claim), f"{c!r} is not a Claim"
        assert c.verdict in VERDICTS, f"{c.id}: verdict {c.verdict!r}"
        assert c.statement and c.source and c.threshold and c.explanation, f"{c.id}: empty text"
        assert c.measured and all(math.isfinite(v) for v in c.measured.values()), (
            f"{c.id}: measured numbers missing or not finite"
        )


def test_fig8_keys_and_verdict(ledger: dict[str, Claim]) -> None:
    """Contract keys; reduction_pct from the two maxima; verdict from the 50 % threshold."""
    m = ledger["fig8-accuracy-50pct"].measured
    assert {"max_error_teso", "max_error_seso", "reduction_pct"} <= set(m), f"keys {sorted(m)}"
    red = 100.0 * (1 - m["max_error_seso"] / m["max_error_teso"])
    assert m["reduction_pct"] == pytest.approx(red, rel=1e-12), "reduction_pct definition"
    direct = estimation_indices(run_scenario("sinusoid", "seso", "lpd"))
    assert m["max_error_seso"] == direct["max_abs_estimation_error"], "from the scenario run"
    expected = "holds" if red > 50 else "fails"
    assert ledger["fig8-accuracy-50pct"].verdict == expected, "verdict follows the number"
    # The simulated maxima equal the transfer-function amplitudes (zero initial errors).
    assert m["max_error_teso"] == pytest.approx(m["steady_amplitude_teso"], rel=1e-3)
    assert m["max_error_seso"] == pytest.approx(m["steady_amplitude_seso"], rel=1e-3)


def test_theorem_claims_carry_ratio_max(ledger: dict[str, Claim]) -> None:
    """ratio_max is the largest observed/bound; the verdict is its comparison with 1."""
    for cid in ("theorem1-bound", "theorem2-bound"):
        c = ledger[cid]
        r = c.measured["ratio_max"]
        per_case = [v for k, v in c.measured.items() if k.startswith("ratio_") and
                    not k.startswith(("ratio_window", "ratio_max"))]  # fmt: skip
        assert r == pytest.approx(max(per_case)), f"{cid}: ratio_max is the largest case ratio"
        assert (c.verdict == "holds") == (r <= 1 + 1e-4), f"{cid}: verdict vs ratio_max = {r}"
    t2 = ledger["theorem2-bound"].measured
    assert t2["counterexample_observed"] / t2["counterexample_rho"] == pytest.approx(
        t2["ratio_max"]
    ), "the counterexample is the worst ratio"
    assert t2["derived_ratio_max"] <= 1 + 1e-4, "the derived bound holds"


@pytest.mark.parametrize(("cid", "paper"), [("table2-circle", PAPER_TABLE2),
                                            ("table3-square", PAPER_TABLE3)])  # fmt: skip
def test_tables_show_paper_values(ledger: dict[str, Claim], cid: str, paper: dict) -> None:
    """Ours beside the paper's; the verdict counts the indices where SESO + NPD is lower."""
    m = ledger[cid].measured
    keys = ("iae_xy", "iae_theta", "mae_xy", "mae_theta")
    for i, k in enumerate(keys):
        assert m[f"paper_{k}_teso_lpd"] == paper["teso_lpd"][i], f"{cid}: paper TESO {k}"
        assert m[f"paper_{k}_seso_npd"] == paper["seso_npd"][i], f"{cid}: paper SESO {k}"
    better = sum(m[f"{k}_seso_npd"] < m[f"{k}_teso_lpd"] for k in keys)
    expected = "holds" if better == 4 else ("fails" if better == 0 else "partly")
    assert ledger[cid].verdict == expected, f"{cid}: {better}/4 better, verdict {expected}"


def test_npd_contribution_matrix(ledger: dict[str, Claim]) -> None:
    """The full observer x controller matrix (2 trajectories x 3 x 2 x 4 indices) is reported,
    and the geometric means are recomputable from it."""
    m = ledger["npd-contribution"].measured
    matrix = [k for k in m if k.startswith(("circle_", "square_")) and "fraction" not in k]
    assert len(matrix) == 48, f"{len(matrix)} matrix entries"
    ratios = [m[f"{t}_seso_lpd_{k}"] / m[f"{t}_seso_npd_{k}"] for t in ("circle", "square")
              for k in ("iae_xy", "iae_theta", "mae_xy", "mae_theta")]  # fmt: skip
    gm = float(np.exp(np.mean(np.log(ratios))))
    assert m["controller_gain_geomean"] == pytest.approx(gm, rel=1e-12), "controller geomean"


def test_peaking_claims_follow_numbers(ledger: dict[str, Claim]) -> None:
    """Fig. 6/7/11 verdicts from their stated thresholds."""
    m6 = ledger["fig6-no-posture-peaking"].measured
    ok6 = all(m6[f"posture_error_effect_{o}"] < 1e-6 for o in ("reso", "seso"))
    assert (ledger["fig6-no-posture-peaking"].verdict == "holds") == (
        ok6 and m6["peak_over_initial_teso"] > 1
    ), "fig6 verdict"
    m7 = ledger["fig7-seso-almost-no-peaking"].measured
    ok7 = m7["peak_over_initial_reso"] > 1.1 and m7["peak_over_initial_seso"] <= 1.05
    assert (ledger["fig7-seso-almost-no-peaking"].verdict == "holds") == ok7, "fig7 verdict"
    m11 = ledger["fig11-teso-initial-peaking"].measured
    ok11 = m11["peak_over_later_teso"] > 2 and m11["peak_over_later_seso"] <= 1.5
    assert (ledger["fig11-teso-initial-peaking"].verdict == "holds") == ok11, "fig11 verdict"


def test_stochastic_counts(ledger: dict[str, Claim]) -> None:
    """Fig. 9: per-seed counts are within [0, n] and decide the verdict."""
    c = ledger["fig9-stochastic"]
    n = c.measured["n_seeds"]
    counts = [c.measured[f"seeds_where_{k}_holds"] for k in ("trend", "oscillates", "tracking")]
    assert all(0 <= v <= n for v in counts), f"counts {counts} of {n}"
    expected = "holds" if all(v == n for v in counts) else (
        "fails" if all(v == 0 for v in counts) else "partly")  # fmt: skip
    assert c.verdict == expected, f"verdict {c.verdict} from counts {counts}"


def test_reevaluation_is_identical(ledger: dict[str, Claim]) -> None:
    """Evaluating again gives the same numbers (deterministic, seeded)."""
    again = {c.id: c for c in (f() for f in TIME_DOMAIN_CLAIMS)}
    for cid, c in ledger.items():
        assert again[cid].measured == c.measured, f"{cid} changed between evaluations"
