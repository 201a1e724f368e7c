"""Packaging: the wheel's contents, and that the wheel installs and runs on its own.

The wheel is built from this source tree the way a user's ``pip install .`` builds it
(hatchling, pyproject.toml's ``[tool.hatch.build.targets.wheel]``), without build isolation
so that no network is needed.  It must hold the one package ``scara_pin`` with the laws and
the visualisation inside it (``scara_pin.controllers``, ``scara_pin.viz``: the top-level
folders ``controllers/`` and ``viz/`` of the source tree are force-included), the SCARA URDF
and the paper's scenario, the console script, and no caches.  Installed into a folder of its
own and imported from outside the repository, it must run the README's example.
"""

from __future__ import annotations

import configparser
import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path, PurePosixPath

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel built from the source tree."""
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
         "--disable-pip-version-check", "-q", "-w", str(out), str(ROOT)],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, f"pip wheel failed:\n{proc.stdout}\n{proc.stderr}"
    wheels = sorted(out.glob("scara_pin-*.whl"))
    assert len(wheels) == 1, f"expected one wheel, found {os.listdir(out)}"
    return wheels[0]


@pytest.fixture(scope="module")
def names(wheel) -> list[str]:
    """Every file name in the wheel."""
    with zipfile.ZipFile(wheel) as zf:
        return zf.namelist()


def _dist_info(names: list[str]) -> str:
    (dist_info,) = {n.split("/")[0] for n in names if n.split("/")[0].endswith(".dist-info")}
    return dist_info


def test_wheel_has_no_top_level_name_but_scara_pin(names):
    top = {PurePosixPath(n).parts[0] for n in names} - {_dist_info(names)}
    # a top-level module file (controllers.py) would show up here as its own name
    assert top == {"scara_pin"}, f"top-level names other than scara_pin: {sorted(top)}"
    for generic in ("controllers", "viz"):
        assert not any(n == f"{generic}.py" or n.startswith(f"{generic}/") for n in names)


@pytest.mark.parametrize("required", [
    "scara_pin/__init__.py",
    "scara_pin/controllers/__init__.py",
    "scara_pin/viz/__init__.py",
    "scara_pin/app/__init__.py",
    "scara_pin/app/cli.py",
    "scara_pin/urdf/scara.urdf",
    "scara_pin/scenarios/paper.toml",
])
def test_wheel_contains_the_layers_and_data(names, required):
    assert required in names


@pytest.mark.parametrize(("folder", "installed_as"), [
    ("controllers", "scara_pin/controllers"),
    ("viz", "scara_pin/viz"),
    ("scara_pin", "scara_pin"),
])
def test_wheel_contains_every_module_of_the_source_tree(names, folder, installed_as):
    """A module added or split in a layer's folder is packaged too."""
    sources = [p.relative_to(ROOT / folder).as_posix() for p in (ROOT / folder).rglob("*.py")
               if "__pycache__" not in p.parts]
    assert sources
    missing = [s for s in sources if f"{installed_as}/{s}" not in names]
    assert not missing, f"source modules missing from the wheel: {missing}"


def test_wheel_has_no_caches(names):
    caches = [n for n in names if "__pycache__" in PurePosixPath(n).parts
              or n.endswith((".pyc", ".pyo", ".nbi", ".nbc"))]
    assert not caches, f"caches in the wheel: {caches[:10]}"


def test_wheel_declares_the_console_script(wheel, names):
    with zipfile.ZipFile(wheel) as zf:
        text = zf.read(f"{_dist_info(names)}/entry_points.txt").decode()
    entry_points = configparser.ConfigParser()
    entry_points.optionxform = str  # keep names as written
    entry_points.read_string(text)
    assert entry_points["console_scripts"]["scara-pin"].strip() == "scara_pin.app.cli:run"


def _readme_example() -> str:
    """The first ``python`` code block under the README's "Library at a glance" heading."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = re.search(r"^#+ Library at a glance\s*$(.*?)(?=^#+ |\Z)", readme, re.M | re.S)
    assert section, "README.md has no 'Library at a glance' section"
    block = re.search(r"^```python\s*\n(.*?)^```", section.group(1), re.M | re.S)
    assert block, "the README's 'Library at a glance' section has no ```python block"
    return block.group(1)


_CHECK_INSTALL = """
import sys
from pathlib import Path

site = Path(sys.argv[1]).resolve()
import scara_pin
import scara_pin.controllers
import scara_pin.viz
import scara_pin.app.cli

for module in (scara_pin, scara_pin.controllers, scara_pin.viz, scara_pin.app.cli):
    where = Path(module.__file__).resolve()
    assert where.is_relative_to(site), f"{module.__name__} imported from {where}, not {site}"
assert scara_pin.scara_urdf_path().resolve().is_relative_to(site), scara_pin.scara_urdf_path()
print("installed wheel imported from", site)
"""


def test_wheel_installs_and_runs_the_readme_example(wheel, tmp_path):
    site = tmp_path / "site"
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--no-compile",
         "--disable-pip-version-check", "-q", "--target", str(site), str(wheel)],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, f"pip install failed:\n{proc.stdout}\n{proc.stderr}"

    work = tmp_path / "work"  # outside the repository: nothing imports from the source tree
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site), "MPLBACKEND": "Agg"}
    env.pop("PYTHONHOME", None)

    def run(code: str, *args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-c", code, *args], cwd=work, env=env,
                              capture_output=True, text=True, timeout=300)

    proc = run(_CHECK_INSTALL, str(site))
    assert proc.returncode == 0, f"the installed wheel does not import:\n{proc.stderr}"

    example = _readme_example()
    proc = run(example)
    assert proc.returncode == 0, (
        f"the README's 'Library at a glance' example fails with the installed wheel:\n"
        f"{proc.stderr[-4000:]}"
    )
    outputs = [p for p in work.iterdir() if p.is_file()]
    for name in re.findall(r"""html=["']([^"']+)["']""", example):
        assert (work / name).is_file(), f"the example wrote no {name}: {outputs}"
