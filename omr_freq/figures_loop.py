"""Figures of the loop analysis: margins, S and T, the wo trade-off, the delay limits.

Results in (:mod:`omr_freq.margins`, :mod:`omr_freq.tuning`, :mod:`omr_freq.claims_loop`), a
matplotlib ``Figure`` out; nothing here computes a model quantity beyond evaluating the stored
loop on a plotting grid. Save with :func:`omr_freq.figures.save`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from omr_freq.errors import ParameterError
from omr_freq.figures import COLORS, LABELS

__all__ = ["delay_limits_figure", "sensitivity_figure", "tradeoff_figure"]

_STYLES = {"teso": "-", "reso": "--", "seso": "-."}


def _omega(m: object) -> np.ndarray:
    hi = 1e3 if m.Ts is None else 0.999 * math.pi / m.Ts  # type: ignore[attr-defined]
    return np.logspace(-2, math.log10(hi), 800)


def sensitivity_figure(margins: Sequence[object]) -> Figure:
    """|S| and |T| in dB per channel (columns), one line per observer; peaks marked.

    ``margins``: :class:`~omr_freq.margins.LoopMargins` of stable loops (one channel may repeat
    over observers; y is left out when x is there, the two loops being the same).
    """
    stable = [m for m in margins if m.stable]  # type: ignore[attr-defined]
    if not stable:
        raise ParameterError(
            "`margins` holds no stable loop: S and T of an unstable loop mean nothing"
        )
    channels = list(dict.fromkeys(m.channel for m in stable))  # type: ignore[attr-defined]
    if "x" in channels and "y" in channels:
        channels.remove("y")
    fig = Figure(figsize=(4.2 * len(channels), 5.2), layout="constrained")
    axs = fig.subplots(2, len(channels), sharex=True, squeeze=False)
    for j, ch in enumerate(channels):
        for m in (m for m in stable if m.channel == ch):  # type: ignore[attr-defined]
            w = _omega(m)
            S, T = m.sensitivities(w)  # type: ignore[attr-defined]
            for row, (vals, peak, w_peak) in enumerate(
                (
                    (S, m.sensitivity_peak, m.sensitivity_peak_rad_s),  # type: ignore[attr-defined]
                    (
                        T,
                        m.complementary_sensitivity_peak,  # type: ignore[attr-defined]
                        m.complementary_sensitivity_peak_rad_s,
                    ),  # type: ignore[attr-defined]
                )
            ):
                ax = axs[row, j]
                ax.semilogx(
                    w,
                    20 * np.log10(np.abs(vals)),
                    color=COLORS[m.observer],
                    linestyle=_STYLES[m.observer],
                    label=LABELS[m.observer],
                )  # type: ignore[attr-defined]
                if w[0] <= w_peak <= w[-1]:  # a peak at infinity (|S| -> 1) is not marked
                    ax.plot([w_peak], [20 * math.log10(peak)], "o", color=COLORS[m.observer], ms=4)  # type: ignore[attr-defined]
        axs[0, j].set_title(f"channel {ch}")
        axs[0, j].set_ylabel("|S| (dB)")
        axs[1, j].set_ylabel("|T| (dB)")
        axs[1, j].set_xlabel("omega (rad/s)")
        for ax in axs[:, j]:
            ax.axhline(0.0, color="0.6", lw=0.8)
            ax.grid(True, which="both", alpha=0.3)
    axs[0, 0].legend(fontsize=8)
    return fig


def tradeoff_figure(
    tradeoffs: Sequence[object], results: Sequence[object] = (), constraints: object = None
) -> Figure:
    """Delay margin, phase margin and F^ noise std against wo, one line per observer.

    ``tradeoffs``: :class:`~omr_freq.tuning.TradeOff`; ``results``: the
    :class:`~omr_freq.tuning.TuningResult` chosen on them (marked); ``constraints``: a
    :class:`~omr_freq.tuning.Constraints` drawn as dashed limits.
    """
    if not tradeoffs:
        raise ParameterError("`tradeoffs` must hold at least one TradeOff")
    fig = Figure(figsize=(6.5, 7.0), layout="constrained")
    axs = fig.subplots(3, 1, sharex=True)
    panels = (
        ("delay_margin_s", "delay margin (s)", "min_delay_margin_s"),
        ("phase_margin_deg", "phase margin (deg)", "min_phase_margin_deg"),
        ("noise_std_N", "std of F^ (N)", "max_noise_std_N"),
    )
    for ax, (attr, label, cname) in zip(axs, panels, strict=True):
        for t in tradeoffs:
            y = np.where(t.stable, getattr(t, attr), np.nan)  # type: ignore[attr-defined]
            ax.plot(
                t.wo,
                y,
                color=COLORS[t.observer],
                linestyle=_STYLES[t.observer],  # type: ignore[attr-defined]
                label=LABELS[t.observer],
            )  # type: ignore[attr-defined]
        for r in results:
            ax.axvline(r.wo, color=COLORS[r.observer], lw=0.8, alpha=0.7)  # type: ignore[attr-defined]
        bound = None if constraints is None else getattr(constraints, cname)
        if bound is not None:
            ax.axhline(bound, color="k", linestyle=":", lw=1.0)
        ax.set_ylabel(label)
        ax.set_xscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axs[0].set_yscale("log")
    axs[2].set_yscale("log")
    axs[2].set_xlabel("wo (rad/s)  (PD: kp = 32 (wo/5)^2, kd = 5.02 (wo/5))")
    axs[0].legend(fontsize=8)
    t0 = tradeoffs[0]
    axs[0].set_title(
        f"Ts = {1e3 * t0.Ts:g} ms, position noise {t0.noise_mm:g} mm; vertical "  # type: ignore[attr-defined]
        "lines: the chosen wo",
        fontsize=9,
    )
    return fig


def delay_limits_figure(limits: Sequence[object]) -> Figure:
    """Predicted against simulated first lost delay (samples), per observer and case."""
    if not limits:
        raise ParameterError("`limits` must hold at least one DelayLimit")
    cases = list(dict.fromkeys(lim.case for lim in limits))  # type: ignore[attr-defined]
    fig = Figure(figsize=(7.0, 3.4), layout="constrained")
    ax = fig.subplots()
    width = 0.8 / max(len(cases), 1)
    observers = list(dict.fromkeys(lim.observer for lim in limits))  # type: ignore[attr-defined]
    for k, case in enumerate(cases):
        for i, o in enumerate(observers):
            lim = next((x for x in limits if x.case == case and x.observer == o), None)  # type: ignore[attr-defined]
            if lim is None:
                continue
            x = i + (k - (len(cases) - 1) / 2) * width
            sim = lim.simulated_samples  # type: ignore[attr-defined]
            ax.bar(
                x,
                np.nan if sim is None else sim,
                width * 0.9,
                color=COLORS[o],
                alpha=0.35 + 0.3 * k,
                label=case if i == 0 else None,
            )
            ax.plot([x - width / 2, x + width / 2], [lim.predicted_samples] * 2, "k-", lw=1.5)  # type: ignore[attr-defined]
            ax.plot([x], [lim.rotating_samples], "kv", ms=4)  # type: ignore[attr-defined]
    ax.set_xticks(range(len(observers)), [LABELS[o] for o in observers])
    ax.set_ylabel("first lost delay (samples)")
    ax.set_title(
        "bars: simulated; line: margin prediction; triangle: with the turning body", fontsize=9
    )
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(True, axis="y", alpha=0.3)
    return fig
