"""Standard errors: block averaging and the integrated autocorrelation time."""

import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from analysis import stats
from analysis.synthetic import SyntheticFlow, make_fields


def ar1(n, phi, rng):
    e = rng.standard_normal(n)
    x = np.empty(n)
    x[0] = e[0]
    a = math.sqrt(1 - phi**2)
    for k in range(1, n):
        x[k] = phi * x[k - 1] + a * e[k]
    return x


def test_block_average_of_white_noise_matches_sigma_over_sqrt_n():
    rng = np.random.default_rng(11)
    sigma, n, nb = 2.0, 200_000, 400
    est = stats.block_average(sigma * rng.standard_normal(n), n_blocks=nb)
    expected = sigma / math.sqrt(n)
    # the SE estimated from nb blocks has relative standard deviation 1/sqrt(2 (nb - 1))
    # = 3.5 %; allow 4 of those
    assert est.error == pytest.approx(expected, rel=4 / math.sqrt(2 * (nb - 1)))
    assert abs(est.value) < 4 * expected


def test_autocorrelation_error_of_white_noise_matches_sigma_over_sqrt_n():
    rng = np.random.default_rng(12)
    sigma, n = 1.5, 100_000
    x = sigma * rng.standard_normal(n)
    assert stats.integrated_autocorrelation_time(x) == pytest.approx(0.5, abs=0.05)
    est = stats.autocorrelation_error(x)
    # tau_int of white noise is estimated to ~ sqrt(2 (2M+1) / n) ~ 1 % (M ~ 3); 5 % allowed
    assert est.error == pytest.approx(sigma / math.sqrt(n), rel=0.05)


def test_integrated_autocorrelation_time_of_ar1():
    rng = np.random.default_rng(13)
    phi = 0.8
    x = ar1(200_000, phi, rng)
    tau = (1 + phi) / (2 * (1 - phi))  # = 4.5 samples
    # Sokal: var(tau_hat)/tau^2 ~ 2 (2M + 1) / n with M ~ 5 tau: ~ 2 %; 4 sigma allowed
    assert stats.integrated_autocorrelation_time(x) == pytest.approx(tau, rel=0.08)


def test_block_and_autocorrelation_errors_agree_on_correlated_data():
    rng = np.random.default_rng(14)
    x = ar1(200_000, 0.8, rng)
    expected = math.sqrt(2 * 4.5 / x.size)  # unit variance, tau_int = 4.5
    b = stats.block_average(x, n_blocks=200)  # blocks of 1000 >> tau: unbiased
    a = stats.autocorrelation_error(x)
    # block SE from 200 blocks: 5 % relative scatter -> 4 sigma = 20 %
    assert b.error == pytest.approx(expected, rel=0.2)
    assert a.error == pytest.approx(expected, rel=0.1)


def test_block_error_curve_plateaus_at_the_correlated_error():
    rng = np.random.default_rng(15)
    x = ar1(2**17, 0.9, rng)
    sizes, errs = stats.block_error_curve(x)
    assert errs[0] < errs[-3]  # naive (block size 1) error underestimates
    tau = 1.9 / 0.2 / 2
    assert errs[-4] == pytest.approx(math.sqrt(2 * tau / x.size), rel=0.25)


def test_window_estimate_uses_windows_as_blocks():
    flow = SyntheticFlow.unidirectional(n_windows=6, noise=0.01)
    f = make_fields(flow)
    per = []
    for i in range(f.sizes["window"]):
        per.append(float(f["pressure"].isel(window=i, z=0)))
    est = stats.window_estimate(lambda d: float(d["pressure"].isel(z=0)), f, windows=range(6))
    # equal n_samples: the pooled value is the mean of the windows, the error the SE of it
    assert est.value == pytest.approx(np.mean(per), rel=1e-12)
    assert est.error == pytest.approx(np.std(per, ddof=1) / math.sqrt(6), rel=1e-12)


def test_time_series_mean_uses_the_second_half():
    t = np.arange(1000.0)
    x = np.where(t < 500, 100.0, 1.0) + 0.01 * np.random.default_rng(3).standard_normal(t.size)
    est = stats.time_series_mean(xr.DataArray(x, coords={"t": t}, dims="t"))
    assert est.value == pytest.approx(1.0, abs=0.01)
    assert np.isfinite(est.error)


def test_steady_windows_follow_the_steady_since_attribute():
    from analysis._common import steady_windows
    f = make_fields(SyntheticFlow.unidirectional(n_windows=5, t_steady=0.0))
    assert steady_windows(f) == [3, 4]  # no attribute: second half (start >= 1250)
    f.attrs["steady_since"] = 600.0
    assert steady_windows(f) == [2, 3, 4]  # windows starting at 1000, 1500, 2000
    f.attrs["steady_since"] = 400.0
    assert steady_windows(f) == [1, 2, 3, 4]


def test_growth_rate_of_a_noisy_linear_ramp_is_slope_over_mean():
    """d ln y/dt of y = a + b t over [t0, t1] is b / (a + b t_mid) (least squares on block
    means, exact for a line); with white noise the estimate is within 3 of its errors."""
    import xarray as xr

    from analysis.summary import growth_rate

    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 100.0, 2001)
    a, b, sd = 20.0, 0.3, 2.0
    y = a + b * t + rng.normal(0.0, sd, t.size)
    ts = xr.DataArray(y, coords={"t": t}, dims="t")
    est = growth_rate(ts, t_from=40.0)
    exact = b / (a + b * 70.0)
    assert est.error > 0
    assert abs(est.value - exact) < 3 * est.error
    assert abs(est.value - exact) / exact < 0.05
    flat = growth_rate(xr.DataArray(a + rng.normal(0.0, sd, t.size), coords={"t": t},
                                    dims="t"))
    assert abs(flat.value) < 3 * flat.error


def test_time_to_steady_is_detection_time_minus_span():
    from analysis.summary import RunData, time_to_steady
    import xarray as xr

    ds = xr.Dataset(attrs={"steady_detected_at": 650.0})
    run = RunData(path=Path("."), fields=ds,
                  scene={"run": {"steady_span": 200.0, "checkpoint_every": 50.0}})
    est = time_to_steady(run)
    assert est.value == 450.0 and est.error == 25.0
    never = RunData(path=Path("."), fields=xr.Dataset(attrs={"steady_detected_at": -1.0}))
    assert time_to_steady(never) is None


def test_time_to_arrest_from_the_attribute():
    from analysis.summary import RunData, time_to_arrest
    import xarray as xr

    run = RunData(path=Path("."), fields=xr.Dataset(attrs={"arrest_detected_at": 35.0}),
                  scene={"run": {"checkpoint_every": 5.0}})
    est = time_to_arrest(run)
    assert est.value == 35.0 and est.error == 2.5
    # with a time series: the first time from which KE stays below 1e-3 per grain
    t = np.arange(0.0, 40.0, 0.1)
    ke = 0.5 * np.exp(-t / 2.0)  # crosses 1e-3 at t = 2 ln 500 = 12.43
    ke[30] = 1e-4  # an early dip below the threshold does not count: it rose again
    ts = xr.Dataset({"kinetic_energy": ("t", ke)}, coords={"t": t})
    run = RunData(path=Path("."), fields=xr.Dataset(attrs={"arrest_detected_at": 35.0}),
                  timeseries=ts)
    est = time_to_arrest(run)
    assert abs(est.value - 2 * math.log(500)) <= 0.1 and est.error == pytest.approx(0.05)
    assert time_to_arrest(RunData(path=Path("."), fields=xr.Dataset())) is None


def test_windows_in_span_picks_the_windows_inside():
    from analysis.summary import windows_in_span

    f = xr.Dataset(coords={"window": np.arange(6),
                           "window_start": ("window", np.arange(6) * 10.0),
                           "window_end": ("window", np.arange(1, 7) * 10.0)})
    assert windows_in_span(f, 10.0, 30.0) == [1, 2]
    assert windows_in_span(f, 0.0, 60.0) == list(range(6))
    with pytest.raises(ValueError, match="no averaging window"):
        windows_in_span(f, 12.0, 18.0)


def test_arrest_threshold_is_the_simulations():
    from analysis.summary import ARREST_KINETIC_ENERGY
    from study.workflow.steady import ARREST_KINETIC_ENERGY as study_value

    assert ARREST_KINETIC_ENERGY == study_value


def test_trend_aware_mean_takes_the_noise_about_a_significant_trend():
    """A ramp plus white noise: the plain block error counts the ramp as noise (far larger
    than sigma/sqrt(n)); the trend-aware error is the white-noise one. A flat series gets
    the plain estimate."""
    from analysis.stats import time_series_mean, trend_aware_mean

    rng = np.random.default_rng(11)
    t = np.arange(0.0, 50.0, 0.01)
    sd = 1.0
    ramp = xr.DataArray(10.0 + 0.2 * t + rng.normal(0.0, sd, t.size), coords={"t": t}, dims="t")
    plain = time_series_mean(ramp, t_from=0.0)
    aware = trend_aware_mean(ramp, t_from=0.0)
    assert aware.value == plain.value
    white = sd / math.sqrt(t.size)
    assert plain.error > 10 * white
    assert 0.5 * white < aware.error < 2.0 * white
    flat = xr.DataArray(10.0 + rng.normal(0.0, sd, t.size), coords={"t": t}, dims="t")
    assert trend_aware_mean(flat, t_from=0.0).error == time_series_mean(flat, t_from=0.0).error


def _correlated_windows(rng, n_windows: int, per_window: int, phi: float):
    """fields (one scalar q per window: the mean of an AR(1) series over the window) and
    the series itself as a time series (unit spacing), the kinetic energy's stand-in."""
    x = ar1(n_windows * per_window, phi, rng)
    t = np.arange(x.size, dtype=float) + 0.5
    q = x.reshape(n_windows, per_window).mean(axis=1)
    start = np.arange(n_windows, dtype=float) * per_window
    fields = xr.Dataset({"q": ("window", q), "n_samples": ("window", np.full(n_windows, per_window))},
                        coords={"window": np.arange(n_windows), "window_start": ("window", start),
                                "window_end": ("window", start + per_window)},
                        attrs={"steady_since": 0.0})
    return fields, xr.Dataset({"kinetic_energy": ("t", x)}, coords={"t": t}), x.mean()


def test_correlated_windows_get_an_honest_error_from_the_series_inefficiency():
    """Windows of 10 samples in an AR(1) flow of g = (1 + phi) / (1 - phi) = 49 samples
    (phi = 0.96) are not independent: std(windows) / sqrt(n) underestimates the scatter of
    the mean by ~sqrt(g_w) = sqrt(4.9) = 2.2. window_inefficiency measures g_w from the
    series over the windows' span, and window_estimates with min_g = g_w gives sqrt(g / n)
    within 20 %, the naive error less than 0.6 of it (50 realisations of 200 windows;
    their scatter checks the AR(1) itself)."""
    rng = np.random.default_rng(2026)
    phi, n_windows, per_window = 0.96, 200, 10
    g_true_windows = (1 + phi) / (1 - phi) / per_window
    means, naive, corrected, gw = [], [], [], []
    func = lambda d: {"q": float(d["q"])}  # noqa: E731
    for _ in range(50):
        f, ts, m = _correlated_windows(rng, n_windows, per_window, phi)
        g = stats.window_inefficiency(f, ts)
        gw.append(g)
        plain, fixed = stats.window_estimates(func, f)["q"], stats.window_estimates(func, f, min_g=g)["q"]
        means.append(plain.value)
        naive.append(plain.error)
        corrected.append(fixed.error)
        assert fixed.value == plain.value and "sqrt(g" in fixed.method
        assert means[-1] == pytest.approx(m, rel=1e-9, abs=1e-12)  # the pooled value is the mean
    expected = math.sqrt(g_true_windows * per_window / (n_windows * per_window))  # sqrt(g / n)
    scatter = float(np.std(means, ddof=1))  # 50 realisations: known to ~10 %
    assert scatter == pytest.approx(expected, rel=0.3)
    # Chodera's estimator stops at the first zero of C(t): ~13 % low on 2,000 samples here
    assert float(np.median(gw)) == pytest.approx(g_true_windows, rel=0.25)
    assert float(np.median(naive)) < 0.6 * expected  # the defect: 0.45 expected
    assert float(np.median(corrected)) == pytest.approx(expected, rel=0.2)  # ~0.93 expected


def test_window_inefficiency_is_one_for_windows_longer_than_the_correlation():
    """Windows of 200 samples in the same flow (g = 49 samples): g_w = 0.25 < 1, so the
    block error is left as it is (min_g 1)."""
    rng = np.random.default_rng(7)
    f, ts, _ = _correlated_windows(rng, 20, 200, 0.96)
    assert stats.window_inefficiency(f, ts) == 1.0
    assert stats.window_inefficiency(f, None) == 1.0  # no series: unknown, 1
