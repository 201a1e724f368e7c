"""Robot model: a URDF loaded by Pinocchio, with parameter overrides applied through yourdfpy.

The URDF files are found by :mod:`scara_pin.robots`; the overrides and the URDF checks are
:mod:`scara_pin.urdf_overrides`.  :class:`RobotModel` wraps one immutable
``pinocchio.Model`` and its own ``pinocchio.Data`` workspace (Pinocchio's Model/Data
split).  Vectors follow the model's joint order (:attr:`RobotModel.joint_names`).  The
dynamics methods check shapes and call :mod:`scara_pin.dynamics`, the unchecked functions
that hot loops call directly, each consumer with its own workspace
(:meth:`RobotModel.create_data`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import pinocchio as pin

from . import dynamics
from .errors import ModelError, ShapeError, URDFError
from .robots import example_robot_data_dir, example_robot_urdf_path, scara_urdf_path
from .urdf_overrides import read_urdf, urdf_with_overrides

__all__ = [
    "STANDARD_GRAVITY",
    "RobotModel",
]

#: Standard gravity [m/s^2], the value of Table I of the paper (and of ISO 80000-3).
STANDARD_GRAVITY = 9.80665


def _check_shape(name: str, x: Any, size: int) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.shape != (size,):
        raise ShapeError(f"{name} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise ShapeError(f"{name}[{bad}] is {arr[bad]}; expected finite values")
    return arr


class RobotModel:
    """A robot's rigid-body dynamics, by Pinocchio, built from a URDF.

    Use the constructors :meth:`from_urdf`, :meth:`scara` and
    :meth:`from_example_robot_data`.

    Parameters
    ----------
    urdf_xml : str
        The URDF text actually used (after overrides).
    name : str, optional
        A name for messages and results.
    gravity : float, optional
        Magnitude of gravity along -z [m/s^2]; default the standard gravity of Table I.
    package_dirs : sequence of path, optional
        Folders that ``package://`` mesh paths are resolved against (for visualisation).
    base_dir : path, optional
        Folder of the URDF file, against which relative mesh paths are resolved.
    overrides : mapping, optional
        The overrides that were applied (kept for :attr:`overrides`).
    """

    def __init__(
        self,
        urdf_xml: str,
        *,
        name: str | None = None,
        gravity: float = STANDARD_GRAVITY,
        package_dirs: Iterable[str | os.PathLike[str]] = (),
        base_dir: str | os.PathLike[str] | None = None,
        overrides: Mapping[str, Any] | None = None,
    ) -> None:
        g = float(gravity)
        if not math.isfinite(g):
            raise ModelError(f"gravity {gravity!r} is invalid; expected a finite number")
        try:
            model = pin.buildModelFromXML(urdf_xml)
        except Exception as exc:
            raise URDFError(f"Pinocchio could not build a model from the URDF: {exc}") from None
        if model.nv == 0:
            raise URDFError("the URDF has no movable joint; expected at least one")
        model.gravity.linear = np.array([0.0, 0.0, -g])
        self._model = model
        self._data = model.createData()
        self._urdf_xml = urdf_xml
        self._gravity = g
        self.name = name or model.name or "robot"
        self.package_dirs = tuple(str(p) for p in package_dirs)
        self.base_dir = None if base_dir is None else str(base_dir)
        self.overrides = dict(overrides or {})
        names = list(model.names)[1:]
        self._joint_names = tuple(names)
        self._index = {n: int(model.joints[i + 1].idx_v) for i, n in enumerate(names)}
        self._nv_of = {n: int(model.joints[i + 1].nv) for i, n in enumerate(names)}

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_urdf(
        cls,
        path_or_xml: str | os.PathLike[str] | bytes,
        overrides: Mapping[str, Any] | None = None,
        *,
        gravity: float = STANDARD_GRAVITY,
        package_dirs: Iterable[str | os.PathLike[str]] = (),
        name: str | None = None,
    ) -> RobotModel:
        """Load a URDF file or URDF text, apply parameter overrides, build the model.

        Parameters
        ----------
        path_or_xml : str, path or bytes
            A URDF file path, or the URDF XML itself.
        overrides : mapping of str to value, optional
            Parameter overrides with dotted keys ``<link or joint>.<field>``.  Link fields:
            ``mass``, ``com`` (xyz of the inertial frame), ``com_rpy``,
            ``inertia.ixx`` ... ``inertia.izz``.  Joint fields: ``origin.xyz``,
            ``origin.rpy``, ``axis``, ``limit.lower|upper|effort|velocity``,
            ``dynamics.damping|friction``.  Applied with yourdfpy.  A value ``"*1.3"``
            scales the URDF's value (``{"link3.mass": "*1.3"}``: 30 % heavier); the name
            ``*`` stands for every link with mass or every movable joint
            (``{"*.mass": "*1.3"}``).
        gravity : float, optional
            Magnitude of gravity along -z [m/s^2] (default 9.80665).
        package_dirs : sequence of path, optional
            Folders for ``package://`` mesh paths.
        name : str, optional
            Name of the model (default: the URDF's robot name).

        Returns
        -------
        RobotModel

        Raises
        ------
        URDFError
            Missing file, malformed XML, or a URDF that Pinocchio rejects.
        OverrideError
            An override naming an unknown link, joint or field, or with a bad value.
        ModelError
            A negative or non-finite mass, or an inertia that is not physically valid.
        """
        xml, path = read_urdf(path_or_xml)
        source = f"'{path}'" if path is not None else "text"
        overrides = dict(overrides or {})
        text = urdf_with_overrides(xml, overrides, source=source)
        return cls(
            text,
            name=name,
            gravity=gravity,
            package_dirs=package_dirs,
            base_dir=None if path is None else path.resolve().parent,
            overrides=overrides,
        )

    @classmethod
    def scara(
        cls, overrides: Mapping[str, Any] | None = None, *, gravity: float = STANDARD_GRAVITY
    ) -> RobotModel:
        """The paper's 4-DOF SCARA (Table I), joints ``q1, q2, q3, d1``.

        Parameters
        ----------
        overrides : mapping, optional
            Parameter overrides, as in :meth:`from_urdf` (links ``link1``, ``link2``,
            ``link3_rot``, ``link3``; joints ``q1``, ``q2``, ``q3``, ``d1``).
        gravity : float, optional
            Gravity [m/s^2]; Table I's 9.80665 by default.

        Returns
        -------
        RobotModel
        """
        return cls.from_urdf(scara_urdf_path(), overrides, gravity=gravity, name="scara")

    @classmethod
    def from_example_robot_data(
        cls,
        name: str,
        overrides: Mapping[str, Any] | None = None,
        *,
        gravity: float = STANDARD_GRAVITY,
    ) -> RobotModel:
        """A robot shipped by example-robot-data, e.g. ``"ur5"`` or ``"panda"``.

        Parameters
        ----------
        name : str
            A short name (see :func:`example_robot_names`) or a URDF path relative to
            example-robot-data's ``robots`` folder.
        overrides : mapping, optional
            Parameter overrides, as in :meth:`from_urdf`.
        gravity : float, optional
            Gravity [m/s^2].

        Returns
        -------
        RobotModel
        """
        share = example_robot_data_dir()
        path = example_robot_urdf_path(name)
        return cls.from_urdf(
            path, overrides, gravity=gravity, package_dirs=(share,), name=name
        )

    # ------------------------------------------------------------------ properties
    @property
    def pin_model(self) -> pin.Model:
        """The underlying ``pinocchio.Model`` (treat as read-only)."""
        return self._model

    @property
    def pin_data(self) -> pin.Data:
        """This model's own ``pinocchio.Data`` workspace."""
        return self._data

    @property
    def nq(self) -> int:
        """Size of the configuration vector."""
        return self._model.nq

    @property
    def nv(self) -> int:
        """Size of the velocity (and torque) vector."""
        return self._model.nv

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the movable joints, in the order of the vectors."""
        return self._joint_names

    @property
    def gravity_magnitude(self) -> float:
        """Magnitude of gravity along -z [m/s^2]."""
        return self._gravity

    @property
    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper configuration limits (each of shape (nq,))."""
        return (
            np.array(self._model.lowerPositionLimit, dtype=float),
            np.array(self._model.upperPositionLimit, dtype=float),
        )

    @property
    def velocity_limits(self) -> np.ndarray:
        """Velocity limits (shape (nv,))."""
        return np.array(self._model.velocityLimit, dtype=float)

    @property
    def effort_limits(self) -> np.ndarray:
        """Effort (torque or force) limits (shape (nv,))."""
        return np.array(self._model.effortLimit, dtype=float)

    def joint_index(self, name: str) -> int:
        """Index of a joint in the velocity (and torque) vector.

        Parameters
        ----------
        name : str
            A joint name from :attr:`joint_names`.

        Returns
        -------
        int
        """
        try:
            return self._index[name]
        except (KeyError, TypeError):
            raise ModelError(
                f"{self.name} has no joint {name!r}; joints are {list(self._joint_names)}"
            ) from None

    def joint_indices(self, names: Iterable[str] | None) -> np.ndarray:
        """Indices of several single-DOF joints (all joints when ``names`` is None).

        Parameters
        ----------
        names : iterable of str or None
            Joint names.

        Returns
        -------
        numpy.ndarray of int
        """
        if names is None:
            return np.arange(self.nv)
        if isinstance(names, str):
            names = [names]
        names = list(names)
        if len(set(names)) != len(names):
            raise ModelError(f"joint names {names} repeat a joint; expected distinct names")
        out = []
        for n in names:
            idx = self.joint_index(n)
            if self._nv_of[n] != 1:
                raise ModelError(
                    f"joint {n!r} has {self._nv_of[n]} degrees of freedom; expected a "
                    "single-DOF joint (revolute, prismatic or continuous)"
                )
            out.append(idx)
        return np.array(out, dtype=int)

    def joint_values(
        self, values: Any, what: str, *, nonnegative: bool = True
    ) -> np.ndarray:
        """A per-joint vector (nv,) from a number, nv values or a ``{joint: value}`` mapping.

        Joints a mapping does not name get 0.

        Parameters
        ----------
        values : float, sequence, mapping or None
            None means all zeros.
        what : str
            What the values are, for messages (e.g. ``"friction alpha"``).
        nonnegative : bool, optional
            Refuse negative values (default True).

        Returns
        -------
        numpy.ndarray, shape (nv,)
        """
        out = np.zeros(self.nv)
        if values is None:
            return out
        if isinstance(values, Mapping):
            for name, val in values.items():
                out[self.joint_index(name)] = float(val)
        else:
            arr = np.asarray(values, dtype=float)
            if arr.ndim == 0:
                out[:] = float(arr)
            elif arr.shape == (self.nv,):
                out[:] = arr
            else:
                raise ModelError(
                    f"{what}: expected a number, {self.nv} values (one per joint "
                    f"{list(self._joint_names)}) or a {{joint: value}} mapping; got shape "
                    f"{arr.shape}"
                )
        if not np.all(np.isfinite(out)) or (nonnegative and np.any(out < 0.0)):
            bound = ">= 0" if nonnegative else ""
            raise ModelError(f"{what}: expected finite values {bound}, got {out.tolist()}")
        return out

    def neutral(self) -> np.ndarray:
        """The neutral configuration (zeros for revolute and prismatic joints)."""
        return np.array(pin.neutral(self._model))

    def to_urdf(self) -> str:
        """The URDF text actually used, overrides applied.

        Returns
        -------
        str
        """
        return self._urdf_xml

    def with_overrides(self, overrides: Mapping[str, Any]) -> RobotModel:
        """A new model with further overrides applied on top of this one's URDF.

        Parameters
        ----------
        overrides : mapping
            As in :meth:`from_urdf`.

        Returns
        -------
        RobotModel
        """
        new = RobotModel.from_urdf(
            self._urdf_xml.encode(),
            overrides,
            gravity=self._gravity,
            package_dirs=self.package_dirs,
            name=self.name,
        )
        new.base_dir = self.base_dir
        new.overrides = {**self.overrides, **dict(overrides)}
        return new

    def __repr__(self) -> str:
        return f"RobotModel({self.name!r}, joints={list(self._joint_names)})"

    # ------------------------------------------------------------------ dynamics
    def create_data(self) -> pin.Data:
        """A fresh ``pinocchio.Data`` workspace of this model, for one consumer.

        Give each consumer that calls :mod:`scara_pin.dynamics` in its loop (a plant, a
        law) its own workspace, rather than sharing :attr:`pin_data`.

        Returns
        -------
        pinocchio.Data
        """
        return self._model.createData()

    def mass_matrix(self, q: Any) -> np.ndarray:
        """Joint-space inertia matrix M(q) by CRBA, symmetric.

        Parameters
        ----------
        q : array_like, shape (nq,)

        Returns
        -------
        numpy.ndarray, shape (nv, nv)
        """
        return dynamics.mass_matrix(self._model, self._data, _check_shape("q", q, self.nq))

    def nonlinear_effects(self, q: Any, v: Any) -> np.ndarray:
        """C(q, v) v + g(q) by RNEA.

        Parameters
        ----------
        q : array_like, shape (nq,)
        v : array_like, shape (nv,)

        Returns
        -------
        numpy.ndarray, shape (nv,)
        """
        return dynamics.nonlinear_effects(
            self._model, self._data, _check_shape("q", q, self.nq), _check_shape("v", v, self.nv)
        )

    def coriolis(self, q: Any, v: Any) -> np.ndarray:
        """Coriolis and centrifugal torques C(q, v) v.

        Parameters
        ----------
        q : array_like, shape (nq,)
        v : array_like, shape (nv,)

        Returns
        -------
        numpy.ndarray, shape (nv,)
        """
        q = _check_shape("q", q, self.nq)
        v = _check_shape("v", v, self.nv)
        return dynamics.nonlinear_effects(self._model, self._data, q, v) - dynamics.gravity(
            self._model, self._data, q
        )

    def coriolis_matrix(self, q: Any, v: Any) -> np.ndarray:
        """The Coriolis matrix C(q, v) of Pinocchio (Christoffel symbols, Mdot - 2C skew).

        Parameters
        ----------
        q : array_like, shape (nq,)
        v : array_like, shape (nv,)

        Returns
        -------
        numpy.ndarray, shape (nv, nv)
        """
        q = _check_shape("q", q, self.nq)
        v = _check_shape("v", v, self.nv)
        return np.array(pin.computeCoriolisMatrix(self._model, self._data, q, v))

    def gravity(self, q: Any) -> np.ndarray:
        """Generalized gravity g(q), the torque that holds the robot still.

        Parameters
        ----------
        q : array_like, shape (nq,)

        Returns
        -------
        numpy.ndarray, shape (nv,)
        """
        return dynamics.gravity(self._model, self._data, _check_shape("q", q, self.nq))

    def inverse_dynamics(self, q: Any, v: Any, a: Any) -> np.ndarray:
        """tau = M(q) a + C(q, v) v + g(q) by RNEA.

        Parameters
        ----------
        q : array_like, shape (nq,)
        v : array_like, shape (nv,)
        a : array_like, shape (nv,)

        Returns
        -------
        numpy.ndarray, shape (nv,)
        """
        return dynamics.rnea(
            self._model,
            self._data,
            _check_shape("q", q, self.nq),
            _check_shape("v", v, self.nv),
            _check_shape("a", a, self.nv),
        )

    def forward_dynamics(self, q: Any, v: Any, tau: Any) -> np.ndarray:
        """Joint accelerations a = M(q)^-1 (tau - C(q, v) v - g(q)) by ABA.

        Parameters
        ----------
        q : array_like, shape (nq,)
        v : array_like, shape (nv,)
        tau : array_like, shape (nv,)

        Returns
        -------
        numpy.ndarray, shape (nv,)
        """
        return dynamics.aba(
            self._model,
            self._data,
            _check_shape("q", q, self.nq),
            _check_shape("v", v, self.nv),
            _check_shape("tau", tau, self.nv),
        )

    def integrate(self, q: Any, v: Any, dt: float) -> np.ndarray:
        """Advance a configuration: ``pinocchio.integrate(model, q, v * dt)``.

        Parameters
        ----------
        q : array_like, shape (nq,)
        v : array_like, shape (nv,)
        dt : float

        Returns
        -------
        numpy.ndarray, shape (nq,)
        """
        q = _check_shape("q", q, self.nq)
        v = _check_shape("v", v, self.nv)
        if not math.isfinite(dt):
            raise ShapeError(f"dt is {dt}; expected a finite number")
        return pin.integrate(self._model, q, v * dt)
