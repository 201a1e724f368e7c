r"""The controller protocol: how a control law meets :func:`scara_pin.simulate`.

This module is the one place where the protocol is written down.

**A controller is either of two things.**

1. *Any callable* ``f(t, q, v) -> tau``: a function, a lambda, a bound method.  It is
   sampled every control period and its output held in between (zero-order hold).  It
   has no declared memory and writes no logs.

2. *A* :class:`Law`: an object that declares what it needs instead of keeping it:

   - :attr:`Law.period`: the sampling period the law was built for [s], or ``None`` when it
     takes the period of the run.  The period is given once: ``simulate(...,
     control_period=T)`` hands ``T`` to a law built without one; a law built with another
     period is refused before the first step, naming both values; with no
     ``control_period`` the law's own period is used.
   - :attr:`Law.state_shapes`: its memory, ``{name: shape}`` (an integral, the previous
     sample, an estimate, a solver's warm start).  :meth:`Law.initial_state` makes a fresh
     :class:`LawState` for a run; :meth:`Law.output` reads and updates it.  The law object
     itself never changes while it runs, so one law can serve several runs and several
     stacks, in any order and at once, and every run starts from the same state.
   - :attr:`Law.log_shapes`: the channels it logs, ``{name: shape}`` of one sample
     (sliding variables ``s``, switching values ``xi``, desired positions ``q_des``, ...).
     The run allocates them before the first step, filled with NaN, and hands
     :meth:`Law.output` one row to write into at each sample; the result records the rows
     (time-major, held between samples) as ``result.logs[name]``.

   :func:`scara_pin.simulate` owns each run's state and log rows: it calls
   ``state = law.initial_state(period)`` once, then ``tau = law.output(t, q, v, state,
   log)`` at every sample.  Outside ``simulate`` (your own loop, another physics engine)
   :meth:`Law.start` gives the same thing as an object: ``run = law.start(period)``, then
   ``tau = run(t, q, v)``, with ``run.state`` and ``run.log`` to look at.

**Kernels: one numeric definition, two engines.**  A law that can run compiled says so
by :meth:`Law.lower`, which returns a :class:`LoweredLaw`: its *kernel* (a numba
function, registered with :func:`scara_pin.engines.registry.law_kernel`), its numbers
(``params``, ``iparams``) and what it needs each sample (the mass matrix, its inverse,
its reference signal ``(q_d, q̇_d, q̈_d)``, the kinematics of a frame point).  The kernel
is the law's only numeric definition: the reference engine calls it from its Python
loop with Pinocchio's quantities, the compiled engine from numba with the compiled
dynamics, and :meth:`Law.start` with ``engine="compiled"`` from a loop of yours.  Its
signature is fixed::

    kernel(t, T, q, v, M, Minv, ref, frame, p, ip, st, so, log, lo, work, a, extra) -> int

``t, T``: the sample's time and the control period; ``q, v``: the measured state;
``M, Minv``: the controller's mass matrix and its inverse at ``q`` (``Minv`` filled when
the law asks for it; inputs only: a kernel never writes them, for with the plant's own
model they are the plant's, which its step then uses); ``ref``: rows ``q_d, q̇_d,
q̈_d`` of its reference at ``t``;
``frame``: its frame point's kinematics (:mod:`scara_pin.engines.layout`);
``p, ip``: its numbers; ``st`` its state, flat, with ``so`` the offset of each entry of
:attr:`Law.state_shapes` in declared order; ``log`` the sample's flat log row with ``lo``
the offset of each of its :attr:`Law.log_shapes` channels; ``work`` scratch
(``8 + 2 nv`` rows of ``nv``); it *adds*
its joint accelerations to ``a`` and its torques to ``extra``: the engine's torque is
``[RNEA(q, v, a)]_J + extra_J`` on the law's joints ``J``.  It returns 0, or a negative
code (:data:`KERNEL_ERRORS`) that the engine turns into the law's error.  A law without a
kernel (a Python callable, a user's :class:`Law` with only :meth:`Law.output`) runs on
the reference engine, and ``engine="auto"`` says why.

Each consumer owns its Pinocchio workspace: a law that needs one makes it in
:meth:`Law.initial_state` (``model.create_data()``) and keeps it in ``state.data``; the
plant has its own.  Nothing is shared between runs.

Writing a law takes a few lines::

    class IntegralAction(Law):
        def __init__(self, nv, ki):
            self.ki = ki
            self.state_shapes = {"integral": (nv,)}
            self.log_shapes = {"integral": (nv,)}

        def output(self, t, q, v, state, log):
            state["integral"] += state.period * -q        # drive q to 0
            log["integral"][:] = state["integral"]
            return self.ki * state["integral"]
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeAlias

import numpy as np

from scara_pin.errors import ScaraPinError, ShapeError, StepSizeError

__all__ = [
    "KERNEL_ERRORS",
    "SESSIONS",
    "Controller",
    "Law",
    "LawSession",
    "LawState",
    "LoweredController",
    "LoweredLaw",
    "LoweredReference",
    "check_controller",
    "resolve_period",
]

#: What a kernel's negative return codes mean (the engines raise them as errors).
KERNEL_ERRORS = {
    -1: "the implicit switching solve did not converge",
    -2: "an implicit law was called after another interval than its control period",
    -3: "the task Jacobian lost rank",
}


class LawState(dict):
    """One run's memory of a :class:`Law`: its declared arrays by name, plus the run's period.

    It is a ``dict`` of the arrays declared in :attr:`Law.state_shapes` (``state["s_prev"]``).
    Besides, a law may keep per-run constants and workspaces as attributes (``state.data``
    for a Pinocchio ``Data``); they belong to the run, never to the law.

    Parameters
    ----------
    period : float
        The run's control period [s].
    arrays : mapping of str to numpy.ndarray, optional
        The initial memory.

    Attributes
    ----------
    period : float
        The control period of the run [s].
    """

    def __init__(self, period: float, arrays: Mapping[str, np.ndarray] | None = None) -> None:
        super().__init__(arrays or {})
        self.period = float(period)


class Law:
    """Base class of control laws with declared state, logs and period.

    Subclasses set :attr:`state_shapes`, :attr:`log_shapes` and :attr:`period` (in
    ``__init__`` or as class attributes) and implement :meth:`output`; they may override
    :meth:`initial_state` to start from other values than zeros or to add a workspace.

    Attributes
    ----------
    period : float or None
        The sampling period the law was built for [s]; None: it takes the run's.
    needs_period : bool
        True when the law cannot run without a period (an implicit discretisation): a
        direct call of a law without one is refused.
    state_shapes : dict of str to tuple of int
        Declared memory: name -> shape.  :meth:`initial_state` allocates it (zeros).
    log_shapes : dict of str to tuple of int
        Declared log channels: name -> shape of one sample.
    nq, nv : int or None
        Sizes of the configuration and velocity the law expects (checked when the law is
        called directly or through :meth:`start`); None: not checked.
    """

    nq: int | None = None
    nv: int | None = None
    period: float | None = None
    needs_period: bool = False
    state_shapes: dict[str, tuple[int, ...]] = {}  # noqa: RUF012 - read-only default
    log_shapes: dict[str, tuple[int, ...]] = {}  # noqa: RUF012 - read-only default

    def initial_state(self, period: float) -> LawState:
        """A fresh memory for one run: every declared array, zeros.

        Parameters
        ----------
        period : float
            The run's control period [s].

        Returns
        -------
        LawState
        """
        return LawState(period, {name: np.zeros(shape) for name, shape in
                                 self.state_shapes.items()})

    def output(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        state: LawState,
        log: Mapping[str, np.ndarray],
    ) -> np.ndarray:
        """The control at one sample; updates ``state`` and writes ``log`` in place.

        Parameters
        ----------
        t : float
            Time of the sample [s].
        q, v : numpy.ndarray
            Measured configuration (nq,) and velocity (nv,).
        state : LawState
            This run's memory (from :meth:`initial_state`).
        log : mapping of str to numpy.ndarray
            One row per declared channel, to write into (NaN-filled before the first
            sample; a channel not written keeps its last value).

        Returns
        -------
        numpy.ndarray, shape (nv,)
            The torque to hold until the next sample.
        """
        raise NotImplementedError(f"{type(self).__name__} does not implement output()")

    def new_log(self) -> dict[str, np.ndarray]:
        """One NaN-filled row per declared log channel.

        Returns
        -------
        dict of str to numpy.ndarray
        """
        return {name: np.full(shape, np.nan) for name, shape in self.log_shapes.items()}

    def start(self, period: float | None = None, *, engine: str = "reference") -> Any:
        """A running instance of the law for your own loop (or another physics engine).

        Parameters
        ----------
        period : float, optional
            The control period [s]; default the law's own (:attr:`period`).
        engine : {"reference", "compiled"}, optional
            ``"reference"`` (default): :meth:`output` from Python, around Pinocchio;
            ``"compiled"``: the law's kernels from numba, on its model's compiled dynamics
            (:class:`scara_pin.engines.compiled.CompiledSession`), the same numbers per
            sample (tested to 1e-12) for a fraction of the cost.

        Returns
        -------
        LawSession or CompiledSession
            Call it as ``tau = session(t, q, v)`` once per sample; ``.state`` and ``.log``.

        Raises
        ------
        EngineUnsupported
            ``engine="compiled"`` for a law without a kernel (the message says why).
        """
        resolved = resolve_period(self, period, None)
        factory = SESSIONS.get(engine)
        if factory is None:
            raise ScaraPinError(f"engine={engine!r}; expected one of {sorted(SESSIONS)}")
        return factory(self, resolved)

    def __call__(self, t: float, q: Any, v: Any) -> np.ndarray:
        """The law's output at one sample from a fresh state (no memory between calls).

        Parameters
        ----------
        t : float
        q, v : array_like
            Configuration (nq,) and velocity (nv,).

        Returns
        -------
        numpy.ndarray, shape (nv,)
        """
        return self.start()(t, q, v)

    def lower(self) -> LoweredController | str:
        """The law as its kernel and arrays for both engines, or why it has none.

        Laws of :mod:`scara_pin.controllers` override it; a law that only implements
        :meth:`output` runs on the reference engine.

        Returns
        -------
        LoweredController or str
        """
        return f"the law {type(self).__name__} has no kernel (it only implements output())"

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description (for results).

        Returns
        -------
        dict
        """
        return {"law": type(self).__name__, "period": self.period}


#: What :func:`scara_pin.simulate` accepts as a controller.
Controller: TypeAlias = Law | Callable[[float, np.ndarray, np.ndarray], Any]


def _same_period(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-9 * max(abs(a), abs(b))


def resolve_period(law: Any, control_period: float | None, dt: float | None) -> float:
    """The period a controller runs at; refuses a law built for another period.

    Parameters
    ----------
    law : Law or callable
        The controller.
    control_period : float or None
        The period asked of the run (``simulate``'s ``control_period``).
    dt : float or None
        The plant step: the period when neither the run nor the law gives one.

    Returns
    -------
    float
        NaN when no period is known and the law does not need one.

    Raises
    ------
    StepSizeError
        The law was built for another period than ``control_period``, or no period is
        known for a law that needs one.
    """
    own = law.period if isinstance(law, Law) else None
    if own is not None and not (isinstance(own, int | float) and math.isfinite(own)
                                and own > 0.0):
        raise StepSizeError(f"{type(law).__name__}.period={own!r}; expected a finite value > 0")
    if own is not None and control_period is not None and not _same_period(own,
                                                                           control_period):
        raise StepSizeError(
            f"{type(law).__name__} was built for a period of {own!r} s but the run's "
            f"control_period is {control_period!r} s; give the period once (build the law "
            "without one, or drop control_period)"
        )
    period = own if own is not None else control_period if control_period is not None else dt
    if period is None:
        if isinstance(law, Law) and law.needs_period:
            raise StepSizeError(
                f"{type(law).__name__} needs a control period: build it with one, or give "
                "the period to start() or simulate()"
            )
        return math.nan  # nothing asked for one: a law that reads it sees NaN, not 0
    return float(period)


class LawSession:
    """A law running in a loop of yours: the state and logs of one run, and its clock.

    Made by :meth:`Law.start`.  Each call is one control sample.

    Parameters
    ----------
    law : Law
        The law.
    period : float
        The control period [s].

    Attributes
    ----------
    law : Law
    state : LawState
        The run's memory, updated by each call.
    log : dict of str to numpy.ndarray
        The last sample's log rows.
    """

    def __init__(self, law: Law, period: float) -> None:
        self.law = law
        self.state = law.initial_state(period)
        self.log = law.new_log()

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
            The torque.
        """
        law = self.law
        q = _vector(law, "q", q, law.nq)
        v = _vector(law, "v", v, law.nv)
        return np.asarray(law.output(float(t), q, v, self.state, self.log), dtype=float)


def _vector(law: Law, name: str, x: Any, size: int | None) -> np.ndarray:
    who = type(law).__name__
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ShapeError(f"{who}: {name} must be a vector of numbers, got {x!r}") from None
    if arr.ndim != 1 or (size is not None and arr.shape != (size,)):
        want = f"({size},)" if size is not None else "a vector (1-D)"
        raise ShapeError(f"{who}: {name} must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ShapeError(f"{who}: {name} has non-finite entries {arr.tolist()}")
    return arr


def check_controller(controller: Any) -> None:
    """Refuse what is neither a :class:`Law` nor a callable.

    Parameters
    ----------
    controller : object

    Raises
    ------
    ScaraPinError
    """
    if not (isinstance(controller, Law) or callable(controller)):
        raise ScaraPinError(
            f"controller is a {type(controller).__name__}; expected a callable "
            "(t, q, v) -> tau or a scara_pin.control.Law"
        )


@dataclass(frozen=True, eq=False)
class LoweredReference:
    """A reference signal (joint trajectory or task path) as its compiled kernel sees it.

    Attributes
    ----------
    kernel : callable
        A reference kernel ``kernel(t, data, n, out)`` writing ``q_d, q̇_d, q̈_d`` into the
        rows of ``out`` (3, >= n), registered with
        :func:`scara_pin.engines.registry.reference_kernel`.
    data : numpy.ndarray
        Its numbers.
    size : int
        ``n``, the signal's size.
    """

    kernel: Any
    data: np.ndarray
    size: int


@dataclass(frozen=True, eq=False)
class LoweredLaw:
    """A law as both engines run it: its kernel, its numbers and what it needs.

    Attributes
    ----------
    law : Law
        The law (its name and declared state and logs).
    kernel : callable
        The law's kernel (module docstring), registered with
        :func:`scara_pin.engines.registry.law_kernel`.
    joints : numpy.ndarray of int
        Velocity indices where the engine applies ``[RNEA(q, v, a)] + extra``.
    params : numpy.ndarray of float
    iparams : numpy.ndarray of int
    needs_mass, needs_inverse : bool
        It reads ``M`` / ``Minv``.
    reference : callable or None
        ``t -> (q_d, q̇_d, q̈_d)`` (the law's trajectory or path) for the reference engine.
    compiled_reference : LoweredReference or str or None
        The same signal as a kernel, or why it has none (a trajectory of Python functions).
    frame : tuple of (int, numpy.ndarray) or None
        The Pinocchio frame id and point offset whose kinematics the law reads.
    """

    law: Any
    kernel: Any
    joints: np.ndarray
    params: np.ndarray
    iparams: np.ndarray
    needs_mass: bool = False
    needs_inverse: bool = False
    reference: Callable[[float], tuple] | None = None
    compiled_reference: LoweredReference | str | None = None
    frame: tuple[int, np.ndarray] | None = None


@dataclass(frozen=True, eq=False)
class LoweredController:
    """A controller as the engines run it: its laws on one model, in order.

    Attributes
    ----------
    model : RobotModel
        The controller's model.
    laws : tuple of LoweredLaw
    log_shapes : dict of str to tuple of int
        The controller's log channels (a :class:`~scara_pin.controllers.Stack`'s merged).
    log_views : tuple of dict
        Per law, ``{channel: (start, stop)}``: where in the channel the law writes (the
        whole channel, or its slice of a concatenated one).
    """

    model: Any
    laws: tuple[LoweredLaw, ...]
    log_shapes: dict[str, tuple[int, ...]] = field(default_factory=dict)
    log_views: tuple[dict[str, tuple[int, int]], ...] = ()


#: How :meth:`Law.start` makes a session, by engine: the reference session here; the
#: compiled engine (:mod:`scara_pin.engines.compiled`, which sits above this protocol)
#: adds ``"compiled"`` when it is imported (``import scara_pin`` does).
SESSIONS: dict[str, Callable[[Law, float], Any]] = {"reference": LawSession}
