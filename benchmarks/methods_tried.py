"""Integrators tried against the compiled loop's explicit RK45 (issue "Campaigns at 10x").

Each method integrates the project's own compiled right-hand side (``kernels().loop_rhs`` on
``pack(loop)``), segment by segment like :func:`omr_freq.sim.solve`, and writes q on the 0.01 s
grid (quintic Hermite from q, q', q'' at both ends of a step). The linearly implicit methods are
Rosenbrock(-W) schemes in Hairer's transformed form: per stage
``(I / (h gamma) - J) u_i = f(t + alpha_i h, y + sum A_ij u_j) + sum (C_ij / h) u_j + h g_i f_t``,
with J and f_t by forward differences (n + 1 evaluations) and a hand-written 12x12 LU:

* Rodas4 (6 stages, order 4(3), L-stable), J every step;
* ROS34PW2 (4 stages, order 3(2), a W-method: any J keeps its order), J refreshed on a
  rejection or every 5 accepted steps;
* ROS34PW2 with J frozen per segment (taken at the segment's start).

The row they are compared with is the project's RK45 (``kernels().continuous_run``, the
campaigns' default tolerances) in the same process, timings interleaved (the machine is shared).
Every other method runs at the loosest tolerance of a 2x ladder that meets 1e-6 m on both loops
(atol = rtol / 30 for the Rosenbrock methods), a bias in their favour.

Usage: ``python benchmarks/methods_tried.py [repeats]``.
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from functools import cache
from pathlib import Path

import numba as nb
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from omr_freq.campaigns import montecarlo as mc
from omr_freq.layout import H_NC
from omr_freq.sim import SolveOptions, solve
from omr_freq.sim.codegen import kernels
from omr_freq.sim.loop_kernels import NAUX
from omr_freq.sim.pack import pack
from omr_freq.sim.stepper import I_NACC, I_NFEV, I_NREJ, I_SIZE, I_STATUS
from omr_freq.sim.tableau import tableau
from omr_freq.studies.ren2020.scenarios import scenario

DT = 0.01
GOAL_M = 1e-6
LOOPS = {"circle SESO+NPD": ("circle", "seso", "npd"), "square TESO+NPD": ("square", "teso", "npd")}
EVERY, FROZEN, REFRESH = 0, 1, 2  # Jacobian policies
_C = mc.Campaign(scenario("circle"))
# (name, tableau, policy, refresh interval, rtol, atol): RK45 at the campaigns' default, the
# others at the loosest rtol of a 2x ladder (RK45's default x 1/2 ... x 4) meeting 1e-6 m on both
METHODS = (
    ("RK45 (project, campaign default)", "RK45", -1, 0, _C.rtol, _C.atol),
    ("RK45 (loosest meeting 1e-6 m)", "RK45", -1, 0, 4 * _C.rtol, 4 * _C.atol),
    ("Rodas4, J every step", "Rodas4", EVERY, 0, 2e-5, 2e-5 / 30),
    ("ROS34PW2, J on reject / 5 steps", "ROS34PW2", REFRESH, 5, 8e-6, 8e-6 / 30),
    ("ROS34PW2, J frozen per segment", "ROS34PW2", FROZEN, 0, 4e-6, 4e-6 / 30),
)


def _transformed(alpha, gamma, b, bhat):
    """Standard (alpha_ij, gamma_ij, b, bhat) -> transformed (A, C, m, e, alpha_i, g_i, gamma)."""
    gi = np.linalg.inv(gamma)
    m = np.asarray(b) @ gi
    return (alpha @ gi, np.tril(-gi, -1), m, m - np.asarray(bhat) @ gi, alpha.sum(1),
            gamma.sum(1), gamma[0, 0])  # fmt: skip


def ros34pw2() -> tuple:
    """ROS34PW2 (Rang and Angermann 2005) in transformed form, order 3, embedded 2."""
    g = 0.435866521508459
    al, G = np.zeros((4, 4)), np.diag([g] * 4)
    al[1, 0], al[3, 2] = 0.87173304301691801, 1.0
    al[2, :2] = (0.84457060015369423, -0.11299064236484185)
    G[1, 0], G[2, :2] = -0.87173304301691801, (-0.90338057013044082, 0.054180672388095326)
    G[3, :3] = (0.24212380706095346, -1.2232505839045147, 0.54526025533510214)
    b = (0.24212380706095346, -1.2232505839045147, 1.5452602553351020, g)
    bh = (0.37810903145819369, -0.096042292212423178, 0.5, 0.2179332607542295)
    return (*_transformed(al, G, b, bh), 2)


def rodas4() -> tuple:
    """Rodas4 (Hairer and Wanner) in transformed form, order 4, embedded 3."""
    A, C = np.zeros((6, 6)), np.zeros((6, 6))
    A[1, 0], A[2, :2] = 1.544, (0.9466785280815826, 0.2557011698983284)
    A[3, :3] = (3.314825187068521, 2.896124015972201, 0.9986419139977817)
    A[4, :4] = (1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950)
    A[5, :4], A[5, 4] = A[4, :4], 1.0
    C[1, 0], C[2, :2] = -5.6688, (-2.430093356833875, -0.2063599157091915)
    C[3, :3] = (-0.1073529058151375, -9.594562251023355, -20.47028614809616)
    C[4, :4] = (7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160)
    C[5, :5] = (8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136,
                -6.058818238834054)  # fmt: skip
    m, e = np.array([*A[4, :4], 1.0, 1.0]), np.array([0.0, 0, 0, 0, 0, 1])
    ai = np.array([0.0, 0.386, 0.21, 0.63, 1.0, 1.0])
    return A, C, m, e, ai, np.array([0.25, -0.1043, 0.1035, -0.0362, 0, 0]), 0.25, 3


@nb.njit
def _factor(M, piv):
    """LU with partial pivoting of M in place."""
    n = M.shape[0]
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(M[i, k]) > abs(M[p, k]):
                p = i
        piv[k] = p
        for j in range(n):
            M[k, j], M[p, j] = M[p, j], M[k, j]
        for i in range(k + 1, n):
            M[i, k] /= M[k, k]
            for j in range(k + 1, n):
                M[i, j] -= M[i, k] * M[k, j]


@nb.njit
def _solve(M, piv, b):
    """Solve M x = b in place with the factors of :func:`_factor`."""
    n = b.shape[0]
    for k in range(n):
        b[k], b[piv[k]] = b[piv[k]], b[k]
    for i in range(n):
        for j in range(i):
            b[i] -= M[i, j] * b[j]
    for i in range(n - 1, -1, -1):
        for j in range(i + 1, n):
            b[i] -= M[i, j] * b[j]
        b[i] /= M[i, i]


@cache
def rosenbrock_run():
    """The compiled Rosenbrock integrator over the project's ``loop_rhs`` (compiled at first use,
    not cached on disk: it must follow the generated kernels)."""
    rhs = kernels().loop_rhs

    @nb.njit
    def jac(t, y, f0, k, ix, P, J, ft, ys, dx, aux):
        n = y.shape[0]
        ys[:] = y
        for j in range(n):
            ys[j] = y[j] + 1.4901161193847656e-08 * max(abs(y[j]), 1e-3)
            rhs(t, ys, k, ix, P, dx, aux, False)
            for i in range(n):
                J[i, j] = (dx[i] - f0[i]) / (ys[j] - y[j])
            ys[j] = y[j]
        d = 1.4901161193847656e-08 * max(abs(t), 1.0)
        rhs(t + d, y, k, ix, P, dx, aux, False)
        for i in range(n):
            ft[i] = (dx[i] - f0[i]) / d
        return n + 1

    @nb.njit
    def run(x0, edges, ix, P, A, C, m, e, ai, gi, gam, q, rtol, atol, policy, nref, tg, goff,
            X, info):  # fmt: skip
        """info = [evaluations, accepted, rejected, Jacobians, LUs, status (1 ok)]."""
        n, s, ex = x0.shape[0], A.shape[0], -1.0 / (q + 1)
        aux, y, yn, ys = np.zeros(NAUX * ix[H_NC] + 3), x0.copy(), np.zeros(n), np.zeros(n)
        dx, f0, f1, ft = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        J, M, U, piv = np.zeros((n, n)), np.zeros((n, n)), np.zeros((s, n)), np.zeros(n, np.int64)
        info[:] = 0.0
        for kk in range(edges.shape[0] - 1):
            t, b, g = edges[kk], edges[kk + 1], goff[kk]
            rhs(t, y, kk, ix, P, f0, aux, False)
            X[g, :3] = y[:3]
            g += 1
            sc = atol + np.abs(y) * rtol  # scipy's initial step for order q
            d0, d1 = np.sqrt(np.mean((y / sc) ** 2)), np.sqrt(np.mean((f0 / sc) ** 2))
            h0 = min(1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1, b - t)
            rhs(t + h0, y + h0 * f0, kk, ix, P, dx, aux, False)
            d2 = max(d1, np.sqrt(np.mean(((dx - f0) / sc) ** 2)) / h0)
            h1 = max(1e-6, h0 * 1e-3) if d2 <= 1e-15 else (0.01 / d2) ** (1.0 / (q + 1))
            h_abs, h_lu, since = min(100.0 * h0, h1, b - t), -1.0, 0
            info[0] += 2 + jac(t, y, f0, kk, ix, P, J, ft, ys, dx, aux)
            info[3] += 1
            while t < b:
                rejected = False
                while True:
                    t_new = min(t + h_abs, b)
                    h = t_new - t
                    if h != h_lu:  # factor a new I / (h gamma) - J
                        for i in range(n):
                            for j in range(n):
                                M[i, j] = -J[i, j]
                            M[i, i] += 1.0 / (h * gam)
                        _factor(M, piv)
                        h_lu = h
                        info[4] += 1
                    for st in range(s):
                        if st > 0:
                            for i in range(n):
                                ys[i] = y[i]
                                for j in range(st):
                                    ys[i] += A[st, j] * U[j, i]
                            rhs(t + ai[st] * h, ys, kk, ix, P, dx, aux, False)
                            info[0] += 1
                        for i in range(n):
                            U[st, i] = (f0[i] if st == 0 else dx[i]) + h * gi[st] * ft[i]
                            for j in range(st):
                                U[st, i] += C[st, j] / h * U[j, i]
                        _solve(M, piv, U[st])
                    en = 0.0
                    for i in range(n):
                        yn[i], ei = y[i], 0.0
                        for j in range(s):
                            yn[i] += m[j] * U[j, i]
                            ei += e[j] * U[j, i]
                        en += (ei / (atol + max(abs(y[i]), abs(yn[i])) * rtol)) ** 2
                    en = math.sqrt(en / n)
                    if not math.isfinite(en) or info[0] > 2e6:
                        info[5] = -1
                        return
                    if en < 1.0:
                        fac = 10.0 if en == 0.0 else min(10.0, 0.9 * en**ex)
                        if not (t_new == b and h < h_abs):
                            h_abs = h * (min(1.0, fac) if rejected else fac)
                        break
                    h_abs, rejected = h * max(0.2, 0.9 * en**ex), True
                    info[2] += 1
                    if policy == REFRESH:
                        info[0] += jac(t, y, f0, kk, ix, P, J, ft, ys, dx, aux)
                        info[3] += 1
                        h_lu, since = -1.0, 0
                info[1] += 1
                rhs(t_new, yn, kk, ix, P, f1, aux, False)
                info[0] += 1
                while g < goff[kk + 1] and tg[g] <= t_new:  # quintic Hermite for q
                    th = (tg[g] - t) / h
                    t2, t3 = th * th, th**3
                    t4, t5 = t3 * th, t3 * t2
                    for i in range(3):
                        X[g, i] = ((1 - 10 * t3 + 15 * t4 - 6 * t5) * y[i]
                                   + h * (th - 6 * t3 + 8 * t4 - 3 * t5) * y[3 + i]
                                   + h * h * 0.5 * (t2 - 3 * t3 + 3 * t4 - t5) * f0[3 + i]
                                   + (10 * t3 - 15 * t4 + 6 * t5) * yn[i]
                                   + h * (-4 * t3 + 7 * t4 - 3 * t5) * yn[3 + i]
                                   + h * h * 0.5 * (t3 - 2 * t4 + t5) * f1[3 + i])  # fmt: skip
                    g += 1
                t, since = t_new, since + 1
                for i in range(n):
                    y[i], f0[i] = yn[i], f1[i]
                if t < b and (policy == EVERY or (policy == REFRESH and since >= nref)):
                    info[0] += jac(t, y, f0, kk, ix, P, J, ft, ys, dx, aux)
                    info[3] += 1
                    h_lu, since = -1.0, 0
        info[5] = 1

    return run


def _runner(loop, tg: np.ndarray, goff: np.ndarray, method: tuple):
    """(call, X): ``call()`` integrates ``loop`` by ``method`` (a row of :data:`METHODS`) onto the
    grid ``tg`` (q in X[:, :3]) and returns (ok, (evaluations, steps, rejected, Jacobians, LUs))."""
    _, name, policy, nref, rtol, atol = method
    pk = pack(loop)
    if name == "RK45":
        TI, TB = tableau(name).packed()
        o = SolveOptions(name, rtol, atol)
        tol = np.array([o.rtol, o.atol_for(False), o.state_bound, float(o.max_evaluations)])
        X, info, met = np.zeros((tg.size, pk.x0.size)), np.zeros(I_SIZE), np.zeros(10)
        run = kernels().continuous_run

        def call():
            run(pk.x0.copy(), pk.edges, pk.ix, pk.P, TI, TB, tol, tg, goff, X, False, met, info)
            return info[I_STATUS] == 0, (info[I_NFEV], info[I_NACC], info[I_NREJ], 0, 0)

        return call, X
    A, C, m, e, ai, gi, gam, q = {"Rodas4": rodas4, "ROS34PW2": ros34pw2}[name]()
    X, info, run = np.zeros((tg.size, 3)), np.zeros(6), rosenbrock_run()

    def call():
        run(pk.x0.copy(), pk.edges, pk.ix, pk.P, A, C, m, e, ai, gi, gam, q, rtol, atol, policy,
            nref, tg, goff, X, info)  # fmt: skip
        return info[5] == 1, tuple(info[:5])

    return call, X


def methods_tried(repeats: int = 21) -> dict:
    """Every method of :data:`METHODS` on every loop of :data:`LOOPS`: tolerance, steps,
    evaluations, Jacobians, LU factorizations, median (and minimum) ms per run over ``repeats``
    interleaved runs, max |q| error on the 0.01 s grid against DOP853 rtol 1e-10 atol 1e-12,
    and whether it meets :data:`GOAL_M`."""
    rows = []
    grid = kernels().grid
    for label, (sc, obs, ctrl) in LOOPS.items():
        loop = mc.scenario_loop(scenario(sc), obs, ctrl)
        ref = solve(loop, SolveOptions("DOP853", 1e-10, 1e-12, dt_output=DT))
        edges = pack(loop).edges
        goff = np.zeros(edges.size, dtype=np.int64)
        grid(edges, DT, np.zeros(0), goff)
        tg = np.empty(int(goff[-1]))
        grid(edges, DT, tg, goff)
        assert np.array_equal(tg, ref.t)
        calls = [_runner(loop, tg, goff, meth) for meth in METHODS]
        stats = [call() for call, _ in calls]  # compiles, and the counts
        errors = [float(np.abs(X[:, :3] - ref.q).max()) for _, X in calls]
        times: list[list[float]] = [[] for _ in calls]
        for _ in range(repeats):
            for (call, _), ts in zip(calls, times, strict=True):
                t0 = time.perf_counter()
                call()
                ts.append(time.perf_counter() - t0)
        for meth, (ok, counts), err, ts in zip(METHODS, stats, errors, times, strict=True):
            rows.append({
                "loop": label, "method": meth[0], "rtol": meth[4], "atol": meth[5],
                "ok": bool(ok), "steps": int(counts[1]), "rejected": int(counts[2]),
                "evaluations": int(counts[0]), "jacobians": int(counts[3]),
                "lu_factorizations": int(counts[4]), "median_ms": statistics.median(ts) * 1e3,
                "min_ms": min(ts) * 1e3, "repeats": repeats, "max_q_error_m": err,
                "meets_goal": bool(ok and err <= GOAL_M),
            })  # fmt: skip
        base = rows[-len(METHODS)]["median_ms"]
        for row in rows[-len(METHODS) :]:
            row["x_rk45_time"] = row["median_ms"] / base
    return {
        "case": "30 s runs, q on the 0.01 s grid; atol = rtol / 30 for the Rosenbrock methods",
        "reference": "DOP853 rtol 1e-10 atol 1e-12 (sim.solve)",
        "goal_m": GOAL_M,
        "rows": rows,
    }


def table(result: dict) -> list[str]:
    """The rows of :func:`methods_tried` as printed lines."""
    lines = [f"{'loop':16} {'method':33} {'rtol':>7} {'steps':>5} {'rej':>3} {'fev':>5} "
             f"{'J':>4} {'LU':>5} {'median':>8} {'x RK45':>6} {'max|dq| m':>9} 1e-6 m"]  # fmt: skip
    for r in result["rows"]:
        lines.append(
            f"{r['loop']:16} {r['method']:33} {r['rtol']:7.1e} {r['steps']:5d} {r['rejected']:3d} "
            f"{r['evaluations']:5d} {r['jacobians']:4d} {r['lu_factorizations']:5d} "
            f"{r['median_ms']:6.3f}ms {r['x_rk45_time']:6.2f} {r['max_q_error_m']:9.1e} "
            f"{'met' if r['meets_goal'] else 'NOT met'}"
        )
    return lines


if __name__ == "__main__":
    t0 = time.perf_counter()
    out = methods_tried(int(sys.argv[1]) if len(sys.argv) > 1 else 21)
    print("\n".join(table(out)))
    print(f"({time.perf_counter() - t0:.0f} s including compilation)")
