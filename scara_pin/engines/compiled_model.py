"""A Pinocchio model as plain arrays: the input of the compiled kernels.

:func:`compile_model` reads a ``pinocchio.Model`` (joint tree, joint placements, joint
kinds and axes, body inertias, armature, gravity) into a :class:`CompiledModel`;
:func:`unsupported_reason` says why a model cannot be (a joint kind the kernels do not
have), so that a caller falls back to Pinocchio, never to a wrong answer.  The kernels
are in :mod:`scara_pin.engines.dynamics`; the layouts of the arrays (``jint``, ``jreal``
and the workspace) are described here, where they are written.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pinocchio as pin

from scara_pin.errors import ModelError

__all__ = [
    "JINT_COLS",
    "JREAL_COLS",
    "PRISMATIC",
    "REVOLUTE",
    "SUPPORTED_JOINTS",
    "WS_FIXED_COLS",
    "CompiledModel",
    "compile_model",
    "compiled_of",
    "unsupported_reason",
    "with_inertias",
    "workspace_shape",
]

REVOLUTE = 0
"""Joint kind code of a revolute joint (``jint[i, 1]``)."""
PRISMATIC = 1
"""Joint kind code of a prismatic joint (``jint[i, 1]``)."""

# Pinocchio short name -> (kind code, fixed axis or None for the joint's own axis)
SUPPORTED_JOINTS: dict[str, tuple[int, tuple[float, float, float] | None]] = {
    "JointModelRX": (REVOLUTE, (1.0, 0.0, 0.0)),
    "JointModelRY": (REVOLUTE, (0.0, 1.0, 0.0)),
    "JointModelRZ": (REVOLUTE, (0.0, 0.0, 1.0)),
    "JointModelRevoluteUnaligned": (REVOLUTE, None),
    "JointModelPX": (PRISMATIC, (1.0, 0.0, 0.0)),
    "JointModelPY": (PRISMATIC, (0.0, 1.0, 0.0)),
    "JointModelPZ": (PRISMATIC, (0.0, 0.0, 1.0)),
    "JointModelPrismaticUnaligned": (PRISMATIC, None),
}
"""Pinocchio joint kinds the kernels support: short name -> (kind code, axis or None)."""

# jint columns
_J_PARENT, _J_KIND, _J_IQ, _J_IV = 0, 1, 2, 3
JINT_COLS = 4
"""Columns of ``jint``: parent, kind code, idx_q, idx_v."""

# jreal columns
_R_AXIS = 0  # 3: joint axis in the joint frame
_R_ROT = 3  # 9: rotation of jointPlacements[i], row-major
_R_TRANS = 12  # 3: translation of jointPlacements[i]
_R_MASS = 15  # 1: body mass
_R_H = 16  # 3: first moment of mass, mass * com, in the joint frame
_R_IO = 19  # 9: rotational inertia about the joint frame's origin, row-major
JREAL_COLS = 28
"""Columns of ``jreal``: axis (3), placement rotation (9, row-major), placement translation
(3), mass (1), mass * com (3), rotational inertia about the joint origin (9, row-major)."""

# workspace columns (one row per joint; row i = joint i, row 0 = the universe)
_W_R = 0  # 9: rotation of the parent-from-child placement (liMi), row-major
_W_P = 9  # 3: translation of liMi
_W_V = 12  # 6: spatial velocity (linear, angular) in the joint frame
_W_A = 18  # 6: spatial acceleration
_W_F = 24  # 6: spatial force (linear, angular)
_W_IC = 30  # 13: composite inertia (mass, mass * com, inertia about the origin)
_W_IA = 43  # 36: articulated inertia, 6x6 row-major
_W_PA = 79  # 6: articulated bias force
_W_U = 85  # 6: IA S
_W_DINV = 91  # 1: 1 / (S^T IA S + armature)
_W_UU = 92  # 1: tau - S^T pA
_W_C = 93  # 6: velocity-product acceleration
_W_B = 99  # 1: scratch vector entry (velocity index i - 1)
_W_S = 100  # 48: scratch
WS_FIXED_COLS = 148
"""Workspace columns before the ``nv`` columns that hold the factor of ``M(q)``."""


def workspace_shape(njoints: int, nv: int) -> tuple[int, int]:
    """Shape of a kernel workspace.

    Parameters
    ----------
    njoints : int
        Joints of the model, the universe included (``model.njoints``).
    nv : int
        Size of the velocity vector.

    Returns
    -------
    tuple of int
        ``(njoints, WS_FIXED_COLS + nv)``.
    """
    return (int(njoints), WS_FIXED_COLS + int(nv))


@dataclass(frozen=True, eq=False)
class CompiledModel:
    """A Pinocchio model as plain arrays, the input of the compiled kernels.

    Arrays are indexed by Pinocchio's joint index ``i`` (row 0, the universe, is unused)
    and are read-only.

    Attributes
    ----------
    name : str
        The Pinocchio model's name.
    njoints, nq, nv : int
        As in ``pinocchio.Model`` (here ``nq == nv == njoints - 1``).
    joint_names : tuple of str
        ``model.names``, the universe included.
    joint_kinds : tuple of str
        Pinocchio's short name of each joint (``"universe"`` for joint 0).
    parents : ndarray of int64, shape (njoints,)
        Parent joint of each joint.
    kinds : ndarray of int64, shape (njoints,)
        :data:`REVOLUTE` or :data:`PRISMATIC` (-1 for the universe).
    axes : ndarray, shape (njoints, 3)
        Joint axis in the joint frame.
    placement_rotations, placement_translations : ndarray, shapes (njoints, 3, 3), (njoints, 3)
        ``model.jointPlacements[i]``: the joint frame at ``q = 0`` in its parent's frame.
    masses : ndarray, shape (njoints,)
        Body mass of each joint (``model.inertias[i].mass``).
    coms : ndarray, shape (njoints, 3)
        Centre of mass in the joint frame (``model.inertias[i].lever``).
    inertias : ndarray, shape (njoints, 3, 3)
        Rotational inertia about the centre of mass (``model.inertias[i].inertia``).
    armature : ndarray, shape (nv,)
        ``model.armature``, added to the diagonal of the mass matrix.
    gravity : ndarray, shape (6,)
        ``model.gravity`` as (linear, angular).
    idx_q, idx_v : ndarray of int64, shape (njoints,)
        Index of each joint in the configuration and velocity vectors.
    jint : ndarray of int64, shape (njoints, JINT_COLS)
        Kernel input: parent, kind code, idx_q, idx_v.
    jreal : ndarray, shape (njoints, JREAL_COLS)
        Kernel input: axis, placement rotation (row-major), placement translation, mass,
        mass * com, rotational inertia about the joint origin (row-major).
    """

    name: str
    njoints: int
    nq: int
    nv: int
    joint_names: tuple[str, ...]
    joint_kinds: tuple[str, ...]
    parents: np.ndarray
    kinds: np.ndarray
    axes: np.ndarray
    placement_rotations: np.ndarray
    placement_translations: np.ndarray
    masses: np.ndarray
    coms: np.ndarray
    inertias: np.ndarray
    armature: np.ndarray
    gravity: np.ndarray
    idx_q: np.ndarray
    idx_v: np.ndarray
    jint: np.ndarray
    jreal: np.ndarray

    @property
    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The kernels' model arguments ``(jint, jreal, gravity, armature)``."""
        return (self.jint, self.jreal, self.gravity, self.armature)

    def workspace(self) -> np.ndarray:
        """A new zeroed kernel workspace for this model.

        Returns
        -------
        ndarray, shape ``workspace_shape(njoints, nv)``
        """
        return np.zeros(workspace_shape(self.njoints, self.nv))


# ---------------------------------------------------------------------------- compiling
def _joint_kind(pin_model: pin.Model, i: int) -> tuple[int, np.ndarray] | str:
    """Kind code and axis of joint ``i``, or why it is not supported."""
    jm = pin_model.joints[i]
    short = jm.shortname()
    name = pin_model.names[i]
    supported = ", ".join(s.removeprefix("JointModel") for s in SUPPORTED_JOINTS)
    if short not in SUPPORTED_JOINTS or jm.nq != 1 or jm.nv != 1:
        hint = ""
        if short.startswith("JointModelRUB") or short == "JointModelRevoluteUnboundedUnaligned":
            hint = " (a continuous joint: nq = 2, nv = 1)"
        return (
            f"joint '{name}' (id {i}) is a {short}{hint}, which the compiled dynamics do not "
            f"support (supported: {supported})"
        )
    kind, fixed = SUPPORTED_JOINTS[short]
    if fixed is not None:
        return kind, np.array(fixed, dtype=float)
    axis = np.array(jm.extract().axis, dtype=float).reshape(3)
    if not np.all(np.isfinite(axis)) or (
        kind == REVOLUTE and abs(float(np.linalg.norm(axis)) - 1.0) > 1e-9
    ):
        return (
            f"joint '{name}' (id {i}) is a {short} whose axis {axis.tolist()} is not a finite "
            f"unit vector"
        )
    return kind, axis


def unsupported_reason(pin_model: pin.Model) -> str | None:
    """Why the compiled dynamics cannot represent a model, or None if they can.

    Parameters
    ----------
    pin_model : pinocchio.Model

    Returns
    -------
    str or None
        The message :func:`compile_model` would raise, naming the first offending joint
        and its kind; None when every joint is supported.
    """
    for i in range(1, pin_model.njoints):
        r = _joint_kind(pin_model, i)
        if isinstance(r, str):
            return r
    nvx = getattr(pin_model, "nvExtended", pin_model.nv)
    if pin_model.nq != pin_model.njoints - 1 or pin_model.nv != pin_model.njoints - 1 \
            or nvx != pin_model.nv:
        return (
            f"model '{pin_model.name}' has nq = {pin_model.nq}, nv = {pin_model.nv} for "
            f"{pin_model.njoints - 1} joints (mimic or multi-DOF joints are not supported)"
        )
    return None


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def compiled_of(model: Any) -> CompiledModel:
    """``compile_model(model.pin_model)``, kept on ``model`` for the next call.

    A :class:`~scara_pin.model.RobotModel`'s Pinocchio model is not changed after it is
    built, so its arrays are read once (a sweep's worker runs many samples on one
    controller model).

    Parameters
    ----------
    model : RobotModel
        Anything with a ``pin_model``.

    Returns
    -------
    CompiledModel
    """
    pm = model.pin_model
    kept = getattr(model, "_compiled_model", None)
    if kept is not None and kept[0] is pm:
        return kept[1]
    base = getattr(model, "_inertia_variant_of", None)  # same joints, other inertias
    cm = with_inertias(compiled_of(base), pm) if base is not None else compile_model(pm)
    try:
        model._compiled_model = (pm, cm)
    except AttributeError:  # a model that keeps no attributes: read it each time
        pass
    return cm


def compile_model(pin_model: pin.Model) -> CompiledModel:
    """Read a Pinocchio model into a :class:`CompiledModel`.

    Parameters
    ----------
    pin_model : pinocchio.Model
        A fixed-base tree of supported joints (see the module's docstring).

    Returns
    -------
    CompiledModel
        A snapshot: later changes of ``pin_model`` are not seen.

    Raises
    ------
    ModelError
        A joint the kernels do not support, named with its kind (the message of
        :func:`unsupported_reason`).
    """
    reason = unsupported_reason(pin_model)
    if reason is not None:
        raise ModelError(f"compiled dynamics: {reason}")
    nj = pin_model.njoints
    nv = pin_model.nv
    parents = np.zeros(nj, dtype=np.int64)
    kinds = np.full(nj, -1, dtype=np.int64)
    idx_q = np.zeros(nj, dtype=np.int64)
    idx_v = np.zeros(nj, dtype=np.int64)
    axes = np.zeros((nj, 3))
    rots = np.zeros((nj, 3, 3))
    rots[0] = np.eye(3)
    trans = np.zeros((nj, 3))
    shorts = ["universe"]
    for i in range(1, nj):
        kind, axis = _joint_kind(pin_model, i)  # type: ignore[misc]  # checked above
        jm = pin_model.joints[i]
        parents[i] = pin_model.parents[i]
        kinds[i] = kind
        idx_q[i] = jm.idx_q
        idx_v[i] = jm.idx_v
        axes[i] = axis
        placement = pin_model.jointPlacements[i]
        rots[i] = placement.rotation
        trans[i] = placement.translation
        shorts.append(jm.shortname())
    jint = np.zeros((nj, JINT_COLS), dtype=np.int64)
    jint[:, _J_PARENT] = parents
    jint[:, _J_KIND] = kinds
    jint[:, _J_IQ] = idx_q
    jint[:, _J_IV] = idx_v
    jreal = np.zeros((nj, JREAL_COLS))
    jreal[:, _R_AXIS:_R_AXIS + 3] = axes
    jreal[:, _R_ROT:_R_ROT + 9] = rots.reshape(nj, 9)
    jreal[:, _R_TRANS:_R_TRANS + 3] = trans
    masses, coms, inertias = _inertial_into(pin_model, jreal)
    g = pin_model.gravity
    return CompiledModel(
        name=str(pin_model.name),
        njoints=int(nj),
        nq=int(pin_model.nq),
        nv=int(nv),
        joint_names=tuple(str(n) for n in pin_model.names),
        joint_kinds=tuple(shorts),
        parents=_frozen(parents),
        kinds=_frozen(kinds),
        axes=_frozen(axes),
        placement_rotations=_frozen(rots),
        placement_translations=_frozen(trans),
        masses=_frozen(masses),
        coms=_frozen(coms),
        inertias=_frozen(inertias),
        armature=_frozen(np.array(pin_model.armature, dtype=float).reshape(nv)),
        gravity=_frozen(np.concatenate([np.asarray(g.linear, float), np.asarray(g.angular,
                                                                                float)])),
        idx_q=_frozen(idx_q),
        idx_v=_frozen(idx_v),
        jint=_frozen(jint),
        jreal=_frozen(jreal),
    )


def _inertial_into(pin_model: pin.Model, jreal: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The bodies' masses, centres of mass and inertias, written into ``jreal`` too."""
    nj = pin_model.njoints
    masses = np.zeros(nj)
    coms = np.zeros((nj, 3))
    inertias = np.zeros((nj, 3, 3))
    for i in range(1, nj):
        inertia = pin_model.inertias[i]
        masses[i] = inertia.mass
        coms[i] = inertia.lever
        inertias[i] = inertia.inertia
    # Io = Ic - m [c]x^2: off the diagonal -m c_r c_c, on it m times the sum of the squares
    # of the two other coordinates (not m (|c|^2 - c_k^2), which would cancel)
    outer = coms[:, :, None] * coms[:, None, :]
    sq = coms**2
    others = np.stack([sq[:, 1] + sq[:, 2], sq[:, 0] + sq[:, 2], sq[:, 0] + sq[:, 1]], axis=1)
    parallel = -outer
    for k in range(3):
        parallel[:, k, k] = others[:, k]
    inertia_o = inertias + masses[:, None, None] * parallel
    jreal[:, _R_MASS] = masses
    jreal[:, _R_H:_R_H + 3] = masses[:, None] * coms
    jreal[:, _R_IO:_R_IO + 9] = inertia_o.reshape(nj, 9)
    return masses, coms, inertias


def with_inertias(base: CompiledModel, pin_model: pin.Model) -> CompiledModel:
    """``compile_model(pin_model)`` for a model that differs from ``base``'s in its bodies'
    inertias only (a sweep's link-mass variant): the same arrays, the joints not read
    again.

    Parameters
    ----------
    base : CompiledModel
        The compiled model of the same joint tree.
    pin_model : pinocchio.Model
        The variant (same joints, placements, armature and gravity as ``base``'s).

    Returns
    -------
    CompiledModel
    """
    jreal = base.jreal.copy()
    masses, coms, inertias = _inertial_into(pin_model, jreal)
    return replace(base, masses=_frozen(masses), coms=_frozen(coms),
                   inertias=_frozen(inertias), jreal=_frozen(jreal))
