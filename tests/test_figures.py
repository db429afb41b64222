"""Figures: structure (axes, lines, labels, scales), not pixels."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from matplotlib.figure import Figure

from omr_freq import figures
from omr_freq.errors import ParameterError
from omr_freq.frequency import compare, sweep_wo


@pytest.fixture(scope="module")
def cmp():
    return compare(5.0)


def test_bode_structure(cmp):
    fig = figures.bode_comparison(cmp)
    ax_m, ax_p = fig.axes
    assert ax_m.get_xscale() == "log" and ax_p.get_xscale() == "log"
    assert len(ax_m.get_lines()) == 3 + 1  # three observers and the wo marker
    labels = [t.get_text() for t in ax_m.get_legend().get_texts()]
    assert labels == ["TESO", "RESO", "SESO"]
    assert "dB" in ax_m.get_ylabel() and "deg" in ax_p.get_ylabel()
    assert "rad/s" in ax_p.get_xlabel()
    # The phase drawn is the unwrapped one: TESO reaches below -180 deg.
    teso_phase = ax_p.get_lines()[0].get_ydata()
    assert np.min(teso_phase) < -260, "TESO phase looks wrapped"


@pytest.mark.parametrize("fn", ["phase_lag_reduction", "step_comparison"])
def test_single_axes(cmp, fn):
    fig = getattr(figures, fn)(cmp)
    assert isinstance(fig, Figure) and len(fig.axes) == 1
    ax = fig.axes[0]
    assert ax.get_xlabel() and ax.get_ylabel()


def test_noise_two_panels(cmp):
    fig = figures.noise_gain(cmp)
    assert len(fig.axes) == 2
    assert all(len(ax.get_lines()) == 3 for ax in fig.axes)


def test_sweep(cmp):
    fig = figures.wo_sweep(sweep_wo([1.0, 10.0, 100.0]))
    assert fig.axes[0].get_yscale() == "log"


def test_compose_on_given_axes(cmp):
    fig = Figure()
    axs = fig.subplots(2, 1)
    assert figures.bode_comparison(cmp, axes=axs) is fig
    with pytest.raises(ParameterError, match="`axes` must hold 2"):
        figures.bode_comparison(cmp, axes=[axs[0]])


def test_save_atomic_and_suffix(cmp, tmp_path):
    fig = figures.step_comparison(cmp)
    with pytest.raises(ParameterError, match="must end in"):
        figures.save(fig, tmp_path / "x.jpg")
    out = figures.save(fig, tmp_path / "x.svg")
    assert out.read_text().lstrip().startswith("<?xml")
    assert [p.name for p in tmp_path.iterdir()] == ["x.svg"]
