"""Claims on measurement noise: the drawback the paper names, quantified, and the comparison at
equal noise that it does not make.

Both are computed from :mod:`omr_freq.noise` (discrete observers at the sample time, the paper's
LPD loop, OptiTrack's 2 mm position noise) each time they are evaluated.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import TYPE_CHECKING

from .noise import EqualNoiseComparison, SensorModel, equal_noise_comparison, noise_std
from .params import OBSERVERS

if TYPE_CHECKING:
    from .claims import Claim

__all__ = ["NOISE_CLAIMS", "NOISE_CLAIM_IDS", "SENSORS", "equal_noise"]

#: Sample time (s) and sensors of the noise claims: OptiTrack's 2 mm for position; velocity either
#: from its own sensor (0.01 m/s, an assumption: the paper names none) or from position.
TS_S = 0.01
SENSORS = {
    "velocity_sensor": SensorModel("velocity_sensor", sigma_q_m=0.002, sigma_v_m_s=0.01),
    "position_only": SensorModel("position_only", sigma_q_m=0.002),
}


def _claim(**kw: object) -> Claim:
    from .claims import Claim  # lazily: claims imports this module

    return Claim(**kw)  # type: ignore[arg-type]


@cache
def equal_noise(kind: str) -> EqualNoiseComparison:
    """The equal-noise comparison (reference SESO at wo = 5 rad/s) for one sensor model (cached)."""
    return equal_noise_comparison("seso", 5.0, TS_S, SENSORS[kind])


def seso_noise_drawback() -> Claim:
    """Noise std of F^ of each observer at wo = 5 rad/s, for both sensor models."""
    measured: dict[str, float] = {}
    worst = True
    for kind, sensor in SENSORS.items():
        std = {o: noise_std(o, 5.0, TS_S, sensor).std_F_hat_N for o in OBSERVERS}
        measured |= {f"std_F_hat_{o}_{kind}": std[o] for o in OBSERVERS}
        measured[f"ratio_seso_teso_{kind}"] = std["seso"] / std["teso"]
        worst &= std["seso"] > max(std["teso"], std["reso"])
    v, p = "velocity_sensor", "position_only"
    return _claim(
        id="seso-noise-drawback",
        source="Sec. 4.1 (Fig. 5 discussion)",
        statement="The lowest attenuation in the high frequency range leads to a poor "
        "noise-tolerant performance, which is the only drawback of SESO.",
        measured=measured,
        threshold="std of F^ in the LPD loop (Kp = 81, Kd = 18), wo = 5 rad/s, Ts = 10 ms, "
        "sigma_q = 2 mm: SESO's above TESO's and RESO's for both sensor models",
        verdict="holds" if worst else "fails",
        explanation=(
            "With a velocity sensor (0.01 m/s) the std of F^ is "
            f"{measured[f'std_F_hat_teso_{v}']:.2f} N (TESO), "
            f"{measured[f'std_F_hat_reso_{v}']:.2f} N (RESO), "
            f"{measured[f'std_F_hat_seso_{v}']:.2f} N (SESO, about M wo sigma_v: its direct "
            "feed-through of the velocity innovation passes white noise unfiltered); with velocity "
            f"formed from the 2 mm position, {measured[f'std_F_hat_teso_{p}']:.2f}, "
            f"{measured[f'std_F_hat_reso_{p}']:.1f} and {measured[f'std_F_hat_seso_{p}']:.0f} N. "
            "The drawback is real and large: "
            f"{measured[f'ratio_seso_teso_{v}']:.0f} to {measured[f'ratio_seso_teso_{p}']:.0f} "
            "times TESO's noise."
        ),
    )


def equal_noise_advantage() -> Claim:
    """Does SESO still have less lag and a faster response when every observer passes its noise?"""
    measured: dict[str, float] = {}
    wins = {}
    for kind in SENSORS:
        c = equal_noise(kind)
        wins[kind] = c.seso_wins()
        for o in OBSERVERS:
            measured[f"wo_{o}_{kind}"] = c.wo[o]
            measured[f"bandwidth_{o}_{kind}"] = c.bandwidth[o]
            measured[f"phase_at_5_{o}_{kind}"] = float(c.phase_deg[o][-1])
    n_wins = sum(wins.values())
    verdict = "holds" if n_wins == len(wins) else ("partly" if n_wins else "fails")
    best = {k: equal_noise(k).best() for k in SENSORS}
    v, p = "velocity_sensor", "position_only"
    return _claim(
        id="equal-noise-advantage",
        source="Sec. 3.1 advantages (1), (4); Sec. 4.1",
        statement="SESO accelerates the response and decreases the phase lag (the paper compares "
        "at equal wo; here every observer is tuned to pass the same measurement noise as SESO "
        "at wo = 5 rad/s).",
        measured=measured,
        threshold="at equal std of F^ (Ts = 10 ms, sigma_q = 2 mm), SESO has the least phase lag "
        "at 1, 2 and 5 rad/s, the widest bandwidth and the shortest rise time, for both sensors",
        verdict=verdict,  # type: ignore[arg-type]
        explanation=(
            f"Velocity sensor: equal noise needs wo = {measured[f'wo_teso_{v}']:.1f} (TESO), "
            f"{measured[f'wo_reso_{v}']:.1f} (RESO), 5 (SESO) rad/s; bandwidths "
            f"{measured[f'bandwidth_teso_{v}']:.1f}, {measured[f'bandwidth_reso_{v}']:.1f}, "
            f"{measured[f'bandwidth_seso_{v}']:.1f} rad/s; winner per metric {best[v]}. "
            f"Position only: wo = {measured[f'wo_teso_{p}']:.1f}, {measured[f'wo_reso_{p}']:.1f}, "
            f"5 rad/s; bandwidths {measured[f'bandwidth_teso_{p}']:.1f}, "
            f"{measured[f'bandwidth_reso_{p}']:.1f}, {measured[f'bandwidth_seso_{p}']:.1f} rad/s; "
            f"winner {best[p]}. At equal noise SESO's structural advantage is spent: the others "
            "can afford a higher wo."
        ),
    )


NOISE_CLAIMS: tuple[Callable[[], Claim], ...] = (seso_noise_drawback, equal_noise_advantage)
NOISE_CLAIM_IDS: tuple[str, ...] = ("seso-noise-drawback", "equal-noise-advantage")
