"""Explicit Runge-Kutta methods as data: each a frozen :class:`Tableau` that checks itself.

The stepper (:mod:`omr_freq.sim.stepper`) reads a tableau through :meth:`Tableau.packed`; adding a
method is adding a tableau here, nothing else. Dense output is stored as polynomial coefficients
over the stages (y(t + th h) = y + h sum_p th^(p+1) sum_s Q[s, p] K_s), so methods whose
published continuous extension is written otherwise (DOP853's nested form) are expanded once here.

* ``RK45``: Dormand-Prince 5(4) with Shampine's quartic dense output (Dormand & Prince 1980;
  Hairer, Norsett & Wanner, Solving ODEs I, Sec. II.6), as scipy's ``RK45``; FSAL, 6 evaluations
  per step.
* ``DOP853``: Dormand-Prince 8(5,3) with Hairer's two error estimators and 7th-order dense output,
  the coefficients read from scipy's own coefficient file (no ``import scipy.integrate``, which
  costs the cold start 0.5 s); 12 evaluations per step, 3 more for the dense output.

The tests hold every entry against scipy's classes and the stepper's steps against ``solve_ivp``.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np
from numpy.polynomial import polynomial as npoly
from numpy.typing import NDArray

from omr_freq.errors import ParameterError, check_choice
from omr_freq.sim.stepper import TI_SIZE

__all__ = ["METHODS", "Tableau", "tableau"]

Array = NDArray[np.float64]

#: Methods of the compiled stepper, by solve_ivp's names.
METHODS: tuple[str, ...] = ("RK45", "DOP853")


@dataclass(frozen=True, eq=False)
class Tableau:
    """An embedded explicit Runge-Kutta method with a continuous extension.

    Parameters
    ----------
    name
        solve_ivp's name of the method.
    A
        Stage coefficients, ``(nse, nse)`` strictly lower triangular, over every row of K: the
        ``ns`` stages, the FSAL evaluation f(t + h, y_new) (row ``ns``) and any extra stages of
        the dense output.
    b
        Weights of the solution, ``(ns,)``.
    c
        Nodes, ``(nse,)``.
    E
        Error weights over the ``ns + 1`` first rows (the estimate is h sum E_s K_s).
    order
        Order of the error estimator (the step-size exponent is -1 / (order + 1)).
    Q
        Dense output coefficients, ``(nse, deg)``.
    E2
        DOP853's second estimator (combined as Hairer's code does), or None.
    """

    name: str
    A: Array
    b: Array
    c: Array
    E: Array
    order: int
    Q: Array
    E2: Array | None = None
    ns: int = field(init=False)

    def __post_init__(self) -> None:
        A, b, c = (np.asarray(v, dtype=float) for v in (self.A, self.b, self.c))
        ns = b.size
        nse = A.shape[0]
        if A.shape != (nse, nse) or c.shape != (nse,) or nse <= ns:
            raise ParameterError(f"tableau {self.name!r}: inconsistent shapes")
        if np.any(np.triu(A) != 0.0):
            raise ParameterError(f"tableau {self.name!r}: `A` must be strictly lower triangular")
        if not np.allclose(A.sum(axis=1), c, atol=1e-12):
            raise ParameterError(f"tableau {self.name!r}: rows of `A` must sum to `c`")
        if not np.isclose(b.sum(), 1.0, atol=1e-13):
            raise ParameterError(f"tableau {self.name!r}: weights `b` must sum to 1")
        if not (np.allclose(A[ns, :ns], b, atol=1e-15) and c[ns] == 1.0):
            raise ParameterError(f"tableau {self.name!r}: row {ns} must be the FSAL stage")
        Q = np.asarray(self.Q, dtype=float)
        if Q.shape[0] != nse or not np.allclose(Q.sum(axis=1), np.r_[b, np.zeros(nse - ns)]):
            raise ParameterError(f"tableau {self.name!r}: dense output must end at y_new")
        for name, v in (("A", A), ("b", b), ("c", c), ("Q", Q)):
            v.setflags(write=False)
            object.__setattr__(self, name, v)
        object.__setattr__(self, "ns", ns)

    @property
    def evaluations_per_step(self) -> int:
        """Right-hand-side evaluations of an accepted step (FSAL: the last is the next first)."""
        return self.ns

    @cache  # noqa: B019 - tableaus are few and immortal
    def packed(self) -> tuple[NDArray[np.int64], Array]:
        """(TI, TB) as :mod:`omr_freq.sim.stepper` reads them."""
        nse, deg = self.Q.shape
        E = np.asarray(self.E, dtype=float)
        E2 = np.zeros_like(E) if self.E2 is None else np.asarray(self.E2, dtype=float)
        blocks = [self.A.ravel(), self.b, self.c, E, E2, self.Q.ravel()]
        offsets = np.concatenate([[0], np.cumsum([x.size for x in blocks])[:-1]])
        TI = np.array(
            [self.ns, nse, deg, int(self.E2 is not None), self.order, *offsets], dtype=np.int64
        )
        assert TI.size == TI_SIZE
        return TI, np.concatenate(blocks)


def _fractions(rows: list[list[tuple[int, int]]]) -> Array:
    return np.array([[a / b for a, b in row] for row in rows], dtype=np.float64)


def _rk45() -> Tableau:
    c = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
    A = np.zeros((7, 7))
    A[1:, :6] = _fractions([
        [(1, 5), (0, 1), (0, 1), (0, 1), (0, 1), (0, 1)],
        [(3, 40), (9, 40), (0, 1), (0, 1), (0, 1), (0, 1)],
        [(44, 45), (-56, 15), (32, 9), (0, 1), (0, 1), (0, 1)],
        [(19372, 6561), (-25360, 2187), (64448, 6561), (-212, 729), (0, 1), (0, 1)],
        [(9017, 3168), (-355, 33), (46732, 5247), (49, 176), (-5103, 18656), (0, 1)],
        [(35, 384), (0, 1), (500, 1113), (125, 192), (-2187, 6784), (11, 84)],
    ])  # fmt: skip
    b = A[6, :6].copy()
    E = _fractions([[(-71, 57600), (0, 1), (71, 16695), (-71, 1920), (17253, 339200),
                     (-22, 525), (1, 40)]])[0]  # fmt: skip
    # Shampine's dense output: y(t + th h) = y + h sum_k th^k (K^T P)[:, k-1], k = 1..4.
    P = _fractions([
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
    return Tableau("RK45", A, b, c, E, order=4, Q=P)


def _load_dop853() -> object:
    spec = importlib.util.find_spec("scipy")
    if spec is None or not spec.submodule_search_locations:  # pragma: no cover
        raise ImportError("scipy is required for the DOP853 coefficients")
    root = Path(next(iter(spec.submodule_search_locations)))
    path = root / "integrate/_ivp/dop853_coefficients.py"
    file_spec = importlib.util.spec_from_file_location("_omr_dop853_coefficients", path)
    module = importlib.util.module_from_spec(file_spec)  # type: ignore[arg-type]
    file_spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def _dop853() -> Tableau:
    d = _load_dop853()
    ns, nse = int(d.N_STAGES), int(d.N_STAGES_EXTENDED)
    A = np.zeros((nse, nse))
    A[:, : d.A.shape[1]] = d.A[:nse]
    A[ns, :ns] = d.B  # FSAL row
    c = np.asarray(d.C[:nse], dtype=float).copy()
    c[ns] = 1.0
    # Hairer's nested dense output, y - y_old = th (F0 + (1-th) (F1 + th (F2 + (1-th) (F3 +
    # th (F4 + (1-th) (F5 + th F6)))))), each F_m = h sum_s W[m, s] K_s, expanded in powers of th.
    W = np.zeros((7, nse))
    W[0, :ns] = d.B
    W[1, 0] += 1.0
    W[1, :ns] -= d.B
    W[2, :ns] += 2.0 * d.B
    W[2, [0, ns]] -= 1.0
    W[3:] = d.D
    th = np.array([0.0, 1.0])
    mth = np.array([1.0, -1.0])
    poly, basis = th, []
    for m in range(7):
        basis.append(poly)
        poly = npoly.polymul(poly, mth if m % 2 == 0 else th)
    deg = max(len(p) for p in basis) - 1
    Q = np.zeros((nse, deg))
    for m, p in enumerate(basis):
        coef = np.zeros(deg + 1)
        coef[: len(p)] = p
        Q += np.outer(W[m], coef[1:])
    return Tableau("DOP853", A, d.B, c, d.E5, order=7, Q=Q, E2=d.E3)


@cache
def tableau(method: str) -> Tableau:
    """The tableau of ``method`` (one of :data:`METHODS`)."""
    check_choice("method", method, METHODS)
    return _rk45() if method == "RK45" else _dop853()
