"""Simulation results: named, time-major arrays plus status, saved as one ``.npz`` file."""

from __future__ import annotations

import io
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ScaraPinError
from .io import atomic_write_bytes

__all__ = ["SimResult"]

_CORE = ("t", "q", "v", "tau", "contact_force", "friction", "disturbance")
_META_KEY = "__metadata__"


@dataclass(eq=False)
class SimResult:
    """The outcome of :func:`scara_pin.simulate`.

    All arrays are time-major: row ``k`` belongs to time ``t[k]``.  Quantities that act
    over a step (``tau``, ``friction``, ``disturbance``) are those applied from ``t[k]`` to
    ``t[k+1]``; the last row repeats the value held at the final time.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Times [s].
    q : numpy.ndarray, shape (N, nq)
        Configurations.
    v : numpy.ndarray, shape (N, nv)
        Velocities.
    tau : numpy.ndarray, shape (N, nv)
        Control torques/forces (zero-order hold of the sampled controller).
    contact_force : numpy.ndarray, shape (N, nc)
        Force of each unilateral contact (>= 0), one column per contact.
    friction : numpy.ndarray, shape (N, nv)
        Coulomb (+ viscous) friction torque the plant applied, the set-valued part as solved.
    disturbance : numpy.ndarray, shape (N, nv)
        The disturbance w(t) applied.
    logs : dict of str to numpy.ndarray
        What the controller logged (e.g. ``s``, ``q_des``), time-major, held between samples.
    joint_names : tuple of str
        Names of the joints, the column order of ``v``, ``tau``, ...
    success : bool
        False when the run stopped early (divergence).
    message : str
        Why the run ended.
    metadata : dict
        JSON-serialisable information (dt, control period, scenario, versions, ...).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    contact_force: np.ndarray
    friction: np.ndarray
    disturbance: np.ndarray
    logs: dict[str, np.ndarray] = field(default_factory=dict)
    joint_names: tuple[str, ...] = ()
    success: bool = True
    message: str = ""
    metadata: dict[str, Any] = field(default_factory=dict)

    # ------------------------------------------------------------------ access
    @property
    def arrays(self) -> dict[str, np.ndarray]:
        """All arrays by name: the core ones, then the controller logs."""
        out = {name: getattr(self, name) for name in _CORE}
        out.update(self.logs)
        return out

    def __getitem__(self, name: str) -> np.ndarray:
        arrays = self.arrays
        try:
            return arrays[name]
        except KeyError:
            raise KeyError(
                f"result has no array {name!r}; arrays are {sorted(arrays)}"
            ) from None

    def __contains__(self, name: object) -> bool:
        return name in self.arrays

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def __repr__(self) -> str:
        status = "success" if self.success else f"failed: {self.message}"
        span = f"t=[{self.t[0]:g}, {self.t[-1]:g}]" if len(self) else "empty"
        return f"SimResult({len(self)} samples, {span}, joints={list(self.joint_names)}, {status})"

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the result to one ``.npz`` file (arrays + JSON metadata), atomically.

        Parameters
        ----------
        path : path
            Target file; ``.npz`` is the usual suffix.

        Returns
        -------
        pathlib.Path
        """
        meta = {
            "joint_names": list(self.joint_names),
            "success": bool(self.success),
            "message": str(self.message),
            "log_names": list(self.logs),
            "metadata": self.metadata,
        }
        buf = io.BytesIO()
        payload = {name: np.asarray(arr) for name, arr in self.arrays.items()}
        payload[_META_KEY] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
        np.savez(buf, **payload)
        return atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> SimResult:
        """Read a result written by :meth:`save`.

        Parameters
        ----------
        path : path

        Returns
        -------
        SimResult
        """
        path = Path(path)
        if not path.is_file():
            raise ScaraPinError(f"result file '{path}' does not exist")
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except Exception as exc:
            raise ScaraPinError(f"'{path}' is not a scara-pin result file: {exc}") from None
        if _META_KEY not in arrays:
            raise ScaraPinError(f"'{path}' is not a scara-pin result file (no metadata)")
        meta = json.loads(arrays.pop(_META_KEY).tobytes().decode())
        missing = [k for k in _CORE if k not in arrays]
        if missing:
            raise ScaraPinError(f"result file '{path}' lacks the arrays {missing}")
        return cls(
            **{k: arrays[k] for k in _CORE},
            logs={k: arrays[k] for k in meta.get("log_names", [])},
            joint_names=tuple(meta.get("joint_names", ())),
            success=bool(meta.get("success", True)),
            message=str(meta.get("message", "")),
            metadata=dict(meta.get("metadata", {})),
        )

    def equals(self, other: SimResult) -> bool:
        """True if every array is bit-identical and the status and names match.

        Parameters
        ----------
        other : SimResult

        Returns
        -------
        bool
        """
        a, b = self.arrays, other.arrays
        if a.keys() != b.keys():
            return False
        same = all(
            x.shape == y.shape and x.dtype == y.dtype and x.tobytes() == y.tobytes()
            for x, y in ((a[k], b[k]) for k in a)
        )
        return (
            same
            and self.joint_names == other.joint_names
            and self.success == other.success
            and self.message == other.message
        )

    def slice_time(self, t_min: float = -np.inf, t_max: float = np.inf) -> Mapping[str, Any]:
        """Arrays restricted to ``t_min <= t <= t_max``.

        Parameters
        ----------
        t_min, t_max : float

        Returns
        -------
        dict of str to numpy.ndarray
        """
        mask = (self.t >= t_min) & (self.t <= t_max)
        return {k: v[mask] for k, v in self.arrays.items()}
