"""A committed point's fields.nc in the results policy's lean form (`chute lean DIR...`).

A run writes every averaging window of its fields (dims window, z, y), the transient
from the drop as well as the steady average; an export commits them all (fields.nc is
three quarters of results/). The report, the campaign table and the library read the
(z, y) and z fields of the steady windows only (`analysis._common.steady_windows`:
those from the global attribute `steady_since`, or the second half of the record
without one), and the per-window scalars (dim `window` alone: kinetic energy, wall
friction, forces, n_samples, the window bounds) of every window ("Wall friction against
the flow's energy" fits them transient windows included).

The lean form keeps the file's schema (docs/output-format.md: every dimension, variable,
attribute and encoding as they were, so every reader reads it as before) and sets every
variable with a z or y dimension to its _FillValue (NaN) in the windows outside the
steady span, and the kinetic part of the stress (`kinetic_stress_*`, `UNREAD`: no report,
figure, table or library entry reads it; only bench/ stress checks do, on a run
directory) in every window: zlib stores a NaN window in a few bytes, the steady windows
of the other fields and the scalars of every window are bit for bit those of the
original. The file records what was dropped in global attributes:

- `lean_dropped_windows`: the positions along `window` whose fields were dropped, as
  ranges ("0-9"; "none");
- `lean_dropped_variables`: those fields, space-separated;
- `lean_dropped_everywhere`: the variables dropped in every window (`UNREAD`);
- `lean_source_sha256`, `lean_source_bytes`: the original file (the run directory, or
  the data release, holds it; the lean file can be checked against it);
- `lean`: one sentence saying the above in words.

`history` is left as it was (the report prints it), and nothing dated is written: the
output is the same bytes on every rerun.

A file already lean, or with no window outside its steady span, is left as it is. The
rewrite is atomic (a temporary beside the file, fsynced and renamed).

The **averaged form** (`make_lean(path, form="averaged")`, `chute lean --averaged`) goes
further: one average instead of the steady windows (the contents: `analysis.averaged`).
Every field (a variable with a z or y dimension) loses its `window` dimension and holds
`analysis._common.steady_mean` over the steady windows, the analysis's own average,
stored in float64 as the analysis computes it (float32 would move the last bits of
every fit); `FIELD_standard_error` beside it (float32, its mantissa rounded to
SE_KEEP_BITS bits: ~3 significant digits) is the standard error over those windows,
node by node (CF: `ancillary_variables`; the field's `cell_methods` says which windows,
with which weights). `per_window_KEY` (dim `window`, float64; _FillValue outside the
steady windows) is what `analysis.summary._per_window` measured on each steady window
(H_p, ν̄, V_s, the Bagnold fit, the surface, ...: the block errors of the report,
`analysis.stats.window_estimates` reads them), with the function's name
(`measured_by`) and what it gave on the average (`value_of_average`: the analysis refuses
the stored windows when that no longer holds). The per-window scalars (dim `window`
alone) and the window bounds stay for every window, bit for bit; the kinetic stress is
_FillValue. The report, the campaign table, the selection and the library read the
averaged file as they read the windows, to the bit (`tests/test_lean_averaged.py`).
Global attributes, beside the lean form's:

- `averaged_windows`: the averaged windows, as ranges ("10-14");
- `averaged_variables`: the averaged fields; `averaged_dropped_everywhere`: the
  UNREAD fields (_FillValue);
- `averaged_per_window`: the per-window measurements (`per_window_*`) and their function;
- `averaged_source_sha256`, `averaged_source_bytes`: the lean file it was averaged from
  (a whole file is made lean first, as `chute lean` makes it: its `lean_*` attributes
  stay and name the run's own file, so either way the chain is run's file -> lean ->
  averaged, each step checkable by its sha256);
- `averaged`: the above in words.

A file already averaged is left as it is; so is a file without windows. A file of one
window is its own average: it is made lean instead. What the averaged form cannot give
(each window's fields: `chute compare --reference-span`; `analysis.patterns.core_motion` on a
file averaged before its per-window core offset was stored)
`analysis._common.AveragedFormError` names; a run directory, not results/, has them.

    python -m study.workflow.lean results/brodu2013/theta_deg=16 results/brodu2013-ff
    python -m study.workflow.lean --dry-run results/brodu2013*
    python -m study.workflow.lean --averaged results/brodu2013/theta_deg=16
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import files
from ..rundir import RunDir

FIELDS_FILE = RunDir.FIELDS
#: the global attributes the lean form adds (tests/test_results_policy.py reads them)
LEAN_ATTRS = ("lean", "lean_dropped_windows", "lean_dropped_variables", "lean_dropped_everywhere",
              "lean_source_sha256", "lean_source_bytes")
#: the dimensions of a field (a variable with one of them is dropped outside the steady span)
FIELD_DIMS = ("z", "y")
#: fields dropped in every window: the kinetic part of the stress tensor, read by no report,
#: figure or library entry (`stress_*` is the total and stays); measured: the report,
#: selection, campaign table and library regenerate byte for byte without it
UNREAD = tuple(f"kinetic_stress_{ab}" for ab in ("xx", "yy", "zz", "xy", "xz", "yz"))
#: the global attributes the averaged form adds (analysis._common reads `averaged_windows`
#: and `averaged_variables`)
AVERAGED_ATTRS = ("averaged", "averaged_windows", "averaged_variables", "averaged_dropped_everywhere",
                  "averaged_per_window", "averaged_source_sha256", "averaged_source_bytes")
#: mantissa bits kept of a standard error (float32 has 23): a relative rounding of at
#: most 2^-(SE_KEEP_BITS + 1), 0.1 %; the zeroed bits cost nothing under zlib
SE_KEEP_BITS = 9
FORMS = ("lean", "averaged")


@dataclass(frozen=True)
class LeanResult:
    """What `make_lean` did to one file.

    Attributes:
        path (Path): the fields.nc.
        action (str): "rewritten", "already lean", "nothing to drop" or "no windows"
            (and, with dry_run, "would rewrite").
        bytes_before (int), bytes_after (int): file sizes (after = before unless rewritten).
        dropped_windows (tuple[int, ...]): positions whose fields were (or would be) dropped.
        kept_windows (tuple[int, ...]): the steady windows, kept whole.
    """

    path: Path
    action: str
    bytes_before: int
    bytes_after: int
    dropped_windows: tuple[int, ...] = ()
    kept_windows: tuple[int, ...] = ()

    def line(self) -> str:
        mb = 1e-6
        span = ""
        if self.kept_windows:
            how = "averaged" if self.action in ("averaged", "would average") else "kept"
            span = (f"; steady windows {_ranges(self.kept_windows)} {how}, fields of "
                    f"{_ranges(self.dropped_windows) or 'none'} dropped")
        return (f"{self.path}: {self.action}, {self.bytes_before * mb:.2f} MB -> "
                f"{self.bytes_after * mb:.2f} MB{span}")


def _ranges(idx) -> str:
    """'0-9, 12' for [0, ..., 9, 12]."""
    idx = sorted(int(i) for i in idx)
    out, i = [], 0
    while i < len(idx):
        j = i
        while j + 1 < len(idx) and idx[j + 1] == idx[j] + 1:
            j += 1
        out.append(f"{idx[i]}" if i == j else f"{idx[i]}-{idx[j]}")
        i = j + 1
    return ", ".join(out)


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def steady_span(path: Path) -> tuple[list[int], int]:
    """(positions of the steady windows as the analysis picks them, number of windows)
    of a fields.nc: `analysis._common.steady_windows` on the file itself, so that the
    lean file keeps exactly what the report averages."""
    from analysis._common import steady_windows  # the one definition of "steady"
    import xarray as xr

    with xr.open_dataset(path, engine="netcdf4") as ds:
        n = int(ds.sizes.get("window", 0))
        return (steady_windows(ds) if n else []), n


def field_variables(nc) -> list[str]:
    """Names of the variables of netCDF4 Dataset `nc` with a window and a z or y dim."""
    return [name for name, v in nc.variables.items()
            if "window" in v.dimensions and any(d in v.dimensions for d in FIELD_DIMS)]


def _has_data(nc, names) -> list[str]:
    """Those of `names` that are variables of `nc` holding a finite value."""
    out = []
    for name in names:
        if name in nc.variables:
            v = nc.variables[name]
            v.set_auto_maskandscale(False)
            if np.isfinite(np.asarray(v[...], dtype=float)).any():
                out.append(name)
    return out


def _copy_lean(src: Path, dst: Path, drop: list[int], kept: list[int], digest: str, size: int) -> None:
    """Write `dst`: `src` with the fields of windows `drop`, and the UNREAD variables in
    every window, set to their fill value."""
    import netCDF4

    with netCDF4.Dataset(src) as a, netCDF4.Dataset(dst, "w", format=a.data_model) as b:
        b.set_auto_maskandscale(False)
        a.set_auto_maskandscale(False)
        for name, dim in a.dimensions.items():
            b.createDimension(name, None if dim.isunlimited() else len(dim))
        fields = set(field_variables(a))
        everywhere = [n for n in UNREAD if n in a.variables]
        for name, v in a.variables.items():
            flt = v.filters() or {}
            chunk = v.chunking()
            fill = v.getncattr("_FillValue") if "_FillValue" in v.ncattrs() else None
            kw = dict(zlib=bool(flt.get("zlib")), complevel=int(flt.get("complevel") or 4),
                      shuffle=bool(flt.get("shuffle")), fletcher32=bool(flt.get("fletcher32")),
                      endian=v.endian(), fill_value=fill if fill is not None else False)
            if chunk == "contiguous" or chunk is None:
                kw["contiguous"] = chunk == "contiguous"
            else:
                kw["chunksizes"] = tuple(chunk)
            if not kw["zlib"]:
                kw.pop("complevel")
            w = b.createVariable(name, v.datatype, v.dimensions, **kw)
            w.setncatts({k: v.getncattr(k) for k in v.ncattrs() if k != "_FillValue"})
            data = v[...]
            if name in everywhere:
                if fill is None:
                    raise ValueError(f"{src}: {name} has no _FillValue; cannot drop it")
                data = np.full(data.shape, fill, dtype=data.dtype)
            elif name in fields and drop:
                if fill is None:
                    raise ValueError(f"{src}: {name} has no _FillValue; cannot drop its windows")
                data = np.array(data, copy=True)
                ax = v.dimensions.index("window")
                sl = [slice(None)] * data.ndim
                sl[ax] = drop
                data[tuple(sl)] = fill
            w[...] = data
        attrs = {k: a.getncattr(k) for k in a.ncattrs()}
        names = sorted(fields - set(everywhere))
        note = (f"lean form (results/README.md, the results policy): the fields with a z or y "
                f"dimension ({len(names)} variables) are kept in the steady windows "
                f"{_ranges(kept)} of {len(a.dimensions['window'])} only and set to _FillValue in "
                f"windows {_ranges(drop) or 'none'}; {' '.join(everywhere) or 'nothing'} set to "
                f"_FillValue in every window (read by no report); the per-window scalars and the "
                f"window bounds are those of every window, bit for bit; the original file: sha256 "
                f"{digest}, {size} bytes")
        attrs.update(lean=note, lean_dropped_windows=_ranges(drop) or "none",
                     lean_dropped_variables=" ".join(names) if drop else "",
                     lean_dropped_everywhere=" ".join(everywhere), lean_source_sha256=digest,
                     lean_source_bytes=np.int32(size))  # CF-1.8: no 64-bit integers
        b.setncatts(attrs)


def round_mantissa(a: np.ndarray, keep_bits: int = SE_KEEP_BITS) -> np.ndarray:
    """float32 `a` rounded to its `keep_bits` leading mantissa bits (to nearest, ties
    away from zero; NaN and inf as they are): a deterministic, lossy precision that zlib
    stores in fewer bytes (the BitRound of netCDF-C, without its attribute, which CF
    checkers reject)."""
    a = np.asarray(a, dtype=np.float32)
    drop = 23 - int(keep_bits)
    if drop <= 0:
        return a.copy()
    bits = a.view(np.uint32)
    half = np.uint32(1 << (drop - 1))
    mask = np.uint32((0xFFFFFFFF << drop) & 0xFFFFFFFF)
    out = ((bits + half) & mask).view(np.float32)
    return np.where(np.isfinite(a), out, a).astype(np.float32)


def _create_like(b, name, v, dims, dtype, fill, chunk):
    """A variable `name` of `b` with the encoding of netCDF4 variable `v` (zlib, shuffle,
    level), on `dims`, of `dtype`, with _FillValue `fill` and chunks `chunk`."""
    flt = v.filters() or {}
    kw = dict(zlib=bool(flt.get("zlib")), complevel=int(flt.get("complevel") or 4),
              shuffle=bool(flt.get("shuffle")), fletcher32=bool(flt.get("fletcher32")),
              endian=v.endian(), fill_value=fill)
    if chunk == "contiguous" or chunk is None:
        kw["contiguous"] = chunk == "contiguous"
    else:
        kw["chunksizes"] = tuple(chunk)
    if not kw["zlib"]:
        kw.pop("complevel")
    return b.createVariable(name, dtype, dims, **kw)


def _copy_averaged(src: Path, dst: Path, content, digest: str, size: int) -> None:
    """Write `dst`: `src` in the averaged form (the module), from `content`
    (`analysis.averaged.averaged_content` of `src`)."""
    import netCDF4

    # the averaged form's names, shared with the analysis that reads them
    from analysis._common import MEASURED_BY, PER_WINDOW_PREFIX, STANDARD_ERROR_SUFFIX, VALUE_OF_AVERAGE

    idx = content.windows
    with netCDF4.Dataset(src) as a, netCDF4.Dataset(dst, "w", format=a.data_model) as b:
        b.set_auto_maskandscale(False)
        a.set_auto_maskandscale(False)
        for name, dim in a.dimensions.items():
            b.createDimension(name, None if dim.isunlimited() else len(dim))
        fields = set(field_variables(a))
        everywhere = [n for n in UNREAD if n in a.variables]
        averaged = [n for n in content.fields if n not in everywhere]
        t0 = float(a.variables["window_start"][idx[0]]) if "window_start" in a.variables else float("nan")
        t1 = float(a.variables["window_end"][idx[-1]]) if "window_end" in a.variables else float("nan")
        how = (f"time: mean (comment: windows {_ranges(idx)} of {len(a.dimensions['window'])}, "
               f"t = {t0:.6g}-{t1:.6g}, weighted by n_samples: analysis._common.steady_mean)")
        nan64 = np.float64("nan")
        for name, v in a.variables.items():
            fill = v.getncattr("_FillValue") if "_FillValue" in v.ncattrs() else None
            keep = {k: v.getncattr(k) for k in v.ncattrs() if k != "_FillValue"}
            if name not in fields:
                w = _create_like(b, name, v, v.dimensions, v.datatype,
                                 fill if fill is not None else False, v.chunking())
                w.setncatts(keep)
                w[...] = v[...]
                continue
            ax = v.dimensions.index("window")
            dims = tuple(d for d in v.dimensions if d != "window")
            chunk = v.chunking()
            if chunk not in ("contiguous", None):
                chunk = [c for i, c in enumerate(chunk) if i != ax]
            keep.pop("coordinates", None)  # window_start, window_end: not of this variable's dims
            w = _create_like(b, name, v, dims, "f8", nan64, chunk)
            if name in everywhere:
                w.setncatts(keep)
                w[...] = np.full(tuple(len(a.dimensions[d]) for d in dims), nan64)
                continue
            mean = content.mean[name].transpose(*dims).values
            w.setncatts({**keep, "cell_methods": how,
                         "ancillary_variables": name + STANDARD_ERROR_SUFFIX})
            w[...] = np.asarray(mean, dtype=np.float64)
        for name in averaged:
            v = a.variables[name]
            ax = v.dimensions.index("window")
            dims = tuple(d for d in v.dimensions if d != "window")
            chunk = v.chunking()
            if chunk not in ("contiguous", None):
                chunk = [c for i, c in enumerate(chunk) if i != ax]
            w = _create_like(b, name + STANDARD_ERROR_SUFFIX, v, dims, "f4", np.float32("nan"), chunk)
            long_name = v.getncattr("long_name") if "long_name" in v.ncattrs() else name
            w.setncatts({"long_name": f"standard error of the mean over the averaged windows: {long_name}",
                         "units": "1",
                         "reduced_units": v.getncattr("reduced_units") if "reduced_units" in v.ncattrs() else "1",
                         "comment": f"std (ddof = 1) / sqrt(n) over the n windows {_ranges(idx)} where the node "
                                    f"is finite, NaN where n < 2; float32 rounded to {SE_KEEP_BITS} mantissa bits"})
            w[...] = round_mantissa(content.standard_error[name])
        ref = a.variables["kinetic_energy" if "kinetic_energy" in a.variables else "window_start"]
        per_names = []
        for pw in content.per_window:
            name = PER_WINDOW_PREFIX + pw.key
            if name in a.variables:
                raise ValueError(f"{src}: already has a variable {name}")
            w = _create_like(b, name, ref, ("window",), "f8", nan64,
                             "contiguous" if ref.chunking() == "contiguous" else [len(a.dimensions["window"])])
            w.setncatts({"long_name": f"{pw.long_name}, measured on this window's fields (averaged windows only)",
                         "units": "1", "reduced_units": pw.reduced_units, "coordinates": "window_end window_start",
                         MEASURED_BY: pw.measured_by, VALUE_OF_AVERAGE: np.float64(pw.value_of_average)})
            w[...] = np.asarray(pw.values, dtype=np.float64)
            per_names.append(name)
        attrs = {k: a.getncattr(k) for k in a.ncattrs()}
        funcs = sorted({pw.measured_by for pw in content.per_window})
        note = (f"averaged form (results/README.md, the results policy): the fields with a z or y dimension "
                f"({len(averaged)} variables) hold their mean over the steady windows {_ranges(idx)} of "
                f"{len(a.dimensions['window'])} (analysis._common.steady_mean, float64) and, in "
                f"NAME{STANDARD_ERROR_SUFFIX}, its standard error over them; {len(per_names)} per_window_* "
                f"variables hold what {', '.join(funcs) or 'nothing'} measured on each of those windows; "
                f"{' '.join(everywhere) or 'nothing'} set to _FillValue (read by no report); the per-window "
                f"scalars and the window bounds are those of every window, bit for bit; averaged from: "
                f"sha256 {digest}, {size} bytes")
        attrs.update(averaged=note, averaged_windows=_ranges(idx),
                     averaged_variables=" ".join(averaged),
                     averaged_dropped_everywhere=" ".join(everywhere),
                     averaged_per_window=f"{' '.join(funcs)}: {' '.join(per_names)}",
                     averaged_source_sha256=digest,
                     averaged_source_bytes=np.int32(size))  # CF-1.8: no 64-bit integers
        b.setncatts(attrs)


def is_averaged(path: Path) -> bool:
    """Whether fields.nc `path` is in the averaged form."""
    import netCDF4

    from analysis._common import AVERAGED_WINDOWS

    with netCDF4.Dataset(path) as nc:
        return AVERAGED_WINDOWS in nc.ncattrs()


def is_lean(path: Path) -> bool:
    """Whether fields.nc `path` is in the lean form, or the averaged one (leaner still)."""
    import netCDF4

    with netCDF4.Dataset(path) as nc:
        return "lean_dropped_windows" in nc.ncattrs() or "averaged_windows" in nc.ncattrs()


def _publish(path: Path, write) -> None:
    """`write(tmp)` then the atomic replacement of `path` by tmp."""
    tmp = files.tmp_path(path)
    try:
        write(tmp)
        files.finish(tmp, "export")
        files.publish(tmp, path)
    except OSError as exc:
        raise files.naming(exc, path) from None
    finally:
        if tmp.exists():
            tmp.unlink()


def make_averaged(path: Path, *, dry_run: bool = False, since: float | None = None) -> LeanResult:
    """Rewrite one fields.nc in the averaged form; see the module. `since`: average the
    windows that start at or after it instead of the steady ones (global attribute
    `averaged_since`, which the analysis's `steady_windows` then takes: e.g. the launch
    map's final span); ValueError when a lean file has dropped the fields of one of them."""
    import shutil

    from analysis._common import AVERAGED_SINCE, parse_ranges

    size = path.stat().st_size
    if is_averaged(path):
        return LeanResult(path, "already averaged", size, size)
    src = path
    tagged = files.tmp_path(path.with_name(f"{path.name}.since"))  # what files.remove_stale clears
    lean_tmp = files.tmp_path(path.with_name(f"{path.name}.lean"))
    try:
        if since is not None:  # the chosen span, as an attribute the analysis reads
            import netCDF4

            shutil.copyfile(path, tagged)
            with netCDF4.Dataset(tagged, "a") as nc:
                nc.setncattr(AVERAGED_SINCE, np.float64(since))
                dropped = set(parse_ranges(getattr(nc, "lean_dropped_windows", "")))
            src = tagged
        kept, n = steady_span(src)
        if since is not None and dropped & set(kept):
            raise ValueError(f"{path}: --since {since:g} asks for windows {_ranges(sorted(dropped & set(kept)))}, "
                             f"whose fields its lean form dropped: average a later span, or the run's own file")
        if n == 0:
            return LeanResult(path, "no windows", size, size)
        if n == 1:  # its own average: the lean form is all there is to do
            r = make_lean(path, dry_run=dry_run)
            return dataclasses.replace(r, action=f"{r.action} (one window: its own average)")
        drop = tuple(i for i in range(n) if i not in set(kept))
        if dry_run:
            return LeanResult(path, "would average", size, size, drop, tuple(kept))
        from analysis._common import open_netcdf
        from analysis.averaged import averaged_content

        source = src
        if not is_lean(src):  # lean first, as `chute lean` makes it, then averaged
            _copy_lean(src, lean_tmp, list(drop), list(kept), sha256(path), size)
            source = lean_tmp
        content = averaged_content(open_netcdf(source), skip=UNREAD)
        if list(kept) != list(content.windows):
            raise RuntimeError(f"{path}: steady windows {kept} and {content.windows} differ")
        digest = sha256(path) if source is tagged else sha256(source)
        nbytes = size if source is tagged else source.stat().st_size
        _publish(path, lambda tmp: _copy_averaged(source, tmp, content, digest, nbytes))
    finally:
        for t in (lean_tmp, tagged):
            if t.exists():
                t.unlink()
    return LeanResult(path, "averaged", size, path.stat().st_size, drop, tuple(kept))


def make_lean(path: str | Path, *, dry_run: bool = False, form: str = "lean",
              since: float | None = None) -> LeanResult:
    """Rewrite one fields.nc (or a run directory's) in the lean form, or with
    form="averaged" in the averaged form (over the windows from `since` when given:
    `make_averaged`); see the module."""
    if form not in FORMS:
        raise ValueError(f"form {form!r}: one of {', '.join(FORMS)}")
    path = Path(path)
    if path.is_dir():
        path = path / FIELDS_FILE
    if path.is_symlink():
        path = path.resolve()
    if form == "averaged":
        return make_averaged(path, dry_run=dry_run, since=since)
    if since is not None:
        raise ValueError("since: only with the averaged form")
    size = path.stat().st_size
    if is_lean(path):
        return LeanResult(path, "already lean", size, size)
    kept, n = steady_span(path)
    if n == 0:
        return LeanResult(path, "no windows", size, size)
    drop = [i for i in range(n) if i not in set(kept)]
    import netCDF4

    with netCDF4.Dataset(path) as nc:
        unread = _has_data(nc, UNREAD)
    if not drop and not unread:
        return LeanResult(path, "nothing to drop", size, size, (), tuple(kept))
    if dry_run:
        return LeanResult(path, "would rewrite", size, size, tuple(drop), tuple(kept))
    digest = sha256(path)
    _publish(path, lambda tmp: _copy_lean(path, tmp, drop, kept, digest, size))
    return LeanResult(path, "rewritten", size, path.stat().st_size, tuple(drop), tuple(kept))


def last_span_start(path: Path, span: float) -> float | None:
    """The start of the first window of the final `span` of fields.nc `path`'s record
    (`analysis._common.final_windows`; the record's end: the last sample of timeseries.nc
    beside it, else its last window's end); None without windows (nothing to average)."""
    import xarray as xr

    from analysis._common import TIME, final_windows

    with xr.open_dataset(path, engine="netcdf4") as ds:
        if "window" not in ds.dims or not ds.sizes["window"]:
            return None
        start, end = ds["window_start"].values, ds["window_end"].values
    t1 = float(end[-1])
    ts = path.with_name(RunDir.TIMESERIES)
    if ts.is_file():
        with xr.open_dataset(ts, engine="netcdf4") as t:
            if t.sizes.get(TIME, 0):
                t1 = float(t[TIME].values[-1])
    idx = final_windows(start, end, t1, span)
    if not idx:
        raise ValueError(f"{path}: no window in the final {span:g} of its record (t = {t1:g})")
    return float(start[idx[0]])


def fields_files(paths) -> list[Path]:
    """Every fields.nc under `paths` (a file, a run directory or a sweep directory),
    sorted, each once (symlinked run directories, e.g. results/reproduction/theta_deg=*,
    count as their target)."""
    out: set[Path] = set()
    for p in map(Path, paths):
        if p.is_file():
            out.add(p.resolve())
        elif (p / FIELDS_FILE).is_file():
            out.add((p / FIELDS_FILE).resolve())
        elif p.is_dir():
            out.update(f.resolve() for f in p.glob(f"*/{FIELDS_FILE}"))
        else:
            raise FileNotFoundError(f"{p}: no such file or directory")
    return sorted(out)


def add_arguments(ap: argparse.ArgumentParser) -> argparse.ArgumentParser:
    ap.add_argument("paths", nargs="+", type=Path,
                    help=f"{FIELDS_FILE} files, run directories or sweep directories")
    ap.add_argument("--dry-run", action="store_true", help="say what would be rewritten; write nothing")
    ap.add_argument("--averaged", action="store_true",
                    help="the averaged form: the steady windows' mean and standard error, every window's "
                         "scalars and the per-window measurements of the report's block errors")
    ap.add_argument("--last", type=float, default=None, metavar="T",
                    help="with --averaged: average the windows of the final T of the record [sqrt(D/g)] "
                         "(the launch map's final span, `analysis._common.final_windows`; the record's "
                         f"end from {RunDir.TIMESERIES} beside the file, else its last window): --since "
                         "their first window's start")
    ap.add_argument("--since", type=float, default=None, metavar="T",
                    help="with --averaged: average the windows that start at or after T [sqrt(D/g)] "
                         "instead of the steady ones (e.g. the launch map's final span, T = 1000 for "
                         "its runs to 1,500); the file records it and the analysis averages that span")
    return ap


def run(args: argparse.Namespace) -> int:
    try:
        targets = fields_files(args.paths)
    except FileNotFoundError as exc:
        print(f"chute lean: {exc}", file=sys.stderr)
        return 2
    if (args.since is not None or args.last is not None) and not args.averaged:
        print("chute lean: --since and --last need --averaged (they choose the span the averaged form "
              "averages)", file=sys.stderr)
        return 2
    if args.since is not None and args.last is not None:
        print("chute lean: --since or --last, not both", file=sys.stderr)
        return 2
    before = after = 0
    for f in targets:
        try:
            since = args.since if args.last is None else last_span_start(f, args.last)
            r = make_lean(f, dry_run=args.dry_run, form="averaged" if args.averaged else "lean",
                          since=since)
        except ValueError as exc:
            print(f"chute lean: {exc}", file=sys.stderr)
            return 2
        before += r.bytes_before
        after += r.bytes_after
        print(r.line())
    print(f"chute lean: {len(targets)} files, {before * 1e-6:.2f} MB -> {after * 1e-6:.2f} MB")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = add_arguments(argparse.ArgumentParser(
        prog="chute lean", description=f"rewrite committed {FIELDS_FILE} files in the results "
        "policy's lean form (the steady windows' fields, every window's scalars)"))
    return run(ap.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
