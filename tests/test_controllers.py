"""Closed-loop behaviour of the control laws (each test can fail if the law is wrong)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_pin import (
    CoulombFriction,
    ModelError,
    Plant,
    RobotModel,
    ScaraPinError,
    Sinusoid,
    StepSizeError,
    UnilateralSpring,
    simulate,
)
from scara_pin.controllers import (
    ComputedTorquePD,
    IntegralSlidingModeForce,
    SlidingModeTracker,
    Stack,
    Trajectory,
    check_sliding_conditions,
)

# Section IV of the paper
MU, LAM, BETA = [5.0, 20.0, 30.0], 40.0, [0.6, 0.6, 0.7]
ALPHA = [0.2, 0.1, 0.1, 0.1]
Q0 = [math.pi / 4] * 3 + [0.0]
PAPER_TRAJ = dict(amplitude=[0.1, 0.2, 0.1], phase=[0.0, math.pi / 2, 0.0])


def paper_disturbance():
    return {"q1": Sinusoid(0.3), "q2": Sinusoid(0.4, phase=math.pi / 2), "q3": Sinusoid(0.4),
            "d1": Sinusoid(0.2)}


def tracker(model, discretization="explicit", switching="sign", dt=1e-3, **kw):
    implicit = discretization == "implicit"
    return SlidingModeTracker(
        model, Trajectory.sinusoids(**PAPER_TRAJ), joints=["q1", "q2", "q3"], mu=MU, lam=LAM,
        beta=BETA, switching=switching, discretization=discretization,
        sample_time=dt if implicit else None, disturbance_estimation=implicit, **kw,
    )


def force_law(model, discretization="explicit", dt=1e-3):
    implicit = discretization == "implicit"
    return IntegralSlidingModeForce(
        model, joint="d1", k=500.0, d0=0.5, f_desired=5.0, mu=2.0, lam=10.0, beta=1.0,
        gamma=1.0, s0=0.1, discretization=discretization,
        sample_time=dt if implicit else None, disturbance_estimation=implicit,
    )


@pytest.fixture(scope="module")
def scara():
    return RobotModel.scara()


def test_reaching_within_bound_13_and_exponential_error(scara):
    """Exact model, no disturbance nor friction: s reaches 0 before bound (13), then
    e decays as exp(-mu t) (eq. 14)."""
    dt = 1e-4
    law = tracker(scara, "implicit", "unit_vector", dt=dt)
    ctrl = Stack([law, force_law(scara, "implicit", dt=dt)])
    plant = Plant(scara, contacts=[UnilateralSpring("d1", 500.0, 0.5)])
    res = simulate(plant, ctrl, Q0, np.zeros(4), 1.5, dt=dt)
    report = check_sliding_conditions(scara, law, {"disturbance": 0.0, "friction": 0.0},
                                      q0=Q0, v0=np.zeros(4))
    bound = report.reaching_time_bound
    assert math.isfinite(bound) and bound > 0  # with A = B = 0 the paper's condition holds
    s = res["s"][:, :3]
    ns = np.linalg.norm(s, axis=1)
    band = 1e-9 * ns[0]
    reached = np.flatnonzero(ns > band)[-1] + 1  # first index after which |s| stays in band
    t_reach = res.t[reached]
    assert t_reach <= bound, (t_reach, bound)
    # in sliding, e_i(t) = e_i(t_r) exp(-mu_i (t - t_r))
    e = res.q[:, :3] - res["q_des"][:, :3]
    k1 = reached + 50
    for i, mu in enumerate(MU):
        k2 = k1 + round(0.5 / (mu * dt))  # half a time constant later
        ratio = e[k2, i] / e[k1, i]
        assert ratio == pytest.approx(math.exp(-mu * (res.t[k2] - res.t[k1])), rel=1e-3)


def test_explicit_sign_stays_in_order_dt_band(scara):
    """Disturbance and friction within bounds, gains meeting the equivalent-control
    condition: after reaching, |s| stays within the O(dt) band of the sampled law."""
    plant = Plant(scara, CoulombFriction(ALPHA), [UnilateralSpring("d1", 500.0, 0.5)],
                  paper_disturbance())
    law = tracker(scara, "explicit", "sign")
    report = check_sliding_conditions(
        scara, law, {"disturbance": [0.3, 0.4, 0.4, 0.2], "friction": ALPHA})
    assert {c.name.split(" (")[0]: c.holds for c in report.checks}["equivalent control"]
    widths = []
    for dt in (2e-4, 1e-4):
        res = simulate(plant, Stack([law, force_law(scara)]), Q0, np.zeros(4), 3.0, dt=dt)
        s = res["s"][res.t >= 1.0, :3]
        # one sample moves s by at most dt |M^-1| (beta + A + B): switch + perturbation
        step = np.max([np.abs(np.linalg.inv(scara.mass_matrix(q))[:3, :3])
                       @ (np.array(BETA) + 0.5) for q in res.q[::250]], axis=0)
        width = np.max(np.abs(s), axis=0)
        assert np.all(width <= 2 * dt * step), (width, 2 * dt * step)
        widths.append(width)
    ratio = widths[0] / widths[1]
    assert np.all((ratio > 1.4) & (ratio < 2.9)), ratio  # halving dt halves the band


def test_force_converges_and_sliding_dynamics_match_eq_20(scara):
    dt = 1e-4
    law = force_law(scara, "implicit", dt=dt)
    hold = SlidingModeTracker(scara, Trajectory.constant([0.0, 0.0, 0.0]),
                              joints=["q1", "q2", "q3"], mu=MU, lam=LAM, beta=BETA,
                              discretization="implicit", sample_time=dt, switching="sign")
    plant = Plant(scara, contacts=[UnilateralSpring("d1", 500.0, 0.5)])
    res = simulate(plant, Stack([hold, law]), np.zeros(4), np.zeros(4), 12.0, dt=dt)
    f = res.contact_force[:, 0]
    assert f[-1] == pytest.approx(5.0, abs=1e-3)
    s4 = res["s"][:, 3]
    sliding = np.abs(s4) <= 1e-7  # s4(0) = 0.1: zero to the rounding of the integral
    assert sliding[res.t >= 1.0].all()
    # eq. (20): y1 = d - d_d1, y2 = ddot; ydot2 = -(k gamma / 2)(y1 + |y1 + dd1 - d0|
    # - |dd1 - d0|) - mu4 y2, checked by central differences during sliding
    k, gamma, mu4, d0, dd1 = 500.0, 1.0, 2.0, 0.5, 0.51
    y1 = res.q[:, 3] - dd1
    y2 = res.v[:, 3]
    idx = np.flatnonzero(sliding & (res.t >= 1.0) & (res.t <= 11.0))[::97]
    ydot2 = (y2[idx + 1] - y2[idx - 1]) / (2 * dt)
    rhs = -(k * gamma / 2) * (y1[idx] + np.abs(y1[idx] + dd1 - d0) - abs(dd1 - d0)) - mu4 * y2[idx]
    scale = np.max(np.abs(rhs))
    assert np.max(np.abs(ydot2 - rhs)) <= 1e-2 * scale


def test_implicit_chattering_free_and_no_less_accurate(scara):
    plant = Plant(scara, CoulombFriction(ALPHA), [UnilateralSpring("d1", 500.0, 0.5)],
                  paper_disturbance())
    out = {}
    for disc in ("explicit", "implicit"):
        ctrl = Stack([tracker(scara, disc, "sign"), force_law(scara, disc)])
        res = simulate(plant, ctrl, Q0, np.zeros(4), 10.0, dt=1e-3)
        steady = res.t >= 7.0  # after the force has settled (about 5 s, as Figure 7)
        tv = np.sum(np.abs(np.diff(res.tau[steady], axis=0)), axis=0)
        err = np.max(np.abs(res.q[steady, :3] - res["q_des"][steady, :3]), axis=0)
        out[disc] = (tv, err)
    tv_e, err_e = out["explicit"]
    tv_i, err_i = out["implicit"]
    assert np.all(tv_i * 100 <= tv_e), (tv_i, tv_e)
    assert np.all(err_i <= err_e), (err_i, err_e)


def test_sliding_conditions_report_paper_gains(scara):
    ctrl = Stack([tracker(scara, switching="unit_vector"), force_law(scara)])
    rep = check_sliding_conditions(
        scara, ctrl, {"disturbance": [0.3, 0.4, 0.4, 0.2], "friction": ALPHA},
        q0=Q0, v0=np.zeros(4))
    by = {c.name.split(" (")[0]: c for c in rep.checks}
    # M^-1 spans 5.2 .. 6.7e4 on the SCARA: the paper's condition fails by far
    assert not by["paper eigenvalue condition"].holds
    # unit vector: sqrt((0.5/0.6)^2 + (0.5/0.6)^2 + (0.5/0.7)^2) = 1.378 > 1
    assert not by["equivalent control"].holds
    assert by["equivalent control"].margin == pytest.approx(
        1 - math.sqrt(2 * (0.5 / 0.6) ** 2 + (0.5 / 0.7) ** 2))
    assert by["force beta > A+B"].holds and by["force beta > A+B"].margin == pytest.approx(0.7)
    assert rep.reaching_time_bound == math.inf
    sign = check_sliding_conditions(
        scara, tracker(scara, switching="sign"),
        {"disturbance": [0.3, 0.4, 0.4, 0.2], "friction": ALPHA})
    assert sign.checks[1].holds and sign.checks[1].margin == pytest.approx(1 - 0.5 / 0.6)


def test_switchings_explicit():
    model = RobotModel.scara()
    q, v = np.array([0.1, 0.2, 0.3, 0.0]), np.zeros(4)
    traj = Trajectory.constant([0.0, 0.0, 0.0])
    outs = {}
    cases = (("unit_vector", {}), ("sign", {}), ("boundary_layer", {"boundary_layer": 10.0}))
    for sw, extra in cases:
        law = SlidingModeTracker(model, traj, joints=["q1", "q2", "q3"], mu=1.0, lam=1.0,
                                 beta=1.0, switching=sw, **extra)
        run = law.start()  # one sample in a loop of our own
        run(0.0, q, v)
        outs[sw] = run.log["xi"][:3]
    s = np.array([0.1, 0.2, 0.3])
    assert np.allclose(outs["unit_vector"], s / np.linalg.norm(s))
    assert np.array_equal(outs["sign"], [1.0, 1.0, 1.0])
    assert np.allclose(outs["boundary_layer"], s / 10.0)


def test_tracker_torque_is_eq_9(scara):
    """tau = C qdot + g - beta s/|s| - M (mu edot + lam s - qdd_d), term by term."""
    law = tracker(scara, switching="unit_vector")
    q = np.array([0.3, -0.4, 0.5, 0.1])
    v = np.array([0.7, -0.2, 1.1, 0.0])
    t = 0.37
    tau = law(t, q, v)
    qd, vd, ad = law.trajectory(t)
    mu, lam, beta = np.array(MU), LAM, np.array(BETA)
    e, de = q[:3] - qd, v[:3] - vd
    s = mu * e + de
    M = scara.mass_matrix(q)[:3, :3]
    expected = (scara.nonlinear_effects(q, v)[:3] - beta * s / np.linalg.norm(s)
                - M @ (mu * de + lam * s - ad))
    assert np.allclose(tau[:3], expected, rtol=1e-12, atol=1e-14)
    assert tau[3] == 0.0


def test_force_torque_is_eq_18(scara):
    law = force_law(scara)
    q = np.array([0.0, 0.0, 0.0, 0.52])
    v = np.array([0.0, 0.0, 0.0, 0.05])
    tau = law(0.0, q, v)
    m3, g, k, d0 = 0.25, 9.80665, 500.0, 0.5
    fc = k * (q[3] - d0)
    s4 = 0.1  # s4(0) = s0
    expected = fc - 1.0 * np.sign(s4) - m3 * (g + 10.0 * s4 + 1.0 * (fc - 5.0) + 2.0 * v[3])
    assert tau[3] == pytest.approx(expected, rel=1e-12)
    assert np.all(tau[:3] == 0.0)


def test_pd_baseline_tracks(scara):
    traj = Trajectory.sinusoids(**PAPER_TRAJ)
    pd = ComputedTorquePD(scara, traj, joints=["q1", "q2", "q3"], kp=400.0, kd=40.0)
    hold = ComputedTorquePD(scara, Trajectory.constant([0.0]), joints=["d1"], kp=400.0, kd=40.0)
    res = simulate(Plant(scara), Stack([pd, hold]), Q0, np.zeros(4), 3.0, dt=1e-3)
    e = res.q[res.t >= 2, :3] - res["q_des"][res.t >= 2, :3]
    assert np.max(np.abs(e)) < 1e-3


def test_waypoint_trajectory_smooth():
    traj = Trajectory.waypoints([0.0, 1.0, 2.0], [[0.0, 0.0], [1.0, -1.0], [0.0, 0.5]])
    qd, _vd, _ad = traj(1.0)
    assert np.allclose(qd, [1.0, -1.0])
    assert np.allclose(traj(0.0)[1], 0.0) and np.allclose(traj(2.0)[1], 0.0)  # clamped
    h = 1e-6
    assert np.allclose((traj.position(0.5 + h) - traj.position(0.5 - h)) / (2 * h),
                       traj.velocity(0.5), rtol=1e-6)
    assert np.allclose((traj.velocity(0.5 + h) - traj.velocity(0.5 - h)) / (2 * h),
                       traj.acceleration(0.5), rtol=1e-5)
    assert np.array_equal(traj(5.0)[0], traj(2.0)[0])  # holds after the end


def test_bad_configuration(scara):
    traj = Trajectory.sinusoids(**PAPER_TRAJ)
    with pytest.raises(ModelError, match=r"switching='bang'; expected one of"):
        SlidingModeTracker(scara, traj, joints=["q1", "q2", "q3"], mu=1, lam=1, beta=1,
                           switching="bang")
    with pytest.raises(ModelError, match=r"sample_time=-0.001; expected a period > 0"):
        SlidingModeTracker(scara, traj, joints=["q1", "q2", "q3"], mu=1, lam=1, beta=1,
                           discretization="implicit", sample_time=-1e-3)
    with pytest.raises(ModelError, match="disturbance_estimation needs discretization"):
        SlidingModeTracker(scara, traj, joints=["q1", "q2", "q3"], mu=1, lam=1, beta=1,
                           disturbance_estimation=True)
    unbound = SlidingModeTracker(scara, traj, joints=["q1", "q2", "q3"], mu=1, lam=1,
                                 beta=1, discretization="implicit")
    with pytest.raises(StepSizeError, match="SlidingModeTracker needs a control period"):
        unbound(0.0, np.zeros(4), np.zeros(4))  # a direct call has no run to take it from
    with pytest.raises(ModelError, match=r"gain mu: expected a number or 3 values"):
        SlidingModeTracker(scara, traj, joints=["q1", "q2", "q3"], mu=[1, 2], lam=1, beta=1)
    with pytest.raises(ModelError, match=r"gain beta: expected finite values > 0"):
        SlidingModeTracker(scara, traj, joints=["q1", "q2", "q3"], mu=1, lam=1, beta=-1)
    with pytest.raises(ModelError, match=r"trajectory has 3 joints; expected 2"):
        SlidingModeTracker(scara, traj, joints=["q1", "q2"], mu=1, lam=1, beta=1)
    with pytest.raises(ModelError, match=r"no joint 'q7'.*\['q1', 'q2', 'q3', 'd1'\]"):
        SlidingModeTracker(scara, traj, joints=["q1", "q2", "q7"], mu=1, lam=1, beta=1)
    law = tracker(scara)
    with pytest.raises(ModelError, match="joint 'q1' is controlled by both"):
        Stack([law, tracker(scara)])


def test_implicit_law_run_at_another_period_in_its_own_loop_is_refused(scara):
    run = tracker(scara, "implicit", dt=1e-3).start()
    run(0.0, np.array(Q0), np.zeros(4))
    with pytest.raises(ScaraPinError, match=r"period of 0.001 s but was called after 0.002"):
        run(0.002, np.array(Q0), np.zeros(4))
