"""What a figure's title says of a run (:func:`run_caption`) and the titles of metrics
(:func:`metric_title`), with units by joint kind."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from scara_pin.errors import ScaraPinError
from scara_pin.results import RunMetadata

from .figure_data import KIND_ALIASES, UNITS

__all__ = ["format_seconds", "metric_title", "run_caption"]

def format_seconds(value: float) -> str:
    """A duration with a readable unit: ``0.001`` -> ``"1 ms"``, ``2e-05`` -> ``"20 µs"``.

    Parameters
    ----------
    value : float
        Seconds.

    Returns
    -------
    str
        Six significant digits at most, in s (>= 1 s), ms (>= 0.1 ms) or µs.
    """
    x = float(value)
    size = abs(x)
    if size >= 1.0 or size == 0.0 or not math.isfinite(x):
        return f"{x:.6g} s"
    if size >= 1e-4:
        return f"{x * 1e3:.6g} ms"
    return f"{x * 1e6:.6g} µs"


def _laws_of(metadata: RunMetadata, joints: Sequence[str] | None) -> list[Mapping[str, Any]]:
    laws = [law for law in metadata.controller if isinstance(law, Mapping)]
    if joints is None:
        return laws
    wanted = set(joints)
    return [law for law in laws if wanted & {str(j) for j in law.get("joints") or ()}]


def _unique(values: Sequence[Any]) -> list[str]:
    out: list[str] = []
    for v in values:
        if v is not None and str(v) not in out:
            out.append(str(v))
    return out


def _caption_values(metadata: RunMetadata, joints: Sequence[str] | None) -> dict[str, str]:
    """What :func:`run_caption` says of one run, by field; fields the metadata lacks are absent."""
    laws = _laws_of(metadata, joints)
    out: dict[str, str] = {}
    disc = _unique([metadata.discretization] if metadata.discretization
                   else [law.get("discretization") for law in laws])
    if disc:
        out["discretization"] = ", ".join(disc)
    switching = _unique([law.get("switching") for law in laws])
    if len(switching) == 1:
        out["switching"] = switching[0]
    elif switching:
        out["switching"] = ", ".join(
            f"{law['switching']} ({', '.join(str(j) for j in law.get('joints') or ())})"
            for law in laws if law.get("switching")
        )
    if metadata.dt is not None:
        out["dt"] = format_seconds(metadata.dt)
    if metadata.control_period is not None:
        out["control period"] = format_seconds(metadata.control_period)
    return out


def run_caption(
    metadata: RunMetadata, *others: RunMetadata, joints: Sequence[str] | None = None
) -> str:
    """How a run was made, in one line: discretisation, switching, dt and control period.

    Only what ``metadata`` records is said: a field it lacks is left out (nothing is
    guessed).  The discretisation is ``metadata.discretization`` (else that of the control
    laws), the switching that of the laws in ``metadata.controller`` (those acting on
    ``joints`` when given).  With ``others``, runs that agree on a field have it said once,
    and runs that differ have their values joined by "vs" (``"unknown"`` for a run that
    lacks it), e.g. ``"implicit vs explicit, unit_vector switching, dt = 1 ms,
    control period = 1 ms"``.

    Parameters
    ----------
    metadata : RunMetadata
        The run's metadata.
    *others : RunMetadata
        Runs compared with it.
    joints : sequence of str, optional
        Only the control laws acting on these joints tell the switching.

    Returns
    -------
    str
        The caption; empty when the metadata records none of the fields.

    Raises
    ------
    ScaraPinError
        If ``metadata`` or one of ``others`` is not a :class:`RunMetadata`.
    """
    runs = (metadata, *others)
    for i, m in enumerate(runs):
        if not isinstance(m, RunMetadata):
            role = "metadata" if i == 0 else f"others[{i - 1}]"
            raise ScaraPinError(f"{role} is a {type(m).__name__}; expected a RunMetadata")
    values = [_caption_values(m, joints) for m in runs]
    parts = []
    for key in ("discretization", "switching", "dt", "control period"):
        got = [v.get(key) for v in values]
        if all(g is None for g in got):
            continue
        text = got[0] if len(set(got)) == 1 else " vs ".join(g or "unknown" for g in got)
        if key == "switching":
            parts.append(f"{text} switching" if "(" not in text else f"switching {text}")
        elif key == "discretization":
            parts.append(str(text))
        else:
            parts.append(f"{key} = {text}")
    return ", ".join(parts)


_METRICS: dict[str, tuple[str, str | int | None]] = {
    # key: (title, unit); an int is the column of UNITS for the joint's kind, "/s" added
    # for the rate of the control input (column 3)
    "tracking_rmse": ("tracking RMSE", 0),
    "steady_max_abs_error": ("steady max |e|", 0),
    "sampling_band": ("sampling band", 1),
    "control_total_variation_per_s": ("control total variation", 3),
    "steady_control_total_variation_per_s": ("steady control total variation", 3),
    "reaching_time": ("reaching time", "s"),
    "reaching_time_bound": ("reaching-time bound", "s"),
    "first_contact_time": ("first contact", "s"),
    "peak_contact_force": ("peak contact force", "N"),
    "final_force": ("final force", "N"),
    "force_settling_time": ("force settling time (2 %)", "s"),
    "steady_max_force_error": ("steady max |f − f_d|", "N"),
    "contact_losses": ("contact losses", None),
    "wall_time_s": ("wall time", "s"),
    "dt": ("dt", "s"),
    "control_period": ("control period", "s"),
    "duration": ("duration", "s"),
    "steps": ("steps", None),
    "seed": ("seed", None),
}


def metric_title(key: str, joint_kinds: Mapping[str, str] | None = None) -> str:
    """A readable title with units for a metric key of ``summary.json`` or a sweep table.

    ``"steady_max_abs_error.q3"`` -> ``"steady max |e| q3 [rad]"``,
    ``"control_total_variation_per_s.d1"`` with ``{"d1": "prismatic"}`` ->
    ``"control total variation d1 [N/s]"``, ``"final_force"`` -> ``"final force [N]"``,
    ``"vary.plant.mass"`` -> ``"plant.mass (varied)"``, ``"holds.x"`` -> ``"x holds"``.
    A key it does not know keeps its words (underscores as spaces) and gets no unit.

    Parameters
    ----------
    key : str
        A metric name, with ``.<joint>`` for per-joint metrics (the sweep's column names).
    joint_kinds : mapping of str to str, optional
        Joint name -> ``"revolute"`` or ``"prismatic"`` (``result.metadata.joint_kinds``);
        a joint it does not name is revolute, as in :func:`write_figures`.

    Returns
    -------
    str

    Raises
    ------
    ScaraPinError
        If ``key`` is not a string or a joint kind is unknown.
    """
    if not isinstance(key, str):
        raise ScaraPinError(f"metric key {key!r} is a {type(key).__name__}; expected a str")
    if key.startswith("vary."):
        return f"{key[len('vary.'):]} (varied)"
    if key.startswith("holds."):
        return f"{key[len('holds.'):]} holds"
    base, _, joint = key.partition(".")
    if base not in _METRICS:
        return " ".join([base.replace("_", " "), joint]).strip()
    title, unit = _METRICS[base]
    if isinstance(unit, int):
        raw = (joint_kinds or {}).get(joint, "revolute")
        kind = KIND_ALIASES.get(str(raw).lower())
        if kind is None:
            raise ScaraPinError(
                f"joint_kinds[{joint!r}] is {raw!r}; expected 'revolute' or 'prismatic'"
            )
        unit = UNITS[kind][2] + "/s" if unit == 3 else UNITS[kind][unit]
    text = f"{title} {joint}" if joint else title
    return f"{text} [{unit}]" if unit else text
