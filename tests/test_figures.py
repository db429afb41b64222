"""Figures: structure (axes, lines, labels, scales), not pixels."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from matplotlib.figure import Figure

from omr_freq import figures
from omr_freq.analysis.frequency import compare, sweep_wo
from omr_freq.errors import ParameterError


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


@pytest.fixture(scope="module")
def circle_runs():
    from omr_freq.studies.ren2020.scenarios import run_scenario

    return [run_scenario("circle", "teso", "lpd"), run_scenario("circle", "seso", "npd")]


def test_time_domain_figures(circle_runs):
    fig = figures.xy_path(circle_runs)
    (ax,) = fig.axes
    assert len(ax.get_lines()) == 1 + len(circle_runs), "reference plus one path per run"
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "reference", "TESO+LPD", "SESO+NPD",
    ]  # fmt: skip
    fig = figures.tracking_errors(circle_runs)
    assert len(fig.axes) == 3 and all(len(a.get_lines()) == 2 for a in fig.axes)
    fig = figures.disturbance_estimates(circle_runs, channel=0)
    assert len(fig.axes) == 2 and len(fig.axes[0].get_lines()) == 3
    fig = figures.control_voltages(circle_runs[1])
    assert len(fig.axes[0].get_lines()) == 3 + 2, "three wheels plus the +-24 V lines"
    fig = figures.controller_gains(circle_runs[1])
    kp = fig.axes[0].get_lines()[0].get_ydata()
    assert np.ptp(kp) > 0, "NPD gains should vary over the run"


def test_control_voltages_needs_wheels():
    from omr_freq.studies.ren2020.scenarios import run_scenario

    with pytest.raises(ParameterError, match="no wheel voltages"):
        figures.control_voltages(run_scenario("sinusoid", "seso"))


def test_gain_curves():
    ee = np.linspace(-1, 1, 11)
    fig = figures.gain_curves(ee, {"a": (ee, ee), "b": (2 * ee, ee)})
    assert len(fig.axes) == 2 and len(fig.axes[0].get_lines()) == 2 + 1


def test_discrete_and_noise_figures():
    from omr_freq.observers import discrete
    from omr_freq.studies.ren2020.claims_noise import SENSORS, equal_noise

    rs = [discrete.discrete_disturbance_response("reso", 5.0, 0.02, d) for d in ("zoh", "current")]
    fig = figures.discrete_bode(rs)
    assert len(fig.axes) == 2 and len(fig.axes[0].get_lines()) == 1 + 2 + 1
    sweep = discrete.sweep_Ts(5.0, [0.005, 0.01, 0.02], designs=("zoh", "tustin"))
    fig = figures.ts_sweep(sweep)
    assert len(fig.axes) == 6 and len(fig.axes[0].get_lines()) == 2
    fig = figures.equal_noise({k: equal_noise(k) for k in SENSORS})
    assert len(fig.axes[0].patches) == 3 * len(SENSORS), "one bar per observer and sensor"


def test_campaign_boxplots():
    from omr_freq.campaigns import montecarlo
    from omr_freq.studies.ren2020.robustness import campaign_for, win_fraction

    r = montecarlo.run(campaign_for("circle"), 4, seed=1, executor="serial")
    fig = figures.campaign_boxplots(r)
    assert len(fig.axes) == 4
    assert len(fig.axes[0].get_xticklabels()) == 6, "one box per observer x controller"
    assert 0.0 <= win_fraction(r, "iae_xy") <= 1.0


def test_campaign_boxplots_of_a_loop_campaign():
    """A campaign of user-built loops (no scenario) is drawn and titled by its loops' label."""
    from dataclasses import replace

    from omr_freq.campaigns import montecarlo
    from omr_freq.studies.ren2020.scenarios import scenario

    loop = montecarlo.scenario_loop(replace(scenario("circle"), duration=1.0), "seso", "npd")
    c = montecarlo.Campaign(loops={("seso", "npd"): loop.replace(label="my robot")}, q_dot0=0.01)
    fig = figures.campaign_boxplots(montecarlo.run(c, 3, seed=0, executor="serial"))
    assert fig.get_suptitle().startswith("my robot: 3 randomized"), fig.get_suptitle()


def test_sensitivity_sweeps_figure():
    from omr_freq.studies.ren2020 import sensitivity

    sw = {"coulomb_n": sensitivity.sweep("coulomb_n", (0.0, 5.0), duration=5.0)}
    fig = figures.sensitivity_sweeps(sw)
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert len(visible) == 1 and len(visible[0].get_lines()) == 4 + 1, "4 indices and the 1-line"


def test_sensitivity_sweeps_mark_refused_points():
    """A run refused as linearly unstable gets a mark and its pair's name, not a silent gap."""
    import dataclasses

    from omr_freq.studies.ren2020 import sensitivity

    sw = sensitivity.sweep("coulomb_n", (0.0, 5.0), duration=2.0)
    unstable = np.zeros_like(sw.unstable)
    unstable[1, 1] = True  # SESO+NPD at 5 N
    ind = np.array(sw.indices)
    ind[1, 1, :] = np.nan
    refused = dataclasses.replace(sw, indices=ind, unstable=unstable)
    fig = figures.sensitivity_sweeps({"coulomb_n": refused})
    ax = next(a for a in fig.axes if a.get_visible())
    marks = [ln for ln in ax.get_lines() if ln.get_marker() == "x"]
    assert len(marks) == 1 and list(marks[0].get_xdata()) == [5.0], "one mark at the refused 5 N"
    texts = " ".join(t.get_text() for t in ax.texts)
    assert "SESO+NPD" in texts and "unstable" in texts and "TESO+LPD" not in texts
