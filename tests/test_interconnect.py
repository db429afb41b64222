"""Tests of omr_freq.interconnect: the python-control loop in both forms, against each other and
against the compiled loop (nominal and mismatched robot), its structure, bad input."""

from __future__ import annotations

from dataclasses import replace

import control as ct
import numpy as np
import pytest

from omr_freq.controllers.pd import LPD, NPD
from omr_freq.errors import ParameterError
from omr_freq.observers.continuous import Observer
from omr_freq.params import RobotParams
from omr_freq.sim.control import FORMS, OUTPUTS, closed_loop, initial_state
from omr_freq.sim.pack import pack
from omr_freq.sim.solver import solve
from omr_freq.sim.spec import Loop, SolveOptions
from omr_freq.studies.ren2020.scenarios import CircleReference

P = RobotParams()
TOL = {"solve_ivp_method": "DOP853", "solve_ivp_kwargs": {"rtol": 1e-11, "atol": 1e-12}}
Q0, QD0 = (0.8, 0.0, 0.0), (0.0, 0.0, 0.0)


@pytest.mark.parametrize(("name", "ctrl"), [("teso", LPD(32.0, 5.02)), ("seso", NPD())])
def test_forms_agree_with_each_other_and_the_compiled_loop(name: str, ctrl: object) -> None:
    """2 s of the circle: interconnect and monolithic give the same q and F^ (1e-10), and both
    the compiled loop's (1e-9 m: each integrates to about 1e-11)."""
    obs = Observer(name, params=P)
    loop_spec = Loop(obs, ctrl, CircleReference(), 2.0, Q0, QD0)
    ours = solve(loop_spec, SolveOptions(rtol=1e-11, atol=1e-12, dt_output=0.01))
    x0 = initial_state(obs, Q0, QD0)
    assert np.array_equal(x0, pack(loop_spec).x0), "initial state as the compiled loop's"
    outs = {}
    for form in FORMS:
        loop = closed_loop(obs, ctrl, CircleReference(), form=form)
        outs[form] = ct.input_output_response(loop, ours.t, 0.0, x0, **TOL).outputs.T
    d = float(np.abs(outs["interconnect"] - outs["monolithic"]).max())
    assert d < 1e-8, f"{name}: the two forms differ by {d:.3g}"
    for form, y in outs.items():
        dq = float(np.abs(y[:, :3] - ours.q).max())
        dF = float(np.abs(y[:, 3:] - ours.F_hat).max())
        assert dq < 1e-9, f"{name} {form}: q differs from the compiled loop's by {dq:.3g} m"
        assert dF < 1e-6, f"{name} {form}: F^ differs from the compiled loop's by {dF:.3g} N"


def test_mismatched_robot_is_voltage_actuation() -> None:
    """A heavier robot with stronger wheels than the model: the loop equals the compiled loop's
    ``actuation="voltage"`` run of the same plant."""
    heavy = replace(P, m=1.2 * P.m, kt=1.1 * P.kt)  # heavier, stronger motors (p2 up)
    obs = Observer("seso", params=P)
    spec = Loop(obs, NPD(), CircleReference(), 2.0, Q0, QD0, plant=heavy, actuation="voltage")
    ours = solve(spec, SolveOptions(rtol=1e-11, atol=1e-12, dt_output=0.01))
    loop = closed_loop(obs, NPD(), CircleReference(), robot=heavy, form="monolithic")
    y = ct.input_output_response(loop, ours.t, 0.0, initial_state(obs, Q0, QD0), **TOL).outputs
    dq = float(np.abs(y[:3].T - ours.q).max())
    assert dq < 1e-9, f"mismatched robot: q differs from the engine's by {dq:.3g} m"
    nominal = solve(Loop(obs, NPD(), CircleReference(), 2.0, Q0, QD0), SolveOptions(dt_output=0.01))
    assert np.abs(nominal.q - ours.q).max() > 1e-4, "the mismatch must change the run"


@pytest.mark.parametrize("form", FORMS)
def test_structure(form: str) -> None:
    """No inputs, outputs q and F^, states [q, q', z] (6 + the observer's)."""
    obs = Observer("reso", params=P)
    loop = closed_loop(obs, "npd", CircleReference(), form=form)
    assert loop.ninputs == 0, f"{loop.ninputs} inputs"
    assert tuple(loop.output_labels) == OUTPUTS, f"outputs {loop.output_labels}"
    assert loop.nstates == 6 + obs.n_states, f"{loop.nstates} states"


BAD = [
    (lambda: closed_loop("seso", "npd", CircleReference()), "`observer` must be a three-channel"),
    (
        lambda: closed_loop(Observer("seso", channels=("x",)), "npd", CircleReference()),
        "`observer` must be a three-channel",
    ),
    (lambda: closed_loop(Observer("seso"), "pid", CircleReference()), "`controller`"),
    (lambda: closed_loop(Observer("seso"), "npd", 0.8), "`reference` must be callable"),
    (
        lambda: closed_loop(Observer("seso"), "npd", CircleReference(), robot="heavy"),
        "`robot` must be a RobotParams",
    ),
    (
        lambda: closed_loop(Observer("seso"), "npd", CircleReference(), form="blocks"),
        "`form` must be one of",
    ),
    (lambda: initial_state(Observer("seso"), (0.8, 0.0), QD0), "`q0` and `q_dot0` must have"),
    (lambda: initial_state("seso", Q0, QD0), "`observer` must be an Observer"),
]


@pytest.mark.parametrize(("call", "match"), BAD)
def test_bad_input(call: object, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        call()  # type: ignore[operator]
