"""Monte Carlo campaigns: any loop the simulator runs, many randomized draws, any executor.

A :class:`Campaign` is a base :class:`~omr_freq.sim.spec.Loop` per observer x controller pair --
built from a scenario of :mod:`omr_freq.scenarios`, or any loops a user builds, continuous or
sampled (the realistic robot of :mod:`omr_freq.sensitivity` included) -- and distributions:
relative uncertainties of the simulated robot's lumped parameters (m, Iv, L0, p0, p1, p2 of
Eq. 1; for an arm loop, of ArmParams' fields: masses, lengths, inertias, friction), absolute
spreads of the initial posture and velocity, and, where the loop has them, a fresh seed per run
for a held-Gaussian disturbance (Fig. 9) and for the sensor noise of a sampled loop. The
observer and the controller keep their NOMINAL model; only the simulated plant is perturbed.
Every pair runs on the same draws (common random numbers), so differences between pairs are not
sampling noise.

Reproducibility: run i draws from ``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i,)))``,
the i-th child of ``SeedSequence(seed).spawn(...)``, whatever the executor and the chunking; the
draws come in a fixed order (parameters by name, q0, q_dot0, disturbance seed, sensor seed).

Metrics: a continuous loop's runs go through :func:`omr_freq.sim.batch.batch_metrics` a chunk
at a time, and get its grid-free indices (the integrals and maxima of the tracking error taken
along the integrator's own steps, no output grid); a one-channel loop (the estimation scenarios
of Sec. 4.2) also gets max |F^ - F| and its RMS (:attr:`Campaign.estimation`). A sampled loop's
runs go one by one through :func:`omr_freq.sim.solver.solve` (numba) and get
:meth:`~omr_freq.sim.result.SimulationResult.tracking_indices` on the sample instants (and the
estimation errors of :func:`omr_freq.analysis.metrics.estimation_errors`): sampled
runs have no grid-free metrics, their indices are those of a record at Ts, as an experiment's
are. A sampled loop whose linearization is unstable is refused before any run
(:class:`~omr_freq.errors.UnstableLoopError`; ``allow_unstable`` runs it).

Runs go out in chunks through :mod:`omr_freq.runner`: any executor, a lost worker retried,
SIGINT / SIGTERM stopping cleanly, and with ``checkpoint=path`` every completed chunk appended to
a file (:mod:`omr_freq.checkpoint`) from which the same call resumes, with the same numbers.
"""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from omr_freq import layout as L
from omr_freq.campaigns.runner import (
    RETRIES,
    ExecutorLike,
    default_executor,
    execute,
    plan_chunks,
    worker_count,
)
from omr_freq.errors import CheckpointError, ParameterError, SimulationError, check_choice
from omr_freq.models.arm import ArmParams
from omr_freq.observers.continuous import Observer
from omr_freq.params import PlantModel
from omr_freq.sim.spec import Loop, SolveOptions

if TYPE_CHECKING:
    import pandas as pd

    from omr_freq.studies.ren2020.scenarios import Scenario

__all__ = [
    "ARM_PARAMETERS",
    "PARAMETERS",
    "Campaign",
    "CampaignResult",
    "Normal",
    "Uniform",
    "default_executor",
    "run",
    "scenario_loop",
    "stability_damping",
    "unstable_message",
]

Array = NDArray[np.float64]

#: The robot parameters a campaign may perturb (the lumped parameters of Eq. 1).
PARAMETERS: tuple[str, ...] = ("m", "Iv", "L0", "p0", "p1", "p2")
#: The arm's parameters a campaign of an arm loop may perturb (every field of ArmParams).
ARM_PARAMETERS: tuple[str, ...] = tuple(f.name for f in fields(ArmParams))
#: Statuses of a run besides the kernel's (:data:`omr_freq.layout.STATUS`).
S_ERROR, S_REFUSED = -1, -2
_CAUSES = {
    L.S_DIVERGED: "diverged",
    L.S_BUDGET: "evaluation budget exhausted",
    L.S_UNDERFLOW: "step size underflow",
}
#: Runs of all pairs a chunk holds at most: about 1.5 s of work for continuous loops, so a lost
#: worker or an interrupt costs little and a checkpoint grows steadily (sampled runs cost ~25x).
_CHUNK_PAIR_RUNS = {False: 1500, True: 60}

_workers = worker_count  # the name benchmarks/run.py reads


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


# --- loops and what a draw changes in them -----------------------------------------------------


def scenario_loop(
    sc: Scenario,
    observer: str | Observer,
    controller: str,
    *,
    actuation: Literal["force", "voltage"] = "force",
    u_limit: float | None = None,
) -> Loop:
    """The continuous loop of a scenario and a pair, as :func:`omr_freq.scenarios.run` runs it.

    ``observer`` (a name) is built with the scenario's bandwidth and initial estimates (an
    Observer is taken as given), ``"lpd"`` means
    the scenario's LPD; ``actuation`` and ``u_limit`` apply to robot scenarios.
    """
    from omr_freq.controllers.pd import make_controller
    from omr_freq.models.actuation import Actuators
    from omr_freq.sim.wrappers import AdditiveDisturbance

    robot = sc.model == "robot"
    dist = sc.disturbance
    if robot and dist is not None and not isinstance(dist, AdditiveDisturbance):
        dist = AdditiveDisturbance(x=dist)  # a bare signal acts on x
    return Loop(
        observer if isinstance(observer, Observer) else sc.observer(observer),
        make_controller(controller, lpd_default=sc.lpd), sc.reference,
        sc.duration, sc.q0, sc.q_dot0, disturbance=dist, total=sc.total,
        actuation=actuation if robot else "force",
        actuators=Actuators(u_limit_v=u_limit if robot else None), label=sc.name,
    )  # fmt: skip


def _held(loop: Loop) -> str | None:
    """Where the loop's held-Gaussian disturbance sits: ``""`` (the channel loop's signal), a
    channel name (in an AdditiveDisturbance), or None (none)."""
    from omr_freq.studies.ren2020.scenarios import HeldGaussian

    d = loop.disturbance
    if isinstance(d, HeldGaussian):
        return ""
    names = [c for c, s in zip(loop.channels, getattr(d, "signals", ()), strict=False)
             if isinstance(s, HeldGaussian)]  # fmt: skip
    if len(names) > 1:
        raise ParameterError(
            f"a campaign redraws one held-Gaussian signal per loop, this one has {len(names)} "
            f"(channels {', '.join(names)}); pass `noise=False` to keep them fixed"
        )
    return names[0] if names else None


def _redrawn(loop: Loop, where: str, seed: int) -> object:
    """The loop's disturbance with its held Gaussian drawn from ``seed``."""
    d = loop.disturbance
    if where == "":
        return replace(d, seed=seed)
    return replace(d, **{where: replace(getattr(d, where), seed=seed)})


def _plant(loop: Loop, names: tuple[str, ...], factors: Array) -> object:
    """The simulated plant of a draw: the loop's robot (or arm) with ``names`` scaled by
    ``factors`` (an arm whose scaled lc_i exceeds l_i is refused by ArmParams: that draw fails)."""
    if not names:
        return loop.true_plant
    base = loop.true_plant
    if not isinstance(base, ArmParams):
        base = base if isinstance(base, PlantModel) else PlantModel.from_robot(base)
    return replace(base, **{k: getattr(base, k) * f for k, f in zip(names, factors, strict=True)})


def stability_damping(loop: Loop) -> Array | None:
    """The C_jj of :func:`omr_freq.sampled.sampled_loop_stability` for a loop: None (the nominal
    robot's diag C(0)) for the robot; for a channel C_jj when its total disturbance is
    ``"coupled"``, 0 when it is a given signal."""
    if loop.is_robot:
        return None
    from omr_freq.models.robot import coriolis_matrix
    from omr_freq.params import CHANNELS

    j = CHANNELS.index(loop.channels[0])
    c_jj = coriolis_matrix(loop.observer.params, 0.0)[j, j]
    return np.array([c_jj if loop.total == "coupled" else 0.0])


def unstable_message(loop: Loop) -> str:
    """Why a loop is refused: the message of its :class:`~omr_freq.errors.UnstableLoopError`
    for a sampled loop whose linearization at the nominal robot is unstable
    (:func:`omr_freq.sampled.sampled_loop_stability`), else the empty string."""
    if loop.sampling is None:
        return ""
    from omr_freq.sim.sampled import sampled_loop_stability, unstable_loop_error

    s = loop.sampling
    opts = dict(design=s.design, sensors=s.sensors, actuators=loop.actuators,
                algebraic=s.algebraic, pd_on=loop.pd_on,
                damping=stability_damping(loop))  # fmt: skip
    stability = sampled_loop_stability(loop.observer, loop.controller, s.Ts, **opts)
    if stability.stable:
        return ""
    err = unstable_loop_error(stability, observer=loop.observer, controller=loop.controller,
                              **opts)  # fmt: skip
    return str(err)


# --- the campaign ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Campaign:
    """The loops and what varies from run to run.

    Parameters
    ----------
    scenario
        A :class:`~omr_freq.scenarios.Scenario` (robot or channel): its loop for each pair.
        May be None when ``loops`` are given.
    observers, controllers
        Names compared on a scenario, every pair on the same draws (``"teso"``, ``"reso"``,
        ``"seso"``; ``"lpd"`` (the scenario's LPD), ``"lpd-sim"``, ``"lpd-exp"``, ``"npd"``).
        With ``loops`` they are read from its keys.
    parameters
        Relative uncertainty per robot parameter of :data:`PARAMETERS` (an arm loop's: of
        :data:`ARM_PARAMETERS`, the fields of ArmParams): a number (uniform half
        width, 0.1 = +-10 %), a :class:`Uniform` or a :class:`Normal`. The simulated robot's
        value is the loop's x (1 + draw); the bound must stay below 1.
    q0, q_dot0
        Absolute spread of the initial posture (m, m, rad) and velocity per channel: a
        mapping channel -> spread, or one spread for every channel; None keeps the loop's.
    noise
        Redraw in every run the seed of a held-Gaussian disturbance (Fig. 9) and, in a sampled
        loop, the seed of the sensor noise.
    rtol, atol, method
        Integrator (``"RK45"`` or ``"DOP853"``) and tolerances; for a sampled loop those of the
        plant between samples. Measured against DOP853 at rtol 1e-10 over the first 150 draws
        (seed 0) of every pair of ``robustness.campaign_for("circle")`` and ``("square")``, the
        default RK45 at rtol 3e-6 and atol 1e-7 errs by at most 9.8e-8 m in x-y and 2.1e-7 rad
        in theta; DOP853 at rtol 5e-7 and atol 1e-9, the earlier default, costs more per run and
        errs by up to 2.5e-5 m and 5.1e-5 rad (square; 1.8e-6 m on the circle): its error
        estimate is too optimistic in the start-up transient of this mildly stiff loop.
        ``make bench`` checks every run of its campaign, :meth:`CampaignResult.accuracy` any
        campaign's. A sampled campaign (``robustness.campaign_for(..., config=...)``) takes the
        sampled loop's DOP853 at rtol 1e-9, atol 1e-12.
    actuation
        Scenario loops: ``"voltage"`` (default): u = B_nominal^-1 tau reaches the robot through
        B_true, so p2 and L0 act as they would physically; ``"force"``: tau is applied exactly
        (simulate.py).
    u_limit
        Scenario loops: wheel voltage saturation in V (robot), None for none.
    loops
        Instead of the scenario's: ``{(observer, controller): Loop}`` (any labels), or one Loop.
        A pair may map to a sequence of loops, one per run (a sweep: run i is loop i, the
        draws on top); then every sequence has that length and so must ``runs``. All loops
        share their channels, their start (q0, q_dot0) and being sampled or not.
    allow_unstable
        Run sampled loops whose linearization is unstable instead of refusing them.
    """

    scenario: Scenario | None = None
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
    loops: Loop | Mapping[tuple[str, str], Loop | Sequence[Loop]] | None = None
    allow_unstable: bool = False

    def __post_init__(self) -> None:
        from omr_freq.sim.tableau import METHODS
        from omr_freq.studies.ren2020.scenarios import Scenario

        if self.scenario is not None and not isinstance(self.scenario, Scenario):
            raise ParameterError(f"`scenario` must be a Scenario, got {self.scenario!r}")
        if self.loops is None:
            if self.scenario is None:
                raise ParameterError("a Campaign needs a `scenario` or `loops`")
            self._check_names()
        check_choice("actuation", self.actuation, ("force", "voltage"))
        if self.u_limit is not None and self.scenario is not None and self.loops is None:
            if self.scenario.model != "robot":
                raise ParameterError("`u_limit` applies to robot scenarios only")
        object.__setattr__(
            self, "method", check_choice("method", self.method, METHODS, ignore_case=True)
        )
        self.options()  # validates rtol and atol
        pair_loops = self._build_loops()
        object.__setattr__(self, "_pair_loops", pair_loops)
        object.__setattr__(self, "parameters", self._parameters())
        for name in ("q0", "q_dot0"):
            object.__setattr__(self, name, self._spreads(name, getattr(self, name)))
        for name in ("noise", "allow_unstable"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise ParameterError(f"`{name}` must be True or False, got {getattr(self, name)!r}")
        if self.noise:
            for seq in pair_loops.values():
                for loop in seq:
                    _held(loop)  # at most one held Gaussian to redraw

    def _check_names(self) -> None:
        from omr_freq.controllers.pd import CONTROLLERS
        from omr_freq.params import ALL_OBSERVERS

        for name, values, check in (
            (
                "observers",
                self.observers,
                lambda v: check_choice("observers", v, ALL_OBSERVERS, ignore_case=True),
            ),
            (
                "controllers",
                self.controllers,
                lambda v: check_choice("controllers", v, CONTROLLERS, ignore_case=True),
            ),
        ):
            vals = (values,) if isinstance(values, str) else tuple(values)
            if not vals or len(set(vals)) != len(vals):
                raise ParameterError(
                    f"`{name}` must be a non-empty tuple of distinct names, got {values!r}"
                )
            for v in vals:
                if not isinstance(v, str):
                    raise ParameterError(f"`{name}` must hold names, got {v!r}")
            vals = tuple(check(v) for v in vals)  # the canonical (lower-case) names
            if len(set(vals)) != len(vals):
                raise ParameterError(f"`{name}` names one twice (in another case): {values!r}")
            object.__setattr__(self, name, vals)

    def _build_loops(self) -> dict[tuple[str, str], tuple[Loop, ...]]:
        if self.loops is None:
            sc = self.scenario
            return {
                (o, c): (scenario_loop(sc, o, c, actuation=self.actuation, u_limit=self.u_limit),)
                for o in self.observers for c in self.controllers
            }  # fmt: skip
        loops = self.loops
        if isinstance(loops, Loop):
            loops = {(loops.observer.name, loops.controller.name): loops}
        if not isinstance(loops, Mapping) or not loops:
            raise ParameterError(
                f"`loops` must be a Loop or a non-empty mapping (observer, controller) -> Loop, "
                f"got {self.loops!r}"
            )
        out = {}
        for key, value in loops.items():
            if not (isinstance(key, tuple) and len(key) == 2
                    and all(isinstance(k, str) and k for k in key)):  # fmt: skip
                raise ParameterError(
                    f"`loops` keys must be (observer, controller) names, got {key!r}"
                )
            seq = (value,) if isinstance(value, Loop) else value
            seq = tuple(seq) if isinstance(seq, Sequence) and not isinstance(seq, str) else ()
            if not seq or not all(isinstance(v, Loop) for v in seq):
                raise ParameterError(f"`loops[{key!r}]` must be a Loop or a sequence of Loops")
            out[key] = seq
        _check_alike([v for seq in out.values() for v in seq], self.scenario)
        lengths = {len(seq) for seq in out.values() if len(seq) > 1}
        if len(lengths) > 1:
            raise ParameterError(
                f"the loop sequences of `loops` have different lengths {sorted(lengths)}: one loop "
                "per run, the same runs for every pair"
            )
        object.__setattr__(self, "observers", tuple(dict.fromkeys(k[0] for k in out)))
        object.__setattr__(self, "controllers", tuple(dict.fromkeys(k[1] for k in out)))
        return out

    def _parameters(self) -> dict[str, Distribution]:
        if not isinstance(self.parameters, Mapping):
            raise ParameterError(
                f"`parameters` must be a mapping name -> uncertainty, got {self.parameters!r}"
            )
        params: dict[str, Distribution] = {}
        known = ARM_PARAMETERS if self.base.is_arm else PARAMETERS
        for key in sorted(self.parameters):
            if key not in known:
                what = "arm" if self.base.is_arm else "robot"
                raise ParameterError(
                    f"unknown {what} parameter {key!r} in `parameters`; choose from "
                    f"{', '.join(known)}"
                )
            dist = _distribution(f"`parameters[{key!r}]`", self.parameters[key])
            if dist is not None and dist.bound >= 1.0:
                raise ParameterError(
                    f"`parameters[{key!r}]` reaches a relative change of {dist.bound:g}: the "
                    "parameter would not stay positive; keep the bound below 1"
                )
            if dist is not None:
                params[key] = dist
        return params

    def _spreads(self, name: str, value: object) -> tuple[Distribution | None, ...]:
        channels = self.channels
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
        return tuple(self._pair_loops)  # type: ignore[attr-defined]

    @property
    def pair_loops(self) -> tuple[tuple[Loop, ...], ...]:
        """Each pair's loop (one, or one per run), in the order of :attr:`pairs`."""
        return tuple(self._pair_loops.values())  # type: ignore[attr-defined]

    @property
    def settings(self) -> int:
        """Loops per pair: 1, or the runs of a sweep."""
        return max(len(seq) for seq in self.pair_loops)

    @property
    def base(self) -> Loop:
        """The first pair's (first) loop."""
        return self.pair_loops[0][0]

    @property
    def channels(self) -> tuple[str, ...]:
        """The channels simulated."""
        return self.base.channels

    @property
    def sampled(self) -> bool:
        """True when the loops are sampled-data loops."""
        return self.base.sampling is not None

    @property
    def name(self) -> str:
        """The scenario's name, or the first loop's label (``"loop"`` without one)."""
        return self.scenario.name if self.scenario is not None else (self.base.label or "loop")

    @property
    def estimation(self) -> bool:
        """True for a one-channel loop (the estimation scenarios of Sec. 4.2, whose point is the
        estimate of F): its runs report ``max_abs_estimation_error`` and
        ``rms_estimation_error`` (N; e_f = F^ - F, as
        :func:`omr_freq.analysis.metrics.estimation_indices` defines them) besides the tracking
        metrics."""
        return len(self.channels) == 1

    @property
    def metric_names(self) -> tuple[str, ...]:
        """The metrics of every run: :func:`omr_freq.sim.batch.metric_names` (with the estimation
        metrics where :attr:`estimation`), and for a sampled robot ``saturation_fraction_max``."""
        from omr_freq.sim.batch import metric_names

        names = metric_names(self.channels, self.estimation)
        if self.sampled and self.base.is_robot:
            return (*names, "saturation_fraction_max")
        return names

    def options(self, dt_output: float | None = None) -> SolveOptions:
        """The :class:`~omr_freq.sim.spec.SolveOptions` of the runs (``dt_output`` for a re-run
        on a grid)."""
        return SolveOptions(self.method, self.rtol, self.atol, dt_output)


def _check_alike(loops: list[Loop], sc: Scenario | None) -> None:
    first = loops[0]
    if sc is not None and sc.channels != first.channels:
        raise ParameterError(
            f"`loops` simulate channels {first.channels}, the scenario {sc.name!r} has "
            f"{sc.channels}"
        )
    for loop in loops[1:]:
        for what, a, b in (
            ("channels", loop.channels, first.channels),
            ("q0", loop.q0, first.q0),
            ("q_dot0", loop.q_dot0, first.q_dot0),
            ("sampling (sampled or continuous)", loop.sampling is None, first.sampling is None),
        ):
            if a != b:
                raise ParameterError(
                    f"every loop of a campaign must have the same {what}: {a!r} differs from "
                    f"{b!r}; the draws are added to one start"
                )


# --- the worker's side -------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _Plan:
    """What a chunk needs: the loops, the distributions, the options (small and picklable)."""

    loops: tuple[tuple[Loop, ...], ...]
    names: tuple[str, ...]
    dists: tuple[Distribution, ...]
    q0: Array
    q_dot0: Array
    q0_dists: tuple[Distribution | None, ...]
    q_dot0_dists: tuple[Distribution | None, ...]
    noise: bool
    options: SolveOptions
    sampled: bool
    metric_names: tuple[str, ...]
    estimation: bool
    refused: tuple[tuple[str, ...], ...]  # per pair and loop: "" or why it was refused


def _plan(c: Campaign, refused: tuple[tuple[str, ...], ...] | None = None) -> _Plan:
    base = c.base
    return _Plan(
        loops=c.pair_loops, names=tuple(c.parameters), dists=tuple(c.parameters.values()),
        q0=np.asarray(base.q0, dtype=float), q_dot0=np.asarray(base.q_dot0, dtype=float),
        q0_dists=c.q0, q_dot0_dists=c.q_dot0, noise=bool(c.noise), options=c.options(),
        sampled=c.sampled, metric_names=c.metric_names, estimation=c.estimation,
        refused=refused or tuple(("",) * len(seq) for seq in c.pair_loops),
    )  # fmt: skip


@dataclass(frozen=True)
class _Draw:
    factors: Array
    q0: Array
    q_dot0: Array
    noise_seed: int
    sensor_seed: int


def _draws(plan: _Plan, seed: int, i: int) -> _Draw:
    """Run i's random numbers, in a fixed order, from the i-th child of SeedSequence(seed)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i,)))
    factors = np.array([1.0 + d.draw(rng) for d in plan.dists])
    dq0 = np.array([0.0 if d is None else d.draw(rng) for d in plan.q0_dists])
    dqd0 = np.array([0.0 if d is None else d.draw(rng) for d in plan.q_dot0_dists])
    noise_seed = int(rng.integers(0, 2**63 - 1))
    sensor_seed = int(rng.integers(0, 2**63 - 1))
    return _Draw(factors, plan.q0 + dq0, plan.q_dot0 + dqd0, noise_seed, sensor_seed)


def _draw_loop(plan: _Plan, base: Loop, d: _Draw) -> Loop:
    """The loop of one draw: its robot, its start, its redrawn noise."""
    changes: dict[str, object] = {"q0": tuple(d.q0), "q_dot0": tuple(d.q_dot0)}
    if plan.names:
        changes["plant"] = _plant(base, plan.names, d.factors)
    if plan.noise:
        where = _held(base)
        if where is not None:
            changes["disturbance"] = _redrawn(base, where, d.noise_seed)
        if base.sampling is not None:
            changes["sampling"] = replace(base.sampling, seed=d.sensor_seed)
    return base.replace(**changes)


def _pieces(base: Loop, d: _Draw, edges: Array) -> Array:
    """The piece constants (n_seg, n_ch) of a draw's redrawn disturbance: the loop's own table."""
    from omr_freq.sim.pack import disturbance_table, signals_of

    where = _held(base)
    signals = list(signals_of(base))
    j = 0 if where == "" else base.channels.index(where)
    signals[j] = _redrawn(base, where, d.noise_seed)
    if where != "":
        signals[j] = signals[j].signals[j]
    return disturbance_table(tuple(signals), edges)[1]


def _continuous(plan: _Plan, p: int, draws: list[_Draw], first: int, out: dict) -> None:
    """Pair p's runs through batch_metrics, one batch per loop of the pair."""
    from omr_freq.sim.batch import batch_metrics, batch_of
    from omr_freq.sim.pack import edges_of

    seq = plan.loops[p]
    groups = [(seq[0], list(range(len(draws))))] if len(seq) == 1 else [
        (seq[first + r], [r]) for r in range(len(draws))]  # fmt: skip
    for base, rows in groups:
        plants = [_plant(base, plan.names, draws[r].factors) for r in rows]
        q0 = np.array([draws[r].q0 for r in rows]).reshape(len(rows), -1)
        qd0 = np.array([draws[r].q_dot0 for r in rows]).reshape(len(rows), -1)
        pieces = None
        if plan.noise and _held(base) is not None:
            edges = edges_of(base)
            pieces = np.stack([_pieces(base, draws[r], edges) for r in rows])
        bm = batch_metrics(
            batch_of(base, plants, q0, qd0, pieces), plan.options, estimation=plan.estimation
        )
        out["values"][p, rows] = bm.values
        out["status"][p, rows] = bm.status
        out["t_fail"][p, rows] = bm.t_fail


def _classify(exc: SimulationError, options: SolveOptions) -> tuple[int, str]:
    """The status of a failed sampled run: a kernel status where solve's message is one."""
    from omr_freq.sim.assemble import status_error

    for code in _CAUSES:
        if exc.t is not None and str(exc) == str(status_error(code, exc.t, options)):
            return code, ""
    return S_ERROR, str(exc)


def _sampled(plan: _Plan, p: int, draws: list[_Draw], first: int, out: dict) -> None:
    """Pair p's runs one by one through solve (numba), indices on the sample instants."""
    from omr_freq.sim.solver import solve

    seq = plan.loops[p]
    for r, d in enumerate(draws):
        s = 0 if len(seq) == 1 else first + r
        if plan.refused[p][s]:
            out["status"][p, r] = S_REFUSED
            continue
        try:
            res = solve(_draw_loop(plan, seq[s], d), plan.options, backend="numba")
        except SimulationError as exc:
            code, msg = _classify(exc, plan.options)
            out["status"][p, r] = code
            out["t_fail"][p, r] = math.nan if exc.t is None else exc.t
            if msg:
                out["messages"].append([p, first + r, msg])
            continue
        ind = _sampled_indices(res, plan.estimation)
        out["values"][p, r] = [ind[k] for k in plan.metric_names]


def _sampled_indices(res: object, estimation: bool) -> dict[str, float]:
    """A sampled run's indices on its sample instants (and its estimation errors)."""
    from omr_freq.analysis.metrics import estimation_errors

    ind = res.tracking_indices()  # type: ignore[attr-defined]
    if estimation:
        ind |= estimation_errors(res, res.channels[0])  # type: ignore[arg-type, attr-defined]
    return ind


def _run_chunk(plan: _Plan, seed: int, start: int, stop: int) -> tuple[dict, dict]:
    """Runs start..stop-1 of every pair: the draws, the metrics (NaN where a run failed), each
    run's status, as a checkpoint record (arrays, meta)."""
    draws = [_draws(plan, seed, i) for i in range(start, stop)]
    n, npairs, nc = stop - start, len(plan.loops), plan.q0.size
    out = {
        "values": np.full((npairs, n, len(plan.metric_names)), math.nan),
        "status": np.zeros((npairs, n), dtype=np.int64),
        "t_fail": np.full((npairs, n), math.nan),
        "messages": [],
    }
    for p in range(npairs):
        (_sampled if plan.sampled else _continuous)(plan, p, draws, start, out)
    arrays = {
        "factors": np.array([d.factors for d in draws]).reshape(n, len(plan.names)),
        "q0": np.array([d.q0 for d in draws]).reshape(n, nc),
        "q_dot0": np.array([d.q_dot0 for d in draws]).reshape(n, nc),
        "noise_seed": np.array([d.noise_seed for d in draws], dtype=np.int64),
        "sensor_seed": np.array([d.sensor_seed for d in draws], dtype=np.int64),
        "values": out["values"], "status": out["status"], "t_fail": out["t_fail"],
    }  # fmt: skip
    return arrays, {"start": start, "stop": stop, "messages": out["messages"]}


# --- the result --------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CampaignResult:
    """Per-run draws and metrics of a campaign; arrays are read-only.

    Attributes
    ----------
    campaign, runs, seed
        What ran.
    parameters
        Relative factor (plant / loop's robot) per perturbed parameter, arrays ``(runs,)``.
    q0, q_dot0
        Initial posture and velocity of each run, ``(runs, n_ch)``.
    noise_seeds
        The disturbance seed of each run (used when a loop has a held-Gaussian disturbance).
    metrics
        ``{(observer, controller): {metric: (runs,)}}`` with the keys of
        :attr:`Campaign.metric_names`; NaN where a run failed.
    failures
        ``(run, observer, controller, time s, cause)`` of every failed run: ``"diverged"``,
        ``"evaluation budget exhausted"``, ``"step size underflow"``, ``"refused: <why>"`` (an
        unstable sampled loop) or the error's message.
    sensor_seeds
        The sensor-noise seed of each run (used by sampled loops).
    retries
        Chunks run again after a lost worker or an exception (the numbers do not depend on it).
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
    sensor_seeds: NDArray[np.int64] | None = None
    retries: int = 0

    def __post_init__(self) -> None:
        if self.sensor_seeds is None:
            object.__setattr__(self, "sensor_seeds", np.zeros(self.runs, dtype=np.int64))
        arrays = [*self.parameters.values(), self.q0, self.q_dot0, self.noise_seeds,
                  self.sensor_seeds]  # fmt: skip
        arrays += [a for m in self.metrics.values() for a in m.values()]
        for a in arrays:
            a.setflags(write=False)

    @property
    def metric_names(self) -> tuple[str, ...]:
        """The metric keys."""
        return self.campaign.metric_names

    @property
    def units(self) -> dict[str, str]:
        """The unit of every metric (:data:`omr_freq.analysis.metrics.UNITS`; a theta channel's
        estimation errors in N m)."""
        from omr_freq.analysis.metrics import units_of

        channels = self.campaign.channels
        return units_of(self.metric_names, channels[0] if len(channels) == 1 else "x")

    @property
    def config(self) -> dict[str, object]:
        """What produced the numbers, JSON-ready: the pairs with their wo and gains, the draws
        (runs, seed, spreads), the integrator, the base loop's record (robot, sampling,
        actuators) and the toolkit's version; ``montecarlo --json`` adds the command's options."""
        from omr_freq import __version__
        from omr_freq.sim.result import json_ready, loop_config

        c = self.campaign
        loops = dict(zip(c.pairs, c.pair_loops, strict=True))
        base = loop_config(c.base)
        for k in ("observer", "controller", "gains", "wo"):
            base.pop(k)
        return {
            "observers": list(c.observers),
            "controllers": list(c.controllers),
            "wo": {o: float(loops[(o, k)][0].observer.wo) for o, k in c.pairs},
            "gains": {k: json_ready(loops[(o, k)][0].controller) for o, k in c.pairs},
            "runs": self.runs,
            "seed": self.seed,
            "parameters": {k: json_ready(v) for k, v in c.parameters.items()},
            "q0_spread": json_ready(c.q0),
            "q_dot0_spread": json_ready(c.q_dot0),
            "noise_redrawn": bool(c.noise),
            "method": c.method,
            "rtol": c.rtol,
            "atol": c.atol,
            "actuation": c.actuation,
            "backend": "numba",
            "sampled": bool(c.sampled),
            "loop": base,
            "version": __version__,
        }

    @property
    def failure_counts(self) -> dict[tuple[str, str], int]:
        """Failed runs per pair."""
        counts = dict.fromkeys(self.campaign.pairs, 0)
        for _, o, c, _, _ in self.failures:
            counts[(o, c)] += 1
        return counts

    def metric(self, name: str, observer: str, controller: str) -> Array:
        """One metric of one pair over the runs."""
        check_choice("pair", (observer, controller), self.campaign.pairs)
        check_choice("metric", name, self.metric_names)
        return self.metrics[(observer, controller)][name]

    def loop(self, i: int, observer: str, controller: str) -> Loop:
        """The :class:`~omr_freq.sim.spec.Loop` of run ``i`` for one pair: its robot, start,
        redrawn disturbance and sensor noise.

        :meth:`metrics_of` gives the campaign's metrics of it again, bit for bit;
        ``omr_freq.sim.solver.solve(loop, result.campaign.options(dt_output=0.01))`` re-runs it
        on a grid at the campaign's method and tolerances.
        """
        c = self.campaign
        check_choice("pair", (observer, controller), c.pairs)
        if isinstance(i, bool) or not isinstance(i, int | np.integer) or not 0 <= i < self.runs:
            raise ParameterError(f"`i` must be a run index in [0, {self.runs}), got {i!r}")
        i = int(i)
        seq = c.pair_loops[c.pairs.index((observer, controller))]
        base = seq[0] if len(seq) == 1 else seq[i]
        draw = _Draw(
            np.array([self.parameters[k][i] for k in c.parameters]), np.asarray(self.q0[i]),
            np.asarray(self.q_dot0[i]), int(self.noise_seeds[i]), int(self.sensor_seeds[i]),
        )  # fmt: skip
        return _draw_loop(_plan(c), base, draw)

    def metrics_of(self, i: int, observer: str, controller: str) -> dict[str, float]:
        """Run ``i`` of one pair again, alone, for its metrics (the campaign's, bit for bit)."""
        from omr_freq.sim.batch import batch_metrics, batch_of
        from omr_freq.sim.solver import solve

        loop = self.loop(i, observer, controller)
        c = self.campaign
        if c.sampled:
            ind = _sampled_indices(solve(loop, c.options(), backend="numba"), c.estimation)
            return {k: ind[k] for k in self.metric_names}
        batch = batch_of(loop, [loop.true_plant], [loop.q0], [loop.q_dot0])
        bm = batch_metrics(batch, c.options(), estimation=c.estimation)
        if bm.status[0] != L.S_OK:
            raise SimulationError(f"run {i} ({observer} + {controller}) failed", bm.t_fail[0])
        return dict(zip(bm.names, (float(v) for v in bm.values[0]), strict=True))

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

        Each draw runs again on the grid (a sampled loop: at its samples) at the campaign's
        method and tolerances and against a DOP853 reference at ``rtol``/``atol``; what a
        campaign's metrics rest on, measured. Failed runs give NaN.
        """
        from omr_freq.sim.solver import solve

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
        ours, ref = c.options(dt_output), SolveOptions("DOP853", rtol, atol, dt_output)
        show = sys.stderr.isatty() and n * len(c.pairs) >= 200
        show = show if progress is None else bool(progress)
        bar = None
        if show:
            from tqdm import tqdm

            bar = tqdm(total=n * len(c.pairs), unit="run", desc="accuracy", leave=False)
        out = {}
        try:
            for pair in c.pairs:
                err = np.full(n, np.nan)
                for i in range(n):
                    if bar is not None:
                        bar.update()
                    loop = self.loop(i, *pair)
                    try:
                        a, b = solve(loop, ours), solve(loop, ref)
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

        channels = self.campaign.channels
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
            if self.campaign.sampled:
                cols["sensor_seed"] = self.sensor_seeds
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
            rows[(*pair, "median")] = {k: _nan_stat(np.nanmedian, v) for k, v in values.items()}
            rows[(*pair, "mean")] = {k: _nan_stat(np.nanmean, v) for k, v in values.items()}
            rows[(*pair, "failed")] = {
                k: float(np.count_nonzero(~np.isfinite(v))) for k, v in values.items()
            }
        frame = pd.DataFrame.from_dict(rows, orient="index")
        frame.index = pd.MultiIndex.from_tuples(
            frame.index, names=("observer", "controller", "statistic")
        )
        return frame


def _nan_stat(fn, v: Array) -> float:
    return float(fn(v)) if np.any(np.isfinite(v)) else math.nan


# --- running -----------------------------------------------------------------------------------


def identity(campaign: Campaign, seed: int) -> dict[str, object]:
    """What makes a campaign's numbers: written into its checkpoint and compared on resume (the
    number of runs is not part of it: a longer campaign extends a shorter one)."""
    from omr_freq import __version__

    c = campaign
    return {
        "toolkit": f"omr_freq {__version__}",
        "scenario": c.name,
        "pairs": [f"{o}+{k}" for o, k in c.pairs],
        "parameters": {k: repr(d) for k, d in c.parameters.items()},
        "q0": [repr(d) for d in c.q0],
        "q_dot0": [repr(d) for d in c.q_dot0],
        "noise": bool(c.noise),
        "seed": int(seed),
        "method": c.method,
        "rtol": float(c.rtol),
        "atol": float(c.atol),
        "allow_unstable": bool(c.allow_unstable),
        "metrics": list(c.metric_names),
        "loops": {f"{o}+{k}": [repr(v) for v in seq] for (o, k), seq in
                  zip(c.pairs, c.pair_loops, strict=True)},
    }  # fmt: skip


def _check_run_args(campaign, runs, seed, executor, chunk_size, on_failure) -> None:
    if not isinstance(campaign, Campaign):
        raise ParameterError(f"`campaign` must be a Campaign, got {campaign!r}")
    if isinstance(runs, bool) or not isinstance(runs, int | np.integer) or runs <= 0:
        raise ParameterError(f"`runs` must be a positive integer, got {runs!r}; e.g. runs=1000")
    if campaign.settings > 1 and runs != campaign.settings:
        raise ParameterError(
            f"`runs` must be {campaign.settings}: the campaign gives one loop per run"
        )
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ParameterError(f"`seed` must be a non-negative integer, got {seed!r}")
    check_choice("on_failure", on_failure, ("raise", "record"))
    from concurrent.futures import Executor

    ok_int = isinstance(executor, int | np.integer) and not isinstance(executor, bool)
    if ok_int and executor <= 0:
        raise ParameterError(f"`executor` as a worker count must be positive, got {executor}")
    if executor is not None and executor != "serial" and not ok_int:
        if not isinstance(executor, Executor):
            raise ParameterError(
                "`executor` must be None, 'serial', a number of worker processes or a "
                f"concurrent.futures.Executor, got {executor!r}"
            )
    if chunk_size is not None and (
        isinstance(chunk_size, bool) or not isinstance(chunk_size, int | np.integer)
    ):
        raise ParameterError(f"`chunk_size` must be a positive integer, got {chunk_size!r}")
    if chunk_size is not None and chunk_size <= 0:
        raise ParameterError(f"`chunk_size` must be a positive integer, got {chunk_size}")


def _refusals(campaign: Campaign, on_failure: str) -> tuple[tuple[str, ...], ...]:
    """Each sampled loop's refusal message ("" where stable or allowed); an unstable loop with
    ``on_failure="raise"`` raises here, before any run."""
    from omr_freq.errors import UnstableLoopError

    out = []
    for pair, seq in zip(campaign.pairs, campaign.pair_loops, strict=True):
        msgs = tuple("" if campaign.allow_unstable else unstable_message(v) for v in seq)
        bad = next((m for m in msgs if m), "")
        if bad and on_failure == "raise":
            raise UnstableLoopError(f"{pair[0]} + {pair[1]}: {bad}")
        out.append(msgs)
    return tuple(out)


def run(
    campaign: Campaign,
    runs: int,
    seed: int = 0,
    executor: ExecutorLike = None,
    progress: bool | None = None,
    *,
    chunk_size: int | None = None,
    on_failure: Literal["raise", "record"] = "raise",
    checkpoint: str | Path | None = None,
    retries: int = RETRIES,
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
        process; a number: a process pool of that many workers for this call; or any
        :class:`concurrent.futures.Executor` (threads, processes, ``client.get_executor()`` of
        a Dask cluster).
    progress
        Show a tqdm bar on stderr (runs, runs/s, expected finish, retries); None: only when
        stderr is a terminal and the campaign is long.
    chunk_size
        Runs per task (default: guided, tasks shrinking from half of each worker's share to a
        few runs, so that the workers finish together, and capped at about 1.5 s of work).
    on_failure
        ``"raise"``: a diverging run raises :class:`~omr_freq.errors.SimulationError` (run index,
        pair, time, cause) once every run is done, and an unstable sampled loop
        :class:`~omr_freq.errors.UnstableLoopError` before any; ``"record"``: their metrics
        are NaN and they are listed in ``failures``.
    checkpoint
        A file that keeps every completed chunk (:mod:`omr_freq.checkpoint`): created if
        missing; if it holds this campaign (same loops, distributions, seed, tolerances and
        toolkit version) its runs are not run again, if another, it is refused naming what
        differs.
    retries
        Attempts after the first for a chunk lost with its worker or raising unexpectedly.

    Returns
    -------
    CampaignResult
        Identical for the same campaign, runs and seed, whatever the executor, the chunking,
        the retries and the interruptions resumed from a checkpoint.

    Raises
    ------
    CampaignError
        A chunk failed every attempt (completed chunks stay in the checkpoint).
    CampaignInterrupted
        SIGINT or SIGTERM (completed chunks stay in the checkpoint).
    CheckpointError
        A corrupted checkpoint, or one of another campaign.
    """
    _check_run_args(campaign, runs, seed, executor, chunk_size, on_failure)
    runs, seed = int(runs), int(seed)
    refused = _refusals(campaign, on_failure)
    plan = _plan(campaign, refused)
    parts: dict[int, tuple[dict, dict]] = {}
    ckpt = None
    if checkpoint is not None:
        from omr_freq.campaigns.checkpoint import Checkpoint

        ckpt = Checkpoint.open(checkpoint, identity(campaign, seed))
    try:
        if ckpt is not None:
            parts.update(_records(ckpt, plan, runs))
        todo = _todo(parts, runs)
        _warm(plan)
        workers = worker_count(executor)
        largest = max(1, _CHUNK_PAIR_RUNS[plan.sampled] // len(plan.loops))
        chunks = plan_chunks(todo, workers, chunk_size, largest)

        def keep(chunk: object, record: tuple[dict, dict]) -> None:
            if ckpt is not None:
                ckpt.append(*record)
            parts[record[1]["start"]] = record

        done = sum(min(m["stop"], runs) - m["start"] for _, m in parts.values())
        show = (sys.stderr.isatty() and runs >= 200) if progress is None else bool(progress)
        retried = execute(
            functools.partial(_run_chunk, plan, seed), chunks, executor, keep, retries=retries,
            total=runs, done=done, progress=show, label=campaign.name,
            checkpoint=None if ckpt is None else str(ckpt.path),
        )  # fmt: skip
    finally:
        if ckpt is not None:
            ckpt.close()
    return _assemble(campaign, plan, runs, seed, parts, on_failure, retried)


def _warm(plan: _Plan) -> None:
    """Pack each pair's (first) loop and load the compiled kernels here, before a pool forks:
    its workers inherit the derived observers and the kernels instead of making them each."""
    from omr_freq.sim.codegen import kernels
    from omr_freq.sim.sampled_pack import pack_loop

    for seq in plan.loops:
        pack_loop(seq[0])
    kernels()


def _records(ckpt: object, plan: _Plan, runs: int) -> dict[int, tuple[dict, dict]]:
    """The checkpoint's chunk records by first run, checked against the campaign's shapes."""
    out: dict[int, tuple[dict, dict]] = {}
    covered: list[tuple[int, int]] = []
    npairs, nm = len(plan.loops), len(plan.metric_names)
    for arrays, meta in ckpt.records:  # type: ignore[attr-defined]
        a, b = int(meta.get("start", -1)), int(meta.get("stop", -1))
        shape_ok = b > a >= 0 and arrays.get("values", np.zeros(0)).shape == (npairs, b - a, nm)
        if not shape_ok or any(lo < b and a < hi for lo, hi in covered):
            raise CheckpointError(
                f"checkpoint {str(ckpt.path)!r} is corrupted: a chunk record for runs "  # type: ignore[attr-defined]
                f"{a}..{b - 1} does not fit the campaign or overlaps another; delete it to start "
                "over"
            )
        covered.append((a, b))
        if a < runs:
            out[a] = (arrays, meta)
    return out


def _todo(parts: dict[int, tuple[dict, dict]], runs: int) -> list[tuple[int, int]]:
    """The intervals of [0, runs) no record covers."""
    todo, a = [], 0
    for start in sorted(parts):
        if start > a:
            todo.append((a, start))
        a = max(a, int(parts[start][1]["stop"]))
    if a < runs:
        todo.append((a, runs))
    return todo


def _assemble(
    campaign: Campaign, plan: _Plan, runs: int, seed: int, parts: dict, on_failure: str,
    retried: int,
) -> CampaignResult:  # fmt: skip
    """The result from the chunk records (those of the checkpoint and those just run)."""
    starts = sorted(parts)
    cut = [min(int(parts[s][1]["stop"]), runs) - s for s in starts]

    def cat(key: str, axis: int = 0) -> np.ndarray:
        arrs = [np.take(parts[s][0][key], range(n), axis=axis) for s, n in zip(starts, cut,
                strict=True)]  # fmt: skip
        return np.ascontiguousarray(np.concatenate(arrs, axis=axis))

    values, status, t_fail = cat("values", 1), cat("status", 1), cat("t_fail", 1)
    messages = {(p, i): m for s in starts for p, i, m in parts[s][1]["messages"]}
    failures = []
    for pp, ii in zip(*np.nonzero(status != L.S_OK), strict=True):
        p, i = int(pp), int(ii)
        code = int(status[p, i])
        obs, ctrl = campaign.pairs[p]
        s = 0 if len(plan.loops[p]) == 1 else i
        if code == S_REFUSED:
            cause = f"refused: {plan.refused[p][s]}"
        else:
            cause = _CAUSES.get(code) or messages.get((p, i), "failed")
        failures.append((i, obs, ctrl, float(t_fail[p, i]), cause))
    failures.sort()
    if failures and on_failure == "raise":
        i, obs, ctrl, t, cause = failures[0]
        raise SimulationError(
            f"run {i} ({obs} + {ctrl}) {cause}; {len(failures)} run(s) failed in all; pass "
            "`on_failure='record'` to keep them as NaN",
            None if math.isnan(t) else t,
        )
    factors = cat("factors")
    return CampaignResult(
        campaign=campaign, runs=runs, seed=seed,
        parameters={k: np.ascontiguousarray(factors[:, j]) for j, k in enumerate(plan.names)},
        q0=cat("q0"), q_dot0=cat("q_dot0"), noise_seeds=cat("noise_seed"),
        metrics={pair: {m: np.ascontiguousarray(values[p, :, k])
                        for k, m in enumerate(plan.metric_names)}
                 for p, pair in enumerate(campaign.pairs)},
        failures=tuple(failures), sensor_seeds=cat("sensor_seed"), retries=retried,
    )  # fmt: skip
