"""What a tuning searches: ``--tune KEY=DIST`` over the gains of a scenario.

``DIST`` is ``uniform(a,b)``, ``loguniform(a,b)`` (``0 < a < b``) or ``choice(v1,v2,...)``;
each becomes an Optuna distribution (:meth:`TuneParam.distribution`) that the sampler
draws from.  The keys are dotted scenario keys, as for ``--set`` and ``--vary``
(``controller.laws.0.beta``); a key naming a list of gains (the tracker's ``beta``) sets
all of them to the one value drawn.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from scara_pin.errors import ScenarioError

from ..setlang import parse_value

__all__ = ["TuneParam", "lookup", "parse_tune"]

_DIST = re.compile(r"^\s*(uniform|loguniform|choice)\s*\((.*)\)\s*$")


@dataclass(frozen=True)
class TuneParam:
    """One gain searched, and its range.

    Attributes
    ----------
    key : str
        The dotted scenario key (``controller.laws.1.beta``).
    kind : str
        ``uniform``, ``loguniform`` or ``choice``.
    args : tuple
        ``(a, b)`` for the ranges, the values for ``choice``.
    """

    key: str
    kind: str
    args: tuple[Any, ...]

    def distribution(self) -> Any:
        """The Optuna distribution of this gain.

        Returns
        -------
        optuna.distributions.BaseDistribution
        """
        from optuna.distributions import CategoricalDistribution, FloatDistribution

        if self.kind == "choice":
            return CategoricalDistribution(list(self.args))
        return FloatDistribution(float(self.args[0]), float(self.args[1]),
                                 log=self.kind == "loguniform")

    def contains(self, value: Any) -> bool:
        """Whether ``value`` is in this gain's range (or among its choices).

        Parameters
        ----------
        value : Any

        Returns
        -------
        bool
        """
        if self.kind == "choice":
            return any(value == c and type(value) is type(c) for c in self.args)
        return (isinstance(value, int | float) and not isinstance(value, bool)
                and self.args[0] <= value <= self.args[1])

    def __str__(self) -> str:
        return f"{self.key}={self.kind}({', '.join(str(a) for a in self.args)})"


def parse_tune(spec: str) -> TuneParam:
    """Parse ``KEY=DIST`` of ``--tune``.

    Parameters
    ----------
    spec : str
        E.g. ``controller.laws.0.beta=uniform(0.3,3)``.

    Returns
    -------
    TuneParam

    Raises
    ------
    ScenarioError
        Not ``KEY=DIST``, an unknown distribution, or bad arguments (named).
    """
    key, eq, dist = spec.partition("=")
    key = key.strip()
    m = _DIST.match(dist)
    if not eq or not key or not m:
        raise ScenarioError(
            f"--tune {spec!r}: expected KEY=DIST with DIST one of uniform(a,b), "
            "loguniform(a,b), choice(a,b,...), e.g. controller.laws.0.beta=uniform(0.3,3)")
    kind, body = m.group(1), m.group(2)
    args = tuple(parse_value(a.strip()) for a in body.split(",")) if body.strip() else ()
    if kind == "choice":
        if not args:
            raise ScenarioError(f"--tune {spec!r}: choice needs at least one value")
        if any(isinstance(a, float) and not math.isfinite(a) for a in args):
            raise ScenarioError(f"--tune {spec!r}: choice takes finite numbers")
        return TuneParam(key, kind, args)
    if len(args) != 2 or not all(isinstance(a, int | float) and not isinstance(a, bool)
                                 and math.isfinite(a) for a in args):
        raise ScenarioError(f"--tune {spec!r}: {kind} takes 2 finite numbers")
    a, b = float(args[0]), float(args[1])
    if not a < b:
        raise ScenarioError(f"--tune {spec!r}: {kind}(a,b) needs a < b")
    if kind == "loguniform" and not a > 0:
        raise ScenarioError(f"--tune {spec!r}: loguniform(a,b) needs 0 < a")
    return TuneParam(key, kind, (a, b))


def lookup(data: Mapping[str, Any], key: str) -> Any:
    """The value at a dotted key of raw scenario data (list items by index), or None.

    Parameters
    ----------
    data : mapping
        A scenario file's data (``--set`` applied).
    key : str
        E.g. ``controller.laws.0.beta``; override keys (``plant.overrides.link3.mass``)
        keep their dots after ``overrides``.

    Returns
    -------
    Any
        None when the key is not in the data.
    """
    node: Any = data
    parts = key.split(".")
    for i, part in enumerate(parts):
        if isinstance(node, Mapping) and part == "overrides" and i < len(parts) - 1:
            return (node.get("overrides") or {}).get(".".join(parts[i + 1:]))
        if isinstance(node, Sequence) and not isinstance(node, str):
            try:
                node = node[int(part)]
            except (ValueError, IndexError):
                return None
        elif isinstance(node, Mapping):
            if part not in node:
                return None
            node = node[part]
        else:
            return None
    return node
