"""The equivalent PID: a bandwidth-parameterized ESO with the PD is a two-degree-of-freedom PID.

The control law (8)-(11) with constant gains, tau = M (qd'' - kp e - kd e') + F^ (e = q - qd), and
the observer's F^ = G_y y + G_tau tau (its derived measured-signal transfer functions, y = q for
TESO and q' for RESO and SESO) are one linear controller of the measured posture. Eliminating F^
and tau symbolically (SymPy, from :func:`omr_freq.symbolic.derive`; nothing is typed in) gives

    tau = C_ff(s) qd - C(s) e,

with the feedforward C_ff(s) = M s^2 (the reference acceleration, exactly) and the feedback

    C(s) = M (kp + kd s - G_y s^(2-k) / M) / (1 - G_tau),

k the integrations from force to the measured signal. The derivation then reads C(s) two ways:

* **PID with a measurement filter**, C(s) = (Ki/s + Kp + Kd s) F(s) with F(0) = 1: Ki, Kp and Kd
  are the first three terms of C's expansion about s = 0 (so the PID is exact at low frequency)
  and F = C / PID is the filter that makes it exact at every frequency (Bagge Carlson, arXiv
  2501.11374, shows the idea for linear ADRC; here it is derived for the paper's law, whose PD acts
  on the measured states).
* **measured PD plus filtered PID**, C(s) = M (kp + kd s) + (Ki_o/s + Kp_o + Kd_o s) F_o(s): the
  PD on the raw measurements and the observer's contribution, a PID of gains M g (kp, kd, 1)
  behind a unit-DC low-pass F_o of order n - 1 (n the observer's order). SESO has F_o = 1: with
  the velocity measured, SESO + PD is exactly an ideal PID.

:func:`equivalent_pid` returns the symbolic forms (functions of ``wo``, ``kp``, ``kd`` and the
channel's inertia ``M``); :meth:`EquivalentPID.numeric` substitutes numbers and
:meth:`EquivalentPID.controller_tf` gives C(s) as a python-control transfer function.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING

import sympy as sp

from omr_freq.errors import SymbolicError, check_choice
from omr_freq.params import OBSERVERS, check_wo
from omr_freq.symbolic.derivation import SYMBOLS, derive

if TYPE_CHECKING:
    import control as ct

__all__ = ["PID_SYMBOLS", "EquivalentPID", "equivalent_pid"]

s, wo, M = SYMBOLS["s"], SYMBOLS["wo"], SYMBOLS["M"]
kp = sp.Symbol("k_p", positive=True)
kd = sp.Symbol("k_d", positive=True)
#: The PD gains' symbols (the shared s, wo and M are in :data:`omr_freq.symbolic.SYMBOLS`).
PID_SYMBOLS = {"kp": kp, "kd": kd}


@dataclass(frozen=True)
class EquivalentPID:
    """The equivalent two-degree-of-freedom controller of one observer with the PD.

    All expressions are SymPy, in ``s``, ``wo`` (omega_o), ``M``, ``kp`` (k_p) and ``kd`` (k_d).

    Attributes
    ----------
    observer
        ``"teso"``, ``"reso"`` or ``"seso"``.
    feedback
        C(s): tau = feedforward qd - C(s) e, e = q - qd.
    feedforward
        C_ff(s) (derived; equals M s^2).
    Ki, Kp, Kd
        The PID of the low-frequency expansion s C(s) = Ki + Kp s + Kd s^2 + O(s^3), in N/(m s),
        N/m and N s/m (theta: per rad).
    filter
        F(s) = C(s) s / (Kd s^2 + Kp s + Ki), F(0) = 1: C = (Ki/s + Kp + Kd s) F exactly.
    observer_gain
        g = lim s Q/(1 - Q) at s = 0 (Q = G_tau, the observer's filter): wo/n.
    observer_filter
        F_o(s) = s Q / ((1 - Q) g), F_o(0) = 1: C = M (kp + kd s) + M g (kp/s + kd + s) F_o.
    """

    observer: str
    feedback: sp.Expr
    feedforward: sp.Expr
    Ki: sp.Expr
    Kp: sp.Expr
    Kd: sp.Expr
    filter: sp.Expr
    observer_gain: sp.Expr
    observer_filter: sp.Expr

    @property
    def observer_pid(self) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
        """(Ki_o, Kp_o, Kd_o) = M g (kp, kd, 1): the PID behind ``observer_filter``."""
        g = self.observer_gain
        return sp.factor(M * g * kp), sp.factor(M * g * kd), sp.factor(M * g)

    def substitute(
        self, wo_value: float, kp_value: float, kd_value: float, M_value: float
    ) -> dict[str, sp.Expr]:
        """Every expression with numbers for wo, kp, kd and M (still functions of s), its
        coefficients rounded to 6 significant digits for printing."""
        subs = {wo: float(wo_value), kp: float(kp_value), kd: float(kd_value), M: float(M_value)}
        ki_o, kp_o, kd_o = self.observer_pid
        exprs = {
            "feedback": self.feedback,
            "feedforward": self.feedforward,
            "Ki": self.Ki,
            "Kp": self.Kp,
            "Kd": self.Kd,
            "filter": self.filter,
            "observer_gain": self.observer_gain,
            "observer_filter": self.observer_filter,
            "Ki_o": ki_o,
            "Kp_o": kp_o,
            "Kd_o": kd_o,
        }
        return {k: sp.N(sp.cancel(v.subs(subs)), 6) for k, v in exprs.items()}

    def numeric(
        self, wo_value: float, kp_value: float, kd_value: float, M_value: float
    ) -> dict[str, float]:
        """The gains as floats: Ki, Kp, Kd, Ki_o, Kp_o, Kd_o and the observer gain g (1/s)."""
        check_wo(wo_value)
        subs = {wo: wo_value, kp: kp_value, kd: kd_value, M: M_value}
        ki_o, kp_o, kd_o = self.observer_pid
        names = {
            "Ki": self.Ki,
            "Kp": self.Kp,
            "Kd": self.Kd,
            "Ki_o": ki_o,
            "Kp_o": kp_o,
            "Kd_o": kd_o,
            "observer_gain": self.observer_gain,
        }
        return {k: float(v.subs(subs)) for k, v in names.items()}

    def controller_tf(
        self, wo_value: float, kp_value: float, kd_value: float, M_value: float
    ) -> ct.TransferFunction:
        """C(s) at these numbers as a transfer function from e (m or rad) to C e (N or N m)."""
        from omr_freq.symbolic.lti import sympy_to_tf

        check_wo(wo_value)
        subs = {wo: wo_value, kp: kp_value, kd: kd_value, M: M_value}
        return sympy_to_tf(
            self.feedback, subs, name=f"C_{self.observer}", inputs="e", outputs="tau_fb"
        )


def _series_coefficients(expr: sp.Expr, n: int) -> list[sp.Expr]:
    """The first ``n`` Taylor coefficients of ``expr`` (analytic at s = 0) about s = 0."""
    ser = sp.series(expr, s, 0, n).removeO()
    return [sp.factor(sp.simplify(ser.coeff(s, i))) for i in range(n)]


@cache
def equivalent_pid(observer: str) -> EquivalentPID:
    """Derive the equivalent controller of ``observer`` with the PD (cached per process).

    Raises
    ------
    SymbolicError
        If a derived identity does not hold (the feedforward is not M s^2, or a decomposition
        does not reproduce C(s)); it would mean the derivation is wrong, so nothing is returned.
    """
    observer = check_choice("observer", observer, OBSERVERS, ignore_case=True)  # type: ignore[assignment]
    d = derive(observer)
    G_y, G_tau = d.measurement_tf_wo, d.input_tf_wo
    k = d.plant_order
    e, qd, tau = sp.symbols("e q_d tau_sym")
    q = e + qd
    y = s ** (2 - k) * q  # the measured signal: q (TESO) or s q (RESO, SESO)
    law = M * (s**2 * qd - kp * e - kd * s * e) + G_y * y + G_tau * tau - tau
    tau_sol = sp.solve(law, tau)
    if len(tau_sol) != 1:
        raise SymbolicError(f"{observer}: the control law does not determine tau uniquely")
    tau_expr = sp.expand(tau_sol[0])
    feedback = sp.factor(sp.cancel(-sp.diff(tau_expr, e)))
    feedforward = sp.factor(sp.cancel(sp.diff(tau_expr, qd)))
    if sp.simplify(feedforward - M * s**2) != 0:
        raise SymbolicError(f"{observer}: the derived feedforward {feedforward} is not M s^2")
    Ki, Kp, Kd = _series_coefficients(sp.cancel(s * feedback), 3)
    pid_poly = Kd * s**2 + Kp * s + Ki
    filt = sp.factor(sp.cancel(feedback * s / pid_poly))
    ratio = sp.cancel(s * G_tau / (1 - G_tau))
    g = sp.factor(sp.limit(ratio, s, 0))
    filt_o = sp.factor(sp.cancel(ratio / g))
    structured = M * (kp + kd * s) + M * g * (kp / s + kd + s) * filt_o
    checks = {
        "PID x filter": pid_poly / s * filt,
        "measured PD + filtered PID": structured,
    }
    for name, form in checks.items():
        if sp.simplify(sp.cancel(form - feedback)) != 0:
            raise SymbolicError(f"{observer}: the {name} form does not reproduce C(s)")
    if sp.simplify(filt.subs(s, 0) - 1) != 0 or sp.simplify(filt_o.subs(s, 0) - 1) != 0:
        raise SymbolicError(f"{observer}: a derived filter does not have unit DC gain")
    return EquivalentPID(
        observer=observer,
        feedback=feedback,
        feedforward=feedforward,
        Ki=Ki,
        Kp=Kp,
        Kd=Kd,
        filter=filt,
        observer_gain=g,
        observer_filter=filt_o,
    )
