"""Figures of the loop analysis: structure (axes, lines, scales), not pixels."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from omr_freq.analysis.margins import margins_table
from omr_freq.analysis.tuning import Constraints, tradeoff, tune
from omr_freq.errors import ParameterError
from omr_freq.figures_loop import delay_limits_figure, sensitivity_figure, tradeoff_figure


def test_sensitivity_figure(mpl):
    ms = margins_table(channels=("x", "y", "theta"))
    fig = sensitivity_figure(ms)
    assert isinstance(fig, Figure)
    axs = fig.axes
    assert len(axs) == 4, "S and T for x and theta (y is x)"
    assert all(ax.get_xscale() == "log" for ax in axs)
    assert len([ln for ln in axs[0].get_lines() if len(ln.get_xdata()) > 2]) == 3, (
        "one per observer"
    )
    with pytest.raises(ParameterError, match="stable"):
        sensitivity_figure(margins_table(kp=-5.0))


def test_tradeoff_figure(mpl):
    grid = np.geomspace(1.0, 30.0, 8)
    t = tradeoff("seso", wo_values=grid)
    cons = Constraints(max_noise_std_N=5.0)
    r = tune("seso", constraints=cons, wo_values=grid, simulate=False)
    fig = tradeoff_figure([t], [r], cons)
    assert len(fig.axes) == 3 and fig.axes[0].get_xscale() == "log"
    assert fig.axes[2].get_yscale() == "log"
    # The noise bound is drawn as a horizontal line at 5 N.
    ys = [ln.get_ydata() for ln in fig.axes[2].get_lines()]
    assert any(np.allclose(y, 5.0) for y in ys)


def test_delay_limits_figure(mpl):
    from omr_freq.studies.ren2020.claims_loop import delay_limit

    fig = delay_limits_figure([delay_limit("seso", "rest-ideal")])
    (ax,) = fig.axes
    assert len(ax.patches) == 1 and ax.get_ylabel().startswith("first lost delay")
    with pytest.raises(ParameterError):
        delay_limits_figure([])
