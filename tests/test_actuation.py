"""Tests of omr_freq.actuation: sensors, actuators, wheel friction and model mismatch as data.

Noise statistics and reproducibility; the differentiator against its continuous counterpart
(exact for a ramp with Tustin, for a held input with ZOH); friction sign and size at constant
velocity, through the numpy face and the compiled plant, and in the closed loop; the regularization
speed v_eps small enough; mismatch parameters; bad input tables.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from omr_freq.errors import ParameterError
from omr_freq.models.actuation import (
    OPTITRACK,
    Actuators,
    ModelMismatch,
    Sensors,
    WheelFriction,
    check_delay_samples,
    friction_disturbance,
    wheel_speeds,
)
from omr_freq.models.robot import coriolis_matrix
from omr_freq.params import CHANNELS, RobotParams
from omr_freq.sim.sampled import plant_forces, run_sampled, simulate_sampled
from omr_freq.sim.wrappers import FunctionReference

P = RobotParams()


# --- sensors -----------------------------------------------------------------------------------


def test_noise_std_and_units() -> None:
    """Drawn noise is in SI units (mm -> m, mrad -> rad) with the requested std within 4 standard
    errors sigma/sqrt(2N), N = 40000."""
    s = Sensors(sigma_xy_mm=2.0, sigma_theta_mrad=8.0, sigma_v_mm_s=5.0, sigma_omega_mrad_s=3.0)
    n = 40_000
    noise = s.draw(n, CHANNELS, seed=1)
    for got, want in ((noise.n_q, [2e-3, 2e-3, 8e-3]), (noise.n_v, [5e-3, 5e-3, 3e-3])):
        rel = got.std(axis=0) / np.array(want) - 1
        assert np.all(np.abs(rel) < 4 / math.sqrt(2 * n)), f"relative std errors {rel}"
    corr = np.corrcoef(noise.n_q[:, 0], noise.n_q[:, 1])[0, 1]
    assert abs(corr) < 4 / math.sqrt(n), f"x and y noise correlated: {corr:.3g}"


def test_noise_reproducible_and_scaled_not_redrawn() -> None:
    """One seed gives one sequence; changing a sigma scales the same numbers (common random
    numbers across a sweep); another seed gives another sequence."""
    a = Sensors(sigma_xy_mm=1.0).draw(100, CHANNELS, seed=5)
    b = Sensors(sigma_xy_mm=3.0).draw(100, CHANNELS, seed=5)
    c = Sensors(sigma_xy_mm=1.0).draw(100, CHANNELS, seed=6)
    assert np.allclose(3.0 * a.n_q[:, :2], b.n_q[:, :2], rtol=1e-15), "not the same numbers"
    assert not np.allclose(a.n_q, c.n_q), "two seeds gave one sequence"
    assert np.all(Sensors(velocity="filtered").draw(10, CHANNELS, 0).n_v == 0.0), "n_v filtered"


def test_tustin_differentiator_is_exact_for_a_ramp() -> None:
    """Tustin: a sampled ramp q = 0.3 t gives v = 0.3 exactly once the transient has died (DC
    derivative gain exactly 1), and the DC gain from position is 0."""
    s = Sensors(velocity="filtered", cutoff_rad_s=30.0, damping=0.7)
    Ts = 0.01
    sys = s.discrete_filter(Ts)
    t = np.arange(600) * Ts
    v = np.asarray(ct.forced_response(sys, T=t, U=0.3 * t).outputs).ravel()
    assert abs(v[-1] - 0.3) < 1e-12, f"v at the end {v[-1]!r}"
    assert abs(complex(ct.evalfr(sys, 1.0))) < 1e-12, "DC gain from position must be 0"


def test_zoh_differentiator_is_exact_for_held_input() -> None:
    """ZOH: the step response at the samples equals the continuous filter's (exact for an input
    held over each sample), to 1e-12."""
    s = Sensors(velocity="filtered", cutoff_rad_s=20.0, filter_method="zoh")
    Ts = 0.01
    t = np.arange(300) * Ts
    vd = np.asarray(ct.forced_response(s.discrete_filter(Ts), T=t, U=np.ones(t.size)).outputs)
    vc = np.asarray(ct.step_response(s.continuous_filter(), T=t).outputs).ravel()
    assert np.abs(vd.ravel() - vc).max() < 1e-12, "ZOH step response differs at the samples"


@pytest.mark.parametrize("method", ["tustin", "zoh"])
def test_differentiator_matches_continuous_at_low_frequency(method: str) -> None:
    """Below wf/3 the discrete response is within 5 % (Tustin) / its half-sample delay (ZOH) of
    s wf^2 / (s^2 + 2 zeta wf s + wf^2)."""
    s = Sensors(velocity="filtered", cutoff_rad_s=30.0, filter_method=method)
    Ts = 0.01
    d, c = s.discrete_filter(Ts), s.continuous_filter()
    for w in (1.0, 3.0, 10.0):
        hd = complex(ct.evalfr(d, np.exp(1j * w * Ts)))
        hc = complex(ct.evalfr(c, 1j * w))
        if method == "zoh":
            hc *= np.exp(-1j * w * Ts / 2)  # the hold's half-sample delay
        assert abs(hd / hc - 1) < 0.05, f"{method} at {w} rad/s: {hd} vs {hc}"


def test_filter_cutoff_must_be_below_nyquist() -> None:
    """A cut-off at or above pi/Ts is refused, naming the fix."""
    with pytest.raises(ParameterError, match=r"`cutoff_rad_s`.*Nyquist"):
        Sensors(velocity="filtered", cutoff_rad_s=400.0).filter_matrices(0.01)


def test_optitrack_preset() -> None:
    """OPTITRACK: 2 mm, velocity filtered from position."""
    assert OPTITRACK.sigma_xy_mm == 2.0 and OPTITRACK.velocity == "filtered"
    assert Sensors().ideal and not OPTITRACK.ideal


# --- friction ----------------------------------------------------------------------------------


def test_wheel_speeds_of_rigid_motions() -> None:
    """Rotation in place turns every wheel at L0 omega; translation along the third wheel's
    drive direction (x at theta = 0) turns it at v and the other two at -v/2."""
    assert np.allclose(wheel_speeds(P, 0.3, [0.0, 0.0, 2.0]), 2.0 * P.L0), "rotation"
    assert np.allclose(wheel_speeds(P, 0.0, [0.1, 0.0, 0.0]), [-0.05, -0.05, 0.1]), "translation"


def test_friction_sign_and_size_at_constant_velocity() -> None:
    """Pushed along x at 0.1 m/s (theta = 0): d = J^T (Fc sign v + b v) = (2 Fc + 1.5 b v, 0,
    -L0 Fc) (wheel 3 at v, wheels 1-2 at -v/2), d . q' > 0 (it dissipates), to the tanh error
    Fc (1 - tanh(50)) ~ 0."""
    fc, b, v = 5.0, 2.0, 0.1
    fr = WheelFriction(coulomb_n=fc, viscous_n_s_m=b, v_eps_m_s=1e-3)
    d = friction_disturbance(P, 0.0, [v, 0.0, 0.0], fr)
    want = np.array([2 * fc + 1.5 * b * v, 0.0, -P.L0 * fc])
    assert np.allclose(d, want, atol=1e-12), f"d = {d}, want {want}"
    assert d @ np.array([v, 0.0, 0.0]) > 0, "friction must oppose the motion"
    spin = friction_disturbance(P, 0.7, [0.0, 0.0, 1.0], fr)
    assert np.allclose(spin, [0.0, 0.0, 3 * P.L0 * (fc + b * P.L0)], atol=1e-12), f"{spin}"


def test_compiled_friction_equals_numpy_face() -> None:
    """F - C(theta') q' of the compiled plant equals friction_disturbance at random states."""
    fr = WheelFriction(coulomb_n=(3.0, 4.0, 5.0), viscous_n_s_m=1.5, v_eps_m_s=2e-3)
    rng = np.random.default_rng(0)
    for _ in range(10):
        q, v = rng.normal(size=3), 0.05 * rng.normal(size=3)
        _, F = plant_forces(P, q, v, np.zeros(3), fr)
        d = friction_disturbance(P, q[2], v, fr)
        assert np.allclose(F - coriolis_matrix(P, v[2]) @ v, d, rtol=1e-12, atol=1e-12), "d"


def test_closed_loop_sees_friction_of_right_sign_and_size() -> None:
    """The robot tracking x = 0.1 t (SESO + NPD, sampled at 10 ms) settles at 0.1 m/s; there
    F - C q' is the friction of the constant-velocity formula within 1 %, and the observer's
    estimate F^ agrees with F within 1 %."""
    fc, b, v = 5.0, 2.0, 0.1
    ref = FunctionReference(
        lambda t: (v * t, 0.0, 0.0), lambda t: (v, 0.0, 0.0), lambda t: (0.0, 0.0, 0.0)
    )
    r = simulate_sampled(
        "seso", "npd", ref, duration=8.0, q_dot0=(v, 0.0, 0.0),
        friction=WheelFriction(coulomb_n=fc, viscous_n_s_m=b),
    )  # fmt: skip
    k = -1
    assert abs(r.q_dot[k, 0] - v) < 1e-4, f"velocity {r.q_dot[k]}"
    d = r.F[k] - coriolis_matrix(P, r.q_dot[k, 2]) @ r.q_dot[k]
    want = np.array([2 * fc + 1.5 * b * v, 0.0, -P.L0 * fc])
    assert np.allclose(d, want, rtol=0.01, atol=0.01), f"d = {d}, want {want}"
    assert np.allclose(r.F_hat[k], r.F[k], rtol=0.01, atol=0.05), f"F^ {r.F_hat[k]} F {r.F[k]}"


def test_v_eps_small_enough() -> None:
    """Shrinking v_eps from 4 mm/s by 4 and again by 4 moves the circle's IAE by less and less,
    and from 1 mm/s (the default) to 0.25 mm/s by less than 0.5 % (measured 0.2 %)."""
    iae = []
    for ve in (4e-3, 1e-3, 2.5e-4):
        fr = WheelFriction(coulomb_n=5.0, viscous_n_s_m=2.0, v_eps_m_s=ve)
        ind = run_sampled("circle", "teso", "lpd", friction=fr).tracking_indices()
        iae.append(np.array([ind["iae_xy"], ind["iae_theta"]]))
    d1, d2 = np.abs(iae[1] - iae[0]), np.abs(iae[2] - iae[1])
    assert np.all(d2 < d1), f"changes do not shrink: {d1} then {d2}"
    assert np.all(d2 / iae[1] < 5e-3), f"relative change {d2 / iae[1]}"


def test_friction_degrades_tracking() -> None:
    """20 N Coulomb per wheel raises both pairs' IAExy on the circle."""
    for obs, ctrl in (("teso", "lpd"), ("seso", "npd")):
        base = run_sampled("circle", obs, ctrl).tracking_indices()["iae_xy"]
        fr = run_sampled("circle", obs, ctrl, friction=WheelFriction(20.0)).tracking_indices()
        assert fr["iae_xy"] > base, f"{obs}: {fr['iae_xy']} <= {base}"


# --- mismatch ----------------------------------------------------------------------------------


def test_mismatch_sets_the_requested_relative_errors() -> None:
    """apply(): m, Iv, p1, p2 change by the requested factors, p0 and L0 do not; rel_p2 leaves p1
    and rel_p1 leaves p2 alone."""
    mm = ModelMismatch(rel_m=0.2, rel_Iv=-0.1, rel_p1=0.15, rel_p2=-0.05)
    t = mm.apply(P)
    assert t.m == pytest.approx(1.2 * P.m, rel=1e-14), "m"
    assert t.Iv == pytest.approx(0.9 * P.Iv, rel=1e-14), "Iv"
    assert t.p1 == pytest.approx(1.15 * P.p1, rel=1e-12), "p1"
    assert t.p2 == pytest.approx(0.95 * P.p2, rel=1e-12), "p2"
    assert t.p0 == pytest.approx(P.p0, rel=1e-14) and t.L0 == P.L0, "p0 / L0 moved"
    only_p2 = ModelMismatch(rel_p2=0.3).apply(P)
    assert only_p2.p1 == pytest.approx(P.p1, rel=1e-12), "rel_p2 changed p1"
    assert ModelMismatch().apply(P) == P, "no mismatch must give the nominal robot"
    assert not ModelMismatch().active and mm.active


# --- actuators ---------------------------------------------------------------------------------


@pytest.mark.parametrize(("value", "want"), [(0, 0), (3, 3), (2.0, 2), (np.int64(4), 4)])
def test_delay_samples_accepted(value: object, want: int) -> None:
    """Whole non-negative numbers of samples are accepted (an integral float too)."""
    assert check_delay_samples(value) == want


# --- bad input ---------------------------------------------------------------------------------

BAD = [
    (lambda: Sensors(sigma_xy_mm=-1.0), "`sigma_xy_mm`.*-1.0"),
    (lambda: Sensors(sigma_theta_mrad=float("nan")), "`sigma_theta_mrad`"),
    (lambda: Sensors(sigma_v_mm_s=-0.5), "`sigma_v_mm_s`"),
    (lambda: Sensors(velocity="kalman"), "`velocity`"),
    (lambda: Sensors(filter_method="euler"), "`filter_method`"),
    (lambda: Sensors(cutoff_rad_s=0.0), "`cutoff_rad_s`"),
    (lambda: Sensors(damping=-0.7), "`damping`"),
    (lambda: Sensors(velocity="filtered", sigma_v_mm_s=1.0), "`sigma_v_mm_s`.*'measured'"),
    (lambda: Sensors().draw(10, CHANNELS, seed=-3), "`seed`"),
    (lambda: Actuators(u_limit_v=0.0), "`u_limit_v`"),
    (lambda: Actuators(u_limit_v=float("inf")), "`u_limit_v`"),
    (lambda: Actuators(delay_samples=0.5), "`delay_samples`.*0.5.*round"),
    (lambda: Actuators(delay_samples=-2), "`delay_samples`.*-2"),
    (lambda: Actuators(delay_samples=True), "`delay_samples`"),
    (lambda: Actuators(delay_samples="1"), "`delay_samples`"),
    (lambda: Actuators(observer_input="predicted"), "`observer_input`"),
    (lambda: WheelFriction(coulomb_n=-5.0), "`coulomb_n`.*non-negative"),
    (lambda: WheelFriction(viscous_n_s_m=(1.0, -1.0, 1.0)), "`viscous_n_s_m`"),
    (lambda: WheelFriction(coulomb_n=(1.0, 2.0)), "`coulomb_n`"),
    (lambda: WheelFriction(v_eps_m_s=0.0), "`v_eps_m_s`"),
    (lambda: ModelMismatch(rel_m=-1.0), "`rel_m`.*> -1"),
    (lambda: ModelMismatch(rel_p1=float("nan")), "`rel_p1`"),
    (lambda: ModelMismatch(rel_p1=-0.99999999).apply(P), "`rel_p1`.*b0"),
    (lambda: ModelMismatch().apply("robot"), "`nominal`"),
]


@pytest.mark.parametrize(("call", "match"), BAD)
def test_bad_input_raises(call, match: str) -> None:
    """Every bad value raises a ParameterError naming the argument (and the value or the fix)."""
    with pytest.raises(ParameterError, match=match):
        call()
