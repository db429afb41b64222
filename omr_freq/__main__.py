"""``python -m omr_freq``: the same as the ``omr-freq`` command."""

import sys

from omr_freq.cli import main

sys.exit(main())
