"""One result type for every loop and backend: :class:`SimulationResult`.

Arrays are read-only, one row per output time and one column per channel. A sampled-data run has
one row per sample instant and carries the measured signals too. Every run keeps the loop and
the options that produced it, and converts to python-control's ``TimeResponseData`` and to pandas.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields, is_dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from omr_freq.errors import ParameterError, check_choice

if TYPE_CHECKING:
    import control as ct
    import pandas as pd
    from matplotlib.axes import Axes

    from omr_freq.figures import OverviewPlot
    from omr_freq.sim.spec import Loop, SolveOptions

__all__ = ["PER_CHANNEL", "SimulationResult", "json_ready", "loop_config"]

Array = NDArray[np.float64]

#: The per-channel signals, ``(N, n_ch)`` each.
PER_CHANNEL: tuple[str, ...] = (
    "q", "q_dot", "q_ddot", "qd", "qd_dot", "qd_ddot", "e", "e_dot", "F", "F_dot", "F_hat", "tau",
    "Kp", "Kd",
)  # fmt: skip
#: The sampled-data loop's own signals (None for a continuous run).
SAMPLED: tuple[str, ...] = ("q_measured", "q_dot_measured", "y", "F_lumped", "tau_observer")


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """One closed-loop run.

    Attributes
    ----------
    t
        Times in s, non-decreasing (continuous: each breakpoint twice, as left and right limit;
        sampled: the sample instants k Ts).
    channels
        ``("x", "y", "theta")`` for the robot, one channel for a channel loop.
    q, q_dot, q_ddot
        Posture, velocity, acceleration (m, rad; per s; per s^2); ``q_ddot`` None for a sampled
        run.
    qd, qd_dot, qd_ddot
        Reference and its derivatives.
    e, e_dot
        Tracking error q - qd and its derivative (``e_dot`` None for a sampled run).
    F, F_dot
        True total disturbance (C(theta') q' + d, wheel friction included) and its time derivative
        (friction left out; None for a sampled run).
    F_hat
        The observer's estimate F^.
    tau
        Generalized force (N, N, N m): continuous runs the force applied to the robot (the
        commanded one, unless the wheel voltages were clipped); sampled runs the commanded one,
        before saturation.
    u
        Wheel voltages in V ``(N, 3)`` (the applied ones for a sampled run), or None (channel).
    Kp, Kd
        Controller gains in use.
    z
        Observer states (continuous realization, or the discrete one before each update).
    loop, options, backend
        What ran, how, and on which backend.
    breakpoints
        Segment boundaries in (0, T).
    n_evaluations
        Right-hand-side evaluations.
    q_measured, q_dot_measured, y, F_lumped, tau_observer, u_commanded, saturated
        Sampled runs only: the measured posture and velocity, the observer's measurement, what a
        perfect observer with the nominal model would estimate (tau_observer - M q''), the force
        the observer was told, the commanded (unclipped) voltages and where they were clipped.
    discrete_observers
        Sampled runs: the discrete observer of each channel.
    stability
        Sampled runs: the linearized loop's check
        (:class:`omr_freq.sampled.LoopStability`), when it was made.
    """

    t: Array
    channels: tuple[str, ...]
    q: Array
    q_dot: Array
    q_ddot: Array | None
    qd: Array
    qd_dot: Array
    qd_ddot: Array
    e: Array
    e_dot: Array | None
    F: Array
    F_dot: Array | None
    F_hat: Array
    tau: Array
    u: Array | None
    Kp: Array
    Kd: Array
    z: Array
    loop: Loop | None = field(default=None, repr=False)
    options: SolveOptions | None = field(default=None, repr=False)
    backend: str = "numba"
    breakpoints: tuple[float, ...] = ()
    label: str = ""
    n_evaluations: int = 0
    q_measured: Array | None = field(default=None, repr=False)
    q_dot_measured: Array | None = field(default=None, repr=False)
    y: Array | None = field(default=None, repr=False)
    F_lumped: Array | None = field(default=None, repr=False)
    tau_observer: Array | None = field(default=None, repr=False)
    u_commanded: Array | None = field(default=None, repr=False)
    saturated: NDArray[np.bool_] | None = field(default=None, repr=False)
    discrete_observers: tuple = field(default=(), repr=False)
    stability: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        n, nc = self.t.shape[0], len(self.channels)
        for name in (*PER_CHANNEL, *SAMPLED):
            a = getattr(self, name)
            if a is not None and a.shape != (n, nc):
                raise ParameterError(f"`{name}` must have shape {(n, nc)}, got {a.shape}")
        if self.u is not None and self.u.shape != (n, 3):
            raise ParameterError(f"`u` must have shape {(n, 3)}, got {self.u.shape}")
        if np.any(np.diff(self.t) < 0):
            raise ParameterError("`t` must be non-decreasing")
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v.setflags(write=False)

    def __repr__(self) -> str:
        what = "sampled" if self.is_sampled else "continuous"
        obs = self.observer.name if self.observer is not None else "?"
        ctrl = self.controller.name if self.controller is not None else "?"
        return (
            f"<SimulationResult {self.label or 'run'}: {obs}+{ctrl}, {what}, {self.backend}, "
            f"{self.t.size} points over {self.duration:g} s, channels {', '.join(self.channels)}>"
        )

    # --- what ran --------------------------------------------------------------------------

    @property
    def observer(self) -> Any:
        """The observer of the loop."""
        return None if self.loop is None else self.loop.observer

    @property
    def controller(self) -> Any:
        """The controller of the loop."""
        return None if self.loop is None else self.loop.controller

    @property
    def is_sampled(self) -> bool:
        """True for a sampled-data run."""
        return self.loop is not None and self.loop.sampling is not None

    @property
    def is_robot(self) -> bool:
        """True for the three-channel robot."""
        return len(self.channels) == 3

    @property
    def stable(self) -> bool | None:
        """Sampled runs: whether the linearized loop was stable (None if it was not checked)."""
        return None if self.stability is None else bool(self.stability.stable)

    @property
    def Ts(self) -> float | None:
        """Sample time in s (None for a continuous run)."""
        return None if not self.is_sampled else self.loop.sampling.Ts

    @property
    def design(self) -> str | None:
        """The discrete observer design of a sampled run."""
        return None if not self.is_sampled else self.loop.sampling.design

    @property
    def sensors(self) -> Any:
        """The sensors of a sampled run."""
        return None if not self.is_sampled else self.loop.sampling.sensors

    @property
    def seed(self) -> int | None:
        """The noise seed of a sampled run."""
        return None if not self.is_sampled else self.loop.sampling.seed

    @property
    def delay_samples(self) -> int:
        """Transport delay in samples."""
        return 0 if self.loop is None else self.loop.actuators.delay_samples

    @property
    def actuators(self) -> Any:
        """The actuators (saturation, delay, what the observer is told)."""
        return None if self.loop is None else self.loop.actuators

    @property
    def friction(self) -> Any:
        """The wheel friction."""
        return None if self.loop is None else self.loop.friction

    @property
    def plant(self) -> Any:
        """The simulated robot's parameters."""
        return None if self.loop is None else self.loop.true_plant

    @property
    def pd_on(self) -> str:
        """What the PD acted on: ``"measured"`` or ``"estimated"``."""
        return "measured" if self.loop is None else self.loop.pd_on

    @property
    def n_samples(self) -> int:
        """Control intervals N of a sampled run (the arrays hold N + 1 samples)."""
        return self.t.size - 1

    @property
    def duration(self) -> float:
        """Final time in s."""
        return float(self.t[-1])

    @property
    def e_f(self) -> Array:
        """Disturbance estimation error e_f = F^ - F (N or N m), ``(N, n_ch)``."""
        return self.F_hat - self.F

    @property
    def saturation_fraction(self) -> Array:
        """Sampled runs: the fraction of control intervals in which each wheel was clipped."""
        if self.saturated is None:
            return np.zeros(3)
        return self.saturated[:-1].mean(axis=0)

    def index(self, channel: str) -> int:
        """Column of ``channel`` in the arrays."""
        check_choice("channel", channel, self.channels)
        return self.channels.index(channel)

    @property
    def x_tilde(self) -> Array:
        """Estimation errors of the paper's observer states, ``(order, N, n_ch)`` (continuous).

        TESO: (q - x^01, q' - x^02, -F/M - x^03); RESO, SESO: (q' - x^1, -F/M - x^2).
        """
        if self.is_sampled:
            raise ParameterError("`x_tilde` is defined for the continuous realization only")
        err = self.observer.estimation_errors(self.z.T, self.q.T, self.q_dot.T, self.F.T)
        return np.transpose(err, (0, 2, 1))

    # --- indices ---------------------------------------------------------------------------

    def tracking_indices(
        self, t_from: float = 0.0, t_to: float | None = None, *, measured: bool = False
    ) -> dict[str, float]:
        """The paper's indices (:func:`omr_freq.metrics.tracking_indices`) on the output grid.

        ``measured`` (sampled runs): use the measured error q_m - qd instead of the true one.
        """
        from omr_freq.analysis import metrics

        source = self
        if measured:
            if self.q_measured is None:
                raise ParameterError("`measured` needs a sampled run (it has measured signals)")
            source = _MeasuredView(self)
        out = metrics.tracking_indices(source, t_from, t_to)  # type: ignore[arg-type]
        if self.is_sampled and self.is_robot:
            out["saturation_fraction_max"] = float(self.saturation_fraction.max())
        return out

    def estimation_indices(self, channel: str = "x", band: float | None = None) -> dict[str, float]:
        """:func:`omr_freq.metrics.estimation_indices` of F^ - F."""
        from omr_freq.analysis import metrics

        check_choice("channel", channel, self.channels)
        return metrics.estimation_indices(self, channel, band)  # type: ignore[arg-type]

    # --- other faces -----------------------------------------------------------------------

    def signals(self) -> dict[str, Array]:
        """Every recorded signal by name, one column per channel (``name_channel``)."""
        out: dict[str, Array] = {}
        for name in (*PER_CHANNEL, *SAMPLED):
            a = getattr(self, name)
            if a is not None:
                for j, c in enumerate(self.channels):
                    out[f"{name}_{c}"] = a[:, j]
        if self.u is not None:
            for i in range(3):
                out[f"u_{i + 1}"] = self.u[:, i]
        return out

    def signal_units(self) -> dict[str, str]:
        """The unit of every column of :meth:`signals` (and of ``t``): m and m/s on x and y, rad
        and rad/s on theta and the arm's joints, N (N m) for forces (torques), V for the wheel
        voltages; the gains of Eqs. (8)-(9), tau = M (qd'' - kp e - kd e') + F^, in 1/s^2 and
        1/s."""

        def per(c: str) -> tuple[str, str]:
            return ("m", "N") if c in ("x", "y") else ("rad", "N m")

        y_is_q = self.loop is not None and self.loop.observer.measured_label == "q"
        units: dict[str, str] = {"t": "s"}
        for c in self.channels:
            q, f = per(c)
            kinds = {
                "q": q, "q_dot": f"{q}/s", "q_ddot": f"{q}/s^2", "qd": q, "qd_dot": f"{q}/s",
                "qd_ddot": f"{q}/s^2", "e": q, "e_dot": f"{q}/s", "F": f, "F_dot": f"{f}/s",
                "F_hat": f, "tau": f, "Kp": "1/s^2", "Kd": "1/s", "q_measured": q,
                "q_dot_measured": f"{q}/s", "y": q if y_is_q else f"{q}/s", "F_lumped": f,
                "tau_observer": f,
            }  # fmt: skip
            for name, unit in kinds.items():
                units[f"{name}_{c}"] = unit
        units |= {f"u_{i + 1}": "V" for i in range(3)}
        return {k: units[k] for k in ("t", *self.signals())}

    def to_pandas(self) -> pd.DataFrame:
        """The signals as a DataFrame indexed by time ``t`` (s)."""
        import pandas as pd

        return pd.DataFrame(self.signals(), index=pd.Index(self.t, name="t"))

    def to_control(self) -> ct.TimeResponseData:
        """The run as python-control's ``TimeResponseData`` (outputs: every signal; states: q, q'
        and the observer's)."""
        import control as ct

        sig = self.signals()
        names = list(sig)
        states = np.vstack([self.q.T, self.q_dot.T, self.z.T])
        labels = [f"q_{c}" for c in self.channels] + [f"q_dot_{c}" for c in self.channels]
        labels += [f"z{i}" for i in range(self.z.shape[1])]
        return ct.TimeResponseData(
            self.t, np.vstack([sig[k] for k in names]), states, None, issiso=False,
            output_labels=names, state_labels=labels, title=repr(self),
        )  # fmt: skip

    @property
    def config(self) -> dict[str, Any]:
        """What produced the run, JSON-ready (:func:`loop_config` of its loop and options), with
        the ``backend`` and the toolkit's ``version``; ``{}`` for a result built without a loop."""
        if self.loop is None:
            return {}
        from omr_freq import __version__

        out = loop_config(self.loop, self.options)
        return {"label": self.label, **out, "backend": self.backend, "version": __version__}

    def plot(
        self,
        channel: str | None = None,
        *,
        ax: Sequence[Axes] | None = None,
        axes: Sequence[Axes] | None = None,
        title: str | None = None,
    ) -> OverviewPlot:
        """Tracking error, disturbance and estimate, gains and input, in python-control's manner.

        Parameters
        ----------
        channel
            One channel only (default: all of them).
        ax, axes
            Four matplotlib Axes to draw into (one of the two names); default a new Figure.
        title
            Default: what was run (label, observer and controller).

        Returns
        -------
        omr_freq.figures.OverviewPlot
            ``.figure``, ``.axes`` (the four Axes), ``.lines`` (the Line2D of each axes).
        """
        from omr_freq.figures import simulation_overview

        return simulation_overview(self, channel, ax=ax, axes=axes, title=title)


def json_ready(v: Any) -> Any:
    """JSON-ready: dataclasses as dicts, tuples as lists, numpy scalars as Python numbers."""
    if is_dataclass(v) and not isinstance(v, type):
        return {f.name: json_ready(getattr(v, f.name)) for f in fields(v)}
    if isinstance(v, tuple | list | np.ndarray):
        return [json_ready(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def loop_config(loop: Loop, options: SolveOptions | None = None) -> dict[str, Any]:
    """Everything of ``loop`` (and ``options``) that determines a run's numbers, JSON-ready.

    Keys: ``observer``, ``wo`` (rad/s), ``controller`` and its ``gains`` (LPD: ``Kp`` in 1/s^2,
    ``Kd`` in 1/s; NPD: ``wc`` in rad/s and the shape parameters of Eq. 10), ``duration`` (s),
    ``q0``, ``q_dot0``, ``actuation``, ``pd_on``, ``robot`` (the nominal model the observer and
    controller use) and ``simulated_robot`` (the robot simulated; differs under mismatch),
    ``friction``, ``saturation_v`` (V or None), ``delay_samples``; for a sampled loop
    ``sampling`` (Ts in s, design, seed, sensors: noise in mm, mrad, velocity filter cut-off in
    rad/s); with ``options`` the integrator's ``method``, ``rtol``, ``atol``, ``dt_output`` (s),
    ``max_evaluations``, ``state_bound``.
    """
    obs, ctrl = loop.observer, loop.controller
    sampled = loop.sampling is not None
    out: dict[str, Any] = {
        "observer": obs.name,
        "wo": float(obs.wo),
        "controller": ctrl.name,
        "gains": json_ready(ctrl),
        "channels": list(loop.channels),
        "duration": float(loop.duration),
        "q0": json_ready(loop.q0),
        "q_dot0": json_ready(loop.q_dot0),
        "actuation": loop.actuation,
        "pd_on": loop.pd_on,
        "robot": json_ready(obs.params),
        "simulated_robot": json_ready(loop.true_plant),
        "friction": json_ready(loop.friction),
        "saturation_v": loop.actuators.u_limit_v,
        "delay_samples": int(loop.actuators.delay_samples),
        "observer_input": loop.actuators.observer_input,
        "sampling": json_ready(loop.sampling) if sampled else None,
    }
    if options is not None:
        out["method"] = options.method
        out["rtol"] = float(options.rtol)
        out["atol"] = options.atol_for(sampled)
        out["dt_output"] = None if sampled else options.grid_step(loop.duration)
        out["max_evaluations"] = int(options.max_evaluations)
        out["state_bound"] = float(options.state_bound)
    return out


@dataclass(frozen=True)
class _MeasuredView:
    """A run seen through its measured error q_m - qd (what an experiment's indices see)."""

    run: SimulationResult

    def __getattr__(self, name: str) -> Any:
        if name == "e":
            return self.run.q_measured - self.run.qd
        return getattr(self.run, name)
