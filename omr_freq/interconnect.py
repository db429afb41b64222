"""The loop as python-control blocks (the ``"control"`` backend):
:mod:`omr_freq.sim.control`, under the name the README documents.
"""

from omr_freq.sim.control import *  # noqa: F403
from omr_freq.sim.control import __all__  # noqa: F401
