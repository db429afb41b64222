"""The paper's time-domain scenarios:
:mod:`omr_freq.studies.ren2020.scenarios`, under the name the README documents.
"""

from omr_freq.studies.ren2020.scenarios import *  # noqa: F403
from omr_freq.studies.ren2020.scenarios import __all__  # noqa: F401
