"""The sampled-data loop's own blocks: the bank of discrete observers, the velocity filter, the
sensor noise and the initial discrete states (see :func:`omr_freq.sim.pack.pack`).

The rivals' discretizations (the robot as built runs them at Ts like the paper's observers):

* ``tvgeso``: at sample k the loop's discrete design of its base (TESO) at the bandwidth of the
  schedule at t_k, wo(k Ts) (any design), tabulated sample by sample over the ramp and the final
  design held after it (``OBS_TABLE``). Between samples the design in use is a fixed linear map,
  so the scheduled observer is the frozen-gain design of each sample; the state is the
  estimates for every design but Tustin (whose state w mixes in A(wo): switching it per sample is
  the stated approximation).
* ``faleso``: the base's ``"zoh"`` or ``"euler"`` discretization (the design asked for) of its
  linear part, in the continuous realization's coordinates, plus the nonlinear correction
  integrated by forward Euler: z[k + 1] = A_d z[k] + B_d [y[k], tau[k]]
  + Ts G_i (fal(e[k], alpha_i, delta) - e[k]), e[k] = y[k] - q^[k]. With ``"euler"`` this is the
  forward-Euler discretization of the whole observer; with ``"zoh"`` the linear part is exact
  for held inputs. Both reduce to the base's design at alpha = 1. The direct designs and Tustin
  change the state's coordinates, where the correction has no such plain form: refused.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from omr_freq import layout as L
from omr_freq.errors import ParameterError
from omr_freq.models.block_kernels import ACT_SIZE, obs_stride
from omr_freq.observers.continuous import Observer
from omr_freq.observers.nonlinear import (
    fal_extra,
    linear_observer,
    observer_kind,
    ramp_time,
    scheduled_bandwidth,
)
from omr_freq.sim.loop_kernels import SAMP_SIZE
from omr_freq.sim.pack import (
    Packed,
    actuation_block,
    build_header,
    controller_block,
    disturbance_table,
    edges_of,
    pack,
    plant_block,
    reference_table,
    signals_of,
)
from omr_freq.sim.spec import Loop
from omr_freq.symbolic.derivation import derive

__all__ = ["pack_loop", "pack_sampled"]

Array = NDArray[np.float64]


def _initial_discrete_state(loop: Loop, parts: tuple, y0: Array) -> Array:
    """Each channel's discrete observer state at sample 0 (its estimates, as the continuous
    observer's, from the first measurement)."""
    from omr_freq.symbolic.lti import observer_ss  # python-control only for a sampled loop

    obs = linear_observer(loop.observer)
    if observer_kind(loop.observer) == L.OBS_SCHEDULED:  # the design in use at sample 0
        wo0 = float(scheduled_bandwidth(loop.observer, 0.0))
        obs = Observer(obs.name, wo0, obs.params, obs.channels, obs.q_hat0, obs.q_dot_hat0,
                       obs.F_hat0)  # fmt: skip
    s = loop.sampling
    est = obs.initial_estimates()
    z_cont = obs.initial_state(y0).reshape(len(obs.channels), obs.order)
    m_idx = derive(obs.name).spec.measured_index
    z0 = []
    for j, part in enumerate(parts):
        A = np.asarray(part.sys.A, dtype=float)
        if s.design in ("zoh", "euler"):
            z = z_cont[j]  # the continuous realization's coordinates
        elif s.design == "tustin":
            # Tustin's state w relates to z by z = (I - A_c Ts/2)^-1 (w + B_c u Ts/2); tau(0) = 0.
            cs = observer_ss(obs.name, obs.wo, obs.params, obs.channels[j], obs.tuning)
            Ac, Bc = np.asarray(cs.A, dtype=float), np.asarray(cs.B, dtype=float)
            z = (np.eye(Ac.shape[0]) - Ac * s.Ts / 2) @ z_cont[j] - Bc[:, 0] * y0[j] * s.Ts / 2
        else:
            # Direct designs: the prediction starts at the initial estimates; SESO's memory of
            # the measured error starts at the initial one, so F^[0] = F_hat0 as in continuous time.
            z = est[:, j].copy()
            if A.shape[0] > est.shape[0]:
                z = np.append(z, y0[j] - est[m_idx, j])
        z0.append(np.asarray(z, dtype=float))
    return np.concatenate(z0)


def _bank_block(loop: Loop, parts: tuple, extras: tuple = ()) -> tuple[Array, int]:
    """The discrete observers in the observer block's layout, and their order; with the PD on
    the estimates, TESO's q^ and q'^ as affine maps of its state and y[k]
    (:func:`omr_freq.discrete.estimate_maps`); ``extras``: each channel's own part of its
    kind, appended to its linear block."""
    from omr_freq.observers.discrete import estimate_maps

    rd = int(np.asarray(parts[0].sys.A).shape[0])
    out = []
    for j, part in enumerate(parts):
        A, B, C, D = (np.asarray(m, dtype=float) for m in (part.sys.A, part.sys.B, part.sys.C,
                                                          part.sys.D))  # fmt: skip
        est = np.zeros(2 * (rd + 1))
        if loop.pd_on == "estimated":
            E, E_y = estimate_maps((part,), loop.sampling.design)
            est = np.concatenate([E[0, 0], [E_y[0, 0]], E[1, 0], [E_y[1, 0]]])
        out.append(np.concatenate([
            A.ravel(), B[:, 0], B[:, 1], C[0], [D[0, 0], D[0, 1], loop.observer.M[j]], est,
        ]))  # fmt: skip
        assert out[-1].size == obs_stride(rd)
        if extras:
            out.append(extras[j])
    return np.concatenate(out), rd


def _observer_bank(loop: Loop) -> tuple[Array, int, int, tuple]:
    """The discrete observer's block, its order, its kind and the design in use at the end."""
    from omr_freq.observers.discrete import discrete_observer

    s = loop.sampling
    obs = loop.observer
    base = linear_observer(obs)
    kind = observer_kind(obs)

    def design_at(wo: float) -> tuple:
        return tuple(discrete_observer(base.name, wo, s.Ts, s.design, base.params, c,
                                       tuning=base.tuning)
                     for c in base.channels)  # fmt: skip

    parts = design_at(base.wo)
    if kind == L.OBS_FAL:
        if s.design not in ("zoh", "euler"):
            raise ParameterError(
                f"`design` = {s.design!r} cannot discretize faleso: its fal correction is "
                "integrated by forward Euler in the continuous realization's coordinates, which "
                "only 'euler' (the whole observer by forward Euler) and 'zoh' keep; use `design` "
                "= 'euler'"
            )
        extras = tuple(fal_extra(obs, j, s.Ts) for j in range(len(base.channels)))
        bank, rd = _bank_block(loop, parts, extras)
        return bank, rd, kind, parts
    if kind == L.OBS_SCHEDULED:
        n_ramp = int(np.ceil(ramp_time(obs) / s.Ts - 1e-9))  # samples before wo(k Ts) = wo
        wos = scheduled_bandwidth(obs, np.arange(n_ramp) * s.Ts)
        banks = [_bank_block(loop, design_at(float(w)))[0] for w in wos]
        last, rd = _bank_block(loop, parts)
        banks.append(last)
        head = [float(len(banks)), float(last.size)]
        return np.concatenate([head, *banks]), rd, L.OBS_TABLE, parts
    bank, rd = _bank_block(loop, parts)
    return bank, rd, L.OBS_LINEAR, parts


def pack_sampled(loop: Loop) -> Packed:
    """The sampled-data loop as kernel arrays, with its noise and initial discrete states."""
    from omr_freq.observers.discrete import check_pd_on

    s = loop.sampling
    obs = linear_observer(loop.observer)
    check_pd_on(loop.pd_on, obs.name, s.design)
    nc = len(obs.channels)
    N = loop.n_samples
    edges = edges_of(loop)
    noise = s.sensors.draw(N + 1, obs.channels, s.seed)
    x0 = np.concatenate([loop.q0, loop.q_dot0])
    q_m0 = x0[:nc] + noise.n_q[0]
    filtered = s.sensors.velocity == "filtered"
    samp = np.zeros(SAMP_SIZE)
    samp[0] = s.Ts
    xf0 = np.zeros(2 * nc)
    if filtered:
        Af, Bf, Cf, Df = s.sensors.filter_matrices(s.Ts)
        samp[1:5], samp[5:7], samp[7:9], samp[9] = Af.ravel(), Bf, Cf, Df
        # The differentiator starts at rest on q_m[0].
        xf = np.linalg.solve(np.eye(2) - Af, Bf)[:, None] * q_m0[None, :]  # (2, nc)
        xf0 = np.ascontiguousarray(xf.T).ravel()
        v_m0 = Cf @ xf + Df * q_m0
    else:
        v_m0 = x0[nc:] + noise.n_v[0]
    bank, rd, obs_kind, parts = _observer_bank(loop)
    z0 = _initial_discrete_state(loop, parts, q_m0 if obs.measured_label == "q" else v_m0)
    dsm, dpc = disturbance_table(signals_of(loop), edges)
    ctrl, kind, shared = controller_block(loop.controller)
    # The controller always sends voltages through its nominal B(theta)^-1; the robot turns them
    # into forces through its own B(theta).
    if loop.is_robot:
        act, _ = actuation_block(loop.replace(actuation="voltage"))
    else:  # a channel, or the arm's joints: the torques themselves are held
        act = np.zeros(ACT_SIZE)
    blocks = {
        "REF": reference_table(loop.reference, edges, nc),
        "DIST": np.concatenate([dsm.ravel(), dpc.ravel()]), "PLANT": plant_block(loop),
        "OBS": bank, "CTRL": ctrl, "ACT": act, "SAMP": samp,
    }  # fmt: skip
    acts = loop.actuators
    flags = {
        "H_MODE": L.MODE_SAMPLED, "H_CTRL": kind, "H_SHARED": shared, "H_ACT": L.ACT_GENERAL,
        "H_DELAY": acts.delay_samples, "H_OBS_APPLIED": int(acts.observer_input == "applied"),
        "H_VFILT": int(filtered), "H_ALG": int(s.algebraic == "delay"), "H_NSAMP": N,
        "H_RD": rd, "H_OBS": obs_kind,
    }  # fmt: skip
    ix, P = build_header(loop, edges.size - 1, rd, blocks, flags)
    return Packed(
        ix=ix, P=P, edges=edges, x0=x0, z0=z0, xf0=xf0, noise_q=noise.n_q, noise_v=noise.n_v,
        discrete_observers=parts,
    )  # fmt: skip


def _pack_any(loop: Loop) -> Packed:
    return pack_sampled(loop) if loop.sampling is not None else pack(loop)


def pack_loop(loop: Loop, tabulate: bool = True) -> Packed:
    """Any loop as kernel arrays: :func:`pack_sampled` for a sampled one, else
    :func:`~omr_freq.sim.pack.pack` (``tabulate`` as there; a sampled loop is always tabulated).

    The tabulated arrays are made once per loop (:meth:`Loop.memo`); no backend writes into them
    (an untabulated loop's ``P`` takes the signals' values as it runs, so it is made every call).
    """
    if not tabulate and loop.sampling is None:
        return pack(loop, tabulate=False)
    return loop.memo("packed", _pack_any)
