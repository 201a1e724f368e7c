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

This module writes the figures (:func:`write_figures`); each kind is its own module:
:mod:`~scara_pin.viz.joint_figures`, :mod:`~scara_pin.viz.force_figures`,
:mod:`~scara_pin.viz.path_figures`, drawn with :mod:`~scara_pin.viz.figure_style` from the
arrays :mod:`~scara_pin.viz.figure_data` checks, titled by :mod:`~scara_pin.viz.captions`;
:mod:`~scara_pin.viz.tables` is the terminal table.  The public names stay importable
from here and from :mod:`scara_pin.viz`.

The figures only read :class:`scara_pin.results.SimResult`; they never simulate.  Figures
are plain :class:`matplotlib.figure.Figure` objects drawn by the Agg canvas, so no pyplot
state and no display are involved, and every PNG is written atomically.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from scara_pin.errors import ScaraPinError
from scara_pin.io import atomic_write_bytes
from scara_pin.results import SimResult

from . import figure_skeletons
from .captions import format_seconds, metric_title, run_caption
from .figure_data import FigureRun, figure_runs, has_values
from .figure_style import TRANSIENT_FRACTION, png_bytes
from .force_figures import draw_force_figure, force_figure
from .joint_figures import draw_joint_figure, joint_figure
from .joints_overview import JOINTS_KEY, draw_joints_figure, joints_figure
from .path_figures import PathData, draw_path_figure, has_path, path_data, path_figure
from .tables import summary_table

__all__ = [
    "DPI",
    "FORCE_KEY",
    "JOINTS_KEY",
    "PATH_KEY",
    "TRANSIENT_FRACTION",
    "PathData",
    "force_figure",
    "format_seconds",
    "joint_figure",
    "joints_figure",
    "metric_title",
    "path_data",
    "path_figure",
    "prepare_figures",
    "run_caption",
    "summary_table",
    "write_figures",
]

DPI = 100
"""Resolution of the PNG files of :func:`write_figures` [dots per inch], unless told."""


FORCE_KEY = "force"
"""Key of the force figure in the ``names`` mapping of :func:`write_figures`."""


PATH_KEY = "path"
"""Key of the path figure in the ``names`` mapping of :func:`write_figures`."""


def _default_file(name: str) -> str:
    return "joint_" + re.sub(r"[^A-Za-z0-9_.-]+", "_", name) + ".png"


def write_figures(
    result: SimResult,
    out_dir: str | os.PathLike[str],
    *,
    names: Mapping[str, str] | None = None,
    compare: SimResult | None = None,
    dpi: int = DPI,
    part: tuple[int, int] | None = None,
) -> list[Path]:
    """Write the paper-style figures of a finished run as PNG files.

    One figure per joint that has a desired trajectory (a column of ``logs["q_des"]`` that
    is not all NaN) or a sliding variable (likewise in ``logs["s"]``), with five stacked
    panels: (a) the joint position ``q`` (:meth:`SimResult.joint_positions
    <scara_pin.results.SimResult.joint_positions>`: a continuous joint's angle unwrapped)
    and ``q_des``, (b) ``e = q - q_des``, (c) ``|e|`` on a logarithmic
    axis, (d) ``s``, (e) ``tau``; (d) and (e) are ranged on the samples after the first
    :data:`TRANSIENT_FRACTION` of the run, with a note when the transient is clipped.  A
    result without either log (an uncontrolled run) gets a figure for every joint, except
    a task-space run (no joint log but the logs ``"x"`` and ``"x_des"``), which gets one
    joints figure instead (:func:`joints_figure`: each joint's position and control
    input), not joint figures with three empty panels.  If the result has contacts
    (``contact_force`` with at least one column), a force figure shows the contact force
    against ``logs["f_des"]``, a zoom on the steady window when the force settles, and
    ``|f - f_des|`` on a logarithmic axis (a frame contact's normal force, named after its
    frame).  If the logs have ``"x"`` and ``"x_des"`` (a task-space law), a path figure
    shows the path in the plane and the path error (:func:`path_figure`).  Panels whose
    data are missing say so instead of failing.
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
        File name per figure: the key is a joint name, ``"force"`` for the force figure,
        ``"path"`` for the path figure or ``"joints"`` for the joints figure.  Defaults
        are ``joint_<name>.png``, ``force.png``, ``path.png`` and ``joints.png``.  Keys
        of figures that are not drawn are ignored.
    compare : SimResult, optional
        A second run (matched by joint name): overlaid on (a)–(c) and on the force
        figure, the run whose control input (in the force figure: contact force) varies
        more per second drawn underneath and translucent; (d) and (e) side by side, one
        column per run, each on its own y-range.  Legend labels are
        ``metadata.discretization`` of each run (defaults ``"run"`` and ``"compare"``).
    dpi : int, optional
        Resolution of the PNG files.
    part : (int, int), optional
        ``(k, n)``: write only the figures ``k, k + n, k + 2n, ...`` of the list that
        would be written, so that ``n`` processes can share the work (each figure is the
        same file whoever draws it).  Default: all of them.

    Returns
    -------
    list of pathlib.Path
        The files written: the joint figures in joint order (or the joints figure), then
        the force figure, then the path figure (with ``part``, the part's share of that
        list, in its order).

    Raises
    ------
    ScaraPinError
        If an array of ``result`` or ``compare`` does not have the shape its time axis and
        joints imply (the message names the array and the expected shape), if ``compare``
        shares no joint with ``result``, if a joint kind is unknown, or if ``names`` has a
        key that is neither a joint nor ``"force"``, ``"path"`` or ``"joints"``, or maps
        two figures to one file, or if ``part`` is not ``(k, n)`` with ``0 <= k < n``.
    """
    if part is not None and not (len(part) == 2 and 0 <= part[0] < part[1]):
        raise ScaraPinError(f"part={part!r}; expected (k, n) with 0 <= k < n")
    runs = figure_runs(result, compare, dpi)
    main = runs[0]

    names = dict(names or {})
    unknown = sorted(set(names) - set(main.joint_names) - {FORCE_KEY, PATH_KEY, JOINTS_KEY})
    if unknown:
        raise ScaraPinError(
            f"names has keys {unknown} that are neither joints {list(main.joint_names)} "
            f"nor {FORCE_KEY!r}, {PATH_KEY!r} or {JOINTS_KEY!r}"
        )

    controlled = [
        name for j, name in enumerate(main.joint_names)
        if has_values(main.q_des, j) or has_values(main.s, j)
    ]
    # a task-space run (no joint trajectory, no joint sliding variable, a path): the
    # joints figure instead of joint figures with three empty panels out of five
    task_space = main.q_des is None and main.s is None and has_path(main)
    if main.q_des is None and main.s is None and not task_space:
        controlled = list(main.joint_names)

    # (file name, figure) pairs; the figure is a joint name, FORCE_KEY or PATH_KEY
    jobs: list[tuple[str, str]] = [
        (str(names.get(name, _default_file(name))), name) for name in controlled
    ]
    if task_space:
        jobs.append((str(names.get(JOINTS_KEY, "joints.png")), JOINTS_KEY))
    if main.contact_force.shape[1]:
        jobs.append((str(names.get(FORCE_KEY, "force.png")), FORCE_KEY))
    if has_path(main):
        jobs.append((str(names.get(PATH_KEY, "path.png")), PATH_KEY))

    files = [name for name, _ in jobs]
    clashes = sorted({f for f in files if files.count(f) > 1})
    if clashes:
        raise ScaraPinError(f"names maps several figures to the same file(s) {clashes}")

    out = Path(out_dir)
    written = []
    for i, (file_name, what) in enumerate(jobs):
        if part is not None and i % part[1] != part[0]:
            continue
        kind = (what if i >= len(controlled) and what in (FORCE_KEY, PATH_KEY, JOINTS_KEY)
                else "joint")
        written.append(atomic_write_bytes(out / file_name, _png(runs, kind, what, dpi)))
    return written


def prepare_figures(
    expected: Sequence[tuple[str, int]], *, dpi: int = DPI,
    stop: Callable[[], bool] | None = None,
) -> int:
    """Make ahead the empty panels of figures that :func:`write_figures` will draw.

    A figure whose panels were made ahead takes them
    (:mod:`scara_pin.viz.figure_skeletons`) instead of making its own: the same file,
    in about a third less time.  A run's drawing process calls this while it waits for
    the run (:mod:`scara_pin.app.figure_processes`).  Panels no figure takes are not
    used; a figure with none made ahead makes its own.

    Parameters
    ----------
    expected : sequence of (str, int)
        The figures, in the order to prepare them: ``("joint", n_runs)`` (a joint
        figure of one run, or two compared) or ``("force", n_contacts)``.
    dpi : int, optional
        The resolution :func:`write_figures` will be given.
    stop : callable, optional
        Asked before each figure's panels; True stops (say, the run's result came).

    Returns
    -------
    int
        How many figures' panels were made.

    Raises
    ------
    ScaraPinError
        If an entry of ``expected`` is not one of those, with a positive count.
    """
    for entry in expected:
        if not (isinstance(entry, tuple) and len(entry) == 2
                and entry[0] in ("joint", FORCE_KEY) and isinstance(entry[1], int)
                and entry[1] > 0):
            raise ScaraPinError(f"expected figure {entry!r}; expected ('joint', n_runs) "
                                f"or ('force', n_contacts) with a positive integer count")
    made = 0
    for kind, count in expected:
        if stop is not None and stop():
            break
        figure_skeletons.prepare(kind, count, dpi)
        made += 1
    return made


def _png(runs: list[FigureRun], kind: str, what: str, dpi: int) -> bytes:
    if kind == FORCE_KEY:
        fig = draw_force_figure(runs, dpi)
    elif kind == PATH_KEY:
        fig = draw_path_figure(runs, dpi)
    elif kind == JOINTS_KEY:
        fig = draw_joints_figure(runs, dpi)
    else:
        fig = draw_joint_figure(what, runs, dpi)
    return png_bytes(fig, dpi)
