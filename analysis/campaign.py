"""The whole campaign in one table, across sweep directories (`chute campaign`).

    chute campaign DIR [DIR ...] [--out TABLE.md]

A campaign spreads over several sweep directories: the paper's settings from the drop,
a cheaper level, the fast-forward (the paper's settings started from the cheaper
level's state), angle continuations. `chute report` compares one directory with the
paper; this puts every run of all of them side by side, one row per run, sorted by
angle: its numerics (run_info.json's `fidelity_level`), where it started, its outcome and
regime, the time to steady and the averaged time, the main steady observables with
their errors (`analysis.summary.measure_run`, over each run's own steady windows) beside
Table II's global wall friction, and its cost: the CPU hours it received and, for a run
started from another, with the runs it started from (`analysis.compare.cost_chain`).

A run that has not closed an averaging window yet has only its time series: the row
gives its kinetic energy over the last 10 sqrt(D/g) and leaves the fields empty.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ._common import read_start_source
from .compare import _total, cost_chain
from .report import load_targets
from .summary import RunData, find_runs, load_run, measure_run, run_cpu_hours

#: (estimate key, column header, digits) of the steady observables in the table
COLUMNS = (("kinetic_energy", "KE [m g D]", 4), ("wall_friction", "wall friction", 3),
           ("H_p", "H_p [D]", 3), ("nu_bar", "bulk ν", 3), ("V_s_measured", "V_s [√(gD)]", 3),
           ("mean_inertial_number", "<I>", 3), ("bagnold_max_relative_error", "Bagnold worst", 2),
           ("surface_curvature", "surface [D]", 2))


def _level(run: RunData) -> str:
    """run_info.json's `fidelity_level` (written by chute run and chute sweep --export)."""
    return str(run.info.get("fidelity_level", "?"))


def _start(run: RunData) -> str:
    """'drop', or the directory (last two parts) and time it started from."""
    rec = read_start_source(run.path)
    if rec is not None:
        return f"{_run_of(Path(rec['directory']))} at t = {rec['time']:g}"
    txt = run.path / "started_from.txt"
    if txt.is_file():
        return _run_of(Path(txt.read_text().strip()))
    return "drop"


def _run_of(path: Path) -> str:
    """SWEEP/POINT of a run directory, its checkpoint or its compact state."""
    if path.parent.name == "checkpoints":
        path = path.parent.parent
    elif path.suffix == ".npz":
        path = path.parent
    return "/".join(path.parts[-2:])


def _fmt(est, digits: int) -> str:
    if est is None or not np.isfinite(est.value):
        return ""
    v = f"{est.value:.{digits}g}"
    return f"{v} ± {est.error:.2g}" if np.isfinite(est.error) else f"{v} (one window)"


def _last_ke(run: RunData) -> str:
    ts = run.timeseries
    if ts is None or "kinetic_energy" not in ts or ts["kinetic_energy"].size == 0:
        return ""
    t = np.asarray(ts["t"].values, dtype=float)
    ke = np.asarray(ts["kinetic_energy"].values, dtype=float)
    return f"{ke[t >= t[-1] - 10.0].mean():.4g} (last 10, t = {t[-1]:.0f})"


def scene_differences(run, setup: dict) -> list[str]:
    """How a run's channel differs from the paper's (targets [setup]: W, L, holdup, side
    walls, flat base): Table II's wall friction is of that channel only."""
    ch = run.scene.get("channel", {}) if isinstance(run.scene, dict) else {}
    out = []
    for key, name in (("W", "W"), ("L", "L"), ("mass_holdup", "holdup")):
        v = ch.get(key)
        if v is not None and abs(float(v) - float(setup[key])) > 1e-9:
            out.append(f"{name} {float(v):g}")
    if ch.get("side_walls", True) is False:
        out.append("periodic y")
    if ch.get("base", "flat") != "flat":
        out.append(f"{ch.get('base')} base")
    return out


def campaign_rows(dirs: Sequence[str | Path]) -> list[dict]:
    """One dict per run directory found under `dirs` (strings ready for the table)."""
    all_targets = load_targets()
    targets, setup = all_targets["walls"], all_targets["setup"]
    table2 = dict(zip(targets["theta_deg"], targets["global_wall_friction"]))
    rows = []
    for d in dirs:
        for path in find_runs(d):
            run = load_run(path)
            row = {"theta": run.theta_deg, "run": f"{Path(d).name}/{path.name}",
                   "level": _level(run), "start": _start(run),
                   "state": "complete" if (path / "complete.json").is_file() else "partial",
                   "outcome": str(run.attr("outcome", run.info.get("outcome", "?")))}
            # without fields (stopped at rest before any window) the time series still
            # tells an arrest (analysis.regimes.classify_arrest)
            s = measure_run(run)
            est, regime = s.estimates, s.regime or ""
            row["regime"] = regime
            for key, _, digits in COLUMNS:
                row[key] = _fmt(est.get(key), digits)
            if not row["kinetic_energy"]:
                row["kinetic_energy"] = _last_ke(run)
            for key in ("time_to_steady", "averaging_time"):
                e = est.get(key)
                row[key] = "" if e is None or not np.isfinite(e.value) else f"{e.value:.0f}"
            paper = table2.get(int(round(run.theta_deg)))
            other = scene_differences(run, setup)
            if other:  # Table II is the paper's channel's: not this one's
                row["table_II"] = f"— ({', '.join(other)})"
            else:
                row["table_II"] = "" if paper is None else f"{paper:g}"
            own = run_cpu_hours(run)
            row["cpu_h"] = "" if own is None else f"{own:.2f}"
            total = _total(cost_chain(run))
            row["cpu_h_chain"] = "" if not np.isfinite(total) else f"{total:.2f}"
            rows.append(row)
    return sorted(rows, key=lambda r: (r["theta"], r["level"] != "paper", r["run"]))


def campaign_table(rows: list[dict]) -> str:
    """The markdown table of `campaign_rows`."""
    head = (["θ [deg]", "run", "level", "started from", "state", "outcome", "regime",
             "time to steady", "averaged"] + [h for _, h, _ in COLUMNS][:2] + ["Table II"]
            + [h for _, h, _ in COLUMNS][2:] + ["CPU-h", "CPU-h with its start"])
    keys = (["theta", "run", "level", "start", "state", "outcome", "regime", "time_to_steady",
             "averaging_time"] + [k for k, _, _ in COLUMNS][:2] + ["table_II"]
            + [k for k, _, _ in COLUMNS][2:] + ["cpu_h", "cpu_h_chain"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [f"{r['theta']:g}" if k == "theta" else (f"`{r[k]}`" if k == "run" else str(r[k]))
                 for k in keys]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="chute campaign", description=(
        "One table of every run of several sweep directories (exports or run directories): "
        "numerics, start, outcome, regime, time to steady, steady observables, cost."))
    ap.add_argument("dirs", nargs="+", type=Path, help="sweep directories (or run directories)")
    ap.add_argument("--out", type=Path, default=None, help="write the table to this file too")
    args = ap.parse_args(argv)
    try:
        rows = campaign_rows(args.dirs)
    except FileNotFoundError as exc:
        print(f"chute campaign: {exc}", file=sys.stderr)
        return 2
    if not rows:
        print(f"chute campaign: no run directory (fields.nc or timeseries.nc) under "
              f"{', '.join(map(str, args.dirs))}", file=sys.stderr)
        return 2
    text = campaign_table(rows)
    own = [float(r["cpu_h"]) for r in rows if r["cpu_h"]]
    text += (f"\nCPU hours received by these {len(rows)} runs: {sum(own):.2f}"
             + (f" ({len(rows) - len(own)} without a recorded cost)" if len(own) < len(rows) else "")
             + ". \"With its start\" adds the runs a `--start-from` run started from.\n")
    if args.out is not None:
        args.out.write_text(text)
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
