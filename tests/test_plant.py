"""Plant and time stepping: exact stiction, convergence, the spring, determinism, failures."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from scara_pin import (
    BoundedNoise,
    Constant,
    CoulombFriction,
    Law,
    Plant,
    RobotModel,
    ShapeError,
    SimResult,
    SimulationDiverged,
    Sinusoid,
    StepSizeError,
    UnilateralSpring,
    ZeroController,
    simulate,
)

ONE_JOINT = """<robot name="wheel">
  <link name="base"/>
  <joint name="j" type="revolute">
    <parent link="base"/><child link="disc"/>
    <axis xyz="0 0 1"/><limit lower="-1e4" upper="1e4" effort="100" velocity="100"/>
  </joint>
  <link name="disc">
    <inertial><mass value="2.0"/><inertia ixx="0.5" ixy="0" ixz="0" iyy="0.5" iyz="0"
      izz="{izz}"/></inertial>
  </link>
</robot>"""


class ConstantTorque:
    def __init__(self, tau):
        self.tau = np.asarray(tau, dtype=float)
        self.calls = 0

    def __call__(self, t, q, v):
        self.calls += 1
        return self.tau


def wheel(izz=0.8):
    return RobotModel.from_urdf(ONE_JOINT.format(izz=izz))


def test_stiction_exact_below_coulomb_level():
    model = wheel()
    plant = Plant(model, CoulombFriction(0.5))
    res = simulate(plant, ConstantTorque([0.49]), [0.0], [0.0], 1.0, dt=1e-3)
    assert np.all(res.v == 0.0)  # exactly, not ~1e-6
    assert np.all(res.q == 0.0)
    assert np.allclose(res.friction[:-1, 0], 0.49, rtol=0, atol=1e-15)


def test_sliding_acceleration_exact_above_coulomb_level():
    izz, alpha, tau, h = 0.8, 0.5, 1.3, 1e-3
    plant = Plant(wheel(izz), CoulombFriction(alpha))
    res = simulate(plant, ConstantTorque([tau]), [0.0], [0.0], 1.0, dt=h)
    expected = (tau - alpha) / izz * res.t  # v(t) = (tau - alpha) t / I
    assert np.allclose(res.v[:, 0], expected, rtol=1e-12, atol=1e-15)
    assert np.all(res.friction[:-1, 0] == alpha)


def test_sliding_joint_stops_in_closed_form_time():
    izz, alpha, v0, h = 0.8, 0.5, 2.0, 1e-3
    plant = Plant(wheel(izz), CoulombFriction(alpha))
    res = simulate(plant, ZeroController(1), [0.0], [v0], 5.0, dt=h)
    t_stop = izz * v0 / alpha  # I dv/dt = -alpha  =>  t = I v0 / alpha = 3.2 s
    first_zero = res.t[np.argmax(res.v[:, 0] == 0.0)]
    assert abs(first_zero - t_stop) <= h
    assert np.all(res.v[res.t >= t_stop + h, 0] == 0.0)  # and it stays stopped
    # the distance of uniform deceleration, to O(h)
    assert res.q[-1, 0] == pytest.approx(v0 * t_stop / 2, abs=2 * v0 * h)


def test_converges_to_solve_ivp_first_order():
    model = RobotModel.scara()
    plant = Plant(model)
    q0 = np.array([0.3, -0.5, 0.2, 0.0])
    v0 = np.array([1.0, -0.5, 2.0, 0.1])
    tau = np.array([0.05, -0.02, 1e-4, -0.25 * 9.80665 + 0.1])  # d1 nearly held up
    T = 0.5

    def f(t, x):
        q, v = x[:4], x[4:]
        return np.concatenate([v, model.forward_dynamics(q, v, tau)])

    ref = solve_ivp(f, (0, T), np.concatenate([q0, v0]), method="RK45", rtol=1e-11,
                    atol=1e-12)
    x_ref = ref.y[:, -1]
    errors = []
    for dt in (2e-3, 1e-3, 5e-4):
        res = simulate(plant, ConstantTorque(tau), q0, v0, T, dt=dt)
        errors.append(np.max(np.abs(np.concatenate([res.q[-1], res.v[-1]]) - x_ref)))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(1.7 < r < 2.3 for r in ratios), (errors, ratios)  # first order
    assert errors[-1] < 1e-2


def test_spring_equilibrium_and_no_force_before_contact():
    model = RobotModel.scara()
    spring = UnilateralSpring("d1", k=500.0, d0=0.5)
    plant = Plant(model, CoulombFriction(0.0, viscous={"d1": 5.0}), [spring])
    push = 1.0  # N downwards, plus gravity m3 g
    res = simulate(plant, ConstantTorque([0, 0, 0, push]), np.zeros(4), np.zeros(4), 15.0,
                   dt=1e-3)
    d = res.q[:, 3]
    assert np.all(res.contact_force[d < 0.5, 0] == 0.0)
    assert np.all(res.contact_force[:, 0] >= 0.0)
    d_eq = 0.5 + (0.25 * 9.80665 + push) / 500.0  # k (d - d0) = m3 g + push
    assert d[-1] == pytest.approx(d_eq, abs=1e-6)
    assert res.contact_force[-1, 0] == pytest.approx(0.25 * 9.80665 + push, rel=1e-4)


@pytest.mark.parametrize("dt", [1e-3, 2.5e-4])
def test_energy_not_created_across_contact(dt):
    model = RobotModel.scara(gravity=0.0)
    spring = UnilateralSpring("d1", k=500.0, d0=0.5)
    plant = Plant(model, contacts=[spring])
    v_in = 0.8
    res = simulate(plant, ZeroController(4), [0, 0, 0, 0.45], [0, 0, 0, v_in], 0.3, dt=dt)
    d, v = res.q[:, 3], res.v[:, 3]
    left = np.flatnonzero((d[:-1] >= 0.5) & (d[1:] < 0.5))
    assert left.size >= 1, "the tool should bounce off the spring"
    after = left[0] + 2
    e_in = 0.5 * 0.25 * v_in**2
    e_out = 0.5 * 0.25 * v[after] ** 2
    assert v[after] < 0  # it went back
    # semi-implicit Euler: the energy error of a contact episode is O(dt), never a gain
    # larger than that
    assert e_out <= e_in * (1 + 3 * dt * math.sqrt(500 / 0.25))
    assert abs(e_out - e_in) <= e_in * 3 * dt * math.sqrt(500 / 0.25)


def paper_like_plant(seed=3):
    model = RobotModel.scara()
    return Plant(
        model,
        CoulombFriction([0.2, 0.1, 0.1, 0.1]),
        [UnilateralSpring("d1", 500.0, 0.5)],
        {"q1": Sinusoid(0.3), "q2": Sinusoid(0.4, phase=math.pi / 2),
         "q3": BoundedNoise(0.05, seed=seed), "d1": Constant(0.2)},
    )


class PD(Law):
    """A memoryless law that logs its set point (the protocol of scara_pin.control)."""

    log_shapes = {"q_des": (4,)}  # noqa: RUF012

    def __init__(self):
        self.kp = np.array([5.0, 5.0, 0.05, 50.0])
        self.kd = np.array([1.0, 0.5, 0.002, 5.0])
        self.q_ref = np.array([0.2, 0.1, 0.1, 0.55])

    def output(self, t, q, v, state, log):
        log["q_des"][:] = self.q_ref
        return self.kp * (self.q_ref - q) - self.kd * v


def test_deterministic_and_save_load_round_trip(tmp_path):
    a = simulate(paper_like_plant(), PD(), np.zeros(4), np.zeros(4), 1.0, dt=1e-3)
    b = simulate(paper_like_plant(), PD(), np.zeros(4), np.zeros(4), 1.0, dt=1e-3)
    assert a.equals(b)
    assert a.q.tobytes() == b.q.tobytes()
    c = simulate(paper_like_plant(seed=4), PD(), np.zeros(4), np.zeros(4), 1.0, dt=1e-3)
    assert not a.equals(c)  # the seed matters
    path = a.save(tmp_path / "r.npz")
    back = SimResult.load(path)
    assert back.equals(a)
    assert back.metadata == a.metadata
    assert np.array_equal(back["q_des"], a["q_des"])
    assert not list(tmp_path.glob(".r.npz.*"))  # no temporary file left


def test_zero_order_hold():
    ctrl = ConstantTorque([0.0])
    plant = Plant(wheel())
    res = simulate(plant, ctrl, [0.0], [0.0], 1.0, dt=1e-3, control_period=1e-2)
    assert ctrl.calls == 101  # t = 0, 0.01, ..., 1.0
    assert len(res) == 1001


def test_control_period_not_multiple_refused():
    with pytest.raises(StepSizeError, match=r"control_period=0.0015 is not a whole multiple"):
        simulate(Plant(wheel()), ZeroController(1), [0.0], [0.0], 1.0, dt=1e-3,
                 control_period=1.5e-3)


def test_dt_too_large_for_spring_refused():
    model = RobotModel.scara()
    plant = Plant(model, contacts=[UnilateralSpring("d1", 500.0, 0.5)])
    # omega = sqrt(k / m3) = 44.7 rad/s; h omega <= 0.5 => h <= 0.0112 s
    with pytest.raises(StepSizeError, match=r"largest safe step is 0\.0112 s"):
        simulate(plant, ZeroController(4), np.zeros(4), np.zeros(4), 1.0, dt=0.02)


def test_divergence_names_time_and_joint():
    model = RobotModel.scara()
    plant = Plant(model, disturbance={"q3": Constant(0.5)})  # on I3 = 1.5e-5 kg m^2
    with pytest.raises(SimulationDiverged, match=r"diverged at t=.* joint 'q3'") as info:
        simulate(plant, ZeroController(4), np.zeros(4), np.zeros(4), 5.0, dt=1e-3)
    exc = info.value
    assert exc.joint == "q3" and 0 < exc.time < 5.0
    part = exc.result
    assert part is not None and not part.success
    assert len(part) > 1 and np.all(np.isfinite(part.q))
    assert part.t[-1] < exc.time


def test_nan_torque_diverges():
    class Bad(ConstantTorque):
        def __call__(self, t, q, v):
            return np.array([np.nan]) if t > 0.05 else np.zeros(1)

    with pytest.raises(SimulationDiverged, match=r"the controller returned tau\[0\] = nan "
                                                 r"for joint 'j'"):
        simulate(Plant(wheel()), Bad([0.0]), [0.0], [0.0], 1.0, dt=1e-2)
    # a NaN that enters through the plant (here a disturbance) shows in the velocity
    nan_later = Plant(wheel(), disturbance=lambda t: np.array([np.nan if t > 0.05 else 0.0]))
    with pytest.raises(SimulationDiverged, match=r"velocity of joint 'j' became nan"):
        simulate(nan_later, ZeroController(1), [0.0], [0.0], 1.0, dt=1e-2)


def test_bad_shapes():
    plant = Plant(wheel())
    with pytest.raises(ShapeError, match=r"q0 must have shape \(1,\)"):
        simulate(plant, ZeroController(1), [0.0, 1.0], [0.0], 1.0, dt=1e-3)
    with pytest.raises(ShapeError, match=r"controller returned shape \(2,\)"):
        simulate(plant, ConstantTorque([0.0, 0.0]), [0.0], [0.0], 1.0, dt=1e-3)


def test_progress_quiet_when_not_a_terminal(capsys):
    simulate(Plant(wheel()), ZeroController(1), [0.0], [0.0], 0.5, dt=1e-3)
    assert capsys.readouterr().err == ""
    simulate(Plant(wheel()), ZeroController(1), [0.0], [0.0], 0.5, dt=1e-3, progress=True)
    assert "step" in capsys.readouterr().err


def test_bounded_noise_is_bounded_seeded_and_step_independent():
    sig = BoundedNoise(0.3, seed=11, period=0.01)
    t = np.linspace(0, 50, 20001)
    vals = np.array([sig(x) for x in t])
    assert np.max(np.abs(vals)) <= 0.3
    assert np.std(vals) > 0.05
    again = BoundedNoise(0.3, seed=11, period=0.01)
    assert [again(x) for x in t[::-1]][::-1] == vals.tolist()  # order of queries irrelevant


def test_contact_force_function():
    plant = Plant(RobotModel.scara(), contacts=[UnilateralSpring("d1", 500.0, 0.5)])
    assert plant.contact_force(np.array([0, 0, 0, 0.49])).tolist() == [0.0]
    assert plant.contact_force(np.array([0, 0, 0, 0.51]))[0] == pytest.approx(5.0)
