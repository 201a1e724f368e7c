"""A sweep's folder: what may be written into it, and one sweep at a time.

* :func:`check_sweep_folder`: ``--out`` must be a new or empty folder, or one that holds
  this very plan (a resume); a folder with other files (the user's own ``report.txt``,
  another program's ``table.csv``) is refused unless ``force``; a folder that holds
  another sweep's plan is always refused (its samples would be mixed with this plan's).
* :func:`sweep_lock`: an exclusive ``flock`` on ``<out>/.sweep.lock`` for the whole sweep.
  The operating system releases it when the process ends, however it ends (``kill -9``
  included), so a killed sweep never leaves the folder locked; a second sweep started
  into the same folder while the first runs is refused at once, naming the first's
  process id.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from scara_pin.errors import ScaraPinError

__all__ = ["LOCK_NAME", "SWEEP_FILES", "check_sweep_folder", "remove_if_unused", "sweep_lock"]

#: The lock file inside a sweep folder.
LOCK_NAME = ".sweep.lock"

#: The files a sweep writes into its folder.
SWEEP_FILES = ("plan.json", "samples.jsonl", "table.csv", "report.txt", "sweep.png")


def check_sweep_folder(out: Path, plan_json: str, *, force: bool = False) -> None:
    """Refuse a sweep folder that is not new, empty, or a sweep of this plan.

    Parameters
    ----------
    out : pathlib.Path
        The ``--out`` folder.
    plan_json : str
        The text of this sweep's ``plan.json`` (:meth:`SweepPlan.to_json`).
    force : bool, optional
        Write into a folder that holds other files (those named like a sweep's are
        overwritten).  Never into a folder holding another sweep's plan.

    Raises
    ------
    ScaraPinError
        ``out`` is a file; holds another sweep; or holds other files and ``force`` is off.
    """
    if out.exists() and not out.is_dir():
        raise ScaraPinError(f"'{out}' is a file; expected a sweep folder for --out")
    if not out.is_dir():
        return
    plan_file = out / "plan.json"
    if plan_file.is_file():
        if plan_file.read_text(encoding="utf-8", errors="replace") != plan_json:
            raise ScaraPinError(
                f"'{out}' holds another sweep (its plan.json differs); choose another --out"
            )
        return
    if plan_file.exists():
        raise ScaraPinError(f"'{out}': plan.json is not a file; choose another --out")
    others = sorted(p.name for p in out.iterdir() if not _housekeeping(p.name))
    if others and not force:
        listed = ", ".join(others[:5]) + (", ..." if len(others) > 5 else "")
        clash = [n for n in others if n in SWEEP_FILES]
        what = (f"; {', '.join(clash)} would be overwritten" if clash else "")
        raise ScaraPinError(
            f"'{out}' is not a sweep folder (no plan.json) and holds {listed}{what}; "
            "choose a new or empty --out, or pass --force to write the sweep into it"
        )


def _housekeeping(name: str) -> bool:
    """The lock, or a sweep file being written (``.plan.json.<random>.tmp``, the atomic
    write's temporary: a sweep that holds the folder is writing it; the lock then says
    so)."""
    return name == LOCK_NAME or (name.startswith(".") and name.endswith(".tmp") and any(
        name.startswith(f".{f}.") for f in SWEEP_FILES))


@contextlib.contextmanager
def sweep_lock(out: Path) -> Iterator[None]:
    """Hold the folder's sweep lock (``<out>/.sweep.lock``) for the ``with`` block.

    Parameters
    ----------
    out : pathlib.Path
        The sweep folder (it must exist).

    Yields
    ------
    None

    Raises
    ------
    ScaraPinError
        Another process holds the lock: a sweep is running in ``out``.
    """
    path = out / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
            who = f" (process {holder})" if holder.isdigit() else ""
            raise ScaraPinError(
                f"another sweep is running in '{out}'{who}; one sweep at a time per "
                "folder: wait for it to finish (or stop it), then run the command again "
                "to resume") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        yield
    finally:
        os.close(fd)  # closing releases the lock (as the end of the process does)


def remove_if_unused(out: Path) -> None:
    """Remove a sweep folder that holds nothing but its lock file (a refused sweep's).

    Parameters
    ----------
    out : pathlib.Path
    """
    with contextlib.suppress(OSError):
        if {p.name for p in out.iterdir()} <= {LOCK_NAME}:
            (out / LOCK_NAME).unlink(missing_ok=True)
            out.rmdir()
