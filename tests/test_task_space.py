"""Frame contacts and task-space laws through scenarios, the command line and examples.

Issue 13: the paper's scenario written in task space reproduces the joint-space run, the
UR5 and Panda press examples meet their objectives, and bad inputs are one line each.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from scara_pin import SimResult
from scara_pin.app.build import build
from scara_pin.app.cli import main
from scara_pin.app.runner import simulate_scenario
from scara_pin.app.scenario import load_scenario, packaged_scenarios

ROOT = Path(__file__).resolve().parent.parent
UR5_PRESS = ROOT / "examples" / "ur5_press.toml"


def _module(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# ------------------------------------------------------------------ SCARA equivalence
def test_task_space_paper_reproduces_the_paper_run():
    """paper_task_space.toml: a frame contact under the tool and the task-space force law
    on its normal give the joint-space run's contact force and d1 to 1e-9 (the normal is
    the d1 axis, the plane is reached at d1 = d0; measured 3e-12 N and 6e-15 m)."""
    assert "paper_task_space" in packaged_scenarios()
    runs = {}
    for name in ("paper", "paper_task_space"):
        scenario, path = load_scenario(name)
        runs[name] = simulate_scenario(scenario, path.parent, progress=False)
    (joint, js, _), (task, ts, built) = runs["paper"], runs["paper_task_space"]
    assert task.metadata.contacts[0]["frame"] == "link3"
    assert type(built.laws[1]).__name__ == "TaskSpaceForce"
    assert joint.t[-1] == pytest.approx(20.0)
    assert np.max(joint.contact_force) > 5.0  # the contact is made and pressed
    np.testing.assert_allclose(task.contact_force, joint.contact_force, rtol=0, atol=1e-9)
    np.testing.assert_allclose(task.q[:, 3], joint.q[:, 3], rtol=0, atol=1e-9)
    assert ts["final_force"] == pytest.approx(js["final_force"], abs=1e-9)
    assert ts["objectives"]["holds"] and js["objectives"]["holds"]


# ------------------------------------------------------------------ examples
@pytest.mark.parametrize("name", ["ur5_press", "panda_press"])
def test_press_scenario_holds_its_objectives(name, tmp_path):
    """The example TOMLs (shortened to 3 s: the force settles in 0.2 s) hold their own
    objectives, 1e-4 m of path and 0.05 N of normal force, with the figures written."""
    out = tmp_path / name
    code = main(["run", str(ROOT / "examples" / f"{name}.toml"), "--out", str(out),
                 "--set", "duration=3.0", "--no-replay", "--quiet"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["objectives"]["holds"], summary["objectives"]
    assert summary["objectives"]["tracking"]["joint"].startswith("path of")
    assert summary["steady_path_error"][0] <= 1e-4
    assert summary["steady_max_force_error"] <= 0.05
    assert summary["contact_losses"] == 0
    assert summary["first_contact_time"] > 0.0  # it starts above the table
    assert {"force.png", "path.png"} <= {p.name for p in out.iterdir()}
    sources = summary["plant_friction"]
    assert {v["source"] for v in sources["coulomb"].values()} == {"scenario"}
    assert {v["source"] for v in sources["viscous"].values()} == {"urdf"}


def test_panda_viscous_defaults_come_from_its_urdf():
    """The Panda's URDF gives <dynamics damping="0.003"> on the arm and 0.3 on the
    fingers (example-robot-data's panda.urdf); the scenario gives no viscous value."""
    scenario, path = load_scenario(str(ROOT / "examples" / "panda_press.toml"))
    built = build(scenario, path.parent)
    np.testing.assert_allclose(built.plant.viscous, [0.003] * 7 + [0.3, 0.3])
    assert set(built.plant.friction_sources["viscous"].values()) == {"urdf"}


@pytest.mark.parametrize("script", ["ur5_press.py", "panda_press.py"])
def test_press_example_scripts(script, tmp_path):
    """The scripts beside the TOMLs (library API only) meet the issue's targets."""
    module = _module(ROOT / "examples" / script)
    out = module.main(duration=2.0, out=tmp_path / "out")
    result, force_error, path_error = out[:3]
    assert result.success
    assert force_error <= 0.05
    assert path_error <= 1e-4
    assert (tmp_path / "out" / "path.png").stat().st_size > 0
    assert (tmp_path / "out" / "replay.html").stat().st_size > 0


# ------------------------------------------------------------------ bad input
def _edited(tmp_path: Path, old: str, new: str) -> Path:
    text = UR5_PRESS.read_text()
    assert old in text
    path = tmp_path / "scenario.toml"
    path.write_text(text.replace(old, new))
    return path


def _fails(capsys, path: Path, out: Path, *extra: str) -> str:
    code = main(["run", str(path), "--out", str(out), "--set", "duration=0.05",
                 "--no-replay", "--no-figures", "--quiet", *extra])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert not out.exists()  # nothing half-written
    return err


def test_unknown_frame_is_named_with_the_frames(tmp_path, capsys):
    path = _edited(tmp_path, 'contacts = [{ frame = "tool0"', 'contacts = [{ frame = "tool9"')
    err = _fails(capsys, path, tmp_path / "out")
    assert "tool9" in err and "frames are" in err and "tool0" in err


def test_zero_normal_is_refused(tmp_path, capsys):
    path = _edited(tmp_path, "normal = [0.0, 0.0, 1.0] }", "normal = [0.0, 0.0, 0.0] }")
    err = _fails(capsys, path, tmp_path / "out")
    assert "normal" in err and "zero" in err


def test_non_finite_normal_is_refused(tmp_path, capsys):
    path = _edited(tmp_path, "normal = [0.0, 0.0, 1.0] }", 'normal = [0.0, 0.0, nan] }')
    err = _fails(capsys, path, tmp_path / "out")
    assert "normal" in err and "finite" in err


def test_force_law_on_a_frame_without_contact(tmp_path, capsys):
    path = _edited(tmp_path, 'frame = "tool0"                # the plane',
                   'frame = "wrist_3_link"         # the plane')
    err = _fails(capsys, path, tmp_path / "out")
    assert "wrist_3_link" in err and "no contact" in err and "tool0" in err


def test_plane_out_of_reach_warns(tmp_path, capsys):
    """A table 5 m below the base: no configuration reaches it (the UR5 reaches ~0.9 m)."""
    path = _edited(tmp_path, "point = [0.43, 0.25, 0.42]", "point = [0.43, 0.25, -5.0]")
    code = main(["run", str(path), "--out", str(tmp_path / "out"), "--set", "duration=0.05",
                 "--no-replay", "--no-figures", "--quiet"])
    err = capsys.readouterr().err
    assert code == 0
    assert "warning: plant.contacts.0" in err and "never reaches its plane" in err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert any("never reaches" in w for w in summary["warnings"])


def test_rank_loss_is_named_where(tmp_path, capsys):
    """The UR5 with its elbow stretched (elbow_joint = 0) starts at a singularity of the
    position Jacobian: the run stops at t=0 naming the frame and the configuration."""
    path = _edited(tmp_path, 'q = [0.3, "-pi/2", "pi/2", "-pi/2", "-pi/2", 0.0]',
                   'q = [0.3, "-pi/2", 0.0, "-pi/2", "-pi/2", 0.0]')
    err = _fails(capsys, path, tmp_path / "out")
    assert "lost rank" in err and "tool0" in err and "t=0 s" in err


def test_orientation_choice_is_validated(tmp_path, capsys):
    path = _edited(tmp_path, 'orientation = "full"', 'orientation = "sideways"')
    err = _fails(capsys, path, tmp_path / "out")
    assert "controller.laws.0.hybrid.orientation" in err and "'full', 'normal' or 'none'" in err


def test_line_path_needs_one_end(tmp_path, capsys):
    path = _edited(tmp_path, 'path = { type = "circle", radius = 0.05, omega = 0.5 }',
                   'path = { type = "line", duration = 2.0 }')
    err = _fails(capsys, path, tmp_path / "out")
    assert "end" in err and "displacement" in err


def test_line_path_runs(tmp_path):
    """A 4 cm line along t1 in 2 s, then held: the path error stays within 1e-4 m."""
    path = _edited(tmp_path, 'path = { type = "circle", radius = 0.05, omega = 0.5 }',
                   'path = { type = "line", duration = 1.0, displacement = [0.04, 0.0, 0.0] }')
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--set", "duration=2.0",
                 "--no-replay", "--no-figures", "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steady_path_error"][0] <= 1e-4
    result = SimResult.load(out / "result.npz")
    moved = result["x_des"][-1] - result["x_des"][0]
    np.testing.assert_allclose(moved, [0.04, 0.0, 0.0], atol=1e-12)
    assert math.isclose(float(np.linalg.norm(result["x"][-1, :2] - result["x_des"][-1, :2])),
                        0.0, abs_tol=1e-4)
