"""Run the speed and the accuracy benchmarks and print their tables side by side.

``python -m benchmarks`` or ``python benchmarks/run_all.py`` (``--help`` for options).
Both JSON files are written to ``runs/benchmarks/`` (git-ignored).  The whole suite takes
about four minutes on a 2-core machine; ``--quick`` is a smoke test of a few seconds.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

if __package__ in (None, ""):  # run as a script: make ``benchmarks`` importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import bench_accuracy, bench_engine, bench_press, bench_speed, bench_sweep
from benchmarks._common import machine_lines, side_by_side, status, write_json


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="smoke test: 2 s runs, 1-2 repetitions, no 100 kHz run")
    parser.add_argument("--skip-100k", action="store_true",
                        help="leave out the 100 kHz explicit accuracy run (2 M steps)")
    parser.add_argument("--no-detail", action="store_true",
                        help="skip the speed breakdown and the cProfile tables")
    parser.add_argument("--stacked", action="store_true",
                        help="print the tables one below the other")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default runs/benchmarks)")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    detail = not args.no_detail
    progress = False if args.no_progress else None
    if args.quick:
        speed = bench_speed.run(repeats=2, repeats_1k=2, repeats_10k=1, detail=detail,
                                t_final=2.0)
        accuracy = bench_accuracy.run(t_final=2.0, skip_100k=True, progress=progress)
        sweep = bench_sweep.run(samples=4, duration=1.0)
        press = bench_press.run(duration=2.0)
        engine = bench_engine.run(quick=True)
    else:
        speed = bench_speed.run(detail=detail)
        accuracy = bench_accuracy.run(skip_100k=args.skip_100k, progress=progress)
        sweep = bench_sweep.run()
        press = bench_press.run()
        engine = bench_engine.run()
    speed["quick"] = accuracy["quick"] = bool(args.quick)
    suffix = "_quick" if args.quick else ""  # a smoke test never overwrites real figures
    paths = [write_json(f"speed{suffix}.json", speed, args.out),
             write_json(f"accuracy{suffix}.json", accuracy, args.out),
             write_json(f"sweep{suffix}.json", sweep, args.out),
             write_json(f"press{suffix}.json", press, args.out),
             write_json(f"engine{suffix}.json", engine, args.out)]
    status(f"benchmarks: done in {time.perf_counter() - t0:.0f} s")
    print("\n".join(machine_lines(speed["machine"])))
    blocks = [bench_speed.summary_lines(speed), bench_accuracy.summary_lines(accuracy)]
    if args.stacked:
        print("\n\n".join("\n".join(b) for b in blocks))
    else:
        print("\n".join(side_by_side(blocks)))
    print()
    print("\n".join(bench_sweep.summary_lines(sweep)))
    print()
    print("\n".join(bench_press.summary_lines(press)))
    print()
    print("\n".join(bench_engine.summary_lines(engine)))
    if detail:
        print()
        print("\n".join(bench_speed.detail_lines(speed)))
    print("written: " + ", ".join(str(p) for p in paths)
          + f"  (suite took {time.perf_counter() - t0:.0f} s)")
    return {"speed": speed, "accuracy": accuracy, "sweep": sweep, "press": press,
            "engine": engine}


if __name__ == "__main__":
    main()
