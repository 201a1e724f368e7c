r"""Sliding-mode control laws of the paper, for any RobotModel, explicit or implicit.

Both laws share one structure.  On the controlled joints J, with a sliding variable
``s`` whose dynamics under the law are

.. math::  \dot s = -\Lambda s + M_{JJ}^{-1}(p - B\,\xi), \qquad \xi \in \mathrm{switch}(s),

(``p`` the unknown friction + disturbance + model error, ``B = diag(beta)``), the torque is

.. math::  \tau_J = [\mathrm{RNEA}(q, \dot q, a_{ref})]_J + f_{ff} - B\,\xi,

where ``a_ref`` is the acceleration the law asks for (zero on the other joints), so one
RNEA gives ``M a_ref + C q̇ + g``.

*Explicit* (as written in the paper): ``xi = switch(s_k)`` — unit vector ``s/||s||``
(eq. 9), componentwise sign, or a saturation of width ``boundary_layer``.

*Implicit* (Acary & Brogliato 2010): ``xi`` is solved for the sliding variable predicted
at the next sample, ``M s_{k+1} + T B xi = M (I - T Lambda) s_k + T p_hat`` with
``xi in switch(s_{k+1})``, a small set-valued problem solved exactly by
:func:`scara_pin.solve_sgn` / :func:`scara_pin.solve_norm` (the plant's solver).  Where
the switching set can absorb the perturbation, ``s_{k+1} = 0`` and ``xi`` is its
equivalent value: no numerical chattering.  With ``disturbance_estimation=True``
(Acary, Brogliato & Orlov 2012) ``p_hat`` is last sample's residual between the model
and the measured motion of ``s``; otherwise 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from scara_pin.errors import ModelError, ScaraPinError
from scara_pin.model import RobotModel
from scara_pin.setvalued import implicit_switch, solve_sgn_1d

from .trajectory import Trajectory

__all__ = [
    "SWITCHINGS",
    "ComputedTorquePD",
    "IntegralSlidingModeForce",
    "SlidingModeTracker",
    "Stack",
]

SWITCHINGS = ("unit_vector", "sign", "boundary_layer")
DISCRETIZATIONS = ("explicit", "implicit")


def _gain(value: Any, n: int, name: str, *, positive: bool = True) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ModelError(f"gain {name}: expected a number or {n} values, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or (positive and np.any(arr <= 0.0)):
        raise ModelError(f"gain {name}: expected finite values > 0, got {arr.tolist()}")
    return arr


PER_JOINT_LOGS = ("q_des", "s", "xi")


def _selector(idx: np.ndarray) -> slice | np.ndarray:
    """A slice when the indices are contiguous (much cheaper than fancy indexing)."""
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


class _SlidingLaw:
    """Shared machinery: joints, gains, switching, explicit/implicit, logging."""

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
        disturbance_estimation: bool,
    ) -> None:
        self.model = model
        self.joint_idx = model.joint_indices(joints)
        self.joint_names = tuple(model.joint_names[i] for i in self.joint_idx)
        n = len(self.joint_idx)
        self.n = n
        self.lam = _gain(lam, n, "lam")
        self.beta = _gain(beta, n, "beta")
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
        if discretization == "implicit":
            if sample_time is None or not (sample_time > 0 and math.isfinite(sample_time)):
                raise ModelError(
                    "discretization='implicit' needs sample_time > 0: the controller period "
                    "(simulate's control_period)"
                )
        elif disturbance_estimation:
            raise ModelError("disturbance_estimation needs discretization='implicit'")
        self._sel = _selector(self.joint_idx)
        self.switching = switching
        self.boundary_layer = boundary_layer
        self.discretization = discretization
        self.sample_time = sample_time
        self.disturbance_estimation = bool(disturbance_estimation)
        if sample_time is not None:
            self._one_minus_Tlam = 1.0 - sample_time * self.lam
            self._Tbeta = sample_time * self.beta
        self._a = np.zeros(model.nv)
        self._rnea_args = (model.pin_model, model.pin_data)
        self.last_log: dict[str, np.ndarray] = {}
        self.reset()

    # subclasses: _surface(t, q, v) -> (s, a_ref_J, tau_ff_J, log dict)
    def reset(self) -> None:
        """Forget the controller's memory (previous sample, estimate, integral)."""
        self._prev: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._p_hat = np.zeros(self.n)
        self._t_last: float | None = None
        self._status = np.zeros(self.n)
        self.last_log.clear()

    def _switch_explicit(self, s: np.ndarray) -> np.ndarray:
        if self.switching == "unit_vector":
            ns = math.sqrt(float(s @ s))
            return s / ns if ns > 0.0 else np.zeros(self.n)
        if self.switching == "sign":
            return np.sign(s)
        return np.clip(s / self.boundary_layer, -1.0, 1.0)

    def _switch_implicit(self, t: float, q: np.ndarray, s: np.ndarray) -> np.ndarray:
        T = self.sample_time
        if self._t_last is not None and abs((t - self._t_last) - T) > 1e-9 * max(1.0, T):
            raise ScaraPinError(
                f"implicit controller has sample_time={T!r} but was called after "
                f"{t - self._t_last!r} s; set sample_time to simulate's control_period"
            )
        self._t_last = t
        if self.n == 1:
            return self._switch_implicit_scalar(q, s)
        # prediction, estimate (last sample's residual, Acary, Brogliato & Orlov 2012) and
        # the exact set-valued solve, in one compiled call
        xi, M = implicit_switch(
            pin.crba(*self._rnea_args, q), self.joint_idx, s,
            self._prev if self.disturbance_estimation else None, self._one_minus_Tlam,
            self.beta, T, self.switching == "unit_vector", self._status, self._p_hat)
        self._prev = (s, M, xi)
        return xi

    def _switch_implicit_scalar(self, q: np.ndarray, s: np.ndarray) -> np.ndarray:
        """The one-joint case in floats: sign and unit vector coincide."""
        T = self.sample_time
        i = int(self.joint_idx[0])
        m = float(pin.crba(*self._rnea_args, q)[i, i])
        si = float(s[0])
        a = float(self._one_minus_Tlam[0])
        beta = float(self.beta[0])
        if self.disturbance_estimation and self._prev is not None:
            s_prev, m_prev, xi_prev = self._prev
            self._p_hat[0] = m_prev * (si - a * s_prev) / T + beta * xi_prev
        _, xi = solve_sgn_1d(m, m * a * si + T * float(self._p_hat[0]), T * beta)
        self._prev = (si, m, xi)
        return np.array([xi])

    def command(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[Any, np.ndarray]:
        """The law without its RNEA: the acceleration it asks for and the added torque.

        ``tau_J = [RNEA(q, v, a)]_J + extra`` with ``a_J = a_ref``; :class:`Stack` gathers
        the ``a_ref`` of all its laws into one RNEA.

        Parameters
        ----------
        t : float
        q, v : numpy.ndarray

        Returns
        -------
        a_ref : numpy.ndarray or float
            Desired acceleration of this law's joints.
        extra : numpy.ndarray
            Feed-forward minus the switching term, ``f_ff - beta xi``.
        """
        s, a_ref, tau_ff, log = self._surface(t, q, v)
        if self.discretization == "explicit":
            xi = self._switch_explicit(s)
        else:
            xi = self._switch_implicit(t, q, s)
        extra = -self.beta * xi
        if tau_ff is not None:
            extra += tau_ff
        log["s"] = s
        log["xi"] = xi
        self._write_log(log)
        return a_ref, extra

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        a_ref, extra = self.command(t, q, v)
        sel = self._sel
        a = self._a
        a[sel] = a_ref
        rnea = pin.rnea(*self._rnea_args, q, v, a)
        tau = np.zeros(self.model.nv)
        tau[sel] = rnea[sel] + extra
        return tau

    def _write_log(self, log: dict[str, np.ndarray]) -> None:
        """Keep ``last_log`` as full-size arrays updated in place (NaN off this law).

        A :class:`Stack` hands its laws one shared dict, so each writes its own slice of
        the same arrays and nothing has to be merged afterwards.
        """
        last = self.last_log
        sel = self._sel
        for key, val in log.items():
            if key in PER_JOINT_LOGS:
                arr = last.get(key)
                if arr is None:
                    arr = last[key] = np.full(self.model.nv, np.nan)
                arr[sel] = val
            else:
                last[key] = val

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
            "sample_time": self.sample_time,
            "disturbance_estimation": self.disturbance_estimation,
        }


class SlidingModeTracker(_SlidingLaw):
    r"""Sliding-mode trajectory tracking, eq. (9) of the paper, on any joints of any robot.

    ``s = mu e + edot`` (eq. 8) with ``e = q - q_d`` and

    .. math::  \tau = C(q,\dot q)\dot q + g(q) - \beta\,\mathrm{switch}(s)
               - M(q)(\mu \dot e + \lambda s - \ddot q_d)

    (``g`` added: erratum of eq. 1), computed as one RNEA.

    Parameters
    ----------
    model : RobotModel
        The controller's model of the robot (may differ from the plant's).
    trajectory : Trajectory
        Desired positions of the tracked joints (size = number of joints).
    joints : sequence of str, optional
        Tracked joints (default: all).  The law leaves the others' torques at 0.
    mu, lam, beta : float or array_like
        Positive gains (diagonal matrices of the paper), one per tracked joint.
    switching : {"unit_vector", "sign", "boundary_layer"}, optional
        ``s/||s||`` (eq. 9, default), componentwise sign, or saturation.
    boundary_layer : float, optional
        Width of the saturation for ``switching="boundary_layer"``.
    discretization : {"explicit", "implicit"}, optional
        See the module docstring.
    sample_time : float, optional
        Controller period; required for ``"implicit"``.
    disturbance_estimation : bool, optional
        One-sample perturbation estimate (implicit only).
    """

    def __init__(
        self,
        model: RobotModel,
        trajectory: Trajectory,
        *,
        joints: Sequence[str] | None = None,
        mu: Any,
        lam: Any,
        beta: Any,
        switching: str = "unit_vector",
        boundary_layer: float | None = None,
        discretization: str = "explicit",
        sample_time: float | None = None,
        disturbance_estimation: bool = False,
    ) -> None:
        super().__init__(
            model, joints, lam=lam, beta=beta, switching=switching,
            boundary_layer=boundary_layer, discretization=discretization,
            sample_time=sample_time, disturbance_estimation=disturbance_estimation,
        )
        self.mu = _gain(mu, self.n, "mu")
        if not isinstance(trajectory, Trajectory):
            raise ModelError(f"trajectory: expected a controllers.Trajectory, got {trajectory!r}")
        if trajectory.size != self.n:
            raise ModelError(
                f"trajectory has {trajectory.size} joints; expected {self.n} "
                f"(the tracked joints {list(self.joint_names)})"
            )
        self.trajectory = trajectory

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
        sel = self._sel
        return self.mu * (q[sel] - qd) + (v[sel] - vd)

    def _surface(self, t, q, v):
        qd, vd, ad = self.trajectory(t)
        sel = self._sel
        de = v[sel] - vd
        s = self.mu * (q[sel] - qd) + de
        a_ref = ad - self.mu * de - self.lam * s
        return s, a_ref, None, {"q_des": qd}

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "mu": self.mu.tolist(),
                "trajectory": self.trajectory.description}


class IntegralSlidingModeForce(_SlidingLaw):
    r"""Integral sliding-mode force regulation of one joint on a spring, eqs. (16)–(18).

    .. math::

        s_4 = \mu_4 d + \dot d + \gamma \int_0^t (f_c(d) - f_d)\,dt, \qquad
        \tau_4 = f_c - \beta_4\,\mathrm{sign}(s_4)
                 - m_3 (g + \lambda_4 s_4 + \gamma (f_c - f_d) + \mu_4 \dot d)

    with ``f_c = k (d - d0)`` for ``d >= d0`` (eq. 16).  In general form the bracket is
    one RNEA (``m_3`` is ``M_jj``, ``-m_3 g`` the joint's gravity term).  The integral is
    the controller's state: at the first sample it is set so that ``s_4 = s0``; it then
    advances by the rectangle rule over each sample.

    Parameters
    ----------
    model : RobotModel
        The controller's model.
    joint : str
        The joint pressing on the spring (``"d1"``).
    k, d0 : float
        Spring stiffness and rest position (known to the controller, as in the paper).
    f_desired : float
        Desired contact force ``f_d`` > 0 [N].
    mu, lam, beta, gamma : float
        Positive gains.
    s0 : float, optional
        Initial value of the sliding variable (the paper's ``s_4(0) = 0.1``); default: the
        integral starts at 0.
    switching, boundary_layer, discretization, sample_time, disturbance_estimation
        As in :class:`SlidingModeTracker` (``"sign"`` by default, as eq. 18; in one
        dimension ``unit_vector`` is the same).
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
        lam: float,
        beta: float,
        gamma: float,
        s0: float | None = None,
        switching: str = "sign",
        boundary_layer: float | None = None,
        discretization: str = "explicit",
        sample_time: float | None = None,
        disturbance_estimation: bool = False,
    ) -> None:
        super().__init__(
            model, [joint], lam=lam, beta=beta, switching=switching,
            boundary_layer=boundary_layer, discretization=discretization,
            sample_time=sample_time, disturbance_estimation=disturbance_estimation,
        )
        self.mu = _gain(mu, 1, "mu")
        self.gamma = float(_gain(gamma, 1, "gamma")[0])
        self.k = float(_gain(k, 1, "k")[0])
        self.d0 = float(d0)
        self.f_desired = float(_gain(f_desired, 1, "f_desired")[0])
        self.s0 = None if s0 is None else float(s0)
        self.joint = joint
        jid = model.pin_model.getJointId(joint)
        self._iq = int(model.pin_model.joints[jid].idx_q)
        self._iv = int(self.joint_idx[0])
        self.d_desired = self.d0 + self.f_desired / self.k
        self._lam0 = float(self.lam[0])
        self.f_des_log = np.array([self.f_desired])
        self._log_const = {"q_des": np.array([self.d_desired]), "f_des": self.f_des_log}

    def reset(self) -> None:
        super().reset()
        self._integral: float | None = None
        self._t_prev: float | None = None
        self._ftilde_prev = 0.0

    def spring_force(self, d: float) -> float:
        """The controller's model of the spring, eq. (16).

        Parameters
        ----------
        d : float

        Returns
        -------
        float
        """
        return 0.5 * self.k * (d - self.d0 + abs(d - self.d0))

    def _surface(self, t, q, v):
        d = float(q[self._iq])
        dd = float(v[self._iv])
        fc = self.spring_force(d)
        ftilde = fc - self.f_desired
        mu = float(self.mu[0])
        if self._integral is None:
            self._integral = 0.0 if self.s0 is None else (self.s0 - mu * d - dd) / self.gamma
        else:
            self._integral += (t - self._t_prev) * self._ftilde_prev
        self._t_prev, self._ftilde_prev = t, ftilde
        s = mu * d + dd + self.gamma * self._integral
        a_ref = -(self._lam0 * s + self.gamma * ftilde + mu * dd)
        return np.array([s]), a_ref, fc, self._log_const

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "mu": self.mu.tolist(), "gamma": self.gamma,
                "k": self.k, "d0": self.d0, "f_desired": self.f_desired, "s0": self.s0}


class ComputedTorquePD:
    r"""Computed-torque PD baseline: ``tau = RNEA(q, qdot, qddot_d - Kp e - Kd edot)``.

    Parameters
    ----------
    model : RobotModel
        The controller's model.
    trajectory : Trajectory
        Desired positions of the controlled joints.
    joints : sequence of str, optional
        Controlled joints (default: all).
    kp, kd : float or array_like
        Positive gains [1/s^2, 1/s].
    """

    def __init__(
        self,
        model: RobotModel,
        trajectory: Trajectory,
        *,
        joints: Sequence[str] | None = None,
        kp: Any,
        kd: Any,
    ) -> None:
        self.model = model
        self.joint_idx = model.joint_indices(joints)
        self.joint_names = tuple(model.joint_names[i] for i in self.joint_idx)
        self.n = len(self.joint_idx)
        self.kp = _gain(kp, self.n, "kp")
        self.kd = _gain(kd, self.n, "kd")
        if trajectory.size != self.n:
            raise ModelError(f"trajectory has {trajectory.size} joints; expected {self.n}")
        self.trajectory = trajectory
        self._sel = _selector(self.joint_idx)
        self._a = np.zeros(model.nv)
        self.last_log: dict[str, np.ndarray] = {}

    def reset(self) -> None:
        """Nothing to forget (clears the log)."""
        self.last_log.clear()

    def command(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, float]:
        """The acceleration this law asks for (see :meth:`SlidingModeTracker.command`).

        Parameters
        ----------
        t : float
        q, v : numpy.ndarray

        Returns
        -------
        a_ref : numpy.ndarray
        extra : float
            0 (no torque besides the RNEA).
        """
        qd, vd, ad = self.trajectory(t)
        sel = self._sel
        last = self.last_log
        arr = last.get("q_des")
        if arr is None:
            arr = last["q_des"] = np.full(self.model.nv, np.nan)
        arr[sel] = qd
        return ad - self.kp * (q[sel] - qd) - self.kd * (v[sel] - vd), 0.0

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        a_ref, _ = self.command(t, q, v)
        sel = self._sel
        a = self._a
        a[sel] = a_ref
        rnea = pin.rnea(self.model.pin_model, self.model.pin_data, q, v, a)
        tau = np.zeros(self.model.nv)
        tau[sel] = rnea[sel]
        return tau

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description.

        Returns
        -------
        dict
        """
        return {"law": "ComputedTorquePD", "joints": list(self.joint_names),
                "kp": self.kp.tolist(), "kd": self.kd.tolist(),
                "trajectory": self.trajectory.description}


class Stack:
    """Several controllers on disjoint joint groups, as one controller.

    The laws' desired accelerations are gathered into one acceleration vector and one
    RNEA gives ``M a + C q̇ + g`` for all joints at once, so the inertial coupling between
    the groups (``M_JR a_R``) is compensated too; each law then adds its own switching
    and feed-forward terms on its joints.  Logs of per-joint quantities
    (``s``, ``xi``, ``q_des``) are gathered into arrays over all joints, NaN
    where no law provides them; ``f_des`` is concatenated over the force laws.

    Parameters
    ----------
    controllers : sequence
        Laws of this package (with ``joint_idx``, ``reset()`` and ``command(t, q, v)``),
        all on the same model.
    """

    PER_JOINT = PER_JOINT_LOGS

    def __init__(self, controllers: Sequence[Any]) -> None:
        if not controllers:
            raise ModelError("Stack needs at least one controller")
        model = controllers[0].model
        seen: dict[int, str] = {}
        for c in controllers:
            if c.model is not model:
                raise ModelError("Stack: the controllers must share one RobotModel")
            for i, name in zip(c.joint_idx, c.joint_names, strict=True):
                if int(i) in seen:
                    raise ModelError(
                        f"Stack: joint '{name}' is controlled by both {seen[int(i)]} and "
                        f"{type(c).__name__}; expected disjoint joint groups"
                    )
                seen[int(i)] = type(c).__name__
        self.controllers = tuple(controllers)
        self.model = model
        self.nv = model.nv
        self.joint_idx = np.array(sorted(seen), dtype=int)
        self.joint_names = tuple(model.joint_names[i] for i in self.joint_idx)
        self._sels = [_selector(np.asarray(c.joint_idx)) for c in self.controllers]
        self._a = np.zeros(model.nv)
        self._pin = (model.pin_model, model.pin_data)
        self._commands = [(c.command, sel) for c, sel in zip(self.controllers, self._sels,
                                                              strict=True)]
        self.last_log: dict[str, np.ndarray] = {}
        for c in self.controllers:  # one dict, written in place by every law
            c.last_log = self.last_log
        forces = [c for c in self.controllers if isinstance(c, IntegralSlidingModeForce)]
        self._force_laws = forces if len(forces) > 1 else []

    def reset(self) -> None:
        """Reset every controller."""
        for c in self.controllers:
            c.reset()
        self.last_log.clear()

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        a = self._a
        extras = []
        for command, sel in self._commands:
            a_ref, extra = command(t, q, v)
            a[sel] = a_ref
            extras.append((sel, extra))
        tau = pin.rnea(*self._pin, q, v, a).copy()
        for sel, extra in extras:
            tau[sel] += extra
        if self._force_laws:  # the laws share last_log; forces are concatenated
            self.last_log["f_des"] = np.concatenate([c.f_des_log for c in self._force_laws])
        return tau

    def describe(self) -> list[dict[str, Any]]:
        """Descriptions of the stacked laws.

        Returns
        -------
        list of dict
        """
        return [c.describe() for c in self.controllers]
