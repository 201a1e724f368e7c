"""The paper end to end, scenario validation and the command line's errors."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from scara_pin import SimResult
from scara_pin.app.build import build
from scara_pin.app.cli import main
from scara_pin.app.scenario import load_scenario, packaged_scenarios
from scara_pin.app.setlang import apply_set
from scara_pin.errors import ScenarioError

SUMMARY_KEYS = {
    "scenario", "discretization", "dt", "control_period", "duration", "steps", "wall_time_s",
    "tracking_rmse", "steady_max_abs_error", "reaching_time", "reaching_time_bound",
    "first_contact_time", "peak_contact_force", "force_settling_time", "final_force",
    "contact_losses", "control_total_variation_per_s", "sliding_conditions", "versions",
    "seed",
}
FILES = {"result.npz", "summary.json", "fig3_q1.png", "fig4_q2.png", "fig5_q3.png",
         "fig6_d1.png", "fig7_force.png", "replay.html"}


def test_packaged_paper_scenario_validates():
    assert "paper" in packaged_scenarios()
    scenario, path = load_scenario("paper")
    assert path.name == "paper.toml"
    # Section IV values, read back through the schema
    laws = scenario.controller.laws
    assert laws[0].mu == [5.0, 20.0, 30.0] and laws[0].beta == [0.6, 0.6, 0.7]
    assert laws[0].trajectory.phase[1] == pytest.approx(math.pi / 2)
    assert laws[1].f_desired == 5.0 and laws[1].s0 == 0.1
    assert scenario.initial.q[:3] == [pytest.approx(math.pi / 4)] * 3
    built = build(scenario)
    assert built.plant.alpha.tolist() == [0.2, 0.1, 0.1, 0.1]
    assert built.plant.contacts[0].k == 500.0


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "paper-short"
    code = main(["paper", "--duration", "2", "--out", str(out), "--quiet"])
    assert code == 0
    return out


def test_short_paper_run_writes_every_file(short_run):
    assert {p.name for p in short_run.iterdir()} == FILES
    summary = json.loads((short_run / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary["scenario"] == "paper" and summary["discretization"] == "implicit"
    assert summary["duration"] == pytest.approx(2.0) and summary["steps"] == 2000
    assert len(summary["tracking_rmse"]) == 3 and len(summary["steady_max_abs_error"]) == 3
    assert len(summary["control_total_variation_per_s"]) == 4
    assert summary["seed"] == 0 and "pin" in summary["versions"]
    names = [c["name"] for c in summary["sliding_conditions"]["checks"]]
    assert any(n.startswith("paper eigenvalue condition") for n in names)


def test_short_paper_run_values_plausible(short_run):
    summary = json.loads((short_run / "summary.json").read_text())
    res = SimResult.load(short_run / "result.npz")
    f = res.contact_force[:, 0]
    d1 = res.q[:, 3]
    t_contact = summary["first_contact_time"]
    assert t_contact is not None and 0.0 < t_contact < 2.0
    assert np.all(f[res.t < t_contact] == 0.0)  # no force before first contact
    assert np.all(d1[res.t < t_contact] < 0.5)  # gravity pulls d1 down to d0 = 0.5
    assert d1[res.t == t_contact][0] >= 0.5
    assert summary["peak_contact_force"] == pytest.approx(f.max())
    # the tracker has reached its surface well within 2 s and the error has shrunk
    assert summary["reaching_time"] is not None and summary["reaching_time"] < 1.0
    assert max(summary["steady_max_abs_error"]) < 0.05


def test_compare_overlays_both_laws(tmp_path):
    out = tmp_path / "cmp"
    assert main(["paper", "--duration", "1", "--compare", "--no-replay", "--out", str(out),
                 "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["compare"]["discretization"] == "explicit"
    assert (out / "result_explicit.npz").is_file()
    ex = SimResult.load(out / "result_explicit.npz")
    assert ex.metadata.discretization == "explicit"


def test_check_gains_command(capsys):
    # the paper's gains fail two conditions (README, "scara-pin check-gains"): exit 1
    assert main(["check-gains"]) == 1
    text = capsys.readouterr().out
    assert "paper eigenvalue condition (q1,q2,q3) FAILS" in text
    assert "equivalent control (unit_vector, q1,q2,q3) FAILS" in text
    assert "force beta > A+B (d1)" in text and "holds" in text
    # with no disturbance nor friction to reject every condition holds: exit 0
    assert main(["check-gains", "--set", "bounds.disturbance=0",
                 "--set", "bounds.friction=0"]) == 0
    assert "FAILS" not in capsys.readouterr().out


def test_run_with_set_and_explicit(tmp_path):
    out = tmp_path / "r"
    assert main(["run", "paper", "--set", "duration=0.5", "--set",
                 'controller.discretization="explicit"', "--no-replay", "--no-figures",
                 "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["discretization"] == "explicit" and summary["steps"] == 500


def test_apply_set_overrides_keep_dots():
    data = apply_set({"plant": {}}, "plant.overrides.link3.mass=0.3")
    assert data == {"plant": {"overrides": {"link3.mass": 0.3}}}
    data = apply_set({"controller": {"laws": [{"beta": 1}]}}, "controller.laws.0.beta=[1, 2]")
    assert data["controller"]["laws"][0]["beta"] == [1, 2]


BAD = [
    (["--set", "dt=-1"], "at 'dt': must be > 0, got -1"),
    (["--set", "plant.frction=1"], "unknown key 'frction'; keys are ['contacts'"),
    (["--set", "duration=\"long\""], "at 'duration'"),
    (["--set", "controller.laws.0.switching=\"bang\""], "Input should be 'unit_vector'"),
    (["--set", "controller.laws.0.mu=[1, 2]"], "gain mu: expected a number or 3 values"),
    (["--set", "plant.friction.q9=0.1"], "no joint 'q9'"),
    (["--set", "plant.overrides.link9.mass=1"], "no link or joint named 'link9'"),
    (["--set", "control_period=0.0015"], "not a whole multiple of dt"),
    (["--set", "robot.urdf=\"nope.urdf\""], "neither 'scara'"),
    (["--set", "nodot"], "expected KEY=VALUE"),
    (["--set", "controller.laws.7.beta=1"], "'7' is not an index"),
    (["--dt", "0.05"], "largest safe step"),
]


@pytest.mark.parametrize(("extra", "message"), BAD)
def test_bad_input_one_line_exit_2(tmp_path, capsys, extra, message):
    out = tmp_path / "never"
    code = main(["paper", "--duration", "0.2", "--no-replay", "--out", str(out), *extra])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("scara-pin: error: "), err
    assert message in err, err
    assert "Traceback" not in err
    assert not out.exists() and not list(tmp_path.iterdir())  # nothing half-written


def test_missing_and_malformed_scenario_files(tmp_path, capsys):
    assert main(["run", str(tmp_path / "none.toml")]) == 2
    assert "does not exist" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\nduration = \n")
    assert main(["run", str(bad)]) == 2
    assert "is not valid TOML" in capsys.readouterr().err
    with pytest.raises(ScenarioError, match="no packaged scenario 'papr'"):
        load_scenario("papr")


def test_existing_output_folder_refused(tmp_path, capsys):
    out = tmp_path / "exists"
    out.mkdir()
    assert main(["paper", "--duration", "0.1", "--out", str(out)]) == 2
    assert "already exists" in capsys.readouterr().err


def test_an_existing_output_folder_is_refused_before_the_heavy_imports(tmp_path):
    # said at once (0.2 s), not after numpy, Pinocchio and numba are imported (1-2 s)
    out = tmp_path / "exists"
    out.mkdir()
    code = ("import sys\n"
            "from scara_pin.app.cli import main\n"
            f"status = main(['paper', '--out', {str(out)!r}])\n"
            "heavy = [m for m in ('numpy', 'pinocchio', 'numba', 'matplotlib') "
            "if m in sys.modules]\n"
            "print(status, heavy)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.stdout.strip() == "2 []", proc.stdout + proc.stderr
    assert proc.stderr.strip() == (f"scara-pin: error: output folder '{out}' already exists; "
                                   "choose another --out or remove it")


def test_usage_error_is_one_line(capsys):
    with pytest.raises(SystemExit) as info:
        main(["paper", "--discretization", "sideways"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "invalid choice" in err


def test_console_script_installed(tmp_path):
    exe = shutil.which("scara-pin") or str(Path(sys.executable).parent / "scara-pin")
    proc = subprocess.run([exe, "run", str(tmp_path / "x.toml")], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "does not exist" in proc.stderr


def test_replay_command_rebuilds_html(short_run, tmp_path):
    html = tmp_path / "again.html"
    assert main(["replay", str(short_run), "--html", str(html)]) == 0
    assert html.stat().st_size > 100_000


@pytest.mark.parametrize("stop, code, word", [
    ("terminated", 143, "terminated"), ("interrupted", 130, "interrupted")])
def test_a_stop_that_a_library_masks_is_still_reported_as_the_stop(monkeypatch, capsys,
                                                                    stop, code, word):
    """SIGTERM or Ctrl-C landing inside a library's clean-up that then fails with an error
    of its own (seen in CI: optuna's trial bookkeeping, interrupted in a database commit,
    raised UnboundLocalError): the command still exits as stopped, not with a traceback."""
    import scara_pin.app.cli as cli

    def check_gains(args):
        try:
            raise cli.Terminated() if stop == "terminated" else KeyboardInterrupt()
        finally:
            updated_state  # noqa: F821, B018 - the library's own bug, as optuna's
    monkeypatch.setattr(cli, "_do_check_gains", check_gains)
    assert cli.main(["check-gains", "paper"]) == code
    assert capsys.readouterr().err.strip().endswith(f"scara-pin: {word}")
    # an error that was not raised while stopping is not taken for a stop
    monkeypatch.setattr(cli, "_do_check_gains", lambda args: updated_state)  # noqa: F821
    with pytest.raises(NameError):
        cli.main(["check-gains", "paper"])


def test_an_error_made_of_a_stop_on_purpose_keeps_its_message(monkeypatch, capsys):
    """``raise ScaraPinError(...) from None`` while handling Ctrl-C: the project's own
    message, exit 2, not 'interrupted'."""
    import scara_pin.app.cli as cli

    def check_gains(args):
        try:
            raise KeyboardInterrupt()
        except KeyboardInterrupt:
            raise ScenarioError("stopped while reading: run it again") from None
    monkeypatch.setattr(cli, "_do_check_gains", check_gains)
    assert cli.main(["check-gains", "paper"]) == 2
    assert "stopped while reading" in capsys.readouterr().err


def test_a_refused_run_leaves_no_drawing_process(tmp_path, capsys):
    """The command line starts the drawing processes before it reads the scenario: a run
    refused after that (its folder exists, its scenario is wrong) stops them."""
    import multiprocessing

    before = set(multiprocessing.active_children())  # another test's, if any
    out = tmp_path / "exists"
    out.mkdir()
    assert main(["paper", "--duration", "0.1", "--out", str(out)]) == 2
    assert main(["paper", "--set", "duration=-1", "--out", str(tmp_path / "new")]) == 2
    assert "already exists" in capsys.readouterr().err
    assert set(multiprocessing.active_children()) - before == set()
