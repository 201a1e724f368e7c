"""The batch API: N parameter sets of one scenario in one call, on threads."""

from __future__ import annotations

import numpy as np
import pytest

from scara_pin.app.batch import TRAJECTORY_NAMES, BatchResult, rollout
from scara_pin.app.runner import simulate_scenario
from scara_pin.app.scenario import load_scenario
from scara_pin.app.sweep.run import run_sample
from scara_pin.errors import ScenarioError

N = 6
PARAMS = {"plant.friction.q3": np.linspace(0.05, 0.2, N),
          "plant.overrides.link3.mass": np.array([0.2, 0.25, -1.0, 0.3, 0.22, 0.27]),
          "controller.laws.1.beta": np.linspace(0.9, 1.2, N),
          "seed": np.arange(N) + 10}
SETS = ["duration=0.4"]


@pytest.fixture(scope="module")
def one_thread() -> BatchResult:
    return rollout("paper", PARAMS, threads=1, sets=SETS, trajectories=True)


def test_metrics_are_the_sweeps_rows(one_thread):
    path = str(load_scenario("paper")[1])
    rows = [run_sample(path, SETS, {"index": k, "seed": int(PARAMS["seed"][k]), "values": {
        key: PARAMS[key][k].item() for key in PARAMS if key != "seed"}}) for k in range(N)]
    columns = list(dict.fromkeys(c for row in rows for c in row))
    assert list(one_thread.metrics) == columns
    for col, arr in one_thread.metrics.items():
        want = [row.get(col) for row in rows]
        if arr.dtype.kind == "f":  # numbers, bit for bit; NaN where a row has none
            expected = np.array([np.nan if v is None else float(v) for v in want])
            assert np.array_equal(arr, expected, equal_nan=True), col
        elif arr.dtype == bool:
            assert arr.tolist() == [bool(v) for v in want], col
        else:
            assert list(arr) == want, col


def test_a_failed_sample_keeps_the_others(one_thread):
    assert one_thread.errors[2] is not None and "mass" in one_thread.errors[2]
    assert [e is None for e in one_thread.errors] == [True, True, False, True, True, True]
    assert one_thread.ok.tolist() == [True, True, False, True, True, True]
    assert np.isnan(one_thread.metrics["tracking_rmse.q1"][2])
    assert np.all(np.isfinite(np.delete(one_thread.metrics["tracking_rmse.q1"], 2)))
    assert np.all(np.isnan(one_thread.trajectories["q"][2]))


def test_threads_give_the_same_arrays(one_thread):
    two = rollout("paper", PARAMS, threads=2, sets=SETS, trajectories=True)
    assert list(two.metrics) == list(one_thread.metrics)
    for key, arr in one_thread.metrics.items():
        if arr.dtype == object:
            assert list(arr) == list(two.metrics[key])
        else:
            assert np.array_equal(arr, two.metrics[key], equal_nan=arr.dtype.kind == "f")
    for name in TRAJECTORY_NAMES:
        assert np.array_equal(one_thread.trajectories[name], two.trajectories[name],
                              equal_nan=True)
    assert two.errors == one_thread.errors


def test_trajectories_are_the_runs_arrays(one_thread):
    k = 3
    scenario, path = load_scenario("paper", [*SETS, f"seed={int(PARAMS['seed'][k])}", *(
        f"{key}={PARAMS[key][k].item()!r}" for key in PARAMS if key != "seed")])
    result, _, _ = simulate_scenario(scenario, path.parent, progress=False)
    rows = len(result)
    assert one_thread.trajectories["q"].shape == (N, rows, result.q.shape[1])
    assert one_thread.trajectories["t"].shape == (N, rows)
    for name in TRAJECTORY_NAMES:
        assert np.array_equal(one_thread.trajectories[name][k], getattr(result, name))


def test_a_sequence_of_dicts_is_the_same_batch():
    dicts = [{"plant.friction.q3": 0.1, "seed": 1}, {"plant.friction.q3": 0.15, "seed": 2}]
    a = rollout("paper", dicts, sets=["duration=0.2"])
    b = rollout("paper", {"plant.friction.q3": [0.1, 0.15], "seed": [1, 2]},
                sets=["duration=0.2"])
    assert a.params == b.params == dicts
    assert np.array_equal(a.metrics["tracking_rmse.q1"], b.metrics["tracking_rmse.q1"])
    assert a.metrics["seed"].tolist() == [1.0, 2.0] and a.metrics["ok"].dtype == bool


@pytest.mark.parametrize("params, kwargs, message", [
    ({"plant.friction.q3": [0.1, 0.2], "seed": [1]}, {}, "different lengths"),
    ({"plant.friction.q3": [[0.1, 0.2]]}, {}, "shape (1, 2)"),
    ({"plant.friction.q3": [None]}, {}, "params['plant.friction.q3'][0]"),
    ("plant.friction.q3", {}, "expected a mapping"),
    ([{"dt": 1e-3}, 3], {}, "params[1] is a int"),
    ({"dt": [1e-3]}, {"threads": 0}, "threads=0"),
    ({"dt": [1e-3]}, {"trajectories": ["q", "acc"]}, "['acc'] unknown"),
    ({"duration": [0.1, 0.2]}, {"trajectories": True}, "sample 0 keeps 101, sample 1 201"),
])
def test_bad_arguments_name_what_was_expected(params, kwargs, message):
    with pytest.raises(ScenarioError) as err:
        rollout("paper", params, sets=["duration=0.1"], **kwargs)
    assert message in str(err.value)


def test_an_unknown_key_is_each_samples_error():
    out = rollout("paper", {"plant.frction.q3": [0.1, 0.2]}, sets=["duration=0.1"])
    assert all(e is not None and "frction" in e for e in out.errors)
