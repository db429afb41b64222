"""Tests of omr_freq.metrics: integrals, peaks, settling, and the contract keys."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omr_freq.analysis.metrics import (
    corner_responses,
    estimation_indices,
    integral_abs,
    peak,
    piece_index,
    rms,
    settling_time,
    tracking_indices,
)
from omr_freq.errors import ParameterError
from omr_freq.studies.ren2020.scenarios import SquareReference, run_scenario

WO = 5.0


def test_integral_abs_exact_at_crossings() -> None:
    """|x| of a linear interpolant is integrated exactly, even across a sign change."""
    assert integral_abs([0.0, 1.0], [-0.5, 0.5]) == pytest.approx(0.25, rel=1e-15), "crossing"
    assert integral_abs([0.0, 1.0], [1.0, 3.0]) == pytest.approx(2.0, rel=1e-15), "no crossing"
    assert integral_abs([0.0, 2.0], [-1.0, -1.0]) == pytest.approx(2.0, rel=1e-15), "negative"
    # A duplicated time (a corner's left and right limits) has zero weight.
    assert integral_abs([0.0, 1.0, 1.0, 2.0], [1.0, 1.0, 5.0, 5.0]) == pytest.approx(6.0), (
        "zero-width interval"
    )
    cols = integral_abs([0.0, 1.0], np.array([[-0.5, 1.0], [0.5, 3.0]]))
    assert np.allclose(cols, [0.25, 2.0]), "one integral per column"


def test_integral_abs_converges_for_sine() -> None:
    """int_0^{2 pi} |sin t| dt = 4; second-order convergence on a uniform grid."""
    errs = []
    for n in (50, 100, 200):
        t = np.linspace(0.0, 2 * math.pi, n + 1)
        errs.append(abs(integral_abs(t, np.sin(t)) - 4.0))
    assert errs[2] < 1e-3, f"error {errs[2]:.3g} at n = 200"
    assert 3.5 < errs[0] / errs[1] < 4.5 and 3.5 < errs[1] / errs[2] < 4.5, f"order: {errs}"


def test_rms_peak_settling() -> None:
    """RMS of sin is 1/sqrt(2); peak and first time; settling of exp(-t) into 0.01 at ln 100."""
    t = np.linspace(0.0, 20 * math.pi, 200001)
    assert rms(t, np.sin(t)) == pytest.approx(1 / math.sqrt(2), rel=1e-6), "rms of a sine"
    value, when = peak(t, -2 * np.sin(t))
    assert value == pytest.approx(2.0, rel=1e-9) and when == pytest.approx(math.pi / 2, abs=2e-4)
    t = np.linspace(0.0, 10.0, 10001)
    ts = settling_time(t, np.exp(-t), 0.01)
    assert ts == pytest.approx(math.log(100.0), abs=1e-6), f"settling {ts}"
    assert settling_time(t, 0.001 * np.ones_like(t), 0.01) == 0.0, "never outside: t[0]"
    assert settling_time(t, np.cos(t), 0.01) == math.inf, "outside at the end: inf"


def test_tracking_indices_contract() -> None:
    """Keys of the CLI contract; IAExy = IAEx + IAEy; MAExy = max(MAEx, MAEy); cross-check
    against a plain trapezoid of |e|."""
    r = run_scenario("square", "seso", "npd")
    m = tracking_indices(r)
    for key in ("iae_xy", "iae_theta", "mae_xy", "mae_theta", "peak_voltage"):
        assert key in m and math.isfinite(m[key]), f"missing or non-finite {key}"
    assert m["iae_xy"] == pytest.approx(m["iae_x"] + m["iae_y"], rel=1e-15), "IAExy"
    assert m["mae_xy"] == max(m["mae_x"], m["mae_y"]), "MAExy"
    assert m["mae_theta"] == pytest.approx(np.abs(r.e[:, 2]).max(), rel=1e-15), "MAEtheta"
    plain = np.trapezoid(np.abs(r.e[:, 2]), r.t)
    assert m["iae_theta"] == pytest.approx(plain, rel=1e-5), "IAEtheta vs plain trapezoid"
    assert m["peak_voltage"] == pytest.approx(np.abs(r.u).max()), "peak voltage"
    late = tracking_indices(r, t_from=35.0)
    assert late["iae_theta"] < m["iae_theta"], "a window integrates less"


def test_estimation_indices_seso_step() -> None:
    """SESO on the 10 N step: e_f = -10 exp(-wo t) (Eq. 12, zero velocity error), so the peak is
    10 N at t = 0 and it settles into 0.2 N at ln(50) / wo."""
    r = run_scenario("peaking-posture", "seso", "lpd")
    m = estimation_indices(r)
    assert {"max_abs_estimation_error", "time_of_max", "settling_time"} <= set(m), "contract keys"
    assert m["max_abs_estimation_error"] == pytest.approx(10.0, rel=1e-9), "peak is the step"
    assert m["time_of_max"] == 0.0, "at t = 0"
    assert m["band"] == pytest.approx(0.2), "2 % of 10 N"
    assert m["settling_time"] == pytest.approx(math.log(50.0) / WO, abs=1e-6), "ln(50)/wo"
    assert m["rms_estimation_error"] == pytest.approx(10.0 / math.sqrt(2 * WO * 5.0), rel=1e-4)


def test_piece_index_duplicates() -> None:
    """A breakpoint's first copy closes the piece before it, its second opens the next."""
    t = [0.0, 0.5, 1.0, 1.0, 1.5, 2.0, 2.0, 2.5]
    assert piece_index(t, [1.0, 2.0]).tolist() == [0, 0, 0, 1, 1, 1, 2, 2], "pieces"
    assert piece_index([0.0, 1.0], []).tolist() == [0, 0], "no breakpoints: one piece"
    assert piece_index([0.0, 0.7, 0.7, 1.0], [0.5]).tolist() == [0, 1, 1, 1], (
        "a repeat off a breakpoint"
    )


def test_corner_responses_on_the_square() -> None:
    """One response per channel whose qd' jumps (the start in x, every axis at the corners),
    with the jumps of Eqs. (38)-(40); overshoot and settling as defined, on the right piece."""
    r = run_scenario("square", "seso", "npd")
    bands = {"x": 0.002, "y": 0.002, "theta": 0.008}
    got = corner_responses(r, bands)
    assert [(c.t, c.channel) for c in got][:4] == [(0.0, "x"), (10.0, "x"), (10.0, "y"),
                                                   (10.0, "theta")], "cases"  # fmt: skip
    assert len(got) == 10, f"{len(got)} cases"
    ref = SquareReference()
    for c in got:
        j = r.index(c.channel)
        before = 0.0 if c.t == 0 else ref(c.t, c.t - 1.0)[1][j]
        assert c.jump == pytest.approx(ref(c.t, c.t + 1.0)[1][j] - before, abs=1e-15), c
        piece = (r.t >= c.t) & (r.t <= c.t + 10.0)
        if c.t > 0:
            piece[np.flatnonzero(r.t == c.t)[0]] = False  # the left limit belongs before
        if c.t + 10.0 in r.breakpoints:
            piece[np.flatnonzero(r.t == c.t + 10.0)[1]] = False
        e = r.e[piece, j]
        assert c.overshoot == np.abs(e).max(), f"overshoot {c}"
        assert c.settling_time == settling_time(r.t[piece], e, bands[c.channel]) - c.t, c
    with pytest.raises(ParameterError, match="`bands` lacks"):
        corner_responses(r, {"x": 0.002})


BAD = [
    (lambda: integral_abs([0.0], [1.0]), "at least 2 points"),
    (lambda: integral_abs([1.0, 0.0], [1.0, 2.0]), "non-decreasing"),
    (lambda: integral_abs([0.0, 1.0], [np.nan, 1.0]), "finite"),
    (lambda: settling_time([0.0, 1.0], [1.0, 0.0], -0.1), "`band` must be a positive"),
    (lambda: peak([0.0, 1.0], np.ones((2, 2))), "1-D"),
    (lambda: rms([1.0, 1.0], [1.0, 2.0]), "positive interval"),
    (
        lambda: estimation_indices(run_scenario("sinusoid", "seso"), channel="y"),
        "`channel` must be one of",
    ),
    (lambda: tracking_indices(run_scenario("sinusoid", "seso"), t_from=30.0), "t_from"),
]


@pytest.mark.parametrize(("call", "match"), BAD)
def test_bad_input(call: object, match: str) -> None:
    """Bad arrays and windows raise ParameterError."""
    with pytest.raises(ParameterError, match=match):
        call()  # type: ignore[operator]
