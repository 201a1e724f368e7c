"""Robot locators: where the packaged SCARA and example-robot-data's robots are on disk.

This module only finds URDF files; :class:`scara_pin.model.RobotModel` loads them.
"""

from __future__ import annotations

import os
from pathlib import Path

from scara_pin.errors import URDFError

__all__ = [
    "EXAMPLE_ROBOTS",
    "example_robot_data_dir",
    "example_robot_names",
    "example_robot_urdf_path",
    "scara_urdf_path",
]

#: Robots of example-robot-data that this library knows by a short name: URDF path
#: relative to the ``robots`` folder of the package.
EXAMPLE_ROBOTS: dict[str, str] = {
    "ur3": "ur_description/urdf/ur3_robot.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "panda": "panda_description/urdf/panda.urdf",
    "double_pendulum": "double_pendulum_description/urdf/double_pendulum.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "so100": "so_arm_description/urdf/so100.urdf",
}


def scara_urdf_path() -> Path:
    """Return the path of the packaged SCARA URDF (Table I of the paper).

    Returns
    -------
    pathlib.Path
        ``scara_pin/urdf/scara.urdf`` in an installed wheel, ``urdf/scara.urdf`` of the
        source tree in an editable install.
    """
    here = Path(__file__).resolve().parent.parent  # the package: scara_pin/
    for candidate in (here / "urdf" / "scara.urdf", here.parent / "urdf" / "scara.urdf"):
        if candidate.is_file():
            return candidate
    raise URDFError(
        f"the packaged SCARA URDF was not found (looked in {here / 'urdf'} and "
        f"{here.parent / 'urdf'}); reinstall scara-pin"
    )


def example_robot_data_dir() -> Path:
    """Return the folder that holds example-robot-data's ``robots`` directory.

    Version 6 of the ``example-robot-data`` wheel ships no Python loader, only the data
    under ``<site-packages>/cmeel.prefix/share/example-robot-data``.  The folder returned
    is the one to give as a package directory, since the URDFs refer to meshes as
    ``package://example-robot-data/robots/...``.

    Returns
    -------
    pathlib.Path
        The ``share`` folder containing ``example-robot-data/robots``.
    """
    import sysconfig

    roots = []
    env = os.environ.get("EXAMPLE_ROBOT_DATA_DIR")
    if env:
        roots.append(Path(env))
    for key in ("purelib", "platlib"):
        roots.append(Path(sysconfig.get_paths()[key]) / "cmeel.prefix" / "share")
    try:  # an older wheel with a Python module
        import example_robot_data  # type: ignore[import-not-found]

        roots.append(Path(example_robot_data.getModelPath("ur_description")).parent.parent)
    except Exception:
        pass
    for root in roots:
        if (root / "example-robot-data" / "robots").is_dir():
            return root
    raise URDFError(
        "example-robot-data was not found (looked in "
        + ", ".join(str(r) for r in roots)
        + "); install it with 'pip install example-robot-data' or set EXAMPLE_ROBOT_DATA_DIR"
    )


def example_robot_urdf_path(name: str) -> Path:
    """Return the URDF file of a robot of example-robot-data.

    Parameters
    ----------
    name : str
        A short name (see :func:`example_robot_names`) or a URDF path relative to
        example-robot-data's ``robots`` folder.

    Returns
    -------
    pathlib.Path
        The URDF file; its meshes resolve against :func:`example_robot_data_dir`.

    Raises
    ------
    URDFError
        example-robot-data is missing, or has no such robot.
    """
    robots = example_robot_data_dir() / "example-robot-data" / "robots"
    rel = EXAMPLE_ROBOTS.get(name, name)
    path = robots / rel
    if not path.is_file() or not str(rel).endswith(".urdf"):
        raise URDFError(
            f"example-robot-data has no robot '{name}'; known names are "
            f"{sorted(EXAMPLE_ROBOTS)} (or give a path like "
            f"'ur_description/urdf/ur5_robot.urdf')"
        )
    return path


def example_robot_names() -> list[str]:
    """Short names accepted by :meth:`RobotModel.from_example_robot_data`.

    Returns
    -------
    list of str
    """
    return sorted(EXAMPLE_ROBOTS)
