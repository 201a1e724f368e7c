"""Monte Carlo sweeps: same table on a process pool and on Dask, failures kept, resume."""

from __future__ import annotations

import concurrent.futures as cf
import csv

import pytest

from scara_pin.app.cli import main
from scara_pin.app.sweep import parse_vary, plan_sweep, run_sweep
from scara_pin.errors import ScenarioError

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
    assert "tracking holds in" in (tmp_path / "dask" / "report.txt").read_text()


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
    assert len(read(tmp_path / "s" / "table.csv")) == len(rows)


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
