"""Monte Carlo sweeps: same table on a process pool and on Dask, failures kept, resume."""

from __future__ import annotations

import concurrent.futures as cf
import csv
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from scara_pin.app.build import build
from scara_pin.app.cli import main
from scara_pin.app.runner import estimate_run
from scara_pin.app.scenario import load_scenario
from scara_pin.app.sweep import (
    Distribution,
    SweepPlan,
    check_sweep_memory,
    default_out,
    holds,
    parse_vary,
    plan_sweep,
    run_sweep,
    sweep_report,
    write_outputs,
)
from scara_pin.app.sweep.report import _best_split
from scara_pin.errors import ResourceError, ScaraPinError, ScenarioError

# processes are found through Linux's /proc (a worker left behind is reparented, so the
# sweep's own workers are recorded while it runs)
PROC = Path("/proc")
needs_proc = pytest.mark.skipif(not (PROC / "self" / "stat").exists(),
                                reason="finds the worker processes through Linux's /proc")


def proc_stat(pid):
    """``(state, ppid)`` of a process, None when it is gone."""
    try:
        text = (PROC / str(pid) / "stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()
    return fields[0], int(fields[1])


def descendants(pid):
    found, todo = [], [pid]
    while todo:
        parent = todo.pop()
        for d in PROC.iterdir():
            if d.name.isdigit() and (stat := proc_stat(d.name)) and stat[1] == parent:
                found.append(int(d.name))
                todo.append(int(d.name))
    return found


SETS = ("duration=0.3", 'controller.laws.0.switching="sign"')


def plan8():
    return plan_sweep("paper", [parse_vary("plant.friction.q3=uniform(0.05,0.3)"),
                                parse_vary("controller.laws.1.beta=linspace(0.8,1.2,2)")],
                      samples=4, seed=7, sets=SETS)


def read(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_plan_is_seeded_and_grids_multiply():
    a, b = plan8(), plan8()
    assert a.samples == b.samples and len(a.samples) == 8
    assert sorted({s["values"]["controller.laws.1.beta"] for s in a.samples}) == [0.8, 1.2]
    other = plan_sweep("paper", [parse_vary("plant.friction.q3=uniform(0.05,0.3)")],
                       samples=4, seed=8, sets=SETS)
    assert other.samples != a.samples[:4]


def test_process_pool_and_dask_give_identical_tables(tmp_path):
    distributed = pytest.importorskip("distributed")
    plan = plan8()
    run_sweep(plan, tmp_path / "pool", workers=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        rows = run_sweep(plan, tmp_path / "dask", scheduler=cluster.scheduler_address,
                         progress=False)
    assert len(rows) == 8 and all(r["ok"] for r in rows)
    pool = (tmp_path / "pool" / "table.csv").read_text()
    dask = (tmp_path / "dask" / "table.csv").read_text()
    assert pool == dask
    assert (tmp_path / "dask" / "sweep.png").stat().st_size > 1000
    report = (tmp_path / "dask" / "report.txt").read_text()
    assert "objectives hold in" in report and "steady force error <= 0.1 N" in report


def test_diverging_sample_is_a_failed_row(tmp_path):
    plan = plan_sweep("paper", [parse_vary("plant.disturbance.q3.amplitude=choice(0.4, 40.0)")],
                      samples=4, seed=1, sets=(*SETS, "duration=1.0"))
    with cf.ThreadPoolExecutor(2) as ex:
        rows = run_sweep(plan, tmp_path / "s", executor=ex, progress=False)
    bad = [r for r in rows if r["vary.plant.disturbance.q3.amplitude"] == 40.0]
    good = [r for r in rows if r["vary.plant.disturbance.q3.amplitude"] == 0.4]
    assert bad and good
    assert all(not r["ok"] and "diverged" in r["error"] and "'q3'" in r["error"] for r in bad)
    assert all(r["ok"] for r in good)
    assert all(r["objectives.failed"] == ["ran to the end"] and not holds(r) for r in bad)
    table = read(tmp_path / "s" / "table.csv")
    assert len(table) == len(rows)
    assert {t["objectives.failed"] for t, r in zip(table, rows, strict=True) if r in bad} == {
        "ran to the end"}


class CountingExecutor(cf.ThreadPoolExecutor):
    def __init__(self):
        super().__init__(2)
        self.submitted = 0

    def submit(self, *args, **kwargs):
        self.submitted += 1
        return super().submit(*args, **kwargs)


def test_interrupted_sweep_resumes(tmp_path):
    plan = plan_sweep("paper", [parse_vary("plant.friction.q3=uniform(0.05,0.3)")],
                      samples=4, seed=3, sets=SETS)
    out = tmp_path / "r"
    with CountingExecutor() as ex:
        run_sweep(plan, out, executor=ex, progress=False)
    full = (out / "table.csv").read_text()
    log = out / "samples.jsonl"
    lines = log.read_text().splitlines()
    log.write_text("\n".join(lines[:2]) + "\n")  # as if interrupted after two samples
    (out / "table.csv").unlink()
    with CountingExecutor() as ex:
        run_sweep(plan, out, executor=ex, progress=False)
        assert ex.submitted == 2
    assert (out / "table.csv").read_text() == full
    other = plan_sweep("paper", [parse_vary("plant.friction.q3=uniform(0.05,0.3)")],
                       samples=4, seed=4, sets=SETS)
    with pytest.raises(Exception, match="holds another sweep"):
        run_sweep(other, out, workers=1, progress=False)


@pytest.mark.parametrize(("vary", "message"), [
    ("plant.friction.q3", "expected KEY=DIST"),
    ("plant.friction.q3=beta(1,2)", "DIST one of uniform(a,b)"),
    ("plant.friction.q3=uniform(0.3,0.1)", "uniform(a,b) needs a < b"),
    ("plant.friction.q3=linspace(0,1,2.5)", "needs a whole n"),
    ("plant.frction=uniform(0,1)", "unknown key 'frction'"),
    ("controller.laws.5.beta=uniform(0,1)", "'5' is not an index"),
])
def test_bad_vary_clear_error(capsys, tmp_path, vary, message):
    code = main(["sweep", "paper", "--samples", "2", "--vary", vary, "--out",
                 str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.count("\n") == 1, err


def test_random_vary_needs_samples():
    with pytest.raises(ScenarioError, match="--samples N is needed"):
        plan_sweep("paper", [parse_vary("plant.friction.q3=uniform(0.05,0.3)")], samples=None)


def test_corrupt_lines_are_reported_and_rerun(tmp_path, capsys):
    plan = plan_sweep("paper", [parse_vary("plant.friction.q3=uniform(0.05,0.3)")],
                      samples=4, seed=3, sets=SETS)
    out = tmp_path / "c"
    with CountingExecutor() as ex:
        run_sweep(plan, out, executor=ex, progress=False)
    full = (out / "table.csv").read_text()
    log = out / "samples.jsonl"
    lines = log.read_text().splitlines()
    # line 2 garbled, a line of another plan's sample, and a last line cut by a kill
    log.write_text("\n".join([lines[0], "{not json", lines[2], '{"index": 99, "seed": 1}',
                              lines[3], lines[1][:40]]))
    capsys.readouterr()
    with CountingExecutor() as ex:
        run_sweep(plan, out, executor=ex, progress=False)
        assert ex.submitted == 1  # the sample of line 2, cut in line 6 as well
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "warning" in err, err
    assert "lines 2, 4, 6" in err and "will be re-run" in err and str(log) in err
    assert (out / "table.csv").read_text() == full
    assert len(log.read_text().splitlines()) == 4  # the corrupt lines are gone
    with CountingExecutor() as ex:  # and are not reported again
        run_sweep(plan, out, executor=ex, progress=False)
        assert ex.submitted == 0
    assert capsys.readouterr().err == ""


# ---------------------------------------------------------------- the verdict, the report
def verdict_row(index, mass, failed):
    """A row as run_sample makes it, with the flattened verdict of its summary."""
    return {"index": index, "seed": index, "vary.link3.mass": mass, "ok": True, "error": "",
            "final_force": 0.0 if "contact" in failed else 5.0,
            "objectives.holds": not failed, "objectives.failed": list(failed),
            "objectives.tracking.tolerance": 0.01, "objectives.force.tolerance": 0.1}


def mass_plan(rows):
    return SweepPlan("paper.toml", (), (Distribution("link3.mass", "uniform", (0.1, 0.5)),),
                     0, tuple({"index": r["index"], "seed": r["seed"],
                               "values": {"link3.mass": r["vary.link3.mass"]}} for r in rows))


def test_report_splits_per_criterion_and_names_the_heavy_side(tmp_path):
    # the heavy samples lose contact (force and contact fail); one light sample tracks badly
    rows = [verdict_row(0, 0.10, ["tracking"]), verdict_row(1, 0.20, []),
            verdict_row(2, 0.30, []), verdict_row(3, 0.34, []),
            verdict_row(4, 0.38, ["force", "contact"]), verdict_row(5, 0.45, ["force", "contact"])]
    plan = mass_plan(rows)
    assert [holds(r) for r in rows] == [False, True, True, True, False, False]
    report = sweep_report(plan, rows)
    assert "objectives hold in 50 % of 6 samples" in report
    assert "steady tracking error <= 0.01 rad or m, steady force error <= 0.1 N" in report
    assert "contact fails when link3.mass > 0.34 (this split explains 100 %" in report
    assert "force fails when link3.mass > 0.34" in report
    assert "tracking fails when link3.mass <= 0.1 " in report
    assert "#4 (force, contact)" in report and "#0 (tracking)" in report
    write_outputs(plan, rows, tmp_path)
    table = read(tmp_path / "table.csv")
    assert [t["objectives.failed"] for t in table] == [
        "tracking", "", "", "", "force; contact", "force; contact"]


def test_the_sweep_figure_drawn_by_a_figure_process_is_the_one_drawn_here(tmp_path):
    import multiprocessing as mp

    from scara_pin.app.figure_processes import FigureProcess

    if "fork" not in mp.get_all_start_methods():
        pytest.skip("needs fork")
    rows = [verdict_row(0, 0.10, ["tracking"]), verdict_row(1, 0.20, []),
            verdict_row(2, 0.40, ["force", "contact"])]
    plan = mass_plan(rows)
    here, there, fallback = tmp_path / "here", tmp_path / "there", tmp_path / "fallback"
    for folder in (here, there, fallback):
        folder.mkdir()
    write_outputs(plan, rows, here)
    painter = FigureProcess("scara_pin.app.sweep.figure")
    write_outputs(plan, rows, there, painter=painter)
    assert not painter._proc.is_alive() and painter._proc.exitcode == 0
    broken = FigureProcess("json")  # has no sweep_figure: the figure is drawn here instead
    write_outputs(plan, rows, fallback, painter=broken)
    for name in ("sweep.png", "table.csv", "report.txt"):
        assert (there / name).read_bytes() == (here / name).read_bytes(), name
        assert (fallback / name).read_bytes() == (here / name).read_bytes(), name


def _split_by_definition(plan, rows, fails):
    """The split as its docstring defines it, each threshold counted over every row."""
    best = None
    for d in plan.vary:
        vals = [r[f"vary.{d.key}"] for r in rows]
        for thr in sorted(set(vals)):
            for side in (">", "<="):
                acc = sum(((v > thr) if side == ">" else (v <= thr)) == f
                          for v, f in zip(vals, fails, strict=True)) / len(rows)
                if best is None or acc > best[0]:
                    best = (acc, d.key, side, thr)
    return best


@pytest.mark.parametrize("seed", range(8))
def test_the_best_split_is_the_one_of_its_definition(seed):
    """One pass over sorted values gives the split, share and tie-break of counting every
    threshold over every row: on ties, integers, a single value, NaN among the values."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 60))
    kind = seed % 4
    if kind == 0:
        vals = rng.uniform(0.0, 1.0, n)
    elif kind == 1:
        vals = rng.integers(0, 5, n).astype(float)  # many ties
    elif kind == 2:
        vals = np.full(n, 0.3)
    else:
        vals = np.where(rng.random(n) < 0.2, np.nan, rng.uniform(0.0, 1.0, n))
    other = rng.integers(0, 3, n)  # a second parameter, integers
    rows = [{"index": i, "seed": i, "vary.link3.mass": float(vals[i]),
             "vary.q3": int(other[i])} for i in range(n)]
    plan = SweepPlan("paper.toml", (), (Distribution("link3.mass", "uniform", (0.0, 1.0)),
                                        Distribution("q3", "choice", (0, 1, 2))), 0,
                     tuple({"index": i, "seed": i, "values": {}} for i in range(n)))
    fails = list(rng.random(n) < (0.3 + 0.4 * (vals > 0.5)))
    got = _best_split(plan, rows, fails)
    want = _split_by_definition(plan, rows, fails)
    assert got[:3] == want[:3] and (got[3] == want[3] or (np.isnan(got[3])
                                                          and np.isnan(want[3])))


def test_holds_reads_the_verdict_not_the_final_force():
    # 57 N off its target with a final force of 0: the old rule skipped the force and
    # counted it a success
    row = verdict_row(0, 0.5, ["force", "contact"])
    row.update({"steady_max_force_error": 57.0, "steady_max_abs_error.q1": 1e-3})
    assert not holds(row)
    assert not holds({"index": 0, "ok": True})  # no verdict: not a success


# ---------------------------------------------------------------- signals, default folder

# a 0.5 s sample, then one of 600 s: a worker is inside the long one when the first row
# is written.  The paper's 20 s take 0.6-0.8 s on the machine of README.md's speed table,
# so 600 s take far longer than the 15 s the test waits for the sweep to stop.
LONG = ["sweep", "paper", "--vary", "duration=linspace(0.5,600,2)", "--set",
        "record_every=50", "--workers", "2", "--quiet"]
# twelve samples from 0.5 s to 100 s (in all 600 s, two seconds' work here): the sweep is
# still running when its first row is written, however fast the workers start (forked
# workers finish twelve samples of 1 s in the time a signal takes to be sent)
RESUME = ["sweep", "paper", "--vary", "duration=linspace(0.5,100,12)", "--set",
          "record_every=50", "--workers", "2", "--quiet"]

def wait_for(condition, timeout, what):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.05)


@pytest.fixture
def start_sweep():
    """Start ``scara-pin sweep`` in a folder (default sweep folder); return it once a
    sample is done, with its worker processes.  Killed at the end if still running."""
    started = []

    def start(cwd, args):
        proc = subprocess.Popen([sys.executable, "-m", "scara_pin.app.cli", *args], cwd=cwd,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        started.append(proc)

        def first_sample():
            assert proc.poll() is None, proc.communicate()
            return any(p.read_text().count("\n") for p in cwd.glob("runs/*/samples.jsonl"))

        wait_for(first_sample, 120, "the sweep's first sample")
        workers = descendants(proc.pid)
        assert len(workers) >= 2, workers
        return proc, workers

    yield start
    for proc in started:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def gone(pids):
    def check():  # ended: no such process, or a zombie not yet reaped
        return all((stat := proc_stat(pid)) is None or stat[0] == "Z" for pid in pids)
    return check


def no_temporary_files(folder):
    return not [p for p in folder.rglob("*") if p.name.endswith(".tmp")]


@needs_proc
@pytest.mark.parametrize(("sig", "code", "said"), [
    (signal.SIGINT, 130, "scara-pin: interrupted"),
    (signal.SIGTERM, 143, "scara-pin: terminated"),
], ids=["SIGINT", "SIGTERM"])
def test_signal_stops_the_sweep_and_its_workers(tmp_path, start_sweep, sig, code, said):
    proc, workers = start_sweep(tmp_path, LONG)
    proc.send_signal(sig)
    # a sweep that waited for its running sample would take far longer than this
    _, err = proc.communicate(timeout=15)
    assert proc.returncode == code and said in err, err
    wait_for(gone(workers), 5, "the worker processes to end")
    assert no_temporary_files(tmp_path)


@needs_proc
def test_interrupted_sweep_rerun_without_out_resumes(tmp_path, start_sweep):
    proc, _ = start_sweep(tmp_path, RESUME)
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=60)
    assert proc.returncode == 143
    (folder,) = (tmp_path / "runs").iterdir()
    kept = len((folder / "samples.jsonl").read_text().splitlines())
    assert 1 <= kept < 12
    # the same command again, without --out, finds the folder and runs only the rest
    rerun = subprocess.run([sys.executable, "-m", "scara_pin.app.cli", *RESUME], cwd=tmp_path,
                           capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert f"resuming the sweep in {folder.relative_to(tmp_path)}" in rerun.stderr
    assert [p.name for p in (tmp_path / "runs").iterdir()] == [folder.name]
    rows = [json.loads(line) for line in (folder / "samples.jsonl").read_text().splitlines()]
    # appended: the second run wrote 12 - kept rows, each a sample not done before
    assert len(rows) == 12 and sorted(r["index"] for r in rows) == list(range(12))
    assert len(read(folder / "table.csv")) == 12 and no_temporary_files(tmp_path)


@needs_proc
def test_killed_sweep_leaves_no_worker(tmp_path, start_sweep):
    proc, workers = start_sweep(tmp_path, RESUME)  # its workers still busy when killed
    proc.kill()
    proc.wait(timeout=30)
    wait_for(gone(workers), 5, "the orphaned workers to notice and exit")


def test_default_folder_names_the_out_to_give(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    plan = plan_sweep("paper", [parse_vary("plant.friction.q3=uniform(0.05,0.3)")],
                      samples=2, seed=0, sets=SETS)
    base = default_out(plan)
    assert base == default_out(plan) and base.parent == Path("runs")
    assert base.name.startswith("sweep-paper-")
    other = plan_sweep("paper", [parse_vary("plant.friction.q3=uniform(0.05,0.3)")],
                       samples=2, seed=1, sets=SETS)
    assert default_out(other) != base  # another command, another folder
    # the folder of this command holds another plan (as after an edit of the scenario)
    base.mkdir(parents=True)
    (base / "plan.json").write_text("{}")
    with pytest.raises(ScaraPinError, match=f"give --out {base}-2 to run a new sweep"):
        default_out(plan)
    copy = Path(f"{base}-3")
    copy.mkdir()
    (copy / "plan.json").write_text(plan.to_json())
    assert default_out(plan) == copy  # the one folder that holds this plan
    (base / "plan.json").write_text(plan.to_json())
    with pytest.raises(ScaraPinError, match=f"2 folders hold this sweep: '{base}', '{copy}'"):
        default_out(plan)


def test_sweep_refused_when_the_samples_at_once_would_not_fit(tmp_path, capsys):
    vary = ["duration=choice(0.3, 0.6)"]
    plan = plan_sweep("paper", [parse_vary(v) for v in vary], samples=4, seed=0, sets=SETS)
    scenario, path = load_scenario("paper", [*SETS, "duration=0.6"])
    largest = estimate_run(build(scenario, path.parent)).bytes  # the 0.6 s samples
    limit = 2.5 * largest  # room for two of them at once
    assert check_sweep_memory(plan, 2, limit).bytes == largest
    out = tmp_path / "m"
    with pytest.raises(ResourceError, match=r"duration=0\.6.*--workers 2.*--max-memory"):
        run_sweep(plan, out, workers=4, progress=False, memory_limit=limit)
    assert not out.exists()  # refused before anything is written
    code = main(["sweep", "paper", "--samples", "4", "--vary", vary[0], "--set", SETS[0],
                 "--set", SETS[1], "--workers", "4", "--max-memory", str(limit / 1e9),
                 "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--workers 2" in err, err


@pytest.mark.parametrize("vary", ["plant.overrides.link3.mass=uniform(-0.3,-0.1)",
                                  "plant.overrides.link3.inertia.izz=uniform(-1,-0.5)",
                                  "plant.overrides.link9.mass=uniform(0.1,0.2)"])
def test_a_varied_value_the_robot_refuses_is_refused_at_planning_as_a_run_refuses_it(vary):
    """The plan tries each key's first value through the workers' model cache: the error
    is the one building that scenario by the full route (a URDF parse) gives."""
    from scara_pin.app.scenario import validate_scenario
    from scara_pin.app.setlang import apply_set
    from scara_pin.app.sweep.plan import _base_data, toml_value

    d = parse_vary(vary)
    _, path = load_scenario("paper")
    data = apply_set(_base_data(path, []),
                     f"{d.key}={toml_value(d.draw(np.random.default_rng(0)))}")
    with pytest.raises(ScaraPinError) as full:
        build(validate_scenario(data, f"'{path.name}' with --vary {d.key}"), path.parent)
    with pytest.raises(ScaraPinError) as planned:
        plan_sweep("paper", [d], samples=2)
    assert type(planned.value) is type(full.value)
    assert str(planned.value) == str(full.value)
