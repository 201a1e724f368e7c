"""scara_pin.model.dynamics against Pinocchio's own functions and inv(CRBA), on three robots."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from scara_pin import RobotModel
from scara_pin.model import dynamics

RTOL = 1e-12
ROBOTS = ("scara", "ur5", "panda")
N_STATES = 20


def load(name: str) -> RobotModel:
    if name == "scara":
        return RobotModel.scara()
    return RobotModel.from_example_robot_data(name, mimic="independent")


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request) -> RobotModel:
    return load(request.param)


def states(model: RobotModel, seed: int = 0):
    """Random (q, v, a, tau); q by integrating from the neutral, valid for any joint."""
    rng = np.random.default_rng(seed)
    pm = model.pin_model
    for _ in range(N_STATES):
        q = pin.integrate(pm, pin.neutral(pm), rng.uniform(-np.pi, np.pi, pm.nv))
        v, a, tau = (rng.uniform(-2.0, 2.0, pm.nv) for _ in range(3))
        yield q, v, a, tau


def assert_rel(actual: np.ndarray, expected: np.ndarray, rtol: float = RTOL) -> None:
    """|actual - expected| <= rtol * max|expected|, entrywise in the max norm."""
    assert actual.shape == expected.shape
    scale = float(np.max(np.abs(expected)))
    err = float(np.max(np.abs(actual - expected)))
    assert err <= rtol * scale, f"error {err:.3e} against scale {scale:.3e}"


def full(M: np.ndarray) -> np.ndarray:
    """Pinocchio's matrix made full whatever the version (upper triangle mirrored)."""
    return np.triu(M) + np.triu(M, 1).T


def test_mass_matrix_and_minverse(robot):
    pm, pd = robot.pin_model, robot.create_data()
    ref = pm.createData()
    for q, *_ in states(robot):
        M = dynamics.mass_matrix(pm, pd, q)
        assert np.array_equal(M, M.T)
        assert_rel(M, full(pin.crba(pm, ref, q)))
        Minv = dynamics.minverse(pm, pd, q)
        assert np.array_equal(Minv, Minv.T)
        assert_rel(Minv, full(pin.computeMinverse(pm, ref, q)))
        assert_rel(Minv, np.linalg.inv(full(pin.crba(pm, ref, q))))


def test_mass_matrices_are_mass_matrix_row_by_row(robot):
    pm, pd = robot.pin_model, robot.create_data()
    qs = np.array([q for q, *_ in states(robot, seed=2)])
    Ms = dynamics.mass_matrices(pm, pd, qs)
    assert Ms.shape == (len(qs), pm.nv, pm.nv)
    for q, M in zip(qs, Ms, strict=True):
        assert np.array_equal(M, dynamics.mass_matrix(pm, pm.createData(), q))
    assert dynamics.mass_matrices(pm, pd, qs[:0]).shape == (0, pm.nv, pm.nv)


def test_vectors_match_pinocchio(robot):
    pm, pd = robot.pin_model, robot.create_data()
    ref = pm.createData()
    zero = np.zeros(pm.nv)
    for q, v, a, tau in states(robot, seed=1):
        assert_rel(dynamics.rnea(pm, pd, q, v, a), pin.rnea(pm, ref, q, v, a))
        nle = dynamics.nonlinear_effects(pm, pd, q, v)
        assert_rel(nle, pin.nonLinearEffects(pm, ref, q, v))
        assert np.array_equal(nle, pin.rnea(pm, ref, q, v, zero))
        assert_rel(dynamics.gravity(pm, pd, q), pin.computeGeneralizedGravity(pm, ref, q))
        acc = dynamics.aba(pm, pd, q, v, tau)
        assert_rel(acc, pin.aba(pm, ref, q, v, tau))
        M = full(pin.crba(pm, ref, q))
        assert_rel(acc, np.linalg.solve(M, tau - pin.nonLinearEffects(pm, ref, q, v)),
                   rtol=1e-9)


def test_rnea_into_writes_the_buffer(robot):
    pm, pd = robot.pin_model, robot.create_data()
    out = np.full(pm.nv, np.nan)
    for q, v, a, _ in states(robot, seed=2):
        got = dynamics.rnea_into(pm, pd, q, v, a, out)
        assert got is out
        assert np.array_equal(out, dynamics.rnea(pm, pd, q, v, a))


def test_results_are_copies(robot):
    """No result aliases the workspace: the next call does not change it."""
    pm, pd = robot.pin_model, robot.create_data()
    (q0, v0, a0, t0), (q1, v1, a1, t1) = list(states(robot, seed=3))[:2]
    calls = [
        (dynamics.mass_matrix, (q0,), (q1,)),
        (dynamics.minverse, (q0,), (q1,)),
        (dynamics.rnea, (q0, v0, a0), (q1, v1, a1)),
        (dynamics.nonlinear_effects, (q0, v0), (q1, v1)),
        (dynamics.gravity, (q0,), (q1,)),
        (dynamics.aba, (q0, v0, t0), (q1, v1, t1)),
    ]
    for fn, first, second in calls:
        x = fn(pm, pd, *first)
        kept = x.copy()
        fn(pm, pd, *second)
        assert np.array_equal(x, kept), fn.__name__


def test_robot_model_methods_use_dynamics(robot):
    pm, pd = robot.pin_model, robot.create_data()
    for q, v, a, tau in states(robot, seed=4):
        assert np.array_equal(robot.mass_matrix(q), dynamics.mass_matrix(pm, pd, q))
        assert np.array_equal(robot.nonlinear_effects(q, v),
                              dynamics.nonlinear_effects(pm, pd, q, v))
        assert np.array_equal(robot.coriolis(q, v), dynamics.nonlinear_effects(pm, pd, q, v)
                              - dynamics.gravity(pm, pd, q))
        assert np.array_equal(robot.gravity(q), dynamics.gravity(pm, pd, q))
        assert np.array_equal(robot.inverse_dynamics(q, v, a), dynamics.rnea(pm, pd, q, v, a))
        assert np.array_equal(robot.forward_dynamics(q, v, tau),
                              dynamics.aba(pm, pd, q, v, tau))


def test_create_data_is_a_fresh_workspace():
    model = RobotModel.scara()
    a, b = model.create_data(), model.create_data()
    assert isinstance(a, pin.Data)
    assert a is not b and a is not model.pin_data


def test_symmetrize_upper_from_upper_triangle_only():
    rng = np.random.default_rng(5)
    S = rng.normal(size=(6, 6))
    S = S + S.T
    upper = np.triu(S)
    assert np.array_equal(dynamics.symmetrize_upper(upper), S)
    garbage = upper + np.tril(rng.normal(size=(6, 6)), -1)  # the lower triangle is ignored
    assert np.array_equal(dynamics.symmetrize_upper(garbage), S)
    assert np.array_equal(upper, np.triu(S))  # the input is not changed


def test_upper_only_pinocchio_is_fixed_up(monkeypatch):
    """A Pinocchio whose CRBA and computeMinverse fill only the upper triangle."""
    model = RobotModel.scara()
    pm, ref = model.pin_model, model.pin_model.createData()
    q = next(states(model, seed=6))[0]
    expected_M = full(pin.crba(pm, ref, q))
    expected_Minv = full(pin.computeMinverse(pm, ref, q))
    crba, minverse = pin.crba, pin.computeMinverse
    monkeypatch.setattr(pin, "crba", lambda *args: np.triu(crba(*args)))
    monkeypatch.setattr(pin, "computeMinverse", lambda *args: np.triu(minverse(*args)))
    fresh = RobotModel.scara()  # a new model: found out under the patch
    pm2, pd2 = fresh.pin_model, fresh.create_data()
    assert not np.array_equal(pin.crba(pm2, pd2, q), expected_M)  # the patch is in force
    assert np.array_equal(dynamics.mass_matrix(pm2, pd2, q), expected_M)
    assert np.array_equal(dynamics.minverse(pm2, pd2, q), expected_Minv)
