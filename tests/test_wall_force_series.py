"""mu_w's own statistical inefficiency: the per-sample wall forces of timeseries.nc and
the errors they set (study/engine/samplers/timeseries.py, analysis.stats.
wall_friction_inefficiency and estimate_inefficiencies, study.workflow.target_errors).

- The time series' per-sample wall forces are the sums whose window means fields.nc
  stores: a window's wall forces and mu_w equal the mean of its samples' to 1e-12.
- A state or file from before the columns existed loads with NaN in their rows, and
  without side walls they are NaN.
- On a synthetic run whose kinetic energy is correlated over 6 windows while mu_w is
  white noise, the report's error of mu_w uses mu_w's own g (within 25 % of the true
  error, where the kinetic energy's floor gives ~2.4x), the other estimates keep the
  kinetic energy's; a run without the columns keeps the kinetic energy's for all
  (every committed run: the report does not change).

No LAMMPS; ~5 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

from analysis import stats
from study.engine import netcdf
from study.engine.samplers import FieldSampler, TimeSeriesSampler, snapshot_from_arrays
from study.engine.snapshot import SamplingContext

RHO = 6.0 / np.pi
L, W = 4.0, 6.0


def make_ctx(**kw):
    base = dict(comm=None, L=L, W=W, theta_deg=25.0, side_walls=True, dt=1e-3, every=10,
                window_steps=100, grid=0.25, z_max=8.0, n_grains=0, total_mass=0.0,
                grain_density=RHO, attrs={"seed": 1, "base": "flat"})
    base.update(kw)
    return SamplingContext(**base)


def column():
    g = np.arange(0.5, 100, 1.0)
    X, Y, Z = np.meshgrid(g[:4], g[:6], g[:3], indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel(), Z.ravel()]), np.full(X.size, 0.5)


def wall_contacts(x, rng):
    """Random forces on the grains touching either wall (rows [flag, F, c, r], F the force
    of the wall ON the grain: pushes inward, holds up or drags)."""
    wc = np.zeros((len(x), 8))
    for sel, y_wall, sign in ((np.isclose(x[:, 1], 0.5), 0.0, 1.0),
                              (np.isclose(x[:, 1], W - 0.5), W, -1.0)):
        n = int(sel.sum())
        wc[sel, 0] = 1
        wc[sel, 1] = rng.normal(-0.1, 0.05, n)
        wc[sel, 2] = sign * rng.uniform(0.1, 0.5, n)
        wc[sel, 3] = rng.normal(0.05, 0.05, n)
        wc[sel, 4], wc[sel, 5], wc[sel, 6], wc[sel, 7] = x[sel, 0], y_wall, x[sel, 2], 0.5
    return wc


def test_per_sample_wall_forces_average_to_the_windows_wall_forces():
    ctx = make_ctx()
    x, r = column()
    rng = np.random.default_rng(3)
    ts, fs = TimeSeriesSampler().prepare(ctx), FieldSampler().prepare(ctx)
    for step in range(10, 301, 10):
        snap = snapshot_from_arrays(step=step, time=step * ctx.dt, x=x, v=np.zeros_like(x), radius=r,
                                    wall_contact=wall_contacts(x, rng))
        ts.sample(snap)
        fs.sample(snap)
    t, f = ts.to_dataset(), fs.to_dataset()
    assert f.sizes["window"] == 3
    steps = t["step"].values
    for w in range(3):
        # window w holds the samples of steps (100 w, 100 (w + 1)]
        sel = (steps > 100 * w) & (steps <= 100 * (w + 1))
        assert sel.sum() == 10
        means = {c: float(t[c].values[sel].mean()) for c in netcdf.TIMESERIES_ADDED}
        for c in netcdf.TIMESERIES_ADDED:
            assert float(f[c][w]) == pytest.approx(means[c], rel=1e-12), c
        assert float(f["wall_friction"][w]) == pytest.approx(
            math.hypot(means["wall_shear_force_x"], means["wall_shear_force_z"]) / means["wall_normal_force"],
            rel=1e-12)
    assert (t["wall_normal_force"].values > 0).all()  # compressive: the grains push the walls out
    tt, fn, fx, fz = ts.wall_force_series()
    assert tt.size == 30 and np.isfinite(fn).all() and (fn > 0).all()
    np.testing.assert_array_equal(fx, t["wall_shear_force_x"].values)


def test_no_side_walls_gives_nan_and_an_old_state_loads_with_nan_rows():
    x, r = column()
    ts = TimeSeriesSampler().prepare(make_ctx(side_walls=False))
    for step in (10, 20):
        ts.sample(snapshot_from_arrays(step=step, time=step * 1e-3, x=x, v=np.zeros_like(x), radius=r))
    for c in netcdf.TIMESERIES_ADDED:
        assert np.isnan(ts.to_dataset()[c].values).all()
    # a state from before the columns: drop them, load, sample on
    ctx = make_ctx()
    a = TimeSeriesSampler().prepare(ctx)
    rng = np.random.default_rng(1)
    for step in (10, 20, 30):
        a.sample(snapshot_from_arrays(step=step, time=step * 1e-3, x=x, v=np.zeros_like(x), radius=r,
                                      wall_contact=wall_contacts(x, rng)))
    old = {k: v for k, v in a.state_dict().items() if k[3:] not in netcdf.TIMESERIES_ADDED}
    b = TimeSeriesSampler().prepare(ctx).load_state_dict(old)
    b.sample(snapshot_from_arrays(step=40, time=0.04, x=x, v=np.zeros_like(x), radius=r,
                                  wall_contact=wall_contacts(x, rng)))
    ds = b.to_dataset()
    assert np.isnan(ds["wall_normal_force"].values[:3]).all() and ds["wall_normal_force"].values[3] > 0
    # and an old file (chute restore of an export without the samplers' state)
    c = TimeSeriesSampler().prepare(ctx).load_rows(a.to_dataset().drop_vars(list(netcdf.TIMESERIES_ADDED)),
                                                   through_step=30)
    assert len(c.to_dataset()["t"]) == 3 and np.isnan(c.to_dataset()["wall_shear_force_x"].values).all()


def synthetic_run(n_windows=60, length=25.0, spacing=0.5, tau_ke=150.0, seed=11, with_forces=True):
    """(fields, timeseries) of a steady run: KE an AR(1) process of correlation time tau_ke
    (~6 windows), mu_w white noise per sample (wall forces with independent noise)."""
    rng = np.random.default_rng(seed)
    n = int(n_windows * length / spacing)
    t = spacing * (np.arange(n) + 1)
    a = math.exp(-spacing / tau_ke)
    ke = np.empty(n)
    ke[0] = 0.0
    for i in range(1, n):
        ke[i] = a * ke[i - 1] + math.sqrt(1 - a * a) * rng.normal()
    ke = 50.0 + 2.0 * ke
    fn = 100.0 + rng.normal(0, 10.0, n)
    fx = 0.35 * fn + rng.normal(0, 5.0, n)
    fz = 0.10 * fn + rng.normal(0, 2.0, n)
    data = {"kinetic_energy": ("t", ke)}
    if with_forces:
        data.update(wall_normal_force=("t", fn), wall_shear_force_x=("t", fx), wall_shear_force_z=("t", fz))
    ts = xr.Dataset(data, coords={"t": t})
    per = int(length / spacing)
    win = np.arange(n) // per
    mean = lambda y: np.array([y[win == w].mean() for w in range(n_windows)])  # noqa: E731
    mfn, mfx, mfz = mean(fn), mean(fx), mean(fz)
    fields = xr.Dataset(
        {"wall_friction": ("window", np.hypot(mfx, mfz) / mfn), "kinetic_energy": ("window", mean(ke))},
        coords={"window": np.arange(n_windows), "window_start": ("window", length * np.arange(n_windows)),
                "window_end": ("window", length * (np.arange(n_windows) + 1))},
        attrs={"steady_since": 0.0})
    return fields, ts


def test_mu_w_error_uses_its_own_correlation_where_the_series_has_the_forces():
    fields, ts = synthetic_run()
    g_ke = stats.window_inefficiency(fields, ts)
    g_mu = stats.wall_friction_inefficiency(fields, ts)
    assert g_ke > 4.0          # 2 tau / window = 12 windows, estimated on 10 tau
    assert g_mu == pytest.approx(1.0, abs=0.3)
    per = lambda ds: {"wall_friction": float(ds["wall_friction"]), "kinetic_energy": float(ds["kinetic_energy"])}  # noqa: E731,E501
    est = stats.window_estimates(per, fields, min_g=stats.estimate_inefficiencies(fields, ts))
    mu = fields["wall_friction"].values
    naive = mu.std(ddof=1) / math.sqrt(mu.size)
    # the true error of mu_w's mean: white windows, so the naive block error (60 windows)
    assert est["wall_friction"].error == pytest.approx(naive * math.sqrt(max(1.0, g_mu)), rel=1e-12)
    assert est["wall_friction"].error < 1.25 * naive
    assert est["kinetic_energy"].error == pytest.approx(
        fields["kinetic_energy"].values.std(ddof=1) * math.sqrt(g_ke / mu.size), rel=1e-12)
    # the floor it replaces would overstate mu_w's error by sqrt(g_ke) > 2
    assert math.sqrt(g_ke) > 2.0
    # without the columns (every committed run): the kinetic energy's for every estimate
    fields0, ts0 = synthetic_run(with_forces=False)
    assert stats.wall_friction_inefficiency(fields0, ts0) is None
    assert stats.estimate_inefficiencies(fields0, ts0) == {"*": stats.window_inefficiency(fields0, ts0)}
    est0 = stats.window_estimates(per, fields0, min_g=stats.estimate_inefficiencies(fields0, ts0))
    assert est0["wall_friction"].error == pytest.approx(naive * math.sqrt(g_ke), rel=0.05)


class _Series:
    """A sampler stand-in: the kinetic energy and mu_w per sample of `synthetic_run`."""

    def __init__(self, ts):
        self.t = ts["t"].values
        self.ke = ts["kinetic_energy"].values
        self.forces = tuple(ts[c].values for c in netcdf.TIMESERIES_ADDED)

    def kinetic_energy_series(self):
        return self.t, self.ke

    def wall_force_series(self):
        return (self.t, *self.forces)


def _sim(tmp_path, fields, ts, with_walls=True):
    from types import SimpleNamespace

    from study.scene import TargetError

    d = tmp_path / ("a" if with_walls else "b")
    d.mkdir()
    fields.to_netcdf(d / "fields.nc")
    smp = _Series(ts)
    if not with_walls:
        smp = SimpleNamespace(kinetic_energy_series=smp.kinetic_energy_series)
    run = SimpleNamespace(target_error=TargetError(mu_w=0.003, kinetic_energy=0, V_s=0, H_p=0),
                          steady_span=200.0)
    scene = SimpleNamespace(dt=0.05, sampling=SimpleNamespace(every=10), run=run)
    return SimpleNamespace(samplers=[smp], scene=scene, steady_at=0.0, steady_window_steps=500,
                           out_dir=d)


def test_until_error_floors_mu_w_by_its_own_correlation(tmp_path):
    """The runner's error of mu_w (run.until = "error") takes mu_w's own g from the
    per-sample wall forces (g ~ 1 here), not the kinetic energy's (~12 windows); without
    the wall series (a run resumed from before it existed) the kinetic energy's floor."""
    from analysis.stats import MIN_WALL_SAMPLES
    from study.workflow.target_errors import target_errors, wall_friction_g_windows

    fields, ts = synthetic_run()
    mu = fields["wall_friction"].values
    naive = mu.std(ddof=1) / math.sqrt(mu.size)
    sim = _sim(tmp_path, fields, ts)
    g = wall_friction_g_windows(sim, 0.0, 25.0)
    assert g == pytest.approx(1.0, abs=0.3)
    e = target_errors(sim)["mu_w"]
    assert e["error"] == pytest.approx(naive, rel=0.25)
    sim0 = _sim(tmp_path, fields, ts, with_walls=False)
    assert wall_friction_g_windows(sim0, 0.0, 25.0) is None
    e0 = target_errors(sim0)["mu_w"]
    assert e0["error"] > 2.0 * e["error"]
    # too few samples in the average so far: the floor stays the kinetic energy's
    late = float(ts["t"].values[-MIN_WALL_SAMPLES // 2])
    assert wall_friction_g_windows(sim, late, 25.0) is None


def test_mu_w_floor_is_at_least_its_window_series_own_g():
    """As the runner floors it (`steady.window_mean_error`: the window values' own g is
    a floor too), the analysis takes the larger of the per-sample series' g and the
    window series' g for mu_w."""
    fields, ts = synthetic_run()
    g = stats.estimate_inefficiencies(fields, ts)["wall_friction"]
    w = fields["wall_friction"].values
    assert g == pytest.approx(max(stats.wall_friction_inefficiency(fields, ts),
                                  float(stats.statistical_inefficiency(w))), rel=1e-12)
    # windows made correlated (a slow drift of mu_w the fast series does not see here):
    # the window series' g wins
    slow = fields.copy()
    slow["wall_friction"] = ("window", w + 0.05 * np.sin(np.arange(w.size) / 6.0))
    g_slow = stats.estimate_inefficiencies(slow, ts)["wall_friction"]
    assert g_slow > 3.0 and g_slow == pytest.approx(
        float(stats.statistical_inefficiency(slow["wall_friction"].values)), rel=1e-12)


def test_the_influence_series_gives_the_ratio_of_means_error():
    """The delta method: for n independent samples the standard deviation of mu_w's
    estimator hypot(<F_x>, <F_z>) / <F_n> over many draws is sd(u) / sqrt(n) within 5 %
    (4,000 draws: the sd of an sd is ~1.1 %); the per-sample ratio hypot(F_x, F_z) / F_n
    is biased (its mean above the estimator's by half the estimator's sd here)."""
    rng = np.random.default_rng(5)
    n, draws = 50, 4000
    fn = 100.0 + rng.normal(0, 15.0, (draws, n))
    fx = 0.35 * fn + rng.normal(0, 8.0, (draws, n))
    fz = 5.0 + rng.normal(0, 6.0, (draws, n))
    est = np.hypot(fx.mean(1), fz.mean(1)) / fn.mean(1)
    u = stats.wall_friction_influence(fn.ravel(), fx.ravel(), fz.ravel())
    assert abs(np.nanmean(u)) < 1e-12
    assert est.std(ddof=1) == pytest.approx(np.nanstd(u, ddof=1) / math.sqrt(n), rel=0.05)
    ratio = np.hypot(fx, fz) / fn
    assert ratio.mean() - est.mean() > 3 * est.std(ddof=1) / math.sqrt(draws) * math.sqrt(n)
    assert np.isnan(stats.wall_friction_influence([np.nan], [1.0], [1.0])).all()
