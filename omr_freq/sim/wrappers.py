"""The robot (Eq. 1) or one channel (Sec. 4.2) in closed loop: two entry points on the one core.

:func:`simulate` and :func:`simulate_channel` describe the loop as a :class:`~omr_freq.sim.Loop`
and :func:`~omr_freq.sim.solve` it; nothing of the loop is written here. The observer is driven
only by what a robot measures (q or q') and the applied tau; the control law is
tau = M (qd'' - Kp e - Kd e') + F^ (Eqs. 8-11) with the observer's nominal M.

``backend="auto"`` (the default) runs the compiled kernels when the reference and the disturbance
can be tabulated per piece (the paper's signals all can) and ``solve_ivp`` on the same right-hand
side otherwise (plain functions, :class:`FunctionReference` / :class:`FunctionSignal`).

The output grid holds every breakpoint twice, as the left and the right limit: ``t`` is
non-decreasing, and a trapezoid rule over it gives zero weight to the jump. A run whose state
leaves ``state_bound`` or becomes non-finite, or whose solver fails, raises a
:class:`~omr_freq.errors.SimulationError` carrying the time; no NaN is ever returned.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from omr_freq.controllers.pd import Controller, make_controller
from omr_freq.errors import ParameterError, check_choice, check_positive
from omr_freq.models.actuation import Actuators
from omr_freq.models.signals import (
    AdditiveDisturbance,
    FunctionReference,
    FunctionSignal,
    Reference,
    RobotDisturbance,
    Signal,
)
from omr_freq.observers.continuous import Observer
from omr_freq.params import CHANNELS, OBSERVERS, Channel, RobotParams
from omr_freq.sim.result import SimulationResult
from omr_freq.sim.solver import solve
from omr_freq.sim.spec import SCIPY_METHODS, Loop, SolveOptions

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

#: solve_ivp methods accepted (the compiled kernels run DOP853 and RK45).
METHODS = SCIPY_METHODS


def as_observer(observer: Observer | str, channels: tuple[Channel, ...], params: RobotParams):
    """``observer`` itself (checked against ``channels``), or the named one on ``params``."""
    if isinstance(observer, str):
        name = check_choice("observer", observer, OBSERVERS, ignore_case=True)
        return Observer(name, params=params, channels=channels)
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


def vector_arg(name: str, value: ArrayLike, n: int, unit: str) -> NDArray[np.float64]:
    """``value`` as a finite ``(n,)`` array, or a ParameterError naming ``name``."""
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


def _robot(observer: Observer | str, robot: RobotParams | None) -> RobotParams:
    params = observer.params if isinstance(observer, Observer) else (robot or RobotParams())
    robot = robot or params
    if not isinstance(robot, RobotParams):
        raise ParameterError(f"`robot` must be a RobotParams, got {robot!r}")
    return robot


def run_loop(loop: Loop, options: SolveOptions, backend: str) -> SimulationResult:
    """:func:`omr_freq.sim.solve` with ``backend="auto"``: compiled where the signals tabulate."""
    backend = check_choice(
        "backend", backend, ("auto", "numba", "scipy", "control"), ignore_case=True
    )
    if backend != "auto":
        return solve(loop, options, backend=backend)
    if options.method in ("RK45", "DOP853"):
        try:
            return solve(loop, options, backend="numba")
        except ParameterError as exc:
            if "cannot represent" not in str(exc):
                raise
    return solve(loop, options, backend="scipy")


def _solve_loop(
    obs: Observer, ctrl: Controller, reference: Reference, duration: float, x0: NDArray[np.float64],
    x_dot0: NDArray[np.float64], options: tuple, backend: str, **parts: object,
) -> SimulationResult:  # fmt: skip
    """The loop of :func:`simulate` / :func:`simulate_channel` (``parts``: the rest of its
    :class:`~omr_freq.sim.Loop`), run with ``SolveOptions(*options)`` (:func:`run_loop`)."""
    loop = Loop(obs, ctrl, reference, duration, x0, x_dot0, **parts)
    return run_loop(loop, SolveOptions(*options), backend)


def simulate(
    observer: Observer | str,
    controller: Controller | str,
    reference: Reference,
    *,
    duration: float,
    q0: ArrayLike = (0.0, 0.0, 0.0),
    q_dot0: ArrayLike = (0.0, 0.0, 0.0),
    disturbance: AdditiveDisturbance | None = None,
    robot: RobotParams | None = None,
    u_limit: float | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-10,
    method: str = "DOP853",
    dt_output: float = 1e-3,
    state_bound: float = 1e6,
    max_evaluations: int = 2_000_000,
    label: str = "",
    backend: Literal["auto", "numba", "scipy", "control"] = "auto",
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
        Unknown external disturbance d(t) of Eq. (1): an :class:`AdditiveDisturbance` of signals.
    robot
        The simulated robot's parameters (default: the observer's, i.e. a perfect model); the
        commanded force reaches it exactly.
    u_limit
        Saturate each wheel voltage to +-``u_limit`` V (rated 24 V); None: no saturation.
    rtol, atol, method
        Integration settings (``method``: DOP853 or RK45 compiled, any solve_ivp method).
    dt_output
        Output grid step in s (each segment is gridded separately, ends included).
    state_bound, max_evaluations
        Divergence bound on |state| and evaluation budget.
    label
        Stored in the result.
    backend
        ``"auto"``, ``"numba"``, ``"scipy"`` or ``"control"`` (:func:`omr_freq.sim.solve`).

    Raises
    ------
    ParameterError
        Bad input (names the argument, its value and the fix).
    SimulationError
        Divergence, non-finite state or solver failure, with the time.
    """
    robot = _robot(observer, robot)
    obs = as_observer(observer, CHANNELS, robot)
    if disturbance is not None and not isinstance(disturbance, AdditiveDisturbance):
        raise ParameterError(
            "`disturbance` must be an AdditiveDisturbance of signals d(t) (friction is a "
            f"`WheelFriction` of the loop), got {disturbance!r}"
        )
    if u_limit is not None:
        check_positive("u_limit", u_limit, "V")
    return _solve_loop(
        obs, make_controller(controller), reference, duration, vector_arg("q0", q0, 3, "m, m, rad"),
        vector_arg("q_dot0", q_dot0, 3, "m/s, m/s, rad/s"),
        (method, rtol, atol, dt_output, max_evaluations, state_bound), backend, plant=robot,
        disturbance=disturbance, actuators=Actuators(u_limit_v=u_limit), label=label,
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
    backend: Literal["auto", "numba", "scipy", "control"] = "auto",
) -> SimulationResult:
    """Simulate one channel alone: M_j q_j'' + F_j = tau_j (Sec. 4.2, x channel by default).

    Parameters
    ----------
    observer
        An Observer with ``channels=(channel,)``, or a name.
    controller, reference, duration, rtol, atol, method, dt_output, state_bound,
    max_evaluations, label, backend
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
    robot = _robot(observer, robot)
    obs = as_observer(observer, (channel,), robot)
    if disturbance is not None and not isinstance(disturbance, Signal):
        raise ParameterError(
            "`disturbance` must be a Signal (callable (t, piece_time) with `breakpoints` and "
            f"`derivative`) or None, got {disturbance!r}; wrap a function with FunctionSignal"
        )
    return _solve_loop(
        obs, make_controller(controller), reference, duration,
        vector_arg("x0", [x0], 1, "m or rad"), vector_arg("x_dot0", [x_dot0], 1, "m/s or rad/s"),
        (method, rtol, atol, dt_output, max_evaluations, state_bound), backend, plant=robot,
        disturbance=disturbance, total=total, label=label,
    )  # fmt: skip
