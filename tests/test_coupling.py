"""Implicit laws on some joints of a coupled arm predict with the inertia those joints
see inside the whole controller (issue 19, first part).

The arm: a yaw joint, a pitch joint, and a prismatic slide carried by the pitch link
across its lever, so that the pitch and the slide are coupled (``M[pitch, slide] =
-0.15`` against ``M[pitch, pitch] = 0.054`` at the test's posture).  An implicit tracker
on yaw and pitch in a Stack with a computed-torque hold of the slide: every law is
computed torque through one RNEA, so the tracker's switching torque reaches the pitch's
acceleration through ``M^-1``; the inertia the pitch sees is the Schur complement
``W = ((M^-1)_JJ)^-1`` (0.0085 here, 6.3 times smaller than ``M_JJ``).  Predicting with
``M_JJ`` made the implicit iteration flip every sample (measured before the change:
steady pitch error 8.7e-3 rad, control total variation 1,560 N m/s); with ``W`` it is
smooth.
"""

from __future__ import annotations

import numpy as np
import pytest

from scara_pin import CoulombFriction, Plant, RobotModel, simulate
from scara_pin.controllers import ComputedTorquePD, SlidingModeTracker, Stack, Trajectory
from scara_pin.controllers.sliding import seen_inertia_kernel

ARM = """<?xml version="1.0"?>
<robot name="slide_arm">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 0 0.05"/><mass value="1.0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.1 0 0"/><mass value="0.2"/>
    <inertia ixx="0.0005" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l3"><inertial><origin xyz="0 0 0"/><mass value="0.5"/>
    <inertia ixx="0.0005" iyy="0.0005" izz="0.0005" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="yaw" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
  <joint name="pitch" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="50" velocity="5"/></joint>
  <joint name="slide" type="prismatic"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.05" upper="0.25" effort="50" velocity="1"/></joint>
</robot>
"""

Q0 = np.array([0.2, 0.3, 0.1])


@pytest.fixture(scope="module")
def arm():
    return RobotModel.from_urdf(ARM)


def test_the_arm_is_coupled_and_the_seen_inertia_is_the_schur_complement(arm):
    M = arm.mass_matrix(Q0)
    assert abs(M[1, 2]) > 2.0 * M[1, 1]  # the slide's coupling dominates the pitch's
    W = np.empty((2, 2))
    assert seen_inertia_kernel(M, np.array([0, 1]), W, np.zeros(3))
    # reference: the inverse of the block of the inverse (numpy)
    np.testing.assert_allclose(W, np.linalg.inv(np.linalg.inv(M)[:2, :2]), rtol=1e-12,
                               atol=1e-15)
    assert W[1, 1] < M[1, 1] / 5.0
    # decoupled joints, or all of them: M_JJ itself, and W is not written
    W2 = np.full((3, 3), np.nan)
    assert not seen_inertia_kernel(M, np.array([0, 1, 2]), W2, np.zeros(3))
    assert not seen_inertia_kernel(M, np.array([0]), W2[:1, :1], np.zeros(3))
    assert np.all(np.isnan(W2))


@pytest.fixture(scope="module")
def runs(arm):
    tracker = SlidingModeTracker(
        arm, Trajectory.sinusoids([0.2, 0.15], omega=1.0, offset=[0.2, 0.3]),
        joints=["yaw", "pitch"], mu=10.0, lam=20.0, beta=1.0, switching="sign",
        discretization="implicit")
    hold = ComputedTorquePD(arm, Trajectory.constant([0.1]), joints=["slide"], kp=400.0,
                            kd=40.0)
    plant = Plant(arm, CoulombFriction(alpha=[0.2, 0.3, 0.1]))
    return {e: simulate(plant, Stack([tracker, hold]), Q0, np.zeros(3), 6.0, dt=1e-3,
                        engine=e) for e in ("reference", "compiled")}


@pytest.mark.parametrize("engine", ["reference", "compiled"])
def test_tracker_and_hold_on_a_coupled_arm_track_without_chattering(runs, engine):
    r = runs[engine]
    assert r.metadata.engine == engine
    steady = r.t >= 3.0
    err = np.abs(r.q[steady, :2] - r["q_des"][steady, :2]).max()
    tv = np.abs(np.diff(r.tau[steady], axis=0)).sum(axis=0) / 3.0
    assert err <= 1e-4, err
    assert np.all(tv <= 5.0), tv  # N m/s (N/s on the slide), every joint


def test_both_engines_agree_on_the_coupled_arm(runs):
    np.testing.assert_allclose(runs["compiled"].q, runs["reference"].q, rtol=0, atol=1e-8)


def test_check_gains_reports_the_coupling_and_the_explicit_law_bound_to_chatter(arm):
    from scara_pin.controllers import check_sliding_conditions

    bounds = {"disturbance": [0.0, 0.0, 0.0], "friction": [0.2, 0.3, 0.1]}
    traj = Trajectory.sinusoids([0.2, 0.15], omega=1.0, offset=[0.2, 0.3])
    hold = ComputedTorquePD(arm, Trajectory.constant([0.1]), joints=["slide"], kp=400.0,
                            kd=40.0)
    checks = {}
    for disc in ("explicit", "implicit"):
        tracker = SlidingModeTracker(arm, traj, joints=["yaw", "pitch"], mu=10.0, lam=20.0,
                                     beta=1.0, switching="sign", discretization=disc)
        report = check_sliding_conditions(arm, Stack([tracker, hold]), bounds, q0=Q0)
        checks[disc] = {c.name: c for c in report.checks}
    explicit = checks["explicit"]["coupling (yaw,pitch)"]
    assert not explicit.holds and "bound to chatter" in explicit.detail
    ratio = float(explicit.detail.split("up to ")[1].split(" ")[0])
    M = arm.mass_matrix(Q0)  # at the test's posture the pitch is 6.3 times lighter
    assert ratio >= M[1, 1] / np.linalg.inv(np.linalg.inv(M)[:2, :2])[1, 1] * 0.99
    assert checks["implicit"]["coupling (yaw,pitch)"].holds
