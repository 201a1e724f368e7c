r"""What the joint-space laws share: joints, gains, the torque assembly by one RNEA.

A :class:`JointLaw` controls some joints ``J`` of a robot.  Each sample it says, through
:meth:`JointLaw.command`, the acceleration ``a_ref`` it asks of its joints and a torque
``extra`` it adds; the torque is then

.. math::  \tau_J = [\mathrm{RNEA}(q, \dot q, a)]_J + \mathrm{extra}, \qquad a_J = a_{ref},
           \ a_{\bar J} = 0,

that is ``M a + C(q, q̇) q̇ + g(q)`` on ``J`` and zero torque elsewhere.  The position
error of a tracking law is :meth:`JointLaw.position_error`: joint positions, with the
error of a continuous joint's angle wrapped to (-pi, pi].  :func:`joint_torque`
is that assembly, written once: a law alone and a :class:`~scara_pin.controllers.Stack`
of laws (one RNEA for all of them, so the inertial coupling between the groups is
compensated too) both use it.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from scara_pin import dynamics
from scara_pin.control import Law, LawState
from scara_pin.engine import LoweredController, LoweredLaw
from scara_pin.errors import ModelError
from scara_pin.model import RobotModel, positions_from_configuration, wrap_to_pi

__all__ = ["JointLaw", "gains", "joint_torque", "selector"]


def gains(value: Any, n: int, name: str, *, positive: bool = True) -> np.ndarray:
    """A gain vector of ``n`` values from a number or ``n`` numbers.

    Parameters
    ----------
    value : float or array_like
        One value for all joints, or one per joint.
    n : int
        Number of joints.
    name : str
        The gain's name, for messages.
    positive : bool, optional
        Refuse values <= 0 (default True).

    Returns
    -------
    numpy.ndarray, shape (n,)
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"gain {name}: expected a number or {n} numbers, got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ModelError(f"gain {name}: expected a number or {n} values, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or (positive and np.any(arr <= 0.0)):
        raise ModelError(f"gain {name}: expected finite values > 0, got {arr.tolist()}")
    return arr


def selector(idx: np.ndarray) -> slice | np.ndarray:
    """A slice when the indices are contiguous (much cheaper than fancy indexing).

    Parameters
    ----------
    idx : numpy.ndarray of int

    Returns
    -------
    slice or numpy.ndarray
    """
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


def joint_torque(
    pin_model: pin.Model,
    data: pin.Data,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    parts: Iterable[tuple[slice | np.ndarray, Any, Any]],
    nv: int,
) -> np.ndarray:
    """``tau_J = [RNEA(q, v, a)]_J + extra_J`` for each part ``(J, a_ref_J, extra_J)``.

    Parameters
    ----------
    pin_model : pinocchio.Model
    data : pinocchio.Data
        The caller's workspace.
    q, v : numpy.ndarray
    a : numpy.ndarray, shape (nv,)
        Acceleration buffer: the parts' ``a_ref`` are written into it; entries of other
        joints must be zero.
    parts : iterable of (selector, a_ref, extra)
        ``extra`` None adds nothing.
    nv : int

    Returns
    -------
    numpy.ndarray, shape (nv,)
        Zero on the joints of no part.
    """
    parts = tuple(parts)
    for sel, a_ref, _ in parts:
        a[sel] = a_ref
    rnea = dynamics.rnea(pin_model, data, q, v, a)
    tau = np.zeros(nv)
    for sel, _, extra in parts:
        tau[sel] = rnea[sel] if extra is None else rnea[sel] + extra
    return tau


class JointLaw(Law):
    """A law on some joints of a robot, assembled into a torque by one RNEA.

    Subclasses implement :meth:`command`; :meth:`output` adds the RNEA.  Per-joint log
    channels have shape ``(nv,)`` and a law writes only its own joints' entries
    (:meth:`write_log`), so several laws of a :class:`~scara_pin.controllers.Stack` share
    them.

    Parameters
    ----------
    model : RobotModel
        The controller's model of the robot.
    joints : sequence of str or None
        Controlled joints (None: all).

    Attributes
    ----------
    model : RobotModel
    joint_idx : numpy.ndarray of int
        Velocity indices of the controlled joints.
    joint_names : tuple of str
    n : int
        Number of controlled joints.
    nv : int
        Size of the torque vector.
    tracked_joints : tuple of str
        Joints whose desired position (``q_des``) is a tracking objective of the law (for
        the metrics; empty for a force law).
    switching_gains : dict of str to float
        Switching gain per joint (``beta``) of a sliding-mode law (for the metrics).
    force_objective : tuple of (str, float) or None
        ``(contact, f_desired)`` of a force law: the contact it regulates (a joint
        spring's joint or a frame contact's frame) and its desired force.
    path_plane : ContactPlane or None
        The plane of a law that tracks a path in it (its logs ``x`` and ``x_des``), for
        the path metrics.
    """

    tracked_joints: tuple[str, ...] = ()
    switching_gains: dict[str, float] = {}  # noqa: RUF012 - read-only default
    force_objective: tuple[str, float] | None = None
    path_plane: Any = None

    def __init__(self, model: RobotModel, joints: Sequence[str] | None) -> None:
        if not isinstance(model, RobotModel):
            raise ModelError(f"model: expected a scara_pin.RobotModel, got {model!r}")
        self.model = model
        self.joint_idx = model.joint_indices(joints)
        if self.joint_idx.size == 0:
            raise ModelError(f"{type(self).__name__}: joints is empty; expected at least one "
                             f"of {list(model.joint_names)} (or None for all)")
        self.joint_names = tuple(model.joint_names[i] for i in self.joint_idx)
        self.n = len(self.joint_idx)
        self.nq = model.nq
        self.nv = model.nv
        self.sel = selector(self.joint_idx)
        # the joints' positions are q[sel] unless the robot has a continuous joint (its
        # angle is stored as cos, sin); decided once here
        if model.has_continuous:
            self._first_q = model.configuration_indices[self.joint_idx]
            self._continuous = model.continuous_joints[self.joint_idx]
        else:
            self._first_q = self._continuous = None

    def initial_state(self, period: float) -> LawState:
        """Declared memory (zeros) plus this run's Pinocchio workspace ``state.data``.

        Parameters
        ----------
        period : float

        Returns
        -------
        LawState
        """
        state = super().initial_state(period)
        state.data = self.model.create_data()
        state.a = np.zeros(self.nv)
        return state

    def position_error(self, q: np.ndarray, q_desired: np.ndarray) -> np.ndarray:
        """``e = q_J - q_d``: this law's joints' positions minus their desired positions.

        Without continuous joints this is ``q[J] - q_d``.  A continuous joint's position is
        its angle ``atan2(sin, cos)`` and its error is wrapped to (-pi, pi], so that a
        desired angle that winds past pi is tracked the short way round.

        Parameters
        ----------
        q : numpy.ndarray, shape (nq,)
            Configuration.
        q_desired : numpy.ndarray, shape (n,)
            Desired positions of the law's joints.

        Returns
        -------
        numpy.ndarray, shape (n,)
        """
        if self._first_q is None:
            return q[self.sel] - q_desired
        cont = self._continuous
        e = positions_from_configuration(q, self._first_q, cont) - q_desired
        if cont.any():
            e[cont] = wrap_to_pi(e[cont])
        return e

    def command(
        self, t: float, q: np.ndarray, v: np.ndarray, state: LawState, log: dict
    ) -> tuple[Any, Any]:
        """The law without its RNEA: the acceleration it asks for and the added torque.

        Parameters
        ----------
        t : float
        q, v : numpy.ndarray
        state : LawState
            This run's memory of the law.
        log : dict of str to numpy.ndarray
            The sample's log rows.

        Returns
        -------
        a_ref : numpy.ndarray or float
            Desired acceleration of this law's joints.
        extra : numpy.ndarray, float or None
            Torque added on its joints (feed-forward minus switching), None for none.
        """
        raise NotImplementedError

    def output(self, t: float, q: np.ndarray, v: np.ndarray, state: LawState,
               log: dict) -> np.ndarray:
        """The torque: :meth:`command` assembled by :func:`joint_torque`.

        Parameters
        ----------
        t : float
        q, v : numpy.ndarray
        state : LawState
        log : dict of str to numpy.ndarray

        Returns
        -------
        numpy.ndarray, shape (nv,)
        """
        a_ref, extra = self.command(t, q, v, state, log)
        return joint_torque(self.model.pin_model, state.data, q, v, state.a,
                            ((self.sel, a_ref, extra),), self.nv)

    def lower_law(self) -> LoweredLaw | str:
        """This law as arrays for the compiled engine (:mod:`scara_pin.engine`), or why not.

        Returns
        -------
        LoweredLaw or str
        """
        return f"the law {type(self).__name__} is not compiled"

    def lower(self) -> LoweredController | str:
        """This law alone as a controller of the compiled engine, or why it cannot be.

        Returns
        -------
        LoweredController or str
        """
        if self.model.has_continuous:
            return "the controller's robot has a continuous joint"
        law = self.lower_law()
        return law if isinstance(law, str) else LoweredController(self.model, (law,))

    def write_log(self, log: dict, name: str, values: Any) -> None:
        """Write this law's joints' entries of a per-joint log channel.

        Parameters
        ----------
        log : dict of str to numpy.ndarray
        name : str
        values : array_like, shape (n,)
        """
        log[name][self.sel] = values
