"""The verdict of a run (``summary["objectives"]``) and the contact metrics without contact.

The synthetic results below are built by hand on the paper's laws (tracker on q1..q3,
force law on d1 with f_d = 5 N, scara_pin/scenarios/paper.toml), so each case sets
exactly the error or the force it is about; the real runs check that the summary of a
simulated scenario carries the same verdict.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from scara_pin import SimResult
from scara_pin.app.build import build
from scara_pin.app.cli import main
from scara_pin.app.metrics import CRITERIA, judge_objectives
from scara_pin.app.runner import simulate_scenario
from scara_pin.app.scenario import load_scenario
from scara_pin.app.schema import ObjectivesSpec
from scara_pin.app.sweep import holds, run_sample
from scara_pin.results import RunMetadata

UR5 = Path(__file__).resolve().parent.parent / "examples" / "ur5.toml"
F_D = 5.0  # the paper's desired force [N], scara_pin/scenarios/paper.toml


@pytest.fixture(scope="module")
def paper_laws():
    scenario, _ = load_scenario("paper")
    return build(scenario).laws


def synthetic(force, *, error=1e-3, success=True, springs=("d1",)):
    """A 2 s run of the paper's joints: q1..q3 off their trajectory by ``error`` and the
    spring on d1 pressing with ``force`` (a function of t)."""
    t = np.linspace(0.0, 2.0, 201)
    q_des = np.zeros((len(t), 4))
    q_des[:, 0] = 0.1 * np.sin(t)
    q = q_des.copy()
    q[:, :3] += error
    fc = np.asarray(force(t), dtype=float).reshape(len(t), -1)[:, :len(springs)]
    zeros = np.zeros((len(t), 4))
    return SimResult(
        t=t, q=q, v=zeros, tau=zeros, contact_force=fc, friction=zeros, disturbance=zeros,
        logs={"q_des": q_des}, joint_names=("q1", "q2", "q3", "d1"), success=success,
        metadata=RunMetadata(contacts=tuple({"joint": j, "k": 500.0, "d0": 0.5}
                                            for j in springs)),
    )


def steady_force(t):
    return np.full_like(t, F_D + 0.01)


def test_a_run_within_its_tolerances_holds(paper_laws):
    verdict = judge_objectives(synthetic(steady_force), paper_laws, ObjectivesSpec())
    assert verdict["holds"] is True and verdict["failed"] == []
    assert verdict["tracking"]["worst"] == pytest.approx(1e-3)
    assert verdict["force"]["worst"] == pytest.approx(0.01) and verdict["force"]["joint"] == "d1"
    assert verdict["contact"] == {"holds": True, "lost": []}


def test_lost_contact_fails_contact_though_tracking_holds(paper_laws):
    # contact lost in the last quarter: the final force is 0, the tracking holds
    def force(t):
        return np.where(t < 1.5, F_D, 0.0)

    # a force tolerance above f_d: the contact criterion fails whatever the error
    verdict = judge_objectives(synthetic(force), paper_laws,
                               ObjectivesSpec(force=10.0))
    assert verdict["failed"] == ["contact"] and verdict["contact"]["lost"] == ["d1"]
    assert verdict["tracking"]["holds"] is True and verdict["force"]["holds"] is True
    # the default 0.1 N: the force is also 5 N off
    assert judge_objectives(synthetic(force), paper_laws, ObjectivesSpec())["failed"] == [
        "force", "contact"]


def test_one_zero_sample_in_the_steady_window_is_a_lost_contact(paper_laws):
    def force(t):
        f = np.full_like(t, F_D)
        f[150] = 0.0  # t = 1.5 s, inside t >= duration/2; the final force is 5 N
        return f

    verdict = judge_objectives(synthetic(force), paper_laws, ObjectivesSpec(force=10.0))
    assert verdict["failed"] == ["contact"]

    def early(t):  # a zero before the steady window does not count
        return np.where(t < 0.5, 0.0, F_D)

    assert judge_objectives(synthetic(early), paper_laws, ObjectivesSpec())["holds"] is True


def test_force_57_newton_off_fails_force(paper_laws):
    def force(t):
        return np.full_like(t, F_D + 57.0)

    verdict = judge_objectives(synthetic(force), paper_laws, ObjectivesSpec())
    assert verdict["failed"] == ["force"]
    assert verdict["force"]["worst"] == pytest.approx(57.0)


def test_tolerances_change_the_verdict(paper_laws):
    result = synthetic(steady_force, error=5e-3)
    assert judge_objectives(result, paper_laws, ObjectivesSpec(tracking=1e-2))["holds"]
    tight = judge_objectives(result, paper_laws, ObjectivesSpec(tracking=1e-3))
    assert tight["failed"] == ["tracking"] and tight["tracking"]["joint"] == "q1"
    assert tight["tracking"]["tolerance"] == 1e-3
    off = judge_objectives(result, paper_laws, ObjectivesSpec(force=1e-3))
    assert off["failed"] == ["force"]


def test_unfinished_run_and_force_law_without_spring(paper_laws):
    verdict = judge_objectives(synthetic(steady_force, success=False), paper_laws,
                               ObjectivesSpec())
    assert verdict["failed"] == ["ran to the end"]
    # no spring on d1: the force law has no contact at all
    no_spring = judge_objectives(synthetic(steady_force, springs=()), paper_laws,
                                 ObjectivesSpec())
    assert "contact" in no_spring["failed"] and no_spring["contact"]["lost"] == ["d1"]
    assert set(no_spring["failed"]) <= set(CRITERIA)


def test_heavy_link_loses_contact_and_the_sample_fails():
    # the plant's link 3 twice as heavy as the controller believes (0.5 kg against the
    # 0.25 kg of urdf/scara.urdf): after 4 s the force law has lost the contact, the final
    # force is 0 and the tracking holds.  The sweep used to count this sample a success.
    sets = ["duration=4.0", "plant.overrides.link3.mass=0.5"]
    scenario, path = load_scenario("paper", sets)
    _, summary, _ = simulate_scenario(scenario, path.parent, progress=False)
    verdict = summary["objectives"]
    assert summary["final_force"] == 0.0
    assert verdict["tracking"]["holds"] is True
    assert verdict["failed"] == ["force", "contact"] and verdict["holds"] is False
    assert verdict["force"]["worst"] > 50.0  # the force law's bounces, tens of N off
    row = run_sample(str(path), sets[:1], {"index": 0, "seed": 0,
                                           "values": {"plant.overrides.link3.mass": 0.5}})
    assert row["objectives.failed"] == ["force", "contact"] and not holds(row)


def test_scenario_tolerances_reach_the_summary():
    scenario, path = load_scenario("paper", ["duration=2.0"])
    _, summary, _ = simulate_scenario(scenario, path.parent, progress=False)
    worst = summary["objectives"]["tracking"]["worst"]
    assert worst == pytest.approx(max(summary["steady_max_abs_error"]))
    strict, _ = load_scenario("paper", ["duration=2.0", f"objectives.tracking={worst / 2}"])
    _, summary2, _ = simulate_scenario(strict, path.parent, progress=False)
    assert "tracking" in summary2["objectives"]["failed"]
    assert summary2["objectives"]["tracking"]["tolerance"] == worst / 2
    assert "tracking" not in summary["objectives"]["failed"]


def test_robot_without_contact_says_none(tmp_path, capsys):
    # the UR5 example has no contact: the contact metrics are not measured, not 0
    out = tmp_path / "ur5"
    assert main(["run", str(UR5), "--set", "duration=0.2", "--no-replay",
                 "--no-figures", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("first_contact_time", "peak_contact_force", "final_force",
                "force_settling_time", "contact_losses"):
        assert key in summary and summary[key] is None, key
    table = capsys.readouterr().out
    line = next(row for row in table.splitlines() if row.startswith("final_force"))
    assert line.split()[1] == "n/a"
    assert summary["objectives"]["contact"] == {"holds": True, "lost": []}
    assert summary["objectives"]["force"]["worst"] is None


class _Tracking:
    """A law as the metrics read it: the joints it tracks, nothing else."""

    force_objective = None
    path_plane = None

    def __init__(self, joints):
        self.tracked_joints = tuple(joints)
        self.switching_gains: dict = {}


@pytest.mark.parametrize("joints", [("q1", "q2", "q3"), ("q1", "q3"), ("q3", "q1"), ("q2",)])
def test_tracking_metrics_are_numpys_of_the_errors_to_the_bit(joints):
    """tracking_rmse and steady_max_abs_error are, bit for bit, numpy's mean and max over
    the rows of ``q[:, J] - q_des[:, J]`` (the errors as that expression lays them out:
    the mean of a column-major array sums pairwise, a row-major one row by row), whether
    the tracked joints J are in a row or not."""
    from scara_pin.app.metrics import summarize

    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 20.0, 20001)
    q_des = np.column_stack([0.1 * np.sin(t + k) for k in range(4)])
    q = q_des + 1e-3 * rng.standard_normal(q_des.shape)
    zeros = np.zeros_like(q)
    logs = np.full((len(t), 9), np.nan)  # q_des as a strided view of a wider log
    logs[:, 2:6] = q_des
    result = SimResult(t=t, q=q, v=zeros, tau=zeros, contact_force=np.zeros((len(t), 0)),
                       friction=zeros, disturbance=zeros, logs={"q_des": logs[:, 2:6]},
                       joint_names=("q1", "q2", "q3", "d1"))
    summary = summarize(result, scenario="x", discretization="implicit", control_period=1e-3,
                        seed=0, wall_time_s=0.0, laws=[_Tracking(joints)], model=None,
                        bounds_a=np.zeros(4), bounds_b=np.zeros(4), sliding_conditions={})
    J = sorted(["q1", "q2", "q3", "d1"].index(n) for n in joints)
    e = q[:, J] - q_des[:, J]
    assert summary["tracking_rmse"] == np.sqrt(np.mean(e**2, axis=0)).tolist()
    assert summary["steady_max_abs_error"] == np.max(np.abs(e[10000:]), axis=0).tolist()
    # and not the other layout's sums (what the check would miss if they agreed)
    rowwise = np.sqrt(np.mean(np.ascontiguousarray(e) ** 2, axis=0)).tolist()
    assert len(J) == 1 or rowwise != summary["tracking_rmse"]
