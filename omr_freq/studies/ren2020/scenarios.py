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

from dataclasses import dataclass, replace
from functools import cache
from types import MappingProxyType
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from omr_freq.controllers.pd import LPD, LPD_EXPERIMENT, LPD_SIMULATION, Controller, make_controller
from omr_freq.errors import ParameterError, check_choice, check_positive
from omr_freq.models.signals import (  # re-exported: the paper's scenarios are built from them
    CircleReference,
    ConstantReference,
    HeldGaussian,
    Ramp,
    Sine,
    SquareReference,
    Step,
)
from omr_freq.observers.continuous import Observer
from omr_freq.observers.tuning import ObserverTuning
from omr_freq.params import ALL_OBSERVERS, CHANNELS, OBSERVERS, Channel, ObserverName, RobotParams
from omr_freq.sim.wrappers import (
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
    robot
        The robot simulated and modelled (None: the paper's, Table 1); a robot file's
        (:mod:`omr_freq.robotfile`) through ``dataclasses.replace``.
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
    robot: RobotParams | None = None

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
        if self.robot is not None and not isinstance(self.robot, RobotParams):
            raise ParameterError(f"`robot` must be a RobotParams or None, got {self.robot!r}")

    @property
    def channels(self) -> tuple[Channel, ...]:
        """The channels simulated."""
        return CHANNELS if self.model == "robot" else (self.channel,)

    def observer(
        self,
        name: ObserverName,
        params: RobotParams | None = None,
        tuning: ObserverTuning | None = None,
    ) -> Observer:
        """Observer ``name`` (the paper's three or a rival, with ``tuning``: default its
        defaults) with this scenario's bandwidth and initial estimates."""
        name = check_choice("observer", name, ALL_OBSERVERS, ignore_case=True)  # type: ignore[assignment]
        return Observer(
            name,
            wo=self.wo,
            params=params or self.robot or RobotParams(),
            channels=self.channels,
            q_hat0=self.q_hat0,
            q_dot_hat0=self.q_dot_hat0,
            F_hat0=self.F_hat0,
            tuning=tuning or ObserverTuning(),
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
    """The scenario called ``name`` (see :data:`SCENARIO_NAMES`; any case)."""
    return SCENARIOS[check_choice("scenario", name, SCENARIO_NAMES, ignore_case=True)]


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
    backend: str = "auto",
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
    backend
        ``"auto"`` (compiled where the signals tabulate), ``"numba"``, ``"scipy"`` or
        ``"control"`` (:func:`omr_freq.sim.solve`).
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
        backend=backend,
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
    backend: str,
) -> SimulationResult:
    return run(
        scenario(name), observer, controller, seed=seed, rtol=rtol, atol=atol, dt_output=dt_output,
        backend=backend,
    )  # fmt: skip


def run_scenario(
    name: str,
    observer: ObserverName | None = None,
    controller: str | Controller | None = None,
    seed: int | None = None,
    *,
    rtol: float = 1e-9,
    atol: float = 1e-10,
    dt_output: float | None = None,
    backend: str = "auto",
) -> SimulationResult:
    """Run a registered scenario by name; results are cached (they are immutable).

    Parameters
    ----------
    name
        One of :data:`SCENARIO_NAMES`.
    observer, controller, seed, rtol, atol, dt_output, backend
        As in :func:`run`; ``observer`` is a name here (so the call can be cached).

    Raises
    ------
    ParameterError
        Unknown scenario, observer or controller.
    """
    name = check_choice("scenario", name, SCENARIO_NAMES, ignore_case=True)
    if observer is not None:
        observer = check_choice("observer", observer, OBSERVERS, ignore_case=True)  # type: ignore[assignment]
    if controller is not None:
        make_controller(controller)  # validate before caching
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer)):
        raise ParameterError(f"`seed` must be an integer or None, got {seed!r}")
    return _run_cached(
        name, observer, controller, None if seed is None else int(seed), float(rtol),
        float(atol), dt_output, str(backend),
    )  # fmt: skip
