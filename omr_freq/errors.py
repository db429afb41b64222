"""Exceptions of omr_freq.

Bad parameters raise a :class:`ParameterError` (a ``ValueError``); a failed computation or
simulation raises a subclass of ``RuntimeError``. All share the base :class:`OmrFreqError`, so a
caller (the CLI among them) can catch everything the toolkit raises on purpose in one clause.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

__all__ = [
    "OmrFreqError",
    "ParameterError",
    "ReportError",
    "SimulationError",
    "SymbolicError",
    "UnstableLoopError",
    "check_choice",
    "check_positive",
]


class OmrFreqError(Exception):
    """Base class of every error raised on purpose by omr_freq."""


class ParameterError(OmrFreqError, ValueError):
    """A parameter is out of its domain; the message names it, its value and the fix."""


class SymbolicError(OmrFreqError, ValueError):
    """A symbolic expression cannot cross to numerics (for example, leftover free symbols)."""


class UnstableLoopError(ParameterError):
    """The linearized sampled-data loop is unstable at the requested sample time ``Ts``.

    Raised before a run starts (see :func:`omr_freq.sampled.sampled_loop_stability`); the message
    names ``Ts``, ``wo``, the spectral radius and the largest stable ``Ts``.

    Parameters
    ----------
    message
        What is wrong and the fix.
    Ts
        The sample time asked for, in s.
    wo
        The observer bandwidth in rad/s.
    spectral_radius
        Largest |pole| of the linearized closed loop (> 1: unstable).
    largest_stable_Ts
        The largest sample time in s below which the loop is stable, or None if none was found.
    """

    def __init__(
        self,
        message: str,
        Ts: float = math.nan,
        wo: float = math.nan,
        spectral_radius: float = math.nan,
        largest_stable_Ts: float | None = None,
    ) -> None:
        self.Ts = Ts
        self.wo = wo
        self.spectral_radius = spectral_radius
        self.largest_stable_Ts = largest_stable_Ts
        super().__init__(message)

    def __reduce__(self) -> tuple[type, tuple[object, ...]]:
        # Picklable across process pools with its attributes.
        return (
            type(self),
            (str(self), self.Ts, self.wo, self.spectral_radius, self.largest_stable_Ts),
        )


class SimulationError(OmrFreqError, RuntimeError):
    """A simulation failed or diverged.

    Parameters
    ----------
    message
        What went wrong.
    t
        Simulation time in s at which it went wrong, if known.
    """

    def __init__(self, message: str, t: float | None = None) -> None:
        self.t = t
        super().__init__(message if t is None else f"{message} (at t = {t:.6g} s)")


class ReportError(OmrFreqError, RuntimeError):
    """The PDF report could not be built; no partial file is left behind."""


def check_positive(name: str, value: object, unit: str = "", allow_zero: bool = False) -> float:
    """Return ``value`` as a float if it is a positive (or, with ``allow_zero``, non-negative)
    finite real number, else raise.

    Parameters
    ----------
    name
        The argument's name, shown in backticks in the message.
    value
        The value to check: a Python or NumPy real number (``bool`` is refused).
    unit
        Unit for the message (for example ``"rad/s"``).
    allow_zero
        Accept 0 as well.

    Raises
    ------
    ParameterError
        If ``value`` is not a real, finite number in the allowed range.
    """
    import numpy as np

    kind = "non-negative" if allow_zero else "positive"
    unit_txt = f" in {unit}" if unit else ""
    if isinstance(value, bool | np.bool_) or not isinstance(
        value, int | float | np.integer | np.floating
    ):
        raise ParameterError(
            f"`{name}` must be a {kind} finite number{unit_txt}, got {value!r} "
            f"of type {type(value).__name__}"
        )
    fvalue = float(value)
    if not math.isfinite(fvalue) or fvalue < 0.0 or (fvalue == 0.0 and not allow_zero):
        raise ParameterError(f"`{name}` must be a {kind} finite number{unit_txt}, got {fvalue!r}")
    return fvalue


def check_choice(name: str, value: object, choices: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``choices``, else raise a :class:`ParameterError`."""
    options = tuple(choices)
    if value not in options:
        listed = ", ".join(repr(c) for c in options)
        raise ParameterError(f"`{name}` must be one of {listed}, got {value!r}")
    return str(value)
