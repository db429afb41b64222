"""Tests of omr_freq.controllers: LPD presets, the NPD of Eq. (10), the control law (8)-(9)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omr_freq.controllers.pd import (
    CONTROLLERS,
    LPD,
    LPD_EXPERIMENT,
    LPD_SIMULATION,
    NPD,
    Controller,
    control_force,
    make_controller,
)
from omr_freq.errors import ParameterError

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


def test_lpd_presets() -> None:
    """Sec. 4.2 uses Kp = 81, Kd = 18; the experiments 32 and 5.02 (EQUATIONS.md readings)."""
    assert (LPD_SIMULATION.Kp, LPD_SIMULATION.Kd) == (81.0, 18.0), "simulation LPD gains"
    assert (LPD_EXPERIMENT.Kp, LPD_EXPERIMENT.Kd) == (32.0, 5.02), "experiment LPD gains"
    kp, kd = LPD_SIMULATION.gains(np.ones((3, 4)), np.zeros((3, 4)))
    assert kp.shape == (3, 4) and np.all(kp == 81.0) and np.all(kd == 18.0), "constant gains"
    # Critically damped at 9 rad/s: s^2 + 18 s + 81 = (s + 9)^2.
    assert np.allclose(np.roots([1, LPD_SIMULATION.Kd, LPD_SIMULATION.Kp]), -9.0), "poles at -9"


def test_npd_constants() -> None:
    """p0n = wc^2, d0n = 2 wc, p1n = 10 p0n, d1n = 0.01 d0n with wc = 2.5 (Sec. 5)."""
    c = NPD()
    assert (c.p0n, c.p1n, c.d0n, c.d1n) == pytest.approx((6.25, 62.5, 5.0, 0.05)), "NPD constants"
    assert c.kp_bounds == pytest.approx((6.25, 68.75)), "kp bounds"
    assert c.kd_bounds == pytest.approx((5.0, 5.05)), "kd bounds"
    # At e e' = 0 the gains are p0n + p1n / (1 + beta): the experiments' LPD matches them.
    assert c.nominal_gains == pytest.approx((31.25, 5.02)), "gains at e e' = 0"


@settings(max_examples=300, deadline=None)
@given(e=finite, e_dot=finite)
def test_npd_gain_bounds(e: float, e_dot: float) -> None:
    """p0n <= kp <= p0n + p1n and d0n <= kd <= d0n + d1n for every e, e' (strict unless the
    logistic saturates in double precision)."""
    c = NPD()
    kp, kd = c.gains(np.array([e]), np.array([e_dot]))
    lo_p, hi_p = c.kp_bounds
    lo_d, hi_d = c.kd_bounds
    assert lo_p <= kp[0] <= hi_p, f"kp = {kp[0]} outside [{lo_p}, {hi_p}] at e e' = {e * e_dot}"
    assert lo_d <= kd[0] <= hi_d, f"kd = {kd[0]} outside [{lo_d}, {hi_d}] at e e' = {e * e_dot}"
    if abs(c.alpha_p * e * e_dot) < 30:
        assert lo_p < kp[0] < hi_p, f"kp = {kp[0]} must be strictly inside for moderate e e'"


@settings(max_examples=200, deadline=None)
@given(e=st.floats(-1.0, 1.0), e_dot=st.floats(-1.0, 1.0))
def test_npd_matches_printed_formula(e: float, e_dot: float) -> None:
    """The logistic form equals p1n / (1 + beta exp(-alpha e e')) + p0n where that is safe."""
    c = NPD()
    w = e * e_dot
    kp_printed = c.p1n / (1.0 + c.beta_p * math.exp(-c.alpha_p * w)) + c.p0n
    kd_printed = c.d1n / (1.0 + c.beta_d * math.exp(-c.alpha_d * w)) + c.d0n
    kp, kd = c.gains(e, e_dot)
    assert float(kp) == pytest.approx(kp_printed, rel=1e-13), "kp differs from Eq. (10)"
    assert float(kd) == pytest.approx(kd_printed, rel=1e-13), "kd differs from Eq. (10)"


def test_npd_phase_behaviour() -> None:
    """Fig. 3: gains high when the error moves away from zero (e e' > 0), low when it returns."""
    c = NPD()
    e = np.array([0.1, -0.1, 0.1, -0.1])
    e_dot = np.array([0.5, -0.5, -0.5, 0.5])  # away, away, back, back
    kp, kd = c.gains(e, e_dot)
    nominal_p, nominal_d = c.nominal_gains
    assert np.all(kp[:2] > nominal_p) and np.all(kp[2:] < nominal_p), f"kp by quadrant: {kp}"
    assert np.all(kd[:2] > nominal_d) and np.all(kd[2:] < nominal_d), f"kd by quadrant: {kd}"
    assert kp[0] == pytest.approx(c.kp_bounds[1], rel=1e-2), "e e' = 0.05 is near the maximum"
    # alpha sets the transition speed (Fig. 4): a small alpha stays near the nominal gain.
    slow = NPD(alpha_p=2.0).gains(0.1, 0.5)[0]
    assert nominal_p < slow < kp[0], f"alpha = 2 transitions more slowly: {slow} vs {kp[0]}"
    # beta: a large beta puts the gain at e e' = 0 near the minimum, a small one near the maximum.
    low = NPD(beta_p=100.0).gains(0.0, 0.0)[0]
    high = NPD(beta_p=0.01).gains(0.0, 0.0)[0]
    assert low < c.p0n + 0.05 * c.p1n and high > c.p0n + 0.95 * c.p1n, f"beta: {low}, {high}"


@pytest.mark.parametrize("w", [1e6, -1e6, 1e300, -1e300])
def test_npd_no_overflow(w: float) -> None:
    """e e' = +-1e6 (and beyond) gives finite gains at the bounds, with no floating warning."""
    c = NPD()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(all="raise"):
            kp, kd = c.gains(np.array([math.copysign(1.0, w)]), np.array([abs(w)]))
    expected_p = c.kp_bounds[1] if w > 0 else c.kp_bounds[0]
    assert np.isfinite(kp).all() and kp[0] == pytest.approx(expected_p), f"kp at e e' = {w}"
    assert np.isfinite(kd).all(), f"kd at e e' = {w}"


def test_control_force_law() -> None:
    """tau = M (qd'' - Kp e - Kd e') + F^, for one point and for stacked time points."""
    M = np.array([63.5, 63.5, 6.2])
    e, ed = np.array([0.1, -0.2, 0.05]), np.array([0.3, 0.1, -0.4])
    qdd, fh = np.array([0.01, 0.02, -0.03]), np.array([5.0, -3.0, 1.0])
    tau, kp, kd = control_force(LPD(32.0, 5.02), M, e, ed, qdd, fh)
    assert np.allclose(tau, M * (qdd - 32.0 * e - 5.02 * ed) + fh, rtol=1e-15), "law (8)-(9)"
    assert np.all(kp == 32.0) and np.all(kd == 5.02), "the gains used are returned"
    npd = NPD()
    tau_n, kp_n, kd_n = control_force(npd, M, e, ed, qdd, fh)
    kp_e, kd_e = npd.gains(e, ed)
    assert np.array_equal(kp_n, kp_e) and np.array_equal(kd_n, kd_e), "NPD gains returned"
    assert np.allclose(tau_n, M * (qdd - kp_e * e - kd_e * ed) + fh), "NPD gains in the law"
    stacked, _, _ = control_force(npd, M, np.tile(e[:, None], 5), np.tile(ed[:, None], 5),
                                  np.tile(qdd[:, None], 5), np.tile(fh[:, None], 5))  # fmt: skip
    assert np.allclose(stacked, tau_n[:, None]), "vectorized over time points"


def test_make_controller() -> None:
    """Names map to the presets; instances pass through; 'lpd' takes the given default."""
    assert make_controller("lpd-sim") == LPD_SIMULATION, "lpd-sim"
    assert make_controller("lpd-exp") == LPD_EXPERIMENT, "lpd-exp"
    assert make_controller("lpd", lpd_default=LPD_EXPERIMENT) == LPD_EXPERIMENT, "lpd default"
    assert make_controller("npd") == NPD(), "npd"
    mine = LPD(10.0, 2.0)
    assert make_controller(mine) is mine, "instances pass through"
    assert set(CONTROLLERS) == {"lpd", "lpd-sim", "lpd-exp", "npd"}, "controller names"
    assert isinstance(NPD(), Controller) and isinstance(mine, Controller), "protocol"


BAD = [
    (lambda: NPD(wc=-2.5), "`wc` must be a positive"),
    (lambda: NPD(alpha_p=0.0), "`alpha_p` must be a positive"),
    (lambda: NPD(beta_d=float("inf")), "`beta_d` must be a positive"),
    (lambda: LPD(Kp=float("nan")), "`Kp` must be a finite number"),
    (lambda: LPD(Kd="18"), "`Kd` must be a finite number"),
    (lambda: LPD(Kp=True), "`Kp` must be a finite number"),
    (lambda: make_controller("pid"), "`controller` must be one of"),
    (lambda: make_controller(3.0), "`controller` must be one of"),
]


@pytest.mark.parametrize(("build", "match"), BAD)
def test_bad_input(build: object, match: str) -> None:
    """Bad gains and names raise ParameterError with the argument named."""
    with pytest.raises(ParameterError, match=match):
        build()  # type: ignore[operator]
