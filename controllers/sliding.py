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

from scara_pin import dynamics
from scara_pin.control import LawState
from scara_pin.engine import SWITCH_BOUNDARY, SWITCH_SIGN, SWITCH_UNIT, LoweredLaw
from scara_pin.errors import ModelError, ScaraPinError
from scara_pin.model import RobotModel
from scara_pin.setvalued import implicit_switch, solve_sgn_1d

from .base import JointLaw, gains

__all__ = [
    "DISCRETIZATIONS",
    "SWITCHINGS",
    "SlidingLaw",
    "implicit_scalar",
    "sample_clock",
    "start_clock",
]

SWITCHINGS = ("unit_vector", "sign", "boundary_layer")
DISCRETIZATIONS = ("explicit", "implicit")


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


def sample_clock(state: LawState, t: float, key: str = "t_last") -> bool:
    """Record the sample time ``t`` in ``state[key]``; is there a previous sample?

    An implicit law predicts one control period ahead, so it must be called once per
    period: a call after another interval is refused.

    Parameters
    ----------
    state : LawState
        With the scalar entry ``key`` (NaN before the first sample).
    t : float
    key : str, optional

    Returns
    -------
    bool
        True when a previous sample exists (one period ago).
    """
    T = state.period
    t_last = float(state[key])
    has_prev = math.isfinite(t_last)
    if has_prev and abs((t - t_last) - T) > 1e-9 * max(1.0, T):
        raise ScaraPinError(
            f"implicit controller runs at a period of {T!r} s but was called after "
            f"{t - t_last!r} s; call it once per period"
        )
    state[key][()] = t
    return has_prev


def implicit_scalar(m: float, s: float, state: LawState, beta: float, one_minus_Tlam: float,
                    estimate: bool, prefix: str = "") -> float:
    """One sample of the implicit switching law for a one-dimensional sliding variable.

    Solves ``m s+ + T beta xi = m (1 - T lam) s + T p_hat`` with ``xi in Sgn(s+)`` exactly
    (:func:`scara_pin.solve_sgn_1d`); with ``estimate`` the perturbation estimate
    ``p_hat = m_prev (s - (1 - T lam) s_prev) / T + beta xi_prev`` is updated first.

    Parameters
    ----------
    m : float
        The inertia seen by the sliding variable now.
    s : float
        The sliding variable now.
    state : LawState
        With entries ``s_prev`` (1,), ``M_prev`` (1, 1), ``xi_prev`` (1,), ``p_hat`` (1,),
        each name preceded by ``prefix``; updated in place.
    beta, one_minus_Tlam : float
    estimate : bool
        Update the estimate from the previous sample (which must exist).
    prefix : str, optional

    Returns
    -------
    float
        ``xi``.
    """
    T = state.period
    p_hat = state[prefix + "p_hat"]
    if estimate:
        s_prev, m_prev = float(state[prefix + "s_prev"][0]), float(state[prefix + "M_prev"][0, 0])
        p_hat[0] = m_prev * (s - one_minus_Tlam * s_prev) / T + beta * float(
            state[prefix + "xi_prev"][0])
    _, xi = solve_sgn_1d(m, m * one_minus_Tlam * s + T * float(p_hat[0]), T * beta)
    state[prefix + "s_prev"][0] = s
    state[prefix + "M_prev"][0, 0] = m
    state[prefix + "xi_prev"][0] = xi
    return xi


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
        if implicit:  # the previous sample, the estimate and the solver's warm start
            self.state_shapes = {"t_last": (), "s_prev": (n,), "M_prev": (n, n),
                                 "xi_prev": (n,), "p_hat": (n,), "status": (n,)}

    def _lowered(self, kind: int, params: np.ndarray, trajectory: Any = None,
                 iq: int = -1) -> LoweredLaw | str:
        """The law's arrays for the compiled engine (or why not)."""
        traj = None
        if trajectory is not None:
            traj = trajectory.lower()
            if isinstance(traj, str):
                return f"{type(self).__name__}: {traj} is not compiled"
        code = {"unit_vector": SWITCH_UNIT, "sign": SWITCH_SIGN,
                "boundary_layer": SWITCH_BOUNDARY}[self.switching]
        return LoweredLaw(kind, np.asarray(self.joint_idx, dtype=np.int64), params, traj,
                          code, self.discretization == "implicit",
                          self.disturbance_estimation, float(self.boundary_layer or 0.0), iq)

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
            state.one_minus_Tlam = 1.0 - period * self.lam
        return state

    def surface(self, t: float, q: np.ndarray, v: np.ndarray, state: LawState,
                log: dict) -> tuple[np.ndarray, Any, Any]:
        """The sliding variable and the rest of the law at one sample.

        Parameters
        ----------
        t : float
        q, v : numpy.ndarray
        state : LawState
        log : dict of str to numpy.ndarray

        Returns
        -------
        s : numpy.ndarray, shape (n,)
        a_ref : numpy.ndarray or float
            Acceleration asked of the joints.
        tau_ff : numpy.ndarray, float or None
            Feed-forward torque.
        """
        raise NotImplementedError

    def _switch_explicit(self, s: np.ndarray) -> np.ndarray:
        if self.switching == "unit_vector":
            ns = math.sqrt(float(s @ s))
            return s / ns if ns > 0.0 else np.zeros(self.n)
        if self.switching == "sign":
            return np.sign(s)
        return np.clip(s / self.boundary_layer, -1.0, 1.0)

    def _switch_implicit(self, t: float, q: np.ndarray, s: np.ndarray,
                         state: LawState) -> np.ndarray:
        T = state.period
        has_prev = sample_clock(state, t)
        M_full = dynamics.mass_matrix(self.model.pin_model, state.data, q)
        if self.n == 1:  # the one-joint case in floats: sign and unit vector coincide
            i = int(self.joint_idx[0])
            xi = implicit_scalar(float(M_full[i, i]), float(s[0]), state,
                                 float(self.beta[0]), float(state.one_minus_Tlam[0]),
                                 self.disturbance_estimation and has_prev)
            return np.array([xi])
        # prediction, estimate (last sample's residual, Acary, Brogliato & Orlov 2012) and
        # the exact set-valued solve, in one compiled call
        s_prev, M_prev, xi_prev = state["s_prev"], state["M_prev"], state["xi_prev"]
        prev = (s_prev, M_prev, xi_prev) if (has_prev and self.disturbance_estimation) else None
        xi, M = implicit_switch(
            M_full, self.joint_idx, s, prev, state.one_minus_Tlam, self.beta, T,
            self.switching == "unit_vector", state["status"], state["p_hat"])
        s_prev[:] = s
        M_prev[:] = M
        xi_prev[:] = xi
        return xi

    def command(self, t: float, q: np.ndarray, v: np.ndarray, state: LawState,
                log: dict) -> tuple[Any, np.ndarray]:
        """The acceleration the law asks for and its added torque ``f_ff - beta xi``.

        Parameters
        ----------
        t : float
        q, v : numpy.ndarray
        state : LawState
        log : dict of str to numpy.ndarray

        Returns
        -------
        a_ref : numpy.ndarray or float
        extra : numpy.ndarray
        """
        s, a_ref, tau_ff = self.surface(t, q, v, state, log)
        if self.discretization == "explicit":
            xi = self._switch_explicit(s)
        else:
            xi = self._switch_implicit(t, q, s, state)
        extra = -self.beta * xi
        if tau_ff is not None:
            extra += tau_ff
        sel = self.sel
        log["s"][sel] = s
        log["xi"][sel] = xi
        return a_ref, extra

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
