"""Processes that draw a run's figures side by side, with one import of matplotlib.

A run's own process never imports matplotlib: :func:`start_drawers` forks a process as
the run starts (the command line forks it before it imports numba and the rest); it
imports the plotting code while the run goes on, makes the empty panels of the figures
the run said it expects (:meth:`Drawers.prepare`,
:func:`scara_pin.viz.figures.prepare_figures`: about a third of a figure's time, on a
processor otherwise idle), then waits for the finished result.  When it comes, that
process forks the others (:data:`PARTS` in all; they have the plotting code, the panels
made ahead and the result already: no import, no copy), each draws every ``PARTS``-th
figure (:func:`scara_pin.viz.figures.write_figures`'s ``part``) and writes
it, and the file lists come back in the order one process would have written them.
Ctrl-C and SIGTERM are the run's process's to handle: it stops the drawers
(:meth:`Drawers.close`).

A sweep's one figure is drawn the same way by one process (:func:`start_figure_process`):
forked as the sweep starts, it imports the plotting code while the sweep's process plans
and loads the loop (one processor otherwise idle), then draws when the rows are in.
"""

from __future__ import annotations

import contextlib
import importlib
import multiprocessing as mp
import os
import pickle
import signal
import threading
from pathlib import Path
from typing import Any

__all__ = ["PARTS", "Drawers", "FigureProcess", "start_drawers", "start_figure_process"]


def _write(job: tuple, part: tuple[int, int] | None) -> list[Path]:
    from scara_pin.viz import figures  # the module: what a test patches there is used

    result, folder, names, compare = job
    return figures.write_figures(result, folder, names=names, compare=compare, part=part)


def _outcome(job: tuple, part: tuple[int, int]) -> tuple[str, Any]:
    try:
        return "ok", _write(job, part)
    except Exception as exc:  # sent back as text: the run's process reports it
        return "error", str(exc) or type(exc).__name__


def _read_all(fd: int) -> bytes:
    chunks = []
    while True:
        chunk = os.read(fd, 1 << 16)
        if not chunk:
            return b"".join(chunks)
        chunks.append(chunk)


def _child_starts(theirs: Any) -> None:
    """What a forked drawing process does first."""
    # the run's end of the pipe, inherited by the fork: closed, so that the run closing
    # its own end is an end of file here (else a drawer waiting for a job that never
    # comes would wait until it is killed)
    theirs.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _drawer(conn: Any, theirs: Any, parts: int) -> None:
    """The first drawing process: import, wait for the job, fork the others, draw."""
    _child_starts(theirs)
    from scara_pin.viz import figures  # matplotlib, while the run goes on

    try:
        what, job = conn.recv()
        while what == "prepare":  # the figures expected: their panels until the job comes
            with contextlib.suppress(Exception):  # else each figure makes its own
                figures.prepare_figures(job, stop=conn.poll)
            what, job = conn.recv()
    except (EOFError, OSError):  # the run failed or was stopped: nothing to draw
        return
    others = []  # (pid, read end) of the processes drawing parts 1 .. parts - 1
    for k in range(1, parts):
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:  # another drawing process
            os.close(r)
            for _, other in others:
                os.close(other)
            try:
                data = pickle.dumps(_outcome(job, (k, parts)))
                with os.fdopen(w, "wb") as out:
                    out.write(data)
            finally:
                os._exit(0)
        os.close(w)
        others.append((pid, r))
    outcomes = [_outcome(job, (0, parts))]
    for pid, r in others:
        outcomes.append(pickle.loads(
            _read_all(r) or pickle.dumps(("error", "a drawing process died"))))
        os.close(r)
        os.waitpid(pid, 0)
    for kind, value in outcomes:
        if kind == "error":
            conn.send(("error", value))
            return
    lists = [value for _, value in outcomes]  # part k: figures k, k + parts, ...
    conn.send(("ok", [f for i in range(max(map(len, lists)))
                      for f in (lst[i] for lst in lists if i < len(lst))]))


def _caller(conn: Any, theirs: Any, module: str) -> None:
    """A figure process: import ``module``, wait for one call, make it, send the value."""
    _child_starts(theirs)
    mod = importlib.import_module(module)
    try:
        name, args = conn.recv()
    except (EOFError, OSError):  # the sweep failed or was stopped: nothing to draw
        return
    try:
        value = ("ok", getattr(mod, name)(*args))
    except Exception as exc:  # sent back as text: the caller says it or draws itself
        value = ("error", str(exc) or type(exc).__name__)
    with contextlib.suppress(OSError):
        conn.send(value)


#: Processes that draw a run's figures on two processors (:func:`start_drawers`: one more
#: than the processors): more processes than processors, so that the scheduler shares them
#: out evenly (five figures in two processes are three in one of them: its last figure
#: would be drawn while the other processor is idle).
PARTS = 3


class _Forked:
    """A process forked now, and the pipe to it (``target(conn, theirs, *args)`` runs
    there; ``theirs`` is this process's end, which it closes)."""

    def __init__(self, target: Any, *args: Any) -> None:
        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=target, args=(child, self._conn, *args),
                                 daemon=True)
        self._proc.start()
        child.close()

    def _answer(self) -> Any:
        """The process's one answer (it is reaped): its value, or RuntimeError."""
        try:
            kind, value = self._conn.recv()
        except (EOFError, OSError):
            raise RuntimeError("the figure process died") from None
        finally:
            self.close()
        if kind == "error":
            raise RuntimeError(value)
        return value

    def close(self, stop: bool = False) -> None:
        """Reap the process; with ``stop``, stop it first (a failed run).

        Parameters
        ----------
        stop : bool, optional
        """
        with contextlib.suppress(OSError):
            self._conn.close()  # a drawer still waiting for its job exits
        if stop and self._proc.is_alive():
            # SIGKILL, not SIGTERM: a drawer just forked may still have the run's SIGTERM
            # handler, which would print a traceback into the run's one-line error
            self._proc.kill()
        if self._proc.is_alive():
            self._proc.join(timeout=30.0)
        if self._proc.is_alive():  # pragma: no cover - a stuck drawer
            self._proc.kill()
            self._proc.join()


class Drawers(_Forked):
    """The drawing processes of one run (:func:`start_drawers`).

    Parameters
    ----------
    parts : int, optional
        How many processes draw (each every ``parts``-th figure).
    """

    def __init__(self, parts: int = PARTS) -> None:
        if parts < 1:
            raise ValueError(f"parts={parts!r}; expected at least one drawing process")
        super().__init__(_drawer, parts)

    def draw(self, result: Any, folder: Path, names: Any, compare: Any) -> None:
        """Hand over the finished run; the figures are drawn from now on.

        Parameters
        ----------
        result, compare : SimResult
        folder : pathlib.Path
            Where the PNG files go.
        names : mapping or None
            :func:`~scara_pin.viz.figures.write_figures`'s ``names``.
        """
        self._conn.send(("draw", (result, folder, names, compare)))

    def prepare(self, expected: list[tuple[str, int]]) -> None:
        """Say which figures the run will likely have, before it runs: their empty
        panels are made while it does (:func:`scara_pin.viz.figures.prepare_figures`).

        A guess: a figure not prepared is drawn all the same, panels prepared for no
        figure are left; the files are the same either way.  Before :meth:`draw` (each
        call adds to what is prepared).

        Parameters
        ----------
        expected : list of (str, int)
            ``prepare_figures``'s ``expected``.
        """
        with contextlib.suppress(OSError):  # a drawer that died says so at draw
            self._conn.send(("prepare", list(expected)))

    def files(self) -> list[Path]:
        """Wait for the figures; the files written, in order.

        Returns
        -------
        list of pathlib.Path

        Raises
        ------
        RuntimeError
            A figure failed (its message) or a drawing process died.
        """
        return self._answer()


class FigureProcess(_Forked):
    """One process that imports a module now and makes one call of it later
    (:func:`start_figure_process`).

    Parameters
    ----------
    module : str
        The module to import, by name (the plotting code).
    """

    def __init__(self, module: str) -> None:
        super().__init__(_caller, module)
        self._sent = False

    def send(self, name: str, *args: Any) -> None:
        """Start ``module.name(*args)`` there (once); :meth:`answer` waits for its value.

        Parameters
        ----------
        name : str
            A function of the module.
        *args
            Its arguments (pickled across).

        Raises
        ------
        RuntimeError
            The process died (it is reaped).
        """
        try:
            self._conn.send((name, args))
            self._sent = True
        except OSError:
            self.close(stop=True)
            raise RuntimeError("the figure process died") from None

    def answer(self) -> Any:
        """Wait for the value of the call :meth:`send` started (the process ends).

        Returns
        -------
        Any
            What the function returned.

        Raises
        ------
        RuntimeError
            It raised (its message), the process died, or no call was sent (it is
            reaped: waiting would wait for ever).
        """
        if not self._sent:
            self.close(stop=True)
            raise RuntimeError("the figure process was sent no call")
        return self._answer()


def _forkable_cores() -> int:
    """Processors this process may use when it may fork a drawing process, else 0: on one
    core, where processes cannot be forked, or when this process runs other threads
    (forking it could copy a lock one of them holds)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
        os.cpu_count() or 1)
    if cores < 2 or "fork" not in mp.get_all_start_methods() or threading.active_count() > 1:
        return 0
    return cores


def start_drawers(figures: bool) -> Drawers | None:
    """The drawing processes, started now, or None (draw in this process).

    One more drawing process than this process may use processors (:data:`PARTS` on
    two); None without figures, on one core, where processes cannot be forked, or when
    this process runs other threads (forking it could copy a lock one of them holds).

    Parameters
    ----------
    figures : bool
        Whether the run writes figures.

    Returns
    -------
    Drawers or None
    """
    cores = _forkable_cores() if figures else 0
    return Drawers(parts=cores + 1) if cores else None


def start_figure_process(module: str) -> FigureProcess | None:
    """A process importing ``module`` from now on, for one call later, or None (call it in
    this process): as :func:`start_drawers`, only where a process can be forked and may
    run beside this one.

    Parameters
    ----------
    module : str
        The module's name.

    Returns
    -------
    FigureProcess or None
    """
    return FigureProcess(module) if _forkable_cores() else None
