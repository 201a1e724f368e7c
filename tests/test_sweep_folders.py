"""A sweep's folder and size (issue 20): nothing of the user's overwritten, one sweep at a
time per folder with a lock that a killed sweep does not leave stuck, and every size or
distribution that cannot be drawn refused before anything is drawn or allocated."""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from scara_pin.app.cli import main
from scara_pin.app.sweep import (
    MAX_GRID_POINTS,
    MAX_SAMPLES,
    Distribution,
    check_plan_size,
    parse_vary,
    plan_sweep,
    run_sweep,
)
from scara_pin.app.sweep.folder import LOCK_NAME, check_sweep_folder, sweep_lock
from scara_pin.app.sweep.sample import rerun_sample, sample_assignments
from scara_pin.errors import ScaraPinError, ScenarioError

SETS = ("duration=0.3",)
VARY = "plant.friction.q3=uniform(0.05,0.3)"


def small_plan(samples=2, seed=0):
    return plan_sweep("paper", [parse_vary(VARY)], samples=samples, seed=seed, sets=SETS)


# ------------------------------------------------------------------ the folder
def test_a_folder_with_the_users_files_is_refused_and_left_alone(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "report.txt").write_text("my own report\n")
    (out / "table.csv").write_text("a,b\n1,2\n")
    code = main(["sweep", "paper", "--samples", "2", "--vary", VARY, "--set", SETS[0],
                 "--out", str(out), "--quiet", "--workers", "1"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "is not a sweep folder" in err and "report.txt, table.csv would be overwritten" in err
    assert "--force" in err
    assert (out / "report.txt").read_text() == "my own report\n"
    assert sorted(p.name for p in out.iterdir()) == ["report.txt", "table.csv"]


def test_force_writes_into_a_folder_with_other_files(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.md").write_text("keep me\n")
    with cf.ThreadPoolExecutor(2) as ex:
        rows = run_sweep(small_plan(), out, executor=ex, progress=False, force=True)
    assert len(rows) == 2 and (out / "table.csv").is_file()
    assert (out / "notes.md").read_text() == "keep me\n"


def test_another_sweeps_folder_is_refused_even_with_force(tmp_path):
    out = tmp_path / "s"
    with cf.ThreadPoolExecutor(2) as ex:
        run_sweep(small_plan(), out, executor=ex, progress=False)
        with pytest.raises(ScaraPinError, match="holds another sweep"):
            run_sweep(small_plan(seed=5), out, executor=ex, progress=False, force=True)


def test_an_empty_or_new_folder_and_a_resume_are_fine(tmp_path):
    plan = small_plan()
    (tmp_path / "empty").mkdir()
    check_sweep_folder(tmp_path / "empty", plan.to_json())
    check_sweep_folder(tmp_path / "new", plan.to_json())
    (tmp_path / "file").write_text("x")
    with pytest.raises(ScaraPinError, match="is a file"):
        check_sweep_folder(tmp_path / "file", plan.to_json())


def test_a_refused_sweep_leaves_no_folder(tmp_path):
    out = tmp_path / "big"
    with pytest.raises(ScaraPinError):  # the memory check, inside the lock
        run_sweep(small_plan(), out, workers=1, progress=False, memory_limit=10.0)
    assert not out.exists()


# ------------------------------------------------------------------ one sweep at a time
HOLDER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from scara_pin.app.sweep.folder import sweep_lock
    with sweep_lock(Path(sys.argv[1])):
        print("locked", flush=True)
        time.sleep(600)
""")


def _holder(out):
    out.mkdir(exist_ok=True)
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(out)], stdout=subprocess.PIPE,
                            text=True)
    assert proc.stdout.readline().strip() == "locked"
    return proc


def test_a_second_sweep_into_the_same_folder_is_refused(tmp_path):
    out = tmp_path / "s"
    holder = _holder(out)
    try:
        with pytest.raises(ScaraPinError) as err, cf.ThreadPoolExecutor(2) as ex:
            run_sweep(small_plan(), out, executor=ex, progress=False)
        assert "another sweep is running" in str(err.value)
        assert f"process {holder.pid}" in str(err.value)
        assert not (out / "samples.jsonl").exists()  # it ran nothing
    finally:
        holder.kill()
        holder.wait()


def test_a_killed_sweep_leaves_no_stuck_lock(tmp_path):
    out = tmp_path / "s"
    holder = _holder(out)
    os.kill(holder.pid, signal.SIGKILL)  # as kill -9 would
    holder.wait()
    assert (out / LOCK_NAME).exists()  # the file stays; the lock does not
    with cf.ThreadPoolExecutor(2) as ex:
        rows = run_sweep(small_plan(), out, executor=ex, progress=False)
    assert [r["index"] for r in rows] == [0, 1]
    lines = (out / "samples.jsonl").read_text().splitlines()
    assert sorted(json.loads(x)["index"] for x in lines) == [0, 1]  # each index once


def test_the_lock_is_exclusive_within_a_process_too(tmp_path):
    with sweep_lock(tmp_path):
        with pytest.raises(ScaraPinError, match=f"process {os.getpid()}"), \
                sweep_lock(tmp_path):
            pass
    with sweep_lock(tmp_path):  # released on leaving
        pass


def test_two_sweeps_started_together_run_each_sample_once(tmp_path):
    out = tmp_path / "s"
    cmd = [sys.executable, "-m", "scara_pin.app.cli", "sweep", "paper", "--samples", "3",
           "--vary", VARY, "--set", "duration=0.5", "--out", str(out), "--quiet",
           "--workers", "1"]
    a = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    b = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    codes = sorted([a.wait(timeout=600), b.wait(timeout=600)])
    errs = a.stderr.read() + b.stderr.read()
    lines = (out / "samples.jsonl").read_text().splitlines()
    indices = [json.loads(x)["index"] for x in lines]
    assert sorted(indices) == [0, 1, 2]  # never twice
    # either one was refused while the other ran, or the second resumed a finished sweep
    assert codes in ([0, 2], [0, 0])
    if codes == [0, 2]:
        assert "another sweep is running" in errs


# ------------------------------------------------------------------ sizes and distributions
@pytest.mark.parametrize(("spec", "words"), [
    ("k=uniform(0, inf)", "finite numbers"),
    ("k=uniform(-inf, 1)", "finite numbers"),
    ("k=uniform(-1e308, 1e308)", "b - a finite"),
    ("k=normal(0, inf)", "finite numbers"),
    ("k=normal(nan, 1)", "finite numbers"),
    ("k=linspace(0, 1, 1000000000)", "at most n = 100,000 points"),
    ("k=linspace(0, inf, 3)", "finite numbers"),
    ("k=linspace(0, 1, 2.5)", "whole n >= 1"),
    ("k=choice(1, inf)", "finite numbers"),
    ("k=choice(nan)", "finite numbers"),
    ("k=uniform(true, 2)", "takes 2 numbers"),
])
def test_a_distribution_that_cannot_be_drawn_is_refused(spec, words):
    with pytest.raises(ScenarioError) as err:
        parse_vary(spec)
    assert words in str(err.value)


def test_choice_of_words_and_finite_numbers_is_fine():
    assert parse_vary("k=choice(a, 1.5, 2)").args == ("a", 1.5, 2.0)


@pytest.mark.parametrize(("samples", "seed", "words"), [
    (100_000_000, 0, "100,000,000 random samples"),
    (0, 0, "--samples 0"),
    (-3, 0, "--samples -3"),
    (2, -1, "--seed -1"),
    (2, 1.5, "--seed 1.5"),
])
def test_sizes_and_seeds_are_refused_before_drawing(monkeypatch, samples, seed, words):
    drawn = []
    monkeypatch.setattr(Distribution, "draw", lambda self, rng: drawn.append(1))
    monkeypatch.setattr(Distribution, "grid", lambda self: drawn.append(1) or [0.0])
    with pytest.raises(ScenarioError) as err:
        plan_sweep("paper", [parse_vary(VARY)], samples=samples, seed=seed)
    assert words in str(err.value) and drawn == []


def test_grids_multiply_and_are_checked_before_any_allocation(monkeypatch):
    grids = [parse_vary("a=linspace(0, 1, 1000)"), parse_vary("b=linspace(0, 1, 1001)")]
    monkeypatch.setattr(np, "linspace", lambda *a, **k: pytest.fail("allocated a grid"))
    with pytest.raises(ScenarioError, match=r"1,001,000 samples .*1,000 \(a\) x 1,001 \(b\)"):
        check_plan_size(grids, samples=None)
    assert check_plan_size(grids[:1], samples=1000) == MAX_SAMPLES
    with pytest.raises(ScenarioError, match="--samples N is needed"):
        check_plan_size([parse_vary(VARY)], samples=None)


@pytest.mark.parametrize("args", [
    ["--vary", "plant.friction.q3=uniform(0, inf)", "--samples", "2"],
    ["--vary", VARY, "--samples", "2", "--seed", "-1"],
    ["--vary", VARY, "--samples", "100000000"],
    ["--vary", "plant.friction.q3=linspace(0, 1, 1000000000)"],
])
def test_the_command_line_refuses_them_in_one_line(tmp_path, capsys, args):
    out = tmp_path / "s"
    assert main(["sweep", "paper", *args, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("scara-pin: error: ") and err.count("\n") == 1
    assert not out.exists()


def test_the_limits_are_what_the_docs_say():
    assert MAX_SAMPLES == 1_000_000 and MAX_GRID_POINTS == 100_000


# ------------------------------------------------------------------ one sample again
def test_a_sample_rerun_as_a_run_folder_gives_its_row(tmp_path, capsys):
    out = tmp_path / "s"
    with cf.ThreadPoolExecutor(2) as ex:
        rows = run_sweep(small_plan(samples=3, seed=4), out, executor=ex, progress=False)
    assert main(["replay", str(out)]) == 2
    err = capsys.readouterr().err
    assert "is a sweep folder" in err and "--sample K" in err
    assert main(["replay", str(out), "--sample", "1"]) == 0
    run = out / "sample-1"
    assert (run / "result.npz").is_file() and (run / "replay.html").is_file()
    summary = json.loads((run / "summary.json").read_text())
    row = rows[1]
    assert summary["tracking_rmse"] == [row[f"tracking_rmse.q{i}"] for i in (1, 2, 3)]
    assert summary["final_force"] == row["final_force"]
    assert summary["seed"] == row["seed"]
    assert rerun_sample(out, 1) == run  # kept: not run again
    with pytest.raises(ScaraPinError, match="has no sample 7; samples are 0 to 2"):
        rerun_sample(out, 7)
    # the sweep itself still resumes in its folder (the sample folder is not foreign)
    with cf.ThreadPoolExecutor(2) as ex:
        assert len(run_sweep(small_plan(samples=3, seed=4), out, executor=ex,
                             progress=False)) == 3


def test_sample_assignments_are_the_workers():
    plan = json.loads(small_plan(samples=2, seed=3).to_json())
    sets = sample_assignments(plan, 0)
    assert sets[0] == SETS[0] and sets[1] == f"seed={plan['samples'][0]['seed']}"
    assert sets[2].startswith("plant.friction.q3=")


def test_a_killed_sweep_process_is_resumed_without_duplicates(tmp_path):
    """SIGKILL of a running sweep: its lock goes with it, and the same command finishes."""
    out = tmp_path / "s"
    cmd = [sys.executable, "-m", "scara_pin.app.cli", "sweep", "paper", "--samples", "6",
           "--vary", VARY, "--set", "duration=2", "--out", str(out), "--quiet",
           "--workers", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(600):  # until it holds the folder (a bounded wait, no timing asserted)
        if (out / "plan.json").exists():
            break
        time.sleep(0.1)
    proc.kill()
    proc.wait()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    indices = [json.loads(x)["index"] for x in (out / "samples.jsonl").read_text().splitlines()]
    assert sorted(set(indices)) == list(range(6)) and len(indices) == 6


def test_a_sweep_file_being_written_is_not_the_users(tmp_path):
    """Another sweep writing its plan.json atomically (its temporary file, its lock): not
    a folder of the user's files, so the lock is what answers (another sweep runs)."""
    out = tmp_path / "s"
    out.mkdir()
    (out / LOCK_NAME).touch()
    (out / ".plan.json.gevex1zr.tmp").write_text("{")
    check_sweep_folder(out, small_plan().to_json())  # not refused for that
    (out / ".notes.tmp").write_text("mine")
    with pytest.raises(ScaraPinError, match="not a sweep folder"):
        check_sweep_folder(out, small_plan().to_json())
