r"""The compiled closed loop: a driver and a dispatch, no law or plant-term math of its own.

This file is the *template* of the loop.  :func:`scara_pin.engines.registry.loop_module`
copies it, appends the dispatch of the kernels a run uses (one line per kind:
``if kind == 0: return _law_0(...)``) and compiles the copy, cached on disk, so that a
run compiles only what it uses and a law registered in a user's file joins the loop
without editing the package.  Imported as it is (documentation, reading), the two
dispatch functions below say that they were not generated.

What the loop does at each plant step: the plant's mass matrix and nonlinear effects
(compiled CRBA + RNEA, or the same as straight-line code of the plant's structure); at a
control sample, the controller's inputs (its model's mass matrix and inverse where a law
asks, each law's reference through its reference kernel, each law's frame point through
the compiled kinematics), each law's kernel, one RNEA, the torque held; the row kept;
the plant's forces (disturbance signals, joint springs, frame contacts: the kernels of
:mod:`scara_pin.plant`); the exact friction step
(:func:`scara_pin.solvers.setvalued.coulomb_step_ws`); the divergence checks.
"""

from __future__ import annotations

import math

from scara_pin.engines.dynamics import (
    cholesky_into,
    cholesky_solve_into,
    copy_placements,
    crba_nle_into,
    crba_placed_into,
    placements_into,
    rnea_placed_into,
)
from scara_pin.engines.frames import point_kinematics_into
from scara_pin.engines.task_kinematics import frame_inputs_into
from scara_pin.jit import (  # noqa: F401 - inline_jit: the generated dispatch
    call_address,
    inline_jit,
    jit,
    unowned,
)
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


# The loop reads its named structures' fields as plain local arrays, unpacked once: a
# numba tuple handed to a function, even an inlined one, has each of its arrays'
# reference counts raised and lowered at every call (measured: 0.45 us for the
# controller's 43 arrays, more than a sample's own work), while a local array costs
# nothing.  The markers __C__ / __P__ (the fields of ControllerArrays / PlantArrays),
# __c__ / __p__ (the same names with the prefix c_ / p_), __u_c__ / __u_p__ (each of
# those as unowned(c_name)), __WORK__ and __u_WORK__ (the fields of LoopWork, as they
# are and as unowned(name)) are written out by
# scara_pin.engines.registry.loop_module from the structures' field lists, the one place
# that names them; the line "# __SAMPLE__" is replaced by the body of
# _controller_sample below (between its two marker lines), so that the one definition of
# a control sample serves the closed loop and the session without a call.


def _controller_sample(t, q, v, tau, M_plant, nle_plant, ws_plant):  # pragma: no cover
    """One control sample of the lowered controller (the block each sample runs).

    Sets ``code``: 0, or ``1000 code - i`` when law ``i``'s kernel returned the negative
    ``code`` (:func:`scara_pin.engines.compiled.decode_failure`), -1000 when ``M`` is not
    positive definite.  With ``c_same`` (the controller's model is the plant's)
    ``M_plant`` and ``nle_plant`` are the mass matrix and nonlinear effects at ``(q, v)``
    and the RNEA is ``M_plant a + nle_plant``; otherwise the controller's mass matrix and
    RNEA are computed on one pass of its joint placements, copied from the plant's
    workspace ``ws_plant`` when ``c_same_kin`` (the two models differ in inertias only).
    The torque goes into ``tau``.  The laws read ``M`` and ``Minv`` and never write them
    (with ``c_same`` they are the plant's, and so are the factor and inverse).
    """
    # ---- begin sample
    code = 0
    M_law = c_M
    if c_same:
        M_law = M_plant
    else:  # one pass of the joint placements at q serves its CRBA and its RNEA
        if c_same_kin:
            copy_placements(ws_plant, c_ws)
        else:
            placements_into(c_jint, c_jreal, q, c_ws)
        if c_need_M:
            crba_placed_into(c_jint, c_jreal, c_armature, M_law, c_ws)
    if c_need_Minv:
        if cholesky_into(M_law, c_chol):
            spd_inverse(c_chol, c_Minv, c_work_m)
        else:
            code = -1000
    if code == 0:
        c_a[:] = 0.0
        c_extra[:] = 0.0
        for li in range(c_kinds.shape[0]):
            ref_li = c_ref[li]
            if c_ref_kind[li] >= 0:
                _reference(c_ref_kind[li], t, c_ref_pool[c_ref_off[li]:c_ref_off[li + 1]],
                           c_ref_n[li], ref_li)
            frame_li = c_frame[li]
            if c_fr_has[li]:
                frame_inputs_into(c_jint, c_jreal, c_fr_path[c_fr_off[li]:c_fr_off[li + 1]],
                                  c_fr_real[li], q, v, frame_li, c_fr_ws)
            code = _law(c_kinds[li], t, c_T, q, v, M_law, c_Minv, ref_li, frame_li,
                        c_p_pool[c_p_off[li]:c_p_off[li + 1]],
                        c_ip_pool[c_ip_off[li]:c_ip_off[li + 1]],
                        c_state[c_s_off[li]:c_s_off[li + 1]],
                        c_so_pool[c_so_off[li]:c_so_off[li + 1]], c_log,
                        c_lo_pool[c_lo_off[li]:c_lo_off[li + 1]], c_work, c_a, c_extra)
            if code < 0:
                code = code * 1000 - li  # the law's index travels with its code
                break
    if code == 0:
        if c_same:
            for i in range(q.shape[0]):
                acc_i = nle_plant[i]
                for j in range(q.shape[0]):
                    acc_i += M_plant[i, j] * c_a[j]
                c_rnea[i] = acc_i
        else:
            rnea_placed_into(c_jint, c_jreal, c_grav, c_armature, v, c_a, c_rnea, c_ws)
        for j in range(tau.shape[0]):
            tau[j] = c_rnea[j] + c_extra[j] if c_mask[j] else 0.0
    # ---- end sample
    return code


@jit
def sample_once(t, q, v, ref, tau):  # pragma: no cover - compiled
    """One control sample on the controller's own compiled model (a user's loop).

    ``ref`` holds the controller's arrays
    (:class:`~scara_pin.engines.compiled.ControllerRef`).  Returns 0 or a failed kernel's
    code (:func:`_controller_sample`); the torque is written into ``tau``.
    """
    (__c__,) = ref.arrays
    M_plant, nle_plant = c_Mp, c_nle
    ws_plant = c_ws  # noqa: F841 - read by the sample written in below
    crba_nle_into(c_jint, c_jreal, c_grav, c_armature, q, v, M_plant, nle_plant, c_ws)
    # __SAMPLE__
    return code


@jit
def run_loop(p, c, r, q, v, tau):  # pragma: no cover - compiled
    """The whole closed loop of :func:`scara_pin.simulate`, compiled.

    ``p``: the plant's arrays, ``c``: the controller's, ``r``: the run's (clock, limits and
    the result's rows), named structures of :mod:`scara_pin.engines.compiled`.  Same
    scheme, step for step, as the reference engine: the controller sampled every
    ``ratio`` steps and held, rows kept every ``every`` steps and at the end, the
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
    (__p__,) = p
    (__c__,) = c
    t0, dt, n_steps, ratio, every, lo_far, hi_far, T_REC, Q, V, TAU, FC, FR, W, LOG, wk = r
    (__WORK__,) = wk  # LoopWork, made by the caller
    # the arguments' arrays as views whose references are not counted (scara_pin.jit.
    # unowned: 40 % of the loop's time was the counts); the caller holds the arrays
    # until the loop returns, and the loop neither returns nor keeps any of them
    (__p__,) = (__u_p__,)  # noqa: F841 - written out by loop_module
    (__c__,) = (__u_c__,)  # noqa: F841
    (__WORK__,) = (__u_WORK__,)  # noqa: F841
    lo_far, hi_far, T_REC, Q, V, TAU = (unowned(lo_far), unowned(hi_far), unowned(T_REC),
                                        unowned(Q), unowned(V), unowned(TAU))
    FC, FR, W, LOG = unowned(FC), unowned(FR), unowned(W), unowned(LOG)
    q, v, tau = unowned(q), unowned(v), unowned(tau)
    nv = v.shape[0]
    nc = FC.shape[1]
    tau[:] = 0.0
    has_log = LOG.shape[1] > 0
    ws_plant = p_ws  # noqa: F841 - read by the sample written in below
    dyn_address = p_dyn[0]
    row = 0
    # k % ratio == 0 and k % every == 0 as counters (no integer division each step)
    since_sample = 0
    since_row = 0
    for k in range(n_steps + 1):
        t = t0 + dt * k
        # the plant's mass matrix and nonlinear effects at (q, v), shared with the
        # controller when it has the plant's model: the straight-line code of the plant's
        # structure when it is built (scara_pin.engines.straight_line: the same numbers,
        # its joint placements left in p_ws as well), else the generic kernel
        if dyn_address != 0:
            call_address(dyn_address, (p_jreal, p_armature, q, v, M_plant, nle_plant, p_ws))
        else:
            crba_nle_into(p_jint, p_jreal, p_grav, p_armature, q, v, M_plant, nle_plant,
                          p_ws)
        # the controller factored and inverted M_plant at this step: the plant's too
        shared = False
        sample_now = since_sample == 0
        since_sample = since_sample + 1 if since_sample + 1 < ratio else 0
        if sample_now:
            # __SAMPLE__
            if code < 0:
                return code, k, row
            shared = c_same and c_need_Minv
        keep = since_row == 0 or k == n_steps
        since_row = since_row + 1 if since_row + 1 < every else 0
        if keep:
            T_REC[row] = t
            Q[row] = q
            V[row] = v
            TAU[row] = tau
            if has_log:
                LOG[row] = c_log
        # the plant's forces at (t, q, v): disturbance signals, joint springs, frame
        # contacts (a frame point against a plane, J_p^T n f)
        w[:] = 0.0
        for i in range(p_sig_rows.shape[0]):
            w[p_sig_rows[i, 1]] += signal_value(p_sig_rows[i, 0], p_sig_pool,
                                                p_sig_rows[i, 2], t)
        for i in range(p_springs.shape[0]):
            contact[int(p_springs[i, 0])] = spring_force(p_springs[i, 3], p_springs[i, 4],
                                                         q[int(p_springs[i, 1])])
        for i in range(p_fc_int.shape[0]):
            fcol, off, length = p_fc_int[i, 0], p_fc_int[i, 1], p_fc_int[i, 2]
            point_kinematics_into(p_jint, p_jreal, p_fc_path[off:off + length],
                                  p_fc_real[i, 0:3], q, p_fp_p, p_fp_Jp, p_fp_Jw, p_fws)
            depth = 0.0
            for d in range(3):
                depth += p_fc_real[i, 6 + d] * (p_fc_real[i, 3 + d] - p_fp_p[d])
            rate = 0.0
            if depth > 0.0:
                for j in range(nv):
                    jn = 0.0
                    for d in range(3):
                        jn += p_fc_real[i, 6 + d] * p_fp_Jp[d, j]
                    Jn[i, j] = jn
                    rate += jn * v[j]
            contact[fcol] = frame_contact_force(p_fc_real[i, 9], p_fc_real[i, 10], depth, rate)
        if k == n_steps:
            FR[row] = fric
            W[row] = w
            for i in range(nc):
                FC[row, i] = contact[i]
            row += 1
            break
        for i in range(nv):
            ext[i] = tau[i] + w[i]
        for i in range(p_springs.shape[0]):
            ext[int(p_springs[i, 2])] -= contact[int(p_springs[i, 0])]
        for i in range(p_fc_int.shape[0]):
            f = contact[p_fc_int[i, 0]]
            if f != 0.0:
                for j in range(nv):
                    ext[j] += Jn[i, j] * f
        if p_has_viscous:
            for i in range(nv):
                ext[i] -= p_viscous[i] * v[i]
        # forward dynamics by a Cholesky solve of M a = ext - nle (and M^-1 from it)
        fac, inv = L, Minv
        if shared:  # the same function on the same matrix: the same numbers
            fac, inv = c_chol, c_Minv
        elif not cholesky_into(M_plant, L):
            return 1, k, row
        for i in range(nv):
            ext[i] -= nle_plant[i]
        cholesky_solve_into(fac, ext, acc)
        if not p_has_coulomb:
            for i in range(nv):
                v_next[i] = v[i] + dt * acc[i]
                coul[i] = 0.0
        else:
            if not shared:
                spd_inverse(fac, inv, unit)
            if coulomb_step_ws(v, acc, inv, p_alpha, dt, p_active, status, v_next, coul,
                               p_max_pivots, cw_W, cw_vec, cw_stuck, cw_act, cw_A) < 0:
                return 1, k, row
        for i in range(nv):
            fric[i] = coul[i] + p_viscous[i] * v[i] if p_has_viscous else coul[i]
            v[i] = v_next[i]
            q[i] = q[i] + v_next[i] * dt
        if keep:
            FR[row] = fric
            W[row] = w
            for i in range(nc):
                FC[row, i] = contact[i]
            row += 1
        total = 0.0
        for i in range(nv):
            total += v[i]
        if not math.isfinite(total):
            return 2, k, row
        if (k & 15) == 15:
            for i in range(q.shape[0]):
                if q[i] < lo_far[i] or q[i] > hi_far[i]:
                    return 2, k, row
    return 0, n_steps, row
