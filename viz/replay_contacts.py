"""The contacts of a replay: which to draw (:func:`contact_specs`, checked against the
model), their forces, and where each surface, contact point and force arrow goes.

A joint spring ``{"joint", "d0", "k"}`` is drawn as a plate through the contact joint's
child frame with the joint at ``d0``, normal along the joint's axis in the world (a
tilted slide gets a tilted plate), placed around where the tool meets it; a frame
contact as a square plate in its plane.  The force on the robot is an arrow beside the
tool (or the contact point), its length from :func:`arrow_lengths`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from scara_pin.model import RobotModel
from scara_pin.model.frames import ContactPlane
from scara_pin.results import RunMetadata

from .replay_errors import ReplayError

__all__ = ["PlannedContact", "arrow_lengths", "contact_specs"]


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


def result_field(result: Any, name: str) -> Any:
    value = getattr(result, name, None)
    if value is None:
        raise ReplayError(
            f"the result has no field '{name}'; expected a scara_pin.SimResult with t, q, "
            "joint_names (and contact_force when contacts are drawn)"
        )
    return value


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


def contact_forces(result: Any, n: int, n_contacts: int) -> np.ndarray:
    if n_contacts == 0:
        return np.zeros((n, 0))
    f = np.asarray(result_field(result, "contact_force"), dtype=float)
    if f.ndim == 1:
        f = f[:, None]
    if f.ndim != 2 or f.shape[0] != n or f.shape[1] < n_contacts:
        raise ReplayError(
            f"result.contact_force has shape {f.shape}; expected ({n}, nc) with nc >= "
            f"{n_contacts}, one column per contact"
        )
    return np.nan_to_num(f[:, :n_contacts], nan=0.0)


def desired_forces(result: Any, n: int, n_contacts: int) -> np.ndarray:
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


def joint_axis_local(model: pin.Model, jid: int) -> np.ndarray:
    """Unit axis of a single-DOF joint in its own frame (translation axis if prismatic)."""
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    J = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.LOCAL)
    s = np.asarray(J).reshape(6, -1)[:, model.joints[jid].idx_v]  # (6,) when nv = 1
    lin, ang = s[:3], s[3:]
    axis = ang if np.linalg.norm(ang) > 1e-12 else lin
    return axis / np.linalg.norm(axis)


def frames_with_z(origins: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Homogeneous transforms, one per row: at ``origins[i]``, their z axis the unit
    vector along ``z[i]``; shape ``(n, 4, 4)`` from ``(n, 3)`` and ``(n, 3)``."""
    z = np.asarray(z, dtype=float)
    z = z / np.linalg.norm(z, axis=1, keepdims=True)
    helper = np.zeros_like(z)
    near_x = ~(np.abs(z[:, 0]) < 0.9)  # x is nearly along z: use y
    helper[~near_x, 0] = 1.0
    helper[near_x, 1] = 1.0
    x = np.cross(helper, z)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    T = np.zeros((len(z), 4, 4))
    T[:, :3, 0], T[:, :3, 1], T[:, :3, 2], T[:, :3, 3] = x, np.cross(z, x), z, origins
    T[:, 3, 3] = 1.0
    return T


def frame_with_z(origin: np.ndarray, z: np.ndarray) -> np.ndarray:
    """A homogeneous transform at ``origin`` whose z axis is the unit vector ``z``."""
    return frames_with_z(np.reshape(origin, (1, 3)), np.reshape(z, (1, 3)))[0]


def sideways(z: np.ndarray, view: np.ndarray) -> np.ndarray:
    """Unit vectors normal to each row of ``z`` (shape ``(n, 3)``) and to the viewing
    direction ``view`` (any normal to the row where the two are parallel)."""
    z = np.asarray(z, dtype=float)
    side = np.cross(z, view)
    norm = np.linalg.norm(side, axis=1)
    parallel = norm < 1e-9
    out = np.empty_like(side)
    out[~parallel] = side[~parallel] / norm[~parallel, None]
    if parallel.any():
        out[parallel] = frames_with_z(np.zeros((int(parallel.sum()), 3)), z[parallel])[:, :3, 0]
    return out


def frame_surface(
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


def joint_surface(pm: pin.Model, data: pin.Data, joint: str, d0: float, q_first: np.ndarray,
                  tool_fid: int, tool_pos: np.ndarray, rotations: np.ndarray
                  ) -> tuple[np.ndarray, tuple[float, float], np.ndarray]:
    """Plate pose and size, and the force directions, of a joint spring.

    The surface is where the joint reaches ``d0`` (the other joints as in the first
    sample): a plate normal to the joint's axis in the world (z into the surface, the way
    the joint moves into it; a tilted slide gets a tilted plate) through the tool at
    that configuration -- where the tool meets the surface -- or, when the tool does not
    move with the joint, through the joint's frame.  Its rectangle covers the tool path
    projected on it with 0.12 m to spare (at least 0.3 m a side).  The force on the robot
    is along minus the joint's axis at every frame (``rotations``: the joint frame's
    world rotation per frame).
    """
    jid = pm.getJointId(joint)
    axis_local = joint_axis_local(pm, jid)
    q_ref = np.array(q_first, dtype=float)
    q_ref[pm.joints[jid].idx_q] = d0
    pin.forwardKinematics(pm, data, q_ref)
    oMi = data.oMi[jid]
    normal = oMi.rotation @ axis_local
    origin = np.array(oMi.translation)
    if pm.frames[tool_fid].parentJoint in set(pm.subtrees[jid]):  # the tool moves with it
        origin = np.array(pin.updateFramePlacement(pm, data, tool_fid).translation)
    surface_pose = frame_with_z(origin, normal)
    rel = (tool_pos - origin) @ surface_pose[:3, :2]  # the tool path, in the plane's axes
    lo, hi = rel.min(axis=0) - 0.12, rel.max(axis=0) + 0.12
    surface_pose[:3, 3] = origin + surface_pose[:3, :2] @ ((lo + hi) / 2.0)
    size = np.maximum(hi - lo, 0.3)
    # the force on the robot opposes the joint's motion into the surface
    directions = -np.einsum("kij,j->ki", rotations, axis_local)
    return surface_pose, (float(size[0]), float(size[1])), directions
