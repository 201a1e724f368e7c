"""The plant's straight-line dynamics in the closed loop (scara_pin.engines.straight_line).

The kernel is the generic ``crba_nle_into`` traced with the robot's structure folded in
(tests/test_compiled_dynamics.py holds the trace to the generic kernel's numbers); here:
the C function it is compiled to, called by address, gives those numbers too; it is
keyed by the structure only (what a sweep varies is read at run time); and a closed
loop that calls it gives every array of the run the generic kernel gives, bit for bit.
"""

from __future__ import annotations

import importlib

import numpy as np
import pinocchio as pin
import pytest

from scara_pin import RobotModel
from scara_pin.app.build import build
from scara_pin.app.scenario import load_scenario
from scara_pin.engines import compiled_model as cmodel
from scara_pin.engines import dynamics as cd
from scara_pin.engines import straight_line as sl
from scara_pin.jit import call_address


@pytest.fixture(autouse=True)
def _own_cache(tmp_path, monkeypatch):
    """Each test builds its kernels in a folder of its own (nothing found from before;
    the loops stay in the shared cache, compiled once for the suite)."""
    monkeypatch.setattr(sl, "_folder", lambda: tmp_path / "dynamics")
    monkeypatch.setattr(sl, "_ADDRESSES", {})
    monkeypatch.setattr(sl, "_BY_MODEL", type(sl._BY_MODEL)())


def _arrays(cm, rng):
    jint, jreal, grav, arm = cm.arrays
    nv = len(arm)
    return (jint, jreal, grav, arm, rng.uniform(-3.0, 3.0, nv), rng.uniform(-2.0, 2.0, nv))


def test_the_kernel_called_by_address_gives_the_generic_kernels_numbers():
    base = RobotModel.scara().pin_model
    heavier = pin.Model(base)
    heavier.inertias[2] = pin.Inertia(0.7, np.array([0.1, 0.02, -0.01]),
                                      np.diag([2e-3, 3e-3, 4e-3]))
    heavier.jointPlacements[3].translation = np.array([0.2, -0.05, 0.1])
    cm, cm_heavy = cmodel.compile_model(base), cmodel.compile_model(heavier)
    # a link's mass and a placement's translation are read at run time: one kernel
    assert sl.structure_key(cm) == sl.structure_key(cm_heavy)
    assert not sl.dynamics_cached(cm)
    assert sl.dynamics_address(cm) == 0  # not built, not asked to build: the generic one
    address = sl.dynamics_address(cm, build=True)
    assert address != 0 and sl.dynamics_cached(cm)
    assert sl.dynamics_address(cm_heavy) == address
    rng = np.random.default_rng(5)
    cols = [*range(cmodel._W_R, cmodel._W_R + 9), *range(cmodel._W_P, cmodel._W_P + 3)]
    for model in (cm, cm_heavy):
        for _ in range(50):
            jint, jreal, grav, arm, q, v = _arrays(model, rng)
            nv = len(arm)
            M1, n1, ws1 = np.empty((nv, nv)), np.empty(nv), model.workspace()
            M2, n2 = np.full((nv, nv), np.nan), np.full(nv, np.nan)
            ws2 = np.full(model.workspace().shape, np.nan)
            cd.crba_nle_into(jint, jreal, grav, arm, q, v, M1, n1, ws1)
            call_address(address, (jreal, arm, q, v, M2, n2, ws2))
            assert M2.tobytes() == M1.tobytes() and n2.tobytes() == n1.tobytes()
            assert ws2[1:, cols].tobytes() == ws1[1:, cols].tobytes()


def test_another_axis_or_rotation_is_another_kernel():
    base = RobotModel.scara().pin_model
    cm = cmodel.compile_model(base)
    tilted = pin.Model(base)
    tilted.jointPlacements[2].rotation = pin.utils.rotate("x", 0.1)
    cm_tilted = cmodel.compile_model(tilted)
    assert sl.structure_key(cm_tilted) != sl.structure_key(cm)
    a, b = sl.dynamics_address(cm, build=True), sl.dynamics_address(cm_tilted, build=True)
    assert a and b and a != b
    rng = np.random.default_rng(6)
    jint, jreal, grav, arm, q, v = _arrays(cm_tilted, rng)
    nv = len(arm)
    M1, n1, M2, n2 = np.empty((nv, nv)), np.empty(nv), np.empty((nv, nv)), np.empty(nv)
    cd.crba_nle_into(jint, jreal, grav, arm, q, v, M1, n1, cm_tilted.workspace())
    call_address(b, (jreal, arm, q, v, M2, n2, cm_tilted.workspace()))
    np.testing.assert_array_equal(M2, M1)
    call_address(a, (jreal, arm, q, v, M2, n2, cm_tilted.workspace()))  # the upright one
    assert not np.array_equal(M2, M1)  # the rotation is folded in: the check can tell


def test_call_address_refuses_what_it_cannot_pass():
    cm = cmodel.compile_model(RobotModel.scara().pin_model)
    address = sl.dynamics_address(cm, build=True)
    jreal, arm = cm.arrays[1], cm.arrays[3]
    ok = (jreal, arm, np.zeros(4), np.zeros(4), np.zeros((4, 4)), np.zeros(4),
          cm.workspace())
    with pytest.raises(TypeError, match=r"arrays\[2\]"):
        call_address(address, (jreal, arm, np.zeros(4, dtype=np.float32), *ok[3:]))
    with pytest.raises(TypeError, match=r"arrays\[4\]"):
        call_address(address, (*ok[:4], np.zeros((4, 4)).T, *ok[5:]))
    with pytest.raises(ValueError, match="address 0"):
        call_address(0, ok)


@pytest.mark.parametrize("plant_mass", [None, 0.4])
def test_the_closed_loop_gives_the_generic_kernels_run_bit_for_bit(monkeypatch, plant_mass):
    """The paper's run (2 s) and one whose plant alone has another link-3 mass (the
    controller then copies the plant's joint placements, which the kernel writes)."""
    compiled = importlib.import_module("scara_pin.engines.compiled")
    sim = importlib.import_module("scara_pin.simulate")
    sets = ["duration=2.0"]
    if plant_mass is not None:
        sets.append(f"plant.overrides.link3.mass={plant_mass}")
    scenario, path = load_scenario("paper", sets)
    b = build(scenario, path.parent)

    def run():
        return sim.simulate(b.plant, b.controller, b.q0, b.v0, scenario.duration,
                            dt=scenario.dt, control_period=b.control_period,
                            engine="compiled")

    cm = cmodel.compiled_of(b.plant.model)
    assert sl.dynamics_address(cm, build=True) != 0
    assert compiled.plant_arrays(b.plant, 1.0).dyn[0] != 0  # what the run below gets
    fast = run()
    seen = []

    def generic_arrays(plant, t_final, dynamics="cached"):
        pa = compiled.plant_arrays(plant, t_final, "generic")
        seen.append(int(pa.dyn[0]))
        return pa

    monkeypatch.setattr(sim, "plant_arrays", generic_arrays)
    generic = run()
    assert seen == [0], seen
    assert fast.metadata.engine == generic.metadata.engine == "compiled"
    for name in ("t", "q", "v", "tau", "contact_force", "friction", "disturbance"):
        a, g = getattr(fast, name), getattr(generic, name)
        assert a.shape == g.shape and a.tobytes() == g.tobytes(), name
    for name, arr in fast.logs.items():
        assert arr.tobytes() == generic.logs[name].tobytes(), name


def test_plant_arrays_names_an_unknown_dynamics_choice():
    compiled = importlib.import_module("scara_pin.engines.compiled")
    scenario, path = load_scenario("paper", ["duration=0.01"])
    b = build(scenario, path.parent)
    with pytest.raises(ValueError, match=r"dynamics='fast'; expected 'cached', 'build' or "
                                         r"'generic'"):
        compiled.plant_arrays(b.plant, 1.0, "fast")
    assert compiled.plant_arrays(b.plant, 1.0, "generic").dyn.tolist() == [0]
