"""A :class:`~omr_freq.sim.spec.Loop` as the arrays the kernels read (``ix``, ``P``, x0, edges).

Each block is filled from the object that defines it: the reference and the disturbance give
their tables (checked against their own values), the robot its matrices (:mod:`omr_freq.model`),
the observer its derived realization (:mod:`omr_freq.observers`, :mod:`omr_freq.discrete`), the
controller its gains. Nothing of a model is written here as a formula.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from omr_freq import layout as L
from omr_freq.errors import ParameterError
from omr_freq.models.arm import ArmParams, arm_block
from omr_freq.models.block_kernels import ACT_SIZE
from omr_freq.models.robot import coriolis_matrix, input_matrix, input_matrix_inv
from omr_freq.models.robot import plant_block as plant_block_of
from omr_freq.models.signals_kernels import DIST_ROW, REF_ROW, reference_eval
from omr_freq.observers.nonlinear import (
    continuous_block,
    linear_observer,
    observer_kind,
    ramp_time,
)
from omr_freq.params import CHANNELS, PlantModel, RobotParams
from omr_freq.sim.spec import Loop

__all__ = ["Packed", "affine_in_angle", "build_header", "pack", "signals_of"]

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Packed:
    """A loop as arrays: header ``ix``, parameters ``P``, segment ``edges``, initial state ``x0``
    and, for a sampled loop, the discrete observer's and filter's initial states and the noise."""

    ix: NDArray[np.int64]
    P: Array
    edges: Array
    x0: Array
    z0: Array | None = None
    xf0: Array | None = None
    noise_q: Array | None = None
    noise_v: Array | None = None
    discrete_observers: tuple = ()
    tabulated: bool = True


def affine_in_angle(fn, p: RobotParams) -> Array:
    """[Mc, Ms, M0] with fn(p, theta) = cos(theta) Mc + sin(theta) Ms + M0 (B and B^-1 of
    :mod:`omr_freq.model` are affine in (cos theta, sin theta, 1))."""
    f0, fpi, fhalf = fn(p, 0.0), fn(p, math.pi), fn(p, math.pi / 2)
    m0 = 0.5 * (f0 + fpi)
    return np.ascontiguousarray(np.stack([0.5 * (f0 - fpi), fhalf - m0, m0]))


# --- segments and signal tables ------------------------------------------------------------------


def edges_of(loop: Loop) -> Array:
    """[0, breakpoints..., T] (continuous) or [0, breakpoints in (0, T]..., T + Ts] (sampled: the
    last sample sees the right limit like every other one). A continuous tvgeso adds the end of
    its ramp (its gains' derivative jumps there)."""
    bps = {float(b) for b in loop.reference.breakpoints}
    for s in signals_of(loop):
        if s is not None:
            bps.update(float(b) for b in s.breakpoints)
    T = loop.duration
    if loop.sampling is None:
        if observer_kind(loop.observer) == L.OBS_SCHEDULED:
            bps.add(ramp_time(loop.observer))
        return np.array([0.0, *sorted(b for b in bps if 0.0 < b < T), T])
    inner = sorted(b for b in bps if 0.0 < b <= T)
    return np.array([0.0, *inner, T + loop.sampling.Ts])


def signals_of(loop: Loop) -> tuple:
    """The disturbance's signal of each channel (None: none): an ``AdditiveDisturbance`` (the
    robot), a ``JointDisturbance`` (the arm) or a bare signal (a channel; the robot's x, the
    arm's q1)."""
    d = loop.disturbance
    nc = len(loop.channels)
    if d is None:
        return (None,) * nc
    if hasattr(d, "signals"):
        signals = tuple(d.signals)
        if len(signals) != nc:
            raise ParameterError(
                f"`disturbance` {type(d).__name__} has {len(signals)} signals, the loop "
                f"{nc} channels {loop.channels}: give the robot an AdditiveDisturbance, the arm "
                "a JointDisturbance, a channel one signal"
            )
        return signals
    return (d,) + (None,) * (nc - 1)  # a bare signal acts on the first channel


def table_values(rows: Array, t: float) -> list[Array]:
    """(qd, qd', qd'') at t of table rows (n_ch, REF_ROW), by the kernel's own (plain) function."""
    nc = rows.shape[0]
    out = np.zeros(3 * nc)
    reference_eval(np.ascontiguousarray(rows).ravel(), 0, 0, nc, float(t), out, 0, nc, 2 * nc)
    return [out[:nc], out[nc : 2 * nc], out[2 * nc :]]


def reference_table(reference: object, edges: Array, nc: int) -> Array:
    """Per segment and channel the rows [a, b, t_k, c, s, w, a2, a3] of
    :mod:`omr_freq.models.signals_kernels`.

    A reference that can tabulate itself (``reference.table(edges)``) does so; any other must be
    affine in each piece and is read off by evaluating it. Either way the table is checked
    against the reference at three points per segment.
    """
    nseg = edges.size - 1
    if hasattr(reference, "table"):
        tab = np.asarray(reference.table(edges), dtype=float).reshape(nseg, nc, REF_ROW)
    else:
        tab = np.zeros((nseg, nc, REF_ROW))
        for k in range(nseg):
            a, b = edges[k], edges[k + 1]
            tp = 0.5 * (a + b)
            tab[k, :, 0] = np.asarray(reference(a, tp)[0], dtype=float)
            tab[k, :, 1] = np.asarray(reference(tp, tp)[1], dtype=float)
            tab[k, :, 2] = a
    names = ("qd", "qd_dot", "qd_ddot")
    checks = []  # (t, name, reference's value, table's value) at three points per segment
    for k in range(nseg):
        a, b = edges[k], edges[k + 1]
        tp = 0.5 * (a + b)
        for t in (a, tp, b):
            want = reference(t, tp)
            got = table_values(tab[k], t)
            for n, v, g in zip(names, want, got, strict=True):
                checks.append((t, n, np.broadcast_to(np.asarray(v, dtype=float), g.shape), g))
    want = np.array([c[2] for c in checks]).reshape(len(checks), -1)
    got = np.array([c[3] for c in checks]).reshape(len(checks), -1)
    ok = np.abs(got - want) <= 1e-12 + 1e-12 * np.abs(want)  # np.allclose's rule, all at once
    if not ok.all():
        t, name, v, g = checks[int(np.argmin(ok.all(axis=1)))]
        raise ParameterError(
            f"the compiled loop cannot represent `reference` {type(reference).__name__}: {name} "
            f"at t = {t:g} s is {v.tolist()}, its per-piece affine/sinusoidal table gives "
            f"{g.tolist()}; use backend='scipy' for this reference (continuous loops)"
        )
    return tab


def disturbance_table(signals: tuple, edges: Array) -> tuple[Array, Array]:
    """Smooth part [offset, slope, amp, omega, phase] per channel and a constant per segment.

    Signals with ``smooth_part()`` give it (Sine, Ramp); any other must be constant in each piece
    (Step, HeldGaussian) and is read at the segment midpoints. Checked at two more points per
    segment, value and derivative.
    """
    nc = len(signals)
    nseg = edges.size - 1
    dsm = np.zeros((nc, DIST_ROW))
    dpc = np.zeros((nseg, nc))
    mid = 0.5 * (edges[:-1] + edges[1:])
    width = np.diff(edges)
    for j, sig in enumerate(signals):
        if sig is None:
            continue
        if hasattr(sig, "smooth_part"):
            dsm[j] = sig.smooth_part()
        else:
            dpc[:, j] = np.broadcast_to(np.asarray(sig(mid), dtype=float), mid.shape)
        for frac in (0.25, 0.75):
            t = edges[:-1] + frac * width
            want = np.broadcast_to(np.asarray(sig(t), dtype=float), t.shape)
            want_dot = np.broadcast_to(np.asarray(sig.derivative(t), dtype=float), t.shape)
            phase = dsm[j, 3] * t + dsm[j, 4]
            got = dsm[j, 0] + dsm[j, 1] * t + dsm[j, 2] * np.sin(phase) + dpc[:, j]
            got_dot = dsm[j, 1] + dsm[j, 2] * dsm[j, 3] * np.cos(phase)
            if not (
                np.allclose(got, want, rtol=1e-12, atol=1e-12)
                and np.allclose(got_dot, want_dot, rtol=1e-9, atol=1e-9)
            ):
                raise ParameterError(
                    f"the compiled loop cannot represent disturbance {type(sig).__name__} of "
                    f"channel {j}: it must be Sine, Ramp or constant between its breakpoints "
                    "(Step, HeldGaussian); use backend='scipy' for this disturbance (continuous "
                    "loops)"
                )
    return dsm, dpc


# --- blocks ---------------------------------------------------------------------------------------


def plant_block(loop: Loop, plant: RobotParams | PlantModel | ArmParams | None = None) -> Array:
    """The robot's block (:func:`omr_freq.models.omr_kernels.omr_plant_block`), a channel's
    [M_j, C_jj] or the arm's (:func:`omr_freq.models.arm.arm_block`, with the observer's nominal
    inertias) of ``plant`` (default the loop's true plant) in the loop."""
    p = loop.true_plant if plant is None else plant
    if isinstance(p, ArmParams):
        return arm_block(p, nominal=loop.observer.M)
    if not loop.is_robot:
        j = CHANNELS.index(loop.channels[0])
        return np.array([p.M_diag[j], coriolis_matrix(p, 0.0)[j, j]])
    fr = loop.friction
    return plant_block_of(p, fr.coulomb_n, fr.viscous_n_s_m, fr.v_eps_m_s)


def observer_block(loop: Loop) -> Array:
    """The continuous observer's block, per channel A, B_y, B_tau, C, D_y, D_tau = 0, M_j, the
    estimate maps and its kind's own part (:func:`omr_freq.observers.nonlinear.continuous_block`).
    """
    return continuous_block(loop.observer)


def controller_block(ctrl: object) -> tuple[Array, int, int]:
    """The controller's block, kind and shared flag (:attr:`omr_freq.controllers.NPD.block`)."""
    return ctrl.block


def _theta_free(bp: Array, bc: Array) -> tuple[Array, bool]:
    """B_1(theta) C(theta) for cos/sin/constant parts: its constant part and whether the product
    is free of theta (to rounding): the product is P0 + cos P1 + sin P2 + cos 2th P3 + sin 2th P4.
    """
    pr = np.einsum("aij,qjk->aqik", bp, bc)  # part a of B_1 times part q of C
    const = pr[2, 2] + 0.5 * (pr[0, 0] + pr[1, 1])
    varying = np.stack([pr[0, 2] + pr[2, 0], pr[1, 2] + pr[2, 1], pr[0, 0] - pr[1, 1],
                        pr[0, 1] + pr[1, 0]])  # fmt: skip
    scale = max(float(np.abs(const).max()), 1e-300)
    return const, bool(np.abs(varying).max() <= 1e-13 * scale)


def nominal_parts(loop: Loop) -> tuple[Array, Array, tuple[Array, bool]]:
    """B and B^-1 of the loop's nominal model as cos/sin/constant parts (the observer's and the
    controller's: the same for every plant a campaign draws), and the observer's force map
    B_nominal B_nominal^-1 as :func:`_theta_free` gives it."""
    nominal = loop.observer.params
    bo, bci = affine_in_angle(input_matrix, nominal), affine_in_angle(input_matrix_inv, nominal)
    return bo, bci, _theta_free(bo, bci)


def actuation_block(
    loop: Loop,
    plant: RobotParams | PlantModel | None = None,
    nominal: tuple[Array, Array, tuple[Array, bool]] | None = None,
) -> tuple[Array, int]:
    """[B_ctrl^-1 parts, B_obs parts, Tp, To, u_limit] and the actuation mode, with ``plant``
    acting (default the loop's true plant; ``nominal``: :func:`nominal_parts`, if known)."""
    true = loop.true_plant if plant is None else plant
    ulim = loop.actuators.u_limit_v
    bp = affine_in_angle(input_matrix, true)
    if loop.actuation == "force":
        bo, bci = bp, affine_in_angle(input_matrix_inv, true)
        same = True
    else:
        bo, bci, observed = nominal_parts(loop) if nominal is None else nominal
        params = loop.observer.params
        same = true.p2 == params.p2 and true.L0 == params.L0
    tp = to = np.eye(3)
    if ulim is not None:
        mode = L.ACT_GENERAL
    elif same:
        mode = L.ACT_EXACT
    else:
        tp, ok_p = _theta_free(bp, bci)
        to, ok_o = observed
        mode = L.ACT_CONSTANT if ok_p and ok_o else L.ACT_GENERAL
    block = np.concatenate(
        [bci.ravel(), bo.ravel(), tp.ravel(), to.ravel(), [0.0 if ulim is None else ulim]]
    )
    assert block.size == ACT_SIZE
    return block, mode


# --- the whole loop -------------------------------------------------------------------------------


def build_header(loop: Loop, nseg: int, r: int, blocks: dict[str, Array], flags: dict[str, int]):
    ix = np.zeros(L.H_SIZE, dtype=np.int64)
    obs = linear_observer(loop.observer)  # a rival's structure is its linear base's
    ix[L.H_NC] = len(loop.channels)
    ix[L.H_R] = r
    ix[L.H_MEASQ] = int(obs.measured_label == "q")
    ix[L.H_PLANT] = (
        L.PLANT_ARM if loop.is_arm else L.PLANT_OMR if loop.is_robot else L.PLANT_CHANNEL
    )
    ix[L.H_NSEG] = nseg
    ix[L.H_PD_EST] = int(loop.pd_on == "estimated")
    ix[L.H_COUPLED] = int(loop.total == "coupled")
    ix[L.H_FRIC] = int(loop.friction.active)
    ix[L.H_SAT] = int(loop.actuators.u_limit_v is not None)
    ix[L.H_OBS] = observer_kind(loop.observer)
    for key, value in flags.items():
        ix[getattr(L, key)] = value
    names = ("REF", "DIST", "PLANT", "OBS", "CTRL", "ACT", "SAMP")
    offset = 0
    parts = []
    for name in names:
        ix[getattr(L, f"H_O_{name}")] = offset
        block = np.ascontiguousarray(blocks.get(name, np.zeros(0)), dtype=float).ravel()
        parts.append(block)
        offset += block.size
    return ix, np.concatenate(parts)


def pack(loop: Loop, tabulate: bool = True) -> Packed:
    """The continuous loop as kernel arrays (any loop: :func:`.sampled_pack.pack_loop`).

    ``tabulate=False`` leaves the reference and disturbance tables at zero, for a caller that
    writes the signals' values into them time by time (:func:`write_signals`).
    """
    if loop.sampling is not None:
        raise ParameterError(
            "pack() packs continuous loops; a sampled loop: sampled_pack.pack_loop"
        )
    edges = edges_of(loop)
    nc = len(loop.channels)
    if tabulate:
        dsm, dpc = disturbance_table(signals_of(loop), edges)
        ref = reference_table(loop.reference, edges, nc)
    else:
        dsm, dpc = np.zeros((nc, DIST_ROW)), np.zeros((edges.size - 1, nc))
        ref = np.zeros((edges.size - 1, nc, REF_ROW))
    ctrl, kind, shared = controller_block(loop.controller)
    act, mode = actuation_block(loop) if loop.is_robot else (np.zeros(ACT_SIZE), L.ACT_EXACT)
    blocks = {
        "REF": ref, "DIST": np.concatenate([dsm.ravel(), dpc.ravel()]),
        "PLANT": plant_block(loop), "OBS": observer_block(loop), "CTRL": ctrl, "ACT": act,
    }  # fmt: skip
    flags = {"H_MODE": L.MODE_CONTINUOUS, "H_CTRL": kind, "H_SHARED": shared, "H_ACT": mode}
    obs = linear_observer(loop.observer)
    ix, P = build_header(loop, edges.size - 1, obs.order, blocks, flags)
    q0, qd0 = np.asarray(loop.q0), np.asarray(loop.q_dot0)
    z0 = obs.initial_state(q0 if obs.measured_label == "q" else qd0)
    return Packed(ix=ix, P=P, edges=edges, x0=np.concatenate([q0, qd0, z0]), tabulated=tabulate)


def write_signals(loop: Loop, pk: Packed, k: int, t: float, tp: float) -> None:
    """Write the reference's and the disturbance's values at t (piece of ``tp``) into segment k
    of ``pk.P`` as table rows exact at t: [qd, qd', t, 0, 0, 0, qd''/2, 0] and a smooth part
    d(t) - d'(t) t + d'(t) t (for signals given as plain functions)."""
    nc = len(loop.channels)
    o = int(pk.ix[L.H_O_REF]) + k * nc * REF_ROW
    qd, qdd, qddd = (np.broadcast_to(np.asarray(v, dtype=float), (nc,)) for v in
                     loop.reference(t, tp))  # fmt: skip
    rows = pk.P[o : o + nc * REF_ROW].reshape(nc, REF_ROW)
    rows[:] = 0.0
    rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 6] = qd, qdd, t, 0.5 * qddd
    od = int(pk.ix[L.H_O_DIST])
    for j, sig in enumerate(signals_of(loop)):
        if sig is None:
            continue
        d, dd = float(sig(t, tp)), float(sig.derivative(t, tp))
        pk.P[od + j * DIST_ROW : od + (j + 1) * DIST_ROW] = (d - dd * t, dd, 0.0, 0.0, 0.0)
