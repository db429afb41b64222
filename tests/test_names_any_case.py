"""Names are case-insensitive in the Python API: any spelling is accepted and the canonical
lower-case name is what is stored and used downstream (issue 16)."""

from __future__ import annotations

import pytest

from omr_freq.controllers.pd import LPD_SIMULATION, NPD, make_controller
from omr_freq.errors import ParameterError, check_choice
from omr_freq.observers.continuous import Observer, derivation_key
from omr_freq.studies.ren2020.scenarios import SCENARIOS, scenario


def test_check_choice_returns_the_canonical_choice() -> None:
    assert check_choice("observer", "TESO", ("teso", "reso"), ignore_case=True) == "teso"
    assert check_choice("observer", "Reso", ("teso", "reso"), ignore_case=True) == "reso"
    assert check_choice("method", "DOP853", ("dop853",), ignore_case=True) == "dop853"
    assert check_choice("method", "rk45", ("RK45", "DOP853"), ignore_case=True) == "RK45"


def test_check_choice_stays_exact_by_default() -> None:
    with pytest.raises(
        ParameterError, match=r"`observer` must be one of 'teso', 'reso', got 'TESO'"
    ):
        check_choice("observer", "TESO", ("teso", "reso"))


@pytest.mark.parametrize("bad", ["xeso", "", None, 3, "teso "])
def test_unknown_name_still_names_the_choices(bad: object) -> None:
    with pytest.raises(ParameterError, match=r"`observer` must be one of 'teso', 'reso'"):
        check_choice("observer", bad, ("teso", "reso"), ignore_case=True)


def test_names_differing_only_by_case_stay_unambiguous() -> None:
    choices = ("Ts", "ts", "wo")
    assert check_choice("parameter", "Ts", choices, ignore_case=True) == "Ts"
    assert check_choice("parameter", "ts", choices, ignore_case=True) == "ts"
    assert check_choice("parameter", "WO", choices, ignore_case=True) == "wo"
    with pytest.raises(ParameterError, match=r"`parameter` = 'TS' is ambiguous: .*'Ts', 'ts'"):
        check_choice("parameter", "TS", choices, ignore_case=True)


def test_observer_stores_the_canonical_name() -> None:
    assert Observer("SESO").name == "seso"
    assert Observer("GeSo").name == "geso"
    assert derivation_key("CASCADE", None) == ("cascade", None)


def test_scenario_and_controller_any_case() -> None:
    name = next(iter(SCENARIOS))
    assert scenario(name.upper()) is SCENARIOS[name]
    assert make_controller("LPD-SIM") is LPD_SIMULATION
    assert isinstance(make_controller("NPD"), NPD)
    with pytest.raises(ParameterError, match=r"`controller` must be one of 'lpd'"):
        make_controller("pid")
    with pytest.raises(ParameterError, match=r"`scenario` must be one of"):
        scenario("no-such-scenario")


def test_scenario_observer_any_case() -> None:
    sc = next(iter(SCENARIOS.values()))
    assert sc.observer("RESO").name == "reso"


def test_solve_options_backend_and_campaign_any_case() -> None:
    import numpy as np

    from omr_freq.campaigns import montecarlo as mc
    from omr_freq.sim import SolveOptions, solve

    assert SolveOptions("rk45").method == "RK45"
    loop = mc.scenario_loop(scenario("circle"), "seso", "npd")
    opts = SolveOptions("RK45", 3e-6, 1e-7, dt_output=0.05)
    a, b = solve(loop, opts, backend="NUMBA"), solve(loop, opts)
    assert a.backend == "numba" and np.array_equal(a.q, b.q)
    c = mc.Campaign(scenario("circle"), observers=("SESO", "teso"), controllers="NPD",
                    method="rk45")  # fmt: skip
    assert (c.observers, c.controllers, c.method) == (("seso", "teso"), ("npd",), "RK45")
    with pytest.raises(ParameterError, match="twice"):
        mc.Campaign(scenario("circle"), observers=("SESO", "seso"))


def test_simulate_any_case() -> None:
    import numpy as np

    from omr_freq.sim.wrappers import simulate

    ref = scenario("circle").reference
    a = simulate("TESO", "NPD", ref, duration=1.0)
    b = simulate("teso", "npd", ref, duration=1.0)
    assert a.loop.observer.name == "teso" and np.array_equal(a.q, b.q)
