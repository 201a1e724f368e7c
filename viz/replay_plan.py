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

The robot's visuals are :mod:`~scara_pin.viz.replay_assets`, the contacts'
specifications and geometry :mod:`~scara_pin.viz.replay_contacts`; this module puts them
together frame by frame.  The run is resampled to a fixed frame rate ``fps`` of
playback, at real time divided by ``speed``.  Nothing here talks to meshcat.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from scara_pin.model import RobotModel, configuration_from_positions, positions_from_configuration
from scara_pin.model.frames import frame_id, point_position

from .replay_assets import (
    MissingMeshWarning,
    PlannedVisual,
    geometry_model,
    node_name,
    resolved_urdf,
)
from .replay_contacts import (
    PlannedContact,
    arrow_lengths,
    contact_forces,
    contact_specs,
    desired_forces,
    frame_surface,
    frames_with_z,
    joint_surface,
    result_field,
    sideways,
)
from .replay_errors import ReplayError

__all__ = [
    "CAMERA_DIRECTION",
    "CAMERA_FOV_DEG",
    "MIN_ARROW_VIEW_DEG",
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
    "view_direction",
]

#: Vertical field of view of meshcat 0.3.2's default camera [deg].
CAMERA_FOV_DEG = 75.0


#: Direction (world, z up) from the camera's target towards the camera.
CAMERA_DIRECTION = (0.9, -1.1, 1.3)


_MAX_PATH_POINTS = 4000


_MAX_FRAMES = 200_000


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


def _positive(value: Any, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ReplayError(f"{name} is {value!r}; expected a positive number") from None
    if not math.isfinite(x) or x <= 0.0:
        raise ReplayError(f"{name} is {value!r}; expected a positive finite number")
    return x


def _check_result(result: Any, model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(result_field(result, "t"), dtype=float)
    q = np.asarray(result_field(result, "q"), dtype=float)
    names = tuple(result_field(result, "joint_names"))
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


def _extent(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre of the points' bounding box, and their largest distance from it."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = (lo + hi) / 2.0
    return centre, float(np.max(np.linalg.norm(points - centre, axis=1)))


def _framing(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre of the points' bounding box, and a camera distance that shows them all."""
    centre, radius = _extent(points)
    return centre, max(radius, 0.15) / math.sin(math.radians(CAMERA_FOV_DEG) / 2.0)


#: Smallest angle between a force arrow and the line from it to the camera [deg].
MIN_ARROW_VIEW_DEG = 60.0


def view_direction(base: np.ndarray, target: np.ndarray, distance: float,
                   arrows: Sequence[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """The camera's direction from ``target``: ``base``, turned away from the arrows'
    lines until every arrow (position, direction) makes at least
    :data:`MIN_ARROW_VIEW_DEG` with the line from it to the camera, so that it is seen
    from the side as an arrow, not end-on as a blob.

    Parameters
    ----------
    base : numpy.ndarray, shape (3,)
        The default direction (:data:`CAMERA_DIRECTION`).
    target : numpy.ndarray, shape (3,)
        The point the camera looks at.
    distance : float
        The camera's distance from ``target``.
    arrows : sequence of (numpy.ndarray, numpy.ndarray)
        Each arrow's typical position and direction while in contact.

    Returns
    -------
    numpy.ndarray, shape (3,)
        A unit vector.
    """
    d = base / np.linalg.norm(base)
    limit = math.cos(math.radians(MIN_ARROW_VIEW_DEG))

    def worst(d: np.ndarray) -> tuple[float, np.ndarray | None]:
        out, which = -1.0, None
        for p, a in arrows:
            n = float(np.linalg.norm(a))
            if n < 1e-12:
                continue
            view = target + distance * d - p
            c = abs(float(view @ a)) / (n * max(float(np.linalg.norm(view)), 1e-12))
            if c > out:
                out, which = c, a / n
        return out, which

    for _ in range(36):  # 5 degrees at a time, at most a half-turn
        c, a = worst(d)
        if a is None or c <= limit:
            break
        axis = np.cross(a, d)  # turn d away from the arrow's line, in their plane
        if np.linalg.norm(axis) < 1e-9:
            axis = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        angle = math.radians(5.0) if d @ a >= 0.0 else -math.radians(5.0)
        d = (d * math.cos(angle) + np.cross(axis, d) * math.sin(angle)
             + axis * (axis @ d) * (1.0 - math.cos(angle)))
        d /= np.linalg.norm(d)
    return d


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
    forces = contact_forces(result, t.shape[0], len(specs))
    wanted = desired_forces(result, t.shape[0], len(specs))
    q_des = _desired_q(result, model, q)
    pm = model.pin_model
    data = pm.createData()
    tool = tool_frame if tool_frame is not None else _default_tool_frame(pm)
    fid = _frame_id(pm, tool)

    times = _frame_times(t, fps, speed)
    q_frames = _resample_q(model, t, q, times)
    f_frames = _resample_columns(t, forces, times)
    fd_frames = _resample_columns(t, wanted, times)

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
            name=f"{g:02d}_{node_name(obj.name)}", geometry=obj.copy(),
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
            surfaces.append(frame_surface(s, contact_points[s["column"]][2], robot_radius))
            continue
        surfaces.append(joint_surface(pm, data, s["joint"], s["d0"], q_frames[0], fid,
                                      tool_pos, joint_rot[s["joint"]]))

    framed = list(robot_points)
    if desired_path is not None:
        framed.append(desired_path)
    for surface_pose, plate, _ in surfaces:  # the plates' corners
        half = np.array(plate) / 2.0
        corners = np.array([[sx * half[0], sy * half[1]] for sx in (-1, 1) for sy in (-1, 1)])
        framed.append(surface_pose[:3, 3] + corners @ surface_pose[:3, :2].T)
    target, distance = _framing(np.concatenate(framed))
    # seen from the camera, no force arrow may point (nearly) at it or away from it
    arrows_seen = []
    for s, (_, _, directions) in zip(specs, surfaces, strict=True):
        touching = f_frames[:, s["column"]] > 0.0
        if touching.any():
            at = tool_pos if "frame" not in s else contact_points[s["column"]][2]
            arrows_seen.append((at[touching].mean(axis=0), directions[touching].mean(axis=0)))
    direction = view_direction(np.asarray(CAMERA_DIRECTION, dtype=float), target, distance,
                               arrows_seen)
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
        arrows = frames_with_z(at + offset * sideways(directions, direction), directions)
        force = f_frames[:, s["column"]]
        common = {
            "name": f"{i}_{node_name(frame if frame is not None else s['joint'])}",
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
