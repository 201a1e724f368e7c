"""The figure-drawing processes of a run (scara_pin.app.figure_processes)."""

from __future__ import annotations

import threading

import pytest

from scara_pin import simulate
from scara_pin.app.build import build
from scara_pin.app.figure_processes import (
    Drawers,
    FigureProcess,
    start_drawers,
    start_figure_process,
)
from scara_pin.app.scenario import load_scenario
from scara_pin.viz import figures


def _drawers_possible() -> bool:
    drawers = start_drawers(True)
    if drawers is None:
        return False
    drawers.close()  # no process left behind by the check itself
    return True


pytestmark = pytest.mark.skipif(not _drawers_possible(),
                                reason="needs fork and two processors")


@pytest.fixture(scope="module")
def short_result():
    scenario, path = load_scenario("paper", ["duration=0.3"])
    b = build(scenario, path.parent)
    return simulate(b.plant, b.controller, b.q0, b.v0, 0.3, dt=scenario.dt,
                    control_period=b.control_period, engine="reference")


def test_two_processes_write_the_files_one_would(short_result, tmp_path):
    alone, shared = tmp_path / "alone", tmp_path / "shared"
    alone.mkdir()
    shared.mkdir()
    expected = figures.write_figures(short_result, alone)
    drawers = Drawers()
    drawers.draw(short_result, shared, None, None)
    got = drawers.files()
    assert [p.name for p in got] == [p.name for p in expected] and len(got) == 5
    for a, b in zip(expected, got, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


def test_a_figure_failing_in_the_second_process_is_said(short_result, tmp_path,
                                                        monkeypatch):
    real = figures.write_figures

    def second_breaks(*args, part=None, **kwargs):
        if part is not None and part[0] == 1:
            raise ValueError("the second drawer broke")
        return real(*args, part=part, **kwargs)

    monkeypatch.setattr(figures, "write_figures", second_breaks)  # before the fork
    drawers = Drawers()
    drawers.draw(short_result, tmp_path, None, None)
    with pytest.raises(RuntimeError, match="the second drawer broke"):
        drawers.files()
    assert not drawers._proc.is_alive()


def test_drawers_of_a_run_that_failed_exit():
    drawers = Drawers()  # waiting for a job that never comes
    drawers.close()
    assert not drawers._proc.is_alive()
    # it ended by itself when the run's end of the pipe closed, not killed after the
    # 30 s close() waits for it
    assert drawers._proc.exitcode == 0
    stopped = Drawers()
    stopped.close(stop=True)
    assert not stopped._proc.is_alive()


@pytest.mark.parametrize("parts", [1, 2, 5, 7])
def test_any_number_of_processes_writes_the_files_one_would(short_result, tmp_path, parts):
    """Each process draws every parts-th figure; the list comes back in one process's order
    (with more processes than figures, some draw none)."""
    alone, shared = tmp_path / "alone", tmp_path / "shared"
    alone.mkdir()
    shared.mkdir()
    expected = figures.write_figures(short_result, alone)
    drawers = Drawers(parts=parts)
    drawers.draw(short_result, shared, None, None)
    got = drawers.files()
    assert [p.name for p in got] == [p.name for p in expected]
    for a, b in zip(expected, got, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


def test_no_drawing_process_is_refused():
    with pytest.raises(ValueError, match="parts=0"):
        Drawers(parts=0)


def test_a_figure_process_makes_one_call_of_its_module():
    painter = FigureProcess("json")  # imported there as it starts
    painter.send("dumps", {"a": [1, 2]})
    assert painter.answer() == '{"a": [1, 2]}'
    assert not painter._proc.is_alive() and painter._proc.exitcode == 0


def test_a_figure_process_says_what_failed_and_ends():
    painter = FigureProcess("json")
    painter.send("loads", "{not json")
    with pytest.raises(RuntimeError, match="Expecting property name"):
        painter.answer()
    assert not painter._proc.is_alive()
    killed = FigureProcess("json")
    killed._proc.kill()
    killed._proc.join()
    with pytest.raises(RuntimeError, match="the figure process died"):
        killed.send("dumps", 1)
        killed.answer()
    unasked = FigureProcess("json")  # an answer without a call: said, not waited for
    with pytest.raises(RuntimeError, match="sent no call"):
        unasked.answer()
    assert not unasked._proc.is_alive()
    waiting = FigureProcess("json")  # never called: it ends when its pipe closes
    waiting.close()
    assert not waiting._proc.is_alive() and waiting._proc.exitcode == 0


def test_start_figure_process_forks_only_where_a_process_may(monkeypatch):
    monkeypatch.setattr(threading, "active_count", lambda: 1)  # this thread only
    painter = start_figure_process("json")  # two processors: the module's skip
    assert isinstance(painter, FigureProcess)
    painter.close()
    assert not painter._proc.is_alive()
    monkeypatch.setattr(threading, "active_count", lambda: 2)  # another thread runs
    assert start_figure_process("json") is None


def test_drawers_draw_on_the_panels_made_ahead(short_result, tmp_path, monkeypatch):
    """The drawing processes take the panels prepared while the run went on (every one of
    them, here: the preparation is not cut short), and write the files one process
    would."""
    from scara_pin.viz import figure_skeletons

    alone, shared = tmp_path / "alone", tmp_path / "shared"
    alone.mkdir()
    shared.mkdir()
    expected = figures.write_figures(short_result, alone)
    real_prepare, real_write = figures.prepare_figures, figures.write_figures

    def prepare_all(wanted, stop=None, **kwargs):  # not stopped by the job's coming
        return real_prepare(wanted, **kwargs)

    def write_on_prepared(*args, part=None, **kwargs):
        waiting = (figure_skeletons.prepared("joint", 1, figures.DPI)
                   + figure_skeletons.prepared("force", 1, figures.DPI))
        if waiting != 5:
            raise RuntimeError(f"{waiting} figures' panels made ahead, expected 5")
        files = real_write(*args, part=part, **kwargs)
        left = (figure_skeletons.prepared("joint", 1, figures.DPI)
                + figure_skeletons.prepared("force", 1, figures.DPI))
        if left != 5 - len(files):
            raise RuntimeError(f"{len(files)} figures drawn left {left} panels of 5")
        return files

    monkeypatch.setattr(figures, "prepare_figures", prepare_all)  # before the fork
    monkeypatch.setattr(figures, "write_figures", write_on_prepared)
    drawers = Drawers()
    drawers.prepare([("joint", 1)] * 2)  # told in two parts
    drawers.prepare([("joint", 1)] * 2 + [("force", 1)])
    drawers.draw(short_result, shared, None, None)
    got = drawers.files()
    assert [p.name for p in got] == [p.name for p in expected]
    for a, b in zip(expected, got, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


def test_a_preparation_that_fails_leaves_the_figures_drawn(short_result, tmp_path,
                                                            monkeypatch):
    def broken(*args, **kwargs):
        raise ValueError("no panels today")

    monkeypatch.setattr(figures, "prepare_figures", broken)  # before the fork
    drawers = Drawers()
    drawers.prepare([("joint", 1)])
    drawers.draw(short_result, tmp_path, None, None)
    assert len(drawers.files()) == 5


def test_preparing_a_closed_drawer_says_nothing():
    drawers = Drawers()
    drawers.close(stop=True)
    drawers.prepare([("joint", 1)])  # a hint: the drawer's death is said at draw
    assert not drawers._proc.is_alive()
