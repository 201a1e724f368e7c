"""Robots with other joint kinds: continuous joints (nq != nv) and refused multi-DOF joints.

Reference values
----------------
* Pinocchio stores a continuous joint (URDF ``type="continuous"``) as ``(cos θ, sin θ)``:
  two configuration entries, one velocity entry (Pinocchio's ``JointModelRevoluteUnbounded``
  documentation; checked here against ``pin.integrate``, which advances θ by ``v dt``).
* A ``floating`` joint is Pinocchio's free-flyer (nq = 7, nv = 6), a ``planar`` joint has
  nq = 4, nv = 3 (URDF specification, joint types).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from scara_pin import (
    ModelError,
    Plant,
    RobotModel,
    RunMetadata,
    ShapeError,
    SimResult,
    SimulationDiverged,
    ZeroController,
    simulate,
)
from scara_pin.app.build import build
from scara_pin.app.cli import main
from scara_pin.app.scenario import load_scenario
from scara_pin.controllers import (
    ComputedTorquePD,
    IntegralSlidingModeForce,
    SlidingModeTracker,
    Trajectory,
    check_sliding_conditions,
)
from scara_pin.errors import MetadataError, ScenarioError
from scara_pin.model import wrap_to_pi

_LINK = (
    '<link name="{name}"><inertial><origin xyz="{c} 0 0"/><mass value="{m}"/>'
    '<inertia ixx="0.01" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>'
)
_LIMIT = '<limit lower="-2.5" upper="2.5" effort="50" velocity="10"/>'


def chain_urdf(*kinds: str) -> str:
    """A serial arm of joints ``j1, j2, ...`` of the given URDF types.

    ``j1`` turns about z (gravity does not act on it), the others about y, each link
    0.5 m long.  Revolute and prismatic joints get limits [-2.5, 2.5].
    """
    links, joints = ['<link name="l0"/>'], []
    for i, kind in enumerate(kinds, start=1):
        links.append(_LINK.format(name=f"l{i}", c=0.25, m=1.0 / i))
        origin = '<origin xyz="0.5 0 0"/>' if i > 1 else ""
        axis = "0 0 1" if i == 1 else "0 1 0"
        limit = _LIMIT if kind in ("revolute", "prismatic") else ""
        joints.append(f'<joint name="j{i}" type="{kind}"><parent link="l{i - 1}"/>'
                      f'<child link="l{i}"/>{origin}<axis xyz="{axis}"/>{limit}</joint>')
    return '<robot name="arm">' + "".join(links) + "".join(joints) + "</robot>"


# ---------------------------------------------------------------- refused joint kinds
@pytest.mark.parametrize(("kind", "said", "dof"), [
    ("floating", "floating (free-flyer)", 6),
    ("planar", "planar", 3),
])
def test_multi_dof_joint_refused_at_load(kind, said, dof):
    with pytest.raises(ModelError) as info:
        RobotModel(chain_urdf(kind, "revolute"))
    msg = str(info.value)
    assert "\n" not in msg
    assert f"joint 'j1' is a {said} joint ({dof} degrees of freedom)" in msg, msg
    assert "revolute, prismatic, continuous" in msg, msg


# ---------------------------------------------------------------- joint positions
@pytest.fixture(scope="module")
def arm() -> RobotModel:
    """Continuous j1 (about z), revolute j2 and j3: their configuration indices are 2 and 3,
    their velocity indices 1 and 2."""
    return RobotModel(chain_urdf("continuous", "revolute", "revolute"), name="arm")


def test_layout_of_a_continuous_joint(arm):
    assert (arm.nq, arm.nv) == (4, 3)
    assert arm.has_continuous and not RobotModel.scara().has_continuous
    assert arm.joint_kinds == {"j1": "continuous", "j2": "revolute", "j3": "revolute"}
    assert arm.configuration_indices.tolist() == [0, 2, 3]
    assert arm.continuous_joints.tolist() == [True, False, False]


def test_configuration_and_joint_positions(arm):
    pos = np.array([2.9, 0.3, -1.2])
    q = arm.configuration(pos)
    assert q.tolist() == [math.cos(2.9), math.sin(2.9), 0.3, -1.2]
    assert np.allclose(arm.joint_positions(q), pos, rtol=0, atol=1e-15)
    # an angle past pi comes back in (-pi, pi]: the same joint position, a whole turn less
    back = arm.joint_positions(arm.configuration([4.0, 0.0, 0.0]))
    assert back[0] == pytest.approx(4.0 - 2 * math.pi, abs=1e-15)
    # Pinocchio's own motion: integrate advances the angle by v dt across pi
    q1 = pin.integrate(arm.pin_model, arm.configuration([3.0, 0.0, 0.0]), np.array([0.5, 0, 0]))
    assert arm.joint_positions(q1)[0] == pytest.approx(3.5 - 2 * math.pi, abs=1e-14)
    assert np.array_equal(arm.joint_positions(arm.neutral()), np.zeros(3))


def test_joint_positions_checked(arm):
    with pytest.raises(ShapeError, match=r"q must have shape \(4,\)"):
        arm.joint_positions(np.zeros(3))
    with pytest.raises(ShapeError, match=r"positions must have shape \(3,\)"):
        arm.configuration(np.zeros(4))


def test_identity_without_continuous_joints():
    scara = RobotModel.scara()
    q = np.array([0.1, -0.2, 0.3, 0.04])
    assert scara.joint_positions(q).tobytes() == q.tobytes()
    assert scara.configuration(q).tobytes() == q.tobytes()


def test_wrap_to_pi():
    x = np.array([math.pi, -math.pi, 3 * math.pi, 0.5, -0.5, 7.0])
    # references: (-pi, pi] by definition; 7 - 2 pi
    assert wrap_to_pi(x).tolist() == pytest.approx([math.pi, math.pi, math.pi, 0.5, -0.5,
                                                    7.0 - 2 * math.pi], abs=1e-14)


# ---------------------------------------------------------------- SimResult.joint_positions
def _result(q, kinds, names, q_des=None) -> SimResult:
    n, nv = len(q), len(names)
    z = np.zeros((n, nv))
    logs = {} if q_des is None else {"q_des": q_des}
    return SimResult(t=np.arange(n) * 0.1, q=q, v=z, tau=z, contact_force=np.zeros((n, 0)),
                     friction=z, disturbance=z, logs=logs, joint_names=tuple(names),
                     metadata=RunMetadata(joint_kinds=kinds))


def test_result_joint_positions_unwrapped(arm):
    angle = np.linspace(0.0, 9.0, 40)  # more than a turn: crosses pi and 3 pi
    pos = np.column_stack([angle, 0.1 * angle, -0.5 * np.sin(angle)])
    q = np.array([arm.configuration(p) for p in pos])
    res = _result(q, arm.joint_kinds, arm.joint_names)
    got = res.joint_positions()
    assert got.shape == (40, 3)
    assert np.allclose(got, pos, rtol=0, atol=1e-12)
    # on the branch of the desired position: a trajectory that starts one turn up
    turn = np.array([2 * math.pi, 0.0, 0.0])
    res = _result(q, arm.joint_kinds, arm.joint_names, q_des=pos + turn)
    assert np.allclose(res.joint_positions()[:, 0], angle + 2 * math.pi, rtol=0, atol=1e-12)


def test_result_joint_positions_is_q_without_continuous_joints():
    q = np.random.default_rng(0).normal(size=(5, 4))
    kinds = {"q1": "revolute", "q2": "revolute", "q3": "revolute", "d1": "prismatic"}
    res = _result(q, kinds, kinds)
    assert res.joint_positions() is res.q
    assert _result(q, {}, kinds).joint_positions() is q  # a result assembled by hand


def test_result_joint_positions_bad_kinds(arm):
    q = np.zeros((3, 4))
    with pytest.raises(MetadataError, match=r"joint_kinds'\]\['j1'\] is 'spherical'"):
        _result(q, {**arm.joint_kinds, "j1": "spherical"}, arm.joint_names).joint_positions()
    with pytest.raises(MetadataError, match=r"q has 4 columns"):
        _result(q, {}, arm.joint_names).joint_positions()
    with pytest.raises(MetadataError, match=r"needs 4 columns"):
        _result(np.zeros((3, 5)), arm.joint_kinds, arm.joint_names).joint_positions()


def test_simulate_records_kinds_and_positions(arm):
    # j1 spins freely at 2 rad/s (no friction, no gravity about z): over 2.5 turns in 8 s
    q0 = arm.configuration([0.0, 0.0, 0.0])
    res = simulate(Plant(arm), ZeroController(arm.nv), q0, [2.0, 0.0, 0.0], 8.0, dt=1e-3)
    assert res.metadata.joint_kinds == {"j1": "continuous", "j2": "revolute",
                                        "j3": "revolute"}
    assert list(res.metadata.joint_kinds) == list(res.joint_names)
    pos = res.joint_positions()
    assert pos.shape == (len(res), 3)
    # the angle's history is continuous: its slope is the velocity, its end the integral
    assert np.allclose(np.gradient(pos[:, 0], res.t)[1:-1], res.v[1:-1, 0], atol=1e-2)
    assert pos[-1, 0] == pytest.approx(np.trapezoid(res.v[:, 0], res.t), abs=1e-3)
    assert pos[-1, 0] > 2 * 2 * math.pi
    # the revolute joints are their own configuration entries
    assert np.array_equal(pos[:, 1:], res.q[:, 2:])


def test_limits_check_names_the_joint_by_velocity_index(arm):
    # j2 (configuration index 2, velocity index 1) driven out of [-2.5, 2.5] by far (7.5)
    push = 200.0

    def controller(t, q, v):
        return np.array([0.0, push, 0.0])

    with pytest.raises(SimulationDiverged, match=r"joint 'j2' left its limits by far") as info:
        simulate(Plant(arm), controller, arm.neutral(), np.zeros(3), 5.0, dt=1e-3)
    assert info.value.joint == "j2"


# ---------------------------------------------------------------- laws
def _tracker(model, joints, qd, beta=1.0):
    return SlidingModeTracker(model, Trajectory.constant(qd), joints=joints, mu=2.0,
                              lam=1.0, beta=beta)


def test_tracker_error_wrapped_for_a_continuous_joint(arm):
    law = _tracker(arm, None, [3.0, 0.4, -0.2])
    q = arm.configuration([-3.0, 0.5, -0.3])  # -3 is 2 pi - 3 = 3.283: 0.283 past 3
    e = law.position_error(q, np.array([3.0, 0.4, -0.2]))
    assert e == pytest.approx([2 * math.pi - 6.0, 0.1, -0.1], abs=1e-12)
    # s = mu e + edot (eq. 8), at rest
    assert law.sliding_variable(0.0, q, np.zeros(3)) == pytest.approx(2.0 * e, abs=1e-12)
    # a desired angle wound up two turns: the same error
    e2 = law.position_error(q, np.array([3.0 + 4 * math.pi, 0.4, -0.2]))
    assert e2 == pytest.approx(e, abs=1e-12)


def test_tracker_and_pd_read_positions_by_configuration_index(arm):
    # on j3 alone (velocity index 2, configuration index 3)
    q = arm.configuration([1.0, 0.5, -0.3])
    law = _tracker(arm, ["j3"], [0.0])
    assert law.position_error(q, np.array([0.0])) == pytest.approx([-0.3], abs=1e-15)
    pd = ComputedTorquePD(arm, Trajectory.constant([0.0]), joints=["j3"], kp=4.0, kd=1.0)
    tau = pd.start(1e-3)(0.0, q, np.zeros(3))
    a = np.array([0.0, 0.0, -4.0 * -0.3])  # qdd_d - kp e - kd edot on j3 alone
    assert tau == pytest.approx([0.0, 0.0, arm.inverse_dynamics(q, np.zeros(3), a)[2]],
                                abs=1e-12)


def test_pd_error_wrapped(arm):
    pd = ComputedTorquePD(arm, Trajectory.constant([3.0]), joints=["j1"], kp=4.0, kd=1.0)
    q = arm.configuration([-3.0, 0.0, 0.0])
    tau = pd.start(1e-3)(0.0, q, np.zeros(3))
    a = np.array([-4.0 * (2 * math.pi - 6.0), 0.0, 0.0])  # the error wrapped: 2 pi - 6
    assert tau[0] == pytest.approx(arm.inverse_dynamics(q, np.zeros(3), a)[0], abs=1e-12)


def test_force_law_refuses_a_continuous_joint(arm):
    with pytest.raises(ModelError, match=r"joint 'j1' of the force law is continuous; "
                                         r"expected a prismatic or revolute joint"):
        IntegralSlidingModeForce(arm, joint="j1", k=100.0, d0=0.1, f_desired=1.0, mu=1.0,
                                 lam=1.0, beta=1.0, gamma=1.0)
    law = IntegralSlidingModeForce(arm, joint="j3", k=100.0, d0=0.1, f_desired=1.0, mu=1.0,
                                   lam=1.0, beta=1.0, gamma=1.0)
    # the kernel reads j3's own position: its configuration index (3), not its velocity's
    assert law.lower_law().iparams[4] == arm.configuration_indices[2] == 3
    assert law.spring_force(0.3) == pytest.approx(100.0 * (0.3 - 0.1))  # eq. (16)


def test_sliding_conditions_on_a_continuous_arm(arm):
    law = _tracker(arm, ["j1", "j2"], [3.5, 0.2], beta=50.0)
    bounds = {"disturbance": 0.1, "friction": 0.1}
    report = check_sliding_conditions(arm, law, bounds)
    # what the tracked joints see at the desired positions (the hand-made configuration):
    # (M^-1)_JJ, their block of the inverse, since j3 is coupled to them (issue 19: the
    # law's switching reaches j1, j2 through M^-1; inv(M_JJ) would hold if j3 were not)
    q = arm.configuration([3.5, 0.2, 0.0])
    M = arm.mass_matrix(q)
    assert np.any(M[:2, 2] != 0.0)
    eig = np.linalg.eigvalsh(np.linalg.inv(M)[:2, :2])
    margin = eig[0] * 50.0 - eig[-1] * 0.4
    assert margin > 0
    assert report.checks[0].margin == pytest.approx(margin, rel=1e-12)
    # on the trajectory at t0 with v = 0: s0 = 0, reached at once
    assert report.reaching_time_bound == 0.0
    # from 0.1 rad past the desired angle (atan2 says 3.6 - 2 pi): |s0| = mu 0.1, (13)
    q0 = arm.configuration([3.6, 0.2, 0.0])
    report = check_sliding_conditions(arm, law, bounds, q0=q0, v0=np.zeros(3))
    assert report.reaching_time_bound == pytest.approx(2.0 * 0.1 / margin, rel=1e-9)


# ---------------------------------------------------------------- scenarios, command line
def _write(tmp_path: Path, urdf: str, body: str) -> Path:
    (tmp_path / "arm.urdf").write_text(urdf)
    path = tmp_path / "arm.toml"
    path.write_text('name = "arm"\nrobot = { urdf = "arm.urdf" }\n' + body)
    return path


HOLD = """
duration = 0.1
dt = 1e-3
[[controller.laws]]
type = "hold"
kp = 100.0
kd = 20.0
"""


@pytest.mark.parametrize(("kind", "said"), [("floating", "floating (free-flyer)"),
                                            ("planar", "planar")])
def test_cli_refuses_a_multi_dof_joint(tmp_path, capsys, kind, said):
    path = _write(tmp_path, chain_urdf(kind, "revolute"), HOLD)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("scara-pin: error: "), err
    assert f"joint 'j1' is a {said} joint" in err, err
    assert "revolute, prismatic, continuous" in err, err
    assert not out.exists()


def test_initial_positions_per_joint_and_hold(tmp_path):
    path = _write(tmp_path, chain_urdf("continuous", "revolute", "revolute"), HOLD + """
[initial]
q = { j1 = 3.5, j3 = -0.4 }
""")
    scenario, _ = load_scenario(str(path))
    built = build(scenario, path.parent)
    assert built.q0 == pytest.approx([math.cos(3.5), math.sin(3.5), 0.0, -0.4], abs=1e-15)
    hold = built.laws[0]
    assert hold.trajectory(0.0)[0].tolist() == [3.5, 0.0, -0.4]
    # held where it starts: no error although atan2 says 3.5 - 2 pi
    assert hold.position_error(built.q0, hold.trajectory(0.0)[0]) == pytest.approx(
        [0.0, 0.0, 0.0], abs=1e-12)
    with pytest.raises(ScenarioError, match=r"initial.q: expected 3 values"):
        build(load_scenario(str(_write(tmp_path, chain_urdf("continuous", "revolute",
                                                             "revolute"),
                                       HOLD + "[initial]\nq = [1.0, 0.0, 0.0, 0.0]\n")))[0],
              tmp_path)


ARM_SCENARIO = """
description = "continuous j1 about z, revolute j2 about y: j1 winds up past pi"
duration = 6.0
dt = 1e-3
control_period = 1e-3
seed = 0

[plant]
friction = { j1 = 0.2, j2 = 0.2 }

[plant.disturbance]
j1 = { type = "sinusoid", amplitude = 0.2, omega = 3.0 }

[initial]
q = { j1 = 0.0, j2 = 0.0 }

[controller]
discretization = "implicit"

[[controller.laws]]
type = "sliding_mode"
mu = 10.0
lam = 20.0
beta = 1.0
switching = "sign"
trajectory = { type = "waypoints", times = [0.0, 3.0], positions = [[0.0, 0.0], [8.0, 0.5]] }
"""


def test_end_to_end_continuous_arm(tmp_path):
    path = _write(tmp_path, chain_urdf("continuous", "revolute"), ARM_SCENARIO)
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    # figures and replay of a robot with nq != nv (the replay's desired path included)
    assert {"joint_j1.png", "joint_j2.png", "replay.html"} <= set(summary["files"])
    assert "postprocessing_errors" not in summary
    assert summary["success"] and summary["tracked_joints"] == ["j1", "j2"]
    res = SimResult.load(out / "result.npz")
    assert res.q.shape[1] == 3 and res.metadata.joint_kinds["j1"] == "continuous"
    pos = res.joint_positions()
    assert pos[-1, 0] == pytest.approx(8.0, abs=1e-2)  # 8 rad: more than a turn past 0
    half = res.t >= 3.0
    err = np.abs(pos[half] - res.logs["q_des"][half])
    assert err.max() < 1e-3, err.max(axis=0)
    # the summary measures the same error, on joint positions (not on cos/sin entries)
    assert max(summary["steady_max_abs_error"]) < 1e-3, summary["steady_max_abs_error"]
    assert summary["objectives"]["tracking"]["holds"]


def test_a_spring_on_a_continuous_joint_is_refused(tmp_path):
    from scara_pin import ModelError, Plant, RobotModel, UnilateralSpring

    model = RobotModel.from_urdf(chain_urdf("continuous", "revolute"))
    with pytest.raises(ModelError, match=r"UnilateralSpring on 'j1': the joint is continuous"):
        Plant(model, contacts=[UnilateralSpring("j1", 100.0, 0.5)])
