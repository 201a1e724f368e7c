"""Whether a run's compiled loop is built, and building it in a background process.

Compiling a closed loop takes a few tens of seconds (numba, once per kind of run: its laws,
references and plant terms); numba then caches it on disk and a later run loads it in a
fraction of a second.  A short run's first time does not have to wait for it:
:func:`loop_ready` tells whether the loop is in the cache (and loads it when it is), and
:func:`compile_in_background` starts a detached process (``python -m
scara_pin.engines.warm SPEC``) that compiles it for the runs that follow, while this run
goes on interpreted (:func:`scara_pin.simulate`'s ``compile="background"``).

A loop is compiled in the background once at a time: a lock file beside it
(``loops/.loop_<key>.compiling``) says which process is at it, and a lock whose process
is gone, or that is older than :data:`STALE_AFTER`, is taken over.  The process's output
goes to ``loops/loop_<key>.log``.  ``SCARA_PIN_BACKGROUND_COMPILE=0`` in the
environment turns background compilation off (``compile="background"`` then compiles
now, as ``"now"`` does).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from scara_pin.engines.registry import LoopRecipe, cache_dir, loop_module

__all__ = ["STALE_AFTER", "background_allowed", "compile_in_background", "loop_indexed",
           "loop_ready"]

#: Age [s] after which a background compilation's lock is taken to be abandoned.
STALE_AFTER = 600.0


def _signature(module: ModuleType, args: Sequence[Any]) -> tuple[Any, ...]:
    disp = module.run_loop
    return tuple(disp.typeof_pyval(a) for a in args)


def loop_indexed(module: ModuleType, args: Sequence[Any]) -> bool:
    """Whether ``module.run_loop`` for these arguments is compiled in this process or
    listed in numba's on-disk cache, without loading it (a few milliseconds).

    Parameters
    ----------
    module : module
        A generated loop (:func:`scara_pin.engines.registry.loop_module`).
    args : sequence
        The arguments of ``run_loop``.

    Returns
    -------
    bool
        False also when the cache's index cannot be read (numba would compile).
    """
    disp = module.run_loop
    sig = _signature(module, args)
    if sig in disp.overloads:
        return True
    return _listed(module, sig) is True  # unknown: not cached (numba compiles: safe)


def _listed(module: ModuleType, sig: tuple) -> bool | None:
    """Whether numba's on-disk index of ``module.run_loop`` lists ``sig`` (None: the index
    cannot be read, numba's private layout changed)."""
    recipe = getattr(module, "LOOP_RECIPE", None)
    if recipe is None or not recipe.cacheable:
        return False
    try:
        return any(key[0] == sig for key in module.run_loop._cache._cache_file._load_index())
    except Exception:
        return None


def loop_ready(module: ModuleType, args: Sequence[Any]) -> bool:
    """Whether ``module.run_loop`` for these arguments runs without compiling.

    True when it is compiled in this process already, or when numba's on-disk cache holds
    it: it is then loaded (a fraction of a second), as numba's own first call would.

    Parameters
    ----------
    module : module
        A generated loop (:func:`scara_pin.engines.registry.loop_module`).
    args : sequence
        The arguments of ``run_loop`` (their types choose the compiled version).

    Returns
    -------
    bool
    """
    from numba.core.compiler_lock import global_compiler_lock

    disp = module.run_loop
    sig = _signature(module, args)
    if sig in disp.overloads:
        return True
    # the index first: a miss then costs no start of numba's code generator (unreadable:
    # ask load_overload below)
    if _listed(module, sig) is False:
        return False
    with global_compiler_lock:  # as numba's Dispatcher.compile loads a cached version
        try:
            cres = disp._cache.load_overload(sig, disp.targetctx)
        except Exception:  # an unreadable cache entry: numba would compile again
            return False
        if cres is None:
            return False
        disp._cache_hits[sig] += 1
        if not cres.objectmode:
            disp.targetctx.insert_user_function(cres.entry_point, cres.fndesc,
                                                [cres.library])
        disp.add_overload(cres)
    return True


def background_allowed() -> bool:
    """False when ``SCARA_PIN_BACKGROUND_COMPILE`` is ``0`` (or ``false``, ``no``, ``off``).

    Returns
    -------
    bool
    """
    value = os.environ.get("SCARA_PIN_BACKGROUND_COMPILE", "1").strip().lower()
    return value not in ("0", "false", "no", "off")


def _small(value: Any) -> Any:
    """An argument with the same numba type and as little data (one row per array)."""
    if isinstance(value, np.ndarray):
        if not value.flags.c_contiguous:  # kept whole: its layout is part of its type
            return value
        small = np.zeros(tuple(min(n, 1) for n in value.shape), dtype=value.dtype)
        small.setflags(write=value.flags.writeable)
        return small
    if isinstance(value, tuple) and hasattr(value, "_fields"):
        return type(value)(*(_small(x) for x in value))
    return value


class _ReadOnly:
    """A read-only array through pickle (which makes every array writeable again)."""

    def __init__(self, array: np.ndarray) -> None:
        self.array = array


def _pack(value: Any) -> Any:
    if isinstance(value, np.ndarray) and not value.flags.writeable:
        return _ReadOnly(value)
    if isinstance(value, tuple) and hasattr(value, "_fields"):
        return type(value)(*(_pack(x) for x in value))
    return value


def _unpack(value: Any) -> Any:
    if isinstance(value, _ReadOnly):
        array = value.array
        array.setflags(write=False)
        return array
    if isinstance(value, tuple) and hasattr(value, "_fields"):
        return type(value)(*(_unpack(x) for x in value))
    return value


def _lock_path(recipe: LoopRecipe) -> Path:
    return cache_dir() / "loops" / f".loop_{recipe.key}.compiling"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _take_lock(path: Path) -> bool:
    """Create the lock file; False when a live, recent compilation holds it."""
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                pid = int(path.read_text().split()[0])
                age = time.time() - path.stat().st_mtime
            except (OSError, ValueError, IndexError):
                pid, age = 0, STALE_AFTER + 1.0
            if age <= STALE_AFTER and pid and _alive(pid):
                return False
            _remove(path)
            continue
        with os.fdopen(fd, "w") as f:
            f.write(f"{os.getpid()}\n")
        return True
    return False


def _remove(path: Path) -> None:
    try:
        path.unlink()
    except FileNotFoundError:
        pass


def compile_in_background(module: ModuleType, args: Sequence[Any],
                          dynamics: Any = None) -> str | None:
    """Start a detached process that compiles ``module.run_loop`` for ``args``' types.

    Parameters
    ----------
    module : module
        A generated loop (:func:`scara_pin.engines.registry.loop_module`).
    args : sequence
        The arguments of ``run_loop``; the process gets arrays of the same types, one row
        each where that keeps the type.
    dynamics : CompiledModel, optional
        The plant's model: its straight-line dynamics are compiled too, first
        (:func:`scara_pin.engines.straight_line.dynamics_address`).

    Returns
    -------
    str or None
        What happens, to tell the user ("it compiles in the background ..., log FILE", or
        "another process is compiling it"); None when it cannot be compiled in the
        background: a kernel defined where no import finds it (the loop is not cached on
        disk), ``SCARA_PIN_BACKGROUND_COMPILE=0``, or arguments whose types do not
        survive the trip.
    """
    recipe = getattr(module, "LOOP_RECIPE", None)
    if recipe is None or not recipe.cacheable or not background_allowed():
        return None
    small = tuple(_small(a) for a in args)
    if _signature(module, small) != _signature(module, args):
        return None
    lock = _lock_path(recipe)
    if not _take_lock(lock):
        return "another process is compiling it"
    spec = lock.with_name(f".loop_{recipe.key}.spec")
    log = lock.with_name(f"loop_{recipe.key}.log")
    try:
        tmp = spec.with_name(spec.name + f".{os.getpid()}")
        tmp.write_bytes(pickle.dumps((recipe, tuple(_pack(a) for a in small), dynamics)))
        os.replace(tmp, spec)
        with open(log, "wb") as out:
            proc = subprocess.Popen(
                [sys.executable, "-m", "scara_pin.engines.warm", str(spec), str(lock)],
                stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                start_new_session=True, close_fds=True)
        # the lock names the compiling process, which outlives this one
        lock.write_text(f"{proc.pid}\n")
    except OSError:
        _remove(lock)
        return None
    return ("it compiles in the background for the runs that follow (about a minute, "
            f"once; log {log})")


def _import_kernel(module_name: str, qualname: str) -> Any:
    import importlib

    obj: Any = importlib.import_module(module_name)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def compile_spec(spec: Path) -> None:
    """Compile the loop a :func:`compile_in_background` spec file describes.

    Parameters
    ----------
    spec : pathlib.Path
    """
    recipe, packed, dynamics = pickle.loads(spec.read_bytes())
    args = tuple(_unpack(a) for a in packed)
    if dynamics is not None:  # seconds; the loop's minute after
        from scara_pin.engines.straight_line import dynamics_address

        dynamics_address(dynamics, build=True)
    laws = [_import_kernel(*name) for name in recipe.laws]
    refs = [_import_kernel(*name) for name in recipe.references]
    module = loop_module(laws, refs, recipe.fields)
    if module.LOOP_RECIPE.key != recipe.key:  # the package changed since: nothing to do
        return
    module.run_loop.compile(_signature(module, args))


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m scara_pin.engines.warm SPEC LOCK``: compile, then remove both files.

    Parameters
    ----------
    argv : sequence of str, optional

    Returns
    -------
    int
        0 when compiled, 1 on an error (printed to the log).
    """
    spec, lock = (Path(a) for a in (sys.argv[1:] if argv is None else argv))
    nice = getattr(os, "nice", None)  # POSIX
    if nice is not None:
        with contextlib.suppress(OSError):
            nice(10)  # behind the user's own work
    start = time.perf_counter()
    try:
        compile_spec(spec)
    except Exception as exc:  # reported in the log; a later run compiles in its turn
        print(f"compilation failed: {type(exc).__name__}: {exc}", flush=True)
        return 1
    finally:
        _remove(spec)
        _remove(lock)
    print(f"compiled in {time.perf_counter() - start:.1f} s", flush=True)
    return 0


if __name__ == "__main__":  # pragma: no cover - run as a process
    # through the imported module, so that the spec's pickled classes are its own
    from scara_pin.engines.warm import main as _main

    raise SystemExit(_main())
