"""omr_freq: the SESO paper (Ren, Ding, Ma, ISA Trans. 2020) as executable, checked science.

Stages, each a module, data flowing one way: :mod:`params` -> :mod:`model` -> :mod:`symbolic` ->
:mod:`lti` -> :mod:`frequency` -> :mod:`claims` -> :mod:`figures` -> :mod:`report` / :mod:`cli`.
"""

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
from .params import CHANNELS, OBSERVERS, RobotParams
from .symbolic import derive, derive_robot_dynamics

__version__ = "0.1.0"

__all__ = [
    "CHANNELS",
    "OBSERVERS",
    "FrequencyComparison",
    "ObserverFrequency",
    "OmrFreqError",
    "ParameterError",
    "ReportError",
    "RobotParams",
    "SimulationError",
    "SymbolicError",
    "__version__",
    "compare",
    "derive",
    "derive_robot_dynamics",
    "disturbance_ss",
    "disturbance_tf",
    "disturbance_tf_mimo",
    "measurement_tf",
    "observer_ss",
    "observer_ss_mimo",
    "sweep_wo",
]
