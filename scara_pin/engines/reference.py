r"""The reference engine's controller: the laws' kernels called from Python, with
Pinocchio's quantities.

:class:`ReferenceController` runs a :class:`~scara_pin.control.LoweredController` one
sample at a time: Pinocchio's mass matrix (CRBA) and its inverse where a law asks, each
law's reference signal from its Python object (so a trajectory of the user's own
functions runs as written), each frame point's kinematics from Pinocchio, then each
law's kernel (the law's one numeric definition, the one the compiled engine calls) and
one RNEA: ``tau_J = [RNEA(q, v, a)]_J + extra_J`` on the laws' joints, 0 elsewhere.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from scara_pin.control import KERNEL_ERRORS, LoweredController
from scara_pin.engines.layout import (
    FRAME_BIAS,
    FRAME_FIXED,
    FRAME_P,
    FRAME_R,
    flat_layout,
    frame_width,
)
from scara_pin.errors import ScaraPinError, SolverError
from scara_pin.jit import current
from scara_pin.model import dynamics
from scara_pin.model.frames import point_acceleration_bias, point_kinematics

__all__ = ["ReferenceController", "kernel_error", "log_offsets", "state_offsets"]


def state_offsets(law: Any) -> np.ndarray:
    """Offsets of a law's declared state entries in its flat state (declared order).

    Parameters
    ----------
    law : Law

    Returns
    -------
    numpy.ndarray of int64
    """
    layout, _ = flat_layout(law.state_shapes, f"{type(law).__name__} state")
    return np.array([off for off, _ in layout.values()], dtype=np.int64)


def log_offsets(lowered: LoweredController) -> tuple[dict[str, tuple[int, tuple]], int,
                                                      list[np.ndarray]]:
    """The controller's flat log row, and each law's channel offsets in it.

    Parameters
    ----------
    lowered : LoweredController

    Returns
    -------
    layout : dict of str to (int, tuple of int)
        ``{channel: (offset, shape)}`` of the row.
    size : int
    offsets : list of numpy.ndarray of int64
        Per law, the offset of each of its declared channels (declared order), where it
        writes.
    """
    layout, size = flat_layout(lowered.log_shapes, "log channel")
    offsets = []
    for law, views in zip(lowered.laws, lowered.log_views, strict=True):
        offsets.append(np.array([layout[name][0] + views[name][0]
                                 for name in law.law.log_shapes], dtype=np.int64))
    return layout, size, offsets


def kernel_error(code: int, law: Any, t: float, q: np.ndarray, period: float = math.nan,
                 t_last: float = math.nan) -> ScaraPinError:
    """The error of a kernel's negative return code.

    Parameters
    ----------
    code : int
    law : Law
    t : float
    q : numpy.ndarray
    period, t_last : float, optional
        The control period and the time of the previous sample (for code -2).

    Returns
    -------
    ScaraPinError
        A :class:`~scara_pin.errors.SolverError` for a failed solve; the law's own error
        (``law.kernel_error``, when it has one) otherwise.
    """
    if code == -2:
        return ScaraPinError(
            f"implicit controller runs at a period of {period!r} s but was called after "
            f"{t - t_last!r} s; call it once per period")
    own = getattr(law, "kernel_error", None)
    if own is not None:
        exc = own(code, t, q)
        if exc is not None:
            return exc
    what = KERNEL_ERRORS.get(int(code), f"error code {code}")
    if code == -1:
        return SolverError(f"{type(law).__name__}: {what} at t={t:.6g} s")
    return ScaraPinError(f"{type(law).__name__}: {what} at t={t:.6g} s")


class ReferenceController:
    """A lowered controller run from Python around Pinocchio (the reference engine).

    Parameters
    ----------
    lowered : LoweredController
    period : float
        The control period ``T``.
    states : sequence of numpy.ndarray
        Each law's flat state (the :class:`~scara_pin.control.LawState`'s ``flat``);
        the kernels update them in place.
    log : mapping of str to numpy.ndarray, optional
        Rows to copy the sample's log into (the protocol's log rows).
    """

    def __init__(self, lowered: LoweredController, period: float,
                 states: Sequence[np.ndarray], log: Mapping[str, np.ndarray] | None = None
                 ) -> None:
        model = lowered.model
        self.model = model
        self.pin_model = model.pin_model
        self.data = model.create_data()
        nv = model.nv
        self.nv = nv
        self.T = float(period)
        laws = lowered.laws
        self.need_M = any(lw.needs_mass or lw.needs_inverse for lw in laws)
        self.need_Minv = any(lw.needs_inverse for lw in laws)
        layout, size, offsets = log_offsets(lowered)
        self.log_flat = np.full(size, np.nan)
        self.log_rows = [] if log is None else [
            (log[name], self.log_flat[off:off + int(np.prod(shape, dtype=np.int64))]
             .reshape(shape)) for name, (off, shape) in layout.items()]
        width = max([3, *(lw.compiled_reference.size for lw in laws if
                          not isinstance(lw.compiled_reference, str | None))])
        self.items = []
        for lw, st, lo in zip(laws, states, offsets, strict=True):
            ref = np.zeros((3, max(width, nv)))
            frame = np.zeros(frame_width(nv))
            self.items.append((lw, current(lw.kernel), lw.params, lw.iparams, st,
                               state_offsets(lw.law), lo, ref, frame))
        mask = np.zeros(nv, dtype=bool)
        for lw in laws:
            mask[lw.joints] = True
        self.mask = mask
        self.zero = np.zeros((nv, nv))
        self.work = np.zeros((8 + 2 * nv, nv))
        self.a = np.zeros(nv)
        self.extra = np.zeros(nv)
        self.t_last = math.nan

    def _frame(self, q: np.ndarray, v: np.ndarray, fid: int, offset: np.ndarray,
               out: np.ndarray) -> None:
        pm, data, nv = self.pin_model, self.data, self.nv
        p, Jp, Jw = point_kinematics(pm, data, q, fid, offset)
        out[FRAME_P:FRAME_P + 3] = p
        out[FRAME_R:FRAME_R + 9] = data.oMf[fid].rotation.ravel()
        out[FRAME_FIXED:FRAME_FIXED + 3 * nv] = Jp.ravel()
        out[FRAME_FIXED + 3 * nv:FRAME_FIXED + 6 * nv] = Jw.ravel()
        lin, ang = point_acceleration_bias(pm, data, q, v, fid, offset)
        out[FRAME_BIAS:FRAME_BIAS + 3] = lin
        out[FRAME_BIAS + 3:FRAME_BIAS + 6] = ang

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """One control sample.

        Parameters
        ----------
        t : float
        q, v : numpy.ndarray

        Returns
        -------
        numpy.ndarray, shape (nv,)
        """
        pm, data = self.pin_model, self.data
        M = dynamics.mass_matrix(pm, data, q) if self.need_M else self.zero
        Minv = dynamics.minverse(pm, data, q) if self.need_Minv else self.zero
        a, extra = self.a, self.extra
        a[:] = 0.0
        extra[:] = 0.0
        t = float(t)
        for lw, kernel, p, ip, st, so, lo, ref, frame in self.items:
            if lw.reference is not None:
                qd, vd, ad = lw.reference(t)
                n = len(qd)
                ref[0, :n] = qd
                ref[1, :n] = vd
                ref[2, :n] = ad
            if lw.frame is not None:
                self._frame(q, v, lw.frame[0], lw.frame[1], frame)
            code = kernel(t, self.T, q, v, M, Minv, ref, frame, p, ip, st, so, self.log_flat,
                          lo, self.work, a, extra)
            if code < 0:
                raise kernel_error(code, lw.law, t, q, self.T, self.t_last)
        self.t_last = t
        for row, flat in self.log_rows:
            row[...] = flat
        rnea = dynamics.rnea(pm, data, q, v, a)
        return np.where(self.mask, rnea + extra, 0.0)
