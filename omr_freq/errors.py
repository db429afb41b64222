"""Exceptions of omr_freq.

Bad parameters raise a :class:`ParameterError` (a ``ValueError``); a failed computation or
simulation raises a subclass of ``RuntimeError``. All share the base :class:`OmrFreqError`, so a
caller (the CLI among them) can catch everything the toolkit raises on purpose in one clause.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

__all__ = [
    "CampaignError",
    "CampaignInterrupted",
    "CheckpointError",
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


class CheckpointError(ParameterError):
    """A campaign checkpoint cannot be used: corrupted, not a checkpoint, in use, or written by
    another campaign (the message says what differs and the fix)."""


class CampaignError(OmrFreqError, RuntimeError):
    """A chunk of a campaign failed every attempt (a lost worker, an unexpected exception).

    Parameters
    ----------
    message
        What failed, the runs of the chunk, the cause and what was kept.
    chunk
        Index of the chunk.
    runs
        ``(first, last + 1)``: the run indices of the chunk.
    attempts
        How many times the chunk was tried.
    runs_done
        Runs completed (and, with a checkpoint, kept) when the campaign stopped.
    """

    def __init__(
        self,
        message: str,
        chunk: int = -1,
        runs: tuple[int, int] = (0, 0),
        attempts: int = 0,
        runs_done: int = 0,
    ) -> None:
        self.chunk = chunk
        self.runs = runs
        self.attempts = attempts
        self.runs_done = runs_done
        super().__init__(message)

    def __reduce__(self) -> tuple[type, tuple[object, ...]]:
        return (type(self), (str(self), self.chunk, self.runs, self.attempts, self.runs_done))


class CampaignInterrupted(KeyboardInterrupt):
    """A campaign stopped by SIGINT or SIGTERM; what was completed is kept in its checkpoint.

    A ``KeyboardInterrupt`` (not an :class:`OmrFreqError`), so ``except Exception`` does not
    swallow an interrupt. ``signum`` is the signal, ``runs_done`` of ``runs`` completed, and
    ``checkpoint`` the file that keeps them (None: nothing kept).
    """

    def __init__(
        self, signum: int, runs_done: int = 0, runs: int = 0, checkpoint: str | None = None
    ) -> None:
        self.signum = signum
        self.runs_done = runs_done
        self.runs = runs
        self.checkpoint = checkpoint
        super().__init__(f"interrupted by signal {signum}: {runs_done} of {runs} runs done")

    @property
    def exit_code(self) -> int:
        """128 + the signal number (130 for SIGINT, 143 for SIGTERM), as a shell reports it."""
        return 128 + int(self.signum)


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


def check_choice(
    name: str, value: object, choices: Iterable[str], *, ignore_case: bool = False
) -> str:
    """Return ``value`` if it is one of ``choices``, else raise a :class:`ParameterError`.

    Parameters
    ----------
    name
        The argument's name, shown in backticks in the message.
    value
        The value to check.
    choices
        The accepted values.
    ignore_case
        Also accept a string that equals one choice ignoring case (``"TESO"`` for ``"teso"``)
        and return that choice, the canonical spelling: callers store the returned value. An
        exact match always wins; a value that matches several choices only ignoring case
        (``"TS"`` among ``"Ts"`` and ``"ts"``) is refused as ambiguous.

    Returns
    -------
    str
        ``value`` as a string, or with ``ignore_case`` the choice it matched.

    Raises
    ------
    ParameterError
        If ``value`` is none of ``choices`` (the message lists them), or matches several of them
        ignoring case.
    """
    options = tuple(choices)
    if value in options:
        return str(value)
    listed = ", ".join(repr(c) for c in options)
    if ignore_case and isinstance(value, str):
        folded = value.casefold()
        matches = [c for c in options if isinstance(c, str) and c.casefold() == folded]
        if len(matches) == 1:
            return matches[0]
        if matches:
            raise ParameterError(
                f"`{name}` = {value!r} is ambiguous: it matches "
                f"{', '.join(repr(c) for c in matches)} ignoring case; spell one exactly"
            )
        raise ParameterError(f"`{name}` must be one of {listed} (any case), got {value!r}")
    raise ParameterError(f"`{name}` must be one of {listed}, got {value!r}")
