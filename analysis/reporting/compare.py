"""Every steady observable of one run against a reference run, with errors (`chute compare`).

    chute compare REFERENCE CANDIDATE [--out TABLE.md] [--nc TABLE.nc] [--plot KE.png]
                  [--profiles PROFILES.png] [--sigma K]
                  [--reference-span T0:T1] [--candidate-span T0:T1]

With --out, the table links the figures drawn (--plot, --profiles), relative to it; it
names each run by the path given, or, for an absolute one, by its place in its tree
(`runs:SWEEP/POINT`, `results:SWEEP/POINT`: `run_name`).

It verifies the fast-forward protocol: (a) the paper's settings
from the drop, (b) a cheap level from the drop and then the paper's settings from
where it got (`chute sweep --start-from`); the table is (b) - (a). It works for any two
runs of the same scene (two seeds, two lengths L, two fidelity levels).

Each quantity of `analysis.summary.QUANTITIES` that both runs measure is compared over
each run's own steady windows (`measure_run`: block errors over the windows, fit errors
for a single window, trend-aware errors for the kinetic energy):

    difference = candidate - reference,  sigma = sqrt(err_ref^2 + err_cand^2),
    agrees     = |difference| <= K sigma   (K = 2 by default).

`--reference-span` / `--candidate-span` average a run over its windows within [T0, T1]
of its own clock instead (T1 empty: to its last window): an oscillating flow whose KE
wanders over hundreds of sqrt(D/g) is better measured over every window after its
transient than over the 500 its steady test picked.

A single window has no window-to-window scatter; its fit errors are what is left, and
they are smaller than the run-to-run scatter, so a disagreement there is flagged but may
still be within what two seeds give: compare with two reference seeds before concluding.
A quantity with an error in one run only (one averaging window in the other) takes that
error for both runs (the same scene averaged as long; `error_one_sided` = 1, "*" in the
table); with an error in neither, `agrees` is -1 ("n/a"): not told.

Costs: CPU hours each run received (run_info.json), plus, for a run that started from
another (`start_source.json` of `chute sweep --start-from`, `started_from.txt`), the
cost of the run it started from when that directory is found: the fast-forward's cost
is its cheap stage plus its faithful stage.

Reporting (analysis.reporting): imports the pure analysis (summary, profiles, _common) and
study.rundir (the run directory's file names); imported by the report's rows, the
campaign, history and library. Must not import the report or the campaign (they import
it), nor study's engine or workflow.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import tomllib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import xarray as xr

from study.rundir import RunDir, StartRef, read_started_from

from .._common import attrs, load_toml, read_start_source, start_path, start_source_dir
from ..summary import QUANTITIES, RunData, load_run, measure_run, run_cpu_hours

#: a difference within this many standard errors counts as agreement
DEFAULT_SIGMA = 2.0
#: quantities that are about the transient or the protocol, not the steady state
NOT_STEADY = ("time_to_steady", "time_to_arrest", "averaging_time")


def _source_dir(run: RunData) -> Path | None:
    """The run directory a run started from (start_source.json, or an older
    started_from.txt), in the run's own results tree: the recorded SWEEP/POINT beside the
    run's sweep (`_common.start_source_dir`; the recorded path is of the machine that ran
    it and is never read), or None."""
    return start_source_dir(run.path)


def start_time(run: RunData, src: RunData) -> float | None:
    """The time, on `src`'s clock, of the state `run` started from: start_source.json's
    time; for an older `started_from.txt`, the time of its restart file's step in the
    source's time series, or of its compact state (state.json). None when unknown."""
    rec = read_start_source(run.path)
    if rec is not None:
        return float(rec["time"])
    path = start_path(run.path)  # started_from.txt's (start_source.json has none here)
    if path is None:
        return None
    m = re.fullmatch(r"restart\.(\d+)", path.name)
    ts = src.timeseries
    if m and ts is not None and "step" in ts.coords:
        steps = np.asarray(ts["step"].values, dtype=float)
        if steps.size and steps[0] <= int(m.group(1)) <= steps[-1]:
            return float(np.interp(int(m.group(1)), steps, np.asarray(ts["t"].values, float)))
    if path.suffix == ".npz":
        try:
            return float(json.loads(RunDir(src.path).state_record.read_text())["time"])
        except (OSError, ValueError, KeyError, TypeError):
            pass
    return None


def on_disk_source(run: RunData) -> tuple[RunData | None, float | None]:
    """The run `run` started from, loaded from where its record points (`_source_dir`),
    and the time of the state it took (`start_time`); (None, None) from the drop or
    when the source is not found here."""
    d = _source_dir(run)
    if d is None:
        return None, None
    src = load_run(d)
    return src, start_time(run, src)


def recorded_source(run: RunData) -> tuple[RunData | None, None]:
    """`on_disk_source` without loading data: the source as its path and scene.toml only
    (its angle, its own start records), for a walk over starts and angles that reads no
    netCDF (`ancestry(run, recorded_source)`); the time is not looked up (None)."""
    d = _source_dir(run)
    if d is None:
        return None, None
    scene_toml = RunDir(d).scene
    scene = tomllib.loads(scene_toml.read_text()) if scene_toml.is_file() else {}
    return RunData(path=d, scene=scene), None


def recorded_cost_source(run: RunData) -> tuple[RunData | None, None]:
    """`recorded_source` with the source's run_info.json as well: what a cost chain
    reads (its path and its CPU seconds), without the source's netCDF files
    (`on_disk_source` loads them: 59 of the 485 s of the report's regeneration,
    profiled in session 37, went to loading the sources of cost chains)."""
    d = _source_dir(run)
    if d is None:
        return None, None
    rd = RunDir(d)
    scene = load_toml(rd.scene) if rd.scene.is_file() else {}  # DamagedFile, as load_run
    try:
        info = json.loads(rd.run_info.read_text()) if rd.run_info.is_file() else {}
    except json.JSONDecodeError:
        info = {}  # as load_run reads a damaged run_info.json
    return RunData(path=d, scene=scene, info=info), None


def ancestry(run: RunData, source_of: Callable = on_disk_source,
             limit: int = 50) -> list[tuple[RunData, float | None]]:
    """[(run, t)] of `run` and the runs it descends from, nearest first: the run itself,
    the run it started from, the one that started from, and so on. `t` is the time, on
    the next entry's clock, of the state the entry started from (None for the last
    entry). `source_of(run)` gives (source run or None, time or None): `on_disk_source`
    follows the records on disk; `campaign` looks sources up among the runs it
    loaded. The walk stops where a source is not found (the drop, or a source
    elsewhere: the caller tells them apart with the last entry's records), at a run
    seen before, or after `limit` sources."""
    chain: list[tuple[RunData, float | None]] = []
    seen = set()
    cur: RunData | None = run
    while cur is not None and str(cur.path.resolve()) not in seen and len(chain) <= limit:
        seen.add(str(cur.path.resolve()))
        src, t = source_of(cur)
        chain.append((cur, t if src is not None else None))
        cur = src
    if chain and chain[-1][1] is not None:  # stopped at a run seen before, or at the limit
        chain[-1] = (chain[-1][0], None)
    return chain


def cost_chain(run: RunData) -> list[tuple[str, float | None]]:
    """[(directory, CPU hours)] of the run and the runs it started from, newest first."""
    return [(str(r.path), run_cpu_hours(r)) for r, _ in ancestry(run, recorded_cost_source)]


def run_name(path: str | Path) -> str:
    """How a comparison names a run: a relative path as given (`results/SWEEP/POINT`),
    an absolute one by its place in its tree (`results:SWEEP/POINT` inside a results
    tree, else `runs:SWEEP/POINT`, the runs directory it lies in: `StartRef.of`), never
    the machine's path (results/README.md's policy: no absolute path in committed text)."""
    p = Path(path)
    if not p.is_absolute():
        return p.as_posix()
    p = p.resolve()
    ref = StartRef.of(p, p)
    return ref.text() if ref.root is not None else p.name


def _start_note(run: RunData) -> str:
    r = read_start_source(run.path)
    if r is not None:
        found = "" if _source_dir(run) is not None else " (not found here: its cost is not counted)"
        return (f"started from {StartRef.from_record(r).text()} at t = {r['time']:g} "
                f"({r.get('outcome', '?')}){found}")
    ref = read_started_from(run.path)
    if ref is not None:
        return "started from " + ref.text()
    return "started from the drop"


def _span(run: RunData, span: tuple[float, float | None] | None):
    """(t0, t1) for measure_run (t1 None: the end of the run's last window), or None."""
    if span is None:
        return None
    t0, t1 = span
    if t1 is None:
        t1 = float(np.max(run.fields["window_end"].values))
    return float(t0), float(t1)


def _span_note(span) -> str:
    return "its steady windows" if span is None else f"its windows within t = {span[0]:g}-{span[1]:g}"


def compare_runs(reference: str | Path, candidate: str | Path,
                 sigma: float = DEFAULT_SIGMA,
                 reference_span: tuple[float, float | None] | None = None,
                 candidate_span: tuple[float, float | None] | None = None) -> xr.Dataset:
    """The comparison as a Dataset with dim `quantity` (see the module docstring); a span
    (t0, t1) averages that run over its windows within it (own clock) instead of its
    steady windows."""
    for d in (reference, candidate):
        if not Path(d).is_dir():
            raise FileNotFoundError(f"{d}: no such run directory")
    ra, rb = load_run(reference), load_run(candidate)
    for r in (ra, rb):
        if r.fields is None:
            raise ValueError(f"{r.path}: no completed averaging window ({RunDir.FIELDS}): nothing "
                             f"steady to compare yet")
    span_a, span_b = _span(ra, reference_span), _span(rb, candidate_span)
    sa, sb = measure_run(ra, span=span_a), measure_run(rb, span=span_b)
    keys = [k for k in QUANTITIES if k in sa.estimates and k in sb.estimates]
    va = np.array([sa.estimates[k].value for k in keys])
    ea = np.array([sa.estimates[k].error for k in keys])
    vb = np.array([sb.estimates[k].value for k in keys])
    eb = np.array([sb.estimates[k].error for k in keys])
    diff = vb - va
    # a quantity measured in one window has no error: take the other run's for both (the
    # same scene averaged as long), flagged; with neither, agreement cannot be told
    one_sided = np.isfinite(ea) != np.isfinite(eb)
    ea_, eb_ = np.where(np.isfinite(ea), ea, eb), np.where(np.isfinite(eb), eb, ea)
    err = np.hypot(ea_, eb_)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(va != 0, diff / np.abs(va), np.nan)
        zscore = np.where(err > 0, diff / err, np.where(diff == 0, 0.0, np.inf))
        zscore = np.where(np.isnan(err) & (diff != 0), np.nan, zscore)  # not told: no z
    told = np.isfinite(err) | (diff == 0)
    agrees = np.where(told, (np.abs(diff) <= sigma * np.nan_to_num(err)).astype(np.int8), -1)
    steady = np.array([k not in NOT_STEADY for k in keys])
    units = [QUANTITIES[k][1] for k in keys]
    ds = xr.Dataset(
        {"reference": ("quantity", va, attrs("reference run's value", "see units")),
         "reference_error": ("quantity", ea, attrs("its standard error", "see units")),
         "candidate": ("quantity", vb, attrs("candidate run's value", "see units")),
         "candidate_error": ("quantity", eb, attrs("its standard error", "see units")),
         "difference": ("quantity", diff, attrs("candidate minus reference", "see units")),
         "difference_error": ("quantity", err, attrs("standard error of the difference", "see units")),
         "relative_difference": ("quantity", rel, attrs("difference / |reference|", "1")),
         "z": ("quantity", zscore, attrs("difference / its standard error", "1")),
         "agrees": ("quantity", agrees.astype(np.int8),
                    attrs(f"1 if |difference| <= {sigma:g} standard errors, 0 if not, -1 if "
                          f"neither run has an error for it", "1")),
         "error_one_sided": ("quantity", one_sided.astype(np.int8),
                             attrs("1 if only one run had an error, taken for both", "1")),
         "steady_observable": ("quantity", steady.astype(np.int8),
                               attrs("1 for a steady-state observable, 0 for a protocol time", "1"))},
        coords={"quantity": keys, "units": ("quantity", units),
                "long_name": ("quantity", [QUANTITIES[k][0] for k in keys])})
    ca, cb = cost_chain(ra), cost_chain(rb)
    ds.attrs.update({
        "title": "chute-study comparison of two runs", "Conventions": "CF-1.8",
        "reference": run_name(ra.path), "candidate": run_name(rb.path), "sigma": sigma,
        "reference_regime": sa.regime or "", "candidate_regime": sb.regime or "",
        "reference_outcome": str(ra.attrs.get("outcome", "")),
        "candidate_outcome": str(rb.attrs.get("outcome", "")),
        "reference_start": _start_note(ra), "candidate_start": _start_note(rb),
        "reference_averaged_over": _span_note(span_a), "candidate_averaged_over": _span_note(span_b),
        "reference_cpu_hours": _total(ca), "candidate_cpu_hours": _total(cb),
        "reference_cost_chain": json.dumps(ca), "candidate_cost_chain": json.dumps(cb)})
    return ds


def _total(chain) -> float:
    vals = [h for _, h in chain]
    return float("nan") if any(h is None for h in vals) else float(sum(vals))


def _fmt(v: float, e: float | None = None) -> str:
    def one(x):
        if not math.isfinite(x):
            return "nan"
        return f"{x:.4g}" if abs(x) >= 1e-3 or x == 0 else f"{x:.2e}"
    return one(v) if e is None else f"{one(v)} ± {one(e)}"


def markdown(ds: xr.Dataset) -> str:
    """The comparison as a Markdown table with its header lines."""
    a, b = ds.attrs["reference"], ds.attrs["candidate"]
    over_a = ds.attrs.get("reference_averaged_over", "its steady windows")
    over_b = ds.attrs.get("candidate_averaged_over", "its steady windows")
    lines = [f"Reference: `{a}` ({ds.attrs['reference_start']}; outcome "
             f"{ds.attrs['reference_outcome'] or '?'}, regime {ds.attrs['reference_regime'] or '?'}, "
             f"{_fmt(ds.attrs['reference_cpu_hours'])} CPU-h; averaged over {over_a})",
             "",
             f"Candidate: `{b}` ({ds.attrs['candidate_start']}; outcome "
             f"{ds.attrs['candidate_outcome'] or '?'}, regime {ds.attrs['candidate_regime'] or '?'}, "
             f"{_fmt(ds.attrs['candidate_cpu_hours'])} CPU-h including the runs it started from; "
             f"averaged over {over_b})",
             "",
             f"Agreement: |candidate - reference| <= {ds.attrs['sigma']:g} standard errors of the "
             f"difference.",
             "",
             "| quantity | units | reference | candidate | candidate - reference | relative | z | agrees |",
             "|---|---|---|---|---|---|---|---|"]
    for i, q in enumerate(ds.quantity.values):
        r = ds.isel(quantity=i)
        rel = float(r.relative_difference)
        lines.append(
            f"| {q}{'' if int(r.steady_observable) else ' (protocol)'} | {str(r.units.values)} | "
            f"{_fmt(float(r.reference), float(r.reference_error))} | "
            f"{_fmt(float(r.candidate), float(r.candidate_error))} | "
            f"{_fmt(float(r.difference), float(r.difference_error))} | "
            f"{'' if not math.isfinite(rel) else f'{100 * rel:+.1f} %'} | "
            f"{_fmt_z(float(r.z))}{'*' if int(r.get('error_one_sided', 0)) else ''} | "
            f"{_AGREES[int(r.agrees)]} |")
    st = ds.where(ds.steady_observable == 1, drop=True)
    n = st.sizes.get("quantity", 0)
    n_ok = int((st.agrees == 1).sum()) if n else 0
    n_na = int((st.agrees == -1).sum()) if n else 0
    lines += ["", f"{n_ok} of {n} steady observables agree"
              + (f" ({n_na} without an error in either run: not told)" if n_na else "") + "."]
    if "error_one_sided" in ds and int(ds.error_one_sided.sum()):
        lines.append("* only one run has an error for it (one averaging window in the other): "
                     "its error is taken for both.")
    return "\n".join(lines) + "\n"


_AGREES = {1: "yes", 0: "**no**", -1: "n/a"}


def _fmt_z(z: float) -> str:
    """A z-score, or "—" when neither run has an error (not told)."""
    return "—" if math.isnan(z) else f"{z:+.1f}"


def _chain(run: RunData) -> list[tuple[RunData, float]]:
    """[(run, offset)] of a run and the runs it started from, oldest first, with each
    run's time offset on the oldest one's clock (a run started from another at that
    run's time t0 has offset t0 + the other's offset; an unknown t0 counts 0)."""
    out, offset = [], 0.0
    for r, t in reversed(ancestry(run)):
        offset += t or 0.0
        out.append((r, offset))
    return out


def plot_histories(reference, candidate, path) -> Path:
    """The kinetic-energy histories of both runs (and of the runs they started from, on
    one clock), with each run's averaged windows shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .._common import steady_windows

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for top, style in ((load_run(reference), "-"), (load_run(candidate), "--")):
        for r, t0 in _chain(top):
            ts = r.timeseries
            if ts is None or "kinetic_energy" not in ts:
                continue
            ax.plot(np.asarray(ts["t"].values) + t0, ts["kinetic_energy"].values, style, lw=1.2,
                    label=f"{r.path.parent.name}/{r.path.name}" + (f" (from t = {t0:g})" if t0 else ""))
        f = top.fields
        if f is not None and "window_start" in f.coords:
            t0 = _chain(top)[-1][1]
            for i in steady_windows(f):
                ax.axvspan(float(f.window_start[i]) + t0, float(f.window_end[i]) + t0,
                           alpha=0.12, color="grey")
    ax.set_xlabel("t [sqrt(D/g)] (a run started from another continues that run's clock)")
    ax.set_ylabel("kinetic energy per grain [m g D]")
    ax.set_title("chute compare: kinetic energy histories (grey: averaged windows)", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def profile_curves(fields: xr.Dataset) -> dict[str, xr.DataArray]:
    """The steady-averaged profiles `plot_profiles` draws, from a run's fields.nc:
    `packing_fraction` nu(z) (y-averaged), `velocity_x_central` v_x(z) in the central
    part, `temperature` T(z) (y-averaged, above z0), `velocity_x_transverse` v_x(y)
    (z-averaged); heights with nu < DILUTE_PACKING_FRACTION are NaN in v_x(z) and T(z)."""
    from .. import profiles
    from .._common import DILUTE_PACKING_FRACTION, cell_mean, one_window

    f = one_window(fields)
    return {"packing_fraction": cell_mean(f["packing_fraction"], "y"),
            "velocity_x_central": profiles.central_velocity_profile(
                f, min_packing_fraction=DILUTE_PACKING_FRACTION),
            "temperature": profiles.temperature_profile(f, min_packing_fraction=DILUTE_PACKING_FRACTION),
            "velocity_x_transverse": profiles.transverse_velocity_profile(f)}


def plot_profiles(reference, candidate, path) -> Path:
    """Both runs' steady-averaged profiles on one figure, to see how two states of one
    scene differ (e.g. two steady states at one angle reached from different starts):
    the y-averaged packing fraction nu(z) (Fig. 6), the central v_x(z) (Fig. 13), the
    y-averaged granular temperature T(z) (Fig. 15) and the z-averaged v_x(y) (Fig. 12).
    Heights with nu < DILUTE_PACKING_FRACTION are not drawn in v_x(z) and T(z)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..profiles import grain_top

    runs = []
    for role, where in (("reference", reference), ("candidate", candidate)):
        run = load_run(where)
        if run.fields is None or not {"packing_fraction", "velocity_x",
                                       "granular_temperature"} <= set(run.fields.data_vars):
            raise ValueError(f"{where}: no {RunDir.FIELDS} with packing_fraction, velocity_x and "
                             f"granular_temperature: --profiles needs both runs' averaged fields")
        runs.append((f"{role}: {run.path.parent.name}/{run.path.name}", profile_curves(run.fields)))
    fig, axes = plt.subplots(2, 2, figsize=(10, 8), layout="constrained")
    (a_nu, a_v), (a_t, a_y) = axes
    top = 0.0
    for (label, c), style in zip(runs, ("-", "--")):
        nu, v, t, vy = (c[k] for k in ("packing_fraction", "velocity_x_central", "temperature",
                                       "velocity_x_transverse"))
        a_nu.plot(nu, nu["z"], style, label=label)
        a_v.plot(v, v["z"], style, label=label)
        a_t.plot(t, t["z"], style, label=label)
        a_y.plot(vy["y"], vy, style, label=label)
        top = max(top, min(grain_top(nu) + 1.0, float(nu["z"].max())))
    a_nu.set_xlabel("ν, y-averaged [1]")
    a_v.set_xlabel("v_x, central part [sqrt(g D)]")
    a_t.set_xlabel("T, y-averaged [g D]")
    for ax in (a_nu, a_v, a_t):
        ax.set_ylabel("z [D]")
        ax.set_ylim(0, top)
        ax.set_xlim(left=0)
    a_y.set_xlabel("y [D]")
    a_y.set_ylabel("v_x, z-averaged [sqrt(g D)]")
    a_y.set_ylim(bottom=0)
    a_nu.legend(fontsize=8, frameon=False)
    fig.suptitle("chute compare: steady-averaged profiles (solid: reference, dashed: candidate)",
                 fontsize=10)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _parse_span(text: str) -> tuple[float, float | None]:
    t0, sep, t1 = text.partition(":")
    try:
        span = float(t0), (float(t1) if t1.strip() else None)
    except ValueError:
        span = None
    if not sep or span is None or (span[1] is not None and span[1] <= span[0]):
        raise argparse.ArgumentTypeError(f"{text!r}: give the span as T0:T1 with T1 > T0, or T0: "
                                         f"(to the last window), e.g. 1100:")
    return span


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="chute compare", description=__doc__.split("\n\n")[0])
    p.add_argument("reference", help="reference run directory (e.g. the paper's settings)")
    p.add_argument("candidate", help="run directory compared with it")
    p.add_argument("--out", help="write the Markdown table here (default: print it)")
    p.add_argument("--nc", help="also write the comparison as netCDF")
    p.add_argument("--plot", metavar="PNG", help="also draw both kinetic-energy histories")
    p.add_argument("--profiles", metavar="PNG",
                   help="also draw both runs' averaged profiles: ν(z), central v_x(z), T(z), v_x(y)")
    p.add_argument("--sigma", type=float, default=DEFAULT_SIGMA,
                   help=f"agreement within this many standard errors (default {DEFAULT_SIGMA:g})")
    for who in ("reference", "candidate"):
        p.add_argument(f"--{who}-span", type=_parse_span, metavar="T0:T1",
                       help=f"average the {who} over its windows within t = T0-T1 of its own "
                            f"clock [sqrt(D/g)] (T1 empty: to its last window) instead of its "
                            f"steady windows")
    args = p.parse_args(argv)
    try:
        ds = compare_runs(args.reference, args.candidate, sigma=args.sigma,
                          reference_span=args.reference_span, candidate_span=args.candidate_span)
    except (ValueError, FileNotFoundError) as exc:
        p.exit(2, f"chute compare: {exc}\n")
    # the figures first, so that the table written to --out links those drawn (a figure
    # is committed only where a markdown file links it: results/README.md, Policy)
    drawn, failed = [], None
    if args.plot:
        drawn.append((FIGURE_CAPTIONS["plot"], plot_histories(args.reference, args.candidate, args.plot)))
    if args.profiles:
        try:
            drawn.append((FIGURE_CAPTIONS["profiles"],
                          plot_profiles(args.reference, args.candidate, args.profiles)))
        except ValueError as exc:
            failed = f"chute compare: --profiles: {exc}\n"
    text = markdown(ds)
    if args.out:
        Path(args.out).write_text(text + figure_links(drawn, Path(args.out)))
        print(f"chute compare: wrote {args.out}")
    else:
        print(text, end="")
    if args.nc:
        ds.to_netcdf(args.nc)
        print(f"chute compare: wrote {args.nc}")
    for _, path in drawn:
        print(f"chute compare: wrote {path}")
    if failed:
        p.exit(2, failed)
    return 0


#: the caption of each figure `chute compare` draws, as the table links it
FIGURE_CAPTIONS = {"plot": "kinetic-energy histories", "profiles": "steady-averaged profiles"}


def figure_links(figures, table: Path) -> str:
    """The markdown lines that show `figures` ((caption, PNG path) pairs) in the table
    written to `table`, each path relative to the table's directory; '' without figures."""
    import os

    out = ""
    for caption, path in figures:
        where = Path(os.path.relpath(Path(path).resolve(), Path(table).resolve().parent)).as_posix()
        out += f"\n![{caption}]({where})\n"
    return out
