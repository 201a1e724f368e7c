r"""The compiled engine: a plant and a lowered controller as named arrays, run by the
compiled loop (:mod:`scara_pin.engines.loop`).

:func:`scara_pin.simulate` runs either engine:

* ``"reference"``: the Python loop around Pinocchio (the plant's :meth:`Plant.step`, each
  law's kernel called from Python with Pinocchio's quantities), the definition of the
  scheme;
* ``"compiled"``: the same scheme as one compiled function, with the rigid-body dynamics
  of :mod:`scara_pin.engines.dynamics` (built from the Pinocchio model, tested against
  it to 1e-12), the frame kinematics of :mod:`scara_pin.engines.frames` and
  :mod:`scara_pin.engines.task_kinematics`, and *the same kernels*: each law's, each
  reference signal's, each plant term's, the exact set-valued friction step;
* ``"auto"``: compiled where every part of the run is supported, else the reference,
  with the reason (:func:`compiled_support`).

Arrays cross into the loop as three named structures, :class:`PlantArrays`,
:class:`ControllerArrays` and :class:`RunArrays` (``typing.NamedTuple``, which numba
reads by field name): no positional list whose order must match.

The same controller arrays serve a loop of yours: :class:`CompiledSession` (made by
``law.start(period, engine="compiled")``) runs one sample per call on the controller's
own compiled model.
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections import OrderedDict
from collections.abc import Callable, Iterator
from typing import Any, NamedTuple

import numpy as np
from numba import types
from numba.experimental import structref

from scara_pin.control import SESSIONS, LoweredController, LoweredReference
from scara_pin.engines.compiled_model import _R_MASS, compiled_of, unsupported_reason
from scara_pin.engines.frames import compile_frame_point
from scara_pin.engines.layout import frame_width
from scara_pin.engines.reference import kernel_error, log_offsets, state_offsets
from scara_pin.engines.registry import kernel_kinds, loop_module
from scara_pin.engines.straight_line import dynamics_address
from scara_pin.engines.task_kinematics import frame_arrays
from scara_pin.errors import ScaraPinError, ShapeError
from scara_pin.plant import FrameContact, Plant, UnilateralSpring

__all__ = [
    "ENGINES",
    "CompiledSession",
    "ControllerArrays",
    "ControllerRef",
    "EngineUnsupported",
    "LoopWork",
    "LoweringMemo",
    "PlantArrays",
    "RunArrays",
    "compiled_support",
    "controller_arrays",
    "decode_failure",
    "loop_work",
    "plant_arrays",
    "reusing_lowerings",
    "support",
]

_F64 = np.dtype(np.float64)

#: The engines :func:`scara_pin.simulate` knows.
ENGINES = ("auto", "compiled", "reference", "interpreted")


class EngineUnsupported(ScaraPinError):
    """``engine="compiled"`` was asked for a run the compiled engine does not support."""


class PlantArrays(NamedTuple):
    """The plant as the compiled loop reads it.

    Model arrays (``jint, jreal, grav, armature``, workspace ``ws``) of
    :class:`~scara_pin.engines.dynamics.CompiledModel`; ``dyn``: one entry, the address
    of the model's straight-line mass matrix and nonlinear effects
    (:func:`scara_pin.engines.straight_line.dynamics_address`), 0 for the generic
    kernel; Coulomb levels ``alpha``, viscous
    coefficients, the joints with friction (``active``) and whether any; joint springs
    ``(column, configuration index, velocity index, k, d0)`` rows; frame contacts as
    ``fc_int`` rows ``(column, path offset, path length)``, ``fc_real`` rows ``(point in
    the parent joint (3), plane point (3), normal (3), k, damping)``, their joint paths
    and kinematics workspaces; disturbance signals as rows ``(kind, joint, offset)``
    into ``sig_pool`` (:func:`scara_pin.plant.signals.signal_value`); the friction solver's
    pivot limit.
    """

    jint: np.ndarray
    jreal: np.ndarray
    grav: np.ndarray
    armature: np.ndarray
    ws: np.ndarray
    dyn: np.ndarray
    alpha: np.ndarray
    viscous: np.ndarray
    active: np.ndarray
    has_coulomb: bool
    has_viscous: bool
    springs: np.ndarray
    fc_int: np.ndarray
    fc_real: np.ndarray
    fc_path: np.ndarray
    fws: np.ndarray
    fp_p: np.ndarray
    fp_Jp: np.ndarray
    fp_Jw: np.ndarray
    sig_rows: np.ndarray
    sig_pool: np.ndarray
    max_pivots: int


class ControllerArrays(NamedTuple):
    """A lowered controller as the compiled loop reads it.

    The controller's compiled model (``jint, jreal, grav, armature``, ``ws``),
    ``same``: its numbers equal the plant's (its mass matrix is then the plant's), and
    ``same_kin``: its joints and joint placements equal the plant's (the models differ in
    inertias at most: the plant's placements at ``q`` are its own);
    per law ``i``: its kernel's kind number ``kinds[i]`` in the generated dispatch, its
    numbers ``p_pool[p_off[i]:p_off[i + 1]]`` and ``ip_pool[...]``, its flat state
    ``state[s_off[i]:...]`` with the offsets of its entries ``so_pool[...]``, its log
    channels' offsets ``lo_pool[...]`` in the row ``log``, its reference kernel's kind
    (-1: none), numbers and size, its frame point (``fr_has``, joint path, real data);
    the joints that get a torque (``mask``); whether a law reads ``M`` / ``Minv``; the
    period ``T``; and the buffers of a sample.
    """

    jint: np.ndarray
    jreal: np.ndarray
    grav: np.ndarray
    armature: np.ndarray
    ws: np.ndarray
    same: bool
    same_kin: bool
    kinds: np.ndarray
    p_pool: np.ndarray
    p_off: np.ndarray
    ip_pool: np.ndarray
    ip_off: np.ndarray
    state: np.ndarray
    s_off: np.ndarray
    so_pool: np.ndarray
    so_off: np.ndarray
    lo_pool: np.ndarray
    lo_off: np.ndarray
    log: np.ndarray
    ref_kind: np.ndarray
    ref_pool: np.ndarray
    ref_off: np.ndarray
    ref_n: np.ndarray
    fr_has: np.ndarray
    fr_path: np.ndarray
    fr_off: np.ndarray
    fr_real: np.ndarray
    fr_ws: np.ndarray
    mask: np.ndarray
    need_M: bool
    need_Minv: bool
    T: float
    M: np.ndarray
    Minv: np.ndarray
    chol: np.ndarray
    work_m: np.ndarray
    ref: np.ndarray
    frame: np.ndarray
    work: np.ndarray
    a: np.ndarray
    extra: np.ndarray
    rnea: np.ndarray
    Mp: np.ndarray
    nle: np.ndarray


@structref.register
class _ControllerRefType(types.StructRef):
    """numba's type of :class:`ControllerRef`."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class ControllerRef(structref.StructRefProxy):
    """A :class:`ControllerArrays` behind one reference (its field ``arrays``).

    A compiled function called from Python unboxes each argument: a tuple of 43 arrays
    costs about 20 us a call, one reference about 0.5 us.  The compiled session
    (:class:`CompiledSession`) hands the loop's sample this instead of the tuple.
    """

    def __new__(cls, arrays: ControllerArrays) -> ControllerRef:
        return structref.StructRefProxy.__new__(cls, arrays)


structref.define_proxy(ControllerRef, _ControllerRefType, ["arrays"])


class LoopWork(NamedTuple):
    """The compiled loop's workspace for one run (:func:`loop_work`).

    The plant's mass matrix ``M_plant``, its factor ``L`` and inverse ``Minv`` (``unit``:
    the inverse's work), nonlinear effects ``nle_plant``; the frame contacts' normal rows
    ``Jn``, the forces ``w`` (disturbances), ``contact``, ``ext`` and the acceleration
    ``acc``; the friction step's ``v_next``, ``coul``, ``status`` and work ``cw_*``; the
    friction kept in the rows, ``fric``.  Made by the loop's caller, so that the loop
    can read them as views whose references are not counted
    (:func:`scara_pin.jit.unowned`): the caller holds them until the loop returns.
    """

    Jn: np.ndarray
    fric: np.ndarray
    w: np.ndarray
    ext: np.ndarray
    acc: np.ndarray
    Minv: np.ndarray
    v_next: np.ndarray
    coul: np.ndarray
    status: np.ndarray
    contact: np.ndarray
    M_plant: np.ndarray
    L: np.ndarray
    nle_plant: np.ndarray
    unit: np.ndarray
    cw_W: np.ndarray
    cw_A: np.ndarray
    cw_vec: np.ndarray
    cw_stuck: np.ndarray
    cw_act: np.ndarray


def loop_work(nv: int, nc: int, n_frame_contacts: int) -> LoopWork:
    """A new workspace of the compiled loop (zeros where the loop reads before writing).

    Parameters
    ----------
    nv : int
        Velocity size.
    nc : int
        Contact force columns.
    n_frame_contacts : int
        Frame contacts of the plant (rows of ``PlantArrays.fc_int``).

    Returns
    -------
    LoopWork
    """
    def square() -> np.ndarray:
        return np.empty((nv, nv))

    return LoopWork(
        np.zeros((n_frame_contacts, nv)), np.zeros(nv), np.zeros(nv), np.empty(nv),
        np.empty(nv), square(), np.empty(nv), np.empty(nv), np.zeros(nv), np.zeros(nc),
        square(), square(), np.empty(nv), square(), square(), square(), np.empty((4, nv)),
        np.empty(nv, np.int64), np.empty(nv, np.bool_))


class RunArrays(NamedTuple):
    """The run's clock, limits and result rows (time-major), and the loop's workspace,
    for the compiled loop."""

    t0: float
    dt: float
    n_steps: int
    ratio: int
    every: int
    lo_far: np.ndarray
    hi_far: np.ndarray
    T: np.ndarray
    Q: np.ndarray
    V: np.ndarray
    TAU: np.ndarray
    FC: np.ndarray
    FR: np.ndarray
    W: np.ndarray
    LOG: np.ndarray
    work: LoopWork


def _controller_reason(lowered: LoweredController | str) -> str | None:
    if isinstance(lowered, str):
        return lowered
    reason = _model_reason(lowered.model)
    if reason is not None:
        return f"the controller's robot: {reason}"
    for lw in lowered.laws:
        ref = lw.compiled_reference
        if isinstance(ref, str):
            return f"{type(lw.law).__name__}: {ref} is not compiled"
        if lw.reference is not None and ref is None:
            return f"{type(lw.law).__name__}: its reference has no kernel"
    return None


def _model_reason(model: Any) -> str | None:
    """:func:`unsupported_reason` of a model's Pinocchio model, kept on the model (its
    Pinocchio model does not change once built)."""
    pm = model.pin_model
    kept = getattr(model, "_unsupported_reason", None)
    if kept is not None and kept[0] is pm:
        return kept[1]
    base = getattr(model, "_inertia_variant_of", None)  # a fact of the joints alone
    reason = _model_reason(base) if base is not None else unsupported_reason(pm)
    try:
        model._unsupported_reason = (pm, reason)
    except AttributeError:  # a model that keeps no attributes: ask each time
        pass
    return reason


def compiled_support(plant: Plant, controller: Any) -> str | None:
    """Why the compiled engine cannot run this plant and controller (None: it can).

    Parameters
    ----------
    plant : Plant
    controller : Law or callable

    Returns
    -------
    str or None
        One line naming the part that is not supported.
    """
    return support(plant, controller)[0]


def support(plant: Plant, controller: Any) -> tuple[str | None, Any]:
    """:func:`compiled_support`, and the lowering it looked at (a run uses it).

    Parameters
    ----------
    plant : Plant
        The run's plant.
    controller : Law or callable
        The run's controller.

    Returns
    -------
    reason : str or None
        As :func:`compiled_support`.
    lowered : LoweredController or None
        ``controller.lower()``, None when the checks stopped before it.
    """
    reason = _model_reason(plant.model)
    if reason is not None:
        return f"the plant's robot: {reason}", None
    if any(not isinstance(c, UnilateralSpring | FrameContact) for c in plant.contacts):
        return "a contact that is neither a joint spring nor a frame contact", None
    if plant.disturbance_function is not None:
        return "the disturbance is a Python callable w(t)", None
    for _, sig in plant.disturbance_signals:
        if not hasattr(sig, "lowered") or sig.lowered(0.0) is None:
            return f"the disturbance signal {type(sig).__name__} has no kernel", None
    lower = getattr(controller, "lower", None)
    if lower is None:
        return f"the controller {type(controller).__name__} is a Python callable", None
    memo = active_memo()
    lowered = lower() if memo is None else memo.lowered(controller, lower)
    reason = _controller_reason(lowered)
    if reason is not None:
        return reason, lowered
    if lowered.model.nv != plant.model.nv:
        return "the controller's model and the plant's have different sizes", lowered
    return None, lowered


def plant_arrays(plant: Plant, t_final: float, dynamics: str = "cached") -> PlantArrays:
    """The plant's arrays for the compiled loop.

    Parameters
    ----------
    plant : Plant
    t_final : float
        End of the run (how many noise knots to draw).
    dynamics : {"cached", "build", "generic"}, optional
        The model's straight-line dynamics: used when built (in this process or in the
        cache, loaded), else the generic kernel (the same numbers); ``"build"``: traced
        and compiled when not cached (seconds, once per robot structure);
        ``"generic"``: not looked for (arrays for typing the loop's arguments).

    Returns
    -------
    PlantArrays
    """
    if dynamics not in ("cached", "build", "generic"):
        raise ValueError(f"plant_arrays: dynamics={dynamics!r}; expected 'cached', 'build' "
                         "or 'generic'")
    pm = compiled_of(plant.model)
    nv = plant.model.nv
    pin_model = plant.model.pin_model
    springs = np.array([[col, pin_model.joints[pin_model.getJointId(c.joint)].idx_q,
                         plant.model.joint_index(c.joint), c.k, c.d0]
                        for col, c in enumerate(plant.contacts)
                        if isinstance(c, UnilateralSpring)], dtype=float).reshape(-1, 5)
    fc_int, fc_real, fc_path = [], [], []
    for col, c in enumerate(plant.contacts):
        if isinstance(c, FrameContact):
            fp = compile_frame_point(pin_model, pm, c.frame, c.offset)
            path, freal = fp.arrays
            fc_int.append((col, len(fc_path), len(path)))
            fc_path += [int(j) for j in path]
            fc_real.append([*freal[:3], *c.plane_point, *c.normal, c.k, c.damping])
    rows, pool = [], []
    for joint, sig in plant.disturbance_signals:
        kind, data = sig.lowered(t_final)
        rows.append((kind, joint, len(pool)))
        pool += data.tolist()
    address = 0 if dynamics == "generic" else dynamics_address(pm, build=dynamics == "build")
    dyn = np.array([address], dtype=np.int64)
    return PlantArrays(
        *pm.arrays, pm.workspace(), dyn, plant.alpha.copy(), plant.viscous.copy(),
        (plant.alpha > 0.0).copy(), bool(np.any(plant.alpha > 0.0)),
        bool(np.any(plant.viscous > 0.0)), springs,
        np.array(fc_int, dtype=np.int64).reshape(-1, 3),
        np.array(fc_real, dtype=float).reshape(-1, 11), np.array(fc_path, dtype=np.int64),
        np.zeros((max([1, *(n for _, _, n in fc_int)]), 6)), np.empty(3), np.empty((3, nv)),
        np.empty((3, nv)), np.array(rows, dtype=np.int64).reshape(-1, 3),
        np.array(pool, dtype=float), 10 * nv + 20)


def _pool(parts: list[np.ndarray], dtype: Any) -> tuple[np.ndarray, np.ndarray]:
    off = np.zeros(len(parts) + 1, dtype=np.int64)
    for i, x in enumerate(parts):
        off[i + 1] = off[i] + len(x)
    flat = np.concatenate([np.asarray(x, dtype=dtype).ravel() for x in parts]) if parts \
        else np.zeros(0, dtype=dtype)
    return flat.astype(dtype), off


def _sharing(plant_model: Any, cm: Any) -> dict[str, bool]:
    """What the controller's compiled model shares with the plant's: all its numbers
    (``same``), its joints and joint placements (``same_kin``)."""
    if plant_model is None:
        return {"same": False, "same_kin": False}
    same_kin = bool(np.array_equal(plant_model.jint, cm.jint) and np.array_equal(
        plant_model.jreal[:, :_R_MASS], cm.jreal[:, :_R_MASS]))
    same = same_kin and all(
        np.array_equal(x, y) for x, y in zip(plant_model.arrays, cm.arrays, strict=True))
    return {"same": same, "same_kin": same_kin}


class LoweringMemo:
    """Lowerings and loop arrays of controllers that do not change between runs.

    A sweep's worker runs many samples with the same controller object (its
    :class:`~scara_pin.app.sweep.cache.ControllerCache`): inside
    :func:`reusing_lowerings` with this memo, :func:`support` lowers such a controller
    once, and a run's controller arrays are copies of the arrays made for its first run
    at that control period (its initial state included), with ``same`` decided for each
    run's plant.  The caller promises not to change a controller's laws while the memo
    holds it (a law's parameters are read when it is lowered).

    Parameters
    ----------
    keep : int, optional
        Controllers kept, the most recently used.

    Attributes
    ----------
    lowerings, arrays_made : int
        Lowerings and controller arrays made (the other runs found them).
    """

    def __init__(self, keep: int = 16) -> None:
        if keep < 1:
            raise ValueError(f"keep={keep!r}; expected at least one controller")
        self.keep = int(keep)
        self._entries: OrderedDict[int, dict[str, Any]] = OrderedDict()
        self.lowerings = 0
        self.arrays_made = 0

    def _entry(self, controller: Any) -> dict[str, Any]:
        key = id(controller)
        entry = self._entries.get(key)
        if entry is None or entry["controller"] is not controller:
            # the controller is kept in its entry: its id cannot be reused meanwhile
            entry = {"controller": controller, "lowered": None, "arrays": {}}
            self._entries[key] = entry
            while len(self._entries) > self.keep:
                self._entries.popitem(last=False)
        self._entries.move_to_end(key)
        return entry

    def lowered(self, controller: Any, lower: Callable[[], Any]) -> Any:
        """``lower()``, made once for ``controller``.

        Parameters
        ----------
        controller : Law
        lower : callable
            ``controller.lower``.

        Returns
        -------
        LoweredController
        """
        entry = self._entry(controller)
        if entry["lowered"] is None:
            entry["lowered"] = lower()
            self.lowerings += 1
        return entry["lowered"]

    def arrays(self, controller: Any, lowered: Any, period: float, plant_model: Any,
               make: Callable[[], tuple[ControllerArrays, Any, Any]]
               ) -> tuple[ControllerArrays, Any, Any]:
        """A run's controller arrays, module and log layout: copies of ``make()``'s.

        Parameters
        ----------
        controller : Law
        lowered : LoweredController
            Its lowering (the arrays are made of this one).
        period : float
        plant_model : CompiledModel or None
            The run's plant's compiled model (``same`` is decided with it).
        make : callable
            ``(arrays, module, layout)`` of a first run at ``period``.

        Returns
        -------
        arrays : ControllerArrays
        module : module
        layout : Any
            What ``make`` gave, not copied.
        """
        store = self._entry(controller)["arrays"]  # per period, of the lowering kept
        hit = store.get(float(period))
        if hit is None or hit[0] is not lowered:
            hit = store[float(period)] = (lowered, *make())
            self.arrays_made += 1
        _, template, module, layout = hit
        arrays = ControllerArrays(*(x.copy() if isinstance(x, np.ndarray) else x
                                    for x in template))
        return arrays._replace(**_sharing(plant_model, compiled_of(lowered.model))), \
            module, layout


_MEMO = threading.local()


def active_memo() -> LoweringMemo | None:
    """The :class:`LoweringMemo` of :func:`reusing_lowerings` in this thread, or None.

    Returns
    -------
    LoweringMemo or None
    """
    return getattr(_MEMO, "memo", None)


@contextlib.contextmanager
def reusing_lowerings(memo: LoweringMemo) -> Iterator[LoweringMemo]:
    """Within: runs in this thread reuse ``memo``'s lowerings (:class:`LoweringMemo`).

    Parameters
    ----------
    memo : LoweringMemo

    Yields
    ------
    LoweringMemo
    """
    previous = active_memo()
    _MEMO.memo = memo
    try:
        yield memo
    finally:
        _MEMO.memo = previous


def controller_arrays(lowered: LoweredController, period: float,
                      states: list[np.ndarray], plant_model: Any = None
                      ) -> tuple[ControllerArrays, Any]:
    """A lowered controller's arrays and the compiled loop for its kernels.

    Parameters
    ----------
    lowered : LoweredController
    period : float
        The control period.
    states : list of numpy.ndarray
        Each law's initial flat state (copied).
    plant_model : CompiledModel, optional
        The plant's compiled model; when its numbers equal the controller's, the loop
        shares the plant's mass matrix.

    Returns
    -------
    arrays : ControllerArrays
    module : module
        The generated loop (:func:`scara_pin.engines.registry.loop_module`).
    """
    model = lowered.model
    cm = compiled_of(model)
    nv = model.nv
    laws = lowered.laws
    kernels, kinds = kernel_kinds([lw.kernel for lw in laws])
    refs = [lw.compiled_reference if isinstance(lw.compiled_reference, LoweredReference)
            else None for lw in laws]
    ref_kernels, ref_kinds = kernel_kinds([r.kernel for r in refs if r is not None])
    it = iter(ref_kinds)
    ref_kind = np.array([next(it) if r is not None else -1 for r in refs], dtype=np.int64)
    width = max([3, nv, *(r.size for r in refs if r is not None)])
    _, log_size, lo = log_offsets(lowered)
    fr_paths, fr_reals = [], []
    for lw in laws:
        if lw.frame is None:
            fr_paths.append(np.zeros(0, dtype=np.int64))
            fr_reals.append(np.zeros(0))
            continue
        path, real = frame_arrays(model.pin_model, cm, lw.frame[0], lw.frame[1])
        fr_paths.append(path)
        fr_reals.append(real)
    fr_path, fr_off = _pool(fr_paths, np.int64)
    real_w = max([1, *(len(x) for x in fr_reals)])
    fr_real = np.zeros((len(laws), real_w))
    for i, x in enumerate(fr_reals):
        fr_real[i, :len(x)] = x
    mask = np.zeros(nv, dtype=np.bool_)
    for lw in laws:
        mask[lw.joints] = True
    p_pool, p_off = _pool([lw.params for lw in laws], float)
    ip_pool, ip_off = _pool([lw.iparams for lw in laws], np.int64)
    st, s_off = _pool([np.array(s, dtype=float) for s in states], float)
    so_pool, so_off = _pool([state_offsets(lw.law) for lw in laws], np.int64)
    lo_pool, lo_off = _pool(lo, np.int64)
    ref_pool, ref_off = _pool([r.data if r is not None else np.zeros(0) for r in refs], float)
    sharing = _sharing(plant_model, cm)
    arrays = ControllerArrays(
        *cm.arrays, cm.workspace(), sharing["same"], sharing["same_kin"],
        np.array(kinds, dtype=np.int64), p_pool,
        p_off, ip_pool, ip_off, st, s_off, so_pool, so_off, lo_pool, lo_off,
        np.full(log_size, np.nan), ref_kind, ref_pool, ref_off,
        np.array([r.size if r is not None else 0 for r in refs], dtype=np.int64),
        np.array([lw.frame is not None for lw in laws], dtype=np.bool_), fr_path, fr_off,
        fr_real, np.zeros((max(1, cm.njoints), 12)), mask,
        any(lw.needs_mass or lw.needs_inverse for lw in laws),
        any(lw.needs_inverse for lw in laws), float(period), np.zeros((nv, nv)),
        np.zeros((nv, nv)), np.zeros((nv, nv)), np.zeros((nv, nv)),
        np.zeros((len(laws), 3, width)), np.zeros((len(laws), frame_width(nv))),
        np.zeros((8 + 2 * nv, nv)), np.zeros(nv), np.zeros(nv), np.zeros(nv),
        np.zeros((nv, nv)), np.zeros(nv))
    return arrays, loop_module(kernels, ref_kernels, {"C": ControllerArrays._fields,
                                                      "P": PlantArrays._fields,
                                                      "WORK": LoopWork._fields})


def decode_failure(lowered: LoweredController, ret: int, t: float, q: np.ndarray,
                   period: float = math.nan, t_last: float = math.nan) -> ScaraPinError:
    """The error of a failed compiled sample (``1000 code - law index``).

    Parameters
    ----------
    lowered : LoweredController
    ret : int
        What the loop returned (< 0).
    t : float
    q : numpy.ndarray
    period, t_last : float, optional
        The control period and the previous sample's time.

    Returns
    -------
    ScaraPinError
    """
    li, code = (-ret) % 1000, -((-ret) // 1000)
    return kernel_error(code, lowered.laws[li].law, t, q, period, t_last)


class CompiledSession:
    """A law running compiled in a loop of yours: one sample per call.

    Made by ``law.start(period, engine="compiled")``; it is called like the reference
    session (:class:`scara_pin.control.LawSession`), ``tau = session(t, q, v)``, on the
    law's own compiled model, with the same kernels.

    Parameters
    ----------
    law : Law
        A law with a kernel (:meth:`~scara_pin.control.Law.lower`).
    period : float
        The control period [s].

    Attributes
    ----------
    law : Law
    state : LawState
        The run's memory (views of the compiled arrays: updated by each call).
    log : dict of str to numpy.ndarray
        The last sample's log rows (views of the compiled row).
    """

    def __init__(self, law: Any, period: float) -> None:
        lowered = law.lower()
        reason = _controller_reason(lowered)
        if reason is not None:
            raise EngineUnsupported(f"engine='compiled' cannot run {type(law).__name__}: "
                                    f"{reason}")
        if not (math.isfinite(period) and period > 0.0):
            raise EngineUnsupported(f"engine='compiled' needs a control period > 0, got "
                                    f"{period!r}")
        self.law = law
        state = law.initial_state(period)
        children = getattr(state, "children", None) or (state,)
        # its own model's M and nle (sample_once) serve the laws and the RNEA: "same"
        arrays, module = controller_arrays(lowered, period, [s.flat for s in children],
                                           compiled_of(lowered.model))
        self._arrays = arrays
        self._ref = ControllerRef(arrays)
        self._sample = module.sample_once
        self._lowered = lowered
        for cs, lo, hi in zip(children, arrays.s_off[:-1], arrays.s_off[1:], strict=True):
            flat = arrays.state[lo:hi]
            for name in list(cs):  # the state's entries become views of the compiled arrays
                old = cs[name]
                off = (old.__array_interface__["data"][0]
                       - cs.flat.__array_interface__["data"][0]) // 8
                cs[name] = flat[off:off + old.size].reshape(old.shape)
            cs.flat = flat
        self.state = state
        layout, _, _ = log_offsets(lowered)
        self.log = {name: arrays.log[off:off + math.prod(shape)]
                    .reshape(shape) for name, (off, shape) in layout.items()}
        self._tau = np.zeros(lowered.model.nv)
        self._nq, self._nv = lowered.model.nq, lowered.model.nv
        self._q_shape, self._v_shape = (self._nq,), (self._nv,)
        self._t_last = math.nan

    def __call__(self, t: float, q: Any, v: Any) -> np.ndarray:
        """One control sample.

        Parameters
        ----------
        t : float
        q, v : array_like
            Measured configuration and velocity.

        Returns
        -------
        numpy.ndarray
            The torque (a new array).
        """
        # float vectors of the right sizes go straight in (a strided one too: numba then
        # runs a variant for it); anything else is converted, or refused by name
        if not (type(q) is np.ndarray and q.dtype is _F64 and q.shape == self._q_shape):
            q = self._vector(q, "q", self._nq)
        if not (type(v) is np.ndarray and v.dtype is _F64 and v.shape == self._v_shape):
            v = self._vector(v, "v", self._nv)
        code = self._sample(float(t), q, v, self._ref, self._tau)
        if code < 0:
            raise decode_failure(self._lowered, code, float(t), q, self._arrays.T,
                                 self._t_last)
        self._t_last = float(t)
        return self._tau.copy()

    def _vector(self, x: Any, name: str, size: int) -> np.ndarray:
        try:
            arr = np.ascontiguousarray(x, dtype=float)
        except (TypeError, ValueError):
            raise ShapeError(f"{type(self.law).__name__}: {name} must be a vector of "
                             f"numbers, got {x!r}") from None
        if arr.shape != (size,):
            raise ShapeError(f"{type(self.law).__name__}: {name} must have shape ({size},), "
                             f"got {arr.shape}")
        return arr


SESSIONS["compiled"] = CompiledSession  # law.start(period, engine="compiled")
