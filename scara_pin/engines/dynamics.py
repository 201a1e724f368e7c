"""Compiled rigid-body dynamics built from a Pinocchio model.

:func:`compile_model` reads a ``pinocchio.Model`` (joint tree, joint placements, joint
kinds and axes, body inertias, armature, gravity) into plain numpy arrays, a
:class:`CompiledModel`. numba kernels then compute, on those arrays only, the same
quantities as Pinocchio:

==========================  ==================================  ============================
function                    kernel (into preallocated arrays)   Pinocchio
==========================  ==================================  ============================
:func:`rnea`                :func:`rnea_into`                   ``pinocchio.rnea``
:func:`nonlinear_effects`   :func:`nonlinear_effects_into`      ``pinocchio.nonLinearEffects``
:func:`gravity`             :func:`gravity_into`                ``computeGeneralizedGravity``
:func:`crba`                :func:`crba_into`                   ``pinocchio.crba``
==========================  ==================================  ============================

and the Cholesky factor and solve of a mass matrix (:func:`cholesky_into`,
:func:`cholesky_solve_into`), the engine's forward dynamics.  The joint placements at
``q`` are one pass (:func:`placements_into`) that :func:`crba_placed_into` and
:func:`rnea_placed_into` read again: a controller computes its mass matrix and its RNEA
on one pass, and on the plant's (:func:`copy_placements`) when its model differs from
the plant's in inertias only.  The articulated-body and
``L^T L`` variants it was measured against live in ``benchmarks/dynamics_variants.py``.

The algorithms are Featherstone's ("Rigid Body Dynamics Algorithms", 2008): the
recursive Newton-Euler algorithm and the composite-rigid-body algorithm, in each joint's
local frame, with Pinocchio's conventions
(spatial vectors ordered linear then angular; ``model.armature`` added to the diagonal of
the joint-space inertia matrix, and so ``armature * a`` to the RNEA torque, as
Pinocchio's ``crba``, ``rnea`` and ``aba`` do).

Supported
---------
Fixed-base trees (serial or branched) whose joints all are one of

* revolute ``JointModelRX``, ``RY``, ``RZ``, ``RevoluteUnaligned`` (unit axis);
* prismatic ``JointModelPX``, ``PY``, ``PZ``, ``PrismaticUnaligned`` (any axis).

Not supported, and refused
--------------------------
Every other joint kind: continuous (unbounded) joints ``RUBX/RUBY/RUBZ`` and
``RevoluteUnboundedUnaligned`` (``nq = 2``, ``nv = 1``), free-flyers, planar, spherical,
translation, universal, helical, ellipsoid, composite and mimic joints. On such a model
:func:`compile_model` raises :class:`~scara_pin.errors.ModelError` naming the joint and its
kind, and :func:`unsupported_reason` returns the same message: a caller (the compiled
engine) then falls back to Pinocchio, never to a wrong answer.

Kernels
-------
The ``*_into`` kernels are ``numba.njit(cache=True, nogil=True)`` functions whose arguments
are arrays only, so a compiled loop can call them. Each takes the model's four arrays
``jint, jreal, grav, armature`` (``CompiledModel.arrays``) first, then the state, the output
array and a workspace from :meth:`CompiledModel.workspace` (``workspace_shape``); they
allocate nothing. The layouts of those arrays are described at :class:`CompiledModel`.
"""

from __future__ import annotations

import numpy as np

# the arrays' layout is written where they are built (compiled_model)
from scara_pin.engines.compiled_model import (
    _J_IQ,
    _J_IV,
    _J_KIND,
    _J_PARENT,
    _R_AXIS,
    _R_H,
    _R_IO,
    _R_MASS,
    _R_ROT,
    _R_TRANS,
    _W_A,
    _W_F,
    _W_IC,
    _W_P,
    _W_R,
    _W_S,
    _W_V,
    REVOLUTE,
    CompiledModel,
)
from scara_pin.errors import ShapeError
from scara_pin.jit import jit

try:  # the helpers are inlined into the kernels (measured: about 20 % faster)
    import numba

    _inline = numba.njit(cache=True, nogil=True, inline="always")
except ImportError:  # pragma: no cover - numba is a dependency
    _inline = jit

__all__ = [
    "cholesky_into",
    "cholesky_solve_into",
    "copy_placements",
    "crba",
    "crba_into",
    "crba_nle_into",
    "crba_placed_into",
    "gravity",
    "gravity_into",
    "nonlinear_effects",
    "nonlinear_effects_into",
    "placements_into",
    "rnea",
    "rnea_into",
    "rnea_placed_into",
]

# ---------------------------------------------------------------------------- kernels
@_inline
def _kinematics(jint, jreal, q, ws):  # pragma: no cover - compiled
    """liMi of every joint into ws[:, _W_R:_W_P + 3]."""
    nj = jint.shape[0]
    for i in range(1, nj):
        qi = q[jint[i, _J_IQ]]
        ax0 = jreal[i, _R_AXIS]
        ax1 = jreal[i, _R_AXIS + 1]
        ax2 = jreal[i, _R_AXIS + 2]
        if jint[i, _J_KIND] == REVOLUTE:
            s = np.sin(qi)
            c = np.cos(qi)
            t = 1.0 - c
            # Rodrigues: R_J = c I + s [a]x + (1 - c) a a^T
            j00 = c + t * ax0 * ax0
            j11 = c + t * ax1 * ax1
            j22 = c + t * ax2 * ax2
            j01 = t * ax0 * ax1 - s * ax2
            j10 = t * ax0 * ax1 + s * ax2
            j02 = t * ax0 * ax2 + s * ax1
            j20 = t * ax0 * ax2 - s * ax1
            j12 = t * ax1 * ax2 - s * ax0
            j21 = t * ax1 * ax2 + s * ax0
            for r in range(3):
                p0 = jreal[i, _R_ROT + 3 * r]
                p1 = jreal[i, _R_ROT + 3 * r + 1]
                p2 = jreal[i, _R_ROT + 3 * r + 2]
                ws[i, _W_R + 3 * r] = p0 * j00 + p1 * j10 + p2 * j20
                ws[i, _W_R + 3 * r + 1] = p0 * j01 + p1 * j11 + p2 * j21
                ws[i, _W_R + 3 * r + 2] = p0 * j02 + p1 * j12 + p2 * j22
                ws[i, _W_P + r] = jreal[i, _R_TRANS + r]
        else:
            d0 = ax0 * qi
            d1 = ax1 * qi
            d2 = ax2 * qi
            for r in range(3):
                p0 = jreal[i, _R_ROT + 3 * r]
                p1 = jreal[i, _R_ROT + 3 * r + 1]
                p2 = jreal[i, _R_ROT + 3 * r + 2]
                ws[i, _W_R + 3 * r] = p0
                ws[i, _W_R + 3 * r + 1] = p1
                ws[i, _W_R + 3 * r + 2] = p2
                ws[i, _W_P + r] = jreal[i, _R_TRANS + r] + p0 * d0 + p1 * d1 + p2 * d2


@_inline
def _motion_to_child(ws, i, dst, m0, m1, m2, m3, m4, m5):  # pragma: no cover
    """ws[i, dst:dst+6] = X_{i<-parent} m, m = (lin, ang) in the parent frame."""
    # child: w = R^T w_p ; l = R^T (l_p + w_p x p)
    px = ws[i, _W_P]
    py = ws[i, _W_P + 1]
    pz = ws[i, _W_P + 2]
    l0 = m0 + m4 * pz - m5 * py
    l1 = m1 + m5 * px - m3 * pz
    l2 = m2 + m3 * py - m4 * px
    for c in range(3):
        r0 = ws[i, _W_R + c]
        r1 = ws[i, _W_R + 3 + c]
        r2 = ws[i, _W_R + 6 + c]
        ws[i, dst + c] = r0 * l0 + r1 * l1 + r2 * l2
        ws[i, dst + 3 + c] = r0 * m3 + r1 * m4 + r2 * m5


@_inline
def _force_to_parent(ws, i, src, par, dst):  # pragma: no cover
    """ws[par, dst:dst+6] += X*_{parent<-i} ws[i, src:src+6]."""
    f0 = ws[i, src]
    f1 = ws[i, src + 1]
    f2 = ws[i, src + 2]
    n0 = ws[i, src + 3]
    n1 = ws[i, src + 4]
    n2 = ws[i, src + 5]
    px = ws[i, _W_P]
    py = ws[i, _W_P + 1]
    pz = ws[i, _W_P + 2]
    # f_p = R f ; n_p = R n + p x f_p
    g0 = ws[i, _W_R] * f0 + ws[i, _W_R + 1] * f1 + ws[i, _W_R + 2] * f2
    g1 = ws[i, _W_R + 3] * f0 + ws[i, _W_R + 4] * f1 + ws[i, _W_R + 5] * f2
    g2 = ws[i, _W_R + 6] * f0 + ws[i, _W_R + 7] * f1 + ws[i, _W_R + 8] * f2
    k0 = ws[i, _W_R] * n0 + ws[i, _W_R + 1] * n1 + ws[i, _W_R + 2] * n2
    k1 = ws[i, _W_R + 3] * n0 + ws[i, _W_R + 4] * n1 + ws[i, _W_R + 5] * n2
    k2 = ws[i, _W_R + 6] * n0 + ws[i, _W_R + 7] * n1 + ws[i, _W_R + 8] * n2
    ws[par, dst] += g0
    ws[par, dst + 1] += g1
    ws[par, dst + 2] += g2
    ws[par, dst + 3] += k0 + py * g2 - pz * g1
    ws[par, dst + 4] += k1 + pz * g0 - px * g2
    ws[par, dst + 5] += k2 + px * g1 - py * g0


@_inline
def _rnea_core(jint, jreal, grav, armature, q, v, a, tau, ws, use_v, use_a, use_g,
               kin=True):
    # pragma: no cover - compiled
    """RNEA with optional velocity, acceleration and gravity terms (``kin`` False: the
    joint placements of ``ws`` are already those of ``q``)."""
    nj = jint.shape[0]
    if kin:
        _kinematics(jint, jreal, q, ws)
    for i in range(1, nj):
        par = jint[i, _J_PARENT]
        iv = jint[i, _J_IV]
        if par == 0:
            if use_g:
                _motion_to_child(ws, i, _W_A, -grav[0], -grav[1], -grav[2],
                                 -grav[3], -grav[4], -grav[5])
            else:
                _motion_to_child(ws, i, _W_A, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            for k in range(6):
                ws[i, _W_V + k] = 0.0
        else:
            _motion_to_child(ws, i, _W_A, ws[par, _W_A], ws[par, _W_A + 1],
                             ws[par, _W_A + 2], ws[par, _W_A + 3], ws[par, _W_A + 4],
                             ws[par, _W_A + 5])
            if use_v:
                _motion_to_child(ws, i, _W_V, ws[par, _W_V], ws[par, _W_V + 1],
                                 ws[par, _W_V + 2], ws[par, _W_V + 3], ws[par, _W_V + 4],
                                 ws[par, _W_V + 5])
            else:
                for k in range(6):
                    ws[i, _W_V + k] = 0.0
        ax0 = jreal[i, _R_AXIS]
        ax1 = jreal[i, _R_AXIS + 1]
        ax2 = jreal[i, _R_AXIS + 2]
        off = 3 if jint[i, _J_KIND] == REVOLUTE else 0
        if use_a:
            qdd = a[iv]
            ws[i, _W_A + off] += ax0 * qdd
            ws[i, _W_A + off + 1] += ax1 * qdd
            ws[i, _W_A + off + 2] += ax2 * qdd
        if use_v:
            qd = v[iv]
            s0 = ax0 * qd
            s1 = ax1 * qd
            s2 = ax2 * qd
            # a += v_i x (S qd) with v_i the parent's part (v_i x v_i = 0 anyway)
            l0 = ws[i, _W_V]
            l1 = ws[i, _W_V + 1]
            l2 = ws[i, _W_V + 2]
            w0 = ws[i, _W_V + 3]
            w1 = ws[i, _W_V + 4]
            w2 = ws[i, _W_V + 5]
            if off == 3:  # S qd = (0, s): (l x s, w x s)
                ws[i, _W_A] += l1 * s2 - l2 * s1
                ws[i, _W_A + 1] += l2 * s0 - l0 * s2
                ws[i, _W_A + 2] += l0 * s1 - l1 * s0
                ws[i, _W_A + 3] += w1 * s2 - w2 * s1
                ws[i, _W_A + 4] += w2 * s0 - w0 * s2
                ws[i, _W_A + 5] += w0 * s1 - w1 * s0
            else:  # S qd = (s, 0): (w x s, 0)
                ws[i, _W_A] += w1 * s2 - w2 * s1
                ws[i, _W_A + 1] += w2 * s0 - w0 * s2
                ws[i, _W_A + 2] += w0 * s1 - w1 * s0
            ws[i, _W_V + off] += s0
            ws[i, _W_V + off + 1] += s1
            ws[i, _W_V + off + 2] += s2
        # f = I a + v x* (I v), I = (m, h, Io): I (l, w) = (m l + w x h, Io w + h x l)
        m = jreal[i, _R_MASS]
        h0 = jreal[i, _R_H]
        h1 = jreal[i, _R_H + 1]
        h2 = jreal[i, _R_H + 2]
        l0 = ws[i, _W_A]
        l1 = ws[i, _W_A + 1]
        l2 = ws[i, _W_A + 2]
        w0 = ws[i, _W_A + 3]
        w1 = ws[i, _W_A + 4]
        w2 = ws[i, _W_A + 5]
        f0 = m * l0 + w1 * h2 - w2 * h1
        f1 = m * l1 + w2 * h0 - w0 * h2
        f2 = m * l2 + w0 * h1 - w1 * h0
        n0 = (jreal[i, _R_IO] * w0 + jreal[i, _R_IO + 1] * w1 + jreal[i, _R_IO + 2] * w2
              + h1 * l2 - h2 * l1)
        n1 = (jreal[i, _R_IO + 3] * w0 + jreal[i, _R_IO + 4] * w1 + jreal[i, _R_IO + 5] * w2
              + h2 * l0 - h0 * l2)
        n2 = (jreal[i, _R_IO + 6] * w0 + jreal[i, _R_IO + 7] * w1 + jreal[i, _R_IO + 8] * w2
              + h0 * l1 - h1 * l0)
        if use_v:
            l0 = ws[i, _W_V]
            l1 = ws[i, _W_V + 1]
            l2 = ws[i, _W_V + 2]
            w0 = ws[i, _W_V + 3]
            w1 = ws[i, _W_V + 4]
            w2 = ws[i, _W_V + 5]
            g0 = m * l0 + w1 * h2 - w2 * h1
            g1 = m * l1 + w2 * h0 - w0 * h2
            g2 = m * l2 + w0 * h1 - w1 * h0
            k0 = (jreal[i, _R_IO] * w0 + jreal[i, _R_IO + 1] * w1 + jreal[i, _R_IO + 2] * w2
                  + h1 * l2 - h2 * l1)
            k1 = (jreal[i, _R_IO + 3] * w0 + jreal[i, _R_IO + 4] * w1
                  + jreal[i, _R_IO + 5] * w2 + h2 * l0 - h0 * l2)
            k2 = (jreal[i, _R_IO + 6] * w0 + jreal[i, _R_IO + 7] * w1
                  + jreal[i, _R_IO + 8] * w2 + h0 * l1 - h1 * l0)
            # v x* (g, k) = (w x g, w x k + l x g)
            f0 += w1 * g2 - w2 * g1
            f1 += w2 * g0 - w0 * g2
            f2 += w0 * g1 - w1 * g0
            n0 += w1 * k2 - w2 * k1 + l1 * g2 - l2 * g1
            n1 += w2 * k0 - w0 * k2 + l2 * g0 - l0 * g2
            n2 += w0 * k1 - w1 * k0 + l0 * g1 - l1 * g0
        ws[i, _W_F] = f0
        ws[i, _W_F + 1] = f1
        ws[i, _W_F + 2] = f2
        ws[i, _W_F + 3] = n0
        ws[i, _W_F + 4] = n1
        ws[i, _W_F + 5] = n2
    for i in range(nj - 1, 0, -1):
        par = jint[i, _J_PARENT]
        iv = jint[i, _J_IV]
        off = _W_F + 3 if jint[i, _J_KIND] == REVOLUTE else _W_F
        t = (jreal[i, _R_AXIS] * ws[i, off] + jreal[i, _R_AXIS + 1] * ws[i, off + 1]
             + jreal[i, _R_AXIS + 2] * ws[i, off + 2])
        if use_a:
            t += armature[iv] * a[iv]
        tau[iv] = t
        if par > 0:
            _force_to_parent(ws, i, _W_F, par, _W_F)


@jit
def rnea_into(jint, jreal, grav, armature, q, v, a, tau, ws):  # pragma: no cover
    """Inverse dynamics ``tau = M(q) a + C(q, v) v + g(q)`` into ``tau`` (a kernel).

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays``.
    q, v, a : ndarray, shape (nv,)
        Configuration, velocity, acceleration.
    tau : ndarray, shape (nv,)
        Output: the joint torques, as ``pinocchio.rnea`` (``armature * a`` included).
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten.
    """
    _rnea_core(jint, jreal, grav, armature, q, v, a, tau, ws, True, True, True)


@jit
def nonlinear_effects_into(jint, jreal, grav, armature, q, v, out, ws):  # pragma: no cover
    """Nonlinear effects ``C(q, v) v + g(q)`` into ``out`` (a kernel).

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays``.
    q, v : ndarray, shape (nv,)
        Configuration and velocity.
    out : ndarray, shape (nv,)
        Output, as ``pinocchio.nonLinearEffects``.
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten.
    """
    _rnea_core(jint, jreal, grav, armature, q, v, v, out, ws, True, False, True)


@jit
def gravity_into(jint, jreal, grav, armature, q, out, ws):  # pragma: no cover
    """Generalised gravity ``g(q)`` into ``out`` (a kernel).

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays``.
    q : ndarray, shape (nv,)
        Configuration.
    out : ndarray, shape (nv,)
        Output, as ``pinocchio.computeGeneralizedGravity``.
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten.
    """
    _rnea_core(jint, jreal, grav, armature, q, q, q, out, ws, False, False, True)


@_inline
def _crba_core(jint, jreal, armature, M, ws):  # pragma: no cover - compiled
    """CRBA on the placements already in ``ws`` (by ``_kinematics``)."""
    nj = jint.shape[0]
    n = M.shape[0]
    chain = True  # a serial chain in order writes every entry below
    for i in range(1, nj):
        if jint[i, _J_PARENT] != i - 1 or jint[i, _J_IV] != i - 1:
            chain = False
    if not chain:
        for r in range(n):  # entries of joints on different branches stay zero
            for c in range(n):
                M[r, c] = 0.0
    for i in range(1, nj):
        ws[i, _W_IC] = jreal[i, _R_MASS]
        for k in range(3):
            ws[i, _W_IC + 1 + k] = jreal[i, _R_H + k]
        for k in range(9):
            ws[i, _W_IC + 4 + k] = jreal[i, _R_IO + k]
    for i in range(nj - 1, 0, -1):
        par = jint[i, _J_PARENT]
        iv = jint[i, _J_IV]
        m = ws[i, _W_IC]
        h0 = ws[i, _W_IC + 1]
        h1 = ws[i, _W_IC + 2]
        h2 = ws[i, _W_IC + 3]
        a0 = jreal[i, _R_AXIS]
        a1 = jreal[i, _R_AXIS + 1]
        a2 = jreal[i, _R_AXIS + 2]
        # F = Ic S
        if jint[i, _J_KIND] == REVOLUTE:  # S = (0, a): (a x h, Io a)
            f0 = a1 * h2 - a2 * h1
            f1 = a2 * h0 - a0 * h2
            f2 = a0 * h1 - a1 * h0
            n0 = ws[i, _W_IC + 4] * a0 + ws[i, _W_IC + 5] * a1 + ws[i, _W_IC + 6] * a2
            n1 = ws[i, _W_IC + 7] * a0 + ws[i, _W_IC + 8] * a1 + ws[i, _W_IC + 9] * a2
            n2 = ws[i, _W_IC + 10] * a0 + ws[i, _W_IC + 11] * a1 + ws[i, _W_IC + 12] * a2
            M[iv, iv] = a0 * n0 + a1 * n1 + a2 * n2 + armature[iv]
        else:  # S = (a, 0): (m a, h x a)
            f0 = m * a0
            f1 = m * a1
            f2 = m * a2
            n0 = h1 * a2 - h2 * a1
            n1 = h2 * a0 - h0 * a2
            n2 = h0 * a1 - h1 * a0
            M[iv, iv] = a0 * f0 + a1 * f1 + a2 * f2 + armature[iv]
        ws[i, _W_F] = f0
        ws[i, _W_F + 1] = f1
        ws[i, _W_F + 2] = f2
        ws[i, _W_F + 3] = n0
        ws[i, _W_F + 4] = n1
        ws[i, _W_F + 5] = n2
        j = i
        while jint[j, _J_PARENT] > 0:
            pj = jint[j, _J_PARENT]
            for k in range(6):
                ws[pj, _W_F + k] = 0.0
            _force_to_parent(ws, j, _W_F, pj, _W_F)
            j = pj
            jv = jint[j, _J_IV]
            off = _W_F + 3 if jint[j, _J_KIND] == REVOLUTE else _W_F
            mij = (jreal[j, _R_AXIS] * ws[j, off] + jreal[j, _R_AXIS + 1] * ws[j, off + 1]
                   + jreal[j, _R_AXIS + 2] * ws[j, off + 2])
            M[iv, jv] = mij
            M[jv, iv] = mij
        if par > 0:
            # Ic_par += X^T Ic_i X with liMi = (R, p): m' = m ; h' = R h + m p ;
            # Io' = R Io R^T - [(hr p^T + p hr^T + m p p^T) - (2 hr.p + m |p|^2) I], hr = R h
            px = ws[i, _W_P]
            py = ws[i, _W_P + 1]
            pz = ws[i, _W_P + 2]
            r = ws[i, _W_R:_W_R + 9]
            hr0 = r[0] * h0 + r[1] * h1 + r[2] * h2
            hr1 = r[3] * h0 + r[4] * h1 + r[5] * h2
            hr2 = r[6] * h0 + r[7] * h1 + r[8] * h2
            # T = R Io R^T
            io = ws[i, _W_IC + 4:_W_IC + 13]
            # B = R Io (row-major), then T = B R^T
            b = ws[i, _W_S:_W_S + 9]  # scratch
            for rr in range(3):
                for cc in range(3):
                    b[3 * rr + cc] = (r[3 * rr] * io[cc] + r[3 * rr + 1] * io[3 + cc]
                                      + r[3 * rr + 2] * io[6 + cc])
            # Io' = T - [(hr p^T + p hr^T + m p p^T) - (2 hr.p + m |p|^2) I]: the diagonal
            # as sums over the two other coordinates, e_j = 2 hr_j p_j + m p_j^2, so that no
            # large term cancels (a light body far along its own joint axis keeps its
            # small inertia about that axis to full relative precision)
            e0 = 2.0 * hr0 * px + m * px * px
            e1 = 2.0 * hr1 * py + m * py * py
            e2 = 2.0 * hr2 * pz + m * pz * pz
            for rr in range(3):
                hrr = hr0 if rr == 0 else (hr1 if rr == 1 else hr2)
                prr = px if rr == 0 else (py if rr == 1 else pz)
                for cc in range(3):
                    t = (b[3 * rr] * r[3 * cc] + b[3 * rr + 1] * r[3 * cc + 1]
                         + b[3 * rr + 2] * r[3 * cc + 2])
                    if rr == cc:
                        t += (e1 + e2) if rr == 0 else ((e0 + e2) if rr == 1 else (e0 + e1))
                    else:
                        hcc = hr0 if cc == 0 else (hr1 if cc == 1 else hr2)
                        pcc = px if cc == 0 else (py if cc == 1 else pz)
                        t -= hrr * pcc + prr * hcc + m * prr * pcc
                    ws[par, _W_IC + 4 + 3 * rr + cc] += t
            ws[par, _W_IC] += m
            ws[par, _W_IC + 1] += hr0 + m * px
            ws[par, _W_IC + 2] += hr1 + m * py
            ws[par, _W_IC + 3] += hr2 + m * pz


@jit
def crba_into(jint, jreal, grav, armature, q, M, ws):  # pragma: no cover
    """Joint-space inertia matrix ``M(q)``, full and symmetric, into ``M`` (a kernel).

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays`` (``grav`` is not used).
    q : ndarray, shape (nv,)
        Configuration.
    M : ndarray, shape (nv, nv)
        Output: the mass matrix, armature on the diagonal, both triangles filled.
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten.
    """
    _kinematics(jint, jreal, q, ws)
    _crba_core(jint, jreal, armature, M, ws)


@jit
def placements_into(jint, jreal, q, ws):  # pragma: no cover - compiled
    """The joint placements at ``q`` into ``ws`` (a kernel): what the ``*_placed_into``
    kernels read.

    Parameters
    ----------
    jint, jreal : ndarray
        The model's first two arrays, ``CompiledModel.arrays``.
    q : ndarray, shape (nv,)
        Configuration.
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace: its placement columns are written, the others left.
    """
    _kinematics(jint, jreal, q, ws)


@jit
def copy_placements(src, dst):  # pragma: no cover - compiled
    """The joint placements of workspace ``src`` into workspace ``dst`` (a kernel).

    For two models with the same joints and joint placements (``jint`` and the first
    ``_R_MASS`` columns of ``jreal`` equal: they differ in inertias only) the placements
    at one ``q`` are the same numbers: one model's serve the other's ``*_placed_into``.

    Parameters
    ----------
    src, dst : ndarray, shape ``workspace_shape(njoints, nv)``
    """
    for i in range(src.shape[0]):
        for k in range(_W_P + 3):
            dst[i, _W_R + k] = src[i, _W_R + k]


@jit
def crba_placed_into(jint, jreal, armature, M, ws):  # pragma: no cover - compiled
    """:func:`crba_into` on the placements already in ``ws`` (:func:`placements_into`).

    Parameters
    ----------
    jint, jreal, armature : ndarray
        The model's arrays, ``CompiledModel.arrays``.
    M : ndarray, shape (nv, nv)
        Output: as :func:`crba_into`.
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace holding the placements at the configuration (kept), the rest
        overwritten.
    """
    _crba_core(jint, jreal, armature, M, ws)


@jit
def rnea_placed_into(jint, jreal, grav, armature, v, a, tau, ws):  # pragma: no cover
    """:func:`rnea_into` on the placements already in ``ws`` (:func:`placements_into`).

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays``.
    v, a : ndarray, shape (nv,)
        Velocity and acceleration.
    tau : ndarray, shape (nv,)
        Output: as :func:`rnea_into`.
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace holding the placements at the configuration (kept), the rest
        overwritten.
    """
    _rnea_core(jint, jreal, grav, armature, v, v, a, tau, ws, True, True, True, False)


@jit
def crba_nle_into(jint, jreal, grav, armature, q, v, M, nle, ws):  # pragma: no cover
    """The mass matrix and the nonlinear effects at ``(q, v)`` at once (a kernel).

    One kinematics pass serves both: the cost of :func:`crba_into` plus
    :func:`nonlinear_effects_into` without the second pass.

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays``.
    q, v : ndarray, shape (nv,)
    M : ndarray, shape (nv, nv)
        Output: as :func:`crba_into`.
    nle : ndarray, shape (nv,)
        Output: as :func:`nonlinear_effects_into`.
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten.
    """
    _kinematics(jint, jreal, q, ws)
    _crba_core(jint, jreal, armature, M, ws)
    _rnea_core(jint, jreal, grav, armature, q, v, v, nle, ws, True, False, True, False)


@jit
def cholesky_into(M, L):  # pragma: no cover - compiled
    """Cholesky factor ``M = L L^T`` of a symmetric positive-definite matrix (a kernel).

    Parameters
    ----------
    M : ndarray, shape (n, n)
        The matrix; only its lower triangle is read. May be the same array as ``L``.
    L : ndarray, shape (n, n)
        Output: the lower-triangular factor (the strict upper triangle is not written).

    Returns
    -------
    bool
        False if a pivot was not positive (``L`` is then incomplete).
    """
    n = M.shape[0]
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return False
        d = np.sqrt(d)
        L[j, j] = d
        inv = 1.0 / d
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s * inv
    return True


@jit
def cholesky_solve_into(L, b, x):  # pragma: no cover - compiled
    """Solve ``L L^T x = b`` with a factor from :func:`cholesky_into` (a kernel).

    Parameters
    ----------
    L : ndarray, shape (n, n)
        Lower-triangular Cholesky factor.
    b : ndarray, shape (n,)
        Right-hand side.
    x : ndarray, shape (n,)
        Output; may be the same array as ``b``.
    """
    n = L.shape[0]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]


# ---------------------------------------------------------------------------- wrappers
def _vec(cm: CompiledModel, x: np.ndarray, name: str) -> np.ndarray:
    arr = np.ascontiguousarray(x, dtype=float)
    if arr.shape != (cm.nv,):
        raise ShapeError(f"{name} must have shape ({cm.nv},), got {np.shape(x)}")
    return arr


def rnea(cm: CompiledModel, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Inverse dynamics, as ``pinocchio.rnea`` (gravity and ``armature * a`` included).

    Parameters
    ----------
    cm : CompiledModel
    q, v, a : array_like, shape (nv,)
        Configuration, velocity, acceleration.

    Returns
    -------
    ndarray, shape (nv,)
        Joint torques ``M(q) a + C(q, v) v + g(q)``.
    """
    out = np.empty(cm.nv)
    rnea_into(*cm.arrays, _vec(cm, q, "q"), _vec(cm, v, "v"), _vec(cm, a, "a"), out,
              cm.workspace())
    return out


def nonlinear_effects(cm: CompiledModel, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Nonlinear effects, as ``pinocchio.nonLinearEffects``.

    Parameters
    ----------
    cm : CompiledModel
    q, v : array_like, shape (nv,)
        Configuration and velocity.

    Returns
    -------
    ndarray, shape (nv,)
        ``C(q, v) v + g(q)``, the RNEA torque at zero acceleration.
    """
    out = np.empty(cm.nv)
    nonlinear_effects_into(*cm.arrays, _vec(cm, q, "q"), _vec(cm, v, "v"), out,
                           cm.workspace())
    return out


def gravity(cm: CompiledModel, q: np.ndarray) -> np.ndarray:
    """Generalised gravity, as ``pinocchio.computeGeneralizedGravity``.

    Parameters
    ----------
    cm : CompiledModel
    q : array_like, shape (nv,)
        Configuration.

    Returns
    -------
    ndarray, shape (nv,)
        ``g(q)``, the RNEA torque at zero velocity and acceleration.
    """
    out = np.empty(cm.nv)
    gravity_into(*cm.arrays, _vec(cm, q, "q"), out, cm.workspace())
    return out


def crba(cm: CompiledModel, q: np.ndarray) -> np.ndarray:
    """Joint-space inertia matrix, as ``pinocchio.crba`` but with both triangles filled.

    Parameters
    ----------
    cm : CompiledModel
    q : array_like, shape (nv,)
        Configuration.

    Returns
    -------
    ndarray, shape (nv, nv)
        ``M(q)``, symmetric, ``armature`` on the diagonal.
    """
    out = np.empty((cm.nv, cm.nv))
    crba_into(*cm.arrays, _vec(cm, q, "q"), out, cm.workspace())
    return out
