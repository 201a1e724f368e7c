"""The compiled closed loop (scara_pin.engines.compiled) against the reference (issue 14)."""

from __future__ import annotations

import json
import math
import threading
from pathlib import Path

import numpy as np
import pytest

from scara_pin import Plant, RobotModel, SimulationDiverged, simulate
from scara_pin.app.build import build
from scara_pin.app.cli import main
from scara_pin.app.runner import simulate_scenario
from scara_pin.app.scenario import load_scenario
from scara_pin.app.sweep.run import run_batch, run_sample
from scara_pin.controllers import ComputedTorquePD, SlidingModeTracker, Stack, Trajectory
from scara_pin.engines.compiled import _sharing, compiled_support
from scara_pin.engines.compiled_model import compiled_of

ROOT = Path(__file__).resolve().parent.parent
SKIP = {"wall_time_s", "engine", "engine_reason", "versions"}


def _numbers(x, path=""):
    """Every number of a summary, by its path."""
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _numbers(v, f"{path}.{k}")
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _numbers(v, f"{path}[{i}]")
    elif isinstance(x, bool) or x is None or isinstance(x, str):
        yield path, x
    else:
        yield path, float(x)


def _same_summary(a, b, rtol):
    a = {k: v for k, v in a.items() if k not in SKIP}
    b = {k: v for k, v in b.items() if k not in SKIP}
    left, right = dict(_numbers(a)), dict(_numbers(b))
    assert left.keys() == right.keys()
    for key, x in left.items():
        y = right[key]
        if isinstance(x, float) and isinstance(y, float):
            assert math.isclose(x, y, rel_tol=rtol, abs_tol=1e-300) or (
                math.isnan(x) and math.isnan(y)), (key, x, y)
        else:
            assert x == y, (key, x, y)


@pytest.fixture(scope="module")
def paper_runs():
    scenario, path = load_scenario("paper")
    ref = simulate_scenario(scenario, path.parent, engine="reference", progress=False)
    comp = simulate_scenario(scenario, path.parent, engine="compiled", progress=False)
    return ref, comp


def test_paper_compiled_equals_reference(paper_runs):
    """Issue 14: every summary metric to 1e-9 relative and the trajectories to 1e-8 over
    the paper's 20 s with the implicit laws (measured: 1.5e-15 on q, 1.4e-12 on v)."""
    (ref, rs, _), (comp, cs, _) = paper_runs
    assert ref.metadata.engine == rs["engine"] == "reference"
    assert comp.metadata.engine == cs["engine"] == "compiled"
    assert cs["engine_reason"] is None
    assert len(ref) == len(comp) == 20001
    for name in ("t", "q", "v", "tau", "contact_force", "friction", "disturbance"):
        np.testing.assert_allclose(getattr(comp, name), getattr(ref, name), rtol=0,
                                   atol=1e-8, err_msg=name)
    assert ref.logs.keys() == comp.logs.keys()
    for name in ref.logs:
        np.testing.assert_allclose(comp.logs[name], ref.logs[name], rtol=0, atol=1e-8,
                                   err_msg=name)
    _same_summary(rs, cs, 1e-9)


def _pair(plant, law, q0, v0, t_final, **kw):
    ref = simulate(plant, law, q0, v0, t_final, engine="reference", **kw)
    comp = simulate(plant, law, q0, v0, t_final, engine="compiled", **kw)
    assert comp.metadata.engine == "compiled"
    return ref, comp


def _close(ref, comp, atol):
    for name in ("q", "v", "tau", "friction", "disturbance", "contact_force"):
        np.testing.assert_allclose(getattr(comp, name), getattr(ref, name), rtol=0,
                                   atol=atol, err_msg=name)
    for name in ref.logs:
        np.testing.assert_allclose(comp.logs[name], ref.logs[name], rtol=0, atol=atol,
                                   err_msg=name)


def test_ur5_scenario_with_noise_hold_and_sign(tmp_path):
    """examples/ur5.toml: implicit tracker with sign switching on 3 joints, the hold law
    (PD) on the wrist, Coulomb friction everywhere and a bounded-noise disturbance."""
    scenario, path = load_scenario(str(ROOT / "examples" / "ur5.toml"), ["duration=2.0"])
    b = build(scenario, path.parent)
    assert compiled_support(b.plant, b.controller) is None
    ref, comp = _pair(b.plant, b.controller, b.q0, b.v0, 2.0, dt=1e-3, control_period=1e-3)
    _close(ref, comp, 1e-8)


@pytest.mark.parametrize("sets", [
    ['controller.laws.0.switching="boundary_layer"', "controller.laws.0.boundary_layer=0.05",
     'controller.discretization="explicit"'],
    ['controller.laws.0.switching="sign"'],
    ["controller.disturbance_estimation=false"],
    ["dt=5e-4", "control_period=2e-3", "record_every=3"],
    ["plant.viscous={q1 = 0.01, d1 = 0.5}"],
])
def test_paper_variants_agree(sets):
    """Boundary layer, sign, no estimate, a control period of 4 plant steps with rows
    thinned, viscous damping: the two engines agree over 1 s."""
    scenario, path = load_scenario("paper", ["duration=1.0", *sets])
    b = build(scenario, path.parent)
    ref, comp = _pair(b.plant, b.controller, b.q0, b.v0, 1.0, dt=scenario.dt,
                      control_period=b.control_period, record_every=scenario.record_every)
    _close(ref, comp, 1e-8)


@pytest.mark.parametrize("override, sharing", [
    (None, {"same": True, "same_kin": True}),
    ("plant.overrides.link3.mass=0.27", {"same": False, "same_kin": True}),
    ("plant.overrides.q2.origin.xyz=[0.4,0.0,0.0]", {"same": False, "same_kin": False}),
])
def test_a_controller_on_the_plants_model_or_another_agrees(override, sharing):
    """The controller's model is the plant's (its mass matrix, factor and inverse serve
    the plant's step), differs in a link's mass (the plant's joint placements serve its
    CRBA and RNEA), or has a joint moved (its own placements): the engines agree."""
    scenario, path = load_scenario("paper", ["duration=1.0", *([override] if override else [])])
    b = build(scenario, path.parent)
    assert _sharing(compiled_of(b.plant.model), compiled_of(b.controller.lower().model)) \
        == sharing
    ref, comp = _pair(b.plant, b.controller, b.q0, b.v0, 1.0, dt=scenario.dt,
                      control_period=b.control_period)
    _close(ref, comp, 1e-8)


def test_waypoint_trajectory_and_pd_agree():
    model = RobotModel.scara()
    traj = Trajectory.waypoints([0.0, 0.4, 1.0], [[0.0, 0.1, 0.0], [0.3, -0.2, 0.5],
                                                   [0.1, 0.0, 0.2]])
    law = Stack([SlidingModeTracker(model, traj, joints=["q1", "q2", "q3"], mu=5.0,
                                    lam=20.0, beta=0.5, discretization="implicit"),
                 ComputedTorquePD(model, Trajectory.constant([0.2]), joints=["d1"], kp=100.0,
                                  kd=20.0)])
    ref, comp = _pair(Plant(model), law, np.zeros(4), np.zeros(4), 1.5, dt=1e-3)
    _close(ref, comp, 1e-8)


def test_divergence_is_reported_like_the_reference():
    """A PD with absurd gains at a coarse step blows up: both engines stop at the same
    step, naming the same joint, with partial results of the same length (the values
    reached differ: the blow-up amplifies rounding)."""
    model = RobotModel.scara()
    law = ComputedTorquePD(model, Trajectory.constant([1.0, 1.0, 1.0, 0.3]), kp=1e7, kd=1e4)
    errors = []
    for engine in ("reference", "compiled"):
        with pytest.raises(SimulationDiverged) as err:
            simulate(Plant(model), law, np.zeros(4), np.zeros(4), 1.0, dt=1e-3, engine=engine)
        errors.append(err.value)
    assert errors[0].time == errors[1].time and errors[0].joint == errors[1].joint
    assert str(errors[0]).split("(q=")[0] == str(errors[1]).split("(q=")[0]
    assert len(errors[0].result) == len(errors[1].result) > 0
    assert errors[1].result.metadata.engine == "compiled"


def test_unsupported_parts_fall_back_with_the_reason():
    """A trajectory of Python functions, a callable controller: auto runs the reference
    and says why; the task-space laws run compiled (issue 18)."""
    scenario, path = load_scenario(str(ROOT / "examples" / "ur5_press.toml"),
                                   ["duration=0.01"])
    _, summary, _ = simulate_scenario(scenario, path.parent, progress=False)
    assert summary["engine"] == "compiled" and summary["engine_reason"] is None
    b = build(load_scenario("paper")[0])
    assert "Python callable" in compiled_support(b.plant, lambda t, q, v: np.zeros(4))
    model = b.plant.model
    custom = Trajectory(lambda t: np.zeros(4), lambda t: np.zeros(4), lambda t: np.zeros(4))
    law = ComputedTorquePD(model, custom, kp=1.0, kd=1.0)
    assert "trajectory built from Python functions" in compiled_support(b.plant, law)


def test_cli_engine_option_and_summary(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["paper", "--duration", "0.5", "--engine", "reference", "--out", str(out),
                 "--no-replay", "--no-figures"]) == 0
    assert "engine: reference" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["engine"] == "reference" and summary["engine_reason"] is None
    with pytest.raises(SystemExit) as err:
        main(["paper", "--engine", "fast"])
    assert err.value.code == 2


def test_same_arrays_in_threads_and_batches():
    """The compiled loop releases the GIL: two threads at once give bit-identical arrays;
    a batch of samples gives the rows of the samples run one by one."""
    scenario, path = load_scenario("paper", ["duration=1.0"])
    b = build(scenario, path.parent)
    out = [None, None]

    def work(i):
        out[i] = simulate(b.plant, b.controller, b.q0, b.v0, 1.0, dt=1e-3, engine="compiled")

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert out[0].equals(out[1])
    samples = [{"index": i, "seed": 10 + i, "values": {"plant.friction.q3": 0.05 + 0.05 * i}}
               for i in range(3)]
    batch = run_batch("paper", ["duration=1.0"], samples)
    single = [run_sample("paper", ["duration=1.0"], s) for s in reversed(samples)][::-1]
    strip = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in batch]
    assert strip == [{k: v for k, v in r.items() if k != "wall_time_s"} for r in single]
    assert all(r["engine"] == "compiled" for r in batch)


def test_frame_contact_plant_agrees():
    """The paper's spring as a frame contact (paper_task_space's plant) under the paper's
    joint-space laws: compiled, with the contact force J_p^T n f, as the reference."""
    task, path = load_scenario("paper_task_space", ["duration=2.0"])
    joint, _ = load_scenario("paper", ["duration=2.0"])
    plant = build(task, path.parent).plant
    b = build(joint, path.parent)
    assert compiled_support(plant, b.controller) is None
    ref, comp = _pair(plant, b.controller, b.q0, b.v0, 2.0, dt=1e-3, control_period=1e-3)
    assert np.max(ref.contact_force) > 1.0
    _close(ref, comp, 1e-8)


def test_sweep_rows_do_not_depend_on_the_workers(tmp_path):
    """The same plan on 1 and on 2 worker processes: identical rows (the engine, batches
    and workers change nothing in the arrays a sample computes)."""
    from scara_pin.app.sweep import parse_vary, plan_sweep, run_sweep

    plan = plan_sweep("paper", [parse_vary("plant.friction.q3=uniform(0.05,0.3)")],
                      samples=5, seed=3, sets=["duration=0.5"])
    one = run_sweep(plan, tmp_path / "one", workers=1, progress=False)
    two = run_sweep(plan, tmp_path / "two", workers=2, progress=False)
    assert one == two
    assert {r["engine"] for r in one} == {"compiled"}
