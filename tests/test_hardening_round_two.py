"""Hardening, round two (issue 20): silent wrong numbers, misplaced files, messages that
name the cause, and what the console tells a new user.

Each test breaks one thing on purpose and checks what the user gets.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from scara_pin import (
    ModelError,
    Plant,
    RobotModel,
    RunMetadata,
    ScaraPinError,
    ShapeError,
    SimResult,
    simulate,
)
from scara_pin.app.cli import main
from scara_pin.app.metrics import verdict_line
from scara_pin.app.recording import keep_every, kept_rows
from scara_pin.app.runner import simulate_scenario
from scara_pin.app.scenario import load_scenario, validate_scenario
from scara_pin.control import Law
from scara_pin.controllers import ComputedTorquePD, SlidingModeTracker, Trajectory

Q0 = [math.pi / 4] * 3 + [0.0]


@pytest.fixture(scope="module")
def scara():
    return RobotModel.scara()


# ------------------------------------------------------------------ metrics from every step
def test_kept_rows_are_every_kth_and_the_last():
    assert kept_rows(11, 5).tolist() == [0, 5, 10]
    assert kept_rows(12, 5).tolist() == [0, 5, 10, 11]
    assert kept_rows(3, 400).tolist() == [0, 2]
    assert kept_rows(7, 1).tolist() == list(range(7))


@pytest.mark.parametrize("engine", ["reference", "compiled"])
def test_thinning_a_full_record_gives_the_rows_record_every_keeps(scara, engine):
    """keep_every(full, k) is bit for bit what simulate(record_every=k) records."""
    scenario, path = load_scenario("paper", ["duration=0.4"])
    from scara_pin.app.build import build

    built = build(scenario, path.parent)
    run = {"dt": 1e-3, "control_period": 1e-3, "engine": engine}
    full = simulate(built.plant, built.controller, built.q0, built.v0, 0.4, **run)
    for k in (3, 7, 400, 1000):
        thin = simulate(built.plant, built.controller, built.q0, built.v0, 0.4,
                        record_every=k, **run)
        made = keep_every(full, k)
        assert len(made) == len(thin)
        for name, arr in thin.arrays.items():
            assert np.array_equal(arr, made[name], equal_nan=True), (k, name)


@pytest.mark.parametrize("every", [7, 400, 30_000])
def test_metrics_do_not_depend_on_record_every(every):
    """The issue's case: record_every = 400 at 1 kHz reported first contact None (true
    0.545 s), peak force 0 N (true 38.85 N) and a reaching time of 0.4 s (true 0.063 s)."""
    scenario, path = load_scenario("paper", ["duration=2.0"])
    _, ref, _ = simulate_scenario(scenario, path.parent, progress=False)
    thin_sc, _ = load_scenario("paper", ["duration=2.0", f"record_every={every}"])
    result, thin, _ = simulate_scenario(thin_sc, path.parent, progress=False)
    assert ref["first_contact_time"] == pytest.approx(0.545)
    assert ref["peak_contact_force"] > 30.0
    for key in ("first_contact_time", "peak_contact_force", "reaching_time", "final_force",
                "tracking_rmse", "steady_max_abs_error", "force_settling_time",
                "steady_max_force_error", "contact_losses", "control_total_variation_per_s",
                "steps", "objectives"):
        assert thin[key] == ref[key], key
    assert thin["metrics_from"] == "every step"
    assert len(result) == len(kept_rows(2001, every))  # the result keeps what was asked


def test_when_the_full_record_does_not_fit_the_summary_says_so(monkeypatch):
    import scara_pin.app.runner as runner

    scenario, path = load_scenario("paper", ["duration=1.0", "record_every=100"])
    monkeypatch.setattr(runner, "_full_record_fits", lambda built, limit: False)
    result, summary, _ = simulate_scenario(scenario, path.parent, progress=False)
    assert summary["metrics_from"] == "one step in 100"
    assert any("one step in 100" in w and "missed" in w for w in summary["warnings"])
    assert len(result) == 11


# ------------------------------------------------------------------ misplaced files
@pytest.mark.parametrize("name", ["/elsewhere/x", "ur5 / press", "a\\b", "..", ".hidden",
                                  "", "tab\tname", "x" * 101])
def test_a_scenario_name_that_is_a_path_is_refused(tmp_path, capsys, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    code = main(["run", "paper", "--set", f"name={json.dumps(name)}", "--set", "duration=0.05",
                 "--quiet", "--no-replay", "--no-figures"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "at 'name'" in err
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").rglob("*"))


def test_a_path_name_suggests_a_plain_one():
    data = {"name": "ur5 / press", "duration": 1.0, "dt": 1e-3,
            "controller": {"laws": [{"type": "hold"}]}}
    with pytest.raises(ScaraPinError, match=r"e\.g\. 'ur5-press'"):
        validate_scenario(data)
    for ok in ("ur5 press", "paper_v2.1", "Ünïcode-name"):
        assert validate_scenario({**data, "name": ok}).name == ok


# ------------------------------------------------------------------ messages naming the cause
@pytest.mark.parametrize("q0", [["a", "b", "c", "d"], "abcd", [None] * 4, [object()] * 4])
def test_q0_that_is_not_numbers_is_named(scara, q0):
    with pytest.raises(ShapeError, match=r"^q0 must be 4 numbers"):
        simulate(Plant(scara), lambda t, q, v: np.zeros(4), q0, np.zeros(4), 0.01, dt=1e-3)
    with pytest.raises(ShapeError, match=r"^v0 must be 4 numbers"):
        simulate(Plant(scara), lambda t, q, v: np.zeros(4), Q0, q0, 0.01, dt=1e-3)


def test_a_law_built_on_another_robot_is_named(scara):
    ur5 = RobotModel.from_example_robot_data("ur5")
    law = ComputedTorquePD(ur5, Trajectory.constant(ur5.neutral()), kp=1.0, kd=1.0)
    with pytest.raises(ModelError) as err:
        simulate(Plant(scara), law, Q0, np.zeros(4), 0.01, dt=1e-3)
    text = str(err.value)
    assert "ComputedTorquePD" in text and "'ur5'" in text and "'scara'" in text
    assert "shoulder_pan_joint" in text and "'q1'" in text
    # a law on a perturbed model of the same robot (model mismatch) is fine
    nominal = scara.with_overrides({"link2.mass": "*1.2"})
    law = ComputedTorquePD(nominal, Trajectory.constant(Q0), kp=1.0, kd=1.0)
    assert simulate(Plant(scara), law, Q0, np.zeros(4), 0.01, dt=1e-3).success


class _Declares(Law):
    def __init__(self, state=None, log=None):
        self.state_shapes = state or {}
        self.log_shapes = log or {}

    def output(self, t, q, v, state, log):
        return np.zeros(4)


@pytest.mark.parametrize(("state", "log", "words"), [
    ({"x": (-1,)}, None, "_Declares.state_shapes['x'] is (-1,)"),
    (None, {"e": (4, -2)}, "_Declares.log_shapes['e'] is (4, -2)"),
    ({"x": (2.5,)}, None, "state_shapes['x'] is (2.5,)"),
    ({"x": "four"}, None, "state_shapes['x'] is 'four'"),
    ({3: (1,)}, None, "state_shapes[3]"),
])
def test_a_law_declaring_a_bad_shape_is_named(scara, state, log, words):
    with pytest.raises(ShapeError) as err:
        simulate(Plant(scara), _Declares(state, log), Q0, np.zeros(4), 0.01, dt=1e-3)
    assert words in str(err.value) and "whole numbers >= 0" in str(err.value)


def test_a_law_with_good_shapes_still_runs(scara):
    law = _Declares({"x": (4,), "m": (2, 2), "empty": ()}, {"e": 4})
    assert simulate(Plant(scara), law, Q0, np.zeros(4), 0.01, dt=1e-3).success


def test_a_law_with_no_joints_is_named(scara):
    with pytest.raises(ModelError, match=r"SlidingModeTracker: joints is empty; expected "
                                         r"at least one of \['q1'"):
        SlidingModeTracker(scara, Trajectory.constant([0.0]), joints=[], mu=1, lam=1, beta=1)


def test_joints_empty_in_a_scenario_is_one_line(tmp_path, capsys):
    code = main(["run", "paper", "--set", "controller.laws.0.joints=[]", "--quiet",
                 "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "controller.laws.0" in err and "joints is empty" in err
    assert "gain lam" not in err


# ------------------------------------------------------------------ result files
def _saved(tmp_path: Path) -> Path:
    scara = RobotModel.scara()
    r = simulate(Plant(scara), lambda t, q, v: np.zeros(4), Q0, np.zeros(4), 0.01, dt=1e-3)
    r.metadata = r.metadata.replace(scenario_name="x")
    folder = tmp_path / "run"
    folder.mkdir()
    r.save(folder / "result.npz")
    return folder


def _with_metadata(folder: Path, raw: bytes) -> None:
    path = folder / "result.npz"
    arrays = dict(np.load(path))
    arrays["__metadata__"] = np.frombuffer(raw, dtype=np.uint8)
    np.savez(path, **arrays)


@pytest.mark.parametrize(("raw", "words"), [
    (b"{not json", "its metadata is not JSON"),
    (b"\xff\xfe", "its metadata is not JSON"),
    (b"[1, 2]", "its metadata is JSON list, expected an object"),
    (b"42", "its metadata is JSON int, expected an object"),
    (b'{"joint_names": 3}', "metadata 'joint_names' is 3"),
    (b'{"log_names": ["a", 1]}', "metadata 'log_names'"),
    (b'{"metadata": "x"}', "expected a mapping"),
])
def test_replay_of_a_run_with_bad_metadata_is_one_line(tmp_path, capsys, raw, words):
    folder = _saved(tmp_path)
    _with_metadata(folder, raw)
    with pytest.raises(ScaraPinError) as exc:
        SimResult.load(folder / "result.npz")
    assert words in str(exc.value)
    code = main(["replay", str(folder), "--html", str(tmp_path / "r.html")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and words in err
    assert not (tmp_path / "r.html").exists()


@pytest.mark.parametrize("content", ["text", "pickle", "object-zip"])
def test_a_result_npz_that_is_not_one_never_advises_unpickling(tmp_path, capsys, content):
    folder = tmp_path / "run"
    folder.mkdir()
    path = folder / "result.npz"
    if content == "text":
        path.write_text("hello")
    elif content == "pickle":
        with open(path, "wb") as fh:
            np.save(fh, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    else:
        np.savez(path, a=np.array([{"a": 1}], dtype=object))
    with pytest.raises(ScaraPinError, match="is not a scara-pin result file") as err:
        SimResult.load(path)
    assert "allow_pickle" not in str(err.value) and "pickle.load" not in str(err.value)
    assert main(["replay", str(folder)]) == 2
    out = capsys.readouterr().err
    assert out.count("\n") == 1 and "allow_pickle" not in out


def test_a_good_result_still_loads(tmp_path):
    folder = _saved(tmp_path)
    loaded = SimResult.load(folder / "result.npz")
    assert loaded.metadata.scenario_name == "x" and len(loaded) == 11


# ------------------------------------------------------------------ the engine's reason
def test_simulate_auto_records_why_it_fell_back(scara, tmp_path):
    auto = simulate(Plant(scara), lambda t, q, v: np.zeros(4), Q0, np.zeros(4), 0.01,
                    dt=1e-3, engine="auto")
    assert auto.metadata.engine == "reference"
    assert auto.metadata.engine_reason and "controller" in auto.metadata.engine_reason
    auto.save(tmp_path / "r.npz")
    assert SimResult.load(tmp_path / "r.npz").metadata.engine_reason == \
        auto.metadata.engine_reason
    asked = simulate(Plant(scara), lambda t, q, v: np.zeros(4), Q0, np.zeros(4), 0.01,
                     dt=1e-3, engine="reference")
    assert asked.metadata.engine_reason is None
    law = ComputedTorquePD(scara, Trajectory.constant(Q0), kp=10.0, kd=1.0)
    compiled = simulate(Plant(scara), law, Q0, np.zeros(4), 0.01, dt=1e-3, engine="auto")
    assert compiled.metadata.engine == "compiled" and compiled.metadata.engine_reason is None
    assert RunMetadata.from_dict({"engine_reason": "x"}).engine_reason == "x"


# ------------------------------------------------------------------ what a new user sees
def test_the_console_says_whether_the_objectives_held(tmp_path, capsys):
    assert main(["paper", "--duration", "2", "--no-replay", "--no-figures",
                 "--out", str(tmp_path / "short")]) == 0
    out = capsys.readouterr().out
    (line,) = [x for x in out.splitlines() if x.startswith("objectives")]
    # 2 s: the force has not settled yet (it takes 5-7 s), the tracking has
    assert line.startswith("objectives NOT held (failed: force, contact)")
    assert "tracking" in line and "<= tolerance 0.01" in line and "(d1) > tolerance 0.1 N" in line
    assert "contact lost (d1)" in line
    summary = json.loads((tmp_path / "short" / "summary.json").read_text())
    assert summary["objectives"]["failed"] == ["force", "contact"]


def test_the_verdict_line_for_each_case():
    held = {"holds": True, "failed": [],
            "tracking": {"tolerance": 0.01, "worst": 0.0034, "joint": "q3", "holds": True},
            "force": {"tolerance": 0.1, "worst": 0.0066, "joint": "d1", "holds": True},
            "contact": {"holds": True, "lost": []}}
    line = verdict_line(held)
    assert line.startswith("objectives held: ") and "0.0034 (q3) <= tolerance 0.01" in line
    assert "0.0066 N (d1) <= tolerance 0.1 N" in line and "contact kept" in line
    none = {"holds": False, "failed": ["ran to the end"],
            "tracking": {"tolerance": None, "worst": None, "joint": None, "holds": False},
            "force": {"tolerance": None, "worst": None, "joint": None, "holds": False},
            "contact": {"holds": False, "lost": []}}
    assert "did not reach its final time" in verdict_line(none)
    assert "failed: ran to the end" in verdict_line(none)
    no_force = {**held, "force": {"tolerance": 0.1, "worst": None, "joint": None,
                                  "holds": True}}
    assert "force not measured (no force law)" in verdict_line(no_force)
    assert "contact" not in verdict_line(no_force).split("force not measured")[1]
    assert verdict_line(None) == "objectives: not judged"


def test_a_tool_starting_inside_its_surface_is_warned(tmp_path, capsys):
    code = main(["run", "examples/ur5_press.toml" if Path("examples").is_dir() else
                 str(Path(__file__).parents[1] / "examples" / "ur5_press.toml"),
                 "--set", "plant.contacts.0.plane.normal=[0, 0, -1]", "--set", "duration=0.02",
                 "--quiet", "--no-replay", "--no-figures", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 0
    assert "frame 'tool0' starts inside its surface" in err and "normal [0.0, 0.0, -1.0]" in err
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert any("starts inside its surface" in w for w in summary["warnings"])


def test_an_initial_position_outside_the_limits_is_warned(tmp_path, capsys):
    assert main(["paper", "--set", "initial.q=[4.0, 0.7, 0.7, 0.0]", "--duration", "0.02",
                 "--quiet", "--no-replay", "--no-figures", "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err
    assert "joint 'q1' starts at 4, outside its limits [-3.14159, 3.14159]" in err
    assert "q2" not in err


def test_the_paper_run_has_no_warning(tmp_path, capsys):
    assert main(["paper", "--duration", "0.02", "--quiet", "--no-replay", "--no-figures",
                 "--out", str(tmp_path / "o")]) == 0
    assert "warning" not in capsys.readouterr().err


@pytest.mark.parametrize("sets", [["seed=-1"],
                                  ["plant.disturbance.elbow_joint.seed_offset=-5"]])
def test_a_negative_seed_is_one_line_not_a_traceback(tmp_path, capsys, sets):
    ur5 = Path(__file__).resolve().parents[1] / "examples" / "ur5.toml"  # a noise signal
    args = [x for s in sets for x in ("--set", s)]
    assert main(["run", str(ur5), *args, "--set", "duration=0.02", "--quiet",
                 "--no-replay", "--no-figures", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "whole number >= 0" in err


def test_start_warnings_are_said_before_the_run_and_once(tmp_path, capsys, monkeypatch):
    import scara_pin.app.runner as runner

    seen_before = []
    real = runner.simulate

    def spy(*args, **kwargs):
        seen_before.append(capsys.readouterr().err)
        return real(*args, **kwargs)

    monkeypatch.setattr(runner, "simulate", spy)
    assert main(["paper", "--set", "initial.q=[4.0, 0.7, 0.7, 0.0]", "--duration", "0.02",
                 "--quiet", "--no-replay", "--no-figures", "--out", str(tmp_path / "o")]) == 0
    assert "joint 'q1' starts at 4" in seen_before[0]  # before the simulation started
    assert "starts at 4" not in capsys.readouterr().err  # and not said again after it
