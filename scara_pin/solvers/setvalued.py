r"""The small set-valued problems of the project, solved exactly.

Both the integrator (Coulomb friction) and the implicit controllers (the switching term of
sliding-mode control) lead to one inclusion: find ``x`` and ``xi`` with

.. math::  M x + C \xi = b, \qquad \xi \in \partial\phi(x),

where ``M`` is symmetric positive definite, ``C = diag(c)`` with ``c >= 0`` and ``phi`` a
norm.  For ``phi = ||.||_1`` (componentwise ``Sgn``) it is the optimality condition of the
strongly convex problem ``min 1/2 x'Mx - b'x + sum_i c_i |x_i|``; for ``phi = ||.||_2``
(the unit-vector switching of eq. 9) the multi-dimensional ``s/||s||``.

:func:`solve_sgn` is a block principal pivoting method (Judice & Pires, 1989) on the
partition of the components into "moving" (``x_i != 0``, ``xi_i = sign x_i``) and "stuck"
(``x_i == 0``, ``|xi_i| <= 1``); with Murty's single-pivot rule as a safeguard it ends in
finitely many steps, and stuck components are exactly zero (stiction is exact).
"""

from __future__ import annotations

import math

import numpy as np

from scara_pin.errors import SolverError
from scara_pin.jit import inline_jit, jit

__all__ = [
    "coulomb_step",
    "coulomb_step_ws",
    "implicit_switch",
    "implicit_switch_kernel",
    "norm_kernel",
    "sgn_kernel",
    "sgn_pivot",
    "sgn_pivot_ws",
    "solve_norm",
    "solve_sgn",
    "solve_sgn_1d",
    "solve_sgn_dual",
]

_XI_TOL = 1e-12

# The small helpers a solver calls in its loops (``_cholesky``, ``_cholesky_solve``,
# ``_solve_small``) and the pivoting of the plant's friction step (``sgn_pivot_ws``) are
# inlined into their callers (``inline_jit``): an array view handed to a separately
# compiled function keeps its reference count raised and lowered around the call (two
# atomic operations, which numba cannot prune across a call), and these run every step:
# measured on the paper's run, 138 -> 115 such pairs a step and 5 % of the loop's time,
# with the same compile time.  Inlining the switching solvers too would remove a few
# more at twice the compile time.


@jit
def solve_sgn_1d(m: float, b: float, c: float) -> tuple[float, float]:
    """Closed form of the scalar case ``m x + c xi = b``, ``xi in Sgn(x)``.

    Parameters
    ----------
    m : float
        Positive "mass".
    b : float
        Right-hand side.
    c : float
        Non-negative set-valued gain.

    Returns
    -------
    x, xi : float
        ``x = sign(b) max(|b| - c, 0) / m`` and the multiplier (0 when ``c == 0``).
    """
    if c == 0.0:
        return b / m, 0.0
    if abs(b) <= c:
        return 0.0, b / c
    s = 1.0 if b > 0.0 else -1.0
    return s * (abs(b) - c) / m, s


def solve_sgn(
    M: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    *,
    guess: np.ndarray | None = None,
    Minv: np.ndarray | None = None,
    max_iter: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    r"""Solve ``M x + diag(c) xi = b`` with ``xi_i in Sgn(x_i)`` exactly.

    Equivalently ``x = argmin 1/2 x'Mx - b'x + sum c_i |x_i|``.

    Parameters
    ----------
    M : numpy.ndarray, shape (n, n)
        Symmetric positive definite matrix (may be None when ``Minv`` is given).
    b : numpy.ndarray, shape (n,)
        Right-hand side.
    c : numpy.ndarray, shape (n,)
        Non-negative weights of the set-valued terms; components with ``c_i == 0`` are
        plain linear unknowns.
    guess : numpy.ndarray, shape (n,), optional
        A previous ``xi``: components with ``|guess_i| < 1`` start stuck, the others moving
        with that sign.  A good guess makes the solve a single pass.
    Minv : numpy.ndarray, shape (n, n), optional
        ``M^-1`` if known (Pinocchio's ``computeMinverse`` is cheaper than inverting).
    max_iter : int, optional
        Pivoting limit (default ``10 n + 20``).

    Returns
    -------
    x : numpy.ndarray, shape (n,)
        The solution; stuck components are exactly ``0.0``.
    xi : numpy.ndarray, shape (n,)
        The multipliers, ``xi_i = sign(x_i)`` where ``x_i != 0`` and ``|xi_i| <= 1``
        otherwise (``0`` where ``c_i == 0``).

    Raises
    ------
    SolverError
        If the pivoting limit is reached (not expected for positive definite ``M``).
    """
    if Minv is None:
        Minv = np.linalg.inv(M)
    return solve_sgn_dual(Minv @ b, Minv * c, c > 0.0, guess=guess, max_iter=max_iter)


@jit
def sgn_kernel(M, b, c, status, x, xi, max_iter):  # pragma: no cover - compiled
    """``M x + c o xi = b``, ``xi in Sgn(x)`` componentwise, solved exactly (a kernel).

    ``status`` is the warm start of the pivoting (updated); returns the pivots used, or
    a negative number without convergence.
    """
    Minv = np.linalg.inv(M)
    n = b.shape[0]
    u = Minv @ b
    W = np.empty((n, n))
    active = np.empty(n, np.bool_)
    for i in range(n):
        active[i] = c[i] > 0.0
        for j in range(n):
            W[i, j] = Minv[i, j] * c[j]
    return sgn_pivot(u, W, active, status, x, xi, max_iter)


def solve_sgn_dual(
    u: np.ndarray,
    W: np.ndarray,
    active: np.ndarray,
    *,
    guess: np.ndarray | None = None,
    max_iter: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    r"""The same inclusion in velocity form: ``x = u - W xi``, ``xi in Sgn(x)``.

    With ``u = M^-1 b`` (the motion without the set-valued term) and ``W = M^-1 diag(c)``.
    A partition into moving components F (``xi_F = sign``) and stuck ones Z (``x_Z = 0``)
    gives ``W_ZZ xi_Z = u_Z - W_ZF xi_F``: a system of the size of the stuck set only,
    usually 0 or 1.

    Parameters
    ----------
    u : numpy.ndarray, shape (n,)
    W : numpy.ndarray, shape (n, n)
    active : numpy.ndarray of bool, shape (n,)
        Components with a set-valued term (``c_i > 0``).
    guess : numpy.ndarray, shape (n,), optional
        A previous ``xi`` (warm start); default: the diagonal estimate.
    max_iter : int, optional
        Pivoting limit (default ``10 n + 20``).

    Returns
    -------
    x, xi : numpy.ndarray
        As :func:`solve_sgn`.
    """
    u = np.ascontiguousarray(u, dtype=float)
    W = np.ascontiguousarray(W, dtype=float)
    active = np.ascontiguousarray(active, dtype=np.bool_)
    n = u.shape[0]
    if guess is None:
        d = np.diagonal(W)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            g = np.where(active, u / np.where(active, d, 1.0), 0.0)
        status = np.where(np.abs(g) > 1.0, np.sign(g), 0.0)
    else:
        g = np.asarray(guess, dtype=float)
        status = np.where(np.abs(g) >= 1.0, np.sign(g), 0.0)
    x = np.empty(n)
    xi = np.empty(n)
    limit = max_iter if max_iter is not None else 10 * n + 20
    if sgn_pivot(u, W, active, status, x, xi, limit) < 0:
        raise SolverError(
            f"set-valued solver did not converge in {limit} pivots (n={n}); "
            "expected a symmetric positive definite matrix"
        )
    return x, xi


@inline_jit
def _solve_small(A, b, x, n):  # pragma: no cover - compiled
    """``x[:n] = A[:n, :n]^-1 b[:n]`` by Gaussian elimination with partial pivoting.

    ``A`` and ``b`` are overwritten.  For the few unknowns of a set-valued step this is
    several times faster than a LAPACK call from compiled code (no copy, no allocation).
    """
    for k in range(n):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big, p = abs(A[i, k]), i
        if p != k:
            for j in range(k, n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
            b[k], b[p] = b[p], b[k]
        inv = 1.0 / A[k, k]
        for i in range(k + 1, n):
            f = A[i, k] * inv
            if f != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= f * A[k, j]
                b[i] -= f * b[k]
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= A[i, j] * x[j]
        x[i] = acc / A[i, i]


@inline_jit
def _cholesky(A, L, n):  # pragma: no cover - compiled
    """Lower Cholesky factor of the SPD ``A[:n, :n]`` into ``L``; False if not SPD."""
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        L[j, j] = d
        for i in range(j + 1, n):
            acc = A[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = acc / d
    return True


@inline_jit
def _cholesky_solve(L, b, x, n):  # pragma: no cover - compiled
    """``x = (L L^T)^-1 b`` (``x`` may be ``b``)."""
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= L[i, k] * x[k]
        x[i] = acc / L[i, i]
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for k in range(i + 1, n):
            acc -= L[k, i] * x[k]
        x[i] = acc / L[i, i]


@jit
def sgn_pivot(u, W, active, status, x, xi, max_iter):  # pragma: no cover - compiled
    """Block principal pivoting on (moving, stuck), compiled: the kernel of :func:`solve_sgn_dual`.

    Parameters
    ----------
    u : numpy.ndarray, shape (n,)
        Motion without the set-valued term.
    W : numpy.ndarray, shape (n, n)
        ``M^-1 diag(c)``.
    active : numpy.ndarray of bool, shape (n,)
        Components with a set-valued term.
    status : numpy.ndarray, shape (n,)
        +1/-1 (moving with that sign) or 0 (stuck): the warm start on entry, the
        solution's partition on exit.
    x, xi : numpy.ndarray, shape (n,)
        Written: the solution and its multipliers.
    max_iter : int
        Pivoting limit.

    Returns
    -------
    int
        Pivots used, or -1 when the limit was reached.
    """
    n = u.shape[0]
    return sgn_pivot_ws(u, W, active, status, x, xi, max_iter, np.empty(n, np.int64),
                        np.empty(n, np.bool_), np.empty((n, n)), np.empty(n), np.empty(n))


@inline_jit
def sgn_pivot_ws(u, W, active, status, x, xi, max_iter, stuck, act, A, r,
                 sol):  # pragma: no cover - compiled
    """:func:`sgn_pivot` with its workspace given (no allocation; for compiled loops).

    Parameters
    ----------
    u, W, active, status, x, xi, max_iter
        As :func:`sgn_pivot`.
    stuck : numpy.ndarray of int64, shape (n,)
    act : numpy.ndarray of bool, shape (n,)
    A : numpy.ndarray, shape (n, n)
    r, sol : numpy.ndarray, shape (n,)
        Workspace, overwritten.

    Returns
    -------
    int
        Pivots used, or -1 when the limit was reached.
    """
    n = u.shape[0]
    for i in range(n):  # a non-finite motion (a NaN torque) has no solution: say so
        if not math.isfinite(u[i]):
            return -1
    best = n + 1
    fails = 0
    bound = 1.0 + _XI_TOL
    # a set-valued term so small that W_ii underflows to 0 is no term at all
    for i in range(n):
        act[i] = active[i] and W[i, i] > 0.0
    active = act
    for it in range(max_iter):
        nz = 0
        for i in range(n):
            if active[i]:
                xi[i] = status[i]
                if status[i] == 0.0:
                    stuck[nz] = i
                    nz += 1
            else:
                xi[i] = 0.0
        if nz > 0:
            for a in range(nz):
                i = stuck[a]
                acc = u[i]
                for j in range(n):
                    acc -= W[i, j] * xi[j]
                r[a] = acc
                for b in range(nz):
                    A[a, b] = W[i, stuck[b]]
            if nz == 1:
                xi[stuck[0]] = r[0] / A[0, 0]
            else:
                _solve_small(A, r, sol, nz)
                for a in range(nz):
                    xi[stuck[a]] = sol[a]
        for i in range(n):
            acc = u[i]
            for j in range(n):
                acc -= W[i, j] * xi[j]
            x[i] = acc
        for a in range(nz):
            x[stuck[a]] = 0.0
        count = 0
        last = -1
        for i in range(n):
            if active[i]:
                if status[i] != 0.0:
                    if xi[i] * x[i] < 0.0:
                        count += 1
                        last = i
                elif abs(xi[i]) > bound:
                    count += 1
                    last = i
        if count == 0:
            for a in range(nz):
                i = stuck[a]
                xi[i] = min(1.0, max(-1.0, xi[i]))
            return it
        if count < best:
            best = count
            fails = 0
        else:
            fails += 1
        for i in range(n):
            if not active[i] or (fails >= 3 and i != last):
                continue  # Murty's rule after three non-improving block pivots
            if status[i] != 0.0:
                if xi[i] * x[i] < 0.0:
                    status[i] = 0.0
            elif abs(xi[i]) > bound:
                status[i] = 1.0 if xi[i] > 0.0 else -1.0
    return -1


def solve_norm(
    M: np.ndarray, b: np.ndarray, c: np.ndarray, *, tol: float = 1e-14, max_iter: int = 100
) -> tuple[np.ndarray, np.ndarray]:
    r"""Solve ``M x + diag(c) xi = b`` with ``xi in d||x||_2`` (``x/||x||``, or the unit ball).

    Parameters
    ----------
    M : numpy.ndarray, shape (n, n)
        Symmetric positive definite matrix.
    b : numpy.ndarray, shape (n,)
        Right-hand side.
    c : numpy.ndarray, shape (n,)
        Positive weights.
    tol : float, optional
        Relative tolerance on ``||x||``.
    max_iter : int, optional
        Iteration limit of the safeguarded Newton method.

    Returns
    -------
    x : numpy.ndarray, shape (n,)
        Exactly zero when ``||b / c|| <= 1``.
    xi : numpy.ndarray, shape (n,)
        ``x / ||x||``, or ``b / c`` (inside the unit ball) when ``x == 0``.

    Notes
    -----
    For ``x != 0`` write ``r = ||x||``: then ``x(r) = (M + diag(c)/r)^-1 b`` and ``r`` is a
    root of ``||x(r)|| - r``, which is positive near 0 when ``||b/c|| > 1`` and negative
    for ``r >= ||b|| / lambda_min(M)``; a Newton iteration safeguarded by bisection finds it.
    """
    if np.any(c <= 0.0):
        raise SolverError("solve_norm needs positive weights c; use solve_sgn for zeros")
    M = np.ascontiguousarray(M, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    c = np.ascontiguousarray(c, dtype=float)
    x = np.empty(b.shape[0])
    xi = np.empty(b.shape[0])
    if norm_kernel(M, b, c, x, xi, tol, max_iter) < 0:
        raise SolverError(f"unit-vector solver did not converge in {max_iter} iterations")
    return x, xi


@jit
def norm_kernel(M, b, c, x, xi, tol, max_iter):  # pragma: no cover - compiled
    """Compiled kernel of :func:`solve_norm` (writes ``x`` and ``xi``).

    Parameters
    ----------
    M : numpy.ndarray, shape (n, n)
    b, c : numpy.ndarray, shape (n,)
    x, xi : numpy.ndarray, shape (n,)
        Written: the solution and ``x/||x||`` (or ``b/c`` inside the ball).
    tol : float
        Relative tolerance on ``||x||``.
    max_iter : int

    Returns
    -------
    int
        Iterations used, or -1 without convergence.
    """
    n = b.shape[0]
    w2 = 0.0
    for i in range(n):
        if not math.isfinite(b[i]):
            return -1
        w2 += (b[i] / c[i]) ** 2
    if w2 <= 1.0:
        for i in range(n):
            x[i] = 0.0
            xi[i] = b[i] / c[i]
        return 0
    # Newton on the radius r = ||x||, x(r) = (M + C/r)^-1 b, bracketed by bisection: r lies
    # in (0, ||b|| / lambda_min(M)]; ||M^-1||_2 <= trace(M^-1) = ||L^-1||_F^2 bounds it
    work = np.empty((2 * n + 3, n))  # one allocation for the whole solve
    L, A = work[:n], work[n:2 * n]
    col, xr, dx = work[2 * n], work[2 * n + 1], work[2 * n + 2]
    if not _cholesky(M, L, n):
        return -1
    tr = 0.0
    for j in range(n):
        for i in range(n):
            col[i] = 1.0 if i == j else 0.0
        for i in range(n):  # forward substitution: column j of L^-1
            acc = col[i]
            for k in range(i):
                acc -= L[i, k] * col[k]
            col[i] = acc / L[i, i]
        for i in range(n):
            tr += col[i] * col[i]
    nb = 0.0
    for i in range(n):
        nb += b[i] * b[i]
    lo = 0.0
    hi = math.sqrt(nb) * tr
    _cholesky_solve(L, b, xr, n)
    nx0 = 0.0
    for i in range(n):
        nx0 += xr[i] * xr[i]
    r = min(math.sqrt(nx0), hi)
    for it in range(max_iter):
        for i in range(n):
            for j in range(n):
                A[i, j] = M[i, j]
            A[i, i] += c[i] / r
        if not _cholesky(A, L, n):
            return -1
        _cholesky_solve(L, b, xr, n)
        nx = 0.0
        for i in range(n):
            nx += xr[i] * xr[i]
        nx = math.sqrt(nx)
        phi = nx - r
        if abs(phi) <= tol * r:
            for i in range(n):
                x[i] = xr[i]
                xi[i] = xr[i] / nx
            return it
        if phi > 0.0:
            lo = r
        else:
            hi = r
        for i in range(n):
            dx[i] = (c[i] / (r * r)) * xr[i]
        _cholesky_solve(L, dx, dx, n)
        dphi = 0.0
        for i in range(n):
            dphi += xr[i] * dx[i]
        dphi = dphi / nx - 1.0
        r_new = r - phi / dphi if dphi != 0.0 else 0.5 * (lo + hi)
        if not (lo < r_new < hi):
            r_new = 0.5 * (lo + hi)
        r = r_new
    return -1


def implicit_switch(
    M_full: np.ndarray,
    idx: np.ndarray,
    s: np.ndarray,
    prev: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
    one_minus_Tlam: np.ndarray,
    beta: np.ndarray,
    T: float,
    unit_vector: bool,
    status: np.ndarray,
    p_hat: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    r"""One sample of the implicit switching law (see :mod:`controllers.sliding`).

    Predicts ``M s+ + T beta xi = M (1 - T lam) s + T p_hat`` with ``xi`` in the switching
    set of ``s+`` and solves it exactly; with ``prev = (s_prev, M_prev, xi_prev)`` the
    perturbation estimate ``p_hat = M_prev (s - (1 - T lam) s_prev) / T + beta xi_prev``
    (the last sample's residual) is updated first, in place.

    Parameters
    ----------
    M_full : numpy.ndarray, shape (nv, nv)
        The mass matrix; the law's block is ``M_full[idx][:, idx]``.
    idx : numpy.ndarray of int
        The law's joints.
    s : numpy.ndarray
        Sliding variable now.
    prev : tuple or None
        Last sample's ``(s, M block, xi)``; None: no estimate (``p_hat`` kept).
    one_minus_Tlam, beta : numpy.ndarray
    T : float
        Sample time.
    unit_vector : bool
        ``xi in d||s+||`` instead of ``Sgn(s+)``.
    status : numpy.ndarray
        Warm start of the sign solver (updated in place).
    p_hat : numpy.ndarray
        The perturbation estimate (updated in place).

    Returns
    -------
    xi : numpy.ndarray
    M : numpy.ndarray
        The law's block of the mass matrix (to pass back as ``prev``).
    """
    n = s.shape[0]
    M = np.empty((n, n))
    xi = np.empty(n)
    if prev is None:
        s_prev, M_prev, xi_prev, use_prev = s, M, xi, False
    else:
        (s_prev, M_prev, xi_prev), use_prev = prev, True
    code = implicit_switch_kernel(np.ascontiguousarray(M_full), idx, s, s_prev, M_prev, xi_prev,
                            one_minus_Tlam, beta, float(T), use_prev, bool(unit_vector),
                            status, p_hat, M, xi, np.empty((3, n)))
    if code < 0:
        raise SolverError(f"implicit switching solve did not converge (n={n})")
    return xi, M


@jit
def implicit_switch_kernel(M_full, idx, s, s_prev, M_prev, xi_prev, a, beta, T, use_prev,
                           unit, status, p_hat, M, xi, work):  # pragma: no cover - compiled
    """The kernel of :func:`implicit_switch`, callable from compiled code.

    Parameters
    ----------
    M_full, idx, s, s_prev, M_prev, xi_prev, a, beta, T, use_prev, unit, status, p_hat
        As :func:`implicit_switch` (``a`` is ``1 - T lam``; ``use_prev`` says whether the
        previous sample's ``s_prev, M_prev, xi_prev`` update the estimate ``p_hat``).
    M, xi : numpy.ndarray
        Written: the law's block of ``M_full`` and the multiplier.
    work : numpy.ndarray, shape (>= 3, >= n)
        Work rows (the solve's right-hand side, weights and solution), so that a sample
        allocates nothing.

    Returns
    -------
    int
        Iterations used, < 0 when the solve did not converge.
    """
    n = s.shape[0]
    for i in range(n):
        for j in range(n):
            M[i, j] = M_full[idx[i], idx[j]]
    if use_prev:
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += M_prev[i, j] * (s[j] - a[j] * s_prev[j])
            p_hat[i] = acc / T + beta[i] * xi_prev[i]
    b, c, x = work[0, :n], work[1, :n], work[2, :n]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += M[i, j] * a[j] * s[j]
        b[i] = acc + T * p_hat[i]
        c[i] = T * beta[i]
    if unit:
        return norm_kernel(M, b, c, x, xi, 1e-14, 100)
    return sgn_kernel(M, b, c, status, x, xi, 10 * n + 20)


@jit
def coulomb_step(v, a, Minv, alpha, h, active, status, v_next, fric,
                 max_iter):  # pragma: no cover - compiled
    """The velocity update of one plant step with exact Coulomb friction, compiled.

    ``v_next = u - W xi``, ``xi in Sgn(v_next)`` with ``u = v + h a`` (the motion without
    friction) and ``W = h M^-1 diag(alpha)``; the friction torque is ``alpha * xi``.

    Parameters
    ----------
    v : numpy.ndarray, shape (n,)
        Velocity at the start of the step.
    a : numpy.ndarray, shape (n,)
        Acceleration without friction (ABA).
    Minv : numpy.ndarray, shape (n, n)
        Symmetric inverse mass matrix.
    alpha : numpy.ndarray, shape (n,)
        Coulomb levels.
    h : float
        Step.
    active : numpy.ndarray of bool, shape (n,)
        Joints with friction.
    status : numpy.ndarray, shape (n,)
        Warm start / partition (see :func:`sgn_pivot`), updated in place.
    v_next, fric : numpy.ndarray, shape (n,)
        Written: the new velocity and the friction torque.
    max_iter : int
        Pivoting limit.

    Returns
    -------
    int
        Pivots used, or -1 when the limit was reached.
    """
    n = v.shape[0]
    return coulomb_step_ws(v, a, Minv, alpha, h, active, status, v_next, fric, max_iter,
                           np.empty((n, n)), np.empty((4, n)), np.empty(n, np.int64),
                           np.empty(n, np.bool_), np.empty((n, n)))


@jit
def coulomb_step_ws(v, a, Minv, alpha, h, active, status, v_next, fric, max_iter, W, vec,
                    stuck, act, A):  # pragma: no cover - compiled
    """:func:`coulomb_step` with its workspace given (no allocation; for compiled loops).

    Parameters
    ----------
    v, a, Minv, alpha, h, active, status, v_next, fric, max_iter
        As :func:`coulomb_step`.
    W, A : numpy.ndarray, shape (n, n)
    vec : numpy.ndarray, shape (4, n)
    stuck : numpy.ndarray of int64, shape (n,)
    act : numpy.ndarray of bool, shape (n,)
        Workspace, overwritten.

    Returns
    -------
    int
        Pivots used, or -1 when the limit was reached.
    """
    n = v.shape[0]
    u, xi = vec[0], vec[1]
    for i in range(n):
        u[i] = v[i] + h * a[i]
        for j in range(n):
            W[i, j] = Minv[i, j] * (h * alpha[j])
    it = sgn_pivot_ws(u, W, active, status, v_next, xi, max_iter, stuck, act, A, vec[2],
                      vec[3])
    for i in range(n):
        fric[i] = alpha[i] * xi[i]
    return it
