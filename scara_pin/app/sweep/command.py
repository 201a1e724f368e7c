"""The command ``scara-pin sweep``: plan, run, write and print the report.

Without ``--out`` the sweep's folder is ``runs/sweep-<scenario>-<key>``, the key a hash of
the command (:meth:`SweepPlan.command_key`): running the same command again resumes an
interrupted sweep.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from scara_pin.errors import ScaraPinError, ScenarioError

from ..setlang import engine_sets
from .plan import SweepPlan, parse_vary, plan_sweep
from .report import sweep_report
from .run import run_sweep

__all__ = ["default_out", "sweep_main"]


def default_out(plan: SweepPlan, root: Path = Path("runs")) -> Path:
    """The folder of a sweep run without ``--out``: the one that holds this plan.

    ``root/sweep-<scenario>-<key>`` (:meth:`SweepPlan.command_key`), or a numbered
    ``...-<key>-<n>`` given with ``--out`` earlier, when its ``plan.json`` is this plan.

    Parameters
    ----------
    plan : SweepPlan
        The sweep.
    root : path, optional
        Where the sweep folders are (default ``runs``).

    Returns
    -------
    pathlib.Path
        The folder to resume, or a new one.

    Raises
    ------
    ScaraPinError
        Several folders hold this plan, or the command's folder holds a different plan
        (the scenario file was edited since): the message names the ``--out`` to give.
    """
    base = Path(root) / f"sweep-{Path(plan.scenario_path).stem}-{plan.command_key()}"
    numbered = sorted((p for p in Path(root).glob(f"{base.name}-*")
                       if p.name[len(base.name) + 1:].isdigit()),
                      key=lambda p: int(p.name[len(base.name) + 1:]))
    text = plan.to_json()
    matches = [p for p in (base, *numbered)
               if (p / "plan.json").is_file() and (p / "plan.json").read_text() == text]
    if len(matches) == 1:
        return matches[0]
    if matches:
        raise ScaraPinError(
            f"{len(matches)} folders hold this sweep: " + ", ".join(f"'{p}'" for p in matches)
            + f"; give --out {matches[0]} (or another of them) to resume it"
        )
    if not base.exists() or (base.is_dir() and not any(base.iterdir())):
        return base
    taken = {p.name for p in numbered}
    n = 2
    while f"{base.name}-{n}" in taken:
        n += 1
    raise ScaraPinError(
        f"'{base}' holds another plan for this command (the scenario file "
        f"'{plan.scenario_path}' changed since it was planned?); give --out "
        f"{base.with_name(f'{base.name}-{n}')} to run a new sweep, or remove '{base}'"
    )


def sweep_main(args: Any) -> int:
    """``scara-pin sweep``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (scenario, samples, vary, set, workers, scheduler, out,
        seed, quiet, max_memory).

    Returns
    -------
    int
    """
    vary = [parse_vary(v) for v in args.vary]
    if not vary:
        raise ScenarioError("sweep needs at least one --vary KEY=DIST")
    plan = plan_sweep(args.scenario, vary, samples=args.samples, seed=args.seed,
                      sets=[*args.set, *engine_sets(args)])
    out = Path(args.out) if args.out else default_out(plan)
    if (out / "plan.json").is_file() and (out / "plan.json").read_text() == plan.to_json():
        sys.stderr.write(f"scara-pin: resuming the sweep in {out}\n")
    rows = run_sweep(plan, out, workers=args.workers, scheduler=args.scheduler,
                     progress=False if args.quiet else None,
                     memory_limit=args.max_memory, force=getattr(args, "force", False),
                     notify=lambda text: print(f"scara-pin: {text}", file=sys.stderr,
                                               flush=True))
    print(f"wrote {out}/: table.csv, sweep.png, report.txt ({len(rows)} samples)")
    print(sweep_report(plan, rows))
    return 0
