"""omr_freq: the SESO paper (Ren, Ding, Ma, ISA Trans. 2020) as executable, checked science.

A general core and the paper as a study on top of it, data flowing one way: :mod:`params`,
:mod:`errors`, :mod:`layout` -> :mod:`symbolic` (derivations, the LTI boundary) -> :mod:`models`
(signals, the robot, actuation) -> :mod:`observers`, :mod:`controllers` -> :mod:`sim` (the loop,
its kernels, one verb ``solve``, one result) -> :mod:`analysis` -> :mod:`campaigns` ->
:mod:`studies.ren2020` (scenarios, claims, experiments) -> :mod:`figures`, :mod:`report`,
:mod:`cli`.

The names below are imported on first use (PEP 562), so ``import omr_freq`` stays cheap and a
process that needs only one stage does not pay for python-control or SymPy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_EXPORTS = {
    "studies.ren2020.claims": ("Claim", "evaluate_claim", "evaluate_claims"),
    "controllers.pd": ("LPD", "NPD"),
    "errors": ("OmrFreqError", "ParameterError", "ReportError", "SimulationError", "SymbolicError"),
    "analysis.frequency": ("FrequencyComparison", "ObserverFrequency", "compare", "sweep_wo"),
    "symbolic.lti": (
        "disturbance_ss",
        "disturbance_tf",
        "disturbance_tf_mimo",
        "measurement_tf",
        "observer_ss",
        "observer_ss_mimo",
    ),
    "observers.continuous": ("Observer",),
    "params": ("CHANNELS", "OBSERVERS", "RobotParams"),
    "studies.ren2020.scenarios": ("SCENARIO_NAMES", "run_scenario", "scenario"),
    "sim.wrappers": ("SimulationResult", "simulate", "simulate_channel"),
    "symbolic.derivation": ("derive", "derive_robot_dynamics"),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = [
    "CHANNELS",
    "LPD",
    "NPD",
    "OBSERVERS",
    "SCENARIO_NAMES",
    "Claim",
    "FrequencyComparison",
    "Observer",
    "ObserverFrequency",
    "OmrFreqError",
    "ParameterError",
    "ReportError",
    "RobotParams",
    "SimulationError",
    "SimulationResult",
    "SymbolicError",
    "__version__",
    "compare",
    "derive",
    "derive_robot_dynamics",
    "disturbance_ss",
    "disturbance_tf",
    "disturbance_tf_mimo",
    "evaluate_claim",
    "evaluate_claims",
    "measurement_tf",
    "observer_ss",
    "observer_ss_mimo",
    "run_scenario",
    "scenario",
    "simulate",
    "simulate_channel",
    "sweep_wo",
]


if set(__all__) != {*_WHERE, "__version__"}:  # pragma: no cover - a guard for maintainers
    raise ImportError("omr_freq.__all__ and _EXPORTS disagree")


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'omr_freq' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return __all__


if TYPE_CHECKING:  # static tools see the real imports
    from omr_freq.analysis.frequency import (
        FrequencyComparison,
        ObserverFrequency,
        compare,
        sweep_wo,
    )
    from omr_freq.controllers.pd import LPD, NPD
    from omr_freq.errors import (
        OmrFreqError,
        ParameterError,
        ReportError,
        SimulationError,
        SymbolicError,
    )
    from omr_freq.observers.continuous import Observer
    from omr_freq.params import CHANNELS, OBSERVERS, RobotParams
    from omr_freq.sim.wrappers import SimulationResult, simulate, simulate_channel
    from omr_freq.studies.ren2020.claims import Claim, evaluate_claim, evaluate_claims
    from omr_freq.studies.ren2020.scenarios import SCENARIO_NAMES, run_scenario, scenario
    from omr_freq.symbolic.derivation import derive, derive_robot_dynamics
    from omr_freq.symbolic.lti import (
        disturbance_ss,
        disturbance_tf,
        disturbance_tf_mimo,
        measurement_tf,
        observer_ss,
        observer_ss_mimo,
    )
