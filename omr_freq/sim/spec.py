"""The problem and its options: a :class:`Loop` (what is simulated) and :class:`SolveOptions` (how).

A loop is the robot of Eq. (1), one channel of it (Sec. 4.2), or the two-link arm
(:mod:`omr_freq.models.arm`, per joint M_j q_j'' + F_j = tau_j; torques applied exactly,
continuous or sampled with joint encoders) closed by an observer and a
controller around a reference, with an optional external disturbance, wheel friction, an
actuation path (force applied exactly, or wheel voltages through the true robot's B(theta), with
saturation) and, for the robot as built, sampling (:class:`Sampling`: a discrete observer and
controller at Ts, sensors with noise and a velocity filter, a transport delay). It is validated
on construction and holds no arrays: :mod:`omr_freq.sim.pack` turns it into what the kernels read.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields, is_dataclass, replace
from functools import cached_property
from typing import Any, Literal, TypeVar

import numpy as np

from omr_freq.controllers.pd import LPD, NPD
from omr_freq.errors import ParameterError, check_choice, check_positive
from omr_freq.models.actuation import Actuators, Sensors, WheelFriction
from omr_freq.models.arm import ARM_CHANNELS, ArmParams
from omr_freq.observers.continuous import Observer
from omr_freq.observers.designs import DESIGNS, Design, check_Ts
from omr_freq.params import CHANNELS, PlantModel, RobotParams

__all__ = ["BACKENDS", "Loop", "Sampling", "SolveOptions"]

#: Backends of :func:`omr_freq.sim.solve`.
BACKENDS: tuple[str, ...] = ("numba", "scipy", "control")
#: solve_ivp's methods (the scipy backend); the numba backend runs RK45 and DOP853.
SCIPY_METHODS: tuple[str, ...] = ("DOP853", "RK45", "RK23", "Radau", "BDF", "LSODA")

T = TypeVar("T")


def deeply_frozen(value: object, depth: int = 0) -> bool:
    """True when ``value`` cannot change after it was made: None, numbers, strings, tuples of
    such and the toolkit's own frozen dataclasses of such (no attribute beyond their fields but
    cached properties). A list, a dict, an array, a function, any other object and any class
    of the user's (a frozen reference whose ``__call__`` reads a global) might change, so it is
    not."""
    if value is None or isinstance(value, bool | int | float | complex | str | bytes | np.generic):
        return True
    if depth > 12:  # a structure this deep is not one of the toolkit's; do not trust it
        return False
    if isinstance(value, tuple | frozenset):
        return all(deeply_frozen(v, depth + 1) for v in value)
    cls = type(value)
    if not (is_dataclass(value) and cls.__module__.startswith("omr_freq.")):
        return False
    if not cls.__dataclass_params__.frozen:  # type: ignore[attr-defined]
        return False
    names = {f.name for f in fields(value)}
    if any(k not in names and not isinstance(getattr(cls, k, None), cached_property)
           for k in vars(value)):  # fmt: skip
        return False  # an attribute set behind the dataclass's back
    return all(deeply_frozen(getattr(value, name), depth + 1) for name in names)


def _tuple(name: str, value: object, n: int, unit: str) -> tuple[float, ...]:
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise ParameterError(f"`{name}` must be {n} numbers in {unit}, got {value!r}") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ParameterError(f"`{name}` must be {n} finite numbers in {unit}, got {value!r}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class Sampling:
    """The discrete half of the robot as built: sample time, observer design, sensors.

    Parameters
    ----------
    Ts
        Sample time in s.
    design
        Discrete observer (:func:`omr_freq.discrete.discrete_observer`): ``"current"``,
        ``"predictive"``, ``"zoh"``, ``"euler"`` or ``"tustin"``.
    sensors
        What is measured, with which noise, and how the velocity is formed.
    seed
        Seed of the pre-sampled sensor noise.
    algebraic
        A tau feedthrough of the discrete observer (Tustin): ``"solve"`` the loop per channel, or
        ``"delay"`` it by one sample.
    """

    Ts: float = 0.01
    design: Design = "current"
    sensors: Sensors = field(default_factory=Sensors)
    seed: int = 0
    algebraic: Literal["solve", "delay"] = "solve"

    def __post_init__(self) -> None:
        object.__setattr__(self, "Ts", check_Ts(self.Ts))
        check_choice("design", self.design, DESIGNS)
        if not isinstance(self.sensors, Sensors):
            raise ParameterError(f"`sensors` must be a Sensors, got {self.sensors!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise ParameterError(f"`seed` must be a non-negative integer, got {self.seed!r}")
        if self.seed < 0:
            raise ParameterError(f"`seed` must be a non-negative integer, got {self.seed!r}")
        object.__setattr__(self, "seed", int(self.seed))
        check_choice("algebraic", self.algebraic, ("solve", "delay"))


@dataclass(frozen=True)
class Loop:
    """One closed loop to simulate.

    Parameters
    ----------
    observer
        The observer, with its bandwidth, its nominal model (``params``, which the controller
        uses too), its channels (three: the robot; one: that channel alone; the arm's joints q1,
        q2 with an ArmParams model: the arm) and initial estimates.
    controller
        An :class:`~omr_freq.controllers.LPD` or :class:`~omr_freq.controllers.NPD`.
    reference
        qd(t): a reference of :mod:`omr_freq.scenarios` / :mod:`omr_freq.simulate` (one entry per
        channel).
    duration
        Final time T in s.
    q0, q_dot0
        Initial posture and velocity of the plant, one entry per channel (the arm: joint
        angles in rad, rates in rad/s).
    plant
        The simulated robot (default: the observer's nominal model). A channel loop reads M_j and
        C_jj of it. For an observer of the arm's joints (``ArmParams`` nominal model), an
        :class:`~omr_freq.models.arm.ArmParams` (default the observer's).
    disturbance
        External disturbance: an ``AdditiveDisturbance`` of signals (robot), a
        ``JointDisturbance`` (the arm's joint torques), or one signal (channel); None for none.
    total
        Channel loops: ``"given"`` (F is the signal) or ``"coupled"`` (F = C_jj q' + signal).
    friction
        Wheel friction of the robot.
    actuation
        ``"force"``: the commanded force is applied exactly (B(theta) known); ``"voltage"``: the
        wheels receive u = B_nominal(theta)^-1 tau through the true robot's B(theta).
    actuators
        Voltage saturation (robot), and with sampling the transport delay and what the observer
        is told.
    sampling
        None: the continuous loop; a :class:`Sampling`: the sampled-data loop.
    pd_on
        ``"measured"``: the PD acts on the measured q and q'; ``"estimated"``: on the observer's
        estimates (TESO, which estimates both).
    label
        Free text stored in the result.
    """

    observer: Observer
    controller: LPD | NPD
    reference: object
    duration: float
    q0: tuple[float, ...] | None = None
    q_dot0: tuple[float, ...] | None = None
    plant: RobotParams | PlantModel | ArmParams | None = None
    disturbance: object = None
    total: Literal["given", "coupled"] = "given"
    friction: WheelFriction = field(default_factory=WheelFriction)
    actuation: Literal["force", "voltage"] = "force"
    actuators: Actuators = field(default_factory=Actuators)
    sampling: Sampling | None = None
    pd_on: Literal["measured", "estimated"] = "measured"
    label: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.observer, Observer):
            raise ParameterError(f"`observer` must be an Observer, got {self.observer!r}")
        if not isinstance(self.controller, LPD | NPD):
            raise ParameterError(f"`controller` must be an LPD or an NPD, got {self.controller!r}")
        n = len(self.observer.channels)
        self._check_plant(n)
        object.__setattr__(self, "duration", check_positive("duration", self.duration, "s"))
        units = "rad" if self.observer.is_arm else ("m, m, rad" if n == 3 else "m or rad")
        for name, unit in (("q0", units), ("q_dot0", units + " per s")):
            value = getattr(self, name)
            object.__setattr__(self, name, _tuple(name, (0.0,) * n if value is None else value,
                                                  n, unit))  # fmt: skip
        if not callable(self.reference) or not hasattr(self.reference, "breakpoints"):
            raise ParameterError(
                "`reference` must be a Reference: callable (t, piece_time) -> (qd, qd', qd'') "
                f"with a `breakpoints` tuple, got {self.reference!r}; wrap plain functions with "
                "FunctionReference"
            )
        try:
            values = self.reference(0.0, None)
        except Exception as exc:
            raise ParameterError(f"`reference` failed at t = 0: {exc}") from exc
        for name, v in zip(("qd", "qd_dot", "qd_ddot"), values, strict=True):
            if np.shape(v) != (n,):
                raise ParameterError(
                    f"`reference` must give {name} with shape ({n},) for a scalar t, got "
                    f"{np.shape(v)}"
                )
        check_choice("total", self.total, ("given", "coupled"))
        check_choice("actuation", self.actuation, ("force", "voltage"))
        check_choice("pd_on", self.pd_on, ("measured", "estimated"))
        for name, cls in (("friction", WheelFriction), ("actuators", Actuators)):
            if not isinstance(getattr(self, name), cls):
                raise ParameterError(
                    f"`{name}` must be a {cls.__name__}, got {getattr(self, name)!r}"
                )
        if self.sampling is not None and not isinstance(self.sampling, Sampling):
            raise ParameterError(f"`sampling` must be a Sampling or None, got {self.sampling!r}")
        self._check_combinations(n)
        object.__setattr__(self, "_memo", {})  # see memo(); not a field: no eq, repr or replace

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_memo"] = {}  # a copy or a pickle (a worker's) makes its own
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    def memo(self, key: str, make: Callable[[Loop], T]) -> T:
        """``make(self)``, made once per ``key`` if the loop is deeply frozen, else every call.

        A loop is a value: what is computed from it alone (the kernel arrays
        :func:`omr_freq.sim.solve` packs it into) is the same on every call, so a loop solved
        again (a sweep's repeats, a benchmark's) packs once, as a python-control system is built
        once and simulated many times. A loop holding anything that could change after it was made
        (a plain function as the reference, a list, an array; see :func:`deeply_frozen`) is
        computed anew each call. ``make`` must not return anything its callers change.
        """
        memo: dict[str | None, Any] = self.__dict__.setdefault("_memo", {})
        if key in memo:
            return memo[key]
        if None not in memo:  # whether the loop is deeply frozen, found once
            memo[None] = deeply_frozen(tuple(getattr(self, f.name) for f in fields(self)))
        value = make(self)
        if memo[None]:
            memo[key] = value
        return value

    def _check_plant(self, n: int) -> None:
        if self.observer.is_arm:
            if self.observer.channels != ARM_CHANNELS:
                raise ParameterError(
                    f"the arm's loop needs an observer of both joints {ARM_CHANNELS}, this one "
                    f"observes {self.observer.channels}"
                )
            if self.plant is not None and not isinstance(self.plant, ArmParams):
                raise ParameterError(
                    f"`plant` must be an ArmParams (or None: the observer's) for an observer of "
                    f"the arm's joints, got {type(self.plant).__name__}"
                )
            return
        if n not in (1, 3) or (n == 3 and self.observer.channels != CHANNELS):
            raise ParameterError(
                f"the observer must observe all three channels (the robot) or one (a channel "
                f"alone), got {self.observer.channels}"
            )
        if isinstance(self.plant, ArmParams):
            raise ParameterError(
                f"`plant` is an ArmParams (the two-link arm): its loop needs an observer of the "
                f"arm's joints {ARM_CHANNELS}, this one observes {self.observer.channels}; the "
                "robot's loops take a RobotParams or a PlantModel"
            )
        if self.plant is not None and not isinstance(self.plant, RobotParams | PlantModel):
            raise ParameterError(
                f"`plant` must be a RobotParams, a PlantModel or None, got {self.plant!r}"
            )

    def _check_arm(self) -> None:
        """What the arm's loop does not have: wheels and voltages."""
        if self.friction.active or self.actuators.u_limit_v is not None:
            raise ParameterError(
                "wheel `friction` and `u_limit_v` apply to the robot; the arm has no wheels "
                "(its joint friction is ArmParams.b1, b2)"
            )
        if self.actuation != "force":
            raise ParameterError(
                f"`actuation` = {self.actuation!r}: the arm's joints take their torques exactly; "
                "use actuation='force'"
            )
        if self.total != "given":
            raise ParameterError(
                "`total` = 'coupled' applies to a channel alone; the arm's F is its own"
            )

    def _check_combinations(self, n: int) -> None:
        if self.observer.is_arm:
            self._check_arm()
        if n == 1 and (self.friction.active or self.actuators.u_limit_v is not None):
            raise ParameterError(
                "wheel `friction` and `u_limit_v` apply to the robot (three channels); a channel "
                "alone has no wheels"
            )
        if self.sampling is None and self.actuators.delay_samples:
            raise ParameterError(
                "`delay_samples` needs the sampled loop: give `sampling=Sampling(Ts=...)`"
            )
        if self.pd_on == "estimated" and self.observer.measured_label != "q":
            raise ParameterError(
                f"`pd_on` = 'estimated' needs an observer that estimates q and q' (TESO); "
                f"{self.observer.name!r} does not estimate the posture"
            )
        if self.sampling is not None:
            ratio = self.duration / self.sampling.Ts
            if abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1.0) or round(ratio) < 1:
                raise ParameterError(
                    f"`duration` = {self.duration!r} s must be a whole number of samples of "
                    f"`Ts` = {self.sampling.Ts!r} s (duration/Ts = {ratio:.9g}); choose a Ts that "
                    "divides the duration"
                )

    @property
    def channels(self) -> tuple[str, ...]:
        """The channels simulated."""
        return self.observer.channels

    @property
    def is_robot(self) -> bool:
        """True for the three-channel robot of Eq. (1)."""
        return len(self.channels) == 3

    @property
    def is_arm(self) -> bool:
        """True for the two-link arm (an observer of its joints q1, q2)."""
        return self.observer.is_arm

    @property
    def true_plant(self) -> RobotParams | PlantModel | ArmParams:
        """The simulated robot's parameters."""
        return self.observer.params if self.plant is None else self.plant

    @property
    def n_samples(self) -> int:
        """Samples N of a sampled loop (N + 1 sample instants)."""
        if self.sampling is None:
            raise ParameterError("a continuous loop has no samples")
        return round(self.duration / self.sampling.Ts)

    def replace(self, **changes: object) -> Loop:
        """A copy with ``changes`` (validated again)."""
        return replace(self, **changes)


@dataclass(frozen=True)
class SolveOptions:
    """How a loop is solved.

    Parameters
    ----------
    method
        Integration method: ``"DOP853"`` or ``"RK45"`` on the numba backend (and the sampled
        loop's plant between samples), any ``solve_ivp`` method on the scipy backend.
    rtol, atol
        Tolerances (``atol`` None: 1e-10 for the continuous loop, 1e-12 for the plant between
        samples).
    dt_output
        Output grid step in s (continuous loop; None: 1 ms); each segment between breakpoints is
        gridded separately, its ends included.
    max_evaluations
        Right-hand-side evaluations allowed for the run before it is declared failed.
    state_bound
        Largest |state| accepted before the run is declared diverged.
    """

    method: str = "DOP853"
    rtol: float = 1e-9
    atol: float | None = None
    dt_output: float | None = None
    max_evaluations: int = 2_000_000
    state_bound: float = 1e6

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "method", check_choice("method", self.method, SCIPY_METHODS, ignore_case=True)
        )
        check_positive("rtol", self.rtol)
        if self.atol is not None:
            check_positive("atol", self.atol)
        if self.dt_output is not None:
            check_positive("dt_output", self.dt_output, "s")
        m = self.max_evaluations
        if isinstance(m, bool) or not isinstance(m, int | np.integer) or m <= 0:
            raise ParameterError(f"`max_evaluations` must be a positive integer, got {m!r}")
        check_positive("state_bound", self.state_bound)

    def atol_for(self, sampled: bool) -> float:
        """The absolute tolerance in use."""
        if self.atol is not None:
            return float(self.atol)
        return 1e-12 if sampled else 1e-10

    def grid_step(self, duration: float) -> float:
        """The output grid step in s, checked against the duration."""
        dt = 1e-3 if self.dt_output is None else float(self.dt_output)
        if dt > duration:
            raise ParameterError(
                f"`dt_output` = {dt:g} s must not exceed `duration` = {duration:g} s; choose a "
                "finer grid"
            )
        return dt

    @property
    def tolerances(self) -> tuple[float, float]:
        """(rtol, atol) as given (atol may be None)."""
        return float(self.rtol), math.nan if self.atol is None else float(self.atol)
