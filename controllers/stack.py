r"""Several joint-space laws on disjoint joint groups, as one law with one RNEA."""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from typing import Any

import numpy as np

from scara_pin.control import Law, LawState, LoweredController, LoweredLaw
from scara_pin.engines.layout import flat_layout
from scara_pin.engines.reference import ReferenceController
from scara_pin.engines.registry import law_kernel
from scara_pin.errors import ModelError
from scara_pin.jit import jit
from scara_pin.solvers.setvalued import implicit_switch_kernel, norm_kernel, sgn_kernel

from .base import JointLaw
from .force import IntegralSlidingModeForce
from .sliding import SWITCH_UNIT, sample_clock_kernel, seen_inertia_kernel
from .super_twisting import SuperTwistingLaw
from .tracker import SlidingModeTracker
from .twisting import TwistingTracker

__all__ = ["CoupledSwitching", "Stack", "coupled_switch_kernel"]


@jit
def _one_unit_block(W, r, c, lo, hi, x, xi):  # pragma: no cover - compiled
    """``W x + c o xi = r`` with one unit-vector block ``[lo, hi)`` and every other entry
    a one-dimensional sign, solved exactly: each other entry is either at rest
    (``x_k = 0``, ``|xi_k| <= 1``) or moving (``xi_k = +-1``); for each of the ``3^m``
    cases the block is solved on the Schur complement (:func:`norm_kernel`) and the case
    that is consistent is the solution (it is unique: the problem is strongly monotone).
    Returns 0, or -1 when no case is (a solve that did not converge)."""
    n = x.shape[0]
    others = np.empty(n - (hi - lo), dtype=np.int64)
    j = 0
    for i in range(n):
        if i < lo or i >= hi:
            others[j] = i
            j += 1
    m = others.shape[0]
    nb = hi - lo
    state = np.zeros(m, dtype=np.int64)  # 0 at rest, 1 moving up, 2 moving down
    for _case in range(3**m):
        moving = 0
        for k in range(m):
            if state[k] != 0:
                moving += 1
        mv = np.empty(moving, dtype=np.int64)
        sig = np.empty(moving)
        j = 0
        for k in range(m):
            if state[k] != 0:
                mv[j] = others[k]
                sig[j] = 1.0 if state[k] == 1 else -1.0
                j += 1
        # the moving entries eliminated: x_mv = W_mm^-1 (r_m - c_m sig - W_mb x_b)
        A = np.empty((nb, nb))
        rhs = np.empty(nb)
        for i in range(nb):
            rhs[i] = r[lo + i]
            for k in range(nb):
                A[i, k] = W[lo + i, lo + k]
        if moving > 0:
            Wmm = np.empty((moving, moving))
            Wmb = np.empty((moving, nb))
            rm = np.empty(moving)
            for a_ in range(moving):
                rm[a_] = r[mv[a_]] - c[mv[a_]] * sig[a_]
                for b_ in range(moving):
                    Wmm[a_, b_] = W[mv[a_], mv[b_]]
                for k in range(nb):
                    Wmb[a_, k] = W[mv[a_], lo + k]
            X = np.linalg.solve(Wmm, Wmb)  # W_mm^-1 W_mb
            y = np.linalg.solve(Wmm, rm)
            for i in range(nb):
                for a_ in range(moving):
                    rhs[i] -= W[lo + i, mv[a_]] * y[a_]
                    for k in range(nb):
                        A[i, k] -= W[lo + i, mv[a_]] * X[a_, k]
        xb = np.empty(nb)
        xib = np.empty(nb)
        ok = norm_kernel(np.ascontiguousarray(0.5 * (A + A.T)), rhs, c[lo:hi].copy(), xb,
                         xib, 1e-14, 100) >= 0
        if ok:
            for i in range(n):
                x[i] = 0.0
            for i in range(nb):
                x[lo + i] = xb[i]
                xi[lo + i] = xib[i]
            if moving > 0:
                xm = y - X @ xb
                for a_ in range(moving):
                    x[mv[a_]] = xm[a_]
                    xi[mv[a_]] = sig[a_]
                    if sig[a_] * xm[a_] < 0.0:
                        ok = False
            for k in range(m):  # the entries at rest: their multiplier within [-1, 1]
                if state[k] == 0:
                    i = others[k]
                    acc = r[i]
                    for jj in range(n):
                        acc -= W[i, jj] * x[jj]
                    xi[i] = acc / c[i]
                    if abs(xi[i]) > 1.0 + 1e-12:
                        ok = False
                    xi[i] = min(1.0, max(-1.0, xi[i]))
        if ok:
            return 0
        k = 0  # the next case
        while k < m:
            state[k] += 1
            if state[k] < 3:
                break
            state[k] = 0
            k += 1
    return -1


@jit
def _blocks_gauss_seidel(W, r, c, starts, unit, status, x, xi):  # pragma: no cover
    """``W x + c o xi = r`` with ``xi`` in each block's set (the unit vector of the block,
    or componentwise sign), by exact block solves in turn until ``x`` stops changing
    (block coordinate descent on a strongly convex problem).  Returns the sweeps used, or
    -1 without convergence."""
    n = x.shape[0]
    nb = starts.shape[0] - 1
    for sweep in range(2000):
        change = 0.0
        size = 0.0
        for bi in range(nb):
            lo, hi = starts[bi], starts[bi + 1]
            m = hi - lo
            Wbb = np.empty((m, m))
            rhs = np.empty(m)
            cb = np.empty(m)
            for i in range(m):
                acc = r[lo + i]
                for j in range(n):
                    if j < lo or j >= hi:
                        acc -= W[lo + i, j] * x[j]
                rhs[i] = acc
                cb[i] = c[lo + i]
                for k in range(m):
                    Wbb[i, k] = W[lo + i, lo + k]
            xb = np.empty(m)
            xib = np.empty(m)
            if unit[bi]:
                code = norm_kernel(Wbb, rhs, cb, xb, xib, 1e-14, 100)
            else:
                code = sgn_kernel(Wbb, rhs, cb, status[lo:hi], xb, xib, 10 * m + 20)
            if code < 0:
                return -1
            for i in range(m):
                change = max(change, abs(xb[i] - x[lo + i]))
                size = max(size, abs(xb[i]))
                x[lo + i] = xb[i]
                xi[lo + i] = xib[i]
        if sweep > 0 and change <= 1e-13 * (1.0 + size):
            return sweep + 1
    return -1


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
               \xi \in \Xi_1(s^+_1) \times \dots \times \Xi_m(s^+_m),

    each law's block keeping its own set (the sign componentwise, or the unit vector of
    the block), with the one-sample estimate ``p_hat`` on ``U``: neither law's prediction
    ignores the other's switching torque of the same sample.  All signs: one exact solve
    (:func:`scara_pin.solvers.setvalued.implicit_switch_kernel`); one unit-vector block
    with one-dimensional signs (a tracker and force laws): exact, by cases
    (:func:`_one_unit_block`); otherwise exact block solves in turn until the solution
    stops changing.
    ``ip = [n, estimate, blocks, U (n), block starts (blocks + 1), unit (blocks)]``,
    ``p = [beta (n), lam (n)]``; state ``t_last, s_prev, M_prev, xi_prev, p_hat,
    status`` on ``U``; logs ``s`` (read), ``xi`` (written).
    """
    n = ip[0]
    nb = ip[2]
    U = ip[3:3 + n]
    starts = ip[3 + n:4 + n + nb]
    unit = ip[4 + n + nb:4 + n + 2 * nb]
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
    Wc = np.ascontiguousarray(W)
    s_prev = st[so[1]:so[1] + n]
    M_prev = st[so[2]:so[2] + n * n].reshape((n, n))
    xi_prev = st[so[3]:so[3] + n]
    p_hat = st[so[4]:so[4] + n]
    status = st[so[5]:so[5] + n]
    Mb = work[8:8 + n, :n]
    beta = p[:n]
    use = ip[1] == 1 and has_prev == 1
    any_unit = False
    for bi in range(nb):
        any_unit = any_unit or unit[bi] == 1
    if not any_unit:
        if implicit_switch_kernel(Wc, np.arange(n), s, s_prev, M_prev, xi_prev, om, beta, T,
                                  use, False, status, p_hat, Mb, xi, work[3:6]) < 0:
            return -1
    else:
        if use:  # the last sample's residual, as implicit_switch_kernel's
            for i in range(n):
                acc = 0.0
                for j in range(n):
                    acc += M_prev[i, j] * (s[j] - om[j] * s_prev[j])
                p_hat[i] = acc / T + beta[i] * xi_prev[i]
        r = np.empty(n)
        c = np.empty(n)
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += Wc[i, j] * om[j] * s[j]
            r[i] = acc + T * p_hat[i]
            c[i] = T * beta[i]
        x = np.zeros(n)
        lone = -1  # the unit-vector block, when it is the only block of size > 1
        for bi in range(nb):
            if starts[bi + 1] - starts[bi] > 1:
                lone = bi if (lone == -1 and unit[bi] == 1) else -2
        if lone >= 0 and n - (starts[lone + 1] - starts[lone]) <= 4:
            if _one_unit_block(Wc, r, c, starts[lone], starts[lone + 1], x, xi) < 0:
                return -1
        elif _blocks_gauss_seidel(Wc, r, c, starts, unit == 1, status, x, xi) < 0:
            return -1
        for i in range(n):
            for k in range(n):
                Mb[i, k] = Wc[i, k]
    for i in range(n):
        s_prev[i] = s[i]
        xi_prev[i] = xi[i]
        for k in range(n):
            M_prev[i, k] = Mb[i, k]
        extra[U[i]] += -beta[i] * xi[i]
        log[lo[1] + U[i]] = xi[i]
    return 0


#: What :func:`_coupled` found, by the model (its id, and a weak reference to know it is
#: the same object) and the groups: a sweep builds a Stack on one model for every sample.
_COUPLED: dict[tuple[Any, ...], tuple[weakref.ref, bool]] = {}
_COUPLED_KEEP = 64


def _coupled(model: Any, groups: Sequence[np.ndarray], samples: int = 4) -> bool:
    """Whether the joint groups are inertially coupled (``M`` between them not zero) at
    seeded configurations within the limits: a structural property (the SCARA's d1 is
    decoupled at every configuration), found once for a model and groups."""
    key = (id(model), tuple(tuple(int(i) for i in g) for g in groups), samples)
    hit = _COUPLED.get(key)
    if hit is not None and hit[0]() is model:
        return hit[1]
    found = _probe_coupled(model, groups, samples)
    try:
        ref = weakref.ref(model)
    except TypeError:  # a model that cannot be referenced weakly: not kept
        return found
    _COUPLED[key] = (ref, found)
    while len(_COUPLED) > _COUPLED_KEEP:
        _COUPLED.pop(next(iter(_COUPLED)))
    return found


def _probe_coupled(model: Any, groups: Sequence[np.ndarray], samples: int) -> bool:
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
    (trackers, integral force laws) on inertially coupled joints; its kernel is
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
        state = LawState(period, {name: flat[off:off + math.prod(shape)]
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
        sizes = [law.n for law in self.laws]
        starts = np.concatenate([[0], np.cumsum(sizes)])
        unit = [int(law.switching_code == SWITCH_UNIT and law.n > 1) for law in self.laws]
        ip = np.concatenate([[n, int(self.estimate), len(self.laws)], self.joint_idx, starts,
                             unit]).astype(np.int64)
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
                   if getattr(c, "discretization", None) == "implicit"
                   and isinstance(c, IntegralSlidingModeForce | SlidingModeTracker)]
        self.coupled = (CoupledSwitching(grouped) if len(grouped) >= 2 and _coupled(
            model, [c.joint_idx for c in grouped]) else None)
        # a second-order law predicts with the inertia its joints see (W_J); solving it
        # together with other sliding laws on coupled joints is not implemented: refused
        twisting = [c for c in controllers
                    if isinstance(c, SuperTwistingLaw | TwistingTracker)]
        sliding = grouped + twisting
        for c in twisting:
            for other in sliding:
                if other is not c and _coupled(model, [c.joint_idx, other.joint_idx]):
                    raise ModelError(
                        f"Stack: the second-order law {type(c).__name__} on "
                        f"{list(c.joint_names)} is "
                        f"inertially coupled to {type(other).__name__} on "
                        f"{list(other.joint_names)}; expected decoupled joint groups (a "
                        "joint solve of coupled second-order laws is not implemented): put "
                        "the coupled joints in one second-order law")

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
                                 else (0, int(math.prod(shape))))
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
