"""Property: whatever a scenario or a URDF field is mutated to, the command line either
completes the run or prints the project's own one-line error (exit 2), never a traceback.

Hypothesis mutates the leaves of the packaged paper scenario (numbers to NaN, infinities,
zero, negatives, huge values, wrong types, lists of the wrong length) and the URDF through
override keys; the run is kept short (0.05 s, dt >= 1e-4) so that each example is quick.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from scara_pin.app.cli import main
from scara_pin.app.scenario import packaged_scenario

PAPER = tomllib.loads(packaged_scenario("paper").read_text())


def _leaves(node: Any, prefix: tuple = ()) -> list[tuple]:
    if isinstance(node, dict):
        return [p for k, v in node.items() for p in _leaves(v, (*prefix, k))]
    if isinstance(node, list) and node and all(isinstance(x, dict) for x in node):
        return [p for i, v in enumerate(node) for p in _leaves(v, (*prefix, i))]
    return [prefix]


LEAVES = _leaves(PAPER)

odd_numbers = st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -1.0, -1e-300, 1e300,
                               1e-300, 2.5, 7])
values = st.one_of(
    st.floats(min_value=1e-3, max_value=10.0),  # plausible values: runs that complete
    st.floats(min_value=-10.0, max_value=10.0),
    odd_numbers,
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.integers(-10**6, 10**6),
    st.text(max_size=8),
    st.booleans(),
    st.lists(odd_numbers, max_size=5),
    st.dictionaries(st.sampled_from(["q1", "d1", "x", "link3"]), odd_numbers, max_size=2),
)
URDF_FIELDS = ["link1.mass", "link3.mass", "link2.inertia.izz", "link2.inertia.ixy",
               "link3.com", "q1.origin.xyz", "d1.axis", "q2.limit.lower", "d1.limit.upper",
               "*.mass", "link9.mass", "link1.colour", "q3.dynamics.friction"]


def _set(data: dict, path: tuple, value: Any) -> None:
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{" + ", ".join(f'"{k}" = {_toml(v)}' for k, v in value.items()) + "}"


def _dump(data: dict, prefix: tuple = ()) -> str:
    """Enough of a TOML writer for scenario data: values, tables, arrays of tables."""
    lines, tables = [], []
    for key, val in data.items():
        if isinstance(val, dict):
            tables.append((key, val, False))
        elif isinstance(val, list) and val and all(isinstance(x, dict) for x in val):
            tables.append((key, val, True))
        else:
            lines.append(f"{_toml(str(key))} = {_toml(val)}")
    text = "\n".join(lines) + "\n"
    for key, val, is_array in tables:
        name = ".".join(_toml(str(k)) for k in (*prefix, key))
        for item in val if is_array else [val]:
            text += f"\n[{'[' if is_array else ''}{name}]{']' if is_array else ''}\n"
            text += _dump(item, (*prefix, key))
    return text


def _short(data: dict) -> None:
    """Keep a valid mutated duration or step from making a long run."""
    d, dt = data.get("duration"), data.get("dt")
    if isinstance(d, int | float) and not isinstance(d, bool) and math.isfinite(d) and d > 0.05:
        data["duration"] = 0.05
    if isinstance(dt, int | float) and not isinstance(dt, bool) and math.isfinite(dt) and (
            0 < dt < 1e-4):
        data["dt"] = 1e-4


def test_the_dump_round_trips_the_paper_scenario():
    assert tomllib.loads(_dump(PAPER)) == PAPER


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                 HealthCheck.too_slow])
@given(mutations=st.lists(st.tuples(st.sampled_from(LEAVES), values), min_size=1,
                          max_size=3),
       overrides=st.lists(st.tuples(st.sampled_from(URDF_FIELDS), values), max_size=2))
def test_a_mutated_scenario_runs_or_is_one_line(tmp_path_factory, capsys, mutations,
                                                overrides):
    data = tomllib.loads(_dump(PAPER))
    data["duration"] = 0.05
    for path, value in mutations:
        _set(data, path, value)
    for key, value in overrides:
        data.setdefault("plant", {}).setdefault("overrides", {})[key] = value
    _short(data)
    folder = tmp_path_factory.mktemp("fuzz")
    scenario = Path(folder) / "s.toml"
    try:
        scenario.write_text(_dump(data))
    except (TypeError, ValueError):  # a value TOML cannot hold: nothing to test
        return
    code = main(["run", str(scenario), "--out", str(folder / "out"), "--no-replay",
                 "--no-figures", "--quiet"])
    err = capsys.readouterr().err
    event(f"exit status {code}")  # --hypothesis-show-statistics shows the mix
    if code == 0:
        assert (folder / "out" / "result.npz").is_file()
    else:
        assert code == 2, err
        assert err.startswith("scara-pin: error: ") and err.count("\n") == 1, err
        assert not (folder / "out").exists()


@pytest.mark.parametrize(("path", "value"), [(("duration",), math.nan),
                                             (("dt",), -1e-3), (("seed",), "x")])
def test_a_few_mutations_by_hand(tmp_path, capsys, path, value):
    data = tomllib.loads(_dump(PAPER))
    data["duration"] = 0.05
    _set(data, path, value)
    scenario = tmp_path / "s.toml"
    scenario.write_text(_dump(data))
    assert main(["run", str(scenario), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"at '{path[0]}'" in err


def _get(path: tuple) -> Any:
    node: Any = PAPER
    for key in path:
        node = node[key]
    return node


NUMERIC = [p for p in LEAVES if (isinstance(_get(p), int | float) and not isinstance(
    _get(p), bool)) or (isinstance(_get(p), list) and all(isinstance(x, int | float)
                                                          for x in _get(p)))]
factors = st.sampled_from([0.0, 1e-9, 1e-3, 0.5, 2.0, 50.0, 1e6, -1.0])


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                 HealthCheck.too_slow])
@given(scalings=st.lists(st.tuples(st.sampled_from(NUMERIC), factors), min_size=1,
                         max_size=3),
       mass=st.sampled_from([None, "*0.001", "*1e3", 0.0, 1e-9]))
def test_scaled_numbers_and_masses_run_or_are_one_line(tmp_path_factory, capsys, scalings,
                                                       mass):
    """Plausible-looking values (scaled gains, tiny or huge masses) that reach the kernels."""
    data = tomllib.loads(_dump(PAPER))
    for path, factor in scalings:
        node = data
        for key in path[:-1]:
            node = node[key]
        old = node[path[-1]]
        node[path[-1]] = ([x * factor for x in old] if isinstance(old, list)
                          else old * factor)
    data["duration"] = min(0.05, data["duration"]) if data["duration"] > 0 else 0.05
    if mass is not None:
        data["plant"].setdefault("overrides", {})["link2.mass"] = mass
    _short(data)
    folder = tmp_path_factory.mktemp("fuzz")
    (folder / "s.toml").write_text(_dump(data))
    code = main(["run", str(folder / "s.toml"), "--out", str(folder / "out"), "--no-replay",
                 "--no-figures", "--quiet"])
    err = capsys.readouterr().err
    event(f"exit status {code}")
    assert code in (0, 2), err
    assert code == 0 or (err.startswith("scara-pin: error: ") and err.count("\n") == 1), err


# ---------------------------------------------------------------- sweep distributions
# (issue 20) every --vary text is a Distribution that draws without an exception, or one
# ScenarioError; sizes are refused before anything is drawn
dist_numbers = st.one_of(
    st.sampled_from(["inf", "-inf", "nan", "0", "-1", "1e308", "-1e308", "1e-320", "1e9",
                     "1000000000", "2.5", "true", "x", '"a"', ""]),
    st.floats(allow_nan=False, allow_infinity=False, width=64).map(repr),
    st.integers(-10**12, 10**12).map(str),
)


@settings(max_examples=300, deadline=None)
@given(kind=st.sampled_from(["uniform", "normal", "choice", "linspace", "beta"]),
       args=st.lists(dist_numbers, max_size=4))
def test_a_vary_spec_is_a_distribution_or_one_error(kind, args):
    import warnings

    import numpy as np

    from scara_pin.app.sweep import MAX_GRID_POINTS, parse_vary
    from scara_pin.errors import ScenarioError

    spec = f"key={kind}({', '.join(args)})"
    try:
        dist = parse_vary(spec)
    except ScenarioError as exc:
        assert str(exc).startswith("--vary "), exc
        event("refused")
        return
    event(f"accepted {dist.kind}")
    if dist.is_grid:
        assert 1 <= int(dist.args[2]) <= MAX_GRID_POINTS
        grid = dist.grid()
        assert len(grid) == int(dist.args[2]) and all(math.isfinite(x) for x in grid)
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # normal(1e308, 1e308) may be inf
            dist.draw(np.random.default_rng(0))  # never raises
    for a in dist.args:
        assert not (isinstance(a, float) and not math.isfinite(a))


@settings(max_examples=300, deadline=None)
@given(samples=st.one_of(st.none(), st.booleans(), st.integers(-10, 10**9)),
       seed=st.one_of(st.integers(-10, 2**70), st.booleans()),
       grid_sizes=st.lists(st.integers(1, 100_000), max_size=3),
       random=st.booleans())
def test_a_sweep_size_is_counted_or_refused_before_drawing(samples, seed, grid_sizes, random):
    from scara_pin.app.sweep import MAX_SAMPLES, check_plan_size, parse_vary
    from scara_pin.errors import ScenarioError

    vary = [parse_vary(f"g{i}=linspace(0, 1, {n})") for i, n in enumerate(grid_sizes)]
    if random:
        vary.append(parse_vary("r=uniform(0, 1)"))
    try:
        total = check_plan_size(vary, samples=samples, seed=seed)
    except ScenarioError:
        event("refused")
        return
    expected = 1 if samples is None else samples
    for n in grid_sizes:
        expected *= n
    assert total == expected <= MAX_SAMPLES
    assert not isinstance(seed, bool) and seed >= 0
    assert samples is None or (not isinstance(samples, bool) and samples >= 1)
    assert not (random and samples is None)


# ---------------------------------------------------------------- URDF joint fields
SCARA_URDF = Path(__file__).resolve().parents[1] / "urdf" / "scara.urdf"
urdf_values = st.one_of(
    st.sampled_from(["0 0 0", "0 0 1", "1 0", "nan 0 1", "inf", "1 1 1", "-1", "1",
                     "3.2", "-3.2", "", "x", "1e308", "0 0 1e-300"]),
    st.floats(allow_nan=True, allow_infinity=True, width=32).map(repr),
)
JOINT_EDITS = ["axis.xyz", "limit.lower", "limit.upper", "parent.link", "child.link", "type",
               "mimic", "origin.xyz", "drop.limit", "drop.axis"]


def _edit_urdf(xml: bytes, edits) -> bytes:
    from lxml import etree

    root = etree.fromstring(xml)
    joints = root.findall("joint")
    for (j, field, value) in edits:
        el = joints[j % len(joints)]
        if field == "mimic":
            m = etree.SubElement(el, "mimic")
            m.set("joint", joints[(j + 1) % len(joints)].get("name"))
        elif field == "type":
            el.set("type", value if value in ("revolute", "prismatic", "continuous", "fixed",
                                              "floating", "planar") else "revolute")
        elif field.startswith("drop."):
            tag = el.find(field[5:])
            if tag is not None:
                el.remove(tag)
        else:
            tag, attr = field.split(".")
            node = el.find(tag)
            if node is None:
                node = etree.SubElement(el, tag)
            node.set(attr, value)
    return etree.tostring(root)


@settings(max_examples=120, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(edits=st.lists(st.tuples(st.integers(0, 7), st.sampled_from(JOINT_EDITS),
                                urdf_values | st.sampled_from(["link1", "nope", "base_link",
                                                               "prismatic", "fixed"])),
                      min_size=1, max_size=3))
# found by this test on 2026-12-25: urdfdom reads a fixed joint's <limit> too
@example(edits=[(0, "limit.lower", "inf"), (0, "type", "fixed")])
@example(edits=[(2, "limit.upper", "x"), (2, "type", "continuous")])
def test_a_mutated_urdf_joint_loads_or_is_one_named_error(capfd, edits):
    """Whatever a joint's axis, limits, links, type or mimic become: a model whose mass
    matrix is positive definite and limits ordered, or the project's error -- and never
    the URDF parser's own lines on stderr (file descriptor 2)."""
    import numpy as np

    from scara_pin import RobotModel
    from scara_pin.errors import ScaraPinError

    xml = _edit_urdf(SCARA_URDF.read_bytes(), edits)
    capfd.readouterr()
    try:
        model = RobotModel.from_urdf(xml)
    except ScaraPinError as exc:
        assert str(exc) and "\n" not in str(exc).strip(), exc
        assert "Error:" not in capfd.readouterr().err
        event(type(exc).__name__)
        return
    assert "Error:" not in capfd.readouterr().err
    event("loaded")
    np.linalg.cholesky(model.mass_matrix(model.neutral()))
    lo, hi = model.position_limits
    assert np.all(lo <= hi)
