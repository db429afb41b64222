"""The paper's three observers and their rivals on the same robot, sensors and metrics.

Every number here is measured the same way for every observer, linear or not, by simulation of
the loops the paper's study defines (:mod:`omr_freq.studies.ren2020.scenarios`); nothing is read
off a transfer function, so the nonlinear ``faleso`` and the time-varying ``tvgeso`` are measured
exactly as the linear ones (the tests hold the linear ones' numbers against their transfer
functions). The measures of one observer at one bandwidth (:class:`RivalPoint`):

* ``noise_std_n``: the standard deviation of F^ in N, x channel at rest (xd = 0, no disturbance,
  so F^ is the noise's image alone), sampled at 10 ms with the realistic robot's sensors
  (:data:`~omr_freq.models.actuation.OPTITRACK`: 2 mm posture noise, the velocity from a 30 rad/s
  differentiator) and the LPD of Sec. 4.2, every observer discretized the same way (the zero-order
  hold of its continuous realization: the one discretization every observer here has; faleso's
  fal correction by forward Euler on top, tvgeso's design tabulated per sample over its ramp),
  noise seed 0, over max(20 s, 200/wo) from
  t = 10/wo (long enough for a slow observer's correlation time: the estimate's relative
  standard error is about sqrt(1/(wo T)));
* ``peak_n``: the largest |F^ - F| in N with Fig. 7's initial errors (0.2 m and 0.2 m/s, 10 N
  step; the scenario ``peaking-velocity``, run for max(5 s, 10/wo));
* ``lag_deg`` and ``gain``: the phase lag in degrees, in (-90, 270], and the gain of F^
  against F at 1 rad/s,
  from the Fourier coefficients at 1 rad/s over the last two whole periods of Fig. 8's
  F = 2 sin(t) N (scenario ``sinusoid``, run for max(20 s, 20/wo + two periods) so the window
  starts after the observer's transient).

A loop that cannot work is flagged, not measured: a sampled loop that is unstable (the check of
:func:`omr_freq.sim.sampled.solve_sampled`) or a run that diverges gives a point with NaN
measures and its ``failure`` text (for example RESO at wo = 20 rad/s with the LPD of Sec. 4.2:
the 10 ms loop's spectral radius is 1.02).

The trade-off (:func:`tradeoff`) sweeps wo per observer; :meth:`TradeOff.equal_noise` finds, per
observer, the bandwidth at which its F^ noise equals a target (by default TESO's at the paper's
wo = 5 rad/s) and measures the peak, the lag and the tracking there: the comparison at equal
noise a designer would choose from.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace
from functools import cache

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from omr_freq.analysis.metrics import tracking_indices
from omr_freq.errors import (
    ParameterError,
    SimulationError,
    UnstableLoopError,
    check_choice,
    check_positive,
)
from omr_freq.models.actuation import OPTITRACK, Actuators
from omr_freq.models.signals import ConstantReference
from omr_freq.observers.continuous import Observer
from omr_freq.observers.tuning import ObserverTuning
from omr_freq.params import ALL_OBSERVERS, check_wo
from omr_freq.sim.sampled import run_sampled, simulate_sampled_channel
from omr_freq.studies.ren2020.design import PAPER_DESIGN, RobotDesign
from omr_freq.studies.ren2020.scenarios import Scenario, run
from omr_freq.studies.ren2020.sensitivity import REALISTIC

__all__ = [
    "LAG_OMEGA",
    "NOISE_SPAN_S",
    "SAMPLED_DESIGN",
    "SCORECARD_UNITS",
    "TRACKING_CASES",
    "WO_SWEEP",
    "EqualNoisePoint",
    "RivalPoint",
    "TradeOff",
    "lag_at",
    "measure",
    "noise_std",
    "observer_for",
    "peak_error",
    "scorecard",
    "tracking",
    "tradeoff",
    "unwrap_to",
]

F64 = NDArray[np.float64]

#: The bandwidths of the trade-off sweep in rad/s (around the paper's 5 rad/s).
WO_SWEEP: tuple[float, ...] = (0.1, 0.2, 0.5, 1.0, 2.0, 3.0, 5.0, 7.0, 10.0, 14.0, 20.0)
#: Frequency of the phase-lag measure in rad/s (Fig. 8's sine).
LAG_OMEGA = 1.0
#: The discretization of every observer in the sampled runs (noise, realistic tracking).
SAMPLED_DESIGN = "zoh"
#: (duration, start of the window) of the noise run in s.
NOISE_SPAN_S = (20.0, 2.0)
#: The tracking runs: (trajectory, controller, robot), robot "ideal" (the continuous loop) or
#: "realistic" (sampled at 10 ms, ZOH observers, with the realistic robot's sensors, friction,
#: saturation and mismatch of :data:`~omr_freq.studies.ren2020.sensitivity.REALISTIC`).
TRACKING_CASES: tuple[tuple[str, str, str], ...] = (
    ("circle", "lpd", "ideal"),
    ("circle", "npd", "ideal"),
    ("square", "lpd", "ideal"),
    ("square", "npd", "ideal"),
    ("circle", "npd", "realistic"),
)


def _scenario(name: str, design: RobotDesign) -> Scenario:
    """The registered scenario with the design's robot and LPD gains (its wo is set per run)."""
    if not isinstance(design, RobotDesign):
        raise ParameterError(f"`design` must be a RobotDesign, got {design!r}")
    return design.scenario(name)


def observer_for(
    scenario_name: str,
    name: str,
    wo: float,
    tuning: ObserverTuning | None = None,
    *,
    design: RobotDesign = PAPER_DESIGN,
) -> Observer:
    """Observer ``name`` at bandwidth ``wo`` with the scenario's initial estimates and channels
    (and the design's robot as its nominal model)."""
    name = check_choice("observer", name, ALL_OBSERVERS, ignore_case=True)
    base = _scenario(scenario_name, design).observer("teso")
    return replace(base, name=name, wo=check_wo(wo), tuning=tuning or ObserverTuning())


def noise_std(
    name: str,
    wo: float,
    tuning: ObserverTuning | None = None,
    seed: int = 0,
    *,
    design: RobotDesign = PAPER_DESIGN,
) -> float:
    """Standard deviation of F^ in N at rest with the realistic sensors (see the module notes;
    cached per process).

    Raises
    ------
    UnstableLoopError
        The 10 ms loop is unstable at this bandwidth.
    """
    name = check_choice("observer", name, ALL_OBSERVERS, ignore_case=True)
    return _noise_std(name, check_wo(wo), tuning or ObserverTuning(), int(seed), design)


@cache
def _noise_std(
    name: str, wo: float, tuning: ObserverTuning, seed: int, design: RobotDesign
) -> float:
    duration = max(NOISE_SPAN_S[0], 200.0 / wo)
    duration = round(duration / 0.01) * 0.01  # a whole number of samples
    t_from = max(NOISE_SPAN_S[1], 10.0 / wo)
    obs = observer_for("sinusoid", name, wo, tuning, design=design)
    r = simulate_sampled_channel(
        obs, "lpd", ConstantReference((0.0,)), duration=duration, disturbance=None,
        sensors=OPTITRACK, seed=seed, lpd_default=_scenario("sinusoid", design).lpd,
        design=SAMPLED_DESIGN,
    )  # fmt: skip
    f_hat = r.F_hat[r.t >= t_from, 0]
    return float(np.std(f_hat))


def peak_error(
    name: str,
    wo: float,
    tuning: ObserverTuning | None = None,
    *,
    design: RobotDesign = PAPER_DESIGN,
) -> float:
    """max |F^ - F| in N with Fig. 7's initial errors (scenario ``peaking-velocity``)."""
    sc = _scenario("peaking-velocity", design)
    sc = replace(sc, duration=max(sc.duration, 10.0 / wo))
    r = run(sc, observer_for(sc.name, name, wo, tuning, design=design), "lpd")
    return float(np.abs(r.e_f[:, 0]).max())


def unwrap_to(lag_deg: float, ref_deg: float) -> float:
    """``lag_deg`` plus the multiple of 360 deg that brings it nearest to ``ref_deg``."""
    return lag_deg + 360.0 * round((ref_deg - lag_deg) / 360.0)


def _coefficient(t: F64, x: F64, omega: float) -> complex:
    """(2/T) int x e^(-i omega t) dt over the window (trapezoid; whole periods)."""
    T = t[-1] - t[0]
    return complex(2.0 / T * np.trapezoid(x * np.exp(-1j * omega * t), t))


def lag_at(
    name: str,
    wo: float,
    tuning: ObserverTuning | None = None,
    *,
    design: RobotDesign = PAPER_DESIGN,
) -> tuple[float, float]:
    """(phase lag in deg, gain) of F^ against F at 1 rad/s (scenario ``sinusoid``, steady)."""
    sc = _scenario("sinusoid", design)
    period = 2.0 * math.pi / LAG_OMEGA
    sc = replace(sc, duration=max(sc.duration, 20.0 / wo + 2.0 * period))
    r = run(sc, observer_for(sc.name, name, wo, tuning, design=design), "lpd")
    mask = r.t >= sc.duration - 2.0 * period
    t = r.t[mask]
    ratio = _coefficient(t, r.F_hat[mask, 0], LAG_OMEGA) / _coefficient(t, r.F[mask, 0], LAG_OMEGA)
    # One number cannot be unwrapped: the lag is taken in (-90, 270] deg, which holds every ESO
    # here (up to three real poles' worth of lag, and at most a small lead).
    lag = -float(np.degrees(np.angle(ratio)))
    return (lag + 360.0 if lag <= -90.0 else lag), float(abs(ratio))


@dataclass(frozen=True)
class RivalPoint:
    """One observer at one bandwidth: noise, peaking and phase lag (see the module notes).

    Attributes
    ----------
    observer, wo
        The observer's name and bandwidth in rad/s.
    noise_std_n, peak_n, lag_deg, gain
        std of F^ at rest with the realistic sensors (N), max |F^ - F| with Fig. 7's initial
        errors (N), the lag (deg) and the gain of F^ against F at 1 rad/s; NaN where the loop
        failed.
    failure
        Empty, or why a loop could not be measured (an unstable sampled loop, a divergence).
    """

    observer: str
    wo: float
    noise_std_n: float
    peak_n: float
    lag_deg: float
    gain: float
    failure: str = ""

    def __post_init__(self) -> None:
        values = (self.noise_std_n, self.peak_n, self.lag_deg, self.gain)
        if not self.failure and not all(math.isfinite(v) for v in values):
            raise ParameterError(
                f"{self.observer} at wo = {self.wo}: a point with non-finite measures {values} "
                "must say why in `failure`"
            )

    @property
    def ok(self) -> bool:
        """True when every measure was obtained."""
        return not self.failure

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {
            "observer": self.observer, "wo": self.wo, "noise_std_n": self.noise_std_n,
            "peak_n": self.peak_n, "lag_deg": self.lag_deg, "gain": self.gain,
            "failure": self.failure,
        }  # fmt: skip


@cache
def _measure(name: str, wo: float, tuning: ObserverTuning, design: RobotDesign) -> RivalPoint:
    try:
        noise = noise_std(name, wo, tuning, design=design)
        lag, gain = lag_at(name, wo, tuning, design=design)
        peak = peak_error(name, wo, tuning, design=design)
    except (UnstableLoopError, SimulationError) as exc:
        nan = math.nan
        return RivalPoint(name, wo, nan, nan, nan, nan, failure=str(exc).split(";")[0])
    return RivalPoint(name, wo, noise, peak, lag, gain)


def measure(
    name: str,
    wo: float,
    tuning: ObserverTuning | None = None,
    *,
    design: RobotDesign = PAPER_DESIGN,
) -> RivalPoint:
    """Noise, peaking and lag of observer ``name`` at bandwidth ``wo`` (cached per process);
    ``design``: the robot and LPD gains of the loops (default the paper's)."""
    name = check_choice("observer", name, ALL_OBSERVERS, ignore_case=True)
    return _measure(name, check_wo(wo), tuning or ObserverTuning(), design)


def tracking(
    name: str,
    wo: float,
    tuning: ObserverTuning | None = None,
    *,
    design: RobotDesign = PAPER_DESIGN,
) -> dict[str, float]:
    """IAE_xy (m s) of each of :data:`TRACKING_CASES`, keyed ``"circle/npd/ideal"``; NaN where
    the loop cannot work (the realistic robot's sampled loop unstable, or a divergence): such a
    loop is flagged, not measured (the cascade at wo = 5 rad/s with the NPD and the filtered
    velocity has a sampled pole at 1.0005 in theta)."""
    out = {}
    for traj, ctrl, robot in TRACKING_CASES:
        obs = observer_for(traj, name, wo, tuning, design=design)
        sc = _scenario(traj, design)
        try:
            if robot == "ideal":
                r = run(sc, obs, ctrl)
            else:
                r = run_sampled(
                    sc, obs, ctrl, sensors=REALISTIC.sensors, friction=REALISTIC.friction,
                    mismatch=REALISTIC.mismatch, design=SAMPLED_DESIGN,
                    actuators=Actuators(u_limit_v=REALISTIC.u_limit_v),
                )  # fmt: skip
        except (UnstableLoopError, SimulationError):
            out[f"{traj}/{ctrl}/{robot}"] = math.nan
            continue
        out[f"{traj}/{ctrl}/{robot}"] = tracking_indices(r)["iae_xy"]
    return out


#: The scorecard's measures and their units (:func:`scorecard`).
SCORECARD_UNITS: dict[str, str] = {
    "peak_fig6_n": "N", "peak_fig7_n": "N", "steady_fig8_n": "N", "rms_fig9_n": "N",
    "noise_std_n": "N", **{f"iae_xy_{t}_{c}_{r}": "m s" for t, c, r in TRACKING_CASES},
}  # fmt: skip


def _steady_error(
    name: str, wo: float, tuning: ObserverTuning | None, design: RobotDesign
) -> float:
    """max |F^ - F| in N over the last two periods of Fig. 8's 2 sin(t) N (after the
    transient, as :func:`lag_at` runs it)."""
    sc = _scenario("sinusoid", design)
    period = 2.0 * math.pi / LAG_OMEGA
    sc = replace(sc, duration=max(sc.duration, 20.0 / wo + 2.0 * period))
    r = run(sc, observer_for(sc.name, name, wo, tuning, design=design), "lpd")
    return float(np.abs(r.e_f[r.t >= sc.duration - 2.0 * period, 0]).max())


def scorecard(
    name: str,
    wo: float,
    tuning: ObserverTuning | None = None,
    *,
    design: RobotDesign = PAPER_DESIGN,
) -> dict[str, float]:
    """The paper's own tests for one observer at ``wo`` (keys and units in
    :data:`SCORECARD_UNITS`): the peak of |F^ - F| with Fig. 6's posture error and Fig. 7's
    posture and velocity errors, the steady error amplitude against Fig. 8's sine, the RMS of
    F^ - F against Fig. 9's stochastic disturbance (seed 0, from t = 10/wo), the F^ noise at rest
    with the realistic sensors, and IAE_xy of each tracking case."""
    name = check_choice("observer", name, ALL_OBSERVERS, ignore_case=True)
    wo = check_wo(wo)
    posture = _scenario("peaking-posture", design)
    r6 = run(posture, observer_for(posture.name, name, wo, tuning, design=design), "lpd")
    sto = _scenario("stochastic", design)
    r9 = run(sto, observer_for(sto.name, name, wo, tuning, design=design), "lpd")
    tail = r9.t >= 10.0 / wo
    track = tracking(name, wo, tuning, design=design)
    return {
        "peak_fig6_n": float(np.abs(r6.e_f[:, 0]).max()),
        "peak_fig7_n": peak_error(name, wo, tuning, design=design),
        "steady_fig8_n": _steady_error(name, wo, tuning, design),
        "rms_fig9_n": float(np.sqrt(np.mean(r9.e_f[tail, 0] ** 2))),
        "noise_std_n": noise_std(name, wo, tuning, design=design),
        **{f"iae_xy_{k.replace('/', '_')}": v for k, v in track.items()},
    }


@dataclass(frozen=True)
class EqualNoisePoint:
    """One observer at the bandwidth where its F^ noise equals the target.

    Attributes
    ----------
    point
        The measures at that bandwidth (its ``wo`` is the equal-noise bandwidth).
    tracking
        IAE_xy (m s) per tracking case there (:func:`tracking`).
    """

    point: RivalPoint
    tracking: Mapping[str, float]


def _noise_wo(
    name: str,
    target: float,
    tuning: ObserverTuning,
    wos: tuple[float, ...],
    stds: F64,
    design: RobotDesign,
) -> float | None:
    """The wo at which the F^ noise of ``name`` equals ``target`` (None if out of the sweep)."""
    log_gap = np.log(stds) - math.log(target)  # NaN where the loop failed: never a bracket
    for k in range(len(wos) - 1):
        if log_gap[k] == 0.0:
            return float(wos[k])
        if log_gap[k] * log_gap[k + 1] < 0.0:
            break
    else:
        return float(wos[-1]) if log_gap[-1] == 0.0 else None

    def gap(log_wo: float) -> float:
        noise = noise_std(name, math.exp(log_wo), tuning, design=design)
        return math.log(noise) - math.log(target)

    root = scipy.optimize.brentq(gap, math.log(wos[k]), math.log(wos[k + 1]), xtol=1e-4)
    return float(math.exp(root))


@dataclass(frozen=True)
class TradeOff:
    """The sweep of every observer over bandwidths.

    Attributes
    ----------
    points
        ``{observer: (RivalPoint at each wo of wos)}``.
    wos
        The bandwidths swept in rad/s.
    tunings
        The rival parameters used per observer (defaults unless given).
    design
        The robot and LPD gains of every loop (default the paper's).
    """

    points: Mapping[str, tuple[RivalPoint, ...]]
    wos: tuple[float, ...]
    tunings: Mapping[str, ObserverTuning] = field(default_factory=dict)
    design: RobotDesign = PAPER_DESIGN

    @property
    def observers(self) -> tuple[str, ...]:
        """The observers swept, in the order given."""
        return tuple(self.points)

    def curve(self, name: str, key: str) -> F64:
        """One measure (``"noise_std_n"``, ``"peak_n"``, ``"lag_deg"``, ``"gain"``) over wo.

        The lag is unwrapped along the sweep from its largest wo down (where it is smallest):
        each point is the value, modulo 360 deg, nearest to its neighbour's at the next wo, so a
        cascade's lag beyond 270 deg at low wo is not folded back."""
        values = np.array([getattr(p, key) for p in self.points[name]])
        if key != "lag_deg":
            return values
        ref = math.nan
        for k in range(len(values) - 1, -1, -1):
            if math.isfinite(values[k]):
                if math.isfinite(ref):
                    values[k] = unwrap_to(values[k], ref)
                ref = values[k]
        return values

    def tuning(self, name: str) -> ObserverTuning:
        """The rival parameters of ``name``."""
        return self.tunings.get(name, ObserverTuning())

    def equal_noise(
        self, target_n: float | None = None, with_tracking: bool = True
    ) -> dict[str, EqualNoisePoint | None]:
        """Per observer, the measures where its F^ noise is ``target_n`` (default TESO's at the
        design's wo); None where the sweep does not reach that noise."""
        d = self.design
        target = (
            noise_std("teso", d.wo, design=d)
            if target_n is None
            else check_positive("target_n", target_n, "N")
        )
        out: dict[str, EqualNoisePoint | None] = {}
        for name in self.observers:
            tuning = self.tuning(name)
            wo = _noise_wo(name, target, tuning, self.wos, self.curve(name, "noise_std_n"), d)
            if wo is None:
                out[name] = None
                continue
            pt = measure(name, wo, tuning, design=d)
            lags = self.curve(name, "lag_deg")
            near = int(
                np.nanargmin(
                    np.where(np.isfinite(lags), np.abs(np.log(self.wos) - math.log(wo)), np.nan)
                )
            )
            pt = replace(pt, lag_deg=unwrap_to(pt.lag_deg, float(lags[near])))
            track = tracking(name, wo, tuning, design=d) if with_tracking else {}
            out[name] = EqualNoisePoint(pt, track)
        return out


def tradeoff(
    observers: Iterable[str] = ALL_OBSERVERS,
    wos: Iterable[float] = WO_SWEEP,
    tunings: Mapping[str, ObserverTuning] | None = None,
    progress: Callable[[str], None] | None = None,
    *,
    design: RobotDesign = PAPER_DESIGN,
) -> TradeOff:
    """Sweep each observer over ``wos`` (rad/s, increasing): noise, peak and lag at each, on
    the design's robot with its LPD gains."""
    names = tuple(check_choice("observers", n, ALL_OBSERVERS, ignore_case=True) for n in observers)
    grid = tuple(check_wo(w) for w in wos)
    if len(grid) < 2 or any(b <= a for a, b in itertools.pairwise(grid)):
        raise ParameterError(f"`wos` must be at least two increasing bandwidths, got {grid}")
    tunings = dict(tunings or {})
    points = {}
    for n in names:
        if progress is not None:
            progress(n)
        points[n] = tuple(measure(n, w, tunings.get(n), design=design) for w in grid)
    return TradeOff(points, grid, tunings, design)
