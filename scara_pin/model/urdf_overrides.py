"""URDF parameter overrides and checks: the strict parse, the override language, the inertials.

An override is a dotted key ``<link or joint>.<field>`` and a value.  Link fields are
:data:`LINK_FIELDS` (``mass``, ``com``, ``com_rpy``, ``inertia.ixx`` ... ``inertia.izz``),
joint fields :data:`JOINT_FIELDS` (``origin.xyz``, ``origin.rpy``, ``axis``,
``limit.lower|upper|effort|velocity``, ``dynamics.damping|friction``).  A value ``"*1.3"``
scales the URDF's value; the name ``*`` stands for every link with mass or every movable
joint.  Overrides are applied with yourdfpy; :func:`urdf_with_overrides` is the whole
pipeline, from URDF bytes to the URDF text that Pinocchio then builds.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import math
import os
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from lxml import etree

from scara_pin.errors import ModelError, OverrideError, URDFError
from scara_pin.io import atomic_write_text, cache_dir
from scara_pin.model.inertial_scale import scale_inertial

if TYPE_CHECKING:
    import yourdfpy  # imported where overrides are applied (it loads trimesh and SciPy)

__all__ = [
    "JOINT_FIELDS",
    "LINK_FIELDS",
    "apply_override",
    "check_inertial",
    "read_urdf",
    "strict_parse",
    "urdf_with_overrides",
]

_INERTIA_FIELDS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_INERTIA_INDEX = {
    "ixx": (0, 0),
    "ixy": (0, 1),
    "ixz": (0, 2),
    "iyy": (1, 1),
    "iyz": (1, 2),
    "izz": (2, 2),
}
#: Fields an override can set on a link.
#: ``inertial`` takes a scale only (``"*1.3"``): mass and inertia together (a denser link;
#: ``mass`` alone leaves the inertia as the URDF gives it).
LINK_FIELDS = ("mass", "com", "com_rpy", *(f"inertia.{f}" for f in _INERTIA_FIELDS),
               "inertial")
#: Fields an override can set on a joint.
JOINT_FIELDS = (
    "origin.xyz",
    "origin.rpy",
    "axis",
    "limit.lower",
    "limit.upper",
    "limit.effort",
    "limit.velocity",
    "dynamics.damping",
    "dynamics.friction",
)



def read_urdf(path_or_xml: str | os.PathLike[str] | bytes) -> tuple[bytes, Path | None]:
    """Return the URDF text and its file path.

    Parameters
    ----------
    path_or_xml : str, path or bytes
        A URDF file path, or the URDF XML itself (bytes, or a string containing ``<``).

    Returns
    -------
    tuple of (bytes, pathlib.Path or None)
        The XML, and the file it was read from (None for text).

    Raises
    ------
    URDFError
        The path names no file.
    """
    if isinstance(path_or_xml, bytes):
        return path_or_xml, None
    if isinstance(path_or_xml, str) and "<" in path_or_xml:
        return path_or_xml.encode(), None
    path = Path(path_or_xml)
    if not path.is_file():
        raise URDFError(f"URDF file '{path}' does not exist (expected a path or URDF XML text)")
    return path.read_bytes(), path


def strict_parse(xml: bytes, source: str) -> None:
    """Parse ``xml`` strictly: yourdfpy silently 'recovers' broken XML, we refuse it.

    Parameters
    ----------
    xml : bytes
        The URDF text.
    source : str
        What the text is, for messages (``"'path'"`` or ``"text"``).

    Raises
    ------
    URDFError
        The XML is not well formed, or its root is not ``<robot>``.
    """
    try:
        root = etree.fromstring(xml, parser=etree.XMLParser(remove_blank_text=True))
    except etree.XMLSyntaxError as exc:
        raise URDFError(f"URDF {source} is not well-formed XML: {exc}") from None
    if root.tag != "robot":
        raise URDFError(f"URDF {source}: the root element is <{root.tag}>, expected <robot>")


def _scale_of(value: Any, key: str) -> float | None:
    """``"*1.3"`` means 'the URDF's value times 1.3'; anything else is absolute (None)."""
    if isinstance(value, str) and value.strip().startswith("*"):
        try:
            factor = float(value.strip()[1:])
        except ValueError:
            raise OverrideError(
                f"override '{key}': {value!r} is not a scale; expected e.g. '*1.3'"
            ) from None
        if not math.isfinite(factor):
            raise OverrideError(f"override '{key}': scale {value!r} must be finite")
        return factor
    return None


def _as_vector(value: Any, size: int, key: str, current: Any = None) -> np.ndarray:
    factor = _scale_of(value, key)
    if factor is not None:
        base = np.zeros(size) if current is None else np.asarray(current, dtype=float)
        return factor * base
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise OverrideError(f"override '{key}': expected {size} numbers, got {value!r}") from None
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        raise OverrideError(f"override '{key}': expected {size} finite numbers, got {value!r}")
    return arr


def _as_scalar(value: Any, key: str, current: float | None = None) -> float:
    factor = _scale_of(value, key)
    if factor is not None:
        return factor * (0.0 if current is None else float(current))
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise OverrideError(f"override '{key}': expected a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise OverrideError(f"override '{key}': expected a finite number, got {value!r}")
    return x


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    return np.asarray(pin.rpy.rpyToMatrix(float(rpy[0]), float(rpy[1]), float(rpy[2])))


def _split_key(key: str, links: Mapping[str, Any], joints: Mapping[str, Any]) -> tuple:
    """Split a dotted key into (kind, element name, field); names may contain dots."""
    if not isinstance(key, str) or "." not in key:
        raise OverrideError(
            f"override key {key!r}: expected '<link or joint name>.<field>', e.g. 'link1.mass'"
        )
    parts = key.split(".")
    matches = []
    for i in range(1, len(parts)):
        name, field = ".".join(parts[:i]), ".".join(parts[i:])
        if name in links:
            matches.append(("link", name, field))
        if name in joints:
            matches.append(("joint", name, field))
    if not matches:
        raise OverrideError(
            f"override '{key}': no link or joint named '{parts[0]}'; links are "
            f"{sorted(links)}, joints are {sorted(joints)}"
        )
    if len(matches) > 1:
        raise OverrideError(
            f"override '{key}' is ambiguous: it can name "
            + " or ".join(f"{kind} '{name}'" for kind, name, _ in matches)
        )
    return matches[0]


def apply_override(urdf: yourdfpy.URDF, key: str, value: Any) -> None:
    """Apply one override to a yourdfpy URDF, in place.

    Parameters
    ----------
    urdf : yourdfpy.URDF
        The robot description to change.
    key : str
        ``<link or joint>.<field>`` (see :data:`LINK_FIELDS`, :data:`JOINT_FIELDS`), or
        ``*.<field>`` for every link with mass or every movable joint.
    value : Any
        A number, a vector of 3 numbers (``com``, ``com_rpy``, ``origin.*``, ``axis``),
        or a scale ``"*1.3"`` of the URDF's value.

    Raises
    ------
    OverrideError
        An unknown or ambiguous link, joint or field, or a bad value.
    """
    links, joints = urdf.link_map, urdf.joint_map
    if isinstance(key, str) and key.startswith("*."):
        # wildcard: every link with mass (link fields) or every joint (joint fields)
        field = key[2:]
        if field in LINK_FIELDS:
            names = [n for n, link in links.items()
                     if link.inertial is not None and (link.inertial.mass or 0.0) > 0.0]
        elif field in JOINT_FIELDS:
            names = [n for n, j in joints.items() if j.type != "fixed"]
        else:
            raise OverrideError(
                f"override '{key}': no field '{field}'; link fields are {list(LINK_FIELDS)}, "
                f"joint fields are {list(JOINT_FIELDS)}"
            )
        for name in names:
            apply_override(urdf, f"{name}.{field}", value)
        return
    kind, name, field = _split_key(key, links, joints)
    if kind == "link":
        link = links[name]
        if field not in LINK_FIELDS:
            raise OverrideError(
                f"override '{key}': link '{name}' has no field '{field}'; fields are "
                f"{list(LINK_FIELDS)}"
            )
        if link.inertial is None:
            # the URDF's own kind of inertial (a stand-in with its three fields has
            # ``new_inertial``: no yourdfpy loaded for it)
            make = getattr(urdf, "new_inertial", None) or _yourdfpy_inertial
            link.inertial = make(origin=np.eye(4), mass=0.0, inertia=np.zeros((3, 3)))
        inertial = link.inertial
        if inertial.origin is None:
            inertial.origin = np.eye(4)
        if inertial.inertia is None:
            inertial.inertia = np.zeros((3, 3))
        if field == "inertial":
            scale_inertial(inertial, value, key)
        elif field == "mass":
            inertial.mass = _as_scalar(value, key, inertial.mass)
        elif field == "com":
            origin = np.array(inertial.origin, dtype=float)
            origin[:3, 3] = _as_vector(value, 3, key, origin[:3, 3])
            inertial.origin = origin
        elif field == "com_rpy":
            origin = np.array(inertial.origin, dtype=float)
            origin[:3, :3] = _rpy_matrix(_as_vector(value, 3, key))
            inertial.origin = origin
        else:
            i, j = _INERTIA_INDEX[field.split(".", 1)[1]]
            inertia = np.array(inertial.inertia, dtype=float)
            inertia[i, j] = inertia[j, i] = _as_scalar(value, key, inertia[i, j])
            inertial.inertia = inertia
        return
    joint = joints[name]
    if field not in JOINT_FIELDS:
        raise OverrideError(
            f"override '{key}': joint '{name}' has no field '{field}'; fields are "
            f"{list(JOINT_FIELDS)}"
        )
    if field.startswith("origin."):
        origin = np.eye(4) if joint.origin is None else np.array(joint.origin, dtype=float)
        if field == "origin.xyz":
            origin[:3, 3] = _as_vector(value, 3, key, origin[:3, 3])
        else:
            origin[:3, :3] = _rpy_matrix(_as_vector(value, 3, key))
        joint.origin = origin
    elif field == "axis":
        axis = _as_vector(value, 3, key)
        norm = float(np.linalg.norm(axis))
        if norm == 0.0:
            raise OverrideError(f"override '{key}': the joint axis must be a non-zero vector")
        joint.axis = axis / norm
    elif field.startswith("limit."):
        if joint.limit is None:
            import yourdfpy

            joint.limit = yourdfpy.Limit()
        attr = field.split(".", 1)[1]
        setattr(joint.limit, attr, _as_scalar(value, key, getattr(joint.limit, attr)))
    else:
        if joint.dynamics is None:
            import yourdfpy

            joint.dynamics = yourdfpy.Dynamics()
        attr = field.split(".", 1)[1]
        setattr(joint.dynamics, attr, _as_scalar(value, key, getattr(joint.dynamics, attr)))


def _yourdfpy_inertial(**fields: Any) -> Any:
    import yourdfpy  # (it loads trimesh and SciPy: only where its objects are made)

    return yourdfpy.Inertial(**fields)


def check_inertial(name: str, mass: float | None, inertia: np.ndarray | None) -> None:
    """Raise ModelError unless (mass, inertia) is a physically valid rigid-body inertia.

    Parameters
    ----------
    name : str
        The link's name, for messages.
    mass : float or None
        The link's mass (None reads as 0).
    inertia : numpy.ndarray or None, shape (3, 3)
        The inertia about the centre of mass (None reads as zeros).

    Raises
    ------
    ModelError
        A negative or non-finite mass, an inertia that is not symmetric, not positive
        semi-definite or breaks the triangle inequality, or a massless link with inertia.
    """
    m = 0.0 if mass is None else float(mass)
    inertia_mat = np.zeros((3, 3)) if inertia is None else np.asarray(inertia, dtype=float)
    if not math.isfinite(m) or m < 0.0:
        raise ModelError(f"link '{name}': mass {mass!r} is invalid; expected a finite value >= 0")
    if not np.all(np.isfinite(inertia_mat)):
        raise ModelError(f"link '{name}': the inertia has non-finite entries; expected finite")
    if not np.allclose(inertia_mat, inertia_mat.T, rtol=0.0, atol=1e-15):
        raise ModelError(f"link '{name}': the inertia matrix is not symmetric")
    scale = max(float(np.max(np.abs(inertia_mat))), 1e-300)
    eig = np.linalg.eigvalsh(inertia_mat)
    tol = 1e-9 * scale
    if eig[0] < -tol:
        raise ModelError(
            f"link '{name}': the inertia is not positive semi-definite (principal moments "
            f"{eig.tolist()}); expected all >= 0"
        )
    a, b, c = eig
    if a + b < c - tol:
        raise ModelError(
            f"link '{name}': the principal moments {eig.tolist()} break the triangle "
            f"inequality (the two smaller must sum to at least the largest)"
        )
    if m == 0.0 and scale > 1e-300 and np.any(inertia_mat != 0.0):
        raise ModelError(
            f"link '{name}': mass 0 with a non-zero inertia; a massless link must have zero "
            f"inertia"
        )


def urdf_with_overrides(xml: bytes, overrides: Mapping[str, Any], *, source: str) -> str:
    """The URDF text with overrides applied, after the strict parse and the inertial checks.

    Parameters
    ----------
    xml : bytes
        The URDF text as read (see :func:`read_urdf`).
    overrides : mapping of str to value
        Overrides, applied in order with :func:`apply_override`.
    source : str
        What the text is, for messages (``"'path'"`` or ``"text"``).

    Returns
    -------
    str
        The URDF text to build the model from.

    Raises
    ------
    URDFError
        Malformed XML, or a URDF that yourdfpy cannot read.
    OverrideError
        A bad override.
    ModelError
        A link whose inertial is not physically valid (overrides applied).

    Notes
    -----
    Without overrides the text is kept in the cache folder
    (:func:`scara_pin.io.cache_dir`, ``urdf/``), keyed by the URDF's bytes and the versions
    of yourdfpy and lxml, and read back the next time: the same text, so the same model.
    """
    strict_parse(xml, source)
    cached = _cached_path(xml) if not overrides else None
    if cached is not None:
        try:
            return cached.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            pass  # not there yet (or unreadable): made below
    text = _through_yourdfpy(xml, overrides, source)
    if cached is not None:
        with contextlib.suppress(OSError):  # a cache that cannot be written is no cache
            atomic_write_text(cached, text)
    return text


def _cached_path(xml: bytes) -> Path | None:
    """Where the yourdfpy text of ``xml`` without overrides is kept, or None.

    The text yourdfpy writes depends only on the input and on the versions of yourdfpy
    and lxml: a URDF's later loads read it back (bit for bit the same model) instead of
    importing yourdfpy, trimesh and SciPy (about half a second).
    """
    try:
        versions = f"{metadata.version('yourdfpy')} {metadata.version('lxml')}"
    except metadata.PackageNotFoundError:
        return None
    key = hashlib.sha256(versions.encode() + b"\0" + xml).hexdigest()[:24]
    return cache_dir() / "urdf" / f"{key}.urdf"


def _through_yourdfpy(xml: bytes, overrides: Mapping[str, Any], source: str) -> str:
    import yourdfpy

    try:
        urdf = yourdfpy.URDF.load(
            io.BytesIO(xml),
            build_scene_graph=False,
            load_meshes=False,
            filename_handler=yourdfpy.filename_handler_null,
        )
    except Exception as exc:
        raise URDFError(f"URDF {source} could not be read: {exc}") from None
    for key, value in overrides.items():
        apply_override(urdf, key, value)
    for link in urdf.robot.links:
        if link.inertial is not None:
            check_inertial(link.name, link.inertial.mass, link.inertial.inertia)
    return etree.tostring(
        urdf.write_xml(), pretty_print=True, xml_declaration=True, encoding="utf-8"
    ).decode()
