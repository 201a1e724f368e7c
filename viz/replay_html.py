"""The replay's self-contained HTML page: meshcat's static export, marked, with its orbit
target and an overlay that says the time and the contact forces.

meshcat 0.3.2 has no command for the camera target (its orbit controls look at the world
origin) and cannot draw text in the scene; :func:`with_orbit_target` adds one inline
script to the page that ``Visualizer.static_html()`` exports, :func:`with_overlay` a
panel in the page's corner (plain HTML, above the 3-D view) whose text follows the
animation clock -- the simulated time, each contact force and its desired value -- and the
legend of the scene's colours.  :func:`write_html` writes the page with both, and the
comment :data:`REPLAY_MARKER` by which :func:`is_replay_html` recognises a page written by
scara-pin, atomically.
"""

from __future__ import annotations

import html as html_lib
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scara_pin.io import atomic_write_text

from .replay_scene import LegendEntry

__all__ = [
    "OVERLAY_ID",
    "REPLAY_MARKER",
    "TARGET_MARKER",
    "Overlay",
    "OverlayForce",
    "is_replay_html",
    "with_marker",
    "with_orbit_target",
    "with_overlay",
    "write_html",
]

#: Comment that marks the script :func:`with_orbit_target` adds.
TARGET_MARKER = "scara-pin: orbit target"
#: Comment at the top of every page :func:`write_html` writes (see :func:`is_replay_html`).
REPLAY_MARKER = "scara-pin replay"
#: ``id`` of the overlay's element; its children are ``<id>-time``, ``<id>-force-<i>``.
OVERLAY_ID = "scara-pin-overlay"

_HEAD_BYTES = 4096
_TAIL_BYTES = 65536


@dataclass(frozen=True)
class OverlayForce:
    """One contact force of the overlay.

    Attributes
    ----------
    label : str
        Its name on screen (e.g. ``"contact force (d1)"``).
    values : numpy.ndarray, shape (n_frames,)
        Force at every frame [N].
    desired : numpy.ndarray, shape (n_frames,)
        Desired force at every frame [N] (NaN where there is none).
    """

    label: str
    values: np.ndarray
    desired: np.ndarray


@dataclass(frozen=True)
class Overlay:
    """What the overlay shows.

    Attributes
    ----------
    fps : float
        Frame rate of the animation [1/s]: frame ``k`` plays at ``k / fps``.
    times : numpy.ndarray, shape (n_frames,)
        Simulated time of each frame [s].
    speed : float
        Playback speed (said when it is not 1).
    forces : tuple of OverlayForce
        The contact forces.
    legend : tuple of LegendEntry
        The scene's colours.
    caption : str
        A line on how the run was made (may be empty).
    """

    fps: float
    times: np.ndarray
    speed: float = 1.0
    forces: tuple[OverlayForce, ...] = ()
    legend: tuple[LegendEntry, ...] = ()
    caption: str = ""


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
    return _before_body_end(html, script)


def _before_body_end(html: str, text: str) -> str:
    at = html.rfind("</body>")
    if at < 0:
        return html
    return html[:at] + text + html[at:]


def _numbers(values: np.ndarray, digits: int) -> list[float | None]:
    """JSON-ready numbers rounded to ``digits`` significant digits (None for NaN)."""
    out: list[float | None] = []
    for v in np.asarray(values, dtype=float).ravel():
        out.append(None if not math.isfinite(v) else float(f"{v:.{digits}g}"))
    return out


_SWATCH = {
    "solid": "display:inline-block;width:24px;border-top:3px solid {c};vertical-align:middle",
    "dashed": "display:inline-block;width:24px;border-top:3px dashed {c};"
              "vertical-align:middle",
    "arrow": "display:inline-block;width:0;height:0;border-left:6px solid transparent;"
             "border-right:6px solid transparent;border-bottom:14px solid {c};"
             "margin:0 6px;vertical-align:middle",
    "plate": "display:inline-block;width:24px;height:9px;background:{c};opacity:0.6;"
             "vertical-align:middle",
    "dot": "display:inline-block;width:10px;height:10px;border-radius:50%;background:{c};"
           "margin:0 7px;vertical-align:middle",
}

_OVERLAY_SCRIPT = """<script>/* scara-pin: overlay (time and forces follow the animation) */
(function () {
  var data = %(data)s;
  var root = document.getElementById(data.id);
  var timeEl = document.getElementById(data.id + "-time");
  var forceEls = data.forces.map(function (f, i) {
    return document.getElementById(data.id + "-force-" + i);
  });
  function fmt(x, d) { return x === null ? "n/a" : x.toFixed(d); }
  var last = -1;
  function show(k) {
    timeEl.textContent = "t = " + fmt(data.t[k], 3) + " s" + data.speedText;
    data.forces.forEach(function (f, i) {
      var text = f.label + " = " + fmt(f.f[k], 2) + " N";
      if (f.fd[k] !== null) { text += " (desired " + fmt(f.fd[k], 2) + " N)"; }
      forceEls[i].textContent = text;
    });
    root.setAttribute("data-frame", String(k));
  }
  // meshcat resets its actions' clocks to 0 when the animation ends, while the scene
  // stays at the last frame (clamped): after the end, the overlay shows the last frame
  // until the animation plays again, is reset, or is moved (a seek)
  var ended = false, wasPlaying = false;
  function tick() {
    var t = 0;
    if (window.viewer && viewer.animator) {
      var an = viewer.animator;
      an.actions.forEach(function (a) { t = Math.max(t, a.time); });
      var atEnd = an.duration > 0 && an.time >= an.duration - 1e-9;
      if (an.playing) { ended = false; }
      else if (wasPlaying && t === 0 && atEnd) { ended = true; }
      if (t > 0 || !atEnd) { ended = false; }
      wasPlaying = an.playing;
      if (ended) { t = an.duration; }
    }
    var k = Math.min(data.t.length - 1, Math.max(0, Math.round(t * data.fps)));
    if (k !== last) { last = k; show(k); }
    window.requestAnimationFrame(tick);
  }
  show(0);
  window.requestAnimationFrame(tick);
})();
</script>
"""


def with_overlay(html: str, overlay: Overlay) -> str:
    """Add the overlay: a panel in the page's top-left corner over the 3-D view.

    It shows ``overlay.caption``, the simulated time and each contact force (with its
    desired value) of the frame the animation is at -- a script reads the animation clock
    (the time of meshcat's animation actions) at every browser frame; after the animation
    ends, the last frame, which the scene keeps showing -- and the legend.
    The panel lets mouse events through to the viewer.

    Parameters
    ----------
    html : str
        A page exported by meshcat's ``Visualizer.static_html()``.
    overlay : Overlay
        What to show.

    Returns
    -------
    str
        The page with the panel and its script before ``</body>`` (unchanged if it has
        no ``</body>``).
    """
    esc = html_lib.escape
    rows = []
    if overlay.caption:
        rows.append(f'<div style="font-size:11px;color:#444">{esc(overlay.caption)}</div>')
    rows.append(f'<div id="{OVERLAY_ID}-time" style="font-weight:bold">t = </div>')
    for i, f in enumerate(overlay.forces):
        rows.append(f'<div id="{OVERLAY_ID}-force-{i}">{esc(f.label)} = </div>')
    for entry in overlay.legend:
        swatch = _SWATCH.get(entry.style, _SWATCH["solid"]).format(c=esc(entry.color))
        rows.append(f'<div style="font-size:12px"><span style="{swatch}"></span> '
                    f"{esc(entry.label)}</div>")
    panel = (
        f'<div id="{OVERLAY_ID}" style="position:fixed;left:8px;top:8px;z-index:10;'
        "pointer-events:none;font:13px/1.45 sans-serif;color:#111;"
        'background:rgba(255,255,255,0.85);padding:6px 10px;border-radius:4px">\n'
        + "\n".join(rows) + "\n</div>\n"
    )
    speed = float(overlay.speed)
    data = {
        "id": OVERLAY_ID,
        "fps": float(overlay.fps),
        "t": _numbers(overlay.times, 9),
        "speedText": "" if speed == 1.0 else f" (played at {speed:g}x)",
        "forces": [{"label": f.label, "f": _numbers(f.values, 5),
                    "fd": _numbers(f.desired, 5)} for f in overlay.forces],
    }
    # "</" cannot end the script early inside JSON strings
    script = _OVERLAY_SCRIPT % {"data": json.dumps(data).replace("</", "<\\/")}
    return _before_body_end(html, panel + script)


def with_marker(html: str) -> str:
    """The page with the comment :data:`REPLAY_MARKER` after its doctype.

    Parameters
    ----------
    html : str
        A page.

    Returns
    -------
    str
        The page with the comment after ``<!DOCTYPE html>`` (first, if it has none).
    """
    comment = f"<!-- {REPLAY_MARKER}: meshcat static export written by scara-pin -->\n"
    doctype = html.find("<!DOCTYPE html>")
    if doctype < 0:
        return comment + html
    at = doctype + len("<!DOCTYPE html>")
    return html[:at] + "\n" + comment + html[at:]


def is_replay_html(path: str | os.PathLike[str]) -> bool:
    """True if ``path`` is a page written by scara-pin's replay (safe to overwrite).

    A page is recognised by the comment :data:`REPLAY_MARKER` near its top, or -- pages
    written before the marker existed -- by the orbit-target script
    (:data:`TARGET_MARKER`) near its end.

    Parameters
    ----------
    path : path
        A file.

    Returns
    -------
    bool
        False for a file that is not such a page, a folder or a file that cannot be read.
    """
    p = Path(path)
    try:
        with p.open("rb") as fh:
            head = fh.read(_HEAD_BYTES)
            size = fh.seek(0, os.SEEK_END)
            fh.seek(max(0, size - _TAIL_BYTES))
            tail = fh.read()
    except OSError:
        return False
    if f"<!-- {REPLAY_MARKER}:".encode() in head:
        return True
    return b"<!DOCTYPE html>" in head and f"/* {TARGET_MARKER}".encode() in tail


def write_html(
    path: str | os.PathLike[str],
    static_html: str,
    target: Sequence[float],
    overlay: Overlay | None = None,
) -> Path:
    """Write meshcat's static page, marked, with its orbit target and overlay, atomically.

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
    overlay : Overlay, optional
        The time, force and legend panel (see :func:`with_overlay`).

    Returns
    -------
    pathlib.Path
    """
    page = with_marker(with_orbit_target(static_html, target))
    if overlay is not None:
        page = with_overlay(page, overlay)
    return atomic_write_text(path, page)
