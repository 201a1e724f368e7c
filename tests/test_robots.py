"""Beyond the SCARA: the UR5 and the Panda, model mismatch, and the examples."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from scara_pin import ModelError, OverrideError, RobotModel
from scara_pin.app.cli import main
from scara_pin.controllers import SlidingModeTracker, Trajectory

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load_example(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_ur5_scenario_converges_within_sampling_bound(tmp_path):
    out = tmp_path / "ur5"
    assert main(["run", str(EXAMPLES / "ur5.toml"), "--set", "duration=4", "--no-replay",
                 "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    names = summary["joint_names"]
    assert summary["tracked_joints"] == names  # three tracked, the wrist held
    assert {f.name for f in out.iterdir()} >= {f"joint_{n}.png" for n in names}
    # in sliding, |s| <= band (one sample's motion of s, from dt and the bounds A + B)
    # and e follows edot = -mu e, so |e| <= band / mu once the transient has decayed
    mu = 10.0
    for i in range(3):
        assert summary["steady_max_abs_error"][i] <= summary["sampling_band"][i] / mu
    assert max(summary["steady_max_abs_error"][:3]) < 1e-3


def test_ur5_example_runs_and_replays(tmp_path):
    result = load_example("ur5_sliding_mode").main(duration=2.0, out=tmp_path)
    assert (tmp_path / "replay.html").stat().st_size > 1_000_000  # meshes embedded
    assert result.success and result.q.shape == (2001, 6)


def test_panda_mismatch_sliding_mode_robust_pd_not(tmp_path):
    steady = load_example("panda_mismatch").main(duration=3.0, out=tmp_path)
    assert (tmp_path / "errors.png").is_file()
    smc0, smc30 = steady[("sliding_mode", 0.0)], steady[("sliding_mode", 0.3)]
    pd0, pd30 = steady[("pd", 0.0)], steady[("pd", 0.3)]
    assert smc30 <= 2 * smc0, (smc0, smc30)
    assert pd30 > 2 * pd0, (pd0, pd30)  # 0.0123 -> 0.0302 rad RMS when written
    assert smc30 < pd30 / 100


def test_panda_scenario_reports_mismatch(tmp_path):
    out = tmp_path / "panda"
    assert main(["run", str(EXAMPLES / "panda_mismatch.toml"), "--set", "duration=0.5",
                 "--set", "controller.overrides.panda_link3.mass=3.0", "--no-replay",
                 "--no-figures", "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["model_mismatch"]["*.mass"] == {"plant": "*1.3", "controller": "urdf"}
    assert summary["model_mismatch"]["panda_link3.mass"] == {"plant": "urdf", "controller": 3.0}


def test_unknown_link_or_joint_named_with_those_that_exist(capsys, tmp_path):
    with pytest.raises(OverrideError, match=r"no link or joint named 'forearm'.*"
                                             r"'forearm_link'"):
        RobotModel.from_example_robot_data("ur5", {"forearm.mass": 1.0})
    ur5 = RobotModel.from_example_robot_data("ur5")
    with pytest.raises(ModelError, match=r"no joint 'elbow'.*'elbow_joint'"):
        SlidingModeTracker(ur5, Trajectory.constant([0.0]), joints=["elbow"], mu=1, lam=1,
                           beta=1)
    code = main(["run", str(EXAMPLES / "ur5.toml"), "--set",
                 'controller.laws.0.joints=["shoulder_pan_joint", "elbo", "elbow_joint"]',
                 "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert code == 2 and "no joint 'elbo'" in err and "'wrist_1_joint'" in err


def test_gravity_through_nonlinear_effects_for_every_robot():
    """The law compensates g(q) through C v + g: at rest on the trajectory, with zero
    error, the tracker's torque is exactly the gravity torque (plus no switching)."""
    for name in ("ur5", "panda"):
        model = RobotModel.from_example_robot_data(name, mimic="independent")
        q = model.neutral() + 0.1
        law = SlidingModeTracker(model, Trajectory.constant(q), mu=1.0, lam=1.0, beta=1.0,
                                 switching="boundary_layer", boundary_layer=1.0)
        tau = law(0.0, q, np.zeros(model.nv))
        assert np.allclose(tau, model.gravity(q), rtol=1e-12, atol=1e-12)
        assert np.max(np.abs(model.gravity(q))) > 1.0
