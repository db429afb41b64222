"""The sampled-data closed loop: the continuous robot, a discrete observer and controller at Ts.

python-control cannot interconnect a continuous plant with a discrete observer (STYLE.md); the loop
is :class:`omr_freq.sim.Loop` with a :class:`omr_freq.sim.Sampling`, run by
:func:`omr_freq.sim.solve` (the compiled sample update of :mod:`omr_freq.sim.loop_kernels`,
the plant integrated between samples by the one stepper). At each sample instant t_k = k Ts:

1. the posture (and the velocity, or its filtered estimate) is measured, with the pre-sampled noise
   of :class:`~omr_freq.actuation.Sensors`;
2. the discrete observer (:func:`omr_freq.discrete.discrete_observer`, any design, one per channel)
   gives F^[k] from its state and the measurement y[k] (q for TESO, q' for RESO and SESO; the
   rivals tvgeso and faleso as discretized in :mod:`omr_freq.sim.sampled_pack`);
3. the control law (8)-(11) gives tau[k] = M (qd'' - Kp e - Kd e') + F^[k] with e = q_m - qd from
   the measured signals (or TESO's estimates, ``pd_on="estimated"``) and the reference at t_k, and
   the wheel voltages u[k] = B(theta_m)^-1 tau[k] with the nominal B and the measured heading; they
   are clipped to +-u_limit;
4. the observer is updated with y[k] and the force it is told (the clipped command, or the delayed
   one: :class:`~omr_freq.actuation.Actuators`);
5. the plant integrates from t_k to t_(k+1) with the voltages held (zero-order hold on u, not on
   tau: B(theta) turns with the robot inside the interval), the voltages being those computed d
   samples earlier (zero before the first command arrives).

This module keeps the sampled loop's entry points (:func:`simulate_sampled`,
:func:`simulate_sampled_channel`, :func:`run_sampled`) and its linear analysis: before a run,
the loop linearized at the nominal robot (:func:`sampled_loop_stability`) is checked, and an
unstable one is refused (:class:`~omr_freq.errors.UnstableLoopError`) unless ``allow_unstable``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace
from typing import Literal

import control as ct
import numpy as np
from numpy.typing import ArrayLike, NDArray

from omr_freq.controllers.pd import LPD, Controller, make_controller
from omr_freq.errors import ParameterError, UnstableLoopError, check_choice, check_positive
from omr_freq.models.actuation import Actuators, ModelMismatch, Sensors, WheelFriction
from omr_freq.models.robot import coriolis_matrix
from omr_freq.models.signals import AdditiveDisturbance, Reference, Signal
from omr_freq.observers.continuous import Observer
from omr_freq.observers.discrete import (
    DESIGNS,
    PD_SOURCES,
    Design,
    DiscreteObserver,
    PdSource,
    channel_plant,
    check_pd_on,
    check_Ts,
    discrete_observer,
    estimate_maps,
)
from omr_freq.observers.nonlinear import linear_observer
from omr_freq.params import CHANNELS, OBSERVERS, Channel, RobotParams
from omr_freq.sim.result import SimulationResult
from omr_freq.sim.solver import solve
from omr_freq.sim.spec import Loop, Sampling, SolveOptions
from omr_freq.sim.wrappers import as_observer
from omr_freq.symbolic.derivation import measures_position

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

#: A sampled run is a :class:`~omr_freq.sim.result.SimulationResult` (the name is kept).
SampledResult = SimulationResult


def _vector(name: str, value: ArrayLike, n: int, unit: str) -> Array:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"`{name}` must be {n} numbers in {unit}, got {value!r}") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ParameterError(f"`{name}` must be {n} finite numbers in {unit}, got {value!r}")
    return arr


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
    y = q if measures_position(part.observer) else v_m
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
        "observer", observer, OBSERVERS, ignore_case=True))  # fmt: skip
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
        part = discrete_observer(
            obs.name, obs.wo, Ts, design, obs.params, ch, allow_unstable=True, tuning=obs.tuning
        )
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


def plant_forces(
    plant: RobotParams,
    q: ArrayLike,
    q_dot: ArrayLike,
    u: ArrayLike,
    friction: WheelFriction | None = None,
) -> tuple[Array, Array]:
    """(tau, F) of the compiled robot at one state: tau = B(theta) u, F = C(theta') q' + d_friction.

    The face of the compiled plant kernels that the tests hold against :mod:`omr_freq.model` and
    :func:`omr_freq.actuation.friction_disturbance`.
    """
    from omr_freq.layout import PLANT_OMR
    from omr_freq.models.robot import plant_block
    from omr_freq.sim.codegen import kernels

    fr = WheelFriction() if friction is None else friction
    P = plant_block(plant, fr.coulomb_n, fr.viscous_n_s_m, fr.v_eps_m_s)
    x = np.concatenate([np.asarray(q, dtype=float), np.asarray(q_dot, dtype=float)])
    k = kernels()
    tau, F = np.zeros(3), np.zeros(3)
    k.plant_force_from_u(P, 0, x[2], np.asarray(u, dtype=float), 0, tau, 0)
    k.plant_total_force(PLANT_OMR, 0, int(fr.active), P, 0, 3, x, tau, 0, np.zeros(3), 0, F, 0)
    return tau, F


# --- running it ----------------------------------------------------------------------------------


def solve_sampled(
    loop: Loop, *, rtol: float, atol: float, state_bound: float, max_steps: int,
    allow_unstable: bool, damping: Array, backend: str = "numba",
) -> SimulationResult:  # fmt: skip
    """Check the linearized loop (refuse an unstable one unless ``allow_unstable``), then solve
    it; the check is kept on the result (``result.stability``).

    A rival (tvgeso, faleso) is checked as its linear base at the final bandwidth: tvgeso is
    that observer after its ramp; faleso's linearization at e = 0 has its corrections' slopes
    delta^(alpha - 1) instead of 1 (larger gains), which the check does not see.
    """
    s = loop.sampling
    base = linear_observer(loop.observer)
    opts = dict(design=s.design, sensors=s.sensors, actuators=loop.actuators,
                algebraic=s.algebraic, pd_on=loop.pd_on, damping=damping)  # fmt: skip
    stability = sampled_loop_stability(base, loop.controller, s.Ts, **opts)
    if not stability.stable and not allow_unstable:
        raise unstable_loop_error(stability, observer=base, controller=loop.controller, **opts)
    if isinstance(max_steps, bool) or not isinstance(max_steps, int | np.integer) or max_steps < 1:
        raise ParameterError(f"`max_steps` must be a positive integer, got {max_steps!r}")
    options = SolveOptions(  # the budget: `max_steps` DOP853 steps per sample interval
        method="DOP853", rtol=rtol, atol=atol, state_bound=state_bound,
        max_evaluations=int(max_steps) * 13 * loop.n_samples,
    )  # fmt: skip
    result = solve(loop, options, backend=backend)
    return replace(result, stability=stability)


def _checked_parts(
    mismatch: ModelMismatch | None, disturbance: AdditiveDisturbance | None
) -> ModelMismatch:
    """The mismatch (none: the nominal robot), after checking it and the disturbance's type."""
    mismatch = ModelMismatch() if mismatch is None else mismatch
    if not isinstance(mismatch, ModelMismatch):
        raise ParameterError(f"`mismatch` must be a ModelMismatch, got {mismatch!r}")
    if disturbance is not None and not isinstance(disturbance, AdditiveDisturbance):
        raise ParameterError(
            "`disturbance` must be an AdditiveDisturbance of signals d(t) (state-dependent "
            f"disturbances: use `friction`), got {disturbance!r}"
        )
    return mismatch


def _observer_controller(
    observer: Observer | str, channels: tuple[Channel, ...], controller: Controller | str,
    lpd_default: LPD | None,
) -> tuple[Observer, Controller]:  # fmt: skip
    """The observer of ``channels`` (a name: on the default robot) and the controller
    (``lpd_default``: what ``"lpd"`` means, None the simulation LPD)."""
    nominal = observer.params if isinstance(observer, Observer) else RobotParams()
    obs = as_observer(observer, channels, nominal)
    kw = {} if lpd_default is None else {"lpd_default": lpd_default}
    return obs, make_controller(controller, **kw)


def _solve_built(
    obs: Observer, ctrl: Controller, reference: Reference, duration: float, x0: Array,
    x_dot0: Array, parts: dict, sampling: tuple, pd_on: PdSource, label: str, damping: Array,
    **solve_kw: object,
) -> SimulationResult:  # fmt: skip
    """The sampled loop of :func:`simulate_sampled` / :func:`simulate_sampled_channel`, built
    (``parts``: its plant, disturbance and actuation as :class:`~omr_freq.sim.Loop` takes them;
    ``sampling``: Ts, design, sensors (None: ideal), seed, algebraic) and solved
    (:func:`solve_sampled` with ``damping`` and ``solve_kw``)."""
    Ts, design, sensors, seed, algebraic = sampling
    loop = Loop(
        obs, ctrl, reference, duration, x0, x_dot0, **parts,
        sampling=Sampling(Ts, design, Sensors() if sensors is None else sensors, seed, algebraic),
        pd_on=pd_on, label=label,
    )  # fmt: skip
    return solve_sampled(loop, damping=damping, **solve_kw)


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
    backend: Literal["numba", "scipy"] = "numba",
) -> SimulationResult:
    """The robot of Eq. (1) under a discrete observer and controller at sample time ``Ts``.

    Parameters
    ----------
    observer
        An :class:`~omr_freq.observers.Observer` of the three channels (name, ``wo``, initial
        estimates; its ``params`` are the nominal model of observer and controller), or a name.
    controller
        ``LPD`` / ``NPD`` instance or a name for :func:`~omr_freq.controllers.make_controller`.
    reference
        qd(t) (:class:`~omr_freq.models.signals.Reference`), evaluated at the samples.
    duration
        Final time in s, a whole number of samples.
    Ts
        Sample time in s (default 10 ms).
    design
        Discrete observer: ``"current"`` (default), ``"predictive"``, ``"zoh"``, ``"euler"``,
        ``"tustin"`` (:func:`omr_freq.discrete.discrete_observer`).
    q0, q_dot0
        Initial posture (m, m, rad) and velocity of the robot.
    disturbance
        Additive unknown disturbance d(t) (Sine, Ramp, or piecewise constant signals).
    sensors, actuators, friction, mismatch
        The robot as built (:mod:`omr_freq.actuation`); defaults are ideal.
    seed
        Seed of the pre-sampled noise.
    algebraic
        Tustin's tau feedthrough: ``"solve"`` the loop, or ``"delay"`` it by one sample.
    rtol, atol, max_steps, state_bound
        DOP853 tolerances of the plant between samples, its step budget per interval, and the
        largest |state| accepted before the run is declared diverged.
    label
        Stored in the result.
    lpd_default
        What ``controller="lpd"`` means (default the simulation LPD).
    pd_on
        ``"measured"``: the PD acts on the measured posture and velocity; ``"estimated"``: on
        TESO's estimates q^ and q'^ (:func:`check_pd_on`).
    allow_unstable
        Run a loop whose linearization (:func:`sampled_loop_stability`) is unstable instead of
        refusing it; ``result.stable`` then says False.
    backend
        ``"numba"`` (compiled) or ``"scipy"`` (``solve_ivp`` between samples).

    Raises
    ------
    UnstableLoopError
        The linearized loop is unstable (names Ts, wo, the spectral radius and the largest
        stable Ts).
    ParameterError
        Bad input (names the argument, its value and the fix).
    SimulationError
        Divergence or integrator failure, with the time.
    """
    obs, ctrl = _observer_controller(observer, CHANNELS, controller, lpd_default)
    mismatch = _checked_parts(mismatch, disturbance)
    check_pd_on(pd_on, linear_observer(obs).name, design)
    return _solve_built(
        obs, ctrl, reference, duration, _vector("q0", q0, 3, "m, m, rad"),
        _vector("q_dot0", q_dot0, 3, "m/s, m/s, rad/s"),
        dict(plant=mismatch.apply(obs.params), disturbance=disturbance,
             friction=WheelFriction() if friction is None else friction, actuation="voltage",
             actuators=Actuators() if actuators is None else actuators),
        (Ts, design, sensors, seed, algebraic), pd_on, label,
        np.diag(coriolis_matrix(obs.params, 0.0)), rtol=rtol, atol=atol, state_bound=state_bound,
        max_steps=max_steps, allow_unstable=allow_unstable, backend=backend,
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
    backend: Literal["numba", "scipy"] = "numba",
) -> SimulationResult:
    """One channel alone (Sec. 4.2), M_j q'' + F = tau, with the force held over each sample.

    Parameters are those of :func:`simulate_sampled`, and (as in
    :func:`omr_freq.simulate.simulate_channel`) ``disturbance`` the given signal, ``total``
    ``"given"`` (F is the signal) or ``"coupled"`` (F = C_jj q' + signal), ``channel``, ``x0``,
    ``x_dot0``. There are no wheels: no saturation or friction; the held signal is tau. The
    stability check takes the channel's damping C_jj for ``"coupled"``, none for ``"given"``.
    """
    check_choice("channel", channel, CHANNELS)
    check_choice("total", total, ("given", "coupled"))
    obs, ctrl = _observer_controller(observer, (channel,), controller, lpd_default)
    mismatch = ModelMismatch() if mismatch is None else mismatch
    if disturbance is not None and not isinstance(disturbance, Signal):
        raise ParameterError(f"`disturbance` must be a Signal or None, got {disturbance!r}")
    check_pd_on(pd_on, linear_observer(obs).name, design)
    j = CHANNELS.index(channel)
    c_jj = coriolis_matrix(obs.params, 0.0)[j, j]
    return _solve_built(
        obs, ctrl, reference, duration, _vector("x0", [x0], 1, "m"),
        _vector("x_dot0", [x_dot0], 1, "m/s"),
        dict(plant=mismatch.apply(obs.params), disturbance=disturbance, total=total,
             actuators=Actuators(delay_samples=delay_samples, observer_input=observer_input)),
        (Ts, design, sensors, seed, algebraic), pd_on, label,
        np.array([c_jj if total == "coupled" else 0.0]), rtol=rtol, atol=atol,
        state_bound=state_bound, max_steps=max_steps, allow_unstable=allow_unstable,
        backend=backend,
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
) -> SimulationResult:
    """A scenario of :mod:`omr_freq.scenarios` (a name or a Scenario), sampled.

    ``observer`` / ``controller`` default to the scenario's (``"lpd"`` means the scenario's LPD);
    ``duration`` shortens or lengthens the run; a random disturbance is drawn from ``seed`` as well.
    Channel scenarios take no friction and no saturation. ``pd_on`` and ``allow_unstable`` as
    for :func:`simulate_sampled`.
    """
    from omr_freq.studies.ren2020.scenarios import (  # the paper's study, lazily
        SCENARIO_NAMES,
        Scenario,
        scenario,
    )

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
