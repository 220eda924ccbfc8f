"""Averaged rheology of Sec. VI: strain-rate norms, I(z), mu(I) fit."""

import math

import numpy as np
import pytest
import xarray as xr

from analysis import rheology


def shear_fields(gamma=0.7, extra=None):
    y = np.arange(0.0, 20.01, 0.5)
    z = np.arange(0.0, 10.01, 0.25)
    Y, Z = np.meshgrid(y, z, indexing="ij")
    vx = 2.0 + gamma * Z
    vy = np.zeros_like(Z)
    vz = np.zeros_like(Z)
    if extra is not None:
        vx, vy, vz = extra(Y, Z, vx, vy, vz)
    rho = 6 / math.pi
    P = np.clip(0.55 * rho * (9.0 - z), 0.0, None)
    return xr.Dataset({"velocity_x": (("y", "z"), vx), "velocity_y": (("y", "z"), vy),
                       "velocity_z": (("y", "z"), vz), "pressure": ("z", P)},
                      coords={"y": y, "z": z}, attrs={"grain_density": rho, "W": 20.0, "theta_deg": 20.0})


def test_simple_shear_norm_is_dv_dz_and_deviator_identical():
    n = rheology.strain_rate_norms(shear_fields(0.7))
    # a linear field: centred differences are exact; |a| = sqrt(2 g^2 / 2) = g
    assert np.allclose(n["strain_rate_norm"].values, 0.7, rtol=1e-12)
    assert np.allclose(n["deviator_norm_difference"].values, 0.0, atol=1e-12)


def test_strain_rate_tensor_is_symmetric_with_d_dx_zero():
    g = rheology.strain_rate_tensor(shear_fields(0.7))
    assert np.allclose(g.sel(i="x", j="z"), 0.7) and np.allclose(g.sel(i="z", j="x"), 0.7)
    assert np.allclose(g.sel(i="x", j="x"), 0.0)


def test_compression_makes_the_deviator_smaller():
    # v_z = -c z: tr = -2c, not deviatoric
    def squeeze(Y, Z, vx, vy, vz):
        return vx, vy, -0.1 * Z
    n = rheology.strain_rate_norms(shear_fields(0.7, squeeze))
    # |a|^2 = (2 g^2 + 4 c^2)/2, |dev a|^2 = |a|^2 - tr^2/6
    g, c = 0.7, 0.1
    a2 = (2 * g**2 + 4 * c**2) / 2
    d2 = a2 - (2 * c) ** 2 / 6
    assert np.allclose(n["deviator_norm"].values, math.sqrt(d2), rtol=1e-12)
    assert np.allclose(n["deviator_norm_difference"].values, 1 - math.sqrt(d2 / a2), rtol=1e-10)


def test_inertial_number_of_simple_shear_matches_its_definition():
    f = shear_fields(0.7)
    i_z = rheology.inertial_number_profile(f)
    z = f["z"].values
    ok = z < 9.0
    expected = np.full(z.size, np.nan)
    expected[ok] = 0.7 / np.sqrt(0.55 * (9.0 - z[ok]))  # P / rho_g = 0.55 (9 - z)
    assert np.allclose(i_z.values[ok], expected[ok], rtol=1e-12)
    mean = rheology.mean_inertial_number(f)
    sel = (z > 1.5) & (z < 6.5)
    assert mean == pytest.approx(expected[sel].mean(), rel=1e-12)


def test_effective_friction_formula():
    assert rheology.effective_friction(20.0, 0.36, 8.5, 68.0) == pytest.approx(
        math.tan(math.radians(20.0)) - 0.36 * 7.0 / 68.0)


def test_mu_of_I_fit_recovers_parameters_within_three_reported_sigma():
    rng = np.random.default_rng(7)
    true = dict(mu_s=0.16, mu_2=1.02, I_0=2.06)  # the paper's unidirectional branch
    inertial = np.geomspace(0.1, 10.0, 40)
    sigma = 0.004
    mu = rheology.mu_of_I(inertial, **true) + sigma * rng.standard_normal(inertial.size)
    fit = rheology.fit_mu_of_I(inertial, mu, np.full(inertial.size, sigma))
    for k, v in true.items():
        err = float(fit[f"{k}_error"])
        assert 0 < err < 0.5 * abs(v) + 0.5  # a usable, finite error
        # curve_fit errors are 1-sigma (absolute_sigma): 3 sigma fails ~0.3 % of seeds
        assert abs(float(fit[k]) - v) < 3 * err, (k, float(fit[k]), err)
    # Gaussian noise of the stated sigma: chi^2 per dof ~ 1 (37 dof: within 0.5-1.6 at
    # the 99.8 % level); the same points with errors 10x too small read ~100
    assert 0.5 < float(fit["chi2_per_dof"]) < 1.6
    tight = rheology.fit_mu_of_I(inertial, mu, np.full(inertial.size, sigma / 10))
    assert float(tight["chi2_per_dof"]) == pytest.approx(100 * float(fit["chi2_per_dof"]), rel=0.05)


def test_mu_of_I_fit_with_errors_in_I_reads_chi2_one_where_mu_errors_alone_read_it_as_missed():
    # the campaign's case: mu_eff known to ~1e-4 (set by theta), <I> only to ~2 %, on a
    # curve of slope 0.1-0.3: points scattered along I by their stated error
    rng = np.random.default_rng(11)
    true = dict(mu_s=0.15, mu_2=0.37, I_0=0.16)
    i_true = np.linspace(0.1, 0.5, 60)
    sig_mu, sig_i = np.full(i_true.size, 1e-4), 0.02 * i_true
    mu = rheology.mu_of_I(i_true, **true) + sig_mu * rng.standard_normal(i_true.size)
    inertial = i_true + sig_i * rng.standard_normal(i_true.size)
    mu_only = rheology.fit_mu_of_I(inertial, mu, sig_mu)
    both = rheology.fit_mu_of_I(inertial, mu, sig_mu, inertial_error=sig_i)
    # slope ~0.2 x 2 % of I ~ 1e-3 against 1e-4: chi^2 with mu's errors alone ~ 10^2
    assert float(mu_only["chi2_per_dof"]) > 20
    # 57 dof: chi^2/dof within 0.6-1.5 at the 99.7 % level
    assert 0.6 < float(both["chi2_per_dof"]) < 1.5
    assert both["chi2_per_dof"].attrs["point_errors"] == "mu and I (effective variance)"
    assert mu_only["chi2_per_dof"].attrs["point_errors"] == "mu only"
    for k, v in true.items():
        assert abs(float(both[k]) - v) < 3 * float(both[f"{k}_error"]), (k, float(both[k]))
    # the slope the variance uses: a finite difference of mu_of_I
    h = 1e-6
    fd = (rheology.mu_of_I(0.3 + h, **true) - rheology.mu_of_I(0.3 - h, **true)) / (2 * h)
    assert rheology.dmu_dI(0.3, **true) == pytest.approx(fd, rel=1e-6)


def test_mu_of_I_fit_drops_points_without_an_I_error():
    inertial = [0.1, 0.2, 0.3, 0.4, 0.5]
    mu = rheology.mu_of_I(inertial, 0.15, 0.37, 0.16)
    fit = rheology.fit_mu_of_I(inertial, mu, [1e-3] * 5, inertial_error=[0.002, np.nan, 0.004, 0.006, 0.008])
    assert int(fit["n_points"]) == 4
    with pytest.raises(ValueError, match="needs >= 4 points"):
        rheology.fit_mu_of_I(inertial, mu, [1e-3] * 5, inertial_error=[0.002, np.nan, np.nan, 0.006, 0.008])


def test_mu_of_I_fit_refuses_too_few_points():
    with pytest.raises(ValueError):
        rheology.fit_mu_of_I([0.1, 0.2, 0.3], [0.3, 0.35, 0.4])


@pytest.mark.parametrize("branch", [(0.0046, 0.479, 0.13), (0.16, 1.02, 2.06)])  # the paper's fits
def test_inertial_number_of_mu_inverts_mu_of_I(branch):
    inertial = np.geomspace(0.01, 5.0, 40)
    back = rheology.inertial_number_of_mu(rheology.mu_of_I(inertial, *branch), *branch)
    assert back == pytest.approx(inertial, rel=1e-9)
    mu_s, mu_2, _ = branch
    # no I > 0 gives mu_s or less (static) or mu_2 or more (the limiting friction)
    assert np.all(np.isnan(rheology.inertial_number_of_mu([mu_s - 0.01, mu_s, mu_2, mu_2 + 0.1], *branch)))


def test_offset_from_curve_is_zero_on_it_and_half_the_span_at_I_0():
    """mu(I_0) = (mu_s + mu_2) / 2, so mu_2 lies (mu_2 - mu_s) / 2 above the curve there;
    points on the curve lie 0 from it (the paper's convective fit)."""
    curve = {"mu_s": 0.0046, "mu_2": 0.479, "I_0": 0.13}
    assert rheology.offset_from_curve(0.13, 0.479, curve) == pytest.approx((0.479 - 0.0046) / 2, rel=1e-12)
    inertial = np.array([0.05, 0.2, 0.6])
    on = rheology.mu_of_I(inertial, 0.0046, 0.479, 0.13)
    assert rheology.offset_from_curve(inertial, on - 0.01, curve) == pytest.approx(-0.01, abs=1e-12)
