"""Bagnold fit (Sec. V C, Figs 14 and 19) on exact profiles."""

import numpy as np
import pytest
import xarray as xr

from analysis.bagnold import bagnold_fit, bagnold_velocity, collapse, predicted_A

A, H_P, V_S, Z0 = 0.73, 7.2, 6.4, 1.5


def exact_profile(grid=0.25):
    z = np.arange(0.0, 12.0 + grid / 2, grid)
    v = bagnold_velocity(z, A, H_P - Z0, V_S, Z0)
    v = np.where(z < Z0, V_S * (0.5 + z / (2 * Z0)), v)       # basal layer: not Bagnold
    v = np.where(z > H_P, v - 0.8 * (z - H_P), v)              # ballistic top: not Bagnold
    return xr.DataArray(v, coords={"z": z}, dims="z")


def test_exact_bagnold_profile_returns_A_H_prime_V_s_with_H_prime_free():
    fit = bagnold_fit(exact_profile())
    # an exact profile on the nodes: the least-squares optimum is the input, up to the
    # solver tolerance (xtol = ftol = 1e-15), far below the 1e-6 asked for
    assert float(fit.A) == pytest.approx(A, rel=1e-6)
    assert float(fit.H_prime) == pytest.approx(H_P - Z0, rel=1e-6)
    assert float(fit.V_s_fit) == pytest.approx(V_S, rel=1e-6)
    assert float(fit.max_relative_error) < 1e-6


def test_exact_bagnold_profile_with_H_prime_fixed_from_H_p():
    fit = bagnold_fit(exact_profile(), H_p=H_P)
    assert float(fit.A) == pytest.approx(A, rel=1e-6)
    assert float(fit.H_prime) == pytest.approx(H_P - Z0, rel=1e-12)
    assert float(fit.V_s_fit) == pytest.approx(V_S, rel=1e-6)
    # the measured sliding velocity is v_x(z0), which the exact profile makes V_s
    assert float(fit.V_s_measured) == pytest.approx(V_S, rel=1e-12)


def test_fit_quality_detects_a_non_bagnold_profile():
    prof = exact_profile()
    bent = prof + 0.3 * np.sin(prof["z"])  # a non-Bagnold distortion of ~5 %
    fit = bagnold_fit(bent, H_p=H_P)
    assert float(fit.max_relative_error) > 1e-3


def test_collapse_lies_on_the_theory_curve():
    prof = exact_profile()
    fit = bagnold_fit(prof, H_p=H_P)
    zeta, v = collapse(prof, fit)
    assert np.allclose(v, 1 - (1 - zeta) ** 1.5, atol=1e-6)


def test_predicted_A_from_constant_inertial_number():
    # A = (2/3) I sqrt(nu cos theta): theta = 0, nu = 1, I = 1.5 gives 1
    assert predicted_A(1.5, 1.0, 0.0) == pytest.approx(1.0)
