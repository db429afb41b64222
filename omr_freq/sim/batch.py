"""Many runs of one loop for their grid-free metrics: what a campaign integrates.

A :class:`Batch` is one :class:`~omr_freq.sim.spec.Loop` packed once, and per run the blocks
that vary (the simulated robot, the initial state, the pieces of a held disturbance).
:func:`batch_metrics` integrates every run with the stepper of :mod:`omr_freq.sim.stepper` and
returns the indices of :func:`metric_names` (the grid-free int |e|, RMS, max |e| and peak
voltage of :mod:`omr_freq.sim.loop_kernels`; with ``estimation=True`` also max |F^ - F| and its
RMS, as :func:`omr_freq.analysis.metrics.estimation_indices` defines them), and for each run its
status, so a failed run is never silently dropped. Each run's numbers depend only on its own
inputs, never on the batch it was packed into.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from omr_freq import layout as L
from omr_freq.errors import ParameterError
from omr_freq.models.arm import ArmParams
from omr_freq.params import CHANNELS, PlantModel, RobotParams
from omr_freq.sim.codegen import kernels
from omr_freq.sim.loop_kernels import ESTIMATION_WIDTH, METRIC_WIDTH
from omr_freq.sim.pack import actuation_block, nominal_parts, pack, plant_block
from omr_freq.sim.spec import Loop, SolveOptions
from omr_freq.sim.stepper import I_NFEV, I_SIZE, I_STATUS, I_T
from omr_freq.sim.tableau import METHODS, tableau

__all__ = [
    "ESTIMATION_METRICS",
    "Batch",
    "BatchMetrics",
    "batch_metrics",
    "batch_of",
    "metric_names",
    "metrics_table",
]

Array = NDArray[np.float64]


#: The grid-free estimation metrics (e_f = F^ - F; units N, N m for theta): max |e_f| over the
#: run and sqrt(int e_f^2 dt / T), the names and definitions of
#: :func:`omr_freq.analysis.metrics.estimation_indices`.
ESTIMATION_METRICS: tuple[str, ...] = ("max_abs_estimation_error", "rms_estimation_error")


def metric_names(channels: tuple[str, ...], estimation: bool = False) -> tuple[str, ...]:
    """Names of the grid-free metrics of a run over ``channels``; with ``estimation`` (a
    one-channel loop only) also :data:`ESTIMATION_METRICS`."""
    names = [f"{k}_{c}" for c in channels for k in ("iae", "mae", "rms")]
    if tuple(channels) == CHANNELS:
        names += ["iae_xy", "mae_xy", "peak_voltage"]
    if estimation:
        if len(channels) != 1:
            raise ParameterError(
                f"the estimation metrics are those of a one-channel loop, got channels "
                f"{tuple(channels)}; pass `estimation=False`"
            )
        names += list(ESTIMATION_METRICS)
    return tuple(names)


def metrics_table(
    met: Array, channels: tuple[str, ...], duration: float, estimation: bool = False
) -> Array:
    """Rows of raw kernel metrics [int|e|, int e^2, max|e| per channel, peak |u|, and with
    ``estimation`` max|e_f|, int e_f^2] as the columns of :func:`metric_names`."""
    nc = len(channels)
    cols = []
    for j in range(nc):
        cols += [met[:, j], met[:, 2 * nc + j], np.sqrt(np.maximum(met[:, nc + j], 0.0) / duration)]
    if tuple(channels) == CHANNELS:
        cols += [met[:, 0] + met[:, 1], np.maximum(met[:, 6], met[:, 7]), met[:, 3 * nc]]
    if estimation:
        om = METRIC_WIDTH * nc + 1
        cols += [met[:, om], np.sqrt(np.maximum(met[:, om + nc], 0.0) / duration)]
    return np.column_stack(cols)


@dataclass(frozen=True, eq=False)
class Batch:
    """Runs of one loop: header ``ix`` and parameters ``P`` per run (rows), initial states."""

    loop: Loop
    ix: NDArray[np.int64]
    P: Array
    x0: Array
    edges: Array

    @property
    def runs(self) -> int:
        """Number of runs."""
        return self.x0.shape[0]


def batch_of(
    loop: Loop,
    plants: Sequence[RobotParams | PlantModel],
    q0: Array,
    q_dot0: Array,
    disturbance_pieces: Array | None = None,
) -> Batch:
    """The runs of ``loop`` with ``plants[r]``, ``q0[r]``, ``q_dot0[r]`` and, where given, the
    piece constants of the disturbance ``disturbance_pieces[r]`` (n_seg x n_ch).

    The observer and the controller keep the loop's nominal model: only the simulated robot and
    the initial state change from run to run.
    """
    if loop.sampling is not None:
        raise ParameterError("batch_metrics runs continuous loops; a sampled loop runs one by one")
    base = pack(loop)
    R = len(plants)
    nc = len(loop.channels)
    q0 = np.asarray(q0, dtype=float).reshape(R, nc)
    q_dot0 = np.asarray(q_dot0, dtype=float).reshape(R, nc)
    ix = np.repeat(base.ix[None, :], R, axis=0)
    P = np.repeat(base.P[None, :], R, axis=0)
    op, oa = int(base.ix[L.H_O_PLANT]), int(base.ix[L.H_O_ACT])
    od = int(base.ix[L.H_O_DIST])
    nominal = nominal_parts(loop) if loop.is_robot else None
    for r, plant in enumerate(plants):
        kinds = ArmParams if loop.is_arm else RobotParams | PlantModel
        if not isinstance(plant, kinds):
            raise ParameterError(
                f"`plants[{r}]` must be "
                + (
                    "an ArmParams (the arm's loop)"
                    if loop.is_arm
                    else "a RobotParams or a PlantModel"
                )
                + f", got {plant!r}"
            )
        block = plant_block(loop, plant)
        P[r, op : op + block.size] = block
        if loop.is_robot:
            act, mode = actuation_block(loop, plant, nominal)
            P[r, oa : oa + act.size] = act
            ix[r, L.H_ACT] = mode
    if disturbance_pieces is not None:
        pieces = np.asarray(disturbance_pieces, dtype=float).reshape(R, -1)
        start = od + nc * 5
        P[:, start : start + pieces.shape[1]] = pieces
    obs = loop.observer
    y0 = q0 if obs.measured_label == "q" else q_dot0
    z0 = obs.initial_state(y0) if R else np.zeros((0, 0))
    x0 = np.concatenate([q0, q_dot0, z0.reshape(R, -1)], axis=1) if R else np.zeros((0, 0))
    return Batch(loop=loop, ix=ix, P=P, x0=np.ascontiguousarray(x0), edges=base.edges)


@dataclass(frozen=True, eq=False)
class BatchMetrics:
    """Metrics of a batch: ``values[r, m]`` (NaN where run r failed), ``status[r]`` (a code of
    :data:`omr_freq.layout.STATUS`), ``t_fail[r]`` and the evaluations ``nfev[r]``."""

    names: tuple[str, ...]
    values: Array
    status: NDArray[np.int64]
    t_fail: Array
    nfev: NDArray[np.int64]


def batch_metrics(batch: Batch, options: SolveOptions, *, estimation: bool = False) -> BatchMetrics:
    """Integrate every run of ``batch`` for its grid-free metrics (numba backend); with
    ``estimation`` (one-channel loops) also :data:`ESTIMATION_METRICS`."""
    if options.method not in METHODS:
        raise ParameterError(
            f"campaigns integrate with {', '.join(map(repr, METHODS))}, got {options.method!r}"
        )
    loop = batch.loop
    TI, TB = tableau(options.method).packed()
    nc = len(loop.channels)
    R = batch.runs
    names = metric_names(loop.channels, estimation)
    width = (METRIC_WIDTH + (ESTIMATION_WIDTH if estimation else 0)) * nc + 1
    MET = np.zeros((R, width))
    INFO = np.zeros((R, I_SIZE))
    tol = np.array([options.rtol, options.atol_for(False), options.state_bound,
                    float(options.max_evaluations)])  # fmt: skip
    if R:
        kernels().continuous_batch(
            batch.x0.copy(), batch.edges, batch.ix, batch.P, TI, TB, tol, MET, INFO
        )
    status = INFO[:, I_STATUS].astype(np.int64)
    ok = status == L.S_OK
    values = np.full((R, len(names)), math.nan)
    if ok.any():
        values[ok] = metrics_table(MET[ok], loop.channels, loop.duration, estimation)
    t_fail = np.where(ok, math.nan, INFO[:, I_T])
    return BatchMetrics(names, values, status, t_fail, INFO[:, I_NFEV].astype(np.int64))
