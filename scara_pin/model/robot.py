"""Robot model: a URDF loaded by Pinocchio, with parameter overrides applied through yourdfpy.

The URDF files are found by :mod:`scara_pin.model.robots`; the overrides and the URDF checks are
:mod:`scara_pin.model.urdf_overrides`.  :class:`RobotModel` wraps one immutable
``pinocchio.Model`` and its own ``pinocchio.Data`` workspace (Pinocchio's Model/Data
split).  Vectors follow the model's joint order (:attr:`RobotModel.joint_names`).  The
dynamics methods check shapes and call :mod:`scara_pin.model.dynamics`, the unchecked functions
that hot loops call directly, each consumer with its own workspace
(:meth:`RobotModel.create_data`).

Joints have one degree of freedom each: revolute, prismatic or continuous (a revolute
joint without limits).  Pinocchio stores a continuous joint's angle as its cosine and sine,
so the configuration ``q`` (size nq) is longer than the velocity (size nv) when the robot
has one; :meth:`RobotModel.joint_positions` and :meth:`RobotModel.configuration` convert
between ``q`` and the joint positions (one per joint, in the velocity order), and
:mod:`scara_pin.model.configuration` holds the layout and their unchecked forms for hot
loops (:func:`positions_from_configuration`, :func:`configuration_from_positions`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import pinocchio as pin

from scara_pin.errors import ModelError, ShapeError, URDFError
from scara_pin.model import dynamics
from scara_pin.model.configuration import (
    JOINT_KINDS,
    configuration_from_positions,
    configuration_layout,
    joint_kind,
    positions_from_configuration,
    wrap_to_pi,
)
from scara_pin.model.robots import example_robot_data_dir, example_robot_urdf_path, scara_urdf_path
from scara_pin.model.urdf_checks import check_moved_inertia, check_urdf_tree
from scara_pin.model.urdf_overrides import read_urdf, urdf_with_overrides

__all__ = [
    "JOINT_KINDS",
    "STANDARD_GRAVITY",
    "RobotModel",
    "configuration_from_positions",
    "configuration_layout",
    "positions_from_configuration",
    "wrap_to_pi",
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
    mimic : {"refuse", "independent"}, optional
        A URDF ``<mimic>`` joint is refused (default), or, with ``"independent"``, made an
        independent degree of freedom as any other joint (what a caller that drives or
        holds it itself, like the Panda examples' finger joints, asks for explicitly).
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
        mimic: str = "refuse",
    ) -> None:
        g = float(gravity)
        if not math.isfinite(g):
            raise ModelError(f"gravity {gravity!r} is invalid; expected a finite number")
        check_urdf_tree(urdf_xml, mimic=mimic)  # a missing link, a mimic, a bad limit or axis
        try:
            model = pin.buildModelFromXML(urdf_xml)
        except Exception as exc:
            raise URDFError(f"Pinocchio could not build a model from the URDF: {exc}") from None
        check_moved_inertia(model, f"URDF of '{name or model.name or 'robot'}'")
        names = list(model.names)[1:]
        kinds = {n: joint_kind(n, model.joints[i + 1]) for i, n in enumerate(names)}
        if model.nv == 0:
            raise URDFError("the URDF has no movable joint; expected at least one")
        model.gravity.linear = np.array([0.0, 0.0, -g])
        self._model = model
        self._pin_data: pin.Data | None = None  # made when first used (:attr:`_data`)
        self._urdf_xml: str | None = urdf_xml
        self._urdf_text: Any = None  # makes _urdf_xml on demand (a variant's)
        self._source: tuple[bytes, str] | None = None  # the URDF as read, by from_urdf
        self._gravity = g
        self.name = name or model.name or "robot"
        self.package_dirs = tuple(str(p) for p in package_dirs)
        self.base_dir = None if base_dir is None else str(base_dir)
        self.overrides = dict(overrides or {})
        self.mimic = mimic
        self._joint_names = tuple(names)
        self._index = {n: int(model.joints[i + 1].idx_v) for i, n in enumerate(names)}
        self._nv_of = {n: int(model.joints[i + 1].nv) for i, n in enumerate(names)}
        self._kinds = kinds
        first, continuous, nq = configuration_layout(kinds.values())
        idx_q = [int(model.joints[i + 1].idx_q) for i in range(len(names))]
        if nq != model.nq or first.tolist() != idx_q:  # Pinocchio stacks joints in order
            raise ModelError(
                f"{self.name}: configuration layout {idx_q} (nq={model.nq}) differs from the "
                f"joint order {first.tolist()} (nq={nq}); expected joints stacked in order"
            )
        self._first_q = first
        self._continuous = continuous
        self._has_continuous = bool(continuous.any())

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
        mimic: str = "refuse",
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
        mimic : {"refuse", "independent"}, optional
            A ``<mimic>`` joint is refused (default: it would silently become an
            independent degree of freedom), or made independent when asked for.

        Returns
        -------
        RobotModel

        Raises
        ------
        URDFError
            Missing file, malformed XML, a URDF that Pinocchio rejects, a joint naming a
            link that does not exist, several root links, a ``<mimic>`` joint (unless
            ``mimic="independent"``), a limit with ``lower > upper``.
        OverrideError
            An override naming an unknown link, joint or field, or with a bad value.
        ModelError
            A negative or non-finite mass, an inertia that is not physically valid, a
            zero joint axis, or a joint that moves no mass (named).
        """
        xml, path = read_urdf(path_or_xml)
        source = f"'{path}'" if path is not None else "text"
        overrides = dict(overrides or {})
        check_urdf_tree(xml, source, mimic=mimic)  # as written (yourdfpy drops <mimic>)
        text = urdf_with_overrides(xml, overrides, source=source)
        model = cls(
            text,
            name=name,
            gravity=gravity,
            package_dirs=package_dirs,
            base_dir=None if path is None else path.resolve().parent,
            overrides=overrides,
            mimic=mimic,
        )
        model._source = (xml, source)  # for variants (scara_pin.model.inertial_update)
        return model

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
        mimic: str = "refuse",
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
        mimic : {"refuse", "independent"}, optional
            As in :meth:`from_urdf`: the Panda's second finger mimics the first, so
            ``from_example_robot_data("panda", mimic="independent")`` loads it with two
            independent finger joints (which a controller then drives or holds).

        Returns
        -------
        RobotModel
        """
        share = example_robot_data_dir()
        path = example_robot_urdf_path(name)
        return cls.from_urdf(
            path, overrides, gravity=gravity, package_dirs=(share,), name=name, mimic=mimic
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
    def _data(self) -> pin.Data:
        # made when first asked for: a sweep's link-mass variant never is (its plant,
        # laws and metrics have their own, :meth:`create_data`)
        data = self._pin_data
        if data is None:
            data = self._pin_data = self._model.createData()
        return data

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
    def joint_kinds(self) -> dict[str, str]:
        """Joint name -> ``"revolute"``, ``"prismatic"`` or ``"continuous"``, in joint order."""
        return dict(self._kinds)

    @property
    def has_continuous(self) -> bool:
        """True when a joint is continuous: then nq > nv and ``q`` is not the joint positions."""
        return self._has_continuous

    @property
    def configuration_indices(self) -> np.ndarray:
        """Index in the configuration of each joint's first entry (shape (nv,), a copy)."""
        return self._first_q.copy()

    @property
    def continuous_joints(self) -> np.ndarray:
        """Which joints are continuous (boolean, shape (nv,), a copy)."""
        return self._continuous.copy()

    @property
    def gravity_magnitude(self) -> float:
        """Magnitude of gravity along -z [m/s^2]."""
        return self._gravity

    @property
    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper configuration limits (each of shape (nq,); Pinocchio's +-1.01 on
        the cosine and sine of a continuous joint)."""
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
        nv = self.nv
        if values is None:
            return np.zeros(nv)
        # as Python floats, one array at the end: a handful of numbers, often (a sweep
        # builds a plant for each sample)
        if isinstance(values, Mapping):
            out = [0.0] * nv
            for name, val in values.items():
                out[self.joint_index(name)] = float(val)
        else:
            arr = np.asarray(values, dtype=float)
            if arr.ndim == 0:
                out = [float(arr)] * nv
            elif arr.shape == (nv,):
                out = arr.tolist()
            else:
                raise ModelError(
                    f"{what}: expected a number, {nv} values (one per joint "
                    f"{list(self._joint_names)}) or a {{joint: value}} mapping; got shape "
                    f"{arr.shape}"
                )
        if not all(map(math.isfinite, out)) or (nonnegative and min(out) < 0.0):
            bound = ">= 0" if nonnegative else ""
            raise ModelError(f"{what}: expected finite values {bound}, got {out}")
        return np.array(out)

    def joint_positions(self, q: Any) -> np.ndarray:
        """The position of each joint (shape (nv,)) from a configuration (shape (nq,)).

        Revolute and prismatic joints: their entry of ``q``; continuous joints: the angle
        ``atan2(sin, cos)`` in (-pi, pi].

        Parameters
        ----------
        q : array_like, shape (nq,)

        Returns
        -------
        numpy.ndarray, shape (nv,)
            A new array (``q``'s values when the robot has no continuous joint).
        """
        q = _check_shape("q", q, self.nq)
        return positions_from_configuration(q, self._first_q, self._continuous)

    def configuration(self, positions: Any) -> np.ndarray:
        """The configuration (shape (nq,)) that puts each joint at a position (shape (nv,)).

        Continuous joints get the cosine and sine of their angle; the inverse of
        :meth:`joint_positions` (up to whole turns of the continuous joints).

        Parameters
        ----------
        positions : array_like, shape (nv,)
            One position per joint, in the order of :attr:`joint_names` [rad or m].

        Returns
        -------
        numpy.ndarray, shape (nq,)
            A new array (the positions' values when the robot has no continuous joint).
        """
        positions = _check_shape("positions", positions, self.nv)
        return configuration_from_positions(positions, self._first_q, self._continuous,
                                            self.nq)

    def neutral(self) -> np.ndarray:
        """The neutral configuration (zeros for revolute and prismatic joints, angle 0 for
        continuous ones: cosine 1, sine 0).

        Returns
        -------
        numpy.ndarray, shape (nq,)
        """
        return np.array(pin.neutral(self._model))

    def to_urdf(self) -> str:
        """The URDF text actually used, overrides applied.

        Returns
        -------
        str
        """
        if self._urdf_xml is None:
            self._urdf_xml = self._urdf_text()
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
            self.to_urdf().encode(),
            overrides,
            gravity=self._gravity,
            package_dirs=self.package_dirs,
            name=self.name,
            mimic=self.mimic,
        )
        new.base_dir = self.base_dir
        new.overrides = {**self.overrides, **dict(overrides)}
        return new

    def __repr__(self) -> str:
        return f"RobotModel({self.name!r}, joints={list(self._joint_names)})"

    # ------------------------------------------------------------------ dynamics
    def create_data(self) -> pin.Data:
        """A fresh ``pinocchio.Data`` workspace of this model, for one consumer.

        Give each consumer that calls :mod:`scara_pin.model.dynamics` in its loop (a plant, a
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
