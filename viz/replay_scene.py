"""Drawing a :class:`~scara_pin.viz.replay_plan.ReplayPlan` into a meshcat scene.

Boxes, cylinders and spheres of the URDF become meshcat primitives, mesh files (``.dae``,
``.obj``, ``.stl``; other formats through the triangles Pinocchio loaded) meshcat meshes
(:func:`visual_shapes`); the contact surfaces are translucent plates, the contact forces
red arrows beside the tool (a frame contact's beside its contact point, a small yellow
sphere that follows the frame), the desired tool path a dashed green line and the actual one a
solid orange line (WebGL draws every line one pixel wide, so dashes and colours tell them
apart; :func:`legend` names them for the page's overlay); the motion is one meshcat
animation, its keyframes built from the plan's arrays (:func:`scene`: the commands, which
:mod:`~scara_pin.viz.replay_commands` writes as the static page or :func:`draw` sends to a
live viewer).

meshcat 0.3.2 (the newest release) notes, each guarded by a test in
``tests/test_replay.py``:

* the camera *target* cannot be set (it stays at the world origin) and image capture
  needs a connected browser; the camera is placed through the scene-tree property
  ``/Cameras/default/rotated/<object>`` ``position`` (three.js y-up axes);
* the geometries and materials are :mod:`~scara_pin.viz.replay_shapes`' (meshcat's
  format, without importing meshcat; its ``ObjMeshGeometry(...)`` and
  ``DaeMeshGeometry(...)`` constructors are broken anyway);
* the animation track of a transform holds position and quaternion only (no scale):
  mesh scales and the cylinders' axis change sit on a static child node.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from .replay_commands import SceneCommands, transform_tracks, vector_track
from .replay_errors import ReplayError
from .replay_plan import ReplayPlan
from .replay_shapes import (
    Box,
    Cylinder,
    Geometry,
    Material,
    MeshFile,
    Points,
    SceneObject,
    Sphere,
    TriangleMesh,
)

__all__ = [
    "ACTUAL_COLOR",
    "ARROW_COLOR",
    "CAMERA_PATH",
    "DESIRED_COLOR",
    "POINT_COLOR",
    "ROOT",
    "SURFACE_COLOR",
    "TINY",
    "LegendEntry",
    "arrow_parts",
    "camera_local",
    "dashes",
    "draw",
    "legend",
    "material",
    "scene",
    "visual_shape",
    "visual_shapes",
]

#: Path of the default camera object in meshcat's scene tree.
CAMERA_PATH = "/Cameras/default/rotated/<object>"
#: Root of everything the replay draws.
ROOT = "/meshcat/replay"
#: Smallest scale given to a node (three.js cannot invert a zero scale).
TINY = 1e-6

#: Colour of the desired tool path (dashed line).
DESIRED_COLOR = 0x22CC44
#: Colour of the actual tool path (solid line).
ACTUAL_COLOR = 0xFF8800
#: Colour (RGBA) of the contact surfaces.
SURFACE_COLOR = (0.30, 0.75, 0.85, 0.45)
#: Colour (RGBA) of the force arrows.
ARROW_COLOR = (0.90, 0.05, 0.05, 1.0)
#: Colour (RGBA) of the contact point of a frame contact (a sphere).
POINT_COLOR = (0.98, 0.80, 0.10, 1.0)
_PLATE_THICKNESS = 0.005
_MAX_DASHES = 4000


@dataclass(frozen=True)
class LegendEntry:
    """One line of the replay's legend.

    Attributes
    ----------
    label : str
        What it names.
    color : str
        CSS colour, ``#rrggbb``.
    style : str
        ``"solid"`` or ``"dashed"`` (a line), ``"arrow"``, ``"plate"`` or ``"dot"``.
    """

    label: str
    color: str
    style: str


def _css(color: int | Sequence[float]) -> str:
    if isinstance(color, int):
        return f"#{color:06x}"
    r, g, b = (round(255 * float(c)) for c in color[:3])
    return f"#{r:02x}{g:02x}{b:02x}"


def legend(plan: ReplayPlan) -> list[LegendEntry]:
    """What the scene's colours and dashes mean, for the entries the plan draws.

    Parameters
    ----------
    plan : ReplayPlan

    Returns
    -------
    list of LegendEntry
        The desired tool path (if any), the actual one, and with contacts the force
        arrow and the contact surface, and with frame contacts the contact point.
    """
    out = []
    if plan.desired_path is not None:
        out.append(LegendEntry("desired tool path", _css(DESIRED_COLOR), "dashed"))
    out.append(LegendEntry("actual tool path", _css(ACTUAL_COLOR), "solid"))
    if plan.contacts:
        out.append(LegendEntry("contact force on the tool", _css(ARROW_COLOR), "arrow"))
        out.append(LegendEntry("contact surface", _css(SURFACE_COLOR), "plate"))
    if any(c.point_positions is not None for c in plan.contacts):
        out.append(LegendEntry("contact point", _css(POINT_COLOR), "dot"))
    return out


def dashes(path: np.ndarray, dash: float) -> np.ndarray:
    """The dashes of a dashed polyline, as the segment pairs of a ``LineSegments``.

    The path is resampled at equal arc-length steps of ``dash`` (longer if it would need
    more than 4000 dashes); every other step is a dash.

    Parameters
    ----------
    path : numpy.ndarray, shape (M, 3)
        The polyline.
    dash : float
        Length of a dash, and of a gap [m].

    Returns
    -------
    numpy.ndarray, shape (2 K, 3)
        Start and end point of each dash; the whole path as one dash if it is shorter
        than two dashes.
    """
    pts = np.asarray(path, dtype=float)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    total = float(arc[-1])
    if pts.shape[0] < 2 or total < 2.0 * dash:
        return np.stack([pts[0], pts[-1]])
    step = max(dash, total / (2 * _MAX_DASHES))
    at = np.arange(0.0, total, step)
    samples = np.column_stack([np.interp(at, arc, pts[:, i]) for i in range(3)])
    n = samples.shape[0] // 2 * 2
    return samples[:n]


def _rot_x90() -> np.ndarray:
    """Rotation taking three.js's cylinder axis (y) onto the URDF cylinder axis (z)."""
    T = np.eye(4)
    T[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]
    return T


def _translate(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def visual_shape(obj: pin.GeometryObject) -> tuple[Geometry, np.ndarray]:
    """Geometry (meshcat's format) and static intrinsic transform of one Pinocchio visual.

    Parameters
    ----------
    obj : pinocchio.GeometryObject
        A visual as :func:`~scara_pin.viz.replay_plan.geometry_model` loaded it.

    Returns
    -------
    geometry : scara_pin.viz.replay_shapes.Geometry
    intrinsic : numpy.ndarray, shape (4, 4)
        Transform of the shape in the visual's frame: the mesh scale, and for cylinders
        and cones the turn of three.js's y axis onto the URDF's z axis.

    Raises
    ------
    ReplayError
        A geometry that cannot be drawn.
    """
    geom = obj.geometry
    scale = np.diag([*np.asarray(obj.meshScale, dtype=float), 1.0])
    if isinstance(geom, coal.Box):
        return Box((2.0 * np.asarray(geom.halfSide)).tolist()), scale
    if isinstance(geom, coal.Sphere):
        return Sphere(float(geom.radius)), scale
    if isinstance(geom, coal.Cylinder | coal.Capsule):
        r = float(geom.radius)
        return Cylinder(2.0 * float(geom.halfLength), r, r), scale @ _rot_x90()
    if isinstance(geom, coal.Cone):
        cone = Cylinder(2.0 * float(geom.halfLength), radius_top=0.0,
                        radius_bottom=float(geom.radius))
        return cone, scale @ _rot_x90()
    mesh_path = str(obj.meshPath)
    suffix = Path(mesh_path).suffix.lower()
    if suffix in (".dae", ".obj") and Path(mesh_path).is_file():
        text = Path(mesh_path).read_text(encoding="utf-8", errors="replace")
        return MeshFile(text, suffix[1:]), scale
    if suffix == ".stl" and Path(mesh_path).is_file():
        return MeshFile(Path(mesh_path).read_bytes(), "stl"), scale
    if isinstance(geom, coal.BVHModelBase) and geom.num_tris > 0:
        vertices = np.asarray(geom.vertices(), dtype=np.float32)
        faces = np.array(
            [[geom.tri_indices(i)[j] for j in range(3)] for i in range(geom.num_tris)],
            dtype=np.uint32,
        )
        # Pinocchio has already applied meshScale to the vertices it loaded
        return TriangleMesh(vertices, faces), np.eye(4)
    raise ReplayError(
        f"visual '{obj.name}': geometry {type(geom).__name__} ({mesh_path!r}) cannot be "
        "drawn; expected a box, cylinder, sphere or a .dae/.obj/.stl mesh"
    )


def visual_shapes(plan: ReplayPlan) -> list[tuple[Geometry, np.ndarray]]:
    """:func:`visual_shape` of every visual of the plan (before any server is started).

    Parameters
    ----------
    plan : ReplayPlan

    Returns
    -------
    list of (scara_pin.viz.replay_shapes.Geometry, numpy.ndarray)
        In the order of ``plan.visuals``.
    """
    return [visual_shape(v.geometry) for v in plan.visuals]


def material(rgba: Sequence[float]) -> Material:
    """A Phong material of the colour ``rgba`` (translucent when alpha < 1).

    Parameters
    ----------
    rgba : sequence of float
        Red, green, blue and optionally alpha, each in [0, 1].

    Returns
    -------
    scara_pin.viz.replay_shapes.Material
        A ``"MeshPhongMaterial"``.
    """
    r, g, b = (round(255 * float(c)) for c in rgba[:3])
    alpha = float(rgba[3]) if len(rgba) > 3 else 1.0
    return Material("MeshPhongMaterial", (r << 16) | (g << 8) | b, opacity=alpha,
                    transparent=alpha < 1.0)


def _over(rgba: Sequence[float]) -> Material:
    """An opaque-looking material drawn over everything (``depthTest`` off)."""
    r, g, b = (round(255 * float(c)) for c in rgba[:3])
    return Material("MeshPhongMaterial", (r << 16) | (g << 8) | b, opacity=1.0,
                    transparent=True, extra={"depthTest": False})


def camera_local(position_world: Sequence[float]) -> list[float]:
    """World coordinates (z up) in the frame of ``/Cameras/default/rotated`` (three.js, y up).

    Parameters
    ----------
    position_world : sequence of float
        A point (x, y, z) in world coordinates.

    Returns
    -------
    list of float
        ``[x, z, -y]``.
    """
    x, y, z = (float(c) for c in position_world)
    return [x, z, -y]


def arrow_parts(length: float, head: float) -> tuple[list[float], list[float], list[float]]:
    """Shaft scale, head position and head scale of an arrow of total ``length``.

    The shaft is a unit cylinder scaled along z; the head, a cone of height ``head``, sits
    on it and shrinks when the arrow is shorter than the head.

    Parameters
    ----------
    length : float
        Total arrow length [m].
    head : float
        Height of the full-size head [m].

    Returns
    -------
    shaft_scale, head_position, head_scale : list of float
    """
    s = min(1.0, length / head) if head > 0 else 0.0
    shaft = max(length - s * head, TINY)
    return [1.0, 1.0, shaft], [0.0, 0.0, max(length - s * head, 0.0)], [max(s, TINY)] * 3


def _arrow_tracks(lengths: np.ndarray, head: float) -> tuple[np.ndarray, ...]:
    """:func:`arrow_parts` of every frame: shaft scales, head positions, head scales."""
    parts = [arrow_parts(float(x), head) for x in np.asarray(lengths, dtype=float)]
    return tuple(np.array([p[i] for p in parts], dtype=float).reshape(-1, 3)
                 for i in range(3))


def scene(plan: ReplayPlan, shapes: Sequence[tuple[Any, np.ndarray]]) -> SceneCommands:
    """The scene and its animation as meshcat commands (:class:`SceneCommands`).

    Parameters
    ----------
    plan : ReplayPlan
        What to draw.
    shapes : sequence of (geometry, intrinsic)
        :func:`visual_shapes` of the plan.

    Returns
    -------
    SceneCommands
        Its static page is the replay's HTML (:meth:`SceneCommands.static_html`); the
        live viewer gets the same commands (:meth:`SceneCommands.send`).
    """
    out = SceneCommands()
    out.set_property(CAMERA_PATH, "position", camera_local(plan.camera_position))

    robot = f"{ROOT}/robot"
    for v, (geometry, intrinsic) in zip(plan.visuals, shapes, strict=True):
        node = f"{robot}/{v.name}"
        out.set_object(f"{node}/shape", geometry, material(v.rgba))
        out.set_transform(f"{node}/shape", intrinsic)
        out.set_transform(node, v.poses[0])

    head = plan.arrow_head
    for c in plan.contacts:
        node = f"{ROOT}/contacts/{c.name}"
        plate = f"{node}/surface"
        out.set_object(plate, Box([*c.surface_size, _PLATE_THICKNESS]),
                       material(SURFACE_COLOR))
        # the plate lies beyond the surface (on the side the joint moves into)
        out.set_transform(plate, c.surface_pose @ _translate(0.0, 0.0, _PLATE_THICKNESS / 2.0))
        arrow = f"{node}/force"
        out.set_object(f"{arrow}/shaft/body",
                       Cylinder(1.0, plan.arrow_radius, plan.arrow_radius),
                       material(ARROW_COLOR))
        out.set_transform(f"{arrow}/shaft/body", _translate(0.0, 0.0, 0.5) @ _rot_x90())
        out.set_object(
            f"{arrow}/head/cone",
            Cylinder(head, radius_top=0.0, radius_bottom=2.0 * plan.arrow_radius),
            material(ARROW_COLOR),
        )
        out.set_transform(f"{arrow}/head/cone",
                          _translate(0.0, 0.0, head / 2.0) @ _rot_x90())
        out.set_transform(arrow, c.arrow_poses[0])
        shaft, head_pos, head_scale = arrow_parts(float(c.arrow_lengths[0]), head)
        out.set_property(f"{arrow}/shaft", "scale", shaft)
        out.set_property(f"{arrow}/head", "position", head_pos)
        out.set_property(f"{arrow}/head", "scale", head_scale)
        if c.point_positions is not None:  # a frame contact: its contact point
            # drawn over the robot (no depth test; transparent objects come after opaque
            # ones): the point sits inside the tool's visual
            out.set_object(f"{node}/point", Sphere(c.point_radius), _over(POINT_COLOR))
            out.set_transform(f"{node}/point", _translate(*c.point_positions[0]))

    # The paths run inside the translucent contact plate (the tool presses into the spring
    # surface), which would veil them.  three.js (r132 in meshcat 0.3.2) draws transparent
    # objects after opaque ones, far to near by their origin: the lines are transparent
    # (at full opacity), drawn without depth test, and their origin is put halfway to the
    # camera (their points relative to it), so that they are drawn over the plate.
    anchor = (np.asarray(plan.camera_target) + np.asarray(plan.camera_position)) / 2.0
    lines = [("actual", "Line", plan.actual_path, ACTUAL_COLOR)]
    if plan.desired_path is not None:
        segments = dashes(plan.desired_path, 1.5 * plan.arrow_radius)
        lines.append(("desired", "LineSegments", segments, DESIRED_COLOR))
    for name, kind, points, color in lines:
        path = f"{ROOT}/tool_path/{name}"
        out.set_object(path, SceneObject(
            Points((points - anchor).T.astype(np.float32)),
            Material("LineBasicMaterial", color, opacity=1.0, transparent=True,
                     extra={"depthTest": False}),
            kind,
        ))
        out.set_transform(path, _translate(*anchor))

    if plan.n_frames < 2:
        return out
    # the keyframes straight from the plan's arrays: frame k at time k, in the order
    # meshcat's Animation would list the clips (nodes in the order first animated)
    fps = plan.fps

    def clip(tracks: list[dict[str, Any]]) -> dict[str, Any]:
        return {"fps": fps, "name": "default", "tracks": tracks}

    clips: list[tuple[str, dict[str, Any]]] = [
        (f"{robot}/{v.name}", clip(transform_tracks(v.poses))) for v in plan.visuals
    ]
    for c in plan.contacts:
        node = f"{ROOT}/contacts/{c.name}"
        shaft, head_pos, head_scale = _arrow_tracks(c.arrow_lengths, head)
        clips.append((f"{node}/force", clip(transform_tracks(c.arrow_poses))))
        clips.append((f"{node}/force/shaft", clip([vector_track("scale", shaft)])))
        clips.append((f"{node}/force/head", clip([vector_track("position", head_pos),
                                                  vector_track("scale", head_scale)])))
        if c.point_positions is not None:
            moves = np.tile(np.eye(4), (plan.n_frames, 1, 1))
            moves[:, :3, 3] = c.point_positions
            clips.append((f"{node}/point", clip(transform_tracks(moves))))
    out.set_animation(clips, play=True, repetitions=1)
    return out


def draw(vis: Any, plan: ReplayPlan, shapes: Sequence[tuple[Any, np.ndarray]]) -> None:
    """Send the scene and its animation (:func:`scene`) to a ``meshcat.Visualizer``.

    Parameters
    ----------
    vis : meshcat.Visualizer
        Connected visualizer.
    plan : ReplayPlan
        What to draw.
    shapes : sequence of (geometry, intrinsic)
        :func:`visual_shapes` of the plan.
    """
    scene(plan, shapes).send(vis)
