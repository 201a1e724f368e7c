"""The controller protocol (scara_pin.control): who owns a run's state, logs and period.

Every test here fails if a law keeps per-run memory on itself, if simulate does not own
the logs, or if the period can be given twice.
"""

from __future__ import annotations

import concurrent.futures as cf
import math

import numpy as np
import pytest

from scara_pin import (
    CoulombFriction,
    Law,
    Plant,
    RobotModel,
    ScaraPinError,
    Sinusoid,
    StepSizeError,
    UnilateralSpring,
    simulate,
)
from scara_pin.controllers import (
    ComputedTorquePD,
    IntegralSlidingModeForce,
    SlidingModeTracker,
    Stack,
    Trajectory,
)

Q0 = np.array([math.pi / 4] * 3 + [0.0])
V0 = np.zeros(4)
T = 1e-3


@pytest.fixture(scope="module")
def scara():
    return RobotModel.scara()


def paper_plant(model):
    """Section IV of the paper: friction, spring, disturbances."""
    return Plant(model, CoulombFriction([0.2, 0.1, 0.1, 0.1]),
                 [UnilateralSpring("d1", 500.0, 0.5)],
                 {"q1": Sinusoid(0.3), "q2": Sinusoid(0.4, phase=math.pi / 2),
                  "q3": Sinusoid(0.4), "d1": Sinusoid(0.2)})


def tracker(model, **kw):
    kw.setdefault("discretization", "implicit")
    return SlidingModeTracker(
        model, Trajectory.sinusoids([0.1, 0.2, 0.1], phase=[0.0, math.pi / 2, 0.0]),
        joints=["q1", "q2", "q3"], mu=[5, 20, 30], lam=40, beta=[0.6, 0.6, 0.7],
        switching="sign", **kw)


def force(model, **kw):
    kw.setdefault("discretization", "implicit")
    return IntegralSlidingModeForce(model, joint="d1", k=500, d0=0.5, f_desired=5, mu=2,
                                    lam=10, beta=1, gamma=1, s0=0.1, **kw)


def run(plant, ctrl, duration=0.5, **kw):
    return simulate(plant, ctrl, Q0, V0, duration, dt=T, **kw)


def test_a_plain_function_is_a_controller(scara):
    plant = paper_plant(scara)
    g = scara.gravity(Q0)
    calls = []

    def hold(t, q, v):
        calls.append(t)
        return g - 2.0 * v

    res = run(plant, hold, 0.1, control_period=2 * T)
    assert len(calls) == 51  # t = 0, 0.002, ..., 0.1: sampled, held in between
    assert res.logs == {}
    assert np.array_equal(res.tau[0], g)
    with pytest.raises(ScaraPinError, match=r"controller is a int; expected a callable"):
        run(plant, 3)


def test_a_law_in_two_stacks_and_consecutive_runs_logs_like_a_fresh_run(scara):
    plant = paper_plant(scara)
    fresh = run(plant, Stack([tracker(scara), force(scara)]))
    shared = tracker(scara)
    first = Stack([shared, force(scara)])
    second = Stack([shared, force(scara)])  # the same tracker in another stack
    results = [run(plant, first), run(plant, second), run(plant, first), run(plant, shared)]
    for res in results[:3]:
        assert res.equals(fresh)  # every array, the logs included, bit for bit
        assert not np.isnan(res["s"]).any() and not np.isnan(res["xi"]).any()
    alone = results[3]  # the tracker alone logs its own joints only
    assert np.array_equal(alone["s"][:, :3], run(plant, tracker(scara))["s"][:, :3])
    assert np.isnan(alone["s"][:, 3]).all()


def test_runs_at_once_in_threads_equal_runs_one_after_the_other(scara):
    plant_args = scara
    law = Stack([tracker(scara), force(scara)])
    expected = run(paper_plant(plant_args), law)
    with cf.ThreadPoolExecutor(2) as pool:  # one law object, two runs at the same time
        outs = list(pool.map(lambda _: run(paper_plant(plant_args), law), range(4)))
    assert all(o.equals(expected) for o in outs)


def test_the_period_is_given_once(scara):
    plant = paper_plant(scara)
    counted = []

    class Counting(Plant):
        def step(self, *args):
            counted.append(1)
            return super().step(*args)

    built_for = tracker(scara, sample_time=1e-3)
    with pytest.raises(StepSizeError, match=r"built for a period of 0\.001 s but the run's "
                                            r"control_period is 0\.002 s"):
        simulate(Counting(scara), built_for, Q0, V0, 0.1, dt=T, control_period=2e-3)
    assert counted == []  # refused before the first step
    # a law built for a period runs at it when the run gives none ...
    own = run(plant, built_for, 0.2)
    assert own.metadata.control_period == 1e-3
    # ... and an implicit law built without one takes the run's: the same numbers
    taken = run(plant, tracker(scara), 0.2, control_period=1e-3)
    assert taken.equals(own)
    slower = run(plant, tracker(scara), 0.2, control_period=2e-3)
    assert not slower.equals(own)
    with pytest.raises(ScaraPinError, match=r"different periods \[0\.001, 0\.002\]"):
        Stack([tracker(scara, sample_time=1e-3), force(scara, sample_time=2e-3)])


def test_implicit_laws_estimate_the_disturbance_by_default(scara):
    assert tracker(scara).disturbance_estimation is True
    assert force(scara).disturbance_estimation is True
    assert tracker(scara, discretization="explicit").disturbance_estimation is False
    plant = paper_plant(scara)
    default = run(plant, tracker(scara), 2.0)
    off = run(plant, tracker(scara, disturbance_estimation=False), 2.0)
    steady = default.t >= 1.0
    err = lambda r: np.max(np.abs(r.q[steady, :3] - r["q_des"][steady, :3]))  # noqa: E731
    assert err(default) < 0.2 * err(off), (err(default), err(off))


def test_each_consumer_owns_its_pinocchio_workspace(scara):
    plant = paper_plant(scara)
    law = Stack([tracker(scara), force(scara)])
    runs = [law.start(T), law.start(T), tracker(scara).start(T)]
    for r in runs:
        r(0.0, np.array([0.1, 0.2, 0.3, 0.0]), np.zeros(4))
    datas = [r.state.runner[0].data for r in runs]  # each run's reference controller's
    assert len({id(d) for d in datas}) == len(datas)
    assert all(d is not scara.pin_data for d in datas)
    assert plant._pin[1] is not scara.pin_data


def test_a_session_in_your_own_loop_gives_simulates_torques(scara):
    plant = paper_plant(scara)
    law = Stack([tracker(scara), force(scara)])
    ref = run(plant, law, 0.3)
    session = law.start(T)
    q, v = Q0.copy(), V0.copy()
    plant.reset()
    for k in range(len(ref) - 1):
        t = ref.t[k]
        tau = session(t, q, v)
        assert np.array_equal(tau, ref.tau[k])
        assert np.array_equal(session.log["s"], ref["s"][k], equal_nan=True)
        q, v, *_ = plant.step(t, q, v, tau, T)


def test_a_user_law_with_declared_state_and_logs(scara):
    """The law of the docstring of scara_pin.control, in a few lines."""

    class IntegralAction(Law):
        def __init__(self, nv, ki):
            self.ki = ki
            self.state_shapes = {"integral": (nv,)}
            self.log_shapes = {"integral": (nv,)}

        def output(self, t, q, v, state, log):
            state["integral"] += state.period * -q
            log["integral"][:] = state["integral"]
            return self.ki * state["integral"]

    law = IntegralAction(4, 0.01)
    plant = Plant(scara)
    a = simulate(plant, law, Q0, V0, 0.05, dt=1e-4, control_period=1e-3)
    b = simulate(plant, law, Q0, V0, 0.05, dt=1e-4, control_period=1e-3)
    assert a.equals(b)  # the integral starts from zero in every run
    integral = a["integral"]
    assert integral.shape == (len(a), 4)
    # the first sample adds -T q0; the log is held between samples (10 steps each)
    assert np.allclose(integral[0], -1e-3 * Q0) and np.array_equal(integral[9], integral[0])
    assert not np.array_equal(integral[10], integral[0])


def test_calling_a_law_directly_has_no_memory(scara):
    law = force(scara, discretization="explicit")
    q = np.array([0.0, 0.0, 0.0, 0.52])
    v = np.array([0.0, 0.0, 0.0, 0.05])
    first = law(0.0, q, v)
    assert np.array_equal(law(0.5, q, v), first)  # s4 = s0 at every fresh start
    session = law.start()
    session(0.0, q, v)
    assert not np.array_equal(session(0.5, q, v), first)  # the session integrates
    pd = ComputedTorquePD(scara, Trajectory.constant([0.0] * 4), kp=1.0, kd=1.0)
    assert np.array_equal(pd(0.0, list(q), list(v)), pd(0.0, q, v))  # lists are vectors


def test_the_write_your_own_controller_guide_runs(scara):
    """docs/own_robot.md section 7, executed as written (on the SCARA)."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "own_robot.md").read_text()
    section = text[text.index("## 7. Write your own controller"):text.index("## 8.")]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 2
    env = {"model": scara, "plant": Plant(scara), "q0": Q0.copy(), "v0": V0.copy(),
           "simulate": simulate}
    exec(blocks[0], env)
    assert env["result"].success and env["result"].logs == {}
    exec(blocks[1], env)
    res = env["result"]
    assert res["e"].shape == (len(res), 4)
    assert np.max(np.abs(res["e"][-1])) < np.max(np.abs(res["e"][0])) + 1e-12


def test_the_guide_s_compiled_law_runs_on_both_engines(scara, tmp_path):
    """docs/own_robot.md section 8, written to a file of its own and imported: a law of
    one's own (a kernel and its registration) runs compiled without editing the package."""
    import importlib.util
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "own_robot.md").read_text()
    section = text[text.index("## 8."):text.index("## 9.")]
    (block,) = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    path = tmp_path / "my_guide_law.py"
    path.write_text(block)
    spec = importlib.util.spec_from_file_location("my_guide_law", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    law = mod.IntegralPD(scara, mod.Trajectory.constant([0.3, -0.2, 0.1, 0.05]), kp=400.0,
                         kd=40.0, ki=200.0)
    plant = Plant(scara)
    runs = {e: simulate(plant, law, Q0, V0, 0.5, dt=1e-3, engine=e)
            for e in ("reference", "compiled")}
    assert runs["compiled"].metadata.engine == "compiled"
    np.testing.assert_allclose(runs["compiled"].q, runs["reference"].q, rtol=0, atol=1e-10)
    assert np.all(np.abs(runs["compiled"]["integral"][-1]) > 0.0)
