"""The cost of appending windows to a fields.nc: the whole rewrite against the in-place
append (study.engine.netcdf.append), one invocation.

    .venv/bin/python bench/netcdf_append.py                  # 30 windows of 11.4 MB
    .venv/bin/python bench/netcdf_append.py --windows 10 --mb 2 --dir /some/disk

A fields-like dataset: the variables of FieldSampler's fields.nc (the 20 (z, y) fields,
the 8 z and 3 y profiles, the 9 per-window scalars, annotated as the sampler does) on a
z x y grid sized so that one window is about --mb MB (11.4 MB: the holdup-12 channel,
30,860 grains, docs/phase-diagram.md). Window 0 is written by write_atomic, each of the
next ones appended, with the global attributes changing at every append (as `outcome`
and `steady_since` do), by

- **rewrite**: the append before the in-place path, verbatim (read the whole file,
  xr.concat, write it whole through a temporary file with a fixed record dimension,
  fsync, rename, fsync the directory);
- **in place**: `netcdf.append` now (copy the file to the temporary name, write the new
  window into the copy's unlimited record dimension, fsync, rename, fsync the directory).

The two are interleaved window by window (rewrite k, then in place k), so that a change
of the machine's load hits both. Per path: seconds (wall clock of the append calls),
bytes written (/proc/self/io write_bytes: what reached the block layer, the fsync makes
it happen inside the call), the sum of the files' sizes after each append (what each
append writes as its new file), and the final size. At the end the two files are read
back and compared (`netcdf.read`: the same values, dtypes and attributes), and each path
appends one more window to a copy of its final file in a process of its own, which
reports its peak resident memory before and after that append (VmHWM).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from study import files  # noqa: E402
from study.engine import netcdf  # noqa: E402

N_2D, N_Z, N_Y, N_SCALAR = 20, 8, 3, 9  # FieldSampler's fields.nc (tests/test_netcdf_io.py)


def field_dims() -> dict[str, tuple[str, ...]]:
    """Dimensions of the fields.nc variables, in the sampler's order (from the schema)."""
    names = list(netcdf.FIELDS_VARIABLES)
    twod = [n for n in names if n in ("packing_fraction", "velocity_x", "velocity_y",
                                      "velocity_z", "granular_temperature")
            or n.startswith("stress_") or n.startswith("kinetic_stress_")]
    prof_y = ["base_normal_stress", "base_shear_stress_x", "base_shear_stress_y"]
    prof_z = [n for n in names if n.endswith("_profile") or n.startswith("wall_")
              and n not in ("wall_friction", "wall_normal_force", "wall_shear_force_x",
                            "wall_shear_force_z")] + ["pressure"]
    dims = {}
    for n in names:
        if n in twod:
            dims[n] = ("window", "z", "y")
        elif n in prof_y:
            dims[n] = ("window", "y")
        elif n in prof_z:
            dims[n] = ("window", "z")
        else:
            dims[n] = ("window",)
    return dims


def grid(mb: float) -> tuple[int, int]:
    """(nz, ny) with about `mb` MB per window (float64, aspect 240 x 297 at 11.4 MB)."""
    nodes = mb * 1e6 / 8 / N_2D
    nz = max(2, int(round(np.sqrt(nodes * 240 / 297))))
    return nz, max(2, int(round(nodes / nz)))


def window(w: int, nz: int, ny: int, dims: dict, rng: np.random.Generator) -> xr.Dataset:
    sizes = {"window": 1, "z": nz, "y": ny}
    data = {}
    for name, d in dims.items():
        if name == "n_samples":
            data[name] = (d, np.array([100], dtype=np.int64))
        else:
            a = rng.normal(size=tuple(sizes[k] for k in d))
            if len(d) == 3:
                a[:, -3:, :] = np.nan  # the empty nodes above the flow
            data[name] = (d, a)
    ds = xr.Dataset(data, coords={"window": [w], "window_start": ("window", [100.0 * w]),
                                  "window_end": ("window", [100.0 * (w + 1)]),
                                  "y": np.arange(ny) * 0.1, "z": np.arange(nz) * 0.1})
    netcdf.annotate(ds, netcdf.FIELDS_VARIABLES)
    ds.attrs = netcdf.global_attributes(None, theta_deg=25.0, mass_holdup=12.0,
                                        outcome="running", steady_since=-1.0,
                                        windows_written=w + 1)
    return ds


# -- the append before the in-place path (study/engine/netcdf.py before it), verbatim ----

def old_write_atomic(ds: xr.Dataset, path: Path) -> Path:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    ds = netcdf.cf_order(ds)
    try:
        ds.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=netcdf.cf_encoding(ds))
        files.finish(tmp, "netcdf")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    files.fsync_dir(path.parent)
    return path


def old_append(ds: xr.Dataset, path: Path) -> Path:
    if not path.exists():
        return old_write_atomic(ds, path)
    old, ds = netcdf.cf_order(netcdf.read(path)), netcdf.cf_order(ds)
    dim = netcdf.record_dim(ds)
    for name in ds.coords:
        if dim not in ds[name].dims and name in old.coords:
            if not np.array_equal(old[name].values, ds[name].values):
                raise ValueError(f"cannot append to {path}: coordinate {name!r} differs")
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
    return old_write_atomic(merged, path)


# -----------------------------------------------------------------------------------------

def written() -> int:
    with open("/proc/self/io") as fh:
        for line in fh:
            if line.startswith("write_bytes:"):
                return int(line.split()[1])
    return 0


def peak_mb() -> float:
    """This process's peak resident memory [MB]: VmHWM (ru_maxrss would count the parent's
    peak, which Linux carries over the fork and exec of the child)."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def one_append(path: Path, how: str, mb: float) -> None:
    """The memory child: append one window to `path` by `how`; print the peaks [MB]."""
    nz, ny = grid(mb)
    with xr.open_dataset(path) as ds:
        w = int(ds.sizes["window"])
    new = window(w, nz, ny, field_dims(), np.random.default_rng(w))
    before = peak_mb()
    (old_append if how == "rewrite" else netcdf.append)(new, path)
    print(f"{before:.0f} {peak_mb():.0f}")


def memory(path: Path, how: str, mb: float) -> tuple[float, float]:
    """(peak RSS before, after) one append to a copy of `path` by `how`, in a child [MB]."""
    copy = path.with_name(f"memory-{path.name}")
    shutil.copyfile(path, copy)
    try:
        out = subprocess.run([sys.executable, __file__, "--one-append", str(copy), how,
                              "--mb", str(mb)], check=True, capture_output=True, text=True)
    finally:
        copy.unlink(missing_ok=True)
    a, b = out.stdout.split()
    return float(a), float(b)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--one-append", nargs=2, metavar=("FILE", "HOW"), help=argparse.SUPPRESS)
    ap.add_argument("--windows", type=int, default=30)
    ap.add_argument("--mb", type=float, default=11.4, help="MB per window (default 11.4)")
    ap.add_argument("--dir", type=Path, default=None,
                    help="where to write (default: a temporary directory)")
    args = ap.parse_args(argv)
    if args.one_append:
        one_append(Path(args.one_append[0]), args.one_append[1], args.mb)
        return 0
    nz, ny = grid(args.mb)
    dims = field_dims()
    assert sum(len(d) == 3 for d in dims.values()) == N_2D, dims
    base = Path(tempfile.mkdtemp(prefix="netcdf-append-", dir=args.dir))
    paths = {"rewrite": base / "rewrite" / "fields.nc", "in place": base / "inplace" / "fields.nc"}
    for p in paths.values():
        p.parent.mkdir()
    funcs = {"rewrite": old_append, "in place": netcdf.append}
    first = {"rewrite": old_write_atomic, "in place": netcdf.write_atomic}
    secs = dict.fromkeys(paths, 0.0)
    bytes_io = dict.fromkeys(paths, 0)
    sizes = dict.fromkeys(paths, 0)
    last = dict.fromkeys(paths, 0.0)
    rng = np.random.default_rng(0)
    one = window(0, nz, ny, dims, rng)
    per_window = one.nbytes
    print(f"grid z x y = {nz} x {ny}; {len(dims)} variables; one window "
          f"{per_window / 1e6:.1f} MB in memory; {args.windows} windows; in {base}")
    try:
        for k in ("rewrite", "in place"):
            first[k](one, paths[k])
        for w in range(1, args.windows):
            ds = window(w, nz, ny, dims, rng)
            for k in ("rewrite", "in place"):
                b0, t0 = written(), time.perf_counter()
                funcs[k](ds, paths[k])
                dt = time.perf_counter() - t0
                secs[k] += dt
                last[k] = dt
                bytes_io[k] += written() - b0
                sizes[k] += paths[k].stat().st_size
        a, b = netcdf.read(paths["rewrite"]), netcdf.read(paths["in place"])
        xr.testing.assert_identical(a, b)
        for name in a.variables:
            assert a[name].dtype == b[name].dtype, name
        del a, b
        same = "identical (values, dtypes, attributes)"
        mem = {k: memory(paths[k], k.replace(" ", ""), args.mb) for k in paths}
        print(f"\n{args.windows - 1} appends; read back: {same}\n")
        print("| path | seconds | last append [s] | bytes written (/proc) | sum of file sizes "
              "| final file | peak RSS of one more append (before) |")
        print("|---|---|---|---|---|---|---|")
        for k in paths:
            print(f"| {k} | {secs[k]:.1f} | {last[k]:.2f} | {bytes_io[k] / 1e9:.2f} GB "
                  f"| {sizes[k] / 1e9:.2f} GB | {paths[k].stat().st_size / 1e6:.1f} MB "
                  f"| {mem[k][1]:.0f} MB ({mem[k][0]:.0f}) |")
        r, i = "rewrite", "in place"
        print(f"\nratio rewrite / in place: seconds {secs[r] / secs[i]:.2f}, last append "
              f"{last[r] / last[i]:.2f}, bytes written {bytes_io[r] / max(1, bytes_io[i]):.2f}, "
              f"file sizes {sizes[r] / sizes[i]:.3f}")
    finally:
        shutil.rmtree(base, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
