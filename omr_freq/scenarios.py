"""The paper's time-domain scenarios as frozen data, and how to run them.

Names (a public contract, used by the CLI and the claims):

==================== ========================== ==========================================
name                 paper                      what
==================== ========================== ==========================================
``peaking-posture``  Fig. 6 (Sec. 4.2.1 case 1) x channel, f_x = 10 N step, x~(0) = 0.2 m
``peaking-velocity`` Fig. 7 (case 2)            as above and x~'(0) = 0.2 m/s
``sinusoid``         Fig. 8 (Sec. 4.2.2)        x channel, f_x = 2 sin(t) N
``stochastic``       Fig. 9 (Sec. 4.2.3)        x channel, d_x = 5 + 2 r(t) N, xd = 0
``circle``           Eq. (37), Fig. 11, Table 2 robot, 30 s, q(0) = [0.8, 0, 0]
``square``           Eqs. (38)-(40), Table 3    robot, 40 s, q(0) = 0
==================== ========================== ==========================================

Choices the paper leaves open, made here and stated once:

* Sec. 4.2 (x channel): the robot starts at x(0) = 0.2 m (and x'(0) = 0.2 m/s in case 2) with the
  observer's estimates at zero, so the estimation errors are those of the paper; xd = 0 (given for
  Fig. 9, assumed for Figs. 6-8: the estimation errors do not depend on it when F is given).
  Durations 5 s (Figs. 6-7), 20 s (Fig. 8), 10 s (Fig. 9).
* Fig. 9: r(t) is held constant over a 0.01 s grid (MATLAB's ``randn`` per fixed step; the step is
  not given), pre-sampled from ``numpy.random.default_rng(seed)`` so every integrator sees the same
  signal; the seed is 0 unless given. The total disturbance is F_x = C_11 x' + d_x (``total =
  "coupled"``, the paper writes d_x, the unknown part of Eq. 1); ``total="given"`` is the other
  reading.
* Circle: 30 s (one lap). Both robot scenarios: d = 0, so F = C(theta') q' only; zero initial
  estimates, so TESO starts with a 0.8 m posture error in x on the circle.
* Default gains: LPD (81, 18) in Sec. 4.2, (32, 5.02) for the robot scenarios; NPD of Sec. 5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cache, cached_property
from types import MappingProxyType
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .controllers import LPD, LPD_EXPERIMENT, LPD_SIMULATION, Controller, make_controller
from .errors import ParameterError, check_choice, check_positive
from .observers import Observer
from .params import CHANNELS, OBSERVERS, Channel, ObserverName, RobotParams
from .simulate import (
    AdditiveDisturbance,
    Reference,
    RobotDisturbance,
    Signal,
    SimulationResult,
    simulate,
    simulate_channel,
)

__all__ = [
    "SCENARIOS",
    "SCENARIO_NAMES",
    "CircleReference",
    "ConstantReference",
    "HeldGaussian",
    "Ramp",
    "Scenario",
    "Sine",
    "SquareReference",
    "Step",
    "run",
    "run_scenario",
    "scenario",
]

Array = NDArray[np.float64]


def _finite(name: str, value: object) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"`{name}` must be a finite number, got {value!r}") from None
    if not math.isfinite(v):
        raise ParameterError(f"`{name}` must be a finite number, got {v!r}")
    return v


def _pick(t: float | Array, piece_time: float | None) -> float | Array:
    return t if piece_time is None else piece_time


# --- signals -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Step:
    """``value`` for t >= ``t0``, zero before (N or N m)."""

    value: float
    t0: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", _finite("value", self.value))
        object.__setattr__(self, "t0", _finite("t0", self.t0))

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """The step instant, if after t = 0."""
        return (self.t0,) if self.t0 > 0 else ()

    def __call__(self, t: float | Array, piece_time: float | None = None) -> float | Array:
        on = np.asarray(_pick(t, piece_time)) >= self.t0
        return np.where(on, self.value, 0.0) * np.ones(np.shape(t))

    def derivative(self, t: float | Array, piece_time: float | None = None) -> float | Array:
        """Zero between steps (the jump itself is excluded, as a breakpoint)."""
        return np.zeros(np.shape(t))


@dataclass(frozen=True)
class Sine:
    """offset + amplitude sin(omega t + phase)."""

    amplitude: float
    omega: float = 1.0
    phase: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        for f in ("amplitude", "omega", "phase", "offset"):
            object.__setattr__(self, f, _finite(f, getattr(self, f)))

    breakpoints: tuple[float, ...] = ()

    def __call__(self, t: float | Array, piece_time: float | None = None) -> float | Array:
        return self.offset + self.amplitude * np.sin(self.omega * np.asarray(t) + self.phase)

    def derivative(self, t: float | Array, piece_time: float | None = None) -> float | Array:
        """amplitude omega cos(omega t + phase)."""
        return self.amplitude * self.omega * np.cos(self.omega * np.asarray(t) + self.phase)

    def smooth_part(self) -> tuple[float, float, float, float, float]:
        """(offset, slope, amplitude, omega, phase) of the compiled disturbance table."""
        return (self.offset, 0.0, self.amplitude, self.omega, self.phase)


@dataclass(frozen=True)
class Ramp:
    """offset + slope t (a disturbance with constant derivative, for Theorem 1)."""

    slope: float
    offset: float = 0.0
    breakpoints: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "slope", _finite("slope", self.slope))
        object.__setattr__(self, "offset", _finite("offset", self.offset))

    def __call__(self, t: float | Array, piece_time: float | None = None) -> float | Array:
        return self.offset + self.slope * np.asarray(t, dtype=float)

    def derivative(self, t: float | Array, piece_time: float | None = None) -> float | Array:
        """The slope."""
        return self.slope * np.ones(np.shape(t))

    def smooth_part(self) -> tuple[float, float, float, float, float]:
        """(offset, slope, amplitude, omega, phase) of the compiled disturbance table."""
        return (self.offset, self.slope, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class HeldGaussian:
    """mean + std r_k on [k hold, (k + 1) hold), r_k standard normal, pre-sampled from ``seed``.

    Parameters
    ----------
    mean, std
        Offset and scale (Fig. 9: 5 and 2 N).
    hold
        Hold time of each sample in s (0.01 s here; the paper does not give it).
    duration
        Samples are drawn for [0, duration); later times keep the last sample.
    seed
        ``numpy.random.default_rng`` seed: the signal is a deterministic function of time.
    """

    mean: float
    std: float
    hold: float = 0.01
    duration: float = 10.0
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "mean", _finite("mean", self.mean))
        object.__setattr__(self, "std", _finite("std", self.std))
        check_positive("hold", self.hold, "s")
        check_positive("duration", self.duration, "s")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise ParameterError(f"`seed` must be an integer, got {self.seed!r}")

    @property
    def n_samples(self) -> int:
        """Number of held samples covering [0, duration)."""
        return max(1, math.ceil(self.duration / self.hold - 1e-9))

    @cached_property
    def samples(self) -> Array:
        """The held values mean + std r_k, read-only."""
        r = np.random.default_rng(int(self.seed)).standard_normal(self.n_samples)
        out = self.mean + self.std * r
        out.setflags(write=False)
        return out

    @property
    def breakpoints(self) -> tuple[float, ...]:  # type: ignore[override]
        """The hold instants k hold, k = 1 .. n - 1."""
        return tuple(k * self.hold for k in range(1, self.n_samples))

    @cached_property
    def _edges(self) -> Array:
        return np.asarray(self.breakpoints, dtype=float)

    def __call__(self, t: float | Array, piece_time: float | None = None) -> float | Array:
        # Sample k holds from the k-th breakpoint on: counting breakpoints <= t is exact at the
        # hold instants (floor(t / hold) is not: 0.03 / 0.01 = 2.9999999999999996).
        k = np.searchsorted(self._edges, np.asarray(_pick(t, piece_time), dtype=float), "right")
        vals = self.samples[k]
        return vals * np.ones(np.shape(t)) if np.ndim(vals) == 0 else vals

    def derivative(self, t: float | Array, piece_time: float | None = None) -> float | Array:
        """Zero within each hold interval (the jumps are breakpoints, F' is unbounded there)."""
        return np.zeros(np.shape(t))


# --- references --------------------------------------------------------------------------------


@dataclass(frozen=True)
class ConstantReference:
    """qd = ``value`` (one entry per channel), qd' = qd'' = 0."""

    value: tuple[float, ...] = (0.0,)
    breakpoints: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "value", tuple(_finite("value", v) for v in np.atleast_1d(self.value))
        )

    def __call__(
        self, t: float | Array, piece_time: float | None = None
    ) -> tuple[Array, Array, Array]:
        v = np.asarray(self.value)
        if np.ndim(t) == 0:
            return v.copy(), np.zeros_like(v), np.zeros_like(v)
        shape = (v.size, np.size(t))
        return np.broadcast_to(v[:, None], shape).copy(), np.zeros(shape), np.zeros(shape)


@dataclass(frozen=True)
class CircleReference:
    """Eq. (37): xd = R cos(w t), yd = R sin(w t), thetad = w_theta t (R = 0.8 m, w = pi/15,
    w_theta = pi/20 rad/s)."""

    radius: float = 0.8
    omega: float = math.pi / 15.0
    omega_theta: float = math.pi / 20.0
    breakpoints: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        check_positive("radius", self.radius, "m")
        object.__setattr__(self, "omega", _finite("omega", self.omega))
        object.__setattr__(self, "omega_theta", _finite("omega_theta", self.omega_theta))

    def __call__(
        self, t: float | Array, piece_time: float | None = None
    ) -> tuple[Array, Array, Array]:
        t = np.asarray(t, dtype=float)
        R, w, wt = self.radius, self.omega, self.omega_theta
        c, s = np.cos(w * t), np.sin(w * t)
        zero = np.zeros_like(t)
        return (
            np.array([R * c, R * s, wt * t]),
            np.array([-R * w * s, R * w * c, wt + zero]),
            np.array([-R * w * w * c, -R * w * w * s, zero]),
        )

    def table(self, edges: Array) -> Array:
        """Rows [a, b, t_k, c, s, w] per segment and channel of the compiled reference table."""
        tab = np.zeros((len(edges) - 1, 3, 6))
        tab[:, 0, 3], tab[:, 0, 5] = self.radius, self.omega
        tab[:, 1, 4], tab[:, 1, 5] = self.radius, self.omega
        tab[:, 2, 1] = self.omega_theta
        return tab


@dataclass(frozen=True)
class SquareReference:
    """Eqs. (38)-(40): a square of side ``side`` m at ``side/period`` m/s, turning by pi along the
    2nd and 4th sides; corners at t = period, 2 period, 3 period; at rest at (0, 0, 2 pi) after
    4 period.

    The reference velocity jumps at each corner; qd'' is zero inside the pieces (the impulses at
    the corners are not fed to the controller, as in the paper's law (11)).
    """

    side: float = 1.0
    period: float = 10.0

    def __post_init__(self) -> None:
        check_positive("side", self.side, "m")
        check_positive("period", self.period, "s")

    @property
    def breakpoints(self) -> tuple[float, ...]:  # type: ignore[override]
        """The three corners and the end of the last side."""
        return tuple(k * self.period for k in (1, 2, 3, 4))

    def _piece(self, t: float | Array, piece_time: float | None) -> Array:
        # Count the corners <= t (exact at the corners, unlike floor(t / period)).
        edges = np.asarray(self.breakpoints)
        return np.searchsorted(edges, np.asarray(_pick(t, piece_time), dtype=float), "right")

    def __call__(
        self, t: float | Array, piece_time: float | None = None
    ) -> tuple[Array, Array, Array]:
        t = np.asarray(t, dtype=float)
        k = np.broadcast_to(self._piece(t, piece_time), t.shape)
        L, P = self.side, self.period
        v, w = L / P, math.pi / P
        tau = t - k * P  # time within the piece
        # Per piece: start point and velocity of (x, y, theta).
        start = np.array(
            [
                [0.0, 0.0, 0.0],
                [L, 0.0, 0.0],
                [L, L, math.pi],
                [0.0, L, math.pi],
                [0.0, 0.0, 2 * math.pi],
            ]
        )
        vel = np.array([[v, 0.0, 0.0], [0.0, v, w], [-v, 0.0, 0.0], [0.0, -v, w], [0.0, 0.0, 0.0]])
        qd_dot = vel[k].T if t.ndim else vel[int(k)]
        qd = (start[k] + vel[k] * tau[..., None]).T if t.ndim else start[int(k)] + vel[int(k)] * tau
        return np.asarray(qd, dtype=float), np.asarray(qd_dot, dtype=float), np.zeros_like(qd)


# --- scenarios ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Scenario:
    """One time-domain scenario of the paper.

    Attributes
    ----------
    name, title, source
        Contract name, display title, where it stands in the paper.
    model
        ``"channel"`` (Sec. 4.2: one channel alone) or ``"robot"`` (Eq. 1).
    duration
        Final time in s.
    reference
        qd(t).
    disturbance
        A :class:`~omr_freq.simulate.Signal` (channel) or
        :class:`~omr_freq.simulate.RobotDisturbance` (robot), or None.
    total
        Channel model only: ``"given"`` (F is the signal) or ``"coupled"`` (F = C_jj q' + signal).
    q0, q_dot0
        Initial posture and velocity of the plant (one entry per channel).
    q_hat0, q_dot_hat0, F_hat0
        The observer's initial estimates (one entry per channel).
    wo
        Observer bandwidth in rad/s.
    lpd
        What ``controller="lpd"`` means here.
    default_observer, default_controller
        Used when ``run`` is not told otherwise.
    channel
        The channel of a channel scenario.
    dt_output
        Output grid step in s.
    notes
        Choices made where the paper is silent.
    """

    name: str
    title: str
    source: str
    model: Literal["channel", "robot"]
    duration: float
    reference: Reference
    disturbance: Signal | RobotDisturbance | None
    q0: tuple[float, ...]
    q_dot0: tuple[float, ...]
    total: Literal["given", "coupled"] = "given"
    q_hat0: tuple[float, ...] | None = None
    q_dot_hat0: tuple[float, ...] | None = None
    F_hat0: tuple[float, ...] | None = None
    wo: float = 5.0
    lpd: LPD = LPD_SIMULATION
    default_observer: ObserverName = "seso"
    default_controller: str = "lpd"
    channel: Channel = "x"
    dt_output: float = 1e-3
    notes: str = ""

    def __post_init__(self) -> None:
        check_choice("model", self.model, ("channel", "robot"))
        check_choice("total", self.total, ("given", "coupled"))
        check_choice("channel", self.channel, CHANNELS)
        check_choice("default_observer", self.default_observer, OBSERVERS)
        make_controller(self.default_controller)
        check_positive("duration", self.duration, "s")
        check_positive("wo", self.wo, "rad/s")
        check_positive("dt_output", self.dt_output, "s")
        n = 3 if self.model == "robot" else 1
        for f in ("q0", "q_dot0", "q_hat0", "q_dot_hat0", "F_hat0"):
            v = getattr(self, f)
            if v is None and f in ("q0", "q_dot0"):
                raise ParameterError(f"`{f}` is required")
            if v is not None:
                arr = np.atleast_1d(np.asarray(v, dtype=float))
                if arr.shape != (n,) or not np.all(np.isfinite(arr)):
                    raise ParameterError(
                        f"`{f}` must be {n} finite number(s) for a {self.model} scenario, got {v!r}"
                    )
                object.__setattr__(self, f, tuple(float(x) for x in arr))
        if not isinstance(self.lpd, LPD):
            raise ParameterError(f"`lpd` must be an LPD, got {self.lpd!r}")

    @property
    def channels(self) -> tuple[Channel, ...]:
        """The channels simulated."""
        return CHANNELS if self.model == "robot" else (self.channel,)

    def observer(self, name: ObserverName, params: RobotParams | None = None) -> Observer:
        """Observer ``name`` with this scenario's bandwidth and initial estimates."""
        check_choice("observer", name, OBSERVERS)
        return Observer(
            name,
            wo=self.wo,
            params=params or RobotParams(),
            channels=self.channels,
            q_hat0=self.q_hat0,
            q_dot_hat0=self.q_dot_hat0,
            F_hat0=self.F_hat0,
        )

    def with_seed(self, seed: int) -> Scenario:
        """The same scenario with a sampled disturbance drawn from ``seed`` (others unchanged)."""
        if isinstance(self.disturbance, HeldGaussian):
            return replace(self, disturbance=replace(self.disturbance, seed=seed))
        return self

    @property
    def seeded(self) -> bool:
        """True when the disturbance is random (pre-sampled from a seed)."""
        return isinstance(self.disturbance, HeldGaussian)


def _x_channel(name: str, title: str, source: str, duration: float, dist: Signal, **kw) -> Scenario:
    return Scenario(
        name=name,
        title=title,
        source=source,
        model="channel",
        duration=duration,
        reference=ConstantReference((0.0,)),
        disturbance=dist,
        q0=kw.pop("q0", (0.0,)),
        q_dot0=kw.pop("q_dot0", (0.0,)),
        **kw,
    )


_SEC42 = (
    "x channel alone (M_1 x'' + f_x = tau_x), xd = 0, wo = 5 rad/s, LPD Kp = 81, Kd = 18; "
    "estimates start at zero, the robot at the stated errors."
)

_ALL = (
    _x_channel(
        "peaking-posture",
        "Initial peaking, posture estimation error 0.2 m",
        "Fig. 6, Sec. 4.2.1 case 1",
        5.0,
        Step(10.0),
        q0=(0.2,),
        notes=_SEC42 + " f_x = 10 N from t = 0; x(0) = 0.2 m, x'(0) = 0.",
    ),
    _x_channel(
        "peaking-velocity",
        "Initial peaking, posture 0.2 m and velocity 0.2 m/s estimation errors",
        "Fig. 7, Sec. 4.2.1 case 2",
        5.0,
        Step(10.0),
        q0=(0.2,),
        q_dot0=(0.2,),
        notes=_SEC42 + " f_x = 10 N from t = 0; x(0) = 0.2 m, x'(0) = 0.2 m/s.",
    ),
    _x_channel(
        "sinusoid",
        "Estimation accuracy, f_x = 2 sin(t) N",
        "Fig. 8, Sec. 4.2.2",
        20.0,
        Sine(2.0, 1.0),
        notes=_SEC42 + " Zero initial errors; 20 s.",
    ),
    _x_channel(
        "stochastic",
        "Stochastic disturbance d_x = 5 + 2 r(t) N",
        "Fig. 9, Sec. 4.2.3",
        10.0,
        HeldGaussian(5.0, 2.0, hold=0.01, duration=10.0, seed=0),
        total="coupled",
        notes=_SEC42 + " r(t) standard normal held over 0.01 s, numpy default_rng(seed = 0); "
        "F_x = C_11 x' + d_x (total = 'coupled').",
    ),
    Scenario(
        name="circle",
        title="Circle trajectory (Eq. 37)",
        source="Eq. (37), Fig. 11, Table 2",
        model="robot",
        duration=30.0,
        reference=CircleReference(),
        disturbance=None,
        q0=(0.8, 0.0, 0.0),
        q_dot0=(0.0, 0.0, 0.0),
        lpd=LPD_EXPERIMENT,
        default_controller="npd",
        notes="One lap (30 s); d = 0 (F = C q'); robot at rest at q(0) = [0.8, 0, 0]; zero "
        "initial estimates (TESO: 0.8 m posture error in x). LPD Kp = 32, Kd = 5.02.",
    ),
    Scenario(
        name="square",
        title="Square trajectory (Eqs. 38-40)",
        source="Eqs. (38)-(40), Fig. 12, Table 3",
        model="robot",
        duration=40.0,
        reference=SquareReference(),
        disturbance=None,
        q0=(0.0, 0.0, 0.0),
        q_dot0=(0.0, 0.0, 0.0),
        lpd=LPD_EXPERIMENT,
        default_controller="npd",
        notes="40 s, corners at 10, 20, 30 s integrated piece by piece; d = 0; q(0) = 0. "
        "LPD Kp = 32, Kd = 5.02.",
    ),
)

#: The scenarios by name (read-only).
SCENARIOS: MappingProxyType[str, Scenario] = MappingProxyType({s.name: s for s in _ALL})
#: The contract names, in the paper's order.
SCENARIO_NAMES: tuple[str, ...] = tuple(SCENARIOS)


def scenario(name: str) -> Scenario:
    """The scenario called ``name`` (see :data:`SCENARIO_NAMES`)."""
    check_choice("scenario", name, SCENARIO_NAMES)
    return SCENARIOS[name]


def run(
    sc: Scenario,
    observer: ObserverName | Observer | None = None,
    controller: str | Controller | None = None,
    *,
    seed: int | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-10,
    dt_output: float | None = None,
    u_limit: float | None = None,
) -> SimulationResult:
    """Simulate a :class:`Scenario` (registered or not).

    Parameters
    ----------
    sc
        The scenario.
    observer
        ``"teso"``, ``"reso"``, ``"seso"`` (built with the scenario's ``wo`` and initial
        estimates) or an Observer; default the scenario's.
    controller
        ``"lpd"`` (the scenario's LPD gains), ``"lpd-sim"``, ``"lpd-exp"``, ``"npd"`` or an
        instance; default the scenario's.
    seed
        Seed of a random disturbance (ignored by deterministic scenarios).
    rtol, atol, dt_output, u_limit
        Passed to the simulator (``u_limit`` robot only).
    """
    if not isinstance(sc, Scenario):
        raise ParameterError(f"`sc` must be a Scenario, got {sc!r}")
    if seed is not None:
        sc = sc.with_seed(seed)
    obs = (
        sc.observer(observer or sc.default_observer)
        if not isinstance(observer, Observer)
        else observer
    )
    ctrl = make_controller(controller or sc.default_controller, lpd_default=sc.lpd)
    common = dict(
        duration=sc.duration,
        rtol=rtol,
        atol=atol,
        dt_output=sc.dt_output if dt_output is None else dt_output,
        label=sc.name,
    )
    if sc.model == "robot":
        dist = sc.disturbance
        if dist is not None and not isinstance(dist, RobotDisturbance):
            dist = AdditiveDisturbance(x=dist)  # a bare Signal acts on x
        return simulate(
            obs, ctrl, sc.reference, q0=sc.q0, q_dot0=sc.q_dot0, disturbance=dist,
            u_limit=u_limit, **common,
        )  # fmt: skip
    if u_limit is not None:
        raise ParameterError("`u_limit` applies to robot scenarios only (a channel has no wheels)")
    return simulate_channel(
        obs, ctrl, sc.reference, disturbance=sc.disturbance, total=sc.total, channel=sc.channel,
        x0=sc.q0[0], x_dot0=sc.q_dot0[0], **common,
    )  # fmt: skip


@cache
def _run_cached(
    name: str,
    observer: str | None,
    controller: str | Controller | None,
    seed: int | None,
    rtol: float,
    atol: float,
    dt_output: float | None,
) -> SimulationResult:
    return run(
        scenario(name), observer, controller, seed=seed, rtol=rtol, atol=atol, dt_output=dt_output
    )


def run_scenario(
    name: str,
    observer: ObserverName | None = None,
    controller: str | Controller | None = None,
    seed: int | None = None,
    *,
    rtol: float = 1e-9,
    atol: float = 1e-10,
    dt_output: float | None = None,
) -> SimulationResult:
    """Run a registered scenario by name; results are cached (they are immutable).

    Parameters
    ----------
    name
        One of :data:`SCENARIO_NAMES`.
    observer, controller, seed, rtol, atol, dt_output
        As in :func:`run`; ``observer`` is a name here (so the call can be cached).

    Raises
    ------
    ParameterError
        Unknown scenario, observer or controller.
    """
    check_choice("scenario", name, SCENARIO_NAMES)
    if observer is not None:
        check_choice("observer", observer, OBSERVERS)
    if controller is not None:
        make_controller(controller)  # validate before caching
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer)):
        raise ParameterError(f"`seed` must be an integer or None, got {seed!r}")
    return _run_cached(
        name, observer, controller, None if seed is None else int(seed), float(rtol),
        float(atol), dt_output,
    )  # fmt: skip
