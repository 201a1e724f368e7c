"""Desired joint trajectories: position, velocity and acceleration as functions of time."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from scara_pin.control import LoweredReference
from scara_pin.engines.registry import reference_kernel
from scara_pin.jit import current, inline_jit

__all__ = ["Trajectory", "constant_kernel", "cubic_spline_kernel", "sinusoids_kernel"]

Vec = Callable[[float], np.ndarray]


# ------------------------------------------------------------------- the kernels
# Each kind's one definition: Trajectory.__call__ evaluates it from Python (the
# reference engine), the compiled loop from numba.
@reference_kernel
@inline_jit
def sinusoids_kernel(t, data, n, out):  # pragma: no cover - compiled
    """``q_d = a sin(w t + phase) + offset``; ``data = a, w, phase, offset`` (``n`` each)."""
    for i in range(n):
        a, w = data[i], data[n + i]
        arg = w * t + data[2 * n + i]
        sn = math.sin(arg)
        out[0, i] = a * sn + data[3 * n + i]
        out[1, i] = a * w * math.cos(arg)
        out[2, i] = -a * w * w * sn


@reference_kernel
@inline_jit
def constant_kernel(t, data, n, out):  # pragma: no cover - compiled
    """A set point: ``q_d = data``, zero velocity and acceleration."""
    for i in range(n):
        out[0, i] = data[i]
        out[1, i] = 0.0
        out[2, i] = 0.0


@reference_kernel
@inline_jit
def cubic_spline_kernel(t, data, n, out):  # pragma: no cover - compiled
    """A cubic spline held outside its breakpoints.

    ``data = [pieces, breakpoints (pieces + 1), c (4, pieces, n) in C order]`` (SciPy's
    ``PPoly`` coefficients, highest power first).
    """
    pieces = int(data[0])
    x0, x1 = data[1], data[1 + pieces]
    inside = x0 <= t <= x1
    tc = min(max(t, x0), x1)
    seg = 0
    while seg < pieces - 1 and data[1 + seg + 1] <= tc:
        seg += 1
    dx = tc - data[1 + seg]
    c0 = 2 + pieces
    for i in range(n):
        k3 = data[c0 + (0 * pieces + seg) * n + i]
        k2 = data[c0 + (1 * pieces + seg) * n + i]
        k1 = data[c0 + (2 * pieces + seg) * n + i]
        k0 = data[c0 + (3 * pieces + seg) * n + i]
        out[0, i] = ((k3 * dx + k2) * dx + k1) * dx + k0
        if inside:
            out[1, i] = (3.0 * k3 * dx + 2.0 * k2) * dx + k1
            out[2, i] = 6.0 * k3 * dx + 2.0 * k2
        else:
            out[1, i] = 0.0
            out[2, i] = 0.0


def _kernel_trajectory(cls: type, kernel: Any, data: np.ndarray, n: int,
                       description: dict[str, Any]) -> Trajectory:
    """A trajectory evaluated by one of the kernels above."""
    data = np.ascontiguousarray(data, dtype=float)
    data.flags.writeable = False

    def evaluate(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        out = np.empty((3, n))
        current(kernel)(float(t), data, n, out)
        return out[0], out[1], out[2]

    traj = cls(lambda t: evaluate(t)[0], lambda t: evaluate(t)[1],
               lambda t: evaluate(t)[2], evaluate=evaluate, description=description)
    traj._lowered = LoweredReference(kernel, data, n)
    return traj


class Trajectory:
    """A desired trajectory ``q_d(t)`` with its first two derivatives.

    Parameters
    ----------
    position, velocity, acceleration : callable
        Functions of time returning arrays of one shape ``(n,)``.
    evaluate : callable, optional
        A function returning ``(q_d, qdot_d, qddot_d)`` at once (faster when the three
        share work); by default the three callables are called.
    description : dict, optional
        JSON-serialisable description for results.

    Notes
    -----
    Use the constructors :meth:`sinusoids`, :meth:`constant` and :meth:`waypoints` for
    the usual cases.
    """

    spline: Any = None  # the cubic spline of a waypoint trajectory
    _lowered: LoweredReference | None = None  # set by the constructors, never by a label

    def __init__(
        self,
        position: Vec,
        velocity: Vec,
        acceleration: Vec,
        *,
        evaluate: Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None,
        description: dict[str, Any] | None = None,
    ) -> None:
        for name, fn in (("position", position), ("velocity", velocity),
                         ("acceleration", acceleration)):
            if not callable(fn):
                raise TypeError(f"Trajectory {name} must be a callable of t, got {fn!r}")
        self.position, self.velocity, self.acceleration = position, velocity, acceleration
        self._evaluate = evaluate
        q0 = np.asarray(position(0.0), dtype=float)
        if q0.ndim != 1:
            raise ValueError(f"Trajectory position(t) must return a 1-D array, got {q0.shape}")
        self.size = int(q0.shape[0])
        self.description = description or {"type": "custom"}

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired position, velocity and acceleration at ``t``.

        Parameters
        ----------
        t : float

        Returns
        -------
        tuple of numpy.ndarray
        """
        if self._evaluate is not None:
            return self._evaluate(t)
        return self.position(t), self.velocity(t), self.acceleration(t)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def sinusoids(
        cls,
        amplitude: Sequence[float] | np.ndarray,
        omega: float | Sequence[float] = 1.0,
        phase: float | Sequence[float] = 0.0,
        offset: float | Sequence[float] = 0.0,
    ) -> Trajectory:
        """``q_d,i(t) = a_i sin(omega_i t + phase_i) + offset_i``.

        The paper's ``0.2 cos t`` is amplitude 0.2, phase pi/2.

        Parameters
        ----------
        amplitude : sequence of float
        omega, phase, offset : float or sequence of float
            Broadcast against ``amplitude``.

        Returns
        -------
        Trajectory
        """
        a = np.atleast_1d(np.asarray(amplitude, dtype=float))
        w = np.broadcast_to(np.asarray(omega, dtype=float), a.shape).copy()
        p = np.broadcast_to(np.asarray(phase, dtype=float), a.shape).copy()
        o = np.broadcast_to(np.asarray(offset, dtype=float), a.shape).copy()
        return _kernel_trajectory(
            cls, sinusoids_kernel, np.concatenate([a, w, p, o]), a.shape[0],
            {"type": "sinusoids", "amplitude": a.tolist(), "omega": w.tolist(),
             "phase": p.tolist(), "offset": o.tolist()})

    @classmethod
    def constant(cls, values: Sequence[float] | np.ndarray) -> Trajectory:
        """A set point: ``q_d = values``, zero velocity and acceleration.

        Parameters
        ----------
        values : sequence of float

        Returns
        -------
        Trajectory
        """
        q = np.atleast_1d(np.asarray(values, dtype=float)).copy()
        return _kernel_trajectory(cls, constant_kernel, q, q.shape[0],
                                  {"type": "constant", "values": q.tolist()})

    @classmethod
    def waypoints(
        cls,
        times: Sequence[float] | np.ndarray,
        positions: Sequence[Sequence[float]] | np.ndarray,
        *,
        bc_type: str = "clamped",
    ) -> Trajectory:
        """A smooth (C2) cubic spline through sampled waypoints.

        Parameters
        ----------
        times : sequence of float, shape (m,)
            Strictly increasing times.
        positions : array_like, shape (m, n)
            Waypoints.
        bc_type : str, optional
            SciPy ``CubicSpline`` boundary condition; ``"clamped"`` (default) starts and
            ends at rest.  Before the first and after the last time the trajectory holds.

        Returns
        -------
        Trajectory
        """
        from scipy.interpolate import CubicSpline

        tt = np.asarray(times, dtype=float)
        pp = np.asarray(positions, dtype=float)
        if pp.ndim == 1:
            pp = pp[:, None]
        if tt.ndim != 1 or tt.shape[0] < 2 or pp.shape[0] != tt.shape[0]:
            raise ValueError(
                f"waypoints: expected m >= 2 times and positions of shape (m, n); got times "
                f"{tt.shape} and positions {pp.shape}"
            )
        if np.any(np.diff(tt) <= 0):
            raise ValueError("waypoints: times must be strictly increasing")
        spline = CubicSpline(tt, pp, bc_type=bc_type)
        c = np.asarray(spline.c, dtype=float)  # (4, pieces, n)
        x = np.asarray(spline.x, dtype=float)
        traj = _kernel_trajectory(
            cls, cubic_spline_kernel, np.concatenate([[x.shape[0] - 1.0], x, c.ravel()]),
            pp.shape[1], {"type": "waypoints", "times": tt.tolist(),
                          "positions": pp.tolist()})
        traj.spline = spline
        return traj

    def lower(self) -> LoweredReference | str:
        """The trajectory as its kernel and numbers, or why it has none.

        Only the constructors :meth:`sinusoids`, :meth:`constant` and :meth:`waypoints`
        give a kernel; a trajectory built from functions of yours runs as written on the
        reference engine (its ``description`` is a label, never what is run).

        Returns
        -------
        LoweredReference or str
        """
        if self._lowered is None:
            return "a trajectory built from Python functions"
        return self._lowered
