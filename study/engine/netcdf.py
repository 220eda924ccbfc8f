"""CF-style netCDF output: variable metadata, atomic writes, appends and resume truncation.

The schema is docs/output-format.md. Reduced units are not UDUNITS, so every variable and
coordinate carries `units = "1"` plus the project attribute `reduced_units`, and a
`long_name`. The files pass cfchecks and the IOOS compliance-checker (docs/output-format.md
explains what the latter still reports), which fixes a few choices:

- `y` and `z` carry `axis = "Y"`/`"Z"` (`z` also `positive = "up"`), and the 2-D fields are
  written (window, z, y), the CF order T, Z, Y, X.
- The times (`t`, `window_start`, `window_end`) and the `window` index carry no CF
  `axis = "T"`: CF reserves it for time in units "<unit> since <date>", which reduced
  time [sqrt(D/g)] is not. The record coordinates (`t`, `window`) carry
  `cartesian_axis = "T"` instead (the GFDL convention, read by cf_xarray and MetPy), so
  generic tools still find the record axis.
- The time series' record dimension and coordinate is `t`, not `time`: the IOOS checker
  takes a dimension *named* `time` for a calendar time and asks for
  `standard_name = "time"`, which reduced time cannot have. Files written before the
  rename (dimension `time`) are renamed to `t` when read (`read`, so also `append` and
  `truncate_after`).
- CF-1.8 has no 64-bit integers: integer variables are written as int32 (as float64 in
  the unlikely case a value does not fit), and coordinates get no `_FillValue`.

Files are only ever replaced whole: a write goes to a temporary file in the same directory
(same filesystem, so `os.replace` is atomic), is fsynced, then renamed over the target,
and the directory is fsynced. A crash or a machine loss leaves either the old file or the
new one, never a partial one; a failed write (full disk) leaves the old one. The record
dimension (`t` or `window`) is written UNLIMITED (`write_encoding`), so that appending
copies the file to the temporary name as bytes and writes only the new records into the
copy; when that could give another file than reading the file, concatenating along the
record dimension and writing it back (legacy files, a changed schema: `append` lists the
cases), append does the latter. `truncate_after` drops the records written after a
checkpoint so that a resumed run neither duplicates nor skips any.

Only rank 0 calls these functions; the samplers take care of that.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

CONVENTIONS = "CF-1.8"
REFERENCES = "doi:10.1103/PhysRevE.87.022202"
TITLE = "Granular flow down a flat frictional channel (chute-study)"

#: Record dimension (and coordinate) of timeseries.nc: the reduced time [sqrt(D/g)].
TIME = "t"
#: Its name in files written before the rename; `read` renames it to TIME.
LEGACY_TIME = "time"

# name -> (long_name, reduced_units, CF attributes besides long_name and units)
COORDINATES: dict[str, tuple[str, str, dict[str, str]]] = {
    TIME: ("time since the start of the measured run", "sqrt(D/g)",
           {"cartesian_axis": "T"}),
    "step": ("LAMMPS time step", "1", {}),
    "window": ("averaging window index", "1", {"cartesian_axis": "T"}),
    "window_start": ("start time of the averaging window", "sqrt(D/g)", {}),
    "window_end": ("end time of the averaging window", "sqrt(D/g)", {}),
    "y": ("cross-slope position of the field node", "D", {"axis": "Y"}),
    "z": ("height of the field node above the base", "D", {"axis": "Z", "positive": "up"}),
}

# Dimension order of the files' variables: CF's T, Z, Y, X (x is averaged out).
DIM_ORDER = (TIME, "window", "z", "y")

# name -> (long_name, reduced_units); data variables of timeseries.nc.
TIMESERIES_VARIABLES: dict[str, tuple[str, str]] = {
    "kinetic_energy": ("translational kinetic energy per grain", "m g D"),
    "rotational_energy": ("rotational kinetic energy per grain", "m g D"),
    "velocity_x": ("mean grain velocity along x (downslope)", "sqrt(g D)"),
    "velocity_y": ("mean grain velocity along y (cross-slope)", "sqrt(g D)"),
    "velocity_z": ("mean grain velocity along z (normal to the base)", "sqrt(g D)"),
    "distance": ("mean distance travelled along x since t = 0 (time integral of velocity_x)", "D"),
    "max_overlap": ("largest grain/grain or grain/wall overlap", "D"),
    "n_base_contacts": ("number of grains touching the base", "1"),
    "n_wall_contacts": ("number of grains touching a side wall", "1"),
    "wall_normal_force": ("normal force of the grains on both side walls (this sample; NaN with "
                          "periodic y)", "m g"),
    "wall_shear_force_x": ("x force of the grains on both side walls (this sample; NaN with periodic y)",
                           "m g"),
    "wall_shear_force_z": ("z force of the grains on both side walls (this sample; NaN with periodic y)",
                           "m g"),
}
#: the time-series columns added after runs were made: a state or file without them loads
#: with NaN in their rows (a resumed run continues the schema from its next sample)
TIMESERIES_ADDED = ("wall_normal_force", "wall_shear_force_x", "wall_shear_force_z")

# name -> (long_name, reduced_units); data variables of fields.nc.
FIELDS_VARIABLES: dict[str, tuple[str, str]] = {
    "packing_fraction": ("packing fraction (x-averaged uniform-sphere kernel)", "1"),
    "velocity_x": ("kernel-weighted mean velocity along x", "sqrt(g D)"),
    "velocity_y": ("kernel-weighted mean velocity along y", "sqrt(g D)"),
    "velocity_z": ("kernel-weighted mean velocity along z", "sqrt(g D)"),
    "granular_temperature": ("granular temperature (<|v|^2> - |<v>|^2)/2", "g D"),
    "packing_fraction_profile": ("packing fraction averaged over y, smoothed +-0.5 D in z",
                                 "1"),
    "velocity_x_profile": ("mass-weighted velocity along x averaged over y, smoothed "
                           "+-0.5 D in z", "sqrt(g D)"),
    "granular_temperature_profile": ("granular temperature averaged over y (weights: "
                                     "packing fraction), smoothed +-0.5 D in z", "g D"),
    "wall_normal_stress": ("normal stress of the grains on a side wall (mean of both), "
                           "compressive positive", "m g/D^2"),
    "wall_shear_stress_x": ("x part of the tangential stress of the grains on a side wall "
                            "(mean of both)", "m g/D^2"),
    "wall_shear_stress_z": ("z part of the tangential stress of the grains on a side wall "
                            "(mean of both), positive upward", "m g/D^2"),
    "wall_shear_stress": ("magnitude of the mean tangential stress on a side wall",
                          "m g/D^2"),
    "base_normal_stress": ("normal stress of the grains on the base, compressive positive",
                           "m g/D^2"),
    "base_shear_stress_x": ("x part of the tangential stress of the grains on the base",
                            "m g/D^2"),
    "base_shear_stress_y": ("y part of the tangential stress of the grains on the base",
                            "m g/D^2"),
    "wall_friction": ("global side-wall friction |F_t|/|F_n| over both walls", "1"),
    "base_normal_force": ("total normal force of the grains on the base", "m g"),
    "base_shear_force_x": ("total x force of the grains on the base", "m g"),
    "wall_normal_force": ("total normal force of the grains on both side walls", "m g"),
    "wall_shear_force_x": ("total x force of the grains on both side walls", "m g"),
    "wall_shear_force_z": ("total z force of the grains on both side walls", "m g"),
    "weight": ("total weight of the flowing grains", "m g"),
    "pressure": ("pressure on the plane z from the force balance of the slab above it",
                 "m g/D^2"),
    "kinetic_energy": ("window mean of the translational kinetic energy per grain",
                       "m g D"),
    **{f"stress_{a}{b}": (f"coarse-grained stress, {a} force component on planes normal to "
                          f"{b} (kinetic + contact), compressive positive", "m g/D^2")
       for a in "xyz" for b in "xyz"},
    **{f"kinetic_stress_{a}{b}": (f"kinetic part of the coarse-grained stress, {a}{b}: "
                                  f"rho_g sum c v'_{a} v'_{b}", "m g/D^2")
       for a, b in ("xx", "yy", "zz", "xy", "xz", "yz")},
    "n_samples": ("number of samples in the window", "1"),
}


def _version() -> str:
    try:
        from importlib.metadata import version
        return version("chute-study")
    except Exception:  # not installed (running from a source tree)
        return "unknown"


def clean_attrs(attrs: Mapping[str, Any]) -> dict[str, Any]:
    """Attributes netCDF can store: bool -> int, None dropped, mappings -> JSON text.

    Args:
        attrs (Mapping): candidate attributes.

    Returns:
        dict: str, int, float or 1-D numeric arrays only.
    """
    out: dict[str, Any] = {}
    for key, value in attrs.items():
        if value is None:
            continue
        if isinstance(value, (bool, np.bool_)):
            value = int(value)
        elif isinstance(value, Path):
            value = str(value)
        elif isinstance(value, Mapping):
            value = json.dumps(value, default=str, sort_keys=True)
        elif isinstance(value, (list, tuple)):
            arr = np.asarray(value)
            value = arr if arr.dtype.kind in "iuf" else json.dumps(list(value), default=str)
        elif isinstance(value, np.generic):
            value = value.item()
        out[str(key)] = value
    return out


def global_attributes(ctx: Any = None, **extra: Any) -> dict[str, Any]:
    """Global attributes of both files.

    Starts from the defaults (Conventions, title, source, history, references), adds the
    run's convenience attributes from `ctx` (theta_deg, L, W, grain_density, n_grains,
    side_walls, dt), then `ctx.attrs` (seed, scene, mass_holdup, base, source, ... given
    by the driver; they override the defaults), then `extra` (e.g. outcome).
    `Conventions` is always CF-1.8.

    Args:
        ctx (SamplingContext or None): the run.
        **extra: more attributes.

    Returns:
        dict: netCDF-safe attributes.
    """
    now = _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()
    attrs: dict[str, Any] = {
        "title": TITLE,
        "source": f"chute-study {_version()}",
        "history": f"{now} created by chute-study {_version()}",
        "references": REFERENCES,
    }
    if ctx is not None:
        attrs.update(theta_deg=float(ctx.theta_deg), L=float(ctx.L), W=float(ctx.W),
                     grain_density=float(ctx.grain_density), n_grains=int(ctx.n_grains),
                     side_walls=int(bool(ctx.side_walls)), dt=float(ctx.dt))
        attrs.update(dict(ctx.attrs or {}))
    attrs.update(extra)
    attrs["Conventions"] = CONVENTIONS
    return clean_attrs(attrs)


def annotate(ds: xr.Dataset, variables: Mapping[str, tuple[str, str]]) -> xr.Dataset:
    """Set long_name, units = "1", reduced_units (and axis etc. on coordinates) in place.

    Args:
        ds (xarray.Dataset): the dataset.
        variables (Mapping): name -> (long_name, reduced_units) for its data variables.

    Returns:
        xarray.Dataset: `ds`.

    Raises:
        KeyError: a data variable or coordinate has no metadata entry.
    """
    for name in ds.coords:
        long_name, reduced, extra = COORDINATES[name]
        ds[name].attrs.update(long_name=long_name, units="1", reduced_units=reduced, **extra)
    for name in ds.data_vars:
        long_name, reduced = variables[name]
        ds[name].attrs.update(long_name=long_name, units="1", reduced_units=reduced)
    return ds


def record_dim(ds: xr.Dataset) -> str:
    """The record dimension of one of our files: "t" (TIME) or "window"."""
    for dim in (TIME, "window"):
        if dim in ds.dims:
            return dim
    raise ValueError(f"dataset has neither a {TIME!r} nor a 'window' dimension: "
                     f"{dict(ds.sizes)}")


def upgrade_legacy(ds: xr.Dataset) -> xr.Dataset:
    """`ds` with a pre-rename time series' dimension `time` renamed to `t` (TIME).

    timeseries.nc files written before the rename have the record dimension and
    coordinate `time`; anything else (fields.nc, current files) comes back unchanged.
    """
    if LEGACY_TIME in ds.dims and TIME not in ds.variables and TIME not in ds.dims:
        ds = ds.rename({LEGACY_TIME: TIME})
    return ds


def damaged(path: str | os.PathLike, exc: BaseException):
    """The DamagedFile of a netCDF file the library could not read (`exc`)."""
    from ..errors import DamagedFile

    if isinstance(exc, OSError) and exc.strerror:
        why = exc.strerror  # e.g. "NetCDF: HDF error"
    else:
        why = (str(exc).splitlines() or [type(exc).__name__])[0]
    return DamagedFile(path, f"not a readable netCDF file ({why[:120]}): truncated, damaged or "
                             f"another kind of file")


def read(path: str | os.PathLike) -> xr.Dataset:
    """Load a file fully into memory and close it (safe to replace afterwards).

    A file the netCDF library cannot read (truncated, damaged, not netCDF) raises
    `study.errors.DamagedFile` naming it.

    Encodings are dropped so that a re-write does not inherit stale chunk sizes. A
    time series written before the rename of its dimension `time` to `t` comes back
    with `t` (`upgrade_legacy`), so appending to it continues in the current schema.
    """
    from ..files import is_netcdf_error

    try:
        with xr.open_dataset(path, engine="netcdf4", decode_cf=True,
                             mask_and_scale=True) as ds:
            ds = upgrade_legacy(ds.load())
    except Exception as exc:  # noqa: BLE001 - the library's errors, named below
        if not is_netcdf_error(exc):
            raise
        raise damaged(path, exc) from None
    ds.encoding = {}
    for var in ds.variables.values():
        var.encoding = {}
    return ds


def cf_order(ds: xr.Dataset) -> xr.Dataset:
    """`ds` with every variable's dims in DIM_ORDER (CF's T, Z, Y, X), others to the left."""
    return ds.transpose(..., *(d for d in DIM_ORDER if d in ds.dims))


def cf_encoding(ds: xr.Dataset) -> dict[str, dict[str, Any]]:
    """netCDF encoding that keeps a file within CF-1.8.

    Coordinates get no `_FillValue` (CF 2.5.1 forbids it on coordinate variables).
    CF-1.8 knows no 64-bit integers (they came with CF-1.9): int64 variables are written as
    int32, or as float64 (exact to 2**53) if a value does not fit, e.g. a step count past
    2**31.

    Args:
        ds (xarray.Dataset): the data to write.

    Returns:
        dict: variable name -> encoding, for `Dataset.to_netcdf(encoding=...)`.
    """
    enc: dict[str, dict[str, Any]] = {name: {"_FillValue": None} for name in ds.coords}
    i32 = np.iinfo(np.int32)
    for name, var in ds.variables.items():
        if var.dtype.kind in "iu" and var.dtype.itemsize > 4:
            fits = var.size == 0 or (int(var.min()) >= i32.min and int(var.max()) <= i32.max)
            enc.setdefault(name, {})["dtype"] = "int32" if fits else "float64"
    return enc


#: Chunk length of a 1-D variable along the record dimension, in bytes (netCDF-C's own
#: default for such a variable, DEFAULT_1D_UNLIM_SIZE; fixed here because netCDF-C picks
#: the current length instead for variables created after the first one is written).
RECORD_CHUNK_BYTES = 4096


def write_encoding(ds: xr.Dataset) -> tuple[dict[str, dict[str, Any]], tuple[str, ...]]:
    """(encoding, unlimited dimensions) that `write_atomic` writes `ds` with.

    `cf_encoding`, plus: the record dimension (`record_dim`, if `ds` has one) is
    UNLIMITED, so that `append` can add records to a copy of the file instead of
    rewriting it, and every variable along it gets fixed chunks: one record by the whole
    of its other dimensions (a window of a field is one chunk), or RECORD_CHUNK_BYTES of
    records for a 1-D variable (a time series). The chunks depend only on the variable's
    dims, sizes and stored type, never on how many records there are, so a file appended
    to in place and one rewritten whole have the same layout.

    Args:
        ds (xarray.Dataset): the data to write (in CF order, `cf_order`).

    Returns:
        tuple: (variable name -> encoding, unlimited dimension names).
    """
    enc = cf_encoding(ds)
    try:
        dim = record_dim(ds)
    except ValueError:
        return enc, ()
    for name, var in ds.variables.items():
        if dim not in var.dims:
            continue
        if var.ndim == 1:
            stored = np.dtype(enc.get(name, {}).get("dtype", var.dtype))
            chunks: tuple[int, ...] = (max(1, RECORD_CHUNK_BYTES // stored.itemsize),)
        else:
            chunks = tuple(1 if d == dim else max(1, int(ds.sizes[d])) for d in var.dims)
        enc.setdefault(name, {})["chunksizes"] = chunks
    return enc, (dim,)


def _to_netcdf(ds: xr.Dataset, target: Path, encoding: tuple | None = None) -> None:
    """`ds` (in CF order) written to `target` as `write_atomic` writes it, or with
    `encoding` (`write_encoding` of another dataset)."""
    enc, unlimited = encoding or write_encoding(ds)
    ds.to_netcdf(target, engine="netcdf4", format="NETCDF4", encoding=enc,
                 unlimited_dims=unlimited or None)


def write_atomic(ds: xr.Dataset, path: str | os.PathLike) -> Path:
    """Write `ds` to `path` through a temporary file in the same directory and rename.

    The variables are written in CF dimension order (`cf_order`) with `write_encoding`
    (`cf_encoding`, the record dimension unlimited, fixed chunks along it).

    Args:
        ds (xarray.Dataset): the data.
        path (path-like): target file; its directory is created if needed.

    Returns:
        Path: the target.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    ds = cf_order(ds)
    from .. import files

    try:
        _to_netcdf(ds, tmp)
        files.finish(tmp, "netcdf")
        os.replace(tmp, path)
    except OSError as exc:  # e.g. a full disk; the netCDF library names no file
        raise files.naming(exc, path) from None
    finally:
        if tmp.exists():
            tmp.unlink()
    files.fsync_dir(path.parent)  # the rename is on disk before a checkpoint names the file
    return path


def append(ds: xr.Dataset, path: str | os.PathLike) -> Path:
    """Append the records of `ds` to the file at `path` (or create it), atomically.

    The record dimension is `t` or `window`. The coordinates that do not depend on it
    (`y`, `z`) must match the file's. Global attributes come from `ds` (so `outcome` can
    change), except `history`, which keeps the file's. The variables' attributes and
    dimension order also come from `ds`, so that a run resumed from a file written by an
    older version continues in the current schema.

    Two ways, one result. In place (the usual case, `_append_in_place`): the file is
    copied to the temporary name as bytes (no decoding, nothing of it in memory), the
    new records are written into the copy's unlimited record dimension and the
    attributes set, and the copy is fsynced and renamed over the file. Whole
    (`_append_rewrite`, what every append did before): the file is read, the records
    concatenated and the result written through `write_atomic`. Either way a kill at any
    moment leaves the old file or the new one, and either way the bytes written are the
    whole new file (the copy is what keeps the old file intact until the rename); the
    in-place way spares the decoding, the concatenation, the encoding and the memory
    (bench/netcdf_append.py). It is taken only when it gives the file the rewrite would
    give: it first writes, beside the file, the empty file the rewrite would start from
    (`ds` without records, `write_encoding` with the types `ds`'s records need) and
    compares it with the file (`_in_place_plan`). Any difference falls back to the
    rewrite:

    - the file's record dimension is not unlimited (written before the in-place appends,
      or by another tool), or the dimensions differ (a legacy `time` series, another grid
      size) or come in another order than the variables use them;
    - the set of variables differs (a new or a dropped variable);
    - a variable differs: other dims or dim order (the old layout), another stored type
      (an int32 variable that would need float64 because a new value leaves int32, one
      already stored as float64 for that reason, float32 records for a float64
      variable), other chunks, filters (compression) or byte order, another
      `_FillValue`, or one that is not NaN;
    - a variable is not float or signed integer (strings, booleans, times, unsigned), or
      a new record's type would need a conversion other than int64 -> int32;
    - an attribute that `read` decodes with differs (`DECODING_ATTRS`: `scale_factor`,
      `units`, `coordinates`, ...): the rewrite re-encodes the values, relabelling the
      copy would change them;
    - the file is not netCDF-4 (classic model) or has groups, or the netCDF library
      cannot open it (the rewrite then raises `DamagedFile` naming it).

    Other attributes are set in place to what the rewrite writes (in its order); the
    variables keep the file's order, as the rewrite keeps it.

    Args:
        ds (xarray.Dataset): new records.
        path (path-like): the file.

    Returns:
        Path: the file.

    Raises:
        ValueError: the static coordinates differ from the file's (either way).
    """
    path = Path(path)
    if not path.exists():
        return write_atomic(ds, path)
    ds = cf_order(ds)
    dim = record_dim(ds)
    if not _append_in_place(ds, path, dim):
        _append_rewrite(ds, path, dim)
    return path


def _append_rewrite(ds: xr.Dataset, path: Path, dim: str) -> None:
    """`append` by reading the whole file, concatenating and writing it whole."""
    old = cf_order(read(path))
    for name in ds.coords:
        if dim not in ds[name].dims and name in old.coords:
            if not np.array_equal(old[name].values, ds[name].values):
                raise _grid_differs(path, name)
    if ds.sizes[dim] == 0:
        merged = old
    else:
        merged = xr.concat([old, ds], dim=dim, data_vars="minimal", coords="minimal",
                           compat="override", combine_attrs="override")
    for name, var in ds.variables.items():
        if name in merged.variables:
            merged[name].attrs = dict(var.attrs)
    attrs = dict(ds.attrs)
    if "history" in old.attrs:
        attrs["history"] = old.attrs["history"]
    merged.attrs = attrs
    write_atomic(merged, path)


def _grid_differs(path: Path, name: str) -> ValueError:
    return ValueError(f"cannot append to {path}: coordinate {name!r} differs "
                      "from the file's (different grid?)")


def _without_encoding(ds: xr.Dataset) -> xr.Dataset:
    """A shallow copy of `ds` without encodings: what `_append_rewrite` writes carries
    none (`read` drops them, and `xr.concat` keeps the first dataset's)."""
    ds = ds.copy(deep=False)
    ds.encoding = {}
    for var in ds.variables.values():
        var.encoding = {}
    return ds


def _append_in_place(ds: xr.Dataset, path: Path, dim: str) -> bool:
    """`append` through a copy of the file (see `append`); False, with nothing written,
    when the result could differ from `_append_rewrite`'s."""
    import shutil

    import netCDF4

    from .. import files

    plain = _without_encoding(ds)
    if any(var.dtype.kind not in "fi" for var in plain.variables.values()):
        return False
    tmp = files.tmp_path(path)
    scratch = path.with_name(f".{path.name}.empty.tmp-{os.getpid()}")  # remove_stale's form
    try:
        # the types as the records decide them (int32 or float64: cf_encoding)
        _to_netcdf(plain.isel({dim: slice(0, 0)}), scratch, write_encoding(plain))
        with netCDF4.Dataset(scratch) as want:
            try:
                have = netCDF4.Dataset(path)
            except Exception as exc:  # noqa: BLE001 - unreadable: the rewrite names it
                if files.is_netcdf_error(exc):
                    return False
                raise
            with have:
                plan = _in_place_plan(plain, dim, want, have)
                if isinstance(plan, str):
                    return False
                # the plan: no decoding attribute, so the raw values are read's values
                for name, coord in plain.coords.items():
                    if dim not in coord.dims and name in have.variables:
                        h = have.variables[name]
                        h.set_auto_maskandscale(False)
                        if not np.array_equal(np.asarray(h[...]), coord.values):
                            raise _grid_differs(path, name)
        scratch.unlink()
        shutil.copyfile(path, tmp)
        with _open_copy(tmp) as nc:
            nc.set_auto_maskandscale(False)  # the bytes as given: NaN fills stay NaN
            n0, k = plan["records"], int(plain.sizes[dim])
            for name, var in plain.variables.items():
                if k == 0 or dim not in var.dims:
                    continue
                v = nc.variables[name]
                data = np.asarray(var.values)
                if data.dtype != v.datatype:  # int64 -> int32, the values fit (the plan)
                    data = data.astype(v.datatype)
                v[tuple(slice(n0, n0 + k) if d == dim else slice(None)
                        for d in var.dims)] = data
            for name, attrs in plan["variables"].items():
                _set_attrs(nc.variables[name], attrs, keep=("_FillValue",))
            if plan["global"] is not None:
                _set_attrs(nc, plan["global"])
        files.finish(tmp, "netcdf")
        os.replace(tmp, path)
    except OSError as exc:  # e.g. a full disk; the netCDF library names no file
        raise files.naming(exc, path) from None
    finally:
        for p in (tmp, scratch):
            if p.exists():
                p.unlink()
    files.fsync_dir(path.parent)  # the rename is on disk before a checkpoint names the file
    return True


def _open_copy(path: Path):
    """The copy `_append_in_place` writes the records into, open for appending."""
    import netCDF4

    return netCDF4.Dataset(path, "a")


def _in_place_plan(ds: xr.Dataset, dim: str, want, have) -> dict[str, Any] | str:
    """What appending `ds` in place to the file `have` (an open netCDF4.Dataset) takes,
    or why the result could differ from the rewrite's (a str; `append` lists the cases).

    `want` is the file the rewrite would start from: `ds` without records, written as
    `write_atomic` writes with the types `ds`'s records give. Returns {"records": records
    in the file, "variables": name -> attributes to set (only those that change),
    "global": global attributes to set (None: unchanged)}.
    """
    if have.data_model != "NETCDF4" or want.data_model != "NETCDF4":
        return f"data model {have.data_model}"
    if have.groups or want.groups:
        return "groups"

    def dims(nc):
        return {n: (d.isunlimited(), None if d.isunlimited() else len(d))
                for n, d in nc.dimensions.items()}

    if dims(have) != dims(want):
        return f"dimensions {dims(have)}, the rewrite's {dims(want)}"
    if set(have.variables) != set(want.variables) or set(want.variables) != set(ds.variables):
        return f"variables {sorted(have.variables)}, the rewrite's {sorted(want.variables)}"
    # The order the rewrite gives is the file's (xr.concat keeps the first dataset's
    # variables' order; the dimensions come in the order the variables first use them).
    seen = list(dict.fromkeys(d for v in have.variables.values() for d in v.dimensions))
    if list(have.dimensions) != seen:
        return f"dimensions in the order {list(have.dimensions)}, the variables use {seen}"
    n0 = len(have.dimensions[dim])  # netCDF: every variable along it has n0 records
    changed: dict[str, list[tuple[str, Any]]] = {}
    for name, w in want.variables.items():
        h, src = have.variables[name], ds[name]
        if h.dimensions != w.dimensions or src.dims != w.dimensions:
            return f"{name}: dims {h.dimensions}, the rewrite's {w.dimensions}"
        if not (isinstance(h.datatype, np.dtype) and h.datatype == w.datatype
                and w.datatype.kind in "fi"):
            return f"{name}: type {h.datatype}, the rewrite's {w.datatype}"
        if (h.chunking(), h.filters(), h.endian()) != (w.chunking(), w.filters(), w.endian()):
            return (f"{name}: chunks, filters, byte order {h.chunking()} {h.filters()} "
                    f"{h.endian()}, the rewrite's {w.chunking()} {w.filters()} {w.endian()}")
        fill_h, fill_w = _fill_value(h), _fill_value(w)
        if (fill_h is None) != (fill_w is None) or (
                fill_w is not None and not (w.datatype.kind == "f" and np.isnan(fill_w)
                                            and _same_value(fill_h, fill_w))):
            # (a fill other than NaN: the rewrite would write NaNs as it)
            return f"{name}: _FillValue {fill_h}, the rewrite's {fill_w}"
        if dim in w.dimensions and src.dtype != w.datatype:
            if not (src.dtype.kind == "i" and w.datatype.kind == "i"
                    and src.dtype.itemsize > w.datatype.itemsize):
                return f"{name}: records of type {src.dtype} into {w.datatype}"
            info = np.iinfo(w.datatype)  # cf_encoding's choice; checked, not assumed
            if src.size and (int(src.min()) < info.min or int(src.max()) > info.max):
                return f"{name}: records outside {w.datatype}"
        for a in DECODING_ATTRS:  # what read() decodes with: set by the rewrite, not here
            if not _same_attrs(_attrs_named(h, a), _attrs_named(w, a)):
                return f"{name}: attribute {a} {_attrs_named(h, a)}, the rewrite's " \
                       f"{_attrs_named(w, a)}"
        attrs = [(a, w.getncattr(a)) for a in w.ncattrs() if a != "_FillValue"]
        if not _same_attrs([(a, h.getncattr(a)) for a in h.ncattrs() if a != "_FillValue"],
                           attrs):
            changed[name] = attrs
    if not _same_attrs(_attrs_named(have, "coordinates"), _attrs_named(want, "coordinates")):
        return "the global attribute coordinates"
    glob = [(a, want.getncattr(a)) for a in want.ncattrs()]
    if "history" in have.ncattrs():  # kept from the file, where ds puts it (or last)
        history = have.getncattr("history")
        if any(a == "history" for a, _ in glob):
            glob = [(a, history if a == "history" else v) for a, v in glob]
        else:
            glob.append(("history", history))
    same = _same_attrs([(a, have.getncattr(a)) for a in have.ncattrs()], glob)
    return {"records": n0, "variables": changed, "global": None if same else glob}


#: Variable attributes that change what `read` decodes from the stored values (masks,
#: packing, times, booleans, strings, which variables are coordinates): a file whose
#: attribute differs from the rewrite's is rewritten, not relabelled.
DECODING_ATTRS = ("_FillValue", "missing_value", "scale_factor", "add_offset", "_Unsigned",
                  "units", "calendar", "dtype", "_Encoding", "coordinates", "compress")


def _attrs_named(obj, name: str) -> list[tuple[str, Any]]:
    return [(name, obj.getncattr(name))] if name in obj.ncattrs() else []


def _fill_value(var) -> Any:
    return var.getncattr("_FillValue") if "_FillValue" in var.ncattrs() else None


def _same_value(a: Any, b: Any) -> bool:
    """Whether two attribute values are the same (type, shape and value; NaN = NaN)."""
    if isinstance(a, str) or isinstance(b, str):
        return type(a) is type(b) and a == b
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype != b.dtype or a.shape != b.shape:
        return False
    return bool(np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"))


def _same_attrs(a: list[tuple[str, Any]], b: list[tuple[str, Any]]) -> bool:
    """Whether two attribute lists are the same, in the same order."""
    return (len(a) == len(b) and all(ka == kb for (ka, _), (kb, _) in zip(a, b))
            and all(_same_value(va, vb) for (_, va), (_, vb) in zip(a, b)))


def _set_attrs(obj, attrs: list[tuple[str, Any]], keep: tuple[str, ...] = ()) -> None:
    """Replace the attributes of netCDF4 `obj` (but `keep`) by `attrs`, in their order."""
    for name in obj.ncattrs():
        if name not in keep:
            obj.delncattr(name)
    for name, value in attrs:
        if isinstance(value, list):  # a list of strings: NC_STRING, as xarray writes it
            obj.setncattr_string(name, value)
        else:
            obj.setncattr(name, value)


def truncate_after(path: str | os.PathLike, value: float, coord: str = TIME) -> int:
    """Drop the records whose `coord` exceeds `value` (used at resume).

    Args:
        path (path-like): a timeseries.nc or fields.nc file; missing files are ignored.
        value (float): last value to keep (a step, a time [sqrt(D/g)], a window index).
        coord (str): a variable along the record dimension: "step" or "t" in
            timeseries.nc; "window", "window_end" or "t" (= window_end) in fields.nc.
            A file with the legacy dimension `time` is rewritten with `t` when records
            are dropped (`read`).
            Times compare with a tolerance of 1e-9 relative, so that recomputed times
            (step * dt) match.

    Returns:
        int: number of records kept (0 when the file does not exist).
    """
    path = Path(path)
    if not path.exists():
        return 0
    ds = read(path)
    dim = record_dim(ds)
    if coord == TIME and dim == "window":
        coord = "window_end"
    if coord not in ds.variables or ds[coord].dims != (dim,):
        raise ValueError(f"{path}: no variable {coord!r} along {dim!r}")
    values = ds[coord].values
    if values.dtype.kind == "f":
        keep = values <= value + 1e-9 * max(1.0, abs(float(value)))
    else:
        keep = values <= value
    if keep.all():
        return int(keep.size)
    ds = ds.isel({dim: np.flatnonzero(keep)})
    write_atomic(ds, path)
    return int(keep.sum())
