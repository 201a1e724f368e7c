r"""The sliding-mode machinery the tracker and the force law share, explicit or implicit.

On the controlled joints J, with a sliding variable ``s`` whose dynamics under the law are

.. math::  \dot s = -\Lambda s + M_{JJ}^{-1}(p - B\,\xi), \qquad \xi \in \mathrm{switch}(s),

(``p`` the unknown friction + disturbance + model error, ``B = diag(beta)``), the torque is

.. math::  \tau_J = [\mathrm{RNEA}(q, \dot q, a_{ref})]_J + f_{ff} - B\,\xi,

where ``a_ref`` is the acceleration the law asks for (zero on the other joints), so one
RNEA gives ``M a_ref + C q̇ + g`` (:mod:`scara_pin.controllers.base`).

*Explicit* (as written in the paper): ``xi = switch(s_k)`` — unit vector ``s/||s||``
(eq. 9), componentwise sign, or a saturation of width ``boundary_layer``.

*Implicit* (Acary & Brogliato 2010): ``xi`` is solved for the sliding variable predicted
at the next sample, ``M s_{k+1} + T B xi = M (I - T Lambda) s_k + T p_hat`` with
``xi in switch(s_{k+1})``, a small set-valued problem solved exactly by
:func:`scara_pin.solve_sgn` / :func:`scara_pin.solve_norm` (the plant's solver).  Where
the switching set can absorb the perturbation, ``s_{k+1} = 0`` and ``xi`` is its
equivalent value: no numerical chattering.  By default (Acary, Brogliato & Orlov 2012)
``p_hat`` is last sample's residual between the model and the measured motion of ``s``
(``disturbance_estimation=False``: 0).

``T`` is the control period: the one the law was built with (``sample_time``), or else
the run's (:mod:`scara_pin.control`).  The previous sample, the estimate and the solver's
warm start are the law's declared state: they live in each run's
:class:`~scara_pin.control.LawState`, never on the law.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from scara_pin.control import LawState
from scara_pin.engines.dynamics import cholesky_into, cholesky_solve_into
from scara_pin.errors import ModelError, ScaraPinError
from scara_pin.jit import inline_jit
from scara_pin.model import RobotModel
from scara_pin.solvers.setvalued import solve_sgn_1d

from .base import JointLaw, gains

__all__ = [
    "DISCRETIZATIONS",
    "SWITCHINGS",
    "SWITCH_BOUNDARY",
    "SWITCH_SIGN",
    "SWITCH_UNIT",
    "SlidingLaw",
    "implicit_scalar_kernel",
    "integral_sliding_kernel",
    "sample_clock_kernel",
    "seen_inertia_block_kernel",
    "seen_inertia_kernel",
    "start_clock",
    "switch_explicit_kernel",
]

SWITCHINGS = ("unit_vector", "sign", "boundary_layer")
DISCRETIZATIONS = ("explicit", "implicit")
#: Codes of the switchings in the kernels' integer parameters.
SWITCH_UNIT, SWITCH_SIGN, SWITCH_BOUNDARY = 0, 1, 2
SWITCH_CODES = {"unit_vector": SWITCH_UNIT, "sign": SWITCH_SIGN,
                "boundary_layer": SWITCH_BOUNDARY}


def start_clock(state: LawState, law: Any) -> None:
    """An implicit law's run starts: no previous sample yet, and a period it can use.

    Parameters
    ----------
    state : LawState
        With the scalar entry ``t_last``, set to NaN.
    law : Law
        The law (its name, for the message).

    Raises
    ------
    ScaraPinError
        The run's period is not a finite time > 0.
    """
    period = state.period
    if not (math.isfinite(period) and period > 0.0):
        raise ScaraPinError(f"{type(law).__name__} (implicit) needs a control period > 0, "
                            f"got {period!r}")
    state["t_last"][()] = np.nan


# ------------------------------------------------------------------- shared kernels
@inline_jit
def sample_clock_kernel(st, i, t, T):  # pragma: no cover - compiled
    """Record the sample time ``t`` in ``st[i]``: 1 a previous sample exists, 0 none.

    An implicit law predicts one control period ahead, so it must be called once per
    period: -2 (:data:`scara_pin.control.KERNEL_ERRORS`) after another interval.
    """
    t_last = st[i]
    has_prev = not math.isnan(t_last)
    if has_prev and abs((t - t_last) - T) > 1e-9 * max(1.0, T):
        return -2
    st[i] = t
    return 1 if has_prev else 0


@inline_jit
def implicit_scalar_kernel(m, s, st, so, first, beta, om, T,
                           estimate):  # pragma: no cover - compiled
    """One sample of the implicit switching law for a one-dimensional sliding variable.

    Solves ``m s+ + T beta xi = m (1 - T lam) s + T p_hat`` with ``xi in Sgn(s+)`` exactly
    (:func:`scara_pin.solvers.setvalued.solve_sgn_1d`); with ``estimate`` the perturbation
    estimate ``p_hat = m_prev (s - (1 - T lam) s_prev) / T + beta xi_prev`` (the last
    sample's residual, Acary, Brogliato & Orlov 2012) is updated first.  The state
    entries ``s_prev, M_prev, xi_prev, p_hat`` are at ``st[so[first + 0..3]]``.
    Returns ``xi``.
    """
    i_s, i_m, i_x, i_p = so[first], so[first + 1], so[first + 2], so[first + 3]
    if estimate:
        st[i_p] = st[i_m] * (s - om * st[i_s]) / T + beta * st[i_x]
    xi = solve_sgn_1d(m, m * om * s + T * st[i_p], T * beta)[1]
    st[i_s] = s
    st[i_m] = m
    st[i_x] = xi
    return xi


@inline_jit
def switch_explicit_kernel(s, xi, kind, width):  # pragma: no cover - compiled
    """``xi = switch(s)`` as written: unit vector ``s/||s||``, sign, or saturation."""
    n = s.shape[0]
    if kind == SWITCH_UNIT:
        ns = 0.0
        for i in range(n):
            ns += s[i] * s[i]
        ns = math.sqrt(ns)
        for i in range(n):
            xi[i] = s[i] / ns if ns > 0.0 else 0.0
    elif kind == SWITCH_SIGN:
        for i in range(n):
            xi[i] = 1.0 if s[i] > 0.0 else (-1.0 if s[i] < 0.0 else 0.0)
    else:
        for i in range(n):
            xi[i] = min(1.0, max(-1.0, s[i] / width))


@inline_jit
def integral_sliding_kernel(st, so, first, t, d, dd, ftilde, mu, gamma,
                            s0):  # pragma: no cover - compiled
    r"""The integral sliding variable (17), ``s = mu d + d_dot + gamma int (f_c - f_d) dt``.

    The integral, the last sample's time and ``f_c - f_d`` are the state entries at
    ``st[so[first + 0..2]]`` (the integral NaN: not started).  At the first sample the
    integral is set so that ``s = s0`` (0 when ``s0`` is NaN); it then advances by the
    rectangle rule, ``(t - t_prev) ftilde_prev``.
    """
    i_i, i_t, i_f = so[first], so[first + 1], so[first + 2]
    if math.isnan(st[i_i]):
        st[i_i] = 0.0 if math.isnan(s0) else (s0 - mu * d - dd) / gamma
    else:
        st[i_i] = st[i_i] + (t - st[i_t]) * st[i_f]
    st[i_t] = t
    st[i_f] = ftilde
    return mu * d + dd + gamma * st[i_i]


@inline_jit
def seen_inertia_kernel(M, J, W, mark):  # pragma: no cover - compiled
    r"""The inertia that joints ``J`` see inside the whole controller, into ``W`` (n, n).

    Every law of a controller is computed torque through one RNEA, so a law's added
    torque ``u_J`` on its joints reaches their accelerations through ``M^-1``:
    ``qdd_J = a_J + (M^-1)_JJ u_J``.  The inertia its sliding variable sees is therefore

    .. math::  W_J = ((M^{-1})_{JJ})^{-1} = M_{JJ} - M_{JK} M_{KK}^{-1} M_{KJ}

    (the Schur complement, ``K`` the other joints), which is ``M_JJ`` exactly when the
    joints are decoupled from the others (``M_JK = 0``) or are all of them.  An implicit
    law that predicted with ``M_JJ`` on a coupled arm would overshoot by ``M_JJ / W_J``
    (2.3 on a pitch joint carrying a slide), and above 2 its iteration flips every
    sample.  Returns False, without writing ``W``, when ``M_JK`` is zero (then the law
    uses ``M_JJ`` itself, to the bit); ``mark`` is a scratch row of ``nv`` numbers.
    """
    n = J.shape[0]
    nv = M.shape[0]
    mark[:] = 0.0
    for a in range(n):
        mark[J[a]] = 1.0
    coupled = False
    for a in range(n):
        for k in range(nv):
            if mark[k] == 0.0 and M[J[a], k] != 0.0:
                coupled = True
    if not coupled:
        return False
    m = nv - n
    K = np.empty(m, dtype=np.int64)
    i = 0
    for k in range(nv):
        if mark[k] == 0.0:
            K[i] = k
            i += 1
    MKK = np.empty((m, m))
    for a in range(m):
        for b in range(m):
            MKK[a, b] = M[K[a], K[b]]
    L = np.empty((m, m))
    cholesky_into(MKK, L)
    col = np.empty(m)
    x = np.empty(m)
    for b in range(n):  # W = M_JJ - M_JK M_KK^-1 M_KJ, one column of M_KJ at a time
        for a in range(m):
            col[a] = M[K[a], J[b]]
        cholesky_solve_into(L, col, x)
        for a in range(n):
            acc = 0.0
            for c in range(m):
                acc += M[J[a], K[c]] * x[c]
            W[a, b] = M[J[a], J[b]] - acc
    return True


@inline_jit
def seen_inertia_block_kernel(M, J, W, mark):  # pragma: no cover - compiled
    """``W_J`` into ``W`` (n, n) always: the Schur complement when the joints are coupled
    to the others (:func:`seen_inertia_kernel`), else the block ``M_JJ`` itself."""
    if not seen_inertia_kernel(M, J, W, mark):
        n = J.shape[0]
        for i in range(n):
            for k in range(n):
                W[i, k] = M[J[i], J[k]]


@inline_jit
def joint_error_kernel(q, iq, continuous, desired):  # pragma: no cover - compiled
    """A joint's position minus its desired one; a continuous joint's angle error wrapped
    to (-pi, pi] (its angle stored as ``cos, sin`` at ``q[iq], q[iq + 1]``)."""
    if not continuous:
        return q[iq] - desired
    x = math.atan2(q[iq + 1], q[iq]) - desired
    r = math.pi - (math.pi - x) % (2.0 * math.pi)
    return r + 2.0 * math.pi if r <= -math.pi else r


class SlidingLaw(JointLaw):
    """Shared machinery of the sliding-mode laws: gains, switching, explicit/implicit.

    Subclasses implement :meth:`surface` (the sliding variable and the rest of the law).

    Parameters
    ----------
    model : RobotModel
        The controller's model.
    joints : sequence of str or None
        Controlled joints.
    lam, beta : float or array_like
        Positive gains: the reaching rate ``Lambda`` and the switching gain ``B``.
    switching : {"unit_vector", "sign", "boundary_layer"}
    boundary_layer : float or None
        Width of the saturation (``switching="boundary_layer"``, explicit only).
    discretization : {"explicit", "implicit"}
    sample_time : float or None
        The control period the law is built for; None: the run's.
    disturbance_estimation : bool or None
        One-sample perturbation estimate of the implicit law; None: on when implicit.
    """

    def __init__(
        self,
        model: RobotModel,
        joints: Sequence[str] | None,
        *,
        lam: Any,
        beta: Any,
        switching: str,
        boundary_layer: float | None,
        discretization: str,
        sample_time: float | None,
        disturbance_estimation: bool | None,
    ) -> None:
        super().__init__(model, joints)
        n = self.n
        self.lam = gains(lam, n, "lam")
        self.beta = gains(beta, n, "beta")
        if switching not in SWITCHINGS:
            raise ModelError(f"switching={switching!r}; expected one of {list(SWITCHINGS)}")
        if discretization not in DISCRETIZATIONS:
            raise ModelError(
                f"discretization={discretization!r}; expected one of {list(DISCRETIZATIONS)}"
            )
        if switching == "boundary_layer":
            if boundary_layer is None or not (
                boundary_layer > 0 and math.isfinite(boundary_layer)
            ):
                raise ModelError(
                    "switching='boundary_layer' needs boundary_layer > 0 (its width)"
                )
            if discretization == "implicit":
                raise ModelError(
                    "discretization='implicit' solves the set-valued switch exactly; use "
                    "switching='sign' or 'unit_vector' with it, not 'boundary_layer'"
                )
        if sample_time is not None and not (
            isinstance(sample_time, int | float) and math.isfinite(sample_time)
            and sample_time > 0
        ):
            raise ModelError(
                f"sample_time={sample_time!r}; expected a period > 0, or None to take the "
                "run's control period"
            )
        implicit = discretization == "implicit"
        if disturbance_estimation is None:
            disturbance_estimation = implicit
        elif disturbance_estimation and not implicit:
            raise ModelError("disturbance_estimation needs discretization='implicit'")
        self.switching = switching
        self.boundary_layer = boundary_layer
        self.discretization = discretization
        self.period = None if sample_time is None else float(sample_time)
        self.needs_period = implicit
        self.disturbance_estimation = bool(disturbance_estimation)
        self.switching_gains = dict(zip(self.joint_names, self.beta.tolist(), strict=True))
        self.log_shapes = {"q_des": (self.nv,), "s": (self.nv,), "xi": (self.nv,)}
        self.state_shapes = self.implicit_shapes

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
        if self.discretization == "implicit":
            start_clock(state, self)
        return state

    @property
    def switching_code(self) -> int:
        """The switching as the kernels' code (:data:`SWITCH_UNIT`, ...)."""
        return SWITCH_CODES[self.switching]

    @property
    def implicit_shapes(self) -> dict[str, tuple[int, ...]]:
        """The implicit discretisation's memory: the previous sample, the estimate and
        the sign solver's warm start (empty when explicit)."""
        n = self.n
        if self.discretization != "implicit":
            return {}
        return {"t_last": (), "s_prev": (n,), "M_prev": (n, n), "xi_prev": (n,),
                "p_hat": (n,), "status": (n,)}

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description of the law and its gains.

        Returns
        -------
        dict
        """
        return {
            "law": type(self).__name__,
            "joints": list(self.joint_names),
            "lam": self.lam.tolist(),
            "beta": self.beta.tolist(),
            "switching": self.switching,
            "boundary_layer": self.boundary_layer,
            "discretization": self.discretization,
            "sample_time": self.period,
            "disturbance_estimation": self.disturbance_estimation,
        }
