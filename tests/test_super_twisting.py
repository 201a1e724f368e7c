"""Issue 22: the super-twisting laws, their implicit discretisation and their conditions.

The implicit law solves, per component and sample,
``s~ + T l1 |s~|^(1/2) xi + T^2 l2 xi = z`` with ``xi in Sgn(s~)`` in closed form
(controllers/super_twisting.py derives it); here the inclusion is checked on random
numbers and at every sample of a run, from the law's own logs.  The gain conditions are
checked against an independent frequency sweep, and the paper's run with the implicit
super-twisting tracker against the first-order targets of the issue.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_pin import CoulombFriction, Plant, RobotModel, UnilateralSpring, simulate
from scara_pin.app.build import build
from scara_pin.app.cli import main
from scara_pin.app.runner import simulate_scenario
from scara_pin.app.scenario import load_scenario
from scara_pin.controllers import (
    IntegralSlidingModeForce,
    SlidingModeTracker,
    Stack,
    SuperTwistingForce,
    SuperTwistingTracker,
    Trajectory,
    TwistingTracker,
    check_sliding_conditions,
    super_twisting_margins,
)
from scara_pin.controllers.super_twisting import super_twisting_implicit_1d
from scara_pin.controllers.twisting import twisting_implicit_1d
from scara_pin.errors import ModelError, ScenarioError
from scara_pin.plant import Sinusoid

SCENARIO = "scara_pin/scenarios/paper_super_twisting.toml"
#: The first-order targets the issue sets for the paper's run (steady |e| per joint [rad]
#: for t >= duration/2, and the force error [N]).
TARGET_E = {"q1": 1e-4, "q2": 1e-4, "q3": 5e-3}
TARGET_F = 0.01


@pytest.fixture(scope="module")
def scara():
    return RobotModel.scara()


def _traj3():
    return Trajectory.sinusoids([0.1, 0.2, 0.1], phase=[0.0, math.pi / 2, 0.0])


# ------------------------------------------------------------ the closed-form solve
def test_the_implicit_inclusion_is_solved_exactly_on_random_numbers():
    rng = np.random.default_rng(22)
    deadbeat = moving = 0
    for _ in range(4000):
        T = 10.0 ** rng.uniform(-4, -2)
        l1, l2 = 10.0 ** rng.uniform(0, 3), 10.0 ** rng.uniform(1, 5)
        z = rng.choice([-1.0, 1.0]) * T * T * l2 * 10.0 ** rng.uniform(-2, 2)
        s, xi, y = super_twisting_implicit_1d(z, T, l1, l2)
        # the generalized equation, to round-off relative to its terms
        lhs = s + T * l1 * math.sqrt(abs(s)) * xi + T * T * l2 * xi
        assert abs(lhs - z) <= 1e-12 * (abs(z) + T * T * l2)
        assert y == pytest.approx(math.sqrt(abs(s)), rel=1e-12, abs=0.0)
        # xi in Sgn(s): the sign where s != 0, within [-1, 1] at s = 0
        if s == 0.0:
            deadbeat += 1
            assert abs(xi) <= 1.0 and abs(z) <= T * T * l2
        else:
            moving += 1
            assert xi == math.copysign(1.0, s) and abs(z) > T * T * l2
    assert deadbeat > 500 and moving > 500  # both cases were exercised


def test_the_deadbeat_boundary_is_where_the_paper_puts_it():
    """``|z| <= T^2 lambda2``: s~ = 0 (Brogliato, Polyakov & Efimov 2020, the deadbeat
    case), and just beyond, s~ has the sign of z and is small."""
    T, l1, l2 = 1e-3, 50.0, 400.0
    edge = T * T * l2
    assert super_twisting_implicit_1d(edge, T, l1, l2)[:2] == (0.0, 1.0)
    assert super_twisting_implicit_1d(-0.5 * edge, T, l1, l2)[:2] == (0.0, -0.5)
    s, xi, _ = super_twisting_implicit_1d(-1.01 * edge, T, l1, l2)
    assert xi == -1.0 and -0.01 * edge < s < 0.0


# ------------------------------------------------------------ the law in a run
def _inclusion_residuals(result, law, T):
    """At every control sample: the discrete equations of the implicit law, from its
    logs (s, xi, nu, s_pred, p_hat) alone."""
    logs = result.logs
    J = law.joint_idx
    s, xi, nu = logs["s"][:, J], logs["xi"][:, J], logs["nu"][:, J]
    sp, ph = logs["s_pred"][:, J], logs["p_hat"][:, J]
    l1, l2 = law.lambda1, law.lambda2
    nu_before = np.vstack([np.zeros(len(J)), nu[:-1]])  # nu starts at 0
    z = s + T * (nu_before + ph)
    eq = sp + T * l1 * np.sqrt(np.abs(sp)) * xi + T * T * l2 * xi - z
    nu_eq = nu - (nu_before - T * l2 * xi)
    return eq / (np.abs(z) + T * T * l2), nu_eq, sp, xi


def test_the_inclusion_holds_at_every_sample_of_the_paper_run(scara):
    scenario, path = load_scenario(SCENARIO, ["duration=4.0"])
    b = build(scenario, path.parent)
    law = b.laws[0]
    assert isinstance(law, SuperTwistingTracker) and law.discretization == "implicit"
    res = simulate(b.plant, b.controller, b.q0, b.v0, 4.0, dt=1e-3, control_period=1e-3,
                   engine="compiled")
    rel, nu_eq, sp, xi = _inclusion_residuals(res, law, 1e-3)
    assert np.max(np.abs(rel)) <= 1e-12
    assert np.max(np.abs(nu_eq)) <= 1e-9 * max(1.0, float(np.max(np.abs(res.logs["nu"]))))
    assert np.all(np.abs(xi) <= 1.0)
    moving = sp != 0.0
    assert np.all(xi[moving] == np.sign(sp[moving]))
    assert moving.any() and (~moving).any()  # reaching and deadbeat samples both seen


def test_the_paper_run_holds_the_first_order_targets_on_both_engines():
    runs = {}
    for engine in ("compiled", "reference"):
        scenario, path = load_scenario(SCENARIO, [f"engine={engine}"])
        runs[engine] = simulate_scenario(scenario, path.parent, progress=False)
    summaries = {e: out[1] for e, out in runs.items()}
    for engine, summary in summaries.items():
        assert summary["engine"] == engine
        for j, err in zip(summary["tracked_joints"], summary["steady_max_abs_error"],
                          strict=True):
            assert err <= TARGET_E[j], (engine, j, err)
        assert summary["steady_max_force_error"] <= TARGET_F
        assert summary["objectives"]["holds"]
    # the same scheme on both engines: the metrics to 1e-9 (DESIGN.md)
    a, b = summaries["compiled"], summaries["reference"]
    np.testing.assert_allclose(a["steady_max_abs_error"], b["steady_max_abs_error"],
                               rtol=1e-9)
    assert a["steady_max_force_error"] == pytest.approx(b["steady_max_force_error"],
                                                        rel=1e-9)


def test_the_same_scenario_gives_bit_identical_arrays():
    out = []
    for _ in range(2):
        scenario, path = load_scenario(SCENARIO, ["duration=1.0"])
        out.append(simulate_scenario(scenario, path.parent, progress=False)[0])
    for name in ("q", "v", "tau"):
        assert np.array_equal(getattr(out[0], name), getattr(out[1], name)), name
    for name in out[0].logs:
        assert np.array_equal(out[0].logs[name], out[1].logs[name], equal_nan=True), name


def test_the_explicit_law_is_the_algorithm_as_written(scara):
    """One sample by hand: u = -l1 |s|^(1/2) sgn(s) + nu_k, nu_{k+1} = nu_k - T l2 sgn(s),
    torque = RNEA(q, v, qdd_d - mu edot) + M_JJ u (d1 decoupled: W_J = M_JJ)."""
    traj = _traj3()
    law = SuperTwistingTracker(scara, traj, joints=["q1", "q2", "q3"], mu=[5, 20, 30],
                               lambda1=[3.0, 4.0, 5.0], lambda2=[7.0, 8.0, 9.0],
                               discretization="explicit")
    run = law.start(1e-3)
    q, v = np.array([0.3, -0.2, 0.1, 0.4]), np.array([0.2, -0.1, 0.3, 0.0])
    tau0 = run(0.0, q, v)
    qd, vd, ad = traj(0.0)
    s = law.mu * (q[:3] - qd) + (v[:3] - vd)
    u = -law.lambda1 * np.sqrt(np.abs(s)) * np.sign(s)  # nu_0 = 0
    a = np.zeros(4)
    a[:3] = ad - law.mu * (v[:3] - vd)
    M = scara.mass_matrix(q)
    expected = scara.inverse_dynamics(q, v, a)[:3] + M[:3, :3] @ u
    np.testing.assert_allclose(tau0[:3], expected, rtol=1e-12, atol=1e-12)
    assert tau0[3] == 0.0
    np.testing.assert_allclose(run.state["nu"], -1e-3 * law.lambda2 * np.sign(s), rtol=1e-15)


def test_the_force_law_regulates_the_paper_spring(scara):
    plant = Plant(scara, CoulombFriction([0.0, 0.0, 0.0, 0.1]),
                  [UnilateralSpring("d1", 500.0, 0.5)], {"d1": Sinusoid(0.2)})
    law = SuperTwistingForce(scara, joint="d1", k=500.0, d0=0.5, f_desired=5.0, mu=2.0,
                             lambda1=10.0, lambda2=100.0, gamma=1.0, s0=0.1)
    res = simulate(plant, law, np.zeros(4), np.zeros(4), 20.0, dt=1e-3, engine="compiled")
    f = res.contact_force[res.t >= 10.0, 0]  # the paper's metrics window
    assert np.max(np.abs(f - 5.0)) <= TARGET_F
    assert np.all(res.logs["f_des"][~np.isnan(res.logs["f_des"])] == 5.0)


# ------------------------------------------------------------ accuracy order
def _steady_s(T, disc, scara):
    """max |s| over the last second of a decoupled joint (d1 in free space) tracking a
    sinusoid under a smooth (Lipschitz) disturbance, plant and control at period T."""
    plant = Plant(scara, disturbance={"d1": Sinusoid(0.2, omega=3.0)})
    law = SuperTwistingTracker(scara, Trajectory.sinusoids([0.05], omega=2.0, offset=[0.2]),
                               joints=["d1"], mu=5.0, lambda1=10.0, lambda2=100.0,
                               discretization=disc)
    q0 = np.array([0.0, 0.0, 0.0, 0.2])
    res = simulate(plant, Stack([law]), q0, np.zeros(4), 3.0, dt=T, control_period=T,
                   engine="compiled")
    return float(np.max(np.abs(res.logs["s"][res.t >= 2.0, 3])))


@pytest.mark.parametrize("disc", ["explicit", "implicit"])
def test_the_sliding_accuracy_is_second_order_in_the_period(scara, disc):
    """Levant 1993: |s| = O(T^2) under a Lipschitz perturbation; halving T twice must
    divide it by about 16 (a first-order law would give 4)."""
    s = [_steady_s(T, disc, scara) for T in (2e-3, 1e-3, 5e-4)]
    slope = math.log(s[0] / s[2], 2.0) / 2.0
    assert 1.7 <= slope <= 2.5, (disc, s, slope)


# ------------------------------------------------------------ gains
def _lyapunov_by_sweep(l1, l2, L):
    w = np.linspace(0.0, 10.0 * math.sqrt(l2) + 10.0, 200001)
    return float(np.min(np.abs(l2 - 2.0 * w**2 + 1j * l1 * w))) / L - 1.0


@pytest.mark.parametrize(("l1", "l2", "L"), [(3.0, 3.0, 1.0), (1.5, 1.1, 1.0),
                                             (150.0, 5600.0, 132.5), (2.0, 10.0, 4.0),
                                             (600.0, 9e4, 2.686e4)])
def test_the_lyapunov_margin_matches_a_frequency_sweep(l1, l2, L):
    m = super_twisting_margins(l1, l2, L)
    assert m["lyapunov"] == pytest.approx(_lyapunov_by_sweep(l1, l2, L), abs=1e-6)


def test_levants_conditions_by_hand():
    # lambda1 = 1.5 sqrt(L), lambda2 = 1.1 L: the recommended choice exactly (margin 0);
    # Levant's sufficient condition: 2.25 L (0.1 L) / (4 L 2.1 L) - 1 = -0.973
    m = super_twisting_margins(1.5 * 2.0, 1.1 * 4.0, 4.0)
    assert m["levant_choice"] == pytest.approx(0.0, abs=1e-15)
    assert m["levant"] == pytest.approx(2.25 * 0.1 / (4 * 2.1) - 1.0, rel=1e-12)
    assert super_twisting_margins(1.0, 0.5, 1.0)["levant"] < 0.0  # lambda2 < L
    assert super_twisting_margins(1.0, 1.0, 0.0)["lyapunov"] == math.inf


def test_check_gains_on_the_scenario_exits_0_and_fails_with_weak_gains(capsys):
    assert main(["check-gains", SCENARIO]) == 0
    out = capsys.readouterr().out
    for name in ("Levant's gains", "Levant's condition", "Lyapunov (Moreno-Osorio)"):
        assert f"super-twisting {name} (q1,q2,q3) holds" in out
        assert f"super-twisting {name} (d1) holds" in out
    assert "Coulomb friction is not Lipschitz" in out
    # L3 = 2.686e4 (the note's numbers): lambda2 = 1e4 on q3 is below 1.1 L
    assert main(["check-gains", SCENARIO, "--set",
                 "controller.laws.0.lambda2=[5600, 15500, 1e4]"]) == 1
    assert "super-twisting Levant's gains (q1,q2,q3) FAILS" in capsys.readouterr().out


def test_the_rate_bound_scales_with_the_disturbance_rate(scara):
    """L comes from the bounds: twice the disturbance rate and no friction, twice L (on
    the decoupled d1, W = m3 = 0.25 kg constant: L = R / m3); gains 1% above Levant's
    choice for R = 0.2 hold, and fail for R = 0.4."""
    law = SuperTwistingForce(scara, joint="d1", k=500.0, d0=0.5, f_desired=5.0, mu=2.0,
                             lambda1=1.01 * 1.5 * math.sqrt(0.8), lambda2=1.01 * 1.1 * 0.8,
                             gamma=1.0)
    zero = [0.0] * 4
    for rate, holds in ((0.2, True), (0.4, False)):
        report = check_sliding_conditions(
            scara, law, {"disturbance": zero, "friction": zero,
                         "disturbance_rate": [0.0, 0.0, 0.0, rate]})
        check = next(c for c in report.checks if "Levant's gains" in c.name)
        assert check.holds is holds, check
        assert f"L=[{rate / 0.25:.4g}]" in check.detail
        assert not report.notes  # no friction, nothing outside the conditions


# ------------------------------------------------------------ errors
def test_bad_arguments_are_named(scara):
    with pytest.raises(ModelError, match=r"discretization='semi'; expected one of"):
        SuperTwistingTracker(scara, _traj3(), joints=["q1", "q2", "q3"], mu=1.0,
                             lambda1=1.0, lambda2=1.0, discretization="semi")
    with pytest.raises(ModelError, match="gain lambda2: expected finite values > 0"):
        SuperTwistingTracker(scara, _traj3(), joints=["q1", "q2", "q3"], mu=1.0,
                             lambda1=1.0, lambda2=[1.0, -1.0, 1.0])
    with pytest.raises(ModelError, match="disturbance_estimation needs"):
        SuperTwistingForce(scara, joint="d1", k=500.0, d0=0.5, f_desired=5.0, mu=2.0,
                           lambda1=1.0, lambda2=1.0, gamma=1.0, discretization="explicit",
                           disturbance_estimation=True)
    scenario, path = load_scenario(SCENARIO, ["controller.laws.0.joints=['q1', 'q2']"])
    with pytest.raises(ScenarioError, match=r"controller.laws.0 \(super_twisting\): gain lambda1: "
                                           r"expected a number or 2 values"):
        build(scenario, path.parent)


def test_a_stack_refuses_coupled_second_order_laws():
    ur5 = RobotModel.from_example_robot_data("ur5")
    names = list(ur5.joint_names)
    st = SuperTwistingTracker(ur5, Trajectory.constant([0.0, -1.2]), joints=names[:2],
                              mu=5.0, lambda1=10.0, lambda2=100.0)
    first = SlidingModeTracker(ur5, Trajectory.constant([1.5, -1.9]), joints=names[2:4],
                               mu=5.0, lam=10.0, beta=1.0, discretization="implicit")
    with pytest.raises(ModelError, match=r"second-order law SuperTwistingTracker on "
                                         r"\['shoulder_pan_joint', 'shoulder_lift_joint'\] "
                                         r"is inertially coupled to SlidingModeTracker"):
        Stack([st, first])
    tw = TwistingTracker(ur5, Trajectory.constant([1.5, -1.9]), joints=names[2:4], r1=20.0,
                         r2=10.0)
    with pytest.raises(ModelError, match=r"TwistingTracker on \['elbow_joint', "
                                         r"'wrist_1_joint'\] is inertially coupled"):
        Stack([tw, SuperTwistingTracker(ur5, Trajectory.constant([0.0]), joints=names[4:5],
                                        mu=5.0, lambda1=10.0, lambda2=100.0)])


def test_a_stack_mixes_first_and_second_order_laws_on_the_scara(scara):
    """d1 is decoupled from q1..q3: the super-twisting tracker and the paper's first-order
    force law share one RNEA, and each keeps its own logs."""
    st = SuperTwistingTracker(scara, _traj3(), joints=["q1", "q2", "q3"], mu=[5, 20, 30],
                              lambda1=150.0, lambda2=5600.0)
    force = IntegralSlidingModeForce(scara, joint="d1", k=500.0, d0=0.5, f_desired=5.0,
                                     mu=2.0, lam=10.0, beta=1.0, gamma=1.0, s0=0.1,
                                     discretization="implicit")
    stack = Stack([st, force])
    assert stack.coupled is None
    run = stack.start(1e-3)
    run(0.0, np.array([0.7, 0.7, 0.7, 0.0]), np.zeros(4))
    assert np.all(np.isfinite(run.log["nu"][:3])) and np.isnan(run.log["nu"][3])
    assert np.isfinite(run.log["xi"]).all()


# ------------------------------------------------------------ twisting (Huber et al.)
def test_the_implicit_twisting_step_satisfies_its_inclusion():
    """w = r1 l1 + r2 l2 with l1 in Sgn(sigma+), l2 in Sgn(dsigma+) and
    (sigma+, dsigma+) = (q1 - T^2 w / 2, q2 - T w), on random numbers; every face and
    vertex of the parallelogram is hit."""
    rng = np.random.default_rng(14)
    kinds = set()
    for _ in range(4000):
        T = 10.0 ** rng.uniform(-4, -2)
        r2 = 10.0 ** rng.uniform(0, 3)
        r1 = r2 * (1.0 + 10.0 ** rng.uniform(-2, 1))
        scale = (r1 + r2) * 10.0 ** rng.uniform(-2, 1.5)
        q1, q2 = rng.normal(0.0, scale * T * T), rng.normal(0.0, scale * T)
        if rng.uniform() < 0.05:
            q1 = 0.5 * T * q2  # the corner: both at rest
        w, l1, l2, x1, x2 = twisting_implicit_1d(q1, q2, T, r1, r2)
        assert math.isfinite(w)
        assert w == pytest.approx(r1 * l1 + r2 * l2, rel=1e-12, abs=1e-12 * r1)
        assert x1 == pytest.approx(q1 - 0.5 * T * T * w, abs=1e-12 * (abs(q1) + T * T * r1))
        assert x2 == pytest.approx(q2 - T * w, abs=1e-12 * (abs(q2) + T * r1))
        for x, lam in ((x1, l1), (x2, l2)):
            assert abs(lam) <= 1.0
            if x != 0.0:
                assert lam == math.copysign(1.0, x)
        kinds.add((x1 == 0.0, x2 == 0.0, abs(l1) == 1.0 and abs(l2) == 1.0))
    assert {(False, False, True), (True, False, False), (False, True, False)} <= kinds


def test_the_twisting_law_holds_a_joint_under_coulomb_friction(scara):
    """d1 in free space, the paper's Coulomb level and a sinusoidal disturbance: with
    r2 > C and r1 - r2 > C (C = (A + B) / m3 = 1.2 m/s^2) the implicit law tracks to
    O(T^2), the explicit one to O(T) or worse: halving T divides |e| by about 4."""
    def steady(T, disc):
        plant = Plant(scara, CoulombFriction([0.0, 0.0, 0.0, 0.1]),
                      disturbance={"d1": Sinusoid(0.2, omega=3.0)})
        law = TwistingTracker(scara, Trajectory.sinusoids([0.05], omega=2.0, offset=[0.2]),
                              joints=["d1"], r1=8.0, r2=3.0, discretization=disc)
        res = simulate(plant, law, np.array([0.0, 0.0, 0.0, 0.25]), np.zeros(4), 4.0, dt=T,
                       control_period=T, engine="compiled")
        ss = res.t >= 2.0
        return float(np.max(np.abs(res.q[ss, 3] - res.logs["q_des"][ss, 3])))

    e = [steady(T, "implicit") for T in (2e-3, 1e-3)]
    assert e[1] <= 1e-5 and 3.0 <= e[0] / e[1] <= 6.0, e
    assert steady(1e-3, "explicit") > 3.0 * e[1]


def test_check_gains_reports_the_twisting_conditions(scara):
    law = TwistingTracker(scara, Trajectory.constant([0.2]), joints=["d1"], r1=8.0, r2=3.0)
    bounds = {"disturbance": [0.0, 0.0, 0.0, 0.2], "friction": [0.0, 0.0, 0.0, 0.1]}
    check = check_sliding_conditions(scara, law, bounds).checks[0]
    # C = 0.3 / 0.25 = 1.2: margin min(3 - 1.2, 8 - 3 - 1.2) / 1.2 = 1.5
    assert check.holds and check.margin == pytest.approx(1.5, rel=1e-12)
    weak = TwistingTracker(scara, Trajectory.constant([0.2]), joints=["d1"], r1=2.0, r2=1.0)
    assert not check_sliding_conditions(scara, weak, bounds).checks[0].holds
    with pytest.raises(ModelError, match=r"expected r1 > r2 > 0"):
        TwistingTracker(scara, Trajectory.constant([0.2]), joints=["d1"], r1=1.0, r2=2.0)


def test_a_scenario_builds_the_twisting_law(tmp_path):
    text = open(SCENARIO, encoding="utf-8").read()
    start = text.index('type = "super_twisting"\n')
    end = text.index("[[controller.laws]]", start)
    law = ('type = "twisting"\njoints = ["q1", "q2", "q3"]\nr1 = [400.0, 900.0, 1.2e5]\n'
           'r2 = [150.0, 400.0, 5e4]\ndiscretization = "explicit"\n'
           'trajectory = { type = "sinusoids", amplitude = [0.1, 0.2, 0.1] }\n\n')
    path = tmp_path / "twisting.toml"
    path.write_text(text[:start] + law + text[end:], encoding="utf-8")
    scenario, base = load_scenario(str(path), [])
    built = build(scenario, base.parent if base.is_file() else base)
    tw = built.laws[0]
    assert isinstance(tw, TwistingTracker) and tw.discretization == "explicit"
    np.testing.assert_array_equal(tw.r1, [400.0, 900.0, 1.2e5])
    # C = [157.1, 387.4, 3.356e4] (|W^-1| (A + B) along the trajectory): r2 = 150 on q1
    # is below it, r2 = 200 is not
    assert main(["check-gains", str(path)]) == 1
    assert main(["check-gains", str(path), "--set",
                 "controller.laws.0.r2=[200.0, 500.0, 5e4]"]) == 0
