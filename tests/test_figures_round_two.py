"""Figures a new user reads right (issue 20): the desired curve never hides the run, a
settled force is zoomed so that compared runs show, a clipped panel says through which
side its curve leaves, and a task-space run gets no empty joint panels."""

from __future__ import annotations

import numpy as np
import pytest

from scara_pin.errors import ScaraPinError
from scara_pin.results import RunMetadata, SimResult
from scara_pin.viz import force_figure, joint_figure, joints_figure, write_figures
from scara_pin.viz.figure_style import DESIRED_STYLE, clipped_sides

BLUE = (31, 119, 180)  # matplotlib's tab:blue
PALE_ORANGE = (255, 185, 122)  # tab:orange (255, 127, 14) at alpha 0.55 on white: underneath


def pressing(n=4000, *, label="implicit", ripple=0.0, seed=0, settle=True) -> SimResult:
    """A contact force that rebounds, then sits on 5 N (exactly, or with a ripple)."""
    t = np.linspace(0.0, 20.0, n)
    rng = np.random.default_rng(seed)
    f = 5.0 + 30.0 * np.exp(-0.8 * t) * np.abs(np.sin(3.0 * t))
    if settle:
        f = np.where(t > 8.0, 5.0 + ripple * rng.uniform(-1, 1, n), f)
    else:
        f = 5.0 + 4.0 * np.sin(t)
    q = np.column_stack([np.sin(t), 0.51 * np.ones(n)])
    return SimResult(
        t=t, q=q, v=np.zeros((n, 2)), tau=np.zeros((n, 2)), contact_force=f[:, None],
        friction=np.zeros((n, 2)), disturbance=np.zeros((n, 2)),
        logs={"f_des": np.full((n, 1), 5.0), "q_des": np.column_stack(
            [np.sin(t), np.full(n, np.nan)])},
        joint_names=("q1", "d1"),
        metadata=RunMetadata(joint_kinds={"q1": "revolute", "d1": "prismatic"},
                             contacts=({"joint": "d1", "k": 500.0, "d0": 0.5},),
                             discretization=label))


def render(fig) -> np.ndarray:
    for a in fig.axes:
        if a.get_legend() is not None:
            a.get_legend().remove()
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(int)


def pixels(img, ax, rgb, tol=30, x_from=0.0) -> int:
    box = ax.get_window_extent()
    h = img.shape[0]
    x0 = int(box.x0 + x_from * (box.x1 - box.x0)) + 2
    crop = img[int(h - box.y1) + 2: int(h - box.y0) - 2, x0: int(box.x1) - 2]
    return int(np.sum(np.all(np.abs(crop - np.array(rgb)) <= tol, axis=2)))


def zooms(fig):
    """The insets (child axes) of a figure's panels that zoom on the steady force."""
    return [c for a in fig.axes for c in a.child_axes if "zoomed" in c.get_title(loc="left")]


def titled(fig, prefix):
    (ax,) = [a for a in fig.axes if a.get_title(loc="left").startswith(prefix)]
    return ax


def test_the_desired_curve_is_drawn_under_every_run():
    assert DESIRED_STYLE["zorder"] < 2  # under the runs' 2 (underneath) and 3 (on top)
    fig = force_figure(pressing(), compare=pressing(label="explicit", ripple=0.02))
    ax = titled(fig, "(a)")
    desired = [ln for ln in ax.get_lines() if ln.get_label() == "desired force"]
    runs = [ln for ln in ax.get_lines() if ln.get_label().startswith("contact force")]
    assert desired and len(runs) == 2
    assert all(d.get_zorder() < r.get_zorder() for d in desired for r in runs)
    fig = joint_figure(pressing(), "q1")
    ax = titled(fig, "(a)")
    (want,) = [ln for ln in ax.get_lines() if ln.get_label().endswith("desired")]
    assert all(want.get_zorder() < ln.get_zorder() for ln in ax.get_lines() if ln is not want)


def test_a_force_exactly_on_target_stays_visible():
    """After settling f = f_d exactly: the dashed target used to hide the curve."""
    fig = force_figure(pressing())
    img = render(fig)
    ax = titled(fig, "(a)")
    (zoom,) = zooms(fig)
    # the right part of the panel, where only the settled force is drawn, and the zoom
    # (measured: 57 pixels when the target was drawn over the force, 256 under it)
    assert pixels(img, ax, BLUE, x_from=0.55) > 150
    assert pixels(img, zoom, BLUE) > 150


def test_a_settled_force_is_zoomed_and_both_runs_show():
    smooth, rough = pressing(ripple=0.002), pressing(label="explicit", ripple=0.03, seed=1)
    fig = force_figure(smooth, compare=rough)
    (zoom,) = zooms(fig)
    assert zoom.get_title(loc="left").startswith("t ≥ 10 s")
    lo, hi = zoom.get_ylim()
    assert hi - lo < 0.1 and lo < 4.97 and hi > 5.03  # the steady ripple fills it
    img = render(fig)
    assert pixels(img, zoom, BLUE) > 200 and pixels(img, zoom, PALE_ORANGE) > 200


def test_no_zoom_when_the_force_does_not_settle():
    assert zooms(force_figure(pressing(settle=False))) == []


@pytest.mark.parametrize(("lo", "hi", "words", "absent"), [
    (-1.0, 50.0, "above: up to 50", "below"),
    (-48.1, 1.0, "below: down to -48.1", "above"),
    (-48.1, 50.0, "above: up to 50 N·m; below: down to -48.1 N·m", None),
])
def test_the_clipped_note_says_which_side(lo, hi, words, absent):
    text = clipped_sides(lo, hi, -2.0, 2.0, "N·m")
    assert words in text
    assert absent is None or absent not in text


def test_a_transient_leaving_through_the_top_is_noted_as_such():
    """The issue's case: the note said 'reaches -48.1 N m' for a curve leaving upwards."""
    r = pressing()
    t = r.t
    r.tau = np.column_stack([-48.0 + 60.0 * np.exp(-20.0 * t), np.zeros_like(t)])
    ax = titled(joint_figure(r, "q1"), "(e)")
    (note,) = [x.get_text() for x in ax.texts]
    assert "above: up to 12" in note and "below" not in note
    hi = ax.get_ylim()[1]
    assert r.tau[:, 0].max() > hi  # it does leave through the top


def task_space(n=500) -> SimResult:
    t = np.linspace(0.0, 2.0, n)
    x = np.column_stack([0.4 + 0.05 * np.cos(t), 0.05 * np.sin(t), np.full(n, 0.15)])
    return SimResult(
        t=t, q=np.column_stack([np.sin(t), np.cos(t), t]), v=np.zeros((n, 3)),
        tau=np.column_stack([np.cos(t), -np.sin(t), 1.0 + 0 * t]),
        contact_force=np.full((n, 1), 10.0), friction=np.zeros((n, 3)),
        disturbance=np.zeros((n, 3)),
        logs={"x": x, "x_des": x + 1e-4, "f_des": np.full((n, 1), 10.0)},
        joint_names=("a", "b", "c"),
        metadata=RunMetadata(contacts=({"frame": "tool", "plane_point": [0, 0, 0.15],
                                        "normal": [0, 0, 1], "offset": [0, 0, 0]},)))


def test_a_task_space_run_gets_a_joints_figure_not_empty_panels(tmp_path):
    files = write_figures(task_space(), tmp_path)
    assert [f.name for f in files] == ["joints.png", "force.png", "path.png"]
    fig = joints_figure(task_space())
    assert len(fig.axes) == 6  # (a) position and (b) control input of each of 3 joints
    assert [a.get_title(loc="left") for a in fig.axes[:2]] == ["(a) joint position",
                                                              "(b) control input"]
    assert all(len(a.get_lines()) == 1 for a in fig.axes)  # every panel has its curve
    assert not [t for a in fig.axes for t in a.texts if "no " in t.get_text()]
    renamed = write_figures(task_space(), tmp_path / "n", names={"joints": "j.png"})
    assert renamed[0].name == "j.png"
    with pytest.raises(ScaraPinError, match="'joints'"):
        write_figures(task_space(), tmp_path / "x", names={"nope": "n.png"})


def test_a_joints_figure_overlays_a_compared_run():
    fig = joints_figure(task_space(), compare=task_space())
    assert all(len(a.get_lines()) == 2 for a in fig.axes)


def test_a_joint_run_keeps_its_five_panel_figures(tmp_path):
    files = write_figures(pressing(), tmp_path)
    assert [f.name for f in files] == ["joint_q1.png", "force.png"]
