"""Frame contacts, URDF friction defaults, task-space paths and the task-space laws.

Every test compares a computed value with an independent reference (finite differences,
closed-form SCARA kinematics, Pinocchio itself, or the joint-space law of the paper); the
reference is named in a comment next to each assertion.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from scara_pin import (
    CoulombFriction,
    FrameContact,
    ModelError,
    Plant,
    RobotModel,
    StepSizeError,
    UnilateralSpring,
    simulate,
)
from scara_pin.app.build import build
from scara_pin.app.scenario import load_scenario
from scara_pin.controllers import (
    HybridForceMotion,
    Stack,
    TaskPath,
    TaskSingularityError,
    TaskSpaceForce,
)
from scara_pin.model.frames import (
    ContactPlane,
    frame_id,
    point_acceleration_bias,
    point_kinematics,
    point_position,
)

L = 0.297  # SCARA link lengths l1 = l2 (Table I)
UP = np.array([0.0, 0.0, 1.0])

TWO_JOINTS = """<robot name="two">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/><origin xyz="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="10"/>
  </joint>
  <link name="l1">
    <inertial><origin xyz="0.1 0 0"/><mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/><origin xyz="0.2 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="10"/>
    <dynamics friction="0.3" damping="0.7"/>
  </joint>
  <link name="l2">
    <inertial><origin xyz="0.1 0 0"/><mass value="0.5"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.005"/></inertial>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="l2"/><child link="tip"/><origin xyz="0.2 0 0"/>
  </joint>
  <link name="tip"/>
</robot>"""


# ---------------------------------------------------------------------- helpers
class ConstantTorque:
    def __init__(self, tau):
        self.tau = np.asarray(tau, dtype=float)

    def __call__(self, t, q, v):
        return self.tau


def world_point(model, fid, offset, q):
    """The point through Pinocchio directly (not through scara_pin.model.frames)."""
    data = model.pin_model.createData()
    pin.framesForwardKinematics(model.pin_model, data, q)
    return data.oMf[fid].act(np.asarray(offset, dtype=float))


def fd_jacobian(model, fid, offset, q, eps=1e-6):
    """Central finite differences of the world position of the point."""
    pm = model.pin_model
    J = np.empty((3, model.nv))
    for i in range(model.nv):
        dq = np.zeros(model.nv)
        dq[i] = eps
        J[:, i] = (world_point(model, fid, offset, pin.integrate(pm, q, dq))
                   - world_point(model, fid, offset, pin.integrate(pm, q, -dq))) / (2 * eps)
    return J


def fd_angular_jacobian(model, fid, q, eps=1e-6):
    """Central differences of the frame rotation: log3(R(q+) R(q-)^T) / 2 eps (world)."""
    pm = model.pin_model
    data = pm.createData()
    J = np.empty((3, model.nv))
    for i in range(model.nv):
        dq = np.zeros(model.nv)
        dq[i] = eps
        pin.framesForwardKinematics(pm, data, pin.integrate(pm, q, dq))
        Rp = data.oMf[fid].rotation.copy()
        pin.framesForwardKinematics(pm, data, pin.integrate(pm, q, -dq))
        Rm = data.oMf[fid].rotation.copy()
        J[:, i] = pin.log3(Rp @ Rm.T) / (2 * eps)
    return J


def scara_tool(q, offset=(0.0, 0.0, 0.0)):
    """Closed-form SCARA kinematics of link3 (urdf/scara.urdf): the tool tip is 0.70 - 0.05
    above the ground at d1 = 0, d1 points down, link3 turns by q1 + q2 + q3 about z."""
    q1, q2, q3, d1 = q
    th = q1 + q2 + q3
    R = np.array([[math.cos(th), -math.sin(th), 0.0], [math.sin(th), math.cos(th), 0.0],
                  [0.0, 0.0, 1.0]])
    o = np.array([L * math.cos(q1) + L * math.cos(q1 + q2),
                  L * math.sin(q1) + L * math.sin(q1 + q2), 0.65 - d1])
    return o + R @ np.asarray(offset, dtype=float)


def random_state(model, rng):
    lo, hi = model.position_limits
    lo, hi = np.maximum(lo, -math.pi), np.minimum(hi, math.pi)
    q = model.configuration(lo + (hi - lo) * rng.uniform(0.1, 0.9, model.nv))
    return q, rng.normal(0.0, 1.0, model.nv)


@pytest.fixture(scope="module")
def scara():
    return RobotModel.scara()


@pytest.fixture(scope="module")
def ur5():
    return RobotModel.from_example_robot_data("ur5")


@pytest.fixture(scope="module")
def panda():
    return RobotModel.from_example_robot_data("panda", mimic="independent")


@pytest.fixture(scope="module")
def two():
    return RobotModel(TWO_JOINTS)


ROBOT_FRAMES = [("ur5", "tool0"), ("panda", "panda_hand_tcp")]


# ---------------------------------------------------------------------- 1. frames
@pytest.mark.parametrize(("robot", "frame"), ROBOT_FRAMES)
def test_point_jacobians_match_finite_differences(robot, frame, request):
    model = request.getfixturevalue(robot)
    pm = model.pin_model
    fid = frame_id(pm, frame)
    offset = np.array([0.03, -0.02, 0.05])
    rng = np.random.default_rng(7)
    for _ in range(3):
        q, _ = random_state(model, rng)
        p, Jp, Jw = point_kinematics(pm, model.create_data(), q, fid, offset)
        # reference: Pinocchio's placement of the frame, R r + o
        assert np.allclose(p, world_point(model, fid, offset, q), rtol=0, atol=1e-14)
        # reference: central differences of the position / of the rotation (O(eps^2))
        assert np.allclose(Jp, fd_jacobian(model, fid, offset, q), rtol=0, atol=1e-8)
        assert np.allclose(Jw, fd_angular_jacobian(model, fid, q), rtol=0, atol=1e-8)
        assert np.allclose(point_position(pm, model.create_data(), q, fid, offset), p,
                           rtol=0, atol=1e-15)


@pytest.mark.parametrize(("robot", "frame"), ROBOT_FRAMES)
def test_point_acceleration_bias_matches_finite_differences(robot, frame, request):
    model = request.getfixturevalue(robot)
    pm = model.pin_model
    fid = frame_id(pm, frame)
    offset = np.array([-0.04, 0.01, 0.06])
    rng = np.random.default_rng(11)
    eps = 1e-4
    for _ in range(3):
        q, v = random_state(model, rng)
        lin, ang = point_acceleration_bias(pm, model.create_data(), q, v, fid, offset)
        # reference: along q(t) = q + t v (zero joint acceleration), p''(0) = Jdot v:
        # the central second difference of the position (error O(eps^2) ~ 1e-8)
        qp, qm = pin.integrate(pm, q, eps * v), pin.integrate(pm, q, -eps * v)
        p2 = (world_point(model, fid, offset, qp) - 2 * world_point(model, fid, offset, q)
              + world_point(model, fid, offset, qm)) / eps**2
        assert np.allclose(lin, p2, rtol=0, atol=1e-5 * (1 + np.abs(p2).max()))

        # reference: d/dt of the angular velocity Jw(q(t)) v by Pinocchio's frame Jacobian
        def omega(qq, v=v):
            data = pm.createData()
            J = pin.computeFrameJacobian(pm, data, qq, fid,
                                         pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            return J[3:] @ v
        w1 = (omega(qp) - omega(qm)) / (2 * eps)
        assert np.allclose(ang, w1, rtol=0, atol=1e-6 * (1 + np.abs(w1).max()))


def test_contact_plane_normalises_and_tangents_are_right_handed():
    rng = np.random.default_rng(3)
    normals = [[0, 0, 1], [0, 0, -2.0], [1, 0, 0], [0, 3, 0], [1, 1, 1]]
    normals += list(rng.normal(size=(5, 3)))
    for n_in in normals:
        plane = ContactPlane([0.1, -0.2, 0.3], n_in)
        n = np.asarray(n_in, dtype=float) / np.linalg.norm(n_in)  # reference: n / |n|
        assert np.allclose(plane.normal, n, rtol=0, atol=1e-15)
        t1, t2 = plane.tangents
        # reference: an orthonormal right-handed frame (t1, t2, n)
        assert np.allclose(np.array([t1, t2, n]) @ np.array([t1, t2, n]).T, np.eye(3),
                           atol=1e-14)
        assert np.allclose(np.cross(t1, t2), n, atol=1e-14)
    # the docstring: for n = +z the tangents are (x, y)
    assert np.allclose(ContactPlane([0, 0, 0], [0, 0, 5]).tangents, [[1, 0, 0], [0, 1, 0]])
    # the penetration is n.(p0 - p), positive inside
    plane = ContactPlane([0, 0, 0.5], [0, 0, 2])
    assert plane.penetration(np.array([1.0, 2.0, 0.4])) == pytest.approx(0.1, abs=1e-15)


@pytest.mark.parametrize("normal", [[0, 0, 0], [0, 0, 1e-13], [0, np.nan, 1],
                                    [np.inf, 0, 0], [1, 2]])
def test_contact_plane_refuses_bad_normals(normal):
    with pytest.raises(ModelError, match="normal"):
        ContactPlane([0, 0, 0], normal)
    with pytest.raises(ModelError, match="normal"):
        FrameContact("tool0", 100.0, [0, 0, 0], normal)


def test_frame_id_of_unknown_frame_lists_the_frames(ur5):
    assert frame_id(ur5.pin_model, "tool0") == ur5.pin_model.getFrameId("tool0")
    with pytest.raises(ModelError) as err:
        frame_id(ur5.pin_model, "tool9")
    msg = str(err.value)
    assert "'tool9'" in msg and "tool0" in msg and "wrist_3_link" in msg


# ---------------------------------------------------------------------- 2. plant
def test_frame_contact_force_is_k_times_penetration(scara):
    k = 800.0
    offset = [0.02, 0.01, -0.03]
    n = np.array([0.2, -0.1, 1.0])
    p0 = np.array([0.3, 0.1, 0.1])
    plant = Plant(scara, contacts=[FrameContact("link3", k, p0, n, offset=offset)])
    n = n / np.linalg.norm(n)
    inside = outside = 0
    for q1 in np.linspace(-0.5, 0.5, 5):
        for d1 in np.linspace(0.4, 0.65, 11):
            q = np.array([q1, 0.7, -0.3, d1])
            depth = float(n @ (p0 - scara_tool(q, offset)))  # reference: closed-form FK
            f = plant.contact_force(q, np.zeros(4))
            assert f.shape == (1,)
            if depth > 0:
                inside += 1
                assert f[0] == pytest.approx(k * depth, rel=1e-12, abs=1e-12)
            else:
                outside += 1
                assert f[0] == 0.0
    assert inside > 5 and outside > 5


def test_generalised_force_is_jp_transpose_n_f(ur5):
    """One step with and without the contact: dv differs by h M^-1 J_p^T n f."""
    model = ur5
    fid = frame_id(model.pin_model, "tool0")
    offset = np.array([0.01, -0.02, 0.05])
    q = model.configuration([0.4, -1.2, 1.3, -1.5, -1.4, 0.3])
    v = np.array([0.1, -0.2, 0.3, 0.05, -0.1, 0.2])
    tau = np.array([0.5, -1.0, 0.3, 0.1, 0.0, -0.05])
    n = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    p = world_point(model, fid, offset, q)
    depth, k, h = 0.004, 3000.0, 1e-3
    p0 = p + depth * n  # the point is 4 mm inside
    no_friction = CoulombFriction(0.0, 0.0)
    free = Plant(model, no_friction)
    touching = Plant(model, no_friction, [FrameContact("tool0", k, p0, n, offset=offset)])
    _, v_free, _, c_free, _ = free.step(0.0, q, v, tau, h)
    _, v_c, _, c, _ = touching.step(0.0, q, v, tau, h)
    assert c_free.shape == (0,)
    assert c[0] == pytest.approx(k * depth, rel=1e-9)  # reference: k * (n.(p0 - p))
    # reference: finite-difference point Jacobian and Pinocchio's CRBA mass matrix
    Jn = n @ fd_jacobian(model, fid, offset, q)
    expected = h * np.linalg.solve(model.mass_matrix(q), Jn * (k * depth))
    assert np.allclose(v_c - v_free, expected, rtol=1e-6, atol=1e-9 * np.abs(expected).max())
    assert np.abs(expected).max() > 1e-3  # the check is not vacuous


def test_frame_contact_damping_only_in_contact_and_never_pulls(scara):
    k, c, d0 = 500.0, 20.0, 0.5
    z0 = scara_tool([0, 0, 0, d0])[2]
    plant = Plant(scara, CoulombFriction(0.0, 0.0),
                  [FrameContact("link3", k, [0, 0, z0], UP, damping=c)])
    q_in = np.array([0.1, 0.2, 0.3, d0 + 0.01])
    q_out = np.array([0.1, 0.2, 0.3, d0 - 0.01])
    # the penetration is d1 - d0 (closed-form FK), its rate v_d1
    v_press = np.array([0.0, 0.0, 0.0, 0.2])
    assert plant.contact_force(q_in, v_press)[0] == pytest.approx(k * 0.01 + c * 0.2,
                                                                  rel=1e-12)
    v_sep = np.array([0.0, 0.0, 0.0, -0.1])
    assert plant.contact_force(q_in, v_sep)[0] == pytest.approx(k * 0.01 - c * 0.1,
                                                                rel=1e-12)
    # separating fast: k delta + c delta_dot < 0, the contact does not pull
    v_fast = np.array([0.0, 0.0, 0.0, -5.0])
    assert plant.contact_force(q_in, v_fast)[0] == 0.0
    # outside: no damping force however fast it approaches
    assert plant.contact_force(q_out, 10 * v_press)[0] == 0.0
    # without a velocity there is no damping term
    assert plant.contact_force(q_in)[0] == pytest.approx(k * 0.01, rel=1e-12)
    # the step applies the damped force: d1's momentum change is -h f (M is block diagonal,
    # m3 = 0.25 kg on d1)
    h = 1e-4
    _, v1, _, f, _ = plant.step(0.0, q_in, v_press, np.zeros(4), h)
    assert f[0] == pytest.approx(k * 0.01 + c * 0.2, rel=1e-12)
    g = scara.gravity_magnitude
    assert v1[3] == pytest.approx(0.2 + h * (0.25 * g - f[0]) / 0.25, rel=1e-10)


def test_several_contacts_columns_in_order(scara):
    k1, k2, k3 = 400.0, 700.0, 900.0
    z0 = scara_tool([0, 0, 0, 0.3])[2]
    contacts = [FrameContact("link3", k1, [0, 0, z0], UP),
                UnilateralSpring("d1", k2, 0.2),
                FrameContact("link2", k3, [0.25, 0.0, 0.0], [-1.0, 0.0, 0.0])]
    none = CoulombFriction(0.0, 0.0)
    plant = Plant(scara, none, contacts)
    free = Plant(scara, none)
    q = np.array([0.3, 0.4, -0.2, 0.35])
    v = np.array([0.2, -0.1, 0.3, 0.0])
    # references: closed form; link2's origin is (l cos q1, l sin q1, 0.7), the wall x=0.25
    f_expected = np.array([k1 * 0.05, k2 * 0.15, k3 * (L * math.cos(0.3) - 0.25)])
    assert np.allclose(plant.contact_force(q, v), f_expected, rtol=1e-12)
    h = 1e-3
    _, v_c, _, f, _ = plant.step(0.0, q, v, np.zeros(4), h)
    _, v_free, _, _, _ = free.step(0.0, q, v, np.zeros(4), h)
    assert np.allclose(f, f_expected, rtol=1e-12)
    # J^T n f: the wall pushes -x, d(x)/dq1 = -l sin q1; both others push d1 up
    tau_c = np.array([L * math.sin(0.3) * f_expected[2], 0.0, 0.0,
                      -f_expected[0] - f_expected[1]])
    assert np.allclose(v_c - v_free, h * np.linalg.solve(scara.mass_matrix(q), tau_c),
                       rtol=1e-9, atol=1e-13)
    res = simulate(plant, ConstantTorque(np.zeros(4)), q, v, 0.01, dt=1e-3)
    assert res.contact_force.shape == (11, 3)
    assert np.allclose(res.contact_force[0], f_expected, rtol=1e-12)


def test_plane_under_the_tool_is_the_joint_spring(scara):
    k, d0 = 500.0, 0.5
    z0 = scara_tool([0, 0, 0, d0])[2]
    fric = CoulombFriction([0.2, 0.1, 0.1, 0.1])
    dist = {"q1": lambda t: 0.3 * math.sin(t), "d1": lambda t: 0.2 * math.sin(t)}
    spring = Plant(scara, fric, [UnilateralSpring("d1", k, d0)], dist)
    plane = Plant(scara, fric, [FrameContact("link3", k, [0.1, 0.2, z0], UP)], dist)
    q0 = np.array([0.3, 0.5, 0.2, 0.45])
    v0 = np.array([0.5, -0.3, 0.2, 0.4])
    ctrl = ConstantTorque([0.3, -0.1, 0.05, 1.0])  # d1 pushed down onto the surface
    a = simulate(spring, ctrl, q0, v0, 2.0, dt=1e-3)
    b = simulate(plane, ctrl, q0, v0, 2.0, dt=1e-3)
    assert a.contact_force.max() > 1.0  # the contact is made
    # reference: the joint spring (eq. 4), the same constraint
    assert np.allclose(b.contact_force, a.contact_force, rtol=0, atol=1e-9)
    assert np.allclose(b.q, a.q, rtol=0, atol=1e-9)
    assert np.allclose(b.v, a.v, rtol=0, atol=1e-9)


def test_max_stable_step_along_the_normal(ur5):
    model = ur5
    fid = frame_id(model.pin_model, "tool0")
    offset = np.array([0.0, 0.0, 0.1])
    q = model.configuration([0.2, -1.0, 1.4, -1.9, -1.5, 0.4])
    n = np.array([0.1, 0.2, 1.0]) / np.linalg.norm([0.1, 0.2, 1.0])
    Jn = n @ fd_jacobian(model, fid, offset, q)
    inv_mass = float(Jn @ np.linalg.solve(model.mass_matrix(q), Jn))  # n^T Jp M^-1 Jp^T n
    k = 5000.0
    plant = Plant(model, CoulombFriction(0.0, 0.0),
                  [FrameContact("tool0", k, [0, 0, -1.0], n, offset=offset)])
    assert plant.max_stable_step(q) == pytest.approx(0.5 / math.sqrt(k * inv_mass),
                                                     rel=1e-6)
    # a damping c needs h c n^T Jp M^-1 Jp^T n <= 0.5 (the docstring); here it binds
    c = 20.0 * math.sqrt(k / inv_mass)
    damped = Plant(model, CoulombFriction(0.0, 0.0),
                   [FrameContact("tool0", k, [0, 0, -1.0], n, offset=offset, damping=c)])
    assert damped.max_stable_step(q) == pytest.approx(0.5 / (c * inv_mass), rel=1e-6)
    # and simulate refuses a step beyond it
    stiff = Plant(model, CoulombFriction(0.0, 0.0),
                  [FrameContact("tool0", 1e4 / (inv_mass * 1e-6), [0, 0, -1.0], n,
                                offset=offset)])
    with pytest.raises(StepSizeError):
        simulate(stiff, ConstantTorque(np.zeros(6)), q, np.zeros(6), 0.01, dt=1e-3)


def test_plant_refuses_a_frame_that_does_not_exist(scara):
    with pytest.raises(ModelError, match=r"'tool9'.*link3"):
        Plant(scara, contacts=[FrameContact("tool9", 100.0, [0, 0, 0], UP)])


# ---------------------------------------------------------------------- 3. URDF defaults
def test_urdf_dynamics_are_the_friction_defaults(two):
    plant = Plant(two)
    # reference: the URDF text above, <dynamics friction="0.3" damping="0.7"/> on j2
    assert plant.alpha.tolist() == [0.0, 0.3]
    assert plant.viscous.tolist() == [0.0, 0.7]
    assert plant.friction_sources == {"coulomb": {"j1": "urdf", "j2": "urdf"},
                                      "viscous": {"j1": "urdf", "j2": "urdf"}}
    some = Plant(two, CoulombFriction({"j1": 0.1}))
    assert some.alpha.tolist() == [0.1, 0.3]
    assert some.viscous.tolist() == [0.0, 0.7]
    assert some.friction_sources["coulomb"] == {"j1": "given", "j2": "urdf"}
    assert some.friction_sources["viscous"] == {"j1": "urdf", "j2": "urdf"}
    zero = Plant(two, CoulombFriction({"j2": 0.0}, viscous={"j2": 0.0}))
    assert zero.alpha.tolist() == [0.0, 0.0] and zero.viscous.tolist() == [0.0, 0.0]
    assert zero.friction_sources["coulomb"]["j2"] == "given"
    scalar = Plant(two, CoulombFriction(0.05))
    assert scalar.alpha.tolist() == [0.05, 0.05]
    assert scalar.friction_sources["coulomb"] == {"j1": "given", "j2": "given"}
    assert scalar.friction_sources["viscous"] == {"j1": "urdf", "j2": "urdf"}
    both = Plant(two, CoulombFriction([0.0, 0.0], viscous=0.2))
    assert both.viscous.tolist() == [0.2, 0.2]
    assert set(both.friction_sources["viscous"].values()) == {"given"}


def test_urdf_dynamics_act_in_the_step(two):
    plant = Plant(two)
    q, v = np.zeros(2), np.array([0.0, 1.0])
    _, v1, fric, _, _ = plant.step(0.0, q, v, np.zeros(2), 1e-4)
    # reference: j2 slides (v2 > 0 after the step): Coulomb 0.3 + viscous 0.7 * v2
    assert v1[1] > 0.0
    assert fric.tolist() == pytest.approx([0.0, 0.3 + 0.7 * 1.0], abs=1e-12)


# ---------------------------------------------------------------------- 4. task paths
TILTED = ContactPlane([0.3, -0.1, 0.2], [1.0, 2.0, 3.0])


def test_circle_centre_radius_and_derivatives():
    r, w, phase = 0.05, 0.7, 0.4
    centre_off = np.array([0.35, 0.0, 0.4])  # not on the plane
    path = TaskPath.circle(TILTED, centre_off, r, w, phase)
    n = TILTED.normal
    # reference: the orthogonal projection c - n.(c - p0) n
    c = centre_off - float(n @ (centre_off - TILTED.point)) * n
    eps = 1e-5
    for t in np.linspace(0.0, 9.0, 13):
        x, xd, xdd = path(t)
        assert abs(float(n @ (x - TILTED.point))) < 1e-14  # on the plane
        assert np.linalg.norm(x - c) == pytest.approx(r, abs=1e-14)
        xp, xm = path(t + eps)[0], path(t - eps)[0]
        # reference: central differences of the position
        assert np.allclose(xd, (xp - xm) / (2 * eps), atol=1e-9)
        assert np.allclose(xdd, (xp - 2 * x + xm) / eps**2, atol=1e-5)
    t1, t2 = TILTED.tangents
    assert np.allclose(path(0.0)[0], c + r * (math.cos(phase) * t1 + math.sin(phase) * t2),
                       atol=1e-15)
    # omega > 0 turns counter-clockwise about the normal
    x, xd, _ = path(1.0)
    assert float(n @ np.cross(x - c, xd)) > 0.0


def test_line_reaches_end_and_holds():
    start = np.array([0.1, 0.2, 0.5])
    end = np.array([0.4, -0.2, -0.3])
    T = 1.5
    path = TaskPath.line(TILTED, start, end, T)
    n, p0 = TILTED.normal, TILTED.point
    a = start - float(n @ (start - p0)) * n  # reference: orthogonal projections
    b = end - float(n @ (end - p0)) * n
    assert np.allclose(path(0.0)[0], a, atol=1e-15)
    assert np.allclose(path(-1.0)[0], a, atol=1e-15)
    for t in (T, T + 0.3, 10.0):
        x, xd, xdd = path(t)
        assert np.allclose(x, b, atol=1e-15)
        assert np.all(xd == 0.0) and np.all(xdd == 0.0)
    eps = 1e-6
    for t in np.linspace(0.05, T - 0.05, 9):
        x, xd, xdd = path(t)
        assert abs(float(n @ (x - p0))) < 1e-14
        assert np.linalg.norm(np.cross(x - a, b - a)) < 1e-14  # on the segment
        xp, xm = path(t + eps), path(t - eps)
        assert np.allclose(xd, (xp[0] - xm[0]) / (2 * eps), atol=1e-8)
        assert np.allclose(xdd, (xp[1] - xm[1]) / (2 * eps), atol=1e-6)
    # the quintic's peak speed 15/8 |b - a| / T at T/2
    assert np.linalg.norm(path(T / 2)[1]) == pytest.approx(15 / 8 * np.linalg.norm(b - a) / T,
                                                           rel=1e-12)


def test_fixed_point_is_projected():
    path = TaskPath.fixed(TILTED, [1.0, 1.0, 1.0])
    x, xd, xdd = path(3.0)
    assert abs(float(TILTED.normal @ (x - TILTED.point))) < 1e-15
    assert np.all(xd == 0.0) and np.all(xdd == 0.0)


@pytest.mark.parametrize("radius", [0.0, -0.1, math.nan, math.inf, "wide"])
def test_bad_radius_refused(radius):
    with pytest.raises(ModelError, match="radius"):
        TaskPath.circle(TILTED, [0, 0, 0], radius, 1.0)


def test_bad_line_duration_refused():
    with pytest.raises(ModelError, match="duration"):
        TaskPath.line(TILTED, [0, 0, 0], [1, 0, 0], 0.0)


# ---------------------------------------------------------------------- 5. SCARA force law
@pytest.mark.parametrize("discretization", ["implicit", "explicit"])
def test_task_space_force_on_scara_is_the_paper_law(discretization):
    scenario, path = load_scenario("paper")
    ref_built = build(scenario, path.parent, discretization=discretization)
    ref = simulate(ref_built.plant, ref_built.controller, ref_built.q0, ref_built.v0, 2.0,
                   dt=1e-3, control_period=1e-3)
    model = ref_built.plant_model
    fid = frame_id(model.pin_model, "link3")
    q_d0 = model.neutral()
    q_d0[3] = 0.5
    p0 = point_position(model.pin_model, model.create_data(), q_d0, fid, np.zeros(3))
    old = ref_built.plant
    plant = Plant(model, old.friction, [FrameContact("link3", 500.0, p0, UP)],
                  old.disturbance)
    implicit = discretization == "implicit"
    law = TaskSpaceForce(ref_built.controller_model, frame="link3", plane_point=p0,
                         normal=UP, k=500.0, f_desired=5.0, mu=2.0, lam=10.0, beta=1.0,
                         gamma=1.0, s0=0.1, joints=["d1"], discretization=discretization,
                         disturbance_estimation=implicit)
    tracker = ref_built.laws[0]
    res = simulate(plant, Stack([tracker, law]), ref_built.q0, ref_built.v0, 2.0, dt=1e-3,
                   control_period=1e-3)
    assert res.success and ref.success
    assert ref.contact_force.max() > 5.0
    # reference: the joint-space run of eqs. (16)-(18) with the spring of eq. (4)
    assert np.allclose(res.contact_force, ref.contact_force, rtol=0, atol=1e-9)
    assert np.allclose(res.q, ref.q, rtol=0, atol=1e-9)
    assert np.allclose(res.logs["s_normal"][:, 0], ref.logs["s"][:, 3], rtol=0, atol=1e-9)


def second_difference_bias(model, fid, offset, q, v, eps=1e-4):
    """Jdot v of a point: p''(0) along q(t) = q + t v (zero joint acceleration)."""
    pm = model.pin_model
    qp, qm = pin.integrate(pm, q, eps * v), pin.integrate(pm, q, -eps * v)
    return (world_point(model, fid, offset, qp) - 2 * world_point(model, fid, offset, q)
            + world_point(model, fid, offset, qm)) / eps**2


UR5_STATE = ([0.4, -1.2, 1.3, -1.5, -1.4, 0.3], [0.3, -0.2, 0.4, 0.5, -0.3, 0.6])


@pytest.mark.parametrize("depth", [-0.02, 0.002])  # out of contact, 2 mm inside
def test_task_space_force_closed_loop_along_the_normal_on_ur5(ur5, depth):
    """Explicit law on all joints: the normal obeys (eqs. 16-18 along n)
    delta'' = -(lam s + gamma (f_c - f_d) + mu delta') - beta sign(s) / m_n."""
    model = ur5
    fid = frame_id(model.pin_model, "tool0")
    offset = np.array([0.0, 0.02, 0.05])
    q, v = model.configuration(UR5_STATE[0]), np.array(UR5_STATE[1])
    n = np.array([0.2, 0.1, 1.0]) / np.linalg.norm([0.2, 0.1, 1.0])
    p = world_point(model, fid, offset, q)
    p0 = p + depth * n
    mu, lam, beta, gamma, fd, k = 2.0, 10.0, 1.5, 1.0, 5.0, 500.0
    law = TaskSpaceForce(model, frame="tool0", plane_point=p0, normal=n, k=k,
                         f_desired=fd, mu=mu, lam=lam, beta=beta, gamma=gamma, offset=offset)
    res = simulate(Plant(model, CoulombFriction(0.0, 0.0)), law, q, v, 1e-3, dt=1e-3)
    # references: finite-difference Jacobian and Jdot v, Pinocchio's M (CRBA); the
    # contact's force k max(0, delta) acts as J_p^T n f (eq. 16)
    Jp = fd_jacobian(model, fid, offset, q)
    Jd = -(n @ Jp)
    fc = k * max(0.0, depth)
    a = model.forward_dynamics(q, v, res.tau[0] - Jd * fc)
    rate = float(Jd @ v)
    acc = float(Jd @ a - n @ second_difference_bias(model, fid, offset, q, v))
    s = mu * depth + rate  # eq. (17) at the first sample, the integral starting at 0
    inv_m = float(Jd @ np.linalg.solve(model.mass_matrix(q), Jd))
    expected = -(lam * s + gamma * (fc - fd) + mu * rate) - beta * math.copysign(1, s) * inv_m
    assert res.logs["s_normal"][0, 0] == pytest.approx(s, rel=1e-7)
    assert acc == pytest.approx(expected, rel=1e-5, abs=1e-5)


@pytest.mark.parametrize("depth", [-0.02, 0.002])  # out of contact, 2 mm inside
def test_hybrid_closed_loop_in_task_coordinates_on_ur5(ur5, depth):
    """Explicit hybrid law (orientation "none"): xddot = xddot_ref + u,
    each block's switching as its own acceleration, u = (-beta_f xi_f / m_f,
    -M_m^-1 B xi_m) with m_f^-1 = (J M^-1 J^T)_ff, M_m^-1 = (J M^-1 J^T)_mm (module
    docstring of controllers.task); the null-space part of the acceleration is the
    posture's, (I - J+ J) a = (I - J+ J) a_0 with J+ the minimum-norm right inverse."""
    model = ur5
    fid = frame_id(model.pin_model, "tool0")
    q, v = model.configuration(UR5_STATE[0]), np.array(UR5_STATE[1])
    p = world_point(model, fid, np.zeros(3), q)
    plane = ContactPlane(p + depth * UP, UP)
    path = TaskPath.circle(plane, plane.point + np.array([0.01, 0.03, 0.0]), 0.05, 0.8, phase=0.3)
    mu, lam, beta = np.array([10.0, 7.0]), np.array([20.0, 15.0]), np.array([3.0, 2.0])
    fmu, flam, fbeta, fgamma, fd, kd, k = 100.0, 20.0, 5.0, 1.0, 10.0, 10.0, 5000.0
    law = HybridForceMotion(model, frame="tool0", plane_point=plane.point, normal=UP,
                            k=k, f_desired=fd, path=path, mu=mu, lam=lam, beta=beta,
                            force_mu=fmu, force_lam=flam, force_beta=fbeta,
                            force_gamma=fgamma, orientation="none", null_kd=kd)
    res = simulate(Plant(model, CoulombFriction(0.0, 0.0)), law, q, v, 1e-3, dt=1e-3)
    # references: finite differences for Jp and Jdot v, Pinocchio's M, the path itself;
    # the contact's force k max(0, delta) acts as J_p^T n f
    Jp = fd_jacobian(model, fid, np.zeros(3), q)
    fc = k * max(0.0, depth)
    a = model.forward_dynamics(q, v, res.tau[0] + (UP @ Jp) * fc)
    pdd = Jp @ a + second_difference_bias(model, fid, np.zeros(3), q, v)
    T2 = plane.tangents
    J = np.vstack([-(UP @ Jp)[None, :], T2 @ Jp])
    xd, vd, ad = path(0.0)
    rate = float(-(UP @ Jp) @ v)
    e, de = T2 @ (p - xd), T2 @ (Jp @ v - vd)
    s_f, s_m = fmu * depth + rate, mu * e + de
    x_ref = np.concatenate(([-(flam * s_f + fgamma * (fc - fd) + fmu * rate)],
                            T2 @ ad - mu * de - lam * s_m))
    xi_f, xi_m = math.copysign(1, s_f), s_m / np.linalg.norm(s_m)  # sign, unit vector
    Minv = np.linalg.inv(model.mass_matrix(q))
    Linv = J @ Minv @ J.T
    u = np.concatenate(([-fbeta * xi_f * Linv[0, 0]], -Linv[1:, 1:] @ (beta * xi_m)))
    expected = x_ref + u
    actual = np.concatenate(([-(UP @ pdd)], T2 @ pdd))
    assert np.allclose(res.logs["s_task"][0], np.concatenate(([s_f], s_m)), rtol=1e-6)
    assert np.allclose(res.logs["xi_task"][0], np.concatenate(([xi_f], xi_m)), rtol=1e-6)
    assert np.allclose(actual, expected, rtol=1e-5, atol=1e-5 * np.abs(expected).max())
    Jpinv = np.linalg.pinv(J)  # the minimum-norm right inverse of the docstring
    N = np.eye(6) - Jpinv @ J
    assert np.allclose(N @ a, N @ (-kd * v), rtol=1e-5, atol=1e-5)


# ---------------------------------------------------------------------- 6. hybrid law
def press_setup(model, frame, positions, discretization="implicit"):
    q0 = model.configuration(positions)
    fid = frame_id(model.pin_model, frame)
    p = world_point(model, fid, np.zeros(3), q0)
    p0 = p - 0.01 * UP  # 1 cm below the tool
    plane = ContactPlane(p0, UP)
    k = 5000.0
    plant = Plant(model, CoulombFriction(0.0, 0.0), [FrameContact(frame, k, p0, UP)])
    path = TaskPath.circle(plane, plane.point - 0.05 * plane.tangents[0], 0.05, 0.5)
    law = HybridForceMotion(model, frame=frame, plane_point=p0, normal=UP, k=k,
                            f_desired=10.0, path=path, mu=10.0, lam=20.0, beta=20.0,
                            force_mu=100.0, force_lam=20.0, force_beta=5.0, force_gamma=1.0,
                            s0=0.0, discretization=discretization)
    return plant, law, q0, plane


UR5_Q0 = [0.3, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0]
PANDA_Q0 = [0, -0.4, 0, -2.2, 0, 1.8, 0.785, 0.02, 0.02]


@pytest.fixture(scope="module")
def ur5_press(ur5):
    plant, law, q0, plane = press_setup(ur5, "tool0", UR5_Q0)
    res = simulate(plant, law, q0, np.zeros(6), 1.5, dt=1e-3, control_period=1e-3)
    return plant, law, q0, plane, res


def test_hybrid_ur5_presses_and_draws(ur5_press):
    _, law, _, plane, res = ur5_press
    assert res.success
    f = res.contact_force[:, 0]
    assert f.max() > 0.0
    t_contact = res.t[np.argmax(f > 0.0)]
    assert 0.0 < t_contact < 0.5
    assert np.all(f[res.t > t_contact + 0.3] > 0.0)  # no contact loss once settled
    # reference: the targets of the issue, f_d = 10 N within 0.05 N, path error < 1e-4 m
    assert abs(f[-1] - 10.0) < 0.05
    e = (res.logs["x"] - res.logs["x_des"]) @ plane.tangents.T
    assert np.linalg.norm(e[-1]) < 1e-4
    # the desired path is the circle of the setup: radius 0.05 about its centre
    centre = plane.point - 0.05 * plane.tangents[0]
    assert np.allclose(np.linalg.norm(res.logs["x_des"] - centre, axis=1), 0.05, atol=1e-12)
    # the logged point is the tool's, by Pinocchio (reference)
    fid = frame_id(law.model.pin_model, "tool0")
    assert np.allclose(res.logs["x"][-1], world_point(law.model, fid, np.zeros(3),
                                                      res.q[-1]), atol=1e-12)
    # the logs have the declared shapes, one row per sample
    for name, shape in law.log_shapes.items():
        assert res.logs[name].shape == (len(res.t), *shape), name
    assert law.log_shapes["s_task"] == (6,)  # normal, 2 tangents, 3 rotations
    assert np.all(res.logs["f_des"] == 10.0)


def test_hybrid_runs_are_deterministic_and_the_law_keeps_no_state(ur5, ur5_press):
    plant, law, q0, _, first = ur5_press
    again = simulate(plant, law, q0, np.zeros(6), 1.5, dt=1e-3, control_period=1e-3)
    plant2, law2, q02, _ = press_setup(ur5, "tool0", UR5_Q0)
    fresh = simulate(plant2, law2, q02, np.zeros(6), 1.5, dt=1e-3, control_period=1e-3)
    for other in (again, fresh):
        assert sorted(other.arrays) == sorted(first.arrays)
        for name, arr in first.arrays.items():
            assert np.array_equal(other.arrays[name], arr), name  # bit-identical


def panda_run(panda):
    plant, law, q0, plane = press_setup(panda, "panda_hand_tcp", PANDA_Q0)
    res = simulate(plant, law, q0, np.zeros(9), 1.5, dt=1e-3, control_period=1e-3)
    return res, plane


@pytest.fixture(scope="module")
def panda_press(panda):
    return panda_run(panda)


def test_hybrid_panda_presses_and_draws(panda, panda_press):
    res, plane = panda_press
    assert res.success
    f = res.contact_force[:, 0]
    assert abs(f[-1] - 10.0) < 0.05  # the targets (reference)
    e = (res.logs["x"] - res.logs["x_des"]) @ plane.tangents.T
    assert np.linalg.norm(e[-1]) < 1e-4
    pos = np.array([panda.joint_positions(q) for q in res.q])
    # the arm's seven joints stay near the start (the circle is 5 cm) and slow down
    assert np.abs(pos[:, :7] - pos[0, :7]).max() < 0.3
    assert np.all(np.isfinite(res.v)) and np.abs(res.v[:, :7]).max() < 1.0


def test_hybrid_panda_null_space_holds_the_fingers(panda, panda_press):
    res, _ = panda_press
    pos = np.array([panda.joint_positions(q) for q in res.q])
    lo, hi = panda.position_limits
    fingers = [7, 8]  # reference: their columns of the tool's Jacobian are zero
    J = fd_jacobian(panda, frame_id(panda.pin_model, "panda_hand_tcp"), np.zeros(3),
                    res.q[0])
    assert np.abs(J[:, fingers]).max() < 1e-9
    assert np.all(pos[:, fingers] >= lo[fingers]) and np.all(pos[:, fingers] <= hi[fingers])
    assert np.abs(pos[:, fingers] - pos[0, fingers]).max() < 5e-3


# ---------------------------------------------------------------------- 7. singularities
def test_stretched_ur5_raises_task_singularity(ur5):
    stretched = UR5_Q0.copy()
    stretched[2] = 0.0  # elbow_joint = 0: the arm is straight
    plant, law, q0, _ = press_setup(ur5, "tool0", stretched)
    with pytest.raises(TaskSingularityError) as err:
        simulate(plant, law, q0, np.zeros(6), 0.01, dt=1e-3)
    msg = str(err.value)
    assert "'tool0'" in msg and "t=" in msg


def test_task_space_force_on_joints_that_cannot_push_along_the_normal(scara):
    q = np.array([0.1, 0.7, 0.0, 0.4])
    z0 = scara_tool([0, 0, 0, 0.5])[2]
    law = TaskSpaceForce(scara, frame="link3", plane_point=[0, 0, z0], normal=UP, k=500.0,
                         f_desired=5.0, mu=2.0, lam=10.0, beta=1.0, gamma=1.0,
                         joints=["q1"])
    with pytest.raises(TaskSingularityError, match=r"'link3'.*t=.*\['q1'\]"):
        simulate(Plant(scara), law, q, np.zeros(4), 0.01, dt=1e-3)


def test_path_through_a_singularity_is_named(scara):
    q0 = scara.configuration([0.0, 0.8, 0.0, 0.5])
    p0 = scara_tool(q0) - 0.005 * UP
    plane = ContactPlane(p0, UP)
    end = p0 / np.linalg.norm(p0[:2]) * 0.7  # beyond the reach l1 + l2 = 0.594 m
    end[2] = p0[2]
    path = TaskPath.line(plane, p0, end, 1.0)
    law = HybridForceMotion(scara, frame="link3", plane_point=p0, normal=UP, k=500.0,
                            f_desired=5.0, path=path, mu=10.0, lam=20.0, beta=1.0,
                            force_mu=2.0, force_lam=10.0, force_beta=1.0, force_gamma=1.0,
                            s0=0.0, orientation="normal", discretization="implicit")
    plant = Plant(scara, CoulombFriction(0.0, 0.0), [FrameContact("link3", 500.0, p0, UP)])
    with pytest.raises(TaskSingularityError, match=r"'link3'.*t=0\.[3-9]"):
        simulate(plant, law, q0, np.zeros(4), 1.5, dt=1e-3)


# ---------------------------------------------------------------------- 8. bad inputs
def hybrid_args(**changes):
    plane = ContactPlane([0.4, 0.1, 0.3], UP)
    args = dict(frame="tool0", plane_point=plane.point, normal=UP, k=5000.0, f_desired=10.0,
                path=TaskPath.fixed(plane, plane.point), mu=10.0, lam=20.0, beta=20.0,
                force_mu=100.0, force_lam=20.0, force_beta=5.0, force_gamma=1.0)
    args.update(changes)
    return args


@pytest.mark.parametrize(("changes", "pattern"), [
    (dict(frame="tool9"), r"'tool9'.*frames are.*tool0"),
    (dict(normal=[0.0, 0.0, 0.0]), "normal"),
    (dict(normal=[0.0, math.nan, 1.0]), "normal"),
    (dict(orientation="bogus"), r"orientation='bogus'.*full"),
    (dict(normal=[0.0, 1.0, 1.0]), "path"),
])
def test_hybrid_bad_inputs(ur5, changes, pattern):
    with pytest.raises(ModelError, match=pattern):
        HybridForceMotion(ur5, **hybrid_args(**changes))


def test_hybrid_path_in_another_plane_refused(ur5):
    tilted = ContactPlane([0.4, 0.1, 0.3], [0.0, 0.1, 1.0])
    with pytest.raises(ModelError, match="path"):
        HybridForceMotion(ur5, **hybrid_args(path=TaskPath.fixed(tilted, tilted.point)))
    with pytest.raises(ModelError, match="path"):
        HybridForceMotion(ur5, **hybrid_args(path="circle"))


def test_hybrid_too_many_task_coordinates(two):
    with pytest.raises(ModelError, match=r"6 task coordinates.*2 joints"):
        HybridForceMotion(two, **hybrid_args(frame="tip", orientation="full"))
    with pytest.raises(ModelError, match=r"3 task coordinates.*2 joints"):
        HybridForceMotion(two, **hybrid_args(frame="tip", orientation="none"))


@pytest.mark.parametrize(("changes", "pattern"), [
    (dict(frame="tool9"), r"'tool9'.*frames are.*link3"),
    (dict(normal=[0.0, 0.0, 0.0]), "normal"),
    (dict(normal=[math.inf, 0.0, 0.0]), "normal"),
    (dict(joints=["q7"]), "q7"),
])
def test_task_space_force_bad_inputs(scara, changes, pattern):
    args = dict(frame="link3", plane_point=[0, 0, 0.15], normal=UP, k=500.0, f_desired=5.0,
                mu=2.0, lam=10.0, beta=1.0, gamma=1.0)
    args.update(changes)
    with pytest.raises(ModelError, match=pattern):
        TaskSpaceForce(scara, **args)


def test_frame_contact_bad_parameters():
    with pytest.raises(ModelError, match="k="):
        FrameContact("link3", 0.0, [0, 0, 0], UP)
    with pytest.raises(ModelError, match="damping"):
        FrameContact("link3", 10.0, [0, 0, 0], UP, damping=-1.0)
    with pytest.raises(ModelError, match="offset"):
        FrameContact("link3", 10.0, [0, 0, 0], UP, offset=[0.0, 1.0])
