"""Reading a result file defensively: what :meth:`scara_pin.SimResult.load` opens.

A ``result.npz`` may be anything a user points at: not a zip, a zip of other arrays, or a
scara-pin file whose metadata was edited.  Each is a :class:`~scara_pin.errors.MetadataError`
or :class:`~scara_pin.errors.ScaraPinError` naming the file and what was expected; numpy's
own advice to load a file with ``allow_pickle=True`` is never passed on (a pickle can run
code: an untrusted file must not be unpickled).
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from scara_pin.errors import MetadataError, ScaraPinError

__all__ = ["read_metadata", "read_npz_arrays"]


def read_npz_arrays(path: Path) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` file, never unpickling anything.

    Parameters
    ----------
    path : pathlib.Path

    Returns
    -------
    dict of str to numpy.ndarray

    Raises
    ------
    ScaraPinError
        The file is not an ``.npz`` archive of plain arrays.
    """
    if not zipfile.is_zipfile(path):
        raise ScaraPinError(
            f"'{path}' is not a scara-pin result file: expected an .npz archive (a zip of "
            "arrays) written by SimResult.save")
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except ValueError as exc:
        if "pickle" in str(exc):
            raise ScaraPinError(
                f"'{path}' is not a scara-pin result file: it holds object (pickled) "
                "arrays, which are not read") from None
        raise ScaraPinError(f"'{path}' is not a scara-pin result file: {exc}") from None
    except (OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise ScaraPinError(f"'{path}' is not a scara-pin result file: an unreadable "
                            f"archive ({type(exc).__name__}: {exc})") from None


def read_metadata(raw: np.ndarray, path: Path) -> dict[str, Any]:
    """The metadata record of a result file: a JSON object, UTF-8 encoded.

    Parameters
    ----------
    raw : numpy.ndarray
        The bytes stored under the metadata key.
    path : pathlib.Path
        The file, for messages.

    Returns
    -------
    dict

    Raises
    ------
    MetadataError
        Not UTF-8, not JSON, or JSON but not an object.
    """
    try:
        text = np.asarray(raw).tobytes().decode("utf-8")
        meta = json.loads(text)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MetadataError(f"'{path}': its metadata is not JSON ({exc}); expected the "
                            "JSON object written by SimResult.save") from None
    if not isinstance(meta, dict):
        raise MetadataError(f"'{path}': its metadata is JSON {type(meta).__name__}, "
                            "expected an object (a mapping of fields)")
    for key in ("log_names", "joint_names"):
        value = meta.get(key, [])
        if not (isinstance(value, list) and all(isinstance(x, str) for x in value)):
            raise MetadataError(f"'{path}': metadata '{key}' is {value!r}; expected a list "
                                "of names")
    return meta
