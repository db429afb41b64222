"""Tests of omr_freq.montecarlo: determinism across executors and chunkings, per-run seeds by
index, metrics equal to single runs of the same draw (batch and grid), sampled and user-built
loops, a dask executor, failures and refusals, bad input."""

from __future__ import annotations

import itertools
import json
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from omr_freq.analysis.metrics import tracking_indices
from omr_freq.campaigns import montecarlo as mc
from omr_freq.campaigns.runner import chunk_bounds
from omr_freq.controllers.pd import LPD
from omr_freq.errors import ParameterError, SimulationError, UnstableLoopError
from omr_freq.params import PlantModel
from omr_freq.sim.batch import batch_metrics, batch_of
from omr_freq.sim.solver import solve
from omr_freq.sim.spec import SolveOptions
from omr_freq.studies.ren2020.scenarios import scenario
from omr_freq.studies.ren2020.sensitivity import IDEAL, REALISTIC, real_loop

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


def assert_same(a: mc.CampaignResult, b: mc.CampaignResult, what: str) -> None:
    """Every draw and every metric bit for bit."""
    for k in a.parameters:
        assert np.array_equal(a.parameters[k], b.parameters[k]), f"{what}: draws of {k}"
    assert np.array_equal(a.q0, b.q0) and np.array_equal(a.q_dot0, b.q_dot0), f"{what}: q0"
    assert np.array_equal(a.noise_seeds, b.noise_seeds), f"{what}: noise seeds"
    assert np.array_equal(a.sensor_seeds, b.sensor_seeds), f"{what}: sensor seeds"
    for pair, values in a.metrics.items():
        for k, v in values.items():
            assert np.array_equal(v, b.metrics[pair][k], equal_nan=True), f"{what}: {pair} {k}"
    assert a.failures == b.failures, f"{what}: failures"


@pytest.mark.parametrize("chunk_size", [1, 3, 10])
def test_threads_and_chunkings_agree(
    campaign: mc.Campaign, serial: mc.CampaignResult, chunk_size: int
) -> None:
    """Same seed: bit-identical results with threads and any chunking."""
    with ThreadPoolExecutor(2) as pool:
        r = mc.run(campaign, runs=10, seed=7, executor=pool, chunk_size=chunk_size)
    assert_same(serial, r, f"threads, chunks of {chunk_size}")


def test_processes_agree(campaign: mc.Campaign, serial: mc.CampaignResult) -> None:
    """A ProcessPoolExecutor, a worker count and the default shared pool: the same numbers."""
    with ProcessPoolExecutor(2) as pool:
        r = mc.run(campaign, runs=10, seed=7, executor=pool, chunk_size=4)
    assert_same(serial, r, "process pool")
    assert_same(serial, mc.run(campaign, runs=10, seed=7, executor=2), "two workers")
    assert_same(serial, mc.run(campaign, runs=10, seed=7), "default executor")


@given(
    runs=st.integers(1, 20_000),
    workers=st.integers(1, 64),
    chunk_size=st.one_of(st.none(), st.integers(1, 500)),
    largest=st.one_of(st.none(), st.integers(1, 2000)),
)
def test_chunks_cover_every_run_once(
    runs: int, workers: int, chunk_size: int | None, largest: int | None
) -> None:
    """Task bounds tile [0, runs) in order, none empty; the guided default shrinks, never
    exceeds its cap, and gives at least as many tasks as workers when there are enough runs."""
    bounds = chunk_bounds(runs, workers, chunk_size, largest)
    assert bounds[0][0] == 0 and bounds[-1][1] == runs, f"{bounds[:3]}...{bounds[-3:]}"
    assert all(b > a for a, b in bounds), "an empty task"
    assert all(x[1] == y[0] for x, y in itertools.pairwise(bounds)), "gap or overlap"
    if chunk_size is None:
        sizes = [b - a for a, b in bounds]
        assert all(x >= y for x, y in itertools.pairwise(sizes)), f"not shrinking: {sizes}"
        assert len(bounds) >= min(runs, workers), f"{len(bounds)} tasks for {workers} workers"
        assert largest is None or max(sizes) <= largest, f"{max(sizes)} > cap {largest}"


def test_prefix_and_seed(campaign: mc.Campaign, serial: mc.CampaignResult) -> None:
    """Run i does not depend on how many runs there are; another seed draws differently."""
    r = mc.run(campaign, runs=4, seed=7, executor="serial")
    assert np.array_equal(r.q0, serial.q0[:4]), "the first runs of a longer campaign"
    assert np.array_equal(
        r.metric("iae_xy", "seso", "npd"), serial.metric("iae_xy", "seso", "npd")[:4]
    )
    other = mc.run(campaign, runs=4, seed=8, executor="serial")
    assert not np.array_equal(other.q0, r.q0), "another seed"


def test_seeds_are_spawned_by_index(campaign: mc.Campaign, serial: mc.CampaignResult) -> None:
    """Run i's generator is the i-th child of SeedSequence(seed).spawn(...): the parameters by
    name first, then q0 per channel."""
    children = np.random.SeedSequence(7).spawn(6)
    for i in (0, 5):
        rng = np.random.default_rng(children[i])
        factors = [1.0 + d.draw(rng) for d in campaign.parameters.values()]
        assert [serial.parameters[k][i] for k in campaign.parameters] == factors, f"run {i}"
        dq0 = [0.0 if d is None else d.draw(rng) for d in campaign.q0]
        assert np.array_equal(serial.q0[i], np.asarray(SHORT_CIRCLE.q0) + dq0), f"run {i} q0"


def test_metrics_equal_a_loop_built_by_hand(
    campaign: mc.Campaign, serial: mc.CampaignResult
) -> None:
    """Run 3 rebuilt from its recorded draws (perturbed PlantModel, its start, the scenario's
    loop with voltage actuation) gives the campaign's metrics bit for bit, and those agree with
    tracking_indices of the run on a 1 ms grid to the integration's error."""
    i, pair = 3, ("seso", "npd")
    loop = mc.scenario_loop(SHORT_CIRCLE, *pair, actuation="voltage")
    nominal = PlantModel.from_robot(loop.observer.params)
    plant = replace(
        nominal, **{k: getattr(nominal, k) * v[i] for k, v in serial.parameters.items()}
    )
    bm = batch_metrics(
        batch_of(loop, [plant], [serial.q0[i]], [serial.q_dot0[i]]), campaign.options()
    )
    for k, v in zip(bm.names, bm.values[0], strict=True):
        assert v == serial.metrics[pair][k][i], f"{k}: campaign vs a batch of one"
    run_loop = loop.replace(plant=plant, q0=tuple(serial.q0[i]), q_dot0=tuple(serial.q_dot0[i]))
    grid = tracking_indices(solve(run_loop, SolveOptions(rtol=1e-10, atol=1e-12, dt_output=1e-3)))
    for k in ("iae_xy", "mae_xy", "iae_theta", "peak_voltage"):
        v = serial.metrics[pair][k][i]
        assert abs(v - grid[k]) < 1e-5 * max(1.0, grid[k]), f"{k}: {v} vs {grid[k]}"


def test_dask_executor_agrees(campaign: mc.Campaign, serial: mc.CampaignResult) -> None:
    """A dask.distributed LocalCluster (threads, 2 workers) as a concurrent.futures executor."""
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        r = mc.run(campaign, runs=10, seed=7, executor=client.get_executor(), chunk_size=2)
    assert_same(serial, r, "dask")


def test_noise_seeds_redraw_the_disturbance() -> None:
    """Fig. 9's held Gaussian gets a new seed per run; without spreads nothing else varies; with
    noise=False every run is the scenario's own (seed-0) loop."""
    sc = replace(scenario("stochastic"), duration=1.0)
    noisy = mc.run(mc.Campaign(sc, controllers=("lpd",)), runs=3, seed=0, executor="serial")
    iae = noisy.metric("iae_x", "seso", "lpd")
    assert len(set(noisy.noise_seeds.tolist())) == 3 and len(set(iae.tolist())) == 3, "noise"
    c = mc.Campaign(sc, controllers=("lpd",), noise=False)
    quiet = mc.run(c, runs=3, seed=0, executor="serial")
    assert len(set(quiet.metric("iae_x", "seso", "lpd").tolist())) == 1, "same run thrice"
    loop = mc.scenario_loop(sc, "seso", "lpd")
    one = batch_metrics(batch_of(loop, [loop.true_plant], [loop.q0], [loop.q_dot0]), c.options())
    assert quiet.metric("iae_x", "seso", "lpd")[0] == one.values[0, 0], "the seed-0 signal"


def test_loop_rebuilds_each_draw(serial: mc.CampaignResult) -> None:
    """CampaignResult.loop(i, ...) is run i's loop: re-run alone (packed from the loop, its
    redrawn disturbance tabulated) its metrics are the campaign's, bit for bit."""
    for i, pair in ((0, ("teso", "lpd")), (7, ("seso", "npd"))):
        for k, v in serial.metrics_of(i, *pair).items():
            assert v == serial.metrics[pair][k][i], f"run {i} {pair} {k}: {v} vs campaign"
    sc = replace(scenario("stochastic"), duration=1.0)
    noisy = mc.run(mc.Campaign(sc, controllers=("lpd",)), runs=3, seed=4, executor="serial")
    for i in range(3):
        loop = noisy.loop(i, "seso", "lpd")
        assert loop.disturbance.seed == noisy.noise_seeds[i], f"draw {i}: its noise seed"
        m = noisy.metrics_of(i, "seso", "lpd")
        assert m["iae_x"] == noisy.metric("iae_x", "seso", "lpd")[i], f"noise draw {i}"


def _grid_free_vs_grid(serial: mc.CampaignResult, method: str, draws: int) -> list[str]:
    """Where the grid-free metrics at rtol 1e-10 miss tracking_indices of a 0.1 ms grid: the
    peak voltage by 1e-5 V or more, an error index by 1e-8 or more."""
    tight = SolveOptions(method, 1e-10, 1e-12)
    misses = []
    for pair in serial.campaign.pairs:
        for i in range(draws):
            loop = serial.loop(i, *pair)
            bm = batch_metrics(batch_of(loop, [loop.true_plant], [loop.q0], [loop.q_dot0]), tight)
            grid = tracking_indices(solve(loop, replace(tight, dt_output=1e-4)))
            for k, v in zip(bm.names, bm.values[0], strict=True):
                if not abs(v - grid[k]) < (1e-5 if k == "peak_voltage" else 1e-8):
                    misses.append(f"draw {i} {pair} {k}: {v} vs grid {grid[k]}")
    return misses


def test_grid_free_metrics_on_perturbed_draws(serial: mc.CampaignResult) -> None:
    """On the campaign's perturbed draws (p2 and L0 off, so B_true differs from B_nominal) the
    grid-free metrics at a tight tolerance equal tracking_indices of a 0.1 ms grid: the peak
    voltage within 1e-5 V (measured 4e-7 V; before the per-wheel search it missed interior
    peaks by up to 7e-3 V), every error index within 1e-8 (measured 1e-9)."""
    assert not _grid_free_vs_grid(serial, "RK45", 3)


def test_grid_free_metrics_with_dop853(serial: mc.CampaignResult) -> None:
    """The same check with DOP853 (campaigns may choose it; Campaign(method="DOP853")): its extra
    dense-output stages once overwrote the step-end outputs the metrics read (misses of 6e-7)."""
    assert not _grid_free_vs_grid(serial, "DOP853", 3)


def test_peak_voltage_at_the_campaign_tolerances(serial: mc.CampaignResult) -> None:
    """At the campaign's own tolerances (long RK45 steps) the grid-free peak voltage is never
    below the 50 us grid of the same integration (same steps, same dense output) and exceeds it
    by the grid's resolution only (measured 2.3e-7 V)."""
    c = serial.campaign
    for pair in c.pairs:
        for i in range(0, serial.runs, 2):
            ours = serial.metric("peak_voltage", *pair)[i]
            grid = tracking_indices(solve(serial.loop(i, *pair), c.options(dt_output=5e-5)))
            assert -1e-9 < ours - grid["peak_voltage"] < 1e-6, f"draw {i} {pair}: {ours} V"


def test_accuracy_of_the_default_tolerances(serial: mc.CampaignResult) -> None:
    """The default RK45 at rtol 3e-6, atol 1e-7 stays within the 1e-6 the campaigns promise on
    every pair of this (3 s circle) campaign, and its IAE agrees with RK45 at rtol 1e-10 to
    1e-5 relative (measured 7e-7). Over
    150 draws of the full circle and square campaigns the error measured at most 9.8e-8 m in
    x-y, 2.1e-7 rad in theta (Campaign's docstring)."""
    acc = serial.accuracy(4, progress=False)
    assert set(acc) == set(serial.campaign.pairs), f"pairs {sorted(acc)}"
    for pair, err in acc.items():
        assert err.shape == (4,) and np.all(np.isfinite(err)), f"{pair}: {err}"
        assert err.max() < 1e-6, f"{pair}: max |q| error {err.max():.2e} m at the defaults"
        assert err.max() > 0.0, f"{pair}: zero error means the reference did not run"
    tight = mc.run(
        replace(serial.campaign, rtol=1e-10, atol=1e-12), runs=4, seed=7, executor="serial"
    )
    for pair in serial.campaign.pairs:
        a = serial.metric("iae_xy", *pair)[:4]
        b = tight.metric("iae_xy", *pair)
        assert np.allclose(a, b, rtol=1e-5, atol=0.0), f"{pair}: {a} vs rtol 1e-10 {b}"


def test_tables(serial: mc.CampaignResult) -> None:
    """to_pandas: one row per run and pair; summary: quantiles per observer x controller."""
    df = serial.to_pandas()
    assert len(df) == 10 * 4, f"{len(df)} rows"
    assert {"run", "observer", "controller", "factor_m", "q0_x", "iae_xy", "peak_voltage"} <= set(
        df.columns
    ), f"columns {list(df.columns)}"
    assert "sensor_seed" not in df.columns, "a continuous campaign has no sensors"
    s = serial.summary(quantiles=(0.1, 0.5, 0.9))
    med = s.loc[("seso", "npd", "median"), "iae_xy"]
    assert med == pytest.approx(np.median(serial.metric("iae_xy", "seso", "npd"))), "median"
    assert s.loc[("teso", "lpd", "q10"), "mae_xy"] <= s.loc[("teso", "lpd", "q90"), "mae_xy"], (
        "quantiles ordered"
    )
    with pytest.raises(ValueError, match="read-only"):
        serial.q0[0, 0] = 1.0


def test_failures_raise_or_record() -> None:
    """A diverging loop raises with run, pair and time, or is recorded as NaN, counted per pair
    with its index and cause."""
    sc = replace(SHORT_CIRCLE, lpd=LPD(-1e6, 18.0))
    c = mc.Campaign(sc, observers=("seso",), controllers=("lpd", "npd"))
    with pytest.raises(SimulationError, match=r"run 0 \(seso \+ lpd\) diverged") as info:
        mc.run(c, runs=2, executor="serial")
    assert info.value.t is not None and info.value.t < 1.0, f"time {info.value.t}"
    r = mc.run(c, runs=2, executor="serial", on_failure="record")
    assert [f[:3] for f in r.failures] == [(0, "seso", "lpd"), (1, "seso", "lpd")], r.failures
    assert all(f[4] == "diverged" and f[3] < 1.0 for f in r.failures), r.failures
    assert r.failure_counts == {("seso", "lpd"): 2, ("seso", "npd"): 0}
    assert np.all(np.isnan(r.metric("iae_xy", "seso", "lpd"))), "NaN where it failed"
    assert np.all(np.isfinite(r.metric("iae_xy", "seso", "npd"))), "the other pair ran"
    assert r.summary().loc[("seso", "lpd", "failed"), "iae_xy"] == 2.0


# --- any loop: sampled, user-built, sweeps -------------------------------------------------------


@pytest.fixture(scope="module")
def real_loops() -> dict[tuple[str, str], object]:
    """The realistic sampled robot on 3 s of the circle, the paper's two experimental loops."""
    pairs = (("teso", "lpd"), ("seso", "npd"))
    return {p: real_loop("circle", *p, REALISTIC, duration=3.0) for p in pairs}


def test_sampled_campaign_matches_single_runs(real_loops: dict) -> None:
    """A campaign of the realistic sampled robot: each run equals sim.solve of its loop (the
    perturbed robot, the start, a fresh sensor-noise seed) on the sample instants, bit for bit;
    threads and chunks give the same numbers; noise=False keeps the loop's own seed."""
    c = mc.Campaign(
        scenario("circle"), loops=real_loops, parameters={"m": 0.2}, q0={"x": 0.05},
        method="DOP853", rtol=1e-9, atol=1e-12,
    )  # fmt: skip
    r = mc.run(c, runs=3, seed=2, executor="serial")
    assert c.sampled and "saturation_fraction_max" in r.metric_names
    for pair in c.pairs:
        for i in range(3):
            loop = r.loop(i, *pair)
            assert loop.sampling.seed == r.sensor_seeds[i] and loop.plant.m != 19.1 * 1.1
            ind = solve(loop, c.options()).tracking_indices()
            for k in r.metric_names:
                assert ind[k] == r.metric(k, *pair)[i], f"{pair} run {i} {k}"
    assert len(set(r.sensor_seeds.tolist())) == 3 and "sensor_seed" in r.to_pandas().columns
    with ThreadPoolExecutor(2) as pool:
        assert_same(r, mc.run(c, runs=3, seed=2, executor=pool, chunk_size=1), "threads")
    fixed = mc.run(replace(c, noise=False, parameters={}, q0=None), runs=2, executor="serial")
    ind = solve(real_loops[("seso", "npd")], c.options()).tracking_indices()
    assert fixed.metric("iae_xy", "seso", "npd").tolist() == [ind["iae_xy"]] * 2


def test_a_user_loop_and_a_sweep_of_loops() -> None:
    """Campaign(loops=Loop): the pair is named by the loop; a pair mapped to several loops runs
    loop i as run i (a sweep), and `runs` must match."""
    loop = mc.scenario_loop(SHORT_CIRCLE, "reso", "npd").replace(label="mine")
    c = mc.Campaign(loops=loop, parameters={"p1": 0.3})
    assert c.pairs == (("reso", "npd"),) and c.name == "mine" and not c.sampled
    r = mc.run(c, runs=3, seed=1, executor="serial")
    assert np.all(np.isfinite(r.metric("iae_xy", "reso", "npd")))
    durations = (1.0, 2.0, 3.0)
    sweep = mc.Campaign(loops={("reso", "npd"): [loop.replace(duration=d) for d in durations]},
                        noise=False)  # fmt: skip
    s = mc.run(sweep, runs=3, executor="serial")
    iae = s.metric("iae_x", "reso", "npd")
    assert np.all(np.diff(iae) > 0), f"a longer run accumulates more error: {iae}"
    one = mc.run(mc.Campaign(loops=loop.replace(duration=2.0), noise=False), 1, executor="serial")
    assert one.metric("iae_x", "reso", "npd")[0] == iae[1], "run 1 is the 2 s loop"
    with pytest.raises(ParameterError, match="`runs` must be 3"):
        mc.run(sweep, runs=2, executor="serial")


def test_unstable_sampled_loops_are_refused_or_recorded() -> None:
    """A sampled loop whose linearization is unstable (a 0.4 s delay) is refused before any
    run, or recorded as refused with its message; allow_unstable runs it."""
    bad = real_loop("circle", "seso", "npd", IDEAL.with_value("delay_samples", 40), duration=1.0)
    c = mc.Campaign(loops=bad, method="DOP853", rtol=1e-9, atol=1e-12)
    with pytest.raises(UnstableLoopError, match=r"unstable at `Ts` = 0\.01 s"):
        mc.run(c, runs=2, executor="serial")
    r = mc.run(c, runs=2, executor="serial", on_failure="record")
    assert [f[4][:9] for f in r.failures] == ["refused: "] * 2 and "delay 40" in r.failures[0][4]
    assert np.all(np.isnan(r.metric("iae_xy", "seso", "npd")))
    ran = mc.run(replace(c, allow_unstable=True), runs=1, executor="serial", on_failure="record")
    assert not any(f[4].startswith("refused") for f in ran.failures), ran.failures


# --- bad input ------------------------------------------------------------------------------------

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
    ({"method": "LSODA"}, "`method` must be one of 'RK45', 'DOP853'"),
    ({"actuation": "magic"}, "`actuation` must be one of"),
    ({"scenario": "circle"}, "`scenario` must be a Scenario"),
    ({"scenario": None}, "needs a `scenario` or `loops`"),
    ({"loops": {}}, "`loops` must be a Loop or a non-empty mapping"),
    ({"loops": {"seso": None}}, "`loops` keys must be"),
    ({"loops": {("a", "b"): 3}}, "must be a Loop or a sequence"),
    ({"noise": "yes"}, "`noise` must be True or False"),
]


@pytest.mark.parametrize(("kwargs", "match"), BAD_CAMPAIGN)
def test_campaign_bad_input(kwargs: dict, match: str) -> None:
    """Campaign refuses bad distributions, names and loops, naming the argument and the fix."""
    args = {"scenario": SHORT_CIRCLE, **kwargs}
    with pytest.raises(ParameterError, match=match):
        mc.Campaign(**args)


def test_loops_must_be_alike() -> None:
    """The loops of one campaign share channels, start and kind (the draws add to one start)."""
    a = mc.scenario_loop(SHORT_CIRCLE, "seso", "npd")
    with pytest.raises(ParameterError, match="the same q0"):
        mc.Campaign(loops={("a", "x"): a, ("b", "x"): a.replace(q0=(0.0, 0.0, 0.0))})
    sampled = real_loop("circle", "seso", "npd", IDEAL, duration=3.0)
    with pytest.raises(ParameterError, match="the same sampling"):
        mc.Campaign(loops={("a", "x"): a, ("b", "x"): sampled})
    channel = mc.scenario_loop(scenario("sinusoid"), "seso", "lpd")
    with pytest.raises(ParameterError, match="the same channels"):
        mc.Campaign(loops={("a", "x"): a, ("b", "x"): channel})


BAD_RUN = [
    ({"runs": 0}, "`runs` must be a positive integer"),
    ({"runs": -5}, "`runs` must be a positive integer"),
    ({"runs": 2.5}, "`runs` must be a positive integer"),
    ({"seed": -1}, "`seed` must be a non-negative integer"),
    ({"executor": "cloud"}, "`executor` must be None, 'serial'"),
    ({"executor": 0}, "worker count must be positive"),
    ({"chunk_size": 0}, "`chunk_size` must be a positive integer"),
    ({"on_failure": "ignore"}, "`on_failure` must be one of"),
    ({"retries": -1}, "`retries` must be a non-negative integer"),
]


@pytest.mark.parametrize(("kwargs", "match"), BAD_RUN)
def test_run_bad_input(kwargs: dict, match: str) -> None:
    """run refuses bad runs, seeds, executors, chunk sizes and retries."""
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


# --- the command line -----------------------------------------------------------------------------


def test_cli_realistic_campaign(capsys: pytest.CaptureFixture) -> None:
    """`montecarlo --realistic` runs every pair on the realistic sampled robot (the builder of
    `simulate`'s options), with the JSON keys of the continuous campaign plus "sampled"; each
    realism flag overrides the preset; an unstable sampled loop is refused (exit 2)."""
    from omr_freq.cli import main
    from omr_freq.studies.ren2020.robustness import campaign_for, summary_dict

    argv = ["montecarlo", "circle", "--runs", "2", "--jobs", "1", "--json", "--quiet"]
    assert main([*argv, "--realistic"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out.pop("config")["command"] == "montecarlo" and "iae_xy" in out.pop("units")
    want = summary_dict(mc.run(campaign_for("circle", 0.2, REALISTIC), 2, executor="serial"))
    assert out == json.loads(json.dumps(want)), "the CLI's numbers are the API's"
    assert set(out) == {"scenario", "runs", "seed", "parameters", "pairs", "failed_runs",
                        "integrator", "sampled"}  # fmt: skip
    assert out["sampled"] == {"Ts": 0.01, "design": "current", "delay_samples": 0}
    assert out["integrator"] == {"method": "DOP853", "rtol": 1e-9, "atol": 1e-12}
    assert main([*argv, "--realistic", "--ts", "0.02", "--delay", "1"]) == 0
    assert json.loads(capsys.readouterr().out)["sampled"]["Ts"] == 0.02
    assert main([*argv, "--delay", "60"]) == 2
    err = capsys.readouterr().err
    assert "unstable at `Ts` = 0.01 s" in err and "Traceback" not in err, err


def test_campaign_result_says_what_produced_it_and_its_units():
    from omr_freq import __version__
    from omr_freq.studies.ren2020.scenarios import scenario

    c = mc.Campaign(scenario("sinusoid"), observers="seso", controllers="lpd",
                    parameters={"p1": 0.1})  # fmt: skip
    r = mc.run(c, runs=3, seed=7, executor="serial", progress=False)
    cfg = r.config
    assert (cfg["runs"], cfg["seed"], cfg["observers"], cfg["version"]) == (
        3, 7, ["seso"], __version__)  # fmt: skip
    assert cfg["parameters"] == {"p1": {"half_width": 0.1}} and cfg["method"] == c.method
    assert set(r.units) == set(r.metric_names)
    assert r.units["rms_estimation_error"] == "N" and r.units["iae_x"] == "m s"
