"""Monte Carlo robustness sweeps over a scenario, on local processes or a Dask cluster.

Every sample is a whole scenario run reduced to its summary metrics.  The samples (their
varied values and seeds) are drawn up front from ``numpy.random.default_rng(seed)``, so
the table is the same whatever executes it.  Only scenario data and summaries cross
process boundaries.  Finished samples are appended to ``samples.jsonl`` as they arrive:
an interrupted sweep keeps them, and running the same command again resumes it.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import csv
import io
import itertools
import json
import multiprocessing as mp
import os
import re
import sys
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from tqdm import tqdm

from scara_pin.errors import ScaraPinError, ScenarioError
from scara_pin.io import atomic_write_bytes, atomic_write_text

from .runner import json_default, simulate_scenario
from .scenario import apply_set, build, load_scenario, parse_value, validate_scenario

__all__ = ["Distribution", "SweepPlan", "parse_vary", "plan_sweep", "run_sweep", "sweep_main"]

_DIST = re.compile(r"^\s*(uniform|normal|choice|linspace)\s*\((.*)\)\s*$")


@dataclass(frozen=True)
class Distribution:
    """How one scenario key varies: ``uniform(a,b)``, ``normal(m,s)``, ``choice(a,b,...)``
    or the grid ``linspace(a,b,n)``.

    Attributes
    ----------
    key : str
        The dotted scenario key.
    kind : str
        ``uniform``, ``normal``, ``choice`` or ``linspace``.
    args : tuple
        The distribution's arguments.
    """

    key: str
    kind: str
    args: tuple[Any, ...]

    @property
    def is_grid(self) -> bool:
        """True for ``linspace`` (a grid axis rather than a random draw)."""
        return self.kind == "linspace"

    def grid(self) -> list[float]:
        """The grid values of a ``linspace``.

        Returns
        -------
        list of float
        """
        a, b, n = self.args
        return np.linspace(a, b, int(n)).tolist()

    def draw(self, rng: np.random.Generator) -> Any:
        """One random value.

        Parameters
        ----------
        rng : numpy.random.Generator

        Returns
        -------
        value
        """
        if self.kind == "uniform":
            return float(rng.uniform(self.args[0], self.args[1]))
        if self.kind == "normal":
            return float(rng.normal(self.args[0], self.args[1]))
        return self.args[int(rng.integers(len(self.args)))]

    def __str__(self) -> str:
        return f"{self.kind}({', '.join(str(a) for a in self.args)})"


def parse_vary(spec: str) -> Distribution:
    """Parse ``KEY=DIST``.

    Parameters
    ----------
    spec : str
        E.g. ``plant.friction.q3=uniform(0.05,0.2)``.

    Returns
    -------
    Distribution
    """
    if "=" not in spec:
        raise ScenarioError(f"--vary {spec!r}: expected KEY=DIST, e.g. dt=choice(1e-3,5e-4)")
    key, _, dist = spec.partition("=")
    key = key.strip()
    m = _DIST.match(dist)
    if not key or not m:
        raise ScenarioError(
            f"--vary {spec!r}: expected KEY=DIST with DIST one of uniform(a,b), normal(m,s), "
            "choice(a,b,...), linspace(a,b,n)"
        )
    kind, body = m.group(1), m.group(2)
    args = tuple(parse_value(a.strip()) for a in body.split(",")) if body.strip() else ()
    if kind in ("uniform", "normal", "linspace"):
        need = 3 if kind == "linspace" else 2
        if len(args) != need or not all(isinstance(a, int | float) for a in args):
            raise ScenarioError(f"--vary {spec!r}: {kind} takes {need} numbers")
        if kind == "uniform" and not args[0] < args[1]:
            raise ScenarioError(f"--vary {spec!r}: uniform(a,b) needs a < b")
        if kind == "normal" and not args[1] > 0:
            raise ScenarioError(f"--vary {spec!r}: normal(m,s) needs s > 0")
        if kind == "linspace" and not (float(args[2]).is_integer() and args[2] >= 1):
            raise ScenarioError(f"--vary {spec!r}: linspace(a,b,n) needs a whole n >= 1")
    elif not args:
        raise ScenarioError(f"--vary {spec!r}: choice needs at least one value")
    return Distribution(key, kind, tuple(float(a) if isinstance(a, int) and not isinstance(
        a, bool) else a for a in args))


@dataclass(frozen=True)
class SweepPlan:
    """Every sample of a sweep: its index, seed and assignments.

    Attributes
    ----------
    scenario_path : str
        The scenario file.
    sets : tuple of str
        Fixed assignments for every sample.
    vary : tuple of Distribution
        What varies.
    seed : int
        Seed of the sampling.
    samples : tuple of dict
        ``{"index", "seed", "values"}`` per sample.
    """

    scenario_path: str
    sets: tuple[str, ...]
    vary: tuple[Distribution, ...]
    seed: int
    samples: tuple[dict[str, Any], ...]

    def to_dict(self) -> dict[str, Any]:
        """JSON form (stored beside the results to check a resume).

        Returns
        -------
        dict
        """
        return {"scenario": self.scenario_path, "sets": list(self.sets),
                "vary": [f"{d.key}={d}" for d in self.vary], "seed": self.seed,
                "samples": list(self.samples)}


def _toml_value(value: Any) -> str:
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def plan_sweep(
    scenario: str | Path,
    vary: Sequence[Distribution],
    *,
    samples: int | None,
    seed: int = 0,
    sets: Sequence[str] = (),
) -> SweepPlan:
    """Draw every sample of a sweep (grids multiply the random samples).

    Parameters
    ----------
    scenario : str or path
        Scenario file or packaged name.
    vary : sequence of Distribution
    samples : int or None
        Random samples per grid point (default 1 when only grids vary).
    seed : int
        Seed of the sampling; each sample also gets its own scenario seed from it.
    sets : sequence of str
        Fixed ``--set`` assignments applied to every sample.

    Returns
    -------
    SweepPlan
    """

    keys = [d.key for d in vary]
    if len(set(keys)) != len(keys):
        raise ScenarioError(f"--vary names a key twice: {keys}")
    _, path = load_scenario(scenario, sets)  # the base scenario must itself be valid

    base = tomllib.loads(path.read_text(encoding="utf-8"))
    for a in sets:
        base = apply_set(base, a)

    for d in vary:  # each key must be settable and give a valid scenario: try one value
        value = d.grid()[0] if d.is_grid else d.draw(np.random.default_rng(0))
        data = apply_set(base, f"{d.key}={_toml_value(value)}")
        build(validate_scenario(data, f"'{path.name}' with --vary {d.key}"), path.parent)
    grids = [d for d in vary if d.is_grid]
    randoms = [d for d in vary if not d.is_grid]
    if randoms and samples is None:
        raise ScenarioError("--samples N is needed when a --vary draws random values")
    n = 1 if samples is None else samples
    if n < 1:
        raise ScenarioError(f"--samples {n}: expected at least 1")
    rng = np.random.default_rng(seed)
    plan = []
    for point in itertools.product(*(g.grid() for g in grids)):
        for _ in range(n):
            values = dict(zip((g.key for g in grids), point, strict=True))
            for d in randoms:
                values[d.key] = d.draw(rng)
            plan.append({"index": len(plan), "seed": int(rng.integers(2**31 - 1)),
                         "values": values})
    return SweepPlan(str(path), tuple(sets), tuple(vary), int(seed), tuple(plan))


# ---------------------------------------------------------------- one sample (in a worker)
def _flatten(summary: Mapping[str, Any]) -> dict[str, Any]:
    names = summary.get("joint_names", [])
    tracked = summary.get("tracked_joints", [])
    out: dict[str, Any] = {}
    for key, val in summary.items():
        if key in ("versions", "sliding_conditions", "files", "joint_names", "tracked_joints",
                   "message", "compare", "model_mismatch", "scenario", "wall_time_s"):
            continue
        if isinstance(val, list):
            labels = tracked if len(val) == len(tracked) and key in (
                "tracking_rmse", "steady_max_abs_error") else names
            if len(val) != len(labels):
                labels = [str(i) for i in range(len(val))]
            for lab, x in zip(labels, val, strict=True):
                out[f"{key}.{lab}"] = x
        else:
            out[key] = val
    cond = summary.get("sliding_conditions", {}).get("checks", [])
    for c in cond:
        out[f"holds.{c['name']}"] = c["holds"]
    return out


def run_sample(scenario_path: str, sets: Sequence[str], sample: Mapping[str, Any]) -> dict:
    """Run one sample of a sweep and reduce it to a row (never raises for a bad sample).

    Parameters
    ----------
    scenario_path : str
    sets : sequence of str
        Fixed assignments.
    sample : mapping
        ``{"index", "seed", "values"}`` from the plan.

    Returns
    -------
    dict
        The row: index, seed, varied values, ``ok``, ``error`` and the summary metrics.
    """

    row: dict[str, Any] = {"index": sample["index"], "seed": sample["seed"]}
    row.update({f"vary.{k}": v for k, v in sample["values"].items()})
    assigns = [*sets, f"seed={sample['seed']}"]
    assigns += [f"{k}={_toml_value(v)}" for k, v in sample["values"].items()]
    try:
        scenario, path = load_scenario(scenario_path, assigns)
        _, summary, _ = simulate_scenario(scenario, path.parent, progress=False)
    except ScaraPinError as exc:
        row.update(ok=False, error=str(exc).replace("\n", " "))
        return row
    row.update(ok=bool(summary["success"]), error="" if summary["success"] else summary["message"])
    row.update(_flatten(summary))

    return json.loads(json.dumps(row, default=json_default))  # plain types only


# ---------------------------------------------------------------- the sweep
def _executor(workers: int | None, scheduler: str | None) -> tuple[cf.Executor, Any]:
    if scheduler:
        try:
            from distributed import Client  # optional: the dask extra
        except ImportError:
            raise ScaraPinError(
                "--scheduler needs Dask: pip install 'scara-pin[dask]'"
            ) from None
        try:
            client = Client(scheduler, timeout=10)
        except (OSError, TimeoutError) as exc:
            raise ScaraPinError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        return client.get_executor(), client

    n = workers or os.cpu_count() or 1
    if n < 1:
        raise ScaraPinError(f"--workers {n}: expected at least 1")
    return cf.ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn")), None


def run_sweep(
    plan: SweepPlan,
    out: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    executor: cf.Executor | None = None,
    progress: bool | None = None,
) -> list[dict[str, Any]]:
    """Run (or resume) a sweep into folder ``out``; return the rows in sample order.

    Parameters
    ----------
    plan : SweepPlan
    out : path
        The sweep folder: ``plan.json``, ``samples.jsonl`` (appended as samples finish),
        then ``table.csv``, ``sweep.png``, ``report.txt``.
    workers : int, optional
        Local processes (default: all cores).
    scheduler : str, optional
        Address of a Dask distributed scheduler.
    executor : concurrent.futures.Executor, optional
        Any executor to use instead (e.g. one made by a test).
    progress : bool, optional
        Progress bar (default: on a terminal).

    Returns
    -------
    list of dict
    """
    out.mkdir(parents=True, exist_ok=True)
    plan_file = out / "plan.json"
    plan_json = json.dumps(plan.to_dict(), indent=1, sort_keys=True)
    if plan_file.exists():
        if plan_file.read_text() != plan_json:
            raise ScaraPinError(
                f"'{out}' holds another sweep (its plan.json differs); choose another --out"
            )
    else:
        atomic_write_text(plan_file, plan_json)
    done: dict[int, dict] = {}
    log = out / "samples.jsonl"
    if log.exists():
        for line in log.read_text().splitlines():
            with contextlib.suppress(json.JSONDecodeError):
                row = json.loads(line)
                done[row["index"]] = row
    todo = [s for s in plan.samples if s["index"] not in done]
    if todo:
        own = executor is None
        client = None
        if own:
            executor, client = _executor(workers, scheduler)
        bar = None
        if progress or (progress is None and sys.stderr.isatty()):
            bar = tqdm(total=len(plan.samples), initial=len(done), unit="run", file=sys.stderr)
        try:
            with open(log, "a", encoding="utf-8") as fh:
                futures = [executor.submit(run_sample, plan.scenario_path, plan.sets, s)
                           for s in todo]
                for fut in cf.as_completed(futures):
                    row = fut.result()
                    fh.write(json.dumps(row) + "\n")
                    fh.flush()
                    done[row["index"]] = row
                    if bar is not None:
                        bar.update(1)
        finally:
            if bar is not None:
                bar.close()
            if own:
                if client is not None:
                    executor.shutdown(wait=True)
                    client.close()
                else:
                    executor.shutdown(wait=True, cancel_futures=True)
    rows = [done[s["index"]] for s in plan.samples]
    _write_outputs(plan, rows, out)
    return rows


def _columns(rows: Iterable[Mapping[str, Any]]) -> list[str]:
    cols: list[str] = []
    for row in rows:
        for k in row:
            if k not in cols:
                cols.append(k)
    return cols


def _write_outputs(plan: SweepPlan, rows: list[dict[str, Any]], out: Path) -> None:
    cols = _columns(rows)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: row.get(k, "") for k in cols})
    atomic_write_text(out / "table.csv", buf.getvalue())
    report = sweep_report(plan, rows)
    atomic_write_text(out / "report.txt", report + "\n")
    atomic_write_bytes(out / "sweep.png", _figure(plan, rows))


def holds(row: Mapping[str, Any], tolerance: float = 1e-2) -> bool:
    """Did the sample keep its objectives?  Ran to the end, tracking error within
    ``tolerance`` (rad or m) and, with a force law, the final force within 2 %."""
    if not row.get("ok"):
        return False
    errs = [v for k, v in row.items() if k.startswith("steady_max_abs_error.")]
    if errs and max(errs) > tolerance:
        return False
    mf = row.get("steady_max_force_error")
    fd = row.get("final_force")
    return not (mf is not None and fd and mf > 0.02 * max(abs(fd), 1e-9) and mf > 0.1)


def sweep_report(plan: SweepPlan, rows: list[dict[str, Any]]) -> str:
    """A short text report: success rate and, for failures, the best one-parameter split.

    Parameters
    ----------
    plan : SweepPlan
    rows : list of dict

    Returns
    -------
    str
    """
    ok = [holds(r) for r in rows]
    n = len(rows)
    lines = [f"tracking holds in {100 * sum(ok) / n:.0f} % of {n} samples"]
    crashed = [r for r in rows if not r.get("ok")]
    if crashed:
        lines.append(f"{len(crashed)} samples failed to run, e.g. #{crashed[0]['index']}: "
                     f"{crashed[0]['error']}")
    if 0 < sum(ok) < n:
        best = None
        for d in plan.vary:
            vals = [r.get(f"vary.{d.key}") for r in rows]
            if not all(isinstance(v, int | float) for v in vals):
                continue
            for thr in sorted(set(vals)):
                for side in (">", "<="):
                    pred = [(v > thr) if side == ">" else (v <= thr) for v in vals]
                    acc = sum(p == (not o) for p, o in zip(pred, ok, strict=True)) / n
                    if best is None or acc > best[0]:
                        best = (acc, d.key, side, thr)
        if best is not None:
            acc, key, side, thr = best
            lines.append(f"fails when {key} {side} {thr:.4g} (this split explains "
                         f"{100 * acc:.0f} % of the outcomes)")
    return "\n".join(lines)


def _figure(plan: SweepPlan, rows: list[dict[str, Any]]) -> bytes:

    metrics = [k for k in _columns(rows) if k.startswith(("steady_max_abs_error.",
                                                          "final_force"))][:6]
    nv = len(plan.vary)
    ncols = max(len(metrics), nv, 1)
    fig = Figure(figsize=(3.2 * ncols, 6))
    FigureCanvasAgg(fig)
    ok = np.array([holds(r) for r in rows])
    for i, m in enumerate(metrics):
        ax = fig.add_subplot(2, ncols, i + 1)
        vals = np.array([r.get(m, np.nan) for r in rows], dtype=float)
        vals = vals[np.isfinite(vals)]
        if vals.size:
            ax.hist(vals, bins=min(30, max(5, vals.size // 2)), color="tab:blue")
        ax.set_title(m, fontsize=8)
    for j, d in enumerate(plan.vary):
        ax = fig.add_subplot(2, ncols, ncols + j + 1)
        x = np.array([r.get(f"vary.{d.key}") for r in rows], dtype=object)
        try:
            xf = x.astype(float)
            ax.scatter(xf, ok.astype(float) + np.linspace(-0.03, 0.03, len(xf)), s=10,
                       c=np.where(ok, "tab:green", "tab:red"))
        except (TypeError, ValueError):
            labels = sorted({str(v) for v in x})
            xi = [labels.index(str(v)) for v in x]
            ax.scatter(xi, ok.astype(float), s=10, c=np.where(ok, "tab:green", "tab:red"))
            ax.set_xticks(range(len(labels)), labels, fontsize=7)
        ax.set_yticks([0, 1], ["fails", "holds"])
        ax.set_xlabel(d.key, fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return buf.getvalue()


def sweep_main(args: Any) -> int:
    """``scara-pin sweep``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (scenario, samples, vary, set, workers, scheduler, out,
        seed, quiet).

    Returns
    -------
    int
    """
    vary = [parse_vary(v) for v in args.vary]
    if not vary:
        raise ScenarioError("sweep needs at least one --vary KEY=DIST")
    plan = plan_sweep(args.scenario, vary, samples=args.samples, seed=args.seed, sets=args.set)
    out = Path(args.out) if args.out else Path("runs") / (
        f"sweep-{Path(plan.scenario_path).stem}-{datetime.now():%Y%m%d-%H%M%S}")
    rows = run_sweep(plan, out, workers=args.workers, scheduler=args.scheduler,
                     progress=False if args.quiet else None)
    print(f"wrote {out}/: table.csv, sweep.png, report.txt ({len(rows)} samples)")
    print(sweep_report(plan, rows))
    return 0


