"""Loop margins: how much gain, phase, delay and sampling a design tolerates.

The observer's Bode plot does not decide whether a robot runs; the loop does. Per channel the loop
is broken at the plant input (the generalized force tau_j the plant receives):

* the plant is the nominal robot linearized at rest (theta = theta' = 0), where the channels
  decouple: M_j q'' + C_jj q' = tau with C_jj the damping of C(0) in Eq. (1);
* the controller is the control law (8)-(11) with constant gains, the PD on the measured posture
  and velocity (or the velocity from the realistic robot's differentiator), plus F^;
* the observer is fed the commanded force (the controller's own output), so its internal loop stays
  closed when the plant input is cut.

Continuous by default (the realization of :func:`omr_freq.lti.observer_ss`); with ``Ts`` the
sampled loop of :func:`omr_freq.sampled.sampled_loop_stability` (ZOH plant, discrete observer,
transport delay of whole samples), broken at the held force. The loop transfer function L follows
the negative-feedback convention: the closed loop's characteristic equation is 1 + L = 0.

:class:`LoopMargins` holds every gain crossover with its phase margin, every phase crossover with
its gain margin (a loop with integral action on a plant with an integrator can have a lower gain
margin, below 0 dB), the delay margin min_i PM_i / w_ci, the balanced disk margin
(``control.disk_margins``, skew 0) and the peaks of S = 1/(1 + L) and T = L/(1 + L). An unstable
closed loop carries ``stable=False`` and no margin numbers: margins of an unstable loop mean
nothing.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import scipy.optimize
from numpy.typing import ArrayLike, NDArray

from omr_freq.controllers.pd import LPD, LPD_EXPERIMENT
from omr_freq.errors import ParameterError, check_choice
from omr_freq.models.actuation import Actuators, Sensors, check_delay_samples
from omr_freq.models.arm import ARM_CHANNELS, ArmParams
from omr_freq.models.robot import coriolis_matrix
from omr_freq.observers.discrete import DESIGNS, Design, check_Ts, freqresp_z
from omr_freq.params import CHANNELS, OBSERVERS, Channel, ObserverName, RobotParams, check_wo
from omr_freq.symbolic.derivation import measures_position
from omr_freq.symbolic.lti import observer_matrices

if TYPE_CHECKING:
    import control as ct

__all__ = [
    "KD_TRACKING",
    "KP_TRACKING",
    "LoopMargins",
    "check_gains",
    "loop_margins",
    "loop_transfer",
    "margins_table",
]

F64 = NDArray[np.float64]
C128 = NDArray[np.complex128]

#: The tracking scenarios' PD gains (circle and square, Sec. 5 reading): kp in 1/s^2, kd in 1/s.
KP_TRACKING: float = LPD_EXPERIMENT.Kp
KD_TRACKING: float = LPD_EXPERIMENT.Kd

_PER_DECADE = 400  # grid density of the crossing search (refined by root finding)
_W_LO = 1e-4  # rad/s, low end of the search grid


def check_gains(kp: object, kd: object) -> tuple[float, float]:
    """Validate PD gains (finite numbers; the loop's stability decides the rest)."""
    lpd = LPD(kp, kd)  # type: ignore[arg-type]
    return lpd.Kp, lpd.Kd


# --- the loop broken at the plant input ----------------------------------------------------


def _damping(params: RobotParams | ArmParams, channel: Channel) -> float:
    """C_jj of Eq. (1) at rest (theta' = 0): the channel's viscous damping; for the arm's joint
    its viscous friction b_j (the nominal per-joint model M_j q_j'' + b_j q_j' = tau_j - F_j)."""
    if isinstance(params, ArmParams):
        return float(params.b1 if channel == "q1" else params.b2)
    j = CHANNELS.index(channel)
    return float(coriolis_matrix(params, 0.0)[j, j])


def _continuous_break(
    observer: ObserverName,
    wo: float,
    kp: float,
    kd: float,
    params: RobotParams,
    channel: Channel,
    sensors: Sensors | None,
) -> tuple[F64, F64, F64]:
    """(A_open, b, c) of the continuous loop: x' = A_open x + b u_p, tau = c x, A_cl = A_open + b c.

    States [q, q', observer realization, velocity-filter states (if any)].
    """
    Ao, Bo, Co, Do = observer_matrices(observer, wo, params, channel)
    M = params.M_channel(channel)
    c_jj = _damping(params, channel)
    no = Ao.shape[0]
    filt = None
    if sensors is not None and sensors.velocity == "filtered":
        f = sensors.continuous_filter()
        filt = tuple(np.asarray(m, dtype=float) for m in (f.A, f.B, f.C, f.D))
    nf = 0 if filt is None else filt[0].shape[0]
    n = 2 + no + nf
    eye = np.eye(n)
    q, v, Z = eye[0], eye[1], eye[2 : 2 + no]
    v_m = v if filt is None else filt[2][0] @ eye[2 + no :] + filt[3][0, 0] * q
    y = q if measures_position(observer) else v_m
    # tau = -M (kp q + kd v_m) + C_o z + D_y y + D_tau tau, solved for tau.
    tau = (-M * (kp * q + kd * v_m) + Co[0] @ Z + Do[0, 0] * y) / (1.0 - Do[0, 1])
    A = np.zeros((n, n))
    A[0] = v
    A[1] = -c_jj / M * v
    A[2 : 2 + no] = Ao @ Z + np.outer(Bo[:, 0], y) + np.outer(Bo[:, 1], tau)
    if filt is not None:
        A[2 + no :] = filt[0] @ eye[2 + no :] + np.outer(filt[1][:, 0], q)
    b = np.zeros(n)
    b[1] = 1.0 / M
    return A, b, tau


def _sampled_break(
    observer: ObserverName,
    wo: float,
    kp: float,
    kd: float,
    params: RobotParams,
    channel: Channel,
    Ts: float,
    design: Design,
    delay_samples: int,
    sensors: Sensors | None,
) -> tuple[F64, F64, F64]:
    """(A_open, b, c) of the sampled loop, from :func:`omr_freq.sampled.sampled_loop_stability`."""
    from omr_freq.observers.continuous import Observer
    from omr_freq.sim.sampled import sampled_loop_stability

    stab = sampled_loop_stability(
        Observer(observer, wo, params=params, channels=(channel,)),
        LPD(kp, kd),
        Ts,
        design=design,
        sensors=sensors,
        actuators=Actuators(delay_samples=delay_samples),
    )
    ch = stab.channels[0]
    b, c = np.asarray(ch.loop_input), np.asarray(ch.loop_output)
    return np.asarray(ch.A) - np.outer(b, c), b, c


def loop_transfer(
    observer: ObserverName,
    wo: float = 5.0,
    kp: float = KP_TRACKING,
    kd: float = KD_TRACKING,
    *,
    params: RobotParams | None = None,
    channel: Channel = "x",
    Ts: float | None = None,
    design: Design = "current",
    delay_samples: int = 0,
    sensors: Sensors | None = None,
) -> ct.StateSpace:
    """The loop transfer function L of one channel, broken at the plant input.

    Parameters
    ----------
    observer
        ``"teso"``, ``"reso"`` or ``"seso"``.
    wo
        Observer bandwidth in rad/s.
    kp, kd
        PD gains in 1/s^2 and 1/s (default: the tracking scenarios' 32 and 5.02).
    params, channel
        Nominal robot and channel; or the arm (an ArmParams) and one of its joints ``"q1"``,
        ``"q2"`` (continuous, M_j the nominal diagonal inertia, damping b_j).
    Ts
        None: the continuous loop; a sample time in s: the sampled loop.
    design
        Discrete observer of the sampled loop (:data:`omr_freq.discrete.DESIGNS`).
    delay_samples
        Transport (computation) delay of the sampled loop in whole samples.
    sensors
        None (or a :class:`~omr_freq.actuation.Sensors` with ``velocity="measured"``): the PD and
        RESO/SESO use the velocity itself; ``velocity="filtered"``: the differentiator of the
        realistic robot forms it from the position. Noise plays no part here.

    Returns
    -------
    control.StateSpace
        SISO, input ``u_p`` (the force entering the plant), output ``-tau`` (the force the
        controller would apply, negated); ``dt = Ts`` for the sampled loop.
    """
    import control as ct

    A, b, c = _loop_break(observer, wo, kp, kd, params, channel, Ts, design, delay_samples, sensors)
    dt = 0 if Ts is None else Ts
    return ct.ss(
        A,
        b[:, None],
        -c[None, :],
        [[0.0]],
        dt=dt,
        name=f"L_{observer}_{channel}",
        inputs="u_p",
        outputs="minus_tau",
    )


def _loop_break(
    observer: object,
    wo: object,
    kp: object,
    kd: object,
    params: RobotParams | None,
    channel: object,
    Ts: object,
    design: object,
    delay_samples: object,
    sensors: Sensors | None,
) -> tuple[F64, F64, F64]:
    name: ObserverName = check_choice("observer", observer, OBSERVERS, ignore_case=True)  # type: ignore[assignment]
    arm = isinstance(params, ArmParams)
    ch: Channel = check_choice("channel", channel, ARM_CHANNELS if arm else CHANNELS)  # type: ignore[assignment]
    wo_f = check_wo(wo)
    kp_f, kd_f = check_gains(kp, kd)
    p = RobotParams() if params is None else params
    if not isinstance(p, RobotParams | ArmParams):
        raise ParameterError(
            f"`params` must be a RobotParams (or an ArmParams: a joint of the arm), got {params!r}"
        )
    if arm and (Ts is not None or sensors is not None):
        raise ParameterError(
            "a joint of the arm has the continuous loop with measured velocity only: give "
            "`Ts=None` and `sensors=None`"
        )
    if sensors is not None and not isinstance(sensors, Sensors):
        raise ParameterError(f"`sensors` must be a Sensors or None, got {sensors!r}")
    d = check_delay_samples(delay_samples)
    if Ts is None:
        if d:
            raise ParameterError(
                "`delay_samples` needs the sampled loop: give `Ts` (the continuous loop has no "
                "sample to delay by)"
            )
        return _continuous_break(name, wo_f, kp_f, kd_f, p, ch, sensors)
    design_s: Design = check_choice("design", design, DESIGNS, ignore_case=True)  # type: ignore[assignment]
    return _sampled_break(name, wo_f, kp_f, kd_f, p, ch, check_Ts(Ts), design_s, d, sensors)


# --- frequency response and crossings -------------------------------------------------------


def _response(L: ct.StateSpace, omega: F64) -> C128:
    """L(j omega) (continuous) or L(exp(j omega Ts)) (discrete) by batched linear solves."""
    if L.isdtime(strict=True):
        return freqresp_z(L, omega)[:, 0, 0]
    A, B, C, D = (np.asarray(m, dtype=float) for m in (L.A, L.B, L.C, L.D))
    n = A.shape[0]
    s = 1j * np.asarray(omega, dtype=float)
    X = np.linalg.solve(s[:, None, None] * np.eye(n) - A, np.broadcast_to(B, (s.size, *B.shape)))
    return (C @ X + D)[:, 0, 0]


def _grid(L: ct.StateSpace) -> F64:
    if L.isdtime(strict=True):
        hi = math.pi / float(L.dt) * (1.0 - 1e-9)
    else:
        hi = 1e5
    n = int(_PER_DECADE * math.log10(hi / _W_LO)) + 2
    return np.logspace(math.log10(_W_LO), math.log10(hi), n)


def _roots(f: Callable[[float], float], w: F64, vals: F64, keep: Callable[[float], bool]) -> F64:
    """Every sign change of ``vals`` on the grid ``w``, refined by brentq; ``keep`` filters."""
    out = []
    for i in np.nonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)[0]:
        r = float(scipy.optimize.brentq(f, w[i], w[i + 1], xtol=1e-14, rtol=1e-13))
        if keep(r):
            out.append(r)
    return np.array(out)


def _peak(g: Callable[[C128], F64], L: ct.StateSpace, w: F64, Lw: C128) -> tuple[float, float]:
    """max over omega of g(L(omega)) as (value, omega): the grid's largest value, refined by a
    bounded scalar search between its neighbours."""
    vals = g(Lw)
    i = int(np.argmax(vals))
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    if hi <= lo or i in (0, w.size - 1):
        return float(vals[i]), float(w[i])
    res = scipy.optimize.minimize_scalar(
        lambda x: -float(g(_response(L, np.array([math.exp(x)])))[0]),
        bounds=(math.log(lo), math.log(hi)),
        method="bounded",
        options={"xatol": 1e-10},
    )
    best = -float(res.fun)
    if best >= vals[i]:
        return best, float(math.exp(res.x))
    return float(vals[i]), float(w[i])


# --- the result -------------------------------------------------------------------------------


def _none_or_float(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


@dataclass(frozen=True)
class LoopMargins:
    """The margins of one observer's loop in one channel.

    Attributes
    ----------
    observer, channel, wo, kp, kd
        The design: observer, channel, bandwidth (rad/s) and PD gains (1/s^2, 1/s).
    Ts, design, delay_samples
        None, None, 0 for the continuous loop; else the sample time (s), the discrete observer
        and the transport delay (samples) of the sampled loop.
    velocity_filter_rad_s
        Cut-off of the velocity differentiator in the loop, or None (velocity measured).
    stable
        The closed loop's poles are all in the open left half plane (inside the unit circle).
    stability_abscissa
        Largest real part of a closed-loop pole in 1/s (continuous) or largest |pole| (sampled).
    crossovers_rad_s, phase_margins_deg
        Every gain crossover |L| = 1 and the phase margin 180 deg + arg L there, in (-180, 180].
    crossover_rad_s, phase_margin_deg
        The crossover with the smallest phase margin, and that margin.
    phase_crossovers_rad_s, gain_margins_db
        Every phase crossover (arg L = -180 deg) and the gain margin -20 log10 |L| there:
        positive where the gain may rise by that much, negative where it may fall by that much
        (a lower gain margin). The Nyquist frequency of a sampled loop is included when L is a
        negative real number there.
    delay_margin_s
        The smallest extra delay that destabilizes the loop: min_i (PM_i mod 360 deg) / w_ci, in
        s (for the sampled loop, in s of the delay e^(-s tau) on top of its own; whole samples
        below that keep it stable).
    disk_margin, disk_gain_margin_db, disk_phase_margin_deg
        Balanced disk margin alpha (skew 0, ``control.disk_margins``) and the simultaneous gain
        and phase variations it guarantees.
    sensitivity_peak, sensitivity_peak_rad_s
        max |S| = max 1/|1 + L| (1/distance of the Nyquist curve from -1) and where.
    complementary_sensitivity_peak, complementary_sensitivity_peak_rad_s
        max |T| = max |L/(1 + L)| and where.
    loop
        L as a python-control ``StateSpace``.

    Every margin is None (an empty tuple for the lists) when ``stable`` is False; a margin with
    no crossing to define it (|L| never 1) is inf.
    """

    observer: str
    channel: str
    wo: float
    kp: float
    kd: float
    Ts: float | None
    design: str | None
    delay_samples: int
    velocity_filter_rad_s: float | None
    stable: bool
    stability_abscissa: float
    crossovers_rad_s: tuple[float, ...] = ()
    phase_margins_deg: tuple[float, ...] = ()
    crossover_rad_s: float | None = None
    phase_margin_deg: float | None = None
    phase_crossovers_rad_s: tuple[float, ...] = ()
    gain_margins_db: tuple[float, ...] = ()
    delay_margin_s: float | None = None
    disk_margin: float | None = None
    disk_gain_margin_db: float | None = None
    disk_phase_margin_deg: float | None = None
    sensitivity_peak: float | None = None
    sensitivity_peak_rad_s: float | None = None
    complementary_sensitivity_peak: float | None = None
    complementary_sensitivity_peak_rad_s: float | None = None
    loop: ct.StateSpace | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_choice("observer", self.observer, OBSERVERS)
        check_choice("channel", self.channel, CHANNELS + ARM_CHANNELS)
        if not self.stable:
            numbers = (
                self.crossover_rad_s,
                self.phase_margin_deg,
                self.delay_margin_s,
                self.disk_margin,
                self.sensitivity_peak,
            )
            if any(v is not None for v in numbers) or self.gain_margins_db:
                raise ParameterError("an unstable loop carries no margin numbers")
        if len(self.crossovers_rad_s) != len(self.phase_margins_deg):
            raise ParameterError("`crossovers_rad_s` and `phase_margins_deg` must pair up")
        if len(self.phase_crossovers_rad_s) != len(self.gain_margins_db):
            raise ParameterError("`phase_crossovers_rad_s` and `gain_margins_db` must pair up")

    @property
    def sampled(self) -> bool:
        """True for the sampled loop."""
        return self.Ts is not None

    @property
    def delay_margin_samples(self) -> float | None:
        """The delay margin in samples of ``Ts`` (sampled loop only)."""
        if self.Ts is None or self.delay_margin_s is None:
            return None
        return self.delay_margin_s / self.Ts

    def response(self, omega: ArrayLike) -> C128:
        """L at ``omega`` (rad/s; below Nyquist for the sampled loop)."""
        if self.loop is None:
            raise ParameterError("this LoopMargins carries no loop")
        return _response(self.loop, np.atleast_1d(np.asarray(omega, dtype=float)))

    def sensitivities(self, omega: ArrayLike) -> tuple[C128, C128]:
        """S = 1/(1 + L) and T = L/(1 + L) at ``omega``."""
        Lw = self.response(omega)
        return 1.0 / (1.0 + Lw), Lw / (1.0 + Lw)

    def to_dict(self) -> dict[str, object]:
        """The JSON record of ``omr-freq margins --json`` (null for a missing or infinite
        number; an unstable loop has only ``stable: false``)."""
        out: dict[str, object] = {
            "observer": self.observer,
            "channel": self.channel,
            "crossover_rad_s": _none_or_float(self.crossover_rad_s),
            "phase_margin_deg": _none_or_float(self.phase_margin_deg),
            "gain_margins_db": [float(g) for g in self.gain_margins_db],
            "delay_margin_s": _none_or_float(self.delay_margin_s),
            "disk_margin": _none_or_float(self.disk_margin),
            "stable": bool(self.stable),
            "sensitivity_peak": _none_or_float(self.sensitivity_peak),
            "complementary_sensitivity_peak": _none_or_float(self.complementary_sensitivity_peak),
        }
        if not self.stable:
            out["gain_margins_db"] = None
        return out


def _closed_loop_abscissa(L: ct.StateSpace) -> tuple[bool, float]:
    A, B, C = (np.asarray(m, dtype=float) for m in (L.A, L.B, L.C))
    poles = np.linalg.eigvals(A - B @ C)  # u = -L u: A + b c with C = -c
    if L.isdtime(strict=True):
        rho = float(np.max(np.abs(poles)))
        return rho < 1.0, rho
    a = float(np.max(poles.real))
    return a < 0.0, a


def _crossings(L: ct.StateSpace, w: F64, Lw: C128) -> dict[str, tuple[float, ...]]:
    """Gain crossovers with their phase margins; phase crossovers with their gain margins."""

    def log_mag(x: float) -> float:
        return float(np.log(np.abs(_response(L, np.array([x])))[0]))

    def neg_angle(x: float) -> float:
        return float(np.angle(-_response(L, np.array([x])))[0])

    wc = _roots(log_mag, w, np.log(np.abs(Lw)), lambda _x: True)
    ang = np.angle(-Lw)
    # arg(-L) jumps by 2 pi where L crosses the positive real axis: keep the roots near -1 side.
    wp = _roots(neg_angle, w, ang, lambda x: abs(neg_angle(x)) < 1e-6)
    if L.isdtime(strict=True):
        ny = complex(_response(L, np.array([math.pi / float(L.dt)]))[0])
        if ny.real < 0 and abs(ny.imag) <= 1e-9 * abs(ny) and (wp.size == 0 or wp[-1] < w[-1]):
            wp = np.append(wp, math.pi / float(L.dt))
    Lc = _response(L, wc) if wc.size else np.zeros(0, complex)
    pm = np.degrees(np.angle(-Lc)) if wc.size else np.zeros(0)
    Lp = _response(L, wp) if wp.size else np.zeros(0, complex)
    gm = -20.0 * np.log10(np.abs(Lp)) if wp.size else np.zeros(0)
    return {
        "crossovers": tuple(float(x) for x in wc),
        "pm": tuple(float(x) for x in pm),
        "phase_crossovers": tuple(float(x) for x in wp),
        "gm": tuple(float(x) for x in gm),
    }


def _disk(alpha: float) -> tuple[float, float, float]:
    """(alpha, disk gain margin in dB, disk phase margin in deg) of a balanced disk: the loop
    tolerates every simultaneous gain factor in [g_min, 1/g_min] and phase within the margin,
    g_min = (1 - alpha/2) / (1 + alpha/2)."""
    if alpha >= 2.0:
        return alpha, math.inf, 90.0
    g_min = (1.0 - alpha / 2.0) / (1.0 + alpha / 2.0)
    g_max = 1.0 / g_min
    dgm = 20.0 * math.log10(g_max)
    dpm = math.degrees(math.acos(min(1.0, (1.0 + g_min * g_max) / (g_min + g_max))))
    return alpha, dgm, dpm


def _margins_of(L: ct.StateSpace) -> dict[str, object]:
    w = _grid(L)
    Lw = _response(L, w)
    cr = _crossings(L, w, Lw)
    pm = np.array(cr["pm"])
    wc = np.array(cr["crossovers"])
    if wc.size:
        k = int(np.argmin(pm))
        dm = float(np.min(np.mod(np.radians(pm), 2 * math.pi) / wc))
        crossover, phase_margin = float(wc[k]), float(pm[k])
    else:
        dm, crossover, phase_margin = math.inf, None, math.inf
    # Balanced disk margin (skew 0): alpha = 1 / max |S - 1/2|, refined between grid points
    # (control.disk_margins evaluates the same on a grid, point by point; the tests compare).
    st_peak, _ = _peak(lambda v: np.abs(1.0 / (1.0 + v) - 0.5), L, w, Lw)
    dmargin, dgm, dpm = _disk(1.0 / st_peak)
    s_peak, s_w = _peak(lambda v: np.abs(1.0 / (1.0 + v)), L, w, Lw)
    t_peak, t_w = _peak(lambda v: np.abs(v / (1.0 + v)), L, w, Lw)
    return {
        "crossovers_rad_s": cr["crossovers"],
        "phase_margins_deg": cr["pm"],
        "crossover_rad_s": crossover,
        "phase_margin_deg": phase_margin,
        "phase_crossovers_rad_s": cr["phase_crossovers"],
        "gain_margins_db": cr["gm"],
        "delay_margin_s": dm,
        "disk_margin": float(dmargin),
        "disk_gain_margin_db": float(dgm),
        "disk_phase_margin_deg": float(dpm),
        "sensitivity_peak": s_peak,
        "sensitivity_peak_rad_s": s_w,
        "complementary_sensitivity_peak": t_peak,
        "complementary_sensitivity_peak_rad_s": t_w,
    }


def loop_margins(
    observer: ObserverName,
    wo: float = 5.0,
    kp: float = KP_TRACKING,
    kd: float = KD_TRACKING,
    *,
    params: RobotParams | None = None,
    channel: Channel = "x",
    Ts: float | None = None,
    design: Design = "current",
    delay_samples: int = 0,
    sensors: Sensors | None = None,
) -> LoopMargins:
    """The margins of one channel's loop (arguments as for :func:`loop_transfer`).

    Returns
    -------
    LoopMargins
        With ``stable=False`` and no margin numbers when the closed loop is unstable.
    """
    L = loop_transfer(
        observer,
        wo,
        kp,
        kd,
        params=params,
        channel=channel,
        Ts=Ts,
        design=design,
        delay_samples=delay_samples,
        sensors=sensors,
    )
    stable, abscissa = _closed_loop_abscissa(L)
    filt = sensors.cutoff_rad_s if sensors is not None and sensors.velocity == "filtered" else None
    common = {
        "observer": observer,
        "channel": channel,
        "wo": float(wo),
        "kp": float(kp),
        "kd": float(kd),
        "Ts": None if Ts is None else float(Ts),
        "design": None if Ts is None else design,
        "delay_samples": int(delay_samples),
        "velocity_filter_rad_s": filt,
        "stable": stable,
        "stability_abscissa": abscissa,
        "loop": L,
    }
    if not stable:
        return LoopMargins(**common)  # type: ignore[arg-type]
    return LoopMargins(**common, **_margins_of(L))  # type: ignore[arg-type]


def margins_table(
    observers: Sequence[ObserverName] = OBSERVERS,
    channels: Sequence[Channel] = CHANNELS,
    wo: float = 5.0,
    kp: float = KP_TRACKING,
    kd: float = KD_TRACKING,
    **kwargs: object,
) -> tuple[LoopMargins, ...]:
    """:func:`loop_margins` for every observer and channel, observer-major (``kwargs`` as there)."""
    return tuple(
        loop_margins(o, wo, kp, kd, channel=c, **kwargs)  # type: ignore[arg-type]
        for o in observers
        for c in channels
    )
