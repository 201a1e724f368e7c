"""Processes that draw a run's figures side by side, with one import of matplotlib.

A run's own process never imports matplotlib: :func:`start_drawers` forks a process as
the run starts; it imports the plotting code while the run goes on, then waits for the
finished result.  When it comes, that process forks the others (:data:`PARTS` in all;
they have the plotting code and the result already: no import, no copy), each draws every
``PARTS``-th figure (:func:`scara_pin.viz.figures.write_figures`'s ``part``) and writes
it, and the file lists come back in the order one process would have written them.
Ctrl-C and SIGTERM are the run's process's to handle: it stops the drawers
(:meth:`Drawers.close`).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import pickle
import signal
import threading
from pathlib import Path
from typing import Any

__all__ = ["PARTS", "Drawers", "start_drawers"]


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


def _drawer(conn: Any, parts: int, theirs: Any) -> None:
    """The first drawing process: import, wait for the job, fork the others, draw."""
    # the run's end of the pipe, inherited by the fork: closed, so that the run closing
    # its own end is an end of file here (else a drawer waiting for a job that never
    # comes would wait until it is killed)
    theirs.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    import scara_pin.viz.figures  # noqa: F401  (matplotlib, while the run goes on)

    try:
        job = conn.recv()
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


#: Processes that draw a run's figures on two processors (:func:`start_drawers`: one more
#: than the processors): more processes than processors, so that the scheduler shares them
#: out evenly (five figures in two processes are three in one of them: its last figure
#: would be drawn while the other processor is idle).
PARTS = 3


class Drawers:
    """The drawing processes of one run (:func:`start_drawers`).

    Parameters
    ----------
    parts : int, optional
        How many processes draw (each every ``parts``-th figure).
    """

    def __init__(self, parts: int = PARTS) -> None:
        if parts < 1:
            raise ValueError(f"parts={parts!r}; expected at least one drawing process")
        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_drawer, args=(child, parts, self._conn),
                                 daemon=True)
        self._proc.start()
        child.close()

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
        self._conn.send((result, folder, names, compare))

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
        """Reap the drawing processes; with ``stop``, stop them first (a failed run).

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
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
        os.cpu_count() or 1)
    if (not figures or cores < 2 or "fork" not in mp.get_all_start_methods()
            or threading.active_count() > 1):
        return None
    return Drawers(parts=cores + 1)
