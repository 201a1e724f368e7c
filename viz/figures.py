"""Matplotlib figures of a finished run, in the layout of the paper's Figures 3–7.

Each joint that is controlled (it has a desired trajectory ``q_des`` or a sliding variable
``s`` in the controller logs) gets one figure of five stacked panels sharing the time axis:

(a) tracking, ``q`` against ``q_des``;
(b) position error ``e = q - q_des``;
(c) ``|e|`` on a logarithmic axis, where steady errors of 1e-5 to 1e-3 rad can be read;
(d) sliding variable ``s``;
(e) control input ``tau``.

The y-range of (d) and (e) is taken from the data after the first 10 % of the run
(:data:`TRANSIENT_FRACTION`), so that the reaching transient does not flatten what
follows; when the transient goes beyond that range the panel says so in a note.

A run with unilateral contacts also gets a force figure (the paper's Figure 7): the contact
force against the desired force, and ``|f - f_des|`` on a logarithmic axis.  A contact is
a spring on a joint (``{"joint", "k", "d0"}`` in ``metadata.contacts``) or a point of a
robot frame against a plane (``{"frame", "offset", "plane_point", "normal", ...}``), whose
force is the normal force; each is named after its joint or frame.

A run of a task-space law (logs ``x``, the world position of its contact point, and
``x_des``, the desired one) also gets a path figure (:func:`path_figure`): (a) the path of
the point in the plane of the first frame contact against the desired path, in the plane's
coordinates (:attr:`scara_pin.model.frames.ContactPlane.tangents`), and (b) the path error, the
tangential part ``|(I - n n^T)(x - x_des)|``, on a logarithmic axis.

A second result can be compared with the first, e.g. the explicit and the implicit
discretisation of the same controller: it is overlaid on (a)–(c) and on the force figure
-- the run whose control input (in the force figure: contact force) varies more per
second, the chattering one, drawn underneath and translucent, the smoother one on top --
and (d) and (e) are drawn side by side, one column per run, each on its own y-range,
since the two may differ by orders of magnitude.

Every figure's title says how the run was made (:func:`run_caption`: discretisation,
switching, plant step and control period, from ``result.metadata``).

The module only reads :class:`scara_pin.results.SimResult`; it never simulates.  Figures
are plain :class:`matplotlib.figure.Figure` objects drawn by the Agg canvas, so no pyplot
state and no display are involved, and every PNG is written atomically.
"""

from __future__ import annotations

import io
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from scara_pin.errors import MetadataError, ModelError, ScaraPinError
from scara_pin.io import atomic_write_bytes
from scara_pin.model.frames import ContactPlane
from scara_pin.results import RunMetadata, SimResult

__all__ = [
    "FORCE_KEY",
    "PATH_KEY",
    "TRANSIENT_FRACTION",
    "PathData",
    "force_figure",
    "format_seconds",
    "joint_figure",
    "metric_title",
    "path_data",
    "path_figure",
    "run_caption",
    "summary_table",
    "write_figures",
]

FORCE_KEY = "force"
"""Key of the force figure in the ``names`` mapping of :func:`write_figures`."""

PATH_KEY = "path"
"""Key of the path figure in the ``names`` mapping of :func:`write_figures`."""

#: Fraction of the run, from its start, that the y-range of the s and tau panels ignores.
TRANSIENT_FRACTION = 0.1

_JOINT_FIGSIZE = (7.0, 11.0)
_UNITS = {
    # kind: (position, sliding variable, control input)
    "revolute": ("rad", "rad/s", "N·m"),
    "prismatic": ("m", "m/s", "N"),
}
_KIND_ALIASES = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}
_DESIRED_STYLE = {"color": "black", "linestyle": "--", "linewidth": 1.1, "zorder": 4}
_RUN_COLORS = ("tab:blue", "tab:orange")
# drawing style of a run: alone / on top (the smoother run) / underneath (the rougher one)
_ALONE = {"linewidth": 1.3, "alpha": 1.0, "zorder": 3}
_ON_TOP = {"linewidth": 1.3, "alpha": 1.0, "zorder": 3}
_UNDERNEATH = {"linewidth": 1.0, "alpha": 0.55, "zorder": 2}
_NOTE_STYLE = {"fontsize": 7, "color": "0.25", "style": "italic"}
# Long chattering signals can overflow Agg's path rasteriser; chunking avoids it.
_RC = {"agg.path.chunksize": 20_000}


# ---------------------------------------------------------------------------- validation
@dataclass(frozen=True)
class _Run:
    """A result's arrays, checked and in the shapes the figures use."""

    label: str
    t: np.ndarray  # (N,)
    q: np.ndarray  # (N, nv): result.joint_positions()
    tau: np.ndarray  # (N, nv)
    contact_force: np.ndarray  # (N, nc)
    q_des: np.ndarray | None  # (N, nv)
    s: np.ndarray | None  # (N, nv)
    f_des: np.ndarray | None  # (N, nc)
    x: np.ndarray | None  # (N, 3): logs["x"], world position of a task-space law's point
    x_des: np.ndarray | None  # (N, 3): logs["x_des"]
    joint_names: tuple[str, ...]
    kinds: dict[str, str]
    success: bool
    metadata: RunMetadata
    color: str = _RUN_COLORS[0]

    def column(self, name: str) -> int | None:
        """Column of joint ``name``, or None if the run has no such joint."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            return None


def _shape_error(role: str, name: str, shape: tuple[int, ...], expected: str) -> ScaraPinError:
    return ScaraPinError(f"{role}.{name} has shape {shape}; expected {expected}")


def _as_matrix(
    role: str, name: str, arr: Any, n_rows: int, n_cols: int | None, cols_text: str
) -> np.ndarray:
    """``arr`` as a float (n_rows, n_cols) array; a 1-D array counts as one column."""
    a = np.asarray(arr, dtype=float)
    if a.ndim == 1 and n_cols in (None, 1):
        a = a.reshape(-1, 1)
    want_cols = "" if n_cols is None else f" = ({n_rows}, {n_cols})"
    expected = f"(N, {cols_text}){want_cols} with N = len(t)"
    if a.ndim != 2 or a.shape[0] != n_rows or (n_cols is not None and a.shape[1] != n_cols):
        raise _shape_error(role, name, a.shape, expected)
    return a


def _log(role: str, result: SimResult, name: str, n: int, cols: int, text: str):
    """A controller log as a matrix, or None when absent or entirely NaN."""
    if name not in result.logs:
        return None
    a = _as_matrix(role, f"logs[{name!r}]", result.logs[name], n, cols, text)
    return None if a.size == 0 or bool(np.all(np.isnan(a))) else a


def _joint_kinds(role: str, raw: Mapping[str, Any], names: tuple[str, ...]) -> dict:
    if not isinstance(raw, Mapping):
        raise ScaraPinError(
            f"{role}.metadata['joint_kinds'] is a {type(raw).__name__}; expected a dict "
            "of joint name -> 'revolute' or 'prismatic'"
        )
    kinds = {}
    for name in names:
        kind = str(raw.get(name, "revolute")).lower()
        if kind not in _KIND_ALIASES:
            raise ScaraPinError(
                f"{role}.metadata['joint_kinds'][{name!r}] is {raw.get(name)!r}; "
                "expected 'revolute' or 'prismatic'"
            )
        kinds[name] = _KIND_ALIASES[kind]
    return kinds


def _check(result: SimResult, role: str, default_label: str) -> _Run:
    """Check the shapes of everything the figures read and gather it in a :class:`_Run`."""
    if not isinstance(result, SimResult):
        raise ScaraPinError(f"{role} is a {type(result).__name__}; expected a SimResult")
    t = np.asarray(result.t, dtype=float)
    if t.ndim != 1:
        raise _shape_error(role, "t", t.shape, "(N,)")
    n = t.shape[0]
    if n == 0:
        raise ScaraPinError(f"{role} has no samples (len(t) == 0); nothing to plot")
    tau = np.asarray(result.tau, dtype=float)
    names = tuple(str(x) for x in result.joint_names)
    if not names:  # unnamed joints: number them after the control input's columns
        n_cols = tau.shape[1] if tau.ndim == 2 else 1
        names = tuple(f"joint{i + 1}" for i in range(n_cols))
    if len(set(names)) != len(names):
        raise ScaraPinError(f"{role}.joint_names {list(names)} has duplicates")
    nv = len(names)
    nv_text = f"nv = {nv} joints"
    meta = result.metadata
    kinds = _joint_kinds(role, meta.joint_kinds, names)
    try:  # one position a joint: continuous joints' (cos, sin) as unwrapped angles
        positions = result.joint_positions()
    except MetadataError as exc:
        raise MetadataError(f"{role}.joint_positions(): {exc}") from None
    q = _as_matrix(role, "q", positions, n, nv, nv_text)
    tau = _as_matrix(role, "tau", tau, n, nv, nv_text)
    for name in ("v", "friction", "disturbance"):  # not plotted, but must fit the time axis
        other = np.asarray(getattr(result, name))
        if other.ndim == 0 or other.shape[0] != n:
            raise _shape_error(role, name, other.shape, f"({n}, ...) (N = len(t) rows)")
    cf = _as_matrix(role, "contact_force", result.contact_force, n, None, "nc")
    nc = cf.shape[1]
    f_des = _log(role, result, "f_des", n, nc, f"nc = {nc} contacts") if nc else None
    return _Run(
        label=str(meta.discretization or default_label),
        t=t,
        q=q,
        tau=tau,
        contact_force=cf,
        q_des=_log(role, result, "q_des", n, nv, nv_text),
        s=_log(role, result, "s", n, nv, nv_text),
        f_des=f_des,
        x=_log(role, result, "x", n, 3, "3 coordinates"),
        x_des=_log(role, result, "x_des", n, 3, "3 coordinates"),
        joint_names=names,
        kinds=kinds,
        success=bool(result.success),
        metadata=meta,
    )


def _has_values(arr: np.ndarray | None, col: int) -> bool:
    return arr is not None and not bool(np.all(np.isnan(arr[:, col])))


def _default_file(name: str) -> str:
    return "joint_" + re.sub(r"[^A-Za-z0-9_.-]+", "_", name) + ".png"


# ---------------------------------------------------------------------------- captions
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
    # key: (title, unit); an int is the column of _UNITS for the joint's kind, "/s" added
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
        kind = _KIND_ALIASES.get(str(raw).lower())
        if kind is None:
            raise ScaraPinError(
                f"joint_kinds[{joint!r}] is {raw!r}; expected 'revolute' or 'prismatic'"
            )
        unit = _UNITS[kind][2] + "/s" if unit == 3 else _UNITS[kind][unit]
    text = f"{title} {joint}" if joint else title
    return f"{text} [{unit}]" if unit else text


# ---------------------------------------------------------------------------- drawing
def _new_figure(figsize: tuple[float, float], dpi: int) -> Figure:
    # constrained layout gives each row the room its own labels need (the narrow
    # side-by-side panels, the suptitle's caption line)
    fig = Figure(figsize=figsize, dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _png_bytes(fig: Figure, dpi: int) -> bytes:
    buf = io.BytesIO()
    with matplotlib.rc_context(_RC):
        fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def _note(ax: Axes, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center",
            color="0.4", fontsize=10, style="italic")
    ax.set_yticks([])


def _finish(ax: Axes, *, zero_line: bool = False) -> None:
    ax.grid(True, linewidth=0.5, alpha=0.6)
    if zero_line:
        ax.axhline(0.0, color="0.5", linewidth=0.6, zorder=0)
    if len(ax.get_lines()) - int(zero_line) > 1:
        ax.legend(loc="best", fontsize=8, framealpha=0.85)


def _zero_panel(ax: Axes, ylabel: str, title: str, has_data: bool, missing: str) -> None:
    """Label a panel whose quantity should go to zero, or say why it is empty."""
    ax.set_ylabel(ylabel)
    ax.set_title(title, loc="left", fontsize=9)
    if not has_data:
        _note(ax, missing)
    _finish(ax, zero_line=has_data)


def _curve_label(quantity: str, run: _Run, overlay: bool) -> str:
    return f"{quantity} ({run.label})" if overlay else quantity


def _variation_per_s(t: np.ndarray, y: np.ndarray) -> float:
    """Total variation of ``y`` per second (NaN samples ignored)."""
    span = float(t[-1] - t[0]) if t.shape[0] > 1 else 0.0
    tv = float(np.nansum(np.abs(np.diff(y))))
    return tv / span if span > 0.0 else tv


def _styles(variations: Sequence[float]) -> list[dict[str, Any]]:
    """Drawing styles of the runs: the one that varies more underneath, translucent."""
    if len(variations) == 1:
        return [_ALONE]
    rough = 0 if variations[0] > variations[1] else 1  # ties: the compared run underneath
    return [_UNDERNEATH if i == rough else _ON_TOP for i in range(len(variations))]


def _title(ax: Axes, text: str) -> None:
    ax.set_title(text, loc="left", fontsize=9)


def _steady_range(
    ax: Axes, series: Sequence[tuple[np.ndarray, np.ndarray]], t_cut: float, unit: str
) -> None:
    """Range ``ax`` on the samples at ``t >= t_cut``; shade and note a clipped transient.

    The range is that of the samples after ``t_cut``, padded by 8 % (and a quarter more
    above, for the note); nothing changes (the axes autoscale) when the earlier samples
    fit in the padded range too.
    """
    steady = [y[(t >= t_cut) & np.isfinite(y)] for t, y in series]
    every = [y[np.isfinite(y)] for _, y in series]
    if not any(a.size for a in steady):
        return
    after, full = np.concatenate(steady), np.concatenate(every)
    lo, hi = float(after.min()), float(after.max())
    span = hi - lo
    if span <= 1e-12 * max(1.0, abs(lo), abs(hi)):  # flat after the transient
        span = max(abs(hi), abs(lo), 1e-12)
    lo, hi = lo - 0.08 * span, hi + 0.08 * span
    f_lo, f_hi = float(full.min()), float(full.max())
    if f_lo >= lo and f_hi <= hi:
        return
    beyond = f_hi if f_hi - hi >= lo - f_lo else f_lo
    t_start = min(float(t[0]) for t, _ in series)
    ax.axvspan(t_start, t_cut, color="0.9", zorder=0, linewidth=0)
    ax.set_ylim(lo, hi + 0.25 * (hi - lo))  # room for the note above the curve
    ax.text(0.98, 0.95, f"t < {t_cut:.3g} s clipped (reaches {beyond:.3g} {unit})",
            transform=ax.transAxes, ha="right", va="top", zorder=10,
            bbox={"facecolor": "white", "edgecolor": "0.75", "alpha": 0.85, "pad": 1.5},
            **_NOTE_STYLE)


def _log_panel(
    ax: Axes, curves: Sequence[tuple[np.ndarray, np.ndarray, _Run, dict[str, Any], str]],
    t_cut: float, ylabel: str, title: str, missing: str,
) -> None:
    """``|y|`` of each curve on a logarithmic axis (zeros left out), or a note."""
    ax.set_ylabel(ylabel)
    _title(ax, title)
    floors = []
    for t, y, run, style, label in curves:
        mag = np.abs(y)
        mag = np.where(mag > 0.0, mag, np.nan)
        if not np.any(np.isfinite(mag)):
            continue
        ax.plot(t, mag, color=run.color, label=label, **style)
        later = mag[(t >= t_cut) & np.isfinite(mag)]
        if later.size:
            floors.append(float(np.quantile(later, 0.01)) / 2.0)
    if not ax.get_lines():
        _note(ax, missing)
        _finish(ax)
        return
    ax.set_yscale("log")
    if floors:  # zero crossings dive to any depth: keep the bottom near the steady level
        ax.set_ylim(bottom=min(floors))
    _finish(ax)


def _hide_x_labels(*axes: Axes) -> None:
    for ax in axes:
        ax.tick_params(labelbottom=False)


def _figure_title(
    fig: Figure, title: str, runs: Sequence[_Run], joints: Sequence[str] | None
) -> None:
    if not runs[0].success:
        title += " (run stopped early)"
    caption = run_caption(*(r.metadata for r in runs), joints=joints)
    if caption:
        title += "\n" + caption
    fig.suptitle(title, fontsize=11)


def _joint_figure(name: str, runs: list[_Run], dpi: int) -> Figure:
    """The five-panel figure of joint ``name`` (Figures 3–6 of the paper, and |e|)."""
    main = runs[0]
    kind = main.kinds[name]
    pos_unit, s_unit, tau_unit = _UNITS[kind]
    overlay = len(runs) > 1
    fig = _new_figure(_JOINT_FIGSIZE, dpi)
    grid = fig.add_gridspec(5, len(runs))
    ax_q = fig.add_subplot(grid[0, :])
    ax_e = fig.add_subplot(grid[1, :], sharex=ax_q)
    ax_log = fig.add_subplot(grid[2, :], sharex=ax_q)
    # one column per run: (d) and (e) share their time axis by column only, so that the
    # narrow panels can have fewer ticks
    s_axes = [fig.add_subplot(grid[3, i]) for i in range(len(runs))]
    u_axes = [fig.add_subplot(grid[4, i], sharex=s_axes[i]) for i in range(len(runs))]
    _hide_x_labels(ax_q, ax_e, ax_log, *s_axes)
    if overlay:
        ax_log.set_xlabel("t [s]")
        ax_log.tick_params(labelbottom=True)
        for ax in u_axes:
            ax.xaxis.set_major_locator(MaxNLocator(nbins=5))

    t0 = min(float(r.t[0]) for r in runs)
    t1 = max(float(r.t[-1]) for r in runs)
    t_cut = t0 + TRANSIENT_FRACTION * (t1 - t0)
    cols = [run.column(name) for run in runs]
    styles = _styles([
        -math.inf if j is None else _variation_per_s(run.t, run.tau[:, j])
        for run, j in zip(runs, cols, strict=True)
    ])

    any_error = False
    errors = []
    for run, j, style in zip(runs, cols, styles, strict=True):
        if j is None:
            continue
        ax_q.plot(run.t, run.q[:, j], color=run.color,
                  label=_curve_label(name, run, overlay), **style)
        if _has_values(run.q_des, j):
            e = run.q[:, j] - run.q_des[:, j]
            ax_e.plot(run.t, e, color=run.color, label=_curve_label("e", run, overlay),
                      **style)
            errors.append((run.t, e, run, style, _curve_label("|e|", run, overlay)))
            any_error = True

    # The desired trajectory: the main run's, or the overlaid run's if the main has none.
    for run, j in zip(runs, cols, strict=True):
        if j is not None and _has_values(run.q_des, j):
            ax_q.plot(run.t, run.q_des[:, j], label=f"{name} desired", **_DESIRED_STYLE)
            break

    ax_q.set_ylabel(f"{name} [{pos_unit}]")
    _title(ax_q, "(a) tracking")
    _finish(ax_q)
    _zero_panel(ax_e, f"e [{pos_unit}]", "(b) position error e = q − q_des", any_error,
                "no desired trajectory")
    _log_panel(ax_log, errors, t_cut, f"|e| [{pos_unit}]", "(c) |e|, logarithmic",
               "no desired trajectory")

    for i, (run, j) in enumerate(zip(runs, cols, strict=True)):
        which = f", {run.label}" if overlay else ""
        ax_s, ax_u = s_axes[i], u_axes[i]
        has_s = j is not None and _has_values(run.s, j)
        if has_s:
            ax_s.plot(run.t, run.s[:, j], color=run.color, **_ALONE)
            _steady_range(ax_s, [(run.t, run.s[:, j])], t_cut, s_unit)
        _zero_panel(ax_s, f"s [{s_unit}]" if i == 0 else "", f"(d) sliding surface{which}",
                    has_s, "no sliding variable" if j is not None else f"no joint {name}")
        if j is not None:
            ax_u.plot(run.t, run.tau[:, j], color=run.color, **_ALONE)
            _steady_range(ax_u, [(run.t, run.tau[:, j])], t_cut, tau_unit)
        else:
            _note(ax_u, f"no joint {name}")
        ax_u.set_ylabel(f"τ [{tau_unit}]" if i == 0 else "")
        _title(ax_u, f"(e) control input{which}")
        ax_u.set_xlabel("t [s]")
        _finish(ax_u)

    if t1 > t0:
        for ax in (ax_q, *s_axes):
            ax.set_xlim(t0, t1)
    word = "Rotational" if kind == "revolute" else "Translational"
    _figure_title(fig, f"{word} joint {name}", runs, [name])
    return fig


def _force_figure(runs: list[_Run], dpi: int) -> Figure:
    """Contact force against the desired force (Figure 7 of the paper) and its error on a
    logarithmic axis, two panels a contact."""
    main = runs[0]
    nc = main.contact_force.shape[1]
    contact_names = _contact_names(main.metadata, nc)
    frame_contact = _frame_contacts(main.metadata, nc)
    overlay = len(runs) > 1
    fig = _new_figure((7.0, 1.2 + 4.6 * nc), dpi)
    axes = fig.subplots(2 * nc, 1, sharex=True, squeeze=False)[:, 0]
    t0, t1 = float(main.t[0]), float(main.t[-1])
    t_cut = t0 + TRANSIENT_FRACTION * (t1 - t0)
    for c in range(nc):
        ax, ax_log = axes[2 * c], axes[2 * c + 1]
        present = [run for run in runs if c < run.contact_force.shape[1]]
        styles = _styles([_variation_per_s(r.t, r.contact_force[:, c]) for r in present])
        errors = []
        quantity = "normal force" if frame_contact[c] else "contact force"
        for run, style in zip(present, styles, strict=True):
            ax.plot(run.t, run.contact_force[:, c], color=run.color,
                    label=_curve_label(quantity, run, overlay), **style)
            if _has_values(run.f_des, c):
                errors.append((run.t, run.contact_force[:, c] - run.f_des[:, c], run, style,
                               _curve_label("|f − f_des|", run, overlay)))
        for run in present:
            if _has_values(run.f_des, c):
                ax.plot(run.t, run.f_des[:, c], label="desired force", **_DESIRED_STYLE)
                break
        where = f", {contact_names[c]}" if nc > 1 or frame_contact[c] else ""
        ax.set_ylabel("f [N]")
        _title(ax, f"({chr(ord('a') + 2 * c)}) {quantity}{where}")
        _finish(ax)
        _log_panel(ax_log, errors, t_cut, "|f − f_des| [N]",
                   f"({chr(ord('a') + 2 * c + 1)}) force error, logarithmic{where}",
                   "no desired force")
    axes[-1].set_xlabel("t [s]")
    if t1 > t0:
        axes[-1].set_xlim(t0, t1)
    joints = [str(c["joint"]) for c in main.metadata.contacts
              if isinstance(c, Mapping) and "joint" in c]
    if nc == 1 and frame_contact[0]:
        title = f"Normal force of the {contact_names[0]}"
    else:
        title = "Contact force of the end effector" if nc == 1 else "Contact forces"
    # the caption tells the laws of the contact joints; a frame contact's law acts on all
    _figure_title(fig, title, runs, None if any(frame_contact) else joints or None)
    return fig


@dataclass(frozen=True)
class PathData:
    """What the path figure plots of one run (:func:`path_data`).

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times [s].
    plane : scara_pin.model.frames.ContactPlane
        The plane of the in-plane coordinates: that of the first frame contact, else the
        best-fit plane of the desired path.
    plane_name : str
        What the plane is, e.g. ``"plane of the contact on tool0"``.
    frame : str or None
        The frame of the first frame contact (None without one).
    actual : numpy.ndarray, shape (N, 2)
        ``plane.in_plane(logs["x"])``: the point's path in the plane's coordinates
        ``(t1, t2)`` [m] (NaN where the law did not write).
    desired : numpy.ndarray, shape (N, 2)
        ``plane.in_plane(logs["x_des"])`` [m].
    error : numpy.ndarray, shape (N,)
        The path error [m]: with a frame contact its tangential part
        ``|(I - n n^T)(x - x_des)|``, else the whole ``|x - x_des|``.
    tangential : bool
        Whether ``error`` is the tangential part (there is a frame contact).
    """

    t: np.ndarray
    plane: ContactPlane
    plane_name: str
    frame: str | None
    actual: np.ndarray
    desired: np.ndarray
    error: np.ndarray
    tangential: bool


def _first_frame_contact(role: str, metadata: RunMetadata) -> tuple[ContactPlane, str] | None:
    """The plane and frame of the first frame contact of the metadata, if any."""
    for i, c in enumerate(metadata.contacts):
        if not (isinstance(c, Mapping) and "frame" in c and "joint" not in c):
            continue
        try:
            plane = ContactPlane(c.get("plane_point"), c.get("normal"))
        except ModelError as exc:
            raise ScaraPinError(f"{role}.metadata.contacts[{i}]: {exc}") from None
        return plane, str(c["frame"])
    return None


def _fitted_plane(role: str, points: np.ndarray) -> ContactPlane:
    """The least-squares plane of the finite rows of ``points`` (N, 3)."""
    finite = points[np.all(np.isfinite(points), axis=1)]
    if finite.shape[0] == 0:
        raise ScaraPinError(f"{role}.logs['x_des'] has no finite row; there is no path to plot")
    centre = finite.mean(axis=0)
    normal = np.linalg.svd(finite - centre)[2][-1] if finite.shape[0] > 1 else np.eye(3)[2]
    if normal @ np.array([0.0, 0.0, 1.0]) < 0.0:  # the same plane, seen from above
        normal = -normal
    return ContactPlane(centre, normal)


def _path_error(x: np.ndarray, x_des: np.ndarray, normal: np.ndarray | None) -> np.ndarray:
    e = x - x_des
    if normal is not None:
        e = e - np.outer(e @ normal, normal)
    return np.linalg.norm(e, axis=1)


def _path_plane(run: _Run, role: str) -> tuple[ContactPlane, str, str | None, bool]:
    found = _first_frame_contact(role, run.metadata)
    if found is not None:
        plane, frame = found
        return plane, f"plane of the contact on {frame}", frame, True
    assert run.x_des is not None
    return _fitted_plane(role, run.x_des), "best-fit plane of the desired path", None, False


def _run_path(run: _Run, plane: ContactPlane, tangential: bool) -> tuple[np.ndarray, ...]:
    """In-plane actual and desired paths and the path error of a run with x and x_des."""
    assert run.x is not None and run.x_des is not None
    return (plane.in_plane(run.x), plane.in_plane(run.x_des),
            _path_error(run.x, run.x_des, plane.normal if tangential else None))


def _tau_variation(run: _Run) -> float:
    return float(sum(_variation_per_s(run.t, run.tau[:, j]) for j in range(run.tau.shape[1])))


def _has_path(run: _Run) -> bool:
    return run.x is not None and run.x_des is not None


def _path_figure(runs: list[_Run], dpi: int) -> Figure:
    """The path of the task-space point in the plane against the desired path, and the
    path error on a logarithmic axis."""
    main = runs[0]
    plane, plane_name, frame, tangential = _path_plane(main, "result")
    overlay = len(runs) > 1
    fig = _new_figure((7.0, 9.5), dpi)
    grid = fig.add_gridspec(2, 1, height_ratios=[2.2, 1.0])
    ax_p, ax_e = fig.add_subplot(grid[0]), fig.add_subplot(grid[1])
    present = [run for run in runs if _has_path(run)]
    styles = _styles([_tau_variation(run) for run in present])
    errors = []
    for run, style in zip(present, styles, strict=True):
        actual, _, error = _run_path(run, plane, tangential)
        ax_p.plot(actual[:, 0], actual[:, 1], color=run.color,
                  label=_curve_label("contact point" if frame else "point", run, overlay),
                  **style)
        finite = np.flatnonzero(np.all(np.isfinite(actual), axis=1))
        if finite.size:  # where the point starts
            ax_p.plot(actual[finite[0], 0], actual[finite[0], 1], "o", color=run.color,
                      markersize=4, label="_start", zorder=5)
        errors.append((run.t, error, run, style, _curve_label("path error", run, overlay)))
    desired = plane.in_plane(main.x_des)
    ax_p.plot(desired[:, 0], desired[:, 1], label="desired path", **_DESIRED_STYLE)
    ax_p.set_aspect("equal", adjustable="datalim")
    ax_p.set_xlabel("t1 [m]")
    ax_p.set_ylabel("t2 [m]")
    _title(ax_p, f"(a) path in the {plane_name}")
    _finish(ax_p)

    t0 = min(float(r.t[0]) for r in runs)
    t1 = max(float(r.t[-1]) for r in runs)
    t_cut = t0 + TRANSIENT_FRACTION * (t1 - t0)
    what = "|(I − n nᵀ)(x − x_des)|" if tangential else "|x − x_des|"
    _log_panel(ax_e, errors, t_cut, "path error [m]",
               f"(b) path error {what}, logarithmic", "no desired path")
    ax_e.set_xlabel("t [s]")
    if t1 > t0:
        ax_e.set_xlim(t0, t1)
    title = f"Path of the contact point on {frame}" if frame else "Path of the task-space point"
    _figure_title(fig, title, runs, None)
    return fig


# ---------------------------------------------------------------------------- public API
def _runs(result: SimResult, compare: SimResult | None, dpi: Any) -> list[_Run]:
    """The checked runs of a figure: the result, and the compared run if any."""
    if not isinstance(dpi, int | np.integer) or isinstance(dpi, bool) or dpi <= 0:
        raise ScaraPinError(f"dpi is {dpi!r}; expected a positive integer")
    main = _check(result, "result", "run")
    if compare is None:
        return [main]
    other = _check(compare, "compare", "compare")
    if not set(other.joint_names) & set(main.joint_names):
        raise ScaraPinError(
            f"compare has joints {list(other.joint_names)}, none of the result's "
            f"{list(main.joint_names)}"
        )
    if other.label == main.label:
        other = replace(other, label=f"{other.label} (compare)")
    return [main, replace(other, color=_RUN_COLORS[1])]


def joint_figure(
    result: SimResult, joint: str, *, compare: SimResult | None = None, dpi: int = 100
) -> Figure:
    """The five-panel figure of one joint, as :func:`write_figures` draws it.

    Parameters
    ----------
    result : SimResult
        The run (see :func:`write_figures`).
    joint : str
        One of ``result.joint_names``.
    compare : SimResult, optional
        A second run, compared as in :func:`write_figures`.
    dpi : int, optional
        Resolution of the figure.

    Returns
    -------
    matplotlib.figure.Figure
        Drawn by the Agg canvas (no pyplot state); its axes carry the panel titles
        ``"(a) tracking"`` ... ``"(e) control input"``.

    Raises
    ------
    ScaraPinError
        As :func:`write_figures`, and if ``joint`` is not a joint of ``result``.
    """
    runs = _runs(result, compare, dpi)
    if joint not in runs[0].joint_names:
        raise ScaraPinError(
            f"joint {joint!r} is not a joint of the result; joints are "
            f"{list(runs[0].joint_names)}"
        )
    return _joint_figure(joint, runs, dpi)


def force_figure(
    result: SimResult, *, compare: SimResult | None = None, dpi: int = 100
) -> Figure:
    """The force figure (contact force and its error, per contact), as :func:`write_figures`.

    Parameters
    ----------
    result : SimResult
        A run with at least one contact (a column of ``contact_force``).
    compare : SimResult, optional
        A second run, overlaid.
    dpi : int, optional
        Resolution of the figure.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ScaraPinError
        As :func:`write_figures`, and if the result has no contact.
    """
    runs = _runs(result, compare, dpi)
    if runs[0].contact_force.shape[1] == 0:
        raise ScaraPinError(
            "the result has no contact (contact_force has 0 columns); it has no force figure"
        )
    return _force_figure(runs, dpi)


def path_data(result: SimResult) -> PathData:
    """The arrays the path figure plots (:func:`path_figure`), for checks and metrics.

    Parameters
    ----------
    result : SimResult
        A run with the logs ``"x"`` and ``"x_des"``, each (N, 3): the world position of a
        task-space law's point and its desired position.  The plane is that of the first
        frame contact of ``result.metadata.contacts``; without one, the best-fit plane of
        the desired path.

    Returns
    -------
    PathData

    Raises
    ------
    ScaraPinError
        As :func:`write_figures`, if a log is missing or entirely NaN, or if the frame
        contact's plane is malformed.
    """
    run = _check(result, "result", "run")
    if not _has_path(run):
        missing = [k for k, v in (("x", run.x), ("x_des", run.x_des)) if v is None]
        raise ScaraPinError(
            f"the result has no logs {missing} (or they are all NaN); the path figure needs "
            "logs['x'] and logs['x_des'], each (N, 3), from a task-space law"
        )
    plane, plane_name, frame, tangential = _path_plane(run, "result")
    actual, desired, error = _run_path(run, plane, tangential)
    return PathData(t=run.t, plane=plane, plane_name=plane_name, frame=frame, actual=actual,
                    desired=desired, error=error, tangential=tangential)


def path_figure(
    result: SimResult, *, compare: SimResult | None = None, dpi: int = 100
) -> Figure:
    """The path figure of a task-space law, as :func:`write_figures` draws it.

    (a) The path of the law's point (``logs["x"]``) in the plane of the first frame
    contact, against the desired path (``logs["x_des"]``), in the plane's coordinates
    ``(t1, t2)`` (:meth:`scara_pin.model.frames.ContactPlane.in_plane`) at equal scales; a dot
    marks where the point starts.  (b) The path error on a logarithmic axis: the
    tangential part ``|(I - n n^T)(x - x_des)|`` of the error (the normal direction is
    force-controlled).  Without a frame contact the plane is the best-fit plane of the
    desired path and the error the whole ``|x - x_des|``.  The arrays are those of
    :func:`path_data`.

    Parameters
    ----------
    result : SimResult
        A run with the logs ``"x"`` and ``"x_des"``, each (N, 3).
    compare : SimResult, optional
        A second run, overlaid (in the result's plane); the run whose control input
        varies more per second is drawn underneath and translucent.
    dpi : int, optional
        Resolution of the figure.

    Returns
    -------
    matplotlib.figure.Figure
        Its axes carry the titles ``"(a) path in the ..."`` and ``"(b) path error ..."``;
        the lines of (a) are labelled ``"contact point"`` (``"point"`` without a frame
        contact; ``"... (<run label>)"`` when overlaid) and ``"desired path"``.

    Raises
    ------
    ScaraPinError
        As :func:`path_data`, and as :func:`write_figures` for ``compare``.
    """
    runs = _runs(result, compare, dpi)
    if not _has_path(runs[0]):
        path_data(result)  # raises, naming the missing logs
    return _path_figure(runs, dpi)


def write_figures(
    result: SimResult,
    out_dir: str | os.PathLike[str],
    *,
    names: Mapping[str, str] | None = None,
    compare: SimResult | None = None,
    dpi: int = 100,
) -> list[Path]:
    """Write the paper-style figures of a finished run as PNG files.

    One figure per joint that has a desired trajectory (a column of ``logs["q_des"]`` that
    is not all NaN) or a sliding variable (likewise in ``logs["s"]``), with five stacked
    panels: (a) the joint position ``q`` (:meth:`SimResult.joint_positions
    <scara_pin.results.SimResult.joint_positions>`: a continuous joint's angle unwrapped)
    and ``q_des``, (b) ``e = q - q_des``, (c) ``|e|`` on a logarithmic
    axis, (d) ``s``, (e) ``tau``; (d) and (e) are ranged on the samples after the first
    :data:`TRANSIENT_FRACTION` of the run, with a note when the transient is clipped.  A
    result without either log (an uncontrolled run) gets a figure for every joint.  If the
    result has contacts (``contact_force`` with at least one column), a force figure shows
    the contact force against ``logs["f_des"]`` and ``|f - f_des|`` on a logarithmic axis
    (a frame contact's normal force, named after its frame).  If the logs have ``"x"`` and
    ``"x_des"`` (a task-space law), a path figure shows the path in the plane and the path
    error (:func:`path_figure`).  Panels whose data are missing say so instead of failing.
    Each title says how the run was made (:func:`run_caption`).

    Parameters
    ----------
    result : SimResult
        The run to plot (time-major arrays).  Units follow
        ``result.metadata.joint_kinds`` (joint name -> ``"revolute"``, ``"continuous"``
        or ``"prismatic"``; revolute by default): rad, rad/s, N·m or m, m/s, N.
    out_dir : path
        Folder of the PNG files; created if needed.
    names : mapping of str to str, optional
        File name per figure: the key is a joint name, ``"force"`` for the force figure
        or ``"path"`` for the path figure.  Defaults are ``joint_<name>.png``,
        ``force.png`` and ``path.png``.  Keys of figures that are not drawn are ignored.
    compare : SimResult, optional
        A second run (matched by joint name): overlaid on (a)–(c) and on the force
        figure, the run whose control input (in the force figure: contact force) varies
        more per second drawn underneath and translucent; (d) and (e) side by side, one
        column per run, each on its own y-range.  Legend labels are
        ``metadata.discretization`` of each run (defaults ``"run"`` and ``"compare"``).
    dpi : int, optional
        Resolution of the PNG files.

    Returns
    -------
    list of pathlib.Path
        The files written: the joint figures in joint order, then the force figure,
        then the path figure.

    Raises
    ------
    ScaraPinError
        If an array of ``result`` or ``compare`` does not have the shape its time axis and
        joints imply (the message names the array and the expected shape), if ``compare``
        shares no joint with ``result``, if a joint kind is unknown, or if ``names`` has a
        key that is neither a joint nor ``"force"`` nor ``"path"`` or maps two figures to
        one file.
    """
    runs = _runs(result, compare, dpi)
    main = runs[0]

    names = dict(names or {})
    unknown = sorted(set(names) - set(main.joint_names) - {FORCE_KEY, PATH_KEY})
    if unknown:
        raise ScaraPinError(
            f"names has keys {unknown} that are neither joints {list(main.joint_names)} "
            f"nor {FORCE_KEY!r} nor {PATH_KEY!r}"
        )

    controlled = [
        name for j, name in enumerate(main.joint_names)
        if _has_values(main.q_des, j) or _has_values(main.s, j)
    ]
    if main.q_des is None and main.s is None:
        controlled = list(main.joint_names)

    # (file name, figure) pairs; the figure is a joint name, FORCE_KEY or PATH_KEY
    jobs: list[tuple[str, str]] = [
        (str(names.get(name, _default_file(name))), name) for name in controlled
    ]
    if main.contact_force.shape[1]:
        jobs.append((str(names.get(FORCE_KEY, "force.png")), FORCE_KEY))
    if _has_path(main):
        jobs.append((str(names.get(PATH_KEY, "path.png")), PATH_KEY))

    files = [name for name, _ in jobs]
    clashes = sorted({f for f in files if files.count(f) > 1})
    if clashes:
        raise ScaraPinError(f"names maps several figures to the same file(s) {clashes}")

    out = Path(out_dir)
    written = []
    for i, (file_name, what) in enumerate(jobs):
        if i >= len(controlled) and what == FORCE_KEY:
            fig = _force_figure(runs, dpi)
        elif i >= len(controlled) and what == PATH_KEY:
            fig = _path_figure(runs, dpi)
        else:
            fig = _joint_figure(what, runs, dpi)
        written.append(atomic_write_bytes(out / file_name, _png_bytes(fig, dpi)))
    return written


def _contact_names(metadata: RunMetadata, nc: int) -> list[str]:
    """``"contact on <joint>"`` or ``"contact on <frame>"`` per contact column, numbered
    (``"contact 2"``) when the metadata does not describe the columns."""
    given = metadata.contacts
    if len(given) != nc:
        return [f"contact {c + 1}" for c in range(nc)]
    names = []
    for i, c in enumerate(given):
        where = None
        if isinstance(c, Mapping):
            where = c.get("joint", c.get("frame"))
        names.append(f"contact on {where}" if where is not None else f"contact {i + 1}")
    counts = {name: names.count(name) for name in names}
    # two contacts on one frame (their offsets differ): number them
    return [f"{name} ({i + 1})" if counts[name] > 1 else name for i, name in enumerate(names)]


def _frame_contacts(metadata: RunMetadata, nc: int) -> list[bool]:
    """Per contact column: whether the metadata describes it as a frame contact."""
    given = metadata.contacts
    if len(given) != nc:
        return [False] * nc
    return [isinstance(c, Mapping) and "frame" in c and "joint" not in c for c in given]


# ---------------------------------------------------------------------------- summary
_MAX_ROWS = 18


def _fmt(value: Any) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, bool | np.bool_):
        return str(bool(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return "n/a" if math.isnan(value) else f"{float(value):.4g}"
    return str(value)


def _flat(value: Any) -> list[Any] | None:
    """A metric as a flat list of scalars, or None if it is not one (dict, nested text)."""
    if isinstance(value, Mapping):
        return None
    if isinstance(value, str | bool | int | float | np.generic) or value is None:
        return [value.item() if isinstance(value, np.generic) else value]
    try:
        arr = np.asarray(value, dtype=object).ravel()
    except (TypeError, ValueError):  # not array-like: not a metric
        return None
    items = [x.item() if isinstance(x, np.generic) else x for x in arr]
    if not all(x is None or isinstance(x, bool | int | float) for x in items):
        return None
    return items


def summary_table(summary: Mapping[str, Any]) -> str:
    """Format run metrics as a short fixed-width table for the terminal.

    One row per metric.  A metric with one value per joint (a sequence as long as
    ``summary["joint_names"]``) fills one column per joint; any other metric (a scalar, a
    per-contact value, a string) is written in the first value column.  Dicts are skipped.
    NaN and None show as ``n/a``.  More than 18 metrics are cut, with a last line saying
    how many were left out.

    Parameters
    ----------
    summary : mapping of str to Any
        Metrics such as ``tracking_rmse``, ``steady_max_abs_error``, ``reaching_time``,
        ``final_force``, ``control_total_variation_per_s``; per-joint arrays are ordered
        as ``summary["joint_names"]``.

    Returns
    -------
    str
        The table, lines separated by ``\\n``, no trailing newline.

    Raises
    ------
    ScaraPinError
        If ``summary`` is not a mapping.
    """
    if not isinstance(summary, Mapping):
        raise ScaraPinError(
            f"summary is a {type(summary).__name__}; expected a dict of metric name -> value"
        )
    joints = [str(x) for x in summary.get("joint_names", ()) or ()]
    rows: list[tuple[str, list[str], bool]] = []
    for key, value in summary.items():
        if key == "joint_names":
            continue
        items = _flat(value)
        if items is None:
            continue
        per_joint = len(joints) > 1 and len(items) == len(joints)  # else: one column
        if per_joint or len(items) == 1:
            cells = [_fmt(x) for x in items]
        else:
            cells = [", ".join(_fmt(x) for x in items) or "(empty)"]
        rows.append((str(key), cells, per_joint))
    cut = max(0, len(rows) - _MAX_ROWS)
    rows = rows[:_MAX_ROWS]

    name_w = max([len("metric"), *(len(k) for k, _, _ in rows)])
    col_w = max([10, *(len(j) for j in joints),
                 *(len(c) for _, cells, pj in rows if pj for c in cells)])
    header = "metric".ljust(name_w) + "  " + "  ".join(j.rjust(col_w) for j in joints)
    if not joints:
        header = "metric".ljust(name_w) + "  " + "value".rjust(col_w)
    lines = [header.rstrip(), "-" * len(header.rstrip())]
    for key, cells, per_joint in rows:
        if per_joint:
            body = "  ".join(c.rjust(col_w) for c in cells)
        else:
            body = cells[0].rjust(col_w)
        lines.append(f"{key.ljust(name_w)}  {body}".rstrip())
    if cut:
        lines.append(f"... {cut} more metric(s) not shown")
    if not rows:
        lines.append("(no metrics)")
    return "\n".join(lines)
