"""The ``scara-pin`` command line.

``scara-pin paper`` runs Section IV of the paper; ``run`` any scenario file; ``replay``
rebuilds the meshcat replay of a run folder; ``check-gains`` reports the sliding
conditions of a scenario's gains (exit status 1 when one fails); ``sweep`` runs Monte
Carlo robustness sweeps.  Errors are one line on stderr and exit status 2; Ctrl-C exits
with 130 and SIGTERM with 143, both after the same clean-up (no temporary folder left).
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import os
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from scara_pin import __version__
from scara_pin.errors import ScaraPinError

from .setlang import engine_sets

# Each command imports what it needs when it runs (numpy, Pinocchio, numba, matplotlib
# and meshcat take about a second): '--version' and 'COMMAND --help' load none of them.

__all__ = ["Terminated", "main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Says each option's default (unless its help does) and keeps the examples' lines."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if not action.option_strings or "default" in text or action.default is argparse.SUPPRESS:
            return text
        if isinstance(action, argparse._StoreTrueAction):
            return f"{text} (default: off)"
        if action.default is None or action.default == []:
            return f"{text} (default: none)"
        return f"{text} (default: %(default)s)"


def _examples(*lines: str) -> str:
    return "examples:\n" + "\n".join(f"  {line}" for line in lines)


def _gigabytes(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of GB") from None
    if not (value > 0 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number of GB > 0")
    return value * 1e9


def _add_memory_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--max-memory", type=_gigabytes, default=None, metavar="GB",
                   help="largest result to hold in memory; a larger run is refused before it "
                        "starts (default: half the available memory)")


def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", metavar="DIR", default=None,
                   help="result folder, must not exist (default: runs/<name>-<time>)")
    p.add_argument("--compare", action="store_true",
                   help="also run the other discretisation and overlay it on the figures")
    p.add_argument("--no-replay", action="store_true", help="do not write replay.html")
    p.add_argument("--no-figures", action="store_true", help="do not write the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    _add_memory_option(p)
    _add_engine_option(p)


def _add_engine_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--engine", choices=["auto", "compiled", "reference", "interpreted"],
                   default=None,
                   help="the compiled closed loop, the Python loop around Pinocchio, the "
                        "same with its kernels interpreted (nothing compiled), or compiled "
                        "where the scenario allows, interpreted while the loop is compiled "
                        "in the background the first time (default: the scenario's "
                        "'engine', auto)")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="scara-pin", formatter_class=_Formatter,
        description="Sliding-mode tracking and force control of robots in contact, on "
                    "Pinocchio dynamics: the paper's SCARA run, any scenario, replays, gain "
                    "checks and Monte Carlo sweeps.",
        epilog=_examples("scara-pin paper", "scara-pin paper --compare --switching sign",
                         "scara-pin run examples/ur5.toml --set duration=5",
                         "scara-pin check-gains", "scara-pin replay runs/paper-<time>",
                         "scara-pin sweep paper --samples 50 "
                         "--vary 'plant.overrides.link3.mass=uniform(0.2,0.3)'"))
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")

    def command(name: str, help_text: str, *examples: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help_text, description=help_text,
                              formatter_class=_Formatter, epilog=_examples(*examples))

    paper = command("paper", "run Section IV of the paper (Figures 3-7)",
                    "scara-pin paper", "scara-pin paper --switching sign --out runs/sign",
                    "scara-pin paper --compare --duration 10",
                    "scara-pin paper --set plant.overrides.link3.mass=0.3")
    paper.add_argument("--discretization", choices=["explicit", "implicit"], default=None,
                       help="controller discretisation (default: the scenario's, implicit)")
    paper.add_argument("--switching", choices=["unit_vector", "sign", "boundary_layer"],
                       default=None,
                       help="switching of the tracker (default: unit_vector, as eq. 9)")
    paper.add_argument("--dt", type=float, metavar="S", default=None,
                       help="plant step [s] (default: the scenario's, 1e-3)")
    paper.add_argument("--control-period", type=float, metavar="S", default=None,
                       help="controller period [s], a multiple of dt (default: 1e-3, or dt "
                            "when coarser)")
    paper.add_argument("--duration", type=float, metavar="S", default=None,
                       help="simulated time [s] (default: the scenario's, 20)")
    paper.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="change a scenario value (repeatable), e.g. record_every=10")
    _add_run_options(paper)

    run = command("run", "run a scenario file",
                  "scara-pin run examples/ur5.toml",
                  "scara-pin run my.toml --set dt=5e-4 --set control_period=1e-3 --out runs/a",
                  "scara-pin run paper --set record_every=10 --no-replay")
    run.add_argument("scenario", help="a scenario TOML file, or a packaged name (paper)")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="change a scenario value (repeatable)")
    _add_run_options(run)

    rep = command("replay", "meshcat replay of a run folder",
                  "scara-pin replay runs/paper-20261213-101500",
                  "scara-pin replay runs/paper-20261213-101500 --html /tmp/paper.html",
                  "scara-pin replay runs/paper-20261213-101500 --serve",
                  "scara-pin replay runs/sweep-paper-<key> --sample 7")
    rep.add_argument("run_dir", help="a folder written by 'paper' or 'run'")
    group = rep.add_mutually_exclusive_group()
    group.add_argument("--html", metavar="FILE", default=None,
                       help="write a self-contained HTML file (default: RUN_DIR/replay.html)")
    group.add_argument("--serve", action="store_true",
                       help="serve the replay on 127.0.0.1 until Ctrl-C or SIGTERM")
    rep.add_argument("--force", action="store_true",
                     help="overwrite --html FILE even if it is not a scara-pin replay")
    rep.add_argument("--sample", type=int, default=None, metavar="K",
                     help="RUN_DIR is a sweep folder: run its sample K again as the run "
                          "folder RUN_DIR/sample-K and replay that")

    gains = command("check-gains",
                    "check the sliding conditions of the gains; exit status 1 when one "
                    "fails, 0 when all hold",
                    "scara-pin check-gains", "scara-pin check-gains examples/ur5.toml",
                    "scara-pin check-gains paper --set controller.laws.0.switching=sign")
    gains.add_argument("scenario", nargs="?", default="paper",
                       help="scenario file or packaged name")
    gains.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="change a scenario value (repeatable)")

    sweep = command("sweep", "Monte Carlo robustness sweep of a scenario",
                    "scara-pin sweep paper --samples 100 "
                    "--vary 'plant.friction.q3=uniform(0.05,0.2)'",
                    "scara-pin sweep paper --vary 'plant.overrides.link3.mass=linspace(0.2,"
                    "0.4,5)' --workers 2",
                    "scara-pin sweep my.toml --samples 20 --vary 'dt=choice(1e-3,5e-4)' "
                    "--scheduler tcp://127.0.0.1:8786")
    sweep.add_argument("scenario", help="scenario file or packaged name")
    sweep.add_argument("--samples", type=int, default=None, metavar="N",
                       help="number of random samples; grids (linspace) multiply "
                            "(default: 1 per grid point)")
    sweep.add_argument("--vary", action="append", default=[], metavar="KEY=DIST",
                       help="what varies (repeatable): uniform(a,b), normal(m,s), "
                            "choice(a,b,...), linspace(a,b,n)")
    sweep.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="change a scenario value in every sample (repeatable)")
    sweep.add_argument("--workers", type=int, default=None, metavar="K",
                       help="local worker processes (default: all cores)")
    sweep.add_argument("--scheduler", metavar="ADDRESS", default=None,
                       help="a Dask distributed scheduler instead of local processes")
    sweep.add_argument("--out", metavar="DIR", default=None,
                       help="sweep folder; running the command again resumes it "
                            "(default: under runs/, named after the plan)")
    sweep.add_argument("--force", action="store_true",
                       help="write into an --out folder that holds other files (not a "
                            "sweep); a folder of another sweep is always refused")
    sweep.add_argument("--seed", type=int, default=0, help="seed of the sampling (>= 0)")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_memory_option(sweep)
    _add_engine_option(sweep)
    _add_tune_commands(command)
    return parser


# ---------------------------------------------------------------- tune, suggest-gains
def _add_tune_commands(command: Any) -> None:
    tune = command("tune", "tune gains that hold over a Monte Carlo uncertainty set "
                   "(Optuna; resumable)",
                   "scara-pin tune paper --samples 50 --trials 40 --workers 2 "
                   "--vary 'plant.overrides.link3.mass=uniform(0.15,0.5)' "
                   "--tune 'controller.laws.1.beta=uniform(0.5,10)'",
                   "scara-pin tune my.toml --samples 20 --vary 'plant.friction.q3=uniform"
                   "(0.05,0.3)' --tune 'controller.laws.0.lam=loguniform(5,200)' --out runs/t")
    tune.add_argument("scenario", help="scenario file or packaged name; its gains are the "
                                       "given ones")
    tune.add_argument("--vary", action="append", default=[], metavar="KEY=DIST",
                      help="the uncertainty set, as for sweep (repeatable): uniform(a,b), "
                           "normal(m,s), choice(a,b,...), linspace(a,b,n)")
    tune.add_argument("--tune", action="append", default=[], metavar="KEY=DIST",
                      help="a gain searched (repeatable): uniform(a,b), loguniform(a,b), "
                           "choice(a,b,...)")
    tune.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                      help="change a scenario value in every sample (repeatable)")
    tune.add_argument("--samples", type=int, default=50, metavar="N",
                      help="samples of the uncertainty set, the same for every trial")
    tune.add_argument("--trials", type=int, default=50, metavar="K",
                      help="complete trials the study should hold (a rerun adds the missing)")
    tune.add_argument("--sampler", choices=["tpe", "cmaes"], default="tpe",
                      help="Optuna's TPESampler or CmaEsSampler")
    tune.add_argument("--workers", type=int, default=None, metavar="W",
                      help="local worker processes (default: all cores)")
    tune.add_argument("--scheduler", metavar="ADDRESS", default=None,
                      help="a Dask distributed scheduler instead of local processes")
    tune.add_argument("--seed", type=int, default=0,
                      help="seed of the samples and of the sampler (>= 0)")
    tune.add_argument("--out", metavar="DIR", default=None,
                      help="tuning folder (study.db, tuned.toml, report.txt, trials.csv, "
                           "figures); the same command again resumes it (default: under "
                           "runs/, named after the setup)")
    tune.add_argument("--no-sensitivity", action="store_true",
                      help="do not run the best gains changed by -10 %% and +10 %%")
    tune.add_argument("--no-figures", action="store_true", help="do not write the figures")
    tune.add_argument("--quiet", action="store_true", help="no line per trial")
    _add_memory_option(tune)
    _add_engine_option(tune)

    sug = command("suggest-gains", "the analytic first guess of the gains from the "
                  "scenario's bounds and a settling time",
                  "scara-pin suggest-gains", "scara-pin suggest-gains paper --out sg.toml",
                  "scara-pin suggest-gains paper --set bounds.friction.q3=0.3 "
                  "--settling-time 0.5 --margin 2")
    sug.add_argument("scenario", nargs="?", default="paper",
                     help="scenario file or packaged name")
    sug.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="change a scenario value (repeatable), e.g. its [bounds]")
    sug.add_argument("--settling-time", type=float, default=1.0, metavar="S",
                     help="2 %% settling time of the errors on the sliding surfaces [s]")
    sug.add_argument("--margin", type=float, default=1.5,
                     help="factor over the perturbation bounds for the switching gains")
    sug.add_argument("--out", metavar="FILE", default=None,
                     help="also write the scenario with these gains (a TOML file)")
    sug.add_argument("--force", action="store_true", help="overwrite --out FILE")


def _do_tune(args: argparse.Namespace) -> int:
    from .tune.command import tune_main

    return tune_main(args)


def _do_suggest_gains(args: argparse.Namespace) -> int:
    from .tune.command import suggest_main

    return suggest_main(args)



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
    return [*sets, *args.set, *engine_sets(args)]


def _do_run(name: str, sets: list[str], args: argparse.Namespace) -> int:
    from scara_pin.io import refuse_existing_folder

    if args.out is not None:  # said at once, not after every import (run_scenario again)
        refuse_existing_folder(args.out)
    import scara_pin.results  # noqa: F401  (numpy, Pinocchio: the drawers' too)

    from .figure_processes import start_drawers

    # the drawing processes as soon as they have what they share with this process (the
    # result's module, numpy, Pinocchio), before it imports numba and the rest: they
    # import matplotlib on the other processor meanwhile (run_scenario closes them, or
    # the except below)
    drawers = start_drawers(not args.no_figures)
    try:
        return _run_with(name, sets, args, drawers)
    except BaseException:
        if drawers is not None:
            drawers.close(stop=True)
        raise


def _run_with(name: str, sets: list[str], args: argparse.Namespace, drawers: Any) -> int:
    from scara_pin.viz import summary_table

    from .metrics import verdict_line
    from .runner import run_scenario
    from .scenario import load_scenario

    scenario, path = load_scenario(name, sets)
    said: list[str] = []

    def warn(text: str) -> None:  # before the run starts, which may be long
        said.append(text)
        print(f"warning: {text}", file=sys.stderr, flush=True)

    told: list[str] = []

    def notify(text: str) -> None:  # a compilation starts: once, one line
        if not told:
            told.append(text)
            print(f"scara-pin: {text}", file=sys.stderr, flush=True)

    out = run_scenario(
        scenario, path.parent, out=args.out, compare=args.compare,
        figures=not args.no_figures, replay=not args.no_replay,
        progress=False if args.quiet else None, memory_limit=args.max_memory, warn=warn,
        compile="background", notify=notify, drawers=drawers,
    )
    print(f"wrote {out.folder}/: " + ", ".join(p.name for p in out.files) + ", summary.json")
    for warning in out.summary.get("warnings", []):
        if warning not in said:  # found during the run (the metrics' resolution)
            print(f"warning: {warning}", file=sys.stderr)
    if not args.quiet:
        why = out.summary.get("engine_reason")
        print(f"engine: {out.summary.get('engine')}" + (f" ({why})" if why else ""))
    if not args.quiet:
        print(summary_table(_display(out.summary)))
        print(verdict_line(out.summary.get("objectives")))
        failing = [c["name"] for c in out.summary["sliding_conditions"]["checks"]
                   if not c["holds"]]
        if failing:
            print("sliding conditions that fail: " + "; ".join(failing)
                  + " (scara-pin check-gains explains)")
    return 0


_SHOWN = ("discretization", "dt", "control_period", "duration", "wall_time_s",
          "tracking_rmse", "steady_max_abs_error", "reaching_time", "reaching_time_bound",
          "first_contact_time", "peak_contact_force", "force_settling_time", "final_force",
          "contact_losses", "steady_max_force_error", "steady_path_error",
          "control_total_variation_per_s")


def _display(summary: dict) -> dict:
    """The summary's headline metrics, tracking arrays spread over all joint columns."""
    names = summary["joint_names"]
    tracked = summary.get("tracked_joints", names)
    out = {"joint_names": names}
    for key in _SHOWN:
        if key not in summary or (key == "steady_path_error" and summary[key] is None):
            continue
        val = summary[key]
        if key in ("tracking_rmse", "steady_max_abs_error") and len(val) == len(tracked):
            by = dict(zip(tracked, val, strict=True))
            val = [by.get(n) for n in names]
        out[key] = val
    return out


def _do_check_gains(args: argparse.Namespace) -> int:
    from .build import build
    from .runner import bounds_of, sliding_report
    from .scenario import load_scenario

    scenario, path = load_scenario(args.scenario, args.set)
    built = build(scenario, path.parent)
    A, B = bounds_of(scenario, built.plant)
    report = sliding_report(built, A, B)
    print(f"sliding conditions of '{scenario.name}' (|w| <= A = {A.tolist()}, "
          f"alpha <= B = {B.tolist()}):")
    print(report.table())
    return 0 if report.all_hold else 1


def _do_replay(args: argparse.Namespace) -> int:
    from .replay_run import replay_run
    from .sweep.sample import is_sweep_folder, rerun_sample

    folder = Path(args.run_dir)
    if args.sample is not None:
        folder = rerun_sample(folder, args.sample, replay=False)
        print(f"sample {args.sample} of the sweep: run folder {folder}/")
    elif is_sweep_folder(folder):
        raise ScaraPinError(
            f"'{folder}' is a sweep folder (plan.json, no result.npz); replay one of its "
            f"samples with --sample K: it is run again as the run folder '{folder}/sample-K'")
    written = replay_run(folder, html=args.html, serve=args.serve, force=args.force)
    if written is not None:
        print(f"wrote {written}")
    return 0


def _do_sweep(args: argparse.Namespace) -> int:
    from .sweep import sweep_main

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
        Exit status: 0 on success; 1 when ``check-gains`` finds a condition that fails;
        2 on a usage, input or file error (one line on stderr); 130 when interrupted
        (Ctrl-C), 143 when terminated (SIGTERM).
    """
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:  # 'scara-pin' alone: what it can do
        parser.print_help()
        return 0
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        try:
            return _dispatch(args)
        except Exception as exc:
            # a library's clean-up that failed while our SIGTERM or Ctrl-C went through it
            # (optuna's trial bookkeeping, interrupted in a database commit, raises an
            # UnboundLocalError of its own): the user stopped the command, and is told so
            stop = _interruption(exc)
            if stop is None:
                raise
            raise stop from exc
    except ScaraPinError as exc:
        _one_line_error(str(exc))
        return 2
    except OSError as exc:  # a file or folder that cannot be read or written, a full disk
        where = f" '{exc.filename}'" if getattr(exc, "filename", None) else ""
        _one_line_error(f"file system error{where}: {exc.strerror or exc}")
        return 2
    except Terminated:
        sys.stderr.write("scara-pin: terminated\n")
        return 143
    except KeyboardInterrupt:
        sys.stderr.write("scara-pin: interrupted\n")
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)


def run() -> NoReturn:
    """The ``scara-pin`` console script: :func:`main`, then exit at once.

    A finished command has written and closed its files and stopped its processes; the
    interpreter's teardown after it (freeing the compiled loop, Pinocchio's and numpy's
    objects, module by module) does nothing it needs and takes about 0.4 s.  The exit
    handlers still run, the standard streams are flushed, and then the process exits
    with :func:`main`'s status (``os._exit``).

    Raises
    ------
    SystemExit
        Never returns; exits with :func:`main`'s status.
    """
    code = main()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed pipe: nothing to say
            stream.flush()
    os._exit(code)


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "paper":
        return _do_run("paper", _paper_sets(args), args)
    if args.command == "run":
        return _do_run(args.scenario, [*args.set, *engine_sets(args)], args)
    if args.command == "check-gains":
        return _do_check_gains(args)
    if args.command == "replay":
        return _do_replay(args)
    if args.command == "tune":
        return _do_tune(args)
    if args.command == "suggest-gains":
        return _do_suggest_gains(args)
    return _do_sweep(args)


def _interruption(exc: BaseException) -> KeyboardInterrupt | None:
    """The SIGTERM (:class:`Terminated`) or Ctrl-C that ``exc`` was raised while handling,
    if any: its chain of ``__cause__`` and ``__context__`` (not a context that a
    ``raise ... from None`` set aside: an error made of the stop on purpose)."""
    seen: set[int] = set()
    todo: list[BaseException | None] = [exc]
    while todo:
        e = todo.pop()
        if e is None or id(e) in seen:
            continue
        seen.add(id(e))
        if e is not exc and isinstance(e, KeyboardInterrupt):
            return e
        todo.append(e.__cause__)
        if not e.__suppress_context__:
            todo.append(e.__context__)
    return None


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like Ctrl-C, so that the same clean-up runs."""


def _terminate(signum: int, frame: Any) -> NoReturn:
    raise Terminated()


def _one_line_error(text: str) -> None:
    sys.stderr.write("scara-pin: error: " + " ".join(text.split()) + "\n")


if __name__ == "__main__":  # pragma: no cover
    run()
