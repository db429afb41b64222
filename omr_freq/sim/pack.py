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

from .. import layout as L
from ..controllers import NPD
from ..errors import ParameterError
from ..model import coriolis_matrix, input_matrix, input_matrix_inv
from ..models.block_kernels import ACT_SIZE, obs_stride
from ..models.omr_kernels import OMR_SIZE
from ..models.signals_kernels import DIST_ROW, REF_ROW
from ..params import CHANNELS, RobotParams
from .spec import Loop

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


def affine_in_angle(fn, p: RobotParams) -> Array:  # noqa: ANN001
    """[Mc, Ms, M0] with fn(p, theta) = cos(theta) Mc + sin(theta) Ms + M0 (B and B^-1 of
    :mod:`omr_freq.model` are affine in (cos theta, sin theta, 1))."""
    f0, fpi, fhalf = fn(p, 0.0), fn(p, math.pi), fn(p, math.pi / 2)
    m0 = 0.5 * (f0 + fpi)
    return np.ascontiguousarray(np.stack([0.5 * (f0 - fpi), fhalf - m0, m0]))


# --- segments and signal tables ------------------------------------------------------------------


def edges_of(loop: Loop) -> Array:
    """[0, breakpoints..., T] (continuous) or [0, breakpoints in (0, T]..., T + Ts] (sampled: the
    last sample sees the right limit like every other one)."""
    bps = {float(b) for b in loop.reference.breakpoints}
    for s in signals_of(loop):
        if s is not None:
            bps.update(float(b) for b in s.breakpoints)
    T = loop.duration
    if loop.sampling is None:
        return np.array([0.0, *sorted(b for b in bps if 0.0 < b < T), T])
    inner = sorted(b for b in bps if 0.0 < b <= T)
    return np.array([0.0, *inner, T + loop.sampling.Ts])


def signals_of(loop: Loop) -> tuple:
    d = loop.disturbance
    if d is None:
        return (None,) * len(loop.channels)
    if hasattr(d, "signals"):
        if not loop.is_robot:
            raise ParameterError("a channel loop takes one disturbance signal, not three")
        return tuple(d.signals)
    if loop.is_robot:
        return (d, None, None)  # a bare signal acts on x
    return (d,)


def reference_table(reference: object, edges: Array, nc: int) -> Array:
    """Per segment and channel [a, b, t_k, c, s, w]: qd = a + b (t - t_k) + c cos wt + s sin wt.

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
    for k in range(nseg):
        a, b = edges[k], edges[k + 1]
        tp = 0.5 * (a + b)
        for t in (a, tp, b):
            want = [np.asarray(v, dtype=float) for v in reference(t, tp)]
            c, s, w = tab[k, :, 3], tab[k, :, 4], tab[k, :, 5]
            cw, sw = np.cos(w * t), np.sin(w * t)
            got = [
                tab[k, :, 0] + tab[k, :, 1] * (t - tab[k, :, 2]) + c * cw + s * sw,
                tab[k, :, 1] + w * (s * cw - c * sw),
                -w * w * (c * cw + s * sw),
            ]
            for name, g, v in zip(("qd", "qd_dot", "qd_ddot"), got, want, strict=True):
                if not np.allclose(g, v, rtol=1e-12, atol=1e-12):
                    raise ParameterError(
                        f"the compiled loop cannot represent `reference` "
                        f"{type(reference).__name__}: {name} at t = {t:g} s is {v.tolist()}, "
                        f"its per-piece affine/sinusoidal table gives {g.tolist()}; use "
                        "backend='scipy' for this reference"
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
                    "(Step, HeldGaussian); use backend='scipy' for this disturbance"
                )
    return dsm, dpc


# --- blocks ---------------------------------------------------------------------------------------


def plant_block(loop: Loop) -> Array:
    """The robot's M, C0, C1, B parts, p2 and friction, or a channel's [M_j, C_jj]."""
    p = loop.true_plant
    c0 = coriolis_matrix(p, 0.0)
    if not loop.is_robot:
        j = CHANNELS.index(loop.channels[0])
        return np.array([p.M_diag[j], c0[j, j]])
    fr = loop.friction
    block = np.concatenate([
        p.M_diag, c0.ravel(), (coriolis_matrix(p, 1.0) - c0).ravel(),
        affine_in_angle(input_matrix, p).ravel(), [p.p2], fr.coulomb_n, fr.viscous_n_s_m,
        [fr.v_eps_m_s],
    ])  # fmt: skip
    assert block.size == OMR_SIZE
    return block


def _estimate_maps(obs: object, r: int, j: int) -> tuple[Array, Array]:
    """Affine maps (z, y) -> q^ and (z, y) -> q'^ of channel j, read off the derived maps."""
    one = obs.with_initial_estimates() if hasattr(obs, "with_initial_estimates") else obs
    nc = len(one.channels)
    rows = np.zeros((2, r + 1))
    for m in range(r + 1):
        z = np.zeros(nc * r)
        y = np.zeros(nc)
        if m < r:
            z[j * r + m] = 1.0
        else:
            y[j] = 1.0
        est = one.estimates(z, y)[:, j]  # (order,)
        if one.measured_label == "q":
            rows[0, m], rows[1, m] = est[0], est[1]
        else:
            rows[1, m] = est[0]
    return rows[0], rows[1]


def observer_block(loop: Loop) -> Array:
    """Per channel A, B_y, B_tau, C, D_y, D_tau = 0, M_j and the estimate maps (continuous)."""
    obs = loop.observer
    m = obs.matrices
    r = obs.order
    out = []
    for j in range(len(obs.channels)):
        s = slice(j * r, (j + 1) * r)
        eq, ev = _estimate_maps(obs, r, j)
        out.append(np.concatenate([
            m["A"][s, s].ravel(), m["B_y"][s, j], m["B_tau"][s, j], m["C"][j, s],
            [m["D_y"][j], 0.0, obs.M[j]], eq, ev,
        ]))  # fmt: skip
        assert out[-1].size == obs_stride(r)
    return np.concatenate(out)


def controller_block(ctrl: object) -> tuple[Array, int, int]:
    """([p0n, p1n, d0n, d1n, alpha_p, alpha_d, ln beta_p, ln beta_d], kind, shared)."""
    if isinstance(ctrl, NPD):
        v = np.array([ctrl.p0n, ctrl.p1n, ctrl.d0n, ctrl.d1n, ctrl.alpha_p, ctrl.alpha_d,
                      math.log(ctrl.beta_p), math.log(ctrl.beta_d)])  # fmt: skip
        shared = int(v[4] == v[5] and v[6] == v[7])
        return v, L.CTRL_NPD, shared
    return np.array([ctrl.Kp, 0.0, ctrl.Kd, 0.0, 0.0, 0.0, 0.0, 0.0]), L.CTRL_LPD, 0


def _theta_free(bp: Array, bc: Array) -> tuple[Array, bool]:
    """B_1(theta) C(theta) for cos/sin/constant parts: its constant part and whether the product
    is free of theta (to rounding). The product is P0 + cos P1 + sin P2 + cos 2th P3 + sin 2th P4."""
    pr = np.einsum("aij,qjk->aqik", bp, bc)  # part a of B_1 times part q of C
    const = pr[2, 2] + 0.5 * (pr[0, 0] + pr[1, 1])
    varying = np.stack([pr[0, 2] + pr[2, 0], pr[1, 2] + pr[2, 1], pr[0, 0] - pr[1, 1],
                        pr[0, 1] + pr[1, 0]])  # fmt: skip
    scale = max(float(np.abs(const).max()), 1e-300)
    return const, bool(np.abs(varying).max() <= 1e-13 * scale)


def actuation_block(loop: Loop) -> tuple[Array, int]:
    """[B_ctrl^-1 parts, B_obs parts, Tp, To, u_limit] and the actuation mode."""
    true = loop.true_plant
    nominal = loop.observer.params
    ulim = loop.actuators.u_limit_v
    bp = affine_in_angle(input_matrix, true)
    if loop.actuation == "force":
        bo, bci = bp, affine_in_angle(input_matrix_inv, true)
        same = True
    else:
        bo = affine_in_angle(input_matrix, nominal)
        bci = affine_in_angle(input_matrix_inv, nominal)
        same = true.p2 == nominal.p2 and true.L0 == nominal.L0
    tp = to = np.eye(3)
    if ulim is not None:
        mode = L.ACT_GENERAL
    elif same:
        mode = L.ACT_EXACT
    else:
        tp, ok_p = _theta_free(bp, bci)
        to, ok_o = _theta_free(bo, bci)
        mode = L.ACT_CONSTANT if ok_p and ok_o else L.ACT_GENERAL
    block = np.concatenate(
        [bci.ravel(), bo.ravel(), tp.ravel(), to.ravel(), [0.0 if ulim is None else ulim]]
    )
    assert block.size == ACT_SIZE
    return block, mode


# --- the whole loop -------------------------------------------------------------------------------


def build_header(loop: Loop, nseg: int, r: int, blocks: dict[str, Array], flags: dict[str, int]):  # noqa: ANN202
    ix = np.zeros(L.H_SIZE, dtype=np.int64)
    obs = loop.observer
    ix[L.H_NC] = len(loop.channels)
    ix[L.H_R] = r
    ix[L.H_MEASQ] = int(obs.measured_label == "q")
    ix[L.H_PLANT] = L.PLANT_OMR if loop.is_robot else L.PLANT_CHANNEL
    ix[L.H_NSEG] = nseg
    ix[L.H_PD_EST] = int(loop.pd_on == "estimated")
    ix[L.H_COUPLED] = int(loop.total == "coupled")
    ix[L.H_FRIC] = int(loop.friction.active)
    ix[L.H_SAT] = int(loop.actuators.u_limit_v is not None)
    ix[L.H_OBS] = L.OBS_LINEAR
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


def pack(loop: Loop) -> Packed:
    """The loop as kernel arrays (continuous or sampled)."""
    if loop.sampling is not None:
        from .sampled_pack import pack_sampled  # the discrete observer bank and the sensors

        return pack_sampled(loop)
    edges = edges_of(loop)
    nc = len(loop.channels)
    dsm, dpc = disturbance_table(signals_of(loop), edges)
    ctrl, kind, shared = controller_block(loop.controller)
    act, mode = actuation_block(loop) if loop.is_robot else (np.zeros(ACT_SIZE), L.ACT_EXACT)
    blocks = {
        "REF": reference_table(loop.reference, edges, nc), "DIST": np.concatenate([dsm.ravel(),
        dpc.ravel()]), "PLANT": plant_block(loop), "OBS": observer_block(loop), "CTRL": ctrl,
        "ACT": act,
    }  # fmt: skip
    flags = {"H_MODE": L.MODE_CONTINUOUS, "H_CTRL": kind, "H_SHARED": shared, "H_ACT": mode}
    ix, P = build_header(loop, edges.size - 1, loop.observer.order, blocks, flags)
    obs = loop.observer
    q0, qd0 = np.asarray(loop.q0), np.asarray(loop.q_dot0)
    z0 = obs.initial_state(q0 if obs.measured_label == "q" else qd0)
    return Packed(ix=ix, P=P, edges=edges, x0=np.concatenate([q0, qd0, z0]))
