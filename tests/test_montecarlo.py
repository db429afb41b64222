"""Tests of omr_freq.montecarlo: determinism across executors and chunkings, per-run seeds by
index, metrics equal to a single engine run of the same draw, a dask executor, bad input."""

from __future__ import annotations

import itertools
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from omr_freq import engine
from omr_freq import montecarlo as mc
from omr_freq.controllers import LPD
from omr_freq.errors import ParameterError, SimulationError
from omr_freq.metrics import tracking_indices
from omr_freq.scenarios import scenario

SHORT_CIRCLE = replace(scenario("circle"), duration=3.0)


@pytest.fixture(scope="module")
def campaign() -> mc.Campaign:
    """3 s of the circle, two observers x two controllers, parameters and initial spreads."""
    return mc.Campaign(
        SHORT_CIRCLE,
        observers=("teso", "seso"),
        controllers=("lpd", "npd"),
        parameters={"m": 0.2, "Iv": mc.Normal(0.05), "p1": 0.2, "p2": 0.1, "L0": 0.05},
        q0={"x": 0.05, "y": mc.Normal(0.02)},
        q_dot0=0.02,
    )


@pytest.fixture(scope="module")
def serial(campaign: mc.Campaign) -> mc.CampaignResult:
    """The reference: 10 runs in process."""
    return mc.run(campaign, runs=10, seed=7, executor="serial")


def _assert_equal(a: mc.CampaignResult, b: mc.CampaignResult, what: str) -> None:
    for k in a.parameters:
        assert np.array_equal(a.parameters[k], b.parameters[k]), f"{what}: draws of {k}"
    assert np.array_equal(a.q0, b.q0) and np.array_equal(a.q_dot0, b.q_dot0), f"{what}: q0"
    assert np.array_equal(a.noise_seeds, b.noise_seeds), f"{what}: noise seeds"
    for pair, values in a.metrics.items():
        for k, v in values.items():
            assert np.array_equal(v, b.metrics[pair][k]), f"{what}: {pair} {k}"


@pytest.mark.parametrize("chunk_size", [1, 3, 10])
def test_threads_and_chunkings_agree(
    campaign: mc.Campaign, serial: mc.CampaignResult, chunk_size: int
) -> None:
    """Same seed: bit-identical results with threads and any chunking."""
    with ThreadPoolExecutor(2) as pool:
        r = mc.run(campaign, runs=10, seed=7, executor=pool, chunk_size=chunk_size)
    _assert_equal(serial, r, f"threads, chunks of {chunk_size}")


def test_processes_agree(campaign: mc.Campaign, serial: mc.CampaignResult) -> None:
    """A ProcessPoolExecutor and the default shared pool give the same numbers."""
    with ProcessPoolExecutor(2) as pool:
        r = mc.run(campaign, runs=10, seed=7, executor=pool, chunk_size=4)
    _assert_equal(serial, r, "process pool")
    _assert_equal(serial, mc.run(campaign, runs=10, seed=7), "default executor")


@given(
    runs=st.integers(1, 20_000),
    workers=st.integers(1, 64),
    chunk_size=st.one_of(st.none(), st.integers(1, 500)),
)
def test_chunks_cover_every_run_once(runs: int, workers: int, chunk_size: int | None) -> None:
    """Task bounds tile [0, runs) in order, none empty; the guided default shrinks, at least as
    many tasks as workers when there are enough runs."""
    bounds = mc._chunks(runs, workers, chunk_size)
    assert bounds[0][0] == 0 and bounds[-1][1] == runs, f"{bounds[:3]}...{bounds[-3:]}"
    assert all(b > a for a, b in bounds), "an empty task"
    assert all(x[1] == y[0] for x, y in itertools.pairwise(bounds)), "gap or overlap"
    if chunk_size is None:
        sizes = [b - a for a, b in bounds]
        assert all(x >= y for x, y in itertools.pairwise(sizes)), f"not shrinking: {sizes}"
        assert len(bounds) >= min(runs, workers), f"{len(bounds)} tasks for {workers} workers"


def test_prefix_and_seed(campaign: mc.Campaign, serial: mc.CampaignResult) -> None:
    """Run i does not depend on how many runs there are; another seed draws differently."""
    r = mc.run(campaign, runs=4, seed=7, executor="serial")
    assert np.array_equal(r.q0, serial.q0[:4]), "the first runs of a longer campaign"
    other = mc.run(campaign, runs=4, seed=8, executor="serial")
    assert not np.array_equal(other.q0, r.q0), "another seed"


def test_seeds_are_spawned_by_index(campaign: mc.Campaign) -> None:
    """Run i's generator is the i-th child of SeedSequence(seed).spawn(...)."""
    plan = mc._plan(campaign)
    children = np.random.SeedSequence(7).spawn(6)
    for i in (0, 5):
        rng = np.random.default_rng(children[i])
        expected = [1.0 + d.draw(rng) for d in plan.dists]
        factors, *_ = mc._draws(plan, 7, i)
        assert np.array_equal(factors, expected), f"run {i}: draws from the spawned child"


def test_metrics_equal_a_single_engine_run(
    campaign: mc.Campaign, serial: mc.CampaignResult
) -> None:
    """Run 3 rebuilt by hand (perturbed PlantModel, its q0) gives the campaign's metrics, and
    those agree with tracking_indices of the run on a 1 ms grid."""
    i = 3
    nominal = engine.PlantModel.from_robot(scenario("circle").observer("seso").params)
    plant = replace(
        nominal, **{k: getattr(nominal, k) * v[i] for k, v in serial.parameters.items()}
    )
    sc = replace(SHORT_CIRCLE, q0=tuple(serial.q0[i]), q_dot0=tuple(serial.q_dot0[i]))
    loop = engine.prepare_scenario(sc, "seso", "npd", robot=plant, actuation="voltage")
    ours = loop.metrics(campaign.rtol, campaign.atol, method=campaign.method)
    for k, v in ours.items():
        assert v == serial.metrics[("seso", "npd")][k][i], f"{k}: campaign vs engine"
    grid = tracking_indices(loop.solve(1e-10, 1e-12, dt_output=1e-3))
    for k in ("iae_xy", "mae_xy", "iae_theta", "peak_voltage"):
        assert abs(ours[k] - grid[k]) < 1e-5 * max(1.0, grid[k]), f"{k}: {ours[k]} vs {grid[k]}"


def test_dask_executor_agrees(campaign: mc.Campaign) -> None:
    """A dask.distributed LocalCluster (threads, 2 workers) as a concurrent.futures executor."""
    distributed = pytest.importorskip("distributed")
    ref = mc.run(campaign, runs=8, seed=11, executor="serial")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        r = mc.run(campaign, runs=8, seed=11, executor=client.get_executor(), chunk_size=2)
    _assert_equal(ref, r, "dask")


def test_noise_seeds_redraw_the_disturbance() -> None:
    """Fig. 9's held Gaussian gets a new seed per run; without spreads nothing else varies."""
    sc = replace(scenario("stochastic"), duration=1.0)
    noisy = mc.run(mc.Campaign(sc, controllers=("lpd",)), runs=3, seed=0, executor="serial")
    iae = noisy.metric("iae_x", "seso", "lpd")
    assert len(set(noisy.noise_seeds.tolist())) == 3 and len(set(iae.tolist())) == 3, "noise"
    c = mc.Campaign(sc, controllers=("lpd",), noise=False)
    quiet = mc.run(c, runs=3, seed=0, executor="serial")
    assert len(set(quiet.metric("iae_x", "seso", "lpd").tolist())) == 1, "same run thrice"
    one = engine.run(sc, "seso", "lpd").loop.metrics(c.rtol, c.atol, method=c.method)["iae_x"]
    assert quiet.metric("iae_x", "seso", "lpd")[0] == one, "noise=False keeps the seed-0 signal"


def test_loop_rebuilds_each_draw(serial: mc.CampaignResult) -> None:
    """CampaignResult.loop(i, ...) is run i's loop: its metrics are the campaign's, bit for bit
    (parameters, start and, for Fig. 9, the redrawn disturbance)."""
    c = serial.campaign
    for i, pair in ((0, ("teso", "lpd")), (7, ("seso", "npd"))):
        m = serial.loop(i, *pair).metrics(c.rtol, c.atol, method=c.method)
        for k, v in m.items():
            assert v == serial.metrics[pair][k][i], f"run {i} {pair} {k}: {v} vs campaign"
    sc = replace(scenario("stochastic"), duration=1.0)
    cn = mc.Campaign(sc, controllers=("lpd",))
    noisy = mc.run(cn, runs=3, seed=4, executor="serial")
    for i in range(3):
        m = noisy.loop(i, "seso", "lpd").metrics(cn.rtol, cn.atol, method=cn.method)
        assert m["iae_x"] == noisy.metric("iae_x", "seso", "lpd")[i], f"noise draw {i}"


def test_grid_free_metrics_on_perturbed_draws(serial: mc.CampaignResult) -> None:
    """On the campaign's perturbed draws (p2 and L0 off, so B_true differs from B_nominal) the
    grid-free metrics at a tight tolerance equal tracking_indices of a 0.1 ms grid: the peak
    voltage within 1e-5 V (measured 4e-7 V; before the per-wheel search it missed interior
    peaks by up to 7e-3 V), every error index within 1e-8 (measured 1e-9)."""
    for pair in serial.campaign.pairs:
        for i in range(4):
            loop = serial.loop(i, *pair)
            ours = loop.metrics(1e-10, 1e-12)
            grid = tracking_indices(loop.solve(1e-10, 1e-12, dt_output=1e-4))
            for k, v in ours.items():
                tol = 1e-5 if k == "peak_voltage" else 1e-8
                assert abs(v - grid[k]) < tol, f"draw {i} {pair} {k}: {v} vs grid {grid[k]}"


def test_peak_voltage_at_the_campaign_tolerances() -> None:
    """At the campaign's own tolerances (long RK45 steps) the grid-free peak voltage is never
    below the 50 us grid of the same integration (same steps, same dense output) and exceeds it
    by the grid's resolution only (measured 2.3e-7 V). A vertex gate of (0, 1) missed a peak
    just inside a step by 4.5e-5 V on one of these draws."""
    c = mc.Campaign(
        SHORT_CIRCLE, observers=("seso", "teso"), controllers=("npd", "lpd"),
        parameters={"m": 0.2, "Iv": 0.2, "p1": 0.2, "p2": 0.1, "L0": 0.05},
        q0={"x": 0.05, "y": 0.05},
    )  # fmt: skip
    r = mc.run(c, runs=10, seed=11, executor="serial")
    for pair in c.pairs:
        for i in range(r.runs):
            ours = r.metric("peak_voltage", *pair)[i]
            res = r.loop(i, *pair).solve(c.rtol, c.atol, method=c.method, dt_output=5e-5)
            grid = tracking_indices(res)["peak_voltage"]
            assert -1e-9 < ours - grid < 1e-6, f"draw {i} {pair}: {ours} V vs grid {grid} V"


def test_accuracy_of_the_default_tolerances(serial: mc.CampaignResult) -> None:
    """The default RK45 at rtol 3e-6, atol 1e-7 stays within the 1e-6 the campaigns promise on
    every pair of this (3 s circle) campaign, and its IAE agrees with DOP853 at rtol 1e-9 to
    1e-5 relative (measured 7e-7). Over 150 draws of the full circle and square campaigns the
    error measured at most 9.8e-8 m in x-y, 2.1e-7 rad in theta (Campaign's docstring)."""
    acc = serial.accuracy(4, progress=False)
    assert set(acc) == set(serial.campaign.pairs), f"pairs {sorted(acc)}"
    for pair, err in acc.items():
        assert err.shape == (4,) and np.all(np.isfinite(err)), f"{pair}: {err}"
        assert err.max() < 1e-6, f"{pair}: max |q| error {err.max():.2e} m at the defaults"
        assert err.max() > 0.0, f"{pair}: zero error means the reference did not run"
    tight = mc.run(
        replace(serial.campaign, method="DOP853", rtol=1e-9), runs=4, seed=7, executor="serial"
    )
    for pair in serial.campaign.pairs:
        a = serial.metric("iae_xy", *pair)[:4]
        b = tight.metric("iae_xy", *pair)
        assert np.allclose(a, b, rtol=1e-5, atol=0.0), f"{pair}: RK45 {a} vs DOP853 {b}"


def test_tables(serial: mc.CampaignResult) -> None:
    """to_pandas: one row per run and pair; summary: quantiles per observer x controller."""
    df = serial.to_pandas()
    assert len(df) == 10 * 4, f"{len(df)} rows"
    assert {"run", "observer", "controller", "factor_m", "q0_x", "iae_xy", "peak_voltage"} <= set(
        df.columns
    ), f"columns {list(df.columns)}"
    s = serial.summary(quantiles=(0.1, 0.5, 0.9))
    med = s.loc[("seso", "npd", "median"), "iae_xy"]
    assert med == pytest.approx(np.median(serial.metric("iae_xy", "seso", "npd"))), "median"
    assert s.loc[("teso", "lpd", "q10"), "mae_xy"] <= s.loc[("teso", "lpd", "q90"), "mae_xy"], (
        "quantiles ordered"
    )
    with pytest.raises(ValueError, match="read-only"):
        serial.q0[0, 0] = 1.0


def test_failures_raise_or_record() -> None:
    """A diverging loop raises with run, pair and time, or is recorded as NaN."""
    sc = replace(SHORT_CIRCLE, lpd=LPD(-1e6, 18.0))
    c = mc.Campaign(sc, observers=("seso",), controllers=("lpd",))
    with pytest.raises(SimulationError, match=r"run 0 \(seso \+ lpd\) diverged") as info:
        mc.run(c, runs=2, executor="serial")
    assert info.value.t is not None and info.value.t < 1.0, f"time {info.value.t}"
    r = mc.run(c, runs=2, executor="serial", on_failure="record")
    assert len(r.failures) == 2 and np.all(np.isnan(r.metric("iae_xy", "seso", "lpd"))), "NaN"


BAD_CAMPAIGN = [
    ({"parameters": {"mass": 0.1}}, "unknown robot parameter 'mass'"),
    ({"parameters": {"m": -0.1}}, "non-negative uncertainty"),
    ({"parameters": {"m": 1.0}}, "keep the bound below 1"),
    ({"parameters": {"p1": mc.Normal(0.4)}}, "keep the bound below 1"),
    ({"parameters": {"m": "ten"}}, r"`parameters\['m'\]` must be a number"),
    ({"q0": {"z": 0.1}}, "unknown channel 'z' in `q0`"),
    ({"q_dot0": -0.1}, "non-negative uncertainty"),
    ({"observers": ("xeso",)}, "`observers` must be one of"),
    ({"controllers": ()}, "`controllers` must be a non-empty tuple"),
    ({"rtol": 0.0}, "`rtol` must be a positive"),
    ({"method": "LSODA"}, "`method` must be one of 'DOP853', 'RK45'"),
    ({"actuation": "magic"}, "`actuation` must be one of"),
    ({"scenario": "circle"}, "`scenario` must be a Scenario"),
]


@pytest.mark.parametrize(("kwargs", "match"), BAD_CAMPAIGN)
def test_campaign_bad_input(kwargs: dict, match: str) -> None:
    """Campaign refuses bad distributions and names, naming the argument and the fix."""
    args = {"scenario": SHORT_CIRCLE, **kwargs}
    with pytest.raises(ParameterError, match=match):
        mc.Campaign(**args)


BAD_RUN = [
    ({"runs": 0}, "`runs` must be a positive integer"),
    ({"runs": -5}, "`runs` must be a positive integer"),
    ({"runs": 2.5}, "`runs` must be a positive integer"),
    ({"seed": -1}, "`seed` must be a non-negative integer"),
    ({"executor": "cloud"}, "`executor` must be None, 'serial'"),
    ({"chunk_size": 0}, "`chunk_size` must be a positive integer"),
    ({"on_failure": "ignore"}, "`on_failure` must be one of"),
]


@pytest.mark.parametrize(("kwargs", "match"), BAD_RUN)
def test_run_bad_input(kwargs: dict, match: str) -> None:
    """run refuses bad runs, seeds, executors and chunk sizes."""
    args = {"runs": 2, "executor": "serial", **kwargs}
    with pytest.raises(ParameterError, match=match):
        mc.run(mc.Campaign(SHORT_CIRCLE), **args)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda r: r.loop(10, "seso", "npd"), r"`i` must be a run index in \[0, 10\)"),
        (lambda r: r.loop(0, "reso", "npd"), "`pair` must be one of"),
        (lambda r: r.accuracy(0), r"`runs` must be an integer in \[1, 10\]"),
        (lambda r: r.accuracy(11), r"`runs` must be an integer in \[1, 10\]"),
        (lambda r: r.accuracy(2.5), "`runs` must be an integer"),
        (lambda r: r.accuracy("2"), "`runs` must be an integer"),
        (lambda r: r.accuracy(True), "`runs` must be an integer"),
        (lambda r: r.accuracy(np.float64(1.0)), "`runs` must be an integer"),
    ],
)
def test_result_bad_input(serial: mc.CampaignResult, call: object, match: str) -> None:
    """loop and accuracy refuse run indices and pairs the campaign does not have."""
    with pytest.raises(ParameterError, match=match):
        call(serial)  # type: ignore[operator]
