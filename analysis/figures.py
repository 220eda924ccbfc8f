"""The paper's figures from a run or a sweep directory (one curve per angle).

`draw_figures(path)` draws each of Figs 5, 6, 7, 9-20 that the data supports into
PNG files and returns their paths; the returned list's `.skipped` maps each figure it
could not draw to the reason (also written to `skipped.txt` beside the PNGs).
Each figure also has a plot helper `plot_figNN(runs, ax=None, ...) -> Axes` (Figs 7
and 17 are maps: `plot_packing_map(run, ax=None)`, `plot_temperature_map(run, ax=None)`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

from . import bagnold, profiles, rheology  # noqa: E402
from ._common import Z0, axis_label, one_window  # noqa: E402
from .summary import RunData, RunSummary, load_runs, measure_run  # noqa: E402

FIGURE_NUMBERS = (5, 6, 7, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20)
#: Experimental chute length [D] (targets.toml [setup] experiment_chute_length), Fig. 5.
EXPERIMENT_CHUTE_LENGTH = 1011.0


class Unsupported(Exception):
    """The data cannot support this figure; the message says why."""


class FigureList(list):
    """list[Path] of the drawn figures, with `.skipped`: {figure name: reason}."""

    def __init__(self, paths=(), skipped=None):
        super().__init__(paths)
        self.skipped: dict[str, str] = dict(skipped or {})


# ---------------------------------------------------------------------------- helpers

def _label(da: xr.DataArray | None, name: str, unit: str) -> str:
    if da is not None and "long_name" in da.attrs:
        return axis_label(da)
    return f"{name} [{unit}]"


def _colors(runs: Sequence[RunData]):
    thetas = [r.theta_deg for r in runs]
    lo, hi = min(thetas), max(thetas)
    cmap = plt.get_cmap("viridis")
    return [cmap(0.0 if hi == lo else 0.9 * (t - lo) / (hi - lo)) for t in thetas]


def _ax(ax):
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4.2))
    return ax


def _fields(runs: Sequence[RunData], *need: str) -> list[tuple[RunData, xr.Dataset]]:
    out = []
    for r in runs:
        if r.fields is None:
            continue
        if all(v in r.fields for v in need):
            out.append((r, one_window(r.fields)))
    if not out:
        raise Unsupported(f"no run has fields.nc with {', '.join(need)}")
    return out


def _legend(ax, n):
    if n <= 14:
        ax.legend(fontsize=7, frameon=False)


def _zlabel(f: xr.Dataset) -> str:
    return _label(f["z"] if "z" in f.coords else None, "height above the base z", "D")


def _ylabel(f: xr.Dataset) -> str:
    return _label(f["y"] if "y" in f.coords else None, "transverse position y", "D")


# ---------------------------------------------------------------------------- figures

def plot_fig05(runs: Sequence[RunData], ax=None):
    """Fig. 5: kinetic energy vs distance travelled."""
    rs = [r for r in runs if r.timeseries is not None
          and {"kinetic_energy", "distance"} <= set(r.timeseries.data_vars)]
    if not rs:
        raise Unsupported("no timeseries.nc with kinetic_energy and distance")
    ax = _ax(ax)
    for r, c in zip(rs, _colors(rs)):
        ts = r.timeseries
        ax.plot(ts["distance"], ts["kinetic_energy"], color=c, lw=1, label=r.label)
    ax.set_yscale("log")
    ax.axvline(EXPERIMENT_CHUTE_LENGTH, color="k", ls="--", lw=0.8)
    ax.set_xlabel(_label(rs[0].timeseries["distance"], "distance travelled", "D"))
    ax.set_ylabel(_label(rs[0].timeseries["kinetic_energy"], "kinetic energy", "m g D"))
    _legend(ax, len(rs))
    return ax


def plot_fig06(runs, ax=None):
    """Fig. 6: y-averaged packing fraction profile (smoothed +-0.5 D)."""
    rf = _fields(runs, "packing_fraction_profile")
    ax = _ax(ax)
    for (r, f), c in zip(rf, _colors([r for r, _ in rf])):
        ax.plot(f["packing_fraction_profile"], f["z"], color=c, label=r.label)
    ax.set_xlabel(axis_label(rf[0][1]["packing_fraction_profile"]))
    ax.set_ylabel(_zlabel(rf[0][1]))
    _legend(ax, len(rf))
    return ax


def plot_packing_map(run: RunData, ax=None):
    """Fig. 7 panel: nu(y, z) averaged over x."""
    f = one_window(run.fields)
    ax = _ax(ax)
    nu = f["packing_fraction"].transpose("z", "y")
    m = ax.pcolormesh(f["y"], f["z"], nu, shading="auto", cmap="magma", vmin=0, vmax=0.7)
    ax.figure.colorbar(m, ax=ax, label=axis_label(f["packing_fraction"]))
    ax.set_ylim(0, min(float(f["z"].max()), 1.6 * float(profiles.surface_height(f).max())))
    ax.set_title(run.label, fontsize=9)
    ax.set_xlabel(_ylabel(f))
    ax.set_ylabel(_zlabel(f))
    return ax


def plot_fig09(runs, ax=None):
    """Fig. 9: local wall friction mu_w(z)."""
    rf = _fields(runs, "wall_normal_stress")
    ax = _ax(ax)
    for (r, f), c in zip(rf, _colors([r for r, _ in rf])):
        mu = profiles.wall_friction_profile(f)
        ax.plot(mu, mu["z"], color=c, label=f"{r.label}, μ̂_w = {profiles.global_wall_friction(f):.3f}")
    ax.set_xlabel(axis_label(mu))
    ax.set_ylabel(_zlabel(rf[0][1]))
    _legend(ax, len(rf))
    return ax


def plot_fig10(runs, ax=None, summaries: Sequence[RunSummary] | None = None):
    """Fig. 10: pressure profiles normalised to the holdup; inset H_p, H_v vs theta."""
    rf = _fields(runs, "pressure")
    ax = _ax(ax)
    for (r, f), c in zip(rf, _colors([r for r, _ in rf])):
        p = profiles.normalized_pressure(f)
        ax.plot(p, p["z"], color=c, label=r.label)
    ax.set_xlabel(axis_label(p))
    ax.set_ylabel(_zlabel(rf[0][1]))
    _legend(ax, len(rf))
    if summaries:
        ins = ax.inset_axes([0.6, 0.55, 0.35, 0.35])
        th = [s.run.theta_deg for s in summaries]
        for key, mk in (("H_p", "o"), ("H_v", "s")):
            v = [s.estimates[key].value if key in s.estimates else np.nan for s in summaries]
            e = [s.estimates[key].error if key in s.estimates else np.nan for s in summaries]
            ins.errorbar(th, v, yerr=np.nan_to_num(e), fmt=mk, ms=3, label=key)
        ins.set_xlabel("θ [deg]", fontsize=7)
        ins.set_ylabel("height [D]", fontsize=7)
        ins.tick_params(labelsize=6)
        ins.legend(fontsize=6, frameon=False)
    return ax


def plot_fig11(runs, ax=None):
    """Fig. 11: base pressure vs y, smoothed +-1 D, mean = mass holdup."""
    rf = _fields(runs, "base_normal_stress")
    ax = _ax(ax)
    for (r, f), c in zip(rf, _colors([r for r, _ in rf])):
        pb = profiles.base_pressure_profile(f)
        ax.plot(pb["y"], pb, color=c, label=r.label)
    ax.set_xlabel(_ylabel(rf[0][1]))
    ax.set_ylabel(axis_label(pb))
    _legend(ax, len(rf))
    return ax


def plot_fig12(runs, ax=None):
    """Fig. 12: transverse v_x(y) averaged over z, smoothed +-2.5 D."""
    rf = _fields(runs, "velocity_x", "packing_fraction")
    ax = _ax(ax)
    for (r, f), c in zip(rf, _colors([r for r, _ in rf])):
        v = profiles.transverse_velocity_profile(f)
        ax.plot(v["y"], v, color=c, label=r.label)
    ax.set_xlabel(_ylabel(rf[0][1]))
    ax.set_ylabel(axis_label(v))
    _legend(ax, len(rf))
    return ax


def plot_fig13(runs, ax=None):
    """Fig. 13: v_x(z) in the central part."""
    rf = _fields(runs, "velocity_x", "packing_fraction")
    ax = _ax(ax)
    for (r, f), c in zip(rf, _colors([r for r, _ in rf])):
        v = profiles.central_velocity_profile(f)
        ax.plot(v, v["z"], color=c, label=r.label)
    ax.set_xlabel(axis_label(v))
    ax.set_ylabel(_zlabel(rf[0][1]))
    _legend(ax, len(rf))
    return ax


def plot_fig14(runs, ax=None):
    """Fig. 14: Bagnold collapse; inset V_s measured and fitted vs tan(theta)."""
    rf = _fields(runs, "velocity_x_profile", "pressure")
    ax = _ax(ax)
    th, vm, vf = [], [], []
    for (r, f), c in zip(rf, _colors([r for r, _ in rf])):
        try:
            hp = float(profiles.hydrostatic_fit(f)["H_p"])
            fit = bagnold.bagnold_fit(f, H_p=hp)
        except ValueError:
            continue
        zeta, vv = bagnold.collapse(f["velocity_x_profile"], fit)
        ax.plot(zeta, vv, ".", color=c, ms=3, label=r.label)
        th.append(math.tan(math.radians(r.theta_deg)))
        vm.append(float(fit["V_s_measured"]))
        vf.append(float(fit["V_s_fit"]))
    if not th:
        raise Unsupported("no Bagnold fit succeeded")
    s = np.linspace(0, 1, 101)
    ax.plot(s, 1 - (1 - s) ** 1.5, "k-", lw=1, label="1 - (1 - ζ)^{3/2}")
    ax.set_xlabel("z' / H' [1]")
    ax.set_ylabel("V'_x / (A H'^{3/2}) [1]")
    _legend(ax, len(rf) + 1)
    ins = ax.inset_axes([0.62, 0.12, 0.33, 0.33])
    ins.plot(th, vm, "o", ms=3, label="V_s at z0")
    ins.plot(th, vf, "x", ms=4, label="V_s fitted")
    ins.set_xlabel("tan θ [1]", fontsize=7)
    ins.set_ylabel("V_s [sqrt(g D)]", fontsize=7)
    ins.tick_params(labelsize=6)
    ins.legend(fontsize=6, frameon=False)
    return ax


def plot_fig15(runs, ax=None):
    """Fig. 15: T(z) above z0, with the basal-layer value as a separate point."""
    rf = _fields(runs, "granular_temperature", "packing_fraction")
    ax = _ax(ax)
    for (r, f), c in zip(rf, _colors([r for r, _ in rf])):
        t = profiles.temperature_profile(f)
        ax.plot(t, t["z"], color=c, label=r.label)
        ax.plot([profiles.basal_temperature(f)], [0.5], "o", color=c, ms=4)
    ax.set_xlabel(axis_label(t))
    ax.set_ylabel(_zlabel(rf[0][1]))
    _legend(ax, len(rf))
    return ax


def plot_fig16(runs, ax=None):
    """Fig. 16: basal T vs y, smoothed +-2.5 D."""
    rf = _fields(runs, "granular_temperature", "packing_fraction")
    ax = _ax(ax)
    for (r, f), c in zip(rf, _colors([r for r, _ in rf])):
        t = profiles.base_temperature_profile(f)
        ax.plot(t["y"], t, color=c, label=r.label)
    ax.set_xlabel(_ylabel(rf[0][1]))
    ax.set_ylabel(axis_label(t))
    _legend(ax, len(rf))
    return ax


def plot_temperature_map(run: RunData, ax=None, stride: int | None = None):
    """Fig. 17 panel: T(y, z) with the in-plane (v_y, v_z) vectors."""
    f = one_window(run.fields)
    ax = _ax(ax)
    T = f["granular_temperature"].transpose("z", "y")
    m = ax.pcolormesh(f["y"], f["z"], T, shading="auto", cmap="inferno")
    ax.figure.colorbar(m, ax=ax, label=axis_label(f["granular_temperature"]))
    if stride is None:
        stride = max(1, int(round(2.0 / float(np.diff(f["y"].values).mean()))))
    sub = f.isel(y=slice(None, None, stride), z=slice(None, None, stride))
    speed = float(np.nanmax(np.hypot(sub["velocity_y"], sub["velocity_z"]))) if sub.sizes["y"] else 0.0
    if np.isfinite(speed) and speed > 0:
        ax.quiver(sub["y"], sub["z"], sub["velocity_y"].transpose("z", "y").fillna(0),
                  sub["velocity_z"].transpose("z", "y").fillna(0), color="c", angles="xy",
                  width=0.002)
        ax.text(0.01, 0.92, f"max in-plane speed {speed:.3g} sqrt(g D)", transform=ax.transAxes,
                fontsize=7, color="w")
    ax.set_ylim(0, min(float(f["z"].max()), 1.6 * float(profiles.surface_height(f).max())))
    ax.set_title(run.label, fontsize=9)
    ax.set_xlabel(_ylabel(f))
    ax.set_ylabel(_zlabel(f))
    return ax


def plot_fig18(runs, ax=None):
    """Fig. 18: inertial number profile I(z)."""
    rf = _fields(runs, "velocity_x", "velocity_y", "velocity_z", "pressure")
    ax = _ax(ax)
    for (r, f), c in zip(rf, _colors([r for r, _ in rf])):
        i_z = rheology.inertial_number_profile(f)
        ax.plot(i_z, i_z["z"], color=c, label=f"{r.label}, <I> = {rheology.mean_inertial_number(f):.3g}")
    for z in rheology.I_AVERAGE_RANGE:
        ax.axhline(z, color="k", lw=0.5, ls=":")
    ax.set_xscale("log")
    ax.set_xlabel(axis_label(i_z))
    ax.set_ylabel(_zlabel(rf[0][1]))
    _legend(ax, len(rf))
    return ax


def plot_fig19(runs, ax=None):
    """Fig. 19: relative error of the Bagnold fit vs z, per angle."""
    rf = _fields(runs, "velocity_x_profile", "pressure")
    ax = _ax(ax)
    n = 0
    for (r, f), c in zip(rf, _colors([r for r, _ in rf])):
        try:
            fit = bagnold.bagnold_fit(f, H_p=float(profiles.hydrostatic_fit(f)["H_p"]))
        except ValueError:
            continue
        rel = fit["relative_error"]
        ax.plot(rel["z_fit"], rel, color=c, label=f"{r.label}, max {float(fit['max_relative_error']):.3f}")
        n += 1
    if not n:
        raise Unsupported("no Bagnold fit succeeded")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("height above the base z [D]")
    ax.set_ylabel(axis_label(rel))
    _legend(ax, n)
    return ax


def plot_fig20(runs, axes=None, summaries: Sequence[RunSummary] | None = None):
    """Fig. 20: (a) mu vs <I> with mu(I) fits per regime, (b) nu_bar vs <I>."""
    if summaries is None:
        summaries = [measure_run(r) for r in runs if r.fields is not None]
    # plot the steady mean, computed once per run
    runs = [dataclasses.replace(r, fields=one_window(r.fields)) if r.fields is not None else r
            for r in runs]
    pts = [s for s in summaries if {"mean_inertial_number", "mu_eff", "nu_bar"} <= set(s.estimates)]
    if not pts:
        raise Unsupported("no run gives <I>, mu and nu_bar (needs velocity, pressure and wall forces)")
    if axes is None:
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    a, b = axes
    groups: dict[str, list[RunSummary]] = {}
    for s in pts:
        groups.setdefault(s.regime or "unknown", []).append(s)
    for name, ss in groups.items():
        x = [s.estimates["mean_inertial_number"].value for s in ss]
        xe = np.nan_to_num([s.estimates["mean_inertial_number"].error for s in ss])
        y = [s.estimates["mu_eff"].value for s in ss]
        ye = np.nan_to_num([s.estimates["mu_eff"].error for s in ss])
        nu = [s.estimates["nu_bar"].value for s in ss]
        nue = np.nan_to_num([s.estimates["nu_bar"].error for s in ss])
        line = a.errorbar(x, y, xerr=xe, yerr=ye, fmt="o", ms=4, label=name)
        b.errorbar(x, nu, xerr=xe, yerr=nue, fmt="o", ms=4, label=name)
        if len(ss) >= 4:
            try:
                fit = rheology.fit_mu_of_I(x, y)
                xs = np.linspace(min(x) * 0.8, max(x) * 1.2, 100)
                a.plot(xs, rheology.mu_of_I(xs, float(fit.mu_s), float(fit.mu_2), float(fit.I_0)),
                       "-", lw=0.8, color=line[0].get_color())
            except (RuntimeError, ValueError):
                pass
    a.set_xlabel("<I> [1]")
    a.set_ylabel("μ = tan θ - μ̂_w (H_p - z0)/W [1]")
    b.set_xlabel("<I> [1]")
    b.set_ylabel("ν̄ [1]")
    a.legend(fontsize=7, frameon=False)
    return axes


# ---------------------------------------------------------------------------- driver

def _panel_figure(runs: Sequence[RunData], need: Sequence[str], panel: Callable):
    rs = [r for r in runs if r.fields is not None and all(v in r.fields for v in need)]
    if not rs:
        raise Unsupported(f"no run has fields.nc with {', '.join(need)}")
    ncol = min(3, len(rs))
    nrow = math.ceil(len(rs) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.5 * ncol, 2.8 * nrow), squeeze=False)
    for ax, r in zip(axes.flat, rs):
        panel(r, ax=ax)
    for ax in list(axes.flat)[len(rs):]:
        ax.set_visible(False)
    return fig


_NAMES = {5: "kinetic_energy", 6: "packing_fraction_profile", 7: "packing_fraction_map",
          9: "wall_friction", 10: "pressure", 11: "base_pressure", 12: "transverse_velocity",
          13: "central_velocity", 14: "bagnold_collapse", 15: "temperature_profile",
          16: "base_temperature", 17: "temperature_map", 18: "inertial_number",
          19: "bagnold_fit_quality", 20: "rheology"}


def figure_name(number: int) -> str:
    return f"fig{number:02d}_{_NAMES[number]}"


def draw_figures(path, out_dir=None) -> list[Path]:
    """Draw every supported figure for a run or sweep directory.

    Args:
        path: a run directory (fields.nc / timeseries.nc) or a sweep directory (one
            run directory per state point; one curve per angle).
        out_dir: where to write the PNGs (default: `path/figures`).

    Returns:
        A `FigureList` (a list[Path] of the PNGs written) whose `.skipped` maps each
        figure not drawn to the reason; the same is written to `out_dir/skipped.txt`.
    """
    path = Path(path)
    out = Path(out_dir) if out_dir is not None else path / "figures"
    runs = load_runs(path)
    if not runs:
        raise FileNotFoundError(f"{path}: no fields.nc / timeseries.nc in it or its subdirectories")
    return draw_run_figures(runs, out)


def draw_run_figures(runs: Sequence[RunData], out: Path,
                     summaries: Sequence[RunSummary] | None = None) -> FigureList:
    """`draw_figures` for loaded runs (and their summaries, if already measured)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if summaries is None:
        summaries = [measure_run(r) for r in runs if r.fields is not None]
    summaries = [s for s in summaries if s.run.fields is not None]
    # plot the steady mean, computed once per run
    runs = [dataclasses.replace(r, fields=one_window(r.fields)) if r.fields is not None else r
            for r in runs]
    makers: dict[int, Callable[[], object]] = {
        5: lambda: plot_fig05(runs), 6: lambda: plot_fig06(runs),
        7: lambda: _panel_figure(runs, ["packing_fraction"], plot_packing_map),
        9: lambda: plot_fig09(runs), 10: lambda: plot_fig10(runs, summaries=summaries),
        11: lambda: plot_fig11(runs), 12: lambda: plot_fig12(runs), 13: lambda: plot_fig13(runs),
        14: lambda: plot_fig14(runs), 15: lambda: plot_fig15(runs), 16: lambda: plot_fig16(runs),
        17: lambda: _panel_figure(runs, ["granular_temperature", "velocity_y", "velocity_z"],
                                  plot_temperature_map),
        18: lambda: plot_fig18(runs), 19: lambda: plot_fig19(runs),
        20: lambda: plot_fig20(runs, summaries=summaries),
    }
    written, skipped = [], {}
    for n in FIGURE_NUMBERS:
        name = figure_name(n)
        plt.close("all")
        try:
            res = makers[n]()
        except Unsupported as exc:
            skipped[name] = str(exc)
            continue
        except (KeyError, ValueError) as exc:
            skipped[name] = f"{type(exc).__name__}: {exc}"
            continue
        fig = res.figure if hasattr(res, "figure") else (
            res if hasattr(res, "savefig") else np.asarray(res).flat[0].figure)
        fig.suptitle(f"Fig. {n} (cf. Brodu et al. 2013)", fontsize=9)
        fig.tight_layout()
        p = out / f"{name}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    text = "".join(f"{k}: {v}\n" for k, v in skipped.items()) or "(none)\n"
    (out / "skipped.txt").write_text(text)
    return FigureList(written, skipped)
