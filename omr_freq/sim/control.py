"""The robot's closed loop as python-control systems: the ``"control"`` backend.

Three blocks, each evaluating the compiled loop's own kernels (their plain-Python form, on the
arrays :func:`omr_freq.sim.pack.pack` makes of the loop), and joined by python-control, not by
our code: the robot of Eq. (1) driven by wheel voltages (the plant kernels of
:mod:`omr_freq.models.omr_kernels`), the control law (8)-(11) with its actuation
(:mod:`omr_freq.models.block_kernels`: the PD gains, the law, u = B_nominal(theta)^-1 tau) and the
observer (its derived realization, :meth:`omr_freq.observers.Observer.as_statespace`; for
tvgeso and faleso, which are not LTI, an ``nlsys`` calling the observer kernels,
:meth:`omr_freq.observers.nonlinear.KernelObserver.as_nlsys`).
:func:`closed_loop` joins them with ``control.interconnect`` or writes the same loop as one
``nlsys``; ``control.input_output_response`` integrates either, and the tests hold the numba and
scipy backends against it.

The state is [q, q', z]; the loop has no inputs and outputs q and F^. It has no disturbance input:
the scenarios with an external force (Figs. 6-9) run on the other backends.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from omr_freq.controllers.pd import Controller, make_controller
from omr_freq.errors import ParameterError, check_choice
from omr_freq.layout import (
    ACT_GENERAL,
    H_CTRL,
    H_O_ACT,
    H_O_CTRL,
    H_O_PLANT,
    H_SAT,
    H_SHARED,
    OBS_LINEAR,
    PLANT_OMR,
)
from omr_freq.models.block_kernels import actuate, control_law, pd_gains
from omr_freq.models.omr_kernels import plant_accel, plant_force_from_u, plant_total_force
from omr_freq.observers.continuous import Observer
from omr_freq.observers.nonlinear import KernelObserver, linear_observer, observer_kind
from omr_freq.params import CHANNELS, PlantModel, RobotParams

if TYPE_CHECKING:
    import control as ct

    from omr_freq.models.signals import Reference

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
Array = NDArray[np.float64]


class _Blocks:
    """The robot's and the law's equations on one loop's kernel arrays."""

    def __init__(self, observer: Observer, ctrl: Controller, reference: Reference,
                 plant: RobotParams | PlantModel) -> None:  # fmt: skip
        from omr_freq.sim.pack import (
            pack,  # lazily: the loop description imports this module's users
        )
        from omr_freq.sim.spec import Loop

        loop = Loop(observer, ctrl, reference, 1.0, plant=plant, actuation="voltage")
        pk = pack(loop)
        self.ix, self.P, self.reference = pk.ix, pk.P, reference
        self.M = observer.M
        # The law always sends voltages: the general path, so u is computed and used.
        self.mode = ACT_GENERAL

    def robot(self, x: Array, u: Array) -> Array:
        """[q', q''] of the robot at x = [q, q'] under wheel voltages u."""
        P, op = self.P, int(self.ix[H_O_PLANT])
        tau, F = np.zeros(3), np.zeros(3)
        plant_force_from_u(P, op, x[2], np.asarray(u, dtype=float), 0, tau, 0)
        plant_total_force(PLANT_OMR, 0, 0, P, op, 3, x, tau, 0, np.zeros(3), 0, F, 0)
        return np.concatenate([x[3:], [plant_accel(PLANT_OMR, P, op, j, tau[j], F[j])
                                       for j in range(3)]])  # fmt: skip

    def law(self, t: float, q: Array, v: Array, fh: Array) -> tuple[Array, Array]:
        """(u, tau): the control law at measured q, q' and the estimate F^."""
        ix, P = self.ix, self.P
        qd, qd_dot, qd_ddot = (np.asarray(a, dtype=float) for a in self.reference(t))
        tau = np.zeros(3)
        for j in range(3):
            e, ed = q[j] - qd[j], v[j] - qd_dot[j]
            kp, kd = pd_gains(int(ix[H_CTRL]), int(ix[H_SHARED]), P, int(ix[H_O_CTRL]), e, ed)
            tau[j] = control_law(float(self.M[j]), qd_ddot[j], kp, kd, e, ed, float(fh[j]))
        u, tp, to = np.zeros(3), np.zeros(3), np.zeros(3)
        actuate(self.mode, int(ix[H_SAT]), P, int(ix[H_O_ACT]), int(ix[H_O_PLANT]), q[2], tau, 0,
                tp, 0, to, 0, u, 0, True)  # fmt: skip
        return u, to


def closed_loop(
    observer: Observer,
    controller: Controller | str,
    reference: Reference,
    *,
    robot: RobotParams | PlantModel | None = None,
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
        through its own B(theta).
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
    if not isinstance(plant, RobotParams | PlantModel):
        raise ParameterError(f"`robot` must be a RobotParams, a PlantModel or None, got {robot!r}")
    if not callable(reference):
        raise ParameterError(f"`reference` must be callable as reference(t), got {reference!r}")
    check_choice("form", form, FORMS)
    blocks = _Blocks(observer, ctrl, reference, plant)
    measured_q = linear_observer(observer).measured_label == "q"
    if observer_kind(observer) != OBS_LINEAR:
        face = KernelObserver(observer)
        return _loop_system(
            blocks, measured_q, form, face.F_hat, face.derivative, face.state_labels,
            lambda inputs, outputs: face.as_nlsys("observer", inputs=inputs, outputs=outputs),
        )  # fmt: skip

    def observer_block(inputs: list[str], outputs: list[str]) -> ct.StateSpace:
        ss = observer.as_statespace()
        return ct.ss(ss.A, ss.B, ss.C, ss.D, inputs=inputs, outputs=outputs, name="observer")

    return _loop_system(
        blocks, measured_q, form, lambda t, z, y: observer.F_hat(z, y),
        lambda t, z, y, tau: observer.derivative(z, y, tau), observer.state_labels, observer_block,
    )  # fmt: skip


def _loop_system(
    blocks: _Blocks,
    measured_q: bool,
    form: str,
    F_hat: Callable[..., Array],
    derivative: Callable[..., Array],
    state_labels: Sequence[str],
    observer_block: Callable[[list[str], list[str]], object],
) -> ct.InterconnectedSystem | ct.NonlinearIOSystem:
    """:func:`closed_loop` of an observer given by ``F_hat(t, z, y)``, ``derivative(t, z, y,
    tau)`` and its state labels (the monolithic form), or by ``observer_block(inputs, outputs)``,
    its block of the interconnection: the LTI observer's ``ss``, or for one that is not an LTI
    system (tvgeso, faleso) its kernels as an ``nlsys``
    (:class:`~omr_freq.observers.nonlinear.KernelObserver`)."""
    import control as ct

    if form == "monolithic":

        def update(t: float, x: Array, u: Array, params: dict) -> Array:
            q, v, z = x[:3], x[3:6], x[6:]
            y = q if measured_q else v
            volts, tau_obs = blocks.law(t, q, v, F_hat(t, z, y))
            return np.concatenate([blocks.robot(x[:6], volts), derivative(t, z, y, tau_obs)])

        def output(t: float, x: Array, u: Array, params: dict) -> Array:
            y = x[:3] if measured_q else x[3:6]
            return np.concatenate([x[:3], F_hat(t, x[6:], y)])

        return ct.nlsys(
            update, output, inputs=0, outputs=list(OUTPUTS),
            states=[*_Q, *_V, *state_labels], name="omr_loop",
        )  # fmt: skip

    def law_output(t: float, x: Array, u: Array, params: dict) -> Array:
        volts, tau_obs = blocks.law(t, u[:3], u[3:6], u[6:9])
        return np.concatenate([volts, tau_obs])

    measured = _Q if measured_q else _V
    parts = [
        ct.nlsys(lambda t, x, u, params: blocks.robot(x, u), lambda t, x, u, params: x,
                 inputs=_U, outputs=[*_Q, *_V], states=6, name="robot"),
        ct.nlsys(None, law_output, inputs=[*_Q, *_V, *_F], outputs=[*_U, *_TAU],
                 name="controller"),
        observer_block([*measured, *_TAU], _F),
    ]  # fmt: skip
    return ct.interconnect(parts, inputs=[], outputs=list(OUTPUTS))


def initial_state(observer: Observer, q0: object, q_dot0: object) -> Array:
    """[q0, q'0, z0] with the observer started from its estimates of the measured y0."""
    if not isinstance(observer, Observer):
        raise ParameterError(f"`observer` must be an Observer, got {observer!r}")
    q0 = np.asarray(q0, dtype=float)
    q_dot0 = np.asarray(q_dot0, dtype=float)
    if q0.shape != (3,) or q_dot0.shape != (3,):
        raise ParameterError(
            f"`q0` and `q_dot0` must have shape (3,), got {q0.shape} and {q_dot0.shape}"
        )
    base = linear_observer(observer)  # a rival's states are its linear base's
    y0 = q0 if base.measured_label == "q" else q_dot0
    return np.concatenate([q0, q_dot0, base.initial_state(y0)])
