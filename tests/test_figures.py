"""The figures read like the paper's: units on every axis in mathtext, a visible arrow
key that says what it clipped, distinguishable reference curves, Fig. 5 without the
arrested tail or the wrapped distance, and PNGs that a redraw writes byte for byte."""

import dataclasses

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.colors import to_rgb  # noqa: E402
from matplotlib.quiver import QuiverKey  # noqa: E402

from analysis.reporting import figures_history, figures_maps, figures_profiles, figures_rheology  # noqa: E402
from analysis.reporting import figures_style  # noqa: E402
from analysis.summary import load_run  # noqa: E402
from analysis.synthetic import SyntheticFlow, write_run  # noqa: E402


@pytest.fixture(scope="module")
def convective(tmp_path_factory):
    return write_run(tmp_path_factory.mktemp("conv") / "theta_deg=20", SyntheticFlow.convective())


def _keys(ax) -> list[QuiverKey]:
    return [a for a in ax.get_children() if isinstance(a, QuiverKey)]


def test_tex_unit_writes_the_reduced_units_in_mathtext():
    assert figures_style.tex_unit("sqrt(g D)") == r"$\sqrt{gD}$"
    assert figures_style.tex_unit("sqrt(D/g)") == r"$\sqrt{D/g}$"
    assert figures_style.tex_unit("m g D") == "$m g D$"
    assert figures_style.tex_unit("D") == "$D$"
    assert figures_style.tex_unit("1") == "1"


def test_velocity_map_key_is_not_white_on_white_and_axes_name_units(convective):
    run = load_run(convective)
    ax = figures_maps.plot_velocity_map(run)
    (key,) = _keys(ax)
    # the key is drawn outside the axes, on the figure's face colour: not in it
    assert to_rgb(key.color) != to_rgb(ax.figure.get_facecolor())
    assert to_rgb(key.color) != (1.0, 1.0, 1.0)
    assert r"$\sqrt{gD}$" in key.text.get_text()
    assert ax.get_xlabel() == "$y$ [$D$]" and ax.get_ylabel() == "$z$ [$D$]"
    cbar = ax.figure.axes[-1]
    assert r"[$\sqrt{gD}$]" in cbar.get_ylabel()
    plt.close("all")


def test_clipped_arrows_are_explained_in_the_figure(convective):
    run = load_run(convective)
    f = run.fields.copy()
    y = f["y"].values
    stride = max(1, int(round((y.max() - y.min()) / figures_maps.ARROWS_ACROSS / np.diff(y).mean())))
    # one fast node among those that get an arrow (every stride-th, in the dense flow)
    fast = (f["y"] == y[stride * (y.size // stride // 2)]) & (f["z"] == f["z"].values[2 * stride])
    f["velocity_y"] = f["velocity_y"].where(~fast, 50.0)
    ax = figures_maps.plot_velocity_map(dataclasses.replace(run, fields=f))
    notes = [t.get_text() for t in ax.texts if "clipped" in t.get_text()]
    assert len(notes) == 1 and "longer than 2× the key" in notes[0]
    plt.close("all")


def test_kinetic_energy_axes_name_units(convective):
    ax = figures_history.plot_kinetic_energy_history([load_run(convective)])
    assert ax.get_xlabel() == r"$t$ [$\sqrt{D/g}$]"
    assert ax.get_ylabel().endswith("[$m g D$]")
    plt.close("all")


def test_bagnold_curve_is_labelled_in_mathtext(convective):
    ax = figures_profiles.plot_fig14([load_run(convective)])
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert r"$1-(1-\zeta)^{3/2}$" in labels
    assert "$" in ax.get_xlabel() and "$" in ax.get_ylabel()
    plt.close("all")


def test_local_rheology_paper_curves_differ_in_style(convective):
    # a regime that is neither of the paper's branches: both curves thin, still told apart
    for regime in ("oscillating", "convective"):
        ax = figures_rheology.plot_local_rheology(load_run(convective), regime=regime)
        paper = [ln for ln in ax.get_lines() if ln.get_label().startswith("paper's")]
        assert len(paper) == 2
        assert paper[0].get_linestyle() != paper[1].get_linestyle()
        legend = [t.get_text() for t in ax.get_legend().get_texts()]
        assert all(ln.get_label() in legend for ln in paper)
        plt.close("all")


def test_fig05_stops_an_arrested_run_where_it_stopped_and_ignores_a_wrapped_distance(tmp_path):
    run = write_run(tmp_path / "theta_deg=13", SyntheticFlow.unidirectional(13.0, kinetic_energy=1.0))
    with xr.open_dataset(run / "timeseries.nc") as ds:
        ts = ds.load()
    n = ts.sizes["t"]
    ke = ts["kinetic_energy"].values.copy()
    ke = np.maximum(ke, 0.02)  # the drop's energy
    ke[n // 2:] = 1e-14  # the pile stopped halfway: the solver's noise floor after
    ts["kinetic_energy"].values[:] = ke
    ts["velocity_x"].values[n // 2:] = 0.0
    good = ts["distance"].values.copy()
    ts["distance"].values[:] = np.where(np.arange(n) > n // 3, -good, good)  # image flags wrapped
    ts.to_netcdf(run / "timeseries.nc")
    ax = figures_history.plot_fig05([load_run(run)])
    assert ax.get_ylim()[0] > 1e-4  # the y range is the flowing data's
    curve, marker = ax.get_lines()[:2]
    x, y = curve.get_data()
    assert len(y) == n // 2 + 1 and np.all(np.asarray(x) >= 0) and min(y) == pytest.approx(1e-3)
    assert marker.get_marker() == "X" and marker.get_xdata()[0] == pytest.approx(x[-1])
    # the distance is the integral of <v_x>, not the wrapped record
    v = ts["velocity_x"].values
    assert x[n // 2] == pytest.approx(float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(ts["t"].values))))
    assert any(t.get_text().startswith("arrested here") for t in ax.get_legend().get_texts())
    plt.close("all")


def test_a_redraw_writes_the_same_bytes_without_version_metadata(convective, tmp_path):
    a = figures_maps.draw_overview(convective, tmp_path / "a").read_bytes()
    b = figures_maps.draw_overview(convective, tmp_path / "b").read_bytes()
    assert a == b
    assert b"Software" not in a and b"matplotlib" not in a.lower()


def test_a_saved_figure_is_a_palette_png_within_its_stated_colour_error(convective, tmp_path):
    """save_png writes 8-bit palette PNGs (issue 40: a third of the bytes). Against the
    full-colour drawing of the same figure (a velocity map: a colour map, arrows, text),
    no pixel's channel moves by more than PALETTE_MAX_ERROR of 255 (measured on the
    committed figures); a transparent figure is refused, not flattened."""
    import io

    from PIL import Image

    png = figures_maps.draw_overview(convective, tmp_path / "p")
    with Image.open(png) as im:
        assert im.mode == "P"
        pal = np.asarray(im.convert("RGB"), dtype=int)
    fig = plt.figure(figsize=(4, 3))
    ax = fig.add_subplot()
    ax.imshow(np.linspace(0, 1, 400).reshape(20, 20), cmap="magma")
    ax.quiver([5, 10], [5, 10], [1, 2], [2, 1], color="c")
    ax.set_title("a colour map, arrows and text")
    full = io.BytesIO()
    fig.savefig(full, format="png", dpi=100, metadata=figures_style.PNG_METADATA)
    out = figures_style.save_png(fig, tmp_path / "map.png", dpi=100)
    rgb = np.asarray(Image.open(full).convert("RGB"), dtype=int)
    with Image.open(out) as im:
        assert im.mode == "P"
        got = np.asarray(im.convert("RGB"), dtype=int)
    assert got.shape == rgb.shape
    assert np.abs(got - rgb).max() <= figures_style.PALETTE_MAX_ERROR
    assert pal.shape[2] == 3
    full_t = io.BytesIO()
    fig.savefig(full_t, format="png", transparent=True)
    with pytest.raises(ValueError, match="transparent"):
        figures_style.palette_png(full_t.getvalue())
    plt.close(fig)
