"""The sampled-data closed loop: the continuous robot, a discrete observer and controller at Ts.

python-control cannot interconnect a continuous plant with a discrete observer (STYLE.md), so the
loop is written here. At each sample instant t_k = k Ts, in this order:

1. the posture (and the velocity, or its filtered estimate) is measured, with the pre-sampled noise
   of :class:`~omr_freq.actuation.Sensors`;
2. the discrete observer (:func:`omr_freq.discrete.discrete_observer`, any design, one per channel)
   gives F^[k] from its state and the measurement y[k] (q for TESO, q' for RESO and SESO);
3. the control law (8)-(11) of :mod:`omr_freq.controllers` gives
   tau[k] = M (qd'' - Kp e - Kd e') + F^[k] with e = q_m - qd from the measured signals and the
   reference at t_k, and the wheel voltages u[k] = B(theta_m)^-1 tau[k] with the nominal B and the
   measured heading; they are clipped to +-u_limit;
4. the observer is updated with y[k] and the force it is told (the clipped command, or the delayed
   one: :class:`~omr_freq.actuation.Actuators`);
5. the plant integrates from t_k to t_(k+1) with the voltages held (zero-order hold on u, not on
   tau: B(theta) turns with the robot inside the interval), the voltages being those computed d
   samples earlier (zero before the first command arrives).

The robot between samples is Eq. (1) of the true robot (nominal parameters with
:class:`~omr_freq.actuation.ModelMismatch`), with the wheel friction of
:class:`~omr_freq.actuation.WheelFriction` and an optional additive disturbance; or the single
channel of Sec. 4.2, M_j q'' + F = tau with F the given signal (or C_jj q' + signal). It is
integrated by a compiled DOP853 (Dormand-Prince 8(5,3) with scipy's coefficients, error norm and
step control) restarted at every sample instant and at every breakpoint of the disturbance, so
nothing is smeared across a jump. The reference enters only at the samples (a controller cannot
see it between them), so the square's corners need no special treatment: at Ts dividing 10 s they
fall on samples, otherwise the next sample sees them.

Tustin observers have a direct tau feedthrough: with ``algebraic="solve"`` the scalar loop
tau = base + C x + D_y y + D_tau tau is solved per channel (exact without saturation; the observer
is then updated with the clipped force); with ``"delay"`` the feedthrough uses the previous
sample's force.

A state beyond ``state_bound`` or non-finite, or an integrator that cannot reach the next sample,
raises :class:`~omr_freq.errors.SimulationError` with the time and the cause.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Literal

import control as ct
import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate._ivp import dop853_coefficients as _dop
from scipy.linalg import block_diag

from . import metrics
from .actuation import Actuators, ModelMismatch, Sensors, WheelFriction
from .controllers import LPD, Controller, make_controller
from .discrete import (
    DESIGNS,
    Design,
    DiscreteObserver,
    channel_plant,
    check_Ts,
    discrete_observer,
)
from .errors import (
    ParameterError,
    SimulationError,
    UnstableLoopError,
    check_choice,
    check_positive,
)
from .lti import observer_ss
from .model import coriolis_matrix, input_matrix, input_matrix_inv
from .observers import Observer
from .params import CHANNELS, OBSERVERS, Channel, RobotParams
from .scenarios import SCENARIO_NAMES, Ramp, Scenario, Sine, scenario
from .simulate import AdditiveDisturbance, Reference, Signal
from .symbolic import derive

__all__ = [
    "PD_SOURCES",
    "ChannelLoopStability",
    "LoopStability",
    "PdSource",
    "SampledResult",
    "check_pd_on",
    "estimate_maps",
    "largest_stable_Ts",
    "plant_forces",
    "run_sampled",
    "sampled_loop_stability",
    "simulate_sampled",
    "simulate_sampled_channel",
    "unstable_loop_error",
]

Array = NDArray[np.float64]

# --- DOP853, compiled ----------------------------------------------------------------------------

_NS = int(_dop.N_STAGES)
_RK_A = np.ascontiguousarray(_dop.A[:_NS, :_NS], dtype=np.float64)
_RK_B = np.ascontiguousarray(_dop.B, dtype=np.float64)
_RK_C = np.ascontiguousarray(_dop.C[:_NS], dtype=np.float64)
_RK_E3 = np.ascontiguousarray(_dop.E3, dtype=np.float64)
_RK_E5 = np.ascontiguousarray(_dop.E5, dtype=np.float64)
_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0  # as scipy's rk.py
_ERR_EXP = -1.0 / 8.0  # -1 / (error estimator order 7 + 1)
_OK, _DIVERGED, _BUDGET, _UNDERFLOW = 0, 1, 2, 3

# Layout of the packed plant vector P.
_P_MODE = 0  # 1: robot (6 states), 0: channel (2 states)
# robot
_P_FRIC, _P_VEPS, _P_M, _P_C0, _P_C1, _P_BC, _P_BS, _P_B0, _P_P2, _P_FC, _P_BV = (
    1, 2, 3, 6, 15, 24, 33, 42, 51, 52, 55,
)  # fmt: skip
_P_ROBOT_SIZE = 58
# channel
_P_COUPLED, _P_MJ, _P_CJJ = 1, 2, 3
_P_CHANNEL_SIZE = 4
# Disturbance row per channel: offset + slope t + amp sin(omega t + phase) + const.
_DW = 6


@nb.njit(cache=True, error_model="numpy")
def _forces(t, x, P, dist, u, tau, F):
    """Applied generalized force tau = B(theta) u and total disturbance F = C q' + d into arrays.

    Robot: F = C(theta') q' + d_friction + d_external; channel: F = signal (+ C_jj q').
    """
    if P[_P_MODE] == 1.0:
        th = x[2]
        c = math.cos(th)
        s = math.sin(th)
        B = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                m = 3 * i + j
                B[i, j] = c * P[_P_BC + m] + s * P[_P_BS + m] + P[_P_B0 + m]
        for i in range(3):
            acc_t = 0.0
            acc_c = 0.0
            for j in range(3):
                acc_t += B[i, j] * u[j]
                acc_c += (P[_P_C0 + 3 * i + j] + x[5] * P[_P_C1 + 3 * i + j]) * x[3 + j]
            o = i * _DW
            ext = dist[o] + dist[o + 1] * t + dist[o + 5]
            if dist[o + 2] != 0.0:
                ext += dist[o + 2] * math.sin(dist[o + 3] * t + dist[o + 4])
            tau[i] = acc_t
            F[i] = acc_c + ext
        if P[_P_FRIC] != 0.0:
            p2 = P[_P_P2]
            veps = P[_P_VEPS]
            for w in range(3):
                vw = (B[0, w] * x[3] + B[1, w] * x[4] + B[2, w] * x[5]) / p2
                g = P[_P_FC + w] * math.tanh(vw / veps) + P[_P_BV + w] * vw
                for i in range(3):
                    F[i] += B[i, w] / p2 * g  # d = -J^T f = J^T (Fc tanh + b v)
    else:
        ext = dist[0] + dist[1] * t + dist[5]
        if dist[2] != 0.0:
            ext += dist[2] * math.sin(dist[3] * t + dist[4])
        tau[0] = u[0]
        F[0] = ext + P[_P_COUPLED] * P[_P_CJJ] * x[1]


@nb.njit(cache=True, error_model="numpy")
def _rhs(t, x, P, dist, u, out):
    nc = x.size // 2
    tau = np.empty(nc)
    F = np.empty(nc)
    _forces(t, x, P, dist, u, tau, F)
    for i in range(nc):
        out[i] = x[nc + i]
        M = P[_P_M + i] if P[_P_MODE] == 1.0 else P[_P_MJ]
        out[nc + i] = (tau[i] - F[i]) / M


@nb.njit(cache=True, error_model="numpy")
def _integrate(x0, t0, t1, h0, P, dist, u, rtol, atol, bound, max_steps):
    """DOP853 from t0 to t1 (u held); returns (x, h_next, status, steps, t_reached)."""
    n = x0.size
    K = np.empty((_NS + 1, n))
    y = x0.copy()
    f = np.empty(n)
    ytmp = np.empty(n)
    ynew = np.empty(n)
    fnew = np.empty(n)
    _rhs(t0, y, P, dist, u, f)
    t = t0
    span = t1 - t0
    h = span if h0 <= 0.0 or h0 > span else h0
    h_next = h
    rejected = False
    steps = 0
    while t < t1:
        if steps >= max_steps:
            return y, h, _BUDGET, steps, t
        if h < 10.0 * np.finfo(np.float64).eps * max(abs(t), 1.0):
            return y, h, _UNDERFLOW, steps, t
        last = t + h >= t1
        hu = t1 - t if last else h
        for i in range(n):
            K[0, i] = f[i]
        for s in range(1, _NS):
            for i in range(n):
                acc = 0.0
                for m in range(s):
                    acc += _RK_A[s, m] * K[m, i]
                ytmp[i] = y[i] + hu * acc
            _rhs(t + _RK_C[s] * hu, ytmp, P, dist, u, K[s])
        for i in range(n):
            acc = 0.0
            for m in range(_NS):
                acc += _RK_B[m] * K[m, i]
            ynew[i] = y[i] + hu * acc
        _rhs(t + hu, ynew, P, dist, u, fnew)
        for i in range(n):
            K[_NS, i] = fnew[i]
        e5 = 0.0
        e3 = 0.0
        for i in range(n):
            sc = atol + rtol * max(abs(y[i]), abs(ynew[i]))
            a5 = 0.0
            a3 = 0.0
            for m in range(_NS + 1):
                a5 += K[m, i] * _RK_E5[m]
                a3 += K[m, i] * _RK_E3[m]
            e5 += (a5 / sc) ** 2
            e3 += (a3 / sc) ** 2
        if e5 == 0.0 and e3 == 0.0:
            en = 0.0
        else:
            en = hu * e5 / math.sqrt((e5 + 0.01 * e3) * n)
        if en < 1.0:  # False for NaN: rejected, the step shrinks
            factor = _MAX_FACTOR if en == 0.0 else min(_MAX_FACTOR, _SAFETY * en**_ERR_EXP)
            if rejected:
                factor = min(1.0, factor)
            t = t1 if last else t + hu
            big = 0.0
            for i in range(n):
                y[i] = ynew[i]
                f[i] = fnew[i]
                a = abs(y[i])
                if not a < bound:  # also NaN
                    big = math.inf
            steps += 1
            if big != 0.0:
                return y, h, _DIVERGED, steps, t
            # A last step cut short by t1 says nothing against the step size already proposed.
            h_next = h if (last and hu < h) else hu * factor
            h = hu * factor
            rejected = False
        else:
            h = hu * max(_MIN_FACTOR, _SAFETY * en**_ERR_EXP) if en == en else hu * _MIN_FACTOR
            rejected = True
    return y, h_next, _OK, steps, t


@nb.njit(cache=True, error_model="numpy")
def _forces_py(t, x, P, dist, u):
    nc = x.size // 2
    tau = np.empty(nc)
    F = np.empty(nc)
    _forces(t, x, P, dist, u, tau, F)
    return tau, F


# --- plant packing -------------------------------------------------------------------------------


def _affine_in_angle(fn: Callable[[RobotParams, float], Array], p: RobotParams):
    """(Mc, Ms, M0) with fn(theta) = cos(theta) Mc + sin(theta) Ms + M0 (B and B^-1 of model.py)."""
    f0, fpi, fhalf = fn(p, 0.0), fn(p, math.pi), fn(p, math.pi / 2)
    M0 = 0.5 * (f0 + fpi)
    return 0.5 * (f0 - fpi), fhalf - M0, M0


def _pack_robot(plant: RobotParams, friction: WheelFriction) -> Array:
    P = np.zeros(_P_ROBOT_SIZE)
    P[_P_MODE] = 1.0
    P[_P_FRIC] = 1.0 if friction.active else 0.0
    P[_P_VEPS] = friction.v_eps_m_s
    P[_P_M : _P_M + 3] = plant.M_diag
    c0 = coriolis_matrix(plant, 0.0)
    P[_P_C0 : _P_C0 + 9] = c0.ravel()
    P[_P_C1 : _P_C1 + 9] = (coriolis_matrix(plant, 1.0) - c0).ravel()
    Bc, Bs, B0 = _affine_in_angle(input_matrix, plant)
    P[_P_BC : _P_BC + 9], P[_P_BS : _P_BS + 9], P[_P_B0 : _P_B0 + 9] = (
        Bc.ravel(),
        Bs.ravel(),
        B0.ravel(),
    )
    P[_P_P2] = plant.p2
    P[_P_FC : _P_FC + 3] = friction.coulomb_n
    P[_P_BV : _P_BV + 3] = friction.viscous_n_s_m
    return P


def _pack_channel(plant: RobotParams, channel: Channel, coupled: bool) -> Array:
    j = CHANNELS.index(channel)
    P = np.zeros(_P_CHANNEL_SIZE)
    P[_P_COUPLED] = 1.0 if coupled else 0.0
    P[_P_MJ] = plant.M_diag[j]
    P[_P_CJJ] = coriolis_matrix(plant, 0.0)[j, j]
    return P


def plant_forces(
    plant: RobotParams,
    q: ArrayLike,
    q_dot: ArrayLike,
    u: ArrayLike,
    friction: WheelFriction | None = None,
) -> tuple[Array, Array]:
    """(tau, F) of the compiled robot model at one state: tau = B(theta) u, F = C(theta') q' + d.

    The face of the compiled right-hand side that the tests hold against :mod:`omr_freq.model`
    and :func:`omr_freq.actuation.friction_disturbance`.
    """
    P = _pack_robot(plant, friction or WheelFriction())
    x = np.concatenate([np.asarray(q, dtype=float), np.asarray(q_dot, dtype=float)])
    tau, F = _forces_py(0.0, x, P, np.zeros(3 * _DW), np.asarray(u, dtype=float))
    return tau, F


def _signal_rows(signals: tuple[Signal | None, ...], edges: Array) -> Array:
    """Per piece between ``edges`` and channel: [offset, slope, amp, omega, phase, const].

    Sine and Ramp are read off their fields; any other signal must be constant in each piece
    (Step, HeldGaussian) and is read at the piece midpoints. Checked at two more points per piece.
    """
    nseg = edges.size - 1
    tab = np.zeros((nseg, len(signals), _DW))
    mid = 0.5 * (edges[:-1] + edges[1:])
    width = np.diff(edges)
    for j, sig in enumerate(signals):
        if sig is None:
            continue
        if isinstance(sig, Sine):
            tab[:, j, :5] = (sig.offset, 0.0, sig.amplitude, sig.omega, sig.phase)
        elif isinstance(sig, Ramp):
            tab[:, j, :2] = (sig.offset, sig.slope)
        else:
            tab[:, j, 5] = np.broadcast_to(np.asarray(sig(mid, None), dtype=float), mid.shape)
        for frac in (0.25, 0.75):
            t = edges[:-1] + frac * width
            want = np.broadcast_to(np.asarray(sig(t, None), dtype=float), t.shape)
            r = tab[:, j]
            got = r[:, 0] + r[:, 1] * t + r[:, 2] * np.sin(r[:, 3] * t + r[:, 4]) + r[:, 5]
            if not np.allclose(got, want, rtol=1e-12, atol=1e-12):
                raise ParameterError(
                    f"the sampled loop cannot represent disturbance {type(sig).__name__}: it must "
                    "be Sine, Ramp or constant between its breakpoints (Step, HeldGaussian); use "
                    "omr_freq.simulate for this disturbance"
                )
    return tab


# --- the discrete observer bank ------------------------------------------------------------------


@dataclass(frozen=True)
class _Bank:
    """Block-diagonal discrete observers of the channels; F^ = C z + D_y y + D_tau tau."""

    A: Array
    B_y: Array
    B_tau: Array
    C: Array
    D_y: Array
    D_tau: Array
    z0: Array
    parts: tuple[DiscreteObserver, ...]


def _bank(
    obs: Observer, design: Design, Ts: float, y0: Array, allow_unstable: bool = False
) -> _Bank:
    parts = tuple(
        discrete_observer(
            obs.name, obs.wo, Ts, design, obs.params, c, allow_unstable=allow_unstable
        )
        for c in obs.channels
    )
    mats = [tuple(np.asarray(m, dtype=float) for m in (p.sys.A, p.sys.B, p.sys.C, p.sys.D))
            for p in parts]  # fmt: skip
    est = obs.initial_estimates()
    z_cont = obs.initial_state(y0).reshape(len(obs.channels), obs.order)
    m_idx = derive(obs.name).spec.measured_index
    z0 = []
    for j, (A, _, _, _) in enumerate(mats):
        if design in ("zoh", "euler"):
            z = z_cont[j]  # the continuous realization's coordinates
        elif design == "tustin":
            # Tustin's state w relates to z by z = (I - A_c Ts/2)^-1 (w + B_c u Ts/2); tau(0) = 0.
            cs = observer_ss(obs.name, obs.wo, obs.params, obs.channels[j])
            Ac, Bc = np.asarray(cs.A, dtype=float), np.asarray(cs.B, dtype=float)
            z = (np.eye(Ac.shape[0]) - Ac * Ts / 2) @ z_cont[j] - Bc[:, 0] * y0[j] * Ts / 2
        else:
            # Direct designs: the prediction starts at the initial estimates; SESO's memory of
            # the measured error starts at the initial one, so F^[0] = F_hat0 as in continuous time.
            z = est[:, j].copy()
            if A.shape[0] > est.shape[0]:
                z = np.append(z, y0[j] - est[m_idx, j])
        z0.append(np.asarray(z, dtype=float))
    return _Bank(
        A=block_diag(*(m[0] for m in mats)),
        B_y=block_diag(*(m[1][:, :1] for m in mats)),
        B_tau=block_diag(*(m[1][:, 1:] for m in mats)),
        C=block_diag(*(m[2] for m in mats)),
        D_y=np.array([m[3][0, 0] for m in mats]),
        D_tau=np.array([m[3][0, 1] for m in mats]),
        z0=np.concatenate(z0),
        parts=parts,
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


def estimate_maps(parts: tuple[DiscreteObserver, ...], design: Design) -> tuple[Array, Array]:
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


# --- stability of the linearized sampled loop ----------------------------------------------------

C128 = NDArray[np.complex128]


@dataclass(frozen=True)
class ChannelLoopStability:
    """The linearized sampled loop of one channel.

    Attributes
    ----------
    channel
        ``"x"``, ``"y"`` or ``"theta"``.
    A
        Closed-loop matrix s[k+1] = A s[k] over s = [q, q', observer state, velocity-filter state
        (filtered velocity), the d commands in flight (delay), the previous force (Tustin with
        ``algebraic="delay"``)].
    poles
        Eigenvalues of ``A``.
    spectral_radius
        max |pole| (< 1: stable).
    observer_poles, observer_spectral_radius
        Poles of the discrete observer alone and their largest modulus.
    damping
        The channel's C_jj q' damping used, in N s/m (N m s for theta).
    loop_input, loop_output
        The loop broken at the plant input (the held force the plant receives):
        A = A_open + outer(loop_input, loop_output), with A_open the loop whose plant is driven
        from outside, ``loop_input`` the plant's input column and ``loop_output`` the row over s
        of the force the loop applies. The loop transfer function in the negative-feedback
        convention is L(z) = -loop_output (zI - A_open)^-1 loop_input (see
        :mod:`omr_freq.margins`). Empty when not computed.
    """

    channel: Channel
    A: Array = field(repr=False)
    poles: C128 = field(repr=False)
    spectral_radius: float
    observer_poles: C128 = field(repr=False)
    observer_spectral_radius: float
    damping: float
    loop_input: Array = field(default_factory=lambda: np.zeros(0), repr=False)
    loop_output: Array = field(default_factory=lambda: np.zeros(0), repr=False)

    def __post_init__(self) -> None:
        check_choice("channel", self.channel, CHANNELS)
        n = self.A.shape[0]
        if self.A.shape != (n, n) or self.poles.shape != (n,):
            raise ParameterError(f"`A` must be square and `poles` hold its {n} eigenvalues")
        for name in ("A", "poles", "observer_poles", "loop_input", "loop_output"):
            arr = np.array(getattr(self, name))
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    @property
    def stable(self) -> bool:
        """Every closed-loop pole strictly inside the unit circle."""
        return self.spectral_radius < 1.0


@dataclass(frozen=True)
class LoopStability:
    """The sampled loop linearized at the nominal robot at rest, per channel.

    Attributes
    ----------
    observer, wo, design
        The observer, its bandwidth in rad/s and the discrete design.
    controller, kp, kd
        The controller's name and its gains at e = e' = 0 per channel (the NPD's linearization).
    Ts, delay_samples
        Sample time in s and transport delay in samples.
    pd_on
        What the PD acts on (``"measured"`` or ``"estimated"``).
    channels
        One :class:`ChannelLoopStability` per channel.
    """

    observer: str
    wo: float
    design: Design
    controller: str
    kp: tuple[float, ...]
    kd: tuple[float, ...]
    Ts: float
    delay_samples: int
    pd_on: str
    channels: tuple[ChannelLoopStability, ...]

    def __post_init__(self) -> None:
        check_choice("design", self.design, DESIGNS)
        check_choice("pd_on", self.pd_on, PD_SOURCES)
        if not self.channels or not all(isinstance(c, ChannelLoopStability) for c in self.channels):
            raise ParameterError("`channels` must be a non-empty tuple of ChannelLoopStability")

    @property
    def spectral_radius(self) -> float:
        """The largest closed-loop |pole| over the channels."""
        return max(c.spectral_radius for c in self.channels)

    @property
    def stable(self) -> bool:
        """Every channel's loop is stable."""
        return all(c.stable for c in self.channels)

    @property
    def worst(self) -> ChannelLoopStability:
        """The channel with the largest spectral radius."""
        return max(self.channels, key=lambda c: c.spectral_radius)


def _damped_plant_zoh(params: RobotParams, channel: Channel, c: float, Ts: float):
    """ZOH samples of M_j q'' + c q' = tau (channel_plant with F = c q' closed), (Ad, Bd)."""
    cont = channel_plant(None, params, channel)  # inputs [tau, F], states [q, q']
    A, B = np.asarray(cont.A, dtype=float), np.asarray(cont.B, dtype=float)
    damped = ct.ss(A + c * np.outer(B[:, 1], [0.0, 1.0]), B[:, :1], np.eye(2), np.zeros((2, 1)))
    d = ct.sample_system(damped, Ts, method="zoh")
    return np.asarray(d.A, dtype=float), np.asarray(d.B, dtype=float)[:, 0]


def _channel_loop_matrix(
    part: DiscreteObserver,
    plant_zoh: tuple[Array, Array],
    M: float,
    kp: float,
    kd: float,
    filt: tuple[Array, Array, Array, float] | None,
    d: int,
    known: bool,
    algebraic: str,
    est: tuple[Array, Array] | None,
) -> tuple[Array, Array, Array]:
    """s[k+1] = A s[k] of one channel, in the order of the steps of :func:`_loop`, as
    (A, loop_input, loop_output): the plant rows receive outer(loop_input, loop_output), the
    held force ``ua`` (see :class:`ChannelLoopStability`).

    Every signal of a sample is a row over s (a linear functional), built as the loop computes it.
    """
    Ao, Bo, Co, Do = (np.asarray(m, dtype=float) for m in (part.sys.A, part.sys.B, part.sys.C,
                                                           part.sys.D))  # fmt: skip
    no = Ao.shape[0]
    nf = 0 if filt is None else 2
    Dt = float(Do[0, 1])
    use_prev = algebraic == "delay" and Dt != 0.0 and not (known and d > 0)
    n = 2 + no + nf + d + int(use_prev)
    eye = np.eye(n)
    iz, if_, ib = 2, 2 + no, 2 + no + nf  # first observer, filter and buffer indices
    Z = eye[iz : iz + no]
    q, v = eye[0], eye[1]
    if filt is None:
        v_m = v
    else:
        Af, Bf, Cf, Df = filt
        Xf = eye[if_ : if_ + 2]
        v_m = Cf @ Xf + Df * q
    y = q if part.observer == "teso" else v_m
    if est is None:
        q_pd, v_pd = q, v_m
    else:
        E, E_y = est  # rows (3, no), (3,) of this channel
        q_pd, v_pd = E[0] @ Z + E_y[0] * y, E[1] @ Z + E_y[1] * y
    base = -M * (kp * q_pd + kd * v_pd)
    F0 = Co[0] @ Z + Do[0, 0] * y
    b_last = eye[ib + d - 1] if d > 0 else None
    if known and d > 0:
        tau_obs = b_last
        tau = base + F0 + Dt * b_last
    elif algebraic == "solve":
        tau = (base + F0) / (1.0 - Dt)
        tau_obs = tau
    else:
        tau = base + F0 + (Dt * eye[n - 1] if use_prev else 0.0)
        tau_obs = tau
    ua = tau if d == 0 else b_last
    Ad, Bd = plant_zoh
    A = np.zeros((n, n))
    A[:2] = Ad @ eye[:2] + np.outer(Bd, ua)
    b_in = np.zeros(n)
    b_in[:2] = Bd
    A[iz : iz + no] = Ao @ Z + np.outer(Bo[:, 0], y) + np.outer(Bo[:, 1], tau_obs)
    if filt is not None:
        A[if_ : if_ + 2] = Af @ Xf + np.outer(Bf, q)
    if d > 0:
        A[ib] = tau
        A[ib + 1 : ib + d] = eye[ib : ib + d - 1]
    if use_prev:
        A[n - 1] = tau_obs
    return A, b_in, np.asarray(ua, dtype=float)


def sampled_loop_stability(
    observer: Observer | str,
    controller: Controller | str,
    Ts: float,
    *,
    design: Design = "current",
    sensors: Sensors | None = None,
    actuators: Actuators | None = None,
    algebraic: Literal["solve", "delay"] = "solve",
    pd_on: PdSource = "measured",
    damping: ArrayLike | None = None,
) -> LoopStability:
    """Poles of the sampled loop of each channel, linearized at the nominal robot at rest.

    Per channel: the ZOH samples of M_j q'' + C_jj q' = tau (:func:`omr_freq.discrete.channel_plant`
    with F = C_jj q' closed, sampled by python-control), the discrete observer of the run
    (:func:`omr_freq.discrete.discrete_observer`), the velocity filter of ``sensors``, the
    controller's gains at e = e' = 0 (an NPD's linearization), the transport delay and the
    observer's force input of ``actuators``; the order of the steps is that of the run. Without
    noise, friction, saturation and mismatch the robot's channels decouple at rest (C(0) is
    diagonal and u = B^-1 tau is exact), so this is the run's loop for small errors; mismatch,
    friction and saturation are not in it.

    Parameters
    ----------
    observer
        An :class:`~omr_freq.observers.Observer` (its channels, ``wo`` and nominal model) or a
        name (the three channels of the nominal robot).
    controller
        ``LPD`` / ``NPD`` or a name.
    Ts
        Sample time in s.
    design, sensors, actuators, algebraic, pd_on
        As for :func:`simulate_sampled`.
    damping
        C_jj of each channel (default: the nominal robot's diag C(0)); 0 for a channel whose
        total disturbance is a given signal.

    Returns
    -------
    LoopStability
    """
    obs = observer if isinstance(observer, Observer) else Observer(check_choice(
        "observer", observer, OBSERVERS))  # fmt: skip
    ctrl = make_controller(controller)
    Ts = check_Ts(Ts)
    check_choice("design", design, DESIGNS)
    check_choice("algebraic", algebraic, ("solve", "delay"))
    sensors = Sensors() if sensors is None else sensors
    actuators = Actuators() if actuators is None else actuators
    pd_on = check_pd_on(pd_on, obs.name, design)
    nc = len(obs.channels)
    idx = [CHANNELS.index(c) for c in obs.channels]
    c_nom = np.diag(coriolis_matrix(obs.params, 0.0))[idx]
    c_all = c_nom if damping is None else _vector("damping", damping, nc, "N s/m")
    filt = sensors.filter_matrices(Ts) if sensors.velocity == "filtered" else None
    kp, kd = (np.broadcast_to(np.asarray(g, dtype=float), (nc,))
              for g in ctrl.gains(np.zeros(nc), np.zeros(nc)))  # fmt: skip
    d = actuators.delay_samples
    known = actuators.observer_input == "applied"
    out: list[ChannelLoopStability] = []
    done: dict[tuple[float, ...], ChannelLoopStability] = {}
    for j, ch in enumerate(obs.channels):
        key = (float(obs.M[j]), float(c_all[j]), float(kp[j]), float(kd[j]))
        if key in done:  # x and y of the robot: the same loop
            out.append(replace(done[key], channel=ch))
            continue
        part = discrete_observer(obs.name, obs.wo, Ts, design, obs.params, ch, allow_unstable=True)
        est = None
        if pd_on == "estimated":
            E, E_y = estimate_maps((part,), design)
            est = (E[:, 0], E_y[:, 0])
        A, b_in, ua = _channel_loop_matrix(
            part, _damped_plant_zoh(obs.params, ch, key[1], Ts), key[0], key[2], key[3], filt, d,
            known, algebraic, est,
        )  # fmt: skip
        poles = np.linalg.eigvals(A)
        done[key] = ChannelLoopStability(
            channel=ch,
            A=A,
            poles=poles,
            spectral_radius=float(np.max(np.abs(poles))),
            observer_poles=part.poles,
            observer_spectral_radius=part.spectral_radius,
            damping=key[1],
            loop_input=b_in,
            loop_output=ua,
        )
        out.append(done[key])
    return LoopStability(
        observer=obs.name, wo=obs.wo, design=design, controller=ctrl.name,
        kp=tuple(float(v) for v in kp), kd=tuple(float(v) for v in kd), Ts=Ts, delay_samples=d,
        pd_on=pd_on, channels=tuple(out),
    )  # fmt: skip


def largest_stable_Ts(
    observer: Observer | str,
    controller: Controller | str,
    *,
    upper: float = 1.0,
    lower: float = 1e-4,
    rtol: float = 1e-3,
    **kwargs: object,
) -> float | None:
    """The sample time at which the linearized loop first loses stability as Ts grows.

    :func:`sampled_loop_stability` (``kwargs`` go to it) on 25 log-spaced sample times from
    ``lower`` to ``upper``; between the last stable and the first unstable one, bisection to a
    relative width ``rtol``. A Ts at which the loop cannot be built (a velocity filter above
    Nyquist) counts as unstable.

    Returns
    -------
    float or None
        The largest Ts (s) found stable below the first unstable one (within ``rtol``; every grid
        point below it is stable); ``upper`` if the whole grid is stable; None if ``lower`` is not.
    """
    lower = check_positive("lower", lower, "s")
    upper = check_positive("upper", upper, "s")
    if upper <= lower:
        raise ParameterError(f"`upper` = {upper!r} s must exceed `lower` = {lower!r} s")

    def stable_at(Ts: float) -> bool:
        try:
            return sampled_loop_stability(observer, controller, Ts, **kwargs).stable  # type: ignore[arg-type]
        except ParameterError as exc:
            if "`Ts`" in str(exc) or "Nyquist" in str(exc):
                return False
            raise

    grid = np.geomspace(lower, upper, 25)
    if not stable_at(float(grid[0])):
        return None
    lo = hi = None
    for a, b in itertools.pairwise(grid):
        if not stable_at(float(b)):
            lo, hi = float(a), float(b)
            break
    if lo is None or hi is None:
        return upper
    while hi - lo > rtol * lo:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable_at(mid) else (lo, mid)
    return lo


def unstable_loop_error(stability: LoopStability, **kwargs: object) -> UnstableLoopError:
    """The :class:`~omr_freq.errors.UnstableLoopError` of an unstable ``stability``, with the
    largest stable Ts below ``stability.Ts`` (``kwargs``: the observer, controller and options of
    :func:`largest_stable_Ts`)."""
    s, w = stability, stability.worst
    lower = min(1e-4, s.Ts / 10.0)
    Ts_max = largest_stable_Ts(upper=s.Ts, lower=lower, **kwargs)  # type: ignore[arg-type]
    gains = ", ".join(f"{a:g}/{b:g}" for a, b in sorted(set(zip(s.kp, s.kd, strict=True))))
    hint = (
        f"the largest stable `Ts` is {Ts_max:.3g} s: lower `Ts` below it"
        if Ts_max is not None
        else f"no `Ts` down to {lower:g} s is stable: check the gains and the delay"
    )
    return UnstableLoopError(
        f"the sampled loop is unstable at `Ts` = {s.Ts:g} s: {s.observer.upper()} (`wo` = "
        f"{s.wo:g} rad/s, {s.design} design) with {s.controller.upper()} (kp/kd = {gains} at "
        f"e = 0, PD on the {s.pd_on} states), delay {s.delay_samples} samples; linearized at the "
        f"nominal robot, channel {w.channel} has spectral radius {w.spectral_radius:.4g} > 1 "
        f"(observer alone {w.observer_spectral_radius:.4g}); {hint}, or pass "
        "`allow_unstable=True` to run it anyway",
        Ts=s.Ts,
        wo=s.wo,
        spectral_radius=s.spectral_radius,
        largest_stable_Ts=Ts_max,
    )


# --- result --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _View:
    """What :mod:`omr_freq.metrics` reads from a run (t, e, channels, u, duration, F, e_f)."""

    t: Array
    e: Array
    channels: tuple[Channel, ...]
    u: Array | None
    F: Array
    F_hat: Array

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    @property
    def e_f(self) -> Array:
        return self.F_hat - self.F

    def index(self, channel: Channel) -> int:
        return self.channels.index(channel)


_PER_CHANNEL = (
    "q", "q_dot", "q_measured", "q_dot_measured", "y", "qd", "qd_dot", "qd_ddot", "e", "F",
    "F_lumped", "F_hat", "tau", "tau_observer", "Kp", "Kd",
)  # fmt: skip


@dataclass(frozen=True, eq=False)
class SampledResult:
    """One sampled-data run, at the sample instants t_k = k Ts; arrays read-only, ``(N + 1, ...)``.

    Attributes
    ----------
    t
        Sample instants in s, ``(N + 1,)``.
    channels
        ``("x", "y", "theta")`` for the robot, one channel for a channel run.
    q, q_dot
        True posture and velocity at the samples.
    q_measured, q_dot_measured
        What the controller measured (noise; the filtered velocity).
    y
        The observer's measurement: ``q_measured`` (TESO) or ``q_dot_measured`` (RESO, SESO).
    qd, qd_dot, qd_ddot
        Reference at the samples (right limits at corners).
    e
        True tracking error q - qd (the controller acts on the measured one).
    F
        True total disturbance of the true robot at t_k: C(theta') q' + d (friction, external).
    F_lumped
        What a perfect observer with the nominal model would estimate at t_k^+:
        tau_observer - M_nominal q''(t_k^+); equals ``F`` without mismatch, delay and saturation.
    F_hat
        The observer's estimate used by the control law at sample k.
    tau
        Commanded generalized force (N, N, N m) before saturation.
    tau_observer
        The force the observer was updated with.
    u, u_commanded
        Applied (delayed, clipped) and commanded (unclipped) actuator signal over [t_k, t_(k+1)):
        wheel voltages in V ``(N + 1, 3)`` for the robot, the force for a channel ``(N + 1, 1)``.
    saturated
        Where the command was clipped, ``(N + 1, 3)`` bool (all False without a limit or for a
        channel).
    Kp, Kd
        Controller gains in use.
    z
        Discrete observer states before the update of sample k, ``(N + 1, n_states)``.
    Ts, design, delay_samples
        Sample time (s), discrete observer design, transport delay (samples).
    observer, controller
        Nominal observer (continuous face, initial estimates) and controller.
    discrete_observers
        The discrete observer of each channel.
    plant
        The true robot's parameters (nominal with mismatch).
    sensors, actuators, friction, mismatch
        The robot as built.
    seed
        Seed of the noise.
    n_steps
        Accepted DOP853 steps over the run.
    label
        Free text (a scenario name).
    pd_on
        What the PD acted on: the ``"measured"`` posture and velocity, or TESO's ``"estimated"``
        q^ and q'^.
    stability
        The linearized loop's poles (:func:`sampled_loop_stability`), checked before the run.
    """

    t: Array
    channels: tuple[Channel, ...]
    q: Array
    q_dot: Array
    q_measured: Array
    q_dot_measured: Array
    y: Array
    qd: Array
    qd_dot: Array
    qd_ddot: Array
    e: Array
    F: Array
    F_lumped: Array
    F_hat: Array
    tau: Array
    tau_observer: Array
    u: Array
    u_commanded: Array
    saturated: NDArray[np.bool_]
    Kp: Array
    Kd: Array
    z: Array
    Ts: float
    design: Design
    delay_samples: int
    observer: Observer
    controller: Controller
    discrete_observers: tuple[DiscreteObserver, ...] = field(repr=False)
    plant: RobotParams = field(repr=False)
    sensors: Sensors = field(default_factory=Sensors)
    actuators: Actuators = field(default_factory=Actuators)
    friction: WheelFriction = field(default_factory=WheelFriction)
    mismatch: ModelMismatch = field(default_factory=ModelMismatch)
    seed: int = 0
    n_steps: int = 0
    label: str = ""
    pd_on: PdSource = "measured"
    stability: LoopStability | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        n, nc = self.t.shape[0], len(self.channels)
        for name in _PER_CHANNEL:
            a = getattr(self, name)
            if a.shape != (n, nc):
                raise ParameterError(f"`{name}` must have shape {(n, nc)}, got {a.shape}")
        nu = 3 if nc == 3 else 1
        for name in ("u", "u_commanded"):
            if getattr(self, name).shape != (n, nu):
                raise ParameterError(f"`{name}` must have shape {(n, nu)}")
        if self.saturated.shape != (n, 3):
            raise ParameterError(f"`saturated` must have shape {(n, 3)}")
        for f in self.__dataclass_fields__:
            v = getattr(self, f)
            if isinstance(v, np.ndarray):
                v.setflags(write=False)

    @property
    def stable(self) -> bool | None:
        """Whether the linearized sampled loop is stable (None if it was not checked)."""
        return None if self.stability is None else self.stability.stable

    @property
    def is_robot(self) -> bool:
        """True for the three-channel robot, False for a single channel."""
        return len(self.channels) == 3

    @property
    def duration(self) -> float:
        """Final time in s."""
        return float(self.t[-1])

    @property
    def n_samples(self) -> int:
        """Number of control intervals N (the arrays hold N + 1 samples)."""
        return self.t.size - 1

    @property
    def e_f(self) -> Array:
        """Disturbance estimation error F^ - F at the samples."""
        return self.F_hat - self.F

    @property
    def saturation_fraction(self) -> Array:
        """Fraction of the N control intervals in which each wheel's command was clipped, (3,)."""
        return self.saturated[:-1].mean(axis=0)

    def index(self, channel: Channel) -> int:
        """Column of ``channel`` in the arrays."""
        check_choice("channel", channel, self.channels)
        return self.channels.index(channel)

    def _view(self, measured: bool) -> _View:
        e = self.q_measured - self.qd if measured else self.e
        return _View(
            self.t, e, self.channels, self.u if self.is_robot else None, self.F, self.F_hat
        )

    def tracking_indices(
        self, t_from: float = 0.0, t_to: float | None = None, *, measured: bool = False
    ) -> dict[str, float]:
        """The paper's indices (IAExy, IAEtheta, MAExy, MAEtheta, and per channel) of the run.

        From the samples with :func:`omr_freq.metrics.tracking_indices`: IAE by the trapezoid rule
        over the sample grid with the exact integral of |linear interpolant| where e changes sign
        (O(Ts^2) for a smooth e), MAE the largest sampled |e|, ``peak_voltage`` the largest
        applied |u|. Plus ``saturation_fraction_max`` (robot).

        Parameters
        ----------
        t_from, t_to
            Window in s (default: the whole run).
        measured
            Use the measured error q_m - qd (what the experiment's indices see, noise included)
            instead of the true one.
        """
        out = metrics.tracking_indices(self._view(measured), t_from, t_to)  # type: ignore[arg-type]
        if self.is_robot:
            out["saturation_fraction_max"] = float(self.saturation_fraction.max())
        return out

    def estimation_indices(
        self, channel: Channel = "x", band: float | None = None
    ) -> dict[str, float]:
        """:func:`omr_freq.metrics.estimation_indices` of F^ - F on the sample grid."""
        check_choice("channel", channel, self.channels)
        return metrics.estimation_indices(self._view(False), channel, band)  # type: ignore[arg-type]


# --- the loop ------------------------------------------------------------------------------------

#: Per-channel signals recorded at each sample.
_RECORDED = (
    "q", "q_dot", "q_m", "v_m", "y", "e", "F", "F_lumped", "F_hat", "tau", "tau_obs", "Kp", "Kd",
)  # fmt: skip


def _vector(name: str, value: ArrayLike, n: int, unit: str) -> Array:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"`{name}` must be {n} numbers in {unit}, got {value!r}") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ParameterError(f"`{name}` must be {n} finite numbers in {unit}, got {value!r}")
    return arr


def _n_samples(duration: float, Ts: float) -> int:
    ratio = duration / Ts
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * max(ratio, 1.0):
        raise ParameterError(
            f"`duration` = {duration!r} s must be a whole number of samples of `Ts` = {Ts!r} s "
            f"(duration/Ts = {ratio:.9g}); choose a Ts that divides the duration"
        )
    return int(n)


def _check_common(
    observer: Observer | str,
    channels: tuple[Channel, ...],
    nominal: RobotParams | None,
    controller: Controller | str,
    Ts: object,
    design: object,
    sensors: object,
    actuators: object,
    mismatch: object,
    algebraic: object,
    rtol: object,
    atol: object,
    state_bound: object,
    seed: object,
    lpd_default: LPD | None,
    reference: object,
    max_steps: object,
) -> tuple[Observer, Controller, float]:
    if isinstance(observer, str):
        check_choice("observer", observer, OBSERVERS)
        observer = Observer(observer, params=nominal or RobotParams(), channels=channels)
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
    ctrl = make_controller(
        controller, **({} if lpd_default is None else {"lpd_default": lpd_default})
    )
    Ts = check_Ts(Ts)
    check_choice("design", design, DESIGNS)
    for name, value, cls in (
        ("sensors", sensors, Sensors),
        ("actuators", actuators, Actuators),
        ("mismatch", mismatch, ModelMismatch),
    ):
        if not isinstance(value, cls):
            raise ParameterError(f"`{name}` must be a {cls.__name__}, got {value!r}")
    check_choice("algebraic", algebraic, ("solve", "delay"))
    check_positive("rtol", rtol)
    check_positive("atol", atol)
    check_positive("state_bound", state_bound)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ParameterError(f"`seed` must be a non-negative integer, got {seed!r}")
    if isinstance(max_steps, bool) or not isinstance(max_steps, int | np.integer) or max_steps < 1:
        raise ParameterError(f"`max_steps` must be a positive integer, got {max_steps!r}")
    if not isinstance(reference, Reference):
        raise ParameterError(
            "`reference` must be a Reference: callable (t, piece_time) -> (qd, qd_dot, qd_ddot) "
            f"with a `breakpoints` tuple, got {reference!r}; wrap plain functions with "
            "FunctionReference"
        )
    shapes = [np.shape(v) for v in reference(0.0, None)]
    if shapes != [(len(channels),)] * 3:
        raise ParameterError(
            f"`reference` must give qd, qd', qd'' of shape ({len(channels)},) for a scalar t, got "
            f"{shapes}"
        )
    return observer, ctrl, Ts


def _checked_stability(
    observer: Observer,
    controller: Controller,
    Ts: float,
    allow_unstable: bool,
    **opts: object,
) -> LoopStability:
    """The loop's :class:`LoopStability`; an unstable loop is refused before it runs (it would
    give numbers, not an error) unless ``allow_unstable``."""
    stability = sampled_loop_stability(observer, controller, Ts, **opts)  # type: ignore[arg-type]
    if not stability.stable and not allow_unstable:
        raise unstable_loop_error(stability, observer=observer, controller=controller, **opts)
    return stability


def _loop(
    *,
    observer: Observer,
    controller: Controller,
    reference: Reference,
    duration: float,
    Ts: float,
    design: Design,
    x0: Array,
    P: Array,
    signals: tuple[Signal | None, ...],
    plant: RobotParams,
    sensors: Sensors,
    actuators: Actuators,
    friction: WheelFriction,
    mismatch: ModelMismatch,
    algebraic: str,
    seed: int,
    rtol: float,
    atol: float,
    state_bound: float,
    max_steps: int,
    label: str,
    pd_on: PdSource,
    allow_unstable: bool,
    damping: Array,
) -> SampledResult:
    nc = len(observer.channels)
    robot = nc == 3
    N = _n_samples(duration, Ts)
    pd_on = check_pd_on(pd_on, observer.name, design)
    stability = _checked_stability(
        observer, controller, Ts, allow_unstable, design=design, sensors=sensors,
        actuators=actuators, algebraic=algebraic, pd_on=pd_on, damping=damping,
    )  # fmt: skip
    t = np.arange(N + 1) * Ts
    ref = [np.broadcast_to(np.asarray(a, dtype=float), (nc, N + 1)).T for a in reference(t)]
    qd, qd_dot, qd_ddot = (np.ascontiguousarray(a) for a in ref)
    noise = sensors.draw(N + 1, observer.channels, seed)
    teso = observer.measured_label == "q"
    M_nom = observer.M
    M_true = plant.M_diag if robot else np.array([P[_P_MJ]])
    nominal = observer.params

    # Disturbance pieces: breakpoints of the signals split the sample intervals.
    bps = sorted({float(b) for s in signals if s is not None for b in s.breakpoints})
    bps = [b for b in bps if 0.0 < b <= duration]
    # One piece beyond T, so the last sample sees the right limit like every other one.
    edges = np.array([0.0, *bps, duration + Ts])
    table = _signal_rows(signals, edges).reshape(edges.size - 1, nc * _DW)
    bps_arr = np.array(bps)

    # Velocity from the measured posture: the differentiator, started at rest on q_m[0].
    filtered = sensors.velocity == "filtered"
    q_m0 = x0[:nc] + noise.n_q[0]
    if filtered:
        Af, Bf, Cf, Df = sensors.filter_matrices(Ts)
        xf = np.linalg.solve(np.eye(2) - Af, Bf)[:, None] * q_m0[None, :]  # (2, nc)
        v_m0 = Cf @ xf + Df * q_m0
    else:
        v_m0 = x0[nc:] + noise.n_v[0]
    bank = _bank(observer, design, Ts, q_m0 if teso else v_m0, allow_unstable)
    A_o, By, Bt, C_o, Dy, Dt = bank.A, bank.B_y, bank.B_tau, bank.C, bank.D_y, bank.D_tau
    z = bank.z0.copy()
    pd_estimated = pd_on == "estimated"
    if pd_estimated:
        E_hat, E_hat_y = estimate_maps(bank.parts, design)

    limit = actuators.u_limit_v
    d = actuators.delay_samples
    applied_input = actuators.observer_input == "applied"
    if robot:
        Ic, Is, I0 = _affine_in_angle(input_matrix_inv, nominal)
        Bc, Bs, B0 = _affine_in_angle(input_matrix, nominal)
    elif limit is not None:
        raise ParameterError(
            "`u_limit_v` applies to robot runs (a channel has no wheels): leave it None"
        )
    nu = 3 if robot else 1

    out = {k: np.zeros((N + 1, nc)) for k in _RECORDED}
    u_app = np.zeros((N + 1, nu))
    u_cmd = np.zeros((N + 1, nu))
    u_sent = np.zeros((N + 1, nu))
    zero_u = np.zeros(nu)
    sat = np.zeros((N + 1, 3), dtype=bool)
    zs = np.zeros((N + 1, z.size))
    x = x0.copy()
    tau_prev = np.zeros(nc)
    h = -1.0
    n_steps = 0
    piece = 0
    for k in range(N + 1):
        tk = t[k]
        q, v = x[:nc], x[nc:]
        q_m = q + noise.n_q[k]
        if filtered:
            v_m = Cf @ xf + Df * q_m
            xf = Af @ xf + Bf[:, None] * q_m[None, :]
        else:
            v_m = v + noise.n_v[k]
        y = q_m if teso else v_m
        if pd_estimated:  # TESO's q^[k], q'^[k] instead of the measurements
            e_m = E_hat[0] @ z + E_hat_y[0] * y - qd[k]
            ed_m = E_hat[1] @ z + E_hat_y[1] * y - qd_dot[k]
        else:
            e_m, ed_m = q_m - qd[k], v_m - qd_dot[k]
        kp, kd = controller.gains(e_m, ed_m)
        base = M_nom * (qd_ddot[k] - kp * e_m - kd * ed_m)
        F0 = C_o @ z + Dy * y
        if robot:
            c, s = math.cos(q_m[2]), math.sin(q_m[2])
        # The command acting over [t_k, t_(k+1)): sent d samples ago (zero before the first).
        ua = u_sent[k - d] if k >= d else zero_u
        known = applied_input and d > 0  # the observer is told the acting command
        if known:
            tau_obs = (c * Bc + s * Bs + B0) @ ua if robot else ua.copy()
            F_hat = F0 + Dt * tau_obs
            tau = base + F_hat
        elif algebraic == "solve":
            tau = (base + F0) / (1.0 - Dt)
            F_hat = F0 + Dt * tau
        else:
            F_hat = F0 + Dt * tau_prev
            tau = base + F_hat
        if robot:
            uc = (c * Ic + s * Is + I0) @ tau
            if limit is not None:
                us = np.clip(uc, -limit, limit)
                sat[k] = np.abs(uc) > limit
                # What the controller believes it sent (tau itself when nothing was clipped).
                tau_sent = (c * Bc + s * Bs + B0) @ us if sat[k].any() else tau
            else:
                us, tau_sent = uc, tau
        else:
            uc = us = tau
            tau_sent = tau
        u_cmd[k] = uc
        u_sent[k] = us
        if d == 0:
            ua = us
        u_app[k] = ua
        if not known:
            tau_obs = tau_sent
        tau_prev = tau_obs

        # Record sample k (before the observer update and the interval).
        while piece + 1 < edges.size - 1 and edges[piece + 1] <= tk + 1e-12 * Ts:
            piece += 1
        tau_true, F_true = _forces_py(tk, x, P, table[piece], ua)
        acc = (tau_true - F_true) / M_true
        for key, val in (
            ("q", q), ("q_dot", v), ("q_m", q_m), ("v_m", v_m), ("y", y), ("e", q - qd[k]),
            ("F", F_true), ("F_lumped", tau_obs - M_nom * acc), ("F_hat", F_hat), ("tau", tau),
            ("tau_obs", tau_obs), ("Kp", kp), ("Kd", kd),
        ):  # fmt: skip
            out[key][k] = val
        zs[k] = z
        z = A_o @ z + By @ y + Bt @ tau_obs
        if not np.all(np.abs(z) < state_bound):
            raise SimulationError(
                f"the observer state left `state_bound` = {state_bound:g} (max |z| = "
                f"{np.abs(z).max():.3g}): the sampled loop diverged; lower `Ts` or the delay, or "
                "check the gains",
                float(tk),
            )
        if k == N:
            break
        # Interval [t_k, t_(k+1)), split at the disturbance's breakpoints.
        t_end = t[k + 1]
        inner = bps_arr[(bps_arr > tk + 1e-12 * Ts) & (bps_arr < t_end - 1e-12 * Ts)] if bps else ()
        a = tk
        for b in (*inner, t_end):
            while piece + 1 < edges.size - 1 and edges[piece + 1] <= a + 1e-12 * Ts:
                piece += 1
            x, h, status, steps, t_reached = _integrate(
                x, a, float(b), h, P, table[piece], ua, rtol, atol, state_bound, max_steps
            )
            n_steps += steps
            if status != _OK:
                cause = {
                    _DIVERGED: f"the plant state left `state_bound` = {state_bound:g} or became "
                    "non-finite: the sampled loop diverged (check Ts, the delay and the gains)",
                    _BUDGET: f"more than {max_steps} integrator steps in one sample interval "
                    "(stiff friction? raise `v_eps_m_s`)",
                    _UNDERFLOW: "the integrator's step size underflowed",
                }[int(status)]
                raise SimulationError(cause, float(t_reached))
            a = float(b)

    def ro(a: Array) -> Array:
        return np.ascontiguousarray(a)

    return SampledResult(
        t=t,
        channels=observer.channels,
        q=ro(out["q"]),
        q_dot=ro(out["q_dot"]),
        q_measured=ro(out["q_m"]),
        q_dot_measured=ro(out["v_m"]),
        y=ro(out["y"]),
        qd=qd,
        qd_dot=qd_dot,
        qd_ddot=qd_ddot,
        e=ro(out["e"]),
        F=ro(out["F"]),
        F_lumped=ro(out["F_lumped"]),
        F_hat=ro(out["F_hat"]),
        tau=ro(out["tau"]),
        tau_observer=ro(out["tau_obs"]),
        u=u_app,
        u_commanded=u_cmd,
        saturated=sat,
        Kp=ro(out["Kp"]),
        Kd=ro(out["Kd"]),
        z=zs,
        Ts=Ts,
        design=design,
        delay_samples=d,
        observer=observer,
        controller=controller,
        discrete_observers=bank.parts,
        plant=plant,
        sensors=sensors,
        actuators=actuators,
        friction=friction,
        mismatch=mismatch,
        seed=int(seed),
        n_steps=n_steps,
        label=label,
        pd_on=pd_on,
        stability=stability,
    )


def simulate_sampled(
    observer: Observer | str,
    controller: Controller | str,
    reference: Reference,
    *,
    duration: float,
    Ts: float = 0.01,
    design: Design = "current",
    q0: ArrayLike = (0.0, 0.0, 0.0),
    q_dot0: ArrayLike = (0.0, 0.0, 0.0),
    disturbance: AdditiveDisturbance | None = None,
    sensors: Sensors | None = None,
    actuators: Actuators | None = None,
    friction: WheelFriction | None = None,
    mismatch: ModelMismatch | None = None,
    seed: int = 0,
    algebraic: Literal["solve", "delay"] = "solve",
    rtol: float = 1e-9,
    atol: float = 1e-12,
    state_bound: float = 1e6,
    max_steps: int = 100_000,
    label: str = "",
    lpd_default: LPD | None = None,
    pd_on: PdSource = "measured",
    allow_unstable: bool = False,
) -> SampledResult:
    """The robot of Eq. (1) under a discrete observer and controller at sample time ``Ts``.

    Parameters
    ----------
    observer
        An :class:`~omr_freq.observers.Observer` of the three channels (name, ``wo``, initial
        estimates; its ``params`` are the nominal model of observer and controller), or a name.
    controller, reference
        ``LPD`` / ``NPD`` or a name (:func:`~omr_freq.controllers.make_controller`); qd(t)
        (:class:`~omr_freq.simulate.Reference`), evaluated at the samples.
    duration, Ts
        Final time in s (a whole number of samples) and sample time in s (default 10 ms).
    design
        Discrete observer (:func:`omr_freq.discrete.discrete_observer`; default ``"current"``).
    q0, q_dot0
        Initial posture (m, m, rad) and velocity of the robot.
    disturbance
        Additive unknown disturbance d(t) (Sine, Ramp, or piecewise constant signals).
    sensors, actuators, friction, mismatch
        The robot as built (:mod:`omr_freq.actuation`); defaults are ideal.
    seed, algebraic
        Seed of the pre-sampled noise; Tustin's tau feedthrough: ``"solve"`` the loop, or
        ``"delay"`` it by one sample.
    rtol, atol, max_steps, state_bound
        DOP853 tolerances between samples, its step budget per interval, and the largest
        |state| accepted before the run is declared diverged.
    label, lpd_default
        Stored in the result; what ``controller="lpd"`` means (default the simulation LPD).
    pd_on, allow_unstable
        The PD on the ``"measured"`` posture and velocity, or on TESO's ``"estimated"`` ones;
        run a loop whose linearization (:func:`sampled_loop_stability`) is unstable.

    Returns
    -------
    SampledResult

    Raises
    ------
    ParameterError
        Bad input (names the argument, its value and the fix); an unstable loop without
        ``allow_unstable`` (:class:`~omr_freq.errors.UnstableLoopError`).
    SimulationError
        Divergence or integrator failure, with the time.
    """
    sensors = Sensors() if sensors is None else sensors
    actuators = Actuators() if actuators is None else actuators
    friction = WheelFriction() if friction is None else friction
    mismatch = ModelMismatch() if mismatch is None else mismatch
    nominal = observer.params if isinstance(observer, Observer) else RobotParams()
    obs, ctrl, Ts = _check_common(
        observer, CHANNELS, nominal, controller, Ts, design, sensors, actuators, mismatch,
        algebraic, rtol, atol, state_bound, seed, lpd_default, reference, max_steps,
    )  # fmt: skip
    if not isinstance(friction, WheelFriction):
        raise ParameterError(f"`friction` must be a WheelFriction, got {friction!r}")
    T = check_positive("duration", duration, "s")
    if disturbance is not None and not isinstance(disturbance, AdditiveDisturbance):
        raise ParameterError(
            "`disturbance` must be an AdditiveDisturbance of signals d(t) (state-dependent "
            f"disturbances: use `friction`), got {disturbance!r}"
        )
    plant = mismatch.apply(obs.params)
    x0 = np.concatenate(
        [_vector("q0", q0, 3, "m, m, rad"), _vector("q_dot0", q_dot0, 3, "m/s, m/s, rad/s")]
    )
    signals = (None, None, None) if disturbance is None else disturbance.signals
    return _loop(
        observer=obs, controller=ctrl, reference=reference, duration=T, Ts=Ts, design=design,
        x0=x0, P=_pack_robot(plant, friction), signals=signals, plant=plant, sensors=sensors,
        actuators=actuators, friction=friction, mismatch=mismatch, algebraic=algebraic,
        seed=int(seed), rtol=float(rtol), atol=float(atol), state_bound=float(state_bound),
        max_steps=int(max_steps), label=label, pd_on=pd_on, allow_unstable=bool(allow_unstable),
        damping=np.diag(coriolis_matrix(obs.params, 0.0)),
    )  # fmt: skip


def simulate_sampled_channel(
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
    Ts: float = 0.01,
    design: Design = "current",
    sensors: Sensors | None = None,
    delay_samples: int = 0,
    observer_input: Literal["commanded", "applied"] = "commanded",
    mismatch: ModelMismatch | None = None,
    seed: int = 0,
    algebraic: Literal["solve", "delay"] = "solve",
    rtol: float = 1e-9,
    atol: float = 1e-12,
    state_bound: float = 1e6,
    max_steps: int = 100_000,
    label: str = "",
    lpd_default: LPD | None = None,
    pd_on: PdSource = "measured",
    allow_unstable: bool = False,
) -> SampledResult:
    """One channel alone (Sec. 4.2), M_j q'' + F = tau, with the force held over each sample.

    Parameters are those of :func:`simulate_sampled`, and (as in
    :func:`omr_freq.simulate.simulate_channel`) ``disturbance`` the given signal, ``total``
    ``"given"`` (F is the signal) or ``"coupled"`` (F = C_jj q' + signal), ``channel``, ``x0``,
    ``x_dot0``. There are no wheels: no saturation or friction; the held signal is tau. The
    stability check takes the channel's damping C_jj for ``"coupled"``, none for ``"given"``.
    """
    check_choice("channel", channel, CHANNELS)
    check_choice("total", total, ("given", "coupled"))
    sensors = Sensors() if sensors is None else sensors
    mismatch = ModelMismatch() if mismatch is None else mismatch
    actuators = Actuators(delay_samples=delay_samples, observer_input=observer_input)
    nominal = observer.params if isinstance(observer, Observer) else RobotParams()
    obs, ctrl, Ts = _check_common(
        observer, (channel,), nominal, controller, Ts, design, sensors, actuators, mismatch,
        algebraic, rtol, atol, state_bound, seed, lpd_default, reference, max_steps,
    )  # fmt: skip
    T = check_positive("duration", duration, "s")
    if disturbance is not None and not isinstance(disturbance, Signal):
        raise ParameterError(f"`disturbance` must be a Signal or None, got {disturbance!r}")
    plant = mismatch.apply(obs.params)
    c_jj = coriolis_matrix(obs.params, 0.0)[CHANNELS.index(channel), CHANNELS.index(channel)]
    x = np.array([_vector("x0", [x0], 1, "m")[0], _vector("x_dot0", [x_dot0], 1, "m/s")[0]])
    return _loop(
        observer=obs, controller=ctrl, reference=reference, duration=T, Ts=Ts, design=design,
        x0=x, P=_pack_channel(plant, channel, total == "coupled"), signals=(disturbance,),
        plant=plant, sensors=sensors, actuators=actuators, friction=WheelFriction(),
        mismatch=mismatch, algebraic=algebraic, seed=int(seed), rtol=float(rtol),
        atol=float(atol), state_bound=float(state_bound), max_steps=int(max_steps), label=label,
        pd_on=pd_on, allow_unstable=bool(allow_unstable),
        damping=np.array([c_jj if total == "coupled" else 0.0]),
    )  # fmt: skip


def run_sampled(
    sc: object,
    observer: str | Observer | None = None,
    controller: str | Controller | None = None,
    *,
    Ts: float = 0.01,
    design: Design = "current",
    sensors: Sensors | None = None,
    actuators: Actuators | None = None,
    friction: WheelFriction | None = None,
    mismatch: ModelMismatch | None = None,
    seed: int = 0,
    duration: float | None = None,
    algebraic: Literal["solve", "delay"] = "solve",
    rtol: float = 1e-9,
    atol: float = 1e-12,
    pd_on: PdSource = "measured",
    allow_unstable: bool = False,
) -> SampledResult:
    """A scenario of :mod:`omr_freq.scenarios` (a name or a Scenario), sampled.

    ``observer`` / ``controller`` default to the scenario's (``"lpd"`` means the scenario's LPD);
    ``duration`` shortens or lengthens the run; a random disturbance is drawn from ``seed`` as well.
    Channel scenarios take no friction and no saturation. ``pd_on`` and ``allow_unstable`` as
    for :func:`simulate_sampled`.
    """
    if isinstance(sc, str):
        check_choice("scenario", sc, SCENARIO_NAMES)
        sc = scenario(sc)
    if not isinstance(sc, Scenario):
        raise ParameterError(f"`sc` must be a Scenario or one of {SCENARIO_NAMES}, got {sc!r}")
    sc = sc.with_seed(int(seed)) if sc.seeded else sc
    obs = (
        observer if isinstance(observer, Observer) else sc.observer(observer or sc.default_observer)
    )
    ctrl = make_controller(controller or sc.default_controller, lpd_default=sc.lpd)
    T = sc.duration if duration is None else duration
    common = dict(
        duration=T, Ts=Ts, design=design, sensors=sensors, mismatch=mismatch, seed=seed,
        algebraic=algebraic, rtol=rtol, atol=atol, label=sc.name, pd_on=pd_on,
        allow_unstable=allow_unstable,
    )  # fmt: skip
    if sc.model == "robot":
        dist = sc.disturbance
        if dist is not None and not isinstance(dist, AdditiveDisturbance):
            dist = AdditiveDisturbance(x=dist)
        return simulate_sampled(
            obs, ctrl, sc.reference, q0=sc.q0, q_dot0=sc.q_dot0, disturbance=dist,
            actuators=actuators, friction=friction, **common,
        )  # fmt: skip
    actuators = Actuators() if actuators is None else actuators
    if actuators.u_limit_v is not None:
        raise ParameterError(
            f"`u_limit_v` applies to robot scenarios only; {sc.name!r} is a channel: leave it None"
        )
    if friction is not None and friction.active:
        raise ParameterError(
            f"wheel `friction` applies to robot scenarios only; {sc.name!r} is a channel"
        )
    return simulate_sampled_channel(
        obs, ctrl, sc.reference, disturbance=sc.disturbance, total=sc.total, channel=sc.channel,
        x0=sc.q0[0], x_dot0=sc.q_dot0[0], delay_samples=actuators.delay_samples,
        observer_input=actuators.observer_input, **common,
    )  # fmt: skip
