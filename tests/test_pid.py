"""The equivalent PID (omr_freq.pid): closed forms by hand, and the loop it closes against the loop
of the observer and the PD, simulated by python-control."""

from __future__ import annotations

import json

import control as ct
import numpy as np
import pytest
import sympy as sp

from omr_freq.analysis.pid import PID_SYMBOLS, equivalent_pid
from omr_freq.cli import main
from omr_freq.models.robot import coriolis_matrix
from omr_freq.params import OBSERVERS, RobotParams
from omr_freq.symbolic.derivation import SYMBOLS
from omr_freq.symbolic.lti import observer_ss

s, wo, M = SYMBOLS["s"], SYMBOLS["wo"], SYMBOLS["M"]
kp, kd = PID_SYMBOLS["kp"], PID_SYMBOLS["kd"]
ORDER = {"teso": 3, "reso": 2, "seso": 1}


def test_seso_with_the_pd_is_an_ideal_pid():
    # By hand: F^ = Q (tau - M s^2 q) with Q = wo/(s + wo), so 1/(1 - Q) = (s + wo)/s and
    # C = M (kp + kd s + Q s^2)/(1 - Q) = M [kp wo/s + (kp + kd wo) + (kd + wo) s].
    e = equivalent_pid("seso")
    hand = M * (kp * wo / s + (kp + kd * wo) + (kd + wo) * s)
    assert sp.simplify(e.feedback - hand) == 0
    assert sp.simplify(e.Ki - M * kp * wo) == 0
    assert sp.simplify(e.Kp - M * (kp + kd * wo)) == 0
    assert sp.simplify(e.Kd - M * (kd + wo)) == 0
    assert e.filter == 1 and e.observer_filter == 1


@pytest.mark.parametrize("observer", OBSERVERS)
def test_observer_filter_closed_form(observer):
    # Q = (wo/(s + wo))^n: s Q/(1 - Q) = s wo^n/((s + wo)^n - wo^n), DC value wo/n.
    n = ORDER[observer]
    e = equivalent_pid(observer)
    assert sp.simplify(e.observer_gain - wo / n) == 0
    hand = n * wo ** (n - 1) * s / sp.expand((s + wo) ** n - wo**n)
    assert sp.simplify(e.observer_filter - hand) == 0
    assert sp.simplify(e.feedforward - M * s**2) == 0
    # Both forms reproduce C; the PID of the expansion matches C's Laurent series at s = 0.
    series = sp.series(e.feedback * s, s, 0, 3).removeO()
    for i, K in enumerate((e.Ki, e.Kp, e.Kd)):
        assert sp.simplify(series.coeff(s, i) - K) == 0


def _loops(observer: str, p: RobotParams, ch: str = "x"):
    """The closed loop of observer + PD and of the equivalent controller, inputs
    [qd, qd', qd'', d] (d: a force on the plant), outputs [q, tau]; both via interconnect."""
    Mj = p.M_channel(ch)
    c = float(coriolis_matrix(p, 0.0)[0, 0])
    k_p, k_d, w_o = 32.0, 5.02, 5.0
    plant = ct.ss(
        [[0, 1], [0, -c / Mj]],
        [[0, 0], [1 / Mj, 1 / Mj]],
        np.eye(2),
        0,
        inputs=["tau", "d"],
        outputs=["q", "v"],
        name="plant",
    )
    ref = ["qd", "qd_dot", "qd_ddot"]
    o = observer_ss(observer, w_o, p, ch)
    obs = ct.ss(o.A, o.B, o.C, o.D, inputs=["y", "tau"], outputs="F_hat", name="obs")
    ysel = ct.ss([], [], [], [[1.0]], inputs="q" if observer == "teso" else "v", outputs="y")
    law = ct.ss(
        [],
        [],
        [],
        [[Mj * k_p, Mj * k_d, Mj, -Mj * k_p, -Mj * k_d, 1.0]],
        inputs=[*ref, "q", "v", "F_hat"],
        outputs="tau",
        name="law",
    )
    # The reference from a generator, qd = r / (s^2 + 2 s + 1): qd, qd' and qd'' consistent at
    # every instant, zero at t = 0, whatever the input r.
    gen = ct.ss(
        [[0, 1], [-1, -2]],
        [[0], [1]],
        [[1, 0], [0, 1], [-1, -2]],
        [[0], [0], [1]],
        inputs="r",
        outputs=ref,
        name="gen",
    )
    loop1 = ct.interconnect([gen, plant, obs, ysel, law], inputs=["r", "d"], outputs=["q", "tau"])
    # Equivalent: tau = M qd'' - C(s) e, C = K_s s + R(s) with R proper (s e = v - qd').
    C = equivalent_pid(observer).controller_tf(w_o, k_p, k_d, Mj)
    num, den = np.asarray(C.num[0][0]), np.asarray(C.den[0][0])
    K_s, rem = np.polydiv(num, den)
    assert K_s.size == 2, "C is improper by one: the measured velocity's derivative term"
    R = ct.ss(
        ct.tf(np.polyadd(rem, [K_s[1] * x for x in den]), den), inputs="e", outputs="Re", name="R"
    )
    err = ct.ss(
        [],
        [],
        [],
        [[1.0, -1.0, 0.0, 0.0], [0.0, 0.0, 1.0, -1.0]],
        inputs=["q", "qd", "v", "qd_dot"],
        outputs=["e", "e_dot"],
        name="err",
    )
    law2 = ct.ss(
        [],
        [],
        [],
        [[Mj, -1.0, -K_s[0]]],
        inputs=["qd_ddot", "Re", "e_dot"],
        outputs="tau",
        name="law2",
    )
    loop2 = ct.interconnect([gen, plant, err, R, law2], inputs=["r", "d"], outputs=["q", "tau"])
    return loop1, loop2


@pytest.mark.parametrize("observer", OBSERVERS)
def test_equivalent_pid_reproduces_the_loop(observer, params):
    loop1, loop2 = _loops(observer, params)
    # A step of r (a reference move of 0.2 m) and a force of 5 N on the plant from t = 2 s (a
    # ramp over one grid step): inputs linear between grid points, which forced_response
    # integrates exactly, the same for both loops.
    t = np.linspace(0.0, 10.0, 1001)
    U = np.vstack([np.full_like(t, 0.2), np.where(t > 2.0, 5.0, 0.0)])
    y1 = np.asarray(ct.forced_response(loop1, T=t, U=U).outputs)
    y2 = np.asarray(ct.forced_response(loop2, T=t, U=U).outputs)
    for row, name in enumerate(("q", "tau")):
        scale = np.max(np.abs(y1[row]))
        assert np.max(np.abs(y1[row] - y2[row])) <= 1e-9 * scale, f"{name} differs"
    # As transfer functions on a grid: the same closed loop.
    w = np.logspace(-2, 3, 100)
    g1, g2 = np.asarray(loop1(1j * w)), np.asarray(loop2(1j * w))
    assert np.allclose(g1, g2, rtol=1e-9, atol=0), "closed-loop transfer functions differ"


def test_numeric_gains(params):
    Mx = params.M_channel("x")
    n = equivalent_pid("seso").numeric(5.0, 32.0, 5.02, Mx)
    assert n["Ki"] == pytest.approx(Mx * 32 * 5) and n["Kd"] == pytest.approx(Mx * 10.02)
    t = equivalent_pid("teso").numeric(5.0, 32.0, 5.02, Mx)
    assert t["Ki"] == pytest.approx(Mx * 32 * 5 / 3) and t["observer_gain"] == pytest.approx(5 / 3)


def test_cli_tf_pid(capsys):
    assert main(["tf", "seso", "--pid"]) == 0
    out = capsys.readouterr().out
    assert "feedback:" in out and "Ki: M*k_p*omega_o" in out
    assert main(["tf", "reso", "--pid", "--wo", "5", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    Mx = RobotParams().M_channel("x")
    assert data["Ki"] == pytest.approx(Mx * 32 * 5 / 2) and "omega_o" not in data["feedback"]
