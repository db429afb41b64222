"""Noise paths, analytic noise std against long seeded simulations, the continuous limit, the loop
algebra against the hand derivation, and the equal-noise solver."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
import scipy.linalg

from omr_freq import noise as nz
from omr_freq.errors import ParameterError
from omr_freq.lti import measurement_tf
from omr_freq.params import OBSERVERS

SENSORS = {
    "velocity_sensor": nz.SensorModel("velocity_sensor", sigma_q_m=0.002, sigma_v_m_s=0.01),
    "position_only": nz.SensorModel("position_only", sigma_q_m=0.002),
}


def _autocorrelation_sum(sys: ct.StateSpace, sigmas: np.ndarray, out: int, lags: int) -> float:
    """sum over tau in (-lags, lags) of rho(tau)^2 for output ``out`` (stationary, analytic)."""
    A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    W = np.diag(sigmas**2)
    P = scipy.linalg.solve_discrete_lyapunov(A, B @ W @ B.T)
    c, d = C[out : out + 1], D[out : out + 1]
    r0 = float((c @ P @ c.T + d @ W @ d.T)[0, 0])
    total, Ak = 1.0, np.eye(len(A))
    cross = P @ c.T
    bw = B @ W @ d.T
    for _ in range(1, lags):
        r = float((c @ Ak @ (A @ cross + bw))[0, 0])  # c A^t P c^T + c A^(t-1) B W d^T
        Ak = Ak @ A
        total += 2.0 * (r / r0) ** 2
    return total


@pytest.mark.parametrize("observer", OBSERVERS)
@pytest.mark.parametrize("kind", list(SENSORS))
def test_analytic_std_matches_simulation(observer: str, kind: str) -> None:
    """Sample variance of a long seeded simulation within 4 standard errors of the analytic one.

    For a Gaussian stationary sequence the relative standard error of the sample variance is
    sqrt(2 sum rho(tau)^2 / N); the sum comes from the analytic autocovariance.
    """
    sensor, Ts, wo = SENSORS[kind], 0.01, 5.0
    loop = nz.noise_loop(observer, wo, sensor, Ts, "current")
    analytic = nz.output_std(loop, sensor.sigmas)
    n_burn, n = 3000, 2**17
    rng = np.random.default_rng(20200124)
    u = rng.standard_normal((loop.ninputs, n_burn + n)) * sensor.sigmas[:, None]
    resp = ct.forced_response(loop, T=np.arange(n_burn + n) * Ts, U=u)
    y = np.asarray(resp.outputs)[:, n_burn:]
    for i, name in enumerate(("F_hat", "tau")):
        var_sim = float(np.var(y[i]))
        se_rel = math.sqrt(2.0 * _autocorrelation_sum(loop, sensor.sigmas, i, 4000) / n)
        ratio = var_sim / analytic[i] ** 2
        assert abs(ratio - 1.0) <= 4.0 * se_rel, (
            f"{observer}/{kind} {name}: simulated/analytic variance {ratio:.4f}, "
            f"standard error {se_rel:.4f}"
        )


def test_output_std_matches_control_h2_norm() -> None:
    loop = nz.noise_loop("seso", 5.0, SENSORS["velocity_sensor"], 0.01, "zoh")
    for j in range(loop.ninputs):
        for i in range(loop.noutputs):
            ours = nz.h2_norm(loop[i, j])
            ref = float(ct.norm(loop[i, j], p=2))
            assert ours == pytest.approx(ref, rel=1e-8), f"H2 of ({i},{j}): {ours} vs {ref}"


def test_output_std_matches_impulse_sum_when_badly_scaled() -> None:
    """SESO position-only at wo = 100 mixes state scales over 1e8; against the sum of squared
    impulse-response samples."""
    loop = nz.noise_loop("seso", 100.0, SENSORS["position_only"], 0.01)
    A, B, C, D = (np.asarray(m, dtype=float) for m in (loop.A, loop.B, loop.C, loop.D))
    x, total = B.copy(), (D**2).ravel()
    for _ in range(3000):  # slowest pole about 0.93: 0.93^6000 is far below rounding
        total += ((C @ x) ** 2).ravel()
        x = A @ x
    ours = nz.output_std(loop, [1.0])
    assert np.allclose(ours, np.sqrt(total), rtol=1e-9), f"{ours} vs impulse sum {np.sqrt(total)}"


@pytest.mark.parametrize("observer", ["teso", "reso"])
def test_small_Ts_limit_is_continuous_psd(observer: str) -> None:
    """Held white noise of variance sigma^2 at Ts -> white noise of PSD sigma^2 Ts: the discrete
    variance tends to sigma^2 Ts ||G_y||_2^2 (finite for the strictly proper TESO and RESO), and so
    does the band-limited reading."""
    wo, Ts, sigma = 5.0, 1e-4, 0.002
    g = ct.ss(measurement_tf(observer, wo))
    cont = sigma * math.sqrt(Ts) * nz.h2_norm(g)
    sensor = nz.SensorModel("velocity_sensor", sigma_q_m=sigma, sigma_v_m_s=sigma)
    disc = nz.noise_std(observer, wo, Ts, sensor, "zoh").std_F_hat_open_N
    band = nz.bandlimited_std(observer, wo, Ts, sigma)
    # The gap is O(wo Ts) = 5e-4 relative; 5e-3 leaves margin.
    assert disc == pytest.approx(cont, rel=5e-3), f"{observer}: discrete {disc} vs PSD {cont}"
    assert band == pytest.approx(cont, rel=5e-3), f"{observer}: band-limited {band} vs {cont}"


def test_seso_needs_a_sample_time(params) -> None:
    """SESO's y -> F^ has the feedthrough -M wo: infinite continuous H2 norm, finite discrete.

    The current design is F^[k] = beta F^[k-1] - (1 - beta) M (y[k] - y[k-1]) / Ts, so by hand
    std = (1 - beta) M sigma_v / Ts * sqrt(2 / (1 + beta)), about M wo sigma_v.
    """
    wo, Ts, sigma_v = 5.0, 0.01, 0.01
    g = ct.ss(measurement_tf("seso", wo))
    assert nz.h2_norm(g) == math.inf, "continuous H2 norm of SESO's noise path must be inf"
    std = nz.noise_std("seso", wo, Ts, SENSORS["velocity_sensor"]).std_F_hat_open_N
    beta, M = math.exp(-wo * Ts), params.M_channel("x")
    by_hand = (1 - beta) * M * sigma_v / Ts * math.sqrt(2 / (1 + beta))
    assert std == pytest.approx(by_hand, rel=1e-9), f"SESO std {std} vs by hand {by_hand}"


@pytest.mark.parametrize("observer", OBSERVERS)
def test_loop_leaves_F_hat_noise_of_unbiased_observers(observer: str) -> None:
    """Direct designs fed by the sampled measurement: the loop does not change F^'s noise; the
    continuous loop's n -> F^ equals measurement_tf."""
    r = nz.noise_std(observer, 5.0, 0.01, SENSORS["velocity_sensor"], "current")
    assert r.std_F_hat_N == pytest.approx(r.std_F_hat_open_N, rel=1e-9), (
        f"{observer}: closed-loop F^ std {r.std_F_hat_N} != observer alone {r.std_F_hat_open_N}"
    )
    loop = nz.noise_loop(observer, 5.0, SENSORS["velocity_sensor"], Ts=None)
    col = 0 if observer == "teso" else 1
    w = np.array([0.3, 3.0, 30.0, 300.0])
    g = np.asarray(measurement_tf(observer, 5.0)(1j * w)).ravel()
    got = np.array([np.asarray(loop(1j * wi))[0, col] for wi in w])
    assert np.allclose(got, g, rtol=1e-9), f"{observer}: loop n -> F^ differs from G_y"


@pytest.mark.parametrize("observer", OBSERVERS)
def test_noise_to_tau_matches_hand_derivation(observer: str, params) -> None:
    """tau_n = S [ -M Kp n_q - M Kd n_v + G_y n_y ], S = s^2 / (s^2 + Kd s + Kp) (continuous,
    unbiased observer: its tau path cancels the plant)."""
    Kp, Kd, wo = 81.0, 18.0, 5.0
    M = params.M_channel("x")
    loop = nz.noise_loop(observer, wo, SENSORS["velocity_sensor"], None, Kp=Kp, Kd=Kd)
    for w in (0.5, 5.0, 50.0):
        s = 1j * w
        S = s**2 / (s**2 + Kd * s + Kp)
        G = complex(np.asarray(measurement_tf(observer, wo)(s)).reshape(()))
        on_q = -M * Kp + (G if observer == "teso" else 0.0)
        on_v = -M * Kd + (0.0 if observer == "teso" else G)
        got = np.asarray(loop(s))[1]
        assert np.allclose(got, [S * on_q, S * on_v], rtol=1e-9), (
            f"{observer} at {w} rad/s: loop gives {got}, derivation {[S * on_q, S * on_v]}"
        )


def test_velocity_filter_differentiates() -> None:
    Ts = 0.01
    for cutoff in (None, 30.0):
        f = nz.velocity_filter(Ts, cutoff)
        w = 0.005  # the relative error is about w (sqrt 2 / cutoff + Ts / 2) < 3e-4 here
        g = complex(np.asarray(f(np.exp(1j * w * Ts))).reshape(()))
        assert g == pytest.approx(1j * w, rel=1e-3), f"cut-off {cutoff}: low-frequency gain {g}"


@pytest.mark.parametrize("observer", OBSERVERS)
def test_std_grows_with_wo(observer: str) -> None:
    """The premise of the equal-noise bracket: the std rises with wo."""
    wos = np.geomspace(1.0, 100.0, 9)
    stds = [nz.noise_std(observer, w, 0.01, SENSORS["position_only"]).std_F_hat_N for w in wos]
    assert np.all(np.diff(stds) > 0), f"{observer}: F^ std not increasing in wo: {stds}"


@pytest.mark.parametrize("kind", list(SENSORS))
@pytest.mark.parametrize("criterion", nz.CRITERIA)
def test_equal_noise_equalizes(kind: str, criterion: str) -> None:
    c = nz.equal_noise_comparison("seso", 5.0, 0.01, SENSORS[kind], criterion)
    achieved = c.std_F_hat_N if criterion == "F_hat" else c.std_tau_N
    for o in OBSERVERS:
        assert achieved[o] == pytest.approx(c.target_std_N, rel=1e-8), (
            f"{kind}/{criterion}: {o} at wo = {c.wo[o]} has std {achieved[o]}, "
            f"target {c.target_std_N}"
        )
    assert c.wo["seso"] == 5.0, "the reference keeps its wo"
    assert set(c.best()) == {"phase@1", "phase@2", "phase@5", "bandwidth", "rise_time"}


def test_equal_noise_result_f_hat_velocity_sensor() -> None:
    """Regression of the measured outcome (F^ criterion, Ts = 10 ms, current design): with a
    velocity sensor RESO reaches SESO's noise at wo of about 21 rad/s and then wins every metric."""
    c = nz.equal_noise_comparison(sensor=SENSORS["velocity_sensor"])
    assert c.wo["reso"] == pytest.approx(21.45, rel=1e-3), f"RESO wo {c.wo['reso']}"
    assert c.best() == {k: "reso" for k in c.best()}, f"measured winners {c.best()}"
    assert not c.seso_wins() and not c.seso_wins(discrete=True), "SESO does not win at equal noise"


# --- bad input --------------------------------------------------------------------------------

BAD_SENSOR = [
    ({"sigma_q_m": -0.001}, "`sigma_q_m`"),
    ({"sigma_q_m": float("nan")}, "`sigma_q_m`"),
    ({"sigma_v_m_s": -1.0}, "`sigma_v_m_s`"),
    ({"sigma_v_m_s": float("inf")}, "`sigma_v_m_s`"),
    ({"kind": "sonar"}, "`kind`"),
    ({"kind": "velocity_sensor", "velocity_filter_rad_s": 30.0}, "`velocity_filter_rad_s`"),
    ({"kind": "position_only", "velocity_filter_rad_s": -3.0}, "`velocity_filter_rad_s`"),
]


@pytest.mark.parametrize(("kwargs", "match"), BAD_SENSOR)
def test_bad_sensor(kwargs: dict, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        nz.SensorModel(**kwargs)


BAD_CALLS = [
    (nz.noise_std, {"Ts": 0.0}, "`Ts`"),
    (nz.noise_std, {"Ts": -0.01}, "`Ts`"),
    (nz.noise_std, {"Ts": float("nan")}, "`Ts`"),
    (nz.noise_std, {"design": "foh"}, "`design`"),
    (nz.noise_std, {"observer": "peso"}, "`observer`"),
    (nz.noise_std, {"Kp": -81.0}, "`Kp`"),
    (nz.noise_std, {"wo": float("nan")}, "`wo`"),
    (nz.noise_loop, {"Ts": None, "sensor": SENSORS["position_only"]}, "`velocity_filter_rad_s`"),
    (nz.equal_noise_wo, {"target_std_N": -1.0}, "`target_std_N`"),
    (nz.equal_noise_wo, {"criterion": "force"}, "`criterion`"),
    (nz.equal_noise_comparison, {"design": "bilinear"}, "`design`"),
    (nz.equal_noise_comparison, {"reference": "peso"}, "`reference`"),
    (nz.equal_noise_comparison, {"Ts": 0.0}, "`Ts`"),
]

CALL_DEFAULTS = {
    nz.noise_std: {"observer": "seso", "wo": 5.0},
    nz.noise_loop: {"observer": "seso", "wo": 5.0},
    nz.equal_noise_wo: {"observer": "reso", "target_std_N": 3.0},
    nz.equal_noise_comparison: {},
}


@pytest.mark.parametrize(("func", "kwargs", "match"), BAD_CALLS)
def test_bad_calls(func, kwargs: dict, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        func(**{**CALL_DEFAULTS[func], **kwargs})


def test_bad_velocity_filter_cutoff_above_nyquist() -> None:
    with pytest.raises(ParameterError, match="`velocity_filter_rad_s`"):
        nz.velocity_filter(0.01, 400.0)


def test_unreachable_target_raises() -> None:
    """tau noise below what the PD terms alone pass cannot be reached by any wo."""
    with pytest.raises(ParameterError, match="`target_std_N`"):
        nz.equal_noise_wo("reso", 1.0, 0.01, SENSORS["velocity_sensor"], criterion="tau")


def test_output_std_rejects_unstable_and_bad_sigmas() -> None:
    unstable = ct.ss([[1.2]], [[1.0]], [[1.0]], [[0.0]], dt=0.01)
    with pytest.raises(nz.UnstableSystemError, match="not asymptotically stable"):
        nz.output_std(unstable, [1.0])
    with pytest.raises(ParameterError, match="`sigmas`"):
        nz.output_std(unstable, [1.0, 2.0])
    with pytest.raises(ParameterError, match="`sigmas`"):
        nz.output_std(unstable, [-1.0])
