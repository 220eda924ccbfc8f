"""How a run got where it is (`chute history`): its kinetic energy per bin of time and,
per averaging window, the observables that tell one state from another.

    chute history RUN [RUN ...] [--every DT] [--last N] [--chain]

For a long run in progress (a campaign point, a continuation) the question is rarely
"what is its average" and mostly "is it still moving, and towards what": the table of
the kinetic energy per grain in bins of DT [sqrt(D/g)] (default: a round bin giving at
most `--last` rows over the run) and its drift over the last run.steady_span (`trend`:
the drift test's measure) answer the first; the window table (each averaging
window's KE, global wall friction mu_w and free-surface curvature, the three that tell
the campaign's states apart; `*` marks the windows the steady average uses) answers the
second. `--chain` first lists the runs this one started from (the drop first), each
with its span on the drop's clock, so a continuation's numbers read against the run
it continues. A RUN without timeseries.nc that holds point directories (a sweep) is
expanded to them.

Reads what the run has written so far: timeseries.nc and fields.nc are rewritten at
every checkpoint, so a running point shows up to its newest checkpoint.

Reporting (analysis.reporting): imports the pure analysis, `starts._level`,
`compare._chain` and study.rundir; must not import study's engine or workflow.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from study.rundir import RunDir

from .._common import (PER_WINDOW_PREFIX, TIME, DamagedFile, is_averaged, run_holder, steady_windows,
                      steady_windows_note)
from ..summary import (TIMESERIES_FILE, RunData, _attr_float, growth_rate, kinetic_energy_series, load_run,
                       tail_energy)
from .starts import _level
from .compare import _chain

#: bin widths `--every` picks from by default [sqrt(D/g)]
ROUND_BINS = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 25.0, 50.0, 100.0, 250.0, 500.0, 1000.0)

#: rows of the tables by default (--last), and the fewest bins the default width gives
DEFAULT_ROWS = 12

#: a last bin with fewer samples joins the one before it
MIN_BIN_SAMPLES = 3

#: block means behind the trend line (as the drift test's study.workflow.steady.N_BLOCKS)
TREND_BLOCKS = 10

#: run.steady_span of a scene without one [sqrt(D/g)] (the scene's default)
DEFAULT_STEADY_SPAN = 200.0


def default_bin(duration: float, rows: int) -> float:
    """The smallest of ROUND_BINS that covers `duration` in at most `rows` bins."""
    for b in ROUND_BINS:
        if duration / b <= rows:
            return b
    return ROUND_BINS[-1]


def energy_bins(run: RunData, every: float | None = None, rows: int = DEFAULT_ROWS) -> list[tuple[float, float, float, float]]:
    """[(t0, t1, mean KE, std KE)] of the run's kinetic energy per grain in bins of
    `every` (default `default_bin` over the whole series for max(`rows`, DEFAULT_ROWS)
    bins), the last `rows` of them (0: all). The last bin ends at the series' end (it may be partial); a last bin of
    fewer than MIN_BIN_SAMPLES samples joins the one before it (a lone sample's spread
    of 0 would read as a quiet flow)."""
    series = kinetic_energy_series(run)
    if series is None:
        return []
    t, ke = series
    # the width is that of the default table (at least DEFAULT_ROWS bins over the run):
    # --last 1 shows the newest bin of it, not one bin over the whole run
    every = every or default_bin(float(t[-1] - t[0]), max(rows, DEFAULT_ROWS))
    k = np.floor(t / every + 1e-9).astype(int)
    groups = [(b, (k == b) & np.isfinite(ke)) for b in np.unique(k)]
    groups = [(b, sel) for b, sel in groups if sel.any()]
    if len(groups) > 1 and groups[-1][1].sum() < MIN_BIN_SAMPLES:
        (b, sel), (_, last) = groups[-2], groups.pop()
        groups[-1] = (b, sel | last)
    out = []
    for i, (b, sel) in enumerate(groups):
        t1 = float(t[-1]) if i == len(groups) - 1 else min((b + 1) * every, float(t[-1]))
        out.append((b * every, t1, float(ke[sel].mean()), float(ke[sel].std())))
    return out[-rows:] if rows else out


def window_rows(run: RunData, rows: int = DEFAULT_ROWS) -> list[dict]:
    """Per averaging window of fields.nc (the last `rows`; 0: all): start, end, whether
    the steady average uses it, its kinetic energy per grain, global wall friction and
    free-surface curvature (NaN when not measurable; in a fields.nc of the averaged form,
    the curvature each averaged window had, as stored, and NaN in the others)."""
    from .. import profiles

    f = run.fields
    if f is None or "window" not in f.dims or f.sizes["window"] == 0:
        return []
    steady = set(steady_windows(f))
    stored = f.get(PER_WINDOW_PREFIX + "surface_curvature") if is_averaged(f) else None
    out = []
    for i in range(f.sizes["window"]):
        w = f.isel(window=slice(i, i + 1))
        try:
            curv = (float(profiles.surface_shape(w)["surface_curvature"]) if not is_averaged(f) else
                    float(stored.values[i]) if stored is not None else math.nan)
        except (KeyError, ValueError, IndexError):
            curv = math.nan

        def val(name):
            return float(f[name].values[i]) if name in f else math.nan
        out.append({"start": float(f.window_start.values[i]), "end": float(f.window_end.values[i]),
                    "steady": i in steady, "kinetic_energy": val("kinetic_energy"),
                    "wall_friction": val("wall_friction"), "surface_curvature": curv})
    return out[-rows:] if rows else out


def _outcome(run: RunData) -> str:
    return str(run.attr("outcome") or run.info.get("outcome") or "?")


def _t_end(run: RunData) -> float:
    ts = run.timeseries
    return float(ts["t"].values[-1]) if ts is not None and ts["t"].size else math.nan


def remaining(run: RunData) -> str | None:
    """For a run not finished (outcome "running"): where its record ends (the average's
    last window once steady, else run.duration) and how long that takes at the run's own
    pace so far (wall seconds per sqrt(D/g), from run_info.json); an until = "steady" run
    not steady yet also gets its earliest end: steady at its next drift test (not before
    t = run.steady_span), then its averaging windows. None for a finished run or one
    without its scene.toml."""
    r, sampling = run.scene.get("run"), run.scene.get("sampling", {})
    if _outcome(run) != "running" or not r or "duration" not in r:
        return None
    now, duration = _t_end(run), float(r["duration"])
    if RunDir(run.path).is_complete():  # ended at run.duration without a verdict
        return (f"  finished at t = {now:.5g} (run.duration = {duration:g}) without a verdict: "
                f"continue it with chute run {RunDir(run.path).scene} --out {run.path} "
                f"--resume --set run.duration=<longer>")
    since = _attr_float(run, "steady_since")
    n = int(r.get("windows_after_steady", 1))
    w = float(r.get("steady_window") or sampling.get("window", 500.0))
    windows = f"{n} window{'s' if n != 1 else ''} of {w:g}"
    until_steady, earliest = r.get("until") == "steady", None
    if until_steady and since is not None and since >= 0:
        end = min(since + n * w, duration)
        why = f"{windows} from steady at t = {since:g}"
    elif until_steady:
        end, why = duration, "run.duration, unless the drift test passes before"
        first = max(now, _steady_span(run))
        earliest = (min(first + n * w, duration), f"steady at t = {first:g}, then {windows}")
    else:
        end, why = duration, "run.duration"
    wall, t = run.info.get("wall_seconds"), run.info.get("time")
    rate = float(wall) / float(t) if wall and t else None

    def to_go(until: float) -> str:
        togo = max(until - now, 0.0)
        return f"{togo:.4g} to go" + ("" if rate is None else f", ~{togo * rate / 3600:.2g} h")

    text = f"  ends at t = {end:.5g} ({why}): {to_go(end)}"
    if rate is not None:
        text += f" at its pace so far ({rate:.3g} s per sqrt(D/g))"
    if earliest is not None and earliest[0] < end:
        text += f"; at the earliest t = {earliest[0]:.5g} ({earliest[1]}): {to_go(earliest[0])}"
    return text


def _steady_span(run: RunData) -> float:
    """The run's run.steady_span (the drift test's span), DEFAULT_STEADY_SPAN without one."""
    return float((run.scene.get("run") or {}).get("steady_span", DEFAULT_STEADY_SPAN))


def trend(run: RunData, span: float | None = None, n_blocks: int = TREND_BLOCKS) -> tuple[float, float, float] | None:
    """(d ln KE/dt, its standard error [sqrt(g/D)], the span fitted) over the last `span`
    of the run's kinetic energy (default `_steady_span`): `summary.growth_rate` from
    t_end - span. None without 2 * n_blocks samples there or with a zero mean."""
    if kinetic_energy_series(run) is None:
        return None
    ke = run.timeseries["kinetic_energy"]
    t = ke[TIME].values
    t_from = t[-1] - (_steady_span(run) if span is None else span)
    try:
        est = growth_rate(ke, t_from=t_from, n_blocks=n_blocks)
    except ValueError:  # too few samples, or a zero mean
        return None
    return est.value, est.error, float(t[-1] - t[t >= t_from][0])


def trend_text(run: RunData) -> str | None:
    """'  drift over the last S ...: KE ±x %' (`trend`, as the drift test measures it), or None."""
    tr = trend(run)
    if tr is None:
        return None
    rate, err, span = tr
    sig = f"{abs(rate) / err:.1f} σ" if err > 1e-9 * abs(rate) else "no scatter about the line"
    return (f"  drift over the last {span:.0f} (the line through {TREND_BLOCKS} block means, "
            f"over their mean): KE {rate * span:+.1%} ± {err * span:.1%} ({sig})")


def history_text(run: RunData, every: float | None = None, rows: int = DEFAULT_ROWS, chain: bool = False) -> str:
    """The text `chute history` prints for one run."""
    holder = run_holder(run.path)
    lines = [f"{run.path}: {_level(run)}, t = {_t_end(run):g} sqrt(D/g), outcome {_outcome(run)}"
             + (f", being run now ({holder})" if holder else "")]
    if chain:
        links = _chain(run)
        if len(links) > 1:
            lines.append("  started from (the drop's clock):")
            for r, t0 in links[:-1]:
                last = tail_energy(r)
                ke = f", KE {last[0]:.3g} over its last {last[1]:.0f}" if last else ""
                lines.append(f"    {r.path.parent.name}/{r.path.name}: t = {t0:g}-{t0 + _t_end(r):g}"
                             f" ({_level(r)}, {_outcome(r)}{ke})")
            lines.append(f"  this run: t = {links[-1][1]:g}-{links[-1][1] + _t_end(run):g} on that clock")
    bins = energy_bins(run, every, rows)
    if bins:
        lines += ["  kinetic energy per grain [m g D] by time [sqrt(D/g)]:",
                  "    " + "  ".join(f"{t0:g}-{t1:g}: {m:.3g}±{s:.2g}" for t0, t1, m, s in bins[:4])]
        for k in range(4, len(bins), 4):
            lines.append("    " + "  ".join(f"{t0:g}-{t1:g}: {m:.3g}±{s:.2g}" for t0, t1, m, s in bins[k:k + 4]))
    else:
        lines.append("  no kinetic energy recorded yet")
    for extra in (trend_text(run), remaining(run)):
        if extra:
            lines.append(extra)
    wins = window_rows(run, rows)
    if wins:
        lines += [f"  averaging windows (*: {steady_windows_note(run.fields)}):",
                  "    window [sqrt(D/g)]   KE [m g D]   mu_w     surface curvature [D]"]
        for w in wins:
            lines.append(f"    {'*' if w['steady'] else ' '}{w['start']:8g}-{w['end']:<8g}  "
                         f"{w['kinetic_energy']:10.4g}   {w['wall_friction']:.4f}   {w['surface_curvature']:+.2f}")
    return "\n".join(lines)


def expand(paths) -> list[Path]:
    """Run directories of `paths`: each one with timeseries.nc, or else its point
    subdirectories that have one (a sweep)."""
    out = []
    for p in map(Path, paths):
        if (p / TIMESERIES_FILE).is_file():
            out.append(p)
        else:
            out += sorted(d for d in p.glob("*") if (d / TIMESERIES_FILE).is_file())
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="chute history", description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", help="run directories (or sweep directories: each point)")
    p.add_argument("--every", type=float, metavar="DT",
                   help="bin width of the kinetic energy table [sqrt(D/g)] (default: a round "
                        "width giving at most max(--last, 12) bins over the run)")
    p.add_argument("--last", type=int, default=DEFAULT_ROWS, metavar="N",
                   help="show the last N bins and windows (0: all; default 12)")
    p.add_argument("--chain", action="store_true",
                   help="first list the runs each run started from, on the drop's clock")
    args = p.parse_args(argv)
    if args.every is not None and not args.every > 0:
        p.exit(2, f"chute history: --every {args.every:g}: the bin width must be > 0\n")
    if args.last < 0:
        p.exit(2, f"chute history: --last {args.last}: give a number of rows >= 0 (0: all)\n")
    runs = expand(args.runs)
    if not runs:
        p.exit(2, f"chute history: no {TIMESERIES_FILE} in {', '.join(args.runs)} (nor in "
                  f"their subdirectories): give a run or sweep directory\n")
    for k, d in enumerate(runs):
        try:
            run = load_run(d)
        except DamagedFile as exc:
            p.exit(2, f"chute history: {exc}\n")
        print(("\n" if k else "") + history_text(run, args.every, args.last, args.chain))
    return 0
