"""The flow patterns of the (theta, holdup) map: Brodu, Delannay, Valance & Richard,
J. Fluid Mech. 769, 218 (2015) (docs/phase-diagram.md), as order parameters.

Owns: one order parameter per 2015 pattern, each with its own threshold, and
`classify_2015`, which combines them with the 2013 classification of
`analysis.regimes` (left as it is): superposed rolls (`roll_layers`: cells of the (y, z)
streamfunction stacked in z), a supported flow (`supported_flow`: a dilute layer under a
dense core in nu(z)), symmetry breaking (`core_motion`: the dense core's centre of mass
off y = W/2, window by window, and the period of its oscillation) and a basal ordered
layer (`basal_order`: the hexatic order of the grains on the base, freud, with the
secondary flow above).

Pure analysis: imports numpy, xarray, freud and the analysis modules below it; never
study's engine or workflow, never analysis.reporting.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import xarray as xr

from ._common import (AVERAGED_WINDOWS, Z0, AveragedFormError, attrs, is_averaged, one_window, parse_ranges, require_window_fields,
                      scalar, smooth, steady_windows, width)
from .profiles import surface_height
from .regimes import Classification, ROLL_MIN_STREAMFUNCTION, ROLL_MIN_WIDTH, classify, streamfunction

# The patterns of Brodu, Delannay, Valance & Richard, J. Fluid Mech. 769, 218 (2015).
# Each function returns its order parameters; the thresholds below decide the labels and
# docs/phase-diagram.md lists them beside the committed 2013 flows they were checked on.

#: A cell of the streamfunction is the connected region where |psi| exceeds this fraction
#: of ROLL_MIN_STREAMFUNCTION: half of it cuts two touching cells apart on the zero line
#: between them while keeping each cell's body (a sine cell is above half its peak over
#: 2/3 of its extent).
CELL_EDGE_FRACTION = 0.5
#: Support contrast 1 - nu_gas / nu_core above which a dense core is supported. Measured
#: on the 56 committed 2013 steady means (results/brodu2013*): on the flat base the
#: smoothed nu(z) rises from the base to the core with no dip, its lowest value at z >=
#: SUPPORT_Z_MIN giving 0.00-0.07 in the layered flows and 0.12-0.24 in the convective
#: ones (the hot basal layer, 23 deg the largest); 0.5 is twice that, and a gas of half
#: the core's density is well short of a "gaseous" layer (nu ~ 0.1 under a core of
#: 0.4-0.5 gives 0.75-0.8). On a bumpy or rough base the glued grains' own layer makes
#: 0.41-0.43 (the flowing grains start above it): there z_min must be raised by ~1 D.
SUPPORT_MIN_CONTRAST = 0.5
#: The core must be dense: its smoothed packing fraction at least this. The dilute flow of
#: holdup 1 (Sec. IV C of the 2013 paper) peaks at 0.28; the 2013 cores are 0.45-0.67.
SUPPORT_MIN_CORE = 0.35
#: The dilute layer is looked for from this height up [D]: below it the profile falls to 0
#: at the base because no grain centre can be lower than a radius, in every flow.
SUPPORT_Z_MIN = 1.0
#: Nodes whose packing fraction is at least this fraction of the window's largest belong
#: to the dense core (its centre of mass across y is `core_motion`'s offset).
CORE_DENSE_FRACTION = 0.5
#: |offset| / W of the core's centre of mass from y = W/2 above which the symmetry is
#: broken (a steady offset or the amplitude of an oscillation). The 51 committed flowing
#: 2013 runs (windows of 100-500 sqrt(D/g), W = 68 D) have |mean offset| <= 0.0074 and a
#: window-to-window sway amplitude <= 0.015; 0.05 (3.4 D at W = 68) is 3x the latter.
#: Shorter windows are noisier: check the 2013 flows' offsets at the window length used.
CORE_MIN_OFFSET = 0.05
#: <|psi_6|> of the basal grains above which the basal layer is ordered. Measured on the
#: committed states (results/brodu2013*, W = 68 D): 0.32-0.36 in the dilute basal layers
#: of the convective flows (20-23 deg) and of holdups 1 and 3 (the value of points placed
#: at random, whatever their density), 0.47-0.60 at 19 deg, 0.76-0.84 in 12 of the
#: layered flows at 15-18 deg and 0.41-0.69 in the other 4 (results/brodu2013-spc10cal-down
#: 15-17 deg, -drop 18 deg); a triangular lattice jittered by 0.05 D is above 0.9. 0.7
#: sits twice above the disordered layers and below the ordered ones.
BASAL_MIN_HEXATIC = 0.7


@dataclass(frozen=True, kw_only=True)
class Cell:
    """One cell of the in-plane streamfunction: a connected region of one sign.

    Attributes:
        sign (int): +1 or -1, the sign of psi in it (the rotation sense).
        y_start, y_end, z_start, z_end (float): its extent [D].
        z_centre (float): |psi|-weighted mean height [D].
        peak (float): signed extremum of psi in it [sqrt(g D) D].
    """

    sign: int
    y_start: float
    y_end: float
    z_start: float
    z_end: float
    z_centre: float
    peak: float


@dataclass(frozen=True, kw_only=True)
class RollLayers:
    """The cells of the streamfunction and how much of their circulation is stacked.

    Attributes:
        cells (tuple[Cell, ...]): cells with |peak| >= the roll threshold, at least the
            roll width wide and MIN_CELL_HEIGHT tall.
        vertical_balance (float): the order parameter of superposition, 2 sum_y
            min(P+, P-) / sum_y (P+ + P-), P+- the sums over z of psi > 0 and of -psi > 0
            within the cells in column y: 0 when every column crosses cells of one sign
            (rolls side by side), 1 when each column holds as much of either sign (two
            layers of cells turning opposite ways).
        stacked_strength (float): the weaker of the two signs' largest |psi| in the
            columns that cross cells of both signs (0 without such a column)
            [sqrt(g D) D].
        strongest (float): the largest |peak| of any cell [sqrt(g D) D].
    """

    cells: tuple = ()
    vertical_balance: float = 0.0
    stacked_strength: float = 0.0
    strongest: float = 0.0

    @property
    def superposed(self) -> bool:
        return self.vertical_balance >= SUPERPOSED_MIN_BALANCE

    @property
    def n_layers(self) -> int:
        """0 without a cell, 1 with rolls side by side, 2 with superposed rolls."""
        return 0 if not self.cells else 2 if self.superposed else 1


#: A cell must be at least this tall to be a roll [D]: a roll turns over two grain layers
#: or more. Thinner sheets of one sign along the base or under the surface are what the
#: y-integration of psi leaves of the noise (1 D thick sheets of |psi| 0.03-0.035 in the
#: committed 19 deg flows, results/brodu2013-spc10cal-down).
MIN_CELL_HEIGHT = 2.0
#: `RollLayers.vertical_balance` above which the rolls are superposed: half of the
#: circulation in the cells of the minority sign of each column (0.5: a quarter of each
#: column's). The 56 committed 2013 steady means (results/brodu2013*, holdup 1-4, L = 10
#: and 20 D) give 0.07 at most (19 deg, L = 10 D; 0.03 or less in all others, 0.002 in
#: the 20-23 deg pairs); two layers of equal cells give 1, and an upper layer r times as
#: strong as the lower 2r / (1 + r): 0.5 at r = 1/3.
SUPERPOSED_MIN_BALANCE = 0.5


def roll_layers(fields: xr.Dataset, z0: float = Z0, min_streamfunction: float = ROLL_MIN_STREAMFUNCTION,
                min_width: float = ROLL_MIN_WIDTH) -> RollLayers:
    """Superposed rolls: cells of the streamfunction psi(y, z) stacked in z.

    `find_rolls` averages psi over the depth, where two stacked cells of opposite sign
    cancel; here psi is cut into connected regions of one sign where |psi| >=
    CELL_EDGE_FRACTION x `min_streamfunction` over the bulk z0 <= z <= h, and a region
    is a cell when its |psi| reaches `min_streamfunction`, it is at least `min_width`
    wide and MIN_CELL_HEIGHT tall: each cell would count as a roll on its own. The
    rolls are superposed when the cells' circulation is balanced between the two signs
    column by column (`RollLayers.vertical_balance` >= SUPERPOSED_MIN_BALANCE); a
    tilted boundary between two cells side by side, or a thin sheet along the base
    under a cell, leaves most columns to one sign.
    """
    from scipy import ndimage

    f = one_window(fields)
    psi = streamfunction(f)
    h = float(surface_height(f).mean())
    y, z = psi["y"].values, psi["z"].values
    bulk = (z >= z0) & (z <= h)
    raw = np.nan_to_num(psi.values)
    # psi integrated from y = 0 ends at y = W with the net vertical flux of the average
    # (|psi(W)| up to 0.03-0.07 near the base in the committed flows, at the layering
    # scale), which would leave a spurious cell along the far wall: the flux excess is
    # spread evenly across the width instead, so that psi vanishes at both walls.
    arr = raw - raw[-1][None, :] * ((y - y[0]) / (y[-1] - y[0]))[:, None]
    arr = np.where(bulk[None, :], arr, 0.0)
    cells, kept = [], np.zeros(arr.shape, dtype=bool)
    for sgn in (1, -1):
        lab, n = ndimage.label(sgn * arr >= CELL_EDGE_FRACTION * min_streamfunction)
        for k in range(1, n + 1):
            m = lab == k
            peak = float(sgn * np.max(sgn * arr[m]))
            iy, iz = np.nonzero(m)
            if (abs(peak) < min_streamfunction or y[iy.max()] - y[iy.min()] < min_width
                    or z[iz.max()] - z[iz.min()] < MIN_CELL_HEIGHT):
                continue
            wz = np.abs(arr[m])
            cells.append(Cell(sign=sgn, y_start=float(y[iy.min()]), y_end=float(y[iy.max()]),
                              z_start=float(z[iz.min()]), z_end=float(z[iz.max()]),
                              z_centre=float(np.sum(wz * z[iz]) / np.sum(wz)), peak=peak))
            kept |= m
    if not cells:
        return RollLayers()
    a = np.where(kept, arr, 0.0)
    pos, neg = np.where(a > 0, a, 0.0), np.where(a < 0, -a, 0.0)
    p_col, n_col = pos.sum(axis=1), neg.sum(axis=1)
    balance = float(2.0 * np.minimum(p_col, n_col).sum() / (p_col + n_col).sum())
    both = (p_col > 0) & (n_col > 0)
    stacked = float(min(pos[both].max(), neg[both].max())) if both.any() else 0.0
    return RollLayers(cells=tuple(cells), vertical_balance=balance, stacked_strength=stacked,
                      strongest=max(abs(c.peak) for c in cells))


@dataclass(frozen=True, kw_only=True)
class Support:
    """A dense core over a dilute basal layer, from the packing fraction nu(z) under the
    core (`supported_flow`).

    Attributes:
        core_packing_fraction (float): the profile's maximum, nu_core.
        core_height (float): its height [D].
        gas_packing_fraction (float): the profile's minimum between SUPPORT_Z_MIN and the
            core, nu_gas (nan when the core is below SUPPORT_Z_MIN).
        gas_height (float): its height [D].
        core_base (float): the lowest height above the minimum where the profile is back
            up to (nu_gas + nu_core) / 2 [D]: the thickness of the dilute layer.
        contrast (float): 1 - nu_gas / nu_core, the order parameter (0: no dip below the
            core; 1: an empty layer under it).
    """

    core_packing_fraction: float
    core_height: float
    gas_packing_fraction: float
    gas_height: float
    core_base: float
    contrast: float

    @property
    def supported(self) -> bool:
        return (np.isfinite(self.contrast) and self.contrast >= SUPPORT_MIN_CONTRAST
                and self.core_packing_fraction >= SUPPORT_MIN_CORE)


def _support_one(f: xr.Dataset, z_min: float) -> Support:
    nu = f["packing_fraction"].transpose("y", "z")
    col_max = np.nan_to_num(nu.values).max(axis=1)
    core_cols = col_max >= CORE_DENSE_FRACTION * col_max.max() if col_max.max() > 0 else col_max >= 0
    prof = smooth(nu.isel(y=np.flatnonzero(core_cols)).mean("y"), "z", 0.5)
    z, v = prof["z"].values, np.nan_to_num(prof.values)
    i_core = int(np.argmax(v))
    core, z_core = float(v[i_core]), float(z[i_core])
    below = np.flatnonzero((z >= z_min) & (z <= z_core))
    if below.size == 0 or core <= 0:
        return Support(core_packing_fraction=core, core_height=z_core, gas_packing_fraction=float("nan"),
                       gas_height=float("nan"), core_base=float("nan"), contrast=0.0)
    i_gas = int(below[np.argmin(v[below])])
    gas = float(v[i_gas])
    half = 0.5 * (gas + core)
    up = i_gas + int(np.argmax(v[i_gas:i_core + 1] >= half))
    if up > i_gas and v[up] != v[up - 1]:  # linear interpolation to the crossing
        base = float(z[up - 1] + (half - v[up - 1]) * (z[up] - z[up - 1]) / (v[up] - v[up - 1]))
    else:
        base = float(z[up])
    return Support(core_packing_fraction=core, core_height=z_core, gas_packing_fraction=gas,
                   gas_height=float(z[i_gas]), core_base=base, contrast=1.0 - gas / core)


def _stored_windows(func, fields: xr.Dataset) -> list[dict[str, float]]:
    """What an averaged `fields` stores of the per-window measurement `func` on each of
    its averaged windows (`stats.stored_per_window_values`, checked against `func` on the
    average); AveragedFormError when it holds none."""
    from .stats import stored_per_window_values

    return stored_per_window_values(func, fields, parse_ranges(fields.attrs[AVERAGED_WINDOWS]), func(fields))


def supported_flow(fields: xr.Dataset, z_min: float = SUPPORT_Z_MIN) -> Support:
    """Support contrast of the packing-fraction profile under the dense core.

    A supported flow (a dense core floating on a granular gas) has nu(z) falling from the
    base's first layer to a dilute minimum and rising again to the core; the flows of the
    2013 paper rise from the base to their core without a dip. The profile is nu averaged
    over the core's columns (those whose densest node reaches CORE_DENSE_FRACTION of the
    window's densest: all of them when the core fills the width, not the gas beside a
    narrow one) and smoothed over +-0.5 D (the layering averaged out). It is measured in
    each steady window, where a swaying core stands still, and each quantity averaged
    over them. Thresholds: SUPPORT_MIN_CONTRAST on the contrast, SUPPORT_MIN_CORE on the
    core (see there).
    """
    keys = [f.name for f in dataclasses.fields(Support)]
    if "window" not in fields.dims:
        return _support_one(fields, z_min)
    if is_averaged(fields) and z_min == SUPPORT_Z_MIN:
        # the averaged form stores each averaged window's support (support_of_window is one
        # of analysis.averaged.PER_WINDOW_MEASUREMENTS); a file averaged before holds none
        rows = _stored_windows(support_of_window, fields)
        return Support(**{k: float(np.mean([r.get(SUPPORT_PREFIX + k, np.nan) for r in rows])) for k in keys})
    require_window_fields(fields, "supported_flow (each steady window's support)")
    per = [_support_one(fields.isel(window=k), z_min) for k in steady_windows(fields)]
    return Support(**{k: float(np.mean([getattr(p, k) for p in per])) for k in keys})


#: the prefix of `support_of_window`'s keys (the averaged form's per_window_support_*)
SUPPORT_PREFIX = "support_"


def support_of_window(fields: xr.Dataset) -> dict[str, float]:
    """The support (`Support`'s fields, prefixed SUPPORT_PREFIX) of one window's fields, or
    of an average: the per-window measurement behind `supported_flow`, which the averaged
    form stores for each averaged window."""
    f = one_window(fields)  # the fields themselves when they have no window dim
    return {SUPPORT_PREFIX + k: float(v) for k, v in dataclasses.asdict(_support_one(f, SUPPORT_Z_MIN)).items()}


support_of_window.QUANTITIES = {SUPPORT_PREFIX + k: (f"support under the dense core: {k.replace('_', ' ')}",
                                                     "D" if k in ("core_height", "gas_height", "core_base") else "1")
                                for k in ("core_packing_fraction", "core_height", "gas_packing_fraction",
                                          "gas_height", "core_base", "contrast")}


@dataclass(frozen=True, kw_only=True)
class CoreMotion:
    """The dense core's centre of mass across the width, window by window.

    Attributes:
        t (ndarray): middle of each window [sqrt(D/g)].
        offset (ndarray): (y_c - W/2) / W of each window, y_c the packing-fraction
            weighted mean y of the core's nodes (nu >= CORE_DENSE_FRACTION x the window's
            maximum).
        mean_offset (float): the mean of `offset`: a steady asymmetry.
        amplitude (float): sqrt(2) x the standard deviation of `offset` (the amplitude of
            a sine): an oscillation.
        period (float): mean interval between upward crossings of the mean [sqrt(D/g)]
            (nan with fewer than two).
        n_cycles (int): the oscillation periods observed (upward crossings - 1).
    """

    t: np.ndarray
    offset: np.ndarray
    mean_offset: float
    amplitude: float
    period: float
    n_cycles: int

    @classmethod
    def unmeasured(cls) -> "CoreMotion":
        """No windows to read (a file averaged before the offset was stored): NaN, neither
        broken nor oscillating; `measured` is False."""
        return cls(t=np.array([]), offset=np.array([]), mean_offset=float("nan"), amplitude=float("nan"),
                   period=float("nan"), n_cycles=0)

    @property
    def measured(self) -> bool:
        """Whether any window's offset was read."""
        return bool(self.offset.size)

    @property
    def broken(self) -> bool:
        """The core is off the mid-plane: steadily or by its oscillation."""
        return bool(abs(self.mean_offset) >= CORE_MIN_OFFSET or self.amplitude >= CORE_MIN_OFFSET)

    @property
    def oscillating(self) -> bool:
        """The core sways by more than the threshold, with two or more periods observed."""
        return bool(self.amplitude >= CORE_MIN_OFFSET and self.n_cycles >= 2)


def _core_offset(nu_yz: np.ndarray, y: np.ndarray, W: float) -> float:
    """(y_c - W/2) / W of one packing-fraction map (y, z): y_c the packing-fraction
    weighted mean y of the core's nodes (nu >= CORE_DENSE_FRACTION x the map's maximum)."""
    a = np.nan_to_num(np.asarray(nu_yz, dtype=float))
    w = np.where(a >= CORE_DENSE_FRACTION * a.max(), a, 0.0).sum(axis=1)
    if w.sum() <= 0:
        return float("nan")
    return (float(np.sum(w * y) / np.sum(w)) - (float(y.min()) + W / 2.0)) / W


def core_offset(fields: xr.Dataset) -> dict[str, float]:
    """{"core_offset": (y_c - W/2) / W} of one window's fields (or of an average): the
    per-window measurement behind `core_motion`. The averaged form stores it for each
    averaged window (`analysis.averaged.PER_WINDOW_MEASUREMENTS`), so that `core_motion`
    reads a committed point's symmetry breaking without its windows' fields."""
    f = one_window(fields)  # the fields themselves when they have no window dim
    return {"core_offset": _core_offset(f["packing_fraction"].transpose("y", "z").values, f["y"].values,
                                        width(fields))}


#: long names and units of `core_offset`'s keys (the averaged form's per_window_* attributes)
core_offset.QUANTITIES = {"core_offset": ("dense core's centre of mass across the width, (y_c - W/2) / W", "1")}


def core_motion(fields: xr.Dataset) -> CoreMotion:
    """Symmetry breaking: the dense core's centre of mass across y in every window of
    `fields` (dims window, z, y; all its windows, in order), its mean offset from the
    mid-plane, and the amplitude and period of its oscillation.

    The windows must be short against the period: a window of length w averages a sine
    of period T down by sinc(w / T) (0.90 at w = T / 4), and upward crossings need at
    least two windows per period. Threshold: CORE_MIN_OFFSET on |mean offset| or the
    amplitude. The period counts only crossings after the series has been below the mean
    by a quarter of the amplitude, so that noise around a crossing is not counted twice.
    """
    if is_averaged(fields):
        # the offsets the averaged form stored for its averaged windows (core_offset is one
        # of analysis.averaged.PER_WINDOW_MEASUREMENTS); a file averaged before that holds
        # none: AveragedFormError, as for any window-by-window measurement
        idx = parse_ranges(fields.attrs[AVERAGED_WINDOWS])
        rows = _stored_windows(core_offset, fields)
        off = np.array([r.get("core_offset", np.nan) for r in rows], dtype=float)
        ds = fields.isel(window=idx)
    else:
        require_window_fields(fields, "core_motion (the core's offset in every window)")
        ds = fields if "window" in fields.dims else fields.expand_dims("window")
        nu = ds["packing_fraction"].transpose("window", "y", "z").values
        off = np.array([_core_offset(a, ds["y"].values, width(fields)) for a in nu])
    if "window_start" in ds.coords and "window_end" in ds.coords:
        t = 0.5 * (ds["window_start"].values + ds["window_end"].values)
    else:
        t = np.arange(off.size, dtype=float)
    mean = float(np.nanmean(off))
    s = off - mean
    amp = float(math.sqrt(2.0) * np.nanstd(s)) if off.size > 1 else 0.0
    ups, armed = [], False
    for k in range(off.size):
        if not np.isfinite(s[k]):
            continue
        if s[k] < -0.25 * amp:
            armed = True
        elif armed and s[k] >= 0 and k > 0 and np.isfinite(s[k - 1]):
            ups.append(t[k - 1] + (0 - s[k - 1]) * (t[k] - t[k - 1]) / (s[k] - s[k - 1]))
            armed = False
    period = float(np.mean(np.diff(ups))) if len(ups) >= 2 else float("nan")
    return CoreMotion(t=t, offset=off, mean_offset=mean, amplitude=amp, period=period,
                      n_cycles=max(len(ups) - 1, 0))


@dataclass(frozen=True, kw_only=True)
class BasalOrder:
    """In-plane order of the grains on the base and the secondary flow above them.

    Attributes:
        psi6 (float): <|psi_6|> of the basal grains (`structure.hexatic_order`).
        n_basal (int): grains touching the base (`structure.BASAL_GAP`).
        area_fraction (float): their projected area n pi D^2/4 over L W.
        secondary_flow (float): the largest |psi| of a streamfunction cell above
            (`roll_layers`), 0 without one or without fields [sqrt(g D) D].
    """

    psi6: float
    n_basal: int
    area_fraction: float
    secondary_flow: float

    @property
    def ordered(self) -> bool:
        return bool(np.isfinite(self.psi6) and self.psi6 >= BASAL_MIN_HEXATIC)

    @property
    def topped_by_secondary_flow(self) -> bool:
        """The 2015 pattern: an ordered basal layer under rolls."""
        return self.ordered and self.secondary_flow >= ROLL_MIN_STREAMFUNCTION


def basal_order(grains, fields: xr.Dataset | None = None) -> BasalOrder:
    """The basal layer's hexatic order from one snapshot (`structure.Grains`), and the
    secondary flow above it from the fields (None: not measured). Threshold:
    BASAL_MIN_HEXATIC on psi6, ROLL_MIN_STREAMFUNCTION on the secondary flow."""
    from .structure import BASAL_GAP, Grains, hexatic_order

    basal = grains.x[:, 2] - grains.radius < BASAL_GAP
    sub = Grains(grains.x[basal], grains.v[basal], grains.omega[basal], grains.radius[basal],
                 grains.L, grains.W)
    psi6, n = hexatic_order(sub, -np.inf, np.inf)
    area = float(np.sum(np.pi * grains.radius[basal] ** 2) / (grains.L * grains.W))
    flow = roll_layers(fields).strongest if fields is not None else 0.0
    return BasalOrder(psi6=psi6, n_basal=n, area_fraction=area, secondary_flow=flow)


REGIMES_2015 = ("arrested", "accelerating", "supported_oscillating", "supported_asymmetric", "supported",
                "superposed_rolls", "basal_ordered_layer", "rolls", "unidirectional", "unclassified")


@dataclass(frozen=True, kw_only=True)
class Classification2015:
    """Result of `classify_2015`: the 2013 classification and the 2015 order parameters.

    Attributes:
        regime (str): one of REGIMES_2015.
        reason (str): the order parameters and thresholds that decided it.
        base (Classification): `classify` of the same run.
        rolls (RollLayers), support (Support): from the steady mean.
        core (CoreMotion): from every window.
        basal (BasalOrder | None): None without a snapshot of the grains.
    """

    regime: str
    reason: str
    base: Classification
    rolls: RollLayers
    support: Support
    core: CoreMotion
    basal: BasalOrder | None = None

    @property
    def order_parameters(self) -> dict[str, float]:
        """Every order parameter by name (units in `to_dataset`)."""
        out = {"n_roll_layers": self.rolls.n_layers, "roll_vertical_balance": self.rolls.vertical_balance,
               "stacked_cell_strength": self.rolls.stacked_strength,
               "strongest_cell": self.rolls.strongest, "support_contrast": self.support.contrast,
               "core_packing_fraction": self.support.core_packing_fraction,
               "gas_packing_fraction": self.support.gas_packing_fraction,
               "dilute_layer_thickness": self.support.core_base,
               "core_mean_offset": self.core.mean_offset, "core_sway_amplitude": self.core.amplitude,
               "core_sway_period": self.core.period}
        if self.basal is not None:
            out.update({"basal_psi6": self.basal.psi6, "basal_area_fraction": self.basal.area_fraction})
        return out

    def to_dataset(self) -> xr.Dataset:
        units = {"stacked_cell_strength": "sqrt(g D) D", "strongest_cell": "sqrt(g D) D",
                 "dilute_layer_thickness": "D", "core_sway_period": "sqrt(D/g)"}
        out = {k: scalar(v, k.replace("_", " "), units.get(k, "1")) for k, v in self.order_parameters.items()}
        out["core_offset"] = xr.DataArray(self.core.offset, dims="window",
                                          coords={"window_middle": ("window", self.core.t)},
                                          attrs=attrs("dense core's offset from y = W/2, over W", "1"))
        return xr.Dataset(out, attrs={"regime": self.regime, "reason": self.reason,
                                      "regime_2013": self.base.regime})


def classify_2015(fields: xr.Dataset, timeseries: xr.Dataset | None = None, grains=None,
                  t_from: float | None = None) -> Classification2015:
    """The 2015 regime of a run, in this order: at rest or accelerating (as `classify`);
    supported (oscillating when its core sways over two periods or more, asymmetric when
    it sits or sways off the mid-plane); superposed rolls; a basal ordered layer topped
    by secondary flow (needs `grains`, a `structure.Grains` snapshot); rolls (the
    counter-rotating pair of `classify`, or its convective branch); unidirectional;
    unclassified.

    Args:
        fields: fields.nc Dataset; the steady mean for the rolls and the support, every
            window for the core's motion (a file averaged without its windows' core
            offsets gives `CoreMotion.unmeasured()`: no symmetry breaking can be seen,
            and the reason says so).
        timeseries, t_from: as in `classify`.
        grains: a snapshot of the flowing grains for the basal order (None: skipped).
    """
    base = classify(fields, timeseries, t_from)
    rolls = roll_layers(fields)
    try:
        support = supported_flow(fields)
        support_note = ""
    except AveragedFormError:  # averaged before its windows' support was stored: the mean's
        support = _support_one(one_window(fields), SUPPORT_Z_MIN)
        support_note = " (from the steady mean: the file holds no per-window support)"
    try:
        core = core_motion(fields)
    except AveragedFormError:  # averaged before its core offsets were stored: not measured
        core = CoreMotion.unmeasured()
    basal = basal_order(grains, fields) if grains is not None else None
    kw = dict(base=base, rolls=rolls, support=support, core=core, basal=basal)
    sup = (f"support contrast {support.contrast:.2f} >= {SUPPORT_MIN_CONTRAST:g} under a core of "
           f"nu {support.core_packing_fraction:.2f}{support_note}")
    if base.regime in ("arrested", "accelerating"):
        return Classification2015(regime=base.regime, reason=base.reason, **kw)
    if support.supported and core.oscillating:
        return Classification2015(regime="supported_oscillating", **kw, reason=(
            f"{sup}; the core sways by {core.amplitude:.3f} W >= {CORE_MIN_OFFSET:g} W with period "
            f"{core.period:.3g} over {core.n_cycles} cycles"))
    if support.supported and core.broken:
        return Classification2015(regime="supported_asymmetric", **kw, reason=(
            f"{sup}; the core sits {core.mean_offset:+.3f} W off the mid-plane (sway {core.amplitude:.3f} W)"))
    if support.supported:
        return Classification2015(regime="supported", **kw, reason=sup + (
            "" if core.measured else "; the core's motion is not measured (no per-window offsets)"))
    if rolls.superposed:
        return Classification2015(regime="superposed_rolls", **kw, reason=(
            f"streamfunction cells stacked in z: vertical balance {rolls.vertical_balance:.2f} >= "
            f"{SUPERPOSED_MIN_BALANCE:g}, the weaker sign's |psi| {rolls.stacked_strength:.3g}"))
    if basal is not None and basal.topped_by_secondary_flow:
        return Classification2015(regime="basal_ordered_layer", **kw, reason=(
            f"basal <|psi6|> {basal.psi6:.2f} >= {BASAL_MIN_HEXATIC:g} under secondary flow |psi| "
            f"{basal.secondary_flow:.3g} >= {ROLL_MIN_STREAMFUNCTION:g}"))
    if base.counter_rotating or base.branch == "convective":
        return Classification2015(regime="rolls", reason=base.reason, **kw)
    if base.branch == "unidirectional":
        return Classification2015(regime="unidirectional", reason=base.reason, **kw)
    return Classification2015(regime="unclassified", reason=base.reason, **kw)
