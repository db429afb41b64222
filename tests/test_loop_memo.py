"""A loop packs once (Loop.memo): the second solve of a loop is the first one's result, bit for
bit, and no backend writes into the packed arrays it shares; loops that could change after they
were made (a plain function as the reference) are packed every time."""

from __future__ import annotations

import copy
import pickle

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


@pytest.mark.parametrize(
    ("value", "frozen"),
    [(1.5, True), ("x", True), ((1, (2.0, None)), True), ([1, 2], False), (np.zeros(2), False),
     (lambda: 0, False), ({"a": 1}, False)],
)  # fmt: skip
def test_deeply_frozen(value: object, frozen: bool) -> None:
    assert deeply_frozen(value) is frozen
