"""Replay a run folder: read its ``result.npz``, rebuild the robot, write or serve the replay."""

from __future__ import annotations

import os
from pathlib import Path

from scara_pin.model import RobotModel
from scara_pin.results import SimResult
from scara_pin.viz import ReplayError, replay
from scara_pin.viz.replay_html import is_replay_html

__all__ = ["replay_run"]


def _robot_of(result: SimResult, source: Path) -> RobotModel:
    robot = result.metadata.robot
    if robot is None:
        raise ReplayError(
            f"'{source}' has no metadata['robot']; expected a mapping with the URDF text "
            "('urdf'), 'name', 'package_dirs', 'base_dir' and 'gravity' (a run written by "
            "scara-pin records it)"
        )
    return robot.to_model()


def _check_target(path: Path, force: bool) -> None:
    """Refuse to write over a folder, or over a file that is not a scara-pin replay."""
    if path.is_dir():
        raise ReplayError(f"'{path}' is a folder; expected the HTML file to write")
    if path.exists() and not force and not is_replay_html(path):
        raise ReplayError(
            f"'{path}' exists and is not a replay written by scara-pin; it is left as it "
            "is (pass --force to overwrite it)"
        )


def replay_run(
    run_dir: str | os.PathLike[str],
    *,
    html: str | os.PathLike[str] | None = None,
    serve: bool = False,
    force: bool = False,
) -> Path | None:
    """Replay a run folder: load ``result.npz``, rebuild the robot, replay it.

    The robot is rebuilt from the result's ``metadata.robot``
    (:meth:`scara_pin.RobotInfo.to_model`): the URDF text actually used, its
    ``package_dirs`` and ``base_dir`` (for the mesh files) and gravity.

    Parameters
    ----------
    run_dir : path
        A run folder containing ``result.npz``.
    html : path, optional
        HTML file to write; default ``run_dir/replay.html`` unless ``serve`` is set.
    serve : bool, optional
        Serve the replay live on 127.0.0.1 until Ctrl-C or SIGTERM (either stops the
        meshcat server).
    force : bool, optional
        Overwrite ``html`` even if it is an existing file that is not a replay written by
        scara-pin (by default such a file is left alone and a :class:`ReplayError`
        raised); a replay is always overwritten.

    Returns
    -------
    pathlib.Path or None
        The HTML file written, or None when only serving.

    Raises
    ------
    ReplayError
        No folder or no ``result.npz`` in it, an ``html`` that is a folder or an existing
        file that is not a replay (without ``force``), no robot in the metadata, or any
        error of :func:`scara_pin.viz.replay`.
    MetadataError
        Malformed metadata in ``result.npz``.
    """
    run = Path(run_dir)
    path = run / "result.npz"
    if not run.is_dir():
        raise ReplayError(f"run folder '{run}' does not exist")
    if not path.is_file():
        raise ReplayError(f"run folder '{run}' has no result.npz; expected a scara-pin run")
    if html is None and not serve:
        html = run / "replay.html"
    if html is not None:
        _check_target(Path(html), force)
    result = SimResult.load(path)
    model = _robot_of(result, path)
    return replay(result, model, html=html, serve=serve).html
