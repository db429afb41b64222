"""The SymPy -> python-control boundary: every numeric object against the symbolic expression it
comes from, and against another construction of the same system."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
import sympy as sp

from omr_freq.errors import ParameterError, SymbolicError
from omr_freq.params import CHANNELS, LINEAR_OBSERVERS, OBSERVERS, RobotParams
from omr_freq.symbolic import lti
from omr_freq.symbolic.derivation import SYMBOLS, derive

s_, wo_, M_ = SYMBOLS["s"], SYMBOLS["wo"], SYMBOLS["M"]
ORDER = {"teso": 3, "reso": 2, "seso": 1}  # poles of F -> F^ (Eqs. 33-36)
ERROR_ORDER = {"teso": 3, "reso": 2, "seso": 2}  # states of the error dynamics
PLANT_ORDER = {"teso": 2, "reso": 1, "seso": 1}  # integrations force -> measured signal

# Two evaluations of the same rational function of degree <= 3 with coefficients of size wo^3:
# the rounding in either is a few ulp times the condition of the evaluation, far below 1e-10.
RTOL_FR = 1e-10


def omega_grid(wo: float) -> np.ndarray:
    return np.logspace(np.log10(wo) - 3, np.log10(wo) + 3, 241)


def fresp(sys: ct.LTI, omega: np.ndarray, out: int = 0, inp: int = 0) -> np.ndarray:
    r = ct.frequency_response(sys, omega, squeeze=False)
    return np.asarray(r.complex)[out, inp]


def assert_close(a: np.ndarray, b: np.ndarray, rtol: float, what: str) -> None:
    err = np.abs(a - b) / np.abs(b)
    assert np.all(err <= rtol), f"{what}: max relative error {err.max():.3e} > {rtol:g}"


def sym_fresp(expr: sp.Expr, omega: np.ndarray, wo: float, M: float = 1.0) -> np.ndarray:
    f = sp.lambdify((s_, wo_, M_), expr, modules="numpy")
    return np.asarray(f(1j * omega, wo, M), dtype=complex) * np.ones_like(omega)


# --- transfer functions against the symbolic expressions ----------------------------------------


@pytest.mark.parametrize("name", OBSERVERS)
@pytest.mark.parametrize("wo", [0.3, 5.0, 200.0])
def test_disturbance_tf_matches_sympy(name: str, wo: float) -> None:
    w = omega_grid(wo)
    expected = sym_fresp(derive(name).disturbance_tf_wo, w, wo)
    got = fresp(lti.disturbance_tf(name, wo), w)
    assert_close(got, expected, RTOL_FR, f"{name} disturbance_tf at wo = {wo}")


@pytest.mark.parametrize("name", OBSERVERS)
@pytest.mark.parametrize("channel", CHANNELS)
def test_noise_tfs_match_sympy(name: str, channel: str, params: RobotParams, wo: float) -> None:
    w, d, Mj = omega_grid(wo), derive(name), params.M_channel(channel)
    pairs = (
        ("measurement_tf", d.measurement_tf_wo, lti.measurement_tf(name, wo, params, channel)),
        (
            "position_noise_tf",
            d.position_noise_tf_wo,
            lti.position_noise_tf(name, wo, params, channel),
        ),
    )
    for label, expr, sys in pairs:
        assert_close(
            fresp(sys, w), sym_fresp(expr, w, wo, Mj), RTOL_FR, f"{name} {label} ({channel})"
        )


@pytest.mark.parametrize("name", OBSERVERS)
def test_disturbance_ss_matches_tf(name: str, wo: float) -> None:
    w = omega_grid(wo)
    ss, tf = lti.disturbance_ss(name, wo), lti.disturbance_tf(name, wo)
    assert ss.nstates == ERROR_ORDER[name], f"{name}: disturbance_ss has {ss.nstates} states"
    assert_close(fresp(ss, w), fresp(tf, w), RTOL_FR, f"{name} disturbance_ss vs disturbance_tf")


# --- the realization in feedback with the plant ---------------------------------------------------


def plant(M: float, k: int) -> ct.StateSpace:
    """M y^(k) = tau - F with outputs [y, tau] (tau passed through to the observer)."""
    if k == 2:
        A, B = [[0.0, 1.0], [0.0, 0.0]], [[0.0, 0.0], [1.0 / M, -1.0 / M]]
        C, D = [[1.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [1.0, 0.0]]
    else:
        A, B = [[0.0]], [[1.0 / M, -1.0 / M]]
        C, D = [[1.0], [0.0]], [[0.0, 0.0], [1.0, 0.0]]
    return ct.ss(A, B, C, D, inputs=["tau", "F"], outputs=["y", "tau_out"])


@pytest.mark.parametrize("name", OBSERVERS)
@pytest.mark.parametrize("channel", CHANNELS)
def test_observer_ss_with_plant_gives_disturbance_tf(
    name: str, channel: str, params: RobotParams, wo: float
) -> None:
    obs = lti.observer_ss(name, wo, params, channel)
    assert obs.ninputs == 2 and obs.noutputs == 1, (
        f"{name}: observer_ss is {obs.ninputs}x{obs.noutputs}"
    )
    loop = ct.series(plant(params.M_channel(channel), PLANT_ORDER[name]), obs)
    w = omega_grid(wo)
    G = fresp(lti.disturbance_tf(name, wo), w)
    from_F = fresp(loop, w, inp=1)
    # Measured <= 2e-13 here. The cancellation between the plant's 1/s^k and the observer's s^k
    # grows like eps/omega^k at low absolute frequency, so keep omega >= 5e-3 rad/s (wo = 5).
    assert_close(from_F, G, RTOL_FR, f"{name} ({channel}): plant + observer_ss, F -> F^")
    # tau reaches F^ through two paths that must cancel: compare with the size of one of them.
    from_tau = fresp(loop, w, inp=0)
    direct = np.abs(fresp(obs, w, inp=1))
    leak = np.max(np.abs(from_tau) / direct)
    assert leak <= RTOL_FR, f"{name} ({channel}): tau leaks into F^, max |G_tau| / |Q| = {leak:.2e}"


# --- poles ---------------------------------------------------------------------------------------


def repeated_root_tol(k: int, wo: float) -> float:
    """Bound on how far rounding moves a k-fold root -wo.

    A relative perturbation delta ~ eps of the coefficients of (s + wo)^k (whose sizes sum to
    2^k wo^k) moves a k-fold root by about (2^k delta)^(1/k) wo = 2 delta^(1/k) wo. With delta up to
    8 eps that is 4 eps^(1/k) wo (6e-6 wo for k = 3; 1.5e-8 wo for k = 2). A simple root moves by a
    few ulp.
    """
    eps = np.finfo(float).eps
    return 4 * eps ** (1 / k) * wo if k > 1 else 16 * eps * wo


@pytest.mark.parametrize("name", OBSERVERS)
@pytest.mark.parametrize("wo", [0.3, 5.0, 200.0])
def test_poles_at_minus_wo(name: str, wo: float) -> None:
    tf_poles = lti.disturbance_tf(name, wo).poles()
    k = ORDER[name]
    assert len(tf_poles) == k, f"{name}: {len(tf_poles)} poles, expected {k}"
    dev = np.max(np.abs(tf_poles + wo))
    assert dev <= repeated_root_tol(k, wo), f"{name}: TF poles {tf_poles} off -wo by {dev:.2e}"
    err_poles = lti.error_ss(name, wo).poles()
    ke = ERROR_ORDER[name]
    assert len(err_poles) == ke, f"{name}: {len(err_poles)} error poles, expected {ke}"
    dev = np.max(np.abs(err_poles + wo))
    assert dev <= repeated_root_tol(ke, wo), f"{name}: error poles {err_poles} off -wo by {dev:.2e}"


@pytest.mark.parametrize("channel", CHANNELS)
def test_seso_error_dc_gain_is_theorem1_bound(channel: str, params: RobotParams, wo: float) -> None:
    # For a constant F' the SESO errors settle at exactly sigma_1 = F'/(M wo^2), sigma_2 = F'/(M wo)
    # (Theorem 1, Eq. 18, attained with equality).
    Mj = params.M_channel(channel)
    dc = np.asarray(ct.dcgain(lti.error_ss("seso", wo, params, channel))).ravel()
    expected = np.array([-1.0 / (Mj * wo**2), -1.0 / (Mj * wo)])
    np.testing.assert_allclose(dc, expected, rtol=1e-12, err_msg=f"SESO error DC gain ({channel})")


# --- three channels ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", OBSERVERS)
def test_observer_ss_mimo(name: str, params: RobotParams, wo: float) -> None:
    mimo = lti.observer_ss_mimo(name, wo, params)
    assert (mimo.ninputs, mimo.noutputs) == (6, 3), (
        f"{name}: {mimo.ninputs} in, {mimo.noutputs} out"
    )
    n = ERROR_ORDER[name]
    assert mimo.nstates == 3 * n, f"{name}: {mimo.nstates} states"
    assert list(mimo.input_labels) == [f"y_{c}" for c in CHANNELS] + [f"tau_{c}" for c in CHANNELS]
    assert list(mimo.output_labels) == [f"F_hat_{c}" for c in CHANNELS]
    # Block structure: channel i owns states i*n:(i+1)*n, inputs y_i (column i), tau_i (3 + i).
    for i, channel in enumerate(CHANNELS):
        one = lti.observer_ss(name, wo, params, channel)
        st = slice(i * n, (i + 1) * n)
        others = [j for j in range(3 * n) if not st.start <= j < st.stop]
        pairs = (
            ("A", mimo.A[st, st], one.A), ("B_y", mimo.B[st, [i]], one.B[:, [0]]),
            ("B_tau", mimo.B[st, [3 + i]], one.B[:, [1]]), ("C", mimo.C[[i], st], one.C),
            ("D_y", mimo.D[i, i], one.D[0, 0]), ("D_tau", mimo.D[i, 3 + i], one.D[0, 1]),
        )  # fmt: skip
        for label, got, expected in pairs:
            np.testing.assert_array_equal(got, expected, err_msg=f"{name}: {label} of {channel}")
        assert not np.any(mimo.A[st][:, others]), f"{name}: A couples {channel} to other channels"
        assert not np.any(mimo.C[i, others]), f"{name}: F^_{channel} reads other channels' states"
        cols = [c for c in range(6) if c not in (i, 3 + i)]
        assert not np.any(mimo.B[st][:, cols]), f"{name}: other inputs drive {channel}'s states"
        assert not np.any(mimo.D[i, cols]), f"{name}: other inputs feed through to F^_{channel}"
    # And the frequency response, channel by channel. The state-space evaluation is accurate to
    # rounding relative to the size of the intermediate states, not of a small output (y -> F^
    # vanishes like s^k at low frequency), so the error is bounded relative to the peak gain.
    w = omega_grid(wo)
    resp = np.asarray(ct.frequency_response(mimo, w).complex)
    for i, channel in enumerate(CHANNELS):
        one = lti.observer_ss(name, wo, params, channel)
        for col, inp in ((i, 0), (3 + i, 1)):
            ref = fresp(one, w, inp=inp)
            err = np.max(np.abs(resp[i, col] - ref)) / np.max(np.abs(ref))
            assert err <= RTOL_FR, f"{name}: MIMO input {col} -> F^_{channel} differs by {err:.2e}"


@pytest.mark.parametrize("name", OBSERVERS)
def test_disturbance_tf_mimo_diagonal(name: str, wo: float) -> None:
    mimo = lti.disturbance_tf_mimo(name, wo)
    assert (mimo.ninputs, mimo.noutputs) == (3, 3), f"{name}: disturbance_tf_mimo shape"
    w = omega_grid(wo)
    resp = np.asarray(ct.frequency_response(mimo, w).complex)
    G = fresp(lti.disturbance_tf(name, wo), w)
    for i in range(3):
        for j in range(3):
            if i == j:
                assert_close(resp[i, j], G, RTOL_FR, f"{name}: diagonal ({i}, {i})")
            else:
                assert not np.any(resp[i, j]), f"{name}: off-diagonal ({i}, {j}) is nonzero"


# --- the boundary refuses -------------------------------------------------------------------------


def test_sympy_to_tf_refuses_leftover_symbols() -> None:
    expr = derive("teso").measurement_tf_wo
    with pytest.raises(SymbolicError, match=r"free symbols \['M'\]"):
        lti.sympy_to_tf(expr, {wo_: 5.0})
    kappa = sp.Symbol("kappa")
    with pytest.raises(SymbolicError, match=r"free symbols \['kappa'\]"):
        lti.sympy_to_tf(kappa / (s_ + 1), {})
    with pytest.raises(SymbolicError, match=r"\['M', 'omega_o'\]"):
        lti.sympy_to_tf(expr, {})


def test_sympy_to_tf_normalizes(wo: float) -> None:
    # 2/(2 s + 4) = 1/(s + 2): leading denominator coefficient 1.
    g = lti.sympy_to_tf(2 / (2 * s_ + 4), {})
    np.testing.assert_allclose(g.den[0][0], [1.0, 2.0], err_msg="denominator not monic")
    np.testing.assert_allclose(g.num[0][0], [1.0], err_msg="numerator not scaled")


BAD_WO = [-5.0, 0.0, float("nan"), float("inf"), "5", True, None]
FUNCS = {
    "disturbance_tf": lambda w: lti.disturbance_tf("seso", w),
    "disturbance_ss": lambda w: lti.disturbance_ss("seso", w),
    "disturbance_tf_mimo": lambda w: lti.disturbance_tf_mimo("seso", w),
    "error_ss": lambda w: lti.error_ss("seso", w),
    "observer_ss": lambda w: lti.observer_ss("seso", w),
    "observer_ss_mimo": lambda w: lti.observer_ss_mimo("seso", w),
    "measurement_tf": lambda w: lti.measurement_tf("seso", w),
    "position_noise_tf": lambda w: lti.position_noise_tf("seso", w),
}


@pytest.mark.parametrize("func", FUNCS)
@pytest.mark.parametrize("bad", BAD_WO, ids=repr)
def test_bad_wo(func: str, bad: object) -> None:
    with pytest.raises(ParameterError, match=r"`wo` must be a positive finite number in rad/s"):
        FUNCS[func](bad)


BAD_OTHER = [
    (lambda: lti.disturbance_tf("xeso", 5.0), ParameterError, r"`observer`"),
    (lambda: lti.observer_ss_mimo("xeso", 5.0), ParameterError, r"`observer`"),
    (lambda: lti.observer_ss("seso", 5.0, channel="z"), ParameterError, r"`channel`"),
    (lambda: lti.error_ss("seso", 5.0, channel="z"), ParameterError, r"`channel`"),
    (lambda: lti.measurement_tf("teso", 5.0, channel="z"), ParameterError, r"`channel`"),
]


@pytest.mark.parametrize(
    ("call", "exc", "match"),
    BAD_OTHER,
    ids=[
        "tf-observer",
        "mimo-observer",
        "observer_ss-channel",
        "error_ss-channel",
        "noise-channel",
    ],
)
def test_bad_observer_or_channel(call, exc: type[Exception], match: str) -> None:
    with pytest.raises(exc, match=match):
        call()


def test_numeric_matrices_keep_float_entries_exact_and_refuse_complex_values():
    wo = wo_
    third = sp.Float(1 / 3)
    m = sp.Matrix([[third * wo, 2], [0, sp.sqrt(wo - 10)]])
    got = lti._matrix(m[:1, :], {wo: 3.0}, "test row")
    assert got.tolist() == [[float(third * 3.0), 2.0]]  # not 0.333333333333333 * 3
    with pytest.raises(SymbolicError, match="not real and finite"):
        lti._matrix(m, {wo: 5.0}, "test matrix")


def test_lti_objects_carry_the_canonical_name():
    assert lti.disturbance_tf("TESO", 5.0).name == "teso"
    assert lti.observer_ss("Seso", 5.0).name == "seso_x"
    assert lti.measurement_tf("RESO", 5.0).name == "reso_noise"


@pytest.mark.parametrize("observer", LINEAR_OBSERVERS)
@pytest.mark.parametrize("wo", [0.05, 5.0, 400.0])
def test_derived_tf_matches_substituting_then_cancelling(observer: str, wo: float) -> None:
    """The derived F -> F^ (cancelled once, its coefficients lambdified) against the expression
    substituted and cancelled at this wo (sympy_to_tf): the same orders, the same coefficients
    to rounding (sums of a few terms of size up to wo^n: 1e-12 relative)."""
    fast = lti.disturbance_tf(observer, wo)
    slow = lti.sympy_to_tf(derive(observer).disturbance_tf_wo, {SYMBOLS["wo"]: wo})
    for a, b in ((fast.num[0][0], slow.num[0][0]), (fast.den[0][0], slow.den[0][0])):
        assert a.shape == b.shape
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
