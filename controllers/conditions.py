r"""Sliding conditions of the paper's Section III, and a sharper one, checked for gains.

For the tracker on joints J with ``|w_i| <= A_i`` and Coulomb levels ``alpha_i <= B_i``:

* **paper (Section III-B)**: ``lambda_min(M^-1) lambda_min(beta) >
  lambda_max(M^-1) sum_i (A_i + B_i)``, evaluated along the desired trajectory.  It is
  very conservative: for the SCARA, M's eigenvalues span four decades (I3 is tiny).
* **equivalent control**: in sliding, ``beta xi_eq = p`` must hold for the perturbation
  ``p = w - F``, so the switching set must contain every admissible ``p``: for the unit
  vector ``sqrt(sum ((A_i+B_i)/beta_i)^2) <= 1``; for the sign law
  ``max (A_i+B_i)/beta_i <= 1``.  This is necessary and sufficient for the ideal sliding
  mode to persist, independently of M.
* **force (Section III-C)**: ``beta_4 > A_4 + B_4``.
* **super-twisting** (:mod:`scara_pin.controllers.super_twisting`): with the perturbation
  in the units of ``ds/dt``, ``phi = W_J^-1 p``, and ``|d phi_i/dt| <= L_i``, where
  ``L_i = max_t sum_k |(W_J^-1)_ik| R_k + |d(W_J^-1)_ik/dt| (A_k + B_k)`` along the
  trajectory (``|dw_k/dt| <= R_k``, ``bounds["disturbance_rate"]``): Levant's
  recommended gains ``lambda1 >= 1.5 sqrt(L)``, ``lambda2 >= 1.1 L`` (Levant 1998);
  Levant's sufficient condition ``lambda2 > L``,
  ``lambda1^2 >= 4 L (lambda2 + L) / (lambda2 - L)`` (Levant 1993, 1998); and a
  sufficient Lyapunov condition: the quadratic form of Moreno & Osorio (2012) in
  ``zeta = (|s|^(1/2) sgn(s), nu + phi)`` has ``dzeta/dt = (A zeta + B rho) / |zeta_1|``
  with ``A = [[-lambda1/2, 1/2], [-lambda2, 0]]``, ``B = e_2`` and
  ``|rho| <= L |zeta_1|``; by the S-procedure and the KYP lemma a strict quadratic
  Lyapunov function exists iff ``L ||C (sI - A)^-1 B||_inf < 1``, ``C = e_1^T``; here
  ``C (sI - A)^-1 B = 1 / (2 s^2 + lambda1 s + lambda2)``, so the condition reads
  ``min_w |lambda2 - 2 w^2 + i lambda1 w| > L``: ``lambda1 sqrt(lambda2/2 -
  lambda1^2/16) > L`` when ``lambda2 > lambda1^2/4``, else ``lambda2 > L``.  Coulomb
  friction is not Lipschitz: each reversal of a joint's velocity is a jump of up to
  ``|W_J^-1| 2 B`` in ``phi``, outside all three; the report says so (a note) and gives
  the time ``nu`` takes to absorb such a jump, ``|W_J^-1| 2 B / lambda2``.
* **twisting** (:mod:`scara_pin.controllers.twisting`): with the perturbation bounded,
  ``|phi_i| <= C_i = max_t sum_k |(W_J^-1)_ik| (A_k + B_k)`` (Coulomb friction
  included: the twisting algorithm needs no rate bound), Levant's (1993) conditions for
  ``d2 sigma/dt2 = u + phi``: ``r2 > C`` and ``r1 - r2 > C``.
* **reaching time (13)**: ``t_f = sqrt(V(0)) / (lambda_min(M^-1) lambda_min(beta)
  - lambda_max(M^-1) sum (A_i+B_i))`` from the initial state; infinite (no bound) when the
  denominator is not positive.  The paper's sums run over i = 1, 2 in (12)-(13) but over
  1..3 above them; all tracked joints are used here (erratum).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, MutableMapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from scara_pin.model import RobotModel

from .force import IntegralSlidingModeForce
from .stack import Stack
from .super_twisting import SuperTwistingLaw, SuperTwistingTracker
from .tracker import SlidingModeTracker
from .twisting import TwistingTracker

__all__ = ["MEMO_KEEP", "Check", "SlidingReport", "check_sliding_conditions",
           "super_twisting_bound", "super_twisting_margins"]


@dataclass
class Check:
    """One condition: whether it holds and by how much.

    Attributes
    ----------
    name : str
    holds : bool
    margin : float
        Positive when it holds (same units as the condition's left-hand side).
    detail : str
        The numbers compared.
    """

    name: str
    holds: bool
    margin: float
    detail: str


@dataclass
class SlidingReport:
    """All checks for a controller, plus the reaching-time bound.

    Attributes
    ----------
    checks : list of Check
    reaching_time_bound : float
        Bound (13) on the reaching time of the tracker [s] (inf when it gives none).
    notes : list of str
        What the checks do not cover (Coulomb friction under a super-twisting law).
    """

    checks: list[Check] = field(default_factory=list)
    reaching_time_bound: float = math.inf
    notes: list[str] = field(default_factory=list)

    @property
    def all_hold(self) -> bool:
        """True if every check holds."""
        return all(c.holds for c in self.checks)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form (inf as None).

        Returns
        -------
        dict
        """
        rtb = self.reaching_time_bound
        out = {
            "checks": [
                # its fields are numbers and text: a copy of them is what asdict gives
                {**vars(c), "margin": c.margin if math.isfinite(c.margin) else None}
                for c in self.checks
            ],
            "reaching_time_bound": rtb if math.isfinite(rtb) else None,
        }
        if self.notes:
            out["notes"] = list(self.notes)
        return out

    def table(self) -> str:
        """A short text table, one line per check.

        Returns
        -------
        str
        """
        lines = []
        for c in self.checks:
            flag = "holds" if c.holds else "FAILS"
            lines.append(f"{c.name:<34} {flag:<6} margin {c.margin:+.4g}   {c.detail}")
        lines.append(f"{'reaching-time bound (13)':<34} {self.reaching_time_bound:.4g} s")
        lines.extend(f"note: {n}" for n in self.notes)
        return "\n".join(lines)


def check_sliding_conditions(
    model: RobotModel,
    controller: Any,
    bounds: Mapping[str, Any],
    trajectory: Any = None,
    *,
    q0: Sequence[float] | None = None,
    v0: Sequence[float] | None = None,
    t0: float = 0.0,
    horizon: float = 2 * math.pi,
    samples: int = 64,
    memo: MutableMapping[Any, Any] | None = None,
) -> SlidingReport:
    """Check the paper's sliding conditions and the equivalent-control condition.

    Parameters
    ----------
    model : RobotModel
        The model the conditions are evaluated with (M(q) along the trajectory).
    controller : SlidingModeTracker, IntegralSlidingModeForce or Stack
        The laws and their gains.
    bounds : mapping
        ``{"disturbance": A, "friction": B}``, each per joint (a sequence of nv values or a
        {joint: value} mapping): ``|w_i| <= A_i``, Coulomb level ``alpha_i <= B_i``; and,
        for the super-twisting laws, ``"disturbance_rate"``: ``|dw_i/dt| <= R_i``
        (default: 0, a constant disturbance).
    trajectory : Trajectory, optional
        Where to evaluate M(q) (default: the tracker's own trajectory).
    q0, v0 : sequence of float, optional
        Initial configuration (nq,) and velocity (nv,) for the reaching-time bound
        (default: on the trajectory at ``t0``); ``q0`` also gives the positions of the
        joints the tracker does not move along the trajectory (default: neutral).
    t0 : float, optional
        Initial time.
    horizon : float, optional
        Time span sampled along the trajectory [s].
    samples : int, optional
        Number of samples along it.
    memo : mutable mapping, optional
        Where the part of the checks that no gain changes is kept between calls: what
        the laws' joints see of the inertia along a trajectory (the mass matrix at each
        sample, its inverses and eigenvalues: nearly all of the time of a check), by the
        model (the same object: a model changed in place is the caller's to forget), the
        joints, the trajectory's numbers (of a trajectory made by a constructor of
        :class:`~scara_pin.controllers.Trajectory`; another is computed each time), the
        positions, bounds and samples.  A sweep of gains then computes it once; the
        report is the same, number for number.  The most recent entries are kept
        (:data:`MEMO_KEEP`).

    Returns
    -------
    SlidingReport
    """
    A = model.joint_values(bounds.get("disturbance"), "bounds['disturbance']")
    B = model.joint_values(bounds.get("friction"), "bounds['friction']")
    R = (model.joint_values(bounds["disturbance_rate"], "bounds['disturbance_rate']")
         if bounds.get("disturbance_rate") is not None else np.zeros(model.nv))
    laws = controller.controllers if isinstance(controller, Stack) else (controller,)
    report = SlidingReport()
    reach = []
    for law in laws:
        if isinstance(law, SlidingModeTracker):
            reach.append(_check_tracker(model, law, A, B, trajectory or law.trajectory, q0,
                                        v0, t0, horizon, samples, report, memo))
        elif isinstance(law, TwistingTracker):
            _check_twisting(model, law, A, B, trajectory, q0, t0, horizon, samples, report,
                            memo)
        elif isinstance(law, SuperTwistingLaw):
            _check_super_twisting(model, law, A, B, R, trajectory, q0, t0, horizon, samples,
                                  report, memo)
        elif isinstance(law, IntegralSlidingModeForce):
            j = law.joint_idx[0]
            beta, need = float(law.beta[0]), A[j] + B[j]
            report.checks.append(Check(
                f"force beta > A+B ({law.joint})", beta > need, beta - need,
                f"beta={beta:.4g}, A+B={need:.4g}",
            ))
    report.reaching_time_bound = max(reach) if reach else math.inf
    return report


#: Entries a ``memo`` of :func:`check_sliding_conditions` keeps (the most recent).
MEMO_KEEP = 64


def _trajectory_key(trajectory: Any) -> tuple[Any, ...] | None:
    """A trajectory by its numbers (one made by a constructor), else None (not kept)."""
    low = getattr(trajectory, "_lowered", None)
    if low is None:
        return None
    return (low.kernel, np.asarray(low.data, dtype=float).tobytes(), int(low.size))


def _remembered(memo: MutableMapping[Any, Any] | None, model: RobotModel,
                key: tuple[Any, ...], compute: Callable[[], Any]) -> Any:
    """``compute()``, or what it gave for this model and key before (``memo``).

    ``key``'s arrays count by their numbers; a key holding None (a trajectory that has no
    numbers to be known by) is computed each time.
    """
    if memo is None or any(part is None for part in key):
        return compute()
    full = (id(model), *(np.asarray(part, dtype=float).tobytes()
                         if isinstance(part, np.ndarray) else part for part in key))
    hit = memo.get(full)
    if hit is not None and hit[0] is model:  # the model itself, not one at its address
        return hit[1]
    value = compute()
    memo[full] = (model, value)
    while len(memo) > MEMO_KEEP:
        memo.pop(next(iter(memo)))
    return value


def _tracker_profile(model: RobotModel, idx: np.ndarray, trajectory: Any, pos: np.ndarray,
                     times: np.ndarray) -> tuple[list[Any], list[Any], float]:
    """Along the trajectory: the least and largest eigenvalues of ``(M^-1)_JJ`` at each
    time, and the largest ``M_JJ / W_J`` (the tracked joints' positions set in ``pos``: a
    continuous joint's angle is cos, sin in q)."""
    pos = pos.copy()
    lows, highs = [], []
    coupling = 1.0
    for t in times:
        qd, _, _ = trajectory(float(t))
        pos[idx] = qd
        q = model.configuration(pos)
        M = model.mass_matrix(q)
        # what the tracked joints see inside the whole controller: (M^-1)_JJ = W_J^-1
        # (controllers.sliding.seen_inertia_kernel); inv(M_JJ) when they are decoupled
        Minv = np.linalg.inv(M)[np.ix_(idx, idx)] if len(idx) < model.nv and np.any(
            np.delete(M[idx], idx, axis=1)) else np.linalg.inv(M[np.ix_(idx, idx)])
        eig = np.linalg.eigvalsh(0.5 * (Minv + Minv.T))
        lows.append(eig[0])
        highs.append(eig[-1])
        W = np.linalg.inv(Minv)  # the seen inertia W_J
        coupling = max(coupling, float(np.max(np.diag(M)[idx] / np.diag(W))))
    return lows, highs, coupling


def _check_tracker(model, law, A, B, trajectory, q0, v0, t0, horizon, samples, report,
                   memo=None) -> float:
    idx = law.joint_idx
    names = ",".join(law.joint_names)
    beta = law.beta
    need = A[idx] + B[idx]
    # the paper's eigenvalue condition, worst case along the trajectory
    pos = model.joint_positions(model.neutral() if q0 is None else q0)
    times = np.linspace(t0, t0 + horizon, samples)
    lows, highs, coupling = _remembered(
        memo, model, ("tracker", idx, _trajectory_key(trajectory), pos, times),
        lambda: _tracker_profile(model, idx, trajectory, pos, times))
    worst = math.inf
    lam_min_all, lam_max_all = math.inf, 0.0
    beta_min, need_sum = beta.min(), need.sum()  # once, not at each of the samples
    for low, high in zip(lows, highs, strict=True):
        lam_min_all, lam_max_all = min(lam_min_all, low), max(lam_max_all, high)
        worst = min(worst, low * beta_min - high * need_sum)
    report.checks.append(Check(
        f"paper eigenvalue condition ({names})", bool(worst > 0), float(worst),
        f"lambda((M^-1)_JJ) in [{lam_min_all:.3g}, {lam_max_all:.3g}], min beta="
        f"{beta.min():.3g}, sum(A+B)={need.sum():.3g}",
    ))
    if coupling > 1.05:
        # M_JJ / W_J on the diagonal: how much lighter the joints are inside the whole
        # controller than alone.  The implicit law predicts with W_J; the explicit one's
        # sampled switching moves s by T beta / W_J a sample, that many times what the
        # joint alone would see
        explicit = law.discretization == "explicit"
        holds = not (explicit and coupling > 2.0)
        report.checks.append(Check(
            f"coupling ({names})", holds, 2.0 - coupling if explicit else 1.0,
            f"M_JJ / W_J up to {coupling:.3g} (the other joints' inertia): "
            + ("the explicit law's chattering is that many times a decoupled joint's, "
               "bound to chatter" if not holds else
               "the implicit law predicts with W_J" if not explicit else
               "the explicit law's chattering grows by that factor"),
        ))
    ratio = need / beta
    if law.switching == "unit_vector":
        val = float(np.sqrt(np.sum(ratio**2)))
        label = "||(A+B)/beta||_2"
    else:
        val = float(np.max(ratio))
        label = "max (A+B)/beta"
    report.checks.append(Check(
        f"equivalent control ({law.switching}, {names})", bool(val <= 1.0), 1.0 - val,
        f"{label} = {val:.4g} (must be <= 1)",
    ))
    # reaching-time bound (13) from the initial state
    vi = np.zeros(model.nv) if v0 is None else np.asarray(v0, dtype=float)
    if q0 is None:
        qd, vd, _ = trajectory(t0)
        pos[idx], vi[idx] = qd, vd
        qi = model.configuration(pos)
    else:
        qi = np.asarray(q0, dtype=float)
    s0 = law.sliding_variable(t0, qi, vi)
    return math.sqrt(float(s0 @ s0)) / worst if worst > 0 else math.inf


def super_twisting_margins(lambda1: float, lambda2: float, L: float) -> dict[str, float]:
    """The three super-twisting conditions for one component, as margins (> 0: holds).

    Parameters
    ----------
    lambda1, lambda2 : float
        The gains.
    L : float
        Bound on the rate of the perturbation in the units of ``ds/dt`` (>= 0).

    Returns
    -------
    dict of str to float
        ``levant_choice``: ``min(lambda1 / (1.5 sqrt L), lambda2 / (1.1 L)) - 1``;
        ``levant``: ``min(lambda2 / L, lambda1^2 (lambda2 - L) / (4 L (lambda2 + L)))
        - 1``; ``lyapunov``: ``min_w |lambda2 - 2 w^2 + i lambda1 w| / L - 1`` (module
        docstring).  ``inf`` when ``L = 0``.
    """
    if L <= 0.0:
        return {"levant_choice": math.inf, "levant": math.inf, "lyapunov": math.inf}
    choice = min(lambda1 / (1.5 * math.sqrt(L)), lambda2 / (1.1 * L)) - 1.0
    levant = (min(lambda2 / L, lambda1**2 * (lambda2 - L) / (4.0 * L * (lambda2 + L))) - 1.0
              if lambda2 > L else lambda2 / L - 1.0)
    x = lambda2 / 2.0 - lambda1**2 / 8.0  # the squared frequency of the minimum
    fmin = (lambda1**2 * lambda2 / 2.0 - lambda1**4 / 16.0) if x > 0.0 else lambda2**2
    return {"levant_choice": choice, "levant": levant,
            "lyapunov": math.sqrt(max(fmin, 0.0)) / L - 1.0}


def _seen_inverse(model: RobotModel, idx: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``(M^-1)_JJ = W_J^-1`` at ``q`` (inv(M_JJ) when J is decoupled from the others)."""
    M = model.mass_matrix(q)
    if len(idx) < model.nv and np.any(np.delete(M[idx], idx, axis=1)):
        return np.linalg.inv(M)[np.ix_(idx, idx)]
    return np.linalg.inv(M[np.ix_(idx, idx)])


def super_twisting_bound(model: RobotModel, law: Any, A: np.ndarray, B: np.ndarray,
                         R: np.ndarray, trajectory: Any = None, *,
                         q0: Sequence[float] | None = None, t0: float = 0.0,
                         horizon: float = 2 * math.pi,
                         samples: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """The perturbation's rate bound ``L`` a super-twisting law sees, and its friction jump.

    ``L_i = max_t sum_k |(W_J^-1)_ik| R_k + |d(W_J^-1)_ik/dt| (A_k + B_k)`` along the
    trajectory (a force law: at its desired position), in the units of ``ds/dt`` (the
    module docstring); the jump is ``|W_J^-1| 2B``, what a velocity reversal adds at once
    (Coulomb friction is not Lipschitz).

    Parameters
    ----------
    model : RobotModel
    law : SuperTwistingTracker or SuperTwistingForce
    A, B, R : numpy.ndarray, shape (nv,)
        Disturbance, Coulomb level and disturbance-rate bounds per joint.
    trajectory : Trajectory, optional
        Where to evaluate M(q) (default: the tracker's own).
    q0 : sequence of float, optional
        Positions of the joints the law does not move (default: neutral).
    t0, horizon : float, optional
        The time span sampled [s].
    samples : int, optional
        Number of samples along it.

    Returns
    -------
    L, jumps : numpy.ndarray, shape (n,)
        Per joint of the law.
    """
    idx = law.joint_idx
    pos = model.joint_positions(model.neutral() if q0 is None else q0)
    if isinstance(law, SuperTwistingTracker):
        traj = trajectory or law.trajectory
        times = np.linspace(t0, t0 + horizon, samples)
    else:  # a force law holds its joint at d_desired
        traj, times = None, np.array([t0])
        pos[idx] = law.d_desired
    h = 1e-4
    L = np.zeros(law.n)
    jumps = np.zeros(law.n)
    for t in times:
        inv = []
        for dt in (-h, 0.0, h):
            if traj is not None:
                pos[idx] = traj(float(t + dt))[0]
            inv.append(_seen_inverse(model, idx, model.configuration(pos)))
        rate = (inv[2] - inv[0]) / (2.0 * h)  # d(W^-1)/dt along the trajectory
        L = np.maximum(L, np.abs(inv[1]) @ R[idx] + np.abs(rate) @ (A[idx] + B[idx]))
        jumps = np.maximum(jumps, np.abs(inv[1]) @ (2.0 * B[idx]))
    return L, jumps


def _check_super_twisting(model, law, A, B, R, trajectory, q0, t0, horizon, samples,
                          report, memo=None) -> None:
    names = ",".join(law.joint_names)
    if isinstance(law, SuperTwistingTracker):  # what the bound reads of the law
        where = _trajectory_key(trajectory or law.trajectory)
    else:
        where = ("force", float(law.d_desired))
    pos = model.joint_positions(model.neutral() if q0 is None else q0)
    L, jumps = _remembered(
        memo, model, ("super-twisting", type(law).__name__, law.joint_idx, where, pos, A, B,
                      R, float(t0), float(horizon), int(samples)),
        lambda: super_twisting_bound(model, law, A, B, R, trajectory, q0=q0, t0=t0,
                                     horizon=horizon, samples=samples))
    margins = [super_twisting_margins(float(a), float(b), float(c))
               for a, b, c in zip(law.lambda1, law.lambda2, L, strict=True)]
    need1 = 1.5 * np.sqrt(L)
    for key, label, detail in (
        ("levant_choice", "Levant's gains",
         f"L={_fmt(L)}, lambda1={_fmt(law.lambda1)} (>= 1.5 sqrt L = {_fmt(need1)}), "
         f"lambda2={_fmt(law.lambda2)} (>= 1.1 L = {_fmt(1.1 * L)})"),
        ("levant", "Levant's condition",
         "lambda2 > L and lambda1^2 >= 4 L (lambda2 + L) / (lambda2 - L)"),
        ("lyapunov", "Lyapunov (Moreno-Osorio)",
         "min_w |lambda2 - 2 w^2 + i lambda1 w| > L"),
    ):
        m = min(mg[key] for mg in margins)
        report.checks.append(Check(f"super-twisting {label} ({names})", bool(m > 0.0),
                                   float(m), detail))
    if np.any(jumps > 0.0):
        report.notes.append(
            f"super-twisting ({names}): Coulomb friction is not Lipschitz; a velocity "
            f"reversal jumps phi by up to |W^-1| 2B = {_fmt(jumps)} (ds/dt units), outside "
            f"the conditions above; nu absorbs such a jump in |W^-1| 2B / lambda2 = "
            f"{_fmt(jumps / law.lambda2)} s")


def _twisting_bound(model, idx, A, B, traj, pos, times) -> np.ndarray:
    """``C = max_t sum_k |(W_J^-1)_ik| (A_k + B_k)`` along the trajectory."""
    pos = pos.copy()
    C = np.zeros(len(idx))
    for t in times:
        pos[idx] = traj(float(t))[0]
        C = np.maximum(C, np.abs(_seen_inverse(model, idx, model.configuration(pos)))
                       @ (A[idx] + B[idx]))
    return C


def _check_twisting(model, law, A, B, trajectory, q0, t0, horizon, samples, report,
                    memo=None) -> None:
    idx = law.joint_idx
    pos = model.joint_positions(model.neutral() if q0 is None else q0)
    traj = trajectory or law.trajectory
    times = np.linspace(t0, t0 + horizon, samples)
    C = _remembered(
        memo, model, ("twisting", idx, _trajectory_key(traj), pos, A, B, times),
        lambda: _twisting_bound(model, idx, A, B, traj, pos, times))
    margin = float(np.min(np.minimum(law.r2 - C, law.r1 - law.r2 - C) / np.maximum(C, 1e-300)))
    report.checks.append(Check(
        f"twisting r2 > C, r1 - r2 > C ({','.join(law.joint_names)})", bool(margin > 0.0),
        margin, f"C={_fmt(C)}, r1={_fmt(law.r1)}, r2={_fmt(law.r2)} (margin relative to C)"))


def _fmt(x: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in np.atleast_1d(x)) + "]"
