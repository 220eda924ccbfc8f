"""Standard errors: block averaging and the integrated autocorrelation time.

Two independent routes to the standard error of a mean of correlated samples:

* `block_average`: cut the series into `n_blocks` contiguous blocks, take each block's
  mean; SE = std(block means, ddof=1) / sqrt(n_blocks). Valid once the blocks are longer
  than the correlation time (Flyvbjerg & Petersen 1989); `block_error_curve` shows the
  plateau.
* `autocorrelation_error`: SE = sqrt(var * 2 tau_int / n) with the integrated
  correlation time tau_int = 1/2 + sum_{k>=1} rho(k), summed up to Sokal's
  self-consistent window M >= c tau_int (c = 5).

For fields the averaging windows are the blocks: `window_estimate` applies a
measurement to the pooled steady windows (the value) and to each window separately
(the scatter, whence the error). Windows shorter than the flow's correlation time are
not independent blocks: `window_inefficiency` measures the kinetic energy's statistical
inefficiency (`statistical_inefficiency`, Chodera et al. 2007) over the steady windows'
span in windows, g_w, and `window_estimates`
multiplies the block error by sqrt(g_w) where g_w > 1 (as the runner's
`run.until = "error"` bounds the windows' own inefficiency from below with it,
`study.workflow.steady.window_mean_error`). A fields.nc in the averaged form (`_common.is_averaged`:
one average, no window's fields) holds what `window_estimates` measured on each window,
under the measuring function's name (`per_window_values` made them): they are read
instead of measured, so either form gives the same estimates.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import xarray as xr

from ._common import (MEASURED_BY, PER_WINDOW_PREFIX, TIME, VALUE_OF_AVERAGE, AveragedFormError, attrs,
                      is_averaged, require_window_fields, steady_windows)

#: Sokal's window constant for the integrated autocorrelation time.
SOKAL_C = 5.0


@dataclass(frozen=True, kw_only=True)
class Estimate:
    """A value with its standard error (NaN when it cannot be estimated).

    Attributes:
        value (float): the estimate.
        error (float): its standard error (one sigma).
        n (int): number of independent pieces the error is based on.
        method (str): how the error was obtained.
    """

    value: float
    error: float
    n: int = 0
    method: str = ""

    def __iter__(self):  # allows `value, error = estimate`
        return iter((self.value, self.error))


def block_average(x: Sequence[float] | np.ndarray, n_blocks: int = 20) -> Estimate:
    """Mean of `x` and its block-averaging standard error.

    The last `len(x) % n_blocks` samples are dropped so all blocks are equal.

    Args:
        x: 1-d samples (time ordered).
        n_blocks: number of contiguous blocks (>= 2).
    """
    a = np.asarray(x, dtype=float)
    a = a[np.isfinite(a)]
    if n_blocks < 2:
        raise ValueError("n_blocks must be >= 2")
    if a.size < n_blocks:
        return Estimate(value=float(np.mean(a)) if a.size else float("nan"), error=float("nan"),
                        n=a.size, method="block average (too few samples)")
    m = a.size // n_blocks
    blocks = a[: m * n_blocks].reshape(n_blocks, m).mean(axis=1)
    return Estimate(value=float(a.mean()), error=float(blocks.std(ddof=1) / np.sqrt(n_blocks)),
                    n=n_blocks, method=f"block average, {n_blocks} blocks of {m}")


def block_error_curve(x: Sequence[float] | np.ndarray, min_blocks: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Block-averaging standard error vs block size (sizes 1, 2, 4, ...).

    Returns (block_sizes, standard_errors); the error grows with the block size and
    plateaus once blocks are longer than the correlation time.
    """
    a = np.asarray(x, dtype=float)
    a = a[np.isfinite(a)]
    sizes, errors = [], []
    m = 1
    while a.size // m >= min_blocks:
        nb = a.size // m
        blocks = a[: nb * m].reshape(nb, m).mean(axis=1)
        sizes.append(m)
        errors.append(blocks.std(ddof=1) / np.sqrt(nb))
        m *= 2
    return np.array(sizes), np.array(errors)


def autocorrelation(x: Sequence[float] | np.ndarray) -> np.ndarray:
    """Normalised autocorrelation rho(k), k = 0..n-1 (FFT, biased estimator)."""
    a = np.asarray(x, dtype=float)
    a = a[np.isfinite(a)] - np.nanmean(a)
    n = a.size
    if n == 0:
        return np.array([])
    f = np.fft.rfft(a, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n] / n
    return acf / acf[0] if acf[0] > 0 else np.zeros(n)


def integrated_autocorrelation_time(x: Sequence[float] | np.ndarray, c: float = SOKAL_C) -> float:
    """tau_int = 1/2 + sum_{k=1}^{M} rho(k) [samples], with Sokal's window: the
    smallest M >= c tau_int(M). White noise gives 1/2; an AR(1) process with
    coefficient phi gives (1 + phi) / (2 (1 - phi))."""
    rho = autocorrelation(x)
    if rho.size < 2:
        return float("nan")
    tau = 0.5 + np.cumsum(rho[1:])
    for m in range(1, tau.size + 1):
        if m >= c * tau[m - 1]:
            return float(tau[m - 1])
    return float(tau[-1])


def autocorrelation_error(x: Sequence[float] | np.ndarray) -> Estimate:
    """Mean of `x` and its standard error sqrt(var * 2 tau_int / n)."""
    a = np.asarray(x, dtype=float)
    a = a[np.isfinite(a)]
    if a.size < 4:
        return Estimate(value=float(np.mean(a)) if a.size else float("nan"), error=float("nan"),
                        n=a.size, method="autocorrelation (too few samples)")
    tau = max(integrated_autocorrelation_time(a), 0.5)
    err = np.sqrt(a.var(ddof=1) * 2.0 * tau / a.size)
    return Estimate(value=float(a.mean()), error=float(err), n=int(a.size / (2 * tau)),
                    method=f"autocorrelation, tau_int = {tau:.3g} samples")


def statistical_inefficiency(x, mintime: int = 3) -> float:
    """Statistical inefficiency g = 1 + 2 sum_t (1 - t/N) C(t) of a series [samples]
    (g = 1 + 2 tau: the number of samples per independent one), C the normalised
    autocorrelation, summed from t = 1 until C first falls to <= 0 past t = mintime.
    The estimator of Chodera et al., J. Chem. Theory Comput. 3, 26 (2007), used by
    Chodera 2016's equilibration detection; the same numbers as
    pymbar.timeseries.statistical_inefficiency(x, fast=False) (tests/test_until_error.py),
    its correlation sums taken by FFT. g >= 1; 1 for a constant or too short series."""
    a = np.asarray(x, dtype=float)
    a = a[np.isfinite(a)]
    n = a.size
    if n < 3:
        return 1.0
    d = a - a.mean()
    var = float(np.dot(d, d)) / n
    if var <= 0.0:
        return 1.0
    f = np.fft.rfft(d, 2 * n)
    sums = np.fft.irfft(f * np.conj(f), 2 * n)[:n]  # sum_i d_i d_{i+t}
    t = np.arange(1, n - 1)
    c = sums[1:n - 1] / ((n - t) * var)
    stop = np.flatnonzero((c <= 0.0) & (t > mintime))
    m = int(stop[0]) if stop.size else c.size
    g = 1.0 + 2.0 * float(np.sum(c[:m] * (1.0 - t[:m] / n)))
    return max(g, 1.0)


def time_series_mean(ts: xr.DataArray, t_from: float | None = None) -> Estimate:
    """Mean of a time series (dim `t`) from `t_from` on (default: second half), with the
    larger of the block-averaging and autocorrelation standard errors (the conservative
    one)."""
    t = ts[TIME].values
    if t_from is None:
        t_from = t[0] + 0.5 * (t[-1] - t[0])
    a = ts.where(ts[TIME] >= t_from, drop=True).values
    b = block_average(a, n_blocks=10)
    c = autocorrelation_error(a)
    errs = [e for e in (b.error, c.error) if np.isfinite(e)]
    return Estimate(value=b.value, error=max(errs) if errs else float("nan"),
                    n=min(b.n, c.n), method="max(block average, autocorrelation)")


def block_trend(t: np.ndarray, y: np.ndarray, n_blocks: int = 10) -> tuple[float, float, float, float]:
    """Least-squares line through `n_blocks` block means of y(t) (blocks of a correlated
    series are closer to independent than single samples).

    Returns (slope, mean of the block means, standard error of the slope from the scatter
    of the block means about the line, mean block time: the line's centre)."""
    tb = np.array([b.mean() for b in np.array_split(t, n_blocks)])
    yb = np.array([b.mean() for b in np.array_split(y, n_blocks)])
    tc = float(tb.mean())
    A = np.vstack([tb - tc, np.ones_like(tb)]).T
    coef, *_ = np.linalg.lstsq(A, yb, rcond=None)
    r = yb - A @ coef
    se = math.sqrt(float(r @ r) / (n_blocks - 2) / float(((tb - tc) ** 2).sum()))
    return float(coef[0]), float(coef[1]), se, tc


def trend_aware_mean(ts: xr.DataArray, t_from: float | None = None, k: float = 3.0) -> Estimate:
    """Mean of a time series (dim `t`) from `t_from` on, like `time_series_mean`, but
    when the series has a significant linear trend (slope of 10 block means > k standard
    errors, an accelerating transient), the error comes from the fluctuations about that
    trend: two runs compared over the same span share the trend, and block averaging of
    the raw series would count the trend itself as noise."""
    t = ts[TIME].values
    if t_from is None:
        t_from = t[0] + 0.5 * (t[-1] - t[0])
    keep = t >= t_from
    tt, a = t[keep], ts.values[keep]
    plain = time_series_mean(ts, t_from=t_from)
    if a.size < 40:
        return plain
    slope, _, se, tc = block_trend(tt, a, 10)
    if not abs(slope) > k * se:
        return plain
    resid = a - slope * (tt - tc)
    b = block_average(resid, n_blocks=10)
    c = autocorrelation_error(resid)
    errs = [e for e in (b.error, c.error) if np.isfinite(e)]
    return Estimate(value=plain.value, error=max(errs) if errs else float("nan"),
                    n=min(b.n, c.n), method="max(block, autocorrelation) about the linear trend")


def window_estimate(func: Callable[[xr.Dataset], float], fields: xr.Dataset,
                    windows: Sequence[int] | slice | None = None) -> Estimate:
    """Apply a scalar measurement to the steady windows of `fields`.

    value: `func` on the n_samples-weighted mean over the steady windows.
    error: std over windows of `func` on each window / sqrt(n_windows) (each window is a
    block); NaN with a single window.

    Args:
        func: maps a one-window Dataset (dims y, z) to a float.
        fields: a `fields.nc` Dataset (dims window, z, y).
        windows: which windows (default: `steady_windows`).
    """
    from ._common import steady_mean

    if "window" not in fields.dims:
        return Estimate(value=float(func(fields)), error=float("nan"), n=1, method="single field")
    require_window_fields(fields, f"window_estimate({qualified_name(func)})")
    idx = steady_windows(fields, windows)
    value = float(func(steady_mean(fields, idx)))
    if len(idx) < 2:
        return Estimate(value=value, error=float("nan"), n=1, method="single window")
    per = []
    for i in idx:
        one = fields.isel(window=i)
        one = one.drop_vars([c for c in ("window", "window_start", "window_end") if c in one.coords])
        try:
            per.append(float(func(one)))
        except (ValueError, RuntimeError, FloatingPointError):
            per.append(np.nan)
    per = np.array(per)
    per = per[np.isfinite(per)]
    if per.size < 2:
        return Estimate(value=value, error=float("nan"), n=per.size, method="windows (too few valid)")
    return Estimate(value=value, error=float(per.std(ddof=1) / np.sqrt(per.size)), n=per.size,
                    method=f"block average over {per.size} windows")


def estimate_dataset(estimates: dict[str, tuple[Estimate, str, str]]) -> xr.Dataset:
    """Scalars `name` and `name_error` from {name: (Estimate, long_name, reduced_units)}."""
    out = {}
    for name, (est, long_name, unit) in estimates.items():
        out[name] = xr.DataArray(est.value, attrs=attrs(long_name, unit, error_method=est.method))
        out[f"{name}_error"] = xr.DataArray(
            est.error, attrs=attrs(f"standard error of {long_name}", unit))
    return xr.Dataset(out)


def qualified_name(func: Callable) -> str:
    """'module.name' of a measurement function: how an averaged fields.nc names the
    function its per-window measurements come from (attribute MEASURED_BY)."""
    return f"{func.__module__}.{func.__qualname__}"


def per_window_values(func: Callable[[xr.Dataset], dict[str, float]], fields: xr.Dataset,
                      idx: Sequence[int]) -> list[dict[str, float]]:
    """`func` on each window `idx` of `fields` on its own ({} where it raises one of the
    errors of a failed measurement): the blocks of `window_estimates`, and what an
    averaged fields.nc stores of them (study.workflow.lean)."""
    out = []
    for i in idx:
        one = fields.isel(window=i)
        one = one.drop_vars([c for c in ("window", "window_start", "window_end") if c in one.coords])
        try:
            got = func(one)
        except (ValueError, RuntimeError, FloatingPointError, KeyError):
            got = {}
        out.append(got)
    return out


def stored_per_window_values(func: Callable, fields: xr.Dataset, idx: Sequence[int],
                             values: dict[str, float]) -> list[dict[str, float]]:
    """`per_window_values` as an averaged fields.nc stores them: its variables
    PER_WINDOW_PREFIX + key measured by `func` (MEASURED_BY), at windows `idx`; a key it
    does not hold is missing (no error from the windows). AveragedFormError when the file
    holds nothing of `func`, or when a key's VALUE_OF_AVERAGE is not what `func` gives on
    the average now (`values`): the measurement changed since the file was averaged, so
    its stored windows are another quantity's."""
    name = qualified_name(func)
    stored = {v[len(PER_WINDOW_PREFIX):]: fields[v] for v in fields.data_vars
              if v.startswith(PER_WINDOW_PREFIX) and fields[v].attrs.get(MEASURED_BY) == name}
    if not stored:
        raise AveragedFormError(f"{name} on each window: these fields are in the averaged form and "
                                f"hold no per-window measurement of it (only the run's own file can)")
    for k, var in stored.items():
        then, now = float(var.attrs.get(VALUE_OF_AVERAGE, np.nan)), float(values.get(k, np.nan))
        if np.isfinite(then) and np.isfinite(now) and not math.isclose(then, now, rel_tol=1e-6, abs_tol=1e-12):
            raise AveragedFormError(
                f"{name}: {k} on the average is {now:.10g} now but was {then:.10g} when these fields "
                f"were averaged: the measurement changed, and its per-window values in the file are "
                f"the old one's (average the run's own file again)")
    rows = [{} for _ in idx]
    for k, var in stored.items():
        a = np.asarray(var.values, dtype=float)
        for row, i in zip(rows, idx):
            if np.isfinite(a[i]):
                row[k] = float(a[i])
    return rows


def window_inefficiency(fields: xr.Dataset | None, timeseries: xr.Dataset | None,
                        windows: Sequence[int] | slice | None = None, key: str = "kinetic_energy",
                        min_samples: int = 10) -> float:
    """Statistical inefficiency of the time series `key` over the steady windows' span,
    in windows: g (`statistical_inefficiency`, in samples) times
    the sample spacing over the median window length. Above 1 the windows are not
    independent blocks (e.g. windows of 25 in a flow correlated over ~130: g_w ~ 5);
    1 when it cannot be measured (no time series, fewer than `min_samples` in the span,
    a single field)."""
    g = _series_inefficiency(fields, timeseries, windows, key, min_samples)
    return 1.0 if g is None else g


def _series_inefficiency(fields, timeseries, windows, key, min_samples: int,
                         values: np.ndarray | None = None,
                         span: tuple[np.ndarray, float] | None = None) -> float | None:
    """`window_inefficiency` of `values` (default: timeseries[key]) on the time series'
    samples, None when it cannot be measured; `span`: `_steady_span`'s, when the caller
    has it already."""
    if timeseries is None or (values is None and key not in timeseries):
        return None
    if span is None:
        span = _steady_span(fields, timeseries, windows)
    if span is None:
        return None
    inside, length = span
    t = np.asarray(timeseries[TIME].values, dtype=float)
    y = np.asarray(timeseries[key].values if values is None else values, dtype=float)
    sel = inside & np.isfinite(y)
    if sel.sum() < min_samples:
        return None
    spacing = float(np.median(np.diff(t[sel])))
    if not (length > 0 and spacing > 0):
        return None
    return max(1.0, statistical_inefficiency(y[sel]) * spacing / length)


def _steady_span(fields, timeseries, windows) -> tuple[np.ndarray, float] | None:
    """(the time series' samples within the steady windows' span, the median window
    length), None without steady windows."""
    if fields is None or "window" not in fields.dims:
        return None
    if "window_start" not in fields.coords and "window_start" not in fields:
        return None
    idx = steady_windows(fields, windows)
    if not idx:
        return None
    start = np.asarray(fields["window_start"].values, dtype=float)
    end = np.asarray(fields["window_end"].values, dtype=float)
    t = np.asarray(timeseries[TIME].values, dtype=float)
    return (t >= start[idx[0]]) & (t <= end[idx[-1]]), float(np.median(end[idx] - start[idx]))


#: the time-series columns whose per-sample ratio is mu_w (timeseries.nc since they exist)
WALL_FORCE_COLUMNS = ("wall_normal_force", "wall_shear_force_x", "wall_shear_force_z")
#: the estimates of `analysis.summary._per_window` that are mu_w itself: their windows'
#: correlation is mu_w's own where the time series has the wall forces
WALL_FRICTION_KEYS = ("wall_friction",)
#: fewest per-sample wall forces in a span for mu_w's own statistical inefficiency to
#: replace the kinetic energy's floor (the analysis and `run.until = "error"` alike)
MIN_WALL_SAMPLES = 100


def wall_friction_influence(fn, fx, fz) -> np.ndarray:
    """The per-sample series whose mean's correlation is that of mu_w's estimator, the ratio
    of means hypot(<F_x>, <F_z>) / <F_n> of a window or an average (the delta method):
    u_i = (e_x F_x,i + e_z F_z,i - mu F_n,i) / <F_n>, with mu and the unit vector (e_x,
    e_z) of the mean shear force from the finite samples' means. NaN where a sample has no
    wall force (and everywhere when none has). Not the per-sample ratio
    hypot(F_x, F_z) / F_n, which is biased (hypot of noisy parts) and weighs the samples
    otherwise."""
    fn, fx, fz = (np.asarray(a, dtype=float) for a in (fn, fx, fz))
    ok = np.isfinite(fn) & np.isfinite(fx) & np.isfinite(fz)
    out = np.full(fn.shape, np.nan)
    if not ok.any():
        return out
    mn, mx, mz = fn[ok].mean(), fx[ok].mean(), fz[ok].mean()
    shear = math.hypot(mx, mz)
    if not (mn > 0 and shear > 0):
        return out
    mu = shear / mn
    out[ok] = (mx / shear * fx[ok] + mz / shear * fz[ok] - mu * fn[ok]) / mn
    return out


def wall_friction_inefficiency(fields: xr.Dataset | None, timeseries: xr.Dataset | None,
                               windows: Sequence[int] | slice | None = None,
                               min_samples: int = MIN_WALL_SAMPLES) -> float | None:
    """mu_w's own statistical inefficiency over the steady windows' span, in windows
    (as `window_inefficiency`), from the per-sample wall forces of timeseries.nc
    (`wall_friction_influence` of the samples in the span); None when the time series has
    no wall forces there (runs made before the columns existed, periodic y) or fewer than
    `min_samples` of them in the span.

    Why: mu_w decorrelates within a window where the kinetic energy does not (21.5 deg,
    spc10-cal, windows of 25: mu_w's windows g = 1.0 and 1.7, the kinetic energy's 5.7
    and 4.4 windows; blocks of 2-8 windows scatter as mu_w's own g predicts; per sample,
    mu_w's correlation time is ~1 sqrt(D/g) at 15, 16 and 21.5 deg where the kinetic
    energy's is 11-42, bench/results/mu-w-inefficiency.txt): the kinetic energy's g,
    applied to mu_w, overstates its error ~2x, and `until = "error"` averaged ~5x longer
    than it needed to."""
    if timeseries is None or any(c not in timeseries for c in WALL_FORCE_COLUMNS):
        return None
    span = _steady_span(fields, timeseries, windows)
    if span is None:
        return None
    # the influence series takes its means over the span's samples only
    fn, fx, fz = (np.where(span[0], np.asarray(timeseries[c].values, dtype=float), np.nan)
                  for c in WALL_FORCE_COLUMNS)
    return _series_inefficiency(fields, timeseries, windows, "wall_friction", min_samples,
                                values=wall_friction_influence(fn, fx, fz), span=span)


def estimate_inefficiencies(fields: xr.Dataset | None, timeseries: xr.Dataset | None,
                            windows: Sequence[int] | slice | None = None) -> dict[str, float]:
    """The `min_g` of `window_estimates` per estimate: the kinetic energy's g in windows
    for every key ("*"), and mu_w's own for WALL_FRICTION_KEYS where the time series has
    the wall forces: the larger of `wall_friction_inefficiency` (its per-sample series)
    and the g of its window series (`fields.wall_friction` over the steady windows, from
    MIN_OWN_WINDOWS of them), as `run.until = "error"` floors it
    (`study.workflow.target_errors`, `steady.window_mean_error`)."""
    out = {"*": window_inefficiency(fields, timeseries, windows)}
    g_mu = wall_friction_inefficiency(fields, timeseries, windows)
    if g_mu is not None:
        if "wall_friction" in fields and "window" in fields.dims:
            w = np.asarray(fields["wall_friction"].values, dtype=float)[steady_windows(fields, windows)]
            w = w[np.isfinite(w)]
            if w.size >= MIN_OWN_WINDOWS:
                g_mu = max(g_mu, float(statistical_inefficiency(w)))
        out.update({k: g_mu for k in WALL_FRICTION_KEYS})
    return out


#: fewest steady windows whose own statistical inefficiency floors mu_w's (the runner's
#: `steady.MIN_WINDOWS`)
MIN_OWN_WINDOWS = 8


def window_estimates(func: Callable[[xr.Dataset], dict[str, float]], fields: xr.Dataset,
                     windows: Sequence[int] | slice | None = None,
                     fallback_errors: Callable[[xr.Dataset], dict[str, float]] | None = None,
                     min_g: float | dict[str, float] = 1.0) -> dict[str, Estimate]:
    """Like `window_estimate` for a measurement returning several named scalars.

    With fewer than two usable windows the errors come from `fallback_errors` applied
    to the pooled data (e.g. least-squares fit errors), else NaN. On an averaged
    fields.nc the windows' values are those it stores (`stored_per_window_values`).
    min_g: the windows' statistical inefficiency from a faster-sampled series
    (`window_inefficiency`); where above 1, the block errors are multiplied by
    sqrt(min_g) (correlated windows hold fewer independent blocks than windows). A dict
    gives it per estimate, "*" for the others (`estimate_inefficiencies`).
    """
    from ._common import steady_mean

    pooled = fields if "window" not in fields.dims else steady_mean(fields, windows)
    values = func(pooled)
    idx = steady_windows(fields, windows) if "window" in fields.dims else []
    per: dict[str, list[float]] = {k: [] for k in values}
    if len(idx) >= 2:
        rows = (stored_per_window_values(func, fields, idx, values) if is_averaged(fields)
                else per_window_values(func, fields, idx))
        for got in rows:
            for k in values:
                per[k].append(float(got.get(k, np.nan)))
    fb = {}
    if fallback_errors is not None and len(idx) < 2:
        try:
            fb = fallback_errors(pooled)
        except (ValueError, RuntimeError, KeyError):
            fb = {}
    out = {}
    for k, v in values.items():
        a = np.array(per[k], dtype=float)
        a = a[np.isfinite(a)]
        g = float(min_g.get(k, min_g.get("*", 1.0))) if isinstance(min_g, dict) else float(min_g)
        if a.size >= 2 and g > 1.0:
            out[k] = Estimate(value=float(v), error=float(a.std(ddof=1) * math.sqrt(g / a.size)),
                              n=int(a.size),
                              method=f"block average over {a.size} windows x sqrt(g = {g:.3g} windows)")
        elif a.size >= 2:
            out[k] = Estimate(value=float(v), error=float(a.std(ddof=1) / np.sqrt(a.size)), n=int(a.size),
                              method=f"block average over {a.size} windows")
        elif k in fb:
            out[k] = Estimate(value=float(v), error=float(fb[k]), n=1, method="fit standard error (one window)")
        else:
            out[k] = Estimate(value=float(v), error=float("nan"), n=1, method="single window: no error estimate")
    return out
