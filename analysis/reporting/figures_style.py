"""The look shared by every figure of the reporting: PNGs that a redraw writes byte for byte
(`save_png`), units in mathtext on every axis (`tex_unit`, the axis labels), one colour per
angle, the z range where grains are, a run's label, the panel grid of the map figures and
the averaging note of a figure's title; `Unsupported`, raised by a plot the data cannot
support.

Reporting (analysis.reporting): imports the pure analysis (profiles, _common, summary) and
the base layer of study at most; must not import study.engine or study.workflow, nor the
report, the campaign or the CLI (they import it). It imports no other figures_* module: they
all import it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import xarray as xr  # noqa: E402

from study.rundir import RunDir  # noqa: E402

from .. import profiles  # noqa: E402
from .._common import DILUTE_PACKING_FRACTION, axis_label, cell_mean, one_window, steady_windows_note  # noqa: E402
from ..summary import RunData  # noqa: E402


class Unsupported(Exception):
    """The data cannot support this figure; the message says why."""


#: PNG metadata of every figure: no "Software" entry (matplotlib's version string), so
#: a redraw of the same data writes the same bytes (Agg writes no timestamp).
PNG_METADATA = {"Software": None}
#: colours of a saved figure's palette (PNG colour type 3, 8 bits per pixel)
PALETTE_COLOURS = 256
#: the largest change of a pixel's channel (of 255) that `palette_png` made on the 430
#: committed figures (session 34); tests/test_figures.py holds a drawn map to it
PALETTE_MAX_ERROR = 16


def palette_png(png: bytes) -> bytes:
    """`png` (an RGB or opaque RGBA PNG) as a 256-colour palette PNG: Pillow's maximum
    coverage quantizer, no dithering, no metadata (Pillow writes no timestamp).
    Deterministic: the same pixels give the same bytes. A figure (flat fills, lines, text,
    one colour map) loses nothing visible. Measured on the committed figures (issue 40,
    /work/tmp/palettize.py in session 34): a pixel moves by at most PALETTE_MAX_ERROR of 255
    in any channel. Median cut, the other choice, moved one pixel by 83 and banded the
    colour bars. A transparent PNG is refused (a palette would drop its alpha)."""
    import io

    from PIL import Image

    with Image.open(io.BytesIO(png)) as im:
        im.load()
        if im.mode == "P":
            return png
        if im.mode in ("RGBA", "LA") and im.getchannel("A").getextrema()[0] < 255:
            raise ValueError("palette_png: the figure is transparent; save it opaque (facecolor, "
                             "transparent=False)")
        rgb = im.convert("RGB")
    pal = rgb.quantize(colors=PALETTE_COLOURS, method=Image.Quantize.MAXCOVERAGE, dither=Image.Dither.NONE)
    out = io.BytesIO()
    pal.save(out, format="PNG", optimize=True)
    return out.getvalue()


def save_png(fig, path, dpi: int = 110, **kw) -> Path:
    """`fig.savefig(path)` as a palette PNG (`palette_png`) without the metadata that
    changes between installs (PNG_METADATA): the one place the analysis saves a figure.
    The same figure writes the same bytes; an unchanged file is not rewritten."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata=PNG_METADATA, **kw)
    data = palette_png(buf.getvalue())
    path = Path(path)
    if not (path.is_file() and not path.is_symlink() and path.read_bytes() == data):
        if path.is_symlink():
            path.unlink()
        path.write_bytes(data)
    return path


def tex_unit(unit: str | None) -> str:
    """A reduced unit as written in the files ("sqrt(g D)", "m g D", "m g/D^2",
    "1/sqrt(D/g)") in mathtext ("$\\sqrt{gD}$", "$m g D$", ...); "1" (dimensionless)
    stays "1"."""
    if unit is None or unit.strip() in ("", "1"):
        return "1"
    u = re.sub(r"sqrt\(([^)]*)\)", lambda m: r"\sqrt{" + m.group(1).replace(" ", "") + "}", unit.strip())
    return f"${u}$"


def _label(da: xr.DataArray | None, name: str, unit: str) -> str:
    if da is not None and "long_name" in da.attrs:
        return axis_label(da)
    return f"{name} [{tex_unit(unit)}]"


def _short(symbol: str, da: xr.DataArray | None = None, unit: str | None = None) -> str:
    """A short axis label "symbol [unit]" (symbol in mathtext), the unit from the
    variable's `reduced_units` in mathtext (`tex_unit`; long names are in the docstrings
    and output-format.md; spelled out on an axis they do not fit)."""
    if unit is None:
        unit = da.attrs.get("reduced_units", "1") if da is not None else "1"
    return f"{symbol} [{tex_unit(unit)}]"


Z_LABEL = "$z$ [$D$]"
Y_LABEL = "$y$ [$D$]"
KE_LABEL = "kinetic energy per grain [$m g D$]"
I_LABEL = r"$\langle I\rangle$ [1]"
THETA_LABEL = r"$\theta$ [deg]"


def _colors(runs: Sequence[RunData]):
    thetas = [r.theta_deg for r in runs]
    lo, hi = min(thetas), max(thetas)
    cmap = plt.get_cmap("viridis")
    return [cmap(0.0 if hi == lo else 0.9 * (t - lo) / (hi - lo)) for t in thetas]


def _new_fig(figsize=(6, 4.2), **kw):
    return plt.subplots(figsize=figsize, layout="constrained", **kw)


def _ax(ax):
    if ax is None:
        _, ax = _new_fig()
    return ax


def _fields(runs: Sequence[RunData], *need: str) -> list[tuple[RunData, xr.Dataset]]:
    out = []
    for r in runs:
        if r.fields is None:
            continue
        if all(v in r.fields for v in need):
            out.append((r, one_window(r.fields)))
    if not out:
        raise Unsupported(f"no run has {RunDir.FIELDS} with {', '.join(need)}")
    return out


def _legend(ax, n, **kw):
    if n <= 14:
        ax.legend(fontsize=7, frameon=False, **kw)


def _grain_top(f: xr.Dataset) -> float:
    """`grain_top` of a fields dataset's y-averaged packing fraction."""
    if "packing_fraction" not in f:
        return float(f["z"].max())
    return profiles.grain_top(cell_mean(f["packing_fraction"], "y"))


def _zlim(ax, fs: Sequence[xr.Dataset], axis: str = "y") -> None:
    """Restrict the z axis to where grains are (0 to 1 D above the grain top)."""
    top = max(_grain_top(f) for f in fs)
    top = min(top + 1.0, max(float(f["z"].max()) for f in fs))
    (ax.set_ylim if axis == "y" else ax.set_xlim)(0, top)


def _dense(f: xr.Dataset) -> xr.DataArray:
    """Boolean over z: the y-averaged packing fraction >= DILUTE_PACKING_FRACTION."""
    return cell_mean(f["packing_fraction"], "y") >= DILUTE_PACKING_FRACTION


def _run_label(r: RunData) -> str:
    return r.label if RunDir(r.path).complete.exists() or not r.path.exists() else f"{r.label} (in progress)"


def averaging_note(runs: Sequence[RunData]) -> str:
    """The scene and the windows averaged, for a figure title ("" without fields), kept
    short: the windows on a second line when every run's statement is the same (a single
    run), else a pointer to report.md's table of runs (which names each run's)."""
    by_note: dict[str, list[str]] = {}
    for r in runs:
        if r.fields is None:
            continue
        by_note.setdefault(steady_windows_note(r.fields), []).append(f"{r.theta_deg:g}")
    if not by_note:
        return ""
    scenes = sorted({str(r.attr("title", "")).replace("chute-study run of ", "") for r in runs} - {""})
    head = f" — {', '.join(scenes)}" if scenes else ""
    if len(by_note) == 1:
        (txt, th), = by_note.items()
        return f"{head}\nθ = {', '.join(th)}°: averaged {txt}"
    return f"{head}; steady windows averaged per run: see report.md"


def _panel_figure(runs: Sequence[RunData], need: Sequence[str], panel: Callable):
    rs = [r for r in runs if r.fields is not None and all(v in r.fields for v in need)]
    if not rs:
        raise Unsupported(f"no run has {RunDir.FIELDS} with {', '.join(need)}")
    ncol = min(3, len(rs))
    nrow = math.ceil(len(rs) / ncol)
    fig, axes = _new_fig(figsize=(5.5 * ncol, 3.0 * nrow + 0.6), nrows=nrow, ncols=ncol, squeeze=False)
    fig.get_layout_engine().set(h_pad=0.1)  # room for a panel's note under its x label (arrows clipped)
    for ax, r in zip(axes.flat, rs):
        panel(r, ax=ax)
    for ax in list(axes.flat)[len(rs):]:
        ax.set_visible(False)
    return fig
