"""Compiled kernels: numba's ``njit`` when numba is there, plain Python otherwise.

The kernels of the laws, the set-valued solver, the friction step and the signals are
compiled on first use and cached on disk (numba's ``cache=True``), so only the first run
after an install pays the compilation (tens of seconds for a whole closed loop).

A kernel can also run *interpreted*: :func:`interpreted` gives the Python function a
kernel was compiled from, calling the Python functions of the kernels it calls in turn,
so that nothing is compiled.  Inside :func:`interpreting` (the ``"interpreted"``
engine, which a first run uses while its compiled loop is built), the call sites that run
kernels from Python (the reference engine, the plant, the signals) call them through
:func:`current`, which returns the interpreted function there and the compiled one
elsewhere.  Both are the same source, executed in IEEE double precision with no
reassociation (numba's default, no ``fastmath``).
"""

from __future__ import annotations

import contextlib
import threading
import types
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

__all__ = ["call_address", "current", "inline_jit", "interpreted", "interpreting", "jit",
           "unowned"]

F = TypeVar("F", bound=Callable)

try:
    import numba

    _njit = numba.njit(cache=True, nogil=True)
    _inline_njit = numba.njit(cache=True, nogil=True, inline="always")
except ImportError:  # pragma: no cover - numba is a dependency; this keeps it optional
    _njit = _inline_njit = None


def jit(fn: F) -> F:
    """Compile ``fn`` in nopython mode with an on-disk cache (identity without numba).

    Parameters
    ----------
    fn : callable

    Returns
    -------
    callable
    """
    return fn if _njit is None else _njit(fn)


def inline_jit(fn: F) -> F:
    """As :func:`jit`, and inlined into the compiled functions that call it.

    For a loop's pieces that are called every step: numba inlines the function's code
    into its caller (``inline="always"``), so that the arrays of a large structure are
    not handed over, reference-counted, at each call.

    Parameters
    ----------
    fn : callable

    Returns
    -------
    callable
    """
    return fn if _inline_njit is None else _inline_njit(fn)


def unowned(a: Any) -> Any:
    """``a`` itself; in compiled code, a view of array ``a`` whose references are not counted.

    numba counts the references to an array's memory with an atomic add and subtract:
    each view a compiled function makes (a slice, a row) and each array handed to a
    compiled function raises and lowers its owner's count.  In the closed loop that is
    about a hundred counts a step, and a sampling profile found 40 % of the loop's
    compiled time in them.  The view returned here has no owner (numba's ``meminfo`` is
    null), so that it and every view made of it are not counted: with its arguments and
    its workspace read so, the paper's loop ran × 0.69-0.73 (best of 9, 4 pairs), the
    same numbers bit for bit.

    Only for memory that something else keeps alive for as long as the view is used: the
    closed loop applies it to its arguments, which its caller holds until the loop
    returns; never to an array the compiled function allocates itself, nor to a view that
    is returned or stored.  Anything but an array is returned as it is.

    Parameters
    ----------
    a : numpy.ndarray or any
        The array (or a number, returned as it is).

    Returns
    -------
    numpy.ndarray or any
        In Python, ``a``; in compiled code, an array of ``a``'s type, data, shape and
        strides without an owner.
    """
    return a


if _njit is not None:
    from numba.core import cgutils
    from numba.core import types as nb_types
    from numba.extending import intrinsic, overload

    @intrinsic
    def _unowned_view(typingctx: Any, arr: Any) -> Any:
        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            aryty = sig.args[0]
            src = context.make_array(aryty)(context, builder, value=args[0])
            view = context.make_array(aryty)(context, builder)
            view.meminfo = cgutils.get_null_value(src.meminfo.type)  # no owner: not counted
            view.parent = cgutils.get_null_value(src.parent.type)  # never boxed back
            view.nitems = src.nitems
            view.itemsize = src.itemsize
            view.data = src.data
            view.shape = src.shape
            view.strides = src.strides
            return view._getvalue()

        return arr(arr), codegen

    # no annotations: numba compares the overload's parameters with the implementation's
    @overload(unowned, inline="always")
    def _unowned_compiled(a):  # type: ignore[no-untyped-def]
        if isinstance(a, nb_types.Array):
            return lambda a: _unowned_view(a)
        return lambda a: a


def call_address(address: int, arrays: tuple) -> None:
    """Call the C function at ``address`` with the data pointers of ``arrays``.

    The function is ``void f(double *a0, double *a1, ...)``, one pointer per array (a
    numba ``cfunc`` of that signature, whose body views each pointer as an array of a
    shape it knows: :mod:`scara_pin.engines.straight_line`).  Compiled, this is one
    indirect call, which lets a loop compiled once for every robot call a kernel compiled
    for one robot's structure: the loop's machine code holds no address, so it is cached
    on disk like any other, and the address is data (0 is no function).

    Only for an address this process got from such a function, kept alive while it is
    called, and arrays of the shapes it was compiled for: nothing can check either here.

    Parameters
    ----------
    address : int
        The function's address (``cfunc.address``), not 0.
    arrays : tuple of numpy.ndarray
        C-contiguous float64 arrays (a compiled caller's that are not fails to compile).
    """
    import ctypes

    import numpy as np

    for i, a in enumerate(arrays):
        if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous):
            raise TypeError(f"call_address: arrays[{i}] is not a C-contiguous float64 array")
    if not address:
        raise ValueError("call_address: address 0 is no function")
    fn = ctypes.CFUNCTYPE(None, *(ctypes.c_void_p,) * len(arrays))(address)
    fn(*(a.ctypes.data for a in arrays))


if _njit is not None:
    from llvmlite import ir as _ir

    @intrinsic
    def _call_address(typingctx: Any, address: Any, arrays: Any) -> Any:
        if not (isinstance(address, nb_types.Integer) and isinstance(arrays, nb_types.BaseTuple)
                and all(isinstance(a, nb_types.Array) and a.dtype == nb_types.float64
                        and a.layout == "C" for a in arrays)):
            return None  # numba then reports no matching signature

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            dbl = _ir.PointerType(_ir.DoubleType())
            ptrs = []
            for i, ty in enumerate(sig.args[1]):
                ary = context.make_array(ty)(context, builder,
                                             value=builder.extract_value(args[1], i))
                ptrs.append(builder.bitcast(ary.data, dbl))
            fnty = _ir.FunctionType(_ir.VoidType(), [dbl] * len(ptrs))
            builder.call(builder.inttoptr(args[0], fnty.as_pointer()), ptrs)
            return context.get_dummy_value()

        return nb_types.void(address, arrays), codegen

    @overload(call_address, inline="always")
    def _call_address_compiled(address, arrays):  # type: ignore[no-untyped-def]
        return lambda address, arrays: _call_address(address, arrays)


_INTERPRETED: dict[int, Callable] = {}
_INTERPRETED_LOCK = threading.Lock()
_MODE = threading.local()


def interpreted(fn: F) -> F:
    """The Python function that the compiled kernel ``fn`` is compiled from, interpreted.

    The compiled functions it calls by their global names are replaced by their own
    interpreted functions (recursively), so calling the result compiles nothing.  The
    same Python function is returned for the same kernel.  A function that is not
    compiled is returned as it is.

    Parameters
    ----------
    fn : callable
        A function decorated with :func:`jit` or :func:`inline_jit`.

    Returns
    -------
    callable
        Takes the same arguments and returns the same values as ``fn``.
    """
    py = getattr(fn, "py_func", None)
    if py is None:
        return fn
    with _INTERPRETED_LOCK:
        return _interpreted_locked(fn, py)


def _interpreted_locked(fn: Any, py: Any) -> Any:
    got = _INTERPRETED.get(id(fn))
    if got is not None:
        return got
    glob: dict[str, Any] = {}
    clone = types.FunctionType(py.__code__, glob, py.__name__, py.__defaults__,
                               py.__closure__)
    clone.__kwdefaults__ = py.__kwdefaults__
    clone.__doc__, clone.__module__, clone.__qualname__ = py.__doc__, py.__module__, \
        py.__qualname__
    _INTERPRETED[id(fn)] = clone  # before the globals: kernels that call each other
    _KEEP.append(fn)  # the id stays this kernel's
    for name, value in py.__globals__.items():
        inner = getattr(value, "py_func", None)
        if inner is not None and hasattr(value, "overloads"):
            glob[name] = _interpreted_locked(value, inner)
        else:
            glob[name] = value
    return clone


_KEEP: list[Any] = []


@contextlib.contextmanager
def interpreting() -> Iterator[None]:
    """Within this context, in this thread, :func:`current` gives interpreted kernels.

    Yields
    ------
    None
    """
    before = getattr(_MODE, "on", False)
    _MODE.on = True
    try:
        yield
    finally:
        _MODE.on = before


def current(fn: F) -> F:
    """``fn`` as it runs here: :func:`interpreted` inside :func:`interpreting`, else ``fn``.

    Parameters
    ----------
    fn : callable
        A compiled kernel.

    Returns
    -------
    callable
    """
    return interpreted(fn) if getattr(_MODE, "on", False) else fn
