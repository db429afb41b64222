"""The compiled loop: its right-hand side, the segment integrator, the drivers and the metrics.

* :func:`loop_rhs` is the closed loop of Sec. 3 written once from the block kernels: reference,
  observer output, the PD gains and the control law, the actuation path, the plant, the observer's
  own dynamics. :func:`held_rhs` is the plant alone with its wheel voltages held (between two
  samples of the sampled-data loop); both take the plant's part of x' from :func:`plant_rhs`.
  :func:`system_rhs` chooses between them for the stepper.
* :func:`integrate_segment` runs the stepper of :mod:`omr_freq.sim.stepper` over one segment (no
  breakpoint inside), writing the dense output at the grid times inside it and adding every
  accepted step to the grid-free metrics.
* :func:`continuous_run` integrates [0, T] segment by segment (restarting at each breakpoint, so
  corners are exact); :func:`continuous_batch` runs many loops for their metrics only (campaigns);
  :func:`outputs` evaluates every signal at the grid points; :func:`sampled_run` is the
  sampled-data loop (measure, estimate, command, hold, integrate the plant).

Metrics without a grid (per accepted step, from the dense output): int |e| (4-point Gauss-Legendre
between the sign changes of e, found by regula falsi), int e^2, max |e| (ends, Gauss nodes and the
roots of e') and the peak wheel voltage (ends and midpoint; per wheel, where the parabola through
those three values peaks inside the step near the running maximum, a golden-section search).
When ``met`` has room for them (:data:`ESTIMATION_WIDTH`, asked for by the caller), also those of
the disturbance estimation error e_f = F^ - F: int e_f^2 (4-point Gauss-Legendre, the loop evaluated
on the dense output at the nodes) and max |e_f| (ends, Gauss nodes and, beside a sampled local
maximum near the running peak, a golden-section search between its neighbouring nodes).

These functions read the loop through ``ix`` / ``P`` (:mod:`omr_freq.layout`); they exist as
compiled code only (:func:`omr_freq.sim.codegen.kernels`), since they call each other across files.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["AUX", "ESTIMATION_WIDTH", "KERNELS", "METRIC_WIDTH"]

# Blocks of nc entries in the auxiliary vector, then the three wheel voltages.
AUX = (
    "qd", "qd_dot", "qd_ddot", "e", "e_dot", "Kp", "Kd", "F_hat", "tau", "F", "q_ddot", "F_dot",
    "tau_observer", "tau_plant", "d", "d_dot",
)  # fmt: skip
A_QD, A_QDD, A_QDDD, A_E, A_ED, A_KP, A_KD, A_FH, A_TAU, A_F, A_ACC, A_FDOT = range(12)
A_TAUO, A_TAUP, A_D, A_DD = range(12, 16)
NAUX = len(AUX)
SYS_LOOP = 0
SYS_HELD = 1
GX = (0.06943184420297371, 0.33000947820757187, 0.6699905217924281, 0.9305681557970262)
GW = (0.17392742256872692, 0.3260725774312731, 0.3260725774312731, 0.17392742256872692)
GOLD = 0.6180339887498949
# Rows of the metrics scratch MW: e and e' at [start, 4 Gauss nodes, end], the wheel voltages at
# the step's ends, the node fractions, a state, its derivative, an aux vector, u at the midpoint,
# e_f at [start, 4 Gauss nodes, end] (estimation metrics only).
MW_EV = 0
MW_ED = 6
MW_UV = 12
MW_PTS = 14
MW_X = 15
MW_DX = 16
MW_AUX = 17
MW_UMID = 18
MW_EF = 19
MW_ROWS = 25
METRIC_WIDTH = 3  # met = [int|e| (nc), int e^2 (nc), max|e| (nc), peak |u|]
ESTIMATION_WIDTH = 2  # then, when asked for: [max|e_f| (nc), int e_f^2 (nc)]

KERNEL_CONSTANTS = (
    "A_QD", "A_QDD", "A_QDDD", "A_E", "A_ED", "A_KP", "A_KD", "A_FH", "A_TAU", "A_F", "A_ACC",
    "A_FDOT", "A_TAUO", "A_TAUP", "A_D", "A_DD", "NAUX", "SYS_LOOP", "SYS_HELD", "GX", "GW",
    "GOLD", "MW_EV", "MW_ED", "MW_UV", "MW_PTS", "MW_X", "MW_DX", "MW_AUX", "MW_UMID", "MW_EF",
    "MW_ROWS",
    "R_Q", "R_V", "R_QM", "R_VM", "R_Y", "R_E", "R_F", "R_FL", "R_FH", "R_TAU", "R_TAUO", "R_KP",
    "R_KD", "R_QD", "R_QDD", "R_QDDD", "NREC", "SAMP_TS", "SAMP_AF", "SAMP_BF", "SAMP_CF",
    "SAMP_DF", "SAMP_SIZE",
)  # fmt: skip

# The kernels below resolve each other's names in the generated module only.
# ruff: noqa: F821


def loop_rhs(t, x, k, ix, P, dx, aux, want):
    """x' of the closed loop at (t, x) in segment k; its signals into aux (wheel voltages and F'
    only if ``want``).

    The body is compiled with the channel count, the observer order and its kind as constants
    for the paper's robot loops (linear, r = 2: RESO, SESO; r = 3: TESO), so its small loops
    unroll and the observer kernels lose their branches on the kind; the rivals take the
    general body.
    """
    nc = ix[H_NC]
    r = ix[H_R]
    kind = ix[H_OBS]
    if kind == OBS_LINEAR and nc == 3 and r == 2:
        loop_body(t, x, k, ix, P, dx, aux, want, 3, 2, OBS_LINEAR)
    elif kind == OBS_LINEAR and nc == 3 and r == 3:
        loop_body(t, x, k, ix, P, dx, aux, want, 3, 3, OBS_LINEAR)
    else:
        loop_body(t, x, k, ix, P, dx, aux, want, nc, r, kind)


def plant_rhs(plant, ix, P, op, nc, x, dx, aux):
    """The plant's part of x' = [q', q''] (its input tau_plant in aux): F into aux, then per
    channel q'' into dx and aux; the rest of dx (the observer's) is left as it is."""
    plant_total_force(
        plant,
        ix[H_COUPLED],
        ix[H_FRIC],
        P,
        op,
        nc,
        x,
        aux,
        A_TAUP * nc,
        aux,
        A_D * nc,
        aux,
        A_F * nc,
    )
    for j in range(nc):
        acc = plant_accel(plant, P, op, j, aux[A_TAUP * nc + j], aux[A_F * nc + j])
        dx[j] = x[nc + j]
        dx[nc + j] = acc
        aux[A_ACC * nc + j] = acc


def loop_body(t, x, k, ix, P, dx, aux, want, nc, r, ok):
    """:func:`loop_rhs` for nc channels of r observer states of kind ``ok``."""
    measq = ix[H_MEASQ]
    plant = ix[H_PLANT]
    oo = ix[H_O_OBS]
    op = ix[H_O_PLANT]
    reference_eval(P, ix[H_O_REF], k, nc, t, aux, A_QD * nc, A_QDD * nc, A_QDDD * nc)
    disturbance_eval(P, ix[H_O_DIST], k, nc, t, aux, A_D * nc, A_DD * nc)
    zb = 2 * nc
    for j in range(nc):
        y = x[j] if measq else x[nc + j]
        fh = obs_output(ok, P, oo, r, j, t, x, zb + j * r, y)
        if ix[H_PD_EST]:
            e = obs_estimate(ok, P, oo, r, j, x, zb + j * r, y, 0) - aux[A_QD * nc + j]
            ed = obs_estimate(ok, P, oo, r, j, x, zb + j * r, y, 1) - aux[A_QDD * nc + j]
        else:
            e = x[j] - aux[A_QD * nc + j]
            ed = x[nc + j] - aux[A_QDD * nc + j]
        kp, kd = pd_gains(ix[H_CTRL], ix[H_SHARED], P, ix[H_O_CTRL], e, ed)
        aux[A_TAU * nc + j] = control_law(
            obs_mass(ok, P, oo, r, j), aux[A_QDDD * nc + j], kp, kd, e, ed, fh
        )
        aux[A_E * nc + j] = e
        aux[A_ED * nc + j] = ed
        aux[A_KP * nc + j] = kp
        aux[A_KD * nc + j] = kd
        aux[A_FH * nc + j] = fh
    if plant == PLANT_OMR:
        actuate(
            ix[H_ACT], ix[H_SAT], P, ix[H_O_ACT], op, x[2], aux, A_TAU * nc, aux, A_TAUP * nc,
            aux, A_TAUO * nc, aux, NAUX * nc, want,
        )  # fmt: skip
    else:
        for j in range(nc):
            aux[A_TAUP * nc + j] = aux[A_TAU * nc + j]
            aux[A_TAUO * nc + j] = aux[A_TAU * nc + j]
    plant_rhs(plant, ix, P, op, nc, x, dx, aux)
    for j in range(nc):
        y = x[j] if measq else x[nc + j]
        obs_update(ok, P, oo, r, j, t, x, zb + j * r, y, aux[A_TAUO * nc + j], dx, zb + j * r)
    if want:
        plant_F_dot(
            plant, ix[H_COUPLED], P, op, nc, x, aux, A_ACC * nc, aux, A_DD * nc, aux, A_FDOT * nc
        )


def held_rhs(t, x, k, ix, P, dx, aux, uh):
    """x' of the plant alone, x = [q, q'], its input uh held (wheel voltages, or a channel's
    force); F and tau_plant into aux."""
    nc = ix[H_NC]
    plant = ix[H_PLANT]
    op = ix[H_O_PLANT]
    disturbance_eval(P, ix[H_O_DIST], k, nc, t, aux, A_D * nc, A_DD * nc)
    if plant == PLANT_OMR:
        plant_force_from_u(P, op, x[2], uh, 0, aux, A_TAUP * nc)
    else:
        for j in range(nc):
            aux[A_TAUP * nc + j] = uh[j]
    plant_rhs(plant, ix, P, op, nc, x, dx, aux)


def system_rhs(sysk, t, x, k, ix, P, dx, aux, want, uh):
    """The right-hand side the stepper integrates: the loop, or the plant with held input."""
    if sysk == SYS_LOOP:
        loop_rhs(t, x, k, ix, P, dx, aux, want)
    else:
        held_rhs(t, x, k, ix, P, dx, aux, uh)


# --- metrics ------------------------------------------------------------------------------------


def err_at(th, which, j, t0, h, y, G, deg, ix, P, k, MW):
    """e_j (which = 0) or e_j' (which = 1) at th inside the step, from the dense output."""
    nc = ix[H_NC]
    reference_eval(P, ix[H_O_REF], k, nc, t0 + th * h, MW[MW_AUX], 0, nc, 2 * nc)
    if which == 0:
        return dense_value(G, y, th, j, deg) - MW[MW_AUX, j]
    return dense_value(G, y, th, nc + j, deg) - MW[MW_AUX, nc + j]


def root_in(a, b, ga, gb, which, j, t0, h, y, G, deg, ix, P, k, MW):
    """A sign change of e_j or e_j' in [a, b] (Illinois regula falsi)."""
    side = 0
    for _ in range(100):
        if b - a < 1e-13:
            break
        c = (a * gb - b * ga) / (gb - ga)
        if not (a < c < b):
            c = 0.5 * (a + b)
        gc = err_at(c, which, j, t0, h, y, G, deg, ix, P, k, MW)
        if gc == 0.0:
            return c
        if (gc > 0.0) == (gb > 0.0):
            b, gb = c, gc
            if side == -1:
                ga *= 0.5
            side = -1
        else:
            a, ga = c, gc
            if side == 1:
                gb *= 0.5
            side = 1
    return 0.5 * (a + b)


def wheel_voltage(th, i, t0, h, y, G, deg, ix, P, k, MW, n):
    """u_i at th inside the step (the loop evaluated on the dense output)."""
    for m in range(n):
        MW[MW_X, m] = dense_value(G, y, th, m, deg)
    loop_rhs(t0 + th * h, MW[MW_X], k, ix, P, MW[MW_DX], MW[MW_AUX], True)
    return MW[MW_AUX, NAUX * ix[H_NC] + i]


def step_signal(which, i, th, t0, h, y, G, deg, ix, P, k, MW, n):
    """The signal a peak is searched for at th inside the step: wheel voltage u_i (which = 0)
    or channel i's estimation error e_f (which = 1)."""
    if which == 0:
        return wheel_voltage(th, i, t0, h, y, G, deg, ix, P, k, MW, n)
    return estimation_error(i, th, t0, h, y, G, deg, ix, P, k, MW, n)


def golden_max(which, i, sg, lo, hi, t0, h, y, G, deg, ix, P, k, MW, n):
    """max over [lo, hi] of the step of sg * :func:`step_signal` by golden-section search."""
    c = hi - GOLD * (hi - lo)
    d = lo + GOLD * (hi - lo)
    fc = sg * step_signal(which, i, c, t0, h, y, G, deg, ix, P, k, MW, n)
    fd = sg * step_signal(which, i, d, t0, h, y, G, deg, ix, P, k, MW, n)
    for _ in range(40):
        if hi - lo < 1e-7:
            break
        if fc > fd:
            hi, d, fd = d, c, fc
            c = hi - GOLD * (hi - lo)
            fc = sg * step_signal(which, i, c, t0, h, y, G, deg, ix, P, k, MW, n)
        else:
            lo, c, fc = c, d, fd
            d = lo + GOLD * (hi - lo)
            fd = sg * step_signal(which, i, d, t0, h, y, G, deg, ix, P, k, MW, n)
    return max(fc, fd)


def peak_voltage_step(t0, h, y, G, deg, ix, P, k, met, MW, n):
    """Raise the running peak |u| by the largest wheel voltage inside the step."""
    nc = ix[H_NC]
    running = met[3 * nc]
    best = 0.0
    for e in range(2):
        for i in range(3):
            best = max(best, abs(MW[MW_UV + e, i]))
    # A step whose ends stay below 90 % of the running peak is not searched inside: the error
    # control keeps the state smooth over a step; a 10 % interior bulge of |u| would not pass.
    if best >= 0.9 * running:
        wheel_voltage(0.5, 0, t0, h, y, G, deg, ix, P, k, MW, n)
        for i in range(3):
            MW[MW_UMID, i] = MW[MW_AUX, NAUX * nc + i]
            best = max(best, abs(MW[MW_UMID, i]))
        for i in range(3):
            # Per wheel (u_i is smooth, max_i |u_i| is not): the parabola through the ends and
            # the midpoint; where its vertex lies within half a step of this one and within 1 %
            # of the peak so far, a golden-section search finds the extremum.
            a = MW[MW_UV, i]
            m = MW[MW_UMID, i]
            b = MW[MW_UV + 1, i]
            cq = 2.0 * a - 4.0 * m + 2.0 * b
            bq = -3.0 * a + 4.0 * m - b
            if cq == 0.0:
                continue
            tv = -bq / (2.0 * cq)
            if not -0.5 < tv < 1.5:
                continue
            pv = a + tv * (bq + tv * cq)
            if abs(pv) < 0.99 * max(best, running):
                continue
            sg = 1.0 if pv > 0.0 else -1.0
            best = max(best, golden_max(0, i, sg, 0.0, 1.0, t0, h, y, G, deg, ix, P, k, MW, n))
    met[3 * nc] = max(running, best)


def error_step(t0, h, y, G, deg, ix, P, k, met, MW):
    """Add int |e|, int e^2 and max |e| of one accepted step (MW rows EV/ED hold e, e' at the
    ends in rows 0 and 5; the Gauss nodes are filled here)."""
    nc = ix[H_NC]
    MW[MW_PTS, 0] = 0.0
    MW[MW_PTS, 5] = 1.0
    for i in range(4):
        th = GX[i]
        MW[MW_PTS, i + 1] = th
        reference_eval(P, ix[H_O_REF], k, nc, t0 + th * h, MW[MW_AUX], 0, nc, 2 * nc)
        for j in range(nc):
            MW[MW_EV + i + 1, j] = dense_value(G, y, th, j, deg) - MW[MW_AUX, j]
            MW[MW_ED + i + 1, j] = dense_value(G, y, th, nc + j, deg) - MW[MW_AUX, nc + j]
    for j in range(nc):
        acc2 = 0.0
        acc1 = 0.0
        change = False
        mx = max(abs(MW[MW_EV, j]), abs(MW[MW_EV + 5, j]))
        for i in range(4):
            g = MW[MW_EV + i + 1, j]
            acc2 += GW[i] * g * g
            acc1 += GW[i] * abs(g)
            mx = max(mx, abs(g))
        for i in range(5):
            if MW[MW_EV + i, j] * MW[MW_EV + i + 1, j] < 0.0:
                change = True
        met[nc + j] += h * acc2  # int e^2: smooth, Gauss on the whole step
        if not change:
            met[j] += h * acc1
        else:
            lo = 0.0
            for i in range(6):
                ea = MW[MW_EV + i, j] if i < 5 else 0.0
                eb = MW[MW_EV + i + 1, j] if i < 5 else 0.0
                if i < 5 and ea * eb < 0.0:
                    hi = root_in(MW[MW_PTS, i], MW[MW_PTS, i + 1], ea, eb, 0, j, t0, h, y, G,
                                 deg, ix, P, k, MW)  # fmt: skip
                elif i == 5:
                    hi = 1.0
                else:
                    continue
                width = hi - lo
                part = 0.0
                for m in range(4):
                    part += GW[m] * abs(err_at(lo + width * GX[m], 0, j, t0, h, y, G, deg, ix,
                                               P, k, MW))  # fmt: skip
                met[j] += h * width * part
                lo = hi
        for i in range(5):
            da = MW[MW_ED + i, j]
            db = MW[MW_ED + i + 1, j]
            if da * db < 0.0:
                th = root_in(MW[MW_PTS, i], MW[MW_PTS, i + 1], da, db, 1, j, t0, h, y, G, deg,
                             ix, P, k, MW)  # fmt: skip
                mx = max(mx, abs(err_at(th, 0, j, t0, h, y, G, deg, ix, P, k, MW)))
        met[2 * nc + j] = max(met[2 * nc + j], mx)


def estimation_error(j, th, t0, h, y, G, deg, ix, P, k, MW, n):
    """e_f = F^ - F of channel j at th inside the step: the loop evaluated on the dense output
    (every channel's signals into MW's aux row)."""
    for m in range(n):
        MW[MW_X, m] = dense_value(G, y, th, m, deg)
    loop_rhs(t0 + th * h, MW[MW_X], k, ix, P, MW[MW_DX], MW[MW_AUX], False)
    nc = ix[H_NC]
    return MW[MW_AUX, A_FH * nc + j] - MW[MW_AUX, A_F * nc + j]


def estimation_step(t0, h, y, G, deg, ix, P, k, met, MW, n):
    """Add int e_f^2 and raise max |e_f| by one accepted step (MW rows EF hold e_f at the ends
    in rows 0 and 5, the node fractions are in row PTS; the Gauss nodes are filled here).

    A sampled point whose |e_f| is within 1 % of the peak so far and not below its neighbours'
    brackets a maximum: between its neighbouring nodes (at a step's end, where the parabola
    through it and the next two nodes peaks before the first of them) a golden-section search
    finds it."""
    nc = ix[H_NC]
    om = 3 * nc + 1
    oi = om + nc
    for i in range(4):
        estimation_error(0, GX[i], t0, h, y, G, deg, ix, P, k, MW, n)
        for j in range(nc):
            MW[MW_EF + i + 1, j] = MW[MW_AUX, A_FH * nc + j] - MW[MW_AUX, A_F * nc + j]
    for j in range(nc):
        acc = 0.0
        best = 0.0
        for i in range(4):
            g = MW[MW_EF + i + 1, j]
            acc += GW[i] * g * g
        met[oi + j] += h * acc  # int e_f^2: smooth, Gauss on the whole step
        for i in range(6):
            best = max(best, abs(MW[MW_EF + i, j]))
        level = 0.99 * max(best, met[om + j])
        for i in range(6):
            v = MW[MW_EF + i, j]
            if abs(v) < level or v == 0.0:
                continue
            sg = 1.0 if v > 0.0 else -1.0
            if i > 0 and sg * MW[MW_EF + i - 1, j] > sg * v:
                continue
            if i < 5 and sg * MW[MW_EF + i + 1, j] > sg * v:
                continue
            if 0 < i < 5:
                lo = MW[MW_PTS, i - 1]
                hi = MW[MW_PTS, i + 1]
            else:
                # The parabola through the end and the next two nodes, in sg * e_f.
                s = 1 if i == 0 else -1
                x0 = MW[MW_PTS, i]
                x1 = MW[MW_PTS, i + s]
                x2 = MW[MW_PTS, i + 2 * s]
                f0 = sg * v
                f1 = sg * MW[MW_EF + i + s, j]
                f2 = sg * MW[MW_EF + i + 2 * s, j]
                d1 = (f1 - f0) / (x1 - x0)
                cq = ((f2 - f1) / (x2 - x1) - d1) / (x2 - x0)
                if not cq < 0.0:
                    continue
                tv = 0.5 * (x0 + x1) - 0.5 * d1 / cq
                if not min(x0, x1) < tv < max(x0, x1):
                    continue
                lo = min(x0, x1)
                hi = max(x0, x1)
            best = max(best, golden_max(1, j, sg, lo, hi, t0, h, y, G, deg, ix, P, k, MW, n))
        met[om + j] = max(met[om + j], best)


def metrics_point(row, ix, aux, met, MW):
    """Store e, e' (and u; e_f when met has room for it) of a step end from aux into MW row
    ``row`` (0: start, 1: end)."""
    nc = ix[H_NC]
    for j in range(nc):
        MW[MW_EV + 5 * row, j] = aux[A_E * nc + j]
        MW[MW_ED + 5 * row, j] = aux[A_ED * nc + j]
        met[2 * nc + j] = max(met[2 * nc + j], abs(aux[A_E * nc + j]))
    if met.shape[0] > 3 * nc + 1:
        for j in range(nc):
            ef = aux[A_FH * nc + j] - aux[A_F * nc + j]
            MW[MW_EF + 5 * row, j] = ef
            met[3 * nc + 1 + j] = max(met[3 * nc + 1 + j], abs(ef))
    if ix[H_PLANT] == PLANT_OMR:
        for i in range(3):
            u = aux[NAUX * nc + i]
            MW[MW_UV + row, i] = u
            met[3 * nc] = max(met[3 * nc], abs(u))


# --- the segment integrator and the drivers -----------------------------------------------------


def step_end(
    t, h, t_new, k, ix, P, TI, TB, sysk, uh, W, K, G, aux, tgrid, g, g_end, X, want_met, met, MW,
    info,
):  # fmt: skip
    """After an accepted step from t to t_new: the dense output on the grid points it covers and,
    if ``want_met``, its metrics. Returns the next grid index."""
    n = K.shape[1]
    deg = TI[TI_DEG]
    if want_met:
        # aux holds the outputs at t_new (the FSAL evaluation asked for them): read them before
        # the dense output's extra stages (DOP853) overwrite aux.
        metrics_point(1, ix, aux, met, MW)
    if not (want_met or (g < g_end and tgrid[g] <= t_new)):
        return g
    info[I_NFEV] += dense_coefficients(t, h, k, ix, P, W, K, G, TI, TB, aux, sysk, uh, n)
    while g < g_end and tgrid[g] <= t_new:
        if tgrid[g] == t_new:  # the step's end is its solution, not the interpolant's
            for i in range(n):
                X[g, i] = W[W_YNEW, i]
        else:
            th = (tgrid[g] - t) / h
            for i in range(n):
                X[g, i] = dense_value(G, W[W_Y], th, i, deg)
        g += 1
    if want_met:
        error_step(t, h, W[W_Y], G, deg, ix, P, k, met, MW)
        if ix[H_PLANT] == PLANT_OMR:
            peak_voltage_step(t, h, W[W_Y], G, deg, ix, P, k, met, MW, n)
        if met.shape[0] > 3 * ix[H_NC] + 1:
            estimation_step(t, h, W[W_Y], G, deg, ix, P, k, met, MW, n)
            for j in range(ix[H_NC]):
                MW[MW_EF, j] = MW[MW_EF + 5, j]
        for j in range(ix[H_NC]):
            MW[MW_EV, j] = MW[MW_EV + 5, j]
            MW[MW_ED, j] = MW[MW_ED + 5, j]
        for i in range(3):
            MW[MW_UV, i] = MW[MW_UV + 1, i]
    return g


def integrate_segment(
    a, b, h0, k, ix, P, TI, TB, tol, sysk, uh, W, K, G, aux, tgrid, g, g_end, X, want_met, met,
    MW, info,
):  # fmt: skip
    """Integrate from W[Y] at t = a to b (segment k); dense output at tgrid[g:g_end] into X,
    metrics into met if ``want_met``. tol = [rtol, atol, state_bound, max_evaluations].

    Returns the next grid index; info holds status, time, evaluations, steps, rejections and the
    step size proposed for what follows. W[Y] ends as the state at b.
    """
    n = K.shape[1]
    rtol = tol[0]
    atol = tol[1]
    ns = TI[TI_NS]
    order = TI[TI_ORDER]
    err_exp = -1.0 / (order + 1)
    system_rhs(sysk, a, W[W_Y], k, ix, P, W[W_DX], aux, want_met, uh)
    for i in range(n):
        K[0, i] = W[W_DX, i]
    info[I_NFEV] += 1
    if want_met:
        metrics_point(0, ix, aux, met, MW)
    if g < g_end and tgrid[g] <= a:
        for i in range(n):
            X[g, i] = W[W_Y, i]
        g += 1
    t = a
    if h0 > 0.0:
        h_abs = min(h0, b - a)
    else:
        h_abs = initial_step(t, b, k, ix, P, W, K, TI, rtol, atol, aux, sysk, uh, n)
        info[I_NFEV] += 1
    h_next = h_abs
    while t < b:
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        if h_abs < min_step:
            h_abs = min_step
        accepted = False
        rejected = False
        h = 0.0
        t_new = t
        while not accepted:
            if h_abs < min_step:
                info[I_STATUS] = S_UNDERFLOW
                info[I_T] = t
                return g
            t_new = min(t + h_abs, b)
            h = t_new - t
            attempt(t, h, k, ix, P, W, K, TI, TB, aux, sysk, uh, want_met, n)
            info[I_NFEV] += ns
            err = error_norm(h, W, K, TI, TB, rtol, atol, n)
            if not math.isfinite(err):
                info[I_STATUS] = S_DIVERGED
                info[I_T] = t
                return g
            if err < 1.0:
                factor = MAX_FACTOR if err == 0.0 else min(MAX_FACTOR, SAFETY * err**err_exp)
                if rejected:
                    factor = min(1.0, factor)
                # A last step cut short by b says nothing against the size proposed before it.
                h_next = h_abs if (t_new == b and h < h_abs) else abs(h) * factor
                h_abs = abs(h) * factor
                accepted = True
            else:
                h_abs = abs(h) * max(MIN_FACTOR, SAFETY * err**err_exp)
                rejected = True
                info[I_NREJ] += 1
            if info[I_NFEV] > tol[3]:
                info[I_STATUS] = S_BUDGET
                info[I_T] = t
                return g
        info[I_NACC] += 1
        worst = 0.0
        for i in range(n):
            worst = max(worst, abs(W[W_YNEW, i]))
        if not worst < tol[2]:  # also catches NaN
            info[I_STATUS] = S_DIVERGED
            info[I_T] = t_new
            return g
        g = step_end(t, h, t_new, k, ix, P, TI, TB, sysk, uh, W, K, G, aux, tgrid, g, g_end, X,
                     want_met, met, MW, info)  # fmt: skip
        t = t_new
        for i in range(n):
            W[W_Y, i] = W[W_YNEW, i]
            K[0, i] = K[ns, i]
    info[I_STATUS] = S_OK
    info[I_T] = b
    info[I_HNEXT] = h_next
    return g


def scratch(n, nc, TI):
    """Work arrays of a run: W, K, G, aux, MW."""
    naux = NAUX * nc + 3
    W = np.zeros((W_ROWS, n))
    K = np.zeros((TI[TI_NSE], n))
    G = np.zeros((TI[TI_DEG], n))
    aux = np.zeros(naux)
    MW = np.zeros((MW_ROWS, max(n, naux, 6)))
    return W, K, G, aux, MW


def continuous_run(x0, edges, ix, P, TI, TB, tol, tgrid, goff, X, want_met, met, info):
    """The loop from x0 over [0, T], restarted at every breakpoint; x0 ends as the final state.
    met: 3 nc + 1 entries (:data:`METRIC_WIDTH`), or (3 + 2) nc + 1 for the estimation metrics
    too (:data:`ESTIMATION_WIDTH`)."""
    n = x0.shape[0]
    nc = ix[H_NC]
    W, K, G, aux, MW = scratch(n, nc, TI)
    uh = np.zeros(3)
    for i in range(n):
        W[W_Y, i] = x0[i]
    for i in range(met.shape[0]):
        met[i] = 0.0
    for i in range(I_SIZE):
        info[i] = 0.0
    for kk in range(edges.shape[0] - 1):
        integrate_segment(
            edges[kk], edges[kk + 1], -1.0, kk, ix, P, TI, TB, tol, SYS_LOOP, uh, W, K, G, aux,
            tgrid, goff[kk], goff[kk + 1], X, want_met, met, MW, info,
        )  # fmt: skip
        if info[I_STATUS] != S_OK:
            return
    for i in range(n):
        x0[i] = W[W_Y, i]


def continuous_batch(X0, edges, IX, PP, TI, TB, tol, MET, INFO):
    """:func:`continuous_run` for metrics only, many loops: run r from X0[r] with IX[r], PP[r]."""
    tgrid = np.zeros(0)
    goff = np.zeros(edges.shape[0], dtype=np.int64)
    X = np.zeros((0, X0.shape[1]))
    for r in range(X0.shape[0]):
        continuous_run(X0[r], edges, IX[r], PP[r], TI, TB, tol, tgrid, goff, X, True, MET[r],
                       INFO[r])  # fmt: skip


def outputs(tgrid, goff, X, ix, P, OUT, U):
    """Every signal at every grid point with the formulas of its segment: OUT[b, g, j] is block b
    of :data:`AUX` for channel j, U[g] the wheel voltages."""
    if ix[H_NC] == 3:  # the robot: the copies below unroll
        outputs_body(tgrid, goff, X, ix, P, OUT, U, 3)
    else:
        outputs_body(tgrid, goff, X, ix, P, OUT, U, ix[H_NC])


def outputs_body(tgrid, goff, X, ix, P, OUT, U, nc):
    """:func:`outputs` for nc channels."""
    n = X.shape[1]
    x = np.empty(n)
    dx = np.empty(n)
    aux = np.zeros(NAUX * nc + 3)
    for kk in range(goff.shape[0] - 1):
        for g in range(goff[kk], goff[kk + 1]):
            for i in range(n):
                x[i] = X[g, i]
            loop_rhs(tgrid[g], x, kk, ix, P, dx, aux, True)
            for bb in range(NAUX):
                for j in range(nc):
                    OUT[bb, g, j] = aux[bb * nc + j]
            for i in range(3):
                U[g, i] = aux[NAUX * nc + i]


def grid(edges, dt, tgrid, goff):
    """Per segment numpy.linspace(a, b, m + 1), m = ceil((b - a)/dt - 1e-9), with linspace's own
    arithmetic (i step + a, last point b); call with an empty tgrid to get the size in goff[-1]."""
    g = 0
    goff[0] = 0
    for kk in range(edges.shape[0] - 1):
        a = edges[kk]
        b = edges[kk + 1]
        m = max(1, math.ceil((b - a) / dt - 1e-9))
        if tgrid.shape[0]:
            step = (b - a) / m
            for i in range(m):
                tgrid[g + i] = i * step + a
            tgrid[g + m] = b
        g += m + 1
        goff[kk + 1] = g


# --- the sampled-data loop ----------------------------------------------------------------------

# Rows of the record REC[row, k, j] of a sampled run.
R_Q, R_V, R_QM, R_VM, R_Y, R_E, R_F, R_FL, R_FH, R_TAU, R_TAUO, R_KP, R_KD = range(13)
R_QD, R_QDD, R_QDDD = range(13, 16)
NREC = 16
# The sampling block: Ts, then the velocity filter of every channel Af (4), Bf (2), Cf (2), Df.
SAMP_TS = 0
SAMP_AF = 1
SAMP_BF = 5
SAMP_CF = 7
SAMP_DF = 9
SAMP_SIZE = 10


def segment_of(edges, t):
    """The segment whose formulas hold just after t (a right limit at a breakpoint)."""
    k = 0
    last = edges.shape[0] - 2
    while k < last and edges[k + 1] <= t:
        k += 1
    return k


def sample_command(k, x, z, xf, ix, P, NQ, NV, usent, tau_prev, aux, rec, ua):
    """Sample k: measure, estimate, command; returns what the observer is told into aux's
    tau_observer block, the command into usent[k] and the acting input into ua."""
    nc = ix[H_NC]
    rd = ix[H_R]
    d = ix[H_DELAY]
    ok = ix[H_OBS]
    oo = obs_at_sample(ok, P, ix[H_O_OBS], k)
    tk = k * P[ix[H_O_SAMP] + SAMP_TS]
    os_ = ix[H_O_SAMP]
    oa = ix[H_O_ACT]
    robot = ix[H_PLANT] == PLANT_OMR
    nu = 3 if robot else nc
    for j in range(nc):
        qm = x[j] + NQ[k, j]
        if ix[H_VFILT]:
            f0 = xf[2 * j]
            f1 = xf[2 * j + 1]
            vm = P[os_ + SAMP_CF] * f0 + P[os_ + SAMP_CF + 1] * f1 + P[os_ + SAMP_DF] * qm
            xf[2 * j] = P[os_ + SAMP_AF] * f0 + P[os_ + SAMP_AF + 1] * f1 + P[os_ + SAMP_BF] * qm
            xf[2 * j + 1] = (
                P[os_ + SAMP_AF + 2] * f0 + P[os_ + SAMP_AF + 3] * f1 + P[os_ + SAMP_BF + 1] * qm
            )
        else:
            vm = x[nc + j] + NV[k, j]
        y = qm if ix[H_MEASQ] else vm
        rec[R_QM, k, j] = qm
        rec[R_VM, k, j] = vm
        rec[R_Y, k, j] = y
    for i in range(nu):
        ua[i] = usent[k - d, i] if k >= d else 0.0
    known = ix[H_OBS_APPLIED] == 1 and d > 0
    thm = rec[R_QM, k, 2] if robot else 0.0
    if known:  # the observer is told the force of the acting (delayed) voltages
        if robot:
            ct = math.cos(thm)
            st = math.sin(thm)
            for i in range(3):
                acc = 0.0
                for j in range(3):
                    acc += b_entry(P, oa + ACT_BO, ct, st, i, j) * ua[j]
                aux[A_TAUO * nc + i] = acc
        else:
            for j in range(nc):
                aux[A_TAUO * nc + j] = ua[j]
    for j in range(nc):
        y = rec[R_Y, k, j]
        if ix[H_PD_EST]:
            e = obs_estimate(ok, P, oo, rd, j, z, j * rd, y, 0) - aux[A_QD * nc + j]
            ed = obs_estimate(ok, P, oo, rd, j, z, j * rd, y, 1) - aux[A_QDD * nc + j]
        else:
            e = rec[R_QM, k, j] - aux[A_QD * nc + j]
            ed = rec[R_VM, k, j] - aux[A_QDD * nc + j]
        kp, kd = pd_gains(ix[H_CTRL], ix[H_SHARED], P, ix[H_O_CTRL], e, ed)
        base = control_law(obs_mass(ok, P, oo, rd, j), aux[A_QDDD * nc + j], kp, kd, e, ed, 0.0)
        f0 = obs_output(ok, P, oo, rd, j, tk, z, j * rd, y)
        dt = obs_feedthrough_tau(ok, P, oo, rd, j)
        if known:
            fh = f0 + dt * aux[A_TAUO * nc + j]
            tau = base + fh
        elif ix[H_ALG] == 0:
            tau = (base + f0) / (1.0 - dt)
            fh = f0 + dt * tau
        else:
            fh = f0 + dt * tau_prev[j]
            tau = base + fh
        aux[A_TAU * nc + j] = tau
        rec[R_FH, k, j] = fh
        rec[R_TAU, k, j] = tau
        rec[R_KP, k, j] = kp
        rec[R_KD, k, j] = kd
    return known


def sampled_actuate(k, ix, P, usent, ucmd, sat, rec, aux, ua, known):
    """Sample k's command to the wheels: clip, hold for the delay, what the observer is told."""
    nc = ix[H_NC]
    d = ix[H_DELAY]
    oa = ix[H_O_ACT]
    robot = ix[H_PLANT] == PLANT_OMR
    if robot:
        thm = rec[R_QM, k, 2]
        ct = math.cos(thm)
        st = math.sin(thm)
        lim = P[oa + ACT_ULIM]
        clipped = False
        for i in range(3):
            uc = 0.0
            for j in range(3):
                uc += b_entry(P, oa + ACT_BCI, ct, st, i, j) * aux[A_TAU * nc + j]
            ucmd[k, i] = uc
            us = uc
            if ix[H_SAT]:
                us = min(max(uc, -lim), lim)
                if abs(uc) > lim:
                    sat[k, i] = 1.0
                    clipped = True
            usent[k, i] = us
        for i in range(3):
            # What the controller believes it sent (tau itself when nothing was clipped).
            ts = aux[A_TAU * nc + i]
            if clipped:
                ts = 0.0
                for j in range(3):
                    ts += b_entry(P, oa + ACT_BO, ct, st, i, j) * usent[k, j]
            if not known:
                aux[A_TAUO * nc + i] = ts
    else:
        for j in range(nc):
            ucmd[k, j] = aux[A_TAU * nc + j]
            usent[k, j] = aux[A_TAU * nc + j]
            if not known:
                aux[A_TAUO * nc + j] = aux[A_TAU * nc + j]
    if d == 0:
        for i in range(3 if robot else nc):
            ua[i] = usent[k, i]


def sample_update(k, x, z, xf, edges, ix, P, NQ, NV, usent, tau_prev, aux, REC, UAPP, UCMD,
                  SAT, ZS, ua, work):  # fmt: skip
    """Everything of sample k but the interval after it: reference, measurement, estimate,
    command, hold; the records of sample k; the observer's update z <- z[k + 1]; the held input
    into ua. Returns the segment of t_k."""
    nc = ix[H_NC]
    rd = ix[H_R]
    ok = ix[H_OBS]
    oo = obs_at_sample(ok, P, ix[H_O_OBS], k)
    tk = k * P[ix[H_O_SAMP] + SAMP_TS]
    seg = segment_of(edges, tk)
    reference_eval(P, ix[H_O_REF], seg, nc, tk, aux, A_QD * nc, A_QDD * nc, A_QDDD * nc)
    known = sample_command(k, x, z, xf, ix, P, NQ, NV, usent, tau_prev, aux, REC, ua)
    sampled_actuate(k, ix, P, usent, UCMD, SAT, REC, aux, ua, known)
    for i in range(UAPP.shape[1]):
        UAPP[k, i] = ua[i]
    held_rhs(tk, x, seg, ix, P, work, aux, ua)  # the true forces at t_k, for the records
    for j in range(nc):
        tauo = aux[A_TAUO * nc + j]
        tau_prev[j] = tauo
        REC[R_Q, k, j] = x[j]
        REC[R_V, k, j] = x[nc + j]
        REC[R_E, k, j] = x[j] - aux[A_QD * nc + j]
        REC[R_F, k, j] = aux[A_F * nc + j]
        REC[R_FL, k, j] = tauo - obs_mass(ok, P, oo, rd, j) * aux[A_ACC * nc + j]
        REC[R_TAUO, k, j] = tauo
        REC[R_QD, k, j] = aux[A_QD * nc + j]
        REC[R_QDD, k, j] = aux[A_QDD * nc + j]
        REC[R_QDDD, k, j] = aux[A_QDDD * nc + j]
    for i in range(z.shape[0]):
        ZS[k, i] = z[i]
    for j in range(nc):
        obs_update(
            ok, P, oo, rd, j, tk, z, j * rd, REC[R_Y, k, j], aux[A_TAUO * nc + j], work, j * rd
        )
    for i in range(z.shape[0]):
        z[i] = work[i]
    return seg


def sampled_run(x0, z0, xf0, edges, ix, P, TI, TB, tol, NQ, NV, REC, UAPP, UCMD, SAT, ZS, info):
    """The sampled-data loop over its N + 1 samples: :func:`sample_update`, then the plant with
    its input held over the interval (split at the disturbance's breakpoints inside it)."""
    nc = ix[H_NC]
    N = ix[H_NSAMP]
    Ts = P[ix[H_O_SAMP] + SAMP_TS]
    n = 2 * nc
    W, K, G, aux, MW = scratch(n, nc, TI)
    z = z0.copy()
    xf = xf0.copy()
    usent = np.zeros((N + 1, UAPP.shape[1]))
    ua = np.zeros(3)
    tau_prev = np.zeros(nc)
    work = np.zeros(max(n, z.shape[0]))
    tgrid = np.zeros(0)
    X = np.zeros((0, n))
    met = np.zeros(3 * nc + 1)
    for i in range(n):
        W[W_Y, i] = x0[i]
    for i in range(I_SIZE):
        info[i] = 0.0
    h = -1.0
    for k in range(N + 1):
        sample_update(k, W[W_Y], z, xf, edges, ix, P, NQ, NV, usent, tau_prev, aux, REC, UAPP,
                      UCMD, SAT, ZS, ua, work)  # fmt: skip
        for i in range(z.shape[0]):
            if not abs(z[i]) < tol[2]:
                info[I_STATUS] = S_DIVERGED
                info[I_T] = k * Ts
                return k
        if k == N:
            break
        t_end = (k + 1) * Ts
        a = k * Ts
        while a < t_end:
            s = segment_of(edges, a + 1e-12 * Ts)
            b = min(edges[s + 1], t_end) if s + 1 < edges.shape[0] - 1 else t_end
            if b <= a + 1e-12 * Ts:
                b = t_end
            integrate_segment(a, b, h, s, ix, P, TI, TB, tol, SYS_HELD, ua, W, K, G, aux,
                              tgrid, 0, 0, X, False, met, MW, info)  # fmt: skip
            if info[I_STATUS] != S_OK:
                return k
            h = info[I_HNEXT]
            a = b
    return N


KERNELS = (
    loop_rhs, plant_rhs, loop_body, held_rhs, system_rhs, err_at, root_in, wheel_voltage,
    step_signal, golden_max, peak_voltage_step, error_step, estimation_error,
    estimation_step, metrics_point, step_end, integrate_segment, scratch,
    continuous_run, continuous_batch, outputs, outputs_body, grid, segment_of, sample_command,
    sampled_actuate, sample_update, sampled_run,
)  # fmt: skip
INLINE = (plant_rhs, loop_body)
# The drivers allocate their work arrays (numba's reference counting on); every other kernel
# only reads and writes arrays it is given (compiled without it, see omr_freq.sim.codegen).
ALLOCATING = (scratch, continuous_run, continuous_batch, outputs, outputs_body, sampled_run)
