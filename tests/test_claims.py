"""The frequency-domain claims ledger: ids, structure, and numbers recomputed independently."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omr_freq.errors import ParameterError
from omr_freq.params import RobotParams
from omr_freq.studies.ren2020 import claims
from omr_freq.symbolic.lti import disturbance_tf

FREQ_IDS = (
    "fig5-lowest-hf-attenuation",
    "fig5-phase-lag-reduction",
    "bandwidth-ordering",
    "eq15-seso-poles",
    "remark1-lower-gains",
)


@pytest.fixture(scope="module")
def ledger() -> dict[str, claims.Claim]:
    return {c.id: c for c in claims.evaluate_claims(5.0)}


def test_issue_ids_present(ledger):
    missing = set(FREQ_IDS) - set(ledger)
    assert not missing, f"ledger lacks the contracted claim ids {missing}"


def test_every_claim_well_formed(ledger):
    for c in ledger.values():
        assert c.verdict in claims.VERDICTS, f"{c.id}: verdict {c.verdict!r}"
        assert c.measured, f"{c.id}: no computed numbers"
        assert c.statement and c.source and c.threshold, f"{c.id}: empty text field"
        d = c.to_dict()
        assert set(d) == {
            "id",
            "source",
            "statement",
            "measured",
            "threshold",
            "verdict",
            "explanation",
            "summary",
            "paper_value",
            "our_value",
        }, f"{c.id}: JSON keys {sorted(d)}"


def test_bandwidth_claim_numbers_match_analytic(ledger):
    """The user's named claim: keys in rad/s equal wo sqrt(2^(1/k) - 1), k = 3, 2, 1."""
    m = ledger["bandwidth-ordering"].measured
    for name, k in (("teso", 3), ("reso", 2), ("seso", 1)):
        expected = 5.0 * math.sqrt(2 ** (1 / k) - 1)
        assert m[f"bandwidth_{name}"] == pytest.approx(expected, rel=1e-9), (
            f"bandwidth_{name} = {m[f'bandwidth_{name}']} rad/s, analytic {expected}"
        )
    assert m["bandwidth_teso"] < m["bandwidth_reso"] < m["bandwidth_seso"]
    assert ledger["bandwidth-ordering"].verdict == "holds"


def test_phase_lag_claim_matches_pole_angles(ledger):
    """The user's named claim: reduction_pct from the phase law -k atan(w/wo) at the grid's top."""
    c = ledger["fig5-phase-lag-reduction"]
    w = c.measured["omega_rad_s"]
    lag_teso, lag_seso = 3 * math.atan(w / 5.0), math.atan(w / 5.0)
    expected = 100 * (1 - lag_seso / lag_teso)
    assert c.measured["reduction_pct"] == pytest.approx(expected, abs=1e-9), (
        f"reduction_pct {c.measured['reduction_pct']} vs pole-angle value {expected}"
    )
    assert c.measured["reduction_pct"] > 60.0 and c.verdict == "holds"


def test_attenuation_claim_matches_python_control(ledger):
    m = ledger["fig5-lowest-hf-attenuation"].measured
    for name in ("teso", "reso", "seso"):
        g = disturbance_tf(name, 5.0)
        att = -20 * np.log10(abs(complex(np.asarray(g(1j * 50.0)).reshape(()))))
        # The ledger interpolates on a 200-points-per-decade grid: about 1e-3 dB of slack.
        assert m[f"attenuation_db_{name}"] == pytest.approx(att, abs=5e-3), (
            f"{name}: ledger {m[f'attenuation_db_{name}']} dB vs python-control {att} dB"
        )


def test_seso_poles_claim(ledger):
    c = ledger["eq15-seso-poles"]
    assert c.measured["symbolic_match"] == 1.0
    assert c.measured["pole_1_re"] == pytest.approx(-5.0, abs=1e-6)
    assert c.verdict == "holds"


@pytest.mark.parametrize("wo", [0.3, 20.0, 400.0])
def test_claims_recomputed_for_other_wo(wo):
    by_id = {c.id: c for c in claims.evaluate_claims(wo, time_domain=False)}
    assert by_id["bandwidth-ordering"].measured["bandwidth_seso"] == pytest.approx(wo, rel=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"claim_id": "no-such-claim"}, ParameterError, "unknown claim id"),
        ({"claim_id": "eq15-seso-poles", "wo": -1.0}, ParameterError, "`wo`"),
        ({"claim_id": "eq15-seso-poles", "wo": float("nan")}, ParameterError, "`wo`"),
    ],
)
def test_bad_input(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        claims.evaluate_claim(**kwargs)


def test_claim_validates():
    with pytest.raises(ParameterError, match="verdict"):
        claims.Claim(id="x", source="s", statement="t", verdict="maybe")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="not finite"):
        claims.Claim(id="x", source="s", statement="t", measured={"a": float("nan")})


def test_ledger_holds_every_contracted_id(ledger):
    time_ids = {
        "fig6-no-posture-peaking", "fig7-seso-almost-no-peaking", "fig6-7-faster-convergence",
        "fig8-accuracy-50pct", "fig9-stochastic", "theorem1-bound", "theorem2-bound",
        "table2-circle", "table3-square", "npd-contribution", "fig11-teso-initial-peaking",
    }  # fmt: skip
    assert time_ids <= set(ledger), f"missing {time_ids - set(ledger)}"
    assert list(ledger) == list(claims.CLAIM_IDS), "ledger order differs from CLAIM_IDS"


def test_evaluate_claim_matches_ledger(ledger):
    for claim_id in ("fig8-accuracy-50pct", "bandwidth-ordering"):
        assert claims.evaluate_claim(claim_id).measured == ledger[claim_id].measured


def test_progress_callback():
    seen: list[str] = []
    claims.evaluate_claims(time_domain=False, progress=seen.append)
    assert tuple(seen) == claims.CLAIM_IDS[: len(seen)] and len(seen) == 6


@pytest.mark.parametrize("wo", [0.5, 5.0])
def test_remark1_lower_gains_by_hand(wo):
    """Gains of Eqs. (4), (5), (7) at wo; SESO's realization written by hand from Eqs. (6)-(7)
    (z = x^2 - wo (y - x^1): F^ = -M z - M wo (y - x^1)) has the feed-through -M wo, so its
    measurement -> F^ gain tends to M wo, where TESO's (strictly proper) tends to 0."""
    import control as ct

    c = claims.evaluate_claim("remark1-lower-gains", wo)
    m = c.measured
    expect = {"gain_01_teso": 3 * wo, "gain_02_teso": 3 * wo**2, "gain_03_teso": wo**3,
              "gain_11_reso": 2 * wo, "gain_12_reso": wo**2, "gain_21_seso": wo,
              "gain_22_seso": wo}  # fmt: skip
    for k, v in expect.items():
        assert m[k] == pytest.approx(v, rel=1e-15), k
    M = RobotParams().M_channel("x")
    seso = ct.ss([[-2 * wo, 1], [-(wo**2), 0]], [[2 * wo], [wo**2]], [[M * wo, -M]], [[-M * wo]])
    teso = ct.ss([[-3 * wo, 1, 0], [-3 * wo**2, 0, 1], [-(wo**3), 0, 0]],
                 [[3 * wo], [3 * wo**2], [wo**3]], [[0, 0, -M]], [[0]])  # fmt: skip
    for name, sys in (("seso", seso), ("teso", teso)):
        g = abs(complex(np.asarray(sys(1j * 10 * wo)).reshape(())))
        assert m[f"noise_gain_10wo_{name}"] == pytest.approx(g, rel=1e-12), name
        assert m[f"hf_noise_gain_{name}"] == pytest.approx(abs(sys.D[0, 0]), abs=1e-12), name
    assert m["feedthrough_seso_N_s_per_m"] == pytest.approx(-M * wo, rel=1e-15), "D = -M wo"
    assert m["realization_A_equals_reso"] == m["realization_B_equals_reso"] == 1.0
    assert c.verdict == "fails", "the high-frequency noise gain decides: SESO's is the highest"
    # Literally lower: wo < 3 wo always, wo < 3 wo^2 for wo > 1/3, wo < wo^3 for wo > 1.
    assert ("coefficients are lower" in c.explanation) == (wo > 1), "literal reading reported"


def test_equal_noise_solver_equalizes():
    """The equal-noise comparison really matches each observer's F^ noise to SESO's (an
    independent property of the solver; the verdicts are pinned in tests/test_noise.py)."""
    from omr_freq.studies.ren2020.claims_noise import SENSORS, equal_noise

    for kind in SENSORS:
        c = equal_noise(kind)
        for o in ("teso", "reso"):
            assert c.std_F_hat_N[o] == pytest.approx(c.target_std_N, rel=1e-6), (
                f"{kind}/{o}: std {c.std_F_hat_N[o]} N vs target {c.target_std_N} N"
            )
