"""The paper-style figures (viz.figures) of synthetic results, and the summary table."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from scara_pin.errors import ScaraPinError
from scara_pin.results import RunMetadata, SimResult
from scara_pin.viz.figures import summary_table, write_figures

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"  # PNG specification, section 5.2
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
        assert_png(p, size=(7.0, 9.0))
    assert_png(paths[4])


def test_paper_names_and_dpi(tmp_path):
    paths = write_figures(scara_like(), tmp_path / "new" / "dir", names=PAPER_NAMES, dpi=60)
    assert [p.name for p in paths] == list(PAPER_NAMES.values())
    for p in paths[:4]:
        assert_png(p, dpi=60, size=(7.0, 9.0))


def test_six_joints_no_contact_no_force_figure(tmp_path):
    result = six_joint()
    paths = write_figures(result, tmp_path)
    # wrist_2 and wrist_3 have neither q_des nor s: no figure; no contact: no force figure
    assert [p.name for p in paths] == [f"joint_{n}.png" for n in result.joint_names[:4]]
    assert not (tmp_path / "force.png").exists()
    for p in paths:
        assert_png(p, size=(7.0, 9.0))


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
