"""The sampled-data loop on the scipy backend: the compiled sample update of the numba backend,
``solve_ivp`` on the compiled held-plant right-hand side between samples."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from omr_freq import layout as L
from omr_freq.errors import SimulationError
from omr_freq.sim.assemble import sampled_arrays, sampled_result, status_error
from omr_freq.sim.codegen import kernels
from omr_freq.sim.loop_kernels import AUX, NREC
from omr_freq.sim.pack import Packed
from omr_freq.sim.result import SimulationResult
from omr_freq.sim.spec import Loop, SolveOptions

__all__ = ["solve_sampled_scipy"]

Array = NDArray[np.float64]


def solve_sampled_scipy(loop: Loop, options: SolveOptions, pk: Packed) -> SimulationResult:
    """:func:`omr_freq.sim.solve` of a sampled loop with ``backend="scipy"``."""
    from scipy.integrate import solve_ivp

    k = kernels()
    nc = len(loop.channels)
    s = loop.sampling
    N = loop.n_samples
    arr = sampled_arrays(loop)
    ZS = np.zeros((N + 1, pk.z0.size))
    aux = np.zeros(len(AUX) * nc + 3)
    work = np.zeros(pk.z0.size)
    z, xf = pk.z0.copy(), pk.xf0.copy()
    x = pk.x0.copy()
    nu = arr["UAPP"].shape[1]
    usent = np.zeros((N + 1, nu))
    tau_prev = np.zeros(nc)
    ua = np.zeros(3)
    count = [0]

    def rhs(t: float, y: Array, seg: int) -> Array:
        count[0] += 1
        dx = np.empty(2 * nc)
        k.held_rhs(t, np.ascontiguousarray(y), seg, pk.ix, pk.P, dx, aux, ua)
        return dx

    assert NREC == arr["REC"].shape[0]
    for i in range(N + 1):
        seg = k.sample_update(i, x, z, xf, pk.edges, pk.ix, pk.P, pk.noise_q, pk.noise_v, usent,
                              tau_prev, aux, arr["REC"], arr["UAPP"], arr["UCMD"], arr["SAT"],
                              ZS, ua, work)  # fmt: skip
        if not np.all(np.abs(z) < options.state_bound):
            raise status_error(L.S_DIVERGED, i * s.Ts, options)
        if i == N:
            break
        a, t_end = i * s.Ts, (i + 1) * s.Ts
        while a < t_end:
            seg = k.segment_of(pk.edges, a + 1e-12 * s.Ts)
            b = min(pk.edges[seg + 1], t_end) if seg + 1 < pk.edges.size - 1 else t_end
            b = t_end if b <= a + 1e-12 * s.Ts else b
            sol = solve_ivp(rhs, (a, b), x, method=options.method, rtol=options.rtol,
                            atol=options.atol_for(True), args=(seg,))  # fmt: skip
            if sol.status != 0:
                raise SimulationError(f"solve_ivp ({options.method}) failed: {sol.message}", a)
            x = sol.y[:, -1].copy()
            if not np.all(np.abs(x) < options.state_bound):
                raise status_error(L.S_DIVERGED, b, options)
            a = b
    return sampled_result(loop, options, "scipy", pk, arr, ZS, count[0])
