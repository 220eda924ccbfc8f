"""TimeSeriesSampler and FieldSampler on synthetic snapshots (serial, comm=None, no LAMMPS)."""

import numpy as np
import pytest

from study.engine import netcdf
from study.engine.samplers import (FIELD_DIMS, FieldSampler, TimeSeriesSampler, make_samplers,
                            snapshot_from_arrays)
from study.engine.samplers.fields import RESTORED_WITHOUT_FIELDS
from study.engine.snapshot import SamplingContext

RHO = 6.0 / np.pi


def make_ctx(**kw):
    base = dict(comm=None, L=4.0, W=6.0, theta_deg=25.0, side_walls=True, dt=1e-3,
                every=10, window_steps=100, grid=0.25, z_max=8.0, n_grains=0,
                total_mass=0.0, grain_density=RHO, attrs={"seed": 1, "base": "flat"})
    base.update(kw)
    return SamplingContext(**base)


def sc_column(L, W, H, r=0.5):
    """Simple-cubic packing of L x W x H grains of diameter 2r = 1 (mass 1 for r = 0.5)."""
    g = np.arange(0.5, 100, 1.0)
    X, Y, Z = np.meshgrid(g[:int(L)], g[:int(W)], g[:int(H)], indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel(), Z.ravel()]), np.full(X.size, r)


def test_static_column_pressure_is_hydrostatic():
    # Simple-cubic column, H = 5 layers of unit grains (m = 1): rho_g nu = (6/pi)(pi/6) = 1,
    # so P(z) = cos(theta) (H - z) on every plane z = j or j + 1/2 (the cap volumes above
    # such planes add up to whole or half layers; in between P is not linear in z).
    L, W, H = 4, 6, 5
    ctx = make_ctx(L=float(L), W=float(W), side_walls=False)
    x, r = sc_column(L, W, H)
    fs = FieldSampler().prepare(ctx)
    for step in range(10, 101, 10):
        fs.sample(snapshot_from_arrays(step=step, time=step * ctx.dt, x=x,
                                       v=np.zeros_like(x), radius=r))
    ds = fs.to_dataset()
    P = ds.pressure.isel(window=0)
    z = ds.z.values
    on = np.isclose(z * 2, np.round(z * 2)) & (z <= H)
    cos = np.cos(np.radians(25.0))
    # 1e-12: exact cap volumes, float summation only.
    np.testing.assert_allclose(P.values[on], cos * (H - z[on]), rtol=1e-12, atol=1e-12)
    assert float(ds.weight[0]) == pytest.approx(L * W * H, rel=1e-12)
    assert np.isnan(float(ds.wall_friction[0]))    # no side walls


def test_wall_friction_lowers_the_pressure_by_the_walls_share():
    # The same column between side walls; the grains touching a wall are held up by it
    # (wall on grain Fz = +f) and pushed inward (|Fy| = 2 f). The slab balance gives
    # P(z) L W = cos(theta) M(z) - f * (number of wall contacts above z).
    L, W, H, f = 4, 6, 5, 0.05
    ctx = make_ctx(L=float(L), W=float(W), side_walls=True)
    x, r = sc_column(L, W, H)
    n = len(x)
    wc = np.zeros((n, 8))
    left, right = np.isclose(x[:, 1], 0.5), np.isclose(x[:, 1], W - 0.5)
    for sel, y_wall, fy in ((left, 0.0, 2 * f), (right, float(W), -2 * f)):
        wc[sel, 0] = 1
        wc[sel, 1:4] = [0.0, fy, f]
        wc[sel, 4] = x[sel, 0]
        wc[sel, 5] = y_wall
        wc[sel, 6] = x[sel, 2]
        wc[sel, 7] = 0.5
    fs = FieldSampler().prepare(ctx)
    for step in range(10, 101, 10):
        fs.sample(snapshot_from_arrays(step=step, time=step * ctx.dt, x=x,
                                       v=np.zeros_like(x), radius=r, wall_contact=wc))
    ds = fs.to_dataset().isel(window=0)
    z = ds.z.values
    cos = np.cos(np.radians(25.0))
    layers_above = np.clip(H - np.floor(z + 0.5), 0, H)  # contacts at z = j + 1/2 > z
    n_contacts_above = 2 * L * layers_above
    on = np.isclose(z, np.round(z)) & (z <= H)
    expected = (cos * L * W * (H - z) - f * n_contacts_above) / (L * W)
    np.testing.assert_allclose(ds.pressure.values[on], expected[on], rtol=1e-12, atol=1e-12)
    total = 2 * L * H
    assert float(ds.wall_normal_force) == pytest.approx(total * 2 * f, rel=1e-12)
    assert float(ds.wall_shear_force_z) == pytest.approx(-total * f, rel=1e-12)
    assert float(ds.wall_friction) == pytest.approx(0.5, rel=1e-12)
    # The stress profiles integrate back to the totals over both walls (area 2 L dz each).
    dz = float(ds.z[1] - ds.z[0])
    assert float(ds.wall_normal_stress.sum()) * 2 * L * dz == pytest.approx(total * 2 * f)
    assert float(ds.wall_shear_stress_z.sum()) * 2 * L * dz == pytest.approx(-total * f)
    assert np.all(ds.wall_shear_stress.values >= 0)


def test_base_stress_integrates_to_base_force():
    rng = np.random.default_rng(2)
    ctx = make_ctx(L=10.0, W=8.0)
    n = 200
    r = rng.uniform(0.45, 0.55, n)
    x = np.column_stack([rng.uniform(0, 10, n), rng.uniform(r, 8 - r), r])
    bc = np.zeros((n, 8))
    bc[:, 0] = 1
    bc[:, 1:4] = np.column_stack([-rng.uniform(0, 0.3, n), rng.normal(0, 0.1, n),
                                  rng.uniform(0.5, 1.5, n)])
    bc[:, 4:6] = x[:, :2]
    bc[:, 7] = r
    fs = FieldSampler().prepare(ctx)
    for step in range(10, 101, 10):
        fs.sample(snapshot_from_arrays(step=step, time=step * ctx.dt, x=x,
                                       v=np.zeros_like(x), radius=r, base_contact=bc))
    ds = fs.to_dataset().isel(window=0)
    dy = float(ds.y[1] - ds.y[0])
    # 1e-12: the same forces summed in a different order.
    assert float(ds.base_normal_stress.sum()) * ctx.L * dy == pytest.approx(
        bc[:, 3].sum(), rel=1e-12)
    assert float(ds.base_shear_stress_x.sum()) * ctx.L * dy == pytest.approx(
        -bc[:, 1].sum(), rel=1e-12)
    assert float(ds.base_normal_force) == pytest.approx(bc[:, 3].sum(), rel=1e-12)
    assert float(ds.base_shear_force_x) > 0     # grains drag the base downslope


def test_rigid_translation_through_sampler_gives_exact_velocity_zero_temperature():
    rng = np.random.default_rng(4)
    ctx = make_ctx(L=10.0, W=8.0)
    n = 400
    r = rng.uniform(0.45, 0.55, n)
    V = np.array([2.0, 0.3, -0.1])
    fs = FieldSampler().prepare(ctx)
    x = np.column_stack([rng.uniform(0, 10, n), rng.uniform(r, 8 - r), rng.uniform(r, 6, n)])
    for step in range(10, 101, 10):
        # The assembly moves between samples: the time average mixes configurations.
        xs = x + 1e-3 * step * np.array([1.0, 0.0, 0.0]) + rng.normal(0, 0.02, (n, 3)) * [0, 1, 1]
        xs[:, 1] = np.clip(xs[:, 1], r, 8 - r)
        fs.sample(snapshot_from_arrays(step=step, time=step * ctx.dt, x=xs,
                                       v=np.tile(V, (n, 1)), radius=r))
    ds = fs.to_dataset().isel(window=0)
    covered = ds.packing_fraction.values > 0
    for comp, val in zip("xyz", V):
        # 1e-12: ratio of sums with identical factors.
        np.testing.assert_allclose(ds[f"velocity_{comp}"].values[covered], val, rtol=1e-12)
    assert np.abs(ds.granular_temperature.values[covered]).max() <= 1e-12 * V @ V
    assert np.isnan(ds.velocity_x.values[~covered]).all()
    prof = ds.velocity_x_profile.values
    np.testing.assert_allclose(prof[np.isfinite(prof)], V[0], rtol=1e-12)
    assert np.nanmax(np.abs(ds.granular_temperature_profile.values)) <= 1e-12 * V @ V


def test_profiles_are_y_means_smoothed_over_half_a_diameter():
    ctx = make_ctx(L=4.0, W=6.0, side_walls=False)
    x, r = sc_column(4, 6, 3)
    fs = FieldSampler().prepare(ctx)
    fs.sample(snapshot_from_arrays(step=100, time=0.1, x=x, v=np.zeros_like(x), radius=r))
    ds = fs.to_dataset().isel(window=0)
    nu = ds.packing_fraction.transpose("y", "z").values
    raw = nu[:-1].mean(axis=0)     # periodic: the distinct nodes, equally weighted
    z = ds.z.values
    k = 8                          # z = 2: window z in [1.5, 2.5], 5 nodes
    assert ds.packing_fraction_profile.values[k] == pytest.approx(
        raw[np.abs(z - z[k]) <= 0.5 + 1e-9].mean(), rel=1e-12)
    # At the base the window is truncated: nodes z = 0 .. 0.5.
    assert ds.packing_fraction_profile.values[0] == pytest.approx(raw[:3].mean(), rel=1e-12)


def test_windows_are_emitted_only_when_complete():
    ctx = make_ctx(start_step=500, every=100, window_steps=1000)
    x, r = sc_column(4, 6, 2)
    fs = FieldSampler().prepare(ctx)
    steps = list(range(500, 3001, 100))          # 3000 is mid-window 2
    for s in steps:
        fs.sample(snapshot_from_arrays(step=s, time=(s - 500) * ctx.dt, x=x,
                                       v=np.zeros_like(x), radius=r))
    ds = fs.to_dataset()
    assert list(ds.window.values) == [0, 1]
    assert list(ds.n_samples.values) == [10, 10]   # the sample at start_step is in none
    np.testing.assert_allclose(ds.window_start.values, [0.0, 1.0])
    np.testing.assert_allclose(ds.window_end.values, [1.0, 2.0])
    # An interval that does not divide the window: window 0 closes at its next sample.
    ctx2 = make_ctx(every=300, window_steps=1000)
    fs2 = FieldSampler().prepare(ctx2)
    for s in (300, 600, 900):
        fs2.sample(snapshot_from_arrays(step=s, time=s * ctx.dt, x=x, v=np.zeros_like(x),
                                        radius=r))
    assert fs2.n_windows == 0
    fs2.sample(snapshot_from_arrays(step=1200, time=1.2, x=x, v=np.zeros_like(x), radius=r))
    assert fs2.n_windows == 1 and int(fs2.to_dataset().n_samples[0]) == 3


def test_fields_dataset_matches_schema():
    ctx = make_ctx()
    x, r = sc_column(4, 6, 2)
    ts, fs = make_samplers(ctx)
    for s in range(0, 101, 10):
        snap = snapshot_from_arrays(step=s, time=s * ctx.dt, x=x, v=np.zeros_like(x),
                                    radius=r, base_contact=np.zeros((len(x), 8)),
                                    wall_contact=np.zeros((len(x), 8)))
        ts.sample(snap)
        fs.sample(snap)
    for ds, table in ((fs.to_dataset(), netcdf.FIELDS_VARIABLES),
                      (ts.to_dataset(), netcdf.TIMESERIES_VARIABLES)):
        assert set(ds.data_vars) == set(table)
        for name, var in ds.variables.items():
            assert var.attrs["units"] == "1" and var.attrs["long_name"]
            assert "reduced_units" in var.attrs
        # CF: y, z are the Y, Z axes; the reduced times and the window index are no CF
        # time coordinate (that needs "<unit> since <date>"), but the record axis is
        # still marked for generic tools.
        for name in ds.coords:
            expected = {"y": "Y", "z": "Z"}.get(name)
            assert ds[name].attrs.get("axis") == expected, name
        record = "window" if "window" in ds.dims else "t"
        assert ds[record].attrs["cartesian_axis"] == "T"
        for key in ("Conventions", "title", "source", "history", "references", "seed",
                    "theta_deg", "L", "W", "grain_density", "n_grains", "side_walls",
                    "dt", "base"):
            assert key in ds.attrs, key
    fds = fs.to_dataset()
    assert fds.attrs["outcome"] == "running"
    for name, dims in FIELD_DIMS.items():
        assert fds[name].dims == ("window",) + dims
    with pytest.raises(ValueError):
        fs.outcome = "exploded"


def test_time_series_energies_velocity_and_unwrapped_distance():
    L = 4.0
    ctx = make_ctx(L=L, side_walls=False)
    x0 = np.array([[3.9, 1.0, 0.5], [1.0, 3.0, 0.5]])
    r = np.array([0.5, 0.5])
    omega = np.array([[0.0, 2.0, 0.0], [0.0, 0.0, 0.0]])
    ts = TimeSeriesSampler().prepare(ctx)
    u = 1.5
    for k in range(5):
        t = k * 1.0
        unwrapped = x0 + [u * t, 0, 0]
        image = np.floor(unwrapped[:, 0] / L).astype(int)
        x = unwrapped.copy()
        x[:, 0] -= image * L
        ts.sample(snapshot_from_arrays(step=k * 1000, time=t, x=x, v=[[u, 0, 0]] * 2,
                                       radius=r, omega=omega,
                                       image=np.column_stack([image, 0 * image, 0 * image])))
    ds = ts.to_dataset()
    # Unit grains, m = 1: KE = u^2/2, rotational = (1/2)(2/5)(1/4)(4)/2 grains = 0.1.
    np.testing.assert_allclose(ds.kinetic_energy, u * u / 2, rtol=1e-12)
    np.testing.assert_allclose(ds.rotational_energy, 0.1, rtol=1e-12)
    np.testing.assert_allclose(ds.velocity_x, u, rtol=1e-12)
    np.testing.assert_allclose(ds.distance, u * ds["t"].values, rtol=0, atol=1e-12)
    assert list(ds.step.values) == [0, 1000, 2000, 3000, 4000]
    np.testing.assert_allclose(ds.max_overlap, 0.0)
    times, ke = ts.kinetic_energy_series()
    assert len(times) == 5 and ke[0] == pytest.approx(u * u / 2)


def test_distance_survives_wrapped_image_flags():
    """LAMMPS's 10-bit image flags wrap from +511 to -512 box lengths (here after 10,220 D
    in the paper's 20 D box); `distance` integrates the mean velocity instead, so a wrap
    of every grain's flag between two samples changes nothing (it used to fall back by
    1024 L). Constant acceleration a: the trapezoids are exact, distance = a t^2 / 2."""
    L, a = 20.0, 0.3
    ctx = make_ctx(L=L, side_walls=False)
    ts = TimeSeriesSampler().prepare(ctx)
    for k in range(6):
        t = 2.0 * k
        image = np.full((2, 3), 511 if k < 3 else -512)
        image[:, 1:] = 0
        ts.sample(snapshot_from_arrays(step=k * 100, time=t, x=[[1.0, 1.0, 0.5], [5.0, 2.0, 0.5]],
                                       v=[[a * t, 0, 0]] * 2, radius=[0.5, 0.5], image=image))
    ds = ts.to_dataset()
    np.testing.assert_allclose(ds.distance, 0.5 * a * ds["t"].values ** 2, rtol=0, atol=1e-12)


def test_calls_before_prepare_raise():
    with pytest.raises(RuntimeError, match="prepare"):
        FieldSampler().to_dataset()
    with pytest.raises(RuntimeError, match="prepare"):
        TimeSeriesSampler().sample(None)


def test_windows_without_fields_rebuild_the_closed_windows_scalars(tmp_path):
    """`chute restore` of a point committed as its compact state only (no fields.nc)
    rebuilds the windows on disk from the samplers' state and the time-series rows:
    bounds and n_samples exact through a rebase (windows 0-1 of 100 steps, window 1
    cut at the rebase step 150, then windows of 40 from there), kinetic_energy and weight
    to rounding, every field NaN, the windows named in `restored_without_fields`."""
    x, r = sc_column(4, 6, 3)
    m = RHO * 4.0 / 3.0 * np.pi * r ** 3
    ctx = make_ctx(side_walls=False, n_grains=len(x), total_mass=float(m.sum()))
    fs, ts = FieldSampler().prepare(ctx), TimeSeriesSampler(overlaps=False).prepare(ctx)
    rng = np.random.default_rng(3)
    for step in range(10, 251, 10):
        snap = snapshot_from_arrays(step=step, time=step * ctx.dt, x=x,
                                    v=rng.normal(size=x.shape) * (1 + step / 100), radius=r)
        fs.sample(snap)
        ts.sample(snap)
        if step == 150:
            fs.rebase(150, window_steps=40)
    fs.flush(tmp_path)  # windows 0-3 on disk (4 in progress), as at a checkpoint
    state, rows = fs.state_dict(), ts.state_dict()
    again = FieldSampler().prepare(ctx).load_state_dict(state)
    ds = again.windows_without_fields(rows["ts_step"], rows["ts_kinetic_energy"])
    on_disk = netcdf.read(tmp_path / "fields.nc")
    assert ds.attrs[RESTORED_WITHOUT_FIELDS] == "0-3"
    np.testing.assert_array_equal(ds.window.values, [0, 1, 2, 3])
    np.testing.assert_array_equal(on_disk.window_end.values * 1000, [100, 150, 190, 230])
    for key in ("window", "window_start", "window_end", "n_samples"):
        np.testing.assert_array_equal(ds[key].values, on_disk[key].values, err_msg=key)
    for key in ("kinetic_energy", "weight"):
        np.testing.assert_allclose(ds[key].values, on_disk[key].values, rtol=1e-12, err_msg=key)
    for key in ("packing_fraction", "velocity_x_profile", "pressure", "wall_friction"):
        assert ds[key].isnull().all(), key
    # the samplers' state carries the attribute to the resumed run's writes
    resumed = FieldSampler().prepare(ctx).load_state_dict(again.state_dict())
    assert resumed.to_dataset().attrs[RESTORED_WITHOUT_FIELDS] == "0-3"
    assert RESTORED_WITHOUT_FIELDS not in fs.to_dataset().attrs  # not on a run's own file
