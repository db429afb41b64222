"""Figures: computed results in, a matplotlib ``Figure`` out.

Nothing here computes a model quantity.

Each function takes a result object from :mod:`omr_freq.frequency`, draws on fresh axes (or on
``axes`` given by the caller, for composition) and returns the Figure; none calls ``plt.show()``.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from omr_freq.analysis.frequency import FrequencyComparison, WoSweep
from omr_freq.errors import ParameterError
from omr_freq.io import atomic_path, check_writable
from omr_freq.params import OBSERVERS
from omr_freq.symbolic.derivation import measures_position

__all__ = [
    "COLORS",
    "FIGURE_SUFFIXES",
    "LABELS",
    "OverviewPlot",
    "bode_comparison",
    "campaign_boxplots",
    "control_voltages",
    "controller_gains",
    "discrete_bode",
    "disturbance_estimates",
    "equal_noise",
    "gain_curves",
    "noise_gain",
    "paired_differences",
    "phase_lag_reduction",
    "save",
    "save_many",
    "sensitivity_sweeps",
    "simulation_overview",
    "step_comparison",
    "tracking_errors",
    "ts_sweep",
    "wo_sweep",
    "xy_path",
]

# The paper's three keep their colours; the rivals take the next ones of matplotlib's cycle and
# a dotted or dash-dot-dot style, so that a figure of all seven stays readable in grey.
COLORS = {
    "teso": "#1f77b4", "reso": "#2ca02c", "seso": "#d62728",
    "geso": "#9467bd", "tvgeso": "#8c564b", "faleso": "#e377c2", "cascade": "#ff7f0e",
}  # fmt: skip
LABELS = {
    "teso": "TESO", "reso": "RESO", "seso": "SESO",
    "geso": "GESO", "tvgeso": "TV-GESO", "faleso": "fal-ESO", "cascade": "cascade ESO",
}  # fmt: skip
_STYLES = {
    "teso": "-", "reso": "--", "seso": "-.",
    "geso": ":", "tvgeso": (0, (5, 1, 1, 1, 1, 1)), "faleso": (0, (1, 1)), "cascade": (0, (8, 2)),
}  # fmt: skip
OBSERVER_ORDER = ("teso", "reso", "seso")


def _axes(
    axes: Sequence[Axes] | Axes | None, n: int, figsize: tuple[float, float], sharex: bool = True
) -> tuple[Figure, list[Axes]]:
    if axes is None:
        fig = Figure(figsize=figsize, layout="constrained")
        axs = fig.subplots(n, 1, sharex=sharex, squeeze=False)[:, 0]
        return fig, list(axs)
    axs = [axes] if isinstance(axes, Axes) else list(axes)
    if len(axs) != n:
        raise ParameterError(f"`axes` must hold {n} Axes for this figure, got {len(axs)}")
    fig = axs[0].get_figure()
    assert isinstance(fig, Figure)
    return fig, axs


def _line(ax: Axes, name: str, x: np.ndarray, y: np.ndarray, **kw: object) -> None:
    ax.plot(x, y, color=COLORS[name], linestyle=_STYLES[name], label=LABELS[name], lw=1.6, **kw)


def bode_comparison(cmp: FrequencyComparison, axes: Sequence[Axes] | None = None) -> Figure:
    """Fig. 5: magnitude and unwrapped phase of F -> F^ for each observer."""
    fig, (ax_m, ax_p) = _axes(axes, 2, (6.4, 5.2))
    for name, r in cmp.observers.items():
        _line(ax_m, name, r.omega, r.magnitude_db)
        _line(ax_p, name, r.omega, r.phase_deg)
    for ax in (ax_m, ax_p):
        ax.set_xscale("log")
        ax.grid(True, which="both", alpha=0.3)
        ax.axvline(cmp.wo, color="0.5", lw=0.8, ls=":")
    ax_m.set_ylabel(r"Magnitude $|\hat F/F|$ (dB)")
    ax_m.set_ylim(bottom=max(ax_m.get_ylim()[0], -150))
    ax_m.legend(loc="lower left")
    which = "the three observers" if tuple(cmp.observers) == OBSERVERS else "the observers"
    ax_m.set_title(rf"$F \to \hat F$ of {which}, $\omega_o$ = {cmp.wo:g} rad/s")
    ax_p.set_ylabel("Phase (deg, unwrapped)")
    ax_p.set_yticks(np.arange(-270, 1, 45))
    ax_p.set_xlabel("Frequency (rad/s)")
    return fig


def phase_lag_reduction(
    cmp: FrequencyComparison, axes: Axes | None = None, threshold_pct: float = 60.0
) -> Figure:
    """Phase-lag reduction of RESO and SESO against TESO, with the paper's 60 % line."""
    fig, (ax,) = _axes(axes, 1, (6.4, 3.2))
    for name, red in cmp.reduction_pct.items():
        _line(ax, name, cmp.omega, red)
    ax.axhline(threshold_pct, color="k", lw=0.8, ls=":", label=f"paper: > {threshold_pct:g} %")
    ax.set_xscale("log")
    ax.set_ylim(0, 100)
    ax.grid(True, which="both", alpha=0.3)
    ax.set_xlabel("Frequency (rad/s)")
    ax.set_ylabel("Phase-lag reduction vs TESO (%)")
    ax.legend(loc="lower right")
    return fig


def step_comparison(cmp: FrequencyComparison, axes: Axes | None = None) -> Figure:
    """F^ after a unit step of F, with each observer's 10-90 % rise time marked."""
    fig, (ax,) = _axes(axes, 1, (6.4, 3.4))
    for name, r in cmp.observers.items():
        _line(ax, name, r.step.t, r.step.y)
        ax.plot(
            [r.step.rise_time],
            [np.interp(r.step.rise_time, r.step.t, r.step.y)],
            "o",
            color=COLORS[name],
            ms=4,
        )
    horizon = max(r.step.settling_time for r in cmp.observers.values()) * 1.5
    ax.set_xlim(0, horizon)
    ax.axhline(1.0, color="0.5", lw=0.8, ls=":")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel("Time (s)")
    ax.set_ylabel(r"$\hat F$ / F (unit step of F)")
    ax.legend(loc="lower right")
    return fig


def noise_gain(cmp: FrequencyComparison, axes: Sequence[Axes] | None = None) -> Figure:
    """Measurement noise -> F^: per measured signal (left) and per position noise (right)."""
    if axes is None:
        fig = Figure(figsize=(8.0, 3.4), layout="constrained")
        axs = list(fig.subplots(1, 2))
    else:
        fig, axs = _axes(axes, 2, (8.0, 3.4))
    ax_y, ax_q = axs
    for name, r in cmp.observers.items():
        unit = "N/m, q" if measures_position(name) else "N s/m, q'"
        ax_y.plot(
            r.omega,
            20 * np.log10(r.noise_magnitude),
            color=COLORS[name],
            linestyle=_STYLES[name],
            label=f"{LABELS[name]} ({unit})",
            lw=1.6,
        )
        _line(ax_q, name, r.omega, 20 * np.log10(r.position_noise_magnitude))
    for ax in (ax_y, ax_q):
        ax.set_xscale("log")
        ax.grid(True, which="both", alpha=0.3)
        ax.set_xlabel("Frequency (rad/s)")
    ax_y.set_ylabel(r"|measured signal $\to \hat F$| (dB)")
    ax_y.set_title("Noise on the signal each observer uses", fontsize=9)
    ax_q.set_ylabel(r"|position noise $\to \hat F$| (dB re N/m)")
    ax_q.set_title(r"Position noise, velocity formed as $s\,q$", fontsize=9)
    ax_y.legend(fontsize=8, loc="lower right")
    ax_q.legend(fontsize=8, loc="upper left")
    return fig


def wo_sweep(sweep: WoSweep, axes: Sequence[Axes] | None = None) -> Figure:
    """Bandwidth and phase at a fixed frequency of each observer as functions of wo."""
    fig, (ax_b, ax_p) = _axes(axes, 2, (6.4, 4.8))
    for name in sweep.bandwidth:
        _line(ax_b, name, sweep.wo, sweep.bandwidth[name])
        _line(ax_p, name, sweep.wo, sweep.phase_at_omega_deg[name])
    ax_b.set_xscale("log")
    ax_b.set_yscale("log")
    ax_b.set_ylabel("-3 dB bandwidth (rad/s)")
    ax_b.legend()
    ax_p.set_ylabel(f"Phase at {sweep.omega_ref:g} rad/s (deg)")
    ax_p.set_xlabel(r"Observer bandwidth $\omega_o$ (rad/s)")
    for ax in (ax_b, ax_p):
        ax.grid(True, which="both", alpha=0.3)
    return fig


# --- time domain -----------------------------------------------------------------------------

_CH_UNITS = {
    "x": ("x", "m", "N"), "y": ("y", "m", "N"), "theta": (r"\theta", "rad", "N m"),
    "q1": ("q_1", "rad", "N m"), "q2": ("q_2", "rad", "N m"),  # the arm's joints
}  # fmt: skip


def _run_label(r: object) -> str:
    obs = getattr(getattr(r, "observer", None), "name", "?")
    ctl = getattr(getattr(r, "controller", None), "name", "?")
    return f"{obs.upper()}+{ctl.upper()}"


def _run_color(r: object) -> str | None:
    return COLORS.get(getattr(getattr(r, "observer", None), "name", ""), None)


_REPEAT_STYLES = ("-", "--", ":", "-.")


def _run_styles(results: Sequence[object]) -> list[dict[str, object]]:
    """Colour and line style of each run: the colour is its observer's (:data:`COLORS`), the same
    in every figure; a second (third) run of the same observer, say SESO+LPD after SESO+NPD, is
    dashed (dotted) so that the two stay apart."""
    seen: dict[str | None, int] = {}
    out = []
    for r in results:
        color = _run_color(r)
        k = seen.get(color, 0) if color is not None else 0
        if color is not None:
            seen[color] = k + 1
        out.append({"color": color, "ls": _REPEAT_STYLES[k % len(_REPEAT_STYLES)]})
    return out


def xy_path(results: Sequence[object], ax: Axes | None = None) -> Figure:
    """Figs. 10/12 style: the robot's path in the plane against the reference."""
    fig, (ax,) = _axes(ax, 1, (5.0, 5.0))
    ref = results[0]
    ax.plot(ref.qd[:, 0], ref.qd[:, 1], color="k", lw=1.0, ls=":", label="reference")
    for r, st in zip(results, _run_styles(results), strict=True):
        ax.plot(r.q[:, 0], r.q[:, 1], lw=1.4, label=_run_label(r), **st)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def tracking_errors(results: Sequence[object], axes: Sequence[Axes] | None = None) -> Figure:
    """Tracking error of every channel over time, one panel per channel."""
    channels = results[0].channels
    fig, axs = _axes(axes, len(channels), (6.4, 1.9 * len(channels) + 0.6))
    styles = _run_styles(results)
    for k, ch in enumerate(channels):
        sym, unit, _ = _CH_UNITS[ch]
        for r, st in zip(results, styles, strict=True):
            axs[k].plot(r.t, r.e[:, k], lw=1.2, label=_run_label(r), **st)
        axs[k].set_ylabel(rf"$e_{{{sym}}}$ ({unit})")
        axs[k].grid(True, alpha=0.3)
    axs[0].legend(fontsize=8, ncol=2)
    axs[-1].set_xlabel("Time (s)")
    return fig


def disturbance_estimates(
    results: Sequence[object],
    channel: int = 0,
    axes: Sequence[Axes] | None = None,
    *,
    inset: bool | None = None,
    inset_ratio: float = 2.0,
) -> Figure:
    """Figs. 6-9 style: true and estimated total disturbance of one channel, and the error.

    Where one run's initial peak hides the others (TESO's peaking in Figs. 6-7: its largest
    estimation error more than ``inset_ratio`` times every other run's), the error panel gets an
    inset (``ax_e.child_axes[0]``) at the scale of the other runs, over the whole time: the peaking
    run's line leaves it, and the others' convergence, flattened at full scale, shows. ``inset``:
    None decides so, True asks for the inset whenever there are two runs or more, False never.
    """
    fig, (ax_f, ax_e) = _axes(axes, 2, (6.4, 4.8))
    r0 = results[0]
    ch = r0.channels[channel]
    sym, _, unit = _CH_UNITS[ch]
    styles = _run_styles(results)
    ax_f.plot(r0.t, r0.F[:, channel], color="k", lw=1.0, label="true F")
    errors = [r.F_hat[:, channel] - r.F[:, channel] for r in results]
    for r, e, st in zip(results, errors, styles, strict=True):
        ax_f.plot(r.t, r.F_hat[:, channel], lw=1.3, label=_run_label(r), **st)
        ax_e.plot(r.t, e, lw=1.3, label=_run_label(r), **st)
    ax_f.set_ylabel(rf"$f_{{{sym}}}$ and $\hat f_{{{sym}}}$ ({unit})")
    ax_e.set_ylabel(rf"$e_f = \hat f_{{{sym}}} - f_{{{sym}}}$ ({unit})")
    ax_e.set_xlabel("Time (s)")
    for ax in (ax_f, ax_e):
        ax.grid(True, alpha=0.3)
    ax_f.legend(fontsize=8, ncol=2)
    if inset is not False and len(results) > 1:
        _peak_inset(ax_e, results, errors, styles, inset_ratio, forced=inset is True)
    return fig


def _peak_inset(
    ax: Axes,
    results: Sequence[object],
    errors: Sequence[np.ndarray],
    styles: Sequence[dict[str, object]],
    ratio: float,
    forced: bool,
) -> None:
    """The inset of :func:`disturbance_estimates`: every run again, y at the others' scale."""
    peaks = [float(np.nanmax(np.abs(e))) if np.isfinite(e).any() else 0.0 for e in errors]
    p = int(np.argmax(peaks))
    others = [e for k, e in enumerate(errors) if k != p and np.isfinite(e).any()]
    rest = max(peaks[k] for k in range(len(peaks)) if k != p)
    if (
        not np.isfinite([peaks[p], rest]).all()
        or rest <= 0.0
        or (not forced and peaks[p] <= ratio * rest)
    ):
        return
    lo = min(0.0, *(float(np.nanmin(e)) for e in others))
    hi = max(0.0, *(float(np.nanmax(e)) for e in others))
    pad = 0.12 * (hi - lo)
    e_p = errors[p]
    below = float(np.nanmin(e_p)) < lo  # a peak down leaves the bottom free, one up the top
    box = [0.42, 0.06, 0.55, 0.4] if below else [0.42, 0.56, 0.55, 0.4]
    ins = ax.inset_axes(box)
    for r, e, st in zip(results, errors, styles, strict=True):
        ins.plot(r.t, e, lw=1.0, **st)
    lo, hi = lo - pad, hi + pad
    # In time: up to half as long again as the peaking run takes to come back for good.
    t = np.asarray(results[p].t)
    out = np.flatnonzero((e_p < lo) | (e_p > hi))
    t_end = float(t[-1]) if out.size == 0 else min(float(t[-1]), t[0] + 1.5 * (t[out[-1]] - t[0]))
    ins.set_xlim(float(t[0]), t_end if t_end > t[0] else float(t[-1]))
    ins.set_ylim(lo, hi)
    ins.tick_params(labelsize=7)
    ins.xaxis.set_major_locator(MaxNLocator(5))
    ins.grid(True, alpha=0.3)
    ins.set_title(f"zoom: the others' scale, {_run_label(results[p])} clipped", fontsize=7, pad=2)


def control_voltages(result: object, ax: Axes | None = None, limit_v: float = 24.0) -> Figure:
    """Wheel voltages u1..u3 over time, with the motors' rated voltage."""
    fig, (ax,) = _axes(ax, 1, (6.4, 3.0))
    if result.u is None:
        raise ParameterError("`result` has no wheel voltages (a single-channel run)")
    for i in range(result.u.shape[1]):
        ax.plot(result.t, result.u[:, i], lw=1.1, label=f"$u_{i + 1}$")
    for s in (-1, 1):
        ax.axhline(s * limit_v, color="0.4", ls=":", lw=0.8)
    ax.set_xlabel("Time (s)")
    ax.set_ylabel("Voltage (V)")
    ax.set_title(_run_label(result), fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=3)
    return fig


def controller_gains(result: object, axes: Sequence[Axes] | None = None) -> Figure:
    """NPD gains k_p(t) and k_d(t) per channel (constant lines for LPD)."""
    fig, (ax_p, ax_d) = _axes(axes, 2, (6.4, 4.2))
    for k, ch in enumerate(result.channels):
        sym = _CH_UNITS[ch][0]
        ax_p.plot(result.t, result.Kp[:, k], lw=1.1, label=rf"${sym}$")
        ax_d.plot(result.t, result.Kd[:, k], lw=1.1, label=rf"${sym}$")
    ax_p.set_ylabel(r"$k_p$ (1/s$^2$)")
    ax_d.set_ylabel(r"$k_d$ (1/s)")
    ax_d.set_xlabel("Time (s)")
    ax_p.set_title(_run_label(result), fontsize=9)
    for ax in (ax_p, ax_d):
        ax.grid(True, alpha=0.3)
    ax_p.legend(fontsize=8, ncol=3)
    return fig


def gain_curves(
    ee: np.ndarray,
    curves: dict[str, tuple[np.ndarray, np.ndarray]],
    axes: Sequence[Axes] | None = None,
) -> Figure:
    """Figs. 3-4: NPD gains k_p, k_d against the phase variable e e' for several settings.

    ``curves`` maps a legend label to the (k_p, k_d) arrays computed on ``ee``.
    """
    fig, (ax_p, ax_d) = _axes(axes, 2, (6.4, 4.2))
    for label, (kp, kd) in curves.items():
        ax_p.plot(ee, kp, lw=1.3, label=label)
        ax_d.plot(ee, kd, lw=1.3, label=label)
    ax_p.set_ylabel(r"$k_p$ (1/s$^2$)")
    ax_d.set_ylabel(r"$k_d$ (1/s)")
    ax_d.set_xlabel(r"$e\,\dot e$")
    for ax in (ax_p, ax_d):
        ax.grid(True, alpha=0.3)
        ax.axvline(0.0, color="0.5", lw=0.8, ls=":")
    ax_p.legend(fontsize=8)
    return fig


# --- discrete time and noise ------------------------------------------------------------------

_DESIGN_STYLES = {"zoh": "--", "euler": ":", "tustin": "-.", "current": "-", "predictive": "-"}


def discrete_bode(responses: Sequence[object], axes: Sequence[Axes] | None = None) -> Figure:
    """Discrete F -> F^ (held force, sampled plant) beside the continuous one, up to Nyquist.

    ``responses`` are :class:`omr_freq.discrete.DiscreteDisturbanceResponse` of one observer for
    several designs.
    """
    fig, (ax_m, ax_p) = _axes(axes, 2, (6.4, 5.0))
    r0 = responses[0]
    ax_m.plot(
        r0.omega, r0.continuous_magnitude_db, color="k", lw=2.0, alpha=0.35, label="continuous"
    )
    ax_p.plot(r0.omega, r0.continuous_phase_deg, color="k", lw=2.0, alpha=0.35)
    for r in responses:
        ls = _DESIGN_STYLES.get(r.design, "-")
        ax_m.plot(r.omega, r.magnitude_db, ls=ls, lw=1.3, label=r.design)
        ax_p.plot(r.omega, r.phase_deg, ls=ls, lw=1.3)
    for ax in (ax_m, ax_p):
        ax.set_xscale("log")
        ax.grid(True, which="both", alpha=0.3)
        ax.axvline(np.pi / r0.Ts, color="0.5", lw=0.8, ls=":")
    ax_m.set_ylabel(r"$|\hat F/F|$ (dB)")
    ax_m.set_title(
        f"{LABELS[r0.observer]}, $\\omega_o$ = {r0.wo:g} rad/s, "
        f"$T_s$ = {1e3 * r0.Ts:g} ms (Nyquist dotted)",
        fontsize=9,
    )
    ax_m.legend(fontsize=8)
    ax_p.set_ylabel("Phase (deg)")
    ax_p.set_xlabel("Frequency (rad/s)")
    return fig


def ts_sweep(sweep: object, omega_index: int = -1) -> Figure:
    """Phase shift against the continuous observer (at one frequency) and bandwidth ratio vs Ts,
    one column per observer, one line per discretization."""
    obs_list = list(sweep.observers)
    fig = Figure(figsize=(8.0, 4.6), layout="constrained")
    axs = fig.subplots(2, len(obs_list), sharex=True, sharey="row", squeeze=False)
    w = sweep.omega_eval[omega_index]
    for col, obs in enumerate(obs_list):
        ax_p, ax_b = axs[0, col], axs[1, col]
        cont = np.interp(w, sweep.omega_eval, sweep.continuous_phase_deg[obs])
        for design in sweep.designs:
            shift = sweep.phase_deg[design][obs][:, omega_index] - cont
            ratio = sweep.bandwidth[design][obs] / sweep.continuous_bandwidth[obs]
            ax_p.plot(
                1e3 * sweep.Ts, shift, ls=_DESIGN_STYLES.get(design, "-"), lw=1.3, label=design
            )
            ax_b.plot(1e3 * sweep.Ts, ratio, ls=_DESIGN_STYLES.get(design, "-"), lw=1.3)
        ax_p.set_title(LABELS[obs], fontsize=9)
        ax_b.set_xlabel("$T_s$ (ms)")
        for ax in (ax_p, ax_b):
            ax.grid(True, alpha=0.3)
    axs[0, 0].set_ylabel(f"Phase shift at {w:g} rad/s (deg)")
    axs[1, 0].set_ylabel("Bandwidth / continuous")
    axs[0, 0].legend(fontsize=7)
    return fig


def equal_noise(comparisons: dict[str, object], axes: Sequence[Axes] | None = None) -> Figure:
    """Bandwidth and phase lag of each observer when all pass the same measurement noise.

    ``comparisons`` maps a sensor label to an :class:`omr_freq.noise.EqualNoiseComparison`.
    """
    fig, (ax_b, ax_p) = _axes(axes, 2, (6.4, 4.6), sharex=False)
    labels = list(comparisons)
    x = np.arange(len(labels))
    width = 0.26
    for k, obs in enumerate(OBSERVER_ORDER):
        bw = [comparisons[s].bandwidth[obs] for s in labels]
        lag = [-comparisons[s].phase_deg[obs][-1] for s in labels]
        ax_b.bar(x + (k - 1) * width, bw, width, color=COLORS[obs], label=LABELS[obs])
        ax_p.bar(x + (k - 1) * width, lag, width, color=COLORS[obs])
    w = comparisons[labels[0]].omega_eval[-1]
    for ax in (ax_b, ax_p):
        ax.set_xticks(x, [s.replace("_", " ") for s in labels])
        ax.grid(True, axis="y", alpha=0.3)
    ax_b.set_ylabel("-3 dB bandwidth (rad/s)")
    ax_p.set_ylabel(f"Phase lag at {w:g} rad/s (deg)")
    ref = comparisons[labels[0]]
    ax_b.set_title(
        f"At equal noise in $\\hat F$ ({ref.reference.upper()} at $\\omega_o$ = {ref.wo_ref:g} "
        "rad/s as reference)",
        fontsize=9,
    )
    ax_b.legend(fontsize=8)
    return fig


# --- robustness --------------------------------------------------------------------------------

_INDEX_LABELS = {
    "iae_xy": "IAExy (m s)",
    "iae_theta": r"IAE$\theta$ (rad s)",
    "mae_xy": "MAExy (m)",
    "mae_theta": r"MAE$\theta$ (rad)",
}


def campaign_boxplots(
    result: object,
    metrics: Sequence[str] = tuple(_INDEX_LABELS),
    axes: Sequence[Axes] | None = None,
) -> Figure:
    """Box plots of each tracking index per observer x controller over a campaign's draws."""
    if axes is None:
        fig = Figure(figsize=(8.0, 5.2), layout="constrained")
        axs = list(fig.subplots(2, 2).ravel())[: len(metrics)]
    else:
        fig, axs = _axes(axes, len(metrics), (8.0, 5.2))
    pairs = list(result.campaign.pairs)
    labels = [f"{o.upper()}\n{c.upper()}" for o, c in pairs]
    for ax, m in zip(axs, metrics, strict=True):
        data = [result.metric(m, o, c) for o, c in pairs]
        data = [d[np.isfinite(d)] for d in data]
        bp = ax.boxplot(
            data,
            tick_labels=labels,
            patch_artist=True,
            widths=0.6,
            medianprops={"color": "k"},
            flierprops={"markersize": 2},
        )
        for patch, (o, _) in zip(bp["boxes"], pairs, strict=True):
            patch.set_facecolor(COLORS[o])
            patch.set_alpha(0.5)
        ax.set_ylabel(_INDEX_LABELS.get(m, m))
        ax.tick_params(axis="x", labelsize=7)
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle(f"{result.campaign.name}: {result.runs} randomized plants", fontsize=9)
    return fig


Pair = tuple[str, str]


def _pair_label(pair: Pair) -> str:
    return "+".join(pair).upper()


def paired_differences(
    result: object,
    metrics: Sequence[str] = ("iae_xy", "mae_xy", "iae_theta"),
    comparisons: Sequence[tuple[Pair, Pair]] = ((("seso", "npd"), ("teso", "lpd")),),
    axes: Sequence[Axes] | None = None,
) -> Figure:
    """Draw by draw: the difference of a metric between two pairs on the same perturbed plant.

    For each comparison ``(a, b)`` (observer, controller pairs of the campaign) and each metric,
    the draws' differences ``metric(a) - metric(b)`` sorted, against the share of draws: below
    the zero line pair ``a`` did better on that robot. The title gives the fraction of draws with
    a difference below zero (as :func:`~omr_freq.studies.ren2020.robustness.win_fraction`: a
    failed run, NaN, counts as not below and is left out of the curve); the dotted vertical line
    marks it. One row per comparison, one column per metric; ``axes`` in that order (row-major).
    Box plots of the pairs (:func:`campaign_boxplots`) show each pair's spread over the draws,
    not which pair won on each draw: these do.
    """
    n_rows, n_cols = len(comparisons), len(metrics)
    if n_rows == 0 or n_cols == 0:
        raise ParameterError("`metrics` and `comparisons` must each hold at least one entry")
    if axes is None:
        fig = Figure(figsize=(3.1 * n_cols + 0.6, 2.6 * n_rows + 0.5), layout="constrained")
        axs = list(fig.subplots(n_rows, n_cols, squeeze=False).ravel())
    else:
        fig, axs = _axes(axes, n_rows * n_cols, (8.0, 5.2))
    pairs = set(result.campaign.pairs)
    for a, b in comparisons:
        for pair in (a, b):
            if tuple(pair) not in pairs:
                raise ParameterError(
                    f"pair {_pair_label(pair)} is not in the campaign "
                    f"({', '.join(_pair_label(q) for q in result.campaign.pairs)})"
                )
    for row, (a, b) in enumerate(comparisons):
        for col, m in enumerate(metrics):
            ax = axs[row * n_cols + col]
            d = result.metric(m, *a) - result.metric(m, *b)
            n = d.size
            below = np.count_nonzero(d < 0) / n  # NaN < 0 is False: a failure is not a win
            ok = np.sort(d[np.isfinite(d)])
            share = (np.arange(ok.size) + 0.5) / n
            ax.plot(share, ok, color="k", lw=1.2)
            ax.fill_between(share, ok, 0.0, where=ok < 0, color=COLORS[a[0]], alpha=0.45,
                            label=f"{_pair_label(a)} lower", interpolate=True)  # fmt: skip
            other = COLORS[b[0]] if b[0] != a[0] else "0.6"  # the same observer: grey
            ax.fill_between(share, ok, 0.0, where=ok > 0, color=other, alpha=0.45,
                            label=f"{_pair_label(b)} lower", interpolate=True)  # fmt: skip
            ax.axhline(0.0, color="k", lw=0.8, ls="-")
            ax.axvline(below, color="0.4", lw=0.8, ls=":")
            ax.set_xlim(0.0, 1.0)
            failed = n - ok.size
            extra = f", {failed} failed" if failed else ""
            ax.set_title(
                f"{_pair_label(a)} $-$ {_pair_label(b)}\n"
                f"{_pair_label(a)} lower on {100 * below:.1f} % of {n} draws{extra}",
                fontsize=8,
            )
            ax.set_ylabel(rf"$\Delta$ {_INDEX_LABELS.get(m, m)}", fontsize=8)
            ax.grid(True, alpha=0.3)
            if row == n_rows - 1:
                ax.set_xlabel("share of draws (sorted by the difference)")
            if col == 0:
                ax.legend(fontsize=7, loc="best")
    fig.suptitle(
        f"{result.campaign.name}: paired differences on the same {result.runs} randomized plants",
        fontsize=9,
    )
    return fig


# --- the robot as built ---------------------------------------------------------------------

_SWEEP_LABELS = {
    "Ts": ("Sample time (ms)", 1e3),
    "delay_samples": ("Delay (samples)", 1.0),
    "sigma_xy_mm": ("Position noise (mm)", 1.0),
    "cutoff_rad_s": ("Velocity filter cut-off (rad/s)", 1.0),
    "coulomb_n": ("Coulomb friction per wheel (N)", 1.0),
    "mismatch": ("Model mismatch (relative)", 1.0),
}


def _mark_refused(ax: Axes, sw: object, scale: float) -> None:
    """Mark the values where a run was refused (its linearized loop is unstable: x) or diverged
    (square) near the bottom of the axes, with the pairs named above, so that the missing ratio
    is not a silent gap. A refused point breaks every ratio line, so its column is free."""
    kinds = (("unstable", "x", "unstable, refused"), ("diverged", "s", "diverged"))
    for attr, marker, word in kinds:
        mask = np.asarray(getattr(sw, attr))
        for k in np.flatnonzero(mask.any(axis=0)):
            x = scale * sw.values[k]
            names = ", ".join(f"{o.upper()}+{c.upper()}" for (o, c), m in zip(sw.pairs, mask[:, k],
                              strict=True) if m)  # fmt: skip
            trf = ax.get_xaxis_transform()  # x in data, y as a fraction of the axes
            ax.plot([x], [0.05], ls="none", marker=marker, ms=8, mew=2.0, color="k", transform=trf,
                    label=f"{names} {word}")  # fmt: skip
            ax.text(x, 0.1, f"{names}\n{word}", transform=trf, rotation=90, ha="center",
                    va="bottom", fontsize=7)  # fmt: skip
            ax.margins(x=0.1)  # room for a mark at the end of the sweep


def sensitivity_sweeps(sweeps: dict[str, object]) -> Figure:
    """TESO+LPD / SESO+NPD ratio of each tracking index along each sweep (> 1: SESO+NPD better).

    ``sweeps`` maps a parameter name to an :class:`omr_freq.sensitivity.Sweep`. A value at which
    a pair's run was refused as linearly unstable (``Sweep.unstable``) is marked x, one that
    diverged (``Sweep.diverged``) with a square, each labelled with the pair: there the ratio is
    missing.
    """
    n = len(sweeps)
    cols = 3
    rows = (n + cols - 1) // cols
    fig = Figure(figsize=(9.0, 2.8 * rows + 0.4), layout="constrained")
    axs = fig.subplots(rows, cols, squeeze=False, sharey=True).ravel()
    for ax, (param, sw) in zip(axs, sweeps.items(), strict=False):
        label, scale = _SWEEP_LABELS.get(param, (param, 1.0))
        ratio = sw.advantage
        for k, name in enumerate(sw.index_names):
            ax.plot(
                scale * sw.values,
                ratio[:, k],
                marker="o",
                ms=3,
                lw=1.2,
                label=_INDEX_LABELS.get(name, name).split(" (")[0],
            )
        ax.axhline(1.0, color="k", lw=0.8, ls=":")
        _mark_refused(ax, sw, scale)
        ax.set_xlabel(label)
        ax.grid(True, alpha=0.3)
    for ax in axs[n:]:
        ax.set_visible(False)
    for r in range(rows):
        axs[r * cols].set_ylabel("TESO+LPD / SESO+NPD")
    axs[0].legend(fontsize=7)
    return fig


@dataclass(frozen=True)
class OverviewPlot:
    """What :func:`simulation_overview` drew, in the manner of python-control's ``ControlPlot``.

    Attributes
    ----------
    figure
        The Figure holding the axes.
    axes
        The four Axes, top to bottom: tracking error, disturbance and estimate, gains, input.
    lines
        The Line2D of each row (those of its twin axes included), one tuple per Axes.
    twins
        Per row, the twin Axes drawn on the right with the second unit (theta's rad or N m, the
        derivative gain's 1/s), or None where the row has one unit.
    """

    figure: Figure
    axes: tuple[Axes, ...]
    lines: tuple[tuple[Line2D, ...], ...]
    twins: tuple[Axes | None, ...] = ()

    def savefig(self, path: str | Path, name: str = "path") -> Path:
        """Write the figure (:func:`save`)."""
        return save(self.figure, path, name)

    def _repr_png_(self) -> bytes:
        """Jupyter shows the plot as its figure."""
        import io

        buf = io.BytesIO()
        self.figure.savefig(buf, format="png", dpi=100)
        return buf.getvalue()


_SYMBOLS = {"x": "x", "y": "y", "theta": r"\theta"}


def _split_rows(
    ax: Axes, groups: Sequence[tuple[str, Sequence[tuple[np.ndarray, np.ndarray, str, str, str]]]]
) -> tuple[list[Line2D], Axes | None]:
    """Draw each (ylabel, curves) group of one row on its own y axis: the first on ``ax``, a
    second (another unit) on a twin axis at the right. A curve is (t, y, style, label, color)."""
    groups = [g for g in groups if g[1]]
    lines: list[Line2D] = []
    twin = None
    for k, (ylabel, curves) in enumerate(groups[:2]):
        target = ax if k == 0 else ax.twinx()
        if k == 1:
            twin = target
        for t, y, style, label, color in curves:
            (line,) = target.plot(t, y, style, label=label, color=color, lw=1.2)
            lines.append(line)
        target.set_ylabel(ylabel)
    if lines:
        (twin or ax).legend(handles=lines, fontsize="small", ncols=3, loc="best")  # on top
    return lines, twin


def simulation_overview(
    result: object,
    channel: str | None = None,
    *,
    ax: Sequence[Axes] | None = None,
    axes: Sequence[Axes] | None = None,
    title: str | None = None,
) -> OverviewPlot:
    """Tracking error, disturbance and estimate, gains and input of one run (four stacked rows).

    One unit per y axis: x and y (m, N) on the left, theta (rad, N m) on a twin axis at the
    right; k_p (1/s^2) left and k_d (1/s) right; wheel voltages in V (robot) or tau (channel).

    Parameters
    ----------
    result
        A :class:`~omr_freq.sim.result.SimulationResult`.
    channel
        One channel only (default: all of them).
    ax, axes
        Four Axes to draw into (either name, as python-control's plots take ``ax``); default a
        new Figure. Nothing else is created but the twin axes of a row with two units.
    title
        Default: the run's label, observer and controller.

    Returns
    -------
    OverviewPlot
        ``.figure``, ``.axes``, ``.lines`` (and ``.twins``); ``.figure`` is what the earlier
        Figure-returning version gave.
    """
    if ax is not None and axes is not None:
        raise ParameterError("give `ax` or `axes`, not both")
    r = result
    given = ax if ax is not None else axes
    fig, axs = _axes(given, 4, (7.0, 8.0))
    cols = range(len(r.channels)) if channel is None else [r.index(channel)]
    lin = [j for j in cols if r.channels[j] != "theta"]
    rot = [j for j in cols if r.channels[j] == "theta"]

    def sym(j: int) -> str:
        return _SYMBOLS[r.channels[j]]

    def names(js: Sequence[int], fmt: str) -> str:
        return ", ".join(fmt.format(s=sym(j)) for j in js)

    fhat, tau = r"$F_{s}$, $\hat F_{s}$", r"$\tau_{s}$"
    e_row, f_row, tau_row = [], [], []
    for js, (u_q, u_f) in ((lin, ("m", "N")), (rot, ("rad", "N m"))):
        e_row.append((f"{names(js, '$e_{s}$')} ({u_q})", []))
        f_row.append((f"{names(js, fhat)} ({u_f})", []))
        tau_row.append((f"{names(js, tau)} ({u_f})", []))
        for j in js:
            s, color = sym(j), f"C{j}"
            e_row[-1][1].append((r.t, r.e[:, j], "-", f"$e_{{{s}}}$", color))
            f_row[-1][1].append((r.t, r.F[:, j], "-", f"$F_{{{s}}}$", color))
            f_row[-1][1].append((r.t, r.F_hat[:, j], "--", rf"$\hat F_{{{s}}}$", color))
            tau_row[-1][1].append((r.t, r.tau[:, j], "-", rf"$\tau_{{{s}}}$", color))
    kp = [(r.t, r.Kp[:, j], "-", f"$k_{{p,{sym(j)}}}$", f"C{j}") for j in cols]
    kd = [(r.t, r.Kd[:, j], ":", f"$k_{{d,{sym(j)}}}$", f"C{j}") for j in cols]
    gain_row = [(r"$k_p$ (1/s$^2$)", kp), (r"$k_d$ (1/s)", kd)]
    if r.u is not None:
        wheels = [(r.t, r.u[:, i], "-", f"$u_{i + 1}$", f"C{i}") for i in range(r.u.shape[1])]
        input_row = [("wheel voltage $u_i$ (V)", wheels)]
    else:
        input_row = tau_row
    rows = [e_row, f_row, gain_row, input_row]
    lines, twins = [], []
    for a, groups in zip(axs, rows, strict=True):
        row_lines, twin = _split_rows(a, groups)
        lines.append(tuple(row_lines))
        twins.append(twin)
        a.grid(True, alpha=0.3)
    for a in axs[:-1]:
        if a.get_shared_x_axes().joined(a, axs[-1]):
            a.tick_params(labelbottom=False)
    axs[-1].set_xlabel("Time $t$ (s)")
    if title is None:
        obs, ctrl = r.observer, r.controller
        what = f"{obs.name.upper() if obs else '?'} + {ctrl.name.upper() if ctrl else '?'}"
        kind = "sampled" if getattr(r, "is_sampled", False) else "continuous"
        title = f"{r.label or 'simulation'}: {what} ({kind}, {getattr(r, 'backend', '?')})"
    axs[0].set_title(title, fontsize=10)
    return OverviewPlot(fig, tuple(axs), tuple(lines), tuple(twins))


FIGURE_SUFFIXES = (".png", ".svg", ".pdf")


def save(fig: Figure, path: str | Path, name: str = "path") -> Path:
    """Write ``fig`` to ``path`` (format from the suffix: png, svg or pdf), whole or not at all."""
    path = check_writable(path, name, FIGURE_SUFFIXES)
    fmt = path.suffix.lower().lstrip(".")
    with atomic_path(path, name) as tmp:
        fig.savefig(tmp, format=fmt, dpi=200 if fmt == "png" else None)
    return path


#: How long :func:`save_many` waits for its child after drawing its own half: this many times its
#: own drawing time (both halves are about as long), and at least :data:`CHILD_MIN_WAIT_S`.
CHILD_GRACE = 3.0
CHILD_MIN_WAIT_S = 30.0


def save_many(
    figs: Mapping[str, Figure], directory: str | Path, suffix: str = "svg"
) -> dict[str, Path]:
    """Write every figure of ``figs`` to ``directory/KEY.SUFFIX``; returns the paths by key.

    Drawing is most of a report's figure time (0.1-1 s per figure, in matplotlib) and each figure
    is independent, so on Linux with more than one core a forked child draws every second figure
    while this process draws the others (the child shares the figures without copying them) and
    says through a pipe which ones it wrote. A figure it did not write (it failed, or it was
    still busy :data:`CHILD_GRACE` times this process's own drawing time after it and was
    stopped) is drawn again here, so an error is raised from this process; where the fork fails,
    this process draws them all.
    """
    directory = Path(directory)
    paths = {key: directory / f"{key}.{suffix}" for key in figs}
    items = list(figs.items())
    theirs, ours = items[1::2], items[0::2]
    child = None
    if len(items) > 1 and sys.platform == "linux" and (os.cpu_count() or 1) > 1:
        child = _fork_saver(theirs, paths)
    if child is None:
        theirs, ours = [], items
    start = time.perf_counter()
    written: set[str] = set()
    try:
        for key, fig in ours:
            save(fig, paths[key])
    finally:
        if child is not None:
            own = time.perf_counter() - start
            written = _reap(*child, deadline=time.perf_counter() + CHILD_GRACE * own)
    for key, fig in theirs:
        if key not in written:
            for stale in directory.glob(f".{paths[key].name}.*.tmp"):  # a stopped child's
                stale.unlink(missing_ok=True)
            save(fig, paths[key])
    return paths


def _fork_saver(items: list[tuple[str, Figure]], paths: dict[str, Path]) -> tuple[int, int] | None:
    """A forked child that saves ``items`` and writes each key to a pipe once its file is whole;
    (pid, the pipe's read end), or None if the fork failed."""
    r, w = os.pipe()
    try:
        pid = os.fork()
    except OSError:
        os.close(r)
        os.close(w)
        return None
    if pid == 0:  # the child: draw, then leave at once (no atexit handlers of the parent's)
        code = 0
        try:
            os.close(r)
            for key, fig in items:
                save(fig, paths[key])
                os.write(w, f"{key}\n".encode())
        except BaseException:  # the parent draws the rest and raises its error
            code = 1
        finally:
            os._exit(code)
    os.close(w)
    return pid, r


def _reap(pid: int, pipe: int, deadline: float) -> set[str]:
    """Wait for the child ``pid`` until ``deadline`` (perf_counter, at least CHILD_MIN_WAIT_S from
    now) and stop it if it is still running then (a child can only hang on a lock another
    thread of this process held at the fork); the keys it reported written."""
    deadline = max(deadline, time.perf_counter() + CHILD_MIN_WAIT_S)
    try:
        while not os.waitpid(pid, os.WNOHANG)[0]:
            if time.perf_counter() > deadline:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                break
            time.sleep(0.005)
    except ChildProcessError:  # reaped elsewhere (SIGCHLD ignored): the pipe still tells
        pass
    with os.fdopen(pipe, "rb") as fh:  # the child has exited: the pipe ends here
        return set(fh.read().decode().splitlines())
