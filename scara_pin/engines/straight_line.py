"""The plant's mass matrix and nonlinear effects as straight-line code, per robot structure.

The compiled kernels walk a joint tree held in arrays (:mod:`scara_pin.engines.dynamics`):
for every joint they branch on its kind, read its axis and its placement's rotation, and
multiply through 3 x 3 rotations and spatial inertias whatever zeros these hold.  Here
that same Python source (:func:`~scara_pin.engines.dynamics.crba_nle_into`, run through
:func:`scara_pin.jit.interpreted`) is run once on symbols:

* the structure is known: the tree (``jint``), each joint's axis and placement rotation
  (``jreal``'s axis and rotation columns) and gravity are numbers, so the branches are
  taken as the model has them and the loops unrolled;
* everything a run or a sweep may change is a symbol read from the arrays: the
  configuration and velocity, each body's mass, first moment and rotational inertia,
  each placement's translation, the armature;
* an operation on two numbers is computed (as the kernel would, in float64); ``x * 0``,
  ``x * 1``, ``x + 0`` and ``0 + x`` are folded (exact for finite ``x`` but for the sign
  of a zero); every other operation is one line, in the kernel's order.

The result is the kernel's arithmetic minus the operations on structural zeros and ones
and the indexing: the same numbers (a zero's sign aside), in a fifth of the time on the
SCARA and about half on the UR5 and the Panda (``benchmarks/bench_specialised_dynamics.py``).

:func:`dynamics_address` compiles it as a C function (a numba ``cfunc``, cached on disk
in ``cache_dir()/dynamics``, keyed by the structure and by the sources it was traced
from) and gives its address, which the closed loop calls through
:func:`scara_pin.jit.call_address` instead of the generic kernel: the loop is compiled
once for every robot, the kernel once per robot structure (seconds, not the loop's
minute), and the structure's numbers are compared with the plant's before its address
is handed out, so that no run gets another structure's kernel.
"""

from __future__ import annotations

import hashlib
import importlib.util
import math
import sys
import threading
import weakref
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from scara_pin.engines.compiled_model import _R_AXIS, _R_ROT, _W_P, _W_R
from scara_pin.engines.dynamics import crba_nle_into
from scara_pin.jit import interpreted

__all__ = ["cfunc_source", "dynamics_address", "dynamics_cached", "specialised_kernel",
           "specialised_source", "structure_key"]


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
    """The straight-line kernel of a compiled model as a numba function, and its source
    (for benchmarks and tests; the closed loop uses :func:`dynamics_address`).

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


# the jreal columns folded in: each joint's axis and placement rotation
_FOLDED = np.array([*range(_R_AXIS, _R_AXIS + 3), *range(_R_ROT, _R_ROT + 9)])
_ADDRESSES: dict[str, tuple[Any, int]] = {}  # key -> (the cfunc, kept alive; its address)
_BY_MODEL: weakref.WeakKeyDictionary[Any, int] = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()
_SOURCES: list[str] = []


def _sources_digest() -> str:
    """A hash of what a kernel is traced from and with (kept for the process)."""
    if not _SOURCES:
        import numba

        from scara_pin.engines import compiled_model, dynamics

        digest = hashlib.sha256(f"numba {numba.__version__}".encode())
        for mod in (dynamics, compiled_model, sys.modules[__name__]):
            digest.update(Path(str(mod.__file__)).read_bytes())
        _SOURCES.append(digest.hexdigest())
    return _SOURCES[0]


def structure_key(model: Any) -> str:
    """The key of a compiled model's straight-line kernel: what it folds in.

    Two models with the same key have the same kernel: the same joint tree and kinds,
    the same axes and placement rotations (bit for bit), gravity, sizes, and the same
    sources traced.

    Parameters
    ----------
    model : scara_pin.engines.compiled_model.CompiledModel

    Returns
    -------
    str
        Hex digest (20 characters).
    """
    jint, jreal, grav, armature = model.arrays
    digest = hashlib.sha256(_sources_digest().encode())
    for part in (np.ascontiguousarray(jint, dtype=np.int64),
                 np.ascontiguousarray(jreal[:, _FOLDED], dtype=np.float64),
                 np.ascontiguousarray(grav, dtype=np.float64)):
        digest.update(repr(part.shape).encode())
        digest.update(part.tobytes())
    digest.update(repr((jreal.shape, len(armature), model.workspace().shape)).encode())
    return digest.hexdigest()[:20]


def cfunc_source(model: Any) -> str:
    """The source of a module defining ``crba_nle(pj, pa, pq, pv, pM, pn, pw)``: the
    straight-line kernel of ``model``'s structure on the data pointers of ``jreal,
    armature, q, v, M, nle, ws`` (:func:`scara_pin.jit.call_address`), the joint
    placements written into ``ws`` as the generic kernel leaves them.

    Parameters
    ----------
    model : scara_pin.engines.compiled_model.CompiledModel

    Returns
    -------
    str
    """
    jint, jreal, grav, armature = model.arrays
    nv, ws_shape = len(armature), model.workspace().shape
    body = specialised_source(jint, jreal, grav, nv, ws_shape, name="crba_nle",
                              placements=True).split("\n")
    shapes = (("jreal", "pj", tuple(jreal.shape)), ("armature", "pa", (nv,)),
              ("q", "pq", (nv,)), ("v", "pv", (nv,)), ("M", "pM", (nv, nv)),
              ("nle", "pn", (nv,)), ("ws", "pw", tuple(ws_shape)))
    head = ['"""crba_nle_into of one robot structure as straight-line code: generated by',
            f'scara_pin.engines.straight_line (key {structure_key(model)}); can be deleted."""',
            "", "import numpy as np", "from numba import carray", "", "",
            "def crba_nle(pj, pa, pq, pv, pM, pn, pw):"]
    head += [f"    {name} = carray({ptr}, {shape})" for name, ptr, shape in shapes]
    return "\n".join(head + [line for line in body if line.startswith("    ")]) + "\n"


def _folder() -> Path:
    from scara_pin.io import cache_dir

    return cache_dir() / "dynamics"


def _cfunc(path: Path, name: str) -> Any:
    """The (not yet compiled) cached cfunc of a generated file."""
    from numba import types
    from numba.core.ccallback import CFunc

    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # numba's cache finds the function's module by name
    spec.loader.exec_module(mod)
    ptr = types.CPointer(types.float64)
    cf = CFunc(mod.crba_nle, (types.void(*(ptr,) * 7).args, types.void),
               locals={}, options={"nogil": True})
    cf.enable_caching()
    return cf


def _cached(cf: Any) -> bool:
    """Whether numba's on-disk index lists the cfunc (False when it cannot be read)."""
    try:
        return any(key[0] == cf._sig for key in cf._cache._cache_file._load_index())
    except Exception:
        return False


def _agrees(model: Any, address: int) -> bool:
    """The kernel at ``address`` gives the generic kernel's numbers on a few states."""
    from scara_pin.jit import call_address

    jint, jreal, grav, armature = model.arrays
    nv = len(armature)
    rng = np.random.default_rng(0)
    for _ in range(3):
        q, v = rng.uniform(-1.0, 1.0, nv), rng.uniform(-1.0, 1.0, nv)
        M1, M2, n1, n2 = np.empty((nv, nv)), np.empty((nv, nv)), np.empty(nv), np.empty(nv)
        ws1, ws2 = model.workspace(), np.full(model.workspace().shape, np.nan)
        crba_nle_into(jint, jreal, grav, armature, q, v, M1, n1, ws1)
        call_address(address, (np.ascontiguousarray(jreal, dtype=np.float64),
                               np.ascontiguousarray(armature, dtype=np.float64), q, v, M2,
                               n2, ws2))
        placed = slice(_W_R, _W_P + 3)
        if not (np.array_equal(M1, M2) and np.array_equal(n1, n2)
                and np.array_equal(ws1[1:, placed], ws2[1:, placed])):
            return False
    return True


def dynamics_cached(model: Any) -> bool:
    """Whether ``model``'s straight-line kernel is in this process or in numba's on-disk
    cache, without loading it (a sweep's process whose workers load it themselves).

    Parameters
    ----------
    model : scara_pin.engines.compiled_model.CompiledModel

    Returns
    -------
    bool
    """
    if _BY_MODEL.get(model):
        return True
    key = structure_key(model)
    with _LOCK:
        if key in _ADDRESSES:
            return True
        path = _folder() / f"crba_nle_{key}.py"
        try:
            return path.is_file() and _cached(_cfunc(path, f"scara_pin_generated_crba_nle_{key}"))
        except Exception:
            return False


def dynamics_address(model: Any, build: bool = False,
                     notify: Callable[[str], None] | None = None) -> int:
    """The address of ``model``'s straight-line kernel, or 0 when it is not built.

    Found in this process, or in numba's on-disk cache (loaded: milliseconds once numba's
    code generator is up, which loading the loop needs anyway); with ``build``, traced
    and compiled when it is in neither (SCARA 1.6 s, Panda about 15 s) and cached.  A
    kernel is handed out only after it gave the generic kernel's numbers on a few
    states, here, bit for bit; otherwise (and where the model's arrays are not the loop's
    float64) the answer is 0, and the loop runs the generic kernel.  The answer is kept
    for the model object (a sweep's samples ask once per model).

    Parameters
    ----------
    model : scara_pin.engines.compiled_model.CompiledModel
    build : bool, optional
        Trace and compile a kernel that is not cached.
    notify : callable, optional
        Told in one line when a kernel is traced and compiled.

    Returns
    -------
    int
        For :func:`scara_pin.jit.call_address` with ``(jreal, armature, q, v, M, nle, ws)``
        of this structure; 0: none.
    """
    known = _BY_MODEL.get(model)
    if known is not None and (known != 0 or not build):
        return known
    jreal, armature = model.arrays[1], model.arrays[3]
    if not (jreal.dtype == np.float64 and armature.dtype == np.float64
            and jreal.flags.c_contiguous and armature.flags.c_contiguous):
        return 0
    key = structure_key(model)
    with _LOCK:
        kept = _ADDRESSES.get(key)
        address = kept[1] if kept is not None else _load(model, key, build, notify)
    if address or build:  # a miss that did not build may be built later
        _BY_MODEL[model] = address
    return address


def _load(model: Any, key: str, build: bool, notify: Callable[[str], None] | None) -> int:
    """:func:`dynamics_address`'s work for a key not in this process (under the lock)."""
    folder = _folder()
    path = folder / f"crba_nle_{key}.py"
    if not path.is_file() and not build:
        return 0
    try:
        if not path.is_file():
            from scara_pin.io import atomic_write_text

            folder.mkdir(parents=True, exist_ok=True)
            atomic_write_text(path, cfunc_source(model))
        cf = _cfunc(path, f"scara_pin_generated_crba_nle_{key}")
        if not _cached(cf):
            if not build:
                return 0
            if notify is not None:
                notify("compiling the robot's dynamics as straight-line code (seconds, once "
                       f"per robot structure; cached in {folder})")
        cf.compile()
    except Exception:  # a kernel that cannot be made: the generic one serves
        return 0
    address = int(cf.address) if _agrees(model, int(cf.address)) else 0
    _ADDRESSES[key] = (cf, address)
    return address
