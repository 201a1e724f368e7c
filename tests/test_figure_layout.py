"""The figures' layout (scara_pin.viz.figure_layout): every text inside the figure, no
panel's decorations over another's, on every kind of figure and on awkward numbers."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.layout_engine import ConstrainedLayoutEngine
from test_figures import scara_like, six_joint
from test_figures_round_two import pressing, task_space

from scara_pin.results import SimResult
from scara_pin.viz import force_figure, joint_figure, joints_figure
from scara_pin.viz.figure_layout import PanelLayout
from scara_pin.viz.path_figures import path_figure

TOL = 1.0  # pixels: rounding of the positions


def _overlap(a, b) -> float:
    w = min(a.x1, b.x1) - max(a.x0, b.x0)
    h = min(a.y1, b.y1) - max(a.y0, b.y0)
    return min(w, h)


def assert_laid_out(fig: Figure) -> None:
    """Every panel's decorations (tick labels, axis labels, titles, offset texts) inside
    the figure, and clear of every other panel's and of the figure's title."""
    assert isinstance(fig.get_layout_engine(), PanelLayout)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    page = fig.bbox
    boxes = []
    for ax in fig.axes:
        box = ax.get_tightbbox(renderer)
        assert box.x0 >= page.x0 - TOL and box.y0 >= page.y0 - TOL, ax.get_title("left")
        assert box.x1 <= page.x1 + TOL and box.y1 <= page.y1 + TOL, ax.get_title("left")
        boxes.append((ax.get_title("left") or ax.get_ylabel(), box))
    for (na, a), (nb, b) in itertools.combinations(boxes, 2):
        assert _overlap(a, b) <= TOL, (na, nb, a, b)
    title = fig._suptitle
    if title is not None and title.get_text():
        head = title.get_window_extent(renderer)
        assert head.y1 <= page.y1 + TOL
        for name, box in boxes:
            assert _overlap(head, box) <= TOL, name


def awkward(n: int = 300) -> SimResult:
    """Numbers whose tick labels are long: an offset on q (1000 + mm), tiny s, huge tau,
    and a prismatic joint that varies by nanometres."""
    r = scara_like(n)
    q = r.q.copy()
    q[:, 0] = 1000.0 + 1e-3 * np.sin(r.t)
    q[:, 3] = 0.5 + 1e-9 * np.cos(r.t)
    logs = dict(r.logs)
    logs["q_des"] = r.logs["q_des"].copy()
    logs["q_des"][:, 0] = 1000.0
    logs["s"] = 1e-9 * r.logs["s"]
    return SimResult(t=r.t, q=q, v=r.v, tau=-3e6 * r.tau, contact_force=r.contact_force,
                     friction=r.friction, disturbance=r.disturbance, logs=logs,
                     joint_names=r.joint_names, metadata=r.metadata)


def _implicit(r: SimResult) -> SimResult:
    return SimResult(t=r.t, q=r.q + 1e-3, v=r.v, tau=0.5 * r.tau,
                     contact_force=r.contact_force, friction=r.friction,
                     disturbance=r.disturbance, logs=r.logs, joint_names=r.joint_names,
                     metadata=r.metadata.replace(discretization="implicit"))


@pytest.mark.parametrize("joint", ["q1", "d1"])
@pytest.mark.parametrize("make", [scara_like, awkward], ids=["scara", "awkward"])
def test_joint_figures_alone_and_compared(make, joint):
    r = make()
    assert_laid_out(joint_figure(r, joint))
    assert_laid_out(joint_figure(r, joint, compare=_implicit(r)))


def test_the_force_figure_with_its_zoom_and_compared():
    fig = force_figure(pressing())
    assert_laid_out(fig)
    assert_laid_out(force_figure(pressing(), compare=pressing(label="explicit", ripple=0.2)))


def test_a_six_joint_figure_the_joints_figure_and_the_path_figure():
    assert_laid_out(joint_figure(six_joint(), "shoulder_lift_joint"))
    assert_laid_out(joints_figure(task_space()))
    assert_laid_out(path_figure(task_space()))


def test_the_layout_gives_each_panel_the_room_its_labels_need():
    # the compared columns' narrow panels: the right column starts after its own labels,
    # the left one's end; an offset text (1e-9) gets its row's room above
    fig = joint_figure(awkward(), "d1", compare=_implicit(awkward()))
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    s_left, s_right = (ax for ax in fig.axes if ax.get_title("left").startswith("(d)"))
    labels = [t for t in s_right.get_yticklabels() if t.get_text()]
    assert labels
    widest = max(t.get_window_extent(renderer).width for t in labels)
    gap = s_right.get_window_extent(renderer).x0 - s_left.get_window_extent(renderer).x1
    assert gap >= widest


def test_a_title_is_raised_above_the_offset_text_of_its_axis():
    # 1000 + mm on q1 and 1e-9 on s: the y axes write an offset ("+1e3", "1e-11") at their
    # top left, where the panels' titles are: they once covered each other
    fig = joint_figure(awkward(), "q1", compare=_implicit(awkward()))
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    seen = 0
    for ax in fig.axes:
        offset = ax.yaxis.get_offset_text()
        if not offset.get_text():
            continue
        seen += 1
        title = ax.title if ax.get_title() else ax._left_title
        assert _overlap(title.get_window_extent(renderer),
                        offset.get_window_extent(renderer)) <= 0.0, ax.get_title("left")
    assert seen >= 3  # q1's panel (a), both (d) panels, both (e) panels


def test_other_figures_are_laid_out_by_constrained_layout(monkeypatch):
    calls = []
    real = ConstrainedLayoutEngine.execute
    monkeypatch.setattr(ConstrainedLayoutEngine, "execute",
                        lambda self, fig: (calls.append(fig), real(self, fig))[1])
    fig = Figure(layout=PanelLayout())
    fig.add_subplot(2, 1, 1)
    fig.add_axes((0.1, 0.1, 0.8, 0.3))  # placed by hand: not on the grid
    FigureCanvasAgg(fig).draw()
    assert calls == [fig]
    grid = Figure(layout=PanelLayout())
    grid.subplots(2, 2)
    FigureCanvasAgg(grid).draw()
    assert calls == [fig]  # panels on one grid: its own
    with pytest.raises(TypeError, match="no parameters"):
        PanelLayout().set(w_pad=1.0)


def test_the_sweep_figure_is_laid_out_as_the_run_figures():
    # long keys and values whose tick labels take an offset (1e-6 kg) or a sci multiplier
    from scara_pin.app.sweep.figure import draw_sweep_figure
    from scara_pin.app.sweep.plan import Distribution, SweepPlan

    keys = ("plant.overrides.link3.mass", "controller.laws.0.beta.2")
    rows = []
    for i in range(40):
        rows.append({"index": i, "seed": i, f"vary.{keys[0]}": 0.25 + 1e-6 * i,
                     f"vary.{keys[1]}": 1e-4 * (i + 1), "ok": True, "error": "",
                     "steady_max_abs_error.q1": 1e-3 * i, "steady_max_abs_error.d1": 2e6 * i,
                     "final_force": 5.0 + 0.01 * i, "objectives.holds": i % 3 != 0,
                     "objectives.failed": [] if i % 3 else ["tracking"]})
    plan = SweepPlan("paper", (), tuple(Distribution(k, "uniform", (0.0, 1.0)) for k in keys),
                     0, tuple({"index": r["index"], "seed": r["seed"],
                               "values": {k: r[f"vary.{k}"] for k in keys}} for r in rows))
    fig = draw_sweep_figure(plan, rows)
    assert len(fig.axes) == 5  # three histograms, then one panel per varied key
    assert_laid_out(fig)
