"""Compiled rigid-body dynamics built from a Pinocchio model.

:func:`compile_model` reads a ``pinocchio.Model`` (joint tree, joint placements, joint
kinds and axes, body inertias, armature, gravity) into plain numpy arrays, a
:class:`CompiledModel`. numba kernels then compute, on those arrays only, the same
quantities as Pinocchio:

==========================  ==================================  ============================
function                    kernel (into preallocated arrays)   Pinocchio
==========================  ==================================  ============================
:func:`rnea`                :func:`rnea_into`                   ``pinocchio.rnea``
:func:`nonlinear_effects`   :func:`nonlinear_effects_into`      ``pinocchio.nonLinearEffects``
:func:`gravity`             :func:`gravity_into`                ``computeGeneralizedGravity``
:func:`crba`                :func:`crba_into`                   ``pinocchio.crba``
:func:`aba`                 :func:`aba_into`                    ``pinocchio.aba``
:func:`minverse`            :func:`minverse_into`               ``computeMinverse``
==========================  ==================================  ============================

The algorithms are Featherstone's ("Rigid Body Dynamics Algorithms", 2008): the
recursive Newton-Euler algorithm, the composite-rigid-body algorithm and the
articulated-body algorithm, in each joint's local frame, with Pinocchio's conventions
(spatial vectors ordered linear then angular; ``model.armature`` added to the diagonal of
the joint-space inertia matrix, and so ``armature * a`` to the RNEA torque, as
Pinocchio's ``crba``, ``rnea`` and ``aba`` do).

Supported
---------
Fixed-base trees (serial or branched) whose joints all are one of

* revolute ``JointModelRX``, ``RY``, ``RZ``, ``RevoluteUnaligned`` (unit axis);
* prismatic ``JointModelPX``, ``PY``, ``PZ``, ``PrismaticUnaligned`` (any axis).

Not supported, and refused
--------------------------
Every other joint kind: continuous (unbounded) joints ``RUBX/RUBY/RUBZ`` and
``RevoluteUnboundedUnaligned`` (``nq = 2``, ``nv = 1``), free-flyers, planar, spherical,
translation, universal, helical, ellipsoid, composite and mimic joints. On such a model
:func:`compile_model` raises :class:`~scara_pin.errors.ModelError` naming the joint and its
kind, and :func:`unsupported_reason` returns the same message: a caller (the compiled
engine) then falls back to Pinocchio, never to a wrong answer.

Kernels
-------
The ``*_into`` kernels are ``numba.njit(cache=True, nogil=True)`` functions whose arguments
are arrays only, so a compiled loop can call them. Each takes the model's four arrays
``jint, jreal, grav, armature`` (``CompiledModel.arrays``) first, then the state, the output
array and a workspace from :meth:`CompiledModel.workspace` (``workspace_shape``); they
allocate nothing. The layouts of those arrays are described at :class:`CompiledModel`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from scara_pin.errors import ModelError, ShapeError
from scara_pin.jit import jit

try:  # the helpers are inlined into the kernels (measured: about 20 % faster)
    import numba

    _inline = numba.njit(cache=True, nogil=True, inline="always")
except ImportError:  # pragma: no cover - numba is a dependency
    _inline = jit

__all__ = [
    "JINT_COLS",
    "JREAL_COLS",
    "PRISMATIC",
    "REVOLUTE",
    "SUPPORTED_JOINTS",
    "WS_FIXED_COLS",
    "CompiledModel",
    "aba",
    "aba_articulated_into",
    "aba_crba_into",
    "aba_into",
    "cholesky_into",
    "cholesky_solve_into",
    "compile_model",
    "crba",
    "crba_into",
    "crba_nle_into",
    "gravity",
    "gravity_into",
    "ltl_into",
    "ltl_solve_into",
    "minverse",
    "minverse_articulated_into",
    "minverse_into",
    "minverse_ltl_into",
    "nonlinear_effects",
    "nonlinear_effects_into",
    "rnea",
    "rnea_into",
    "unsupported_reason",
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
    masses = np.zeros(nj)
    coms = np.zeros((nj, 3))
    inertias = np.zeros((nj, 3, 3))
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
        inertia = pin_model.inertias[i]
        masses[i] = inertia.mass
        coms[i] = inertia.lever
        inertias[i] = inertia.inertia
        shorts.append(jm.shortname())
    # Io = Ic - m [c]x^2: off the diagonal -m c_r c_c, on it m times the sum of the squares
    # of the two other coordinates (not m (|c|^2 - c_k^2), which would cancel)
    outer = coms[:, :, None] * coms[:, None, :]
    sq = coms**2
    others = np.stack([sq[:, 1] + sq[:, 2], sq[:, 0] + sq[:, 2], sq[:, 0] + sq[:, 1]], axis=1)
    parallel = -outer
    for k in range(3):
        parallel[:, k, k] = others[:, k]
    inertia_o = inertias + masses[:, None, None] * parallel
    jint = np.zeros((nj, JINT_COLS), dtype=np.int64)
    jint[:, _J_PARENT] = parents
    jint[:, _J_KIND] = kinds
    jint[:, _J_IQ] = idx_q
    jint[:, _J_IV] = idx_v
    jreal = np.zeros((nj, JREAL_COLS))
    jreal[:, _R_AXIS:_R_AXIS + 3] = axes
    jreal[:, _R_ROT:_R_ROT + 9] = rots.reshape(nj, 9)
    jreal[:, _R_TRANS:_R_TRANS + 3] = trans
    jreal[:, _R_MASS] = masses
    jreal[:, _R_H:_R_H + 3] = masses[:, None] * coms
    jreal[:, _R_IO:_R_IO + 9] = inertia_o.reshape(nj, 9)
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


# ---------------------------------------------------------------------------- kernels
@_inline
def _kinematics(jint, jreal, q, ws):  # pragma: no cover - compiled
    """liMi of every joint into ws[:, _W_R:_W_P + 3]."""
    nj = jint.shape[0]
    for i in range(1, nj):
        qi = q[jint[i, _J_IQ]]
        ax0 = jreal[i, _R_AXIS]
        ax1 = jreal[i, _R_AXIS + 1]
        ax2 = jreal[i, _R_AXIS + 2]
        if jint[i, _J_KIND] == REVOLUTE:
            s = np.sin(qi)
            c = np.cos(qi)
            t = 1.0 - c
            # Rodrigues: R_J = c I + s [a]x + (1 - c) a a^T
            j00 = c + t * ax0 * ax0
            j11 = c + t * ax1 * ax1
            j22 = c + t * ax2 * ax2
            j01 = t * ax0 * ax1 - s * ax2
            j10 = t * ax0 * ax1 + s * ax2
            j02 = t * ax0 * ax2 + s * ax1
            j20 = t * ax0 * ax2 - s * ax1
            j12 = t * ax1 * ax2 - s * ax0
            j21 = t * ax1 * ax2 + s * ax0
            for r in range(3):
                p0 = jreal[i, _R_ROT + 3 * r]
                p1 = jreal[i, _R_ROT + 3 * r + 1]
                p2 = jreal[i, _R_ROT + 3 * r + 2]
                ws[i, _W_R + 3 * r] = p0 * j00 + p1 * j10 + p2 * j20
                ws[i, _W_R + 3 * r + 1] = p0 * j01 + p1 * j11 + p2 * j21
                ws[i, _W_R + 3 * r + 2] = p0 * j02 + p1 * j12 + p2 * j22
                ws[i, _W_P + r] = jreal[i, _R_TRANS + r]
        else:
            d0 = ax0 * qi
            d1 = ax1 * qi
            d2 = ax2 * qi
            for r in range(3):
                p0 = jreal[i, _R_ROT + 3 * r]
                p1 = jreal[i, _R_ROT + 3 * r + 1]
                p2 = jreal[i, _R_ROT + 3 * r + 2]
                ws[i, _W_R + 3 * r] = p0
                ws[i, _W_R + 3 * r + 1] = p1
                ws[i, _W_R + 3 * r + 2] = p2
                ws[i, _W_P + r] = jreal[i, _R_TRANS + r] + p0 * d0 + p1 * d1 + p2 * d2


@_inline
def _motion_to_child(ws, i, dst, m0, m1, m2, m3, m4, m5):  # pragma: no cover
    """ws[i, dst:dst+6] = X_{i<-parent} m, m = (lin, ang) in the parent frame."""
    # child: w = R^T w_p ; l = R^T (l_p + w_p x p)
    px = ws[i, _W_P]
    py = ws[i, _W_P + 1]
    pz = ws[i, _W_P + 2]
    l0 = m0 + m4 * pz - m5 * py
    l1 = m1 + m5 * px - m3 * pz
    l2 = m2 + m3 * py - m4 * px
    for c in range(3):
        r0 = ws[i, _W_R + c]
        r1 = ws[i, _W_R + 3 + c]
        r2 = ws[i, _W_R + 6 + c]
        ws[i, dst + c] = r0 * l0 + r1 * l1 + r2 * l2
        ws[i, dst + 3 + c] = r0 * m3 + r1 * m4 + r2 * m5


@_inline
def _force_to_parent(ws, i, src, par, dst):  # pragma: no cover
    """ws[par, dst:dst+6] += X*_{parent<-i} ws[i, src:src+6]."""
    f0 = ws[i, src]
    f1 = ws[i, src + 1]
    f2 = ws[i, src + 2]
    n0 = ws[i, src + 3]
    n1 = ws[i, src + 4]
    n2 = ws[i, src + 5]
    px = ws[i, _W_P]
    py = ws[i, _W_P + 1]
    pz = ws[i, _W_P + 2]
    # f_p = R f ; n_p = R n + p x f_p
    g0 = ws[i, _W_R] * f0 + ws[i, _W_R + 1] * f1 + ws[i, _W_R + 2] * f2
    g1 = ws[i, _W_R + 3] * f0 + ws[i, _W_R + 4] * f1 + ws[i, _W_R + 5] * f2
    g2 = ws[i, _W_R + 6] * f0 + ws[i, _W_R + 7] * f1 + ws[i, _W_R + 8] * f2
    k0 = ws[i, _W_R] * n0 + ws[i, _W_R + 1] * n1 + ws[i, _W_R + 2] * n2
    k1 = ws[i, _W_R + 3] * n0 + ws[i, _W_R + 4] * n1 + ws[i, _W_R + 5] * n2
    k2 = ws[i, _W_R + 6] * n0 + ws[i, _W_R + 7] * n1 + ws[i, _W_R + 8] * n2
    ws[par, dst] += g0
    ws[par, dst + 1] += g1
    ws[par, dst + 2] += g2
    ws[par, dst + 3] += k0 + py * g2 - pz * g1
    ws[par, dst + 4] += k1 + pz * g0 - px * g2
    ws[par, dst + 5] += k2 + px * g1 - py * g0


@jit
def _rnea_core(jint, jreal, grav, armature, q, v, a, tau, ws, use_v, use_a, use_g,
               kin=True):
    # pragma: no cover - compiled
    """RNEA with optional velocity, acceleration and gravity terms (``kin`` False: the
    joint placements of ``ws`` are already those of ``q``)."""
    nj = jint.shape[0]
    if kin:
        _kinematics(jint, jreal, q, ws)
    for i in range(1, nj):
        par = jint[i, _J_PARENT]
        iv = jint[i, _J_IV]
        if par == 0:
            if use_g:
                _motion_to_child(ws, i, _W_A, -grav[0], -grav[1], -grav[2],
                                 -grav[3], -grav[4], -grav[5])
            else:
                _motion_to_child(ws, i, _W_A, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            for k in range(6):
                ws[i, _W_V + k] = 0.0
        else:
            _motion_to_child(ws, i, _W_A, ws[par, _W_A], ws[par, _W_A + 1],
                             ws[par, _W_A + 2], ws[par, _W_A + 3], ws[par, _W_A + 4],
                             ws[par, _W_A + 5])
            if use_v:
                _motion_to_child(ws, i, _W_V, ws[par, _W_V], ws[par, _W_V + 1],
                                 ws[par, _W_V + 2], ws[par, _W_V + 3], ws[par, _W_V + 4],
                                 ws[par, _W_V + 5])
            else:
                for k in range(6):
                    ws[i, _W_V + k] = 0.0
        ax0 = jreal[i, _R_AXIS]
        ax1 = jreal[i, _R_AXIS + 1]
        ax2 = jreal[i, _R_AXIS + 2]
        off = 3 if jint[i, _J_KIND] == REVOLUTE else 0
        if use_a:
            qdd = a[iv]
            ws[i, _W_A + off] += ax0 * qdd
            ws[i, _W_A + off + 1] += ax1 * qdd
            ws[i, _W_A + off + 2] += ax2 * qdd
        if use_v:
            qd = v[iv]
            s0 = ax0 * qd
            s1 = ax1 * qd
            s2 = ax2 * qd
            # a += v_i x (S qd) with v_i the parent's part (v_i x v_i = 0 anyway)
            l0 = ws[i, _W_V]
            l1 = ws[i, _W_V + 1]
            l2 = ws[i, _W_V + 2]
            w0 = ws[i, _W_V + 3]
            w1 = ws[i, _W_V + 4]
            w2 = ws[i, _W_V + 5]
            if off == 3:  # S qd = (0, s): (l x s, w x s)
                ws[i, _W_A] += l1 * s2 - l2 * s1
                ws[i, _W_A + 1] += l2 * s0 - l0 * s2
                ws[i, _W_A + 2] += l0 * s1 - l1 * s0
                ws[i, _W_A + 3] += w1 * s2 - w2 * s1
                ws[i, _W_A + 4] += w2 * s0 - w0 * s2
                ws[i, _W_A + 5] += w0 * s1 - w1 * s0
            else:  # S qd = (s, 0): (w x s, 0)
                ws[i, _W_A] += w1 * s2 - w2 * s1
                ws[i, _W_A + 1] += w2 * s0 - w0 * s2
                ws[i, _W_A + 2] += w0 * s1 - w1 * s0
            ws[i, _W_V + off] += s0
            ws[i, _W_V + off + 1] += s1
            ws[i, _W_V + off + 2] += s2
        # f = I a + v x* (I v), I = (m, h, Io): I (l, w) = (m l + w x h, Io w + h x l)
        m = jreal[i, _R_MASS]
        h0 = jreal[i, _R_H]
        h1 = jreal[i, _R_H + 1]
        h2 = jreal[i, _R_H + 2]
        l0 = ws[i, _W_A]
        l1 = ws[i, _W_A + 1]
        l2 = ws[i, _W_A + 2]
        w0 = ws[i, _W_A + 3]
        w1 = ws[i, _W_A + 4]
        w2 = ws[i, _W_A + 5]
        f0 = m * l0 + w1 * h2 - w2 * h1
        f1 = m * l1 + w2 * h0 - w0 * h2
        f2 = m * l2 + w0 * h1 - w1 * h0
        n0 = (jreal[i, _R_IO] * w0 + jreal[i, _R_IO + 1] * w1 + jreal[i, _R_IO + 2] * w2
              + h1 * l2 - h2 * l1)
        n1 = (jreal[i, _R_IO + 3] * w0 + jreal[i, _R_IO + 4] * w1 + jreal[i, _R_IO + 5] * w2
              + h2 * l0 - h0 * l2)
        n2 = (jreal[i, _R_IO + 6] * w0 + jreal[i, _R_IO + 7] * w1 + jreal[i, _R_IO + 8] * w2
              + h0 * l1 - h1 * l0)
        if use_v:
            l0 = ws[i, _W_V]
            l1 = ws[i, _W_V + 1]
            l2 = ws[i, _W_V + 2]
            w0 = ws[i, _W_V + 3]
            w1 = ws[i, _W_V + 4]
            w2 = ws[i, _W_V + 5]
            g0 = m * l0 + w1 * h2 - w2 * h1
            g1 = m * l1 + w2 * h0 - w0 * h2
            g2 = m * l2 + w0 * h1 - w1 * h0
            k0 = (jreal[i, _R_IO] * w0 + jreal[i, _R_IO + 1] * w1 + jreal[i, _R_IO + 2] * w2
                  + h1 * l2 - h2 * l1)
            k1 = (jreal[i, _R_IO + 3] * w0 + jreal[i, _R_IO + 4] * w1
                  + jreal[i, _R_IO + 5] * w2 + h2 * l0 - h0 * l2)
            k2 = (jreal[i, _R_IO + 6] * w0 + jreal[i, _R_IO + 7] * w1
                  + jreal[i, _R_IO + 8] * w2 + h0 * l1 - h1 * l0)
            # v x* (g, k) = (w x g, w x k + l x g)
            f0 += w1 * g2 - w2 * g1
            f1 += w2 * g0 - w0 * g2
            f2 += w0 * g1 - w1 * g0
            n0 += w1 * k2 - w2 * k1 + l1 * g2 - l2 * g1
            n1 += w2 * k0 - w0 * k2 + l2 * g0 - l0 * g2
            n2 += w0 * k1 - w1 * k0 + l0 * g1 - l1 * g0
        ws[i, _W_F] = f0
        ws[i, _W_F + 1] = f1
        ws[i, _W_F + 2] = f2
        ws[i, _W_F + 3] = n0
        ws[i, _W_F + 4] = n1
        ws[i, _W_F + 5] = n2
    for i in range(nj - 1, 0, -1):
        par = jint[i, _J_PARENT]
        iv = jint[i, _J_IV]
        off = _W_F + 3 if jint[i, _J_KIND] == REVOLUTE else _W_F
        t = (jreal[i, _R_AXIS] * ws[i, off] + jreal[i, _R_AXIS + 1] * ws[i, off + 1]
             + jreal[i, _R_AXIS + 2] * ws[i, off + 2])
        if use_a:
            t += armature[iv] * a[iv]
        tau[iv] = t
        if par > 0:
            _force_to_parent(ws, i, _W_F, par, _W_F)


@jit
def rnea_into(jint, jreal, grav, armature, q, v, a, tau, ws):  # pragma: no cover
    """Inverse dynamics ``tau = M(q) a + C(q, v) v + g(q)`` into ``tau`` (a kernel).

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays``.
    q, v, a : ndarray, shape (nv,)
        Configuration, velocity, acceleration.
    tau : ndarray, shape (nv,)
        Output: the joint torques, as ``pinocchio.rnea`` (``armature * a`` included).
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten.
    """
    _rnea_core(jint, jreal, grav, armature, q, v, a, tau, ws, True, True, True)


@jit
def nonlinear_effects_into(jint, jreal, grav, armature, q, v, out, ws):  # pragma: no cover
    """Nonlinear effects ``C(q, v) v + g(q)`` into ``out`` (a kernel).

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays``.
    q, v : ndarray, shape (nv,)
        Configuration and velocity.
    out : ndarray, shape (nv,)
        Output, as ``pinocchio.nonLinearEffects``.
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten.
    """
    _rnea_core(jint, jreal, grav, armature, q, v, v, out, ws, True, False, True)


@jit
def gravity_into(jint, jreal, grav, armature, q, out, ws):  # pragma: no cover
    """Generalised gravity ``g(q)`` into ``out`` (a kernel).

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays``.
    q : ndarray, shape (nv,)
        Configuration.
    out : ndarray, shape (nv,)
        Output, as ``pinocchio.computeGeneralizedGravity``.
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten.
    """
    _rnea_core(jint, jreal, grav, armature, q, q, q, out, ws, False, False, True)


@jit
def _crba_core(jint, jreal, armature, M, ws):  # pragma: no cover - compiled
    """CRBA on the placements already in ``ws`` (by ``_kinematics``)."""
    nj = jint.shape[0]
    n = M.shape[0]
    for r in range(n):  # entries of joints on different branches stay zero
        for c in range(n):
            M[r, c] = 0.0
    for i in range(1, nj):
        ws[i, _W_IC] = jreal[i, _R_MASS]
        for k in range(3):
            ws[i, _W_IC + 1 + k] = jreal[i, _R_H + k]
        for k in range(9):
            ws[i, _W_IC + 4 + k] = jreal[i, _R_IO + k]
    for i in range(nj - 1, 0, -1):
        par = jint[i, _J_PARENT]
        iv = jint[i, _J_IV]
        m = ws[i, _W_IC]
        h0 = ws[i, _W_IC + 1]
        h1 = ws[i, _W_IC + 2]
        h2 = ws[i, _W_IC + 3]
        a0 = jreal[i, _R_AXIS]
        a1 = jreal[i, _R_AXIS + 1]
        a2 = jreal[i, _R_AXIS + 2]
        # F = Ic S
        if jint[i, _J_KIND] == REVOLUTE:  # S = (0, a): (a x h, Io a)
            f0 = a1 * h2 - a2 * h1
            f1 = a2 * h0 - a0 * h2
            f2 = a0 * h1 - a1 * h0
            n0 = ws[i, _W_IC + 4] * a0 + ws[i, _W_IC + 5] * a1 + ws[i, _W_IC + 6] * a2
            n1 = ws[i, _W_IC + 7] * a0 + ws[i, _W_IC + 8] * a1 + ws[i, _W_IC + 9] * a2
            n2 = ws[i, _W_IC + 10] * a0 + ws[i, _W_IC + 11] * a1 + ws[i, _W_IC + 12] * a2
            M[iv, iv] = a0 * n0 + a1 * n1 + a2 * n2 + armature[iv]
        else:  # S = (a, 0): (m a, h x a)
            f0 = m * a0
            f1 = m * a1
            f2 = m * a2
            n0 = h1 * a2 - h2 * a1
            n1 = h2 * a0 - h0 * a2
            n2 = h0 * a1 - h1 * a0
            M[iv, iv] = a0 * f0 + a1 * f1 + a2 * f2 + armature[iv]
        ws[i, _W_F] = f0
        ws[i, _W_F + 1] = f1
        ws[i, _W_F + 2] = f2
        ws[i, _W_F + 3] = n0
        ws[i, _W_F + 4] = n1
        ws[i, _W_F + 5] = n2
        j = i
        while jint[j, _J_PARENT] > 0:
            pj = jint[j, _J_PARENT]
            for k in range(6):
                ws[pj, _W_F + k] = 0.0
            _force_to_parent(ws, j, _W_F, pj, _W_F)
            j = pj
            jv = jint[j, _J_IV]
            off = _W_F + 3 if jint[j, _J_KIND] == REVOLUTE else _W_F
            mij = (jreal[j, _R_AXIS] * ws[j, off] + jreal[j, _R_AXIS + 1] * ws[j, off + 1]
                   + jreal[j, _R_AXIS + 2] * ws[j, off + 2])
            M[iv, jv] = mij
            M[jv, iv] = mij
        if par > 0:
            # Ic_par += X^T Ic_i X with liMi = (R, p): m' = m ; h' = R h + m p ;
            # Io' = R Io R^T - [(hr p^T + p hr^T + m p p^T) - (2 hr.p + m |p|^2) I], hr = R h
            px = ws[i, _W_P]
            py = ws[i, _W_P + 1]
            pz = ws[i, _W_P + 2]
            r = ws[i, _W_R:_W_R + 9]
            hr0 = r[0] * h0 + r[1] * h1 + r[2] * h2
            hr1 = r[3] * h0 + r[4] * h1 + r[5] * h2
            hr2 = r[6] * h0 + r[7] * h1 + r[8] * h2
            # T = R Io R^T
            io = ws[i, _W_IC + 4:_W_IC + 13]
            # B = R Io (row-major), then T = B R^T
            b = ws[i, _W_S:_W_S + 9]  # scratch
            for rr in range(3):
                for cc in range(3):
                    b[3 * rr + cc] = (r[3 * rr] * io[cc] + r[3 * rr + 1] * io[3 + cc]
                                      + r[3 * rr + 2] * io[6 + cc])
            # Io' = T - [(hr p^T + p hr^T + m p p^T) - (2 hr.p + m |p|^2) I]: the diagonal
            # as sums over the two other coordinates, e_j = 2 hr_j p_j + m p_j^2, so that no
            # large term cancels (a light body far along its own joint axis keeps its
            # small inertia about that axis to full relative precision)
            e0 = 2.0 * hr0 * px + m * px * px
            e1 = 2.0 * hr1 * py + m * py * py
            e2 = 2.0 * hr2 * pz + m * pz * pz
            for rr in range(3):
                hrr = hr0 if rr == 0 else (hr1 if rr == 1 else hr2)
                prr = px if rr == 0 else (py if rr == 1 else pz)
                for cc in range(3):
                    t = (b[3 * rr] * r[3 * cc] + b[3 * rr + 1] * r[3 * cc + 1]
                         + b[3 * rr + 2] * r[3 * cc + 2])
                    if rr == cc:
                        t += (e1 + e2) if rr == 0 else ((e0 + e2) if rr == 1 else (e0 + e1))
                    else:
                        hcc = hr0 if cc == 0 else (hr1 if cc == 1 else hr2)
                        pcc = px if cc == 0 else (py if cc == 1 else pz)
                        t -= hrr * pcc + prr * hcc + m * prr * pcc
                    ws[par, _W_IC + 4 + 3 * rr + cc] += t
            ws[par, _W_IC] += m
            ws[par, _W_IC + 1] += hr0 + m * px
            ws[par, _W_IC + 2] += hr1 + m * py
            ws[par, _W_IC + 3] += hr2 + m * pz


@jit
def crba_into(jint, jreal, grav, armature, q, M, ws):  # pragma: no cover
    """Joint-space inertia matrix ``M(q)``, full and symmetric, into ``M`` (a kernel).

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays`` (``grav`` is not used).
    q : ndarray, shape (nv,)
        Configuration.
    M : ndarray, shape (nv, nv)
        Output: the mass matrix, armature on the diagonal, both triangles filled.
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten.
    """
    _kinematics(jint, jreal, q, ws)
    _crba_core(jint, jreal, armature, M, ws)


@jit
def crba_nle_into(jint, jreal, grav, armature, q, v, M, nle, ws):  # pragma: no cover
    """The mass matrix and the nonlinear effects at ``(q, v)`` at once (a kernel).

    One kinematics pass serves both: the cost of :func:`crba_into` plus
    :func:`nonlinear_effects_into` without the second pass.

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays``.
    q, v : ndarray, shape (nv,)
    M : ndarray, shape (nv, nv)
        Output: as :func:`crba_into`.
    nle : ndarray, shape (nv,)
        Output: as :func:`nonlinear_effects_into`.
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten.
    """
    _kinematics(jint, jreal, q, ws)
    _crba_core(jint, jreal, armature, M, ws)
    _rnea_core(jint, jreal, grav, armature, q, v, v, nle, ws, True, False, True, False)


@jit
def cholesky_into(M, L):  # pragma: no cover - compiled
    """Cholesky factor ``M = L L^T`` of a symmetric positive-definite matrix (a kernel).

    Parameters
    ----------
    M : ndarray, shape (n, n)
        The matrix; only its lower triangle is read. May be the same array as ``L``.
    L : ndarray, shape (n, n)
        Output: the lower-triangular factor (the strict upper triangle is not written).

    Returns
    -------
    bool
        False if a pivot was not positive (``L`` is then incomplete).
    """
    n = M.shape[0]
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return False
        d = np.sqrt(d)
        L[j, j] = d
        inv = 1.0 / d
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s * inv
    return True


@jit
def cholesky_solve_into(L, b, x):  # pragma: no cover - compiled
    """Solve ``L L^T x = b`` with a factor from :func:`cholesky_into` (a kernel).

    Parameters
    ----------
    L : ndarray, shape (n, n)
        Lower-triangular Cholesky factor.
    b : ndarray, shape (n,)
        Right-hand side.
    x : ndarray, shape (n,)
        Output; may be the same array as ``b``.
    """
    n = L.shape[0]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]


@jit
def ltl_into(jint, M):  # pragma: no cover - compiled
    """Factor a joint-space inertia matrix as ``M = L^T L``, from the leaves (a kernel).

    Featherstone's LTL factorisation (RBDA, section 6.5): ``L`` is lower triangular with
    the sparsity of the kinematic tree, and eliminating the leaves first keeps the
    pivots those of the articulated-body algorithm, so a light distal body (a small pivot)
    costs no accuracy, unlike a Cholesky factorisation from the root.

    Parameters
    ----------
    jint : ndarray of int64
        The model's ``jint`` (parents and velocity indices).
    M : ndarray, shape (nv, nv)
        Input ``M(q)`` (lower triangle read); output ``L`` in its lower triangle
        (the strict upper triangle is left as it was).

    Returns
    -------
    bool
        False if a pivot was not positive (``M`` is then partly overwritten).
    """
    nj = jint.shape[0]
    for k in range(nj - 1, 0, -1):
        kv = jint[k, _J_IV]
        d = M[kv, kv]
        if not d > 0.0:
            return False
        d = np.sqrt(d)
        M[kv, kv] = d
        inv = 1.0 / d
        i = jint[k, _J_PARENT]
        while i > 0:
            M[kv, jint[i, _J_IV]] *= inv
            i = jint[i, _J_PARENT]
        i = jint[k, _J_PARENT]
        while i > 0:
            iv = jint[i, _J_IV]
            lki = M[kv, iv]
            j = i
            while j > 0:
                jv = jint[j, _J_IV]
                M[iv, jv] -= lki * M[kv, jv]
                j = jint[j, _J_PARENT]
            i = jint[i, _J_PARENT]
    return True


@jit
def ltl_solve_into(jint, L, b, x):  # pragma: no cover - compiled
    """Solve ``L^T L x = b`` with a factor from :func:`ltl_into` (a kernel).

    Parameters
    ----------
    jint : ndarray of int64
        The model's ``jint``.
    L : ndarray, shape (nv, nv)
        The factor, in the lower triangle.
    b : ndarray, shape (nv,)
        Right-hand side.
    x : ndarray, shape (nv,)
        Output; may be the same array as ``b``.
    """
    nj = jint.shape[0]
    for k in range(b.shape[0]):
        x[k] = b[k]
    for k in range(nj - 1, 0, -1):  # L^T y = b, from the leaves
        kv = jint[k, _J_IV]
        y = x[kv] / L[kv, kv]
        x[kv] = y
        i = jint[k, _J_PARENT]
        while i > 0:
            x[jint[i, _J_IV]] -= L[kv, jint[i, _J_IV]] * y
            i = jint[i, _J_PARENT]
    for k in range(1, nj):  # L x = y, from the root
        kv = jint[k, _J_IV]
        s = x[kv]
        i = jint[k, _J_PARENT]
        while i > 0:
            s -= L[kv, jint[i, _J_IV]] * x[jint[i, _J_IV]]
            i = jint[i, _J_PARENT]
        x[kv] = s / L[kv, kv]


@jit
def aba_crba_into(jint, jreal, grav, armature, q, v, tau, a, ws):  # pragma: no cover
    """Forward dynamics by ``M(q) a = tau - nle(q, v)``: RNEA, CRBA and LTL (a kernel).

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays``.
    q, v, tau : ndarray, shape (nv,)
        Configuration, velocity, joint torques.
    a : ndarray, shape (nv,)
        Output: the acceleration, as ``pinocchio.aba``.
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten; afterwards ``ws[1:, WS_FIXED_COLS:]`` holds the
        :func:`ltl_into` factor of ``M(q)`` in its lower triangle.
    """
    n = a.shape[0]
    _rnea_core(jint, jreal, grav, armature, q, v, v, a, ws, True, False, True)
    L = ws[1:, WS_FIXED_COLS:]
    _crba_core(jint, jreal, armature, L, ws)
    for i in range(n):
        a[i] = tau[i] - a[i]
    ltl_into(jint, L)
    ltl_solve_into(jint, L, a, a)


@_inline
def _inertia6_to_parent(ws, i, par):  # pragma: no cover - compiled
    """IA_par += X^T Ia_i X, Ia_i = ws[i, _W_IA] (6x6), liMi = (R, p) of joint i."""
    ia = ws[i, _W_IA:_W_IA + 36]
    out = ws[par, _W_IA:_W_IA + 36]
    r = ws[i, _W_R:_W_R + 9]
    tmp = ws[i, _W_S:_W_S + 9]
    blk = ws[i, _W_S + 9:_W_S + 36]  # A', B', C' (rotated blocks), row-major 3x3 each
    for b in range(3):  # A (lin-lin), B (lin-ang), C (ang-ang)
        ro = 3 if b == 2 else 0  # first row and column of the block
        co = 0 if b == 0 else 3
        # tmp = R X_b
        for rr in range(3):
            for cc in range(3):
                tmp[3 * rr + cc] = (r[3 * rr] * ia[6 * ro + co + cc]
                                    + r[3 * rr + 1] * ia[6 * (ro + 1) + co + cc]
                                    + r[3 * rr + 2] * ia[6 * (ro + 2) + co + cc])
        # X_b' = tmp R^T
        for rr in range(3):
            for cc in range(3):
                blk[9 * b + 3 * rr + cc] = (tmp[3 * rr] * r[3 * cc]
                                            + tmp[3 * rr + 1] * r[3 * cc + 1]
                                            + tmp[3 * rr + 2] * r[3 * cc + 2])
    px = ws[i, _W_P]
    py = ws[i, _W_P + 1]
    pz = ws[i, _W_P + 2]
    # B'' = B' - A' P : row r of (A' P) = a_r x p
    for rr in range(3):
        a0 = blk[3 * rr]
        a1 = blk[3 * rr + 1]
        a2 = blk[3 * rr + 2]
        tmp[3 * rr] = blk[9 + 3 * rr] - (a1 * pz - a2 * py)
        tmp[3 * rr + 1] = blk[9 + 3 * rr + 1] - (a2 * px - a0 * pz)
        tmp[3 * rr + 2] = blk[9 + 3 * rr + 2] - (a0 * py - a1 * px)
    # C'' = C' + P B' + (P B')^T - P A' P = C' + P B'' + (P B')^T, as P B'' = P B' - P A' P
    for cc in range(3):
        # column cc of P B'' = p x B''[:, cc] ; column cc of P B' = p x B'[:, cc]
        b0 = tmp[cc]
        b1 = tmp[3 + cc]
        b2 = tmp[6 + cc]
        e0 = blk[9 + cc]
        e1 = blk[9 + 3 + cc]
        e2 = blk[9 + 6 + cc]
        # P B'' into scratch 36..45 (A' in blk[0:9] is still needed)
        ws[i, _W_S + 36 + cc] = py * b2 - pz * b1
        ws[i, _W_S + 39 + cc] = pz * b0 - px * b2
        ws[i, _W_S + 42 + cc] = px * b1 - py * b0
        # (P B')^T into C': row cc of (P B')^T is column cc of P B'
        q0 = py * e2 - pz * e1
        q1 = pz * e0 - px * e2
        q2 = px * e1 - py * e0
        blk[18 + 3 * cc] += q0
        blk[18 + 3 * cc + 1] += q1
        blk[18 + 3 * cc + 2] += q2
    for rr in range(3):
        for cc in range(3):
            out[6 * rr + cc] += blk[3 * rr + cc]
            out[6 * rr + cc + 3] += tmp[3 * rr + cc]
            out[6 * (rr + 3) + cc] += tmp[3 * cc + rr]
            out[6 * (rr + 3) + cc + 3] += blk[18 + 3 * rr + cc] + ws[i, _W_S + 36 + 3 * rr + cc]


@_inline
def _init_ia(jreal, ws, i):  # pragma: no cover - compiled
    """ws[i, _W_IA] = the body's spatial inertia [[m 1, -[h]x], [[h]x, Io]], 6x6."""
    m = jreal[i, _R_MASS]
    h0 = jreal[i, _R_H]
    h1 = jreal[i, _R_H + 1]
    h2 = jreal[i, _R_H + 2]
    ia = ws[i, _W_IA:_W_IA + 36]
    for r in range(3):
        for c in range(3):
            ia[6 * r + c] = m if r == c else 0.0
            ia[6 * (r + 3) + c + 3] = jreal[i, _R_IO + 3 * r + c]
    ia[3] = 0.0
    ia[4] = h2
    ia[5] = -h1
    ia[9] = -h2
    ia[10] = 0.0
    ia[11] = h0
    ia[15] = h1
    ia[16] = -h0
    ia[17] = 0.0
    for r in range(3):
        for c in range(3):
            ia[6 * (r + 3) + c] = ia[6 * c + r + 3]  # [h]x = (-[h]x)^T


@jit
def aba_articulated_into(jint, jreal, grav, armature, q, v, tau, a, ws):  # pragma: no cover
    """Forward dynamics by the articulated-body algorithm (a kernel; also ``aba_into``).

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays``.
    q, v, tau : ndarray, shape (nv,)
        Configuration, velocity, joint torques.
    a : ndarray, shape (nv,)
        Output: the acceleration, as ``pinocchio.aba``.
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten.
    """
    nj = jint.shape[0]
    _kinematics(jint, jreal, q, ws)
    # pass 1: velocities, bias accelerations c, IA = I, pA = v x* I v
    for i in range(1, nj):
        par = jint[i, _J_PARENT]
        if par == 0:
            for k in range(6):
                ws[i, _W_V + k] = 0.0
        else:
            _motion_to_child(ws, i, _W_V, ws[par, _W_V], ws[par, _W_V + 1],
                             ws[par, _W_V + 2], ws[par, _W_V + 3], ws[par, _W_V + 4],
                             ws[par, _W_V + 5])
        ax0 = jreal[i, _R_AXIS]
        ax1 = jreal[i, _R_AXIS + 1]
        ax2 = jreal[i, _R_AXIS + 2]
        qd = v[jint[i, _J_IV]]
        s0 = ax0 * qd
        s1 = ax1 * qd
        s2 = ax2 * qd
        l0 = ws[i, _W_V]
        l1 = ws[i, _W_V + 1]
        l2 = ws[i, _W_V + 2]
        w0 = ws[i, _W_V + 3]
        w1 = ws[i, _W_V + 4]
        w2 = ws[i, _W_V + 5]
        if jint[i, _J_KIND] == REVOLUTE:
            ws[i, _W_C] = l1 * s2 - l2 * s1
            ws[i, _W_C + 1] = l2 * s0 - l0 * s2
            ws[i, _W_C + 2] = l0 * s1 - l1 * s0
            ws[i, _W_C + 3] = w1 * s2 - w2 * s1
            ws[i, _W_C + 4] = w2 * s0 - w0 * s2
            ws[i, _W_C + 5] = w0 * s1 - w1 * s0
            w0 += s0
            w1 += s1
            w2 += s2
            ws[i, _W_V + 3] = w0
            ws[i, _W_V + 4] = w1
            ws[i, _W_V + 5] = w2
        else:
            ws[i, _W_C] = w1 * s2 - w2 * s1
            ws[i, _W_C + 1] = w2 * s0 - w0 * s2
            ws[i, _W_C + 2] = w0 * s1 - w1 * s0
            ws[i, _W_C + 3] = 0.0
            ws[i, _W_C + 4] = 0.0
            ws[i, _W_C + 5] = 0.0
            l0 += s0
            l1 += s1
            l2 += s2
            ws[i, _W_V] = l0
            ws[i, _W_V + 1] = l1
            ws[i, _W_V + 2] = l2
        m = jreal[i, _R_MASS]
        h0 = jreal[i, _R_H]
        h1 = jreal[i, _R_H + 1]
        h2 = jreal[i, _R_H + 2]
        _init_ia(jreal, ws, i)
        # pA = v x* (I v)
        g0 = m * l0 + w1 * h2 - w2 * h1
        g1 = m * l1 + w2 * h0 - w0 * h2
        g2 = m * l2 + w0 * h1 - w1 * h0
        k0 = (jreal[i, _R_IO] * w0 + jreal[i, _R_IO + 1] * w1 + jreal[i, _R_IO + 2] * w2
              + h1 * l2 - h2 * l1)
        k1 = (jreal[i, _R_IO + 3] * w0 + jreal[i, _R_IO + 4] * w1 + jreal[i, _R_IO + 5] * w2
              + h2 * l0 - h0 * l2)
        k2 = (jreal[i, _R_IO + 6] * w0 + jreal[i, _R_IO + 7] * w1 + jreal[i, _R_IO + 8] * w2
              + h0 * l1 - h1 * l0)
        ws[i, _W_PA] = w1 * g2 - w2 * g1
        ws[i, _W_PA + 1] = w2 * g0 - w0 * g2
        ws[i, _W_PA + 2] = w0 * g1 - w1 * g0
        ws[i, _W_PA + 3] = w1 * k2 - w2 * k1 + l1 * g2 - l2 * g1
        ws[i, _W_PA + 4] = w2 * k0 - w0 * k2 + l2 * g0 - l0 * g2
        ws[i, _W_PA + 5] = w0 * k1 - w1 * k0 + l0 * g1 - l1 * g0
    # pass 2: articulated inertias, from the leaves
    for i in range(nj - 1, 0, -1):
        par = jint[i, _J_PARENT]
        iv = jint[i, _J_IV]
        ia = ws[i, _W_IA:_W_IA + 36]
        off = 3 if jint[i, _J_KIND] == REVOLUTE else 0
        ax0 = jreal[i, _R_AXIS]
        ax1 = jreal[i, _R_AXIS + 1]
        ax2 = jreal[i, _R_AXIS + 2]
        for r in range(6):
            ws[i, _W_U + r] = (ia[6 * r + off] * ax0 + ia[6 * r + off + 1] * ax1
                               + ia[6 * r + off + 2] * ax2)
        d = (ax0 * ws[i, _W_U + off] + ax1 * ws[i, _W_U + off + 1]
             + ax2 * ws[i, _W_U + off + 2] + armature[iv])
        dinv = 1.0 / d
        ws[i, _W_DINV] = dinv
        u = tau[iv] - (ax0 * ws[i, _W_PA + off] + ax1 * ws[i, _W_PA + off + 1]
                       + ax2 * ws[i, _W_PA + off + 2])
        ws[i, _W_UU] = u
        if par == 0:
            continue
        # Ia = IA - U U^T / D (in place) ; pa = pA + Ia c + U u / D (into _W_F)
        for r in range(6):
            ur = ws[i, _W_U + r] * dinv
            for c in range(6):
                ia[6 * r + c] -= ur * ws[i, _W_U + c]
        for r in range(6):
            s = ws[i, _W_PA + r] + ws[i, _W_U + r] * (u * dinv)
            for c in range(6):
                s += ia[6 * r + c] * ws[i, _W_C + c]
            ws[i, _W_F + r] = s
        _force_to_parent(ws, i, _W_F, par, _W_PA)
        _inertia6_to_parent(ws, i, par)
    # pass 3: accelerations, from the root
    for i in range(1, nj):
        par = jint[i, _J_PARENT]
        iv = jint[i, _J_IV]
        if par == 0:
            _motion_to_child(ws, i, _W_A, -grav[0], -grav[1], -grav[2], -grav[3], -grav[4],
                             -grav[5])
        else:
            _motion_to_child(ws, i, _W_A, ws[par, _W_A], ws[par, _W_A + 1],
                             ws[par, _W_A + 2], ws[par, _W_A + 3], ws[par, _W_A + 4],
                             ws[par, _W_A + 5])
        s = ws[i, _W_UU]
        for k in range(6):
            ws[i, _W_A + k] += ws[i, _W_C + k]
            s -= ws[i, _W_U + k] * ws[i, _W_A + k]
        qdd = s * ws[i, _W_DINV]
        a[iv] = qdd
        off = _W_A + 3 if jint[i, _J_KIND] == REVOLUTE else _W_A
        ws[i, off] += jreal[i, _R_AXIS] * qdd
        ws[i, off + 1] += jreal[i, _R_AXIS + 1] * qdd
        ws[i, off + 2] += jreal[i, _R_AXIS + 2] * qdd


aba_into = aba_articulated_into
"""Forward dynamics kernel used by :func:`aba`: :func:`aba_articulated_into`, the faster of
the two variants for 4 to 9 joints (see ``benchmarks/bench_compiled_dynamics.py``)."""


@jit
def minverse_ltl_into(jint, jreal, grav, armature, q, Minv, ws):  # pragma: no cover
    """``M(q)^-1`` from the CRBA and its :func:`ltl_into` factor (a kernel).

    ``M^-1 = W W^T`` with ``W = L^-1``; also ``minverse_into``, the faster of the two
    variants (about twice :func:`minverse_articulated_into`'s speed, and as accurate on
    the robots and random trees of the tests: both agree with ``inv(M)`` to ~1e-15).

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays`` (``grav`` is not used).
    q : ndarray, shape (nv,)
        Configuration.
    Minv : ndarray, shape (nv, nv)
        Output: ``M(q)^-1``, as ``pinocchio.computeMinverse`` (armature included).
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten; afterwards ``ws[1:, WS_FIXED_COLS:]`` holds the
        :func:`ltl_into` factor of ``M(q)`` in its lower triangle.
    """
    n = Minv.shape[0]
    _kinematics(jint, jreal, q, ws)
    L = ws[1:, WS_FIXED_COLS:]
    _crba_core(jint, jreal, armature, L, ws)
    ltl_into(jint, L)
    # W = L^-1 (lower triangular) into Minv's lower triangle
    for j in range(n):
        Minv[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, n):
            s = 0.0
            for k in range(j, i):
                s -= L[i, k] * Minv[k, j]
            Minv[i, j] = s / L[i, i]
    # Minv[r, c] = sum_{k <= r} W[r, k] W[c, k] for r <= c, into the upper triangle: row r,
    # columns from the last to the diagonal, which overwrites W[r, r] once no longer needed
    for r in range(n):
        for c in range(n - 1, r - 1, -1):
            s = 0.0
            for k in range(r + 1):
                s += Minv[r, k] * Minv[c, k]
            Minv[r, c] = s
    for r in range(n):
        for c in range(r + 1, n):
            Minv[c, r] = Minv[r, c]


@jit
def minverse_articulated_into(jint, jreal, grav, armature, q, Minv, ws):  # pragma: no cover
    """``M(q)^-1``, full and symmetric, by the articulated-body algorithm (a kernel).

    By the articulated-body algorithm, as Pinocchio's ``computeMinverse``: the
    articulated inertias once, then for each column ``k`` the response to a unit torque
    at joint ``k`` (no velocity, no gravity), whose backward pass visits only the
    ancestors of ``k``. Never forms ``M``, so an ill-conditioned ``M`` (a light distal
    body) costs no accuracy.

    Parameters
    ----------
    jint, jreal, grav, armature : ndarray
        The model's arrays, ``CompiledModel.arrays`` (``grav`` is not used).
    q : ndarray, shape (nv,)
        Configuration.
    Minv : ndarray, shape (nv, nv)
        Output: ``M(q)^-1``, as ``pinocchio.computeMinverse`` (armature included).
    ws : ndarray, shape ``workspace_shape(njoints, nv)``
        Workspace, overwritten.
    """
    nj = jint.shape[0]
    _kinematics(jint, jreal, q, ws)
    for i in range(1, nj):
        _init_ia(jreal, ws, i)
    for i in range(nj - 1, 0, -1):
        par = jint[i, _J_PARENT]
        ia = ws[i, _W_IA:_W_IA + 36]
        off = 3 if jint[i, _J_KIND] == REVOLUTE else 0
        ax0 = jreal[i, _R_AXIS]
        ax1 = jreal[i, _R_AXIS + 1]
        ax2 = jreal[i, _R_AXIS + 2]
        for r in range(6):
            ws[i, _W_U + r] = (ia[6 * r + off] * ax0 + ia[6 * r + off + 1] * ax1
                               + ia[6 * r + off + 2] * ax2)
        dinv = 1.0 / (ax0 * ws[i, _W_U + off] + ax1 * ws[i, _W_U + off + 1]
                      + ax2 * ws[i, _W_U + off + 2] + armature[jint[i, _J_IV]])
        ws[i, _W_DINV] = dinv
        if par > 0:
            for r in range(6):
                ur = ws[i, _W_U + r] * dinv
                for c in range(6):
                    ia[6 * r + c] -= ur * ws[i, _W_U + c]
            _inertia6_to_parent(ws, i, par)
    for kj in range(1, nj):  # column of joint kj
        kv = jint[kj, _J_IV]
        for i in range(1, nj):  # u is zero off kj's ancestors: no torque, no bias force
            ws[i, _W_UU] = 0.0
            for r in range(6):
                ws[i, _W_PA + r] = 0.0
        # backward: the bias force of a unit torque at kj, along kj's ancestors only
        i = kj
        while i > 0:
            par = jint[i, _J_PARENT]
            off = _W_PA + 3 if jint[i, _J_KIND] == REVOLUTE else _W_PA
            u = (1.0 if i == kj else 0.0) - (jreal[i, _R_AXIS] * ws[i, off]
                                             + jreal[i, _R_AXIS + 1] * ws[i, off + 1]
                                             + jreal[i, _R_AXIS + 2] * ws[i, off + 2])
            ws[i, _W_UU] = u
            if par > 0:
                s = u * ws[i, _W_DINV]
                for r in range(6):
                    ws[i, _W_F + r] = ws[i, _W_PA + r] + ws[i, _W_U + r] * s
                _force_to_parent(ws, i, _W_F, par, _W_PA)
            i = par
        # forward: accelerations from rest without gravity
        for i in range(1, nj):
            par = jint[i, _J_PARENT]
            if par == 0:
                for r in range(6):
                    ws[i, _W_A + r] = 0.0
            else:
                _motion_to_child(ws, i, _W_A, ws[par, _W_A], ws[par, _W_A + 1],
                                 ws[par, _W_A + 2], ws[par, _W_A + 3], ws[par, _W_A + 4],
                                 ws[par, _W_A + 5])
            s = ws[i, _W_UU]
            for r in range(6):
                s -= ws[i, _W_U + r] * ws[i, _W_A + r]
            qdd = s * ws[i, _W_DINV]
            Minv[jint[i, _J_IV], kv] = qdd
            off = _W_A + 3 if jint[i, _J_KIND] == REVOLUTE else _W_A
            ws[i, off] += jreal[i, _R_AXIS] * qdd
            ws[i, off + 1] += jreal[i, _R_AXIS + 1] * qdd
            ws[i, off + 2] += jreal[i, _R_AXIS + 2] * qdd
    n = Minv.shape[0]
    for r in range(n):  # symmetric up to rounding: make it exactly so, as Pinocchio's
        for c in range(r + 1, n):
            Minv[c, r] = Minv[r, c]


minverse_into = minverse_ltl_into
"""``M(q)^-1`` kernel used by :func:`minverse`: :func:`minverse_ltl_into`, the faster of the
two variants (see ``benchmarks/bench_compiled_dynamics.py``)."""


# ---------------------------------------------------------------------------- wrappers
def _vec(cm: CompiledModel, x: np.ndarray, name: str) -> np.ndarray:
    arr = np.ascontiguousarray(x, dtype=float)
    if arr.shape != (cm.nv,):
        raise ShapeError(f"{name} must have shape ({cm.nv},), got {np.shape(x)}")
    return arr


def rnea(cm: CompiledModel, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Inverse dynamics, as ``pinocchio.rnea`` (gravity and ``armature * a`` included).

    Parameters
    ----------
    cm : CompiledModel
    q, v, a : array_like, shape (nv,)
        Configuration, velocity, acceleration.

    Returns
    -------
    ndarray, shape (nv,)
        Joint torques ``M(q) a + C(q, v) v + g(q)``.
    """
    out = np.empty(cm.nv)
    rnea_into(*cm.arrays, _vec(cm, q, "q"), _vec(cm, v, "v"), _vec(cm, a, "a"), out,
              cm.workspace())
    return out


def nonlinear_effects(cm: CompiledModel, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Nonlinear effects, as ``pinocchio.nonLinearEffects``.

    Parameters
    ----------
    cm : CompiledModel
    q, v : array_like, shape (nv,)
        Configuration and velocity.

    Returns
    -------
    ndarray, shape (nv,)
        ``C(q, v) v + g(q)``, the RNEA torque at zero acceleration.
    """
    out = np.empty(cm.nv)
    nonlinear_effects_into(*cm.arrays, _vec(cm, q, "q"), _vec(cm, v, "v"), out,
                           cm.workspace())
    return out


def gravity(cm: CompiledModel, q: np.ndarray) -> np.ndarray:
    """Generalised gravity, as ``pinocchio.computeGeneralizedGravity``.

    Parameters
    ----------
    cm : CompiledModel
    q : array_like, shape (nv,)
        Configuration.

    Returns
    -------
    ndarray, shape (nv,)
        ``g(q)``, the RNEA torque at zero velocity and acceleration.
    """
    out = np.empty(cm.nv)
    gravity_into(*cm.arrays, _vec(cm, q, "q"), out, cm.workspace())
    return out


def crba(cm: CompiledModel, q: np.ndarray) -> np.ndarray:
    """Joint-space inertia matrix, as ``pinocchio.crba`` but with both triangles filled.

    Parameters
    ----------
    cm : CompiledModel
    q : array_like, shape (nv,)
        Configuration.

    Returns
    -------
    ndarray, shape (nv, nv)
        ``M(q)``, symmetric, ``armature`` on the diagonal.
    """
    out = np.empty((cm.nv, cm.nv))
    crba_into(*cm.arrays, _vec(cm, q, "q"), out, cm.workspace())
    return out


def aba(cm: CompiledModel, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Forward dynamics, as ``pinocchio.aba``.

    Parameters
    ----------
    cm : CompiledModel
    q, v, tau : array_like, shape (nv,)
        Configuration, velocity, joint torques.

    Returns
    -------
    ndarray, shape (nv,)
        The acceleration ``M(q)^-1 (tau - C(q, v) v - g(q))``.
    """
    out = np.empty(cm.nv)
    aba_into(*cm.arrays, _vec(cm, q, "q"), _vec(cm, v, "v"), _vec(cm, tau, "tau"), out,
             cm.workspace())
    return out


def minverse(cm: CompiledModel, q: np.ndarray) -> np.ndarray:
    """Inverse of the joint-space inertia matrix, as ``pinocchio.computeMinverse``.

    Parameters
    ----------
    cm : CompiledModel
    q : array_like, shape (nv,)
        Configuration.

    Returns
    -------
    ndarray, shape (nv, nv)
        ``M(q)^-1``, symmetric (both triangles filled).
    """
    out = np.empty((cm.nv, cm.nv))
    minverse_into(*cm.arrays, _vec(cm, q, "q"), out, cm.workspace())
    return out
