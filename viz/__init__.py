"""Visualisation of finished results: matplotlib figures and meshcat replays.

``viz`` reads :class:`scara_pin.SimResult` and :class:`scara_pin.RobotModel`; it never
simulates.  Submodules are imported lazily so that ``import viz`` stays cheap.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["replay", "write_figures"]

_LAZY = {"replay": "viz.replay", "write_figures": "viz.figures"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'viz' has no attribute {name!r}")
