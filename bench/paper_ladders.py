"""Compile the paper-scale fidelity ladders into bench/results/: per angle the netCDF,
the cost/accuracy chart and the Markdown table, and one figure with both angles.

    .venv/bin/python bench/paper_ladders.py [--runs /root/chute-runs]

Expects the ladder directories written by (see inputs/fidelity/README.md):

    chute fidelity inputs/brodu2013/reference.toml --set channel.theta_deg=16 \\
        --out RUNS/ladder16 --start-from RUNS/ref16/checkpoints/restart.500000 \\
        --settle 10 --measure 50 --windows 5 --levels ...
    (the same at 21 deg from RUNS/ref21/checkpoints/restart.1000000 into RUNS/ladder21)

and, when present, RUNS/ladder21-stiff (the k_n = 3.35e6 check, compared over t = 0-10).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


#: scene class of each reference angle: name and `applies` criteria (rules.toml)
CLASSES = {16: ("unidirectional", {"side_walls": True, "W_min": 40.0, "theta_min": 14.0,
                                   "theta_max": 18.0}),
           21: ("convective", {"side_walls": True, "W_min": 40.0, "theta_min": 18.0})}


def main(argv=None) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import xarray as xr

    from analysis.fidelity import markdown_table, plot_chart, rules_entry, write_ladder

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=Path, default=Path("/root/chute-runs"))
    ap.add_argument("--rules", action="store_true",
                    help="also write each angle's rules.toml entry to DIR/rules-entry.toml")
    a = ap.parse_args(argv)
    out = ROOT / "bench" / "results"
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6), constrained_layout=True, sharey=True)
    for ax, theta in zip(axes, (16, 21)):
        src = a.runs / f"ladder{theta}"
        if not (src / "paper" / "complete.json").exists():
            print(f"{src}: no complete paper level, skipped")
            continue
        nc, png = write_ladder(src)
        dst = out / f"ladder-{theta}deg"
        dst.mkdir(parents=True, exist_ok=True)
        shutil.copy(nc, dst / "fidelity.nc")
        shutil.copy(png, dst / "fidelity.png")
        with xr.open_dataset(nc) as ds:
            (dst / "table.md").write_text(markdown_table(ds))
            plot_chart(ds, ax)
        ax.set_title(f"paper scene, {theta} deg: 50 sqrt(D/g) from a developed flow")
        if a.rules:
            cname, applies = CLASSES[theta]
            start = {16: "t = 50", 21: "t = 100"}[theta]
            text = rules_entry(
                src, cname, applies=applies, ladder=f"bench/results/ladder-{theta}deg/fidelity.nc",
                measured_on=(f"the paper's scene (inputs/brodu2013/reference.toml, 10,287 grains) at "
                             f"{theta} deg, every level from the paper-settings flow at {start} "
                             f"(still accelerating), 10 sqrt(D/g) re-equilibration, then 50 "
                             f"measured in 5 windows; the same developing flow compared over "
                             f"the same span, not a steady state; costs in CPU seconds at skin 0.1"))
            (dst / "rules-entry.toml").write_text(text)
        print(f"{dst}: {', '.join(p.name for p in sorted(dst.iterdir()))}")
    fig.savefig(out / "fidelity-paper-scale.png", dpi=120)
    print(f"wrote {out / 'fidelity-paper-scale.png'}")
    stiff = a.runs / "ladder21-stiff"
    if (stiff / "kn3p35e6" / "fields.nc").exists():
        nc, _ = write_ladder(stiff, span=(0.0, 10.0), include_incomplete=True)
        dst = out / "ladder-21deg-stiff"
        dst.mkdir(parents=True, exist_ok=True)
        shutil.copy(nc, dst / "fidelity.nc")
        with xr.open_dataset(nc) as ds:
            (dst / "table.md").write_text(markdown_table(ds))
        print(f"{dst}: table.md, fidelity.nc (compared over t = 0-10)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
