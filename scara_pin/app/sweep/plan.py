"""Sweep plan: what varies (``--vary KEY=DIST``) and every sample, drawn up front.

The samples (their varied values and seeds) are drawn from
``numpy.random.default_rng(seed)`` before anything runs, so the table is the same
whatever executes it.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from scara_pin.errors import ResourceError, ScenarioError
from scara_pin.simulate import default_memory_limit

from ..build import build
from ..runner import RunEstimate, estimate_run
from ..scenario import load_scenario, validate_scenario
from ..setlang import apply_set, parse_value
from .models import ModelCache

__all__ = [
    "MAX_GRID_POINTS",
    "MAX_SAMPLES",
    "Distribution",
    "SweepPlan",
    "check_plan_size",
    "check_sweep_memory",
    "parse_vary",
    "plan_sweep",
    "toml_value",
]

#: The most samples a sweep may plan (its rows, seeds and values are drawn up front): a
#: larger ``--samples`` or grid is refused before anything is drawn.
MAX_SAMPLES = 1_000_000

#: The most points of one ``linspace(a,b,n)`` grid axis.
MAX_GRID_POINTS = 100_000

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
        if len(args) != need or not all(isinstance(a, int | float) and not isinstance(
                a, bool) for a in args):
            raise ScenarioError(f"--vary {spec!r}: {kind} takes {need} numbers")
        if not all(math.isfinite(a) for a in args):
            raise ScenarioError(f"--vary {spec!r}: {kind} takes finite numbers, got "
                                f"{', '.join(str(a) for a in args)}")
        if kind == "uniform" and not args[0] < args[1]:
            raise ScenarioError(f"--vary {spec!r}: uniform(a,b) needs a < b")
        if kind == "uniform" and not math.isfinite(float(args[1]) - float(args[0])):
            raise ScenarioError(f"--vary {spec!r}: uniform(a,b) needs b - a finite")
        if kind == "normal" and not args[1] > 0:
            raise ScenarioError(f"--vary {spec!r}: normal(m,s) needs s > 0")
        if kind == "linspace" and not (float(args[2]).is_integer() and args[2] >= 1):
            raise ScenarioError(f"--vary {spec!r}: linspace(a,b,n) needs a whole n >= 1")
        if kind == "linspace" and args[2] > MAX_GRID_POINTS:
            raise ScenarioError(f"--vary {spec!r}: linspace(a,b,n) takes at most "
                                f"n = {MAX_GRID_POINTS:,} points, got {int(args[2]):,}")
    elif not args:
        raise ScenarioError(f"--vary {spec!r}: choice needs at least one value")
    elif any(isinstance(a, float) and not math.isfinite(a) for a in args):
        raise ScenarioError(f"--vary {spec!r}: choice takes finite numbers")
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
    scenario_sha256 : str
        SHA-256 of the scenario file's bytes when planned (a resume of an edited scenario
        is refused).
    """

    scenario_path: str
    sets: tuple[str, ...]
    vary: tuple[Distribution, ...]
    seed: int
    samples: tuple[dict[str, Any], ...]
    scenario_sha256: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON form (stored beside the results to check a resume).

        Returns
        -------
        dict
        """
        return {"scenario": self.scenario_path, "scenario_sha256": self.scenario_sha256,
                "sets": list(self.sets), "vary": self._vary_texts(),
                "seed": self.seed, "samples": list(self.samples)}

    def _vary_texts(self) -> list[str]:
        return [f"{d.key}={d}" for d in self.vary]

    def to_json(self) -> str:
        """The text of ``plan.json``: a resume compares it byte for byte.

        Returns
        -------
        str
        """
        return json.dumps(self.to_dict(), indent=1, sort_keys=True)

    def command_key(self) -> str:
        """A short hash of what the command asked for: the scenario, ``--set``,
        ``--vary``, ``--seed`` and the number of samples (not the scenario's content).

        The same command gives the same key, hence the same default folder, and a rerun
        finds the sweep to resume.

        Returns
        -------
        str
            12 hexadecimal digits.
        """
        asked = {"scenario": self.scenario_path, "sets": list(self.sets),
                 "vary": self._vary_texts(), "seed": self.seed,
                 "samples": len(self.samples)}
        text = json.dumps(asked, sort_keys=True)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:12]


def toml_value(value: Any) -> str:
    """A value as TOML text, for a ``KEY=VALUE`` assignment of the ``--set`` language.

    Parameters
    ----------
    value : Any
        A string, bool or number drawn for a sample.

    Returns
    -------
    str
    """
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def _base_data(path: Path, sets: Sequence[str]) -> dict[str, Any]:
    """The scenario file's data with the fixed ``--set`` assignments applied."""
    base = tomllib.loads(path.read_text(encoding="utf-8"))
    for a in sets:
        base = apply_set(base, a)
    return base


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
    check_plan_size(vary, samples=samples, seed=seed)  # before anything is drawn
    _, path = load_scenario(scenario, sets)  # the base scenario must itself be valid
    base = _base_data(path, sets)

    # each key must be settable and give a valid scenario: try one value, the models made
    # as a sweep's workers make them (the same models, or the same error; a link's mass
    # without parsing the URDF with yourdfpy again)
    models = ModelCache()
    for d in vary:
        value = d.grid()[0] if d.is_grid else d.draw(np.random.default_rng(0))
        data = apply_set(base, f"{d.key}={toml_value(value)}")
        build(validate_scenario(data, f"'{path.name}' with --vary {d.key}"), path.parent,
              models=models)
    grids = [d for d in vary if d.is_grid]
    randoms = [d for d in vary if not d.is_grid]
    n = 1 if samples is None else samples
    rng = np.random.default_rng(seed)
    plan = []
    for point in itertools.product(*(g.grid() for g in grids)):
        for _ in range(n):
            values = dict(zip((g.key for g in grids), point, strict=True))
            for d in randoms:
                values[d.key] = d.draw(rng)
            plan.append({"index": len(plan), "seed": int(rng.integers(2**31 - 1)),
                         "values": values})
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return SweepPlan(str(path), tuple(sets), tuple(vary), int(seed), tuple(plan), digest)


def check_plan_size(vary: Sequence[Distribution], *, samples: int | None,
                    seed: int = 0) -> int:
    """Refuse a sweep too large to plan, or a bad seed, before anything is drawn.

    Parameters
    ----------
    vary : sequence of Distribution
        What varies (the grids multiply the random samples).
    samples : int or None
        Random samples per grid point (None: 1, allowed only when nothing is random).
    seed : int, optional
        Seed of the sampling: a whole number >= 0.

    Returns
    -------
    int
        The number of samples the plan will hold.

    Raises
    ------
    ScenarioError
        ``--samples`` missing with a random ``--vary``, or below 1; a negative or
        non-integer ``--seed``; a plan of more than :data:`MAX_SAMPLES` samples.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ScenarioError(f"--seed {seed!r}: expected a whole number >= 0")
    randoms = [d for d in vary if not d.is_grid]
    if randoms and samples is None:
        raise ScenarioError("--samples N is needed when a --vary draws random values")
    n = 1 if samples is None else samples
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ScenarioError(f"--samples {n!r}: expected a whole number >= 1")
    total = int(n)
    for d in vary:
        if d.is_grid:
            total *= int(d.args[2])
    if total > MAX_SAMPLES:
        grid = " x ".join(f"{int(d.args[2]):,} ({d.key})" for d in vary if d.is_grid)
        how = (f"{int(n):,} random sample{'s' * (n != 1)} per grid point x {grid} grid "
               "points" if grid else f"{int(n):,} random samples")
        raise ScenarioError(
            f"the sweep would plan {total:,} samples ({how}); at most {MAX_SAMPLES:,} are "
            "allowed: lower --samples or the linspace counts")
    return total


#: The scenario keys a result's size depends on (with the robot, contacts and laws).
_SIZE_KEYS = ("duration", "dt", "record_every")


def check_sweep_memory(plan: SweepPlan, concurrent: int,
                       limit: float | None = None) -> RunEstimate:
    """Refuse a sweep whose samples running at once would not fit in memory.

    Each sample's result is estimated by :func:`scara_pin.app.runner.estimate_run`, on
    the robot, contacts and laws of the base scenario, with the sample's own
    ``duration``, ``dt`` and ``record_every`` when they vary.  ``concurrent`` of the
    largest must fit within ``limit``.

    Parameters
    ----------
    plan : SweepPlan
        The sweep.
    concurrent : int
        Samples running at once (the local workers).
    limit : float, optional
        Bytes the sweep's results may hold at once (default: half the available memory,
        :func:`scara_pin.simulate.default_memory_limit`).

    Returns
    -------
    RunEstimate
        The largest sample's (the base scenario's when no sample is valid).

    Raises
    ------
    ResourceError
        Naming the largest sample, the workers, ``record_every`` and ``--max-memory``.
    """
    path = Path(plan.scenario_path)
    scenario, _ = load_scenario(path, plan.sets)
    built = build(scenario, path.parent)
    sizing = [d.key for d in plan.vary if d.key in _SIZE_KEYS]
    largest, where = estimate_run(built), None
    if sizing:
        base = _base_data(path, plan.sets)
        largest, seen = None, set()
        for sample in plan.samples:
            values = tuple(sample["values"][k] for k in sizing)
            if values in seen:
                continue
            seen.add(values)
            data = base
            for k, v in zip(sizing, values, strict=True):
                data = apply_set(data, f"{k}={toml_value(v)}")
            try:
                sized = validate_scenario(data)
            except ScenarioError:
                continue  # an invalid sample is a failed row of its own
            est = estimate_run(replace(built, scenario=sized))
            if largest is None or est.bytes > largest.bytes:
                largest, where = est, sample
    if largest is None:
        return estimate_run(built)
    allowed = default_memory_limit() if limit is None else float(limit)
    need = largest.bytes * max(1, concurrent)
    if need > allowed:
        which = "" if where is None else f", #{where['index']} with " + ", ".join(
            f"{k}={where['values'][k]:g}" for k in sizing)
        fit = int(allowed // largest.bytes) if largest.bytes else concurrent
        fewer = (f"run at most {fit} at once (--workers {fit}), " if 0 < fit < concurrent
                 else "")
        raise ResourceError(
            f"the sweep would hold {need / 1e9:.3g} GB at once: {max(1, concurrent)} "
            f"sample{'s' * (concurrent > 1)} of up to {largest.bytes / 1e9:.3g} GB each "
            f"(the largest{which}: {largest.steps:,} steps, {largest.rows:,} rows kept), "
            f"over the limit of {allowed / 1e9:.3g} GB; {fewer}keep fewer rows "
            f"(--set record_every=N), or raise the limit (--max-memory GB)",
            needed=need, limit=allowed, steps=largest.steps)
    return largest
