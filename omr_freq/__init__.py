"""omr_freq: the SESO paper (Ren, Ding, Ma, ISA Trans. 2020) as executable, checked science.

Stages, each a module, data flowing one way: :mod:`params` -> :mod:`model` -> :mod:`symbolic` ->
:mod:`lti` -> :mod:`frequency`; :mod:`observers`, :mod:`controllers` -> :mod:`simulate` ->
:mod:`scenarios` -> :mod:`metrics` -> :mod:`stability`; all -> :mod:`claims` -> :mod:`figures` ->
:mod:`report` / :mod:`cli`.

The names below are imported on first use (PEP 562), so ``import omr_freq`` stays cheap and a
process that needs only one stage does not pay for python-control or SymPy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_EXPORTS = {
    "claims": ("Claim", "evaluate_claim", "evaluate_claims"),
    "controllers": ("LPD", "NPD"),
    "errors": ("OmrFreqError", "ParameterError", "ReportError", "SimulationError", "SymbolicError"),
    "frequency": ("FrequencyComparison", "ObserverFrequency", "compare", "sweep_wo"),
    "lti": (
        "disturbance_ss",
        "disturbance_tf",
        "disturbance_tf_mimo",
        "measurement_tf",
        "observer_ss",
        "observer_ss_mimo",
    ),
    "observers": ("Observer",),
    "params": ("CHANNELS", "OBSERVERS", "RobotParams"),
    "scenarios": ("SCENARIO_NAMES", "run_scenario", "scenario"),
    "simulate": ("SimulationResult", "simulate", "simulate_channel"),
    "symbolic": ("derive", "derive_robot_dynamics"),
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
    from .claims import Claim, evaluate_claim, evaluate_claims
    from .controllers import LPD, NPD
    from .errors import OmrFreqError, ParameterError, ReportError, SimulationError, SymbolicError
    from .frequency import FrequencyComparison, ObserverFrequency, compare, sweep_wo
    from .lti import (
        disturbance_ss,
        disturbance_tf,
        disturbance_tf_mimo,
        measurement_tf,
        observer_ss,
        observer_ss_mimo,
    )
    from .observers import Observer
    from .params import CHANNELS, OBSERVERS, RobotParams
    from .scenarios import SCENARIO_NAMES, run_scenario, scenario
    from .simulate import SimulationResult, simulate, simulate_channel
    from .symbolic import derive, derive_robot_dynamics
