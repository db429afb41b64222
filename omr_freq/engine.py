"""The compiled closed-loop engine: the loop of :mod:`omr_freq.simulate`, integrated by numba.

What runs is the same loop as :func:`omr_freq.simulate.simulate` and
:func:`~omr_freq.simulate.simulate_channel` (robot of Eq. 1 or one channel, observer, controller,
control law (8)-(11)), and nothing of it is written again here as formulas:

* the observer is the block-diagonal realization of :attr:`omr_freq.observers.Observer.matrices`
  (``symbolic.derive(name).realization_wo`` through :mod:`omr_freq.lti`), read per channel, its
  initial state from :meth:`~omr_freq.observers.Observer.initial_state`;
* the robot is read off :mod:`omr_freq.model`: M from ``RobotParams.M_diag``, C(theta') = C0 +
  theta' C1 from :func:`~omr_freq.model.coriolis_matrix` (affine in theta'), B(theta) and
  B(theta)^-1 as cos/sin/constant parts from :func:`~omr_freq.model.input_matrix` and
  :func:`~omr_freq.model.input_matrix_inv`;
* the NPD gains of Eq. (10) become (p0n, p1n, d0n, d1n, alpha, ln beta) from the
  :class:`~omr_freq.controllers.NPD` instance; the logistic is evaluated in its overflow-free form;
* the reference and the disturbances are tabulated per segment from the scenario's own objects
  (:mod:`omr_freq.scenarios`) and the table is checked against them, so a reference the table
  cannot represent is refused instead of approximated.

The tests hold the engine against :mod:`omr_freq.simulate` (solve_ivp), against the python-control
``interconnect`` of the same blocks (:func:`omr_freq.interconnect.closed_loop`) and against matrix
exponentials of the linear x-channel loops.

Integrators (``method``): DOP853 (Dormand-Prince 8(5,3), Hairer's error estimator and 7th-order
dense output; the tableau read from scipy's own coefficient file) and RK45 (Dormand-Prince 5(4)
with Shampine's 4th-order dense output, as solve_ivp's RK45), each with the step-size control of
scipy's ``solve_ivp`` (same initial step, same safety factors), so at equal tolerances the engine
and solve_ivp take the same steps. On this loop RK45 is the cheaper of the two at a given
accuracy: the robot's own velocity poles (about -25 and -30 1/s) keep both methods' steps short,
RK45 takes a step with 6 evaluations where DOP853 takes 12 (15 with dense output), and its error
estimate is the more faithful one in the start-up transient, so for the same worst-case error
over perturbed runs it needs fewer evaluations (see ``make bench`` and
:class:`omr_freq.montecarlo.Campaign`).

Segments: the union of the reference's and the disturbances' breakpoints splits [0, T] and each
segment is integrated with its own piece, restarted at the breakpoint (corners exact); outputs on
a fixed grid come from the dense output, each breakpoint twice (left and right limit), exactly as
in :mod:`omr_freq.simulate`.

Metrics without a grid (:meth:`Loop.metrics`, used by :mod:`omr_freq.montecarlo`): per accepted
step, the dense output gives int |e| (4-point Gauss-Legendre, split at the sign changes of e found
by root search), int e^2, max |e| (ends, Gauss nodes and the roots of e') and the peak wheel voltage
(ends and midpoint; per wheel, where the parabola through those three values peaks inside the step
near the running maximum, a golden-section search on that wheel's voltage).

A diverging run (state beyond ``state_bound`` or non-finite), a step-size underflow or an exhausted
evaluation budget raises :class:`~omr_freq.errors.SimulationError` with the time and the cause.

Numba compiles with ``cache=True``: the machine code lands in ``__pycache__`` beside this file and a
fresh process loads it from there (the first import on a machine compiles, about 10-20 s).
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError, SimulationError, check_choice, check_positive
from .model import coriolis_matrix, input_matrix, input_matrix_inv
from .params import CHANNELS, Channel, PlantModel, RobotParams

if TYPE_CHECKING:
    from .controllers import Controller
    from .observers import Observer
    from .scenarios import Scenario
    from .simulate import Reference, RobotDisturbance, Signal, SimulationResult

__all__ = [
    "ACTUATIONS",
    "METHODS",
    "EngineResult",
    "Loop",
    "PlantModel",
    "metric_names",
    "prepare",
    "prepare_channel",
    "prepare_scenario",
    "run",
    "simulate",
    "simulate_channel",
    "warmup",
]

Array = NDArray[np.float64]

#: ``"force"``: the commanded generalized force is applied exactly (B(theta) known), as in
#: :mod:`omr_freq.simulate`; ``"voltage"``: the controller sends u = B_nominal(theta)^-1 tau and
#: the robot turns it into B_true(theta) u (what a perturbed p2 or L0 means physically).
ACTUATIONS: tuple[str, ...] = ("force", "voltage")


# --- the DOP853 tableau, from scipy's own coefficient file -------------------------------------


def _load_dop853() -> object:
    # Loaded as a standalone file: `import scipy.integrate` costs about 0.5 s of cold start, the
    # coefficient module needs only numpy. Same numbers as solve_ivp's DOP853, by construction.
    spec = importlib.util.find_spec("scipy")
    if spec is None or not spec.submodule_search_locations:  # pragma: no cover
        raise ImportError("scipy is required for the DOP853 coefficients")
    path = (
        Path(next(iter(spec.submodule_search_locations))) / "integrate/_ivp/dop853_coefficients.py"
    )
    file_spec = importlib.util.spec_from_file_location("_omr_dop853_coefficients", path)
    module = importlib.util.module_from_spec(file_spec)  # type: ignore[arg-type]
    file_spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


_DOP = _load_dop853()
_NS = int(_DOP.N_STAGES)  # 12 stages, the 13th evaluation is f(t + h, y_new)
_NSE = int(_DOP.N_STAGES_EXTENDED)  # 16 with the three dense-output stages
_RK_A = np.ascontiguousarray(_DOP.A, dtype=np.float64)
_RK_B = np.ascontiguousarray(_DOP.B, dtype=np.float64)
_RK_C = np.ascontiguousarray(_DOP.C, dtype=np.float64)
_RK_E3 = np.ascontiguousarray(_DOP.E3, dtype=np.float64)
_RK_E5 = np.ascontiguousarray(_DOP.E5, dtype=np.float64)
_RK_D = np.ascontiguousarray(_DOP.D, dtype=np.float64)
_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0  # scipy's rk.py
_ERR_EXP = -1.0 / 8.0  # -1 / (error estimator order 7 + 1)
_GX, _GW = np.polynomial.legendre.leggauss(4)
_GX = 0.5 * (_GX + 1.0)  # nodes on [0, 1]
_GW = 0.5 * _GW
_GOLD = 0.5 * (math.sqrt(5.0) - 1.0)

# Kernels use numpy's error model (a division by zero gives inf/NaN, no exception branch on
# every division, 10-15 % faster); the integrator turns any non-finite value into a divergence.

# Status codes of the kernel.
_OK, _DIVERGED, _BUDGET, _UNDERFLOW = 0, 1, 2, 3

# Layout of the auxiliary vector (blocks of n_ch entries), then three wheel voltages.
_AUX = (
    "qd", "qd_dot", "qd_ddot", "e", "e_dot", "Kp", "Kd", "F_hat", "tau", "F", "q_ddot", "F_dot",
    "tau_obs",
)  # fmt: skip
_NAUX = len(_AUX)


# --- compiled kernels -------------------------------------------------------------------------
#
# The loop reaches the kernels as two flat arrays, ix (flags, sizes, offsets) and P (numbers):
# each numpy array a numba function touches costs an atomic reference-count pair per call, and
# with a tuple of 18 arrays that overhead was twice the arithmetic of the right-hand side.

_PARTS = (
    "ref", "dsm", "dpc", "A", "By", "Bt", "C", "D", "Mn", "Mt", "C0", "C1", "Bp", "Bo", "Bci",
    "ctrl", "ulim", "Tp", "To",
)  # fmt: skip
# ix: [nc, r, meas_q, robot, npd, direct, sat, shared, nseg, offsets of _PARTS in P...]
_I_NC, _I_R, _I_MEASQ, _I_ROBOT, _I_NPD, _I_DIRECT, _I_SAT, _I_SHARED, _I_NSEG = range(9)
_O = {name: 9 + i for i, name in enumerate(_PARTS)}
_O_REF, _O_DSM, _O_DPC, _O_A, _O_BY, _O_BT, _O_C, _O_D = (_O[k] for k in _PARTS[:8])
_O_MN, _O_MT, _O_C0, _O_C1, _O_BP, _O_BO, _O_BCI, _O_CTRL, _O_ULIM, _O_TP, _O_TO = (
    _O[k] for k in _PARTS[8:]
)
# Values of ix[_I_DIRECT]: how the commanded tau reaches the robot and the observer.
_GENERAL, _UNCHANGED, _CONSTANT = 0, 1, 2  # B_plant(theta) u, tau itself, T tau (T constant)


def _sparse_rows(A: Array) -> tuple[Array, Array, Array]:
    """CSR of the strictly lower tableau: the stage sums skip its many zeros."""
    ptr, col, val = [0], [], []
    for s in range(A.shape[0]):
        nz = [m for m in range(s) if A[s, m] != 0.0]
        col += nz
        val += [A[s, m] for m in nz]
        ptr.append(len(col))
    return np.array(ptr, dtype=np.int64), np.array(col, dtype=np.int64), np.array(val)


_A_PTR, _A_COL, _A_VAL = _sparse_rows(_RK_A)


# --- the Dormand-Prince 5(4) tableau (solve_ivp's RK45) ------------------------------------------
#
# Published constants (Dormand & Prince 1980; the dense output of Shampine 1986, as in Hairer,
# Norsett & Wanner, Solving ODEs I, Sec. II.6), written here as fractions: importing the scipy
# class that holds them costs the cold start 0.5 s. tests/test_engine.py checks every entry
# against scipy's RK45, bit for bit.


def _fractions(rows: list[list[tuple[int, int]]]) -> Array:
    return np.array([[a / b for a, b in row] for row in rows], dtype=np.float64)


_DP5_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
_DP5_A = _fractions([
    [(0, 1)] * 5,
    [(1, 5), (0, 1), (0, 1), (0, 1), (0, 1)],
    [(3, 40), (9, 40), (0, 1), (0, 1), (0, 1)],
    [(44, 45), (-56, 15), (32, 9), (0, 1), (0, 1)],
    [(19372, 6561), (-25360, 2187), (64448, 6561), (-212, 729), (0, 1)],
    [(9017, 3168), (-355, 33), (46732, 5247), (49, 176), (-5103, 18656)],
])  # fmt: skip
_DP5_B = _fractions([[(35, 384), (0, 1), (500, 1113), (125, 192), (-2187, 6784), (11, 84)]])[0]
# E = b(5th order) - b(4th order), over the 7 stages (the 7th is f(t + h, y_new): FSAL).
_DP5_E = _fractions([[(-71, 57600), (0, 1), (71, 16695), (-71, 1920), (17253, 339200),
                      (-22, 525), (1, 40)]])[0]  # fmt: skip
# Dense output y(t + th h) = y + h sum_k th^k (K^T P)[:, k-1], k = 1..4.
_DP5_P = _fractions([
    [(1, 1), (-8048581381, 2820520608), (8663915743, 2820520608),
     (-12715105075, 11282082432)],
    [(0, 1)] * 4,
    [(0, 1), (131558114200, 32700410799), (-68118460800, 10900136933),
     (87487479700, 32700410799)],
    [(0, 1), (-1754552775, 470086768), (14199869525, 1410260304),
     (-10690763975, 1880347072)],
    [(0, 1), (127303824393, 49829197408), (-318862633887, 49829197408),
     (701980252875, 199316789632)],
    [(0, 1), (-282668133, 205662961), (2019193451, 616988883), (-1453857185, 822651844)],
    [(0, 1), (40617522, 29380423), (-110615467, 29380423), (69997945, 29380423)],
])  # fmt: skip
_DP5_A_PTR, _DP5_A_COL, _DP5_A_VAL = _sparse_rows(_DP5_A)


def _dp5_dense_rows(P: Array) -> Array:
    """The quartic th a1 + th^2 a2 + th^3 a3 + th^4 a4 (a_k = h K^T P[:, k-1]) in the nested form
    of :func:`_dense1`: th (F0 + (1 - th) (F1 + th (F2 + (1 - th) F3))), F0 = y_new - y. Rows:
    the stage weights of F1, F2, F3 (F1 = -(a2 + a3 + a4), F2 = -(a3 + 2 a4), F3 = a4)."""
    return np.ascontiguousarray(
        np.stack([-(P[:, 1] + P[:, 2] + P[:, 3]), -(P[:, 2] + 2.0 * P[:, 3]), P[:, 3]])
    )


_DP5_D = _dp5_dense_rows(_DP5_P)

#: Integration methods of the engine, by solve_ivp's names; codes as the kernels see them.
METHODS: tuple[str, ...] = ("DOP853", "RK45")
_M_DOP853, _M_RK45 = 0, 1


@nb.njit(cache=True, error_model="numpy")
def _expit(x: float) -> float:
    """1 / (1 + exp(-x)) without overflow for any finite x."""
    if x >= 0.0:
        return 1.0 / (1.0 + math.exp(-x))
    z = math.exp(x)
    return z / (1.0 + z)


@nb.njit(cache=True, error_model="numpy")
def _reference(ix, P, k, j, t):
    """qd, qd', qd'' of channel j at t in segment k: a + b (t - t_k) + c cos wt + s sin wt."""
    o = ix[_O_REF] + (k * ix[_I_NC] + j) * 6
    b = P[o + 1]
    c = P[o + 3]
    s = P[o + 4]
    qd = P[o] + b * (t - P[o + 2])
    if c == 0.0 and s == 0.0:
        return qd, b, 0.0
    w = P[o + 5]
    cw = math.cos(w * t)
    sw = math.sin(w * t)
    return qd + c * cw + s * sw, b + w * (s * cw - c * sw), -w * w * (c * cw + s * sw)


@nb.njit(cache=True, error_model="numpy")
def _eval(t, x, k, ix, P, dx, aux, want_aux):
    """Closed-loop right-hand side at (t, x) in segment k into dx; outputs into aux if asked.

    The body is inlined with the channel count and the observer order as constants for the
    robot loops (TESO: r = 3, RESO/SESO: r = 2), so its small loops unroll; any other shape runs
    the same body with run-time sizes.
    """
    nc = ix[_I_NC]
    r = ix[_I_R]
    if nc == 3 and r == 2:
        _eval_body(t, x, k, ix, P, dx, aux, want_aux, 3, 2)
    elif nc == 3 and r == 3:
        _eval_body(t, x, k, ix, P, dx, aux, want_aux, 3, 3)
    else:
        _eval_body(t, x, k, ix, P, dx, aux, want_aux, nc, r)


@nb.njit(cache=True, inline="always", error_model="numpy")
def _eval_body(t, x, k, ix, P, dx, aux, want_aux, nc, r):
    """The right-hand side of :func:`_eval` (written out in one body: a call to a helper taking
    arrays is not inlined by LLVM here and cost more than the arithmetic)."""
    meas_q = ix[_I_MEASQ]
    robot = ix[_I_ROBOT]
    direct = ix[_I_DIRECT]
    oc = ix[_O_CTRL]
    o_ref, o_d, o_c, o_mn, o_dsm, o_dpc = (
        ix[_O_REF], ix[_O_D], ix[_O_C], ix[_O_MN], ix[_O_DSM], ix[_O_DPC]
    )  # fmt: skip
    o_c0, o_c1, o_mt, o_a, o_by, o_bt = (
        ix[_O_C0], ix[_O_C1], ix[_O_MT], ix[_O_A], ix[_O_BY], ix[_O_BT]
    )  # fmt: skip
    npd = ix[_I_NPD]
    shared = ix[_I_SHARED]
    u0 = _NAUX * nc
    w_prev = math.nan
    cw = 1.0
    sw = 0.0
    # Controller: reference, error, F^, gains (Eq. 10) and the commanded tau (Eqs. 8-9).
    for j in range(nc):
        o = o_ref + (k * nc + j) * 6
        b = P[o + 1]
        c = P[o + 3]
        s = P[o + 4]
        qd = P[o] + b * (t - P[o + 2])
        qdd = b
        qddd = 0.0
        if c != 0.0 or s != 0.0:
            w = P[o + 5]
            if w != w_prev:  # x and y of the circle share cos/sin
                cw = math.cos(w * t)
                sw = math.sin(w * t)
                w_prev = w
            qd += c * cw + s * sw
            qdd += w * (s * cw - c * sw)
            qddd = -w * w * (c * cw + s * sw)
        e = x[j] - qd
        ed = x[nc + j] - qdd
        y = x[j] if meas_q else x[nc + j]
        base = 2 * nc + j * r
        fh = P[o_d + j] * y
        ocj = o_c + j * r
        for i in range(r):
            fh += P[ocj + i] * x[base + i]
        if npd:
            ww = e * ed
            gp = _expit(P[oc + 4] * ww - P[oc + 6])
            gd = gp if shared else _expit(P[oc + 5] * ww - P[oc + 7])
            kp = P[oc] + P[oc + 1] * gp
            kd = P[oc + 2] + P[oc + 3] * gd
        else:
            kp = P[oc]
            kd = P[oc + 2]
        tau_c = P[o_mn + j] * (qddd - kp * e - kd * ed) + fh
        aux[u0 + 3 + j] = tau_c
        aux[8 * nc + j] = tau_c  # applied
        aux[12 * nc + j] = tau_c  # told to the observer
        if want_aux:
            aux[j] = qd
            aux[nc + j] = qdd
            aux[2 * nc + j] = qddd
            aux[3 * nc + j] = e
            aux[4 * nc + j] = ed
            aux[5 * nc + j] = kp
            aux[6 * nc + j] = kd
            aux[7 * nc + j] = fh
    if robot and (want_aux or direct == _GENERAL):
        # u = B_ctrl(theta)^-1 tau (clipped), tau_plant = B_plant u, tau_obs = B_obs u.
        th = x[2]
        ct = math.cos(th)
        st = math.sin(th)
        ob = ix[_O_BCI]
        lim = P[ix[_O_ULIM]]
        for i in range(3):
            ui = 0.0
            for j in range(3):
                q = i * 3 + j
                ui += (ct * P[ob + q] + st * P[ob + 9 + q] + P[ob + 18 + q]) * aux[u0 + 3 + j]
            if ix[_I_SAT]:
                ui = min(max(ui, -lim), lim)
            aux[u0 + i] = ui
        if direct == _GENERAL:
            op = ix[_O_BP]
            oo = ix[_O_BO]
            for i in range(3):
                tp = 0.0
                to = 0.0
                for j in range(3):
                    uj = aux[u0 + j]
                    q = i * 3 + j
                    tp += (ct * P[op + q] + st * P[op + 9 + q] + P[op + 18 + q]) * uj
                    to += (ct * P[oo + q] + st * P[oo + 9 + q] + P[oo + 18 + q]) * uj
                aux[8 * nc + i] = tp
                aux[12 * nc + i] = to
    if robot and direct == _CONSTANT:
        # B_plant(theta) B_ctrl(theta)^-1 and B_obs(theta) B_ctrl(theta)^-1 do not depend on
        # theta (no saturation between them): tau_plant = Tp tau, tau_obs = To tau, no cos/sin.
        op = ix[_O_TP]
        oo = ix[_O_TO]
        t0 = aux[u0 + 3]
        t1 = aux[u0 + 4]
        t2 = aux[u0 + 5]
        for i in range(3):
            aux[8 * nc + i] = P[op + 3 * i] * t0 + P[op + 3 * i + 1] * t1 + P[op + 3 * i + 2] * t2
            aux[12 * nc + i] = P[oo + 3 * i] * t0 + P[oo + 3 * i + 1] * t1 + P[oo + 3 * i + 2] * t2
    # Plant M q'' + F = tau, F = C(theta') q' + d (robot) or c q' + d; then the observer.
    for j in range(nc):
        o = o_dsm + 5 * j
        F = P[o] + P[o + 1] * t + P[o_dpc + k * nc + j]
        if P[o + 2] != 0.0:
            F += P[o + 2] * math.sin(P[o + 3] * t + P[o + 4])
        o0 = o_c0 + j * nc
        for i in range(nc):
            F += P[o0 + i] * x[nc + i]
        if robot:  # C(theta') = C0 + theta' C1
            o1 = o_c1 + j * nc
            cv = 0.0
            for i in range(nc):
                cv += P[o1 + i] * x[nc + i]
            F += x[nc + 2] * cv
        acc = (aux[8 * nc + j] - F) / P[o_mt + j]
        dx[j] = x[nc + j]
        dx[nc + j] = acc
        y = x[j] if meas_q else x[nc + j]
        tj = aux[12 * nc + j]
        base = 2 * nc + j * r
        oa = o_a + j * r * r
        oby = o_by + j * r
        obt = o_bt + j * r
        for i in range(r):
            dz = P[oby + i] * y + P[obt + i] * tj
            for m in range(r):
                dz += P[oa + i * r + m] * x[base + m]
            dx[base + i] = dz
        if want_aux:
            aux[9 * nc + j] = F
            aux[10 * nc + j] = acc
    if want_aux:
        # F' = C(theta') q'' + theta'' C1 q' + d'.
        for j in range(nc):
            o = ix[_O_DSM] + 5 * j
            fd = P[o + 1]
            if P[o + 2] != 0.0:
                fd += P[o + 2] * P[o + 3] * math.cos(P[o + 3] * t + P[o + 4])
            o0 = ix[_O_C0] + j * nc
            for i in range(nc):
                fd += P[o0 + i] * aux[10 * nc + i]
            if robot:
                o1 = ix[_O_C1] + j * nc
                ca = 0.0
                cv = 0.0
                for i in range(nc):
                    ca += P[o1 + i] * aux[10 * nc + i]
                    cv += P[o1 + i] * x[nc + i]
                fd += x[nc + 2] * ca + aux[10 * nc + 2] * cv
            aux[11 * nc + j] = fd


@nb.njit(cache=True, error_model="numpy")
def _dense1(Fd, y_old, th, i):
    """Component i of scipy's DOP853 dense output at theta = (t - t_old) / h."""
    t1 = 1.0 - th
    y = Fd[6, i] * th
    y = (y + Fd[5, i]) * t1
    y = (y + Fd[4, i]) * th
    y = (y + Fd[3, i]) * t1
    y = (y + Fd[2, i]) * th
    y = (y + Fd[1, i]) * t1
    y = (y + Fd[0, i]) * th
    return y + y_old[i]


@nb.njit(cache=True, error_model="numpy")
def _err(th, which, j, t0, h, y_old, Fd, ix, P, k):
    """e_j (which = 0) or e_j' (which = 1) at theta inside the step, from the dense output."""
    qd, qdd, _ = _reference(ix, P, k, j, t0 + th * h)
    if which == 0:
        return _dense1(Fd, y_old, th, j) - qd
    return _dense1(Fd, y_old, th, ix[_I_NC] + j) - qdd


@nb.njit(cache=True, error_model="numpy")
def _root(a, b, ga, gb, which, j, t0, h, y_old, Fd, ix, P, k):
    """A sign change of e_j or e_j' in [a, b] (Illinois regula falsi)."""
    side = 0
    for _ in range(100):
        if b - a < 1e-13:
            break
        c = (a * gb - b * ga) / (gb - ga)
        if not (a < c < b):
            c = 0.5 * (a + b)
        gc = _err(c, which, j, t0, h, y_old, Fd, ix, P, k)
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


@nb.njit(cache=True, error_model="numpy")
def _uwheel(th, i, sign, t0, h, y_old, Fd, k, ix, P, wk):
    """sign * u_i at theta inside the step (what the golden-section search maximizes)."""
    _umax(th, t0, h, y_old, Fd, k, ix, P, wk)
    return sign * wk[2, _NAUX * ix[_I_NC] + i]


@nb.njit(cache=True, error_model="numpy")
def _umax(th, t0, h, y_old, Fd, k, ix, P, wk):
    """max_i |u_i| at theta inside the step (wk rows: state, derivative, aux scratch)."""
    ybuf = wk[0]
    aux = wk[2]
    for i in range(y_old.shape[0]):
        ybuf[i] = _dense1(Fd, y_old, th, i)
    _eval(t0 + th * h, ybuf, k, ix, P, wk[1], aux, True)
    u0 = _NAUX * ix[_I_NC]
    return max(abs(aux[u0]), abs(aux[u0 + 1]), abs(aux[u0 + 2]))


@nb.njit(cache=True, error_model="numpy")
def _step_metrics(t0, h, y_old, Fd, k, ix, P, met, ev, ed, uv, wk):
    """Add one accepted step to met = [int|e|, int e^2, max|e| (n_ch each), peak |u|].

    ev, ed: (6, n_ch), rows 0 and 5 hold e and e' at the step's ends; rows 1-4 are filled here
    at the Gauss nodes. uv: (2, 3), the wheel voltages at the step's ends.
    """
    nc = ix[_I_NC]
    pts = wk[3]
    pts[0] = 0.0
    pts[5] = 1.0
    o_ref = ix[_O_REF]
    for i in range(4):
        th = _GX[i]
        pts[i + 1] = th
        t = t0 + th * h
        w_prev = math.nan
        cw = 1.0
        sw = 0.0
        for j in range(nc):
            # _reference, with the cos/sin shared by channels of one frequency (x, y of a circle)
            o = o_ref + (k * nc + j) * 6
            b = P[o + 1]
            c = P[o + 3]
            s = P[o + 4]
            qd = P[o] + b * (t - P[o + 2])
            qdd = b
            if c != 0.0 or s != 0.0:
                w = P[o + 5]
                if w != w_prev:
                    cw = math.cos(w * t)
                    sw = math.sin(w * t)
                    w_prev = w
                qd = qd + c * cw + s * sw
                qdd = b + w * (s * cw - c * sw)
            ev[i + 1, j] = _dense1(Fd, y_old, th, j) - qd
            ed[i + 1, j] = _dense1(Fd, y_old, th, nc + j) - qdd
    for j in range(nc):
        acc2 = 0.0
        acc1 = 0.0
        change = False
        mx = max(abs(ev[0, j]), abs(ev[5, j]))
        for i in range(4):
            g = ev[i + 1, j]
            acc2 += _GW[i] * g * g
            acc1 += _GW[i] * abs(g)
            mx = max(mx, abs(g))
        for i in range(5):
            if ev[i, j] * ev[i + 1, j] < 0.0:
                change = True
        met[nc + j] += h * acc2  # int e^2: smooth, Gauss on the whole step
        if not change:
            met[j] += h * acc1
        else:
            # int |e|: Gauss between the zero crossings of e.
            lo = 0.0
            for i in range(6):
                if i < 5 and ev[i, j] * ev[i + 1, j] < 0.0:
                    hi = _root(pts[i], pts[i + 1], ev[i, j], ev[i + 1, j], 0, j, t0, h, y_old,
                               Fd, ix, P, k)  # fmt: skip
                elif i == 5:
                    hi = 1.0
                else:
                    continue
                width = hi - lo
                part = 0.0
                for m in range(4):
                    g = _err(lo + width * _GX[m], 0, j, t0, h, y_old, Fd, ix, P, k)
                    part += _GW[m] * abs(g)
                met[j] += h * width * part
                lo = hi
        # max |e|: also at the extrema, where e' changes sign.
        for i in range(5):
            if ed[i, j] * ed[i + 1, j] < 0.0:
                th = _root(pts[i], pts[i + 1], ed[i, j], ed[i + 1, j], 1, j, t0, h, y_old, Fd, ix,
                           P, k)  # fmt: skip
                mx = max(mx, abs(_err(th, 0, j, t0, h, y_old, Fd, ix, P, k)))
        met[2 * nc + j] = max(met[2 * nc + j], mx)
    if ix[_I_ROBOT]:
        running = met[3 * nc]
        best = max(abs(uv[0, 0]), abs(uv[0, 1]), abs(uv[0, 2]), abs(uv[1, 0]), abs(uv[1, 1]),
                   abs(uv[1, 2]))  # fmt: skip
        # A step whose ends stay below 90 % of the running peak is not searched inside: the error
        # control keeps the state smooth over a step, a 10 % interior bulge of |u| would not pass.
        if best >= 0.9 * running:
            best = max(best, _umax(0.5, t0, h, y_old, Fd, k, ix, P, wk))
            u_mid = wk[4]
            for i in range(3):
                u_mid[i] = wk[2, _NAUX * nc + i]
            for i in range(3):
                # Per wheel (u_i is smooth, max_i |u_i| is not): the parabola through the ends
                # and the midpoint; where its vertex lies within half a step of this one (a fit
                # over a long step can put a peak just inside it just outside) and comes within
                # 1 % of the peak so far, a golden-section search of sign * u_i over the step
                # finds the extremum.
                a = uv[0, i]
                m = u_mid[i]
                b = uv[1, i]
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
                lo = 0.0
                hi = 1.0
                c = hi - _GOLD * (hi - lo)
                d = lo + _GOLD * (hi - lo)
                fc = _uwheel(c, i, sg, t0, h, y_old, Fd, k, ix, P, wk)
                fd = _uwheel(d, i, sg, t0, h, y_old, Fd, k, ix, P, wk)
                for _ in range(40):
                    if hi - lo < 1e-7:
                        break
                    if fc > fd:
                        hi, d, fd = d, c, fc
                        c = hi - _GOLD * (hi - lo)
                        fc = _uwheel(c, i, sg, t0, h, y_old, Fd, k, ix, P, wk)
                    else:
                        lo, c, fc = c, d, fd
                        d = lo + _GOLD * (hi - lo)
                        fd = _uwheel(d, i, sg, t0, h, y_old, Fd, k, ix, P, wk)
                best = max(best, fc, fd)
        met[3 * nc] = max(running, best)


@nb.njit(cache=True, error_model="numpy")
def _stage(s, h, y, K, ys, a_ptr, a_col, a_val):
    """ys = y + h sum_m A[s, m] K[m] over the non-zero coefficients (A in CSR rows)."""
    n = y.shape[0]
    for i in range(n):
        ys[i] = y[i]
    for p in range(a_ptr[s], a_ptr[s + 1]):
        a = h * a_val[p]
        m = a_col[p]
        for i in range(n):
            ys[i] += a * K[m, i]


@nb.njit(cache=True, error_model="numpy")
def _integrate(
    x0, edges, ix, P, tgrid, goff, rtol, atol, bound, max_evals, want_metrics, X, met, info,
    method,
):  # fmt: skip
    """Integrate segment by segment; dense output on the grid, metrics on request.

    method: _M_DOP853 or _M_RK45. info = [status, t (failure), evaluations, accepted steps,
    rejected steps]; x0 is overwritten with the final state.
    """
    if method == _M_RK45:
        a_ptr, a_col, a_val, rk_c, rk_b = _DP5_A_PTR, _DP5_A_COL, _DP5_A_VAL, _DP5_C, _DP5_B
        ns = 6
        nse = 7  # the dense output needs no extra stage
        err_exp = -1.0 / 5.0  # -1 / (error estimator order 4 + 1)
    else:
        a_ptr, a_col, a_val, rk_c, rk_b = _A_PTR, _A_COL, _A_VAL, _RK_C, _RK_B
        ns = _NS
        nse = _NSE
        err_exp = _ERR_EXP
    n = x0.shape[0]
    nc = ix[_I_NC]
    robot = ix[_I_ROBOT]
    nseg = edges.shape[0] - 1
    naux = _NAUX * nc + 6
    u0 = _NAUX * nc
    K = np.empty((_NSE, n))
    y = x0.copy()
    y_new = np.empty(n)
    ys = np.empty(n)
    dxb = np.empty(n)
    err5 = np.empty(n)
    err3 = np.empty(n)
    Fd = np.zeros((7, n))  # RK45 leaves rows 4-6 at zero: its dense output is a quartic
    aux = np.zeros(naux)
    wk = np.zeros((5, max(n, naux)))  # scratch rows: state, derivative, aux, nodes, u_mid
    ev = np.empty((6, nc))
    ed = np.empty((6, nc))
    uv = np.zeros((2, 3))  # wheel voltages at the step's start and end (metrics of a robot)
    nfev = 0
    n_acc = 0
    n_rej = 0
    for i in range(3 * nc + 1):
        met[i] = 0.0
    for kk in range(nseg):
        a = edges[kk]
        b = edges[kk + 1]
        t = a
        g = goff[kk]
        g_end = goff[kk + 1]
        if g < g_end:
            for i in range(n):
                X[g, i] = y[i]
            g += 1
        _eval(t, y, kk, ix, P, dxb, aux, want_metrics)
        for i in range(n):
            K[0, i] = dxb[i]
        nfev += 1
        if want_metrics:
            for j in range(nc):
                ev[0, j] = aux[3 * nc + j]
                ed[0, j] = aux[4 * nc + j]
                met[2 * nc + j] = max(met[2 * nc + j], abs(ev[0, j]))
            if robot:
                for i in range(3):
                    uv[0, i] = aux[u0 + i]
                met[3 * nc] = max(met[3 * nc], abs(aux[u0]), abs(aux[u0 + 1]), abs(aux[u0 + 2]))
        # Initial step: scipy's select_initial_step (error estimator order 7 or 4: -err_exp).
        d0 = 0.0
        d1 = 0.0
        for i in range(n):
            sc = atol + abs(y[i]) * rtol
            d0 += (y[i] / sc) ** 2
            d1 += (K[0, i] / sc) ** 2
        d0 = math.sqrt(d0 / n)
        d1 = math.sqrt(d1 / n)
        h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
        h0 = min(h0, b - a)
        for i in range(n):
            ys[i] = y[i] + h0 * K[0, i]
        _eval(t + h0, ys, kk, ix, P, dxb, aux, False)
        nfev += 1
        d2 = 0.0
        for i in range(n):
            sc = atol + abs(y[i]) * rtol
            d2 += ((dxb[i] - K[0, i]) / sc) ** 2
        d2 = math.sqrt(d2 / n) / h0
        if d1 <= 1e-15 and d2 <= 1e-15:
            h1 = max(1e-6, h0 * 1e-3)
        else:
            h1 = (0.01 / max(d1, d2)) ** (-err_exp)
        h_abs = min(100.0 * h0, h1, b - a)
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
                    info[0] = _UNDERFLOW
                    info[1] = t
                    info[2] = nfev
                    return
                t_new = t + h_abs
                if t_new > b:
                    t_new = b
                h = t_new - t
                h_abs = abs(h)
                for s in range(1, ns):
                    _stage(s, h, y, K, ys, a_ptr, a_col, a_val)
                    _eval(t + rk_c[s] * h, ys, kk, ix, P, dxb, aux, False)
                    for i in range(n):
                        K[s, i] = dxb[i]
                for i in range(n):
                    y_new[i] = y[i]
                for m in range(ns):
                    bm = h * rk_b[m]
                    if bm != 0.0:
                        for i in range(n):
                            y_new[i] += bm * K[m, i]
                _eval(t_new, y_new, kk, ix, P, dxb, aux, want_metrics)
                for i in range(n):
                    K[ns, i] = dxb[i]
                nfev += ns
                for i in range(n):
                    err5[i] = 0.0
                    err3[i] = 0.0
                if method == _M_RK45:
                    # scipy's RK45: h * rms of the embedded 4th-order difference.
                    for m in range(ns + 1):
                        c5 = _DP5_E[m]
                        for i in range(n):
                            err5[i] += c5 * K[m, i]
                    e5 = 0.0
                    for i in range(n):
                        sc = atol + max(abs(y[i]), abs(y_new[i])) * rtol
                        e5 += (err5[i] / sc) ** 2
                    err = h_abs * math.sqrt(e5 / n)
                else:
                    for m in range(ns + 1):  # row-wise: contiguous, vectorizable
                        c5 = _RK_E5[m]
                        c3 = _RK_E3[m]
                        for i in range(n):
                            err5[i] += c5 * K[m, i]
                            err3[i] += c3 * K[m, i]
                    e5 = 0.0
                    e3 = 0.0
                    for i in range(n):
                        sc = atol + max(abs(y[i]), abs(y_new[i])) * rtol
                        e5 += (err5[i] / sc) ** 2
                        e3 += (err3[i] / sc) ** 2
                    if e5 == 0.0 and e3 == 0.0:
                        err = 0.0
                    else:
                        err = h_abs * e5 / math.sqrt((e5 + 0.01 * e3) * n)
                if not math.isfinite(err):
                    info[0] = _DIVERGED
                    info[1] = t
                    info[2] = nfev
                    return
                if err < 1.0:
                    if err == 0.0:
                        factor = _MAX_FACTOR
                    else:
                        factor = min(_MAX_FACTOR, _SAFETY * err**err_exp)
                    if rejected:
                        factor = min(1.0, factor)
                    h_abs *= factor
                    accepted = True
                else:
                    h_abs *= max(_MIN_FACTOR, _SAFETY * err**err_exp)
                    rejected = True
                    n_rej += 1
                if nfev > max_evals:
                    info[0] = _BUDGET
                    info[1] = t
                    info[2] = nfev
                    return
            n_acc += 1
            worst = 0.0
            for i in range(n):
                worst = max(worst, abs(y_new[i]))
            if not worst < bound:  # also catches NaN
                info[0] = _DIVERGED
                info[1] = t_new
                info[2] = nfev
                return
            if want_metrics:
                for j in range(nc):
                    ev[5, j] = aux[3 * nc + j]
                    ed[5, j] = aux[4 * nc + j]
                if robot:
                    for i in range(3):
                        uv[1, i] = aux[u0 + i]
            if want_metrics or (g < g_end and tgrid[g] <= t_new):
                # The two dense-output blocks stay written out: with the tableaus as global
                # constants numba folds their zeros and trip counts (a shared helper taking
                # them as arguments measured 3 % slower per run).
                if method == _M_RK45:
                    for i in range(n):
                        Fd[0, i] = y_new[i] - y[i]
                    for m in range(3):
                        for i in range(n):
                            Fd[1 + m, i] = 0.0
                        for s in range(nse):
                            dm = h * _DP5_D[m, s]
                            if dm != 0.0:
                                for i in range(n):
                                    Fd[1 + m, i] += dm * K[s, i]
                else:
                    for s in range(ns + 1, nse):
                        _stage(s, h, y, K, ys, a_ptr, a_col, a_val)
                        _eval(t + _RK_C[s] * h, ys, kk, ix, P, dxb, aux, False)
                        for i in range(n):
                            K[s, i] = dxb[i]
                    nfev += nse - ns - 1
                    for i in range(n):
                        dy = y_new[i] - y[i]
                        Fd[0, i] = dy
                        Fd[1, i] = h * K[0, i] - dy
                        Fd[2, i] = 2.0 * dy - h * (K[ns, i] + K[0, i])
                    for m in range(4):
                        for i in range(n):
                            Fd[3 + m, i] = 0.0
                        for s in range(nse):
                            dm = h * _RK_D[m, s]
                            if dm != 0.0:
                                for i in range(n):
                                    Fd[3 + m, i] += dm * K[s, i]
                while g < g_end and tgrid[g] <= t_new:
                    th = (tgrid[g] - t) / h
                    for i in range(n):
                        X[g, i] = _dense1(Fd, y, th, i)
                    g += 1
                if want_metrics:
                    _step_metrics(t, h, y, Fd, kk, ix, P, met, ev, ed, uv, wk)
                    for j in range(nc):
                        ev[0, j] = ev[5, j]
                        ed[0, j] = ed[5, j]
                    for i in range(3):
                        uv[0, i] = uv[1, i]
            t = t_new
            for i in range(n):
                y[i] = y_new[i]
                K[0, i] = K[ns, i]
    info[0] = _OK
    info[1] = edges[nseg]
    info[2] = nfev
    info[3] = n_acc
    info[4] = n_rej
    for i in range(n):
        x0[i] = y[i]


@nb.njit(cache=True, error_model="numpy")
def _integrate_batch(X0, edges, IX, PP, rtol, atol, bound, max_evals, MET, INFO, method):
    """:func:`_integrate` with metrics for many runs in one call: run r starts from X0[r] with
    the arrays IX[r], PP[r] and leaves its metrics in MET[r], its info in INFO[r]."""
    tgrid = np.zeros(0)
    goff = np.zeros(edges.shape[0], dtype=np.int64)
    X = np.zeros((0, X0.shape[1]))
    for r in range(X0.shape[0]):
        _integrate(
            X0[r], edges, IX[r], PP[r], tgrid, goff, rtol, atol, bound, max_evals, True, X,
            MET[r], INFO[r], method,
        )  # fmt: skip


@nb.njit(cache=True, error_model="numpy")
def _outputs(tgrid, goff, X, ix, P, out, U):
    """Every output at every grid point, with the formulas of its segment.

    out[b, g, j] is block b of the aux layout (_AUX) for channel j; U[g] the wheel voltages.
    """
    n = X.shape[1]
    nc = ix[_I_NC]
    x = np.empty(n)
    dx = np.empty(n)
    aux = np.zeros(_NAUX * nc + 6)
    for kk in range(goff.shape[0] - 1):
        for g in range(goff[kk], goff[kk + 1]):
            for i in range(n):
                x[i] = X[g, i]
            _eval(tgrid[g], x, kk, ix, P, dx, aux, True)
            for bb in range(_NAUX):
                for j in range(nc):
                    out[bb, g, j] = aux[bb * nc + j]
            for i in range(3):
                U[g, i] = aux[_NAUX * nc + i]


@nb.njit(cache=True, error_model="numpy")
def _grid(edges, dt, tgrid, goff):
    """simulate.py's grid: per segment numpy.linspace(a, b, n + 1), n = ceil((b - a)/dt - 1e-9),
    with linspace's own arithmetic (i * step + a, last point b), so the times agree bit for bit.
    Call with tgrid of length 0 to get the size in goff[-1] only."""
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


def _flatten(parts: dict[str, Array], flags: Array) -> tuple[Array, Array]:
    """(ix, P) from the named parts: flags, then the offset of each part in P."""
    sizes = [parts[name].size for name in _PARTS]
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    ix = np.concatenate([flags.astype(np.int64), offsets])
    P = np.concatenate([np.asarray(parts[name], dtype=np.float64).ravel() for name in _PARTS])
    return ix, P


# --- plant and tables ---------------------------------------------------------------------------


def _as_plant(p: RobotParams | PlantModel) -> PlantModel:
    if isinstance(p, PlantModel):
        return p
    if isinstance(p, RobotParams):
        return PlantModel.from_robot(p)
    raise ParameterError(f"`robot` must be a RobotParams or a PlantModel, got {p!r}")


def _affine_in_angle(fn, p: PlantModel) -> Array:
    """[Mc, Ms, M0] with fn(p, theta) = cos(theta) Mc + sin(theta) Ms + M0 (read off model.py)."""
    f0, fpi, fhalf = fn(p, 0.0), fn(p, math.pi), fn(p, math.pi / 2)
    m0 = 0.5 * (f0 + fpi)
    return np.ascontiguousarray(np.stack([0.5 * (f0 - fpi), fhalf - m0, m0]))


_NO_B = np.zeros((3, 3, 3))


def _plant_arrays(
    plant: PlantModel, channels: tuple[Channel, ...], coupled: bool
) -> tuple[Array, Array, Array]:
    """(M_true, C0, C1) of the plant for the channels simulated."""
    M = np.asarray(plant.M_diag, dtype=float)
    c0 = coriolis_matrix(plant, 0.0)  # type: ignore[arg-type]
    if channels == CHANNELS:
        return M.copy(), np.ascontiguousarray(c0), coriolis_matrix(plant, 1.0) - c0  # type: ignore[arg-type]
    j = CHANNELS.index(channels[0])
    cjj = c0[j, j] if coupled else 0.0
    return np.array([M[j]]), np.array([[cjj]]), np.zeros((1, 1))


def _actuation(
    nominal: PlantModel, plant: PlantModel, actuation: str, u_limit: float | None
) -> tuple[Array, Array, Array, int, Array, Array]:
    """(B_plant, B_obs, B_ctrl^-1) in cos/sin/const parts, how tau reaches the robot and the
    observer (:data:`_UNCHANGED`, :data:`_CONSTANT` or :data:`_GENERAL`) and the constant maps
    Tp = B_plant B_ctrl^-1 and To = B_obs B_ctrl^-1 (identity unless :data:`_CONSTANT`)."""
    true_b = _affine_in_angle(input_matrix, plant)
    if actuation == "force":
        b_obs, b_inv = true_b, _affine_in_angle(input_matrix_inv, plant)
        same = True
    else:
        b_obs, b_inv = (
            _affine_in_angle(input_matrix, nominal),
            _affine_in_angle(input_matrix_inv, nominal),
        )
        same = plant.p2 == nominal.p2 and plant.L0 == nominal.L0
    return (true_b, b_obs, b_inv, *_tau_maps(true_b, b_obs, b_inv, same, u_limit))


def _theta_free(b: Array, c: Array) -> tuple[Array, NDArray[np.bool_]]:
    """B_n(theta) C(theta) for cos/sin/const parts b (n, 3, 3, 3) and c (3, 3, 3): the constant
    part of each product and whether the product is free of theta (to rounding).

    The product is P0 + cos P1 + sin P2 + cos 2theta P3 + sin 2theta P4 exactly. Every entry is
    the same three products added in the same order whatever n, so a campaign's batch has the
    bits of a single run's.
    """
    pr = sum(b[:, :, None, :, j, None] * c[None, None, :, None, j, :] for j in range(3))
    # pr[n, a, q] = part a of B_n @ part q of C, parts ordered cos, sin, const
    const = pr[:, 2, 2] + 0.5 * (pr[:, 0, 0] + pr[:, 1, 1])
    varying = np.stack(
        [pr[:, 0, 2] + pr[:, 2, 0], pr[:, 1, 2] + pr[:, 2, 1], pr[:, 0, 0] - pr[:, 1, 1],
         pr[:, 0, 1] + pr[:, 1, 0]], axis=1,
    )  # fmt: skip
    scale = np.maximum(np.abs(const).max(axis=(1, 2)), 1e-300)
    return const, np.abs(varying).max(axis=(1, 2, 3)) <= 1e-13 * scale


_EYE3 = np.eye(3)


def _tau_maps_batch(
    bp: Array, bo: Array, bci: Array, same: NDArray[np.bool_], u_limit: float | None
) -> tuple[NDArray[np.int64], Array, Array]:
    """For plants bp (n, 3, 3, 3) sharing bo and bci: the modes of ix[_I_DIRECT] and the maps
    Tp = B_plant B_ctrl^-1, To = B_obs B_ctrl^-1 (n, 3, 3) for the kernel (identity unless
    :data:`_CONSTANT`)."""
    n = bp.shape[0]
    modes = np.full(n, _GENERAL if u_limit is not None else _UNCHANGED, dtype=np.int64)
    tp_all = np.repeat(_EYE3[None], n, axis=0)
    to_all = tp_all.copy()
    k = np.flatnonzero(~np.asarray(same, dtype=bool)) if u_limit is None else np.zeros(0, int)
    if k.size:
        tp, ok = _theta_free(bp[k], bci)
        to, ok_o = _theta_free(bo[None], bci)
        ok &= ok_o[0]  # B(theta) of model.py always gives theta-free maps; GENERAL otherwise
        modes[k] = np.where(ok, _CONSTANT, _GENERAL)
        tp_all[k[ok]] = tp[ok]
        to_all[k[ok]] = to[0]
    return modes, tp_all, to_all


def _tau_maps(
    bp: Array, bo: Array, bci: Array, same: bool, u_limit: float | None
) -> tuple[int, Array, Array]:
    """:func:`_tau_maps_batch` for one plant."""
    modes, tp, to = _tau_maps_batch(bp[None], bo, bci, np.array([same]), u_limit)
    return int(modes[0]), tp[0], to[0]


def _edges(reference: object, disturbances: tuple, duration: float) -> tuple[Array, tuple]:
    bps = {float(b) for b in getattr(reference, "breakpoints", ())}
    for d in disturbances:
        if d is not None:
            bps.update(float(b) for b in d.breakpoints)
    inner = tuple(sorted(b for b in bps if 0.0 < b < duration))
    return np.array([0.0, *inner, duration]), inner


def _reference_table(reference: Reference, edges: Array, nc: int) -> Array:
    """Per segment and channel [a, b, t_k, c, s, w]: qd = a + b (t - t_k) + c cos wt + s sin wt.

    The circle is read off its fields; any other reference must be affine in each piece (constant,
    square) and is read off by evaluating it. Either way the table is checked against the
    reference at three points per segment.
    """
    from .scenarios import CircleReference

    nseg = edges.size - 1
    tab = np.zeros((nseg, nc, 6))
    if isinstance(reference, CircleReference) and nc == 3:
        R, w, wt = reference.radius, reference.omega, reference.omega_theta
        tab[:, 0, 3], tab[:, 0, 5] = R, w
        tab[:, 1, 4], tab[:, 1, 5] = R, w
        tab[:, 2, 1] = wt
    else:
        for k in range(nseg):
            a, b = edges[k], edges[k + 1]
            tp = 0.5 * (a + b)
            qd_a = np.asarray(reference(a, tp)[0], dtype=float)
            qd_dot = np.asarray(reference(tp, tp)[1], dtype=float)
            tab[k, :, 0], tab[k, :, 1], tab[k, :, 2] = qd_a, qd_dot, a
    for k in range(nseg):
        a, b = edges[k], edges[k + 1]
        tp = 0.5 * (a + b)
        for t in (a, tp, b):
            want = [np.asarray(v, dtype=float) for v in reference(t, tp)]
            c, s, w = tab[k, :, 3], tab[k, :, 4], tab[k, :, 5]
            cw, sw = np.cos(w * t), np.sin(w * t)
            got = [
                tab[k, :, 0] + tab[k, :, 1] * (t - tab[k, :, 2]) + c * cw + s * sw,
                tab[k, :, 1] + w * (s * cw - c * sw),
                -w * w * (c * cw + s * sw),
            ]
            for name, g, v in zip(("qd", "qd_dot", "qd_ddot"), got, want, strict=True):
                if not np.allclose(g, v, rtol=1e-12, atol=1e-12):
                    raise ParameterError(
                        f"the engine cannot represent `reference` {type(reference).__name__}: "
                        f"{name} at t = {t:g} s is {v.tolist()}, the per-piece affine/circular "
                        f"table gives {g.tolist()}; use omr_freq.simulate for this reference"
                    )
    return tab


def _disturbance_table(signals: tuple, edges: Array) -> tuple[Array, Array]:
    """Smooth part [offset, slope, amp, omega, phase] per channel and piece constants per segment.

    Sine and Ramp are read off their fields; every other signal must be constant in each piece
    (Step, HeldGaussian) and is read off at the segment midpoints. Checked at two more points per
    segment, value and derivative.
    """
    from .scenarios import Ramp, Sine

    nc = len(signals)
    nseg = edges.size - 1
    dsm = np.zeros((nc, 5))
    dpc = np.zeros((nseg, nc))
    mid = 0.5 * (edges[:-1] + edges[1:])
    width = np.diff(edges)
    for j, sig in enumerate(signals):
        if sig is None:
            continue
        if isinstance(sig, Sine):
            dsm[j] = (sig.offset, 0.0, sig.amplitude, sig.omega, sig.phase)
        elif isinstance(sig, Ramp):
            dsm[j] = (sig.offset, sig.slope, 0.0, 0.0, 0.0)
        else:
            dpc[:, j] = np.broadcast_to(np.asarray(sig(mid), dtype=float), mid.shape)
        for frac in (0.25, 0.75):
            t = edges[:-1] + frac * width
            want = np.broadcast_to(np.asarray(sig(t), dtype=float), t.shape)
            want_dot = np.broadcast_to(np.asarray(sig.derivative(t), dtype=float), t.shape)
            phase = dsm[j, 3] * t + dsm[j, 4]
            got = dsm[j, 0] + dsm[j, 1] * t + dsm[j, 2] * np.sin(phase) + dpc[:, j]
            got_dot = dsm[j, 1] + dsm[j, 2] * dsm[j, 3] * np.cos(phase)
            if not (
                np.allclose(got, want, rtol=1e-12, atol=1e-12)
                and np.allclose(got_dot, want_dot, rtol=1e-9, atol=1e-9)
            ):
                raise ParameterError(
                    f"the engine cannot represent disturbance {type(sig).__name__} of channel "
                    f"{j}: it must be Sine, Ramp or constant between its breakpoints (Step, "
                    "HeldGaussian); use omr_freq.simulate for this disturbance"
                )
    return dsm, dpc


def _observer_arrays(obs: Observer) -> dict[str, Array | int]:
    """Per-channel blocks of the observer's block-diagonal realization (observers.py)."""
    m = obs.matrices
    nc, r = len(obs.channels), obs.order
    sl = [slice(j * r, (j + 1) * r) for j in range(nc)]
    return {
        "A": np.ascontiguousarray(np.stack([m["A"][s, s] for s in sl])),
        "By": np.ascontiguousarray(np.stack([m["B_y"][s, j] for j, s in enumerate(sl)])),
        "Bt": np.ascontiguousarray(np.stack([m["B_tau"][s, j] for j, s in enumerate(sl)])),
        "C": np.ascontiguousarray(np.stack([m["C"][j, s] for j, s in enumerate(sl)])),
        "D": np.ascontiguousarray(m["D_y"], dtype=float),
        "M": np.asarray(obs.M, dtype=float).copy(),
        "r": r,
        "meas_q": int(obs.measured_label == "q"),
    }


def _controller_array(ctrl: Controller) -> tuple[Array, int]:
    from .controllers import LPD, NPD

    if isinstance(ctrl, NPD):
        return np.array(
            [ctrl.p0n, ctrl.p1n, ctrl.d0n, ctrl.d1n, ctrl.alpha_p, ctrl.alpha_d,
             math.log(ctrl.beta_p), math.log(ctrl.beta_d)]
        ), 1  # fmt: skip
    if isinstance(ctrl, LPD):
        return np.array([ctrl.Kp, 0.0, ctrl.Kd, 0.0, 0.0, 0.0, 0.0, 0.0]), 0
    raise ParameterError(
        f"the engine runs the LPD and NPD controllers, got {ctrl!r}; use omr_freq.simulate for "
        "another Controller"
    )


# --- checks kept from the former solve_ivp simulator (this module goes with it) ---------


def _vector(name: str, value: ArrayLike, n: int, unit: str) -> Array:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"`{name}` must be {n} numbers in {unit}, got {value!r}") from None
    if arr.shape != (n,):
        raise ParameterError(
            f"`{name}` must have shape ({n},) (one value per channel, in {unit}), got shape "
            f"{arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"`{name}` must be finite, got {arr.tolist()}")
    return arr


def _observer(observer, channels, params):
    from .observers import Observer
    from .params import OBSERVERS

    if isinstance(observer, str):
        check_choice("observer", observer, OBSERVERS)
        return Observer(observer, params=params, channels=channels)
    if not isinstance(observer, Observer):
        raise ParameterError(
            f"`observer` must be an Observer or one of {', '.join(map(repr, OBSERVERS))}, got "
            f"{observer!r}"
        )
    if observer.channels != channels:
        raise ParameterError(
            f"`observer` observes channels {observer.channels}, the plant has {channels}; build it "
            f"with `Observer(..., channels={channels!r})`"
        )
    return observer


def _common_checks(
    duration: object,
    rtol: object,
    atol: object,
    method: object,
    dt_output: object,
    state_bound: object,
    max_evaluations: object,
    u_limit: object,
    reference: object,
    controller: Controller | str,
) -> tuple[float, Controller]:
    from .controllers import make_controller
    from .models.signals import Reference

    T = check_positive("duration", duration, "s")
    check_positive("rtol", rtol)
    check_positive("atol", atol)
    check_choice("method", method, ("DOP853", "RK45", "RK23", "Radau", "BDF", "LSODA"))
    dt = check_positive("dt_output", dt_output, "s")
    if dt > T:
        raise ParameterError(
            f"`dt_output` = {dt:g} s must not exceed `duration` = {T:g} s; choose a finer grid"
        )
    check_positive("state_bound", state_bound)
    if isinstance(max_evaluations, bool) or not isinstance(max_evaluations, int | np.integer):
        raise ParameterError(
            f"`max_evaluations` must be a positive integer, got {max_evaluations!r}"
        )
    if max_evaluations <= 0:
        raise ParameterError(f"`max_evaluations` must be a positive integer, got {max_evaluations}")
    if u_limit is not None:
        check_positive("u_limit", u_limit, "V")
    if not isinstance(reference, Reference):
        raise ParameterError(
            "`reference` must be a Reference: callable (t, piece_time) -> (qd, qd_dot, qd_ddot) "
            f"with a `breakpoints` tuple, got {reference!r}; wrap plain functions with "
            "FunctionReference"
        )
    return T, make_controller(controller)


def _check_reference_shape(reference: Reference, n: int) -> None:
    try:
        vals = reference(0.0, None)
    except Exception as exc:
        raise ParameterError(f"`reference` failed at t = 0: {exc}") from exc
    for name, v in zip(("qd", "qd_dot", "qd_ddot"), vals, strict=True):
        if np.shape(v) != (n,):
            raise ParameterError(
                f"`reference` must give {name} with shape ({n},) for a scalar t, got {np.shape(v)}"
            )


# --- the prepared loop --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Loop:
    """One closed loop as the arrays the compiled kernels read; cheap to copy with a new plant.

    Build it with :func:`prepare` / :func:`prepare_channel` (or :func:`run` and friends, which
    call them). Fields are read-only by convention: use :meth:`with_plant` and
    :meth:`with_initial` for variations (a Monte Carlo campaign does).

    Attributes
    ----------
    observer, controller
        The objects the arrays were read from (the observer holds the nominal model).
    reference
        The reference tabulated.
    channels
        ``("x", "y", "theta")`` or one channel.
    duration
        Final time in s.
    edges
        Segment boundaries ``[0, breakpoints..., T]``.
    breakpoints
        The inner breakpoints.
    x0
        Initial state [q, q', z].
    parts, flags
        The named arrays and the integer flags flattened into the kernels' (ix, P).
    nominal, plant
        The controller's model and the simulated robot (None for a channel plant's nominal
        B, unused).
    actuation, u_limit, coupled
        Options the arrays were built with.
    """

    observer: Observer
    controller: Controller
    reference: Reference
    channels: tuple[Channel, ...]
    duration: float
    edges: Array
    breakpoints: tuple[float, ...]
    x0: Array
    parts: dict[str, Array]
    flags: Array
    nominal: PlantModel
    plant: PlantModel
    actuation: str = "force"
    u_limit: float | None = None
    coupled: bool = False

    def __post_init__(self) -> None:
        ix, P = _flatten(self.parts, self.flags)
        object.__setattr__(self, "_I", ix)
        object.__setattr__(self, "_P", P)

    @property
    def n_channels(self) -> int:
        """Number of channels simulated."""
        return len(self.channels)

    @property
    def is_robot(self) -> bool:
        """True for the three-channel robot of Eq. (1)."""
        return self.channels == CHANNELS

    def with_plant(self, plant: RobotParams | PlantModel) -> Loop:
        """The same loop with another simulated robot (the observer and controller keep theirs)."""
        plant = _as_plant(plant)
        parts = dict(self.parts)
        parts["Mt"], parts["C0"], parts["C1"] = _plant_arrays(plant, self.channels, self.coupled)
        flags = self.flags
        if self.is_robot:
            bp, bo, bci, direct, tp, to = _actuation(
                self.nominal, plant, self.actuation, self.u_limit
            )
            parts["Bp"], parts["Bo"], parts["Bci"], parts["Tp"], parts["To"] = bp, bo, bci, tp, to
            flags = flags.copy()
            flags[_I_DIRECT] = int(direct)
        return replace(self, parts=parts, flags=flags, plant=plant)

    def with_initial(self, q0: ArrayLike, q_dot0: ArrayLike) -> Loop:
        """The same loop from another initial posture and velocity (observer estimates kept)."""
        nc = self.n_channels
        q0 = np.asarray(q0, dtype=float).reshape(nc)
        q_dot0 = np.asarray(q_dot0, dtype=float).reshape(nc)
        y0 = q0 if self.observer.measured_label == "q" else q_dot0
        z0 = self.observer.initial_state(y0)
        return replace(self, x0=np.concatenate([q0, q_dot0, z0]))

    def with_disturbance_pieces(self, dpc: ArrayLike) -> Loop:
        """The same loop with other piece constants of the disturbance, shape (n_seg, n_ch)."""
        dpc = np.ascontiguousarray(dpc, dtype=float)
        shape = self.parts["dpc"].shape
        if dpc.shape != shape:
            raise ParameterError(f"`dpc` must have shape {shape}, got {dpc.shape}")
        return replace(self, parts={**self.parts, "dpc": dpc})

    # --- running --------------------------------------------------------------------------

    def _call(
        self, rtol: float, atol: float, state_bound: float, max_evaluations: int,
        want_metrics: bool, tgrid: Array, goff: Array, X: Array, method: str,
    ) -> tuple[Array, Array, Array]:  # fmt: skip
        met = np.zeros(3 * self.n_channels + 1)
        info = np.zeros(5)
        x = self.x0.copy()
        _integrate(
            x, self.edges, self._I, self._P, tgrid, goff, float(rtol), float(atol),
            float(state_bound), int(max_evaluations), bool(want_metrics), X, met, info,
            method_code(method),
        )  # fmt: skip
        status, t = int(info[0]), float(info[1])
        if status == _DIVERGED:
            raise SimulationError(
                f"the closed loop diverged: state non-finite or beyond {state_bound:g}; check "
                "the gains and the observer bandwidth",
                t,
            )
        if status == _BUDGET:
            raise SimulationError(
                f"more than `max_evaluations` = {max_evaluations} right-hand-side evaluations: "
                f"the loop is too stiff for the explicit engine at `rtol` = {rtol:g} (absurd "
                "gains?); use omr_freq.simulate with a stiff method or raise the limit",
                t,
            )
        if status == _UNDERFLOW:
            raise SimulationError(
                "step size underflow: the right-hand side is (nearly) singular or the loop "
                "stiff beyond what an explicit method resolves",
                t,
            )
        return x, met, info

    def metrics(
        self,
        rtol: float = 1e-9,
        atol: float = 1e-10,
        *,
        method: str = "DOP853",
        state_bound: float = 1e6,
        max_evaluations: int = 2_000_000,
    ) -> dict[str, float]:
        """The tracking indices of :func:`omr_freq.metrics.tracking_indices`, without a grid.

        ``method`` is one of :data:`METHODS` (see :meth:`solve`).

        Returns
        -------
        dict
            ``iae_c``, ``mae_c``, ``rms_c`` per channel; for the robot also ``iae_xy``,
            ``mae_xy`` and ``peak_voltage`` (V). Integrals are exact to the solver's accuracy
            (Gauss-Legendre on the dense output, split at the zero crossings of e).
        """
        _check_tolerances(rtol, atol, state_bound, max_evaluations)
        empty = np.zeros(0)
        _, met, _ = self._call(
            rtol, atol, state_bound, max_evaluations, True, empty, np.zeros(self.edges.size,
            dtype=np.int64), np.zeros((0, self.x0.size)), method,
        )  # fmt: skip
        return _metrics_dict(met, self.channels, self.duration)

    def solve(
        self,
        rtol: float = 1e-9,
        atol: float = 1e-10,
        *,
        dt_output: float = 1e-3,
        method: str = "DOP853",
        state_bound: float = 1e6,
        max_evaluations: int = 2_000_000,
        label: str = "",
    ) -> EngineResult:
        """Integrate, sampling the state on the grid of :mod:`omr_freq.simulate`.

        ``method``: ``"DOP853"`` (the default, as :mod:`omr_freq.simulate`) or ``"RK45"``
        (Dormand-Prince 5(4), solve_ivp's RK45). The robot's own velocity poles (about -25 and
        -30 1/s) make the loop mildly stiff and keep either method's steps short; RK45 takes
        a step with 6 evaluations instead of 12 (15 with dense output), and on the perturbed
        runs of a campaign it is the faster of the two at a given accuracy (``make bench``).

        Returns
        -------
        EngineResult
            The fields of a :class:`~omr_freq.simulate.SimulationResult` (the derived outputs
            computed on first access) and :meth:`EngineResult.to_simulation_result`.
        """
        _check_tolerances(rtol, atol, state_bound, max_evaluations)
        dt = check_positive("dt_output", dt_output, "s")
        if dt > self.duration:
            raise ParameterError(
                f"`dt_output` = {dt:g} s must not exceed `duration` = {self.duration:g} s; choose "
                "a finer grid"
            )
        goff = np.zeros(self.edges.size, dtype=np.int64)
        _grid(self.edges, dt, np.zeros(0), goff)
        tgrid = np.empty(goff[-1])
        _grid(self.edges, dt, tgrid, goff)
        X = np.empty((tgrid.size, self.x0.size))
        _, _, info = self._call(
            rtol, atol, state_bound, max_evaluations, False, tgrid, goff, X, method
        )
        nc = self.n_channels
        for a in (tgrid, X):
            a.setflags(write=False)
        return EngineResult(
            t=tgrid, channels=self.channels, q=X[:, :nc], q_dot=X[:, nc : 2 * nc],
            z=X[:, 2 * nc :], observer=self.observer, controller=self.controller,
            breakpoints=self.breakpoints, label=label, n_evaluations=int(info[2]), loop=self,
            segment_offsets=goff, states=X,
        )  # fmt: skip


@dataclass(frozen=True, eq=False)
class EngineResult:
    """One engine run: the state on the output grid, everything else derived on first access.

    Has every field of :class:`~omr_freq.simulate.SimulationResult` (``t``, ``q``, ``q_dot``,
    ``z`` eagerly; ``q_ddot``, ``qd``, ``qd_dot``, ``qd_ddot``, ``e``, ``e_dot``, ``F``,
    ``F_dot``, ``F_hat``, ``tau``, ``u``, ``Kp``, ``Kd`` computed together by the compiled
    output kernel when one of them is first read) and its ``e_f``, ``duration``, ``index``;
    :meth:`to_simulation_result` gives the full object (plots, ``x_tilde``). Arrays are read-only.

    Attributes
    ----------
    loop
        The :class:`Loop` that ran.
    segment_offsets
        Index in ``t`` where each segment's samples start (and the total at the end).
    states
        The full state [q, q', z] on the grid, ``(N, n)``.
    """

    t: Array
    channels: tuple[Channel, ...]
    q: Array
    q_dot: Array
    z: Array
    observer: Observer
    controller: Controller
    breakpoints: tuple[float, ...]
    label: str
    n_evaluations: int
    loop: Loop
    segment_offsets: NDArray[np.int64]
    states: Array

    @cached_property
    def _derived(self) -> dict[str, Array | None]:
        nc = len(self.channels)
        out = np.empty((_NAUX, self.t.size, nc))
        U = np.empty((self.t.size, 3))
        _outputs(self.t, self.segment_offsets, self.states, self.loop._I, self.loop._P, out, U)
        if not (np.all(np.isfinite(out)) and np.all(np.isfinite(U))):
            bad = int(np.argmax(~np.all(np.isfinite(out), axis=(0, 2))))
            raise SimulationError("an output of the loop is not finite", float(self.t[bad]))
        derived: dict[str, Array | None] = {name: out[i] for i, name in enumerate(_AUX)}
        derived["u"] = U if self.loop.is_robot else None
        for a in (out, U):
            a.setflags(write=False)
        return derived

    q_ddot = property(lambda self: self._derived["q_ddot"], doc="Acceleration q''.")
    qd = property(lambda self: self._derived["qd"], doc="Reference qd.")
    qd_dot = property(lambda self: self._derived["qd_dot"], doc="Reference velocity qd'.")
    qd_ddot = property(lambda self: self._derived["qd_ddot"], doc="Reference acceleration qd''.")
    e = property(lambda self: self._derived["e"], doc="Tracking error q - qd.")
    e_dot = property(lambda self: self._derived["e_dot"], doc="Derivative of the error.")
    F = property(lambda self: self._derived["F"], doc="True total disturbance F.")
    F_dot = property(lambda self: self._derived["F_dot"], doc="Its time derivative F'.")
    F_hat = property(lambda self: self._derived["F_hat"], doc="The observer's estimate F^.")
    tau = property(lambda self: self._derived["tau"], doc="Generalized force applied.")
    u = property(lambda self: self._derived["u"], doc="Wheel voltages (robot) or None.")
    Kp = property(lambda self: self._derived["Kp"], doc="Proportional gains in use.")
    Kd = property(lambda self: self._derived["Kd"], doc="Derivative gains in use.")

    @property
    def tau_observer(self) -> Array:
        """The force the observer is told (differs from ``tau`` under voltage actuation)."""
        return self._derived["tau_obs"]  # type: ignore[return-value]

    @property
    def e_f(self) -> Array:
        """Disturbance estimation error e_f = F^ - F."""
        return self.F_hat - self.F

    @property
    def duration(self) -> float:
        """Final time in s."""
        return float(self.t[-1])

    def index(self, channel: Channel) -> int:
        """Column of ``channel`` in the arrays."""
        check_choice("channel", channel, self.channels)
        return self.channels.index(channel)

    def to_simulation_result(self) -> SimulationResult:
        """The same run as a :class:`~omr_freq.simulate.SimulationResult`."""
        from .simulate import SimulationResult

        names = ("q_ddot", "qd", "qd_dot", "qd_ddot", "e", "e_dot", "F", "F_dot", "F_hat",
                 "tau", "u", "Kp", "Kd")  # fmt: skip
        return SimulationResult(
            t=self.t, channels=self.channels, q=self.q, q_dot=self.q_dot, z=self.z,
            observer=self.observer, controller=self.controller, breakpoints=self.breakpoints,
            label=self.label, n_evaluations=self.n_evaluations,
            **{k: self._derived[k] for k in names},
        )  # fmt: skip


def _check_tolerances(rtol: object, atol: object, state_bound: object, max_eval: object) -> None:
    check_positive("rtol", rtol)
    check_positive("atol", atol)
    check_positive("state_bound", state_bound)
    if isinstance(max_eval, bool) or not isinstance(max_eval, int | np.integer) or max_eval <= 0:
        raise ParameterError(f"`max_evaluations` must be a positive integer, got {max_eval!r}")


def method_code(method: object) -> int:
    """The kernel's code for an integration method of :data:`METHODS` (checked)."""
    check_choice("method", method, METHODS)
    return _M_RK45 if method == "RK45" else _M_DOP853


def metric_names(channels: tuple[Channel, ...]) -> tuple[str, ...]:
    """Keys of :meth:`Loop.metrics` for a run over ``channels``."""
    names = [f"{k}_{c}" for c in channels for k in ("iae", "mae", "rms")]
    if tuple(channels) == CHANNELS:
        names += ["iae_xy", "mae_xy", "peak_voltage"]
    return tuple(names)


def _metrics_dict(met: Array, channels: tuple[Channel, ...], duration: float) -> dict[str, float]:
    nc = len(channels)
    out: dict[str, float] = {}
    for j, c in enumerate(channels):
        out[f"iae_{c}"] = float(met[j])
        out[f"mae_{c}"] = float(met[2 * nc + j])
        out[f"rms_{c}"] = math.sqrt(max(float(met[nc + j]), 0.0) / duration)
    if tuple(channels) == CHANNELS:
        out["iae_xy"] = out["iae_x"] + out["iae_y"]
        out["mae_xy"] = max(out["mae_x"], out["mae_y"])
        out["peak_voltage"] = float(met[3 * nc])
    return out


def _metrics_table(met: Array, channels: tuple[Channel, ...], duration: float) -> Array:
    """:func:`_metrics_dict` for many runs at once: rows of ``met``, columns of metric_names."""
    nc = len(channels)
    cols = []
    for j in range(nc):
        cols += [met[:, j], met[:, 2 * nc + j], np.sqrt(np.maximum(met[:, nc + j], 0.0) / duration)]
    if tuple(channels) == CHANNELS:
        cols += [met[:, 0] + met[:, 1], np.maximum(met[:, 6], met[:, 7]), met[:, 3 * nc]]
    return np.column_stack(cols)


def _pack(
    nc: int, obs: dict, ctrl: Array, npd: int, robot: bool, ref: Array, dsm: Array, dpc: Array,
    plant_arrays: tuple[Array, Array, Array], bmats: tuple,
    u_limit: float | None,
) -> tuple[dict[str, Array], Array]:  # fmt: skip
    """The named parts of P and the flags of I (see _flatten)."""
    bp, bo, bci, direct, tp, to = bmats
    # NPD with equal alpha and beta for kp and kd shares one logistic (the paper's setting).
    shared = int(npd and ctrl[4] == ctrl[5] and ctrl[6] == ctrl[7])
    flags = np.array(
        [nc, obs["r"], obs["meas_q"], int(robot), npd, int(direct), int(u_limit is not None),
         shared, ref.shape[0]],
        dtype=np.int64,
    )  # fmt: skip
    Mt, C0, C1 = plant_arrays
    parts = {
        "ref": ref, "dsm": dsm, "dpc": dpc, "A": obs["A"], "By": obs["By"], "Bt": obs["Bt"],
        "C": obs["C"], "D": obs["D"], "Mn": obs["M"], "Mt": Mt, "C0": C0, "C1": C1, "Bp": bp,
        "Bo": bo, "Bci": bci, "ctrl": ctrl,
        "ulim": np.array([0.0 if u_limit is None else float(u_limit)]), "Tp": tp, "To": to,
    }  # fmt: skip
    return {k: np.array(v, dtype=np.float64) for k, v in parts.items()}, flags


def prepare(
    observer: Observer | str,
    controller: Controller | str,
    reference: Reference,
    *,
    duration: float,
    q0: ArrayLike = (0.0, 0.0, 0.0),
    q_dot0: ArrayLike = (0.0, 0.0, 0.0),
    disturbance: RobotDisturbance | None = None,
    robot: RobotParams | PlantModel | None = None,
    u_limit: float | None = None,
    actuation: Literal["force", "voltage"] = "force",
) -> Loop:
    """The robot loop of :func:`omr_freq.simulate.simulate` as a :class:`Loop` (validated).

    Parameters are those of :func:`simulate`; ``robot`` may also be a :class:`PlantModel`.
    """
    from .simulate import AdditiveDisturbance

    check_choice("actuation", actuation, ACTUATIONS)
    obs, plant = _observer_and_plant(observer, robot, CHANNELS)
    T, ctrl = _common_checks(
        duration, 1e-9, 1e-10, "DOP853", duration, 1e6, 1, u_limit, reference, controller
    )
    _check_reference_shape(reference, 3)
    if disturbance is None:
        signals: tuple = (None, None, None)
    elif isinstance(disturbance, AdditiveDisturbance):
        signals = disturbance.signals
    else:
        raise ParameterError(
            "the engine takes `disturbance` as an AdditiveDisturbance of Sine, Ramp, Step or "
            f"HeldGaussian signals (or None), got {disturbance!r}; use omr_freq.simulate for a "
            "disturbance depending on the state"
        )
    edges, inner = _edges(reference, signals, T)
    nominal = PlantModel.from_robot(obs.params)
    q0a = _vector("q0", q0, 3, "m, m, rad")
    qd0a = _vector("q_dot0", q_dot0, 3, "m/s, m/s, rad/s")
    cvec, npd = _controller_array(ctrl)
    dsm, dpc = _disturbance_table(signals, edges)
    parts, flags = _pack(
        3, _observer_arrays(obs), cvec, npd, True, _reference_table(reference, edges, 3), dsm,
        dpc, _plant_arrays(plant, CHANNELS, True), _actuation(nominal, plant, actuation, u_limit),
        u_limit,
    )  # fmt: skip
    z0 = obs.initial_state(q0a if obs.measured_label == "q" else qd0a)
    return Loop(
        observer=obs, controller=ctrl, reference=reference, channels=CHANNELS, duration=T,
        edges=edges, breakpoints=inner, x0=np.concatenate([q0a, qd0a, z0]), parts=parts,
        flags=flags, nominal=nominal, plant=plant, actuation=actuation, u_limit=u_limit,
        coupled=True,
    )  # fmt: skip


def _observer_and_plant(
    observer: Observer | str, robot: RobotParams | PlantModel | None, channels: tuple
) -> tuple[Observer, PlantModel]:
    """As simulate.py: a named observer is built on ``robot`` (a RobotParams), and the plant
    defaults to the observer's own model."""
    from .observers import Observer

    if robot is not None and not isinstance(robot, RobotParams | PlantModel):
        raise ParameterError(f"`robot` must be a RobotParams or a PlantModel, got {robot!r}")
    if isinstance(observer, Observer):
        nominal = observer.params
    else:
        nominal = robot if isinstance(robot, RobotParams) else RobotParams()
    obs = _observer(observer, channels, nominal)
    return obs, _as_plant(obs.params if robot is None else robot)


def prepare_channel(
    observer: Observer | str,
    controller: Controller | str,
    reference: Reference,
    *,
    duration: float,
    disturbance: Signal | None,
    total: Literal["given", "coupled"] = "given",
    channel: Channel = "x",
    x0: float = 0.0,
    x_dot0: float = 0.0,
    robot: RobotParams | PlantModel | None = None,
) -> Loop:
    """The one-channel loop of :func:`omr_freq.simulate.simulate_channel` as a :class:`Loop`."""
    from .simulate import Signal

    check_choice("channel", channel, CHANNELS)
    check_choice("total", total, ("given", "coupled"))
    obs, plant = _observer_and_plant(observer, robot, (channel,))
    T, ctrl = _common_checks(
        duration, 1e-9, 1e-10, "DOP853", duration, 1e6, 1, None, reference, controller
    )
    _check_reference_shape(reference, 1)
    if disturbance is not None and not isinstance(disturbance, Signal):
        raise ParameterError(
            "`disturbance` must be a Signal (callable (t, piece_time) with `breakpoints` and "
            f"`derivative`) or None, got {disturbance!r}; wrap a function with FunctionSignal"
        )
    edges, inner = _edges(reference, (disturbance,), T)
    nominal = PlantModel.from_robot(obs.params)
    xa = _vector("x0", [x0], 1, "m or rad")
    xda = _vector("x_dot0", [x_dot0], 1, "m/s or rad/s")
    cvec, npd = _controller_array(ctrl)
    dsm, dpc = _disturbance_table((disturbance,), edges)
    coupled = total == "coupled"
    parts, flags = _pack(
        1, _observer_arrays(obs), cvec, npd, False, _reference_table(reference, edges, 1), dsm,
        dpc, _plant_arrays(plant, (channel,), coupled),
        (_NO_B, _NO_B, _NO_B, _UNCHANGED, _EYE3, _EYE3), None,
    )  # fmt: skip
    z0 = obs.initial_state(xa if obs.measured_label == "q" else xda)
    return Loop(
        observer=obs, controller=ctrl, reference=reference, channels=(channel,), duration=T,
        edges=edges, breakpoints=inner, x0=np.concatenate([xa, xda, z0]), parts=parts, flags=flags,
        nominal=nominal, plant=plant, coupled=coupled,
    )  # fmt: skip


# --- the simulate.py-shaped entry points --------------------------------------------------------


def simulate(
    observer: Observer | str,
    controller: Controller | str,
    reference: Reference,
    *,
    duration: float,
    q0: ArrayLike = (0.0, 0.0, 0.0),
    q_dot0: ArrayLike = (0.0, 0.0, 0.0),
    disturbance: RobotDisturbance | None = None,
    robot: RobotParams | PlantModel | None = None,
    u_limit: float | None = None,
    actuation: Literal["force", "voltage"] = "force",
    rtol: float = 1e-9,
    atol: float = 1e-10,
    dt_output: float = 1e-3,
    method: str = "DOP853",
    state_bound: float = 1e6,
    max_evaluations: int = 2_000_000,
    label: str = "",
) -> EngineResult:
    """:func:`omr_freq.simulate.simulate`, compiled: same arguments, a result with the same
    fields (:class:`EngineResult`; ``.to_simulation_result()`` for the full object).

    ``method`` is one of :data:`METHODS` (solve_ivp's names; not LSODA or the implicit ones);
    ``actuation`` chooses how a robot that differs from the observer's model receives the
    control (see :data:`ACTUATIONS`).

    Raises
    ------
    ParameterError
        Bad input, or a reference / disturbance the engine cannot tabulate.
    SimulationError
        Divergence, step-size underflow or exhausted evaluation budget, with the time.
    """
    loop = prepare(
        observer, controller, reference, duration=duration, q0=q0, q_dot0=q_dot0,
        disturbance=disturbance, robot=robot, u_limit=u_limit, actuation=actuation,
    )  # fmt: skip
    return loop.solve(
        rtol, atol, dt_output=dt_output, method=method, state_bound=state_bound,
        max_evaluations=max_evaluations, label=label,
    )  # fmt: skip


def simulate_channel(
    observer: Observer | str,
    controller: Controller | str,
    reference: Reference,
    *,
    duration: float,
    disturbance: Signal | None,
    total: Literal["given", "coupled"] = "given",
    channel: Channel = "x",
    x0: float = 0.0,
    x_dot0: float = 0.0,
    robot: RobotParams | PlantModel | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-10,
    dt_output: float = 1e-3,
    method: str = "DOP853",
    state_bound: float = 1e6,
    max_evaluations: int = 2_000_000,
    label: str = "",
) -> EngineResult:
    """:func:`omr_freq.simulate.simulate_channel`, compiled: same arguments, same fields."""
    loop = prepare_channel(
        observer, controller, reference, duration=duration, disturbance=disturbance, total=total,
        channel=channel, x0=x0, x_dot0=x_dot0, robot=robot,
    )  # fmt: skip
    return loop.solve(
        rtol, atol, dt_output=dt_output, method=method, state_bound=state_bound,
        max_evaluations=max_evaluations, label=label,
    )  # fmt: skip


def prepare_scenario(
    sc: Scenario,
    observer: str | Observer | None = None,
    controller: str | Controller | None = None,
    *,
    seed: int | None = None,
    robot: RobotParams | PlantModel | None = None,
    u_limit: float | None = None,
    actuation: Literal["force", "voltage"] = "force",
) -> Loop:
    """A :class:`~omr_freq.scenarios.Scenario` as a :class:`Loop` (what :func:`run` integrates).

    Observer and controller defaults and meanings as in :func:`omr_freq.scenarios.run`; ``robot``
    is the simulated plant (default: the observer's nominal model).
    """
    from .controllers import make_controller
    from .observers import Observer
    from .scenarios import Scenario
    from .simulate import AdditiveDisturbance, RobotDisturbance

    if not isinstance(sc, Scenario):
        raise ParameterError(f"`sc` must be a Scenario, got {sc!r}")
    if seed is not None:
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
            raise ParameterError(f"`seed` must be an integer or None, got {seed!r}")
        sc = sc.with_seed(int(seed))
    obs = (
        observer if isinstance(observer, Observer) else sc.observer(observer or sc.default_observer)
    )
    ctrl = make_controller(controller or sc.default_controller, lpd_default=sc.lpd)
    if sc.model == "robot":
        dist = sc.disturbance
        if dist is not None and not isinstance(dist, RobotDisturbance):
            dist = AdditiveDisturbance(x=dist)  # a bare Signal acts on x, as scenarios.run
        return prepare(
            obs, ctrl, sc.reference, duration=sc.duration, q0=sc.q0, q_dot0=sc.q_dot0,
            disturbance=dist, robot=robot, u_limit=u_limit, actuation=actuation,
        )  # fmt: skip
    if u_limit is not None:
        raise ParameterError("`u_limit` applies to robot scenarios only (a channel has no wheels)")
    return prepare_channel(
        obs, ctrl, sc.reference, duration=sc.duration, disturbance=sc.disturbance,
        total=sc.total, channel=sc.channel, x0=sc.q0[0], x_dot0=sc.q_dot0[0], robot=robot,
    )  # fmt: skip


def run(
    sc: Scenario,
    observer: str | Observer | None = None,
    controller: str | Controller | None = None,
    *,
    seed: int | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-10,
    dt_output: float | None = None,
    u_limit: float | None = None,
    robot: RobotParams | PlantModel | None = None,
    actuation: Literal["force", "voltage"] = "force",
    method: str = "DOP853",
) -> EngineResult:
    """:func:`omr_freq.scenarios.run`, compiled: same arguments and fields, plus ``robot`` (the
    simulated plant), ``actuation`` and ``method`` (:data:`METHODS`)."""
    loop = prepare_scenario(
        sc, observer, controller, seed=seed, robot=robot, u_limit=u_limit, actuation=actuation
    )
    dt = sc.dt_output if dt_output is None else dt_output
    return loop.solve(rtol, atol, dt_output=dt, method=method, label=sc.name)


def warmup() -> None:
    """Compile (first time on a machine) or load from the cache every kernel, on a tiny loop."""
    from .scenarios import scenario

    loop = prepare_scenario(replace(scenario("circle"), duration=0.05), "seso", "npd")
    loop.solve(1e-6, 1e-8, dt_output=0.01)
    loop.metrics(1e-6, 1e-8)
    _integrate_batch(
        loop.x0[None, :].copy(), loop.edges, loop._I[None, :].copy(), loop._P[None, :].copy(),
        1e-6, 1e-8, 1e6, 2_000_000, np.zeros((1, 10)), np.zeros((1, 5)), _M_RK45,
    )  # fmt: skip
