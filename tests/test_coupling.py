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
smooth.  Two implicit laws on coupled joints (the tracker and a force law pressing the
slide) are solved together by the Stack (``CoupledSwitching``): one set-valued problem
over the union of their joints.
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


# ----------------------------------------------------------- two implicit laws, coupled
def _press(arm, coupled: bool, switching: str = "sign"):
    from scara_pin import UnilateralSpring
    from scara_pin.controllers import IntegralSlidingModeForce

    tracker = SlidingModeTracker(
        arm, Trajectory.sinusoids([0.2, 0.15], omega=1.0, offset=[0.2, 0.3]),
        joints=["yaw", "pitch"], mu=10.0, lam=20.0, beta=1.0, switching=switching,
        discretization="implicit")
    force = IntegralSlidingModeForce(arm, joint="slide", k=2000.0, d0=0.15, f_desired=5.0,
                                     mu=60.0, lam=30.0, beta=2.0, gamma=5.0,
                                     discretization="implicit")
    law = Stack([tracker, force])
    assert law.coupled is not None  # the pitch and the slide are coupled: solved together
    if not coupled:
        law.coupled = None  # the laws one after the other, each with its own W (the before)
    plant = Plant(arm, CoulombFriction(alpha=[0.2, 0.3, 0.1]),
                  contacts=[UnilateralSpring("slide", 2000.0, 0.15)])
    return {e: simulate(plant, law, Q0, np.zeros(3), 8.0, dt=1e-3, engine=e, check_dt=False)
            for e in ("reference", "compiled")}


def _steady(r):
    steady = r.t >= 4.0
    err = np.abs(r.q[steady, :2] - r["q_des"][steady, :2]).max()
    force = np.abs(r.contact_force[steady, 0] - 5.0).max()
    tv = np.abs(np.diff(r.tau[steady], axis=0)).sum(axis=0) / 4.0
    return err, force, tv


@pytest.fixture(scope="module")
def press(arm):
    return _press(arm, coupled=True), _press(arm, coupled=False)


@pytest.mark.parametrize("engine", ["reference", "compiled"])
def test_a_tracker_and_a_force_law_on_coupled_joints_are_solved_together(press, engine):
    together, apart = press
    err, force, tv = _steady(together[engine])
    r = together[engine]
    assert np.all(r.contact_force[r.t >= 4.0, 0] > 0.0)  # the contact is kept
    assert err <= 1e-4, err
    assert force <= 0.01, force  # N
    assert np.all(tv <= 10.0), tv
    # the same gains solved one after the other chatter (measured: 1,200 and 5,000)
    assert np.max(_steady(apart[engine])[2]) > 100.0 * np.max(tv)


def test_both_engines_agree_on_the_coupled_press(press):
    together, _ = press
    np.testing.assert_allclose(together["compiled"].q, together["reference"].q, rtol=0,
                               atol=1e-8)
    np.testing.assert_allclose(together["compiled"].contact_force,
                               together["reference"].contact_force, rtol=0, atol=1e-5)


def test_the_paper_stack_is_not_grouped():
    """The SCARA's d1 is decoupled at every configuration: the paper's laws keep their own
    solves (and its results, bit for bit)."""
    from scara_pin.app.build import build
    from scara_pin.app.scenario import load_scenario

    scenario, base = load_scenario("paper", ["controller.laws.0.switching=sign"])
    assert build(scenario, base).controller.coupled is None


def test_the_coupled_kernel_agrees_sample_by_sample(arm):
    from scara_pin.controllers import IntegralSlidingModeForce

    tracker = SlidingModeTracker(
        arm, Trajectory.sinusoids([0.2, 0.15], omega=1.0, offset=[0.2, 0.3]),
        joints=["yaw", "pitch"], mu=10.0, lam=20.0, beta=1.0, switching="sign",
        discretization="implicit")
    force = IntegralSlidingModeForce(arm, joint="slide", k=2000.0, d0=0.15, f_desired=5.0,
                                     mu=60.0, lam=30.0, beta=2.0, gamma=5.0,
                                     discretization="implicit")
    law = Stack([tracker, force])
    ref, comp = law.start(1e-3), law.start(1e-3, engine="compiled")
    rng = np.random.default_rng(5)
    for k in range(6):
        q = Q0 + rng.uniform(-0.1, 0.1, 3)
        v = rng.normal(0.0, 0.2, 3)
        a, b = ref(k * 1e-3, q, v), comp(k * 1e-3, q, v)
        assert np.max(np.abs(a - b)) <= 1e-12 * max(1.0, np.max(np.abs(a)))
        np.testing.assert_allclose(ref.log["xi"], comp.log["xi"], rtol=0, atol=1e-12)


def test_a_unit_vector_tracker_and_a_force_law_are_solved_together(arm):
    """The tracker's unit-vector block with the force law's sign: solved exactly by cases
    (the force law at rest or moving either way)."""
    runs = _press(arm, coupled=True, switching="unit_vector")
    for engine, r in runs.items():
        err, force, tv = _steady(r)
        assert err <= 1e-4 and force <= 0.01 and np.all(tv <= 10.0), (engine, err, force, tv)
        assert np.all(r.contact_force[r.t >= 4.0, 0] > 0.0)  # the contact is kept
    np.testing.assert_allclose(runs["compiled"].q, runs["reference"].q, rtol=0, atol=1e-8)


def test_the_coupling_of_a_model_is_found_once(monkeypatch):
    """A sweep builds a Stack on one model for each sample: whether its laws' joints are
    coupled is probed (four mass matrices) for the first only; another model, even with
    the same numbers, is probed again and found the same."""
    from scara_pin.controllers import stack

    scara = RobotModel.scara()
    groups = [np.array([0, 1, 2]), np.array([3])]
    probes = []
    real = stack._probe_coupled

    def probe(*args):
        probes.append(1)
        return real(*args)

    monkeypatch.setattr(stack, "_probe_coupled", probe)
    monkeypatch.setattr(stack, "_COUPLED", {})
    assert stack._coupled(scara, groups) is False  # the SCARA's d1 is decoupled
    assert stack._coupled(scara, groups) is False
    assert len(probes) == 1
    coupled = [np.array([0]), np.array([1])]
    assert stack._coupled(scara, coupled) is True and len(probes) == 2
    assert stack._coupled(RobotModel.scara(), groups) is False and len(probes) == 3
