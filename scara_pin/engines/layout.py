r"""Flat layouts: how a law's declared state and logs, and a frame point's kinematics, lie
in the plain arrays its kernel reads.

A law declares its memory as ``state_shapes`` and its log channels as ``log_shapes``
(:mod:`scara_pin.control`); :func:`flat_layout` lays them one after the other in the
declared order, each entry in C order, and gives its kernel the offset of each
(``so``/``lo``).  The reference engine's :class:`~scara_pin.control.LawState` entries are
views of the same flat array, so ``state["s_prev"]`` and ``st[so[1]:so[1] + n]`` are one
memory.

A frame point's kinematics, as a kernel's ``frame`` argument, is one flat array of
``FRAME_FIXED + 6 nv`` numbers: the point's world position ``p`` (3, at
:data:`FRAME_P`), the frame's rotation ``R`` (9, row-major, at :data:`FRAME_R`), the
point's ``J̇_p v`` (3, at :data:`FRAME_BIAS`) and the frame's ``J̇_ω v`` (3, after it),
then the world-aligned linear Jacobian ``J_p`` (3 x nv, row-major, at
:data:`FRAME_FIXED`) and the angular one ``J_ω`` (3 x nv, after it).  A kernel reads
them as contiguous views, ``frame[FRAME_R:FRAME_R + 9].reshape((3, 3))``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Mapping

from scara_pin.errors import ModelError

__all__ = ["FRAME_BIAS", "FRAME_FIXED", "FRAME_P", "FRAME_R", "flat_layout", "frame_width"]

#: Offset of the point's position in a frame array.
FRAME_P = 0
#: Offset of the frame's rotation (row-major).
FRAME_R = 3
#: Offset of ``J̇_p v`` (3), then ``J̇_ω v`` (3).
FRAME_BIAS = 12
#: Numbers before the Jacobians: the linear one starts here, the angular one ``3 nv``
#: later.
FRAME_FIXED = 18


def frame_width(nv: int) -> int:
    """Length of a frame point's kinematics array for ``nv`` joints.

    Parameters
    ----------
    nv : int

    Returns
    -------
    int
    """
    return FRAME_FIXED + 6 * int(nv)


def flat_layout(shapes: Mapping[str, tuple[int, ...]], what: str = "state"
                ) -> tuple[dict[str, tuple[int, tuple[int, ...]]], int]:
    """Offsets of declared arrays laid one after the other (declared order, C order).

    Parameters
    ----------
    shapes : mapping of str to tuple of int
        ``{name: shape}`` (``()`` for a scalar).
    what : str, optional
        What is laid out, for messages.

    Returns
    -------
    layout : dict of str to (int, tuple of int)
        ``{name: (offset, shape)}``.
    size : int
        Total length.

    Raises
    ------
    ModelError
        A shape that is not a tuple of whole numbers >= 0.
    """
    try:  # the same declarations (every run of a law): laid out once
        items = tuple((name, tuple(shape)) for name, shape in shapes.items())
        layout, off = _laid_out(items, what)
    except (TypeError, ModelError):  # refused: said of the shapes as they were given
        layout, off = _lay_out(shapes.items(), what)
    return dict(layout), off


@functools.lru_cache(maxsize=256)
def _laid_out(items: tuple, what: str) -> tuple[dict[str, tuple[int, tuple[int, ...]]], int]:
    return _lay_out(items, what)


def _lay_out(items: Iterable, what: str) -> tuple[dict[str, tuple[int, tuple[int, ...]]], int]:
    layout: dict[str, tuple[int, tuple[int, ...]]] = {}
    off = 0
    for name, shape in items:
        try:
            dims = tuple(int(d) for d in shape)
        except (TypeError, ValueError):
            raise ModelError(f"{what} '{name}': shape {shape!r}; expected a tuple of whole "
                             "numbers") from None
        if any(d < 0 for d in dims) or any(int(d) != d for d in shape):
            raise ModelError(f"{what} '{name}': shape {tuple(shape)!r}; expected whole "
                             "numbers >= 0")
        layout[name] = (off, dims)
        off += math.prod(dims) if dims else 1  # whole numbers: exact
    return layout, off
