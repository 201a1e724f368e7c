r"""Desired paths of a point in a plane: a circle and a line segment, with two derivatives.

A :class:`TaskPath` is a function of time ``t -> (x_d, xdot_d, xddot_d)`` in world
coordinates, lying in a :class:`~scara_pin.model.frames.ContactPlane` (its normal component is
the plane's: a hybrid law controls the force, not the position, along the normal).  The
in-plane axes are the plane's ``tangents`` ``(t1, t2)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from scara_pin.control import LoweredReference
from scara_pin.engines.registry import reference_kernel
from scara_pin.errors import ModelError
from scara_pin.jit import current, inline_jit
from scara_pin.model.frames import ContactPlane

__all__ = ["TaskPath", "circle_kernel", "fixed_kernel", "line_kernel"]


# ------------------------------------------------------------------- the kernels
# Each path's one definition: TaskPath.__call__ evaluates it from Python, the compiled
# loop from numba (a reference kernel: rows x_d, xdot_d, xddot_d of out).
@reference_kernel
@inline_jit
def circle_kernel(t, data, n, out):  # pragma: no cover - compiled
    """``x_d = c + r (cos th t1 + sin th t2)``, ``th = omega t + phase``;
    ``data = c (3), t1 (3), t2 (3), r, omega, phase``."""
    r, w = data[9], data[10]
    th = w * t + data[11]
    c, s = math.cos(th), math.sin(th)
    for i in range(3):
        radial = c * data[3 + i] + s * data[6 + i]
        along = -s * data[3 + i] + c * data[6 + i]
        out[0, i] = data[i] + r * radial
        out[1, i] = (r * w) * along
        out[2, i] = (-r * w * w) * radial


@reference_kernel
@inline_jit
def line_kernel(t, data, n, out):  # pragma: no cover - compiled
    """From ``start`` to ``end`` in ``duration`` by the quintic time law, then held;
    ``data = start (3), end (3), duration``."""
    T = data[6]
    u = min(max(t / T, 0.0), 1.0)
    s = u**3 * (10.0 - 15.0 * u + 6.0 * u * u)
    inside = 0.0 < u < 1.0
    ds = 30.0 * u * u * (1.0 - u) ** 2 / T if inside else 0.0
    dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (T * T) if inside else 0.0
    for i in range(3):
        d = data[3 + i] - data[i]
        out[0, i] = data[i] + s * d
        out[1, i] = ds * d
        out[2, i] = dds * d


@reference_kernel
@inline_jit
def fixed_kernel(t, data, n, out):  # pragma: no cover - compiled
    """A point held still: ``data = point (3)``."""
    for i in range(3):
        out[0, i] = data[i]
        out[1, i] = 0.0
        out[2, i] = 0.0


def _finite(value: Any, name: str, *, positive: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ModelError(f"path {name}: expected a number, got {value!r}") from None
    if not math.isfinite(x) or (positive and x <= 0.0):
        raise ModelError(f"path {name}: expected a finite number{' > 0' if positive else ''}, "
                         f"got {value!r}")
    return x


def _point(value: Any, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ModelError(f"path {name}: expected 3 finite numbers, got {value!r}")
    return arr


class TaskPath:
    """A desired point path in a plane: ``x_d(t)`` with its first two derivatives.

    Use the constructors :meth:`circle`, :meth:`line` and :meth:`fixed`.

    Parameters
    ----------
    plane : ContactPlane
        The plane the path lies in.
    kind : str
        ``"circle"``, ``"line"`` or ``"fixed"``.
    params : dict
        The constructor's parameters (``center``/``radius``/``omega``/``phase``,
        ``start``/``end``/``duration``, ``point``).

    Attributes
    ----------
    plane : ContactPlane
    description : dict
        JSON-serialisable description (for results).
    """

    def __init__(self, plane: ContactPlane, kind: str, params: dict[str, Any]) -> None:
        if not isinstance(plane, ContactPlane):
            raise ModelError(f"path plane: expected a scara_pin.model.frames.ContactPlane, got "
                             f"{plane!r}")
        self.plane = plane
        self.kind = kind
        self._p = params
        self.description = {"type": kind, **{k: (v.tolist() if isinstance(v, np.ndarray)
                                                else v) for k, v in params.items()}}
        if kind == "circle":
            t1, t2 = plane.tangents
            data = np.concatenate([params["center"], t1, t2, [params["radius"],
                                                              params["omega"],
                                                              params["phase"]]])
            kernel = circle_kernel
        elif kind == "line":
            data = np.concatenate([params["start"], params["end"], [params["duration"]]])
            kernel = line_kernel
        elif kind == "fixed":
            data = np.asarray(params["point"], dtype=float)
            kernel = fixed_kernel
        else:
            raise ModelError(f"path kind {kind!r}; expected 'circle', 'line' or 'fixed'")
        data = np.ascontiguousarray(data, dtype=float)
        data.flags.writeable = False
        self._lowered = LoweredReference(kernel, data, 3)

    @staticmethod
    def _on_plane(plane: ContactPlane, x: np.ndarray) -> np.ndarray:
        return x - float(plane.normal @ (x - plane.point)) * plane.normal

    @classmethod
    def circle(cls, plane: ContactPlane, center: Sequence[float], radius: float,
               omega: float, phase: float = 0.0) -> TaskPath:
        r"""``x_d = c + r (cos(omega t + phase) t1 + sin(omega t + phase) t2)``.

        Parameters
        ----------
        plane : ContactPlane
        center : array_like, shape (3,)
            The centre, projected on the plane [m].
        radius : float
            [m], > 0.
        omega : float
            Angular rate [rad/s] (negative: clockwise about the normal).
        phase : float, optional
            [rad]; at ``t = 0`` the point is at ``c + r (cos(phase) t1 + sin(phase) t2)``.

        Returns
        -------
        TaskPath
        """
        c = cls._on_plane(plane, _point(center, "center"))
        return cls(plane, "circle", {"center": c, "radius": _finite(radius, "radius",
                                                                     positive=True),
                                     "omega": _finite(omega, "omega"),
                                     "phase": _finite(phase, "phase")})

    @classmethod
    def line(cls, plane: ContactPlane, start: Sequence[float], end: Sequence[float],
             duration: float) -> TaskPath:
        r"""From ``start`` to ``end`` in ``duration``, then held at ``end``.

        The time law is the quintic ``s(u) = 10 u^3 - 15 u^4 + 6 u^5`` of ``u = t/duration``:
        zero velocity and acceleration at both ends.

        Parameters
        ----------
        plane : ContactPlane
        start, end : array_like, shape (3,)
            End points, projected on the plane [m].
        duration : float
            [s], > 0.

        Returns
        -------
        TaskPath
        """
        a = cls._on_plane(plane, _point(start, "start"))
        b = cls._on_plane(plane, _point(end, "end"))
        return cls(plane, "line", {"start": a, "end": b,
                                   "duration": _finite(duration, "duration", positive=True)})

    @classmethod
    def fixed(cls, plane: ContactPlane, point: Sequence[float]) -> TaskPath:
        """A point held still (projected on the plane).

        Parameters
        ----------
        plane : ContactPlane
        point : array_like, shape (3,)

        Returns
        -------
        TaskPath
        """
        return cls(plane, "fixed", {"point": cls._on_plane(plane, _point(point, "point"))})

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired position, velocity and acceleration at ``t`` (world, shape (3,) each).

        Parameters
        ----------
        t : float

        Returns
        -------
        tuple of numpy.ndarray
        """
        out = np.empty((3, 3))
        current(self._lowered.kernel)(float(t), self._lowered.data, 3, out)
        return out[0], out[1], out[2]

    def lower(self) -> LoweredReference:
        """The path as its kernel and numbers.

        Returns
        -------
        LoweredReference
        """
        return self._lowered
