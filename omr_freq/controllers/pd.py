"""Controllers of Sec. 3.2: the linear PD (LPD) baseline and the phase-based nonlinear PD (NPD).

Both give per-channel gains (kp, kd) from the tracking error e = q - qd and its derivative; the
control law (8)-(11) is common to both and to every observer:

    tau = M (qd'' - Kp e - Kd e') + F^,        u = B(theta)^-1 tau,

since tau1 = -M x^2 = F^ (Eq. 8, with F^ = -M x^2; TESO: -M x^03). Any observer pairs with any
controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from omr_freq.errors import ParameterError, check_choice, check_positive
from omr_freq.layout import CTRL_LPD, CTRL_NPD
from omr_freq.models.block_kernels import control_law, pd_gains

__all__ = [
    "CONTROLLERS",
    "LPD",
    "LPD_EXPERIMENT",
    "LPD_SIMULATION",
    "NPD",
    "Controller",
    "control_force",
    "gains_of",
    "make_controller",
]

#: Names accepted by :func:`make_controller`.
CONTROLLERS: tuple[str, ...] = ("lpd", "lpd-sim", "lpd-exp", "npd")


@runtime_checkable
class Controller(Protocol):
    """What the simulator needs from a controller."""

    name: str

    def gains(
        self, e: ArrayLike, e_dot: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Per-channel (kp, kd) in 1/s^2 and 1/s, arrays shaped like ``e``."""
        ...


def _finite(name: str, value: object, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ParameterError(
            f"`{name}` must be a finite number in {unit}, got {value!r} of type "
            f"{type(value).__name__}"
        )
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(f"`{name}` must be a finite number in {unit}, got {v!r}")
    return v


@dataclass(frozen=True)
class LPD:
    """Linear PD with fixed gains Kp I and Kd I (Eq. 9 with constant gains).

    Parameters
    ----------
    Kp
        Proportional gain in 1/s^2 (same for every channel). Sec. 4 uses 81, the experiments 32.
    Kd
        Derivative gain in 1/s. Sec. 4 uses 18, the experiments 5.02.

    Notes
    -----
    Any finite gains are accepted: a non-Hurwitz choice (Kp <= 0 or Kd <= 0) is a legitimate, if
    unstable, controller, and the simulator reports the divergence as a ``SimulationError``.
    """

    Kp: float = 81.0
    Kd: float = 18.0
    name: ClassVar[str] = "lpd"

    def __post_init__(self) -> None:
        object.__setattr__(self, "Kp", _finite("Kp", self.Kp, "1/s^2"))
        object.__setattr__(self, "Kd", _finite("Kd", self.Kd, "1/s"))

    def gains(
        self, e: ArrayLike, e_dot: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Constant gains, shaped like ``e``."""
        return gains_of(self, e, e_dot)

    @property
    def block(self) -> tuple[NDArray[np.float64], int, int]:
        """(parameters, kind, shared) as the compiled loop reads them (kp = p0n, kd = d0n)."""
        return np.array([self.Kp, 0.0, self.Kd, 0.0, 0.0, 0.0, 0.0, 0.0]), CTRL_LPD, 0

    @property
    def label(self) -> str:
        """Short text for legends, ``"LPD (Kp=81, Kd=18)"``."""
        return f"LPD (Kp={self.Kp:g}, Kd={self.Kd:g})"


#: Sec. 4.2 simulations (critically damped at 9 rad/s; *Reading* in EQUATIONS.md).
LPD_SIMULATION = LPD(81.0, 18.0)
#: Sec. 5 experiments, TESO + LPD baseline (*Reading*: matched to the NPD's gains at e e' = 0).
LPD_EXPERIMENT = LPD(32.0, 5.02)


@dataclass(frozen=True)
class NPD:
    """Phase-based nonlinear PD of Eq. (10).

    k_pi = p1n / (1 + beta_p exp(-alpha_p e_i e_i')) + p0n,
    k_di = d1n / (1 + beta_d exp(-alpha_d e_i e_i')) + d0n,
    with p0n = wc^2, d0n = 2 wc, p1n = 10 p0n, d1n = 0.01 d0n.

    Parameters
    ----------
    wc
        Controller bandwidth at the minimum gains in rad/s.
    alpha_p, alpha_d
        Transition sharpness in s/m^2 (per unit of e e'); Fig. 4 shows 2, 10, 100.
    beta_p, beta_d
        Position of the gain at e e' = 0 between its minimum (large beta) and maximum (small beta).

    Notes
    -----
    1 / (1 + beta exp(-a w)) = expit(a w - ln beta), evaluated in its overflow-free form by the
    loop's kernel (:func:`omr_freq.models.block_kernels.expit`), so any e e' (even +-1e6 with
    alpha = 100) gives a finite gain.
    """

    wc: float = 2.5
    alpha_p: float = 100.0
    alpha_d: float = 100.0
    beta_p: float = 1.5
    beta_d: float = 1.5
    name: ClassVar[str] = "npd"

    def __post_init__(self) -> None:
        object.__setattr__(self, "wc", check_positive("wc", self.wc, "rad/s"))
        for f in ("alpha_p", "alpha_d", "beta_p", "beta_d"):
            object.__setattr__(self, f, check_positive(f, getattr(self, f)))

    @property
    def p0n(self) -> float:
        """Minimum proportional gain wc^2 (1/s^2)."""
        return self.wc**2

    @property
    def p1n(self) -> float:
        """Proportional gain range 10 p0n (1/s^2)."""
        return 10.0 * self.p0n

    @property
    def d0n(self) -> float:
        """Minimum derivative gain 2 wc (1/s)."""
        return 2.0 * self.wc

    @property
    def d1n(self) -> float:
        """Derivative gain range 0.01 d0n (1/s)."""
        return 0.01 * self.d0n

    @property
    def kp_bounds(self) -> tuple[float, float]:
        """(p0n, p0n + p1n): the open interval k_p lies in."""
        return self.p0n, self.p0n + self.p1n

    @property
    def kd_bounds(self) -> tuple[float, float]:
        """(d0n, d0n + d1n): the open interval k_d lies in."""
        return self.d0n, self.d0n + self.d1n

    @property
    def nominal_gains(self) -> tuple[float, float]:
        """(kp, kd) at e e' = 0, where the loop sits once the error is small (31.25, 5.02)."""
        return (
            self.p0n + self.p1n / (1.0 + self.beta_p),
            self.d0n + self.d1n / (1.0 + self.beta_d),
        )

    def gains(
        self, e: ArrayLike, e_dot: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Eq. (10) per channel; arrays shaped like ``e``."""
        return gains_of(self, e, e_dot)

    @property
    def block(self) -> tuple[NDArray[np.float64], int, int]:
        """(parameters, kind, shared) as the compiled loop reads them: [p0n, p1n, d0n, d1n,
        alpha_p, alpha_d, ln beta_p, ln beta_d]; ``shared``: one logistic serves kp and kd."""
        v = np.array([self.p0n, self.p1n, self.d0n, self.d1n, self.alpha_p, self.alpha_d,
                      math.log(self.beta_p), math.log(self.beta_d)])  # fmt: skip
        return v, CTRL_NPD, int(v[4] == v[5] and v[6] == v[7])

    @property
    def label(self) -> str:
        """Short text for legends."""
        return f"NPD (wc={self.wc:g}, alpha={self.alpha_p:g}, beta={self.beta_p:g})"


def gains_of(
    controller: LPD | NPD, e: ArrayLike, e_dot: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(kp, kd) of ``controller`` at every (e, e'), by the compiled loop's own kernel
    (:func:`omr_freq.models.block_kernels.pd_gains`), evaluated point by point."""
    e = np.asarray(e, dtype=float)
    e_dot = np.broadcast_to(np.asarray(e_dot, dtype=float), e.shape)
    P, kind, shared = controller.block
    kp, kd = np.empty(e.shape), np.empty(e.shape)
    for i in np.ndindex(e.shape):
        kp[i], kd[i] = pd_gains(kind, shared, P, 0, float(e[i]), float(e_dot[i]))
    return kp, kd


def control_force(
    controller: Controller,
    M: ArrayLike,
    e: ArrayLike,
    e_dot: ArrayLike,
    qd_ddot: ArrayLike,
    F_hat: ArrayLike,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Control law (8)-(9): tau = M (qd'' - Kp e - Kd e') + F^ (the kernel
    :func:`omr_freq.models.block_kernels.control_law`, point by point).

    Parameters
    ----------
    controller
        Gives (kp, kd).
    M
        Nominal inertia per channel; shape ``(n_ch,)`` (broadcast over time points).
    e, e_dot
        Tracking error q - qd and its derivative, shape ``(n_ch,)`` or ``(n_ch, N)``.
    qd_ddot
        Reference acceleration, same shape.
    F_hat
        Disturbance estimate (the compensation tau1 = -M x^2 = F^).

    Returns
    -------
    tau, kp, kd
        Generalized force and the gains used.
    """
    e = np.asarray(e, dtype=float)
    M = np.asarray(M, dtype=float)
    if e.ndim == 2:
        M = M[:, None]
    kp, kd = controller.gains(e, e_dot)
    args = np.broadcast_arrays(
        M, np.asarray(qd_ddot, dtype=float), kp, kd, e, np.asarray(e_dot, dtype=float),
        np.asarray(F_hat, dtype=float),
    )  # fmt: skip
    tau = np.empty(e.shape)
    for i in np.ndindex(e.shape):
        tau[i] = control_law(*(float(a[i]) for a in args))
    return tau, kp, kd


def make_controller(spec: str | Controller, lpd_default: LPD = LPD_SIMULATION) -> Controller:
    """A controller from a name or an instance.

    Parameters
    ----------
    spec
        ``"lpd"`` (``lpd_default``), ``"lpd-sim"`` (81, 18), ``"lpd-exp"`` (32, 5.02), ``"npd"``
        (paper's NPD), or an ``LPD`` / ``NPD`` instance (returned as is).
    lpd_default
        What ``"lpd"`` means (a scenario passes its own default).
    """
    if isinstance(spec, LPD | NPD):
        return spec
    if not isinstance(spec, str):
        if isinstance(spec, Controller):
            return spec
        raise ParameterError(
            f"`controller` must be one of {', '.join(map(repr, CONTROLLERS))} or an LPD/NPD "
            f"instance, got {spec!r}"
        )
    spec = check_choice("controller", spec, CONTROLLERS, ignore_case=True)
    return {
        "lpd": lpd_default,
        "lpd-sim": LPD_SIMULATION,
        "lpd-exp": LPD_EXPERIMENT,
        "npd": NPD(),
    }[spec]
