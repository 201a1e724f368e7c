"""Sweep plan: what varies (``--vary KEY=DIST``) and every sample, drawn up front.

The samples (their varied values and seeds) are drawn from
``numpy.random.default_rng(seed)`` before anything runs, so the table is the same
whatever executes it.
"""

from __future__ import annotations

import itertools
import json
import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scara_pin.errors import ScenarioError

from ..build import build
from ..scenario import load_scenario, validate_scenario
from ..setlang import apply_set, parse_value

__all__ = ["Distribution", "SweepPlan", "parse_vary", "plan_sweep", "toml_value"]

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
        data = apply_set(base, f"{d.key}={toml_value(value)}")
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
