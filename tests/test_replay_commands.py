"""The replay's page without a meshcat server (viz/replay_commands.py): the same commands,
the same bytes, as the scene drawn into meshcat's server and exported by it."""

from __future__ import annotations

import base64
import re
import warnings
from dataclasses import replace
from typing import Any

import meshcat.geometry as mg
import numpy as np
import pytest
from meshcat import transformations as tf
from meshcat.animation import Animation

from scara_pin.model import RobotModel
from scara_pin.results import RunMetadata, SimResult
from scara_pin.viz import replay
from scara_pin.viz import replay_commands as rc
from scara_pin.viz import replay_shapes as rs
from scara_pin.viz.meshcat_server import MeshcatServer
from scara_pin.viz.replay_plan import plan_replay
from scara_pin.viz.replay_scene import (
    _PLATE_THICKNESS,
    ACTUAL_COLOR,
    ARROW_COLOR,
    CAMERA_PATH,
    DESIRED_COLOR,
    POINT_COLOR,
    ROOT,
    SURFACE_COLOR,
    _rot_x90,
    _translate,
    arrow_parts,
    camera_local,
    dashes,
    scene,
    visual_shapes,
)

umsgpack = pytest.importorskip("umsgpack")  # ships with meshcat

_COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')
_UUID = re.compile(rb"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")


def _packed(html: str) -> list[bytes]:
    return [base64.b64decode(b) for b in _COMMAND.findall(html)]


def _numbered_uuids(raw: list[bytes]) -> list[bytes]:
    """The commands with each object's uuid replaced by its number of first appearance."""
    seen: dict[bytes, bytes] = {}
    return [_UUID.sub(lambda m: seen.setdefault(m.group(0), b"%036d" % len(seen)), r)
            for r in raw]


@pytest.fixture(scope="module")
def scara() -> RobotModel:
    return RobotModel.scara()


@pytest.fixture(scope="module")
def ur5_stl() -> Any:
    from pathlib import Path

    share = Path(RobotModel.from_example_robot_data("ur5").package_dirs[0])
    return share / "example-robot-data/robots/ur_description/meshes/ur5/collision/base.stl"


def _result(model: RobotModel, point: bool) -> SimResult:
    t = np.arange(0.0, 1.0 + 1e-9, 0.002)
    s = t / t[-1]
    q = np.column_stack([-0.6 + 1.4 * s, 1.2 * np.cos(np.pi * s),
                         0.5 * np.sin(2 * np.pi * s), 0.53 * np.sin(np.pi * s) ** 2])
    z = np.zeros_like(q)
    force = 500.0 * np.clip(q[:, 3] - 0.5, 0.0, None)
    return SimResult(t=t, q=q, v=z, tau=z, contact_force=force[:, None], friction=z,
                     disturbance=z, joint_names=model.joint_names,
                     logs={"q_des": q + 0.02},
                     metadata=RunMetadata(contacts=({"joint": "d1", "k": 500.0, "d0": 0.5},)))


def _plan(model: RobotModel, point: bool = False):
    plan = plan_replay(_result(model, point), model, speed=1.0, fps=30.0, contacts=None,
                       tool_frame=None, arrow_length=0.3)
    if point:  # a contact point that follows the tool, as a frame contact has one
        c = replace(plan.contacts[0], point_positions=plan.tool_positions + 0.01,
                    point_radius=0.01)
        plan = replace(plan, contacts=[c])
    return plan


def _meshcat_geometry(g: rs.Geometry) -> Any:
    """meshcat's own geometry for one of ours (as the replay made them before)."""
    if isinstance(g, rs.Box):
        return mg.Box(list(g.lengths))
    if isinstance(g, rs.Sphere):
        return mg.Sphere(g.radius)
    if isinstance(g, rs.Cylinder):
        return mg.Cylinder(g.height, radiusTop=g.radius_top, radiusBottom=g.radius_bottom)
    if isinstance(g, rs.MeshFile):
        if isinstance(g.contents, bytes):
            return mg.MeshGeometry(umsgpack.Ext(0x12, g.contents), g.format)
        return mg.MeshGeometry(g.contents, g.format)
    if isinstance(g, rs.TriangleMesh):
        return mg.TriangularMeshGeometry(g.vertices, g.faces)
    raise AssertionError(type(g))


def material(rgba: Any) -> Any:
    r, g, b = (round(255 * float(c)) for c in rgba[:3])
    alpha = float(rgba[3]) if len(rgba) > 3 else 1.0
    return mg.MeshPhongMaterial(color=(r << 16) | (g << 8) | b, opacity=alpha,
                                transparent=alpha < 1.0)


def _over(rgba: Any) -> Any:
    r, g, b = (round(255 * float(c)) for c in rgba[:3])
    return mg.MeshPhongMaterial(color=(r << 16) | (g << 8) | b, opacity=1.0,
                                transparent=True, depthTest=False)


def _draw_with_meshcat(vis: Any, plan: Any, shapes: Any) -> None:
    """The replay as drawn into meshcat's server before the server-free page: meshcat's
    own objects, one call per command, the animation one ``set_transform`` per frame."""
    shapes = [(_meshcat_geometry(g), intrinsic) for g, intrinsic in shapes]
    root = vis[ROOT]
    vis[CAMERA_PATH].set_property("position", camera_local(plan.camera_position))
    for v, (geometry, intrinsic) in zip(plan.visuals, shapes, strict=True):
        node = root["robot"][v.name]
        node["shape"].set_object(geometry, material(v.rgba))
        node["shape"].set_transform(intrinsic)
        node.set_transform(v.poses[0])
    head = plan.arrow_head
    for c in plan.contacts:
        node = root["contacts"][c.name]
        node["surface"].set_object(mg.Box([*c.surface_size, _PLATE_THICKNESS]),
                                   material(SURFACE_COLOR))
        node["surface"].set_transform(
            c.surface_pose @ _translate(0.0, 0.0, _PLATE_THICKNESS / 2.0))
        arrow = node["force"]
        arrow["shaft"]["body"].set_object(mg.Cylinder(1.0, plan.arrow_radius),
                                          material(ARROW_COLOR))
        arrow["shaft"]["body"].set_transform(_translate(0.0, 0.0, 0.5) @ _rot_x90())
        arrow["head"]["cone"].set_object(
            mg.Cylinder(head, radiusTop=0.0, radiusBottom=2.0 * plan.arrow_radius),
            material(ARROW_COLOR))
        arrow["head"]["cone"].set_transform(_translate(0.0, 0.0, head / 2.0) @ _rot_x90())
        arrow.set_transform(c.arrow_poses[0])
        shaft, head_pos, head_scale = arrow_parts(float(c.arrow_lengths[0]), head)
        arrow["shaft"].set_property("scale", shaft)
        arrow["head"].set_property("position", head_pos)
        arrow["head"].set_property("scale", head_scale)
        if c.point_positions is not None:
            node["point"].set_object(mg.Sphere(c.point_radius), _over(POINT_COLOR))
            node["point"].set_transform(_translate(*c.point_positions[0]))
    anchor = (np.asarray(plan.camera_target) + np.asarray(plan.camera_position)) / 2.0
    lines = [("actual", mg.Line, plan.actual_path, ACTUAL_COLOR)]
    if plan.desired_path is not None:
        lines.append(("desired", mg.LineSegments,
                      dashes(plan.desired_path, 1.5 * plan.arrow_radius), DESIRED_COLOR))
    for name, kind, points, color in lines:
        root["tool_path"][name].set_object(kind(
            mg.PointsGeometry((points - anchor).T.astype(np.float32)),
            mg.LineBasicMaterial(color=color, transparent=True, opacity=1.0,
                                 depthTest=False)))
        root["tool_path"][name].set_transform(_translate(*anchor))
    anim = Animation(default_framerate=plan.fps)
    for k in range(plan.n_frames):
        with anim.at_frame(root, k) as frame:
            for v in plan.visuals:
                frame["robot"][v.name].set_transform(v.poses[k])
            for c in plan.contacts:
                arrow = frame["contacts"][c.name]["force"]
                arrow.set_transform(c.arrow_poses[k])
                shaft, head_pos, head_scale = arrow_parts(float(c.arrow_lengths[k]), head)
                arrow["shaft"].set_property("scale", "vector3", shaft)
                arrow["head"].set_property("position", "vector3", head_pos)
                arrow["head"].set_property("scale", "vector3", head_scale)
                if c.point_positions is not None:
                    frame["contacts"][c.name]["point"].set_transform(
                        _translate(*c.point_positions[k]))
    vis.set_animation(anim, play=True, repetitions=1)


@pytest.mark.parametrize("point", [False, True], ids=["joint contact", "contact point"])
def test_server_free_page_has_the_commands_meshcat_server_exports(scara, point):
    """The same commands, byte for byte (object uuids aside: each route makes its own
    objects), in the same order, as meshcat's server exports after the scene was drawn
    into it the way it was before (meshcat's Animation, umsgpack)."""
    plan = _plan(scara, point)
    with MeshcatServer() as server:
        vis = server.visualizer()
        _draw_with_meshcat(vis, plan, visual_shapes(plan))
        exported = vis.static_html()
    ours = scene(plan, visual_shapes(plan)).static_html()
    theirs_raw, ours_raw = _packed(exported), _packed(ours)
    assert len(ours_raw) == len(theirs_raw) > 10
    assert _numbered_uuids(ours_raw) == _numbered_uuids(theirs_raw)
    kinds = [umsgpack.unpackb(r)["type"] for r in ours_raw]
    assert kinds.count("set_animation") == 1
    clips = next(umsgpack.unpackb(r) for r in ours_raw
                 if umsgpack.unpackb(r)["type"] == "set_animation")["animations"]
    assert any(c["path"].endswith("/point") for c in clips) == point
    # the page around the commands: the viewer inline, the global ``viewer`` it is driven
    # through, the pane filling the window
    for part in ("<!DOCTYPE html>", "var viewer = new MeshCat.Viewer(", '<div id="meshcat-pane">',
                 "</body>"):
        assert part in ours
    assert rc.viewer_script().read_text(encoding="utf-8") in ours


def test_live_viewer_gets_the_same_commands(scara):
    """What SceneCommands.send hands a live server, the server exports as the same page."""
    plan = _plan(scara)
    commands = scene(plan, visual_shapes(plan))
    with MeshcatServer() as server:
        vis = server.visualizer()
        commands.send(vis)
        exported = vis.static_html()
    assert _packed(exported) == commands.packed()


def _umsgpack_ready(x: Any) -> Any:
    """A command whose msgpack extension types are umsgpack's, for umsgpack.packb."""
    if isinstance(x, dict):
        return {k: _umsgpack_ready(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_umsgpack_ready(v) for v in x]
    if isinstance(x, rc.msgpack.ExtType):
        return umsgpack.Ext(x.code, x.data)
    return x


def test_packing_is_umsgpacks(scara):
    """msgpack (C) packs every command to the bytes meshcat's umsgpack client sends."""
    plan = _plan(scara, point=True)
    commands = scene(plan, visual_shapes(plan))
    assert len(commands.commands) > 10
    for cmd in commands.commands:
        assert rc.pack(cmd) == umsgpack.packb(_umsgpack_ready(cmd)), cmd["type"]


def _same_but_uuids(ours: Any, theirs: Any) -> None:
    """Packed equal once each uuid is numbered in order of appearance."""
    a, b = rc.pack(_umsgpack_ready(ours)), umsgpack.packb(theirs)
    assert _numbered_uuids([a]) == _numbered_uuids([b])


def test_shapes_lower_as_meshcats(tmp_path, ur5_stl):
    """Every kind of geometry and material the replay draws, against meshcat's own."""
    rng = np.random.default_rng(1)
    vertices, faces = rng.random((7, 3)), rng.integers(0, 7, (4, 3))
    stl = ur5_stl.read_bytes()
    pairs = [
        (rs.Box([0.1, 0.2, 0.3]), mg.Box([0.1, 0.2, 0.3])),
        (rs.Sphere(0.25), mg.Sphere(0.25)),
        (rs.Cylinder(0.4, 0.1, 0.1), mg.Cylinder(0.4, 0.1)),
        (rs.Cylinder(0.4, 0.0, 0.2), mg.Cylinder(0.4, radiusTop=0.0, radiusBottom=0.2)),
        (rs.MeshFile("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "obj"),
         mg.MeshGeometry("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "obj")),
        (rs.MeshFile(stl, "stl"), mg.StlMeshGeometry.from_file(str(ur5_stl))),
        (rs.TriangleMesh(vertices, faces), mg.TriangularMeshGeometry(vertices, faces)),
        (rs.Points(vertices.T), mg.PointsGeometry(vertices.T)),
    ]
    for ours, theirs in pairs:
        _same_but_uuids(ours.lower({}), theirs.lower({}))
    materials = [
        (rs.Material("MeshPhongMaterial", 0x336699, opacity=0.5, transparent=True),
         mg.MeshPhongMaterial(color=0x336699, opacity=0.5, transparent=True)),
        (rs.Material("MeshPhongMaterial", 0x336699), mg.MeshPhongMaterial(color=0x336699)),
        (rs.Material("LineBasicMaterial", 0x22CC44, transparent=True,
                     extra={"depthTest": False}),
         mg.LineBasicMaterial(color=0x22CC44, transparent=True, depthTest=False)),
    ]
    for ours, theirs in materials:
        _same_but_uuids(ours.lower({}), theirs.lower({}))
    g, m = rs.Points(vertices.T), rs.Material("LineBasicMaterial", 0xFF8800)
    _same_but_uuids(rs.SceneObject(g, m, "Line").lower(),
                    mg.Line(mg.PointsGeometry(vertices.T),
                            mg.LineBasicMaterial(color=0xFF8800)).lower())
    _same_but_uuids(rs.SceneObject(rs.Sphere(1.0), m).lower(),
                    mg.Mesh(mg.Sphere(1.0), mg.LineBasicMaterial(color=0xFF8800)).lower())
    with pytest.raises(ValueError, match="array of float16"):
        rs.packed_array(np.zeros(3, np.float16))
    with pytest.raises(ValueError, match="3-dimensional"):
        rs.packed_array(np.zeros((2, 2, 2)))


def test_quaternions_are_meshcats():
    rng = np.random.default_rng(3)
    mats = [tf.random_rotation_matrix(rng.random(3)) for _ in range(200)]
    half_turns = [tf.rotation_matrix(np.pi, axis) for axis in np.eye(3)]
    mats += [*half_turns, np.eye(4), tf.rotation_matrix(np.pi - 1e-9, [1.0, 1.0, 0.0])]
    ours = rc.quaternions_xyzw(np.array(mats))
    for m, q in zip(mats, ours, strict=True):
        w, x, y, z = tf.quaternion_from_matrix(m)
        assert q.tolist() == [x, y, z, w]


def test_scene_tree_keeps_what_meshcats_server_keeps():
    """Last transform per node, properties reset by a new object, nodes depth first in
    the order they were first named, the animation at the root."""
    s = rc.SceneCommands()
    s.set_transform("/meshcat/a/b", np.eye(4))
    s.set_property("/meshcat/a", "visible", True)
    s.set_object("/meshcat/a", rs.Box([1.0, 1.0, 1.0]), rs.Material())
    s.set_property("/meshcat/a", "scale", [1.0, 2.0, 3.0])
    s.set_transform("/meshcat/a/b", 2.0 * np.eye(4))
    s.set_transform("/Cameras/c", np.eye(4))
    s.set_animation([("/meshcat/a", {"fps": 30.0, "name": "default", "tracks": []})])
    cmds = [umsgpack.unpackb(b) for b in s.packed()]
    assert [(c["type"], c["path"]) for c in cmds] == [
        ("set_animation", ""), ("set_object", "/meshcat/a"), ("set_property", "/meshcat/a"),
        ("set_transform", "/meshcat/a/b"), ("set_transform", "/Cameras/c")]
    assert cmds[2]["property"] == "scale" and cmds[3]["matrix"][0] == 2.0


def test_errors_name_the_bad_item(monkeypatch):
    s = rc.SceneCommands()
    with pytest.raises(ValueError, match=r"set_object\('/meshcat/x'\): a geometry needs"):
        s.set_object("/meshcat/x", rs.Box([1.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match=r"'/meshcat/y'\): an object and a material"):
        s.set_object("/meshcat/y", rs.SceneObject(rs.Sphere(1.0), rs.Material()),
                     rs.Material())
    with pytest.raises(TypeError, match="cannot pack object into a meshcat command"):
        rc.pack({"value": object()})
    monkeypatch.setattr(rc.importlib.util, "find_spec", lambda name: None)
    with pytest.raises(FileNotFoundError, match=r"main\.min\.js not found \(no meshcat"):
        rc.viewer_script()


def test_html_replay_starts_no_server(monkeypatch, scara, tmp_path):
    """Writing replay.html never starts a meshcat server; a server handed in without
    serve=True is deprecated and left alone."""
    def refuse(self):
        raise AssertionError("a meshcat server was started")

    monkeypatch.setattr(MeshcatServer, "start", refuse)
    monkeypatch.setattr(MeshcatServer, "launch", refuse)
    result = _result(scara, False)
    info = replay(result, scara, html=tmp_path / "r.html")
    assert info.server_pid is None and info.url is None and info.html.is_file()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(DeprecationWarning, match="without serve=True"):
            replay(result, scara, html=tmp_path / "s.html", server=MeshcatServer())


def test_html_replay_imports_no_meshcat(tmp_path):
    """The page is written without importing meshcat (its client, IPython, PIL, ZeroMQ)."""
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "from scara_pin.model import RobotModel\n"
        "from scara_pin.results import SimResult\n"
        "from scara_pin.viz import replay\n"
        "m = RobotModel.scara()\n"
        "t = np.linspace(0.0, 1.0, 101); q = np.outer(t, [0.5, 0.5, 0.5, 0.1])\n"
        "z = np.zeros_like(q)\n"
        "r = SimResult(t=t, q=q, v=z, tau=z, contact_force=np.zeros((101, 0)), friction=z,\n"
        "              disturbance=z, joint_names=m.joint_names)\n"
        f"replay(r, m, html={str(tmp_path / 'r.html')!r})\n"
        "print(sorted(n for n in sys.modules if n.split('.')[0] in "
        "('meshcat', 'zmq', 'IPython', 'umsgpack')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120)
    assert out.stdout.strip() == "[]"
    assert (tmp_path / "r.html").stat().st_size > 500_000
