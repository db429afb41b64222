"""The one loop: a :class:`Loop` (what), :class:`SolveOptions` (how), one verb :func:`solve` on a
backend (numba, scipy, control), one :class:`SimulationResult`."""

from omr_freq.sim.result import SimulationResult
from omr_freq.sim.solver import solve
from omr_freq.sim.spec import BACKENDS, Loop, Sampling, SolveOptions

__all__ = ["BACKENDS", "Loop", "Sampling", "SimulationResult", "SolveOptions", "solve"]
