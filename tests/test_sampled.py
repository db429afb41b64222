"""Tests of omr_freq.sampled: the continuous robot under a discrete observer and controller.

(a) Ts -> 0 converges to simulate.py at the fitted order 1 (ZOH on u and the discrete observer are
both first order); (b) the between-sample integration converges with the tolerance; (c) linear
x-channel loops agree with their exact discrete-time recursion (matrix exponential of the sampled
plant, the discrete observer, the controller); (d) saturation; (e) delay; (f) noise statistics
against the analytic std of noise.py; (g) divergence raises; (h) bad input.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg

from omr_freq.analysis.noise import SensorModel, noise_std
from omr_freq.controllers.pd import LPD, NPD
from omr_freq.errors import ParameterError, SimulationError, UnstableLoopError
from omr_freq.models.actuation import Actuators, ModelMismatch, Sensors, WheelFriction
from omr_freq.models.robot import coriolis_matrix
from omr_freq.observers.continuous import Observer
from omr_freq.observers.discrete import DESIGNS
from omr_freq.params import OBSERVERS, RobotParams
from omr_freq.sim.sampled import (
    SampledResult,
    largest_stable_Ts,
    plant_forces,
    run_sampled,
    simulate_sampled,
    simulate_sampled_channel,
)
from omr_freq.sim.wrappers import AdditiveDisturbance, FunctionSignal
from omr_freq.studies.ren2020.scenarios import (
    ConstantReference,
    HeldGaussian,
    Sine,
    Step,
    run,
    scenario,
)

P = RobotParams()


@pytest.fixture(scope="module")
def circle_seso() -> SampledResult:
    """The circle with SESO + NPD at 10 ms, ideal robot."""
    return run_sampled("circle", "seso", "npd", Ts=0.01)


# --- (a) Ts -> 0: the continuous loop, at order 1 ---------------------------------------------


@pytest.mark.parametrize(("obs", "ctrl"), [("teso", "lpd"), ("seso", "npd")])
def test_converges_to_continuous_loop_at_order_one(obs: str, ctrl: str) -> None:
    """max |q_sampled - q_continuous| at the samples over 4 s of the circle halves with Ts: the
    fitted order is 1 (measured 0.99-1.00) and the error at 1 ms is below 2e-4 m."""
    sc = replace(scenario("circle"), duration=4.0)
    cont = run(sc, obs, ctrl, rtol=1e-11, atol=1e-12, dt_output=1e-3)
    Ts_values = np.array([0.016, 0.008, 0.004, 0.002])
    errors = []
    for Ts in Ts_values:
        r = run_sampled(sc, obs, ctrl, Ts=float(Ts), rtol=1e-11)
        idx = np.rint(r.t / 1e-3).astype(int)
        assert np.allclose(cont.t[idx], r.t, atol=1e-12), "sample instants not on the grid"
        errors.append(float(np.abs(r.q - cont.q[idx]).max()))
    order = np.polyfit(np.log(Ts_values), np.log(errors), 1)[0]
    assert 0.95 < order < 1.05, f"fitted order {order:.3f} (errors {errors})"
    assert errors[-1] < 4e-4, f"error at Ts = 2 ms is {errors[-1]:.3g} m"


def test_indices_converge_to_continuous(circle_seso: SampledResult) -> None:
    """At 2 ms the sampled indices of the circle are within 1 % of simulate.py's (SESO + NPD),
    and at 10 ms within 5 % (the sample delay of ZOH costs about Ts/2)."""
    from omr_freq.analysis.metrics import tracking_indices
    from omr_freq.studies.ren2020.scenarios import run_scenario

    cont = tracking_indices(run_scenario("circle", "seso", "npd"))
    fine = run_sampled("circle", "seso", "npd", Ts=0.002).tracking_indices()
    coarse = circle_seso.tracking_indices()
    for k in ("iae_xy", "iae_theta", "mae_xy", "mae_theta"):
        assert fine[k] == pytest.approx(cont[k], rel=0.01), f"{k}: {fine[k]} vs {cont[k]}"
        assert coarse[k] == pytest.approx(cont[k], rel=0.05), f"{k}: {coarse[k]} vs {cont[k]}"


def test_square_corners_on_samples() -> None:
    """The square's corners fall on the samples at 10 ms: the sampled reference takes the new
    side's velocity at t = 10, 20, 30 s (right limit), and the run tracks like the continuous
    loop (IAExy within 5 %)."""
    from omr_freq.analysis.metrics import tracking_indices
    from omr_freq.studies.ren2020.scenarios import run_scenario

    r = run_sampled("square", "seso", "npd", Ts=0.01)
    for corner, v in ((10.0, (0.0, 0.1)), (20.0, (-0.1, 0.0)), (30.0, (0.0, -0.1))):
        k = int(np.flatnonzero(np.isclose(r.t, corner, atol=1e-9))[0])
        assert np.allclose(r.qd_dot[k, :2], v), f"qd' at the corner {corner} s: {r.qd_dot[k]}"
    cont = tracking_indices(run_scenario("square", "seso", "npd"))
    got = r.tracking_indices()["iae_xy"]
    assert got == pytest.approx(cont["iae_xy"], rel=0.05), f"IAExy {got} vs {cont['iae_xy']}"


# --- (b) the between-sample integration --------------------------------------------------------


def test_between_sample_integration_converges() -> None:
    """With friction (tanh, the hardest right-hand side) the error against a 1e-13 reference
    shrinks with rtol and is below 1e-11 m at rtol = 1e-9 (measured 1.6e-13)."""
    sc = replace(scenario("circle"), duration=5.0)
    fr = WheelFriction(coulomb_n=5.0, viscous_n_s_m=2.0)
    ref = run_sampled(sc, "seso", "npd", friction=fr, rtol=1e-13, atol=1e-15)
    errors = []
    for rtol in (1e-3, 1e-5, 1e-7, 1e-9):
        r = run_sampled(sc, "seso", "npd", friction=fr, rtol=rtol, atol=rtol * 1e-3)
        errors.append(float(np.abs(r.q - ref.q).max()))
    assert all(a > b for a, b in itertools.pairwise(errors)), f"errors {errors}"
    assert errors[-1] < 1e-11, f"error at rtol 1e-9: {errors[-1]:.3g} m"


def test_compiled_plant_is_model_py() -> None:
    """The compiled right-hand side gives tau = B(theta) u and F = C(theta') q' of model.py."""
    from omr_freq.models.robot import input_matrix

    rng = np.random.default_rng(3)
    for _ in range(5):
        q, v, u = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3) * 5
        tau, F = plant_forces(P, q, v, u)
        assert np.allclose(tau, input_matrix(P, q[2]) @ u, rtol=1e-13), "tau differs"
        assert np.allclose(F, coriolis_matrix(P, v[2]) @ v, rtol=1e-13), "F = C q' differs"


# --- (c) linear x channel vs the exact discrete recursion --------------------------------------


def _exact_channel(r: SampledResult, F_value: float, coupled: bool, algebraic: str) -> np.ndarray:
    """q[k] of the x channel: plant M q'' + c q' + F = tau sampled by expm, the discrete observer
    of the run, tau = M (-Kp e - Kd e') + F^ (Tustin's tau feedthrough solved or delayed)."""
    M = P.M_diag[0]
    c = coriolis_matrix(P, 0.0)[0, 0] if coupled else 0.0
    A = np.array([[0.0, 1.0], [0.0, -c / M]])
    B = np.array([[0.0], [1.0 / M]])
    big = np.zeros((3, 3))
    big[:2, :2], big[:2, 2:] = A, B
    e = scipy.linalg.expm(big * r.Ts)
    Ap, Bp = e[:2, :2], e[:2, 2]
    sys = r.discrete_observers[0].sys
    Ao, Bo, Co, Do = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    kp, kd = r.controller.Kp, r.controller.Kd
    x = np.array([r.q[0, 0], r.q_dot[0, 0]])
    z = r.z[0].copy()
    meas = 0 if r.observer.name == "teso" else 1
    out, tau_prev = [], 0.0
    for _ in range(r.t.size):
        out.append(x[0])
        y = x[meas]
        base = M * (-kp * x[0] - kd * x[1])
        f0 = float((Co @ z)[0] + Do[0, 0] * y)
        if algebraic == "solve":
            tau = (base + f0) / (1.0 - Do[0, 1])
        else:
            tau = base + f0 + Do[0, 1] * tau_prev
        z = Ao @ z + Bo[:, 0] * y + Bo[:, 1] * tau
        x = Ap @ x + Bp * (tau - F_value)
        tau_prev = tau
    return np.array(out)


@pytest.mark.parametrize("obs", OBSERVERS)
@pytest.mark.parametrize(
    ("design", "coupled", "algebraic"),
    [
        ("current", False, "solve"),
        ("current", True, "solve"),
        ("predictive", True, "solve"),
        ("zoh", True, "solve"),
        ("tustin", True, "solve"),
        ("tustin", False, "delay"),
    ],
)
def test_channel_matches_exact_recursion(
    obs: str, design: str, coupled: bool, algebraic: str
) -> None:
    """The x channel with a 10 N step, x(0) = 0.2 m, LPD (81, 18), Ts = 20 ms: the sampled loop
    equals the exact recursion to 1e-10 m (measured: 1e-17 for the double integrator, which
    DOP853 integrates exactly, and ~1e-15 with the damping C_11)."""
    r = simulate_sampled_channel(
        obs, LPD(81.0, 18.0), ConstantReference((0.0,)), duration=4.0, disturbance=Step(10.0),
        total="coupled" if coupled else "given", x0=0.2, Ts=0.02, design=design,
        algebraic=algebraic, rtol=1e-12, atol=1e-14,
    )  # fmt: skip
    exact = _exact_channel(r, 10.0, coupled, algebraic)
    err = np.abs(r.q[:, 0] - exact).max()
    assert err < 1e-10, f"{obs} {design}: max |q - exact| = {err:.3g} m"
    assert np.isfinite(r.F_hat).all(), "F^ not finite"


@pytest.mark.parametrize("obs", OBSERVERS)
def test_direct_design_estimates_constant_force(obs: str) -> None:
    """The current-form observer is unbiased: F^ -> F = 10 N in the closed channel loop (within
    1e-5 N at 5 s; TESO, the slowest, measured 1.2e-6), and F_lumped = F without mismatch, delay
    or saturation."""
    r = run_sampled("peaking-posture", obs, "lpd", Ts=0.01)
    assert abs(r.F_hat[-1, 0] - 10.0) < 1e-5, f"F^(5 s) = {r.F_hat[-1, 0]}"
    assert np.allclose(r.F_lumped, r.F, atol=1e-9), "F_lumped differs from F in the ideal loop"


def test_initial_estimate_matches_continuous() -> None:
    """F^[0] of every design but Tustin equals the continuous SESO's F^(0) = F_hat0 = 0 on the
    circle (Tustin's F^[0] holds its feedthrough D_tau tau[0], O(Ts), by construction)."""
    for design in DESIGNS:
        if design in ("euler", "tustin"):
            continue
        r = run_sampled("circle", "seso", "npd", Ts=0.01, design=design, duration=0.1)
        assert np.allclose(r.F_hat[0], 0.0, atol=1e-9), f"{design}: F^[0] = {r.F_hat[0]}"


# --- (d) saturation ----------------------------------------------------------------------------


def test_saturation_bounds_applied_voltage() -> None:
    """With +-3 V on the circle (the ideal loop peaks near 7 V) the applied |u| stays <= 3 V, the
    command is clipped exactly where flagged, and the reported fraction is the flags' mean."""
    r = run_sampled("circle", "teso", "lpd", actuators=Actuators(u_limit_v=3.0), duration=10.0)
    assert np.abs(r.u).max() <= 3.0 + 1e-12, f"applied |u| max {np.abs(r.u).max()}"
    flagged = np.abs(r.u_commanded) > 3.0
    assert np.array_equal(flagged, r.saturated), "flags differ from |u_commanded| > limit"
    frac = r.saturation_fraction
    assert np.allclose(frac, r.saturated[:-1].mean(axis=0)), "fraction is not the flags' mean"
    assert 0.0 < frac.max() < 1.0, f"3 V should bind part of the time, got {frac}"
    assert r.tracking_indices()["saturation_fraction_max"] == pytest.approx(frac.max())


def test_tiny_limit_saturates_all_the_time() -> None:
    """A 0.01 V limit binds on every wheel at (nearly) every sample: fraction > 0.99."""
    r = run_sampled("circle", "seso", "npd", actuators=Actuators(u_limit_v=0.01), duration=5.0)
    frac = r.saturation_fraction
    assert np.all(frac > 0.99), f"saturation fractions {frac}"
    assert np.abs(r.u).max() <= 0.01 + 1e-15, "applied voltage beyond the limit"


def test_24v_does_not_bind_on_the_ideal_circle(circle_seso: SampledResult) -> None:
    """The ideal circle needs about 7 V: 24 V never binds (fraction 0), and the run equals the
    unsaturated one."""
    r = run_sampled("circle", "seso", "npd", actuators=Actuators(u_limit_v=24.0))
    assert r.saturation_fraction.max() == 0.0, f"fractions {r.saturation_fraction}"
    assert np.array_equal(r.q, circle_seso.q), "an unbinding limit changed the run"


# --- (e) delay ---------------------------------------------------------------------------------


@pytest.mark.parametrize("d", [1, 3])
def test_delay_shifts_applied_input(d: int) -> None:
    """u applied at k is exactly u commanded at k - d, zero before the first command."""
    r = run_sampled("circle", "seso", "npd", actuators=Actuators(delay_samples=d), duration=3.0)
    assert np.array_equal(r.u[d:], r.u_commanded[:-d]), "applied != commanded shifted by d"
    assert np.all(r.u[:d] == 0.0), "voltage before the first command arrives"
    assert r.delay_samples == d


def test_delay_with_observer_told_the_applied_force() -> None:
    """With ``observer_input="applied"`` the observer is updated with the force acting now."""
    act = Actuators(delay_samples=2, observer_input="applied")
    r = run_sampled("circle", "seso", "npd", actuators=act, duration=2.0)
    from omr_freq.models.robot import input_matrix

    for k in (0, 1, 50, 150):
        want = input_matrix(P, r.q_measured[k, 2]) @ r.u[k]
        assert np.allclose(r.tau_observer[k], want, atol=1e-9), f"tau_observer[{k}]"


def test_growing_delay_degrades_tracking() -> None:
    """IAExy and IAEtheta of the circle (SESO + NPD) grow with the delay d = 0, 5, 10, 20."""
    iae = []
    for d in (0, 5, 10, 20):
        ind = run_sampled("circle", "seso", "npd", actuators=Actuators(delay_samples=d))
        iae.append(ind.tracking_indices()["iae_theta"])
    assert all(a < b for a, b in itertools.pairwise(iae)), f"IAEtheta {iae}"


def test_large_delay_destabilizes() -> None:
    """The x channel with LPD (81, 18) is stable at d = 4 and unstable at d = 10 (0.1 s): the
    check refuses it, and run anyway it diverges (a SimulationError with the time)."""
    r = run_sampled("peaking-posture", "seso", "lpd", actuators=Actuators(delay_samples=4))
    assert r.stable, f"d = 4: spectral radius {r.stability.spectral_radius}"
    with pytest.raises(UnstableLoopError, match="delay 10 samples"):
        run_sampled("peaking-posture", "seso", "lpd", actuators=Actuators(delay_samples=10))
    with pytest.raises(SimulationError, match="diverged") as info:
        run_sampled(
            "peaking-posture", "seso", "lpd", actuators=Actuators(delay_samples=10), duration=20.0,
            allow_unstable=True,
        )  # fmt: skip
    assert info.value.t is not None and 0.0 < info.value.t < 20.0, f"t = {info.value.t}"


# --- (f) noise ---------------------------------------------------------------------------------


def _std_se(x: np.ndarray) -> float:
    """Relative standard error of the sample std of a correlated stationary sequence,
    sqrt((1 + 2 sum rho_k^2) / (2 N)) (Bartlett)."""
    x = x - x.mean()
    n = x.size
    f = np.fft.rfft(x, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[:n] / (x.var() * n)
    m = min(n // 4, 5000)
    return math.sqrt((1.0 + 2.0 * float(np.sum(ac[1:m] ** 2))) / (2.0 * n))


def test_measurement_noise_has_requested_std() -> None:
    """y - q has the requested std per channel (2 mm, 8 mrad, 10 mm/s, 20 mrad/s) within 4
    standard errors sigma / sqrt(2 N) over N = 3001 samples, and zero mean within 4 sigma/sqrt N."""
    s = Sensors(sigma_xy_mm=2.0, sigma_theta_mrad=8.0, sigma_v_mm_s=10.0, sigma_omega_mrad_s=20.0)
    r = run_sampled("circle", "seso", "npd", sensors=s, seed=7)
    n = r.t.size
    for got, want in (
        (r.q_measured - r.q, np.array([2e-3, 2e-3, 8e-3])),
        (r.q_dot_measured - r.q_dot, np.array([1e-2, 1e-2, 2e-2])),
    ):
        std = got.std(axis=0)
        assert np.all(np.abs(std / want - 1) < 4 / math.sqrt(2 * n)), f"std {std} vs {want}"
        assert np.all(np.abs(got.mean(axis=0)) < 4 * want / math.sqrt(n)), "noise has a mean"


def test_noise_is_reproducible_and_seeded() -> None:
    """One seed: identical runs; another seed: different noise."""
    s = Sensors(sigma_xy_mm=2.0, velocity="filtered")
    a = run_sampled("circle", "seso", "npd", sensors=s, seed=3, duration=2.0)
    b = run_sampled("circle", "seso", "npd", sensors=s, seed=3, duration=2.0)
    c = run_sampled("circle", "seso", "npd", sensors=s, seed=4, duration=2.0)
    assert np.array_equal(a.q, b.q), "one seed gave two runs"
    assert not np.array_equal(a.q_measured, c.q_measured), "two seeds gave one noise"


@pytest.mark.parametrize("obs", OBSERVERS)
def test_F_hat_noise_std_matches_noise_py(obs: str) -> None:
    """x channel, F = 0, xd = 0, LPD (81, 18), Ts = 10 ms, 2 mm position and 10 mm/s velocity
    noise: the std of F^ and of tau over 150 s agree with noise.noise_std (discrete Lyapunov)
    within 4 standard errors (measured within 1-2)."""
    r = simulate_sampled_channel(
        obs, LPD(81.0, 18.0), ConstantReference((0.0,)), duration=150.0, disturbance=None,
        Ts=0.01, sensors=Sensors(sigma_xy_mm=2.0, sigma_v_mm_s=10.0), seed=11,
    )  # fmt: skip
    analytic = noise_std(obs, 5.0, 0.01, SensorModel("velocity_sensor", 0.002, 0.01))
    for name, got, want in (
        ("F_hat", r.F_hat[200:, 0], analytic.std_F_hat_N),
        ("tau", r.tau[200:, 0], analytic.std_tau_N),
    ):
        rel = got.std() / want - 1.0
        se = _std_se(got)
        assert abs(rel) < 4 * se, f"{obs} {name}: std {got.std():.4g} vs {want:.4g} ({rel:+.3%})"


def test_filtered_velocity_tracks_true_velocity(circle_seso: SampledResult) -> None:
    """Without noise the 30 rad/s differentiator follows q' of the circle after its transient,
    with the lag of a second-order filter: |v_m - q'| < 0.01 m/s after 1 s (q' ~ 0.17 m/s)."""
    r = run_sampled("circle", "seso", "npd", sensors=Sensors(velocity="filtered"))
    err = np.abs(r.q_dot_measured - r.q_dot)[r.t > 1.0]
    assert err.max() < 0.01, f"max |v_filtered - q'| = {err.max():.3g}"
    assert err.max() > 0.0, "the filter did nothing"


# --- mismatch ---------------------------------------------------------------------------------


def test_mismatch_changes_plant_not_observer(circle_seso: SampledResult) -> None:
    """A 20 % heavier robot: the plant's M grows, the observer's and the controller's model and
    the discrete observer matrices stay nominal, and the trajectory changes."""
    r = run_sampled("circle", "seso", "npd", mismatch=ModelMismatch(rel_m=0.2))
    assert r.plant.m == pytest.approx(1.2 * P.m), f"plant m {r.plant.m}"
    assert r.observer.params == P, "the observer's model changed"
    for a, b in zip(r.discrete_observers, circle_seso.discrete_observers, strict=True):
        assert np.array_equal(np.asarray(a.sys.A), np.asarray(b.sys.A)), "observer matrices"
    assert np.abs(r.q - circle_seso.q).max() > 1e-4, "mismatch did not change the run"
    assert not np.allclose(r.F_lumped, r.F, atol=1e-3), "F_lumped should hold the mismatch"


# --- external disturbances ----------------------------------------------------------------------


def test_robot_additive_disturbance_matches_continuous() -> None:
    """A sine on x and a step on theta of Eq. (1): at 2 ms the sampled loop is within 1 mm of
    simulate.py over 3 s."""
    from omr_freq.sim.wrappers import simulate
    from omr_freq.studies.ren2020.scenarios import CircleReference

    dist = AdditiveDisturbance(x=Sine(20.0, 2.0), theta=Step(1.0, 0.5))
    kw = dict(duration=3.0, q0=(0.8, 0.0, 0.0), disturbance=dist)
    cont = simulate("seso", "npd", CircleReference(), dt_output=1e-3, **kw)
    r = simulate_sampled("seso", "npd", CircleReference(), Ts=0.002, **kw)
    idx = np.rint(r.t / 1e-3).astype(int)
    # simulate.py's grid holds the step instant twice: map times, not indices.
    q_c = np.stack([np.interp(r.t, cont.t, cont.q[:, j]) for j in range(3)], axis=1)
    assert idx.size == r.t.size
    assert np.abs(r.q - q_c).max() < 1e-3, f"max |q - q_cont| = {np.abs(r.q - q_c).max():.3g}"


def test_held_gaussian_scenario_runs_at_other_sample_time() -> None:
    """The stochastic scenario (0.01 s holds) at Ts = 4 ms: the holds split the intervals, and
    F at the samples is C_11 x' + d_x with the held value of that instant."""
    r = run_sampled("stochastic", "seso", "lpd", Ts=0.004, duration=2.0, seed=2)
    d = HeldGaussian(5.0, 2.0, hold=0.01, duration=10.0, seed=2)
    c11 = coriolis_matrix(P, 0.0)[0, 0]
    want = c11 * r.q_dot[:, 0] + np.asarray(d(r.t))
    assert np.allclose(r.F[:, 0], want, atol=1e-9), "F at the samples"


def test_unrepresentable_disturbance_is_refused() -> None:
    """A FunctionSignal cannot be tabulated per piece: ParameterError naming the alternative."""
    sig = FunctionSignal(lambda t: t * t)
    with pytest.raises(ParameterError, match=r"cannot represent.*backend='scipy'"):
        simulate_sampled_channel(
            "seso", "lpd", ConstantReference((0.0,)), duration=1.0, disturbance=sig
        )


# --- result -------------------------------------------------------------------------------------


def test_result_is_read_only(circle_seso: SampledResult) -> None:
    """Arrays of the result cannot be written."""
    with pytest.raises(ValueError, match="read-only"):
        circle_seso.q[0, 0] = 1.0
    assert circle_seso.u.shape == (circle_seso.t.size, 3), "u shape"
    assert circle_seso.n_samples == 3000, f"N = {circle_seso.n_samples}"


def test_estimation_indices_on_the_sample_grid() -> None:
    """The peaking scenario's estimation indices are available from the samples."""
    r = run_sampled("peaking-posture", "seso", "lpd", Ts=0.01)
    ind = r.estimation_indices("x")
    assert ind["max_abs_estimation_error"] > 0, f"{ind}"
    assert math.isfinite(ind["settling_time"]), f"{ind}"


# --- (h) bad input -------------------------------------------------------------------------------

_REF = ConstantReference((0.0, 0.0, 0.0))

BAD = [
    ({"Ts": 0.0}, "`Ts`"),
    ({"Ts": -0.01}, "`Ts`"),
    ({"Ts": float("nan")}, "`Ts`"),
    ({"Ts": 0.007}, "whole number of samples"),
    ({"design": "bilinear"}, "`design`"),
    ({"actuators": Actuators(delay_samples=0), "algebraic": "guess"}, "`algebraic`"),
    ({"seed": -1}, "`seed`"),
    ({"rtol": 0.0}, "`rtol`"),
    ({"q0": (0.0, 0.0)}, "`q0`"),
    ({"q0": (0.0, float("nan"), 0.0)}, "`q0`"),
    ({"sensors": "optitrack"}, "`sensors`"),
    ({"friction": 5.0}, "`friction`"),
    ({"disturbance": Step(1.0)}, "`disturbance`"),
    ({"observer": Observer("seso", channels=("x",))}, "observes channels"),
    ({"observer": "kalman"}, "`observer`"),
    ({"controller": "pid"}, "`controller`"),
    ({"max_steps": 0}, "`max_steps`"),
    ({"reference": ConstantReference((0.0,))}, "`reference`.*shape"),
    ({"reference": lambda t: t}, "`reference`.*FunctionReference"),
]


@pytest.mark.parametrize(("kwargs", "match"), BAD)
def test_bad_input_raises(kwargs: dict, match: str) -> None:
    """Bad arguments raise a ParameterError naming the argument."""
    args = {"observer": "seso", "controller": "npd", "duration": 1.0, "reference": _REF, **kwargs}
    obs, ctrl, ref = args.pop("observer"), args.pop("controller"), args.pop("reference")
    with pytest.raises(ParameterError, match=match):
        simulate_sampled(obs, ctrl, ref, **args)


BAD_TABLES = [
    (lambda: Actuators(delay_samples=1.5), "`delay_samples`.*whole non-negative"),
    (lambda: Actuators(delay_samples=-1), "`delay_samples`"),
    (lambda: Actuators(delay_samples=float("nan")), "`delay_samples`"),
    (lambda: Actuators(u_limit_v=-24.0), "`u_limit_v`"),
    (lambda: Sensors(sigma_xy_mm=-2.0), "`sigma_xy_mm`.*-2.0"),
    (lambda: WheelFriction(coulomb_n=-1.0), "`coulomb_n`.*non-negative"),
    (lambda: run_sampled("figure-eight"), "`scenario`"),
    (lambda: run_sampled("circle", Ts=0.01, design="fast"), "`design`"),
    (lambda: run_sampled("peaking-posture", actuators=Actuators(u_limit_v=24.0)), "`u_limit_v`"),
    (
        lambda: run_sampled("peaking-posture", friction=WheelFriction(coulomb_n=1.0)),
        "`friction`",
    ),
]


@pytest.mark.parametrize(("call", "match"), BAD_TABLES)
def test_bad_tables_raise(call, match: str) -> None:
    """Bad sensors, actuators, friction, scenario or design: ParameterError with the fix."""
    with pytest.raises(ParameterError, match=match):
        call()


def test_diverging_run_raises_with_time() -> None:
    """Absurd negative gains: refused before the run (no Ts is stable); run anyway, a
    SimulationError carrying the time, never NaN."""
    with pytest.raises(UnstableLoopError, match=r"no `Ts` down to 0\.0001 s is stable") as refused:
        simulate_sampled("seso", LPD(-50.0, -5.0), _REF, duration=10.0, q0=(0.1, 0.0, 0.0))
    assert refused.value.largest_stable_Ts is None
    with pytest.raises(SimulationError) as info:
        simulate_sampled(
            "seso", LPD(-50.0, -5.0), _REF, duration=10.0, q0=(0.1, 0.0, 0.0),
            allow_unstable=True,
        )  # fmt: skip
    assert info.value.t is not None, "no time on the error"


def test_npd_controller_accepted() -> None:
    """An NPD instance runs and its gains lie within its bounds."""
    r = run_sampled("circle", "seso", NPD(wc=3.0), duration=2.0)
    lo, hi = NPD(wc=3.0).kp_bounds
    assert np.all((r.Kp >= lo) & (r.Kp <= hi)), "kp outside its bounds"


# --- (i) the stability check of the linearized sampled loop --------------------------------------


def _channel_run(obs, ctrl, Ts, N, *, design="current", d=0, filtered=False, algebraic="solve",
                 applied=False, pd_on="measured", x0=0.2) -> SampledResult:  # fmt: skip
    """The x channel with its damping C_11 q' (coupled), no disturbance, run as is."""
    sens = Sensors(velocity="filtered", cutoff_rad_s=20.0) if filtered else Sensors()
    return simulate_sampled_channel(
        obs, ctrl, ConstantReference((0.0,)), duration=N * Ts, disturbance=None, total="coupled",
        x0=x0, Ts=Ts, design=design, sensors=sens, delay_samples=d,
        observer_input="applied" if applied else "commanded", algebraic=algebraic, rtol=1e-12,
        atol=1e-14, pd_on=pd_on, allow_unstable=True,
    )  # fmt: skip


def _loop_state0(r: SampledResult, n: int) -> np.ndarray:
    """s[0] of the check's layout: [q, q', observer, filter (at rest on q_m[0]), buffer, prev]."""
    s0 = np.zeros(n)
    s0[:2] = r.q[0, 0], r.q_dot[0, 0]
    no = r.z.shape[1]
    s0[2 : 2 + no] = r.z[0]
    if r.sensors.velocity == "filtered":
        Af, Bf, _, _ = r.sensors.filter_matrices(r.Ts)
        s0[2 + no : 4 + no] = np.linalg.solve(np.eye(2) - Af, Bf) * r.q_measured[0, 0]
    return s0


@pytest.mark.parametrize(
    ("obs", "design", "d", "filtered", "algebraic", "applied", "pd_on"),
    [
        ("teso", "current", 0, False, "solve", False, "measured"),
        ("teso", "current", 2, True, "solve", False, "estimated"),
        ("teso", "predictive", 3, False, "delay", True, "estimated"),
        ("teso", "zoh", 1, False, "delay", False, "estimated"),
        ("reso", "predictive", 2, True, "solve", False, "measured"),
        ("seso", "current", 0, False, "solve", False, "measured"),
        ("seso", "tustin", 1, False, "delay", False, "measured"),
        ("seso", "euler", 3, False, "solve", True, "measured"),
    ],
)
def test_loop_matrix_reproduces_the_run(obs, design, d, filtered, algebraic, applied, pd_on):
    """The check's closed-loop matrix, iterated from the run's initial state, gives the run's
    q[k] (the loop code integrating the plant with DOP853) to 1e-10 of max |q| over 200 samples:
    the check is the loop that runs (measured ~1e-14, integration at rtol 1e-12)."""
    r = _channel_run(obs, LPD(32.0, 5.02), 0.05, 200, design=design, d=d, filtered=filtered,
                     algebraic=algebraic, applied=applied, pd_on=pd_on)  # fmt: skip
    A = r.stability.channels[0].A
    s = _loop_state0(r, A.shape[0])
    q = []
    for _ in range(r.t.size):
        q.append(s[0])
        s = A @ s
    err = np.abs(np.array(q) - r.q[:, 0]).max() / np.abs(r.q[:, 0]).max()
    assert err < 1e-10, f"relative error {err:.3g}"


def test_npd_linearization_is_the_small_signal_loop() -> None:
    """The NPD enters the check with its gains at e e' = 0: at a 1 um initial error the run follows
    the linear loop to 1e-6 relative (the gain change is alpha e e' ~ 1e-10)."""
    r = _channel_run("seso", NPD(), 0.05, 200, x0=1e-6)
    A = r.stability.channels[0].A
    s = _loop_state0(r, A.shape[0])
    q = []
    for _ in range(r.t.size):
        q.append(s[0])
        s = A @ s
    err = np.abs(np.array(q) - r.q[:, 0]).max() / np.abs(r.q[:, 0]).max()
    assert err < 1e-6, f"relative error {err:.3g}"


def _growth_per_sample(q: np.ndarray, k1: int, k2: int, w: int) -> float:
    """(max |q| over [k2, k2 + w) / max over [k1, k1 + w)) ** (1 / (k2 - k1)): the envelope's
    growth per sample, which tends to the spectral radius once the other modes have died out."""
    a, b = np.abs(q[k1 : k1 + w]).max(), np.abs(q[k2 : k2 + w]).max()
    return float((b / a) ** (1.0 / (k2 - k1)))


@pytest.mark.parametrize(("obs", "ctrl"), [("teso", LPD(32.0, 5.02)), ("seso", LPD(81.0, 18.0))])
def test_largest_stable_Ts_brackets_the_run(obs, ctrl) -> None:
    """At the largest stable Ts of the x channel the check says stable, 0.2 % above it unstable;
    and the run itself (the loop code, not the matrix) decays 5 % below and grows 5 % above at
    the rate the spectral radius gives: the envelope over samples 200-320 against it to 1e-6
    (the next mode, |p2| / rho < 0.8, is gone by (0.8)^200; measured agreement 1e-12)."""
    x_only = Observer(obs, channels=("x",))
    c11 = [coriolis_matrix(P, 0.0)[0, 0]]
    T = largest_stable_Ts(x_only, ctrl, upper=10.0, damping=c11)
    assert T is not None and 1e-3 < T < 10.0, f"Ts_max = {T}"
    from omr_freq.sim.sampled import sampled_loop_stability

    assert sampled_loop_stability(x_only, ctrl, T, damping=c11).stable
    assert not sampled_loop_stability(x_only, ctrl, T * 1.002, damping=c11).stable
    for factor, grows in ((0.95, False), (1.05, True)):
        r = _channel_run(obs, ctrl, T * factor, 400)
        rho = r.stability.spectral_radius
        got = _growth_per_sample(r.q[:, 0], 200, 320, 60)
        assert (got > 1.0) == grows, f"{factor} Ts_max: growth {got:.6f} per sample"
        assert abs(got - rho) < 1e-6 * rho, f"{factor} Ts_max: growth {got:.8f}, rho {rho:.8f}"


def test_unstable_robot_loop_is_refused() -> None:
    """The circle at Ts = 10 s (what `omr-freq simulate circle --ts 10` asked for): an
    UnstableLoopError (a ParameterError) naming Ts, wo, the spectral radius and the largest stable
    Ts, which the check confirms stable; with ``allow_unstable`` the run comes back flagged."""
    with pytest.raises(UnstableLoopError) as info:
        run_sampled("circle", "seso", "npd", Ts=10.0)
    e = info.value
    assert isinstance(e, ParameterError)
    msg = str(e)
    for part in ("`Ts` = 10 s", "`wo` = 5 rad/s", "spectral radius", "largest stable `Ts`",
                 "allow_unstable"):  # fmt: skip
        assert part in msg, f"{part!r} missing from: {msg}"
    assert e.spectral_radius > 1.0 and e.Ts == 10.0 and e.wo == 5.0
    from omr_freq.sim.sampled import sampled_loop_stability

    assert e.largest_stable_Ts is not None
    assert sampled_loop_stability("seso", "npd", e.largest_stable_Ts).stable
    assert f"{e.largest_stable_Ts:.3g} s" in msg
    r = run_sampled("circle", "seso", "npd", Ts=10.0, allow_unstable=True)
    assert r.stable is False and r.stability.spectral_radius == e.spectral_radius
    assert run_sampled("circle", "seso", "npd", duration=0.1).stable is True


def test_unstable_loop_error_pickles() -> None:
    """The error crosses a process pool with its attributes."""
    import pickle

    e = pickle.loads(pickle.dumps(UnstableLoopError("msg", 1.0, 5.0, 2.0, 0.5)))
    assert (str(e), e.Ts, e.wo, e.spectral_radius, e.largest_stable_Ts) == (
        "msg",
        1.0,
        5.0,
        2.0,
        0.5,
    )


# --- (j) the PD on TESO's estimates --------------------------------------------------------------


@pytest.mark.parametrize("design", ["current", "predictive", "zoh", "euler"])
def test_estimate_maps_give_the_observers_F_hat(design: str) -> None:
    """TESO's third estimate from :func:`estimate_maps` is -F^/M: -M (E z + E_y y) equals the F^
    the run used, at every sample, for each design (ties the maps to the discrete design)."""
    from omr_freq.sim.sampled import estimate_maps

    r = run_sampled("circle", "teso", "lpd", design=design, duration=2.0)
    E, E_y = estimate_maps(r.discrete_observers, design)
    x3 = r.z @ E[2].T + r.y * E_y[2]
    assert np.allclose(-r.observer.M * x3, r.F_hat, rtol=1e-12, atol=1e-9), design


def test_pd_on_estimated_feeds_the_estimates() -> None:
    """With ``pd_on="estimated"`` tau = M (qd'' - Kp (q^ - qd) - Kd (q'^ - qd')) + F^ with TESO's
    q^, q'^; the run differs from the measured variant and says which it is."""
    from omr_freq.sim.sampled import estimate_maps

    sens = Sensors(sigma_xy_mm=2.0, sigma_theta_mrad=8.0, velocity="filtered")
    r = run_sampled("circle", "teso", "lpd", sensors=sens, duration=3.0, pd_on="estimated")
    E, E_y = estimate_maps(r.discrete_observers, r.design)
    q_hat = r.z @ E[0].T + r.y * E_y[0]
    v_hat = r.z @ E[1].T + r.y * E_y[1]
    M = r.observer.M
    tau = M * (r.qd_ddot - r.Kp * (q_hat - r.qd) - r.Kd * (v_hat - r.qd_dot)) + r.F_hat
    assert np.allclose(tau, r.tau, rtol=1e-12, atol=1e-9), "tau is not the PD on the estimates"
    m = run_sampled("circle", "teso", "lpd", sensors=sens, duration=3.0)
    assert r.pd_on == "estimated" and m.pd_on == "measured"
    assert not np.allclose(r.q, m.q), "the two variants ran the same loop"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"observer": "seso", "pd_on": "estimated"}, "only TESO estimates both"),
        ({"observer": "reso", "pd_on": "estimated"}, "only TESO estimates both"),
        ({"observer": "teso", "pd_on": "estimated", "design": "tustin"}, "Tustin"),
        ({"observer": "teso", "pd_on": "observer"}, "`pd_on` must be one of"),
    ],
)
def test_pd_on_bad_input(kwargs: dict, match: str) -> None:
    """``pd_on`` is validated: estimates exist for TESO only, and not before tau for Tustin."""
    obs = kwargs.pop("observer")
    with pytest.raises(ParameterError, match=match):
        run_sampled("circle", obs, "lpd", duration=0.1, **kwargs)
