"""The ``<link>.inertial`` override: a link's mass and inertia scaled together.

``{"*.mass": "*1.3"}`` makes every link 30 % heavier but leaves its inertia tensor as
the URDF gives it (a heavier link with the same rotational inertia, as if the added mass
sat at its centre of mass).  ``{"*.inertial": "*1.3"}`` scales both, as a link made of a
30 % denser material would be.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from scara_pin.errors import OverrideError

__all__ = ["scale_inertial"]


def scale_inertial(inertial: Any, value: Any, key: str) -> None:
    """Scale a yourdfpy ``Inertial``'s mass and inertia by the factor ``value``.

    Parameters
    ----------
    inertial : yourdfpy.Inertial
        Changed in place.
    value : str
        A scale, ``"*1.3"``.
    key : str
        The override key, for messages.

    Raises
    ------
    OverrideError
        ``value`` is not a finite scale ``"*k"`` with ``k >= 0``.
    """
    text = value.strip() if isinstance(value, str) else ""
    try:
        factor = float(text[1:]) if text.startswith("*") else None
    except ValueError:
        factor = None
    if factor is None or not np.isfinite(factor) or factor < 0.0:
        raise OverrideError(
            f"override '{key}': {value!r}; expected a scale '*k' with k >= 0 (mass and "
            "inertia scaled together, e.g. '*1.3')")
    inertial.mass = float(inertial.mass or 0.0) * factor
    inertial.inertia = np.asarray(inertial.inertia, dtype=float) * factor
