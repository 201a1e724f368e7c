"""Disturbance signals of time, the building blocks of a plant's w(t), and their kernel.

Each signal kind has one numeric definition, :func:`signal_value`: the signal's
``__call__`` (the reference plant) and the compiled loop both evaluate it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from scara_pin.errors import ModelError
from scara_pin.jit import current, inline_jit

__all__ = [
    "SIGNAL_CONSTANT",
    "SIGNAL_NOISE",
    "SIGNAL_SINUSOID",
    "BoundedNoise",
    "Constant",
    "Signal",
    "Sinusoid",
    "signal_value",
]

#: Kinds of :func:`signal_value`.
SIGNAL_SINUSOID, SIGNAL_CONSTANT, SIGNAL_NOISE = 0, 1, 2



@inline_jit
def signal_value(kind, pool, off, t):  # pragma: no cover - compiled
    """A disturbance signal's value at ``t``; its numbers at ``pool[off:]``.

    Sinusoid: ``amplitude, omega, phase, offset``; constant: ``value``; noise:
    ``period, count, knots...`` (linear between knots, the last held past them).
    """
    if kind == SIGNAL_SINUSOID:
        return pool[off] * math.sin(pool[off + 1] * t + pool[off + 2]) + pool[off + 3]
    if kind == SIGNAL_CONSTANT:
        return pool[off]
    period = pool[off]
    if t < 0.0:
        t = 0.0
    x = t / period
    i = int(x)
    frac = x - i
    k0 = off + 2
    nk = int(pool[off + 1])
    if i + 1 >= nk:  # past the knots drawn: hold the last
        return pool[k0 + nk - 1]
    return (1.0 - frac) * pool[k0 + i] + frac * pool[k0 + i + 1]


# ---------------------------------------------------------------------- disturbances
class Signal:
    """A scalar signal of time, the building block of disturbances.

    Subclasses implement ``__call__(t) -> float`` and :attr:`bound` (sup ``|w|``).
    """

    bound: float = math.inf

    def __call__(self, t: float) -> float:  # pragma: no cover - interface
        raise NotImplementedError

    def lowered(self, t_final: float) -> tuple[int, np.ndarray] | None:
        """The signal as :func:`signal_value`'s kind and numbers, or None (not compiled).

        Parameters
        ----------
        t_final : float
            End of the run (how far a noise's knots must reach).

        Returns
        -------
        tuple of (int, numpy.ndarray) or None
        """
        return None

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description.

        Returns
        -------
        dict
        """
        return {"type": type(self).__name__}


class Sinusoid(Signal):
    """``amplitude sin(omega t + phase) + offset``; the paper's ``0.4 cos t`` is phase pi/2.

    Parameters
    ----------
    amplitude : float
    omega : float, optional
        Angular frequency [rad/s] (default 1).
    phase : float, optional
        [rad].
    offset : float, optional
    """

    def __init__(
        self, amplitude: float, omega: float = 1.0, phase: float = 0.0, offset: float = 0.0
    ) -> None:
        self.amplitude, self.omega = float(amplitude), float(omega)
        self.phase, self.offset = float(phase), float(offset)
        self.bound = abs(self.amplitude) + abs(self.offset)
        self._pool = np.array([self.amplitude, self.omega, self.phase, self.offset])

    def __call__(self, t: float) -> float:
        return current(signal_value)(SIGNAL_SINUSOID, self._pool, 0, float(t))

    def lowered(self, t_final: float) -> tuple[int, np.ndarray]:
        """``(SIGNAL_SINUSOID, [amplitude, omega, phase, offset])``.

        Parameters
        ----------
        t_final : float

        Returns
        -------
        tuple of (int, numpy.ndarray)
        """
        return SIGNAL_SINUSOID, self._pool.copy()

    def describe(self) -> dict[str, Any]:
        return {"type": "sinusoid", "amplitude": self.amplitude, "omega": self.omega,
                "phase": self.phase, "offset": self.offset}


class Constant(Signal):
    """A constant value.

    Parameters
    ----------
    value : float
    """

    def __init__(self, value: float) -> None:
        self.value = float(value)
        self.bound = abs(self.value)

    def __call__(self, t: float) -> float:
        return self.value

    def lowered(self, t_final: float) -> tuple[int, np.ndarray]:
        """``(SIGNAL_CONSTANT, [value])``.

        Parameters
        ----------
        t_final : float

        Returns
        -------
        tuple of (int, numpy.ndarray)
        """
        return SIGNAL_CONSTANT, np.array([self.value])

    def describe(self) -> dict[str, Any]:
        return {"type": "constant", "value": self.value}


class BoundedNoise(Signal):
    """A seeded random signal with ``|w| <= bound``: uniform knots, linear in between.

    The knots are ``period`` apart and drawn from ``numpy.random.default_rng(seed)``, so the
    signal is a pure function of ``t`` and the seed (independent of the time step).

    Parameters
    ----------
    bound : float
        Amplitude bound.
    seed : int
        Seed of the knots.
    period : float, optional
        Knot spacing [s] (default 0.05): the signal's correlation time.
    """

    _CHUNK = 4096

    def __init__(self, bound: float, seed: int, period: float = 0.05) -> None:
        if not (bound >= 0.0 and math.isfinite(bound)):
            raise ModelError(f"BoundedNoise bound={bound}; expected a finite value >= 0")
        if not (period > 0.0 and math.isfinite(period)):
            raise ModelError(f"BoundedNoise period={period}; expected > 0")
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ModelError(f"BoundedNoise seed={seed!r}; expected a whole number >= 0")
        self.bound, self.seed, self.period = float(bound), int(seed), float(period)
        self._rng = np.random.default_rng(self.seed)
        self._knots = np.empty(0)
        self._pool = np.array([self.period, 0.0])

    def _ensure(self, n: int) -> None:
        if self._knots.shape[0] > n:
            return
        while self._knots.shape[0] <= n:
            more = self._rng.uniform(-self.bound, self.bound, size=self._CHUNK)
            self._knots = np.concatenate([self._knots, more])
        self._pool = np.concatenate(([self.period, float(self._knots.shape[0])], self._knots))

    def __call__(self, t: float) -> float:
        self._ensure(int(max(t, 0.0) / self.period) + 1)
        return current(signal_value)(SIGNAL_NOISE, self._pool, 0, float(t))

    def lowered(self, t_final: float) -> tuple[int, np.ndarray]:
        """``(SIGNAL_NOISE, [period, count, knots...])`` with knots past ``t_final``.

        Parameters
        ----------
        t_final : float

        Returns
        -------
        tuple of (int, numpy.ndarray)
        """
        knots = self.knots(int(max(t_final, 0.0) / self.period) + 2)
        return SIGNAL_NOISE, np.concatenate(([self.period, float(knots.shape[0])], knots))

    def knots(self, count: int) -> np.ndarray:
        """The first ``count`` knots of the signal (drawn as :meth:`__call__` draws them).

        Parameters
        ----------
        count : int

        Returns
        -------
        numpy.ndarray, shape (count,)
            A copy.
        """
        self._ensure(int(count))
        return self._knots[:int(count)].copy()

    def describe(self) -> dict[str, Any]:
        return {"type": "noise", "bound": self.bound, "seed": self.seed, "period": self.period}
