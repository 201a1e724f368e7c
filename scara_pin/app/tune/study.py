"""A tuning: an Optuna study over the gains, stored in SQLite in the tuning's folder.

:func:`tune` draws the uncertainty set's samples once (:func:`scara_pin.app.sweep.plan_sweep`,
the same draws for every trial), scores the scenario's own gains on them, and lets the
sampler (Optuna's TPE, or its CMA-ES) search the ``--tune`` ranges, each trial scored by
:func:`scara_pin.app.tune.objective.score_rows`.

The study is ``<out>/study.db`` (``optuna-dashboard sqlite:///<out>/study.db``, or
``optuna.load_study(study_name="tune", storage=...)``).  A trial is recorded complete only
when all its samples have run: Ctrl-C or SIGTERM marks the running trial failed, a killed
tuning leaves it running (marked failed at the next start); running the same command again
runs the trials still missing, up to ``--trials`` complete ones.  ``<out>/tune.json`` holds
what was asked; a resume that asks for something else (another scenario, set, range or
seed) is refused, a larger ``--trials`` continues the study.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import sys
import time
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from scara_pin.errors import ScaraPinError, ScenarioError
from scara_pin.io import atomic_path, atomic_write_text

from ..scenario import load_scenario
from ..setlang import apply_set
from ..sweep.plan import Distribution, SweepPlan, check_sweep_memory, plan_sweep, toml_value
from .evaluate import Evaluator
from .objective import Score, reference_variation, score_rows
from .space import TuneParam, lookup

__all__ = ["SAMPLERS", "STUDY_NAME", "TuneSummary", "require_optuna", "tune"]

#: The study's name inside ``study.db``.
STUDY_NAME = "tune"

#: The samplers ``--sampler`` may name.
SAMPLERS = ("tpe", "cmaes")

#: Each gain alone times these factors, for the best gains' sensitivity.
SENSITIVITY_FACTORS = (0.9, 1.1)

_LOCK = ".tune.lock"
_OWN = ("tune.json", "study.db", "study.db-journal", "tuned.toml", "report.txt",
        "trials.csv", "history.png", "held.png", _LOCK)


def require_optuna() -> Any:
    """Import Optuna, or say in one line which extra installs it.

    Returns
    -------
    module
        :mod:`optuna`.

    Raises
    ------
    ScaraPinError
        Optuna is not installed.
    """
    try:
        import optuna
    except ImportError:
        raise ScaraPinError("tune needs Optuna: pip install 'scara-pin[tune]'") from None
    return optuna


@dataclass
class TuneSummary:
    """What :func:`tune` returns.

    Attributes
    ----------
    folder : pathlib.Path
        The tuning's folder.
    best_gains : dict
        The best trial's gains (dotted key to value).
    best : Score
        Its score over the samples.
    given_gains : dict
        The scenario's own values of the tuned keys.
    given : Score
        Their score over the same samples.
    trials : int
        Complete trials in the study.
    best_trial : int
        The best trial's number.
    sliding_failures : list of str
        The scenario's sliding conditions that the best gains violate (allowed, reported).
    sensitivity : list of dict
        Each gain alone times :data:`SENSITIVITY_FACTORS`: ``key``, ``factor``, ``value``,
        ``held``, ``samples``, ``cost``.
    study : optuna.study.Study
        The study itself (its storage is ``folder/study.db``).
    files : list of pathlib.Path
        The files written.
    """

    folder: Path
    best_gains: dict[str, Any]
    best: Score
    given_gains: dict[str, Any]
    given: Score
    trials: int
    best_trial: int
    sliding_failures: list[str]
    sensitivity: list[dict[str, Any]]
    study: Any = None
    files: list[Path] = field(default_factory=list)


def _setup(plan: SweepPlan, space: Sequence[TuneParam], sampler: str) -> dict[str, Any]:
    return {"scenario": plan.scenario_path, "scenario_sha256": plan.scenario_sha256,
            "sets": list(plan.sets), "vary": [f"{d.key}={d}" for d in plan.vary],
            "tune": [str(p) for p in space], "samples": len(plan.samples),
            "seed": plan.seed, "sampler": sampler}


def setup_key(setup: Mapping[str, Any]) -> str:
    """A short hash of what a tuning asked for (the default folder's name ends with it).

    Parameters
    ----------
    setup : mapping
        The content of ``tune.json``.

    Returns
    -------
    str
    """
    asked = {k: v for k, v in setup.items() if k != "scenario_sha256"}
    return hashlib.sha256(json.dumps(asked, sort_keys=True).encode()).hexdigest()[:12]


def _check_folder(out: Path, setup_json: str) -> None:
    if out.exists() and not out.is_dir():
        raise ScaraPinError(f"'{out}' is a file; expected a tuning folder for --out")
    if not out.is_dir():
        return
    mine = out / "tune.json"
    if mine.is_file():
        if mine.read_text(encoding="utf-8", errors="replace") != setup_json:
            raise ScaraPinError(
                f"'{out}' holds another tuning (its tune.json differs: another scenario, "
                "--set, --vary, --tune, --samples, --seed or --sampler, or the scenario "
                "file was edited since); choose another --out")
        return
    others = sorted(p.name for p in out.iterdir() if p.name != _LOCK)
    if others:
        raise ScaraPinError(f"'{out}' is not a tuning folder (no tune.json) and holds "
                            f"{', '.join(others[:5])}; choose a new or empty --out")


@contextlib.contextmanager
def _lock(out: Path) -> Iterator[None]:
    """One tuning at a time per folder (an ``flock``, released however the process ends)."""
    fd = os.open(out / _LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise
            raise ScaraPinError(f"another tuning is running in '{out}'; wait for it to "
                                "finish (or stop it), then run the command again to "
                                "resume") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        yield
    finally:
        os.close(fd)


def _create_study_file(optuna: Any, db: Path) -> None:
    """Create ``db`` holding the empty study, atomically, unless it exists.

    Opening an SQLite study with Optuna creates its tables when they are missing: a reader
    (``optuna-dashboard``, ``optuna.load_study``) that opened the file while this process
    was creating them would make one of the two fail ("table studies already exists").
    The tables and the study are made in a temporary file beside it, renamed into place
    once its connections are closed, so whoever opens ``study.db`` finds it whole.
    """
    if db.exists():
        return
    with atomic_path(db) as tmp:
        tmp.unlink()  # SQLite makes its own file
        storage = optuna.storages.RDBStorage(f"sqlite:///{tmp.resolve()}")
        try:
            optuna.create_study(storage=storage, study_name=STUDY_NAME,
                                direction="minimize")
        finally:
            storage.engine.dispose()  # no connection left on the file being renamed


def _score_attrs(score: Score, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """A score and each sample's verdict, as a trial's user attributes (JSON)."""
    conditions = sorted({k[len("holds."):] for r in rows for k, v in r.items()
                         if k.startswith("holds.") and v is False})
    return {"held": score.held, "samples": score.samples, "cost": score.cost,
            "tracking": score.tracking, "force": score.force, "variation": score.variation,
            "held_samples": "".join("1" if r.get("objectives.holds") is True else "0"
                                    for r in rows),
            "sliding_failures": conditions}


def _score_of(attrs: Mapping[str, Any], value: float) -> Score:
    return Score(int(attrs["held"]), int(attrs["samples"]), float(attrs["cost"]),
                 float(attrs["tracking"]), float(attrs["force"]),
                 float(attrs["variation"]), float(value))


def given_gains(plan: SweepPlan, space: Sequence[TuneParam]) -> dict[str, Any]:
    """The scenario's own values of the tuned keys (``--set`` applied).

    Parameters
    ----------
    plan : SweepPlan
    space : sequence of TuneParam

    Returns
    -------
    dict
        Key to value (a list for a list of gains; None when the scenario has none).
    """
    data = tomllib.loads(Path(plan.scenario_path).read_text(encoding="utf-8"))
    for a in plan.sets:
        data = apply_set(data, a)
    return {p.key: lookup(data, p.key) for p in space}


def _check_space(plan: SweepPlan, space: Sequence[TuneParam]) -> None:
    keys = [p.key for p in space]
    if not keys:
        raise ScenarioError("tune needs at least one --tune KEY=DIST")
    if len(set(keys)) != len(keys):
        raise ScenarioError(f"--tune names a key twice: {keys}")
    both = sorted(set(keys) & {d.key for d in plan.vary})
    if both:
        raise ScenarioError(f"{both[0]} is both varied (--vary) and tuned (--tune); "
                            "a key is one or the other")
    for p in space:  # each key must be settable: its lowest value gives a valid scenario
        value = p.args[0]
        try:
            load_scenario(plan.scenario_path, [*plan.sets, f"{p.key}={toml_value(value)}"])
        except ScaraPinError as exc:
            raise ScenarioError(f"--tune {p}: the scenario with {p.key}={value!r} is "
                                f"refused: {exc}") from None


def tune(
    scenario: str | os.PathLike[str],
    vary: Sequence[str | Distribution],
    space: Sequence[str | TuneParam],
    *,
    samples: int = 50,
    trials: int = 50,
    workers: int | None = None,
    scheduler: str | None = None,
    seed: int = 0,
    sets: Sequence[str] = (),
    sampler: str = "tpe",
    out: str | os.PathLike[str] | None = None,
    sensitivity: bool = True,
    figures: bool = True,
    progress: bool | None = None,
    memory_limit: float | None = None,
) -> TuneSummary:
    """Tune gains for robustness over a Monte Carlo uncertainty set (or resume a tuning).

    Parameters
    ----------
    scenario : str or path
        Scenario file or packaged name (``"paper"``); its own gains are the given ones.
    vary : sequence of str or Distribution
        The uncertainty set, in the sweep's ``--vary`` language
        (``"plant.friction.q3=uniform(0.05,0.3)"``); drawn once, the same for every trial.
    space : sequence of str or TuneParam
        The gains searched (``"controller.laws.0.beta=uniform(0.3,3)"``,
        ``loguniform(a,b)``, ``choice(...)``).
    samples : int, optional
        Samples of the uncertainty set.
    trials : int, optional
        Complete trials the study should hold (a resume runs the missing ones; the given
        gains are trial 0 when they lie within the ranges).
    workers : int, optional
        Local worker processes (default: all cores).
    scheduler : str, optional
        A Dask distributed scheduler's address instead of local processes.
    seed : int, optional
        Seed of the draws and of the sampler: the same call gives the same trials.
    sets : sequence of str, optional
        Fixed ``--set`` assignments applied to every sample.
    sampler : str, optional
        ``"tpe"`` (Optuna's TPESampler) or ``"cmaes"`` (its CmaEsSampler; floats only).
    out : path, optional
        The tuning folder (default ``runs/tune-<scenario>-<key>``, found again by the same
        call).
    sensitivity : bool, optional
        Also run the best gains with each gain alone times 0.9 and 1.1.
    figures : bool, optional
        Write ``history.png`` and ``held.png``.
    progress : bool, optional
        A line per trial on stderr (default: on a terminal).
    memory_limit : float, optional
        Bytes the samples running at once may hold (local workers).

    Returns
    -------
    TuneSummary

    Raises
    ------
    ScaraPinError
        Optuna missing (naming the ``tune`` extra); a bad ``--vary``/``--tune``, a key
        both varied and tuned, ``trials`` below 1, an unknown sampler; ``out`` holding
        another tuning or other files, or a tuning running in it.
    """
    optuna = require_optuna()
    if sampler not in SAMPLERS:
        raise ScenarioError(f"--sampler {sampler!r}: expected one of {', '.join(SAMPLERS)}")
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ScenarioError(f"--trials {trials!r}: expected a whole number >= 1")
    from ..sweep.plan import parse_vary
    from .space import parse_tune

    dists = [parse_vary(v) if isinstance(v, str) else v for v in vary]
    params = [parse_tune(p) if isinstance(p, str) else p for p in space]
    if not dists:
        raise ScenarioError("tune needs at least one --vary KEY=DIST (the uncertainty set)")
    if sampler == "cmaes" and any(p.kind == "choice" for p in params):
        raise ScenarioError("--sampler cmaes searches numbers only; use tpe for choice(...)")
    scen = os.fspath(scenario) if isinstance(scenario, os.PathLike) else scenario
    plan = plan_sweep(scen, dists, samples=samples, seed=seed, sets=list(sets))
    _check_space(plan, params)
    setup = _setup(plan, params, sampler)
    setup_json = json.dumps(setup, indent=1, sort_keys=True)
    folder = (Path(out) if out is not None else
              Path("runs") / f"tune-{Path(plan.scenario_path).stem}-{setup_key(setup)}")
    _check_folder(folder, setup_json)
    ev = Evaluator(plan, workers=workers, scheduler=scheduler, memory_limit=memory_limit,
                   notify=lambda text: print(f"scara-pin: {text}", file=sys.stderr,
                                             flush=True))
    if not scheduler:
        check_sweep_memory(plan, min(ev.workers, len(plan.samples)), memory_limit)
    folder.mkdir(parents=True, exist_ok=True)
    with _lock(folder):
        _check_folder(folder, setup_json)
        if not (folder / "tune.json").exists():
            atomic_write_text(folder / "tune.json", setup_json)
        return _run(optuna, folder, plan, params, sampler, trials, ev, sensitivity=sensitivity,
                    figures=figures, progress=progress)


def _make_sampler(optuna: Any, kind: str, seed: int) -> Any:
    if kind == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    return optuna.samplers.TPESampler(seed=seed)


def _say(progress: bool | None, text: str) -> None:
    if progress or (progress is None and sys.stderr.isatty()):
        sys.stderr.write(text + "\n")
        sys.stderr.flush()


def _run(optuna: Any, folder: Path, plan: SweepPlan, params: Sequence[TuneParam],
         sampler: str, trials: int, ev: Evaluator, *, sensitivity: bool, figures: bool,
         progress: bool | None) -> TuneSummary:
    from optuna.trial import TrialState, create_trial

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    _create_study_file(optuna, folder / "study.db")
    storage = f"sqlite:///{(folder / 'study.db').resolve()}"
    # the sampler's seed: the tuning's, advanced by the trials already made, so that a
    # resumed study does not draw its first trials' random start again
    before = len(optuna.create_study(storage=storage, study_name=STUDY_NAME,
                                     direction="minimize", load_if_exists=True).trials)
    study = optuna.load_study(study_name=STUDY_NAME, storage=storage,
                              sampler=_make_sampler(optuna, sampler, plan.seed + before))
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study.tell(t.number, state=TrialState.FAIL)  # a killed tuning's (we hold the lock)
    given = given_gains(plan, params)
    distributions = {p.key: p.distribution() for p in params}
    with ev:
        attrs = study.user_attrs
        if "given" not in attrs:  # the scenario's own gains on the same samples
            rows = ev.rows({})
            tv_ref = reference_variation(rows)
            score = score_rows(rows, tv_ref)
            record = {"gains": given, "tv_ref": tv_ref, "value": score.value,
                      **_score_attrs(score, rows)}
            inside = all(p.contains(given[p.key]) for p in params)
            if inside and not study.get_trials(deepcopy=False):
                study.add_trial(create_trial(
                    params={p.key: given[p.key] for p in params}, distributions=distributions,
                    value=score.value, user_attrs={**_score_attrs(score, rows),
                                                   "given": True}))
            study.set_user_attr("given", record)
            _say(progress, f"given gains: held {score.held}/{score.samples}, "
                           f"cost {score.cost:.4g}")
        tv_ref = dict(study.user_attrs["given"]["tv_ref"])

        def objective(trial: Any) -> float:
            gains = {}
            for p in params:
                if p.kind == "choice":
                    gains[p.key] = trial.suggest_categorical(p.key, list(p.args))
                else:
                    gains[p.key] = trial.suggest_float(p.key, p.args[0], p.args[1],
                                                       log=p.kind == "loguniform")
            started = time.monotonic()
            rows = ev.rows(gains)
            score = score_rows(rows, tv_ref)
            for k, v in _score_attrs(score, rows).items():
                trial.set_user_attr(k, v)
            trial.set_user_attr("seconds", time.monotonic() - started)
            shown = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                              for k, v in gains.items())
            _say(progress, f"trial {trial.number}: held {score.held}/{score.samples}, "
                           f"cost {score.cost:.4g} ({shown})")
            return score.value

        def complete() -> int:
            return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))

        while complete() < trials:  # exactly `trials` complete ones (a resume: the rest)
            study.optimize(objective, n_trials=trials - complete())
        best_trial = study.best_trial
        best_gains = {p.key: best_trial.params[p.key] for p in params}
        sens: list[dict[str, Any]] = []
        if sensitivity:
            kept = study.user_attrs.get("sensitivity") or {}
            if kept.get("trial") == best_trial.number:
                sens = kept["rows"]
            else:
                for p in params:
                    if p.kind == "choice":
                        continue
                    for factor in SENSITIVITY_FACTORS:
                        gains = {**best_gains, p.key: best_gains[p.key] * factor}
                        score = score_rows(ev.rows(gains), tv_ref)
                        sens.append({"key": p.key, "factor": factor, "value": gains[p.key],
                                     "held": score.held, "samples": score.samples,
                                     "cost": score.cost})
                study.set_user_attr("sensitivity", {"trial": best_trial.number, "rows": sens})
    g = study.user_attrs["given"]
    summary = TuneSummary(
        folder=folder, best_gains=best_gains, best=_score_of(best_trial.user_attrs,
                                                             best_trial.value),
        given_gains=g["gains"], given=_score_of(g, g["value"]), trials=complete(),
        best_trial=best_trial.number,
        sliding_failures=list(best_trial.user_attrs.get("sliding_failures", [])),
        sensitivity=sens, study=study)
    from .outputs import write_outputs

    summary.files = write_outputs(summary, plan, params, sampler, figures=figures)
    return summary
