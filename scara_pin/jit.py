"""Compiled kernels: numba's ``njit`` when numba is there, plain Python otherwise.

The kernels of the set-valued solver, the friction step and the trajectories are
compiled on first use and cached on disk (numba's ``cache=True``), so only the first run
after an install pays the compilation (a few seconds).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

__all__ = ["inline_jit", "jit"]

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
