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


START = {16: ("RUNS/ref16/checkpoints/restart.500000", 50),
         21: ("RUNS/ref21/checkpoints/restart.1000000", 100)}

README = """# Fidelity ladder on the paper's scene at {theta} deg

Written by `bench/paper_ladders.py` from the ladder run by

```
chute fidelity inputs/brodu2013/reference.toml --set channel.theta_deg={theta} \\
    --out RUNS/ladder{theta} --start-from {start[0]} \\
    --settle 10 --measure 50 --windows 5 --quiet \\
    --levels kn5e3-spc25.toml kn5e3.toml spc10.toml kn2e4.toml spc25.toml kn5e4.toml hooke.toml
```

(RUNS = /root/chute-runs; level files in `inputs/fidelity/`.) The scene is the paper's
(Table I, Sec. IV A: 10,287 grains, L = 20 D, W = 68 D, holdup 4, flat frictional base and
walls). Every level starts from the same state: the paper-settings run at t = {start[1]}
sqrt(D/g) after the drop, a flow still accelerating. Each level re-equilibrates its
contacts for 10 sqrt(D/g) with its own model (a contact lasts 5e-3 to 2e-2), then is
measured over the next 50 in 5 windows of 10. So the ladder compares the **same
developing flow over the same 50 sqrt(D/g)**, not steady states: a steady state at this
scale needs thousands of D travelled (paper Fig. 5), hours of CPU per level.

Errors: relative difference from the paper level in %, ± its standard error (block
averages over the 5 windows; the kinetic energy from the time series, its error taken
about the shared linear trend). Samples come every 1,000 of each level's own steps: every
0.1 sqrt(D/g) at the paper's dt, every 1.26 at kn5e3-spc25, so cheap levels average fewer
samples. One realisation per
level: the spread of the trend between realisations is not measured. Costs: CPU seconds
received per sqrt(D/g) on one rank (the host stole 5-55 % of the CPUs; wall time would
overstate it), all at skin 0.1 D (the automatic skin now gives the cheap levels another
15-20 %, `bench/README.md` section 6).

{table}
"""

STIFF_README = """# k_n = 3.35e6 (the paper's material value) against k_n = 2e5, at 21 deg

```
chute fidelity inputs/brodu2013/reference.toml --set channel.theta_deg=21 \\
    --out RUNS/ladder21-stiff --start-from RUNS/ref21/checkpoints/restart.1000000 \\
    --settle 10 --measure 10 --windows 2 --levels inputs/fidelity/kn3p35e6.toml
python -m analysis.fidelity RUNS/ladder21-stiff --span 0,10 --include-incomplete
```

`paper` is a link to the paper level of `RUNS/ladder21` (same start, the flow at t = 100).
The stiff level (dt = 2.44e-5 following the contact time, 49.7 steps per contact) ran
10 sqrt(D/g) from the same state and was stopped there (it costs ~4x the paper level); both
are compared over t = 0-10 (the paper level's first window, the stiff level's two windows
of 5). Where the paper level has one window, its standard error is unknown (nan).

{table}
"""

#: scene class of each reference angle: name and `applies` criteria (rules.toml). The
#: boundary is 20 deg: spc10-cal 18 and 19 deg ended steady unidirectional flows and 20-23
#: convective ones (results/brodu2013-spc10cal/theta_deg=18, 19, 20); the paper's rolls
#: start at 19
CLASSES = {16: ("unidirectional", {"side_walls": True, "W_min": 40.0, "theta_min": 14.0,
                                   "theta_max": 20.0}),
           21: ("convective", {"side_walls": True, "W_min": 40.0, "theta_min": 20.0})}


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
    ap.add_argument("--write-rules", action="store_true",
                    help="rewrite inputs/fidelity/rules.toml from every measured ladder "
                         "(mini-ladder, arrest13, ladder16, ladder21 under --runs)")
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
            table = markdown_table(ds)
            (dst / "table.md").write_text(table)
            (dst / "README.md").write_text(README.format(theta=theta, start=START[theta],
                                                         table=table))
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
                             f"the same span, not a steady state; costs in CPU seconds at skin 0.1"),
                measured_state="transient")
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
            table = markdown_table(ds)
            (dst / "table.md").write_text(table)
            (dst / "README.md").write_text(STIFF_README.format(table=table))
        print(f"{dst}: table.md, fidelity.nc (compared over t = 0-10)")
    if a.write_rules:
        write_rules(a.runs)
    return 0


RULES_HEADER = """# Measured fidelity rules: the default fidelity of each scene class, and what each cheaper
# level costs in accuracy there. Written by `bench/paper_ladders.py --write-rules` from the
# `chute fidelity` ladders (each entry by `python -m analysis.fidelity LADDER --rules CLASS`),
# quoting their fidelity.nc (tests/test_fidelity_rules.py checks the numbers).
#
# The rule: a level passes when each observable of `observables` is within `tolerance`
# (relative, point estimate) of the paper-settings level AND its `match` labels (outcome,
# regime) are the paper level's; the class default is the cheapest passing level, else
# "paper". `relaxed` names the cheapest level at 5 % and 10 %. Each difference comes with
# its standard error in the ladder (`why` and `worst` quote both): a difference below its
# noise is not an effect.
#
# `applies` selects the scenes a class covers (first match wins): side_walls, W_min <= W <
# W_max [D], theta_min <= theta < theta_max [deg]; a flat base and mass holdup 4 unless it
# says otherwise (`base`, `holdup_min`/`holdup_max`: every ladder was measured so).
# `chute run` prints the class, its default and, for the scene's numerics, the matching
# level's measured error. A scene in no class (periodic y, a bumpy base, another holdup)
# gets "not measured": nothing is claimed for it.

"""


def write_rules(runs: Path) -> None:
    from analysis.fidelity import rules_entry

    parts = [RULES_HEADER]
    parts.append(rules_entry(
        runs / "mini-ladder", "narrow_channel",
        applies={"side_walls": True, "W_max": 40.0, "theta_min": 14.0},
        ladder="bench/results/mini-ladder-18p5deg/fidelity.nc",
        measured_on=("inputs/ladder/mini-reference.toml (W = 16 D, L = 10 D, 1,210 grains, 18.5 "
                     "deg: creeping just above its arrest threshold), from a flow developed for "
                     "100 sqrt(D/g) at the paper's settings, 20 sqrt(D/g) re-equilibration, 100 "
                     "measured in 5 windows; costs wall x ranks on a shared machine"),
        measured_state="transient"))
    parts.append(rules_entry(
        runs / "arrest13", "arrest_check", applies={"side_walls": True, "theta_max": 14.0},
        ladder="bench/results/arrest-13deg/fidelity.nc",
        observables=["time_to_arrest", "packing_fraction", "H_p"], match=("outcome",),
        measured_on=("inputs/ladder/mini-reference.toml at 13 deg (W = 16 D, L = 10 D, 1,210 "
                     "grains), below the paper's theta_min = 14: each level from the dropped "
                     "assembly until found arrested; every level, down to kn5e3-spc25 at 10.8x "
                     "cheaper, gives the verdict arrested; measured at W = 16 D only"),
        measured_state="arrest"))
    for theta in (16, 21):
        cname, applies = CLASSES[theta]
        parts.append(rules_entry(
            runs / f"ladder{theta}", cname, applies=applies,
            ladder=f"bench/results/ladder-{theta}deg/fidelity.nc",
            measured_on=(f"the paper's scene (10,287 grains) at {theta} deg, every level from the "
                         f"paper-settings flow at t = {START[theta][1]} (still accelerating), 10 "
                         f"sqrt(D/g) re-equilibration, then 50 measured in 5 windows: the same "
                         f"developing flow over the same span, not a steady state; CPU-second "
                         f"costs at skin 0.1"),
            measured_state="transient"))
    out = ROOT / "inputs" / "fidelity" / "rules.toml"
    out.write_text("\n".join(parts))
    print(f"wrote {out}")


if __name__ == "__main__":
    raise SystemExit(main())
