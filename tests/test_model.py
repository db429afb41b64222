"""The robot model of Eq. (1): numeric M, C, B against the SymPy derivation from wheel forces and
against the matrices printed in the paper; B's geometry; acceleration() and its validation."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from omr_freq.errors import ParameterError
from omr_freq.models import robot as model
from omr_freq.params import RobotParams
from omr_freq.symbolic.derivation import derive_robot_dynamics

# Matrices of a few entries of size ~1e2 built in different operation orders: agreement to a few
# ulp of the largest entry, so 1e-12 relative to the matrix norm leaves a wide margin.
RTOL = 1e-12
N_RANDOM = 25


@pytest.fixture(scope="module")
def rng_thetas() -> np.ndarray:
    rng = np.random.default_rng(20200124)
    return np.concatenate(
        [[0.0, np.pi / 2, np.pi, -np.pi / 3], rng.uniform(-4 * np.pi, 4 * np.pi, N_RANDOM)]
    )


def _rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


# --- B(theta): geometry -------------------------------------------------------------------------


def test_B_times_B_inverse_is_identity(params: RobotParams, rng_thetas: np.ndarray) -> None:
    for th in rng_thetas:
        prod = model.input_matrix(params, th) @ model.input_matrix_inv(params, th)
        assert _rel_err(prod, np.eye(3)) < RTOL, f"B B^-1 != I at theta = {th}: {prod}"
        prod2 = model.input_matrix_inv(params, th) @ model.input_matrix(params, th)
        assert _rel_err(prod2, np.eye(3)) < RTOL, f"B^-1 B != I at theta = {th}"


def test_det_B_independent_of_theta(params: RobotParams, rng_thetas: np.ndarray) -> None:
    dets = np.array([np.linalg.det(model.input_matrix(params, th)) for th in rng_thetas])
    # det via LU of a well-conditioned 3 x 3 matrix: a few ulp.
    np.testing.assert_allclose(dets, dets[0], rtol=1e-13, err_msg="det B(theta) varies with theta")
    assert abs(dets[0]) > 0, "B is singular"


def test_det_B_symbolically_theta_free() -> None:
    rd = derive_robot_dynamics()
    det = sp.simplify(rd.B.det())
    assert rd.symbols["theta"] not in det.free_symbols, f"det B depends on theta: {det}"


def test_B_columns_are_unit_wheel_directions(params: RobotParams, rng_thetas: np.ndarray) -> None:
    for th in rng_thetas:
        b = model.input_matrix(params, th) / params.p2
        for j, offset in enumerate((2 * np.pi / 3, -2 * np.pi / 3, 0.0)):
            expected = [np.cos(th + offset), np.sin(th + offset)]
            np.testing.assert_allclose(
                b[:2, j], expected, rtol=0, atol=1e-15,
                err_msg=f"column {j + 1} of B/p2 is not the unit vector at theta {offset:+.3f} rad",
            )  # fmt: skip
        np.testing.assert_allclose(b[2], params.L0, rtol=1e-15, err_msg="row 3 of B/p2 must be L0")
        np.testing.assert_allclose(
            model.wheel_directions(th), b[:2], rtol=0, atol=1e-15,
            err_msg="wheel_directions disagrees with input_matrix",
        )  # fmt: skip


def test_forces_voltages_round_trip(params: RobotParams) -> None:
    rng = np.random.default_rng(1)
    for _ in range(N_RANDOM):
        th, u = rng.uniform(-np.pi, np.pi), rng.uniform(-24, 24, 3)
        tau = model.forces_from_voltages(params, th, u)
        np.testing.assert_allclose(tau, model.input_matrix(params, th) @ u, rtol=1e-15)
        back = model.voltages_from_forces(params, th, tau)
        assert _rel_err(back, u) < RTOL, f"B^-1 (B u) != u at theta = {th}"


# --- M, C, B against the derivation from wheel forces -------------------------------------------


def _numeric_subs(params: RobotParams, theta: float, theta_dot: float) -> dict:
    sym = derive_robot_dynamics().symbols
    values = {
        "m": params.m, "Iv": params.Iv, "L0": params.L0, "p0": params.p0, "p1": params.p1,
        "p2": params.p2, "theta": theta, "theta_dot": theta_dot,
    }  # fmt: skip
    return {sym[k]: v for k, v in values.items()}


def _eval(mat: sp.Matrix, subs: dict) -> np.ndarray:
    return np.array(mat.evalf(subs=subs, n=30).tolist(), dtype=float)


@pytest.mark.parametrize("custom", [False, True], ids=["paper", "custom"])
def test_derived_dynamics_equal_model(custom: bool) -> None:
    # The paper's robot, and one far from it so a coincidence of values cannot hide a wrong term.
    p = (
        RobotParams(m=3.0, Iv=2.0, r=0.1, L0=0.7, I0=1e-3, b0=0.01, n=10.0)
        if custom
        else RobotParams()
    )
    rd = derive_robot_dynamics()
    rng = np.random.default_rng(7)
    for theta, theta_dot in rng.uniform(-5, 5, (8, 2)):
        subs = _numeric_subs(p, theta, theta_dot)
        pairs = (
            ("M", rd.M, model.mass_matrix(p)),
            ("C", rd.C, model.coriolis_matrix(p, theta_dot)),
            ("B", rd.B, model.input_matrix(p, theta)),
        )
        for name, derived, numeric in pairs:
            err = _rel_err(numeric, _eval(derived, subs))
            assert err < RTOL, (
                f"model {name} differs from the wheel-force derivation by {err:.2e} "
                f"(theta = {theta:.3f}, theta' = {theta_dot:.3f})"
            )


def _printed(sym: dict) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """M, C and B exactly as EQUATIONS.md prints Eq. (1) (B in its default reading)."""
    m, Iv, L0, p0, p1, p2 = (sym[k] for k in ("m", "Iv", "L0", "p0", "p1", "p2"))
    th, thd = sym["theta"], sym["theta_dot"]
    c, s, r3 = sp.cos(th), sp.sin(th), sp.sqrt(3) / 2
    h = sp.Rational(3, 2)
    M = sp.diag(h * p0 + m, h * p0 + m, 3 * p0 * L0**2 + Iv)
    C = sp.Matrix([[h * p1, h * p0 * thd, 0], [-h * p0 * thd, h * p1, 0], [0, 0, 3 * p1 * L0**2]])
    B = p2 * sp.Matrix(
        [[-c / 2 - r3 * s, -c / 2 + r3 * s, c], [-s / 2 + r3 * c, -s / 2 - r3 * c, s], [L0, L0, L0]]
    )
    return M, C, B


def _is_zero(mat: sp.Matrix) -> bool:
    return all(sp.simplify(sp.expand_trig(e)) == 0 for e in mat)


def test_derived_dynamics_equal_printed_forms() -> None:
    rd = derive_robot_dynamics()
    M, C, B = _printed(rd.symbols)
    assert _is_zero(rd.M - M), f"derived M {rd.M} != printed M {M}"
    assert _is_zero(rd.C - C), f"derived C {rd.C} != printed C {C}"
    assert _is_zero(rd.B - B), f"derived B {rd.B} != printed B (default reading) {B}"


def test_garbled_reading_of_B_is_inconsistent() -> None:
    # The alternative reading of the garbled row-2 column-2 entry: -s/2 + (sqrt3/2) c.
    rd = derive_robot_dynamics()
    sym = rd.symbols
    _, _, B = _printed(sym)
    th, c, s = sym["theta"], sp.cos(sym["theta"]), sp.sin(sym["theta"])
    garbled = B.copy()
    garbled[1, 1] = sym["p2"] * (-s / 2 + sp.sqrt(3) / 2 * c)
    col = garbled[:2, 1] / sym["p2"]
    norm_sq = sp.simplify(col.dot(col))
    assert sp.simplify(norm_sq - 1) != 0, "garbled column 2 should not be a unit vector"
    assert abs(float(norm_sq.subs(th, 0.3)) - 1) > 0.1, f"|column 2|^2 = {norm_sq} is ~1 at 0.3 rad"
    assert not _is_zero(rd.B - garbled), "the wheel-force derivation must not give the garbled B"
    # Worse: with that entry B is singular at theta = 0 (its det depends on theta).
    det = sp.simplify(garbled.det())
    assert th in det.free_symbols, f"garbled det B should depend on theta, got {det}"
    assert sp.simplify(det.subs(th, 0)) == 0, "garbled B should be singular at theta = 0"


# --- acceleration() -----------------------------------------------------------------------------


def test_acceleration_satisfies_eq1(params: RobotParams) -> None:
    rng = np.random.default_rng(3)
    for _ in range(N_RANDOM):
        q, q_dot = rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3)
        u, d = rng.uniform(-24, 24, 3), rng.uniform(-10, 10, 3)
        qdd = model.acceleration(params, q, q_dot, u, d)
        lhs = model.mass_matrix(params) @ qdd + model.coriolis_matrix(params, q_dot[2]) @ q_dot + d
        rhs = model.input_matrix(params, q[2]) @ u
        scale = np.linalg.norm(rhs) + np.linalg.norm(d) + np.linalg.norm(lhs - d)
        assert np.linalg.norm(lhs - rhs) <= RTOL * scale, (
            f"M q'' + C q' + d - B u = {lhs - rhs} for q = {q}, q' = {q_dot}, u = {u}, d = {d}"
        )


def test_acceleration_default_disturbance_is_zero(params: RobotParams) -> None:
    q, q_dot, u = [0.1, -0.2, 0.3], [0.5, 0.1, -0.4], [3.0, -2.0, 1.0]
    np.testing.assert_array_equal(
        model.acceleration(params, q, q_dot, u),
        model.acceleration(params, q, q_dot, u, [0.0, 0.0, 0.0]),
        err_msg="default d must be zero",
    )


GOOD = {"q": [0.0, 0.0, 0.0], "q_dot": [0.0, 0.0, 0.0], "u": [1.0, 1.0, 1.0], "d": [0.0, 0.0, 0.0]}
BAD_ACCEL = [
    ({"q": [0.0, 0.0]}, ParameterError, r"`q` must have shape \(3,\), got shape \(2,\)"),
    ({"q": [[0.0, 0.0, 0.0]]}, ParameterError, r"`q` must have shape \(3,\)"),
    ({"q_dot": [0.0] * 4}, ParameterError, r"`q_dot` must have shape \(3,\)"),
    ({"u": 1.0}, ParameterError, r"`u` must have shape \(3,\), got shape \(\)"),
    ({"d": np.zeros((3, 1))}, ParameterError, r"`d` must have shape \(3,\)"),
    ({"q": [0.0, float("nan"), 0.0]}, ParameterError, r"`q` must be finite"),
    ({"q_dot": [0.0, 0.0, float("inf")]}, ParameterError, r"`q_dot` must be finite"),
    ({"u": [float("nan")] * 3}, ParameterError, r"`u` must be finite"),
    ({"d": [0.0, -float("inf"), 0.0]}, ParameterError, r"`d` must be finite"),
    ({"u": [0.0, 0.0, "a"]}, ParameterError, r"`u`"),
]


@pytest.mark.parametrize(("kwargs", "exc", "match"), BAD_ACCEL, ids=repr)
def test_acceleration_bad_input(
    params: RobotParams, kwargs: dict, exc: type[Exception], match: str
) -> None:
    with pytest.raises(exc, match=match):
        model.acceleration(params, **{**GOOD, **kwargs})
