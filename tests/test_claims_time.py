"""Tests of omr_freq.claims_time: each claim's numbers pinned to a computation independent of the
claim's code (closed forms, matrix exponentials of the linear channels written here by hand from
the paper's equations, a separate scipy integration of the robot), and the verdicts from them.

Tolerances. The claims run at the scenarios' default rtol = 1e-9 (``RTOL``). An adaptive
integrator's global error over these damped loops (10^3 to 10^4 steps) stays below 10^3 times its
per-step tolerance: a quantity of scale S is compared to ``GLOBAL * S`` with ``GLOBAL = 1e3 RTOL``.
Sampled maxima and interpolated crossings on the 1 ms output grid add the grid terms stated at
each assertion.
"""

from __future__ import annotations

import inspect
import itertools
import math

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from omr_freq.analysis.metrics import integral_abs, settling_time
from omr_freq.params import RobotParams
from omr_freq.studies.ren2020.claims import VERDICTS, Claim
from omr_freq.studies.ren2020.claims_time import (
    PAPER_TABLE2,
    PAPER_TABLE3,
    TIME_DOMAIN_CLAIM_IDS,
    TIME_DOMAIN_CLAIMS,
    corner_bands,
)
from omr_freq.studies.ren2020.scenarios import HeldGaussian, Sine, Step, run_scenario, scenario

CONTRACT_IDS = (
    "fig6-no-posture-peaking",
    "fig7-seso-almost-no-peaking",
    "fig6-7-faster-convergence",
    "fig8-accuracy-50pct",
    "fig9-stochastic",
    "theorem1-bound",
    "theorem2-bound",
    "table2-circle",
    "table3-square",
    "npd-contribution",
    "fig11-teso-initial-peaking",
    "fig12-square-corners",
)
P = RobotParams()
RTOL = inspect.signature(run_scenario).parameters["rtol"].default
GLOBAL = 1e3 * RTOL


@pytest.fixture(scope="module")
def ledger() -> dict[str, Claim]:
    """Every time-domain claim, evaluated once for the module."""
    return {c.id: c for c in (f() for f in TIME_DOMAIN_CLAIMS)}


# --- independent models, written from the paper's equations ------------------------------------


def _observer(name: str, wo: float, M: float) -> tuple[np.ndarray, ...]:
    """(A, B_y, B_tau, C, D_y) of one channel, y = q for TESO (Eqs. 3-4), y = q' otherwise.

    SESO (Eqs. 6-7) with z = x^2 - wo (y - x^1): x^1' = z + tau/M + 2 wo (y - x^1),
    z' = wo^2 (y - x^1), F^ = -M x^2 = -M z - M wo (y - x^1), worked out by hand.
    """
    if name == "teso":
        A = np.array([[-3 * wo, 1.0, 0.0], [-3 * wo**2, 0.0, 1.0], [-(wo**3), 0.0, 0.0]])
        return A, np.array([3 * wo, 3 * wo**2, wo**3]), np.array([0, 1 / M, 0]), \
            np.array([0.0, 0.0, -M]), 0.0  # fmt: skip
    A = np.array([[-2 * wo, 1.0], [-(wo**2), 0.0]])
    if name == "reso":
        return A, np.array([2 * wo, wo**2]), np.array([1 / M, 0]), np.array([0.0, -M]), 0.0
    return A, np.array([2 * wo, wo**2]), np.array([1 / M, 0]), np.array([M * wo, -M]), -M * wo


def _channel_loop(name: str, wo: float, M: float, Kp: float, Kd: float, c: float):
    """One channel in closed loop with an LPD, M q'' + c q' + d = tau, tau = F^ + M (-Kp e -
    Kd e'), X = [q, q', z, qd, qd', d] with qd'' = 0 and d constant: X' = A X, F^ = f X."""
    A_o, B_y, B_t, C, D = _observer(name, wo, M)
    n = A_o.shape[0]
    N = n + 5
    iz, iqd, iqv, idist = slice(2, 2 + n), n + 2, n + 3, n + 4
    sy = np.zeros(N)
    sy[0 if name == "teso" else 1] = 1.0
    f = np.zeros(N)
    f[iz] = C
    f += D * sy
    k_tau = f.copy()
    k_tau[[0, iqd, 1, iqv]] += [-M * Kp, M * Kp, -M * Kd, M * Kd]
    A = np.zeros((N, N))
    A[0, 1] = 1.0
    A[1] = k_tau / M
    A[1, 1] -= c / M
    A[1, idist] -= 1.0 / M
    A[iz] = np.outer(B_y, sy) + np.outer(B_t, k_tau)
    A[iz, iz] += A_o
    A[iqd, iqv] = 1.0
    return A, f


def _initial(name: str, wo: float, q0: float, v0: float, qd0: float, qv0: float, d0: float):
    """Zero estimates: z = 0, except SESO's z2(0) = x^2(0) - wo (y(0) - x^1(0)) = -wo q'(0)."""
    n = 3 if name == "teso" else 2
    z = np.zeros(n)
    if name == "seso":
        z[1] = -wo * v0
    return np.concatenate([[q0, v0], z, [qd0, qv0, d0]])


def _theta_channel(name: str, ctrl: tuple[float, float], traj: str):
    """The theta channel of the robot (decoupled: M3 theta'' + 3 p1 L0^2 theta' = tau_theta)
    integrated by matrix exponential on the run's grid, the square's corners as restarts."""
    sc = scenario(traj)
    r = run_scenario(traj, name, "lpd")
    A, _f = _channel_loop(name, sc.wo, P.M_diag[2], *ctrl, 3 * P.p1 * P.L0**2)
    _, qd_dot, _ = sc.reference(0.0)
    X = _initial(name, sc.wo, 0.0, 0.0, 0.0, float(qd_dot[2]), 0.0)
    dt = sc.dt_output
    Phi = scipy.linalg.expm(A * dt)
    out = [X]
    for k in range(1, round(sc.duration / dt) + 1):
        X = Phi @ X
        out.append(X)
        corner = [b for b in r.breakpoints if abs(k * dt - b) < dt / 2]
        if corner:  # the right limit: qd' of the next side, the rest continuous
            X = X.copy()
            X[-2] = float(sc.reference(corner[0], corner[0] + dt / 2)[1][2])
            out.append(X)
    Xs = np.array(out)
    assert Xs.shape[0] == r.t.size, "the same grid as the run, corners twice"
    return r.t, Xs[:, 0] - Xs[:, -3]


def _coriolis(theta_dot: float) -> np.ndarray:
    """C(theta') of Eq. (1)."""
    a, b = 1.5 * P.p1, 1.5 * P.p0 * theta_dot
    return np.array([[a, b, 0.0], [-b, a, 0.0], [0.0, 0.0, 3 * P.p1 * P.L0**2]])


def _npd_gains(e: np.ndarray, e_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (10) with the experiments' wc = 2.5, alpha = 100, beta = 1.5."""
    wc, alpha, beta = 2.5, 100.0, 1.5
    p0, d0 = wc**2, 2 * wc
    s = 1.0 / (1.0 + beta * np.exp(-alpha * e * e_dot))
    return p0 + 10 * p0 * s, d0 + 0.01 * d0 * s


def _robot_loop(name: str, ctrl: str, traj: str, t_end: float):
    """The robot (M q'' + C(theta') q' = tau, B cancelled by u = B^-1 tau) with three observers
    and the controller, integrated by scipy's DOP853 at rtol 1e-11, piece by piece between the
    reference's jumps; sampled on the run's grid up to ``t_end``. Returns (t, e, e_f)."""
    sc = scenario(traj)
    r = run_scenario(traj, name, ctrl)
    M = P.M_diag
    obs = [_observer(name, sc.wo, m) for m in M]
    n = obs[0][0].shape[0]
    lpd = (sc.lpd.Kp, sc.lpd.Kd)

    def f_hat(q, v, z):
        y = q if name == "teso" else v
        return np.array([o[3] @ z[j * n : (j + 1) * n] + o[4] * y[j] for j, o in enumerate(obs)])

    def rhs(t, x, piece):
        q, v, z = x[:3], x[3:6], x[6:]
        qd, qv, qa = sc.reference(t, piece)
        e, ed = q - qd, v - qv
        kp, kd = _npd_gains(e, ed) if ctrl == "npd" else (lpd[0], lpd[1])
        tau = f_hat(q, v, z) + M * (qa - kp * e - kd * ed)
        y = q if name == "teso" else v
        zd = [
            o[0] @ z[j * n : (j + 1) * n] + o[1] * y[j] + o[2] * tau[j] for j, o in enumerate(obs)
        ]
        return np.concatenate([v, (tau - _coriolis(v[2]) @ v) / M, *zd])

    z0 = np.zeros(3 * n)
    if name == "seso":
        z0[1::2] = -sc.wo * np.array(sc.q_dot0)
    x = np.concatenate([sc.q0, sc.q_dot0, z0])
    edges = [0.0, *(b for b in r.breakpoints if b < t_end), t_end]
    ts, es, efs = [], [], []
    for a, b in itertools.pairwise(edges):
        # The piece [a, b]: from the right limit at a to the left limit at b.
        i0 = 0 if a == 0.0 else int(np.flatnonzero(r.t == a)[1])
        i1 = int(
            np.flatnonzero(r.t == b)[0] if b in r.breakpoints else np.flatnonzero(r.t <= b)[-1]
        )
        te = r.t[i0 : i1 + 1]
        mid = 0.5 * (a + b)
        sol = solve_ivp(rhs, (a, b), x, method="DOP853", t_eval=te, args=(mid,), rtol=1e-11,
                        atol=1e-12)  # fmt: skip
        q, v, z = sol.y[:3].T, sol.y[3:6].T, sol.y[6:].T
        ts.append(te)
        es.append(q - np.array([sc.reference(t, mid)[0] for t in te]))
        F = np.array([_coriolis(vv[2]) @ vv for vv in v])
        efs.append(np.array([f_hat(*s) for s in zip(q, v, z, strict=True)]) - F)
        x = sol.y[:, -1]
    return np.concatenate(ts), np.concatenate(es), np.concatenate(efs)


# --- structure ---------------------------------------------------------------------------------


def test_ids_are_the_contract(ledger: dict[str, Claim]) -> None:
    """The contracted ids, in order, each from its own callable."""
    assert TIME_DOMAIN_CLAIM_IDS == CONTRACT_IDS, f"ids: {TIME_DOMAIN_CLAIM_IDS}"
    assert tuple(ledger) == CONTRACT_IDS, f"callables return ids {tuple(ledger)}"


def test_claims_well_formed(ledger: dict[str, Claim]) -> None:
    """Verdict, text fields, front-table fields; the explanation opens with the verdict's why."""
    for c in ledger.values():
        assert isinstance(c, Claim), f"{c!r} is not a Claim"
        assert c.verdict in VERDICTS, f"{c.id}: verdict {c.verdict!r}"
        assert c.statement and c.source and c.threshold and c.explanation, f"{c.id}: empty text"
        assert c.summary and c.our_value, f"{c.id}: summary or our_value empty"
        first = c.explanation.split(": ")[0].split(" ")[0]
        assert first.lower() == c.verdict, f"{c.id}: explanation opens with {first!r}"
        assert c.measured and all(math.isfinite(v) for v in c.measured.values()), (
            f"{c.id}: measured numbers missing or not finite"
        )


def test_reevaluation_is_identical(ledger: dict[str, Claim]) -> None:
    """Evaluating again gives the same numbers (deterministic, seeded)."""
    again = {c.id: c for c in (f() for f in TIME_DOMAIN_CLAIMS)}
    for cid, c in ledger.items():
        assert again[cid].measured == c.measured, f"{cid} changed between evaluations"


# --- Sec. 4.2: closed forms of the error dynamics ----------------------------------------------


def test_fig6_teso_peak_closed_form(ledger: dict[str, Claim]) -> None:
    """The posture error's effect on TESO's e_f is M x~03 with x~03 = e0 wo^3 t (wo t - 2)
    e^(-wo t) / 2 (from the error dynamics of Eqs. 3-4, F' = 0 for the step): its peak is
    (sqrt 2 - 1) e^(sqrt 2 - 2) e0 wo^2 M = 0.2306 e0 wo^2 M at wo t = 2 - sqrt 2."""
    c = ledger["fig6-no-posture-peaking"]
    sc = scenario("peaking-posture")
    r = run_scenario("peaking-posture", "teso", "lpd")
    M, wo, e0 = P.M_diag[0], sc.wo, sc.q0[0]
    t = r.t
    on_grid = np.abs(M * e0 * wo**3 * t * (wo * t - 2) * np.exp(-wo * t) / 2).max()
    scale = np.abs(r.e_f).max()
    got = c.measured["posture_error_effect_teso"]
    assert got == pytest.approx(on_grid, abs=GLOBAL * scale), f"TESO effect {got} vs {on_grid}"
    peak = (math.sqrt(2) - 1) * math.exp(math.sqrt(2) - 2) * e0 * wo**2 * M
    assert peak / (e0 * wo**2 * M) == pytest.approx(0.2306, abs=1e-4), "the quoted constant"
    # The sampled maximum lies below the true one by at most max|f''| dt^2 / 8 <= wo^2 peak dt^2.
    dt = sc.dt_output
    assert got == pytest.approx(peak, abs=wo**2 * peak * dt**2 + GLOBAL * scale), "peak"
    for o in ("reso", "seso"):  # their error dynamics do not contain the posture error: zero
        assert c.measured[f"posture_error_effect_{o}"] < GLOBAL * scale, f"{o} effect"
    assert c.measured["peak_over_initial_seso"] == pytest.approx(1.0, abs=GLOBAL), "e^(-wo t)"
    assert c.verdict == "holds", "RESO/SESO unaffected, TESO peaks: the stated rule holds"


def test_fig7_reso_peak_closed_form(ledger: dict[str, Claim]) -> None:
    """The velocity error v0 adds M x~2 = -M v0 wo^2 t e^(-wo t) to RESO's e_f (Eq. 5): peak
    M v0 wo / e at wo t = 1; SESO's e_f = e_f(0) e^(-wo t) (Eq. 12): peak over initial 1."""
    c = ledger["fig7-seso-almost-no-peaking"]
    sc = scenario("peaking-velocity")
    M, wo, v0 = P.M_diag[0], sc.wo, sc.q_dot0[0]
    r = run_scenario("peaking-velocity", "reso", "lpd")
    scale = np.abs(r.e_f).max()
    peak = M * v0 * wo / math.e
    dt = sc.dt_output
    got = c.measured["velocity_error_effect_reso"]
    assert got == pytest.approx(peak, abs=wo**2 * peak * dt**2 + GLOBAL * scale), "RESO peak"
    # RESO's whole e_f by matrix exponential: x~ = (v0, -F/M), x~' = [[-2wo, 1], [-wo^2, 0]] x~.
    assert isinstance(sc.disturbance, Step)
    A = np.array([[-2 * wo, 1.0], [-(wo**2), 0.0]])
    x0 = np.array([v0, -sc.disturbance.value / M])
    Phi = scipy.linalg.expm(A * dt)
    xs = [x0]
    for _ in range(r.t.size - 1):
        xs.append(Phi @ xs[-1])
    ef = M * np.array(xs)[:, 1]
    ratio = np.abs(ef).max() / abs(ef[0])
    assert c.measured["peak_over_initial_reso"] == pytest.approx(ratio, abs=GLOBAL), "RESO ratio"
    assert c.measured["peak_over_initial_seso"] == pytest.approx(1.0, abs=GLOBAL), "SESO"
    assert c.verdict == ("holds" if ratio > 1.1 else "fails"), "verdict from the closed forms"


def test_fig6_7_settling_closed_form(ledger: dict[str, Claim]) -> None:
    """SESO's e_f = -F e^(-wo t) settles into 2 % at ln(50)/wo; TESO's and RESO's, from the
    matrix exponential of their error dynamics, settle later (root of |e_f| = band)."""
    from scipy.optimize import brentq

    m = ledger["fig6-7-faster-convergence"].measured
    sc = scenario("peaking-posture")
    assert isinstance(sc.disturbance, Step)
    F, M, wo = sc.disturbance.value, P.M_diag[0], sc.wo
    band = 0.02 * F
    # Linear interpolation between 1 ms samples: crossing error <= |f''| dt^2 / (8 |f'|) < 1e-6 s.
    assert m["settling_time_seso_case1"] == pytest.approx(math.log(F / band) / wo, abs=1e-5)
    x0 = {"teso": [sc.q0[0], 0.0, -F / M], "reso": [0.0, -F / M]}
    for o, x in x0.items():
        A = _observer(o, wo, M)[0]  # driven by y - x^1: the error dynamics' matrix (F' = 0)

        def ef(t: float, A: np.ndarray = A, x: list = x) -> float:
            return abs(M * (scipy.linalg.expm(A * t) @ np.array(x))[-1]) - band

        grid = np.linspace(0.0, sc.duration, 5001)
        Phi = scipy.linalg.expm(A * (grid[1] - grid[0]))
        states = [np.array(x)]
        for _ in grid[1:]:
            states.append(Phi @ states[-1])
        vals = np.abs(M * np.array(states)[:, -1]) - band
        k = int(np.flatnonzero(vals > 0)[-1])
        exact = brentq(ef, grid[k], grid[k + 1], xtol=1e-12)
        assert m[f"settling_time_{o}_case1"] == pytest.approx(exact, abs=1e-5), f"{o} settling"
    assert ledger["fig6-7-faster-convergence"].verdict == "holds", "SESO's settles first"


def test_fig8_amplitudes_and_expm(ledger: dict[str, Claim]) -> None:
    """Steady amplitudes |1 - wo^3/(jw + wo)^3| A and |jw/(jw + wo)| A by hand; the maxima from
    the error dynamics driven by F' = A w cos(w t), integrated by matrix exponential."""
    c = ledger["fig8-accuracy-50pct"]
    m = c.measured
    sc = scenario("sinusoid")
    sine = sc.disturbance
    assert isinstance(sine, Sine)
    a, w, wo, M = sine.amplitude, sine.omega, sc.wo, P.M_diag[0]
    assert m["steady_amplitude_teso"] == pytest.approx(a * abs(1 - wo**3 / (1j * w + wo) ** 3))
    assert m["steady_amplitude_seso"] == pytest.approx(a * abs(1j * w / (1j * w + wo)))
    r = run_scenario("sinusoid", "teso", "lpd")
    dt = sc.dt_output
    err_dyn = {"teso": _observer("teso", wo, M)[0], "seso": np.array([[-wo, 1.0], [0.0, -wo]])}
    for o, A in err_dyn.items():
        n = A.shape[0]
        aug = np.zeros((n + 2, n + 2))  # [x~, cos wt, sin wt], x~_n' += -F'/M
        aug[:n, :n] = A
        aug[n - 1, n] = -a * w / M
        aug[n, n + 1], aug[n + 1, n] = -w, w
        Phi = scipy.linalg.expm(aug * dt)
        x = np.zeros(n + 2)
        x[n] = 1.0
        peak = 0.0
        for _ in range(r.t.size - 1):
            x = Phi @ x
            peak = max(peak, abs(M * x[n - 1]))
        assert m[f"max_error_{o}"] == pytest.approx(peak, abs=GLOBAL * a), f"{o} max |e_f|"
    red = 100 * (1 - m["max_error_seso"] / m["max_error_teso"])
    assert c.verdict == ("holds" if red > 50 else "fails"), "verdict from the pinned maxima"


# --- Fig. 9: the linear loop with a held disturbance, exactly ---------------------------------


def _stochastic_reference(name: str, seed: int) -> dict[str, float]:
    """RMS of the trend and tracking errors after 10/wo from the exact zero-order-hold
    recursion of the x-channel loop (F = C11 x' + d, d held, LPD)."""
    sc = scenario("stochastic").with_seed(seed)
    dist = sc.disturbance
    assert isinstance(dist, HeldGaussian)
    c11 = 1.5 * P.p1
    A, f = _channel_loop(name, sc.wo, P.M_diag[0], sc.lpd.Kp, sc.lpd.Kd, c11)
    dt = sc.dt_output
    per_hold = round(dist.hold / dt)
    Phi = scipy.linalg.expm(A * dt)
    X = _initial(name, sc.wo, sc.q0[0], sc.q_dot0[0], 0.0, 0.0, dist.samples[0])
    rows = [X]
    for k in range(1, round(sc.duration / dt) + 1):
        X = Phi @ X
        rows.append(X)
        if k % per_hold == 0 and k // per_hold < dist.samples.size:
            X = X.copy()
            X[-1] = dist.samples[k // per_hold]
    Xs = np.array(rows)
    t = dt * np.arange(Xs.shape[0])
    w = t >= 10.0 / sc.wo
    trend = Xs @ f - (c11 * Xs[:, 1] + dist.mean)

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt(np.trapezoid(x[w] ** 2, t[w]) / (t[w][-1] - t[w][0])))

    return {"trend": rms(trend), "tracking": rms(Xs[:, 0]), "scale": float(np.abs(Xs @ f).max())}


@pytest.mark.parametrize("seed", [0, 1])
def test_fig9_windowed_rms_by_zoh(ledger: dict[str, Claim], seed: int) -> None:
    """The windowed RMS trend and tracking errors equal those of the exact ZOH recursion; on
    both seeds TESO's trend error is the lower one after the transient (the reversal)."""
    m = ledger["fig9-stochastic"].measured
    ref = {o: _stochastic_reference(o, seed) for o in ("teso", "seso")}
    for o in ("teso", "seso"):
        key = f"rms_trend_error_{o}" + ("" if seed == 0 else f"_seed{seed}")
        assert m[key] == pytest.approx(ref[o]["trend"], abs=GLOBAL * ref[o]["scale"]), key
        if seed == 0:
            assert m[f"rms_tracking_error_{o}"] == pytest.approx(ref[o]["tracking"], rel=GLOBAL)
    assert ref["teso"]["trend"] < ref["seso"]["trend"], "TESO follows the trend better here"
    assert m["seeds_where_trend_holds"] < m["n_seeds"], "so the trend part cannot hold"
    assert ledger["fig9-stochastic"].verdict in ("partly", "fails"), "and the claim not fully"


# --- Sec. 3.3 ----------------------------------------------------------------------------------


def test_theorem1_ratios_closed_form(ledger: dict[str, Claim]) -> None:
    """Sinusoid: the steady |x~2| over sigma_2 is wo / sqrt(wo^2 + w^2); ramp: x~1 tends to
    -slope / (M wo^2) (1 - (1 + wo t) e^(-wo t)), the bound itself."""
    m = ledger["theorem1-bound"].measured
    sc = scenario("sinusoid")
    assert isinstance(sc.disturbance, Sine)
    wo, w, dt = sc.wo, sc.disturbance.omega, sc.dt_output
    # Sampled maximum of a sinusoid: relative (w dt)^2 / 8; transient after 5 s: e^(-5 wo).
    tol = (w * dt) ** 2 / 8 + math.exp(-5 * wo) + GLOBAL
    assert m["ratio_sinusoid"] == pytest.approx(wo / math.hypot(wo, w), rel=tol), "sinusoid"
    assert m["ratio_ramp"] == pytest.approx(1.0, abs=GLOBAL), "ramp reaches the bound"
    assert ledger["theorem1-bound"].verdict == "holds", "no ratio above 1"


def test_theorem2_sinusoid_counterexample_closed_form(ledger: dict[str, Claim]) -> None:
    """On the sinusoid e' = s/(s^2 + kd0 s + kp0) x~2, x~2 = -s F / (M (s + wo)): its steady
    amplitude and rho of Eq. (32) by hand (E(0) = 0, lambda = A w / (M wo)) give the ratio."""
    m = ledger["theorem2-bound"].measured
    sc = scenario("sinusoid")
    sine = sc.disturbance
    assert isinstance(sine, Sine)
    a, w, wo, M = sine.amplitude, sine.omega, sc.wo, P.M_diag[0]
    wc = 2.5
    kp0, kd0 = wc**2 + 10 * wc**2 / 2.5, 2 * wc + 0.01 * 2 * wc / 2.5
    x2 = a * w / (M * abs(1j * w + wo))
    loop = abs(kp0 - w**2 + 1j * kd0 * w)
    lam = a * w / (M * wo)
    rho_vel = lam / wc**6
    kp_max, dkd = 11 * wc**2, 0.01 * 2 * wc
    rho_pos = lam * math.exp(dkd) / kp_max + lam * (2 * wc + dkd + 1) / (kp_max * wc**6)
    ratio = max(w * x2 / loop / rho_vel, x2 / loop / rho_pos)
    assert m["counterexample_rho"] == pytest.approx(rho_vel, rel=1e-12), "rho by hand"
    r = run_scenario("sinusoid", "seso", "npd")
    # The NPD's gains stay within delta of the nominal ones; the steady amplitude moves by at
    # most a few delta; the transient left at 5 s is e^(-5 kd0 / 2).
    delta = float(np.abs(r.Kp / kp0 - 1).max() + np.abs(r.Kd / kd0 - 1).max())
    tol = 10 * delta + math.exp(-5 * kd0 / 2) + (w * sc.dt_output) ** 2 / 8 + GLOBAL
    assert m["ratio_sinusoid"] == pytest.approx(ratio, rel=tol), f"ratio vs {ratio}"
    assert ratio > 1, "the printed bound is exceeded: a real counterexample"
    assert ledger["theorem2-bound"].verdict == "fails", "so the claim fails"


def test_theorem2_square_windows_exclude_jumps(ledger: dict[str, Claim]) -> None:
    """The square's windows hold no sample after a jump of qd': the observed |e'| stays far
    below the jumps (0.1 m/s, pi/10 rad/s) that the old rule counted."""
    m = ledger["theorem2-bound"].measured
    assert m["ratio_square"] < 1, f"square ratio {m['ratio_square']}"
    assert m["ratio_circle_steady_f_h"] > 1, "the circle with the steady-state f_h exceeds rho"
    assert m["f_h_y_circle_steady"] < m["f_h_y_circle_whole_run"], "start-up F' is larger"


# --- Sec. 5: the decoupled theta channel by matrix exponential --------------------------------


@pytest.mark.parametrize(("cid", "traj"), [("table2-circle", "circle"),
                                           ("table3-square", "square")])  # fmt: skip
def test_tables_theta_indices_by_expm(ledger: dict[str, Claim], cid: str, traj: str) -> None:
    """TESO + LPD's IAEtheta and MAEtheta from the theta channel integrated exactly; the
    paper's numbers are carried unchanged beside ours."""
    m = ledger[cid].measured
    lpd = scenario(traj).lpd
    t, e = _theta_channel("teso", (lpd.Kp, lpd.Kd), traj)
    scale = np.abs(e).max()
    assert m["mae_theta_teso_lpd"] == pytest.approx(scale, abs=GLOBAL * scale), "MAEtheta"
    iae = integral_abs(t, e)
    assert m["iae_theta_teso_lpd"] == pytest.approx(iae, abs=GLOBAL * scale * t[-1]), "IAEtheta"
    paper = PAPER_TABLE2 if traj == "circle" else PAPER_TABLE3
    keys = ("iae_xy", "iae_theta", "mae_xy", "mae_theta")
    for i, k in enumerate(keys):
        assert m[f"paper_{k}_teso_lpd"] == paper["teso_lpd"][i], f"{cid}: paper TESO {k}"
        assert m[f"paper_{k}_seso_npd"] == paper["seso_npd"][i], f"{cid}: paper SESO {k}"


def test_npd_contribution_lpd_entries_by_expm(ledger: dict[str, Claim]) -> None:
    """The LPD columns of the matrix (theta channel, TESO and SESO) from the exact theta channel;
    the NPD's share is computed from that matrix."""
    m = ledger["npd-contribution"].measured
    for traj in ("circle", "square"):
        lpd = scenario(traj).lpd
        for o in ("teso", "seso"):
            t, e = _theta_channel(o, (lpd.Kp, lpd.Kd), traj)
            scale = np.abs(e).max()
            got = m[f"{traj}_{o}_lpd_iae_theta"]
            assert got == pytest.approx(integral_abs(t, e), abs=GLOBAL * scale * t[-1]), (traj, o)
        share = math.sqrt(
            m[f"{traj}_teso_lpd_iae_theta"] / m[f"{traj}_teso_npd_iae_theta"]
            * m[f"{traj}_seso_lpd_iae_theta"] / m[f"{traj}_seso_npd_iae_theta"]
        )  # fmt: skip
        assert m[f"npd_share_{traj}_iae_theta"] == pytest.approx(share, rel=1e-12), "share"
    assert len([k for k in m if k.startswith(("circle_", "square_")) and "fraction" not in k]) \
        == 48, "2 trajectories x 3 observers x 2 controllers x 4 indices"  # fmt: skip


def test_fig11_by_separate_integration(ledger: dict[str, Claim]) -> None:
    """The early peaks of TESO + LPD and SESO + NPD on the circle from a separate scipy
    integration of the robot loop written here."""
    m = ledger["fig11-teso-initial-peaking"].measured
    t_early = 10.0 / scenario("circle").wo
    for o, c in (("teso", "lpd"), ("seso", "npd")):
        _, _, ef = _robot_loop(o, c, "circle", t_early)
        r = run_scenario("circle", o, c)
        scale = np.abs(r.F_hat).max()
        peak = np.abs(ef[:, 0]).max()
        assert m[f"initial_peak_{o}"] == pytest.approx(peak, abs=GLOBAL * scale), f"{o} peak"


def test_fig12_corners_by_separate_integration(ledger: dict[str, Claim]) -> None:
    """Overshoot and settling after the start and the first corner, per axis, for TESO + LPD
    and SESO + NPD, from a separate scipy integration (and the theta channel exactly)."""
    m = ledger["fig12-square-corners"].measured
    bands = corner_bands(P)
    lpd = scenario("square").lpd
    for o, c in (("teso", "lpd"), ("seso", "npd")):
        t, e, _ = _robot_loop(o, c, "square", 20.0)
        first = np.flatnonzero(t == 10.0)
        pieces = {0.0: slice(0, first[0] + 1), 10.0: slice(first[1], None)}
        for tk, sl in pieces.items():
            for j, ch in enumerate(("x", "y", "theta")):
                key = f"{o}_{c}_overshoot_{ch}_t{tk:g}"
                if key not in m:
                    continue
                scale = np.abs(e[sl, j]).max()
                assert m[key] == pytest.approx(scale, abs=GLOBAL * scale), key
                ts = settling_time(t[sl], e[sl, j], bands[ch]) - tk
                # The crossing moves by the integration error over the slope there.
                i = sl.start + int(np.searchsorted(t[sl], tk + ts))
                slope = abs(e[i, j] - e[i - 1, j]) / (t[i] - t[i - 1])
                tol = 2 * GLOBAL * scale / slope
                assert m[f"{o}_{c}_settling_{ch}_t{tk:g}"] == pytest.approx(ts, abs=tol), key
    t, e = _theta_channel("teso", (lpd.Kp, lpd.Kd), "square")
    k = np.flatnonzero(t == 20.0)[1]
    assert m["teso_lpd_overshoot_theta_t20"] == pytest.approx(np.abs(e[k:np.flatnonzero(
        t == 30.0)[0] + 1]).max(), rel=GLOBAL), "theta, exact"  # fmt: skip
    holds = m["overshoot_better_n"] == m["n_cases"] == m["settling_better_n"]
    assert (ledger["fig12-square-corners"].verdict == "holds") == holds, "verdict from counts"
