"""Tests of omr_freq.claims_real: the claim's contract, and its numbers against independent
recomputations (the runs redone through run_real, the indices integrated here)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omr_freq.sim.sampled import SampledResult
from omr_freq.studies.ren2020 import claims
from omr_freq.studies.ren2020.claims import VERDICTS, Claim
from omr_freq.studies.ren2020.claims_real import (
    REAL_ROBOT_CLAIM_IDS,
    REAL_ROBOT_CLAIMS,
    SEEDS,
    log_ratio_distance,
    tables_realistic_robot,
)
from omr_freq.studies.ren2020.claims_time import PAPER_TABLE2, PAPER_TABLE3
from omr_freq.studies.ren2020.sensitivity import run_real


@pytest.fixture(scope="module")
def claim() -> Claim:
    return tables_realistic_robot()


def test_id_is_the_contract_and_in_the_ledger() -> None:
    """The id of issue 9, registered once, at the end of the ledger, evaluable by id."""
    assert REAL_ROBOT_CLAIM_IDS == ("tables-realistic-robot",)
    assert len(REAL_ROBOT_CLAIMS) == 1
    assert claims.CLAIM_IDS.count("tables-realistic-robot") == 1
    assert claims.CLAIM_IDS[-1] == "tables-realistic-robot"


def test_claim_is_well_formed(claim: Claim) -> None:
    """Verdict, texts (summary, paper and our values for the front table), finite numbers; the
    explanation's first sentence gives the counts the verdict follows from."""
    assert claim.id == "tables-realistic-robot"
    assert claim.verdict in VERDICTS
    for f in ("statement", "source", "threshold", "explanation", "summary", "paper_value",
              "our_value"):  # fmt: skip
        assert getattr(claim, f), f"empty {f}"
    assert all(math.isfinite(v) for v in claim.measured.values())
    first = claim.explanation.split(". ")[0]
    n = int(claim.measured["ordered_n_of_8"])
    assert (f"{n}/8" in first) or (n == 8 and "all 8" in first), first


def test_paper_ratios_are_the_tables(claim: Claim) -> None:
    """The paper's ratios are TESO+LPD over SESO+NPD of Tables 2 and 3, read from claims_time."""
    m = claim.measured
    for traj, table in (("circle", PAPER_TABLE2), ("square", PAPER_TABLE3)):
        for i, k in enumerate(("iae_xy", "iae_theta", "mae_xy", "mae_theta")):
            want = table["teso_lpd"][i] / table["seso_npd"][i]
            assert m[f"paper_ratio_{traj}_{k}"] == pytest.approx(want, rel=1e-15)


def _iae_piecewise_linear(t: np.ndarray, e: np.ndarray) -> float:
    """Integral of |e| for e linear between samples, in closed form per interval: the trapezoid
    where e keeps its sign, (a^2 + b^2) dt / (2 (|a| + |b|)) where it changes sign."""
    a, b, dt = e[:-1], e[1:], np.diff(t)
    same = a * b >= 0
    den = np.where(same, 1.0, np.abs(a) + np.abs(b))
    pieces = np.where(same, 0.5 * dt * (np.abs(a) + np.abs(b)), 0.5 * dt * (a**2 + b**2) / den)
    return float(pieces.sum())


def _geomean(values: list[float]) -> float:
    return float(np.exp(np.mean(np.log(values))))


@pytest.fixture(scope="module")
def seso_circle_runs() -> list[SampledResult]:
    """SESO + NPD on the circle, through run_real (its realistic defaults), each seed."""
    return [run_real("circle", "seso", "npd", seed=s) for s in SEEDS]


def test_indices_pinned_to_independent_integration(
    claim: Claim, seso_circle_runs: list[SampledResult]
) -> None:
    """IAExy and MAEtheta of SESO + NPD on the circle, from the measured posture of runs redone
    through run_real, integrated here: IAE of the piecewise-linear error in closed form, MAE the
    largest sampled |q_m - qd|, geometric mean over the seeds, as the claim (to rounding; the true
    posture's IAExy differs by about 7 %, so the measure is pinned, not only the runs)."""
    iae, mae = [], []
    for r in seso_circle_runs:
        e_m = r.q_measured - r.qd
        iae.append(sum(_iae_piecewise_linear(r.t, e_m[:, j]) for j in (0, 1)))
        mae.append(float(np.abs(e_m[:, 2]).max()))
    assert claim.measured["circle_iae_xy_seso_npd"] == pytest.approx(_geomean(iae), rel=1e-12)
    assert claim.measured["circle_mae_theta_seso_npd"] == pytest.approx(_geomean(mae), rel=1e-12)


def test_estimated_variant_ratio_pinned(claim: Claim, seso_circle_runs) -> None:
    """The circle MAExy ratio of the estimated-state TESO + LPD, from runs redone here (same seeds,
    run_real with ``pd_on="estimated"``), equals the claim's to rounding."""
    ratios = []
    for s, prop in zip(SEEDS, seso_circle_runs, strict=True):
        base = run_real("circle", "teso", "lpd", seed=s, pd_on="estimated")
        assert base.pd_on == "estimated"
        e_b, e_p = base.q_measured - base.qd, prop.q_measured - prop.qd
        ratios.append(np.abs(e_b[:, :2]).max() / np.abs(e_p[:, :2]).max())
    got = claim.measured["ratio_circle_mae_xy_estimated"]
    assert got == pytest.approx(_geomean(ratios), rel=1e-12)


def test_log_ratio_distance_closed_form() -> None:
    """sqrt(mean ln^2(ours/paper)) on numbers whose logs are known: ratios 2 and 1/4 of the
    paper's give sqrt((ln^2 2 + ln^2 4) / 2) = ln 2 sqrt(5/2)."""
    got = log_ratio_distance(np.array([2.0, 0.5]), np.array([1.0, 2.0]))
    assert got == pytest.approx(math.log(2.0) * math.sqrt(2.5), rel=1e-15)
    assert log_ratio_distance(np.array([3.0, 4.0]), np.array([3.0, 4.0])) == 0.0
