"""Profiles of Sec. V on synthetic fields with known answers (analysis.synthetic)."""

import math

import numpy as np
import pytest
import xarray as xr

from analysis import profiles
from analysis._common import cell_mean, one_window, smooth
from analysis.synthetic import SyntheticFlow, make_fields


@pytest.fixture(scope="module")
def uni():
    return one_window(make_fields(SyntheticFlow.unidirectional(17.0, H_p=7.3, nu_bar=0.55, n_windows=1)))


def test_hydrostatic_fit_recovers_H_p_and_nu_bar_exactly(uni):
    fit = profiles.hydrostatic_fit(uni)
    # the synthetic pressure is exactly linear over the automatic range: only
    # floating-point round-off (~1e-15 relative) separates the fit from the input
    assert float(fit.H_p) == pytest.approx(7.3, rel=1e-10)
    assert float(fit.nu_bar) == pytest.approx(0.55, rel=1e-10)
    assert float(fit.H_p_fit_error) < 1e-9
    for v in fit.data_vars.values():
        assert v.attrs["units"] == "1" and "reduced_units" in v.attrs and "long_name" in v.attrs


def test_hydrostatic_auto_range_excludes_basal_layer_and_dilute_top(uni):
    fit = profiles.hydrostatic_fit(uni)
    assert float(fit.fit_z_lo) == pytest.approx(1.5)
    # the synthetic profile stops being linear at H_p - 1 D
    assert float(fit.fit_z_hi) <= 7.3 - 1.0


def test_hydrostatic_fit_over_explicit_range(uni):
    fit = profiles.hydrostatic_fit(uni, z_range=(2.0, 5.0))
    assert float(fit.H_p) == pytest.approx(7.3, rel=1e-10)


def test_velocity_height_finds_an_off_grid_maximum():
    z = np.arange(0, 12.01, 0.25)
    y = np.arange(0, 68.01, 0.5)
    vx = 10.0 - (z - 5.1) ** 2  # maximum at 5.1 D, between nodes
    ds = xr.Dataset({"velocity_x": (("y", "z"), np.tile(vx, (y.size, 1))),
                     "packing_fraction": (("y", "z"), np.full((y.size, z.size), 0.5))},
                    coords={"y": y, "z": z}, attrs={"W": 68.0})
    # a parabola through three nodes of a parabola is exact up to round-off
    assert profiles.velocity_height(ds) == pytest.approx(5.1, abs=1e-9)


def test_wall_shear_layer_width_follows_its_definition():
    ell, V, grid, half = 3.0, 5.0, 0.25, 2.5
    y = np.arange(0, 68.0 + grid / 2, grid)
    z = np.arange(0, 4.01, 0.25)
    d = np.minimum(y, 68.0 - y)
    vx = V * (1 - np.exp(-d / ell))
    ds = xr.Dataset({"velocity_x": (("y", "z"), np.tile(vx[:, None], (1, z.size))),
                     "packing_fraction": (("y", "z"), np.full((y.size, z.size), 0.5))},
                    coords={"y": y, "z": z}, attrs={"W": 68.0})
    res = profiles.wall_shear_layer(ds, level=0.95, half_width=half)
    # away from the wall, the discrete +-2.5 D boxcar (trapezoidal: end nodes half
    # weight, see _common.smooth) maps exp(-d/ell) to k exp(-d/ell)
    offs = np.arange(-10, 11) * grid
    w = np.ones(offs.size)
    w[[0, -1]] = 0.5
    k = np.sum(w * np.exp(-offs / ell)) / np.sum(w)
    prof = V * (1 - k * np.exp(-d / ell))
    vc = prof[np.abs(y - 34.0) <= 68.0 / 6 + 1e-9].mean()
    expected = ell * math.log(k * V / (V - 0.95 * vc))
    # linear interpolation of an exponential between 0.25 D nodes: error <= dy^2/(8 ell) ~ 3e-3 D
    assert float(res.wall_shear_layer_width) == pytest.approx(expected, abs=0.01)
    assert float(res.wall_shear_layer_fraction) == pytest.approx(expected / 68.0, abs=0.01 / 68)


def test_wall_friction_local_and_global_recover_prescribed_mu_w(uni):
    mu = profiles.wall_friction_profile(uni)
    # synthetic f_t = mu_w f_n at every height: exact up to round-off
    assert np.nanmax(np.abs(mu.values - 0.31)) < 1e-12
    assert profiles.global_wall_friction(uni) == pytest.approx(0.31, rel=1e-12)


def test_base_pressure_is_normalised_to_the_holdup_and_peaks_in_the_centre(uni):
    pb = profiles.base_pressure_profile(uni)
    # the mean over the width (trapezoidal, as the normalisation) is exact
    assert float(cell_mean(pb, "y")) == pytest.approx(4.0, rel=1e-12)
    assert abs(float(pb["y"][int(np.argmax(pb.values))]) - 34.0) < 1.0


def test_surface_shape_convex_for_unidirectional_concave_for_convective(uni):
    assert profiles.surface_shape(uni)["surface_curvature"].attrs["shape"] == "convex"
    conv = one_window(make_fields(SyntheticFlow.convective(n_windows=1)))
    assert profiles.surface_shape(conv)["surface_curvature"].attrs["shape"] == "concave"


def _dense_and_dilute(curvature, tail_wall, tail_centre):
    """nu(y, z): a dense layer (0.58) whose surface h_d(y) = 8 + curvature (2/3 - u^2)
    (u = (y - W/2)/(W/2)) over a dilute exponential tail 0.05 exp(-(z - h_d)/lambda(y)),
    lambda going from tail_wall at the walls to tail_centre at the centre."""
    y = np.arange(0.25, 68.0, 0.5)
    z = np.arange(0.125, 14.0, 0.25)
    u = (y - 34.0) / 34.0
    h_d = 8.0 + curvature * (2.0 / 3.0 - u ** 2)
    lam = tail_centre + (tail_wall - tail_centre) * u ** 2
    Z, H, L = z[None, :], h_d[:, None], lam[:, None]
    nu = np.where(Z < H, 0.58, 0.05 * np.exp(-(Z - H) / L))
    return xr.Dataset({"packing_fraction": (("y", "z"), nu)}, coords={"y": y, "z": z}, attrs={"W": 68.0})


def test_the_envelope_of_the_outermost_grains_can_be_concave_over_a_convex_dense_surface():
    # dense surface 0.5 D higher in the centre; the dilute top reaches further near the
    # walls (lambda 1.2 D there, 0.4 D in the centre), as the rolls lift it at 22-23 deg
    f = _dense_and_dilute(0.5, tail_wall=1.2, tail_centre=0.4)
    dense = profiles.surface_shape(f)["surface_curvature"]
    env = profiles.surface_shape(f, nu_level=profiles.ENVELOPE_PACKING_FRACTION)["surface_curvature"]
    assert dense.attrs["shape"] == "convex" and env.attrs["shape"] == "concave"
    # the envelope lies where 0.05 exp(-d/lambda) = 0.01: d = lambda ln 5 above h_d
    h = profiles.surface_height(f, nu_level=0.01)
    y = f["y"].values
    u = (y - 34.0) / 34.0
    expected = 8.0 + 0.5 * (2.0 / 3.0 - u ** 2) + (0.4 + 0.8 * u ** 2) * np.log(5.0)
    # the crossing is interpolated linearly between z nodes 0.25 apart: exact to the
    # chord error of the exponential, < 0.25^2 / (8 lambda_min) ~ 0.02 D
    assert np.nanmax(np.abs(h.values - expected)) < 0.025
    # with the same tail everywhere the envelope is the dense surface lifted by a
    # constant: convex by h_d's own centre-minus-wall difference over the same bands
    same = _dense_and_dilute(0.5, tail_wall=0.6, tail_centre=0.6)
    got = profiles.surface_shape(same, nu_level=0.01)["surface_curvature"]
    dist = np.minimum(y, 68.0 - y)
    h_d = 8.0 + 0.5 * (2.0 / 3.0 - u ** 2)
    want = h_d[np.abs(y - 34.0) <= 68.0 / 6].mean() - h_d[(dist >= 2.0) & (dist <= 2.0 + 68.0 / 6)].mean()
    assert got.attrs["shape"] == "convex" and float(got) == pytest.approx(want, abs=0.02)


def test_temperature_profiles_start_at_z0_and_basal_value_is_a_weighted_mean():
    z = np.arange(0, 8.01, 0.25)
    y = np.arange(0, 68.01, 0.5)
    T = np.full((y.size, z.size), 0.3)
    ds = xr.Dataset({"granular_temperature": (("y", "z"), T),
                     "packing_fraction": (("y", "z"), np.full_like(T, 0.5))},
                    coords={"y": y, "z": z}, attrs={"W": 68.0})
    t = profiles.temperature_profile(ds)
    assert float(t["z"].min()) == pytest.approx(1.5)
    assert profiles.basal_temperature(ds) == pytest.approx(0.3, rel=1e-12)
    assert np.allclose(profiles.base_temperature_profile(ds).values, 0.3)


def test_smooth_averages_out_a_period_that_divides_the_window():
    # base stress of rows of basal grains 1 D apart, sampled every 0.25 D: a +-1 D
    # window holds exactly two periods, so the smoothed profile is flat (round-off)
    y = np.arange(0, 16.01, 0.25)
    da = xr.DataArray(5.0 + 4.0 * np.cos(2 * np.pi * y), coords={"y": y}, dims="y")
    s = smooth(da, "y", 1.0)
    assert np.allclose(s.values[4:-4], 5.0, atol=1e-12)


def test_cell_mean_counts_edge_nodes_half():
    y = np.arange(0, 16.01, 0.25)
    da = xr.DataArray(np.where((y == 0) | (y == 16), 0.0, 1.0), coords={"y": y}, dims="y")
    # exact mean of the piecewise-linear field: 1 - (0.125 + 0.125)/16 with half cells at the edges
    assert float(cell_mean(da, "y")) == pytest.approx(1.0 - 0.25 / 16.0, rel=1e-12)


def test_smooth_is_a_truncated_boxcar():
    y = np.arange(0, 10.01, 0.5)
    da = xr.DataArray(y.copy(), coords={"y": y}, dims="y")
    s = smooth(da, "y", 1.0)
    # a linear function is unchanged by a symmetric boxcar away from the edges
    assert np.allclose(s.values[2:-2], y[2:-2])
    assert s.values[0] == pytest.approx(np.mean([0.0, 0.5, 1.0]))  # truncated at the edge


def test_mass_holdup_of_synthetic_flow_is_close_to_input(uni):
    # nu_bar (H_p - z) area with a tanh surface: ~ nu_bar H_p within a few percent
    assert profiles.mass_holdup(uni) == pytest.approx(0.55 * 7.3, rel=0.05)
