"""The time-domain claims of the ledger (Secs. 3.3, 4.2, 5), each computed from simulations.

:data:`TIME_DOMAIN_CLAIMS` is a tuple of zero-argument callables, each returning an
:class:`omr_freq.claims.Claim` whose verdict follows from the numbers computed at that call. The
simulations behind them are cached (pure functions of hashable arguments), so the whole tuple
evaluates in a few seconds after the first call. No scenario is tuned to make a claim pass: the
scenarios are those of :mod:`omr_freq.scenarios`, with the paper's parameters and the readings
stated there; a threshold that is a choice of ours (what counts as "peaking", "almost no") is
given in the claim's ``threshold``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from functools import cache
from typing import TYPE_CHECKING

import numpy as np

from .metrics import estimation_indices, rms, tracking_indices
from .model import coriolis_matrix
from .params import OBSERVERS
from .scenarios import run, run_scenario, scenario
from .simulate import SimulationResult
from .stability import standard_checks

if TYPE_CHECKING:
    from .claims import Claim

__all__ = ["TIME_DOMAIN_CLAIMS", "TIME_DOMAIN_CLAIM_IDS"]

#: The paper's experimental indices (Tables 2 and 3): (IAExy, IAEtheta, MAExy, MAEtheta).
PAPER_TABLE2 = {
    "teso_lpd": (1.1194, 0.4794, 0.0961, 0.0932),
    "seso_npd": (0.2669, 0.2556, 0.0471, 0.0558),
}
PAPER_TABLE3 = {
    "teso_lpd": (1.0624, 1.7185, 0.0623, 0.2057),
    "seso_npd": (0.3110, 0.3957, 0.0306, 0.0705),
}
_INDICES = ("iae_xy", "iae_theta", "mae_xy", "mae_theta")
#: Two runs whose e_f differ by less than this (N) are the same: different trajectories integrated
#: at rtol = 1e-9 give e_f differences of order 1e-8 N (measured 2.5e-8 N on Fig. 6).
_SAME_N = 1e-6
#: Seeds over which the stochastic claim is evaluated (seed 0 is the scenario's default).
STOCHASTIC_SEEDS = (0, 1, 2)


def _claim(**kw: object) -> Claim:
    from .claims import Claim  # lazily: claims may import this module

    return Claim(**kw)  # type: ignore[arg-type]


# --- cached runs -------------------------------------------------------------------------------


@cache
def _without_posture_error(name: str, observer: str, controller: str) -> SimulationResult:
    """The scenario with the posture estimate equal to the true initial posture."""
    sc = scenario(name)
    return run(sc, sc.observer(observer).with_initial_estimates(q_hat0=sc.q0), controller)


@cache
def _channel_without_posture_error(name: str, observer: str) -> SimulationResult:
    """Sec. 4.2 case with the robot at x(0) = 0 (no posture estimation error), same rest."""
    sc = scenario(name)
    return run(replace(sc, q0=(0.0,)), observer, "lpd")


def _peak_ratio(r: SimulationResult, channel: str = "x") -> tuple[float, float]:
    m = estimation_indices(r, channel)
    return m["max_abs_estimation_error"], abs(m["initial_estimation_error"])


# --- Sec. 4.2 ----------------------------------------------------------------------------------


def fig6_no_posture_peaking() -> Claim:
    """Fig. 6: RESO and SESO eliminate the peaking caused by the posture estimation error."""
    measured: dict[str, float] = {}
    for o in OBSERVERS:
        r = run_scenario("peaking-posture", o, "lpd")
        peak, initial = _peak_ratio(r)
        base = _channel_without_posture_error("peaking-posture", o)
        measured[f"max_abs_estimation_error_{o}"] = peak
        measured[f"peak_over_initial_{o}"] = peak / initial
        measured[f"posture_error_effect_{o}"] = float(np.abs(r.e_f[:, 0] - base.e_f[:, 0]).max())
    free = all(
        measured[f"posture_error_effect_{o}"] < _SAME_N
        and measured[f"peak_over_initial_{o}"] <= 1.0 + 1e-6
        for o in ("reso", "seso")
    )
    teso_peaks = measured["peak_over_initial_teso"] > 1.0 + 1e-6
    return _claim(
        id="fig6-no-posture-peaking",
        source="Fig. 6, Sec. 4.2.1 (case 1); Remark 2",
        statement="RESO and SESO completely eliminate the initial peaking caused by the initial "
        "posture estimation error (0.2 m, velocity error 0, f_x = 10 N step).",
        measured=measured,
        threshold="RESO and SESO: e_f identical (to 1e-6 N, the integration error) with and "
        "without the 0.2 m posture "
        "error, and max |e_f| not above its initial value |e_f(0)| = 10 N; TESO, for contrast, "
        "above it",
        verdict="holds" if free and teso_peaks else "fails",
        explanation=(
            f"max |e_f| = {measured['max_abs_estimation_error_teso']:.1f} N (TESO, "
            f"{measured['peak_over_initial_teso']:.1f} x the initial 10 N), "
            f"{measured['max_abs_estimation_error_reso']:.2f} N (RESO), "
            f"{measured['max_abs_estimation_error_seso']:.2f} N (SESO). The posture error changes "
            f"TESO's e_f by up to {measured['posture_error_effect_teso']:.1f} N and RESO's and "
            "SESO's by nothing: they are driven by the velocity, so the posture error never "
            "enters them (structural, not a matter of gains)."
        ),
    )


def fig7_seso_almost_no_peaking() -> Claim:
    """Fig. 7: with a velocity estimation error, RESO peaks and SESO almost does not."""
    measured: dict[str, float] = {}
    for o in OBSERVERS:
        r = run_scenario("peaking-velocity", o, "lpd")
        peak, initial = _peak_ratio(r)
        r1 = run_scenario("peaking-posture", o, "lpd")
        measured[f"max_abs_estimation_error_{o}"] = peak
        measured[f"peak_over_initial_{o}"] = peak / initial
        measured[f"velocity_error_effect_{o}"] = float(np.abs(r.e_f[:, 0] - r1.e_f[:, 0]).max())
    reso_peaks = measured["peak_over_initial_reso"] > 1.1
    seso_almost_none = measured["peak_over_initial_seso"] <= 1.05
    verdict = "holds" if reso_peaks and seso_almost_none else "fails"
    M = scenario("peaking-velocity").observer("seso").M[0]
    return _claim(
        id="fig7-seso-almost-no-peaking",
        source="Fig. 7, Sec. 4.2.1 (case 2)",
        statement="Once an initial velocity estimation error exists (0.2 m/s, with 0.2 m posture "
        "error) RESO shows initial peaking, while SESO estimates the disturbance with almost no "
        "peaking.",
        measured=measured,
        threshold="RESO: max |e_f| > 1.1 |e_f(0)| (peaks); SESO: max |e_f| <= 1.05 |e_f(0)| "
        "(almost none)",
        verdict=verdict,
        explanation=(
            f"max |e_f| / |e_f(0)| = {measured['peak_over_initial_teso']:.2f} (TESO), "
            f"{measured['peak_over_initial_reso']:.2f} (RESO), "
            f"{measured['peak_over_initial_seso']:.2f} (SESO). SESO has no peaking at all: its "
            "disturbance error obeys x~2' = -wo x~2 - F'/M (Eq. 12), which the velocity error "
            "does not enter (effect on e_f: "
            f"{measured['velocity_error_effect_seso']:.1e} N, against "
            f"{measured['velocity_error_effect_reso']:.1f} N for RESO). This needs the realization "
            "started from the estimates (z2(0) = x^2(0) - wo x~1(0)); started from z2(0) = 0 "
            f"instead, F^(0) would jump to -M wo x~1(0) = {-M * 5.0 * 0.2:.1f} N, which may be the "
            "paper's 'almost'."
        ),
    )


def fig6_7_faster_convergence() -> Claim:
    """Figs. 6-7: SESO converges fastest (shortest settling time of e_f)."""
    measured: dict[str, float] = {}
    ok = True
    unsettled: list[str] = []
    for case, tag in (("peaking-posture", "case1"), ("peaking-velocity", "case2")):
        ts = {}
        for o in OBSERVERS:
            ts[o] = estimation_indices(run_scenario(case, o, "lpd"))["settling_time"]
            if math.isfinite(ts[o]):
                measured[f"settling_time_{o}_{tag}"] = ts[o]
            else:  # not settled in the record: no number to store, and the claim cannot hold
                unsettled.append(f"{o} ({tag})")
        ok &= ts["seso"] < ts["reso"] and ts["seso"] < ts["teso"]
        if math.isfinite(ts["teso"] / ts["seso"]):
            measured[f"speedup_teso_over_seso_{tag}"] = ts["teso"] / ts["seso"]
    band = estimation_indices(run_scenario("peaking-posture", "seso", "lpd"))["band"]

    def fmt(o: str, tag: str) -> str:
        v = measured.get(f"settling_time_{o}_{tag}")
        return "not settled" if v is None else f"{v:.2f}"

    return _claim(
        id="fig6-7-faster-convergence",
        source="Figs. 6-7, Sec. 4.2.1",
        statement="The convergence rate is greatly improved and the settling time greatly "
        "shortened by SESO (with much lower gains).",
        measured=measured,
        threshold=f"settling time of e_f into +-{band:g} N (2 % of the 10 N step): SESO below "
        "RESO and TESO in both cases",
        verdict="holds" if ok and not unsettled else "fails",
        explanation=(
            "Settling times (s), case 1 / case 2: "
            + ", ".join(f"{o.upper()} {fmt(o, 'case1')} / {fmt(o, 'case2')}" for o in OBSERVERS)
            + " (SESO: ln(50)/wo = 0.78 s, a single pole at -wo"
            + (f"; not settled in the record: {', '.join(unsettled)}" if unsettled else "")
            + ")."
        ),
    )


def fig8_accuracy_50pct() -> Claim:
    """Fig. 8: SESO's maximum estimation error is more than 50 % below TESO's."""
    err = {o: estimation_indices(run_scenario("sinusoid", o, "lpd"))["max_abs_estimation_error"]
           for o in OBSERVERS}  # fmt: skip
    red = 100.0 * (1.0 - err["seso"] / err["teso"])
    w, wo, amp = 1.0, 5.0, 2.0
    # Steady amplitude of e_f = (G - 1) F: |1 - wo^3/(jw + wo)^3| and |jw/(jw + wo)| times 2 N.
    teso_ss = amp * abs(1 - wo**3 / (1j * w + wo) ** 3)
    seso_ss = amp * abs(1j * w / (1j * w + wo))
    measured = {
        "max_error_teso": err["teso"],
        "max_error_seso": err["seso"],
        "reduction_pct": red,
        "max_error_reso": err["reso"],
        "steady_amplitude_teso": teso_ss,
        "steady_amplitude_seso": seso_ss,
    }
    return _claim(
        id="fig8-accuracy-50pct",
        source="Fig. 8, Sec. 4.2.2",
        statement="With f_x = 2 sin(t) N and zero initial errors, the maximum estimation error of "
        "SESO is reduced by more than 50 % compared with TESO.",
        measured=measured,
        threshold="reduction_pct = 100 (1 - max|e_f|_SESO / max|e_f|_TESO) > 50",
        verdict="holds" if red > 50.0 else "fails",
        explanation=(
            f"max |e_f| = {err['teso']:.3f} N (TESO), {err['reso']:.3f} N (RESO), "
            f"{err['seso']:.3f} N (SESO): {red:.1f} % lower. The steady amplitudes from the "
            f"transfer functions at 1 rad/s are {teso_ss:.3f} and {seso_ss:.3f} N "
            f"({100 * (1 - seso_ss / teso_ss):.1f} %), so the result is that of the frequency "
            "analysis and does not depend on the simulation length."
        ),
    )


def _stochastic_measures(seed: int) -> dict[str, float]:
    out: dict[str, float] = {}
    for o in ("teso", "seso"):
        r = run_scenario("stochastic", o, "lpd", seed)
        sc = scenario("stochastic")
        t = r.t
        # The trend: F without its random part, C11 x' + mean (exact at every sample, also at
        # the left limits of the hold instants).
        c11 = coriolis_matrix(r.observer.params, 0.0)[0, 0]
        trend = c11 * r.q_dot[:, 0] + sc.disturbance.mean  # type: ignore[union-attr]
        out[f"rms_estimation_error_{o}"] = float(rms(t, r.e_f[:, 0]))
        out[f"rms_trend_error_{o}"] = float(rms(t, r.F_hat[:, 0] - trend))
        # Oscillation: total variation of F^ per second.
        out[f"variation_rate_{o}"] = float(np.abs(np.diff(r.F_hat[:, 0])).sum() / r.duration)
        out[f"rms_tracking_error_{o}"] = float(rms(t, r.e[:, 0]))
        out[f"max_tracking_error_{o}"] = float(np.abs(r.e[:, 0]).max())
    return out


def fig9_stochastic() -> Claim:
    """Fig. 9: SESO follows the trend better, oscillates more, and tracks better (both LPD)."""
    parts = {s: _stochastic_measures(s) for s in STOCHASTIC_SEEDS}
    tests = {
        "trend": lambda m: m["rms_trend_error_seso"] < m["rms_trend_error_teso"],
        "oscillates": lambda m: m["variation_rate_seso"] > m["variation_rate_teso"],
        "tracking": lambda m: m["rms_tracking_error_seso"] < m["rms_tracking_error_teso"],
    }
    counts = {k: sum(bool(f(parts[s])) for s in STOCHASTIC_SEEDS) for k, f in tests.items()}
    measured = dict(parts[STOCHASTIC_SEEDS[0]])
    measured |= {f"seeds_where_{k}_holds": float(v) for k, v in counts.items()}
    measured["n_seeds"] = float(len(STOCHASTIC_SEEDS))
    n = len(STOCHASTIC_SEEDS)
    verdict = (
        "holds" if all(v == n for v in counts.values())
        else "fails" if all(v == 0 for v in counts.values()) else "partly"
    )  # fmt: skip
    m = measured
    sc = scenario("stochastic")
    return _claim(
        id="fig9-stochastic",
        source="Fig. 9, Sec. 4.2.3",
        statement="For d_x = 5 + 2 r(t) N (r standard normal), SESO's estimate is more consistent "
        "with the overall trend of the disturbance, oscillates with it (TESO's is smoother), and "
        "the loop with SESO has the smaller tracking error, both with LPD.",
        measured=measured,
        threshold="on every seed of "
        f"{list(STOCHASTIC_SEEDS)}: RMS(F^ - trend) lower for SESO (trend = F without the random "
        "part), total variation of F^ per second higher for SESO, RMS of e_x lower for SESO",
        verdict=verdict,
        explanation=(
            f"Seed {STOCHASTIC_SEEDS[0]} (F_x = C11 x' + d_x, r held over "
            f"{sc.disturbance.hold:g} s): RMS trend error "
            f"{m['rms_trend_error_teso']:.3f} N (TESO) vs {m['rms_trend_error_seso']:.3f} N "
            f"(SESO); variation {m['variation_rate_teso']:.1f} vs {m['variation_rate_seso']:.1f} "
            f"N/s; RMS e_x {m['rms_tracking_error_teso']:.2e} vs "
            f"{m['rms_tracking_error_seso']:.2e} m. Seeds where each part holds: trend "
            f"{counts['trend']}/{n}, oscillation {counts['oscillates']}/{n}, tracking "
            f"{counts['tracking']}/{n}. Against F itself (noise included) the RMS errors are "
            f"{m['rms_estimation_error_teso']:.3f} and {m['rms_estimation_error_seso']:.3f} N: the "
            "white part cannot be tracked by either."
        ),
    )


# --- Sec. 3.3 ----------------------------------------------------------------------------------


def theorem1_bound() -> Claim:
    """Theorem 1: SESO's errors are finally bounded by sigma_1j, sigma_2j."""
    checks = [c for c in standard_checks("npd") if c.theorem.startswith("theorem1")]
    stated = [c for c in checks if c.theorem == "theorem1"]
    windowed = [c for c in checks if c.theorem == "theorem1-window"]
    measured = {f"ratio_{c.case.split(' ')[0]}": c.ratio_max for c in stated}
    measured |= {f"ratio_window_{c.case.split(' ')[0]}": c.ratio_max for c in windowed}
    measured["ratio_max"] = max(c.ratio_max for c in stated)
    measured["ratio_max_window"] = max(c.ratio_max for c in windowed)
    holds = all(c.holds for c in checks)
    tol = stated[0].tolerance
    return _claim(
        id="theorem1-bound",
        source="Theorem 1, Eq. (18), Sec. 3.3.1",
        statement="If |F_j'| <= f_hj, SESO's estimation errors are finally bounded by "
        "|x~1j| <= f_hj/(M_j wo^2) and |x~2j| <= f_hj/(M_j wo).",
        measured=measured,
        threshold=f"observed sup after 5 s / bound <= 1 (+{tol:g} integration tolerance) on the "
        "sinusoid, a ramp (2 t N), the circle and the square (SESO + NPD), f_h = sup |F'| of the "
        "run; the windowed version restarts the argument 2 s before the window",
        verdict="holds" if holds else "fails",
        explanation=(
            "Largest observed/bound: "
            + ", ".join(f"{c.case.split(' ')[0]} {c.ratio_max:.4f} ({c.worst})" for c in stated)
            + f"; windowed up to {measured['ratio_max_window']:.4f}. The ramp (F' constant) "
            "reaches the bound, the sinusoid reaches wo/sqrt(wo^2 + 1) = 0.981 of it: the bound "
            "is rigorous and tight (the derivation is the L1 norm 1/wo of exp(-wo t))."
        ),
    )


def theorem2_bound() -> Claim:
    """Theorem 2 as printed (Eq. 32), and the bound that holds instead."""
    checks = standard_checks("npd")
    printed = [c for c in checks if c.theorem == "theorem2"]
    derived = [c for c in checks if c.theorem == "derived"]
    worst = max(printed, key=lambda c: c.ratio_max)
    k = worst.quantities.index(worst.worst)
    measured = {f"ratio_{c.case.split(' ')[0]}": c.ratio_max for c in printed}
    measured["ratio_max"] = worst.ratio_max
    measured["counterexample_observed"] = worst.observed[k]
    measured["counterexample_rho"] = worst.bound[k]
    measured["derived_ratio_max"] = max(c.ratio_max for c in derived)
    holds = all(c.holds for c in printed)
    failing = [c.case.split(" ")[0] for c in printed if not c.holds]
    return _claim(
        id="theorem2-bound",
        source="Theorem 2, Eqs. (21)-(32), Sec. 3.3.2",
        statement="If F' is bounded, every element of E = [e; e'] is finally bounded, |E_i| <= "
        "rho_i with rho_i of Eq. (32).",
        measured=measured,
        threshold="observed sup after 5 s (and 5 s after each corner) / rho_i <= 1 on the "
        "sinusoid, the ramp, the circle and the square (SESO + NPD), lambda_j = sigma_2j from the "
        "measured f_h, E_max(0) = max |E_i(0)|",
        verdict="holds" if holds else "fails",
        explanation=(
            (
                f"Counterexample: {worst.case}, |{worst.worst}| reaches "
                f"{worst.observed[k]:.3g} against rho = {worst.bound[k]:.3g} "
                f"({worst.ratio_max:.1f} x); the printed bound fails on {', '.join(failing)}. "
                if not holds
                else "The printed bound holds on all four runs. "
            )
            + "The proof treats the transition matrix of the time-varying Ae(t) as exp(int Ae) "
            "and compares matrix exponentials elementwise, which is not valid, and its velocity "
            "bound 1/wc^6 is far below the loop's L1 gain. The bound derived from the L1 norms of "
            "the nominal error dynamics (stability.THEOREM2_DERIVATION) holds everywhere: largest "
            f"ratio {measured['derived_ratio_max']:.3f}."
        ),
    )


# --- Sec. 5 ------------------------------------------------------------------------------------


def _table(name: str, paper: dict[str, tuple[float, ...]], claim_id: str, source: str) -> Claim:
    ours = {
        "teso_lpd": tracking_indices(run_scenario(name, "teso", "lpd")),
        "seso_npd": tracking_indices(run_scenario(name, "seso", "npd")),
    }
    measured: dict[str, float] = {}
    better = 0
    for i, key in enumerate(_INDICES):
        a, b = ours["teso_lpd"][key], ours["seso_npd"][key]
        measured[f"{key}_teso_lpd"] = a
        measured[f"{key}_seso_npd"] = b
        measured[f"paper_{key}_teso_lpd"] = paper["teso_lpd"][i]
        measured[f"paper_{key}_seso_npd"] = paper["seso_npd"][i]
        measured[f"ratio_{key}"] = a / b
        measured[f"paper_ratio_{key}"] = paper["teso_lpd"][i] / paper["seso_npd"][i]
        better += b < a
    verdict = "holds" if better == 4 else ("fails" if better == 0 else "partly")
    text = ", ".join(
        f"{k} {measured[f'ratio_{k}']:.2f} (paper {measured[f'paper_ratio_{k}']:.2f})"
        for k in _INDICES
    )
    return _claim(
        id=claim_id,
        source=source,
        statement="SESO + NPD tracks much better than TESO + LPD on every index (IAExy, IAEtheta, "
        "MAExy, MAEtheta).",
        measured=measured,
        threshold="simulated index of SESO + NPD below that of TESO + LPD on all four; the "
        "paper's experimental values are shown beside ours",
        verdict=verdict,
        explanation=(
            f"Better on {better}/4 indices. TESO+LPD / SESO+NPD ratios: {text}. The simulated "
            "values are smaller than the experiment's (no friction model beyond C q', no "
            "measurement noise, filtered-velocity lag, delay or sampling, no saturation); the "
            "orderings are what the simulation can confirm."
        ),
    )


def table2_circle() -> Claim:
    """Table 2: circle, SESO + NPD against TESO + LPD."""
    return _table("circle", PAPER_TABLE2, "table2-circle", "Table 2, Eq. (37), Sec. 5.2")


def table3_square() -> Claim:
    """Table 3: square, SESO + NPD against TESO + LPD."""
    return _table("square", PAPER_TABLE3, "table3-square", "Table 3, Eqs. (38)-(40), Sec. 5.2")


def npd_contribution() -> Claim:
    """Sec. 5.2: the improvement is due to both SESO and the NPD controller."""
    measured: dict[str, float] = {}
    obs_gain, ctrl_gain = [], []
    for traj in ("circle", "square"):
        idx = {
            (o, c): tracking_indices(run_scenario(traj, o, c))
            for o in OBSERVERS
            for c in ("lpd", "npd")
        }
        for (o, c), m in idx.items():
            for k in _INDICES:
                measured[f"{traj}_{o}_{c}_{k}"] = m[k]
        for k in _INDICES:
            obs_gain.append(idx["teso", "npd"][k] / idx["seso", "npd"][k])
            ctrl_gain.append(idx["seso", "lpd"][k] / idx["seso", "npd"][k])
        r = run_scenario(traj, "seso", "npd")
        kp0 = r.controller.nominal_gains[0]  # type: ignore[union-attr]
        off = np.abs(r.Kp - kp0) > 0.1 * kp0
        measured[f"{traj}_npd_fraction_kp_off_nominal"] = float(off.mean())
    gm_obs = float(np.exp(np.mean(np.log(obs_gain))))
    gm_ctrl = float(np.exp(np.mean(np.log(ctrl_gain))))
    measured["observer_gain_geomean"] = gm_obs
    measured["controller_gain_geomean"] = gm_ctrl
    measured["observer_improves_n_of_8"] = float(sum(g > 1 for g in obs_gain))
    measured["controller_improves_n_of_8"] = float(sum(g > 1 for g in ctrl_gain))

    def contributes(gm: float, gains: list[float]) -> bool:
        return gm >= 1.10 and sum(g > 1 for g in gains) >= 6

    both = contributes(gm_obs, obs_gain) and contributes(gm_ctrl, ctrl_gain)
    either = contributes(gm_obs, obs_gain) or contributes(gm_ctrl, ctrl_gain)
    verdict = "holds" if both else ("partly" if either else "fails")
    return _claim(
        id="npd-contribution",
        source="Sec. 5.2 (circle test), Remark 3",
        statement="The outperformance of the proposed design is due not only to SESO but also to "
        "the phase-based NPD controller.",
        measured=measured,
        threshold="a component contributes if swapping it in (TESO -> SESO with NPD; LPD -> NPD "
        "with SESO) improves the geometric mean of the 8 indices (4 indices x circle, square) by "
        ">= 10 % and improves at least 6 of the 8; full observer x controller matrix reported",
        verdict=verdict,
        explanation=(
            f"TESO -> SESO improves the indices by a factor {gm_obs:.2f} on average "
            f"({int(measured['observer_improves_n_of_8'])}/8 better); LPD -> NPD by {gm_ctrl:.3f} "
            f"({int(measured['controller_improves_n_of_8'])}/8 better; the NPD is slightly worse "
            "on IAExy). The LPD baseline (32, 5.02) equals the NPD's gains at e e' = 0 "
            "(31.25, 5.02), and in simulation the errors stay small: the NPD's kp is more than "
            f"10 % off nominal {100 * measured['circle_npd_fraction_kp_off_nominal']:.1f} % of "
            f"the time on the circle, {100 * measured['square_npd_fraction_kp_off_nominal']:.1f} "
            "% on the square. In simulation the gain is SESO's; the NPD's share in the experiment "
            "would need the larger, noisier errors of the hardware."
        ),
    )


def fig11_teso_initial_peaking() -> Claim:
    """Fig. 11(c): on the circle TESO's x-channel estimate peaks (0.8 m posture error), SESO's
    does not."""
    teso = run_scenario("circle", "teso", "lpd")
    seso = run_scenario("circle", "seso", "npd")
    measured: dict[str, float] = {}
    for tag, r, ctrl in (("teso", teso, "lpd"), ("seso", seso, "npd")):
        ef = r.e_f[:, 0]
        early = np.abs(ef[r.t <= 2.0]).max()
        late = np.abs(ef[r.t >= 5.0]).max()
        base = _without_posture_error("circle", tag, ctrl)
        measured[f"initial_peak_{tag}"] = float(early)
        measured[f"later_max_{tag}"] = float(late)
        measured[f"peak_over_later_{tag}"] = float(early / late)
        measured[f"posture_error_effect_{tag}"] = float(np.abs(ef - base.e_f[:, 0]).max())
        measured[f"peak_voltage_{tag}"] = float(np.abs(r.u[r.t <= 2.0]).max())  # type: ignore[index]
    teso_peaks = measured["peak_over_later_teso"] > 2.0
    seso_none = (
        measured["peak_over_later_seso"] <= 1.5 and measured["posture_error_effect_seso"] < _SAME_N
    )
    return _claim(
        id="fig11-teso-initial-peaking",
        source="Fig. 11(c), Sec. 5.2 (circle)",
        statement="With the 0.8 m initial posture estimation error in x, an evident initial "
        "peaking appears in TESO's x-channel disturbance estimate; no initial peaking appears in "
        "SESO's.",
        measured=measured,
        threshold="max |e_f,x| over the first 2 s / max over t >= 5 s: > 2 for TESO (evident), "
        "<= 1.5 for SESO with no effect (< 1e-6 N) of the posture error",
        verdict="holds" if teso_peaks and seso_none else "fails",
        explanation=(
            f"TESO + LPD: {measured['initial_peak_teso']:.1f} N in the first 2 s against "
            f"{measured['later_max_teso']:.1f} N later ({measured['peak_over_later_teso']:.1f} x); "
            f"the posture error accounts for {measured['posture_error_effect_teso']:.1f} N of it. "
            f"SESO + NPD: {measured['initial_peak_seso']:.2f} N against "
            f"{measured['later_max_seso']:.2f} N ({measured['peak_over_later_seso']:.2f} x), and "
            "the posture error has no effect on it. (Simulation: e_f is measurable here, unlike "
            "in the experiment.)"
        ),
    )


#: The time-domain claims, in the paper's order: zero-argument callables returning a Claim.
TIME_DOMAIN_CLAIMS: tuple[Callable[[], Claim], ...] = (
    fig6_no_posture_peaking,
    fig7_seso_almost_no_peaking,
    fig6_7_faster_convergence,
    fig8_accuracy_50pct,
    fig9_stochastic,
    theorem1_bound,
    theorem2_bound,
    table2_circle,
    table3_square,
    npd_contribution,
    fig11_teso_initial_peaking,
)

#: Their ids (a public contract), in the same order.
TIME_DOMAIN_CLAIM_IDS: tuple[str, ...] = (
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
)
