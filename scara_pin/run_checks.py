"""Checks of :func:`scara_pin.simulate`'s arguments that name the argument at fault.

Run before any work: the initial state as numbers of the right shape
(:func:`initial_vectors`), a law's declared state and log shapes
(:func:`check_declarations`), and a law built on the plant's robot
(:func:`check_law_model`): a law built on another robot's model would otherwise fail
inside Pinocchio's C++ with a message about array sizes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from scara_pin.control import Law
from scara_pin.errors import ModelError, ShapeError

__all__ = ["check_declarations", "check_law_model", "initial_vectors"]


def _vector(name: str, x: Any, size: int) -> np.ndarray:
    try:
        raw = np.asarray(x)
        if raw.dtype.kind not in "biuf":  # strings, None, objects: not numbers
            raise TypeError
        arr = np.array(raw, dtype=float)
    except (TypeError, ValueError):
        raise ShapeError(f"{name} must be {size} numbers, got {x!r}") from None
    if arr.shape != (size,):
        raise ShapeError(f"{name} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise ShapeError(f"{name}[{bad}] is {arr[bad]}; expected finite values")
    return arr


def initial_vectors(q0: Any, v0: Any, nq: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """``q0`` and ``v0`` as float vectors of shape (nq,) and (nv,).

    Parameters
    ----------
    q0, v0 : array_like
        The initial configuration and velocity as given.
    nq, nv : int
        Their sizes.

    Returns
    -------
    q, v : numpy.ndarray
        New arrays.

    Raises
    ------
    ShapeError
        Naming ``q0`` or ``v0``: not numbers (strings, objects), the wrong shape, or
        non-finite entries.
    """
    return _vector("q0", q0, nq), _vector("v0", v0, nv)


def _shape_ok(shape: Any) -> bool:
    if isinstance(shape, int | np.integer) and not isinstance(shape, bool):
        shape = (shape,)
    return isinstance(shape, tuple | list) and all(
        isinstance(n, int | np.integer) and not isinstance(n, bool) and n >= 0 for n in shape)


def check_declarations(controller: Any) -> None:
    """Refuse a :class:`~scara_pin.control.Law` whose declared shapes are not shapes.

    Parameters
    ----------
    controller : Law or callable
        Anything else than a Law is left alone.

    Raises
    ------
    ShapeError
        Naming the law, ``state_shapes`` or ``log_shapes``, the entry and its value: each
        must be a tuple of whole numbers >= 0.
    """
    if not isinstance(controller, Law):
        return
    who = type(controller).__name__
    for attr in ("state_shapes", "log_shapes"):
        shapes = getattr(controller, attr)
        if not isinstance(shapes, dict):
            raise ShapeError(f"{who}.{attr} is a {type(shapes).__name__}; expected a dict "
                             "{name: shape}")
        for name, shape in shapes.items():
            if not isinstance(name, str) or not _shape_ok(shape):
                raise ShapeError(f"{who}.{attr}[{name!r}] is {shape!r}; expected a shape: "
                                 "a tuple of whole numbers >= 0, e.g. (nv,)")


def _laws(controller: Any) -> list[Any]:
    out = [controller]
    for part in getattr(controller, "controllers", ()) or ():
        out.extend(_laws(part))
    return out


def check_law_model(controller: Any, plant_model: Any) -> None:
    """Refuse a law built on a robot other than the plant's.

    The law's model may differ from the plant's in its parameters (a nominal model
    against a perturbed plant: model mismatch), not in its joints.

    Parameters
    ----------
    controller : Law or callable
        A law (or a stack of laws) with a ``model`` attribute; others are left alone.
    plant_model : RobotModel
        The plant's model.

    Raises
    ------
    ModelError
        Naming the law, both models and their joints.
    """
    for law in _laws(controller):
        model = getattr(law, "model", None)
        names = getattr(model, "joint_names", None)
        if model is None or names is None or model is plant_model:
            continue
        if (tuple(names) != tuple(plant_model.joint_names) or model.nq != plant_model.nq
                or model.nv != plant_model.nv):
            raise ModelError(
                f"{type(law).__name__} was built on the model '{model.name}' (joints "
                f"{list(names)}), but the plant's model is '{plant_model.name}' (joints "
                f"{list(plant_model.joint_names)}); expected a law built on a model of the "
                "plant's robot (its parameters may differ, not its joints)")
