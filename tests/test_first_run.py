"""A first run that compiles nothing, a background compilation, and a light start-up.

* the ``"interpreted"`` engine runs the kernels as Python: a process with an empty numba
  cache compiles nothing, and its results are the reference engine's;
* ``scara-pin run`` with a loop not built yet runs interpreted, compiles the loop in a
  background process, and the next run is compiled;
* ``scara-pin --version`` and ``COMMAND --help`` import none of numpy, Pinocchio, numba.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from scara_pin import simulate
from scara_pin.app.build import build
from scara_pin.app.scenario import load_scenario
from scara_pin.jit import current, interpreted, interpreting
from scara_pin.solvers.setvalued import coulomb_step, sgn_kernel

HEAVY = ("numpy", "pinocchio", "numba", "matplotlib", "scipy", "meshcat")


def _env(tmp_path: Path, background: bool) -> dict[str, str]:
    env = dict(os.environ)
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba")
    env["SCARA_PIN_CACHE_DIR"] = str(tmp_path / "loops")
    env["SCARA_PIN_BACKGROUND_COMPILE"] = "1" if background else "0"
    return env


def test_interpreted_kernel_is_the_python_source_with_interpreted_callees():
    py = interpreted(sgn_kernel)
    assert py is interpreted(sgn_kernel)  # one function per kernel
    assert py.__code__ is sgn_kernel.py_func.__code__
    assert not hasattr(py, "overloads")
    # the kernels it calls are interpreted too, not numba's dispatchers
    called = [v for k, v in py.__globals__.items() if k in sgn_kernel.py_func.__code__.co_names]
    assert called and not any(hasattr(v, "overloads") for v in called)
    assert current(coulomb_step) is coulomb_step
    with interpreting():
        assert current(coulomb_step) is interpreted(coulomb_step)
    assert current(coulomb_step) is coulomb_step
    assert interpreted(len) is len  # not compiled: unchanged


def test_interpreted_engine_compiles_nothing_in_a_fresh_process(tmp_path):
    """Empty numba cache, a paper run on the interpreted engine: no compilation event."""
    script = textwrap.dedent("""
        import json, sys
        from numba.core import event
        compiled = []
        class Listen(event.Listener):
            def on_start(self, ev):
                compiled.append(ev.data["dispatcher"].py_func.__qualname__)
            def on_end(self, ev):
                pass
        event.register("numba:compile", Listen())
        from scara_pin import simulate
        from scara_pin.app.build import build
        from scara_pin.app.scenario import load_scenario
        scenario, path = load_scenario("paper", ["duration=0.05"])
        b = build(scenario, path.parent)  # its one-off kernel calls interpreted too
        r = simulate(b.plant, b.controller, b.q0, b.v0, 0.05, dt=scenario.dt,
                     control_period=b.control_period, engine="interpreted")
        print(json.dumps({"compiled": compiled, "engine": r.metadata.engine,
                          "rows": int(r.t.shape[0]),
                          "numba_started": "numba.np.arraymath" in sys.modules}))
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         env=_env(tmp_path, background=False), timeout=300, check=True)
    said = json.loads(out.stdout.strip().splitlines()[-1])
    assert said["engine"] == "interpreted" and said["rows"] == 51
    assert said["compiled"] == [] and not said["numba_started"]


def test_interpreted_engine_gives_the_reference_results():
    scenario, path = load_scenario("paper", ["duration=0.3"])
    runs = {}
    for engine in ("reference", "interpreted"):
        b = build(scenario, path.parent)
        runs[engine] = simulate(b.plant, b.controller, b.q0, b.v0, 0.3, dt=scenario.dt,
                                control_period=b.control_period, engine=engine)
    ref, interp = runs["reference"], runs["interpreted"]
    assert interp.metadata.engine == "interpreted" and ref.metadata.engine == "reference"
    for name in ("q", "v", "tau", "contact_force", "friction"):
        a, b = getattr(ref, name), getattr(interp, name)
        scale = max(1.0, float(np.max(np.abs(a))))
        assert np.max(np.abs(a - b)) <= 1e-12 * scale, name
    for name, log in ref.logs.items():
        np.testing.assert_allclose(interp.logs[name], log, rtol=0, atol=1e-12, err_msg=name)


def test_background_compilation_then_a_compiled_run(tmp_path):
    """First run interpreted + compiling behind; once done, the same run is compiled."""
    env = _env(tmp_path, background=True)
    cmd = [sys.executable, "-m", "scara_pin.app.cli", "run", "paper", "--set",
           "duration=0.05", "--no-figures", "--no-replay", "--quiet"]
    first = subprocess.run([*cmd, "--out", str(tmp_path / "a")], capture_output=True,
                           text=True, env=env, timeout=300)
    assert first.returncode == 0, first.stderr
    told = [line for line in first.stderr.splitlines() if line.startswith("scara-pin:")]
    assert len(told) == 1 and "compiles in the background" in told[0]
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["engine"] == "interpreted"
    assert "background" in summary["engine_reason"]
    loops = tmp_path / "loops" / "loops"
    # the lock names the compiling process (alive after the run's own has exited), so a
    # run meanwhile neither compiles again nor waits: it runs interpreted too
    (lock,) = loops.glob(".loop_*.compiling")
    pid = int(lock.read_text().split()[0])
    os.kill(pid, 0)  # alive
    meanwhile = subprocess.run([*cmd, "--out", str(tmp_path / "m")], capture_output=True,
                               text=True, env=env, timeout=300)
    assert meanwhile.returncode == 0, meanwhile.stderr
    assert "another process is compiling it" in meanwhile.stderr
    deadline = time.monotonic() + 600
    while list(loops.glob(".loop_*.compiling")) and time.monotonic() < deadline:
        time.sleep(1.0)
    logs = list(loops.glob("loop_*.log"))
    assert len(logs) == 1 and "compiled in" in logs[0].read_text(), logs[0].read_text()
    second = subprocess.run([*cmd, "--out", str(tmp_path / "b")], capture_output=True,
                            text=True, env=env, timeout=300)
    assert second.returncode == 0, second.stderr
    assert not [line for line in second.stderr.splitlines() if line.startswith("scara-pin:")]
    again = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert again["engine"] == "compiled" and again["engine_reason"] is None
    a = np.load(tmp_path / "a" / "result.npz")
    b = np.load(tmp_path / "b" / "result.npz")
    assert np.max(np.abs(a["q"] - b["q"])) <= 1e-12


def test_compilation_now_is_told_once(monkeypatch):
    """Background compilation off: a loop not built yet is compiled now, and said so once."""
    import importlib

    from scara_pin.engines import warm

    sim = importlib.import_module("scara_pin.simulate")  # the module, not the function

    scenario, path = load_scenario("paper", ["duration=0.01"])
    b = build(scenario, path.parent)

    def run(**kw):
        return simulate(b.plant, b.controller, b.q0, b.v0, 0.01, dt=scenario.dt,
                        control_period=b.control_period, **kw)

    run(engine="compiled")  # built (compiled or loaded) in this process
    said: list[str] = []
    assert not warm.background_allowed()  # the tests' setting (conftest.py)
    r = run(engine="auto", compile="background", notify=said.append)
    assert r.metadata.engine == "compiled" and said == []  # built: nothing to tell
    monkeypatch.setattr(sim, "_built", lambda module, args: False)  # as if not built
    r = run(engine="auto", compile="background", notify=said.append)
    assert r.metadata.engine == "compiled"
    assert len(said) == 1 and said[0].startswith("compiling the closed loop"), said
    monkeypatch.setenv("SCARA_PIN_BACKGROUND_COMPILE", "1")
    monkeypatch.setattr(sim, "compile_in_background",
                        lambda module, args, dynamics=None: "it compiles in the background (test)")
    said.clear()
    r = run(engine="auto", compile="background", notify=said.append)
    assert r.metadata.engine == "interpreted"
    assert r.metadata.engine_reason == said[0] and "not built yet" in said[0]
    with pytest.raises(Exception, match="compile="):
        run(engine="auto", compile="later")


@pytest.mark.parametrize("fork", [True, False])
def test_a_sweep_compiles_its_loop_once_before_its_workers_and_says_so(monkeypatch, tmp_path,
                                                                        fork):
    """A loop not built yet is compiled by the sweep's process (told once) before the
    workers get samples, forked or spawned; a built one is not even loaded there when
    the workers are spawned (they load it)."""
    import importlib

    from scara_pin.app.sweep import parse_vary, plan_sweep, run_sweep
    from scara_pin.app.sweep import run as sweep_run
    from scara_pin.app.sweep.run import build_sweep_loop, run_batch

    sim = importlib.import_module("scara_pin.simulate")
    plan = plan_sweep("paper", [parse_vary("plant.friction.q3=uniform(0.05,0.3)")],
                      samples=4, seed=2, sets=["duration=0.01"])
    said: list[str] = []
    assert build_sweep_loop(plan, plan.samples, said.append) in ("built", "compiled")
    said.clear()
    assert build_sweep_loop(plan, plan.samples, said.append) == "built" and said == []
    # in a fresh process, a loop in numba's cache is found without being loaded
    script = textwrap.dedent("""
        import sys
        from scara_pin.app.sweep import parse_vary, plan_sweep
        from scara_pin.app.sweep.run import build_sweep_loop
        plan = plan_sweep("paper", [parse_vary("plant.friction.q3=uniform(0.05,0.3)")],
                          samples=4, seed=2, sets=["duration=0.01"])
        print(build_sweep_loop(plan, plan.samples, print),
              "numba.np.arraymath" in sys.modules)
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=300, check=True)
    assert out.stdout.split() == ["built", "False"], out.stdout + out.stderr
    # not built: compiled here, said once, before the workers run the samples
    monkeypatch.setattr(sweep_run, "forks", lambda: fork)
    monkeypatch.setattr(sim, "loop_indexed", lambda module, args: False)
    monkeypatch.setattr(sim, "loop_ready", lambda module, args: False)
    rows = run_sweep(plan, tmp_path / "sweep", workers=2, progress=False,
                     notify=said.append)
    assert len(said) == 1 and said[0].startswith("compiling the closed loop"), said
    assert "once for all the workers" in said[0]
    assert json.dumps(rows) == json.dumps(run_batch(plan.scenario_path, plan.sets,
                                                    plan.samples))
    reference = plan_sweep("paper", [parse_vary("plant.friction.q3=uniform(0.05,0.3)")],
                           samples=2, seed=2, sets=["duration=0.01", 'engine="reference"'])
    assert build_sweep_loop(reference, reference.samples) == "engine 'reference'"


@pytest.mark.parametrize("argv", [["--version"], ["--help"], ["paper", "--help"],
                                  ["sweep", "--help"], ["run", "--help"]])
def test_version_and_help_import_nothing_heavy(argv):
    script = textwrap.dedent(f"""
        import sys
        from scara_pin.app.cli import main
        try:
            main({argv!r})
        except SystemExit:
            pass
        print("LOADED", [m for m in {HEAVY!r} if m in sys.modules])
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=60, check=True)
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("LOADED")][-1]
    assert line == "LOADED []", line


def test_package_names_are_loaded_on_first_use():
    script = textwrap.dedent(f"""
        import sys
        import scara_pin
        before = [m for m in {HEAVY!r} if m in sys.modules]
        from scara_pin import RobotModel, simulate
        import scara_pin.app.cli
        print(before, callable(simulate), RobotModel.__name__, "numpy" in sys.modules)
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120, check=True)
    assert out.stdout.split() == ["[]", "True", "RobotModel", "True"]


def test_urdf_text_is_cached_without_overrides(tmp_path):
    """Later loads of a URDF read yourdfpy's text back: no yourdfpy, the same model."""
    script = textwrap.dedent("""
        import sys
        from scara_pin import RobotModel
        pm = RobotModel.scara().pin_model
        numbers = [float(x) for I in pm.inertias for x in (I.mass, *I.lever, *I.inertia.ravel())]
        numbers += [float(x) for M in pm.jointPlacements for x in M.homogeneous.ravel()]
        print("yourdfpy" in sys.modules, numbers)
    """)
    env = _env(tmp_path, background=False)
    runs = [subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                           env=env, timeout=120, check=True).stdout.strip()
            for _ in range(2)]
    assert runs[0].startswith("True ") and runs[1].startswith("False ")
    first, later = (run.split(" ", 1)[1] for run in runs)
    assert first == later and "0.38" in first  # the same model to the last digit (m1 = 0.38)
    files = list((tmp_path / "loops" / "urdf").glob("*.urdf"))
    assert len(files) == 1
    from scara_pin.model.robots import scara_urdf_path
    from scara_pin.model.urdf_overrides import _through_yourdfpy, read_urdf

    xml, _ = read_urdf(scara_urdf_path())
    assert files[0].read_text(encoding="utf-8") == _through_yourdfpy(xml, {}, "scara")


@pytest.mark.parametrize(("argv", "status"), [(["--version"], 0), (["paper", "--bogus"], 2),
                                              (["check-gains", "no-such"], 2)])
def test_the_console_script_exits_with_mains_status_and_its_output(argv, status):
    """run(): main's exit status, its output flushed, the exit handlers run."""
    script = textwrap.dedent(f"""
        import atexit, sys
        atexit.register(lambda: print("exit handler ran", flush=True))
        sys.argv = ["scara-pin", *{argv!r}]
        from scara_pin.app.cli import run
        print("before", end="")  # unflushed: run() flushes it
        run()
        print("never")
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == status, out.stderr
    assert out.stdout.startswith("before") and "never" not in out.stdout
    assert out.stdout.rstrip().endswith("exit handler ran")
    if status == 2:
        assert out.stderr.count("\n") == 1  # one line
