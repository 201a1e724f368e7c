"""The MuJoCo SCARA of ``benchmarks/bench_mujoco.py`` is the same SCARA as Pinocchio's.

The speed target of issue 14 compares a step of our closed loop with ``mujoco.mj_step`` of
"the same SCARA": its mass matrix and its bias forces (Coriolis, centrifugal, gravity)
equal Pinocchio's ``mass_matrix`` and ``nonlinear_effects`` of ``urdf/scara.urdf`` at
random states, to 1e-10, and it carries the paper's friction as ``frictionloss``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from benchmarks import bench_mujoco as bm  # noqa: E402
from scara_pin import RobotModel  # noqa: E402

TOL = 1e-10


@pytest.fixture(scope="module")
def robot():
    return RobotModel.scara()


@pytest.fixture(scope="module", params=[True, False], ids=["geoms", "bare"])
def mj(request):
    model = mujoco.MjModel.from_xml_string(bm.scara_mjcf(geoms=request.param))
    return model, mujoco.MjData(model)


def _states(n: int, seed: int = 14):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = np.concatenate([rng.uniform(-math.pi, math.pi, 3), rng.uniform(-0.05, 0.6, 1)])
        v = rng.uniform(-3.0, 3.0, 4)
        yield q, v


def _forward(model, data, q, v):
    data.qpos[:] = q
    data.qvel[:] = v
    data.qfrc_applied[:] = 0.0
    mujoco.mj_forward(model, data)


def test_layout_and_options(mj, robot):
    model, _ = mj
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    assert names == list(robot.joint_names) == ["q1", "q2", "q3", "d1"]
    assert model.nq == model.nv == 4
    hinge, slide = mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE
    assert list(model.jnt_type) == [hinge, hinge, hinge, slide]
    assert list(model.jnt_qposadr) == list(model.jnt_dofadr) == [0, 1, 2, 3]
    np.testing.assert_array_equal(model.dof_frictionloss, [0.2, 0.1, 0.1, 0.1])
    np.testing.assert_array_equal(model.dof_damping, 0.0)
    np.testing.assert_array_equal(model.dof_armature, 0.0)
    assert not model.jnt_limited.any()
    assert model.nu == 0
    assert model.opt.timestep == 1e-3
    np.testing.assert_array_equal(model.opt.gravity, [0.0, 0.0, -9.80665])
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    # contact-free: no geom can collide with anything
    assert not model.geom_contype.any() and not model.geom_conaffinity.any()
    assert math.isclose(float(model.body_mass.sum()), 0.38 + 0.34 + 0.25, rel_tol=1e-15)


def test_mass_matrix_equals_pinocchio(mj, robot):
    model, data = mj
    M = np.zeros((model.nv, model.nv))
    for q, v in _states(8):
        _forward(model, data, q, v)
        _full_m(model, data, M)
        np.testing.assert_allclose(M, robot.mass_matrix(q), rtol=0, atol=TOL)


def test_bias_force_equals_nonlinear_effects(mj, robot):
    model, data = mj
    for q, v in _states(8, seed=41):
        _forward(model, data, q, v)
        np.testing.assert_allclose(data.qfrc_bias, robot.nonlinear_effects(q, v),
                                   rtol=0, atol=TOL)
    # gravity alone (v = 0): only d1 carries weight, m3 g along +d1 (downwards)
    q = np.array(bm.Q0)
    _forward(model, data, q, np.zeros(4))
    np.testing.assert_allclose(data.qfrc_bias, [0.0, 0.0, 0.0, -0.25 * 9.80665],
                               rtol=0, atol=TOL)
    np.testing.assert_allclose(data.qfrc_bias, robot.nonlinear_effects(q, np.zeros(4)),
                               rtol=0, atol=TOL)


def test_tool_position_equals_pinocchio(mj, robot):
    """The tool body (behind q3 and d1, merged in MuJoCo) sits where Pinocchio puts link3."""
    import pinocchio as pin

    model, data = mj
    pm, pd = robot.pin_model, robot.pin_model.createData()
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "link3")
    for q, v in _states(5, seed=7):
        _forward(model, data, q, v)
        pin.forwardKinematics(pm, pd, q)
        np.testing.assert_allclose(data.xpos[bid], pd.oMi[pm.getJointId("d1")].translation,
                                   rtol=0, atol=TOL)
        np.testing.assert_allclose(data.xmat[bid].reshape(3, 3),
                                   pd.oMi[pm.getJointId("d1")].rotation, rtol=0, atol=TOL)


def test_frictionloss_is_a_constraint_and_it_holds(robot):
    """From rest, the vertical revolute joints stay (nearly: MuJoCo's friction is soft) put,
    while d1 slides under gravity against its 0.1 N of friction."""
    model = mujoco.MjModel.from_xml_string(bm.scara_mjcf(geoms=True))
    data = mujoco.MjData(model)
    data.qpos[:] = bm.Q0
    mujoco.mj_step(model, data, nstep=200)
    assert data.nefc == 4  # one dof-friction row per joint
    np.testing.assert_allclose(data.qpos[:3], bm.Q0[:3], atol=1e-6)
    a_free = 9.80665 - 0.1 / 0.25  # d1: (m3 g - alpha) / m3
    t = 200 * 1e-3
    assert math.isclose(float(data.qvel[3]), a_free * t, rel_tol=2e-2)


def test_zero_friction_and_bad_input():
    model = mujoco.MjModel.from_xml_string(bm.scara_mjcf({}))
    np.testing.assert_array_equal(model.dof_frictionloss, 0.0)
    with pytest.raises(ValueError, match="unknown joints"):
        bm.scara_mjcf({"q9": 1.0})


def test_timing_smoke():
    res = bm.mj_step_time(repeats=1, steps=200)
    assert res["python_loop_us"]["best"] > 0.0
    assert res["nstep_available"] and res["nstep_us"]["best"] > 0.0
    np.testing.assert_allclose(res["qpos_end"][:3], bm.Q0[:3], atol=1e-6)
    assert res["qpos_end"][3] > 0.0


def test_run_without_mujoco(monkeypatch):
    monkeypatch.setattr(bm, "_mujoco", lambda: None)
    res = bm.run(repeats=1, steps=10)
    assert res["available"] is False and "not installed" in res["reason"]
    assert "not measured" in bm.summary_lines(res)[0]


def test_summary_without_mujoco():
    lines = bm.summary_lines({"available": False, "reason": "mujoco is not installed"})
    assert lines == ["mujoco mj_step: not measured (mujoco is not installed)"]


def _full_m(model, data, out) -> None:
    """Dense M: ``mj_fullM(m, d, dst)`` (mujoco 4) or ``mj_fullM(m, dst, qM)`` (mujoco 3)."""
    try:
        mujoco.mj_fullM(model, data, out)
    except TypeError:
        mujoco.mj_fullM(model, out, data.qM)
