"""One law, one definition (issue 18): every kernel through both engines, sample by sample.

Each law of :mod:`scara_pin.controllers` is one kernel.  Here it runs side by side in a
reference session (``law.start(T)``: the kernel called from Python with Pinocchio's mass
matrix, inverse and frame kinematics) and a compiled one (``law.start(T,
engine="compiled")``: the same kernel from numba, on the compiled dynamics), at random
states, several consecutive samples so that the implicit laws' memory (the previous
sample, the estimate) is exercised.  The torques, logs and states must agree to 1e-12:
the only difference allowed is that of the dynamics (Pinocchio's against the compiled
model's, tested to 1e-12 in test_compiled_dynamics.py).  A law written in this file (a
kernel plus its registration, as docs/own_robot.md shows) runs on both engines without
editing the package.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_pin import CoulombFriction, Law, Plant, RobotModel, UnilateralSpring, simulate
from scara_pin.control import LoweredLaw
from scara_pin.controllers import (
    ComputedTorquePD,
    HybridForceMotion,
    IntegralSlidingModeForce,
    JointLaw,
    SlidingModeTracker,
    Stack,
    SuperTwistingForce,
    SuperTwistingTracker,
    TaskPath,
    TaskSpaceForce,
    Trajectory,
    TwistingTracker,
    gains,
)
from scara_pin.engines.compiled import EngineUnsupported, compiled_support
from scara_pin.engines.registry import law_kernel
from scara_pin.jit import interpreting, jit
from scara_pin.model.frames import ContactPlane
from scara_pin.plant import BoundedNoise, Constant, FrameContact, Sinusoid

T = 1e-3
TOL = 1e-12


@pytest.fixture(scope="module")
def scara():
    return RobotModel.scara()


@pytest.fixture(scope="module")
def ur5():
    return RobotModel.from_example_robot_data("ur5")


def _traj(kind: str, n: int) -> Trajectory:
    if kind == "sinusoids":
        return Trajectory.sinusoids(np.linspace(0.1, 0.2, n), omega=1.3, phase=0.4)
    if kind == "constant":
        return Trajectory.constant(np.linspace(-0.2, 0.3, n))
    return Trajectory.waypoints([0.0, 0.004, 0.01], np.outer([0.0, 0.2, -0.1], np.ones(n)))


def _scara_laws(model: RobotModel) -> list[tuple[str, Law]]:
    laws = []
    for disc in ("explicit", "implicit"):
        for sw in ("unit_vector", "sign", "boundary_layer"):
            if disc == "implicit" and sw == "boundary_layer":
                continue
            for traj in ("sinusoids", "constant", "waypoints"):
                laws.append((f"tracker-{disc}-{sw}-{traj}", SlidingModeTracker(
                    model, _traj(traj, 3), joints=["q1", "q2", "q3"], mu=[5, 20, 30],
                    lam=40.0, beta=[0.6, 0.6, 0.7], switching=sw, boundary_layer=0.05,
                    discretization=disc)))
        laws.append((f"tracker1-{disc}", SlidingModeTracker(
            model, _traj("sinusoids", 1), joints=["q3"], mu=30, lam=40, beta=0.7,
            switching="sign", discretization=disc)))
        for sw in ("sign", "boundary_layer"):
            if disc == "implicit" and sw == "boundary_layer":
                continue
            laws.append((f"force-{disc}-{sw}", IntegralSlidingModeForce(
                model, joint="d1", k=500.0, d0=0.5, f_desired=5.0, mu=2.0, lam=10.0,
                beta=1.0, gamma=1.0, s0=0.1, switching=sw, boundary_layer=0.1,
                discretization=disc)))
        laws.append((f"task_force-{disc}", TaskSpaceForce(
            model, frame="link3", plane_point=[0, 0, 0.15], normal=[0, 0, 1], k=500.0,
            f_desired=5.0, mu=2.0, lam=10.0, beta=1.0, gamma=1.0, joints=["d1"],
            discretization=disc)))
        laws.append((f"stack-{disc}", Stack([
            SlidingModeTracker(model, _traj("sinusoids", 3), joints=["q1", "q2", "q3"],
                               mu=[5, 20, 30], lam=40.0, beta=0.6, switching="sign",
                               discretization=disc),
            IntegralSlidingModeForce(model, joint="d1", k=500.0, d0=0.5, f_desired=5.0,
                                     mu=2.0, lam=10.0, beta=1.0, gamma=1.0,
                                     discretization=disc)])))
    for disc in ("explicit", "implicit"):  # issue 22: the super-twisting laws
        for traj in ("sinusoids", "constant", "waypoints"):
            laws.append((f"super_twisting-{disc}-{traj}", SuperTwistingTracker(
                model, _traj(traj, 3), joints=["q1", "q2", "q3"], mu=[5, 20, 30],
                lambda1=[150.0, 250.0, 600.0], lambda2=[5600.0, 15500.0, 9e4],
                discretization=disc)))
        laws.append((f"super_twisting_force-{disc}", SuperTwistingForce(
            model, joint="d1", k=500.0, d0=0.5, f_desired=5.0, mu=2.0, lambda1=10.0,
            lambda2=100.0, gamma=1.0, s0=0.1, discretization=disc)))
        st = SuperTwistingTracker(model, _traj("sinusoids", 3), joints=["q1", "q2", "q3"],
                                  mu=[5, 20, 30], lambda1=150.0, lambda2=5600.0,
                                  discretization=disc)
        laws.append((f"stack-super_twisting-{disc}", Stack([st, SuperTwistingForce(
            model, joint="d1", k=500.0, d0=0.5, f_desired=5.0, mu=2.0, lambda1=10.0,
            lambda2=100.0, gamma=1.0, discretization=disc)])))
        laws.append((f"stack-mixed-{disc}", Stack([st, IntegralSlidingModeForce(
            model, joint="d1", k=500.0, d0=0.5, f_desired=5.0, mu=2.0, lam=10.0, beta=1.0,
            gamma=1.0, discretization=disc)])))
    for disc in ("explicit", "implicit"):  # issue 22: the twisting law
        laws.append((f"twisting-{disc}", TwistingTracker(
            model, _traj("sinusoids", 3), joints=["q1", "q2", "q3"], r1=[80.0, 200.0, 7e4],
            r2=[40.0, 100.0, 3.5e4], discretization=disc)))
    laws.append(("pd", ComputedTorquePD(model, _traj("waypoints", 4), kp=100.0, kd=20.0)))
    return laws


def _ur5_laws(model: RobotModel) -> list[tuple[str, Law]]:
    plane = ContactPlane([0.0, 0.0, 0.3], [0.0, 0.0, 1.0])
    paths = {"circle": TaskPath.circle(plane, [0.4, 0.1, 0.3], 0.05, 0.5),
             "line": TaskPath.line(plane, [0.4, 0.1, 0.3], [0.45, 0.0, 0.3], 0.008),
             "fixed": TaskPath.fixed(plane, [0.4, 0.1, 0.3])}
    laws = []
    for disc in ("explicit", "implicit"):
        for name, path in paths.items():
            for orient in ("full", "normal", "none"):
                laws.append((f"hybrid-{disc}-{name}-{orient}", HybridForceMotion(
                    model, frame="tool0", plane_point=plane.point, normal=plane.normal,
                    k=5000.0, f_desired=10.0, path=path, mu=20.0, lam=20.0, beta=0.5,
                    force_mu=5.0, force_lam=20.0, force_beta=1.0, force_gamma=2.0,
                    orientation=orient, discretization=disc,
                    switching="sign" if orient == "normal" else "unit_vector")))
        laws.append((f"task_force_all-{disc}", TaskSpaceForce(
            model, frame="tool0", plane_point=plane.point, normal=plane.normal, k=5000.0,
            f_desired=10.0, mu=5.0, lam=20.0, beta=1.0, gamma=2.0, discretization=disc)))
    return laws


#: A well-conditioned UR5 posture (tool above the table, wrist bent): the task-space laws
#: are tested around it, away from the singular configurations they refuse.
UR5_POSTURE = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])


def _states(model: RobotModel, seed: int, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        if model.nq == UR5_POSTURE.shape[0]:
            q = UR5_POSTURE + rng.uniform(-0.15, 0.15, model.nq)
        else:
            lo, hi = model.position_limits
            lo = np.where(np.isfinite(lo), lo, -math.pi)
            hi = np.where(np.isfinite(hi), hi, math.pi)
            q = lo + (hi - lo) * rng.uniform(0.2, 0.8, model.nq)
        out.append((q, rng.normal(0.0, 0.3, model.nv)))
    return out


def _close(a: np.ndarray, b: np.ndarray, what: str) -> None:
    """Agreement to TOL relative to the vector's scale (at least 1)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert np.array_equal(np.isnan(a), np.isnan(b)), f"{what}: NaN in one engine only"
    ok = ~np.isnan(a)
    scale = max(1.0, float(np.max(np.abs(a[ok]), initial=0.0)))
    err = float(np.max(np.abs(a[ok] - b[ok]), initial=0.0)) / scale
    assert err <= TOL, f"{what}: {err:.3g} relative to {scale:.3g}"


def _side_by_side(law: Law, model: RobotModel, seed: int) -> None:
    """Reference, compiled and interpreted sessions of ``law`` over the same samples."""
    ref = law.start(T)
    comp = law.start(T, engine="compiled")
    with interpreting():  # the kernels as their Python source (scara_pin.jit)
        interp = law.start(T)
    for k, (q, v) in enumerate(_states(model, seed, 6)):
        t = k * T
        tau_r = ref(t, q, v)
        tau_c = comp(t, q, v)
        with interpreting():
            tau_i = interp(t, q, v)
        _close(tau_r, tau_c, f"tau at sample {k}")
        _close(tau_r, tau_i, f"interpreted tau at sample {k}")
        for name in ref.log:
            _close(ref.log[name], comp.log[name], f"log {name} at sample {k}")
            _close(ref.log[name], interp.log[name], f"interpreted log {name} at sample {k}")
    states = [getattr(s.state, "children", None) or (s.state,) for s in (ref, comp, interp)]
    for sr, sc, si in zip(*states, strict=True):
        for name in sr:
            _close(sr[name], sc[name], f"state {name}")
            _close(sr[name], si[name], f"interpreted state {name}")


@pytest.mark.parametrize("index", range(len(_scara_laws(RobotModel.scara()))))
def test_every_scara_kernel_agrees_on_both_engines(scara, index):
    _, law = _scara_laws(scara)[index]
    _side_by_side(law, scara, seed=index)


@pytest.mark.parametrize("index", range(20))
def test_every_task_space_kernel_agrees_on_both_engines(ur5, index):
    laws = _ur5_laws(ur5)
    _, law = laws[index]
    _side_by_side(law, ur5, seed=100 + index)


@pytest.mark.parametrize("kind", ["super_twisting", "twisting"])
@pytest.mark.parametrize("disc", ["explicit", "implicit"])
def test_the_second_order_laws_on_a_coupled_arm_agree_on_both_engines(ur5, disc, kind):
    """Issue 22 on the UR5: joints 2-4 coupled to the others, so the law scales its input
    by the Schur complement W_J (seen_inertia_kernel), in both engines alike."""
    traj, joints = Trajectory.constant(UR5_POSTURE[1:4]), list(ur5.joint_names[1:4])
    law = (SuperTwistingTracker(ur5, traj, joints=joints, mu=10.0, lambda1=30.0,
                                lambda2=300.0, discretization=disc) if kind == "super_twisting"
           else TwistingTracker(ur5, traj, joints=joints, r1=30.0, r2=10.0,
                                discretization=disc))
    _side_by_side(law, ur5, seed=200)


def test_the_comparison_can_fail(scara):
    """A kernel fed another model's mass matrix is caught by the same check."""
    law = SlidingModeTracker(scara, _traj("sinusoids", 3), joints=["q1", "q2", "q3"],
                             mu=5.0, lam=40.0, beta=0.6, discretization="implicit")
    heavier = RobotModel.scara(overrides={"link2.mass": 2.0})
    other = SlidingModeTracker(heavier, _traj("sinusoids", 3), joints=["q1", "q2", "q3"],
                               mu=5.0, lam=40.0, beta=0.6, discretization="implicit")
    ref, comp = law.start(T), other.start(T, engine="compiled")
    q, v = _states(scara, 0, 1)[0]
    ref(0.0, q, v)
    comp(0.0, q, v)
    with pytest.raises(AssertionError, match="tau"):
        _close(ref(T, q, v), comp(T, q, v), "tau")


# ----------------------------------------------------------------- a law of this file
@law_kernel
@jit
def integral_pd_kernel(t, T, q, v, M, Minv, ref, frame, p, ip, st, so, log, lo, work, a,
                       extra):  # pragma: no cover - compiled
    """``a_J = -kp e - kd v - ki int e``, the integral in the state ``integral``."""
    n = ip[0]
    for i in range(n):
        j = ip[1 + i]
        e = q[j] - ref[0, i]
        st[so[0] + i] += T * e
        a[j] += -p[0] * e - p[1] * v[j] - p[2] * st[so[0] + i]
        log[lo[0] + i] = st[so[0] + i]
    return 0


class IntegralPD(JointLaw):
    """Computed torque with integral action: the guide's example of a law of one's own."""

    def __init__(self, model, trajectory, *, kp, kd, ki):
        super().__init__(model, None)
        self.trajectory = trajectory
        self.gains = np.concatenate([gains(kp, 1, "kp"), gains(kd, 1, "kd"),
                                     gains(ki, 1, "ki")])
        self.state_shapes = {"integral": (self.n,)}
        self.log_shapes = {"integral": (self.n,)}

    def lower_law(self) -> LoweredLaw:
        return LoweredLaw(self, integral_pd_kernel, self.joint_idx,
                          self.gains, np.concatenate([[self.n], self.joint_idx]),
                          reference=self.trajectory,
                          compiled_reference=self.trajectory.lower())


def test_a_law_written_outside_the_package_runs_on_both_engines(scara):
    law = IntegralPD(scara, Trajectory.constant([0.3, -0.2, 0.1, 0.05]), kp=400.0, kd=40.0,
                     ki=200.0)
    plant = Plant(scara, CoulombFriction(alpha=0.2))
    assert compiled_support(plant, law) is None
    q0, v0 = np.zeros(4), np.zeros(4)
    runs = {e: simulate(plant, law, q0, v0, 1.0, dt=1e-3, engine=e)
            for e in ("reference", "compiled")}
    assert runs["compiled"].metadata.engine == "compiled"
    np.testing.assert_allclose(runs["compiled"].q, runs["reference"].q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(runs["compiled"].logs["integral"],
                               runs["reference"].logs["integral"], rtol=0, atol=1e-10)
    assert np.all(np.abs(runs["compiled"].logs["integral"][-1]) > 0.0)  # the state acted


def test_a_trajectory_of_functions_is_never_compiled_as_its_label(scara):
    """Issue 18: a custom trajectory labelled 'constant 0' that holds 0.3 rad."""
    hold = np.full(4, 0.3)
    traj = Trajectory(lambda t: hold, lambda t: np.zeros(4), lambda t: np.zeros(4),
                      description={"type": "constant", "values": [0, 0, 0, 0]})
    law = ComputedTorquePD(scara, traj, kp=400.0, kd=40.0)
    plant = Plant(scara)
    reason = compiled_support(plant, law)
    assert reason is not None and "Python functions" in reason
    with pytest.raises(EngineUnsupported, match="Python functions"):
        simulate(plant, law, np.zeros(4), np.zeros(4), 0.3, dt=1e-3, engine="compiled")
    run = simulate(plant, law, np.zeros(4), np.zeros(4), 0.3, dt=1e-3, engine="auto")
    assert run.metadata.engine == "reference"
    assert run.q[-1] == pytest.approx(hold, abs=0.05)  # it tracks 0.3, not the label's 0


def test_plant_terms_agree_on_both_engines(scara):
    """Every signal kind, a joint spring and a frame contact: the plant's kernels."""
    plant = Plant(scara, CoulombFriction(alpha=[0.2, 0.1, 0.1, 0.1], viscous=0.01),
                  contacts=[UnilateralSpring("d1", 500.0, 0.05),
                            FrameContact("link3", 800.0, [0, 0, 0.62], [0, 0, 1],
                                         damping=2.0)],
                  disturbance={"q1": Sinusoid(0.3, 2.0, 0.1, 0.05), "q2": Constant(0.2),
                               "d1": BoundedNoise(0.5, seed=3, period=0.01)})
    law = ComputedTorquePD(scara, Trajectory.constant([0.2, 0.1, -0.1, 0.2]), kp=100.0,
                           kd=20.0)
    q0, v0 = np.zeros(4), np.zeros(4)
    runs = {e: simulate(plant, law, q0, v0, 0.5, dt=5e-4, engine=e)
            for e in ("reference", "compiled", "interpreted")}
    r, c, i = runs["reference"], runs["compiled"], runs["interpreted"]
    assert np.max(c.contact_force) > 0.0
    for name in ("disturbance", "contact_force", "friction", "q", "v"):
        np.testing.assert_allclose(getattr(c, name), getattr(r, name), rtol=0, atol=1e-9,
                                   err_msg=name)
        np.testing.assert_allclose(getattr(i, name), getattr(r, name), rtol=0, atol=1e-12,
                                   err_msg=f"interpreted {name}")


def test_compiled_session_refuses_a_law_without_kernel(scara):
    class Zero(Law):
        def output(self, t, q, v, state, log):
            return np.zeros(4)

    with pytest.raises(EngineUnsupported, match="no kernel"):
        Zero().start(1e-3, engine="compiled")


def test_the_mujoco_example_holds_the_paper_objectives():
    """examples/mujoco_plant.py: the compiled session driving MuJoCo's SCARA."""
    import subprocess
    import sys
    from pathlib import Path

    pytest.importorskip("mujoco")
    root = Path(__file__).resolve().parent.parent
    out = subprocess.run([sys.executable, str(root / "examples" / "mujoco_plant.py")],
                         capture_output=True, text=True, timeout=300, cwd=root)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "objectives held" in out.stdout


@pytest.mark.parametrize("seed", [-1, 1.5, "3", True])
def test_a_noise_seed_that_is_not_a_whole_number_is_named(seed):
    from scara_pin import ModelError

    with pytest.raises(ModelError, match=r"BoundedNoise seed=.*expected a whole number >= 0"):
        BoundedNoise(0.1, seed=seed)


def test_code_digest_follows_every_source_file(tmp_path):
    """The loop's file name hashes the package's files: numba checks only the loop's own
    file before it loads a cached loop, which holds the code of all it calls."""
    from scara_pin.engines import registry

    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "sub" / "b.py").write_text("y = 2\n")
    before = registry.code_digest([pkg])
    registry._CODE_DIGESTS.clear()
    (pkg / "sub" / "b.py").write_text("y = 3\n")  # a solver deep in the package changed
    changed = registry.code_digest([pkg])
    registry._CODE_DIGESTS.clear()
    (pkg / "sub" / "c.py").write_text("")
    added = registry.code_digest([pkg])
    registry._CODE_DIGESTS.clear()
    assert len({before, changed, added}) == 3


def test_the_loop_is_another_when_the_package_code_is(monkeypatch, scara):
    from scara_pin.engines import registry
    from scara_pin.engines.compiled import ControllerArrays, PlantArrays

    law = SlidingModeTracker(scara, Trajectory.constant([0.1, 0.2, 0.3, 0.4]), mu=5.0,
                             lam=40.0, beta=0.6)
    kernels = [law.lower_law().kernel]
    fields = {"C": ControllerArrays._fields, "P": PlantArrays._fields}
    first = registry.loop_module(kernels, [], fields)
    assert registry.loop_module(kernels, [], fields) is first
    monkeypatch.setattr(registry, "_BY_KERNELS", {})
    monkeypatch.setattr(registry, "code_digest", lambda folders: "another version")
    other = registry.loop_module(kernels, [], fields)
    assert other.__file__ != first.__file__
