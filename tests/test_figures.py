"""The paper-style figures (viz.figures) of synthetic results, and the summary table."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from scara_pin.errors import ScaraPinError
from scara_pin.results import RunMetadata, SimResult
from scara_pin.viz.figures import (
    force_figure,
    format_seconds,
    joint_figure,
    metric_title,
    run_caption,
    summary_table,
    write_figures,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"  # PNG specification, section 5.2
JOINT_SIZE = (7.0, 11.0)  # inches of a joint figure
PAPER_NAMES = {"q1": "fig3_q1.png", "q2": "fig4_q2.png", "q3": "fig5_q3.png",
               "d1": "fig6_d1.png", "force": "fig7_force.png"}


def scara_like(n: int = 400, *, discretization: str | None = "explicit",
               chatter: float = 0.05) -> SimResult:
    """A run shaped like Section IV: q1..q3 tracking sines, d1 under force control."""
    t = np.linspace(0.0, 10.0, n)
    q_des = np.column_stack([0.1 * np.sin(t), 0.2 * np.cos(t), 0.1 * np.sin(t),
                             np.full(n, np.nan)])
    decay = np.exp(-2.0 * t)[:, None]
    q = q_des.copy()
    q[:, :3] += (np.pi / 4 - q_des[0, :3]) * decay
    q[:, 3] = 0.51 * (1.0 - np.exp(-t))
    s = 5.0 * (q - np.nan_to_num(q_des)) * decay
    sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)[:, None]
    tau = -40.0 * s - chatter * sign
    f = np.clip(500.0 * (q[:, 3] - 0.5), 0.0, None)[:, None]
    meta = RunMetadata(joint_kinds={"q1": "revolute", "q2": "revolute", "q3": "revolute",
                                    "d1": "prismatic"}, discretization=discretization)
    return SimResult(
        t=t, q=q, v=np.gradient(q, t, axis=0), tau=tau, contact_force=f,
        friction=np.zeros((n, 4)), disturbance=np.zeros((n, 4)),
        logs={"q_des": q_des, "s": s, "f_des": np.full((n, 1), 5.0)},
        joint_names=("q1", "q2", "q3", "d1"), metadata=meta,
    )


def six_joint(n: int = 300, *, with_logs: bool = True) -> SimResult:
    """A UR5-like run, no contact; joints 5 and 6 carry no desired trajectory nor s."""
    t = np.linspace(0.0, 3.0, n)
    q_des = np.column_stack([0.3 * np.sin((k + 1) * t) for k in range(6)])
    q_des[:, 4:] = np.nan
    q = np.nan_to_num(q_des) + 0.2 * np.exp(-3.0 * t)[:, None]
    s = q - np.nan_to_num(q_des)
    s[:, 4:] = np.nan
    names = tuple(f"{j}_joint" for j in ("shoulder_pan", "shoulder_lift", "elbow",
                                         "wrist_1", "wrist_2", "wrist_3"))
    return SimResult(
        t=t, q=q, v=np.zeros((n, 6)), tau=np.cos(t)[:, None] * np.ones((1, 6)),
        contact_force=np.zeros((n, 0)), friction=np.zeros((n, 6)),
        disturbance=np.zeros((n, 6)),
        logs={"q_des": q_des, "s": s} if with_logs else {}, joint_names=names,
    )


def assert_png(path: Path, dpi: int = 100, size: tuple[float, float] | None = None) -> None:
    assert path.is_file()
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[2] in (3, 4)
    if size is not None:  # figure inches * dpi, within a pixel of rounding
        w, h = size
        assert abs(img.shape[0] - h * dpi) <= 1 and abs(img.shape[1] - w * dpi) <= 1


def test_scara_default_names_and_png(tmp_path):
    paths = write_figures(scara_like(), tmp_path)
    assert [p.name for p in paths] == ["joint_q1.png", "joint_q2.png", "joint_q3.png",
                                       "joint_d1.png", "force.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in paths)
    for p in paths[:4]:
        assert_png(p, size=JOINT_SIZE)
    assert_png(paths[4])


def test_paper_names_and_dpi(tmp_path):
    paths = write_figures(scara_like(), tmp_path / "new" / "dir", names=PAPER_NAMES, dpi=60)
    assert [p.name for p in paths] == list(PAPER_NAMES.values())
    for p in paths[:4]:
        assert_png(p, dpi=60, size=JOINT_SIZE)


def test_six_joints_no_contact_no_force_figure(tmp_path):
    result = six_joint()
    paths = write_figures(result, tmp_path)
    # wrist_2 and wrist_3 have neither q_des nor s: no figure; no contact: no force figure
    assert [p.name for p in paths] == [f"joint_{n}.png" for n in result.joint_names[:4]]
    assert not (tmp_path / "force.png").exists()
    for p in paths:
        assert_png(p, size=JOINT_SIZE)


def test_no_logs_plots_every_joint(tmp_path):
    paths = write_figures(six_joint(with_logs=False), tmp_path)
    assert len(paths) == 6
    for p in paths:
        assert_png(p)


def test_missing_q_des_still_draws(tmp_path):
    result = scara_like()
    del result.logs["q_des"]
    del result.logs["f_des"]
    paths = write_figures(result, tmp_path)
    assert len(paths) == 5  # every joint still has s; contacts still give the force figure
    for p in paths:
        assert_png(p)


def test_compare_overlay(tmp_path):
    explicit = scara_like(discretization="explicit", chatter=0.5)
    implicit = scara_like(n=250, discretization="implicit", chatter=0.0)
    plain = write_figures(explicit, tmp_path / "plain")
    both = write_figures(explicit, tmp_path / "both", compare=implicit)
    assert [p.name for p in both] == [p.name for p in plain]
    for a, b in zip(plain, both, strict=True):
        assert_png(b)
        assert mpimg.imread(a).shape == mpimg.imread(b).shape
        assert a.read_bytes() != b.read_bytes()  # the overlay changed the pixels


def test_compare_same_labels_and_partial_joints(tmp_path):
    a = scara_like(discretization=None)
    b = scara_like(discretization=None)
    b.joint_names = ("q1", "q2", "x", "y")
    paths = write_figures(a, tmp_path, compare=b)
    assert len(paths) == 5


def test_compare_without_common_joint(tmp_path):
    b = scara_like()
    b.joint_names = ("a", "b", "c", "d")
    with pytest.raises(ScaraPinError, match="none of the result's"):
        write_figures(scara_like(), tmp_path, compare=b)


@pytest.mark.parametrize(
    ("attr", "bad", "pattern"),
    [
        ("q", lambda r: r.q[:-1], r"result\.q has shape \(399, 4\); expected \(N, nv = 4 "),
        ("tau", lambda r: r.tau[:, :3], r"result\.tau has shape \(400, 3\); expected"),
        ("contact_force", lambda r: r.contact_force[:7],
         r"result\.contact_force has shape \(7, 1\)"),
        ("v", lambda r: r.v[:10], r"result\.v has shape \(10, 4\); expected \(400, \.\.\.\)"),
    ],
)
def test_inconsistent_lengths(tmp_path, attr, bad, pattern):
    result = scara_like()
    setattr(result, attr, bad(result))
    with pytest.raises(ScaraPinError, match=pattern):
        write_figures(result, tmp_path)
    assert not any(tmp_path.iterdir())  # nothing half-written


@pytest.mark.parametrize("log", ["q_des", "s", "f_des"])
def test_inconsistent_log(tmp_path, log):
    result = scara_like()
    result.logs[log] = result.logs[log][:-5]
    with pytest.raises(ScaraPinError, match=rf"result\.logs\['{log}'\] has shape \(395, "):
        write_figures(result, tmp_path)


def test_compare_is_checked(tmp_path):
    other = scara_like()
    other.t = other.t[:-1]
    with pytest.raises(ScaraPinError, match=r"compare\.q has shape \(400, 4\)"):
        write_figures(scara_like(), tmp_path, compare=other)


def test_bad_names_and_kinds(tmp_path):
    with pytest.raises(ScaraPinError, match="neither joints"):
        write_figures(scara_like(), tmp_path, names={"q9": "x.png"})
    with pytest.raises(ScaraPinError, match="same file"):
        write_figures(scara_like(), tmp_path, names={"q1": "a.png", "q2": "a.png"})
    result = scara_like()
    result.metadata.joint_kinds["d1"] = "spherical"
    with pytest.raises(ScaraPinError, match=r"joint_kinds'\]\['d1'\] is 'spherical'"):
        write_figures(result, tmp_path)
    with pytest.raises(ScaraPinError, match="no samples"):
        empty = scara_like()
        for name in ("t", "q", "v", "tau", "contact_force", "friction", "disturbance"):
            setattr(empty, name, getattr(empty, name)[:0])
        empty.logs = {}
        write_figures(empty, tmp_path)


def test_long_chattering_run(tmp_path):
    # 200k samples of a sign-switching input: Agg must not overflow its path limit
    paths = write_figures(scara_like(n=200_000, chatter=1.0), tmp_path, dpi=50)
    assert len(paths) == 5


def test_summary_table():
    summary = {
        "joint_names": ["q1", "q2", "q3", "d1"],
        "tracking_rmse": np.array([0.0123, 0.0456, 0.00789, np.nan]),
        "steady_max_abs_error": [1.5e-4, 2.5e-4, 3.5e-4, 4.5e-4],
        "reaching_time": [0.61, 0.42, None, 1.9],
        "final_force": 4.98765,
        "control_total_variation_per_s": np.array([12.0, 34.0, 56.0, 78.0]),
        "scenario": {"ignored": True},
    }
    text = summary_table(summary)
    lines = text.splitlines()
    assert len(lines) <= 20
    assert lines[0].split() == ["metric", "q1", "q2", "q3", "d1"]
    for key in summary:
        if key not in ("joint_names", "scenario"):
            assert key in text
    assert "scenario" not in text
    row = {ln.split()[0]: ln.split()[1:] for ln in lines[2:]}
    assert row["tracking_rmse"] == ["0.0123", "0.0456", "0.00789", "n/a"]
    assert row["steady_max_abs_error"] == ["0.00015", "0.00025", "0.00035", "0.00045"]
    assert row["reaching_time"] == ["0.61", "0.42", "n/a", "1.9"]
    assert row["final_force"] == ["4.988"]
    assert row["control_total_variation_per_s"] == ["12", "34", "56", "78"]
    assert len({len(ln) for ln in lines[:1] + lines[2:4]}) == 1  # fixed width


def test_summary_table_edge_cases():
    text = summary_table({"final_force": [1.0, 2.0], "message": "ok"})
    assert "1, 2" in text and "ok" in text
    assert "(no metrics)" in summary_table({})
    many = summary_table({f"m{i}": float(i) for i in range(40)})
    assert len(many.splitlines()) <= 21 and "more metric" in many
    with pytest.raises(ScaraPinError, match="expected a dict"):
        summary_table([1, 2])  # type: ignore[arg-type]


# -------------------------------------------------------------------------- what the figures show
BLUE, ORANGE = (31, 119, 180), (255, 127, 14)  # matplotlib's tab:blue and tab:orange


def chattering_pair(n: int = 4000) -> tuple[SimResult, SimResult]:
    """An 'implicit' run with a small smooth error, and an 'explicit' one whose e, s and
    tau chatter in bands that cover the implicit curves entirely."""
    smooth = scara_like(n, discretization="implicit", chatter=0.0)
    rough = scara_like(n, discretization="explicit", chatter=0.0)
    sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)[:, None]
    rough.q = rough.q + 0.3 * sign * np.array([1.0, 1.0, 1.0, 0.0])
    rough.logs["s"] = rough.logs["s"] + 20.0 * sign
    rough.tau = rough.tau + 5.0 * sign
    return smooth, rough


def panel(fig, prefix: str, label: str | None = None):
    """The axes whose left title starts with ``prefix`` (and ends with ``label``)."""
    found = [ax for ax in fig.axes if ax.get_title(loc="left").startswith(prefix)
             and (label is None or ax.get_title(loc="left").endswith(label))]
    assert len(found) == 1, [ax.get_title(loc="left") for ax in fig.axes]
    return found[0]


def render(fig) -> np.ndarray:
    """The figure's pixels (RGB), drawn once with its legends removed."""
    for a in fig.axes:
        if a.get_legend() is not None:
            a.get_legend().remove()
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(int)


def colour_pixels(img: np.ndarray, ax, rgb: tuple[int, int, int], tol: int = 25) -> int:
    """Pixels of colour ``rgb`` inside ``ax`` (its frame excluded) of a rendered figure."""
    box = ax.get_window_extent()
    h = img.shape[0]
    crop = img[int(h - box.y1) + 2 : int(h - box.y0) - 2, int(box.x0) + 2 : int(box.x1) - 2]
    return int(np.sum(np.all(np.abs(crop - np.array(rgb)) <= tol, axis=2)))


@pytest.mark.parametrize("smooth_first", [True, False])
def test_compare_draws_the_smoother_run_on_top(smooth_first):
    smooth, rough = chattering_pair()
    runs = (smooth, rough) if smooth_first else (rough, smooth)
    fig = joint_figure(runs[0], "q3", compare=runs[1])
    img = render(fig)
    smooth_colour = BLUE if smooth_first else ORANGE
    for prefix in ("(a)", "(b)", "(c)"):
        # the smooth curve lies inside the rough band: seen only if drawn over it, opaque
        # (in (a) the dashed desired trajectory covers part of it)
        assert colour_pixels(img, panel(fig, prefix), smooth_colour) > 250, prefix


@pytest.mark.parametrize("smooth_first", [True, False])
def test_compare_draws_s_and_tau_side_by_side(smooth_first):
    smooth, rough = chattering_pair()
    runs = (smooth, rough) if smooth_first else (rough, smooth)
    fig = joint_figure(runs[0], "q3", compare=runs[1])
    img = render(fig)
    colours = (BLUE, ORANGE)
    for prefix in ("(d)", "(e)"):
        for run, colour, other in zip(runs, colours, colours[::-1], strict=True):
            ax = panel(fig, prefix, run.metadata.discretization)
            assert colour_pixels(img, ax, colour) > 250, (prefix, run.metadata.discretization)
            assert colour_pixels(img, ax, other) == 0
        # each on its own y-range: the smooth run's is far narrower than the rough one's
        lo_s, hi_s = panel(fig, prefix, "implicit").get_ylim()
        lo_r, hi_r = panel(fig, prefix, "explicit").get_ylim()
        assert hi_s - lo_s < 0.5 * (hi_r - lo_r)


def _notes(ax) -> list[str]:
    return [t.get_text() for t in ax.texts]


def test_s_and_tau_are_ranged_after_the_transient():
    result = scara_like(2000, chatter=0.01)  # s and tau decay from a large start
    fig = joint_figure(result, "q1")
    t = result.t
    after = t >= t[0] + 0.1 * (t[-1] - t[0])
    for prefix, y in (("(d)", result.logs["s"][:, 0]), ("(e)", result.tau[:, 0])):
        ax = panel(fig, prefix)
        lo, hi = ax.get_ylim()
        assert lo <= y[after].min() and y[after].max() <= hi  # all of the steady part shows
        assert hi - lo < 0.3 * np.ptp(y)  # ... on a range that the transient does not set
        peak = y[np.argmax(np.abs(y))]
        (note,) = _notes(ax)
        assert "clipped" in note and f"{peak:.3g}" in note and "t < 1 s" in note
    # a signal with no transient keeps its whole range and gets no note
    steady = scara_like(2000)
    steady.logs["s"][:, 0] = np.sin(steady.t)
    ax = panel(joint_figure(steady, "q1"), "(d)")
    assert _notes(ax) == []
    lo, hi = ax.get_ylim()
    assert lo < -0.99 and hi > 0.99


def test_log_error_panel_shows_small_steady_errors():
    result = scara_like(2000)
    t = result.t
    e = 0.5 * np.exp(-3.0 * t) + 3e-5 * (1.5 + np.sin(7.0 * t))  # steady 1.5e-5 .. 7.5e-5
    result.q[:, 2] = result.logs["q_des"][:, 2] + e
    fig = joint_figure(result, "q3")
    ax = panel(fig, "(c)")
    assert ax.get_yscale() == "log"
    lo, hi = ax.get_ylim()
    assert lo < 1.5e-5 and hi > 0.5
    (line,) = ax.get_lines()
    np.testing.assert_allclose(line.get_ydata(), np.abs(e))
    # on the linear panel the same steady error is below one pixel of its 0.5 rad range
    lo, hi = panel(fig, "(b)").get_ylim()
    assert 7.5e-5 / (hi - lo) < 1e-3
    # a joint without a desired trajectory says so in (c) too
    del result.logs["q_des"]
    assert _notes(panel(joint_figure(result, "q3"), "(c)")) == ["no desired trajectory"]


def test_force_figure_has_a_logarithmic_error_panel():
    result = scara_like(2000)
    fig = force_figure(result)
    ax = panel(fig, "(b)")
    assert ax.get_yscale() == "log"
    (line,) = ax.get_lines()
    f = result.contact_force[:, 0]
    err = np.abs(f - 5.0)
    np.testing.assert_allclose(line.get_ydata(), np.where(err > 0, err, np.nan))
    with pytest.raises(ScaraPinError, match="no contact"):
        force_figure(six_joint())


CONTROLLER = (
    {"law": "SlidingModeTracker", "joints": ["q1", "q2", "q3"], "switching": "unit_vector",
     "discretization": "implicit"},
    {"law": "IntegralSlidingModeForce", "joints": ["d1"], "switching": "sign",
     "discretization": "implicit"},
)


def test_titles_say_how_the_run_was_made():
    result = scara_like(discretization="implicit")
    result.metadata = result.metadata.replace(dt=1e-3, control_period=2e-3,
                                              controller=CONTROLLER,
                                              contacts=({"joint": "d1", "k": 500.0, "d0": 0.5},))
    title = joint_figure(result, "q1").get_suptitle()
    assert title == ("Rotational joint q1\nimplicit, unit_vector switching, dt = 1 ms, "
                     "control period = 2 ms")
    assert "sign switching" in joint_figure(result, "d1").get_suptitle()
    assert "sign switching" in force_figure(result).get_suptitle()  # the contact joint's law
    # compared runs: what they share is said once, what differs with "vs"
    other = scara_like(discretization="explicit")
    other.metadata = other.metadata.replace(dt=5e-4, control_period=2e-3,
                                            controller=CONTROLLER)
    title = joint_figure(result, "q1", compare=other).get_suptitle()
    assert title.splitlines()[1] == ("implicit vs explicit, unit_vector switching, "
                                     "dt = 1 ms vs 0.5 ms, control period = 2 ms")
    # metadata that says nothing: the title says nothing either
    bare = scara_like(discretization=None)
    assert joint_figure(bare, "q1").get_suptitle() == "Rotational joint q1"
    assert force_figure(bare).get_suptitle() == "Contact force of the end effector"


def test_run_caption_and_format_seconds():
    meta = RunMetadata(dt=1e-3, controller=CONTROLLER)
    # no metadata.discretization: the laws' (the same for both) is said
    assert run_caption(meta) == ("implicit, switching unit_vector (q1, q2, q3), sign (d1), "
                                 "dt = 1 ms")
    assert run_caption(meta, joints=["q2"]) == "implicit, unit_vector switching, dt = 1 ms"
    assert run_caption(RunMetadata()) == ""
    assert run_caption(RunMetadata(dt=1e-3), RunMetadata()) == "dt = 1 ms vs unknown"
    with pytest.raises(ScaraPinError, match=r"others\[0\] is a dict"):
        run_caption(meta, {"dt": 1e-3})  # type: ignore[arg-type]
    assert [format_seconds(x) for x in (2.5, 1e-3, 5e-4, 2e-5, 0.0)] == [
        "2.5 s", "1 ms", "0.5 ms", "20 µs", "0 s"]


@pytest.mark.parametrize(
    ("key", "kinds", "title"),
    [
        ("steady_max_abs_error.q3", None, "steady max |e| q3 [rad]"),
        ("steady_max_abs_error.d1", {"d1": "prismatic"}, "steady max |e| d1 [m]"),
        ("tracking_rmse.q1", {"d1": "prismatic"}, "tracking RMSE q1 [rad]"),
        ("control_total_variation_per_s.d1", {"d1": "prismatic"},
         "control total variation d1 [N/s]"),
        ("steady_control_total_variation_per_s.q2", None,
         "steady control total variation q2 [N·m/s]"),
        ("sampling_band.q1", None, "sampling band q1 [rad/s]"),
        ("final_force", None, "final force [N]"),
        ("steady_max_force_error", None, "steady max |f − f_d| [N]"),
        ("reaching_time", None, "reaching time [s]"),
        ("contact_losses", None, "contact losses"),
        ("vary.plant.mass", None, "plant.mass (varied)"),
        ("holds.force beta > A+B (d1)", None, "force beta > A+B (d1) holds"),
        ("some_new_metric.q1", None, "some new metric q1"),
    ],
)
def test_metric_title(key, kinds, title):
    assert metric_title(key, kinds) == title


def test_metric_title_errors():
    with pytest.raises(ScaraPinError, match=r"joint_kinds\['q1'\] is 'ball'"):
        metric_title("tracking_rmse.q1", {"q1": "ball"})
    with pytest.raises(ScaraPinError, match="expected a str"):
        metric_title(3)  # type: ignore[arg-type]


def test_continuous_joint_is_plotted_as_an_unwrapped_angle(tmp_path):
    """A continuous joint's q holds (cos, sin): the figures plot its angle, unwrapped, and
    its error against q_des has no 2 pi jumps."""
    n = 500
    t = np.linspace(0.0, 2.0, n)
    angle = 4.0 * t  # 0 .. 8 rad: wraps past pi twice
    q_des = (angle + 0.01)[:, None]
    result = SimResult(
        t=t, q=np.column_stack([np.cos(angle), np.sin(angle)]), v=np.full((n, 1), 4.0),
        tau=np.zeros((n, 1)), contact_force=np.zeros((n, 0)), friction=np.zeros((n, 1)),
        disturbance=np.zeros((n, 1)), logs={"q_des": q_des, "s": np.zeros((n, 1))},
        joint_names=("wheel",),
        metadata=RunMetadata(joint_kinds={"wheel": "continuous"}),
    )
    fig = joint_figure(result, "wheel")
    tracked = panel(fig, "(a)").get_lines()[0].get_ydata()
    np.testing.assert_allclose(tracked, angle, atol=1e-12)
    error = panel(fig, "(b)").get_lines()[0].get_ydata()
    np.testing.assert_allclose(error, -0.01, atol=1e-12)
    assert panel(fig, "(a)").get_ylabel() == "wheel [rad]"
    assert [p.name for p in write_figures(result, tmp_path)] == ["joint_wheel.png"]
