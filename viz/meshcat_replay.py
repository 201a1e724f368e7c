"""Meshcat replay of a finished run: a live viewer or one self-contained HTML file.

:func:`replay` reads a :class:`scara_pin.SimResult` and the :class:`scara_pin.RobotModel`
it was computed with; it never simulates.  It plans the frames
(:mod:`scara_pin.viz.replay_plan`: robot visuals, contact surfaces and force arrows, tool
paths, camera), makes the scene and its animation as meshcat commands
(:mod:`scara_pin.viz.replay_scene`), and writes them as meshcat's static export
(:mod:`scara_pin.viz.replay_commands`; :mod:`scara_pin.viz.replay_html` adds an overlay
that shows the time, the contact forces and the legend of the scene's colours) -- with no
server process -- and/or sends them to a meshcat server on 127.0.0.1
(:mod:`scara_pin.viz.meshcat_server`) and serves them live until Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from scara_pin.model import RobotModel
from scara_pin.results import RunMetadata, SimResult

from .captions import run_caption
from .replay_errors import MeshcatServerError
from .replay_html import Overlay, OverlayForce, write_html
from .replay_plan import (
    MissingMeshWarning,
    PlannedContact,
    ReplayError,
    ReplayPlan,
    plan_replay,
)
from .replay_scene import legend, scene, visual_shapes

if TYPE_CHECKING:
    from .meshcat_server import MeshcatServer

__all__ = ["MeshcatServerError", "MissingMeshWarning", "ReplayError", "ReplayInfo", "replay"]


@dataclass(frozen=True)
class ReplayInfo:
    """What :func:`replay` produced.

    Attributes
    ----------
    html : pathlib.Path or None
        The HTML file written, if any.
    url : str or None
        The URL the live viewer was served at (``serve=True``), else None.
    n_frames : int
        Number of animation frames.
    fps : float
        Playback frame rate [1/s].
    speed : float
        Playback speed (1 = real time).
    duration : float
        Playback duration [s]: ``(n_frames - 1) / fps``, the simulated duration divided
        by ``speed`` rounded up to a whole frame.
    tool_frame : str
        Name of the Pinocchio frame used as the tool.
    contacts : tuple of dict
        The contacts drawn: ``{"joint", "d0", "k", "column"}`` per joint spring,
        ``{"frame", "offset", "plane_point", "normal", "k", "damping", "column"}`` per
        frame contact (:func:`~scara_pin.viz.replay_plan.contact_specs`).
    camera_position : tuple of float
        Camera position in world coordinates (z up).
    camera_target : tuple of float
        The point the HTML viewer's camera orbits (world coordinates); the live viewer
        of meshcat 0.3.2 always orbits the world origin.
    server_pid : int or None
        Process id of the meshcat server of the live viewer (``serve=True``; already
        terminated on return), else None.
    """

    html: Path | None
    url: str | None
    n_frames: int
    fps: float
    speed: float
    duration: float
    tool_frame: str
    contacts: tuple[dict[str, Any], ...] = ()
    camera_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    camera_target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    server_pid: int | None = None


def _force_label(contact: PlannedContact, many: bool) -> str:
    """The overlay's name of a contact force: a frame contact's is its normal force."""
    what = "normal force" if contact.is_frame_contact else "contact force"
    return f"{what} ({contact.label})" if many or contact.is_frame_contact else what


def _overlay(plan: ReplayPlan, result: SimResult) -> Overlay:
    """The page's overlay: time, forces, legend, and how the run was made."""
    meta = getattr(result, "metadata", None)
    many = len(plan.contacts) > 1
    return Overlay(
        fps=plan.fps, times=plan.frame_times, speed=plan.speed,
        forces=tuple(
            OverlayForce(label=_force_label(c, many), values=c.force,
                         desired=c.desired_force)
            for c in plan.contacts
        ),
        legend=tuple(legend(plan)),
        caption=run_caption(meta) if isinstance(meta, RunMetadata) else "",
    )


def replay(
    result: SimResult,
    model: RobotModel,
    *,
    html: str | os.PathLike[str] | None = None,
    serve: bool = False,
    speed: float = 1.0,
    fps: float = 30.0,
    contacts: Iterable[Mapping[str, Any]] | Mapping[str, Any] | None = None,
    tool_frame: str | None = None,
    arrow_length: float = 0.3,
    server: MeshcatServer | None = None,
) -> ReplayInfo:
    """Replay a finished run in meshcat: write one HTML file and/or serve it live.

    Parameters
    ----------
    result : SimResult
        The run; ``result.joint_names`` must equal ``model.joint_names``.  Used:
        ``t``, ``q``, ``contact_force`` (one column per contact), ``logs["q_des"]`` if
        present, ``metadata.contacts`` if ``contacts`` is not given.
    model : RobotModel
        The robot the run was computed with (its URDF gives the visuals; mesh paths
        resolve against ``model.package_dirs`` and ``model.base_dir``).
    html : path, optional
        Write a self-contained HTML file (meshcat's static export; plays in a browser
        with no server and no network), atomically.  Its overlay shows the simulated
        time, each contact force and its desired value (``logs["f_des"]``) as the
        animation plays, and the legend of the scene's colours.
    serve : bool, optional
        Serve the replay live on 127.0.0.1, print the URL and block until Ctrl-C or
        SIGTERM (the live viewer has no overlay).
    speed : float, optional
        Playback speed; 1 is real time, 0.5 half speed.
    fps : float, optional
        Frames per second of playback; the run is resampled to it.
    contacts : iterable of mapping, or mapping, optional
        Unilateral contacts, one per column of ``result.contact_force`` (a single mapping
        is one contact): joint springs ``{"joint": "d1", "d0": 0.5, "k": 500.0}`` and
        frame contacts ``{"frame": "tool0", "plane_point": [...], "normal": [...]}``
        (optionally ``"offset"``; see
        :func:`~scara_pin.viz.replay_plan.contact_specs`); default
        ``result.metadata.contacts``.  A frame contact is drawn as its plane, its contact
        point and the normal force.
    tool_frame : str, optional
        Pinocchio frame of the tool (arrow origin, tool paths); default the last
        ``BODY`` frame of the model (the end of a serial chain).
    arrow_length : float, optional
        Length [m] of the force arrow at the largest contact force of the run; smaller
        forces get proportionally shorter arrows, but never shorter than a visible
        minimum while there is contact (see
        :func:`~scara_pin.viz.replay_plan.arrow_lengths`).
    server : MeshcatServer, optional
        With ``serve=True``: a server of the caller's, launched
        (:meth:`MeshcatServer.launch`) or started, to draw into instead of a new one; the
        caller closes it.  The HTML file needs no server (deprecated without ``serve``:
        a ``DeprecationWarning``, and the server is not used).

    Returns
    -------
    ReplayInfo
        The HTML path, the URL, frame count, duration, tool frame, contacts, camera.

    Warns
    -----
    MissingMeshWarning
        A mesh file that cannot be found or read: the robot is drawn without it.
    DeprecationWarning
        ``server`` given without ``serve=True``.

    Raises
    ------
    ReplayError
        A missing or malformed result field, a joint-name mismatch, an unknown tool
        frame, contact joint or contact frame, a visual that cannot be drawn, nothing to
        do.
    MeshcatServerError
        The meshcat server could not start or stopped answering.
    """
    if html is None and not serve:
        raise ReplayError("replay has nothing to do: give html=PATH and/or serve=True")
    plan = plan_replay(
        result, model, speed=speed, fps=fps,
        contacts=(contacts if contacts is None or isinstance(contacts, Mapping)
                  else list(contacts)),
        tool_frame=tool_frame, arrow_length=arrow_length,
    )
    shapes = visual_shapes(plan)  # a visual that cannot be drawn fails before any file
    commands = scene(plan, shapes)
    html_path: Path | None = None
    if html is not None:  # the static page needs no server: written from the commands
        html_path = write_html(html, commands.static_html(), plan.camera_target,
                               _overlay(plan, result))
    info = ReplayInfo(
        html=html_path,
        url=None,
        n_frames=plan.n_frames,
        fps=plan.fps,
        speed=plan.speed,
        duration=plan.duration,
        tool_frame=plan.tool_frame,
        contacts=tuple(c.describe() for c in plan.contacts),
        camera_position=tuple(float(x) for x in plan.camera_position),
        camera_target=tuple(float(x) for x in plan.camera_target),
    )
    if not serve:
        if server is not None:
            warnings.warn("replay(server=...) without serve=True: the HTML page is written "
                          "without a meshcat server; the server is not "
                          "used (pass serve=True for a live viewer)",
                          DeprecationWarning, stacklevel=2)
        return info
    from .meshcat_server import MeshcatServer

    owned = server is None
    with MeshcatServer() if owned else contextlib.nullcontext(server.start()) as live:
        with live.answering():
            commands.send(live.visualizer())
        info = dataclasses.replace(info, url=live.web_url, server_pid=live.pid)
        print(f"meshcat replay at {live.web_url} (Ctrl-C or SIGTERM to stop)", flush=True)
        live.wait_for_interrupt()
    return info
