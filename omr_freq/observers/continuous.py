"""Realizable observers for the three channels, driven by measurements only.

Each observer is built from the one derivation in :mod:`omr_freq.symbolic`: the numeric matrices
come from :func:`omr_freq.lti.observer_ss` (``derive(name).realization_wo`` with ``wo`` and the
channel's inertia ``M_j`` substituted), the mapping between estimates and realization states from
``state_of_estimate`` / ``estimate_of_state`` (lambdified). Nothing of the observer is typed in
here. The same holds for the linear rivals ``geso`` (keyed by ``tuning.extended_order``) and
``cascade`` (keyed by ``tuning.cascade_ratio``). ``tvgeso`` and ``faleso`` take their structure
(order, measured signal, estimate maps, initial state) from their linear base
(:func:`~omr_freq.observers.tuning.linear_base`, TESO); their :attr:`Observer.matrices` and
:meth:`Observer.as_statespace` are TESO's at the final bandwidth ``wo``, the LTI face of an
observer whose gains vary in time or act through fal: the time variation and the nonlinearity
live with their compiled equations, not here.

The inputs are the measured signal ``y`` (the posture q for TESO, the velocity q' for RESO and SESO)
and the applied generalized force ``tau``; the output is the total-disturbance estimate F^. SESO's
second equation contains the unknown x~2; its realization uses the state z_2 = x^_2 - b22 (y - x^_1)
(derived, not assumed), so that no derivative of the measurement is needed.

State layout: channel-major, ``[z_1 .. z_n of channel 1, z_1 .. z_n of channel 2, ...]``, the same
order as :func:`omr_freq.lti.observer_ss_mimo`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache, cached_property
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg
import sympy as sp
from numpy.typing import ArrayLike, NDArray

from omr_freq.errors import ParameterError, SymbolicError, check_choice
from omr_freq.models.arm import ARM_CHANNELS, ArmParams
from omr_freq.observers.tuning import ObserverTuning, linear_base
from omr_freq.params import ALL_OBSERVERS, CHANNELS, Channel, ObserverName, RobotParams, check_wo
from omr_freq.symbolic.derivation import SYMBOLS, Derivation, derive_for
from omr_freq.symbolic.lti import observer_matrices, observer_ss, observer_ss_mimo

if TYPE_CHECKING:
    import control as ct

__all__ = ["Observer", "derivation_key", "observer_order"]


def derivation_key(name: str, tuning: ObserverTuning | None) -> tuple[str, ObserverTuning | None]:
    """The derivation an observer uses: its linear base and the one tuning field that keys it
    (so that, say, a changed fal exponent does not make geso derive again)."""
    base = linear_base(check_choice("observer", name, ALL_OBSERVERS, ignore_case=True))
    if tuning is None or base not in ("geso", "cascade"):
        return base, None
    if base == "geso":
        return base, ObserverTuning(extended_order=tuning.extended_order)
    return base, ObserverTuning(cascade_ratio=tuning.cascade_ratio)


def _derivation(name: str, tuning: ObserverTuning | None = None) -> Derivation:
    return derive_for(*derivation_key(name, tuning))


def observer_order(name: ObserverName, tuning: ObserverTuning | None = None) -> int:
    """Number of states per channel of observer ``name`` (3 for TESO, 2 for RESO and SESO,
    m + 2 for geso with m = ``tuning.extended_order``, 6 for the cascade; tvgeso and faleso 3)."""
    return _derivation(name, tuning).spec.order


@cache
def _channel_matrices(
    name: ObserverName,
    wo: float,
    params: RobotParams,
    channel: Channel,
    tuning: ObserverTuning | None = None,
) -> tuple[NDArray[np.float64], ...]:
    """Numeric (A, B, C, D) of one channel's realization, inputs [y, tau], output F^."""
    base, key = derivation_key(name, tuning)
    return observer_matrices(base, wo, params, channel, key)


@cache
def _maps(name: ObserverName, tuning: ObserverTuning | None = None) -> tuple:
    """Lambdified estimates <-> realization states of one channel, functions of (values, y, wo)."""
    d = _derivation(name, tuning)
    real, spec = d.realization_wo, d.spec
    wo, y = SYMBOLS["wo"], SYMBOLS["y"]
    allowed = set(spec.estimates) | set(real.states) | {wo, y}
    for expr in (*real.state_of_estimate, *real.estimate_of_state):
        leftover = expr.free_symbols - allowed
        if leftover:
            raise SymbolicError(
                f"{spec.title}: state map still has free symbols {sorted(map(str, leftover))}"
            )
    to_state = sp.lambdify((list(spec.estimates), y, wo), list(real.state_of_estimate), "numpy")
    to_estimate = sp.lambdify((list(real.states), y, wo), list(real.estimate_of_state), "numpy")
    return to_state, to_estimate


def _per_channel(name: str, value: ArrayLike | None, n: int, unit: str) -> tuple[float, ...]:
    if value is None:
        return (0.0,) * n
    arr = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    if arr is None or arr.shape not in ((n,), ()):
        shape = None if arr is None else arr.shape
        raise ParameterError(
            f"`{name}` must be a number or a sequence of {n} numbers in {unit} (one per channel), "
            f"got {value!r} (shape {shape})"
        )
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"`{name}` must be finite, got {arr.tolist()}")
    return tuple(float(v) for v in np.broadcast_to(arr, (n,)))


@dataclass(frozen=True)
class Observer:
    """One of the paper's observers for a set of channels, ready to integrate.

    Parameters
    ----------
    name
        ``"teso"`` (Eqs. 3-4), ``"reso"`` (Eq. 5), ``"seso"`` (Eqs. 6-7), or a rival:
        ``"geso"`` (m extended states), ``"cascade"`` (two TESO levels), ``"tvgeso"`` and
        ``"faleso"`` (TESO's structure; see the module's description).
    wo
        Observer bandwidth in rad/s (all poles at -wo).
    params
        Robot parameters (a :class:`~omr_freq.params.RobotParams`), or the two-link arm's (an
        :class:`~omr_freq.models.arm.ArmParams`); the observer uses their inertia ``M_j`` (its
        nominal model: for the arm the nominal diagonal inertia of
        :func:`~omr_freq.models.arm.nominal_inertia`).
    channels
        The channels observed, a subset of ``("x", "y", "theta")`` in that order; ``("x",)`` for the
        single-channel simulations of Sec. 4.2. For the arm its joints ``("q1", "q2")`` (or one
        of them); None (the default): all channels of ``params``.
    q_hat0, q_dot_hat0, F_hat0
        Initial estimates of posture (m, m, rad), velocity (m/s, m/s, rad/s) and total
        disturbance (N, N, N m), one per channel (a scalar is broadcast); zero by default. RESO
        and SESO do not estimate the posture: ``q_hat0`` is accepted (so one scenario serves all
        three observers) and has no effect on them. GESO's estimates of F', F'', ... start at
        zero; both cascade levels start from the same estimates (level 2's residual at zero).
    tuning
        The rivals' own parameters (:class:`~omr_freq.observers.tuning.ObserverTuning`: extended
        order, gain schedule, fal exponents, cascade ratio); the paper's three ignore it.
        geso's matrices follow ``tuning.extended_order`` and the cascade's
        ``tuning.cascade_ratio``.

    Notes
    -----
    The estimates are mapped to the realization's states with the derived ``state_of_estimate``,
    which for SESO involves the measurement at t = 0: see :meth:`initial_state`.
    """

    name: ObserverName
    wo: float = 5.0
    params: RobotParams | ArmParams = field(default_factory=RobotParams)
    channels: tuple[Channel, ...] | None = None
    q_hat0: tuple[float, ...] | None = None
    q_dot_hat0: tuple[float, ...] | None = None
    F_hat0: tuple[float, ...] | None = None
    tuning: ObserverTuning = field(default_factory=ObserverTuning)

    def __post_init__(self) -> None:
        # Any case is accepted; the canonical lower-case name is what is stored.
        object.__setattr__(
            self, "name", check_choice("observer", self.name, ALL_OBSERVERS, ignore_case=True)
        )
        if not isinstance(self.tuning, ObserverTuning):
            raise ParameterError(
                f"`tuning` must be an ObserverTuning, got {type(self.tuning).__name__}"
            )
        object.__setattr__(self, "wo", check_wo(self.wo))
        if not isinstance(self.params, RobotParams | ArmParams):
            raise ParameterError(
                f"`params` must be a RobotParams (the robot) or an ArmParams (the two-link arm), "
                f"got {type(self.params).__name__}"
            )
        known = self.plant_channels
        given = known if self.channels is None else self.channels
        channels = (given,) if isinstance(given, str) else tuple(given)
        if not channels or len(set(channels)) != len(channels):
            raise ParameterError(
                f"`channels` must be a non-empty tuple of distinct channels, got {self.channels!r}"
            )
        for c in channels:
            check_choice("channels", c, known)
        # Keep the plant's order so state vectors are comparable between observers.
        channels = tuple(c for c in known if c in channels)
        object.__setattr__(self, "channels", channels)
        n = len(channels)
        object.__setattr__(self, "q_hat0", _per_channel("q_hat0", self.q_hat0, n, "m or rad"))
        object.__setattr__(
            self, "q_dot_hat0", _per_channel("q_dot_hat0", self.q_dot_hat0, n, "m/s or rad/s")
        )
        object.__setattr__(self, "F_hat0", _per_channel("F_hat0", self.F_hat0, n, "N or N m"))

    # --- structure -------------------------------------------------------------------------

    @property
    def plant_channels(self) -> tuple[str, ...]:
        """Every channel of the nominal plant: ``("x", "y", "theta")`` for the robot,
        ``("q1", "q2")`` for the arm."""
        return ARM_CHANNELS if isinstance(self.params, ArmParams) else CHANNELS

    @property
    def is_arm(self) -> bool:
        """True when the nominal model is the two-link arm."""
        return isinstance(self.params, ArmParams)

    @property
    def derivation(self) -> Derivation:
        """The SymPy derivation behind this observer (its linear base's for tvgeso, faleso)."""
        return _derivation(self.name, self.tuning)

    @property
    def order(self) -> int:
        """States per channel: 3 (TESO, tvgeso, faleso), 2 (RESO, SESO), m + 2 (GESO), 6
        (cascade)."""
        return self.derivation.spec.order

    @property
    def n_states(self) -> int:
        """Total number of realization states, ``order * len(channels)``."""
        return self.order * len(self.channels)

    @property
    def measured_label(self) -> str:
        """``"q"`` for TESO and the rivals (posture-error driven), ``"q'"`` for RESO and SESO
        (velocity)."""
        return self.derivation.spec.measured_label

    @property
    def M(self) -> NDArray[np.float64]:
        """The observer's inertia M_j of each of its channels (kg or kg m^2)."""
        return np.array([self.params.M_channel(c) for c in self.channels])

    @property
    def state_labels(self) -> tuple[str, ...]:
        """Names of the realization states, channel-major (``"z_2_theta"``)."""
        real = self.derivation.realization_wo
        return tuple(f"{s}_{c}" for c in self.channels for s in real.states)

    @cached_property
    def matrices(self) -> dict[str, NDArray[np.float64]]:
        """Block-diagonal realization: ``A``, ``B_y``, ``B_tau``, ``C`` and the diagonal ``D_y``.

        z' = A z + B_y y + B_tau tau, F^ = C z + D_y * y. The tau feedthrough of the derived D is
        zero for all three observers (checked), so F^ does not depend on the force it helps compute
        and the loop has no algebraic constraint.
        """
        parts = [
            _channel_matrices(self.name, self.wo, self.params, c, self.tuning)
            for c in self.channels
        ]
        for c, (_, _, _, D) in zip(self.channels, parts, strict=True):
            if D[0, 1] != 0.0:
                raise SymbolicError(
                    f"{self.name}: the derived output depends on tau directly (D_tau = {D[0, 1]} "
                    f"in channel {c}); the closed loop would be algebraic"
                )
        mats = {
            "A": scipy.linalg.block_diag(*(p[0] for p in parts)),
            "B_y": scipy.linalg.block_diag(*(p[1][:, :1] for p in parts)),
            "B_tau": scipy.linalg.block_diag(*(p[1][:, 1:] for p in parts)),
            "C": scipy.linalg.block_diag(*(p[2] for p in parts)),
            "D_y": np.array([p[3][0, 0] for p in parts]),
        }
        for m in mats.values():
            m.setflags(write=False)
        return mats

    # --- numerics ---------------------------------------------------------------------------

    def measurement(self, q: ArrayLike, q_dot: ArrayLike) -> NDArray[np.float64]:
        """The signal this observer is driven by: ``q`` for TESO, ``q_dot`` otherwise."""
        return np.asarray(q if self.measured_label == "q" else q_dot, dtype=float)

    def derivative(self, z: ArrayLike, y: ArrayLike, tau: ArrayLike) -> NDArray[np.float64]:
        """z' = A z + B_y y + B_tau tau.

        Parameters
        ----------
        z
            Realization states, shape ``(n_states,)`` or ``(n_states, N)`` for N time points.
        y
            Measured signal per channel, shape ``(n_ch,)`` or ``(n_ch, N)``.
        tau
            Applied generalized force per channel, same shape as ``y``.
        """
        m = self.matrices
        return m["A"] @ z + m["B_y"] @ y + m["B_tau"] @ tau

    def F_hat(self, z: ArrayLike, y: ArrayLike) -> NDArray[np.float64]:
        """Total-disturbance estimate F^ = C z + D_y y per channel (N or N m); shapes as above."""
        m = self.matrices
        y = np.asarray(y, dtype=float)
        D = m["D_y"] if y.ndim == 1 else m["D_y"][:, None]
        return m["C"] @ z + D * y

    def initial_estimates(self) -> NDArray[np.float64]:
        """The initial estimates in the order of the derivation's x^, shape ``(order, n_ch)``.

        Read from what each state is (``spec.quantities``): TESO (q^, q'^, -F^/M); RESO and
        SESO (q'^, -F^/M); GESO adds -F'^/M, ... at zero; the cascade repeats TESO's for its
        second level.
        """
        known = {
            "q": np.asarray(self.q_hat0),
            "q'": np.asarray(self.q_dot_hat0),
            "-F/M": -np.asarray(self.F_hat0) / self.M,
        }
        zero = np.zeros(len(self.channels))
        return np.vstack([known.get(k, zero) for k in self.derivation.spec.quantities])

    def initial_state(self, y0: ArrayLike) -> NDArray[np.float64]:
        """Realization state at t = 0 from the initial estimates and the measurement ``y0``.

        For SESO, z_2(0) = x^_2(0) - wo (y(0) - x^_1(0)): the realization state is not the estimate,
        and setting it to zero would start F^ at -M wo x~1(0) instead of at ``F_hat0``.

        ``y0`` of shape ``(n_ch,)`` gives ``(n_ch * order,)``; ``(R, n_ch)`` (R runs' measurements,
        a campaign's) gives ``(R, n_ch * order)``, each row what its measurement alone gives.
        """
        y0 = np.asarray(y0, dtype=float)
        n = len(self.channels)
        if y0.ndim not in (1, 2) or y0.shape[-1] != n:
            raise ParameterError(f"`y0` must have shape ({n},) or (runs, {n}), got {y0.shape}")
        to_state, _ = _maps(*derivation_key(self.name, self.tuning))
        est = self.initial_estimates()
        Y = y0.reshape(-1, n)
        z = np.empty((Y.shape[0], n, self.order))
        for j in range(n):
            for i, v in enumerate(to_state(list(est[:, j]), Y[:, j], self.wo)):
                z[:, j, i] = v  # a map free of y gives a number: the same for every run
        return z.reshape(*y0.shape[:-1], n * self.order)

    def estimates(self, z: ArrayLike, y: ArrayLike) -> NDArray[np.float64]:
        """The paper's estimates x^ from realization states, shape ``(order, n_ch[, N])``."""
        z = np.asarray(z, dtype=float)
        y = np.asarray(y, dtype=float)
        n = len(self.channels)
        zc = z.reshape((n, self.order, *z.shape[1:]))
        _, to_estimate = _maps(*derivation_key(self.name, self.tuning))
        out = [
            np.broadcast_to(
                np.asarray(to_estimate(list(zc[j]), y[j], self.wo), dtype=float),
                (self.order, *y.shape[1:]),
            )
            for j in range(n)
        ]
        return np.stack(out, axis=1)

    def estimation_errors(
        self, z: ArrayLike, q: ArrayLike, q_dot: ArrayLike, F: ArrayLike
    ) -> NDArray[np.float64]:
        """x~ = x - x^ for the derivation's states, shape ``(order, n_ch[, N])``.

        True states from ``spec.quantities``: TESO (q, q', -F/M); RESO and SESO (q', -F/M), with
        the observer's M. GESO's -F'/M, ... are not known from (q, q', F): their rows are NaN.
        """
        q, q_dot, F = (np.asarray(a, dtype=float) for a in (q, q_dot, F))
        M = self.M if F.ndim == 1 else self.M[:, None]
        known = {"q": q, "q'": q_dot, "-F/M": -F / M}
        unknown = np.full(q.shape, np.nan)
        true = [known.get(k, unknown) for k in self.derivation.spec.quantities]
        return np.stack(true) - self.estimates(z, self.measurement(q, q_dot))

    # --- python-control faces ---------------------------------------------------------------

    def _signal_names(self) -> tuple[list[str], list[str]]:
        inputs = [f"y_{c}" for c in self.channels] + [f"tau_{c}" for c in self.channels]
        return inputs, [f"F_hat_{c}" for c in self.channels]

    def as_statespace(self) -> ct.StateSpace:
        """The observer as a python-control ``StateSpace``: inputs [y..., tau...], outputs F^.

        Three channels: :func:`omr_freq.lti.observer_ss_mimo`; a single channel:
        :func:`omr_freq.lti.observer_ss`; otherwise assembled from the same blocks.
        """
        base, key = derivation_key(self.name, self.tuning)
        if self.channels == CHANNELS:
            return observer_ss_mimo(base, self.wo, self.params, key)
        if len(self.channels) == 1:
            return observer_ss(base, self.wo, self.params, self.channels[0], key)
        import control as ct  # lazily: python-control pulls in matplotlib

        m = self.matrices
        inputs, outputs = self._signal_names()
        return ct.ss(
            m["A"],
            np.hstack([m["B_y"], m["B_tau"]]),
            m["C"],
            np.hstack([np.diag(m["D_y"]), np.zeros((len(self.channels),) * 2)]),
            name=self.name,
            inputs=inputs,
            outputs=outputs,
            states=list(self.state_labels),
        )

    def as_nlsys(self, name: str | None = None) -> ct.NonlinearIOSystem:
        """The same observer as a python-control ``nlsys`` calling :meth:`derivative`."""
        import control as ct  # lazily: python-control pulls in matplotlib

        n = len(self.channels)
        inputs, outputs = self._signal_names()

        def update(t: float, z: NDArray, u: NDArray, params: dict) -> NDArray:
            return self.derivative(z, u[:n], u[n:])

        def output(t: float, z: NDArray, u: NDArray, params: dict) -> NDArray:
            return self.F_hat(z, u[:n])

        return ct.nlsys(
            update,
            output,
            inputs=inputs,
            outputs=outputs,
            states=list(self.state_labels),
            name=name or f"{self.name}_nl",
        )

    def with_initial_estimates(
        self,
        q_hat0: Sequence[float] | float | None = None,
        q_dot_hat0: Sequence[float] | float | None = None,
        F_hat0: Sequence[float] | float | None = None,
    ) -> Observer:
        """A copy with other initial estimates (``None`` keeps zero)."""
        return Observer(
            self.name, self.wo, self.params, self.channels, q_hat0, q_dot_hat0, F_hat0, self.tuning
        )
