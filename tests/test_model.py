r"""RobotModel against the hand-derived dynamics of the SCARA.

Derivation (the URDF in ``urdf/scara.urdf``; all joint axes parallel to z)
--------------------------------------------------------------------------
Joints q1, q2, q3 turn about +z, d1 slides along -z.  Link 1 (mass m1, inertia I1 about
its COM's z axis) has its COM at distance c1 from the q1 axis; link 2 (m2, I2) at c2 from
the q2 axis; l1 = a1 and l2 = a2 are the distances q1->q2 and q2->q3.  The body behind q3
is massless; the body behind d1 (mass m3, inertia I3 about the tool axis) has its COM on
the tool axis.  With th = q2, the planar COM positions are

    p1 = c1 (cos q1, sin q1)
    p2 = a1 (cos q1, sin q1) + c2 (cos(q1+q2), sin(q1+q2))
    p3 = a1 (cos q1, sin q1) + a2 (cos(q1+q2), sin(q1+q2))     (on the tool axis)

and the body angles are q1, q1+q2, q1+q2+q3; the tool body also moves by -d1 along z.
The kinetic energy T = 1/2 qdot^T M qdot gives

    M11 = I1 + m1 c1^2 + I2 + m2 (a1^2 + c2^2 + 2 a1 c2 cos th)
          + I3 + m3 (a1^2 + a2^2 + 2 a1 a2 cos th)
    M12 = I2 + m2 (c2^2 + a1 c2 cos th) + I3 + m3 (a2^2 + a1 a2 cos th)
    M22 = I2 + m2 c2^2 + I3 + m3 a2^2
    M13 = M23 = M33 = I3,   M44 = m3,   M14 = M24 = M34 = 0.

Only M11 and M12 depend on q (on q2 alone): dM11/dq2 = -2h, dM12/dq2 = -h with
h = (m2 a1 c2 + m3 a1 a2) sin th.  The Christoffel symbols
c_ijk = 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) then give C_ij = sum_k c_ijk qdot_k:

    C = [[-h qd2, -h (qd1 + qd2), 0, 0],
         [ h qd1,  0,             0, 0],
         [ 0,      0,             0, 0],
         [ 0,      0,             0, 0]]

so C qdot = (-h qd2 (2 qd1 + qd2), h qd1^2, 0, 0).  The potential energy is
V = -m3 g d1 + const (the tool descends as d1 grows), hence g(q) = dV/dq = (0, 0, 0, -m3 g):
gravity acts on d1 alone, as in eq. (2) of the paper ("- m3 g").
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scara_pin import (
    STANDARD_GRAVITY,
    ModelError,
    OverrideError,
    RobotModel,
    ShapeError,
    URDFError,
    scara_urdf_path,
)

# Table I of the paper (masses kg, lengths m, inertias kg m^2); COMs at mid-length
# (DESIGN.md, "Modelling choices").
TABLE_I = dict(
    m1=0.38, m2=0.34, m3=0.25, a1=0.297, a2=0.297, c1=0.297 / 2, c2=0.297 / 2,
    I1=0.243e-3, I2=0.068e-3, I3=0.015e-3, g=9.80665,
)
RTOL = 1e-12


def closed_form(p: dict, q: np.ndarray, v: np.ndarray):
    """M, C, C qdot and g of the docstring's derivation."""
    th = q[1]
    m1, m2, m3 = p["m1"], p["m2"], p["m3"]
    a1, a2, c1, c2 = p["a1"], p["a2"], p["c1"], p["c2"]
    I1, I2, I3 = p["I1"], p["I2"], p["I3"]
    ct = math.cos(th)
    M = np.zeros((4, 4))
    M[0, 0] = (I1 + m1 * c1**2 + I2 + m2 * (a1**2 + c2**2 + 2 * a1 * c2 * ct)
               + I3 + m3 * (a1**2 + a2**2 + 2 * a1 * a2 * ct))
    M[0, 1] = M[1, 0] = I2 + m2 * (c2**2 + a1 * c2 * ct) + I3 + m3 * (a2**2 + a1 * a2 * ct)
    M[1, 1] = I2 + m2 * c2**2 + I3 + m3 * a2**2
    M[0, 2] = M[2, 0] = M[1, 2] = M[2, 1] = M[2, 2] = I3
    M[3, 3] = m3
    h = (m2 * a1 * c2 + m3 * a1 * a2) * math.sin(th)
    C = np.zeros((4, 4))
    C[0, 0] = -h * v[1]
    C[0, 1] = -h * (v[0] + v[1])
    C[1, 0] = h * v[0]
    Cv = np.array([-h * v[1] * (2 * v[0] + v[1]), h * v[0] ** 2, 0.0, 0.0])
    g = np.array([0.0, 0.0, 0.0, -m3 * p["g"]])
    return M, C, Cv, g


def assert_rel(actual, expected, scale=None, rtol=RTOL):
    """|actual - expected| <= rtol * scale elementwise, scale = max |expected| (or given)."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    s = scale if scale is not None else max(float(np.max(np.abs(expected))), 1e-300)
    err = float(np.max(np.abs(actual - expected)))
    assert err <= rtol * s, f"max abs error {err:.3e} > {rtol:.0e} * {s:.3e}"


angles = st.floats(-math.pi, math.pi, allow_nan=False)
rates = st.floats(-10.0, 10.0, allow_nan=False)
states = st.tuples(
    st.tuples(angles, angles, angles, st.floats(-0.05, 0.6)),
    st.tuples(rates, rates, rates, st.floats(-2.0, 2.0)),
)


@pytest.fixture(scope="module")
def scara() -> RobotModel:
    return RobotModel.scara()


@settings(max_examples=200, deadline=None)
@given(states)
def test_matches_closed_form(state):
    model = _SCARA
    q, v = np.array(state[0]), np.array(state[1])
    M, C, Cv, g = closed_form(TABLE_I, q, v)
    assert_rel(model.mass_matrix(q), M)
    # C and C qdot are compared relative to the scale of the Coriolis terms at this speed
    cscale = (TABLE_I["m2"] * TABLE_I["a1"] * TABLE_I["c2"]
              + TABLE_I["m3"] * TABLE_I["a1"] * TABLE_I["a2"]) * max(1.0, float(v @ v))
    assert_rel(model.coriolis_matrix(q, v), C, scale=cscale)
    assert_rel(model.coriolis(q, v), Cv, scale=cscale)
    assert_rel(model.gravity(q), g)
    assert_rel(model.nonlinear_effects(q, v), Cv + g, scale=cscale + abs(g[3]))


_SCARA = RobotModel.scara()


@settings(max_examples=50, deadline=None)
@given(
    states,
    st.fixed_dictionaries(
        dict(
            m1=st.floats(0.05, 2.0), m2=st.floats(0.05, 2.0), m3=st.floats(0.05, 2.0),
            a1=st.floats(0.1, 0.6), a2=st.floats(0.1, 0.6),
            c1=st.floats(0.0, 0.5), c2=st.floats(0.0, 0.5),
            I1=st.floats(1e-6, 1e-2), I2=st.floats(1e-6, 1e-2), I3=st.floats(1e-7, 1e-3),
        )
    ),
)
def test_overrides_change_M_as_closed_form_predicts(state, params):
    q, v = np.array(state[0]), np.array(state[1])
    overrides = {
        "link1.mass": params["m1"], "link2.mass": params["m2"], "link3.mass": params["m3"],
        "link1.com": [params["c1"], 0.0, 0.0], "link2.com": [params["c2"], 0.0, 0.0],
        "q2.origin.xyz": [params["a1"], 0.0, 0.0], "q3.origin.xyz": [params["a2"], 0.0, 0.0],
    }
    for link, key in (("link1", "I1"), ("link2", "I2"), ("link3", "I3")):
        for f in ("ixx", "iyy", "izz"):
            overrides[f"{link}.inertia.{f}"] = params[key]
    model = RobotModel.scara(overrides)
    p = {**TABLE_I, **params}
    M, _, Cv, g = closed_form(p, q, v)
    assert_rel(model.mass_matrix(q), M)
    cscale = (p["m2"] * p["a1"] * p["c2"] + p["m3"] * p["a1"] * p["a2"]) * max(1, float(v @ v))
    assert_rel(model.nonlinear_effects(q, v), Cv + g, scale=cscale + abs(g[3]))


def test_table_one_values_in_urdf(scara):
    """Every value of Table I reaches Pinocchio (k and d0 belong to the environment)."""
    inertias = scara.pin_model.inertias
    names = list(scara.pin_model.names)
    body = {n: inertias[names.index(j)] for n, j in (("1", "q1"), ("2", "q2"), ("3", "d1"))}
    assert body["1"].mass == 0.38 and body["2"].mass == 0.34 and body["3"].mass == 0.25
    assert body["1"].inertia[2, 2] == 0.243e-3
    assert body["2"].inertia[2, 2] == 0.068e-3
    assert body["3"].inertia[2, 2] == 0.015e-3
    assert inertias[names.index("q3")].mass == 0.0
    placements = scara.pin_model.jointPlacements
    assert placements[names.index("q2")].translation[0] == 0.297
    assert placements[names.index("q3")].translation[0] == 0.297
    assert body["1"].lever[0] == 0.297 / 2 and body["2"].lever[0] == 0.297 / 2
    assert scara.gravity_magnitude == STANDARD_GRAVITY == 9.80665
    assert np.array_equal(scara.pin_model.gravity.linear, [0.0, 0.0, -9.80665])
    assert scara.joint_names == ("q1", "q2", "q3", "d1")


@settings(max_examples=100, deadline=None)
@given(states, st.tuples(*[st.floats(-5, 5)] * 4))
def test_structural_properties(state, tau):
    model = _SCARA
    q, v, tau = np.array(state[0]), np.array(state[1]), np.array(tau)
    M = model.mass_matrix(q)
    assert np.array_equal(M, M.T)
    assert np.linalg.eigvalsh(M)[0] > 0
    # prismatic axis decoupled: block diagonal
    assert np.all(M[3, :3] == 0.0) and np.all(M[:3, 3] == 0.0)
    # Mdot - 2C skew-symmetric; Mdot by central differences along v (O(eps^2) error)
    eps = 1e-6
    Mdot = (model.mass_matrix(model.integrate(q, v, eps))
            - model.mass_matrix(model.integrate(q, v, -eps))) / (2 * eps)
    N = Mdot - 2 * model.coriolis_matrix(q, v)
    assert np.max(np.abs(N + N.T)) <= 1e-8 * max(1.0, float(np.max(np.abs(Mdot))))
    # RNEA(q, v, ABA(q, v, tau)) = tau
    a = model.forward_dynamics(q, v, tau)
    back = model.inverse_dynamics(q, v, a)
    assert_rel(back, tau, scale=max(1.0, float(np.max(np.abs(tau)))), rtol=1e-10)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_example_robots_consistent(name):
    model = RobotModel.from_example_robot_data(name, mimic="independent")
    rng = np.random.default_rng(1)
    lo, hi = model.position_limits
    for _ in range(20):
        q = rng.uniform(np.maximum(lo, -3), np.minimum(hi, 3))
        v = rng.normal(size=model.nv)
        tau = rng.normal(size=model.nv)
        M = model.mass_matrix(q)
        assert np.array_equal(M, M.T)
        assert np.linalg.eigvalsh(M)[0] > 0
        a = model.forward_dynamics(q, v, tau)
        assert_rel(model.inverse_dynamics(q, v, a), tau, scale=1.0, rtol=1e-9)
        assert_rel(model.nonlinear_effects(q, v), model.coriolis(q, v) + model.gravity(q),
                   scale=1.0)
        assert_rel(model.coriolis_matrix(q, v) @ v, model.coriolis(q, v), scale=1.0)
        eps = 1e-6
        Mdot = (model.mass_matrix(model.integrate(q, v, eps))
                - model.mass_matrix(model.integrate(q, v, -eps))) / (2 * eps)
        N = Mdot - 2 * model.coriolis_matrix(q, v)
        assert np.max(np.abs(N + N.T)) <= 1e-6
    assert model.package_dirs, "mesh package directory must be known for replay"


def test_to_urdf_is_what_was_used():
    model = RobotModel.scara({"link1.mass": 0.5})
    again = RobotModel.from_urdf(model.to_urdf())
    q = np.array([0.1, 0.2, 0.3, 0.1])
    assert np.array_equal(again.mass_matrix(q), model.mass_matrix(q))
    assert "0.5" in model.to_urdf()


def test_from_urdf_string_equals_file():
    text = scara_urdf_path().read_text()
    q = np.array([0.3, -0.2, 0.1, 0.2])
    assert np.array_equal(RobotModel.from_urdf(text).mass_matrix(q),
                          RobotModel.scara().mass_matrix(q))


def test_joint_index_and_limits(scara):
    assert [scara.joint_index(n) for n in scara.joint_names] == [0, 1, 2, 3]
    lo, hi = scara.position_limits
    assert lo.shape == hi.shape == (4,) and np.all(lo < hi)
    assert scara.velocity_limits.shape == scara.effort_limits.shape == (4,)
    with pytest.raises(ModelError, match=r"no joint 'q9'.*\['q1', 'q2', 'q3', 'd1'\]"):
        scara.joint_index("q9")


def test_each_model_has_its_own_data():
    a, b = RobotModel.scara(), RobotModel.scara()
    assert a.pin_data is not b.pin_data


# ---------------------------------------------------------------- bad input
def test_missing_file(tmp_path):
    with pytest.raises(URDFError, match="does not exist"):
        RobotModel.from_urdf(tmp_path / "nope.urdf")


def test_malformed_xml():
    with pytest.raises(URDFError, match="not well-formed"):
        RobotModel.from_urdf("<robot name='x'><link name='a'></robot>")


def test_wrong_root():
    with pytest.raises(URDFError, match="expected <robot>"):
        RobotModel.from_urdf("<sdf name='x'/>")


@pytest.mark.parametrize(
    ("overrides", "pattern"),
    [
        ({"link9.mass": 1.0}, r"no link or joint named 'link9'.*links are"),
        ({"q9.origin.xyz": [0, 0, 0]}, r"no link or joint named 'q9'.*joints are"),
        ({"link1.colour": 1.0}, r"link 'link1' has no field 'colour'.*mass"),
        ({"q2.origin.xyzz": [0, 0, 0]}, r"joint 'q2' has no field 'origin.xyzz'"),
        ({"link1.com": [1.0, 2.0]}, r"'link1.com': expected 3 finite numbers"),
        ({"link1.mass": "heavy"}, r"'link1.mass': expected a number"),
        ({"link1.mass": float("nan")}, r"'link1.mass': expected a finite number"),
        ({"mass": 1.0}, r"expected '<link or joint name>.<field>'"),
        ({"q2.axis": [0, 0, 0]}, r"non-zero vector"),
    ],
)
def test_bad_overrides(overrides, pattern):
    with pytest.raises(OverrideError, match=pattern):
        RobotModel.scara(overrides)


@pytest.mark.parametrize(
    ("overrides", "pattern"),
    [
        ({"link1.mass": -0.1}, r"link 'link1': mass -0.1 is invalid"),
        ({"link1.inertia.izz": -1e-4}, r"link 'link1'.*not positive semi-definite"),
        ({"link1.inertia.izz": 1.0}, r"link 'link1'.*triangle inequality"),
        ({"link3_rot.inertia.izz": 1e-5, "link3_rot.inertia.ixx": 1e-5,
          "link3_rot.inertia.iyy": 1e-5}, r"link 'link3_rot': mass 0 with a non-zero"),
    ],
)
def test_unphysical_inertia(overrides, pattern):
    with pytest.raises(ModelError, match=pattern):
        RobotModel.scara(overrides)


def test_massless_link_allowed():
    model = RobotModel.scara()  # link3_rot is massless with zero inertia
    assert model.pin_model.inertias[3].mass == 0.0


def test_non_finite_mass_in_file():
    text = scara_urdf_path().read_text().replace('<mass value="0.38"/>', '<mass value="inf"/>')
    with pytest.raises(ModelError, match=r"link 'link1': mass inf is invalid"):
        RobotModel.from_urdf(text)


@pytest.mark.parametrize(
    ("method", "args", "pattern"),
    [
        ("mass_matrix", ([0.0] * 3,), r"q must have shape \(4,\), got \(3,\)"),
        ("nonlinear_effects", ([0.0] * 4, [0.0] * 5), r"v must have shape \(4,\), got \(5,\)"),
        ("forward_dynamics", ([0.0] * 4, [0.0] * 4, [[0.0] * 4]),
         r"tau must have shape \(4,\), got \(1, 4\)"),
        ("inverse_dynamics", ([0.0] * 4, [0.0] * 4, [0.0, 0.0, float("nan"), 0.0]),
         r"a\[2\] is nan; expected finite"),
    ],
)
def test_wrong_shapes(scara, method, args, pattern):
    with pytest.raises(ShapeError, match=pattern):
        getattr(scara, method)(*args)


def test_unknown_example_robot():
    with pytest.raises(URDFError, match=r"no robot 'r2d2'.*'panda'"):
        RobotModel.from_example_robot_data("r2d2")


def test_relative_and_wildcard_overrides():
    base = RobotModel.scara()
    heavy = RobotModel.scara({"link3.mass": "*1.3", "q2.origin.xyz": "*1.05"})
    assert heavy.pin_model.inertias[4].mass == pytest.approx(0.25 * 1.3, rel=1e-15)
    assert heavy.pin_model.jointPlacements[2].translation[0] == pytest.approx(0.297 * 1.05)
    every = base.with_overrides({"*.mass": "*1.3"})
    for a, b in zip(base.pin_model.inertias, every.pin_model.inertias, strict=True):
        assert b.mass == pytest.approx(1.3 * a.mass, rel=1e-15)
    with pytest.raises(OverrideError, match=r"'\*1,3' is not a scale"):
        RobotModel.scara({"link1.mass": "*1,3"})
    with pytest.raises(OverrideError, match=r"override '\*.colour': no field 'colour'"):
        RobotModel.scara({"*.colour": 1})


def test_base_dir_of_a_relative_urdf_path_is_absolute(tmp_path, monkeypatch):
    """Relative mesh paths are resolved against it later, from any working directory."""
    folder = tmp_path / "robot"
    folder.mkdir()
    (folder / "scara.urdf").write_bytes(scara_urdf_path().read_bytes())
    monkeypatch.chdir(tmp_path)
    model = RobotModel.from_urdf("robot/scara.urdf")
    assert model.base_dir == str(folder.resolve())
