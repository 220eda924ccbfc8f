"""What a library start saves (issue 40, item 3): the same scene run from the drop and from
`--start-from library:nearest`, compared on time to steady, CPU time and the steady state
each reaches. The saving counts only if both reach the same state: the steady averages must
agree within their errors (a start from another branch would save time and be wrong).

The committed example (plan `inputs/brodu2013/campaign/library-example.toml`): the paper's
channel at 21.5 deg at `spc10-cal`, until steady then one 500-long window; no committed
state lies at 21.5, so the library's nearest is a neighbour's.

    .venv/bin/python bench/library_start.py                    # the committed example
    .venv/bin/python bench/library_start.py DROP_RUN LIBRARY_RUN [--out FILE.md]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from analysis.stats import Estimate, estimate_inefficiencies, window_inefficiency
from analysis.summary import load_run, measure_run, run_cpu_hours, time_to_steady

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "results" / "library-example"
#: (key in RunSummary.estimates, label, format)
OBSERVABLES = [("kinetic_energy", "KE [m g D]", "{:.2f}"), ("wall_friction", "μ_w", "{:.4f}"),
               ("V_s_measured", "V_s [√(gD)]", "{:.2f}"), ("H_p", "H_p [D]", "{:.2f}"),
               ("nu_bar", "ν̄", "{:.3f}")]
#: two steady averages of one state differ by less than this many combined standard errors
AGREE_SIGMA = 2.0


def _start(path: Path) -> str:
    for name in ("started_from.txt",):
        p = path / name
        if p.is_file():
            return p.read_text().strip()
    return "the drop"


def _g(g: float | None) -> str:
    return "the KE's (no wall forces in its time series)" if g is None else f"{g:.2g} (its own)"


def describe(path: Path) -> dict:
    """Time to steady, CPU hours and the steady averages of one complete run."""
    run = load_run(path)
    s = measure_run(run)
    tts = time_to_steady(run)
    if tts is None:  # a run still averaging: the detection is recorded as steady_since
        since = float(run.attrs.get("steady_since", -1.0))
        span = float(run.scene.get("run", {}).get("steady_span", 0.0))
        if since >= 0:
            tts = Estimate(value=max(since - span, 0.0), error=0.5 * float(
                run.scene.get("run", {}).get("checkpoint_every", 0.0)), n=1,
                method="steady_since minus steady_span (still running)")
    g_w = window_inefficiency(run.fields, run.timeseries)  # measure_run applies it
    t_end = float(run.info.get("time", float("nan")))
    cpu_h = run_cpu_hours(run)
    per_time = (cpu_h / t_end) if cpu_h and t_end > 0 else float("nan")
    return {
        "path": path, "start": _start(path), "outcome": run.info.get("outcome"),
        "regime": s.regime, "t_end": t_end,
        "steady_at": tts.value if tts else float("nan"),
        "cpu_h": cpu_h if cpu_h is not None else float("nan"),
        "cpu_h_to_steady": (tts.value * per_time) if tts else float("nan"),
        "estimates": s.estimates, "g_windows": g_w,
        "g_mu": estimate_inefficiencies(run.fields, run.timeseries).get("wall_friction"),
    }


def _fmt(est, fmt: str) -> str:
    if est is None or not math.isfinite(est.value):
        return "—"
    return f"{fmt.format(est.value)} ± {fmt.format(est.error)}"


def compare(drop: Path, library: Path) -> str:
    a, b = describe(drop), describe(library)
    rel = lambda p: str(p.resolve().relative_to(ROOT)) if p.resolve().is_relative_to(ROOT) else str(p)
    lines = ["# A library start against the drop (issue 40, item 3)", "",
             "Written by `bench/library_start.py`. Time to steady: where the drift test's first "
             "drift-free span begins (`analysis.summary.time_to_steady`, ± half the checkpoint "
             "interval); CPU hours: what the run's rank received (run_info.json `cpu_seconds`), "
             "to steady in proportion of simulated time. Steady averages over the run's steady "
             "windows (`analysis.summary.measure_run`); the errors of the per-window observables "
             "(μ_w, V_s, H_p, ν̄) multiplied by the square root of the kinetic energy's "
             "statistical inefficiency in windows, g (`analysis.stats.window_inefficiency`), where g > 1; "
             "μ_w's by its own g where the time series has the per-sample wall forces (runs since session 32: "
             "the larger of that series' and its windows', `analysis.stats.estimate_inefficiencies`).", "",
             "| | from the drop | from the library |", "|---|---|---|",
             f"| run | {rel(a['path'])} | {rel(b['path'])} |",
             f"| start | {a['start']} | {b['start']} |",
             f"| outcome, regime | {a['outcome']}, {a['regime']} | {b['outcome']}, {b['regime']} |",
             f"| time to steady [√(D/g)] | {a['steady_at']:.0f} | {b['steady_at']:.0f} |",
             f"| run length [√(D/g)] | {a['t_end']:.0f} | {b['t_end']:.0f} |",
             f"| CPU-h to steady | {a['cpu_h_to_steady']:.2f} | {b['cpu_h_to_steady']:.2f} |",
             f"| CPU-h in all | {a['cpu_h']:.2f} | {b['cpu_h']:.2f} |",
             f"| g of KE [windows] | {a['g_windows']:.2g} | {b['g_windows']:.2g} |",
             f"| g of μ_w [windows] | {_g(a['g_mu'])} | {_g(b['g_mu'])} |"]
    verdicts = []
    for key, label, fmt in OBSERVABLES:
        ea, eb = a["estimates"].get(key), b["estimates"].get(key)
        lines.append(f"| {label} | {_fmt(ea, fmt)} | {_fmt(eb, fmt)} |")
        if ea is not None and eb is not None and all(map(math.isfinite, (ea.value, eb.value))):
            err = math.hypot(ea.error, eb.error)  # NaN where a run has no error (one window)
            z = (eb.value - ea.value) / err if math.isfinite(err) and err > 0 else float("nan")
            verdicts.append((label, eb.value - ea.value, z))
    # the same state only if every observable has an error and agrees within it
    same = bool(verdicts) and all(math.isfinite(z) and abs(z) <= AGREE_SIGMA for _, _, z in verdicts)
    lines += ["", "Library minus drop: " + "; ".join(
        f"{label} {d:+.3g} ({z:+.1f} σ)" if math.isfinite(z) else f"{label} {d:+.3g} (no error)"
        for label, d, z in verdicts) + ".", ""]
    # the saving is the time to steady's: the averaging after it is the targets' and the
    # same for both (a run still averaging has a shorter record, not a cheaper one)
    saved = (1.0 - b["cpu_h_to_steady"] / a["cpu_h_to_steady"]
             if a["cpu_h_to_steady"] > 0 else float("nan"))
    if same:
        lines.append(f"**Same state** (every observable within {AGREE_SIGMA:g} σ): the library "
                     f"start reached steady at t = {b['steady_at']:.0f} against the drop's "
                     f"{a['steady_at']:.0f}, {b['cpu_h_to_steady']:.2f} CPU-h to steady against "
                     f"{a['cpu_h_to_steady']:.2f}: {100 * saved:.0f} % saved.")
    else:
        lines.append(f"**Not shown to be the same state** (an observable differs by more than "
                     f"{AGREE_SIGMA:g} σ, or has no error): the saving ({100 * saved:.0f} % of the "
                     "CPU-h to steady) is not a saving until the difference is explained.")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("drop", nargs="?", default=str(EXAMPLE / "drop-21.5"))
    p.add_argument("library", nargs="?", default=str(EXAMPLE / "library-21.5"))
    p.add_argument("--out", help="also write the table to this markdown file")
    args = p.parse_args(argv)
    text = compare(Path(args.drop), Path(args.library))
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
