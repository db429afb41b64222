"""Runs in lanes: does a structure-of-arrays body over many runs beat one run at a time in numba?

A stand-in of the loop's right-hand side of the same size (two cos/sin pairs: the circle's
reference and the robot's heading; three exp: the NPD's gains; the observers' updates; 12
states), evaluated for 1024 runs: one run per call as the compiled loop does (``scalar``), and
with the runs in the inner loop over arrays of shape (state, run) (``lanes``, with and without
fastmath). Issue "Campaigns at 10x" asked whether batching runs would pay; on a machine where
numba has no vector math library (``numba.config.USING_SVML`` False) sin, cos and exp stay scalar
calls and the lanes barely vectorize. ``python benchmarks/lanes.py`` prints ns per
run-evaluation and checks the lanes against the scalar body.
"""

from __future__ import annotations

import statistics
import time

import numba as nb
import numpy as np

RUNS = 1024
REPEATS = 200


@nb.njit(cache=True)
def body_scalar(t, x, p, dx):
    """x' of one run (12 states) at t with parameters p."""
    w, rad = p[0], p[1]
    cw, sw = np.cos(w * t), np.sin(w * t)
    ct, st = np.cos(x[2]), np.sin(x[2])
    for j in range(3):
        qd = rad * cw if j == 0 else (rad * sw if j == 1 else 0.0)
        qdd = -rad * w * sw if j == 0 else (rad * w * cw if j == 1 else 0.0)
        rot = ct if j == 0 else (st if j == 1 else 1.0)
        z1, z2 = x[6 + 2 * j], x[7 + 2 * j]
        e, ed = x[j] - qd, x[3 + j] - qdd
        g = np.exp(-p[2] * (e * e + 0.1 * ed * ed))
        kp, kd = p[3] + p[4] * g, p[5] + p[6] * g
        tau = p[9] * (-(kp * e + kd * ed)) - (p[7] * z2 + p[8] * x[3 + j])
        dx[j] = x[3 + j]
        dx[3 + j] = (tau * rot - p[10] * x[3 + j]) / p[11]
        dx[6 + 2 * j] = p[12] * z1 + p[13] * x[3 + j] + p[14] * tau
        dx[7 + 2 * j] = p[15] * z1 + p[16] * x[3 + j]


@nb.njit(cache=True)
def scalar(T, X, P, DX, reps):
    """``reps`` evaluations of every run, one run per call."""
    for _ in range(reps):
        for r in range(X.shape[0]):
            body_scalar(T[r], X[r], P[r], DX[r])


def _lanes(fastmath: bool):
    @nb.njit(cache=True, fastmath=fastmath)
    def lanes(T, X, P, DX, reps):
        for _ in range(reps):
            for r in range(T.shape[0]):
                w, rad, t = P[0, r], P[1, r], T[r]
                cw, sw = np.cos(w * t), np.sin(w * t)
                ct, st = np.cos(X[2, r]), np.sin(X[2, r])
                for j in range(3):
                    qd = rad * cw if j == 0 else (rad * sw if j == 1 else 0.0)
                    qdd = -rad * w * sw if j == 0 else (rad * w * cw if j == 1 else 0.0)
                    rot = ct if j == 0 else (st if j == 1 else 1.0)
                    z1, z2 = X[6 + 2 * j, r], X[7 + 2 * j, r]
                    e, ed = X[j, r] - qd, X[3 + j, r] - qdd
                    g = np.exp(-P[2, r] * (e * e + 0.1 * ed * ed))
                    kp, kd = P[3, r] + P[4, r] * g, P[5, r] + P[6, r] * g
                    tau = P[9, r] * (-(kp * e + kd * ed)) - (P[7, r] * z2 + P[8, r] * X[3 + j, r])
                    DX[j, r] = X[3 + j, r]
                    DX[3 + j, r] = (tau * rot - P[10, r] * X[3 + j, r]) / P[11, r]
                    DX[6 + 2 * j, r] = P[12, r] * z1 + P[13, r] * X[3 + j, r] + P[14, r] * tau
                    DX[7 + 2 * j, r] = P[15, r] * z1 + P[16, r] * X[3 + j, r]

    return lanes


def _ns_per_evaluation(fn, *args) -> float:
    fn(*args[:-1], 1)  # compile
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        fn(*args)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) / (RUNS * args[-1]) * 1e9


def main() -> int:
    """Print the three timings and check the lanes' derivatives against the scalar body's."""
    rng = np.random.default_rng(0)
    T = rng.uniform(0.0, 30.0, RUNS)
    X = rng.normal(size=(RUNS, 12))
    P = rng.uniform(0.5, 2.0, (RUNS, 17))
    DX = np.zeros_like(X)
    print(f"numba {nb.__version__}, SVML: {nb.config.USING_SVML}; {RUNS} runs x {REPEATS}")
    ns = _ns_per_evaluation(scalar, T, X, P, DX, REPEATS)
    print(f"scalar (one run per call): {ns:.1f} ns per run-evaluation")
    XT, PT = np.ascontiguousarray(X.T), np.ascontiguousarray(P.T)
    for fastmath in (False, True):
        DXT = np.zeros((12, RUNS))
        ns = _ns_per_evaluation(_lanes(fastmath), T, XT, PT, DXT, REPEATS)
        diff = float(np.max(np.abs(DXT.T - DX) / (1.0 + np.abs(DX))))
        print(
            f"lanes, fastmath={fastmath}: {ns:.1f} ns per run-evaluation (max rel. diff {diff:.1e})"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
