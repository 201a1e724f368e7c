"""Figure panels made ahead (scara_pin.viz.figure_skeletons, figures.prepare_figures) and
the run's guess of its figures (runner.expected_figures)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from test_figures import scara_like, six_joint
from test_figures_round_two import pressing

from scara_pin.app.runner import expected_figures
from scara_pin.app.scenario import load_scenario
from scara_pin.errors import ScaraPinError
from scara_pin.results import SimResult
from scara_pin.viz import figure_skeletons, figures, force_figures


@pytest.fixture(autouse=True)
def _nothing_kept():
    figure_skeletons.forget()
    yield
    figure_skeletons.forget()


def _two_contacts() -> SimResult:
    run = pressing(2000)
    f = run.contact_force[:, 0]
    return SimResult(
        t=run.t, q=run.q, v=run.v, tau=run.tau,
        contact_force=np.column_stack([f, 0.5 * f]), friction=run.friction,
        disturbance=run.disturbance, logs={"f_des": np.column_stack([
            run.logs["f_des"][:, 0], 0.5 * run.logs["f_des"][:, 0]])},
        joint_names=run.joint_names,
        metadata=replace(run.metadata, contacts=(
            {"joint": "d1", "k": 500.0, "d0": 0.5}, {"joint": "q1", "k": 50.0, "d0": 0.2})))


def _files(tmp_path, name, result, compare=None):
    folder = tmp_path / name
    folder.mkdir()
    written = figures.write_figures(result, folder, compare=compare)
    return {p.name: p.read_bytes() for p in written}


@pytest.mark.parametrize("case", ["scara", "compared", "six joints", "two contacts"])
def test_prepared_panels_draw_the_same_bytes(tmp_path, case):
    result, compare = {
        "scara": (scara_like(), None),
        "compared": (scara_like(discretization="implicit", chatter=0.0), scara_like()),
        "six joints": (six_joint(), None),
        "two contacts": (_two_contacts(), None),
    }[case]
    n_runs = 1 if compare is None else 2
    fresh = _files(tmp_path, "fresh", result, compare)
    joint_files = [n for n in fresh if n.startswith("joint_")]
    nc = result.contact_force.shape[1]
    expected = [("joint", n_runs)] * len(joint_files) + ([("force", nc)] if nc else [])
    assert figures.prepare_figures(expected) == len(expected)
    assert figure_skeletons.prepared("joint", n_runs, figures.DPI) == len(joint_files)
    made = _files(tmp_path, "prepared", result, compare)
    # every prepared panel was taken, and the files are the same bytes
    assert figure_skeletons.prepared("joint", n_runs, figures.DPI) == 0
    assert figure_skeletons.prepared("force", nc, figures.DPI) == 0
    assert made.keys() == fresh.keys()
    for name, data in fresh.items():
        assert made[name] == data, name


def test_panels_for_another_figure_are_left_and_change_nothing(tmp_path):
    result = scara_like()
    fresh = _files(tmp_path, "fresh", result)
    # a wrong guess: compared panels, a force figure of three contacts
    figures.prepare_figures([("joint", 2), ("force", 3)])
    made = _files(tmp_path, "guessed", result)
    assert made == fresh
    assert figure_skeletons.prepared("joint", 2, figures.DPI) == 1
    assert figure_skeletons.prepared("force", 3, figures.DPI) == 1


def test_prepare_stops_when_asked():
    asked = []

    def stop():
        asked.append(True)
        return len(asked) > 2

    assert figures.prepare_figures([("joint", 1)] * 5, stop=stop) == 2
    assert figure_skeletons.prepared("joint", 1, figures.DPI) == 2


def test_a_prepared_panel_has_its_ticks_made():
    figures.prepare_figures([("joint", 1)])
    fig, *_ = figure_skeletons.take("joint", 1, figures.DPI)
    for ax in fig.axes:
        # the lists matplotlib fills at the first draw, filled ahead
        assert len(ax.xaxis.majorTicks) == figure_skeletons.TICKS
        assert len(ax.yaxis.majorTicks) == figure_skeletons.TICKS
    # a force figure's error panels: the minor ticks of a logarithmic axis too
    figures.prepare_figures([("force", 2)])
    fig, axes = figure_skeletons.take("force", 2, figures.DPI)
    assert [len(ax.yaxis.minorTicks) for ax in axes] == [
        1, force_figures.FORCE_MINOR_TICKS, 1, force_figures.FORCE_MINOR_TICKS]


@pytest.mark.parametrize("entry", [("joint", 0), ("path", 1), ("force", 1.0), "joint",
                                   ("joint", 1, 2)])
def test_a_bad_expected_figure_is_named(entry):
    with pytest.raises(ScaraPinError, match="expected figure"):
        figures.prepare_figures([("joint", 1), entry])
    assert figure_skeletons.prepared("joint", 1, figures.DPI) == 0  # nothing half-made


def test_unknown_or_twice_registered_kinds_are_refused():
    with pytest.raises(ValueError, match="unknown figure skeleton kind 'pie'"):
        figure_skeletons.take("pie", 1)
    with pytest.raises(ValueError, match="unknown figure skeleton kind 'pie'"):
        figure_skeletons.prepare("pie", 1)
    with pytest.raises(ValueError, match="'joint' is already registered"):
        figure_skeletons.builder("joint")(lambda *a: a)
    assert set(figure_skeletons.kinds()) >= {"joint", "force"}


@pytest.mark.parametrize(("name", "sets", "compare", "expected"), [
    # eq. (9) on q1..q3 and eqs. (16)-(18) on d1, one contact (Section IV)
    ("paper", [], False, [("joint", 1)] * 4 + [("force", 1)]),
    ("paper", [], True, [("joint", 2)] * 4 + [("force", 1)]),
    ("paper", ["plant.contacts=[]"], False, [("joint", 1)] * 4),
    # a task-space law: its figures are the joints and path figures, none prepared
    ("examples/ur5_press.toml", [], False, [("force", 1)]),
    # a law on every joint (joints not given): the six of initial.q
    ("examples/ur5.toml", [], False, [("joint", 1)] * 6),
])
def test_a_run_expects_its_figures(name, sets, compare, expected):
    scenario, _ = load_scenario(name, sets)
    assert expected_figures(scenario, compare) == expected
