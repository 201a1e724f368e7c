"""The renderer the figures of one size share inside png_bytes (scara_pin.viz.figure_style)."""

from __future__ import annotations

import io

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from PIL import Image

from scara_pin.viz import figure_style
from scara_pin.viz.figures import joint_figure, write_figures
from tests.test_figures import scara_like


def _own_renderer(canvas: FigureCanvasAgg) -> RendererAgg:
    """What a plain Agg canvas does: a new renderer for each figure."""
    w, h = canvas.get_width_height(physical=True)
    return RendererAgg(w, h, canvas.figure.dpi)


def test_shared_renderers_give_the_bytes_of_a_renderer_per_figure(tmp_path, monkeypatch):
    result = scara_like()
    other = scara_like(discretization="implicit", chatter=0.0)
    shared = write_figures(result, tmp_path / "shared", compare=other)
    shared += write_figures(result, tmp_path / "shared_again", part=(0, 2))  # after other sizes
    with monkeypatch.context() as m:
        m.setattr(figure_style, "_shared_renderer", _own_renderer)
        alone = write_figures(result, tmp_path / "alone", compare=other)
        alone += write_figures(result, tmp_path / "alone_again", part=(0, 2))
    assert len(shared) == len(alone) == 8
    for a, b in zip(shared, alone, strict=True):
        assert a.name == b.name
        assert a.read_bytes() == b.read_bytes(), a.name


def test_figures_of_one_size_share_a_renderer_and_all_one_math_text_parser():
    result = scara_like()
    figure_style.png_bytes(joint_figure(result, "q1"), 100)
    figure_style.png_bytes(joint_figure(result, "q2"), 100)
    figure_style.png_bytes(joint_figure(result, "q1", dpi=50), 50)
    keys = [k for k in figure_style._RENDERERS if k[1:] in ((700, 1100, 100), (350, 550, 50))]
    assert len(keys) == 2  # one renderer for both figures of 7 x 11 in at 100 dpi
    parsers = {id(figure_style._RENDERERS[k].mathtext_parser) for k in keys}
    assert len(parsers) == 1


def test_a_figure_drawn_by_png_bytes_is_still_the_users_to_save(tmp_path):
    result = scara_like()
    fig = joint_figure(result, "q1")
    ours = figure_style.png_bytes(fig, 100)
    assert "renderer" not in vars(fig.canvas)  # the shared renderer was handed back
    fig.savefig(tmp_path / "mine.png", dpi=100)  # its own renderer, as any Agg canvas
    assert isinstance(fig.canvas.get_renderer(), RendererAgg)
    assert fig.canvas.get_renderer() is not next(iter(figure_style._RENDERERS.values()))
    # the same picture (savefig lays the figure out twice; a few pixels may differ)
    a = np.asarray(Image.open(io.BytesIO(ours)).convert("RGB"), dtype=int)
    b = np.asarray(Image.open(tmp_path / "mine.png").convert("RGB"), dtype=int)
    assert a.shape == b.shape
    assert np.mean(np.any(a != b, axis=2)) < 1e-3


def test_a_forked_process_draws_with_its_own_renderers_and_fonts():
    """A process forked after this one drew (a run's drawing processes forked from a
    user's process, or from a test's) starts with none of its shared renderers: their
    math-text parser holds fonts whose file description a fork shares, and processes
    drawing through it at the same time corrupt each other's glyphs (seen in CI as
    FreeType's "invalid outline").  Three children draw at once, twice each: the bytes
    this process drew."""
    import os

    result = scara_like()
    names = ("q1", "q2", "q3", "d1")
    want = [figure_style.png_bytes(joint_figure(result, n), 100) for n in names]
    assert figure_style._RENDERERS  # this process keeps a renderer (and its fonts)
    children = []
    for _ in range(3):
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the child's outcome is read by the parent
            os.close(r)
            try:
                ok = not figure_style._RENDERERS and all(
                    figure_style.png_bytes(joint_figure(result, n), 100) == b
                    for _ in range(2) for n, b in zip(names, want, strict=True))
                word = b"same" if ok else b"different"
            except Exception as exc:  # reported to the parent
                word = f"error: {exc}".encode()
            os.write(w, word)
            os._exit(0)
        os.close(w)
        children.append((pid, r))
    said = []
    for pid, r in children:
        said.append(os.read(r, 1000).decode())
        os.close(r)
        os.waitpid(pid, 0)
    assert said == ["same"] * 3


def test_png_bytes_are_the_pixels_and_fields_matplotlib_writes():
    """png_bytes encodes the drawn canvas itself (no alpha channel on an opaque figure, the
    fastest zlib level): the pixels, the resolution and the Software field of matplotlib's
    own print_png of the same drawing."""
    fig = joint_figure(scara_like(), "q1")
    ours = Image.open(io.BytesIO(figure_style.png_bytes(fig, 100)))
    buf = io.BytesIO()
    FigureCanvasAgg(fig).print_png(buf)  # the same figure, laid out and drawn again
    theirs = Image.open(io.BytesIO(buf.getvalue()))
    assert ours.mode == "RGB" and theirs.mode == "RGBA"
    rgba = np.asarray(theirs)
    assert np.all(rgba[..., 3] == 255)
    assert np.array_equal(np.asarray(ours), rgba[..., :3])
    assert ours.info["Software"] == theirs.info["Software"]
    assert ours.info["dpi"] == theirs.info["dpi"]


def test_a_figure_with_transparent_pixels_keeps_its_alpha():
    fig = joint_figure(scara_like(), "q1")
    fig.patch.set_alpha(0.0)  # a transparent background
    image = Image.open(io.BytesIO(figure_style.png_bytes(fig, 100)))
    assert image.mode == "RGBA"
    assert np.asarray(image)[..., 3].min() == 0
