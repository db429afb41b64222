"""The paper's claims as data, each evaluated from the model every time it is asked for.

Frequency-domain claims are defined here; the time-domain ones come from
:mod:`omr_freq.claims_time` and the noise ones from :mod:`omr_freq.claims_noise`, and all join the
same ledger.

A :class:`Claim` carries the paper's statement, the numbers computed here, the threshold that
decides the verdict and the verdict itself. Nothing is stored: :func:`evaluate_claims` recomputes
every number from the derivation and the LTI objects.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from functools import cache

import numpy as np
import sympy as sp

from omr_freq.analysis.frequency import FrequencyComparison, compare, default_omega
from omr_freq.analysis.noise import UnstableSystemError
from omr_freq.errors import ParameterError, SimulationError, UnstableLoopError
from omr_freq.ledger import DIMENSIONLESS, VERDICTS, Claim, same_unit
from omr_freq.params import OBSERVERS, RobotParams
from omr_freq.studies.ren2020.claims_loop import LOOP_CLAIM_IDS, LOOP_CLAIMS
from omr_freq.studies.ren2020.claims_noise import NOISE_CLAIM_IDS, NOISE_CLAIMS
from omr_freq.studies.ren2020.claims_real import REAL_ROBOT_CLAIM_IDS, REAL_ROBOT_CLAIMS
from omr_freq.studies.ren2020.claims_time import TIME_DOMAIN_CLAIM_IDS, TIME_DOMAIN_CLAIMS
from omr_freq.studies.ren2020.design import PAPER_DESIGN, PAPER_WO, RobotDesign, resolve_design
from omr_freq.symbolic.derivation import SYMBOLS, derive
from omr_freq.symbolic.lti import disturbance_tf, error_ss
from omr_freq.threads import one_blas_thread

__all__ = [
    "CLAIM_IDS",
    "FREQUENCY_CLAIM_IDS",
    "PAPER_DESIGN",
    "PAPER_WO",
    "VERDICTS",
    "Claim",
    "RobotDesign",
    "evaluate_claim",
    "evaluate_claims",
]


@cache
def _comparison(wo: float, robot: RobotParams | None = None) -> FrequencyComparison:
    # Four decades above wo: "high frequency" reaches 1000 wo.
    omega = default_omega(wo, decades_below=2.0, decades_above=3.0)
    return compare(wo, omega=omega, params=robot)


def _hf_attenuation(design: RobotDesign) -> Claim:
    wo = design.wo
    cmp = _comparison(wo, None if design.paper_robot else design.robot)
    hf = cmp.omega >= wo
    mags = {n: cmp[n].magnitude_db[hf] for n in OBSERVERS}
    lowest = bool(np.all(mags["seso"] > mags["reso"]) and np.all(mags["reso"] > mags["teso"]))
    measured = {f"attenuation_db_{n}": cmp[n].attenuation_db(10 * wo) for n in OBSERVERS}
    units = same_unit(measured, "dB")
    measured |= {f"hf_slope_db_dec_{n}": cmp[n].hf_slope_db_dec for n in OBSERVERS}
    units |= same_unit((f"hf_slope_db_dec_{n}" for n in OBSERVERS), "dB/dec")
    return Claim(
        id="fig5-lowest-hf-attenuation",
        source="Fig. 5 (top), Sec. 4.1",
        statement="SESO has the lowest attenuation in the high frequency range, resulting in the "
        "fastest response speed; the lowest attenuation also means poorer noise tolerance.",
        measured=measured,
        units=units,
        threshold="|F^/F| of SESO above RESO above TESO at every grid frequency from wo to 1000 wo",
        verdict="holds" if lowest else "fails",
        explanation=(
            (
                "SESO's |F^/F| lies above RESO's, and RESO's above TESO's, at every frequency "
                "from wo to 1000 wo: the derived transfer functions have relative degrees 1, 2 "
                "and 3. "
                if lowest
                else "The ordering SESO above RESO above TESO of |F^/F| breaks between wo and "
                "1000 wo. "
            )
            + f"At 10 wo = {10 * wo:g} rad/s the attenuation is "
            f"{measured['attenuation_db_teso']:.1f} dB (TESO), "
            f"{measured['attenuation_db_reso']:.1f} dB (RESO), "
            f"{measured['attenuation_db_seso']:.1f} dB (SESO); the slopes -20 k dB/dec follow "
            "the relative degrees k = 3, 2, 1. The noise half of the statement is the claim "
            "seso-noise-drawback."
        ),
        summary="SESO attenuates least at high frequency: the fastest response, the poorest "
        "noise tolerance.",
        paper_value="lowest of the three",
        our_value=f"SESO {measured['attenuation_db_seso']:.1f}, RESO "
        f"{measured['attenuation_db_reso']:.1f}, TESO {measured['attenuation_db_teso']:.1f} dB "
        "at 10 wo",
    )


def _phase_lag_reduction(design: RobotDesign) -> Claim:
    wo = design.wo
    cmp = _comparison(wo, None if design.paper_robot else design.robot)
    red = cmp.reduction_pct["seso"]
    hf = cmp.omega >= 10 * wo
    at_top = float(red[-1])
    minimum = float(np.nanmin(red[hf]))
    measured = {
        "reduction_pct": at_top,
        "reduction_pct_min_above_10wo": minimum,
        "reduction_pct_reso": float(cmp.reduction_pct["reso"][-1]),
        "phase_teso_deg": float(cmp["teso"].phase_deg[-1]),
        "phase_seso_deg": float(cmp["seso"].phase_deg[-1]),
        "omega_rad_s": float(cmp.omega[-1]),
    }
    units = same_unit((k for k in measured if k.startswith("reduction_pct")), "%")
    units |= same_unit(("phase_teso_deg", "phase_seso_deg"), "deg") | {"omega_rad_s": "rad/s"}
    holds = minimum > 60.0
    return Claim(
        id="fig5-phase-lag-reduction",
        source="Fig. 5 (bottom), Sec. 4.1",
        statement="Compared with TESO, SESO reduces the phase lag by more than 60 % in the high "
        "frequency range when the phase lag is stable.",
        measured=measured,
        units=units,
        threshold="reduction of phase lag against TESO > 60 % at every frequency from 10 wo to "
        "1000 wo",
        verdict="holds" if holds else "fails",
        explanation=(
            (
                f"The reduction is at least {minimum:.1f} % at every frequency from 10 wo to "
                "1000 wo, above the paper's 60 %: SESO's lag, atan(omega/wo), is a third of "
                "TESO's. "
                if holds
                else f"The reduction falls to {minimum:.1f} % between 10 wo and 1000 wo, below "
                "the paper's 60 %. "
            )
            + f"The unwrapped phases at {cmp.omega[-1]:g} rad/s are "
            + f"{measured['phase_teso_deg']:.2f} deg (TESO) and "
            + f"{measured['phase_seso_deg']:.2f} deg (SESO): a reduction of "
            + f"{at_top:.2f} % (at least {minimum:.2f} % above 10 wo). "
            + "With all poles at -wo the lag is k atan(omega/wo), so the reduction is exactly "
            + "1 - 1/3 = 66.7 % at every frequency; "
            + f"RESO's is {measured['reduction_pct_reso']:.1f} %."
        ),
        summary="SESO cuts TESO's phase lag by more than 60 % at high frequency.",
        paper_value="> 60 %",
        our_value=f"{minimum:.1f} % (least, 10-1000 wo)",
    )


def _bandwidth_ordering(design: RobotDesign) -> Claim:
    wo = design.wo
    cmp = _comparison(wo, None if design.paper_robot else design.robot)
    bw = {n: cmp[n].bandwidth for n in OBSERVERS}
    ordered = bw["teso"] < bw["reso"] < bw["seso"]
    measured = {f"bandwidth_{n}": bw[n] for n in OBSERVERS}
    units = same_unit(measured, "rad/s")
    measured |= {f"rise_time_{n}": cmp[n].step.rise_time for n in OBSERVERS}
    units |= same_unit((f"rise_time_{n}" for n in OBSERVERS), "s")
    return Claim(
        id="bandwidth-ordering",
        source="Sec. 4.1, Fig. 5; Sec. 3.1 advantage (1)",
        statement="SESO accelerates the response speed: its F -> F^ bandwidth exceeds RESO's, "
        "which exceeds TESO's, at the same wo.",
        measured=measured,
        units=units,
        threshold="-3 dB bandwidth (|G| = |G(0)|/sqrt 2): teso < reso < seso",
        verdict="holds" if ordered else "fails",
        explanation=(
            (
                f"At wo = {wo:g} rad/s the -3 dB bandwidths order SESO above RESO above TESO, "
                "as wo sqrt(2^(1/k) - 1) does for the relative degrees k = 1, 2, 3. "
                if ordered
                else f"At wo = {wo:g} rad/s the -3 dB bandwidths do not order TESO < RESO < SESO. "
            )
            + f"The bandwidths are {bw['teso']:.4f}, {bw['reso']:.4f}, {bw['seso']:.4f} rad/s "
            "(TESO, RESO, SESO) = wo sqrt(2^(1/k) - 1) for k = 3, 2, 1; 10-90 % step rise "
            f"times {measured['rise_time_teso']:.3f}, {measured['rise_time_reso']:.3f}, "
            f"{measured['rise_time_seso']:.3f} s."
        ),
        summary="SESO responds fastest: its bandwidth exceeds RESO's, which exceeds TESO's.",
        paper_value="SESO fastest",
        our_value=f"SESO {bw['seso']:.2f}, RESO {bw['reso']:.2f}, TESO {bw['teso']:.2f} rad/s",
    )


def _seso_poles(design: RobotDesign) -> Claim:
    wo = design.wo
    d = derive("seso")
    lam, w = SYMBOLS["lambda"], SYMBOLS["wo"]
    symbolic_ok = sp.expand(d.char_poly_wo - (lam + w) ** 2) == 0
    poles = np.sort_complex(np.linalg.eigvals(error_ss("seso", wo).A))
    tf_poles = np.sort_complex(disturbance_tf("seso", wo).poles())
    err = float(np.max(np.abs(poles + wo)))
    # A double eigenvalue is perturbed by about sqrt(eps) * wo in floating point.
    tol = 10 * math.sqrt(np.finfo(float).eps) * wo
    holds = symbolic_ok and err <= tol
    return Claim(
        id="eq15-seso-poles",
        source="Eqs. (12)-(15)",
        statement="With b21 = b22 = wo the SESO error dynamics have characteristic polynomial "
        "(lambda + wo)^2: both poles at -wo.",
        measured={
            "pole_1_re": float(poles[0].real),
            "pole_2_re": float(poles[1].real),
            "max_pole_error": err,
            "symbolic_match": 1.0 if symbolic_ok else 0.0,
            "disturbance_tf_pole": float(tf_poles[0].real),
        },
        units=same_unit(
            ("pole_1_re", "pole_2_re", "max_pole_error", "disturbance_tf_pole"), "rad/s"
        )
        | {"symbolic_match": DIMENSIONLESS},
        threshold=f"derived det(lambda I - A) == (lambda + wo)^2 symbolically, and numeric "
        f"poles within {tol:.1e} of -wo (10 sqrt(eps) wo for a double root)",
        verdict="holds" if holds else "fails",
        explanation=(
            (
                "The characteristic polynomial derived from the observer equations is "
                f"(lambda + wo)^2 and the numeric poles match -wo (largest error {err:.1g} "
                f"rad/s, tolerance {tol:.1g}). "
                if holds
                else "The derived polynomial or the numeric poles do not match (lambda + wo)^2 "
                f"(largest pole error {err:.1e} rad/s). "
            )
            + f"Derived polynomial: {sp.factor(d.char_poly)} = {d.char_poly_wo}; the error "
            "matrix is triangular, so its poles are -b21 and -b22. F -> F^ keeps only the pole "
            "-b22 (the other cancels): SESO's disturbance path is first order."
        ),
        summary="With b21 = b22 = wo both poles of SESO's error dynamics lie at -wo.",
        paper_value="(lambda + wo)^2",
        our_value=f"poles {poles[0].real:.4g}, {poles[1].real:.4g} rad/s",
    )


def _disturbance_tfs(design: RobotDesign) -> Claim:
    s, w = SYMBOLS["s"], SYMBOLS["wo"]
    printed = {"teso": w**3 / (s + w) ** 3, "reso": w**2 / (s + w) ** 2, "seso": w / (s + w)}
    diffs = {n: sp.simplify(derive(n).disturbance_tf_wo - printed[n]) for n in OBSERVERS}
    ok = all(v == 0 for v in diffs.values())
    return Claim(
        id="eq33-36-disturbance-tfs",
        source="Eqs. (33)-(36)",
        statement="F -> F^ is wo^3/(s+wo)^3 for TESO, wo^2/(s+wo)^2 for RESO and wo/(s+wo) for "
        "SESO.",
        measured={f"symbolic_match_{n}": 1.0 if diffs[n] == 0 else 0.0 for n in OBSERVERS},
        units=same_unit((f"symbolic_match_{n}" for n in OBSERVERS), DIMENSIONLESS),
        threshold="the transfer function derived from the observer equations minus the printed "
        "form simplifies to 0",
        verdict="holds" if ok else "fails",
        explanation=(
            (
                "The transfer functions derived from the observer equations equal the printed "
                "forms symbolically for all three observers. "
                if ok
                else "The derived transfer function differs from the printed form for "
                + ", ".join(n.upper() for n in OBSERVERS if diffs[n] != 0)
                + ". "
            )
            + "Derived from the error dynamics (1 + M [(sI - A)^-1 E s]_d); recomputed from "
            "the measured-signal realization in feedback with the plant, "
            + (
                "the same forms result."
                if all(
                    sp.simplify(derive(n).closed_loop_tf_wo - printed[n]) == 0 for n in OBSERVERS
                )
                else "they differ."
            )
        ),
        summary="F -> F^ is wo^k/(s+wo)^k, k = 3, 2, 1 for TESO, RESO, SESO.",
        paper_value="k = 3, 2, 1",
        our_value=f"{sum(v == 0 for v in diffs.values())} of 3 derived forms equal",
    )


def _text(expr: sp.Expr) -> str:
    """A short plain-text form of a derived expression (``-M wo``)."""
    return sp.sstr(expr).replace("omega_o", "wo").replace("*", " ")


def _realization_difference() -> tuple[bool, bool, bool]:
    """SESO's realization against RESO's: A equal, B equal, and F^_SESO - F^_RESO equal to
    SESO's feed-through D_y times the velocity innovation y - x^1 (all derived)."""
    seso, reso = derive("seso").realization_wo, derive("reso").realization_wo
    same_a = sp.simplify(seso.A - reso.A) == sp.zeros(*seso.A.shape)
    same_b = sp.simplify(seso.B - reso.B) == sp.zeros(*seso.B.shape)
    z = sp.Matrix(seso.states)
    y = SYMBOLS["y"]
    extra = ((seso.C - reso.C) * z)[0] + (seso.D - reso.D)[0, 0] * y
    innovation = seso.D[0, 0] * (y - seso.states[0])
    return bool(same_a), bool(same_b), sp.expand(extra - innovation) == 0


#: The unit of F^ per unit of a measured signal, by the signal's quantity (the spec's names).
_FORCE_PER = {"q": "N/m", "q'": "N s/m"}


def _per_second(power: int) -> str:
    """The unit 1/s^power of an observer gain proportional to wo^power."""
    return "1/s" if power == 1 else f"1/s^{power}"


def _lower_gains(design: RobotDesign) -> Claim:
    wo = design.wo
    s, w, M = SYMBOLS["s"], SYMBOLS["wo"], SYMBOLS["M"]
    m_x = design.robot.M_channel("x")
    measured: dict[str, float] = {}
    units: dict[str, str] = {}
    for n in OBSERVERS:
        spec = derive(n).spec
        for g, v in zip(spec.gains, spec.bandwidth_gains, strict=True):
            key = f"gain_{str(g).removeprefix('beta_')}_{n}"
            measured[key] = float(v.subs(w, wo))
            units[key] = _per_second(sp.degree(v, w))  # a gain k wo^p is in 1/s^p
    same_a, same_b, innovation = _realization_difference()
    subs = {w: wo, M: m_x}
    d_seso = derive("seso").realization_wo.D[0, 0]
    measured["realization_A_equals_reso"] = 1.0 if same_a else 0.0
    measured["realization_B_equals_reso"] = 1.0 if same_b else 0.0
    measured["extra_output_is_feedthrough"] = 1.0 if innovation else 0.0
    measured["feedthrough_seso_N_s_per_m"] = float(d_seso.subs(subs))
    units |= same_unit(
        ("realization_A_equals_reso", "realization_B_equals_reso", "extra_output_is_feedthrough"),
        DIMENSIONLESS,
    ) | {"feedthrough_seso_N_s_per_m": "N s/m"}
    for n in OBSERVERS:
        d = derive(n)
        g_meas, g_pos = d.measurement_tf_wo, d.position_noise_tf_wo
        # F^ per unit of the signal the observer is driven by (q in m, q' in m/s); per m of q.
        per_y = _FORCE_PER[d.spec.quantities[d.spec.measured_index]]
        units |= {f"hf_noise_gain_{n}": per_y, f"noise_gain_10wo_{n}": per_y}
        units[f"position_noise_gain_10wo_{n}"] = _FORCE_PER["q"]
        measured[f"hf_noise_gain_{n}"] = float(abs(sp.limit(g_meas, s, sp.oo).subs(subs)))
        at = 1j * 10 * wo
        measured[f"noise_gain_10wo_{n}"] = abs(complex(g_meas.subs(subs).subs(s, at)))
        measured[f"position_noise_gain_10wo_{n}"] = abs(complex(g_pos.subs(subs).subs(s, at)))
    m = measured
    coeff_lower = m["gain_21_seso"] < m["gain_01_teso"] and max(
        m["gain_21_seso"], m["gain_22_seso"]
    ) < min(m["gain_02_teso"], m["gain_03_teso"])
    holds = m["hf_noise_gain_seso"] < m["hf_noise_gain_teso"]
    why = (
        "Holds: SESO's measurement-to-F^ gain at high frequency is below TESO's."
        if holds
        else f"Fails in the reading that makes low gains a merit: SESO's gain from the measured "
        f"velocity to F^ tends to M wo = {m['hf_noise_gain_seso']:.0f} N s/m at high frequency "
        f"(a direct feed-through) where TESO's and RESO's roll off (limits "
        f"{m['hf_noise_gain_teso']:g} and {m['hf_noise_gain_reso']:g}), so SESO's is the highest "
        "noise gain, not the lowest."
    )
    return Claim(
        id="remark1-lower-gains",
        source="Remark 1, Sec. 4.2.1, Sec. 6 (conclusions)",
        statement="SESO's gains are significantly lower than TESO's: its faster response, "
        "convergence and accuracy are achieved with much lower gains.",
        summary="SESO gets its speed with much lower gains than TESO.",
        paper_value="b21 = b22 = wo vs 3 wo, 3 wo^2, wo^3",
        our_value=f"HF noise gain {m['hf_noise_gain_seso']:.0f} N s/m (SESO) vs "
        f"{m['hf_noise_gain_teso']:g} (TESO)",
        measured=measured,
        units=units,
        threshold="reading used: a gain is what the measurement is amplified by on its way to "
        "F^, the reason high observer gains are a cost (noise, peaking); 'lower gains' holds if "
        "SESO's high-frequency gain lim |F^/y| (w -> inf, from the derived measured-signal "
        "transfer functions) is below TESO's. Reported beside it: the gain coefficients at wo "
        "(the literal reading; coefficients of different units are not comparable one to one), "
        "SESO's realization against RESO's (derived), |F^/y| at 10 wo per observer's own sensor "
        "and, for one sensor, position noise with the velocity formed as s q",
        verdict="holds" if holds else "fails",
        explanation=why
        + f" The literal coefficients are {'lower' if coeff_lower else 'not all lower'} at "
        f"wo = {wo:g} rad/s (SESO {m['gain_21_seso']:g}, {m['gain_22_seso']:g} in 1/s against "
        f"TESO {m['gain_01_teso']:g} 1/s, {m['gain_02_teso']:g} 1/s^2, {m['gain_03_teso']:g} "
        "1/s^3; only b21 against b01 share a unit, and wo^3 < wo below 1 rad/s). Realized from "
        "the measured velocity, SESO has RESO's state matrices "
        f"({'equal A and B' if same_a and same_b else 'A or B differ'}: gains 2 wo, wo^2), and "
        f"its F^ is RESO's plus the direct feed-through {_text(d_seso)} (y - x^1) "
        f"({'derived' if innovation else 'not confirmed by the derivation'}). At 10 wo, "
        f"|F^/y| = {m['noise_gain_10wo_teso']:.0f} N/m (TESO, y = q), "
        f"{m['noise_gain_10wo_reso']:.0f} and {m['noise_gain_10wo_seso']:.0f} N s/m (RESO, SESO, "
        f"y = q'); with the velocity formed from position, {m['position_noise_gain_10wo_teso']:.0f}"
        f", {m['position_noise_gain_10wo_reso']:.0f} and "
        f"{m['position_noise_gain_10wo_seso']:.0f} N/m.",
    )


FrequencyEvaluator = Callable[[RobotDesign], Claim]
_FREQUENCY_CLAIMS: dict[str, FrequencyEvaluator] = {
    "fig5-lowest-hf-attenuation": _hf_attenuation,
    "fig5-phase-lag-reduction": _phase_lag_reduction,
    "bandwidth-ordering": _bandwidth_ordering,
    "eq15-seso-poles": _seso_poles,
    "eq33-36-disturbance-tfs": _disturbance_tfs,
    "remark1-lower-gains": _lower_gains,
}

#: The frequency-domain claims (the others simulate or analyse the loop; all take the design).
FREQUENCY_CLAIM_IDS: tuple[str, ...] = tuple(_FREQUENCY_CLAIMS)
#: Every claim id the ledger knows, in ledger order: frequency domain, time domain, noise.
CLAIM_IDS: tuple[str, ...] = tuple(_FREQUENCY_CLAIMS) + TIME_DOMAIN_CLAIM_IDS + NOISE_CLAIM_IDS
_TIME_CLAIMS = dict(zip(TIME_DOMAIN_CLAIM_IDS, TIME_DOMAIN_CLAIMS, strict=True)) | dict(
    zip(NOISE_CLAIM_IDS, NOISE_CLAIMS, strict=True)
)
# The loop margins held against the simulated robot (omr_freq.claims_loop).
CLAIM_IDS += LOOP_CLAIM_IDS
_TIME_CLAIMS |= dict(zip(LOOP_CLAIM_IDS, LOOP_CLAIMS, strict=True))
# The experiments on the realistic sampled robot (omr_freq.claims_real) close the ledger.
CLAIM_IDS += REAL_ROBOT_CLAIM_IDS
_TIME_CLAIMS |= dict(zip(REAL_ROBOT_CLAIM_IDS, REAL_ROBOT_CLAIMS, strict=True))


def evaluate_claim(
    claim_id: str, wo: float | None = None, *, design: RobotDesign | None = None
) -> Claim:
    """Evaluate one claim by id for a design.

    Parameters
    ----------
    claim_id
        One of :data:`CLAIM_IDS`.
    wo
        Observer bandwidth in rad/s of every claim (the paper's 5 when None); a shorthand for
        ``design=RobotDesign(wo=wo)``.
    design
        The robot, wo and LPD gains the claim is evaluated for (default the paper's: the claim
        as the paper's study states it). The time-domain claims run the paper's scenarios with
        it applied (:meth:`RobotDesign.apply`).

    Raises
    ------
    ParameterError
        Unknown id, invalid ``wo``, or ``wo`` and ``design`` that disagree.
    """
    d = resolve_design(wo, design)
    if claim_id in _FREQUENCY_CLAIMS:
        return _FREQUENCY_CLAIMS[claim_id](d)
    if claim_id not in _TIME_CLAIMS:
        raise ParameterError(f"unknown claim id {claim_id!r}; known ids: {', '.join(CLAIM_IDS)}")
    try:
        return _TIME_CLAIMS[claim_id](d)
    except (UnstableLoopError, UnstableSystemError, SimulationError) as exc:
        if d.is_paper:
            raise  # the paper's design runs: a failure there is a bug, not a result
        return _unstable_claim(claim_id, d, exc)


def _unstable_claim(claim_id: str, design: RobotDesign, exc: Exception) -> Claim:
    """The claim ``claim_id`` when a loop it measures is unstable (or its run diverges) at
    ``design``: it fails there, with the reason; the statement and rule are the paper's."""
    paper = _TIME_CLAIMS[claim_id](PAPER_DESIGN)
    reason = " ".join(str(exc).split())
    return replace(
        paper,
        measured={},
        units={},
        verdict="fails",
        explanation=f"Fails for this design: a loop the claim measures is unstable or diverges "
        f"for {design.robot_text()} at wo = {design.wo:g} rad/s, so its rule cannot be met "
        f"({type(exc).__name__}: {reason[:300]}).",
        our_value="unstable loop",
    )


@one_blas_thread
def evaluate_claims(
    wo: float | None = None,
    time_domain: bool = True,
    progress: Callable[[str], None] | None = None,
    *,
    design: RobotDesign | None = None,
) -> list[Claim]:
    """Evaluate the whole ledger, in order, from the model, for one design.

    Parameters
    ----------
    wo
        Observer bandwidth in rad/s of every claim (default the paper's 5); a shorthand for
        ``design=RobotDesign(wo=wo)``.
    time_domain
        Include the time-domain and noise claims (they simulate; about 30 s on first call,
        cached after).
    progress
        Called with each claim id before it is evaluated.
    design
        The robot, wo and LPD gains of every claim (default the paper's design).
    """
    d = resolve_design(wo, design)
    ids = CLAIM_IDS if time_domain else tuple(_FREQUENCY_CLAIMS)
    out = []
    for claim_id in ids:
        if progress is not None:
            progress(claim_id)
        out.append(evaluate_claim(claim_id, design=d))
    return out
