"""RobotParams: the paper's values, the derived constants p0, p1, p2 and M, and input validation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from omr_freq.errors import OmrFreqError, ParameterError
from omr_freq.params import CHANNELS, OBSERVERS, RobotParams, check_wo

# Sec. 4.2 of the paper (also used in the experiments of Sec. 5), typed from EQUATIONS.md.
PAPER = {
    "m": 19.1,
    "Iv": 0.65,
    "r": 0.05,
    "L0": 0.25,
    "I0": 1.47e-5,
    "b0": 1.0e-8,
    "kb": 0.02076,
    "kt": 0.0259,
    "Ra": 1.53,
    "n": 71.0,
}
POSITIVE_FIELDS = ("m", "Iv", "r", "L0", "I0", "kb", "kt", "Ra", "n")

# The derived constants differ from the module's only in the order of floating-point operations:
# a few ulp, so 1e-14 relative.
RTOL_ARITH = 1e-14


def test_defaults_are_the_papers_values(params: RobotParams) -> None:
    for name, value in PAPER.items():
        assert getattr(params, name) == value, (
            f"default `{name}` is {getattr(params, name)!r}, the paper gives {value!r}"
        )
    assert {f.name for f in dataclasses.fields(RobotParams)} == set(PAPER), (
        "RobotParams fields differ from the paper's parameter list"
    )


def test_p0_p1_p2_against_independent_arithmetic(params: RobotParams) -> None:
    m, r, L0, I0, b0, kb, kt, Ra, n = (
        PAPER[k] for k in ("m", "r", "L0", "I0", "b0", "kb", "kt", "Ra", "n")
    )
    p0 = (n * n) * I0 / (r * r)
    p1 = (n * n) / (r * r) * b0 + (n * n) * kt * kb / (Ra * r * r)
    p2 = n * kt / r / Ra
    for name, expected in (("p0", p0), ("p1", p1), ("p2", p2)):
        got = getattr(params, name)
        assert math.isclose(got, expected, rel_tol=RTOL_ARITH), (
            f"`{name}` = {got!r}, the paper's formula gives {expected!r}"
        )
    M_expected = [1.5 * p0 + m, 1.5 * p0 + m, 3.0 * p0 * L0 * L0 + PAPER["Iv"]]
    np.testing.assert_allclose(
        params.M_diag, M_expected, rtol=RTOL_ARITH, err_msg="M_diag differs from Eq. (1)'s M"
    )


def test_derived_constants_on_exact_numbers() -> None:
    # Small integers and powers of two are exact in binary: the formulas must give exact results.
    p = RobotParams(m=3.0, Iv=5.0, r=2.0, L0=0.5, I0=8.0, b0=1.0, kb=3.0, kt=2.0, Ra=4.0, n=4.0)
    assert p.p0 == 4.0**2 * 8.0 / 2.0**2 == 32.0, f"p0 = n^2 I0 / r^2 should be 32, got {p.p0}"
    assert p.p1 == 16.0 / 4.0 * (1.0 + 2.0 * 3.0 / 4.0) == 10.0, (
        f"p1 = (n^2/r^2)(b0 + kt kb/Ra) should be 10, got {p.p1}"
    )
    assert p.p2 == 4.0 * 2.0 / (2.0 * 4.0) == 1.0, f"p2 = n kt/(r Ra) should be 1, got {p.p2}"
    assert p.M_diag.tolist() == [51.0, 51.0, 29.0], (
        f"M_diag should be [1.5*32+3, 1.5*32+3, 3*32*0.25+5] = [51, 51, 29], got {p.M_diag}"
    )


def test_b0_zero_is_allowed() -> None:
    p = RobotParams(b0=0.0)
    assert p.b0 == 0.0, "b0 = 0 (no viscous friction) must be accepted"
    assert math.isclose(p.p1, p.n**2 / p.r**2 * p.kt * p.kb / p.Ra, rel_tol=RTOL_ARITH), (
        "with b0 = 0, p1 must reduce to the back-EMF term"
    )


@pytest.mark.parametrize("channel", CHANNELS)
def test_M_channel_matches_M_diag(params: RobotParams, channel: str) -> None:
    got = params.M_channel(channel)
    assert got == params.M_diag[CHANNELS.index(channel)], f"M_channel({channel!r}) = {got}"


def test_frozen(params: RobotParams) -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.m = 1.0  # type: ignore[misc]


def test_observers_in_paper_order() -> None:
    assert OBSERVERS == ("teso", "reso", "seso"), f"OBSERVERS = {OBSERVERS}"


@pytest.mark.parametrize("name", (*POSITIVE_FIELDS, "b0"))
@pytest.mark.parametrize("kind", ["float32", "int64"])
def test_numpy_scalars_accepted_like_python_numbers(name: str, kind: str) -> None:
    # Values from numpy arrays (np.float32, np.int64) must behave like the Python numbers they hold.
    value = np.float32(PAPER[name]) if kind == "float32" else np.int64(max(1, round(PAPER[name])))
    p = RobotParams(**{name: value})
    assert getattr(p, name) == float(value), f"`{name}` = {value!r} not stored as a float"
    assert type(getattr(p, name)) is float, f"`{name}` stored as {type(getattr(p, name))}"


BAD_POSITIVE = [0.0, -1.0, float("nan"), float("inf"), "5", None, True]
BAD_ROBOT = [
    *[({name: v}, ParameterError, f"`{name}`") for name in POSITIVE_FIELDS for v in BAD_POSITIVE],
    ({"b0": -1e-9}, ParameterError, "`b0`"),
    ({"b0": float("nan")}, ParameterError, "`b0`"),
    ({"b0": float("inf")}, ParameterError, "`b0`"),
    ({"b0": "0"}, ParameterError, "`b0`"),
    ({"b0": None}, ParameterError, "`b0`"),
    ({"b0": True}, ParameterError, "`b0`"),
]


@pytest.mark.parametrize(("kwargs", "exc", "match"), BAD_ROBOT, ids=repr)
def test_robot_params_bad_input(kwargs: dict, exc: type[Exception], match: str) -> None:
    with pytest.raises(exc, match=match) as info:
        RobotParams(**kwargs)
    assert isinstance(info.value, ValueError), (
        "ParameterError must be caught by `except ValueError`"
    )
    assert isinstance(info.value, OmrFreqError), "ParameterError must derive from OmrFreqError"
    value = next(iter(kwargs.values()))
    assert repr(float(value) if isinstance(value, float) else value) in str(info.value), (
        f"message does not show the offending value {value!r}: {info.value}"
    )


@pytest.mark.parametrize("value", [5, 5.0, np.float32(5.0), np.int64(5)], ids=repr)
def test_check_wo_accepts_positive_numbers(value: object) -> None:
    got = check_wo(value)
    assert got == 5.0 and type(got) is float, f"check_wo({value!r}) = {got!r}"


BAD_WO = [
    (-5, ParameterError, r"`wo` must be a positive finite number in rad/s, got -5"),
    (0, ParameterError, r"`wo`.*got 0"),
    (float("nan"), ParameterError, r"`wo`.*got nan"),
    (float("inf"), ParameterError, r"`wo`.*got inf"),
    ("5", ParameterError, r"`wo`.*got '5'"),
    (True, ParameterError, r"`wo`.*got True"),
    (None, ParameterError, r"`wo`.*got None"),
    (1j, ParameterError, r"`wo`"),
]


@pytest.mark.parametrize(("value", "exc", "match"), BAD_WO, ids=repr)
def test_check_wo_bad_input(value: object, exc: type[Exception], match: str) -> None:
    with pytest.raises(exc, match=match) as info:
        check_wo(value)
    assert isinstance(info.value, ValueError), "ParameterError must be a ValueError"


def test_M_channel_bad_channel(params: RobotParams) -> None:
    with pytest.raises(ParameterError, match=r"`channel` must be one of 'x', 'y', 'theta'"):
        params.M_channel("z")  # type: ignore[arg-type]
