"""The path figure of a task-space law: the contact point's path in the plane against the
desired path, and the path error on a logarithmic axis (:func:`path_figure`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from scara_pin.errors import ModelError, ScaraPinError
from scara_pin.model.frames import ContactPlane
from scara_pin.results import RunMetadata, SimResult

from .figure_data import FigureRun, check_run, figure_runs
from .figure_style import (
    DESIRED_STYLE,
    TRANSIENT_FRACTION,
    curve_label,
    figure_title,
    finish,
    log_panel,
    new_figure,
    panel_title,
    run_styles,
    variation_per_s,
)

__all__ = ["PathData", "path_data", "path_figure"]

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


def _path_plane(run: FigureRun, role: str) -> tuple[ContactPlane, str, str | None, bool]:
    found = _first_frame_contact(role, run.metadata)
    if found is not None:
        plane, frame = found
        return plane, f"plane of the contact on {frame}", frame, True
    assert run.x_des is not None
    return _fitted_plane(role, run.x_des), "best-fit plane of the desired path", None, False


def _run_path(run: FigureRun, plane: ContactPlane, tangential: bool) -> tuple[np.ndarray, ...]:
    """In-plane actual and desired paths and the path error of a run with x and x_des."""
    assert run.x is not None and run.x_des is not None
    return (plane.in_plane(run.x), plane.in_plane(run.x_des),
            _path_error(run.x, run.x_des, plane.normal if tangential else None))


def _tau_variation(run: FigureRun) -> float:
    return float(sum(variation_per_s(run.t, run.tau[:, j]) for j in range(run.tau.shape[1])))


def has_path(run: FigureRun) -> bool:
    return run.x is not None and run.x_des is not None


def draw_path_figure(runs: list[FigureRun], dpi: int) -> Figure:
    """The path of the task-space point in the plane against the desired path, and the
    path error on a logarithmic axis."""
    main = runs[0]
    plane, plane_name, frame, tangential = _path_plane(main, "result")
    overlay = len(runs) > 1
    fig = new_figure((7.0, 9.5), dpi)
    grid = fig.add_gridspec(2, 1, height_ratios=[2.2, 1.0])
    ax_p, ax_e = fig.add_subplot(grid[0]), fig.add_subplot(grid[1])
    present = [run for run in runs if has_path(run)]
    styles = run_styles([_tau_variation(run) for run in present])
    errors = []
    for run, style in zip(present, styles, strict=True):
        actual, _, error = _run_path(run, plane, tangential)
        ax_p.plot(actual[:, 0], actual[:, 1], color=run.color,
                  label=curve_label("contact point" if frame else "point", run, overlay),
                  **style)
        finite = np.flatnonzero(np.all(np.isfinite(actual), axis=1))
        if finite.size:  # where the point starts
            ax_p.plot(actual[finite[0], 0], actual[finite[0], 1], "o", color=run.color,
                      markersize=4, label="_start", zorder=5)
        errors.append((run.t, error, run, style, curve_label("path error", run, overlay)))
    desired = plane.in_plane(main.x_des)
    ax_p.plot(desired[:, 0], desired[:, 1], label="desired path", **DESIRED_STYLE)
    ax_p.set_aspect("equal", adjustable="datalim")
    ax_p.set_xlabel("t1 [m]")
    ax_p.set_ylabel("t2 [m]")
    panel_title(ax_p, f"(a) path in the {plane_name}")
    finish(ax_p)

    t0 = min(float(r.t[0]) for r in runs)
    t1 = max(float(r.t[-1]) for r in runs)
    t_cut = t0 + TRANSIENT_FRACTION * (t1 - t0)
    what = "|(I − n nᵀ)(x − x_des)|" if tangential else "|x − x_des|"
    log_panel(ax_e, errors, t_cut, "path error [m]",
               f"(b) path error {what}, logarithmic", "no desired path")
    ax_e.set_xlabel("t [s]")
    if t1 > t0:
        ax_e.set_xlim(t0, t1)
    title = f"Path of the contact point on {frame}" if frame else "Path of the task-space point"
    figure_title(fig, title, runs, None)
    return fig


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
    run = check_run(result, "result", "run")
    if not has_path(run):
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
    runs = figure_runs(result, compare, dpi)
    if not has_path(runs[0]):
        path_data(result)  # raises, naming the missing logs
    return draw_path_figure(runs, dpi)
