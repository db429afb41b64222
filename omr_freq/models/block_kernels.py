"""Kernels of the observer, the controller and the actuation path, each written once.

Observer (``OBS_LINEAR``): every ESO of the paper is linear in its realization from measurements,
z' = A z + B_y y + B_tau tau, F^ = C z + D_y y (continuous) or the same with z[k + 1] on the left
and a possible D_tau tau[k] (discrete); the matrices are derived once (:mod:`omr_freq.symbolic`,
:mod:`omr_freq.discrete`) and read into the block. Per channel the block holds A (r x r), B_y (r),
B_tau (r), C (r), D_y, D_tau, the nominal M_j, and the affine maps from (z, y) to the estimates
q^ and q'^ (r + 1 each; zero where the observer does not estimate that state).

Controller: the PD gains of Eq. (10) from the block [p0n, p1n, d0n, d1n, alpha_p, alpha_d,
ln beta_p, ln beta_d] (an LPD has p1n = d1n = 0), and the control law (8)-(9),
tau = M (qd'' - kp e - kd e') + F^.

Actuation (robot): u = B_ctrl(theta)^-1 tau (clipped to +-u_limit), the plant receives
B_plant(theta) u and the observer is told B_obs(theta) u; the block holds B_ctrl^-1 and B_obs (as
cos/sin/constant parts), the constant maps Tp = B_plant B_ctrl^-1 and To = B_obs B_ctrl^-1 (used
when they do not depend on theta and nothing is clipped) and u_limit.
"""

from __future__ import annotations

import math

from omr_freq.layout import ACT_CONSTANT, ACT_GENERAL, CTRL_NPD
from omr_freq.models.omr_kernels import OMR_B, b_entry

__all__ = ["KERNELS", "obs_stride"]

ACT_BCI = 0
ACT_BO = 27
ACT_TP = 54
ACT_TO = 63
ACT_ULIM = 72
ACT_SIZE = 73

KERNEL_CONSTANTS = ("ACT_BCI", "ACT_BO", "ACT_TP", "ACT_TO", "ACT_ULIM", "ACT_SIZE")


def obs_stride(r):
    """Floats per channel in an observer block of r states."""
    return r * r + 5 * r + 5


def obs_output(P, o, r, j, z, oz, y):
    """F^ of channel j without the tau feedthrough: C z + D_y y."""
    b = o + j * obs_stride(r)
    c = b + r * r + 2 * r
    fh = P[c + r] * y
    for i in range(r):
        fh += P[c + i] * z[oz + i]
    return fh


def obs_feedthrough_tau(P, o, r, j):
    """D_tau of channel j (nonzero only for a discretized observer with a tau feedthrough)."""
    return P[o + j * obs_stride(r) + r * r + 3 * r + 1]


def obs_mass(P, o, r, j):
    """The observer's nominal inertia M_j of channel j."""
    return P[o + j * obs_stride(r) + r * r + 3 * r + 2]


def obs_update(P, o, r, j, z, oz, y, tau, out, oo):
    """A z + B_y y + B_tau tau of channel j into out[oo:oo + r] (z' or z[k + 1])."""
    b = o + j * obs_stride(r)
    for i in range(r):
        acc = P[b + r * r + i] * y + P[b + r * r + r + i] * tau
        for m in range(r):
            acc += P[b + i * r + m] * z[oz + m]
        out[oo + i] = acc


def obs_estimate(P, o, r, j, z, oz, y, which):
    """The observer's estimate of q (which = 0) or q' (which = 1) of channel j."""
    e = o + j * obs_stride(r) + r * r + 3 * r + 3 + which * (r + 1)
    acc = P[e + r] * y
    for i in range(r):
        acc += P[e + i] * z[oz + i]
    return acc


def expit(x):
    """1 / (1 + exp(-x)) without overflow for any finite x."""
    if x >= 0.0:
        return 1.0 / (1.0 + math.exp(-x))
    ez = math.exp(x)
    return ez / (1.0 + ez)


def pd_gains(kind, shared, P, o, e, ed):
    """(kp, kd) of Eq. (10) at (e, e'); constant for an LPD."""
    if kind == CTRL_NPD:
        w = e * ed
        gp = expit(P[o + 4] * w - P[o + 6])
        gd = gp if shared else expit(P[o + 5] * w - P[o + 7])
        return P[o] + P[o + 1] * gp, P[o + 2] + P[o + 3] * gd
    return P[o], P[o + 2]


def control_law(M, qddd, kp, kd, e, ed, fh):
    """Eqs. (8)-(9): tau = M (qd'' - kp e - kd e') + F^."""
    return M * (qddd - kp * e - kd * ed) + fh


def actuate(mode, sat, P, oa, op, th, tau, ot, tp, otp, to, oto, u, ou, want_u):
    """Commanded force tau[ot:ot + 3] -> applied tp, observer's to and wheel voltages u."""
    if mode == ACT_CONSTANT:
        for i in range(3):
            a = 0.0
            b = 0.0
            for j in range(3):
                a += P[oa + ACT_TP + 3 * i + j] * tau[ot + j]
                b += P[oa + ACT_TO + 3 * i + j] * tau[ot + j]
            tp[otp + i] = a
            to[oto + i] = b
    elif mode != ACT_GENERAL:
        for i in range(3):
            tp[otp + i] = tau[ot + i]
            to[oto + i] = tau[ot + i]
    if mode != ACT_GENERAL and not want_u:
        return
    ct = math.cos(th)
    st = math.sin(th)
    lim = P[oa + ACT_ULIM]
    for i in range(3):
        ui = 0.0
        for j in range(3):
            ui += b_entry(P, oa + ACT_BCI, ct, st, i, j) * tau[ot + j]
        if sat:
            ui = min(max(ui, -lim), lim)
        u[ou + i] = ui
    if mode == ACT_GENERAL:
        for i in range(3):
            a = 0.0
            b = 0.0
            for j in range(3):
                a += b_entry(P, op + OMR_B, ct, st, i, j) * u[ou + j]
                b += b_entry(P, oa + ACT_BO, ct, st, i, j) * u[ou + j]
            tp[otp + i] = a
            to[oto + i] = b


KERNELS = (
    obs_stride, obs_output, obs_feedthrough_tau, obs_mass, obs_update, obs_estimate, expit,
    pd_gains, control_law, actuate,
)  # fmt: skip
INLINE = ()
