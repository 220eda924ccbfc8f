"""netCDF output: attribute round trip, atomic writes, append (in place and whole),
truncate and exact resume."""

import os
import shutil

import numpy as np
import pytest
import xarray as xr

from study.engine import netcdf
from study.engine.samplers import FieldSampler, TimeSeriesSampler, snapshot_from_arrays
from study.engine.snapshot import SamplingContext

RHO = 6.0 / np.pi


def make_ctx(**kw):
    base = dict(comm=None, L=6.0, W=8.0, theta_deg=20.0, side_walls=True, dt=1e-3,
                every=10, window_steps=50, grid=0.5, z_max=6.0, n_grains=120,
                total_mass=120.0, grain_density=RHO,
                attrs={"seed": 42, "scene": "[scene]\ntheta_deg = 20.0\n", "base": "flat",
                       "mass_holdup": 4.0, "source": "chute-study test, LAMMPS none",
                       "flag": True, "nothing": None})
    base.update(kw)
    return SamplingContext(**base)


class Assembly:
    """A deterministic moving assembly with base and wall contacts (same for any run)."""

    def __init__(self, n=120, seed=0, L=6.0, W=8.0):
        rng = np.random.default_rng(seed)
        self.L, self.W = L, W
        self.r = rng.uniform(0.45, 0.55, n)
        self.x0 = np.column_stack([rng.uniform(0, L, n), rng.uniform(self.r, W - self.r),
                                   rng.uniform(self.r, 4.0, n)])
        self.v0 = rng.normal(0, 1, (n, 3))

    def snapshot(self, step, dt=1e-3):
        t = step * dt
        rng = np.random.default_rng(step)
        v = self.v0 + rng.normal(0, 0.3, self.v0.shape)
        unwrapped = self.x0[:, 0] + 0.5 * t + 0.1 * np.sin(step)
        image = np.floor(unwrapped / self.L).astype(np.int64)
        x = self.x0.copy()
        x[:, 0] = unwrapped - image * self.L
        x[:, 1] = np.clip(x[:, 1] + 0.05 * np.sin(step + np.arange(len(x))), self.r,
                          self.W - self.r)
        n = len(x)
        bc = np.zeros((n, 8))
        on = x[:, 2] < 0.6
        bc[on, 0] = 1
        bc[on, 1:4] = np.column_stack([-0.1 * np.ones(on.sum()), rng.normal(0, 0.05, on.sum()),
                                       np.ones(on.sum())])
        bc[:, 4:6] = x[:, :2]
        bc[:, 7] = self.r
        wc = np.zeros((n, 8))
        near = x[:, 1] < 0.6
        wc[near, 0] = 1
        wc[near, 1:4] = [-0.05, 0.3, 0.02]
        wc[near, 4] = x[near, 0]
        wc[near, 6] = x[near, 2]
        wc[:, 7] = self.r
        return snapshot_from_arrays(
            step=step, time=t, x=x, v=v, radius=self.r, omega=0.5 * v,
            image=np.column_stack([image, 0 * image, 0 * image]), base_contact=bc,
            wall_contact=wc)


def run(samplers, asm, steps, out_dir=None, flush_at=()):
    for s in steps:
        snap = asm.snapshot(s)
        for sm in samplers:
            sm.sample(snap)
        if s in flush_at:
            for sm in samplers:
                sm.flush(out_dir)


def npz_roundtrip(state, path):
    """What the driver does with state_dict(): np.savez, then np.load at resume."""
    np.savez(path, **state)
    with np.load(path) as f:
        return {k: f[k] for k in f.files}


def test_roundtrip_keeps_every_attribute(tmp_path):
    ctx = make_ctx()
    asm = Assembly()
    ts, fs = TimeSeriesSampler().prepare(ctx), FieldSampler().prepare(ctx)
    run([ts, fs], asm, range(0, 151, 10))
    fs.outcome = "steady"
    ts.flush(tmp_path)
    fs.flush(tmp_path)
    for mem, name in ((ts.to_dataset(), "timeseries.nc"), (fs.to_dataset(), "fields.nc")):
        disk = netcdf.read(tmp_path / name)
        assert set(disk.variables) == set(mem.variables)
        for var in mem.variables:
            assert disk[var].attrs == mem[var].attrs, var
            assert disk[var].dims == mem[var].dims
            np.testing.assert_array_equal(disk[var].values, mem[var].values)
        # history carries the creation time: compare the rest exactly.
        a = {k: v for k, v in mem.attrs.items() if k != "history"}
        b = {k: v for k, v in disk.attrs.items() if k != "history"}
        assert a.keys() == b.keys()
        for key in a:
            np.testing.assert_equal(b[key], a[key])
        assert disk.attrs["Conventions"] == "CF-1.8"
        assert disk.attrs["flag"] == 1 and "nothing" not in disk.attrs
        assert disk.attrs["scene"].startswith("[scene]")
    assert netcdf.read(tmp_path / "fields.nc").attrs["outcome"] == "steady"


def test_atomic_write_leaves_no_temporary_and_keeps_old_file_on_failure(tmp_path):
    path = tmp_path / "a.nc"
    ds = xr.Dataset({"kinetic_energy": ("t", [1.0, 2.0])}, coords={"t": [0.0, 1.0]})
    netcdf.write_atomic(ds, path)
    bad = ds.assign(kinetic_energy=("t", np.array([object(), object()])))
    with pytest.raises(Exception):
        netcdf.write_atomic(bad, path)
    assert os.listdir(tmp_path) == ["a.nc"]
    np.testing.assert_array_equal(netcdf.read(path).kinetic_energy, [1.0, 2.0])


def test_append_then_truncate_gives_no_duplicate_no_gap(tmp_path):
    path = tmp_path / "timeseries.nc"

    def rows(steps):
        steps = np.asarray(steps)
        return xr.Dataset({"kinetic_energy": ("t", steps * 0.5)},
                          coords={"t": steps * 1e-3, "step": ("t", steps)})

    netcdf.append(rows(range(0, 50, 10)), path)
    netcdf.append(rows(range(50, 100, 10)), path)
    # Crash: the checkpoint was at step 60; steps 70..90 were written after it.
    assert netcdf.truncate_after(path, 60, coord="step") == 7
    netcdf.append(rows(range(70, 120, 10)), path)
    got = netcdf.read(path).step.values
    np.testing.assert_array_equal(got, np.arange(0, 120, 10))
    # By time, with recomputed float times (step * dt) and a missing file.
    assert netcdf.truncate_after(path, 30 * 1e-3) == 4
    assert netcdf.truncate_after(tmp_path / "missing.nc", 0.0) == 0


def test_append_refuses_a_different_grid(tmp_path):
    path = tmp_path / "f.nc"
    a = xr.Dataset({"pressure": (("window", "z"), np.zeros((1, 3)))},
                   coords={"window": [0], "z": [0.0, 0.5, 1.0]})
    netcdf.append(a, path)
    b = a.assign_coords(window=[1], z=[0.0, 0.25, 0.5])
    with pytest.raises(ValueError, match="differs"):
        netcdf.append(b, path)


def test_crash_and_resume_mid_window_reproduces_the_uninterrupted_files(tmp_path):
    # Uninterrupted reference: 0..400 every 10, windows of 50 (8 windows), flushes at
    # 130 and 270 and at the end.
    ctx = make_ctx()
    asm = Assembly()
    steps = list(range(0, 401, 10))
    ref = tmp_path / "ref"
    ts, fs = TimeSeriesSampler().prepare(ctx), FieldSampler().prepare(ctx)
    run([ts, fs], asm, steps, ref, flush_at=(130, 270))
    ts.flush(ref)
    fs.flush(ref)

    # Crashing run: checkpoint at 130 (flush, then state), mid-window 2 (100, 150].
    out = tmp_path / "run"
    ts, fs = TimeSeriesSampler().prepare(ctx), FieldSampler().prepare(ctx)
    run([ts, fs], asm, [s for s in steps if s <= 130], out, flush_at=(130,))
    state = npz_roundtrip(ts.state_dict() | fs.state_dict(), tmp_path / "sampler.130.npz")
    # ... it goes on, flushes at 270 (windows up to 5 and rows up to 270 on disk) and
    # crashes at 300 before the next checkpoint.
    run([ts, fs], asm, [s for s in steps if 130 < s <= 300], out, flush_at=(270,))
    assert netcdf.read(out / "fields.nc").sizes["window"] == 5

    # Resume from the checkpoint at 130.
    ts, fs = TimeSeriesSampler().prepare(ctx), FieldSampler().prepare(ctx)
    ts.load_state_dict(state)
    fs.load_state_dict(state)
    run([ts, fs], asm, [s for s in steps if s > 130], out, flush_at=(270,))
    ts.flush(out)
    fs.flush(out)

    for name in ("timeseries.nc", "fields.nc"):
        a, b = netcdf.read(ref / name), netcdf.read(out / name)
        for var in a.variables:
            # Serial: the resumed sums are the same floats added in the same order.
            np.testing.assert_array_equal(b[var].values, a[var].values, err_msg=var)
    got = netcdf.read(out / "timeseries.nc").step.values
    np.testing.assert_array_equal(got, steps)          # no duplicate, no gap
    assert list(netcdf.read(out / "fields.nc").window.values) == list(range(8))
    # The resumed time series keeps the whole history in memory.
    assert ts.to_dataset().sizes["t"] == len(steps)


@pytest.mark.parametrize("driver_truncates", [False, True])
def test_resume_from_state_taken_before_the_checkpoint_flush(tmp_path, driver_truncates):
    # What Simulation.checkpoint does: state_dict() first, then flush(); the rows up to
    # the checkpoint are in the state and on disk. At resume it may call
    # truncate_outputs(out_dir, step) on rank 0 right after load_state_dict.
    ctx = make_ctx()
    asm = Assembly()
    steps = list(range(0, 201, 10))
    ref = tmp_path / "ref"
    ts, fs = TimeSeriesSampler().prepare(ctx), FieldSampler().prepare(ctx)
    run([ts, fs], asm, steps)
    ts.flush(ref)
    fs.flush(ref)

    out = tmp_path / "run"
    ts, fs = TimeSeriesSampler().prepare(ctx), FieldSampler().prepare(ctx)
    run([ts, fs], asm, [s for s in steps if s <= 60], out, flush_at=(40,))
    state = npz_roundtrip(ts.state_dict() | fs.state_dict(), tmp_path / "s.npz")
    ts.flush(out)
    fs.flush(out)
    run([ts, fs], asm, [s for s in steps if 60 < s <= 120], out, flush_at=(120,))

    ts, fs = TimeSeriesSampler().prepare(ctx), FieldSampler().prepare(ctx)
    ts.load_state_dict(state)
    fs.load_state_dict(state)
    if driver_truncates:
        ts.truncate_outputs(out, 60)
        fs.truncate_outputs(out, 60)
        assert netcdf.read(out / "timeseries.nc").step.values[-1] == 40
    run([ts, fs], asm, [s for s in steps if s > 60])
    ts.flush(out)
    fs.flush(out)
    for name in ("timeseries.nc", "fields.nc"):
        a, b = netcdf.read(ref / name), netcdf.read(out / name)
        for var in a.variables:
            np.testing.assert_array_equal(b[var].values, a[var].values, err_msg=var)


def test_fresh_run_replaces_a_stale_file(tmp_path):
    ctx = make_ctx()
    asm = Assembly()
    for _ in range(2):
        ts = TimeSeriesSampler().prepare(ctx)
        run([ts], asm, range(0, 51, 10))
        ts.flush(tmp_path)
    np.testing.assert_array_equal(netcdf.read(tmp_path / "timeseries.nc").step,
                                  np.arange(0, 51, 10))


def test_empty_fields_file_is_valid_before_the_first_window(tmp_path):
    ctx = make_ctx()
    fs = FieldSampler().prepare(ctx)
    run([fs], Assembly(), range(0, 31, 10))
    fs.flush(tmp_path)
    ds = netcdf.read(tmp_path / "fields.nc")
    assert ds.sizes["window"] == 0 and ds.sizes["y"] == fs.grid.ny
    run([fs], Assembly(), range(40, 101, 10))
    fs.flush(tmp_path)
    assert list(netcdf.read(tmp_path / "fields.nc").window.values) == [0, 1]


def test_outcome_change_rewrites_attributes_and_no_out_dir_writes_nothing(tmp_path):
    ctx = make_ctx()
    ts, fs = TimeSeriesSampler().prepare(ctx), FieldSampler().prepare(ctx)
    run([ts, fs], Assembly(), range(0, 101, 10))
    assert ts.flush(None) is None and fs.flush(None) is None
    assert list(tmp_path.iterdir()) == []
    fs.flush(tmp_path)
    assert netcdf.read(tmp_path / "fields.nc").attrs["outcome"] == "running"
    fs.set_attrs({"outcome": "steady", "steady_since": 12.5})
    fs.flush(tmp_path)
    ds = netcdf.read(tmp_path / "fields.nc")
    assert ds.attrs["outcome"] == "steady" and ds.attrs["steady_since"] == 12.5
    assert ds.sizes["window"] == 2


def test_files_are_written_in_cf_order_with_cf_1_8_types(tmp_path):
    ctx = make_ctx()
    fs = FieldSampler().prepare(ctx)
    ts = TimeSeriesSampler().prepare(ctx)
    run([ts, fs], Assembly(), range(0, 101, 10))
    fs.flush(tmp_path)
    ts.flush(tmp_path)
    import netCDF4

    with netCDF4.Dataset(tmp_path / "fields.nc") as nc:
        # CF 2.4: T, Z, Y, X.
        assert nc["packing_fraction"].dimensions == ("window", "z", "y")
        # CF 2.5.1: no _FillValue on coordinates; CF-1.8 has no int64.
        for name in ("window", "window_start", "window_end", "y", "z"):
            assert "_FillValue" not in nc[name].ncattrs(), name
        assert nc["window"].dtype == np.int32 and nc["n_samples"].dtype == np.int32
        assert nc["z"].positive == "up" and nc["z"].axis == "Z" and nc["y"].axis == "Y"
        assert "axis" not in nc["window"].ncattrs() and nc["window"].cartesian_axis == "T"
    with netCDF4.Dataset(tmp_path / "timeseries.nc") as nc:
        # the record dimension is t: IOOS takes a dimension named "time" for a calendar time
        assert list(nc.dimensions) == ["t"] and "time" not in nc.variables
        assert "axis" not in nc["t"].ncattrs() and nc["t"].cartesian_axis == "T"
        assert nc["step"].dtype == np.int32


def test_a_step_past_int32_is_written_exactly_as_float64(tmp_path):
    steps = np.array([0, 2**31 + 7], dtype=np.int64)
    ds = xr.Dataset({"kinetic_energy": ("t", [1.0, 2.0])},
                    coords={"t": [0.0, 1.0], "step": ("t", steps)})
    netcdf.write_atomic(ds, tmp_path / "t.nc")
    back = netcdf.read(tmp_path / "t.nc").step.values
    assert back.dtype == np.float64
    np.testing.assert_array_equal(back.astype(np.int64), steps)


def test_append_to_a_file_in_the_old_layout_continues_in_the_current_schema(tmp_path):
    # A run started before the CF clean-up: (window, y, z) fields and axis = "T" on the
    # window index; resuming it appends windows in the current layout and attributes.
    ctx = make_ctx()
    fs = FieldSampler().prepare(ctx)
    run([fs], Assembly(), range(0, 201, 10))
    new = fs.to_dataset()
    first, rest = new.isel(window=[0, 1]), new.isel(window=[2, 3])
    old = first.transpose("window", "y", "z")
    old["window"].attrs = {**old["window"].attrs, "axis": "T"}
    old.to_netcdf(tmp_path / "fields.nc")
    netcdf.append(rest, tmp_path / "fields.nc")
    disk = netcdf.read(tmp_path / "fields.nc")
    assert disk.packing_fraction.dims == ("window", "z", "y")
    assert "axis" not in disk.window.attrs
    np.testing.assert_array_equal(disk.packing_fraction.values, new.packing_fraction.values)


def _to_legacy_time(path):
    """Rewrite a timeseries.nc in the schema before the rename: dimension `time`."""
    with xr.open_dataset(path) as ds:
        old = ds.load().rename({"t": "time"})
    old.encoding = {}  # fixed-size, as those files were
    old.to_netcdf(path)
    with xr.open_dataset(path) as ds:
        assert "time" in ds.dims and "t" not in ds.variables


@pytest.mark.parametrize("driver_truncates", [False, True])
def test_resume_of_a_run_written_with_dimension_time_continues_with_t(tmp_path,
                                                                      driver_truncates):
    # A run checkpointed before the record dimension was renamed from `time` to `t`: its
    # timeseries.nc has `time` and its sampler state the key "ts_time". Resumed now, the
    # file is read with `t`, truncated to the checkpoint and appended to: the result is
    # the uninterrupted run's file, in the current schema.
    ctx = make_ctx()
    asm = Assembly()
    steps = list(range(0, 201, 10))
    ref = tmp_path / "ref"
    ts = TimeSeriesSampler().prepare(ctx)
    run([ts], asm, steps)
    ts.flush(ref)

    out = tmp_path / "run"
    ts = TimeSeriesSampler().prepare(ctx)
    run([ts], asm, [s for s in steps if s <= 60], out, flush_at=(60,))
    state = ts.state_dict()
    state["ts_time"] = state.pop("ts_t")
    state = npz_roundtrip(state, tmp_path / "s.npz")
    run([ts], asm, [s for s in steps if 60 < s <= 120], out, flush_at=(120,))
    _to_legacy_time(out / "timeseries.nc")
    legacy = netcdf.read(out / "timeseries.nc")      # read renames `time` to `t`
    assert legacy.kinetic_energy.dims == ("t",) and "time" not in legacy.variables
    assert legacy["t"].attrs["cartesian_axis"] == "T"

    ts = TimeSeriesSampler().prepare(ctx)
    ts.load_state_dict(state)
    if driver_truncates:
        ts.truncate_outputs(out, 60)
        assert netcdf.read(out / "timeseries.nc").step.values[-1] == 60
    run([ts], asm, [s for s in steps if s > 60])
    ts.flush(out)
    a, b = netcdf.read(ref / "timeseries.nc"), netcdf.read(out / "timeseries.nc")
    assert set(b.variables) == set(a.variables)
    for var in a.variables:
        np.testing.assert_array_equal(b[var].values, a[var].values, err_msg=var)
    with xr.open_dataset(out / "timeseries.nc") as disk:    # on disk too, not only in read
        assert dict(disk.sizes) == {"t": len(steps)} and "time" not in disk.variables
    np.testing.assert_array_equal(ts.to_dataset()["t"].values, a["t"].values)


def test_truncate_after_by_time_in_a_file_with_dimension_time(tmp_path):
    ts = TimeSeriesSampler().prepare(make_ctx())
    run([ts], Assembly(), range(0, 101, 10), tmp_path, flush_at=(100,))
    _to_legacy_time(tmp_path / "timeseries.nc")
    assert netcdf.truncate_after(tmp_path / "timeseries.nc", 0.05) == 6
    ds = netcdf.read(tmp_path / "timeseries.nc")
    np.testing.assert_array_equal(ds.step.values, np.arange(0, 51, 10))
    np.testing.assert_allclose(ds["t"].values, np.arange(0, 51, 10) * 1e-3)


# -- appends in place: the record dimension unlimited, the file copied, records added ------

def legacy_write(ds, path):
    """What write_atomic wrote before the in-place appends: a fixed record dimension."""
    ds = netcdf.cf_order(ds)
    ds.to_netcdf(path, engine="netcdf4", format="NETCDF4", encoding=netcdf.cf_encoding(ds))


def legacy_append(ds, path):
    """What append did before the in-place appends: read, concatenate, write whole."""
    if not os.path.exists(path):
        return legacy_write(ds, path)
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
    legacy_write(merged, path)


def _attr(value):
    if isinstance(value, str):
        return ("str", value)
    a = np.asarray(value)
    return (str(a.dtype), a.shape, a.tobytes())


def nc_dump(path):
    """Everything a netCDF-4 file holds, as netCDF4 sees it: the dimensions (unlimited or
    not), the variables in order with their dims, stored type, chunks, filters, byte
    order, attributes in order (with _FillValue) and raw bytes, the global attributes."""
    import netCDF4

    with netCDF4.Dataset(path) as nc:
        nc.set_auto_maskandscale(False)
        out = {"model": nc.data_model, "groups": list(nc.groups),
               "dims": [(n, d.isunlimited(), len(d)) for n, d in nc.dimensions.items()],
               "attrs": [(a, _attr(nc.getncattr(a))) for a in nc.ncattrs()], "vars": []}
        for name, v in nc.variables.items():
            out["vars"].append((name, v.dimensions, str(v.dtype), v.chunking(), v.filters(),
                                v.endian(), [(a, _attr(v.getncattr(a))) for a in v.ncattrs()],
                                np.asarray(v[...]).tobytes()))
    return out


def assert_same_read(a, b):
    """`read` of both files identical: values (to the bit), dtypes, attributes."""
    x, y = netcdf.read(a), netcdf.read(b)
    xr.testing.assert_identical(x, y)
    assert list(x.variables) == list(y.variables)
    for name in x.variables:
        assert x[name].dtype == y[name].dtype, name
        assert x[name].values.tobytes() == y[name].values.tobytes(), name
        assert [(k, _attr(v)) for k, v in x[name].attrs.items()] == \
            [(k, _attr(v)) for k, v in y[name].attrs.items()], name
    assert [(k, _attr(v)) for k, v in x.attrs.items()] == \
        [(k, _attr(v)) for k, v in y.attrs.items()]


@pytest.fixture
def rewrites(monkeypatch):
    """The names of the files `append` rewrote whole (fell back)."""
    calls = []
    whole = netcdf._append_rewrite

    def rewrite(ds, path, dim):
        calls.append(path.name)
        return whole(ds, path, dim)

    monkeypatch.setattr(netcdf, "_append_rewrite", rewrite)
    return calls


def series(steps, seed=0):
    """Time series rows of the real schema at `steps`, with a NaN and a -NaN."""
    steps = np.asarray(steps, dtype=np.int64)
    rng = np.random.default_rng(seed)
    data = {}
    for name in netcdf.TIMESERIES_VARIABLES:
        if name.startswith("n_"):
            data[name] = ("t", rng.integers(0, 100, steps.size))
        else:
            data[name] = ("t", rng.normal(size=steps.size))
    if steps.size > 2:
        data["velocity_y"][1][1] = np.nan
        data["velocity_y"][1][2] = -np.nan
    ds = xr.Dataset(data, coords={"t": steps * 1e-3, "step": ("t", steps)})
    netcdf.annotate(ds, netcdf.TIMESERIES_VARIABLES)
    ds.attrs = netcdf.global_attributes(make_ctx(), outcome="running")
    return ds


def field_pieces():
    """A fields.nc written in pieces: (first write, appends), with attribute changes and
    an append of no record (a flush that only changes the outcome)."""
    fs = FieldSampler().prepare(make_ctx())
    run([fs], Assembly(), range(0, 401, 10))
    full = fs.to_dataset()
    assert full.sizes["window"] == 8
    attrs = dict(full.attrs)
    pieces = [full.isel(window=w) for w in ([0, 1], [2], [3, 4], [], [5, 6, 7])]
    pieces[2] = pieces[2][list(reversed(list(pieces[2].data_vars)))]  # the file's order wins
    pieces[3].attrs = {**attrs, "outcome": "steady", "steady_since": 0.2}
    pieces[4].attrs = {**attrs, "outcome": "steady", "steady_since": 0.2, "extra": [1.5, 2.5]}
    pieces[4]["pressure"].attrs = {**pieces[4]["pressure"].attrs, "comment": "new attribute"}
    return pieces[0], pieces[1:]


def series_pieces():
    """A timeseries.nc written in pieces across the 512-row chunks of its variables."""
    edges = [0, 500, 800, 801, 801, 1300]
    pieces = [series(np.arange(a, b) * 10, seed=a) for a, b in zip(edges, edges[1:])]
    pieces[3].attrs = {**pieces[3].attrs, "outcome": "steady"}
    return pieces[0], pieces[1:]


@pytest.mark.parametrize("pieces", [field_pieces, series_pieces])
def test_in_place_appends_give_the_file_a_rewrite_gives(tmp_path, monkeypatch, rewrites, pieces):
    first, rest = pieces()
    name = "f.nc"
    fast, whole, before = (tmp_path / d / name for d in ("fast", "whole", "before"))
    for p in (fast, whole, before):
        p.parent.mkdir()
    netcdf.write_atomic(first, fast)
    netcdf.write_atomic(first, whole)
    legacy_write(first, before)
    for ds in rest:
        netcdf.append(ds, fast)
        legacy_append(ds, before)
    assert rewrites == []  # every append in place
    monkeypatch.setattr(netcdf, "_append_in_place", lambda ds, path, dim: False)
    for ds in rest:
        netcdf.append(ds, whole)
    assert len(rewrites) == len(rest)
    # The same file as the rewrite gives, to the byte of every value and attribute.
    assert nc_dump(fast) == nc_dump(whole)
    # And read back, the same as what append wrote before the in-place appends.
    assert_same_read(fast, before)
    assert sorted(os.listdir(fast.parent)) == [name]
    merged = xr.concat([first, *rest], dim=netcdf.record_dim(first))
    disk = netcdf.read(fast)
    for var in merged.data_vars:
        np.testing.assert_array_equal(disk[var].values,
                                      merged[var].transpose(*disk[var].dims).values)


def test_write_atomic_writes_the_record_dimension_unlimited_with_fixed_chunks(tmp_path):
    import netCDF4

    netcdf.write_atomic(series(np.arange(0, 300) * 10), tmp_path / "t.nc")
    first, _ = field_pieces()
    netcdf.write_atomic(first, tmp_path / "f.nc")
    with netCDF4.Dataset(tmp_path / "t.nc") as nc:
        assert nc.dimensions["t"].isunlimited()
        # whatever the number of rows (netCDF-C would chunk later variables by it)
        for v in nc.variables.values():
            assert v.chunking() == [4096 // v.dtype.itemsize], v.name
    with netCDF4.Dataset(tmp_path / "f.nc") as nc:
        assert nc.dimensions["window"].isunlimited() and not nc.dimensions["y"].isunlimited()
        assert nc["packing_fraction"].chunking() == [1, len(nc.dimensions["z"]),
                                                     len(nc.dimensions["y"])]
        assert nc["y"].chunking() == "contiguous"


def _unlimited(ds, path, dim="t", **kw):
    """`ds` written with its record dimension unlimited but otherwise as given."""
    ds = netcdf.cf_order(ds)
    enc = netcdf.cf_encoding(ds)
    for name, e in kw.pop("encoding", {}).items():
        enc.setdefault(name, {}).update(e)
    ds.to_netcdf(path, engine="netcdf4", encoding=enc, unlimited_dims=[dim], **kw)


def _first_series():
    return series(np.arange(0, 30) * 10)


def _next_series(**kw):
    return series(np.arange(30, 50) * 10, seed=1)


def _fallback_cases():
    """name -> (write the first file at path, the records appended to it)."""
    def fixed(path):
        legacy_write(_first_series(), path)

    def legacy_time(path):
        _unlimited(_first_series().rename({"t": "time"}), path, dim="time")

    def old_layout(path):
        first, _ = field_pieces()
        _unlimited(first.transpose("window", "y", "z"), path, dim="window")

    def wide_step():
        ds = _next_series()
        return ds.assign_coords(step=("t", ds.step.values + 2**31))

    def float64_step(path):
        ds = _first_series()
        netcdf.write_atomic(ds.assign_coords(step=("t", ds.step.values + 2**31)), path)

    def float32():
        ds = _next_series()
        return ds.assign(kinetic_energy=ds.kinetic_energy.astype(np.float32))

    def strings(path):
        netcdf.write_atomic(_first_series().assign(label=("t", ["a"] * 30)), path)

    def with_fill(path):
        _unlimited(_first_series(), path, encoding={
            "kinetic_energy": {"_FillValue": -999.0, "chunksizes": (512,)},
            **{n: {"chunksizes": (512,)} for n in netcdf.TIMESERIES_VARIABLES
               if not n.startswith("n_") and n != "kinetic_energy"},
            **{n: {"chunksizes": (1024,)} for n in ("n_base_contacts", "n_wall_contacts")},
            "t": {"chunksizes": (512,)}, "step": {"chunksizes": (1024,)}})

    def default_chunks(path):
        _unlimited(_first_series(), path)  # netCDF-C's chunks: by the rows, for most

    def compressed(path):
        _unlimited(_first_series(), path, encoding={"kinetic_energy": {"zlib": True}})

    def classic(path):
        ds = netcdf.cf_order(_first_series())
        ds.to_netcdf(path, format="NETCDF4_CLASSIC", encoding=netcdf.cf_encoding(ds),
                     unlimited_dims=["t"])

    def packed(path):
        netcdf.write_atomic(_first_series(), path)
        ds = netcdf.cf_order(_first_series())
        enc, dims = netcdf.write_encoding(ds)
        enc["kinetic_energy"]["scale_factor"] = 2.0  # read() multiplies the stored values
        ds.to_netcdf(path, engine="netcdf4", encoding=enc, unlimited_dims=dims)

    def other_units():
        ds = _next_series()
        ds["kinetic_energy"].attrs["units"] = "J"
        return ds

    def new_variable():
        return _next_series().assign(extra=("t", np.ones(20)))

    def missing_variable():
        return _next_series().drop_vars("distance")

    first = lambda path: netcdf.write_atomic(_first_series(), path)  # noqa: E731
    return {
        "fixed record dimension (a file written before)": (fixed, _next_series),
        "legacy dimension time": (legacy_time, _next_series),
        "old layout (window, y, z)": (old_layout, lambda: field_pieces()[1][0]),
        "int32 value past int32": (first, wide_step),
        "int variable already float64": (float64_step, _next_series),
        "float32 records to float64": (first, float32),
        "string variable": (strings, lambda: _next_series().assign(label=("t", ["b"] * 20))),
        "_FillValue not NaN": (with_fill, _next_series),
        "other chunks": (default_chunks, _next_series),
        "compressed variable": (compressed, _next_series),
        "classic model": (classic, _next_series),
        "packed variable (scale_factor)": (packed, _next_series),
        "other units (a decoding attribute)": (first, other_units),
        "new variable": (first, new_variable),
        "missing variable": (first, missing_variable),
    }


FALLBACKS = _fallback_cases()


@pytest.mark.parametrize("case", list(FALLBACKS))
def test_append_falls_back_to_the_rewrite_and_gives_what_it_gave_before(tmp_path, rewrites,
                                                                        case):
    import netCDF4

    make, records = FALLBACKS[case]
    path, before = tmp_path / "now" / "x.nc", tmp_path / "before" / "x.nc"
    path.parent.mkdir()
    before.parent.mkdir()
    make(path)
    shutil.copyfile(path, before)
    ds = records()
    netcdf.append(ds, path)
    assert rewrites == ["x.nc"], case
    legacy_append(ds, before)
    assert_same_read(path, before)
    assert os.listdir(path.parent) == ["x.nc"]
    # rewritten in the current layout: the next append, in the file's schema, goes in
    # place (but for the strings)
    with netCDF4.Dataset(path) as nc:
        dim = "window" if "window" in nc.dimensions else "t"
        assert nc.dimensions[dim].isunlimited()
    more = netcdf.read(path).isel({dim: [-1]})
    more = more.assign_coords({dim: (dim, more[dim].values + 1, more[dim].attrs)})
    more.attrs = {**more.attrs, "outcome": "steady"}
    netcdf.append(more, path)
    legacy_append(more, before)
    assert_same_read(path, before)
    assert len(rewrites) == (2 if case == "string variable" else 1), rewrites


def test_a_variable_shorter_than_the_record_dimension_reads_as_the_rewrite_gives(tmp_path,
                                                                                rewrites):
    # netCDF gives the records a variable lacks as its fill value, either way
    import netCDF4

    path, before = tmp_path / "x.nc", tmp_path / "before.nc"
    netcdf.write_atomic(_first_series(), path)
    with netCDF4.Dataset(path, "a") as nc:  # one variable a row longer than the rest
        nc["kinetic_energy"][30] = 1.0
    shutil.copyfile(path, before)
    netcdf.append(_next_series(), path)
    legacy_append(_next_series(), before)
    assert rewrites == []
    assert_same_read(path, before)
    assert netcdf.read(path).sizes["t"] == 51


@pytest.mark.parametrize("first", [netcdf.write_atomic, legacy_write])
def test_a_different_grid_is_refused_either_way_and_the_file_kept(tmp_path, first):
    path = tmp_path / "f.nc"
    a = xr.Dataset({"pressure": (("window", "z"), np.zeros((1, 3)))},
                   coords={"window": [0], "z": [0.0, 0.5, 1.0]})
    first(a, path)
    before = path.read_bytes()
    with pytest.raises(ValueError, match="differs"):
        netcdf.append(a.assign_coords(window=[1], z=[0.0, 0.25, 0.5]), path)
    assert path.read_bytes() == before and os.listdir(tmp_path) == ["f.nc"]


@pytest.mark.parametrize("first", [netcdf.write_atomic, legacy_write])
def test_appending_to_a_damaged_file_names_it_and_keeps_it(tmp_path, first):
    from study.errors import DamagedFile

    path = tmp_path / "timeseries.nc"
    first(_first_series(), path)
    os.truncate(path, path.stat().st_size // 2)
    before = path.read_bytes()
    with pytest.raises(DamagedFile, match="timeseries.nc"):
        netcdf.append(_next_series(), path)
    assert path.read_bytes() == before and os.listdir(tmp_path) == ["timeseries.nc"]


class _Exploding:
    """A netCDF4.Dataset opened for appending whose `at`-th variable write (or attribute
    deletion) raises, as a kill in the middle would stop it."""

    def __init__(self, nc, at, what):
        self._nc, self._left, self._what = nc, at, what

    def _tick(self):
        self._left -= 1
        if self._left <= 0:
            raise RuntimeError("simulated crash in the middle of the in-place append")

    def __getattr__(self, name):
        return getattr(self._nc, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._nc.close()

    @property
    def variables(self):
        outer = self

        class Var:
            def __init__(self, v):
                self._v = v

            def __getattr__(self, name):
                return getattr(self._v, name)

            def __setitem__(self, idx, data):
                if outer._what == "records":
                    outer._tick()
                self._v[idx] = data

            def delncattr(self, name):
                if outer._what == "attributes":
                    outer._tick()
                self._v.delncattr(name)

        return {k: Var(v) for k, v in self._nc.variables.items()}


@pytest.mark.parametrize("where", ["copy", "records", "attributes", "fsync"])
def test_a_crash_in_the_middle_of_an_in_place_append_keeps_the_old_file(tmp_path, monkeypatch,
                                                                        where):
    import netCDF4

    from study import files

    first, rest = field_pieces()
    path = tmp_path / "fields.nc"
    netcdf.write_atomic(first, path)
    netcdf.append(rest[0], path)
    before = path.read_bytes()
    ds = rest[-1]  # records, a changed global and variable attribute
    if where == "copy":
        def half(src, dst):
            with open(src, "rb") as a, open(dst, "wb") as b:
                b.write(a.read()[: os.path.getsize(src) // 2])
            raise OSError(28, "No space left on device")
        monkeypatch.setattr(shutil, "copyfile", half)
        error = OSError
    elif where == "fsync":
        monkeypatch.setenv(files.FAULT_ENV, "netcdf")
        error = OSError
    else:
        monkeypatch.setattr(netcdf, "_open_copy",
                            lambda p: _Exploding(netCDF4.Dataset(p, "a"), 3, where))
        error = RuntimeError
    with pytest.raises(error):
        netcdf.append(ds, path)
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["fields.nc"]  # no temporary file left
    monkeypatch.undo()
    netcdf.append(ds, path)  # and the append, once more, is whole
    assert netcdf.read(path).sizes["window"] == 6


_KILL_CHILD = r"""
import sys
import numpy as np, xarray as xr
from study.engine import netcdf

def whole(*a):
    raise AssertionError("fell back to the rewrite")
netcdf._append_rewrite = whole
path = sys.argv[1]
z, y = np.arange(40) * 0.5, np.arange(50) * 0.5

def window(w):
    vals = {f"v{i}": (("window", "z", "y"), np.full((1, 40, 50), w + i / 100)) for i in range(8)}
    ds = xr.Dataset(vals, coords={"window": [w], "z": z, "y": y})
    ds.attrs = {"history": "created", "outcome": f"window {w}"}
    return ds

import os
n = netcdf.read(path).sizes["window"] if os.path.exists(path) else 0
if n == 0:
    netcdf.write_atomic(window(0), path)
    n = 1
print("ready", flush=True)
while True:
    netcdf.append(window(n), path)
    n += 1
"""


def test_kill_9_during_in_place_appends_leaves_the_old_or_the_new_file(tmp_path):
    import random
    import signal
    import subprocess
    import sys
    import time

    from study import files

    path = tmp_path / "fields.nc"
    script = tmp_path / "child.py"
    script.write_text(_KILL_CHILD)
    rng = random.Random(7)
    seen = []
    for _ in range(6):
        child = subprocess.Popen([sys.executable, str(script), str(path)],
                                 stdout=subprocess.PIPE, text=True)
        assert child.stdout.readline().strip() == "ready"
        time.sleep(rng.uniform(0.05, 0.6))
        child.send_signal(signal.SIGKILL)
        child.wait()
        ds = netcdf.read(path)  # never torn
        n = ds.sizes["window"]
        np.testing.assert_array_equal(ds.window.values, np.arange(n))
        for i in range(8):
            np.testing.assert_array_equal(ds[f"v{i}"].values[:, 0, 0], np.arange(n) + i / 100)
        assert ds.attrs["outcome"] == f"window {n - 1}" or n == 1
        files.remove_stale(tmp_path)  # what a resume does
        assert sorted(p.name for p in tmp_path.iterdir()) == ["child.py", "fields.nc"]
        seen.append(n)
    assert seen == sorted(seen) and seen[-1] > seen[0]  # it went on from the file each time
