"""The names of the discrete observers and the sample-time check: what a loop's description needs
of :mod:`omr_freq.observers.discrete` without importing it (and python-control with it)."""

from __future__ import annotations

from typing import Literal, get_args

from omr_freq.errors import check_positive

__all__ = ["DESIGNS", "FORMS", "METHODS", "Design", "Form", "Method", "check_Ts"]

Method = Literal["zoh", "euler", "tustin"]
Form = Literal["current", "predictive"]
Design = Literal["zoh", "euler", "tustin", "current", "predictive"]
#: Discretizations of the continuous realization.
METHODS: tuple[Method, ...] = get_args(Method)
#: Forms of the direct discrete design.
FORMS: tuple[Form, ...] = get_args(Form)
#: Every discrete observer :mod:`omr_freq.observers.discrete` builds.
DESIGNS: tuple[Design, ...] = (*METHODS, *FORMS)


def check_Ts(Ts: object) -> float:
    """Validate a sample time ``Ts`` in s (positive and finite) and return it as a float."""
    return check_positive("Ts", Ts, "s")
