"""Frequency-domain analysis (Sec. 4.1, Fig. 5): phase without wrapping, bandwidth, slopes,
phase-lag reduction, step metrics and noise gains, each against the analytic result for
wo^k / (s + wo)^k."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
import scipy.special
from hypothesis import given, settings
from hypothesis import strategies as st

from omr_freq.analysis import frequency as fr
from omr_freq.errors import ParameterError
from omr_freq.params import OBSERVERS, RobotParams
from omr_freq.symbolic import lti

#: Relative degree of F -> F^ (Eqs. 33-36): G = wo^k / (s + wo)^k.
K = {"teso": 3, "reso": 2, "seso": 1}
#: Integrations from force to the measured signal (q for TESO, q' otherwise).
PLANT_ORDER = {"teso": 2, "reso": 1, "seso": 1}
EPS = np.finfo(float).eps


def analytic_phase_deg(k: int, omega: np.ndarray, wo: float) -> np.ndarray:
    return -k * np.degrees(np.arctan(np.asarray(omega) / wo))


def analytic_bandwidth(k: int, wo: float, drop: float = 1 / math.sqrt(2)) -> float:
    """|G(j w)| = (1 + (w/wo)^2)^(-k/2) = drop  =>  w = wo sqrt(drop^(-2/k) - 1)."""
    return wo * math.sqrt(drop ** (-2 / k) - 1)


def erlang_time(k: int, level: float, wo: float) -> float:
    """Time at which the step response of wo^k/(s + wo)^k (an Erlang CDF) reaches ``level``."""
    return float(scipy.special.gammaincinv(k, level)) / wo


@pytest.fixture(scope="module")
def comparison() -> fr.FrequencyComparison:
    return fr.compare(5.0)


# --- phase ---------------------------------------------------------------------------------------


def test_python_control_wraps_the_phase(wo: float) -> None:
    # STYLE.md's measured pitfall: TESO at 50 rad/s reads +107 deg in python-control, -253 deg true.
    g = lti.disturbance_tf("teso", wo)
    true = -3 * math.degrees(math.atan(50.0 / wo))
    wrapped = float(np.degrees(np.asarray(ct.frequency_response(g, [50.0]).phase).ravel()[0]))
    assert -180 < wrapped <= 180, f"python-control phase {wrapped} not in (-180, 180]"
    assert abs(wrapped - (true + 360)) < 1e-9, f"wrapped phase {wrapped}, expected {true + 360}"
    assert 106 < wrapped < 108, f"the pitfall moved: python-control now gives {wrapped} deg"
    ours = float(fr.phase_deg(g, [50.0])[0])
    assert abs(ours - true) < 1e-9, f"phase_deg = {ours} deg, -3 atan(50/5) = {true} deg"
    assert -253 < ours < -252.8, f"phase_deg = {ours}, the paper's TESO lags ~252.87 deg here"


@pytest.mark.parametrize("name", OBSERVERS)
@pytest.mark.parametrize("wo", [0.1, 5.0, 1000.0])
def test_phase_deg_matches_unwrapped_and_analytic(name: str, wo: float) -> None:
    g, w = lti.disturbance_tf(name, wo), fr.default_omega(wo)
    ph = fr.phase_deg(g, w)
    un = fr.unwrapped_phase_deg(g, w)
    # Two roundings of angles of size <= 270 deg: ~1e-13 deg; 1e-9 leaves room.
    assert np.max(np.abs(ph - un)) < 1e-9, f"{name}: pole-zero vs unwrapped phase differ"
    assert np.max(np.abs(ph - analytic_phase_deg(K[name], w, wo))) < 1e-9, (
        f"{name}: phase_deg differs from -{K[name]} atan(w/wo)"
    )


@pytest.mark.parametrize("name", OBSERVERS)
@pytest.mark.parametrize("path", ["measurement_tf", "position_noise_tf"])
def test_phase_of_noise_paths(name: str, path: str, params: RobotParams, wo: float) -> None:
    # Zeros at the origin and a negative gain: the pole-zero phase must still match unwrapping.
    g, w = getattr(lti, path)(name, wo, params), fr.default_omega(wo)
    diff = np.max(np.abs(fr.phase_deg(g, w) - fr.unwrapped_phase_deg(g, w)))
    assert diff < 1e-9, f"{name} {path}: phase_deg vs unwrapped differ by {diff:.2e} deg"


def test_phase_negative_gain() -> None:
    g, w = ct.tf([-5.0], [1.0, 5.0]), np.logspace(-3, 4, 300)
    np.testing.assert_allclose(fr.phase_deg(g, w), -180 + analytic_phase_deg(1, w, 5.0), atol=1e-9,
                               err_msg="-5/(s+5) must have phase -180 - atan(w/5)")  # fmt: skip
    # unwrapped_phase_deg anchors at np.angle of the DC gain, +180 for a negative gain, so the two
    # branches may differ by a whole turn; only the shape has to agree.
    diff = fr.unwrapped_phase_deg(g, w) - fr.phase_deg(g, w)
    np.testing.assert_allclose(diff - 360 * np.round(diff / 360), 0, atol=1e-9)
    assert np.ptp(diff) < 1e-9, "unwrapped and pole-zero phase differ by more than a constant turn"


def test_phase_refuses_imaginary_poles() -> None:
    with pytest.raises(ParameterError, match=r"`sys` has poles on the imaginary axis"):
        fr.phase_deg(ct.tf([1.0], [1.0, 0.0, 4.0]), [1.0, 3.0])


# --- magnitude: bandwidth, slopes, limits ---------------------------------------------------------


@pytest.mark.parametrize("name", OBSERVERS)
@pytest.mark.parametrize("wo", [0.1, 5.0, 1000.0])
def test_bandwidth_3db_analytic(name: str, wo: float) -> None:
    got, expected = fr.bandwidth_3db(lti.disturbance_tf(name, wo)), analytic_bandwidth(K[name], wo)
    # Brent's method to xtol 1e-14 on |G| - 1/sqrt2: the root is found to a few ulp.
    assert math.isclose(got, expected, rel_tol=1e-9), (
        f"{name}: {got}, wo sqrt(2^(1/k) - 1) = {expected}"
    )


@pytest.mark.parametrize("name", OBSERVERS)
@pytest.mark.parametrize("wo", [0.1, 5.0, 1000.0])
def test_bandwidth_against_python_control(name: str, wo: float) -> None:
    g, k = lti.disturbance_tf(name, wo), K[name]
    ours = fr.bandwidth_3db(g)
    # ct.bandwidth bisects to an absolute xtol of 2e-12 rad/s: relative 2e-12/bw (x2 margin).
    tol = 2 * 2e-12 / ours + 4 * EPS
    # python-control's default drop is exactly -3 dB (|G| = 10^(-3/20) = 0.7079), not 1/sqrt2
    # (-3.0103 dB): measured 0.19 % (TESO) to 0.24 % (SESO) lower. That gap is the definition, not
    # accuracy; with the same drop the two agree to python-control's bisection tolerance.
    same_drop = float(ct.bandwidth(g, dbdrop=-10 * math.log10(2)))
    assert abs(same_drop / ours - 1) < tol, (
        f"{name}: ct.bandwidth(-3.0103 dB) = {same_drop}, ours {ours}"
    )
    default = float(ct.bandwidth(g))
    expected = analytic_bandwidth(k, wo, 10 ** (-3 / 20))
    assert abs(default / expected - 1) < tol, (
        f"{name}: ct.bandwidth = {default}, -3 dB exactly {expected}"
    )


@pytest.mark.parametrize("name", OBSERVERS)
def test_hf_slope_and_phase_limit(name: str, comparison: fr.FrequencyComparison) -> None:
    o, k = comparison[name], K[name]
    wo = comparison.wo
    # Between 100 wo and 1000 wo the slope of (1 + x^2)^(-k/2) is -20 k (1 - 2e-5): within 0.01.
    assert abs(o.hf_slope_db_dec + 20 * k) < 0.01, f"{name}: slope {o.hf_slope_db_dec} dB/dec"
    slope = fr.hf_slope_db_per_decade(lti.disturbance_tf(name, wo), 100 * wo)
    assert slope == o.hf_slope_db_dec, f"{name}: compare() slope {o.hf_slope_db_dec} != {slope}"
    assert o.relative_degree == k, f"{name}: relative degree {o.relative_degree}, expected {k}"
    assert o.hf_phase_limit_deg == -90.0 * k, f"{name}: phase limit {o.hf_phase_limit_deg}"
    # At 1e6 wo the phase is k atan(1e-6) rad = 5.7e-5 k deg short of the limit.
    far = float(fr.phase_deg(lti.disturbance_tf(name, wo), [1e6 * wo])[0])
    assert abs(far - o.hf_phase_limit_deg) < 1e-4 * k, f"{name}: phase at 1e6 wo is {far}"


@pytest.mark.parametrize("name", OBSERVERS)
def test_comparison_fields(name: str, comparison: fr.FrequencyComparison) -> None:
    o, k, wo = comparison[name], K[name], comparison.wo
    assert list(comparison.observers) == list(OBSERVERS), "compare() must keep the paper's order"
    assert o.observer == name and o.wo == wo, f"{name}: labels {o.observer}, {o.wo}"
    np.testing.assert_array_equal(o.omega, comparison.omega, err_msg="grids differ")
    mag = 20 * np.log10((1 + (o.omega / wo) ** 2) ** (-k / 2))
    np.testing.assert_allclose(o.magnitude_db, mag, rtol=0, atol=1e-9, err_msg=f"{name}: |G| dB")
    np.testing.assert_allclose(o.phase_deg, analytic_phase_deg(k, o.omega, wo), rtol=0, atol=1e-9)
    assert o.bandwidth == fr.bandwidth_3db(lti.disturbance_tf(name, wo)), f"{name}: bandwidth"
    # wo lies on the default grid: the interpolations read the analytic values there.
    assert abs(o.attenuation_db(wo) - 10 * k * math.log10(2)) < 1e-9, f"{name}: attenuation at wo"
    assert abs(o.phase_at(wo) + 45 * k) < 1e-9, f"{name}: phase at wo = {o.phase_at(wo)}"


# --- phase-lag reduction (the SESO claim) ---------------------------------------------------------


def test_phase_lag_reduction_against_teso(comparison: fr.FrequencyComparison) -> None:
    # Lag k atan(w/wo) at every w: SESO 1/3 and RESO 2/3 of TESO's, so 66.67 % and 33.33 %.
    assert set(comparison.reduction_pct) == {"reso", "seso"}, (
        f"keys {set(comparison.reduction_pct)}"
    )
    for name, expected in (("seso", 200 / 3), ("reso", 100 / 3)):
        red = comparison.reduction_pct[name]
        np.testing.assert_allclose(red, expected, rtol=1e-9, err_msg=f"{name} phase-lag reduction")
    assert np.all(comparison.reduction_pct["seso"] > 60), "paper: SESO reduces the lag by > 60 %"


def test_phase_lag_reduction_pct_definition() -> None:
    got = fr.phase_lag_reduction_pct([-270.0, -90.0, 0.0, 10.0], [-90.0, -90.0, -5.0, 0.0])
    assert got[0] == pytest.approx(100 * (1 - 90 / 270)), f"270 -> 90 deg: {got[0]}"
    assert got[1] == 0.0, f"equal lags: {got[1]}"
    assert np.isnan(got[2]) and np.isnan(got[3]), (
        f"zero or negative reference lag must be NaN: {got}"
    )


# --- step responses ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", OBSERVERS)
def test_step_metrics_against_erlang(name: str, comparison: fr.FrequencyComparison) -> None:
    step, k, wo = comparison[name].step, K[name], comparison.wo
    dt = step.horizon / (len(step.t) - 1)
    assert step.horizon == pytest.approx(30 / wo), f"{name}: horizon {step.horizon}"
    rise = erlang_time(k, 0.9, wo) - erlang_time(k, 0.1, wo)  # ln(9)/wo for SESO
    if name == "seso":
        assert rise == pytest.approx(math.log(9) / wo, rel=1e-12), (
            "Erlang(1) rise must be ln 9 / wo"
        )
    # step_info reads crossings on the samples: each crossing is off by less than one step.
    assert abs(step.rise_time - rise) <= dt, (
        f"{name}: rise {step.rise_time}, analytic {rise} (dt {dt})"
    )
    settle = erlang_time(k, 0.98, wo)
    assert abs(step.settling_time - settle) <= dt, (
        f"{name}: settling {step.settling_time} vs {settle}"
    )
    # Real repeated poles: the Erlang CDF is monotone, so no overshoot (beyond rounding).
    assert step.overshoot_pct <= 1e-6, f"{name}: overshoot {step.overshoot_pct} %"
    assert np.all(np.diff(step.y) >= -1e-12), f"{name}: step response not monotone"
    assert abs(step.y[-1] - 1) < 1e-9, f"{name}: step response ends at {step.y[-1]}"


def test_seso_rise_time_resolution(wo: float) -> None:
    g = lti.disturbance_tf("seso", wo)
    for n in (101, 1001, 10001):
        m = fr.step_metrics(g, horizon=6.0, n_points=n)
        assert abs(m.rise_time - math.log(9) / wo) <= 6.0 / (n - 1), (
            f"rise {m.rise_time} at n = {n}"
        )


def test_seso_fastest(comparison: fr.FrequencyComparison) -> None:
    rise = {n: comparison[n].step.rise_time for n in OBSERVERS}
    assert rise["seso"] < rise["reso"] < rise["teso"], f"rise times {rise}"


# --- noise ---------------------------------------------------------------------------------------


def test_noise_gains(comparison: fr.FrequencyComparison, params: RobotParams) -> None:
    wo, Mx = comparison.wo, params.M_channel("x")
    seso = comparison["seso"]
    # |M wo j w / (j w + wo)| at w = 100 wo is M wo * 100/sqrt(10001): 5e-5 short of M wo.
    assert abs(seso.noise_hf_gain / (Mx * wo) - 1) < 1e-4, f"SESO noise {seso.noise_hf_gain}"
    assert seso.noise_unit == "N s/m" and comparison["teso"].noise_unit == "N/m", "noise units"
    for name in OBSERVERS:
        g = lti.measurement_tf(name, wo, params)
        slope = fr.hf_slope_db_per_decade(g, 100 * wo)
        expected = -20.0 * (K[name] - PLANT_ORDER[name])  # y -> F^ is -M s^k G
        assert abs(slope - expected) < 0.01, f"{name}: noise slope {slope}, expected {expected}"
        pos = fr.hf_slope_db_per_decade(lti.position_noise_tf(name, wo, params), 100 * wo)
        assert abs(pos + 20.0 * (K[name] - 2)) < 0.01, f"{name}: position-noise slope {pos}"
        np.testing.assert_allclose(
            comparison[name].noise_magnitude, fr.magnitude(g, comparison.omega), rtol=1e-14,
            err_msg=f"{name}: noise magnitude",
        )  # fmt: skip
    # SESO's flat noise gain is the price of its speed: 100x RESO's at 100 wo (same unit).
    ratio = seso.noise_hf_gain / comparison["reso"].noise_hf_gain
    assert 90 < ratio < 110, f"SESO/RESO noise gain at 100 wo: {ratio}"


# --- sweeps ---------------------------------------------------------------------------------------


def test_sweep_wo_against_analytic(params: RobotParams) -> None:
    wos = np.array([1.0, 5.0, 20.0])
    sw = fr.sweep_wo(wos, omega_ref=10.0, params=params)
    Mx = params.M_channel("x")
    for name in OBSERVERS:
        k, p = K[name], PLANT_ORDER[name]
        for i, v in enumerate(wos):
            assert math.isclose(sw.bandwidth[name][i], analytic_bandwidth(k, v), rel_tol=1e-9)
            assert abs(sw.phase_at_omega_deg[name][i] - analytic_phase_deg(k, 10.0, v)) < 1e-9
            dt = 30.0 / v / 3000
            rise = erlang_time(k, 0.9, v) - erlang_time(k, 0.1, v)
            assert abs(sw.rise_time[name][i] - rise) <= dt, f"{name}: rise at wo = {v}"
            w = 100 * v  # |M w^p G(j w)|
            noise = Mx * w**p * (1 + (w / v) ** 2) ** (-k / 2)
            assert math.isclose(sw.noise_hf_gain[name][i], noise, rel_tol=1e-12), f"{name} noise"


# --- properties over wo ---------------------------------------------------------------------------

WO = st.floats(min_value=0.1, max_value=1000.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=25, deadline=None)
@given(wo=WO)
def test_unity_dc_gain(wo: float) -> None:
    for name in OBSERVERS:
        dc = float(np.real(ct.dcgain(lti.disturbance_tf(name, wo))))
        assert abs(dc - 1) < 1e-12, f"{name}: DC gain {dc} at wo = {wo}: F^ must track constant F"


@settings(max_examples=25, deadline=None)
@given(wo=WO)
def test_unwrapped_phase_non_increasing(wo: float) -> None:
    w = fr.default_omega(wo)
    for name in OBSERVERS:
        ph = fr.unwrapped_phase_deg(lti.disturbance_tf(name, wo), w)
        assert np.max(np.diff(ph)) <= 1e-9, f"{name}: phase rises by {np.max(np.diff(ph))} deg"
        assert ph[0] <= 0 and ph[-1] > -90 * K[name], (
            f"{name}: phase leaves [-90 k, 0]: {ph[[0, -1]]}"
        )


@settings(max_examples=25, deadline=None)
@given(wo=WO)
def test_seso_reduction_above_60pct_at_100wo(wo: float) -> None:
    w = [100 * wo]
    teso = fr.phase_deg(lti.disturbance_tf("teso", wo), w)
    seso = fr.phase_deg(lti.disturbance_tf("seso", wo), w)
    red = float(fr.phase_lag_reduction_pct(teso, seso)[0])
    assert red > 60, f"SESO phase-lag reduction {red} % at 100 wo, wo = {wo}"


@settings(max_examples=25, deadline=None)
@given(wo=WO)
def test_bandwidth_ordering(wo: float) -> None:
    bw = {n: fr.bandwidth_3db(lti.disturbance_tf(n, wo)) for n in OBSERVERS}
    assert bw["teso"] < bw["reso"] < bw["seso"], f"bandwidths {bw} at wo = {wo}"


# --- bad input ------------------------------------------------------------------------------------

_G = lti.disturbance_tf("seso", 5.0)
BAD = [
    ("default_omega", {"wo": -5.0}, ParameterError, r"`wo`"),
    ("default_omega", {"wo": float("nan")}, ParameterError, r"`wo`"),
    ("default_omega", {"wo": "5"}, ParameterError, r"`wo`"),
    ("default_omega", {"wo": 5.0, "points_per_decade": 0}, ParameterError, r"`points_per_decade`"),
    ("default_omega", {"wo": 5.0, "points_per_decade": -1}, ParameterError, r"`points_per_decade`"),
    (
        "default_omega",
        {"wo": 5.0, "decades_above": float("nan")},
        ParameterError,
        r"`decades_above`",
    ),
    ("compare", {"wo": -5.0}, ParameterError, r"`wo`"),
    ("compare", {"wo": 0.0}, ParameterError, r"`wo`"),
    ("compare", {"omega": [1.0, float("nan")]}, ParameterError, r"`omega`"),
    ("compare", {"omega": []}, ParameterError, r"`omega`"),
    ("compare", {"omega": [-1.0, 1.0]}, ParameterError, r"`omega`"),
    ("compare", {"omega": [[1.0, 2.0]]}, ParameterError, r"`omega`"),
    ("compare", {"observers": ("xeso",)}, ParameterError, r"`observer`"),
    ("compare", {"channel": "z"}, ParameterError, r"`channel`"),
    ("step_metrics", {"sys": _G, "horizon": -1.0}, ParameterError, r"`horizon`"),
    ("step_metrics", {"sys": _G, "horizon": float("nan")}, ParameterError, r"`horizon`"),
    ("step_metrics", {"sys": _G, "horizon": 0.0}, ParameterError, r"`horizon`"),
    ("step_metrics", {"sys": _G, "horizon": 6.0, "n_points": 1}, ParameterError, r"`n_points`"),
    ("step_metrics", {"sys": _G, "horizon": 6.0, "n_points": 0}, ParameterError, r"`n_points`"),
    ("bandwidth_3db", {"sys": _G, "omega_max": -1.0}, ParameterError, r"`omega_max`"),
    ("bandwidth_3db", {"sys": _G, "omega_max": float("nan")}, ParameterError, r"`omega_max`"),
    ("magnitude", {"sys": _G, "omega": [0.0, 1.0]}, ParameterError, r"`omega`"),
    ("phase_deg", {"sys": _G, "omega": []}, ParameterError, r"`omega`"),
    ("unwrapped_phase_deg", {"sys": _G, "omega": [float("inf")]}, ParameterError, r"`omega`"),
    ("hf_slope_db_per_decade", {"sys": _G, "omega": -1.0}, ParameterError, r"`omega`"),
    ("sweep_wo", {"wos": [1.0, -1.0]}, ParameterError, r"`wo`"),
    ("sweep_wo", {"wos": [1.0], "omega_ref": float("nan")}, ParameterError, r"`omega_ref`"),
]


def _bad_id(case: tuple) -> str:
    func, kwargs = case[0], {k: v for k, v in case[1].items() if k != "sys"}
    return f"{func}-" + ",".join(f"{k}={v!r}" for k, v in kwargs.items())


@pytest.mark.parametrize(("func", "kwargs", "exc", "match"), BAD, ids=[_bad_id(c) for c in BAD])
def test_bad_input(func: str, kwargs: dict, exc: type[Exception], match: str) -> None:
    with pytest.raises(exc, match=match):
        getattr(fr, func)(**kwargs)
