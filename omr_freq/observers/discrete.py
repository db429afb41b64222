"""Discrete-time TESO, RESO and SESO: discretized from the continuous realization, or designed
directly in discrete time, and their disturbance response with the plant sampled exactly.

Two families, one result type (:class:`DiscreteObserver`, a python-control ``StateSpace`` with
``dt = Ts``, inputs ``[y, tau]``, output F^):

* :func:`discretize` maps the continuous realization of :func:`omr_freq.lti.observer_ss` with
  ``"zoh"`` (exact for inputs held over each sample), ``"euler"`` (forward Euler, A -> I + Ts A) or
  ``"tustin"`` (bilinear, s -> (2/Ts)(z - 1)/(z + 1)).
* :func:`discrete_design` designs the observer in discrete time, as discrete ADRC implementations
  do: the extended-state model is sampled exactly (ZOH; the extended state -F/M is held over a
  sample), and the gains are solved symbolically so that the discrete error dynamics have every pole
  at ``z = exp(-wo Ts)``. ``"current"``: the estimate at sample k uses y[k]; ``"predictive"``: it
  uses y[k-1] (the current estimate of k-1 pushed one sample through the model). SESO's rule
  "drive the extended state by its own error x~2" is kept: x~2 of sample k-1 is recovered exactly
  from the measured row of the sampled error dynamics, as the continuous realization recovers it
  from the measured row (see :func:`omr_freq.symbolic.derive`).

Timing is a property of each result (:attr:`DiscreteObserver.timing`, ``uses_y_k``,
``uses_tau_k``): which samples of y and tau the estimate F^[k] uses, and whether F^[k] may feed
tau[k] without an algebraic loop.

Forward Euler is stable only for wo Ts < 2 (its poles are 1 - wo Ts); :func:`discretize` raises a
:class:`~omr_freq.errors.ParameterError` naming ``Ts`` beyond that unless ``allow_unstable=True``,
which returns the result with ``stable=False`` (the sweeps use this and put NaN, with the
``stable`` mask beside it, where a frequency response has no steady-state meaning).

:func:`discrete_disturbance_response` is the F -> F^ path at the samples: the plant M q'' = tau - F
driven by a held (ZOH) force, sampled exactly (:func:`channel_plant`), into the discrete observer.
:func:`sweep_Ts` shows how each discretization moves phase lag and -3 dB bandwidth as Ts grows.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cache, cached_property
from typing import Literal

import control as ct
import numpy as np
import scipy.linalg
import scipy.optimize
import sympy as sp
from numpy.typing import ArrayLike, NDArray

from omr_freq.analysis.frequency import bandwidth_3db, phase_deg
from omr_freq.errors import ParameterError, SymbolicError, check_choice
from omr_freq.models.arm import ARM_CHANNELS, ArmParams
from omr_freq.observers.continuous import derivation_key
from omr_freq.observers.designs import DESIGNS, FORMS, METHODS, Design, Form, Method, check_Ts
from omr_freq.observers.tuning import ObserverTuning
from omr_freq.params import (
    CHANNELS,
    LINEAR_OBSERVERS,
    OBSERVERS,
    Channel,
    ObserverName,
    RobotParams,
    check_wo,
)
from omr_freq.symbolic.derivation import SYMBOLS, derive, derive_for
from omr_freq.symbolic.lti import disturbance_tf, observer_ss

__all__ = [
    "DESIGNS",
    "FORMS",
    "METHODS",
    "PD_SOURCES",
    "Design",
    "DiscreteDisturbanceResponse",
    "DiscreteObserver",
    "Form",
    "Method",
    "PdSource",
    "TsSweep",
    "channel_plant",
    "check_Ts",
    "check_pd_on",
    "discrete_design",
    "discrete_disturbance_response",
    "discrete_observer",
    "discretize",
    "estimate_maps",
    "freqresp_z",
    "sweep_Ts",
]

F64 = NDArray[np.float64]
C128 = NDArray[np.complex128]


#: F^ is meant to equal F: the nominal DC gain that bandwidth is measured against.
_NOMINAL_GAIN = 1.0
_HALF_POWER = 1.0 / math.sqrt(2.0)

_Ts = sp.Symbol("T_s", positive=True)
_beta = sp.Symbol("beta", positive=True)  # exp(-wo Ts), the target pole
_z = sp.Symbol("z")
_t = sp.Symbol("t", nonnegative=True)


def _check_observer(observer: object) -> ObserverName:
    return check_choice("observer", observer, LINEAR_OBSERVERS, ignore_case=True)  # type: ignore[return-value]


def _keyed(observer: object, tuning: ObserverTuning | None) -> tuple[str, ObserverTuning | None]:
    """The observer's name checked and the tuning reduced to the field its derivation is keyed
    by (None for the paper's three), so that the caches below see one key per derivation."""
    name = _check_observer(observer)
    if tuning is not None and not isinstance(tuning, ObserverTuning):
        raise ParameterError(f"`tuning` must be an ObserverTuning, got {type(tuning).__name__}")
    return derivation_key(name, tuning)


def _checked(
    observer: object,
    wo: float,
    Ts: float,
    kind: str,
    choice: object,
    choices: Sequence[str],
    params: RobotParams | None,
    channel: Channel,
    tuning: ObserverTuning | None,
) -> tuple[ObserverName, float, float, str, ObserverTuning | None]:
    """Check what :func:`discretize` and :func:`discrete_design` share, in this order: observer
    and tuning, wo, Ts, the ``kind`` choice, and ``channel`` among the plant's own channels (the
    arm's joints or the robot's x, y, theta); return (observer, wo, Ts, choice, tuning)."""
    name, tuning = _keyed(observer, tuning)
    wo, Ts = check_wo(wo), check_Ts(Ts)
    value = check_choice(kind, choice, choices, ignore_case=True)
    check_choice("channel", channel, ARM_CHANNELS if isinstance(params, ArmParams) else CHANNELS)
    return name, wo, Ts, value, tuning  # type: ignore[return-value]


# --- the continuous realization's poles, exactly ------------------------------------------


@cache
def _realization_pole_coefficients(
    name: str, tuning: ObserverTuning | None = None
) -> tuple[tuple[float, int], ...]:
    """Poles of the continuous realization as (c, multiplicity) with lambda = c wo, from SymPy."""
    real = derive_for(name, tuning).realization_wo
    lam, wo = SYMBOLS["lambda"], SYMBOLS["wo"]
    roots = sp.roots(sp.Poly(real.A.charpoly(lam).as_expr(), lam))
    if sum(roots.values()) != real.A.shape[0]:
        raise SymbolicError(f"{name}: could not find every root of the realization's polynomial")
    out = []
    for root, mult in roots.items():
        c = sp.simplify(root / wo)
        if c.free_symbols:
            raise SymbolicError(f"{name}: realization pole {root} is not proportional to wo")
        out.append((complex(c), int(mult)))
    return tuple(out)


def _continuous_poles(name: str, wo: float, tuning: ObserverTuning | None = None) -> C128:
    return np.array(
        [c * wo for c, mult in _realization_pole_coefficients(name, tuning) for _ in range(mult)],
        dtype=complex,
    )


_POLE_MAPS: dict[str, Callable[[C128, float], C128]] = {
    "zoh": lambda lam, Ts: np.exp(lam * Ts),
    "euler": lambda lam, Ts: 1.0 + lam * Ts,
    "tustin": lambda lam, Ts: (1.0 + lam * Ts / 2.0) / (1.0 - lam * Ts / 2.0),
}


# --- result ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class DiscreteObserver:
    """One discrete-time observer of one channel.

    Attributes
    ----------
    observer
        ``"teso"``, ``"reso"`` or ``"seso"``.
    wo
        Observer bandwidth in rad/s.
    Ts
        Sample time in s.
    design
        ``"zoh"``, ``"euler"``, ``"tustin"`` (discretized) or ``"current"``, ``"predictive"``
        (designed in discrete time).
    sys
        The observer as a python-control ``StateSpace`` with ``dt = Ts``: inputs
        ``[y_<channel>, tau_<channel>]``, output ``F_hat_<channel>``.
    timing
        Which samples of y and tau the estimate F^[k] uses, in words.
    uses_y_k, uses_tau_k
        Whether F^[k] depends on y[k] (on tau[k]) directly, i.e. a nonzero feedthrough. With
        ``uses_tau_k`` the loop tau[k] = ... + F^[k] is algebraic.
    poles
        The realization's poles, computed exactly (the continuous poles mapped by the method, or
        the roots of the discrete design's characteristic polynomial); ``sys.poles()`` returns them
        up to the rounding of a repeated root.
    error_poles
        Poles of the estimation-error dynamics (for the direct designs, all at ``exp(-wo Ts)``;
        SESO's realization adds z = 0, a one-sample memory that is not an error mode).
    stable
        All poles strictly inside the unit circle.
    spectral_radius
        max |pole|.
    gains
        The correction gains of a direct design (x^[k] = xbar[k] + ell_i * innovation_i), by name;
        empty for a discretization.
    error_matrix
        The direct design's error dynamics x~[k] = error_matrix x~[k-1] (current form); empty
        for a discretization.
    tuning
        The derivation's key for geso (its extended order) and the cascade (its ratio); None for
        the paper's three.
    """

    observer: ObserverName
    wo: float
    Ts: float
    design: Design
    sys: ct.StateSpace = field(repr=False)
    timing: str
    uses_y_k: bool
    uses_tau_k: bool
    poles: C128 = field(repr=False)
    error_poles: C128 = field(repr=False)
    stable: bool
    spectral_radius: float
    gains: dict[str, float] = field(default_factory=dict)
    error_matrix: F64 = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    tuning: ObserverTuning | None = None

    def __post_init__(self) -> None:
        _keyed(self.observer, self.tuning)
        object.__setattr__(self, "wo", check_wo(self.wo))
        object.__setattr__(self, "Ts", check_Ts(self.Ts))
        check_choice("design", self.design, DESIGNS)
        if not isinstance(self.sys, ct.StateSpace) or self.sys.dt != self.Ts:
            raise ParameterError(
                f"`sys` must be a discrete python-control StateSpace with dt = Ts = {self.Ts!r}, "
                f"got {type(self.sys).__name__} with dt = {getattr(self.sys, 'dt', None)!r}"
            )
        if (self.sys.ninputs, self.sys.noutputs) != (2, 1):
            raise ParameterError(
                "`sys` must have inputs [y, tau] and the output F^, got "
                f"{self.sys.ninputs} inputs and {self.sys.noutputs} outputs"
            )
        for name in ("poles", "error_poles"):
            arr = np.array(getattr(self, name), dtype=complex)
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    @property
    def nyquist_rad_s(self) -> float:
        """Nyquist frequency pi / Ts in rad/s."""
        return math.pi / self.Ts

    @property
    def kind(self) -> Literal["discretized", "direct"]:
        """``"discretized"`` (from the continuous realization) or ``"direct"`` (discrete design)."""
        return "discretized" if self.design in METHODS else "direct"


def _timing_text(design: str, uses_y_k: bool, uses_tau_k: bool) -> str:
    y_txt = "y[0..k]" if uses_y_k else "y[0..k-1]"
    tau_txt = "tau[0..k]" if uses_tau_k else "tau[0..k-1]"
    base = f"F^[k] uses {y_txt} and {tau_txt}"
    extra = {
        "zoh": "exact at the samples when y and tau are held constant over each sample "
        "(x[k+1] = Ad x[k] + Bd u[k], F^[k] = C x[k] + D u[k])",
        "euler": "forward Euler x[k+1] = (I + Ts A) x[k] + Ts B u[k], F^[k] = C x[k] + D u[k]",
        "tustin": "bilinear; its feedthrough makes tau[k] = ... + F^[k] an algebraic loop that a "
        "real-time loop must solve or break with a one-sample delay",
        "current": "current form: prediction xbar[k] = Phi x^[k-1] + Gamma tau[k-1], correction "
        "with y[k]; F^[k] = -M x^_d[k]",
        "predictive": "predictive form: F^[k] = -M xbar_d[k], the one-step prediction "
        "Phi x^[k-1] + Gamma tau[k-1], available before y[k] arrives",
    }[design]
    return f"{base}; {extra}"


def _labels(channel: Channel) -> tuple[list[str], str]:
    return [f"y_{channel}", f"tau_{channel}"], f"F_hat_{channel}"


def _feedthrough_flags(D: F64) -> tuple[bool, bool]:
    # Exact zeros: D is either copied from the continuous realization or evaluated from a SymPy
    # expression, so a structural zero stays 0.0.
    return bool(D[0, 0] != 0.0), bool(D[0, 1] != 0.0)


def _result(
    observer: ObserverName,
    wo: float,
    Ts: float,
    design: Design,
    channel: Channel,
    mats: tuple[F64, F64, F64, F64],
    states: list[str],
    poles: C128,
    error_poles: C128,
    tuning: ObserverTuning | None,
    **direct: object,
) -> DiscreteObserver:
    """The :class:`DiscreteObserver` of the realization ``mats`` = (Ad, Bd, Cd, Dd): the system
    labelled for ``channel``, its timing read from Dd, its stability from ``poles``; ``direct``
    holds a direct design's ``gains`` and ``error_matrix``."""
    inputs, output = _labels(channel)
    sys = ct.ss(
        *mats,
        dt=Ts,
        name=f"{observer}_{channel}_{design}",
        inputs=inputs,
        outputs=output,
        states=states,
    )
    uses_y, uses_tau = _feedthrough_flags(mats[3])
    rho = float(np.max(np.abs(poles)))
    return DiscreteObserver(
        observer=observer,
        wo=wo,
        Ts=Ts,
        design=design,
        sys=sys,
        timing=_timing_text(design, uses_y, uses_tau),
        uses_y_k=uses_y,
        uses_tau_k=uses_tau,
        poles=poles,
        error_poles=error_poles,
        stable=rho < 1.0,
        spectral_radius=rho,
        tuning=tuning,
        **direct,  # type: ignore[arg-type]
    )


# --- discretization of the continuous realization ------------------------------------------


def _zoh(A: F64, B: F64, Ts: float) -> tuple[F64, F64]:
    """Exact ZOH by the matrix exponential of [[A, B], [0, 0]] Ts (Van Loan)."""
    n, m = B.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = A, B
    e = scipy.linalg.expm(big * Ts)
    return e[:n, :n], e[:n, n:]


def discretize(
    observer: ObserverName,
    wo: float,
    Ts: float,
    method: Method,
    params: RobotParams | None = None,
    channel: Channel = "x",
    *,
    allow_unstable: bool = False,
    tuning: ObserverTuning | None = None,
) -> DiscreteObserver:
    """Discretize the continuous realization of ``observer`` (inputs [y, tau], output F^).

    Parameters
    ----------
    observer
        ``"teso"``, ``"reso"`` or ``"seso"``.
    wo
        Observer bandwidth in rad/s.
    Ts
        Sample time in s.
    method
        ``"zoh"``: Ad = exp(A Ts), Bd = int_0^Ts exp(A t) dt B, C and D unchanged; exact at the
        samples when y and tau are held over each sample. F^[k] = C x[k] + D [y[k], tau[k]]: uses
        y up to k-1 and tau up to k-1 through the state, and y[k] directly where D_y != 0 (SESO).
        ``"euler"``: Ad = I + Ts A, Bd = Ts B; same timing as ZOH. ``"tustin"``:
        Ad = (I - A Ts/2)^-1 (I + A Ts/2), Bd = (I - A Ts/2)^-1 B Ts, Cd = C (I - A Ts/2)^-1,
        Dd = D + Cd B Ts/2; F^[k] uses y[k] and tau[k] (algebraic loop with tau[k] = ... + F^[k]).
    params, channel
        Robot and channel, for the channel's inertia M_j.
    allow_unstable
        Forward Euler's poles are 1 - wo Ts (the continuous poles are all at -wo), so it is unstable
        for wo Ts >= 2 (and rings, with negative real poles, for 1 < wo Ts < 2). By default that
        raises; with ``allow_unstable=True`` the result comes back with ``stable=False``.

    Raises
    ------
    ParameterError
        Bad ``wo``, ``Ts``, ``method``, ``observer`` or ``channel``; or an unstable forward Euler
        discretization without ``allow_unstable``.
    """
    observer, wo, Ts, method, tuning = _checked(  # type: ignore[assignment]
        observer, wo, Ts, "method", method, METHODS, params, channel, tuning
    )
    cont = observer_ss(observer, wo, params, channel, tuning)
    A, B, C, D = (np.asarray(mat, dtype=float) for mat in (cont.A, cont.B, cont.C, cont.D))
    n = A.shape[0]
    if method == "zoh":
        Ad, Bd = _zoh(A, B, Ts)
        Cd, Dd = C, D
    elif method == "euler":
        Ad, Bd, Cd, Dd = np.eye(n) + Ts * A, Ts * B, C, D
    else:
        ima = np.eye(n) - A * Ts / 2.0
        Ad = np.linalg.solve(ima, np.eye(n) + A * Ts / 2.0)
        Bd = np.linalg.solve(ima, B * Ts)
        Cd = np.linalg.solve(ima.T, C.T).T
        Dd = D + Cd @ B * Ts / 2.0
    poles = _POLE_MAPS[method](_continuous_poles(observer, wo, tuning), Ts)
    stable = float(np.max(np.abs(poles))) < 1.0  # _result reads it again from the same poles
    if not stable and not allow_unstable:
        raise ParameterError(
            f"forward Euler {observer.upper()} at wo = {wo!r} rad/s is unstable for "
            f"`Ts` = {Ts!r} s "
            f"(wo Ts = {wo * Ts:.4g}, poles 1 - wo Ts = {1 - wo * Ts:.4g}); it needs "
            f"`Ts` < 2/wo = {2 / wo:.4g} s: lower `Ts` or `wo`, use method 'zoh' or 'tustin', or "
            "pass `allow_unstable=True` to get the flagged result"
        )
    states = list(cont.state_labels)
    return _result(
        observer, wo, Ts, method, channel, (Ad, Bd, Cd, Dd), states, poles, poles, tuning
    )


# --- direct discrete design -----------------------------------------------------------------


@dataclass(frozen=True)
class _DirectSymbolic:
    """Symbolic direct design of one observer; functions of (beta, Ts, M)."""

    Phi: sp.Matrix
    Gamma: sp.Matrix
    gains: dict[str, sp.Expr]
    error_matrix: sp.Matrix
    state_labels: tuple[str, ...]
    poles: dict[sp.Expr, int]
    numeric: Callable[..., list]  # (beta, Ts, M) -> [A, B, C_cur, D_cur, C_pred, D_pred, Ae, g]
    pole_values: Callable[..., list]  # (beta, Ts) -> the poles, each as often as its multiplicity


@cache
def _direct_symbolic(name: str, tuning: ObserverTuning | None = None) -> _DirectSymbolic:
    """Sample the extended-state model exactly and solve the gains for poles at z = beta.

    The observer equations of Sec. 3.1 tell which error drives each estimate (``spec.equations``).
    In the current form, with the prediction xbar[k] = Phi x^[k-1] + Gamma tau[k-1], the measured
    innovation is nu[k] = y[k] - H xbar[k] = H Phi x~[k-1]; an estimate driven by the measured error
    is corrected by ell_i nu[k], one driven by an unmeasured error x~_j (SESO's second equation) by
    ell_i x~_j[k-1], recovered from nu[k] and the previous measured error through the measured row
    of H Phi (the discrete counterpart of how the continuous realization absorbs x~1'). Then
    x~[k] = (Phi - diag(ell) R) x~[k-1] and det(z I - that) = (z - beta)^n fixes ell.
    """
    spec = derive_for(name, tuning).spec
    n, m, d = spec.order, spec.measured_index, spec.disturbance_index
    tau, M, y = SYMBOLS["tau"], SYMBOLS["M"], SYMBOLS["y"]
    dyn = sp.Matrix(spec.dynamics).subs(spec.driving, 0)  # last extended state held over a sample
    A = dyn.jacobian(spec.states)
    B = dyn.jacobian([tau])
    expAt = (A * _t).exp()
    Phi = sp.simplify(expAt.subs(_t, _Ts))
    Gamma = sp.simplify((expAt * B).integrate((_t, 0, _Ts)))
    H = sp.Matrix([[1 if i == m else 0 for i in range(n)]])
    HPhi = H * Phi

    drivers = []
    for i, eq in enumerate(spec.equations):
        errs = [j for j, e in enumerate(spec.errors) if e in eq.free_symbols]
        if len(errs) != 1:
            raise SymbolicError(f"{spec.title}: equation {i + 1} is driven by {len(errs)} errors")
        drivers.append(errs[0])
    rows = []
    for j in drivers:
        if j == m:
            rows.append(HPhi)
            continue
        others = [k for k in range(n) if k not in (m, j) and HPhi[k] != 0]
        if others or HPhi[j] == 0:
            raise SymbolicError(
                f"{spec.title}: x~_{j + 1}[k-1] cannot be recovered from the measured row {HPhi}"
            )
        rows.append(sp.Matrix([[1 if k == j else 0 for k in range(n)]]))
    R = sp.Matrix.vstack(*rows)
    ell = sp.symbols(f"ell_1:{n + 1}")
    A_e = Phi - sp.diag(*ell) * R
    residual = sp.expand((_z * sp.eye(n) - A_e).det(method="berkowitz") - (_z - _beta) ** n)
    sols = sp.solve(sp.Poly(residual, _z).all_coeffs(), ell, dict=True)
    if len(sols) != 1:
        raise SymbolicError(f"{spec.title}: expected one gain solution, got {len(sols)}")
    gsol = {k: sp.factor(v) for k, v in sols[0].items()}

    # Realization: state [xbar (prediction of x at k), eps (measured error of x^[k-1]) if needed].
    labels = [str(x).removeprefix("xhat_") for x in spec.estimates]
    xbar = sp.Matrix(sp.symbols(" ".join(f"xbar_{lab}" for lab in labels) + " ,")[:n])
    eps = sp.Symbol("eps_m", real=True)
    nu = y - (H * xbar)[0]
    innov = [nu if j == m else (nu - HPhi[m] * eps) / HPhi[j] for j in drivers]
    xhat = xbar + sp.diag(*ell) * sp.Matrix(innov)
    nxt = list(Phi * xhat + Gamma * tau)
    states = list(xbar)
    state_labels = [f"xbar_{lab}" for lab in labels]
    if any(j != m for j in drivers):
        nxt.append(y - (H * xhat)[0])
        states.append(eps)
        state_labels.append("eps_m")
    nxt_m = sp.Matrix(nxt).subs(gsol)
    f_cur = sp.Matrix([-M * xhat[d]]).subs(gsol)
    f_pred = sp.Matrix([-M * xbar[d]])
    u = [y, tau]
    mats = [
        nxt_m.jacobian(states),
        nxt_m.jacobian(u),
        f_cur.jacobian(states),
        f_cur.jacobian(u),
        f_pred.jacobian(states),
        f_pred.jacobian(u),
    ]
    A_e_sol = A_e.subs(gsol)
    char = sp.factor((_z * sp.eye(len(states)) - mats[0]).det(method="berkowitz"))
    poles = sp.roots(sp.Poly(char, _z))
    if sum(poles.values()) != len(states):
        raise SymbolicError(f"{spec.title}: could not root the discrete realization's polynomial")
    gain_exprs = [gsol[g] for g in ell]
    numeric = sp.lambdify((_beta, _Ts, M), [*mats, A_e_sol, gain_exprs], "numpy", cse=True)
    repeated = [p for p, mult in poles.items() for _ in range(mult)]
    return _DirectSymbolic(
        Phi=Phi,
        Gamma=Gamma,
        gains={str(g): gsol[g] for g in ell},
        error_matrix=A_e_sol,
        state_labels=tuple(state_labels),
        poles=poles,
        numeric=numeric,
        pole_values=sp.lambdify((_beta, _Ts), repeated, "numpy"),
    )


def _refuse_direct(observer: str, form: str) -> None:
    if observer == "cascade":
        raise ParameterError(
            f"`design` {form!r} (a direct discrete design) is not available for the cascade "
            "ESO, whose second level is driven by the first's estimate rather than a measured "
            "error; use a discretization: 'zoh', 'euler' or 'tustin'"
        )


def discrete_design(
    observer: ObserverName,
    wo: float,
    Ts: float,
    form: Form,
    params: RobotParams | None = None,
    channel: Channel = "x",
    *,
    tuning: ObserverTuning | None = None,
) -> DiscreteObserver:
    """Design ``observer`` directly in discrete time, error poles all at ``z = exp(-wo Ts)``.

    The extended-state model of Sec. 3.1 (states such as [q, q', -F/M] with the extended state held
    over a sample) is sampled exactly: x[k+1] = Phi x[k] + Gamma tau[k]. Current form: the
    prediction xbar[k] = Phi x^[k-1] + Gamma tau[k-1] is corrected with y[k],
    x^[k] = xbar[k] + ell_i innovation_i, where the innovation of an estimate driven by the measured
    error (every TESO and RESO equation, SESO's first) is y[k] - H xbar[k], and that of SESO's
    extended state is its own error x~2[k-1], recovered from y[k], y[k-1] and tau[k-1] (SESO's
    realization keeps the previous measured error as one extra state, a pole at z = 0).
    F^[k] = -M x^_d[k] uses y[0..k] and tau[0..k-1]. Predictive form: F^[k] = -M xbar_d[k], which
    uses y[0..k-1] and tau[0..k-1]; for TESO and RESO it is
    x^[k+1] = Phi x^[k] + Gamma tau[k] + L_p (y[k] - H x^[k]) with L_p = Phi ell.

    With the held-force model the estimate is unbiased for any tau: tau -> F^ through the sampled
    plant and the observer cancels exactly (see :class:`DiscreteDisturbanceResponse`).

    Parameters
    ----------
    observer, wo, Ts
        Observer name, bandwidth in rad/s, sample time in s.
    form
        ``"current"`` or ``"predictive"``.
    params, channel
        Robot and channel, for M_j.
    tuning
        geso's extended order (its m + 2 error poles all at exp(-wo Ts), the last extended
        state held over a sample). The cascade has no direct design (its second level is driven
        by an estimate, not by a measured error): discretize it instead.

    Returns
    -------
    DiscreteObserver
        ``gains`` are ell (for TESO: ell_1 = 1 - beta^3, ell_2 = 3 (1 - beta)^2 (1 + beta) / (2 Ts),
        ell_3 = (1 - beta)^3 / Ts^2 with beta = exp(-wo Ts); SESO: ell_1 = ell_2 = 1 - beta).
    """
    observer, wo, Ts, form, tuning = _checked(  # type: ignore[assignment]
        observer, wo, Ts, "form", form, FORMS, params, channel, tuning
    )
    _refuse_direct(observer, form)
    M_j = (params or RobotParams()).M_channel(channel)
    sym = _direct_symbolic(observer, tuning)
    beta = math.exp(-wo * Ts)
    values = sym.numeric(beta, Ts, M_j)
    Ad, Bd, Cc, Dc, Cp, Dp, Ae, g = (np.atleast_2d(np.asarray(v, dtype=float)) for v in values)
    Cd, Dd = (Cc, Dc) if form == "current" else (Cp, Dp)
    # complex arguments: a pole with a square root of a negative number stays a complex value
    poles = np.array([complex(p) for p in sym.pole_values(complex(beta), complex(Ts))],
                     dtype=complex)  # fmt: skip
    return _result(
        observer,
        wo,
        Ts,
        form,
        channel,
        (Ad, Bd, Cd, Dd),
        [f"{s}_{channel}" for s in sym.state_labels],
        poles,
        np.full(Ae.shape[0], beta, dtype=complex),
        tuning,
        gains=dict(zip(sym.gains, (float(v) for v in g.ravel()), strict=True)),
        error_matrix=Ae,
    )


def discrete_observer(
    observer: ObserverName,
    wo: float,
    Ts: float,
    design: Design,
    params: RobotParams | None = None,
    channel: Channel = "x",
    *,
    allow_unstable: bool = False,
    tuning: ObserverTuning | None = None,
) -> DiscreteObserver:
    """:func:`discretize` for ``"zoh"``, ``"euler"``, ``"tustin"``; :func:`discrete_design` for
    ``"current"``, ``"predictive"`` (``tuning``: geso's extended order, the cascade's ratio)."""
    design = check_choice("design", design, DESIGNS, ignore_case=True)  # type: ignore[assignment]
    if design in METHODS:
        return discretize(
            observer, wo, Ts, design, params, channel,  # type: ignore[arg-type]
            allow_unstable=allow_unstable, tuning=tuning,
        )  # fmt: skip
    return discrete_design(observer, wo, Ts, design, params, channel, tuning=tuning)  # type: ignore[arg-type]


# --- the sampled plant and the F -> F^ path -------------------------------------------------


def channel_plant(
    Ts: float | None = None, params: RobotParams | None = None, channel: Channel = "x"
) -> ct.StateSpace:
    """The channel M_j q'' = tau - F (Eq. 2), inputs [tau, F], outputs [q, q'].

    Taken from the true-state dynamics of TESO's equations (3) (states q, q', extended state -F/M),
    so F enters exactly like -tau. With ``Ts`` it is sampled by ZOH: exact at the samples for tau
    and F held over each sample.
    """
    check_choice("channel", channel, CHANNELS)
    return _channel_plant(None if Ts is None else check_Ts(Ts), params or RobotParams(), channel)


@cache
def _channel_plant(Ts: float | None, params: RobotParams, channel: Channel) -> ct.StateSpace:
    spec = derive("teso").spec
    d = spec.disturbance_index
    keep = [i for i in range(spec.order) if i != d]
    M = SYMBOLS["M"]
    M_j = params.M_channel(channel)
    rows = sp.Matrix(
        [spec.dynamics[i].subs(spec.states[d], -SYMBOLS["F"] / M).subs(M, M_j) for i in keep]
    )
    xs = [spec.states[i] for i in keep]
    A = np.array(rows.jacobian(xs).tolist(), dtype=float)
    B = np.array(rows.jacobian([SYMBOLS["tau"], SYMBOLS["F"]]).tolist(), dtype=float)
    sys = ct.ss(
        A,
        B,
        np.eye(len(keep)),
        np.zeros((len(keep), 2)),
        name=f"plant_{channel}",
        inputs=[f"tau_{channel}", f"F_{channel}"],
        outputs=[f"q_{channel}", f"v_{channel}"],
        states=[f"q_{channel}", f"v_{channel}"],
    )
    if Ts is None:
        return sys
    return ct.sample_system(sys, Ts, method="zoh", name=f"plant_{channel}_zoh")


def _measured_index(observer: ObserverName) -> int:
    """Row of [q, q'] the observer measures: q for k = 2 integrations, q' for k = 1."""
    return 2 - derive(observer).plant_order


def freqresp_z(sys: ct.StateSpace, omega: ArrayLike) -> C128:
    """G(exp(j omega Ts)) of a discrete ``StateSpace`` on a grid, shape (len(omega), p, m).

    Solved point by point with a batched linear solve (no polynomial conversion, so pole-zero
    pairs near z = 1 do not lose precision).
    """
    w = np.asarray(omega, dtype=float).ravel()
    zs = np.exp(1j * w * float(sys.dt))
    A, B, C, D = (np.asarray(mat, dtype=float) for mat in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    if n == 0:
        return np.broadcast_to(D.astype(complex), (w.size, *D.shape)).copy()
    X = np.linalg.solve(zs[:, None, None] * np.eye(n) - A, np.broadcast_to(B, (w.size, *B.shape)))
    return C @ X + D


def _check_omega(omega: ArrayLike, Ts: float, name: str = "omega") -> F64:
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    nyq = math.pi / Ts
    if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ParameterError(f"`{name}` must be a non-empty 1-D array of positive rad/s values")
    if np.any(w >= nyq):
        raise ParameterError(
            f"`{name}` must lie below the Nyquist frequency pi/Ts = {nyq:.6g} rad/s "
            f"(`Ts` = {Ts!r} s), got max {float(np.max(w))!r}"
        )
    return w


def _unwrapped_phase_deg(
    evaluate: Callable[[F64], C128], targets: F64, omega_lo: float, per_decade: int = 400
) -> F64:
    """Phase at ``targets`` unwrapped along a dense log grid that starts at ``omega_lo``.

    Anchored at the low end, where F -> F^ is near its DC value (real, positive), so np.angle
    there is on the right branch.
    """
    hi = float(np.max(targets))
    n = max(int(per_decade * math.log10(hi / omega_lo)) + 2, 2)
    grid = np.union1d(np.logspace(math.log10(omega_lo), math.log10(hi), n), targets)
    ph = np.unwrap(np.angle(evaluate(grid)))
    return np.degrees(ph[np.searchsorted(grid, targets)])


def _half_power_crossing(
    evaluate: Callable[[F64], C128], omega_lo: float, omega_hi: float, per_decade: int = 400
) -> float:
    """First omega in [omega_lo, omega_hi] with |G| = 1/sqrt 2 (nominal gain 1).

    inf when |G| stays above that up to ``omega_hi``; 0 when it is below it already at
    ``omega_lo`` (the estimate is never within 3 dB of F).
    """
    n = max(int(per_decade * math.log10(omega_hi / omega_lo)) + 2, 2)
    grid = np.logspace(math.log10(omega_lo), math.log10(omega_hi), n)
    below = np.nonzero(np.abs(evaluate(grid)) < _HALF_POWER * _NOMINAL_GAIN)[0]
    if below.size == 0:
        return math.inf
    i = int(below[0])
    if i == 0:
        # Already below half power at the low end: a DC gain under 1/sqrt 2 (heavy bias).
        return 0.0

    def f(w: float) -> float:
        return float(np.abs(evaluate(np.array([w])))[0]) - _HALF_POWER * _NOMINAL_GAIN

    return float(scipy.optimize.brentq(f, grid[i - 1], grid[i], xtol=1e-13, rtol=1e-14))


@dataclass(frozen=True)
class DiscreteDisturbanceResponse:
    """F -> F^ at the samples: held force, exactly sampled plant, discrete observer.

    F^ = G_y Y + G_tau T and Y = P (T - F) (F enters like -tau), so with tau = 0,
    F^/F = -G_y P; the tau path G_tau + G_y P is zero for an unbiased observer.

    Attributes
    ----------
    observer, wo, Ts, design, timing
        As in :class:`DiscreteObserver`.
    velocity_filtered
        Whether the observer's velocity came from a filter of the sampled position.
    stable
        Whether the discrete observer is stable; if not (forward Euler, wo Ts >= 2), the Bode arrays
        are a formal evaluation on the unit circle and ``bandwidth``, ``dc_gain`` and
        ``rise_time`` are NaN.
    omega
        Frequency grid in rad/s, up to (not including) the Nyquist frequency pi/Ts.
    magnitude_db, phase_deg
        Discrete Bode data of F -> F^ (phase unwrapped from DC).
    continuous_magnitude_db, continuous_phase_deg
        The continuous F -> F^ (Eqs. 33-36) on the same grid.
    bandwidth, continuous_bandwidth
        First frequency in rad/s at which |F^/F| falls to 1/sqrt 2 of the nominal gain 1; inf when
        the discrete one stays above it up to Nyquist, 0 when its DC gain is already below it.
    dc_gain
        lim z -> 1 of F^/F: 1 for an unbiased observer, inf when an integrator of the plant is not
        cancelled (ZOH-discretized TESO: the estimate of a constant force drifts).
    tau_leakage_max
        max over ``omega`` of |G_tau + G_y P|: how much of tau leaks into F^ (0 when unbiased).
    rise_time
        (computed on first use) 10 % to 90 % rise time in s of F^ for a unit step in F.
    observer_sys, path_sys
        The discrete observer [y, tau] -> F^ and the path [tau, F] -> y (sampled plant, and the
        velocity filter if any); the composite is their product.
    sys
        The composite F -> F^ as a (non-minimal) discrete ``StateSpace``.
    """

    observer: ObserverName
    wo: float
    Ts: float
    design: Design
    timing: str
    velocity_filtered: bool
    stable: bool
    omega: F64 = field(repr=False)
    magnitude_db: F64 = field(repr=False)
    phase_deg: F64 = field(repr=False)
    continuous_magnitude_db: F64 = field(repr=False)
    continuous_phase_deg: F64 = field(repr=False)
    bandwidth: float
    continuous_bandwidth: float
    dc_gain: float
    tau_leakage_max: float
    observer_sys: ct.StateSpace = field(repr=False)
    path_sys: ct.StateSpace = field(repr=False)
    sys: ct.StateSpace = field(repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "Ts", check_Ts(self.Ts))
        check_choice("design", self.design, DESIGNS)
        for name in ("omega", "magnitude_db", "phase_deg"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != np.shape(self.omega):
                raise ParameterError(f"`{name}` must have the shape of `omega`")

    @property
    def nyquist_rad_s(self) -> float:
        """Nyquist frequency pi / Ts in rad/s."""
        return math.pi / self.Ts

    @cached_property
    def rise_time(self) -> float:
        """10 % to 90 % rise time in s of F^ for a unit step in F over 30/wo s (interpolated
        between samples, measured against the nominal final value 1); NaN when unstable."""
        return _step_rise_time(self.sys, 30.0 / self.wo) if self.stable else math.nan

    def response(self, omega: ArrayLike) -> C128:
        """F^/F at z = exp(j omega Ts), evaluated factor by factor."""
        w = _check_omega(omega, self.Ts)
        g = freqresp_z(self.observer_sys, w)[:, 0, 0]
        p = freqresp_z(self.path_sys, w)[:, 0, 1]
        return g * p

    def phase_at(self, omega: ArrayLike) -> F64:
        """Unwrapped phase in degrees at ``omega`` (rad/s, below Nyquist)."""
        w = _check_omega(omega, self.Ts)
        return _unwrapped_phase_deg(self.response, w, _omega_lo(self.wo, w))

    def continuous_phase_at(self, omega: ArrayLike) -> F64:
        """Phase of the continuous F -> F^ at ``omega`` in degrees."""
        return phase_deg(disturbance_tf(self.observer, self.wo), omega)


def _omega_lo(wo: float, targets: ArrayLike | None = None) -> float:
    lo = 1e-3 * wo
    if targets is not None:
        lo = min(lo, 1e-2 * float(np.min(targets)))
    return lo


def _dc_gain(g_sys: ct.StateSpace, plant_row: ct.StateSpace) -> float:
    """lim_{z->1} G(z) P(z): G stable at z = 1, P a sampled chain of integrators (Phi = I + N).

    With w = z - 1: G = sum_i c_i w^i, c_0 = D + C (I - A)^-1 B, c_i = (-1)^i C (I - A)^-(i+1) B;
    P = sum_j p_j w^-(j+1), p_j = C_P N^j B_P (N nilpotent, so the sum is finite). The limit is
    sum_j c_(j+1) p_j when every negative power cancels (relative to that sum), else infinite.
    """
    A, B, C, D = (np.asarray(m, dtype=float) for m in (g_sys.A, g_sys.B, g_sys.C, g_sys.D))
    Ap, Bp, Cp = (np.asarray(m, dtype=float) for m in (plant_row.A, plant_row.B, plant_row.C))
    n_p = Ap.shape[0]
    N = Ap - np.eye(n_p)
    p = [float((Cp @ np.linalg.matrix_power(N, j) @ Bp)[0, 0]) for j in range(n_p)]
    inv = np.linalg.inv(np.eye(A.shape[0]) - A)
    c = [float(D[0, 0] + (C @ inv @ B)[0, 0])]
    power = inv
    for i in range(1, n_p + 1):
        power = power @ inv
        c.append(float((-1) ** i * (C @ power @ B)[0, 0]))
    terms = [c[j + 1] * p[j] for j in range(n_p)]
    dc = sum(terms)
    scale = max(sum(abs(t) for t in terms), 1e-300)
    for r in range(1, n_p + 1):
        neg = sum(c[j + 1 - r] * p[j] for j in range(n_p) if j + 1 - r >= 0)
        if abs(neg) > 1e-9 * scale:
            return math.inf
    return float(dc)


def _step_rise_time(sys: ct.StateSpace, horizon: float) -> float:
    Ts = float(sys.dt)
    n = math.ceil(horizon / Ts) + 1
    t = np.arange(n) * Ts
    resp = ct.forced_response(sys, T=t, U=np.ones(n))
    y = np.asarray(resp.outputs).reshape(-1)
    t10, t90 = (_first_crossing(t, y, level) for level in (0.1, 0.9))
    return t90 - t10


def _first_crossing(t: F64, y: F64, level: float) -> float:
    idx = np.nonzero(y >= level)[0]
    if idx.size == 0:
        return math.inf
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (level - y[i - 1]) * (t[i] - t[i - 1]) / (y[i] - y[i - 1]))


def _path_system(
    observer: ObserverName,
    Ts: float,
    params: RobotParams | None,
    channel: Channel,
    velocity_filter: ct.LTI | None,
) -> ct.StateSpace:
    """[tau, F] -> y at the samples: the sampled plant, its measured row, and a velocity filter."""
    plant = channel_plant(Ts, params, channel)
    if velocity_filter is None:
        return plant[_measured_index(observer), :]
    if _measured_index(observer) != 1:
        raise ParameterError(
            f"`velocity_filter` applies to observers driven by the velocity (RESO, SESO), "
            f"not {observer!r}, which measures the position"
        )
    filt = ct.ss(velocity_filter)
    if not filt.isdtime(strict=True) or filt.dt != Ts or (filt.ninputs, filt.noutputs) != (1, 1):
        raise ParameterError(
            f"`velocity_filter` must be a discrete SISO system with dt = `Ts` = {Ts!r} s, got "
            f"dt = {filt.dt!r} with {filt.ninputs} inputs and {filt.noutputs} outputs"
        )
    return ct.series(plant[0, :], filt)


def discrete_disturbance_response(
    observer: ObserverName,
    wo: float,
    Ts: float,
    design: Design = "current",
    omega: ArrayLike | None = None,
    params: RobotParams | None = None,
    channel: Channel = "x",
    *,
    velocity_filter: ct.LTI | None = None,
    allow_unstable: bool = False,
    tuning: ObserverTuning | None = None,
) -> DiscreteDisturbanceResponse:
    """F -> F^ of a discrete observer at the samples, beside the continuous one.

    Parameters
    ----------
    observer, wo, Ts, design
        Which discrete observer (see :func:`discrete_observer`); default ``"current"``, the
        direct design, unbiased for all three. ZOH-discretized TESO is not: the observer treats the
        position as held over each sample, the sampled parabola of a constant force is not, and
        F^/F keeps a pole at z = 1 (``dc_gain`` inf; the estimate drifts by about
        wo^3 Ts^2 / 12 of F per second).
    omega
        Frequencies in rad/s, below pi/Ts; default a log grid from 1e-2 wo to 0.999 pi/Ts.
    params, channel
        Robot and channel.
    velocity_filter
        For RESO and SESO: a discrete SISO system (dt = Ts) from the sampled position to the
        velocity the observer uses (for example a backward difference); default the sampled
        velocity itself.
    allow_unstable
        Passed to :func:`discretize` (forward Euler).
    tuning
        geso's extended order, the cascade's ratio (see :func:`discrete_observer`).

    Returns
    -------
    DiscreteDisturbanceResponse
    """
    obs = discrete_observer(
        observer, wo, Ts, design, params, channel, allow_unstable=allow_unstable, tuning=tuning
    )
    wo, Ts = obs.wo, obs.Ts
    nyq = math.pi / Ts
    w = (
        np.logspace(math.log10(min(1e-2 * wo, 0.1 * nyq)), math.log10(0.999 * nyq), 600)
        if omega is None
        else _check_omega(omega, Ts)
    )
    path = _path_system(obs.observer, Ts, params, channel, velocity_filter)
    composite = ct.series(path[0, 1], obs.sys[0, 0])
    composite.name = f"F_to_F_hat_{obs.observer}_{design}"

    def evaluate(ws: F64) -> C128:
        return freqresp_z(obs.sys, ws)[:, 0, 0] * freqresp_z(path, ws)[:, 0, 1]

    H = evaluate(w)
    leak = (
        freqresp_z(obs.sys, w)[:, 0, 1]
        + freqresp_z(obs.sys, w)[:, 0, 0] * freqresp_z(path, w)[:, 0, 0]
    )
    g_cont = disturbance_tf(obs.observer, wo, obs.tuning)
    lo = _omega_lo(wo, w)
    plant = channel_plant(Ts, params, channel)
    if velocity_filter is None:
        dc = _dc_gain(obs.sys[0, 0], plant[_measured_index(obs.observer), 1])
    else:
        # SISO factors commute: put the filter on the observer's side, the plant's q row remains.
        dc = _dc_gain(ct.series(ct.ss(velocity_filter), obs.sys[0, 0]), plant[0, 1])
    stable = obs.stable
    return DiscreteDisturbanceResponse(
        observer=obs.observer,
        wo=wo,
        Ts=Ts,
        design=obs.design,
        timing=obs.timing,
        velocity_filtered=velocity_filter is not None,
        stable=stable,
        omega=w,
        magnitude_db=20 * np.log10(np.abs(H)),
        phase_deg=_unwrapped_phase_deg(evaluate, w, lo),
        continuous_magnitude_db=20 * np.log10(np.abs(np.asarray(g_cont(1j * w)).ravel())),
        continuous_phase_deg=phase_deg(g_cont, w),
        bandwidth=_half_power_crossing(evaluate, lo, 0.999999 * nyq) if stable else math.nan,
        continuous_bandwidth=bandwidth_3db(g_cont),
        dc_gain=dc if stable else math.nan,
        tau_leakage_max=float(np.max(np.abs(leak))),
        observer_sys=obs.sys,
        path_sys=path,
        sys=composite,
    )


# --- sweep over Ts ----------------------------------------------------------------------------


@dataclass(frozen=True)
class TsSweep:
    """Phase and -3 dB bandwidth of each discrete F -> F^ as the sample time grows.

    Attributes
    ----------
    wo
        Observer bandwidth in rad/s.
    Ts
        Sample times in s.
    designs, observers
        What was swept.
    omega_eval
        Frequencies in rad/s at which the phase is read.
    phase_deg
        ``phase_deg[design][observer]``: shape (len(Ts), len(omega_eval)), degrees; NaN where the
        discrete observer is unstable (see ``stable``).
    bandwidth
        ``bandwidth[design][observer]``: shape (len(Ts),), rad/s; inf beyond Nyquist, NaN unstable.
    dc_gain
        ``dc_gain[design][observer]``: shape (len(Ts),).
    stable
        ``stable[design][observer]``: shape (len(Ts),).
    continuous_phase_deg, continuous_bandwidth
        The continuous references per observer.
    """

    wo: float
    Ts: F64
    designs: tuple[Design, ...]
    observers: tuple[ObserverName, ...]
    omega_eval: F64
    phase_deg: dict[str, dict[str, F64]] = field(repr=False)
    bandwidth: dict[str, dict[str, F64]] = field(repr=False)
    dc_gain: dict[str, dict[str, F64]] = field(repr=False)
    stable: dict[str, dict[str, NDArray[np.bool_]]] = field(repr=False)
    continuous_phase_deg: dict[str, F64] = field(repr=False)
    continuous_bandwidth: dict[str, float] = field(repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "wo", check_wo(self.wo))
        for d in self.designs:
            check_choice("design", d, DESIGNS)

    def phase_shift_deg(self, design: Design, observer: ObserverName) -> F64:
        """Discrete minus continuous phase, (len(Ts), len(omega_eval)); negative = added lag."""
        return self.phase_deg[design][observer] - self.continuous_phase_deg[observer][None, :]

    def bandwidth_ratio(self, design: Design, observer: ObserverName) -> F64:
        """Discrete over continuous -3 dB bandwidth, (len(Ts),)."""
        return self.bandwidth[design][observer] / self.continuous_bandwidth[observer]


def sweep_Ts(
    wo: float,
    Ts_values: ArrayLike | None = None,
    designs: Sequence[Design] = DESIGNS,
    observers: Sequence[ObserverName] = OBSERVERS,
    omega_eval: ArrayLike | None = None,
    params: RobotParams | None = None,
    channel: Channel = "x",
) -> TsSweep:
    """Phase at ``omega_eval`` and -3 dB bandwidth of F -> F^ over sample times.

    Parameters
    ----------
    wo
        Observer bandwidth in rad/s.
    Ts_values
        Sample times in s; default 13 log-spaced values from 1 ms to 50 ms.
    designs, observers
        Which discrete observers.
    omega_eval
        Frequencies in rad/s (below pi / max(Ts)); default wo x (0.2, 0.4, 1).
    params, channel
        Robot and channel.
    """
    wo = check_wo(wo)
    Ts_arr = (
        np.geomspace(1e-3, 5e-2, 13)
        if Ts_values is None
        else np.atleast_1d(np.asarray(Ts_values, dtype=float))
    )
    if Ts_arr.ndim != 1 or Ts_arr.size == 0:
        raise ParameterError(f"`Ts_values` must be a non-empty 1-D array of s, got {Ts_values!r}")
    for v in Ts_arr:
        check_Ts(v)
    designs_t = tuple(check_choice("designs", d, DESIGNS) for d in designs)
    observers_t = tuple(_check_observer(o) for o in observers)
    w_eval = np.asarray(wo * np.array([0.2, 0.4, 1.0]) if omega_eval is None else omega_eval)
    w_eval = _check_omega(w_eval, float(np.max(Ts_arr)), "omega_eval")
    out: dict[str, dict[str, dict[str, list]]] = {
        key: {d: {o: [] for o in observers_t} for d in designs_t}
        for key in ("phase", "bw", "dc", "stable")
    }
    nan_row = np.full(w_eval.size, np.nan)
    for Ts in Ts_arr:
        for d in designs_t:
            for o in observers_t:
                r = discrete_disturbance_response(
                    o, wo, float(Ts), d, w_eval, params, channel, allow_unstable=True
                )
                out["phase"][d][o].append(r.phase_at(w_eval) if r.stable else nan_row)
                out["bw"][d][o].append(r.bandwidth)
                out["dc"][d][o].append(r.dc_gain)
                out["stable"][d][o].append(r.stable)
    cont_g = {o: disturbance_tf(o, wo) for o in observers_t}
    return TsSweep(
        wo=wo,
        Ts=Ts_arr,
        designs=designs_t,  # type: ignore[arg-type]
        observers=observers_t,
        omega_eval=w_eval,
        phase_deg={d: {o: np.array(v) for o, v in dd.items()} for d, dd in out["phase"].items()},
        bandwidth={d: {o: np.array(v) for o, v in dd.items()} for d, dd in out["bw"].items()},
        dc_gain={d: {o: np.array(v) for o, v in dd.items()} for d, dd in out["dc"].items()},
        stable={
            d: {o: np.array(v, dtype=bool) for o, v in dd.items()}
            for d, dd in out["stable"].items()
        },
        continuous_phase_deg={o: phase_deg(g, w_eval) for o, g in cont_g.items()},
        continuous_bandwidth={o: bandwidth_3db(g) for o, g in cont_g.items()},
    )


# --- what the PD is fed --------------------------------------------------------------------------

PdSource = Literal["measured", "estimated"]
#: What the PD acts on: the measured posture and velocity, or the observer's estimates (TESO).
PD_SOURCES: tuple[PdSource, ...] = ("measured", "estimated")


def check_pd_on(pd_on: object, observer: str, design: str) -> PdSource:
    """Validate ``pd_on`` for ``observer`` and ``design``; return it.

    ``"estimated"`` feeds the PD with the observer's q^ and q'^, so it needs an observer that
    estimates both (TESO; RESO and SESO estimate q' and F only) and an estimate available before
    tau[k] is computed (every design but Tustin, whose x^[k] depends on tau[k]).
    """
    value = check_choice("pd_on", pd_on, PD_SOURCES)
    if value == "estimated" and observer != "teso":
        raise ParameterError(
            f"`pd_on` = 'estimated' feeds the PD with the observer's q^ and q'^; only TESO "
            f"estimates both ({observer.upper()} estimates q' and F, not q): use `pd_on` = "
            "'measured' or `observer` = 'teso'"
        )
    if value == "estimated" and design == "tustin":
        raise ParameterError(
            "`pd_on` = 'estimated' needs x^[k] before tau[k]; Tustin's estimate depends on "
            "tau[k] (an algebraic loop through the PD): use `design` 'current', 'predictive', "
            "'zoh' or 'euler'"
        )
    return value  # type: ignore[return-value]


def estimate_maps(parts: tuple[DiscreteObserver, ...], design: Design) -> tuple[F64, F64]:
    """TESO's estimates at sample k as (E, E_y): x^_i[k] of every channel = E[i] z[k] + E_y[i] y[k].

    ``i`` runs over (q^, q'^, -F^/M); ``z`` is the bank's stacked state (channels in order).
    ZOH and Euler keep the continuous realization's coordinates, the estimates themselves; the
    predictive form's state is the prediction xbar[k], which is its estimate at k; the current form
    corrects it with y[k]: x^[k] = xbar[k] + ell (y[k] - xbar_1[k]) (gains of the design).
    """
    if design == "tustin" or any(p.observer != "teso" for p in parts):
        raise ParameterError("`estimate_maps` takes TESO observers of a design other than Tustin")
    nz = sum(p.sys.nstates for p in parts)
    E = np.zeros((3, len(parts), nz))
    E_y = np.zeros((3, len(parts)))
    off = 0
    for j, p in enumerate(parts):
        E[:, j, off : off + 3] = np.eye(3)
        if design == "current":
            ell = np.array([p.gains[f"ell_{i}"] for i in (1, 2, 3)])
            E[:, j, off] -= ell
            E_y[:, j] = ell
        off += p.sys.nstates
    return E, E_y
