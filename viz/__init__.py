"""Visualisation of finished results: matplotlib figures and meshcat replays.

``viz`` reads :class:`scara_pin.SimResult` and :class:`scara_pin.RobotModel`; it never
simulates.  The figures are written by :func:`scara_pin.viz.figures.write_figures`, one
module per kind (:mod:`~scara_pin.viz.joint_figures`, :mod:`~scara_pin.viz.force_figures`,
:mod:`~scara_pin.viz.path_figures`).  ``scara_pin.viz.replay`` is the replay function
(:func:`scara_pin.viz.meshcat_replay.replay`); its parts are the modules
:mod:`~scara_pin.viz.replay_assets` (the robot's visuals),
:mod:`~scara_pin.viz.replay_contacts` (the contacts' surfaces, points and arrows),
:mod:`~scara_pin.viz.replay_plan` (what to show, frame by frame),
:mod:`~scara_pin.viz.replay_scene` (the scene as meshcat commands),
:mod:`~scara_pin.viz.replay_shapes` (its geometries and materials in meshcat's format),
:mod:`~scara_pin.viz.replay_commands` (the commands packed, and meshcat's static page
written from them without a server), :mod:`~scara_pin.viz.replay_html` (the page's
overlay, marker and orbit target) and :mod:`~scara_pin.viz.meshcat_server` (the server
process on 127.0.0.1, for the live viewer only).
"""

from __future__ import annotations

if __name__ != "scara_pin.viz":  # the folder is installed as scara_pin/viz
    raise ImportError(
        "scara-pin's figures and replays are the package 'scara_pin.viz'; import them as "
        "'from scara_pin.viz import ...', not as a top-level 'viz'"
    )

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # imported on first use (see __getattr__): matplotlib
    from .captions import metric_title, run_caption
    from .figures import (
        PathData,
        force_figure,
        joint_figure,
        joints_figure,
        path_data,
        path_figure,
        write_figures,
    )
    from .meshcat_replay import (
        MeshcatServerError,
        MissingMeshWarning,
        ReplayError,
        ReplayInfo,
        replay,
    )
    from .tables import summary_table

__all__ = [
    "MeshcatServerError",
    "MissingMeshWarning",
    "PathData",
    "ReplayError",
    "ReplayInfo",
    "force_figure",
    "joint_figure",
    "joints_figure",
    "metric_title",
    "path_data",
    "path_figure",
    "replay",
    "run_caption",
    "summary_table",
    "write_figures",
]

# Where each name lives: importing the package (or one of its light modules, such as
# scara_pin.viz.tables) loads neither matplotlib nor meshcat.
_LAZY = {
    **dict.fromkeys(("PathData", "force_figure", "joint_figure", "joints_figure",
                     "path_data", "path_figure", "write_figures"), "figures"),
    **dict.fromkeys(("metric_title", "run_caption"), "captions"),
    "summary_table": "tables",
    **dict.fromkeys(("MeshcatServerError", "MissingMeshWarning", "ReplayError",
                     "ReplayInfo", "replay"), "meshcat_replay"),
}


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
