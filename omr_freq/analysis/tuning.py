"""Choosing wo: the largest observer bandwidth a sensor and a sample time allow.

A faster observer rejects disturbances sooner but passes more sensor noise into F^, and with the PD
it raises the loop's crossover, which costs delay margin. :func:`tradeoff` sweeps wo for one
observer on the robot as built (sampled at ``Ts``, current-form discrete observer, the velocity
formed from the measured position by the realistic robot's 30 rad/s differentiator) and computes
per wo:

* the margins of the sampled loop (:func:`omr_freq.margins.loop_margins`; the smallest over the
  channels x and theta, y equals x);
* the noise std of F^ in the x channel for white position noise of ``noise_mm``, through the
  observer's measurement path (:func:`omr_freq.noise.output_std`, discrete Lyapunov equation).

The PD gains follow wo by one stated rule, :func:`pd_gains`: the paper's tracking design
(kp 32, kd 5.02 at wo = 5 rad/s) scaled in frequency, kp = 32 (wo/5)^2 and kd = 5.02 (wo/5), so the
controller keeps its ratio to the observer (wc = wo/2, the experiment's wo = 5, wc = 2.5) and the
paper's design is one point of the family.

:func:`tune` returns the largest wo on the sweep that meets every constraint (refined between grid
points by bisection), the binding constraint, and at that choice the margins, the noise, and the
tracking and peaking of a simulated circle on the realistic robot with that noise. When no wo meets
the constraints, :class:`TuningError` names the binding constraint and by how much it is missed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from omr_freq.analysis.margins import KD_TRACKING, KP_TRACKING, LoopMargins, loop_margins
from omr_freq.analysis.noise import SensorModel, output_std
from omr_freq.errors import ParameterError, check_choice, check_positive
from omr_freq.models.actuation import Sensors
from omr_freq.observers.discrete import check_Ts, discrete_observer
from omr_freq.params import OBSERVERS, ObserverName, RobotParams, check_wo

__all__ = [
    "BINDING_LABELS",
    "CONSTRAINTS",
    "WO_GRID",
    "Constraints",
    "TradeOff",
    "TuningError",
    "TuningResult",
    "observer_noise_std",
    "pd_gains",
    "tradeoff",
    "tune",
]

F64 = NDArray[np.float64]

#: The paper's tracking design the PD rule scales: wo = 5 rad/s with kp 32, kd 5.02.
WO_REFERENCE = 5.0
#: Default sweep of wo in rad/s.
WO_GRID: F64 = np.geomspace(0.5, 80.0, 45)
#: The velocity differentiator of the robot as built (rad/s).
VELOCITY_CUTOFF = 30.0
#: Constraint names, their CLI flags and units.
CONSTRAINTS: dict[str, tuple[str, str]] = {
    "min_delay_margin_s": ("--min-delay-margin", "s"),
    "min_phase_margin_deg": ("--min-phase-margin", "deg"),
    "max_noise_std_N": ("--max-noise-std", "N"),
}


#: What each binding name means, for text.
BINDING_LABELS: dict[str, str] = {
    "min_delay_margin_s": "the delay margin",
    "min_phase_margin_deg": "the phase margin",
    "max_noise_std_N": "the noise",
    "stability": "the loop's stability",
    "grid": "the end of the sweep",
}


def pd_gains(wo: float) -> tuple[float, float]:
    """The PD gains that go with ``wo``: kp = 32 (wo/5)^2 in 1/s^2, kd = 5.02 (wo/5) in 1/s."""
    r = check_wo(wo) / WO_REFERENCE
    return KP_TRACKING * r * r, KD_TRACKING * r


@dataclass(frozen=True)
class Constraints:
    """What a choice of wo must meet; None: not imposed.

    Parameters
    ----------
    min_delay_margin_s
        Smallest delay margin of the sampled loop over the channels, in s.
    min_phase_margin_deg
        Smallest phase margin over the channels and crossovers, in deg.
    max_noise_std_N
        Largest std of F^ (x channel) caused by the position noise, in N.
    """

    min_delay_margin_s: float | None = None
    min_phase_margin_deg: float | None = None
    max_noise_std_N: float | None = None

    def __post_init__(self) -> None:
        for name, (_flag, unit) in CONSTRAINTS.items():
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, check_positive(name, v, unit))

    def active(self) -> dict[str, float]:
        """The imposed constraints by name."""
        return {k: getattr(self, k) for k in CONSTRAINTS if getattr(self, k) is not None}


@dataclass(frozen=True)
class TradeOff:
    """Margins and noise of one observer over wo (arrays over ``wo``, read-only).

    Attributes
    ----------
    observer, Ts, noise_mm
        The observer, the sample time (s) and the position noise std (mm).
    wo, kp, kd
        The sweep and the PD gains of :func:`pd_gains`.
    stable
        The sampled loop is stable in every channel.
    delay_margin_s, phase_margin_deg, disk_margin
        Smallest over the channels (NaN where unstable).
    noise_std_N
        Std of F^ in the x channel from the position noise, through the observer's measurement
        path (the differentiator first for RESO and SESO); for the direct discrete designs this is
        F^'s noise in the loop too, whose tau path the observer cancels (:mod:`omr_freq.noise`).
    """

    observer: str
    Ts: float
    noise_mm: float
    wo: F64
    kp: F64
    kd: F64
    stable: NDArray[np.bool_]
    delay_margin_s: F64
    phase_margin_deg: F64
    disk_margin: F64
    noise_std_N: F64

    def __post_init__(self) -> None:
        check_choice("observer", self.observer, OBSERVERS)
        for name in (
            "wo",
            "kp",
            "kd",
            "stable",
            "delay_margin_s",
            "phase_margin_deg",
            "disk_margin",
            "noise_std_N",
        ):
            a = np.array(getattr(self, name))
            if a.shape != np.shape(self.wo):
                raise ParameterError(f"`{name}` must have the shape of `wo`")
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    def value(self, constraint: str) -> F64:
        """The quantity a constraint bounds, over ``wo``."""
        check_choice("constraint", constraint, CONSTRAINTS)
        return {
            "min_delay_margin_s": self.delay_margin_s,
            "min_phase_margin_deg": self.phase_margin_deg,
            "max_noise_std_N": self.noise_std_N,
        }[constraint]


class TuningError(ParameterError):
    """No wo meets the constraints: ``constraint`` binds, missed by ``shortfall`` (its unit) at
    the closest wo, ``wo``."""

    def __init__(
        self, message: str, constraint: str = "", shortfall: float = math.nan, wo: float = math.nan
    ) -> None:
        self.constraint = constraint
        self.shortfall = shortfall
        self.wo = wo
        super().__init__(message)

    def __reduce__(self) -> tuple[type, tuple[object, ...]]:
        return (type(self), (str(self), self.constraint, self.shortfall, self.wo))


@dataclass(frozen=True)
class TuningResult:
    """The chosen wo and what it gives.

    Attributes
    ----------
    observer, wo, kp, kd, Ts, noise_mm
        The choice, its PD gains, the sample time and the noise it was made for.
    constraints
        What it had to meet.
    binding
        The constraint that stops wo from growing (a name of :data:`CONSTRAINTS`), ``"stability"``
        (the loop itself) or ``"grid"`` (the sweep's upper end, every constraint still met).
    margins
        The sampled loop's margins at the choice, channels x and theta.
    noise_std_N
        Std of F^ (x channel) from the position noise, through the observer's measurement path.
    tracking
        Circle on the realistic robot with this noise: iae_xy, iae_theta, mae_xy, mae_theta,
        peak_voltage, saturation_fraction and the peaking ``peak_estimation_error_N`` (largest
        |F^_x - F_x| over the observer's transient, the first 10/wo s); empty if not simulated.
    tradeoff
        The sweep behind the choice.
    """

    observer: str
    wo: float
    kp: float
    kd: float
    Ts: float
    noise_mm: float
    constraints: Constraints
    binding: str
    margins: tuple[LoopMargins, ...]
    noise_std_N: float
    tracking: dict[str, float] = field(default_factory=dict)
    tradeoff: TradeOff | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form of ``omr-freq tune --json``."""
        worst = min(self.margins, key=lambda m: m.delay_margin_s or math.inf)
        return {
            "observer": self.observer,
            "wo": self.wo,
            "kp": self.kp,
            "kd": self.kd,
            "Ts": self.Ts,
            "noise_mm": self.noise_mm,
            "constraints": self.constraints.active(),
            "binding": self.binding,
            "delay_margin_s": worst.delay_margin_s,
            "phase_margin_deg": min(m.phase_margin_deg for m in self.margins),  # type: ignore[type-var]
            "noise_std_N": self.noise_std_N,
            "margins": [m.to_dict() for m in self.margins],
            "tracking": dict(self.tracking),
        }


def _sensor_model(noise_mm: float) -> SensorModel:
    return SensorModel(
        "position_only", sigma_q_m=1e-3 * noise_mm, velocity_filter_rad_s=VELOCITY_CUTOFF
    )


def _margins_at(
    observer: str, wo: float, Ts: float, params: RobotParams | None
) -> tuple[LoopMargins, ...]:
    kp, kd = pd_gains(wo)
    sensors = Sensors(velocity="filtered", cutoff_rad_s=VELOCITY_CUTOFF)
    return tuple(
        loop_margins(
            observer,
            wo,
            kp,
            kd,
            params=params,
            channel=c,
            Ts=Ts,  # type: ignore[arg-type]
            sensors=sensors,
        )
        for c in ("x", "theta")
    )


def observer_noise_std(
    observer: str, wo: float, Ts: float, noise_mm: float, params: RobotParams | None = None
) -> float:
    """Std of F^ from white position noise through the observer's measurement path (the
    differentiator first for RESO and SESO), by the discrete Lyapunov equation
    (:func:`omr_freq.noise.output_std`)."""
    import control as ct

    obs = discrete_observer(observer, wo, Ts, "current", params, "x").sys[0, 0]  # type: ignore[arg-type]
    if observer != "teso":
        obs = ct.series(_sensor_model(noise_mm).velocity_path(Ts), obs)
    return float(output_std(obs, [1e-3 * noise_mm])[0])


def _point(
    observer: str, wo: float, Ts: float, noise_mm: float, params: RobotParams | None
) -> tuple[bool, float, float, float, float]:
    ms = _margins_at(observer, wo, Ts, params)
    nf = observer_noise_std(observer, wo, Ts, noise_mm, params)
    if not all(m.stable for m in ms):
        return False, math.nan, math.nan, math.nan, nf
    return (
        True,
        min(m.delay_margin_s for m in ms),
        min(m.phase_margin_deg for m in ms),  # type: ignore[type-var]
        min(m.disk_margin for m in ms),
        nf,
    )  # type: ignore[type-var]


def _check_common(observer: object, Ts: object, noise_mm: object) -> tuple[str, float, float]:
    name = check_choice("observer", observer, OBSERVERS, ignore_case=True)
    Ts_f = check_Ts(Ts)
    if VELOCITY_CUTOFF >= math.pi / Ts_f:
        raise ParameterError(
            f"`Ts` = {Ts_f:g} s puts the Nyquist frequency pi/Ts = {math.pi / Ts_f:.4g} rad/s "
            f"below the velocity differentiator's {VELOCITY_CUTOFF:g} rad/s: choose `Ts` < "
            f"{math.pi / VELOCITY_CUTOFF:.4g} s"
        )
    return name, Ts_f, check_positive("noise_mm", noise_mm, "mm", allow_zero=True)


def tradeoff(
    observer: ObserverName,
    Ts: float = 0.01,
    noise_mm: float = 2.0,
    wo_values: Sequence[float] | F64 | None = None,
    params: RobotParams | None = None,
) -> TradeOff:
    """Margins and noise of ``observer`` over ``wo_values`` (default :data:`WO_GRID`)."""
    name, Ts, noise_mm = _check_common(observer, Ts, noise_mm)
    wo = np.asarray(WO_GRID if wo_values is None else wo_values, dtype=float).ravel()
    if wo.size < 2 or np.any(np.diff(wo) <= 0):
        raise ParameterError(f"`wo_values` must be at least two increasing rad/s values, got {wo}")
    for w in wo:
        check_wo(w)
    rows = np.array([_point(name, float(w), Ts, noise_mm, params) for w in wo], dtype=float)
    gains = np.array([pd_gains(float(w)) for w in wo])
    return TradeOff(
        observer=name,
        Ts=Ts,
        noise_mm=noise_mm,
        wo=wo,
        kp=gains[:, 0],
        kd=gains[:, 1],
        stable=rows[:, 0] > 0.5,
        delay_margin_s=rows[:, 1],
        phase_margin_deg=rows[:, 2],
        disk_margin=rows[:, 3],
        noise_std_N=rows[:, 4],
    )


def _slack(name: str, bound: float, value: float) -> float:
    """Relative slack of one constraint (>= 0: met)."""
    if not math.isfinite(value):
        return -math.inf
    return (value - bound) / bound if name.startswith("min_") else (bound - value) / bound


def _slacks(cons: Constraints, stable: bool, values: dict[str, float]) -> dict[str, float]:
    out = {"stability": 0.0 if stable else -math.inf}
    for name, bound in cons.active().items():
        out[name] = _slack(name, bound, values[name]) if stable else -math.inf
    return out


def _values(t: TradeOff, i: int) -> dict[str, float]:
    return {k: float(t.value(k)[i]) for k in CONSTRAINTS}


def _values_at(
    observer: str, wo: float, Ts: float, noise_mm: float, params: RobotParams | None
) -> tuple[bool, dict[str, float]]:
    stable, dm, pm, _dk, nf = _point(observer, wo, Ts, noise_mm, params)
    return stable, {"min_delay_margin_s": dm, "min_phase_margin_deg": pm, "max_noise_std_N": nf}


def _closest(t: TradeOff, cons: Constraints, names: Sequence[str]) -> tuple[int, float]:
    """The sweep index with the largest smallest slack over ``names`` (stable points only)."""
    best_i, best = -1, -math.inf
    for i in np.nonzero(t.stable)[0]:
        s = _slacks(cons, True, _values(t, int(i)))
        worst = min((s[n] for n in names), default=0.0)
        if worst > best:
            best_i, best = int(i), worst
    return best_i, best


def _no_choice(t: TradeOff, cons: Constraints) -> TuningError:
    """The error when no wo of the sweep meets ``cons``: the binding constraint and by how much.

    A constraint that no wo meets alone binds first (the one missed by the most, relatively);
    otherwise the constraints conflict, and the one missed at the closest choice (the wo with the
    largest smallest relative slack) binds.
    """
    lo, hi = f"{t.wo[0]:g}", f"{t.wo[-1]:g}"
    if not np.any(t.stable):
        return TuningError(
            f"no wo in [{lo}, {hi}] rad/s gives a stable loop for {t.observer.upper()} at `Ts` = "
            f"{t.Ts:g} s with the PD rule kp = 32 (wo/5)^2, kd = 5.02 (wo/5): lower `--ts`",
            "stability",
            math.inf,
            math.nan,
        )
    active = cons.active()
    alone = {n: _closest(t, cons, [n]) for n in active}
    infeasible = {n: v for n, v in alone.items() if v[1] < 0}
    if infeasible:
        name = min(infeasible, key=lambda n: infeasible[n][1])
        i = infeasible[name][0]
        how = "no wo meets it even alone"
    else:
        i, _ = _closest(t, cons, list(active))
        s = _slacks(cons, True, _values(t, i))
        name = min((n for n in active), key=s.__getitem__)
        how = "each constraint alone can be met, but not together; this is the closest choice"
    bound, value = active[name], _values(t, i)[name]
    flag, unit = CONSTRAINTS[name]
    short = abs(value - bound)
    return TuningError(
        f"no wo in [{lo}, {hi}] rad/s meets the constraints for {t.observer.upper()} at `Ts` = "
        f"{t.Ts:g} s, {t.noise_mm:g} mm: `{flag}` {bound:g} {unit} binds ({how}): at wo = "
        f"{t.wo[i]:.3g} rad/s it is {value:.4g} {unit}, {short:.3g} {unit} short; relax `{flag}` "
        "by at least that, or change `--ts` / `--noise-mm`",
        name,
        short,
        float(t.wo[i]),
    )


def _refine(
    t: TradeOff, cons: Constraints, i: int, params: RobotParams | None
) -> tuple[float, str]:
    """Bisect (in log wo) between the feasible grid point i and the infeasible i + 1."""
    lo, hi = float(t.wo[i]), float(t.wo[i + 1])

    def slacks(w: float) -> dict[str, float]:
        stable, vals = _values_at(t.observer, w, t.Ts, t.noise_mm, params)
        return _slacks(cons, stable, vals)

    s_hi = slacks(hi)
    while hi / lo - 1.0 > 1e-3:
        mid = math.sqrt(lo * hi)
        s_mid = slacks(mid)
        if min(s_mid.values()) >= 0:
            lo = mid
        else:
            hi, s_hi = mid, s_mid
    return lo, min(s_hi, key=s_hi.__getitem__)


def _tracking(
    observer: str, wo: float, Ts: float, noise_mm: float, params: RobotParams | None
) -> dict[str, float]:
    """The circle on the realistic robot with this noise and design (omr_freq.sim)."""
    from omr_freq.controllers.pd import LPD
    from omr_freq.models.actuation import Actuators
    from omr_freq.sim.solver import solve
    from omr_freq.sim.spec import Loop, Sampling
    from omr_freq.studies.ren2020.scenarios import scenario
    from omr_freq.studies.ren2020.sensitivity import REALISTIC

    sc = scenario("circle")
    nominal = params or RobotParams()
    sensors = replace(
        REALISTIC.sensors,
        sigma_xy_mm=noise_mm,
        sigma_theta_mrad=noise_mm / 0.25,
        cutoff_rad_s=VELOCITY_CUTOFF,
    )
    obs = replace(sc.observer(observer, nominal), wo=wo)  # type: ignore[arg-type]
    duration = round(sc.duration / Ts) * Ts
    loop = Loop(
        observer=obs,
        controller=LPD(*pd_gains(wo)),
        reference=sc.reference,
        duration=duration,
        q0=sc.q0,
        q_dot0=sc.q_dot0,
        plant=REALISTIC.mismatch.apply(nominal),
        friction=REALISTIC.friction,
        actuation="voltage",
        actuators=Actuators(u_limit_v=REALISTIC.u_limit_v),
        sampling=Sampling(Ts=Ts, design="current", sensors=sensors, seed=REALISTIC.seed),
    )
    r = solve(loop)
    out = {k: float(v) for k, v in r.tracking_indices().items()}
    transient = np.asarray(r.t) <= 10.0 / wo
    out["peak_estimation_error_N"] = float(np.max(np.abs(np.asarray(r.e_f)[transient, 0])))
    out["saturation_fraction"] = float(np.max(r.saturation_fraction))
    return out


def tune(
    observer: ObserverName,
    Ts: float = 0.01,
    noise_mm: float = 2.0,
    constraints: Constraints | None = None,
    *,
    wo_values: Sequence[float] | F64 | None = None,
    params: RobotParams | None = None,
    simulate: bool = True,
) -> TuningResult:
    """The largest wo that meets ``constraints`` (see the module notes).

    Parameters
    ----------
    observer
        ``"teso"``, ``"reso"`` or ``"seso"``.
    Ts
        Sample time in s (below pi/30 s: the velocity differentiator must lie below Nyquist).
    noise_mm
        Std of the white position noise in mm (OptiTrack: 2).
    constraints
        What the choice must meet (default none: the loop's stability alone).
    wo_values
        The sweep (default :data:`WO_GRID`, 0.5 to 80 rad/s).
    params
        The nominal robot.
    simulate
        Run the circle at the choice for the tracking and peaking figures.

    Raises
    ------
    TuningError
        No wo of the sweep meets the constraints (the message names the binding one and by how
        much it is missed).
    """
    cons = Constraints() if constraints is None else constraints
    if not isinstance(cons, Constraints):
        raise ParameterError(f"`constraints` must be a Constraints, got {cons!r}")
    t = tradeoff(observer, Ts, noise_mm, wo_values, params)
    ok = [
        i
        for i in range(t.wo.size)
        if min(_slacks(cons, bool(t.stable[i]), _values(t, i)).values()) >= 0
    ]
    if not ok:
        raise _no_choice(t, cons)
    i = max(ok)
    if i == t.wo.size - 1:
        wo, binding = float(t.wo[i]), "grid"
    else:
        wo, binding = _refine(t, cons, i, params)
    kp, kd = pd_gains(wo)
    nf = observer_noise_std(t.observer, wo, t.Ts, t.noise_mm, params)
    tracking = _tracking(t.observer, wo, t.Ts, t.noise_mm, params) if simulate else {}
    return TuningResult(
        observer=t.observer,
        wo=wo,
        kp=kp,
        kd=kd,
        Ts=t.Ts,
        noise_mm=t.noise_mm,
        constraints=cons,
        binding=binding,
        margins=_margins_at(t.observer, wo, t.Ts, params),
        noise_std_N=nf,
        tracking=tracking,
        tradeoff=t,
    )
