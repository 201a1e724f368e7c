"""Warnings about a scenario's initial state, said before the run starts.

Neither is an error (a user may mean it), but each changes what the run shows without
saying so: a contact already pressed at t = 0 (a frame contact whose plane normal points
into the robot puts the tool "inside" the surface, and the first sample sees a large
force), and an initial position outside a joint's limits.
"""

from __future__ import annotations

import numpy as np

from scara_pin.plant import FrameContact, Plant

__all__ = ["start_warnings"]


def start_warnings(plant: Plant, q0: np.ndarray, v0: np.ndarray) -> list[str]:
    """What is odd about the initial state ``(q0, v0)`` of a plant.

    Parameters
    ----------
    plant : Plant
        The plant (its model's limits, its contacts).
    q0, v0 : numpy.ndarray
        Initial configuration and velocity.

    Returns
    -------
    list of str
        One line per finding: each contact in contact at t = 0 (its force, and for a
        frame contact that its normal may point into the robot); each joint whose
        initial position is outside its limits.
    """
    out: list[str] = []
    model = plant.model
    if plant.n_contacts:
        forces = np.asarray(plant.contact_force(q0, v0), dtype=float)
        for i, (contact, f) in enumerate(zip(plant.contacts, forces, strict=True)):
            if not f > 0.0:
                continue
            if isinstance(contact, FrameContact):
                out.append(
                    f"plant.contacts.{i}: frame '{contact.frame}' starts inside its surface "
                    f"(contact force {f:.4g} N at t = 0): the plane's normal "
                    f"{np.round(contact.normal, 6).tolist()} should point from the surface "
                    "towards the robot (reverse it if the tool should start in free space)")
            else:
                d = contact.describe()
                out.append(
                    f"plant.contacts.{i}: the spring of joint '{d.get('joint')}' is already "
                    f"compressed at t = 0 (force {f:.4g} N)")
    positions = model.joint_positions(q0)
    lo, hi = model.position_limits
    first = model.configuration_indices
    for j, name in enumerate(model.joint_names):
        if model.joint_kinds.get(name) == "continuous":
            continue
        a, b = float(lo[first[j]]), float(hi[first[j]])
        x = float(positions[j])
        if np.isfinite(a) and np.isfinite(b) and a <= b and not a <= x <= b:
            out.append(f"initial.q: joint '{name}' starts at {x:.6g}, outside its limits "
                       f"[{a:.6g}, {b:.6g}]")
    return out
