"""Gain tuning: the objective's order, the Optuna study (resume, determinism, interrupts),
the outputs, the analytic first guess, and the errors."""

from __future__ import annotations

import contextlib
import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from scara_pin.app.cli import main
from scara_pin.app.scenario import load_scenario
from scara_pin.app.setlang import apply_set
from scara_pin.app.tune import Score, parse_tune, score_rows, suggest_gains, tune
from scara_pin.app.tune.evaluate import Evaluator
from scara_pin.app.tune.space import lookup
from scara_pin.app.tune.tomlout import dump_toml
from scara_pin.errors import ScaraPinError, ScenarioError

optuna = pytest.importorskip("optuna")
from optuna.trial import TrialState  # noqa: E402

# A tiny tuning: 1 s runs, 3 samples, the force law's beta (inside its range: the given
# 1.0 is trial 0) and the tracker's beta (a list in the scenario: not a trial)
VARY = ["plant.overrides.link3.mass=uniform(0.2,0.4)", "plant.friction.q3=uniform(0.05,0.3)"]
SPACE = ["controller.laws.1.beta=uniform(0.5,4)", "controller.laws.0.beta=uniform(0.3,3)"]
SETS = ["duration=1.0", "objectives.force=100.0", "objectives.tracking=0.05"]
TINY = dict(samples=3, workers=1, seed=3, sets=SETS, progress=False)


def _row(held, track=0.5, force=0.5, tv=1.0, ok=True):
    return {"ok": ok, "objectives.holds": held,
            "objectives.tracking.tolerance": 0.01, "objectives.tracking.worst": track * 0.01,
            "objectives.tracking.holds": track <= 1,
            "objectives.force.tolerance": 0.1, "objectives.force.worst": force * 0.1,
            "objectives.force.holds": force <= 1,
            "control_total_variation_per_s.q1": tv, "control_total_variation_per_s.d1": 10 * tv}


REF = {"q1": 1.0, "d1": 10.0}


# ---------------------------------------------------------------- the objective
def test_held_fraction_comes_before_cost():
    # 3 of 4 held at a high cost beats 2 of 4 at a tiny one
    more = score_rows([_row(True, 0.9, 0.9, 50.0)] * 3 + [_row(False, 9, 9, 50.0)], REF)
    fewer = score_rows([_row(True, 0.01, 0.01, 0.01)] * 2 + [_row(False, 1.1, 0.1)] * 2, REF)
    assert (more.held, fewer.held) == (3, 2)
    assert more.cost > fewer.cost
    assert more.value < fewer.value


def test_equal_held_lower_cost_wins_and_variation_counts():
    calm = score_rows([_row(True, tv=1.0)] * 4, REF)
    busy = score_rows([_row(True, tv=3.0)] * 4, REF)  # the same errors, more switching
    assert calm.held == busy.held == 4
    assert busy.variation == pytest.approx(3.0) and calm.variation == pytest.approx(1.0)
    assert calm.value < busy.value
    precise = score_rows([_row(True, track=0.1, tv=1.0)] * 4, REF)
    assert precise.value < calm.value


def test_a_sample_that_did_not_run_costs_the_cap():
    s = score_rows([{"ok": False, "objectives.holds": False}], REF)
    assert s.held == 0 and s.tracking == 10 and s.force == 10 and s.variation == 10


@given(st.integers(0, 20), st.floats(0, 1e6), st.floats(0, 1e6))
def test_value_is_lexicographic(n_fail, c1, c2):
    # value = failed + c/(1+c): any cost at n failures is below every cost at n+1
    a = Score(20 - n_fail, 20, c1, 0, 0, 0, n_fail + c1 / (1 + c1))
    b = Score(19 - n_fail, 20, c2, 0, 0, 0, n_fail + 1 + c2 / (1 + c2))
    assert a.value < b.value


# ---------------------------------------------------------------- the space, TOML
def test_parse_tune_and_its_errors():
    p = parse_tune("controller.laws.1.lam=loguniform(1,100)")
    assert (p.key, p.kind, p.args) == ("controller.laws.1.lam", "loguniform", (1.0, 100.0))
    assert p.contains(10.0) and not p.contains(200.0)
    assert parse_tune("controller.laws.0.switching=choice(sign,unit_vector)").args == (
        "sign", "unit_vector")
    for bad, words in [("beta", "expected KEY=DIST"), ("beta=normal(1,2)", "expected KEY=DIST"),
                       ("beta=uniform(2,1)", "needs a < b"),
                       ("beta=loguniform(0,1)", "needs 0 < a"),
                       ("beta=uniform(1)", "takes 2 finite numbers"),
                       ("beta=choice()", "at least one value")]:
        with pytest.raises(ScenarioError, match=words):
            parse_tune(bad)


def test_dump_toml_round_trips_the_scenarios():
    for name in ("paper", "paper_task_space"):
        _, path = load_scenario(name)
        data = tomllib.loads(path.read_text())
        data = apply_set(data, "plant.overrides.link3.mass=0.3")  # a dotted key, quoted
        assert tomllib.loads(dump_toml(data, "a comment\nover two lines")) == data


def test_lookup():
    _, path = load_scenario("paper")
    data = tomllib.loads(path.read_text())
    assert lookup(data, "controller.laws.0.beta") == [0.6, 0.6, 0.7]
    assert lookup(data, "controller.laws.1.lam") == 10.0
    assert lookup(data, "controller.laws.7.lam") is None
    assert lookup(apply_set(data, "plant.overrides.link3.mass=0.3"),
                  "plant.overrides.link3.mass") == 0.3


# ---------------------------------------------------------------- the study
@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("tune") / "t"
    summary = tune("paper", VARY, SPACE, trials=3, out=out, **TINY)
    return out, summary


def _complete(out):
    study = optuna.load_study(study_name="tune", storage=f"sqlite:///{out / 'study.db'}")
    return study.get_trials(states=(TrialState.COMPLETE,))


def test_tune_writes_its_outputs_and_the_best_gains(tiny):
    out, s = tiny
    for name in ("tuned.toml", "report.txt", "trials.csv", "history.png", "held.png",
                 "study.db", "tune.json"):
        assert (out / name).is_file(), name
    assert s.trials == 3 and len(_complete(out)) == 3
    scenario, _ = load_scenario(out / "tuned.toml")  # loads, and holds the best gains
    data = tomllib.loads((out / "tuned.toml").read_text())
    assert lookup(data, "controller.laws.1.beta") == s.best_gains["controller.laws.1.beta"]
    assert lookup(data, "controller.laws.0.beta") == s.best_gains["controller.laws.0.beta"]
    assert scenario.duration == 1.0  # the --set values are written in
    assert (out / "tuned.toml").read_text().startswith("# paper.toml with tuned gains")
    best = min(_complete(out), key=lambda t: t.value)
    assert s.best_trial == best.number
    report = (out / "report.txt").read_text()
    assert "then the cost" in report and f"best: trial #{best.number}" in report
    assert "given gains (the scenario's)" in report and "sensitivity" in report
    assert len(s.sensitivity) == 4  # 2 gains x (0.9, 1.1)
    lines = (out / "trials.csv").read_text().splitlines()
    assert lines[0].startswith("number,state,value,held")
    assert len(lines) == 1 + 3


def test_the_given_gains_are_trial_0_when_inside_the_ranges(tmp_path):
    # laws.1.beta = 1.0 in the paper; laws.0.beta is a list there, so only laws.1 alone
    s = tune("paper", VARY, SPACE[:1], trials=1, out=tmp_path / "g", sensitivity=False,
             figures=False, **TINY)
    first = _complete(tmp_path / "g")[0]
    assert first.number == 0 and first.user_attrs["given"] is True
    assert first.params == {"controller.laws.1.beta": 1.0}
    assert first.user_attrs["held"] == s.given.held


def test_resume_adds_the_missing_trials_and_keeps_the_first(tiny):
    out, _ = tiny
    before = [(t.number, t.params) for t in _complete(out)]
    s = tune("paper", VARY, SPACE, trials=5, out=out, **TINY)
    after = _complete(out)
    assert s.trials == 5 and len(after) == 5
    assert [(t.number, t.params) for t in after[:3]] == before
    assert len({tuple(t.params.values()) for t in after}) == 5  # no trial drawn twice


def test_the_same_command_gives_the_same_trials(tiny, tmp_path):
    out, _ = tiny
    tune("paper", VARY, SPACE, trials=3, out=tmp_path / "again", sensitivity=False,
         figures=False, **TINY)
    first = [(t.params, t.value) for t in _complete(out)[:3]]
    assert [(t.params, t.value) for t in _complete(tmp_path / "again")] == first


def test_a_dask_cluster_gives_the_same_trials(tiny, tmp_path):
    distributed = pytest.importorskip("distributed")
    out, _ = tiny
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        tune("paper", VARY, SPACE, trials=3, out=tmp_path / "dask", sensitivity=False,
             figures=False, scheduler=cluster.scheduler_address,
             **{k: v for k, v in TINY.items() if k != "workers"})
    first = [(t.params, t.value) for t in _complete(out)[:3]]
    assert [(t.params, t.value) for t in _complete(tmp_path / "dask")] == first


def test_an_interrupted_trial_is_not_complete_and_a_rerun_finishes(tmp_path, monkeypatch):
    calls = {"n": 0}
    real = Evaluator.rows

    def interrupted(self, gains):
        calls["n"] += 1
        if calls["n"] == 3:  # the given gains, trial 1 ... then Ctrl-C in trial 2
            raise KeyboardInterrupt
        return real(self, gains)

    monkeypatch.setattr(Evaluator, "rows", interrupted)
    out = tmp_path / "i"
    with pytest.raises(KeyboardInterrupt):
        tune("paper", VARY, SPACE, trials=4, out=out, sensitivity=False, figures=False,
             **TINY)
    study = optuna.load_study(study_name="tune", storage=f"sqlite:///{out / 'study.db'}")
    assert [t.state for t in study.trials] == [TrialState.COMPLETE, TrialState.FAIL]
    monkeypatch.setattr(Evaluator, "rows", real)
    s = tune("paper", VARY, SPACE, trials=4, out=out, sensitivity=False, figures=False,
             **TINY)
    assert s.trials == 4 and len(_complete(out)) == 4


def _children(pid):
    """The processes whose parent is ``pid`` (through Linux's /proc)."""
    found = []
    for d in Path("/proc").iterdir():
        try:
            text = (d / "stat").read_text() if d.name.isdigit() else ""
        except OSError:
            continue
        if text and int(text[text.rindex(")") + 2:].split()[1]) == pid:
            found.append(int(d.name))
    return found


def _alive(pid):
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return text[text.rindex(")") + 2:].split()[0] != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads Linux's /proc")
def test_sigterm_then_kill_leave_a_study_that_resumes(tmp_path):
    out = tmp_path / "k"
    cmd = [sys.executable, "-m", "scara_pin.app.cli", "tune", "paper", "--samples", "3",
           "--trials", "40", "--workers", "1", "--seed", "3", "--quiet", "--out", str(out),
           "--no-figures", "--no-sensitivity",
           *(a for v in VARY for a in ("--vary", v)),
           *(a for p in SPACE for a in ("--tune", p)), *(a for x in SETS for a in ("--set", x))]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    def complete_now():
        # the tuning may be creating the database: opening it then races its first rows
        try:
            return len(_complete(out)) if (out / "study.db").exists() else 0
        except Exception:
            return -1

    for how in (signal.SIGTERM, signal.SIGKILL):
        start = complete_now()
        proc = subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.5)
            if complete_now() >= start + 2:
                break
        workers = _children(proc.pid)
        if proc.poll() is not None:  # ended by itself: what it said
            pytest.fail(f"the tuning ended (exit {proc.returncode}) before it was stopped: "
                        f"{proc.communicate()[1][-2000:]}")
        assert workers  # the tuning's worker process
        proc.send_signal(how)
        _, err = proc.communicate(timeout=60)
        if how == signal.SIGTERM:
            assert proc.returncode == 143, err
            assert err.strip().endswith("scara-pin: terminated")
        gone = time.monotonic() + 20  # the workers do not outlive their tuning
        while any(_alive(w) for w in workers) and time.monotonic() < gone:
            time.sleep(0.2)
        assert not any(_alive(w) for w in workers), how
    kept = len(_complete(out))
    assert 4 <= kept < 40
    done = subprocess.run([*cmd[:cmd.index("40")], "6" if kept < 6 else str(kept + 1),
                           *cmd[cmd.index("40") + 1:]], env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    study = optuna.load_study(study_name="tune", storage=f"sqlite:///{out / 'study.db'}")
    assert len(_complete(out)) == max(6, kept + 1)
    assert not study.get_trials(states=(TrialState.RUNNING,))  # the killed one: FAIL


def test_study_db_is_whole_whenever_it_exists(tmp_path, monkeypatch):
    # a reader (optuna-dashboard, load_study) opening study.db while the tuning creates it
    # made one of the two fail ("table studies already exists"): the file must appear
    # holding its tables and the study, never before.  Checked each time Optuna opens a
    # storage, just after it made the tables of the file it opened.
    import sqlite3

    db = tmp_path / "w" / "study.db"
    seen = []
    real = optuna.storages.RDBStorage.__init__

    def opened(self, url, *args, **kwargs):
        real(self, url, *args, **kwargs)
        if db.exists():
            with contextlib.closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True)) as c:
                seen.append(c.execute("SELECT study_name FROM studies").fetchall())

    monkeypatch.setattr(optuna.storages.RDBStorage, "__init__", opened)
    tune("paper", VARY, SPACE[:1], trials=1, out=db.parent, sensitivity=False,
         figures=False, **TINY)
    assert seen and all(names == [("tune",)] for names in seen), seen
    assert sorted(p.name for p in db.parent.iterdir() if p.name.startswith(".study")) == []


# ---------------------------------------------------------------- errors
def test_errors_are_named(tmp_path, capsys):
    with pytest.raises(ScenarioError, match=r"both varied .* and tuned"):
        tune("paper", VARY, ["plant.friction.q3=uniform(0.1,0.2)"], out=tmp_path / "a",
             **TINY)
    with pytest.raises(ScenarioError, match="at least one --tune"):
        tune("paper", VARY, [], out=tmp_path / "a", **TINY)
    with pytest.raises(ScenarioError, match="--trials 0"):
        tune("paper", VARY, SPACE, trials=0, out=tmp_path / "a", **TINY)
    with pytest.raises(ScenarioError, match=r"controller.laws.1.beta=uniform.* refused"):
        tune("paper", VARY, ["controller.laws.1.beta=uniform(-2,1)"], out=tmp_path / "a",
             **TINY)
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("mine")
    with pytest.raises(ScaraPinError, match="not a tuning folder"):
        tune("paper", VARY, SPACE, out=tmp_path / "mine", **TINY)
    assert not (tmp_path / "a").exists()
    code = main(["tune", "paper", "--samples", "3", "--vary", VARY[0], "--tune",
                 "controller.laws.1.beta=gamma(1,2)"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "expected KEY=DIST" in err


def test_a_changed_setup_is_refused_in_the_same_folder(tiny):
    out, _ = tiny
    with pytest.raises(ScaraPinError, match="holds another tuning"):
        tune("paper", VARY, SPACE, trials=3, out=out, **{**TINY, "seed": 4})


def test_missing_optuna_names_the_extra(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "optuna", None)
    with pytest.raises(ScaraPinError, match=r"pip install 'scara-pin\[tune\]'"):
        tune("paper", VARY, SPACE, out=tmp_path / "x", **TINY)
    code = main(["tune", "paper", "--samples", "3", "--vary", VARY[0], "--tune", SPACE[0],
                 "--out", str(tmp_path / "y")])
    err = capsys.readouterr().err
    assert code == 2 and err == "scara-pin: error: tune needs Optuna: pip install " \
                                "'scara-pin[tune]'\n"


# ---------------------------------------------------------------- suggest-gains
def test_suggest_gains_meet_the_conditions_they_are_made_for(tmp_path, capsys):
    s = suggest_gains("paper", settling_time=1.0, margin=1.5)
    beta = s.values["controller.laws.0.beta"]
    # unit vector over 3 joints: beta_i = 1.5 sqrt(3) (A_i + B_i); A+B = 0.5, 0.5, 0.5
    assert beta == pytest.approx([1.5 * math.sqrt(3) * 0.5] * 3, rel=1e-3)
    assert s.values["controller.laws.0.mu"] == [4.0] * 3
    assert s.values["controller.laws.1.beta"] == pytest.approx(1.5 * 0.3)
    w = 5.83  # critically damped: w = 5.83 / T, gamma = w^2 / k (k = 500), mu = 2 w
    assert s.values["controller.laws.1.gamma"] == pytest.approx(w * w / 500, rel=1e-3)
    checks = {c.name: c for c in s.report.checks}
    eq = checks["equivalent control (unit_vector, q1,q2,q3)"]
    assert eq.holds and eq.margin == pytest.approx(1 - 1 / 1.5, rel=1e-3)
    assert checks["force beta > A+B (d1)"].holds
    # the written scenario: loads, and check-gains finds the same conditions holding
    out = tmp_path / "sg.toml"
    assert main(["suggest-gains", "paper", "--out", str(out)]) == 0
    capsys.readouterr()
    main(["check-gains", str(out)])
    table = capsys.readouterr().out
    assert "equivalent control (unit_vector, q1,q2,q3) holds" in " ".join(table.split())
    assert "force beta > A+B (d1) holds" in " ".join(table.split())
    # wider bounds, larger beta
    wide = suggest_gains("paper", sets=["bounds.friction.q3=0.3"])
    assert wide.values["controller.laws.0.beta"][2] > beta[2]
    assert main(["suggest-gains", "paper", "--out", str(out)]) == 2  # exists
    assert "exists" in capsys.readouterr().err


def test_suggest_gains_for_the_super_twisting_laws_from_their_rate_bound():
    """Levant's choice on margin * L, lambda2 at least what absorbs a friction jump."""
    from scara_pin.app.build import build
    from scara_pin.app.runner import bounds_of, disturbance_rate_of
    from scara_pin.controllers import super_twisting_bound

    s = suggest_gains("paper_super_twisting", settling_time=1.0, margin=1.5)
    spec, path = load_scenario("paper_super_twisting")
    built = build(spec, path.parent)
    A, B = bounds_of(spec, built.plant)
    L, jumps = super_twisting_bound(built.controller_model, built.laws[0], A, B,
                                    disturbance_rate_of(spec, built.plant), q0=built.q0)
    lam2 = np.asarray(s.values["controller.laws.0.lambda2"])
    lam1 = np.asarray(s.values["controller.laws.0.lambda1"])
    assert np.all(lam2 >= 1.1 * 1.5 * L * (1 - 1e-3))
    assert np.all(lam2 >= jumps / 0.02 * (1 - 1e-3))
    np.testing.assert_allclose(lam1, 1.5 * np.sqrt(lam2 / 1.1), rtol=1e-3)
    assert s.values["controller.laws.0.mu"] == [4.0] * 3
    assert {"controller.laws.1.lambda1", "controller.laws.1.lambda2",
            "controller.laws.1.gamma"} <= set(s.values)
    checks = [c for c in s.report.checks if c.name.startswith("super-twisting")]
    assert len(checks) == 6 and all(c.holds for c in checks)


def test_suggest_gains_errors():
    with pytest.raises(ScenarioError, match=r"--margin 1\.0: expected a factor > 1"):
        suggest_gains("paper", margin=1.0)
    with pytest.raises(ScenarioError, match="--settling-time 0: expected a time > 0"):
        suggest_gains("paper", settling_time=0)
