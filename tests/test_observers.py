"""Tests of omr_freq.observers: every face of an observer against the SymPy derivation."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from omr_freq.errors import ParameterError
from omr_freq.observers.continuous import Observer, observer_order
from omr_freq.params import CHANNELS, OBSERVERS, RobotParams
from omr_freq.symbolic.derivation import SYMBOLS, derive
from omr_freq.symbolic.lti import observer_ss_mimo

WO = 5.0


@pytest.fixture(scope="module")
def paper_params() -> RobotParams:
    """The paper's robot (Sec. 4.2)."""
    return RobotParams()


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, fresh per test."""
    return np.random.default_rng(20200124)


@pytest.mark.parametrize("name", OBSERVERS)
def test_matrices_are_the_derivation_substituted(name: str, paper_params: RobotParams) -> None:
    """Each channel block equals realization_wo with wo and M_j substituted (independently here)."""
    obs = Observer(name, WO, paper_params)
    real = derive(name).realization_wo
    n = obs.order
    for j, c in enumerate(CHANNELS):
        subs = {SYMBOLS["wo"]: WO, SYMBOLS["M"]: paper_params.M_channel(c)}
        A = np.array(real.A.subs(subs).tolist(), dtype=float)
        B = np.array(real.B.subs(subs).tolist(), dtype=float)
        C = np.array(real.C.subs(subs).tolist(), dtype=float)
        D = np.array(real.D.subs(subs).tolist(), dtype=float)
        blk = slice(j * n, (j + 1) * n)
        m = obs.matrices
        assert np.allclose(m["A"][blk, blk], A, rtol=1e-14), f"{name} A block of {c}"
        assert np.allclose(m["B_y"][blk, j], B[:, 0], rtol=1e-14), f"{name} B_y block of {c}"
        assert np.allclose(m["B_tau"][blk, j], B[:, 1], rtol=1e-14), f"{name} B_tau of {c}"
        assert np.allclose(m["C"][j, blk], C[0], rtol=1e-14), f"{name} C block of {c}"
        assert m["D_y"][j] == pytest.approx(D[0, 0], rel=1e-14), f"{name} D_y of {c}"
        assert D[0, 1] == 0.0, f"{name}: F^ must not depend on tau directly (algebraic loop)"


@pytest.mark.parametrize("name", OBSERVERS)
def test_derivative_and_output_match_statespace(name: str, rng: np.random.Generator) -> None:
    """derivative/F_hat agree with lti.observer_ss_mimo, single points and stacked time points."""
    obs = Observer(name, WO)
    ss = observer_ss_mimo(name, WO)
    z = rng.normal(size=(obs.n_states, 7))
    y, tau = rng.normal(size=(3, 7)), rng.normal(size=(3, 7)) * 50
    u = np.vstack([y, tau])
    assert np.allclose(obs.derivative(z, y, tau), ss.A @ z + ss.B @ u, rtol=1e-13, atol=1e-12), (
        f"{name}: state derivative differs from the StateSpace"
    )
    assert np.allclose(obs.F_hat(z, y), ss.C @ z + ss.D @ u, rtol=1e-13, atol=1e-12), (
        f"{name}: F^ differs from the StateSpace"
    )
    assert np.allclose(obs.F_hat(z[:, 0], y[:, 0]), (ss.C @ z + ss.D @ u)[:, 0]), (
        f"{name}: 1-D call differs from the stacked one"
    )
    sys_ = obs.as_statespace()
    assert np.array_equal(sys_.A, ss.A), f"{name}: as_statespace is not observer_ss_mimo"


@pytest.mark.parametrize("name", OBSERVERS)
def test_nlsys_face_matches(name: str, rng: np.random.Generator) -> None:
    """as_nlsys evaluates the same update and output as the StateSpace."""
    obs = Observer(name, WO)
    nl = obs.as_nlsys()
    ss = obs.as_statespace()
    z = rng.normal(size=obs.n_states)
    u = rng.normal(size=6)
    assert np.allclose(nl.dynamics(0.0, z, u), ss.A @ z + ss.B @ u, rtol=1e-13), f"{name} update"
    assert np.allclose(nl.output(0.0, z, u), ss.C @ z + ss.D @ u, rtol=1e-13), f"{name} output"
    assert nl.input_labels == [f"y_{c}" for c in CHANNELS] + [f"tau_{c}" for c in CHANNELS], (
        f"{name}: nlsys inputs are named for interconnect"
    )


@pytest.mark.parametrize("name", OBSERVERS)
def test_initial_estimates_round_trip(name: str, rng: np.random.Generator) -> None:
    """initial_state maps the estimates to states; estimates() maps them back; F^(0) = F_hat0."""
    q_hat0, qd_hat0, F_hat0 = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3) * 10
    obs = Observer(name, WO, q_hat0=q_hat0, q_dot_hat0=qd_hat0, F_hat0=F_hat0)
    y0 = rng.normal(size=3)
    z0 = obs.initial_state(y0)
    est = obs.estimates(z0, y0)
    assert np.allclose(est, obs.initial_estimates(), rtol=1e-13, atol=1e-14), (
        f"{name}: estimates(initial_state(y0)) != the initial estimates"
    )
    assert np.allclose(obs.F_hat(z0, y0), F_hat0, rtol=1e-13), f"{name}: F^(0) != F_hat0"


def test_seso_state_is_shifted_estimate() -> None:
    """SESO's second state is z2 = x^2 - wo (y - x^1), so a zero z2 is not a zero estimate."""
    obs = Observer("seso", WO, channels=("x",), q_dot_hat0=0.0, F_hat0=0.0)
    z0 = obs.initial_state(np.array([0.2]))
    assert z0[1] == pytest.approx(-WO * 0.2, rel=1e-14), "z2(0) = -wo x~1(0) for zero estimates"
    # With z = 0 instead, F^(0) would be -M wo x~1(0): the peaking a naive start produces.
    fhat_naive = obs.F_hat(np.zeros(2), np.array([0.2]))
    assert fhat_naive[0] == pytest.approx(-obs.M[0] * WO * 0.2, rel=1e-14), (
        "a zero realization state starts F^ at -M wo x~1(0)"
    )


def test_reso_seso_ignore_posture_estimate() -> None:
    """RESO and SESO do not estimate q: q_hat0 changes nothing; TESO's x^01 is q_hat0."""
    for name in ("reso", "seso"):
        a = Observer(name, WO, q_hat0=(0.7, -0.2, 1.0)).initial_state(np.zeros(3))
        b = Observer(name, WO).initial_state(np.zeros(3))
        assert np.array_equal(a, b), f"{name}: the posture estimate must have no effect"
    t = Observer("teso", WO, q_hat0=(0.7, -0.2, 1.0))
    assert np.allclose(t.initial_state(np.zeros(3)).reshape(3, 3)[:, 0], (0.7, -0.2, 1.0)), (
        "TESO's first state per channel is the posture estimate"
    )


@pytest.mark.parametrize("name", OBSERVERS)
def test_single_channel_and_labels(name: str, paper_params: RobotParams) -> None:
    """A one-channel observer is lti.observer_ss of that channel; labels are channel-major."""
    obs = Observer(name, WO, channels=("theta",))
    ss = obs.as_statespace()
    assert ss.ninputs == 2 and ss.noutputs == 1, f"{name}: inputs [y, tau], one output"
    assert np.allclose(obs.matrices["A"], ss.A), f"{name}: single-channel A"
    real = derive(name).realization_wo
    full = Observer(name, WO)
    assert full.state_labels[: obs.order] == tuple(f"{s}_x" for s in real.states), (
        f"{name}: channel-major labels"
    )
    assert obs.n_states == observer_order(name), f"{name}: one channel holds `order` states"
    assert obs.M[0] == pytest.approx(paper_params.M_channel("theta")), "theta inertia"
    two = Observer(name, WO, channels=("theta", "x"))
    assert two.channels == ("x", "theta"), "channels are kept in the paper's order"
    assert two.as_statespace().nstates == 2 * obs.order, f"{name}: assembled two-channel ss"


@pytest.mark.parametrize("name", OBSERVERS)
def test_estimation_errors_of_exact_estimates_vanish(name: str) -> None:
    """When the estimates equal the true states, estimation_errors is zero."""
    q, qd, F = np.array([0.1, 0.2, 0.3]), np.array([0.4, -0.5, 0.6]), np.array([3.0, -2.0, 1.0])
    obs = Observer(name, WO, q_hat0=q, q_dot_hat0=qd, F_hat0=F)
    z0 = obs.initial_state(obs.measurement(q, qd))
    err = obs.estimation_errors(z0, q, qd, F)
    assert np.allclose(err, 0.0, atol=1e-14), f"{name}: exact estimates give zero errors"


def test_state_maps_are_lambdified_from_sympy() -> None:
    """The SESO map is the derived one: z2 = xhat2 - wo (y - xhat1), symbolically."""
    real = derive("seso").realization_wo
    spec = derive("seso").spec
    wo, y = SYMBOLS["wo"], SYMBOLS["y"]
    expected = spec.estimates[1] - wo * (y - spec.estimates[0])
    assert sp.simplify(real.state_of_estimate[1] - expected) == 0, "derived z2 map"


BAD = [
    ({"name": "xeso"}, ParameterError, "observer"),
    ({"name": "seso", "wo": -5.0}, ParameterError, "`wo` must be a positive"),
    ({"name": "seso", "wo": float("nan")}, ParameterError, "`wo`"),
    ({"name": "seso", "params": {"m": 1}}, ParameterError, "`params` must be a RobotParams"),
    ({"name": "seso", "channels": ()}, ParameterError, "`channels` must be a non-empty"),
    ({"name": "seso", "channels": ("x", "x")}, ParameterError, "distinct"),
    ({"name": "seso", "channels": ("z",)}, ParameterError, "`channels` must be one of"),
    ({"name": "teso", "q_hat0": (1.0, 2.0)}, ParameterError, "`q_hat0` must be a number or"),
    ({"name": "teso", "F_hat0": (1.0, np.nan, 0.0)}, ParameterError, "`F_hat0` must be finite"),
    ({"name": "reso", "q_dot_hat0": "fast"}, ParameterError, "`q_dot_hat0`"),
]


@pytest.mark.parametrize(("kwargs", "exc", "match"), BAD)
def test_bad_input(kwargs: dict, exc: type[Exception], match: str) -> None:
    """Bad construction arguments raise ParameterError naming the argument."""
    with pytest.raises(exc, match=match):
        Observer(**kwargs)


def test_initial_state_shape_checked() -> None:
    """y0 of the wrong shape is refused."""
    with pytest.raises(ParameterError, match="`y0` must have shape"):
        Observer("seso").initial_state(np.zeros(2))


def test_observer_is_frozen_and_hashable() -> None:
    """Frozen: no assignment; hashable: usable as a cache key; equal by value."""
    a, b = Observer("seso", 5.0), Observer("seso", 5)
    assert a == b and hash(a) == hash(b), "equal parameters give equal, equally hashed observers"
    with pytest.raises(AttributeError):
        a.wo = 3.0  # type: ignore[misc]


@pytest.mark.parametrize("name", ["teso", "reso", "seso"])
def test_initial_state_of_many_runs_is_each_runs_own(name: str) -> None:
    """A campaign's (R, n_ch) measurements at once: each row what its measurement alone gives,
    bit for bit."""
    obs = Observer(name, 5.0, RobotParams(), CHANNELS, q_hat0=(0.1, -0.2, 0.05),
                   q_dot_hat0=(0.01, 0.0, -0.02), F_hat0=(0.3, 0.0, -0.1))  # fmt: skip
    y0 = np.random.default_rng(1).normal(scale=0.1, size=(7, 3))
    many = obs.initial_state(y0)
    assert many.shape == (7, 3 * obs.order)
    assert np.array_equal(many, np.stack([obs.initial_state(y) for y in y0]))
    with pytest.raises(ParameterError, match="y0"):
        obs.initial_state(np.zeros((2, 2)))
