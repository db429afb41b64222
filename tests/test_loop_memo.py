"""A loop packs once (Loop.memo): the second solve of a loop is the first one's result, bit for
bit, and no backend writes into the packed arrays it shares; loops that could change after they
were made (a plain function as the reference) are packed every time."""

from __future__ import annotations

import copy
import pickle
from dataclasses import dataclass

import numpy as np
import pytest

from omr_freq.controllers.pd import make_controller
from omr_freq.models.signals import FunctionReference
from omr_freq.sim.sampled_pack import pack_loop
from omr_freq.sim.solver import solve
from omr_freq.sim.spec import Loop, Sampling, SolveOptions, deeply_frozen
from omr_freq.studies.ren2020.scenarios import scenario

OPTS = SolveOptions("RK45", 1e-6, 1e-8, dt_output=0.05)


def _loop(name: str = "circle", obs: str = "seso", **kw: object) -> Loop:
    sc = scenario(name)
    return Loop(sc.observer(obs), make_controller("npd", lpd_default=sc.lpd), sc.reference, 4.0,
                sc.q0, sc.q_dot0, **kw)  # fmt: skip


def _arrays(pk: object) -> dict[str, np.ndarray]:
    return {k: v.copy() for k, v in vars(pk).items() if isinstance(v, np.ndarray)}


@pytest.mark.parametrize(
    ("loop", "backend"),
    [
        (_loop(), "numba"),
        (_loop("square", "teso"), "scipy"),
        (_loop(), "control"),
        (_loop(sampling=Sampling(Ts=0.01)), "numba"),
        (_loop("square", "reso", sampling=Sampling(Ts=0.01, design="zoh")), "scipy"),
    ],
    ids=["numba", "scipy", "control", "sampled-numba", "sampled-scipy"],
)
def test_a_loop_packs_once_and_no_backend_writes_into_it(loop: Loop, backend: str) -> None:
    first = pack_loop(loop)
    before = _arrays(first)
    a = solve(loop, OPTS, backend=backend)
    assert pack_loop(loop) is first
    after = _arrays(first)
    assert before.keys() == after.keys()
    for k in before:
        assert np.array_equal(before[k], after[k]), f"{backend} wrote into the packed `{k}`"
    b = solve(loop, OPTS, backend=backend)
    for name in ("t", "q", "q_dot", "z", "e", "F_hat", "tau"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_the_memo_is_not_copied_pickled_or_kept_by_replace() -> None:
    loop = _loop()
    pk = pack_loop(loop)
    for other in (pickle.loads(pickle.dumps(loop)), copy.copy(loop), copy.deepcopy(loop),
                  loop.replace(duration=5.0)):  # fmt: skip
        assert pack_loop(other) is not pk
    assert pack_loop(loop.replace(duration=5.0)).edges[-1] == 5.0
    assert "_memo" not in repr(loop) and loop == copy.deepcopy(loop)


def test_a_loop_that_could_change_is_packed_every_time() -> None:
    target = [0.1, 0.2, 0.0]  # a set point a user's function reads and could change
    plain = FunctionReference(lambda t: target, lambda t: [0.0] * 3, lambda t: [0.0] * 3)
    loop = _loop().replace(reference=plain)
    assert not deeply_frozen(plain)
    assert pack_loop(loop) is not pack_loop(loop)
    target[0] = 0.3
    assert solve(loop, OPTS).qd[-1, 0] == 0.3


_SET_POINT = [0.1]  # read by the user's reference below, and changed by the test


@dataclass(frozen=True)
class _UsersSetPoint:
    """A frozen reference of the user's whose values come from a global: not to be trusted."""

    breakpoints: tuple[float, ...] = ()

    def __call__(self, t: object, piece_time: object = None) -> tuple:
        shape = np.shape(t)
        full = [np.full(shape, v) for v in (_SET_POINT[0], 0.2, 0.0)]
        zero = [np.zeros(shape)] * 3
        return np.array(full), np.array(zero), np.array(zero)


def test_a_users_frozen_reference_is_packed_every_time() -> None:
    loop = _loop().replace(reference=_UsersSetPoint())
    assert not deeply_frozen(_UsersSetPoint())
    assert solve(loop, OPTS).qd[-1, 0] == 0.1
    _SET_POINT[0] = 0.3
    try:
        assert solve(loop, OPTS).qd[-1, 0] == 0.3
    finally:
        _SET_POINT[0] = 0.1


def test_an_untabulated_pack_is_never_kept() -> None:
    """pack_loop(tabulate=False) is the scipy backend's for plain functions: its P takes the
    signals' values as the run goes, so it is made every call and never shared."""
    loop = _loop()
    a, b = pack_loop(loop, tabulate=False), pack_loop(loop, tabulate=False)
    assert a is not b and not a.tabulated
    assert pack_loop(loop).tabulated and pack_loop(loop) is pack_loop(loop)


def test_an_attribute_behind_a_dataclass_back_is_not_trusted() -> None:
    obs = _loop().observer
    assert deeply_frozen(obs)
    odd = copy.copy(obs)
    object.__setattr__(odd, "extra", [1])
    assert not deeply_frozen(odd)


@pytest.mark.parametrize(
    ("value", "frozen"),
    [(1.5, True), ("x", True), ((1, (2.0, None)), True), ([1, 2], False), (np.zeros(2), False),
     (lambda: 0, False), ({"a": 1}, False)],
)  # fmt: skip
def test_deeply_frozen(value: object, frozen: bool) -> None:
    assert deeply_frozen(value) is frozen
