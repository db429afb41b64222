"""The noise trade-off the paper names but does not quantify: how much measurement noise each
observer passes to F^ and to the control force, and what each one's phase lag, bandwidth and rise
time are when all three pass the same noise.

Noise model (:class:`SensorModel`): white measurement noise sampled at Ts, i.e. a discrete white
sequence of standard deviation sigma held over each sample (equivalently, to the extent the
discrete system sees it, band-limited white noise of two-sided PSD sigma^2 Ts up to Nyquist;
:func:`bandlimited_std` evaluates that reading for comparison). Two sensor kinds:

* ``"position_only"``: one position sensor (OptiTrack, about 2 mm) and the velocity formed from it,
  as in the paper's experiment. With ``velocity_filter_rad_s`` set, the velocity comes from the
  realistic robot's differentiator, :class:`omr_freq.actuation.Sensors` (H(s) = s wf^2 /
  (s^2 + 2 zeta wf s + wf^2), Tustin or ZOH): one definition of the filtered velocity for the noise
  claims and the sampled robot (:meth:`SensorModel.from_sensors` maps a ``Sensors`` onto this
  model). Without it, the unfiltered backward difference (1 - z^-1)/Ts, a bound on what an
  implementation without a filter would see. RESO and SESO then see differentiated position noise;
  all three observers see the same physical sensor: the meaningful comparison.
* ``"velocity_sensor"``: the posture is measured with noise n_q (sigma_q_m, in m) and the
  velocity with its own, independent noise n_v (sigma_v_m_s, in m/s). TESO is driven by q + n_q,
  RESO and SESO by q' + n_v. The paper's robot has no velocity sensor: this is a variant.

Control force (per channel, qd = 0, disturbance F = 0 so only noise remains): the LPD law with
disturbance compensation, tau = M (-Kp q_m - Kd v_m) + F^, with q_m, v_m the measured signals of
the sensor case (the PD terms are fed by the noisy measurements, Sec. 3.2). The noise reaches tau
three ways: -M Kp n_q, -M Kd (velocity noise), and through F^; and tau itself goes back through the
plant into the measurements and, for an observer that is not exactly unbiased, through the
observer's tau input. :func:`noise_loop` keeps all of it: it closes the loop exactly (plant sampled
by ZOH, no approximation at the samples) and solves the algebraic loop of a Tustin observer. For a
continuous or directly designed discrete observer fed by the sampled measurement the loop does not
change F^'s noise (the observer's tau path cancels the plant's), which the tests check.

Standard deviations are analytic: the discrete H2 norm from the discrete Lyapunov equation
(:func:`output_std`). A continuous H2 norm would not do: SESO's y -> F^ has the direct feedthrough
-M wo, so continuous white noise gives it infinite variance (:func:`h2_norm` returns inf); the
sample time is what makes the number finite.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal, get_args

import control as ct
import numpy as np
import scipy.integrate
import scipy.linalg
import scipy.optimize
from numpy.typing import ArrayLike, NDArray

from omr_freq.analysis.frequency import bandwidth_3db, phase_deg, step_metrics
from omr_freq.errors import ParameterError, check_choice, check_positive
from omr_freq.models.actuation import FILTER_METHODS, FilterMethod, Sensors
from omr_freq.observers.discrete import (
    DESIGNS,
    Design,
    channel_plant,
    check_Ts,
    discrete_disturbance_response,
    discrete_observer,
)
from omr_freq.params import CHANNELS, OBSERVERS, Channel, ObserverName, RobotParams, check_wo
from omr_freq.symbolic.derivation import derive
from omr_freq.symbolic.lti import disturbance_tf, measurement_tf, observer_ss

__all__ = [
    "CRITERIA",
    "SENSOR_KINDS",
    "Criterion",
    "EqualNoiseComparison",
    "NoiseStd",
    "SensorKind",
    "SensorModel",
    "UnstableSystemError",
    "bandlimited_std",
    "equal_noise_comparison",
    "equal_noise_wo",
    "h2_norm",
    "noise_loop",
    "noise_std",
    "output_std",
    "velocity_filter",
]

F64 = NDArray[np.float64]

SensorKind = Literal["velocity_sensor", "position_only"]
SENSOR_KINDS: tuple[SensorKind, ...] = get_args(SensorKind)
Criterion = Literal["F_hat", "tau"]
CRITERIA: tuple[Criterion, ...] = get_args(Criterion)

#: LPD gains of the paper's simulations (Sec. 4.2 reading: critically damped at 9 rad/s).
KP_DEFAULT = 81.0
KD_DEFAULT = 18.0


@dataclass(frozen=True)
class SensorModel:
    """Measurement noise of one channel.

    Attributes
    ----------
    kind
        ``"velocity_sensor"`` (position and velocity measured, independent white noises) or
        ``"position_only"`` (velocity formed from the measured position).
    sigma_q_m
        Standard deviation of the position noise in m (OptiTrack: 2 mm).
    sigma_v_m_s
        Standard deviation of the velocity noise in m/s; used by ``"velocity_sensor"`` only. The
        default 0.01 m/s is an assumption (the paper gives no velocity sensor); RESO against SESO
        does not depend on it, TESO against the other two does.
    velocity_filter_rad_s
        ``"position_only"``: cut-off wf in rad/s of the differentiator of
        :class:`omr_freq.actuation.Sensors` that forms the velocity (the paper's experiment
        filters its velocity); None for the unfiltered backward difference.
    velocity_filter_damping
        Damping ratio zeta of that differentiator (default 1/sqrt 2: Butterworth).
    velocity_filter_method
        Its discretization, ``"tustin"`` (default) or ``"zoh"``, as in ``Sensors.filter_method``.
    """

    kind: SensorKind = "velocity_sensor"
    sigma_q_m: float = 0.002
    sigma_v_m_s: float = 0.01
    velocity_filter_rad_s: float | None = None
    velocity_filter_damping: float = 1.0 / math.sqrt(2.0)
    velocity_filter_method: FilterMethod = "tustin"

    def __post_init__(self) -> None:
        check_choice("kind", self.kind, SENSOR_KINDS)
        object.__setattr__(
            self, "sigma_q_m", check_positive("sigma_q_m", self.sigma_q_m, "m", allow_zero=True)
        )
        object.__setattr__(
            self,
            "sigma_v_m_s",
            check_positive("sigma_v_m_s", self.sigma_v_m_s, "m/s", allow_zero=True),
        )
        object.__setattr__(
            self,
            "velocity_filter_damping",
            check_positive("velocity_filter_damping", self.velocity_filter_damping),
        )
        check_choice("velocity_filter_method", self.velocity_filter_method, FILTER_METHODS)
        if self.velocity_filter_rad_s is not None:
            if self.kind != "position_only":
                raise ParameterError(
                    "`velocity_filter_rad_s` filters a velocity formed from position: set "
                    f"`kind` = 'position_only' or leave it None, got kind = {self.kind!r}"
                )
            object.__setattr__(
                self,
                "velocity_filter_rad_s",
                check_positive("velocity_filter_rad_s", self.velocity_filter_rad_s, "rad/s"),
            )

    @classmethod
    def from_sensors(cls, sensors: Sensors, channel: Channel = "x") -> SensorModel:
        """The noise model of one channel of the realistic robot's :class:`Sensors`.

        ``velocity="filtered"`` gives ``"position_only"`` with the same differentiator (cut-off,
        damping, discretization); ``"measured"`` gives ``"velocity_sensor"`` with the same
        velocity noise. Sigmas are converted from mm (mrad) to m (rad).
        """
        if not isinstance(sensors, Sensors):
            raise ParameterError(f"`sensors` must be a Sensors, got {type(sensors).__name__}")
        check_choice("channel", channel, CHANNELS)
        sigma_q = float(sensors.sigma_q((channel,))[0])
        if sensors.velocity == "measured":
            sigma_v = float(sensors.sigma_v((channel,))[0])
            return cls("velocity_sensor", sigma_q_m=sigma_q, sigma_v_m_s=sigma_v)
        return cls(
            "position_only",
            sigma_q_m=sigma_q,
            velocity_filter_rad_s=sensors.cutoff_rad_s,
            velocity_filter_damping=sensors.damping,
            velocity_filter_method=sensors.filter_method,
        )

    @property
    def sources(self) -> tuple[str, ...]:
        """Names of the independent noise sources: ("n_q", "n_v") or ("n_q",)."""
        return ("n_q", "n_v") if self.kind == "velocity_sensor" else ("n_q",)

    @property
    def sigmas(self) -> F64:
        """Standard deviations of :attr:`sources` (m, m/s)."""
        if self.kind == "velocity_sensor":
            return np.array([self.sigma_q_m, self.sigma_v_m_s])
        return np.array([self.sigma_q_m])

    def velocity_path(self, Ts: float | None) -> ct.StateSpace:
        """``"position_only"``: measured position -> the velocity the loop uses
        (:func:`velocity_filter` with this model's filter)."""
        if self.kind != "position_only":
            raise ParameterError(
                f"`kind` = {self.kind!r} measures the velocity: only 'position_only' forms it "
                "from the position"
            )
        return velocity_filter(
            Ts,
            self.velocity_filter_rad_s,
            self.velocity_filter_damping,
            self.velocity_filter_method,
        )


def velocity_filter(
    Ts: float | None,
    cutoff_rad_s: float | None = None,
    damping: float = 1.0 / math.sqrt(2.0),
    method: FilterMethod = "tustin",
) -> ct.StateSpace:
    """Velocity from position: the realistic robot's differentiator, or a bare backward difference.

    Parameters
    ----------
    Ts
        Sample time in s; ``None`` gives the continuous differentiator, which needs
        ``cutoff_rad_s`` (a bare s is improper).
    cutoff_rad_s
        Cut-off wf in rad/s, below Nyquist: the differentiator
        H(s) = s wf^2 / (s^2 + 2 zeta wf s + wf^2) of :class:`omr_freq.actuation.Sensors`
        (``Sensors.discrete_filter``: the same matrices the sampled robot runs). None: the
        unfiltered backward difference (1 - z^-1)/Ts.
    damping, method
        zeta and the discretization (``"tustin"``: DC derivative gain exactly 1 and exact for a
        ramp; ``"zoh"``) of the differentiator.
    """
    if cutoff_rad_s is None:
        if Ts is None:
            raise ParameterError(
                "a continuous velocity from position is s Q, which is improper: give "
                "`velocity_filter_rad_s` (a low-pass) or a sample time `Ts`"
            )
        Ts = check_Ts(Ts)
        # x[k+1] = q[k]; v[k] = (q[k] - x[k]) / Ts.
        return ct.ss([[0.0]], [[1.0]], [[-1.0 / Ts]], [[1.0 / Ts]], dt=Ts, name="velocity_filter")
    wc = check_positive("velocity_filter_rad_s", cutoff_rad_s, "rad/s")
    check_choice("velocity_filter_method", method, FILTER_METHODS)
    diff = Sensors(
        velocity="filtered",
        cutoff_rad_s=wc,
        damping=check_positive("velocity_filter_damping", damping),
        filter_method=method,
    )
    if Ts is None:
        out = diff.continuous_filter()
    else:
        Ts = check_Ts(Ts)
        if wc >= math.pi / Ts:
            raise ParameterError(
                f"`velocity_filter_rad_s` = {wc!r} rad/s must lie below the Nyquist frequency "
                f"pi/Ts = {math.pi / Ts:.6g} rad/s"
            )
        out = diff.discrete_filter(Ts)
    out.name = "velocity_filter"
    return out


# --- norms --------------------------------------------------------------------------------


class UnstableSystemError(ParameterError):
    """The system is not asymptotically stable, so its output variance is unbounded."""


def _spectral_radius(A: F64) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0


def output_std(sys: ct.StateSpace, sigmas: ArrayLike) -> F64:
    """Stationary standard deviation of each output for independent white inputs.

    For a discrete system driven by white sequences of standard deviations ``sigmas``:
    P = A P A^T + B W B^T (``scipy.linalg.solve_discrete_lyapunov``), var = diag(C P C^T + D W D^T),
    W = diag(sigmas^2). For a continuous system, continuous white noise of PSD sigma^2: the
    continuous Lyapunov equation, and inf for an output with feedthrough.

    Raises
    ------
    UnstableSystemError
        (a :class:`~omr_freq.errors.ParameterError`) if the system is not asymptotically stable
        (the variance grows without bound).
    """
    s = np.asarray(sigmas, dtype=float).ravel()
    if s.shape != (sys.ninputs,) or np.any(~np.isfinite(s)) or np.any(s < 0):
        raise ParameterError(
            f"`sigmas` must be {sys.ninputs} non-negative finite numbers (one per input), got "
            f"{sigmas!r}"
        )
    A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    W = np.diag(s**2)
    discrete = sys.isdtime(strict=True)
    if A.size:
        stable = (
            _spectral_radius(A) < 1.0
            if discrete
            else float(np.max(np.linalg.eigvals(A).real)) < 0.0
        )
        if not stable:
            raise UnstableSystemError(
                f"`sys` {sys.name!r} is not asymptotically stable (poles {np.linalg.eigvals(A)}): "
                "its output variance is unbounded; lower `Ts` or `wo`, or change the design"
            )
        # Balance first: the loop mixes states of very different scales (m, N, N/Ts), and
        # I - kron(A, A) of the unbalanced A is numerically singular even when the problem is not.
        A, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
        B, C = B / scale[:, None], C * scale[None, :]
        if discrete:
            P = scipy.linalg.solve_discrete_lyapunov(A, B @ W @ B.T)
        else:
            P = scipy.linalg.solve_continuous_lyapunov(A, -B @ W @ B.T)
        var = np.diag(C @ P @ C.T).copy()
    else:
        var = np.zeros(sys.noutputs)
    feed = np.diag(D @ W @ D.T)
    if discrete:
        var = var + feed
    else:
        var = np.where(feed > 0, np.inf, var)
    return np.sqrt(np.maximum(var, 0.0))


def h2_norm(sys: ct.StateSpace) -> float:
    """H2 norm of a SISO system: discrete (sqrt of the sum of squared impulse-response samples) or
    continuous (inf with a direct feedthrough, as SESO's y -> F^ has)."""
    if (sys.ninputs, sys.noutputs) != (1, 1):
        raise ParameterError(f"`sys` must be SISO, got {sys.ninputs} x {sys.noutputs}")
    return float(output_std(sys, [1.0])[0])


# --- the loop -----------------------------------------------------------------------------


def _check_gain(name: str, value: object) -> float:
    return check_positive(name, value, "1/s^2" if name == "Kp" else "1/s")


def _connect(
    blocks: Sequence[ct.StateSpace],
    K: F64,
    E: F64,
    Fz: F64,
    Gz: F64,
    dt: float | None,
    inputs: list[str],
    outputs: list[str],
    name: str,
) -> ct.StateSpace:
    """Close u = K y + E w around diag(blocks) and read z = Fz y + Gz w, exactly.

    y = C x + D u gives y = (I - D K)^-1 (C x + D E w), which also solves algebraic loops
    (python-control's ``interconnect`` linearizes numerically and refuses those).
    """
    A = scipy.linalg.block_diag(*(np.asarray(b.A, dtype=float) for b in blocks))
    B = scipy.linalg.block_diag(*(np.asarray(b.B, dtype=float) for b in blocks))
    C = scipy.linalg.block_diag(*(np.asarray(b.C, dtype=float) for b in blocks))
    D = scipy.linalg.block_diag(*(np.asarray(b.D, dtype=float) for b in blocks))
    loop = np.eye(D.shape[0]) - D @ K
    if np.linalg.cond(loop) > 1e12:
        raise ParameterError(f"{name}: the algebraic loop (I - D K) is singular")
    Cy = np.linalg.solve(loop, C)
    Dy = np.linalg.solve(loop, D @ E)
    Acl = A + B @ K @ Cy
    Bcl = B @ (K @ Dy + E)
    Ccl = Fz @ Cy
    Dcl = Fz @ Dy + Gz
    kwargs = {} if dt is None else {"dt": dt}
    return ct.ss(Acl, Bcl, Ccl, Dcl, inputs=inputs, outputs=outputs, name=name, **kwargs)


def noise_loop(
    observer: ObserverName,
    wo: float,
    sensor: SensorModel | None = None,
    Ts: float | None = 0.01,
    design: Design = "current",
    Kp: float = KP_DEFAULT,
    Kd: float = KD_DEFAULT,
    params: RobotParams | None = None,
    channel: Channel = "x",
    *,
    allow_unstable: bool = False,
) -> ct.StateSpace:
    """Measurement noise -> [F^, tau] of one channel in the closed LPD loop.

    Signals (qd = 0, F = 0): plant M q'' = tau (sampled by ZOH when ``Ts`` is given: exact at the
    samples), measurements q_m = q + n_q and v_m = q' + n_v (``"velocity_sensor"``) or
    v_m = (velocity filter)(q_m) (``"position_only"``), observer input y = q_m (TESO) or v_m (RESO,
    SESO), control force tau = -M Kp q_m - M Kd v_m + F^.

    Parameters
    ----------
    observer, wo
        Observer and its bandwidth in rad/s.
    sensor
        Noise model; default :class:`SensorModel` ().
    Ts
        Sample time in s; ``None`` for the continuous loop with the continuous observer
        (``"position_only"`` then needs a velocity low-pass).
    design
        Discrete observer (see :func:`omr_freq.discrete.discrete_observer`), default the
        unbiased direct design ``"current"``; ignored when ``Ts`` is None.
    Kp, Kd
        LPD gains in 1/s^2 and 1/s (default 81 and 18, the paper's simulation reading).
    params, channel
        Robot and channel.

    Returns
    -------
    control.StateSpace
        Inputs ``sensor.sources`` (m, m/s), outputs ``[F_hat, tau]`` (N or N m).
    """
    sensor = SensorModel() if sensor is None else sensor
    if not isinstance(sensor, SensorModel):
        raise ParameterError(f"`sensor` must be a SensorModel, got {type(sensor).__name__}")
    observer = check_choice("observer", observer, OBSERVERS, ignore_case=True)  # type: ignore[assignment]
    wo = check_wo(wo)
    Kp, Kd = _check_gain("Kp", Kp), _check_gain("Kd", Kd)
    check_choice("channel", channel, CHANNELS)
    M_j = (params or RobotParams()).M_channel(channel)
    if Ts is None:
        obs = observer_ss(observer, wo, params, channel)
        dt = None
    else:
        Ts = check_Ts(Ts)
        obs = discrete_observer(
            observer, wo, Ts, design, params, channel, allow_unstable=allow_unstable
        ).sys
        dt = Ts
    plant = channel_plant(Ts, params, channel)[:, 0]  # tau -> [q, q']
    blocks = [plant, obs]
    with_filter = sensor.kind == "position_only"
    if with_filter:
        blocks.append(sensor.velocity_path(Ts))
    # Block outputs y_G = [q, q', F^, (v_f)]; inputs u_G = [tau_P, y_O, tau_O, (q_m)].
    ny = 4 if with_filter else 3
    nw = len(sensor.sources)
    e = np.eye(ny)
    q_m = (e[0], np.eye(nw)[0])  # (row on y_G, row on w)
    if with_filter:
        v_m = (e[3], np.zeros(nw))
    else:
        v_m = (e[1], np.eye(nw)[1])
    y_obs = q_m if derive(observer).plant_order == 2 else v_m
    tau_y = -M_j * Kp * q_m[0] - M_j * Kd * v_m[0] + e[2]
    tau_w = -M_j * Kp * q_m[1] - M_j * Kd * v_m[1]
    rows = [(tau_y, tau_w), y_obs, (tau_y, tau_w)] + ([q_m] if with_filter else [])
    K = np.array([r[0] for r in rows])
    E = np.array([r[1] for r in rows])
    Fz = np.array([e[2], tau_y])
    Gz = np.array([np.zeros(nw), tau_w])
    return _connect(
        blocks,
        K,
        E,
        Fz,
        Gz,
        dt,
        inputs=[f"{s}_{channel}" for s in sensor.sources],
        outputs=[f"F_hat_{channel}", f"tau_{channel}"],
        name=f"noise_{observer}_{sensor.kind}",
    )


def _observer_noise_path(
    observer: ObserverName,
    wo: float,
    sensor: SensorModel,
    Ts: float,
    design: Design,
    params: RobotParams | None,
    channel: Channel,
    allow_unstable: bool,
) -> tuple[ct.StateSpace, float]:
    """The observer alone: its own noise -> F^ (no loop), and that noise's sigma."""
    obs = discrete_observer(
        observer, wo, Ts, design, params, channel, allow_unstable=allow_unstable
    ).sys[0, 0]
    if derive(observer).plant_order == 2:
        return obs, sensor.sigma_q_m
    if sensor.kind == "velocity_sensor":
        return obs, sensor.sigma_v_m_s
    return ct.series(sensor.velocity_path(Ts), obs), sensor.sigma_q_m


@dataclass(frozen=True)
class NoiseStd:
    """Standard deviations caused by measurement noise in one channel, analytic.

    Attributes
    ----------
    observer, wo, Ts, design, sensor, Kp, Kd
        What was computed.
    std_F_hat_N
        Std of F^ in the closed LPD loop, N (N m for theta).
    std_tau_N
        Std of the control force tau in the closed loop.
    std_F_hat_open_N
        Std of F^ of the observer alone fed by its noisy measurement (no loop); equal to
        ``std_F_hat_N`` when the observer's tau path cancels the sampled plant exactly (direct
        designs fed by the sampled measurement; forward Euler RESO and SESO), close otherwise.
    """

    observer: ObserverName
    wo: float
    Ts: float
    design: Design
    sensor: SensorModel
    Kp: float
    Kd: float
    std_F_hat_N: float
    std_tau_N: float
    std_F_hat_open_N: float

    def __post_init__(self) -> None:
        check_choice("observer", self.observer, OBSERVERS)
        check_choice("design", self.design, DESIGNS)
        for name in ("std_F_hat_N", "std_tau_N", "std_F_hat_open_N"):
            check_positive(name, getattr(self, name), "N", allow_zero=True)

    def std(self, criterion: Criterion) -> float:
        """``std_F_hat_N`` or ``std_tau_N``."""
        check_choice("criterion", criterion, CRITERIA)
        return self.std_F_hat_N if criterion == "F_hat" else self.std_tau_N


def noise_std(
    observer: ObserverName,
    wo: float,
    Ts: float = 0.01,
    sensor: SensorModel | None = None,
    design: Design = "current",
    Kp: float = KP_DEFAULT,
    Kd: float = KD_DEFAULT,
    params: RobotParams | None = None,
    channel: Channel = "x",
    *,
    allow_unstable: bool = False,
) -> NoiseStd:
    """Analytic std of F^ and tau for white measurement noise sampled at ``Ts``.

    The discrete closed loop of :func:`noise_loop` and the discrete Lyapunov equation
    (:func:`output_std`). ``design="zoh"`` is the continuous observer fed by the held samples (F^
    at the samples is then exactly the continuous observer's response to ZOH-held noise); the
    default ``"current"`` is the directly designed observer, unbiased for every observer, where
    ZOH-discretized TESO is not (its estimate of a constant force drifts, and in the LPD loop it
    loses stability near wo Ts = 0.5; see :class:`omr_freq.discrete.DiscreteDisturbanceResponse`).
    """
    sensor = SensorModel() if sensor is None else sensor
    Ts = check_Ts(Ts)
    loop = noise_loop(
        observer, wo, sensor, Ts, design, Kp, Kd, params, channel, allow_unstable=allow_unstable
    )
    std_f, std_tau = output_std(loop, sensor.sigmas)
    path, sigma = _observer_noise_path(
        observer, wo, sensor, Ts, design, params, channel, allow_unstable
    )
    return NoiseStd(
        observer=observer,
        wo=check_wo(wo),
        Ts=Ts,
        design=design,
        sensor=sensor,
        Kp=float(Kp),
        Kd=float(Kd),
        std_F_hat_N=float(std_f),
        std_tau_N=float(std_tau),
        std_F_hat_open_N=float(output_std(path, [sigma])[0]),
    )


def bandlimited_std(
    observer: ObserverName,
    wo: float,
    Ts: float,
    sigma: float,
    params: RobotParams | None = None,
    channel: Channel = "x",
) -> float:
    """Std of F^ of the continuous observer for band-limited white noise on its measurement.

    Two-sided PSD sigma^2 Ts on |omega| < pi/Ts: var = (sigma^2 Ts / pi) int_0^(pi/Ts)
    |G_y(j omega)|^2 d omega, G_y = :func:`omr_freq.lti.measurement_tf`. The other reading of
    "white noise sampled at Ts"; it differs from the held-sample (ZOH) variance by the shape of
    the spectrum near Nyquist, and agrees with it as Ts -> 0 for TESO and RESO (strictly proper).
    """
    Ts = check_Ts(Ts)
    sigma = check_positive("sigma", sigma, allow_zero=True)
    g = measurement_tf(observer, check_wo(wo), params, channel)

    def integrand(w: float) -> float:
        return float(abs(complex(np.asarray(g(1j * w)).reshape(()))) ** 2)

    nyq = math.pi / Ts
    breaks = [p for p in (0.1 * wo, wo, 10 * wo) if p < nyq]
    val, _ = scipy.integrate.quad(integrand, 0.0, nyq, points=breaks or None, limit=500)
    return math.sqrt(sigma**2 * Ts / math.pi * val)


# --- equal noise ---------------------------------------------------------------------------


def equal_noise_wo(
    observer: ObserverName,
    target_std_N: float,
    Ts: float = 0.01,
    sensor: SensorModel | None = None,
    criterion: Criterion = "F_hat",
    design: Design = "current",
    Kp: float = KP_DEFAULT,
    Kd: float = KD_DEFAULT,
    params: RobotParams | None = None,
    channel: Channel = "x",
    wo_start: float = 5.0,
) -> float:
    """The ``wo`` (rad/s) at which ``observer``'s noise std equals ``target_std_N``.

    Brackets the root by doubling or halving from ``wo_start`` (the std grows with wo), within
    [1e-3 rad/s, the design's limit: 0.99 pi/Ts, or 1.99/Ts for forward Euler], then Brent's
    method to rtol 1e-13.

    Raises
    ------
    ParameterError
        If no wo in that range gives the target (for tau, the PD terms alone may already pass
        more noise than the target).
    """
    sensor = SensorModel() if sensor is None else sensor
    target = check_positive("target_std_N", target_std_N, "N")
    Ts = check_Ts(Ts)
    check_choice("criterion", criterion, CRITERIA)
    wo_hi = (1.99 if design == "euler" else 0.99 * math.pi) / Ts
    wo_lo = 1e-3
    start = min(max(check_wo(wo_start), wo_lo), wo_hi)

    def f(w: float) -> float:
        try:
            std = noise_std(observer, w, Ts, sensor, design, Kp, Kd, params, channel)
        except UnstableSystemError:
            return math.inf  # an unstable loop passes unbounded noise: "above" any target
        return std.std(criterion) - target

    a = b = start
    fa = fb = f(start)
    while fa > 0 and a > wo_lo:
        b, fb = a, fa
        a = max(a / 2, wo_lo)
        fa = f(a)
    while fb < 0 and b < wo_hi:
        a, fa = b, fb
        b = min(b * 2, wo_hi)
        fb = f(b)
    if fa > 0 or fb < 0:
        raise ParameterError(
            f"no `wo` in [{wo_lo:g}, {wo_hi:.4g}] rad/s gives {observer.upper()} a {criterion} "
            f"noise std of `target_std_N` = {target:.6g} N (it spans {fa + target:.6g} to "
            f"{fb + target:.6g} N): change the target, `Ts` or the sensor"
        )
    if fa == 0:
        return a
    root = float(
        scipy.optimize.brentq(
            lambda w: min(f(w), 1e300), a, b, xtol=1e-12, rtol=1e-13
        )  # brentq needs finite values
    )
    miss = f(root)
    if not abs(miss) <= 1e-9 * target:
        raise ParameterError(
            f"{observer.upper()}: the {criterion} noise std jumps past `target_std_N` = "
            f"{target:.6g} N at wo = {root:.6g} rad/s, where the closed loop loses stability; "
            "no stable wo reaches the target: change the target, `Ts`, `design` or the gains"
        )
    return root


@dataclass(frozen=True)
class EqualNoiseComparison:
    """TESO, RESO and SESO tuned to pass the same measurement noise, compared on speed.

    Attributes
    ----------
    reference, wo_ref
        The observer and bandwidth (rad/s) that set the noise level.
    Ts, sensor, criterion, design, Kp, Kd
        Sample time in s, noise model, which std is equalized (``"F_hat"`` or ``"tau"``), the
        discrete observer used, and the LPD gains.
    target_std_N
        The reference's noise std (N).
    wo
        Equal-noise bandwidth parameter per observer, rad/s.
    std_F_hat_N, std_tau_N
        The achieved stds per observer.
    omega_eval
        Frequencies (rad/s) of the phase comparison.
    phase_deg, bandwidth, rise_time
        Continuous F -> F^ (Eqs. 33-36) at each equal-noise wo: phase in deg at ``omega_eval``,
        -3 dB bandwidth in rad/s, 10-90 % step rise time in s.
    discrete_phase_deg, discrete_bandwidth, discrete_rise_time, discrete_dc_gain
        The same for the discrete F -> F^ at the samples (held F, sampled plant, the sensor's
        velocity path for RESO and SESO in ``"position_only"``).
    """

    reference: ObserverName
    wo_ref: float
    Ts: float
    sensor: SensorModel
    criterion: Criterion
    design: Design
    Kp: float
    Kd: float
    target_std_N: float
    wo: dict[str, float]
    std_F_hat_N: dict[str, float]
    std_tau_N: dict[str, float]
    omega_eval: F64 = field(repr=False)
    phase_deg: dict[str, F64] = field(repr=False)
    bandwidth: dict[str, float] = field(repr=False)
    rise_time: dict[str, float] = field(repr=False)
    discrete_phase_deg: dict[str, F64] = field(repr=False)
    discrete_bandwidth: dict[str, float] = field(repr=False)
    discrete_rise_time: dict[str, float] = field(repr=False)
    discrete_dc_gain: dict[str, float] = field(repr=False)

    def __post_init__(self) -> None:
        check_choice("reference", self.reference, OBSERVERS)
        check_choice("criterion", self.criterion, CRITERIA)
        check_choice("design", self.design, DESIGNS)
        check_Ts(self.Ts)
        if set(self.wo) != set(OBSERVERS):
            raise ParameterError(f"`wo` must have one entry per observer, got {sorted(self.wo)}")

    def best(self, discrete: bool = False) -> dict[str, str]:
        """Which observer wins each metric: least phase lag at each omega, widest bandwidth,
        shortest rise time."""
        ph = self.discrete_phase_deg if discrete else self.phase_deg
        bw = self.discrete_bandwidth if discrete else self.bandwidth
        rt = self.discrete_rise_time if discrete else self.rise_time
        out = {
            f"phase@{w:g}": max(OBSERVERS, key=lambda o, i=i: ph[o][i])
            for i, w in enumerate(self.omega_eval)
        }
        out["bandwidth"] = max(OBSERVERS, key=lambda o: bw[o])
        out["rise_time"] = min(OBSERVERS, key=lambda o: rt[o])
        return out

    def seso_wins(self, discrete: bool = False) -> bool:
        """Whether SESO wins every metric of :meth:`best`."""
        return all(v == "seso" for v in self.best(discrete).values())

    def summary(self) -> str:
        """A plain-text table of the comparison."""
        lines = [
            f"equal {self.criterion} noise std {self.target_std_N:.4g} N "
            f"(reference {self.reference.upper()} at wo = {self.wo_ref:g} rad/s), "
            f"{self.sensor.kind}, sigma_q = {self.sensor.sigma_q_m:g} m"
            + (
                f", sigma_v = {self.sensor.sigma_v_m_s:g} m/s"
                if self.sensor.kind == "velocity_sensor"
                else (
                    f", velocity filter {self.sensor.velocity_filter_rad_s:g} rad/s"
                    if self.sensor.velocity_filter_rad_s is not None
                    else ", unfiltered backward difference"
                )
            )
            + f", Ts = {self.Ts:g} s, design {self.design}",
        ]
        head = "  obs    wo[rad/s]  " + "  ".join(f"ph@{w:g}" for w in self.omega_eval)
        lines.append(head + "   bw[rad/s]  rise[s] | discrete: phase, bw, rise, dc")
        for o in OBSERVERS:
            ph = " ".join(f"{p:8.2f}" for p in self.phase_deg[o])
            dph = " ".join(f"{p:8.2f}" for p in self.discrete_phase_deg[o])
            lines.append(
                f"  {o}  {self.wo[o]:9.4f}  {ph}  {self.bandwidth[o]:9.4f}  "
                f"{self.rise_time[o]:7.4f} | {dph}  {self.discrete_bandwidth[o]:8.4f}  "
                f"{self.discrete_rise_time[o]:7.4f}  {self.discrete_dc_gain[o]:.4g}"
            )
        lines.append(f"  best (continuous): {self.best()}")
        lines.append(f"  best (discrete):   {self.best(discrete=True)}")
        return "\n".join(lines)


def equal_noise_comparison(
    reference: ObserverName = "seso",
    wo_ref: float = 5.0,
    Ts: float = 0.01,
    sensor: SensorModel | None = None,
    criterion: Criterion = "F_hat",
    design: Design = "current",
    omega_eval: ArrayLike = (1.0, 2.0, 5.0),
    Kp: float = KP_DEFAULT,
    Kd: float = KD_DEFAULT,
    params: RobotParams | None = None,
    channel: Channel = "x",
) -> EqualNoiseComparison:
    """Tune every observer to the reference's noise std, then compare phase lag, bandwidth and
    rise time (the comparison the paper does not make).

    Parameters
    ----------
    reference, wo_ref
        The observer (and its wo in rad/s) whose noise std is the target.
    Ts, sensor, criterion, design, Kp, Kd, params, channel
        As in :func:`noise_std`; ``criterion`` picks the std of F^ or of tau.
    omega_eval
        Frequencies in rad/s for the phase comparison (below pi/Ts).
    """
    sensor = SensorModel() if sensor is None else sensor
    reference = check_choice("reference", reference, OBSERVERS, ignore_case=True)  # type: ignore[assignment]
    check_choice("criterion", criterion, CRITERIA)
    check_choice("design", design, DESIGNS)
    Ts = check_Ts(Ts)
    wo_ref = check_wo(wo_ref)
    w_eval = np.atleast_1d(np.asarray(omega_eval, dtype=float))
    ref = noise_std(reference, wo_ref, Ts, sensor, design, Kp, Kd, params, channel)
    target = ref.std(criterion)
    wos: dict[str, float] = {}
    for o in OBSERVERS:
        wos[o] = (
            wo_ref
            if o == reference
            else equal_noise_wo(
                o, target, Ts, sensor, criterion, design, Kp, Kd, params, channel, wo_ref
            )
        )
    stds = {o: noise_std(o, wos[o], Ts, sensor, design, Kp, Kd, params, channel) for o in OBSERVERS}
    filt = sensor.velocity_path(Ts) if sensor.kind == "position_only" else None
    ph, bw, rt, dph, dbw, drt, ddc = ({} for _ in range(7))
    for o in OBSERVERS:
        g = disturbance_tf(o, wos[o])
        ph[o] = phase_deg(g, w_eval)
        bw[o] = bandwidth_3db(g)
        rt[o] = step_metrics(g, horizon=30.0 / wos[o]).rise_time
        uses_velocity = derive(o).plant_order == 1
        r = discrete_disturbance_response(
            o,
            wos[o],
            Ts,
            design,
            None,
            params,
            channel,
            velocity_filter=filt if uses_velocity else None,
        )
        dph[o] = r.phase_at(w_eval)
        dbw[o], drt[o], ddc[o] = r.bandwidth, r.rise_time, r.dc_gain
    return EqualNoiseComparison(
        reference=reference,
        wo_ref=wo_ref,
        Ts=Ts,
        sensor=sensor,
        criterion=criterion,
        design=design,
        Kp=float(Kp),
        Kd=float(Kd),
        target_std_N=target,
        wo=wos,
        std_F_hat_N={o: s.std_F_hat_N for o, s in stds.items()},
        std_tau_N={o: s.std_tau_N for o, s in stds.items()},
        omega_eval=w_eval,
        phase_deg=ph,
        bandwidth=bw,
        rise_time=rt,
        discrete_phase_deg=dph,
        discrete_bandwidth=dbw,
        discrete_rise_time=drt,
        discrete_dc_gain=ddc,
    )
