"""The compiled task-space kinematics agree with Pinocchio to 1e-12.

References, all Pinocchio (through :mod:`scara_pin.model.frames` where the laws use it):

* position and Jacobians: ``frames.point_kinematics`` (``computeFrameJacobian``,
  ``LOCAL_WORLD_ALIGNED``); rotation: ``data.oMf[fid].rotation``;
* ``Jdot v``: ``frames.point_acceleration_bias`` (``forwardKinematics(q, v, 0)``,
  ``getFrameClassicalAcceleration``, ``getFrameVelocity``);
* ``pin.log3``, ``pin.Jlog3``, ``frames.rotation_error``.

Tolerance: ``|ours - reference|_max <= 1e-12 * max(1, |reference|_max)`` as in
``test_compiled_frames.py`` (measured: a few 1e-16, 1e-15 for ``Jdot v``), relative to
``|reference|`` for the rotation vectors of tiny angles. Two bands where Pinocchio's own
evaluation loses digits are checked against exact values instead (documented at each
test): ``log3`` for ``pi - 3e-2 < theta < pi - 3.5e-3`` and ``Jlog3`` for
``1e-4 < theta < 1e-2``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from test_compiled_frames import random_tree, support_columns

from scara_pin import RobotModel
from scara_pin.engines import compiled_model as cmodel
from scara_pin.engines import frames as cf
from scara_pin.engines import task_kinematics as ct
from scara_pin.errors import ShapeError
from scara_pin.jit import jit
from scara_pin.model import frames

RTOL = 1e-12
EPS = float(np.finfo(float).eps)

_ROBOTS = {
    "scara": RobotModel.scara().pin_model,
    "ur5": RobotModel.from_example_robot_data("ur5").pin_model,
    "panda": RobotModel.from_example_robot_data("panda", mimic="independent").pin_model,
}
_COMPILED = {k: cmodel.compile_model(m) for k, m in _ROBOTS.items()}

CASES = [("scara", "link3"), ("scara", "link2"), ("ur5", "tool0"), ("ur5", "wrist_2_link"),
         ("panda", "panda_hand_tcp"), ("panda", "panda_link4")]


def assert_close(ours: np.ndarray, ref: np.ndarray, what: str = "", rtol: float = RTOL) -> None:
    ref = np.asarray(ref, dtype=float)
    assert ours.shape == ref.shape, what
    scale = max(1.0, float(np.abs(ref).max(initial=0.0)))
    err = float(np.abs(ours - ref).max(initial=0.0))
    assert err <= rtol * scale, f"{what}: max error {err:.3e} > {rtol:g} * {scale:.3e}"


def pinocchio_reference(model: pin.Model, fid: int, offset: np.ndarray, q: np.ndarray,
                        v: np.ndarray) -> tuple[np.ndarray, ...]:
    """Pinocchio's p, R, Jp, Jw and (Jdot v linear, angular), as the task laws take them."""
    data = model.createData()
    p, Jp, Jw = frames.point_kinematics(model, data, q, fid, offset)
    # eigenpy hands a 6 x 1 Jacobian (nv = 1) over as a vector
    Jp, Jw = Jp.reshape(3, model.nv), Jw.reshape(3, model.nv)
    R = data.oMf[fid].rotation.copy()
    lin, ang = frames.point_acceleration_bias(model, data, q, v, fid, offset)
    return p, R, Jp, Jw, np.concatenate([lin, ang])


def compare(model: pin.Model, cm: cmodel.CompiledModel, frame: str, offset, q, v) -> None:
    """The compiled task kinematics against Pinocchio at one state."""
    fp = cf.compile_frame_point(model, cm, frame, offset)
    fid = frames.frame_id(model, frame)
    ref = pinocchio_reference(model, fid, fp.offset, q, v)
    ours = ct.point_task_kinematics(cm, fp, q, v)
    for name, a, b in zip(("p", "R", "Jp", "Jw", "Jdot v"), ours, ref, strict=True):
        assert_close(a, b, f"{frame} {name}")
    off = sorted(set(range(model.nv)) - support_columns(model, fid))
    assert not ours[2][:, off].any() and not ours[3][:, off].any(), "columns off the support"


# ------------------------------------------------------------------- the three robots
@pytest.mark.parametrize(("name", "frame"), CASES)
def test_robot_frames_match_pinocchio_seeded(name, frame):
    model, cm = _ROBOTS[name], _COMPILED[name]
    rng = np.random.default_rng(21)
    pin.seed(21)
    for _ in range(20):
        q = pin.randomConfiguration(model)
        q = np.where(rng.random(model.nq) < 0.3, rng.uniform(-4, 4, model.nq), q)
        v = rng.normal(0.0, 2.0, model.nv)
        compare(model, cm, frame, rng.normal(0.0, 0.2, 3), q, v)
    compare(model, cm, frame, None, pin.neutral(model), np.zeros(model.nv))


@pytest.mark.parametrize(("name", "frame"), CASES)
@settings(max_examples=30, deadline=None)
@given(data=st.data())
def test_robot_frames_match_pinocchio_hypothesis(name, frame, data):
    model, cm = _ROBOTS[name], _COMPILED[name]
    q = data.draw(hnp.arrays(float, model.nq, elements=st.floats(-4.0, 4.0)), label="q")
    v = data.draw(hnp.arrays(float, model.nv, elements=st.floats(-5.0, 5.0)), label="v")
    offset = data.draw(hnp.arrays(float, 3, elements=st.floats(-1.0, 1.0)), label="offset")
    compare(model, cm, frame, offset, q, v)


def test_every_frame_of_the_robots():
    rng = np.random.default_rng(4)
    for name, model in _ROBOTS.items():
        q = pin.randomConfiguration(model)
        v = rng.normal(0.0, 2.0, model.nv)
        for f in model.frames:
            compare(model, _COMPILED[name], f.name, rng.normal(0.0, 0.3, 3), q, v)


def test_bias_is_the_derivative_of_the_jacobians():
    """Independently of Pinocchio: ``Jdot v`` by central differences of ``J(q + t v)``."""
    model, cm = _ROBOTS["panda"], _COMPILED["panda"]
    fp = cf.compile_frame_point(model, cm, "panda_hand_tcp", (0.05, -0.02, 0.1))
    rng = np.random.default_rng(8)
    q, v = pin.randomConfiguration(model), rng.normal(0.0, 1.0, model.nv)
    h = 1e-5
    _, _, jp1, jw1, _ = ct.point_task_kinematics(cm, fp, q + h * v, v)
    _, _, jp0, jw0, _ = ct.point_task_kinematics(cm, fp, q - h * v, v)
    fd = np.concatenate([(jp1 - jp0) @ v, (jw1 - jw0) @ v]) / (2 * h)
    bias = ct.point_task_kinematics(cm, fp, q, v)[4]
    assert np.abs(bias).max() > 0.1
    assert_close(bias, fd, "Jdot v vs finite differences", rtol=1e-8)


# ----------------------------------------------------------- random trees, any axes
@pytest.mark.parametrize("seed", range(8))
def test_random_trees_match_pinocchio(seed):
    rng = np.random.default_rng(100 + seed)
    model, names = random_tree(rng, int(rng.integers(1, 10)))
    cm = cmodel.compile_model(model)
    for _ in range(5):
        q = rng.uniform(-4.0, 4.0, model.nq)
        v = rng.normal(0.0, 2.0, model.nv)
        for name in names:
            compare(model, cm, name, rng.normal(0.0, 0.5, 3), q, v)


def test_base_frame_is_fixed():
    rng = np.random.default_rng(1)
    model, _ = random_tree(rng, 3)
    cm = cmodel.compile_model(model)
    fp = cf.compile_frame_point(model, cm, "base_tool", [0.1, 0.2, 0.3])
    p, R, jp, jw, bias = ct.point_task_kinematics(cm, fp, rng.uniform(-1, 1, model.nq),
                                                  rng.normal(size=model.nv))
    M = model.frames[model.getFrameId("base_tool")].placement
    assert_close(p, M.translation + M.rotation @ [0.1, 0.2, 0.3], "base point")
    assert_close(R, M.rotation, "base rotation")
    assert not jp.any() and not jw.any() and not bias.any()


# ------------------------------------------------------------------ arrays and calls
def test_frame_point_carries_the_frame_rotation():
    model, cm = _ROBOTS["panda"], _COMPILED["panda"]
    fp = cf.compile_frame_point(model, cm, "panda_hand_tcp", (0.0, 0.0, 0.05))
    assert fp.freal.shape == (cf.FREAL_SIZE,) == (12,)
    np.testing.assert_array_equal(fp.freal[3:].reshape(3, 3), fp.placement_rotation)
    assert ct.task_workspace(fp).shape == fp.workspace().shape == (7, cf.WS_COLS)


def test_short_freal_is_refused_by_the_kernel():
    model, cm = _ROBOTS["scara"], _COMPILED["scara"]
    fp = cf.compile_frame_point(model, cm, "link3", None)
    nv = cm.nv
    with pytest.raises(ValueError, match="FREAL_SIZE"):
        ct.point_task_kinematics_into(cm.jint, cm.jreal, fp.path, fp.freal[:3].copy(),
                                      np.zeros(cm.nq), np.zeros(nv), np.empty(3),
                                      np.empty((3, 3)), np.empty((3, nv)), np.empty((3, nv)),
                                      np.empty(6), ct.task_workspace(fp))


@jit
def _loop(jint, jreal, path, freal, qs, vs, R_des, out):  # pragma: no cover - compiled
    """A compiled caller: every kernel of the module at each state, into preallocated rows."""
    nv = vs.shape[1]
    p = np.empty(3)
    R = np.empty((3, 3))
    Jp = np.empty((3, nv))
    Jw = np.empty((3, nv))
    b = np.empty(6)
    e = np.empty(3)
    J = np.empty((3, 3))
    ws = np.empty((max(1, path.shape[0]), 6))
    for k in range(qs.shape[0]):
        ct.point_task_kinematics_into(jint, jreal, path, freal, qs[k], vs[k], p, R, Jp, Jw, b,
                                      ws)
        ct.rotation_error_into(R, R_des, e)
        ct.jlog3_into(R, J)
        ct.log3_into(R, out[k, 9:12])
        out[k, 0:3] = p
        out[k, 3:9] = b
        out[k, 12:15] = e
        out[k, 15:24] = J.ravel()


def test_kernels_are_callable_from_a_compiled_loop():
    model, cm = _ROBOTS["ur5"], _COMPILED["ur5"]
    fp = cf.compile_frame_point(model, cm, "tool0", (0.0, 0.0, 0.1))
    rng = np.random.default_rng(2)
    qs = np.array([pin.randomConfiguration(model) for _ in range(4)])
    vs = rng.normal(size=(4, model.nv))
    R_des = pin.exp3(rng.normal(size=3))
    out = np.empty((4, 24))
    _loop(cm.jint, cm.jreal, fp.path, fp.freal, qs, vs, R_des, out)
    fid = frames.frame_id(model, "tool0")
    for k in range(4):
        p, R, _, _, bias = pinocchio_reference(model, fid, fp.offset, qs[k], vs[k])
        assert_close(out[k, 0:3], p, "p")
        assert_close(out[k, 3:9], bias, "Jdot v")
        assert_close(out[k, 9:12], pin.log3(R), "log3")
        assert_close(out[k, 12:15], frames.rotation_error(R, R_des), "rotation error")
        assert_close(out[k, 15:24].reshape(3, 3), pin.Jlog3(R), "Jlog3")


def test_wrappers_check_shapes():
    model, cm = _ROBOTS["scara"], _COMPILED["scara"]
    fp = cf.compile_frame_point(model, cm, "link3", None)
    with pytest.raises(ShapeError, match=r"q must have shape \(4,\)"):
        ct.point_task_kinematics(cm, fp, np.zeros(3), np.zeros(4))
    with pytest.raises(ShapeError, match=r"v must have shape \(4,\)"):
        ct.point_task_kinematics(cm, fp, np.zeros(4), np.zeros(5))
    with pytest.raises(ShapeError, match=r"R must have shape \(3, 3\)"):
        ct.log3(np.eye(4))
    with pytest.raises(ShapeError, match=r"R_des"):
        ct.rotation_error(np.eye(3), np.zeros(3))


# ------------------------------------------------------------------ log3 and Jlog3
def _unit(rng) -> np.ndarray:
    u = rng.normal(size=3)
    return u / np.linalg.norm(u)


def pinocchio_log3_error(theta: float) -> float:
    """A bound on the rounding error of ``pin.log3`` itself at angle ``theta``.

    Away from ``pi`` Pinocchio returns ``theta / sin(theta)`` times the axial vector of
    ``(R - R^T) / 2``, with ``theta = acos((tr R - 1) / 2)``: rounding errors of ``eps`` in
    the entries become ``eps theta / sin(theta)^2`` (measured: 2.6e-11 just before its
    switch to the quaternion at ``cos theta = -1 + eps^(1/3)``, ``pi - 3.5e-3``). Ours takes
    the quaternion from ``theta > 2 pi / 3`` on and is exact to 1e-15 there.
    """
    if np.cos(theta) < -1.0 + EPS ** (1.0 / 3.0):
        return 0.0
    return 8.0 * EPS * theta / max(np.sin(theta) ** 2, 1e-300)


def exact_jlog3(r: np.ndarray) -> np.ndarray:
    """Jlog3 as the inverse of the right Jacobian of exp3 (independent of both codes).

    ``Jr(r) = I - (1 - cos t) / t^2 [r]x + (t - sin t) / t^3 [r]x^2``, with
    ``1 - cos t = 2 sin(t/2)^2`` and the series of ``(t - sin t) / t^3`` for small ``t``:
    no cancellation, so exact to a few ulps for every angle in ``[0, pi]``.
    """
    t = float(np.linalg.norm(r))
    K = pin.skew(r)
    if t < 1e-2:
        t2 = t * t
        b = 0.5 - t2 / 24.0 + t2 * t2 / 720.0 - t2 ** 3 / 40320.0
        c = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0 - t2 ** 3 / 362880.0
    else:
        b = 2.0 * np.sin(0.5 * t) ** 2 / (t * t)
        c = (t - np.sin(t)) / t ** 3
    return np.linalg.inv(np.eye(3) - b * K + c * K @ K)


def test_log3_and_jlog3_at_random_rotations():
    rng = np.random.default_rng(31)
    for _ in range(3000):
        r = _unit(rng) * rng.uniform(0.0, np.pi)
        R = pin.exp3(r)
        theta = float(np.linalg.norm(r))
        ref = pin.log3(R)
        ours = ct.log3(R)
        tol = RTOL * max(1.0, theta) + pinocchio_log3_error(theta)
        assert np.abs(ours - ref).max() <= tol, (theta, ours, ref)
        # the exact value: the vector R was made from (exp3 rounds to a few ulps)
        assert np.abs(ours - r).max() <= 1e-14, (theta, ours, r)
        J = ct.jlog3(R)
        assert_close(J, exact_jlog3(r), f"Jlog3 exact, theta {theta}", rtol=1e-13)
        if 1e-2 < theta and pinocchio_log3_error(theta) < 1e-13:
            assert_close(J, pin.Jlog3(R), f"Jlog3 vs Pinocchio, theta {theta}")


def test_log3_where_pinocchio_loses_digits():
    """Just below pi Pinocchio's log3 is off by up to 2.6e-11; ours is exact to 1e-15."""
    rng = np.random.default_rng(32)
    worst_pin = 0.0
    for theta in np.pi - np.geomspace(3e-2, 3.6e-3, 40):
        u = _unit(rng)
        R = pin.exp3(theta * u)
        assert np.abs(ct.log3(R) - theta * u).max() <= 4e-15
        worst_pin = max(worst_pin, float(np.abs(pin.log3(R) - theta * u).max()))
    assert worst_pin > 1e-13  # the band is one where the reference is the less accurate


@pytest.mark.parametrize("theta", [0.0, 1e-12, 1e-9, 1e-7, 1e-5])
def test_log3_and_jlog3_near_identity(theta):
    rng = np.random.default_rng(33)
    for _ in range(50):
        r = _unit(rng) * theta
        R = pin.exp3(r)
        ref = pin.log3(R)
        ours = ct.log3(R)
        # relative to the tiny vector itself
        assert np.abs(ours - ref).max() <= RTOL * theta, (ours, ref)
        assert np.abs(ours - r).max() <= RTOL * theta, (ours, r)
        assert_close(ct.jlog3(R), pin.Jlog3(R), f"Jlog3 at {theta}")
        assert_close(ct.jlog3(R), exact_jlog3(r), f"Jlog3 exact at {theta}")
    np.testing.assert_array_equal(ct.log3(np.eye(3)), np.zeros(3))
    np.testing.assert_array_equal(ct.jlog3(np.eye(3)), np.eye(3))


@pytest.mark.parametrize("theta", [1e-4, 2e-4, 5e-4, 1e-3, 1.001e-3, 3e-3, 1e-2])
def test_jlog3_where_pinocchio_loses_digits(theta):
    """For 1e-4 < theta < 1e-2 Pinocchio's ``sin / (1 - cos)`` cancels (1e-9 at 2e-4).

    Ours (``1 / tan(theta / 2)``, Taylor below 1e-3) against the exact inverse of ``Jr``;
    its log3 against Pinocchio's there (accurate: the axial-vector formula).
    """
    rng = np.random.default_rng(34)
    for _ in range(50):
        r = _unit(rng) * theta
        R = pin.exp3(r)
        assert_close(ct.jlog3(R), exact_jlog3(r), f"Jlog3 at {theta}", rtol=1e-14)
        assert np.abs(ct.log3(R) - pin.log3(R)).max() <= 1e-12 * theta


@pytest.mark.parametrize("gap", [1e-3, 1e-6, 1e-9, 0.0])
def test_log3_and_jlog3_near_pi(gap):
    rng = np.random.default_rng(35)
    theta = np.pi - gap
    axes = [_unit(rng) for _ in range(200)]
    # ties of the largest diagonal entry, and negative components: the sign convention
    axes += [np.array(a, float) / np.linalg.norm(a) for a in
             [(1, 0, 0), (0, -1, 0), (0, 0, 1), (1, -1, 0), (0, 1, -1), (-1, 0, 1),
              (1, 1, 1), (1, -1, 1), (-1, -1, 1), (1, 1, 0), (-1, 1, 0)]]
    for u in axes:
        mats = [pin.exp3(theta * u), pin.AngleAxis(theta, u).matrix()]
        if gap == 0.0:
            mats.append(2.0 * np.outer(u, u) - np.eye(3))  # exactly symmetric
        for R in mats:
            ref = pin.log3(R)
            ours = ct.log3(R)
            assert_close(ours, ref, f"log3 at pi - {gap}, axis {u}")
            assert abs(np.linalg.norm(ours) - theta) <= 1e-14
            assert_close(ct.jlog3(R), pin.Jlog3(R), f"Jlog3 at pi - {gap}, axis {u}")
            assert_close(ct.jlog3(R), exact_jlog3(ref), f"Jlog3 exact at pi - {gap}")


def test_log3_renormalises_as_pinocchio():
    """A rotation perturbed off SO(3) by 1e-7: both re-orthonormalise the same way."""
    rng = np.random.default_rng(36)
    for _ in range(200):
        R = pin.exp3(_unit(rng) * rng.uniform(0.0, 3.0)) + rng.normal(0.0, 1e-7, (3, 3))
        theta = float(np.linalg.norm(pin.log3(R)))
        tol = RTOL * max(1.0, theta) + pinocchio_log3_error(theta)
        assert np.abs(ct.log3(R) - pin.log3(R)).max() <= tol


def test_rotation_error_matches_frames():
    rng = np.random.default_rng(37)
    for _ in range(500):
        R = pin.exp3(_unit(rng) * rng.uniform(0.0, np.pi))
        R_des = pin.exp3(_unit(rng) * rng.uniform(0.0, np.pi))
        ref = frames.rotation_error(R, R_des)
        theta = float(np.linalg.norm(ref))
        tol = RTOL * max(1.0, theta) + pinocchio_log3_error(theta)
        assert np.abs(ct.rotation_error(R, R_des) - ref).max() <= tol
        # a small error about the desired orientation
        r = _unit(rng) * 1e-6
        R = pin.exp3(r) @ R_des
        ref = frames.rotation_error(R, R_des)
        assert np.abs(ct.rotation_error(R, R_des) - ref).max() <= 2e-15
    R = pin.exp3(rng.normal(size=3))
    assert np.abs(ct.rotation_error(R, R)).max() <= 1e-15
