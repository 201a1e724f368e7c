"""Scenario data written back as TOML (the project reads TOML with :mod:`tomllib`, which
does not write it).

Tables as ``[a.b]``, lists of tables as ``[[a.b]]``, nested values inline; numbers by
``repr`` (which round-trips floats exactly): ``tomllib.loads(dump_toml(data)) == data``
for the data a scenario holds (strings, bools, numbers, lists, tables).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from typing import Any

from scara_pin.errors import ScenarioError

__all__ = ["dump_toml"]

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a TOML basic string
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_key(str(k))} = {_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise ScenarioError(f"cannot write {v!r} ({type(v).__name__}) as a TOML value")


def _is_table_list(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, Mapping) for x in v)


def _table(data: Mapping[str, Any], path: list[str], lines: list[str],
           header: str | None) -> None:
    plain = {k: v for k, v in data.items()
             if not isinstance(v, Mapping) and not _is_table_list(v)}
    tables = {k: v for k, v in data.items() if isinstance(v, Mapping)}
    lists = {k: v for k, v in data.items() if _is_table_list(v)}
    if header is not None:
        if lines:
            lines.append("")
        lines.append(header)
    for k, v in plain.items():
        lines.append(f"{_key(str(k))} = {_value(v)}")
    for k, v in tables.items():
        sub = [*path, str(k)]
        has_plain = any(not isinstance(x, Mapping) and not _is_table_list(x)
                        for x in v.values())
        head = f"[{'.'.join(_key(p) for p in sub)}]" if has_plain or not v else None
        _table(v, sub, lines, head)
    for k, items in lists.items():
        sub = [*path, str(k)]
        for item in items:
            _table(item, sub, lines, f"[[{'.'.join(_key(p) for p in sub)}]]")


def dump_toml(data: Mapping[str, Any], comment: str = "") -> str:
    """Scenario data as TOML text.

    Parameters
    ----------
    data : mapping
        Raw scenario data (as :func:`tomllib.loads` gives it).
    comment : str, optional
        Lines written first, each as a ``#`` comment.

    Returns
    -------
    str

    Raises
    ------
    ScenarioError
        A value TOML cannot hold (named).
    """
    lines: list[str] = []
    _table(data, [], lines, None)
    head = [f"# {line}".rstrip() for line in comment.splitlines()]
    return "\n".join([*head, *([""] if head else []), *lines]) + "\n"
