"""How the paper's comparison holds up on the robot as it is built.

:func:`run_real` runs any scenario sampled, noisy, saturated, with wheel friction and model
mismatch, from one call. :func:`sweep` varies one property of the built robot (sample time,
transport delay, position noise, velocity-filter cut-off, Coulomb friction, model mismatch) around
a base :class:`RealConfig` and returns the tracking indices of TESO + LPD and SESO + NPD (the
paper's two experimental loops) and their ratio, the "advantage" (> 1: SESO + NPD better).
:func:`all_sweeps` runs the default set (small enough for the PDF report: 30 circle runs of each
pair, a few seconds on 2 cores). Every sweep is a campaign (:mod:`omr_freq.montecarlo`) of one run
per value: the sampled :class:`~omr_freq.sim.spec.Loop` of :func:`real_loop` for each value and
pair, solved by :func:`omr_freq.sim.solver.solve`, on any executor.

Choices made where the paper is silent, stated once (every one a field of :class:`RealConfig`):

* :data:`REALISTIC`: Ts = 10 ms, the current-form discrete observer, no transport delay,
  :data:`~omr_freq.actuation.OPTITRACK` sensors (2 mm on x and y, 8 mrad on theta, velocity from
  a 30 rad/s Butterworth differentiator of the measured posture), +-24 V saturation,
  :data:`REALISTIC_FRICTION` (5 N Coulomb per wheel: a no-load current of about 0.15 A through
  kt = 0.0259 N m/A and the 71:1 gear onto a 5 cm wheel; 2 N s/m viscous on top of p1) and
  :data:`REALISTIC_MISMATCH` (+10 % on m and Iv, unmodelled payload; +10 % on p1).
* :data:`IDEAL`: the same Ts and design, everything else off (the sampled counterpart of the
  paper's simulation).
* The tracking indices use the true posture (``measured=False``); the experiment's indices saw
  OptiTrack's, noise included (see :meth:`omr_freq.sampled.SampledResult.tracking_indices`).
"""

from __future__ import annotations

import math
from concurrent.futures import Executor
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from omr_freq.campaigns import montecarlo
from omr_freq.controllers.pd import make_controller
from omr_freq.errors import ParameterError, check_choice, check_positive
from omr_freq.models.actuation import (
    OPTITRACK,
    Actuators,
    ModelMismatch,
    Sensors,
    WheelFriction,
    check_delay_samples,
)
from omr_freq.observers.continuous import Observer
from omr_freq.observers.discrete import DESIGNS, Design, check_Ts
from omr_freq.params import OBSERVERS
from omr_freq.sim.sampled import PdSource, SampledResult, check_pd_on, solve_sampled
from omr_freq.sim.spec import Loop, Sampling
from omr_freq.studies.ren2020.scenarios import SCENARIO_NAMES, Scenario
from omr_freq.studies.ren2020.scenarios import scenario as get_scenario

__all__ = [
    "IDEAL",
    "INDICES",
    "PAIRS",
    "REALISTIC",
    "REALISTIC_FRICTION",
    "REALISTIC_MISMATCH",
    "SWEEP_PARAMETERS",
    "RealConfig",
    "Sweep",
    "all_sweeps",
    "default_values",
    "real_loop",
    "refined_sweep",
    "run_config",
    "run_real",
    "sweep",
    "sweep_campaign",
    "turns",
]

Array = NDArray[np.float64]

#: 5 N Coulomb and 2 N s/m viscous friction per wheel (assumed: see the module notes).
REALISTIC_FRICTION = WheelFriction(coulomb_n=5.0, viscous_n_s_m=2.0)
#: The true robot 10 % heavier and 10 % more damped than the nominal model (assumed).
REALISTIC_MISMATCH = ModelMismatch(rel_m=0.1, rel_Iv=0.1, rel_p1=0.1)
#: The index names, in the paper's order (Tables 2 and 3).
INDICES: tuple[str, ...] = ("iae_xy", "iae_theta", "mae_xy", "mae_theta")
#: The paper's two experimental loops: baseline first, the proposal second.
PAIRS: tuple[tuple[str, str], ...] = (("teso", "lpd"), ("seso", "npd"))
#: What :func:`sweep` can vary.
SWEEP_PARAMETERS: tuple[str, ...] = (
    "Ts",
    "delay_samples",
    "sigma_xy_mm",
    "cutoff_rad_s",
    "coulomb_n",
    "mismatch",
)
_UNITS = {
    "Ts": "s",
    "delay_samples": "samples",
    "sigma_xy_mm": "mm",
    "cutoff_rad_s": "rad/s",
    "coulomb_n": "N",
    "mismatch": "relative",
}


@dataclass(frozen=True)
class RealConfig:
    """The robot as built: everything :func:`run_real` takes besides the scenario and the pair.

    Parameters
    ----------
    Ts
        Sample time in s.
    design
        Discrete observer design (:data:`omr_freq.discrete.DESIGNS`).
    delay_samples
        Transport delay in whole samples.
    sensors
        :class:`~omr_freq.actuation.Sensors`.
    friction
        :class:`~omr_freq.actuation.WheelFriction` (robot scenarios).
    u_limit_v
        Wheel-voltage saturation in V, or None (robot scenarios).
    mismatch
        :class:`~omr_freq.actuation.ModelMismatch`.
    seed
        Noise seed.
    """

    Ts: float = 0.01
    design: Design = "current"
    delay_samples: int = 0
    sensors: Sensors = field(default_factory=Sensors)
    friction: WheelFriction = field(default_factory=WheelFriction)
    u_limit_v: float | None = None
    mismatch: ModelMismatch = field(default_factory=ModelMismatch)
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "Ts", check_Ts(self.Ts))
        check_choice("design", self.design, DESIGNS)
        object.__setattr__(self, "delay_samples", check_delay_samples(self.delay_samples))
        for name, cls in (
            ("sensors", Sensors),
            ("friction", WheelFriction),
            ("mismatch", ModelMismatch),
        ):
            if not isinstance(getattr(self, name), cls):
                raise ParameterError(
                    f"`{name}` must be a {cls.__name__}, got {getattr(self, name)!r}"
                )
        if self.u_limit_v is not None:
            object.__setattr__(self, "u_limit_v", check_positive("u_limit_v", self.u_limit_v, "V"))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise ParameterError(f"`seed` must be a non-negative integer, got {self.seed!r}")
        if self.seed < 0:
            raise ParameterError(f"`seed` must be a non-negative integer, got {self.seed!r}")
        object.__setattr__(self, "seed", int(self.seed))

    def with_value(self, parameter: str, value: float) -> RealConfig:
        """A copy with one sweep parameter set (see :data:`SWEEP_PARAMETERS`).

        ``"sigma_xy_mm"`` also sets the heading noise to value / L0 (mrad, L0 = 0.25 m: the
        ratio of :data:`~omr_freq.actuation.OPTITRACK`); ``"cutoff_rad_s"`` switches the velocity
        to the filtered one; ``"mismatch"`` sets the relative error of m, Iv and p1 together.
        """
        check_choice("parameter", parameter, SWEEP_PARAMETERS)
        if parameter == "Ts":
            return replace(self, Ts=value)
        if parameter == "delay_samples":
            return replace(self, delay_samples=check_delay_samples(value))
        if parameter == "sigma_xy_mm":
            v = check_positive("sigma_xy_mm", value, "mm", allow_zero=True)
            return replace(
                self, sensors=replace(self.sensors, sigma_xy_mm=v, sigma_theta_mrad=v / 0.25)
            )
        if parameter == "cutoff_rad_s":
            s = replace(self.sensors, velocity="filtered", sigma_v_mm_s=0.0, sigma_omega_mrad_s=0.0)
            return replace(self, sensors=replace(s, cutoff_rad_s=value))
        if parameter == "coulomb_n":
            return replace(self, friction=replace(self.friction, coulomb_n=value))
        return replace(
            self, mismatch=replace(self.mismatch, rel_m=value, rel_Iv=value, rel_p1=value)
        )


#: Everything off except the sampling: the paper's simulation, sampled at 10 ms.
IDEAL = RealConfig()
#: The robot as we believe it was built (see the module notes for every assumption).
REALISTIC = RealConfig(
    sensors=OPTITRACK,
    friction=REALISTIC_FRICTION,
    u_limit_v=24.0,
    mismatch=REALISTIC_MISMATCH,
)


class _RealisticDefault:
    """Marks "the scenario's realistic default" (robot and channel scenarios differ)."""

    def __repr__(self) -> str:
        return "<realistic default>"


_DEFAULT: Any = _RealisticDefault()


def run_real(
    scenario_name: str,
    observer: str | None = None,
    controller: str | None = None,
    *,
    Ts: float = 0.01,
    design: Design = "current",
    delay_samples: int = 0,
    sensors: Sensors = _DEFAULT,
    friction: WheelFriction = _DEFAULT,
    saturation_v: float | None = _DEFAULT,
    mismatch: ModelMismatch = _DEFAULT,
    seed: int = 0,
    duration: float | None = None,
    pd_on: PdSource = "measured",
    allow_unstable: bool = False,
) -> SampledResult:
    """Run a scenario sampled, noisy, saturated, with friction and mismatch, in one call.

    Parameters
    ----------
    scenario_name
        One of :data:`omr_freq.scenarios.SCENARIO_NAMES`.
    observer, controller
        Names (default: the scenario's); ``"lpd"`` is the scenario's LPD.
    Ts, design, delay_samples
        Sample time (s), discrete observer design, transport delay (samples).
    sensors
        Default :data:`~omr_freq.actuation.OPTITRACK`.
    friction, saturation_v
        Default :data:`REALISTIC_FRICTION` and 24 V for the robot scenarios; channel scenarios
        have no wheels and take neither (passing one is an error).
    mismatch
        Default :data:`REALISTIC_MISMATCH`.
    seed
        Noise seed (and the seed of a random disturbance).
    duration
        Override the scenario's duration in s.
    pd_on, allow_unstable
        As for :func:`omr_freq.sampled.simulate_sampled` (the PD on TESO's estimates; run a loop
        whose linearization is unstable instead of refusing it).

    Returns
    -------
    omr_freq.sampled.SampledResult
    """
    scenario_name = check_choice("scenario", scenario_name, SCENARIO_NAMES, ignore_case=True)
    sc = get_scenario(scenario_name)
    robot = sc.model == "robot"
    if not robot:
        for name, value in (("friction", friction), ("saturation_v", saturation_v)):
            if (
                value is not _DEFAULT
                and value is not None
                and not (isinstance(value, WheelFriction) and not value.active)
            ):
                raise ParameterError(
                    f"`{name}` applies to robot scenarios; {scenario_name!r} is a single channel "
                    "(no wheels): leave it out"
                )
        friction, saturation_v = WheelFriction(), None
    cfg = RealConfig(
        Ts=Ts,
        design=design,
        delay_samples=delay_samples,
        sensors=OPTITRACK if sensors is _DEFAULT else sensors,
        friction=REALISTIC_FRICTION if friction is _DEFAULT else friction,
        u_limit_v=24.0 if saturation_v is _DEFAULT else saturation_v,
        mismatch=REALISTIC_MISMATCH if mismatch is _DEFAULT else mismatch,
        seed=seed,
    )
    return run_config(
        scenario_name, observer, controller, cfg, duration=duration, pd_on=pd_on,
        allow_unstable=allow_unstable,
    )  # fmt: skip


def run_config(
    scenario_name: str | Scenario,
    observer: str | Observer | None,
    controller: str | None,
    config: RealConfig,
    *,
    duration: float | None = None,
    pd_on: PdSource = "measured",
    allow_unstable: bool = False,
) -> SampledResult:
    """Run a scenario with a :class:`RealConfig` (what :func:`run_real` calls): the loop of
    :func:`real_loop` through :func:`omr_freq.sampled.solve_sampled` (checked, then solved with
    DOP853 at rtol 1e-9, atol 1e-12 between samples).

    ``pd_on`` and ``allow_unstable`` as for :func:`omr_freq.sampled.simulate_sampled`.
    """
    loop = real_loop(scenario_name, observer, controller, config, duration=duration, pd_on=pd_on)
    return solve_sampled(
        loop, rtol=1e-9, atol=1e-12, state_bound=1e6, max_steps=100_000,
        allow_unstable=allow_unstable, damping=montecarlo.stability_damping(loop),
    )  # fmt: skip


def real_loop(
    scenario_name: str | Scenario,
    observer: str | Observer | None = None,
    controller: str | None = None,
    config: RealConfig | None = None,
    *,
    duration: float | None = None,
    pd_on: PdSource = "measured",
) -> Loop:
    """The sampled :class:`~omr_freq.sim.spec.Loop` of a scenario on the robot ``config``
    describes (default :data:`REALISTIC`): what :func:`omr_freq.sim.solver.solve` and the
    campaigns run.

    As :func:`run_config`: observer (a name, or an Observer such as a tuned rival) and
    controller default to the scenario's (``"lpd"`` is its LPD); a random disturbance and the
    sensor noise are drawn from ``config.seed``; a channel scenario takes no friction and no
    saturation. The stability check is the campaign's
    (:func:`omr_freq.montecarlo.unstable_message`).
    """
    config = REALISTIC if config is None else config
    if not isinstance(config, RealConfig):
        raise ParameterError(f"`config` must be a RealConfig, got {config!r}")
    if isinstance(scenario_name, Scenario):  # a scenario of the user's (robot file, knobs)
        sc = scenario_name
    else:
        scenario_name = check_choice("scenario", scenario_name, SCENARIO_NAMES, ignore_case=True)
        sc = get_scenario(scenario_name)
    sc = sc.with_seed(config.seed) if sc.seeded else sc
    robot = sc.model == "robot"
    base = montecarlo.scenario_loop(
        sc, observer or sc.default_observer, controller or sc.default_controller
    )
    check_pd_on(pd_on, base.observer.name, config.design)
    return base.replace(
        duration=sc.duration if duration is None else duration,
        plant=config.mismatch.apply(base.observer.params),
        friction=config.friction if robot else WheelFriction(),
        actuation="voltage" if robot else "force",
        actuators=Actuators(
            u_limit_v=config.u_limit_v if robot else None, delay_samples=config.delay_samples
        ),
        sampling=Sampling(config.Ts, config.design, config.sensors, config.seed),
        pd_on=pd_on,
    )


# --- sweeps ----------------------------------------------------------------------------------


def default_values(parameter: str) -> tuple[float, ...]:
    """The default sweep values of ``parameter`` (kept small: the report runs every sweep)."""
    check_choice("parameter", parameter, SWEEP_PARAMETERS)
    return {
        "Ts": (0.005, 0.01, 0.02, 0.04, 0.08),
        "delay_samples": (0, 5, 10, 20, 30, 40),
        "sigma_xy_mm": (0.0, 1.0, 2.0, 5.0),
        "cutoff_rad_s": (10.0, 20.0, 30.0, 60.0, 120.0),
        "coulomb_n": (0.0, 2.0, 5.0, 10.0, 20.0),
        "mismatch": (-0.3, -0.15, 0.0, 0.15, 0.3),
    }[parameter]


@dataclass(frozen=True)
class Sweep:
    """Tracking indices of the pairs along one sweep; arrays read-only.

    Attributes
    ----------
    parameter, unit
        What was varied and its unit.
    values
        The values, ``(n_values,)``.
    scenario
        The scenario run (``"circle"`` by default).
    pairs
        (observer, controller) names; the first is the baseline of :attr:`advantage`.
    index_names
        :data:`INDICES`.
    indices
        ``(n_pairs, n_values, n_indices)``; NaN where the run diverged or was refused as unstable
        (see :attr:`diverged`, :attr:`unstable`).
    saturation_fraction
        Largest per-wheel fraction of clipped samples, ``(n_pairs, n_values)`` (0 for a channel).
    diverged
        ``(n_pairs, n_values)`` bool: the run raised a SimulationError.
    messages
        The error message of each diverged or refused run ("" otherwise), ``[pair][value]``.
    base
        The configuration the sweep varies from.
    duration
        Run length in s.
    unstable
        ``(n_pairs, n_values)`` bool: the linearized sampled loop is unstable, so the run was
        refused (:class:`~omr_freq.errors.UnstableLoopError`) rather than reported as numbers.
        None (the default) means none was.
    """

    parameter: str
    unit: str
    values: Array
    scenario: str
    pairs: tuple[tuple[str, str], ...]
    index_names: tuple[str, ...]
    indices: Array
    saturation_fraction: Array
    diverged: NDArray[np.bool_]
    messages: tuple[tuple[str, ...], ...]
    base: RealConfig
    duration: float
    unstable: NDArray[np.bool_] | None = None

    def __post_init__(self) -> None:
        check_choice("parameter", self.parameter, SWEEP_PARAMETERS)
        shape = (len(self.pairs), self.values.size)
        if self.unstable is None:
            object.__setattr__(self, "unstable", np.zeros(shape, dtype=bool))
        if self.indices.shape != (*shape, len(self.index_names)):
            raise ParameterError(f"`indices` must have shape {(*shape, len(self.index_names))}")
        if (
            self.diverged.shape != shape
            or self.saturation_fraction.shape != shape
            or self.unstable.shape != shape  # type: ignore[union-attr]
        ):
            raise ParameterError(
                f"`diverged`, `unstable` and `saturation_fraction` must have shape {shape}"
            )
        for a in (self.values, self.indices, self.saturation_fraction, self.diverged,
                  self.unstable):  # fmt: skip
            a.setflags(write=False)  # type: ignore[union-attr]

    def index(self, name: str, pair: tuple[str, str] | int = 0) -> Array:
        """One index along the sweep for one pair (by position or (observer, controller))."""
        check_choice("index", name, self.index_names)
        p = pair if isinstance(pair, int) else self.pairs.index(tuple(pair))  # type: ignore[arg-type]
        return self.indices[p, :, self.index_names.index(name)]

    @property
    def advantage(self) -> Array:
        """Baseline over proposal per value and index, ``(n_values, n_indices)``: > 1 where the
        second pair (SESO + NPD) tracks better. Needs two pairs."""
        if len(self.pairs) < 2:
            raise ParameterError("`advantage` compares two pairs; this sweep ran one")
        return self.indices[0] / self.indices[1]

    def table(self) -> str:
        """Plain-text table: value, each pair's indices, the advantage."""
        head = f"{self.parameter} [{self.unit}]"
        cols = [f"{o}+{c}:{i}" for o, c in self.pairs for i in self.index_names]
        lines = [" | ".join([head, *cols, *(f"ratio:{i}" for i in self.index_names)])]
        ratio = self.advantage if len(self.pairs) >= 2 else None
        for k, v in enumerate(self.values):
            cells = [f"{v:g}"]
            cells += [f"{self.indices[p, k, i]:.4g}" for p in range(len(self.pairs))
                      for i in range(len(self.index_names))]  # fmt: skip
            if ratio is not None:
                cells += [f"{r:.3g}" for r in ratio[k]]
            lines.append(" | ".join(cells))
        return "\n".join(lines)


def sweep(
    parameter: str,
    values: tuple[float, ...] | list[float] | Array | None = None,
    *,
    base: RealConfig = REALISTIC,
    scenario: str | Scenario = "circle",
    pairs: tuple[tuple[str, str], ...] = PAIRS,
    duration: float | None = None,
    executor: Executor | None = None,
) -> Sweep:
    """Vary one property of the built robot and record each pair's tracking indices.

    Parameters
    ----------
    parameter
        One of :data:`SWEEP_PARAMETERS` (see :meth:`RealConfig.with_value`).
    values
        The values (default :func:`default_values`).
    base
        The configuration held fixed otherwise (default :data:`REALISTIC`).
    scenario
        A robot scenario, ``"circle"`` (default) or ``"square"``, or a robot
        :class:`~omr_freq.studies.ren2020.scenarios.Scenario` (a user's: its robot, wo, LPD).
    pairs
        (observer, controller) names; the first is the baseline of :attr:`Sweep.advantage`.
    duration
        Override the scenario's duration in s (the tests use short runs).
    executor
        Any :class:`concurrent.futures.Executor` for the runs (None: in this process).

    Returns
    -------
    Sweep
        A diverging run is recorded (NaN indices, ``diverged`` True, its message), not raised;
        so is a run refused because its linearized loop is unstable (``unstable`` True).
    """
    check_choice("parameter", parameter, SWEEP_PARAMETERS)
    if not isinstance(scenario, Scenario):
        scenario = check_choice("scenario", scenario, SCENARIO_NAMES, ignore_case=True)
    sc = scenario if isinstance(scenario, Scenario) else get_scenario(scenario)
    if not isinstance(base, RealConfig):
        raise ParameterError(f"`base` must be a RealConfig, got {base!r}")
    if sc.model != "robot":
        raise ParameterError(
            f"`scenario` must be a robot scenario ('circle' or 'square'), got {scenario!r}"
        )
    pairs = tuple((str(o), str(c)) for o, c in pairs)
    if not pairs:
        raise ParameterError("`pairs` must hold at least one (observer, controller)")
    for o, c in pairs:
        check_choice("observer", o, OBSERVERS)
        make_controller(c)
    vals = np.asarray(default_values(parameter) if values is None else values, dtype=float)
    if vals.ndim != 1 or vals.size == 0 or not np.all(np.isfinite(vals)):
        raise ParameterError(
            f"`values` must be a non-empty 1-D sequence of finite numbers, got {values!r}"
        )
    configs = [base.with_value(parameter, float(v)) for v in vals]  # validates every value
    if executor is not None and not isinstance(executor, Executor):
        raise ParameterError(f"`executor` must be a concurrent.futures.Executor, got {executor!r}")
    res = montecarlo.run(
        sweep_campaign(scenario, pairs, configs, duration), runs=vals.size,
        executor="serial" if executor is None else executor, progress=False,
        on_failure="record",
    )  # fmt: skip
    n_p, n_v = len(pairs), vals.size
    ind = np.stack([np.column_stack([res.metric(k, *pair) for k in INDICES]) for pair in pairs])
    sat = np.stack([res.metric("saturation_fraction_max", *pair) for pair in pairs])
    msgs = [["" for _ in range(n_v)] for _ in range(n_p)]
    refused = np.zeros((n_p, n_v), dtype=bool)
    for i, o, c, t, cause in res.failures:
        p = pairs.index((o, c))
        refused[p, i] = cause.startswith("refused: ")
        msgs[p][i] = cause.removeprefix("refused: ") if refused[p, i] else (
            f"the run failed: {cause} (at t = {t:.6g} s)")  # fmt: skip
    return Sweep(
        parameter=parameter,
        unit=_UNITS[parameter],
        values=vals,
        scenario=sc.name,
        pairs=pairs,
        index_names=INDICES,
        indices=ind,
        saturation_fraction=sat,
        diverged=np.array([[m != "" for m in row] for row in msgs]) & ~refused,
        messages=tuple(tuple(row) for row in msgs),
        base=base,
        duration=float(sc.duration if duration is None else duration),
        unstable=refused,
    )


#: The sweep parameters that take whole numbers (a refinement stops one step apart).
_WHOLE = ("delay_samples",)
#: A refinement of a continuous parameter stops when neighbours are this close (relative).
_REFINE_REL = 0.05


def turns(sw: Sweep) -> list[int]:
    """The k where the outcome turns between ``values[k]`` and ``values[k + 1]``: a pair runs
    on one side and is refused (unstable) or diverges on the other, or the proposal's advantage
    (:attr:`Sweep.advantage`) on some index is above 1 on one side and not on the other."""
    failed = np.asarray(sw.unstable) | np.asarray(sw.diverged)
    adv = sw.advantage if len(sw.pairs) >= 2 else None
    out = []
    for k in range(sw.values.size - 1):
        status = bool(np.any(failed[:, k] != failed[:, k + 1]))
        flip = False
        if adv is not None:
            both = np.isfinite(adv[k]) & np.isfinite(adv[k + 1])
            flip = bool(np.any(both & ((adv[k] > 1.0) != (adv[k + 1] > 1.0))))
        if status or flip:
            out.append(k)
    return out


def _midpoint(parameter: str, a: float, b: float) -> float | None:
    """The point between neighbours a < b, or None once they are as close as the rule asks."""
    if parameter in _WHOLE:
        return None if b - a <= 1 else float(math.floor((a + b) / 2))
    return None if b - a <= _REFINE_REL * max(abs(a), abs(b)) else 0.5 * (a + b)


def _merged(a: Sweep, b: Sweep) -> Sweep:
    """One sweep of the values of both (sorted), each run kept as it was."""
    order = np.argsort(np.concatenate([a.values, b.values]), kind="stable")

    def cat(x: object, y: object, axis: int = 1) -> Array:
        return np.concatenate([np.asarray(x), np.asarray(y)], axis=axis).take(order, axis=axis)

    msgs = tuple(tuple(np.array([*ra, *rb], dtype=object)[order]) for ra, rb in
                 zip(a.messages, b.messages, strict=True))  # fmt: skip
    return replace(
        a, values=np.concatenate([a.values, b.values])[order], indices=cat(a.indices, b.indices),
        saturation_fraction=cat(a.saturation_fraction, b.saturation_fraction),
        diverged=cat(a.diverged, b.diverged), unstable=cat(a.unstable, b.unstable),
        messages=msgs,
    )  # fmt: skip


def refined_sweep(parameter: str, values: object = None, *, rounds: int = 3, **kwargs) -> Sweep:
    """:func:`sweep`, then points added where the outcome turns (:func:`turns`): between each
    such pair of neighbours their midpoint (the integer midpoint for the delay), for up to
    ``rounds`` bisections, until neighbours are one sample (delay) or 5 % apart. Only the new
    points are run. ``kwargs`` as for :func:`sweep`."""
    sw = sweep(parameter, values, **kwargs)  # type: ignore[arg-type]
    for _ in range(rounds):
        new = {
            m
            for k in turns(sw)
            if (m := _midpoint(parameter, sw.values[k], sw.values[k + 1])) is not None
        }
        new -= set(sw.values.tolist())  # fmt: skip
        if not new:
            break
        sw = _merged(sw, sweep(parameter, sorted(new), **kwargs))  # type: ignore[arg-type]
    return sw


def sweep_campaign(
    scenario: str | Scenario,
    pairs: tuple[tuple[str, str], ...],
    configs: list[RealConfig],
    duration: float | None = None,
) -> montecarlo.Campaign:
    """A sweep as a campaign: run k of each pair is the sampled loop of ``configs[k]``
    (:func:`real_loop`), nothing drawn, tolerances those of :func:`run_config`."""
    loops = {(o, c): tuple(real_loop(scenario, o, c, cfg, duration=duration) for cfg in configs)
             for o, c in pairs}  # fmt: skip
    sc = scenario if isinstance(scenario, Scenario) else get_scenario(scenario)
    return montecarlo.Campaign(sc, loops=loops, noise=False, method="DOP853", rtol=1e-9, atol=1e-12)


def all_sweeps(
    *,
    base: RealConfig = REALISTIC,
    scenario: str | Scenario = "circle",
    parameters: tuple[str, ...] = SWEEP_PARAMETERS,
    duration: float | None = None,
    executor: Executor | None = None,
    refine: bool = True,
) -> dict[str, Sweep]:
    """Every sweep of ``parameters`` with its default values, by parameter name; with
    ``refine``, points are added where the outcome turns (:func:`refined_sweep`)."""
    for p in parameters:
        check_choice("parameters", p, SWEEP_PARAMETERS)
    run = refined_sweep if refine else sweep
    return {
        p: run(p, base=base, scenario=scenario, duration=duration, executor=executor)
        for p in parameters
    }
