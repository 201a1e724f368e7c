"""Fixed-step simulation of a Plant under a sampled controller (zero-order hold)."""

from __future__ import annotations

import contextlib
import math
import os
import sys
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from scara_pin.control import Controller, Law, check_controller, resolve_period
from scara_pin.engines.compiled import (
    ENGINES,
    EngineUnsupported,
    RunArrays,
    active_memo,
    controller_arrays,
    decode_failure,
    loop_work,
    plant_arrays,
    support,
)
from scara_pin.engines.compiled_model import compiled_of
from scara_pin.engines.reference import log_offsets
from scara_pin.engines.registry import cache_dir
from scara_pin.engines.straight_line import dynamics_address, dynamics_cached
from scara_pin.engines.warm import compile_in_background, loop_indexed, loop_ready
from scara_pin.errors import (
    ResourceError,
    ScaraPinError,
    ShapeError,
    SimulationDiverged,
    SolverError,
    StepSizeError,
)
from scara_pin.jit import interpreting
from scara_pin.plant import Plant
from scara_pin.results import RobotInfo, RunMetadata, SimResult
from scara_pin.run_checks import check_declarations, check_law_model, initial_vectors

__all__ = [
    "INTERPRET_MAX_STEPS",
    "ZeroController",
    "build_loop",
    "control_ratio",
    "default_memory_limit",
    "result_bytes",
    "simulate",
]


#: The most plant steps ``compile="background"`` runs interpreted while the loop compiles;
#: a longer run compiles now.  The interpreted engine takes about 0.12 ms a step on the
#: paper's SCARA and 0.75 ms on the UR5's task-space laws, a compilation 40-60 s here.
INTERPRET_MAX_STEPS = 100_000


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
    record_every: int = 1,
    memory_limit: float | None = None,
    engine: str = "reference",
    compile: str = "now",
    notify: Callable[[str], None] | None = None,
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
        ``limit_margin`` times the limits' span (default 1.0); continuous joints have none.
    callback : callable, optional
        ``callback(k, t, q, v)`` at each step ``k`` (e.g. for live plots).
    record_every : int, optional
        Keep every k-th step in the result (default 1: all), and the last; a long run then
        fits in memory.  The logs and the torque of a kept row are those held at its step.
    memory_limit : float, optional
        Largest size of the result's arrays [bytes]; default half of the memory available
        when the run starts.  A run that would need more is refused before it starts
        (:func:`result_bytes` tells the size).
    engine : {"reference", "compiled", "auto"}, optional
        The Python loop around Pinocchio (default, the definition of the scheme), the
        same scheme as one compiled loop (:mod:`scara_pin.engines.compiled`; ``callback`` and the
        progress bar are not available there), or compiled where the plant and the
        controller are supported and the reference otherwise.  The result's
        ``metadata.engine`` says which ran, and ``metadata.engine_reason`` why ``"auto"``
        fell back to the reference.  ``"interpreted"`` is the reference engine with the
        laws', the plant's and the signals' kernels run as Python
        (:func:`scara_pin.jit.interpreted`): nothing is compiled, at about four times
        the reference's time per step.
    compile : {"now", "background"}, optional
        What ``engine="auto"`` does when this run's compiled loop is not built yet (not
        in the on-disk cache, :func:`scara_pin.engines.warm.loop_ready`): compile it now
        (default; a few tens of seconds, once), or run ``"interpreted"`` now and compile
        the loop in a background process for the runs that follow
        (:func:`scara_pin.engines.warm.compile_in_background`; what ``scara-pin run``
        does) when the run has at most :data:`INTERPRET_MAX_STEPS` steps.
        ``engine="compiled"`` always compiles now.
    notify : callable, optional
        Called with one line when a compilation starts, now or in the background.

    Returns
    -------
    SimResult
        Arrays with ``N = n // record_every + 1`` rows (one more when ``record_every`` does
        not divide ``n``), ``n = round((t_final - t0) / dt)`` steps.

    Raises
    ------
    StepSizeError
        ``dt`` too large for the contact stiffness / inertia, or a control period that is
        not a multiple of ``dt``.
    SimulationDiverged
        The state, the torque or the plant's step became non-finite, or a joint left its
        limits by far; the partial result is attached as ``exc.result``.
    ResourceError
        The result would need more memory than ``memory_limit``.
    """
    model = plant.model
    nq, nv, nc = model.nq, model.nv, plant.n_contacts
    q, v = initial_vectors(q0, v0, nq, nv)  # ShapeError naming q0 or v0
    check_controller(controller)
    check_declarations(controller)  # a Law's state and log shapes
    check_law_model(controller, model)  # a law built on another robot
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
    lo, hi = model.position_limits  # by configuration index
    span = hi - lo
    bounded = np.isfinite(span) & (span > 0) & (span < 1e6)
    if model.has_continuous:  # a continuous joint's cosine and sine: no limits
        c = model.configuration_indices[model.continuous_joints]
        bounded[c] = bounded[c + 1] = False
    lo_far = np.where(bounded, lo - limit_margin * span, -np.inf)
    hi_far = np.where(bounded, hi + limit_margin * span, np.inf)

    if isinstance(record_every, bool) or not isinstance(record_every, int | np.integer) or (
            record_every < 1):
        raise StepSizeError(f"record_every={record_every!r}; expected a whole number >= 1")
    every = int(record_every)
    N = n_steps // every + 1 + (1 if n_steps % every else 0)  # rows kept, the last included
    law = controller if isinstance(controller, Law) else None
    row = law.new_log() if law is not None else {}
    need = result_bytes(N, nq, nv, nc, {name: np.shape(buf) for name, buf in row.items()})
    limit = default_memory_limit() if memory_limit is None else float(memory_limit)
    if need > limit:
        raise ResourceError(
            f"the result of {n_steps:,} steps ({N:,} rows kept) would hold {need / 1e9:.3g} GB,"
            f" over the limit of {limit / 1e9:.3g} GB; keep fewer rows (record_every), "
            "shorten the run or raise memory_limit",
            needed=need, limit=limit, steps=n_steps,
        )
    if engine not in ENGINES:
        raise ScaraPinError(f"engine={engine!r}; expected one of {list(ENGINES)}")
    if compile not in ("now", "background"):
        raise ScaraPinError(f"compile={compile!r}; expected 'now' or 'background'")
    reason = not_built = lowered = None
    if engine in ("auto", "compiled"):
        reason, lowered = (("a callback is called every step", None) if callback is not None
                           else support(plant, controller))
        if reason is None:
            done = _simulate_compiled(plant, controller, q, v, t0, t_final, dt, period,
                                      ratio, n_steps, every, N, lo_far, hi_far,
                                      background=engine == "auto" and compile == "background"
                                      and n_steps <= INTERPRET_MAX_STEPS,
                                      notify=notify, lowered=lowered)
            if isinstance(done, SimResult):
                return done
            reason = not_built = done
        elif engine == "compiled":
            raise EngineUnsupported(f"engine='compiled' cannot run this: {reason}")
    interpret = engine == "interpreted" or not_built is not None
    label = "interpreted" if interpret else "reference"
    with interpreting() if interpret else contextlib.nullcontext():
        fallback = reason if engine == "auto" else None  # recorded as metadata.engine_reason
        T_REC = np.empty(N)
        Q = np.empty((N, nq))
        V = np.empty((N, nv))
        TAU = np.empty((N, nv))
        FC = np.zeros((N, nc))
        FR = np.empty((N, nv))
        W = np.empty((N, nv))
        logs = {name: np.full((N, *np.shape(buf)), np.nan) for name, buf in row.items()}
        log_items = [(arr, row[name]) for name, arr in logs.items()]
        if law is not None:
            # this run's memory and log rows, declared by the law (scara_pin.control)
            state = law.initial_state(period)
            output = law.output

            def sample(t: float, q: np.ndarray, v: np.ndarray) -> Any:
                return output(t, q, v, state, row)
        else:
            sample = controller

        plant.reset()
        bar = _progress_bar(progress, n_steps)
        bar_every = max(1, n_steps // 200)
        tau = np.zeros(nv)
        fric = np.zeros(nv)
        message = f"reached t_final={t_final!r}"
        names = model.joint_names
        r = 0  # the next row to keep
        t_sample = t0

        def diverged(msg: str, joint: str, t_bad: float) -> SimulationDiverged:
            # rows 0..r-1 hold finite states (the last kept one at or before the failure)
            partial = SimResult(
                t=T_REC[:r], q=Q[:r], v=V[:r], tau=TAU[:r], contact_force=FC[:r],
                friction=FR[:r], disturbance=W[:r], logs={n: a[:r] for n, a in logs.items()},
                joint_names=names, success=False, message=msg,
                metadata=_metadata(plant, dt, ratio, t0, t_final).replace(
                engine=label, engine_reason=fallback),
            )
            return SimulationDiverged(msg, time=t_bad, joint=joint, result=partial)

        def bad_torque() -> None:
            # checked only once something went wrong: no cost in the loop of a healthy run
            if not np.all(np.isfinite(tau)):
                j = int(np.flatnonzero(~np.isfinite(tau))[0])
                raise diverged(f"simulation diverged at t={t_sample:.6g} s: the controller "
                               f"returned tau[{j}] = {tau[j]} for joint '{names[j]}'", names[j],
                               t_sample)

        try:
            for k in range(n_steps + 1):
                t = t0 + dt * k
                if k % ratio == 0:
                    tau = np.array(sample(t, q, v), dtype=float)
                    if tau.shape != (nv,):
                        raise ShapeError(f"controller returned shape {tau.shape}; "
                                         f"expected ({nv},)")
                    t_sample = t
                keep = k % every == 0 or k == n_steps
                if keep:
                    T_REC[r] = t
                    Q[r] = q
                    V[r] = v
                    TAU[r] = tau
                    for arr, buf in log_items:  # the logs held at this step (zero-order hold)
                        arr[r] = buf
                if callback is not None:
                    callback(k, t, q, v)
                if k == n_steps:
                    # quantities that act over a step: the final row holds the last value
                    FR[r] = fric
                    W[r] = plant.disturbance(t)
                    if nc:
                        FC[r] = plant.contact_force(q, v)
                    r += 1
                    break
                try:
                    q, v, fric, contact, w = plant.step(t, q, v, tau, dt)
                except (np.linalg.LinAlgError, SolverError, FloatingPointError) as exc:
                    bad_torque()  # a NaN torque is named first: it is the likely cause
                    raise diverged(f"simulation diverged at t={t:.6g} s: the plant's step failed "
                                   f"({exc})", names[0], t) from None
                if keep:
                    FR[r] = fric
                    W[r] = w
                    if nc:
                        FC[r] = contact
                    r += 1
                if not math.isfinite(float(v.sum())) or (
                    k % 16 == 15 and (np.any(q < lo_far) or np.any(q > hi_far))
                ):
                    bad_torque()
                    t_next = t0 + dt * (k + 1)
                    msg, joint = _divergence(q, v, lo_far, hi_far, model, t_next)
                    raise diverged(msg, joint, t_next)
                if bar is not None and k % bar_every == 0:
                    bar.update(bar_every)
        finally:
            if bar is not None:
                bar.close()
        return SimResult(
            t=T_REC, q=Q, v=V, tau=TAU, contact_force=FC, friction=FR, disturbance=W, logs=logs,
            joint_names=names, success=True, message=message,
            metadata=_metadata(plant, dt, ratio, t0, t_final).replace(
                engine=label, engine_reason=fallback),
        )


def _built(module: Any, args: tuple) -> bool:
    """Whether the loop runs without compiling: compiled or loaded in this process already
    (then not asked again: typing the arguments costs 2 ms a run, a sweep's samples), or
    in numba's on-disk cache (:func:`~scara_pin.engines.warm.loop_ready`)."""
    return bool(module.run_loop.overloads) or loop_ready(module, args)


def _loop_args(plant: Plant, controller: Any, lowered: Any, q: np.ndarray, v: np.ndarray,
               t0: float, t_final: float, dt: float, period: float, ratio: int, n_steps: int,
               every: int, N: int, lo_far: np.ndarray, hi_far: np.ndarray,
               dynamics: str = "cached") -> tuple[Any, tuple, dict]:
    """The generated loop of a run, its arguments ``(plant, controller, run arrays, q, v,
    tau)`` and the layout of its logs (``dynamics``: as :func:`plant_arrays`)."""
    model = plant.model
    nq, nv, nc = model.nq, model.nv, plant.n_contacts
    pa = plant_arrays(plant, t_final, dynamics)
    plant_cm = compiled_of(model)

    def made() -> tuple[Any, Any, Any]:
        state = controller.initial_state(period)
        children = getattr(state, "children", None) or (state,)
        ca, module = controller_arrays(lowered, period, [cs.flat for cs in children],
                                       plant_cm)
        return ca, module, log_offsets(lowered)[:2]

    memo = active_memo()  # a sweep's worker: made once per controller and period
    ca, module, (layout, size) = (made() if memo is None else
                                  memo.arrays(controller, lowered, period, plant_cm, made))
    ra = RunArrays(float(t0), float(dt), int(n_steps), int(ratio), int(every), lo_far, hi_far,
                   np.empty(N), np.empty((N, nq)), np.empty((N, nv)), np.empty((N, nv)),
                   np.zeros((N, nc)), np.empty((N, nv)), np.empty((N, nv)),
                   np.full((N, size), np.nan), loop_work(nv, nc, pa.fc_int.shape[0]))
    return module, (pa, ca, ra, q, v, np.zeros(nv)), layout


def build_loop(plant: Plant, controller: Any, q0: Any, v0: Any, *, dt: float,
               control_period: float | None = None,
               notify: Callable[[str], None] | None = None, load: bool = False) -> str:
    """Make sure the compiled loop of this kind of run is built, without running it.

    What a sweep's process does before its workers start, so that the loop is compiled
    once rather than by every worker at the same time: when numba's cache holds the loop
    it is only looked up (or, with ``load``, loaded: for workers forked from this
    process); else it is compiled now (on a run of one step), and ``notify`` is told
    first.

    Parameters
    ----------
    plant : Plant
    controller : Law
    q0, v0 : array_like
        An initial state of the runs (its shapes and types are what matter).
    dt : float
        The plant step.
    control_period : float, optional
        The control period (default: the law's, else ``dt``).
    notify : callable, optional
        Called with one line when the compilation starts.
    load : bool, optional
        Load a loop found in numba's cache into this process.

    Returns
    -------
    str
        ``"built"`` (compiled or loaded in this process already, or in numba's cache),
        ``"compiled"`` (compiled now), or why the compiled engine cannot run it (the
        runs then run on the reference engine: nothing to build).
    """
    q, v = initial_vectors(q0, v0, plant.model.nq, plant.model.nv)
    period = resolve_period(controller, control_period, dt)
    ratio = control_ratio(dt, period)
    reason, lowered = support(plant, controller)
    if reason is not None:
        return reason
    far = np.full(plant.model.nq, np.inf)
    module, args, _ = _loop_args(plant, controller, lowered, q, v, 0.0, dt, dt, period,
                                 ratio, 1, 1, 2, -far, far, dynamics="generic")
    # the plant's straight-line dynamics, for the runs that follow (seconds, once per
    # robot structure): built here, before the workers need them (loaded with the loop)
    cm = compiled_of(plant.model)
    if load or not dynamics_cached(cm):
        dynamics_address(cm, build=True, notify=notify)
    if loop_ready(module, args) if load else loop_indexed(module, args):
        return "built"
    if notify is not None:
        notify("compiling the closed loop of this kind of run once for all the workers "
               f"(about a minute; cached in {cache_dir() / 'loops'})")
    module.run_loop(*args)
    return "compiled"


def _simulate_compiled(plant: Plant, controller: Any, q: np.ndarray, v: np.ndarray,
                       t0: float, t_final: float, dt: float, period: float, ratio: int,
                       n_steps: int, every: int, N: int, lo_far: np.ndarray,
                       hi_far: np.ndarray, *, background: bool = False,
                       notify: Callable[[str], None] | None = None,
                       lowered: Any = None) -> SimResult | str:
    """:func:`simulate` on the compiled engine (same arguments, already checked).

    With ``background``, a loop that is not built yet is compiled in a background
    process and the reason to run interpreted meanwhile is returned instead of a result.
    ``lowered``: ``controller.lower()``, when the caller has it.
    """
    model = plant.model
    lowered = controller.lower() if lowered is None else lowered
    module, args, layout = _loop_args(plant, controller, lowered, q, v, t0, t_final, dt,
                                      period, ratio, n_steps, every, N, lo_far, hi_far)
    pa, _, ra, _, _, tau = args
    if not _built(module, args):
        meanwhile = (compile_in_background(module, args, compiled_of(model)) if background
                     else None)
        if meanwhile is not None:
            said = ("the compiled loop of this kind of run is not built yet: this run is "
                    f"interpreted (nothing to compile) while {meanwhile}")
            if notify is not None:
                notify(said)
            return said
        if notify is not None:
            notify("compiling the closed loop of this kind of run (about a minute, once; "
                   f"cached in {cache_dir() / 'loops'})")
        # with the loop, the plant's straight-line dynamics (seconds, once per structure)
        pa.dyn[0] = dynamics_address(compiled_of(model), build=True, notify=notify)
    code, k, r = module.run_loop(*args)
    logs = {name: ra.LOG[:, off:off + math.prod(shape)].reshape(
        (N, *shape)) for name, (off, shape) in layout.items()}
    meta = _metadata(plant, dt, ratio, t0, t_final).replace(engine="compiled")
    names = model.joint_names
    arrays = dict(t=ra.T, q=ra.Q, v=ra.V, tau=ra.TAU, contact_force=ra.FC, friction=ra.FR,
                  disturbance=ra.W)
    if code == 0:
        return SimResult(**arrays, logs=logs, joint_names=names, success=True,
                         message=f"reached t_final={t_final!r}", metadata=meta)
    if code < 0:
        raise decode_failure(lowered, code, t0 + dt * k, q)
    t_sample = t0 + dt * (k - k % ratio)
    if not np.all(np.isfinite(tau)):
        j = int(np.flatnonzero(~np.isfinite(tau))[0])
        msg, joint, t_bad = (f"simulation diverged at t={t_sample:.6g} s: the controller "
                             f"returned tau[{j}] = {tau[j]} for joint '{names[j]}'",
                             names[j], t_sample)
    elif code == 1:
        t_bad = t0 + dt * k
        msg, joint = (f"simulation diverged at t={t_bad:.6g} s: the plant's step failed "
                      f"(friction solver did not converge in {pa.max_pivots} pivots at "
                      f"q={q})"), names[0]
    else:
        t_bad = t0 + dt * (k + 1)
        msg, joint = _divergence(q, v, lo_far, hi_far, model, t_bad)
    partial = SimResult(**{n: a[:r] for n, a in arrays.items()},
                        logs={n: a[:r] for n, a in logs.items()}, joint_names=names,
                        success=False, message=msg, metadata=meta)
    raise SimulationDiverged(msg, time=t_bad, joint=joint, result=partial)


def result_bytes(rows: int, nq: int, nv: int, nc: int,
                 log_shapes: Mapping[str, tuple[int, ...]]) -> int:
    """Size of a result's arrays [bytes]: what :func:`simulate` will hold in memory.

    Parameters
    ----------
    rows : int
        Rows kept.
    nq, nv, nc : int
        Configuration, velocity and contact sizes.
    log_shapes : mapping of str to tuple of int
        The controller's log channels and their shapes.

    Returns
    -------
    int
    """
    per_row = 1 + nq + 4 * nv + nc + sum(math.prod(s) for s in log_shapes.values())
    return 8 * rows * per_row


def default_memory_limit() -> float:
    """Half of the memory available now [bytes] (inf when it cannot be read).

    Returns
    -------
    float
    """
    try:
        avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return math.inf
    try:  # MemAvailable counts the page cache that can be dropped; sysconf does not
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    avail = max(avail, int(line.split()[1]) * 1024)
                    break
    except OSError:
        pass
    return 0.5 * avail


def _divergence(q, v, lo_far, hi_far, model, t) -> tuple[str, str]:
    names = model.joint_names
    bad_v = ~np.isfinite(v)
    if bad_v.any():
        j = int(np.flatnonzero(bad_v)[0])
        what = f"the velocity of joint '{names[j]}' became {v[j]}"
    else:  # lo_far, hi_far and q by configuration index; names by velocity index
        bad_q = ~np.isfinite(q) | (q < lo_far) | (q > hi_far)
        iq = int(np.flatnonzero(bad_q)[0])
        j = int(np.searchsorted(model.configuration_indices, iq, side="right")) - 1
        what = f"joint '{names[j]}' left its limits by far (q={q[iq]:.4g})"
    return f"simulation diverged at t={t:.6g} s: {what}", names[j]


def _metadata(plant: Plant, dt: float, ratio: int, t0: float, t_final: float) -> RunMetadata:
    model = plant.model
    return RunMetadata(
        dt=dt,
        control_period=dt * ratio,
        t0=t0,
        t_final=t_final,
        robot=RobotInfo.from_model(model),
        contacts=tuple(c.describe() for c in plant.contacts),
        friction={"alpha": plant.alpha.tolist(), "viscous": plant.viscous.tolist(),
                  "sources": plant.friction_sources},
        joint_kinds=model.joint_kinds,
        engine="reference",
    )
