"""SymPy only: the observers' derivations (:mod:`.derivation`) and the one boundary to
python-control (:mod:`.lti`, imported on its own)."""

from omr_freq.symbolic.derivation import *  # noqa: F403
from omr_freq.symbolic.derivation import __all__  # noqa: F401
