"""One sample of a sweep as a run folder: to replay it, plot it or read its arrays.

A sweep keeps each sample's summary row, not its arrays.  :func:`rerun_sample` runs
sample ``k`` again from the sweep's ``plan.json`` (the same scenario, ``--set``
assignments, seed and varied values, hence the same run) into ``<sweep>/sample-<k>/``,
a run folder like any other (``result.npz``, ``summary.json``, figures, ``replay.html``).
``scara-pin replay SWEEP_DIR --sample K`` does it and writes the replay.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from scara_pin.errors import ScaraPinError

from ..runner import run_scenario
from ..scenario import load_scenario
from .plan import toml_value

__all__ = ["is_sweep_folder", "rerun_sample", "sample_assignments"]


def is_sweep_folder(folder: Path) -> bool:
    """Whether ``folder`` holds a sweep (its ``plan.json``) rather than a run.

    Parameters
    ----------
    folder : pathlib.Path

    Returns
    -------
    bool
    """
    return (folder / "plan.json").is_file() and not (folder / "result.npz").exists()


def _plan(folder: Path) -> dict[str, Any]:
    try:
        plan = json.loads((folder / "plan.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ScaraPinError(f"'{folder / 'plan.json'}' cannot be read as a sweep plan: "
                            f"{exc}") from None
    samples = plan.get("samples") if isinstance(plan, dict) else None
    if not (isinstance(plan, dict) and isinstance(plan.get("scenario"), str)
            and isinstance(samples, list)):
        raise ScaraPinError(f"'{folder / 'plan.json'}' is not a sweep plan written by "
                            "scara-pin sweep (expected 'scenario', 'sets' and 'samples')")
    return plan


def sample_assignments(plan: dict[str, Any], k: int) -> list[str]:
    """The ``--set`` assignments that make sample ``k`` of a plan (as its worker ran it).

    Parameters
    ----------
    plan : dict
        A sweep's ``plan.json``.
    k : int
        The sample's index.

    Returns
    -------
    list of str

    Raises
    ------
    ScaraPinError
        No sample ``k`` in the plan.
    """
    samples = plan["samples"]
    found = [s for s in samples if isinstance(s, dict) and s.get("index") == k]
    if isinstance(k, bool) or not found:
        raise ScaraPinError(f"the sweep has no sample {k!r}; samples are 0 to "
                            f"{len(samples) - 1}")
    sample = found[0]
    values = sample.get("values") or {}
    return [*plan.get("sets", []), f"seed={sample['seed']}",
            *(f"{key}={toml_value(v)}" for key, v in values.items())]


def rerun_sample(folder: str | Path, k: int, *, replay: bool = True,
                 progress: bool | None = None) -> Path:
    """Run sample ``k`` of the sweep in ``folder`` again, as the run folder
    ``folder/sample-<k>`` (kept: a second call returns it without running).

    Parameters
    ----------
    folder : path
        A sweep folder (its ``plan.json``).
    k : int
        The sample's index (the ``index`` column of ``table.csv``).
    replay : bool, optional
        Write the run folder's ``replay.html`` too.
    progress : bool, optional
        Progress bar.

    Returns
    -------
    pathlib.Path
        The run folder.

    Raises
    ------
    ScaraPinError
        ``folder`` holds no sweep plan, or no sample ``k``; or the sample's run fails.
    """
    folder = Path(folder)
    if not (folder / "plan.json").is_file():
        raise ScaraPinError(f"'{folder}' holds no plan.json; expected a sweep folder")
    plan = _plan(folder)
    assigns = sample_assignments(plan, k)
    out = folder / f"sample-{k}"
    if (out / "result.npz").is_file():
        return out
    scenario, path = load_scenario(plan["scenario"], assigns)
    return run_scenario(scenario, path.parent, out=out, replay=replay,
                        progress=progress).folder
