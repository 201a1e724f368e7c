"""The replay's self-contained HTML page: meshcat's static export, with its orbit target.

meshcat 0.3.2 has no command for the camera target (its orbit controls look at the world
origin); :func:`with_orbit_target` adds one inline script to the page that
``Visualizer.static_html()`` exports, and :func:`write_html` writes the result atomically.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from scara_pin.io import atomic_write_text

__all__ = ["TARGET_MARKER", "with_orbit_target", "write_html"]

#: Comment that marks the script :func:`with_orbit_target` adds.
TARGET_MARKER = "scara-pin: orbit target"


def with_orbit_target(html: str, target: Sequence[float]) -> str:
    """Add one inline script that centres the HTML viewer's orbit on ``target``.

    The static page exposes the viewer as the global ``viewer``, whose
    ``controls.target`` is in three.js axes (y up) -- the frame of the default camera.

    Parameters
    ----------
    html : str
        A page exported by meshcat's ``Visualizer.static_html()``.
    target : sequence of float
        The orbit centre (x, y, z) in world coordinates (z up).

    Returns
    -------
    str
        The page with the script before ``</body>`` (unchanged if it has no ``</body>``).
    """
    x, y, z = (float(c) for c in target)
    script = (
        f"<script>/* {TARGET_MARKER} (meshcat 0.3.2 has no command for it) */\n"
        f"viewer.controls.target.set({x!r}, {z!r}, {-y!r}); viewer.controls.update(); "
        "viewer.set_dirty();</script>\n"
    )
    at = html.rfind("</body>")
    if at < 0:
        return html
    return html[:at] + script + html[at:]


def write_html(path: str | os.PathLike[str], static_html: str, target: Sequence[float]) -> Path:
    """Write meshcat's static page with its orbit target, atomically.

    The file gets the umask's permissions (ready to share), and no partial file is ever
    visible at ``path``.

    Parameters
    ----------
    path : path
        Target file.
    static_html : str
        The page from ``Visualizer.static_html()``.
    target : sequence of float
        The orbit centre in world coordinates (see :func:`with_orbit_target`).

    Returns
    -------
    pathlib.Path
    """
    return atomic_write_text(path, with_orbit_target(static_html, target))
