"""Made for people (issue 16), items 1 and 3: every JSON result records its configuration and
units (and the config repeats the run), and the run's overview plot in python-control's manner."""

from __future__ import annotations

import json
import math
import re

import matplotlib

matplotlib.use("Agg")

import pytest
from matplotlib.figure import Figure

from omr_freq import __version__
from omr_freq.analysis import metrics
from omr_freq.cli import main
from omr_freq.errors import ParameterError
from omr_freq.params import CHANNELS
from omr_freq.studies.ren2020.scenarios import run_scenario

# --- units --------------------------------------------------------------------------------------


def test_units_table_covers_every_metric() -> None:
    """Every metric the toolkit computes has a unit in the one table; integrals carry the error's
    unit times s; a theta channel's estimation measures are in N m."""
    from omr_freq.sim.batch import metric_names

    names = {*metric_names(CHANNELS), *metric_names(("x",)), *metric_names(("theta",))}
    names |= set(metrics.tracking_indices(run_scenario("circle", "seso", "npd")))
    names |= set(metrics.estimation_indices(run_scenario("peaking-posture", "seso", "lpd")))
    missing = sorted(n for n in names if n not in metrics.UNITS)
    assert not missing, f"metrics without a unit: {missing}"
    assert metrics.UNITS["iae_xy"] == "m s" and metrics.UNITS["iae_theta"] == "rad s"
    assert metrics.UNITS["rms_theta"] == "rad" and metrics.UNITS["peak_voltage"] == "V"
    assert metrics.unit_of("max_abs_estimation_error", "theta") == "N m"
    assert metrics.unit_of("time_of_max", "theta") == "s"
    with pytest.raises(ParameterError, match="no unit known"):
        metrics.unit_of("nope")
    with pytest.raises(TypeError):
        metrics.UNITS["iae_xy"] = "m"  # type: ignore[index]  # read-only


def _json(capsys, argv: list[str]) -> dict:
    assert main(argv) == 0, capsys.readouterr().err
    return json.loads(capsys.readouterr().out)


def _units_cover(data: dict, names) -> None:  # type: ignore[no-untyped-def]
    missing = sorted(set(names) - set(data["units"]))
    assert not missing, f"metrics without a unit: {missing}"
    assert all(isinstance(u, str) and u for u in data["units"].values()), data["units"]


# --- simulate ------------------------------------------------------------------------------------


def _simulate_argv(cfg: dict) -> list[str]:
    """The command line a config describes (what a user would retype)."""
    argv = ["simulate", cfg["scenario"], "--observer", cfg["observer"]]
    argv += ["--controller", cfg["controller"]]
    if cfg["seed"] is not None:
        argv += ["--seed", str(cfg["seed"])]
    if not cfg["sampled"]:
        return [*argv, "--backend", cfg["backend"], "--json"]
    flags = ("ts", "design", "delay", "noise_mm", "cutoff", "friction", "saturation", "mismatch")
    for k in flags:
        v = cfg["realism"][k]
        if v is not None:
            argv += [f"--{k.replace('_', '-')}", str(v)]
    return [*argv, "--json"]


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "stochastic", "--seed", "3", "--controller", "npd"],
        ["simulate", "circle", "--observer", "teso"],
        ["simulate", "peaking-velocity", "--observer", "reso"],
    ],
)
def test_simulate_config_repeats_the_run(argv, capsys) -> None:
    """Continuous runs: the config's values fed back as flags, and as Python arguments, give the
    same metrics; it names the gains, wo, integrator, seed and version; every metric has a unit."""
    data = _json(capsys, [*argv, "--json"])
    cfg = data["config"]
    assert {"scenario", "observer", "controller", "metrics"} <= set(data), sorted(data)
    assert cfg["command"] == "simulate" and cfg["version"] == __version__
    assert cfg["wo"] == 5.0 and cfg["method"] == "DOP853" and cfg["rtol"] == 1e-9
    assert cfg["atol"] == 1e-10 and cfg["dt_output"] == 1e-3 and not cfg["sampled"]
    assert cfg["gains"] and cfg["robot"]["m"] == 19.1, cfg["gains"]
    _units_cover(data, data["metrics"])
    again = _json(capsys, _simulate_argv(cfg))
    assert again["metrics"] == data["metrics"] and again["config"] == cfg
    run = run_scenario(cfg["scenario"], cfg["observer"], cfg["controller"], cfg["seed"],
                       rtol=cfg["rtol"], atol=cfg["atol"], dt_output=cfg["dt_output"],
                       backend=cfg["backend"])  # fmt: skip
    m = run.tracking_indices()
    if run.channels == ("x",):
        m |= run.estimation_indices("x")
    finite = {k: m[k] if math.isfinite(m[k]) else None for k in data["metrics"]}  # JSON: null
    assert finite == data["metrics"]
    assert run.config["gains"] == cfg["gains"] and run.config["wo"] == cfg["wo"]


def test_simulate_realistic_config_repeats_the_run(capsys) -> None:
    """--realistic with an override: the config records every realism value it used (noise,
    filter, friction, saturation, mismatch, Ts, design, delay, seed) and retyping them without
    --realistic repeats the run exactly."""
    data = _json(capsys, ["simulate", "circle", "--realistic", "--delay", "2", "--json"])
    cfg = data["config"]
    real = cfg["realism"]
    assert cfg["sampled"] and cfg["realistic"] and cfg["seed"] == 0
    assert real["ts"] == 0.01 and real["design"] == "current" and real["delay"] == 2
    assert real["noise_mm"] == 2.0 and real["cutoff"] == 30.0 and real["friction"] == 5.0
    assert real["saturation"] == 24.0 and real["mismatch"] == 0.1
    assert cfg["sampling"]["sensors"]["sigma_theta_mrad"] == 8.0
    assert cfg["simulated_robot"]["m"] == pytest.approx(1.1 * cfg["robot"]["m"])
    assert cfg["atol"] == 1e-12 and cfg["saturation_v"] == 24.0 and cfg["delay_samples"] == 2
    _units_cover(data, data["metrics"])
    assert data["units"]["saturation_fraction"] == "1"
    argv = _simulate_argv(cfg)
    assert "--realistic" not in argv
    again = _json(capsys, argv)
    assert again["metrics"] == data["metrics"]
    assert again["config"]["realism"] == real


# --- montecarlo, margins, claims ---------------------------------------------------------------


def test_montecarlo_config_repeats_the_campaign(capsys) -> None:
    argv = ["montecarlo", "sinusoid", "--runs", "2", "--seed", "4", "--uncertainty", "0.1"]
    data = _json(capsys, [*argv, "--jobs", "1", "--json"])
    cfg = data["config"]
    assert cfg["command"] == "montecarlo" and cfg["version"] == __version__
    assert cfg["runs"] == 2 and cfg["seed"] == 4 and cfg["uncertainty"] == 0.1
    assert cfg["method"] == "RK45" and cfg["rtol"] == 3e-6 and cfg["atol"] == 1e-7
    assert cfg["gains"]["lpd"] == {"Kp": 81.0, "Kd": 18.0} and set(cfg["wo"]) == set(
        cfg["observers"]
    )
    assert data["integrator"] == {"method": "RK45", "rtol": 3e-6, "atol": 1e-7}, "kept as it was"
    names = {k for stats in data["pairs"].values() for k in stats}
    _units_cover(data, names)
    again = ["montecarlo", cfg["scenario"], "--runs", str(cfg["runs"]), "--seed", str(cfg["seed"]),
             "--uncertainty", str(cfg["uncertainty"]), "--jobs", "1", "--json"]  # fmt: skip
    assert _json(capsys, again)["pairs"] == data["pairs"]


def test_montecarlo_sampled_config_records_the_robot(capsys) -> None:
    argv = ["montecarlo", "circle", "--runs", "1", "--jobs", "1", "--ts", "0.02", "--quiet"]
    data = _json(capsys, [*argv, "--friction", "3", "--json"])
    cfg = data["config"]
    assert cfg["sampled"] and cfg["realism"]["ts"] == 0.02 and cfg["realism"]["friction"] == 3.0
    assert cfg["loop"]["sampling"]["Ts"] == 0.02 and cfg["method"] == "DOP853"
    _units_cover(data, {k for stats in data["pairs"].values() for k in stats})


def test_margins_config_repeats_and_units(capsys) -> None:
    argv = ["margins", "--observer", "reso", "--wo", "4", "--kp", "30", "--ts", "0.01"]
    data = _json(capsys, [*argv, "--delay-samples", "1", "--json"])
    cfg = data["config"]
    assert data["settings"]["wo"] == 4.0, "settings kept as they were"
    assert cfg["command"] == "margins" and cfg["version"] == __version__
    assert cfg["robot_source"].startswith("paper") and cfg["robot"]["m"] == 19.1
    numbers = {k for r in data["margins"] for k in r if k not in ("observer", "channel", "stable")}
    _units_cover(data, numbers)
    assert data["units"]["delay_margin_s"] == "s" and data["units"]["phase_margin_deg"] == "deg"
    again = ["margins", "--observer", cfg["observers"][0], "--wo", str(cfg["wo"]), "--kp",
             str(cfg["kp"]), "--kd", str(cfg["kd"]), "--ts", str(cfg["Ts"]), "--design",
             cfg["design"], "--delay-samples", str(cfg["delay_samples"]), "--json"]  # fmt: skip
    assert _json(capsys, again)["margins"] == data["margins"]


def test_claims_config_and_units(capsys) -> None:
    """claims --json records the wo it used and which claims it reached, and a unit for every
    measured number (the frequency-domain ledger here, through --frequency-only;
    tests/test_cli.py checks the whole)."""
    data = _json(capsys, ["claims", "--wo", "10", "--frequency-only", "--json"])
    cfg = data["config"]
    assert cfg["frequency_only"] is True and cfg["time_domain_claims"] == []
    assert cfg["wo"] == 10.0 and cfg["time_domain_wo"] == [10.0] and cfg["version"] == __version__
    assert cfg["wo_applies_to"] == [c["id"] for c in data["claims"]]
    for c in data["claims"]:
        assert set(data["units"][c["id"]]) == set(c["measured"]), c["id"]
    u = data["units"]
    assert u["fig5-phase-lag-reduction"]["reduction_pct"] == "%"
    assert u["bandwidth-ordering"]["bandwidth_seso"] == "rad/s"
    assert u["remark1-lower-gains"]["gain_03_teso"] == "1/s^3"
    assert u["remark1-lower-gains"]["noise_gain_10wo_seso"] == "N s/m"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"measured": {"a_s": 1.0, "b": 2.0}, "units": {"a_s": "s"}}, r"missing \['b'\]"),
        ({"measured": {"a_s": 1.0}, "units": {"a_s": "s", "c": "m"}}, r"not measured \['c'\]"),
        ({"measured": {"a_s": 1.0}, "units": {"a_s": ""}}, "non-empty string"),
        ({"measured": {"a_s": 1.0}}, r"claim 'x'.*missing \['a_s'\]"),
    ],
)
def test_claim_declares_a_unit_for_every_measured_number(kwargs, match) -> None:
    from omr_freq.ledger import Claim

    with pytest.raises(ParameterError, match=match):
        Claim(id="x", source="s", statement="t", **kwargs)
    ok = Claim(id="x", source="s", statement="t", measured={"b": 1.0, "a": 2.0},
               units={"a": "s", "b": "1"})  # fmt: skip
    assert list(ok.units) == ["b", "a"], "units follow the measured order"


# --- the overview plot ---------------------------------------------------------------------------

_UNIT = re.compile(r"\((m|rad|N|N m|V|1/s|1/s\$\^2\$)\)$")


def _ylabels(p) -> list[str]:  # type: ignore[no-untyped-def]
    return [a.get_ylabel() for a in (*p.axes, *(t for t in p.twins if t is not None))]


def test_plot_returns_a_control_plot_like_object() -> None:
    from omr_freq.figures import OverviewPlot

    r = run_scenario("circle", "seso", "npd")
    p = r.plot()
    assert isinstance(p, OverviewPlot) and isinstance(p.figure, Figure)
    assert len(p.axes) == 4 and len(p.lines) == 4 and all(p.lines), [len(x) for x in p.lines]
    assert all(a.get_figure() is p.figure for a in p.axes)
    for row, lines in zip(p.axes, p.lines, strict=True):
        twin = p.twins[p.axes.index(row)]
        assert all(ln.axes in (row, twin) for ln in lines)
    assert len(p.lines[3]) == 3, "three wheel voltages"
    labels = _ylabels(p)
    assert all(_UNIT.search(y) for y in labels), labels
    assert all("^_" not in y for y in labels) and r"$\hat F_x$" in p.axes[1].get_ylabel()
    title = p.axes[0].get_title()
    assert "circle" in title and "SESO" in title and "NPD" in title, title
    assert p._repr_png_()[:4] == b"\x89PNG", "Jupyter shows it as its figure"


def test_plot_one_unit_per_axis() -> None:
    """x and y (m, N) never share a y axis with theta (rad, N m); k_p and k_d on their own."""
    p = run_scenario("square", "teso", "lpd").plot()
    for k, (row, lines) in enumerate(zip(p.axes, p.lines, strict=True)):
        on_row = [ln.get_label() for ln in lines if ln.axes is row]
        if k < 2:
            assert on_row and not any("theta" in s for s in on_row), on_row
            twin = [ln.get_label() for ln in lines if ln.axes is p.twins[k]]
            assert twin and all("theta" in s for s in twin), twin
    assert p.twins[0].get_ylabel() == r"$e_\theta$ (rad)"
    assert p.twins[1].get_ylabel().endswith("(N m)")
    assert (
        p.axes[2].get_ylabel() == r"$k_p$ (1/s$^2$)" and p.twins[2].get_ylabel() == r"$k_d$ (1/s)"
    )
    single = run_scenario("square", "teso", "lpd").plot(channel="theta")
    assert single.twins[0] is None and single.axes[0].get_ylabel() == r"$e_\theta$ (rad)"


def test_plot_honours_ax() -> None:
    """ax= (or axes=): the lines land in the given axes, no new figure is made."""
    import matplotlib.pyplot as plt

    fig = Figure()
    given = list(fig.subplots(4, 1).ravel())
    before = plt.get_fignums()
    r = run_scenario("peaking-posture", "seso", "lpd")
    p = r.plot(ax=given)
    assert p.figure is fig and list(p.axes) == given and plt.get_fignums() == before
    assert len(given[1].get_lines()) == 2 and p.lines[1][0].axes is given[1]
    assert given[3].get_ylabel() == r"$\tau_x$ (N)"
    p2 = r.plot(axes=list(Figure().subplots(4, 1).ravel()), title="mine")
    assert p2.axes[0].get_title() == "mine"
    with pytest.raises(ParameterError, match="4 Axes"):
        r.plot(ax=given[:3])
    with pytest.raises(ParameterError, match="not both"):
        r.plot(ax=given, axes=given)


def test_result_config_is_json_ready() -> None:
    r = run_scenario("square", "reso", "npd")
    cfg = json.loads(json.dumps(r.config))
    assert cfg["observer"] == "reso" and cfg["controller"] == "npd" and cfg["label"] == "square"
    assert cfg["gains"]["wc"] == 2.5 and cfg["duration"] == 40.0 and cfg["version"] == __version__


# --- tf and describe ----------------------------------------------------------------------------


@pytest.mark.parametrize(("name", "measured"), [("seso", "N s/m"), ("teso", "N/m")])
def test_tf_json_has_units_and_config(capsys, name: str, measured: str) -> None:
    d = _json(capsys, ["tf", name, "--wo", "2.5", "--json"])
    assert d["units"]["measurement_tf"].startswith(measured) and d["units"]["wo"] == "rad/s"
    assert d["config"] == {"command": "tf", "observer": name, "wo": 2.5,
                           "version": __version__}  # fmt: skip


def test_describe_json_has_a_unit_for_every_column(capsys) -> None:
    d = _json(capsys, ["describe", "faleso", "--fal-delta", "0.02", "--json"])
    columns = {k for k, v in d.items() if isinstance(v, float | list)}
    assert columns <= set(d["units"]) and set(d["units"]["teso"]) == set(d["teso"])
    assert d["units"]["amplitude_m"] == "m" and d["units"]["phase_lag_deg_1"] == "deg"
    assert d["config"]["fal_delta"] == 0.02 and d["config"]["command"] == "describe"
