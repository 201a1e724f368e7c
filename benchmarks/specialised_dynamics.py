"""A robot's mass matrix and nonlinear effects as straight-line code: the engine's own
:func:`~scara_pin.engines.dynamics.crba_nle_into` traced on symbols, with the robot's
structure folded in (``python benchmarks/bench_specialised_dynamics.py`` times it).

The compiled kernels walk a joint tree held in arrays (:mod:`scara_pin.engines.dynamics`):
for every joint they branch on its kind, read its axis and its placement's rotation, and
multiply through 3 x 3 rotations and spatial inertias whatever zeros these hold.  Here
that same Python source (:func:`scara_pin.jit.interpreted`) is run once on symbols:

* the structure is known: the tree (``jint``), each joint's axis and placement rotation
  (``jreal``'s axis and rotation columns) and gravity are numbers, so the branches are
  taken as the model has them and the loops unrolled;
* everything a run or a sweep may change is a symbol read from the arrays: the
  configuration and velocity, each body's mass, first moment and rotational inertia,
  each placement's translation, the armature;
* an operation on two numbers is computed (as the kernel would, in float64); ``x * 0``,
  ``x * 1``, ``x + 0`` and ``0 + x`` are folded (exact for finite ``x`` but for the sign
  of a zero); every other operation is one line, in the kernel's order.

The result is the kernel's arithmetic, minus the operations on structural zeros and ones
and the indexing: the same numbers (a zero's sign aside), as :func:`specialised_kernel`'s
users check.  It is an experiment, not the engine's: see the benchmark README for what
it measured and what using it in the closed loop would take.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from scara_pin.engines.compiled_model import _R_AXIS, _R_ROT, _W_P, _W_R
from scara_pin.engines.dynamics import crba_nle_into
from scara_pin.jit import interpreted

__all__ = ["specialised_kernel", "specialised_source"]


class _Trace:
    """The lines written so far and the counter of their temporaries."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.count = 0

    def emit(self, expr: str) -> _Sym:
        self.count += 1
        name = f"t{self.count}"
        self.lines.append(f"{name} = {expr}")
        return _Sym(self, name=name)


class _Sym:
    """A number (``c``) or a named temporary of the trace; arithmetic emits lines."""

    __slots__ = ("c", "name", "trace")

    def __init__(self, trace: _Trace, c: float | None = None, name: str | None = None):
        self.trace, self.c, self.name = trace, c, name

    def _of(self, x: Any) -> _Sym:
        return x if isinstance(x, _Sym) else _Sym(self.trace, c=float(x))

    def code(self) -> str:
        return repr(self.c) if self.c is not None else str(self.name)

    def __add__(self, other: Any) -> _Sym:
        b = self._of(other)
        if self.c is not None and b.c is not None:
            return _Sym(self.trace, c=self.c + b.c)
        if b.c == 0.0:
            return self
        if self.c == 0.0:
            return b
        return self.trace.emit(f"{self.code()} + {b.code()}")

    def __radd__(self, other: Any) -> _Sym:
        return self._of(other) + self

    def __sub__(self, other: Any) -> _Sym:
        b = self._of(other)
        if self.c is not None and b.c is not None:
            return _Sym(self.trace, c=self.c - b.c)
        if b.c == 0.0:
            return self
        if self.c == 0.0:
            return -b
        return self.trace.emit(f"{self.code()} - {b.code()}")

    def __rsub__(self, other: Any) -> _Sym:
        return self._of(other) - self

    def __mul__(self, other: Any) -> _Sym:
        b = self._of(other)
        if self.c is not None and b.c is not None:
            return _Sym(self.trace, c=self.c * b.c)
        if self.c == 0.0 or b.c == 0.0:
            return _Sym(self.trace, c=0.0)
        for x, y in ((self, b), (b, self)):
            if y.c == 1.0:
                return x
            if y.c == -1.0:
                return -x
        return self.trace.emit(f"{self.code()} * {b.code()}")

    def __rmul__(self, other: Any) -> _Sym:
        return self._of(other) * self

    def __truediv__(self, other: Any) -> _Sym:
        b = self._of(other)
        if self.c is not None and b.c is not None:
            return _Sym(self.trace, c=self.c / b.c)
        if b.c == 1.0:
            return self
        return self.trace.emit(f"{self.code()} / {b.code()}")

    def __neg__(self) -> _Sym:
        if self.c is not None:
            return _Sym(self.trace, c=-self.c)
        return self.trace.emit(f"-{self.code()}")

    def sin(self) -> _Sym:  # np.sin of an object calls its method
        if self.c is not None:
            return _Sym(self.trace, c=math.sin(self.c))
        return self.trace.emit(f"np.sin({self.code()})")

    def cos(self) -> _Sym:
        if self.c is not None:
            return _Sym(self.trace, c=math.cos(self.c))
        return self.trace.emit(f"np.cos({self.code()})")

    def __bool__(self) -> bool:
        raise TypeError("the kernel branches on a value a run may change: not traceable")


class _Input:
    """An input array: the entries given in ``known`` are numbers, the others loads."""

    def __init__(self, trace: _Trace, name: str, shape: tuple[int, ...],
                 known: dict[tuple[int, ...], float] | None = None) -> None:
        self.trace, self.name, self.shape = trace, name, shape
        self.known = known or {}
        self._loaded: dict[tuple[int, ...], _Sym] = {}

    def __getitem__(self, key: Any) -> _Sym:
        k = tuple(int(x) for x in (key if isinstance(key, tuple) else (key,)))
        if k in self.known:
            return _Sym(self.trace, c=float(self.known[k]))
        if k not in self._loaded:
            self._loaded[k] = self.trace.emit(f"{self.name}[{', '.join(map(str, k))}]")
        return self._loaded[k]


class _Work:
    """A workspace or output array: a write keeps its symbol, a read returns it (a read
    of an entry never written is an error: the kernel would read stale memory)."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        self.shape = shape
        self.values: dict[tuple[int, ...], _Sym] = {}

    def __getitem__(self, key: Any) -> Any:
        k = key if isinstance(key, tuple) else (key,)
        if any(isinstance(x, slice) for x in k):
            return _Row(self, int(k[0]), int(k[1].start))
        k = tuple(int(x) for x in k)
        if k not in self.values:
            raise KeyError(f"entry {k} read before it is written")
        return self.values[k]

    def __setitem__(self, key: Any, value: Any) -> None:
        k = tuple(int(x) for x in (key if isinstance(key, tuple) else (key,)))
        self.values[k] = value


class _Row:
    """``ws[i, a:b]``: a view of a row of a :class:`_Work`, from column ``a``."""

    def __init__(self, base: _Work, row: int, start: int) -> None:
        self.base, self.row, self.start = base, row, start

    def __getitem__(self, j: int) -> Any:
        return self.base[self.row, self.start + j]

    def __setitem__(self, j: int, value: Any) -> None:
        self.base[self.row, self.start + j] = value


def _code(x: Any) -> str:
    """A symbol's code, or a number the kernel wrote as it is."""
    return x.code() if isinstance(x, _Sym) else repr(float(x))


def specialised_source(jint: np.ndarray, jreal: np.ndarray, grav: np.ndarray, nv: int,
                       ws_shape: tuple[int, int], name: str = "crba_nle_spec",
                       placements: bool = False) -> str:
    """The source of ``name(jreal, armature, q, v, M, nle)``: ``crba_nle_into`` of this
    robot's structure as straight-line code (module docstring).

    Parameters
    ----------
    jint, jreal, grav : numpy.ndarray
        A compiled model's arrays (``CompiledModel.arrays``); the tree, the axes, the
        placements' rotations and gravity are folded in, the rest is read at run time.
    nv : int
        Its number of velocities.
    ws_shape : tuple of int
        Its workspace's shape (``CompiledModel.workspace().shape``).
    name : str, optional
        The function's name.
    placements : bool, optional
        Also write the joint placements into a workspace, as the generic kernel leaves
        them for a controller that reads the plant's (``copy_placements``): the
        function then takes ``ws`` last.

    Returns
    -------
    str
        A module's source defining the function (numpy as ``np``), not yet compiled.
    """
    trace = _Trace()
    known = {(i, k): float(jreal[i, k]) for i in range(jint.shape[0])
             for k in (*range(_R_AXIS, _R_AXIS + 3), *range(_R_ROT, _R_ROT + 9))}
    M, nle, ws = _Work((nv, nv)), _Work((nv,)), _Work(ws_shape)
    interpreted(crba_nle_into)(
        jint, _Input(trace, "jreal", jreal.shape, known),
        _Input(trace, "grav", grav.shape, {(k,): float(g) for k, g in enumerate(grav)}),
        _Input(trace, "armature", (nv,)), _Input(trace, "q", (nv,)),
        _Input(trace, "v", (nv,)), M, nle, ws)
    body = list(trace.lines)
    if placements:
        body += [f"ws[{i}, {k}] = {_code(ws.values[(i, k)])}" for i in range(1, jint.shape[0])
                 for k in (*range(_W_R, _W_R + 9), *range(_W_P, _W_P + 3))]
    body += [f"M[{r}, {c}] = {_code(M.values[(r, c)])}" for r in range(nv) for c in range(nv)]
    body += [f"nle[{i}] = {_code(nle.values[(i,)])}" for i in range(nv)]
    args = "jreal, armature, q, v, M, nle" + (", ws" if placements else "")
    return ("import numpy as np\n\n\n"
            f"def {name}({args}):\n"
            + "".join(f"    {line}\n" for line in body))


def specialised_kernel(model: Any) -> tuple[Any, str]:
    """The compiled straight-line kernel of a compiled model, and its source.

    Parameters
    ----------
    model : scara_pin.engines.compiled_model.CompiledModel

    Returns
    -------
    kernel : callable
        ``kernel(jreal, armature, q, v, M, nle)``, numba-compiled (not cached).
    source : str
    """
    import numba

    jint, jreal, grav, armature = model.arrays
    source = specialised_source(jint, jreal, grav, len(armature), model.workspace().shape)
    namespace: dict[str, Any] = {}
    exec(compile(source, "<specialised crba_nle>", "exec"), namespace)
    return numba.njit(nogil=True)(namespace["crba_nle_spec"]), source
