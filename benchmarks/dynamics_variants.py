"""Compiled forward dynamics and M^-1 variants the engine does not use: the benchmark's
alternatives to its Cholesky solve (``python benchmarks/bench_compiled_dynamics.py``).

The compiled engine solves ``M a = tau - nle`` by a Cholesky factor of the CRBA's mass
matrix (:func:`scara_pin.engines.dynamics.cholesky_into`); these are the alternatives it
was measured against (Featherstone's articulated-body algorithm, the sparse ``L^T L``
factor of the tree, ABA from CRBA), each tested against Pinocchio to 1e-12 in
``tests/test_compiled_dynamics.py``.  They live here, out of the library.
"""

from __future__ import annotations

import numpy as np

# the kernels' building blocks and the arrays' layout, shared with the library's kernels
from scara_pin.engines.compiled_model import (
    _J_IV,
    _J_KIND,
    _J_PARENT,
    _R_AXIS,
    _R_H,
    _R_IO,
    _R_MASS,
    _W_A,
    _W_C,
    _W_DINV,
    _W_F,
    _W_IA,
    _W_P,
    _W_PA,
    _W_R,
    _W_S,
    _W_U,
    _W_UU,
    _W_V,
    REVOLUTE,
    WS_FIXED_COLS,
    CompiledModel,
)
from scara_pin.engines.dynamics import (
    _crba_core,
    _force_to_parent,
    _inline,
    _kinematics,
    _motion_to_child,
    _rnea_core,
    _vec,
)
from scara_pin.jit import jit

__all__ = [
    "aba",
    "aba_articulated_into",
    "aba_crba_into",
    "aba_into",
    "ltl_into",
    "ltl_solve_into",
    "minverse",
    "minverse_articulated_into",
    "minverse_into",
    "minverse_ltl_into",
]


@jit
def ltl_into(jint, M):  # pragma: no cover - compiled
    """Factor a joint-space inertia matrix as ``M = L^T L``, from the leaves (a kernel).

    Featherstone's LTL factorisation (RBDA, section 6.5): ``L`` is lower triangular with
    the sparsity of the kinematic tree, and eliminating the leaves first keeps the
    pivots those of the articulated-body algorithm, so a light distal body (a small pivot)
    costs no accuracy, unlike a Cholesky factorisation from the root.

    Parameters
    ----------
    jint : ndarray of int64
        The model's ``jint`` (parents and velocity indices).
    M : ndarray, shape (nv, nv)
        Input ``M(q)`` (lower triangle read); output ``L`` in its lower triangle
        (the strict upper triangle is left as it was).

    Returns
    -------
    bool
        False if a pivot was not positive (``M`` is then partly overwritten).
    """
    nj = jint.shape[0]
    for k in range(nj - 1, 0, -1):
        kv = jint[k, _J_IV]
        d = M[kv, kv]
        if not d > 0.0:
            return False
        d = np.sqrt(d)
        M[kv, kv] = d
        inv = 1.0 / d
        i = jint[k, _J_PARENT]
        while i > 0:
            M[kv, jint[i, _J_IV]] *= inv
            i = jint[i, _J_PARENT]
        i = jint[k, _J_PARENT]
        while i > 0:
            iv = jint[i, _J_IV]
            lki = M[kv, iv]
            j = i
            while j > 0:
                jv = jint[j, _J_IV]
                M[iv, jv] -= lki * M[kv, jv]
                j = jint[j, _J_PARENT]
            i = jint[i, _J_PARENT]
    return True


@jit
def ltl_solve_into(jint, L, b, x):  # pragma: no cover - compiled
    """Solve ``L^T L x = b`` with a factor from :func:`ltl_into` (a kernel).

    Parameters
    ----------
    jint : ndarray of int64
        The model's ``jint``.
    L : ndarray, shape (nv, nv)
        The factor, in the lower triangle.
    b : ndarray, shape (nv,)
        Right-hand side.
    x : ndarray, shape (nv,)
        Output; may be the same array as ``b``.
    """
    nj = jint.shape[0]
    for k in range(b.shape[0]):
        x[k] = b[k]
    for k in range(nj - 1, 0, -1):  # L^T y = b, from the leaves
        kv = jint[k, _J_IV]
        y = x[kv] / L[kv, kv]
        x[kv] = y
        i = jint[k, _J_PARENT]
        while i > 0:
            x[jint[i, _J_IV]] -= L[kv, jint[i, _J_IV]] * y
            i = jint[i, _J_PARENT]
    for k in range(1, nj):  # L x = y, from the root
        kv = jint[k, _J_IV]
        s = x[kv]
        i = jint[k, _J_PARENT]
        while i > 0:
            s -= L[kv, jint[i, _J_IV]] * x[jint[i, _J_IV]]
            i = jint[i, _J_PARENT]
        x[kv] = s / L[kv, kv]


@jit
def aba_crba_into(jint, jreal, grav, armature, q, v, tau, a, ws):  # pragma: no cover
    """Forward dynamics by ``M(q) a = tau - nle(q, v)``: RNEA, CRBA and LTL (a kernel).

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays``.
    q, v, tau : ndarray, shape (nv,)
        Configuration, velocity, joint torques.
    a : ndarray, shape (nv,)
        Output: the acceleration, as ``pinocchio.aba``.
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten; afterwards ``ws[1:, WS_FIXED_COLS:]`` holds the
        :func:`ltl_into` factor of ``M(q)`` in its lower triangle.
    """
    n = a.shape[0]
    _rnea_core(jint, jreal, grav, armature, q, v, v, a, ws, True, False, True)
    L = ws[1:, WS_FIXED_COLS:]
    _crba_core(jint, jreal, armature, L, ws)
    for i in range(n):
        a[i] = tau[i] - a[i]
    ltl_into(jint, L)
    ltl_solve_into(jint, L, a, a)


@_inline
def _inertia6_to_parent(ws, i, par):  # pragma: no cover - compiled
    """IA_par += X^T Ia_i X, Ia_i = ws[i, _W_IA] (6x6), liMi = (R, p) of joint i."""
    ia = ws[i, _W_IA:_W_IA + 36]
    out = ws[par, _W_IA:_W_IA + 36]
    r = ws[i, _W_R:_W_R + 9]
    tmp = ws[i, _W_S:_W_S + 9]
    blk = ws[i, _W_S + 9:_W_S + 36]  # A', B', C' (rotated blocks), row-major 3x3 each
    for b in range(3):  # A (lin-lin), B (lin-ang), C (ang-ang)
        ro = 3 if b == 2 else 0  # first row and column of the block
        co = 0 if b == 0 else 3
        # tmp = R X_b
        for rr in range(3):
            for cc in range(3):
                tmp[3 * rr + cc] = (r[3 * rr] * ia[6 * ro + co + cc]
                                    + r[3 * rr + 1] * ia[6 * (ro + 1) + co + cc]
                                    + r[3 * rr + 2] * ia[6 * (ro + 2) + co + cc])
        # X_b' = tmp R^T
        for rr in range(3):
            for cc in range(3):
                blk[9 * b + 3 * rr + cc] = (tmp[3 * rr] * r[3 * cc]
                                            + tmp[3 * rr + 1] * r[3 * cc + 1]
                                            + tmp[3 * rr + 2] * r[3 * cc + 2])
    px = ws[i, _W_P]
    py = ws[i, _W_P + 1]
    pz = ws[i, _W_P + 2]
    # B'' = B' - A' P : row r of (A' P) = a_r x p
    for rr in range(3):
        a0 = blk[3 * rr]
        a1 = blk[3 * rr + 1]
        a2 = blk[3 * rr + 2]
        tmp[3 * rr] = blk[9 + 3 * rr] - (a1 * pz - a2 * py)
        tmp[3 * rr + 1] = blk[9 + 3 * rr + 1] - (a2 * px - a0 * pz)
        tmp[3 * rr + 2] = blk[9 + 3 * rr + 2] - (a0 * py - a1 * px)
    # C'' = C' + P B' + (P B')^T - P A' P = C' + P B'' + (P B')^T, as P B'' = P B' - P A' P
    for cc in range(3):
        # column cc of P B'' = p x B''[:, cc] ; column cc of P B' = p x B'[:, cc]
        b0 = tmp[cc]
        b1 = tmp[3 + cc]
        b2 = tmp[6 + cc]
        e0 = blk[9 + cc]
        e1 = blk[9 + 3 + cc]
        e2 = blk[9 + 6 + cc]
        # P B'' into scratch 36..45 (A' in blk[0:9] is still needed)
        ws[i, _W_S + 36 + cc] = py * b2 - pz * b1
        ws[i, _W_S + 39 + cc] = pz * b0 - px * b2
        ws[i, _W_S + 42 + cc] = px * b1 - py * b0
        # (P B')^T into C': row cc of (P B')^T is column cc of P B'
        q0 = py * e2 - pz * e1
        q1 = pz * e0 - px * e2
        q2 = px * e1 - py * e0
        blk[18 + 3 * cc] += q0
        blk[18 + 3 * cc + 1] += q1
        blk[18 + 3 * cc + 2] += q2
    for rr in range(3):
        for cc in range(3):
            out[6 * rr + cc] += blk[3 * rr + cc]
            out[6 * rr + cc + 3] += tmp[3 * rr + cc]
            out[6 * (rr + 3) + cc] += tmp[3 * cc + rr]
            out[6 * (rr + 3) + cc + 3] += blk[18 + 3 * rr + cc] + ws[i, _W_S + 36 + 3 * rr + cc]


@_inline
def _init_ia(jreal, ws, i):  # pragma: no cover - compiled
    """ws[i, _W_IA] = the body's spatial inertia [[m 1, -[h]x], [[h]x, Io]], 6x6."""
    m = jreal[i, _R_MASS]
    h0 = jreal[i, _R_H]
    h1 = jreal[i, _R_H + 1]
    h2 = jreal[i, _R_H + 2]
    ia = ws[i, _W_IA:_W_IA + 36]
    for r in range(3):
        for c in range(3):
            ia[6 * r + c] = m if r == c else 0.0
            ia[6 * (r + 3) + c + 3] = jreal[i, _R_IO + 3 * r + c]
    ia[3] = 0.0
    ia[4] = h2
    ia[5] = -h1
    ia[9] = -h2
    ia[10] = 0.0
    ia[11] = h0
    ia[15] = h1
    ia[16] = -h0
    ia[17] = 0.0
    for r in range(3):
        for c in range(3):
            ia[6 * (r + 3) + c] = ia[6 * c + r + 3]  # [h]x = (-[h]x)^T


@jit
def aba_articulated_into(jint, jreal, grav, armature, q, v, tau, a, ws):  # pragma: no cover
    """Forward dynamics by the articulated-body algorithm (a kernel; also ``aba_into``).

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays``.
    q, v, tau : ndarray, shape (nv,)
        Configuration, velocity, joint torques.
    a : ndarray, shape (nv,)
        Output: the acceleration, as ``pinocchio.aba``.
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten.
    """
    nj = jint.shape[0]
    _kinematics(jint, jreal, q, ws)
    # pass 1: velocities, bias accelerations c, IA = I, pA = v x* I v
    for i in range(1, nj):
        par = jint[i, _J_PARENT]
        if par == 0:
            for k in range(6):
                ws[i, _W_V + k] = 0.0
        else:
            _motion_to_child(ws, i, _W_V, ws[par, _W_V], ws[par, _W_V + 1],
                             ws[par, _W_V + 2], ws[par, _W_V + 3], ws[par, _W_V + 4],
                             ws[par, _W_V + 5])
        ax0 = jreal[i, _R_AXIS]
        ax1 = jreal[i, _R_AXIS + 1]
        ax2 = jreal[i, _R_AXIS + 2]
        qd = v[jint[i, _J_IV]]
        s0 = ax0 * qd
        s1 = ax1 * qd
        s2 = ax2 * qd
        l0 = ws[i, _W_V]
        l1 = ws[i, _W_V + 1]
        l2 = ws[i, _W_V + 2]
        w0 = ws[i, _W_V + 3]
        w1 = ws[i, _W_V + 4]
        w2 = ws[i, _W_V + 5]
        if jint[i, _J_KIND] == REVOLUTE:
            ws[i, _W_C] = l1 * s2 - l2 * s1
            ws[i, _W_C + 1] = l2 * s0 - l0 * s2
            ws[i, _W_C + 2] = l0 * s1 - l1 * s0
            ws[i, _W_C + 3] = w1 * s2 - w2 * s1
            ws[i, _W_C + 4] = w2 * s0 - w0 * s2
            ws[i, _W_C + 5] = w0 * s1 - w1 * s0
            w0 += s0
            w1 += s1
            w2 += s2
            ws[i, _W_V + 3] = w0
            ws[i, _W_V + 4] = w1
            ws[i, _W_V + 5] = w2
        else:
            ws[i, _W_C] = w1 * s2 - w2 * s1
            ws[i, _W_C + 1] = w2 * s0 - w0 * s2
            ws[i, _W_C + 2] = w0 * s1 - w1 * s0
            ws[i, _W_C + 3] = 0.0
            ws[i, _W_C + 4] = 0.0
            ws[i, _W_C + 5] = 0.0
            l0 += s0
            l1 += s1
            l2 += s2
            ws[i, _W_V] = l0
            ws[i, _W_V + 1] = l1
            ws[i, _W_V + 2] = l2
        m = jreal[i, _R_MASS]
        h0 = jreal[i, _R_H]
        h1 = jreal[i, _R_H + 1]
        h2 = jreal[i, _R_H + 2]
        _init_ia(jreal, ws, i)
        # pA = v x* (I v)
        g0 = m * l0 + w1 * h2 - w2 * h1
        g1 = m * l1 + w2 * h0 - w0 * h2
        g2 = m * l2 + w0 * h1 - w1 * h0
        k0 = (jreal[i, _R_IO] * w0 + jreal[i, _R_IO + 1] * w1 + jreal[i, _R_IO + 2] * w2
              + h1 * l2 - h2 * l1)
        k1 = (jreal[i, _R_IO + 3] * w0 + jreal[i, _R_IO + 4] * w1 + jreal[i, _R_IO + 5] * w2
              + h2 * l0 - h0 * l2)
        k2 = (jreal[i, _R_IO + 6] * w0 + jreal[i, _R_IO + 7] * w1 + jreal[i, _R_IO + 8] * w2
              + h0 * l1 - h1 * l0)
        ws[i, _W_PA] = w1 * g2 - w2 * g1
        ws[i, _W_PA + 1] = w2 * g0 - w0 * g2
        ws[i, _W_PA + 2] = w0 * g1 - w1 * g0
        ws[i, _W_PA + 3] = w1 * k2 - w2 * k1 + l1 * g2 - l2 * g1
        ws[i, _W_PA + 4] = w2 * k0 - w0 * k2 + l2 * g0 - l0 * g2
        ws[i, _W_PA + 5] = w0 * k1 - w1 * k0 + l0 * g1 - l1 * g0
    # pass 2: articulated inertias, from the leaves
    for i in range(nj - 1, 0, -1):
        par = jint[i, _J_PARENT]
        iv = jint[i, _J_IV]
        ia = ws[i, _W_IA:_W_IA + 36]
        off = 3 if jint[i, _J_KIND] == REVOLUTE else 0
        ax0 = jreal[i, _R_AXIS]
        ax1 = jreal[i, _R_AXIS + 1]
        ax2 = jreal[i, _R_AXIS + 2]
        for r in range(6):
            ws[i, _W_U + r] = (ia[6 * r + off] * ax0 + ia[6 * r + off + 1] * ax1
                               + ia[6 * r + off + 2] * ax2)
        d = (ax0 * ws[i, _W_U + off] + ax1 * ws[i, _W_U + off + 1]
             + ax2 * ws[i, _W_U + off + 2] + armature[iv])
        dinv = 1.0 / d
        ws[i, _W_DINV] = dinv
        u = tau[iv] - (ax0 * ws[i, _W_PA + off] + ax1 * ws[i, _W_PA + off + 1]
                       + ax2 * ws[i, _W_PA + off + 2])
        ws[i, _W_UU] = u
        if par == 0:
            continue
        # Ia = IA - U U^T / D (in place) ; pa = pA + Ia c + U u / D (into _W_F)
        for r in range(6):
            ur = ws[i, _W_U + r] * dinv
            for c in range(6):
                ia[6 * r + c] -= ur * ws[i, _W_U + c]
        for r in range(6):
            s = ws[i, _W_PA + r] + ws[i, _W_U + r] * (u * dinv)
            for c in range(6):
                s += ia[6 * r + c] * ws[i, _W_C + c]
            ws[i, _W_F + r] = s
        _force_to_parent(ws, i, _W_F, par, _W_PA)
        _inertia6_to_parent(ws, i, par)
    # pass 3: accelerations, from the root
    for i in range(1, nj):
        par = jint[i, _J_PARENT]
        iv = jint[i, _J_IV]
        if par == 0:
            _motion_to_child(ws, i, _W_A, -grav[0], -grav[1], -grav[2], -grav[3], -grav[4],
                             -grav[5])
        else:
            _motion_to_child(ws, i, _W_A, ws[par, _W_A], ws[par, _W_A + 1],
                             ws[par, _W_A + 2], ws[par, _W_A + 3], ws[par, _W_A + 4],
                             ws[par, _W_A + 5])
        s = ws[i, _W_UU]
        for k in range(6):
            ws[i, _W_A + k] += ws[i, _W_C + k]
            s -= ws[i, _W_U + k] * ws[i, _W_A + k]
        qdd = s * ws[i, _W_DINV]
        a[iv] = qdd
        off = _W_A + 3 if jint[i, _J_KIND] == REVOLUTE else _W_A
        ws[i, off] += jreal[i, _R_AXIS] * qdd
        ws[i, off + 1] += jreal[i, _R_AXIS + 1] * qdd
        ws[i, off + 2] += jreal[i, _R_AXIS + 2] * qdd


aba_into = aba_articulated_into
"""Forward dynamics kernel used by :func:`aba`: :func:`aba_articulated_into`, the faster of
the two variants for 4 to 9 joints (see ``benchmarks/bench_compiled_dynamics.py``)."""


@jit
def minverse_ltl_into(jint, jreal, grav, armature, q, Minv, ws):  # pragma: no cover
    """``M(q)^-1`` from the CRBA and its :func:`ltl_into` factor (a kernel).

    ``M^-1 = W W^T`` with ``W = L^-1``; also ``minverse_into``, the faster of the two
    variants (about twice :func:`minverse_articulated_into`'s speed, and as accurate on
    the robots and random trees of the tests: both agree with ``inv(M)`` to ~1e-15).

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays`` (``grav`` is not used).
    q : ndarray, shape (nv,)
        Configuration.
    Minv : ndarray, shape (nv, nv)
        Output: ``M(q)^-1``, as ``pinocchio.computeMinverse`` (armature included).
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten; afterwards ``ws[1:, WS_FIXED_COLS:]`` holds the
        :func:`ltl_into` factor of ``M(q)`` in its lower triangle.
    """
    n = Minv.shape[0]
    _kinematics(jint, jreal, q, ws)
    L = ws[1:, WS_FIXED_COLS:]
    _crba_core(jint, jreal, armature, L, ws)
    ltl_into(jint, L)
    # W = L^-1 (lower triangular) into Minv's lower triangle
    for j in range(n):
        Minv[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, n):
            s = 0.0
            for k in range(j, i):
                s -= L[i, k] * Minv[k, j]
            Minv[i, j] = s / L[i, i]
    # Minv[r, c] = sum_{k <= r} W[r, k] W[c, k] for r <= c, into the upper triangle: row r,
    # columns from the last to the diagonal, which overwrites W[r, r] once no longer needed
    for r in range(n):
        for c in range(n - 1, r - 1, -1):
            s = 0.0
            for k in range(r + 1):
                s += Minv[r, k] * Minv[c, k]
            Minv[r, c] = s
    for r in range(n):
        for c in range(r + 1, n):
            Minv[c, r] = Minv[r, c]


@jit
def minverse_articulated_into(jint, jreal, grav, armature, q, Minv, ws):  # pragma: no cover
    """``M(q)^-1``, full and symmetric, by the articulated-body algorithm (a kernel).

    By the articulated-body algorithm, as Pinocchio's ``computeMinverse``: the
    articulated inertias once, then for each column ``k`` the response to a unit torque
    at joint ``k`` (no velocity, no gravity), whose backward pass visits only the
    ancestors of ``k``. Never forms ``M``, so an ill-conditioned ``M`` (a light distal
    body) costs no accuracy.

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays`` (``grav`` is not used).
    q : ndarray, shape (nv,)
        Configuration.
    Minv : ndarray, shape (nv, nv)
        Output: ``M(q)^-1``, as ``pinocchio.computeMinverse`` (armature included).
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten.
    """
    nj = jint.shape[0]
    _kinematics(jint, jreal, q, ws)
    for i in range(1, nj):
        _init_ia(jreal, ws, i)
    for i in range(nj - 1, 0, -1):
        par = jint[i, _J_PARENT]
        ia = ws[i, _W_IA:_W_IA + 36]
        off = 3 if jint[i, _J_KIND] == REVOLUTE else 0
        ax0 = jreal[i, _R_AXIS]
        ax1 = jreal[i, _R_AXIS + 1]
        ax2 = jreal[i, _R_AXIS + 2]
        for r in range(6):
            ws[i, _W_U + r] = (ia[6 * r + off] * ax0 + ia[6 * r + off + 1] * ax1
                               + ia[6 * r + off + 2] * ax2)
        dinv = 1.0 / (ax0 * ws[i, _W_U + off] + ax1 * ws[i, _W_U + off + 1]
                      + ax2 * ws[i, _W_U + off + 2] + armature[jint[i, _J_IV]])
        ws[i, _W_DINV] = dinv
        if par > 0:
            for r in range(6):
                ur = ws[i, _W_U + r] * dinv
                for c in range(6):
                    ia[6 * r + c] -= ur * ws[i, _W_U + c]
            _inertia6_to_parent(ws, i, par)
    for kj in range(1, nj):  # column of joint kj
        kv = jint[kj, _J_IV]
        for i in range(1, nj):  # u is zero off kj's ancestors: no torque, no bias force
            ws[i, _W_UU] = 0.0
            for r in range(6):
                ws[i, _W_PA + r] = 0.0
        # backward: the bias force of a unit torque at kj, along kj's ancestors only
        i = kj
        while i > 0:
            par = jint[i, _J_PARENT]
            off = _W_PA + 3 if jint[i, _J_KIND] == REVOLUTE else _W_PA
            u = (1.0 if i == kj else 0.0) - (jreal[i, _R_AXIS] * ws[i, off]
                                             + jreal[i, _R_AXIS + 1] * ws[i, off + 1]
                                             + jreal[i, _R_AXIS + 2] * ws[i, off + 2])
            ws[i, _W_UU] = u
            if par > 0:
                s = u * ws[i, _W_DINV]
                for r in range(6):
                    ws[i, _W_F + r] = ws[i, _W_PA + r] + ws[i, _W_U + r] * s
                _force_to_parent(ws, i, _W_F, par, _W_PA)
            i = par
        # forward: accelerations from rest without gravity
        for i in range(1, nj):
            par = jint[i, _J_PARENT]
            if par == 0:
                for r in range(6):
                    ws[i, _W_A + r] = 0.0
            else:
                _motion_to_child(ws, i, _W_A, ws[par, _W_A], ws[par, _W_A + 1],
                                 ws[par, _W_A + 2], ws[par, _W_A + 3], ws[par, _W_A + 4],
                                 ws[par, _W_A + 5])
            s = ws[i, _W_UU]
            for r in range(6):
                s -= ws[i, _W_U + r] * ws[i, _W_A + r]
            qdd = s * ws[i, _W_DINV]
            Minv[jint[i, _J_IV], kv] = qdd
            off = _W_A + 3 if jint[i, _J_KIND] == REVOLUTE else _W_A
            ws[i, off] += jreal[i, _R_AXIS] * qdd
            ws[i, off + 1] += jreal[i, _R_AXIS + 1] * qdd
            ws[i, off + 2] += jreal[i, _R_AXIS + 2] * qdd
    n = Minv.shape[0]
    for r in range(n):  # symmetric up to rounding: make it exactly so, as Pinocchio's
        for c in range(r + 1, n):
            Minv[c, r] = Minv[r, c]


minverse_into = minverse_ltl_into
"""``M(q)^-1`` kernel used by :func:`minverse`: :func:`minverse_ltl_into`, the faster of the
two variants (see ``benchmarks/bench_compiled_dynamics.py``)."""


def aba(cm: CompiledModel, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Forward dynamics, as ``pinocchio.aba``.

    Parameters
    ----------
    cm : CompiledModel
    q, v, tau : array_like, shape (nv,)
        Configuration, velocity, joint torques.

    Returns
    -------
    ndarray, shape (nv,)
        The acceleration ``M(q)^-1 (tau - C(q, v) v - g(q))``.
    """
    out = np.empty(cm.nv)
    aba_into(*cm.arrays, _vec(cm, q, "q"), _vec(cm, v, "v"), _vec(cm, tau, "tau"), out,
             cm.workspace())
    return out


def minverse(cm: CompiledModel, q: np.ndarray) -> np.ndarray:
    """Inverse of the joint-space inertia matrix, as ``pinocchio.computeMinverse``.

    Parameters
    ----------
    cm : CompiledModel
    q : array_like, shape (nv,)
        Configuration.

    Returns
    -------
    ndarray, shape (nv, nv)
        ``M(q)^-1``, symmetric (both triangles filled).
    """
    out = np.empty((cm.nv, cm.nv))
    minverse_into(*cm.arrays, _vec(cm, q, "q"), out, cm.workspace())
    return out
