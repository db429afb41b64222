"""Choosing wo (omr_freq.tuning): the choice meets its constraints and a slightly larger wo does
not; the noise against omr_freq.noise; unmeetable constraints name the binding one."""

from __future__ import annotations

import json

import numpy as np
import pytest

from omr_freq.analysis import tuning
from omr_freq.analysis.margins import loop_margins
from omr_freq.analysis.noise import SensorModel, noise_std
from omr_freq.analysis.tuning import (
    Constraints,
    TuningError,
    observer_noise_std,
    pd_gains,
    tradeoff,
    tune,
)
from omr_freq.cli import main
from omr_freq.models.actuation import Sensors

GRID = np.geomspace(1.0, 30.0, 12)


def test_pd_rule_passes_through_the_paper_design():
    assert pd_gains(5.0) == pytest.approx((32.0, 5.02))
    kp, kd = pd_gains(10.0)
    assert kp == pytest.approx(128.0) and kd == pytest.approx(10.04)


@pytest.mark.parametrize("observer", ["teso", "seso"])
def test_noise_matches_omr_freq_noise(observer):
    t = tradeoff(observer, 0.01, 2.0, [3.0, 5.0])
    for wo, std in zip(t.wo, t.noise_std_N, strict=True):
        sensor = SensorModel("position_only", sigma_q_m=0.002, velocity_filter_rad_s=30.0)
        ref = noise_std(observer, wo, 0.01, sensor, "current", *pd_gains(wo))
        assert std == pytest.approx(ref.std_F_hat_open_N, rel=1e-9)
    assert np.all(np.diff(t.noise_std_N) > 0), "more bandwidth, more noise"


def _independent(observer: str, wo: float) -> tuple[float, float, float]:
    kp, kd = pd_gains(wo)
    s = Sensors(velocity="filtered", cutoff_rad_s=30.0)
    ms = [loop_margins(observer, wo, kp, kd, channel=c, Ts=0.01, sensors=s) for c in ("x", "theta")]
    if not all(m.stable for m in ms):
        return -np.inf, -np.inf, np.inf
    return (
        min(m.delay_margin_s for m in ms),
        min(m.phase_margin_deg for m in ms),
        observer_noise_std(observer, wo, 0.01, 2.0),
    )


@pytest.mark.parametrize(
    ("observer", "cons", "binding"),
    [
        ("seso", Constraints(max_noise_std_N=5.0), "max_noise_std_N"),
        (
            "teso",
            Constraints(min_delay_margin_s=0.1, min_phase_margin_deg=45.0),
            "min_delay_margin_s",
        ),
    ],
)
def test_choice_is_the_largest_that_meets_the_constraints(observer, cons, binding):
    r = tune(observer, 0.01, 2.0, cons, wo_values=GRID, simulate=False)
    assert r.binding == binding
    dm, pm, noise = _independent(observer, r.wo)
    assert dm >= (cons.min_delay_margin_s or 0) and pm >= (cons.min_phase_margin_deg or 0)
    assert noise <= (cons.max_noise_std_N or np.inf)
    # 0.2 % above the choice the binding constraint fails (the bisection stops at 0.1 %).
    dm, pm, noise = _independent(observer, 1.002 * r.wo)
    broken = {
        "min_delay_margin_s": dm < (cons.min_delay_margin_s or 0),
        "min_phase_margin_deg": pm < (cons.min_phase_margin_deg or 0),
        "max_noise_std_N": noise > (cons.max_noise_std_N or np.inf),
    }
    assert broken[binding]
    assert (r.kp, r.kd) == pytest.approx(pd_gains(r.wo))


def test_no_constraint_stops_at_stability():
    r = tune("seso", 0.01, 2.0, None, wo_values=GRID, simulate=False)
    assert r.binding == "stability"
    assert all(m.stable for m in r.margins)


@pytest.mark.parametrize(
    ("cons", "name", "flag"),
    [
        (Constraints(min_delay_margin_s=50.0), "min_delay_margin_s", "--min-delay-margin"),
        (Constraints(min_phase_margin_deg=89.0), "min_phase_margin_deg", "--min-phase-margin"),
        (Constraints(max_noise_std_N=1e-9), "max_noise_std_N", "--max-noise-std"),
    ],
)
def test_unmeetable_constraints_name_the_binding_one(cons, name, flag):
    with pytest.raises(TuningError, match=flag) as info:
        tune("reso", 0.01, 2.0, cons, wo_values=GRID, simulate=False)
    err = info.value
    assert err.constraint == name and err.shortfall > 0 and err.wo in GRID
    t = tradeoff("reso", 0.01, 2.0, GRID)
    best = {
        "min_delay_margin_s": np.nanmax(t.delay_margin_s),
        "min_phase_margin_deg": np.nanmax(t.phase_margin_deg),
        "max_noise_std_N": np.min(t.noise_std_N),
    }[name]
    bound = next(iter(cons.active().values()))
    assert err.shortfall == pytest.approx(abs(bound - best), rel=1e-9), "short by the best value"


def test_bad_input():
    with pytest.raises(Exception, match="Ts"):
        tradeoff("seso", 0.2)  # the differentiator above Nyquist
    with pytest.raises(Exception, match="observer"):
        tradeoff("nleso")
    with pytest.raises(Exception, match="min_delay_margin_s"):
        Constraints(min_delay_margin_s=-1.0)
    with pytest.raises(Exception, match="wo_values"):
        tradeoff("seso", 0.01, 2.0, [5.0, 1.0])


@pytest.mark.slow
def test_cli_tune(monkeypatch, capsys, tmp_path, mpl):
    monkeypatch.setattr(tuning, "WO_GRID", GRID)
    plot = tmp_path / "tradeoff.png"
    assert (
        main(["tune", "--observer", "seso", "--max-noise-std", "5", "--json", "--plot", str(plot)])
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    assert d["binding"] == "max_noise_std_N" and d["noise_std_N"] <= 5.0
    assert d["delay_margin_s"] >= 0.05 and d["phase_margin_deg"] >= 45.0
    assert {"iae_xy", "mae_xy", "peak_estimation_error_N"} <= set(d["tracking"])
    numbers = {k for k, v in d.items() if isinstance(v, float)}
    assert numbers <= set(d["units"]) and d["units"]["kp"] == "1/s^2"
    assert set(d["units"]["tracking"]) == set(d["tracking"])
    assert set(d["units"]["constraints"]) == set(d["constraints"])
    cfg = d["config"]
    assert cfg["command"] == "tune" and cfg["observer"] == "seso" and cfg["version"]
    assert cfg["constraints"]["max_noise_std_N"] == 5.0 and cfg["robot"]["m"] == 19.1
    assert plot.stat().st_size > 1000
    assert main(["tune", "--observer", "teso", "--min-delay-margin", "50"]) == 2
    err = capsys.readouterr().err
    assert "--min-delay-margin" in err and "short" in err
