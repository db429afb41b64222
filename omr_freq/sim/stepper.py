"""The one stepper: an embedded explicit Runge-Kutta step over tableau data, with step control.

Every loop (continuous, sampled between samples, each run of a campaign) is integrated by
:func:`integrate_segment`, which reads its method from a tableau (:mod:`omr_freq.sim.tableau`)
packed as an integer vector ``TI`` and a float vector ``TB``: the stages, the error weights (one
embedded estimate, or Hairer's two for DOP853), and the dense output as polynomial coefficients
over the stages, y(t + th h) = y + h sum_p th^(p+1) sum_s Q[s, p] K_s. The initial step, the
error norm and the step-size control are scipy's ``solve_ivp`` rules (safety 0.9, factors 0.2 to
10, exponent -1/(q + 1) for an estimator of order q), so at equal tolerances this stepper and
``solve_ivp`` take the same steps.

The right-hand side is :func:`omr_freq.sim.loop_kernels.system_rhs` (the closed loop, or the plant
with its voltages held between two samples); the segment integrator writes the dense output on an
output grid and hands every accepted step to the metrics.
"""

from __future__ import annotations

import math

__all__ = ["KERNELS", "TI_FIELDS"]

# The kernels below call the right-hand side of the generated module (omr_freq.sim.loop_kernels).
# ruff: noqa: F821

# Fields of the tableau's integer vector TI.
TI_NS = 0  # stages of the step (the FSAL evaluation f(t + h, y_new) is row NS of K)
TI_NSE = 1  # rows of K including the dense output's extra stages
TI_DEG = 2  # degree of the dense output polynomial
TI_ERR = 3  # 0: one embedded estimate (E); 1: DOP853's two (E, E2)
TI_ORDER = 4  # order q of the error estimator (step exponent -1 / (q + 1))
TI_OA = 5  # offsets in TB: A (NSE x NSE), b (NS), c (NSE), E (NS + 1), E2 (NS + 1), Q (NSE x DEG)
TI_OB = 6
TI_OC = 7
TI_OE = 8
TI_OE2 = 9
TI_OQ = 10
TI_SIZE = 11
TI_FIELDS = ("ns", "nse", "deg", "err", "order", "oA", "ob", "oc", "oE", "oE2", "oQ")

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0

# Rows of the scratch matrix W (each of length >= n).
W_Y = 0  # state at the start of the step
W_YNEW = 1
W_YS = 2  # stage state
W_DX = 3
W_ERR = 4
W_ERR2 = 5
W_X = 6  # dense-output scratch (metrics)
W_DX2 = 7
W_ROWS = 8

# Fields of the info vector of a segment or a run.
I_STATUS = 0
I_T = 1  # time reached (or of the failure)
I_NFEV = 2
I_NACC = 3
I_NREJ = 4
I_HNEXT = 5
I_SIZE = 6

KERNEL_CONSTANTS = (
    "TI_NS", "TI_NSE", "TI_DEG", "TI_ERR", "TI_ORDER", "TI_OA", "TI_OB", "TI_OC", "TI_OE",
    "TI_OE2", "TI_OQ", "TI_SIZE", "SAFETY", "MIN_FACTOR", "MAX_FACTOR", "W_Y", "W_YNEW", "W_YS",
    "W_DX", "W_ERR", "W_ERR2", "W_X", "W_DX2", "W_ROWS", "I_STATUS", "I_T", "I_NFEV", "I_NACC",
    "I_NREJ", "I_HNEXT", "I_SIZE",
)  # fmt: skip


def stage_state(s, h, W, K, TI, TB, n):
    """W[YS] = y + h sum_m A[s, m] K[m]."""
    oa = TI[TI_OA] + s * TI[TI_NSE]
    for i in range(n):
        W[W_YS, i] = W[W_Y, i]
    for m in range(s):
        a = TB[oa + m]
        if a != 0.0:
            a *= h
            for i in range(n):
                W[W_YS, i] += a * K[m, i]


def error_norm(h, W, K, TI, TB, rtol, atol, n):
    """The scaled error of the step just taken (scipy's norms, RK45 and DOP853 alike)."""
    ns = TI[TI_NS]
    oe = TI[TI_OE]
    oe2 = TI[TI_OE2]
    two = TI[TI_ERR] == 1
    for i in range(n):
        W[W_ERR, i] = 0.0
        W[W_ERR2, i] = 0.0
    for m in range(ns + 1):
        c1 = TB[oe + m]
        c2 = TB[oe2 + m]
        for i in range(n):
            W[W_ERR, i] += c1 * K[m, i]
            if two:
                W[W_ERR2, i] += c2 * K[m, i]
    e1 = 0.0
    e2 = 0.0
    for i in range(n):
        sc = atol + max(abs(W[W_Y, i]), abs(W[W_YNEW, i])) * rtol
        e1 += (W[W_ERR, i] / sc) ** 2
        if two:
            e2 += (W[W_ERR2, i] / sc) ** 2
    if not two:
        return abs(h) * math.sqrt(e1 / n)
    if e1 == 0.0 and e2 == 0.0:
        return 0.0
    return abs(h) * e1 / math.sqrt((e1 + 0.01 * e2) * n)


def dense_coefficients(t, h, k, ix, P, W, K, G, TI, TB, aux, sysk, uh, n):
    """G[p] = h sum_s Q[s, p] K_s after an accepted step (the extra stages evaluated first).

    Returns the number of extra evaluations.
    """
    ns = TI[TI_NS]
    nse = TI[TI_NSE]
    deg = TI[TI_DEG]
    oq = TI[TI_OQ]
    oc = TI[TI_OC]
    for s in range(ns + 1, nse):
        stage_state(s, h, W, K, TI, TB, n)
        system_rhs(sysk, t + TB[oc + s] * h, W[W_YS], k, ix, P, W[W_DX], aux, False, uh)
        for i in range(n):
            K[s, i] = W[W_DX, i]
    for p in range(deg):
        for i in range(n):
            G[p, i] = 0.0
        for s in range(nse):
            q = TB[oq + s * deg + p]
            if q != 0.0:
                q *= h
                for i in range(n):
                    G[p, i] += q * K[s, i]
    return nse - ns - 1


def dense_value(G, y, th, i, deg):
    """Component i of the dense output at th in [0, 1] of the step starting at y (Horner)."""
    acc = G[deg - 1, i]
    for p in range(deg - 2, -1, -1):
        acc = acc * th + G[p, i]
    return y[i] + th * acc


def initial_step(t, b, k, ix, P, W, K, TI, rtol, atol, aux, sysk, uh, n):
    """scipy's select_initial_step from y = W[Y] with f(t, y) = K[0] (one more evaluation)."""
    order = TI[TI_ORDER]
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sc = atol + abs(W[W_Y, i]) * rtol
        d0 += (W[W_Y, i] / sc) ** 2
        d1 += (K[0, i] / sc) ** 2
    d0 = math.sqrt(d0 / n)
    d1 = math.sqrt(d1 / n)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, b - t)
    for i in range(n):
        W[W_YS, i] = W[W_Y, i] + h0 * K[0, i]
    system_rhs(sysk, t + h0, W[W_YS], k, ix, P, W[W_DX], aux, False, uh)
    d2 = 0.0
    for i in range(n):
        sc = atol + abs(W[W_Y, i]) * rtol
        d2 += ((W[W_DX, i] - K[0, i]) / sc) ** 2
    d2 = math.sqrt(d2 / n) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / (order + 1))
    return min(100.0 * h0, h1, b - t)


def attempt(t, h, k, ix, P, W, K, TI, TB, aux, sysk, uh, want, n):
    """One step of size h from W[Y] (K[0] = f(t, y)): stages, W[YNEW] and K[NS] = f(t + h, y_new)
    (with the outputs into aux if ``want``)."""
    ns = TI[TI_NS]
    oc = TI[TI_OC]
    ob = TI[TI_OB]
    for s in range(1, ns):
        stage_state(s, h, W, K, TI, TB, n)
        system_rhs(sysk, t + TB[oc + s] * h, W[W_YS], k, ix, P, W[W_DX], aux, False, uh)
        for i in range(n):
            K[s, i] = W[W_DX, i]
    for i in range(n):
        W[W_YNEW, i] = W[W_Y, i]
    for m in range(ns):
        bm = h * TB[ob + m]
        if bm != 0.0:
            for i in range(n):
                W[W_YNEW, i] += bm * K[m, i]
    system_rhs(sysk, t + h, W[W_YNEW], k, ix, P, W[W_DX], aux, want, uh)
    for i in range(n):
        K[ns, i] = W[W_DX, i]


KERNELS = (stage_state, error_norm, dense_coefficients, dense_value, initial_step, attempt)
INLINE = ()
