"""A meshcat scene as its commands, packed with msgpack, and its static page, with no server.

meshcat 0.3.2's viewer is driven by commands (``set_object``, ``set_transform``,
``set_property``, ``set_animation``), each a msgpack map; numpy arrays inside them are
msgpack extension types (code 0x12 ``Uint8Array``, 0x15 ``Int32Array``, 0x16
``Uint32Array``, 0x17 ``Float32Array``, the array's bytes).  Its server keeps, per node of
the scene tree, the last object, the properties set since that object, the last
transform and the last animation, and exports the tree, walked depth first in the order
the nodes were first named, as a page whose script hands each command to the viewer as a
base64 ``data:`` URL (``Visualizer.static_html()``).

:class:`SceneCommands` records the same commands in the same tree and writes that page
itself (:meth:`SceneCommands.static_html`): the replay's HTML file needs no server
process, and the packing is the msgpack C library's.  The animation's keyframes are built
from numpy arrays (:func:`transform_tracks`, :func:`vector_track`), not one call per
frame and node.  :meth:`SceneCommands.send` sends the recorded commands to a live
``meshcat.Visualizer`` (``scara-pin replay --serve``) instead.
"""

from __future__ import annotations

import base64
import importlib.util
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import msgpack
import numpy as np

from .replay_shapes import Geometry, Material, SceneObject

__all__ = [
    "SceneCommands",
    "pack",
    "path_of",
    "quaternions_xyzw",
    "transform_tracks",
    "vector_track",
    "viewer_script",
]


def _ext(obj: Any) -> Any:
    """msgpack's ``default``: numpy scalars as numbers, and an ``Ext`` of meshcat's own
    geometries (umsgpack's: ``type``, ``data``) as a msgpack ``ExtType``."""
    code, data = getattr(obj, "type", None), getattr(obj, "data", None)  # umsgpack.Ext
    if isinstance(code, int) and isinstance(data, bytes | bytearray):
        return msgpack.ExtType(code, bytes(data))
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.integer | np.bool_):
        return obj.item()
    raise TypeError(f"cannot pack {type(obj).__name__} into a meshcat command")


def pack(command: dict[str, Any]) -> bytes:
    """One lowered meshcat command as msgpack bytes (the bytes meshcat's client sends).

    Parameters
    ----------
    command : dict
        The command's map; arrays as meshcat's ``Ext`` objects or ``msgpack.ExtType``.

    Returns
    -------
    bytes

    Raises
    ------
    TypeError
        A value msgpack cannot pack (its type is named).
    """
    return msgpack.packb(command, use_bin_type=True, default=_ext)


def path_of(path: str) -> tuple[str, ...]:
    """The scene-tree entries of a meshcat path (empty entries dropped).

    Parameters
    ----------
    path : str
        E.g. ``"/meshcat/replay/robot"``.

    Returns
    -------
    tuple of str
    """
    return tuple(p for p in path.split("/") if p)


def _lowered_path(entries: Sequence[str]) -> str:
    return "/" + "/".join(entries)


def quaternions_xyzw(rotations: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(x, y, z, w)``, ``w >= 0``, of a stack of rotation matrices.

    The quaternion is the eigenvector of the largest eigenvalue of Bar-Itzhack's
    symmetric 4x4 matrix of the rotation (robust to a matrix that is not exactly
    orthogonal), as meshcat's ``transformations.quaternion_from_matrix`` finds it.

    Parameters
    ----------
    rotations : numpy.ndarray, shape (N, 3, 3) or (N, 4, 4)
        Rotation matrices (the upper-left 3x3 block is used).

    Returns
    -------
    numpy.ndarray, shape (N, 4)
    """
    m = np.asarray(rotations, dtype=np.float64)[:, :3, :3]
    n = m.shape[0]
    k = np.zeros((n, 4, 4))
    m00, m01, m02 = m[:, 0, 0], m[:, 0, 1], m[:, 0, 2]
    m10, m11, m12 = m[:, 1, 0], m[:, 1, 1], m[:, 1, 2]
    m20, m21, m22 = m[:, 2, 0], m[:, 2, 1], m[:, 2, 2]
    # the lower triangle is what eigh reads
    k[:, 0, 0] = m00 - m11 - m22
    k[:, 1, 0] = m01 + m10
    k[:, 1, 1] = m11 - m00 - m22
    k[:, 2, 0] = m02 + m20
    k[:, 2, 1] = m12 + m21
    k[:, 2, 2] = m22 - m00 - m11
    k[:, 3, 0] = m21 - m12
    k[:, 3, 1] = m02 - m20
    k[:, 3, 2] = m10 - m01
    k[:, 3, 3] = m00 + m11 + m22
    k /= 3.0
    w, v = np.linalg.eigh(k)
    vec = v[np.arange(n), :, np.argmax(w, axis=1)]  # (N, 4): x, y, z, w components
    q = vec[:, [0, 1, 2, 3]]
    q[q[:, 3] < 0.0] *= -1.0
    return q


def _keys(values: np.ndarray) -> list[dict[str, Any]]:
    return [{"time": k, "value": row} for k, row in enumerate(values.tolist())]


def transform_tracks(poses: np.ndarray) -> list[dict[str, Any]]:
    """The ``.position`` and ``.quaternion`` tracks of a node moved through ``poses``.

    Parameters
    ----------
    poses : numpy.ndarray, shape (n_frames, 4, 4)
        The node's transform at each frame (frame ``k`` is the keyframe at time ``k``).

    Returns
    -------
    list of dict
        Two tracks in meshcat's animation format.
    """
    poses = np.asarray(poses, dtype=np.float64)
    return [
        {"name": ".position", "type": "vector3", "keys": _keys(poses[:, :3, 3])},
        {"name": ".quaternion", "type": "quaternion",
         "keys": _keys(quaternions_xyzw(poses))},
    ]


def vector_track(name: str, values: np.ndarray) -> dict[str, Any]:
    """A ``vector3`` track of the property ``name``.

    Parameters
    ----------
    name : str
        The property, e.g. ``"scale"``.
    values : numpy.ndarray, shape (n_frames, 3)
        Its value at each frame.

    Returns
    -------
    dict
    """
    return {"name": "." + name, "type": "vector3",
            "keys": _keys(np.asarray(values, dtype=np.float64))}


class _Node:
    __slots__ = ("animation", "children", "object", "properties", "transform")

    def __init__(self) -> None:
        self.children: dict[str, _Node] = {}
        self.object: bytes | None = None
        self.properties: list[bytes] = []
        self.transform: bytes | None = None
        self.animation: bytes | None = None


def viewer_script() -> Path:
    """meshcat's viewer (``viewer/dist/main.min.js`` of the installed package).

    Found without importing meshcat (whose package imports its ZeroMQ client).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    FileNotFoundError
        meshcat is not installed, or its viewer script is missing (the path is named).
    """
    spec = importlib.util.find_spec("meshcat")
    roots = list(spec.submodule_search_locations or []) if spec is not None else []
    for root in roots:
        script = Path(root) / "viewer" / "dist" / "main.min.js"
        if script.is_file():
            return script
    where = ", ".join(roots) or "no meshcat package"
    raise FileNotFoundError(f"meshcat's viewer script viewer/dist/main.min.js not found "
                            f"({where})")


_PAGE_HEAD = (
    "<!DOCTYPE html>\n<html>\n<head><meta charset=utf-8><title>MeshCat</title></head>\n"
    '<body>\n<div id="meshcat-pane"></div>\n<script>\n'
)
_PAGE_VIEWER = (
    '</script>\n<script>\nvar viewer = new MeshCat.Viewer('
    'document.getElementById("meshcat-pane"));\n'
)
_PAGE_TAIL = (
    "</script>\n<style>\nbody { margin: 0; }\n"
    "#meshcat-pane { width: 100vw; height: 100vh; overflow: hidden; }\n</style>\n"
    '<script id="embedded-json"></script>\n</body>\n</html>\n'
)


def _command_script(data: bytes) -> str:
    """One command of the page: its msgpack bytes as a data: URL handed to the viewer."""
    b64 = base64.b64encode(data).decode("ascii")
    return (f'fetch("data:application/octet-binary;base64,{b64}")\n'
            "    .then(res => res.arrayBuffer())\n"
            "    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));\n")


class SceneCommands:
    """The commands of a meshcat scene, kept as meshcat's server keeps them.

    Paths are absolute meshcat paths (``"/meshcat/replay/robot/..."``).  Every command is
    lowered to its map when it is recorded (:attr:`commands`, in order) and packed
    (:func:`pack`; :attr:`sent`: type, path and bytes) into the scene tree the static page
    is made of.
    """

    def __init__(self) -> None:
        self._root = _Node()
        self.commands: list[dict[str, Any]] = []
        self.sent: list[tuple[str, str, bytes]] = []

    def _record(self, cmd: dict[str, Any]) -> None:
        self.commands.append(cmd)
        self.sent.append((cmd["type"], cmd["path"], pack(cmd)))

    def _node(self, path: str) -> _Node:
        node = self._root
        for entry in path_of(path):
            child = node.children.get(entry)
            if child is None:
                child = node.children[entry] = _Node()
            node = child
        return node

    def set_object(self, path: str, obj: SceneObject | Geometry,
                   material: Material | None = None) -> None:
        """Set the object at ``path``: an object, or a geometry drawn as a ``Mesh``.

        Parameters
        ----------
        path : str
        obj : SceneObject or Geometry
            An object (:class:`~scara_pin.viz.replay_shapes.SceneObject`: a ``Mesh``,
            ``Line`` or ``LineSegments``), or a geometry drawn as a ``Mesh`` of
            ``material``.
        material : Material, optional
            With a geometry: its material (required).

        Raises
        ------
        ValueError
            A geometry without a material, or an object with one.
        """
        if isinstance(obj, SceneObject):
            if material is not None:
                raise ValueError(f"set_object('{path}'): an object and a material; give "
                                 "an object, or a geometry and its material")
        elif material is None:
            raise ValueError(f"set_object('{path}'): a geometry needs a material")
        else:
            obj = SceneObject(obj, material)
        node = self._node(path)
        cmd = {"type": "set_object", "object": obj.lower(), "path": _lowered_path(path_of(path))}
        self._record(cmd)
        node.object = self.sent[-1][2]
        node.properties = []

    def set_transform(self, path: str, matrix: np.ndarray) -> None:
        """Set the transform of ``path`` (a 4x4 homogeneous matrix).

        Parameters
        ----------
        path : str
        matrix : numpy.ndarray, shape (4, 4)
        """
        node = self._node(path)
        m = np.asarray(matrix, dtype=np.float64)
        cmd = {"type": "set_transform", "path": _lowered_path(path_of(path)),
               "matrix": m.T.ravel().tolist()}
        self._record(cmd)
        node.transform = self.sent[-1][2]

    def set_property(self, path: str, key: str, value: Any) -> None:
        """Set a property (e.g. ``"position"``, ``"scale"``) of the node at ``path``.

        Parameters
        ----------
        path : str
        key : str
        value : object
            Packable by msgpack (a list of floats, a number...).
        """
        node = self._node(path)
        cmd = {"type": "set_property", "path": _lowered_path(path_of(path)),
               "property": key.lower(), "value": value}
        self._record(cmd)
        node.properties.append(self.sent[-1][2])

    def set_animation(self, clips: Sequence[tuple[str, dict[str, Any]]], *,
                      play: bool = True, repetitions: int = 1) -> None:
        """Set the scene's animation: one clip per animated node.

        Parameters
        ----------
        clips : sequence of (str, dict)
            Node path and its clip ``{"fps", "name", "tracks"}`` (tracks from
            :func:`transform_tracks`, :func:`vector_track`).
        play : bool, optional
            Start playing when the page opens.
        repetitions : int, optional
            How often it plays.
        """
        cmd = {
            "type": "set_animation",
            "animations": [{"path": _lowered_path(path_of(p)), "clip": clip}
                           for p, clip in clips],
            "options": {"play": bool(play), "repetitions": int(repetitions)},
            "path": "",
        }
        self._record(cmd)
        self._root.animation = self.sent[-1][2]

    def packed(self) -> list[bytes]:
        """The scene as meshcat's server exports it: packed commands, tree order.

        Returns
        -------
        list of bytes
            Per node, depth first in the order nodes were first named: its object, its
            properties, its transform, its animation.
        """
        out: list[bytes] = []
        stack = [self._root]
        while stack:
            node = stack.pop()
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
            stack.extend(reversed(node.children.values()))
        return out

    def static_html(self) -> str:
        """The self-contained page of the scene (meshcat's static export format).

        Returns
        -------
        str
            meshcat's viewer script inline, then one script that creates the viewer as
            the global ``viewer`` and hands it every command of :meth:`packed`.
        """
        viewer = viewer_script().read_text(encoding="utf-8")
        commands = "".join(_command_script(b) for b in self.packed())
        return _PAGE_HEAD + viewer + "\n" + _PAGE_VIEWER + commands + _PAGE_TAIL

    def send(self, vis: Any) -> None:
        """Send every recorded command, in order, to a connected ``meshcat.Visualizer``.

        Each goes as meshcat's client sends it over ZeroMQ: its type, its path and its
        msgpack bytes, and waits for the server's answer.

        Parameters
        ----------
        vis : meshcat.Visualizer
        """
        socket = vis.window.zmq_socket
        for kind, path, data in self.sent:
            socket.send_multipart([kind.encode("utf-8"), path.encode("utf-8"), data])
            socket.recv()
