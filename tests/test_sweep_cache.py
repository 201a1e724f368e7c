"""A sweep worker builds once what its samples share: the rows stay those of the full route.

The full route (:func:`run_sample`) reads the scenario file, parses the URDF and builds
every model for each sample; :func:`run_batch` (what the workers run) applies each
sample's numbers to structures built once.  These tests hold the two to the same rows,
bit for bit, and the models made through the arrays to the URDF route's.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from scara_pin import simulate
from scara_pin.app.build import _robot, build
from scara_pin.app.metrics import _steady, sampling_band
from scara_pin.app.scenario import load_scenario
from scara_pin.app.setlang import apply_set, apply_sets
from scara_pin.app.sweep import parse_vary, plan_sweep, run_sweep
from scara_pin.app.sweep.cache import ModelCache, SampleRunner
from scara_pin.app.sweep.run import _batches, _row, run_batch, run_sample, sample_runner
from scara_pin.engines.compiled import LoweringMemo, active_memo, reusing_lowerings
from scara_pin.engines.compiled_model import compile_model, compiled_of
from scara_pin.errors import ScaraPinError
from scara_pin.model import RobotModel
from scara_pin.model.inertial_update import InertialVariants, split_overrides


def same_inertias(a: RobotModel, b: RobotModel) -> bool:
    pa, pb = a.pin_model, b.pin_model
    return all(pa.inertias[j].mass == pb.inertias[j].mass
               and np.array_equal(pa.inertias[j].lever, pb.inertias[j].lever)
               and np.array_equal(pa.inertias[j].inertia, pb.inertias[j].inertia)
               for j in range(pb.njoints))


def scara_variants(structural=None):
    base = RobotModel.scara(structural or {})
    xml, source = base._source
    return InertialVariants(xml, base.overrides, base, source)


def random_overrides(rng):
    return {"link3.mass": float(rng.uniform(0.1, 0.5)),
            "link1.com": rng.uniform(0.0, 0.3, 3).tolist(),
            "link2.inertia.izz": float(rng.uniform(1e-5, 1e-4)),
            "link2.inertia.ixy": float(rng.uniform(0.0, 1e-6)),
            "link1.inertial": f"*{rng.uniform(0.5, 2.0)!r}",
            "*.mass": f"*{rng.uniform(0.9, 1.1)!r}"}


def test_inertial_variant_is_the_urdf_routes_model():
    rng = np.random.default_rng(7)
    routes = scara_variants({"q1.limit.effort": 30.0})
    q = np.array([0.3, -0.7, 1.1, 0.2])
    for _ in range(40):
        overrides = {"q1.limit.effort": 30.0, **random_overrides(rng)}
        structural, inertial = split_overrides(routes.urdf, overrides)
        assert structural == {"q1.limit.effort": 30.0}
        fast = routes.variant(inertial, overrides)
        full = RobotModel.scara(overrides)
        assert fast is not None and same_inertias(fast, full)
        assert np.array_equal(fast.mass_matrix(q), full.mass_matrix(q))
        for a, b in zip(compile_model(fast.pin_model).arrays,
                        compile_model(full.pin_model).arrays, strict=True):
            assert np.array_equal(a, b)
        # the engines read a variant's joints from its base: the same compiled model
        kept, read = compiled_of(fast), compile_model(fast.pin_model)
        for name in kept.__dataclass_fields__:
            x, y = getattr(kept, name), getattr(read, name)
            if isinstance(x, np.ndarray):
                assert np.array_equal(x, y) and x.dtype == y.dtype and not x.flags.writeable
            else:
                assert x == y, name
        assert fast.overrides == full.overrides
        assert fast.to_urdf() == full.to_urdf()


def test_inertial_variant_leaves_the_base_untouched():
    routes = scara_variants()
    before = RobotModel.scara()
    routes.variant({"link3.mass": 0.4}, {"link3.mass": 0.4})
    assert same_inertias(routes._base, before)
    assert routes._base.to_urdf() == before.to_urdf()


def test_a_variants_urdf_text_is_written_when_first_read(monkeypatch):
    """A sample's metadata names its robot by a RobotInfo whose URDF text is written when
    it is first read (a sweep never reads it): the same text, fields, equality and pickle
    as one written at once; a variant's model makes its Pinocchio workspace when used."""
    import copy
    import dataclasses
    import pickle

    from scara_pin.results import RobotInfo

    routes = scara_variants()
    fast = routes.variant({"link3.mass": 0.4}, {"link3.mass": 0.4})
    full = RobotModel.scara({"link3.mass": 0.4})
    written = []
    text = routes._text
    monkeypatch.setattr(routes, "_text", lambda links: written.append(1) or text(links))
    info = RobotInfo.from_model(fast)
    assert written == [] and fast._pin_data is None  # nothing written, nothing made yet
    eager = RobotInfo(name=full.name, urdf=full.to_urdf(), package_dirs=full.package_dirs,
                      base_dir=full.base_dir, gravity=full.gravity_magnitude)
    assert pickle.loads(pickle.dumps(info)) == eager and written == [1]
    assert info.urdf == eager.urdf and info == eager and hash(info) == hash(eager)
    assert written == [1]  # written once
    assert "_urdf_of" not in vars(info) and "_urdf_of" not in vars(copy.copy(info))
    assert dataclasses.replace(info, name="x").urdf == eager.urdf
    assert RobotInfo.from_model(fast).to_dict() == eager.to_dict()
    with pytest.raises(AttributeError, match="no attribute 'urdff'"):
        info.urdff  # noqa: B018
    q = np.array([0.3, -0.7, 1.1, 0.2])
    assert np.array_equal(fast.mass_matrix(q), full.mass_matrix(q))
    assert fast._pin_data is not None and fast.pin_data is fast._pin_data


def test_mass_scaling_variant_skips_the_mass_matrix_check_only_when_covered(monkeypatch):
    """A variant that only scales link masses (centre of mass and inertia kept) is covered
    by the base's margin (urdf_checks.moved_inertia_margin) and skips the eigen check; any
    other change is checked as the URDF route checks it."""
    import scara_pin.model.inertial_update as iu

    calls = []
    real = iu.check_moved_inertia
    monkeypatch.setattr(iu, "check_moved_inertia",
                        lambda model, source="URDF": calls.append(source) or real(model, source))
    routes = scara_variants()
    assert routes.variant({"link3.mass": 0.3}, {"link3.mass": 0.3}) is not None
    assert routes.variant({"*.mass": "*1.7"}, {"*.mass": "*1.7"}) is not None
    assert calls == []
    routes.variant({"link3.com": [0.0, 0.0, 0.01]}, {"link3.com": [0.0, 0.0, 0.01]})
    routes.variant({"link3.mass": 1e-9}, {"link3.mass": 1e-9})  # beyond the margin
    assert len(calls) == 2
    with pytest.raises(ScaraPinError, match="link3"):  # massless with inertia
        routes.variant({"link3.mass": 0.0}, {"link3.mass": 0.0})


def test_rotated_inertial_frame_takes_the_full_route():
    routes = scara_variants({"link3.com_rpy": [0.1, 0.0, 0.0]})
    assert routes.variant({"link3.mass": 0.3}, {"link3.com_rpy": [0.1, 0.0, 0.0],
                                                "link3.mass": 0.3}) is None


@pytest.mark.parametrize("overrides", [
    {"link3.mass": -0.1},            # a negative mass
    {"link3.mass": 0.0},             # then d1 moves no mass
    {"link3.mass": float("nan")},    # not a number
    {"link3.mass": float("inf")},
    {"link2.inertia.ixx": 1.0},      # breaks the triangle inequality
    {"link3.mass": "*x"},            # not a scale
    {"link9.mass": 0.3},             # no such link
    {"link3.color": 1.0},            # no such field
])
def test_model_cache_raises_what_the_urdf_route_raises(overrides):
    scenario, path = load_scenario("paper")
    with pytest.raises(ScaraPinError) as full:
        _robot(scenario.robot, overrides, path.parent)
    cache = ModelCache()
    cache(scenario.robot, {}, path.parent)  # a base built before
    with pytest.raises(type(full.value)) as fast:
        cache(scenario.robot, overrides, path.parent)
    assert str(fast.value) == str(full.value)


def test_model_cache_makes_variants_and_reuses_models():
    scenario, path = load_scenario("paper")
    cache = ModelCache()
    first = cache(scenario.robot, {}, path.parent)
    assert cache(scenario.robot, {}, path.parent) is first
    for mass in (0.21, 0.22, 0.23):
        model = cache(scenario.robot, {"link3.mass": mass}, path.parent)
        assert same_inertias(model, _robot(scenario.robot, {"link3.mass": mass}, path.parent))
    assert cache.variants == 3


VARY = ["plant.friction.q3=uniform(0.05,0.2)",
        "plant.overrides.link3.mass=choice(0.2,0.25,-0.1,0.3)",  # -0.1: a failed row
        "plant.disturbance.q1.amplitude=uniform(0.2,0.4)",
        "controller.laws.1.beta=uniform(0.9,1.2)",
        "initial.q.0=uniform(0.7,0.9)",
        "bounds.friction.q3=choice(0.1,0.2)"]


@pytest.fixture(scope="module")
def plan():
    return plan_sweep("paper", [parse_vary(v) for v in VARY], samples=10, seed=3,
                      sets=["duration=0.3"])


def test_worker_rows_are_the_full_routes_rows(plan):
    rows = run_batch(plan.scenario_path, plan.sets, plan.samples)
    full = [run_sample(plan.scenario_path, plan.sets, s) for s in plan.samples]
    assert json.dumps(rows) == json.dumps(full)  # bit for bit, NaN and key order too
    assert any(not r["ok"] and "mass" in r["error"] for r in rows)  # the failed row kept
    assert sum(r["ok"] for r in rows) >= 5
    runner = sample_runner(plan.scenario_path, plan.sets)
    assert runner.models.variants > 0  # the arrays route ran
    assert runner.sliding.computed < len(plan.samples)  # and the report was reused


def test_samples_that_vary_the_plant_alone_share_one_controller():
    plan = plan_sweep("paper", [parse_vary(v) for v in VARY[:3]], samples=8, seed=5,
                      sets=["duration=0.2"])
    runner = SampleRunner(plan.scenario_path, plan.sets)
    rows = [_row(s, lambda s=s: runner.simulate(s["seed"], s["values"]))
            for s in plan.samples]
    full = [run_sample(plan.scenario_path, plan.sets, s) for s in plan.samples]
    assert json.dumps(rows) == json.dumps(full)
    assert runner.controllers.built == 1 and runner.models.variants > 0
    # its lowering and loop arrays made once, for the first sample
    assert runner.lowerings.lowerings == 1 and runner.lowerings.arrays_made == 1


def test_runs_from_the_lowering_memo_are_fresh_runs():
    scenario, path = load_scenario("paper", ["duration=0.05"])
    built = build(scenario, path.parent)

    def run():
        return simulate(built.plant, built.controller, built.q0, built.v0, 0.05, dt=1e-3,
                        control_period=1e-3, engine="compiled")

    fresh = run()
    memo = LoweringMemo()
    with reusing_lowerings(memo):
        first, second = run(), run()  # the second from copies of the first's arrays
    assert memo.lowerings == 1 and memo.arrays_made == 1
    assert active_memo() is None  # left with the block
    for result in (first, second):
        for name in ("q", "v", "tau", "contact_force", "friction"):
            np.testing.assert_array_equal(getattr(result, name), getattr(fresh, name))
        for name, log in fresh.logs.items():
            np.testing.assert_array_equal(result.logs[name], log)


def test_lowering_memo_keeps_the_latest_controllers():
    class Law:
        def __init__(self):
            self.calls = 0

        def lower(self):
            self.calls += 1
            return object()

    memo = LoweringMemo(keep=2)
    a, b, c = Law(), Law(), Law()
    low_a = memo.lowered(a, a.lower)
    assert memo.lowered(a, a.lower) is low_a and a.calls == 1
    memo.lowered(b, b.lower)
    memo.lowered(c, c.lower)  # a, the least recently used, is dropped
    memo.lowered(a, a.lower)
    assert a.calls == 2 and memo.lowerings == 4
    with pytest.raises(ValueError, match="keep=0"):
        LoweringMemo(keep=0)


def test_a_row_does_not_depend_on_the_samples_run_before(plan):
    runner = SampleRunner(plan.scenario_path, plan.sets)  # a new worker, reversed order
    backwards = [_row(s, lambda s=s: runner.simulate(s["seed"], s["values"]))
                 for s in plan.samples[::-1]]
    rows = run_batch(plan.scenario_path, plan.sets, plan.samples)
    assert json.dumps(backwards[::-1]) == json.dumps(rows)


def test_rows_identical_on_one_and_two_workers(plan, tmp_path):
    one = run_sweep(plan, tmp_path / "one", workers=1, progress=False)
    two = run_sweep(plan, tmp_path / "two", workers=2, progress=False)
    assert json.dumps(one) == json.dumps(two)
    assert (tmp_path / "one" / "table.csv").read_bytes() == (
        tmp_path / "two" / "table.csv").read_bytes()


def test_edited_scenario_file_makes_a_new_runner(tmp_path):
    path = tmp_path / "s.toml"
    text = load_scenario("paper")[1].read_text()
    path.write_text(text)
    first = sample_runner(str(path), ["duration=0.01"])
    assert sample_runner(str(path), ["duration=0.01"]) is first
    path.write_text(text.replace('name = "paper"', 'name = "edited"'))
    assert sample_runner(str(path), ["duration=0.01"]) is not first


def test_sampling_band_inverts_as_one_call_each():
    """The batched inverse gives the band of one ``inv`` per row, bit for bit."""
    scenario, path = load_scenario("paper", ["duration=0.5"])
    from scara_pin.app.runner import simulate_scenario

    result, _, built = simulate_scenario(scenario, path.parent, progress=False)
    model, laws = built.controller_model, built.laws
    a, b = np.full(model.nv, 0.3), np.full(model.nv, 0.1)
    band = sampling_band(result, model, laws, a, b, 1e-3)
    beta = np.zeros(model.nv)
    for law in laws:
        for name, gain in law.switching_gains.items():
            beta[model.joint_index(name)] = gain
    worst = np.zeros(model.nv)
    for q in result.q[::max(1, len(result) // 200)]:
        worst = np.maximum(worst, np.abs(np.linalg.inv(model.mass_matrix(q))) @ (beta + a + b))
    expected = 1e-3 * worst
    has = beta != 0
    assert np.array_equal(band[has], expected[has]) and np.all(np.isnan(band[~has]))


def test_apply_set_copies_and_leaves_its_input():
    data = {"a": {"b": [1, {"c": 2}]}, "plant": {"overrides": {}}}
    out = apply_set(data, "a.b.1.c=3")
    assert data == {"a": {"b": [1, {"c": 2}]}, "plant": {"overrides": {}}}
    assert out["a"]["b"][1]["c"] == 3 and out["a"] is not data["a"]
    out2 = apply_set(data, "plant.overrides.link3.mass=0.3")
    assert data["plant"]["overrides"] == {} and out2["plant"]["overrides"] == {
        "link3.mass": 0.3}


def test_apply_sets_is_apply_set_in_turn_on_one_copy():
    data = {"a": {"b": [1, {"c": 2}]}, "plant": {"overrides": {"x.mass": 1.0}}}
    sets = ["a.b.1.c=3", "plant.overrides.link3.mass=0.3", "a.b.0=[4, 5]", "a.d=true",
            "a.b.0=6"]
    expected = data
    for a in sets:
        expected = apply_set(expected, a)
    out = apply_sets(data, sets)
    assert out == expected and out is not data
    assert data == {"a": {"b": [1, {"c": 2}]}, "plant": {"overrides": {"x.mass": 1.0}}}
    # only the paths assigned are copied; a table no key goes through is shared
    data["u"] = {"v": [1.0, 2.0]}
    out = apply_sets(data, sets)
    assert out["u"] is data["u"]
    assert out["a"] is not data["a"] and out["a"]["b"] is not data["a"]["b"]
    assert out["plant"]["overrides"] is not data["plant"]["overrides"]
    del data["u"]
    with pytest.raises(ScaraPinError, match="not an index"):
        apply_sets(data, ["a.b.9=1"])


@pytest.mark.parametrize("t", [
    np.array([0.0]), np.array([0.0, 1e-3]), 1e-3 * np.arange(20001), 0.1 + 1e-3 * np.arange(7),
    np.array([0.0, 0.5, 0.5, 0.5, 1.0]), np.array([2.0, 2.0]), 0.1 * np.arange(11)])
def test_steady_window_is_the_rows_of_its_mask(t):
    mask = t >= t[0] + float(t[-1] - t[0]) / 2  # the window's definition
    rows = np.arange(len(t))
    assert np.array_equal(rows[_steady(t)], rows[mask])


@pytest.mark.parametrize("n, workers", [(1, 2), (7, 1), (100, 2), (1000, 2), (1000, 8)])
def test_batches_cover_the_samples_in_order_and_shrink(n, workers):
    todo = [{"index": i} for i in range(n)]
    batches = _batches(todo, workers)
    assert [s for b in batches for s in b] == todo
    sizes = [len(b) for b in batches]
    assert max(sizes) <= 16 and sizes == sorted(sizes, reverse=True) and sizes[-1] == 1


def test_workers_are_forked_only_while_no_other_thread_runs(monkeypatch):
    import multiprocessing as mp
    import threading

    from scara_pin.app.sweep import run as sweep_run

    posix = "fork" in mp.get_all_start_methods()
    monkeypatch.setattr(threading, "active_count", lambda: 1)
    assert sweep_run.forks() == posix
    pool = sweep_run.local_pool(1)
    assert pool._mp_context.get_start_method() == ("fork" if posix else "spawn")
    pool.shutdown()
    monkeypatch.setattr(threading, "active_count", lambda: 2)  # another thread runs
    assert not sweep_run.forks()
    pool = sweep_run.local_pool(1)
    assert pool._mp_context.get_start_method() == "spawn"
    pool.shutdown()


def test_a_variant_shares_its_bases_facts_and_an_other_robot_does_not():
    import pinocchio as pin

    from scara_pin.model import dynamics

    base = RobotModel.scara().pin_model
    copy = pin.Model(base)
    copy.inertias[2] = pin.Inertia.Random()
    dynamics.share_facts(copy, base)
    shared = dynamics._FACTS[id(copy)]
    assert shared.ref() is copy
    del dynamics._FACTS[id(copy)]
    probed = dynamics._facts(copy)  # what a probe of the copy finds
    assert (shared.crba_upper_only, shared.minv_upper_only) == (
        probed.crba_upper_only, probed.minv_upper_only)
    other = pin.buildSampleModelManipulator()  # other joints: left to be probed
    dynamics.share_facts(other, base)
    assert id(other) not in dynamics._FACTS
    # the variant route shares them: its models are not probed
    variants = scara_variants()
    model = variants.variant({"link3.mass": 0.3}, {"link3.mass": 0.3})
    assert dynamics._FACTS[id(model.pin_model)].ref() is model.pin_model


@pytest.mark.parametrize("text", [
    "0", "-0", "+0", "1", "-17", "0.5", "-0.0", "1e-05", "1E5", "2.5e+07", "0.1e-1",
    "0.17795540617506417", "12345678901234567890", "1.7976931348623157e308", "1e400",
    "1e06", "-3.0E-310",
    # not plain decimals: read by the TOML parser (or kept as a bare word)
    "01", "1.", ".5", "1_000", "0x1f", "inf", "nan", "-inf", "007", "pi/4", "true",
    "[1, 2]", '"s"'])
def test_parse_value_reads_a_number_as_toml_does(text):
    import tomllib

    from scara_pin.app.setlang import parse_value

    try:
        expected = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        expected = text
    got = parse_value(text)
    assert type(got) is type(expected) and repr(got) == repr(expected)


def test_a_rows_plain_types_are_those_of_a_json_round_trip():
    """A row is made of JSON's types without writing it out and reading it back: the
    same values, of the same types, as ``json.loads(json.dumps(row))`` gives."""
    import enum

    from scara_pin.app.runner import json_default
    from scara_pin.app.sweep.run import _plain

    class Side(enum.StrEnum):
        LEFT = "left"

    class Count(enum.IntEnum):
        THREE = 3

    class Mixed(str, enum.Enum):  # noqa: UP042 - str() is not its value, as json writes
        UP = "up"

    row = {"a": np.float64(1.5), "b": np.int64(-3), "c": np.bool_(False), "d": (1, 2.5, None),
           "e": np.array([[1.0, np.nan], [np.inf, -0.0]]), "f": float("-inf"), "g": Side.LEFT,
           "h": Count.THREE, "i": [np.float32(0.1), {"x": np.uint8(7)}], 4: "int key",
           2.5: "float key", None: "none key", "j": "text", "k": True, "l": 10**30,
           Side.LEFT: "enum key", Mixed.UP: "mixed enum key", "m": Mixed.UP}

    def types(x):
        if isinstance(x, dict):
            return {k: types(v) for k, v in x.items()}
        if isinstance(x, list):
            return [types(v) for v in x]
        return type(x).__name__

    want = json.loads(json.dumps(row, default=json_default))
    got = _plain(row)
    assert json.dumps(got) == json.dumps(want) and types(got) == types(want)
    with pytest.raises(TypeError, match="not JSON serialisable: object"):
        _plain({"x": [object()]})


def test_a_batch_reads_the_memory_available_once(monkeypatch):
    """Each sample of a batch is held to the limit read when the batch starts."""
    import scara_pin.app.sweep.run as run

    plan = plan_sweep("paper", [parse_vary(VARY[0])], samples=3, seed=0,
                      sets=["duration=0.002"])
    reads = []
    monkeypatch.setattr(run, "default_memory_limit", lambda: reads.append(1) or 1e12)
    rows = run_batch(plan.scenario_path, plan.sets, plan.samples)
    assert reads == [1] and all(r["ok"] for r in rows)
    monkeypatch.setattr(run, "default_memory_limit", lambda: 1.0)  # nothing fits
    rows = run_batch(plan.scenario_path, plan.sets, plan.samples)
    assert [r["ok"] for r in rows] == [False] * 3
    assert all("over the limit" in r["error"] for r in rows)


def test_no_urdf_is_parsed_again_for_a_sweep_without_link_inertial_overrides():
    """A sweep of friction only builds its models by the full route and never parses the
    URDF for inertial variants; one of a link's mass, planned and run, makes its variants
    from the links read with lxml: neither imports yourdfpy (nor the trimesh and SciPy it
    loads), and the rows are the full route's (which does import it)."""
    import subprocess
    import sys

    code = """
import sys
from scara_pin.app.sweep import parse_vary, plan_sweep
from scara_pin.app.sweep.run import run_batch, run_sample
for vary in ("plant.friction.q3=uniform(0.05,0.3)", "plant.overrides.link3.mass=uniform(0.2,0.3)"):
    plan = plan_sweep("paper", [parse_vary(vary)], samples=2, seed=0, sets=["duration=0.01"])
    rows = run_batch(plan.scenario_path, plan.sets, plan.samples)
    print("yourdfpy" in sys.modules, "trimesh" in sys.modules)
    assert rows == [run_sample(plan.scenario_path, plan.sets, s) for s in plan.samples]
print("yourdfpy" in sys.modules)  # the full route of the link-mass rows
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "False", "False", "False", "True"]


@pytest.mark.parametrize("name", ["scara", "ur5", "panda", "kinova", "so100", "double_pendulum"])
def test_links_read_with_lxml_are_yourdfpys(name):
    """The links a variant starts from, read without yourdfpy, hold yourdfpy's numbers bit
    for bit (or the reading declines: a rotated inertial frame), and the joints' names."""
    import io

    import yourdfpy

    from scara_pin.model.inertial_update import _read_links

    model = (RobotModel.scara() if name == "scara"
             else RobotModel.from_example_robot_data(name, mimic="independent"))
    xml = model._source[0]
    read = _read_links(xml)
    urdf = yourdfpy.URDF.load(io.BytesIO(xml), build_scene_graph=False, load_meshes=False,
                              filename_handler=yourdfpy.filename_handler_null)
    rotated = any(link.inertial is not None and link.inertial.origin is not None
                  and not np.array_equal(link.inertial.origin[:3, :3], np.eye(3))
                  for link in urdf.robot.links)
    if rotated:
        assert read is None
        return
    assert read is not None
    assert list(read.link_map) == list(urdf.link_map)
    assert list(read.joint_map) == list(urdf.joint_map)
    assert [j.type for j in read.joint_map.values()] == [
        j.type for j in urdf.joint_map.values()]
    for link_name, link in urdf.link_map.items():
        ours, theirs = read.link_map[link_name].inertial, link.inertial
        if theirs is None:
            assert ours is None
            continue
        assert ours.mass == theirs.mass or (ours.mass is None and theirs.mass is None)
        for field in ("origin", "inertia"):
            a, b = getattr(ours, field), getattr(theirs, field)
            assert (a is None) == (b is None), (link_name, field)
            if a is not None:
                assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), (link_name, field)


def test_links_read_with_lxml_decline_what_they_cannot_read_as_yourdfpy_does():
    from scara_pin.model.inertial_update import _read_links

    def urdf(inertial):
        return (f'<robot name="r"><link name="a"><inertial>{inertial}</inertial></link>'
                '</robot>').encode()

    assert _read_links(urdf('<origin xyz="0 0 0.1" rpy="0 0.2 0"/><mass value="1"/>')) is None
    assert _read_links(urdf('<origin xyz="0 0.1"/><mass value="1"/>')) is None
    assert _read_links(urdf('<mass value="heavy"/>')) is None
    assert _read_links(b"<robot><link/></robot>") is None  # a link without a name
    assert _read_links(b"<model/>") is None
    read = _read_links(urdf('<inertia ixx="2"/>'))  # yourdfpy's defaults: 1 and 0
    assert read.link_map["a"].inertial.mass is None
    np.testing.assert_array_equal(read.link_map["a"].inertial.inertia, np.diag([2.0, 1, 1]))


_TWISTING = """
name = "twisting-check"
duration = 1.0
dt = 1e-3
[robot]
urdf = "scara"
[plant]
friction = { q1 = 0.2, q2 = 0.1, q3 = 0.1, d1 = 0.1 }
[initial]
q = ["pi/4", "pi/4", "pi/4", 0.0]
[controller]
[[controller.laws]]
type = "twisting"
joints = ["q1", "q2", "q3"]
r1 = [30.0, 30.0, 30.0]
r2 = [10.0, 10.0, 10.0]
trajectory = { type = "sinusoids", amplitude = [0.1, 0.2, 0.1], phase = [0.0, "pi/2", 0.0] }
[[controller.laws]]
type = "hold"
joints = ["d1"]
kp = 100.0
kd = 20.0
"""


@pytest.mark.parametrize(("name", "gains"), [
    ("paper", [["controller.laws.0.beta.2=0.55"], ["controller.laws.0.mu.1=12.0"],
               ["controller.laws.0.lam=[30.0, 50.0, 45.0]", "controller.laws.1.beta=2.0"]]),
    ("paper_super_twisting", [["controller.laws.0.lambda1.0=180.0"],
                              ["controller.laws.1.lambda2=140.0"]]),
    ("twisting", [["controller.laws.0.r1.1=25.0"], ["controller.laws.0.r2=[8.0, 9.0, 7.0]"]]),
])
def test_a_gain_sweeps_sliding_reports_compute_the_inertia_once(tmp_path, monkeypatch, name,
                                                              gains):
    """The sliding conditions of samples that change only gains: the report each sample
    would have alone (every number), the mass matrices along the trajectory computed for
    the first sample only."""
    from scara_pin.app.runner import bounds_of, sliding_report

    if name == "twisting":
        (tmp_path / "t.toml").write_text(_TWISTING)
        name = str(tmp_path / "t.toml")
    built = [build(*(lambda sc, p: (sc, p.parent))(*load_scenario(name, sets)))
             for sets in ([], *gains)]
    alone = [sliding_report(b, *bounds_of(b.scenario, b.plant)).to_dict() for b in built]
    calls = []
    real = RobotModel.mass_matrix

    def counted(self, q):
        calls.append(1)
        return real(self, q)

    monkeypatch.setattr(RobotModel, "mass_matrix", counted)
    memo: dict = {}
    first = None
    for b, expected in zip(built, alone, strict=True):
        # the samples' models are one (the sweep's ModelCache): the first sample's here
        b = dataclasses.replace(b, controller_model=built[0].controller_model)
        assert sliding_report(b, *bounds_of(b.scenario, b.plant), memo).to_dict() == expected
        first = len(calls) if first is None else first
    assert first > 0 and len(calls) == first  # none after the first sample
    # another model (even with the same numbers) is not taken for the memo's
    other = build(*(lambda sc, p: (sc, p.parent))(*load_scenario(name, [])))
    before = len(calls)
    assert sliding_report(other, *bounds_of(other.scenario, other.plant),
                          memo).to_dict() == alone[0]
    assert len(calls) > before


@pytest.mark.parametrize("sets", [
    ["controller.laws.0.trajectory.amplitude=[0.1, 1.5, 0.6]"],  # M(q) depends on q2, q3
    ["bounds.friction.q3=0.3"],
])
def test_a_sample_moving_what_the_inertia_is_seen_along_gets_its_own(sets):
    from scara_pin.app.runner import bounds_of, sliding_report

    base = build(*(lambda sc, p: (sc, p.parent))(*load_scenario("paper", [])))
    moved = build(*(lambda sc, p: (sc, p.parent))(*load_scenario("paper", sets)))
    alone = sliding_report(moved, *bounds_of(moved.scenario, moved.plant)).to_dict()
    memo: dict = {}
    sliding_report(base, *bounds_of(base.scenario, base.plant), memo)
    moved = dataclasses.replace(moved, controller_model=base.controller_model)
    got = sliding_report(moved, *bounds_of(moved.scenario, moved.plant), memo).to_dict()
    assert got == alone
    assert got != sliding_report(base, *bounds_of(base.scenario, base.plant)).to_dict()
