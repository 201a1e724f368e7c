r"""Several joint-space laws on disjoint joint groups, as one law with one RNEA."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from scara_pin.control import Law, LawState, LoweredController, LoweredLaw
from scara_pin.engines.layout import flat_layout
from scara_pin.engines.reference import ReferenceController
from scara_pin.engines.registry import law_kernel
from scara_pin.errors import ModelError
from scara_pin.jit import jit
from scara_pin.solvers.setvalued import implicit_switch_kernel

from .base import JointLaw
from .force import IntegralSlidingModeForce
from .sliding import SWITCH_SIGN, sample_clock_kernel, seen_inertia_kernel
from .tracker import SlidingModeTracker

__all__ = ["CoupledSwitching", "Stack", "coupled_switch_kernel"]


@law_kernel
@jit
def coupled_switch_kernel(t, T, q, v, M, Minv, ref, frame, p, ip, st, so, log, lo, work, a,
                          extra):  # pragma: no cover - compiled
    r"""The implicit switching of several sliding-mode laws on coupled joints, solved
    together: the kernel of :class:`CoupledSwitching`.

    The laws (earlier in the sample) gave their sliding variables ``s_U`` (read from the
    log channel ``s``), accelerations and feed-forward.  On the union ``U`` of their joints
    the switching solves one set-valued problem with the inertia ``U`` sees inside the
    whole controller, ``W_U = ((M^-1)_UU)^-1``,

    .. math::  W_U s^+ + T B \xi = W_U (I - T \Lambda) s + T \hat p, \qquad
               \xi \in \mathrm{Sgn}(s^+),

    exactly (:func:`scara_pin.solvers.setvalued.implicit_switch_kernel`), with the
    one-sample estimate ``p_hat`` on ``U``: neither law's prediction ignores the other's
    switching torque of the same sample.  ``ip = [n, estimate, U (n)]``,
    ``p = [beta (n), lam (n)]``; state ``t_last, s_prev, M_prev, xi_prev, p_hat, status``
    on ``U``; logs ``s`` (read), ``xi`` (written).
    """
    n = ip[0]
    U = ip[2:2 + n]
    nv = v.shape[0]
    s = work[0, :n]
    xi = work[1, :n]
    om = work[2, :n]
    for i in range(n):
        s[i] = log[lo[0] + U[i]]
        om[i] = 1.0 - T * p[n + i]
    has_prev = sample_clock_kernel(st, so[0], t, T)
    if has_prev < 0:
        return has_prev
    W = work[8 + nv:8 + nv + n, :n]
    if not seen_inertia_kernel(M, U, W, work[7]):
        for i in range(n):
            for k in range(n):
                W[i, k] = M[U[i], U[k]]
    s_prev = st[so[1]:so[1] + n]
    M_prev = st[so[2]:so[2] + n * n].reshape((n, n))
    xi_prev = st[so[3]:so[3] + n]
    Mb = work[8:8 + n, :n]
    beta = p[:n]
    if implicit_switch_kernel(np.ascontiguousarray(W), np.arange(n), s, s_prev, M_prev,
                              xi_prev, om, beta, T, ip[1] == 1 and has_prev == 1, False,
                              st[so[5]:so[5] + n], st[so[4]:so[4] + n], Mb, xi) < 0:
        return -1
    for i in range(n):
        s_prev[i] = s[i]
        xi_prev[i] = xi[i]
        for k in range(n):
            M_prev[i, k] = Mb[i, k]
        extra[U[i]] += -beta[i] * xi[i]
        log[lo[1] + U[i]] = xi[i]
    return 0


def _coupled(model: Any, groups: Sequence[np.ndarray], samples: int = 4) -> bool:
    """Whether the joint groups are inertially coupled (``M`` between them not zero) at
    seeded configurations within the limits: a structural property (the SCARA's d1 is
    decoupled at every configuration)."""
    rng = np.random.default_rng(0)
    lo, hi = model.position_limits
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    for _ in range(samples):
        M = model.mass_matrix(lo + (hi - lo) * rng.uniform(0.1, 0.9, model.nq))
        for a, ga in enumerate(groups):
            for gb in groups[a + 1:]:
                if np.any(M[np.ix_(ga, gb)] != 0.0):
                    return True
    return False


class CoupledSwitching(Law):
    """The implicit switching of a Stack's coupled sliding-mode laws, solved together.

    Made by :class:`Stack` when two or more of its laws are implicit sliding-mode laws
    with componentwise sign switching (the tracker with ``switching="sign"``, the integral
    force law) on inertially coupled joints; its kernel is
    :func:`coupled_switch_kernel`.

    Parameters
    ----------
    laws : sequence of SlidingLaw
        The coupled laws, in the stack's order.
    """

    def __init__(self, laws: Sequence[Any]) -> None:
        self.laws = tuple(laws)
        self.model = self.laws[0].model
        self.joint_idx = np.concatenate([law.joint_idx for law in self.laws]).astype(np.int64)
        self.beta = np.concatenate([law.beta for law in self.laws])
        self.lam = np.concatenate([law.lam for law in self.laws])
        self.estimate = all(law.disturbance_estimation for law in self.laws)
        n = len(self.joint_idx)
        nv = self.model.nv
        self.state_shapes = {"t_last": (), "s_prev": (n,), "M_prev": (n, n), "xi_prev": (n,),
                             "p_hat": (n,), "status": (n,)}
        self.log_shapes = {"s": (nv,), "xi": (nv,)}
        self.needs_period = True

    def initial_state(self, period: float) -> LawState:
        """Fresh memory on the union of the joints (no previous sample).

        Parameters
        ----------
        period : float

        Returns
        -------
        LawState
        """
        layout, size = flat_layout(self.state_shapes, "CoupledSwitching state")
        flat = np.zeros(size)
        state = LawState(period, {name: flat[off:off + (int(np.prod(shape)) if shape else 1)]
                                  .reshape(shape) for name, (off, shape) in layout.items()})
        state.flat = flat
        state["t_last"][()] = np.nan
        return state

    def lower_law(self) -> LoweredLaw:
        """The kernel (:func:`coupled_switch_kernel`) and its numbers.

        Returns
        -------
        LoweredLaw
        """
        n = len(self.joint_idx)
        ip = np.concatenate([[n, int(self.estimate)], self.joint_idx]).astype(np.int64)
        return LoweredLaw(self, coupled_switch_kernel, self.joint_idx,
                          np.concatenate([self.beta, self.lam]), ip, needs_mass=True)


class Stack(Law):
    """Several joint-space laws on disjoint joint groups, as one law.

    The laws' desired accelerations are gathered into one acceleration vector and one
    RNEA gives ``M a + C q̇ + g`` for all their joints at once, so the inertial coupling
    between the groups (``M_JR a_R``) is compensated too; each law then adds its own
    switching and feed-forward terms on its joints (their kernels' ``extra``).  Joints of
    no law get zero torque.

    The stack holds no state of its own: a run's state is the tuple of its laws' states,
    so the same law can be part of several stacks and runs.  Log channels of shape
    ``(nv,)`` are per joint and shared (each law writes its joints, NaN where no law
    does); other channels (``f_des``) are concatenated over the laws that declare them,
    in the stack's order.

    Parameters
    ----------
    controllers : sequence of JointLaw
        Laws of this package (tracker, force law, PD), all on the same model, with
        disjoint joints and compatible periods.
    """

    def __init__(self, controllers: Sequence[JointLaw]) -> None:
        controllers = tuple(controllers)
        if not controllers:
            raise ModelError("Stack needs at least one controller")
        for i, c in enumerate(controllers):
            if not isinstance(c, JointLaw):
                raise ModelError(
                    f"Stack: controllers[{i}] is a {type(c).__name__}; expected a joint-space "
                    "law of scara_pin.controllers (SlidingModeTracker, "
                    "IntegralSlidingModeForce, ComputedTorquePD)"
                )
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
        periods = {c.period for c in controllers if c.period is not None}
        if len(periods) > 1:
            raise ModelError(
                f"Stack: the laws are built for different periods {sorted(periods)}; "
                "expected one (or none, to take the run's)"
            )
        self.controllers = controllers
        self.model = model
        self.nq = model.nq
        self.nv = model.nv
        self.period = periods.pop() if periods else None
        self.needs_period = any(c.needs_period for c in controllers)
        self.joint_idx = np.array(sorted(seen), dtype=int)
        self.joint_names = tuple(model.joint_names[i] for i in self.joint_idx)
        self.tracked_joints = tuple(n for c in controllers for n in c.tracked_joints)
        self.switching_gains = {k: v for c in controllers for k, v in c.switching_gains.items()}
        shapes: dict[str, tuple[int, ...]] = {}
        self._slices: list[dict[str, slice]] = []  # where each law's stacked channels go
        for c in controllers:
            mine = {}
            for name, shape in c.log_shapes.items():
                if tuple(shape) == (self.nv,):
                    if shapes.setdefault(name, (self.nv,)) != (self.nv,):
                        raise ModelError(f"Stack: log channel '{name}' has two shapes")
                    continue
                if len(shape) != 1:
                    raise ModelError(
                        f"Stack: log channel '{name}' of {type(c).__name__} has shape "
                        f"{shape}; expected (nv,) or a 1-D shape to concatenate"
                    )
                start = shapes.get(name, (0,))[0]
                shapes[name] = (start + shape[0],)
                mine[name] = slice(start, start + shape[0])
            self._slices.append(mine)
        self.log_shapes = shapes
        # implicit sign-switching laws on coupled joints: their switching solved together
        grouped = [c for c in controllers
                   if getattr(c, "discretization", None) == "implicit" and (
                       isinstance(c, IntegralSlidingModeForce) or (
                           isinstance(c, SlidingModeTracker)
                           and c.switching_code == SWITCH_SIGN))]
        self.coupled = (CoupledSwitching(grouped) if len(grouped) >= 2 and _coupled(
            model, [c.joint_idx for c in grouped]) else None)

    def initial_state(self, period: float) -> LawState:
        """The laws' fresh states, and this run's workspace.

        Parameters
        ----------
        period : float

        Returns
        -------
        LawState
            With ``state.children``, one state per law.
        """
        state = LawState(period)
        state.children = tuple(c.initial_state(period) for c in self.controllers) + (
            () if self.coupled is None else (self.coupled.initial_state(period),))
        state.runner = None  # the reference engine's controller, made at the first sample
        return state

    def output(self, t: float, q: np.ndarray, v: np.ndarray, state: LawState,
               log: dict) -> np.ndarray:
        """The laws' kernels at one sample, assembled with one RNEA (reference engine).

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
            runner = state.runner = (ReferenceController(
                self.lower(), state.period, tuple(cs.flat for cs in state.children), log), log)
        return runner[0](t, q, v)

    def lower(self) -> LoweredController:
        """The stack as a controller of both engines: its laws' kernels, in order.

        Returns
        -------
        LoweredController
        """
        views = []
        for c, mine in zip(self.controllers, self._slices, strict=True):
            views.append({name: ((mine[name].start, mine[name].stop) if name in mine
                                 else (0, int(np.prod(shape))))
                          for name, shape in c.log_shapes.items()})
        group = self.coupled
        if group is None:
            laws = tuple(c.lower_law() for c in self.controllers)
        else:  # the coupled laws give s; the group, after them, their switching
            laws = (*(c.lower_law(deferred=True) if c in group.laws else c.lower_law()
                      for c in self.controllers), group.lower_law())
            views.append({"s": (0, self.nv), "xi": (0, self.nv)})
        return LoweredController(self.model, laws, dict(self.log_shapes), tuple(views))

    def describe(self) -> list[dict[str, Any]]:
        """Descriptions of the stacked laws.

        Returns
        -------
        list of dict
        """
        return [c.describe() for c in self.controllers]
