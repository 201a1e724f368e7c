"""A tuning's files: ``tuned.toml``, ``report.txt``, ``trials.csv`` and the figures."""

from __future__ import annotations

import csv
import io
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from scara_pin.io import atomic_write_bytes, atomic_write_text

from ..scenario import load_scenario
from ..schema import ObjectivesSpec
from ..setlang import apply_set
from ..sweep.plan import SweepPlan, toml_value
from .objective import ERROR_CAP
from .tomlout import dump_toml

__all__ = ["scenario_with", "tune_report", "write_outputs"]


def _gain(v: Any) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def _absolute_urdfs(data: Any, base: Path) -> Any:
    """Relative URDF paths made absolute (the written scenario lives elsewhere)."""
    if isinstance(data, dict):
        out = {}
        for k, v in data.items():
            if k == "urdf" and isinstance(v, str) and (base / v).is_file() \
                    and not Path(v).is_absolute():
                v = str((base / v).resolve())
            out[k] = _absolute_urdfs(v, base)
        return out
    if isinstance(data, list):
        return [_absolute_urdfs(v, base) for v in data]
    return data


def scenario_with(scenario_path: str | Path, sets: Sequence[str],
                  values: Mapping[str, Any], comment: str) -> str:
    """A scenario's TOML text with ``sets`` and then ``values`` written in.

    Parameters
    ----------
    scenario_path : str or path
        The scenario file.
    sets : sequence of str
        ``--set`` assignments applied first.
    values : mapping
        Dotted key to value (the gains).
    comment : str
        The comment lines at the top (how the values were found).

    Returns
    -------
    str
        Text that :func:`scara_pin.app.scenario.load_scenario` reads (checked).
    """
    path = Path(scenario_path)
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    for a in [*sets, *(f"{k}={toml_value(v)}" for k, v in values.items())]:
        data = apply_set(data, a)
    text = dump_toml(_absolute_urdfs(data, path.parent), comment)
    return text


def tune_report(summary: Any, plan: SweepPlan, params: Sequence[Any], sampler: str) -> str:
    """The text of ``report.txt``.

    Parameters
    ----------
    summary : TuneSummary
    plan : SweepPlan
        The samples.
    params : sequence of TuneParam
        The gains searched.
    sampler : str
        ``tpe`` or ``cmaes``.

    Returns
    -------
    str
    """
    from optuna.trial import TrialState

    scenario, _ = load_scenario(plan.scenario_path, plan.sets)
    tol: ObjectivesSpec = scenario.objectives
    study = summary.study
    failed = len(study.get_trials(deepcopy=False, states=(TrialState.FAIL,)))
    b, g = summary.best, summary.given
    lines = [
        f"tuning of '{Path(plan.scenario_path).name}' over {len(plan.samples)} samples "
        f"(seed {plan.seed}) of " + ", ".join(f"{d.key}={d}" for d in plan.vary),
        "searched: " + ", ".join(str(p) for p in params),
        f"optimiser: Optuna {'TPESampler' if sampler == 'tpe' else 'CmaEsSampler'} "
        f"(seed {plan.seed}), {summary.trials} complete trials"
        + (f", {failed} failed or interrupted (not counted)" if failed else "")
        + f"; study: {summary.folder / 'study.db'} (study name 'tune')",
        "",
        "objective (minimised), the same samples for every trial:",
        "  1. the number of samples that do not hold their objectives (ran to the end, "
        f"steady tracking error <= {tol.tracking:g}, steady force error <= {tol.force:g} N, "
        "contact kept; t >= duration/2);",
        f"  2. then the cost c = max over samples min(e_track/{tol.tracking:g}, "
        f"{ERROR_CAP:g}) + max over samples min(e_force/{tol.force:g}, {ERROR_CAP:g}) "
        "+ mean over samples and joints of "
        "TV_j / TV_given,j (TV_j: the control's total variation per second on joint j, "
        "TV_given,j the given gains' mean);",
        "  value = samples failed + c / (1 + c): one more sample held beats any cost.",
        "",
        f"best: trial #{summary.best_trial}: " + ", ".join(
            f"{k} = {_gain(v)}" for k, v in summary.best_gains.items()),
        f"  held {b.held}/{b.samples} ({100 * b.fraction:.0f} %), cost {b.cost:.4g} "
        f"(tracking {b.tracking:.3g}, force {b.force:.3g}, variation {b.variation:.3g})",
        "given gains (the scenario's): " + ", ".join(
            f"{k} = {_gain(v)}" for k, v in summary.given_gains.items()),
        f"  held {g.held}/{g.samples} ({100 * g.fraction:.0f} %), cost {g.cost:.4g} "
        f"(tracking {g.tracking:.3g}, force {g.force:.3g}, variation {g.variation:.3g})",
        "",
    ]
    if g.value < b.value:
        lines += ["the given gains score better than every trial: keep them, or widen the "
                  "ranges or run more trials (tuned.toml holds the best trial's)", ""]
    if summary.sliding_failures:
        lines.append("sliding conditions the best gains violate (allowed; scara-pin "
                     "check-gains tuned.toml explains): " + "; ".join(summary.sliding_failures))
    else:
        lines.append("sliding conditions: all hold with the best gains")
    if summary.sensitivity:
        lines.append("sensitivity of the best gains (one gain changed, the same samples):")
        for s in summary.sensitivity:
            lines.append(f"  {s['key']} x{s['factor']:g} = {_gain(s['value'])}: held "
                         f"{s['held']}/{s['samples']}, cost {s['cost']:.4g}")
    return "\n".join(lines) + "\n"


def _trials_csv(study: Any, params: Sequence[Any]) -> str:
    cols = ["number", "state", "value", "held", "samples", "held_fraction", "cost",
            "tracking", "force", "variation", "seconds", "given",
            *(p.key for p in params), "sliding_failures"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for t in study.get_trials(deepcopy=False):
        a = t.user_attrs
        w.writerow({
            "number": t.number, "state": t.state.name,
            "value": "" if t.value is None else repr(t.value),
            "held": a.get("held", ""), "samples": a.get("samples", ""),
            # a trial killed while its results were stored may have some and not others
            "held_fraction": (a["held"] / a["samples"] if "held" in a and "samples" in a
                              else ""),
            **{k: a.get(k, "") for k in ("cost", "tracking", "force", "variation",
                                          "seconds")},
            "given": bool(a.get("given", False)),
            **{p.key: t.params.get(p.key, "") for p in params},
            "sliding_failures": "; ".join(a.get("sliding_failures", [])),
        })
    return buf.getvalue()


def write_outputs(summary: Any, plan: SweepPlan, params: Sequence[Any], sampler: str, *,
                  figures: bool = True) -> list[Path]:
    """Write ``tuned.toml``, ``report.txt``, ``trials.csv`` (and the figures).

    Parameters
    ----------
    summary : TuneSummary
    plan : SweepPlan
    params : sequence of TuneParam
    sampler : str
    figures : bool, optional
        Also ``history.png`` and ``held.png``.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    from optuna.trial import TrialState

    out = summary.folder
    b = summary.best
    comment = "\n".join([
        f"{Path(plan.scenario_path).name} with tuned gains, by scara-pin tune: trial "
        f"#{summary.best_trial}, the best of {summary.trials} trials (Optuna "
        f"{'TPE' if sampler == 'tpe' else 'CMA-ES'}, seed {plan.seed}),",
        f"holding its objectives in {b.held} of {len(plan.samples)} samples of "
        + ", ".join(f"{d.key}={d}" for d in plan.vary) + ";",
        "the given gains held " + f"{summary.given.held}; tuned: " + ", ".join(
            f"{k} = {_gain(v)}" for k, v in summary.best_gains.items()),
        f"(see {out / 'report.txt'}).",
    ])
    text = scenario_with(plan.scenario_path, plan.sets, summary.best_gains, comment)
    files = [out / "tuned.toml", out / "report.txt", out / "trials.csv"]
    atomic_write_text(files[0], text)
    load_scenario(files[0])  # what was written loads as a scenario
    atomic_write_text(files[1], tune_report(summary, plan, params, sampler))
    atomic_write_text(files[2], _trials_csv(summary.study, params))
    if figures:
        from .figure import held_figure, history_figure

        done = summary.study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        atomic_write_bytes(out / "history.png", history_figure(done, summary.given.fraction))
        best = summary.study.best_trial.user_attrs["held_samples"]
        given = summary.study.user_attrs["given"]["held_samples"]
        atomic_write_bytes(out / "held.png", held_figure(plan, best, given))
        files += [out / "history.png", out / "held.png"]
    return files
