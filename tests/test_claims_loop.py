"""The claim delay-margin-prediction (omr_freq.claims_loop): its search, its rule, and its numbers
pinned to independent computations (the linearized sampled loop's poles; the simulated robot at
rest, where that linearization is exact)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from omr_freq.analysis.margins import loop_margins
from omr_freq.params import OBSERVERS
from omr_freq.studies.ren2020 import claims_loop
from omr_freq.studies.ren2020.claims import VERDICTS, evaluate_claim
from omr_freq.studies.ren2020.claims_loop import (
    CASES,
    LOST_RULE,
    TS_S,
    delay_limit,
    first_lost,
    is_lost,
    linear_delay_limit,
)


@pytest.mark.parametrize("threshold", [0, 1, 7, 33, 100])
@pytest.mark.parametrize("guess", [0, 5, 33, 60, 399])
def test_first_lost_finds_the_threshold(threshold, guess):
    calls: list[int] = []

    def lost(d: int) -> bool:
        calls.append(d)
        return d >= threshold

    assert first_lost(lost, guess) == threshold
    assert len(calls) <= 2 * math.ceil(math.log2(abs(threshold - guess) + 2)) + 2
    assert first_lost(lambda d: False, guess, cap=50) is None


def _run(q: np.ndarray, saturated: np.ndarray | None = None) -> SimpleNamespace:
    return SimpleNamespace(q=q, saturated=saturated)


def test_lost_rule():
    n = 300
    t = np.linspace(0, 30, n)[:, None] * np.ones((1, 3))
    base = _run(np.zeros((n, 3)))
    decaying = _run(0.01 * np.exp(-0.2 * t) * np.cos(3 * t))
    growing = _run(0.01 * np.exp(0.05 * t) * np.cos(3 * t))
    assert not is_lost(base, decaying)
    assert is_lost(base, growing)
    # Decayed to round-off: not lost even if the last third is larger than the middle one.
    tiny = _run(1e-12 * np.exp(0.05 * t))
    assert not is_lost(base, tiny)
    sat = np.zeros((n, 3), dtype=bool)
    sat[2 * n // 3 :: 2] = True
    assert not is_lost(_run(np.zeros((n, 3)), sat), decaying)  # half of the last third: not
    sat[2 * n // 3 :] = True
    assert is_lost(_run(np.zeros((n, 3)), sat), decaying)
    assert "diverges" in LOST_RULE and "saturates" in LOST_RULE


@pytest.mark.parametrize("observer", OBSERVERS)
def test_the_margin_predicts_the_linear_loop_exactly(observer):
    # The linearized sampled loop's poles with whole samples of delay (sampled_loop_stability)
    # against the Nyquist delay margin of the same loop without delay.
    dm = min(loop_margins(observer, 5.0, channel=c, Ts=TS_S).delay_margin_s for c in ("x", "theta"))
    assert linear_delay_limit(observer, guess=20) == math.floor(dm / TS_S) + 1


@pytest.mark.parametrize("observer", OBSERVERS)
def test_at_rest_the_simulated_robot_is_lost_where_predicted(observer):
    lim = delay_limit(observer, "rest-ideal")
    assert lim.simulated_samples == lim.predicted_samples == lim.linear_samples
    tried = dict(lim.tried)
    assert tried[lim.simulated_samples] and not tried[lim.simulated_samples - 1]


def test_turning_body_prediction_on_the_circle():
    lim = delay_limit("seso", "circle-ideal")
    # PM / (w_c + thetad'): the rotation of the delayed force costs margin.
    assert lim.rotating_margin_s < lim.predicted_margin_s
    assert abs(lim.simulated_samples - lim.rotating_samples) <= 1


@pytest.mark.slow
def test_claim_record():
    c = evaluate_claim("delay-margin-prediction")
    assert c.verdict in VERDICTS and c.id == "delay-margin-prediction"
    assert LOST_RULE in c.threshold
    for o in OBSERVERS:
        for case in CASES:
            tag = f"{o}_{case.replace('-', '_')}"
            lim = delay_limit(o, case)
            assert c.measured[f"predicted_samples_{tag}"] == lim.predicted_samples
            assert c.measured[f"simulated_samples_{tag}"] == lim.simulated_samples
    assert c.summary and c.our_value and "samples" in c.our_value
    assert claims_loop.LOOP_CLAIM_IDS == ("delay-margin-prediction",)
