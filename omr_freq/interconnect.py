"""The robot's closed loop as python-control systems: the reference path of the fast engine.

The three blocks of Sec. 3, each read off the module that defines it and nothing written again:
the robot of Eq. (1) (:func:`omr_freq.model.acceleration`, driven by wheel voltages), the control
law (8)-(11) (:func:`omr_freq.controllers.control_force` on the observer's nominal model, then
u = B(theta)^-1 tau) and the observer (its derived realization,
:meth:`omr_freq.observers.Observer.as_statespace`). :func:`closed_loop` joins them with
``control.interconnect`` or writes the same loop as one ``nlsys``;
``control.input_output_response`` integrates either, and the tests and ``make bench`` hold
:mod:`omr_freq.engine` and :mod:`omr_freq.simulate` against it.

The state is [q, q', z], the engine's order; the loop has no inputs and outputs q and F^. It has
no disturbance input either: the scenarios with an external force (Figs. 6-9) run in
:mod:`omr_freq.simulate` and the engine.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from . import model
from .controllers import Controller, control_force, make_controller
from .errors import ParameterError, check_choice
from .observers import Observer
from .params import CHANNELS, RobotParams

if TYPE_CHECKING:
    import control as ct

    from .simulate import Reference

__all__ = ["FORMS", "INPUTS", "OUTPUTS", "closed_loop", "initial_state"]

#: The two ways :func:`closed_loop` builds the loop.
FORMS: tuple[str, ...] = ("interconnect", "monolithic")
_Q = ["qx", "qy", "qt"]
_V = ["vx", "vy", "vt"]
_F = ["Fx", "Fy", "Ft"]
_TAU = ["tx", "ty", "tt"]
_U = ["u1", "u2", "u3"]
#: The loop's inputs (none: the reference is inside) and outputs.
INPUTS: tuple[str, ...] = ()
OUTPUTS: tuple[str, ...] = (*_Q, *_F)


def closed_loop(
    observer: Observer,
    controller: Controller | str,
    reference: Reference,
    *,
    robot: RobotParams | None = None,
    form: Literal["interconnect", "monolithic"] = "interconnect",
) -> ct.InterconnectedSystem | ct.NonlinearIOSystem:
    """Robot + observer + controller tracking ``reference``, as a python-control system.

    Parameters
    ----------
    observer
        A three-channel :class:`~omr_freq.observers.Observer`; its ``params`` are the model the
        controller and the observer use.
    controller
        An LPD/NPD instance or a name of :func:`omr_freq.controllers.make_controller`.
    reference
        ``reference(t) -> (qd, qd', qd'')``, e.g. :class:`~omr_freq.scenarios.CircleReference`.
        A piecewise reference (the square) is evaluated as it is; integrate it piece by piece
        (``input_output_response`` does not restart at corners).
    robot
        The simulated robot (default: the observer's model). It receives u = B_nominal^-1 tau
        through its own B(theta), as the engine's ``actuation="voltage"``.
    form
        ``"interconnect"``: three named blocks (robot ``nlsys``, law ``nlsys`` without state,
        observer ``ss``) joined by ``control.interconnect``; ``"monolithic"``: one ``nlsys``.

    Returns
    -------
    control.InterconnectedSystem or control.NonlinearIOSystem
        No inputs; outputs q (``qx, qy, qt``) and F^ (``Fx, Fy, Ft``); state [q, q', z] (see
        :func:`initial_state`).
    """
    import control as ct  # lazily: python-control pulls in matplotlib

    if not isinstance(observer, Observer) or observer.channels != CHANNELS:
        raise ParameterError(
            f"`observer` must be a three-channel Observer (the robot loop), got {observer!r}"
        )
    ctrl = make_controller(controller)
    plant = observer.params if robot is None else robot
    if not isinstance(plant, RobotParams):
        raise ParameterError(f"`robot` must be a RobotParams or None, got {robot!r}")
    if not callable(reference):
        raise ParameterError(f"`reference` must be callable as reference(t), got {reference!r}")
    check_choice("form", form, FORMS)
    nominal = observer.params
    M = nominal.M_diag

    def law(t: float, q: NDArray, v: NDArray, fh: NDArray) -> tuple[NDArray, NDArray]:
        qd, qd_dot, qd_ddot = reference(t)
        tau, _, _ = control_force(ctrl, M, q - qd, v - qd_dot, qd_ddot, fh)
        return model.voltages_from_forces(nominal, q[2], tau), tau

    if form == "monolithic":
        measured_q = observer.measured_label == "q"

        def update(t: float, x: NDArray, u: NDArray, params: dict) -> NDArray:
            q, v, z = x[:3], x[3:6], x[6:]
            y = q if measured_q else v
            volts, tau = law(t, q, v, observer.F_hat(z, y))
            return np.concatenate(
                [v, model.acceleration(plant, q, v, volts), observer.derivative(z, y, tau)]
            )

        def output(t: float, x: NDArray, u: NDArray, params: dict) -> NDArray:
            y = x[:3] if measured_q else x[3:6]
            return np.concatenate([x[:3], observer.F_hat(x[6:], y)])

        return ct.nlsys(
            update, output, inputs=0, outputs=list(OUTPUTS),
            states=[*_Q, *_V, *observer.state_labels], name="omr_loop",
        )  # fmt: skip

    def robot_update(t: float, x: NDArray, u: NDArray, params: dict) -> NDArray:
        return np.concatenate([x[3:], model.acceleration(plant, x[:3], x[3:], u)])

    def law_output(t: float, x: NDArray, u: NDArray, params: dict) -> NDArray:
        volts, tau = law(t, u[:3], u[3:6], u[6:9])
        return np.concatenate([volts, tau])

    blocks = [
        ct.nlsys(
            robot_update, lambda t, x, u, params: x, inputs=_U, outputs=[*_Q, *_V], states=6,
            name="robot",
        ),
        ct.nlsys(
            None, law_output, inputs=[*_Q, *_V, *_F], outputs=[*_U, *_TAU], name="controller"
        ),
    ]  # fmt: skip
    ss = observer.as_statespace()
    measured = _Q if observer.measured_label == "q" else _V
    blocks.append(
        ct.ss(ss.A, ss.B, ss.C, ss.D, inputs=[*measured, *_TAU], outputs=_F, name="observer")
    )
    return ct.interconnect(blocks, inputs=[], outputs=list(OUTPUTS))


def initial_state(observer: Observer, q0: object, q_dot0: object) -> NDArray[np.float64]:
    """[q0, q'0, z0] with the observer started from its estimates of the measured y0."""
    if not isinstance(observer, Observer):
        raise ParameterError(f"`observer` must be an Observer, got {observer!r}")
    q0 = np.asarray(q0, dtype=float)
    q_dot0 = np.asarray(q_dot0, dtype=float)
    if q0.shape != (3,) or q_dot0.shape != (3,):
        raise ParameterError(
            f"`q0` and `q_dot0` must have shape (3,), got {q0.shape} and {q_dot0.shape}"
        )
    y0 = q0 if observer.measured_label == "q" else q_dot0
    return np.concatenate([q0, q_dot0, observer.initial_state(y0)])
