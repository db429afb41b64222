"""The claims ledger of the paper:
:mod:`omr_freq.studies.ren2020.claims`, under the name the README documents.
"""

from omr_freq.studies.ren2020.claims import *  # noqa: F403
from omr_freq.studies.ren2020.claims import __all__  # noqa: F401
