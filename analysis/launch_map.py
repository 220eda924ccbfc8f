"""The branch map of issue 36 (item 3): where each launched start ends, and the critical
launch velocity U_c between the slow and the fast branch.

    run = load_run(RUN)
    row = map_row(run, branch_references(library_entries, run), grains=snapshot)
    brackets([row, ...])                 # U_c per (theta, arrangement, seed)
    map_dataset(rows, brackets(rows))    # both as one xarray Dataset

One run of the map is a start from the drop with a mean downslope launch velocity U0
[sqrt(gD)] (`initial.launch_velocity`, added to every grain's v_x on top of the Gaussian
agitation of `initial.velocity` per component) on an arrangement (`initial.arrangement`:
the jittered lattice or a random loose placement) and a seed, run to `run.duration`. Its
row (`MapRow`) holds:

- the start's kinetic energy per grain [m g D]: from the run's initial data file (the
  LAMMPS data file the drop was read from: diameters, densities, velocities; exactly what
  the start had), else the scene's design value <m> (U0^2 / 2 + 3 sigma_v^2 / 2) with
  <m> = 1; and the first sample of the time series (half a time unit later: gravity has
  already worked on the falling grains);
- the final state over the last FINAL_SPAN [sqrt(D/g)] (the averaging windows that start
  in it, and the time series over the same span): KE with its error (`summary.measure_run`:
  max of block and autocorrelation errors, about the trend when there is one), mu_w and
  the bulk packing fraction (hydrostatic fit) with their block errors over the windows,
  the 2013 regime (`regimes.classify` on the pooled windows), and, when a snapshot of the
  grains in that span is given, the in-plane hexatic order <|psi6|> of the first three
  layers and of the basal grains (`structure.describe`: one instant, not an average);
- the KE trend over that span and over the late half of the record (`stats.block_trend`
  through TREND_BLOCKS block means; "moving" by the rule of the report's trend check,
  `summary.average_trend`: drift over the span > TREND_REL_TOL of the mean and slope >
  TREND_K standard errors);
- a branch verdict (`branch_verdict`), against the committed states of the same channel
  and numerics at that angle (`branch_references`, results/library.toml): the slow branch
  is the drop's state, the fast one the state reached from above.

The verdict is "slow", "fast", "between" or "undecided". A run that arrested is slow. A
run whose KE is flat over the final span (the trend rule: not moving) and whose final state
sits in the middle of both scales between the two committed states, KE on a log scale
(log(KE / slow) / log(fast / slow), the KEs of the two branches differ 5-50x) and mu_w on a
linear one, each within BETWEEN_BAND, is "between": a steady level of its own, on neither
branch (17 deg from the drop: KE 13 against 4.75 and 30.6, mu_w 0.31 against 0.27 and
0.34). Without a mu_w of the run or of both branches, the KE alone decides. Otherwise the
final KE is set against the midpoint of the two committed KEs (slow-branch states at
15-18 deg measured 0.5-7 m g D, fast ones 19-31: the midpoint sits between the two
families at every angle): below it the run is on the slow side, above it on the fast
side; within MIDPOINT_SIGMA standard errors of it, undecided. A side is the verdict
unless the KE still moves significantly towards the other branch (a fast-side run that
falls, a slow-side run that rises): then it is undecided. A run not yet at its
run.duration, or at an angle without two distinct committed branches, is undecided.

One module a little over ~500 lines: the row, its verdict, the bracket and their
Dataset share one set of rules (the final span, the trend rule, the midpoint) that the
table, the figure and the netCDF file must all apply alike. Pure analysis: reads run
directories through study.rundir and the arrays given; never study's engine or
workflow, never analysis.reporting.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from study.rundir import RunDir

from ._common import TIME, attrs, final_windows
from . import regimes
from .stats import Estimate, block_trend, trend_aware_mean
from .structure import Grains, describe
from .summary import (AVERAGE_TREND_BLOCKS, AVERAGE_TREND_K, AVERAGE_TREND_REL_TOL, RunData,
                      measure_run)

#: the span of the final state, at the end of the record [sqrt(D/g)]
FINAL_SPAN = 500.0
#: the trend rule of the report's check of an average (summary.average_trend)
TREND_BLOCKS = AVERAGE_TREND_BLOCKS
TREND_REL_TOL = AVERAGE_TREND_REL_TOL
TREND_K = AVERAGE_TREND_K
#: a final KE within this many standard errors of the branches' midpoint is undecided
MIDPOINT_SIGMA = 2.0
#: two committed KEs closer than this (relative) are one state: no two branches there
#: (start_dependence.SAME_STATE_KE_REL, the drift a steady average may have)
SAME_STATE_KE_REL = 0.05
#: the type of the flowing grains in a data file (study.engine.build.FLOWING)
FLOWING_TYPE = 1
#: library.toml's `origin` of each branch's reference state
SLOW_ORIGIN = "drop"
FAST_ORIGIN = "from above"
#: the middle band of the positions (0: slow, 1: fast) of a flat state called "between":
#: the middle third of each scale
BETWEEN_BAND = (1.0 / 3.0, 2.0 / 3.0)
VERDICTS = ("slow", "fast", "between", "undecided")


# --------------------------------------------------------------------------- the start

def data_file_kinetic_energy(path) -> tuple[float, int]:
    """(translational kinetic energy per flowing grain [m g D], their number) of a LAMMPS
    data file of `atom_style sphere` (Atoms: id type diameter density x y z; Velocities:
    id vx vy vz wx wy wz), mass = density pi d^3 / 6. ValueError when it has no Atoms
    or no Velocities section."""
    lines = Path(path).read_text().splitlines()
    heads = {ln.split()[0]: i for i, ln in enumerate(lines)
             if ln.strip() and ln.split()[0] in ("Atoms", "Velocities")}
    if "Atoms" not in heads or "Velocities" not in heads:
        raise ValueError(f"{path}: no Atoms and Velocities sections")

    def section(name):
        out, started = [], False
        for ln in lines[heads[name] + 1:]:
            s = ln.split()
            if not s:
                if started:
                    break
                continue
            if not s[0].lstrip("-").isdigit():
                break
            started = True
            out.append([float(v) for v in s[:7]])
        return np.array(out)

    atoms, vel = section("Atoms"), section("Velocities")
    ia = np.argsort(atoms[:, 0])
    iv = np.argsort(vel[:, 0])
    atoms, vel = atoms[ia], vel[iv]
    if atoms.shape[0] != vel.shape[0] or np.any(atoms[:, 0] != vel[:, 0]):
        raise ValueError(f"{path}: Atoms and Velocities do not list the same atoms")
    flowing = atoms[:, 1] == FLOWING_TYPE
    m = atoms[flowing, 3] * math.pi / 6.0 * atoms[flowing, 2] ** 3
    v2 = np.einsum("ij,ij->i", vel[flowing, 1:4], vel[flowing, 1:4])
    n = int(flowing.sum())
    return float(0.5 * np.sum(m * v2) / n), n


def launch_of(scene: dict) -> tuple[float, str, int | None, float]:
    """(U0 [sqrt(gD)], arrangement, seed, agitation sigma_v [sqrt(gD)]) of a resolved scene
    (defaults: no launch, the lattice, the scene's default agitation 0.1)."""
    ini = scene.get("initial", {})
    seed = scene.get("numerics", {}).get("seed")
    return (float(ini.get("launch_velocity", 0.0)), str(ini.get("arrangement", "lattice")),
            None if seed is None else int(seed), float(ini.get("velocity", 0.1)))


# --------------------------------------------------------------------------- references

@dataclass(frozen=True)
class Reference:
    """One committed state of results/library.toml: KE [m g D] and mu_w with errors."""
    kinetic_energy: float
    error: float
    mu_w: float
    path: str
    origin: str
    regime: str


@dataclass(frozen=True)
class Branches:
    """The two branches' committed states at one angle, for one channel and numerics."""
    theta: float
    slow: Reference | None
    fast: Reference | None
    note: str = ""

    @property
    def distinct(self) -> bool:
        return (self.slow is not None and self.fast is not None
                and self.fast.kinetic_energy > (1.0 + SAME_STATE_KE_REL) * self.slow.kinetic_energy)

    @property
    def midpoint(self) -> float:
        return 0.5 * (self.slow.kinetic_energy + self.fast.kinetic_energy) if self.distinct else float("nan")


def _channel_key(run: RunData) -> dict:
    """What a library entry must share with the run: channel, grain-grain friction, level."""
    ch = run.scene.get("channel", {})
    key = {k: ch[k] for k in ("W", "L", "mass_holdup", "base", "side_walls") if k in ch}
    mu = run.scene.get("material", {}).get("grain_grain", {}).get("mu")
    if mu is not None:
        key["mu_gg"] = mu
    if run.info.get("fidelity_level"):
        key["level"] = run.info["fidelity_level"]
    return key


def _same(a, b) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-9)
    return a == b


def branch_references(entries: Sequence[dict], run: RunData) -> Branches:
    """The slow (origin "drop") and fast (origin "from above") committed states of `entries`
    (results/library.toml's [[state]] tables) at the run's angle, channel, grain-grain
    friction and numerics level; among several of one origin, one reached directly from
    the drop first, then the longest average, then by path. A missing one is None, and
    `note` says which."""
    theta = run.theta_deg
    key = _channel_key(run)
    match = [e for e in entries if _same(e.get("theta_deg"), theta)
             and all(_same(e.get(k), v) for k, v in key.items())]

    def pick(origin):
        cands = [e for e in match if e.get("origin") == origin and e.get("kinetic_energy") is not None]
        if not cands:
            return None
        e = sorted(cands, key=lambda e: (e.get("reached") != "drop", -float(e.get("averaging_time") or 0.0),
                                          str(e.get("path"))))[0]
        return Reference(kinetic_energy=float(e["kinetic_energy"]),
                         error=float(e.get("kinetic_energy_error") or float("nan")),
                         mu_w=float(e["mu_w"]) if e.get("mu_w") is not None else float("nan"),
                         path=str(e.get("path")), origin=origin, regime=str(e.get("regime", "")))

    slow, fast = pick(SLOW_ORIGIN), pick(FAST_ORIGIN)
    where = f"at {theta:g} deg ({', '.join(f'{k} {v}' for k, v in key.items())})"
    notes = []
    if slow is None:
        notes.append(f"no committed state from the drop {where}")
    if fast is None:
        notes.append(f"no committed state from above {where}")
    out = Branches(theta=theta, slow=slow, fast=fast)
    if slow is not None and fast is not None and not out.distinct:
        notes.append(f"the drop's state (KE {slow.kinetic_energy:.3g}) and the state from above "
                     f"(KE {fast.kinetic_energy:.3g}) are one state (within {100 * SAME_STATE_KE_REL:g} %)")
    return Branches(theta=theta, slow=slow, fast=fast, note="; ".join(notes))


# --------------------------------------------------------------------------- the final state

@dataclass(frozen=True)
class Trend:
    """The least-squares line through TREND_BLOCKS block means of KE(t) over [t0, t1]."""
    t0: float
    t1: float
    mean: float
    slope: float  # [m g D per sqrt(D/g)]
    slope_error: float
    relative_drift: float  # slope (t1 - t0) / mean
    sigma: float  # slope / slope_error
    moving: bool  # |relative_drift| > TREND_REL_TOL and |sigma| > TREND_K

    @property
    def direction(self) -> str:
        if not self.moving:
            return "flat"
        return "falling" if self.slope < 0 else "rising"

    def text(self) -> str:
        return (f"{100 * self.relative_drift:+.0f} % over t = {self.t0:.0f}-{self.t1:.0f} "
                f"({self.sigma:+.1f} σ): {self.direction}")


def ke_trend(ts: xr.Dataset | None, t0: float, t1: float) -> Trend | None:
    """The KE trend of the time series over [t0, t1]; None with fewer than 4 samples per block."""
    if ts is None or "kinetic_energy" not in ts:
        return None
    t = np.asarray(ts[TIME].values, dtype=float)
    ke = np.asarray(ts["kinetic_energy"].values, dtype=float)
    keep = (t >= t0 - 1e-9) & (t <= t1 + 1e-9) & np.isfinite(ke)
    t, ke = t[keep], ke[keep]
    if t.size < 4 * TREND_BLOCKS:
        return None
    slope, mean, se, _ = block_trend(t, ke, TREND_BLOCKS)
    rel = slope * (t[-1] - t[0]) / abs(mean) if mean else float("nan")
    sigma = slope / se if se > 0 else math.copysign(float("inf"), slope)
    return Trend(t0=float(t[0]), t1=float(t[-1]), mean=float(mean), slope=float(slope), slope_error=float(se),
                 relative_drift=float(rel), sigma=float(sigma),
                 moving=bool(abs(rel) > TREND_REL_TOL and abs(sigma) > TREND_K))


def final_span(run: RunData, span: float = FINAL_SPAN) -> tuple[float, float, list[int]]:
    """(t0, t1, window positions) of the final state: the record's end t1 (the time series'
    last sample, else the last window's end), the averaging windows that start within the
    last `span` before it (to half a window's tolerance) and end by it, and t0 the first
    one's start; without windows, t1 - `span`. Never more than the late half of a short
    record."""
    f = run.fields
    has_windows = f is not None and "window" in f.dims and "window_start" in f.coords
    if run.timeseries is not None and run.timeseries.sizes.get(TIME, 0):
        t1 = float(run.timeseries[TIME].values[-1])
    elif has_windows:
        t1 = float(f["window_end"].values[-1])
    else:
        raise ValueError(f"{run.path}: no time series and no averaging windows")
    if has_windows:
        start = np.asarray(f["window_start"].values, dtype=float)
        idx = final_windows(start, f["window_end"].values, t1, span)
        if idx:
            return float(start[idx[0]]), t1, idx
    return max(t1 - span, 0.5 * t1), t1, []


@dataclass(frozen=True)
class MapRow:
    """One run of the map (see the module's docstring)."""
    run: str
    theta: float
    U0: float
    arrangement: str
    seed: int | None
    level: str
    complete: bool
    t_end: float
    duration: float
    ke0: float  # the start's KE per grain [m g D]
    ke0_source: str  # "initial data" or "scene (design)"
    ke_first: float  # the first sample of the time series
    t_first: float
    t0: float  # the final state's span
    t1: float
    ke: Estimate
    mu_w: Estimate | None
    nu_bar: Estimate | None
    regime: str | None
    regime_reason: str
    trend: Trend | None  # over [t0, t1]
    late_trend: Trend | None  # over the late half of the record
    psi6_layers: float = float("nan")
    psi6_basal: float = float("nan")
    snapshot_nu: float = float("nan")
    snapshot_time: float = float("nan")
    snapshot_note: str = ""
    branches: Branches | None = None
    position: float = float("nan")  # (KE - slow) / (fast - slow): 0 slow, 1 fast
    log_position: float = float("nan")  # log(KE / slow) / log(fast / slow)
    mu_w_position: float = float("nan")  # (mu_w - slow) / (fast - slow)
    verdict: str = "undecided"
    reason: str = ""

    @property
    def name(self) -> str:
        return self.run.rstrip("/").rsplit("/", 1)[-1]

    @property
    def within_criterion(self) -> bool | None:
        """Whether the start's KE is below the committed fast state's (the paper, Sec. IV B:
        final states robust to starts "provided these induce an initial energy smaller than
        the energy of the final SFD state"); None without a fast reference."""
        fast = self.branches.fast if self.branches is not None else None
        if fast is None or not np.isfinite(self.ke0):
            return None
        return bool(self.ke0 < fast.kinetic_energy)


def positions(ke: float, mu_w: float, branches: Branches | None) -> tuple[float, float, float]:
    """The final state's positions between the branches (0: slow, 1: fast): KE on a linear
    and on a log scale, mu_w on a linear one; NaN where a value or a branch is missing."""
    nan = float("nan")
    if branches is None or not branches.distinct or not np.isfinite(ke):
        return nan, nan, nan
    s, f = branches.slow, branches.fast
    lin = (ke - s.kinetic_energy) / (f.kinetic_energy - s.kinetic_energy)
    log = (math.log(ke / s.kinetic_energy) / math.log(f.kinetic_energy / s.kinetic_energy)
           if ke > 0 and s.kinetic_energy > 0 else nan)
    mu = ((mu_w - s.mu_w) / (f.mu_w - s.mu_w)
          if np.isfinite(mu_w) and np.isfinite(s.mu_w) and np.isfinite(f.mu_w) and f.mu_w != s.mu_w else nan)
    return float(lin), float(log), float(mu)


def _in_band(x: float) -> bool:
    return bool(np.isfinite(x) and BETWEEN_BAND[0] <= x <= BETWEEN_BAND[1])


def branch_verdict(ke: Estimate, trend: Trend | None, branches: Branches | None, *,
                   regime: str | None = None, complete: bool = True, t_end: float = float("nan"),
                   duration: float = float("nan"), mu_w: float = float("nan")) -> tuple[str, str]:
    """(verdict, why) by the rules of the module's docstring; `mu_w`: the run's final mu_w."""
    verdict, why = _between_verdict(ke, trend, branches, regime, mu_w) or _side_verdict(ke, trend, branches,
                                                                                        regime)
    if not complete:
        return "undecided", f"in progress (t = {t_end:.0f} of {duration:.0f}); so far: {verdict}: {why}"
    return verdict, why


def _between_verdict(ke: Estimate, trend: Trend | None, branches: Branches | None, regime: str | None,
                     mu_w: float) -> tuple[str, str] | None:
    """("between", why) for a flat final state in the middle of both scales, else None."""
    if regime == "arrested" or trend is None or trend.moving:
        return None
    _, log, mu = positions(ke.value, mu_w, branches)
    if not _in_band(log) or (np.isfinite(mu) and not _in_band(mu)):
        return None
    s, f = branches.slow, branches.fast
    lo, hi = BETWEEN_BAND
    why = (f"KE {ke.value:.3g} flat over the final span ({trend.text()}) and in the middle of the log scale "
           f"between the branches (position {log:.2f}, band {lo:.2f}-{hi:.2f}; slow {s.kinetic_energy:.3g}, "
           f"fast {f.kinetic_energy:.3g})")
    if np.isfinite(mu):
        why += f", μ_w {mu_w:.3g} too (position {mu:.2f}; slow {s.mu_w:.3g}, fast {f.mu_w:.3g})"
    else:
        why += "; no μ_w to compare"
    return "between", why + ": a steady level on neither branch"


def _side_verdict(ke: Estimate, trend: Trend | None, branches: Branches | None,
                  regime: str | None) -> tuple[str, str]:
    if regime == "arrested":
        return "slow", "arrested (at rest: below every flowing state)"
    if branches is None or not branches.distinct:
        note = branches.note if branches is not None else "no committed states given"
        return "undecided", f"no two branches to compare with: {note}"
    if not np.isfinite(ke.value):
        return "undecided", "no final kinetic energy"
    mid = branches.midpoint
    s, fa = branches.slow.kinetic_energy, branches.fast.kinetic_energy
    refs = f"slow {s:.3g}, fast {fa:.3g}, midpoint {mid:.3g}"
    side = "slow" if ke.value < mid else "fast"
    err = ke.error if np.isfinite(ke.error) else 0.0
    if abs(ke.value - mid) < MIDPOINT_SIGMA * err:
        verdict, why = "undecided", (f"KE {ke.value:.3g} ± {err:.2g} within {MIDPOINT_SIGMA:g} σ of the "
                                     f"midpoint ({refs})")
    else:
        verdict, why = side, f"KE {ke.value:.3g} {'below' if side == 'slow' else 'above'} the midpoint ({refs})"
        if trend is not None and trend.moving:
            other = "fast" if side == "slow" else "slow"
            if (trend.slope > 0) == (side == "slow"):  # towards the other branch
                verdict = "undecided"
                why += f"; but still {trend.direction} towards the {other} branch ({trend.text()})"
            else:
                why += f"; still {trend.direction}, away from the {other} branch ({trend.text()})"
        elif trend is None:
            why += "; no trend measured"
    return verdict, why


def _complete(run: RunData, t_end: float, duration: float) -> bool:
    if RunDir(run.path).is_complete():
        return True
    dt = 0.0
    if run.timeseries is not None and run.timeseries.sizes.get(TIME, 0) > 1:
        dt = float(np.median(np.diff(run.timeseries[TIME].values)))
    return bool(np.isfinite(duration) and t_end >= duration - max(dt, 1e-6))


def map_row(run: RunData, branches: Branches | None = None, *, grains: Grains | None = None,
            grains_time: float | None = None, span: float = FINAL_SPAN) -> MapRow:
    """The map's row of one run (`MapRow`); `grains`: a snapshot of its flowing grains at
    `grains_time` (used only when that lies in the final span)."""
    U0, arrangement, seed, sigma_v = launch_of(run.scene)
    duration = float(run.scene.get("run", {}).get("duration", float("nan")))
    ts = run.timeseries
    t_first = ke_first = float("nan")
    if ts is not None and "kinetic_energy" in ts and ts.sizes.get(TIME, 0):
        t_first, ke_first = float(ts[TIME].values[0]), float(ts["kinetic_energy"].values[0])
    data = RunDir(run.path).initial_data
    try:
        ke0, _ = data_file_kinetic_energy(data)
        ke0_source = "initial data"
    except (OSError, ValueError):
        ke0, ke0_source = 0.5 * U0 ** 2 + 1.5 * sigma_v ** 2, "scene (design, <m> = 1)"
    t0, t1, idx = final_span(run, span)
    est: dict = {}
    cls = None
    if idx:  # the windows' observables and regime (its KE: the same as below)
        s = measure_run(run, span=(t0, max(t1, float(run.fields["window_end"].values[idx[-1]]))))
        est, cls = s.estimates, s.classification
    elif ts is not None:
        cls = regimes.classify_arrest(ts, t_from=t0)
    ke = Estimate(value=float("nan"), error=float("nan"))
    if ts is not None and "kinetic_energy" in ts and ts.sizes.get(TIME, 0):
        cut = ts["kinetic_energy"].where(ts[TIME] <= t1 + 1e-9, drop=True)
        ke = trend_aware_mean(cut, t_from=t0)
    t_end = float(ts[TIME].values[-1]) if ts is not None and ts.sizes.get(TIME, 0) else t1
    complete = _complete(run, t_end, duration)
    regime = cls.regime if cls is not None else None
    if str(run.attr("outcome", "")) == "arrested":
        regime = "arrested"
    trend = ke_trend(ts, t0, t1)
    late = ke_trend(ts, 0.5 * t_end, t_end)
    snap: dict = {}
    note = "none given"
    if grains is not None:
        gt = float("nan") if grains_time is None else float(grains_time)
        if np.isfinite(gt) and t0 - 1e-6 <= gt <= t1 + 1.0:
            try:
                d = describe(grains)
            except (ValueError, IndexError) as exc:
                note = f"at t = {gt:.0f}, its structure not measurable ({exc})"
            else:
                snap = dict(psi6_layers=d["psi6_layers"], psi6_basal=d["psi6_basal"],
                            snapshot_nu=d["bulk_packing_fraction"], snapshot_time=gt)
                note = f"at t = {gt:.0f}"
        else:
            note = f"at t = {gt:.0f}, outside the final span t = {t0:.0f}-{t1:.0f}: not used"
    mu_w = est.get("wall_friction")
    mu_value = float(mu_w.value) if mu_w is not None else float("nan")
    verdict, why = branch_verdict(ke, trend, branches, regime=regime, complete=complete, t_end=t_end,
                                  duration=duration, mu_w=mu_value)
    position, log_position, mu_w_position = positions(ke.value, mu_value, branches)
    return MapRow(run=str(run.path), theta=run.theta_deg, U0=U0, arrangement=arrangement, seed=seed,
                  level=str(run.info.get("fidelity_level", "")), complete=complete, t_end=t_end,
                  duration=duration, ke0=ke0, ke0_source=ke0_source, ke_first=ke_first, t_first=t_first,
                  t0=t0, t1=t1, ke=ke, mu_w=mu_w, nu_bar=est.get("nu_bar"),
                  regime=regime, regime_reason=cls.reason if cls is not None else "", trend=trend,
                  late_trend=late, snapshot_note=note, branches=branches, position=position,
                  log_position=log_position, mu_w_position=mu_w_position, verdict=verdict, reason=why, **snap)


# --------------------------------------------------------------------------- U_c

@dataclass(frozen=True)
class Bracket:
    """The critical launch velocity of one (theta, arrangement, seed): slow at `slow_below`
    (the largest U0 ending slow), fast at `fast_above` (the smallest U0 ending fast), so
    slow_below < U_c <= fast_above; None where no run ended so (an open end)."""
    theta: float
    arrangement: str
    seed: int | None
    slow_below: float | None
    fast_above: float | None
    undecided: tuple[float, ...]
    monotonic: bool
    text: str
    runs: int
    between: tuple[float, ...] = ()  # U0 of the runs ending between the branches


def _u(x: float) -> str:
    return f"{x:g}"


def brackets(rows: Sequence[MapRow]) -> list[Bracket]:
    """One `Bracket` per (theta, arrangement, seed) of `rows`, sorted."""
    groups: dict[tuple, list[MapRow]] = {}
    for r in rows:
        groups.setdefault((r.theta, r.arrangement, r.seed), []).append(r)
    out = []
    for (theta, arr, seed), rs in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2] or 0)):
        slow = sorted({r.U0 for r in rs if r.verdict == "slow"})
        fast = sorted({r.U0 for r in rs if r.verdict == "fast"})
        und = tuple(sorted({r.U0 for r in rs if r.verdict == "undecided"}))
        between = tuple(sorted({r.U0 for r in rs if r.verdict == "between"}))
        lo = slow[-1] if slow else None
        hi = fast[0] if fast else None
        monotonic = lo is None or hi is None or lo < hi
        if lo is not None and hi is not None and monotonic:
            text = f"{_u(lo)} < U_c ≤ {_u(hi)}"
        elif lo is not None and hi is not None:
            text = (f"not monotonic: slow at U0 = {', '.join(map(_u, slow))}, fast at "
                    f"{', '.join(map(_u, fast))}")
        elif lo is not None:
            text = f"U_c > {_u(lo)} (open above: no run ended fast)"
        elif hi is not None:
            text = f"U_c ≤ {_u(hi)} (open below: no run ended slow)"
        else:
            text = "no bracket: no run ended on a branch" if between else "no bracket: no run decided"
        first_fast = next((r for r in sorted(rs, key=lambda r: r.U0) if r.verdict == "fast"), None)
        if first_fast is not None and first_fast.within_criterion is False:
            text += (f"; the smallest fast start (U0 = {_u(first_fast.U0)}, KE {first_fast.ke0:.3g}) starts above "
                     f"the fast state's KE ({first_fast.branches.fast.kinetic_energy:.3g}): outside the "
                     f"paper's criterion")
        inside = [u for u in und if (lo is None or u > lo) and (hi is None or u < hi)]
        if inside and (lo is not None or hi is not None):
            text += f"; undecided at U0 = {', '.join(map(_u, inside))}"
        elif und and lo is None and hi is None:
            text += f" (undecided at U0 = {', '.join(map(_u, und))})"
        if between:
            text += f"; between the branches at U0 = {', '.join(map(_u, between))}"
        out.append(Bracket(theta=theta, arrangement=arr, seed=seed, slow_below=lo, fast_above=hi,
                           undecided=und, monotonic=monotonic, text=text, runs=len(rs), between=between))
    return out


# --------------------------------------------------------------------------- as a Dataset

def _val(e: Estimate | None) -> tuple[float, float]:
    return (float("nan"), float("nan")) if e is None else (float(e.value), float(e.error))


def map_dataset(rows: Sequence[MapRow], bracket_list: Sequence[Bracket], name=str) -> xr.Dataset:
    """The rows (dim `run`) and the brackets (dim `group`) as one Dataset, CF attributes;
    `name(path)` names each run directory (default: its path)."""
    nan = float("nan")

    def col(get, long_name, unit, dim="run", src=rows):
        return xr.DataArray(np.array([get(r) for r in src]), dims=dim, attrs=attrs(long_name, unit))

    def tr(r, key, late=False):
        t = r.late_trend if late else r.trend
        return nan if t is None else float(getattr(t, key))

    def ref(r, which, key="kinetic_energy"):
        b = r.branches
        x = None if b is None else getattr(b, which)
        return nan if x is None else float(getattr(x, key))

    v = {
        "theta_deg": col(lambda r: r.theta, "inclination", "deg"),
        "launch_velocity": col(lambda r: r.U0, "launch velocity U0 (mean downslope v_x at the start)",
                               "sqrt(g D)"),
        "arrangement": col(lambda r: r.arrangement, "initial arrangement", "1"),
        "seed": col(lambda r: -1 if r.seed is None else r.seed, "numerics.seed (-1: unknown)", "1"),
        "complete": col(lambda r: int(r.complete), "1 when the run reached run.duration", "1"),
        "t_end": col(lambda r: r.t_end, "end of the record", "sqrt(D/g)"),
        "initial_kinetic_energy": col(lambda r: r.ke0, "kinetic energy per grain of the start", "m g D"),
        "initial_kinetic_energy_source": col(lambda r: r.ke0_source, "where the start's KE was read", "1"),
        "first_sample_kinetic_energy": col(lambda r: r.ke_first, "first sample of the time series' KE", "m g D"),
        "first_sample_time": col(lambda r: r.t_first, "time of that sample", "sqrt(D/g)"),
        "final_t0": col(lambda r: r.t0, "start of the final state's span", "sqrt(D/g)"),
        "final_t1": col(lambda r: r.t1, "end of the final state's span", "sqrt(D/g)"),
        "kinetic_energy": col(lambda r: r.ke.value, "final KE per grain (mean over the final span)", "m g D"),
        "kinetic_energy_error": col(lambda r: r.ke.error, "its standard error", "m g D"),
        "wall_friction": col(lambda r: _val(r.mu_w)[0], "final global wall friction mu_w", "1"),
        "wall_friction_error": col(lambda r: _val(r.mu_w)[1], "its standard error (windows)", "1"),
        "nu_bar": col(lambda r: _val(r.nu_bar)[0], "final bulk packing fraction (hydrostatic fit)", "1"),
        "nu_bar_error": col(lambda r: _val(r.nu_bar)[1], "its standard error (windows)", "1"),
        "psi6_layers": col(lambda r: r.psi6_layers, "<|psi6|> of layers 1-3 (snapshot; NaN: none)", "1"),
        "psi6_basal": col(lambda r: r.psi6_basal, "<|psi6|> of the basal grains (snapshot)", "1"),
        "snapshot_time": col(lambda r: r.snapshot_time, "time of the snapshot", "sqrt(D/g)"),
        "regime": col(lambda r: r.regime or "", "2013 regime over the final span (analysis.regimes)", "1"),
        "ke_trend_relative_drift": col(lambda r: tr(r, "relative_drift"), "KE drift over the final span / mean",
                                       "1"),
        "ke_trend_sigma": col(lambda r: tr(r, "sigma"), "KE slope over the final span / its error", "1"),
        "late_ke_trend_relative_drift": col(lambda r: tr(r, "relative_drift", True),
                                            "KE drift over the late half of the record / mean", "1"),
        "late_ke_trend_sigma": col(lambda r: tr(r, "sigma", True), "its slope / error", "1"),
        "slow_kinetic_energy": col(lambda r: ref(r, "slow"), "committed KE of the drop's state here", "m g D"),
        "fast_kinetic_energy": col(lambda r: ref(r, "fast"), "committed KE of the state from above here", "m g D"),
        "branch_position": col(lambda r: r.position, "(KE - slow) / (fast - slow)", "1"),
        "branch_log_position": col(lambda r: r.log_position, "log(KE / slow) / log(fast / slow)", "1"),
        "branch_mu_w_position": col(lambda r: r.mu_w_position, "(mu_w - slow) / (fast - slow), committed mu_w",
                                    "1"),
        "verdict": col(lambda r: r.verdict, "branch verdict: slow, fast, between or undecided", "1"),
        "verdict_reason": col(lambda r: r.reason, "why", "1"),
        "run": col(lambda r: name(r.run), "run directory", "1"),
    }
    b = bracket_list
    v.update({
        "group_theta_deg": col(lambda g: g.theta, "inclination of the bracket", "deg", "group", b),
        "group_arrangement": col(lambda g: g.arrangement, "arrangement of the bracket", "1", "group", b),
        "group_seed": col(lambda g: -1 if g.seed is None else g.seed, "seed of the bracket", "1", "group", b),
        "U_c_above": col(lambda g: nan if g.slow_below is None else g.slow_below,
                         "largest U0 ending slow (U_c above it; NaN: open)", "sqrt(g D)", "group", b),
        "U_c_at_most": col(lambda g: nan if g.fast_above is None else g.fast_above,
                           "smallest U0 ending fast (U_c at most it; NaN: open)", "sqrt(g D)", "group", b),
        "U_c_bracket": col(lambda g: g.text, "the bracket in words", "1", "group", b),
    })
    return xr.Dataset(v, attrs={"title": "chute-study launch map (issue 36, item 3)",
                                "final_span": FINAL_SPAN, "Conventions": "CF-1.8"})
