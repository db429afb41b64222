"""Monte Carlo campaigns: one scenario, many randomized plants, the compiled engine, any executor.

A :class:`Campaign` is a scenario of :mod:`omr_freq.scenarios`, the observer x controller pairs to
compare, and distributions: relative uncertainties of the robot's lumped parameters (m, Iv, L0,
p0, p1, p2 of Eq. 1), absolute spreads of the initial posture and velocity, and, for a scenario
with a sampled disturbance (Fig. 9's held Gaussian), a fresh noise seed per run. The observer and
the controller keep the NOMINAL model; only the simulated robot is perturbed. Every pair runs on
the same draws (common random numbers), so differences between pairs are not sampling noise.

Reproducibility: run i draws from ``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i,)))``,
the i-th child of ``SeedSequence(seed).spawn(...)``, whatever the executor and the chunking; the
draws come in a fixed order (parameters by name, q0, q_dot0, noise seed). Each run's metrics come
from :meth:`omr_freq.engine.Loop.metrics` (the indices of :func:`omr_freq.metrics.tracking_indices`
without an output grid).

Executors: ``executor=None`` uses a process pool of the local cores (2 workers, created once and
reused, forked on Linux so the workers inherit the compiled kernels); ``"serial"`` runs in
process; any :class:`concurrent.futures.Executor` works (threads, processes, a dask
``client.get_executor()``). Runs go out in chunks, so the per-task overhead stays small.
"""

from __future__ import annotations

import atexit
import math
import multiprocessing
import os
import sys
import threading
from collections.abc import Mapping
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from . import engine
from .errors import ParameterError, SimulationError, check_choice
from .params import CHANNELS

if TYPE_CHECKING:
    import pandas as pd

    from .scenarios import Scenario

__all__ = [
    "PARAMETERS",
    "Campaign",
    "CampaignResult",
    "Normal",
    "Uniform",
    "default_executor",
    "run",
]

Array = NDArray[np.float64]

#: The robot parameters a campaign may perturb (the lumped parameters of Eq. 1).
PARAMETERS: tuple[str, ...] = ("m", "Iv", "L0", "p0", "p1", "p2")


# --- distributions -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Uniform:
    """Uniform on [-half_width, +half_width] (relative for parameters, absolute for states)."""

    half_width: float

    def __post_init__(self) -> None:
        _nonnegative("half_width", self.half_width)
        object.__setattr__(self, "half_width", float(self.half_width))

    @property
    def bound(self) -> float:
        """Largest |draw|."""
        return self.half_width

    def draw(self, rng: np.random.Generator) -> float:
        """One sample."""
        return self.half_width * (2.0 * rng.random() - 1.0)


@dataclass(frozen=True)
class Normal:
    """Normal with standard deviation ``std``, truncated (clipped) at +-``clip`` std."""

    std: float
    clip: float = 3.0

    def __post_init__(self) -> None:
        _nonnegative("std", self.std)
        _nonnegative("clip", self.clip)
        object.__setattr__(self, "std", float(self.std))
        object.__setattr__(self, "clip", float(self.clip))

    @property
    def bound(self) -> float:
        """Largest |draw|."""
        return self.std * self.clip

    def draw(self, rng: np.random.Generator) -> float:
        """One sample."""
        return self.std * min(max(rng.standard_normal(), -self.clip), self.clip)


Distribution = Uniform | Normal


def _nonnegative(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ParameterError(f"`{name}` must be a non-negative number, got {value!r}")
    if not math.isfinite(float(value)) or float(value) < 0.0:
        raise ParameterError(f"`{name}` must be a non-negative finite number, got {value!r}")


def _distribution(where: str, value: object) -> Distribution | None:
    if value is None or isinstance(value, Uniform | Normal):
        return value
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ParameterError(
            f"{where} must be a number (uniform half width), a Uniform or a Normal, got {value!r}"
        )
    if not math.isfinite(float(value)) or float(value) < 0.0:
        raise ParameterError(
            f"{where} must be a non-negative uncertainty, got {value!r}; give the half width of a "
            "uniform spread, e.g. 0.1 for +-10 %"
        )
    return Uniform(float(value))


# --- the campaign ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Campaign:
    """A scenario and what varies from run to run.

    Parameters
    ----------
    scenario
        A :class:`~omr_freq.scenarios.Scenario` (robot or channel).
    observers, controllers
        Names compared, every pair on the same draws (``"teso"``, ``"reso"``, ``"seso"``;
        ``"lpd"`` (the scenario's LPD), ``"lpd-sim"``, ``"lpd-exp"``, ``"npd"``).
    parameters
        Relative uncertainty per robot parameter of :data:`PARAMETERS`: a number (uniform half
        width, 0.1 = +-10 %), a :class:`Uniform` or a :class:`Normal`. The plant's value is
        nominal x (1 + draw); the bound must stay below 1.
    q0, q_dot0
        Absolute spread of the initial posture (m, m, rad) and velocity per channel: a
        mapping channel -> spread, or one spread for every channel; None keeps the scenario's.
    noise
        Redraw the seed of a sampled disturbance (HeldGaussian) in every run.
    rtol, atol, method
        Engine tolerances and integrator (:data:`omr_freq.engine.METHODS`). Measured against
        DOP853 at rtol 1e-10 over the first 150 draws (seed 0) of every pair of
        ``robustness.campaign_for("circle")`` and ``("square")``, the default RK45 at rtol 3e-6
        and atol 1e-7 errs by at most 9.8e-8 m in x-y and 2.1e-7 rad in theta; DOP853 at rtol
        5e-7 and atol 1e-9, the earlier default, costs more per run and errs by up to 2.5e-5 m
        and 5.1e-5 rad (square; 1.8e-6 m on the circle): its error estimate is too optimistic in
        the start-up transient of this mildly stiff loop. ``make bench`` checks every run of its
        campaign, :meth:`CampaignResult.accuracy` any campaign's.
    actuation
        ``"voltage"`` (default): u = B_nominal^-1 tau reaches the robot through B_true, so p2 and
        L0 act as they would physically; ``"force"``: tau is applied exactly (simulate.py).
    u_limit
        Wheel voltage saturation in V (robot), None for none.
    """

    scenario: Scenario
    observers: tuple[str, ...] = ("seso",)
    controllers: tuple[str, ...] = ("npd",)
    parameters: Mapping[str, object] = field(default_factory=dict)
    q0: Mapping[str, object] | object = None
    q_dot0: Mapping[str, object] | object = None
    noise: bool = True
    rtol: float = 3e-6
    atol: float = 1e-7
    method: str = "RK45"
    actuation: Literal["force", "voltage"] = "voltage"
    u_limit: float | None = None

    def __post_init__(self) -> None:
        from .controllers import make_controller
        from .params import OBSERVERS
        from .scenarios import Scenario

        if not isinstance(self.scenario, Scenario):
            raise ParameterError(f"`scenario` must be a Scenario, got {self.scenario!r}")
        for name, values, check in (
            ("observers", self.observers, lambda v: check_choice("observers", v, OBSERVERS)),
            ("controllers", self.controllers, make_controller),
        ):
            vals = (values,) if isinstance(values, str) else tuple(values)
            if not vals or len(set(vals)) != len(vals):
                raise ParameterError(
                    f"`{name}` must be a non-empty tuple of distinct names, got {values!r}"
                )
            for v in vals:
                if not isinstance(v, str):
                    raise ParameterError(f"`{name}` must hold names, got {v!r}")
                check(v)
            object.__setattr__(self, name, vals)
        if not isinstance(self.parameters, Mapping):
            raise ParameterError(
                f"`parameters` must be a mapping name -> uncertainty, got {self.parameters!r}"
            )
        params: dict[str, Distribution] = {}
        for key in sorted(self.parameters):
            if key not in PARAMETERS:
                raise ParameterError(
                    f"unknown robot parameter {key!r} in `parameters`; choose from "
                    f"{', '.join(PARAMETERS)}"
                )
            dist = _distribution(f"`parameters[{key!r}]`", self.parameters[key])
            if dist is not None and dist.bound >= 1.0:
                raise ParameterError(
                    f"`parameters[{key!r}]` reaches a relative change of {dist.bound:g}: the "
                    "parameter would not stay positive; keep the bound below 1"
                )
            if dist is not None:
                params[key] = dist
        object.__setattr__(self, "parameters", params)
        for name in ("q0", "q_dot0"):
            object.__setattr__(self, name, self._spreads(name, getattr(self, name)))
        check_choice("actuation", self.actuation, engine.ACTUATIONS)
        engine._check_tolerances(self.rtol, self.atol, 1.0, 1)
        engine.method_code(self.method)
        if self.u_limit is not None and self.scenario.model != "robot":
            raise ParameterError("`u_limit` applies to robot scenarios only")

    def _spreads(self, name: str, value: object) -> tuple[Distribution | None, ...]:
        channels = self.scenario.channels
        if (
            isinstance(value, tuple)
            and len(value) == len(channels)
            and not isinstance(value, Uniform | Normal)
        ):
            return tuple(
                _distribution(f"`{name}[{c!r}]`", v) for c, v in zip(channels, value, strict=True)
            )
        if isinstance(value, Mapping):
            for key in value:
                if key not in channels:
                    raise ParameterError(
                        f"unknown channel {key!r} in `{name}`; choose from {', '.join(channels)}"
                    )
            return tuple(_distribution(f"`{name}[{c!r}]`", value.get(c)) for c in channels)
        d = _distribution(f"`{name}`", value)
        return (d,) * len(channels)

    @property
    def pairs(self) -> tuple[tuple[str, str], ...]:
        """(observer, controller) pairs in the order they are run and reported."""
        return tuple((o, c) for o in self.observers for c in self.controllers)


# --- the worker's plan: arrays only, no SymPy / python-control objects -------------------------


@dataclass(frozen=True, eq=False)
class _PairPlan:
    flags: NDArray[np.int64]
    parts: dict[str, Array]
    z0: Array  # initial observer state at y0 = 0
    z0_gain: Array  # d z0 / d y0, (n_z, n_ch)
    meas_q: bool


@dataclass(frozen=True, eq=False)
class _Plan:
    pairs: tuple[_PairPlan, ...]
    names: tuple[str, ...]
    dists: tuple[Distribution, ...]
    q0: Array
    q_dot0: Array
    q0_dists: tuple[Distribution | None, ...]
    q_dot0_dists: tuple[Distribution | None, ...]
    edges: Array
    channels: tuple[str, ...]
    duration: float
    nominal: engine.PlantModel
    actuation: str
    u_limit: float | None
    coupled: bool
    noise: tuple[float, float, int, NDArray[np.int64]] | None  # mean, std, n, sample of segment
    rtol: float
    atol: float
    method: int


def _plan(c: Campaign) -> _Plan:
    sc = c.scenario
    pairs = []
    loops = []
    for obs_name, ctrl_name in c.pairs:
        loop = engine.prepare_scenario(
            sc, obs_name, ctrl_name, u_limit=c.u_limit,
            actuation=c.actuation if sc.model == "robot" else "force",
        )  # fmt: skip
        obs = loop.observer
        nc = loop.n_channels
        z_at = obs.initial_state
        z0 = z_at(np.zeros(nc))
        gain = np.column_stack([z_at(np.eye(nc)[j]) - z0 for j in range(nc)])
        probe = np.linspace(0.3, -0.7, nc)
        if not np.allclose(z_at(probe), z0 + gain @ probe, rtol=1e-12, atol=1e-12):
            raise ParameterError(  # pragma: no cover - the derived maps are affine
                f"{obs_name}: the initial observer state is not affine in the measurement"
            )
        pairs.append(_PairPlan(loop.flags, loop.parts, z0, gain, obs.measured_label == "q"))
        loops.append(loop)
    loop = loops[0]
    return _Plan(
        pairs=tuple(pairs), names=tuple(c.parameters), dists=tuple(c.parameters.values()),
        q0=np.asarray(sc.q0, dtype=float), q_dot0=np.asarray(sc.q_dot0, dtype=float),
        q0_dists=c.q0, q_dot0_dists=c.q_dot0, edges=loop.edges, channels=loop.channels,
        duration=loop.duration, nominal=loop.nominal, actuation=loop.actuation,
        u_limit=loop.u_limit, coupled=loop.coupled, noise=_noise_plan(c, loop.edges),
        rtol=c.rtol, atol=c.atol,
        method=engine.method_code(c.method),
    )  # fmt: skip


def _noise_plan(c: Campaign, edges: Array) -> tuple[float, float, int, NDArray[np.int64]] | None:
    """(mean, std, samples, sample index of each segment) of a redrawn held Gaussian, or None."""
    from .scenarios import HeldGaussian
    from .simulate import AdditiveDisturbance

    dist = c.scenario.disturbance
    if isinstance(dist, AdditiveDisturbance):
        held = [s for s in dist.signals if isinstance(s, HeldGaussian)]
        if held:
            raise ParameterError(  # pragma: no cover - no such registered scenario
                "a campaign redraws the noise of a channel scenario's HeldGaussian only"
            )
    if not (c.noise and isinstance(dist, HeldGaussian)):
        return None
    mid = 0.5 * (edges[:-1] + edges[1:])
    idx = np.searchsorted(np.asarray(dist.breakpoints, dtype=float), mid, "right")
    return dist.mean, dist.std, dist.n_samples, idx.astype(np.int64)


def _noise_pieces(noise: tuple[float, float, int, NDArray[np.int64]], seed: int) -> Array:
    """The held Gaussian's value on each segment for one run's noise seed."""
    mean, std, ns, idx = noise
    return (mean + std * np.random.default_rng(seed).standard_normal(ns))[idx]


def _draws(plan: _Plan, seed: int, i: int) -> tuple[Array, Array, Array, int]:
    """Run i's random numbers, in a fixed order, from the i-th child of SeedSequence(seed)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i,)))
    factors = np.array([1.0 + d.draw(rng) for d in plan.dists])
    dq0 = np.array([0.0 if d is None else d.draw(rng) for d in plan.q0_dists])
    dqd0 = np.array([0.0 if d is None else d.draw(rng) for d in plan.q_dot0_dists])
    noise_seed = int(rng.integers(0, 2**63 - 1))
    return factors, plan.q0 + dq0, plan.q_dot0 + dqd0, noise_seed


_NO_MAP = np.full((3, 3), np.nan)  # a slot filled after the loop


def _run_chunk(plan: _Plan, seed: int, start: int, stop: int) -> dict:
    """Runs start..stop-1 of every pair: draws, metrics (NaN where a run failed), failures.

    The draws and the per-run arrays are made here (numpy's SeedSequence is Python); the runs of
    each pair are then integrated by one call of the compiled batch kernel.
    """
    npairs = len(plan.pairs)
    n = stop - start
    nc = len(plan.channels)
    out = {
        "factors": np.empty((n, len(plan.names))),
        "q0": np.empty((n, nc)),
        "q_dot0": np.empty((n, nc)),
        "noise_seed": np.empty(n, dtype=np.int64),
        "metrics": np.full((npairs, n, len(engine.metric_names(plan.channels))), np.nan),
        "failures": [],
    }
    # One template (ix, P) per pair; a run overwrites the slots of the parts it changes, which
    # gives exactly engine._flatten of its parts (same values, same layout).
    templates = [engine._flatten(pair.parts, pair.flags) for pair in plan.pairs]
    varying = ["Mt", "C0", "C1"]
    if plan.channels == CHANNELS:
        varying += ["Bp", "Bo", "Bci", "Tp", "To"]
    if plan.noise is not None:
        varying.append("dpc")
    widths = [plan.pairs[0].parts[name].size for name in varying]
    V = np.empty((n, sum(widths)))
    direct = np.full(n, plan.pairs[0].flags[engine._I_DIRECT], dtype=np.int64)
    # Voltage actuation: the observer and controller keep the nominal B (plan constants) and the
    # theta-free maps of all the chunk's plants are made in one call after the draws.
    voltage = plan.channels == CHANNELS and plan.actuation != "force"
    if voltage:
        bo, bci = plan.pairs[0].parts["Bo"], plan.pairs[0].parts["Bci"]
        bps = np.empty((n, 3, 3, 3))
        same = np.empty(n, dtype=bool)
    for r, i in enumerate(range(start, stop)):
        factors, q0, qd0, noise_seed = _draws(plan, seed, i)
        out["factors"][r], out["q0"][r], out["q_dot0"][r] = factors, q0, qd0
        out["noise_seed"][r] = noise_seed
        plant = replace(
            plan.nominal,
            **{k: getattr(plan.nominal, k) * f for k, f in zip(plan.names, factors, strict=True)},
        )
        values = list(engine._plant_arrays(plant, plan.channels, plan.coupled))
        if voltage:
            bps[r] = engine._affine_in_angle(engine.input_matrix, plant)
            same[r] = plant.p2 == plan.nominal.p2 and plant.L0 == plan.nominal.L0
            values += [bps[r], bo, bci, _NO_MAP, _NO_MAP]  # Tp, To: below, for the whole chunk
        elif plan.channels == CHANNELS:
            bp, bo_r, bci_r, mode, tp, to = engine._actuation(
                plan.nominal, plant, "force", plan.u_limit
            )
            values += [bp, bo_r, bci_r, tp, to]
            direct[r] = mode
        if plan.noise is not None:
            values.append(_noise_pieces(plan.noise, noise_seed))
        V[r] = np.concatenate([np.ravel(v) for v in values])
    if voltage and n:
        direct[:], tps, tos = engine._tau_maps_batch(bps, bo, bci, same, plan.u_limit)
        for name, maps in (("Tp", tps), ("To", tos)):
            col = sum(widths[: varying.index(name)])
            V[:, col : col + 9] = maps.reshape(n, 9)
    for p, (pair, (ix, P)) in enumerate(zip(plan.pairs, templates, strict=True)):
        IX = np.repeat(ix[None, :], n, axis=0)
        IX[:, engine._I_DIRECT] = direct
        PP = np.repeat(P[None, :], n, axis=0)
        col = 0
        for name, width in zip(varying, widths, strict=True):
            o = int(ix[engine._O[name]])
            PP[:, o : o + width] = V[:, col : col + width]
            col += width
        Y0 = out["q0"] if pair.meas_q else out["q_dot0"]
        Z0 = np.repeat(pair.z0[None, :], n, axis=0)
        for j in range(nc):  # elementwise, in a fixed order: the same bits whatever the chunk
            Z0 += Y0[:, j : j + 1] * pair.z0_gain[:, j]
        X0 = np.ascontiguousarray(np.concatenate([out["q0"], out["q_dot0"], Z0], axis=1))
        MET = np.zeros((n, 3 * nc + 1))
        INFO = np.zeros((n, 5))
        engine._integrate_batch(
            X0, plan.edges, IX, PP, plan.rtol, plan.atol, 1e6, 2_000_000, MET, INFO, plan.method
        )
        ok = INFO[:, 0] == engine._OK
        out["metrics"][p][ok] = engine._metrics_table(MET[ok], plan.channels, plan.duration)
        for r in np.flatnonzero(~ok):
            out["failures"].append((start + int(r), p, float(INFO[r, 1]), int(INFO[r, 0])))
    return out


# --- executors -------------------------------------------------------------------------------

_POOL: dict[str, ProcessPoolExecutor] = {}  # the shared pool, made on first use
_POOL_LOCK = threading.Lock()


def default_executor() -> ProcessPoolExecutor:
    """The shared process pool (2 workers, or the local core count if smaller), made once."""
    with _POOL_LOCK:
        if "pool" not in _POOL:
            workers = max(1, min(2, os.cpu_count() or 1))
            # fork (Linux, single-threaded parent): the workers inherit the loaded kernels and
            # start in milliseconds; otherwise the platform's default start method.
            methods = multiprocessing.get_all_start_methods()
            ctx = None
            if "fork" in methods and threading.active_count() == 1 and sys.platform == "linux":
                ctx = multiprocessing.get_context("fork")
            _POOL["pool"] = ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
            atexit.register(_shutdown_pool)
        return _POOL["pool"]


def _shutdown_pool() -> None:
    pool = _POOL.pop("pool", None)
    if pool is not None:
        pool.shutdown(wait=True, cancel_futures=True)


def _chunks(runs: int, workers: int, chunk_size: int | None) -> list[tuple[int, int]]:
    """Task bounds: ``chunk_size`` runs each, or by default guided (each task half of each
    worker's share of what is left, down to a few runs), so that the workers finish together:
    on 2 cores that gave 2645 runs/s where fixed chunks of 63 gave 2405 (medians of 7)."""
    if chunk_size is not None:
        return [(a, min(a + int(chunk_size), runs)) for a in range(0, runs, int(chunk_size))]
    smallest = max(1, min(8, runs // (4 * workers)))
    bounds, a = [], 0
    while a < runs:
        b = min(runs, a + max(smallest, (runs - a) // (2 * workers)))
        bounds.append((a, b))
        a = b
    return bounds


def _workers(executor: Executor | str) -> int:
    if executor == "serial":
        return 1
    return max(1, int(getattr(executor, "_max_workers", 0) or os.cpu_count() or 1))


# --- the result --------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CampaignResult:
    """Per-run draws and metrics of a campaign; arrays are read-only.

    Attributes
    ----------
    campaign, runs, seed
        What ran.
    parameters
        Relative factor (plant / nominal) per perturbed parameter, arrays ``(runs,)``.
    q0, q_dot0
        Initial posture and velocity of each run, ``(runs, n_ch)``.
    noise_seeds
        The disturbance seed of each run (used when the scenario samples its disturbance).
    metrics
        ``{(observer, controller): {metric: (runs,)}}`` with the keys of
        :func:`omr_freq.engine.metric_names`; NaN where a run failed.
    failures
        ``(run, observer, controller, time s, cause)`` of every failed run.
    """

    campaign: Campaign
    runs: int
    seed: int
    parameters: dict[str, Array]
    q0: Array
    q_dot0: Array
    noise_seeds: NDArray[np.int64]
    metrics: dict[tuple[str, str], dict[str, Array]]
    failures: tuple[tuple[int, str, str, float, str], ...] = ()

    def __post_init__(self) -> None:
        arrays = [*self.parameters.values(), self.q0, self.q_dot0, self.noise_seeds]
        arrays += [a for m in self.metrics.values() for a in m.values()]
        for a in arrays:
            a.setflags(write=False)

    @property
    def metric_names(self) -> tuple[str, ...]:
        """The metric keys."""
        return engine.metric_names(self.campaign.scenario.channels)

    def metric(self, name: str, observer: str, controller: str) -> Array:
        """One metric of one pair over the runs."""
        check_choice("pair", (observer, controller), self.campaign.pairs)
        check_choice("metric", name, self.metric_names)
        return self.metrics[(observer, controller)][name]

    def loop(self, i: int, observer: str, controller: str) -> engine.Loop:
        """The engine loop of run ``i`` for one pair: its plant, start and disturbance draw.

        ``loop.metrics(c.rtol, c.atol, method=c.method)`` (c = ``result.campaign``) gives the
        campaign's metrics bit for bit; ``loop.solve(c.rtol, c.atol, method=c.method,
        dt_output=0.01)`` re-runs the draw on a grid (without those arguments the engine's own
        defaults apply: DOP853 at rtol 1e-9).
        """
        c = self.campaign
        check_choice("pair", (observer, controller), c.pairs)
        if isinstance(i, bool) or not isinstance(i, int | np.integer) or not 0 <= i < self.runs:
            raise ParameterError(f"`i` must be a run index in [0, {self.runs}), got {i!r}")
        base = self._base_loop(observer, controller)
        return self._draw_loop(base, _noise_plan(c, base.edges), int(i))

    def _base_loop(self, observer: str, controller: str) -> engine.Loop:
        c = self.campaign
        sc = c.scenario
        return engine.prepare_scenario(
            sc, observer, controller, u_limit=c.u_limit,
            actuation=c.actuation if sc.model == "robot" else "force",
        )  # fmt: skip

    def _draw_loop(self, loop: engine.Loop, noise: tuple | None, i: int) -> engine.Loop:
        factors = {k: getattr(loop.nominal, k) * v[i] for k, v in self.parameters.items()}
        loop = loop.with_plant(replace(loop.nominal, **factors))
        loop = loop.with_initial(self.q0[i], self.q_dot0[i])
        if noise is not None:
            pieces = _noise_pieces(noise, int(self.noise_seeds[i]))
            loop = loop.with_disturbance_pieces(pieces.reshape(loop.parts["dpc"].shape))
        return loop

    def accuracy(
        self,
        runs: int | None = None,
        *,
        rtol: float = 1e-10,
        atol: float = 1e-12,
        dt_output: float = 0.01,
        progress: bool | None = None,
    ) -> dict[tuple[str, str], Array]:
        """Max |q - q_ref| on a grid (x, y in m, theta in rad) of the first ``runs`` draws of
        every pair.

        Each draw runs again on the grid at the campaign's method and tolerances and against a
        DOP853 reference at ``rtol``/``atol``; what a campaign's metrics rest on, measured.
        Failed runs give NaN.
        """
        if runs is None:
            runs = self.runs
        if (
            isinstance(runs, bool)
            or not isinstance(runs, int | np.integer)
            or not 0 < runs <= self.runs
        ):
            raise ParameterError(
                f"`runs` must be an integer in [1, {self.runs}] or None, got {runs!r}"
            )
        n = int(runs)
        c = self.campaign
        show = sys.stderr.isatty() and n * len(c.pairs) >= 200
        show = show if progress is None else bool(progress)
        bar = None
        if show:
            from tqdm import tqdm

            bar = tqdm(total=n * len(c.pairs), unit="run", desc="accuracy", leave=False)
        out = {}
        try:
            for pair in c.pairs:
                base = self._base_loop(*pair)
                noise = _noise_plan(c, base.edges)
                err = np.full(n, np.nan)
                for i in range(n):
                    if bar is not None:
                        bar.update()
                    loop = self._draw_loop(base, noise, i)
                    try:
                        a = loop.solve(c.rtol, c.atol, dt_output=dt_output, method=c.method)
                        b = loop.solve(rtol, atol, dt_output=dt_output)
                    except SimulationError:
                        continue
                    err[i] = float(np.abs(a.q - b.q).max())
                out[pair] = err
        finally:
            if bar is not None:
                bar.close()
        return out

    def to_pandas(self) -> pd.DataFrame:
        """One row per run and pair: run, observer, controller, draws and metrics."""
        import pandas as pd

        channels = self.campaign.scenario.channels
        frames = []
        for pair, values in self.metrics.items():
            cols: dict[str, object] = {
                "run": np.arange(self.runs),
                "observer": pair[0],
                "controller": pair[1],
            }
            cols.update({f"factor_{k}": v for k, v in self.parameters.items()})
            cols.update({f"q0_{c}": self.q0[:, j] for j, c in enumerate(channels)})
            cols.update({f"q_dot0_{c}": self.q_dot0[:, j] for j, c in enumerate(channels)})
            cols["noise_seed"] = self.noise_seeds
            cols.update(values)
            frames.append(pd.DataFrame(cols))
        return pd.concat(frames, ignore_index=True)

    def summary(self, quantiles: tuple[float, ...] = (0.05, 0.25, 0.5, 0.75, 0.95)) -> pd.DataFrame:
        """Median and quantiles of every metric per observer x controller (failed runs left out).

        Returns
        -------
        pandas.DataFrame
            Index (observer, controller, statistic), one column per metric; the statistics are
            ``"q05"`` ... and ``"median"``, ``"mean"``, ``"failed"`` (count).
        """
        import pandas as pd

        qs = tuple(float(q) for q in quantiles)
        if not qs or not all(0.0 <= q <= 1.0 for q in qs):
            raise ParameterError(f"`quantiles` must be numbers in [0, 1], got {quantiles!r}")
        rows = {}
        for pair, values in self.metrics.items():
            for q in qs:
                rows[(*pair, f"q{round(100 * q):02d}")] = {
                    k: float(np.nanquantile(v, q)) if np.any(np.isfinite(v)) else math.nan
                    for k, v in values.items()
                }
            rows[(*pair, "median")] = {k: float(np.nanmedian(v)) for k, v in values.items()}
            rows[(*pair, "mean")] = {k: float(np.nanmean(v)) for k, v in values.items()}
            rows[(*pair, "failed")] = {
                k: float(np.count_nonzero(~np.isfinite(v))) for k, v in values.items()
            }
        frame = pd.DataFrame.from_dict(rows, orient="index")
        frame.index = pd.MultiIndex.from_tuples(
            frame.index, names=("observer", "controller", "statistic")
        )
        return frame


_CAUSES = {
    engine._DIVERGED: "diverged",
    engine._BUDGET: "evaluation budget exhausted",
    engine._UNDERFLOW: "step size underflow",
}


def run(
    campaign: Campaign,
    runs: int,
    seed: int = 0,
    executor: Executor | Literal["serial"] | None = None,
    progress: bool | None = None,
    *,
    chunk_size: int | None = None,
    on_failure: Literal["raise", "record"] = "raise",
) -> CampaignResult:
    """Run a campaign.

    Parameters
    ----------
    campaign
        What to run.
    runs
        Number of random draws (each runs every observer x controller pair).
    seed
        Root of the per-run seeds (``SeedSequence(seed, spawn_key=(i,))`` for run i).
    executor
        None: the shared local process pool (:func:`default_executor`); ``"serial"``: in this
        process; or any :class:`concurrent.futures.Executor`.
    progress
        Show a tqdm bar; None: only when stderr is a terminal and the campaign is long.
    chunk_size
        Runs per task (default: guided, tasks shrinking from half of each worker's share to a
        few runs, so that the workers finish together).
    on_failure
        ``"raise"``: a diverging run raises :class:`~omr_freq.errors.SimulationError` (run index,
        pair, time, cause); ``"record"``: its metrics are NaN and it is listed in ``failures``.

    Returns
    -------
    CampaignResult
        Identical for the same campaign, runs and seed, whatever the executor and chunking.
    """
    if not isinstance(campaign, Campaign):
        raise ParameterError(f"`campaign` must be a Campaign, got {campaign!r}")
    if isinstance(runs, bool) or not isinstance(runs, int | np.integer) or runs <= 0:
        raise ParameterError(f"`runs` must be a positive integer, got {runs!r}; e.g. runs=1000")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ParameterError(f"`seed` must be a non-negative integer, got {seed!r}")
    check_choice("on_failure", on_failure, ("raise", "record"))
    if executor is None:
        executor = default_executor()
    elif executor != "serial" and not isinstance(executor, Executor):
        raise ParameterError(
            f"`executor` must be None, 'serial' or a concurrent.futures.Executor, got {executor!r}"
        )
    runs, seed = int(runs), int(seed)
    if chunk_size is not None and (
        isinstance(chunk_size, bool) or not isinstance(chunk_size, int | np.integer)
    ):
        raise ParameterError(f"`chunk_size` must be a positive integer, got {chunk_size!r}")
    if chunk_size is not None and chunk_size <= 0:
        raise ParameterError(f"`chunk_size` must be a positive integer, got {chunk_size}")
    plan = _plan(campaign)
    _run_chunk(plan, seed, 0, 0)  # compile or load the kernels here before any fork
    bounds = _chunks(runs, _workers(executor), chunk_size)
    show = (sys.stderr.isatty() and runs >= 200) if progress is None else bool(progress)
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=runs, unit="run", desc=campaign.scenario.name, leave=False)
    parts: list[dict] = [{}] * len(bounds)
    try:
        if executor == "serial":
            for k, (a, b) in enumerate(bounds):
                parts[k] = _run_chunk(plan, seed, a, b)
                if bar is not None:
                    bar.update(b - a)
        else:
            futures = {executor.submit(_run_chunk, plan, seed, a, b): k for k, (a, b) in
                       enumerate(bounds)}  # fmt: skip
            from concurrent.futures import as_completed

            for fut in as_completed(futures):
                k = futures[fut]
                parts[k] = fut.result()
                if bar is not None:
                    a, b = bounds[k]
                    bar.update(b - a)
    finally:
        if bar is not None:
            bar.close()
    failures = []
    for part in parts:
        for i, p, t, status in part["failures"]:
            obs, ctrl = campaign.pairs[p]
            failures.append((i, obs, ctrl, t, _CAUSES.get(status, "failed")))
    failures.sort()
    if failures and on_failure == "raise":
        i, obs, ctrl, t, cause = failures[0]
        raise SimulationError(
            f"run {i} ({obs} + {ctrl}) {cause}; {len(failures)} run(s) failed in all; pass "
            "`on_failure='record'` to keep them as NaN",
            t,
        )
    names = engine.metric_names(campaign.scenario.channels)
    metrics_all = np.concatenate([part["metrics"] for part in parts], axis=1)
    metrics = {
        pair: {m: np.ascontiguousarray(metrics_all[p, :, k]) for k, m in enumerate(names)}
        for p, pair in enumerate(campaign.pairs)
    }
    factors = np.concatenate([part["factors"] for part in parts])
    return CampaignResult(
        campaign=campaign, runs=runs, seed=seed,
        parameters={k: np.ascontiguousarray(factors[:, j]) for j, k in enumerate(plan.names)},
        q0=np.concatenate([part["q0"] for part in parts]),
        q_dot0=np.concatenate([part["q_dot0"] for part in parts]),
        noise_seeds=np.concatenate([part["noise_seed"] for part in parts]),
        metrics=metrics, failures=tuple(failures),
    )  # fmt: skip
