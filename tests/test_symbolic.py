"""The SymPy derivations of Sec. 3.1 and 4.1 against the paper's printed results (Eqs. 3-7, 12-15,
33-36), and two derivation paths against each other (error dynamics vs. realization in feedback with
the plant, in the Laplace domain and in the time domain)."""

from __future__ import annotations

import pytest
import sympy as sp
import typst

from omr_freq.errors import ParameterError
from omr_freq.params import OBSERVERS
from omr_freq.symbolic.derivation import (
    SYMBOLS,
    derive,
    derive_robot_dynamics,
    observer_spec,
    to_latex,
    to_typst,
)

s, lam, wo, M = SYMBOLS["s"], SYMBOLS["lambda"], SYMBOLS["wo"], SYMBOLS["M"]
tau, F, Fdot, y = SYMBOLS["tau"], SYMBOLS["F"], SYMBOLS["Fdot"], SYMBOLS["y"]

#: Order k of the bandwidth characteristic polynomial (lambda + wo)^k, Eqs. (4), (5), (15).
ORDER = {"teso": 3, "reso": 2, "seso": 2}
#: Integrations from force to the measured signal: q for TESO, q' for RESO and SESO.
PLANT_ORDER = {"teso": 2, "reso": 1, "seso": 1}


def same(a: sp.Expr, b: sp.Expr) -> bool:
    return sp.simplify(a - b) == 0


def same_matrix(a: sp.Matrix, b: sp.Matrix) -> bool:
    return a.shape == b.shape and all(sp.simplify(e) == 0 for e in (a - b))


def printed_gains(name: str) -> tuple[sp.Expr, ...]:
    """Bandwidth gains as printed: b0i (4), b1i (5), b2i (7)."""
    return {"teso": (3 * wo, 3 * wo**2, wo**3), "reso": (2 * wo, wo**2), "seso": (wo, wo)}[name]


def printed_tf(name: str) -> tuple[sp.Expr, sp.Expr]:
    """Eqs. (33)-(36): F -> F^ with general gains and with the bandwidth gains."""
    b = observer_spec(name).gains
    if name == "teso":
        return b[2] / (s**3 + b[0] * s**2 + b[1] * s + b[2]), wo**3 / (s + wo) ** 3
    if name == "reso":
        return b[1] / (s**2 + b[0] * s + b[1]), wo**2 / (s + wo) ** 2
    return b[1] / (s + b[1]), wo / (s + wo)


# --- the observers as specified -------------------------------------------------------------------


@pytest.mark.parametrize("name", OBSERVERS)
def test_bandwidth_gains_are_the_papers(name: str) -> None:
    spec = observer_spec(name)
    assert spec.bandwidth_gains == printed_gains(name), (
        f"{name}: bandwidth gains {spec.bandwidth_gains}, paper prints {printed_gains(name)}"
    )


def test_seso_error_dynamics_are_eq12() -> None:
    d = derive("seso")
    b21, b22 = d.spec.gains
    assert same_matrix(d.error_A, sp.Matrix([[-b21, 1], [0, -b22]])), f"SESO A~ = {d.error_A}"
    assert same_matrix(d.error_E, sp.Matrix([0, -1 / M])), f"SESO E~ = {d.error_E}"


def test_reso_error_relation_eq6() -> None:
    # Eq. (6): for RESO, x~2 = x~1' + b11 x~1, i.e. the first error row is x~1' = -b11 x~1 + x~2.
    d = derive("reso")
    xt1, xt2 = d.spec.errors
    b11 = d.spec.gains[0]
    row = (d.error_A * sp.Matrix(d.spec.errors))[0]
    assert same(row, xt2 - b11 * xt1), f"RESO x~1' = {row}, Eq. (6) gives x~2 - b11 x~1"


# --- transfer functions F -> F^ (Eqs. 33-36) -----------------------------------------------------


@pytest.mark.parametrize("name", OBSERVERS)
def test_disturbance_tf_equals_printed(name: str) -> None:
    d = derive(name)
    general, bandwidth = printed_tf(name)
    assert same(d.disturbance_tf, general), (
        f"{name}: derived {d.disturbance_tf}, Eqs. 33-36 print {general}"
    )
    assert same(d.disturbance_tf_wo, bandwidth), (
        f"{name}: derived {d.disturbance_tf_wo}, Eqs. 33-36 print {bandwidth}"
    )
    assert same(general.subs(d.spec.gain_subs), bandwidth), (
        f"{name}: the printed general form with the printed gains is not the printed wo form"
    )


@pytest.mark.parametrize("name", OBSERVERS)
def test_disturbance_tf_independent_of_M(name: str) -> None:
    d = derive(name)
    assert M not in d.disturbance_tf.free_symbols, f"{name}: F -> F^ depends on M"


# --- characteristic polynomials and poles (Eqs. 4, 5, 14, 15) ------------------------------------


@pytest.mark.parametrize("name", OBSERVERS)
def test_char_poly_wo(name: str) -> None:
    d = derive(name)
    k = ORDER[name]
    assert same(d.char_poly_wo, (lam + wo) ** k), (
        f"{name}: char poly {d.char_poly_wo}, expected (lambda + wo)^{k}"
    )
    assert d.poles_wo == {-wo: k}, f"{name}: poles {d.poles_wo}, expected {{-wo: {k}}}"


@pytest.mark.parametrize("name", OBSERVERS)
def test_char_poly_general(name: str) -> None:
    b = observer_spec(name).gains
    if name == "teso":
        expected = lam**3 + b[0] * lam**2 + b[1] * lam + b[2]
    elif name == "reso":
        expected = lam**2 + b[0] * lam + b[1]
    else:  # Eq. (14): lambda^2 + g lambda + h, g = b21 + b22, h = b21 b22.
        expected = lam**2 + (b[0] + b[1]) * lam + b[0] * b[1]
    got = derive(name).char_poly
    assert same(got, expected), f"{name}: char poly {got}, expected {expected}"


# --- realization: F -> F^ again, through the plant ----------------------------------------------


@pytest.mark.parametrize("name", OBSERVERS)
def test_closed_loop_path_agrees(name: str) -> None:
    d = derive(name)
    assert same(d.closed_loop_tf_wo, d.disturbance_tf_wo), (
        f"{name}: realization + plant gives {d.closed_loop_tf_wo}, "
        f"error dynamics give {d.disturbance_tf_wo}"
    )
    assert d.tau_residual_wo == 0, f"{name}: tau leaks into F^: {d.tau_residual_wo}"
    assert d.plant_order == PLANT_ORDER[name], f"{name}: plant order {d.plant_order}"


@pytest.mark.parametrize("name", OBSERVERS)
@pytest.mark.parametrize("which", ["realization", "realization_wo"])
def test_realization_uses_only_measurements(name: str, which: str) -> None:
    d = derive(name)
    real = getattr(d, which)
    n = d.spec.order
    assert real.A.shape == (n, n) and real.B.shape == (n, 2), f"{name}: A {real.A.shape}"
    assert real.C.shape == (1, n) and real.D.shape == (1, 2), f"{name}: C {real.C.shape}"
    allowed = set(d.spec.gains) | {M, wo}
    unmeasured = {F, Fdot, y, tau, *d.spec.states, *d.spec.errors, *d.spec.estimates}
    for label, mat in zip("ABCD", (real.A, real.B, real.C, real.D), strict=True):
        extra = mat.free_symbols - allowed
        assert not extra, f"{name} {which}: {label} holds {extra} (needs unmeasured signals)"
        assert not (mat.free_symbols & unmeasured), f"{name}: {label} depends on a signal"
    for e in real.estimate_of_state:
        extra = e.free_symbols - allowed - set(real.states) - {y}
        assert not extra, f"{name}: estimates need {extra} besides the states and y"


@pytest.mark.parametrize("name", OBSERVERS)
def test_seso_alone_has_direct_feedthrough(name: str) -> None:
    D = derive(name).realization_wo.D
    if name == "seso":
        # F^ = -M x^2 with x^2 = z2 + b22 (y - x^1): y reaches F^ directly, a flat noise gain.
        assert same(D[0, 0], -M * wo), f"SESO D from y is {D[0, 0]}, expected -M wo"
        assert D[0, 1] == 0, f"SESO D from tau is {D[0, 1]}"
    else:
        assert D == sp.zeros(1, 2), f"{name}: unexpected feedthrough {D}"


def test_seso_realization_A_equals_reso_A_with_bandwidth_gains() -> None:
    # With b21 = b22 = wo, the realizable SESO has RESO's dynamics matrix (b11 = 2 wo, b12 = wo^2)
    # and differs only in the output map: same poles, different zeros.
    a_seso, a_reso = derive("seso").realization_wo.A, derive("reso").realization_wo.A
    assert same_matrix(a_seso, a_reso), f"SESO A {a_seso} != RESO A {a_reso}"
    # In general: RESO's A with b11 = g = b21 + b22 and b12 = h = b21 b22, the g and h of Eq. (14).
    b11, b12 = observer_spec("reso").gains
    b21, b22 = observer_spec("seso").gains
    reso_gh = derive("reso").realization.A.subs({b11: b21 + b22, b12: b21 * b22})
    assert same_matrix(derive("seso").realization.A, reso_gh), (
        f"SESO A {derive('seso').realization.A} != RESO A with (g, h) of Eq. (14) {reso_gh}"
    )


@pytest.mark.parametrize("name", OBSERVERS)
def test_noise_and_input_paths(name: str) -> None:
    # F^ = Q(s) (tau - M s^k y) with Q = disturbance TF: the realization's two columns.
    d = derive(name)
    k = d.plant_order
    G = d.disturbance_tf_wo
    assert same(d.measurement_tf_wo, -M * s**k * G), (
        f"{name}: y -> F^ = {d.measurement_tf_wo}, expected -M s^{k} G = {-M * s**k * G}"
    )
    assert same(d.input_tf_wo, G), f"{name}: tau -> F^ = {d.input_tf_wo}, expected {G}"
    assert same(d.measurement_tf, -M * s**k * d.disturbance_tf), f"{name}: general-gain y -> F^"
    assert same(d.input_tf, d.disturbance_tf), f"{name}: general-gain tau -> F^"
    # Position noise reaches F^ through s^2 whichever signal the observer is driven by.
    assert same(d.position_noise_tf_wo, -M * s**2 * G), (
        f"{name}: position noise -> F^ = {d.position_noise_tf_wo}"
    )


# --- time domain: realization + true plant reproduce the error dynamics --------------------------


def _true_dynamics(name: str) -> list[sp.Expr]:
    """The true states' dynamics as printed: (3) for TESO, (5) for RESO and SESO."""
    x = observer_spec(name).states
    if name == "teso":
        return [x[1], x[2] + tau / M, -Fdot / M]
    return [x[1] + tau / M, -Fdot / M]


def _error_rates_through_realization(name: str) -> tuple[sp.Matrix, tuple[sp.Symbol, ...]]:
    """d/dt x~ for plant + realization, in terms of the true states and the estimation errors."""
    d = derive(name)
    spec, real = d.spec, d.realization
    x = spec.states
    x_dot = _true_dynamics(name)
    y_meas, y_dot = x[spec.measured_index], x_dot[spec.measured_index]
    w = sp.Matrix(real.states)
    w_dot = real.A * w + real.B * sp.Matrix([y, tau])
    xh = sp.Matrix(real.estimate_of_state)
    xh_dot = xh.jacobian(w) * w_dot + xh.diff(y) * y_dot
    xt_dot = sp.Matrix(x_dot) - xh_dot
    # Put the realization in the state given by arbitrary estimates x^ = x - x~.
    to_est = dict(zip(real.states, real.state_of_estimate, strict=True))
    to_err = {
        xh_i: x_i - xt_i for xh_i, x_i, xt_i in zip(spec.estimates, x, spec.errors, strict=True)
    }
    out = xt_dot.subs(y, y_meas).subs(to_est).subs(y, y_meas).subs(to_err)
    return out.applyfunc(sp.expand), spec.errors


@pytest.mark.parametrize("name", OBSERVERS)
def test_realization_state_maps_are_inverse(name: str) -> None:
    real = derive(name).realization
    spec = derive(name).spec
    to_est = dict(zip(real.states, real.state_of_estimate, strict=True))
    back = [sp.expand(e.subs(to_est, simultaneous=True)) for e in real.estimate_of_state]
    assert back == list(spec.estimates), f"{name}: estimate_of_state(state_of_estimate) = {back}"


@pytest.mark.parametrize("name", OBSERVERS)
def test_realization_error_dynamics_in_time_domain(name: str) -> None:
    d = derive(name)
    got, xt = _error_rates_through_realization(name)
    expected = d.error_A * sp.Matrix(xt) + d.error_E * Fdot
    assert same_matrix(got, expected), (
        f"{name}: x~' through realization = {got}, expected {expected}"
    )
    assert not (got.free_symbols & {*d.spec.states, tau, y}), (
        f"{name}: error rates still depend on the true state or tau: {got.free_symbols}"
    )


def test_seso_realization_reproduces_eq12_for_any_initial_error() -> None:
    # The identity holds for every value of x~ (symbols), hence from any initial estimation error.
    got, (xt1, xt2) = _error_rates_through_realization("seso")
    b21, b22 = observer_spec("seso").gains
    eq12 = sp.Matrix([xt2 - b21 * xt1, -b22 * xt2 - Fdot / M])
    assert same_matrix(got, eq12), f"SESO realization gives x~' = {got}, Eq. (12) is {eq12}"


# --- printing ------------------------------------------------------------------------------------


def _printables() -> list[tuple[str, sp.Basic]]:
    items: list[tuple[str, sp.Basic]] = []
    fields = (
        "error_A", "error_E", "char_poly", "char_poly_wo", "disturbance_tf", "disturbance_tf_wo",
        "measurement_tf", "measurement_tf_wo", "input_tf", "input_tf_wo", "closed_loop_tf_wo",
        "tau_residual_wo", "position_noise_tf_wo",
    )  # fmt: skip
    for name in OBSERVERS:
        d = derive(name)
        items += [(f"{name}.{f}", getattr(d, f)) for f in fields]
        for r in ("realization", "realization_wo"):
            items += [(f"{name}.{r}.{m}", getattr(getattr(d, r), m)) for m in "ABCD"]
        items += [(f"{name}.equation{i}", e) for i, e in enumerate(d.spec.equations)]
    rd = derive_robot_dynamics()
    items += [("robot.M", rd.M), ("robot.C", rd.C), ("robot.B", rd.B)]
    return items


def test_to_typst_and_to_latex() -> None:
    for label, expr in _printables():
        ty, tex = to_typst(expr), to_latex(expr)
        assert isinstance(ty, str) and ty.strip(), f"{label}: empty typst"
        assert isinstance(tex, str) and tex.strip(), f"{label}: empty LaTeX"
        if isinstance(expr, sp.MatrixBase):
            assert ty.startswith("mat("), f"{label}: typst matrix is {ty!r}"
            assert ty.count(";") == expr.rows - 1, f"{label}: typst rows wrong in {ty!r}"
        # typst must accept it as math: compile a one-line document.
        try:
            typst.compile(f"$ {ty} $".encode(), format="svg")
        except Exception as exc:  # typst raises its own error types
            pytest.fail(f"{label}: typst rejects {ty!r}: {exc}")


# --- caching and validation ----------------------------------------------------------------------


@pytest.mark.parametrize("name", OBSERVERS)
def test_derive_is_cached(name: str) -> None:
    assert derive(name) is derive(name), f"derive({name!r}) recomputes"
    assert derive(name).name == name, f"derive({name!r}).name = {derive(name).name!r}"


@pytest.mark.parametrize(("name", "kw"), [("geso", {"extended_order": 4}), ("cascade", {})])
def test_char_poly_is_the_default_determinant(name: str, kw: dict) -> None:
    """The characteristic polynomial (by Berkowitz, for speed) is exactly the expansion of the
    default (Bareiss) determinant, for the largest observers with general gains."""
    d = derive(name, **kw)
    n = d.spec.order
    bareiss = sp.expand((SYMBOLS["lambda"] * sp.eye(n) - d.error_A).det(method="bareiss"))
    assert sp.srepr(d.char_poly) == sp.srepr(bareiss), f"{name}: {d.char_poly} != {bareiss}"


def test_robot_dynamics_cached() -> None:
    assert derive_robot_dynamics() is derive_robot_dynamics(), "derive_robot_dynamics recomputes"


@pytest.mark.parametrize("spelled", ["TESO", "Teso", "tEsO"])
def test_derive_name_any_case(spelled: str) -> None:
    """Any spelling of a name is the canonical derivation (the cached one, named in lower case)."""
    d = derive(spelled)
    assert d is derive("teso"), f"derive({spelled!r}) is not derive('teso')"
    assert d.name == "teso", f"derive({spelled!r}).name = {d.name!r}"
    assert derive("GESO", extended_order=2) is derive("geso", extended_order=2)


@pytest.mark.parametrize("bad", ["xeso", "TESOX", "", None, 3])
def test_unknown_observer(bad: object) -> None:
    with pytest.raises(ParameterError, match=r"`observer` must be one of 'teso', 'reso', 'seso'"):
        derive(bad)  # type: ignore[arg-type]


def test_non_lti_rival_refused_in_any_case() -> None:
    with pytest.raises(ParameterError, match="not linear time-invariant"):
        derive("TVGESO")
