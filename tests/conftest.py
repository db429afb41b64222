"""Shared fixtures: the paper's robot, the paper's observer bandwidth, and a matplotlib guard."""

from __future__ import annotations

from collections.abc import Iterator

import matplotlib

# No test may open a window: select the non-interactive backend before anything imports pyplot.
matplotlib.use("Agg")

import matplotlib.pyplot as plt
import pytest

from omr_freq.params import RobotParams
from omr_freq.threads import limit_blas_threads

# The suite's matrices are small: one BLAS thread, as the command line runs (omr_freq.threads).
limit_blas_threads()


@pytest.fixture
def params() -> RobotParams:
    """The robot of Sec. 4.2 with the paper's parameter values (the dataclass defaults)."""
    return RobotParams()


@pytest.fixture
def wo() -> float:
    """Observer bandwidth of Fig. 5 and Sec. 4.2, in rad/s."""
    return 5.0


@pytest.fixture
def mpl() -> Iterator[None]:
    """Force the Agg backend, restore rcParams and close every figure afterwards.

    Like python-control's ``mplcleanup``. Not autouse: request it in tests that draw.
    """
    matplotlib.use("Agg")
    plt.close("all")
    with matplotlib.rc_context():
        try:
            yield
        finally:
            plt.close("all")
