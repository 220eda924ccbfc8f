"""Steady-state detection on the kinetic-energy time series (pure functions, numpy only).

The drift test (`drift_test`):

1. Take the last `span` of the series, [t_end - span, t_end], and cut it into `n_blocks`
   blocks of equal duration; average the samples of each block (block means B_j at the
   block's mean time t_j). Blocks much longer than the correlation time of the kinetic
   energy make the B_j nearly independent, which is what the t-test below assumes.
2. Fit B_j = a + b t_j by least squares; the standard error of the slope is
   se = sqrt(sum res_j^2 / (n_blocks - 2) / sum (t_j - mean t)^2), t = b / se.
3. The drift over the span is b * span. The series is *steady* when
       |b span| <= k se span          (no drift significant at k standard errors), and
       |b span| <= rel_tol |mean B|   (and, significant or not, the drift is small).
   Equality counts as steady, so that an exactly constant series is steady.

`classify_outcome` then names the state of a run, checking in this order:

- "running": the series is shorter than `span` (or a block is empty), or none of the
  rules below applies (e.g. a significant decrease: still relaxing);
- "arrested": the last block's mean is below ARREST_KINETIC_ENERGY per grain and the
  kinetic energy is not significantly increasing (b <= 0 or |t| <= k);
- "accelerating": significant positive drift, t > k and b span > rel_tol |mean|;
- "oscillating": the block means scatter about the fitted line by more than
  OSCILLATION_REL_STD |mean| (relative standard deviation of the residuals) in both the
  first and the second half of the blocks (persistent, not one burst);
- "steady": the drift test passes.

`persistently_oscillating` says when an oscillating flow has stationary statistics, so
that the until = "steady" loop averages it (outcome "oscillating") instead of waiting for
a drift test its own fluctuations keep failing: oscillating over the last `span`, its
mean and the previous span's equal within k standard errors, and no drift significant
at k standard errors over both.

The trend check (`trend_check`) is the test an averaged span must pass to count: the
same block fit over the span, failing when the drift is both beyond DRIFT_REL_TOL and
significant at TREND_K = 2 standard errors (not DRIFT_K = 3: declaring steady needs a
small AND insignificant drift at 3 sigma; keeping an average needs the drift small OR
insignificant at 2 sigma). The 16 deg run at the paper's settings averaged
t = 1722-2222 while its kinetic energy fell from 1.02 to 0.63 (-48 %, t = -2.98 over 10
blocks): held at 3 sigma, rejected at 2 (bench/results/steady-detector/README.md).

Errors of means (`statistical_inefficiency`, `mean_error`, `window_mean_error`) for
run.until = "error": the statistical inefficiency g of Chodera's method (J. D. Chodera,
J. Chem. Theory Comput. 12, 1799 (2016); the estimator of pymbar.timeseries), the
standard error sqrt(var g / n / (1 - g / n_c)) with var and g estimated over a context
span known to be stationary (n_c samples) and (1 - g/n_c) the bias of a variance taken
about an estimated mean (docs/steady-state.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Chodera's estimator lives with the other standard errors (analysis may not import the
# workflow); the runner's errors and analysis's use the one function
from analysis.stats import statistical_inefficiency  # noqa: F401 (re-exported)

#: Default span of the test [sqrt(D/g)]: the paper's averaging time in steady state.
DEFAULT_SPAN = 500.0
#: Default number of blocks the span is cut into.
N_BLOCKS = 10
#: A slope is significant beyond this many standard errors (two-sided p ~ 0.017 for a
#: Student t with 8 degrees of freedom, i.e. 10 blocks).
DRIFT_K = 3.0
#: Largest drift over the span, relative to the mean, that still counts as steady.
DRIFT_REL_TOL = 0.05
#: Kinetic energy per grain below which a flow counts as arrested [m g D] (a grain of
#: mass m moving at 0.045 sqrt(g D); flowing states in the paper have ~1 to 100 m g D).
ARREST_KINETIC_ENERGY = 1e-3
#: Relative standard deviation of the block means (about the fitted line) above which
#: a flow counts as oscillating.
OSCILLATION_REL_STD = 0.10
#: Significance of the trend check on an averaged span [standard errors] (`trend_check`).
TREND_K = 2.0
#: A mean whose context has fewer than 1 / MAX_CORRELATED_FRACTION statistically
#: independent samples (n_c / g) has no error estimate (infinite): the variance of a
#: span shorter than two correlation times says little about the process's.
MAX_CORRELATED_FRACTION = 0.5
#: Fewest windows a per-window observable's error is estimated from: with 4 windows of
#: 25 the estimates that come out finite are half the scatter they predict
#: (bench/error_honesty.py), with 8 they are honest.
MIN_WINDOWS = 8


@dataclass(frozen=True, kw_only=True)
class DriftTest:
    """Result of `drift_test` (see the module docstring for the procedure).

    Attributes:
        enough (bool): the series spans `span` and every block has a sample.
        span (float): tested duration [sqrt(D/g)].
        block_times (ndarray (n_blocks,)): mean time of each block [sqrt(D/g)].
        block_means (ndarray (n_blocks,)): block means [units of the series].
        mean (float): mean of the block means.
        slope (float): fitted slope b [units / sqrt(D/g)].
        stderr (float): its standard error.
        t (float): b / stderr (0 when both vanish, +-inf when only stderr does).
        drift (float): b * span, the fitted change over the span.
        rel_std (float): std of the residuals of the block means / |mean|.
        rel_std_halves (tuple[float, float]): the same over the first / second half.
        significant (bool): |t| > k.
        steady (bool): |drift| <= k stderr span and |drift| <= rel_tol |mean|.
    """

    enough: bool
    span: float
    block_times: np.ndarray
    block_means: np.ndarray
    mean: float
    slope: float
    stderr: float
    t: float
    drift: float
    rel_std: float
    rel_std_halves: tuple[float, float]
    significant: bool
    steady: bool


def _not_enough(span: float, n_blocks: int) -> DriftTest:
    nan = float("nan")
    return DriftTest(enough=False, span=span, block_times=np.full(n_blocks, nan),
                     block_means=np.full(n_blocks, nan), mean=nan, slope=nan, stderr=nan,
                     t=nan, drift=nan, rel_std=nan, rel_std_halves=(nan, nan),
                     significant=False, steady=False)


def drift_test(times, values, *, span: float = DEFAULT_SPAN, n_blocks: int = N_BLOCKS,
               k: float = DRIFT_K, rel_tol: float = DRIFT_REL_TOL) -> DriftTest:
    """Block-mean linear-regression test for a drift over the last `span`.

    Args:
        times (array (n,)): increasing sample times [sqrt(D/g)].
        values (array (n,)): the series (e.g. kinetic energy per grain [m g D]).
        span (float): duration tested, ending at the last sample [sqrt(D/g)].
        n_blocks (int): number of equal-duration blocks (>= 4).
        k (float): significance threshold in standard errors.
        rel_tol (float): largest relative drift over the span that counts as steady.

    Returns:
        DriftTest
    """
    if n_blocks < 4:
        raise ValueError(f"drift_test needs n_blocks >= 4 (2 dof left after the fit and "
                         f"two halves of 2), got {n_blocks}")
    times = np.asarray(times, dtype=float)
    values = np.asarray(values, dtype=float)
    ok = np.isfinite(times) & np.isfinite(values)
    times, values = times[ok], values[ok]
    # 1e-9 relative so that a series of exactly `span` (t = 0 .. span) is long enough.
    if times.size < n_blocks or times[-1] - times[0] < span * (1.0 - 1e-9):
        return _not_enough(span, n_blocks)
    t_end = times[-1]
    t_start = t_end - span
    sel = times >= t_start - 1e-9 * span
    t, v = times[sel], values[sel]
    block = np.minimum(((t - t_start) / span * n_blocks).astype(np.int64), n_blocks - 1)
    block = np.maximum(block, 0)
    count = np.bincount(block, minlength=n_blocks)
    if (count == 0).any():
        return _not_enough(span, n_blocks)
    bt = np.bincount(block, weights=t, minlength=n_blocks) / count
    bm = np.bincount(block, weights=v, minlength=n_blocks) / count
    mean = float(bm.mean())
    dt = bt - bt.mean()
    sxx = float(np.dot(dt, dt))
    slope = float(np.dot(dt, bm - mean) / sxx)
    res = bm - (mean + slope * dt)
    stderr = float(np.sqrt(np.dot(res, res) / (n_blocks - 2) / sxx))
    if stderr > 0:
        tstat = slope / stderr
    else:
        tstat = 0.0 if slope == 0 else float(np.copysign(np.inf, slope))
    drift = slope * span
    scale = abs(mean)
    half = n_blocks // 2

    def rel(r: np.ndarray) -> float:
        return float(np.std(r) / scale) if scale > 0 else float("inf")

    steady = abs(drift) <= k * stderr * span and abs(drift) <= rel_tol * scale
    return DriftTest(enough=True, span=float(span), block_times=bt, block_means=bm,
                     mean=mean, slope=slope, stderr=stderr, t=float(tstat), drift=drift,
                     rel_std=rel(res), rel_std_halves=(rel(res[:half]), rel(res[half:])),
                     significant=bool(abs(tstat) > k), steady=bool(steady))


def classify_outcome(times, kinetic_energy, *, span: float = DEFAULT_SPAN,
                     n_blocks: int = N_BLOCKS, k: float = DRIFT_K,
                     rel_tol: float = DRIFT_REL_TOL,
                     arrest_kinetic_energy: float = ARREST_KINETIC_ENERGY,
                     oscillation_rel_std: float = OSCILLATION_REL_STD) -> str:
    """Name the state of a run from its kinetic-energy time series.

    Args:
        times (array (n,)): sample times [sqrt(D/g)].
        kinetic_energy (array (n,)): translational kinetic energy per grain [m g D].
        span, n_blocks, k, rel_tol: see `drift_test`.
        arrest_kinetic_energy (float): arrest threshold per grain [m g D].
        oscillation_rel_std (float): oscillation threshold (relative std of block means).

    Returns:
        str: "steady", "arrested", "accelerating", "oscillating" or "running" (rules and
        their order in the module docstring).
    """
    r = drift_test(times, kinetic_energy, span=span, n_blocks=n_blocks, k=k,
                   rel_tol=rel_tol)
    if not r.enough:
        return "running"
    increasing = r.slope > 0 and r.significant
    if r.block_means[-1] < arrest_kinetic_energy and not increasing:
        return "arrested"
    if increasing and r.drift > rel_tol * abs(r.mean):
        return "accelerating"
    if min(r.rel_std_halves) > oscillation_rel_std:
        return "oscillating"
    if r.steady:
        return "steady"
    return "running"


def persistently_oscillating(times, kinetic_energy, *, span: float = DEFAULT_SPAN,
                             n_blocks: int = N_BLOCKS, k: float = DRIFT_K,
                             oscillation_rel_std: float = OSCILLATION_REL_STD) -> bool:
    """An oscillating flow whose level does not move: `classify_outcome` says
    "oscillating" over the last `span`, its mean and the previous `span`'s agree within
    k standard errors of their block means, and the drift over both together is not
    significant (|t| <= k). Such a flow has stationary statistics and can be averaged,
    while the drift test's 5 % bound, against fluctuations of 10 % and more between
    blocks, may never pass (spc10-cal 16 deg: block means 0.33-0.87 m g D over
    t = 1150-2383, the drift test passing by chance at t = 1390-1400 only).

    Against fluctuations like those (23 % of the mean, correlated over ~50 sqrt(D/g))
    a trend is hard to see: on 100 synthetic series with span 200 it fires on 33 % of
    the stationary ones, 21 % of those falling by 25 % over the last 400 and 7 % of those
    falling by 50 %. So the until = "steady" loop tests the whole average again at its
    end (`study.workflow.runner._drift_since`)."""
    times = np.asarray(times, dtype=float)
    kinetic_energy = np.asarray(kinetic_energy, dtype=float)
    if times.size == 0:
        return False
    kw = dict(n_blocks=n_blocks, k=k, oscillation_rel_std=oscillation_rel_std)
    if classify_outcome(times, kinetic_energy, span=span, **kw) != "oscillating":
        return False
    earlier = times <= times[-1] - span
    last = drift_test(times, kinetic_energy, span=span, n_blocks=n_blocks, k=k)
    before = drift_test(times[earlier], kinetic_energy[earlier], span=span, n_blocks=n_blocks, k=k)
    if not (last.enough and before.enough):
        return False
    sem = np.sqrt((np.var(last.block_means, ddof=1) + np.var(before.block_means, ddof=1)) / n_blocks)
    if abs(last.mean - before.mean) > k * sem:
        return False
    r = drift_test(times, kinetic_energy, span=2 * span, n_blocks=n_blocks, k=k)
    return bool(r.enough and not r.significant)


def is_steady(times, kinetic_energy, **kwargs) -> bool:
    """classify_outcome(times, kinetic_energy, **kwargs) == "steady"."""
    return classify_outcome(times, kinetic_energy, **kwargs) == "steady"


# -- the trend check on an averaged span --------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class TrendCheck:
    """Result of `trend_check`.

    Attributes:
        test (DriftTest): the block fit over [t0, t1] (its `significant` at k = TREND_K).
        relative_drift (float): fitted change over the span / |mean| (nan when untested).
        fails (bool): |relative_drift| > rel_tol and the slope significant at k.
    """

    test: DriftTest
    relative_drift: float
    fails: bool


def trend_check(times, values, t0: float, t1: float | None = None, *, n_blocks: int = N_BLOCKS,
                k: float = TREND_K, rel_tol: float = DRIFT_REL_TOL) -> TrendCheck:
    """Does the average of `values` over [t0, t1] (t1: the last sample) carry a trend?
    The least-squares line through `n_blocks` block means (`drift_test` over the span
    t1 - t0); it fails when its drift over the span exceeds rel_tol of the mean AND the
    slope exceeds k standard errors. A span too short or empty is not tested (passes)."""
    times = np.asarray(times, dtype=float)
    values = np.asarray(values, dtype=float)
    nan = float("nan")
    if t1 is None:
        t1 = float(times[-1]) if times.size else nan
    if not (t1 - t0 > 0):
        return TrendCheck(test=_not_enough(nan, n_blocks), relative_drift=nan, fails=False)
    sel = times <= t1 + 1e-9 * max(abs(t1), 1.0)
    r = drift_test(times[sel], values[sel], span=t1 - t0, n_blocks=n_blocks, k=k, rel_tol=rel_tol)
    if not (r.enough and r.mean):
        return TrendCheck(test=r, relative_drift=nan, fails=False)
    rel = r.drift / abs(r.mean)
    return TrendCheck(test=r, relative_drift=float(rel),
                      fails=bool(abs(rel) > rel_tol and r.significant))


# -- errors of means of correlated series --------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class MeanError:
    """A mean with its standard error (inf when it cannot be estimated yet).

    Attributes:
        mean (float): mean of the averaged values.
        error (float): its standard error [units of the values].
        g (float): statistical inefficiency used [values] (>= 1).
        n (int): number of values averaged.
        n_effective (float): n / g.
    """

    mean: float
    error: float
    g: float
    n: int
    n_effective: float


def mean_error(values, *, context=None, min_g: float = 1.0) -> MeanError:
    """Standard error of the mean of `values` (equally spaced samples of a stationary
    series): sqrt(var g / n / (1 - g / n_c)), var and g (`statistical_inefficiency`, at
    least min_g) taken over `context` (n_c samples: a longer stationary span that holds
    the values, e.g. the drift test's span before the average began; default: the
    values themselves). Infinite when n_c / g < 1 / MAX_CORRELATED_FRACTION."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    c = x if context is None else np.asarray(context, dtype=float)
    c = c[np.isfinite(c)]
    n = int(x.size)
    mean = float(x.mean()) if n else float("nan")
    if n < 2 or c.size < 3:
        return MeanError(mean=mean, error=float("inf"), g=float("nan"), n=n, n_effective=0.0)
    g = max(statistical_inefficiency(c), float(min_g), 1.0)
    frac = g / c.size
    if frac >= MAX_CORRELATED_FRACTION:
        return MeanError(mean=mean, error=float("inf"), g=g, n=n, n_effective=n / g)
    var = float(np.var(c, ddof=1))
    err = float(np.sqrt(var * g / n / (1.0 - frac)))
    return MeanError(mean=mean, error=err, g=g, n=n, n_effective=n / g)


def window_mean_error(values, *, min_g: float = 1.0, min_windows: int = MIN_WINDOWS) -> MeanError:
    """`mean_error` of per-window values (one number per averaging window of equal
    length, e.g. the wall friction of each window): the windows are the samples, and
    min_g (the correlation of a faster-sampled series, e.g. the kinetic energy's g in
    time / the window length) bounds their statistical inefficiency from below, since a
    handful of windows cannot show a correlation longer than one. Infinite below
    min_windows windows."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < min_windows:
        return MeanError(mean=float(x.mean()) if x.size else float("nan"), error=float("inf"),
                         g=float("nan"), n=int(x.size), n_effective=0.0)
    return mean_error(x, min_g=min_g)
