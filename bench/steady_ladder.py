"""A fidelity ladder of STEADY states: the paper's settings against cheaper levels, each
in its own steady state, from committed exports (results/), into bench/results/.

    .venv/bin/python bench/steady_ladder.py --theta 21 --class convective \\
        --paper results/brodu2013-ff/theta_deg=21 \\
        --level spc10-cal=results/brodu2013-spc10cal-avg/theta_deg=21

Each level is a run directory (or export point) whose steady windows (`steady_since`)
hold its steady state: the paper level is verification (b), the paper's settings from the
cheap level's steady state until steady again, then 5 windows of 100; a cheap level is its
own steady state averaged the same way. The ladder directory gets relative symlinks to
them, `fidelity.nc` / `fidelity.png` / `table.md` (`analysis.fidelity`), and
`rules-entry.toml`: the `[classes.CLASS.steady]` table for inputs/fidelity/rules.toml, so
that what `chute run` prints about the level is true of the steady state it reaches.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    from analysis.fidelity import FAITHFUL, markdown_table, rules_entry, write_ladder
    import xarray as xr

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--theta", type=float, required=True)
    ap.add_argument("--class", dest="cls", required=True, help="scene class of rules.toml")
    ap.add_argument("--paper", required=True, help="the paper-settings steady run")
    ap.add_argument("--level", action="append", default=[], metavar="NAME=DIR", required=True)
    ap.add_argument("--out", help="ladder directory (default bench/results/steady-ladder-<theta>deg)")
    ap.add_argument("--tol", type=float, default=0.03)
    # steady-state observables only: time_to_steady is about the transient (and for the
    # paper level, started from the cheap level's state, a re-equilibration time)
    ap.add_argument("--observables", default="kinetic_energy,packing_fraction,wall_friction,"
                    "H_p,V_s,inertial_number")
    a = ap.parse_args(argv)
    out = Path(a.out or ROOT / "bench" / "results" / f"steady-ladder-{a.theta:g}deg")
    out.mkdir(parents=True, exist_ok=True)
    links = {FAITHFUL: Path(a.paper)}
    for spec in a.level:
        name, _, d = spec.partition("=")
        links[name] = Path(d)
    for name, d in links.items():
        if not (d / "fields.nc").is_file() or not (d / "complete.json").is_file():
            raise SystemExit(f"steady_ladder: {d} is not a complete run with fields.nc")
        link = out / name
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(os.path.relpath(d.resolve(), out.resolve()))
    nc, png = write_ladder(out)
    with xr.open_dataset(nc) as ds:
        table = markdown_table(ds, a.observables.split(","))
    (out / "table.md").write_text(table + "\n")
    measured_on = (f"the paper's scene at {a.theta:g} deg in steady state: the paper's settings "
                   f"({links[FAITHFUL]}) against " + ", ".join(
                       f"{n} ({d})" for n, d in links.items() if n != FAITHFUL)
                   + ", each averaged over its steady windows")
    entry = rules_entry(out, a.cls, applies=None, measured_on=measured_on, measured_state="steady",
                        tol=a.tol, observables=a.observables.split(","), ladder=os.path.relpath(nc.resolve(), ROOT), table=f"classes.{a.cls}.steady")
    (out / "rules-entry.toml").write_text(entry)
    print(table)
    print()
    print(entry)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
