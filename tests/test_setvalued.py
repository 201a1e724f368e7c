"""The set-valued solver against KKT conditions, a closed form and brute-force enumeration."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scara_pin import SolverError, solve_norm, solve_sgn, solve_sgn_1d
from scara_pin.solvers.setvalued import solve_sgn_dual


def random_problem(seed: int, n: int, zero_c: bool = False):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    # condition numbers up to ~1e6, like the SCARA's M (I3 = 1.5e-5 vs M11 ~ 0.16)
    scales = 10.0 ** rng.uniform(-3, 3, size=n)
    M = (A @ A.T + 0.1 * np.eye(n)) * np.sqrt(np.outer(scales, scales))
    b = rng.normal(size=n) * rng.uniform(0.1, 3.0)
    c = rng.uniform(0.0, 2.0, size=n)
    if zero_c:
        c[rng.integers(n)] = 0.0
    return M, b, c


def assert_kkt(M, b, c, x, xi, tol=1e-9):
    """M x + c xi = b, |xi| <= 1, xi = sign(x) where x != 0."""
    scale = max(1.0, float(np.max(np.abs(b))), float(np.max(np.abs(c))))
    assert np.max(np.abs(M @ x + c * xi - b)) <= tol * scale * max(1.0, np.linalg.cond(M) ** 0.5)
    assert np.all(np.abs(xi) <= 1.0)
    moving = (x != 0.0) & (c > 0.0)
    assert np.array_equal(xi[moving], np.sign(x[moving]))
    assert np.all(xi[c == 0.0] == 0.0)


def brute_force(M, b, c):
    """The obvious reference: try every (moving +, moving -, stuck) pattern."""
    n = len(b)
    sols = []
    for pattern in itertools.product((1.0, -1.0, 0.0), repeat=n):
        pat = np.array(pattern)
        pat[c == 0.0] = 1.0  # no set-valued term: always 'moving', xi = 0
        free = pat != 0.0
        sig = np.where(c > 0.0, pat, 0.0)
        x = np.zeros(n)
        x[free] = np.linalg.solve(M[np.ix_(free, free)], (b - c * sig)[free])
        xi = sig.copy()
        stuck = ~free
        xi[stuck] = (b[stuck] - M[stuck] @ x) / c[stuck]
        ok = np.all(sig[free] * x[free] >= -1e-12) and np.all(np.abs(xi[stuck]) <= 1 + 1e-9)
        if ok:
            sols.append(x)
    return sols


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 6), st.booleans())
def test_kkt_random_spd(seed, n, zero_c):
    M, b, c = random_problem(seed, n, zero_c)
    x, xi = solve_sgn(M, b, c)
    assert_kkt(M, b, c, x, xi)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 4))
def test_matches_brute_force(seed, n):
    M, b, c = random_problem(seed, n)
    x, _ = solve_sgn(M, b, c)
    sols = brute_force(M, b, c)
    assert sols, "the reference found no solution"
    # strong convexity: every pattern that passes is the same point
    for ref in sols:
        assert np.allclose(x, ref, rtol=1e-8, atol=1e-12 * max(1, np.max(np.abs(ref))))


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 6))
def test_warm_start_from_any_guess(seed, n):
    M, b, c = random_problem(seed, n)
    rng = np.random.default_rng(seed + 1)
    guess = rng.choice([-1.0, 0.0, 1.0], size=n)
    x, xi = solve_sgn(M, b, c, guess=guess)
    assert_kkt(M, b, c, x, xi)
    x0, _ = solve_sgn(M, b, c)
    assert np.allclose(x, x0, rtol=1e-9, atol=1e-14)


@settings(max_examples=300, deadline=None)
@given(st.floats(1e-6, 1e3), st.floats(-1e3, 1e3),
       st.one_of(st.just(0.0), st.floats(1e-12, 1e3)))
def test_closed_form_1d(m, b, c):
    x, xi = solve_sgn(np.array([[m]]), np.array([b]), np.array([c]))
    x1, xi1 = solve_sgn_1d(m, b, c)
    # the velocity form computes b/m - c/m: rounding is relative to the inputs' scale
    # (|b| + c) / m, not to x, which cancels when |b| ~ c
    scale = (abs(b) + c) / m
    assert x[0] == pytest.approx(x1, rel=1e-13, abs=4 * np.finfo(float).eps * scale)
    if abs(b) <= c:
        assert x[0] == 0.0  # exactly: stiction is exact
    if x1 != 0.0:
        assert xi[0] == xi1


def test_stuck_components_exactly_zero():
    M = np.diag([1.0, 2.0, 3.0])
    b = np.array([0.5, -5.0, 0.1])
    c = np.array([1.0, 1.0, 1.0])
    x, xi = solve_sgn(M, b, c)
    assert x[0] == 0.0 and x[2] == 0.0
    assert x[1] == pytest.approx(-2.0)
    assert xi.tolist() == [0.5, -1.0, 0.1]


def test_dual_form_equals_primal():
    M, b, c = random_problem(7, 5)
    Minv = np.linalg.inv(M)
    x1, xi1 = solve_sgn(M, b, c)
    x2, xi2 = solve_sgn_dual(Minv @ b, Minv * c, c > 0)
    assert np.allclose(x1, x2) and np.allclose(xi1, xi2)


def test_not_converging_raises():
    M, b, c = random_problem(3, 5)
    with pytest.raises(SolverError, match="did not converge in 0 pivots"):
        solve_sgn(M, b, c, max_iter=0)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 5))
def test_norm_solver_inclusion(seed, n):
    M, b, c = random_problem(seed, n)
    c = c + 0.05
    x, xi = solve_norm(M, b, c)
    scale = max(1.0, float(np.max(np.abs(b))))
    assert np.max(np.abs(M @ x + c * xi - b)) <= 1e-8 * scale
    if np.linalg.norm(b / c) <= 1.0:
        assert np.all(x == 0.0) and np.linalg.norm(xi) <= 1.0
    else:
        assert np.linalg.norm(x) > 0
        assert np.allclose(xi, x / np.linalg.norm(x), rtol=1e-12, atol=1e-14)


def test_norm_solver_scalar_matches_sgn():
    # in 1-D the unit vector is the sign
    for b in (-3.0, -0.2, 0.0, 0.7, 4.0):
        x1, _ = solve_norm(np.array([[2.0]]), np.array([b]), np.array([1.0]))
        x2, _ = solve_sgn(np.array([[2.0]]), np.array([b]), np.array([1.0]))
        assert x1[0] == pytest.approx(x2[0], abs=1e-15)


def test_underflowing_set_valued_term_is_no_term():
    """c/m below the smallest normal number: no crash, the term is treated as absent."""
    x, xi = solve_sgn(np.array([[2.0]]), np.array([0.0]), np.array([5e-324]))
    assert x[0] == 0.0 and xi[0] == 0.0
    x, _ = solve_sgn(np.array([[2.0]]), np.array([1.0]), np.array([5e-324]))
    assert x[0] == 0.5
