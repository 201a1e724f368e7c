r"""The compiled closed loop: a driver and a dispatch, no law or plant-term math of its own.

This file is the *template* of the loop.  :func:`scara_pin.engines.registry.loop_module`
copies it, appends the dispatch of the kernels a run uses (one line per kind:
``if kind == 0: return _law_0(...)``) and compiles the copy, cached on disk, so that a
run compiles only what it uses and a law registered in a user's file joins the loop
without editing the package.  Imported as it is (documentation, reading), the two
dispatch functions below say that they were not generated.

What the loop does at each plant step: the plant's mass matrix and nonlinear effects
(compiled CRBA + RNEA); at a control sample, the controller's inputs (its model's mass
matrix and inverse where a law asks, each law's reference through its reference kernel,
each law's frame point through the compiled kinematics), each law's kernel, one RNEA,
the torque held; the row kept; the plant's forces (disturbance signals, joint springs,
frame contacts: the kernels of :mod:`scara_pin.plant`); the exact friction step
(:func:`scara_pin.solvers.setvalued.coulomb_step_ws`); the divergence checks.
"""

from __future__ import annotations

import math

import numpy as np

from scara_pin.engines.dynamics import (
    cholesky_into,
    cholesky_solve_into,
    crba_into,
    crba_nle_into,
    rnea_into,
)
from scara_pin.engines.frames import point_kinematics_into
from scara_pin.engines.task_kinematics import frame_inputs_into
from scara_pin.jit import jit
from scara_pin.plant.contacts import frame_contact_force, spring_force
from scara_pin.plant.signals import signal_value
from scara_pin.solvers.setvalued import coulomb_step_ws

__all__ = ["run_loop", "sample_once", "spd_inverse"]


def _law(kind, t, T, q, v, M, Minv, ref, frame, p, ip, st, so, log, lo, work, a,
         extra):  # pragma: no cover - replaced in the generated copy
    raise RuntimeError("scara_pin.engines.loop is a template: use registry.loop_module()")


def _reference(kind, t, data, n, out):  # pragma: no cover - replaced in the generated copy
    raise RuntimeError("scara_pin.engines.loop is a template: use registry.loop_module()")


@jit
def spd_inverse(L, Minv, Linv):  # pragma: no cover - compiled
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
def _controller_sample(t, q, v, c, Mp, nle, tau):  # pragma: no cover - compiled
    """One control sample of the lowered controller ``c``; the torque into ``tau``.

    With ``c.same`` (the controller's model is the plant's) ``Mp`` and ``nle`` are the
    mass matrix and nonlinear effects at ``(q, v)`` and the RNEA is ``Mp a + nle``.
    Returns 0, or ``1000 code - i`` when law ``i``'s kernel returned the negative
    ``code`` (:func:`scara_pin.engines.compiled.decode_failure`).
    """
    M = c.M
    if c.same:
        M = Mp
    elif c.need_M:
        crba_into(c.jint, c.jreal, c.grav, c.armature, q, M, c.ws)
    if c.need_Minv:
        if not cholesky_into(M, c.chol):
            return -1
        spd_inverse(c.chol, c.Minv, c.work_m)
    a = c.a
    extra = c.extra
    a[:] = 0.0
    extra[:] = 0.0
    for li in range(c.kinds.shape[0]):
        ref = c.ref[li]
        if c.ref_kind[li] >= 0:
            _reference(c.ref_kind[li], t, c.ref_pool[c.ref_off[li]:c.ref_off[li + 1]],
                       c.ref_n[li], ref)
        frame = c.frame[li]
        if c.fr_has[li]:
            frame_inputs_into(c.jint, c.jreal, c.fr_path[c.fr_off[li]:c.fr_off[li + 1]],
                              c.fr_real[li], q, v, frame, c.fr_ws)
        code = _law(c.kinds[li], t, c.T, q, v, M, c.Minv, ref, frame,
                    c.p_pool[c.p_off[li]:c.p_off[li + 1]],
                    c.ip_pool[c.ip_off[li]:c.ip_off[li + 1]],
                    c.state[c.s_off[li]:c.s_off[li + 1]],
                    c.so_pool[c.so_off[li]:c.so_off[li + 1]], c.log,
                    c.lo_pool[c.lo_off[li]:c.lo_off[li + 1]], c.work, a, extra)
        if code < 0:
            return code * 1000 - li  # the law's index travels with its code
    rnea = c.rnea
    if c.same:
        nv = q.shape[0]
        for i in range(nv):
            acc = nle[i]
            for j in range(nv):
                acc += Mp[i, j] * a[j]
            rnea[i] = acc
    else:
        rnea_into(c.jint, c.jreal, c.grav, c.armature, q, v, a, rnea, c.ws)
    for j in range(tau.shape[0]):
        tau[j] = rnea[j] + extra[j] if c.mask[j] else 0.0
    return 0


@jit
def sample_once(t, q, v, ref, tau):  # pragma: no cover - compiled
    """One control sample on the controller's own compiled model (a user's loop).

    ``ref`` holds the controller's arrays
    (:class:`~scara_pin.engines.compiled.ControllerRef`).  Returns 0 or a failed kernel's
    code (:func:`_controller_sample`); the torque is written into ``tau``.
    """
    c = ref.arrays
    crba_nle_into(c.jint, c.jreal, c.grav, c.armature, q, v, c.Mp, c.nle, c.ws)
    return _controller_sample(t, q, v, c, c.Mp, c.nle, tau)


@jit
def _plant_forces(t, q, v, p, w, contact, Jn):  # pragma: no cover - compiled
    """Disturbance, joint springs and frame contacts at ``(t, q, v)``."""
    w[:] = 0.0
    for r in range(p.sig_rows.shape[0]):
        w[p.sig_rows[r, 1]] += signal_value(p.sig_rows[r, 0], p.sig_pool, p.sig_rows[r, 2], t)
    for c in range(p.springs.shape[0]):
        contact[int(p.springs[c, 0])] = spring_force(p.springs[c, 3], p.springs[c, 4],
                                                     q[int(p.springs[c, 1])])
    nv = v.shape[0]
    for c in range(p.fc_int.shape[0]):  # a frame point against a plane, J_p^T n f
        fcol, off, length = p.fc_int[c, 0], p.fc_int[c, 1], p.fc_int[c, 2]
        point_kinematics_into(p.jint, p.jreal, p.fc_path[off:off + length], p.fc_real[c, 0:3],
                              q, p.fp_p, p.fp_Jp, p.fp_Jw, p.fws)
        depth = 0.0
        for i in range(3):
            depth += p.fc_real[c, 6 + i] * (p.fc_real[c, 3 + i] - p.fp_p[i])
        rate = 0.0
        if depth > 0.0:
            for j in range(nv):
                jn = 0.0
                for i in range(3):
                    jn += p.fc_real[c, 6 + i] * p.fp_Jp[i, j]
                Jn[c, j] = jn
                rate += jn * v[j]
        contact[fcol] = frame_contact_force(p.fc_real[c, 9], p.fc_real[c, 10], depth, rate)


@jit
def run_loop(p, c, r, q, v, tau):  # pragma: no cover - compiled
    """The whole closed loop of :func:`scara_pin.simulate`, compiled.

    ``p``: the plant's arrays, ``c``: the controller's, ``r``: the run's (clock, limits and
    the result's rows), named structures of :mod:`scara_pin.engines.compiled`.  Same
    scheme, step for step, as the reference engine: the controller sampled every
    ``r.ratio`` steps and held, rows kept every ``r.every`` steps and at the end, the
    plant's exact friction step, the divergence checks.  ``q``, ``v`` and ``tau`` (the
    held torque) are updated in place.

    Returns
    -------
    code : int
        0 the run reached its end; 1 the plant's friction solve failed; 2 the velocity
        became non-finite or a joint left its limits by far; < 0 a law's kernel failed
        (:func:`_controller_sample`).
    k : int
        The step at which it stopped.
    rows : int
        Rows written.
    """
    nv = v.shape[0]
    nc = r.FC.shape[1]
    tau[:] = 0.0
    Jn = np.zeros((p.fc_int.shape[0], nv))
    fric = np.zeros(nv)
    w = np.zeros(nv)
    ext = np.empty(nv)
    acc = np.empty(nv)
    Minv = np.empty((nv, nv))
    v_next = np.empty(nv)
    coul = np.empty(nv)
    status = np.zeros(nv)
    contact = np.zeros(nc)
    Mp = np.empty((nv, nv))
    L = np.empty((nv, nv))
    nle = np.empty(nv)
    unit = np.empty((nv, nv))
    cw_W, cw_A, cw_vec = np.empty((nv, nv)), np.empty((nv, nv)), np.empty((4, nv))
    cw_stuck, cw_act = np.empty(nv, np.int64), np.empty(nv, np.bool_)
    has_log = r.LOG.shape[1] > 0
    row = 0
    for k in range(r.n_steps + 1):
        t = r.t0 + r.dt * k
        # the plant's mass matrix and nonlinear effects at (q, v), shared with the
        # controller when it has the plant's model
        crba_nle_into(p.jint, p.jreal, p.grav, p.armature, q, v, Mp, nle, p.ws)
        if k % r.ratio == 0:
            code = _controller_sample(t, q, v, c, Mp, nle, tau)
            if code < 0:
                return code, k, row
        keep = k % r.every == 0 or k == r.n_steps
        if keep:
            r.T[row] = t
            r.Q[row] = q
            r.V[row] = v
            r.TAU[row] = tau
            if has_log:
                r.LOG[row] = c.log
        _plant_forces(t, q, v, p, w, contact, Jn)
        if k == r.n_steps:
            r.FR[row] = fric
            r.W[row] = w
            for i in range(nc):
                r.FC[row, i] = contact[i]
            row += 1
            break
        for i in range(nv):
            ext[i] = tau[i] + w[i]
        for i in range(p.springs.shape[0]):
            ext[int(p.springs[i, 2])] -= contact[int(p.springs[i, 0])]
        for i in range(p.fc_int.shape[0]):
            f = contact[p.fc_int[i, 0]]
            if f != 0.0:
                for j in range(nv):
                    ext[j] += Jn[i, j] * f
        if p.has_viscous:
            for i in range(nv):
                ext[i] -= p.viscous[i] * v[i]
        # forward dynamics by a Cholesky solve of M a = ext - nle (and M^-1 from it)
        if not cholesky_into(Mp, L):
            return 1, k, row
        for i in range(nv):
            ext[i] -= nle[i]
        cholesky_solve_into(L, ext, acc)
        if not p.has_coulomb:
            for i in range(nv):
                v_next[i] = v[i] + r.dt * acc[i]
                coul[i] = 0.0
        else:
            spd_inverse(L, Minv, unit)
            if coulomb_step_ws(v, acc, Minv, p.alpha, r.dt, p.active, status, v_next, coul,
                               p.max_pivots, cw_W, cw_vec, cw_stuck, cw_act, cw_A) < 0:
                return 1, k, row
        for i in range(nv):
            fric[i] = coul[i] + p.viscous[i] * v[i] if p.has_viscous else coul[i]
            v[i] = v_next[i]
            q[i] = q[i] + v_next[i] * r.dt
        if keep:
            r.FR[row] = fric
            r.W[row] = w
            for i in range(nc):
                r.FC[row, i] = contact[i]
            row += 1
        total = 0.0
        for i in range(nv):
            total += v[i]
        if not math.isfinite(total):
            return 2, k, row
        if k % 16 == 15:
            for i in range(q.shape[0]):
                if q[i] < r.lo_far[i] or q[i] > r.hi_far[i]:
                    return 2, k, row
    return 0, r.n_steps, row
