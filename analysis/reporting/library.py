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

The same file catalogues the sweeps (`[[sweep]]`, `chute library --sweeps`): one entry per
directory of results/ (the selection `reproduction/` aside), with its role (`ROLES`: does
the report choose from it, read it as a variant or a start, or not at all) and purpose,
written by hand in results/sweeps.toml, and what the committed files say of it: its
points (complete), angles, numerics levels, starts, the scene keys its points change from
the paper's scene (inputs/brodu2013/reference.toml), its library states and the report's
selections. A directory without an entry in sweeps.toml, or an entry without a
directory, stops `--write` with an error naming it.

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
#: the hand-written roles and purposes of the sweeps, in the results directory
SWEEPS_FILE = "sweeps.toml"
#: what a sweep is to the report (results/README.md, "Which sweeps feed the report")
ROLES = {
    "report": "the report's selection chooses runs from it (results/reproduction)",
    "variant": "the report's rows on variants of the paper's scene read it",
    "start-dependence": "the report's thresholds, hysteresis and start-dependence sections read it",
    "launch": "issue 36's launch map and its continuations (the report's 'Which start leads where')",
    "example": "a worked example of the documentation",
    "exploratory": "the report does not read it",
    "superseded": "a later sweep replaces it (superseded_by); the report does not read it",
    "notes": "notes only, no runs",
}
#: the paper's scene, the reference of a sweep's `varies` (relative to the repository root)
REFERENCE_SCENE = Path("inputs") / "brodu2013" / "reference.toml"
#: scene sections whose keys describe a sweep (run, sampling and output are how it ran)
SCENE_SECTIONS = ("material", "grains", "channel", "initial", "numerics")
#: keys a sweep's description leaves out: the angle (its own list), a safety switch, and
#: the numerics a level sets (the sweep's `levels` name them: run_info.json fidelity_level)
IGNORED_KEYS = ("channel.theta_deg", "numerics.allow_unsafe_dt", "numerics.dt", "numerics.steps_per_contact",
                "numerics.pair_model", "numerics.contacts")
#: ... and the calibrated dashpots of a level (study.engine.calibrate), material.KIND.dashpot_*
IGNORED_PREFIX = "dashpot_"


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
        out += _committed_runs_of(sweep, is_run_dir)
    return out


def _committed_runs_of(sweep: Path, is_run_dir) -> list[Path]:
    """The run directories of one sweep directory (real directories), sorted."""
    return sorted(p for p in sweep.iterdir() if p.is_dir() and not p.is_symlink() and is_run_dir(p))


def _runs_below(d: Path, is_run_dir) -> list[Path]:
    """The run directories anywhere under `d` (a sweep's groups: launch/map/...), sorted;
    a run directory is not entered."""
    out = []
    for p in sorted(q for q in d.iterdir() if q.is_dir() and not q.is_symlink()):
        out += [p] if is_run_dir(p) else _runs_below(p, is_run_dir)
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


def _flat(d: dict, prefix: str = ""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _flat(v, f"{prefix}{k}.")
        else:
            yield prefix + k, v


def _described(scene: dict) -> dict:
    """The keys of `scene` that describe a sweep (SCENE_SECTIONS, less IGNORED_KEYS)."""
    return {k: v for k, v in _flat(scene) if k.split(".")[0] in SCENE_SECTIONS and k not in IGNORED_KEYS
            and not k.rsplit(".", 1)[-1].startswith(IGNORED_PREFIX)}


def read_sweep_roles(results: Path) -> dict[str, dict]:
    """name -> the hand-written entry (role, purpose, superseded_by) of results/sweeps.toml;
    a ValueError names a bad entry and the fix."""
    import tomllib

    path = results / SWEEPS_FILE
    if not path.is_file():
        raise ValueError(f"{path}: no catalogue of the sweeps; write one [[sweep]] (name, role, purpose) "
                         f"per directory of {results}")
    out = {}
    for e in tomllib.loads(path.read_text()).get("sweep", []):
        name = e.get("name")
        if not name or name in out:
            raise ValueError(f"{path}: an entry without a name, or a name twice: {e}")
        if e.get("role") not in ROLES:
            raise ValueError(f"{path}: sweep {name!r}: role {e.get('role')!r}; one of {', '.join(ROLES)}")
        if not e.get("purpose"):
            raise ValueError(f"{path}: sweep {name!r}: no purpose (one sentence: what it ran and why)")
        if (e["role"] == "superseded") != ("superseded_by" in e):
            raise ValueError(f"{path}: sweep {name!r}: superseded_by goes with role = \"superseded\", and only with it")
        if "superseded_by" in e and not (results / e["superseded_by"]).is_dir():
            raise ValueError(f"{path}: sweep {name!r}: superseded_by {e['superseded_by']!r} is not a directory "
                             f"of {results}")
        out[name] = {k: e[k] for k in ("role", "purpose", "superseded_by") if k in e}
    return out


def sweep_entries(results: str | Path | None = None, states: Sequence[dict] | None = None) -> list[dict]:
    """One entry per directory of `results` (SELECTION aside), sorted by name: its
    hand-written role and purpose (`read_sweep_roles`) and what its committed points say
    (points, complete, theta_deg, levels, starts, varies, states, selected). `states`: the
    library's entries, if already measured (else `library_entries(results)`)."""
    import tomllib

    from .._common import start_path
    from ..summary import is_run_dir
    from study.rundir import RunDir

    results = Path(results) if results is not None else default_results()
    root = results.parent
    roles = read_sweep_roles(results)
    dirs = sorted(p.name for p in results.iterdir() if p.is_dir() and not p.is_symlink() and p.name != SELECTION)
    missing, extra = sorted(set(dirs) - set(roles)), sorted(set(roles) - set(dirs))
    if missing or extra:
        raise ValueError(f"{results / SWEEPS_FILE}: "
                         + (f"no entry for {', '.join(missing)} (add [[sweep]] name, role, purpose)" if missing else "")
                         + ("; " if missing and extra else "")
                         + (f"entries without a directory: {', '.join(extra)} (remove them)" if extra else ""))
    states = library_entries(results) if states is None else states
    ref = None
    if (root / REFERENCE_SCENE).is_file():
        from study.scene import load_scene

        ref = _described(load_scene(root / REFERENCE_SCENE).to_dict())
    out = []
    for name in dirs:
        # the points' own small files only (scene, run_info, provenance): no netCDF is opened
        paths = _runs_below(results / name, is_run_dir)
        scenes = {p: tomllib.loads((p / RunDir.SCENE).read_text()) if (p / RunDir.SCENE).is_file() else {}
                  for p in paths}
        e = {"name": name, **roles[name], "points": len(paths),
             "complete": sum(RunDir(p).is_complete() for p in paths)}
        if paths:
            e["theta_deg"] = sorted({float(sc.get("channel", {}).get("theta_deg", float("nan")))
                                     for sc in scenes.values()})
            e["levels"] = sorted({str((RunDir(p).read(RunDir.RUN_INFO) or {}).get("fidelity_level", "?"))
                                  for p in paths})
            e["starts"] = sorted({"drop" if start_path(p) is None else "state" for p in paths})
            if ref is not None:
                seen: dict[str, set] = {}
                for scene in scenes.values():
                    for k, v in _described(scene).items():
                        seen.setdefault(k, set()).add(_toml_value(v))
                e["varies"] = [f"{k} = {' | '.join(sorted(vs))}" for k, vs in sorted(seen.items())
                               if k not in ref or vs != {_toml_value(ref[k])}]
        mine = [x for x in states if x["path"].startswith(_rel(results / name, root) + "/")]
        e["states"] = len(mine)
        e["selected"] = sum(bool(x.get("selected")) for x in mine)
        out.append(e)
    return out


SWEEPS_HEADER = """\
# The sweeps: one [[sweep]] per directory of results/ (reproduction/ aside). role, purpose
# (and superseded_by): written by hand in results/{sweeps}; the rest from the committed
# points (anywhere below it): points (complete), theta_deg, levels (numerics), starts (drop
# / state), varies (the scene keys its points set otherwise than {reference}, less the
# numerics a level sets: dt, steps per contact, dashpots), states (its entries above),
# selected (of them, the report's run at its angle). Roles: {roles}.
"""


def library_toml(entries: Sequence[dict], sweeps: Sequence[dict] = ()) -> str:
    """The TOML text of `entries` and `sweeps` (None values left out)."""
    from study.rundir import RunDir

    lines = [HEADER.format(state=RunDir.STATE)]
    for e in entries:
        lines.append("[[state]]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in e.items() if v is not None]
        lines.append("")
    if sweeps:
        lines.append(SWEEPS_HEADER.format(sweeps=SWEEPS_FILE, reference=REFERENCE_SCENE.as_posix(),
                                          roles=", ".join(ROLES)))
    for e in sweeps:
        lines.append("[[sweep]]")
        lines += [f"{k} = {_toml_list(v) if isinstance(v, list) else _toml_value(v)}"
                  for k, v in e.items() if v is not None]
        lines.append("")
    return "\n".join(lines)


def _toml_list(v: list) -> str:
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def catalogue_toml(results: str | Path | None = None) -> str:
    """The text of results/library.toml: the states, then the sweeps."""
    results = Path(results) if results is not None else default_results()
    states = library_entries(results)
    return library_toml(states, sweep_entries(results, states))


def write_library(results: str | Path | None = None, out: str | Path | None = None) -> Path:
    """Write the library of `results` (states and sweeps) to `out` (default
    results/library.toml)."""
    results = Path(results) if results is not None else default_results()
    out = Path(out) if out is not None else results / LIBRARY_FILE
    out.write_text(catalogue_toml(results))
    return out


def read_sweeps(path: str | Path) -> list[dict]:
    """The sweep entries of a library file."""
    import tomllib

    return list(tomllib.loads(Path(path).read_text()).get("sweep", []))


def sweep_listing(sweeps: Sequence[dict]) -> str:
    """A plain-text table of the sweeps, one line each, and its purpose below it."""
    head = ("sweep", "role", "points", "θ [deg]", "levels", "states", "varies")
    rows = []
    for e in sweeps:
        th = e.get("theta_deg", [])
        rows.append((e["name"], e["role"] + (f" by {e['superseded_by']}" if "superseded_by" in e else ""),
                     f"{e.get('points', 0)} ({e.get('complete', 0)})",
                     (f"{min(th):g}-{max(th):g}" if len(th) > 1 else "".join(f"{t:g}" for t in th)) or "—",
                     ",".join(e.get("levels", [])) or "—", str(e.get("states", 0)),
                     "; ".join(e.get("varies", [])) or "—"))
    width = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    fmt = lambda r: "  ".join(c.ljust(w) for c, w in zip(r, width)).rstrip()  # noqa: E731
    lines = [fmt(head)]
    for r, e in zip(rows, sweeps):
        lines += [fmt(r), "    " + e.get("purpose", "")]
    return "\n".join(lines) + "\n"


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
    ap.add_argument("--sweeps", action="store_true", help="list the sweeps (directories of results/): role, "
                    "points, angles, levels, what they vary, purpose")
    ap.add_argument("--role", default=None, help="with --sweeps: only this role (" + ", ".join(ROLES) + ")")
    ap.add_argument("--write", action="store_true", help="regenerate the library from the committed results")
    ap.add_argument("--results", type=Path, default=None, help="with --write: the results directory")
    args = ap.parse_args(argv)
    if args.write:
        results = args.results if args.results is not None else default_results()
        if not results.is_dir():
            print(f"chute library: {results}: no results directory", file=sys.stderr)
            return 2
        try:
            out = write_library(results, args.library)
        except ValueError as e:
            print(f"chute library: {e}", file=sys.stderr)
            return 2
        print(f"{out}: {len(read_library(out))} states, {len(read_sweeps(out))} sweeps")
        return 0
    path = args.library if args.library is not None else default_results() / LIBRARY_FILE
    if not path.is_file():
        print(f"chute library: {path}: no library (chute library --write makes it from results/)",
              file=sys.stderr)
        return 2
    if args.sweeps:
        sweeps = [e for e in read_sweeps(path) if args.role is None or e.get("role") == args.role]
        sys.stdout.write(sweep_listing(sweeps))
        print(f"{len(sweeps)} sweeps in {path} (points: committed (complete); roles: chute library --help)")
        return 0
    entries = select(read_library(path), args.theta, args.level, args.regime, args.origin)
    sys.stdout.write(listing(entries))
    print(f"{len(entries)} states in {path} (* : the report's run at its angle)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
