r"""The compiled closed loop: plant, laws, trajectories and recording in one numba loop.

:func:`scara_pin.simulate` runs either engine:

* ``"reference"``: the Python loop around Pinocchio (the plant's :meth:`Plant.step` and
  the laws' ``output``), the definition of the scheme;
* ``"compiled"``: the same scheme as one compiled function (:func:`run_loop`), with the
  rigid-body dynamics of :mod:`scara_pin.compiled_dynamics` (built from the Pinocchio
  model, tested against it to 1e-12), the exact set-valued friction step of
  :func:`scara_pin.setvalued.coulomb_step`, the implicit switching kernel of
  :func:`scara_pin.setvalued.implicit_switch_kernel` and the laws written out;
* ``"auto"``: compiled where every part of the run is supported, else the reference,
  with the reason (:func:`compiled_support`).

What the compiled engine supports: robots of revolute and prismatic joints (no
continuous joint), Coulomb friction, viscous damping, joint springs and frame contacts
(:mod:`scara_pin.compiled_frames`), disturbances made of
:class:`~scara_pin.plant.Sinusoid`, :class:`~scara_pin.plant.Constant` and
:class:`~scara_pin.plant.BoundedNoise`, and controllers that *lower* themselves to a
:class:`LoweredController` (the sliding-mode tracker, the integral force law, the
computed-torque PD and the hold law of :mod:`scara_pin.controllers`, alone or stacked;
explicit or implicit; sign, unit vector or boundary layer; the one-sample estimate; the
sinusoid, constant and waypoint trajectories).  Everything else (the task-space laws, a
callable controller or disturbance, continuous joints) runs on the reference engine.

The kernels are compiled on first use and cached on disk (numba ``cache=True``): the first
run after an install pays the compilation once (about 30 s here), later processes load it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .compiled import jit
from .compiled_dynamics import (
    cholesky_into,
    cholesky_solve_into,
    compile_model,
    crba_into,
    crba_nle_into,
    rnea_into,
    unsupported_reason,
)
from .compiled_frames import compile_frame_point, point_kinematics_into
from .errors import ScaraPinError
from .model import RobotModel
from .plant import BoundedNoise, Constant, FrameContact, Plant, Sinusoid, UnilateralSpring
from .setvalued import coulomb_step_ws, implicit_switch_kernel, solve_sgn_1d

__all__ = [
    "ENGINES",
    "LAW_FORCE",
    "LAW_PD",
    "LAW_SLIDING",
    "SWITCH_BOUNDARY",
    "SWITCH_SIGN",
    "SWITCH_UNIT",
    "TRAJ_CONSTANT",
    "TRAJ_PPOLY",
    "TRAJ_SINUSOIDS",
    "EngineUnsupported",
    "LoweredController",
    "LoweredLaw",
    "LoweredTrajectory",
    "compiled_support",
    "lowered_trajectory",
    "pack_run",
    "run_loop",
]

#: The engines :func:`scara_pin.simulate` knows.
ENGINES = ("auto", "compiled", "reference")

LAW_SLIDING, LAW_FORCE, LAW_PD = 0, 1, 2
SWITCH_UNIT, SWITCH_SIGN, SWITCH_BOUNDARY = 0, 1, 2
TRAJ_SINUSOIDS, TRAJ_CONSTANT, TRAJ_PPOLY = 0, 1, 2
_SIG_SIN, _SIG_CONST, _SIG_NOISE = 0, 1, 2

# columns of the law table
_KIND, _N, _JOFF, _POFF, _TKIND, _TOFF, _TPIECES, _SW, _IMPL, _EST, _SOFF, _IQ, _FCOL = range(13)
_LAW_COLS = 13


class EngineUnsupported(ScaraPinError):
    """``engine="compiled"`` was asked for a run the compiled engine does not support."""


@dataclass(frozen=True)
class LoweredTrajectory:
    """A desired trajectory as arrays.

    Attributes
    ----------
    kind : int
        :data:`TRAJ_SINUSOIDS` (``data = a, omega, phase, offset``, ``n`` each),
        :data:`TRAJ_CONSTANT` (``data`` the ``n`` values) or :data:`TRAJ_PPOLY` (a cubic
        spline: ``data`` = the ``pieces + 1`` breakpoints, then the coefficients
        ``c[4, pieces, n]`` in C order, SciPy's ``PPoly`` layout; held outside).
    n : int
    data : numpy.ndarray
    pieces : int
    """

    kind: int
    n: int
    data: np.ndarray
    pieces: int = 0


@dataclass(frozen=True)
class LoweredLaw:
    """One joint-space law as arrays.

    Attributes
    ----------
    kind : int
        :data:`LAW_SLIDING` (``params = mu, lam, beta``, ``n`` each), :data:`LAW_FORCE`
        (``params = mu, lam, beta, gamma, k, d0, f_desired, s0 (NaN: none),
        d_desired``) or :data:`LAW_PD` (``params = kp, kd``).
    joints : numpy.ndarray of int
        Velocity indices of the law's joints.
    params : numpy.ndarray
    trajectory : LoweredTrajectory or None
    switching : int
        :data:`SWITCH_UNIT`, :data:`SWITCH_SIGN` or :data:`SWITCH_BOUNDARY`.
    implicit, estimate : bool
    boundary_layer : float
    iq : int
        Configuration index of a force law's joint (-1 otherwise).
    """

    kind: int
    joints: np.ndarray
    params: np.ndarray
    trajectory: LoweredTrajectory | None = None
    switching: int = SWITCH_SIGN
    implicit: bool = False
    estimate: bool = False
    boundary_layer: float = 0.0
    iq: int = -1


@dataclass(frozen=True)
class LoweredController:
    """A controller as the compiled engine runs it: its laws on one model.

    Attributes
    ----------
    model : RobotModel
        The controller's model.
    laws : tuple of LoweredLaw
        In the order of the controller (a ``Stack``'s order; its force laws' ``f_des``
        columns in that order).
    """

    model: RobotModel
    laws: tuple[LoweredLaw, ...]


def _signal_rows(plant: Plant, t_final: float) -> tuple[np.ndarray, np.ndarray] | str:
    """The plant's disturbance signals as arrays, or why they cannot be."""
    if plant.disturbance_function is not None:
        return "the disturbance is a Python callable w(t)"
    rows, pool = [], []
    for joint, sig in plant.disturbance_signals:
        off = len(pool)
        if type(sig) is Sinusoid:
            rows.append((_SIG_SIN, joint, off))
            pool += [sig.amplitude, sig.omega, sig.phase, sig.offset]
        elif type(sig) is Constant:
            rows.append((_SIG_CONST, joint, off))
            pool.append(sig.value)
        elif type(sig) is BoundedNoise:
            knots = sig.knots(int(max(t_final, 0.0) / sig.period) + 2)
            rows.append((_SIG_NOISE, joint, off))
            pool += [sig.period, float(knots.shape[0]), *knots.tolist()]
        else:
            return f"the disturbance signal {type(sig).__name__} is not compiled"
    return (np.array(rows, dtype=np.int64).reshape(-1, 3), np.array(pool, dtype=float))


def compiled_support(plant: Plant, controller: Any) -> str | None:
    """Why the compiled engine cannot run this plant and controller (None: it can).

    Parameters
    ----------
    plant : Plant
    controller : Law or callable

    Returns
    -------
    str or None
        One line naming the part that is not supported.
    """
    reason = unsupported_reason(plant.model.pin_model)
    if reason is not None:
        return f"the plant's robot: {reason}"
    if any(not isinstance(c, UnilateralSpring | FrameContact) for c in plant.contacts):
        return "a contact that is neither a joint spring nor a frame contact"
    if plant.disturbance_function is not None:
        return "the disturbance is a Python callable w(t)"
    for _, sig in plant.disturbance_signals:
        if type(sig) not in (Sinusoid, Constant, BoundedNoise):
            return f"the disturbance signal {type(sig).__name__} is not compiled"
    lower = getattr(controller, "lower", None)
    if lower is None:
        return f"the controller {type(controller).__name__} does not lower to the engine"
    lowered = lower()
    if isinstance(lowered, str):
        return lowered
    reason = unsupported_reason(lowered.model.pin_model)
    if reason is not None:
        return f"the controller's robot: {reason}"
    if lowered.model.nv != plant.model.nv:
        return "the controller's model and the plant's have different sizes"
    return None


def pack_run(plant: Plant, lowered: LoweredController, period: float,
             t_final: float) -> tuple[tuple, int]:
    """Arrays of the plant and the controller for :func:`run_loop`.

    Parameters
    ----------
    plant : Plant
    lowered : LoweredController
    period : float
        The control period (the implicit laws' ``T``).
    t_final : float
        End of the run (how many noise knots to draw).

    Returns
    -------
    args : tuple
        Model, plant and law arrays, in :func:`run_loop`'s order.
    n_fdes : int
        Force laws (columns of ``f_des``).
    """
    pm = compile_model(plant.model.pin_model)
    cm = compile_model(lowered.model.pin_model)
    nv = plant.model.nv
    pin_model = plant.model.pin_model
    springs = np.array([[col, pin_model.joints[pin_model.getJointId(c.joint)].idx_q,
                         plant.model.joint_index(c.joint), c.k, c.d0]
                        for col, c in enumerate(plant.contacts)
                        if isinstance(c, UnilateralSpring)], dtype=float).reshape(-1, 5)
    fc_int, fc_real, fc_path = [], [], []
    for col, c in enumerate(plant.contacts):
        if isinstance(c, FrameContact):
            fp = compile_frame_point(pin_model, pm, c.frame, c.offset)
            path, freal = fp.arrays
            fc_int.append((col, len(fc_path), len(path)))
            fc_path += [int(j) for j in path]
            fc_real.append([*freal, *c.plane_point, *c.normal, c.k, c.damping])
    frames = (np.array(fc_int, dtype=np.int64).reshape(-1, 3),
              np.array(fc_real, dtype=float).reshape(-1, 11),
              np.array(fc_path, dtype=np.int64),
              np.zeros((max([1, *(n for _, _, n in fc_int)]), 6)))
    sig = _signal_rows(plant, t_final)
    if isinstance(sig, str):
        raise EngineUnsupported(sig)
    sig_rows, sig_pool = sig
    table, jpool, ppool, tpool = [], [], [], []
    state_size, n_fdes = 0, 0
    for law in lowered.laws:
        n = len(law.joints)
        traj = law.trajectory
        row = [law.kind, n, len(jpool), len(ppool), -1, 0, 0, law.switching,
               int(law.implicit), int(law.estimate), state_size, law.iq, -1]
        jpool += [int(j) for j in law.joints]
        ppool += [float(x) for x in law.params]
        if traj is not None:
            row[_TKIND], row[_TOFF], row[_TPIECES] = traj.kind, len(tpool), traj.pieces
            tpool += [float(x) for x in traj.data]
        if law.kind == LAW_FORCE:
            row[_FCOL] = n_fdes
            n_fdes += 1
            state_size += 8
        elif law.kind == LAW_SLIDING:
            state_size += 1 + 4 * n + n * n
        table.append(row)
    state = np.zeros(max(state_size, 1))
    for row in table:  # a force law's integral: not started (NaN)
        if row[_KIND] == LAW_FORCE:
            state[row[_SOFF]] = np.nan
    lf = np.array([[law.boundary_layer] for law in lowered.laws], dtype=float).reshape(-1, 1)
    args = (
        *pm.arrays, pm.workspace(), *cm.arrays, cm.workspace(),
        plant.alpha.copy(), plant.viscous.copy(), (plant.alpha > 0.0).copy(),
        bool(np.any(plant.alpha > 0.0)), bool(np.any(plant.viscous > 0.0)), springs,
        *frames, sig_rows, sig_pool,
        np.array(table, dtype=np.int64).reshape(-1, _LAW_COLS), lf,
        np.array(jpool, dtype=np.int64), np.array(ppool, dtype=float),
        np.array(tpool, dtype=float), state, float(period),
        10 * nv + 20, _same_model(pm, cm),
    )
    return args, n_fdes


def _same_model(a: Any, b: Any) -> bool:
    """The two compiled models hold the same numbers (no model mismatch)."""
    return all(np.array_equal(x, y) for x, y in zip(a.arrays, b.arrays, strict=True))


# ----------------------------------------------------------------------------- kernels
@jit
def _signal(kind, off, pool, t):  # pragma: no cover - compiled
    if kind == _SIG_SIN:
        return pool[off] * math.sin(pool[off + 1] * t + pool[off + 2]) + pool[off + 3]
    if kind == _SIG_CONST:
        return pool[off]
    period = pool[off]
    if t < 0.0:
        t = 0.0
    x = t / period
    i = int(x)
    frac = x - i
    k0 = off + 2
    nk = int(pool[off + 1])
    if i + 1 >= nk:  # past the knots drawn for the run: hold the last
        return pool[k0 + nk - 1]
    return (1.0 - frac) * pool[k0 + i] + frac * pool[k0 + i + 1]


@jit
def _disturbance(sig_rows, sig_pool, t, w):  # pragma: no cover - compiled
    w[:] = 0.0
    for r in range(sig_rows.shape[0]):
        w[sig_rows[r, 1]] += _signal(sig_rows[r, 0], sig_rows[r, 2], sig_pool, t)


@jit
def _trajectory(kind, n, off, pieces, pool, t, qd, vd, ad):  # pragma: no cover
    if kind == TRAJ_SINUSOIDS:
        for i in range(n):
            a, w, p, o = pool[off + i], pool[off + n + i], pool[off + 2 * n + i], \
                pool[off + 3 * n + i]
            arg = w * t + p
            sn = math.sin(arg)
            qd[i] = a * sn + o
            vd[i] = a * w * math.cos(arg)
            ad[i] = -a * w * w * sn
        return
    if kind == TRAJ_CONSTANT:
        for i in range(n):
            qd[i] = pool[off + i]
            vd[i] = 0.0
            ad[i] = 0.0
        return
    x0, x1 = pool[off], pool[off + pieces]
    inside = x0 <= t <= x1
    tc = min(max(t, x0), x1)
    seg = 0
    while seg < pieces - 1 and pool[off + seg + 1] <= tc:
        seg += 1
    dx = tc - pool[off + seg]
    c0 = off + pieces + 1
    for i in range(n):
        k3 = pool[c0 + (0 * pieces + seg) * n + i]
        k2 = pool[c0 + (1 * pieces + seg) * n + i]
        k1 = pool[c0 + (2 * pieces + seg) * n + i]
        k0 = pool[c0 + (3 * pieces + seg) * n + i]
        qd[i] = ((k3 * dx + k2) * dx + k1) * dx + k0
        if inside:
            vd[i] = (3.0 * k3 * dx + 2.0 * k2) * dx + k1
            ad[i] = 6.0 * k3 * dx + 2.0 * k2
        else:
            vd[i] = 0.0
            ad[i] = 0.0


@jit
def _spd_inverse(L, Minv, Linv):  # pragma: no cover - compiled
    """``Minv = (L L^T)^-1 = L^-T L^-1`` from a lower Cholesky factor (``Linv`` work)."""
    n = L.shape[0]
    for j in range(n):  # L^-1, lower triangular, column by column
        for i in range(j):
            Linv[i, j] = 0.0
        Linv[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, n):
            acc = 0.0
            for k in range(j, i):
                acc -= L[i, k] * Linv[k, j]
            Linv[i, j] = acc / L[i, i]
    for i in range(n):
        for j in range(i, n):
            acc = 0.0
            for k in range(j, n):
                acc += Linv[k, i] * Linv[k, j]
            Minv[i, j] = acc
            Minv[j, i] = acc


@jit
def _sample(t, q, v, cj, cr, cg, ca, cws, table, lf, jpool, ppool, tpool, st, T,
            a, extra, rnea, M, tau, row_qdes, row_s, row_xi, row_fdes, buf,
            same, Mp, nle, Mwork):  # pragma: no cover - compiled
    """One controller sample: every law's command, one RNEA; -1 if a solve failed.

    With ``same`` (the controller's model is the plant's), ``Mp`` and ``nle`` are the
    mass matrix and nonlinear effects at ``(q, v)``, and the RNEA is ``Mp a + nle``.
    """
    a[:] = 0.0
    extra[:] = 0.0
    have_M = False
    if same:
        M = Mp
        have_M = True
    for li in range(table.shape[0]):
        kind, n, jo, po = table[li, _KIND], table[li, _N], table[li, _JOFF], table[li, _POFF]
        so = table[li, _SOFF]
        implicit = table[li, _IMPL] == 1
        est = table[li, _EST] == 1
        sw = table[li, _SW]
        if implicit and not have_M:
            crba_into(cj, cr, cg, ca, q, M, cws)
            have_M = True
        if kind == LAW_FORCE:
            iv = jpool[jo]
            mu, lam, beta, gamma = ppool[po], ppool[po + 1], ppool[po + 2], ppool[po + 3]
            k, d0, fd, s0 = ppool[po + 4], ppool[po + 5], ppool[po + 6], ppool[po + 7]
            d = q[table[li, _IQ]]
            dd = v[iv]
            fc = 0.5 * k * (d - d0 + abs(d - d0))
            ftilde = fc - fd
            if math.isnan(st[so]):
                st[so] = 0.0 if math.isnan(s0) else (s0 - mu * d - dd) / gamma
            else:
                st[so] = st[so] + (t - st[so + 1]) * st[so + 2]
            st[so + 1] = t
            st[so + 2] = ftilde
            s = mu * d + dd + gamma * st[so]
            a_ref = -(lam * s + gamma * ftilde + mu * dd)
            if implicit:
                m = M[iv, iv]
                om = 1.0 - T * lam
                if est and st[so + 7] == 1.0:
                    st[so + 6] = st[so + 4] * (s - om * st[so + 3]) / T + beta * st[so + 5]
                xi = solve_sgn_1d(m, m * om * s + T * st[so + 6], T * beta)[1]
                st[so + 3] = s
                st[so + 4] = m
                st[so + 5] = xi
                st[so + 7] = 1.0
            elif sw == SWITCH_BOUNDARY:
                xi = min(1.0, max(-1.0, s / lf[li, 0]))
            elif sw == SWITCH_UNIT:
                xi = s / abs(s) if s != 0.0 else 0.0
            else:
                xi = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
            a[iv] = a_ref
            extra[iv] = -beta * xi + fc
            row_qdes[iv] = ppool[po + 8]
            row_s[iv] = s
            row_xi[iv] = xi
            row_fdes[table[li, _FCOL]] = fd
            continue
        qd, vd, ad = buf[0, :n], buf[1, :n], buf[2, :n]
        _trajectory(table[li, _TKIND], n, table[li, _TOFF], table[li, _TPIECES], tpool, t,
                    qd, vd, ad)
        if kind == LAW_PD:
            for i in range(n):
                j = jpool[jo + i]
                a[j] = ad[i] - ppool[po + i] * (q[j] - qd[i]) - ppool[po + n + i] * (
                    v[j] - vd[i])
                row_qdes[j] = qd[i]
            continue
        # the sliding-mode tracker, eq. (9)
        s = buf[3, :n]
        xi = buf[4, :n]
        for i in range(n):
            j = jpool[jo + i]
            mu, lam = ppool[po + i], ppool[po + n + i]
            de = v[j] - vd[i]
            s[i] = mu * (q[j] - qd[i]) + de
            a[j] = ad[i] - mu * de - lam * s[i]
            row_qdes[j] = qd[i]
        beta = ppool[po + 2 * n:po + 3 * n]
        if implicit:
            has_prev = st[so] == 1.0
            s_prev = st[so + 1:so + 1 + n]
            M_prev = st[so + 1 + n:so + 1 + n + n * n].reshape((n, n))
            xi_prev = st[so + 1 + n + n * n:so + 1 + 2 * n + n * n]
            p_hat = st[so + 1 + 2 * n + n * n:so + 1 + 3 * n + n * n]
            status = st[so + 1 + 3 * n + n * n:so + 1 + 4 * n + n * n]
            om = buf[5, :n]
            for i in range(n):
                om[i] = 1.0 - T * ppool[po + n + i]
            if n == 1:
                j = jpool[jo]
                m = M[j, j]
                if est and has_prev:
                    p_hat[0] = M_prev[0, 0] * (s[0] - om[0] * s_prev[0]) / T + beta[0] * \
                        xi_prev[0]
                xi[0] = solve_sgn_1d(m, m * om[0] * s[0] + T * p_hat[0], T * beta[0])[1]
                s_prev[0] = s[0]
                M_prev[0, 0] = m
                xi_prev[0] = xi[0]
            else:
                Mb = Mwork[:n, :n]
                idx = jpool[jo:jo + n]
                use = est and has_prev
                code = implicit_switch_kernel(M, idx, s, s_prev, M_prev, xi_prev, om, beta,
                                              T, use, sw == SWITCH_UNIT, status, p_hat, Mb,
                                              xi)
                if code < 0:
                    return -1
                for i in range(n):
                    s_prev[i] = s[i]
                    xi_prev[i] = xi[i]
                    for k in range(n):
                        M_prev[i, k] = Mb[i, k]
            st[so] = 1.0
        elif sw == SWITCH_UNIT:
            ns = 0.0
            for i in range(n):
                ns += s[i] * s[i]
            ns = math.sqrt(ns)
            for i in range(n):
                xi[i] = s[i] / ns if ns > 0.0 else 0.0
        elif sw == SWITCH_SIGN:
            for i in range(n):
                xi[i] = 1.0 if s[i] > 0.0 else (-1.0 if s[i] < 0.0 else 0.0)
        else:
            for i in range(n):
                xi[i] = min(1.0, max(-1.0, s[i] / lf[li, 0]))
        for i in range(n):
            j = jpool[jo + i]
            extra[j] = -beta[i] * xi[i]
            row_s[j] = s[i]
            row_xi[j] = xi[i]
    if same:
        nv = q.shape[0]
        for i in range(nv):
            acc = nle[i]
            for j in range(nv):
                acc += Mp[i, j] * a[j]
            rnea[i] = acc
    else:
        rnea_into(cj, cr, cg, ca, q, v, a, rnea, cws)
    tau[:] = 0.0
    for li in range(table.shape[0]):
        n, jo = table[li, _N], table[li, _JOFF]
        pd = table[li, _KIND] == LAW_PD
        for i in range(n):
            j = jpool[jo + i]
            tau[j] = rnea[j] if pd else rnea[j] + extra[j]
    return 0


@jit
def run_loop(pj, pr, pg, pa, pws, cj, cr, cg, ca, cws, alpha, viscous, active,
             has_coulomb, has_viscous, springs, fc_int, fc_real, fc_path, fws, sig_rows,
             sig_pool, table, lf, jpool, ppool,
             tpool, st, T, max_pivots, same, q, v, tau, t0, dt, n_steps, ratio, every, lo_far,
             hi_far, T_REC, Q, V, TAU, FC, FR, W, L_QDES, L_S, L_XI, L_FDES, row_qdes, row_s,
             row_xi, row_fdes):  # pragma: no cover - compiled
    """The whole closed loop of :func:`scara_pin.simulate`, compiled.

    Same scheme, step for step: the controller sampled every ``ratio`` steps and held,
    rows kept every ``every`` steps and at the end, the plant's exact friction step, the
    divergence checks.  ``q``, ``v`` and ``tau`` (the held torque) are updated in place.

    Returns
    -------
    code : int
        0 the run reached its end; 1 the plant's friction solve failed; 2 the velocity
        became non-finite or a joint left its limits by far; 3 a law's solve failed.
    k : int
        The step at which it stopped.
    rows : int
        Rows written.
    """
    nv = v.shape[0]
    nc = FC.shape[1]
    tau[:] = 0.0
    fp_p = np.empty(3)
    fp_Jp = np.empty((3, nv))
    fp_Jw = np.empty((3, nv))
    fp_Jn = np.zeros((fc_int.shape[0], nv))
    fric = np.zeros(nv)
    w = np.zeros(nv)
    ext = np.empty(nv)
    acc = np.empty(nv)
    Minv = np.empty((nv, nv))
    v_next = np.empty(nv)
    coul = np.empty(nv)
    status = np.zeros(nv)
    contact = np.zeros(nc)
    a = np.zeros(nv)
    extra = np.zeros(nv)
    rnea = np.empty(nv)
    M = np.empty((nv, nv))
    Mp = np.empty((nv, nv))
    Mwork = np.empty((nv, nv))
    L = np.empty((nv, nv))
    nle = np.empty(nv)
    unit = np.empty((nv, nv))
    buf = np.empty((6, nv))
    cw_W, cw_A, cw_vec = np.empty((nv, nv)), np.empty((nv, nv)), np.empty((4, nv))
    cw_stuck, cw_act = np.empty(nv, np.int64), np.empty(nv, np.bool_)
    nl = L_QDES.shape[1] > 0
    ns = L_S.shape[1] > 0
    nf = L_FDES.shape[1] > 0
    r = 0
    for k in range(n_steps + 1):
        t = t0 + dt * k
        # the plant's mass matrix and nonlinear effects at (q, v), shared with the
        # controller when it has the plant's model
        crba_nle_into(pj, pr, pg, pa, q, v, Mp, nle, pws)
        if k % ratio == 0:
            if _sample(t, q, v, cj, cr, cg, ca, cws, table, lf, jpool, ppool, tpool, st, T,
                       a, extra, rnea, M, tau, row_qdes, row_s, row_xi, row_fdes, buf,
                       same, Mp, nle, Mwork) < 0:
                return 3, k, r
        keep = k % every == 0 or k == n_steps
        if keep:
            T_REC[r] = t
            Q[r] = q
            V[r] = v
            TAU[r] = tau
            if nl:
                L_QDES[r] = row_qdes
            if ns:
                L_S[r] = row_s
                L_XI[r] = row_xi
            if nf:
                L_FDES[r] = row_fdes
        # the plant's forces at (t, q, v)
        _disturbance(sig_rows, sig_pool, t, w)
        for c in range(springs.shape[0]):
            iq = int(springs[c, 1])
            contact[int(springs[c, 0])] = springs[c, 3] * (q[iq] - springs[c, 4]) \
                if q[iq] >= springs[c, 4] else 0.0
        for c in range(fc_int.shape[0]):  # a frame point against a plane, J_p^T n f
            fcol, off, length = fc_int[c, 0], fc_int[c, 1], fc_int[c, 2]
            point_kinematics_into(pj, pr, fc_path[off:off + length], fc_real[c, 0:3], q,
                                  fp_p, fp_Jp, fp_Jw, fws)
            depth = 0.0
            for i in range(3):
                depth += fc_real[c, 6 + i] * (fc_real[c, 3 + i] - fp_p[i])
            f = 0.0
            if depth > 0.0:
                rate = 0.0
                for j in range(nv):
                    jn = 0.0
                    for i in range(3):
                        jn += fc_real[c, 6 + i] * fp_Jp[i, j]
                    fp_Jn[c, j] = jn
                    rate += jn * v[j]
                f = fc_real[c, 9] * depth
                if fc_real[c, 10] > 0.0:
                    f = max(0.0, f - fc_real[c, 10] * rate)
            contact[fcol] = f
        if k == n_steps:
            FR[r] = fric
            W[r] = w
            for c in range(nc):
                FC[r, c] = contact[c]
            r += 1
            break
        for i in range(nv):
            ext[i] = tau[i] + w[i]
        for c in range(springs.shape[0]):
            ext[int(springs[c, 2])] -= contact[int(springs[c, 0])]
        for c in range(fc_int.shape[0]):
            f = contact[fc_int[c, 0]]
            if f != 0.0:
                for j in range(nv):
                    ext[j] += fp_Jn[c, j] * f
        if has_viscous:
            for i in range(nv):
                ext[i] -= viscous[i] * v[i]
        # forward dynamics by a Cholesky solve of M a = ext - nle (and M^-1 from it)
        if not cholesky_into(Mp, L):
            return 1, k, r
        for i in range(nv):
            ext[i] -= nle[i]
        cholesky_solve_into(L, ext, acc)
        if not has_coulomb:
            for i in range(nv):
                v_next[i] = v[i] + dt * acc[i]
                coul[i] = 0.0
        else:
            _spd_inverse(L, Minv, unit)
            if coulomb_step_ws(v, acc, Minv, alpha, dt, active, status, v_next, coul,
                               max_pivots, cw_W, cw_vec, cw_stuck, cw_act, cw_A) < 0:
                return 1, k, r
        for i in range(nv):
            fric[i] = coul[i] + viscous[i] * v[i] if has_viscous else coul[i]
            v[i] = v_next[i]
            q[i] = q[i] + v_next[i] * dt
        if keep:
            FR[r] = fric
            W[r] = w
            for c in range(nc):
                FC[r, c] = contact[c]
            r += 1
        total = 0.0
        for i in range(nv):
            total += v[i]
        if not math.isfinite(total):
            return 2, k, r
        if k % 16 == 15:
            for i in range(q.shape[0]):
                if q[i] < lo_far[i] or q[i] > hi_far[i]:
                    return 2, k, r
    return 0, n_steps, r


def lowered_trajectory(kind: str, n: int, description: dict[str, Any],
                       spline: Any = None) -> LoweredTrajectory | str:
    """A trajectory's arrays from its description (and its spline for waypoints).

    Parameters
    ----------
    kind : str
        ``"sinusoids"``, ``"constant"`` or ``"waypoints"``.
    n : int
    description : dict
    spline : scipy.interpolate.CubicSpline, optional
        The waypoints' spline.

    Returns
    -------
    LoweredTrajectory or str
        The arrays, or why the trajectory cannot be compiled.
    """
    if kind == "sinusoids":
        d = description
        data = np.concatenate([np.asarray(d[k], dtype=float) for k in
                               ("amplitude", "omega", "phase", "offset")])
        return LoweredTrajectory(TRAJ_SINUSOIDS, n, data)
    if kind == "constant":
        return LoweredTrajectory(TRAJ_CONSTANT, n, np.asarray(description["values"],
                                                              dtype=float))
    if kind == "waypoints" and spline is not None:
        c = np.asarray(spline.c, dtype=float)
        if c.shape[0] != 4:
            return "a waypoint spline that is not cubic"
        x = np.asarray(spline.x, dtype=float)
        return LoweredTrajectory(TRAJ_PPOLY, n, np.concatenate([x, c.ravel()]),
                                 pieces=x.shape[0] - 1)
    return f"a trajectory of type {kind!r}"
