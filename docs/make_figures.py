"""Make the README's figures from a real run: ``scara-pin paper --compare``.

The paper's scenario is run with both discretisations (implicit, the default, and explicit
overlaid), exactly as ``scara-pin paper --compare --no-replay --out DIR`` does, and three
of the run folder's figures are copied here, reduced to a 256-colour palette so that the
repository stays small:

* ``fig3_q1.png`` -> ``docs/fig3_q1_compare.png``
* ``fig5_q3.png`` -> ``docs/fig5_q3_compare.png``
* ``fig7_force.png`` -> ``docs/fig7_force.png``

::

    python docs/make_figures.py [OUTPUT_FOLDER]
"""

from __future__ import annotations

import contextlib
import io
import sys
import tempfile
from pathlib import Path

from PIL import Image

from scara_pin.app.cli import main as cli_main

#: Figure of the run folder -> file name in docs/.
COPIES = {
    "fig3_q1.png": "fig3_q1_compare.png",
    "fig5_q3.png": "fig5_q3_compare.png",
    "fig7_force.png": "fig7_force.png",
}


def main(out_dir: Path) -> list[Path]:
    """Run ``scara-pin paper --compare`` and copy its figures into ``out_dir``.

    Parameters
    ----------
    out_dir : pathlib.Path
        Folder of the PNG files (``docs/``).

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "paper"
        with contextlib.redirect_stdout(io.StringIO()):
            status = cli_main(["paper", "--compare", "--no-replay", "--out", str(run)])
        if status != 0:
            raise SystemExit(f"scara-pin paper --compare failed with status {status}")
        for name, target in COPIES.items():
            image = Image.open(run / name).convert("RGB")
            path = out_dir / target
            image.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(path,
                                                                              optimize=True)
            written.append(path)
    return written


if __name__ == "__main__":
    folder = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent
    for p in main(folder):
        print(f"wrote {p} ({p.stat().st_size} bytes)")
