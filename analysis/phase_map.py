"""The (theta, holdup) phase diagram of the 2015 follow-up (issue 41): one point per run of
the 2013 paper's channel, its 2015 regime and its flow rate, and the flow-rate law.

    points = [map_point(load_run(d)) for d in run_dirs]    # None: not a point of the map
    flow_rate_law(points)                                   # Q = a H^b per angle
    map_dataset(points, flow_rate_law(points))              # both as one xarray Dataset

Brodu, Delannay, Valance & Richard, J. Fluid Mech. 769, 218 (2015), map the channel of
the 2013 paper (flat frictional base and side walls, W = 68 D, L = 20 D, Table I) over
the inclination and the mass holdup and find that every regime obeys one scaling law of
the mass flow rate against the holdup (docs/phase-diagram.md: its exponent and prefactor
are not in what we could read). A point (`MapPoint`) is a complete run of that channel
(any numerics level, any start: several runs at one (theta, H) are several points, as the
2013 angles of two branches are) with:

- its holdup: the scene's (`channel.mass_holdup`) and the measured one
  (`profiles.mass_holdup`, the integral of nu over z);
- its regime, `patterns.classify_2015` on its fields and time series (a file averaged
  before its per-window core offsets were stored cannot show symmetry breaking:
  `core_measured` False, and the reason says so), "arrested" where the runner's outcome
  is (its arrest test on the time series, which the fields' classifier does not make);
- its flow rate per unit width Q [D sqrt(g D)] (`profiles.flow_rate`, the steady mean's
  integral of nu v_x over the section, over W);
- its numerics level, its start ("drop" or "state") and its compact state, to open it.

`flow_rate_law` fits log Q = log a + b log H by least squares, per angle, over the
flowing points (not arrested, not accelerating) of at least FIT_MIN_HOLDUPS distinct
holdups, with the standard errors of a and b from the fit's covariance.

Pure analysis: imports the analysis modules below it (patterns, profiles, summary); the
figure and the table are analysis.reporting.phase_map's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from study.rundir import RunDir

from . import profiles
from ._common import DamagedFile, attrs, start_path
from .patterns import REGIMES_2015, classify_2015

#: the channel of the map (2013 paper, Sec. IV A; 2015: the same): a run of another
#: channel is not a point of it
CHANNEL = {"base": "flat", "side_walls": True, "W": 68.0, "L": 20.0}
#: the grain-grain friction of Table I (a variant of it is another map)
MU_GG = 0.33
#: distinct holdups a flow-rate fit needs at one angle (two would fit any line exactly)
FIT_MIN_HOLDUPS = 3
#: regimes that are not a steady flow: no flow rate in the law
NOT_FLOWING = ("arrested", "accelerating")


@dataclass(frozen=True)
class MapPoint:
    """One run of the map.

    Attributes:
        path (str): the run directory.
        theta_deg (float): inclination [deg].
        holdup (float): the scene's mass holdup H~ [D].
        holdup_measured (float): the integral of the steady mean's nu over z [D].
        regime (str): one of patterns.REGIMES_2015.
        reason (str): the order parameters that decided it.
        core_measured (bool): whether the core's offset of each window was read.
        flow_rate (float): Q per unit width [D sqrt(g D)] (NaN: not a flow).
        level (str): the numerics level (run_info.json fidelity_level; "?" unknown).
        start (str): "drop", or "state" (started from another run's state).
        state (str): the compact state to open it ("" without one).
        strongest_cell (float): the strongest streamfunction cell |psi| [sqrt(g D) D].
        roll_vertical_balance (float): 0 cells side by side, 1 two layers (superposed).
        support_contrast (float): 1 - nu_gas / nu_core under the core (supported >= 0.5).
        core_mean_offset (float), core_sway_amplitude (float): the dense core's offset
            from the mid-plane over W, mean and sway (NaN: not measured).
    """

    path: str
    theta_deg: float
    holdup: float
    holdup_measured: float
    regime: str
    reason: str
    core_measured: bool
    flow_rate: float
    level: str
    start: str
    state: str
    strongest_cell: float = float("nan")
    roll_vertical_balance: float = float("nan")
    support_contrast: float = float("nan")
    core_mean_offset: float = float("nan")
    core_sway_amplitude: float = float("nan")

    #: the order parameters (classify_2015's), by name
    ORDER_PARAMETERS = ("strongest_cell", "roll_vertical_balance", "support_contrast", "core_mean_offset",
                        "core_sway_amplitude")


def in_channel(scene: dict) -> bool:
    """Whether a resolved scene is the map's channel (CHANNEL, MU_GG)."""
    ch = scene.get("channel", {})
    mu = scene.get("material", {}).get("grain_grain", {}).get("mu", MU_GG)
    return (all(ch.get(k) == v for k, v in CHANNEL.items())
            and math.isclose(float(mu), MU_GG, rel_tol=1e-9))


def map_point(run) -> MapPoint | None:
    """The map's point of `run` (an `analysis.summary.RunData`), or None when it is not
    one: another channel, not complete, or without fields."""
    if run.fields is None or not in_channel(run.scene) or not RunDir(run.path).is_complete():
        return None
    c = classify_2015(run.fields, run.timeseries)
    regime, reason = c.regime, c.reason
    outcome = str((RunDir(run.path).completion() or {}).get("outcome", run.attr("outcome", "")))
    if outcome == "arrested":  # the runner's final verdict (complete.json: its arrest test) wins
        regime, reason = "arrested", f"the run arrested (outcome); the fields' classification: {c.regime}"
    flowing = regime not in NOT_FLOWING
    state = RunDir(run.path).state
    return MapPoint(
        path=str(run.path), theta_deg=float(run.theta_deg),
        holdup=float(run.scene.get("channel", {}).get("mass_holdup", float("nan"))),
        holdup_measured=profiles.mass_holdup(run.fields), regime=regime, reason=reason,
        core_measured=c.core.measured,
        flow_rate=profiles.flow_rate(run.fields) if flowing else float("nan"),
        level=str(run.info.get("fidelity_level", "?")),
        start="drop" if start_path(run.path) is None else "state",
        state=str(state) if state.is_file() else "",
        **{k: float(c.order_parameters[k]) for k in MapPoint.ORDER_PARAMETERS})


def map_points(run_dirs: Sequence[str | Path]) -> list[MapPoint]:
    """The map's points of every run directory under `run_dirs` (a run or a directory of
    them, at any depth), sorted by (holdup, theta, path); a damaged file is skipped."""
    from .summary import find_runs, load_run

    out = []
    for d in run_dirs:
        for p in find_runs(d):
            try:
                pt = map_point(load_run(p))
            except DamagedFile:
                continue
            if pt is not None:
                out.append(pt)
    return sorted(out, key=lambda p: (p.holdup, p.theta_deg, p.path))


@dataclass(frozen=True)
class FlowRateLaw:
    """Q = a H^b at one angle (least squares in log-log).

    Attributes:
        theta_deg (float): the angle.
        n (int): points fitted; holdups (tuple[float, ...]): their distinct holdups.
        exponent (float), exponent_error (float): b and its standard error.
        prefactor (float), prefactor_error (float): a [D sqrt(g D)] and its standard error.
    """

    theta_deg: float
    n: int
    holdups: tuple
    exponent: float
    exponent_error: float
    prefactor: float
    prefactor_error: float


def flow_rate_law(points: Sequence[MapPoint]) -> list[FlowRateLaw]:
    """The law per angle with at least FIT_MIN_HOLDUPS distinct holdups among its flowing
    points (the measured holdup as H), sorted by angle. Errors: the fit's covariance
    scaled by its residuals (numpy.polyfit cov=True); the prefactor's by propagation."""
    out = []
    for th in sorted({p.theta_deg for p in points}):
        pts = [p for p in points if p.theta_deg == th and p.regime not in NOT_FLOWING
               and np.isfinite(p.flow_rate) and p.flow_rate > 0 and p.holdup_measured > 0]
        hs = sorted({p.holdup for p in pts})
        if len(hs) < FIT_MIN_HOLDUPS:
            continue
        x = np.log([p.holdup_measured for p in pts])
        y = np.log([p.flow_rate for p in pts])
        # len(pts) >= FIT_MIN_HOLDUPS >= 3 points: the covariance is defined
        (b, la), cov = np.polyfit(x, y, 1, cov=True)
        eb, ela = math.sqrt(cov[0, 0]), math.sqrt(cov[1, 1])
        a = math.exp(la)
        out.append(FlowRateLaw(theta_deg=th, n=len(pts), holdups=tuple(hs), exponent=float(b),
                               exponent_error=float(eb), prefactor=a, prefactor_error=a * float(ela)))
    return out


def map_dataset(points: Sequence[MapPoint], laws: Sequence[FlowRateLaw] = ()) -> xr.Dataset:
    """The points (dim `point`) and the laws (dim `angle`) as one CF-style Dataset."""
    n = len(points)
    col = {k: [getattr(p, k) for p in points] for k in MapPoint.__dataclass_fields__}
    units = {"theta_deg": "degree", "holdup": "D", "holdup_measured": "D", "flow_rate": "sqrt(g D) D",
             "strongest_cell": "sqrt(g D) D", "roll_vertical_balance": "1", "support_contrast": "1",
             "core_mean_offset": "1", "core_sway_amplitude": "1"}
    names = {"theta_deg": "inclination", "holdup": "mass holdup of the scene",
             "holdup_measured": "measured mass holdup (integral of nu over z)",
             "flow_rate": "volume flow rate of grains per unit width (steady mean)",
             "regime": "2015 regime (analysis.patterns.classify_2015)", "reason": "why the regime",
             "core_measured": "the core's offset was read window by window", "level": "numerics level",
             "start": "drop or state", "state": "compact state", "path": "run directory",
             "strongest_cell": "strongest streamfunction cell |psi| (patterns.roll_layers)",
             "roll_vertical_balance": "vertical balance of the cells (1: superposed rolls)",
             "support_contrast": "support contrast 1 - nu_gas / nu_core (patterns.supported_flow)",
             "core_mean_offset": "dense core's mean offset from the mid-plane over W (patterns.core_motion)",
             "core_sway_amplitude": "dense core's sway amplitude over W (patterns.core_motion)"}
    data = {}
    for k, v in col.items():
        if k in ("core_measured",):
            v = np.asarray(v, dtype="int8")
        elif k in units:
            v = np.asarray(v, dtype=float)
        else:
            v = np.asarray(v, dtype=str) if n else np.array([], dtype=str)
        data[k] = xr.DataArray(v, dims="point", attrs=attrs(names.get(k, k), units.get(k, "1")))
    for k in ("theta_deg", "n", "exponent", "exponent_error", "prefactor", "prefactor_error"):
        unit = {"theta_deg": "degree", "prefactor": "sqrt(g D) D", "prefactor_error": "sqrt(g D) D"}.get(k, "1")
        data[f"law_{k}"] = xr.DataArray(np.asarray([getattr(law, k) for law in laws], dtype=float), dims="angle",
                                        attrs=attrs(f"flow-rate law Q = a H^b per angle: {k}", unit))
    ds = xr.Dataset(data, attrs={
        "title": "chute-study: the (theta, holdup) phase diagram (issue 41)",
        "regimes": " ".join(REGIMES_2015),
        "references": "Brodu, Delannay, Valance & Richard, J. Fluid Mech. 769, 218 (2015); "
                      "Brodu, Richard & Delannay, Phys. Rev. E 87, 022202 (2013)",
        "Conventions": "CF-1.8"})
    return ds
