"""Atomic file writes: a temporary file in the same folder, then ``os.replace``; and the
check that an output folder is new."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

from scara_pin.errors import ScaraPinError

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "cache_dir", "default_mode",
           "refuse_existing_folder"]


def refuse_existing_folder(folder: str | os.PathLike[str]) -> None:
    """Refuse an output folder that exists already (a run's ``--out``): nothing of the
    user's is overwritten or mixed with a new run's files.

    Parameters
    ----------
    folder : path

    Raises
    ------
    ScaraPinError
        ``folder`` exists (as a folder, a file or anything else).
    """
    if os.path.lexists(folder):
        raise ScaraPinError(
            f"output folder '{folder}' already exists; choose another --out or remove it")


def default_mode(directory: bool = False) -> int:
    """The permissions a plain ``open()`` (or ``mkdir``) would give under the umask.

    ``tempfile`` creates owner-only files and folders; renamed into place they would
    surprise a user, so they get these permissions first.

    Parameters
    ----------
    directory : bool, optional

    Returns
    -------
    int
    """
    mask = os.umask(0)
    os.umask(mask)
    return (0o777 if directory else 0o666) & ~mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    Parameters
    ----------
    path : path
        The final file.
    suffix : str, optional
        Suffix for the temporary file (some writers insist on an extension).

    Yields
    ------
    pathlib.Path
        Where to write.  On an exception the temporary file is removed and ``path`` is
        left as it was.
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.", suffix=suffix or ".tmp",
                               dir=final.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, default_mode())
        os.replace(tmp_path, final)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def _write(path: str | os.PathLike[str], mode: str, writer: Callable[[IO], None]) -> Path:
    with atomic_path(path) as tmp, open(tmp, mode) as fh:
        writer(fh)
        fh.flush()
        os.fsync(fh.fileno())
    return Path(path)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically.

    Parameters
    ----------
    path : path
    data : bytes

    Returns
    -------
    pathlib.Path
    """
    return _write(path, "wb", lambda fh: fh.write(data))


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically.

    Parameters
    ----------
    path : path
    text : str

    Returns
    -------
    pathlib.Path
    """
    return atomic_write_bytes(path, text.encode("utf-8"))


def cache_dir() -> Path:
    """scara-pin's cache folder: the generated loops (and numba's cache of them), URDFs.

    ``$SCARA_PIN_CACHE_DIR``, else ``$XDG_CACHE_HOME/scara-pin`` (``~/.cache/scara-pin``),
    else a folder in the temporary directory when that one cannot be written.  Whatever
    is in it can be deleted: it is made again when needed.

    Returns
    -------
    pathlib.Path
    """
    env = os.environ.get("SCARA_PIN_CACHE_DIR")
    base = Path(env) if env else Path(os.environ.get("XDG_CACHE_HOME",
                                                     Path.home() / ".cache")) / "scara-pin"
    try:
        base.mkdir(parents=True, exist_ok=True)
        probe = base / f".probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
        return base
    except OSError:
        alt = Path(tempfile.gettempdir()) / f"scara-pin-{os.getuid()}"
        alt.mkdir(parents=True, exist_ok=True)
        return alt
