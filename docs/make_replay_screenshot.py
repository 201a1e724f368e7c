"""Make ``docs/replay.png``: the meshcat replay of a SCARA run, shot in headless Chromium.

The run is synthetic (no simulation): the SCARA sweeps its arm while it lowers the tool
onto the spring surface d0 = 0.5 m (k = 500 N/m), overshoots to about 37 N and settles at
the desired 5 N.  The picture is taken at the last frame, in the steady contact, so it
shows the robot, the contact surface, the force arrow beside the tool, the desired
(dashed green) and actual (orange) tool paths, and the overlay with the time, the force
and the legend.

Needs the ``chromium`` executable (Debian: ``apt-get install chromium``) and the
``playwright`` package (its browser download is not needed)::

    python docs/make_replay_screenshot.py [OUTPUT.png]
"""

from __future__ import annotations

import io
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from scara_pin import RobotModel, RunMetadata, SimResult
from scara_pin.viz import replay

CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--no-first-run", "--disable-quic",
]


def synthetic_run(model: RobotModel, t_end: float = 2.0, dt: float = 0.002) -> SimResult:
    """The arm sweeps an arc and presses the surface d0 = 0.5 m, settling at 5 N.

    Parameters
    ----------
    model : RobotModel
        The SCARA.
    t_end, dt : float
        Duration and sample step [s].

    Returns
    -------
    SimResult
    """
    t = np.arange(0.0, t_end + dt / 2, dt)
    s = t / t_end
    z, w = 0.55, 8.0  # d1 settles at 0.51 m (5 N) after one overshoot
    wd = w * np.sqrt(1.0 - z * z)
    d1 = 0.51 * (1.0 - np.exp(-z * w * t) * (np.cos(wd * t)
                                             + z / np.sqrt(1.0 - z * z) * np.sin(wd * t)))
    q = np.column_stack([
        -0.9 + 1.5 * s,
        1.1 - 0.5 * s + 0.25 * np.sin(2.0 * np.pi * s),
        0.5 * np.sin(2.0 * np.pi * s),
        d1,
    ])
    force = 500.0 * np.clip(q[:, 3] - 0.5, 0.0, None)
    q_des = q + np.array([0.04, -0.06, 0.0, 0.0]) * np.sin(np.pi * s)[:, None]
    q_des[:, 3] = 0.51
    z0 = np.zeros_like(q)
    return SimResult(
        t=t, q=q, v=z0, tau=z0, contact_force=force[:, None], friction=z0, disturbance=z0,
        logs={"q_des": q_des, "f_des": np.full((t.shape[0], 1), 5.0)},
        joint_names=model.joint_names,
        metadata=RunMetadata(contacts=({"joint": "d1", "k": 500.0, "d0": 0.5},)),
    )


def main(out: Path) -> Path:
    """Replay the synthetic run, shoot its last frame (steady 5 N), save ``out``.

    Parameters
    ----------
    out : pathlib.Path
        The PNG file to write.

    Returns
    -------
    pathlib.Path
    """
    from playwright.sync_api import sync_playwright  # optional (the test extra)

    model = RobotModel.scara()
    result = synthetic_run(model)
    with tempfile.TemporaryDirectory() as tmp:
        info = replay(result, model, html=Path(tmp) / "replay.html")
        with sync_playwright() as p:
            ctx = p.chromium.launch_persistent_context(
                str(Path(tmp) / "profile"), executable_path=shutil.which("chromium"),
                args=CHROMIUM_ARGS, headless=True, viewport={"width": 800, "height": 600},
            )
            try:
                page = ctx.new_page()
                page.goto(info.html.as_uri())
                page.wait_for_function(
                    "() => window.viewer !== undefined && viewer.animator.actions.length > 0",
                    timeout=30_000,
                )
                page.wait_for_timeout(1000)  # the scene's fetch() commands settle
                # SwiftShader drops grid lines that cross the near plane; hide the grid
                # and the control panel for a clean picture.
                page.evaluate(
                    """async (t) => {
                        viewer.scene_tree.find(["Grid"]).object.visible = false;
                        viewer.gui.domElement.style.display = "none";
                        viewer.animator.pause(); viewer.animator.seek(t);
                        await new Promise(r => requestAnimationFrame(
                            () => requestAnimationFrame(r)));
                    }""",
                    info.duration,
                )
                png = page.screenshot()
            finally:
                ctx.close()
    image = Image.open(io.BytesIO(png)).convert("RGB")
    out.parent.mkdir(parents=True, exist_ok=True)
    image.save(out, optimize=True)
    return out


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).with_name("replay.png")
    path = main(target)
    print(f"wrote {path} ({path.stat().st_size} bytes)")
