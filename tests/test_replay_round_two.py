"""The replay a new user reads right (issue 20): no force arrow seen end-on, the overlay
after the animation ends, a joint spring on a tilted slide, a one-joint robot."""

from __future__ import annotations

import math
import shutil
import time

import numpy as np
import pytest

from scara_pin import Plant, RobotModel, RunMetadata, SimResult, UnilateralSpring, simulate
from scara_pin.viz import replay
from scara_pin.viz.replay_html import OVERLAY_ID
from scara_pin.viz.replay_plan import (
    CAMERA_DIRECTION,
    MIN_ARROW_VIEW_DEG,
    plan_replay,
    view_direction,
)

INERTIA = '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>'


def pressing_scara(model: RobotModel, t_end: float = 2.0) -> SimResult:
    """The SCARA lowering its tool on the surface d0 = 0.5 m and pressing it at 5 N."""
    t = np.arange(0.0, t_end + 1e-9, 0.01)
    d1 = np.minimum(0.51, 0.6 * t)
    q = np.column_stack([0.3 + 0.2 * t, 0.8 - 0.1 * t, 0.2 * t, d1])
    f = 500.0 * np.clip(d1 - 0.5, 0.0, None)
    z = np.zeros_like(q)
    return SimResult(t=t, q=q, v=z, tau=z, contact_force=f[:, None], friction=z,
                     disturbance=z, logs={"f_des": np.full((t.size, 1), 5.0)},
                     joint_names=model.joint_names,
                     metadata=RunMetadata(contacts=({"joint": "d1", "k": 500.0, "d0": 0.5},)))


def _angle_to_camera(plan, c) -> np.ndarray:
    """Per frame in contact: the angle [deg] between the arrow and the line to the camera."""
    on = c.force > 0.0
    tails = c.arrow_poses[on, :3, 3]
    dirs = c.arrow_poses[on, :3, 2]
    view = plan.camera_position - tails
    view /= np.linalg.norm(view, axis=1)[:, None]
    return np.degrees(np.arccos(np.abs(np.sum(view * dirs, axis=1))))


def test_the_paper_view_sees_the_force_arrow_from_the_side():
    model = RobotModel.scara()
    plan = plan_replay(pressing_scara(model), model)
    (c,) = plan.contacts
    angles = _angle_to_camera(plan, c)
    # the arrow's mean position and direction are what the camera is turned for
    assert np.median(angles) >= MIN_ARROW_VIEW_DEG - 1.0
    # the default direction alone sees it nearly end-on (the red blob)
    d0 = np.asarray(CAMERA_DIRECTION) / np.linalg.norm(CAMERA_DIRECTION)
    default_cam = plan.camera_target + d0 * np.linalg.norm(plan.camera_position
                                                           - plan.camera_target)
    on = c.force > 0.0
    view = default_cam - c.arrow_poses[on, :3, 3]
    view /= np.linalg.norm(view, axis=1)[:, None]
    before = np.degrees(np.arccos(np.abs(view @ np.array([0.0, 0.0, 1.0]))))
    assert np.median(before) < MIN_ARROW_VIEW_DEG - 10.0  # (the paper run: 28 degrees)


def test_view_direction_turns_only_when_needed():
    target, dist = np.zeros(3), 2.0
    base = np.array([0.9, -1.1, 1.3])
    unit = base / np.linalg.norm(base)
    # no arrow, or one seen from the side: the default
    assert np.allclose(view_direction(base, target, dist, []), unit)
    side = [(np.zeros(3), np.cross(unit, [0.0, 0.0, 1.0]))]
    assert np.allclose(view_direction(base, target, dist, side), unit)
    for a in ([0.0, 0.0, 1.0], [0.0, 0.0, -1.0], unit, -unit):
        d = view_direction(base, target, dist, [(np.zeros(3), np.asarray(a))])
        angle = math.degrees(math.acos(abs(float(d @ np.asarray(a)) / np.linalg.norm(a))))
        assert angle >= MIN_ARROW_VIEW_DEG - 1e-9 and np.isclose(np.linalg.norm(d), 1.0)


def slide(tilt: str) -> str:
    return (f'<robot name="slide"><link name="base"><visual><geometry><box size="0.2 0.2 0.1"/>'
            f'</geometry></visual></link><link name="carriage"><inertial><mass value="1"/>'
            f'{INERTIA}</inertial><visual><geometry><box size="0.05 0.05 0.05"/></geometry>'
            f'</visual></link><link name="tip"><inertial><mass value="0.1"/>{INERTIA}'
            f'</inertial></link><joint name="s" type="prismatic"><parent link="base"/>'
            f'<child link="carriage"/>{tilt}<limit lower="-1" upper="1" effort="100" '
            f'velocity="1"/></joint><joint name="tj" type="fixed"><parent link="carriage"/>'
            f'<child link="tip"/><origin xyz="0 0 -0.1"/></joint></robot>')


@pytest.mark.parametrize("tilt", [
    '<origin xyz="0 0 0.5" rpy="0 0.7 0"/><axis xyz="0 0 -1"/>',
    '<origin xyz="0 0 0.5"/><axis xyz="0.6 0 -0.8"/>',
])
def test_a_joint_spring_on_a_tilted_slide(tilt):
    model = RobotModel.from_urdf(slide(tilt))  # one joint: its axis used to fail
    plant = Plant(model, contacts=[UnilateralSpring("s", 200.0, 0.05)])
    result = simulate(plant, lambda t, q, v: np.array([20.0]), [0.0], [0.0], 0.5, dt=1e-3)
    assert result.contact_force.max() > 0.0
    plan = plan_replay(result, model)
    (c,) = plan.contacts
    pm = model.pin_model
    data = pm.createData()
    import pinocchio as pin

    pin.forwardKinematics(pm, data, np.array([0.05]))
    pin.updateFramePlacements(pm, data)
    jid = pm.getJointId("s")
    J = pin.computeJointJacobians(pm, data, np.array([0.05]))
    axis_world = np.asarray(J).reshape(6, -1)[:3, 0]  # translation per unit of s
    axis_world /= np.linalg.norm(axis_world)
    normal = c.surface_pose[:3, 2]
    assert np.allclose(normal, axis_world, atol=1e-9)  # tilted, as the slide
    assert abs(normal[2]) < 0.99
    tool = data.oMf[pm.getFrameId(plan.tool_frame)].translation
    assert abs((tool - c.surface_pose[:3, 3]) @ normal) < 1e-9  # through the tool at d0
    base = data.oMi[0].translation
    assert abs((base - c.surface_pose[:3, 3]) @ normal) > 0.05  # not through the base
    # the arrow pushes the tool back, against the slide's motion into the surface
    on = c.force > 0.0
    assert np.allclose(c.arrow_poses[on, :3, 2], -axis_world, atol=1e-9)
    assert jid == 1


def _playwright_or_skip():
    if shutil.which("chromium") is None:
        pytest.skip("no 'chromium' executable on PATH (apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not importable (pip install playwright)")
    return sync_playwright


CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--no-first-run", "--disable-quic",
]


def _wait_for_frame(page, k: int, timeout_ms: int = 20_000) -> None:
    """Wait until the overlay shows frame ``k``; on timeout, fail with the frame it shows."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    js = (f"() => document.getElementById('{OVERLAY_ID}').getAttribute('data-frame')")
    try:
        page.wait_for_function(f"() => ({js})() === '{k}'", timeout=timeout_ms)
    except PlaywrightTimeout:
        pytest.fail(f"the overlay shows frame {page.evaluate(js)!r} after {timeout_ms} ms, "
                    f"expected frame {k}")


def test_after_the_animation_ends_the_overlay_shows_the_last_frame(tmp_path):
    """meshcat resets its clocks to 0 at the end while the scene stays at the last frame;
    the overlay used to read t = 0.000 s and 0.00 N beside the arrow of the last frame."""
    sync_playwright = _playwright_or_skip()
    model = RobotModel.scara()
    result = pressing_scara(model, t_end=1.0)
    info = replay(result, model, html=tmp_path / "r.html", speed=1.0)
    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(tmp_path / "profile"), executable_path=shutil.which("chromium"),
            args=CHROMIUM_ARGS, headless=True, viewport={"width": 640, "height": 480})
        try:
            page = ctx.new_page()
            page.goto(info.html.as_uri())
            page.wait_for_function("() => window.viewer !== undefined && "
                                   "viewer.animator.actions.length > 0", timeout=30_000)
            # it plays on load; wait (bounded) until meshcat has stopped it at the end
            deadline = time.monotonic() + 60.0
            while time.monotonic() < deadline and page.evaluate(
                    "() => viewer.animator.playing"):
                page.wait_for_timeout(100)
            assert not page.evaluate("() => viewer.animator.playing")
            assert page.evaluate("() => viewer.animator.actions[0].time") == 0.0  # the reset
            last = info.n_frames - 1
            # the overlay follows the animation from requestAnimationFrame: on a slow host a
            # frame can take far longer than a fixed pause, so wait (bounded) for the frame it
            # must show, then read what it shows
            _wait_for_frame(page, last)
            overlay = page.evaluate(f"() => document.getElementById('{OVERLAY_ID}').innerText")
            assert "t = 1.000 s" in overlay and "contact force = 5.00 N" in overlay
            # reset goes back to the first frame, a seek to where it is asked
            page.evaluate("() => viewer.animator.reset()")
            _wait_for_frame(page, 0)
            page.evaluate("() => viewer.animator.seek(0.3)")
            _wait_for_frame(page, round(0.3 * info.fps))
            assert "t = 0.300 s" in page.evaluate(
                f"() => document.getElementById('{OVERLAY_ID}').innerText")
        finally:
            ctx.close()
