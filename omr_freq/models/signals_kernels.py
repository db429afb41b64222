"""Kernels of the references and disturbances: one formula each, read from per-segment tables.

A reference is tabulated per segment k of [0, T] and channel j as the row
[a, b, t_k, c, s, w, a2, a3]:

    qd = a + b u + a2 u^2 + a3 u^3 + c cos(w t) + s sin(w t),   u = t - t_k,

which holds the constant, the circle (Eq. 37), the square (Eqs. 38-40) and any cubic piece exactly;
its first two derivatives follow. (A reference given as plain functions reaches the kernels one
time at a time, as the row [qd(t), qd'(t), t, 0, 0, 0, qd''(t)/2, 0].) A disturbance has a smooth
part per channel [offset, slope, amp, w, phase] (offset + slope t + amp sin(w t + phase)) plus a
constant per segment (steps, held samples).
The reference and disturbance types of :mod:`omr_freq.models.signals` produce these tables and
evaluate themselves with these same functions.
"""

from __future__ import annotations

import math

__all__ = ["DIST_ROW", "KERNELS", "REF_ROW", "disturbance_eval", "reference_eval"]

REF_ROW = 8  # floats per segment and channel of a reference table
DIST_ROW = 5  # floats per channel of a disturbance's smooth part

KERNEL_CONSTANTS = ("REF_ROW", "DIST_ROW")


def reference_eval(P, o, k, nc, t, out, oq, oqd, oqdd):
    """qd, qd', qd'' of every channel at t in segment k into out[oq + j], out[oqd + j], ...

    Channels of one frequency (x and y of the circle) share one cos/sin.
    """
    w_prev = math.nan
    cw = 1.0
    sw = 0.0
    for j in range(nc):
        r = o + (k * nc + j) * REF_ROW
        b = P[r + 1]
        c = P[r + 3]
        s = P[r + 4]
        a2 = P[r + 6]
        a3 = P[r + 7]
        u = t - P[r + 2]
        qd = P[r] + u * (b + u * (a2 + u * a3))
        qdd = b + u * (2.0 * a2 + 3.0 * u * a3)
        qddd = 2.0 * a2 + 6.0 * u * a3
        if c != 0.0 or s != 0.0:
            w = P[r + 5]
            if w != w_prev:
                cw = math.cos(w * t)
                sw = math.sin(w * t)
                w_prev = w
            qd += c * cw + s * sw
            qdd += w * (s * cw - c * sw)
            qddd += -w * w * (c * cw + s * sw)
        out[oq + j] = qd
        out[oqd + j] = qdd
        out[oqdd + j] = qddd


def disturbance_eval(P, o, k, nc, t, out, od, odd):
    """The disturbance d and its derivative d' of every channel at t in segment k."""
    for j in range(nc):
        r = o + j * DIST_ROW
        d = P[r] + P[r + 1] * t + P[o + nc * DIST_ROW + k * nc + j]
        dd = P[r + 1]
        if P[r + 2] != 0.0:
            ph = P[r + 3] * t + P[r + 4]
            d += P[r + 2] * math.sin(ph)
            dd += P[r + 2] * P[r + 3] * math.cos(ph)
        out[od + j] = d
        out[odd + j] = dd


KERNELS = (reference_eval, disturbance_eval)
INLINE = (reference_eval,)
