"""SymPy derivations: from the observer equations as the paper writes them to error dynamics,
characteristic polynomials, disturbance and noise transfer functions, and realizable forms.

Nothing here is typed in as a result. Each observer is given only by the equations of Sec. 3.1 (its
true states, their dynamics, and the observer's right-hand sides written with estimation errors, as
printed); :func:`derive` computes everything else, first with general gain symbols, then with the
bandwidth parameterization. All observer matrices are diagonal, so the channels decouple and one
scalar channel with inertia ``M`` (the channel's diagonal entry of the inertia matrix) says
everything. The linear rivals are written the same way: ``geso`` (m extended states, keyed by
``extended_order``) and the two-level ``cascade`` (keyed by ``cascade_ratio``, kept exact).

``wo`` stays symbolic here; :mod:`omr_freq.lti` is the one boundary to python-control.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp
from sympy.printing.str import StrPrinter

from omr_freq.errors import ParameterError, SymbolicError, check_choice, check_positive
from omr_freq.params import LINEAR_OBSERVERS, RIVALS

__all__ = [
    "CASCADE_DEFAULT_RATIO",
    "GESO_DEFAULT_ORDER",
    "SYMBOLS",
    "Derivation",
    "ObserverSpec",
    "Realization",
    "RobotDynamics",
    "derive",
    "derive_for",
    "derive_robot_dynamics",
    "disturbance_derivative",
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


def disturbance_derivative(k: int) -> sp.Symbol:
    """The symbol of F^(k), the k-th time derivative of the total disturbance (``Fdot`` for 1)."""
    return Fdot if k == 1 else sp.Symbol(f"F_d{k}", real=True)


_PRIMES = ("", "'", "''", ", '")


def _extended_label(k: int) -> str:
    """What the k-th extended state stands for: -F/M, -F'/M, ..."""
    return f"-F{_PRIMES[k]}/M"


@dataclass(frozen=True)
class ObserverSpec:
    """One observer as the paper writes it, for one channel.

    Attributes
    ----------
    name, title, source
        Short name (``"teso"``), display title and where the equations stand in the paper.
    states
        True states x (for example q, q', -F/M) that the estimates x^ track, one per estimate;
        a true state may be tracked by several estimates (the two levels of the cascade ESO).
    dynamics
        Their time derivatives in terms of ``states``, ``tau``, ``M`` and ``driving``.
    disturbance_index
        Index of the estimate of -F/M whose -M multiple is the observer's F^.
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
    quantities
        What each state is, for text and for the estimate maps: ``"q"``, ``"q'"``, ``"-F/M"``,
        ``"-F'/M"``, ...
    extended_indices
        Indices of the extended states (-F/M and its derivatives): the plant is what remains
        when they are removed.
    driving_order
        k of the unknown input F^(k) the last extended state is driven by (1 for the paper's
        observers: the extended state's derivative is -F'/M; m for a GESO with m extended states).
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
    quantities: tuple[str, ...] = ()
    extended_indices: tuple[int, ...] = ()
    driving_order: int = 1

    def __post_init__(self) -> None:
        if not self.extended_indices:
            object.__setattr__(self, "extended_indices", (self.disturbance_index,))
        n = len(self.states)
        if len(self.quantities) != n or not all(
            len(v) == n for v in (self.dynamics, self.estimates, self.errors, self.equations)
        ):
            raise SymbolicError(
                f"{self.title}: states, dynamics, estimates, errors, equations and quantities "
                "must have one entry per state"
            )

    @property
    def order(self) -> int:
        """Number of observer states."""
        return len(self.states)

    @property
    def driving(self) -> sp.Symbol:
        """The symbol of F^(k), k = ``driving_order``: the unknown input of the error dynamics."""
        return disturbance_derivative(self.driving_order)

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
    extended: int = 1,
) -> ObserverSpec:
    """A single ESO: the measured state first, the ``extended`` extended states last."""
    x = tuple(sp.Symbol(f"x_{k}", real=True) for k in labels)
    xh = tuple(sp.Symbol(f"xhat_{k}", real=True) for k in labels)
    xt = tuple(sp.Symbol(f"xtilde_{k}", real=True) for k in labels)
    b = tuple(sp.Symbol(f"beta_{k}", positive=True) for k in gain_labels)
    n = len(labels)
    plain = ("q", "q'")[2 - (n - extended) :]
    return ObserverSpec(
        name=name,
        title=title,
        source=source,
        states=x,
        dynamics=tuple(dynamics_of(x)),  # type: ignore[operator]
        disturbance_index=n - extended,
        measured_index=0,
        measured_label=measured_label,
        estimates=xh,
        errors=xt,
        equations=tuple(equations_of(xh, xt, b)),  # type: ignore[operator]
        gains=b,
        bandwidth_gains=tuple(bandwidth_gains_of()),  # type: ignore[operator]
        quantities=(*plain, *(_extended_label(k) for k in range(extended))),
        extended_indices=tuple(range(n - extended, n)),
        driving_order=extended,
    )


#: The extended order of ``geso`` when none is given; equal to
#: :class:`~omr_freq.observers.tuning.ObserverTuning`'s default (checked in the tests).
GESO_DEFAULT_ORDER = 2
#: The cascade's level-2 over level-1 bandwidth when none is given (ObserverTuning's default).
CASCADE_DEFAULT_RATIO = 2


def _binomial_gains(n: int, w: sp.Expr) -> tuple[sp.Expr, ...]:
    """Gains that put all n poles of a chain-of-integrators ESO at -w: (lambda + w)^n."""
    return tuple(sp.binomial(n, k) * w**k for k in range(1, n + 1))


def _geso_spec(m: int) -> ObserverSpec:
    """The generalized ESO with m extended states -F/M, -F'/M, ..., -F^(m-1)/M, driven by q.

    The chain q' = q', q'' = -F/M + tau/M, (-F^(k)/M)' = -F^(k+1)/M, the last driven by the
    unknown F^(m); every estimate corrected by the position error, gains binomial so that all
    m + 2 poles are at -wo. With m = 1 the equations, symbols and gains are TESO's (3)-(4).
    """
    n = m + 2

    def dynamics(x: tuple) -> tuple:
        return (x[1], x[2] + tau / M, *x[3:], -disturbance_derivative(m) / M)

    def equations(xh: tuple, xt: tuple, b: tuple) -> tuple:
        rows = [xh[1] + b[0] * xt[0], xh[2] + tau / M + b[1] * xt[0]]
        rows += [xh[k + 1] + b[k] * xt[0] for k in range(2, n - 1)]
        return (*rows, b[n - 1] * xt[0])

    labels = tuple(f"0{k}" for k in range(1, n + 1))
    return _spec(
        "geso",
        "TESO" if m == 1 else f"GESO (m = {m})",
        "Eqs. (3)-(4) with m extended states (Godbole, Kolhe, Talole, IEEE Trans. Control Syst. "
        "Technol. 21(6), 2013)",
        labels,
        dynamics,
        equations,
        labels,
        lambda: _binomial_gains(n, wo),
        "q",
        extended=m,
    )


def _cascade_spec(ratio: sp.Rational) -> ObserverSpec:
    """The two-level cascade ESO (Lakomy and Madonski, ISA Trans. 109, 2021, arXiv 2004.01483).

    Level 1 is TESO (Eqs. 3-4) at wo, driven by the measurement y = q: estimates q1^, q1'^,
    -F1^/M. Level 2 has TESO's structure at r wo (r = ``ratio``) but is driven by level 1's
    position estimate q1^ instead of y, and level 1's disturbance estimate enters its velocity
    equation as a known input beside tau/M, so its extended state z2 estimates what level 1
    leaves; the total estimate is F^ = F1^ + F2^ = -M (x^_13 + z2). The states are written as
    estimates of true states: level 2's are (q2^, q2'^, x^_c3 = x^_13 + z2), the last the total
    estimate of -F/M (its equation is the sum of the two levels' extended-state equations), so
    both levels' errors are x - x^ and the error dynamics follow as for one ESO. The output level
    (level 2) is listed first, so estimates 1-3 are (q^, q'^, -F^/M) as for TESO; level 1
    follows and is the measured one.

    Source and check: the two-level case (p = 2) of the paper, for a second-order plant. The
    stored copy of the paper (ar5iv.org/html/2004.01483) gave its abstract only; the structure
    above was checked against the authors' own simulation code (github.com/k-lak/
    cascade_extended_state_observer: ``observers/cesoObserverP2.m``, level 2 corrected by
    z1_1 - z2_1 with z1_3 added to its velocity row; ``observers/extendedStateSelectorP2.m``,
    the output (z2_1, z2_2, z1_3 + z2_3); ``init_procedures/observerParamInit.m``, binomial
    gains at w02 = alpha w01 with alpha = 2, our default ratio). The paper's levels 3 to 5 and
    its other plant orders are not implemented.
    """
    x = (sp.Symbol("x_01", real=True), sp.Symbol("x_02", real=True), sp.Symbol("x_03", real=True))
    labels = ("c1", "c2", "c3", "01", "02", "03")
    xh = tuple(sp.Symbol(f"xhat_{k}", real=True) for k in labels)
    xt = tuple(sp.Symbol(f"xtilde_{k}", real=True) for k in labels)
    b = tuple(sp.Symbol(f"beta_{k}", positive=True) for k in labels)
    dyn = (x[1], x[2] + tau / M, -Fdot / M)
    e1 = xt[3]  # level 1: the measured error y - q1^
    e2 = xh[3] - xh[0]  # level 2: driven by q1^ - q2^
    level1 = (xh[4] + b[3] * e1, xh[5] + tau / M + b[4] * e1, b[5] * e1)
    # z2 = x^_c3 - x^_13: level 2's velocity row is x^_c2' = z2 + x^_13 + tau/M + beta_c2 e2.
    level2 = (xh[1] + b[0] * e2, xh[2] + tau / M + b[1] * e2, level1[2] + b[2] * e2)
    return ObserverSpec(
        name="cascade",
        title="cascade ESO",
        source="Lakomy and Madonski, ISA Trans. 109 (2021), arXiv 2004.01483: two TESO levels",
        states=(*x, *x),
        dynamics=(*dyn, *dyn),
        disturbance_index=2,
        measured_index=3,
        measured_label="q",
        estimates=xh,
        errors=xt,
        equations=(*level2, *level1),
        gains=b,
        bandwidth_gains=(*_binomial_gains(3, ratio * wo), *_binomial_gains(3, wo)),
        quantities=("q", "q'", "-F/M", "q", "q'", "-F/M"),
        extended_indices=(2, 5),
    )


def _check_linear(name: object) -> str:
    key = name.casefold() if isinstance(name, str) else name
    if key in RIVALS and key not in LINEAR_OBSERVERS:
        raise ParameterError(
            f"`observer` {name!r} is not linear time-invariant (tvgeso: time-varying gains; "
            "faleso: nonlinear fal corrections), so it has no derivation of its own; its "
            "structure and its LTI analysis at the final bandwidth are TESO's: use 'teso'"
        )
    return check_choice("observer", name, LINEAR_OBSERVERS, ignore_case=True)


def _tuned(
    name: str, extended_order: int | None, cascade_ratio: float | None
) -> tuple[int | None, sp.Rational | None]:
    """The derivation's key beside the name: geso's m, the cascade's ratio (exact)."""
    for arg, value, owner in (
        ("extended_order", extended_order, "geso"),
        ("cascade_ratio", cascade_ratio, "cascade"),
    ):
        if value is not None and name != owner:
            raise ParameterError(f"`{arg}` applies to {owner!r} only, got it for {name!r}")
    m = None
    if name == "geso":
        m = GESO_DEFAULT_ORDER if extended_order is None else extended_order
        if isinstance(m, bool) or not isinstance(m, int) or not 1 <= m <= 4:
            raise ParameterError(
                f"`extended_order` must be an integer from 1 to 4, got {extended_order!r}; "
                "1 is TESO"
            )
    r = None
    if name == "cascade":
        value = CASCADE_DEFAULT_RATIO if cascade_ratio is None else cascade_ratio
        r = sp.Rational(repr(check_positive("cascade_ratio", value)))  # exact: 2.5 is 5/2
    return m, r


def observer_spec(
    name: str, extended_order: int | None = None, cascade_ratio: float | None = None
) -> ObserverSpec:
    """The observer equations for ``name`` in :data:`~omr_freq.params.LINEAR_OBSERVERS`.

    ``extended_order`` (geso's m, default 2) and ``cascade_ratio`` (the cascade's r, default 2)
    belong to one observer each; giving one for another observer raises.
    """
    name = _check_linear(name)
    return _observer_spec(name, *_tuned(name, extended_order, cascade_ratio))


@cache
def _observer_spec(name: str, m: int | None, r: sp.Rational | None) -> ObserverSpec:
    if name == "geso":
        return _geso_spec(m)  # type: ignore[arg-type]
    if name == "cascade":
        return _cascade_spec(r)  # type: ignore[arg-type]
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
    """Whether observer ``name`` is driven by the position q (TESO) rather than the velocity q';
    a time-varying or nonlinear rival answers for its linear base (TESO)."""
    # The rivals' table lives with their parameters; imported here, not at the top, because
    # the observers package imports this module.
    from omr_freq.observers.tuning import linear_base

    return observer_spec(linear_base(name)).measured_label == "q"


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
    """x~' = x' - x^' with x^ = x - x~: x~' = A x~ + E F^(k), k = ``spec.driving_order``."""
    to_errors = {
        xh: x - xt for xh, x, xt in zip(spec.estimates, spec.states, spec.errors, strict=True)
    }
    rows = []
    for x_dot, xh_dot in zip(spec.dynamics, spec.equations, strict=True):
        rows.append(sp.expand(x_dot - xh_dot.subs(to_errors)))
    allowed = set(spec.errors) | set(spec.gains) | {spec.driving, M}
    for i, row in enumerate(rows):
        extra = row.free_symbols - allowed
        if extra:
            raise SymbolicError(
                f"{spec.title}: error equation {i + 1} still depends on {sorted(map(str, extra))}; "
                "the observer does not have error dynamics independent of the true state"
            )
    vec = sp.Matrix(rows)
    return vec.jacobian(spec.errors), vec.jacobian([spec.driving])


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


def _siso_tf(A: sp.Matrix, b: sp.Matrix, c: sp.Matrix, d: sp.Expr = 0) -> sp.Expr:
    """c (sI - A)^-1 b + d, factored, by the determinant lemma
    c (sI - A)^-1 b = det(sI - A + b c) / det(sI - A) - 1: two polynomial determinants instead
    of a rational solve, which with the general gains of a 5- or 6-state observer is much faster.
    """
    P = s * sp.eye(A.shape[0]) - A
    den = sp.expand(P.det(method="berkowitz"))
    num = sp.expand((P + b * c).det(method="berkowitz")) - den
    return sp.factor(sp.cancel(num / den + d))


def _tf_columns(real: Realization) -> tuple[sp.Expr, sp.Expr]:
    return tuple(  # type: ignore[return-value]
        _siso_tf(real.A, real.B[:, j], real.C, real.D[0, j]) for j in range(2)
    )


def _plant_tf(spec: ObserverSpec) -> tuple[sp.Expr, sp.Expr, int]:
    """Measured state as Y = P_tau T + P_F F from the true dynamics (zero initial state).

    Every extended state is removed, the first one (-F/M) replaced by F; a true state tracked by
    several estimates (the cascade) counts once.
    """
    subs = {spec.states[spec.disturbance_index]: -F / M}
    keep: list[int] = []
    for i, x in enumerate(spec.states):
        if i not in spec.extended_indices and x not in [spec.states[k] for k in keep]:
            keep.append(i)
    rows = sp.Matrix([spec.dynamics[i].subs(subs) for i in keep])
    xs = [spec.states[i] for i in keep]
    A = rows.jacobian(xs)
    B = rows.jacobian([tau, F])
    X = (s * sp.eye(len(keep)) - A).LUsolve(B)
    row = xs.index(spec.states[spec.measured_index])
    return sp.cancel(X[row, 0]), sp.cancel(X[row, 1]), len(keep)


def derive_for(name: str, tuning: object | None = None) -> Derivation:
    """:func:`derive` of ``name`` keyed by an :class:`~omr_freq.observers.tuning.ObserverTuning`
    (its ``extended_order`` for geso, ``cascade_ratio`` for the cascade; ignored otherwise)."""
    name = _check_linear(name)
    if tuning is None or name not in ("geso", "cascade"):
        return derive(name)
    if name == "geso":
        return derive(name, extended_order=tuning.extended_order)  # type: ignore[attr-defined]
    return derive(name, cascade_ratio=tuning.cascade_ratio)  # type: ignore[attr-defined]


def derive(
    name: str, extended_order: int | None = None, cascade_ratio: float | None = None
) -> Derivation:
    """Derive error dynamics, characteristic polynomial and transfer functions of one observer.

    Parameters
    ----------
    name
        One of :data:`~omr_freq.params.LINEAR_OBSERVERS`: ``"teso"``, ``"reso"``, ``"seso"``,
        ``"geso"`` or ``"cascade"``.
    extended_order
        geso only: its number m of extended states, 1 to 4 (default 2; 1 is TESO).
    cascade_ratio
        cascade only: level 2's bandwidth over level 1's (default 2), kept exact (2.5 is 5/2).

    Returns
    -------
    Derivation
        Cached: the derivation runs once per process and key (name, m, ratio).

    Raises
    ------
    ParameterError
        For an unknown or non-LTI observer (tvgeso, faleso: derive their base 'teso'), or an
        option given for an observer it does not belong to.
    """
    name = _check_linear(name)
    return _derive(name, *_tuned(name, extended_order, cascade_ratio))


@cache
def _derive(name: str, m: int | None, r: sp.Rational | None) -> Derivation:
    spec = _observer_spec(name, m, r)
    A_err, E_err = _error_dynamics(spec)
    n = spec.order
    gsubs = spec.gain_subs

    # Berkowitz, as in _siso_tf: division-free, so its expansion is the same polynomial as the
    # default Bareiss's, about 10 times sooner with general gains (geso m = 4: 0.48 s -> 0.03 s,
    # which was half of the derivation).
    char_poly = sp.expand((lam * sp.eye(n) - A_err).det(method="berkowitz"))
    char_poly_wo = sp.factor(char_poly.subs(gsubs))
    poles = sp.roots(sp.Poly(char_poly_wo, lam))

    # F^ = -M x^_d = -M (x_d - x~_d) = F + M x~_d and X~(s) = (sI - A)^-1 E s^k F(s).
    e_d = sp.Matrix([[M if i == spec.disturbance_index else 0 for i in range(n)]])
    dist_tf = _siso_tf(A_err, E_err * s**spec.driving_order, e_d, 1)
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
