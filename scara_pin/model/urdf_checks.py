"""Checks of a URDF's structure and of the model built from it, each naming the culprit.

Pinocchio's URDF parser (urdfdom) prints its own lines on stderr and then says only "does
not contain a valid URDF model"; some faults it does not see at all and a run fails much
later with a message about something else (a zero joint axis as a divergence, a joint
that moves no mass as a friction solver that does not converge).  These checks run
before Pinocchio parses the text (:func:`check_urdf_tree`) and on the model it builds
(:func:`check_moved_inertia`), and raise one error naming the joint or link and what is
expected:

* every joint's parent and child name a link of the URDF, no link is the child of two
  joints, and the links form one tree (one root link, no cycle);
* no ``<mimic>`` joint unless asked for: a mimic joint is refused rather than silently
  made an independent degree of freedom (the laws, the friction step and the compiled
  engine treat every joint as independent; following the URDF would need a coupling
  constraint this project does not model).  ``mimic="independent"`` (scenario:
  ``robot.mimic``) makes it an independent joint on purpose, as the Panda examples do
  with the gripper's second finger; or remove the ``<mimic>`` element, or make the joint
  ``type="fixed"``;
* a joint's ``<limit>``, whatever the joint's type (urdfdom reads it on a fixed joint
  too), holds finite numbers, its effort and velocity ``>= 0``; a revolute or prismatic
  joint has one, with ``lower <= upper``;
* a movable joint's ``<axis xyz>`` is three finite numbers, not all zero;
* every movable joint moves some inertia along or about its axis (at the neutral
  configuration or half-way between the limits): otherwise M(q) is singular.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from lxml import etree

from scara_pin.errors import ModelError, URDFError

__all__ = ["JOINT_TYPES", "MOVABLE", "check_moved_inertia", "check_urdf_tree"]

#: The joint types of the URDF specification.
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")

#: The URDF joint types that move (one degree of freedom or more).
MOVABLE = ("revolute", "prismatic", "continuous", "floating", "planar")


def _numbers(text: str | None, what: str, joint: str, where: str) -> list[float]:
    try:
        values = [float(x) for x in (text or "").split()]
    except ValueError:
        raise URDFError(f"URDF {where}: joint '{joint}' {what} is {text!r}; expected "
                        "numbers") from None
    return values


def _check_limit(limit: etree._Element, kind: str, name: str, source: str) -> None:
    """A joint's ``<limit>``: effort and velocity numbers >= 0, lower and upper finite
    numbers (urdfdom refuses anything else, on stderr), ordered on a revolute or
    prismatic joint."""
    for attr in ("effort", "velocity"):
        text = limit.get(attr)
        if text is None:
            raise URDFError(f"URDF {source}: joint '{name}' has a <limit> without "
                            f"{attr}; expected {attr}=\"...\" (a number >= 0)")
        value = _numbers(text, f"limit {attr}", name, source)
        if len(value) != 1 or not 0.0 <= value[0] < math.inf:
            raise URDFError(f"URDF {source}: joint '{name}' has <limit {attr}="
                            f"{text!r}>; expected a finite number >= 0")
    lo = _numbers(limit.get("lower", "0"), "limit lower", name, source)
    hi = _numbers(limit.get("upper", "0"), "limit upper", name, source)
    if len(lo) != 1 or len(hi) != 1 or not all(map(math.isfinite, lo + hi)):
        raise URDFError(f"URDF {source}: joint '{name}' has <limit lower="
                        f"{limit.get('lower')!r} upper={limit.get('upper')!r}>; "
                        "expected two finite numbers")
    if kind in ("revolute", "prismatic") and lo[0] > hi[0]:
        raise URDFError(f"URDF {source}: joint '{name}' has <limit lower="
                        f"\"{lo[0]:g}\" upper=\"{hi[0]:g}\">; expected lower <= upper")


def check_urdf_tree(xml: str | bytes, source: str = "text", *,
                    mimic: str = "refuse") -> None:
    """Check the links and joints of a URDF before Pinocchio parses it.

    Parameters
    ----------
    xml : str or bytes
        The URDF text.
    source : str, optional
        What the text is, for messages (``"'path'"`` or ``"text"``).
    mimic : {"refuse", "independent"}, optional
        Refuse a ``<mimic>`` joint (default), or accept it as an independent joint.

    Raises
    ------
    URDFError
        A joint's parent or child link is missing, a link has two parent joints, the
        tree has several roots or a cycle, a joint mimics another, a joint has an
        unknown type, an origin that is not three numbers, a revolute or prismatic joint
        has no ``<limit>``, a limit lacks its effort or velocity, has ``lower > upper`` or
        is not a number.
    ModelError
        A movable joint's axis is zero or not three finite numbers.
    """
    if mimic not in ("refuse", "independent"):
        raise URDFError(f"mimic={mimic!r}; expected 'refuse' or 'independent'")
    data = xml.encode() if isinstance(xml, str) else xml
    try:
        root = etree.fromstring(data, parser=etree.XMLParser(remove_blank_text=True))
    except etree.XMLSyntaxError as exc:
        raise URDFError(f"URDF {source} is not well-formed XML: {exc}") from None
    if root.tag != "robot":
        raise URDFError(f"URDF {source}: the root element is <{root.tag}>, expected <robot>")
    links = [el.get("name") for el in root.findall("link")]
    if any(not n for n in links):
        raise URDFError(f"URDF {source}: a <link> has no name; expected name=\"...\"")
    seen: set[str] = set()
    for n in links:
        if n in seen:
            raise URDFError(f"URDF {source}: link '{n}' is defined twice")
        seen.add(n)
    parent_of: dict[str, str] = {}
    joints: set[str] = set()
    for el in root.findall("joint"):
        name = el.get("name") or "?"
        if name in joints:
            raise URDFError(f"URDF {source}: joint '{name}' is defined twice")
        joints.add(name)
        kind = el.get("type")
        if kind not in JOINT_TYPES:
            raise URDFError(f"URDF {source}: joint '{name}' has type {kind!r}; expected one "
                            f"of {', '.join(JOINT_TYPES)}")
        origin = el.find("origin")
        for attr in ("xyz", "rpy"):
            text = None if origin is None else origin.get(attr)
            if text is not None:
                xyz = _numbers(text, f"origin {attr}", name, source)
                if len(xyz) != 3 or not all(map(math.isfinite, xyz)):
                    raise URDFError(f"URDF {source}: joint '{name}' has <origin {attr}="
                                    f"{text!r}>; expected three finite numbers")
        ends = {}
        for end in ("parent", "child"):
            tag = el.find(end)
            link = None if tag is None else tag.get("link")
            if not link:
                raise URDFError(f"URDF {source}: joint '{name}' has no <{end} link=...>")
            if link not in seen:
                raise URDFError(f"URDF {source}: joint '{name}' names {end} link '{link}', "
                                "which the URDF does not define; expected one of "
                                f"{sorted(seen)[:8]}")
            ends[end] = link
        child = ends["child"]
        if child in parent_of:
            raise URDFError(f"URDF {source}: link '{child}' is the child of two joints "
                            f"('{parent_of[child]}' and '{name}'); expected a tree")
        parent_of[child] = name
        follows = el.find("mimic")
        if follows is not None and mimic != "independent":
            raise URDFError(
                f"URDF {source}: joint '{name}' mimics joint '{follows.get('joint')}' "
                "(<mimic>), which is not modelled: pass mimic=\"independent\" (scenario: "
                "robot.mimic = \"independent\") to make it an independent joint, remove "
                "the <mimic> element, or make the joint type=\"fixed\"")
        limit = el.find("limit")
        if limit is None and kind in ("revolute", "prismatic"):
            raise URDFError(f"URDF {source}: joint '{name}' is {kind} but has no <limit "
                            "lower upper effort velocity>; expected one (a revolute joint "
                            "without limits is type=\"continuous\")")
        if limit is not None:  # urdfdom reads a <limit> whatever the joint's type
            _check_limit(limit, kind, name, source)
        if kind not in MOVABLE[:3]:
            continue
        axis = el.find("axis")
        if axis is not None:
            xyz = _numbers(axis.get("xyz", "1 0 0"), "axis xyz", name, source)
            if len(xyz) != 3 or not all(map(math.isfinite, xyz)):
                raise ModelError(f"URDF {source}: joint '{name}' has <axis xyz="
                                 f"{axis.get('xyz')!r}>; expected three finite numbers")
            if not any(xyz):
                raise ModelError(f"URDF {source}: joint '{name}' has the zero axis "
                                 "<axis xyz=\"0 0 0\">; expected a non-zero direction")
    roots = [n for n in links if n not in parent_of]
    if len(roots) > 1:
        shown = ", ".join(f"'{n}'" for n in roots[:6]) + (", ..." if len(roots) > 6 else "")
        raise URDFError(f"URDF {source}: {len(roots)} root links ({shown}); expected one "
                        "tree: attach each link to the others by a joint")
    if links and not roots:
        raise URDFError(f"URDF {source}: the joints form a cycle (no root link); expected "
                        "a tree")


#: A diagonal entry, or an eigenvalue, of M(q) below this fraction of the largest is
#: taken for zero (check_moved_inertia).
_NEGLIGIBLE = 1e-12


def _moved_inertia_faults(model: pin.Model
                          ) -> tuple[np.ndarray, bool, np.ndarray | None, float, float]:
    """What :func:`check_moved_inertia` reads off ``M(q)`` at its configurations.

    Returns ``low`` (the joints whose ``M[i, i]`` is negligible at every configuration),
    ``singular`` (``M`` singular at every one), the null direction seen first, and the
    margins by which the model passes: the largest ``lambda_min / lambda_max`` over the
    configurations, and the smallest over the joints of the largest
    ``M[i, i] / max_k M[k, k]``.
    """
    data = model.createData()
    configs = [pin.neutral(model)]
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi - lo < 1e6):
        configs.append(pin.normalize(model, 0.5 * (lo + hi)))
    low = np.ones(model.nv, dtype=bool)
    singular, mode = True, None
    eig_margin, diag_best = 0.0, np.zeros(model.nv)
    for q in configs:
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T  # CRBA fills the upper triangle
        diag = np.diag(M).copy()
        scale = max(float(np.max(np.abs(diag))), 1e-300)
        low &= diag <= _NEGLIGIBLE * scale
        diag_best = np.maximum(diag_best, diag / scale)
        values, vectors = np.linalg.eigh(M)
        ratio = float(values[0]) / max(float(values[-1]), 1e-300)
        eig_margin = max(eig_margin, ratio)
        if ratio > _NEGLIGIBLE:
            singular = False
        elif mode is None:
            mode = vectors[:, 0]
    return low, singular, mode, eig_margin, float(np.min(diag_best))


def moved_inertia_margin(model: pin.Model) -> float:
    """By how much a model passes :func:`check_moved_inertia`: the factor by which its mass
    matrix's conditioning and weakest diagonal may shrink before the check refuses it.

    When every link's spatial inertia of a variant lies between ``a`` and ``b`` times the
    model's (Loewner order, ``0 < a <= 1 <= b``), so does ``M(q)``, and its
    ``lambda_min / lambda_max`` and ``M[i, i] / max_k M[k, k]`` shrink by at most
    ``a / b``: a variant with ``a / b`` above ``1 / margin`` passes the check.

    Parameters
    ----------
    model : pinocchio.Model

    Returns
    -------
    float
        ``min(eig_margin, diag_margin) / 1e-12`` (> 1 when the model passes), 0 for a
        model that fails.
    """
    if model.nv == 0:
        return math.inf
    low, singular, _, eig_margin, diag_margin = _moved_inertia_faults(model)
    if low.any() or singular:
        return 0.0
    return min(eig_margin, diag_margin) / _NEGLIGIBLE


def check_moved_inertia(model: pin.Model, source: str = "URDF") -> None:
    """Refuse a model in which a movable joint moves no inertia (M(q) singular).

    Joint ``i`` moves inertia when ``M(q)[i, i] > 0`` (the inertia of everything it
    carries, about or along its axis, armature included), and the joints move it in
    independent ways when ``M(q)`` is not singular (two joints about one axis are not).
    Checked at the neutral configuration and half-way between the position limits; a
    model is refused when the fault shows at both.

    Parameters
    ----------
    model : pinocchio.Model
    source : str, optional
        What the model is, for messages.

    Raises
    ------
    ModelError
        Naming the joint and the links it moves; or the joints that move the robot the
        same way (M(q) singular although each joint moves some inertia).
    """
    if model.nv == 0:
        return
    low, singular, mode, _, _ = _moved_inertia_faults(model)
    if not low.any():
        if singular and mode is not None:
            which = [model.names[i] for i in range(1, model.njoints)
                     if model.joints[i].nv and np.max(np.abs(
                         mode[model.joints[i].idx_v:model.joints[i].idx_v
                              + model.joints[i].nv])) > 0.1]
            names = " and ".join(f"'{n}'" for n in which)
            raise ModelError(
                f"{source}: joints {names} move the robot the same way (about or along one "
                "axis), so the mass matrix is singular; expected independent joints")
        return
    v = int(np.flatnonzero(low)[0])
    j = next(i for i in range(1, model.njoints) if model.joints[i].idx_v <= v
             < model.joints[i].idx_v + model.joints[i].nv)
    subtree = set(model.subtrees[j])
    moved = [f.name for f in model.frames if f.type == pin.FrameType.BODY
             and f.parentJoint in subtree]
    names = ", ".join(f"'{n}'" for n in moved[:6]) or "no link"
    raise ModelError(
        f"{source}: joint '{model.names[j]}' moves {names} with no mass or inertia along "
        "or about its axis, so the mass matrix is singular; expected a link with mass "
        "(and inertia about a revolute axis) behind every movable joint")


