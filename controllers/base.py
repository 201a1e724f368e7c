r"""What the joint-space laws share: joints, gains, their kernels run by both engines.

A :class:`JointLaw` controls some joints ``J`` of a robot.  Its numeric definition is one
kernel (:mod:`scara_pin.control`): each sample the kernel adds the acceleration ``a_ref``
it asks of its joints to ``a`` and the torque it adds to ``extra``; the engine's torque
is then

.. math::  \tau_J = [\mathrm{RNEA}(q, \dot q, a)]_J + \mathrm{extra}_J, \qquad
           \tau_{\bar J} = 0,

that is ``M a + C(q, q̇) q̇ + g(q)`` on ``J``.  A law alone and a
:class:`~scara_pin.controllers.Stack` of laws (one RNEA for all of them, so the inertial
coupling between the groups is compensated too) are run the same way: by the reference
engine (:class:`scara_pin.engines.reference.ReferenceController`, Pinocchio's
quantities) through :meth:`JointLaw.output`, and by the compiled one through
:meth:`JointLaw.lower`.  The position error of a tracking law is
:meth:`JointLaw.position_error`: joint positions, with the error of a continuous joint's
angle wrapped to (-pi, pi].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from scara_pin.control import Law, LawState, LoweredController, LoweredLaw
from scara_pin.engines.layout import flat_layout
from scara_pin.engines.reference import ReferenceController
from scara_pin.errors import ModelError
from scara_pin.model import RobotModel, positions_from_configuration, wrap_to_pi

__all__ = ["JointLaw", "gains", "selector"]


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

    def _follow(self, trajectory: Any) -> None:
        """Check and keep the desired trajectory of this law's joints.

        Raises
        ------
        ModelError
            Not a :class:`~scara_pin.controllers.Trajectory`, or not one value per joint.
        """
        from .trajectory import Trajectory

        if not isinstance(trajectory, Trajectory):
            raise ModelError(
                f"trajectory: expected a scara_pin.controllers.Trajectory, got {trajectory!r}")
        if trajectory.size != self.n:
            raise ModelError(
                f"trajectory has {trajectory.size} joints; expected {self.n} "
                f"(the tracked joints {list(self.joint_names)})")
        self.trajectory = trajectory
        self.tracked_joints = self.joint_names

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
        """Declared memory (zeros) as views of one flat array, ``state.flat``.

        The entries of :attr:`state_shapes` lie in ``state.flat`` in declared order
        (:func:`scara_pin.engines.layout.flat_layout`): the kernel's ``st``.

        Parameters
        ----------
        period : float

        Returns
        -------
        LawState
        """
        layout, size = flat_layout(self.state_shapes, f"{type(self).__name__} state")
        flat = np.zeros(size)
        state = LawState(period, {name: flat[off:off + math.prod(shape)]
                                  .reshape(shape) for name, (off, shape) in layout.items()})
        state.flat = flat
        state.runner = None  # the reference engine's controller, made at the first sample
        return state

    def joint_arrays(self) -> np.ndarray:
        """The kernels' joint description: velocity indices, configuration indices and
        continuous flags of the law's joints, concatenated (``3 n`` integers).

        Returns
        -------
        numpy.ndarray of int64
        """
        model = self.model
        iq = model.configuration_indices[self.joint_idx]
        cont = model.continuous_joints[self.joint_idx].astype(np.int64)
        return np.concatenate([self.joint_idx, iq, cont]).astype(np.int64)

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

    def output(self, t: float, q: np.ndarray, v: np.ndarray, state: LawState,
               log: dict) -> np.ndarray:
        """The torque at one sample: the law's kernel on the reference engine.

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
        runner = state.runner
        if runner is None or runner[1] is not log:
            lowered = self.lower()
            if isinstance(lowered, str):  # a law of this package always has its kernel
                raise ModelError(lowered)
            runner = state.runner = (ReferenceController(lowered, state.period,
                                                         (state.flat,), log), log)
        return runner[0](t, q, v)

    def lower_law(self) -> LoweredLaw:
        """This law's kernel, numbers and needs (:class:`~scara_pin.control.LoweredLaw`).

        Returns
        -------
        LoweredLaw
        """
        raise NotImplementedError(f"{type(self).__name__} does not implement lower_law()")

    def lower(self) -> LoweredController:
        """This law alone as a controller of both engines.

        Returns
        -------
        LoweredController
        """
        return LoweredController(self.model, (self.lower_law(),), dict(self.log_shapes),
                                 ({name: (0, int(math.prod(shape))) for name, shape in
                                   self.log_shapes.items()},))

    def write_log(self, log: dict, name: str, values: Any) -> None:
        """Write this law's joints' entries of a per-joint log channel.

        Parameters
        ----------
        log : dict of str to numpy.ndarray
        name : str
        values : array_like, shape (n,)
        """
        log[name][self.sel] = values
