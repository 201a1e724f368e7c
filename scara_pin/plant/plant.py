r"""The plant: a RobotModel plus what Pinocchio does not model.

Set-valued Coulomb friction (eq. 3 of the paper), optional viscous damping, unilateral
contacts and bounded disturbances w(t).  A contact is either a one-sided spring on a
joint (eq. 4, :class:`UnilateralSpring`) or a point of a robot frame against a plane
(:class:`FrameContact`), whose normal force ``f`` acts as the generalised force
``J_p(q)^T n f``.  One time step of length ``h`` is

.. math::

    M(q_k) v_{k+1} = M(q_k) v_k + h\,(\tau_k + w(t_k) - C(q_k, v_k) v_k - g(q_k)
                     + \tau_{c}(q_k, v_k) - D v_k) - h\,\alpha \circ \xi,
    \qquad \xi \in \mathrm{Sgn}(v_{k+1}),

    q_{k+1} = q_k \oplus h\, v_{k+1}  \quad(\texttt{pinocchio.integrate}),

solved exactly (:func:`scara_pin.solvers.setvalued.solve_sgn`): a joint whose net torque stays
within its Coulomb level ends the step with ``v == 0.0`` exactly.  The contact forces
``tau_c`` are explicit (evaluated at the start of the step).

Where the scenario gives no Coulomb level or viscous coefficient for a joint, the URDF's
``<dynamics friction="..." damping="...">`` of that joint is used (Pinocchio reads them
into ``model.friction`` and ``model.damping``); :attr:`Plant.friction_sources` says, per
joint, where each value came from.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from scara_pin.errors import ModelError, ScaraPinError, ShapeError, SolverError
from scara_pin.jit import current
from scara_pin.model import RobotModel, dynamics
from scara_pin.model.frames import frame_id, point_kinematics
from scara_pin.plant.contacts import (
    Contact,
    FrameContact,
    UnilateralSpring,
    frame_contact_force,
    spring_force,
)
from scara_pin.plant.signals import Signal
from scara_pin.solvers.setvalued import coulomb_step

__all__ = ["CoulombFriction", "Plant"]

JointValues = float | Sequence[float] | Mapping[str, float] | np.ndarray


# ---------------------------------------------------------------------- friction
@dataclass(frozen=True)
class CoulombFriction:
    """Coulomb friction ``alpha_i Sgn(v_i)`` per joint (eq. 3), plus optional viscous damping.

    A joint whose value is not given (None, or a mapping that does not name it) takes the
    URDF's ``<dynamics friction>`` (Coulomb) or ``<dynamics damping>`` (viscous), 0 when
    the URDF has none.

    Parameters
    ----------
    alpha : float, sequence or mapping, optional
        Coulomb levels [N m or N]: one for all joints, one per joint, or ``{joint: level}``
        for some joints.
    viscous : float, sequence or mapping, optional
        Viscous coefficients ``D`` [N m s/rad or N s/m]; the torque ``-D v`` is explicit.
    """

    alpha: JointValues | None = None
    viscous: JointValues | None = None


DisturbanceSpec = (
    None | Mapping[str, Signal | Callable[[float], float]] | Callable[[float], np.ndarray]
)


# ---------------------------------------------------------------------- plant
class Plant:
    """A robot with Coulomb friction, unilateral contacts and disturbances.

    Parameters
    ----------
    model : RobotModel
        The robot as it really is (the controller may believe another model).
    friction : CoulombFriction, optional
        Coulomb levels and viscous damping per joint; joints it does not give take the
        URDF's ``<dynamics friction damping>`` (None: the URDF's for every joint).
    contacts : sequence of UnilateralSpring or FrameContact, optional
        One-sided springs on joints and frame points against planes, in the column order
        of the contact forces.
    disturbance : mapping or callable, optional
        Either ``{joint: signal}`` with signals of time (e.g. :class:`Sinusoid`), or one
        callable ``w(t) -> array (nv,)``.

    Attributes
    ----------
    alpha, viscous : numpy.ndarray, shape (nv,)
        The Coulomb levels and viscous coefficients used.
    friction_sources : dict
        ``{"coulomb": {joint: source}, "viscous": {joint: source}}`` with source
        ``"given"`` (by ``friction``) or ``"urdf"`` (the URDF's ``<dynamics>``, 0 if the
        URDF has none).
    """

    def __init__(
        self,
        model: RobotModel,
        friction: CoulombFriction | None = None,
        contacts: Sequence[Contact] = (),
        disturbance: DisturbanceSpec = None,
    ) -> None:
        self.model = model
        self.friction = friction
        pm = model.pin_model
        self.alpha, alpha_src = _with_urdf_default(
            model, friction.alpha if friction else None, pm.friction, "friction alpha")
        self.viscous, visc_src = _with_urdf_default(
            model, friction.viscous if friction else None, pm.damping, "friction viscous")
        self.friction_sources = {"coulomb": alpha_src, "viscous": visc_src}
        self._has_coulomb = bool(np.any(self.alpha > 0.0))
        self._coulomb = self.alpha > 0.0
        self._has_viscous = bool(np.any(self.viscous > 0.0))
        self.contacts = tuple(contacts)
        # joint springs: (column, configuration index, velocity index, k, d0);
        # frame contacts: (column, frame id, offset, plane point, normal, k, damping)
        self._contact_idx = []
        self._frame_contacts = []
        for col, c in enumerate(self.contacts):
            if isinstance(c, FrameContact):
                fid = frame_id(pm, c.frame, "FrameContact frame")
                self._frame_contacts.append(
                    (col, fid, c.offset, c.plane_point, c.normal, c.k, c.damping))
                continue
            if not isinstance(c, UnilateralSpring):
                raise ModelError(
                    f"contacts[{col}]: expected a UnilateralSpring or FrameContact, got {c!r}")
            iv = int(model.joint_indices([c.joint])[0])
            if model.joint_kinds[c.joint] == "continuous":
                raise ModelError(
                    f"UnilateralSpring on '{c.joint}': the joint is continuous; expected a "
                    "prismatic or revolute joint (a spring acts on a joint position)"
                )
            jid = pm.getJointId(c.joint)
            self._contact_idx.append((col, int(pm.joints[jid].idx_q), iv, c.k, c.d0))
        self._springs_only = not self._frame_contacts
        self._disturbance_signals: tuple[tuple[int, Callable[[float], float]], ...] = ()
        self._disturbance_fn: Callable[[float], np.ndarray] | None = None
        if disturbance is None:
            pass
        elif isinstance(disturbance, Mapping):
            sigs = []
            for name, sig in disturbance.items():
                if not callable(sig):
                    raise ModelError(
                        f"disturbance for joint '{name}': expected a signal of time, got {sig!r}"
                    )
                sigs.append((model.joint_index(name), sig))
            self._disturbance_signals = tuple(sigs)
        elif callable(disturbance):
            self._disturbance_fn = disturbance
        else:
            raise ModelError(
                "disturbance: expected {joint: signal} or a callable w(t) -> array, got "
                f"{disturbance!r}"
            )
        self._coulomb_idx = tuple(int(i) for i in np.flatnonzero(self._coulomb))
        self._status = np.zeros(model.nv)  # partition of the last step (warm start)
        self._nv = model.nv
        self._pin = (model.pin_model, model.create_data())  # the plant's own workspace
        self._q_shape, self._v_shape = (model.nq,), (model.nv,)
        self._max_pivots = 10 * model.nv + 20

    # -------------------------------------------------------------- pieces
    @property
    def nq(self) -> int:
        """Configuration size."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Velocity size."""
        return self.model.nv

    @property
    def pin_data(self) -> pin.Data:
        """The plant's own Pinocchio workspace (no other consumer uses it)."""
        return self._pin[1]

    @property
    def disturbance_signals(self) -> tuple[tuple[int, Callable[[float], float]], ...]:
        """The disturbance as ``(velocity index, signal)`` pairs (empty for a callable)."""
        return self._disturbance_signals

    @property
    def disturbance_function(self) -> Callable[[float], np.ndarray] | None:
        """The disturbance given as one callable ``w(t)``, or None."""
        return self._disturbance_fn

    @property
    def n_contacts(self) -> int:
        """Number of unilateral springs."""
        return len(self.contacts)

    def contact_force(self, q: np.ndarray, v: np.ndarray | None = None) -> np.ndarray:
        """Normal force of each contact at the state ``(q, v)``, >= 0.

        Parameters
        ----------
        q : numpy.ndarray, shape (nq,)
        v : numpy.ndarray, shape (nv,), optional
            Needed by damped frame contacts only (None: no damping term).

        Returns
        -------
        numpy.ndarray, shape (n_contacts,)
        """
        if self._springs_only:
            ql = q.tolist()
            return np.array([current(spring_force)(k, d0, ql[iq]) for _, iq, _, k, d0 in
                             self._contact_idx])
        return self._contact_forces(q, v)[0]

    def _contact_forces(
        self, q: np.ndarray, v: np.ndarray | None
    ) -> tuple[np.ndarray, list[tuple[int, np.ndarray, float]]]:
        """Every contact's force, and ``(column, J_p^T n, f)`` of the frame contacts."""
        out = np.zeros(len(self.contacts))
        ql = q.tolist()
        for col, iq, _, k, d0 in self._contact_idx:
            out[col] = current(spring_force)(k, d0, ql[iq])
        pm, pd = self._pin
        frames = []
        for col, fid, offset, p0, n, k, c in self._frame_contacts:
            p, Jp, _ = point_kinematics(pm, pd, q, fid, offset)
            depth = float(n @ (p0 - p))
            if depth <= 0.0:
                continue
            Jn = n @ Jp  # d(n.p)/dq: the penetration rate is -Jn v
            if v is None:
                f = current(frame_contact_force)(k, 0.0, depth, 0.0)
            else:
                f = current(frame_contact_force)(k, c, depth, float(Jn @ v))
            out[col] = f
            frames.append((col, Jn, f))
        return out, frames

    def disturbance(self, t: float) -> np.ndarray:
        """The disturbance vector w(t).

        Parameters
        ----------
        t : float

        Returns
        -------
        numpy.ndarray, shape (nv,)
        """
        if self._disturbance_fn is not None:
            w = np.asarray(self._disturbance_fn(t), dtype=float)
            if w.shape != (self.nv,):
                raise ScaraPinError(
                    f"disturbance(t) returned shape {w.shape}; expected ({self.nv},)"
                )
            return w
        w = [0.0] * self._nv
        for i, sig in self._disturbance_signals:
            w[i] += sig(t)
        return np.array(w)

    def disturbance_bounds(self) -> np.ndarray:
        """Per-joint bound sup ``|w_i|`` where the signals declare one (inf if unknown).

        Returns
        -------
        numpy.ndarray, shape (nv,)
        """
        if self._disturbance_fn is not None:
            return np.full(self.nv, math.inf)
        out = np.zeros(self.nv)
        for i, sig in self._disturbance_signals:
            out[i] += getattr(sig, "bound", math.inf)
        return out

    def max_stable_step(self, q: np.ndarray) -> float:
        """Largest step the explicit parts of the scheme take accurately at ``q``.

        The contacts and the viscous damping are explicit.  A spring of stiffness ``k`` on
        a joint with inverse inertia ``(M^-1)_jj`` oscillates at
        ``omega = sqrt(k (M^-1)_jj)``; the step must keep ``h omega <= 0.5`` (the scheme is
        unstable beyond 2, and inaccurate well before).  A frame contact is the same
        spring along its normal, with the inverse inertia seen there,
        ``n^T J_p M^-1 J_p^T n`` at ``q``; its damping ``c`` needs
        ``h c n^T J_p M^-1 J_p^T n <= 0.5``, viscous damping ``h D_i (M^-1)_ii <= 0.5``.
        Coulomb friction is implicit and sets no limit.

        Parameters
        ----------
        q : numpy.ndarray, shape (nq,)

        Returns
        -------
        float
            ``inf`` when nothing limits the step.
        """
        if not self.contacts and not self._has_viscous:
            return math.inf
        pm, pd = self._pin
        q = np.asarray(q, dtype=float)
        Minv = dynamics.minverse(pm, pd, q)
        h = math.inf
        for _, _, iv, k, _ in self._contact_idx:
            omega = math.sqrt(k * Minv[iv, iv])
            h = min(h, 0.5 / omega)
        for _, fid, offset, _, n, k, c in self._frame_contacts:
            # the inverse of the inertia seen along the normal, n^T J_p M^-1 J_p^T n
            Jn = n @ point_kinematics(pm, pd, q, fid, offset)[1]
            inv_mass = float(Jn @ Minv @ Jn)
            if inv_mass > 0.0:
                h = min(h, 0.5 / math.sqrt(k * inv_mass))
                if c > 0.0:
                    h = min(h, 0.5 / (c * inv_mass))
        for i in np.flatnonzero(self.viscous > 0.0):
            h = min(h, 0.5 / (self.viscous[i] * Minv[i, i]))
        return h

    def reset(self) -> None:
        """Forget the solver's warm start (call before a new run)."""
        self._status[:] = 0.0

    # -------------------------------------------------------------- the step
    def step(
        self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Advance one step of length ``h`` (see the module docstring).

        Parameters
        ----------
        t : float
            Time at the start of the step.
        q, v : numpy.ndarray
            State at ``t``.
        tau : numpy.ndarray, shape (nv,)
            Control held over the step.
        h : float
            Step length.

        Returns
        -------
        q_next, v_next : numpy.ndarray
            State at ``t + h``.
        friction : numpy.ndarray, shape (nv,)
            Friction torque applied over the step (Coulomb as solved + viscous).
        contact : numpy.ndarray, shape (n_contacts,)
            Contact forces at ``(q, v)``.
        w : numpy.ndarray, shape (nv,)
            Disturbance applied.

        Raises
        ------
        ShapeError
            ``q``, ``v`` or ``tau`` is not a float vector of the model's size.
        """
        if not (type(q) is np.ndarray and q.shape == self._q_shape and type(v) is np.ndarray
                and v.shape == self._v_shape and type(tau) is np.ndarray
                and tau.shape == self._v_shape):
            q, v, tau = self._checked(q, v, tau)
        pm, pd = self._pin
        w = self.disturbance(t)
        ext = tau + w
        if self._springs_only:
            if self._contact_idx:
                contact = self.contact_force(q)
                for i, (_, _, iv, _, _) in enumerate(self._contact_idx):
                    ext[iv] -= contact[i]
            else:
                contact = _EMPTY
        else:
            contact, frames = self._contact_forces(q, v)
            for col, _, iv, _, _ in self._contact_idx:
                ext[iv] -= contact[col]
            for _, Jn, f in frames:
                ext += Jn * f  # J_p^T n f
        if self._has_viscous:
            visc = self.viscous * v
            ext -= visc
        else:
            visc = None
        if not self._has_coulomb:
            v_next = v + h * pin.aba(pm, pd, q, v, ext)
            fric = visc if visc is not None else np.zeros(self._nv)
        else:
            v_next, coulomb = self._friction_step(q, v, ext, h)
            fric = coulomb if visc is None else coulomb + visc
        q_next = pin.integrate(pm, q, v_next * h)
        return q_next, v_next, fric, contact, w

    def _checked(self, q: Any, v: Any, tau: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The step's vectors as float arrays of the right sizes, or a ShapeError naming one."""
        out = []
        for name, x, shape in (("q", q, self._q_shape), ("v", v, self._v_shape),
                               ("tau", tau, self._v_shape)):
            try:
                arr = np.asarray(x, dtype=float)
            except (TypeError, ValueError):
                raise ShapeError(f"Plant.step: {name} must be a vector of numbers, got "
                                 f"{x!r}") from None
            if arr.shape != shape:
                raise ShapeError(f"Plant.step: {name} must have shape {shape}, got {arr.shape}")
            out.append(arr)
        return out[0], out[1], out[2]

    def _friction_step(
        self, q: np.ndarray, v: np.ndarray, ext: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Velocity update with exact set-valued Coulomb friction."""
        pm, pd = self._pin
        # The strongly convex problem of the module docstring, solved exactly in velocity form:
        # v_next = u - W xi with u = v + h ABA(q, v, ext) the motion without friction and
        # W = h M^-1 diag(alpha) (Pinocchio's O(n) computeMinverse).  The partition of the
        # previous step is the warm start: usually the solve is a single pass.
        a = pin.aba(pm, pd, q, v, ext)
        Minv = dynamics.minverse(pm, pd, q)
        v_next = np.empty(self._nv)
        fric = np.empty(self._nv)
        if current(coulomb_step)(v, a, Minv, self.alpha, float(h), self._coulomb, self._status,
                            v_next, fric, self._max_pivots) < 0:
            raise SolverError(
                f"friction solver did not converge in {self._max_pivots} pivots at q={q}"
            )
        return v_next, fric


_EMPTY = np.zeros(0)


def _with_urdf_default(model: RobotModel, given: JointValues | None, urdf: np.ndarray,
                       what: str) -> tuple[np.ndarray, dict[str, str]]:
    """Per-joint values: the given ones, the URDF's ``<dynamics>`` value for the others.

    A number or a full vector gives every joint; a mapping the joints it names; None none.
    """
    names = model.joint_names
    if given is None:
        named: set[str] = set()
    elif isinstance(given, Mapping):
        named = set(given)
    else:
        named = set(names)
    values = model.joint_values(given, what)
    default = model.joint_values(np.asarray(urdf, dtype=float), f"URDF {what}")
    out = np.where([n in named for n in names], values, default)
    return out, {n: ("given" if n in named else "urdf") for n in names}
