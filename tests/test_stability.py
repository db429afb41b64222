"""Tests of omr_freq.stability: Theorem 1 holds (and is tight), Theorem 2 as printed fails on
some runs, the derived bound holds on all of them."""

from __future__ import annotations

import itertools
import math

import control as ct
import numpy as np
import pytest

from omr_freq.analysis.stability import (
    THEOREM1_DERIVATION,
    THEOREM2_DERIVATION,
    _impulse,
    check_theorem1,
    check_theorem2,
    derived_closed_loop_bound,
    impulse_l1_norms,
    measured_f_h,
    standard_checks,
    theorem1_sigma,
    theorem2_rho,
)
from omr_freq.controllers.pd import LPD, NPD
from omr_freq.errors import ParameterError
from omr_freq.studies.ren2020.scenarios import run_scenario

WO = 5.0


def test_theorem1_sigma_formula() -> None:
    """sigma_1 = f_h/(M wo^2), sigma_2 = f_h/(M wo)."""
    s1, s2 = theorem1_sigma(np.array([2.0, 4.0]), WO, np.array([63.5, 6.2]))
    assert np.allclose(s1, [2.0 / (63.5 * 25.0), 4.0 / (6.2 * 25.0)], rtol=1e-15), "sigma_1"
    assert np.allclose(s2, [2.0 / (63.5 * 5.0), 4.0 / (6.2 * 5.0)], rtol=1e-15), "sigma_2"


def test_l1_norms_closed_forms() -> None:
    """Critically damped 1/(s+a)^2: ||h_e|| = 1/a^2, ||h_v|| = 2/(e a); overdamped: 1/kp."""
    he, hv = impulse_l1_norms(81.0, 18.0)
    # Quadrature: measured relative error 8e-8 (trapezoid, O(dt^2)).
    assert he == pytest.approx(1 / 81.0, rel=1e-6), "critically damped h_e"
    assert hv == pytest.approx(2 / (math.e * 9.0), rel=1e-6), "critically damped h_v"
    he, _ = impulse_l1_norms(18.0, 81.0)  # poles at -0.22 and -80.8
    assert he == pytest.approx(1 / 18.0, rel=1e-6), "overdamped h_e is non-negative: 1/kp"
    he, _ = impulse_l1_norms(31.25, 5.02)
    assert he > 1 / 31.25, "underdamped h_e changes sign: its L1 norm exceeds the DC gain"


@pytest.mark.parametrize(("kp", "kd"), [(31.25, 5.02), (81.0, 18.0), (18.0, 81.0)])
def test_impulse_matches_python_control(kp: float, kd: float) -> None:
    """The closed-form impulse responses equal python-control's."""
    t = np.linspace(0.0, 4.0, 401)
    h_e, h_v = _impulse(kp, kd, t)
    ref_e = ct.impulse_response(ct.tf([1.0], [1.0, kd, kp]), t).outputs
    ref_v = ct.impulse_response(ct.tf([1.0, 0.0], [1.0, kd, kp]), t).outputs
    assert np.allclose(h_e, ref_e, atol=1e-7), "h_e"
    assert np.allclose(h_v, ref_v, atol=1e-6), "h_v"


def test_theorem1_sinusoid_ratio_is_analytic() -> None:
    """f_x = 2 sin t: the steady amplitudes are wo/sqrt(wo^2+1) (x~2) and wo^2/(wo^2+1) (x~1)
    of the bounds."""
    stated, windowed = check_theorem1(run_scenario("sinusoid", "seso", "lpd"))
    r1, r2 = stated.ratios
    assert r2 == pytest.approx(WO / math.hypot(WO, 1.0), rel=1e-4), f"x~2 ratio {r2}"
    assert r1 == pytest.approx(WO**2 / (WO**2 + 1.0), rel=1e-4), f"x~1 ratio {r1}"
    assert stated.holds and windowed.holds, "Theorem 1 holds on the sinusoid"


@pytest.mark.parametrize("controller", ["npd", "lpd"])
def test_theorem1_holds_everywhere_and_is_tight(controller: str) -> None:
    """Theorem 1, as stated and windowed, holds on the sinusoid, the ramp, the circle and the
    square; on the ramp (F' constant) the ratio reaches 1."""
    checks = [c for c in standard_checks(controller) if c.theorem.startswith("theorem1")]
    assert len(checks) == 8, "two checks per case"
    for c in checks:
        assert c.holds, f"{c.theorem} on {c.case}: ratio {c.ratio_max:.6f} ({c.worst})"
    ramp = next(c for c in checks if c.theorem == "theorem1" and c.case.startswith("ramp"))
    assert ramp.ratio_max == pytest.approx(1.0, abs=1e-4), f"ramp ratio {ramp.ratio_max}"
    circle = next(c for c in checks if c.theorem == "theorem1-window" and "circle" in c.case)
    assert circle.ratio_max > 0.99, f"windowed bound is tight on the circle: {circle.ratio_max}"


def test_theorem2_printed_has_counterexamples() -> None:
    """The printed rho (Eq. 32) is exceeded on the sinusoid and the ramp (NPD)."""
    printed = {c.case: c for c in standard_checks("npd") if c.theorem == "theorem2"}
    failing = sorted(case for case, c in printed.items() if not c.holds)
    assert any(case.startswith("sinusoid") for case in failing), f"failing: {failing}"
    assert any(case.startswith("ramp") for case in failing), f"failing: {failing}"
    worst = max(printed.values(), key=lambda c: c.ratio_max)
    assert worst.ratio_max > 2.0, f"largest observed/rho = {worst.ratio_max:.3g}"


@pytest.mark.parametrize("controller", ["npd", "lpd"])
def test_derived_bound_holds(controller: str) -> None:
    """The bound of THEOREM2_DERIVATION holds on every case; for LPD on the ramp it is tight."""
    derived = [c for c in standard_checks(controller) if c.theorem == "derived"]
    assert len(derived) == 4, "one per case"
    for c in derived:
        assert c.holds, f"derived bound fails on {c.case}: {c.ratio_max:.6f} ({c.worst})"
    if controller == "lpd":
        ramp = next(c for c in derived if c.case.startswith("ramp"))
        assert ramp.ratio_max == pytest.approx(1.0, abs=1e-4), "L1 bound reached on the ramp"


def test_theorem2_windows_exclude_the_jumps() -> None:
    """On the square each window runs from 5 s after a jump of qd' to the next jump, its left
    limit included, the right limit (e' after the jump) excluded: the observed sup equals the
    sup over the half-open windows [t_k + 5, t_k+1) joined with the left limits, and lies far
    below the jumps of e' (0.1 m/s, pi/10 rad/s). E_max(0) is the largest |E_i| at a piece's
    start: |e'_theta| right after a corner, about pi/10."""
    r = run_scenario("square", "seso", "npd")
    printed, _ = check_theorem2(r)
    edges = [0.0, *r.breakpoints, r.duration]
    open_sup = np.zeros(3)
    for a, b in itertools.pairwise(edges):
        inside = (r.t >= a + 5.0) & (r.t < b)
        left = np.flatnonzero(r.t == b)[0]  # the first copy of b: its left limit
        vals = np.vstack([np.abs(r.e_dot[inside]), np.abs(r.e_dot[left])])
        open_sup = np.maximum(open_sup, vals.max(axis=0))
    assert np.allclose(printed.observed[3:], open_sup, rtol=0, atol=0), "velocity sup"
    assert max(printed.observed[3:]) < 0.01, f"observed |e'| {printed.observed[3:]}"
    right = [np.flatnonzero(r.t == b)[1] for b in r.breakpoints]
    e0 = float(np.abs(r.e_dot[right]).max())
    assert dict(printed.details)["E_max(0)"] == pytest.approx(e0, rel=1e-15), "E_max(0)"
    assert e0 == pytest.approx(math.pi / 10, rel=1e-2), "about the theta jump"


def test_theorem2_steady_state_f_h() -> None:
    """f_h_from takes sup |F'| from that time on; on the circle the start-up makes the whole-run
    f_h larger, so the steady-state rho is the smaller."""
    r = run_scenario("circle", "seso", "npd")
    whole, _ = check_theorem2(r)
    steady, _ = check_theorem2(r, 9.0, f_h_from=5.0)
    f_h = measured_f_h(r, 5.0)
    got = [v for k, v in steady.details if k.startswith("f_h_")]
    assert np.allclose(got, f_h, rtol=0, atol=0), "f_h from 5 s"
    assert np.all(f_h <= measured_f_h(r)), "a later start can only lower the supremum"
    assert np.all(np.array(steady.bound) <= np.array(whole.bound)), "smaller rho"
    assert steady.windows[0] == (9.0, r.duration), "window from 9 s"
    with pytest.raises(ParameterError, match="`f_h_from`"):
        check_theorem2(r, f_h_from=-1.0)


def test_theorem2_rho_by_hand() -> None:
    """rho of Eq. (32) with NPD constants: kp_max = 68.75, kd_max - kd_min = 0.05, wc^6."""
    lam = np.array([1e-3, 2e-3, 5e-3])
    pos, vel = theorem2_rho(lam, 0.1, NPD())
    wc6 = 2.5**6
    expect_pos = 0.1 / wc6 + lam * math.exp(0.05) / 68.75 + 5e-3 * 6.05 / (68.75 * wc6)
    assert np.allclose(pos, expect_pos, rtol=1e-14), "position rho"
    assert np.allclose(vel, 0.1 / wc6 + 5e-3 / wc6, rtol=1e-14), "velocity rho"


def test_no_common_quadratic_lyapunov_function() -> None:
    """The text's claim: A(kp_min) A(kp_max) has negative real eigenvalues (Shorten-Narendra),
    so no common quadratic Lyapunov function covers the NPD gain box."""
    c = NPD()

    def A(kp: float) -> np.ndarray:
        return np.array([[0.0, 1.0], [-kp, -c.d0n]])

    ev = np.linalg.eigvals(A(c.kp_bounds[0]) @ A(c.kp_bounds[1]))
    assert np.allclose(np.sort(ev.real), [-38.98, -11.02], atol=0.01), f"eigenvalues {ev}"
    assert np.allclose(ev.imag, 0.0), "real eigenvalues"
    assert "-38.98" in THEOREM2_DERIVATION and "-11.02" in THEOREM2_DERIVATION, "text numbers"
    _, hv = impulse_l1_norms(*c.nominal_gains)
    assert f"{hv:.2f}" in THEOREM2_DERIVATION, f"the text quotes ||h_v||_1 = {hv:.3f}"
    assert "sigma_2" in THEOREM1_DERIVATION, "Theorem 1 text"


def test_bad_input() -> None:
    """Non-SESO runs, bad f_h, unstable gains and a failing small-gain condition are refused."""
    with pytest.raises(ParameterError, match="Theorem 1 is about SESO"):
        check_theorem1(run_scenario("sinusoid", "teso", "lpd"))
    with pytest.raises(ParameterError, match="Theorem 2 is about SESO"):
        check_theorem2(run_scenario("sinusoid", "reso", "npd"))
    with pytest.raises(ParameterError, match="`f_h` must be non-negative"):
        theorem1_sigma(-1.0, WO, 63.5)
    with pytest.raises(ParameterError, match="kp > 0 and kd > 0"):
        impulse_l1_norms(-1.0, 5.0)
    with pytest.raises(ParameterError, match="`w0`"):
        derived_closed_loop_bound(NPD(), np.ones(3))
    with pytest.raises(ParameterError, match="small-gain condition fails"):
        derived_closed_loop_bound(NPD(), np.ones(1), w0=np.array([1.0]))
    with pytest.raises(ParameterError, match="`t_transient`"):
        check_theorem1(run_scenario("sinusoid", "seso", "lpd"), t_transient=50.0)
    pos, vel, gamma = derived_closed_loop_bound(LPD(81.0, 18.0), np.array([1.0]))
    assert gamma[0] == 0.0 and pos[0] == pytest.approx(1 / 81.0, rel=1e-6), "LPD: no condition"
    assert vel[0] == pytest.approx(2 / (math.e * 9.0), rel=1e-6), "LPD velocity bound"
