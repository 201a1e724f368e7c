"""Matplotlib figures of a finished run, in the layout of the paper's Figures 3–7.

Each joint that is controlled (it has a desired trajectory ``q_des`` or a sliding variable
``s`` in the controller logs) gets one figure of four stacked panels sharing the time axis:

(a) tracking, ``q`` against ``q_des``;
(b) position error ``e = q - q_des``;
(c) sliding variable ``s``;
(d) control input ``tau``.

A run with unilateral contacts also gets a force figure (the paper's Figure 7): the contact
force against the desired force.  A second result can be overlaid on every panel, e.g. the
explicit and the implicit discretisation of the same controller.

The module only reads :class:`scara_pin.results.SimResult`; it never simulates.  Figures
are plain :class:`matplotlib.figure.Figure` objects drawn by the Agg canvas, so no pyplot
state and no display are involved, and every PNG is written atomically.
"""

from __future__ import annotations

import io
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from scara_pin.errors import ScaraPinError
from scara_pin.io import atomic_write_bytes
from scara_pin.results import RunMetadata, SimResult

__all__ = ["summary_table", "write_figures"]

FORCE_KEY = "force"
"""Key of the force figure in the ``names`` mapping of :func:`write_figures`."""

_JOINT_FIGSIZE = (7.0, 9.0)
_UNITS = {
    # kind: (position, sliding variable, control input)
    "revolute": ("rad", "rad/s", "N·m"),
    "prismatic": ("m", "m/s", "N"),
}
_KIND_ALIASES = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}
_DESIRED_STYLE = {"color": "black", "linestyle": "--", "linewidth": 1.1}
_RUN_COLORS = ("tab:blue", "tab:orange")
_RUN_WIDTHS = (1.5, 1.0)  # the overlaid run thinner, so that equal curves both show
# Long chattering signals can overflow Agg's path rasteriser; chunking avoids it.
_RC = {"agg.path.chunksize": 20_000}


# ---------------------------------------------------------------------------- validation
@dataclass(frozen=True)
class _Run:
    """A result's arrays, checked and in the shapes the figures use."""

    label: str
    t: np.ndarray  # (N,)
    q: np.ndarray  # (N, nv)
    tau: np.ndarray  # (N, nv)
    contact_force: np.ndarray  # (N, nc)
    q_des: np.ndarray | None  # (N, nv)
    s: np.ndarray | None  # (N, nv)
    f_des: np.ndarray | None  # (N, nc)
    joint_names: tuple[str, ...]
    kinds: dict[str, str]
    success: bool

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
    q = _as_matrix(role, "q", result.q, n, nv, nv_text)
    tau = _as_matrix(role, "tau", tau, n, nv, nv_text)
    for name in ("v", "friction", "disturbance"):  # not plotted, but must fit the time axis
        other = np.asarray(getattr(result, name))
        if other.ndim == 0 or other.shape[0] != n:
            raise _shape_error(role, name, other.shape, f"({n}, ...) (N = len(t) rows)")
    cf = _as_matrix(role, "contact_force", result.contact_force, n, None, "nc")
    nc = cf.shape[1]
    f_des = _log(role, result, "f_des", n, nc, f"nc = {nc} contacts") if nc else None
    meta = result.metadata
    return _Run(
        label=str(meta.discretization or default_label),
        t=t,
        q=q,
        tau=tau,
        contact_force=cf,
        q_des=_log(role, result, "q_des", n, nv, nv_text),
        s=_log(role, result, "s", n, nv, nv_text),
        f_des=f_des,
        joint_names=names,
        kinds=_joint_kinds(role, meta.joint_kinds, names),
        success=bool(result.success),
    )


def _has_values(arr: np.ndarray | None, col: int) -> bool:
    return arr is not None and not bool(np.all(np.isnan(arr[:, col])))


def _default_file(name: str) -> str:
    return "joint_" + re.sub(r"[^A-Za-z0-9_.-]+", "_", name) + ".png"


# ---------------------------------------------------------------------------- drawing
def _new_figure(figsize: tuple[float, float], dpi: int) -> Figure:
    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _png_bytes(fig: Figure, dpi: int) -> bytes:
    buf = io.BytesIO()
    with matplotlib.rc_context(_RC):
        fig.tight_layout()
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


def _joint_figure(name: str, runs: list[_Run], dpi: int) -> Figure:
    """The four-panel figure of joint ``name`` (Figures 3–6 of the paper)."""
    main = runs[0]
    kind = main.kinds[name]
    pos_unit, s_unit, tau_unit = _UNITS[kind]
    overlay = len(runs) > 1
    fig = _new_figure(_JOINT_FIGSIZE, dpi)
    axes = fig.subplots(4, 1, sharex=True)
    ax_q, ax_e, ax_s, ax_u = axes

    any_error = any_s = False
    for run, color, lw in zip(runs, _RUN_COLORS, _RUN_WIDTHS, strict=False):
        j = run.column(name)
        if j is None:
            continue
        t = run.t
        ax_q.plot(t, run.q[:, j], color=color, linewidth=lw,
                  label=_curve_label(name, run, overlay))
        if _has_values(run.q_des, j):
            ax_e.plot(t, run.q[:, j] - run.q_des[:, j], color=color, linewidth=lw,
                      label=_curve_label("e", run, overlay))
            any_error = True
        if _has_values(run.s, j):
            ax_s.plot(t, run.s[:, j], color=color, linewidth=lw,
                      label=_curve_label("s", run, overlay))
            any_s = True
        ax_u.plot(t, run.tau[:, j], color=color, linewidth=lw,
                  label=_curve_label("τ", run, overlay))

    # The desired trajectory: the main run's, or the overlaid run's if the main has none.
    for run in runs:
        j = run.column(name)
        if j is not None and _has_values(run.q_des, j):
            ax_q.plot(run.t, run.q_des[:, j], label=f"{name} desired", **_DESIRED_STYLE)
            break

    ax_q.set_ylabel(f"{name} [{pos_unit}]")
    ax_q.set_title("(a) tracking", loc="left", fontsize=9)
    _finish(ax_q)

    _zero_panel(ax_e, f"e [{pos_unit}]", "(b) position error e = q − q_des", any_error,
                "no desired trajectory")
    _zero_panel(ax_s, f"s [{s_unit}]", "(c) sliding surface", any_s, "no sliding variable")

    ax_u.set_ylabel(f"τ [{tau_unit}]")
    ax_u.set_title("(d) control input", loc="left", fontsize=9)
    ax_u.set_xlabel("t [s]")
    _finish(ax_u)

    t0 = min(float(r.t[0]) for r in runs)
    t1 = max(float(r.t[-1]) for r in runs)
    if t1 > t0:
        ax_u.set_xlim(t0, t1)
    word = "Rotational" if kind == "revolute" else "Translational"
    title = f"{word} joint {name}"
    if not main.success:
        title += " (run stopped early)"
    fig.suptitle(title, fontsize=12)
    return fig


def _force_figure(runs: list[_Run], contact_names: list[str], dpi: int) -> Figure:
    """Contact force against the desired force (Figure 7 of the paper), one panel a contact."""
    main = runs[0]
    nc = main.contact_force.shape[1]
    overlay = len(runs) > 1
    fig = _new_figure((7.0, 1.0 + 2.8 * nc), dpi)
    axes = np.atleast_1d(fig.subplots(nc, 1, sharex=True, squeeze=False)[:, 0])
    for c, ax in enumerate(axes):
        for run, color, lw in zip(runs, _RUN_COLORS, _RUN_WIDTHS, strict=False):
            if c < run.contact_force.shape[1]:
                ax.plot(run.t, run.contact_force[:, c], color=color, linewidth=lw,
                        label=_curve_label("contact force", run, overlay))
        for run in runs:
            if c < run.contact_force.shape[1] and _has_values(run.f_des, c):
                ax.plot(run.t, run.f_des[:, c], label="desired force", **_DESIRED_STYLE)
                break
        ax.set_ylabel("f [N]")
        if nc > 1:
            ax.set_title(contact_names[c], loc="left", fontsize=9)
        _finish(ax)
    axes[-1].set_xlabel("t [s]")
    t0, t1 = float(main.t[0]), float(main.t[-1])
    if t1 > t0:
        axes[-1].set_xlim(t0, t1)
    title = "Contact force of the end effector" if nc == 1 else "Contact forces"
    if not main.success:
        title += " (run stopped early)"
    fig.suptitle(title, fontsize=12)
    return fig


# ---------------------------------------------------------------------------- public API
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
    is not all NaN) or a sliding variable (likewise in ``logs["s"]``), with four stacked
    panels: (a) ``q`` and ``q_des``, (b) ``e = q - q_des``, (c) ``s``, (d) ``tau``.  A result
    without either log (an uncontrolled run) gets a figure for every joint.  If the result
    has contacts (``contact_force`` with at least one column), a force figure shows the
    contact force against ``logs["f_des"]``.  Panels whose data are missing say so instead
    of failing.

    Parameters
    ----------
    result : SimResult
        The run to plot (time-major arrays).  Units follow
        ``result.metadata["joint_kinds"]`` (joint name -> ``"revolute"`` or
        ``"prismatic"``; revolute by default): rad, rad/s, N·m or m, m/s, N.
    out_dir : path
        Folder of the PNG files; created if needed.
    names : mapping of str to str, optional
        File name per figure: the key is a joint name, or ``"force"`` for the force
        figure.  Defaults are ``joint_<name>.png`` and ``force.png``.  Keys of joints that
        get no figure are ignored.
    compare : SimResult, optional
        A second run overlaid on every panel (matched by joint name).  Legend labels are
        ``metadata["discretization"]`` of each run (defaults ``"run"`` and ``"compare"``).
    dpi : int, optional
        Resolution of the PNG files.

    Returns
    -------
    list of pathlib.Path
        The files written: the joint figures in joint order, then the force figure.

    Raises
    ------
    ScaraPinError
        If an array of ``result`` or ``compare`` does not have the shape its time axis and
        joints imply (the message names the array and the expected shape), if ``compare``
        shares no joint with ``result``, if a joint kind is unknown, or if ``names`` has a
        key that is neither a joint nor ``"force"`` or maps two figures to one file.
    """
    if not isinstance(dpi, int | np.integer) or isinstance(dpi, bool) or dpi <= 0:
        raise ScaraPinError(f"dpi is {dpi!r}; expected a positive integer")
    main = _check(result, "result", "run")
    runs = [main]
    if compare is not None:
        other = _check(compare, "compare", "compare")
        if not set(other.joint_names) & set(main.joint_names):
            raise ScaraPinError(
                f"compare has joints {list(other.joint_names)}, none of the result's "
                f"{list(main.joint_names)}"
            )
        if other.label == main.label:
            other = _relabel(other, f"{other.label} (compare)")
        runs.append(other)

    names = dict(names or {})
    unknown = sorted(set(names) - set(main.joint_names) - {FORCE_KEY})
    if unknown:
        raise ScaraPinError(
            f"names has keys {unknown} that are neither joints {list(main.joint_names)} "
            f"nor {FORCE_KEY!r}"
        )

    controlled = [
        name for j, name in enumerate(main.joint_names)
        if _has_values(main.q_des, j) or _has_values(main.s, j)
    ]
    if main.q_des is None and main.s is None:
        controlled = list(main.joint_names)

    # (file name, joint name) pairs; joint None is the force figure
    jobs: list[tuple[str, str | None]] = [
        (str(names.get(name, _default_file(name))), name) for name in controlled
    ]
    nc = main.contact_force.shape[1]
    if nc:
        jobs.append((str(names.get(FORCE_KEY, "force.png")), None))

    files = [name for name, _ in jobs]
    clashes = sorted({f for f in files if files.count(f) > 1})
    if clashes:
        raise ScaraPinError(f"names maps several figures to the same file(s) {clashes}")

    contact_names = _contact_names(result.metadata, nc)
    out = Path(out_dir)
    written = []
    for file_name, joint in jobs:
        if joint is None:
            fig = _force_figure(runs, contact_names, dpi)
        else:
            fig = _joint_figure(joint, runs, dpi)
        written.append(atomic_write_bytes(out / file_name, _png_bytes(fig, dpi)))
    return written


def _relabel(run: _Run, label: str) -> _Run:
    return _Run(**{**run.__dict__, "label": label})


def _contact_names(metadata: RunMetadata, nc: int) -> list[str]:
    given = metadata.contacts
    if len(given) == nc and all("joint" in c for c in given):
        return [f"contact on {c['joint']}" for c in given]
    return [f"contact {c + 1}" for c in range(nc)]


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
