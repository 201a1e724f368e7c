"""The commands ``scara-pin tune`` and ``scara-pin suggest-gains``."""

from __future__ import annotations

from typing import Any

from ..setlang import engine_sets

__all__ = ["suggest_main", "tune_main"]


def tune_main(args: Any) -> int:
    """``scara-pin tune``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (scenario, vary, tune, set, samples, trials, workers,
        scheduler, seed, sampler, out, quiet, no_figures, no_sensitivity, max_memory,
        engine).

    Returns
    -------
    int
    """
    from .study import tune

    s = tune(args.scenario, args.vary, args.tune, samples=args.samples, trials=args.trials,
             workers=args.workers, scheduler=args.scheduler, seed=args.seed,
             sets=[*args.set, *engine_sets(args)], sampler=args.sampler, out=args.out,
             sensitivity=not args.no_sensitivity, figures=not args.no_figures,
             progress=False if args.quiet else None, memory_limit=args.max_memory)
    print(f"wrote {s.folder}/: " + ", ".join(p.name for p in s.files) + ", study.db")
    print((s.folder / "report.txt").read_text(encoding="utf-8"), end="")
    return 0


def suggest_main(args: Any) -> int:
    """``scara-pin suggest-gains``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (scenario, set, settling_time, margin, out).

    Returns
    -------
    int
    """
    from .suggest import suggest_gains, write_suggestion

    s = suggest_gains(args.scenario, sets=args.set, settling_time=args.settling_time,
                      margin=args.margin)
    print(s.text())
    if args.out:
        path = write_suggestion(s, args.out, force=args.force)
        print(f"wrote {path}")
    return 0
