"""What the palette PNGs cost in colour (issue 40): for every committed results/ PNG, the
full-colour original at a revision before the conversion (default 24338bf, session 33)
against `figures_style.palette_png` of it: the largest change of a pixel's channel (of
255), its 99.9th percentile, the sizes, and whether the committed file is exactly the
conversion of the original (what the regeneration redraws).

    .venv/bin/python bench/palette_error.py [REV]

Measured in session 34 at REV 24338bf: 430 files, 38.0 -> 11.6 MB, worst pixel 16 (one
channel of one pixel of brodu2013-spc10cal-down/figures/fig11_base_pressure.png), 99.9th
percentile at most 14 (median 3), all 430 committed files equal to the conversion.
"""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from analysis.reporting.figures_style import palette_png  # noqa: E402


def main(rev: str = "24338bf") -> int:
    files = subprocess.run(["git", "ls-files", "results/*.png"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    before = after = same = 0
    worst, p999 = (0, ""), []
    for f in files:
        if (ROOT / f).is_symlink():
            continue
        old = subprocess.run(["git", "show", f"{rev}:{f}"], cwd=ROOT, capture_output=True).stdout
        if not old:
            continue  # not at that revision
        new = palette_png(old)
        same += new == (ROOT / f).read_bytes()
        x = np.asarray(Image.open(io.BytesIO(old)).convert("RGB"), dtype=int)
        y = np.asarray(Image.open(io.BytesIO(new)).convert("RGB"), dtype=int)
        d = np.abs(x - y).max(axis=2)
        p999.append(float(np.percentile(d, 99.9)))
        if d.max() > worst[0]:
            worst = (int(d.max()), f)
        before += len(old)
        after += len(new)
    n = len(p999)
    print(f"{n} PNGs at {rev}: {before / 1e6:.1f} -> {after / 1e6:.1f} MB as palettes; worst pixel channel "
          f"change {worst[0]}/255 ({worst[1]}); 99.9th percentile median {np.median(p999):.0f}, max "
          f"{max(p999):.0f}; committed file == conversion of the original: {same}/{n}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(*sys.argv[1:]))
