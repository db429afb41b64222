"""Tests of omr_freq.simulate (and the scenarios it runs): cross-checks before golden numbers.

(a) python-control nlsys/interconnect agrees with the engine on the circle; (b) linear x-channel
loops agree with their matrix-exponential solutions; (c) errors shrink with the tolerance; (d) the
realizable SESO obeys Eq. (12) for arbitrary initial errors; (f) divergence raises; (g) bad input.
"""

from __future__ import annotations

import math
from dataclasses import replace

import control as ct
import numpy as np
import pytest
import scipy.linalg

from omr_freq.controllers.pd import LPD, NPD, control_force
from omr_freq.errors import ParameterError, SimulationError
from omr_freq.models import robot as model
from omr_freq.observers.continuous import Observer
from omr_freq.params import OBSERVERS, RobotParams
from omr_freq.sim.control import closed_loop, initial_state
from omr_freq.sim.pack import affine_in_angle
from omr_freq.sim.wrappers import (
    AdditiveDisturbance,
    FunctionReference,
    FunctionSignal,
    SimulationResult,
    simulate,
    simulate_channel,
)
from omr_freq.studies.ren2020.scenarios import (
    SCENARIO_NAMES,
    CircleReference,
    ConstantReference,
    HeldGaussian,
    Sine,
    SquareReference,
    Step,
    run,
    run_scenario,
    scenario,
)

P = RobotParams()
WO = 5.0
#: Right-hand-side evaluations per DOP853 step (accepted or rejected).
_STAGES = 12


def _allowance(rtol: float, atol: float, scale: float, *runs: SimulationResult) -> float:
    """The error the solver's control allows, from the run's tolerances alone (no CPU in it).

    Each step's local error is held below atol + rtol |y| (|y| <= ``scale``); these loops are
    damped and do not amplify it, so a run's global error is at most n_steps (atol + rtol
    scale), n_steps = n_evaluations / 12; two runs of one problem differ by at most the sum.
    Rounding (which differs between CPUs: BLAS and vector-math paths) can change the step
    sequence, so two runs agree to this allowance, not to rounding.
    """
    steps = sum(r.n_evaluations for r in runs) / _STAGES
    return steps * (atol + rtol * scale)


@pytest.fixture(scope="module")
def circle_short() -> SimulationResult:
    """The first 3 s of the circle with SESO + NPD (tight tolerances)."""
    return run(replace(scenario("circle"), duration=3.0), "seso", "npd", rtol=1e-11, atol=1e-12)


@pytest.fixture(scope="module")
def square_seso_npd() -> SimulationResult:
    """The square with SESO + NPD (the cached scenario run)."""
    return run_scenario("square", "seso", "npd")


# --- the engine against model.py ---------------------------------------------------------------


def test_affine_angle_matrices_match_model() -> None:
    """B(theta) and B(theta)^-1 read off model.py as cos/sin/1 parts reproduce model.py."""
    Bc, Bs, B0 = affine_in_angle(model.input_matrix, P)
    Ic, Is, I0 = affine_in_angle(model.input_matrix_inv, P)
    for theta in np.linspace(-7.0, 7.0, 23):
        c, s = math.cos(theta), math.sin(theta)
        assert np.allclose(c * Bc + s * Bs + B0, model.input_matrix(P, theta), rtol=1e-13), (
            f"B at theta = {theta}"
        )
        assert np.allclose(c * Ic + s * Is + I0, model.input_matrix_inv(P, theta), rtol=1e-12), (
            f"B^-1 at theta = {theta}"
        )


def test_robot_rows_satisfy_eq1(circle_short: SimulationResult) -> None:
    """At every 100th sample: q'' = model.acceleration(q, q', u), F = C(theta') q', tau = B u."""
    r = circle_short
    for k in range(0, r.t.size, 100):
        acc = model.acceleration(P, r.q[k], r.q_dot[k], r.u[k])
        assert np.allclose(acc, r.q_ddot[k], rtol=1e-9, atol=1e-9), f"Eq. (1) at t = {r.t[k]}"
        C = model.coriolis_matrix(P, r.q_dot[k, 2])
        assert np.allclose(r.F[k], C @ r.q_dot[k], rtol=1e-12, atol=1e-12), f"F at {r.t[k]}"
        tau = model.forces_from_voltages(P, r.q[k, 2], r.u[k])
        assert np.allclose(tau, r.tau[k], rtol=1e-10, atol=1e-10), f"tau = B u at {r.t[k]}"
        ctrl_tau, _, _ = control_force(
            NPD(), P.M_diag, r.e[k], r.e_dot[k], r.qd_ddot[k], r.F_hat[k]
        )
        assert np.allclose(ctrl_tau, r.tau[k], rtol=1e-12), f"law (11) at {r.t[k]}"


def test_F_dot_is_the_derivative_of_F(circle_short: SimulationResult) -> None:
    """F_dot agrees with a central difference of F on the output grid (O(dt^2))."""
    r = circle_short
    dt = r.t[2] - r.t[0]
    fd = (r.F[2:] - r.F[:-2]) / dt
    err = np.abs(fd - r.F_dot[1:-1]).max()
    scale = np.abs(r.F_dot).max()
    assert err < 1e-4 * scale, f"F_dot vs central difference: {err:.3g} (scale {scale:.3g})"


# --- (b) linear cases against the matrix exponential ------------------------------------------


def _linear_loop(obs: Observer, Kp: float, Kd: float, c: float) -> tuple[np.ndarray, np.ndarray]:
    """x-channel closed loop w = [x, v, z] with xd = 0: w' = Acl w + b d, F = c v + d."""
    m = obs.matrices
    n = obs.n_states
    M = obs.M[0]
    Sy = np.zeros(2 + n)
    Sy[0 if obs.name == "teso" else 1] = 1.0
    K = np.zeros(2 + n)  # tau = K w
    K[0], K[1] = -M * Kp, -M * Kd
    K[2:] = m["C"][0]
    K = K + m["D_y"][0] * Sy
    Acl = np.zeros((2 + n, 2 + n))
    Acl[0, 1] = 1.0
    Acl[1] = K / M
    Acl[1, 1] -= c / M
    Acl[2:, 2:] = m["A"]
    Acl[2:] += np.outer(m["B_y"][:, 0], Sy) + np.outer(m["B_tau"][:, 0], K)
    b = np.zeros(2 + n)
    b[1] = -1.0 / M
    return Acl, b


@pytest.mark.parametrize("name", OBSERVERS)
@pytest.mark.parametrize("case", ["peaking-posture", "peaking-velocity"])
def test_step_case_matches_expm(name: str, case: str) -> None:
    """Figs. 6-7 loops are linear (F = 10 N constant): the engine equals expm to the error its
    tolerances allow (measured 3e-10 against an allowance of about 5e-8)."""
    sc = scenario(case)
    r = run_scenario(case, name, "lpd")
    obs = r.observer
    Acl, b = _linear_loop(obs, sc.lpd.Kp, sc.lpd.Kd, 0.0)
    n = Acl.shape[0]
    Aug = np.zeros((n + 1, n + 1))
    Aug[:n, :n], Aug[:n, n] = Acl, b
    y0 = np.array(sc.q0) if name == "teso" else np.array(sc.q_dot0)
    w0 = np.concatenate([sc.q0, sc.q_dot0, obs.initial_state(y0), [10.0]])
    idx = np.arange(0, r.t.size, 250)
    exact = np.array([scipy.linalg.expm(Aug * r.t[k]) @ w0 for k in idx])
    sim = np.column_stack([r.q[idx, 0], r.q_dot[idx, 0], r.z[idx]])
    err = np.abs(sim - exact[:, :n]).max(axis=0)
    bound = _allowance(1e-9, 1e-10, float(np.abs(exact[:, :n]).max()), r)  # the run's rtol/atol
    assert err[0] < bound, f"{case}/{name}: x differs from expm by {err[0]:.3g} m > {bound:.2g}"
    assert err.max() < bound, f"{case}/{name}: state differs from expm by {err.max():.3g}"


@pytest.mark.parametrize("name", ["teso", "seso"])
def test_stochastic_case_matches_zoh(name: str) -> None:
    """Fig. 9 with LPD is linear with a held input: exact zero-order-hold recursion to 1e-8."""
    sc = scenario("stochastic")
    r = run_scenario("stochastic", name, "lpd")
    obs = r.observer
    c = model.coriolis_matrix(P, 0.0)[0, 0]
    Acl, b = _linear_loop(obs, sc.lpd.Kp, sc.lpd.Kd, c)
    dist = sc.disturbance
    assert isinstance(dist, HeldGaussian)
    n = Acl.shape[0]
    Aug = np.zeros((n + 1, n + 1))
    Aug[:n, :n], Aug[:n, n] = Acl, b
    Phi = scipy.linalg.expm(Aug * dist.hold)
    w = np.concatenate([sc.q0, sc.q_dot0, obs.initial_state(np.array(sc.q_dot0))])
    worst = 0.0
    for k, d_k in enumerate(dist.samples):
        w = (Phi @ np.concatenate([w, [d_k]]))[:n]
        i = min(np.searchsorted(r.t, (k + 1) * dist.hold - 1e-12), r.t.size - 1)
        sim = np.concatenate([[r.q[i, 0], r.q_dot[i, 0]], r.z[i]])
        worst = max(worst, float(np.abs(sim - w).max() / max(1.0, np.abs(w).max())))
    assert worst < 1e-8, f"{name}: stochastic loop differs from the ZOH recursion by {worst:.3g}"
    F_expected = c * r.q_dot[:, 0] + dist(r.t)
    # Left limits at the hold instants use the previous sample; compare away from them.
    inside = np.abs(r.t / dist.hold - np.round(r.t / dist.hold)) > 1e-6
    assert np.allclose(r.F[inside, 0], F_expected[inside], rtol=1e-12), "F = C11 x' + d_x"


# --- (d) the realizable SESO obeys Eq. (12) ---------------------------------------------------


def test_seso_error_dynamics_analytic() -> None:
    """With arbitrary initial posture, velocity and disturbance estimation errors, the simulated
    SESO errors equal the solution of x~1' = x~2 - wo x~1, x~2' = -wo x~2 - F'/M (Eq. 12)."""
    F = Sine(3.0, 2.0, phase=0.0, offset=1.0)  # F' = 6 cos 2t
    obs = Observer("seso", WO, channels=("x",), q_hat0=-0.4, q_dot_hat0=-0.3, F_hat0=4.0)
    r = simulate_channel(
        obs, LPD(81.0, 18.0), ConstantReference((0.0,)), duration=6.0, disturbance=F,
        x0=0.1, x_dot0=0.5, rtol=1e-11, atol=1e-12,
    )  # fmt: skip
    M = obs.M[0]
    xt0 = np.array([0.5 - (-0.3), (-1.0 + 4.0) / M])  # x~1(0), x~2(0) = -F(0)/M + F_hat0/M
    # Exact: augment with the oscillator [cos 2t, sin 2t].
    A = np.array(
        [
            [-WO, 1.0, 0.0, 0.0],
            [0.0, -WO, -6.0 / M, 0.0],
            [0.0, 0.0, 0.0, -2.0],
            [0.0, 0.0, 2.0, 0.0],
        ]
    )
    w0 = np.concatenate([xt0, [1.0, 0.0]])
    idx = np.arange(0, r.t.size, 200)
    exact = np.array([scipy.linalg.expm(A * r.t[k]) @ w0 for k in idx])[:, :2]
    sim = r.x_tilde[:, idx, 0].T
    err = np.abs(sim - exact).max(axis=0)
    bound = _allowance(1e-11, 1e-12, float(np.abs(r.z).max()), r)
    assert err[0] < bound, f"x~1 differs from Eq. (12) by {err[0]:.3g} m/s > {bound:.2g}"
    assert err[1] < bound, f"x~2 differs from Eq. (12) by {err[1]:.3g} m/s^2 > {bound:.2g}"
    # The estimation error of F is M x~2 and does not depend on the velocity error at all.
    assert np.allclose(r.e_f[:, 0], M * r.x_tilde[1, :, 0], rtol=1e-9, atol=1e-9), "e_f = M x~2"


def test_seso_error_dynamics_on_robot(circle_short: SimulationResult) -> None:
    """On the nonlinear robot, x~2' + wo x~2 + F'/M = 0 along the run: the residual of central
    differences is second order in the output step (halving dt divides it by 4)."""

    def residual(r: SimulationResult) -> np.ndarray:
        x1, x2 = r.x_tilde
        dt = r.t[2] - r.t[0]
        res2 = (x2[2:] - x2[:-2]) / dt + WO * x2[1:-1] + r.F_dot[1:-1] / P.M_diag
        res1 = (x1[2:] - x1[:-2]) / dt - x2[1:-1] + WO * x1[1:-1]
        return np.array([np.abs(res1).max(), np.abs(res2).max()])

    coarse = residual(circle_short)
    fine_run = run(
        replace(scenario("circle"), duration=3.0, dt_output=5e-4), "seso", "npd",
        rtol=1e-11, atol=1e-12,
    )  # fmt: skip
    fine = residual(fine_run)
    ratio = coarse / fine
    assert np.all((ratio > 3.5) & (ratio < 4.5)), f"residual not O(dt^2): ratios {ratio}"
    scale = np.abs(circle_short.F_dot / P.M_diag).max()
    assert fine[1] < 1e-4 * scale, f"Eq. (12) residual {fine[1]:.3g} vs max |F'/M| {scale:.3g}"


# --- (c) convergence as the tolerance shrinks -------------------------------------------------


def test_convergence_with_tolerance() -> None:
    """The error against a 1e-12 reference shrinks with rtol and is below 1e-8 m at 1e-10."""
    sc = replace(scenario("circle"), duration=3.0, dt_output=0.01)
    ref = run(sc, "teso", "npd", rtol=1e-12, atol=1e-14)
    errors = []
    for rtol in (1e-5, 1e-7, 1e-10):
        r = run(sc, "teso", "npd", rtol=rtol, atol=rtol * 1e-2)
        errors.append(float(np.abs(r.q - ref.q).max()))
    assert errors[0] > errors[1] > errors[2], f"errors do not shrink with rtol: {errors}"
    assert errors[2] < 1e-8, f"error at rtol = 1e-10 is {errors[2]:.3g} m"


# --- (a) python-control reference path --------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "ctrl", "duration"), [("seso", NPD(), 30.0), ("teso", LPD(32.0, 5.02), 5.0)]
)
def test_python_control_agrees_on_circle(name: str, ctrl: object, duration: float) -> None:
    """The same loop assembled from python-control blocks and integrated by
    input_output_response agrees with the engine: max |q| difference <= 1e-9 m."""
    sc = replace(scenario("circle"), duration=duration, dt_output=0.01)
    ours = run(sc, name, ctrl, rtol=1e-11, atol=1e-12)
    obs = ours.observer
    loop = closed_loop(obs, ctrl, CircleReference())
    x0 = initial_state(obs, sc.q0, sc.q_dot0)
    resp = ct.input_output_response(
        loop, ours.t, 0.0, x0, solve_ivp_method="DOP853",
        solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-12},
    )  # fmt: skip
    dq = np.abs(resp.outputs[:3].T - ours.q).max()
    dF = np.abs(resp.outputs[3:].T - ours.F_hat).max()
    assert dq < 1e-9, f"{name}: python-control and the engine differ by {dq:.3g} m"
    assert dF < 1e-6, f"{name}: F^ differs by {dF:.3g} N"


# --- corners -----------------------------------------------------------------------------------


def test_square_corners_hit_exactly(square_seso_npd: SimulationResult) -> None:
    """Each corner is a restart: it appears twice in t; q and e are continuous there, e' jumps
    by exactly minus the jump of the reference velocity."""
    r = square_seso_npd
    assert r.breakpoints == (10.0, 20.0, 30.0), f"corners: {r.breakpoints}"
    ref = SquareReference()
    for tc in r.breakpoints:
        k = np.flatnonzero(r.t == tc)
        assert k.size == 2, f"corner {tc} appears {k.size} times"
        left, right = k
        assert np.array_equal(r.q[left], r.q[right]), f"q continuous at {tc}"
        jump = ref(tc, tc + 1e-3)[1] - ref(tc, tc - 1e-3)[1]
        assert np.allclose(r.qd_dot[right] - r.qd_dot[left], jump, atol=1e-15), f"qd' at {tc}"
        assert np.allclose(r.e_dot[right] - r.e_dot[left], -jump, atol=1e-12), f"e' at {tc}"
        assert np.allclose(r.e[right], r.e[left], atol=1e-15), f"e continuous at {tc}"


def test_square_reference_pieces() -> None:
    """Eqs. (38)-(40) at a few points, with left and right limits at a corner."""
    ref = SquareReference()
    qd, qd_dot, _ = ref(5.0)
    assert np.allclose(qd, [0.5, 0.0, 0.0]) and np.allclose(qd_dot, [0.1, 0.0, 0.0]), "side 1"
    qd, qd_dot, _ = ref(15.0)
    assert np.allclose(qd, [1.0, 0.5, math.pi / 2]), "side 2 (turning)"
    qd, _, _ = ref(25.0)
    assert np.allclose(qd, [0.5, 1.0, math.pi]), "side 3"
    qd, _, _ = ref(35.0)
    assert np.allclose(qd, [0.0, 0.5, 1.5 * math.pi]), "side 4"
    _, left, _ = ref(10.0, piece_time=9.0)
    _, right, _ = ref(10.0, piece_time=11.0)
    assert np.allclose(left, [0.1, 0, 0]) and np.allclose(right, [0, 0.1, math.pi / 10]), "limits"
    vec = ref(np.array([5.0, 15.0]))[0]
    assert vec.shape == (3, 2) and np.allclose(vec[:, 1], [1.0, 0.5, math.pi / 2]), "vectorized"


# --- (f) divergence and failures raise --------------------------------------------------------


def test_divergence_raises() -> None:
    """Absurd gains (Kp = -1e6) raise SimulationError with a time, never return NaNs."""
    with pytest.raises(SimulationError, match="diverged") as info:
        run_scenario("circle", "seso", LPD(-1e6, 18.0))
    assert info.value.t is not None and 0.0 <= info.value.t < 1.0, f"time: {info.value.t}"
    with pytest.raises(SimulationError, match="diverged"):
        run_scenario("sinusoid", "teso", LPD(-1e6, 18.0))


def test_nan_disturbance_raises() -> None:
    """A disturbance that turns NaN is reported with the time it happened."""
    bad = FunctionSignal(lambda t: math.nan if t > 0.5 else 0.0)
    with pytest.raises(SimulationError, match="non-finite") as info:
        simulate_channel("seso", "lpd", ConstantReference((0.0,)), duration=1.0, disturbance=bad)
    assert info.value.t is not None and info.value.t >= 0.5, f"time: {info.value.t}"


def test_evaluation_budget_raises() -> None:
    """A run needing more evaluations than allowed fails loudly."""
    with pytest.raises(SimulationError, match="max_evaluations"):
        simulate("seso", "npd", CircleReference(), duration=5.0, max_evaluations=50)


# --- determinism, adapters, options -----------------------------------------------------------


def test_stochastic_is_seeded() -> None:
    """Same seed, same run; another seed, another disturbance; the samples are pre-drawn."""
    sc = scenario("stochastic")
    short = replace(sc, duration=1.0, disturbance=replace(sc.disturbance, duration=1.0))
    a = run(short, "seso", "lpd", seed=3)
    b = run(short, "seso", "lpd", seed=3)
    c = run(short, "seso", "lpd", seed=4)
    assert a is not b and np.array_equal(a.F, b.F) and np.array_equal(a.q, b.q), "seed reproduces"
    assert not np.allclose(a.F, c.F), "another seed differs"
    full = run_scenario("stochastic", "seso", "lpd", seed=3)
    first = full.t <= 1.0
    assert np.array_equal(full.F[first][: a.t.size], a.F), "run_scenario passes the seed on"
    d = HeldGaussian(5.0, 2.0, seed=3)
    assert d.samples.size == 1000 and d.samples is d.samples, "1000 held samples, drawn once"
    assert np.allclose(d.samples.mean(), 5.0, atol=0.2), f"mean {d.samples.mean():.3f}"


def test_method_independence_of_sampled_disturbance() -> None:
    """The held disturbance is a function of time: two integrators agree to their tolerance."""
    sc = replace(scenario("stochastic"), duration=1.0)
    a = run(sc, "seso", "npd", rtol=1e-10, atol=1e-12)
    dist = sc.disturbance
    b = simulate_channel(
        "seso", NPD(), sc.reference, duration=1.0, disturbance=dist, total="coupled",
        method="RK45", rtol=1e-10, atol=1e-12,
    )  # fmt: skip
    assert np.abs(a.q - b.q).max() < 1e-9, "DOP853 and RK45 agree on the sampled disturbance"


def test_function_reference_matches_circle() -> None:
    """A FunctionReference built from plain functions gives the same run as CircleReference."""
    circ = CircleReference()
    fref = FunctionReference(lambda t: circ(t)[0], lambda t: circ(t)[1], lambda t: circ(t)[2])
    a = simulate("seso", "npd", circ, duration=1.0, q0=(0.8, 0, 0), dt_output=0.01)
    b = simulate("seso", "npd", fref, duration=1.0, q0=(0.8, 0, 0), dt_output=0.01)
    bound = _allowance(1e-9, 1e-10, float(np.abs(a.q).max()), a, b)  # the default tolerances
    assert np.abs(a.q - b.q).max() < bound, "adapter changes nothing beyond integration error"
    assert b.qd.shape == (101, 3), "vectorized evaluation of a FunctionReference"


def test_function_adapters_with_breakpoints() -> None:
    """Plain right-continuous piecewise functions, given their breakpoints, reproduce the square
    and a step exactly: the segment end gets the left limit (one ulp inside the piece)."""
    sq = SquareReference()
    fref = FunctionReference(
        lambda t: sq(t)[0], lambda t: sq(t)[1], lambda t: sq(t)[2], breakpoints=sq.breakpoints
    )
    tight = {"rtol": 1e-11, "atol": 1e-12, "dt_output": 0.01}
    a = simulate("seso", "npd", sq, duration=25.0, **tight)
    b = simulate("seso", "npd", fref, duration=25.0, **tight)
    # The two differ by an ulp at the corners, then by integration error: measured 3.5e-14 m on
    # one CPU and 8.9e-11 m on another, against an allowance of about 3e-8 m.
    dq = np.abs(a.q - b.q).max()
    bound = _allowance(tight["rtol"], tight["atol"], float(np.abs(a.q).max()), a, b)
    assert dq < bound, f"square via functions: {dq:.3g} m > {bound:.2g} m"
    step = Step(10.0, t0=0.5)
    fsig = FunctionSignal(lambda t: 10.0 if t >= 0.5 else 0.0, breakpoints=(0.5,))
    ref = ConstantReference((0.0,))
    c = simulate_channel("teso", "lpd", ref, duration=1.0, disturbance=step, dt_output=0.01)
    d = simulate_channel("teso", "lpd", ref, duration=1.0, disturbance=fsig, dt_output=0.01)
    bound = _allowance(1e-9, 1e-10, float(np.abs(c.z).max()), c, d)  # the default tolerances
    assert np.abs(c.z - d.z).max() < bound, "step via a function"
    assert np.allclose(d.F_dot, 0.0, atol=1e-6), "the difference quotient stays inside a piece"


def test_robot_disturbance_enters_F() -> None:
    """A step d_x on the robot is part of F and is estimated (SESO, 3 s)."""
    dist = AdditiveDisturbance(x=Step(20.0, t0=0.5))
    r = simulate("seso", "lpd-exp", CircleReference(), duration=3.0, q0=(0.8, 0, 0),
                 disturbance=dist, dt_output=0.01)  # fmt: skip
    assert r.breakpoints == (0.5,), "the step instant is a restart"
    C_q = np.einsum("nij,nj->ni", np.array([model.coriolis_matrix(P, w) for w in r.q_dot[:, 2]]),
                    r.q_dot)  # fmt: skip
    d = r.F - C_q
    assert np.allclose(d[r.t > 0.5, 0], 20.0) and np.allclose(d[r.t < 0.5, 0], 0.0), "d_x in F"
    # Against the undisturbed run: e_f jumps by -20 N at the step, then the difference decays
    # (SESO: like 20 exp(-wo t) plus the small change of the trajectory).
    base = simulate("seso", "lpd-exp", CircleReference(), duration=3.0, q0=(0.8, 0, 0),
                    dt_output=0.01)  # fmt: skip
    diff = r.e_f[:, 0] - np.interp(r.t, base.t, base.e_f[:, 0])  # same grid, 0.5 s twice
    right_after = np.flatnonzero(r.t == 0.5)[1]
    assert diff[right_after] == pytest.approx(-20.0, abs=1e-9), "e_f jumps with the step"
    # Measured: 0.17 N left at 3 s, from the changed trajectory (F = C q' + d moves with q').
    assert abs(diff[-1]) < 0.5, f"the step is estimated: residual {diff[-1]:.3g} N at 3 s"


def test_voltage_limit() -> None:
    """u_limit saturates each wheel voltage and the observer sees the applied force."""
    free = run_scenario("circle", "teso", "lpd")
    lim = 3.0
    sat = run(scenario("circle"), "teso", "lpd", u_limit=lim)
    assert np.abs(free.u).max() > lim, "the free run exceeds the limit"
    assert np.abs(sat.u).max() <= lim + 1e-12, f"saturated |u| = {np.abs(sat.u).max()}"
    tau = np.array([model.forces_from_voltages(P, th, u) for th, u in
                    zip(sat.q[::500, 2], sat.u[::500], strict=True)])  # fmt: skip
    assert np.allclose(tau, sat.tau[::500], rtol=1e-10, atol=1e-10), "tau = B sat(u)"


def test_result_is_read_only_and_plots() -> None:
    """Arrays cannot be modified; plot() draws four rows (an OverviewPlot, .figure its Figure)."""
    r = run_scenario("peaking-posture", "teso", "lpd")
    with pytest.raises(ValueError, match="read-only"):
        r.q[0, 0] = 1.0
    p = r.plot()
    assert len(p.axes) == 4 and all(a.get_figure() is p.figure for a in p.axes), p.axes
    assert len(p.axes[1].get_lines()) == 2, "F and F^ in the second axes"
    assert r.u is None and p.axes[3].get_ylabel() == r"$\tau_x$ (N)", "a channel run plots tau"
    p_robot = run_scenario("circle", "seso", "npd").plot(channel="x")
    assert len(p_robot.axes[3].get_lines()) == 3, "three wheel voltages"


def test_scenarios_registered() -> None:
    """The six contract names, each runnable with its defaults."""
    assert SCENARIO_NAMES == (
        "peaking-posture", "peaking-velocity", "sinusoid", "stochastic", "circle", "square",
    ), f"names: {SCENARIO_NAMES}"  # fmt: skip
    assert scenario("circle").lpd == LPD(32.0, 5.02), "experiment LPD on the circle"
    assert scenario("sinusoid").lpd == LPD(81.0, 18.0), "Sec. 4 LPD on the sinusoid"
    r = run_scenario("square")
    assert r.observer.name == "seso" and r.controller == NPD(), "square defaults: SESO + NPD"
    assert r.duration == 40.0 and r.label == "square", "square lasts 40 s"


# --- (g) bad input -----------------------------------------------------------------------------

_REF1 = ConstantReference((0.0,))
_REF3 = CircleReference()

BAD_SIMULATE = [
    ({"duration": -1.0}, "`duration` must be a positive"),
    ({"duration": float("nan")}, "`duration` must be a positive"),
    ({"q0": (np.nan, 0.0, 0.0)}, "`q0` must be finite"),
    ({"q0": (0.0, 0.0)}, r"`q0` must have shape \(3,\)"),
    ({"q_dot0": "still"}, "`q_dot0` must"),
    ({"observer": "xeso"}, "`observer` must be one of"),
    ({"observer": 5}, "`observer` must be an Observer"),
    ({"observer": Observer("seso", channels=("x",))}, "observes channels"),
    ({"controller": "pid"}, "`controller` must be one of"),
    ({"method": "euler"}, "`method` must be one of"),
    ({"dt_output": 10.0}, "`dt_output`"),
    ({"rtol": 0.0}, "`rtol` must be a positive"),
    ({"u_limit": -24.0}, "`u_limit` must be a positive"),
    ({"reference": lambda t: t}, "`reference` must be a Reference"),
    ({"reference": ConstantReference((0.0,))}, r"qd with shape \(3,\)"),
    ({"disturbance": lambda t, q, v: q}, "`disturbance` must be an AdditiveDisturbance"),
    ({"robot": "paper"}, "`robot` must be a RobotParams"),
    ({"max_evaluations": 1.5}, "`max_evaluations` must be a positive integer"),
]


@pytest.mark.parametrize(("kwargs", "match"), BAD_SIMULATE)
def test_simulate_bad_input(kwargs: dict, match: str) -> None:
    """simulate refuses bad input with ParameterError naming the argument."""
    args = {"observer": "seso", "controller": "npd", "reference": _REF3, "duration": 1.0}
    args.update(kwargs)
    with pytest.raises(ParameterError, match=match):
        simulate(args.pop("observer"), args.pop("controller"), args.pop("reference"), **args)


BAD_CHANNEL = [
    ({"channel": "z"}, "`channel` must be one of"),
    ({"total": "both"}, "`total` must be one of"),
    ({"x0": math.inf}, "`x0` must be finite"),
    ({"disturbance": 10.0}, "`disturbance` must be a Signal"),
    ({"reference": _REF3}, r"qd with shape \(1,\)"),
    ({"observer": Observer("seso")}, "observes channels"),
]


@pytest.mark.parametrize(("kwargs", "match"), BAD_CHANNEL)
def test_simulate_channel_bad_input(kwargs: dict, match: str) -> None:
    """simulate_channel refuses bad input with ParameterError naming the argument."""
    args = {"observer": "seso", "controller": "lpd", "reference": _REF1, "duration": 1.0,
            "disturbance": Step(10.0)}  # fmt: skip
    args.update(kwargs)
    with pytest.raises(ParameterError, match=match):
        simulate_channel(
            args.pop("observer"), args.pop("controller"), args.pop("reference"), **args
        )


BAD_SCENARIO = [
    ({"name": "triangle"}, "`scenario` must be one of"),
    ({"name": "circle", "observer": "eso"}, "`observer` must be one of"),
    ({"name": "circle", "controller": "pd"}, "`controller` must be one of"),
    ({"name": "stochastic", "seed": "zero"}, "`seed` must be an integer"),
]


@pytest.mark.parametrize(("kwargs", "match"), BAD_SCENARIO)
def test_run_scenario_bad_input(kwargs: dict, match: str) -> None:
    """run_scenario refuses unknown names and bad seeds."""
    with pytest.raises(ParameterError, match=match):
        run_scenario(**kwargs)


def test_signal_and_scenario_validation() -> None:
    """Signals and scenarios validate their fields."""
    with pytest.raises(ParameterError, match="`hold` must be a positive"):
        HeldGaussian(5.0, 2.0, hold=0.0)
    with pytest.raises(ParameterError, match="`amplitude` must be a finite"):
        Sine(float("nan"))
    with pytest.raises(ParameterError, match="`q0` must be 3 finite"):
        replace(scenario("circle"), q0=(0.0,))
    with pytest.raises(ParameterError, match="`breakpoints` must be strictly increasing"):
        FunctionSignal(lambda t: 0.0, breakpoints=(2.0, 1.0))
    with pytest.raises(ParameterError, match="`u_limit` applies to robot scenarios only"):
        run(scenario("sinusoid"), u_limit=24.0)
