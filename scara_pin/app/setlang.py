"""The ``--set`` language: ``dotted.key=value`` assignments to raw scenario data.

Values are read as TOML values (:func:`parse_value`, also used by ``--vary``);
:func:`apply_set` applies one assignment to the data read from a scenario file, before
validation (:func:`apply_sets` several, on one copy).
"""

from __future__ import annotations

import copy
import re
import tomllib
from collections.abc import Sequence
from typing import Any

from scara_pin.errors import ScenarioError

__all__ = ["apply_set", "apply_sets", "engine_sets", "parse_value"]


def parse_value(text: str) -> Any:
    """Read one ``--set`` or ``--vary`` value as TOML; a bare word is a string.

    Parameters
    ----------
    text : str

    Returns
    -------
    value
    """
    if _DECIMAL.fullmatch(text):  # a plain TOML number (a sweep's values): as TOML reads it
        return float(text) if _FLOAT_PART.search(text) else int(text)
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare string


# TOML's decimal integers and floats without digit separators (no leading zeros in the
# integer part); TOML converts them with Python's int and float
_DECIMAL = re.compile(r"[+-]?(?:0|[1-9][0-9]*)(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?")
_FLOAT_PART = re.compile(r"[.eE]")


def _copy_tree(data: Any) -> Any:
    """A deep copy of TOML data: its tables and arrays copied, its values shared (all
    immutable); several times faster than :func:`copy.deepcopy` on a scenario."""
    if type(data) is dict:
        return {k: _copy_tree(v) for k, v in data.items()}
    if type(data) is list:
        return [_copy_tree(v) for v in data]
    if isinstance(data, dict | list):  # anything else: as before
        return copy.deepcopy(data)
    return data


def apply_set(data: dict[str, Any], assignment: str) -> dict[str, Any]:
    """Apply one ``dotted.key=value`` assignment to raw scenario data (a copy is returned).

    The value is read as a TOML value (``1e-3``, ``[1, 2]``, ``true``, ``"text"``); a
    bare word is a string.  List elements are addressed by index
    (``controller.laws.0.beta=0.8``).  Override keys, which contain dots themselves, go
    last: ``plant.overrides.link3.mass=0.3``.

    Parameters
    ----------
    data : dict
    assignment : str

    Returns
    -------
    dict
    """
    return _assign(_copy_tree(data), assignment)


def apply_sets(data: dict[str, Any], assignments: Sequence[str]) -> dict[str, Any]:
    """Apply assignments in order, as :func:`apply_set` one after the other, on one copy.

    Only the tables and arrays on the assigned keys' paths are copied (a sweep's sample
    assigns a few keys of a large scenario); the others are ``data``'s own, shared: the
    result is for reading (validation), and neither it nor ``data`` is changed after.

    Parameters
    ----------
    data : dict
    assignments : sequence of str

    Returns
    -------
    dict
    """
    out = dict(data)
    own = {id(out)}  # the containers copied so far (kept alive by out: ids stay unique)
    for assignment in assignments:
        out = _assign(out, assignment, own)
    return out


def _child(node: Any, key: Any, own: set[int] | None, table: bool = False) -> Any:
    """``node[key]``, copied into ``node`` first unless it is already a copy (``own``);
    with ``table``, a missing key of a table is a new (own) empty table."""
    if table and key not in node:
        child = node[key] = {}
        if own is not None:
            own.add(id(child))
        return child
    child = node[key]
    if own is not None and type(child) in (dict, list) and id(child) not in own:
        child = dict(child) if type(child) is dict else list(child)
        node[key] = child
        own.add(id(child))
    return child


def _assign(out: dict[str, Any], assignment: str,
            own: set[int] | None = None) -> dict[str, Any]:
    """:func:`apply_set` on ``out`` itself (no copy), or, with ``own``, copying the
    containers on the key's path that are not in ``own`` (:func:`apply_sets`)."""
    if "=" not in assignment:
        raise ScenarioError(f"--set {assignment!r}: expected KEY=VALUE, e.g. dt=1e-4")
    key, _, text = assignment.partition("=")
    key = key.strip()
    if not key:
        raise ScenarioError(f"--set {assignment!r}: empty key")
    value = parse_value(text.strip())
    parts = key.split(".")
    node: Any = out
    i = 0
    while i < len(parts) - 1:
        part = parts[i]
        if isinstance(node, dict) and part == "overrides":
            node = _child(node, "overrides", own, table=True)
            node[".".join(parts[i + 1:])] = value
            return out
        if isinstance(node, list):
            try:
                node = _child(node, int(part), own)
            except (ValueError, IndexError):
                raise ScenarioError(
                    f"--set {key}: '{part}' is not an index of a list of {len(node)} items"
                ) from None
        elif isinstance(node, dict):
            node = _child(node, part, own, table=True)
        else:
            raise ScenarioError(f"--set {key}: '{parts[i - 1]}' is a value, not a table")
        i += 1
    last = parts[-1]
    if isinstance(node, list):
        try:
            node[int(last)] = value
        except (ValueError, IndexError):
            raise ScenarioError(f"--set {key}: '{last}' is not an index of the list") from None
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ScenarioError(f"--set {key}: '{parts[-2]}' is a value, not a table")
    return out


def engine_sets(args: Any) -> list[str]:
    """``--engine`` as a ``--set`` assignment (none without the option).

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options (``args.engine`` may be missing).

    Returns
    -------
    list of str
    """
    return [f'engine="{args.engine}"'] if getattr(args, "engine", None) else []
