"""Two runs of one scene from the same drop, compared at equal times: the kinetic energy
per bin of time, their ratio, and the time lag that best maps the candidate's history
onto the reference's (issue 10: does a cheaper level follow the paper's settings on the
way to its steady state, or land elsewhere?).

    .venv/bin/python bench/equal_time.py REFERENCE_RUN CANDIDATE_RUN [--bin 50] [--from 300]

REFERENCE_RUN and CANDIDATE_RUN are run directories or exports with a timeseries.nc on
the same clock (both from the drop). For each bin it prints both bin means and
candidate / reference; then, for lags 0, 25, ..., 300 sqrt(D/g), the rms of
ln(reference(t) / candidate(t - lag)) over the reference's bins from `--from` on: the
lag with the smallest rms is how far the candidate runs ahead (a positive lag) on the
common path, and that rms is how closely it follows it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def bin_means(t: np.ndarray, ke: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """(bin centres, bin means) of `ke` over complete bins [k width, (k+1) width)."""
    edges = np.arange(0.0, t[-1] - width + 1e-9, width)
    means = np.array([ke[(t >= a) & (t < a + width)].mean() for a in edges])
    return edges + 0.5 * width, means


def best_lag(ref: tuple[np.ndarray, np.ndarray], cand: tuple[np.ndarray, np.ndarray],
             t_from: float, lags=np.arange(0.0, 301.0, 25.0)) -> list[tuple[float, float]]:
    """[(lag, rms of ln(ref(t) / cand(t - lag)))] over the reference's bins t >= t_from
    (candidate interpolated between its bin centres; bins outside it left out)."""
    tr, kr = ref
    tc, kc = cand
    out = []
    for lag in lags:
        sel = (tr >= t_from) & (tr - lag >= tc[0]) & (tr - lag <= tc[-1])
        if sel.sum() < 2:
            out.append((float(lag), float("nan")))
            continue
        k = np.interp(tr[sel] - lag, tc, kc)
        out.append((float(lag), float(np.sqrt(np.mean(np.log(kr[sel] / k) ** 2)))))
    return out


def main(argv=None) -> int:
    import xarray as xr

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("reference")
    ap.add_argument("candidate")
    ap.add_argument("--bin", type=float, default=50.0, help="bin width [sqrt(D/g)]")
    ap.add_argument("--from", dest="t_from", type=float, default=300.0,
                    help="lag fit from this reference time on [sqrt(D/g)]")
    a = ap.parse_args(argv)
    series = []
    for d in (a.reference, a.candidate):
        with xr.open_dataset(Path(d) / "timeseries.nc") as ts:
            series.append((np.asarray(ts["t"].values, float), np.asarray(ts["kinetic_energy"].values, float)))
    ref, cand = (bin_means(t, k, a.bin) for t, k in series)
    print(f"reference {a.reference} (to t = {series[0][0][-1]:.1f}), candidate {a.candidate} "
          f"(to t = {series[1][0][-1]:.1f}); kinetic energy per grain [m g D], bins of {a.bin:g}")
    print(f"{'t':>8} {'reference':>10} {'candidate':>10} {'ratio':>7}")
    n = min(ref[0].size, cand[0].size)
    for i in range(max(ref[0].size, cand[0].size)):
        r = f"{ref[1][i]:10.3f}" if i < ref[0].size else " " * 10
        c = f"{cand[1][i]:10.3f}" if i < cand[0].size else " " * 10
        q = f"{cand[1][i] / ref[1][i]:7.3f}" if i < n else ""
        centre = (ref if i < ref[0].size else cand)[0][i]
        print(f"{centre:8.1f} {r} {c} {q}")
    lags = best_lag(ref, cand, a.t_from)
    print(f"\nlag of the candidate [sqrt(D/g)] and rms of ln(reference / candidate shifted), "
          f"reference bins from t = {a.t_from:g}:")
    for lag, rms in lags:
        print(f"{lag:6.0f} {rms:7.3f}")
    good = [x for x in lags if np.isfinite(x[1])]
    if good:
        lag, rms = min(good, key=lambda x: x[1])
        print(f"best: the candidate runs {lag:g} ahead, following the reference within "
              f"{100 * (np.exp(rms) - 1):.0f} % (rms)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
