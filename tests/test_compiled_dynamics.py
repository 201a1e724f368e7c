"""The compiled dynamics agree with Pinocchio to 1e-12, and refuse what they cannot model.

Tolerance: ``|ours - pinocchio|_max <= 1e-12 * max(1, |pinocchio|_max)``. Both compute in
double precision with the same algorithms in different operation orders, so they differ by
rounding only: a few ulps of the largest terms summed, about 1e-15 of the result's
magnitude for these well-scaled robots (measured: at most a few 1e-15). 1e-12 of the
magnitude leaves three orders of margin for rounding while any modelling error (a wrong
axis, placement, lever, armature or sign) shows at the order of the magnitude itself. The
``max(1, .)`` keeps the bound meaningful when the reference is near zero (e.g. the gravity
torque of a vertical axis, zero up to the rounding of the other terms).

The reference has rounding errors too: Pinocchio's ``computeMinverse`` was measured off
``inv(M)`` by about cond(M) * eps of its magnitude (5e-13 at cond(M) = 2e3 on one random
9-joint tree, where ours agreed with ``inv(M)`` to 1e-15). The random trees below are
drawn with physical masses and inertias (cond(M) up to a few 1e3 in a scan of 1,500 of
them: worst error 1.8e-13 of the magnitude), not made ill-conditioned on purpose.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from benchmarks import dynamics_variants as dv
from scara_pin import RobotModel
from scara_pin.engines import compiled_model as cmodel
from scara_pin.engines import dynamics as cd
from scara_pin.errors import ModelError, ShapeError

RTOL = 1e-12


def assert_close(ours: np.ndarray, ref: np.ndarray, what: str = "") -> None:
    ref = np.asarray(ref, dtype=float)
    assert ours.shape == ref.shape, what
    scale = max(1.0, float(np.abs(ref).max(initial=0.0)))
    err = float(np.abs(ours - ref).max(initial=0.0))
    assert err <= RTOL * scale, f"{what}: max error {err:.3e} > {RTOL:g} * {scale:.3e}"


def sym(upper: np.ndarray) -> np.ndarray:
    """Pinocchio may fill the upper triangle only: mirror it."""
    upper = np.array(upper)
    return np.triu(upper) + np.triu(upper, 1).T


def compare_all(model: pin.Model, cm: cmodel.CompiledModel, q, v, a, tau) -> None:
    """Every compiled quantity against Pinocchio at one state."""
    data = model.createData()
    assert_close(cd.rnea(cm, q, v, a), pin.rnea(model, data, q, v, a), "rnea")
    assert_close(cd.nonlinear_effects(cm, q, v), pin.nonLinearEffects(model, data, q, v),
                 "nonlinear effects")
    assert_close(cd.gravity(cm, q), pin.computeGeneralizedGravity(model, data, q), "gravity")
    M = cd.crba(cm, q)
    assert_close(M, sym(pin.crba(model, data, q)), "crba")
    np.testing.assert_array_equal(M, M.T)
    ref_a = pin.aba(model, data, q, v, tau)
    assert_close(dv.aba(cm, q, v, tau), ref_a, "aba")
    ws = np.full(cm.workspace().shape, np.nan)  # a dirty workspace must not matter
    for kernel in (dv.aba_articulated_into, dv.aba_crba_into):
        out = np.full(cm.nv, np.nan)
        kernel(*cm.arrays, q, v, tau, out, ws)
        assert_close(out, ref_a, kernel.__name__)
    Minv = dv.minverse(cm, q)
    ref_minv = sym(pin.computeMinverse(model, data, q))
    assert_close(Minv, ref_minv, "minverse")
    np.testing.assert_array_equal(Minv, Minv.T)
    for kernel in (dv.minverse_ltl_into, dv.minverse_articulated_into):
        out = np.full((cm.nv, cm.nv), np.nan)
        kernel(*cm.arrays, q, out, ws)
        assert_close(out, ref_minv, kernel.__name__)


# ------------------------------------------------------------------- the three robots
@pytest.fixture(scope="module", params=["scara", "ur5", "panda"])
def robot(request):
    if request.param == "scara":
        model = RobotModel.scara().pin_model
    else:
        model = RobotModel.from_example_robot_data(request.param, mimic="independent").pin_model
    return request.param, model


def _random_state(rng, model):
    q = pin.randomConfiguration(model)
    # randomConfiguration is bounded by the joint limits: also states beyond them
    q = np.where(rng.random(model.nq) < 0.3, rng.uniform(-4, 4, model.nq), q)
    v = rng.normal(0, 3, model.nv)
    a = rng.normal(0, 10, model.nv)
    tau = rng.normal(0, 20, model.nv)
    return q, v, a, tau


@pytest.mark.parametrize("armature", [False, True])
def test_robots_match_pinocchio(robot, armature):
    _, model = robot
    model = model.copy()
    rng = np.random.default_rng(14)
    if armature:
        model.armature[:] = rng.uniform(0.0, 0.5, model.nv)
    cm = cmodel.compile_model(model)
    assert cmodel.unsupported_reason(model) is None
    pin.seed(14)
    for _ in range(25):
        compare_all(model, cm, *_random_state(rng, model))


@pytest.mark.parametrize("name", ["scara", "ur5", "panda"])
@settings(max_examples=25, deadline=None)
@given(data=st.data())
def test_robots_hypothesis_states(name, data):
    model = _ROBOTS[name]
    cm = _COMPILED[name]
    n = model.nv
    q = data.draw(hnp.arrays(float, n, elements=st.floats(-4.0, 4.0)), label="q")
    v = data.draw(hnp.arrays(float, n, elements=st.floats(-20.0, 20.0)), label="v")
    a = data.draw(hnp.arrays(float, n, elements=st.floats(-100.0, 100.0)), label="a")
    tau = data.draw(hnp.arrays(float, n, elements=st.floats(-100.0, 100.0)), label="tau")
    compare_all(model, cm, q, v, a, tau)


_ROBOTS = {
    "scara": RobotModel.scara().pin_model,
    "ur5": RobotModel.from_example_robot_data("ur5").pin_model,
    "panda": RobotModel.from_example_robot_data("panda", mimic="independent").pin_model,
}
_COMPILED = {k: cmodel.compile_model(m) for k, m in _ROBOTS.items()}


def test_compiled_model_reads_the_pinocchio_model():
    model = _ROBOTS["scara"]
    cm = _COMPILED["scara"]
    assert cm.nv == model.nv == cm.njoints - 1
    assert cm.joint_names == tuple(model.names)
    assert cm.joint_kinds[1:] == tuple(model.joints[i].shortname()
                                       for i in range(1, model.njoints))
    np.testing.assert_array_equal(cm.parents, list(model.parents))
    np.testing.assert_array_equal(cm.gravity[:3], model.gravity.linear)
    for i in range(1, model.njoints):
        np.testing.assert_array_equal(cm.placement_rotations[i],
                                      model.jointPlacements[i].rotation)
        np.testing.assert_array_equal(cm.placement_translations[i],
                                      model.jointPlacements[i].translation)
        assert cm.masses[i] == model.inertias[i].mass
        np.testing.assert_array_equal(cm.coms[i], model.inertias[i].lever)
        np.testing.assert_array_equal(cm.inertias[i], model.inertias[i].inertia)
    # d1 is a PrismaticUnaligned joint: its own axis is read
    d1 = model.getJointId("d1")
    assert cm.kinds[d1] == cmodel.PRISMATIC
    np.testing.assert_array_equal(cm.axes[d1], model.joints[d1].extract().axis)
    with pytest.raises(ValueError):
        cm.jreal[1, 0] = 1.0  # read-only snapshot


# ------------------------------------------------------------------- random trees
_KINDS = ("RX", "RY", "RZ", "RU", "PX", "PY", "PZ", "PU")


def _rotation(rng) -> np.ndarray:
    quat = rng.standard_normal(4)
    return pin.Quaternion(*(quat / np.linalg.norm(quat))).matrix()


def _inertia(rng) -> pin.Inertia:
    mass = rng.uniform(0.1, 5.0)
    # second moments of a body along its principal axes: a valid (triangle) inertia
    s = rng.uniform(1e-3, 0.05, 3)
    principal = mass * np.array([s[1] + s[2], s[0] + s[2], s[0] + s[1]])
    R = _rotation(rng)
    return pin.Inertia(mass, rng.uniform(-0.3, 0.3, 3), R @ np.diag(principal) @ R.T)


def random_tree(rng, n: int, branched: bool) -> pin.Model:
    """A random serial (or branched) tree of supported joints built with Pinocchio's API.

    The joints are numbered depth-first, as Pinocchio's parsers number them: its crba and
    computeMinverse assume every subtree is a contiguous block of the velocity vector.
    """
    model = pin.Model()
    model.name = "random"
    path = [0]  # the universe and the ancestors of the last joint added, the last included
    for i in range(1, n + 1):
        if branched:
            path = path[: int(rng.integers(1, len(path) + 1))]
        parent = path[-1]
        path.append(i)
        kind = _KINDS[int(rng.integers(len(_KINDS)))]
        axis = rng.standard_normal(3)
        axis /= np.linalg.norm(axis)
        joint = {
            "RX": pin.JointModelRX, "RY": pin.JointModelRY, "RZ": pin.JointModelRZ,
            "PX": pin.JointModelPX, "PY": pin.JointModelPY, "PZ": pin.JointModelPZ,
        }[kind]() if kind not in ("RU", "PU") else (
            pin.JointModelRevoluteUnaligned(axis) if kind == "RU"
            else pin.JointModelPrismaticUnaligned(axis * rng.uniform(0.5, 2.0)))
        placement = pin.SE3(_rotation(rng), rng.uniform(-0.5, 0.5, 3))
        jid = model.addJoint(parent, joint, placement, f"j{i}_{kind}")
        model.appendBodyToJoint(jid, _inertia(rng), pin.SE3.Identity())
        if rng.random() < 0.3:  # a second body on the same joint, placed elsewhere
            model.appendBodyToJoint(jid, _inertia(rng), pin.SE3(_rotation(rng),
                                                                 rng.uniform(-0.3, 0.3, 3)))
    model.armature[:] = rng.uniform(0.0, 0.5, n) * (rng.random(n) < 0.7)
    gravity = np.zeros(6)
    gravity[:3] = rng.normal(0.0, 6.0, 3)
    if rng.random() < 0.3:
        gravity[3:] = rng.normal(0.0, 0.5, 3)  # Pinocchio's gravity is a full motion
    model.gravity = pin.Motion(gravity)
    return model


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 9), branched=st.booleans())
def test_random_trees_match_pinocchio(seed, n, branched):
    rng = np.random.default_rng(seed)
    model = random_tree(rng, n, branched)
    assert cmodel.unsupported_reason(model) is None
    cm = cmodel.compile_model(model)
    for _ in range(3):
        q = rng.uniform(-4.0, 4.0, n)
        compare_all(model, cm, q, rng.normal(0, 3, n), rng.normal(0, 10, n),
                    rng.normal(0, 20, n))


@pytest.mark.parametrize("seed", range(6))
def test_random_branched_trees_seeded(seed):
    rng = np.random.default_rng(1000 + seed)
    model = random_tree(rng, 9, branched=True)
    cm = cmodel.compile_model(model)
    for _ in range(5):
        compare_all(model, cm, rng.uniform(-4, 4, 9), rng.normal(0, 3, 9),
                    rng.normal(0, 10, 9), rng.normal(0, 20, 9))


def test_armature_is_in_crba_rnea_and_aba():
    """The armature really changes the answers (so the comparisons above can fail)."""
    model = _ROBOTS["ur5"].copy()
    rng = np.random.default_rng(3)
    q, v, a, tau = _random_state(rng, model)
    before = cmodel.compile_model(model)
    model.armature[:] = 0.25
    after = cmodel.compile_model(model)
    np.testing.assert_allclose(np.diag(cd.crba(after, q) - cd.crba(before, q)), 0.25,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(cd.rnea(after, q, v, a) - cd.rnea(before, q, v, a), 0.25 * a,
                               rtol=0, atol=1e-11)
    assert np.abs(dv.aba(after, q, v, tau) - dv.aba(before, q, v, tau)).max() > 1e-3


# ------------------------------------------------------------------- kernels
def test_into_kernels_match_the_wrappers_and_reuse_a_dirty_workspace():
    model = _ROBOTS["panda"]
    cm = _COMPILED["panda"]
    rng = np.random.default_rng(5)
    q, v, a, tau = _random_state(rng, model)
    ws = np.full(cm.workspace().shape, 1e300)
    assert ws.shape == cmodel.workspace_shape(cm.njoints, cm.nv)
    vec = np.full(cm.nv, np.nan)
    mat = np.full((cm.nv, cm.nv), np.nan)
    cd.rnea_into(*cm.arrays, q, v, a, vec, ws)
    np.testing.assert_array_equal(vec, cd.rnea(cm, q, v, a))
    cd.nonlinear_effects_into(*cm.arrays, q, v, vec, ws)
    np.testing.assert_array_equal(vec, cd.nonlinear_effects(cm, q, v))
    cd.gravity_into(*cm.arrays, q, vec, ws)
    np.testing.assert_array_equal(vec, cd.gravity(cm, q))
    cd.crba_into(*cm.arrays, q, mat, ws)
    np.testing.assert_array_equal(mat, cd.crba(cm, q))
    mat[:] = np.nan
    dv.minverse_into(*cm.arrays, q, mat, ws)
    np.testing.assert_array_equal(mat, dv.minverse(cm, q))
    assert dv.minverse_into is dv.minverse_ltl_into and dv.aba_into is dv.aba_articulated_into
    dv.aba_into(*cm.arrays, q, v, tau, vec, ws)
    np.testing.assert_array_equal(vec, dv.aba(cm, q, v, tau))
    # Cholesky kernels on the mass matrix
    M = cd.crba(cm, q)
    L = np.zeros_like(M)
    assert cd.cholesky_into(M, L)
    np.testing.assert_allclose(np.tril(L) @ np.tril(L).T, M, rtol=0, atol=1e-13)
    x = np.empty(cm.nv)
    cd.cholesky_solve_into(L, tau, x)
    np.testing.assert_allclose(M @ x, tau, rtol=0, atol=1e-11)
    assert not cd.cholesky_into(-M, L)
    # the tree-aware factorisation M = L^T L
    L = M.copy()
    assert dv.ltl_into(cm.jint, L)
    L = np.tril(L)
    np.testing.assert_allclose(L.T @ L, M, rtol=0, atol=1e-13)
    dv.ltl_solve_into(cm.jint, L, tau, x)
    np.testing.assert_allclose(M @ x, tau, rtol=0, atol=1e-11)
    assert not dv.ltl_into(cm.jint, -M)


@pytest.mark.parametrize("name", ["scara", "panda"])
def test_placed_kernels_are_the_full_ones_on_one_placement_pass(name):
    """crba_placed_into and rnea_placed_into on the placements of placements_into (or on
    another model's with the same joints, copied) give crba_into's and rnea_into's numbers
    bit for bit; on a branched tree too, whose mass matrix keeps zeros."""
    model = _ROBOTS[name]
    cm = _COMPILED[name]
    rng = np.random.default_rng(11)
    q, v, a, _ = _random_state(rng, model)
    M, tau = cd.crba(cm, q), cd.rnea(cm, q, v, a)
    ws = np.full(cm.workspace().shape, 1e300)
    mat, vec = np.full((cm.nv, cm.nv), np.nan), np.full(cm.nv, np.nan)
    cd.placements_into(cm.jint, cm.jreal, q, ws)
    cd.crba_placed_into(cm.jint, cm.jreal, cm.armature, mat, ws)
    cd.rnea_placed_into(*cm.arrays, v, a, vec, ws)  # after the CRBA: the placements kept
    np.testing.assert_array_equal(mat, M)
    np.testing.assert_array_equal(vec, tau)
    # another model's placements (other inertias: the same joints) serve this one
    other = pin.Model(model)
    other.inertias[2] = pin.Inertia.Random()
    other_ws = np.full(ws.shape, -7.0)
    cd.placements_into(*cmodel.compile_model(other).arrays[:2], q, other_ws)
    ws[:] = 1e300
    cd.copy_placements(other_ws, ws)
    mat[:], vec[:] = np.nan, np.nan
    cd.rnea_placed_into(*cm.arrays, v, a, vec, ws)  # before the CRBA this time
    cd.crba_placed_into(cm.jint, cm.jreal, cm.armature, mat, ws)
    np.testing.assert_array_equal(mat, M)
    np.testing.assert_array_equal(vec, tau)
    tree = random_tree(np.random.default_rng(3), 6, branched=True)
    ct = cmodel.compile_model(tree)
    qt = pin.randomConfiguration(tree)
    wt = np.full(ct.workspace().shape, 1e300)
    mt = np.full((ct.nv, ct.nv), np.nan)
    cd.placements_into(ct.jint, ct.jreal, qt, wt)
    cd.crba_placed_into(ct.jint, ct.jreal, ct.armature, mt, wt)
    np.testing.assert_array_equal(mt, cd.crba(ct, qt))
    assert (mt == 0.0).any()  # entries of joints on different branches


def test_wrappers_check_shapes():
    cm = _COMPILED["scara"]
    with pytest.raises(ShapeError, match=r"q must have shape \(4,\)"):
        cd.gravity(cm, np.zeros(3))
    with pytest.raises(ShapeError, match="tau"):
        dv.aba(cm, np.zeros(4), np.zeros(4), np.zeros((4, 1)))


# ------------------------------------------------------------------- refused models
_LINK = ('<link name="{0}"><inertial><mass value="1"/><origin xyz="0.1 0 0"/>'
         '<inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _urdf(joint_type: str, name: str) -> str:
    limit = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'
    return (
        '<robot name="tiny"><link name="base"/>' + _LINK.format("l1") + _LINK.format("l2")
        + f'<joint name="shoulder" type="revolute"><parent link="base"/><child link="l1"/>'
        f'<axis xyz="0 0 1"/>{limit}</joint>'
        f'<joint name="{name}" type="{joint_type}"><parent link="l1"/><child link="l2"/>'
        f'<origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>{limit}</joint></robot>'
    )


def test_continuous_joint_is_refused_by_name():
    model = pin.buildModelFromXML(_urdf("continuous", "wheel"))
    reason = cmodel.unsupported_reason(model)
    assert reason is not None and "'wheel'" in reason and "RUBY" in reason
    assert "continuous" in reason
    with pytest.raises(ModelError, match=r"'wheel'.*RUBY"):
        cmodel.compile_model(model)
    # the same URDF with a revolute joint is accepted
    assert cmodel.unsupported_reason(pin.buildModelFromXML(_urdf("revolute", "wheel"))) is None


def test_free_flyer_is_refused_by_name():
    model = pin.buildModelFromXML(_urdf("revolute", "elbow"), pin.JointModelFreeFlyer())
    reason = cmodel.unsupported_reason(model)
    assert reason is not None and "'root_joint'" in reason and "FreeFlyer" in reason
    with pytest.raises(ModelError, match=r"'root_joint'.*FreeFlyer"):
        cmodel.compile_model(model)


@pytest.mark.parametrize("joint", [pin.JointModelSpherical(), pin.JointModelPlanar(),
                                   pin.JointModelHZ(0.1), pin.JointModelTranslation(),
                                   pin.JointModelRUBX()])
def test_other_joint_kinds_are_refused(joint):
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "first")
    model.appendBodyToJoint(j1, pin.Inertia.Random(), pin.SE3.Identity())
    j2 = model.addJoint(j1, joint, pin.SE3.Identity(), "odd")
    model.appendBodyToJoint(j2, pin.Inertia.Random(), pin.SE3.Identity())
    reason = cmodel.unsupported_reason(model)
    assert reason is not None and "'odd'" in reason and joint.shortname() in reason
    with pytest.raises(ModelError, match="'odd'"):
        cmodel.compile_model(model)


def test_the_straight_line_kernel_gives_the_generic_kernels_numbers():
    """scara_pin.engines.straight_line: crba_nle_into traced with the SCARA's structure
    folded in gives its numbers at random states, and reads what a sweep varies (a
    link's mass and inertia, the placements' translations) at run time."""
    from scara_pin.engines.straight_line import specialised_kernel

    base = RobotModel.scara().pin_model
    cm = cmodel.compile_model(base)
    kernel, source = specialised_kernel(cm)
    heavier = pin.Model(base)
    heavier.inertias[3] = pin.Inertia(0.31, np.array([0.02, 0.01, -0.03]),
                                      np.diag([1e-3, 2e-3, 3e-3]))
    heavier.jointPlacements[2].translation = np.array([0.41, 0.0, 0.05])
    rng = np.random.default_rng(11)
    for model in (cm, cmodel.compile_model(heavier)):
        jint, jreal, grav, arm = model.arrays
        nv = len(arm)
        M1, M2, n1, n2 = (np.empty((nv, nv)), np.full((nv, nv), np.nan), np.empty(nv),
                          np.full(nv, np.nan))
        for _ in range(200):
            q, v = rng.uniform(-3.0, 3.0, nv), rng.uniform(-2.0, 2.0, nv)
            cd.crba_nle_into(jint, jreal, grav, arm, q, v, M1, n1, model.workspace())
            kernel(jreal, arm, q, v, M2, n2)
            np.testing.assert_array_equal(M2, M1)
            np.testing.assert_array_equal(n2, n1)
    # with placements=True it also leaves the joint placements the generic kernel leaves
    # in its workspace (what a controller with the plant's joints copies)
    import numba

    from scara_pin.engines.straight_line import specialised_source

    jint, jreal, grav, arm = cm.arrays
    namespace: dict = {}
    exec(specialised_source(jint, jreal, grav, len(arm), cm.workspace().shape,
                            placements=True), namespace)
    placed = numba.njit(namespace["crba_nle_spec"])
    q, v = rng.uniform(-3.0, 3.0, len(arm)), rng.uniform(-2.0, 2.0, len(arm))
    ws_generic, ws_straight = cm.workspace(), np.full(cm.workspace().shape, np.nan)
    cd.crba_nle_into(jint, jreal, grav, arm, q, v, M1, n1, ws_generic)
    placed(jreal, arm, q, v, M2, n2, ws_straight)
    cols = [*range(cmodel._W_R, cmodel._W_R + 9), *range(cmodel._W_P, cmodel._W_P + 3)]
    np.testing.assert_array_equal(ws_straight[1:, cols], ws_generic[1:, cols])
    # the structure is folded in: no branch, and no axis or placement rotation read
    assert "if " not in source and "for " not in source
    folded = [f"jreal[{i}, {k}]" for i in range(cm.njoints) for k in range(12)]
    assert not [name for name in folded if name in source]
    assert "jreal[3, 15]" in source  # link 3's mass is read
