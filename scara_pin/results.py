"""Simulation results: named, time-major arrays, status and typed run metadata.

:class:`SimResult` holds the arrays; :class:`RunMetadata` (with :class:`RobotInfo`) says
how they were made.  Both are written to and read from one ``.npz`` file by the same code
(:meth:`SimResult.save`, :meth:`SimResult.load`).
"""

from __future__ import annotations

import io
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from scara_pin.errors import MetadataError, ScaraPinError
from scara_pin.io import atomic_write_bytes
from scara_pin.model import (
    JOINT_KINDS,
    STANDARD_GRAVITY,
    RobotModel,
    configuration_layout,
    positions_from_configuration,
)
from scara_pin.result_files import read_metadata, read_npz_arrays

__all__ = ["RobotInfo", "RunMetadata", "SimResult"]

_CORE = ("t", "q", "v", "tau", "contact_force", "friction", "disturbance")
_META_KEY = "__metadata__"


def _need(cond: bool, source: str, key: str, expected: str, value: Any) -> None:
    if not cond:
        raise MetadataError(f"{source}: metadata[{key}] is {value!r}; expected {expected}")


def _opt_float(d: dict, key: str, source: str) -> float | None:
    val = d.get(key)
    if val is None:
        return None
    _need(not isinstance(val, bool) and isinstance(val, int | float), source, repr(key),
          "a number", val)
    return float(val)


@dataclass(frozen=True)
class RobotInfo:
    """Everything needed to rebuild the robot of a run.

    Attributes
    ----------
    name : str
        The model's name.
    urdf : str
        The URDF text actually used (overrides applied).
    package_dirs : tuple of str
        Folders for ``package://`` mesh paths.
    base_dir : str or None
        Folder of the original URDF file, against which relative mesh paths resolve.
    gravity : float
        Magnitude of gravity along -z [m/s^2].
    """

    name: str
    urdf: str
    package_dirs: tuple[str, ...] = ()
    base_dir: str | None = None
    gravity: float = STANDARD_GRAVITY

    @classmethod
    def from_model(cls, model: RobotModel) -> RobotInfo:
        """The description of a model.

        Parameters
        ----------
        model : RobotModel

        Returns
        -------
        RobotInfo
        """
        info = cls.__new__(cls)
        for key, value in (("name", model.name), ("package_dirs", tuple(model.package_dirs)),
                           ("base_dir", model.base_dir),
                           ("gravity", model.gravity_magnitude)):
            object.__setattr__(info, key, value)
        # the text when first read (:meth:`__getattr__`): a sweep's sample never reads its
        # link-mass variant's, which is written out from the base's text
        object.__setattr__(info, "_urdf_of", model.to_urdf)
        return info

    def __getattr__(self, name: str) -> Any:
        # only for an attribute not set: the URDF text of :meth:`from_model`, written once
        make = self.__dict__.get("_urdf_of") if name == "urdf" else None
        if make is None:
            raise AttributeError(f"'{type(self).__name__}' object has no attribute {name!r}")
        text = make()  # two threads may both write it: the same text
        self.__dict__["urdf"] = text
        self.__dict__.pop("_urdf_of", None)
        return text

    def __getstate__(self) -> dict[str, Any]:
        # the fields, the text written: a copy or a pickle holds no model
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def to_model(self) -> RobotModel:
        """Rebuild the model (same URDF text, mesh folders and gravity).

        A ``<mimic>`` joint is rebuilt as the independent joint the run simulated.

        Returns
        -------
        RobotModel
        """
        return RobotModel(self.urdf, name=self.name, package_dirs=self.package_dirs,
                          base_dir=self.base_dir, gravity=self.gravity, mimic="independent")

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form.

        Returns
        -------
        dict
        """
        return {"name": self.name, "urdf": self.urdf, "package_dirs": list(self.package_dirs),
                "base_dir": self.base_dir, "gravity": self.gravity}

    @classmethod
    def from_dict(cls, data: Any, source: str = "result") -> RobotInfo:
        """Read :meth:`to_dict`'s form, naming the field that is missing or mistyped.

        Parameters
        ----------
        data : mapping
        source : str
            For messages (e.g. the file).

        Returns
        -------
        RobotInfo
        """
        _need(isinstance(data, dict), source, "'robot'", "a mapping with the URDF text "
              "('urdf'), 'name', 'package_dirs' and 'gravity'", data)
        urdf = data.get("urdf")
        _need(isinstance(urdf, str) and "<robot" in urdf, source, "'robot']['urdf'",
              "the URDF text actually used", None if urdf is None else "...")
        dirs = data.get("package_dirs") or []
        if isinstance(dirs, str):
            dirs = [dirs]
        _need(isinstance(dirs, list), source, "'robot']['package_dirs'", "a list of folders",
              dirs)
        gravity = data.get("gravity", STANDARD_GRAVITY)
        _need(not isinstance(gravity, bool) and isinstance(gravity, int | float)
              and math.isfinite(gravity), source, "'robot']['gravity'", "a number", gravity)
        base = data.get("base_dir")
        _need(base is None or isinstance(base, str), source, "'robot']['base_dir'",
              "a folder or null", base)
        return cls(name=str(data.get("name") or "robot"), urdf=urdf,
                   package_dirs=tuple(str(p) for p in dirs), base_dir=base,
                   gravity=float(gravity))


@dataclass(frozen=True)
class RunMetadata:
    """How a run was made: written by :func:`scara_pin.simulate` and the application.

    Every field has a default, so a result assembled by hand needs none of them.

    Attributes
    ----------
    dt : float or None
        Plant step [s].
    control_period : float or None
        Controller sampling period [s].
    t0, t_final : float or None
        Start and end times [s].
    robot : RobotInfo or None
        The plant's robot (what the replay rebuilds).
    contacts : tuple of dict
        One description per contact of the plant, in the column order of
        ``contact_force`` (a joint spring: ``{"joint", "k", "d0"}``).
    friction : dict
        ``{"alpha": [...], "viscous": [...]}`` per joint.
    joint_kinds : dict of str to str
        Joint name -> ``"revolute"``, ``"prismatic"`` or ``"continuous"`` (whose angle is
        stored in ``q`` as cosine and sine), in the order of the joints.
    controller : tuple of dict
        Descriptions of the control laws (``describe()`` of each).
    discretization : str or None
        ``"explicit"`` or ``"implicit"`` (the label of a run in figures).
    engine : str or None
        ``"reference"`` or ``"compiled"``: the engine that ran it .
    engine_reason : str or None
        Why ``engine="auto"`` ran the reference engine (what the compiled one does not
        cover); None when the engine ran as asked.
    scenario_name : str or None
    seed : int or None
    scenario : dict or None
        The whole scenario, as validated.
    plant_overrides, controller_overrides : dict
        Parameter overrides of the two models.
    """

    dt: float | None = None
    control_period: float | None = None
    t0: float | None = None
    t_final: float | None = None
    robot: RobotInfo | None = None
    contacts: tuple[dict[str, Any], ...] = ()
    friction: dict[str, Any] = field(default_factory=dict)
    joint_kinds: dict[str, str] = field(default_factory=dict)
    controller: tuple[dict[str, Any], ...] = ()
    discretization: str | None = None
    engine: str | None = None
    engine_reason: str | None = None
    scenario_name: str | None = None
    seed: int | None = None
    scenario: dict[str, Any] | None = None
    plant_overrides: dict[str, Any] = field(default_factory=dict)
    controller_overrides: dict[str, Any] = field(default_factory=dict)

    def replace(self, **changes: Any) -> RunMetadata:
        """A copy with some fields changed (``dataclasses.replace``).

        Parameters
        ----------
        **changes
            Field values.

        Returns
        -------
        RunMetadata
        """
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form (the layout of ``result.npz``'s metadata).

        Returns
        -------
        dict
        """
        out: dict[str, Any] = {}
        for f in fields(self):
            val = getattr(self, f.name)
            if f.name == "robot":
                val = None if val is None else val.to_dict()
            elif isinstance(val, tuple):
                val = [dict(x) for x in val]
            out[f.name] = val
        return out

    @classmethod
    def from_dict(cls, data: Any, source: str = "result") -> RunMetadata:
        """Read :meth:`to_dict`'s form; unknown keys are refused, missing ones default.

        Parameters
        ----------
        data : mapping
        source : str
            For messages (e.g. the file).

        Returns
        -------
        RunMetadata
        """
        _need(isinstance(data, dict), source, "", "a mapping", type(data).__name__)
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise MetadataError(
                f"{source}: unknown metadata keys {unknown}; keys are {sorted(known)}")
        kw: dict[str, Any] = {}
        for key in ("dt", "control_period", "t0", "t_final"):
            kw[key] = _opt_float(data, key, source)
        if data.get("robot") is not None:
            kw["robot"] = RobotInfo.from_dict(data["robot"], source)
        for key in ("contacts", "controller"):
            val = data.get(key) or []
            _need(isinstance(val, list) and all(isinstance(x, dict) for x in val), source,
                  repr(key), "a list of mappings", val)
            kw[key] = tuple(val)
        for key in ("friction", "joint_kinds", "plant_overrides", "controller_overrides"):
            val = data.get(key) or {}
            _need(isinstance(val, dict), source, repr(key), "a mapping", val)
            kw[key] = dict(val)
        for key in ("discretization", "engine", "engine_reason", "scenario_name"):
            val = data.get(key)
            _need(val is None or isinstance(val, str), source, repr(key), "a string", val)
            kw[key] = val
        seed = data.get("seed")
        _need(seed is None or (isinstance(seed, int) and not isinstance(seed, bool)), source,
              "'seed'", "an integer", seed)
        kw["seed"] = seed
        scen = data.get("scenario")
        _need(scen is None or isinstance(scen, dict), source, "'scenario'", "a mapping", scen)
        kw["scenario"] = scen
        return cls(**kw)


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
        Configurations (Pinocchio's: cosine and sine for a continuous joint; the joint
        positions are :meth:`joint_positions`).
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
    metadata : RunMetadata
        How the run was made (steps, robot, contacts, laws, scenario).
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
    metadata: RunMetadata = field(default_factory=RunMetadata)

    def __post_init__(self) -> None:
        if not isinstance(self.metadata, RunMetadata):
            raise ScaraPinError(
                f"SimResult.metadata is a {type(self.metadata).__name__}; expected a "
                "RunMetadata"
            )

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

    def joint_positions(self) -> np.ndarray:
        """The position of each joint over time, one column per joint (``joint_names``).

        Computed from ``q`` and ``metadata.joint_kinds``.  Without continuous joints this
        is ``q`` itself (the same array).  A continuous joint's angle ``atan2(sin, cos)``
        is unwrapped over time (``numpy.unwrap``), so that its history is continuous, and
        put on the branch of its desired position: when ``logs["q_des"]`` has a finite
        value for the joint, the whole column is shifted by whole turns so that its first
        such row lies within pi of it (then ``joint_positions() - logs["q_des"]`` is the
        tracking error); else it starts in (-pi, pi].

        Returns
        -------
        numpy.ndarray, shape (N, nv)

        Raises
        ------
        MetadataError
            A joint kind that is not one of ``"revolute"``, ``"prismatic"`` and
            ``"continuous"``, or kinds that do not match the columns of ``q``.
        """
        names = self.joint_names
        raw = self.metadata.joint_kinds
        source = "result"
        _need(isinstance(raw, Mapping), source, "'joint_kinds'", "a mapping of joint name -> "
              f"one of {list(JOINT_KINDS)}", raw)
        for name in names:
            kind = raw.get(name, "revolute")
            _need(kind in JOINT_KINDS, source, f"'joint_kinds']['{name}'",
                  f"one of {list(JOINT_KINDS)}", kind)
        kinds = [raw.get(name, "revolute") for name in names]
        q = self.q
        if "continuous" not in kinds:
            if names and q.ndim == 2 and q.shape[1] != len(names):
                raise MetadataError(
                    f"{source}: q has {q.shape[1]} columns but metadata['joint_kinds'] "
                    f"{dict(raw)} describes {len(names)} joints {list(names)} with one entry "
                    "each; expected the kind of every joint ('continuous' ones take two)")
            return q
        first, continuous, nq = configuration_layout(kinds)
        if q.ndim != 2 or q.shape[1] != nq:
            raise MetadataError(
                f"{source}: q has shape {q.shape} but metadata['joint_kinds'] {dict(raw)} "
                f"needs {nq} columns; expected (N, {nq})")
        out = positions_from_configuration(np.asarray(q, dtype=float), first, continuous)
        q_des = self.logs.get("q_des")
        des_ok = (q_des is not None and np.ndim(q_des) == 2 and np.shape(q_des)[0] == len(q)
                  and np.shape(q_des)[1] == len(names))
        for j in np.flatnonzero(continuous):
            col = out[:, j]
            finite = np.isfinite(col)
            col[finite] = np.unwrap(col[finite])
            if des_ok:
                both = np.flatnonzero(finite & np.isfinite(q_des[:, j]))
                if both.size:
                    k = both[0]
                    col += 2.0 * np.pi * np.round((q_des[k, j] - col[k]) / (2.0 * np.pi))
        return out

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
            "metadata": self.metadata.to_dict(),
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
        arrays = read_npz_arrays(path)  # never unpickles
        if _META_KEY not in arrays:
            raise ScaraPinError(f"'{path}' is not a scara-pin result file (no metadata)")
        meta = read_metadata(arrays.pop(_META_KEY), path)  # a JSON object, or MetadataError
        missing = [k for k in _CORE if k not in arrays]
        if missing:
            raise ScaraPinError(f"result file '{path}' lacks the arrays {missing}")
        return cls(
            **{k: arrays[k] for k in _CORE},
            logs={k: arrays[k] for k in meta.get("log_names", [])},
            joint_names=tuple(meta.get("joint_names", ())),
            success=bool(meta.get("success", True)),
            message=str(meta.get("message", "")),
            metadata=RunMetadata.from_dict(meta.get("metadata", {}), f"'{path}'"),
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
