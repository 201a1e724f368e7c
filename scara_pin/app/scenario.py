"""Loading scenarios: TOML files, ``--set`` assignments, validation against the schema.

The schema is :mod:`scara_pin.app.schema`, the ``--set`` language
:mod:`scara_pin.app.setlang`; :func:`scara_pin.app.build.build` turns a validated
scenario into a plant and a controller.  ``scara_pin/scenarios/paper.toml`` is Section IV
of the paper.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from scara_pin.errors import ScenarioError

from .schema import Scenario
from .setlang import apply_set

__all__ = [
    "load_scenario",
    "packaged_scenario",
    "packaged_scenarios",
    "validate_scenario",
]

_SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"


def packaged_scenarios() -> list[str]:
    """Names of the scenarios shipped inside the package.

    Returns
    -------
    list of str
    """
    return sorted(p.stem for p in _SCENARIO_DIR.glob("*.toml"))


def packaged_scenario(name: str) -> Path:
    """Path of a packaged scenario, e.g. ``"paper"``.

    Parameters
    ----------
    name : str

    Returns
    -------
    pathlib.Path
    """
    path = _SCENARIO_DIR / f"{name}.toml"
    if not path.is_file():
        raise ScenarioError(
            f"no packaged scenario '{name}'; packaged scenarios are {packaged_scenarios()}"
        )
    return path


def _format_validation(source: str, exc: ValidationError) -> str:
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err["loc"] if not any(ch in str(p) for ch in "[(-"))
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    where = f" at '{loc}'" if loc else ""
    more = f" (and {len(exc.errors()) - 1} more problems)" if len(exc.errors()) > 1 else ""
    return f"scenario {source}{where}: {msg}{more}"


def validate_scenario(data: Mapping[str, Any], source: str = "<data>") -> Scenario:
    """Validate raw scenario data.

    Parameters
    ----------
    data : mapping
    source : str
        For messages.

    Returns
    -------
    Scenario
    """
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(_format_validation(source, exc)) from None


def load_scenario(
    path_or_name: str | Path, sets: Sequence[str] = ()
) -> tuple[Scenario, Path]:
    """Read, modify (``--set``) and validate a scenario file or packaged scenario.

    Parameters
    ----------
    path_or_name : str or path
        A TOML file, or the name of a packaged scenario (``"paper"``).
    sets : sequence of str
        ``dotted.key=value`` assignments applied before validation.

    Returns
    -------
    scenario : Scenario
    path : pathlib.Path
        The file read (relative URDF paths are resolved against its folder).
    """
    path = Path(path_or_name)
    if not path.is_file():
        if isinstance(path_or_name, str) and path.suffix != ".toml" and "/" not in path_or_name:
            path = packaged_scenario(path_or_name)
        else:
            raise ScenarioError(f"scenario file '{path}' does not exist")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"scenario '{path}' is not valid TOML: {exc}") from None
    for assignment in sets:
        data = apply_set(data, assignment)
    return validate_scenario(data, f"'{path.name}'"), path
