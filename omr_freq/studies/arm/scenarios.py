"""The arm's scenarios as frozen data, and how to run them.

Names (a public contract, used by the CLI and the arm's claims):

============= =========================================================================
name          what
============= =========================================================================
``arm-step``  hanging at rest, q(0) = (-pi/2, 0) rad, a step to qd = (0, pi/2) rad, 3 s
``arm-track`` from hanging at rest, qd_j = offset_j + A_j (1 - cos(w_j t)) with offset
              (-pi/2, 0) rad, A = (0.6, 0.8) rad, w = (1.0, 1.5) rad/s, 12 s
============= =========================================================================

The control view is ADRC's: per joint M_j q_j'' + F_j = tau_j with the nominal diagonal inertia
M_j (:func:`omr_freq.models.arm.nominal_inertia`, the mean over the elbow angle); the coupling of
the joints, Coriolis and centrifugal torques, gravity, friction and the inertia mismatch are all in
F_j, which the observer estimates. The arm is :class:`~omr_freq.models.arm.ArmParams`' default
(two 1 kg, 1 m uniform rods; M_1 = 1.667, M_2 = 0.333 kg m^2).

Choices, stated once:

* Controller bandwidth wc = 5 rad/s: LPD kp = wc^2 = 25 1/s^2, kd = 2 wc = 10 1/s (the paper's
  style, Sec. 3), NPD of Eq. (10) at the same wc (its other parameters the paper's).
* Observer bandwidth wo = 40 rad/s = 8 wc, and well above the reference's frequencies (at most
  1.5 rad/s): the ESO is the fast loop, as in the paper (wo = 5 ... 20 rad/s for wc = 2.5 ...).
* Hanging at rest the gravity torque is zero, so F(0) = 0 and the zero initial estimates of
  q' and F are right; TESO's posture estimate starts at the true q(0) (the encoders are read at
  the start; the paper's zero estimates would give TESO a pi/2 rad posture error on q1). The
  only initial estimation error is the one a claim puts in (``q_hat0``).
* No external disturbance (the arm's F is its own dynamics), no joint friction (the default arm).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from omr_freq.controllers.pd import LPD, NPD
from omr_freq.errors import ParameterError, check_choice, check_positive
from omr_freq.models.arm import ARM_CHANNELS, ArmParams
from omr_freq.models.signals import ConstantReference, RaisedCosineReference
from omr_freq.observers.continuous import Observer
from omr_freq.params import ALL_OBSERVERS
from omr_freq.sim.result import SimulationResult
from omr_freq.sim.solver import solve
from omr_freq.sim.spec import Loop, SolveOptions

if TYPE_CHECKING:
    from omr_freq.campaigns.montecarlo import Campaign

__all__ = [
    "ARM_SCENARIOS",
    "ARM_SCENARIO_NAMES",
    "ARM_UNCERTAINTY",
    "ArmScenario",
    "arm_campaign",
    "arm_loop",
    "arm_scenario",
    "run_arm",
    "with_arm",
]

#: Controller bandwidth of the arm's scenarios in rad/s (kp = wc^2, kd = 2 wc).
WC = 5.0
#: Observer bandwidth of the arm's scenarios in rad/s.
WO = 40.0
HANGING = (-0.5 * math.pi, 0.0)


@dataclass(frozen=True)
class ArmScenario:
    """One joint-space scenario of the arm.

    Parameters
    ----------
    name, title
        Its name (the CLI's) and a one-line description.
    reference
        qd(t) of both joints (rad), tabulable by the compiled loop.
    duration
        Final time in s.
    q0, q_dot0
        Initial joint angles (rad) and rates (rad/s).
    wo, wc
        Observer and controller bandwidths in rad/s.
    arm
        The arm (nominal model and, unless a run says otherwise, the simulated one).
    """

    name: str
    title: str
    reference: object
    duration: float
    q0: tuple[float, float] = HANGING
    q_dot0: tuple[float, float] = (0.0, 0.0)
    wo: float = WO
    wc: float = WC
    arm: ArmParams = field(default_factory=ArmParams)

    def __post_init__(self) -> None:
        check_positive("duration", self.duration, "s")
        check_positive("wo", self.wo, "rad/s")
        check_positive("wc", self.wc, "rad/s")
        if not isinstance(self.arm, ArmParams):
            raise ParameterError(f"`arm` must be an ArmParams, got {self.arm!r}")

    @property
    def channels(self) -> tuple[str, ...]:
        """The arm's joints."""
        return ARM_CHANNELS

    @property
    def model(self) -> str:
        """``"arm"`` (the robot's scenarios say ``"robot"`` or ``"channel"``)."""
        return "arm"

    def controller(self, name: str) -> LPD | NPD:
        """``"lpd"`` (kp = wc^2, kd = 2 wc) or ``"npd"`` (Eq. 10 at wc)."""
        name = check_choice("controller", name, ("lpd", "npd"), ignore_case=True)
        if name == "lpd":
            return LPD(self.wc**2, 2.0 * self.wc)
        return NPD(wc=self.wc)

    def observer(self, name: str, arm: ArmParams | None = None, **estimates: object) -> Observer:
        """Observer ``name`` of both joints at ``wo`` with the nominal model ``arm`` (default the
        scenario's) and initial estimates (``q_hat0``, default the true q(0): the encoders are
        read at the start; ``q_dot_hat0``, ``F_hat0``: default zero)."""
        estimates.setdefault("q_hat0", self.q0)
        return Observer(name, self.wo, self.arm if arm is None else arm, ARM_CHANNELS,
                        **estimates)  # fmt: skip


ARM_SCENARIOS = MappingProxyType({
    "arm-step": ArmScenario(
        "arm-step", "arm: hanging at rest, step to qd = (0, pi/2) rad",
        ConstantReference((0.0, 0.5 * math.pi)), 3.0,
    ),
    "arm-track": ArmScenario(
        "arm-track", "arm: raised-cosine joint trajectory from hanging at rest",
        RaisedCosineReference(HANGING, (0.6, 0.8), (1.0, 1.5)), 12.0,
    ),
})  # fmt: skip
#: The arm's scenario names (a public contract).
ARM_SCENARIO_NAMES: tuple[str, ...] = tuple(ARM_SCENARIOS)


def arm_scenario(name: str) -> ArmScenario:
    """The registered arm scenario ``name``."""
    return ARM_SCENARIOS[check_choice("scenario", name, ARM_SCENARIO_NAMES, ignore_case=True)]


def arm_loop(
    sc: ArmScenario,
    observer: str | Observer = "seso",
    controller: str | LPD | NPD = "lpd",
    *,
    plant: ArmParams | None = None,
    nominal: ArmParams | None = None,
    **estimates: object,
) -> Loop:
    """The :class:`~omr_freq.sim.spec.Loop` of scenario ``sc``.

    Parameters
    ----------
    observer, controller
        Names (``observer`` one of the paper's three or a rival) or instances.
    plant
        The simulated arm (default the nominal one).
    nominal
        The observer's and controller's arm (default the scenario's).
    estimates
        Initial estimates passed to :meth:`ArmScenario.observer`.
    """
    if isinstance(observer, str):
        observer = check_choice("observer", observer, ALL_OBSERVERS, ignore_case=True)
        observer = sc.observer(observer, nominal, **estimates)
    ctrl = sc.controller(controller) if isinstance(controller, str) else controller
    return Loop(observer, ctrl, sc.reference, sc.duration, q0=sc.q0, q_dot0=sc.q_dot0,
                plant=plant, label=sc.name)  # fmt: skip


def run_arm(
    sc: ArmScenario | str,
    observer: str | Observer = "seso",
    controller: str | LPD | NPD = "lpd",
    *,
    backend: str = "numba",
    options: SolveOptions | None = None,
    **kwargs: object,
) -> SimulationResult:
    """Simulate arm scenario ``sc`` (a name or an :class:`ArmScenario`); ``kwargs`` go to
    :func:`arm_loop`."""
    sc = arm_scenario(sc) if isinstance(sc, str) else sc
    return solve(arm_loop(sc, observer, controller, **kwargs), options, backend=backend)


#: The default uncertainties of :func:`arm_campaign` (relative, uniform half widths).
ARM_UNCERTAINTY = MappingProxyType({"m2": 0.3, "l2": 0.1, "I1": 0.2, "I2": 0.2})


def arm_campaign(
    sc: ArmScenario | str,
    observers: tuple[str, ...] = ("teso", "seso"),
    controllers: tuple[str, ...] = ("lpd", "npd"),
    parameters: Mapping[str, object] | None = None,
    **kwargs: object,
) -> Campaign:
    """A Monte Carlo :class:`~omr_freq.campaigns.montecarlo.Campaign` of arm scenario ``sc``:
    every observer x controller pair on the same draws of the simulated arm's parameters
    (default :data:`ARM_UNCERTAINTY`); the observers and controllers keep the nominal arm.
    ``kwargs`` go to the Campaign (``q0``, ``q_dot0`` spreads, tolerances). Its metrics are
    the grid-free ``iae_qj``, ``mae_qj``, ``rms_qj`` (no peak torque: the kernel's metrics
    have one peak slot, the robot's wheel voltage)."""
    from omr_freq.campaigns.montecarlo import Campaign

    sc = arm_scenario(sc) if isinstance(sc, str) else sc
    loops = {(o, c): arm_loop(sc, o, c) for o in observers for c in controllers}
    params = dict(ARM_UNCERTAINTY if parameters is None else parameters)
    return Campaign(loops=loops, parameters=params, **kwargs)  # type: ignore[arg-type]


def with_arm(sc: ArmScenario, arm: ArmParams) -> ArmScenario:
    """``sc`` with another arm (a robot file's ``[arm]`` table)."""
    return replace(sc, arm=arm)


assert np.isfinite(ARM_SCENARIOS["arm-track"].reference(0.0)[0]).all()
