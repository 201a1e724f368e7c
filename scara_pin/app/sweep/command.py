"""The command ``scara-pin sweep``: plan, run, write and print the report."""

from __future__ import annotations

from datetime import datetime
from pathlib import Path
from typing import Any

from scara_pin.errors import ScenarioError

from .plan import parse_vary, plan_sweep
from .report import sweep_report
from .run import run_sweep

__all__ = ["sweep_main"]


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
