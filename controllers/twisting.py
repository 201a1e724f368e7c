r"""The twisting algorithm (second-order sliding mode on a position output), explicit or implicit.

For joints whose output is wanted at second order, the sliding output is the position
error itself, ``sigma = e = q - q_d``, of relative degree two.  Under the computed torque

.. math::  \tau_J = [\mathrm{RNEA}(q, \dot q, a_{ref})]_J + W_J u, \qquad
           a_{ref} = \ddot q_d, \qquad \ddot\sigma = u + \varphi,

(``W_J`` the inertia the joints see, :func:`~scara_pin.controllers.sliding.seen_inertia_kernel`;
``phi = W_J^-1 p`` the perturbation in the units of ``d2 sigma / dt2``) the twisting
algorithm (Levant 1993) is, per component,

.. math::  u = -r_1\,\mathrm{sgn}(\sigma) - r_2\,\mathrm{sgn}(\dot\sigma), \qquad r_1 > r_2 > 0.

With ``|phi| <= C`` (bounded, Coulomb friction included) it reaches ``sigma = dsigma/dt
= 0`` in finite time when ``r2 > C`` and ``r1 - r2 > C``
(:mod:`scara_pin.controllers.conditions`).

**Explicit**: the signs of the sampled ``sigma_k``, ``dsigma_k``.

**Implicit** (Huber, Acary, Brogliato & Plestan, IEEE CDC 2014): the signs are taken at
the state predicted at the next sample by the exact zero-order-hold step of the double
integrator, ``x^+ = (sigma, dsigma) + T (dsigma, 0) + (T^2/2, T) (u + phi_hat)``:

.. math::  \sigma^+ = q_1 - \tfrac{T^2}{2} w, \quad \dot\sigma^+ = q_2 - T w, \quad
           w = -u \in r_1 \mathrm{Sgn}(\sigma^+) + r_2 \mathrm{Sgn}(\dot\sigma^+),

with ``q_1 = sigma + T dsigma + T^2 phi_hat / 2`` and ``q_2 = dsigma + T phi_hat``.
The multipliers ``(lambda1, lambda2)`` range over the square ``[-1, 1]^2`` and
``w = r1 lambda1 + r2 lambda2`` over its image, a parallelogram seen through a rank-one
map (``x^+`` depends on ``w`` only): the problem is one generalized equation in ``w``,
whose set-valued part is decreasing in ``w`` (both ``sigma^+`` and ``dsigma^+``
decrease with it), so ``w`` exists and is unique.  It is found exactly by enumerating
the parallelogram's vertices and faces: the vertices ``w = s1 r1 + s2 r2`` (both
components moving, ``s_i sigma_i^+ >= 0``), the face ``sigma^+ = 0``
(``w = 2 q1 / T^2``, ``lambda1 = (w - r2 sgn(dsigma^+)) / r1`` within [-1, 1]), the face
``dsigma^+ = 0`` (``w = q2 / T``, ``lambda2`` likewise) and their corner (both zero).
The estimate ``phi_hat`` (on by default) is the last sample's residual
``(dsigma_k - dsigma_{k-1}) / T - u_{k-1}``.

Logs: ``q_des``, ``s`` (``sigma``), ``xi`` and ``xi2`` (``lambda1``, ``lambda2``),
``s_pred`` (``sigma^+``) and ``p_hat``.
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
from .sliding import (
    joint_error_kernel,
    sample_clock_kernel,
    seen_inertia_block_kernel,
    start_clock,
)
from .trajectory import Trajectory

__all__ = ["TwistingTracker", "twisting_implicit_1d", "twisting_kernel"]


@inline_jit
def _sgn(x):  # pragma: no cover - compiled
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@inline_jit
def twisting_implicit_1d(q1, q2, T, r1, r2):  # pragma: no cover - compiled
    """The implicit twisting step of one component, solved exactly (module docstring).

    Returns ``(w, lambda1, lambda2, sigma+, dsigma+)`` with ``w = r1 lambda1 + r2
    lambda2``, ``sigma+ = q1 - T^2 w / 2``, ``dsigma+ = q2 - T w``,
    ``lambda1 in Sgn(sigma+)`` and ``lambda2 in Sgn(dsigma+)``; ``w`` is NaN when no face
    is consistent (round-off at a boundary: never seen).
    """
    a = 0.5 * T * T
    for s1 in (1.0, -1.0):  # the vertices: both components moving
        for s2 in (1.0, -1.0):
            w = s1 * r1 + s2 * r2
            x1 = q1 - a * w
            x2 = q2 - T * w
            if s1 * x1 >= 0.0 and s2 * x2 >= 0.0:
                return w, s1, s2, x1, x2
    w = q1 / a  # the face sigma+ = 0
    x2 = q2 - T * w
    if x2 != 0.0:
        l2 = _sgn(x2)
        l1 = (w - r2 * l2) / r1
        if abs(l1) <= 1.0 + 1e-12:  # round-off at the face's end: the vertex
            return w, min(1.0, max(-1.0, l1)), l2, 0.0, x2
    w = q2 / T  # the face dsigma+ = 0
    x1 = q1 - a * w
    if x1 != 0.0:
        l1 = _sgn(x1)
        l2 = (w - r1 * l1) / r2
        if abs(l2) <= 1.0 + 1e-12:
            return w, l1, min(1.0, max(-1.0, l2)), x1, 0.0
    if abs(w) <= (r1 + r2) * (1.0 + 1e-12):  # their corner: both at rest
        lam = w / (r1 + r2)
        return w, lam, lam, 0.0, 0.0
    return math.nan, 0.0, 0.0, q1, q2


@law_kernel
@inline_jit
def twisting_kernel(t, T, q, v, M, Minv, ref, frame, p, ip, st, so, log, lo, work, a,
                    extra):  # pragma: no cover - compiled
    """The twisting tracker: the kernel of :class:`TwistingTracker`.

    ``ip = [n, implicit, estimate, joints (n), configuration indices (n), continuous
    (n)]``, ``p = [r1 (n), r2 (n)]``; state ``t_last, de_prev, u_prev, p_hat``; logs
    ``q_des, s, xi, xi2, s_pred, p_hat``.
    """
    n = ip[0]
    nv = v.shape[0]
    J = ip[3:3 + n]
    has_prev = sample_clock_kernel(st, so[0], t, T)
    if has_prev < 0:
        return has_prev
    W = work[8 + nv:8 + nv + n, :n]
    seen_inertia_block_kernel(M, J, W, work[7])
    u = work[1, :n]
    de_prev = st[so[1]:so[1] + n]
    u_prev = st[so[2]:so[2] + n]
    p_hat = st[so[3]:so[3] + n]
    for i in range(n):
        j = J[i]
        r1, r2 = p[i], p[n + i]
        e = joint_error_kernel(q, ip[3 + n + i], ip[3 + 2 * n + i] == 1, ref[0, i])
        de = v[j] - ref[1, i]
        a[j] += ref[2, i]
        if ip[2] == 1 and has_prev == 1:
            p_hat[i] = (de - de_prev[i]) / T - u_prev[i]
        if ip[1] == 1:
            w, l1, l2, sp, _ = twisting_implicit_1d(e + T * de + 0.5 * T * T * p_hat[i],
                                                    de + T * p_hat[i], T, r1, r2)
            if math.isnan(w):
                return -1
        else:
            l1, l2 = _sgn(e), _sgn(de)
            w, sp = r1 * l1 + r2 * l2, e
        u[i] = -w
        de_prev[i] = de
        u_prev[i] = -w
        log[lo[0] + j] = ref[0, i]
        log[lo[1] + j] = e
        log[lo[2] + j] = l1
        log[lo[3] + j] = l2
        log[lo[4] + j] = sp
        log[lo[5] + j] = p_hat[i]
    for i in range(n):
        acc = 0.0
        for k in range(n):
            acc += W[i, k] * u[k]
        extra[J[i]] += acc
    return 0


class TwistingTracker(JointLaw):
    r"""Twisting (second-order sliding mode) tracking of joint positions.

    ``sigma = e = q - q_d`` per joint and
    ``tau_J = C q̇ + g + M qdd_d + W_J u``, ``u = -r1 sgn(sigma) - r2 sgn(dsigma/dt)``
    (module docstring), explicit or implicit.

    Parameters
    ----------
    model : RobotModel
        The controller's model of the robot.
    trajectory : Trajectory
        Desired positions of the controlled joints.
    joints : sequence of str, optional
        Controlled joints (default: all).
    r1, r2 : float or array_like
        Gains, ``r1 > r2 > 0``, in the units of ``d2 sigma / dt2``, one per joint.
    discretization : {"explicit", "implicit"}, optional
        Implicit (default: Huber, Acary, Brogliato & Plestan 2014) or as written.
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
        r1: Any,
        r2: Any,
        discretization: str = "implicit",
        sample_time: float | None = None,
        disturbance_estimation: bool | None = None,
    ) -> None:
        super().__init__(model, joints)
        self.r1 = gains(r1, self.n, "r1")
        self.r2 = gains(r2, self.n, "r2")
        if np.any(self.r2 >= self.r1):
            raise ModelError(f"twisting gains: expected r1 > r2 > 0 per joint, got "
                             f"r1={self.r1.tolist()}, r2={self.r2.tolist()}")
        if discretization not in ("explicit", "implicit"):
            raise ModelError(f"discretization={discretization!r}; expected one of "
                             "['explicit', 'implicit']")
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
        self._follow(trajectory)
        self.discretization = discretization
        self.disturbance_estimation = bool(disturbance_estimation)
        self.period = None if sample_time is None else float(sample_time)
        self.needs_period = True
        nv, n = self.nv, self.n
        self.log_shapes = {"q_des": (nv,), "s": (nv,), "xi": (nv,), "xi2": (nv,),
                           "s_pred": (nv,), "p_hat": (nv,)}
        self.state_shapes = {"t_last": (), "de_prev": (n,), "u_prev": (n,), "p_hat": (n,)}

    @property
    def sample_time(self) -> float | None:
        """The control period the law was built for (None: the run's)."""
        return self.period

    def initial_state(self, period: float) -> LawState:
        """Fresh memory: no previous sample (``t_last`` NaN), zero estimate.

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

    def lower_law(self) -> LoweredLaw:
        """The tracker's kernel (:func:`twisting_kernel`) and numbers.

        Returns
        -------
        LoweredLaw
        """
        ip = np.concatenate([[self.n, int(self.discretization == "implicit"),
                              int(self.disturbance_estimation)],
                             self.joint_arrays()]).astype(np.int64)
        return LoweredLaw(self, twisting_kernel, self.joint_idx.astype(np.int64),
                          np.concatenate([self.r1, self.r2]), ip, needs_mass=True,
                          reference=self.trajectory,
                          compiled_reference=self.trajectory.lower())

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description of the law, its gains and trajectory.

        Returns
        -------
        dict
        """
        return {"law": type(self).__name__, "joints": list(self.joint_names),
                "r1": self.r1.tolist(), "r2": self.r2.tolist(),
                "discretization": self.discretization, "sample_time": self.period,
                "disturbance_estimation": self.disturbance_estimation,
                "trajectory": self.trajectory.description}
