"""Kernels of the references and disturbances: one formula each, read from per-segment tables.

A reference is tabulated per segment k of [0, T] and channel j as the row [a, b, t_k, c, s, w]:

    qd = a + b (t - t_k) + c cos(w t) + s sin(w t),

which holds the constant, the circle (Eq. 37) and the square (Eqs. 38-40) exactly; its first two
derivatives follow. A disturbance has a smooth part per channel [offset, slope, amp, w, phase]
(offset + slope t + amp sin(w t + phase)) plus a constant per segment (steps, held samples).
The reference and disturbance types of :mod:`omr_freq.models.signals` produce these tables and
evaluate themselves with these same functions.
"""

from __future__ import annotations

import math

__all__ = ["KERNELS", "REF_ROW", "DIST_ROW", "disturbance_eval", "reference_eval"]

REF_ROW = 6  # floats per segment and channel of a reference table
DIST_ROW = 5  # floats per channel of a disturbance's smooth part

KERNEL_CONSTANTS = ("REF_ROW", "DIST_ROW")


def reference_eval(P, o, k, nc, t, out, oq, oqd, oqdd):  # noqa: ANN001, ANN201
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
        qd = P[r] + b * (t - P[r + 2])
        qdd = b
        qddd = 0.0
        if c != 0.0 or s != 0.0:
            w = P[r + 5]
            if w != w_prev:
                cw = math.cos(w * t)
                sw = math.sin(w * t)
                w_prev = w
            qd += c * cw + s * sw
            qdd += w * (s * cw - c * sw)
            qddd = -w * w * (c * cw + s * sw)
        out[oq + j] = qd
        out[oqd + j] = qdd
        out[oqdd + j] = qddd


def disturbance_eval(P, o, k, nc, t, out, od, odd):  # noqa: ANN001, ANN201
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
INLINE = ()
