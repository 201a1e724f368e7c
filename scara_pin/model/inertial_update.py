"""Link inertials changed on a built model, without parsing its URDF again.

A sweep that varies a link's mass (``plant.overrides.link3.mass``) would otherwise
re-read the URDF with yourdfpy, write it again and have Pinocchio parse the text for every
sample.  :class:`InertialVariants` reads the URDF's links once (with lxml, by yourdfpy's
own conversions, when no override that does not touch a link's inertial, no *structural*
one, applies; with yourdfpy otherwise, or where the lxml reading declines) and makes each
variant from the model built once: the sample's link-inertial overrides are applied to
copies of the links' inertials with :func:`~scara_pin.model.urdf_overrides.apply_override`
(the same language, scales and errors), checked with
:func:`~scara_pin.model.urdf_overrides.check_inertial`,
and the body inertia of each joint they change is summed again the way Pinocchio's URDF
parser sums it (from ``Inertia.Zero()``, with Pinocchio's own operator).  The result is
bit for bit the model that the full route (:meth:`RobotModel.from_urdf` with all the
overrides) builds, URDF text included; ``tests/test_sweep_cache.py`` holds it to that.

A variant is refused (``None``: the caller takes the full route) when a joint whose
inertia changes carries a link with a rotated inertial frame (``com_rpy``; Pinocchio's
conversion of that rotation is not repeated here), several massive links (merged by
fixed joints), or a massive link not at the joint's own frame; and for any joint whose
base inertia the sum does not give exactly (checked once, on the base's own numbers).
"""

from __future__ import annotations

import io
import math
import threading
from collections.abc import Mapping
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from lxml import etree

from scara_pin.model.dynamics import share_facts
from scara_pin.model.urdf_checks import check_moved_inertia, moved_inertia_margin
from scara_pin.model.urdf_overrides import apply_override, check_inertial

if TYPE_CHECKING:
    import yourdfpy

    from scara_pin.model.robot import RobotModel

__all__ = ["INERTIAL_FIELDS", "InertialVariants", "may_be_inertial", "split_overrides"]

#: The link fields a variant may change (``com_rpy`` is not among them: a rotated
#: inertial frame takes the full route).
INERTIAL_FIELDS = ("mass", "com", "inertial", "inertia.ixx", "inertia.ixy", "inertia.ixz",
                   "inertia.iyy", "inertia.iyz", "inertia.izz")


def _is_inertial_key(key: Any, links: Mapping[str, Any], joints: Mapping[str, Any]) -> bool:
    """Whether ``key`` names a link-inertial field (unambiguously), ``*.mass`` included."""
    if not may_be_inertial(key):  # (so that every key called inertial here is one of those)
        return False
    if key.startswith("*."):
        return key[2:] in INERTIAL_FIELDS
    parts = key.split(".")
    matches = []
    for i in range(1, len(parts)):
        name, field = ".".join(parts[:i]), ".".join(parts[i:])
        if name in links:
            matches.append(("link", field))
        if name in joints:
            matches.append(("joint", field))
    return len(matches) == 1 and matches[0][0] == "link" and matches[0][1] in INERTIAL_FIELDS


def split_overrides(urdf: yourdfpy.URDF, overrides: Mapping[str, Any]
                    ) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split overrides into the structural ones and the link-inertial ones.

    Parameters
    ----------
    urdf : yourdfpy.URDF
        The robot the keys name links and joints of.
    overrides : mapping
        ``<link or joint>.<field>`` to value, as :meth:`RobotModel.from_urdf` takes them.

    Returns
    -------
    structural, inertial : dict
        Each in the order given.  A key that names no link or joint is structural (the
        full route reports it).
    """
    structural: dict[str, Any] = {}
    inertial: dict[str, Any] = {}
    for key, value in overrides.items():
        which = inertial if _is_inertial_key(key, urdf.link_map, urdf.joint_map) else structural
        which[key] = value
    return structural, inertial


def may_be_inertial(key: Any) -> bool:
    """Whether an override key may name a link-inertial field (its text alone: every key
    :func:`split_overrides` calls inertial is one of these), so that a scenario without
    such keys needs no parsed URDF to tell.

    Parameters
    ----------
    key : Any
        An override key, ``<link or joint>.<field>``.

    Returns
    -------
    bool
    """
    return isinstance(key, str) and any(key.endswith("." + f) for f in INERTIAL_FIELDS)


def _inertial(origin: Any = None, mass: Any = None, inertia: Any = None) -> SimpleNamespace:
    """A link's inertial: yourdfpy's three fields (what overrides, checks and the text
    writer read of it), without yourdfpy."""
    return SimpleNamespace(origin=origin, mass=mass, inertia=inertia)


def _copy_inertial(inertial: Any) -> Any:
    if inertial is None:
        return None
    return _inertial(
        origin=None if inertial.origin is None else np.array(inertial.origin, dtype=float),
        mass=inertial.mass,
        inertia=None if inertial.inertia is None else np.array(inertial.inertia, dtype=float))


def _read_links(xml: bytes) -> SimpleNamespace | None:
    """The links (name, inertial) and joints (name, type) of a URDF as yourdfpy reads
    them, read with lxml alone (no yourdfpy, trimesh or SciPy loaded), or None where this
    reading would not give yourdfpy's numbers (an inertial frame given a rotation, whose
    matrix yourdfpy makes with trimesh's; a field it cannot read the same way).

    The numbers are yourdfpy's by the same conversions: ``float`` of a mass, one float64
    array of an ``<inertia>``'s six attributes (its defaults 1 and 0), and for an
    ``<origin>`` without rotation the identity with its translation (trimesh's
    ``compose_matrix`` of zero angles multiplies by an exact identity).
    """
    try:
        root = etree.fromstring(xml)
    except etree.XMLSyntaxError:
        return None
    if root.tag != "robot":
        return None
    links: dict[str, SimpleNamespace] = {}
    for el in root.findall("link"):
        name = el.get("name")
        if name is None or name in links:
            return None
        node = el.find("inertial")
        inertial = None
        if node is not None:
            try:
                origin = None
                o = node.find("origin")
                if o is not None:
                    xyz = [float(v) for v in o.get("xyz", "0 0 0").split()]
                    rpy = [float(v) for v in o.get("rpy", "0 0 0").split()]
                    if len(xyz) != 3 or len(rpy) != 3 or any(rpy) or not all(
                            math.isfinite(v) for v in xyz):
                        return None
                    origin = np.eye(4)
                    origin[:3, 3] = xyz
                m = node.find("mass")
                mass = None if m is None else float(m.get("value", 0.0))
                i = node.find("inertia")
                inertia = None if i is None else np.array(
                    [[i.get("ixx", 1.0), i.get("ixy", 0.0), i.get("ixz", 0.0)],
                     [i.get("ixy", 0.0), i.get("iyy", 1.0), i.get("iyz", 0.0)],
                     [i.get("ixz", 0.0), i.get("iyz", 0.0), i.get("izz", 1.0)]],
                    dtype=np.float64)
            except ValueError:
                return None
            inertial = _inertial(origin, mass, inertia)
        links[name] = SimpleNamespace(name=name, inertial=inertial)
    joints = {el.get("name"): SimpleNamespace(name=el.get("name"), type=el.get("type"))
              for el in root.findall("joint")}
    return SimpleNamespace(link_map=links, joint_map=joints, new_inertial=_inertial)


def _same(a: Any, b: Any) -> bool:
    """Whether two yourdfpy inertials hold the same numbers."""
    if a is None or b is None:
        return a is b
    return (a.mass == b.mass and _arrays_equal(a.origin, b.origin)
            and _arrays_equal(a.inertia, b.inertia))


def _arrays_equal(a: Any, b: Any) -> bool:
    if a is None or b is None:
        return a is b
    return bool(np.array_equal(a, b))


def _equal_inertia(a: pin.Inertia | None, b: pin.Inertia) -> bool:
    return a is not None and a.mass == b.mass and bool(
        np.array_equal(a.lever, b.lever) and np.array_equal(a.inertia, b.inertia))


def _pin_inertia(inertial: Any) -> pin.Inertia | None:
    """Pinocchio's conversion of a URDF inertial (unrotated frame only; None otherwise)."""
    if inertial is None:
        return pin.Inertia.Zero()
    origin = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin)
    if not np.array_equal(origin[:3, :3], np.eye(3)) or inertial.mass is None:
        return None
    inertia = np.zeros((3, 3)) if inertial.inertia is None else np.asarray(inertial.inertia)
    # the URDF gives the six upper entries; Pinocchio builds the symmetric matrix of them
    upper = np.array([[inertia[0, 0], inertia[0, 1], inertia[0, 2]],
                      [inertia[0, 1], inertia[1, 1], inertia[1, 2]],
                      [inertia[0, 2], inertia[1, 2], inertia[2, 2]]])
    return pin.Inertia(float(inertial.mass), np.array(origin[:3, 3], dtype=float), upper)


class InertialVariants:
    """Models that differ from one built model only in link inertials.

    Parameters
    ----------
    xml : bytes
        The URDF text the base model was built from.
    structural : mapping
        The overrides of the base model (none of them a link-inertial field).
    base : RobotModel
        The model built from ``xml`` with ``structural`` (the full route).
    source : str
        What the text is, for messages.
    """

    def __init__(self, xml: bytes, structural: Mapping[str, Any], base: RobotModel,
                 source: str) -> None:
        self._xml = xml
        self._structural = dict(structural)
        # yourdfpy's URDF: read when structural overrides apply to it, or when a variant's
        # text is first written; else the links as yourdfpy reads them, by lxml
        self._yourdfpy: yourdfpy.URDF | None = None
        read = None if structural else _read_links(xml)
        self._maps = read if read is not None else self._yourdfpy_urdf()
        self._base = base
        self._source = source
        self._lock = threading.Lock()  # the shared yourdfpy URDF, swapped while written
        self._margin: float | None = None  # moved_inertia_margin of the base, when asked
        self._where: dict[str, tuple[int, int, str]] | None = None
        self._base_text = ""
        self._inertials = {name: link.inertial for name, link in self._maps.link_map.items()}
        pm = base.pin_model
        self._bodies: dict[int, list[tuple[str, pin.SE3]]] = {}
        for frame in pm.frames:
            if frame.type == pin.FrameType.BODY and frame.name in self._inertials:
                self._bodies.setdefault(int(frame.parentJoint), []).append(
                    (frame.name, pin.SE3(frame.placement)))
        self._link_joint = {name: j for j, bodies in self._bodies.items() for name, _ in bodies}
        # the joints whose inertia the sum gives bit for bit for the base's own numbers
        # (a parser that rounds otherwise, e.g. moving an inertia about another point,
        # leaves its joints to the full route)
        own = {name: SimpleNamespace(inertial=value) for name, value in self._inertials.items()}
        self._exact = {j for j in range(1, pm.njoints)
                       if _equal_inertia(self._joint_inertia(j, own), pm.inertias[j])}

    def _joint_inertia(self, j: int, links: Mapping[str, Any]) -> pin.Inertia | None:
        """Joint ``j``'s body inertia from the links' yourdfpy inertials, as the parser sums
        it (None when this route cannot: several massive links, or one moved or rotated)."""
        eps = float(np.finfo(float).eps)
        massive = []
        for name, placement in self._bodies.get(j, []):
            y = _pin_inertia(links[name].inertial)
            if y is None:
                return None
            if y.mass > eps:  # Pinocchio's parser appends massive bodies only
                massive.append((y, placement))
        if len(massive) > 1 or (massive and not massive[0][1].isIdentity()):
            return None  # links merged on one joint: the full route
        # the parser sums a body's inertia into its own, then into the joint's (both from
        # zero): the same two sums, with Pinocchio's operator, give its rounding
        total = pin.Inertia.Zero()
        if massive:
            body = pin.Inertia.Zero()
            body += massive[0][0]
            total += body
        return total

    def _yourdfpy_urdf(self) -> yourdfpy.URDF:
        """The base's yourdfpy URDF, structural overrides applied (read once)."""
        if self._yourdfpy is None:
            import yourdfpy  # (it loads trimesh and SciPy: only where it is needed)

            urdf = yourdfpy.URDF.load(io.BytesIO(self._xml), build_scene_graph=False,
                                      load_meshes=False,
                                      filename_handler=yourdfpy.filename_handler_null)
            for key, value in self._structural.items():
                apply_override(urdf, key, value)
            self._yourdfpy = urdf
        return self._yourdfpy

    @property
    def urdf(self) -> Any:
        """The base's links and joints, ``link_map`` and ``joint_map`` as yourdfpy's URDF
        has them (structural overrides applied; treat as read-only): what
        :func:`split_overrides` reads."""
        return self._maps

    def variant(self, inertial: Mapping[str, Any], overrides: Mapping[str, Any]
                ) -> RobotModel | None:
        """The base model with link-inertial overrides applied on top.

        Parameters
        ----------
        inertial : mapping
            Link-inertial overrides (:func:`split_overrides`), applied in order.
        overrides : mapping
            All the overrides of the variant, as its :attr:`RobotModel.overrides`.

        Returns
        -------
        RobotModel or None
            None when the variant cannot be made here (a rotated inertial frame on a joint
            whose inertia changes): build it with :meth:`RobotModel.from_urdf`.

        Raises
        ------
        OverrideError, ModelError
            As :meth:`RobotModel.from_urdf` raises them for the same overrides.
        """
        links = {name: SimpleNamespace(name=name, inertial=_copy_inertial(value))
                 for name, value in self._inertials.items()}
        fake = SimpleNamespace(link_map=links, joint_map=self._maps.joint_map,
                               new_inertial=_inertial)
        for key, value in inertial.items():
            apply_override(fake, key, value)  # type: ignore[arg-type]  # the maps suffice
        moved = [n for n, link in links.items() if not _same(link.inertial, self._inertials[n])]
        scales: list[float] | None = []  # new mass / base mass, the links' only change
        for name in moved:  # the others are the base's, which passed
            inertial, was = links[name].inertial, self._inertials[name]
            if (inertial.mass is not None and inertial.mass > 0.0 and math.isfinite(
                    inertial.mass) and was is not None and _arrays_equal(inertial.inertia,
                                                                         was.inertia)):
                # a new positive mass, the base's inertia (which passed): valid
                if scales is not None and was.mass and _arrays_equal(inertial.origin,
                                                                     was.origin):
                    scales.append(inertial.mass / was.mass)
                else:
                    scales = None
                continue
            scales = None
            check_inertial(name, inertial.mass, inertial.inertia)
        if any(n not in self._link_joint for n in moved):
            return None  # a link Pinocchio merged elsewhere (not a body frame): full route
        changed = {self._link_joint[n] for n in moved}
        if not changed <= self._exact:
            return None  # a joint whose inertia this sum does not give exactly
        model = pin.Model(self._base.pin_model)
        share_facts(model, self._base.pin_model)  # the same joints: what was found holds
        for j in sorted(changed):
            total = self._joint_inertia(j, links)
            if total is None:
                return None
            model.inertias[j] = total
        base = self._base
        if not self._passes(scales):
            check_moved_inertia(model, f"URDF of '{base.name}'")
        return _with_model(base, model, dict(overrides), lambda: self._text(links))

    def _passes(self, scales: list[float] | None) -> bool:
        """Whether a variant whose moved links only scaled their masses by ``scales``
        (centre of mass and inertia kept) passes :func:`check_moved_inertia` for sure.

        A link's spatial inertia is its rotational inertia plus its mass times a matrix of
        its centre of mass, both positive semi-definite: scaling the mass by ``s`` keeps it
        between ``min(1, s)`` and ``max(1, s)`` times the base's, and the mass matrix
        (their sum through the Jacobians, armature included) with it.  Its conditioning
        and weakest diagonal then shrink by at most ``a / b`` (``a``, ``b`` the smallest
        and largest such bounds); the base's margin (:func:`moved_inertia_margin`), ten
        times over, covers them.
        """
        if not scales:
            return False
        low = min(1.0, *scales)
        high = max(1.0, *scales)
        if self._margin is None:
            self._margin = moved_inertia_margin(self._base.pin_model)
        return self._margin * low / high > 10.0

    def _blocks(self) -> dict[str, tuple[int, int, str]]:
        """Where each link's ``<inertial>`` element is in the base's text, and its indent."""
        if self._where is None:
            text = self._full_text({link.name: SimpleNamespace(inertial=link.inertial)
                                    for link in self._yourdfpy_urdf().robot.links})
            where = {}
            for name in self._inertials:
                head = text.find(f'<link name="{name}">')
                if head < 0 or text.find(f'<link name="{name}">', head + 1) >= 0:
                    continue
                end = text.find("</link>", head)
                start = text.find("<inertial>", head, end)
                stop = text.find("</inertial>", start, end)
                if start < 0 or stop < 0:
                    continue
                indent = text[text.rfind("\n", 0, start) + 1:start]
                if indent.strip():
                    continue
                where[name] = (start, stop + len("</inertial>"), indent)
            self._base_text, self._where = text, where
        return self._where

    def _text(self, links: Mapping[str, Any]) -> str:
        """The URDF text of a variant, as the full route writes it: the base's text with
        the changed links' ``<inertial>`` elements written again."""
        with self._lock:
            where = self._blocks()
            changed = [n for n, link in links.items()
                       if not _same(link.inertial, self._inertials[n])]
            if not all(n in where and links[n].inertial is not None for n in changed):
                return self._full_text(links)
            text = self._base_text
            for name in sorted(changed, key=lambda n: where[n][0], reverse=True):
                start, stop, indent = where[name]
                holder = etree.Element("holder")
                self._yourdfpy_urdf()._write_inertial(holder, links[name].inertial)
                block = etree.tostring(holder[0], pretty_print=True, encoding="unicode")
                text = text[:start] + ("\n" + indent).join(
                    block.rstrip("\n").split("\n")) + text[stop:]
            return text

    def _full_text(self, links: Mapping[str, Any]) -> str:
        """The URDF text of a variant, written whole (the lock held)."""
        urdf = self._yourdfpy_urdf()
        saved = {link.name: link.inertial for link in urdf.robot.links}
        try:
            for link in urdf.robot.links:
                link.inertial = links[link.name].inertial
            xml = urdf.write_xml()
        finally:
            for link in urdf.robot.links:
                link.inertial = saved[link.name]
        return etree.tostring(xml, pretty_print=True, xml_declaration=True,
                              encoding="utf-8").decode()


def _with_model(base: RobotModel, model: pin.Model, overrides: dict[str, Any],
                urdf_text: Any) -> RobotModel:
    """``base`` with another ``pinocchio.Model`` of the same joint tree (link inertials
    changed); ``urdf_text()`` writes its URDF text when it is first asked for."""
    new = object.__new__(type(base))
    new.__dict__.update(base.__dict__)
    new._model = model
    new._pin_data = None  # its own workspace, made when first used
    new._urdf_xml = None
    new._urdf_text = urdf_text
    new.overrides = overrides
    new._inertia_variant_of = base  # its joints are base's (the engines read them once)
    return new
