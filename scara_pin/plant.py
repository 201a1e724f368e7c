r"""The plant: a RobotModel plus what Pinocchio does not model.

Set-valued Coulomb friction (eq. 3 of the paper), optional viscous damping, unilateral
springs (eq. 4) and bounded disturbances w(t).  One time step of length ``h`` is

.. math::

    M(q_k) v_{k+1} = M(q_k) v_k + h\,(\tau_k + w(t_k) - C(q_k, v_k) v_k - g(q_k)
                     - f_{c}(q_k) - D v_k) - h\,\alpha \circ \xi,
    \qquad \xi \in \mathrm{Sgn}(v_{k+1}),

    q_{k+1} = q_k \oplus h\, v_{k+1}  \quad(\texttt{pinocchio.integrate}),

solved exactly (:func:`scara_pin.setvalued.solve_sgn`): a joint whose net torque stays
within its Coulomb level ends the step with ``v == 0.0`` exactly.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from . import dynamics
from .errors import ModelError, ScaraPinError, ShapeError, SolverError
from .model import RobotModel
from .setvalued import coulomb_step

__all__ = [
    "BoundedNoise",
    "Constant",
    "CoulombFriction",
    "Plant",
    "Signal",
    "Sinusoid",
    "UnilateralSpring",
]

JointValues = float | Sequence[float] | Mapping[str, float] | np.ndarray


# ---------------------------------------------------------------------- friction
@dataclass(frozen=True)
class CoulombFriction:
    """Coulomb friction ``alpha_i Sgn(v_i)`` per joint (eq. 3), plus optional viscous damping.

    Parameters
    ----------
    alpha : float, sequence or mapping
        Coulomb levels [N m or N], one per joint (a mapping may name only some joints;
        the others have none).
    viscous : float, sequence or mapping, optional
        Viscous coefficients ``D`` [N m s/rad or N s/m]; the torque ``-D v`` is explicit.
    """

    alpha: JointValues
    viscous: JointValues | None = None


@dataclass(frozen=True)
class UnilateralSpring:
    """A one-sided spring on a joint (eq. 4): ``f_c = k (d - d0)`` for ``d >= d0``, else 0.

    The force acts against the joint (it pushes ``d`` back below ``d0``).

    Parameters
    ----------
    joint : str
        The joint, e.g. ``"d1"``.
    k : float
        Stiffness [N/m or N m/rad], > 0.
    d0 : float
        Joint position at which the spring starts to be compressed.
    """

    joint: str
    k: float
    d0: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.k) and self.k > 0.0):
            raise ModelError(f"UnilateralSpring on '{self.joint}': k={self.k}; expected > 0")
        if not math.isfinite(self.d0):
            raise ModelError(f"UnilateralSpring on '{self.joint}': d0={self.d0}; expected finite")

    def force(self, d: float) -> float:
        """Spring force at joint position ``d`` (eq. 4).

        Parameters
        ----------
        d : float

        Returns
        -------
        float
        """
        return self.k * (d - self.d0) if d >= self.d0 else 0.0


# ---------------------------------------------------------------------- disturbances
class Signal:
    """A scalar signal of time, the building block of disturbances.

    Subclasses implement ``__call__(t) -> float`` and :attr:`bound` (sup ``|w|``).
    """

    bound: float = math.inf

    def __call__(self, t: float) -> float:  # pragma: no cover - interface
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description.

        Returns
        -------
        dict
        """
        return {"type": type(self).__name__}


class Sinusoid(Signal):
    """``amplitude sin(omega t + phase) + offset``; the paper's ``0.4 cos t`` is phase pi/2.

    Parameters
    ----------
    amplitude : float
    omega : float, optional
        Angular frequency [rad/s] (default 1).
    phase : float, optional
        [rad].
    offset : float, optional
    """

    def __init__(
        self, amplitude: float, omega: float = 1.0, phase: float = 0.0, offset: float = 0.0
    ) -> None:
        self.amplitude, self.omega = float(amplitude), float(omega)
        self.phase, self.offset = float(phase), float(offset)
        self.bound = abs(self.amplitude) + abs(self.offset)

    def __call__(self, t: float) -> float:
        return self.amplitude * math.sin(self.omega * t + self.phase) + self.offset

    def describe(self) -> dict[str, Any]:
        return {"type": "sinusoid", "amplitude": self.amplitude, "omega": self.omega,
                "phase": self.phase, "offset": self.offset}


class Constant(Signal):
    """A constant value.

    Parameters
    ----------
    value : float
    """

    def __init__(self, value: float) -> None:
        self.value = float(value)
        self.bound = abs(self.value)

    def __call__(self, t: float) -> float:
        return self.value

    def describe(self) -> dict[str, Any]:
        return {"type": "constant", "value": self.value}


class BoundedNoise(Signal):
    """A seeded random signal with ``|w| <= bound``: uniform knots, linear in between.

    The knots are ``period`` apart and drawn from ``numpy.random.default_rng(seed)``, so the
    signal is a pure function of ``t`` and the seed (independent of the time step).

    Parameters
    ----------
    bound : float
        Amplitude bound.
    seed : int
        Seed of the knots.
    period : float, optional
        Knot spacing [s] (default 0.05): the signal's correlation time.
    """

    _CHUNK = 4096

    def __init__(self, bound: float, seed: int, period: float = 0.05) -> None:
        if not (bound >= 0.0 and math.isfinite(bound)):
            raise ModelError(f"BoundedNoise bound={bound}; expected a finite value >= 0")
        if not (period > 0.0 and math.isfinite(period)):
            raise ModelError(f"BoundedNoise period={period}; expected > 0")
        self.bound, self.seed, self.period = float(bound), int(seed), float(period)
        self._rng = np.random.default_rng(self.seed)
        self._knots = np.empty(0)

    def _ensure(self, n: int) -> None:
        while self._knots.shape[0] <= n:
            more = self._rng.uniform(-self.bound, self.bound, size=self._CHUNK)
            self._knots = np.concatenate([self._knots, more])

    def __call__(self, t: float) -> float:
        if t < 0.0:
            t = 0.0
        x = t / self.period
        i = int(x)
        self._ensure(i + 1)
        frac = x - i
        return float((1.0 - frac) * self._knots[i] + frac * self._knots[i + 1])

    def describe(self) -> dict[str, Any]:
        return {"type": "noise", "bound": self.bound, "seed": self.seed, "period": self.period}


DisturbanceSpec = (
    None | Mapping[str, Signal | Callable[[float], float]] | Callable[[float], np.ndarray]
)


# ---------------------------------------------------------------------- plant
class Plant:
    """A robot with Coulomb friction, unilateral springs and disturbances.

    Parameters
    ----------
    model : RobotModel
        The robot as it really is (the controller may believe another model).
    friction : CoulombFriction, optional
        Coulomb levels and viscous damping per joint.
    contacts : sequence of UnilateralSpring, optional
        One-sided springs on joints.
    disturbance : mapping or callable, optional
        Either ``{joint: signal}`` with signals of time (e.g. :class:`Sinusoid`), or one
        callable ``w(t) -> array (nv,)``.
    """

    def __init__(
        self,
        model: RobotModel,
        friction: CoulombFriction | None = None,
        contacts: Sequence[UnilateralSpring] = (),
        disturbance: DisturbanceSpec = None,
    ) -> None:
        self.model = model
        self.friction = friction
        self.alpha = model.joint_values(friction.alpha if friction else None, "friction alpha")
        self.viscous = model.joint_values(
            friction.viscous if friction else None, "friction viscous"
        )
        self._has_coulomb = bool(np.any(self.alpha > 0.0))
        self._coulomb = self.alpha > 0.0
        self._has_viscous = bool(np.any(self.viscous > 0.0))
        self.contacts = tuple(contacts)
        for c in self.contacts:
            if not isinstance(c, UnilateralSpring):
                raise ModelError(f"contacts: expected UnilateralSpring objects, got {c!r}")
        # contact joint positions: configuration index and velocity index (1-DOF joints)
        pm = model.pin_model
        self._contact_idx = []
        for c in self.contacts:
            iv = int(model.joint_indices([c.joint])[0])
            if model.joint_kinds[c.joint] == "continuous":
                raise ModelError(
                    f"UnilateralSpring on '{c.joint}': the joint is continuous; expected a "
                    "prismatic or revolute joint (a spring acts on a joint position)"
                )
            jid = pm.getJointId(c.joint)
            self._contact_idx.append((int(pm.joints[jid].idx_q), iv, c.k, c.d0))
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
    def n_contacts(self) -> int:
        """Number of unilateral springs."""
        return len(self.contacts)

    def contact_force(self, q: np.ndarray) -> np.ndarray:
        """Force of each unilateral spring at configuration ``q`` (eq. 4), >= 0.

        Parameters
        ----------
        q : numpy.ndarray, shape (nq,)

        Returns
        -------
        numpy.ndarray, shape (n_contacts,)
        """
        ql = q.tolist()
        return np.array(
            [k * (ql[iq] - d0) if ql[iq] >= d0 else 0.0 for iq, _, k, d0 in self._contact_idx]
        )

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

        The spring and the viscous damping are explicit.  A spring of stiffness ``k`` on a
        joint with inverse inertia ``(M^-1)_jj`` oscillates at ``omega = sqrt(k (M^-1)_jj)``;
        the step must keep ``h omega <= 0.5`` (the scheme is unstable beyond 2, and
        inaccurate well before).  Viscous damping needs ``h D_i (M^-1)_ii <= 0.5``.  Coulomb
        friction is implicit and sets no limit.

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
        Minv = dynamics.minverse(pm, pd, np.asarray(q, dtype=float))
        h = math.inf
        for _, iv, k, _ in self._contact_idx:
            omega = math.sqrt(k * Minv[iv, iv])
            h = min(h, 0.5 / omega)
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
            Spring forces at ``q``.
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
        if self._contact_idx:
            contact = self.contact_force(q)
            for i, (_, iv, _, _) in enumerate(self._contact_idx):
                ext[iv] -= contact[i]
        else:
            contact = _EMPTY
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
        if coulomb_step(v, a, Minv, self.alpha, float(h), self._coulomb, self._status,
                            v_next, fric, self._max_pivots) < 0:
            raise SolverError(
                f"friction solver did not converge in {self._max_pivots} pivots at q={q}"
            )
        return v_next, fric


_EMPTY = np.zeros(0)
