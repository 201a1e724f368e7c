r"""Task-space sliding-mode laws: the paper's force law along a contact normal, and hybrid
force/motion control of a frame point on a plane, for any robot.

Notation (see :mod:`scara_pin.model.frames`): the contact point ``p(q)`` of a frame, the plane
``(p0, n)``, the penetration ``delta = n . (p0 - p)`` and its Jacobian
``J_delta = -n^T J_p``; the robot is pushed out of the surface by ``-J_delta^T f``.

**Force along the normal** (:class:`TaskSpaceForce`): eqs. (16)–(18) of the paper with
the joint position ``d`` replaced by ``delta``,

.. math::

    s = \mu \delta + \dot\delta + \gamma \int (f_c - f_d)\,dt, \qquad
    \ddot\delta_{ref} = -(\lambda s + \gamma (f_c - f_d) + \mu \dot\delta),
    \qquad f_c = k \max(0, \delta),

realised on the law's joints ``F`` with the inertia seen along the normal,
``m_n = (J_F M_FF^{-1} J_F^T)^{-1}`` (``J_F`` the columns of ``J_delta`` on ``F``):

.. math::

    a_F = M_{FF}^{-1} J_F^T m_n (\ddot\delta_{ref} - \dot J_\delta \dot q), \qquad
    \tau_F = [\mathrm{RNEA}(q, \dot q, a)]_F + J_F^T (f_c - \beta\,\xi).

On the SCARA with ``F = {d1}`` and the plane under the tool, ``delta = d1 - d0``,
``J_F = 1`` and ``m_n = M_44``: this *is* the joint law (18).

**Hybrid force/motion** (:class:`HybridForceMotion`): one task vector
``x = (delta, t1.(p - x_d), t2.(p - x_d), e_R)`` stacks the force-controlled normal, the
two tangential position errors and the selected orientation errors
(``e_R = S log3(R R_d^T)``), with Jacobian ``J = (J_delta; T J_p; S J_w)``.  Each block
asks for a task acceleration: the force law above on the normal, the sliding-mode
tracker of eq. (9) on the rest (``s = mu e + e_dot``,
``xddot_ref = xddot_d - mu e_dot - lam s``).  They are realised together by one joint acceleration
that gives the task exactly the acceleration asked (computed torque through a right
inverse of ``J``), with the switching scaled by the operational-space inertia (Khatib
1987) ``Lambda = (J M^-1 J^T)^-1`` of each block,

.. math::

    J^+ = J^T (J J^T)^{-1}, \qquad
    a = J^+ (\ddot x_{ref} + u - \dot J \dot q) + (I - J^+ J)\,a_0,

    \tau = \mathrm{RNEA}(q, \dot q, a) + J_\delta^T f_c, \qquad
    u = (-m_f^{-1} \beta_f \xi_f,\ -M_m^{-1} B \xi_m),

with each block's inertia ``m_f = ((Lambda^-1)_ff)^-1`` and ``M_m = ((Lambda^-1)_mm)^-1``.
The minimum-norm right inverse ``J^+`` (rather than the dynamically consistent
``M^-1 J^T Lambda``) leaves the joints the task does not move to the posture alone: with
the dynamically consistent one, the inertial coupling of the Panda's hand and fingers
held the fingers' world position and slid the finger joints out of their range.
The switching enters as an acceleration of its own block, so the closed loop in task
coordinates is ``s_b' = -lam s_b + M_b^-1 (p_b - B_b xi_b)`` block by block: the force
and motion blocks ask for accelerations of independent coordinates, their switchings do
not couple, and they cannot fight.  (Applying the switching as a task force ``J^T F``
instead couples them through ``Lambda^-1``: measured on the UR5 example, the implicit
force and motion switchings then lock into a period-2 oscillation, 7000 N m/s of torque
variation; decoupled, 2 N m/s.)  ``J_delta^T f_c`` cancels the contact force the law
expects; the null-space posture ``a_0 = -k_p (q - q_0) - k_d qdot`` (``q_0`` the first
sample's) acts in the null space of ``J`` only.  The implicit discretisation solves each
block's set-valued problem ``M_b s_b+ + T B_b xi_b = M_b (1 - T lam) s_b + T p_hat_b``
exactly, with the one-sample estimate ``p_hat_b``.

A Jacobian that loses rank (the arm stretched out, a wrist singularity) makes ``Lambda``
undefined: the laws refuse it at the sample it happens, naming the time, the frame and
the joint positions (:class:`TaskSingularityError`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from scara_pin.control import LawState
from scara_pin.errors import ModelError, ScaraPinError
from scara_pin.jit import inline_jit
from scara_pin.model import RobotModel
from scara_pin.model.frames import ContactPlane, frame_id, offset_vector

from .base import gains
from .sliding import DISCRETIZATIONS, start_clock

__all__ = [
    "FRAME_JACOBIANS",
    "ORIENTATIONS",
    "RANK_TOLERANCE",
    "PlaneContact",
    "TaskSingularityError",
    "check_options",
    "estimation_flag",
    "law_period",
    "normal_rows",
    "singular_error",
    "start_task_state",
]

#: Which rotations a hybrid law holds: all three, only the one about the plane's normal
#: (a SCARA, whose tool can only turn about the vertical), or none.
ORIENTATIONS = ("full", "normal", "none")

#: Loss of rank: the smallest eigenvalue of the task's inverse inertia ``J M^-1 J^T``
#: normalised by its diagonal (``D^-1/2 J M^-1 J^T D^-1/2``, free of units; 1 for
#: decoupled directions) below this value; for the force law alone, the part of the
#: normal's Jacobian its joints reach, ``|J_F| / |J_delta|``, below it.  At 1e-4 the
#: task needs torques ~100 times those of a well-conditioned pose; measured in the press
#: examples the value stays above 0.4 (UR5) and 0.04 (Panda), and a SCARA driven to full
#: stretch passes from 1e-2 to 5e-6 within one 1 ms sample.
RANK_TOLERANCE = 1e-4


FRAME_JACOBIANS = 18  # the Jacobians' offset in a frame array (scara_pin.engines.layout)


@inline_jit
def normal_rows(frame, p, v, Jd):  # pragma: no cover - compiled
    """Writes ``J_delta = -n^T J_p`` into ``Jd``; returns the penetration, its rate and
    ``n^T Jdot_p v``."""
    nv = v.shape[0]
    rate = 0.0
    for j in range(nv):
        f = FRAME_JACOBIANS + j
        x = -(p[3] * frame[f] + p[4] * frame[f + nv] + p[5] * frame[f + 2 * nv])
        Jd[j] = x
        rate += x * v[j]
    depth = 0.0
    nb = 0.0
    for i in range(3):
        depth += p[3 + i] * (p[i] - frame[i])
        nb += p[3 + i] * frame[12 + i]
    return depth, rate, nb


class TaskSingularityError(ScaraPinError, RuntimeError):
    """The task Jacobian of a task-space law lost rank during a run."""


def check_options(switching: str, discretization: str, allowed: Sequence[str]) -> None:
    """Refuse a switching or discretisation the task-space law does not have.

    Parameters
    ----------
    switching, discretization : str
    allowed : sequence of str
        The law's switchings.

    Raises
    ------
    ModelError
    """
    if switching not in allowed:
        raise ModelError(f"switching={switching!r}; expected one of {list(allowed)}")
    if discretization not in DISCRETIZATIONS:
        raise ModelError(
            f"discretization={discretization!r}; expected one of {list(DISCRETIZATIONS)}")


def estimation_flag(value: bool | None, implicit: bool) -> bool:
    """The one-sample estimate's switch: on when implicit unless said otherwise.

    Parameters
    ----------
    value : bool or None
        ``disturbance_estimation`` as given.
    implicit : bool

    Returns
    -------
    bool

    Raises
    ------
    ModelError
        The estimate asked of an explicit law.
    """
    if value is None:
        return implicit
    if value and not implicit:
        raise ModelError("disturbance_estimation needs discretization='implicit'")
    return bool(value)


def law_period(sample_time: float | None) -> float | None:
    """A law's own control period, checked (None: the run's).

    Parameters
    ----------
    sample_time : float or None

    Returns
    -------
    float or None

    Raises
    ------
    ModelError
        Not a finite period > 0.
    """
    if sample_time is None:
        return None
    if not (isinstance(sample_time, int | float) and math.isfinite(sample_time)
            and sample_time > 0):
        raise ModelError(f"sample_time={sample_time!r}; expected a period > 0, or None to "
                         "take the run's control period")
    return float(sample_time)


class PlaneContact:
    """The controller's model of a frame contact: frame, point, plane, stiffness.

    Parameters
    ----------
    model : RobotModel
    frame : str
        The frame whose point touches the plane.
    offset : array_like, shape (3,) or None
        The point in the frame.
    plane_point, normal : array_like, shape (3,)
    k : float
        The stiffness the controller assumes [N/m].
    """

    def __init__(self, model: RobotModel, frame: str, offset: Any, plane_point: Any,
                 normal: Any, k: float) -> None:
        self.frame = frame
        self.fid = frame_id(model.pin_model, frame, "force law frame")
        self.offset = offset_vector(offset)
        self.plane = ContactPlane(plane_point, normal)
        self.k = float(gains(k, 1, "k")[0])

    def force(self, depth: float) -> float:
        """``k max(0, delta)`` (eq. 16 along the normal).

        Parameters
        ----------
        depth : float
            The penetration ``delta``.

        Returns
        -------
        float
        """
        return 0.5 * self.k * (depth + abs(depth))

    def describe(self) -> dict[str, Any]:
        """The contact as the law's description has it.

        Returns
        -------
        dict
        """
        return {"frame": self.frame, "offset": self.offset.tolist(),
                "plane_point": self.plane.point.tolist(),
                "normal": self.plane.normal.tolist(), "k": self.k}


def start_task_state(state: LawState, law: Any) -> LawState:
    """A task-space law's run starts: the force integral not started (NaN) and, when
    implicit, no previous sample.

    Parameters
    ----------
    state : LawState
        The law's fresh state.
    law : TaskSpaceForce or HybridForceMotion

    Returns
    -------
    LawState
        ``state``.
    """
    state["integral"][()] = np.nan
    if law.discretization == "implicit":
        start_clock(state, law)
    return state


def singular_error(t: float, frame: str, q: np.ndarray, what: str) -> TaskSingularityError:
    """The error of a task Jacobian that lost rank, naming the time, frame and joints.

    Parameters
    ----------
    t : float
    frame : str
    q : numpy.ndarray
    what : str
        Which part of the task.

    Returns
    -------
    TaskSingularityError
    """
    return TaskSingularityError(
        f"the task Jacobian of frame '{frame}' lost rank at t={t:.6g} s ({what}) with "
        f"q={np.round(q, 4).tolist()}; keep the path away from the robot's singular "
        "configurations (stretched arm, aligned wrist axes)")
