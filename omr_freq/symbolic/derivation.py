"""SymPy derivations: from the observer equations as the paper writes them to error dynamics,
characteristic polynomials, disturbance and noise transfer functions, and realizable forms.

Nothing here is typed in as a result. Each observer is given only by the equations of Sec. 3.1 (its
true states, their dynamics, and the observer's right-hand sides written with estimation errors, as
printed); :func:`derive` computes everything else, first with general gain symbols, then with the
bandwidth parameterization. All observer matrices are diagonal, so the channels decouple and one
scalar channel with inertia ``M`` (the channel's diagonal entry of the inertia matrix) says
everything.

``wo`` stays symbolic here; :mod:`omr_freq.lti` is the one boundary to python-control.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp
from sympy.printing.str import StrPrinter

from omr_freq.errors import SymbolicError, check_choice
from omr_freq.params import OBSERVERS

__all__ = [
    "SYMBOLS",
    "Derivation",
    "ObserverSpec",
    "Realization",
    "RobotDynamics",
    "derive",
    "derive_robot_dynamics",
    "measures_position",
    "monic_form",
    "observer_spec",
    "to_latex",
    "to_typst",
]

s = sp.Symbol("s")
lam = sp.Symbol("lambda")
wo = sp.Symbol("omega_o", positive=True)
M = sp.Symbol("M", positive=True)
tau = sp.Symbol("tau", real=True)
F = sp.Symbol("F", real=True)
Fdot = sp.Symbol("Fdot", real=True)
y = sp.Symbol("y", real=True)

#: The shared symbols: Laplace variable, eigenvalue, observer bandwidth, channel inertia, input,
#: total disturbance and its derivative, and the measured signal.
SYMBOLS = {"s": s, "lambda": lam, "wo": wo, "M": M, "tau": tau, "F": F, "Fdot": Fdot, "y": y}


@dataclass(frozen=True)
class ObserverSpec:
    """One observer as the paper writes it, for one channel.

    Attributes
    ----------
    name, title, source
        Short name (``"teso"``), display title and where the equations stand in the paper.
    states
        True states x (for example q, q', -F/M).
    dynamics
        Their time derivatives in terms of ``states``, ``tau``, ``M`` and ``Fdot``.
    disturbance_index
        Index of the state that equals -F/M (the extended state).
    measured_index
        Index of the state the observer is driven by (q for TESO, q' for RESO and SESO).
    measured_label
        Name of the measured signal, for text.
    estimates, errors
        Symbols of the estimates x^ and of the errors x~ = x - x^.
    equations
        The observer's right-hand sides x^' as printed, in terms of ``estimates``, ``errors``,
        ``tau``, ``M`` and the gains.
    gains
        The gain symbols.
    bandwidth_gains
        The gains as functions of ``wo`` (the common setting of the paper).
    """

    name: str
    title: str
    source: str
    states: tuple[sp.Symbol, ...]
    dynamics: tuple[sp.Expr, ...]
    disturbance_index: int
    measured_index: int
    measured_label: str
    estimates: tuple[sp.Symbol, ...]
    errors: tuple[sp.Symbol, ...]
    equations: tuple[sp.Expr, ...]
    gains: tuple[sp.Symbol, ...]
    bandwidth_gains: tuple[sp.Expr, ...]

    @property
    def order(self) -> int:
        """Number of observer states."""
        return len(self.states)

    @property
    def gain_subs(self) -> dict[sp.Symbol, sp.Expr]:
        """Substitution of the bandwidth parameterization into the general gains."""
        return dict(zip(self.gains, self.bandwidth_gains, strict=True))


def _spec(
    name: str,
    title: str,
    source: str,
    labels: tuple[str, ...],
    dynamics_of: object,
    equations_of: object,
    gain_labels: tuple[str, ...],
    bandwidth_gains_of: object,
    measured_label: str,
) -> ObserverSpec:
    x = tuple(sp.Symbol(f"x_{k}", real=True) for k in labels)
    xh = tuple(sp.Symbol(f"xhat_{k}", real=True) for k in labels)
    xt = tuple(sp.Symbol(f"xtilde_{k}", real=True) for k in labels)
    b = tuple(sp.Symbol(f"beta_{k}", positive=True) for k in gain_labels)
    return ObserverSpec(
        name=name,
        title=title,
        source=source,
        states=x,
        dynamics=tuple(dynamics_of(x)),  # type: ignore[operator]
        disturbance_index=len(labels) - 1,
        measured_index=0,
        measured_label=measured_label,
        estimates=xh,
        errors=xt,
        equations=tuple(equations_of(xh, xt, b)),  # type: ignore[operator]
        gains=b,
        bandwidth_gains=tuple(bandwidth_gains_of()),  # type: ignore[operator]
    )


@cache
def observer_spec(name: str) -> ObserverSpec:
    """The observer equations of Sec. 3.1 for ``name`` in ``("teso", "reso", "seso")``."""
    check_choice("observer", name, OBSERVERS)
    if name == "teso":
        # Eqs. (3)-(4): x01 = q, x02 = q', x03 = -M^-1 F; driven by the posture error.
        return _spec(
            "teso",
            "TESO",
            "Eqs. (3)-(4)",
            ("01", "02", "03"),
            lambda x: (x[1], x[2] + tau / M, -Fdot / M),
            lambda xh, xt, b: (
                xh[1] + b[0] * xt[0],
                xh[2] + tau / M + b[1] * xt[0],
                b[2] * xt[0],
            ),
            ("01", "02", "03"),
            lambda: (3 * wo, 3 * wo**2, wo**3),
            "q",
        )
    if name == "reso":
        # Eq. (5): x1 = q', x2 = -M^-1 F; driven by the velocity error.
        return _spec(
            "reso",
            "RESO",
            "Eq. (5)",
            ("1", "2"),
            lambda x: (x[1] + tau / M, -Fdot / M),
            lambda xh, xt, b: (xh[1] + tau / M + b[0] * xt[0], b[1] * xt[0]),
            ("11", "12"),
            lambda: (2 * wo, wo**2),
            "q'",
        )
    # Eqs. (6)-(7): RESO's second equation driven by x~2 instead of x~1.
    return _spec(
        "seso",
        "SESO",
        "Eqs. (6)-(7)",
        ("1", "2"),
        lambda x: (x[1] + tau / M, -Fdot / M),
        lambda xh, xt, b: (xh[1] + tau / M + b[0] * xt[0], b[1] * xt[1]),
        ("21", "22"),
        lambda: (wo, wo),
        "q'",
    )


def _monic_factors(p: sp.Expr, var: sp.Symbol) -> tuple[sp.Expr, list[sp.Expr]]:
    """p = c * prod(f_i**m_i) with every f_i monic in ``var``: (c, [f_i**m_i])."""
    c, factors = sp.factor_list(sp.Poly(p, var))
    coef, parts = c, []
    for f, m in factors:
        lc = f.LC()
        coef *= lc**m
        parts.append(sp.Pow(sp.expand(f.as_expr() / lc), m))
    return coef, parts


def monic_form(expr: sp.Expr, var: sp.Symbol) -> sp.Expr:
    """``expr``, rational in ``var``, as gain x monic factors over monic factors
    (``5/(2*s + 5)`` becomes ``(5/2)/(s + 5/2)``); equal to ``expr``."""
    num, den = sp.fraction(sp.cancel(sp.together(expr)))
    cn, pn = _monic_factors(num, var) if num.has(var) else (num, [])
    cd, pd = _monic_factors(den, var) if den.has(var) else (den, [])
    return sp.Mul(cn / cd, *pn) / sp.Mul(*pd)


def measures_position(name: str) -> bool:
    """Whether observer ``name`` is driven by the position q (TESO) rather than the velocity q'."""
    return observer_spec(name).measured_label == "q"


@dataclass(frozen=True)
class Realization:
    """The observer driven only by measured signals.

    x_r' = A x_r + B [y, tau] and F^ = C x_r + D [y, tau].

    Attributes
    ----------
    states
        Realization state symbols.
    estimate_of_state
        For each observer estimate x^_i, its expression in the realization states and ``y``
        (for SESO, x^2 = z2 + beta22 (y - x^1)).
    state_of_estimate
        For each realization state, its expression in the estimates and ``y``: sets initial
        conditions from initial estimates.
    A, B, C, D
        State-space matrices (general gains); inputs ordered [y, tau], output F^.
    """

    states: tuple[sp.Symbol, ...]
    estimate_of_state: tuple[sp.Expr, ...]
    state_of_estimate: tuple[sp.Expr, ...]
    A: sp.Matrix
    B: sp.Matrix
    C: sp.Matrix
    D: sp.Matrix


@dataclass(frozen=True)
class Derivation:
    """Everything derived for one observer; general gains unless the name ends in ``_wo``.

    Attributes
    ----------
    spec
        The observer equations it was derived from.
    error_A, error_E
        Error dynamics x~' = error_A x~ + error_E F' (F' the derivative of the total disturbance).
    char_poly, char_poly_wo
        det(lambda I - error_A), with general gains and with the bandwidth gains (factored).
    poles_wo
        Roots of ``char_poly_wo`` in terms of ``wo`` with multiplicities.
    disturbance_tf, disturbance_tf_wo
        F -> F^ derived from the error dynamics (Eqs. 33-36).
    realization, realization_wo
        The observer driven by measurements only.
    measurement_tf, measurement_tf_wo
        Measured signal -> F^ (with tau = 0): the noise path (N/m for TESO, N s/m otherwise).
    input_tf, input_tf_wo
        tau -> F^ with the measured signal held at zero.
    plant_order
        k, the number of integrations from force to the measured signal (2 for q, 1 for q').
    closed_loop_tf_wo
        F -> F^ recomputed from the realization in feedback with the plant, with tau eliminated:
        equal to ``disturbance_tf_wo`` when the derivation is consistent.
    tau_residual_wo
        tau -> F^ through plant and realization together: zero when the observer is unbiased.
    position_noise_tf_wo
        Position noise -> F^ when the measured signal is q, or velocity is formed as s q.
    """

    spec: ObserverSpec
    error_A: sp.Matrix
    error_E: sp.Matrix
    char_poly: sp.Expr
    char_poly_wo: sp.Expr
    poles_wo: dict[sp.Expr, int]
    disturbance_tf: sp.Expr
    disturbance_tf_wo: sp.Expr
    realization: Realization
    realization_wo: Realization
    measurement_tf: sp.Expr
    measurement_tf_wo: sp.Expr
    input_tf: sp.Expr
    input_tf_wo: sp.Expr
    plant_order: int
    closed_loop_tf_wo: sp.Expr
    tau_residual_wo: sp.Expr
    position_noise_tf_wo: sp.Expr

    @property
    def name(self) -> str:
        """The observer's short name."""
        return self.spec.name


def _error_dynamics(spec: ObserverSpec) -> tuple[sp.Matrix, sp.Matrix]:
    """x~' = x' - x^' with x^ = x - x~, and the true disturbance state replaced by -F/M."""
    to_errors = {
        xh: x - xt for xh, x, xt in zip(spec.estimates, spec.states, spec.errors, strict=True)
    }
    rows = []
    for x_dot, xh_dot in zip(spec.dynamics, spec.equations, strict=True):
        rows.append(sp.expand(x_dot - xh_dot.subs(to_errors)))
    allowed = set(spec.errors) | set(spec.gains) | {Fdot, M}
    for i, row in enumerate(rows):
        extra = row.free_symbols - allowed
        if extra:
            raise SymbolicError(
                f"{spec.title}: error equation {i + 1} still depends on {sorted(map(str, extra))}; "
                "the observer does not have error dynamics independent of the true state"
            )
    vec = sp.Matrix(rows)
    return vec.jacobian(spec.errors), vec.jacobian([Fdot])


def _realize(spec: ObserverSpec, A_err: sp.Matrix) -> Realization:
    """Rewrite the observer so that it uses only y (the measured state), tau and its own states.

    The measured error is y - x^_m. An unmeasured error x~_k is eliminated through the measured row
    of the error dynamics, which brings in d/dt (y - x^_m); a term c_i d/dt(y - x^_m) in row i is
    absorbed by the change of state w_i = x^_i - c_i (y - x^_m), so no derivative of y is needed.
    """
    m = spec.measured_index
    dtilde = sp.Symbol("dtilde_m", real=True)  # d/dt of the measured error
    measured_row = dtilde - (A_err.row(m) * sp.Matrix(spec.errors))[0]

    subs: dict[sp.Symbol, sp.Expr] = {spec.errors[m]: y - spec.estimates[m]}
    for k, xt in enumerate(spec.errors):
        if k == m:
            continue
        if any(xt in eq.free_symbols for eq in spec.equations):
            sol = sp.solve(measured_row, xt)
            if len(sol) != 1:
                raise SymbolicError(
                    f"{spec.title}: cannot express the unmeasured error {xt} through the measured "
                    "row of the error dynamics"
                )
            subs[xt] = sol[0]
    # Two passes: the solution for an unmeasured error contains the measured error.
    eqs = [sp.expand(eq.subs(subs).subs(subs)) for eq in spec.equations]
    coeffs = [sp.diff(eq, dtilde) for eq in eqs]
    if any(c.free_symbols - set(spec.gains) for c in coeffs) or coeffs[m] != 0:
        raise SymbolicError(f"{spec.title}: the derivative of the measurement cannot be absorbed")

    labels = [str(xh).removeprefix("xhat_") for xh in spec.estimates]
    w = tuple(
        spec.estimates[i] if c == 0 else sp.Symbol(f"z_{labels[i]}", real=True)
        for i, c in enumerate(coeffs)
    )
    est_of_state = tuple(
        w[i] + c * (y - w[m]) for i, c in enumerate(coeffs)
    )  # x^_i = w_i + c_i (y - x^_m)
    state_of_est = tuple(
        spec.estimates[i] - c * (y - spec.estimates[m]) for i, c in enumerate(coeffs)
    )
    to_w = dict(zip(spec.estimates, est_of_state, strict=True))
    rhs = [sp.expand((eq - c * dtilde).subs(to_w)) for eq, c in zip(eqs, coeffs, strict=True)]
    allowed = set(w) | set(spec.gains) | {y, tau, M}
    for i, row in enumerate(rhs):
        extra = row.free_symbols - allowed
        if extra:
            raise SymbolicError(
                f"{spec.title}: realization row {i + 1} depends on {sorted(map(str, extra))}"
            )
    f_hat = sp.expand(-M * est_of_state[spec.disturbance_index])
    vec = sp.Matrix(rhs)
    inputs = [y, tau]
    return Realization(
        states=w,
        estimate_of_state=est_of_state,
        state_of_estimate=state_of_est,
        A=vec.jacobian(w),
        B=vec.jacobian(inputs),
        C=sp.Matrix([f_hat]).jacobian(w),
        D=sp.Matrix([f_hat]).jacobian(inputs),
    )


def _substitute(real: Realization, subs: dict[sp.Symbol, sp.Expr]) -> Realization:
    return Realization(
        states=real.states,
        estimate_of_state=tuple(e.subs(subs) for e in real.estimate_of_state),
        state_of_estimate=tuple(e.subs(subs) for e in real.state_of_estimate),
        A=real.A.subs(subs),
        B=real.B.subs(subs),
        C=real.C.subs(subs),
        D=real.D.subs(subs),
    )


def _tf_columns(real: Realization) -> tuple[sp.Expr, sp.Expr]:
    n = real.A.shape[0]
    resolvent_B = (s * sp.eye(n) - real.A).LUsolve(real.B)
    G = real.C * resolvent_B + real.D
    return sp.factor(sp.cancel(G[0, 0])), sp.factor(sp.cancel(G[0, 1]))


def _plant_tf(spec: ObserverSpec) -> tuple[sp.Expr, sp.Expr, int]:
    """Measured state as Y = P_tau T + P_F F from the true dynamics (zero initial state)."""
    d = spec.disturbance_index
    keep = [i for i in range(spec.order) if i != d]
    subs = {spec.states[d]: -F / M}
    rows = sp.Matrix([spec.dynamics[i].subs(subs) for i in keep])
    xs = [spec.states[i] for i in keep]
    A = rows.jacobian(xs)
    B = rows.jacobian([tau, F])
    X = (s * sp.eye(len(keep)) - A).LUsolve(B)
    row = keep.index(spec.measured_index)
    return sp.cancel(X[row, 0]), sp.cancel(X[row, 1]), len(keep)


@cache
def derive(name: str) -> Derivation:
    """Derive error dynamics, characteristic polynomial and transfer functions of one observer.

    Parameters
    ----------
    name
        ``"teso"``, ``"reso"`` or ``"seso"``.

    Returns
    -------
    Derivation
        Cached: the derivation runs once per process and observer.
    """
    spec = observer_spec(name)
    A_err, E_err = _error_dynamics(spec)
    n = spec.order
    gsubs = spec.gain_subs

    char_poly = sp.expand((lam * sp.eye(n) - A_err).det())
    char_poly_wo = sp.factor(char_poly.subs(gsubs))
    poles = sp.roots(sp.Poly(char_poly_wo, lam))

    # F^ = -M x^_d = -M (x_d - x~_d) = F + M x~_d and X~(s) = (sI - A)^-1 E s F(s).
    X_tilde = (s * sp.eye(n) - A_err).LUsolve(E_err) * s
    dist_tf = sp.factor(sp.cancel(1 + M * X_tilde[spec.disturbance_index]))
    dist_tf_wo = sp.factor(dist_tf.subs(gsubs))

    real = _realize(spec, A_err)
    real_wo = _substitute(real, gsubs)
    meas_tf, input_tf = _tf_columns(real)
    meas_tf_wo, input_tf_wo = (sp.factor(e.subs(gsubs)) for e in (meas_tf, input_tf))

    p_tau, p_f, k = _plant_tf(spec)
    total = sp.expand(meas_tf_wo * (p_tau * tau + p_f * F) + input_tf_wo * tau)
    closed_tf = sp.factor(sp.cancel(sp.diff(total, F)))
    tau_residual = sp.simplify(sp.diff(total, tau))

    # Velocity formed as s Q when the observer is driven by q'.
    pos_noise = meas_tf_wo if spec.measured_label == "q" else sp.factor(meas_tf_wo * s)

    return Derivation(
        spec=spec,
        error_A=A_err,
        error_E=E_err,
        char_poly=char_poly,
        char_poly_wo=char_poly_wo,
        poles_wo=poles,
        disturbance_tf=dist_tf,
        disturbance_tf_wo=dist_tf_wo,
        realization=real,
        realization_wo=real_wo,
        measurement_tf=meas_tf,
        measurement_tf_wo=meas_tf_wo,
        input_tf=input_tf,
        input_tf_wo=input_tf_wo,
        plant_order=k,
        closed_loop_tf_wo=closed_tf,
        tau_residual_wo=tau_residual,
        position_noise_tf_wo=pos_noise,
    )


@dataclass(frozen=True)
class RobotDynamics:
    """M, C(theta') and B(theta) of Eq. (1) derived from the wheels' forces (SymPy matrices)."""

    M: sp.Matrix
    C: sp.Matrix
    B: sp.Matrix
    symbols: dict[str, sp.Symbol]


@cache
def derive_robot_dynamics() -> RobotDynamics:
    """Derive Eq. (1) from wheel forces f_i = p2 u_i - p1 v_i - p0 v_i'.

    Wheel i drives along the unit vector at angle theta + (120, -120, 0) deg, at radius L0, so its
    speed is v = J(theta) q' with J's rows [cos phi_i, sin phi_i, L0]; the body obeys
    diag(m, m, Iv) q'' = J^T f. Collecting terms gives M = diag(m, m, Iv) + p0 J^T J,
    C = p1 J^T J + p0 J^T (dJ/dtheta) theta' and B = p2 J^T.
    """
    m, Iv, L0, p0, p1, p2 = sp.symbols("m I_v L_0 p_0 p_1 p_2", positive=True)
    theta, theta_dot = sp.symbols("theta thetadot", real=True)
    phis = (theta + 2 * sp.pi / 3, theta - 2 * sp.pi / 3, theta)
    J = sp.Matrix([[sp.cos(p), sp.sin(p), L0] for p in phis])
    JtJ = sp.simplify(J.T * J)
    M_ = sp.diag(m, m, Iv) + p0 * JtJ
    C_ = sp.simplify(p1 * JtJ + p0 * J.T * J.diff(theta) * theta_dot)
    B_ = sp.simplify(p2 * J.T)
    names = {
        "m": m, "Iv": Iv, "L0": L0, "p0": p0, "p1": p1, "p2": p2,
        "theta": theta, "theta_dot": theta_dot,
    }  # fmt: skip
    return RobotDynamics(M=sp.simplify(M_), C=C_, B=B_, symbols=names)


# --- printing -------------------------------------------------------------------------------

_TYPST_NAMES = {"Fdot": "dot(F)", "thetadot": "dot(theta)", "I_v": "I_v"}


class _TypstPrinter(StrPrinter):
    """Prints SymPy expressions as typst math (``omega_o^3/(omega_o + s)^3``)."""

    def _print_Symbol(self, expr: sp.Symbol) -> str:
        name = expr.name
        if name in _TYPST_NAMES:
            return _TYPST_NAMES[name]
        base, _, sub = name.partition("_")
        if base in ("xhat", "xtilde"):
            accent = "hat" if base == "xhat" else "tilde"
            return f"{accent}(x)_({sub})"
        return f"{base}_({sub})" if sub else base

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        base, exp = expr.as_base_exp()
        if exp == -1:
            return f"1/({self._print(base)})"
        if exp.is_negative:
            return f"1/({self._print(base**-exp)})"
        b = self._print(base)
        if not (base.is_Symbol or (base.is_Integer and base >= 0)):
            b = f"({b})"
        return f"{b}^({self._print(exp)})"

    def _print_Mul(self, expr: sp.Mul) -> str:
        text = super()._print_Mul(expr)
        return text.replace("*", " ")

    def _print_MatrixBase(self, expr: sp.MatrixBase) -> str:
        rows = [
            "; ".join([", ".join(self._print(e) for e in expr.row(i))]) for i in range(expr.rows)
        ]
        return "mat(" + "; ".join(rows) + ")"

    _print_ImmutableDenseMatrix = _print_MatrixBase
    _print_MutableDenseMatrix = _print_MatrixBase


def to_typst(expr: sp.Basic) -> str:
    """A typst math string for ``expr`` (put it between ``$ ... $``)."""
    return _TypstPrinter({"order": "none"}).doprint(expr)


def to_latex(expr: sp.Basic) -> str:
    """A LaTeX math string for ``expr`` (notebooks render it with ``IPython.display.Math``)."""
    return sp.latex(expr)
