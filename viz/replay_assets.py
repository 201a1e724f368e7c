"""The robot's visuals for a replay: the URDF's meshes resolved (``package://`` against
``package_dirs``, relative paths against the URDF's folder) and loaded by Pinocchio
(:func:`geometry_model`); a mesh that cannot be found is left out with a
:class:`MissingMeshWarning` naming it and where it was looked for.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from lxml import etree

from scara_pin.model import RobotModel

from .replay_errors import ReplayError

__all__ = ["MissingMeshWarning", "PlannedVisual", "geometry_model", "resolved_urdf"]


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


def node_name(name: str) -> str:
    return name.replace("/", "_") or "_"
