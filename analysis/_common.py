"""Helpers shared by the analysis modules: attributes, smoothing, window selection.

Conventions (docs/output-format.md): reduced units (D, m, g); every variable has
`long_name`, `units = "1"` and `reduced_units`. Fields have dims (window, z, y) (CF
order; select and transpose by name, never by position); the time series has dim `t`
(TIME; `time` in files written before the rename, which `upgrade_timeseries` and the
loaders rename); most measurement functions
here work on ONE window (dims (z, y)) and
`steady_mean` / `stats.window_estimate` reduce the window dimension.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import xarray as xr

from study.rundir import RunDir, StartRef, read_started_from

#: Grain material density so that a grain of diameter D has mass m (output-format.md).
DEFAULT_GRAIN_DENSITY = 6.0 / math.pi

#: Top of the basal rolling layer, z0 [D] (Sec. V C: "velocity ... at z0 = 1.5 D").
Z0 = 1.5

#: Nodes (or y-averaged heights) with a packing fraction below this are the dilute
#: ballistic top or the empty edge next to a wall: a handful of fast grains passing
#: through, whose kernel-weighted velocity and temperature are noise (the demo run's
#: v_x doubles and I(z) reaches 100 there). Figures mask them; `velocity_height`
#: looks for the velocity maximum only above it. A bulk flow has nu ~ 0.5-0.6.
DILUTE_PACKING_FRACTION = 0.1

#: Record dimension and coordinate of timeseries.nc [sqrt(D/g)] (study.engine.netcdf.TIME).
TIME = "t"
#: Its name in timeseries.nc files written before the rename (study.engine.netcdf.LEGACY_TIME).
LEGACY_TIME = "time"

#: The averaged form of a fields.nc (results/README.md, `chute lean --averaged`): the global
#: attribute naming the windows its fields are the mean of (ranges, "10-14"). Such a file
#: keeps `window` and the per-window scalars of every window; its fields (the variables of
#: a z or y dimension) have no `window` dimension: they hold `steady_mean` over those
#: windows, in float64 as `steady_mean` computes it, so that every reader of the average
#: gets the bits it gets from the windows. See `is_averaged`, `steady_mean`,
#: `stats.window_estimates` (the per-window measurements it takes from the file).
AVERAGED_WINDOWS = "averaged_windows"
#: a chosen start of the averaged span (`chute lean --averaged --since T`: e.g. the launch
#: map's final span), which `steady_windows` takes before `steady_since`
AVERAGED_SINCE = "averaged_since"
#: The averaged form's global attribute listing its averaged fields.
AVERAGED_VARIABLES = "averaged_variables"
#: Names of the averaged form's per-window measurements: PER_WINDOW_PREFIX + the key of
#: the measurement (dim `window`; _FillValue outside the averaged windows), each with the
#: attribute MEASURED_BY (the measuring function, `stats.qualified_name`) and
#: VALUE_OF_AVERAGE (what the function gave on the average when the file was written).
PER_WINDOW_PREFIX = "per_window_"
MEASURED_BY = "measured_by"
VALUE_OF_AVERAGE = "value_of_average"
#: Variable attributes the averaged form adds to an averaged field (CF: how it was
#: averaged; the name of its standard error over the windows, field + "_standard_error").
AVERAGED_FIELD_ATTRS = ("cell_methods", "ancillary_variables")
STANDARD_ERROR_SUFFIX = "_standard_error"


class AveragedFormError(ValueError):
    """A measurement that needs what an averaged fields.nc no longer holds: the fields of
    each window, or an average over other windows than those it averaged."""


def is_averaged(ds: xr.Dataset) -> bool:
    """Whether `ds` is a fields.nc in the averaged form (global attribute
    AVERAGED_WINDOWS, a `window` dimension): its fields are one average, not windows."""
    return "window" in ds.dims and AVERAGED_WINDOWS in ds.attrs


def parse_ranges(text: str) -> list[int]:
    """[0, ..., 9, 12] for '0-9, 12' (the lean and averaged forms' window ranges);
    [] for 'none' or ''."""
    out: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        if not part or part == "none":
            continue
        lo, _, hi = part.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out


def averaged_windows(ds: xr.Dataset) -> list[int]:
    """The positions along `window` that an averaged fields.nc averaged ([] otherwise)."""
    return parse_ranges(ds.attrs[AVERAGED_WINDOWS]) if is_averaged(ds) else []


def require_window_fields(ds: xr.Dataset, what: str) -> None:
    """AveragedFormError when `ds` is in the averaged form: `what` needs each window's
    fields, which such a file does not hold (the run directory does)."""
    if is_averaged(ds):
        raise AveragedFormError(
            f"{what} needs the fields of each window; this {RunDir.FIELDS} is in the averaged form "
            f"(one average of windows {ds.attrs[AVERAGED_WINDOWS]}): use the run's own file")


def averaged_extras(ds: xr.Dataset) -> list[str]:
    """The variables an averaged fields.nc holds beside the run's schema: the standard
    errors of its fields and its per-window measurements."""
    out = []
    for name, var in ds.data_vars.items():
        if MEASURED_BY in var.attrs:
            out.append(name)
        for extra in str(var.attrs.get("ancillary_variables", "")).split():
            if extra in ds.variables:
                out.append(extra)
    return sorted(set(out))


def _as_windows(ds: xr.Dataset, idx: list[int]) -> xr.Dataset:
    """An averaged fields.nc as `steady_mean` reads it: the run's schema (its standard
    errors and per-window measurements left out, its fields without the averaged form's
    attributes); AveragedFormError when `idx` are not the windows it averaged."""
    have = averaged_windows(ds)
    if sorted(idx) != have:
        raise AveragedFormError(
            f"an average over windows {', '.join(map(str, idx))} asked of a {RunDir.FIELDS} in the "
            f"averaged form, which holds the average of windows {ds.attrs[AVERAGED_WINDOWS]} only "
            f"(the run's own file has every window)")
    ds = ds.drop_vars(averaged_extras(ds))
    plain = {}
    for name in str(ds.attrs.get(AVERAGED_VARIABLES, "")).split():
        if name in ds:
            var = ds[name].variable.copy(deep=False)  # never the caller's variable
            var.attrs = {k: v for k, v in var.attrs.items() if k not in AVERAGED_FIELD_ATTRS}
            plain[name] = var
    return ds.assign(plain)


def run_holder(run_dir: str | Path) -> str | None:
    """Who runs `run_dir` now ("pid N on HOST since TIME", what the holder wrote in its
    lock), or None when no process holds the lock (finished, stopped, killed, never run
    since locks exist, or a filesystem without file locks): `RunDir.holder`."""
    return RunDir(run_dir).holder()


def read_start_source(run_dir: str | Path) -> dict | None:
    """The `start_source.json` record of a point started from another sweep
    (`chute sweep --start-from`): directory, time (float, of the source's clock), step,
    outcome; None when the point has none or it is unreadable."""
    try:
        rec = json.loads(RunDir(run_dir).start_source.read_text())
        rec["time"] = float(rec["time"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return rec if "directory" in rec else None


def start_ref(run_dir: str | Path) -> StartRef | None:
    """Where a run started, as recorded (`study.rundir.StartRef`): start_source.json's
    directory, else started_from.txt's restart file or compact state; None for a run
    started from the dropped assembly."""
    rec = read_start_source(run_dir)
    if rec is not None:
        return StartRef.from_record(rec)
    return read_started_from(run_dir)


def start_path(run_dir: str | Path) -> Path | None:
    """Where a run started, as a path: a start recorded relative to a tree (roots
    "results", "runs") in the run's own tree (`StartRef.locate`: results/SWEEP/POINT for
    a run of results/); an older absolute record as it is (`run_dir_of` gives its run
    directory); a library spec or a start outside both trees as its text
    (`library:16`, `outside:FILE.npz`: no run to follow); None for a run started from
    the dropped assembly."""
    ref = start_ref(run_dir)
    if ref is None:
        return None
    where = ref.locate(run_dir)
    return where if where is not None else Path(ref.text())


def _recorded_step(run_dir: Path, recorded: Path) -> int | None:
    """The step of the state a run started from, as recorded: start_source.json's `step`,
    or the N of a restart file restart.N in started_from.txt; None when not recorded."""
    rec = read_start_source(run_dir)
    if rec is not None:
        try:
            return int(rec["step"])
        except (KeyError, TypeError, ValueError):
            return None
    name = recorded.name
    if name.startswith("restart.") and name[len("restart."):].isdigit():
        return int(name[len("restart."):])
    return None


def start_source_dir(run_dir: str | Path) -> Path | None:
    """The run directory a run started from, looked up in the run's own results tree,
    never through the recorded path.

    A start is recorded (`start_ref`) relative to a tree (docs/output-format.md,
    "Provenance"): a run directory (start_source.json), one of its checkpoints
    RUN/checkpoints/restart.N or its compact state RUN/state.npz (started_from.txt), as
    SWEEP/POINT[/...] under root "results" or "runs"; older records hold an absolute
    path of the machine that ran it. Either way its last two parts name SWEEP/POINT, and
    the source is TREE/SWEEP/POINT where TREE is the parent of the run's own sweep
    (results/ for results/SWEEP/POINT): `runs:SWEEP/POINT`, /root/chute-runs/SWEEP/POINT
    and /work/main/results/SWEEP/POINT/state.npz all map to results/SWEEP/POINT, on any
    clone. Nothing outside the tree is read, so the answer depends on the tree alone.

    None: started from the drop; from a state file made apart from a run (SWEEP/FILE.npz
    of `chute state --length`, RUN/start_state.npz: no run to follow); no such run
    directory in the tree; the run itself; or a directory whose run_info.json ends before
    the recorded step (not where that state was taken: its start is not known here)."""
    run_dir = Path(run_dir)
    ref = start_ref(run_dir)
    if ref is None or ref.root in ("library", "outside"):
        return None  # the drop; a library spec or a file outside both trees: no run here
    recorded = ref.locate(run_dir)
    if ref.root is None and not recorded.is_absolute():  # an older record relative to the run
        recorded = Path(os.path.normpath(run_dir / recorded))
    if recorded.suffix == ".npz" and recorded.name != RunDir.STATE:
        return None
    d = run_dir_of(recorded)
    if not d.name or not d.parent.name:
        return None
    cand = run_dir.parent.parent / d.parent.name / d.name
    if not any((cand / f).is_file() for f in (RunDir.SCENE, RunDir.FIELDS, RunDir.TIMESERIES)):
        return None
    if cand.resolve() == run_dir.resolve():
        return None
    step = _recorded_step(run_dir, recorded)
    if step is not None:
        try:
            last = int(json.loads(RunDir(cand).run_info.read_text())["step"])
        except (OSError, ValueError, KeyError, TypeError):
            last = None
        if last is not None and last < step:
            return None
    return cand


class DamagedFile(ValueError):
    """A run's file that cannot be read: truncated, corrupted or of another kind (the
    twin of study.errors.DamagedFile; `chute` prints its one-line message, exit 2)."""

    def __init__(self, path, reason: str):
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{path}: {reason}")


def open_netcdf(path: str | Path) -> xr.Dataset:
    """A netCDF file loaded into memory (and closed); DamagedFile when the library cannot
    read it (FileNotFoundError when it is missing)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    try:
        return xr.load_dataset(path)
    except (OSError, RuntimeError, ValueError, KeyError, IndexError) as exc:
        if isinstance(exc, PermissionError):
            raise
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else (
            str(exc).splitlines() or [type(exc).__name__])[0]
        raise DamagedFile(path, f"not a readable netCDF file ({why[:120]}): truncated, damaged "
                                f"or another kind of file") from None


def load_toml(path: str | Path) -> dict:
    """A TOML file (a run's scene.toml); DamagedFile when it is not valid TOML."""
    import tomllib

    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except UnicodeDecodeError:
        raise DamagedFile(path, "not a text file (binary content): damaged or another kind of file") from None
    except tomllib.TOMLDecodeError as exc:
        raise DamagedFile(path, f"not valid TOML ({exc}): truncated or damaged") from None


def upgrade_timeseries(ds: xr.Dataset) -> xr.Dataset:
    """A time series written before the rename of its dimension `time` to `t`, renamed;
    anything else unchanged (the twin of study.engine.netcdf.upgrade_legacy: analysis does not
    import the simulation package)."""
    if LEGACY_TIME in ds.dims and TIME not in ds.variables and TIME not in ds.dims:
        ds = ds.rename({LEGACY_TIME: TIME})
    return ds


def attrs(long_name: str, reduced_units: str, **extra) -> dict:
    """The attribute dict every produced variable carries."""
    return {"long_name": long_name, "units": "1", "reduced_units": reduced_units, **extra}


def with_attrs(da: xr.DataArray, long_name: str, reduced_units: str, name: str | None = None,
               **extra) -> xr.DataArray:
    """Return `da` (a copy) with the project attributes set (and renamed to `name`)."""
    out = da.copy()
    out.attrs = attrs(long_name, reduced_units, **extra)
    if name is not None:
        out.name = name
    return out


def scalar(value: float, long_name: str, reduced_units: str, name: str | None = None,
           **extra) -> xr.DataArray:
    """A 0-d DataArray with project attributes."""
    return xr.DataArray(float(value), attrs=attrs(long_name, reduced_units, **extra), name=name)


def axis_label(da: xr.DataArray, fallback: str | None = None) -> str:
    """"long_name [reduced_units]" for a matplotlib axis."""
    name = da.attrs.get("long_name", fallback or (da.name or ""))
    unit = da.attrs.get("reduced_units")
    return f"{name} [{unit}]" if unit else str(name)


def theta_deg(ds: xr.Dataset | xr.DataArray) -> float:
    """Inclination [deg] from the global attribute `theta_deg`."""
    try:
        return float(ds.attrs["theta_deg"])
    except KeyError as exc:
        raise KeyError("dataset has no global attribute 'theta_deg' (output-format.md)") from exc


def grain_density(ds: xr.Dataset | xr.DataArray) -> float:
    """rho_g [m/D^3] from the global attribute `grain_density` (default 6/pi)."""
    return float(ds.attrs.get("grain_density", DEFAULT_GRAIN_DENSITY))


def width(ds: xr.Dataset) -> float:
    """Gap W between the side walls [D]: attribute `W`, else the extent of `y`."""
    if "W" in ds.attrs:
        return float(ds.attrs["W"])
    y = ds["y"].values
    return float(y.max() - y.min())


def smooth(da: xr.DataArray, dim: str, half_width: float) -> xr.DataArray:
    """Running mean over [c - half_width, c + half_width] along coordinate `dim`.

    Each node stands for its cell (half way to its neighbours) and is weighted by the
    length of the cell inside the window, so the window is exactly 2 half_width long
    (for half_width a multiple of the spacing the end nodes get half weight, the
    trapezoidal rule). A signal whose period divides 2 half_width -- e.g. the 1 D
    spacing of the basal grain rows seen by the base stress -- is averaged out
    exactly; a plain mean over the 2 half_width/dy + 1 nodes would leave 1/(n nodes)
    of it. Nodes whose window runs past the data edge average over the part inside
    (truncated, not padded). NaNs are ignored. Attributes are kept.

    Args:
        da: any DataArray with a 1-d, increasing coordinate `dim`.
        dim: dimension to smooth along.
        half_width: half width of the boxcar [same unit as the coordinate, D].
    """
    c = np.asarray(da[dim].values, dtype=float)
    if half_width <= 0 or c.size < 2:
        return da.copy()
    mid = 0.5 * (c[1:] + c[:-1])
    lo = np.concatenate([[c[0]], mid])
    hi = np.concatenate([mid, [c[-1]]])
    # kernel[i, j]: length of node j's cell inside the window centred on node i
    kernel = np.clip(np.minimum(hi[None, :], c[:, None] + half_width)
                     - np.maximum(lo[None, :], c[:, None] - half_width), 0.0, None)

    def _apply(a: np.ndarray) -> np.ndarray:
        good = np.isfinite(a)
        num = np.tensordot(np.where(good, a, 0.0), kernel, axes=([-1], [1]))
        den = np.tensordot(good.astype(float), kernel, axes=([-1], [1]))
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)

    out = xr.apply_ufunc(_apply, da, input_core_dims=[[dim]], output_core_dims=[[dim]],
                         keep_attrs=True)
    return out.transpose(*da.dims)


def cell_mean(da: xr.DataArray, dim: str) -> xr.DataArray:
    """Mean over the coordinate range of `dim` by the trapezoidal rule (each node
    weighted by its cell, so the two edge nodes count half) -- the mean over the
    width that the field represents. A plain mean over the nodes over-weights the
    edge nodes, which hold almost no grains at a wall: with 65 nodes across 16 D it
    reads the mass holdup 1.5 % low. NaN nodes are skipped."""
    c = np.asarray(da[dim].values, dtype=float)
    if c.size < 2:
        return da.mean(dim, skipna=True)
    mid = 0.5 * (c[1:] + c[:-1])
    w = np.concatenate([mid, [c[-1]]]) - np.concatenate([[c[0]], mid])
    wd = xr.DataArray(w, coords={dim: da[dim]}, dims=dim)
    return weighted_mean(da, wd.broadcast_like(da), dim)


def weighted_mean(da: xr.DataArray, weights: xr.DataArray | None, dim) -> xr.DataArray:
    """Mean of `da` over `dim` with non-negative `weights` (None: plain mean); NaN-safe.

    Where all weights vanish the result is NaN.
    """
    if weights is None:
        return da.mean(dim, skipna=True)
    w = weights.where(np.isfinite(da), 0.0).fillna(0.0).clip(min=0.0)
    num = (da.fillna(0.0) * w).sum(dim)
    den = w.sum(dim)
    return (num / den.where(den > 0)).assign_attrs(da.attrs)


def run_dir_of(path: Path) -> Path:
    """The run directory of a run directory, of one of its checkpoints
    (RUN/checkpoints/restart.N) or of its compact state (RUN/state.npz), as recorded by
    a run started from it (`started_from.txt`, `start_source.json`)."""
    path = Path(path)
    if path.parent.name == RunDir.CHECKPOINTS:
        return path.parent.parent
    return path.parent if path.suffix == ".npz" else path


def window_weights(ds: xr.Dataset) -> xr.DataArray | None:
    """Weights of each window (its `n_samples`), or None for equal weights."""
    if "n_samples" in ds and "window" in ds["n_samples"].dims:
        w = ds["n_samples"].astype(float)
        if float(w.sum()) > 0:
            return w
    return None


def steady_windows(ds: xr.Dataset, windows: Sequence[int] | slice | None = None) -> list[int]:
    """Indices (positions along `window`) of the windows to treat as steady.

    Default: when the global attribute `steady_since` (written by study/workflow/runner.py,
    the time the steady-state detector fired; -1 if never) is >= 0, the windows that
    start at or after it; otherwise the windows that start in the second half of the
    recorded time (`window_start >= max(window_end) / 2`); and at least the last one. A
    file averaged over a chosen span (`chute lean --averaged --since T`, global attribute
    AVERAGED_SINCE) gives the windows that start at or after T, before either rule.
    Pass `windows` to override.
    """
    if "window" not in ds.dims:
        return []
    n = ds.sizes["window"]
    if windows is not None:
        idx = list(range(n))[windows] if isinstance(windows, slice) else list(windows)
        if not idx:
            raise ValueError("no window selected")
        return [int(i) % n for i in idx]
    if "window_start" in ds.coords or "window_start" in ds:
        start = np.asarray(ds["window_start"].values, dtype=float)
        end = np.asarray(ds["window_end"].values, dtype=float) if "window_end" in ds else start
        t_from = 0.5 * float(np.nanmax(end))
        try:
            since = float(ds.attrs.get("steady_since", -1.0))
        except (TypeError, ValueError):
            since = -1.0
        if since >= 0 and np.any(start >= since - 1e-9):
            t_from = since
        chosen = _averaged_since(ds)
        if chosen is not None:
            t_from = chosen
        idx = [i for i in range(n) if start[i] >= t_from - 1e-9]
        if "n_samples" in ds:
            ns = np.asarray(ds["n_samples"].values)
            idx = [i for i in idx if ns[i] > 0]
        if idx:
            return idx
    return [n - 1]


def final_windows(start, end, t1: float, span: float) -> list[int]:
    """Positions of the windows (bounds `start`, `end`) of the final `span` of a record
    ending at `t1`: those that start within the last `span` before t1 (never before the
    late half, t1 / 2), to half a window's tolerance, and end by it (the launch map's final
    state, `launch_map.final_span`; `chute lean --averaged --last`)."""
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    if start.size == 0:
        return []
    lo = max(t1 - span, 0.5 * t1)
    half = 0.5 * float(np.median(end - start))
    return [i for i in range(start.size) if start[i] >= lo - half - 1e-9 and end[i] <= t1 + half]


def _averaged_since(ds: xr.Dataset) -> float | None:
    """The chosen start of an averaged span (AVERAGED_SINCE) when some window starts at or
    after it, else None (`steady_windows` and its note then follow their other rules)."""
    try:
        chosen = float(ds.attrs[AVERAGED_SINCE])
    except (KeyError, TypeError, ValueError):
        return None
    if "window_start" not in ds.coords and "window_start" not in ds:
        return None
    return chosen if np.any(np.asarray(ds["window_start"].values, dtype=float) >= chosen - 1e-9) else None


def steady_windows_note(ds: xr.Dataset, windows: Sequence[int] | slice | None = None) -> str:
    """Which windows `steady_windows` picks and why, in words (for titles and reports),
    e.g. "windows 3-4 (t = 75-125): no steady state detected (outcome 'running'),
    fallback = second half of the run"."""
    if "window" not in ds.dims:
        return "one averaging window"
    idx = steady_windows(ds, windows)
    n = ds.sizes["window"]
    span = f"window {idx[0]}" if len(idx) == 1 else f"windows {idx[0]}-{idx[-1]}"
    if "window_start" in ds.coords or "window_start" in ds:
        t0 = float(ds["window_start"].values[idx[0]])
        t1 = float(ds["window_end"].values[idx[-1]]) if "window_end" in ds else float("nan")
        span += f" of {n} (t = {t0:.3g}-{t1:.3g})"
    if windows is not None:
        return span + ": chosen by the caller"
    chosen = _averaged_since(ds)
    if chosen is not None:
        return span + f": the span averaged from t = {chosen:.6g} (chosen: chute lean --averaged --since)"
    try:
        since = float(ds.attrs.get("steady_since", -1.0))
    except (TypeError, ValueError):
        since = -1.0
    outcome = ds.attrs.get("outcome")
    if since >= 0 and "window_start" in ds and np.any(ds["window_start"].values >= since - 1e-9):
        return span + f": steady since t = {since:.3g}"
    why = "no steady state detected" if since < 0 else f"steady since t = {since:.3g} but no window after it"
    if outcome is not None:
        why += f" (outcome '{outcome}')"
    return span + f": {why}, fallback = second half of the run"


def steady_mean(ds: xr.Dataset, windows: Sequence[int] | slice | None = None) -> xr.Dataset:
    """Average `ds` over its steady windows (weighted by `n_samples`); drops `window`.

    Datasets without a `window` dim are returned unchanged. A fields.nc in the averaged
    form (`is_averaged`) gives the same Dataset as the file it was averaged from: its
    fields are that mean (float64, as computed here), its per-window scalars are averaged
    here as from any file; AveragedFormError when `windows` asks for other windows.
    """
    if "window" not in ds.dims:
        return ds
    idx = steady_windows(ds, windows)
    if is_averaged(ds):  # its fields are this mean already (no window dim): taken as they are
        ds = _as_windows(ds, idx)
    sub = ds.isel(window=idx)
    w = window_weights(sub)
    wv = np.ones(len(idx)) if w is None else np.asarray(w.values, dtype=float)
    out = {}
    for name, var in sub.data_vars.items():
        if "window" not in var.dims:
            out[name] = var
        elif np.issubdtype(var.dtype, np.number):
            # n_samples-weighted, ignoring windows where a node is empty (NaN); numpy
            # rather than xarray arithmetic because this runs once per measurement
            dims = [d for d in var.dims if d != "window"]
            a = np.moveaxis(np.asarray(var.values, dtype=float), var.dims.index("window"), 0)
            good = np.isfinite(a)
            ww = wv.reshape((-1,) + (1,) * (a.ndim - 1))
            num = (np.where(good, a, 0.0) * ww).sum(axis=0)
            den = (good * ww).sum(axis=0)
            with np.errstate(invalid="ignore", divide="ignore"):
                mean = np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)
            out[name] = xr.DataArray(mean, dims=dims, coords={d: sub[d] for d in dims if d in sub.coords},
                                     attrs=var.attrs)
    res = xr.Dataset(out, attrs=ds.attrs)
    drop = [c for c in res.coords if "window" in res[c].dims]
    return res.drop_vars(drop)


def one_window(ds: xr.Dataset) -> xr.Dataset:
    """A Dataset without the `window` dim: squeezed if there is one window, else the
    steady mean (see `steady_mean`)."""
    if "window" not in ds.dims:
        return ds
    if ds.sizes["window"] == 1 and not is_averaged(ds):
        res = ds.isel(window=0)
        return res.drop_vars([c for c in ("window", "window_start", "window_end") if c in res.coords])
    return steady_mean(ds)


def central_band(ds: xr.Dataset, fraction: float) -> xr.DataArray:
    """Boolean mask over `y`: |y - W/2| <= fraction * W / 2 (the central part)."""
    W = width(ds)
    y = ds["y"]
    y_mid = float(y.min()) + W / 2.0
    return np.abs(y - y_mid) <= fraction * W / 2.0 + 1e-9
