"""Load run / sweep directories and measure every scalar of a run, with its error.

A run directory holds `fields.nc` and/or `timeseries.nc` (+ `scene.toml`, optionally
`run_info.json`); a sweep directory holds one run directory per state point. An exported
point that keeps only its compact state (a running point under results/README.md's
policy: `state.npz`, `state.json`, `sampler_state.npz`) is a run too: its time series is
the samplers' rows (`compact_timeseries`), it has no fields.

One module over ~500 lines on purpose: every scalar of a run is measured here the same
way (steady windows, block errors, the same units), and the report, the campaign table
and the library all read them from `measure_run`. Pure analysis: never study's engine or
workflow, never analysis.reporting.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from study.rundir import RunDir

from . import bagnold, profiles, regimes, rheology
from ._common import (TIME, Z0, DamagedFile, attrs, load_toml, open_netcdf, steady_mean,
                      steady_windows, upgrade_timeseries, width, window_weights)
from .stats import Estimate, block_trend, estimate_inefficiencies, trend_aware_mean, window_estimates

FIELDS_FILE = RunDir.FIELDS
TIMESERIES_FILE = RunDir.TIMESERIES


@dataclass(frozen=True, kw_only=True)
class RunData:
    """One run directory, loaded into memory.

    Attributes:
        path (Path): the directory.
        fields (xr.Dataset | None): fields.nc, or None when absent.
        timeseries (xr.Dataset | None): timeseries.nc, or None when absent.
        scene (dict): scene.toml parsed (empty when absent).
        info (dict): run_info.json (empty when absent).
    """

    path: Path
    fields: xr.Dataset | None = None
    timeseries: xr.Dataset | None = None
    scene: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    @property
    def attrs(self) -> dict:
        for ds in (self.fields, self.timeseries):
            if ds is not None:
                return dict(ds.attrs)
        return {}

    @property
    def theta_deg(self) -> float:
        a = self.attrs
        if "theta_deg" in a:
            return float(a["theta_deg"])
        ch = self.scene.get("channel", {})
        if "theta_deg" in ch:
            return float(ch["theta_deg"])
        m = re.search(r"theta_deg=([-+0-9.eE]+)", self.path.name)
        return float(m.group(1)) if m else float("nan")

    @property
    def label(self) -> str:
        return f"{self.theta_deg:g}°"

    def attr(self, key: str, default=None):
        return self.attrs.get(key, default)


def is_compact_point(path: Path) -> bool:
    """Whether `path` is an exported point with neither fields.nc nor timeseries.nc but
    its compact state and the samplers' state there (`state.json`, `sampler_state.npz`):
    a running point as results/ commits it (results/README.md, Policy)."""
    run = RunDir(path)
    return (not (path / FIELDS_FILE).exists() and not (path / TIMESERIES_FILE).exists()
            and run.state_record.is_file() and run.sampler_state.is_file())


def is_run_dir(path: Path) -> bool:
    return ((path / FIELDS_FILE).exists() or (path / TIMESERIES_FILE).exists()
            or is_compact_point(path))


def find_runs(path: str | Path) -> list[Path]:
    """The run directories under `path`: [path] for a run directory, else its
    subdirectories holding fields.nc or timeseries.nc (or only a compact state,
    `is_compact_point`), sorted by name."""
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"{path} is not a directory")
    if is_run_dir(path):
        return [path]
    return sorted((p for p in path.iterdir() if p.is_dir() and is_run_dir(p)), key=lambda p: p.name)


def load_run(path: str | Path) -> RunData:
    """Load a run directory (missing files give None / {}; a damaged fields.nc,
    timeseries.nc or scene.toml raises `_common.DamagedFile` naming it).

    A timeseries.nc written before its dimension `time` was renamed to `t` is renamed
    on load (`upgrade_timeseries`), so every consumer sees `t`. A point that keeps only
    its compact state (`is_compact_point`) gets its time series from the samplers' state
    (`compact_timeseries`) and no fields.
    """
    path = Path(path)
    f = open_netcdf(path / FIELDS_FILE) if (path / FIELDS_FILE).exists() else None
    t = open_netcdf(path / TIMESERIES_FILE) if (path / TIMESERIES_FILE).exists() else None
    if t is not None:
        t = upgrade_timeseries(t)
    scene = {}
    if (path / RunDir.SCENE).exists():
        scene = load_toml(path / RunDir.SCENE)
    elif f is not None and isinstance(f.attrs.get("scene"), str):
        try:
            scene = tomllib.loads(f.attrs["scene"])
        except tomllib.TOMLDecodeError:
            scene = {}
    info = {}
    if (path / RunDir.RUN_INFO).exists():
        try:
            info = json.loads((path / RunDir.RUN_INFO).read_text())
        except json.JSONDecodeError:
            info = {}
    if f is None and t is None and is_compact_point(path):
        t = compact_timeseries(path, scene, info)
    if f is not None and f.sizes.get("window", 1) == 0:
        f = None  # a run still in its transient: no averaging window has completed yet
    return RunData(path=path, fields=f, timeseries=t, scene=scene, info=info)


#: the integer columns of the time series (study.engine.samplers.timeseries); the others
#: are floats, exported as float32 (study.workflow.export.compact_netcdf)
_INT_COLUMNS = ("step", "n_base_contacts", "n_wall_contacts")


def compact_timeseries(path: str | Path, scene: dict | None = None,
                       info: dict | None = None) -> xr.Dataset | None:
    """The time series of an exported point from its compact state: the time-series
    sampler's rows in `sampler_state.npz` (every row from t = 0 to the checkpoint of
    `state.json`: the samplers' state holds them all), as timeseries.nc would hold them
    in the export (the float columns rounded to float32, as `chute sweep --export` writes
    them, so a running point reads the same before and after its timeseries.nc is left
    out of results/). Its global attributes are those the analysis reads, from the
    committed records: the title, channel, seed and time step of `scene` (scene.toml),
    the source (versions), grains and ranks of `info` (run_info.json), the outcome and
    the start of the average in progress (`steady_at`: `steady_since`) of state.json;
    not the file's `history` (its creation date) nor `grain_density` (the default). None when the samplers'
    state holds no time-series rows; DamagedFile when it cannot be read.
    """
    path = Path(path)
    run = RunDir(path)
    scene = dict(scene or {})
    info = dict(info or {})
    try:
        with np.load(run.sampler_state, allow_pickle=False) as z:
            rows = {}
            for key in z.files:
                _, _, name = key.rpartition(":")
                if name.startswith("ts_") and np.ndim(z[key]) == 1:
                    rows[name[len("ts_"):]] = np.asarray(z[key])
    except (OSError, ValueError, EOFError, KeyError) as exc:
        if isinstance(exc, PermissionError):
            raise
        raise DamagedFile(run.sampler_state, f"not a readable samplers' state ({type(exc).__name__}): "
                                             f"truncated, damaged or another kind of file") from None
    if TIME not in rows or "step" not in rows or rows[TIME].size == 0:
        return None
    record = run.read(RunDir.STATE_RECORD) or {}
    data = {}
    for name, values in rows.items():
        if name in (TIME, "step"):
            continue
        data[name] = (TIME, values.astype(np.int64 if name in _INT_COLUMNS else np.float32))
    ch, num = scene.get("channel", {}), scene.get("numerics", {})
    a: dict = {}
    if "name" in scene:
        a["title"] = f"chute-study run of scene '{scene['name']}'"
    if "chute_study" in info:
        a["source"] = f"chute-study {info['chute_study']}" + (
            f"; LAMMPS {info['lammps']}" if "lammps" in info else "")
    for key in ("theta_deg", "L", "W"):
        if key in ch:
            a[key] = float(ch[key])
    if "n_grains" in info:
        a["n_grains"] = int(info["n_grains"])
    if "side_walls" in ch:
        a["side_walls"] = int(bool(ch["side_walls"]))
    if "dt" in num:
        a["dt"] = float(num["dt"])
    if "seed" in num:
        a["seed"] = int(num["seed"])
    if run.scene.is_file():
        a["scene"] = run.scene.read_text()
    for key in ("mass_holdup", "base"):
        if key in ch:
            a[key] = ch[key]
    if "mpi_ranks" in info:
        a["mpi_ranks"] = int(info["mpi_ranks"])
    outcome = record.get("outcome", info.get("outcome"))
    if outcome is not None:
        a["outcome"] = str(outcome)
    if record.get("steady_at") is not None:
        a["steady_since"] = float(record["steady_at"])
    return xr.Dataset(data, coords={TIME: (TIME, rows[TIME].astype(float)),
                                    "step": (TIME, rows["step"].astype(np.int64))}, attrs=a)


def kinetic_energy_series(run: RunData) -> tuple[np.ndarray, np.ndarray] | None:
    """(t, kinetic energy per grain) of the run's timeseries.nc as float arrays, or None
    when it has none (no file, no `kinetic_energy`, or no rows yet)."""
    ts = run.timeseries
    if ts is None or "kinetic_energy" not in ts or ts["kinetic_energy"].size == 0:
        return None
    return (np.asarray(ts["t"].values, dtype=float),
            np.asarray(ts["kinetic_energy"].values, dtype=float))


def tail_energy(run: RunData, span: float = 100.0) -> tuple[float, float] | None:
    """(mean kinetic energy per grain over the last `span` [sqrt(D/g)] of the series,
    the span actually covered), or None without a series."""
    series = kinetic_energy_series(run)
    if series is None:
        return None
    t, ke = series
    sel = t >= t[-1] - span
    return float(np.nanmean(ke[sel])), float(t[-1] - t[sel][0])


def load_runs(path: str | Path) -> list[RunData]:
    """All runs under `path`, sorted by inclination."""
    runs = [load_run(p) for p in find_runs(path)]
    return sorted(runs, key=lambda r: (r.theta_deg, str(r.path)))


# ---------------------------------------------------------------------------- measurement

#: name -> (long_name, reduced_units) of every scalar `measure_run` can produce.
QUANTITIES: dict[str, tuple[str, str]] = {
    "H_p": ("hydrostatic flow height", "D"),
    "nu_bar": ("bulk packing fraction (hydrostatic fit)", "1"),
    "H_v": ("height of the velocity maximum", "D"),
    "wall_shear_layer_width": ("wall shear layer width", "D"),
    "wall_shear_layer_fraction": ("wall shear layer width / W", "1"),
    "wall_friction": ("global wall friction mu_w_hat", "1"),
    "wall_weight_ratio": ("mu_w_hat H_p / W", "1"),
    "wall_share_of_vertical_balance": ("wall friction share of the vertical balance", "1"),
    "force_balance_x": ("(base + wall shear along x) / (weight sin theta): 1 when steady", "1"),
    "force_balance_z": ("(base normal force + wall upward friction) / (weight cos theta)", "1"),
    "V_s_measured": ("sliding velocity v_x(z0)", "sqrt(g D)"),
    "V_s_fit": ("sliding velocity from the Bagnold fit", "sqrt(g D)"),
    "A": ("Bagnold coefficient A", "1"),
    "H_prime": ("Bagnold height H'", "1"),
    "bagnold_max_relative_error": ("worst relative error of the Bagnold fit", "1"),
    "mean_inertial_number": ("<I> over 1.5 < z/D < 6.5", "1"),
    "deviator_norm_difference": ("max (|a| - |dev a|)/|a| of <gamma_dot>", "1"),
    "mu_eff": ("effective friction tan(theta) - mu_w_hat (H_p - z0)/W", "1"),
    "basal_temperature": ("granular temperature of the basal layer", "g D"),
    "surface_curvature": ("surface height centre minus near-wall", "D"),
    "surface_height": ("free-surface height, mean over y", "D"),
    "surface_envelope_curvature": ("envelope of the outermost grains (nu = 0.01): height centre "
                                   "minus near-wall", "D"),
    "mass_holdup": ("measured mass holdup", "1"),
    "kinetic_energy": ("mean kinetic energy per grain (time series, steady part)", "m g D"),
    "kinetic_energy_growth_rate": ("d ln(kinetic energy)/dt over the steady part (0 when steady)",
                                   "sqrt(g/D)"),
    "time_to_steady": ("time to a steady state: start of the first drift-free run.steady_span",
                       "sqrt(D/g)"),
    "time_to_arrest": ("time from which the kinetic energy stays below the arrest threshold",
                       "sqrt(D/g)"),
    "averaging_time": ("total duration of the averaged (steady) windows", "sqrt(D/g)"),
}


def _try(out: dict, fn: Callable[[], dict | float], name: str | None = None) -> None:
    """Run one measurement; a missing variable or a failed fit leaves it out
    ("not measured") instead of aborting the whole run."""
    try:
        got = fn()
    except (KeyError, ValueError, RuntimeError, IndexError, ZeroDivisionError, np.linalg.LinAlgError):
        return
    if isinstance(got, dict):
        out.update({k: float(v) for k, v in got.items()})
    else:
        out[name] = float(got)


def _per_window(f: xr.Dataset) -> dict[str, float]:
    out: dict[str, float] = {}
    _try(out, lambda: {k: float(v) for k, v in profiles.hydrostatic_fit(f)[["H_p", "nu_bar"]].items()})
    _try(out, lambda: profiles.velocity_height(f), "H_v")
    _try(out, lambda: {k: float(v) for k, v in profiles.wall_shear_layer(f)[
        ["wall_shear_layer_width", "wall_shear_layer_fraction"]].items()})
    _try(out, lambda: profiles.global_wall_friction(f), "wall_friction")
    _try(out, lambda: profiles.wall_share_of_vertical_balance(f), "wall_share_of_vertical_balance")
    _try(out, lambda: profiles.force_balance(f))
    if "wall_friction" in out and "H_p" in out:
        out["wall_weight_ratio"] = out["wall_friction"] * out["H_p"] / width(f)
        out["mu_eff"] = rheology.effective_friction(float(f.attrs["theta_deg"]), out["wall_friction"],
                                                    out["H_p"], width(f), Z0)

    def bag():
        b = bagnold.bagnold_fit(f, H_p=out.get("H_p"))
        return {"V_s_measured": b["V_s_measured"], "V_s_fit": b["V_s_fit"], "A": b["A"],
                "H_prime": b["H_prime"], "bagnold_max_relative_error": b["max_relative_error"]}
    _try(out, bag)
    _try(out, lambda: rheology.mean_inertial_number(f), "mean_inertial_number")
    _try(out, lambda: rheology.max_deviator_difference(f), "deviator_norm_difference")
    _try(out, lambda: profiles.basal_temperature(f), "basal_temperature")

    def surf():
        s = profiles.surface_shape(f)
        return {"surface_curvature": s["surface_curvature"], "surface_height": s["surface_height_mean"]}
    _try(out, surf)
    _try(out, lambda: profiles.surface_shape(f, nu_level=profiles.ENVELOPE_PACKING_FRACTION)[
        "surface_curvature"], "surface_envelope_curvature")
    _try(out, lambda: profiles.mass_holdup(f), "mass_holdup")
    return {k: v for k, v in out.items() if np.isfinite(v)}


def _fit_errors(f: xr.Dataset) -> dict[str, float]:
    """Least-squares errors of the fitted scalars, used when there is one window."""
    out = {}
    h = profiles.hydrostatic_fit(f)
    out["H_p"] = float(h["H_p_fit_error"])
    out["nu_bar"] = float(h["nu_bar_fit_error"])
    b = bagnold.bagnold_fit(f, H_p=float(h["H_p"]))
    out["A"] = float(b["A_fit_error"])
    out["V_s_fit"] = float(b["V_s_fit_error"])
    return out


@dataclass(frozen=True, kw_only=True)
class RunSummary:
    """Scalars of one run with their errors, and its regime.

    Attributes:
        run (RunData): the run.
        estimates (dict[str, Estimate]): keys from QUANTITIES; absent = not measured.
        classification (regimes.Classification | None): None without data.
        surface_shape (str | None): "convex", "concave" or "flat" (the dense surface).
        envelope_shape (str | None): the same of the outermost grains' envelope
            (`profiles.ENVELOPE_PACKING_FRACTION`).
    """

    run: RunData
    estimates: dict
    classification: regimes.Classification | None = None
    surface_shape: str | None = None
    envelope_shape: str | None = None

    @property
    def regime(self) -> str | None:
        return self.classification.regime if self.classification else None


def pooled_windows(summaries) -> xr.Dataset | None:
    """The averaging windows of several runs as one fields-like Dataset (`window` dim) of
    their `wall_friction` and `kinetic_energy`, each weighted by its duration (`n_samples`
    holds the window's length in sqrt(D/g): runs at different time steps sample at
    different rates), for `wall_friction_against_energy` across runs; None without any."""
    parts = []
    for s in summaries:
        f = s.run.fields
        if f is None or "window" not in f.dims or not {"wall_friction", "kinetic_energy"} <= set(f):
            continue
        if "window_start" in f.coords and "window_end" in f.coords:
            dur = np.asarray((f["window_end"] - f["window_start"]).values, dtype=float)
        else:
            dur = np.ones(f.sizes["window"])
        parts.append(xr.Dataset({k: ("window", np.asarray(f[k].values, dtype=float))
                                 for k in ("wall_friction", "kinetic_energy")}
                                | {"n_samples": ("window", dur)}))
    return xr.concat(parts, dim="window") if parts else None


def on_branch(s: RunSummary, name: str) -> bool:
    """Whether run `s` is on the mu(I) branch `name` (`regimes.Classification.branch`):
    a run of that regime, or an oscillating run that goes with it when the run found it
    stationary (outcome steady or oscillating: not a transient cut short)."""
    return (s.classification is not None and s.classification.branch == name
            and (s.regime == name or str(s.run.attr("outcome", "")) in ("steady", "oscillating")))


def branch_mu_fit(ss: list[RunSummary]) -> xr.Dataset | None:
    """The mu(I) fit (`rheology.fit_mu_of_I`) over runs' (<I>, mu_eff) with the errors of
    both (effective variance: mu_eff is set by theta to ~1e-4, <I> only to ~1 %, so
    mu's errors alone would read the curve as missing its points); unweighted when a run
    has no finite positive mu_eff error. None with fewer than 4 runs or no convergence.
    The report's branch rows and Fig. 20 draw the same fit."""
    ss = [s for s in ss if {"mean_inertial_number", "mu_eff"} <= set(s.estimates)]
    if len(ss) < 4:
        return None
    x = [s.estimates["mean_inertial_number"].value for s in ss]
    y = [s.estimates["mu_eff"].value for s in ss]
    e = [s.estimates["mu_eff"].error for s in ss]
    ex = [s.estimates["mean_inertial_number"].error for s in ss]
    sig = e if all(np.isfinite(e)) and all(v > 0 for v in e) else None
    sig_x = ex if sig is not None and all(np.isfinite(ex)) else None
    try:
        return rheology.fit_mu_of_I(x, y, sig, inertial_error=sig_x)
    except (RuntimeError, ValueError):
        return None


def windows_in_span(fields: xr.Dataset, t0: float, t1: float) -> list[int]:
    """Positions of the averaging windows lying within [t0, t1]."""
    start = np.asarray(fields["window_start"].values, dtype=float)
    end = np.asarray(fields["window_end"].values, dtype=float)
    tol = 1e-6 * max(1.0, abs(t1))
    idx = [i for i in range(start.size) if start[i] >= t0 - tol and end[i] <= t1 + tol]
    if not idx:
        raise ValueError(f"no averaging window within t = [{t0:g}, {t1:g}]")
    return idx


def measure_run(run: RunData, windows=None, span: tuple[float, float] | None = None) -> RunSummary:
    """Every scalar of QUANTITIES that the run's data supports, with standard errors
    (block averaging over the steady windows, times sqrt(g_w) where the kinetic energy's
    statistical inefficiency spans more than one window, `stats.window_inefficiency`,
    mu_w's own where the time series has the wall forces, `stats.estimate_inefficiencies`;
    fit errors for a single window; the
    larger of block and autocorrelation errors for time-series means)."""
    est: dict[str, Estimate] = {}
    shape = envelope = None
    cls = None
    f = run.fields
    if span is not None and f is not None:
        # compare runs over one common time span (e.g. a short level against the same
        # stretch of a long one): its windows, and the time series cut to it
        windows = windows_in_span(f, *span)
    if f is not None:
        est.update(window_estimates(_per_window, f, windows, fallback_errors=_fit_errors,
                                    min_g=estimate_inefficiencies(f, run.timeseries, windows)))
        total, idx = steady_windows_span(f, windows)
        if idx:
            # the paper's "averaging time" is the span averaged over: our windows
            # are pooled, so it is their total
            est["averaging_time"] = Estimate(
                value=total, error=0.0, n=len(idx),
                method=f"exact (window bounds): {len(idx)} windows of {total / len(idx):.4g}")
        pooled = steady_mean(f, windows)
        try:
            s = profiles.surface_shape(pooled)
            shape = s["surface_curvature"].attrs["shape"]
            envelope = profiles.surface_shape(pooled, nu_level=profiles.ENVELOPE_PACKING_FRACTION)[
                "surface_curvature"].attrs["shape"]
        except (KeyError, ValueError):
            shape = envelope = None
        try:
            cls = regimes.classify(pooled, *_series_over_windows(run, f, idx))
        except (KeyError, ValueError):
            cls = None
    if cls is None and f is None:
        cls = regimes.classify_arrest(run.timeseries)  # stopped at rest before any window
    if str(run.attr("outcome", "")) == "arrested" and (cls is None or cls.regime != "arrested"):
        # the run stopped at rest: its windows (e.g. an average begun on a plateau before
        # the arrest, spc10-cal 13 deg) describe the way there, not a flow regime
        cls = regimes.Classification(
            regime="arrested", measurements=cls.measurements if cls else {},
            reason="the run's outcome: arrested (at rest when it stopped)")
    if run.timeseries is not None and "kinetic_energy" in run.timeseries:
        since = _attr_float(run, "steady_since")
        t_from = since if since is not None and since >= 0 else None
        ke = run.timeseries["kinetic_energy"]
        if span is not None:
            t_from = span[0]
            ke = ke.where(ke[TIME] <= span[1] + 1e-9, drop=True)
        est["kinetic_energy"] = trend_aware_mean(ke, t_from=t_from)
        try:
            est["kinetic_energy_growth_rate"] = growth_rate(ke, t_from=t_from)
        except ValueError:
            pass
    tts = time_to_steady(run)
    if tts is not None:
        est["time_to_steady"] = tts
    tta = time_to_arrest(run)
    if tta is not None:
        est["time_to_arrest"] = tta
    return RunSummary(run=run, estimates=est, classification=cls, surface_shape=shape,
                      envelope_shape=envelope)


def steady_windows_span(f: xr.Dataset, windows=None) -> tuple[float, list[int]]:
    """(total duration [sqrt(D/g)], positions) of the steady windows (`steady_windows`)
    of fields.nc `f`; (0.0, []) when its windows have no bounds."""
    if "window_start" not in f.coords or "window" not in f.dims:
        return 0.0, []
    idx = steady_windows(f, windows)
    return float((f["window_end"] - f["window_start"]).isel(window=idx).sum()), idx


def _series_over_windows(run: RunData, f: xr.Dataset, idx: list[int]):
    """(timeseries, t_from) for `regimes.classify`: the time series cut to the span of
    the pooled windows (positions `idx`), so that the energy criteria (oscillation,
    trend) judge what the fields average (17 deg at spc10-cal: KE fluctuation 0.051 over
    the second half of the record, which starts 400 before its average, against 0.060
    over the average); the whole series from its second half when the windows have no
    bounds (`idx` empty)."""
    ts = run.timeseries
    if ts is None or not idx:
        return ts, None
    t0 = float(f["window_start"].values[idx[0]])
    t1 = float(f["window_end"].values[idx[-1]])
    cut = ts.where(ts[TIME] <= t1 + 1e-9, drop=True)
    if cut.sizes.get(TIME, 0) == 0 or float(cut[TIME].values[-1]) < t0:
        return ts, None
    return cut, t0


#: The trend check of a run's average (study.workflow.steady.trend_check, here in pure
#: analysis so that the report applies the rule the runner applies): the least-squares
#: line through AVERAGE_TREND_BLOCKS block means of the kinetic energy over the steady
#: windows fails when its drift over them exceeds AVERAGE_TREND_REL_TOL of the mean AND
#: its slope exceeds AVERAGE_TREND_K standard errors. tests/test_average_trend.py checks
#: the two agree.
AVERAGE_TREND_BLOCKS = 10
AVERAGE_TREND_REL_TOL = 0.05
AVERAGE_TREND_K = 2.0


@dataclass(frozen=True)
class AverageTrend:
    """The kinetic-energy trend over a run's averaging window [t0, t1]."""
    t0: float
    t1: float
    relative_drift: float  # drift of the line over [t0, t1] / the mean
    sigma: float  # slope / its standard error
    fails: bool


def average_trend(run: RunData) -> AverageTrend | None:
    """The trend check on the span of the steady windows of a run (its average); None
    when the run has no windows with bounds or too few samples in them (< 4 per block)."""
    f = run.fields
    if f is None or run.timeseries is None:
        return None
    _, idx = steady_windows_span(f)
    ts, t0 = _series_over_windows(run, f, idx)
    if t0 is None or "kinetic_energy" not in ts:
        return None
    t1 = float(f["window_end"].values[idx[-1]])
    t = np.asarray(ts[TIME].values, dtype=float)
    keep = t >= t0 - 1e-9
    t, ke = t[keep], np.asarray(ts["kinetic_energy"].values, dtype=float)[keep]
    if t.size < 4 * AVERAGE_TREND_BLOCKS:
        return None
    slope, mean, se, _ = block_trend(t, ke, AVERAGE_TREND_BLOCKS)
    rel = slope * (t1 - t0) / abs(mean) if mean else float("nan")
    sigma = slope / se if se > 0 else float("inf") * np.sign(slope)
    return AverageTrend(t0=t0, t1=t1, relative_drift=float(rel), sigma=float(sigma),
                        fails=bool(abs(rel) > AVERAGE_TREND_REL_TOL and abs(sigma) > AVERAGE_TREND_K))


def _attr_float(run: RunData, key: str) -> float | None:
    try:
        return float(run.attrs[key])
    except (KeyError, TypeError, ValueError):
        return None


def time_to_steady(run: RunData) -> Estimate | None:
    """When the run's drift test fired (attribute `steady_detected_at`, until = "steady"
    runs only), minus run.steady_span: the start of the first drift-free span. The test is
    made at every checkpoint, so the error is half the checkpoint interval. None when the
    run never became steady or was not run until steady."""
    at = _attr_float(run, "steady_detected_at")
    if at is None or at < 0:
        return None
    r = run.scene.get("run", {})
    span = float(r.get("steady_span", 0.0))
    check = float(r.get("checkpoint_every", 0.0))
    return Estimate(value=max(at - span, 0.0), error=0.5 * check, n=1,
                    method=f"drift test at checkpoints (every {check:g}) minus steady_span {span:g}")


#: kinetic energy per grain below which a flow counts as arrested [m g D]; the value of
#: study.workflow.steady.ARREST_KINETIC_ENERGY (tests/test_analysis_stats.py checks they agree)
ARREST_KINETIC_ENERGY = 1e-3


def time_to_arrest(run: RunData) -> Estimate | None:
    """For a run the until = "steady" loop found arrested (attribute `arrest_detected_at`
    >= 0): the first time from which the kinetic energy per grain stays below the arrest
    threshold (ARREST_KINETIC_ENERGY), from the time series (error: half the
    sampling interval); without a time series, the detection time itself (error: half the
    checkpoint interval). None when it never arrested."""
    at = _attr_float(run, "arrest_detected_at")
    if at is None or at < 0:
        return None
    ts = run.timeseries
    if ts is not None and "kinetic_energy" in ts and ts.sizes.get(TIME, 0) > 1:
        t = ts[TIME].values
        above = np.nonzero(ts["kinetic_energy"].values >= ARREST_KINETIC_ENERGY)[0]
        i = 0 if above.size == 0 else min(above[-1] + 1, t.size - 1)
        dt = float(np.median(np.diff(t)))
        return Estimate(value=float(t[i]), error=0.5 * dt, n=1,
                        method=f"last sample with KE >= {ARREST_KINETIC_ENERGY:g} m g D per grain")
    check = float(run.scene.get("run", {}).get("checkpoint_every", 0.0))
    return Estimate(value=at, error=0.5 * check, n=1,
                    method=f"arrest test at checkpoints (every {check:g})")


def growth_rate(ts: xr.DataArray, t_from: float | None = None, n_blocks: int = 10) -> Estimate:
    """d ln y / dt from `t_from` on (default: second half): the least-squares slope of
    `n_blocks` block means divided by the mean, with the slope's standard error from the
    scatter of the block means about the line (blocks of a correlated series are closer to
    independent than single samples). The transient observable of an accelerating flow."""
    t = ts[TIME].values
    if t_from is None:
        t_from = t[0] + 0.5 * (t[-1] - t[0])
    keep = t >= t_from
    t, y = t[keep], ts.values[keep]
    if t.size < 2 * n_blocks:
        raise ValueError(f"growth_rate: {t.size} samples, need {2 * n_blocks}")
    slope, mean, slope_err, _ = block_trend(t, y, n_blocks)
    if mean == 0:
        raise ValueError("growth_rate: zero mean")
    return Estimate(value=float(slope / mean), error=float(slope_err / abs(mean)), n=n_blocks,
                    method=f"least squares on {n_blocks} block means")


@dataclass(frozen=True)
class FrictionEnergy:
    """Global wall friction against the flow's energy across a run's averaging windows.

    Attributes:
        n_windows (int): windows in the fit.
        slope (float), slope_error (float): d mu_w / d ln KE and its standard error.
        intercept (float): mu_w at KE = 1 m g D.
        correlation (float): weighted Pearson r of mu_w and ln KE.
        ke_range, mu_range (tuple[float, float]): (min, max) over the windows.
    """

    n_windows: int
    slope: float
    slope_error: float
    intercept: float
    correlation: float
    ke_range: tuple[float, float]
    mu_range: tuple[float, float]

    @property
    def measured(self) -> bool:
        """Whether the windows' KE spans enough (FRICTION_ENERGY_MIN_SPAN) for the slope
        to be a measurement of d mu_w / d ln KE."""
        return self.ke_range[1] / self.ke_range[0] >= FRICTION_ENERGY_MIN_SPAN

    def shift(self, ke_from: float, ke_to: float) -> float:
        """The change of mu_w this relation gives from KE `ke_from` to `ke_to`."""
        return self.slope * math.log(ke_to / ke_from)


#: Fewest windows `wall_friction_against_energy` fits a line through.
FRICTION_ENERGY_MIN_WINDOWS = 4
#: Smallest KE span (max/min over a run's windows) for `FrictionEnergy.measured`: within
#: a steady state (spans x1.01-1.09 here) the slope is noise, not a measurement.
FRICTION_ENERGY_MIN_SPAN = 1.25


def rollless_friction_energy(summaries) -> tuple[FrictionEnergy, list[float]] | None:
    """`wall_friction_against_energy` over the pooled windows (`pooled_windows`) of every
    classified run without rolls (regime not convective), with their angles; None with
    fewer than two such runs, too few windows, or a KE span too small to measure."""
    rollless = [s for s in summaries if getattr(s, "regime", None) not in (None, "convective")
                and s.run.fields is not None]
    pooled = pooled_windows(rollless) if len(rollless) > 1 else None
    fe = wall_friction_against_energy(pooled) if pooled is not None else None
    if fe is None or not fe.measured:
        return None
    return fe, sorted({s.run.theta_deg for s in rollless})


def wall_friction_against_energy(fields: xr.Dataset,
                                 min_windows: int = FRICTION_ENERGY_MIN_WINDOWS) -> FrictionEnergy | None:
    """mu_w = a + b ln KE over every averaging window of a run (transient ones included).

    Weighted least squares, each window weighted by its samples (`window_weights`, as
    `steady_mean` weighs them: a window mean's variance falls as 1/duration); the slope's error is from the scatter about the line
    (s^2 = sum w r^2 / (n - 2), weights normalised to mean 1), which treats windows as
    independent: valid when a window is much longer than the KE correlation time. Windows
    below the arrested KE (`regimes.ARRESTED_KINETIC_ENERGY`) are left out: their wall
    friction is static. None when fewer than `min_windows` windows remain.
    """
    if "window" not in fields.dims or "wall_friction" not in fields or "kinetic_energy" not in fields:
        return None
    mu = np.asarray(fields["wall_friction"].values, dtype=float)
    ke = np.asarray(fields["kinetic_energy"].values, dtype=float)
    weights = window_weights(fields)  # samples per window, as in steady_mean
    w = np.ones_like(mu) if weights is None else np.asarray(weights.values, dtype=float)
    # an arrested window's wall friction is static friction, not set by the flow
    ok = (np.isfinite(mu) & np.isfinite(ke) & (ke >= regimes.ARRESTED_KINETIC_ENERGY)
          & np.isfinite(w) & (w > 0))
    if ok.sum() < max(min_windows, 3):
        return None
    mu, x, w = mu[ok], np.log(ke[ok]), w[ok] / w[ok].mean()
    xm, ym = np.average(x, weights=w), np.average(mu, weights=w)
    sxx = float(np.sum(w * (x - xm) ** 2))
    syy = float(np.sum(w * (mu - ym) ** 2))
    if sxx == 0.0:
        return None
    b = float(np.sum(w * (x - xm) * (mu - ym)) / sxx)
    a = float(ym - b * xm)
    s2 = float(np.sum(w * (mu - a - b * x) ** 2)) / (mu.size - 2)
    r = b * math.sqrt(sxx / syy) if syy > 0 else float("nan")
    return FrictionEnergy(n_windows=int(mu.size), slope=b, slope_error=math.sqrt(s2 / sxx),
                          intercept=a, correlation=float(r),
                          ke_range=(float(np.exp(x.min())), float(np.exp(x.max()))),
                          mu_range=(float(mu.min()), float(mu.max())))


def summary_dataset(summaries: list[RunSummary]) -> xr.Dataset:
    """The sweep's scalars as a Dataset with dim `run` (coords theta_deg, regime)."""
    names = [n for n in QUANTITIES if any(n in s.estimates for s in summaries)]
    data = {}
    for n in names:
        long_name, unit = QUANTITIES[n]
        v = [s.estimates[n].value if n in s.estimates else np.nan for s in summaries]
        e = [s.estimates[n].error if n in s.estimates else np.nan for s in summaries]
        data[n] = ("run", np.array(v, dtype=float), attrs(long_name, unit))
        data[f"{n}_error"] = ("run", np.array(e, dtype=float), attrs(f"standard error of {long_name}", unit))
    coords = {
        "theta_deg": ("run", [s.run.theta_deg for s in summaries], attrs("inclination", "1", units_note="degrees")),
        "regime": ("run", [s.regime or "" for s in summaries],
                   attrs("flow regime (analysis.regimes)", "1")),
        "path": ("run", [str(s.run.path) for s in summaries], attrs("run directory", "1")),
    }
    return xr.Dataset(data, coords=coords)


def run_cost_core_hours(run: RunData) -> float | None:
    """Cost of a run in core-hours: the `cost` attribute (core-hours) of its netCDF
    files, else run_info.json (`core_hours`, `core_seconds`, or `wall_seconds` x
    `mpi_ranks`); None if unknown."""
    for key in ("cost", "cost_core_hours", "core_hours"):
        if key in run.attrs:
            try:
                return float(run.attrs[key])
            except (TypeError, ValueError):
                pass
    info = run.info
    if "core_hours" in info:
        return float(info["core_hours"])
    if info.get("core_seconds") is not None:  # study/engine/simulation.py writes this
        return float(info["core_seconds"]) / 3600.0
    wall = info.get("wall_seconds", info.get("wall_time", info.get("elapsed_seconds")))
    procs = info.get("n_procs", info.get("nprocs", info.get("mpi_ranks")))
    if wall is not None and procs is not None:
        try:
            return float(wall) * float(procs) / 3600.0
        except (TypeError, ValueError):
            return None
    return None


def run_cpu_hours(run: RunData) -> float | None:
    """CPU hours the run's ranks received (run_info.json `cpu_seconds`), or None.

    On a shared machine this is the fairer cost: wall time x ranks also counts the time
    the host gave to other work (study/engine/simulation.py `cpu_seconds`)."""
    cpu = run.info.get("cpu_seconds")
    try:
        return None if cpu is None else float(cpu) / 3600.0
    except (TypeError, ValueError):
        return None


def is_finite(x) -> bool:
    return x is not None and isinstance(x, (int, float)) and math.isfinite(x)
