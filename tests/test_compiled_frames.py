"""The compiled frame-point kinematics agree with :mod:`scara_pin.model.frames` to 1e-12.

Tolerance: ``|ours - reference|_max <= 1e-12 * max(1, |reference|_max)``, as in
``test_compiled_dynamics.py``: both compose the same placements in double precision in
different orders, so they differ by a few ulps of the largest terms (measured: a few
1e-16), while a wrong axis, placement, offset, sign or column shows at the order of the
magnitude itself.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from scara_pin import RobotModel
from scara_pin.engines import compiled_model as cmodel
from scara_pin.engines import frames as cf
from scara_pin.errors import ModelError, ShapeError
from scara_pin.jit import jit
from scara_pin.model import frames

RTOL = 1e-12

_ROBOTS = {
    "scara": RobotModel.scara().pin_model,
    "ur5": RobotModel.from_example_robot_data("ur5").pin_model,
    "panda": RobotModel.from_example_robot_data("panda", mimic="independent").pin_model,
}
_COMPILED = {k: cmodel.compile_model(m) for k, m in _ROBOTS.items()}

CASES = [("scara", "link3"), ("ur5", "tool0"), ("ur5", "wrist_2_link"),
         ("panda", "panda_hand_tcp"), ("panda", "panda_link4")]


def assert_close(ours: np.ndarray, ref: np.ndarray, what: str = "") -> None:
    ref = np.asarray(ref, dtype=float)
    assert ours.shape == ref.shape, what
    scale = max(1.0, float(np.abs(ref).max(initial=0.0)))
    err = float(np.abs(ours - ref).max(initial=0.0))
    assert err <= RTOL * scale, f"{what}: max error {err:.3e} > {RTOL:g} * {scale:.3e}"


def support_columns(model: pin.Model, fid: int) -> set[int]:
    """Velocity indices of the joints that move the frame (Pinocchio's supports)."""
    joint = model.frames[fid].parentJoint
    return {model.joints[j].idx_v for j in model.supports[joint] if j > 0}


def compare(model: pin.Model, cm: cmodel.CompiledModel, frame: str, offset, q) -> None:
    """The compiled point kinematics against scara_pin.model.frames at one configuration."""
    fp = cf.compile_frame_point(model, cm, frame, offset)
    fid = frames.frame_id(model, frame)
    data = model.createData()
    ref_p, ref_jp, ref_jw = frames.point_kinematics(model, data, q, fid, fp.offset)
    p, jp, jw = cf.point_kinematics(cm, fp, q)
    assert_close(p, ref_p, f"{frame} p")
    assert_close(jp, ref_jp, f"{frame} Jp")
    assert_close(jw, ref_jw, f"{frame} Jw")
    assert_close(cf.point_position(cm, fp, q),
                 frames.point_position(model, data, q, fid, fp.offset), f"{frame} position")
    off = sorted(set(range(model.nv)) - support_columns(model, fid))
    assert not jp[:, off].any() and not jw[:, off].any(), "columns off the support"


# ------------------------------------------------------------------- the three robots
@pytest.mark.parametrize(("name", "frame"), CASES)
def test_robot_frames_match_reference_seeded(name, frame):
    model, cm = _ROBOTS[name], _COMPILED[name]
    rng = np.random.default_rng(14)
    pin.seed(14)
    for _ in range(20):
        q = pin.randomConfiguration(model)
        # randomConfiguration stays within the joint limits: also beyond them
        q = np.where(rng.random(model.nq) < 0.3, rng.uniform(-4, 4, model.nq), q)
        compare(model, cm, frame, rng.normal(0.0, 0.2, 3), q)
    compare(model, cm, frame, None, pin.neutral(model))


@pytest.mark.parametrize(("name", "frame"), CASES)
@settings(max_examples=30, deadline=None)
@given(data=st.data())
def test_robot_frames_match_reference_hypothesis(name, frame, data):
    model, cm = _ROBOTS[name], _COMPILED[name]
    q = data.draw(hnp.arrays(float, model.nq, elements=st.floats(-4.0, 4.0)), label="q")
    offset = data.draw(hnp.arrays(float, 3, elements=st.floats(-1.0, 1.0)), label="offset")
    compare(model, cm, frame, offset, q)


def test_every_frame_of_the_robots():
    rng = np.random.default_rng(3)
    for name, model in _ROBOTS.items():
        q = pin.randomConfiguration(model)
        for f in model.frames:
            compare(model, _COMPILED[name], f.name, rng.normal(0.0, 0.3, 3), q)


# ----------------------------------------------------------- random trees, any axes
def _rotation(rng) -> np.ndarray:
    return pin.Quaternion(*rng.normal(size=4)).normalized().toRotationMatrix()


def random_tree(rng, n: int) -> tuple[pin.Model, list[str]]:
    """A branched tree of every supported joint kind, with frames on random joints."""
    model = pin.Model()
    kinds = ["RX", "RY", "RZ", "RU", "PX", "PY", "PZ", "PU"]
    fixed = {"RX": pin.JointModelRX, "RY": pin.JointModelRY, "RZ": pin.JointModelRZ,
             "PX": pin.JointModelPX, "PY": pin.JointModelPY, "PZ": pin.JointModelPZ}
    names = []
    for i in range(1, n + 1):
        parent = int(rng.integers(0, i))
        kind = kinds[int(rng.integers(len(kinds)))]
        if kind in fixed:
            joint = fixed[kind]()
        else:
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            joint = (pin.JointModelRevoluteUnaligned(axis) if kind == "RU"
                     else pin.JointModelPrismaticUnaligned(axis * rng.uniform(0.5, 2.0)))
        placement = pin.SE3(_rotation(rng), rng.normal(0.0, 0.3, 3))
        jid = model.addJoint(parent, joint, placement, f"j{i}_{kind}")
        model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
        name = f"f{i}"
        model.addFrame(pin.Frame(name, jid, pin.SE3(_rotation(rng), rng.normal(0.0, 0.3, 3)),
                                 pin.FrameType.OP_FRAME))
        names.append(name)
    model.addFrame(pin.Frame("base_tool", 0, pin.SE3(_rotation(rng), rng.normal(0.0, 0.3, 3)),
                             pin.FrameType.OP_FRAME))
    names.append("base_tool")
    return model, names


@pytest.mark.parametrize("seed", range(6))
def test_random_trees_match_reference(seed):
    rng = np.random.default_rng(seed)
    model, names = random_tree(rng, int(rng.integers(1, 10)))
    cm = cmodel.compile_model(model)
    for _ in range(5):
        q = rng.uniform(-4.0, 4.0, model.nq)
        for name in names:
            compare(model, cm, name, rng.normal(0.0, 0.5, 3), q)


def test_base_frame_has_zero_jacobians():
    rng = np.random.default_rng(1)
    model, _ = random_tree(rng, 3)
    cm = cmodel.compile_model(model)
    fp = cf.compile_frame_point(model, cm, "base_tool", [0.1, 0.2, 0.3])
    assert fp.parent_joint == 0 and fp.path.shape == (0,)
    p, jp, jw = cf.point_kinematics(cm, fp, rng.uniform(-1, 1, model.nq))
    M = model.frames[model.getFrameId("base_tool")].placement
    assert_close(p, M.translation + M.rotation @ [0.1, 0.2, 0.3], "base point")
    assert not jp.any() and not jw.any()


# ------------------------------------------------------------------ the container
def test_frame_point_reads_the_frame():
    model, cm = _ROBOTS["panda"], _COMPILED["panda"]
    fp = cf.compile_frame_point(model, cm, "panda_hand_tcp", (0.0, 0.0, 0.05))
    frame = model.frames[model.getFrameId("panda_hand_tcp")]
    assert fp.frame_name == "panda_hand_tcp"
    assert fp.frame_id == model.getFrameId("panda_hand_tcp")
    assert fp.parent_joint == frame.parentJoint == model.getJointId("panda_joint7")
    np.testing.assert_array_equal(fp.path, np.arange(1, 8))
    np.testing.assert_array_equal(fp.placement_rotation, frame.placement.rotation)
    np.testing.assert_array_equal(fp.placement_translation, frame.placement.translation)
    np.testing.assert_array_equal(fp.offset, [0.0, 0.0, 0.05])
    for a in (fp.path, fp.freal, fp.offset, fp.placement_rotation):
        assert not a.flags.writeable
    with pytest.raises(AttributeError):
        fp.parent_joint = 3  # type: ignore[misc]
    assert fp.workspace().shape == (7, cf.WS_COLS)


def test_unknown_frame_is_refused_naming_the_frames():
    model, cm = _ROBOTS["ur5"], _COMPILED["ur5"]
    with pytest.raises(ModelError, match=r"'tool9' is not a frame.*'tool0'"):
        cf.compile_frame_point(model, cm, "tool9", None)


def test_bad_offset_and_mismatched_model_are_refused():
    model, cm = _ROBOTS["ur5"], _COMPILED["ur5"]
    with pytest.raises(ModelError, match="offset"):
        cf.compile_frame_point(model, cm, "tool0", [0.0, 1.0])
    with pytest.raises(ModelError, match="offset"):
        cf.compile_frame_point(model, cm, "tool0", [0.0, np.nan, 1.0])
    with pytest.raises(ModelError, match="not compiled from"):
        cf.compile_frame_point(model, _COMPILED["panda"], "tool0", None)


def test_wrappers_check_shapes():
    model, cm = _ROBOTS["scara"], _COMPILED["scara"]
    fp = cf.compile_frame_point(model, cm, "link3", None)
    with pytest.raises(ShapeError, match=r"q must have shape \(4,\)"):
        cf.point_kinematics(cm, fp, np.zeros(3))
    with pytest.raises(ShapeError):
        cf.point_position(cm, fp, np.zeros(5))


# ------------------------------------------------------------------ the kernel
@jit
def _loop(jint, jreal, path, freal, qs, p, jp, jw, ws, out_p):  # pragma: no cover
    for k in range(qs.shape[0]):
        cf.point_kinematics_into(jint, jreal, path, freal, qs[k], p, jp, jw, ws)
        out_p[k, 0] = p[0] + jp[0, 0] + jw[2, 0]
        out_p[k, 1] = p[1]
        out_p[k, 2] = p[2]


def test_kernel_from_a_compiled_loop_reuses_a_dirty_workspace():
    model, cm = _ROBOTS["ur5"], _COMPILED["ur5"]
    fp = cf.compile_frame_point(model, cm, "tool0", (0.01, 0.02, 0.1))
    rng = np.random.default_rng(5)
    qs = rng.uniform(-3, 3, (50, model.nq))
    p, jp, jw = np.full(3, np.nan), np.full((3, cm.nv), np.nan), np.full((3, cm.nv), np.nan)
    ws = np.full(fp.workspace().shape, np.nan)
    out = np.empty((50, 3))
    _loop(cm.jint, cm.jreal, *fp.arrays, qs, p, jp, jw, ws, out)
    data = model.createData()
    fid = fp.frame_id
    for k in range(50):
        rp, rjp, rjw = frames.point_kinematics(model, data, qs[k], fid, fp.offset)
        assert_close(out[k], rp + np.array([rjp[0, 0] + rjw[2, 0], 0.0, 0.0]), "loop")
    assert_close(jp, rjp, "last Jp")
    assert_close(jw, rjw, "last Jw")
