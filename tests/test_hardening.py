"""Bad input, faults and runaway resources: a one-line error, no finished result lost.

Each test breaks one thing on purpose (a NaN torque, a full disk, a figure that fails, a
run too large for memory, SIGTERM, ...) and checks what the user gets.
"""

from __future__ import annotations

import errno
import json
import math
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import scara_pin.app.runner as runner
from scara_pin import (
    CoulombFriction,
    Plant,
    ResourceError,
    RobotModel,
    ShapeError,
    SimResult,
    SimulationDiverged,
    Sinusoid,
    simulate,
)
from scara_pin.app.cli import main
from scara_pin.app.scenario import load_scenario
from scara_pin.controllers import ComputedTorquePD, Trajectory

Q0 = [math.pi / 4] * 3 + [0.0]


@pytest.fixture(scope="module")
def scara():
    return RobotModel.scara()


def friction_plant(model, disturbance=None):
    return Plant(model, CoulombFriction([0.2, 0.1, 0.1, 0.1]), disturbance=disturbance)


# ------------------------------------------------------------------ NaN from any source
def test_a_nan_torque_with_friction_is_a_divergence_with_the_partial_result(scara):
    def law(t, q, v):
        return np.full(4, np.nan) if t >= 0.05 else scara.gravity(q)

    with pytest.raises(SimulationDiverged, match=r"t=0\.05 s: the controller returned "
                                                 r"tau\[0\] = nan for joint 'q1'") as err:
        simulate(friction_plant(scara), law, Q0, np.zeros(4), 1.0, dt=1e-3)
    partial = err.value.result
    assert partial is not None and not partial.success
    assert len(partial) == 50 and partial.t[-1] == pytest.approx(0.049)
    assert np.all(np.isfinite(partial.q))


def test_a_nan_disturbance_is_caught_the_same_way(scara):
    plant = friction_plant(scara, lambda t: np.array([np.nan if t > 0.02 else 0.0, 0, 0, 0]))
    with pytest.raises(SimulationDiverged) as err:
        simulate(plant, lambda t, q, v: np.zeros(4), Q0, np.zeros(4), 1.0, dt=1e-3)
    assert err.value.result is not None and len(err.value.result) > 10


# ------------------------------------------------------------------ wrong shapes, types
def test_plant_step_and_laws_name_the_bad_argument(scara):
    plant = Plant(scara)
    with pytest.raises(ShapeError, match=r"Plant\.step: q must have shape \(4,\), got \(3,\)"):
        plant.step(0.0, np.zeros(3), np.zeros(4), np.zeros(4), 1e-3)
    with pytest.raises(ShapeError, match=r"Plant\.step: tau must be a vector of numbers"):
        plant.step(0.0, np.zeros(4), np.zeros(4), "torque", 1e-3)
    q_next, *_ = plant.step(0.0, [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0], 1e-3)  # lists
    assert q_next.shape == (4,)
    law = ComputedTorquePD(scara, Trajectory.constant([0.0] * 4), kp=1.0, kd=1.0)
    assert np.array_equal(law(0.0, [0.1, 0, 0, 0], [0, 0, 0, 0]),
                          law(0.0, np.array([0.1, 0, 0, 0]), np.zeros(4)))
    with pytest.raises(ShapeError, match=r"ComputedTorquePD: q must have shape \(4,\), "
                                         r"got \(3,\)"):
        law(0.0, [0.0, 0.0, 0.0], np.zeros(4))
    with pytest.raises(ShapeError, match=r"ComputedTorquePD: v has non-finite entries"):
        law(0.0, np.zeros(4), [0.0, np.inf, 0.0, 0.0])


# ------------------------------------------------------------------ memory and long runs
def test_record_every_keeps_every_kth_row_of_the_same_run(scara):
    plant = friction_plant(scara, {"q1": Sinusoid(0.3)})
    law = ComputedTorquePD(scara, Trajectory.constant([0.1, 0.2, 0.3, 0.0]), kp=50, kd=10)
    full = simulate(plant, law, Q0, np.zeros(4), 0.105, dt=1e-3)
    thin = simulate(plant, law, Q0, np.zeros(4), 0.105, dt=1e-3, record_every=10)
    rows = [*range(0, 106, 10), 105]  # every 10th step, and the last
    assert len(thin) == len(rows) == 12
    for name, arr in thin.arrays.items():
        assert np.array_equal(arr, full[name][rows], equal_nan=True), name


def test_a_run_too_large_for_memory_is_refused_before_it_starts(scara):
    calls = []
    with pytest.raises(ResourceError, match=r"1,000,000 steps .* would hold .* GB, over the "
                                            r"limit .*\(record_every\)") as err:
        simulate(Plant(scara), lambda t, q, v: calls.append(t) or np.zeros(4), Q0,
                 np.zeros(4), 1000.0, dt=1e-3, memory_limit=1e6)
    assert calls == [] and err.value.needed > 1e6 == err.value.limit


def test_the_command_line_names_the_keys_and_the_estimate(tmp_path, capsys):
    out = tmp_path / "big"
    code = main(["paper", "--duration", "1e4", "--max-memory", "0.5", "--out", str(out),
                 "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "duration=10000 s at dt=0.001 s is 10,000,000 steps" in err
    assert "record_every" in err and "--max-memory" in err and "0.5 GB" in err
    assert not out.exists() and not list(tmp_path.iterdir())  # nothing half-written


# ------------------------------------------------------------------ finished work kept
def test_a_failing_figure_keeps_the_result_and_says_so(tmp_path, capsys, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("the figure writer broke")

    from scara_pin.viz import figures

    monkeypatch.setattr(figures, "write_figures", broken)  # here and in the figure processes
    out = tmp_path / "kept"
    code = main(["paper", "--duration", "0.2", "--no-replay", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert f"result is kept in '{out}'" in err and "figures failed: the figure writer" in err
    assert SimResult.load(out / "result.npz").success
    summary = json.loads((out / "summary.json").read_text())
    assert summary["postprocessing_errors"] == {"figures": "the figure writer broke"}
    assert summary["files"] == ["result.npz"]


def test_a_full_disk_is_one_line_and_leaves_nothing(tmp_path, capsys, monkeypatch):
    def full(self, path):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(SimResult, "save", full)
    code = main(["paper", "--duration", "0.1", "--out", str(tmp_path / "r"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "No space left on device" in err
    assert list(tmp_path.iterdir()) == []  # no temporary folder either


def test_an_output_location_that_cannot_be_written(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    code = main(["paper", "--duration", "0.1", "--out", str(blocker / "run"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "a-file" in err


def test_runs_started_at_the_same_time_get_their_own_folders(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "_default_folder", lambda name: tmp_path / f"{name}-same")
    scenario, path = load_scenario("paper", ["duration=0.3"])
    outs, errors = [], []

    def one() -> None:
        try:
            outs.append(runner.run_scenario(scenario, path.parent, figures=False,
                                            replay=False, progress=False).folder)
        except Exception as exc:
            errors.append(exc)

    threads = [threading.Thread(target=one) for _ in range(3)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert errors == []
    assert sorted(p.name for p in outs) == ["paper-same", "paper-same-2", "paper-same-3"]
    assert all((p / "result.npz").is_file() for p in outs)


# ------------------------------------------------------------------ signals
def test_sigterm_stops_a_run_and_leaves_no_temporary_folder(tmp_path):
    out = tmp_path / "long"
    proc = subprocess.Popen(
        [sys.executable, "-m", "scara_pin.app.cli", "paper", "--duration", "200",
         "--out", str(out), "--quiet", "--no-replay"],
        cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not any(tmp_path.glob(".long.*")) and time.monotonic() < deadline:
        time.sleep(0.1)  # the temporary result folder exists once the run has begun
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert err.strip().endswith("scara-pin: terminated")
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ the command line
def test_the_command_line_explains_itself(capsys):
    assert main([]) == 0  # 'scara-pin' alone lists its commands
    text = capsys.readouterr().out
    for command in ("paper", "run", "replay", "check-gains", "sweep"):
        assert command in text
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out.startswith("scara-pin 0.")
    for command in ("paper", "run", "replay", "check-gains", "sweep"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = capsys.readouterr().out
        assert "examples:\n  scara-pin " + command in text
        options = [line for line in text.split("options:")[1].split("examples:")[0]
                   .split("\n  -") if line.strip() and not line.startswith("h, --help")]
        for opt in options:  # every option says its default
            assert "default" in " ".join(opt.split()), (command, opt)


def test_check_gains_exit_status_is_documented():
    text = subprocess.run([sys.executable, "-m", "scara_pin.app.cli", "check-gains", "--help"],
                          capture_output=True, text=True, check=True).stdout
    assert "exit status 1 when one fails, 0 when all hold" in " ".join(text.split())


def test_replay_html_does_not_overwrite_another_file_unless_forced(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["paper", "--duration", "0.2", "--no-replay", "--no-figures", "--out",
                 str(run), "--quiet"]) == 0
    notes = tmp_path / "notes.html"
    notes.write_text("<html><body>my notes</body></html>")
    capsys.readouterr()
    assert main(["replay", str(run), "--html", str(notes)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "notes.html" in err and "--force" in err
    assert notes.read_text() == "<html><body>my notes</body></html>"
    assert main(["replay", str(run), "--html", str(notes), "--force"]) == 0
    assert "my notes" not in notes.read_text()
    assert main(["replay", str(run), "--html", str(notes)]) == 0  # a replay: replaced
