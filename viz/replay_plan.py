"""What a replay shows, frame by frame: poses, contact forces, tool paths and the camera.

:func:`plan_replay` checks a :class:`scara_pin.SimResult` against the
:class:`scara_pin.RobotModel` it was computed with and computes, with Pinocchio on a
Data of its own, everything :mod:`scara_pin.viz.replay_scene` draws:

* the world placement of every visual of the URDF (as Pinocchio reads it, see
  :func:`geometry_model`) at every frame;
* for every unilateral contact ``{"joint": ..., "d0": ..., "k": ...}`` the constraint
  surface, a thin plate through the position of the contact joint's child frame when that
  joint is at ``d0`` (other joints as in the first sample), normal along the joint axis --
  for the SCARA a horizontal plate 0.5 m below the tool tip at d1 = 0 -- and the contact
  force on the robot as an arrow beside the tool tip, along minus the joint axis (the
  surface pushes the tool back): ``arrow_length`` metres for the largest force of the run,
  proportionally shorter for smaller forces but never shorter than a minimum visible
  length while there is contact (:func:`arrow_lengths`), and offset sideways (as seen
  from the camera) so that the tool does not hide it;
* for every frame contact ``{"frame": ..., "offset": ..., "plane_point": ...,
  "normal": ...}`` (a point of a URDF frame against a plane) the plane, a thin square
  plate centred at the projection on the plane of the contact point's initial position,
  sized after the robot's reach; the contact point, a small sphere that follows the frame
  point (:func:`scara_pin.model.frames.point_position`); and the normal force on the robot as
  an arrow beside the contact point, along the plane's outward normal, its length as
  for joint contacts;
* the desired tool path (forward kinematics of the log ``q_des``; NaN entries mean "no
  desired value" and take the actual ``q``) and the actual tool path;
* a camera that frames all of it.

The *tool frame* is by default the last ``BODY`` frame of the Pinocchio model: Pinocchio
lists frames in the URDF's depth-first order, so for a serial chain this is the link at
the end of the chain (``link3`` of the SCARA, ``tool0`` of the UR5, ``panda_hand_tcp``
of the Panda).

The run is resampled to a fixed frame rate ``fps`` of playback, at real time divided by
``speed``.  Nothing here talks to meshcat.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from lxml import etree

from scara_pin.errors import ScaraPinError
from scara_pin.model import RobotModel, configuration_from_positions, positions_from_configuration
from scara_pin.model.frames import ContactPlane, frame_id, point_position
from scara_pin.results import RunMetadata

__all__ = [
    "CAMERA_DIRECTION",
    "CAMERA_FOV_DEG",
    "MissingMeshWarning",
    "PlannedContact",
    "PlannedVisual",
    "ReplayError",
    "ReplayPlan",
    "arrow_lengths",
    "contact_specs",
    "geometry_model",
    "plan_replay",
    "resolved_urdf",
]

#: Vertical field of view of meshcat 0.3.2's default camera [deg].
CAMERA_FOV_DEG = 75.0
#: Direction (world, z up) from the camera's target towards the camera.
CAMERA_DIRECTION = (0.9, -1.1, 1.3)

_MAX_PATH_POINTS = 4000
_MAX_FRAMES = 200_000


class ReplayError(ScaraPinError, ValueError):
    """A result, model or option that cannot be replayed (the message names it)."""


@dataclass
class PlannedVisual:
    """One visual of the robot along the replay.

    Attributes
    ----------
    name : str
        Node name in the scene (unique, no ``/``).
    geometry : pinocchio.GeometryObject
        The visual as Pinocchio loaded it (shape or mesh, mesh path and scale).
    rgba : numpy.ndarray, shape (4,)
        Colour, each channel in [0, 1].
    poses : numpy.ndarray, shape (n_frames, 4, 4)
        World placement at every frame.
    """

    name: str
    geometry: pin.GeometryObject
    rgba: np.ndarray
    poses: np.ndarray


@dataclass
class PlannedContact:
    """One unilateral contact along the replay: a joint spring or a frame contact.

    Attributes
    ----------
    name : str
        Node name in the scene (unique, no ``/``).
    joint : str or None
        The contact joint (None for a frame contact).
    d0 : float or None
        Joint position at which the contact begins (None for a frame contact).
    k : float or None
        Stiffness, if known.
    column : int
        Column of ``result.contact_force``.
    surface_pose : numpy.ndarray, shape (4, 4)
        Centre of the plate; z into the surface: along the joint axis, or for a frame
        contact minus the plane's normal (x, y the plane's tangents ``t1``, ``-t2``).
    surface_size : tuple of float
        Plate size along the pose's x and y axes [m].
    force : numpy.ndarray, shape (n_frames,)
        Contact force at every frame [N] (a frame contact's normal force).
    desired_force : numpy.ndarray, shape (n_frames,)
        Desired force at every frame (``logs["f_des"]``; NaN where there is none) [N].
    arrow_poses : numpy.ndarray, shape (n_frames, 4, 4)
        Arrow placement (its tail) beside the tool, or beside the contact point for a
        frame contact; z along the force on the robot.
    arrow_lengths : numpy.ndarray, shape (n_frames,)
        Arrow length at every frame [m] (:func:`arrow_lengths`).
    frame : str or None
        The frame of a frame contact (None for a joint spring).
    offset : numpy.ndarray or None, shape (3,)
        The contact point in the frame's coordinates [m].
    plane_point : numpy.ndarray or None, shape (3,)
        A point of the plane [m].
    normal : numpy.ndarray or None, shape (3,)
        The plane's outward unit normal.
    damping : float or None
        Normal damping, if known.
    point_positions : numpy.ndarray or None, shape (n_frames, 3)
        World position of the contact point at every frame
        (:func:`scara_pin.model.frames.point_position`).
    point_radius : float
        Radius of the sphere drawn at the contact point [m] (0 for a joint spring).
    """

    name: str
    joint: str | None
    d0: float | None
    k: float | None
    column: int
    surface_pose: np.ndarray
    surface_size: tuple[float, float]
    force: np.ndarray
    desired_force: np.ndarray
    arrow_poses: np.ndarray
    arrow_lengths: np.ndarray
    frame: str | None = None
    offset: np.ndarray | None = None
    plane_point: np.ndarray | None = None
    normal: np.ndarray | None = None
    damping: float | None = None
    point_positions: np.ndarray | None = None
    point_radius: float = 0.0

    @property
    def is_frame_contact(self) -> bool:
        """Whether this is a frame contact (a frame point against a plane)."""
        return self.frame is not None

    @property
    def label(self) -> str:
        """What the contact acts on: the joint or the frame name."""
        return str(self.frame if self.frame is not None else self.joint)

    def describe(self) -> dict[str, Any]:
        """The contact as :func:`contact_specs` gives it.

        Returns
        -------
        dict
            ``{"joint", "d0", "k", "column"}`` for a joint spring, ``{"frame", "offset",
            "plane_point", "normal", "k", "damping", "column"}`` (lists of float) for a
            frame contact.
        """
        if self.frame is None:
            return {"joint": self.joint, "d0": self.d0, "k": self.k, "column": self.column}
        return {"frame": self.frame, "offset": _as_list(self.offset),
                "plane_point": _as_list(self.plane_point), "normal": _as_list(self.normal),
                "k": self.k, "damping": self.damping, "column": self.column}


def _as_list(a: np.ndarray | None) -> list[float]:
    return [] if a is None else [float(x) for x in a]


@dataclass
class ReplayPlan:
    """Everything a replay draws, in world coordinates (z up).

    Attributes
    ----------
    frame_times : numpy.ndarray, shape (n_frames,)
        Simulated time of each frame [s].
    fps : float
        Playback frame rate [1/s].
    speed : float
        Playback speed (1 = real time).
    tool_frame : str
        Name of the Pinocchio frame used as the tool.
    visuals : list of PlannedVisual
    contacts : list of PlannedContact
    tool_positions : numpy.ndarray, shape (n_frames, 3)
        Tool position at every frame.
    desired_path : numpy.ndarray or None, shape (M, 3)
        Desired tool path (None without a ``q_des`` log).
    actual_path : numpy.ndarray, shape (M, 3)
        Actual tool path.
    camera_position : numpy.ndarray, shape (3,)
    camera_target : numpy.ndarray, shape (3,)
        The point the camera looks at (the orbit centre of the HTML viewer).
    arrow_scale : float
        Arrow length per unit of contact force [m/N].
    arrow_radius : float
        Radius of the arrow's shaft [m].
    arrow_head : float
        Height of the arrow's full-size head [m].
    arrow_min_length : float
        Shortest arrow drawn while there is contact [m].
    arrow_offset : float
        Distance of the arrow from the tool frame's origin, sideways [m].
    """

    frame_times: np.ndarray
    fps: float
    speed: float
    tool_frame: str
    visuals: list[PlannedVisual]
    contacts: list[PlannedContact]
    tool_positions: np.ndarray
    desired_path: np.ndarray | None
    actual_path: np.ndarray
    camera_position: np.ndarray
    camera_target: np.ndarray
    arrow_scale: float
    arrow_radius: float
    arrow_head: float
    arrow_min_length: float
    arrow_offset: float

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.frame_times.shape[0])

    @property
    def duration(self) -> float:
        """Playback duration [s], what the browser plays: ``(n_frames - 1) / fps``."""
        return (self.n_frames - 1) / self.fps


# ---------------------------------------------------------------------------- inputs
def _field(result: Any, name: str) -> Any:
    value = getattr(result, name, None)
    if value is None:
        raise ReplayError(
            f"the result has no field '{name}'; expected a scara_pin.SimResult with t, q, "
            "joint_names (and contact_force when contacts are drawn)"
        )
    return value


def _positive(value: Any, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ReplayError(f"{name} is {value!r}; expected a positive number") from None
    if not math.isfinite(x) or x <= 0.0:
        raise ReplayError(f"{name} is {value!r}; expected a positive finite number")
    return x


def _check_result(result: Any, model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(_field(result, "t"), dtype=float)
    q = np.asarray(_field(result, "q"), dtype=float)
    names = tuple(_field(result, "joint_names"))
    if names != tuple(model.joint_names):
        raise ReplayError(
            f"result.joint_names {list(names)} do not match the joints of model "
            f"'{model.name}' {list(model.joint_names)}; replay a result with the model it "
            "was computed with"
        )
    if t.ndim != 1 or t.shape[0] == 0:
        raise ReplayError(f"result.t has shape {t.shape}; expected (N,) with N >= 1")
    n = t.shape[0]
    if q.shape != (n, model.nq):
        raise ReplayError(f"result.q has shape {q.shape}; expected ({n}, {model.nq})")
    if not np.all(np.isfinite(t)):
        raise ReplayError(f"result.t[{int(np.flatnonzero(~np.isfinite(t))[0])}] is not finite")
    if np.any(np.diff(t) < 0.0):
        k = int(np.flatnonzero(np.diff(t) < 0.0)[0])
        raise ReplayError(
            f"result.t decreases at sample {k + 1} ({t[k]} -> {t[k + 1]}); expected "
            "non-decreasing times"
        )
    if not np.all(np.isfinite(q)):
        row, col = (int(i[0]) for i in np.nonzero(~np.isfinite(q)))
        raise ReplayError(
            f"result.q[{row}, {col}] is {q[row, col]} (t = {t[row]:g}); expected finite "
            "configurations"
        )
    return t, q


def contact_specs(
    result: Any,
    model: RobotModel,
    contacts: Sequence[Mapping[str, Any]] | Mapping[str, Any] | None,
) -> list[dict[str, Any]]:
    """The contacts to draw, checked against the model.

    Parameters
    ----------
    result : SimResult
        Its ``metadata.contacts`` are used when ``contacts`` is None.
    model : RobotModel
        The robot (the contact joints must be its single-DOF joints, the contact frames
        its frames).
    contacts : sequence of mapping, mapping or None
        One per column of ``contact_force``; a single mapping is one contact.  A joint
        spring is ``{"joint": "d1", "d0": 0.5, "k": 500.0}``; a frame contact
        ``{"frame": "tool0", "plane_point": [x, y, z], "normal": [0, 0, 1]}``, optionally
        with ``"offset"`` (the point in the frame, default its origin), ``"k"`` and
        ``"damping"`` -- as :meth:`scara_pin.plant.FrameContact.describe` writes it.

    Returns
    -------
    list of dict
        ``{"joint", "d0", "k", "column"}`` per joint spring, ``{"frame", "offset",
        "plane_point", "normal", "k", "damping", "column"}`` per frame contact (vectors as
        lists of float, the normal of unit length; ``k`` and ``damping`` None if not
        given).

    Raises
    ------
    ReplayError
        A contact that is not a mapping, has neither ``joint`` and ``d0`` nor ``frame``,
        ``plane_point`` and ``normal``, names an unknown or multi-DOF joint or a frame the
        model does not have (the message lists the frames), or has a non-finite ``d0``, a
        point that is not three finite numbers or a zero normal.
    """
    if contacts is None:
        meta = getattr(result, "metadata", None)
        contacts = list(meta.contacts) if isinstance(meta, RunMetadata) else []
        source = "result.metadata.contacts"
    else:
        source = "contacts"
    if isinstance(contacts, Mapping):
        contacts = [contacts]
    specs = []
    for i, c in enumerate(contacts):
        where = f"{source}[{i}]"
        if not isinstance(c, Mapping):
            raise ReplayError(
                f"{where} is {c!r}; expected a mapping like {{'joint': 'd1', 'd0': 0.5}} or "
                "{'frame': 'tool0', 'plane_point': [0, 0, 0], 'normal': [0, 0, 1]}"
            )
        if "frame" in c and "joint" not in c:
            specs.append(_frame_spec(c, model, where, i))
            continue
        if "joint" not in c or "d0" not in c:
            missing = [k for k in ("joint", "d0") if k not in c]
            raise ReplayError(
                f"{where} lacks {missing}; expected keys 'joint' and 'd0' (a joint spring), "
                "or 'frame', 'plane_point' and 'normal' (a frame contact)"
            )
        joint = c["joint"]
        if joint not in model.joint_names:
            raise ReplayError(
                f"{where}: joint {joint!r} is not a joint of '{model.name}'; joints are "
                f"{list(model.joint_names)}"
            )
        jid = model.pin_model.getJointId(joint)
        if model.pin_model.joints[jid].nq != 1 or model.pin_model.joints[jid].nv != 1:
            raise ReplayError(
                f"{where}: joint {joint!r} is not a single-DOF joint; expected a prismatic "
                "or revolute contact joint"
            )
        d0 = c["d0"]
        if isinstance(d0, bool) or not isinstance(d0, int | float | np.integer | np.floating):
            raise ReplayError(f"{where}: d0 is {d0!r}; expected a number")
        if not math.isfinite(float(d0)):
            raise ReplayError(f"{where}: d0 is {d0!r}; expected a finite number")
        k = c.get("k")
        specs.append(
            {"joint": str(joint), "d0": float(d0), "k": None if k is None else float(k),
             "column": i}
        )
    return specs


def _optional_number(c: Mapping[str, Any], key: str, where: str) -> float | None:
    value = c.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ReplayError(f"{where}: {key} is {value!r}; expected a number")
    if not math.isfinite(float(value)):
        raise ReplayError(f"{where}: {key} is {value!r}; expected a finite number")
    return float(value)


def _three(value: Any, where: str, key: str) -> np.ndarray:
    """Three finite numbers, or a ReplayError naming ``key``."""
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ReplayError(f"{where}: {key} is {value!r}; expected 3 finite numbers")
    return arr


def _frame_spec(c: Mapping[str, Any], model: RobotModel, where: str, column: int) -> dict:
    """A frame contact of :func:`contact_specs`, checked against the model."""
    missing = [k for k in ("plane_point", "normal") if k not in c]
    if missing:
        raise ReplayError(
            f"{where} lacks {missing}; expected keys 'frame', 'plane_point' and 'normal' "
            "(and optionally 'offset') for a frame contact"
        )
    frame = c["frame"]
    pm = model.pin_model
    if not isinstance(frame, str) or not pm.existFrame(frame):
        names = [str(f.name) for f in pm.frames if f.name != "universe"]
        raise ReplayError(
            f"{where}: frame {frame!r} is not a frame of '{model.name}'; frames are {names}"
        )
    offset = np.zeros(3) if c.get("offset") is None else _three(c["offset"], where, "offset")
    point = _three(c["plane_point"], where, "plane_point")
    normal = _three(c["normal"], where, "normal")
    if not float(np.linalg.norm(normal)) > 1e-12:
        raise ReplayError(
            f"{where}: normal {normal.tolist()} is zero; expected the plane's outward normal"
        )
    plane = ContactPlane(point, normal)
    return {
        "frame": frame,
        "offset": [float(x) for x in offset],
        "plane_point": [float(x) for x in plane.point],
        "normal": [float(x) for x in plane.normal],
        "k": _optional_number(c, "k", where),
        "damping": _optional_number(c, "damping", where),
        "column": column,
    }


def _contact_forces(result: Any, n: int, n_contacts: int) -> np.ndarray:
    if n_contacts == 0:
        return np.zeros((n, 0))
    f = np.asarray(_field(result, "contact_force"), dtype=float)
    if f.ndim == 1:
        f = f[:, None]
    if f.ndim != 2 or f.shape[0] != n or f.shape[1] < n_contacts:
        raise ReplayError(
            f"result.contact_force has shape {f.shape}; expected ({n}, nc) with nc >= "
            f"{n_contacts}, one column per contact"
        )
    return np.nan_to_num(f[:, :n_contacts], nan=0.0)


def _desired_forces(result: Any, n: int, n_contacts: int) -> np.ndarray:
    logs = getattr(result, "logs", None) or {}
    if n_contacts == 0 or "f_des" not in logs:
        return np.full((n, n_contacts), np.nan)
    f = np.asarray(logs["f_des"], dtype=float)
    if f.ndim == 1:
        f = f[:, None]
    if f.ndim != 2 or f.shape[0] != n or f.shape[1] < n_contacts:
        raise ReplayError(
            f"result.logs['f_des'] has shape {f.shape}; expected ({n}, nc) with nc >= "
            f"{n_contacts}, one desired force per contact (NaN for 'none')"
        )
    return f[:, :n_contacts]


def arrow_lengths(force: np.ndarray, scale: float, min_length: float) -> np.ndarray:
    """Arrow length of each contact force: proportional, but visible whenever it is not 0.

    Parameters
    ----------
    force : numpy.ndarray
        Contact forces [N].
    scale : float
        Length per unit of force [m/N].
    min_length : float
        Shortest arrow drawn for a non-zero force [m].

    Returns
    -------
    numpy.ndarray
        ``max(|force| * scale, min_length)`` where ``force != 0``, else 0 (no contact).
    """
    f = np.abs(np.asarray(force, dtype=float))
    return np.where(f > 0.0, np.maximum(f * scale, min_length), 0.0)


def _desired_q(result: Any, model: RobotModel, q: np.ndarray) -> np.ndarray | None:
    """The desired configurations: ``q_des`` is one position per joint (NaN: the actual)."""
    logs = getattr(result, "logs", None) or {}
    if "q_des" not in logs:
        return None
    q_des = np.asarray(logs["q_des"], dtype=float)
    expected = (q.shape[0], model.nv)
    if q_des.shape != expected:
        raise ReplayError(
            f"result.logs['q_des'] has shape {q_des.shape}; expected {expected} (one desired "
            "position per joint and sample, NaN for 'none')"
        )
    if not model.has_continuous:  # positions are the configuration itself
        return np.where(np.isnan(q_des), q, q_des)
    first, continuous = model.configuration_indices, model.continuous_joints
    actual = positions_from_configuration(q, first, continuous)
    wanted = np.where(np.isnan(q_des), actual, q_des)
    return configuration_from_positions(wanted, first, continuous, model.nq)


# ---------------------------------------------------------------------------- resampling
def _frame_times(t: np.ndarray, fps: float, speed: float) -> np.ndarray:
    span = float(t[-1] - t[0])
    # enough frames to reach the end of the run (the last one is clipped to t[-1])
    n = math.ceil(span / speed * fps - 1e-9) + 1
    if n > _MAX_FRAMES:
        raise ReplayError(
            f"{n} frames for {span:g} s at fps={fps:g} and speed={speed:g}; expected at most "
            f"{_MAX_FRAMES} (lower fps or raise speed)"
        )
    times = t[0] + np.arange(n) * (speed / fps)
    return np.minimum(times, t[-1])


def _resample_q(model: RobotModel, t: np.ndarray, q: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Configurations at ``times``, by ``pinocchio.interpolate`` between neighbours."""
    if t.shape[0] == 1:
        return np.repeat(q[:1], times.shape[0], axis=0)
    idx = np.clip(np.searchsorted(t, times, side="right") - 1, 0, t.shape[0] - 2)
    out = np.empty((times.shape[0], q.shape[1]))
    for k, (i, ts) in enumerate(zip(idx, times, strict=True)):
        dt = t[i + 1] - t[i]
        alpha = 0.0 if dt <= 0.0 else min(1.0, max(0.0, (ts - t[i]) / dt))
        out[k] = pin.interpolate(model.pin_model, q[i], q[i + 1], alpha)
    return out


def _resample_columns(t: np.ndarray, x: np.ndarray, times: np.ndarray) -> np.ndarray:
    if x.shape[1] == 0:
        return np.zeros((times.shape[0], 0))
    if t.shape[0] == 1:
        return np.repeat(x[:1], times.shape[0], axis=0)
    return np.column_stack([np.interp(times, t, x[:, j]) for j in range(x.shape[1])])


# ---------------------------------------------------------------------------- the robot
def _default_tool_frame(model: pin.Model) -> str:
    for frame in reversed(list(model.frames)):
        if frame.type == pin.FrameType.BODY:
            return str(frame.name)
    return str(model.frames[len(model.frames) - 1].name)


def _frame_id(model: pin.Model, name: str) -> int:
    names = [str(f.name) for f in model.frames]
    if name not in names:
        raise ReplayError(
            f"tool_frame {name!r} is not a frame of the model; frames are {names}"
        )
    # a link and its joint may share a name: prefer the BODY frame
    for i, f in enumerate(model.frames):
        if f.name == name and f.type == pin.FrameType.BODY:
            return i
    return names.index(name)


def _resolved_root(model: RobotModel) -> tuple[Any, dict[Any, str]]:
    """The URDF as an lxml tree with relative mesh filenames joined to ``base_dir``, and the
    original filename of every mesh element."""
    root = etree.fromstring(model.to_urdf().encode("utf-8"))
    original: dict[Any, str] = {}
    for mesh in root.iter("mesh"):
        name = mesh.get("filename")
        if not name:
            continue
        original[mesh] = name
        if model.base_dir is not None and "://" not in name and not Path(name).is_absolute():
            mesh.set("filename", str(Path(model.base_dir) / name))
    return root, original


def resolved_urdf(model: RobotModel) -> str:
    """The model's URDF text with relative mesh filenames made paths under ``base_dir``.

    A mesh ``filename`` with no scheme (``package://``, ``file://``, ...) and not absolute
    is relative to the folder of the URDF file (``model.base_dir``); joining it here makes
    the replay independent of the working directory and of ``package_dirs``.  The text is
    returned unchanged when the model has no ``base_dir`` or no relative mesh path.

    Parameters
    ----------
    model : RobotModel

    Returns
    -------
    str
        URDF text.
    """
    text = model.to_urdf()
    root, original = _resolved_root(model)
    if all(mesh.get("filename") == name for mesh, name in original.items()):
        return text
    return etree.tostring(root, encoding="unicode")


class MissingMeshWarning(UserWarning):
    """A mesh file of the robot's visuals that cannot be found or read.

    The replay draws the robot without that visual; the message names the mesh, its link
    and where it was looked for.
    """


def _where_looked(name: str, resolved: str, model: RobotModel) -> str:
    """Where Pinocchio looks for the mesh ``name`` (as the URDF writes it), for messages."""
    if name.startswith("package://"):
        dirs = [str(d) for d in model.package_dirs]
        ros = os.environ.get("ROS_PACKAGE_PATH")
        extra = f" and $ROS_PACKAGE_PATH ({ros})" if ros else ""
        return f"as '{name[len('package://'):]}' under the package_dirs {dirs}{extra}"
    if "://" in name or Path(name).is_absolute():
        return f"at '{resolved}'"
    if model.base_dir is None:
        return ("nowhere: the path is relative and the model records no base_dir (the "
                "folder of its URDF file) to resolve it against")
    return f"at '{resolved}' (relative to base_dir '{model.base_dir}', the URDF's folder)"


def _load_problem(visual: Any, dirs: list[str]) -> str | None:
    """Why Pinocchio cannot load this ``<visual>`` on its own, or None if it can."""
    probe = etree.Element("robot", name="probe")
    link = etree.SubElement(probe, "link", name="probe")
    copy = etree.fromstring(etree.tostring(visual))
    for material in copy.findall("material"):  # may name a material of the whole robot
        copy.remove(material)
    link.append(copy)
    text = etree.tostring(probe, encoding="unicode")
    try:
        pin.buildGeomFromUrdfString(pin.buildModelFromXML(text), text,
                                    pin.GeometryType.VISUAL, package_dirs=dirs)
    except (ValueError, RuntimeError) as exc:
        message = " ".join(str(exc).split())
        if "could not be found" in message or "Unable to open file" in message:
            return "no such file"
        return message if len(message) <= 300 else message[:297] + "..."
    return None


def _build_geometry(model: RobotModel, urdf: str, dirs: list[str]) -> pin.GeometryModel:
    return pin.buildGeomFromUrdfString(model.pin_model, urdf, pin.GeometryType.VISUAL,
                                       package_dirs=dirs)


def geometry_model(model: RobotModel) -> pin.GeometryModel:
    """The visual geometry of the model's URDF, as Pinocchio loads it.

    ``package://`` mesh paths are resolved against ``model.package_dirs`` (each a folder
    that contains the package), relative paths against ``model.base_dir``
    (:func:`resolved_urdf`).  A visual whose mesh file cannot be found or read is left
    out, with a :class:`MissingMeshWarning` naming the mesh, its link and where it was
    looked for: a finished run still replays, without that part of the robot.

    Parameters
    ----------
    model : RobotModel

    Returns
    -------
    pinocchio.GeometryModel

    Warns
    -----
    MissingMeshWarning
        For every visual left out.

    Raises
    ------
    ReplayError
        The visual geometry cannot be loaded for another reason than its mesh files.
    """
    dirs = [str(d) for d in model.package_dirs]
    root, original = _resolved_root(model)
    try:
        return _build_geometry(model, etree.tostring(root, encoding="unicode"), dirs)
    except (ValueError, RuntimeError) as exc:
        first = exc
    dropped = 0
    for visual in list(root.iter("visual")):
        mesh = visual.find("geometry/mesh")
        if mesh is None or mesh not in original:
            continue
        problem = _load_problem(visual, dirs)
        if problem is None:
            continue
        link = visual.getparent()
        link.remove(visual)
        dropped += 1
        where = _where_looked(original[mesh], mesh.get("filename"), model)
        warnings.warn(
            f"mesh '{original[mesh]}' of link '{link.get('name')}' of '{model.name}' could "
            f"not be loaded ({problem}); it was looked for {where}; the replay draws the "
            "robot without this visual",
            MissingMeshWarning, stacklevel=2,
        )
    try:
        if dropped:
            return _build_geometry(model, etree.tostring(root, encoding="unicode"), dirs)
    except (ValueError, RuntimeError) as exc:
        first = exc
    raise ReplayError(
        f"the visual geometry of '{model.name}' could not be loaded: {first} (package:// "
        f"paths are resolved against package_dirs {dirs}, relative paths against "
        f"base_dir {model.base_dir!r}, the folder of the URDF file)"
    ) from None


def _joint_axis_local(model: pin.Model, jid: int) -> np.ndarray:
    """Unit axis of a single-DOF joint in its own frame (translation axis if prismatic)."""
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    J = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.LOCAL)
    s = np.array(J[:, model.joints[jid].idx_v])
    lin, ang = s[:3], s[3:]
    axis = ang if np.linalg.norm(ang) > 1e-12 else lin
    return axis / np.linalg.norm(axis)


def _frame_with_z(origin: np.ndarray, z: np.ndarray) -> np.ndarray:
    """A homogeneous transform at ``origin`` whose z axis is the unit vector ``z``."""
    z = z / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, origin
    return T


def _sideways(z: np.ndarray, view: np.ndarray) -> np.ndarray:
    """Unit vector normal to ``z`` and to the viewing direction ``view`` (any normal to
    ``z`` if the two are parallel)."""
    side = np.cross(z, view)
    norm = np.linalg.norm(side)
    if norm < 1e-9:
        return _frame_with_z(np.zeros(3), z)[:3, 0]
    return side / norm


def _frame_surface(
    spec: Mapping[str, Any], positions: np.ndarray, robot_radius: float
) -> tuple[np.ndarray, tuple[float, float], np.ndarray]:
    """Plate pose and size, and the force directions, of a frame contact.

    The plate is square, centred at the projection on the plane of the contact point's
    first position, z into the surface (minus the normal), x and y the plane's tangents
    ``t1`` and ``-t2``; its side is the robot's radius, but at least 0.3 m and enough for
    the contact point's path with 0.12 m to spare.  The force on the robot is along the
    normal.
    """
    plane = ContactPlane(spec["plane_point"], spec["normal"])
    n = plane.normal
    centre = positions[0] - (n @ (positions[0] - plane.point)) * n
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2] = plane.tangents[0], -plane.tangents[1], -n
    pose[:3, 3] = centre
    rel = (positions - centre) @ plane.tangents.T
    spread = 2.0 * float(np.max(np.abs(rel))) + 0.24
    side = max(0.3, robot_radius, spread)
    return pose, (side, side), np.tile(n, (positions.shape[0], 1))


def _safe(name: str) -> str:
    return name.replace("/", "_") or "_"


def _extent(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre of the points' bounding box, and their largest distance from it."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = (lo + hi) / 2.0
    return centre, float(np.max(np.linalg.norm(points - centre, axis=1)))


def _framing(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre of the points' bounding box, and a camera distance that shows them all."""
    centre, radius = _extent(points)
    return centre, max(radius, 0.15) / math.sin(math.radians(CAMERA_FOV_DEG) / 2.0)


# ---------------------------------------------------------------------------- the plan
def plan_replay(
    result: Any,
    model: RobotModel,
    *,
    speed: float = 1.0,
    fps: float = 30.0,
    contacts: Sequence[Mapping[str, Any]] | Mapping[str, Any] | None = None,
    tool_frame: str | None = None,
    arrow_length: float = 0.3,
) -> ReplayPlan:
    """Everything to draw, computed with Pinocchio on a Data of its own.

    Parameters
    ----------
    result : SimResult
        The run (``t``, ``q``, ``joint_names``, ``contact_force``, ``logs["q_des"]``,
        ``metadata.contacts``).
    model : RobotModel
        The robot the run was computed with.
    speed : float, optional
        Playback speed; 1 is real time.
    fps : float, optional
        Frames per second of playback.
    contacts : sequence of mapping, mapping or None, optional
        The contacts (see :func:`contact_specs`); default ``result.metadata.contacts``.
    tool_frame : str, optional
        Pinocchio frame of the tool; default the last ``BODY`` frame.
    arrow_length : float, optional
        Arrow length [m] at the largest contact force of the run.

    Returns
    -------
    ReplayPlan

    Raises
    ------
    ReplayError
        A missing or malformed result field, a joint-name mismatch, an unknown tool frame,
        contact joint or contact frame, a malformed contact plane, a bad option.
    """
    speed = _positive(speed, "speed")
    fps = _positive(fps, "fps")
    arrow_length = _positive(arrow_length, "arrow_length")
    t, q = _check_result(result, model)
    specs = contact_specs(result, model, contacts)
    forces = _contact_forces(result, t.shape[0], len(specs))
    desired_forces = _desired_forces(result, t.shape[0], len(specs))
    q_des = _desired_q(result, model, q)
    pm = model.pin_model
    data = pm.createData()
    tool = tool_frame if tool_frame is not None else _default_tool_frame(pm)
    fid = _frame_id(pm, tool)

    times = _frame_times(t, fps, speed)
    q_frames = _resample_q(model, t, q, times)
    f_frames = _resample_columns(t, forces, times)
    fd_frames = _resample_columns(t, desired_forces, times)

    gmodel = geometry_model(model)
    gdata = pin.GeometryData(gmodel)
    n = times.shape[0]
    poses = np.empty((gmodel.ngeoms, n, 4, 4))
    tool_pos = np.empty((n, 3))
    joint_rot = {s["joint"]: np.empty((n, 3, 3)) for s in specs if "joint" in s}
    joint_origins = np.empty((n, pm.njoints, 3))
    # frame contacts: the contact point at every frame (the plant's frame index)
    contact_points = {
        s["column"]: (frame_id(pm, s["frame"]), np.asarray(s["offset"]), np.empty((n, 3)))
        for s in specs if "frame" in s
    }
    for k in range(n):
        pin.forwardKinematics(pm, data, q_frames[k])
        pin.updateFramePlacements(pm, data)
        pin.updateGeometryPlacements(pm, data, gmodel, gdata)
        for g in range(gmodel.ngeoms):
            poses[g, k] = gdata.oMg[g].homogeneous
        tool_pos[k] = data.oMf[fid].translation
        for name, rots in joint_rot.items():
            rots[k] = data.oMi[pm.getJointId(name)].rotation
        for j in range(pm.njoints):
            joint_origins[k, j] = data.oMi[j].translation
        for cfid, r_off, out in contact_points.values():
            out[k] = point_position(pm, data, q_frames[k], cfid, r_off)

    visuals = [
        PlannedVisual(
            name=f"{g:02d}_{_safe(obj.name)}", geometry=obj.copy(),
            rgba=np.clip(np.asarray(obj.meshColor, dtype=float), 0.0, 1.0), poses=poses[g],
        )
        for g, obj in enumerate(gmodel.geometryObjects)
    ]

    # paths: forward kinematics on the samples of the result (thinned)
    stride = max(1, math.ceil(t.shape[0] / _MAX_PATH_POINTS))
    rows = np.arange(0, t.shape[0], stride)
    if rows[-1] != t.shape[0] - 1:
        rows = np.append(rows, t.shape[0] - 1)

    def tool_path(configs: np.ndarray) -> np.ndarray:
        out = np.empty((rows.shape[0], 3))
        for j, r in enumerate(rows):
            pin.forwardKinematics(pm, data, configs[r])
            out[j] = pin.updateFramePlacement(pm, data, fid).translation
        return out

    actual_path = tool_path(q)
    desired_path = None if q_des is None else tool_path(q_des)

    # the robot's extent sizes the frame contacts' plates
    robot_points = [joint_origins.reshape(-1, 3), tool_pos, actual_path,
                    *(out for _, _, out in contact_points.values())]
    robot_radius = _extent(np.concatenate(robot_points))[1]

    surfaces = []
    for s in specs:
        if "frame" in s:
            surfaces.append(_frame_surface(s, contact_points[s["column"]][2], robot_radius))
            continue
        jid = pm.getJointId(s["joint"])
        axis_local = _joint_axis_local(pm, jid)
        q_ref = q_frames[0].copy()
        q_ref[pm.joints[jid].idx_q] = s["d0"]
        pin.forwardKinematics(pm, data, q_ref)
        oMi = data.oMi[jid]
        normal = oMi.rotation @ axis_local
        origin = np.array(oMi.translation)
        surface_pose = _frame_with_z(origin, normal)
        # a rectangle around the tool path, in the plane's own axes
        rel = (tool_pos - origin) @ surface_pose[:3, :2]
        lo, hi = rel.min(axis=0) - 0.12, rel.max(axis=0) + 0.12
        surface_pose[:3, 3] = origin + surface_pose[:3, :2] @ ((lo + hi) / 2.0)
        size = np.maximum(hi - lo, 0.3)
        # the force on the robot opposes the joint's motion into the surface
        directions = -np.einsum("kij,j->ki", joint_rot[s["joint"]], axis_local)
        surfaces.append((surface_pose, (float(size[0]), float(size[1])), directions))

    framed = list(robot_points)
    if desired_path is not None:
        framed.append(desired_path)
    for surface_pose, plate, _ in surfaces:  # the plates' corners
        half = np.array(plate) / 2.0
        corners = np.array([[sx * half[0], sy * half[1]] for sx in (-1, 1) for sy in (-1, 1)])
        framed.append(surface_pose[:3, 3] + corners @ surface_pose[:3, :2].T)
    target, distance = _framing(np.concatenate(framed))
    direction = np.asarray(CAMERA_DIRECTION) / np.linalg.norm(CAMERA_DIRECTION)
    reach = float(np.max(np.linalg.norm(np.concatenate(framed), axis=1)))

    # the arrows: proportional to the force, never shorter than a visible minimum while
    # there is contact, beside the tool (sideways as seen from the camera) not inside it;
    # a frame contact's arrow beside its contact point
    radius = max(0.004, 0.015 * max(reach, 0.3))
    head = 4.0 * radius
    min_length = min(arrow_length, max(0.25 * arrow_length, 2.0 * head))
    offset = 4.0 * radius
    fmax = float(np.max(np.abs(f_frames))) if f_frames.size else 0.0
    arrow_scale = arrow_length / fmax if fmax > 0.0 else 0.0
    contact_plans = []
    for i, (s, (surface_pose, plate, directions)) in enumerate(zip(specs, surfaces,
                                                                   strict=True)):
        frame = s.get("frame")
        at = tool_pos if frame is None else contact_points[s["column"]][2]
        arrows = np.stack([
            _frame_with_z(p + offset * _sideways(d, direction), d)
            for p, d in zip(at, directions, strict=True)
        ])
        force = f_frames[:, s["column"]]
        common = {
            "name": f"{i}_{_safe(frame if frame is not None else s['joint'])}",
            "k": s["k"], "column": s["column"], "surface_pose": surface_pose,
            "surface_size": plate, "force": force,
            "desired_force": fd_frames[:, s["column"]], "arrow_poses": arrows,
            "arrow_lengths": arrow_lengths(force, arrow_scale, min_length),
        }
        if frame is None:
            contact_plans.append(PlannedContact(joint=s["joint"], d0=s["d0"], **common))
        else:
            contact_plans.append(PlannedContact(
                joint=None, d0=None, frame=frame, offset=np.asarray(s["offset"]),
                plane_point=np.asarray(s["plane_point"]), normal=np.asarray(s["normal"]),
                damping=s["damping"], point_positions=at, point_radius=1.5 * radius,
                **common,
            ))

    return ReplayPlan(
        frame_times=times, fps=fps, speed=speed, tool_frame=str(pm.frames[fid].name),
        visuals=visuals, contacts=contact_plans, tool_positions=tool_pos,
        desired_path=desired_path, actual_path=actual_path,
        camera_position=target + direction * distance, camera_target=target,
        arrow_scale=arrow_scale, arrow_radius=radius, arrow_head=head,
        arrow_min_length=min_length, arrow_offset=offset,
    )
