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

import math

import numpy as np
import pinocchio as pin
import pytest

from scara_pin import ModelError, RobotModel, RunMetadata, SimResult
from scara_pin.errors import MetadataError
from scara_pin.model import wrap_to_pi

_LINK = (
    '<link name="{name}"><inertial><origin xyz="{c} 0 0"/><mass value="{m}"/>'
    '<inertia ixx="0.01" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>'
)


def arm_urdf(first: str = "continuous", *, revolute_first: bool = False) -> str:
    """A 2-link arm: joint ``j1`` of kind ``first`` about z, then ``j2`` revolute about y.

    With ``revolute_first`` a revolute joint ``j0`` (about z, with limits) comes before
    ``j1``, so that the configuration and velocity indices of ``j2`` differ by one.
    """
    limit = '<limit lower="-2.5" upper="2.5" effort="50" velocity="10"/>'
    links = [_LINK.format(name="l1", c=0.25, m=1.0), _LINK.format(name="l2", c=0.2, m=0.5)]
    joints = [
        f'<joint name="j1" type="{first}"><parent link="{"l0" if revolute_first else "base"}"/>'
        f'<child link="l1"/><axis xyz="0 0 1"/>'
        f'{limit if first in ("revolute", "prismatic") else ""}</joint>',
        '<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>'
        f'<origin xyz="0.5 0 0"/><axis xyz="0 1 0"/>{limit}</joint>',
    ]
    if revolute_first:
        links.insert(0, _LINK.format(name="l0", c=0.0, m=0.5))
        joints.insert(0, '<joint name="j0" type="revolute"><parent link="base"/>'
                         f'<child link="l0"/><axis xyz="0 0 1"/>{limit}</joint>')
    return ('<robot name="arm"><link name="base"/>' + "".join(links) + "".join(joints)
            + "</robot>")


# ---------------------------------------------------------------- refused joint kinds
@pytest.mark.parametrize(("kind", "said", "dof"), [
    ("floating", "floating (free-flyer)", 6),
    ("planar", "planar", 3),
])
def test_multi_dof_joint_refused_at_load(kind, said, dof):
    with pytest.raises(ModelError) as info:
        RobotModel(arm_urdf(kind))
    msg = str(info.value)
    assert "\n" not in msg
    assert f"joint 'j1' is a {said} joint ({dof} degrees of freedom)" in msg, msg
    assert "revolute, prismatic, continuous" in msg, msg


# ---------------------------------------------------------------- joint positions
@pytest.fixture(scope="module")
def arm() -> RobotModel:
    return RobotModel(arm_urdf(revolute_first=True), name="arm")


def test_layout_of_a_continuous_joint(arm):
    assert (arm.nq, arm.nv) == (4, 3)
    assert arm.has_continuous and not RobotModel.scara().has_continuous
    assert arm.joint_kinds == {"j0": "revolute", "j1": "continuous", "j2": "revolute"}
    assert arm.configuration_indices.tolist() == [0, 1, 3]
    assert arm.continuous_joints.tolist() == [False, True, False]


def test_configuration_and_joint_positions(arm):
    pos = np.array([0.3, 2.9, -1.2])
    q = arm.configuration(pos)
    assert q.tolist() == [0.3, math.cos(2.9), math.sin(2.9), -1.2]
    assert np.allclose(arm.joint_positions(q), pos, rtol=0, atol=1e-15)
    # an angle past pi comes back in (-pi, pi]: the same joint position, a whole turn less
    back = arm.joint_positions(arm.configuration([0.0, 4.0, 0.0]))
    assert back[1] == pytest.approx(4.0 - 2 * math.pi, abs=1e-15)
    # Pinocchio's own motion: integrate advances the angle by v dt across pi
    q1 = pin.integrate(arm.pin_model, arm.configuration([0.0, 3.0, 0.0]), np.array([0, 0.5, 0]))
    assert arm.joint_positions(q1)[1] == pytest.approx(3.5 - 2 * math.pi, abs=1e-14)
    assert np.array_equal(arm.joint_positions(arm.neutral()), np.zeros(3))


def test_joint_positions_checked(arm):
    from scara_pin import ShapeError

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
    pos = np.column_stack([0.1 * angle, angle, -0.5 * np.sin(angle)])
    q = np.array([arm.configuration(p) for p in pos])
    res = _result(q, arm.joint_kinds, arm.joint_names)
    got = res.joint_positions()
    assert got.shape == (40, 3)
    assert np.allclose(got, pos, rtol=0, atol=1e-12)
    # on the branch of the desired position: a trajectory that starts one turn up
    turn = np.array([0.0, 2 * math.pi, 0.0])
    res = _result(q, arm.joint_kinds, arm.joint_names, q_des=pos + turn)
    assert np.allclose(res.joint_positions()[:, 1], angle + 2 * math.pi, rtol=0, atol=1e-12)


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
    from scara_pin import Plant, ZeroController, simulate

    # j1 spins freely at 2 rad/s (no friction, no gravity about z): 2.5 turns in 8 s
    q0 = arm.configuration([0.0, 0.0, 0.0])
    res = simulate(Plant(arm), ZeroController(arm.nv), q0, [0.0, 2.0, 0.0], 8.0, dt=1e-3)
    assert res.metadata.joint_kinds == {"j0": "revolute", "j1": "continuous",
                                        "j2": "revolute"}
    assert list(res.metadata.joint_kinds) == list(res.joint_names)
    pos = res.joint_positions()
    assert pos.shape == (len(res), 3)
    # the joint turns continuously; j0 reacts (coupled inertia), so compare the velocity
    assert np.allclose(np.gradient(pos[:, 1], res.t), res.v[:, 1], atol=1e-2)
    assert pos[-1, 1] == pytest.approx(np.trapezoid(res.v[:, 1], res.t), abs=1e-3)
    assert pos[-1, 1] > 2 * 2 * math.pi
