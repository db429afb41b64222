"""Discrete observers: against python-control's sampling, the matrix exponential and a simulation;
convergence orders as Ts -> 0; pole placement of the direct designs; timing; the F -> F^ path."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
import scipy.integrate

from omr_freq.errors import ParameterError
from omr_freq.observers import discrete as dm
from omr_freq.params import OBSERVERS
from omr_freq.symbolic.lti import disturbance_tf, observer_ss

EPS = np.finfo(float).eps
MULTIPLICITY = {"teso": 3, "reso": 2, "seso": 2}  # of the repeated pole at -wo


def _mats(sys: ct.StateSpace) -> list[np.ndarray]:
    return [np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D)]


# --- discretizations against python-control and independent formulas -----------------------


@pytest.mark.parametrize("observer", OBSERVERS)
@pytest.mark.parametrize("method", dm.METHODS)
@pytest.mark.parametrize(("wo", "Ts"), [(5.0, 0.01), (50.0, 0.002)])
def test_discretize_matches_sample_system(observer: str, method: str, wo: float, Ts: float) -> None:
    ours = dm.discretize(observer, wo, Ts, method).sys
    ref = ct.sample_system(observer_ss(observer, wo), Ts, method=method)
    assert ours.dt == Ts, f"dt of {observer}/{method} is {ours.dt}, expected Ts = {Ts}"
    for name, a, b in zip("ABCD", _mats(ours), _mats(ref), strict=True):
        scale = max(float(np.max(np.abs(b))), 1.0)
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12 * scale), (
            f"{observer}/{method} {name} differs from control.sample_system by "
            f"{np.max(np.abs(a - b)):.3g}"
        )


@pytest.mark.parametrize("observer", OBSERVERS)
def test_tustin_is_the_bilinear_substitution(observer: str) -> None:
    wo, Ts = 5.0, 0.02
    sys_c = observer_ss(observer, wo)
    sys_d = dm.discretize(observer, wo, Ts, "tustin").sys
    w = np.array([0.1, 1.0, 10.0, 100.0])
    z = np.exp(1j * w * Ts)
    s = 2.0 / Ts * (z - 1.0) / (z + 1.0)
    gc = np.stack([np.asarray(sys_c(si)).reshape(1, 2) for si in s])
    gd = dm.freqresp_z(sys_d, w)
    assert np.allclose(gd, gc, rtol=1e-11, atol=1e-9), (
        f"{observer}: Tustin G_d(z) != G((2/Ts)(z-1)/(z+1)), max error {np.max(np.abs(gd - gc))}"
    )


@pytest.mark.parametrize("observer", OBSERVERS)
def test_euler_is_forward_difference(observer: str) -> None:
    wo, Ts = 5.0, 0.01
    A, B, C, D = _mats(observer_ss(observer, wo))
    Ad, Bd, Cd, Dd = _mats(dm.discretize(observer, wo, Ts, "euler").sys)
    assert np.allclose(Ad, np.eye(len(A)) + Ts * A, rtol=1e-14), f"{observer}: Ad != I + Ts A"
    assert np.allclose(Bd, Ts * B, rtol=1e-14), f"{observer}: Bd != Ts B"
    assert np.array_equal(Cd, C) and np.array_equal(Dd, D), f"{observer}: C, D must not change"


@pytest.mark.parametrize("observer", OBSERVERS)
def test_zoh_is_exact_for_held_inputs(observer: str) -> None:
    """ZOH state and output at the samples equal the continuous observer driven by held inputs,
    integrated independently (solve_ivp, rtol 1e-11)."""
    wo, Ts, n = 5.0, 0.05, 40
    cont = observer_ss(observer, wo)
    A, B, C, D = _mats(cont)
    disc = dm.discretize(observer, wo, Ts, "zoh").sys
    rng = np.random.default_rng(7)
    u = rng.standard_normal((2, n)) * np.array([[0.3], [40.0]])  # y in m or m/s, tau in N
    x = np.zeros(A.shape[0])
    xs = [x]
    for k in range(n - 1):
        sol = scipy.integrate.solve_ivp(
            lambda t, xx, uk=u[:, k]: A @ xx + B @ uk, (0.0, Ts), x, rtol=1e-11, atol=1e-13
        )
        x = sol.y[:, -1]
        xs.append(x)
    x_ref = np.array(xs).T
    y_ref = C @ x_ref + D @ u
    resp = ct.forced_response(disc, T=np.arange(n) * Ts, U=u, return_x=True)
    scale = float(np.max(np.abs(y_ref)))
    err = float(np.max(np.abs(np.asarray(resp.outputs).reshape(-1) - y_ref.reshape(-1))))
    assert err <= 1e-8 * scale, f"{observer}: ZOH output off the exact solution by {err:.3g}"
    err_x = float(np.max(np.abs(np.asarray(resp.states) - x_ref)))
    assert err_x <= 1e-8 * float(np.max(np.abs(x_ref))), f"{observer}: ZOH state off by {err_x}"


# --- poles ----------------------------------------------------------------------------------


def _pole_tol(observer: str) -> float:
    # A k-fold root moves by ~ eps^(1/k) under rounding; 10x the worst measured (about 3x).
    return 10.0 * EPS ** (1.0 / MULTIPLICITY[observer])


@pytest.mark.parametrize("observer", OBSERVERS)
@pytest.mark.parametrize("design", dm.DESIGNS)
def test_exact_poles_match_numeric(observer: str, design: str) -> None:
    ob = dm.discrete_observer(observer, 5.0, 0.01, design)
    num = np.atleast_1d(ob.sys.poles())
    dist = np.min(np.abs(num[:, None] - ob.poles[None, :]), axis=1)
    assert len(num) == len(ob.poles), f"{observer}/{design}: {len(num)} vs {len(ob.poles)} poles"
    assert np.all(dist <= _pole_tol(observer)), (
        f"{observer}/{design}: numeric poles {num} off the exact {ob.poles} by {dist.max():.3g}"
    )


@pytest.mark.parametrize("observer", OBSERVERS)
@pytest.mark.parametrize("form", dm.FORMS)
@pytest.mark.parametrize(("wo", "Ts"), [(5.0, 0.001), (5.0, 0.05), (50.0, 0.01)])
def test_direct_design_error_poles_at_exp(observer: str, form: str, wo: float, Ts: float) -> None:
    ob = dm.discrete_design(observer, wo, Ts, form)
    beta = math.exp(-wo * Ts)
    n = ob.error_matrix.shape[0]
    err_sys = ct.ss(ob.error_matrix, np.zeros((n, 1)), np.eye(n), np.zeros((n, 1)), dt=Ts)
    poles = err_sys.poles()
    assert np.all(np.abs(poles - beta) <= _pole_tol(observer)), (
        f"{observer}/{form}: error poles {poles}, expected all at exp(-wo Ts) = {beta}"
    )
    # The realization: beta, plus z = 0 for SESO's one-sample memory.
    real = np.atleast_1d(ob.sys.poles())
    near = np.minimum(np.abs(real - beta), np.abs(real))
    assert np.all(near <= _pole_tol(observer)), f"{observer}/{form}: realization poles {real}"
    assert ob.stable and ob.spectral_radius == pytest.approx(beta, rel=1e-12), (
        f"{observer}/{form}: spectral radius {ob.spectral_radius}, expected {beta}"
    )


def test_direct_gains_match_literature_and_acker() -> None:
    """TESO current-form gains against the closed forms of discrete ADRC (Miklosovic, Radke,
    Gao 2006), and the predictive gain L_p = Phi ell against Ackermann's formula."""
    wo, Ts = 5.0, 0.01
    b = math.exp(-wo * Ts)
    g = dm.discrete_design("teso", wo, Ts, "current").gains
    expected = [1 - b**3, 1.5 * (1 - b) ** 2 * (1 + b) / Ts, (1 - b) ** 3 / Ts**2]
    assert np.allclose(list(g.values()), expected, rtol=1e-12), f"TESO gains {g} vs {expected}"
    seso = dm.discrete_design("seso", wo, Ts, "current").gains
    assert np.allclose(list(seso.values()), [1 - b, 1 - b], rtol=1e-12), f"SESO gains {seso}"
    for observer in ("teso", "reso"):
        sym = dm._direct_symbolic(observer)
        Phi = np.array(sym.Phi.subs(dm._Ts, Ts).tolist(), dtype=float)
        n = Phi.shape[0]
        H = np.eye(1, n)
        Lp = np.asarray(ct.acker(Phi.T, H.T, [b] * n)).T.ravel()
        ell = np.array(list(dm.discrete_design(observer, wo, Ts, "current").gains.values()))
        assert np.allclose(Lp, Phi @ ell, rtol=1e-9), f"{observer}: L_p {Lp} != Phi ell"


def test_euler_stability_limit() -> None:
    wo = 50.0
    ok = dm.discretize("reso", wo, 1.99 / wo, "euler")
    assert ok.stable, f"Euler at wo Ts = 1.99 must be stable, spectral radius {ok.spectral_radius}"
    with pytest.raises(ParameterError, match="`Ts`"):
        dm.discretize("reso", wo, 2.0 / wo, "euler")
    flagged = dm.discretize("teso", wo, 0.05, "euler", allow_unstable=True)
    assert not flagged.stable, "Euler at wo Ts = 2.5 must be flagged unstable"
    assert flagged.spectral_radius == pytest.approx(1.5, rel=1e-12), (
        f"Euler poles are 1 - wo Ts = -1.5, got spectral radius {flagged.spectral_radius}"
    )


# --- timing -----------------------------------------------------------------------------------

TIMING = {
    # design: {observer: (uses y[k], uses tau[k])}
    "zoh": {"teso": (False, False), "reso": (False, False), "seso": (True, False)},
    "euler": {"teso": (False, False), "reso": (False, False), "seso": (True, False)},
    "tustin": {o: (True, True) for o in OBSERVERS},
    "current": {o: (True, False) for o in OBSERVERS},
    "predictive": {o: (False, False) for o in OBSERVERS},
}


@pytest.mark.parametrize("observer", OBSERVERS)
@pytest.mark.parametrize("design", dm.DESIGNS)
def test_timing_flags(observer: str, design: str) -> None:
    ob = dm.discrete_observer(observer, 5.0, 0.01, design)
    assert (ob.uses_y_k, ob.uses_tau_k) == TIMING[design][observer], (
        f"{observer}/{design}: uses (y[k], tau[k]) = {(ob.uses_y_k, ob.uses_tau_k)}"
    )
    y_txt = "y[0..k]" if ob.uses_y_k else "y[0..k-1]"
    assert y_txt in ob.timing, f"{observer}/{design}: timing text {ob.timing!r} lacks {y_txt}"
    D = np.asarray(ob.sys.D)
    assert (D[0, 0] != 0) == ob.uses_y_k and (D[0, 1] != 0) == ob.uses_tau_k, (
        f"{observer}/{design}: flags disagree with the feedthrough D = {D}"
    )


# --- convergence to the continuous observer ---------------------------------------------------

ORDERS = {"zoh": 1.0, "euler": 1.0, "tustin": 2.0, "current": 1.0, "predictive": 1.0}


def _fitted_order(Ts: np.ndarray, err: np.ndarray) -> float:
    return float(np.polyfit(np.log(Ts), np.log(err), 1)[0])


@pytest.mark.parametrize("observer", OBSERVERS)
@pytest.mark.parametrize("design", dm.DESIGNS)
def test_observer_bode_converges_at_method_order(observer: str, design: str) -> None:
    """|G_d(exp(j w Ts)) - G(j w)| / |G(j w)| at w = wo for both inputs, over Ts; fitted slope."""
    wo = 5.0
    Ts = np.array([1e-4, 2e-4, 4e-4, 8e-4, 1.6e-3])
    gc = np.asarray(observer_ss(observer, wo)(1j * wo)).reshape(1, 2)

    def err_at(t: float) -> float:
        gd = dm.freqresp_z(dm.discrete_observer(observer, wo, t, design).sys, [wo])[0]
        return float(np.max(np.abs(gd - gc) / np.abs(gc)))

    err = np.array([err_at(t) for t in Ts])
    order = _fitted_order(Ts, err)
    assert order == pytest.approx(ORDERS[design], abs=0.05), (
        f"{observer}/{design}: error order {order:.3f}, expected {ORDERS[design]} (errors {err})"
    )
    assert err[0] < 1e-3, f"{observer}/{design}: error {err[0]:.3g} at Ts = 1e-4 s"


# F -> F^ at the samples: the held force costs half a sample (order 1), except the current form
# of TESO and RESO, which the measured order shows to be second-order accurate.
COMPOSITE_ORDERS = {
    ("teso", "current"): 2.0,
    ("reso", "current"): 2.0,
}


@pytest.mark.parametrize("observer", OBSERVERS)
@pytest.mark.parametrize("design", dm.DESIGNS)
def test_disturbance_response_converges(observer: str, design: str) -> None:
    wo = 5.0
    Ts = np.array([1e-4, 2e-4, 4e-4, 8e-4, 1.6e-3])
    gc = complex(np.asarray(disturbance_tf(observer, wo)(1j * wo)).reshape(()))

    def err_at(t: float) -> float:
        r = dm.discrete_disturbance_response(observer, wo, t, design, [wo])
        return abs(r.response([wo])[0] - gc) / abs(gc)

    err = np.array([err_at(t) for t in Ts])
    expected = COMPOSITE_ORDERS.get((observer, design), 1.0)
    order = _fitted_order(Ts, err)
    assert order == pytest.approx(expected, abs=0.05), (
        f"{observer}/{design}: F -> F^ error order {order:.3f}, expected {expected} ({err})"
    )


# --- the F -> F^ path -------------------------------------------------------------------------


def test_channel_plant_is_sampled_double_integrator(params) -> None:
    Ts = 0.02
    M = params.M_channel("x")
    A, B, _, _ = _mats(dm.channel_plant(Ts, params, "x"))
    assert np.allclose(A, [[1, Ts], [0, 1]], rtol=1e-14), f"sampled A = {A}"
    assert np.allclose(B[:, 0], [Ts**2 / (2 * M), Ts / M], rtol=1e-12), f"sampled B_tau = {B}"
    assert np.allclose(B[:, 1], -B[:, 0], rtol=1e-14), "F must enter the plant like -tau"


@pytest.mark.parametrize("observer", OBSERVERS)
@pytest.mark.parametrize("form", dm.FORMS)
def test_direct_designs_unbiased(observer: str, form: str) -> None:
    r = dm.discrete_disturbance_response(observer, 5.0, 0.01, form)
    assert r.dc_gain == pytest.approx(1.0, abs=1e-9), f"{observer}/{form}: DC gain {r.dc_gain}"
    assert r.tau_leakage_max < 1e-9, f"{observer}/{form}: tau leaks into F^ ({r.tau_leakage_max})"


@pytest.mark.parametrize(("wo", "Ts"), [(5.0, 0.01), (20.0, 0.01), (10.0, 0.005)])
def test_zoh_teso_drifts(wo: float, Ts: float) -> None:
    """ZOH-discretized TESO keeps a plant integrator: F^ of a unit step in F drifts by about
    wo^3 Ts^2 / 12 per second (the held-position assumption against a sampled parabola)."""
    r = dm.discrete_disturbance_response("teso", wo, Ts, "zoh", [1.0])
    assert r.dc_gain == math.inf, f"ZOH TESO DC gain {r.dc_gain}, expected inf"
    t = np.arange(round(40 / Ts) + 1) * Ts
    y = np.asarray(ct.forced_response(r.sys, T=t, U=np.ones_like(t)).outputs).ravel()
    i1, i2 = round(20 / Ts), round(40 / Ts)
    rate = (y[i2] - y[i1]) / 20.0
    assert rate == pytest.approx(-(wo**3) * Ts**2 / 12, rel=0.02), (
        f"drift {rate:.4g} per s, expected -wo^3 Ts^2 / 12 = {-(wo**3) * Ts**2 / 12:.4g}"
    )


@pytest.mark.parametrize("observer", OBSERVERS)
@pytest.mark.parametrize("design", ["zoh", "tustin", "current", "predictive"])
def test_phase_matches_unwrapped_python_control(observer: str, design: str) -> None:
    """Our unwrapped phase against np.unwrap of python-control's response of the composite."""
    Ts = 0.01
    r = dm.discrete_disturbance_response(observer, 5.0, Ts, design)
    w = np.logspace(-2, np.log10(0.999 * math.pi / Ts), 6000)
    ph = np.degrees(np.unwrap(np.asarray(ct.frequency_response(r.sys, w).phase).ravel()))
    ph += 360.0 * np.round((r.phase_at([w[0]])[0] - ph[0]) / 360.0)
    ours = np.interp(np.log(r.omega), np.log(w), ph)
    mask = r.omega > 0.1  # the composite's cancelled integrators blur python-control's low end
    assert np.allclose(r.phase_deg[mask], ours[mask], atol=1e-3), (
        f"{observer}/{design}: phase differs by {np.max(np.abs(r.phase_deg - ours)[mask]):.3g} deg"
    )
    assert np.all(np.abs(np.diff(r.phase_deg)) < 20.0), f"{observer}/{design}: phase jumps"


def test_velocity_filter_path_runs_for_velocity_observers() -> None:
    Ts = 0.01
    diff = ct.ss([[0.0]], [[1.0]], [[-1.0 / Ts]], [[1.0 / Ts]], dt=Ts)
    r = dm.discrete_disturbance_response("seso", 5.0, Ts, "current", velocity_filter=diff)
    assert r.velocity_filtered, "the response must record the velocity filter"
    assert r.dc_gain == pytest.approx(1.0, abs=1e-9), (
        f"DC gain with backward difference {r.dc_gain}"
    )


def test_sweep_shapes_and_trends() -> None:
    sw = dm.sweep_Ts(50.0, [1e-3, 1e-2, 5e-2], designs=("zoh", "euler", "current"))
    for d in sw.designs:
        for o in sw.observers:
            assert sw.phase_deg[d][o].shape == (3, 3), f"{d}/{o}: phase shape"
            assert sw.bandwidth[d][o].shape == (3,), f"{d}/{o}: bandwidth shape"
    assert not sw.stable["euler"]["teso"][-1], "Euler at wo Ts = 2.5 must be unstable"
    assert np.all(np.isnan(sw.phase_deg["euler"]["teso"][-1])), "unstable rows must be NaN"
    shift = sw.phase_shift_deg("zoh", "reso")[:, -1]
    assert np.all(np.diff(shift) < 0), f"ZOH phase lag must grow with Ts: {shift}"
    assert abs(shift[0]) < 3.0, f"at Ts = 1 ms the ZOH shift at wo is small, got {shift[0]}"


# --- bad input --------------------------------------------------------------------------------

BAD = [
    (dm.discretize, {"Ts": 0.0}, "`Ts`"),
    (dm.discretize, {"Ts": -0.01}, "`Ts`"),
    (dm.discretize, {"Ts": float("nan")}, "`Ts`"),
    (dm.discretize, {"Ts": float("inf")}, "`Ts`"),
    (dm.discretize, {"Ts": "0.01"}, "`Ts`"),
    (dm.discretize, {"method": "foh"}, "`method`"),
    (dm.discretize, {"observer": "peso"}, "`observer`"),
    (dm.discretize, {"wo": -5.0}, "`wo`"),
    (dm.discretize, {"channel": "z"}, "`channel`"),
    (dm.discretize, {"wo": 50.0, "Ts": 0.05, "method": "euler"}, "`Ts`"),
    (dm.discrete_design, {"form": "now"}, "`form`"),
    (dm.discrete_design, {"Ts": 0.0}, "`Ts`"),
    (dm.discrete_design, {"Ts": float("nan")}, "`Ts`"),
    (dm.discrete_observer, {"design": "bilinear"}, "`design`"),
    (dm.discrete_disturbance_response, {"omega": [1.0, 400.0]}, "`omega`"),
    (dm.discrete_disturbance_response, {"omega": [-1.0]}, "`omega`"),
]

DEFAULTS = {
    dm.discretize: {"observer": "seso", "wo": 5.0, "Ts": 0.01, "method": "zoh"},
    dm.discrete_design: {"observer": "seso", "wo": 5.0, "Ts": 0.01, "form": "current"},
    dm.discrete_observer: {"observer": "seso", "wo": 5.0, "Ts": 0.01, "design": "zoh"},
    dm.discrete_disturbance_response: {"observer": "seso", "wo": 5.0, "Ts": 0.01},
}


@pytest.mark.parametrize(("func", "kwargs", "match"), BAD)
def test_bad_input(func, kwargs, match) -> None:
    with pytest.raises(ParameterError, match=match):
        func(**{**DEFAULTS[func], **kwargs})


def test_bad_velocity_filter() -> None:
    Ts = 0.01
    diff = ct.ss([[0.0]], [[1.0]], [[-1.0 / Ts]], [[1.0 / Ts]], dt=Ts)
    with pytest.raises(ParameterError, match="`velocity_filter`"):
        dm.discrete_disturbance_response("teso", 5.0, Ts, velocity_filter=diff)
    wrong_dt = ct.ss([[0.0]], [[1.0]], [[-50.0]], [[50.0]], dt=0.02)
    with pytest.raises(ParameterError, match="`velocity_filter`"):
        dm.discrete_disturbance_response("seso", 5.0, Ts, velocity_filter=wrong_dt)


def test_sweep_bad_omega_eval() -> None:
    with pytest.raises(ParameterError, match="`omega_eval`"):
        dm.sweep_Ts(5.0, [0.01, 0.05], omega_eval=[100.0])
