"""The arrays a figure reads from a result, checked once (:func:`check_run`).

Every figure module draws from a :class:`FigureRun`: the result's time axis, joint
positions (a continuous joint's angle unwrapped), control input, contact forces and the
controller logs it plots, each checked against the time axis and the joints, with a
message naming the array and the shape expected.  Also the units by joint kind and the
names of the contact columns.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from scara_pin.errors import MetadataError, ScaraPinError
from scara_pin.results import RunMetadata, SimResult

# the figure modules also import FigureRun, check_run, figure_runs, has_values,
# contact_names and frame_contacts: shared by the figures, not part of the public API
__all__ = ["KIND_ALIASES", "RUN_COLORS", "UNITS"]

UNITS = {
    # kind: (position, sliding variable, control input)
    "revolute": ("rad", "rad/s", "N·m"),
    "prismatic": ("m", "m/s", "N"),
}


KIND_ALIASES = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}


RUN_COLORS = ("tab:blue", "tab:orange")


@dataclass(frozen=True)
class FigureRun:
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
    color: str = RUN_COLORS[0]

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
        if kind not in KIND_ALIASES:
            raise ScaraPinError(
                f"{role}.metadata['joint_kinds'][{name!r}] is {raw.get(name)!r}; "
                "expected 'revolute' or 'prismatic'"
            )
        kinds[name] = KIND_ALIASES[kind]
    return kinds


def check_run(result: SimResult, role: str, default_label: str) -> FigureRun:
    """Check the shapes of everything the figures read and gather it in a :class:`FigureRun`."""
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
    return FigureRun(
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


def has_values(arr: np.ndarray | None, col: int) -> bool:
    return arr is not None and not bool(np.all(np.isnan(arr[:, col])))


def figure_runs(result: SimResult, compare: SimResult | None, dpi: Any) -> list[FigureRun]:
    """The checked runs of a figure: the result, and the compared run if any."""
    if not isinstance(dpi, int | np.integer) or isinstance(dpi, bool) or dpi <= 0:
        raise ScaraPinError(f"dpi is {dpi!r}; expected a positive integer")
    main = check_run(result, "result", "run")
    if compare is None:
        return [main]
    other = check_run(compare, "compare", "compare")
    if not set(other.joint_names) & set(main.joint_names):
        raise ScaraPinError(
            f"compare has joints {list(other.joint_names)}, none of the result's "
            f"{list(main.joint_names)}"
        )
    if other.label == main.label:
        other = replace(other, label=f"{other.label} (compare)")
    return [main, replace(other, color=RUN_COLORS[1])]


def contact_names(metadata: RunMetadata, nc: int) -> list[str]:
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


def frame_contacts(metadata: RunMetadata, nc: int) -> list[bool]:
    """Per contact column: whether the metadata describes it as a frame contact."""
    given = metadata.contacts
    if len(given) != nc:
        return [False] * nc
    return [isinstance(c, Mapping) and "frame" in c and "joint" not in c for c in given]
