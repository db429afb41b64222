"""The one verb: :func:`solve` a :class:`~omr_freq.sim.spec.Loop` on a backend, get a
:class:`~omr_freq.sim.result.SimulationResult`.

Backends, all reading the same definitions:

* ``"numba"`` -- the compiled kernels (:func:`omr_freq.sim.codegen.kernels`): the stepper over the
  tableau of ``options.method``, segment by segment, dense output on the grid; the sampled-data
  loop likewise between samples.
* ``"scipy"`` -- ``scipy.integrate.solve_ivp`` on the same compiled right-hand side, segment by
  segment (continuous), or between samples with the same compiled sample update (sampled).
* ``"control"`` -- python-control: the loop as three blocks joined by ``control.interconnect``
  (:func:`omr_freq.interconnect.closed_loop`), integrated by ``input_output_response`` segment by
  segment; continuous loops of the robot and of the arm
  (:func:`omr_freq.sim.control_arm.arm_closed_loop`) only (python-control cannot interconnect a
  continuous plant with a discrete observer).

A diverging run, an exhausted budget or a failed integrator raises
:class:`~omr_freq.errors.SimulationError` with the time and the cause; no NaN is returned.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from omr_freq import layout as L
from omr_freq.errors import ParameterError, SimulationError, check_choice
from omr_freq.sim.assemble import sampled_arrays, sampled_result, status_error
from omr_freq.sim.codegen import kernels
from omr_freq.sim.loop_kernels import AUX
from omr_freq.sim.pack import Packed, write_signals
from omr_freq.sim.result import SimulationResult
from omr_freq.sim.sampled_pack import pack_loop
from omr_freq.sim.spec import BACKENDS, Loop, SolveOptions
from omr_freq.sim.stepper import I_NFEV, I_SIZE, I_STATUS, I_T
from omr_freq.sim.tableau import METHODS, tableau

__all__ = ["solve", "status_error"]

Array = NDArray[np.float64]


def _tolerances(options: SolveOptions, sampled: bool) -> Array:
    return np.array([options.rtol, options.atol_for(sampled), options.state_bound,
                     float(options.max_evaluations)])  # fmt: skip


def _grid(edges: Array, dt: float) -> tuple[Array, NDArray[np.int64]]:
    k = kernels()
    goff = np.zeros(edges.size, dtype=np.int64)
    k.grid(edges, dt, np.zeros(0), goff)
    tgrid = np.empty(int(goff[-1]))
    k.grid(edges, dt, tgrid, goff)
    return tgrid, goff


def _continuous_result(
    loop: Loop, options: SolveOptions, backend: str, pk: Packed, tgrid: Array, goff: Array,
    X: Array, nfev: int,
) -> SimulationResult:  # fmt: skip
    nc = len(loop.channels)
    out = np.empty((len(AUX), tgrid.size, nc))
    U = np.zeros((tgrid.size, 3))
    if pk.tabulated:
        kernels().outputs(tgrid, goff, X, pk.ix, pk.P, out, U)
    else:
        _signal_outputs(loop, pk, tgrid, goff, X, out, U)
    if not (np.all(np.isfinite(out)) and np.all(np.isfinite(X))):
        finite = np.all(np.isfinite(out), axis=(0, 2)) & np.all(np.isfinite(X), axis=1)
        bad = int(np.argmax(~finite))  # the first grid point with a state or signal not finite
        raise SimulationError("a signal of the run is not finite", float(tgrid[bad]))
    # out[i] is contiguous already: views, not copies. The result keeps all of out alive,
    # the 4 of its 16 rows it does not show included, which costs less than copying 12.
    sig = dict(zip(AUX, out, strict=True))
    return SimulationResult(
        t=tgrid, channels=loop.channels, q=np.ascontiguousarray(X[:, :nc]),
        q_dot=np.ascontiguousarray(X[:, nc : 2 * nc]), q_ddot=sig["q_ddot"], qd=sig["qd"],
        qd_dot=sig["qd_dot"], qd_ddot=sig["qd_ddot"], e=sig["e"], e_dot=sig["e_dot"],
        F=sig["F"], F_dot=sig["F_dot"], F_hat=sig["F_hat"], tau=sig["tau_plant"],
        u=U if loop.is_robot else None, Kp=sig["Kp"], Kd=sig["Kd"],
        z=np.ascontiguousarray(X[:, 2 * nc :]), loop=loop, options=options, backend=backend,
        breakpoints=tuple(float(b) for b in pk.edges[1:-1]), label=loop.label,
        n_evaluations=int(nfev),
    )  # fmt: skip


def _numba_continuous(loop: Loop, options: SolveOptions, pk: Packed) -> SimulationResult:
    TI, TB = tableau(options.method).packed()
    tgrid, goff = _grid(pk.edges, options.grid_step(loop.duration))
    X = np.zeros((tgrid.size, pk.x0.size))
    met = np.zeros(3 * len(loop.channels) + 1)
    info = np.zeros(I_SIZE)
    x = pk.x0.copy()
    kernels().continuous_run(
        x, pk.edges, pk.ix, pk.P, TI, TB, _tolerances(options, False), tgrid, goff, X, False,
        met, info,
    )  # fmt: skip
    if info[I_STATUS] != L.S_OK:
        raise status_error(int(info[I_STATUS]), float(info[I_T]), options)
    return _continuous_result(loop, options, "numba", pk, tgrid, goff, X, int(info[I_NFEV]))


def _scipy_continuous(loop: Loop, options: SolveOptions, pk: Packed) -> SimulationResult:
    from scipy.integrate import solve_ivp

    k = kernels()
    tgrid, goff = _grid(pk.edges, options.grid_step(loop.duration))
    n = pk.x0.size
    aux = np.zeros(len(AUX) * len(loop.channels) + 3)
    count = [0]
    python_signals = not pk.tabulated

    def rhs(t: float, x: Array, seg: int) -> Array:
        count[0] += 1
        if count[0] > options.max_evaluations:
            raise status_error(L.S_BUDGET, t, options)
        if not np.abs(x).max() < options.state_bound:
            raise status_error(L.S_DIVERGED, t, options)
        if python_signals:
            write_signals(loop, pk, seg, t, 0.5 * (pk.edges[seg] + pk.edges[seg + 1]))
        dx = np.empty(n)
        k.loop_rhs(t, np.ascontiguousarray(x), seg, pk.ix, pk.P, dx, aux, False)
        return dx

    X = np.zeros((tgrid.size, n))
    x = pk.x0.copy()
    for seg in range(pk.edges.size - 1):
        grid = tgrid[goff[seg] : goff[seg + 1]]
        sol = solve_ivp(
            rhs, (pk.edges[seg], pk.edges[seg + 1]), x, method=options.method, t_eval=grid,
            rtol=options.rtol, atol=options.atol_for(False), args=(seg,),
        )  # fmt: skip
        if sol.status != 0 or sol.y.shape[1] != grid.size:
            t_fail = float(sol.t[-1]) if sol.t.size else float(pk.edges[seg])
            raise SimulationError(f"solve_ivp ({options.method}) failed: {sol.message}", t_fail)
        X[goff[seg] : goff[seg + 1]] = sol.y.T
        x = sol.y[:, -1].copy()
    return _continuous_result(loop, options, "scipy", pk, tgrid, goff, X, count[0])


def _signal_outputs(loop: Loop, pk: Packed, tgrid: Array, goff: Array, X: Array, out: Array,
                    U: Array) -> None:  # fmt: skip
    """:func:`~omr_freq.sim.loop_kernels.outputs` for signals given as plain functions: the
    loop evaluated point by point with the signals' values written into the tables."""
    k = kernels()
    nc = len(loop.channels)
    aux = np.zeros(len(AUX) * nc + 3)
    dx = np.empty(X.shape[1])
    for seg in range(goff.size - 1):
        tp = 0.5 * (pk.edges[seg] + pk.edges[seg + 1])
        for g in range(goff[seg], goff[seg + 1]):
            write_signals(loop, pk, seg, float(tgrid[g]), tp)
            k.loop_rhs(float(tgrid[g]), X[g].copy(), seg, pk.ix, pk.P, dx, aux, True)
            out[:, g, :] = aux[: len(AUX) * nc].reshape(len(AUX), nc)
            U[g] = aux[len(AUX) * nc :]


def _control_continuous(loop: Loop, options: SolveOptions, pk: Packed) -> SimulationResult:
    import control as ct

    from omr_freq.sim.control import closed_loop

    if loop.is_arm and loop.disturbance is None:
        from omr_freq.sim.control_arm import arm_closed_loop

        sys = arm_closed_loop(loop)
    elif not loop.is_robot or loop.disturbance is not None or loop.friction.active:
        raise ParameterError(
            "backend='control' runs the robot or the arm loop without external disturbance or "
            "friction (the python-control blocks have no such inputs); use backend='numba' or "
            "'scipy'"
        )
    else:
        sys = closed_loop(loop.observer, loop.controller, loop.reference, robot=loop.plant)
    tgrid, goff = _grid(pk.edges, options.grid_step(loop.duration))
    X = np.zeros((tgrid.size, pk.x0.size))
    x = pk.x0.copy()
    for seg in range(pk.edges.size - 1):
        grid = tgrid[goff[seg] : goff[seg + 1]]
        resp = ct.input_output_response(
            sys, grid, 0.0, x, solve_ivp_method=options.method,
            solve_ivp_kwargs={"rtol": options.rtol, "atol": options.atol_for(False)},
        )  # fmt: skip
        X[goff[seg] : goff[seg + 1]] = resp.states.T
        x = resp.states[:, -1].copy()
    return _continuous_result(loop, options, "control", pk, tgrid, goff, X, 0)


def _numba_sampled(loop: Loop, options: SolveOptions, pk: Packed) -> SimulationResult:
    TI, TB = tableau(options.method).packed()
    arr = sampled_arrays(loop)
    ZS = np.zeros((loop.n_samples + 1, pk.z0.size))
    info = np.zeros(I_SIZE)
    kernels().sampled_run(
        pk.x0, pk.z0, pk.xf0, pk.edges, pk.ix, pk.P, TI, TB, _tolerances(options, True),
        pk.noise_q, pk.noise_v, arr["REC"], arr["UAPP"], arr["UCMD"], arr["SAT"], ZS, info,
    )  # fmt: skip
    if info[I_STATUS] != L.S_OK:
        raise status_error(int(info[I_STATUS]), float(info[I_T]), options)
    return sampled_result(loop, options, "numba", pk, arr, ZS, int(info[I_NFEV]))


def solve(
    loop: Loop, options: SolveOptions | None = None, *, backend: str = "numba"
) -> SimulationResult:
    """Simulate ``loop``.

    Parameters
    ----------
    loop
        What to simulate.
    options
        How (default :class:`SolveOptions`: DOP853, rtol 1e-9).
    backend
        ``"numba"`` (compiled, default), ``"scipy"`` (``solve_ivp`` on the same right-hand side)
        or ``"control"`` (python-control blocks; continuous robot loops).

    Returns
    -------
    SimulationResult

    Raises
    ------
    ParameterError
        A loop or option the backend cannot run (the message names the alternative).
    SimulationError
        Divergence, an exhausted budget or an integrator failure, with the time.
    """
    if not isinstance(loop, Loop):
        raise ParameterError(f"`loop` must be a Loop, got {loop!r}")
    options = SolveOptions() if options is None else options
    if not isinstance(options, SolveOptions):
        raise ParameterError(f"`options` must be a SolveOptions, got {options!r}")
    backend = check_choice("backend", backend, BACKENDS, ignore_case=True)
    if backend == "numba" and options.method not in METHODS:
        raise ParameterError(
            f"backend='numba' integrates with {', '.join(map(repr, METHODS))}, got `method` = "
            f"{options.method!r}; use backend='scipy' for solve_ivp's other methods"
        )
    if loop.sampling is not None and backend == "control":
        raise ParameterError(
            "backend='control' cannot run the sampled loop (python-control does not interconnect "
            "a continuous plant with a discrete observer); use backend='numba' or 'scipy'"
        )
    try:
        pk = pack_loop(loop)
    except ParameterError as exc:
        if backend != "scipy" or loop.sampling is not None or "cannot represent" not in str(exc):
            raise
        pk = pack_loop(loop, tabulate=False)  # plain functions: their values, time by time
    if loop.sampling is not None:
        if backend == "scipy":
            from omr_freq.sim.scipy_sampled import solve_sampled_scipy

            return solve_sampled_scipy(loop, options, pk)
        return _numba_sampled(loop, options, pk)
    return {"numba": _numba_continuous, "scipy": _scipy_continuous,
            "control": _control_continuous}[backend](loop, options, pk)  # fmt: skip
