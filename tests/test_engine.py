"""Tests of omr_freq.engine: the compiled loop held against simulate.py (solve_ivp), against the
python-control interconnect of the same blocks, and against exact linear solutions.

Tolerances are what was measured, with margin: at equal tolerances the engine takes the same
DOP853 steps as solve_ivp (same tableau, initial step and controller), so the two agree to
rounding (measured 6e-15 m on the circle).
"""

from __future__ import annotations

import math
from dataclasses import replace

import control as ct
import numpy as np
import pytest
import scipy.linalg

from omr_freq import engine, model
from omr_freq.controllers import LPD, NPD
from omr_freq.errors import ParameterError, SimulationError
from omr_freq.interconnect import closed_loop
from omr_freq.metrics import tracking_indices
from omr_freq.observers import Observer
from omr_freq.params import OBSERVERS, RobotParams
from omr_freq.scenarios import CircleReference, ConstantReference, Sine, Step, run, scenario
from omr_freq.simulate import (
    AdditiveDisturbance,
    FunctionReference,
    FunctionSignal,
    SimulationResult,
    simulate,
)

P = RobotParams()
FIELDS = (
    "t",
    "q",
    "q_dot",
    "q_ddot",
    "qd",
    "qd_dot",
    "qd_ddot",
    "e",
    "e_dot",
    "F",
    "F_dot",
    "F_hat",
    "tau",
    "Kp",
    "Kd",
    "z",
)


def _assert_same(a: object, b: SimulationResult, tol: float, what: str) -> None:
    """Same grid; every field within ``tol`` of simulate.py's, relative to max(1, max |field|).

    Where a rounding-level difference flips one accept/reject decision the two step sequences
    part and agree to the solver tolerance only (measured 1e-7 m on the square at rtol 1e-9).
    """
    assert np.array_equal(a.t, b.t), f"{what}: the output grids differ"
    for f in FIELDS[1:]:
        x, y = getattr(a, f), getattr(b, f)
        assert x.shape == y.shape, f"{what}: {f} shape {x.shape} vs {y.shape}"
        scale = max(1.0, float(np.abs(y).max()))
        err = float(np.abs(x - y).max()) / scale
        assert err < tol, f"{what}: {f} differs by {err:.3g} (relative)"


# --- against simulate.py -------------------------------------------------------------------------


@pytest.mark.parametrize("name", OBSERVERS)
def test_circle_matches_simulate(name: str) -> None:
    """Robot on the circle (5 s, NPD): same steps as solve_ivp, same outputs to rounding."""
    sc = replace(scenario("circle"), duration=5.0, dt_output=0.01)
    ours = engine.run(sc, name, "npd")
    ref = run(sc, name, "npd")
    # Same tableau and controller: the same steps here (solve_ivp also builds a dense output for
    # a first step holding only t = 0: 3 more evaluations).
    assert 0 <= ref.n_evaluations - ours.n_evaluations <= 3, (
        f"{name}: {ours.n_evaluations} evaluations vs solve_ivp's {ref.n_evaluations}"
    )
    # Same steps: rounding only (measured 3e-12 relative, on F_dot).
    _assert_same(ours, ref, 1e-10, name)
    assert np.allclose(ours.u, ref.u, rtol=0, atol=1e-10), f"{name}: wheel voltages"


def test_square_corners_match_simulate() -> None:
    """The square (25 s, two corners, TESO + LPD): restarts at the same breakpoints."""
    sc = replace(scenario("square"), duration=25.0, dt_output=0.01)
    ours = engine.run(sc, "teso", "lpd", rtol=1e-11, atol=1e-12)
    ref = run(sc, "teso", "lpd", rtol=1e-11, atol=1e-12)
    assert ours.breakpoints == ref.breakpoints == (10.0, 20.0), f"corners {ours.breakpoints}"
    _assert_same(ours, ref, 1e-6, "square")
    k = np.flatnonzero(ours.t == 10.0)
    assert k.size == 2 and np.array_equal(ours.q[k[0]], ours.q[k[1]]), "corner twice, q continuous"


@pytest.mark.parametrize(
    ("case", "name", "ctrl", "duration"),
    [
        ("peaking-posture", "teso", "lpd", 5.0),
        ("peaking-velocity", "reso", "npd", 5.0),
        ("sinusoid", "seso", "lpd", 10.0),
        ("stochastic", "seso", "npd", 1.0),
    ],
)
def test_channel_scenarios_match_simulate(case: str, name: str, ctrl: str, duration: float) -> None:
    """x-channel scenarios: step, sine and held Gaussian (coupled F) disturbances."""
    sc = replace(scenario(case), duration=duration, dt_output=0.01)
    ours = engine.run(sc, name, ctrl)
    ref = run(sc, name, ctrl)
    assert ours.u is None and ours.channels == ("x",), "a channel run has no wheels"
    _assert_same(ours, ref, 1e-6, case)


def test_robot_disturbance_and_mismatched_plant_match_simulate() -> None:
    """A sine and a step on the robot, a heavier robot than the observer assumes."""
    heavy = replace(P, m=23.0, Iv=0.8)
    dist = AdditiveDisturbance(x=Sine(5.0, 2.0), theta=Step(0.5, t0=1.0))
    kw = dict(duration=3.0, q0=(0.8, 0.0, 0.0), disturbance=dist, dt_output=0.01)
    obs = Observer("seso", params=P)
    ours = engine.simulate(obs, NPD(), CircleReference(), robot=heavy, **kw)
    ref = simulate(obs, NPD(), CircleReference(), robot=heavy, **kw)
    assert ours.breakpoints == (1.0,), f"the step is a breakpoint: {ours.breakpoints}"
    _assert_same(ours, ref, 1e-6, "disturbed, mismatched")


def test_voltage_limit_matches_simulate() -> None:
    """Saturated wheel voltages (3 V) as in simulate.py: tau = B sat(B^-1 tau)."""
    sc = replace(scenario("circle"), duration=3.0, dt_output=0.01)
    ours = engine.run(sc, "teso", "lpd", u_limit=3.0)
    ref = run(sc, "teso", "lpd", u_limit=3.0)
    _assert_same(ours, ref, 1e-6, "saturated")
    assert np.abs(ours.u).max() <= 3.0 + 1e-12, f"|u| = {np.abs(ours.u).max()}"


# --- against python-control --------------------------------------------------------------------


def test_python_control_interconnect_agrees() -> None:
    """2 s of the circle, SESO + NPD, from python-control's input_output_response: <= 1e-9 m."""
    sc = replace(scenario("circle"), duration=2.0, dt_output=0.01)
    ours = engine.run(sc, "seso", "npd", rtol=1e-11, atol=1e-12)
    loop = closed_loop(ours.observer, NPD(), CircleReference())
    resp = ct.input_output_response(
        loop,
        ours.t,
        0.0,
        ours.states[0],
        solve_ivp_method="DOP853",
        solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-12},
    )
    dq = float(np.abs(resp.outputs[:3].T - ours.q).max())
    dF = float(np.abs(resp.outputs[3:].T - ours.F_hat).max())
    assert dq < 1e-9, f"python-control and the engine differ by {dq:.3g} m"
    assert dF < 1e-6, f"F^ differs by {dF:.3g} N"


# --- against exact solutions -------------------------------------------------------------------


def _closed_loop(obs: Observer, Kp: float, Kd: float) -> tuple[np.ndarray, np.ndarray]:
    """x channel, xd = 0, F = f constant: w = [x, v, z], w' = A w + b f (tau = K w)."""
    m = obs.matrices
    n = obs.n_states
    M = float(obs.M[0])
    sy = np.zeros(2 + n)
    sy[0 if obs.name == "teso" else 1] = 1.0
    K = np.zeros(2 + n)
    K[0], K[1], K[2:] = -M * Kp, -M * Kd, m["C"][0]
    K = K + m["D_y"][0] * sy
    A = np.zeros((2 + n, 2 + n))
    A[0, 1] = 1.0
    A[1] = K / M
    A[2:, 2:] = m["A"]
    A[2:] += np.outer(m["B_y"][:, 0], sy) + np.outer(m["B_tau"][:, 0], K)
    b = np.zeros(2 + n)
    b[1] = -1.0 / M
    return A, b


@pytest.mark.parametrize("name", OBSERVERS)
def test_step_case_matches_matrix_exponential(name: str) -> None:
    """Fig. 7's loop (LPD, f = 10 N) is linear: the engine equals expm to 1e-9."""
    sc = scenario("peaking-velocity")
    r = engine.run(sc, name, "lpd", rtol=1e-11, atol=1e-13)
    A, b = _closed_loop(r.observer, sc.lpd.Kp, sc.lpd.Kd)
    n = A.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n] = A, b
    w0 = np.concatenate([r.states[0], [10.0]])
    idx = np.arange(0, r.t.size, 250)
    exact = np.array([scipy.linalg.expm(aug * r.t[k]) @ w0 for k in idx])[:, :n]
    err = np.abs(r.states[idx] - exact).max(axis=0)
    assert err[0] < 1e-9, f"{name}: x differs from expm by {err[0]:.3g} m"
    assert err.max() < 1e-8, f"{name}: a state differs from expm by {err.max():.3g}"


def test_convergence_with_tolerance() -> None:
    """The error against rtol = 1e-12 falls with rtol at about DOP853's rate (tol^(7/8) or
    better, fitted) and is below 1e-8 m at rtol = 1e-9."""
    loop = engine.prepare_scenario(replace(scenario("circle"), duration=5.0), "teso", "npd")
    ref = loop.solve(1e-12, 1e-14, dt_output=0.01)
    tols = np.array([1e-5, 1e-6, 1e-7, 1e-8, 1e-9])
    errs = np.array([np.abs(loop.solve(t, t * 1e-2, dt_output=0.01).q - ref.q).max() for t in tols])
    assert np.all(np.diff(errs) < 0), f"errors do not shrink with rtol: {errs}"
    slope = np.polyfit(np.log10(tols), np.log10(errs), 1)[0]
    assert 0.7 < slope < 1.3, f"fitted error ~ rtol^{slope:.2f}"
    assert errs[-1] < 1e-8, f"error at rtol = 1e-9 is {errs[-1]:.3g} m"


# --- RK45 ---------------------------------------------------------------------------------------


def test_rk45_tableau_is_scipys() -> None:
    """The Dormand-Prince 5(4) constants typed in engine.py are solve_ivp's RK45, bit for bit."""
    from scipy.integrate._ivp.rk import RK45

    for ours, theirs, what in (
        (engine._DP5_A, RK45.A, "A"), (engine._DP5_B, RK45.B, "B"), (engine._DP5_C, RK45.C, "C"),
        (engine._DP5_E, RK45.E, "E"), (engine._DP5_P, RK45.P, "P"),
    ):  # fmt: skip
        assert np.array_equal(ours, theirs), f"{what} differs from scipy's RK45"


def test_rk45_dense_output_in_the_nested_form() -> None:
    """The quartic y + h (K^T P) [th, th^2, th^3, th^4] written as _dense1's nested form (rows
    F0 = h K^T b, F1..F3 from _DP5_D, F4..F6 = 0) gives the same values to rounding."""
    rng = np.random.default_rng(3)
    K, y, h = rng.standard_normal((7, 5)), rng.standard_normal(5), 0.37
    Fd = np.zeros((7, 5))
    Fd[0] = h * engine._DP5_B @ K[:6]
    Fd[1:4] = h * engine._DP5_D @ K
    Q = K.T @ engine._DP5_P
    for th in (0.0, 0.2, 0.5, 0.9, 1.0):
        want = y + h * Q @ th ** np.arange(1, 5)
        got = np.array([engine._dense1(Fd, y, th, i) for i in range(5)])
        assert np.abs(got - want).max() < 1e-14, f"theta {th}: {got} vs {want}"


@pytest.mark.parametrize("name", OBSERVERS)
def test_rk45_matches_solve_ivp_rk45(name: str) -> None:
    """method="RK45" takes solve_ivp's RK45 steps: the same evaluations, rounding apart."""
    obs = Observer(name, params=P)
    kw = dict(duration=5.0, q0=(0.8, 0.0, 0.0), dt_output=0.01, rtol=1e-7, atol=1e-9)
    ours = engine.simulate(obs, NPD(), CircleReference(), method="RK45", **kw)
    ref = simulate(obs, NPD(), CircleReference(), method="RK45", **kw)
    assert ours.n_evaluations == ref.n_evaluations, (
        f"{name}: {ours.n_evaluations} evaluations vs solve_ivp's {ref.n_evaluations}"
    )
    _assert_same(ours, ref, 1e-10, f"{name} RK45")


def test_rk45_converges_and_is_accurate_on_the_perturbed_square() -> None:
    """RK45's error falls with rtol at about its order's rate (tol^(4/5) or better); at the
    campaign default (rtol 3e-6, atol 1e-7) a perturbed square run, two corners, stays below 1e-6 m
    (measured 1.3e-7 m), where DOP853 at rtol 5e-7 errs by 3.6e-6 m."""
    sc = scenario("square")
    loop = engine.prepare_scenario(sc, "seso", "npd", actuation="voltage")
    loop = loop.with_plant(replace(loop.nominal, m=1.15 * P.m, Iv=0.85 * P.Iv, p1=1.1 * P.p1))
    loop = loop.with_initial([0.04, -0.03, 0.02], [0.0, 0.0, 0.0])
    ref = loop.solve(1e-11, 1e-13, dt_output=0.01)
    tols = np.array([1e-4, 1e-5, 1e-6, 1e-7])
    errs = np.array(
        [np.abs(loop.solve(t, 1e-9, dt_output=0.01, method="RK45").q - ref.q).max() for t in tols]
    )
    assert np.all(np.diff(errs) < 0), f"errors do not shrink with rtol: {errs}"
    slope = np.polyfit(np.log10(tols), np.log10(errs), 1)[0]
    assert 0.7 < slope < 1.3, f"fitted error ~ rtol^{slope:.2f}"
    err = np.abs(loop.solve(3e-6, 1e-7, dt_output=0.01, method="RK45").q - ref.q).max()
    assert err < 1e-6, f"RK45 at the campaign default: {err:.2e} m"
    dop = np.abs(loop.solve(5e-7, 1e-9, dt_output=0.01).q - ref.q).max()
    assert dop > 1e-6 > err, f"DOP853 at 5e-7: {dop:.2e} m, RK45 at 3e-6: {err:.2e} m"


# --- metrics without a grid --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("case", "name", "method"),
    [
        ("circle", "seso", "DOP853"),
        ("square", "teso", "DOP853"),
        ("sinusoid", "reso", "DOP853"),
        ("circle", "seso", "RK45"),
        ("square", "reso", "RK45"),
    ],
)
def test_grid_free_metrics_match_tracking_indices(case: str, name: str, method: str) -> None:
    """Loop.metrics equals metrics.tracking_indices of a 1 ms grid to the grid's resolution
    (trapezoid and sampled maxima: measured 2e-8 m s, 1.3e-8 m, 6e-7 V on the circle), with
    either method's dense output."""
    sc = replace(scenario(case), duration=min(scenario(case).duration, 20.0))
    loop = engine.prepare_scenario(sc, name, "npd")
    fine = tracking_indices(loop.solve(1e-10, 1e-12, dt_output=1e-3))
    ours = loop.metrics(1e-10, 1e-12, method=method)
    assert set(ours) == set(fine) - set() and tuple(ours) == engine.metric_names(sc.channels), (
        f"keys {sorted(ours)} vs {sorted(fine)}"
    )
    for k, v in ours.items():
        tol = 1e-5 if k == "peak_voltage" else 2e-6 * max(1.0, abs(fine[k])) + 1e-7
        assert abs(v - fine[k]) < tol * max(1.0, abs(fine[k])), f"{case} {k}: {v} vs {fine[k]}"


# --- actuation, plant model --------------------------------------------------------------------


def test_plant_model_is_read_by_model_py() -> None:
    """PlantModel carries what model.py reads: same M, C, B as from RobotParams."""
    pm = engine.PlantModel.from_robot(P)
    assert np.array_equal(pm.M_diag, P.M_diag), "M_diag through the one formula"
    for th in (0.0, 0.7, -2.0):
        assert np.array_equal(model.input_matrix(pm, th), model.input_matrix(P, th)), "B"
        assert np.array_equal(model.coriolis_matrix(pm, th), model.coriolis_matrix(P, th)), "C"


def test_voltage_actuation() -> None:
    """Voltage actuation equals force actuation for the nominal robot; with p2 10 % high, the
    applied force is 1.1 times the force the observer is told (B_true = 1.1 B_nominal)."""
    sc = replace(scenario("circle"), duration=2.0, dt_output=0.01)
    force = engine.run(sc, "seso", "npd")
    volt = engine.run(sc, "seso", "npd", actuation="voltage")
    assert np.abs(force.q - volt.q).max() < 1e-12, "nominal plant: same run"
    strong = replace(engine.PlantModel.from_robot(P), p2=1.1 * P.p2)
    r = engine.run(sc, "seso", "npd", actuation="voltage", robot=strong)
    assert np.allclose(r.tau, 1.1 * r.tau_observer, rtol=1e-12, atol=1e-9), "tau = 1.1 tau_obs"
    assert np.abs(r.q - force.q).max() > 1e-6, "the stronger motors change the run"


@pytest.mark.parametrize("name", ["teso", "seso"])
def test_constant_tau_map_equals_general_actuation(name: str) -> None:
    """Voltage actuation with p2 and L0 off nominal runs as tau_plant = Tp tau (Tp = B_true
    B_nominal^-1, theta-free); forcing the general B(theta) u path gives the same run."""
    sc = replace(scenario("circle"), duration=3.0)
    plant = replace(engine.PlantModel.from_robot(P), p2=1.1 * P.p2, L0=0.95 * P.L0)
    loop = engine.prepare_scenario(sc, name, "npd", robot=plant, actuation="voltage")
    assert loop.flags[engine._I_DIRECT] == engine._CONSTANT, "theta-free map chosen"
    assert np.allclose(loop.parts["Tp"], np.diag([1.1, 1.1, 1.1 * 0.95]), atol=1e-12), "Tp"
    assert np.allclose(loop.parts["To"], np.eye(3), atol=1e-12), "To = identity"
    flags = loop.flags.copy()
    flags[engine._I_DIRECT] = engine._GENERAL
    general = replace(loop, flags=flags)
    a, b = loop.solve(1e-10, 1e-12, dt_output=0.01), general.solve(1e-10, 1e-12, dt_output=0.01)
    assert np.abs(a.q - b.q).max() < 1e-10, "same trajectory"
    assert np.allclose(a.u, b.u, rtol=1e-9, atol=1e-9), "same wheel voltages"
    ma, mb = loop.metrics(1e-9, 1e-10), general.metrics(1e-9, 1e-10)
    for k, v in ma.items():
        assert v == pytest.approx(mb[k], rel=1e-7, abs=1e-12), k
    bp = engine._affine_in_angle(model.input_matrix, plant)
    assert not engine._theta_free(bp[None], bp)[1][0], "B(theta)^2 depends on theta"


@pytest.mark.parametrize("method", engine.METHODS)
def test_batch_kernel_equals_single_runs(method: str) -> None:
    """_integrate_batch gives, run by run, the bits of _integrate with metrics."""
    code = engine.method_code(method)
    sc = replace(scenario("circle"), duration=2.0)
    loop = engine.prepare_scenario(sc, "reso", "npd", actuation="voltage")
    loops = [
        loop.with_plant(
            replace(loop.nominal, p2=f * loop.nominal.p2, m=g * loop.nominal.m)
        ).with_initial([0.01 * f, -0.02, 0.03 * g], [0.0, 0.01, 0.0])
        for f, g in ((1.0, 1.0), (1.1, 0.9), (0.93, 1.2))
    ]
    X0 = np.stack([lp.x0 for lp in loops])
    IX = np.stack([lp._I for lp in loops])
    PP = np.stack([lp._P for lp in loops])
    MET, INFO = np.zeros((3, 10)), np.zeros((3, 5))
    engine._integrate_batch(X0, loop.edges, IX, PP, 5e-7, 1e-9, 1e6, 2_000_000, MET, INFO, code)
    for r, lp in enumerate(loops):
        met, info = np.zeros(10), np.zeros(5)
        engine._integrate(
            lp.x0.copy(), lp.edges, lp._I, lp._P, np.zeros(0), np.zeros(lp.edges.size, np.int64),
            5e-7, 1e-9, 1e6, 2_000_000, True, np.zeros((0, 12)), met, info, code,
        )  # fmt: skip
        assert np.array_equal(MET[r], met) and np.array_equal(INFO[r], info), f"run {r}"
        table = engine._metrics_table(MET[r : r + 1], lp.channels, lp.duration)[0]
        metrics = lp.metrics(5e-7, 1e-9, method=method)
        assert np.array_equal(table, list(metrics.values())), f"table {r}"


# --- results -----------------------------------------------------------------------------------


def test_result_has_simulation_result_fields() -> None:
    """EngineResult has SimulationResult's fields, read-only; to_simulation_result() is one."""
    r = engine.run(replace(scenario("circle"), duration=1.0), "seso", "npd")
    full = r.to_simulation_result()
    assert isinstance(full, SimulationResult), "a SimulationResult"
    for f in (*FIELDS, "u"):
        assert np.array_equal(getattr(r, f), getattr(full, f)), f"field {f}"
    assert r.duration == 1.0 and np.array_equal(r.e_f, full.e_f), "duration, e_f"
    with pytest.raises(ValueError, match="read-only"):
        r.q[0, 0] = 1.0
    assert tracking_indices(r) == tracking_indices(full), "metrics read either"


def test_kernels_cache_to_disk() -> None:
    """Every kernel compiles with cache=True (machine code beside the module)."""
    kernels = [v for v in vars(engine).values() if hasattr(v, "py_func") and hasattr(v, "stats")]
    assert len(kernels) >= 8, f"{len(kernels)} kernels found"
    for k in kernels:
        assert k._cache is not None and type(k._cache).__name__ == "FunctionCache", (
            f"{k.__name__} is not cached"
        )


# --- failures ----------------------------------------------------------------------------------


def test_divergence_raises_with_time() -> None:
    """Absurd gains raise SimulationError carrying the time, never NaNs."""
    with pytest.raises(SimulationError, match="diverged") as info:
        engine.run(scenario("circle"), "seso", LPD(-1e6, 18.0))
    assert info.value.t is not None and 0.0 <= info.value.t < 1.0, f"time {info.value.t}"
    with pytest.raises(SimulationError, match="diverged"):
        engine.prepare_scenario(scenario("sinusoid"), "teso", LPD(-1e6, 18.0)).metrics()


def test_budget_raises() -> None:
    """An exhausted evaluation budget is reported."""
    with pytest.raises(SimulationError, match="max_evaluations"):
        engine.run(scenario("circle"), "seso", "npd").loop.solve(max_evaluations=50)


BAD = [
    (lambda: engine.simulate("seso", "npd", CircleReference(), duration=-1.0), "`duration`"),
    (lambda: engine.simulate("xeso", "npd", CircleReference(), duration=1.0), "`observer`"),
    (lambda: engine.simulate("seso", "pid", CircleReference(), duration=1.0), "`controller`"),
    (
        lambda: engine.simulate("seso", "npd", CircleReference(), duration=1.0, q0=(0, 0)),
        r"`q0` must have shape",
    ),
    (
        lambda: engine.simulate("seso", "npd", CircleReference(), duration=1.0, actuation="wind"),
        "`actuation` must be one of",
    ),
    (
        lambda: engine.simulate("seso", "npd", CircleReference(), duration=1.0, robot="paper"),
        "`robot` must be a RobotParams or a PlantModel",
    ),
    (
        lambda: engine.simulate("seso", "npd", CircleReference(), duration=1.0, rtol=0.0),
        "`rtol` must be a positive",
    ),
    (
        lambda: engine.simulate("seso", "npd", CircleReference(), duration=1.0, dt_output=5.0),
        "`dt_output`",
    ),
    (
        lambda: engine.simulate(
            "seso",
            "npd",
            FunctionReference(
                lambda t: CircleReference()(t)[0],
                lambda t: CircleReference()(t)[1],
                lambda t: CircleReference()(t)[2],
            ),
            duration=1.0,
        ),
        "cannot represent `reference`",
    ),
    (
        lambda: engine.simulate_channel(
            "seso",
            "lpd",
            ConstantReference((0.0,)),
            duration=1.0,
            disturbance=FunctionSignal(lambda t: math.sin(3 * t)),
        ),
        "cannot represent disturbance",
    ),
    (
        lambda: engine.simulate(
            "seso", "npd", CircleReference(), duration=1.0, disturbance=lambda t, q, v: q
        ),
        "AdditiveDisturbance",
    ),
    (lambda: engine.run(scenario("sinusoid"), u_limit=24.0), "`u_limit` applies to robot"),
    (
        lambda: engine.run(replace(scenario("circle"), duration=1.0), method="LSODA"),
        "`method` must be one of 'DOP853', 'RK45'",
    ),
    (
        lambda: engine.run(scenario("circle")).loop.metrics(method="rk45"),
        "`method` must be one of",
    ),
    (lambda: engine.PlantModel(19.1, 0.65, 0.25, 29.6, -1.0, 24.0), "`p1` must be a positive"),
]


@pytest.mark.parametrize(("call", "match"), BAD)
def test_bad_input(call: object, match: str) -> None:
    """Bad input raises ParameterError naming the argument."""
    with pytest.raises(ParameterError, match=match):
        call()  # type: ignore[operator]
