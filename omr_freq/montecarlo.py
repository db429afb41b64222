"""Monte Carlo campaigns:
:mod:`omr_freq.campaigns.montecarlo`, under the name the README documents.
"""

from omr_freq.campaigns.montecarlo import *  # noqa: F403
from omr_freq.campaigns.montecarlo import __all__  # noqa: F401
