"""The library of committed steady states, results/library.toml (`chute library`).

    chute library [--theta T] [--level L] [--regime R] [--origin O] [--library FILE]
    chute library --write [--results DIR]

One entry (`[[state]]`) per committed complete run directory whose outcome is a stationary flow
(steady or oscillating) and that holds a compact state (state.npz): where it is, its
channel (W, L, mass holdup, base, side walls, grain-grain friction), its numerics level
(run_info.json `fidelity_level`), its regime (the report's classification,
`analysis.summary.measure_run`; the run's outcome where the classifier has no verdict),
how it was reached (from the drop, or from another run's state: which, and where the
states it descends from began, `analysis.reporting.starts.start_origin`), when it was steady,
the span averaged, its kinetic energy and global wall friction with their errors (the
numbers of the report and the campaign table), and the state file to start from:

    chute run SCENE --start-from library:16        # the nearest state of SCENE's channel to 16 deg
    chute run SCENE --start-from library:nearest   # ... to SCENE's own angle

(`study.workflow.library.pick_state`). Paths are relative to the repository (the parent of the
results directory). `--write` regenerates the file from the committed results (~1 min);
tests/test_library.py checks the committed file is what it writes. A plain `chute
library` lists the file, filtered.

Reporting (analysis.reporting): imports the pure analysis, starts, compare and
study.rundir (for `--write`); the listing loads no more. study reads the file it writes
(`study.workflow.library`) and never imports this module; it must not import study's
engine or workflow.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path

#: outcomes of a run whose state is a flow one can start from
STATIONARY = ("steady", "oscillating")
#: the library's file name, in the results directory
LIBRARY_FILE = "library.toml"
#: significant digits of the measured numbers written (a regeneration on another machine
#: differs in the last bits of fitted values, ~1e-10; the file must not)
DIGITS = 6
#: the directory of the report's selection (symlinks to the best run per angle)
SELECTION = "reproduction"


def default_results() -> Path:
    """results/ of the working directory if there is one, else the checkout's."""
    here = Path("results")
    return here if (here / LIBRARY_FILE).is_file() or here.is_dir() else Path(__file__).resolve().parents[2] / "results"


def _round(x: float | None) -> float | None:
    if x is None or not math.isfinite(x):
        return None
    return float(f"{x:.{DIGITS}g}")


def _rel(path: Path, root: Path) -> str:
    """`path` relative to the repository root `root`, as a posix string."""
    return Path(os.path.relpath(Path(path).absolute(), Path(root).absolute())).as_posix()


def _committed_runs(results: Path) -> list[Path]:
    """Every run directory results/SWEEP/POINT (real directories: the selection's
    symlinks are not runs of their own), sorted."""
    from ..summary import is_run_dir

    out = []
    for sweep in sorted(p for p in results.iterdir() if p.is_dir() and not p.is_symlink()):
        out += sorted(p for p in sweep.iterdir()
                      if p.is_dir() and not p.is_symlink() and is_run_dir(p))
    return out


def library_entries(results: str | Path | None = None) -> list[dict]:
    """The entries of the library of the committed results under `results` (default
    `default_results()`), sorted by (theta_deg, path); each a dict of TOML values (None:
    not known, left out of the file)."""
    from .starts import _level, _run_of, _start, start_origin
    from .compare import start_time
    from .._common import start_source_dir
    from ..summary import load_run, measure_run, steady_windows_span
    from study.rundir import RunDir

    results = Path(results) if results is not None else default_results()
    root = results.parent
    runs = [load_run(p) for p in _committed_runs(results)]
    by_name = {_run_of(r.path): r for r in runs}
    selected = set()
    if (results / SELECTION).is_dir():
        selected = {str(p.resolve()) for p in sorted((results / SELECTION).iterdir()) if p.is_symlink()}
    entries = []
    for run in runs:
        outcome = str(run.attr("outcome", run.info.get("outcome", "")))
        rundir = RunDir(run.path)
        if outcome not in STATIONARY or not rundir.state.is_file() or not rundir.is_complete():
            # a running point's compact state (results/launch-wip) is not a result yet:
            # its outcome is the newest checkpoint's (session 31's snapshot of a run that
            # had stopped too early entered the library as steady)
            continue
        s = measure_run(run)
        ch = run.scene.get("channel", {})
        gg = run.scene.get("material", {}).get("grain_grain", {})
        e = {"path": _rel(run.path, root), "scene": run.scene.get("name", run.info.get("scene")),
             "theta_deg": float(run.theta_deg), "mass_holdup": ch.get("mass_holdup"),
             "base": ch.get("base"), "side_walls": ch.get("side_walls"), "W": ch.get("W"), "L": ch.get("L"),
             "mu_gg": gg.get("mu"), "seed": run.scene.get("numerics", {}).get("seed"),
             "level": _level(run), "outcome": outcome,
             "complete": True,  # only complete points are listed (above)
             "regime": s.regime or outcome, "regime_from": "classification" if s.regime else "outcome",
             "selected": str(run.path.resolve()) in selected}
        if _start(run) == "drop":
            e["reached"] = "drop"
        else:
            src_dir = start_source_dir(run.path)
            e["reached"] = "state"
            if src_dir is not None:
                e["from"] = _rel(src_dir, root)
                src = by_name.get(_run_of(src_dir))
                t = start_time(run, src) if src is not None else None
                e["from_time"] = _round(t)
            else:  # recorded, not committed (a state file made apart, a run elsewhere)
                e["from_record"] = _start(run)
        e["origin"] = start_origin(run, by_name)
        since = run.attr("steady_since")
        try:
            since = float(since)
        except (TypeError, ValueError):
            since = None
        e["steady_since"] = _round(since) if since is not None and since >= 0 else None
        if run.fields is not None:
            e["averaging_time"] = _round(steady_windows_span(run.fields)[0])
        for key, name in (("kinetic_energy", "kinetic_energy"), ("wall_friction", "mu_w")):
            est = s.estimates.get(key)
            if est is not None:
                e[name], e[f"{name}_error"] = _round(est.value), _round(est.error)
        e["state"] = _rel(rundir.state, root)
        try:
            e["state_time"] = _round(float(json.loads(RunDir(run.path).state_record.read_text())["time"]))
        except (OSError, ValueError, KeyError, TypeError):
            pass
        entries.append(e)
    return sorted(entries, key=lambda e: (e["theta_deg"], e["path"]))


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    return json.dumps(str(v), ensure_ascii=False)


HEADER = """\
# The library of committed steady states: one [[state]] per committed run directory
# whose outcome is steady or oscillating and that holds a compact state ({state}).
# Written by `chute library --write` (analysis/reporting/library.py); do not edit by hand:
# tests/test_library.py checks this file is what the committed results give.
# Paths are relative to the repository root. Reduced units (D, m, g).
# regime: the report's classification (regime_from = "classification"), else the outcome.
# reached: "drop", or "state" (from = the run directory it started from, from_time = the
# time of that state on its clock; from_record = the recorded start when it is not
# committed). origin: where the states it descends from began (drop / from below /
# from above / unknown). selected: the report's run at this angle (results/reproduction).
# kinetic_energy [m g D] per grain and mu_w (global wall friction) over the steady
# windows (averaging_time [sqrt(D/g)] from steady_since), one standard error.
# Start a run from one: chute run SCENE --start-from library:16 (or library:nearest).
"""


def library_toml(entries: Sequence[dict]) -> str:
    """The TOML text of `entries` (None values left out)."""
    from study.rundir import RunDir

    lines = [HEADER.format(state=RunDir.STATE)]
    for e in entries:
        lines.append("[[state]]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in e.items() if v is not None]
        lines.append("")
    return "\n".join(lines)


def write_library(results: str | Path | None = None, out: str | Path | None = None) -> Path:
    """Write the library of `results` to `out` (default results/library.toml)."""
    results = Path(results) if results is not None else default_results()
    out = Path(out) if out is not None else results / LIBRARY_FILE
    out.write_text(library_toml(library_entries(results)))
    return out


def read_library(path: str | Path) -> list[dict]:
    """The entries of a library file."""
    import tomllib

    return list(tomllib.loads(Path(path).read_text()).get("state", []))


def select(entries: Sequence[dict], theta: float | None = None, level: str | None = None,
           regime: str | None = None, origin: str | None = None) -> list[dict]:
    """The entries matching every filter given (theta within 1e-6 deg)."""
    return [e for e in entries
            if (theta is None or abs(float(e["theta_deg"]) - theta) < 1e-6)
            and (level is None or e.get("level") == level)
            and (regime is None or e.get("regime") == regime)
            and (origin is None or e.get("origin") == origin)]


def _pm(e: dict, key: str) -> str:
    v, err = e.get(key), e.get(f"{key}_error")
    if v is None:
        return "—"
    return f"{v:.4g}" + ("" if err is None else f" ± {err:.2g}")


def listing(entries: Sequence[dict]) -> str:
    """A plain-text table of `entries`, one line each."""
    head = ("θ", "level", "channel", "regime", "reached", "KE [mgD]", "μ_w", "state")
    rows = []
    for e in entries:
        chan = (f"W{e.get('W', 0):g} L{e.get('L', 0):g} H{e.get('mass_holdup', 0):g} {e.get('base', '?')}"
                + ("" if e.get("side_walls", True) else " periodic-y")
                + ("" if e.get("mu_gg") in (None, 0.33) else f" μgg{e['mu_gg']:g}"))
        reached = "drop" if e.get("reached") == "drop" else "from " + str(
            e.get("from", e.get("from_record", "?"))).removeprefix("results/") + f" (began: {e.get('origin', '?')})"
        rows.append((f"{e['theta_deg']:g}", str(e.get("level", "?")), chan,
                     str(e.get("regime", "?")) + (" *" if e.get("selected") else ""), reached,
                     _pm(e, "kinetic_energy"), _pm(e, "mu_w"), str(e["state"])))
    width = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    fmt = lambda r: "  ".join(c.ljust(w) for c, w in zip(r, width)).rstrip()  # noqa: E731
    return "\n".join([fmt(head), *map(fmt, rows)]) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="chute library", description=(
        "The committed steady states (results/library.toml): list and filter them, or "
        "regenerate the file (--write). Start a run from one with "
        "chute run SCENE --start-from library:THETA (or library:nearest)."))
    ap.add_argument("--theta", type=float, default=None, help="only this angle [deg]")
    ap.add_argument("--level", default=None, help="only this numerics level (paper, spc10-cal, ...)")
    ap.add_argument("--regime", default=None, help="only this regime (unidirectional, convective, ...)")
    ap.add_argument("--origin", default=None, help="only states begun so: drop, 'from below', 'from above'")
    ap.add_argument("--library", type=Path, default=None, help="library file (default results/library.toml)")
    ap.add_argument("--write", action="store_true", help="regenerate the library from the committed results")
    ap.add_argument("--results", type=Path, default=None, help="with --write: the results directory")
    args = ap.parse_args(argv)
    if args.write:
        results = args.results if args.results is not None else default_results()
        if not results.is_dir():
            print(f"chute library: {results}: no results directory", file=sys.stderr)
            return 2
        out = write_library(results, args.library)
        print(f"{out}: {len(read_library(out))} states")
        return 0
    path = args.library if args.library is not None else default_results() / LIBRARY_FILE
    if not path.is_file():
        print(f"chute library: {path}: no library (chute library --write makes it from results/)",
              file=sys.stderr)
        return 2
    entries = select(read_library(path), args.theta, args.level, args.regime, args.origin)
    sys.stdout.write(listing(entries))
    print(f"{len(entries)} states in {path} (* : the report's run at its angle)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
