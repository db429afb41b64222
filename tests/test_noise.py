"""Noise paths, analytic noise std against long seeded simulations, a frequency-domain integral and
the sampled robot, the continuous limit, the loop algebra against the hand derivation, the
equal-noise solver, and the noise claims' numbers against independent computations."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from omr_freq.analysis import noise as nz
from omr_freq.controllers.pd import LPD
from omr_freq.errors import ParameterError
from omr_freq.models.actuation import OPTITRACK, Sensors
from omr_freq.params import OBSERVERS, RobotParams
from omr_freq.sim.sampled import simulate_sampled_channel
from omr_freq.studies.ren2020 import claims_noise as cn
from omr_freq.studies.ren2020.scenarios import ConstantReference, scenario
from omr_freq.symbolic.lti import measurement_tf

SENSORS = {
    "velocity_sensor": nz.SensorModel("velocity_sensor", sigma_q_m=0.002, sigma_v_m_s=0.01),
    "position_only": nz.SensorModel("position_only", sigma_q_m=0.002),
}
#: The noise claims' primary sensors: OptiTrack with the realistic robot's 30 rad/s differentiator.
FILTERED = nz.SensorModel.from_sensors(OPTITRACK, "x")
#: (sensor, Kp, Kd) of the simulation cross-check: the Sec. 4 loop, and the experiment's loop for
#: the filtered velocity (the claims' primary case).
SIM_CASES = {
    "velocity_sensor": (SENSORS["velocity_sensor"], 81.0, 18.0),
    "position_only": (SENSORS["position_only"], 81.0, 18.0),
    "filtered": (FILTERED, 32.0, 5.02),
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
@pytest.mark.parametrize("kind", list(SIM_CASES))
def test_analytic_std_matches_simulation(observer: str, kind: str) -> None:
    """Sample variance of a long seeded simulation within 4 standard errors of the analytic one.

    For a Gaussian stationary sequence the relative standard error of the sample variance is
    sqrt(2 sum rho(tau)^2 / N); the sum comes from the analytic autocovariance.
    """
    (sensor, Kp, Kd), Ts, wo = SIM_CASES[kind], 0.01, 5.0
    loop = nz.noise_loop(observer, wo, sensor, Ts, "current", Kp=Kp, Kd=Kd)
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


# --- one sensor model: the realistic robot's filter ---------------------------------------------


def _frequency_std(sys: ct.StateSpace, sigmas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stationary std of each output by Parseval, var = sum_j sigma_j^2 / pi
    int_0^pi |H_ij(e^(j theta))|^2 d theta (adaptive quadrature), and a bound on its error.

    Independent of the Lyapunov solver: the transfer matrix is evaluated pointwise."""
    A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    eye = np.eye(A.shape[0])
    angles = np.abs(np.angle(np.linalg.eigvals(A)))
    points = sorted({float(a) for a in angles if 1e-9 < a < math.pi}) or None
    std, err = np.zeros(C.shape[0]), np.zeros(C.shape[0])
    for i in range(C.shape[0]):
        var = var_err = 0.0
        for j, sigma in enumerate(sigmas):

            def h2(theta: float, i: int = i, j: int = j) -> float:
                z = complex(math.cos(theta), math.sin(theta))
                return abs(C[i] @ np.linalg.solve(z * eye - A, B[:, j]) + D[i, j]) ** 2

            v, e = scipy.integrate.quad(
                h2, 0.0, math.pi, points=points, limit=2000, epsabs=0.0, epsrel=1e-11
            )
            var += sigma**2 * v / math.pi
            var_err += sigma**2 * e / math.pi
        std[i] = math.sqrt(var)
        err[i] = var_err / (2.0 * std[i])  # d(std) = d(var) / (2 std)
    return std, err


def test_velocity_filter_is_the_realistic_robots() -> None:
    """The noise model's filtered velocity is the sampled robot's differentiator, matrix for
    matrix (one definition), and from_sensors carries every field of it over."""
    Ts = 0.01
    for method in ("tustin", "zoh"):
        robot = Sensors(velocity="filtered", cutoff_rad_s=45.0, damping=0.8, filter_method=method)
        model = nz.SensorModel.from_sensors(robot)
        assert (model.kind, model.velocity_filter_method) == ("position_only", method)
        ours = model.velocity_path(Ts)
        theirs = robot.filter_matrices(Ts)
        for a, b in zip((ours.A, ours.B, ours.C, ours.D), theirs, strict=True):
            assert np.array_equal(np.asarray(a).ravel(), np.asarray(b).ravel()), method
    assert FILTERED.sigma_q_m == pytest.approx(OPTITRACK.sigma_xy_mm * 1e-3, rel=1e-15)
    measured = nz.SensorModel.from_sensors(Sensors(sigma_xy_mm=2.0, sigma_v_mm_s=10.0))
    assert (measured.kind, measured.sigma_v_m_s) == ("velocity_sensor", pytest.approx(0.01))
    assert cn.SENSORS[cn.PRIMARY] == FILTERED, "the claims' primary case is the robot's sensor"


@pytest.mark.parametrize("observer", OBSERVERS)
def test_filtered_std_matches_frequency_integral(observer: str) -> None:
    """Primary case: the Lyapunov std of F^ and tau equals the Parseval integral within the
    quadrature's error bound (and 1e-9 relative for rounding in the balanced Lyapunov solve)."""
    loop = nz.noise_loop(observer, 5.0, FILTERED, 0.01, Kp=32.0, Kd=5.02)
    lyap = nz.output_std(loop, FILTERED.sigmas)
    freq, err = _frequency_std(loop, FILTERED.sigmas)
    assert np.all(np.abs(lyap - freq) <= 10.0 * err + 1e-9 * freq), (
        f"{observer}: Lyapunov {lyap} vs Parseval {freq} (+- {err})"
    )


def _std_se(x: np.ndarray) -> float:
    """Relative standard error of the sample std of a correlated stationary sequence,
    sqrt((1 + 2 sum rho_k^2) / (2 N)) (Bartlett)."""
    x = x - x.mean()
    n = x.size
    f = np.fft.rfft(x, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[:n] / (x.var() * n)
    m = min(n // 4, 5000)
    return math.sqrt((1.0 + 2.0 * float(np.sum(ac[1:m] ** 2))) / (2.0 * n))


@pytest.mark.parametrize("observer", OBSERVERS)
def test_filtered_std_matches_sampled_robot(observer: str) -> None:
    """The sampled robot's own loop (continuous plant, ZOH, the OPTITRACK sensors drawn and
    filtered by omr_freq.sampled, 150 s): std of F^ and tau within 4 standard errors of the
    analytic primary case (measured within 1-1.5: one seed, so all deviate alike)."""
    r = simulate_sampled_channel(
        observer, LPD(32.0, 5.02), ConstantReference((0.0,)), duration=150.0, disturbance=None,
        Ts=0.01, sensors=OPTITRACK, seed=11,
    )  # fmt: skip
    analytic = nz.noise_std(observer, 5.0, 0.01, FILTERED, Kp=32.0, Kd=5.02)
    for name, got, want in (
        ("F_hat", r.F_hat[200:, 0], analytic.std_F_hat_N),
        ("tau", r.tau[200:, 0], analytic.std_tau_N),
    ):
        rel = got.std() / want - 1.0
        assert abs(rel) < 4 * _std_se(got), f"{observer} {name}: {got.std():.4g} vs {want:.4g}"


# --- the noise claims, pinned -------------------------------------------------------------------


@pytest.fixture(scope="module")
def drawback():
    return cn.seso_noise_drawback()


@pytest.fixture(scope="module")
def advantage():
    return cn.equal_noise_advantage()


def test_drawback_numbers_by_parseval(drawback) -> None:
    """The claim's primary stds of F^ against the Parseval integral of the loop built here from
    the sensors, gains and sample time the claim names (not from the claim's code)."""
    m, Ts = drawback.measured, 0.01
    # The case rebuilt here is the claim's: its sensors, loop, sample time and wo.
    assert cn.SENSORS[cn.PRIMARY] == FILTERED and cn.LOOP == LPD(32.0, 5.02)
    assert (cn.TS_S, cn.WO) == (Ts, 5.0)
    for o in OBSERVERS:
        loop = nz.noise_loop(o, 5.0, FILTERED, Ts, Kp=32.0, Kd=5.02)
        (std_f, _), (err, _) = _frequency_std(loop, FILTERED.sigmas)
        got = m[f"std_F_hat_{o}_filtered"]
        assert abs(got - std_f) <= 10 * err + 1e-9 * std_f, f"{o}: claim {got} vs {std_f}"


def test_drawback_sec4_variant_is_flagged(drawback) -> None:
    """The filtered velocity in the Sec. 4 loop (81, 18): SESO's loop has a pole pair of damping
    below 0.05, by the eigenvalues computed here (poles at z = 0 exactly, the one-sample delays,
    have no damping ratio); the claim reports the same damping."""
    loop = nz.noise_loop("seso", 5.0, FILTERED, 0.01, Kp=81.0, Kd=18.0)
    z = np.linalg.eigvals(np.asarray(loop.A)).astype(complex)
    s = np.log(z[z != 0.0]) / 0.01
    zeta = float(np.min(-s.real / np.abs(s)))
    assert 0.0 < zeta < 0.05, f"least damping {zeta}"
    assert drawback.measured["min_damping_seso_filtered_sec4_loop"] == pytest.approx(zeta)
    assert "refused" in drawback.explanation


def test_advantage_matched_wo_by_parseval(drawback, advantage) -> None:
    """At the claim's matched wo, TESO's and RESO's std of F^ (Parseval, independent of the
    Lyapunov solver that found the wo) equals SESO's at wo = 5 rad/s within 1e-7 relative (the
    root finder stops at rtol 1e-13 in wo; the std's slope in wo is of order 1)."""
    target = drawback.measured["std_F_hat_seso_filtered"]
    for o in ("teso", "reso"):
        wo = advantage.measured[f"wo_{o}_filtered"]
        loop = nz.noise_loop(o, wo, FILTERED, 0.01, Kp=32.0, Kd=5.02)
        (std_f, _), _ = _frequency_std(loop, FILTERED.sigmas)
        assert std_f == pytest.approx(target, rel=1e-7), f"{o} at wo = {wo}: {std_f} vs {target}"


def test_advantage_peaks_match_closed_forms(advantage) -> None:
    """The initial-error peaks against the observers' free error responses (Eqs. 3-7), in closed
    form at the claim's matched wo (e0 = 0.2 m, v0 = 0.2 m/s, M the x-channel mass):

    * TESO, posture: e_f = -M wo^3 e0 t (1 - wo t / 2) e^(-wo t), peak 0.2306 M wo^2 e0 at
      wo t = 2 - sqrt 2;
    * TESO, velocity: e_f = -M wo^3 v0 t^2 / 2 e^(-wo t), peak 2 e^-2 M wo v0 at wo t = 2;
    * RESO, velocity: e_f = -M wo^2 v0 t e^(-wo t), peak M wo v0 / e at wo t = 1;
    * SESO: neither error enters x~2' = -wo x~2 (Eq. 12): zero, to the runs' integration error.

    The runs are sampled every h = 1 ms: the grid peak lies below the true one by at most
    max|e_f''| h^2 / 8 (plus the integration error, 1e-6 relative at rtol 1e-9).
    """
    m, M = advantage.measured, RobotParams().M_channel("x")
    e0, v0 = scenario("peaking-posture").q0[0], scenario("peaking-velocity").q_dot0[0]
    h = scenario("peaking-posture").dt_output
    u = 2.0 - math.sqrt(2.0)
    cases = {
        # key: (closed-form peak, max |e_f''|: scale wo^2 times max |g''| of the shape g(wo t))
        "posture_peak_teso": (lambda w: M * e0 * w**2 * (u - u * u / 2) * math.exp(-u), 3.0),
        "velocity_peak_teso": (lambda w: 2.0 * math.exp(-2.0) * M * w * v0, 1.0),
        "velocity_peak_reso": (lambda w: M * w * v0 / math.e, 2.0),
    }
    scale = {
        "posture_peak_teso": M * e0,
        "velocity_peak_teso": M * v0,
        "velocity_peak_reso": M * v0,
    }
    for kind in cn.SENSORS:
        for key, (peak, g2) in cases.items():
            o = key.rsplit("_", 1)[1]
            w = m[f"wo_{o}_{kind}"]
            exact = peak(w)
            shape_power = 4 if key.startswith("posture") else 3
            grid = scale[key] * w**shape_power * g2 * h**2 / 8.0
            got = m[f"{key}_{kind}"]
            assert exact - grid - 1e-6 * exact <= got <= exact * (1 + 1e-6), (
                f"{key} ({kind}, wo = {w:.4g}): {got} vs closed form {exact} (grid {grid:.3g})"
            )
        assert m[f"posture_peak_seso_{kind}"] < cn.SAME_N
        assert m[f"velocity_peak_seso_{kind}"] < cn.SAME_N


def _closed_form_speed(order: int, wo: float, omega: list[float]) -> tuple[list, float, float]:
    """F^/F = (wo / (s + wo))^k (Eqs. 33-36, k = 3, 2, 1): phase -k atan(omega / wo) in deg,
    half-power bandwidth wo sqrt(2^(1/k) - 1), and the 10-90 % rise time from the step response
    P(k, wo t) (regularized lower incomplete gamma, an Erlang CDF)."""
    import scipy.optimize
    import scipy.special

    phase = [-order * math.degrees(math.atan(w / wo)) for w in omega]
    bw = wo * math.sqrt(2.0 ** (1.0 / order) - 1.0)

    def t_at(level: float) -> float:
        f = lambda t: scipy.special.gammainc(order, wo * t) - level  # noqa: E731
        return scipy.optimize.brentq(f, 0.0, 50.0 / wo, xtol=1e-15, rtol=1e-14)

    return phase, bw, t_at(0.9) - t_at(0.1)


def test_advantage_speed_metrics_match_closed_forms(advantage) -> None:
    """Phase, bandwidth and rise time of every observer at its matched wo, every sensor case,
    against the closed forms; then the verdict recounted from the closed forms and the peaks.

    Tolerances: phase and bandwidth to rounding (Brent to 1e-14); the rise time comes from
    python-control's step_info on a 4001-point grid over 30/wo, each crossing off by at most
    one step, so two steps."""
    m = advantage.measured
    order = {"teso": 3, "reso": 2, "seso": 1}
    omega = [1.0, 2.0, 5.0]
    won = {}
    for kind in cn.SENSORS:
        ref = {}
        for o in OBSERVERS:
            wo = m[f"wo_{o}_{kind}"]
            ref[o] = _closed_form_speed(order[o], wo, omega)
            phase, bw, rise = ref[o]
            for w, ph in zip(omega, phase, strict=True):
                assert m[f"phase_at_{w:g}_{o}_{kind}"] == pytest.approx(ph, abs=1e-9)
            assert m[f"bandwidth_{o}_{kind}"] == pytest.approx(bw, rel=1e-9), f"{o}/{kind}"
            step = (30.0 / wo) / 4000
            assert abs(m[f"rise_time_{o}_{kind}"] - rise) <= 2 * step, f"{o}/{kind} rise"
        won[kind] = (
            all(ref["seso"][0][i] >= max(ref[o][0][i] for o in OBSERVERS) for i in range(3)),
            ref["seso"][1] >= max(r[1] for r in ref.values())
            and ref["seso"][2] <= min(r[2] for r in ref.values()),
            all(
                m[f"{k}_seso_{kind}"] <= min(m[f"{k}_{o}_{kind}"] for o in OBSERVERS) + cn.SAME_N
                for k in ("posture_peak", "velocity_peak")
            ),
        )
    n = sum(won[cn.PRIMARY])
    expected = "holds" if n == 3 else ("partly" if n else "fails")
    assert advantage.verdict == expected, f"{advantage.verdict}: groups won {won[cn.PRIMARY]}"


# --- bad input --------------------------------------------------------------------------------

BAD_SENSOR = [
    ({"sigma_q_m": -0.001}, "`sigma_q_m`"),
    ({"sigma_q_m": float("nan")}, "`sigma_q_m`"),
    ({"sigma_v_m_s": -1.0}, "`sigma_v_m_s`"),
    ({"sigma_v_m_s": float("inf")}, "`sigma_v_m_s`"),
    ({"kind": "sonar"}, "`kind`"),
    ({"kind": "velocity_sensor", "velocity_filter_rad_s": 30.0}, "`velocity_filter_rad_s`"),
    ({"kind": "position_only", "velocity_filter_rad_s": -3.0}, "`velocity_filter_rad_s`"),
    ({"velocity_filter_damping": 0.0}, "`velocity_filter_damping`"),
    ({"velocity_filter_method": "euler"}, "`velocity_filter_method`"),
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
    with pytest.raises(ParameterError, match="`velocity_filter_method`"):
        nz.velocity_filter(0.01, 30.0, method="bilinear")


def test_bad_sensor_conversions() -> None:
    with pytest.raises(ParameterError, match="`sensors`"):
        nz.SensorModel.from_sensors(FILTERED)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="`channel`"):
        nz.SensorModel.from_sensors(OPTITRACK, "z")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="`kind`"):
        SENSORS["velocity_sensor"].velocity_path(0.01)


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
