"""The one core (omr_freq.sim): the three backends held against each other on the same loop, over
the paper's loops and over random robots, gains and initial states; the result type's faces.

The backends share the definitions (the kernels) but not the integrator (the compiled stepper,
scipy's solve_ivp, python-control's input_output_response) nor, for python-control, the
composition of the blocks (control.interconnect). At rtol 1e-10 each integrates to about 1e-9, so
1e-6 m (rad) is the issue's agreement bound with room to spare on any CPU.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from omr_freq.controllers.pd import LPD, NPD, make_controller
from omr_freq.errors import ParameterError
from omr_freq.observers.continuous import Observer
from omr_freq.params import OBSERVERS, PlantModel, RobotParams
from omr_freq.sim.solver import solve
from omr_freq.sim.spec import Loop, Sampling, SolveOptions
from omr_freq.studies.ren2020.scenarios import CircleReference, scenario

TIGHT = SolveOptions(method="DOP853", rtol=1e-10, atol=1e-12, dt_output=0.01)
# The paper's loops over their start-up transients and (square) two corners.
SHORT = {"circle": 6.0, "square": 21.0}
BOUND = 1e-6  # m (x, y) and rad (theta): the agreement bound


def _paper_loop(name: str, obs: str, ctrl: str, duration: float | None = None) -> Loop:
    sc = scenario(name)
    return Loop(
        sc.observer(obs), make_controller(ctrl, lpd_default=sc.lpd), sc.reference,
        sc.duration if duration is None else duration, sc.q0, sc.q_dot0, label=name,
    )  # fmt: skip


@pytest.mark.parametrize("name", ["circle", "square"])
@pytest.mark.parametrize("obs", OBSERVERS)
@pytest.mark.parametrize("ctrl", ["lpd", "npd"])
def test_three_backends_agree_on_the_paper_loops(name: str, obs: str, ctrl: str) -> None:
    """numba, scipy and python-control give the same trajectory (the square piece by piece)."""
    loop = _paper_loop(name, obs, ctrl, SHORT[name])
    a = solve(loop, TIGHT)
    b = solve(loop, TIGHT, backend="scipy")
    c = solve(loop, TIGHT, backend="control")
    for other, label in ((b, "scipy"), (c, "control")):
        assert np.array_equal(other.t, a.t), f"{label}: another grid"
        dq = np.abs(other.q - a.q).max()
        assert dq < BOUND, f"{name} {obs}+{ctrl}: numba vs {label} {dq:.3g}"


_robots = st.builds(
    lambda fm, fi, fl, fp: RobotParams(m=19.1 * fm, Iv=0.65 * fi, L0=0.25 * fl, kb=0.02076 * fp),
    *(st.floats(0.7, 1.3) for _ in range(4)),
)
_controllers = st.one_of(
    st.builds(LPD, st.floats(10.0, 100.0), st.floats(3.0, 20.0)),
    st.builds(NPD, st.floats(1.5, 4.0)),
)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    robot=_robots,
    plant_scale=st.floats(0.85, 1.15),
    ctrl=_controllers,
    name=st.sampled_from(OBSERVERS),
    wo=st.floats(3.0, 10.0),
    q0=st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=3),
    q_dot0=st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=3),
)
def test_backends_agree_on_random_loops(robot, plant_scale, ctrl, name, wo, q0, q_dot0) -> None:
    """Random nominal robots, gains, bandwidths, initial states and a mismatched plant (voltage
    actuation): the backends agree within the bound."""
    obs = Observer(name, wo=wo, params=robot)
    nominal = PlantModel.from_robot(robot)
    plant = replace(nominal, m=nominal.m * plant_scale, p2=nominal.p2 / plant_scale)
    loop = Loop(obs, ctrl, CircleReference(), 3.0, (0.8 + q0[0], q0[1], q0[2]), q_dot0,
                plant=plant, actuation="voltage")  # fmt: skip
    a = solve(loop, TIGHT)
    for backend in ("scipy", "control"):
        b = solve(loop, TIGHT, backend=backend)
        dq = np.abs(b.q - a.q).max()
        assert dq < BOUND, f"numba vs {backend}: {dq:.3g}"


@pytest.mark.parametrize(("name", "obs", "ctrl"), [("circle", "teso", "lpd"),
                                                   ("square", "seso", "npd")])  # fmt: skip
def test_sampled_numba_and_scipy_agree(name: str, obs: str, ctrl: str) -> None:
    """The realistic sampled robot (noise, filtered velocity, saturation, friction, mismatch,
    delay): the compiled and the solve_ivp integration between samples agree."""
    from omr_freq.models.actuation import OPTITRACK, Actuators, ModelMismatch, WheelFriction

    base = _paper_loop(name, obs, ctrl, duration=10.0)
    loop = base.replace(
        plant=ModelMismatch(0.1, 0.1, 0.1).apply(base.observer.params), actuation="voltage",
        friction=WheelFriction(5.0, 2.0), actuators=Actuators(u_limit_v=24.0, delay_samples=2),
        sampling=Sampling(0.01, "current", OPTITRACK, seed=1),
    )  # fmt: skip
    opts = SolveOptions(rtol=1e-10, atol=1e-12)
    a = solve(loop, opts)
    b = solve(loop, opts, backend="scipy")
    assert np.abs(a.q - b.q).max() < BOUND, "sampled: numba vs scipy"
    assert a.t.size == loop.n_samples + 1


def test_control_backend_refuses_the_sampled_loop() -> None:
    loop = _paper_loop("circle", "seso", "npd", 1.0).replace(sampling=Sampling(0.01))
    with pytest.raises(ParameterError, match=r"backend='control'.*'numba' or 'scipy'"):
        solve(loop, backend="control")


def test_numba_refuses_a_method_it_does_not_run() -> None:
    with pytest.raises(ParameterError, match="backend='scipy'"):
        solve(_paper_loop("circle", "seso", "npd", 1.0), SolveOptions(method="Radau"))


def test_result_faces() -> None:
    """A short repr, named signals, pandas and python-control's TimeResponseData."""
    r = solve(_paper_loop("circle", "seso", "npd", 2.0), SolveOptions(dt_output=0.01))
    text = repr(r)
    assert len(text) < 200 and "seso+npd" in text and "continuous" in text, text
    df = r.to_pandas()
    assert isinstance(df, pd.DataFrame) and df.index.name == "t"
    assert np.array_equal(df["q_x"].to_numpy(), r.q[:, 0]), "pandas column q_x"
    tr = r.to_control()
    assert tr.outputs.shape[1] == r.t.size and "F_hat_theta" in tr.output_labels
    assert np.array_equal(tr.states[:3], r.q.T), "states start with q"
    with pytest.raises(ValueError, match="read-only"):
        r.q[0, 0] = 1.0


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"duration": -1.0}, "`duration` must be a positive"),
        ({"q0": (0.0, 0.0)}, "`q0` must be 3 finite"),
        ({"pd_on": "estimated"}, "needs an observer that estimates q"),
        ({"total": "both"}, "`total` must be one of"),
        ({"reference": lambda t: t}, "wrap plain functions with FunctionReference"),
    ],
)
def test_loop_bad_input(change: dict, match: str) -> None:
    base = _paper_loop("circle", "seso", "npd", 1.0)
    with pytest.raises(ParameterError, match=match):
        base.replace(**change)
