"""The ``scara-pin`` command line.

``scara-pin paper`` runs Section IV of the paper; ``run`` any scenario file; ``replay``
rebuilds the meshcat replay of a run folder; ``check-gains`` reports the sliding
conditions of a scenario's gains; ``sweep`` runs Monte Carlo robustness sweeps.
Errors are one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from scara_pin.errors import ScaraPinError
from scara_pin.viz import summary_table

from .build import build
from .replay_run import replay_run
from .runner import bounds_of, run_scenario, sliding_report
from .scenario import load_scenario
from .sweep import sweep_main

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", metavar="DIR", help="result folder (default runs/<name>-<time>)")
    p.add_argument("--compare", action="store_true",
                   help="also run the other discretisation and overlay it on the figures")
    p.add_argument("--no-replay", action="store_true", help="do not write replay.html")
    p.add_argument("--no-figures", action="store_true", help="do not write the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no table")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="scara-pin", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    paper = sub.add_parser("paper", help="run Section IV of the paper (Figures 3-7)")
    paper.add_argument("--discretization", choices=["explicit", "implicit"],
                       help="controller discretisation (default: implicit)")
    paper.add_argument("--switching", choices=["unit_vector", "sign", "boundary_layer"],
                       help="switching of the tracker (default: unit_vector, as eq. 9)")
    paper.add_argument("--dt", type=float, metavar="S", help="plant step [s]")
    paper.add_argument("--control-period", type=float, metavar="S",
                       help="controller period [s] (a multiple of dt)")
    paper.add_argument("--duration", type=float, metavar="S", help="simulated time [s]")
    paper.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="change a scenario value, e.g. plant.overrides.link3.mass=0.3")
    _add_run_options(paper)

    run = sub.add_parser("run", help="run a scenario file")
    run.add_argument("scenario", help="a scenario TOML file (or a packaged name: paper)")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="change a scenario value (repeatable)")
    _add_run_options(run)

    rep = sub.add_parser("replay", help="meshcat replay of a run folder")
    rep.add_argument("run_dir", help="a folder written by 'paper' or 'run'")
    group = rep.add_mutually_exclusive_group()
    group.add_argument("--html", metavar="FILE", help="write a self-contained HTML file")
    group.add_argument("--serve", action="store_true",
                       help="serve the replay on 127.0.0.1 until interrupted")

    gains = sub.add_parser("check-gains", help="check the sliding conditions of the gains")
    gains.add_argument("scenario", nargs="?", default="paper",
                       help="scenario file or packaged name (default: paper)")
    gains.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")

    sweep = sub.add_parser("sweep", help="Monte Carlo robustness sweep of a scenario")
    sweep.add_argument("scenario", help="scenario file or packaged name")
    sweep.add_argument("--samples", type=int, default=None, metavar="N",
                       help="number of random samples (grids multiply)")
    sweep.add_argument("--vary", action="append", default=[], metavar="KEY=DIST",
                       help="e.g. plant.friction.q3=uniform(0.05,0.2)")
    sweep.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    sweep.add_argument("--workers", type=int, default=None, metavar="K",
                       help="local worker processes (default: all cores)")
    sweep.add_argument("--scheduler", metavar="ADDRESS",
                       help="a Dask distributed scheduler, e.g. tcp://127.0.0.1:8786")
    sweep.add_argument("--out", metavar="DIR", help="sweep folder (default runs/sweep-...)")
    sweep.add_argument("--seed", type=int, default=0, help="seed of the sampling")
    sweep.add_argument("--quiet", action="store_true")
    return parser


def _paper_sets(args: argparse.Namespace) -> list[str]:
    sets = []
    if args.discretization:
        sets.append(f'controller.discretization="{args.discretization}"')
    if args.switching:
        sets.append(f'controller.laws.0.switching="{args.switching}"')
    if args.dt is not None:
        sets.append(f"dt={args.dt!r}")
    if args.control_period is not None:
        sets.append(f"control_period={args.control_period!r}")
    elif args.dt is not None:
        # keep the paper's 1 kHz controller unless the step is coarser than it
        sets.append(f"control_period={max(args.dt, 1e-3)!r}")
    if args.duration is not None:
        sets.append(f"duration={args.duration!r}")
    return [*sets, *args.set]


def _do_run(name: str, sets: list[str], args: argparse.Namespace) -> int:
    scenario, path = load_scenario(name, sets)
    out = run_scenario(
        scenario, path.parent, out=args.out, compare=args.compare,
        figures=not args.no_figures, replay=not args.no_replay,
        progress=False if args.quiet else None,
    )
    print(f"wrote {out.folder}/: " + ", ".join(p.name for p in out.files) + ", summary.json")
    if not args.quiet:
        print(summary_table(_display(out.summary)))
        failing = [c["name"] for c in out.summary["sliding_conditions"]["checks"]
                   if not c["holds"]]
        if failing:
            print("sliding conditions that fail: " + "; ".join(failing)
                  + " (scara-pin check-gains explains)")
    return 0


_SHOWN = ("discretization", "dt", "control_period", "duration", "wall_time_s",
          "tracking_rmse", "steady_max_abs_error", "reaching_time", "reaching_time_bound",
          "first_contact_time", "peak_contact_force", "force_settling_time", "final_force",
          "contact_losses", "control_total_variation_per_s")


def _display(summary: dict) -> dict:
    """The summary's headline metrics, tracking arrays spread over all joint columns."""
    names = summary["joint_names"]
    tracked = summary.get("tracked_joints", names)
    out = {"joint_names": names}
    for key in _SHOWN:
        if key not in summary:
            continue
        val = summary[key]
        if key in ("tracking_rmse", "steady_max_abs_error") and len(val) == len(tracked):
            by = dict(zip(tracked, val, strict=True))
            val = [by.get(n) for n in names]
        out[key] = val
    return out


def _do_check_gains(args: argparse.Namespace) -> int:
    scenario, path = load_scenario(args.scenario, args.set)
    built = build(scenario, path.parent)
    A, B = bounds_of(scenario, built.plant)
    report = sliding_report(built, A, B)
    print(f"sliding conditions of '{scenario.name}' (|w| <= A = {A.tolist()}, "
          f"alpha <= B = {B.tolist()}):")
    print(report.table())
    return 0


def _do_replay(args: argparse.Namespace) -> int:
    written = replay_run(Path(args.run_dir), html=args.html, serve=args.serve)
    if written is not None:
        print(f"wrote {written}")
    return 0


def _do_sweep(args: argparse.Namespace) -> int:
    return sweep_main(args)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``scara-pin``.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0 on success, 2 on a usage or input error, 130 when interrupted.
    """
    args = _parser().parse_args(argv)
    try:
        if args.command == "paper":
            return _do_run("paper", _paper_sets(args), args)
        if args.command == "run":
            return _do_run(args.scenario, list(args.set), args)
        if args.command == "check-gains":
            return _do_check_gains(args)
        if args.command == "replay":
            return _do_replay(args)
        return _do_sweep(args)
    except ScaraPinError as exc:
        sys.stderr.write(f"scara-pin: error: {exc}\n".replace("\n", " ").rstrip() + "\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("scara-pin: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
