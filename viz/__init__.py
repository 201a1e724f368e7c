"""Visualisation of finished results: matplotlib figures and meshcat replays.

``viz`` reads :class:`scara_pin.SimResult` and :class:`scara_pin.RobotModel`; it never
simulates.  ``viz.replay`` is the replay function (its module is ``viz.replay`` too; the
function is bound over the module's name here, as the design asks for
``viz.replay(result, model, ...)``).
"""

from __future__ import annotations

if __name__ != "scara_pin.viz":  # the folder is installed as scara_pin/viz
    raise ImportError(
        "scara-pin's figures and replays are the package 'scara_pin.viz'; import them as "
        "'from scara_pin.viz import ...', not as a top-level 'viz'"
    )

from .figures import summary_table, write_figures
from .replay import ReplayInfo, replay, replay_main

__all__ = ["ReplayInfo", "replay", "replay_main", "summary_table", "write_figures"]
