"""The omnidirectional robot of Eq. (1): M q'' + C(theta') q' + d = B(theta) u.

Plain numeric functions of :class:`~omr_freq.params.RobotParams`; ``tests/test_model.py`` holds them
against the SymPy derivation from wheel forces in :mod:`omr_freq.symbolic`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError
from .params import RobotParams

__all__ = [
    "acceleration",
    "coriolis_matrix",
    "forces_from_voltages",
    "input_matrix",
    "input_matrix_inv",
    "mass_matrix",
    "voltages_from_forces",
    "wheel_directions",
]

_SQ3_2 = np.sqrt(3.0) / 2.0


def _vector3(name: str, value: ArrayLike) -> NDArray[np.float64]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"`{name}` must be 3 real numbers, got {value!r}") from None
    if arr.shape != (3,):
        raise ParameterError(f"`{name}` must have shape (3,), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"`{name}` must be finite, got {arr.tolist()}")
    return arr


def mass_matrix(params: RobotParams) -> NDArray[np.float64]:
    """Inertia matrix M = diag(1.5 p0 + m, 1.5 p0 + m, 3 p0 L0^2 + Iv)."""
    return np.diag(params.M_diag)


def coriolis_matrix(params: RobotParams, theta_dot: float) -> NDArray[np.float64]:
    """Velocity matrix C(theta') of Eq. (1), coupling x and y through the wheels' inertia."""
    p0, p1 = params.p0, params.p1
    return np.array(
        [
            [1.5 * p1, 1.5 * p0 * theta_dot, 0.0],
            [-1.5 * p0 * theta_dot, 1.5 * p1, 0.0],
            [0.0, 0.0, 3.0 * p1 * params.L0**2],
        ]
    )


def wheel_directions(theta: float) -> NDArray[np.float64]:
    """Unit drive directions of the three wheels in the world frame, one per column (2 x 3).

    The wheels drive along theta + 120 deg, theta - 120 deg and theta (the reading of B in
    EQUATIONS.md, the one consistent with the printed M and C).
    """
    angles = theta + np.array([2.0 * np.pi / 3.0, -2.0 * np.pi / 3.0, 0.0])
    return np.vstack([np.cos(angles), np.sin(angles)])


def input_matrix(params: RobotParams, theta: float) -> NDArray[np.float64]:
    """Input matrix B(theta): generalized forces tau = B u from voltages u (N, N, N m per V)."""
    c, s = np.cos(theta), np.sin(theta)
    return params.p2 * np.array(
        [
            [-c / 2 - _SQ3_2 * s, -c / 2 + _SQ3_2 * s, c],
            [-s / 2 + _SQ3_2 * c, -s / 2 - _SQ3_2 * c, s],
            [params.L0, params.L0, params.L0],
        ]
    )


def input_matrix_inv(params: RobotParams, theta: float) -> NDArray[np.float64]:
    """Closed-form B(theta)^-1.

    B / p2 has orthogonal rows of norms sqrt(1.5), sqrt(1.5) and sqrt(3) L0.
    """
    b = input_matrix(params, theta) / params.p2
    row_norms_sq = np.array([1.5, 1.5, 3.0 * params.L0**2])
    return (b.T / row_norms_sq) / params.p2


def forces_from_voltages(params: RobotParams, theta: float, u: ArrayLike) -> NDArray[np.float64]:
    """Generalized forces tau = B(theta) u in [N, N, N m] from wheel voltages u in V."""
    return input_matrix(params, theta) @ _vector3("u", u)


def voltages_from_forces(params: RobotParams, theta: float, tau: ArrayLike) -> NDArray[np.float64]:
    """Wheel voltages u = B(theta)^-1 tau in V from generalized forces tau in [N, N, N m]."""
    return input_matrix_inv(params, theta) @ _vector3("tau", tau)


def acceleration(
    params: RobotParams,
    q: ArrayLike,
    q_dot: ArrayLike,
    u: ArrayLike,
    d: ArrayLike = (0.0, 0.0, 0.0),
) -> NDArray[np.float64]:
    """Robot acceleration q'' = M^-1 (B(theta) u - C(theta') q' - d) from Eq. (1).

    Parameters
    ----------
    params
        Robot parameters.
    q, q_dot
        Posture [x, y, theta] in [m, m, rad] and its derivative in [m/s, m/s, rad/s].
    u
        Wheel voltages in V.
    d
        Unknown disturbance in [N, N, N m] (friction, external forces).
    """
    q = _vector3("q", q)
    q_dot = _vector3("q_dot", q_dot)
    rhs = (
        forces_from_voltages(params, q[2], u)
        - coriolis_matrix(params, q_dot[2]) @ q_dot
        - _vector3("d", d)
    )
    return rhs / params.M_diag
