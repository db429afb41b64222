"""The paper's robustness campaigns:
:mod:`omr_freq.studies.ren2020.robustness`, under the name the README documents.
"""

from omr_freq.studies.ren2020.robustness import *  # noqa: F403
from omr_freq.studies.ren2020.robustness import __all__  # noqa: F401
