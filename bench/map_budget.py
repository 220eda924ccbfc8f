"""The CPU budget of the (theta, holdup) map of issue 41 (docs/phase-diagram.md, "Planning
the map"), from measurements already committed; it runs no simulation.

    .venv/bin/python bench/map_budget.py          # prints the markdown table of the doc

The model: CPU-s per sqrt(D/g) of a level at holdup H = its cost at H = 4 (the paper's
10,287 grains) x (N(H) / 10,287)^b, with
- b, the exponent of a least-squares fit in log-log of the spc10-cal costs against the
  grain count in bench/results/holdup-cost/results.json (holdups 2-20 at 30 deg: flowing
  piles, every measurement contended, 0.33-0.41 of a core);
- the cost at H = 4 of each level from bench/results/cost-idle/run*.json (the committed 16
  and 21 deg states, one rank, campaign paused): "low" the smallest of the four
  measurements (two states x two invocations), "plan" the largest (the VM's clock moved
  1.8x between the invocations; the campaign's own contended runs at H = 4 cost 1.9-3.0
  CPU-s per sqrt(D/g) at spc10-cal in most of them, up to 5.6, results/*/run_info.json);
- N(H) the grain count of inputs/brodu2015/map-base.toml at that holdup;
- a point's simulated time T = its time to steady from the drop + the 500 of average:
  T_TYPICAL with the median time to steady of the 2013 flat-base runs from the drop
  (MEDIAN_SOURCES, read from results/), T_CAP the ceiling run.duration.
Not in the model: the neighbour-list rebuilds of the fast flows (a grain moving v dt per
step rebuilds the list every skin / (2 v dt) steps, so the steady cost per step of a
40-45 deg flow may exceed the 16-21 deg states'); the corners' run_info.json measure it.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

HOLDUPS = (2, 4, 6, 8, 10, 12)
THETAS = (20, 25, 30, 35, 40, 45)
LEVELS = ("spc10-cal", "paper")
N_REF = 10_287  # grains at H = 4
AVERAGE = 500.0
#: the 2013 flat-base runs from the drop (W = 68, L = 20, H 1-4, the reference's contact
#: law and base) that reached a steady state: their fields.nc attribute steady_since (the
#: time the detector fired) gives the typical time to steady
MEDIAN_SOURCES = (
    "brodu2013-holdup/mass_holdup=1", "brodu2013-holdup/mass_holdup=3",
    "brodu2013-spc10cal/theta_deg=15", "brodu2013-spc10cal/theta_deg=16",
    "brodu2013-spc10cal/theta_deg=17", "brodu2013-spc10cal/theta_deg=21",
    "brodu2013-spc10cal-drop/theta_deg=18", "brodu2013-spc10cal-drop/theta_deg=19",
    "brodu2013-spc10cal-drop/theta_deg=22", "brodu2013/theta_deg=16", "brodu2013/theta_deg=21",
)


def steady_since(point: str) -> float:
    import xarray as xr

    with xr.open_dataset(ROOT / "results" / point / "fields.nc") as ds:
        return float(ds.attrs["steady_since"])


T_CAP = 3000.0
#: the corners of inputs/brodu2015/campaign/corners.toml, (theta, holdup)
CORNERS = ((20, 12), (40, 6), (40, 2))


def exponent() -> float:
    rows = json.loads((ROOT / "bench/results/holdup-cost/results.json").read_text())["rows"]
    spc = [r for r in rows if r["level"] == "spc10-cal"]
    n = np.log([r["n_grains"] for r in spc])
    c = np.log([r["cpu_s_per_time"] for r in spc])
    return float(np.polyfit(n, c, 1)[0])


def level_costs() -> dict[str, tuple[float, float]]:
    """{level: (low, plan)} CPU-s per sqrt(D/g) at H = 4."""
    vals: dict[str, list[float]] = {}
    for f in sorted((ROOT / "bench/results/cost-idle").glob("run*.json")):
        data = json.loads(f.read_text())
        for key, levels in data.items():
            if not key.endswith(":levels"):
                continue
            for name, m in levels.items():
                vals.setdefault(name, []).append(m["cpu_per_step"] / m["dt"])
    return {k: (min(v), max(v)) for k, v in vals.items()}


def grains(h: float) -> int:
    from study.scene import load_scene

    return load_scene(ROOT / "inputs/brodu2015/map-base.toml", [f"channel.mass_holdup={h}"]).n_grains


def main() -> int:
    since = [steady_since(p) for p in MEDIAN_SOURCES]
    T_STEADY = float(np.median(since))
    T_TYPICAL = T_STEADY + AVERAGE
    b = exponent()
    cost = level_costs()
    n = {h: grains(h) for h in HOLDUPS}
    per = {}  # (level, h) -> (low cost, plan cost) per sqrt(D/g)
    for lv in LEVELS:
        for h in HOLDUPS:
            f = (n[h] / N_REF) ** b
            per[lv, h] = (cost[lv][0] * f, cost[lv][1] * f)
    hours = lambda c, t: c * t / 3600.0  # noqa: E731
    out = [f"Exponent b = {b:.2f} (bench/results/holdup-cost); time to steady from the drop in the "
           f"{len(since)} 2013 runs: median {T_STEADY:.0f}, range {min(since):.0f}-{max(since):.0f}; "
           f"T_typical = {T_STEADY:.0f} + {AVERAGE:.0f} = {T_TYPICAL:.0f}, T_cap = {T_CAP:.0f} sqrt(D/g).", "",
           "| holdup | grains | level | CPU-s / sqrt(D/g), low - plan | CPU-h per point, T_typical (low - plan) "
           "| CPU-h per point, T_cap (plan) | 6 angles, T_typical (plan) |",
           "|---|---|---|---|---|---|---|"]
    for h in HOLDUPS:
        for lv in LEVELS:
            lo, hi = per[lv, h]
            out.append(f"| {h} | {n[h]:,} | {lv} | {lo:.2f} - {hi:.2f} | {hours(lo, T_TYPICAL):.2f} - "
                       f"{hours(hi, T_TYPICAL):.2f} | {hours(hi, T_CAP):.1f} | {len(THETAS) * hours(hi, T_TYPICAL):.1f} |")
    out.append("")
    for lv in LEVELS:
        typ = sum(len(THETAS) * hours(per[lv, h][1], T_TYPICAL) for h in HOLDUPS)
        low = sum(len(THETAS) * hours(per[lv, h][0], T_TYPICAL) for h in HOLDUPS)
        cap = sum(len(THETAS) * hours(per[lv, h][1], T_CAP) for h in HOLDUPS)
        out.append(f"- coarse map (36 points) at {lv}: {typ:.0f} CPU-h planned ({low:.0f} low), "
                   f"{cap:.0f} CPU-h if every point ran to the ceiling")
    for lv in LEVELS:
        typ = sum(hours(per[lv, h][1], T_TYPICAL) for _, h in CORNERS)
        low = sum(hours(per[lv, h][0], T_TYPICAL) for _, h in CORNERS)
        cap = sum(hours(per[lv, h][1], T_CAP) for _, h in CORNERS)
        out.append(f"- corners.toml at {lv}: {typ:.1f} CPU-h planned ({low:.1f} low), {cap:.1f} at the ceiling")
    print("\n".join(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
