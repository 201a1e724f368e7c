"""Fixed-step simulation of a Plant under a sampled controller (zero-order hold)."""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from .control import Controller, Law, check_controller, resolve_period
from .errors import ShapeError, SimulationDiverged, StepSizeError
from .plant import Plant
from .results import RobotInfo, RunMetadata, SimResult

__all__ = ["Controller", "ZeroController", "control_ratio", "simulate"]


class ZeroController:
    """A controller that applies no torque (a plain callable; useful to test the plant).

    Parameters
    ----------
    nv : int
        Size of the torque vector.
    """

    def __init__(self, nv: int) -> None:
        self._tau = np.zeros(nv)

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Zero torque.

        Parameters
        ----------
        t : float
        q, v : numpy.ndarray

        Returns
        -------
        numpy.ndarray
        """
        return self._tau


def control_ratio(dt: float, control_period: float | None) -> int:
    """Number of plant steps per control sample; refuses a period that is not a multiple.

    Parameters
    ----------
    dt : float
        Plant step [s].
    control_period : float or None
        Controller sampling period [s]; None means ``dt``.

    Returns
    -------
    int
    """
    if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0.0):
        raise StepSizeError(f"dt={dt!r}; expected a finite step > 0")
    if control_period is None:
        return 1
    if not (math.isfinite(control_period) and control_period > 0.0):
        raise StepSizeError(f"control_period={control_period!r}; expected a finite value > 0")
    ratio = round(control_period / dt)
    if ratio < 1 or abs(ratio * dt - control_period) > 1e-9 * control_period:
        raise StepSizeError(
            f"control_period={control_period!r} is not a whole multiple of dt={dt!r}; "
            f"expected e.g. {max(ratio, 1) * dt!r}"
        )
    return int(ratio)


def _progress_bar(progress: bool | None, total: int) -> Any:
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="step", unit_scale=True, leave=False, file=sys.stderr)


def simulate(
    plant: Plant,
    controller: Controller,
    q0: Any,
    v0: Any,
    t_final: float,
    *,
    dt: float,
    control_period: float | None = None,
    t0: float = 0.0,
    progress: bool | None = None,
    check_dt: bool = True,
    limit_margin: float = 1.0,
    callback: Callable[[int, float, np.ndarray, np.ndarray], None] | None = None,
) -> SimResult:
    """Simulate ``plant`` under ``controller`` from ``(q0, v0)`` until ``t_final``.

    The plant advances with the exact friction step of :meth:`Plant.step` every ``dt``;
    the controller is sampled every ``control_period`` (a whole multiple of ``dt``) and its
    output is held in between (zero-order hold), as a digital controller would be.

    Parameters
    ----------
    plant : Plant
        The robot with its friction, contacts and disturbances.
    controller : Law or callable
        Any callable ``(t, q, v) -> tau``, or a :class:`scara_pin.control.Law`, whose
        declared state and logs this run owns (see :mod:`scara_pin.control`).
    q0, v0 : array_like
        Initial configuration (nq,) and velocity (nv,).
    t_final : float
        End time [s].
    dt : float
        Plant step [s] (keyword-only).
    control_period : float, optional
        Controller period [s], a whole multiple of ``dt``.  Default: the law's own period
        if it was built with one, else ``dt``.  A law built for another period is refused
        before the first step.
    t0 : float, optional
        Start time.
    progress : bool, optional
        Show a progress bar; default: only when stderr is a terminal.
    check_dt : bool, optional
        Refuse a ``dt`` beyond :meth:`Plant.max_stable_step` (default True).
    limit_margin : float, optional
        The run is declared diverged when a joint leaves its position limits by more than
        ``limit_margin`` times the limits' span (default 1.0).
    callback : callable, optional
        ``callback(k, t, q, v)`` after each recorded sample (e.g. for live plots).

    Returns
    -------
    SimResult
        Arrays with ``N = round((t_final - t0) / dt) + 1`` rows.

    Raises
    ------
    StepSizeError
        ``dt`` too large for the contact stiffness / inertia, or a control period that is
        not a multiple of ``dt``.
    SimulationDiverged
        The state became non-finite or left the joint limits by far; the partial result is
        attached as ``exc.result``.
    """
    model = plant.model
    nq, nv, nc = model.nq, model.nv, plant.n_contacts
    q = np.array(q0, dtype=float)
    v = np.array(v0, dtype=float)
    if q.shape != (nq,):
        raise ShapeError(f"q0 must have shape ({nq},), got {q.shape}")
    if v.shape != (nv,):
        raise ShapeError(f"v0 must have shape ({nv},), got {v.shape}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
        raise ShapeError("q0 and v0 must be finite")
    check_controller(controller)
    period = resolve_period(controller, control_period, dt)
    ratio = control_ratio(dt, period)
    if not (math.isfinite(t_final) and t_final > t0):
        raise StepSizeError(f"t_final={t_final!r}; expected a finite time > t0={t0!r}")
    n_steps = round((t_final - t0) / dt)
    if n_steps < 1:
        raise StepSizeError(f"t_final - t0 = {t_final - t0!r} is shorter than one step dt={dt!r}")
    if check_dt:
        h_max = plant.max_stable_step(q)
        if dt > h_max:
            raise StepSizeError(
                f"dt={dt!r} is too large for this plant (contact stiffness / smallest inertia "
                f"/ damping at q0); the largest safe step is {h_max:.3g} s"
            )
    lo, hi = model.position_limits
    span = hi - lo
    bounded = np.isfinite(span) & (span > 0) & (span < 1e6)
    lo_far = np.where(bounded, lo - limit_margin * span, -np.inf)
    hi_far = np.where(bounded, hi + limit_margin * span, np.inf)

    N = n_steps + 1
    t_arr = t0 + dt * np.arange(N)
    Q = np.empty((N, nq))
    V = np.empty((N, nv))
    TAU = np.empty((N, nv))
    FC = np.zeros((N, nc))
    FR = np.empty((N, nv))
    W = np.empty((N, nv))
    if isinstance(controller, Law):
        # this run's memory and log rows, declared by the law (scara_pin.control)
        state = controller.initial_state(period)
        row = controller.new_log()
        logs = {name: np.full((N, *np.shape(buf)), np.nan) for name, buf in row.items()}
        log_items = [(arr, row[name]) for name, arr in logs.items()]
        output = controller.output

        def sample(t: float, q: np.ndarray, v: np.ndarray) -> Any:
            return output(t, q, v, state, row)
    else:
        logs, log_items, sample = {}, [], controller

    plant.reset()
    bar = _progress_bar(progress, n_steps)
    bar_every = max(1, n_steps // 200)
    tau = np.zeros(nv)
    message = f"reached t_final={t_final!r}"
    names = model.joint_names
    k = 0
    try:
        for k in range(N):
            t = float(t_arr[k])
            if k % ratio == 0:
                tau = np.array(sample(t, q, v), dtype=float)
                if tau.shape != (nv,):
                    raise ShapeError(f"controller returned shape {tau.shape}; expected ({nv},)")
                for arr, buf in log_items:
                    arr[k] = buf
            Q[k] = q
            V[k] = v
            TAU[k] = tau
            if log_items and k % ratio:
                for arr, _ in log_items:  # zero-order hold of the logs too
                    arr[k] = arr[k - 1]
            if callback is not None:
                callback(k, t, q, v)
            if k == n_steps:
                # quantities that act over a step: the final row holds the last value
                FR[k] = FR[k - 1]
                W[k] = plant.disturbance(t)
                if nc:
                    FC[k] = plant.contact_force(q)
                break
            q, v, fric, contact, w = plant.step(t, q, v, tau, dt)
            FR[k] = fric
            W[k] = w
            if nc:
                FC[k] = contact
            if not math.isfinite(float(v.sum())) or (
                k % 16 == 15 and (np.any(q < lo_far) or np.any(q > hi_far))
            ):
                msg, joint = _divergence(q, v, lo_far, hi_far, names, float(t_arr[k + 1]))
                kk = k + 1  # rows 0..k hold the last finite state
                partial = SimResult(
                    t=t_arr[:kk], q=Q[:kk], v=V[:kk], tau=TAU[:kk], contact_force=FC[:kk],
                    friction=FR[:kk], disturbance=W[:kk],
                    logs={n: a[:kk] for n, a in logs.items()}, joint_names=names,
                    success=False, message=msg,
                    metadata=_metadata(plant, dt, ratio, t0, t_final),
                )
                raise SimulationDiverged(
                    msg, time=float(t_arr[k + 1]), joint=joint, result=partial
                )
            if bar is not None and k % bar_every == 0:
                bar.update(bar_every)
    finally:
        if bar is not None:
            bar.close()
    return SimResult(
        t=t_arr, q=Q, v=V, tau=TAU, contact_force=FC, friction=FR, disturbance=W, logs=logs,
        joint_names=names, success=True, message=message,
        metadata=_metadata(plant, dt, ratio, t0, t_final),
    )


def _divergence(q, v, lo_far, hi_far, names, t) -> tuple[str, str]:
    bad_v = ~np.isfinite(v)
    if bad_v.any():
        j = int(np.flatnonzero(bad_v)[0])
        what = f"the velocity of joint '{names[j]}' became {v[j]}"
    else:
        bad_q = ~np.isfinite(q) | (q < lo_far) | (q > hi_far)
        j = min(int(np.flatnonzero(bad_q)[0]), len(names) - 1)
        what = f"joint '{names[j]}' left its limits by far (q={q[j]:.4g})"
    return f"simulation diverged at t={t:.6g} s: {what}", names[j]


def _metadata(plant: Plant, dt: float, ratio: int, t0: float, t_final: float) -> RunMetadata:
    model = plant.model
    return RunMetadata(
        dt=dt,
        control_period=dt * ratio,
        t0=t0,
        t_final=t_final,
        robot=RobotInfo.from_model(model),
        contacts=tuple({"joint": c.joint, "k": c.k, "d0": c.d0} for c in plant.contacts),
        friction={"alpha": plant.alpha.tolist(), "viscous": plant.viscous.tolist()},
        joint_kinds=_joint_kinds(model),
    )


def _joint_kinds(model) -> dict[str, str]:
    kinds = {}
    for name, joint in zip(model.joint_names, list(model.pin_model.joints)[1:], strict=True):
        short = joint.shortname()
        kinds[name] = "prismatic" if "Prismatic" in short else "revolute"
    return kinds
