r"""Super-twisting (second-order sliding mode) tracking and force laws, explicit or implicit.

The laws of this module keep the computed-torque structure of the paper's laws and
replace their first-order switching by the super-twisting algorithm (Levant 1993).  On the
controlled joints J, with a sliding variable ``s`` whose derivative is

.. math::  \dot s = u + \varphi, \qquad
           \tau_J = [\mathrm{RNEA}(q, \dot q, a_{ref})]_J + f_{ff} + W_J u,

``a_ref`` the acceleration that makes ``ds/dt`` vanish on the model (the tracker:
``qdd_d - mu edot``), ``W_J = ((M^-1)_JJ)^-1`` the inertia the joints see inside the
whole controller (:func:`~scara_pin.controllers.sliding.seen_inertia_kernel`: ``M_JJ``
on joints decoupled from the others) and ``phi = W_J^-1 p`` the unknown friction,
disturbance and model error in the units of ``ds/dt``, the input ``u`` is, per component,

.. math::  u = -\lambda_1 |s|^{1/2}\,\mathrm{sgn}(s) + \nu, \qquad
           \dot\nu = -\lambda_2\,\mathrm{sgn}(s).

``u`` is continuous: the discontinuity is integrated (``nu``).  With ``|d phi/dt| <= L``
the sliding set ``s = ds/dt = 0`` is reached in finite time when the gains satisfy the
conditions of :mod:`scara_pin.controllers.conditions`, and sampled at period ``T`` the
accuracy is ``|s| = O(T^2)`` (Levant 1993), against ``O(T)`` for first order.

**Explicit** (as written, sampled): ``u_k = -lambda1 |s_k|^(1/2) sgn(s_k) + nu_k``,
``nu_{k+1} = nu_k - T lambda2 sgn(s_k)``.

**Implicit** (Brogliato, Polyakov & Efimov, IEEE TAC 2020): the sign and the root are
taken at the sliding variable predicted at the next sample.  Over one period, with the
input held, ``s_{k+1} = s_k + T (u_k + phi_k)``; the law predicts with the estimate
``phi_hat`` of ``phi`` and asks

.. math::  \tilde s = s_k + T (u_k + \hat\varphi_k), \quad
           u_k = -\lambda_1 |\tilde s|^{1/2} \xi + \nu_{k+1}, \quad
           \nu_{k+1} = \nu_k - T \lambda_2 \xi, \quad \xi \in \mathrm{Sgn}(\tilde s),

(``Sgn`` the set-valued sign, ``[-1, 1]`` at 0; ``|s|^(1/2) xi`` is 0 at ``s = 0``).
Eliminating ``u_k`` and ``nu_{k+1}``, with the known number
``z = s_k + T (nu_k + phi_hat_k)``, the inclusion is one scalar generalized equation per
component,

.. math::  \tilde s + T \lambda_1 |\tilde s|^{1/2} \xi + T^2 \lambda_2 \xi = z,
           \qquad \xi \in \mathrm{Sgn}(\tilde s),

whose left-hand side is a strictly increasing set-valued map of ``s~``: it has one
solution, in closed form.

* *Deadbeat* (the perturbation absorbed): ``s~ = 0`` needs ``T^2 lambda2 xi = z`` with
  ``|xi| <= 1``, i.e. ``|z| <= T^2 lambda2``; then ``xi = z / (T^2 lambda2)``.
* *Otherwise* ``s~ != 0`` has the sign of ``z`` (the map is odd and increasing), so
  ``xi = sgn(z)``; with ``y = |s~|^(1/2) > 0`` the equation reads
  ``y^2 + T lambda1 y + T^2 lambda2 = |z|``, the quadratic
  ``y^2 + T lambda1 y - (|z| - T^2 lambda2) = 0`` whose one positive root is
  ``y = 2 c / (T lambda1 + sqrt(T^2 lambda1^2 + 4 c))``, ``c = |z| - T^2 lambda2 > 0``
  (the cancellation-free form of ``(-T lambda1 + sqrt(...)) / 2``), and
  ``s~ = sgn(z) y^2``.

Then ``nu_{k+1} = nu_k - T lambda2 xi`` and ``u_k = -lambda1 y xi + nu_{k+1}``.  The
estimate (on by default, the project's best practice; Acary, Brogliato & Orlov 2012) is
the last sample's residual ``phi_hat_k = (s_k - s_{k-1}) / T - u_{k-1}``; without it
(``disturbance_estimation=False``) ``phi_hat = 0``, the published scheme as it stands.
In the deadbeat case the law gives ``s_{k+1} = T (phi_k - phi_hat_k) = O(T^2)`` for a
Lipschitz ``phi``.  The implicit law never chatters numerically, whatever the gains and
the period.

The previous sample, ``nu`` and the estimate are the laws' declared state; the logs
``s_pred`` (``s~``), ``xi``, ``nu`` (``nu_{k+1}``) and ``p_hat`` (``phi_hat``) let one
check the inclusion at every sample (tests/test_super_twisting.py does).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from scara_pin.control import LawState, LoweredLaw
from scara_pin.engines.registry import law_kernel
from scara_pin.errors import ModelError
from scara_pin.jit import inline_jit
from scara_pin.model import RobotModel

from .base import JointLaw, gains
from .force import ForceAxis
from .sliding import (
    integral_sliding_kernel,
    joint_error_kernel,
    sample_clock_kernel,
    seen_inertia_block_kernel,
    start_clock,
)
from .trajectory import Trajectory

__all__ = [
    "ST_DISCRETIZATIONS",
    "SuperTwistingForce",
    "SuperTwistingLaw",
    "SuperTwistingTracker",
    "super_twisting_force_kernel",
    "super_twisting_implicit_1d",
    "super_twisting_kernel",
    "super_twisting_step_kernel",
]

#: The super-twisting laws' discretisations (codes 0, 1 in the kernels).
ST_DISCRETIZATIONS = ("explicit", "implicit")
ST_EXPLICIT, ST_IMPLICIT = 0, 1


@inline_jit
def super_twisting_implicit_1d(z, T, l1, l2):  # pragma: no cover - compiled
    """The implicit super-twisting inclusion of one component, solved in closed form.

    Returns ``(s~, xi, y)`` with ``s~ + T l1 |s~|^(1/2) xi + T^2 l2 xi = z``,
    ``xi in Sgn(s~)`` and ``y = |s~|^(1/2)`` (module docstring: the deadbeat case when
    ``|z| <= T^2 l2``, else the positive root of the quadratic).
    """
    d = T * T * l2
    az = abs(z)
    if az <= d:
        return 0.0, z / d, 0.0
    c = az - d
    b = T * l1
    y = 2.0 * c / (b + math.sqrt(b * b + 4.0 * c))
    sg = 1.0 if z > 0.0 else -1.0
    return sg * y * y, sg, y


@inline_jit
def super_twisting_step_kernel(s, st, so, first, l1, l2, T, mode, estimate, has_prev, u,
                               xi, spred, phat_out):  # pragma: no cover - compiled
    """One sample of the super-twisting algorithm on ``n`` components (module docstring).

    ``s`` (n,) the sliding variable; state entries ``s_prev, u_prev, nu, p_hat`` (each n)
    at ``st[so[first + 0..3]]``; ``mode`` :data:`ST_EXPLICIT` or :data:`ST_IMPLICIT`;
    ``estimate``: update ``p_hat`` from the last sample (when ``has_prev``).  Writes the
    input ``u`` (units of ``ds/dt``), ``xi``, the predicted ``s~`` (explicit: ``s``) and
    the estimate used into ``u, xi, spred, phat_out``; the caller scales ``u`` by the
    seen inertia.
    """
    n = s.shape[0]
    s_prev = st[so[first]:so[first] + n]
    u_prev = st[so[first + 1]:so[first + 1] + n]
    nu = st[so[first + 2]:so[first + 2] + n]
    p_hat = st[so[first + 3]:so[first + 3] + n]
    for i in range(n):
        if estimate and has_prev == 1:
            p_hat[i] = (s[i] - s_prev[i]) / T - u_prev[i]
        if mode == ST_IMPLICIT:
            z = s[i] + T * (nu[i] + p_hat[i])
            sp, x, y = super_twisting_implicit_1d(z, T, l1[i], l2[i])
            nu[i] = nu[i] - T * l2[i] * x
            u[i] = -l1[i] * y * x + nu[i]
            spred[i] = sp
        else:
            x = 1.0 if s[i] > 0.0 else (-1.0 if s[i] < 0.0 else 0.0)
            u[i] = -l1[i] * math.sqrt(abs(s[i])) * x + nu[i]
            nu[i] = nu[i] - T * l2[i] * x
            spred[i] = s[i]
        xi[i] = x
        phat_out[i] = p_hat[i]
        s_prev[i] = s[i]
        u_prev[i] = u[i]
    return 0


@law_kernel
@inline_jit
def super_twisting_kernel(t, T, q, v, M, Minv, ref, frame, p, ip, st, so, log, lo, work, a,
                          extra):  # pragma: no cover - compiled
    """The super-twisting tracker: the kernel of :class:`SuperTwistingTracker`.

    ``ip = [n, mode, estimate, joints (n), configuration indices (n), continuous (n)]``,
    ``p = [mu (n), lambda1 (n), lambda2 (n)]``; state ``t_last, s_prev, u_prev, nu,
    p_hat``; logs ``q_des, s, xi, nu, s_pred, p_hat``.
    """
    n = ip[0]
    nv = v.shape[0]
    J = ip[3:3 + n]
    s = work[0, :n]
    for i in range(n):
        j = J[i]
        mu = p[i]
        de = v[j] - ref[1, i]
        s[i] = mu * joint_error_kernel(q, ip[3 + n + i], ip[3 + 2 * n + i] == 1, ref[0, i]) + de
        a[j] += ref[2, i] - mu * de
        log[lo[0] + j] = ref[0, i]
    has_prev = sample_clock_kernel(st, so[0], t, T)
    if has_prev < 0:
        return has_prev
    W = work[8 + nv:8 + nv + n, :n]
    seen_inertia_block_kernel(M, J, W, work[7])
    u, xi, spred, ph = work[1, :n], work[2, :n], work[3, :n], work[4, :n]
    super_twisting_step_kernel(s, st, so, 1, p[n:2 * n], p[2 * n:3 * n], T, ip[1],
                               ip[2] == 1, has_prev, u, xi, spred, ph)
    for i in range(n):
        j = J[i]
        acc = 0.0
        for k in range(n):
            acc += W[i, k] * u[k]
        extra[j] += acc
        log[lo[1] + j] = s[i]
        log[lo[2] + j] = xi[i]
        log[lo[3] + j] = st[so[3] + i]
        log[lo[4] + j] = spred[i]
        log[lo[5] + j] = ph[i]
    return 0


@law_kernel
@inline_jit
def super_twisting_force_kernel(t, T, q, v, M, Minv, ref, frame, p, ip, st, so, log, lo,
                                work, a, extra):  # pragma: no cover - compiled
    """The super-twisting force law: the kernel of :class:`SuperTwistingForce`.

    ``ip = [mode, estimate, velocity index, configuration index]``,
    ``p = [mu, lambda1, lambda2, gamma, k, d0, f_desired, s0 (NaN: none), d_desired]``;
    state ``integral, t_prev, ftilde_prev, t_last, s_prev, u_prev, nu, p_hat``; logs
    ``q_des, s, xi, nu, s_pred, p_hat, f_des``.
    """
    iv = ip[2]
    nv = v.shape[0]
    mu, gamma = p[0], p[3]
    k, d0, fd = p[4], p[5], p[6]
    d = q[ip[3]]
    dd = v[iv]
    fc = 0.5 * k * (d - d0 + abs(d - d0))  # eq. (16), the controller's model
    ftilde = fc - fd
    s = work[0, :1]
    s[0] = integral_sliding_kernel(st, so, 0, t, d, dd, ftilde, mu, gamma, p[7])
    has_prev = sample_clock_kernel(st, so[3], t, T)
    if has_prev < 0:
        return has_prev
    W = work[8 + nv:9 + nv, :1]
    seen_inertia_block_kernel(M, ip[2:3], W, work[7])
    u, xi, spred, ph = work[1, :1], work[2, :1], work[3, :1], work[4, :1]
    super_twisting_step_kernel(s, st, so, 4, p[1:2], p[2:3], T, ip[0], ip[1] == 1,
                               has_prev, u, xi, spred, ph)
    a[iv] += -(gamma * ftilde + mu * dd)
    extra[iv] += W[0, 0] * u[0] + fc
    log[lo[0] + iv] = p[8]
    log[lo[1] + iv] = s[0]
    log[lo[2] + iv] = xi[0]
    log[lo[3] + iv] = st[so[6]]
    log[lo[4] + iv] = spred[0]
    log[lo[5] + iv] = ph[0]
    log[lo[6]] = fd
    return 0


class SuperTwistingLaw(JointLaw):
    """What the super-twisting laws share: gains, discretisation, state, logs, period.

    Parameters
    ----------
    model : RobotModel
        The controller's model.
    joints : sequence of str or None
        Controlled joints.
    lambda1, lambda2 : float or array_like
        Positive gains of ``u = -lambda1 |s|^(1/2) sgn(s) + nu``, ``nu' = -lambda2 sgn(s)``,
        in the units of ``ds/dt`` (``lambda1``: [s]^(1/2) / s, ``lambda2``: [s] / s^2).
    discretization : {"explicit", "implicit"}
        Sampled as written, or implicit (module docstring).
    sample_time : float or None
        The control period the law is built for; None: the run's.
    disturbance_estimation : bool or None
        The implicit law's one-sample estimate of the perturbation; None: on when
        implicit, refused when explicit.
    """

    def __init__(
        self,
        model: RobotModel,
        joints: Sequence[str] | None,
        *,
        lambda1: Any,
        lambda2: Any,
        discretization: str,
        sample_time: float | None,
        disturbance_estimation: bool | None,
    ) -> None:
        super().__init__(model, joints)
        n = self.n
        self.lambda1 = gains(lambda1, n, "lambda1")
        self.lambda2 = gains(lambda2, n, "lambda2")
        if discretization not in ST_DISCRETIZATIONS:
            raise ModelError(f"discretization={discretization!r}; expected one of "
                             f"{list(ST_DISCRETIZATIONS)}")
        if sample_time is not None and not (
            isinstance(sample_time, int | float) and math.isfinite(sample_time)
            and sample_time > 0
        ):
            raise ModelError(f"sample_time={sample_time!r}; expected a period > 0, or None "
                             "to take the run's control period")
        implicit = discretization == "implicit"
        if disturbance_estimation is None:
            disturbance_estimation = implicit
        elif disturbance_estimation and not implicit:
            raise ModelError("disturbance_estimation needs discretization='implicit'")
        self.discretization = discretization
        self.period = None if sample_time is None else float(sample_time)
        self.needs_period = True  # nu integrates over the period, explicit or implicit
        self.disturbance_estimation = bool(disturbance_estimation)
        nv = self.nv
        self.log_shapes = {"q_des": (nv,), "s": (nv,), "xi": (nv,), "nu": (nv,),
                           "s_pred": (nv,), "p_hat": (nv,)}
        self.state_shapes = self.twisting_shapes

    @property
    def sample_time(self) -> float | None:
        """The control period the law was built for (None: the run's)."""
        return self.period

    @property
    def twisting_shapes(self) -> dict[str, tuple[int, ...]]:
        """The algorithm's memory: the sample clock, the last sample, ``nu``, the estimate."""
        n = self.n
        return {"t_last": (), "s_prev": (n,), "u_prev": (n,), "nu": (n,), "p_hat": (n,)}

    @property
    def mode(self) -> int:
        """The discretisation as the kernels' code."""
        return ST_IMPLICIT if self.discretization == "implicit" else ST_EXPLICIT

    def initial_state(self, period: float) -> LawState:
        """Fresh memory: no previous sample (``t_last`` NaN), ``nu = 0``, zero estimate.

        Parameters
        ----------
        period : float
            The run's control period.

        Returns
        -------
        LawState
        """
        state = super().initial_state(period)
        start_clock(state, self)
        return state

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description of the law and its gains.

        Returns
        -------
        dict
        """
        return {"law": type(self).__name__, "joints": list(self.joint_names),
                "lambda1": self.lambda1.tolist(), "lambda2": self.lambda2.tolist(),
                "discretization": self.discretization, "sample_time": self.period,
                "disturbance_estimation": self.disturbance_estimation}


class SuperTwistingTracker(SuperTwistingLaw):
    r"""Super-twisting trajectory tracking on any joints of any robot.

    ``s = mu e + edot`` (eq. 8 of the paper) per tracked joint, ``e = q - q_d`` (a
    continuous joint's error wrapped, as the first-order tracker's), and

    .. math::  \tau_J = C(q,\dot q)\dot q + g(q) + M(q)(\ddot q_d - \mu \dot e)
               + W_J u,

    computed as one RNEA plus the super-twisting input ``u`` (module docstring) scaled
    by the inertia the joints see, so that ``ds/dt = u + phi`` per joint.

    Parameters
    ----------
    model : RobotModel
        The controller's model of the robot (may differ from the plant's).
    trajectory : Trajectory
        Desired positions of the tracked joints (size = number of joints).
    joints : sequence of str, optional
        Tracked joints (default: all).
    mu, lambda1, lambda2 : float or array_like
        Positive gains, one per tracked joint.
    discretization : {"explicit", "implicit"}, optional
        Implicit (default: chattering-free, Brogliato, Polyakov & Efimov 2020) or as
        written, sampled.
    sample_time : float, optional
        The control period the law is built for (default: the run's).
    disturbance_estimation : bool, optional
        The implicit law's one-sample perturbation estimate (default: on when implicit).
    """

    def __init__(
        self,
        model: RobotModel,
        trajectory: Trajectory,
        *,
        joints: Sequence[str] | None = None,
        mu: Any,
        lambda1: Any,
        lambda2: Any,
        discretization: str = "implicit",
        sample_time: float | None = None,
        disturbance_estimation: bool | None = None,
    ) -> None:
        super().__init__(model, joints, lambda1=lambda1, lambda2=lambda2,
                         discretization=discretization, sample_time=sample_time,
                         disturbance_estimation=disturbance_estimation)
        self.mu = gains(mu, self.n, "mu")
        self._follow(trajectory)

    def sliding_variable(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``s = mu e + edot`` at a state.

        Parameters
        ----------
        t : float
        q, v : numpy.ndarray

        Returns
        -------
        numpy.ndarray, shape (n_joints,)
        """
        qd, vd, _ = self.trajectory(t)
        return self.mu * self.position_error(q, qd) + (v[self.sel] - vd)

    def lower_law(self) -> LoweredLaw:
        """The tracker's kernel (:func:`super_twisting_kernel`) and numbers.

        Returns
        -------
        LoweredLaw
        """
        ip = np.concatenate([[self.n, self.mode, int(self.disturbance_estimation)],
                             self.joint_arrays()]).astype(np.int64)
        p = np.concatenate([self.mu, self.lambda1, self.lambda2])
        return LoweredLaw(self, super_twisting_kernel, self.joint_idx.astype(np.int64), p, ip,
                          needs_mass=True, reference=self.trajectory,
                          compiled_reference=self.trajectory.lower())

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description of the law, its gains and trajectory.

        Returns
        -------
        dict
        """
        return {**super().describe(), "mu": self.mu.tolist(),
                "trajectory": self.trajectory.description}


class SuperTwistingForce(ForceAxis, SuperTwistingLaw):
    r"""Super-twisting force regulation of one joint on a spring, on the paper's eq. (17).

    On the integral sliding variable of the paper's force law,

    .. math::

        s_4 = \mu_4 d + \dot d + \gamma \int_0^t (f_c(d) - f_d)\,dt, \qquad
        \tau_4 = f_c - m_3 (g + \gamma (f_c - f_d) + \mu_4 \dot d) + W u,

    ``f_c`` the spring force of eq. (16), ``W`` the inertia the joint sees (``m_3`` on the
    SCARA) and ``u`` the super-twisting input (module docstring), so ``ds_4/dt = u + phi``.
    The integral is declared state, started so that ``s_4 = s0``, as the first-order law's.

    Parameters
    ----------
    model : RobotModel
        The controller's model.
    joint : str
        The joint pressing on the spring (prismatic or revolute; continuous refused).
    k, d0 : float
        Spring stiffness and rest position (known to the controller, as in the paper).
    f_desired : float
        Desired contact force ``f_d`` > 0 [N].
    mu, lambda1, lambda2, gamma : float
        Positive gains.
    s0 : float, optional
        Initial value of the sliding variable (default: the integral starts at 0).
    discretization, sample_time, disturbance_estimation
        As in :class:`SuperTwistingTracker`.
    """

    def __init__(
        self,
        model: RobotModel,
        *,
        joint: str,
        k: float,
        d0: float,
        f_desired: float,
        mu: float,
        lambda1: float,
        lambda2: float,
        gamma: float,
        s0: float | None = None,
        discretization: str = "implicit",
        sample_time: float | None = None,
        disturbance_estimation: bool | None = None,
    ) -> None:
        super().__init__(model, [joint], lambda1=lambda1, lambda2=lambda2,
                         discretization=discretization, sample_time=sample_time,
                         disturbance_estimation=disturbance_estimation)
        self._press(model, joint, mu, gamma, k, d0, f_desired, s0, self.twisting_shapes)

    def lower_law(self) -> LoweredLaw:
        """The force law's kernel (:func:`super_twisting_force_kernel`) and numbers.

        Returns
        -------
        LoweredLaw
        """
        ip = np.array([self.mode, int(self.disturbance_estimation), self._iv, self._iq],
                      dtype=np.int64)
        p = np.array([self.mu[0], self.lambda1[0], self.lambda2[0], self.gamma, self.k,
                      self.d0, self.f_desired, np.nan if self.s0 is None else self.s0,
                      self.d_desired])
        return LoweredLaw(self, super_twisting_force_kernel,
                          np.array([self._iv], dtype=np.int64), p, ip, needs_mass=True)

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description of the law and its gains.

        Returns
        -------
        dict
        """
        return {**super().describe(), "mu": self.mu.tolist(), "gamma": self.gamma,
                "k": self.k, "d0": self.d0, "f_desired": self.f_desired, "s0": self.s0}
