"""Helpers shared by the benchmarks: machine description, statistics, tables, output."""

from __future__ import annotations

import concurrent.futures as cf
import gc
import json
import math
import multiprocessing as mp
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

#: Where the benchmarks write their JSON (``runs/`` is git-ignored).
OUTPUT_DIR = Path(__file__).resolve().parent.parent / "runs" / "benchmarks"


def cpu_model() -> str:
    """The CPU's model name from ``/proc/cpuinfo`` (or :func:`platform.processor`)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine_info() -> dict[str, Any]:
    """What the figures were measured on.

    Returns
    -------
    dict
        nproc (CPUs this process may run on), cpu_count, CPU model, load average, Python,
        numpy, pinocchio and numba versions, platform.
    """
    import numpy as np
    import pinocchio as pin

    try:
        import numba

        numba_version = numba.__version__
    except ImportError:  # pragma: no cover - numba is a dependency
        numba_version = "not installed"
    try:
        nproc = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        nproc = os.cpu_count() or 1
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover
        load = []
    return {
        "nproc": nproc,
        "cpu_count": os.cpu_count(),
        "cpu_model": cpu_model(),
        "load_average_1_5_15min": load,
        "python": platform.python_version(),
        "python_implementation": platform.python_implementation(),
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "numba": numba_version,
        "platform": platform.platform(),
    }


def machine_lines(info: dict[str, Any]) -> list[str]:
    """The machine description as a few printable lines."""
    load = ", ".join(f"{x:g}" for x in info.get("load_average_1_5_15min", []))
    return [
        f"machine : {info['cpu_model']}, nproc={info['nproc']} (cpu_count={info['cpu_count']}), "
        f"load avg {load}",
        f"software: Python {info['python']}, numpy {info['numpy']}, pinocchio "
        f"{info['pinocchio']}, numba {info['numba']}",
        f"platform: {info['platform']}",
    ]


@contextmanager
def no_gc():
    """Disable the cyclic garbage collector during a timed region (as :mod:`timeit` does)."""
    enabled = gc.isenabled()
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def repeat_timing(fn: Callable[[], Any], repeats: int) -> list[float]:
    """Wall times [s] of ``repeats`` calls of ``fn`` (perf_counter, GC off while timing).

    ``fn`` must do its own reset: each call is one independent measurement.
    """
    times = []
    for _ in range(repeats):
        with no_gc():
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
    return times


def stats(samples: Sequence[float], scale: float = 1.0) -> dict[str, Any]:
    """Best, median and all samples, multiplied by ``scale``."""
    vals = [x * scale for x in samples]
    return {"best": min(vals), "median": statistics.median(vals), "samples": vals}


def fmt(x: float | None, digits: int = 3) -> str:
    """A number with ``digits`` significant digits, fixed-point unless very small or large."""
    if x is None:
        return "-"
    x = float(x)
    if not math.isfinite(x):
        return str(x)
    ax = abs(x)
    if ax == 0.0:
        return "0"
    if ax < 1e-3 or ax >= 1e6:
        return f"{x:.{digits - 1}e}"
    decimals = max(0, digits - 1 - math.floor(math.log10(ax)))
    return f"{x:.{decimals}f}"


def table(headers: Sequence[str], rows: Iterable[Sequence[Any]], title: str = "") -> list[str]:
    """A plain-text table (first column left-aligned, the others right-aligned)."""
    body = [[str(c) for c in row] for row in rows]
    widths = [len(h) for h in headers]
    for row in body:
        for i, c in enumerate(row):
            widths[i] = max(widths[i], len(c))

    def line(cells: Sequence[str]) -> str:
        out = []
        for i, c in enumerate(cells):
            out.append(c.ljust(widths[i]) if i == 0 else c.rjust(widths[i]))
        return "  ".join(out).rstrip()

    rule = "-" * len(line(["-" * w for w in widths]))
    lines = [title] if title else []
    lines += [rule, line(list(headers)), rule]
    lines += [line(r) for r in body]
    lines.append(rule)
    return lines


def side_by_side(blocks: Sequence[Sequence[str]], gap: int = 4) -> list[str]:
    """Lay several blocks of lines next to each other."""
    widths = [max((len(x) for x in b), default=0) for b in blocks]
    height = max((len(b) for b in blocks), default=0)
    out = []
    for i in range(height):
        parts = []
        for b, w in zip(blocks, widths, strict=True):
            parts.append((b[i] if i < len(b) else "").ljust(w))
        out.append((" " * gap).join(parts).rstrip())
    return out


def write_json(name: str, payload: dict[str, Any], out_dir: Path | None = None) -> Path:
    """Write ``payload`` to ``<out_dir>/<name>`` atomically; return the path."""
    out_dir = Path(out_dir) if out_dir is not None else OUTPUT_DIR
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / name
    tmp = path.with_suffix(path.suffix + f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(payload, indent=2, default=_json_default) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def _json_default(obj: Any) -> Any:
    try:
        import numpy as np

        if isinstance(obj, np.ndarray):
            return obj.tolist()
        if isinstance(obj, np.generic):
            return obj.item()
    except ImportError:  # pragma: no cover
        pass
    raise TypeError(f"not JSON-serialisable: {obj!r}")


def status(message: str) -> None:
    """A progress line on stderr (kept off stdout, which holds the tables)."""
    print(message, file=sys.stderr, flush=True)


def verdict(value: float, limit: float, *, at_most: bool = True) -> str:
    """``ok`` when the target is met, ``MISS`` otherwise."""
    good = value <= limit if at_most else value >= limit
    return "ok" if good else "MISS"


def _spin(n: int) -> float:
    """A pure-Python CPU load."""
    acc = 0.0
    for i in range(n):
        acc += (i % 7) * 0.5
    return acc


def python_scaling(n: int = 40_000_000, tasks: int = 8, repeats: int = 3) -> float:
    """How much faster 2 processes run a pure-Python load than 1 (best of ``repeats``)."""
    walls = []
    for w in (1, 2):
        with cf.ProcessPoolExecutor(w, mp_context=mp.get_context("spawn")) as ex:
            list(ex.map(_spin, [1000] * w))
            best = math.inf
            for _ in range(repeats):
                t0 = time.perf_counter()
                list(ex.map(_spin, [n // tasks] * tasks))
                best = min(best, time.perf_counter() - t0)
            walls.append(best)
    return walls[0] / walls[1]


#: The yardstick of the everyday targets: importing numpy, Pinocchio and matplotlib in a
#: fresh process (0.64-0.66 s on the machine of 2026-12-18, when the targets were set).
IMPORTS = [sys.executable, "-c", "import numpy, pinocchio, matplotlib.pyplot"]

#: :data:`IMPORTS`'s median on the machine the targets were set on (2026-12-18,
#: ``bench_everyday.py``): a figure measured here is set on that machine's scale by
#: multiplying it by ``REFERENCE_IMPORT_S / (the import measured in the same run)``.
REFERENCE_IMPORT_S = 0.66


def wall_of(cmd: list[str], env: dict[str, str] | None = None) -> float:
    """Wall seconds of one process ``cmd``, from its start to its exit."""
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.PIPE)
    return time.perf_counter() - t0


def median_wall(cmd: list[str], repeats: int, env: dict[str, str] | None = None
                ) -> dict[str, Any]:
    """:func:`wall_of` ``repeats`` times: the median, the best and every sample [s]."""
    samples = [wall_of(cmd, env) for _ in range(repeats)]
    return {"median_s": statistics.median(samples), "best_s": min(samples),
            "samples_s": samples}
