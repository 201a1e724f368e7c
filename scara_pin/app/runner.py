"""Run a scenario end to end: simulate, summarise, write the result folder atomically."""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
import time
from collections.abc import Callable, MutableMapping
from dataclasses import dataclass, field, replace
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from scara_pin.controllers import SuperTwistingLaw, check_sliding_conditions
from scara_pin.errors import ScaraPinError, ScenarioError
from scara_pin.io import atomic_write_text, default_mode, refuse_existing_folder
from scara_pin.jit import interpreting
from scara_pin.plant import Constant, Plant, Sinusoid
from scara_pin.results import SimResult
from scara_pin.simulate import default_memory_limit, result_bytes, simulate

from .build import Built, build
from .figure_processes import Drawers, start_drawers
from .metrics import summarize
from .recording import keep_every
from .schema import Scenario

__all__ = [
    "PAPER_FIGURES",
    "PostprocessingError",
    "RunEstimate",
    "RunOutput",
    "bounds_of",
    "check_memory",
    "disturbance_rate_of",
    "estimate_run",
    "expected_figures",
    "friction_provenance",
    "run_scenario",
    "simulate_scenario",
    "sliding_report",
]

#: File names of the paper's Figures 3-7 for the SCARA's joints.
PAPER_FIGURES = {"q1": "fig3_q1.png", "q2": "fig4_q2.png", "q3": "fig5_q3.png",
                 "d1": "fig6_d1.png", "force": "fig7_force.png"}


@dataclass
class RunOutput:
    """What a run produced.

    Attributes
    ----------
    folder : pathlib.Path or None
        The result folder (None when nothing was written).
    summary : dict
    result : SimResult
    files : list of pathlib.Path
    compare : SimResult or None
        The other discretisation's result with ``--compare``.
    """

    folder: Path | None
    summary: dict[str, Any]
    result: SimResult
    files: list[Path] = field(default_factory=list)
    compare: SimResult | None = None


def bounds_of(scenario: Scenario, plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    """The designer's bounds A (disturbance) and B (friction) per joint.

    Defaults: the plant's own disturbance bounds and friction levels.

    Parameters
    ----------
    scenario : Scenario
        Its ``bounds`` table, if given.
    plant : Plant
        The plant built from it.

    Returns
    -------
    A, B : numpy.ndarray, shape (nv,)
    """
    model = plant.model
    spec = scenario.bounds
    A = (model.joint_values(spec.disturbance, "bounds.disturbance")
         if spec.disturbance is not None else np.nan_to_num(plant.disturbance_bounds(),
                                                             posinf=0.0))
    B = (model.joint_values(spec.friction, "bounds.friction")
         if spec.friction is not None else plant.alpha.copy())
    return A, B


def sliding_report(built: Built, A: np.ndarray, B: np.ndarray,
                   memo: MutableMapping[Any, Any] | None = None) -> Any:
    """The sliding conditions of a built scenario's gains (:func:`check_sliding_conditions`).

    Parameters
    ----------
    built : Built
    A, B : numpy.ndarray
        Disturbance and friction bounds per joint (:func:`bounds_of`).
    memo : mutable mapping, optional
        :func:`check_sliding_conditions`'s ``memo`` (a sweep's worker keeps one).

    Returns
    -------
    SlidingReport
    """
    bounds = {"disturbance": A, "friction": B}
    if any(isinstance(law, SuperTwistingLaw) for law in built.laws):
        bounds["disturbance_rate"] = disturbance_rate_of(built.scenario, built.plant)
    with interpreting():  # the trajectories' samples it takes: as build() evaluates them
        return check_sliding_conditions(
            built.controller_model, built.controller, bounds, q0=built.q0, v0=built.v0,
            memo=memo,
        )


def disturbance_rate_of(scenario: Scenario, plant: Plant) -> np.ndarray:
    """The designer's bound R on the disturbance's rate, ``|dw_i/dt| <= R_i``, per joint.

    Default: the plant's own signals' (``|amplitude omega|`` for a sinusoid, 0 for a
    constant, inf for bounded noise or a disturbance function: no bound).

    Parameters
    ----------
    scenario : Scenario
        Its ``bounds.disturbance_rate``, if given.
    plant : Plant
        The plant built from it.

    Returns
    -------
    numpy.ndarray, shape (nv,)
    """
    model = plant.model
    if scenario.bounds.disturbance_rate is not None:
        return model.joint_values(scenario.bounds.disturbance_rate, "bounds.disturbance_rate")
    if plant.disturbance_function is not None:
        return np.full(model.nv, math.inf)
    out = np.zeros(model.nv)
    for i, sig in plant.disturbance_signals:
        if isinstance(sig, Sinusoid):
            out[i] += abs(sig.amplitude * sig.omega)
        elif not isinstance(sig, Constant):
            out[i] = math.inf
    return out


def simulate_scenario(
    scenario: Scenario,
    base_dir: Path | None = None,
    *,
    discretization: str | None = None,
    progress: bool | None = None,
    memory_limit: float | None = None,
    engine: str | None = None,
    warn: Callable[[str], None] | None = None,
    compile: str = "now",
    notify: Callable[[str], None] | None = None,
    models: Callable[..., Any] | None = None,
    sliding: Callable[[Built, np.ndarray, np.ndarray], Any] | None = None,
    controllers: Callable[..., tuple] | None = None,
) -> tuple[SimResult, dict[str, Any], Built]:
    """Build and simulate a scenario; return the result, its summary and what was built.

    Parameters
    ----------
    scenario : Scenario
    base_dir : path, optional
        Folder of the scenario file (relative URDF paths).
    discretization : str, optional
        Overrides the scenario's controller discretisation.
    progress : bool, optional
        Progress bar (default: on a terminal).
    memory_limit : float, optional
        Largest size of the result [bytes] (default: half the available memory); a larger
        run is refused before it starts, naming the keys to change (:func:`check_memory`).
    engine : {"auto", "compiled", "reference", "interpreted"}, optional
        Overrides the scenario's ``engine``.  With ``"auto"``, the reason the compiled
        engine did not run the scenario is in ``summary["engine_reason"]``.
    warn : callable, optional
        Called with each warning about the scenario (a contact pressed at t = 0, an
        initial position outside the limits) before the simulation starts; all of them
        are in ``summary["warnings"]`` too.
    compile, notify
        As :func:`scara_pin.simulate`'s: what ``"auto"`` does when the compiled loop is
        not built yet, and who is told when a compilation starts.
    models, controllers : callable, optional
        Make the robot models and the controller (:func:`scara_pin.app.build.build`'s).
    sliding : callable, optional
        ``sliding(built, A, B)`` gives the sliding conditions' report (default
        :func:`sliding_report`; a sweep's worker passes its cache of it).

    Returns
    -------
    result : SimResult
    summary : dict
    built : Built
    """
    built = build(scenario, base_dir, discretization=discretization, models=models,
                  controllers=controllers)
    check_memory(built, memory_limit)
    for text in built.warnings if warn is not None else ():
        warn(text)  # before the run, which may be long
    disc = discretization or scenario.controller.discretization
    A, B = bounds_of(scenario, built.plant)
    report = (sliding or sliding_report)(built, A, B)
    choice = engine or scenario.engine
    every = scenario.record_every
    full = every == 1 or _full_record_fits(built, memory_limit)  # metrics from every step
    start = time.perf_counter()
    result = simulate(built.plant, built.controller, built.q0, built.v0, scenario.duration,
                      dt=scenario.dt, control_period=built.control_period, progress=progress,
                      record_every=1 if full else every, memory_limit=math.inf,
                      engine=choice, compile=compile, notify=notify)
    wall = time.perf_counter() - start
    result.metadata = result.metadata.replace(
        scenario=scenario.to_dict(),
        scenario_name=scenario.name,
        discretization=disc,
        seed=scenario.seed,
        controller=tuple(law.describe() for law in built.laws),
        controller_overrides=dict(scenario.controller.overrides),
        plant_overrides=dict(scenario.plant.overrides),
    )
    summary = summarize(
        result, scenario=scenario.name, discretization=disc,
        control_period=built.control_period, seed=scenario.seed, wall_time_s=wall,
        laws=built.laws, model=built.controller_model, bounds_a=A, bounds_b=B,
        sliding_conditions=report.to_dict(), objectives=scenario.objectives,
    )
    result = keep_every(result, every) if full else result  # the rows record_every keeps
    summary["metrics_from"] = "every step" if full else f"one step in {every}"
    diff = _mismatch(scenario)
    if diff:
        summary["model_mismatch"] = diff
    summary["engine"] = result.metadata.engine
    summary["engine_reason"] = (result.metadata.engine_reason
                                if result.metadata.engine != "compiled" else None)
    summary["plant_friction"] = friction_provenance(built.plant)
    summary["warnings"] = list(built.warnings)
    if not full:
        summary["warnings"].append(
            f"the metrics come from the rows kept (one step in {every}): recording every "
            "step for them would exceed the memory limit; a contact or a peak between two "
            "kept rows is missed")
    return result, summary, built


def _full_record_fits(built: Built, limit: float | None) -> bool:
    """Whether the run's record of every step fits in memory (as ``record_every = 1``)."""
    full = estimate_run(replace(built, scenario=built.scenario.model_copy(
        update={"record_every": 1})))
    allowed = default_memory_limit() if limit is None else float(limit)
    return full.bytes <= allowed


def friction_provenance(plant: Plant) -> dict[str, dict[str, dict[str, Any]]]:
    """Each joint's Coulomb level and viscous coefficient, and where it came from.

    Parameters
    ----------
    plant : Plant

    Returns
    -------
    dict
        ``{"coulomb": {joint: {"value", "source"}}, "viscous": {...}}`` with source
        ``"scenario"`` or ``"urdf"`` (the URDF's ``<dynamics friction damping>``, 0 when
        the URDF gives none).
    """
    names = plant.model.joint_names
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for key, values in (("coulomb", plant.alpha), ("viscous", plant.viscous)):
        sources = plant.friction_sources[key]
        out[key] = {n: {"value": float(values[i]),
                        "source": "scenario" if sources[n] == "given" else "urdf"}
                    for i, n in enumerate(names)}
    return out


def _mismatch(scenario: Scenario) -> dict[str, Any]:
    """Which parameters differ between the plant's and the controller's models."""
    p, c = scenario.plant.overrides, scenario.controller.overrides
    out = {}
    for key in sorted(set(p) | set(c)):
        if p.get(key) != c.get(key):
            out[key] = {"plant": p.get(key, "urdf"), "controller": c.get(key, "urdf")}
    return out


@dataclass(frozen=True)
class RunEstimate:
    """What a run will take, known before it starts.

    Attributes
    ----------
    steps : int
        Plant steps.
    rows : int
        Rows the result keeps (``record_every``).
    bytes : int
        Memory the result's arrays will hold.
    """

    steps: int
    rows: int
    bytes: int


def estimate_run(built: Built) -> RunEstimate:
    """Steps, rows and memory of a built scenario's run (:func:`scara_pin.result_bytes`).

    Parameters
    ----------
    built : Built

    Returns
    -------
    RunEstimate
    """
    sc = built.scenario
    steps = max(1, round(sc.duration / sc.dt))
    every = sc.record_every
    rows = steps // every + 1 + (1 if steps % every else 0)
    model = built.plant_model
    size = result_bytes(rows, model.nq, model.nv, built.plant.n_contacts,
                        built.controller.log_shapes)
    return RunEstimate(steps, rows, size)


def check_memory(built: Built, limit: float | None = None, copies: int = 1) -> RunEstimate:
    """Refuse a run whose result would not fit in memory, naming the keys to change.

    Parameters
    ----------
    built : Built
    limit : float, optional
        Bytes allowed (default: half the available memory, :func:`default_memory_limit`).
    copies : int, optional
        Results held at once (2 with ``--compare``).

    Returns
    -------
    RunEstimate

    Raises
    ------
    ScenarioError
        Naming ``duration``, ``dt`` and ``record_every`` with the estimate and the limit.
    """
    est = estimate_run(built)
    allowed = default_memory_limit() if limit is None else float(limit)
    need = est.bytes * copies
    if need > allowed:
        sc = built.scenario
        raise ScenarioError(
            f"scenario '{sc.name}': duration={sc.duration:g} s at dt={sc.dt:g} s is "
            f"{est.steps:,} steps; keeping every {sc.record_every} ({est.rows:,} rows"
            f"{' x 2 runs' if copies > 1 else ''}) needs {need / 1e9:.3g} GB, over the limit "
            f"of {allowed / 1e9:.3g} GB; raise record_every (e.g. --set record_every="
            f"{max(2, math.ceil(sc.record_every * need / allowed))}), shorten duration, or "
            "raise the limit (--max-memory)"
        )
    return est


def _reserve_folder(folder: Path) -> Path:
    """Claim a result folder name atomically (``mkdir``), the next free one if taken."""
    base, i = folder, 1
    while True:
        try:
            folder.mkdir()
            return folder
        except FileExistsError:  # taken meanwhile (even an explicit --out): keep the result
            i += 1
            folder = base.with_name(f"{base.name}-{i}")


def _default_folder(name: str) -> Path:
    return Path("runs") / f"{name}-{datetime.now().strftime('%Y%m%d-%H%M%S')}"


class PostprocessingError(ScaraPinError, RuntimeError):
    """A figure or the replay of a finished run failed; the result folder is kept.

    Parameters
    ----------
    message : str
    folder : pathlib.Path
        Where the result was written.

    Attributes
    ----------
    folder : pathlib.Path
    """

    def __init__(self, message: str, *, folder: Path) -> None:
        super().__init__(message)
        self.folder = folder


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def json_default(obj: Any) -> Any:
    """``json.dumps(default=...)`` for numpy arrays and scalars.

    Parameters
    ----------
    obj : object

    Returns
    -------
    list or scalar
    """
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _write_figures(result: SimResult, folder: Path, names: Any, compare: SimResult | None,
                   part: tuple[int, int] | None) -> list[Path]:
    from scara_pin.viz import figures

    return figures.write_figures(result, folder, names=names, compare=compare, part=part)


def expected_figures(scenario: Scenario, compare: bool = False) -> list[tuple[str, int]]:
    """The figures a run of ``scenario`` will likely have, before it runs.

    A joint figure for each joint a joint-space law names (a law on all joints,
    ``joints`` not given, counts the joints of ``initial.q`` when it is a list), then the
    force figure of the plant's contacts: what
    :func:`scara_pin.viz.figures.prepare_figures` makes the panels of ahead.  A guess from
    the scenario alone (the figures are those of the result's columns): a wrong one
    costs only a processor's otherwise idle time.

    Parameters
    ----------
    scenario : Scenario
    compare : bool, optional
        Two runs compared on each figure.

    Returns
    -------
    list of (str, int)
        ``("joint", n_runs)`` entries, then ``("force", n_contacts)`` when there are
        contacts.
    """
    joints: set[str] = set()
    every = 0  # the joints of a law on all of them
    for law in scenario.controller.laws:
        if getattr(law, "frame", None) is not None:  # a task-space law: no joint figures
            continue
        one, named = getattr(law, "joint", None), getattr(law, "joints", None)
        if isinstance(one, str):
            joints.add(one)
        elif named is not None:
            joints.update(named)
        elif "joints" in type(law).model_fields and isinstance(scenario.initial.q, list):
            every = len(scenario.initial.q)
    n_runs = 2 if compare else 1
    expected = [("joint", n_runs)] * max(len(joints), every)
    if scenario.plant.contacts:
        expected.append(("force", len(scenario.plant.contacts)))
    return expected


def run_scenario(
    scenario: Scenario,
    base_dir: Path | None = None,
    *,
    out: str | os.PathLike[str] | None = None,
    discretization: str | None = None,
    compare: bool = False,
    figures: bool = True,
    replay: bool = True,
    progress: bool | None = None,
    memory_limit: float | None = None,
    warn: Callable[[str], None] | None = None,
    compile: str = "now",
    notify: Callable[[str], None] | None = None,
    drawers: Drawers | None = None,
) -> RunOutput:
    """Run a scenario and write its folder: result.npz, summary.json, figures, replay.html.

    Everything is written into a temporary folder beside the target, which is renamed into
    place at the end: an interrupted or failed run leaves no folder that looks whole.

    Parameters
    ----------
    scenario : Scenario
    base_dir : path, optional
        Folder of the scenario file.
    out : path, optional
        Result folder (default ``runs/<scenario>-<timestamp>``); must not exist yet.
    discretization : str, optional
        Overrides the scenario's.
    compare : bool, optional
        Also run the other discretisation and overlay it on the figures.
    figures, replay : bool, optional
        Write the PNG figures / the meshcat HTML replay.
    progress : bool, optional
        Progress bars.
    memory_limit : float, optional
        Largest size of the results [bytes] (default: half the available memory).
    warn : callable, optional
        Called with each warning about the scenario before its run starts
        (:func:`simulate_scenario`).
    compile, notify
        As :func:`simulate_scenario`'s.
    drawers : Drawers, optional
        Drawing processes the caller started earlier
        (:func:`~scara_pin.app.figure_processes.start_drawers`; the command line starts
        them before its own imports, so that they import matplotlib meanwhile): they
        draw the figures, and they are closed when this returns or raises.  Default:
        started here (when the figures are drawn and processes can be forked).

    Returns
    -------
    RunOutput

    Raises
    ------
    PostprocessingError
        The simulation finished and its folder is written (result.npz, summary.json), but
        a figure or the replay failed: the error says which, and where the result is.
    """
    explicit = out is not None
    folder = Path(out) if explicit else _default_folder(scenario.name)
    try:
        if explicit:
            refuse_existing_folder(folder)
        try:
            folder.parent.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".tmp",
                                        dir=folder.parent))
        except OSError as exc:
            raise ScaraPinError(f"cannot write the result folder in '{folder.parent}': "
                                f"{exc.strerror or exc}") from None
    except BaseException:
        if drawers is not None:
            drawers.close(stop=True)
        raise
    if not figures and drawers is not None:
        drawers.close(stop=True)
        drawers = None
    # the processes that will draw the figures start while the run does (the replay
    # needs no server: its page is written from its commands)
    if drawers is None:
        drawers = start_drawers(figures)
    if drawers is not None:
        drawers.prepare(expected_figures(scenario, compare))
    try:
        os.chmod(tmp, default_mode(directory=True))
        result, summary, built = simulate_scenario(
            scenario, base_dir, discretization=discretization, progress=progress,
            memory_limit=None if memory_limit is None else memory_limit / (1 + compare),
            warn=warn, compile=compile, notify=notify)
        other = None
        if compare:
            disc = summary["discretization"]
            alt = "explicit" if disc == "implicit" else "implicit"
            other, other_summary, _ = simulate_scenario(
                scenario, base_dir, discretization=alt, progress=progress,
                memory_limit=None if memory_limit is None else memory_limit / 2,
                compile=compile, notify=notify)
            summary["compare"] = {k: other_summary[k] for k in (
                "discretization", "tracking_rmse", "steady_max_abs_error", "reaching_time",
                "final_force", "control_total_variation_per_s",
                "steady_control_total_variation_per_s", "wall_time_s") if k in other_summary}
        files: list[str] = []
        result.save(tmp / "result.npz")
        files.append("result.npz")
        if other is not None:
            other.save(tmp / f"result_{other.metadata.discretization}.npz")
            files.append(f"result_{other.metadata.discretization}.npz")
        # what follows the simulation may fail without losing it: the folder is kept
        failed: dict[str, str] = {}
        names = (PAPER_FIGURES if set(result.joint_names) == {"q1", "q2", "q3", "d1"}
                 else None)
        if figures and drawers is not None:
            drawers.draw(result, tmp, names, other)
        if replay:  # meanwhile
            from scara_pin.viz import replay as make_replay

            try:
                make_replay(result, built.plant_model, html=tmp / "replay.html")
            except Exception as exc:
                failed["replay.html"] = _one_line(exc)
        if figures:
            try:
                drawn = (_write_figures(result, tmp, names, other, None) if drawers is None
                         else drawers.files())
                files += [Path(p).name for p in drawn]
            except Exception as exc:
                failed["figures"] = _one_line(exc)
        if replay and "replay.html" not in failed:
            files.append("replay.html")
        summary["files"] = files
        if failed:
            summary["postprocessing_errors"] = failed
        atomic_write_text(tmp / "summary.json",
                          json.dumps(summary, indent=2, default=json_default) + "\n")
        folder = _reserve_folder(folder)
        os.rename(tmp, folder)  # onto the empty folder just reserved: atomic
        if drawers is not None:
            drawers.close()
    except BaseException as exc:
        with contextlib.suppress(OSError):
            shutil.rmtree(tmp)
        if drawers is not None:
            drawers.close(stop=True)
        if isinstance(exc, OSError):
            where = f" '{exc.filename}'" if exc.filename else ""
            raise ScaraPinError(f"cannot write the result{where}: "
                                f"{exc.strerror or exc}") from None
        raise
    if failed:
        raise PostprocessingError(
            f"the run finished and its result is kept in '{folder}' (result.npz, "
            "summary.json), but writing " + "; ".join(f"{k} failed: {v}"
                                                   for k, v in failed.items()),
            folder=folder)
    return RunOutput(folder, summary, result, [folder / f for f in files], other)
