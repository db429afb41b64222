"""The controllers of Sec. 3.2: the linear PD and the phase-based nonlinear PD (:mod:`.pd`)."""

from omr_freq.controllers.pd import *  # noqa: F403
from omr_freq.controllers.pd import __all__  # noqa: F401
