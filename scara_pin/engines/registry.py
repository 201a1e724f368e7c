r"""The kernels both engines run, and the compiled loop generated for a set of them.

A law's kernel (signature in :mod:`scara_pin.control`) and a reference signal's kernel
(``kernel(t, data, n, out)``: rows ``q_d, q̇_d, q̈_d`` of ``out``) are registered here
by the decorators :func:`law_kernel` and :func:`reference_kernel`, where they are
defined, beside the class that builds them::

    @law_kernel
    @jit
    def my_law_kernel(t, T, q, v, M, Minv, ref, frame, p, ip, st, so, log, lo, work, a,
                      extra):
        ...
        return 0

The compiled loop (:mod:`scara_pin.engines.loop`) dispatches to the kernels of a run by
a number; :func:`loop_module` writes the loop's source with that dispatch for the
kernels the run uses (one line per kind) into a cache folder and compiles it, cached on
disk by numba: a run compiles only what it uses, and a kernel defined in a user's own
file joins the loop without editing the package.  The file's name is a hash of the
loop's source, of the kernels' files and of every source file of the package (and of
numba's version): numba checks only the loop's own file before it loads a cached loop,
and the loop has the code of everything it calls compiled into it, so a changed kernel,
solver or dynamics function anywhere (an upgrade of scara-pin) is compiled anew rather
than run as the old machine code.
"""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import os
import sys
import threading
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any, NamedTuple

from scara_pin.errors import ModelError
from scara_pin.io import cache_dir

__all__ = ["cache_dir", "code_digest", "law_kernel", "loop_module", "reference_kernel"]

_LAW_KERNELS: set[Any] = set()
_REFERENCE_KERNELS: set[Any] = set()
_MODULES: dict[str, ModuleType] = {}  # by the hash of the sources
_BY_KERNELS: dict[tuple, ModuleType] = {}  # by the kernels themselves
_LOCK = threading.Lock()


def _dispatcher(fn: Any, what: str) -> Any:
    if not (callable(fn) and hasattr(fn, "py_func")):
        raise ModelError(f"{what}: {fn!r} is not a compiled kernel; decorate it with "
                         "scara_pin.jit.jit below the registration")
    return fn


def law_kernel(fn: Any) -> Any:
    """Register a law's kernel (a decorator, above :func:`scara_pin.jit.jit`).

    Parameters
    ----------
    fn : numba dispatcher
        The kernel, with the signature of :mod:`scara_pin.control`.

    Returns
    -------
    numba dispatcher
        ``fn`` itself.
    """
    _LAW_KERNELS.add(_dispatcher(fn, "law_kernel"))
    return fn


def reference_kernel(fn: Any) -> Any:
    """Register a reference signal's kernel ``kernel(t, data, n, out)`` (a decorator).

    Parameters
    ----------
    fn : numba dispatcher

    Returns
    -------
    numba dispatcher
        ``fn`` itself.
    """
    _REFERENCE_KERNELS.add(_dispatcher(fn, "reference_kernel"))
    return fn


def is_law_kernel(fn: Any) -> bool:
    """Whether ``fn`` was registered by :func:`law_kernel`.

    Parameters
    ----------
    fn : object

    Returns
    -------
    bool
    """
    return fn in _LAW_KERNELS


def is_reference_kernel(fn: Any) -> bool:
    """Whether ``fn`` was registered by :func:`reference_kernel`.

    Parameters
    ----------
    fn : object

    Returns
    -------
    bool
    """
    return fn in _REFERENCE_KERNELS


_CODE_DIGESTS: dict[tuple[str, ...], str] = {}


def code_digest(folders: Sequence[str | os.PathLike[str]]) -> str:
    """A hash of every Python source file under ``folders`` (names and contents).

    Kept for the process (a package's files do not change under a running process that
    has imported them).

    Parameters
    ----------
    folders : sequence of path

    Returns
    -------
    str
        Hex digest.
    """
    key = tuple(str(Path(f).resolve()) for f in folders)
    kept = _CODE_DIGESTS.get(key)
    if kept is None:
        digest = hashlib.sha256()
        for folder in key:
            for path in sorted(Path(folder).rglob("*.py")):
                digest.update(str(path.relative_to(folder)).encode())
                digest.update(path.read_bytes())
        kept = _CODE_DIGESTS[key] = digest.hexdigest()
    return kept


def _package_folders(kernels: Sequence[Any]) -> list[Path]:
    """The folders of the package's code: ``scara_pin``, and the folder of each of the
    package's kernel modules (``scara_pin.controllers`` lives in a folder of its own)."""
    folders = {Path(__file__).resolve().parents[1]}
    for fn in kernels:
        name = getattr(fn.py_func, "__module__", "") or ""
        path = getattr(sys.modules.get(name), "__file__", None)
        if name.startswith("scara_pin.") and path:
            folders.add(Path(path).resolve().parent)
    return sorted(folders)


def _module_file(fn: Any) -> bytes:
    """The whole file a kernel is defined in (the helpers it calls there), if any."""
    name = getattr(fn.py_func, "__module__", None)
    path = getattr(sys.modules.get(name or ""), "__file__", None)
    try:
        return Path(path).read_bytes() if path else b""
    except OSError:
        return b""


def _source(fn: Any) -> str:
    py = fn.py_func
    try:
        text = inspect.getsource(py)
    except (OSError, TypeError):
        text = repr(py.__code__.co_code)
    return f"{py.__module__}.{py.__qualname__}\n{text}"


def _fields(template: str, fields: Mapping[str, Sequence[str]]) -> str:
    """The template with its markers written out (the header comment of the loop)."""
    begin, end = "    # ---- begin sample\n", "    # ---- end sample\n"
    block = template[template.index(begin) + len(begin):template.index(end)]
    out = []
    for line in template.splitlines(keepends=True):
        stripped = line.lstrip()
        if stripped == "# __SAMPLE__\n":
            indent = line[:len(line) - len(stripped)]
            out += [indent + b[4:] if b.strip() else b for b in block.splitlines(True)]
        else:
            out.append(line)
    template = "".join(out)
    for marker, names in fields.items():
        m = marker.lower()
        template = template.replace(f"__u_{marker}__",
                                    ", ".join(f"unowned({n})" for n in names))
        template = template.replace(f"__u_{m}__",
                                    ", ".join(f"unowned({m}_{n})" for n in names))
        template = template.replace(f"__{marker}__", ", ".join(names))
        template = template.replace(f"__{marker.lower()}__",
                                    ", ".join(f"{marker.lower()}_{n}" for n in names))
    return template


def _importable(fn: Any) -> bool:
    """Whether an import by name finds the module that defines ``fn`` (the same file)."""
    name = getattr(fn.py_func, "__module__", None)
    module = sys.modules.get(name or "")
    if not name or name == "__main__" or module is None:
        return False
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return False
    origin = getattr(spec, "origin", None)
    return origin is not None and origin == getattr(module, "__file__", None)


def _call_law(i: int) -> str:
    return (f"    if kind == {i}:\n        return _law_{i}(t, T, q, v, M, Minv, ref, frame, p, "
            "ip, st, so, log, lo, work, a, extra)\n")


def _call_reference(i: int) -> str:
    return f"    if kind == {i}:\n        _ref_{i}(t, data, n, out)\n        return\n"


def loop_module(laws: Sequence[Any], references: Sequence[Any],
                fields: Mapping[str, Sequence[str]]) -> ModuleType:
    """The compiled loop with the dispatch of these kernels (kind ``i`` is ``laws[i]``).

    Parameters
    ----------
    laws : sequence of numba dispatchers
        Registered law kernels, in the order of their kind numbers.
    references : sequence of numba dispatchers
        Registered reference kernels, likewise.
    fields : mapping of str to sequence of str
        ``{"C": ControllerArrays._fields, "P": PlantArrays._fields, "WORK":
        LoopWork._fields}``: the names the template's markers stand for
        (:mod:`scara_pin.engines.loop`).

    Returns
    -------
    module
        With :func:`~scara_pin.engines.loop.run_loop` and
        :func:`~scara_pin.engines.loop.sample_once` compiled for these kernels.

    Raises
    ------
    ModelError
        A kernel that was not registered.
    """
    same = (tuple(laws), tuple(references),
            tuple((k, tuple(v)) for k, v in sorted(fields.items())))
    mod = _BY_KERNELS.get(same)
    if mod is not None:  # a sweep's samples: no source read or hashed again
        return mod
    for fn in laws:
        if not is_law_kernel(fn):
            raise ModelError(f"{fn!r} is not a registered law kernel (scara_pin.engines."
                             "registry.law_kernel)")
    for fn in references:
        if not is_reference_kernel(fn):
            raise ModelError(f"{fn!r} is not a registered reference kernel")
    template = Path(__file__).with_name("loop.py").read_text(encoding="utf-8")
    import numba

    digest = hashlib.sha256(template.encode())
    code = code_digest(_package_folders((*laws, *references)))
    digest.update(f"numba {numba.__version__} {code}".encode())
    for fn in (*laws, *references):
        digest.update(_source(fn).encode())
        digest.update(_module_file(fn))
    # numba's on-disk cache of the loop names the modules of the kernels it calls and
    # imports them when it loads: a kernel defined where no import finds it (a script's
    # __main__, a file loaded by path) makes a loop that is compiled for this process only
    cacheable = all(_importable(fn) for fn in (*laws, *references))
    digest.update(f"{len(laws)} {cacheable}".encode())
    digest.update(repr(sorted((k, tuple(v)) for k, v in fields.items())).encode())
    key = digest.hexdigest()[:20]
    with _LOCK:
        mod = _MODULES.get(key)
        if mod is not None:
            _BY_KERNELS[same] = mod
            return mod
        lines = ["\n\n# ---- generated by scara_pin.engines.registry.loop_module: the dispatch\n",
                 "@inline_jit\ndef _law(kind, t, T, q, v, M, Minv, ref, frame, p, ip, st, so, "
                 "log, lo, work, a, extra):  # noqa: F811\n"]
        lines += [_call_law(i) for i in range(len(laws))]
        lines.append("    return -9\n\n\n@inline_jit\ndef _reference(kind, t, data, n, out):  "
                     "# noqa: F811\n")
        lines += [_call_reference(i) for i in range(len(references))]
        lines.append("    return\n")
        source = _fields(template, fields) + "".join(lines)
        if not cacheable:  # compiled in this process only (see _importable)
            source = source.replace("\n@jit\n", "\n@_jit_here\n").replace(
                "\n@inline_jit\n", "\n@_inline_jit_here\n")
        folder = cache_dir() / "loops"
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"loop_{key}.py"
        if not path.is_file() or path.read_text(encoding="utf-8") != source:
            tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}")
            tmp.write_text(source, encoding="utf-8")
            os.replace(tmp, path)
        name = f"scara_pin_generated_loop_{key}"
        spec = importlib.util.spec_from_file_location(name, path)
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        if not cacheable:
            import numba

            mod._jit_here = numba.njit(nogil=True)
            mod._inline_jit_here = numba.njit(nogil=True, inline="always")
        for i, fn in enumerate(laws):  # the kernels, as the generated dispatch's globals
            setattr(mod, f"_law_{i}", fn)
        for i, fn in enumerate(references):
            setattr(mod, f"_ref_{i}", fn)
        # what another process needs to build the same module (scara_pin.engines.warm)
        mod.LOOP_RECIPE = LoopRecipe(
            key, cacheable, tuple(_kernel_name(fn) for fn in laws),
            tuple(_kernel_name(fn) for fn in references),
            {k: tuple(v) for k, v in fields.items()})
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
        _MODULES[key] = mod
        _BY_KERNELS[same] = mod
        return mod


class LoopRecipe(NamedTuple):
    """How a generated loop module was made: enough for another process to remake it.

    Attributes
    ----------
    key : str
        The module's content hash (its file is ``loops/loop_<key>.py``).
    cacheable : bool
        Whether numba caches its compiled loop on disk (every kernel importable).
    laws, references : tuple of (str, str)
        Each kernel's module and qualified name, in the order of their kinds.
    fields : dict of str to tuple of str
        The ``fields`` argument of :func:`loop_module`.
    """

    key: str
    cacheable: bool
    laws: tuple[tuple[str, str], ...]
    references: tuple[tuple[str, str], ...]
    fields: dict[str, tuple[str, ...]]


def _kernel_name(fn: Any) -> tuple[str, str]:
    py = getattr(fn, "py_func", fn)
    return py.__module__, py.__qualname__


def kernel_kinds(kernels: Sequence[Callable]) -> tuple[tuple[Any, ...], list[int]]:
    """The distinct kernels of a run in first-seen order, and each one's kind number.

    Parameters
    ----------
    kernels : sequence of numba dispatchers

    Returns
    -------
    distinct : tuple
    kinds : list of int
        ``distinct.index(k)`` for each kernel.
    """
    distinct: list[Any] = []
    kinds = []
    for fn in kernels:
        if fn not in distinct:
            distinct.append(fn)
        kinds.append(distinct.index(fn))
    return tuple(distinct), kinds
