"""Figures: structure (axes, lines, labels, scales), not pixels."""

from __future__ import annotations

import os
import time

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


# --- the paired differences, one colour per observer, the peaking inset (issue 16, item 7) ----


@pytest.fixture(scope="module")
def campaign_result():
    from omr_freq.campaigns import montecarlo
    from omr_freq.studies.ren2020.robustness import campaign_for

    return montecarlo.run(campaign_for("circle"), 6, seed=2, executor="serial")


def test_paired_differences(campaign_result):
    import re

    r = campaign_result
    comparisons = ((("seso", "npd"), ("teso", "lpd")), (("seso", "npd"), ("seso", "lpd")))
    metrics = ("iae_xy", "mae_theta")
    fig = figures.paired_differences(r, metrics=metrics, comparisons=comparisons)
    assert isinstance(fig, Figure) and len(fig.axes) == 4
    for k, ax in enumerate(fig.axes):
        a, b = comparisons[k // 2]
        m = metrics[k % 2]
        zero = [ln for ln in ax.get_lines() if list(ln.get_ydata()) == [0.0, 0.0]]
        assert len(zero) == 1, "the zero line"
        d = r.metric(m, *a) - r.metric(m, *b)
        expected = np.count_nonzero(d < 0) / d.size  # independent of the figure's code
        shown = re.search(r"lower on ([0-9.]+) % of (\d+) draws", ax.get_title())
        assert shown, ax.get_title()
        assert float(shown.group(1)) == pytest.approx(100 * expected, abs=0.05)
        assert int(shown.group(2)) == r.runs
        (curve,) = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 2]
        assert np.allclose(curve.get_ydata(), np.sort(d)), "the sorted differences"
    with pytest.raises(ParameterError, match="not in the campaign"):
        figures.paired_differences(r, comparisons=((("seso", "pid"), ("teso", "lpd")),))


def _colors_of(ax):
    from matplotlib.colors import to_hex

    return {
        ln.get_label(): to_hex(ln.get_color()) for ln in ax.get_lines() if ln.get_label()[0] != "_"
    }


def test_observers_keep_their_colours(cmp, circle_runs, campaign_result):
    """Every figure drawing one line (bar, box) per observer draws it in COLORS[observer]."""
    from matplotlib.colors import to_hex

    want = {figures.LABELS[o]: figures.COLORS[o] for o in figures.OBSERVER_ORDER}
    per_observer = (
        figures.bode_comparison(cmp),
        figures.step_comparison(cmp),
        figures.wo_sweep(sweep_wo([1.0, 10.0])),
        figures.phase_lag_reduction(cmp),
    )
    for fig in per_observer:
        got = _colors_of(fig.axes[0])
        named = {k: v for k, v in got.items() if k in want}
        assert named and all(v == want[k] for k, v in named.items()), got
    for ln in figures.noise_gain(cmp).axes[1].get_lines():
        assert to_hex(ln.get_color()) == want[ln.get_label()]
    # runs: the colour of the run's observer
    for fig in (figures.xy_path(circle_runs), figures.tracking_errors(circle_runs),
                figures.disturbance_estimates(circle_runs)):  # fmt: skip
        got = _colors_of(fig.axes[0])
        for r in circle_runs:
            label = f"{r.observer.name.upper()}+{r.controller.name.upper()}"
            assert got[label] == figures.COLORS[r.observer.name], (label, got)
    # the loop figures (omr_freq.figures_loop) take theirs from the same COLORS
    from omr_freq.analysis.margins import margins_table
    from omr_freq.figures_loop import sensitivity_figure

    got = _colors_of(sensitivity_figure(margins_table(channels=("x",))).axes[0])
    assert got == want, got
    # boxes of a campaign: the colour of the pair's observer
    boxes = figures.campaign_boxplots(campaign_result).axes[0].patches
    for patch, (o, _) in zip(boxes, campaign_result.campaign.pairs, strict=True):
        assert to_hex(patch.get_facecolor()) == figures.COLORS[o]


def test_the_same_observer_twice_stays_apart(circle_runs):
    from omr_freq.studies.ren2020.scenarios import run_scenario

    runs = [*circle_runs, run_scenario("circle", "seso", "lpd")]
    lines = figures.tracking_errors(runs).axes[0].get_lines()
    assert lines[1].get_color() == lines[2].get_color() == figures.COLORS["seso"]
    assert lines[1].get_linestyle() != lines[2].get_linestyle()


@pytest.mark.parametrize("name", ["peaking-posture", "peaking-velocity"])
def test_peaking_inset(name):
    """Figs. 6-7: TESO's peak sets the full scale; an inset shows the others at theirs."""
    from omr_freq.studies.ren2020.scenarios import run_scenario

    runs = [run_scenario(name, o, "lpd") for o in figures.OBSERVER_ORDER]
    fig = figures.disturbance_estimates(runs)
    ax_f, ax_e = fig.axes
    assert not ax_f.child_axes and len(ax_e.child_axes) == 1
    (ins,) = ax_e.child_axes
    assert len(ins.get_lines()) == len(runs)
    lo, hi = ins.get_ylim()
    main_lo, main_hi = ax_e.get_ylim()
    assert hi - lo < 0.5 * (main_hi - main_lo), "the inset zooms in"
    errors = [r.F_hat[:, 0] - r.F[:, 0] for r in runs]
    assert np.min(errors[0]) < lo, "TESO's peak leaves the inset"
    for e in errors[1:]:
        assert lo <= np.min(e) and np.max(e) <= hi, "RESO and SESO fit in it"
    assert "TESO+LPD" in ins.get_title()
    # no inset where no run dominates, or when asked for none
    assert not figures.disturbance_estimates(runs, inset=False).axes[1].child_axes
    sinus = [run_scenario("sinusoid", o, "lpd") for o in figures.OBSERVER_ORDER]
    assert not figures.disturbance_estimates(sinus).axes[1].child_axes


def _line_figure(k: int) -> Figure:
    fig = Figure()
    fig.add_subplot().plot([0, 1], [0, k], label=f"line {k}")
    return fig


class _Broken(matplotlib.artist.Artist):
    def draw(self, renderer):
        raise RuntimeError("this artist cannot be drawn")


def test_save_many_writes_every_figure(tmp_path):
    figs = {f"f{k}": _line_figure(k) for k in range(5)}
    paths = figures.save_many(figs, tmp_path)
    assert set(paths) == set(figs)
    for key, path in paths.items():
        assert path == tmp_path / f"{key}.svg"
        text = path.read_text()
        assert text.startswith("<?xml") and text.rstrip().endswith("</svg>")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(f"{k}.svg" for k in figs)


def test_save_many_raises_the_error_of_a_figure_the_child_drew(tmp_path):
    figs = {f"f{k}": _line_figure(k) for k in range(4)}
    figs["f1"].add_artist(_Broken())  # every second figure is the child's (on Linux)
    with pytest.raises(RuntimeError, match="cannot be drawn"):
        figures.save_many(figs, tmp_path)
    assert not (tmp_path / "f1.svg").exists()


class _HangsInAChild(matplotlib.artist.Artist):
    def __init__(self) -> None:
        super().__init__()
        self.parent = os.getpid()

    def draw(self, renderer):
        if os.getpid() != self.parent:
            time.sleep(3600)  # a child stuck on a lock held at the fork


def test_save_many_stops_a_child_that_hangs_and_draws_its_figures(tmp_path, monkeypatch):
    monkeypatch.setattr(figures, "CHILD_MIN_WAIT_S", 0.5)
    figs = {f"f{k}": _line_figure(k) for k in range(4)}
    figs["f1"].add_artist(_HangsInAChild())
    t0 = time.perf_counter()
    paths = figures.save_many(figs, tmp_path)
    assert time.perf_counter() - t0 < 30.0
    assert all(p.exists() for p in paths.values())


def test_save_many_does_not_take_an_old_file_for_the_childs(tmp_path):
    (tmp_path / "f1.svg").write_text("STALE")
    figs = {f"f{k}": _line_figure(k) for k in range(4)}
    figs["f1"].add_artist(_Broken())
    with pytest.raises(RuntimeError, match="cannot be drawn"):
        figures.save_many(figs, tmp_path)
    assert (tmp_path / "f1.svg").read_text() == "STALE"  # untouched, and the error raised


def test_save_many_leaves_no_temporary_file_of_a_stopped_child(tmp_path, monkeypatch):
    monkeypatch.setattr(figures, "CHILD_MIN_WAIT_S", 0.5)
    figs = {f"f{k}": _line_figure(k) for k in range(4)}
    figs["f3"].add_artist(_HangsInAChild())
    figures.save_many(figs, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"f{k}.svg" for k in range(4)]
