"""docs/own_robot.md runs as written: its URDF and scenario, from another folder; and the
override it offers for scaling a link's whole inertial."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from scara_pin import OverrideError, RobotModel
from scara_pin.app.cli import main

GUIDE = Path(__file__).resolve().parents[1] / "docs" / "own_robot.md"


def block(language: str) -> str:
    """The first fenced code block of the guide in ``language``."""
    found = re.search(rf"```{language}\n(.*?)```", GUIDE.read_text(encoding="utf-8"), re.S)
    assert found, f"no ```{language} block in {GUIDE}"
    return found.group(1)


def test_the_guides_scenario_runs_from_another_folder(tmp_path, monkeypatch, capsys):
    robot = tmp_path / "robot"
    robot.mkdir()
    (robot / "arm.urdf").write_text(block("xml"))
    (robot / "arm.toml").write_text(block("toml"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # urdf = "arm.urdf" resolves from the TOML's folder
    assert main(["run", str(robot / "arm.toml"), "--set", "duration=1", "--no-replay",
                 "--out", str(tmp_path / "run")]) == 0
    out = capsys.readouterr().out
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["joint_names"] == ["shoulder", "elbow"]
    assert "objectives held" in out  # the guide's gains do hold in one second
    assert (tmp_path / "run" / "joint_shoulder.png").is_file()


def test_the_guide_says_what_is_true():
    text = GUIDE.read_text(encoding="utf-8")
    assert "4-panel" not in text and "5-panel" in text
    assert "q0 = model.configuration(" in text  # q0 is defined before it is used
    assert "--sample 7" in text and "scara-pin sweep" in text
    assert 'mimic="independent"' in text and '"*.inertial": "*1.3"' in text


def test_inertial_scales_mass_and_inertia_together():
    scara = RobotModel.scara()
    q = [0.1, 0.2, 0.3, 0.0]
    denser = scara.with_overrides({"*.inertial": "*1.3"})
    np.testing.assert_allclose(denser.mass_matrix(q), 1.3 * scara.mass_matrix(q), rtol=1e-12)
    heavier = scara.with_overrides({"*.mass": "*1.3"})
    ratio = np.diag(heavier.mass_matrix(q)) / np.diag(scara.mass_matrix(q))
    assert ratio[2] == pytest.approx(1.0)  # q3 sees I3 only: the mass alone leaves it
    assert ratio[3] == pytest.approx(1.3)  # d1 sees m3
    one = scara.with_overrides({"link3.inertial": "*2"})
    assert one.mass_matrix(q)[3, 3] == pytest.approx(2.0 * scara.mass_matrix(q)[3, 3])
    for bad in (2.0, "*-1", "*x", "2"):
        with pytest.raises(OverrideError, match="expected a scale"):
            scara.with_overrides({"link3.inertial": bad})
