"""What a user waits for: a first run, a later run, ``--version`` and ``--help``.

Run ``python benchmarks/bench_everyday.py`` (``--help`` for options; about two minutes).
Every figure is a whole ``scara-pin`` process, as a user starts it, timed from outside
(wall clock), and set against the cost of importing numpy, Pinocchio and matplotlib in a
fresh process, measured in the same run (the machine is noisy: the ratios are what to
read):

import cost
    ``python -c "import numpy, pinocchio, matplotlib.pyplot"``, the median of several.
first run
    ``scara-pin paper`` with empty numba and loop caches (``NUMBA_CACHE_DIR`` and
    ``SCARA_PIN_CACHE_DIR`` in a new temporary folder): what a fresh install meets.  It
    runs interpreted while the loop compiles in a background process; the benchmark
    waits for that compilation and reports how long it took (its log).
later run
    ``scara-pin paper`` again, with the caches the first run filled: compiled.
first run, compiling now
    (``--foreground``) the first run with ``SCARA_PIN_BACKGROUND_COMPILE=0``: the
    compilation in the run, as before background compilation.
``--version``, ``paper --help``
    The command line alone.
what a later run does after its simulation
    The CPU seconds, in one fresh process, of the figures (``write_figures``: the five
    PNG files; matplotlib's import apart) and of the replay (``replay(html=...)``: the
    page, written without a meshcat server; its imports apart) of the later run's
    ``result.npz``, the best of a few: the run draws the figures in
    :data:`scara_pin.app.figure_processes.PARTS` processes while it writes the replay.

The results of the first (interpreted) and the later (compiled) run are compared: the
largest relative difference of the summaries' metrics, and of ``q``.  The figures are
written to ``runs/benchmarks/everyday.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

if __package__ in (None, ""):  # run as a script: make ``benchmarks`` importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks._common import (
    IMPORTS,
    fmt,
    machine_info,
    machine_lines,
    median_wall,
    status,
    table,
    wall_of,
    write_json,
)

SCARA_PIN = [sys.executable, "-m", "scara_pin.app.cli"]
def _relative(a: Any, b: Any, worst: list[float]) -> None:
    if isinstance(a, dict):
        for k in a:
            if k not in ("wall_time_s", "engine", "engine_reason", "versions", "files"):
                _relative(a[k], b.get(k), worst)
    elif isinstance(a, list) and isinstance(b, list):
        for x, y in zip(a, b, strict=False):
            _relative(x, y, worst)
    elif isinstance(a, float) and isinstance(b, float) and math.isfinite(a):
        worst.append(abs(a - b) / max(abs(a), 1e-300))


def _caches(root: Path, background: bool) -> dict[str, str]:
    return {**os.environ, "NUMBA_CACHE_DIR": str(root / "numba"),
            "SCARA_PIN_CACHE_DIR": str(root / "scara-pin"),
            "SCARA_PIN_BACKGROUND_COMPILE": "1" if background else "0"}


_POSTPROCESSING = """
import json, sys, time
from scara_pin.results import SimResult
from scara_pin.app.runner import PAPER_FIGURES
run, out, repeats = sys.argv[1], sys.argv[2], int(sys.argv[3])
result = SimResult.load(run + "/result.npz")
model = result.metadata.robot.to_model()
t = time.process_time()
from scara_pin.viz import figures, replay
imports = time.process_time() - t
best = {"figures_cpu_s": float("inf"), "replay_cpu_s": float("inf")}
for i in range(repeats):
    t = time.process_time()
    figures.write_figures(result, out, names=PAPER_FIGURES)
    best["figures_cpu_s"] = min(best["figures_cpu_s"], time.process_time() - t)
    t = time.process_time()
    replay(result, model, html=out + "/replay.html")
    best["replay_cpu_s"] = min(best["replay_cpu_s"], time.process_time() - t)
best["viz_import_cpu_s"] = imports
print(json.dumps(best))
"""


def postprocessing(run: Path, repeats: int = 3) -> dict[str, float]:
    """CPU seconds of the figures and of the replay of a run folder, in a fresh process.

    Parameters
    ----------
    run : pathlib.Path
        A run folder (its ``result.npz``).
    repeats : int
        Best of this many.

    Returns
    -------
    dict
        ``figures_cpu_s``, ``replay_cpu_s`` and ``viz_import_cpu_s`` (matplotlib's and
        the replay's imports).
    """
    with tempfile.TemporaryDirectory() as out:
        done = subprocess.run([sys.executable, "-c", _POSTPROCESSING, str(run), out,
                               str(repeats)], check=True, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def first_and_later(repeats: int, foreground: bool) -> dict[str, Any]:
    """The first run on empty caches, the background compilation, the later runs."""
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        env = _caches(root, background=True)
        status("everyday: first run (empty caches)")
        out["first_run_s"] = wall_of([*SCARA_PIN, "paper", "--quiet", "--out",
                                    str(root / "first")], env)
        first = json.loads((root / "first" / "summary.json").read_text())
        out["first_engine"] = first["engine"]
        loops = root / "scara-pin" / "loops"
        t0 = time.perf_counter()
        while list(loops.glob(".loop_*.compiling")) and time.perf_counter() - t0 < 900:
            time.sleep(0.5)
        logs = [p.read_text().strip() for p in loops.glob("loop_*.log")]
        out["background_compile_log"] = logs
        status("everyday: later runs")
        later = []
        for i in range(repeats):
            later.append(wall_of([*SCARA_PIN, "paper", "--quiet", "--out",
                                str(root / f"later{i}")], env))
        out["later_run"] = {"median_s": statistics.median(later), "best_s": min(later),
                            "samples_s": later}
        again = json.loads((root / "later0" / "summary.json").read_text())
        out["later_engine"] = again["engine"]
        worst: list[float] = []
        _relative(first, again, worst)
        out["summary_max_rel_diff"] = max(worst) if worst else 0.0
        a = np.load(root / "first" / "result.npz")
        b = np.load(root / "later0" / "result.npz")
        out["q_max_diff"] = float(np.max(np.abs(a["q"] - b["q"])))
        status("everyday: figures and replay of a later run")
        out["postprocessing"] = postprocessing(root / "later0")
    if foreground:
        with tempfile.TemporaryDirectory() as tmp:
            root = Path(tmp)
            status("everyday: first run compiling now (empty caches)")
            out["first_run_foreground_s"] = wall_of(
                [*SCARA_PIN, "paper", "--quiet", "--out", str(root / "first")],
                _caches(root, background=False))
    return out


def run(repeats: int = 5, foreground: bool = False) -> dict[str, Any]:
    """Every figure of the module docstring.

    Parameters
    ----------
    repeats : int
        Repetitions of the short commands and of the later run.
    foreground : bool
        Also time a first run that compiles in the run.

    Returns
    -------
    dict
    """
    status("everyday: import cost")
    res: dict[str, Any] = {"machine": machine_info()}
    res["import_cost"] = median_wall(IMPORTS, repeats)
    res["version"] = median_wall([*SCARA_PIN, "--version"], repeats)
    res["paper_help"] = median_wall([*SCARA_PIN, "paper", "--help"], repeats)
    res.update(first_and_later(max(1, repeats // 2 + 1), foreground))
    res["import_cost_after"] = median_wall(IMPORTS, repeats)
    return res


def lines(res: dict[str, Any]) -> list[str]:
    base = 0.5 * (res["import_cost"]["median_s"] + res["import_cost_after"]["median_s"])
    rows = [
        ["import numpy + pinocchio + matplotlib", fmt(base), "1", ""],
        ["scara-pin --version", fmt(res["version"]["median_s"]),
         fmt(res["version"]["median_s"] / base), "<= 0.3"],
        ["scara-pin paper --help", fmt(res["paper_help"]["median_s"]),
         fmt(res["paper_help"]["median_s"] / base), "<= 0.3"],
        [f"first scara-pin paper ({res['first_engine']})", fmt(res["first_run_s"]),
         fmt(res["first_run_s"] / base), "<= 20"],
        [f"later scara-pin paper ({res['later_engine']}), median",
         fmt(res["later_run"]["median_s"]), fmt(res["later_run"]["median_s"] / base),
         "<= 3"],
    ]
    if "first_run_foreground_s" in res:
        rows.append(["first run compiling now", fmt(res["first_run_foreground_s"]),
                     fmt(res["first_run_foreground_s"] / base), ""])
    out = table(["command", "wall [s]", "x import cost", "target"], rows,
                title="everyday speed (medians; import cost before and after averaged)")
    post = res.get("postprocessing")
    if post:
        out.append(f"after the simulation (CPU, one process): figures "
                   f"{post['figures_cpu_s']:.2f} s, replay {post['replay_cpu_s']:.2f} s, "
                   f"their imports {post['viz_import_cpu_s']:.2f} s")
    out.append(f"background compilation: {'; '.join(res['background_compile_log'])}")
    out.append(f"first (interpreted) vs later (compiled): summary metrics within "
               f"{res['summary_max_rel_diff']:.2g} relative, max |dq| = "
               f"{res['q_max_diff']:.2g}")
    return out + machine_lines(res["machine"])


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Command line of the benchmark.

    Parameters
    ----------
    argv : list of str, optional

    Returns
    -------
    dict
    """
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--foreground", action="store_true",
                        help="also time a first run that compiles in the run (a minute)")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    res = run(args.repeats, args.foreground)
    print("\n".join(lines(res)))
    write_json("everyday", res, args.out)
    return res


if __name__ == "__main__":
    main()
