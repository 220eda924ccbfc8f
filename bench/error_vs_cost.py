"""Standard error of mu_w and KE against CPU-hours per steady state, from the committed runs
(issue 37, item 5): the old protocol (time to steady + a fixed 500 sqrt(D/g) of averaging),
the new one (the same time to steady + averaging until the target errors of
run.until = "error" are met) and the cheap start (spc10-cal to steady, then the paper's
settings from that state). No simulation: the committed time series and fields only.

Per committed run at the paper's settings (results/reproduction/theta_deg=*: the runs the
reproduction uses, fidelity_level "paper"; brodu2013-ff for the cheap start) and spc10-cal
(results/brodu2013-spc10cal/theta_deg=*), as a function of the averaging length T after
the run's steady_since (T = 50, 75, ..., the full steady span):

- **KE**: relative standard error of the mean over [steady_since, steady_since + T], the
  larger of (a) the until = "error" loop's own estimate (`study.workflow.steady.mean_error`:
  variance and statistical inefficiency over the average and the run.steady_span before
  it) and (b) `analysis.stats`'s block average (10 blocks) and integrated-autocorrelation
  error over the average alone;
- **mu_w**: fields.nc has it per window only (`wall_friction`, 100-long windows at the
  committed runs' settings, 5 in a 500 average; timeseries.nc has no wall force). Its
  error is extrapolated from the scatter s_W of the W-long windows of the run's whole
  steady span: SE(T) = s_W sqrt(g_W W / T), g_W = max(1, KE's correlation time / W).
  It uses the whole span's windows at every T (it is what the error is, not what a loop
  would estimate at T), with the uncertainty of a standard deviation of 5 values
  (+-35 %).

Costs: CPU-seconds per sqrt(D/g) measured with bench/contact_speed.py (session 28's run 3:
chute with its samplers, one rank, best of 3 interleaved rounds, 3,000 steps, from the
committed 16 and 21 deg states, the campaign paused; COST_JSON, the costs rules.toml
holds): 16 deg's for angles <= 18, 21 deg's above. The runs' recorded cpu_seconds (taken under load with older commands, stale by up to 2.3x,
issue 37) are only printed beside, as "recorded".

Protocols per angle (the time to steady is the same for old and new):
- time to steady: a run from the drop (16, 21 deg): its steady_since at the paper's cost;
  a fast-forwarded run (brodu2013-ff: paper's settings from a spc10-cal state): the
  spc10-cal run up to the state it started from (start_source.json's time: that run's
  time to steady and its 500 of averaging, as it was run) at spc10-cal's cost + the ff
  run's steady_since at the paper's cost. A spc10-cal run that itself continued another
  angle's state (started_from.txt) is charged from its own start: the earlier link is
  charged to its own angle.
- old: + 500 of averaging at the paper's cost;
- new: + T_new, the first T (on the 25 grid of the error loop's windows, at least
  max(run.min_average, MIN_WINDOWS x ERROR_WINDOW): the loop has no mu_w error before 8
  windows of 25) at which both errors are within target; the full span if never (flagged);
- cheap start: spc10-cal to its steady_since only (the ff runs actually started from the
  end of its 500 average: this variant was not run as such) at spc10-cal's cost + the ff
  run's steady_since + its T_new at the paper's cost.
The trend check (`steady.trend_check`) is run on every average: one that fails it would
be dropped by the adopted loop.

    .venv/bin/python bench/error_vs_cost.py     # ~20 s; bench/results/error-vs-cost/README.md,
                                                # bench/figures/error_vs_cpu_hours.png
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass, field, fields as dc_fields
from pathlib import Path

import numpy as np
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analysis import stats  # noqa: E402
from study.scene import ERROR_WINDOW, Run, TargetError  # noqa: E402
from study.workflow import steady  # noqa: E402

RESULTS = ROOT / "results"
OUT_DIR = ROOT / "bench" / "results" / "error-vs-cost"
FIGURE = ROOT / "bench" / "figures" / "error_vs_cpu_hours.png"

#: The cost measurement read: bench/contact_speed.py's JSON of session 28's run 3 (idle
#: machine, campaign paused, the levels' rounds interleaved, best of 3; the costs
#: inputs/fidelity/rules.toml holds), bench/results/cost-idle/README.md.
COST_JSON = ROOT / "bench" / "results" / "cost-idle" / "run3-s28.json"


def _costs(path: Path = COST_JSON) -> dict[str, tuple[float, float]]:
    """CPU-s per sqrt(D/g) of the paper's settings and spc10-cal, (16 deg dense state,
    21 deg convective state): each level's cpu_per_step / dt in `path`."""
    data = json.loads(path.read_text())
    by_state = {}
    for key, levels in data.items():
        if key.endswith(":levels"):
            by_state[Path(key[: -len(":levels")]).name] = levels
    out = {}
    for level in ("paper", "spc10-cal"):
        out[level] = tuple(round(by_state[s][level]["cpu_per_step"] / by_state[s][level]["dt"], 2)
                           for s in ("16", "21"))
    return out


#: CPU-s per sqrt(D/g), idle core (issue 37): (16 deg dense state, 21 deg convective state).
COSTS = _costs()
#: Angles up to this use the 16 deg state's cost, above it the 21 deg state's.
DENSE_UP_TO = 18.0
OLD_AVERAGE = 500.0
#: The issue's figure for today: 48.1 core-hours for 11 angles, from the recorded costs.
TODAY_MEDIAN = 4.4
TODAY_SWEEP_TARGET = 15.0
TARGETS = TargetError()
MU_TARGET = float(TARGETS.mu_w)
KE_TARGET = float(TARGETS.kinetic_energy)
MIN_AVERAGE = float({f.name: f.default for f in dc_fields(Run)}["min_average"])
#: The loop has a mu_w error from MIN_WINDOWS windows of ERROR_WINDOW on.
FLOOR = max(MIN_AVERAGE, steady.MIN_WINDOWS * ERROR_WINDOW)
GRID = ERROR_WINDOW


def cost(level: str, theta: float) -> float:
    dense, conv = COSTS[level]
    return dense if theta <= DENSE_UP_TO else conv


def first_met(T, mu_err, ke_err, *, floor: float = None, mu_target: float = None,
              ke_target: float = None) -> tuple[float, bool]:
    """(T_new, met): the first T >= floor at which both errors are within their targets;
    (the last T, False) when none is."""
    floor = FLOOR if floor is None else floor
    mu_target = MU_TARGET if mu_target is None else mu_target
    ke_target = KE_TARGET if ke_target is None else ke_target
    T = np.asarray(T, dtype=float)
    ok = (T >= floor - 1e-9) & (np.asarray(mu_err) <= mu_target) & (np.asarray(ke_err) <= ke_target)
    if not ok.any():
        return float(T[-1]), False
    return float(T[np.flatnonzero(ok)[0]]), True


def _local(directory: str) -> Path:
    """/root/chute-runs/<branch>/theta_deg=X -> results/<branch>/theta_deg=X."""
    p = Path(directory)
    return RESULTS / p.parent.name / p.name


@dataclass
class RunCurve:
    path: Path
    theta: float
    level: str
    ss: float
    t_end: float
    span: float
    recorded_h: float
    T: np.ndarray = field(default_factory=lambda: np.array([]))
    ke: np.ndarray = field(default_factory=lambda: np.array([]))       # relative SE
    ke_loop: np.ndarray = field(default_factory=lambda: np.array([]))  # the loop's alone
    mu: np.ndarray = field(default_factory=lambda: np.array([]))
    n_windows: int = 0
    t_new: float = float("nan")
    met: bool = False
    t_new_loop: float = float("nan")
    tau_ke: float = float("nan")          # KE's correlation time [sqrt(D/g)]
    t_kefloor: float = float("nan")       # T_new of the loop before session 32 (below)
    met_kefloor: bool = False

    @property
    def rel(self) -> str:
        return str(self.path.relative_to(RESULTS))

    def at(self, T: float) -> tuple[float, float]:
        i = int(np.argmin(np.abs(self.T - T)))
        return float(self.mu[i]), float(self.ke[i])

    def trend(self, t, ke, T: float) -> steady.TrendCheck:
        return steady.trend_check(t, ke, self.ss, self.ss + T)


def load(path: Path) -> tuple[RunCurve, np.ndarray, np.ndarray]:
    info = json.loads((path / "run_info.json").read_text())
    with xr.open_dataset(path / "timeseries.nc") as ts:
        t = ts["t"].values.astype(float)
        ke = ts["kinetic_energy"].values.astype(float)
        ss = float(ts.attrs.get("steady_since", -1.0) or -1.0)
    with xr.open_dataset(path / "fields.nc") as fl:
        ws = fl["window_start"].values.astype(float)
        we = fl["window_end"].values.astype(float)
        mu = fl["wall_friction"].values.astype(float)
    theta = float(path.name.split("=")[1].split("-")[0])
    rc = RunCurve(path=path, theta=theta, level=info.get("fidelity_level", "?"), ss=ss,
                  t_end=float(t[-1]), span=float(t[-1]) - ss,
                  recorded_h=float(info.get("cpu_seconds", float("nan"))) / 3600.0)
    if ss < 0:
        return rc, t, ke
    span_steady = 200.0
    spacing = float(np.median(np.diff(t)))
    # mu_w: the windows of the steady span (full-length ones)
    keep = ws >= ss - 1e-6
    lengths = we[keep] - ws[keep]
    W = float(np.median(lengths))
    full = keep & ((we - ws) > 0.9 * W)
    mu_w = mu[full]
    mu_w = mu_w[np.isfinite(mu_w)]
    rc.n_windows = int(mu_w.size)
    s_w = float(np.std(mu_w, ddof=1)) if mu_w.size >= 2 else float("nan")
    whole = steady.mean_error(ke[t > ss + 1e-9], context=ke[t > ss - span_steady])
    tau = whole.g * spacing if np.isfinite(whole.g) else 0.0
    g_w = max(1.0, tau / W)
    Ts = list(np.arange(50.0, rc.span + 1e-6, GRID))
    if rc.span - Ts[-1] > 1e-6:
        Ts.append(rc.span)
    kes, loops, mus = [], [], []
    for T in Ts:
        avg = (t > ss + 1e-9) & (t <= ss + T + 1e-9)
        ctx = (t > ss - span_steady) & (t <= ss + T + 1e-9)
        vals = ke[avg]
        m = abs(float(vals.mean()))
        loop = steady.mean_error(vals, context=ke[ctx]).error / m
        b = stats.block_average(vals, n_blocks=10).error / m
        a = stats.autocorrelation_error(vals).error / m
        kes.append(np.nanmax([loop, b, a]))
        loops.append(loop)
        mus.append(s_w * np.sqrt(g_w * W / T))
    rc.T, rc.ke, rc.ke_loop, rc.mu = np.array(Ts), np.array(kes), np.array(loops), np.array(mus)
    rc.t_new, rc.met = first_met(rc.T, rc.mu, rc.ke)
    t_loop, met_loop = first_met(rc.T, rc.mu, rc.ke_loop)
    rc.t_new_loop = t_loop if met_loop else float("nan")
    # the loop as it ran before session 32: windows of ERROR_WINDOW, mu_w's error floored by
    # the KE's g in those windows. With 25-windows independent within a W-window (this
    # model's own assumption), s_25 = s_W sqrt(W / 25), so its error is
    # s_W sqrt(W max(1, tau / 25) / T); since session 32 mu_w's own g (~1 window of 25 on
    # the 21.5 deg runs, bench/results/mu-w-inefficiency.txt) floors it instead, which is
    # the model's `mu` above while tau < W
    rc.tau_ke = tau
    mus_ke = [s_w * np.sqrt(W * max(1.0, tau / ERROR_WINDOW) / T) for T in Ts]
    rc.t_kefloor, rc.met_kefloor = first_met(rc.T, np.array(mus_ke), rc.ke)
    return rc, t, ke


@dataclass
class Angle:
    theta: float
    run: RunCurve                     # the paper-settings run of old / new
    t_ke: tuple                       # (t, ke) of it, for the trend check
    prelude_s: float                  # spc10-cal CPU-s before it (0 from the drop)
    prelude_note: str
    prelude_recorded_h: float
    cheap: RunCurve | None = None     # the ff run of the cheap start
    cheap_tke: tuple | None = None
    cheap_prelude_s: float = float("nan")
    cheap_note: str = ""

    def steady_s(self) -> float:
        return self.prelude_s + self.run.ss * cost("paper", self.theta)

    def old_h(self) -> float:
        return (self.steady_s() + OLD_AVERAGE * cost("paper", self.theta)) / 3600.0

    def new_h(self) -> float:
        return (self.steady_s() + self.run.t_new * cost("paper", self.theta)) / 3600.0

    def kefloor_h(self) -> float:
        return (self.steady_s() + self.run.t_kefloor * cost("paper", self.theta)) / 3600.0

    def cheap_h(self) -> float:
        if self.cheap is None:
            return float("nan")
        c = self.cheap
        return (self.cheap_prelude_s + (c.ss + c.t_new) * cost("paper", self.theta)) / 3600.0


def prelude(ff: Path, theta: float) -> tuple[float, float, str, float, Path, float]:
    """(spc10-cal CPU-s as run, spc10-cal CPU-s to its steady_since, note, recorded h,
    source dir, source ss) of a fast-forwarded run."""
    src = json.loads((ff / "start_source.json").read_text())
    sdir = _local(src["directory"])
    with xr.open_dataset(sdir / "timeseries.nc") as ts:
        t0 = 0.0
        s_ss = float(ts.attrs.get("steady_since", -1.0) or -1.0)
    t_start = float(src["time"]) - t0
    info = json.loads((sdir / "run_info.json").read_text())
    lvl = info.get("fidelity_level", "?")
    c = cost(lvl, theta)
    to_ss = min(t_start, s_ss) if s_ss > 0 else t_start
    note = f"{sdir.relative_to(RESULTS)} to t = {t_start:.0f} (steady_since {s_ss:.0f})"
    if (sdir / "started_from.txt").is_file():
        note += ", itself continued from another angle's state"
    rec = float(info.get("cpu_seconds", float("nan"))) / 3600.0 * t_start / float(info.get("time", t_start))
    return t_start * c, to_ss * c, note, rec, sdir, s_ss


#: the reproduction's angles left out (theta, run, level): its run is not at the paper's settings
SKIPPED: list[tuple[float, str, str]] = []


def build():
    angles: list[Angle] = []
    arrested = []
    for link in sorted((RESULTS / "reproduction").glob("theta_deg=*"), key=lambda p: float(p.name[10:])):
        target = (link.parent / os.readlink(link)).resolve() if link.is_symlink() else link
        rc, t, ke = load(target)
        theta = rc.theta
        if rc.ss < 0:
            arrested.append((theta, rc))
            continue
        if rc.level != "paper":
            SKIPPED.append((theta, str(target.relative_to(RESULTS)), rc.level))
            continue
        if (target / "start_source.json").is_file():
            as_run, to_ss, note, rec, *_ = prelude(target, theta)
        else:
            as_run, to_ss, note, rec = 0.0, 0.0, "from the drop", 0.0
        a = Angle(theta=theta, run=rc, t_ke=(t, ke), prelude_s=as_run, prelude_note=note,
                  prelude_recorded_h=rec)
        ff = RESULTS / "brodu2013-ff" / f"theta_deg={theta:g}"
        if ff.is_dir():
            c, tc, kc = load(ff)
            if c.level == "paper" and c.ss >= 0:
                _, c_to_ss, c_note, *_ = prelude(ff, theta)
                a.cheap, a.cheap_tke, a.cheap_prelude_s = c, (tc, kc), c_to_ss
                a.cheap_note = c_note
        angles.append(a)
    spc = []
    for d in sorted((RESULTS / "brodu2013-spc10cal").glob("theta_deg=*"), key=lambda p: float(p.name[10:])):
        rc, t, ke = load(d)
        if rc.level == "spc10-cal" and rc.ss >= 0:
            spc.append((rc, t, ke))
    extra = []
    for d in [RESULTS / "brodu2013-ff-down" / "theta_deg=18"]:
        rc, t, ke = load(d)
        if rc.level == "paper" and rc.ss >= 0:
            extra.append((rc, t, ke))
    return angles, arrested, spc, extra


def fmt_mu(x):
    return f"{x:.4f}" if np.isfinite(x) else "-"


def fmt_ke(x):
    return f"{100 * x:.1f} %" if np.isfinite(x) else "-"


def figure(angles: list[Angle]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from analysis.reporting.figures_style import save_png

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

    cmap = plt.get_cmap("tab10")
    for k, a in enumerate(angles):
        col = cmap(k % 10)
        r = a.run
        x = (a.steady_s() + r.T * cost("paper", a.theta)) / 3600.0
        for ax, y, scale in ((axes[0], r.mu, 1.0), (axes[1], r.ke, 100.0)):
            ax.plot(x, y * scale, "-", color=col, lw=1.4, label=rf"${a.theta:g}^\circ$")
            io = int(np.argmin(np.abs(r.T - OLD_AVERAGE)))
            ax.plot(x[io], y[io] * scale, "o", mfc="none", mec=col, ms=8, mew=1.5)
            iN = int(np.argmin(np.abs(r.T - r.t_new)))
            ax.plot(x[iN], y[iN] * scale, "*" if r.met else "X", color=col, ms=10)
            if a.cheap is not None and a.cheap.path != r.path:
                c = a.cheap
                xc = (a.cheap_prelude_s + (c.ss + c.T) * cost("paper", a.theta)) / 3600.0
                yc = c.mu if scale == 1.0 else c.ke
                ax.plot(xc, yc * scale, "--", color=col, lw=1.0)
                ic = int(np.argmin(np.abs(c.T - c.t_new)))
                ax.plot(xc[ic], yc[ic] * scale, "s" if c.met else "X", color=col, ms=6)
    axes[0].axhline(MU_TARGET, color="k", ls=":", lw=1)
    axes[1].axhline(100 * KE_TARGET, color="k", ls=":", lw=1)
    axes[0].set_ylabel(r"standard error of $\mu_w$ [1]")
    axes[1].set_ylabel(r"standard error of KE [%]")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU-hours per steady state (time to steady + averaging)")
        ax.grid(True, which="both", alpha=0.25)
        ax.xaxis.set_major_locator(FixedLocator([0.5, 0.7, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0]))
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
    handles, labels = axes[1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8,
               title=r"$\theta$ (paper's settings)", title_fontsize=8, frameon=False)
    axes[0].set_title(r"$\circ$ old (500 of averaging), $\star$ new (targets met), "
                      r"$\times$ never met in the data, $\blacksquare$ cheap start", fontsize=8)
    axes[1].set_title("solid: as run (ff angles: spc10-cal prelude as run); dashed: cheap start "
                      "at 16, 21 (ff run)", fontsize=8)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    FIGURE.parent.mkdir(parents=True, exist_ok=True)
    save_png(fig, FIGURE)
    plt.close(fig)


def main() -> None:
    angles, arrested, spc, extra = build()
    L: list[str] = []
    say = L.append
    say("# Standard error against CPU-hours per steady state (issue 37, item 5)")
    say("")
    say("Written by `.venv/bin/python bench/error_vs_cost.py` (no simulation: the committed runs "
        "only); figure `bench/figures/error_vs_cpu_hours.png`. The script's docstring gives the "
        "method in full.")
    say("")
    say(f"- Costs [CPU-s per sqrt(D/g)], idle core, `bench/contact_speed.py` run 3 of session 28 "
        f"(`{COST_JSON.relative_to(ROOT)}`: chute with its samplers, 1 rank, best of 3 interleaved "
        f"rounds, 3,000 steps, committed 16 and 21 deg states, the campaign paused): paper {COSTS['paper'][0]} (16 deg state) / {COSTS['paper'][1]} (21 deg), "
        f"spc10-cal {COSTS['spc10-cal'][0]} / {COSTS['spc10-cal'][1]}; 16 deg's for angles <= "
        f"{DENSE_UP_TO:g}, 21 deg's above. \"recorded\" = the runs' own cpu_seconds (under load, "
        f"older commands: stale by up to 2.3x), shown only beside.")
    say(f"- Targets (`study.scene.TargetError` defaults): mu_w {MU_TARGET:g} (absolute), KE "
        f"{KE_TARGET:.0%} (relative). V_s 1 % and H_p 0.05 D, also defaults of `run.until = \"error\"`, "
        f"are NOT in this accounting: the loop would also wait for them.")
    say(f"- T_new: first T on a {GRID:g} grid with both errors within target, T >= {FLOOR:g} "
        f"(max(run.min_average = {MIN_AVERAGE:g}, {steady.MIN_WINDOWS} windows x {ERROR_WINDOW:g}: "
        f"the loop's first mu_w error)); the full span (~500) if never, marked \"never\".")
    say("- KE error: max(the loop's `steady.mean_error` with its 200 look-back, `analysis.stats` "
        "10-block average, integrated autocorrelation) over [steady_since, +T]. mu_w error: the "
        "scatter of the committed 100-long windows of the whole steady span (5 per run: +-35 % on "
        "the error), scaled as sqrt(100 / T).")
    say("- Old/new time to steady: 16 and 21 deg from the drop; the others fast-forwarded "
        "(brodu2013-ff), charged the spc10-cal run to the state they started from (its time to "
        "steady and its 500 of averaging, as run) + their own steady_since at the paper's cost. "
        "Cheap start: spc10-cal to its steady_since only + the ff run's steady_since + T_new; "
        "not run as such (the ff runs started at the end of spc10-cal's average).")
    say("")
    say("## Per angle (the reproduction's runs, results/reproduction/)")
    say("")
    say("| theta | run | time to steady [sqrt(D/g)] | old CPU-h | old mu_w / KE err | T_new | new CPU-h | "
        "new mu_w / KE err | cheap-start CPU-h | cheap mu_w / KE err | trend check (old / new / cheap) | "
        "recorded CPU-h |")
    say("|---|---|---|---|---|---|---|---|---|---|---|---|")
    olds, news, cheaps, best = [], [], [], []
    worse = []
    for a in angles:
        r = a.run
        t, ke = a.t_ke
        mo, ko = r.at(OLD_AVERAGE)
        mn, kn = r.at(r.t_new)
        tr_o = r.trend(t, ke, OLD_AVERAGE)
        tr_n = r.trend(t, ke, r.t_new)
        if a.cheap is not None:
            c = a.cheap
            mc, kc = c.at(c.t_new)
            tr_c = c.trend(*a.cheap_tke, c.t_new)
            cheap_txt = (f"{a.cheap_h():.2f}", f"{fmt_mu(mc)} / {fmt_ke(kc)}"
                         + ("" if c.met else f" (never: T = {c.t_new:.0f})"))
            tc = f"{'FAILS' if tr_c.fails else 'ok'} ({100 * tr_c.relative_drift:+.0f} %)"
            cheaps.append(a.cheap_h())
        else:
            cheap_txt, tc = ("-", "-"), "-"
            cheaps.append(float("nan"))
        tts = (f"{r.ss:.0f}" if a.prelude_s == 0 else
               f"{r.ss:.0f} + spc10-cal {a.prelude_s / cost('spc10-cal', a.theta):.0f}")
        rec = r.recorded_h + a.prelude_recorded_h
        tn = f"{r.t_new:.0f}" + ("" if r.met else " (never)")
        say(f"| {a.theta:g} | {r.rel} | {tts} | {a.old_h():.2f} | {fmt_mu(mo)} / {fmt_ke(ko)} | {tn} | "
            f"{a.new_h():.2f} | {fmt_mu(mn)} / {fmt_ke(kn)} | {cheap_txt[0]} | {cheap_txt[1]} | "
            f"{'FAILS' if tr_o.fails else 'ok'} ({100 * tr_o.relative_drift:+.0f} %) / "
            f"{'FAILS' if tr_n.fails else 'ok'} ({100 * tr_n.relative_drift:+.0f} %) / {tc} | {rec:.2f} |")
        olds.append(a.old_h())
        news.append(a.new_h())
        best.append(np.nanmin([a.new_h(), cheaps[-1]]))
        if mn > mo + 1e-12 or kn > ko + 1e-12:
            worse.append(a.theta)
    say("")
    say("Trend check: `steady.trend_check` over [steady_since, + T] (fails beyond 5 % and 2 sigma "
        "of the line through 10 block means; the relative drift in brackets). A failed average is "
        "dropped by the adopted loop, which then detects again: at 16 deg neither the run from "
        "the drop nor the ff run has an accepted average within the committed data, so the "
        "adopted loop (old or new) would have run on; their CPU-h here are lower bounds and their "
        "errors not those of a steady state.")
    say("")
    say("Cheap start per angle: " + "; ".join(
        f"{a.theta:g}: {a.cheap_note}, then {a.cheap.rel} steady_since {a.cheap.ss:.0f}, T_new "
        f"{a.cheap.t_new:.0f}" for a in angles if a.cheap is not None) + ".")
    say("")
    for th, run, level in SKIPPED:
        say(f"Left out: {th:g} deg, whose reproduction run is `{run}` (level {level}): this "
            f"accounting is of the paper's settings (the report's selection passed over the "
            f"paper-settings runs there: reproduction/selection.md).")
        say("")
    say("Arrested angles (no average; the same cost under every protocol: the time to the arrest, "
        "at the dense state's cost, a lower bound: a static pile costs more per step): " + "; ".join(
            f"{th:g} deg {rc.rel} to t = {rc.t_end:.0f}: {rc.t_end * cost(rc.level, th) / 3600:.2f} CPU-h "
            f"(recorded {rc.recorded_h:.2f})" for th, rc in arrested) + ".")
    arrest_h = sum(rc.t_end * cost(rc.level, th) / 3600 for th, rc in arrested)
    say("")
    say("## Medians and the sweep")
    say("")
    med = lambda xs: float(np.nanmedian(np.array(xs, dtype=float)))  # noqa: E731
    n = len(angles)
    rec_med = med([a.run.recorded_h + a.prelude_recorded_h for a in angles])
    say(f"| over the {n} flowing angles | median CPU-h per steady state | {n} angles + arrested {len(arrested)}: sweep CPU-h |")
    say("|---|---|---|")
    say(f"| recorded (stale, for reference) | {rec_med:.2f} | {sum(a.run.recorded_h + a.prelude_recorded_h for a in angles) + sum(rc.recorded_h for _, rc in arrested):.1f} |")
    say(f"| old (re-costed) | {med(olds):.2f} | {sum(olds) + arrest_h:.1f} |")
    say(f"| new (target errors) | {med(news):.2f} | {sum(news) + arrest_h:.1f} |")
    say(f"| new + cheap start where it is cheaper | {med(best):.2f} | {sum(best) + arrest_h:.1f} |")
    say("")
    target = TODAY_MEDIAN / 3.0
    say(f"- Today's 4.4 (issue 37) is 48.1 recorded core-hours / 11 angles, a mean from the stale "
        f"recorded costs; the same runs' recorded CPU-s give here a median of {rec_med:.2f} and "
        f"{sum(a.run.recorded_h + a.prelude_recorded_h for a in angles) + sum(rc.recorded_h for _, rc in arrested):.1f} "
        f"for the 11 angles (the spc10-cal preludes prorated to the time the ff run started from). "
        f"Re-costed at this session's idle-core costs the old protocol's median is {med(olds):.2f}: "
        f"most of the drop from 4.4 is the step's true cost, not the protocol.")
    say(f"- Target: median <= {TODAY_MEDIAN} / 3 = {target:.2f} CPU-h at the same or smaller errors; "
        f"an 11-angle sweep <= {TODAY_SWEEP_TARGET:g} CPU-h.")
    say(f"- Median: new {med(news):.2f}, new + cheap start {med(best):.2f} against {target:.2f}: "
        f"{'met' if med(best) <= target else 'NOT met'} "
        f"(against today's re-costed old median {med(olds):.2f}: "
        f"{med(olds) / med(best):.2f}x lower).")
    say(f"- Sweep: {sum(best) + arrest_h:.1f} CPU-h against {TODAY_SWEEP_TARGET:g}: "
        f"{'met' if sum(best) + arrest_h <= TODAY_SWEEP_TARGET else 'NOT met'}.")
    honest = med(olds) / 3.0
    old_sweep = sum(olds) + arrest_h
    say(f"- The same threefold cut from the honest baseline (the old protocol re-costed at the "
        f"idle costs, the step being what it is today): median <= {med(olds):.2f} / 3 = {honest:.2f} "
        f"CPU-h, sweep <= {old_sweep:.1f} / 3 = {old_sweep / 3:.1f}: new + cheap start "
        f"{med(best):.2f} and {sum(best) + arrest_h:.1f}, "
        f"{'met' if med(best) <= honest and sum(best) + arrest_h <= old_sweep / 3 else 'NOT met'} "
        f"({med(olds) / med(best):.2f}x and {old_sweep / (sum(best) + arrest_h):.2f}x).")
    say(f"- \"Same or smaller errors\": the new protocol stops at the target, so its errors are "
        f"larger than the old 500's wherever the target is reached before 500 (angles "
        f"{', '.join(f'{x:g}' for x in worse) or 'none'}): what is met is the target error, not "
        f"the old protocol's error.")
    nev = [a.theta for a in angles if not a.run.met]
    nevc = [a.theta for a in angles if a.cheap is not None and not a.cheap.met]
    say(f"- Never within target in the committed span (T_new = the full span): as run {', '.join(f'{x:g}' for x in nev) or 'none'}; "
        f"cheap start's ff run {', '.join(f'{x:g}' for x in nevc) or 'none'}. There the new "
        f"protocol would average longer than the data go (up to run.duration): its CPU-h here are a "
        f"lower bound.")
    say("")
    say("## The loop's μ_w floor before session 32")
    say("")
    say(f"Until session 32 `run.until = \"error\"` floored μ_w's error (windows of {ERROR_WINDOW:g}) by "
        f"the kinetic energy's statistical inefficiency in those windows, max(1, tau_KE / {ERROR_WINDOW:g}); "
        f"on the two 21.5 deg runs μ_w's own g is 1.0-1.75 windows where the KE's is 4.4-5.7 "
        f"(`bench/mu_w_inefficiency.py`), and the loop now floors μ_w by its own g from the time "
        f"series' per-sample wall forces. Modelled here: the loop's μ_w error under the old floor, "
        f"s_W sqrt(W max(1, tau_KE / {ERROR_WINDOW:g}) / T) (25-windows independent within a W-window, "
        f"as the model above assumes), against the \"new\" column's, which the loop reaches with "
        f"μ_w's own floor where it decorrelates within a window of {ERROR_WINDOW:g} (measured at 21.5 deg "
        f"only; the dense 16-18 deg flows' μ_w correlation is not measured yet).")
    say("")
    say("| theta | run | tau_KE [sqrt(D/g)] | T_new, μ_w's own floor | T, KE floor (as run before) | CPU-h: own floor / KE floor |")
    say("|---|---|---|---|---|---|")
    kf = []
    for a in angles:
        r = a.run
        kf.append(a.kefloor_h())
        say(f"| {a.theta:g} | {r.rel} | {r.tau_ke:.0f} | {r.t_new:.0f}{'' if r.met else ' (never)'} | "
            f"{r.t_kefloor:.0f}{'' if r.met_kefloor else ' (never)'} | {a.new_h():.2f} / {a.kefloor_h():.2f} |")
    say("")
    say(f"Median CPU-h per steady state: {med(news):.2f} with μ_w's own floor, {med(kf):.2f} with the KE "
        f"floor; the {n}-angle sweep {sum(news) + arrest_h:.1f} against {sum(kf) + arrest_h:.1f} (arrested "
        f"angles included). The earlier accounting's \"new\" column assumed the former; the loop, as it "
        f"ran, spent the latter.")
    say("")
    say("## The loop's own KE estimate alone (T_new without analysis.stats's check)")
    say("")
    say("| theta | run | T_new (max of estimates) | T_new (loop's estimate only) | KE err at T = 50 / 100 / 200: max, loop |")
    say("|---|---|---|---|---|")
    for a in angles:
        r = a.run
        cells = []
        for T in (50.0, 100.0, 200.0):
            i = int(np.argmin(np.abs(r.T - T)))
            cells.append(f"{fmt_ke(r.ke[i])}, {fmt_ke(r.ke_loop[i])}")
        tl = f"{r.t_new_loop:.0f}" if np.isfinite(r.t_new_loop) else "never"
        say(f"| {a.theta:g} | {r.rel} | {r.t_new:.0f}{'' if r.met else ' (never)'} | {tl} | {' / '.join(cells)} |")
    say("")
    say("## spc10-cal alone (not the paper's settings: 5-45 % off in KE, inputs/fidelity/rules.toml)")
    say("")
    say("| theta | run | steady_since | T_new | errors at T_new (mu_w / KE) | CPU-h to steady + T_new | recorded CPU-h (whole run) |")
    say("|---|---|---|---|---|---|---|")
    for rc, t, ke in spc:
        mn, kn = rc.at(rc.t_new)
        h = (rc.ss + rc.t_new) * cost("spc10-cal", rc.theta) / 3600
        say(f"| {rc.theta:g} | {rc.rel} | {rc.ss:.0f} | {rc.t_new:.0f}{'' if rc.met else ' (never)'} | "
            f"{fmt_mu(mn)} / {fmt_ke(kn)} | {h:.2f} | {rc.recorded_h:.2f} |")
    say("")
    say("(\"-\": fewer than 2 full-length windows after steady_since, no mu_w scatter; spc10-cal's "
        "time to steady counts from its own start, another angle's state for the chained runs.)")
    for rc, t, ke in extra:
        mn, kn = rc.at(rc.t_new)
        say("")
        say(f"Other paper-settings run, not in the medians: {rc.rel} (fast branch) steady_since "
            f"{rc.ss:.0f}, T_new {rc.t_new:.0f}{'' if rc.met else ' (never)'}, errors {fmt_mu(mn)} / "
            f"{fmt_ke(kn)}.")
    figure(angles)
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    (OUT_DIR / "README.md").write_text("\n".join(L) + "\n")
    print("\n".join(L))
    print(f"wrote {(OUT_DIR / 'README.md').relative_to(ROOT)}, {FIGURE.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
