"""The unit of every number a claim of the ledger measures (``Claim.measured``).

The ledger's names follow a few patterns: a metric of :data:`omr_freq.analysis.metrics.UNITS`
with an observer, pair or case attached (``iae_xy_teso_lpd``, ``circle_seso_npd_mae_theta``),
a unit in the name (``_deg``, ``_db``, ``_pct``, ``_rad_s``, ``_s``), or a quantity named by its
kind (``ratio``, ``bandwidth``, ``rise_time``, ``std_F_hat``). :func:`measured_unit` reads them
in that order, after the few names whose unit only their claim decides (:data:`_BY_CLAIM`).
Counts, flags (1.0 = true) and ratios are ``"1"``.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping

from omr_freq.analysis.metrics import UNITS
from omr_freq.errors import ParameterError

__all__ = ["claim_units", "measured_unit"]

#: Names whose unit depends on the claim (regular expressions on the key).
_BY_CLAIM: Mapping[str, tuple[tuple[str, str], ...]] = {
    "remark1-lower-gains": (
        (r"^gain_01_", "1/s"), (r"^gain_02_", "1/s^2"), (r"^gain_03_", "1/s^3"),
        (r"^gain_11_", "1/s"), (r"^gain_12_", "1/s^2"), (r"^gain_2[12]_", "1/s"),
        (r"^(hf_)?noise_gain(_10wo)?_teso$", "N/m"),  # TESO measures q
        (r"^(hf_)?noise_gain(_10wo)?_(reso|seso)$", "N s/m"),  # RESO, SESO measure q'
        (r"^position_noise_gain", "N/m"),
        (r"^feedthrough_seso_N_s_per_m$", "N s/m"),
    ),
    "eq15-seso-poles": ((r"pole", "rad/s"),),
    "theorem2-bound": (
        (r"^counterexample_(observed|rho)$", "m/s"),  # |e'_x| against its bound rho
        (r"^f_h_theta_", "N m/s"),  # f_h = sup |F'|
        (r"^f_h_[xy]_", "N/s"),
    ),
    "fig9-stochastic": ((r"^variation_rate", "N/s"), (r"tracking_error", "m")),
    "fig12-square-corners": (
        (r"ratio|_n$|^n_", "1"), (r"_overshoot_theta_", "rad"), (r"_overshoot_[xy]_", "m"),
        (r"_settling_", "s"),
    ),
    "delay-margin-prediction": ((r"_samples_", "samples"), (r"^kp$", "1/s^2"), (r"^kd$", "1/s")),
}  # fmt: skip

#: Pure numbers: ratios, counts, flags, fractions, logarithms of ratios.
_DIMENSIONLESS = re.compile(
    r"(^|_)(ratio|share|speedup|geomean|fraction|match|equals|observed|improves|better|closer|"
    r"ordered|unsettled|within|below|between|spread|damping|distance|over_initial|over_later|"
    r"is_feedthrough|holds|n_seeds|n_cases|n)(_|$)"
)

#: Units written in the name, or named by the kind of quantity (first match wins).
_PATTERNS: tuple[tuple[str, str], ...] = (
    (r"db_dec", "dB/dec"),
    (r"(^|_)(attenuation_)?db(_|$)", "dB"),
    (r"(^|_)pct(_|$)", "%"),
    (r"(^|_)deg(_|$)|(^|_)phase", "deg"),
    (r"rad_s|(^|_)omega|bandwidth|(^|_)wo(_|$)", "rad/s"),
    (r"rise_time|settling|margin_s|(^|_)ts_s$|window_start_s|_from_s$", "s"),
    (r"std_tau|std_f_hat|max_ef|estimation_error|trend_error|max_error|steady_amplitude|"
     r"initial_peak|later_max|posture_peak|velocity_peak|error_effect", "N"),
)  # fmt: skip


def _metric_in(key: str) -> str | None:
    """The unit of a metric of :data:`UNITS` named inside ``key`` (longest name first)."""
    for name in sorted(UNITS, key=len, reverse=True):
        if re.search(rf"(^|_){name}(_|$)", key):
            return UNITS[name]
    return None


def measured_unit(claim_id: str, key: str) -> str:
    """The unit of ``Claim.measured[key]`` of claim ``claim_id`` (``"1"``: a pure number).

    Raises :class:`~omr_freq.errors.ParameterError` for a name no rule covers (a new number of
    the ledger needs its unit here).
    """
    for pattern, unit in _BY_CLAIM.get(claim_id, ()):
        if re.search(pattern, key):
            return unit
    low = key.lower()
    if _DIMENSIONLESS.search(low):
        return "1"
    unit = _metric_in(low)
    if unit is not None:
        return unit
    for pattern, unit in _PATTERNS:
        if re.search(pattern, low):
            return unit
    raise ParameterError(
        f"claim {claim_id!r}: no unit known for the measured {key!r}; add a rule to "
        "omr_freq.studies.ren2020.claim_units"
    )


def claim_units(claims: Iterable[object]) -> dict[str, dict[str, str]]:
    """``{claim id: {measured name: unit}}`` for ``claims`` (:class:`~omr_freq.ledger.Claim`)."""
    return {
        c.id: {k: measured_unit(c.id, k) for k in c.measured}  # type: ignore[attr-defined]
        for c in claims
    }
