"""The nonlinear closed loop: robot (Eq. 1) or one channel (Sec. 4.2), observer, controller.

Two plants share one engine:

* :func:`simulate` -- the robot of Eq. (1), M q'' + C(theta') q' + d = B(theta) u, with an
  optional unknown disturbance d(t, q, q'); the total disturbance is F = C(theta') q' + d.
* :func:`simulate_channel` -- one channel alone, M_j q_j'' + F_j = tau_j (the *Reading* of Sec. 4.2
  "take the x channel as an example"), with F_j the given signal (``total="given"``, Figs. 6-8) or
  F_j = C_jj q_j' + d_j with d_j the given signal (``total="coupled"``, Fig. 9's d_x).

In both the observer is driven only by what a robot measures (q or q') and the applied tau, and the
control law is tau = M (qd'' - Kp e - Kd e') + F^ (Eqs. 8-11) with the observer's nominal M.

Integration is ``scipy.integrate.solve_ivp`` segment by segment: the union of the reference's and
the disturbance's breakpoints (the square's corners, the hold instants of a sampled disturbance)
splits [0, T], and each segment is integrated with the formulas of its own piece, so corners are
hit exactly rather than smeared by the step-size control. The output grid contains every breakpoint
twice, as the left and the right limit: ``t`` is non-decreasing, and a trapezoid rule over it gives
zero weight to the jump.

A run whose state leaves ``state_bound`` or becomes non-finite, or whose solver fails, raises a
:class:`~omr_freq.errors.SimulationError` carrying the time; no NaN is ever returned.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .controllers import Controller, control_force, make_controller
from .errors import ParameterError, SimulationError, check_choice, check_positive
from .model import coriolis_matrix, input_matrix, input_matrix_inv
from .observers import Observer
from .params import CHANNELS, OBSERVERS, Channel, RobotParams

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "AdditiveDisturbance",
    "FunctionReference",
    "FunctionSignal",
    "Reference",
    "RobotDisturbance",
    "Signal",
    "SimulationResult",
    "simulate",
    "simulate_channel",
]

Array = NDArray[np.float64]

#: solve_ivp methods accepted (explicit ones: the loops here are not stiff at the paper's gains).
METHODS = ("DOP853", "RK45", "RK23", "Radau", "BDF", "LSODA")


# --- protocols ---------------------------------------------------------------------------------


@runtime_checkable
class Reference(Protocol):
    """A reference trajectory qd(t) with its first two derivatives.

    ``__call__(t, piece_time)`` returns ``(qd, qd_dot, qd_ddot)``, each of shape ``(n_ch,)`` for a
    scalar ``t`` or ``(n_ch, N)`` for an array. ``piece_time``, when given, is a time strictly
    inside the current segment: the formulas of that piece are used for every ``t`` (so the end
    point of a segment gets the left limit). ``breakpoints`` lists the times where the formulas
    change.
    """

    breakpoints: tuple[float, ...]

    def __call__(
        self, t: float | Array, piece_time: float | None = None
    ) -> tuple[Array, Array, Array]: ...


@runtime_checkable
class Signal(Protocol):
    """A scalar signal of time (a disturbance), with the same ``piece_time`` convention."""

    breakpoints: tuple[float, ...]

    def __call__(self, t: float | Array, piece_time: float | None = None) -> float | Array: ...

    def derivative(self, t: float | Array, piece_time: float | None = None) -> float | Array: ...


@runtime_checkable
class RobotDisturbance(Protocol):
    """The unknown disturbance d(t, q, q') of Eq. (1), shape ``(3,)`` or ``(3, N)``.

    ``derivative(t, q, q_dot, q_ddot, piece_time)`` is its total time derivative along the
    trajectory (needed for F' in the stability checks).
    """

    breakpoints: tuple[float, ...]

    def __call__(
        self, t: float | Array, q: Array, q_dot: Array, piece_time: float | None = None
    ) -> Array: ...

    def derivative(
        self,
        t: float | Array,
        q: Array,
        q_dot: Array,
        q_ddot: Array,
        piece_time: float | None = None,
    ) -> Array: ...


# --- generic adapters --------------------------------------------------------------------------


def _breakpoints(name: str, values: Sequence[float]) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if not all(math.isfinite(v) for v in out) or list(out) != sorted(set(out)):
        raise ParameterError(
            f"`{name}` must be strictly increasing finite times in s, got {list(values)!r}"
        )
    return out


def _piece_bounds(piece_time: float, breakpoints: tuple[float, ...]) -> tuple[float, float]:
    """The breakpoints enclosing ``piece_time`` (-inf / inf where there is none)."""
    lo = max((b for b in breakpoints if b <= piece_time), default=-math.inf)
    hi = min((b for b in breakpoints if b > piece_time), default=math.inf)
    return lo, hi


def _in_piece(t: float | Array, piece_time: float | None, breakpoints: tuple[float, ...]):
    """Clip ``t`` into the piece of ``piece_time``, its right end one ulp inside.

    Plain functions of t are right-continuous at their breakpoints; the end of a segment (and a
    Runge-Kutta stage that rounding puts an ulp beyond it) needs the left limit.
    """
    if piece_time is None or not breakpoints:
        return t
    lo, hi = _piece_bounds(piece_time, breakpoints)
    out = np.clip(np.asarray(t, dtype=float), lo, np.nextafter(hi, -math.inf))
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class FunctionReference:
    """A :class:`Reference` from three plain functions of a scalar t (each returning ``(n,)``).

    Array times are evaluated point by point; for piecewise references give ``breakpoints`` and
    functions that are smooth between them (the integrator restarts at each breakpoint).
    """

    qd: Callable[[float], ArrayLike]
    qd_dot: Callable[[float], ArrayLike]
    qd_ddot: Callable[[float], ArrayLike]
    breakpoints: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for f in ("qd", "qd_dot", "qd_ddot"):
            if not callable(getattr(self, f)):
                raise ParameterError(f"`{f}` must be a function of t, got {getattr(self, f)!r}")
        object.__setattr__(self, "breakpoints", _breakpoints("breakpoints", self.breakpoints))

    def __call__(
        self, t: float | Array, piece_time: float | None = None
    ) -> tuple[Array, Array, Array]:
        fs = (self.qd, self.qd_dot, self.qd_ddot)
        t = _in_piece(t, piece_time, self.breakpoints)
        if np.ndim(t) == 0:
            return tuple(np.asarray(f(float(t)), dtype=float) for f in fs)  # type: ignore[return-value]
        return tuple(  # type: ignore[return-value]
            np.stack([np.asarray(f(float(ti)), dtype=float) for ti in t], axis=-1) for f in fs
        )


@dataclass(frozen=True)
class FunctionSignal:
    """A :class:`Signal` from a plain function of t; its derivative by a central difference."""

    fn: Callable[[float], float]
    breakpoints: tuple[float, ...] = ()
    step: float = 1e-6

    def __post_init__(self) -> None:
        if not callable(self.fn):
            raise ParameterError(f"`fn` must be a function of t, got {self.fn!r}")
        object.__setattr__(self, "breakpoints", _breakpoints("breakpoints", self.breakpoints))
        check_positive("step", self.step, "s")

    def __call__(self, t: float | Array, piece_time: float | None = None) -> float | Array:
        t = _in_piece(t, piece_time, self.breakpoints)
        if np.ndim(t) == 0:
            return float(self.fn(float(t)))
        return np.array([float(self.fn(float(ti))) for ti in t])

    def derivative(self, t: float | Array, piece_time: float | None = None) -> float | Array:
        if piece_time is not None:
            # Keep both difference points inside the current piece (t + h strictly below the
            # right end, where a right-continuous function already takes the next piece).
            lo, hi = _piece_bounds(piece_time, self.breakpoints)
            t = np.clip(t, lo + self.step, hi - 2.0 * self.step)
        h = self.step
        return (np.asarray(self(np.asarray(t) + h)) - np.asarray(self(np.asarray(t) - h))) / (2 * h)


@dataclass(frozen=True)
class AdditiveDisturbance:
    """d = [s_x(t), s_y(t), s_theta(t)]: one optional :class:`Signal` per channel (None = 0)."""

    x: Signal | None = None
    y: Signal | None = None
    theta: Signal | None = None

    def __post_init__(self) -> None:
        for c in CHANNELS:
            s = getattr(self, c)
            if s is not None and not isinstance(s, Signal):
                raise ParameterError(
                    f"`{c}` must be a Signal (callable with `breakpoints` and `derivative`) or "
                    f"None, got {s!r}"
                )

    @property
    def signals(self) -> tuple[Signal | None, ...]:
        """The three signals in channel order."""
        return (self.x, self.y, self.theta)

    @property
    def breakpoints(self) -> tuple[float, ...]:  # type: ignore[override]
        """Union of the signals' breakpoints."""
        return tuple(sorted({b for s in self.signals if s is not None for b in s.breakpoints}))

    def _each(self, t: float | Array, piece_time: float | None, derivative: bool) -> Array:
        shape = np.shape(t)
        rows = []
        for s in self.signals:
            if s is None:
                rows.append(np.zeros(shape))
            else:
                f = s.derivative if derivative else s
                rows.append(np.broadcast_to(np.asarray(f(t, piece_time), dtype=float), shape))
        return np.stack(rows)

    def __call__(
        self, t: float | Array, q: Array, q_dot: Array, piece_time: float | None = None
    ) -> Array:
        return self._each(t, piece_time, derivative=False)

    def derivative(
        self,
        t: float | Array,
        q: Array,
        q_dot: Array,
        q_ddot: Array,
        piece_time: float | None = None,
    ) -> Array:
        return self._each(t, piece_time, derivative=True)


# --- plants ------------------------------------------------------------------------------------


class _Plant(Protocol):
    channels: tuple[Channel, ...]
    M: Array
    breakpoints: tuple[float, ...]

    def F(self, t: float | Array, q: Array, q_dot: Array, tp: float | None) -> Array: ...

    def F_dot(
        self, t: float | Array, q: Array, q_dot: Array, q_ddot: Array, tp: float | None
    ) -> Array: ...


@dataclass(frozen=True)
class _RobotPlant:
    """Eq. (1) written as M q'' + F = tau with F = C(theta') q' + d (Eq. 2)."""

    params: RobotParams
    disturbance: RobotDisturbance | None
    channels: tuple[Channel, ...] = CHANNELS
    M: Array = field(init=False)
    C0: Array = field(init=False)
    C1: Array = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "M", self.params.M_diag)
        # C(theta') is affine in theta' (model.py): C = C0 + theta' C1, exact and vectorizable.
        c0 = coriolis_matrix(self.params, 0.0)
        object.__setattr__(self, "C0", c0)
        object.__setattr__(self, "C1", coriolis_matrix(self.params, 1.0) - c0)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return () if self.disturbance is None else tuple(self.disturbance.breakpoints)

    def F(self, t: float | Array, q: Array, q_dot: Array, tp: float | None) -> Array:
        out = self.C0 @ q_dot + q_dot[2] * (self.C1 @ q_dot)
        if self.disturbance is not None:
            out = out + self.disturbance(t, q, q_dot, tp)
        return out

    def F_dot(
        self, t: float | Array, q: Array, q_dot: Array, q_ddot: Array, tp: float | None
    ) -> Array:
        # d/dt [C(theta') q'] = C(theta') q'' + theta'' C1 q'.
        out = self.C0 @ q_ddot + q_dot[2] * (self.C1 @ q_ddot) + q_ddot[2] * (self.C1 @ q_dot)
        if self.disturbance is not None:
            out = out + self.disturbance.derivative(t, q, q_dot, q_ddot, tp)
        return out


@dataclass(frozen=True)
class _ChannelPlant:
    """One channel alone: M_j q'' + F = tau, F = signal or C_jj q' + signal."""

    channel: Channel
    M_j: float
    C_jj: float
    signal: Signal | None
    total: Literal["given", "coupled"]

    @property
    def channels(self) -> tuple[Channel, ...]:
        return (self.channel,)

    @property
    def M(self) -> Array:
        return np.array([self.M_j])

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return () if self.signal is None else tuple(self.signal.breakpoints)

    def _s(self, t: float | Array, tp: float | None, derivative: bool) -> Array:
        if self.signal is None:
            return np.zeros((1, *np.shape(t)))
        f = self.signal.derivative if derivative else self.signal
        return np.broadcast_to(np.asarray(f(t, tp), dtype=float), np.shape(t))[None, ...]

    def F(self, t: float | Array, q: Array, q_dot: Array, tp: float | None) -> Array:
        s = self._s(t, tp, derivative=False)
        return s if self.total == "given" else self.C_jj * q_dot + s

    def F_dot(
        self, t: float | Array, q: Array, q_dot: Array, q_ddot: Array, tp: float | None
    ) -> Array:
        s = self._s(t, tp, derivative=True)
        return s if self.total == "given" else self.C_jj * q_ddot + s


# --- result ------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """One closed-loop run, sampled on a fine grid; all arrays read-only, shape ``(N, n_ch)``.

    Attributes
    ----------
    t
        Times in s, shape ``(N,)``, non-decreasing; each breakpoint appears twice (left and right
        limit).
    channels
        ``("x", "y", "theta")`` for the robot, one channel for :func:`simulate_channel`.
    q, q_dot, q_ddot
        Posture, velocity, acceleration (m, rad; per s; per s^2).
    qd, qd_dot, qd_ddot
        Reference and its derivatives.
    e, e_dot
        Tracking error q - qd and its derivative.
    F, F_dot
        True total disturbance (C q' + d, or the channel's F) and its time derivative.
    F_hat
        The observer's estimate F^.
    tau
        Generalized force applied (N, N, N m).
    u
        Wheel voltages in V, ``(N, 3)``; ``None`` for a single channel (no wheels).
    Kp, Kd
        Controller gains in use.
    z
        Observer realization states, ``(N, n_states)``.
    observer, controller
        What ran.
    breakpoints
        Segment boundaries in (0, T) where the integration restarted.
    label
        Free text (a scenario name).
    n_evaluations
        Right-hand-side evaluations used by the solver.
    """

    t: Array
    channels: tuple[Channel, ...]
    q: Array
    q_dot: Array
    q_ddot: Array
    qd: Array
    qd_dot: Array
    qd_ddot: Array
    e: Array
    e_dot: Array
    F: Array
    F_dot: Array
    F_hat: Array
    tau: Array
    u: Array | None
    Kp: Array
    Kd: Array
    z: Array
    observer: Observer
    controller: Controller
    breakpoints: tuple[float, ...] = ()
    label: str = ""
    n_evaluations: int = 0

    def __post_init__(self) -> None:
        n, nc = self.t.shape[0], len(self.channels)
        for f in (
            "q", "q_dot", "q_ddot", "qd", "qd_dot", "qd_ddot", "e", "e_dot",
            "F", "F_dot", "F_hat", "tau", "Kp", "Kd",
        ):  # fmt: skip
            a = getattr(self, f)
            if a.shape != (n, nc):
                raise ParameterError(f"`{f}` must have shape {(n, nc)}, got {a.shape}")
        if self.u is not None and self.u.shape != (n, 3):
            raise ParameterError(f"`u` must have shape {(n, 3)}, got {self.u.shape}")
        if self.z.shape != (n, self.observer.n_states):
            raise ParameterError(f"`z` must have shape {(n, self.observer.n_states)}")
        if np.any(np.diff(self.t) < 0):
            raise ParameterError("`t` must be non-decreasing")
        for a in (self.t, self.q, self.z):
            a.setflags(write=False)
        for f in ("q_dot", "q_ddot", "qd", "qd_dot", "qd_ddot", "e", "e_dot", "F", "F_dot"):
            getattr(self, f).setflags(write=False)
        for a in (self.F_hat, self.tau, self.Kp, self.Kd, self.u):
            if a is not None:
                a.setflags(write=False)

    @property
    def e_f(self) -> Array:
        """Disturbance estimation error e_f = F^ - F (N or N m), ``(N, n_ch)``."""
        return self.F_hat - self.F

    @property
    def duration(self) -> float:
        """Final time in s."""
        return float(self.t[-1])

    @property
    def x_tilde(self) -> Array:
        """Estimation errors of the paper's observer states, ``(order, N, n_ch)``.

        TESO: (q - x^01, q' - x^02, -F/M - x^03); RESO, SESO: (q' - x^1, -F/M - x^2).
        """
        err = self.observer.estimation_errors(self.z.T, self.q.T, self.q_dot.T, self.F.T)
        return np.transpose(err, (0, 2, 1))

    def index(self, channel: Channel) -> int:
        """Column of ``channel`` in the arrays."""
        check_choice("channel", channel, self.channels)
        return self.channels.index(channel)

    def plot(self, channel: Channel | None = None) -> Figure:
        """Tracking error, disturbance and estimate, gains and input of the run.

        Parameters
        ----------
        channel
            One channel only (default: all of them).

        Returns
        -------
        matplotlib.figure.Figure
            Four stacked axes; matplotlib is imported here, not by the module.
        """
        from matplotlib.figure import Figure

        cols = range(len(self.channels)) if channel is None else [self.index(channel)]
        fig = Figure(figsize=(7.0, 8.0), layout="constrained")
        axes = fig.subplots(4, 1, sharex=True)
        for j in cols:
            c = self.channels[j]
            axes[0].plot(self.t, self.e[:, j], label=f"e_{c}")
            axes[1].plot(self.t, self.F[:, j], label=f"F_{c}")
            axes[1].plot(self.t, self.F_hat[:, j], "--", label=f"F^_{c}")
            axes[2].plot(self.t, self.Kp[:, j], label=f"kp_{c}")
            axes[2].plot(self.t, self.Kd[:, j], ":", label=f"kd_{c}")
        if self.u is not None:
            for i in range(3):
                axes[3].plot(self.t, self.u[:, i], label=f"u_{i + 1}")
            axes[3].set_ylabel("u [V]")
        else:
            for j in cols:
                axes[3].plot(self.t, self.tau[:, j], label=f"tau_{self.channels[j]}")
            axes[3].set_ylabel("tau")
        axes[0].set_ylabel("e")
        axes[1].set_ylabel("F, F^")
        axes[2].set_ylabel("gains")
        axes[3].set_xlabel("t [s]")
        for ax in axes:
            ax.legend(fontsize="small", ncols=3)
            ax.grid(True, alpha=0.3)
        fig.suptitle(
            f"{self.label or 'simulation'}: {self.observer.name.upper()} + "
            f"{self.controller.name.upper()}"
        )
        return fig


# --- the engine --------------------------------------------------------------------------------


def _vector(name: str, value: ArrayLike, n: int, unit: str) -> Array:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"`{name}` must be {n} numbers in {unit}, got {value!r}") from None
    if arr.shape != (n,):
        raise ParameterError(
            f"`{name}` must have shape ({n},) (one value per channel, in {unit}), got shape "
            f"{arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"`{name}` must be finite, got {arr.tolist()}")
    return arr


def _observer(observer: Observer | str, channels: tuple[Channel, ...], params: RobotParams):
    if isinstance(observer, str):
        check_choice("observer", observer, OBSERVERS)
        return Observer(observer, params=params, channels=channels)
    if not isinstance(observer, Observer):
        raise ParameterError(
            f"`observer` must be an Observer or one of {', '.join(map(repr, OBSERVERS))}, got "
            f"{observer!r}"
        )
    if observer.channels != channels:
        raise ParameterError(
            f"`observer` observes channels {observer.channels}, the plant has {channels}; build it "
            f"with `Observer(..., channels={channels!r})`"
        )
    return observer


def _grid(a: float, b: float, dt: float) -> Array:
    n = max(1, math.ceil((b - a) / dt - 1e-9))
    return np.linspace(a, b, n + 1)


def _run(
    plant: _Plant,
    observer: Observer,
    controller: Controller,
    reference: Reference,
    duration: float,
    q0: Array,
    q_dot0: Array,
    *,
    params: RobotParams | None,
    u_limit: float | None,
    rtol: float,
    atol: float,
    method: str,
    dt_output: float,
    state_bound: float,
    max_evaluations: int,
    label: str,
) -> SimulationResult:
    nc = len(plant.channels)
    M_nominal = observer.M  # the controller uses the observer's model of M
    M_true = plant.M
    mats = observer.matrices
    A, B_y, B_tau, C, D_y = mats["A"], mats["B_y"], mats["B_tau"], mats["C"], mats["D_y"]
    teso = observer.measured_label == "q"

    if u_limit is not None:
        # B(theta) and B^-1(theta) are affine in (cos theta, sin theta, 1); see _affine_in_angle.
        Bc, Bs, B0 = _affine_in_angle(input_matrix, params)
        Ic, Is, I0 = _affine_in_angle(input_matrix_inv, params)

    def saturate(tau: Array, theta: Array | float) -> Array:
        c, s = np.cos(theta), np.sin(theta)
        if np.ndim(theta) == 0:
            u = (c * Ic + s * Is + I0) @ tau
            return (c * Bc + s * Bs + B0) @ np.clip(u, -u_limit, u_limit)
        u = np.einsum("ijn,jn->in", c * Ic[..., None] + s * Is[..., None] + I0[..., None], tau)
        u = np.clip(u, -u_limit, u_limit)
        return np.einsum("ijn,jn->in", c * Bc[..., None] + s * Bs[..., None] + B0[..., None], u)

    count = [0]

    def rhs(t: float, s: Array, tp: float) -> Array:
        count[0] += 1
        if count[0] > max_evaluations:
            raise SimulationError(
                f"more than `max_evaluations` = {max_evaluations} right-hand-side evaluations: "
                f"the loop is too stiff for `method` = {method!r} at `rtol` = {rtol:g} (absurd "
                "gains?); use a stiff method ('Radau', 'BDF') or raise the limit",
                t,
            )
        if not np.abs(s).max() < state_bound:  # also catches NaN
            bad = "non-finite" if not np.all(np.isfinite(s)) else f"beyond {state_bound:g}"
            raise SimulationError(
                f"the closed loop diverged: state {bad} (max |state| = {np.abs(s).max():.3g}); "
                "check the gains and the observer bandwidth",
                t,
            )
        q = s[:nc]
        v = s[nc : 2 * nc]
        z = s[2 * nc :]
        y = q if teso else v
        F_hat = C @ z + D_y * y
        qd, qd_dot, qd_ddot = reference(t, tp)
        tau, _, _ = control_force(controller, M_nominal, q - qd, v - qd_dot, qd_ddot, F_hat)
        if u_limit is not None:
            tau = saturate(tau, q[2])
        acc = (tau - plant.F(t, q, v, tp)) / M_true
        return np.concatenate([v, acc, A @ z + B_y @ y + B_tau @ tau])

    # Initial observer state from the initial estimates and the first measurement.
    z0 = observer.initial_state(q0 if teso else q_dot0)
    x = np.concatenate([q0, q_dot0, z0])
    bps = sorted({b for b in (*reference.breakpoints, *plant.breakpoints) if 0.0 < b < duration})
    edges = [0.0, *bps, duration]
    # Imported here: scipy.integrate costs 0.1 s of import, which the compiled engine's users
    # (who import this module for its types and references) need not pay.
    from scipy.integrate import solve_ivp

    ts, xs, tps = [], [], []
    for a, b in itertools.pairwise(edges):
        tp = 0.5 * (a + b)
        grid = _grid(a, b, dt_output)
        try:
            sol = solve_ivp(
                rhs, (a, b), x, method=method, t_eval=grid, rtol=rtol, atol=atol, args=(tp,)
            )
        except FloatingPointError as exc:  # numpy errors set to raise by a caller
            raise SimulationError(f"floating-point error in the right-hand side: {exc}", a) from exc
        if sol.status != 0 or sol.y.shape[1] != grid.size:
            t_fail = float(sol.t[-1]) if sol.t.size else a
            raise SimulationError(f"solver {method} failed: {sol.message}", t_fail)
        if not np.all(np.isfinite(sol.y)) or np.abs(sol.y).max() >= state_bound:
            raise SimulationError("the closed loop diverged between output points", b)
        ts.append(sol.t)
        xs.append(sol.y)
        tps.append(tp)
        x = sol.y[:, -1].copy()

    # Outputs, vectorized per segment with that segment's formulas.
    out: dict[str, list[Array]] = {k: [] for k in _OUTPUTS}
    for t, X, tp in zip(ts, xs, tps, strict=True):
        q, v, z = X[:nc], X[nc : 2 * nc], X[2 * nc :]
        y = q if teso else v
        F_hat = C @ z + D_y[:, None] * y
        qd, qd_dot, qd_ddot = (
            np.broadcast_to(np.asarray(a, dtype=float), (nc, t.size)) for a in reference(t, tp)
        )
        e, e_dot = q - qd, v - qd_dot
        tau, kp, kd = control_force(controller, M_nominal, e, e_dot, qd_ddot, F_hat)
        if u_limit is not None:
            tau = saturate(tau, q[2])
        F = plant.F(t, q, v, tp)
        acc = (tau - F) / M_true[:, None]
        F_dot = plant.F_dot(t, q, v, acc, tp)
        for k, val in zip(
            _OUTPUTS,
            (q, v, acc, qd, qd_dot, qd_ddot, e, e_dot, F, F_dot, F_hat, tau, kp, kd, z),
            strict=True,
        ):
            out[k].append(np.asarray(val, dtype=float))
    arrays = {k: np.ascontiguousarray(np.concatenate(v, axis=1).T) for k, v in out.items()}
    t_all = np.concatenate(ts)
    u = None
    if params is not None:
        Ic, Is, I0 = _affine_in_angle(input_matrix_inv, params)
        theta = arrays["q"][:, 2]
        c, s = np.cos(theta)[:, None, None], np.sin(theta)[:, None, None]
        u = np.einsum("nij,nj->ni", c * Ic + s * Is + I0, arrays["tau"])
        if u_limit is not None:
            u = np.clip(u, -u_limit, u_limit)
    for k, a in arrays.items():
        if not np.all(np.isfinite(a)):
            bad = int(np.argmax(~np.all(np.isfinite(a), axis=1)))
            raise SimulationError(f"output `{k}` is not finite", float(t_all[bad]))
    return SimulationResult(
        t=t_all,
        channels=plant.channels,
        **{k: arrays[k] for k in _OUTPUTS if k != "z"},
        u=u,
        z=arrays["z"],
        observer=observer,
        controller=controller,
        breakpoints=tuple(bps),
        label=label,
        n_evaluations=count[0],
    )


_OUTPUTS = (
    "q", "q_dot", "q_ddot", "qd", "qd_dot", "qd_ddot", "e", "e_dot",
    "F", "F_dot", "F_hat", "tau", "Kp", "Kd", "z",
)  # fmt: skip


def _affine_in_angle(
    fn: Callable[[RobotParams, float], Array], params: RobotParams | None
) -> tuple[Array, Array, Array]:
    """(Mc, Ms, M0) with fn(theta) = cos(theta) Mc + sin(theta) Ms + M0.

    B(theta) and B(theta)^-1 of model.py are affine in (cos theta, sin theta, 1); reading the three
    matrices off model.py keeps one definition and vectorizes over time (tested against model.py).
    """
    p = params or RobotParams()
    f0, fpi, fhalf = fn(p, 0.0), fn(p, math.pi), fn(p, math.pi / 2)
    M0 = 0.5 * (f0 + fpi)
    return 0.5 * (f0 - fpi), fhalf - M0, M0


def _common_checks(
    duration: object,
    rtol: object,
    atol: object,
    method: object,
    dt_output: object,
    state_bound: object,
    max_evaluations: object,
    u_limit: object,
    reference: object,
    controller: Controller | str,
) -> tuple[float, Controller]:
    T = check_positive("duration", duration, "s")
    check_positive("rtol", rtol)
    check_positive("atol", atol)
    check_choice("method", method, METHODS)
    dt = check_positive("dt_output", dt_output, "s")
    if dt > T:
        raise ParameterError(
            f"`dt_output` = {dt:g} s must not exceed `duration` = {T:g} s; choose a finer grid"
        )
    check_positive("state_bound", state_bound)
    if isinstance(max_evaluations, bool) or not isinstance(max_evaluations, int | np.integer):
        raise ParameterError(
            f"`max_evaluations` must be a positive integer, got {max_evaluations!r}"
        )
    if max_evaluations <= 0:
        raise ParameterError(f"`max_evaluations` must be a positive integer, got {max_evaluations}")
    if u_limit is not None:
        check_positive("u_limit", u_limit, "V")
    if not isinstance(reference, Reference):
        raise ParameterError(
            "`reference` must be a Reference: callable (t, piece_time) -> (qd, qd_dot, qd_ddot) "
            f"with a `breakpoints` tuple, got {reference!r}; wrap plain functions with "
            "FunctionReference"
        )
    return T, make_controller(controller)


def _check_reference_shape(reference: Reference, n: int) -> None:
    try:
        vals = reference(0.0, None)
    except Exception as exc:
        raise ParameterError(f"`reference` failed at t = 0: {exc}") from exc
    for name, v in zip(("qd", "qd_dot", "qd_ddot"), vals, strict=True):
        if np.shape(v) != (n,):
            raise ParameterError(
                f"`reference` must give {name} with shape ({n},) for a scalar t, got {np.shape(v)}"
            )


def simulate(
    observer: Observer | str,
    controller: Controller | str,
    reference: Reference,
    *,
    duration: float,
    q0: ArrayLike = (0.0, 0.0, 0.0),
    q_dot0: ArrayLike = (0.0, 0.0, 0.0),
    disturbance: RobotDisturbance | None = None,
    robot: RobotParams | None = None,
    u_limit: float | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-10,
    method: str = "DOP853",
    dt_output: float = 1e-3,
    state_bound: float = 1e6,
    max_evaluations: int = 2_000_000,
    label: str = "",
) -> SimulationResult:
    """Simulate the robot of Eq. (1) in closed loop with an observer and a controller.

    Parameters
    ----------
    observer
        An :class:`~omr_freq.observers.Observer` of the three channels (its ``params`` are the
        controller's nominal model and its initial estimates the observer's), or a name
        (``"teso"``, ``"reso"``, ``"seso"``) for one with ``wo = 5`` and zero initial estimates.
    controller
        An ``LPD`` / ``NPD`` instance or a name accepted by
        :func:`~omr_freq.controllers.make_controller`.
    reference
        qd(t), qd'(t), qd''(t) (:class:`Reference`).
    duration
        Final time T in s.
    q0, q_dot0
        Initial posture [x, y, theta] (m, m, rad) and velocity.
    disturbance
        Unknown disturbance d(t, q, q') of Eq. (1) (:class:`RobotDisturbance`), zero if None.
    robot
        The simulated robot's parameters (default: the observer's, i.e. a perfect model).
    u_limit
        Saturate each wheel voltage to +-``u_limit`` V (rated 24 V); None: no saturation, as in
        the paper's analysis.
    rtol, atol, method
        ``solve_ivp`` settings.
    dt_output
        Output grid step in s (each segment is gridded separately, ends included).
    state_bound
        Largest |state| accepted before the run is declared diverged.
    max_evaluations
        Right-hand-side evaluations allowed before the run is declared failed.
    label
        Stored in the result.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ParameterError
        Bad input (names the argument, its value and the fix).
    SimulationError
        Divergence, non-finite state or solver failure, with the time.
    """
    obs_params = observer.params if isinstance(observer, Observer) else (robot or RobotParams())
    robot = robot or obs_params
    if not isinstance(robot, RobotParams):
        raise ParameterError(f"`robot` must be a RobotParams, got {robot!r}")
    obs = _observer(observer, CHANNELS, robot)
    T, ctrl = _common_checks(
        duration, rtol, atol, method, dt_output, state_bound, max_evaluations, u_limit,
        reference, controller,
    )  # fmt: skip
    _check_reference_shape(reference, 3)
    if disturbance is not None and not isinstance(disturbance, RobotDisturbance):
        raise ParameterError(
            "`disturbance` must be a RobotDisturbance (callable (t, q, q_dot, piece_time) with "
            f"`breakpoints` and `derivative`), got {disturbance!r}; see AdditiveDisturbance"
        )
    plant = _RobotPlant(robot, disturbance)
    return _run(
        plant, obs, ctrl, reference, T,
        _vector("q0", q0, 3, "m, m, rad"), _vector("q_dot0", q_dot0, 3, "m/s, m/s, rad/s"),
        params=robot, u_limit=u_limit, rtol=rtol, atol=atol, method=method,
        dt_output=float(dt_output), state_bound=float(state_bound),
        max_evaluations=int(max_evaluations), label=label,
    )  # fmt: skip


def simulate_channel(
    observer: Observer | str,
    controller: Controller | str,
    reference: Reference,
    *,
    duration: float,
    disturbance: Signal | None,
    total: Literal["given", "coupled"] = "given",
    channel: Channel = "x",
    x0: float = 0.0,
    x_dot0: float = 0.0,
    robot: RobotParams | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-10,
    method: str = "DOP853",
    dt_output: float = 1e-3,
    state_bound: float = 1e6,
    max_evaluations: int = 2_000_000,
    label: str = "",
) -> SimulationResult:
    """Simulate one channel alone: M_j q_j'' + F_j = tau_j (Sec. 4.2, x channel by default).

    Parameters
    ----------
    observer
        An Observer with ``channels=(channel,)``, or a name.
    controller, reference, duration, rtol, atol, method, dt_output, state_bound,
    max_evaluations, label
        As in :func:`simulate` (the reference gives shape ``(1,)`` arrays).
    disturbance
        The given signal (:class:`Signal`), or None for zero.
    total
        ``"given"``: F_j is the signal (Figs. 6-8, "f_x = 10 N"). ``"coupled"``: F_j = C_jj q_j' +
        signal, the signal being the unknown part d_j (Fig. 9's d_x), C_jj the diagonal entry of
        C(0) (1.5 p1 for x and y).
    channel
        ``"x"``, ``"y"`` or ``"theta"``.
    x0, x_dot0
        Initial position and velocity of the channel.
    robot
        Parameters for M_j and C_jj (default: the observer's).
    """
    check_choice("channel", channel, CHANNELS)
    check_choice("total", total, ("given", "coupled"))
    obs_params = observer.params if isinstance(observer, Observer) else (robot or RobotParams())
    robot = robot or obs_params
    if not isinstance(robot, RobotParams):
        raise ParameterError(f"`robot` must be a RobotParams, got {robot!r}")
    obs = _observer(observer, (channel,), robot)
    T, ctrl = _common_checks(
        duration, rtol, atol, method, dt_output, state_bound, max_evaluations, None,
        reference, controller,
    )  # fmt: skip
    _check_reference_shape(reference, 1)
    if disturbance is not None and not isinstance(disturbance, Signal):
        raise ParameterError(
            "`disturbance` must be a Signal (callable (t, piece_time) with `breakpoints` and "
            f"`derivative`) or None, got {disturbance!r}; wrap a function with FunctionSignal"
        )
    j = CHANNELS.index(channel)
    plant = _ChannelPlant(
        channel, float(robot.M_diag[j]), float(coriolis_matrix(robot, 0.0)[j, j]), disturbance,
        total,
    )  # fmt: skip
    return _run(
        plant, obs, ctrl, reference, T,
        _vector("x0", [x0], 1, "m or rad"), _vector("x_dot0", [x_dot0], 1, "m/s or rad/s"),
        params=None, u_limit=None, rtol=rtol, atol=atol, method=method,
        dt_output=float(dt_output), state_bound=float(state_bound),
        max_evaluations=int(max_evaluations), label=label,
    )  # fmt: skip
