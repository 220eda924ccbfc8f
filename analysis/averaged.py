"""What the averaged form of a fields.nc holds (results/README.md; written by
`chute lean --averaged`, study/workflow/lean.py).

A run's fields.nc holds every averaging window; the analysis of a point reads three
things of its steady windows (`_common.steady_windows`), all computed here from the file
the way the analysis computes them:

- their average, `_common.steady_mean` (n_samples-weighted, float64): the value of every
  scalar of `summary.measure_run`, the surface shape, the regime (`regimes.classify`),
  the local rheology, every profile and map of the report's figures, `chute compare`'s
  profiles;
- each window's scalars measured on its own fields (`summary._per_window`: H_p, ν̄, V_s,
  the Bagnold fit, <I>, the surface, ...), whose scatter is the block error of those
  scalars (`stats.window_estimates`); `chute history` prints the surface curvature of
  each window from them;
- the per-window scalars of the file itself (dim `window` alone: kinetic energy, μ_w,
  forces, n_samples, the window bounds), of every window ("Wall friction against the
  flow's energy" fits them transient windows included; `steady_windows` reads the bounds).

`averaged_content` returns them, with the standard error of each field over the windows
(std / sqrt(n) node by node, the block error of `window_estimates`; NaN where fewer than
two windows have the node): the file's error bars, read by no report yet. A measurement
beyond these (another function on each window, an average over other windows: `chute
compare --reference-span`) needs the run's own file; `_common.AveragedFormError` says
so. `PER_WINDOW_MEASUREMENTS` also stores `patterns.core_offset` on each averaged window,
so that `patterns.core_motion` (the 2015 map's symmetry breaking) reads a committed
point; a file averaged before session 34 holds none, and core_motion refuses it.

Pure analysis: imports summary (the measurement) and stats, never study's workflow.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import xarray as xr

from ._common import steady_mean, steady_windows
from .stats import per_window_values, qualified_name
from .patterns import core_offset, support_of_window
from .summary import QUANTITIES, _per_window

#: the functions an averaged fields.nc stores on each averaged window: `window_estimates`'
#: (summary.measure_run: the report's block errors), and the dense core's offset that
#: `patterns.core_motion` reads (symmetry breaking) and the support under it that
#: `patterns.supported_flow` reads (issue 41's map), which the report does not
PER_WINDOW_MEASUREMENTS: tuple[Callable[[xr.Dataset], dict[str, float]], ...] = (
    _per_window, core_offset, support_of_window)


@dataclass(frozen=True)
class PerWindow:
    """One scalar of a per-window measurement, over every window of a file.

    Attributes:
        key (str): its name (a key of `summary.QUANTITIES`).
        measured_by (str): the function (`stats.qualified_name`).
        values (np.ndarray): float64, one per window; NaN outside the averaged windows
            and where the measurement failed.
        value_of_average (float): what the function gave on the average (NaN: nothing).
        long_name (str), reduced_units (str): from QUANTITIES.
    """

    key: str
    measured_by: str
    values: np.ndarray
    value_of_average: float
    long_name: str
    reduced_units: str


@dataclass(frozen=True)
class AveragedContent:
    """What the averaged form of a fields.nc holds beyond the per-window scalars.

    Attributes:
        windows (list[int]): the averaged windows (`steady_windows`).
        mean (xr.Dataset): `steady_mean` of the file: fields and scalars, float64.
        fields (list[str]): the averaged fields (a window and a z or y dim), in file order.
        standard_error (dict[str, np.ndarray]): per field, float64, dims of `mean[name]`.
        per_window (list[PerWindow]): the per-window measurements, in measurement order.
    """

    windows: list[int]
    mean: xr.Dataset
    fields: list[str]
    standard_error: dict
    per_window: list


def field_names(ds: xr.Dataset, field_dims=("z", "y")) -> list[str]:
    """The variables of `ds` with a `window` and a z or y dimension, in file order."""
    return [n for n, v in ds.data_vars.items() if "window" in v.dims and any(d in v.dims for d in field_dims)]


def standard_error(var: xr.DataArray, idx: list[int]) -> np.ndarray:
    """std(ddof=1) / sqrt(n) over windows `idx` of `var`, node by node, over the windows
    where the node is finite; NaN where fewer than two are (float64, `window` dropped)."""
    a = np.moveaxis(np.asarray(var.isel(window=idx).values, dtype=float), var.dims.index("window"), 0)
    good = np.isfinite(a)
    n = good.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(good, a, 0.0).sum(axis=0) / n
        ss = (np.where(good, a - mean, 0.0) ** 2).sum(axis=0)
        se = np.sqrt(ss / (n - 1)) / np.sqrt(n)
    return np.where(n >= 2, se, np.nan)


def averaged_content(ds: xr.Dataset, skip=()) -> AveragedContent:
    """The averaged form's content of fields.nc `ds` (loaded as the analysis loads it,
    `_common.open_netcdf`), not itself averaged; fields named in `skip` get no standard
    error (the lean form's unread kinetic stress)."""
    idx = steady_windows(ds)
    mean = steady_mean(ds)
    fields = field_names(ds)
    se = {n: standard_error(ds[n], idx) for n in fields if n not in skip}
    per: list[PerWindow] = []
    n = ds.sizes["window"]
    for func in PER_WINDOW_MEASUREMENTS:
        on_mean = func(mean)
        rows = per_window_values(func, ds, idx)
        keys = dict.fromkeys([*on_mean, *(k for r in rows for k in r)])  # the average's first, in order
        for k in keys:
            values = np.full(n, np.nan)
            for i, r in zip(idx, rows):
                if k in r:
                    values[i] = float(r[k])
            long_name, unit = QUANTITIES.get(k) or getattr(func, "QUANTITIES", {}).get(k, (k, "1"))
            per.append(PerWindow(key=k, measured_by=qualified_name(func), values=values,
                                 value_of_average=float(on_mean.get(k, np.nan)),
                                 long_name=long_name, reduced_units=unit))
    return AveragedContent(windows=idx, mean=mean, fields=fields, standard_error=se, per_window=per)
