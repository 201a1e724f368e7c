"""The geometries, materials and objects of the replay's scene, lowered to meshcat's format.

meshcat 0.3.2's viewer reads a ``set_object`` command's object as three.js's JSON object
format (version 4.5): ``{"metadata", "geometries", "materials", "object"}``, each
geometry and material a map with a ``uuid`` that the object names; numpy arrays are
msgpack extension types (code 0x12 ``Uint8Array``, 0x15 ``Int32Array``, 0x16
``Uint32Array``, 0x17 ``Float32Array``: the array's bytes, column-major) in a map with
``itemSize`` (the number of rows) and ``type``.  The classes here make those maps for the
few kinds the replay draws -- boxes, spheres, cylinders and cones, mesh files (DAE, OBJ,
STL), triangle meshes, point lists drawn as lines, Phong and line materials -- without
importing meshcat (whose package imports its ZeroMQ client, IPython and PIL).  Their
``lower`` gives what meshcat's own ``meshcat.geometry`` classes give (guarded by a test
in ``tests/test_replay_commands.py``).
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass, field
from typing import Any

import msgpack
import numpy as np

__all__ = [
    "Box",
    "Cylinder",
    "Geometry",
    "Material",
    "MeshFile",
    "Points",
    "SceneObject",
    "Sphere",
    "TriangleMesh",
    "packed_array",
]

_TYPED = {np.dtype(np.uint8): ("Uint8Array", 0x12), np.dtype(np.int32): ("Int32Array", 0x15),
          np.dtype(np.uint32): ("Uint32Array", 0x16),
          np.dtype(np.float32): ("Float32Array", 0x17)}


def _uuid() -> str:
    return str(uuid.uuid4())


def packed_array(x: np.ndarray) -> dict[str, Any]:
    """A 1-D or 2-D numpy array as a three.js buffer attribute (float64 as float32).

    Parameters
    ----------
    x : numpy.ndarray, shape (n,) or (rows, n)
        ``uint8``, ``int32``, ``uint32``, ``float32`` or ``float64``; a 2-D array is one
        item of ``rows`` numbers per column.

    Returns
    -------
    dict
        ``{"itemSize", "type", "array", "normalized"}``; ``array`` a msgpack ``ExtType``.

    Raises
    ------
    ValueError
        Another dtype, or an array of more than two dimensions (both named).
    """
    x = np.asarray(x)
    if x.dtype == np.float64:
        x = x.astype(np.float32)
    if x.ndim not in (1, 2):
        raise ValueError(f"cannot pack a {x.ndim}-dimensional array for three.js; "
                         "expected 1 or 2 dimensions")
    kind = _TYPED.get(x.dtype)
    if kind is None:
        raise ValueError(f"cannot pack an array of {x.dtype} for three.js; expected uint8, "
                         "int32, uint32, float32 or float64")
    return {"itemSize": 1 if x.ndim == 1 else int(x.shape[0]), "type": kind[0],
            "array": msgpack.ExtType(kind[1], x.tobytes("F")), "normalized": False}


@dataclass
class Geometry:
    """A geometry of the scene (a base class: :meth:`lower` is each kind's).

    Attributes
    ----------
    uuid : str
        Its id, named by the object that uses it.
    """

    uuid: str = field(default_factory=_uuid, init=False)

    def lower(self, object_data: dict[str, Any] | None = None) -> dict[str, Any]:
        """The geometry's map (meshcat's ``Geometry.lower``).

        Parameters
        ----------
        object_data : dict, optional
            Unused (meshcat's signature).

        Returns
        -------
        dict
        """
        raise NotImplementedError


@dataclass
class Box(Geometry):
    """A box of side lengths ``lengths`` (x, y, z) [m], centred on its origin (``uuid``:
    its id)."""

    lengths: tuple[float, float, float] | list[float] = (1.0, 1.0, 1.0)

    def lower(self, object_data: dict[str, Any] | None = None) -> dict[str, Any]:
        w, h, d = self.lengths
        return {"uuid": self.uuid, "type": "BoxGeometry", "width": w, "height": h,
                "depth": d}


@dataclass
class Sphere(Geometry):
    """A sphere of radius ``radius`` [m] (20 x 20 segments; ``uuid``: its id)."""

    radius: float = 1.0

    def lower(self, object_data: dict[str, Any] | None = None) -> dict[str, Any]:
        return {"uuid": self.uuid, "type": "SphereGeometry", "radius": self.radius,
                "widthSegments": 20, "heightSegments": 20}


@dataclass
class Cylinder(Geometry):
    """A cylinder (or cone: ``radius_top`` 0, ``radius_bottom``) of ``height`` [m] along
    three.js's y axis (``uuid``: its id)."""

    height: float = 1.0
    radius_top: float = 1.0
    radius_bottom: float = 1.0

    def lower(self, object_data: dict[str, Any] | None = None) -> dict[str, Any]:
        return {"uuid": self.uuid, "type": "CylinderGeometry", "radiusTop": self.radius_top,
                "radiusBottom": self.radius_bottom, "height": self.height,
                "radialSegments": 50}


@dataclass
class MeshFile(Geometry):
    """A mesh file's contents, parsed by the viewer: DAE or OBJ text, STL bytes.

    Attributes
    ----------
    contents : str or bytes
        The file (text for ``"dae"``, ``"obj"``; bytes for ``"stl"``).
    format : str
        ``"dae"``, ``"obj"`` or ``"stl"``.
    uuid : str
    """

    contents: str | bytes = ""
    format: str = "obj"

    def lower(self, object_data: dict[str, Any] | None = None) -> dict[str, Any]:
        data: Any = self.contents
        if isinstance(data, bytes | bytearray):
            data = msgpack.ExtType(0x12, bytes(data))  # a Uint8Array
        return {"type": "_meshfile", "uuid": self.uuid, "format": self.format, "data": data}


@dataclass
class TriangleMesh(Geometry):
    """Triangles: ``vertices`` (N, 3) and ``faces`` (M, 3) indices into them (``uuid``:
    its id)."""

    vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    faces: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.uint32))

    def lower(self, object_data: dict[str, Any] | None = None) -> dict[str, Any]:
        vertices = np.asarray(self.vertices, dtype=np.float32)
        faces = np.asarray(self.faces, dtype=np.uint32)
        return {"uuid": self.uuid, "type": "BufferGeometry",
                "data": {"attributes": {"position": packed_array(vertices.T)},
                         "index": packed_array(faces.T)}}


@dataclass
class Points(Geometry):
    """Points, ``position`` of shape (3, N) (one column per point), e.g. a line's
    (``uuid``: its id)."""

    position: np.ndarray = field(default_factory=lambda: np.zeros((3, 0), np.float32))

    def lower(self, object_data: dict[str, Any] | None = None) -> dict[str, Any]:
        return {"uuid": self.uuid, "type": "BufferGeometry",
                "data": {"attributes": {"position": packed_array(self.position)}}}


@dataclass
class Material:
    """A three.js material: ``"MeshPhongMaterial"`` (surfaces) or ``"LineBasicMaterial"``.

    Attributes
    ----------
    kind : str
        three.js's material type.
    color : int
        ``0xRRGGBB``.
    opacity : float
    transparent : bool or None
        None: transparent when ``opacity`` is not 1.
    extra : dict
        Further three.js properties (e.g. ``{"depthTest": False}``).
    uuid : str
    """

    kind: str = "MeshPhongMaterial"
    color: int = 0xFFFFFF
    opacity: float = 1.0
    transparent: bool | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    uuid: str = field(default_factory=_uuid, init=False)

    def lower(self, object_data: dict[str, Any] | None = None) -> dict[str, Any]:
        """The material's map (meshcat's ``GenericMaterial.lower``).

        Parameters
        ----------
        object_data : dict, optional
            Unused.

        Returns
        -------
        dict
        """
        transparent = (bool(self.opacity != 1) if self.transparent is None
                       else self.transparent)
        return {"uuid": self.uuid, "type": self.kind, "color": self.color,
                "reflectivity": 0.5, "side": 2, "transparent": transparent,
                "opacity": self.opacity, "linewidth": 1.0, "wireframe": False,
                "wireframeLinewidth": 1.0, "vertexColors": 0, **self.extra}


_IDENTITY = np.eye(4).ravel().tolist()


@dataclass
class SceneObject:
    """A geometry drawn with a material: a ``"Mesh"``, ``"Line"`` or ``"LineSegments"``.

    Attributes
    ----------
    geometry : Geometry
    material : Material
    kind : str
        three.js's object type.
    uuid : str
    """

    geometry: Geometry
    material: Material
    kind: str = "Mesh"
    uuid: str = field(default_factory=_uuid, init=False)

    def lower(self) -> dict[str, Any]:
        """The object's map (three.js's JSON object format 4.5, as meshcat sends it).

        Returns
        -------
        dict
        """
        return {
            "metadata": {"version": 4.5, "type": "Object"},
            "geometries": [self.geometry.lower({})],
            "materials": [self.material.lower({})],
            "object": {"uuid": self.uuid, "type": self.kind, "geometry": self.geometry.uuid,
                       "material": self.material.uuid, "matrix": list(_IDENTITY)},
        }
