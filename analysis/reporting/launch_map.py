"""The branch map of issue 36 as a table, a figure and a netCDF file (`chute launch-map`).

    chute launch-map RUN_DIRS... --out DIR [--library FILE] [--states DIR ...] [--span T]

Each RUN_DIR is one run of the map (a launched start, `analysis.launch_map`), or a
directory of them (e.g. RUNS/launch/map: each subdirectory holding a time series). Writes
DIR/launch_map.md (one row per run: the start's KE beside the final one, the final
state, its trend, the branch verdict and why; then the U_c brackets per angle,
arrangement and seed), DIR/launch_map.png (final KE against U0, one panel per angle,
the committed slow and fast states of that angle as bands, the start's KE as crosses)
and DIR/launch_map.nc (`analysis.launch_map.map_dataset`).

The branches' states come from results/library.toml (`--library`). The hexatic order
needs a snapshot of the grains in the final span: a compact state in the run directory
(an exported point), or in DIR/NAME/ of a `--states DIR` (NAME: the run directory's name,
e.g. results/launch-wip, or states written by `chute state RUN --out DIR/NAME/FILE`); a
run without one has no <|psi6|> (the table says so).

Reporting (analysis.reporting): imports the pure analysis, `library` (to read the
library), `compare.run_name` and study.rundir; must not import study's engine or workflow.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from study.rundir import RunDir

from .._common import TIME, DamagedFile
from ..launch_map import (BETWEEN_BAND, FINAL_SPAN, MIDPOINT_SIGMA, TREND_BLOCKS, TREND_K, TREND_REL_TOL,
                          Bracket, MapRow, Trend, branch_references, brackets, ke_trend, map_dataset, map_row)
from ..structure import Grains
from ..summary import find_runs, load_run
from .compare import run_name
from .library import LIBRARY_FILE, default_results, read_library

MD_FILE = "launch_map.md"
PNG_FILE = "launch_map.png"
NC_FILE = "launch_map.nc"
#: the structure of the branches' states beside launch/ (bench/branch_structure.py)
STRUCTURE_FILE = "branches/structure.md"


def display_name(path: str | Path) -> str:
    """How the map names a run or a file: a relative path as given, one inside a results
    tree as `results:...` (`compare.run_name`), else its last two parts (RUNS/launch/map/X
    is map/X): never the machine's absolute path."""
    name = run_name(path)
    if name.startswith("results:") or not Path(name).is_absolute() and not name.startswith("runs:"):
        return name
    p = Path(path)
    return f"{p.parent.name}/{p.name}"


def expand(paths: Sequence[str | Path]) -> list[Path]:
    """Run directories of `paths` (a run directory, or one holding run directories), in
    the order given, each once."""
    out: list[Path] = []
    for p in paths:
        for d in find_runs(p):
            if d not in out:
                out.append(d)
    return out


def snapshot(run_dir: Path, states: Sequence[Path]) -> tuple[Grains | None, float | None, str]:
    """(grains, time, where) of the run's compact state: RUN/state.npz, else the first
    STATES/NAME/state.npz; (None, None, "") when there is none."""
    cands = [RunDir(run_dir).state] + [RunDir(Path(s) / run_dir.name).state for s in states]
    for c in cands:
        if c.is_file():
            try:
                with np.load(c, allow_pickle=False) as z:
                    state = {k: z[k] for k in ("type", "box", "x", "v", "omega", "diameter")}
                    t = float(z["time"]) if "time" in z.files else float("nan")
            except (OSError, ValueError, KeyError) as exc:
                raise DamagedFile(c, f"not a readable compact state ({type(exc).__name__})") from None
            return Grains.from_state(state), t, str(c)
    return None, None, ""


def collect(run_dirs: Sequence[Path], library: Sequence[dict], states: Sequence[Path] = (),
            span: float = FINAL_SPAN) -> tuple[list[MapRow], dict[str, str]]:
    """The map's rows, sorted by (theta, arrangement, seed, U0), and {run: snapshot file}."""
    rows, snaps = [], {}
    for d in run_dirs:
        run = load_run(d)
        grains, t, where = snapshot(Path(d), states)
        row = map_row(run, branch_references(library, run), grains=grains, grains_time=t, span=span)
        rows.append(row)
        if where:
            snaps[row.run] = where
    rows.sort(key=lambda r: (r.theta, r.arrangement, r.seed if r.seed is not None else -1, r.U0, r.run))
    return rows, snaps


# --------------------------------------------------------------------------- the table

def _pm(e, digits: int = 3, err_digits: int = 2) -> str:
    if e is None or not np.isfinite(e.value):
        return "—"
    if not np.isfinite(e.error):
        return f"{e.value:.{digits}g}"
    return f"{e.value:.{digits}g} ± {e.error:.{err_digits}g}"


def _f(x: float, fmt: str = "{:.2f}") -> str:
    return fmt.format(x) if x is not None and np.isfinite(x) else "—"


def _trend(t) -> str:
    if t is None:
        return "—"
    arrow = {"falling": " ↓", "rising": " ↑"}.get(t.direction, "")
    return f"{100 * t.relative_drift:+.0f} % ({t.sigma:+.1f} σ){arrow}"


def _ke_start(r: MapRow) -> str:
    """The start's KE as the tables print it: `*` for the scene's design value, ` †`
    outside the paper's criterion (`_outside`)."""
    return f"{r.ke0:.3g}" + ("" if r.ke0_source == "initial data" else "*") + _outside(r)


def _outside(r: MapRow) -> str:
    """"†" when the start's KE is above the fast state's (outside the paper's criterion)."""
    return " †" if r.within_criterion is False else ""


#: the legend of `_outside`'s mark
OUTSIDE_NOTE = ("†: the start's KE is above the committed fast state's, outside the paper's criterion "
                "(Sec. IV B: final states robust to starts \"provided these induce an initial energy smaller "
                "than the energy of the final SFD state\")")


def _refs(r: MapRow) -> str:
    b = r.branches
    if b is None:
        return "—"
    s = f"{b.slow.kinetic_energy:.3g}" if b.slow else "none"
    f = f"{b.fast.kinetic_energy:.3g}" if b.fast else "none"
    return f"{s} / {f}"


def markdown(rows: Sequence[MapRow], bracket_list: Sequence[Bracket], *, library: str, snaps: dict[str, str],
             span: float = FINAL_SPAN) -> str:
    """launch_map.md: the runs' table, the verdicts' reasons, the brackets, the criteria."""
    lines = ["# The branch map: where a launched start ends (issue 36, item 3)", "",
             f"Written by `chute launch-map` (analysis/launch_map.py). One row per run: θ [deg], the "
             f"launch velocity U0 [√(gD)], the arrangement and seed of the start; KE per grain [m g D] "
             f"of the start (from the run's initial data file: what the start had; `*`: the scene's "
             f"design value U0²/2 + 3σ_v²/2, no data file) and of the time series' first sample; the "
             f"final state over the last {span:g} √(D/g) (the averaging windows that start in it and "
             f"the time series over the same span): KE (max of block and autocorrelation errors), its "
             f"trend over that span and over the late half of the record (the line through "
             f"{TREND_BLOCKS} block means: drift over the span / mean, slope in standard errors; ↓ ↑ "
             f"when it moves: > {100 * TREND_REL_TOL:g} % and > {TREND_K:g} σ, the report's trend "
             f"check), global wall friction μ_w and bulk packing fraction ν (hydrostatic fit), block "
             f"errors over the windows, <|ψ6|> of layers 1-3 from a snapshot of the grains in the "
             f"final span (`freud.order.Hexatic`; one instant, — where no snapshot), the 2013 regime "
             f"(`analysis.regimes.classify` over the span); the committed KE of the slow (from the "
             f"drop) and the fast (from above) states at that angle, channel and numerics "
             f"({library}), the run's position between them (0: slow, 1: fast; KE on a linear scale, KE on a "
             f"log scale, μ_w against the branches' committed μ_w) and the verdict.", "",
             "**Verdict**: a run that arrested is slow; a run whose KE is flat over the final span and "
             f"whose positions on the log KE scale and on the μ_w scale both lie in the middle band "
             f"({BETWEEN_BAND[0]:.2f}-{BETWEEN_BAND[1]:.2f}) is **between**: a steady level on neither "
             "branch; otherwise the final KE below the midpoint of "
             "the two committed KEs is the slow side, above it the fast side (within "
             f"{MIDPOINT_SIGMA:g} σ of it: undecided); a side is the verdict unless the KE still moves "
             "towards the other branch over the final span (then undecided); a run short of its "
             "run.duration, or at an angle without two distinct committed branches, is undecided. "
             + OUTSIDE_NOTE + ".", "",
             "| θ | U0 | arrangement | seed | t | KE start (first sample) | KE final | trend (final span) "
             "| trend (late half) | μ_w | ν | <\\|ψ6\\|> | regime | slow / fast KE | position (KE; log KE; μ_w) "
             "| verdict |",
             "|---" * 16 + "|"]
    for r in rows:
        ke0 = _ke_start(r)
        if np.isfinite(r.ke_first):
            ke0 += f" ({r.ke_first:.3g} at t = {r.t_first:.2g})"
        t = f"{r.t_end:.0f}" + ("" if r.complete else f" of {r.duration:.0f}")
        verdict = f"**{r.verdict}**" if r.verdict != "undecided" else r.verdict
        lines.append(f"| {r.theta:g} | {r.U0:g} | {r.arrangement} | {r.seed if r.seed is not None else '?'} | {t} "
                     f"| {ke0} | {_pm(r.ke)} | {_trend(r.trend)} | {_trend(r.late_trend)} "
                     f"| {_pm(r.mu_w, 3, 1)} | {_pm(r.nu_bar, 3, 1)} | {_f(r.psi6_layers)} | {r.regime or '—'} "
                     f"| {_refs(r)} | {_f(r.position)}; {_f(r.log_position)}; {_f(r.mu_w_position)} "
                     f"| {verdict} |")
    lines += ["", "## Why each verdict", ""]
    for r in rows:
        lines.append(f"- {display_name(r.run)} (θ = {r.theta:g}, U0 = {r.U0:g}, "
                     f"final span t = {r.t0:.0f}-{r.t1:.0f}): "
                     f"**{r.verdict}**: {r.reason}. Snapshot: {r.snapshot_note}"
                     + (f" ({display_name(snaps[r.run])})" if r.run in snaps else "") + ".")
    lines += ["", f"![final KE against the launch velocity, per angle, with the committed branches' KE]({PNG_FILE})",
              "", "## The critical launch velocity", "",
              "Per angle, arrangement and seed: slow at U0 (the largest ending slow), fast at U0 (the "
              "smallest ending fast), so slow < U_c ≤ fast; an end no run has reached is open.", "",
              "| θ | arrangement | seed | runs | slow at U0 | fast at U0 | U_c |", "|---" * 7 + "|"]
    for b in bracket_list:
        lines.append(f"| {b.theta:g} | {b.arrangement} | {b.seed if b.seed is not None else '?'} | {b.runs} "
                     f"| {'—' if b.slow_below is None else f'{b.slow_below:g}'} "
                     f"| {'—' if b.fast_above is None else f'{b.fast_above:g}'} | {b.text} |")
    refs = {}
    for r in rows:
        if r.branches is not None:
            refs.setdefault(r.theta, r.branches)
    lines += ["", "## The committed branches", ""]
    for theta, b in sorted(refs.items()):
        parts = []
        for name, ref in (("slow", b.slow), ("fast", b.fast)):
            if ref is not None:
                parts.append(f"{name}: {ref.path} ({ref.origin}, {ref.regime}), KE {ref.kinetic_energy:.3g} ± "
                             f"{ref.error:.2g}, μ_w {ref.mu_w:.3g}")
        lines.append(f"- {theta:g} deg: " + ("; ".join(parts) or "none") + (f". {b.note}" if b.note else ""))
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- the figure

VERDICT_COLOURS = {"slow": "tab:blue", "fast": "tab:red", "between": "tab:purple", "undecided": "0.45"}
MARKERS = ("o", "s", "^", "D", "v", "P", "X")


def figure(rows: Sequence[MapRow], path: Path, span: float = FINAL_SPAN) -> Path:
    """launch_map.png: final KE against U0, one panel per angle (log KE), a marker per
    (arrangement, seed), filled by verdict (open: undecided), the start's KE as crosses,
    the committed slow and fast KEs as bands (± 2 standard errors, drawn at least 4 %
    thick to be seen) and their midpoint dotted."""
    from .figures_style import _new_fig, save_png

    from matplotlib.lines import Line2D

    thetas = sorted({r.theta for r in rows})
    n = max(len(thetas), 1)
    ncols = min(n, 4)
    nrows = -(-n // ncols)
    fig, axes = _new_fig(figsize=(max(4.2 * ncols, 6.0), 3.4 * nrows + 0.9), nrows=nrows, ncols=ncols,
                         squeeze=False)
    groups = sorted({(r.arrangement, r.seed if r.seed is not None else -1) for r in rows})
    marker = {g: MARKERS[i % len(MARKERS)] for i, g in enumerate(groups)}
    u_max = max((r.U0 for r in rows), default=1.0)
    for k, ax in enumerate(axes.ravel()):
        if k >= len(thetas):
            ax.set_visible(False)
            continue
        theta = thetas[k]
        rs = [r for r in rows if r.theta == theta]
        b = next((r.branches for r in rs if r.branches is not None), None)
        if b is not None:
            for ref, colour, name in ((b.slow, "tab:blue", "slow (drop)"),
                                      (b.fast, "tab:red", "fast (from above)")):
                if ref is None:
                    continue
                half = max(2.0 * ref.error if np.isfinite(ref.error) else 0.0, 0.02 * ref.kinetic_energy)
                ax.axhspan(ref.kinetic_energy - half, ref.kinetic_energy + half, color=colour, alpha=0.18, lw=0)
                ax.axhline(ref.kinetic_energy, color=colour, lw=0.8, label=f"{name}: {ref.kinetic_energy:.3g}")
            if b.distinct:
                ax.axhline(b.midpoint, color="0.3", lw=0.7, ls=":", label=f"midpoint: {b.midpoint:.3g}")
        for g in groups:
            sel = [r for r in rs if (r.arrangement, r.seed if r.seed is not None else -1) == g]
            for r in sel:
                c = VERDICT_COLOURS[r.verdict]
                err = r.ke.error if np.isfinite(r.ke.error) else 0.0
                ax.errorbar([r.U0], [r.ke.value], yerr=[err], fmt=marker[g], color=c, ms=6,
                            mfc=c if r.verdict != "undecided" else "white", mec=c, capsize=2, lw=0.8)
            if sel:
                ax.plot([r.U0 for r in sel], [r.ke0 for r in sel], "x", color="0.5", ms=5)
        ax.set_yscale("log")
        ax.set_xlim(-0.5, u_max + 0.5)  # one U0 axis for every panel, also for a lone point
        ax.set_title(f"θ = {theta:g}°", fontsize=9)
        ax.set_xlabel(r"launch velocity $U_0$ [$\sqrt{gD}$]", fontsize=8)
        ax.set_ylabel("KE per grain [$m g D$]", fontsize=8)
        ax.tick_params(labelsize=7)
        if b is not None:
            ax.legend(fontsize=6, frameon=False, loc="lower right")
    handles = [Line2D([], [], ls="", marker=marker[g], color="0.2", mfc="white",
                      label=f"{g[0]}, seed {g[1] if g[1] >= 0 else '?'}") for g in groups]
    handles += [Line2D([], [], ls="", marker="o", color=c, mfc=c if v != "undecided" else "white", label=v)
                for v, c in VERDICT_COLOURS.items()]
    handles.append(Line2D([], [], ls="", marker="x", color="0.5", label="the start's KE"))
    fig.legend(handles=handles, fontsize=7, frameon=False, loc="outside lower center", ncol=min(len(handles), 6))
    fig.suptitle(f"final KE (last {span:g} " + r"$\sqrt{D/g}$) against the launch velocity", fontsize=9)
    out = save_png(fig, path)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return out


# --------------------------------------------------------------------------- writing

def write_launch_map(run_dirs: Sequence[str | Path], out: str | Path, *, library: str | Path | None = None,
                     states: Sequence[str | Path] = (), span: float = FINAL_SPAN) -> list[Path]:
    """Write launch_map.md, .png and .nc of the runs in `run_dirs` into `out`."""
    lib_path = Path(library) if library is not None else default_results() / LIBRARY_FILE
    if not lib_path.is_file():
        raise FileNotFoundError(f"{lib_path}: no library of committed states (chute library --write)")
    dirs = expand(run_dirs)
    if not dirs:
        raise FileNotFoundError(f"no run directory in {', '.join(map(str, run_dirs))}")
    rows, snaps = collect(dirs, read_library(lib_path), [Path(s) for s in states], span)
    bl = brackets(rows)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    md = out / MD_FILE
    md.write_text(markdown(rows, bl, library=run_name(lib_path), snaps=snaps, span=span))
    png = figure(rows, out / PNG_FILE, span)
    nc = out / NC_FILE
    map_dataset(rows, bl, name=display_name).to_netcdf(nc)
    return [md, png, nc]


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="chute launch-map", description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", help="run directories of the map, or directories holding them")
    p.add_argument("--out", required=True, type=Path, help=f"directory for {MD_FILE}, {PNG_FILE}, {NC_FILE}")
    p.add_argument("--library", type=Path, default=None,
                   help="the committed states of the branches (default results/library.toml)")
    p.add_argument("--states", type=Path, action="append", default=[], metavar="DIR",
                   help="where to find a run's compact state, DIR/NAME/ for the run directory NAME "
                        "(repeatable; the run directory's own first), for the hexatic order")
    p.add_argument("--span", type=float, default=FINAL_SPAN, metavar="T",
                   help=f"the final state: the last T of each record [sqrt(D/g)] (default {FINAL_SPAN:g})")
    args = p.parse_args(argv)
    if not args.span > 0:
        p.exit(2, f"chute launch-map: --span {args.span:g}: must be > 0\n")
    try:
        paths = write_launch_map(args.runs, args.out, library=args.library, states=args.states, span=args.span)
    except (FileNotFoundError, DamagedFile) as exc:
        print(f"chute launch-map: {exc}", file=sys.stderr)
        return 2
    for q in paths:
        print(q)
    return 0



# --------------------------------------------------------------------------- the report's section

#: block length of the long runs' KE blocks shown in the report [sqrt(D/g)] (display only:
#: the verdict is the trend rule's, `ke_trend` over TREND_BLOCKS blocks)
LONG_BLOCK = 200.0
#: the long runs of a launch directory (beside its `map/`): continuations judged on their
#: whole record (issue 36, item 2)
LONG_RUNS = ("fast*-long", "map-long/*")


@dataclass(frozen=True)
class LongRun:
    """A long run's verdict over its own record (issue 36, item 2): the KE trend over the
    whole record and over its late half, by the report's trend rule (`ke_trend`)."""
    name: str
    theta: float
    start: str
    t0: float
    t1: float
    blocks: tuple[float, ...]
    whole: Trend | None
    late: Trend | None
    verdict: str


def long_run(path: Path) -> LongRun:
    """The `LongRun` of run directory `path`."""
    from .._common import start_ref

    run = load_run(path)
    ts = run.timeseries
    t = np.asarray(ts[TIME].values, dtype=float) if ts is not None else np.zeros(0)
    ke = np.asarray(ts["kinetic_energy"].values, dtype=float) if ts is not None else np.zeros(0)
    if t.size < 2:
        raise DamagedFile(RunDir(path).timeseries, "no time series to judge")
    t0, t1 = float(t[0]), float(t[-1])
    starts = np.arange(t0, t1 - LONG_BLOCK + 1e-9, LONG_BLOCK)
    blocks = tuple(float(ke[(t >= a) & (t < a + LONG_BLOCK)].mean()) for a in starts)
    whole, late = ke_trend(ts, t0, t1), ke_trend(ts, 0.5 * (t0 + t1), t1)
    if whole is None or late is None:
        verdict = "too short to judge"
    elif not whole.moving and not late.moving:
        verdict = f"**steady** over its whole record (KE {whole.mean:.3g})"
    elif not late.moving:
        verdict = (f"a **long transient** ({100 * whole.relative_drift:+.0f} % over the record), then flat "
                   f"over its late half at KE {late.mean:.3g}")
    else:
        verdict = (f"**still {late.direction}** over its late half"
                   + (" (flat over the whole record)" if not whole.moving else ""))
    ref = start_ref(path)
    start = "the drop" if ref is None else (f"{ref.root}:{ref.path}" if ref.root else str(ref.path))
    return LongRun(name=display_name(path), theta=run.theta_deg, start=start, t0=t0, t1=t1, blocks=blocks,
                   whole=whole, late=late, verdict=verdict)


def report_section(launch: str | Path, *, library: str | Path | None = None, link: str | None = None) -> str:
    """The report's section on issue 36's runs in `launch` (a results tree's launch/): the
    long runs' verdicts over their whole records and the branch map (`collect`, one row per
    run of `launch/map`, with the U_c brackets); "" when `launch` holds neither. `link`:
    the path of launch_map.md relative to the report, for the reasons and the figure."""
    launch = Path(launch)
    lib_path = Path(library) if library is not None else launch.parent / LIBRARY_FILE
    longs = [long_run(d) for pattern in LONG_RUNS for d in sorted(launch.glob(pattern))
             if d.is_dir() and RunDir(d).timeseries.is_file()]
    maps = expand([launch / "map"]) if (launch / "map").is_dir() else []
    if not longs and not maps:
        return ""
    L = ["## Which start leads where: long runs and launched starts (beyond the paper)", "",
         "The paper (Sec. IV B) finds its final states robust to starts whose initial energy is below "
         "the final state's. At 14-18° this model holds more than one long-lived state at one angle "
         "(\"Does the final state depend on the start?\" above), so the start the paper describes "
         "(\"what the grains would have ... when leaving the open gate\") is measured here: runs of the "
         "paper's channel at level spc10-cal (not the paper's settings) started from the drop with a "
         "mean downslope launch velocity U0 [√(gD)] (`initial.launch_velocity`), and the states "
         "continued for thousands of √(D/g). The runs: `results/launch/` "
         "(inputs/brodu2013/campaign/launch.toml)." + (f" Every verdict's reasons and the figure: "
                                                       f"[launch_map.md]({link})." if link else ""), ""]
    if longs:
        L += ["### Long runs: steady, or long transients", "",
              f"KE per grain [m g D] in {LONG_BLOCK:g}-long blocks from the start of each run's own record "
              f"(first three … last three), and its trend over the whole record and over the late half "
              f"(the report's trend rule: the line through {TREND_BLOCKS} block means, moving when it "
              f"drifts > {100 * TREND_REL_TOL:g} % and > {TREND_K:g} σ).", "",
              "| run | θ | started from | record [√(D/g)] | KE blocks | trend, whole record | trend, late half "
              "| verdict |", "|---" * 8 + "|"]
        for r in longs:
            b = r.blocks
            shown = ", ".join(f"{x:.3g}" for x in b) if len(b) <= 7 else (
                ", ".join(f"{x:.3g}" for x in b[:3]) + " … " + ", ".join(f"{x:.3g}" for x in b[-3:]))
            L.append(f"| `{r.name}` | {r.theta:g} | `{r.start}` | {r.t0:.0f}-{r.t1:.0f} | {shown} "
                     f"| {_trend(r.whole)} | {_trend(r.late)} | {r.verdict} |")
        L.append("")
    if maps:
        rows, _ = collect(maps, read_library(lib_path) if lib_path.is_file() else [])
        L += ["### The branch map", "",
              f"One run per (θ, U0, arrangement, seed) to its run.duration; the final state over the last "
              f"{FINAL_SPAN:g} √(D/g); the verdict against the committed slow (from the drop) and fast (from "
              f"above) states of that angle and numerics (results/library.toml): flat and in the middle of both "
              f"the log KE and the μ_w scale between them, between (a steady level on neither branch); "
              f"otherwise below their midpoint slow, "
              f"above it fast, undecided while it still moves towards the other branch. KE start: the "
              f"start's KE per grain (`*`: the scene's design value U0²/2 + 3σ_v²/2; {OUTSIDE_NOTE}).", "",
              "| θ | U0 | arrangement | seed | KE start | KE final | trend (final span) | μ_w | ν | <\\|ψ6\\|> "
              "| regime | slow / fast KE | verdict |", "|---" * 13 + "|"]
        for r in rows:
            verdict = f"**{r.verdict}**" if r.verdict != "undecided" else r.verdict
            L.append(f"| {r.theta:g} | {r.U0:g} | {r.arrangement} | {r.seed if r.seed is not None else '?'} "
                     f"| {_ke_start(r)} | {_pm(r.ke)} | {_trend(r.trend)} | {_pm(r.mu_w, 3, 1)} "
                     f"| {_pm(r.nu_bar, 3, 1)} | {_f(r.psi6_layers)} | {r.regime or '—'} | {_refs(r)} "
                     f"| {verdict} |")
        L += ["", "The critical launch velocity (slow < U_c ≤ fast; an end no run reached is open):", "",
              "| θ | arrangement | seed | runs | U_c |", "|---" * 5 + "|"]
        for b in brackets(rows):
            L.append(f"| {b.theta:g} | {b.arrangement} | {b.seed if b.seed is not None else '?'} | {b.runs} "
                     f"| {b.text} |")
        L.append("")
    structure = launch.parent / STRUCTURE_FILE
    if structure.is_file() and link:
        rel = (Path(link).parent.parent / STRUCTURE_FILE).as_posix()
        L += [f"What differs between the states (the basal layer's grain count, hexatic order and slip, "
              f"the bulk packing fraction, one compact state each; `bench/branch_structure.py`): "
              f"[{STRUCTURE_FILE}]({rel}).", ""]
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
