"""Desired joint trajectories: position, velocity and acceleration as functions of time."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from scara_pin.compiled import jit
from scara_pin.engine import lowered_trajectory

__all__ = ["Trajectory"]

Vec = Callable[[float], np.ndarray]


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
        aw, aw2 = a * w, -a * w * w
        n = a.shape[0]

        def evaluate(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            out = np.empty((3, n))
            _sinusoids_kernel(a, w, p, o, float(t), out)  # one compiled call, not six ufuncs
            return out[0], out[1], out[2]

        return cls(
            lambda t: a * np.sin(w * t + p) + o,
            lambda t: aw * np.cos(w * t + p),
            lambda t: aw2 * np.sin(w * t + p),
            evaluate=evaluate,
            description={"type": "sinusoids", "amplitude": a.tolist(), "omega": w.tolist(),
                         "phase": p.tolist(), "offset": o.tolist()},
        )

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
        z = np.zeros_like(q)
        return cls(lambda t: q, lambda t: z, lambda t: z, evaluate=lambda t: (q, z, z),
                   description={"type": "constant", "values": q.tolist()})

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
        d1, d2 = spline.derivative(1), spline.derivative(2)
        t0, t1 = float(tt[0]), float(tt[-1])
        n = pp.shape[1]
        zero = np.zeros(n)

        def clip(t: float) -> float:
            return min(max(t, t0), t1)

        def pos(t: float) -> np.ndarray:
            return spline(clip(t))

        def vel(t: float) -> np.ndarray:
            return d1(t) if t0 <= t <= t1 else zero

        def acc(t: float) -> np.ndarray:
            return d2(t) if t0 <= t <= t1 else zero

        traj = cls(pos, vel, acc, description={"type": "waypoints", "times": tt.tolist(),
                                               "positions": pp.tolist()})
        traj.spline = spline
        return traj

    def lower(self) -> Any:
        """The trajectory as arrays for the compiled engine, or why it cannot be.

        Returns
        -------
        scara_pin.engine.LoweredTrajectory or str
        """
        return lowered_trajectory(self.description.get("type", "custom"), self.size,
                                  self.description, self.spline)


@jit
def _sinusoids_kernel(a, w, p, o, t, out):  # pragma: no cover - compiled
    for i in range(a.shape[0]):
        arg = w[i] * t + p[i]
        sn = math.sin(arg)
        out[0, i] = a[i] * sn + o[i]
        out[1, i] = a[i] * w[i] * math.cos(arg)
        out[2, i] = -a[i] * w[i] * w[i] * sn
