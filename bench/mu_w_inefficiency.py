"""Is the kinetic energy's correlation the right floor for mu_w's error? (issue 37, item 2)

`run.until = "error"` and the report floor every windowed observable's statistical
inefficiency by the kinetic energy's, in windows (`analysis.stats.window_inefficiency`).
For each run directory or committed point with at least MIN_WINDOWS steady windows of
mu_w, this prints mu_w's own g from its window series, the kinetic energy's g in windows,
the error of mu_w's mean that each predicts, and the scatter of the means of independent
blocks of 2, 4 and 8 windows (the error the data show). Where the time series has the
per-sample wall forces (runs made since they exist), mu_w's g from them too
(`analysis.stats.wall_friction_inefficiency`).

    .venv/bin/python bench/mu_w_inefficiency.py results/library-example/drop-21.5 RUNS/library-example/library-21.5
    .venv/bin/python bench/mu_w_inefficiency.py --samples RUNS/launch/map/theta=16_U0=8_random_seed=1

--samples: for a run whose time series has the per-sample wall forces, the correlation
times [sqrt(D/g)] (g x the sample spacing) of mu_w per sample and of the kinetic energy
over the samples that have them, whatever the windows.

No LAMMPS; a few seconds. Results: bench/results/mu-w-inefficiency.txt.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analysis._common import steady_windows  # noqa: E402
from analysis.stats import (statistical_inefficiency, wall_friction_inefficiency,  # noqa: E402
                            wall_friction_influence, window_inefficiency)

MIN_WINDOWS = 16


def report(d: Path) -> str | None:
    f = d / "fields.nc"
    if not f.is_file():
        return None
    with xr.open_dataset(f) as ds:
        ds = ds.load()
    if ds.sizes.get("window", 0) == 0 or "wall_friction" not in ds:
        return None
    ts_path = d / "timeseries.nc"
    ts = xr.open_dataset(ts_path).load() if ts_path.is_file() else None
    idx = steady_windows(ds)
    mu = ds["wall_friction"].values[idx]
    mu = mu[np.isfinite(mu)]
    if mu.size < MIN_WINDOWS:
        return None
    length = float(np.median(ds["window_end"].values - ds["window_start"].values))
    sd, n = float(mu.std(ddof=1)), mu.size
    g_mu = max(1.0, float(statistical_inefficiency(mu)))
    g_ke = window_inefficiency(ds, ts)
    g_fast = wall_friction_inefficiency(ds, ts)
    lines = [f"{d}: {n} steady windows of {length:g} with mu_w, mean {mu.mean():.4f}, sd per window {sd:.4f}",
             f"  g in windows: mu_w's own (window series) {g_mu:.2f}, the kinetic energy's {g_ke:.2f}, "
             f"mu_w's from the per-sample wall forces "
             + ("(not in this time series)" if g_fast is None else f"{g_fast:.2f}"),
             f"  predicted error of the mean: naive {sd / math.sqrt(n):.4f}, own g {sd * math.sqrt(g_mu / n):.4f}, "
             f"kinetic energy's g {sd * math.sqrt(max(g_ke, 1.0) / n):.4f}"]
    blocks = []
    for b in (2, 4, 8):
        k = n // b
        if k >= 3:
            m = mu[:k * b].reshape(k, b).mean(axis=1)
            blocks.append(f"blocks of {b}: {k} blocks, {m.std(ddof=1) / math.sqrt(k):.4f}")
    lines.append("  scatter of independent block means (error of the whole mean): " + "; ".join(blocks))
    return "\n".join(lines)


def samples(d: Path) -> str:
    ts_path = d / "timeseries.nc"
    if not ts_path.is_file():
        return f"{d}: no timeseries.nc"
    with xr.open_dataset(ts_path) as ts:
        ts = ts.load()
    if "wall_normal_force" not in ts:
        return f"{d}: no per-sample wall forces in its time series (made before session 32)"
    fn, fx, fz = (ts[c].values for c in ("wall_normal_force", "wall_shear_force_x", "wall_shear_force_z"))
    t, ke = ts["t"].values, ts["kinetic_energy"].values
    m = np.isfinite(fn) & (fn > 0)
    if m.sum() < 100:
        return f"{d}: {int(m.sum())} samples with wall forces, fewer than 100"
    mu = wall_friction_influence(fn[m], fx[m], fz[m])
    sp = float(np.median(np.diff(t[m])))
    return (f"{d}: {int(m.sum())} samples with wall forces, t = {t[m][0]:.0f}-{t[m][-1]:.0f}, spacing {sp:.3g}: "
            f"correlation time mu_w (its estimator's influence series) {statistical_inefficiency(mu) * sp:.2g}, kinetic energy "
            f"{statistical_inefficiency(ke[m]) * sp:.3g} [sqrt(D/g)]; mu_w of the span "
            f"{np.hypot(fx[m].mean(), fz[m].mean()) / fn[m].mean():.3f}, KE {ke[m].mean():.3g}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", nargs="+", type=Path)
    ap.add_argument("--samples", action="store_true", help="the per-sample correlation times instead")
    args = ap.parse_args(argv)
    for d in args.dirs:
        if args.samples:
            print(samples(d))
            continue
        out = report(d)
        print(out if out else f"{d}: fewer than {MIN_WINDOWS} steady windows with mu_w, skipped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
