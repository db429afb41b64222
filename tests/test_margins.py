"""Loop margins (omr_freq.margins) against independent computations.

* the loop assembled from the derived transfer functions (SymPy's measurement and input paths of
  each observer, the damped plant) and the loop interconnected by python-control from
  ``observer_ss`` and the plant, both through ``control.stability_margins``;
* the delay margin against a Pade-approximated delay (stable at 0.97 DM, unstable at 1.03 DM);
* the sampled margins converging to the continuous ones as Ts -> 0 (the zero-order hold's Ts/2 of
  delay first);
* the sampled delay margin against the linearized sampled loop with whole samples of delay, and
  the gain margin against the loop's poles with the gain scaled;
* the disk margin against ``control.disk_margins``.
"""

from __future__ import annotations

import json
import math

import control as ct
import numpy as np
import pytest
import sympy as sp

from omr_freq.analysis.margins import (
    KD_TRACKING,
    KP_TRACKING,
    LoopMargins,
    loop_margins,
    loop_transfer,
    margins_table,
)
from omr_freq.cli import main
from omr_freq.controllers.pd import LPD
from omr_freq.errors import ParameterError
from omr_freq.models.actuation import Actuators, Sensors
from omr_freq.models.robot import coriolis_matrix
from omr_freq.observers.continuous import Observer
from omr_freq.params import CHANNELS, OBSERVERS, RobotParams
from omr_freq.sim.sampled import sampled_loop_stability
from omr_freq.symbolic.derivation import SYMBOLS, derive
from omr_freq.symbolic.lti import observer_ss, sympy_to_tf

WO = 5.0


def _damping(p: RobotParams, ch: str) -> float:
    j = CHANNELS.index(ch)
    return float(coriolis_matrix(p, 0.0)[j, j])


def _loop_from_derived_tfs(observer: str, p: RobotParams, ch: str) -> ct.TransferFunction:
    """L = [M (kp + kd s) - G_y s^(2-k)] / (1 - G_tau) / (M s^2 + c s), from SymPy's G_y, G_tau."""
    d = derive(observer)
    s = SYMBOLS["s"]
    M = p.M_channel(ch)
    k = d.plant_order
    G_y, G_tau = d.measurement_tf_wo, d.input_tf_wo
    C = (M * (KP_TRACKING + KD_TRACKING * s) - G_y * s ** (2 - k)) / (1 - G_tau)
    L = C / (M * s**2 + _damping(p, ch) * s)
    return sympy_to_tf(sp.cancel(L), {SYMBOLS["wo"]: WO, SYMBOLS["M"]: M})


def _loop_interconnected(observer: str, p: RobotParams, ch: str) -> ct.StateSpace:
    """python-control's interconnect of observer_ss, the damped plant and the PD, broken at the
    plant input: input u_p, output -tau."""
    M = p.M_channel(ch)
    plant = ct.ss(
        [[0, 1], [0, -_damping(p, ch) / M]],
        [[0], [1 / M]],
        np.eye(2),
        0,
        inputs="u_p",
        outputs=["q", "v"],
        name="plant",
    )
    obs = observer_ss(observer, WO, p, ch)
    y = "q" if observer == "teso" else "v"
    pd = ct.ss(
        [],
        [],
        [],
        [[-M * KP_TRACKING, -M * KD_TRACKING, 1.0]],
        inputs=["q", "v", "F_hat"],
        outputs="tau",
        name="pd",
    )
    obs = ct.ss(obs.A, obs.B, obs.C, obs.D, inputs=["y", "tau"], outputs="F_hat", name="obs")
    neg = ct.ss([], [], [], [[-1.0]], inputs="tau", outputs="minus_tau", name="neg")
    ypass = ct.ss([], [], [], [[1.0]], inputs=y, outputs="y", name="ysel")
    return ct.interconnect([plant, obs, pd, neg, ypass], inputs="u_p", outputs="minus_tau")


@pytest.mark.parametrize("observer", OBSERVERS)
@pytest.mark.parametrize("channel", ["x", "theta"])
def test_margins_match_two_independent_loops(observer, channel, params):
    m = loop_margins(observer, WO, channel=channel)
    assert m.stable
    for L in (
        _loop_from_derived_tfs(observer, params, channel),
        _loop_interconnected(observer, params, channel),
    ):
        gm, pm, _sm, _wpc, wgc, _wms = ct.stability_margins(L)
        # stability_margins refines crossings by root finding: agreement to its precision.
        assert pm == pytest.approx(m.phase_margin_deg, abs=1e-6), "phase margin"
        assert wgc == pytest.approx(m.crossover_rad_s, rel=1e-7), "gain crossover"
        assert math.isinf(gm) and m.gain_margins_db == (), "no phase crossover: GM unbounded"
        # The loops are the same transfer function: compare on a grid too.
        w = np.logspace(-2, 3, 200)
        mine = m.response(w)
        theirs = np.asarray(L(1j * w)).reshape(-1)
        assert np.allclose(mine, theirs, rtol=1e-9, atol=0), "L(jw) differs"


@pytest.mark.parametrize("observer", OBSERVERS)
def test_delay_margin_against_pade(observer):
    m = loop_margins(observer, WO)
    L = ct.tf(m.loop)
    for factor, stable in ((0.97, True), (1.03, False)):
        num, den = ct.pade(factor * m.delay_margin_s, 12)
        closed = ct.feedback(L * ct.tf(num, den), 1)
        worst = float(np.max(closed.poles().real))
        assert (worst < 0) == stable, f"{factor} DM: largest real pole {worst:.3g}"


@pytest.mark.parametrize("observer", OBSERVERS)
def test_sampled_margins_converge_to_continuous(observer):
    c = loop_margins(observer, WO)
    errs = []
    for Ts in (1e-2, 1e-3, 1e-4):
        m = loop_margins(observer, WO, Ts=Ts)
        # The zero-order hold delays by Ts/2: the first-order term of the delay margin.
        assert abs(m.delay_margin_s - (c.delay_margin_s - Ts / 2)) <= 0.02 * Ts
        # Phase: the hold's lag wc Ts/2 plus the discrete observer's, of the same order.
        assert abs(m.phase_margin_deg - c.phase_margin_deg) <= 2 * math.degrees(
            c.crossover_rad_s * Ts
        )
        errs.append(abs(m.phase_margin_deg - c.phase_margin_deg))
    assert errs[0] / errs[1] > 8 and errs[1] / errs[2] > 8, f"not first order: {errs}"


@pytest.mark.parametrize("observer", OBSERVERS)
def test_sampled_delay_margin_is_the_linear_loops_whole_sample_limit(observer):
    Ts = 0.01
    m = loop_margins(observer, WO, channel="x", Ts=Ts)
    d = math.floor(m.delay_margin_s / Ts)
    obs = Observer(observer, WO, channels=("x",))

    def rho(delay: int) -> float:
        return sampled_loop_stability(
            obs, LPD(KP_TRACKING, KD_TRACKING), Ts, actuators=Actuators(delay_samples=delay)
        ).spectral_radius

    assert rho(d) < 1.0 < rho(d + 1), "the margin must sit between the last stable and the first "
    # With d samples in the loop the remaining margin is the rest, to rounding.
    rest = loop_margins(observer, WO, channel="x", Ts=Ts, delay_samples=d)
    assert rest.delay_margin_s == pytest.approx(m.delay_margin_s - d * Ts, abs=1e-9)


@pytest.mark.parametrize("observer", OBSERVERS)
def test_sampled_gain_margin_against_scaled_loop(observer):
    m = loop_margins(observer, WO, channel="x", Ts=0.01)
    (gm,) = m.gain_margins_db
    A, B, C = (np.asarray(x) for x in (m.loop.A, m.loop.B, m.loop.C))
    for factor, stable in ((0.99, True), (1.01, False)):
        k = factor * 10 ** (gm / 20)
        rho = float(np.max(np.abs(np.linalg.eigvals(A - k * B @ C))))
        assert (rho < 1.0) == stable, f"gain x {k:.4g}: spectral radius {rho:.6g}"


@pytest.mark.parametrize("Ts", [None, 0.01])
def test_disk_margin_against_python_control(Ts):
    for m in margins_table(OBSERVERS, ("x",), WO, Ts=Ts):
        w = np.logspace(-4, math.log10(1e5 if Ts is None else 0.999 * math.pi / Ts), 3000)
        dm, dgm, dpm = ct.disk_margins(m.loop, w, skew=0.0)
        # Ours refines the grid's minimum: never above it, and within the grid's resolution.
        assert m.disk_margin <= dm + 1e-12
        assert m.disk_margin == pytest.approx(dm, rel=2e-3)
        assert m.disk_gain_margin_db == pytest.approx(dgm, rel=5e-3)
        assert m.disk_phase_margin_deg == pytest.approx(dpm, rel=5e-3)


def test_sensitivity_peaks_are_the_grid_maxima():
    m = loop_margins("teso", WO, channel="theta")
    w = np.logspace(-3, 4, 20001)
    S, T = m.sensitivities(w)
    assert m.sensitivity_peak >= np.max(np.abs(S)) - 1e-12
    assert m.sensitivity_peak == pytest.approx(np.max(np.abs(S)), rel=1e-6)
    assert m.complementary_sensitivity_peak == pytest.approx(np.max(np.abs(T)), rel=1e-6)
    # 1/max|S| is the distance of the Nyquist curve from -1: at most the phase-margin chord.
    chord = 2 * math.sin(math.radians(m.phase_margin_deg) / 2)
    assert 1 / m.sensitivity_peak <= chord + 1e-9


def test_velocity_filter_costs_margin():
    plain = loop_margins("seso", WO, Ts=0.01)
    filt = loop_margins("seso", WO, Ts=0.01, sensors=Sensors(velocity="filtered"))
    cont = loop_margins("seso", WO, sensors=Sensors(velocity="filtered"))
    assert filt.delay_margin_s < plain.delay_margin_s
    # The continuous loop with the continuous differentiator: within the sampling's first order.
    assert 0 < cont.delay_margin_s - filt.delay_margin_s <= 0.01


@pytest.mark.parametrize("kp", [-5.0, 0.0])
def test_unstable_gains_report_no_margins(kp):
    m = loop_margins("seso", WO, kp=kp)
    assert not m.stable and m.stability_abscissa >= 0
    assert m.phase_margin_deg is None and m.delay_margin_s is None and m.gain_margins_db == ()
    d = m.to_dict()
    assert d["stable"] is False
    assert all(d[k] is None for k in d if k not in ("observer", "channel", "stable"))


def test_unstable_loop_cannot_carry_margins():
    with pytest.raises(ParameterError, match="no margin numbers"):
        LoopMargins(
            observer="seso",
            channel="x",
            wo=5,
            kp=1,
            kd=1,
            Ts=None,
            design=None,
            delay_samples=0,
            velocity_filter_rad_s=None,
            stable=False,
            stability_abscissa=1.0,
            phase_margin_deg=30.0,
        )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"observer": "nleso"}, "observer"),
        ({"channel": "z"}, "channel"),
        ({"wo": -1.0}, "wo"),
        ({"Ts": -0.01}, "Ts"),
        ({"delay_samples": 3}, "delay_samples"),
        ({"Ts": 0.01, "delay_samples": 1.5}, "delay_samples"),
        ({"Ts": 0.01, "design": "rk4"}, "design"),
        ({"kp": float("nan")}, "Kp"),
    ],
)
def test_bad_input(kwargs, match):
    args = {"observer": "seso", **kwargs}
    with pytest.raises(ParameterError, match=match):
        loop_transfer(**args)


def test_cli_margins_json_contract(capsys):
    assert main(["margins", "--observer", "seso", "--channel", "x", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    (rec,) = data["margins"]
    assert set(rec) >= {
        "observer",
        "channel",
        "crossover_rad_s",
        "phase_margin_deg",
        "gain_margins_db",
        "delay_margin_s",
        "disk_margin",
        "stable",
    }
    m = loop_margins("seso", WO)
    assert rec["stable"] is True and rec["delay_margin_s"] == pytest.approx(m.delay_margin_s)
    assert rec["gain_margins_db"] == []


def test_cli_margins_unstable_and_all(capsys):
    assert main(["margins", "--kp", "-5", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["margins"]) == 9
    for rec in data["margins"]:
        assert rec["stable"] is False and rec["phase_margin_deg"] is None
        assert rec["delay_margin_s"] is None and rec["gain_margins_db"] is None
    assert main(["margins", "--observer", "teso", "--ts", "0.01", "--channel", "theta"]) == 0
    out = capsys.readouterr().out
    assert "sampled loop" in out and "theta" in out


def test_cli_margins_bad_input_and_plot(tmp_path, capsys, mpl):
    assert main(["margins", "--delay-samples", "2"]) == 2
    assert "--ts" in capsys.readouterr().err
    assert main(["margins", "--ts", "-1"]) == 2
    assert main(["margins", "--plot", str(tmp_path / "no" / "f.png")]) == 2
    out = tmp_path / "st.png"
    assert main(["margins", "--observer", "reso", "--plot", str(out)]) == 0
    assert out.stat().st_size > 1000


def test_cli_robot_file(tmp_path, capsys):
    good = tmp_path / "r.toml"
    good.write_text("[robot]\nm = 25.0\n", encoding="utf-8")
    assert (
        main(["margins", "--observer", "seso", "--channel", "x", "--json", "--robot", str(good)])
        == 0
    )
    heavy = json.loads(capsys.readouterr().out)["margins"][0]
    ref = loop_margins("seso", WO, params=RobotParams(m=25.0))
    assert heavy["delay_margin_s"] == pytest.approx(ref.delay_margin_s)
    bad = tmp_path / "b.toml"
    bad.write_text("[robot]\nmass = 25.0\n", encoding="utf-8")
    assert main(["margins", "--robot", str(bad)]) == 2
    assert "did you mean 'm'" in capsys.readouterr().err
    assert main(["margins", "--robot", str(tmp_path / "none.toml")]) == 2
