"""The one boundary from SymPy to python-control.

Every python-control object of the toolkit is built here from a
:class:`~omr_freq.symbolic.Derivation` (for geso and the cascade, the one keyed by the
``tuning``'s extended order or ratio: :func:`~omr_freq.symbolic.derivation.derive_for`);
an expression that still holds a free symbol after substitution is refused, never guessed.

python-control is imported inside the functions that build its objects: it pulls in matplotlib
(about 1 s), which a process that only needs the numeric matrices (:func:`observer_matrices`, the
compiled loop) should not pay for.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg
import sympy as sp

from omr_freq.errors import SymbolicError, check_choice
from omr_freq.params import CHANNELS, LINEAR_OBSERVERS, Channel, ObserverName, RobotParams, check_wo
from omr_freq.symbolic.derivation import SYMBOLS, derive_for

if TYPE_CHECKING:
    import control as ct

    from omr_freq.observers.tuning import ObserverTuning
    from omr_freq.symbolic.derivation import Derivation

__all__ = [
    "disturbance_ss",
    "disturbance_tf",
    "disturbance_tf_mimo",
    "error_ss",
    "measurement_tf",
    "observer_matrices",
    "observer_ss",
    "observer_ss_mimo",
    "position_noise_tf",
    "sympy_to_tf",
]

_s = SYMBOLS["s"]


def _numeric_subs(wo: float, M_j: float | None) -> dict[sp.Symbol, float]:
    subs: dict[sp.Symbol, float] = {SYMBOLS["wo"]: check_wo(wo)}
    if M_j is not None:
        subs[SYMBOLS["M"]] = M_j
    return subs


def _check_numeric(expr: sp.Basic, what: str, allowed: set[sp.Symbol]) -> None:
    leftover = expr.free_symbols - allowed
    if leftover:
        raise SymbolicError(
            f"{what} still has free symbols {sorted(map(str, leftover))} after substitution; "
            "give a value for each (for example `wo` or the channel's inertia)"
        )


def sympy_to_tf(
    expr: sp.Expr,
    subs: dict[sp.Symbol, float],
    name: str | None = None,
    inputs: str = "u",
    outputs: str = "y",
) -> ct.TransferFunction:
    """Convert a rational function of ``s`` to a python-control ``TransferFunction``.

    Parameters
    ----------
    expr
        Rational expression in the Laplace variable ``s``.
    subs
        Values for every other symbol.
    name, inputs, outputs
        python-control signal names.

    Raises
    ------
    SymbolicError
        If a free symbol other than ``s`` remains after substitution.
    """
    numeric = sp.cancel(sp.together(expr.subs(subs)))
    _check_numeric(numeric, f"transfer function {name or expr}", {_s})
    num, den = sp.fraction(numeric)
    num_c = [float(c) for c in sp.Poly(num, _s).all_coeffs()]
    den_c = [float(c) for c in sp.Poly(den, _s).all_coeffs()]
    lead = den_c[0]
    import control as ct

    return ct.tf(
        np.array(num_c) / lead, np.array(den_c) / lead, name=name, inputs=inputs, outputs=outputs
    )


@cache
def _tf_coefficients(expr: sp.Expr) -> tuple[sp.ImmutableMatrix, int]:
    """The numerator's and the denominator's coefficients in s of ``expr`` (highest power first)
    in one row, and the numerator's count: the rational function put over one denominator and
    cancelled once, symbolically, instead of after every substitution (a sweep over wo builds
    the same derived function hundreds of times); :func:`_matrix` evaluates the row."""
    exact = expr.xreplace({f: sp.Rational(f) for f in expr.atoms(sp.Float)})
    num, den = sp.fraction(sp.cancel(sp.together(exact)))
    num_c, den_c = sp.Poly(num, _s).all_coeffs(), sp.Poly(den, _s).all_coeffs()
    return sp.ImmutableMatrix([[*num_c, *den_c]]), len(num_c)


def _derived_expr_tf(
    expr: sp.Expr, subs: dict[sp.Symbol, float], name: str, inputs: str, outputs: str
) -> ct.TransferFunction:
    """:func:`sympy_to_tf` of a derivation's own expression (one of a fixed few, so its
    coefficients are derived and lambdified once)."""
    row, n_num = _tf_coefficients(expr)
    c = _matrix(row, subs, f"transfer function {name}")[0]  # refuses a symbol left over
    num, den = np.trim_zeros(c[:n_num], "f"), np.trim_zeros(c[n_num:], "f")
    if not den.size:
        raise SymbolicError(f"transfer function {name} has a zero denominator at {subs}")
    import control as ct

    lead = den[0]
    return ct.tf(num / lead if num.size else [0.0], den / lead, name=name, inputs=inputs,
                 outputs=outputs)  # fmt: skip


@cache
def _numeric_matrix(m: sp.ImmutableMatrix, symbols: tuple[sp.Symbol, ...]) -> Callable[..., Any]:
    """``m`` as a NumPy function of ``symbols`` (one lambdify per matrix, not a substitution per
    call: the sampled loops and the rivals' sweeps evaluate the same realization thousands of
    times)."""
    # A Float entry would be printed with 15 digits; as an exact rational it keeps all of its 53
    # bits (the derivations hold none today).
    exact = m.xreplace({f: sp.Rational(f) for f in m.atoms(sp.Float)})
    return sp.lambdify(symbols, exact, modules="numpy")


def _matrix(m: sp.Matrix, subs: dict[sp.Symbol, float], what: str) -> np.ndarray:
    _check_numeric(m, what, set(subs))
    symbols = tuple(sorted(subs, key=str))
    fn = _numeric_matrix(sp.ImmutableMatrix(m), symbols)
    with np.errstate(all="ignore"):
        out = np.array(fn(*(subs[x] for x in symbols)), dtype=complex).reshape(m.shape)
    if not (np.all(np.isfinite(out)) and np.all(out.imag == 0.0)):
        raise SymbolicError(
            f"{what} is not real and finite at {', '.join(f'{k} = {v!r}' for k, v in subs.items())}"
            "; check the values (a negative or zero where the derivation needs a positive one)"
        )
    return np.ascontiguousarray(out.real)


def _M(params: RobotParams | None, channel: Channel) -> float:
    """M_j of ``channel``: the robot's (x, y, theta) or any plant's with its own channels and
    ``M_channel`` (the arm's joints q1, q2, which checks its channel names itself)."""
    if params is None or isinstance(params, RobotParams):
        check_choice("channel", channel, CHANNELS)
        return (params or RobotParams()).M_channel(channel)
    return float(params.M_channel(channel))


def _derived(
    observer: ObserverName,
    wo: float,
    tuning: ObserverTuning | None,
    params: RobotParams | None = None,
    channel: Channel | None = None,
) -> tuple[Derivation, dict[sp.Symbol, float]]:
    """The derivation keyed by ``tuning`` and the values to substitute: ``wo`` and, given a
    ``channel``, its M_j (checked in that order, after the observer's name)."""
    d = derive_for(observer, tuning)
    return d, _numeric_subs(wo, None if channel is None else _M(params, channel))


def _derived_tf(
    expr: str,
    suffix: str,
    signal: str,
    observer: ObserverName,
    wo: float,
    tuning: ObserverTuning | None,
    params: RobotParams | None = None,
    channel: Channel | None = None,
) -> ct.TransferFunction:
    """``signal`` -> F^ from the derivation's attribute ``expr``, named ``observer + suffix``; with
    a ``channel`` both signals carry it (``y_x`` -> ``F_hat_x``), without one ``expr`` must be
    free of M_j."""
    d, subs = _derived(observer, wo, tuning, params, channel)
    tag = "" if channel is None else f"_{channel}"
    return _derived_expr_tf(
        getattr(d, expr), subs, name=d.spec.name + suffix, inputs=signal + tag,
        outputs="F_hat" + tag,
    )  # fmt: skip


def disturbance_tf(
    observer: ObserverName, wo: float, tuning: ObserverTuning | None = None
) -> ct.TransferFunction:
    """F_j -> F^_j of one channel (Eqs. 33-36), from the derived expression; independent of M_j."""
    return _derived_tf("disturbance_tf_wo", "", "F", observer, wo, tuning)


def disturbance_ss(
    observer: ObserverName, wo: float, tuning: ObserverTuning | None = None
) -> ct.StateSpace:
    """F_j -> F^_j as a ``StateSpace`` built from the error dynamics, not from the TF.

    With zeta = x~ - E F the error dynamics x~' = A x~ + E F' become zeta' = A zeta + A E F and
    F^ = F + M x~_d = M zeta_d + (1 + M E_d) F; the result is the same for every M (checked in tests
    with M = 1).
    """
    d = derive_for(observer, tuning)
    A, E = d.error_A.subs(d.spec.gain_subs), d.error_E
    n, k = d.spec.order, d.spec.disturbance_index
    e_d = sp.Matrix([[1 if i == k else 0 for i in range(n)]])
    M = SYMBOLS["M"]
    subs = _numeric_subs(wo, 1.0)
    import control as ct

    return ct.ss(
        _matrix(A, subs, "error dynamics A"),
        _matrix(A * E, subs, "error dynamics A E"),
        _matrix(M * e_d, subs, "output row"),
        _matrix(sp.Matrix([[1 + M * E[k]]]), subs, "feedthrough"),
        name=f"{d.spec.name}_ss",
        inputs="F",
        outputs="F_hat",
        states=[str(x) for x in d.spec.errors],
    )


def error_ss(
    observer: ObserverName,
    wo: float,
    params: RobotParams | None = None,
    channel: Channel = "x",
    tuning: ObserverTuning | None = None,
) -> ct.StateSpace:
    """Error dynamics x~' = A x~ + E F' of one channel, output every error state."""
    d, subs = _derived(observer, wo, tuning, params, channel)
    A = _matrix(d.error_A.subs(d.spec.gain_subs), subs, "error dynamics A")
    import control as ct

    return ct.ss(
        A,
        _matrix(d.error_E, subs, "error dynamics E"),
        np.eye(A.shape[0]),
        np.zeros((A.shape[0], 1)),
        name=f"{d.spec.name}_error",
        inputs="Fdot",
        outputs=[str(x) for x in d.spec.errors],
        states=[str(x) for x in d.spec.errors],
    )


def observer_matrices(
    observer: ObserverName,
    wo: float,
    params: RobotParams | None = None,
    channel: Channel = "x",
    tuning: ObserverTuning | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Numeric (A, B, C, D) of one channel's realizable observer: inputs [y, tau], output F^."""
    d, subs = _derived(observer, wo, tuning, params, channel)
    real = d.realization_wo
    return (
        _matrix(real.A, subs, "realization A"),
        _matrix(real.B, subs, "realization B"),
        _matrix(real.C, subs, "realization C"),
        _matrix(real.D, subs, "realization D"),
    )


def observer_ss(
    observer: ObserverName,
    wo: float,
    params: RobotParams | None = None,
    channel: Channel = "x",
    tuning: ObserverTuning | None = None,
) -> ct.StateSpace:
    """The realizable observer of one channel: inputs [y, tau], output F^ (N or N m).

    ``y`` is the measured signal: q_j for TESO, q'_j for RESO and SESO.
    """
    import control as ct

    d = derive_for(observer, tuning)
    real = d.realization_wo
    return ct.ss(
        *observer_matrices(observer, wo, params, channel, tuning),
        name=f"{d.spec.name}_{channel}",
        inputs=[f"y_{channel}", f"tau_{channel}"],
        outputs=f"F_hat_{channel}",
        states=[f"{x}_{channel}" for x in real.states],
    )


def observer_ss_mimo(
    observer: ObserverName,
    wo: float,
    params: RobotParams | None = None,
    tuning: ObserverTuning | None = None,
) -> ct.StateSpace:
    """The three-channel observer.

    Inputs [y_x, y_y, y_theta, tau_x, tau_y, tau_theta], outputs [F^_x, F^_y, F^_theta].
    """
    observer = check_choice("observer", observer, LINEAR_OBSERVERS, ignore_case=True)  # type: ignore[assignment]
    parts = [observer_ss(observer, wo, params, c, tuning) for c in CHANNELS]
    A = scipy.linalg.block_diag(*(p.A for p in parts))
    B_y = scipy.linalg.block_diag(*(p.B[:, :1] for p in parts))
    B_tau = scipy.linalg.block_diag(*(p.B[:, 1:] for p in parts))
    C = scipy.linalg.block_diag(*(p.C for p in parts))
    D = np.hstack([np.diag([p.D[0, 0] for p in parts]), np.diag([p.D[0, 1] for p in parts])])
    import control as ct

    return ct.ss(
        A,
        np.hstack([B_y, B_tau]),
        C,
        D,
        name=observer,
        inputs=[f"y_{c}" for c in CHANNELS] + [f"tau_{c}" for c in CHANNELS],
        outputs=[f"F_hat_{c}" for c in CHANNELS],
        states=[name for p in parts for name in p.state_labels],
    )


def disturbance_tf_mimo(
    observer: ObserverName, wo: float, tuning: ObserverTuning | None = None
) -> ct.TransferFunction:
    """F -> F^ for the three channels as a diagonal 3 x 3 ``TransferFunction``."""
    g = disturbance_tf(observer, wo, tuning)
    num = [[g.num[0][0] if i == j else np.array([0.0]) for j in range(3)] for i in range(3)]
    den = [[g.den[0][0] if i == j else np.array([1.0]) for j in range(3)] for i in range(3)]
    import control as ct

    return ct.tf(
        num,
        den,
        name=f"{g.name}_mimo",
        inputs=[f"F_{c}" for c in CHANNELS],
        outputs=[f"F_hat_{c}" for c in CHANNELS],
    )


def measurement_tf(
    observer: ObserverName,
    wo: float,
    params: RobotParams | None = None,
    channel: Channel = "x",
    tuning: ObserverTuning | None = None,
) -> ct.TransferFunction:
    """Measured signal -> F^ (the path measurement noise takes), N per m (TESO) or N per m/s."""
    return _derived_tf("measurement_tf_wo", "_noise", "y", observer, wo, tuning, params, channel)


def position_noise_tf(
    observer: ObserverName,
    wo: float,
    params: RobotParams | None = None,
    channel: Channel = "x",
    tuning: ObserverTuning | None = None,
) -> ct.TransferFunction:
    """Position noise -> F^ in N per m, velocity formed as s q where the observer uses q'."""
    return _derived_tf(
        "position_noise_tf_wo", "_pos_noise", "n", observer, wo, tuning, params, channel
    )
