"""The Section IV scenario of the paper, for the benchmarks: the packaged ``paper.toml``.

Everything is built from ``scara_pin/scenarios/paper.toml`` through
:func:`scara_pin.app.scenario.build`, so the benchmarks measure exactly what ``scara-pin
paper`` runs (one description of the scenario, not two).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from scara_pin.app.build import Built, build
from scara_pin.app.scenario import load_scenario
from scara_pin.plant import Plant

__all__ = [
    "F_DESIRED",
    "TRACKED",
    "paper_built",
    "paper_controller",
    "paper_plant",
    "paper_setup",
    "paper_trajectory",
]

#: Desired contact force [N] of the scenario.
F_DESIRED = 5.0
#: The joints of the tracking law.
TRACKED = ("q1", "q2", "q3")


def paper_built(
    discretization: str = "implicit",
    switching: str = "unit_vector",
    dt: float = 1e-3,
    control_period: float | None = None,
    disturbance_estimation: bool | None = None,
) -> Built:
    """Build the packaged paper scenario with a few values changed.

    Parameters
    ----------
    discretization : {"implicit", "explicit"}
        Both laws.
    switching : {"unit_vector", "sign", "boundary_layer"}
        The tracker's switching (``unit_vector`` is eq. 9).
    dt : float
        Plant step [s]; also the controller period unless ``control_period`` is given.
    control_period : float, optional
        Controller period [s] (a multiple of ``dt``).
    disturbance_estimation : bool, optional
        Default: on for implicit, off for explicit.

    Returns
    -------
    scara_pin.app.scenario.Built
    """
    sets = [
        f'controller.discretization="{discretization}"',
        f'controller.laws.0.switching="{switching}"',
        f"dt={dt!r}",
        f"control_period={(control_period or dt)!r}",
    ]
    if disturbance_estimation is not None:
        sets.append(f"controller.disturbance_estimation={str(disturbance_estimation).lower()}")
    scenario, path = load_scenario("paper", sets)
    built = build(scenario, path.parent)
    f_d = scenario.controller.laws[1].f_desired
    if f_d != F_DESIRED or tuple(scenario.controller.laws[0].joints) != TRACKED:
        raise RuntimeError("paper.toml changed: update benchmarks/paper_setup.py")
    return built


def paper_setup(*args: Any, **kwargs: Any) -> tuple[Plant, Any, np.ndarray, np.ndarray]:
    """``(plant, controller, q0, v0)`` of :func:`paper_built` (same arguments).

    Returns
    -------
    tuple
    """
    b = paper_built(*args, **kwargs)
    return b.plant, b.controller, b.q0, b.v0


def paper_plant() -> Plant:
    """The plant of Section IV (friction, spring on ``d1``, disturbances), its own model.

    Returns
    -------
    Plant
    """
    return paper_built().plant


def paper_controller(**kwargs: Any) -> Any:
    """The paper's Stack (tracker on q1..q3, force law on d1); see :func:`paper_built`.

    Returns
    -------
    controllers.Stack
    """
    return paper_built(**kwargs).controller


def paper_trajectory() -> Any:
    """The tracker's desired trajectory ``[0.1 sin t, 0.2 cos t, 0.1 sin t]``.

    Returns
    -------
    controllers.Trajectory
    """
    return paper_built().laws[0].trajectory
