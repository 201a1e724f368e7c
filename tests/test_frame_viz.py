"""Figures and replay of a run with a frame contact (a point of a URDF frame on a plane).

One short simulation: the UR5's ``tool0`` starts 2 mm above a table (normal +z, stiffness
5000 N/m) and a controller of its own (gravity compensation, damping and a push along
the table's normal and in the plane, through the point Jacobian) presses it down.  The
logs a task-space law would write -- the contact point ``x``, a desired path ``x_des``
(a circle arc lifted 1 cm off the table, so that the tangential path error differs from
the whole error) and ``f_des`` -- are added by hand.
"""

from __future__ import annotations

import base64
import re
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from scara_pin import Plant, RobotModel, simulate
from scara_pin.errors import ScaraPinError
from scara_pin.model.frames import ContactPlane, frame_id, point_kinematics, point_position
from scara_pin.plant import FrameContact
from scara_pin.results import SimResult
from scara_pin.viz import (
    ReplayError,
    force_figure,
    path_data,
    path_figure,
    replay,
    write_figures,
)
from scara_pin.viz.replay_plan import arrow_lengths, contact_specs, plan_replay
from scara_pin.viz.replay_scene import POINT_COLOR, ROOT, legend

umsgpack = pytest.importorskip("umsgpack")  # ships with meshcat

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
Q0 = np.array([0.0, -1.2, 1.6, -1.97, -1.57, 0.0])
NORMAL = np.array([0.0, 0.0, 1.0])
K = 5000.0
DT = 1e-3
T_END = 0.6
OFFSET = np.array([0.0, 0.0, 0.01])  # 1 cm beyond tool0 along its z axis


@pytest.fixture(scope="module")
def ur5() -> RobotModel:
    return RobotModel.from_example_robot_data("ur5")


@pytest.fixture(scope="module")
def run(ur5) -> tuple[SimResult, np.ndarray]:
    """The UR5 pressing tool0's point on the table; returns the result and the plane point."""
    pm = ur5.pin_model
    fid = frame_id(pm, "tool0")
    data = pm.createData()
    p0 = point_position(pm, data, Q0, fid, OFFSET)
    plane_point = p0 - 0.002 * NORMAL
    plant = Plant(ur5, contacts=[FrameContact("tool0", K, plane_point=plane_point,
                                              normal=NORMAL, offset=OFFSET)])

    def controller(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        _, Jp, _ = point_kinematics(pm, data, q, fid, OFFSET)
        push = np.array([2.0 * np.sin(3.0 * t), 2.0 * np.cos(3.0 * t), -10.0])
        return ur5.gravity(q) - 2.0 * v + Jp.T @ push

    result = simulate(plant, controller, Q0, np.zeros(6), T_END, dt=DT)
    assert result.success and result.contact_force.max() > 1.0  # it does touch
    n = result.t.shape[0]
    x = np.array([point_position(pm, data, q, fid, OFFSET) for q in result.q])
    arc = np.column_stack([0.02 * np.sin(result.t), 0.02 * (1.0 - np.cos(result.t)),
                           np.full(n, 0.01)])
    x_des = plane_point + arc
    x[:5] = np.nan  # the law had not written yet
    logs = {**result.logs, "x": x, "x_des": x_des, "f_des": np.full((n, 1), 10.0)}
    return replace(result, logs=logs), plane_point


# ---------------------------------------------------------------------------- figures
def test_write_figures_writes_the_force_and_path_figures(tmp_path, run):
    result, _ = run
    files = write_figures(result, tmp_path)
    names = [f.name for f in files]
    # a task-space run (no q_des nor s log): one joints figure, not six joint figures
    # with three empty panels out of five; then the force and the path
    assert names == ["joints.png", "force.png", "path.png"]
    for f in files:
        raw = f.read_bytes()
        assert raw.startswith(PNG_SIGNATURE) and len(raw) > 10_000
    renamed = write_figures(result, tmp_path / "named", names={"path": "fig_path.png"})
    assert renamed[-1].name == "fig_path.png"


def test_no_path_figure_without_the_task_space_logs(tmp_path, run):
    result, _ = run
    bare = replace(result, logs={"f_des": result.logs["f_des"]})
    assert "path.png" not in [f.name for f in write_figures(bare, tmp_path)]
    with pytest.raises(ScaraPinError, match=r"no logs \['x', 'x_des'\]"):
        path_figure(bare)


def test_path_data_are_the_in_plane_coordinates_of_the_logs(run):
    result, plane_point = run
    data = path_data(result)
    plane = ContactPlane(plane_point, NORMAL)
    np.testing.assert_allclose(data.plane.point, plane_point)
    np.testing.assert_allclose(data.plane.tangents, plane.tangents)
    x, x_des = result.logs["x"], result.logs["x_des"]
    np.testing.assert_array_equal(data.actual, plane.in_plane(x))
    np.testing.assert_array_equal(data.desired, plane.in_plane(x_des))
    assert data.frame == "tool0" and data.tangential
    # the tangential error: the 1 cm normal offset of x_des is not a path error
    e = x - x_des
    tangential = np.hypot(e @ plane.tangents[0], e @ plane.tangents[1])
    np.testing.assert_allclose(data.error, tangential, rtol=1e-12, equal_nan=True)
    assert np.all(np.isnan(data.error[:5]))
    normal_part = e @ NORMAL
    assert np.nanmin(np.abs(normal_part)) > 0.008  # x_des is 1 cm off the table
    np.testing.assert_allclose(np.sum(e**2, axis=1) - data.error**2, normal_part**2,
                               atol=1e-12)


def test_path_figure_draws_those_arrays(run):
    result, _ = run
    data = path_data(result)
    fig = path_figure(result)
    ax_path, ax_err = fig.axes
    lines = {line.get_label(): line for line in ax_path.get_lines()}
    np.testing.assert_array_equal(lines["contact point"].get_xydata(), data.actual)
    np.testing.assert_array_equal(lines["desired path"].get_xydata(), data.desired)
    np.testing.assert_array_equal(lines["_start"].get_xydata()[0], data.actual[5])
    assert ax_path.get_xlabel() == "t1 [m]" and ax_path.get_ylabel() == "t2 [m]"
    assert ax_path.get_aspect() == 1.0
    assert ax_path.get_title(loc="left").startswith("(a) path in the plane of the contact")
    assert ax_err.get_yscale() == "log"
    assert ax_err.get_title(loc="left").startswith("(b) path error |(I − n nᵀ)")
    (err_line,) = ax_err.get_lines()
    np.testing.assert_allclose(err_line.get_ydata(), data.error, equal_nan=True)
    assert "tool0" in fig.get_suptitle()


def test_path_figure_overlays_a_compared_run(run):
    result, _ = run
    other = replace(result, metadata=replace(result.metadata, discretization="other"),
                    logs={**result.logs, "x": result.logs["x"] + 0.001})
    fig = path_figure(result, compare=other)
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert "contact point (other)" in labels and len(fig.axes[1].get_lines()) == 2


def test_path_figure_without_a_frame_contact_uses_the_desired_paths_plane(run):
    result, _ = run
    free = replace(result, metadata=replace(result.metadata, contacts=()),
                   contact_force=np.zeros((result.t.shape[0], 0)),
                   logs={"x": result.logs["x"], "x_des": result.logs["x_des"]})
    data = path_data(free)
    assert data.frame is None and not data.tangential
    np.testing.assert_allclose(abs(data.plane.normal @ NORMAL), 1.0, atol=1e-9)
    e = free.logs["x"] - free.logs["x_des"]
    np.testing.assert_allclose(data.error, np.linalg.norm(e, axis=1), equal_nan=True)


def test_force_figure_names_the_frame(run):
    result, _ = run
    fig = force_figure(result)
    assert fig.get_suptitle().startswith("Normal force of the contact on tool0")
    titles = [ax.get_title(loc="left") for ax in fig.axes]
    assert titles == ["(a) normal force, contact on tool0",
                      "(b) force error, logarithmic, contact on tool0"]
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert labels == ["normal force", "desired force"]


def test_force_figure_names_joint_and_frame_contacts_together(run):
    result, _ = run
    f = result.contact_force
    spring = {"joint": "elbow_joint", "k": 100.0, "d0": 2.0}
    both = replace(result, contact_force=np.column_stack([f, f]),
                   metadata=replace(result.metadata,
                                    contacts=(spring, result.metadata.contacts[0])),
                   logs={**result.logs, "f_des": np.full((f.shape[0], 2), 10.0)})
    titles = [ax.get_title(loc="left") for ax in force_figure(both).axes]
    assert titles[0] == "(a) contact force, contact on elbow_joint"
    assert titles[2] == "(c) normal force, contact on tool0"


# ---------------------------------------------------------------------------- replay
def test_plan_draws_plate_point_and_arrow_at_the_contact_point(run, ur5):
    result, plane_point = run
    plan = plan_replay(result, ur5, fps=10.0)  # frames every 0.1 s: on the samples
    (c,) = plan.contacts
    assert c.is_frame_contact and c.frame == "tool0" and c.joint is None and c.k == K
    pm = ur5.pin_model
    data, fid = pm.createData(), frame_id(pm, "tool0")
    for k in range(plan.n_frames):
        i = int(np.argmin(np.abs(result.t - plan.frame_times[k])))
        assert result.t[i] == pytest.approx(plan.frame_times[k], abs=1e-12)
        expected = point_position(pm, data, result.q[i], fid, OFFSET)
        np.testing.assert_allclose(c.point_positions[k], expected, atol=1e-9)
    # the plate: in the plane, centred under the first contact point, z into the table
    pose = c.surface_pose
    np.testing.assert_allclose(pose[:3, 2], -NORMAL, atol=1e-12)
    np.testing.assert_allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(pose[:3, :3]) == pytest.approx(1.0)
    first = c.point_positions[0]
    np.testing.assert_allclose(pose[:3, 3], [first[0], first[1], plane_point[2]], atol=1e-12)
    side = c.surface_size[0]
    assert side == c.surface_size[1] and 0.3 <= side < 3.0
    # the arrow: along the normal, beside the contact point, as long as for joints
    arrows = c.arrow_poses
    np.testing.assert_allclose(arrows[:, :3, 2], np.tile(NORMAL, (plan.n_frames, 1)),
                               atol=1e-12)
    beside = arrows[:, :3, 3] - c.point_positions
    np.testing.assert_allclose(beside @ NORMAL, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(beside, axis=1), plan.arrow_offset)
    np.testing.assert_allclose(
        c.arrow_lengths, arrow_lengths(c.force, plan.arrow_scale, plan.arrow_min_length))
    assert c.arrow_lengths[0] == 0.0 and c.arrow_lengths.max() == pytest.approx(0.3)
    assert 0.0 < c.point_radius < 0.05
    assert "contact point" in [e.label for e in legend(plan)]


_COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')


def _commands(html: str) -> list[dict[str, Any]]:
    return [umsgpack.unpackb(base64.b64decode(b64)) for b64 in _COMMAND.findall(html)]


def test_replay_html_has_the_plate_sphere_and_arrow(tmp_path, run, ur5):
    result, _ = run
    info = replay(result, ur5, html=tmp_path / "r.html", fps=10.0)
    (spec,) = info.contacts
    assert spec["frame"] == "tool0" and spec["column"] == 0 and "joint" not in spec
    np.testing.assert_allclose(spec["offset"], OFFSET)
    cmds = _commands((tmp_path / "r.html").read_text(encoding="utf-8"))
    objects = {c["path"]: c["object"] for c in cmds if c["type"] == "set_object"}
    node = ROOT + "/contacts/0_tool0"
    assert objects[node + "/surface"]["geometries"][0]["type"] == "BoxGeometry"
    sphere = objects[node + "/point"]
    assert sphere["geometries"][0]["type"] == "SphereGeometry"
    r, g, b = (round(255 * x) for x in POINT_COLOR[:3])
    assert sphere["materials"][0]["color"] == (r << 16) | (g << 8) | b
    assert len([p for p in objects if p.startswith(node + "/force/")]) == 2
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    track = {t["name"]: t for t in clips[node + "/point"]["tracks"]}[".position"]
    plan = plan_replay(result, ur5, fps=10.0)
    got = np.array([k["value"] for k in track["keys"]])
    np.testing.assert_allclose(got, plan.contacts[0].point_positions, atol=1e-6)


def test_unknown_frame_is_refused_naming_it_and_the_frames(run, ur5):
    result, plane_point = run
    bad = {"frame": "tool9", "plane_point": plane_point.tolist(), "normal": [0, 0, 1]}
    with pytest.raises(ReplayError, match=r"frame 'tool9' is not a frame of .*frames are "
                                          r"\[.*'tool0'.*\]"):
        contact_specs(result, ur5, [bad])
    meta = replace(result.metadata, contacts=(bad,))
    with pytest.raises(ReplayError, match=r"result\.metadata\.contacts\[0\]: frame 'tool9'"):
        plan_replay(replace(result, metadata=meta), ur5)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"normal": [0, 0, 0]}, r"normal \[0\.0, 0\.0, 0\.0\] is zero"),
        ({"normal": [0, float("nan"), 1]}, r"normal is .*expected 3 finite numbers"),
        ({"plane_point": [0, 1]}, r"plane_point is \[0, 1\]; expected 3 finite numbers"),
        ({"offset": "up"}, r"offset is 'up'; expected 3 finite numbers"),
        ({"normal": None, "plane_point": None}, None),
    ],
)
def test_bad_frame_contacts_are_refused(run, ur5, change, message):
    result, plane_point = run
    spec = {"frame": "tool0", "plane_point": plane_point.tolist(), "normal": [0, 0, 2.0],
            **change}
    if message is None:  # keys missing altogether
        spec = {k: v for k, v in spec.items() if v is not None}
        message = r"lacks \['plane_point', 'normal'\]"
    with pytest.raises(ReplayError, match=message):
        contact_specs(result, ur5, [spec])


def test_contact_specs_take_both_kinds(run, ur5):
    result, plane_point = run
    specs = contact_specs(result, ur5, [
        {"joint": "elbow_joint", "d0": 2.0},
        {"frame": "tool0", "plane_point": plane_point.tolist(), "normal": [0, 0, 2.0]},
    ])
    assert specs[0] == {"joint": "elbow_joint", "d0": 2.0, "k": None, "column": 0}
    assert specs[1]["normal"] == [0.0, 0.0, 1.0] and specs[1]["offset"] == [0.0, 0.0, 0.0]
    assert specs[1]["column"] == 1 and specs[1]["k"] is None
    (from_metadata,) = contact_specs(result, ur5, None)
    assert from_metadata["frame"] == "tool0" and from_metadata["k"] == K


_CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--no-first-run", "--disable-quic",
]

_POINT_AT = """async (t) => { viewer.animator.pause(); viewer.animator.seek(t);
    await new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)));
    let p = null;
    viewer.scene.traverse(o => { if (o.isMesh && o.geometry.type === "SphereGeometry")
        { const v = new o.position.constructor(); o.getWorldPosition(v); p = v.toArray(); } });
    return p; }"""


def test_browser_moves_the_contact_point(tmp_path, run, ur5):
    import shutil

    if shutil.which("chromium") is None:
        pytest.skip("no 'chromium' executable on PATH (apt-get install chromium)")
    playwright = pytest.importorskip("playwright.sync_api")
    result, _ = run
    path = tmp_path / "r.html"
    info = replay(result, ur5, html=path, fps=10.0)
    plan = plan_replay(result, ur5, fps=10.0)
    points = plan.contacts[0].point_positions
    with playwright.sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(tmp_path / "profile"), executable_path=shutil.which("chromium"),
            args=_CHROMIUM_ARGS, headless=True, viewport={"width": 640, "height": 480},
        )
        try:
            page = ctx.new_page()
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(path.as_uri())
            page.wait_for_function("() => window.viewer !== undefined && viewer.animator "
                                   "&& viewer.animator.actions.length > 0", timeout=30_000)
            page.wait_for_function(
                "() => { let n = 0; viewer.scene.traverse(o => { if (o.isMesh && "
                "o.geometry.type === 'SphereGeometry') n++; }); return n > 0; }",
                timeout=30_000)
            for k in (0, info.n_frames - 1):
                got = page.evaluate(_POINT_AT, k / info.fps)
                # three.js is y up: world (x, y, z) is (x, z, -y) there
                x, y, z = points[k]
                np.testing.assert_allclose(got, [x, z, -y], atol=1e-4)
            assert errors == []
        finally:
            ctx.close()
