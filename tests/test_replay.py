"""Tests of the meshcat replay (scara_pin.viz.replay) on synthetic results.

The results are built here (no simulation): the SCARA moving smoothly over 2 s and
pressing the surface d0 = 0.5 m around t = 1 s, and a UR5 sweeping its joints.  The
meshcat 0.3.2 calls the replay relies on are each guarded by a test below ("guard:"),
and a real headless Chromium plays the static HTML (skipped only when no ``chromium``
executable or no ``playwright`` package is found).
"""

from __future__ import annotations

import base64
import contextlib
import io
import json
import os
import re
import selectors
import shutil
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
import pytest
from meshcat.animation import Animation
from meshcat.commands import SetAnimation, SetProperty, SetTransform
from meshcat.path import Path as MPath
from meshcat.visualizer import ViewerWindow
from PIL import Image

from scara_pin import (
    MetadataError,
    Plant,
    RobotInfo,
    RobotModel,
    RunMetadata,
    ScaraPinError,
    simulate,
)
from scara_pin.app.cli import main as cli_main
from scara_pin.app.replay_run import replay_run
from scara_pin.results import SimResult
from scara_pin.viz import ReplayError, ReplayInfo, meshcat_server, replay
from scara_pin.viz.meshcat_server import MeshcatServer, MeshcatServerError
from scara_pin.viz.replay_html import (
    OVERLAY_ID,
    REPLAY_MARKER,
    TARGET_MARKER,
    is_replay_html,
    with_orbit_target,
)
from scara_pin.viz.replay_plan import (
    CAMERA_DIRECTION,
    MissingMeshWarning,
    contact_specs,
    geometry_model,
    plan_replay,
    resolved_urdf,
)
from scara_pin.viz.replay_scene import (
    ARROW_COLOR,
    CAMERA_PATH,
    ROOT,
    TINY,
    arrow_parts,
    camera_local,
    dashes,
    visual_shapes,
)

umsgpack = pytest.importorskip("umsgpack")  # ships with meshcat

# meshcat 0.3.2 imports zmq.eventloop.ioloop, which pyzmq >= 17 deprecates
pytestmark = pytest.mark.filterwarnings(
    "ignore:zmq.eventloop.ioloop is deprecated:DeprecationWarning"
)

T_END = 2.0
DT = 0.002
D0 = 0.5
K = 500.0

# -------------------------------------------------------------------------- helpers


def scara_motion(t: np.ndarray) -> np.ndarray:
    """A smooth, non-periodic SCARA motion; d1 exceeds d0 = 0.5 m around t = 1 s."""
    s = t / T_END
    return np.column_stack([
        -0.6 + 1.4 * s,
        1.2 * np.cos(np.pi * s),
        0.5 * np.sin(2.0 * np.pi * s),
        0.53 * np.sin(np.pi * s) ** 2,
    ])


def make_result(model: RobotModel, q: np.ndarray, t: np.ndarray, **kw: Any) -> SimResult:
    z = np.zeros((t.shape[0], model.nv))
    base = dict(
        t=t, q=q, v=z, tau=z, contact_force=np.zeros((t.shape[0], 0)), friction=z,
        disturbance=z, joint_names=model.joint_names,
    )
    base.update(kw)
    return SimResult(**base)


@pytest.fixture(scope="module")
def scara() -> RobotModel:
    return RobotModel.scara()


@pytest.fixture(scope="module")
def scara_result(scara: RobotModel) -> SimResult:
    t = np.arange(0.0, T_END + DT / 2, DT)
    q = scara_motion(t)
    force = K * np.clip(q[:, 3] - D0, 0.0, None)  # the spring of eq. (4)
    q_des = q + np.array([0.05, -0.05, 0.0, 0.0])
    q_des[:, 3] = np.nan  # no desired d1: the actual one is used
    return make_result(
        scara, q, t, contact_force=force[:, None], logs={"q_des": q_des},
        metadata=RunMetadata(contacts=({"joint": "d1", "k": K, "d0": D0},)),
    )


@pytest.fixture(scope="module")
def ur5() -> RobotModel:
    return RobotModel.from_example_robot_data("ur5")


@pytest.fixture(scope="module")
def ur5_result(ur5: RobotModel) -> SimResult:
    t = np.linspace(0.0, T_END, 401)
    q = ur5.neutral()[None, :] + (t / T_END)[:, None] * np.linspace(0.8, -0.8, ur5.nq)
    return make_result(ur5, q, t)


def pressing_steadily(t: np.ndarray) -> np.ndarray:
    """The SCARA lowers its tool onto the surface d0 = 0.5 m and settles at 5 N (d1 =
    0.51 m, k = 500 N/m) after an overshoot of about 37 N, while its arm moves slowly."""
    z, w = 0.55, 8.0
    wd = w * np.sqrt(1.0 - z * z)
    d1 = 0.51 * (1.0 - np.exp(-z * w * t) * (np.cos(wd * t)
                                             + z / np.sqrt(1.0 - z * z) * np.sin(wd * t)))
    s = t / T_END
    return np.column_stack([-0.6 + 0.8 * s, 1.2 - 0.4 * s, 0.3 * np.sin(np.pi * s), d1])


@pytest.fixture(scope="module")
def steady_result(scara: RobotModel) -> SimResult:
    t = np.arange(0.0, T_END + DT / 2, DT)
    q = pressing_steadily(t)
    force = K * np.clip(q[:, 3] - D0, 0.0, None)
    q_des = q + np.array([0.03, -0.03, 0.0, 0.0])
    q_des[:, 3] = 0.51
    return make_result(
        scara, q, t, contact_force=force[:, None],
        logs={"q_des": q_des, "f_des": np.full((t.shape[0], 1), 5.0)},
        metadata=RunMetadata(contacts=({"joint": "d1", "k": K, "d0": D0},), dt=DT,
                             control_period=DT, discretization="implicit"),
    )


_COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')


def embedded_commands(html: str) -> list[dict[str, Any]]:
    """The meshcat commands a static HTML page replays (msgpack, base64 in data: URLs)."""
    return [umsgpack.unpackb(base64.b64decode(b64)) for b64 in _COMMAND.findall(html)]


def external_references(html: str) -> list[str]:
    """Script/style/image sources or http(s) URLs that a self-contained page must not have."""
    bad = re.findall(r"<(?:script|link|img|iframe)\b[^>]*\b(?:src|href)\s*=[^>]*>", html, re.I)
    urls = re.findall(r"https?://[^\s\"'<>)]+", html)
    # main.min.js names the XHTML namespace, an identifier and not a request
    bad += [u for u in urls if not u.startswith("http://www.w3.org/")]
    return bad


def _proc_children(marker: bytes) -> list[tuple[int, str]]:
    """Processes whose parent is this one and whose command line contains ``marker``."""
    if not Path("/proc").is_dir():
        return []
    me, found = os.getpid(), []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
            cmd = Path(f"/proc/{entry}/cmdline").read_bytes().replace(b"\0", b" ")
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == me and marker in cmd:
            found.append((int(entry), fields[0]))
    return found


def _processes_with(marker: bytes) -> list[int]:
    if not Path("/proc").is_dir():
        return []
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            with contextlib.suppress(OSError):
                if marker in Path(f"/proc/{entry}/cmdline").read_bytes():
                    out.append(int(entry))
    return out


@pytest.fixture(autouse=True)
def no_leftover_meshcat_server():
    """Every test must leave no meshcat server process behind (not even a zombie)."""
    yield
    assert _proc_children(b"meshcat") == []


# -------------------------------------------------------------------------- the HTML file


@pytest.fixture(scope="module")
def scara_html(tmp_path_factory, scara, scara_result) -> tuple[Path, ReplayInfo, float]:
    path = tmp_path_factory.mktemp("scara") / "replay.html"
    t0 = time.perf_counter()
    info = replay(scara_result, scara, html=path)
    return path, info, time.perf_counter() - t0


def test_html_is_written_and_self_contained(scara_html):
    path, info, seconds = scara_html
    assert info.html == path and path.is_file()
    html = path.read_text(encoding="utf-8")
    assert html.lstrip().startswith("<!DOCTYPE html>")
    assert "MeshCat.Viewer" in html  # the viewer's code is inlined...
    assert len(html) > 500_000  # ... main.min.js alone is ~850 kB
    assert external_references(html) == []
    assert not list(path.parent.glob(".replay.html.*"))  # atomic write left no temp file
    assert path.stat().st_mode & 0o044  # readable by others, unlike a mkstemp file
    assert seconds < 20.0


def test_html_contains_the_animation(scara_html, scara):
    path, info, _ = scara_html
    cmds = embedded_commands(path.read_text(encoding="utf-8"))
    anims = [c for c in cmds if c["type"] == "set_animation"]
    assert len(anims) == 1
    assert anims[0]["options"] == {"play": True, "repetitions": 1}
    clips = {a["path"]: a["clip"] for a in anims[0]["animations"]}
    robot = [p for p in clips if p.startswith(ROOT + "/robot/")]
    assert len(robot) == 6  # the six visuals of urdf/scara.urdf
    n_frames = round(T_END * 30.0) + 1
    assert info.n_frames == n_frames and info.duration == pytest.approx(T_END)
    for p in robot:
        tracks = {t["name"]: t for t in clips[p]["tracks"]}
        assert set(tracks) == {".position", ".quaternion"}
        assert [k["time"] for k in tracks[".position"]["keys"]] == list(range(n_frames))
        assert clips[p]["fps"] == 30.0
    # the tool's end cap (link3_1, 0.01 m above the tip) ends where forward kinematics
    # puts it at t = 2 s
    model, data = scara.pin_model, scara.pin_model.createData()
    pin.framesForwardKinematics(model, data, scara_motion(np.array([T_END]))[0])
    tip = data.oMf[model.getFrameId("link3")].translation
    cap = next(p for p in robot if p.endswith("link3_1"))
    last = {t["name"]: t for t in clips[cap]["tracks"]}[".position"]["keys"][-1]["value"]
    np.testing.assert_allclose(last, tip + np.array([0.0, 0.0, 0.01]), atol=1e-6)
    # the force arrow's length follows the force
    force = next(p for p in clips if p.endswith("/force/shaft"))
    lengths = [k["value"][2] for k in clips[force]["tracks"][0]["keys"]]
    assert lengths[0] < 1e-5 and max(lengths) > 0.1  # no contact at t = 0, contact at 1 s


def test_html_draws_surface_arrow_and_tool_paths(scara_html):
    path, info, _ = scara_html
    cmds = embedded_commands(path.read_text(encoding="utf-8"))
    objects = {c["path"]: c["object"] for c in cmds if c["type"] == "set_object"}
    transforms = {c["path"]: np.array(c["matrix"]).reshape(4, 4).T
                  for c in cmds if c["type"] == "set_transform"}
    surface = ROOT + "/contacts/0_d1/surface"
    assert objects[surface]["geometries"][0]["type"] == "BoxGeometry"
    # horizontal plate whose upper face is 0.5 m below the tool tip at d1 = 0 (z = 0.65)
    T = transforms[surface]
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)
    depth = objects[surface]["geometries"][0]["depth"]
    assert T[2, 3] + depth / 2 == pytest.approx(0.65 - D0)
    assert info.contacts == ({"joint": "d1", "d0": D0, "k": K, "column": 0},)
    # the actual path is a solid line, the desired one dashed: segments of equal length
    # (every other arc-length step of the path), in another colour
    actual = objects[ROOT + "/tool_path/actual"]
    desired = objects[ROOT + "/tool_path/desired"]
    assert actual["object"]["type"] == "Line" and desired["object"]["type"] == "LineSegments"
    materials = (actual["materials"][0], desired["materials"][0])
    assert len({m["color"] for m in materials}) == 2
    # both drawn over the translucent plate they run through (see replay_scene.draw)
    assert all(m["depthTest"] is False and m["transparent"] is True for m in materials)
    dashes = np.frombuffer(
        desired["geometries"][0]["data"]["attributes"]["position"]["array"].data, np.float32,
    ).reshape(-1, 2, 3)
    lengths = np.linalg.norm(dashes[:, 1] - dashes[:, 0], axis=1)
    assert len(dashes) > 10 and np.ptp(lengths[:-1]) < 0.2 * lengths.max()
    arrow = [p for p in objects if "/force/" in p]
    assert len(arrow) == 2  # shaft and head


_OVERLAY_DATA = re.compile(r"var data = (\{.*?\});\n")


def test_html_is_marked_and_has_the_overlay(scara_html, scara, scara_result, tmp_path):
    path, info, _ = scara_html
    html = path.read_text(encoding="utf-8")
    assert f"<!-- {REPLAY_MARKER}:" in html[:4096] and is_replay_html(path)
    for label in ("desired tool path", "actual tool path", "contact force on the tool",
                  "contact surface"):
        assert f"</span> {label}</div>" in html
    assert f'id="{OVERLAY_ID}-time"' in html and f'id="{OVERLAY_ID}-force-0"' in html
    # the overlay's numbers are the frames' times and forces
    data = json.loads(_OVERLAY_DATA.search(html).group(1))
    plan = plan_replay(scara_result, scara, speed=1.0, fps=30.0, contacts=None,
                       tool_frame=None, arrow_length=0.3)
    assert data["fps"] == 30.0 and len(data["t"]) == info.n_frames
    np.testing.assert_allclose(data["t"], plan.frame_times, rtol=1e-8)
    np.testing.assert_allclose(data["forces"][0]["f"], plan.contacts[0].force, rtol=1e-4,
                               atol=1e-9)
    assert data["forces"][0]["fd"] == [None] * info.n_frames  # no f_des log
    assert external_references(html) == []  # still self-contained
    # what is not a replay
    mine = tmp_path / "notes.html"
    mine.write_text("<!DOCTYPE html><html><body>my notes</body></html>")
    assert not is_replay_html(mine) and not is_replay_html(tmp_path)
    assert not is_replay_html(tmp_path / "missing.html")
    # a replay written before the marker existed is still recognised (orbit-target script)
    older = tmp_path / "older.html"
    older.write_text(html.replace(f"<!-- {REPLAY_MARKER}:", "<!-- "), encoding="utf-8")
    assert is_replay_html(older)


def test_dashes_are_equal_steps_along_the_path():
    path = np.column_stack([np.linspace(0.0, 1.0, 7), np.zeros(7), np.zeros(7)])
    seg = dashes(path, 0.1).reshape(-1, 2, 3)
    np.testing.assert_allclose(seg[:, 0, 0], np.arange(0.0, 1.0, 0.2), atol=1e-12)
    np.testing.assert_allclose(seg[:, 1, 0] - seg[:, 0, 0], 0.1, atol=1e-12)
    short = dashes(path[:2] * 0.1, 0.1)  # shorter than two dashes: one dash
    np.testing.assert_allclose(short, path[:2] * 0.1)


def test_desired_path_uses_actual_q_where_q_des_is_nan(scara, scara_result):
    plan = plan_replay(scara_result, scara, speed=1.0, fps=30.0, contacts=None,
                       tool_frame=None, arrow_length=0.3)
    assert plan.tool_frame == "link3"
    model, data = scara.pin_model, scara.pin_model.createData()
    k = len(scara_result) // 2
    q = scara_result.q[k].copy()
    q[:2] += (0.05, -0.05)  # q_des; its d1 is NaN, so the actual d1 is used
    pin.framesForwardKinematics(model, data, q)
    expected = data.oMf[model.getFrameId("link3")].translation
    assert np.min(np.linalg.norm(plan.desired_path - expected, axis=1)) < 1e-9
    assert np.all(np.isfinite(plan.desired_path))


def test_arrow_follows_the_force_visibly_and_beside_the_tool(scara, scara_result):
    plan = plan_replay(scara_result, scara, speed=1.0, fps=30.0, contacts=None,
                       tool_frame=None, arrow_length=0.25)
    c = plan.contacts[0]
    head = plan.arrow_head
    lengths = []
    for f in c.arrow_lengths:
        shaft, head_pos, head_scale = arrow_parts(f, head)
        lengths.append(head_pos[2] + head_scale[0] * head)
        assert shaft[2] == pytest.approx(max(head_pos[2], TINY))
    # proportional to the force, but never shorter than the minimum while in contact
    expected = np.where(c.force > 0, np.maximum(c.force * 0.25 / c.force.max(),
                                                plan.arrow_min_length), 0.0)
    np.testing.assert_allclose(lengths, expected, atol=2e-6)
    np.testing.assert_allclose(c.arrow_lengths, expected, atol=1e-12)
    assert plan.arrow_min_length >= 2.0 * head  # a head and a shaft as long
    small = (c.force > 0) & (c.force * 0.25 / c.force.max() < plan.arrow_min_length)
    assert small.any()  # the run has small forces that the minimum makes visible
    # the force on the tool points up, against d1 (axis -z)
    np.testing.assert_allclose(c.arrow_poses[:, :3, 2], np.tile([0, 0, 1.0], (len(c.force), 1)),
                               atol=1e-12)
    # beside the tool: clear of the tool's end cap (radius 0.02 m) and of the arrow's head
    side = c.arrow_poses[:, :3, 3] - plan.tool_positions
    np.testing.assert_allclose(side[:, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(side, axis=1), plan.arrow_offset)
    assert plan.arrow_offset > 0.02 + 2.0 * plan.arrow_radius


@pytest.mark.parametrize(("speed", "fps"), [(1.0, 30.0), (2.0, 30.0), (0.5, 10.0), (1.0, 24.2)])
def test_resampling_to_fps_at_real_time_over_speed(scara, scara_result, speed, fps):
    plan = plan_replay(scara_result, scara, speed=speed, fps=fps, contacts=[],
                       tool_frame=None, arrow_length=0.3)
    n = int(np.ceil(T_END / speed * fps - 1e-9)) + 1
    assert plan.n_frames == n
    assert plan.duration == pytest.approx((n - 1) / fps)
    assert T_END / speed <= plan.duration < T_END / speed + 1.0 / fps
    assert plan.frame_times[-1] == T_END  # the final state is shown
    np.testing.assert_allclose(np.diff(plan.frame_times[:-1]), speed / fps)
    # the resampled motion is the motion: compare a tool position with direct kinematics
    k = plan.n_frames // 3
    model, data = scara.pin_model, scara.pin_model.createData()
    pin.framesForwardKinematics(model, data, scara_motion(plan.frame_times[k : k + 1])[0])
    np.testing.assert_allclose(plan.tool_positions[k],
                               data.oMf[model.getFrameId("link3")].translation, atol=2e-4)


def test_contacts_argument_overrides_metadata(scara, scara_result):
    plan = plan_replay(scara_result, scara, speed=1.0, fps=30.0, contacts=[],
                       tool_frame="link2", arrow_length=0.3)
    assert plan.contacts == [] and plan.tool_frame == "link2"
    deeper = {"joint": "d1", "d0": 0.55}  # a single mapping is one contact
    plan = plan_replay(scara_result, scara, speed=1.0, fps=30.0, contacts=[deeper],
                       tool_frame=None, arrow_length=0.3)
    assert plan.contacts[0].surface_pose[2, 3] == pytest.approx(0.65 - 0.55)
    assert plan.contacts[0].k is None
    assert len(contact_specs(scara_result, scara, deeper)) == 1


def test_ur5_meshes_resolved_from_package_dirs(tmp_path, ur5, ur5_result):
    t0 = time.perf_counter()
    info = replay(ur5_result, ur5, html=tmp_path / "ur5.html")
    seconds = time.perf_counter() - t0
    html = info.html.read_text(encoding="utf-8")
    assert info.tool_frame == "tool0" and info.contacts == ()
    assert external_references(html) == []
    cmds = embedded_commands(html)
    meshes = [c["object"]["geometries"][0] for c in cmds if c["type"] == "set_object"
              and c["object"]["geometries"][0]["type"] == "_meshfile"]
    assert len(meshes) == 7 and {m["format"] for m in meshes} == {"dae"}
    assert all("<COLLADA" in m["data"] for m in meshes)
    assert any(c["type"] == "set_animation" for c in cmds)
    assert seconds < 30.0


def test_relative_mesh_paths_resolved_against_base_dir(tmp_path, ur5):
    share = Path(ur5.package_dirs[0])
    stl = share / "example-robot-data/robots/ur_description/meshes/ur5/collision/base.stl"
    (tmp_path / "meshes").mkdir()
    shutil.copy(stl, tmp_path / "meshes" / "base.stl")
    urdf = tmp_path / "r.urdf"
    urdf.write_text(
        '<robot name="r"><link name="a"><visual><geometry><mesh filename="meshes/base.stl" '
        'scale="2 2 2"/></geometry></visual></link>'
        '<joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        '<link name="b"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" '
        'iyy="1" iyz="0" izz="1"/></inertial><visual><geometry><sphere radius="0.1"/>'
        "</geometry></visual></link></robot>"
    )
    model = RobotModel.from_urdf(urdf)
    t = np.linspace(0.0, 1.0, 11)
    result = make_result(model, t[:, None], t)
    plan = plan_replay(result, model, speed=1.0, fps=10.0, contacts=None,
                       tool_frame=None, arrow_length=0.3)
    assert plan.tool_frame == "b"
    (mesh, mesh_intrinsic), (sphere, _) = visual_shapes(plan)
    assert mesh.lower({})["format"] == "stl"
    np.testing.assert_allclose(np.diag(mesh_intrinsic), [2, 2, 2, 1])
    assert sphere.lower({})["type"] == "SphereGeometry"
    # without base_dir the relative path cannot be found: a warning naming the mesh and
    # why, and the robot without that visual
    bare = RobotModel(model.to_urdf())
    with pytest.warns(MissingMeshWarning, match=r"'meshes/base\.stl' of link 'a'.*relative "
                      r"and the model records no base_dir"):
        plan = plan_replay(make_result(bare, t[:, None], t), bare, speed=1.0, fps=10.0,
                           contacts=None, tool_frame=None, arrow_length=0.3)
    assert [v.name for v in plan.visuals] == ["00_b_0"]


# -------------------------------------------------------------------------- clear errors


def _plan(result: Any, model: RobotModel, **kw: Any):
    args = dict(speed=1.0, fps=30.0, contacts=None, tool_frame=None, arrow_length=0.3)
    args.update(kw)
    return plan_replay(result, model, **args)


def test_error_joint_names_mismatch(scara, scara_result, tmp_path):
    bad = make_result(scara, scara_result.q, scara_result.t,
                      joint_names=("q1", "q2", "q3", "z"))
    with pytest.raises(ReplayError, match=r"joint_names \['q1', 'q2', 'q3', 'z'\].*"
                       r"\['q1', 'q2', 'q3', 'd1'\]") as err:
        replay(bad, scara, html=tmp_path / "x.html")
    assert isinstance(err.value, ScaraPinError)
    assert not (tmp_path / "x.html").exists()


def test_error_missing_field_is_named(scara, scara_result):
    class Partial:
        t = scara_result.t
        joint_names = scara.joint_names

    with pytest.raises(ReplayError, match=r"no field 'q'"):
        _plan(Partial(), scara)
    no_force = make_result(scara, scara_result.q, scara_result.t,
                           metadata=scara_result.metadata)  # contact_force has 0 columns
    with pytest.raises(ReplayError, match=r"contact_force has shape \(1001, 0\)"):
        _plan(no_force, scara)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"contacts": [{"joint": "q9", "d0": 0.5}]}, r"joint 'q9' is not a joint"),
        ({"contacts": [{"joint": "d1"}]}, r"contacts\[0\] lacks \['d0'\]"),
        ({"contacts": [{"joint": "d1", "d0": "deep"}]}, r"d0 is 'deep'"),
        ({"tool_frame": "gripper"}, r"tool_frame 'gripper' is not a frame"),
        ({"speed": 0.0}, r"speed is 0.0; expected a positive"),
        ({"fps": float("nan")}, r"fps is nan"),
    ],
)
def test_error_bad_options(scara, scara_result, kwargs, message):
    with pytest.raises(ReplayError, match=message):
        _plan(scara_result, scara, **kwargs)


def test_error_bad_arrays(scara, scara_result):
    q = scara_result.q.copy()
    q[7, 2] = np.nan
    with pytest.raises(ReplayError, match=r"result.q\[7, 2\] is nan"):
        _plan(make_result(scara, q, scara_result.t), scara)
    with pytest.raises(ReplayError, match=r"result.q has shape \(1001, 3\)"):
        _plan(make_result(scara, q[:, :3], scara_result.t), scara)
    with pytest.raises(ReplayError, match=r"result.t decreases at sample"):
        _plan(make_result(scara, scara_result.q, scara_result.t[::-1]), scara)
    bad_des = make_result(scara, scara_result.q, scara_result.t, logs={"q_des": q[:, :2]})
    with pytest.raises(ReplayError, match=r"logs\['q_des'\] has shape"):
        _plan(bad_des, scara)


def test_error_nothing_to_do(scara, scara_result):
    with pytest.raises(ReplayError, match="nothing to do"):
        replay(scara_result, scara)


def test_single_sample_gives_a_still_scene(scara, tmp_path):
    t = np.array([0.0])
    info = replay(make_result(scara, scara_motion(t), t), scara, html=tmp_path / "s.html")
    cmds = embedded_commands(info.html.read_text(encoding="utf-8"))
    assert info.n_frames == 1 and info.duration == 0.0
    assert not any(c["type"] == "set_animation" for c in cmds)


def test_replay_takes_a_single_mapping_as_one_contact(scara, scara_result, tmp_path):
    info = replay(scara_result, scara, html=tmp_path / "c.html",
                  contacts={"joint": "d1", "d0": 0.55})  # not the metadata's d0 = 0.5
    assert info.contacts == ({"joint": "d1", "d0": 0.55, "k": None, "column": 0},)


# -------------------------------------------------------------------------- replay_run


def test_replay_run_rebuilds_the_robot_from_the_run_folder(tmp_path, scara, scara_result):
    run = tmp_path / "run"
    meta = scara_result.metadata.replace(robot=RobotInfo.from_model(scara))
    res = make_result(scara, scara_result.q, scara_result.t,
                      contact_force=scara_result.contact_force, logs=scara_result.logs,
                      metadata=meta)
    res.save(run / "result.npz")
    out = replay_run(run)
    assert out == run / "replay.html" and out.is_file()
    cmds = embedded_commands(out.read_text(encoding="utf-8"))
    assert any(c["path"].endswith("/contacts/0_d1/surface") for c in cmds)
    other = replay_run(run, html=tmp_path / "elsewhere.html")
    assert other == tmp_path / "elsewhere.html" and other.is_file()


def test_replay_run_errors(tmp_path, scara, scara_result):
    with pytest.raises(ReplayError, match="does not exist"):
        replay_run(tmp_path / "nope")
    with pytest.raises(ReplayError, match=r"has no result\.npz"):
        replay_run(tmp_path)
    scara_result.save(tmp_path / "result.npz")  # no metadata['robot']
    with pytest.raises(ReplayError, match=r"no metadata\['robot'\]"):
        replay_run(tmp_path)
    res = make_result(scara, scara_result.q, scara_result.t)
    res.save(tmp_path / "result.npz")
    raw = np.load(tmp_path / "result.npz")  # a file whose robot lacks the URDF text
    arrays = {k: raw[k] for k in raw.files}
    meta = json.loads(arrays["__metadata__"].tobytes())
    meta["metadata"]["robot"] = {"name": "scara"}
    arrays["__metadata__"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(tmp_path / "result.npz", **arrays)
    with pytest.raises(MetadataError, match=r"metadata\['robot'\]\['urdf'\] is None"):
        replay_run(tmp_path)


def binary_stl(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """A binary STL file: 80-byte header, triangle count, then normal, 3 vertices, 0."""
    tri = np.zeros(len(faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    tri["v"] = vertices[faces]
    n = np.cross(tri["v"][:, 1] - tri["v"][:, 0], tri["v"][:, 2] - tri["v"][:, 0])
    tri["n"] = n / np.linalg.norm(n, axis=1, keepdims=True)
    header = b"scara-pin test box".ljust(80, b" ")  # must not begin with 'solid'
    return header + np.uint32(len(faces)).tobytes() + tri.tobytes()


def box_stl(half: float) -> bytes:
    """A closed cube of half-side ``half`` (12 outward triangles)."""
    v = np.array([[x, y, z] for x in (-half, half) for y in (-half, half)
                  for z in (-half, half)], dtype=float)
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return binary_stl(v, faces)


PENDULUM_URDF = """<robot name="pendulum">
  <link name="base"/>
  <joint name="swing" type="revolute">
    <parent link="base"/><child link="arm"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="10" velocity="10"/>
  </joint>
  <link name="arm">
    <inertial><origin xyz="0 0 -0.3"/><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 -0.3"/>
      <geometry><mesh filename="meshes/box.stl"/></geometry></visual>
  </link>
</robot>
"""


def test_cli_replay_of_a_urdf_with_relative_mesh_paths(tmp_path, monkeypatch):
    """A run of a URDF whose mesh path is relative to the URDF's folder replays from its
    run folder alone, whatever the working directory (the mesh resolves against the
    recorded base_dir, not against the current folder or the package_dirs)."""
    robot = tmp_path / "robot"
    (robot / "meshes").mkdir(parents=True)
    (robot / "r.urdf").write_text(PENDULUM_URDF)
    mesh = box_stl(0.05)
    (robot / "meshes" / "box.stl").write_bytes(mesh)
    model = RobotModel.from_urdf(robot / "r.urdf")
    result = simulate(Plant(model), lambda t, q, v: np.zeros(model.nv), [0.5], [0.0], 0.2,
                      dt=1e-3)
    assert result.success and result.metadata.robot is not None
    assert Path(result.metadata.robot.base_dir) == robot
    run = tmp_path / "runs" / "pendulum"
    result.save(run / "result.npz")

    # elsewhere: a folder with a decoy mesh at the same relative path
    elsewhere = tmp_path / "elsewhere"
    (elsewhere / "meshes").mkdir(parents=True)
    (elsewhere / "meshes" / "box.stl").write_bytes(box_stl(0.5))
    monkeypatch.chdir(elsewhere)
    out = replay_run(run)
    assert out == run / "replay.html"
    with contextlib.redirect_stdout(io.StringIO()) as said:
        assert cli_main(["replay", str(run), "--html", "cli.html"]) == 0  # scara-pin replay
    assert "wrote cli.html" in said.getvalue()
    for page in (out, elsewhere / "cli.html"):
        cmds = embedded_commands(page.read_text(encoding="utf-8"))
        meshes = [c["object"]["geometries"][0] for c in cmds if c["type"] == "set_object"
                  and c["object"]["geometries"][0]["type"] == "_meshfile"]
        assert len(meshes) == 1 and meshes[0]["format"] == "stl"
        assert meshes[0]["data"].data == mesh  # the robot's own mesh, not the decoy
        anim = next(c for c in cmds if c["type"] == "set_animation")
        assert any(a["path"] == f"{ROOT}/robot/00_arm_0" for a in anim["animations"])


def test_resolved_urdf_joins_only_relative_mesh_paths(tmp_path):
    urdf = PENDULUM_URDF.replace(
        '<geometry><mesh filename="meshes/box.stl"/></geometry></visual>',
        '<geometry><mesh filename="meshes/box.stl"/></geometry></visual>'
        '<visual><geometry><mesh filename="package://pkg/m.dae"/></geometry></visual>'
        '<visual><geometry><mesh filename="/abs/m.obj"/></geometry></visual>'
        '<visual><geometry><mesh filename="file:///abs/m.stl"/></geometry></visual>',
    )
    model = RobotModel(urdf, base_dir=tmp_path / "robot")
    names = re.findall(r'filename="([^"]+)"', resolved_urdf(model))
    assert names == [str(tmp_path / "robot" / "meshes" / "box.stl"), "package://pkg/m.dae",
                     "/abs/m.obj", "file:///abs/m.stl"]
    assert resolved_urdf(RobotModel(urdf)) == RobotModel(urdf).to_urdf()  # no base_dir


def test_missing_meshes_are_warnings_and_the_run_still_replays(tmp_path):
    """A mesh that went missing after the run (or was never found) is a warning naming
    it and where it was looked for; the replay draws the rest of the robot."""
    robot = tmp_path / "robot"
    (robot / "meshes").mkdir(parents=True)
    urdf = PENDULUM_URDF.replace(
        '<geometry><mesh filename="meshes/box.stl"/></geometry></visual>',
        '<geometry><mesh filename="meshes/box.stl"/></geometry></visual>'
        '<visual><geometry><sphere radius="0.05"/></geometry></visual>'
        '<visual><geometry><mesh filename="package://gone/arm.dae"/></geometry></visual>',
    )
    (robot / "r.urdf").write_text(urdf)
    (robot / "meshes" / "box.stl").write_bytes(box_stl(0.05))
    model = RobotModel.from_urdf(robot / "r.urdf", package_dirs=[tmp_path / "share"])
    t = np.linspace(0.0, 0.5, 51)
    result = make_result(model, 0.3 * np.sin(t)[:, None], t,
                         metadata=RunMetadata(robot=RobotInfo.from_model(model)))
    run = tmp_path / "run"
    result.save(run / "result.npz")
    (robot / "meshes" / "box.stl").unlink()  # the mesh is gone after the run

    with pytest.warns(MissingMeshWarning) as caught:
        out = replay_run(run)
    messages = [str(w.message) for w in caught if w.category is MissingMeshWarning]
    assert len(messages) == 2
    box = robot / "meshes" / "box.stl"
    assert "mesh 'meshes/box.stl' of link 'arm'" in messages[0]
    assert f"at '{box}' (relative to base_dir '{robot}'" in messages[0]
    assert "no such file" in messages[0] and "without this visual" in messages[0]
    assert "mesh 'package://gone/arm.dae' of link 'arm'" in messages[1]
    assert f"as 'gone/arm.dae' under the package_dirs ['{tmp_path / 'share'}']" in messages[1]
    cmds = embedded_commands(out.read_text(encoding="utf-8"))
    kinds = [c["object"]["geometries"][0]["type"] for c in cmds if c["type"] == "set_object"
             and c["path"].startswith(ROOT + "/robot/")]
    assert kinds == ["SphereGeometry"]  # the sphere, and no mesh
    # the same visual geometry as Pinocchio builds without the missing visuals
    with pytest.warns(MissingMeshWarning):
        assert geometry_model(model).ngeoms == 1
    # a mesh file that exists but cannot be read is a warning too
    box.write_bytes(b"not a mesh")
    with pytest.warns(MissingMeshWarning) as caught:
        assert geometry_model(model).ngeoms == 1
    assert re.search(r"'meshes/box\.stl' .*could not be loaded \((?!no such file)",
                     str(caught[0].message))


def _saved_run(folder: Path, scara: RobotModel, scara_result: SimResult) -> Path:
    meta = scara_result.metadata.replace(robot=RobotInfo.from_model(scara))
    res = make_result(scara, scara_result.q, scara_result.t,
                      contact_force=scara_result.contact_force, logs=scara_result.logs,
                      metadata=meta)
    res.save(folder / "result.npz")
    return folder


def test_replay_run_does_not_overwrite_a_file_that_is_not_a_replay(tmp_path, scara,
                                                                    scara_result):
    run = _saved_run(tmp_path / "run", scara, scara_result)
    mine = tmp_path / "mine.html"
    mine.write_text("<!DOCTYPE html><html><body>my notes</body></html>")
    with pytest.raises(ReplayError, match=rf"'{re.escape(str(mine))}' exists and is not a "
                       r"replay written by scara-pin.*pass --force"):
        replay_run(run, html=mine)
    assert mine.read_text() == "<!DOCTYPE html><html><body>my notes</body></html>"
    (run / "replay.html").write_text("not a replay")  # the default target too
    with pytest.raises(ReplayError, match=r"replay\.html' exists and is not a replay"):
        replay_run(run)
    assert (run / "replay.html").read_text() == "not a replay"
    assert replay_run(run, html=mine, force=True) == mine and is_replay_html(mine)
    before = mine.stat().st_mtime_ns
    assert replay_run(run, html=mine) == mine  # a replay: overwritten without force
    assert mine.stat().st_mtime_ns >= before and is_replay_html(mine)
    with pytest.raises(ReplayError, match=r"is a folder"):
        replay_run(run, html=tmp_path, force=True)


# -------------------------------------------------------------------------- the server


def test_server_starts_on_localhost_and_is_terminated():
    with MeshcatServer() as server:
        assert server.running
        assert server.zmq_url.startswith("tcp://127.0.0.1:")
        assert server.web_url.startswith("http://127.0.0.1:")
        page = urllib.request.urlopen(server.web_url, timeout=10).read()
        assert b"main.min.js" in page
        port = int(server.web_url.rsplit(":", 1)[1].split("/")[0])
        if Path("/proc/net/tcp").is_file():  # listening on 127.0.0.1 only (state 0A)
            listen = [ln.split()[1] for ln in Path("/proc/net/tcp").read_text().splitlines()[1:]
                      if ln.split()[3] == "0A"]
            listen6 = []
            if Path("/proc/net/tcp6").is_file():
                listen6 = [ln.split()[1] for ln in
                           Path("/proc/net/tcp6").read_text().splitlines()[1:]
                           if ln.split()[3] == "0A"]
            ours = [a for a in listen + listen6 if int(a.split(":")[1], 16) == port]
            assert ours == [f"0100007F:{port:04X}"]
        pid = server.pid
    assert not server.running
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def test_server_that_cannot_start_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(meshcat_server, "SERVER_CODE",
                        "import sys; print('boom', file=sys.stderr); sys.exit(3)")
    with pytest.raises(MeshcatServerError, match=r"exited with code 3.*boom") as err:
        MeshcatServer().start()
    assert isinstance(err.value, ScaraPinError)


def test_server_that_hangs_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(meshcat_server, "SERVER_CODE", "import time; time.sleep(60)")
    t0 = time.perf_counter()
    with pytest.raises(MeshcatServerError, match=r"did not start within 1 s"):
        MeshcatServer(timeout=1.0).start()
    assert time.perf_counter() - t0 < 10.0


def test_server_that_stops_answering_is_a_clear_error():
    server = MeshcatServer(timeout=1.0).start()
    try:
        vis = server.visualizer()
        server.proc.kill()
        server.proc.wait(timeout=10)
        t0 = time.perf_counter()
        with pytest.raises(MeshcatServerError, match="stopped answering"), server.answering():
            vis["box"].set_object(mg.Box([0.1, 0.1, 0.1]))
        assert time.perf_counter() - t0 < 10.0
    finally:
        server.close()


def test_replay_with_failing_server(monkeypatch, scara, scara_result, tmp_path):
    """A live viewer whose server fails says so; the HTML file needs no server at all."""
    monkeypatch.setattr(meshcat_server, "SERVER_CODE", "import sys; sys.exit(4)")
    with pytest.raises(MeshcatServerError, match="exited with code 4"):
        replay(scara_result, scara, serve=True)
    info = replay(scara_result, scara, html=tmp_path / "x.html")
    assert info.html == tmp_path / "x.html" and info.server_pid is None and info.url is None
    assert is_replay_html(info.html)


def test_serve_prints_url_and_stops_on_ctrl_c(monkeypatch, capsys, scara, scara_result):
    seen = {}

    def interrupted(server):  # stands for the real wait, which returns on Ctrl-C
        seen["pid"] = server.pid
        seen["page"] = urllib.request.urlopen(server.web_url, timeout=10).read()

    monkeypatch.setattr(MeshcatServer, "wait_for_interrupt", interrupted)
    info = replay(scara_result, scara, serve=True)
    assert info.url is not None and info.url.startswith("http://127.0.0.1:")
    assert info.url in capsys.readouterr().out
    assert b"main.min.js" in seen["page"]
    with pytest.raises(ProcessLookupError):
        os.kill(seen["pid"], 0)


def test_wait_for_interrupt_returns_on_ctrl_c_and_raises_if_server_dies(monkeypatch):
    class Fake:
        calls = 0
        proc = None

        @property
        def running(self):
            Fake.calls += 1
            if Fake.calls > 2:
                raise KeyboardInterrupt
            return True

    monkeypatch.setattr(meshcat_server.time, "sleep", lambda s: None)
    MeshcatServer.wait_for_interrupt(Fake())  # returns quietly

    class Dead:
        running = False
        proc = None

    with pytest.raises(MeshcatServerError, match="exited unexpectedly"):
        MeshcatServer.wait_for_interrupt(Dead())


def _cli() -> list[str]:
    exe = Path(sys.executable).with_name("scara-pin")
    return [str(exe)] if exe.is_file() else [sys.executable, "-m", "scara_pin.app.cli"]


def _children_of(pid: int, marker: bytes) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            with contextlib.suppress(OSError):
                stat = Path(f"/proc/{entry}/stat").read_text()
                cmd = Path(f"/proc/{entry}/cmdline").read_bytes()
                if int(stat.rsplit(")", 1)[1].split()[1]) == pid and marker in cmd:
                    out.append(int(entry))
    return out


def _ended(pid: int) -> bool:
    """The process is gone, or a zombie (ended, waiting for its new parent to reap it)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return True
    return state in ("Z", "X")


def _read_line(stream, marker: str, seconds: float) -> str:
    deadline = time.monotonic() + seconds
    buf = b""
    with selectors.DefaultSelector() as sel:
        sel.register(stream, selectors.EVENT_READ)
        while marker.encode() not in buf:
            left = deadline - time.monotonic()
            if left <= 0 or not sel.select(left):
                raise AssertionError(f"no {marker!r} within {seconds} s; got {buf!r}")
            chunk = os.read(stream.fileno(), 4096)
            if not chunk:
                raise AssertionError(f"the process ended before {marker!r}; got {buf!r}")
            buf += chunk
    return buf.decode()


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to find the processes")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL],
                         ids=["SIGTERM", "SIGINT", "SIGKILL"])
def test_cli_serve_stops_its_meshcat_server_on_signals(tmp_path, scara, scara_result, sig):
    """`scara-pin replay RUN --serve` ends its meshcat server on SIGTERM as on Ctrl-C
    (exit status 0), and the server ends by itself when the command is killed."""
    run = _saved_run(tmp_path / "run", scara, scara_result)
    proc = subprocess.Popen([*_cli(), "replay", str(run), "--serve"], stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        said = _read_line(proc.stdout, "(Ctrl-C or SIGTERM to stop)", 60.0)
        url = re.search(r"http://127\.0\.0\.1:\d+/\S*", said).group(0)
        assert b"main.min.js" in urllib.request.urlopen(url, timeout=10).read()
        servers = _children_of(proc.pid, b"meshcat")
        assert len(servers) == 1, servers
        os.kill(proc.pid, sig)
        code = proc.wait(timeout=30)
        if sig == signal.SIGKILL:
            assert code == -signal.SIGKILL
            deadline = time.monotonic() + 10.0  # the server notices its parent is gone
            while not _ended(servers[0]) and time.monotonic() < deadline:
                time.sleep(0.1)
        else:
            assert code == 0, proc.stderr.read()
        assert _ended(servers[0])  # for SIGTERM and SIGINT: already when the command ends
        with pytest.raises(OSError):
            urllib.request.urlopen(url, timeout=5)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        proc.stdout.close()
        proc.stderr.close()


def test_wait_for_interrupt_returns_on_sigterm_and_restores_the_handler():
    def reached_us(signum, frame):  # what a SIGTERM the wait did not catch would do
        raise AssertionError("SIGTERM reached the handler outside wait_for_interrupt")

    original = signal.signal(signal.SIGTERM, reached_us)
    try:
        with MeshcatServer() as server:
            timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGTERM))
            timer.start()
            t0 = time.perf_counter()
            server.wait_for_interrupt()  # returns
            timer.join()
            assert time.perf_counter() - t0 < 5.0
            assert signal.getsignal(signal.SIGTERM) is reached_us  # restored
            assert server.running  # the caller's cleanup ends it: here the with block
            pid = server.pid
        assert not server.running and (_ended(pid) or not Path("/proc").is_dir())
    finally:
        signal.signal(signal.SIGTERM, original)


# -------------------------------------------------------------------------- meshcat 0.3.2 guards


def test_guard_animation_lowering():
    """Animation.at_frame(...)[path].set_transform/set_property -> three.js tracks."""

    vis = SimpleNamespace(path=MPath(("meshcat",)))  # at_frame only reads .path
    anim = Animation(default_framerate=12.5)
    for k in range(3):
        with anim.at_frame(vis, k) as frame:
            T = np.eye(4)
            T[:3, 3] = (k, 0, 0)
            frame["a"].set_transform(T)
            frame["a"]["b"].set_property("scale", "vector3", [1.0, 1.0, k + 1.0])
    lowered = {a["path"]: a["clip"] for a in anim.lower()}
    assert set(lowered) == {"/meshcat/a", "/meshcat/a/b"}
    tracks = {t["name"]: t for t in lowered["/meshcat/a"]["tracks"]}
    assert tracks[".position"]["type"] == "vector3"
    assert tracks[".quaternion"]["type"] == "quaternion"
    assert [k["time"] for k in tracks[".position"]["keys"]] == [0, 1, 2]  # frames, not s
    assert tracks[".position"]["keys"][2]["value"] == [2.0, 0.0, 0.0]
    assert tracks[".quaternion"]["keys"][0]["value"] == [0.0, 0.0, 0.0, 1.0]  # x, y, z, w
    assert lowered["/meshcat/a"]["fps"] == 12.5
    scale = lowered["/meshcat/a/b"]["tracks"][0]
    assert (scale["name"], scale["type"]) == (".scale", "vector3")


def test_guard_commands_lowering():
    """set_animation options, set_property on the camera, set_transform's matrix order."""

    cmd = SetAnimation(Animation(), play=True, repetitions=1).lower()
    assert cmd["type"] == "set_animation" and cmd["options"] == {"play": True,
                                                                 "repetitions": 1}
    prop = SetProperty("position", [1.0, 2.0, 3.0],
                       MPath(()).append(CAMERA_PATH)).lower()
    assert prop == {"type": "set_property", "path": CAMERA_PATH, "property": "position",
                    "value": [1.0, 2.0, 3.0]}
    T = np.eye(4)
    T[:3, 3] = (1, 2, 3)
    assert SetTransform(T, MPath(("a",))).lower()["matrix"][12:15] == [1, 2, 3]  # column-major


def test_guard_geometry_lowering(ur5):
    box = mg.Box([1.0, 2.0, 3.0]).lower({})
    assert (box["type"], box["width"], box["height"], box["depth"]) == ("BoxGeometry", 1, 2, 3)
    cone = mg.Cylinder(0.1, radiusTop=0.0, radiusBottom=0.02).lower({})
    assert (cone["type"], cone["radiusTop"], cone["radiusBottom"]) == ("CylinderGeometry",
                                                                       0.0, 0.02)
    assert mg.Sphere(0.5).lower({})["type"] == "SphereGeometry"
    dae = mg.MeshGeometry("<COLLADA/>", "dae").lower({})
    assert (dae["type"], dae["format"], dae["data"]) == ("_meshfile", "dae", "<COLLADA/>")
    stl = Path(ur5.package_dirs[0]) / ("example-robot-data/robots/ur_description/meshes/ur5/"
                                       "collision/base.stl")
    assert mg.StlMeshGeometry.from_file(str(stl)).lower({})["format"] == "stl"
    tri = mg.TriangularMeshGeometry(np.eye(3), [[0, 1, 2]]).lower({})
    assert tri["type"] == "BufferGeometry" and "index" in tri["data"]
    line = mg.Line(mg.PointsGeometry(np.zeros((3, 4), np.float32)),
                   mg.LineBasicMaterial(color=0x00FF00)).lower()
    assert line["object"]["type"] == "Line"
    mat = mg.MeshPhongMaterial(color=0x123456, opacity=0.5, transparent=True).lower({})
    assert (mat["color"], mat["opacity"], mat["transparent"]) == (0x123456, 0.5, True)
    # the broken constructors this module avoids (use MeshGeometry instead)
    with pytest.raises(TypeError):
        mg.DaeMeshGeometry("<COLLADA/>")


def test_guard_static_html_and_window_calls():
    """ViewerWindow(start_server=False), set_object/transform/property, set_animation,
    static_html() -- and the page layout the command decoder and the orbit script need."""
    with MeshcatServer() as server:
        vis = server.visualizer()
        assert vis.url() == server.web_url
        vis["box"].set_object(mg.Box([0.1, 0.2, 0.3]), mg.MeshPhongMaterial(color=0xFF0000))
        vis["box"].set_transform(np.eye(4))
        vis[CAMERA_PATH].set_property("position", [1.0, 2.0, 3.0])
        anim = Animation(default_framerate=10)
        for k in range(2):
            with anim.at_frame(vis, k) as frame:
                frame["box"].set_transform(np.eye(4))
        vis.set_animation(anim, play=True, repetitions=1)
        html = vis.static_html()
    assert "var viewer = new MeshCat.Viewer(" in html and "</body>" in html
    kinds = sorted(c["type"] for c in embedded_commands(html))
    assert kinds == ["set_animation", "set_object", "set_property", "set_transform"]
    with_target = with_orbit_target(html, np.array([1.0, 2.0, 3.0]))
    assert "viewer.controls.target.set(1.0, 3.0, -2.0)" in with_target
    assert with_target.index(TARGET_MARKER) < with_target.rindex("</body>")


def test_guard_visualizer_close_is_broken_and_server_close_suffices():
    """meshcat 0.3.2's Visualizer.close() calls ViewerWindow.close(), which does not exist:
    MeshcatServer.close() closes the ZeroMQ socket and ends the process instead."""

    assert not hasattr(ViewerWindow, "close")
    server = MeshcatServer().start()
    socket = server.visualizer().window.zmq_socket
    server.close()
    assert socket.closed and not server.running
    server.close()  # idempotent


# -------------------------------------------------------------------------- real browser

CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--no-first-run", "--disable-quic",
]


def _playwright_or_skip():
    if shutil.which("chromium") is None:
        pytest.skip("no 'chromium' executable on PATH (apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not importable (pip install playwright)")
    return sync_playwright


_READY = """() => window.viewer !== undefined && viewer.renderer !== undefined
    && (viewer.renderer.getContext() instanceof WebGLRenderingContext
        || viewer.renderer.getContext() instanceof WebGL2RenderingContext)"""

_MESH_COUNT = """() => { let n = 0; viewer.scene.traverse(o => { if (o.isMesh || o.isLine) n++; });
    return n; }"""

_SEEK = """async (t) => { viewer.animator.pause(); viewer.animator.seek(t);
    await new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)));
    return viewer.renderer.info.render.triangles; }"""


def _open(page, path: Path, *, animated: bool) -> None:
    page.goto(path.as_uri())
    page.wait_for_function(_READY, timeout=30_000)
    if animated:
        page.wait_for_function("() => viewer.animator.actions.length > 0", timeout=30_000)
    # the commands arrive through asynchronous fetch() calls: wait until the scene is stable
    last, stable = -1, 0
    deadline = time.monotonic() + 30.0
    while stable < 3 and time.monotonic() < deadline:
        n = page.evaluate(_MESH_COUNT)
        stable = stable + 1 if n == last else 0
        last = n
        page.wait_for_timeout(100)
    page.evaluate(_SEEK, 0.0)  # pause the autoplay and render once


def _png(page) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB"), dtype=int)


def _changed(a: np.ndarray, b: np.ndarray) -> float:
    """Fraction of pixels whose colour differs by more than 40 levels in some channel."""
    return float(np.mean(np.max(np.abs(a - b), axis=2) > 40))


def _empty_scene_html(path: Path, info: ReplayInfo) -> Path:
    with MeshcatServer() as server:
        vis = server.visualizer()
        vis[CAMERA_PATH].set_property("position", camera_local(info.camera_position))
        html = with_orbit_target(vis.static_html(), np.array(info.camera_target))
    path.write_text(html, encoding="utf-8")
    return path


def test_browser_plays_the_replay(tmp_path, scara_html, scara, scara_result, monkeypatch):
    sync_playwright = _playwright_or_skip()
    t_start = time.perf_counter()
    path, info, _ = scara_html
    empty = _empty_scene_html(tmp_path / "empty.html", info)
    profile = tmp_path / "chromium-profile"
    blocked: list[str] = []
    live: dict[str, Any] = {}

    def only_local(route):
        url = route.request.url
        if url.startswith(("file:", "data:")) or url.startswith(live.get("url", "\0")):
            route.continue_()
        else:
            blocked.append(url)
            route.abort()

    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(profile), executable_path=shutil.which("chromium"), args=CHROMIUM_ARGS,
            headless=True, viewport={"width": 800, "height": 600},
        )
        try:
            ctx.route("**/*", only_local)
            page = ctx.new_page()
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))

            _open(page, empty, animated=False)
            empty_tris = page.evaluate(_SEEK, 0.0)
            empty_png = _png(page)

            _open(page, path, animated=True)
            # guard: set_property('position') on the camera and the orbit-target script
            cam = page.evaluate("() => viewer.camera.position.toArray()")
            np.testing.assert_allclose(cam, camera_local(info.camera_position), atol=1e-6)
            target = page.evaluate("() => viewer.controls.target.toArray()")
            np.testing.assert_allclose(target, camera_local(info.camera_target), atol=1e-6)
            # guard: the animation loaded with the expected length (frames / fps)
            duration = page.evaluate("() => viewer.animator.duration")
            assert duration == pytest.approx(info.duration, rel=1e-6)
            first_tris = page.evaluate(_SEEK, 0.0)
            first = _png(page)
            assert page.evaluate("() => viewer.animator.actions[0].time") == 0.0
            page.evaluate(_SEEK, duration)
            last = _png(page)
            assert page.evaluate("() => viewer.animator.actions[0].time") == pytest.approx(
                duration)

            assert first_tris > empty_tris + 500  # the robot's triangles are drawn
            robot_vs_empty = _changed(first, empty_png)
            first_vs_last = _changed(first, last)
            assert robot_vs_empty > 0.02, robot_vs_empty
            assert first_vs_last > 0.005, first_vs_last
            assert errors == []

            # the live viewer (serve=True) delivers the same scene over its websocket
            def open_live(server):
                live["url"] = server.web_url.split("/static/")[0]
                page.goto(server.web_url)
                page.wait_for_function("() => window.viewer !== undefined", timeout=20_000)
                page.wait_for_function("() => viewer.animator.actions.length > 0",
                                       timeout=20_000)
                live["actions"] = page.evaluate("() => viewer.animator.actions.length")

            monkeypatch.setattr(MeshcatServer, "wait_for_interrupt", open_live)
            with contextlib.redirect_stdout(io.StringIO()):
                replay(scara_result, scara, serve=True)
            anim = next(c for c in embedded_commands(path.read_text()) if c["type"] ==
                        "set_animation")
            assert live["actions"] == len(anim["animations"])
        finally:
            ctx.close()
    assert blocked == []  # the static pages asked for nothing but file: and data: URLs
    deadline = time.monotonic() + 10.0
    while _processes_with(str(profile).encode()) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _processes_with(str(profile).encode()) == []  # no stray chromium
    assert time.perf_counter() - t_start < 60.0
    print(f"browser test: {time.perf_counter() - t_start:.1f} s; robot/empty "
          f"{robot_vs_empty:.3f}, first/last {first_vs_last:.3f}", file=sys.stderr)


def _arrow_pixels(img: np.ndarray) -> tuple[int, float]:
    """Pixels of the force arrow's red (any shade: red high, green and blue far lower) in
    the middle of the picture, around the tool the camera looks at (not the overlay), and
    their mean horizontal distance from the picture's centre (the tool) [px].

    The orange tool path (g/r = 0.53) and the robot's orange link (0.58) are not counted.
    """
    h, w = img.shape[:2]
    x0 = w // 4
    mid = img[h // 6 : h - h // 6, x0 : w - w // 4]
    r, g, b = mid[..., 0], mid[..., 1], mid[..., 2]
    _, xs = np.nonzero((r > 100) & (g < 0.3 * r) & (b < 0.3 * r))
    return int(xs.size), float(abs(np.mean(xs) + x0 - w / 2.0)) if xs.size else 0.0


_LOOK_AT = """async ([eye, target]) => {
    viewer.camera.position.set(eye[0], eye[1], eye[2]);
    viewer.controls.target.set(target[0], target[1], target[2]);
    viewer.controls.update(); viewer.set_dirty();
    await new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r))); }"""


def test_browser_shows_the_steady_force_and_the_overlay(tmp_path, scara, steady_result):
    """At the steady 5 N (an eighth of the run's peak force) the arrow is seen beside the
    tool, and the overlay says the time and the force of the frame shown."""
    sync_playwright = _playwright_or_skip()
    info = replay(steady_result, scara, html=tmp_path / "steady.html")
    plan = plan_replay(steady_result, scara, speed=1.0, fps=30.0, contacts=None,
                       tool_frame=None, arrow_length=0.3)
    force = plan.contacts[0].force
    assert force[-1] < force.max() / 6.0  # steady force far below the peak
    assert ARROW_COLOR[:3] == (0.90, 0.05, 0.05)  # what _arrow_pixels counts
    tool = plan.tool_positions[-1]
    eye = tool + 0.45 * np.asarray(CAMERA_DIRECTION) / np.linalg.norm(CAMERA_DIRECTION)
    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(tmp_path / "profile"), executable_path=shutil.which("chromium"),
            args=CHROMIUM_ARGS, headless=True, viewport={"width": 800, "height": 600},
        )
        try:
            ctx.route("**/*", lambda route: route.continue_() if route.request.url.startswith(
                ("file:", "data:")) else route.abort())
            page = ctx.new_page()
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            _open(page, info.html, animated=True)
            page.evaluate(_LOOK_AT, [camera_local(eye), camera_local(tool)])
            page.evaluate(_SEEK, info.duration)  # the last frame: steady contact
            last = _png(page)
            texts = [page.inner_text(f"#{OVERLAY_ID}-time"),
                     page.inner_text(f"#{OVERLAY_ID}-force-0")]
            frame = page.get_attribute(f"#{OVERLAY_ID}", "data-frame")
            page.evaluate(_SEEK, 1.0)  # the overlay follows the animation clock
            middle = [page.inner_text(f"#{OVERLAY_ID}-time"),
                      page.get_attribute(f"#{OVERLAY_ID}", "data-frame")]
            page.evaluate(_SEEK, 0.0)  # before the contact: no arrow
            first = _png(page)
            legend = page.inner_text(f"#{OVERLAY_ID}")
            assert errors == []
        finally:
            ctx.close()
    n = plan.n_frames - 1
    assert texts == ["t = 2.000 s", f"contact force = {force[-1]:.2f} N (desired 5.00 N)"]
    assert frame == str(n) and middle == ["t = 1.000 s", "30"]
    for label in ("desired tool path", "actual tool path", "contact force on the tool"):
        assert label in legend
    (red_last, aside), (red_first, _) = _arrow_pixels(last), _arrow_pixels(first)
    print(f"arrow pixels: {red_last} at 5 N ({aside:.0f} px beside the tool), {red_first} "
          "before contact", file=sys.stderr)
    assert red_last > 1200  # 0.25 % of the picture: a shaft and a head, not a speck
    assert aside > 25  # beside the tool's shaft, not hidden in it
    assert red_first < 0.02 * red_last
