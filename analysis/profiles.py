"""Profiles of one steady state (Sec. V of Brodu, Richard & Delannay 2013).

Every function takes ONE averaging window of a `fields.nc` Dataset (dims y, z; use
`analysis.one_window(ds)` or `steady_mean` first; a Dataset still carrying `window`
is reduced with `one_window`). Lengths in D, velocities in sqrt(g D), stresses in
m g/D^2, temperature in g D (g = 1 in reduced units).

Definitions used here (stated once):

* bulk y-averages of velocity and temperature are weighted by the packing fraction
  (mass weighting), plain y-averages otherwise;
* the "central part" is the middle third of the width, |y - W/2| <= W/6
  (`CENTRAL_FRACTION`): the wall shear layers cover about 1/3 of W from each wall
  (Sec. V C, Fig. 1), so the middle third is the unsheared plug;
* the basal rolling layer is z < z0 = 1.5 D.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from ._common import (DILUTE_PACKING_FRACTION, Z0, attrs, cell_mean, central_band, grain_density,
                      one_window, scalar, smooth, theta_deg, weighted_mean, width)

#: Fraction of the width, centred on y = W/2, that is the "central part" (Figs 13, 17).
CENTRAL_FRACTION = 1.0 / 3.0
#: The automatic hydrostatic fit stops where P(z) has fallen to this fraction of
#: P(z0): above it the dilute, ballistic top bends the profile (Fig. 10).
TOP_PRESSURE_FRACTION = 0.25
#: Wall shear layer: distance from the wall at which the smoothed transverse
#: v_x(y) first reaches this fraction of its central value.
SHEAR_LAYER_LEVEL = 0.95
#: The basal ("rolling layer") temperature averages T over 0 <= z <= this [D]: the
#: centres of the basal grains sit at z ~ 0.5 D, the second layer at ~1.5 D.
BASAL_LAYER_TOP = 1.0
#: Free surface: height where nu(y, z) drops below this fraction of the bulk value.
SURFACE_LEVEL = 0.5
#: The bulk packing fraction used for the surface is the y-averaged nu over this z range [D].
SURFACE_BULK_RANGE = (Z0, Z0 + 3.0)
#: Near-wall band for the surface shape: distances from a wall in this range [D]; the
#: first 2 D hold the structured lateral layers (Sec. V A) and are skipped.
SURFACE_WALL_BAND = (2.0, 2.0 + 68.0 / 6.0)
#: The envelope of the outermost grains: the height where nu(y, z) falls below this
#: absolute packing fraction [1], above the saltating top rather than at the dense
#: surface. Measured on the paper's scene (results/, steady averages): the dense surface
#: (SURFACE_LEVEL) is convex at every angle 13-23 deg (+0.4 to +0.8 D), while this
#: envelope is convex at 13-17 (+0.3 to +0.5 D), flat at 20-21 and concave at 22-23 (-0.15,
#: -0.41 D): the rolls lift the dilute top near the walls (the paper's Fig. 7(b)).
ENVELOPE_PACKING_FRACTION = 0.01
#: |h_centre - h_wall| below this is called "flat" [D]: a tenth of a grain, well above
#: the sub-grid resolution of the interpolated crossing.
SURFACE_FLAT_TOLERANCE = 0.1
#: Heights whose y-averaged packing fraction is below this hold no grains worth
#: plotting: the z axis of the profiles stops 1 D above the last such height.
GRAIN_TOP_PACKING_FRACTION = 0.01


def _w(fields: xr.Dataset) -> xr.Dataset:
    return one_window(fields)


def grain_top(nu: xr.DataArray) -> float:
    """Highest z [D] where a y-averaged packing fraction profile nu(z) reaches
    GRAIN_TOP_PACKING_FRACTION (the top of the grid if it never does)."""
    z = nu["z"].values[np.nan_to_num(nu.values) >= GRAIN_TOP_PACKING_FRACTION]
    return float(z.max()) if z.size else float(nu["z"].max())


# ---------------------------------------------------------------------------- pressure

def auto_bulk_range(pressure: xr.DataArray, z0: float = Z0,
                    top_fraction: float = TOP_PRESSURE_FRACTION) -> tuple[float, float]:
    """Automatic hydrostatic fit range [z0, z_top] [D].

    z_top is the first height above z0 where P(z) <= top_fraction * P(z0): this
    excludes the basal layer (z < z0) and the dilute top.
    """
    z = pressure["z"].values
    p = pressure.values
    p0 = float(np.interp(z0, z, p))
    above = (z > z0) & (p <= top_fraction * p0)
    if not np.any(above):
        return z0, float(z[np.isfinite(p)].max())
    return z0, float(z[above][0])


def hydrostatic_fit(fields: xr.Dataset, z_range: tuple[float, float] | None = None) -> xr.Dataset:
    """Fit P(z) = (H_p - z) nu_bar rho_g g cos(theta) over the bulk.

    Args:
        fields: one window of fields.nc (needs `pressure`(z), attrs theta_deg,
            grain_density).
        z_range: (z_lo, z_hi) [D] of the fit; default `auto_bulk_range`.

    Returns:
        Dataset of scalars `H_p` [D], `nu_bar` [1], their least-squares standard
        errors `H_p_fit_error`, `nu_bar_fit_error`, and `fit_z_lo`, `fit_z_hi` [D].
    """
    f = _w(fields)
    p = f["pressure"]
    z_lo, z_hi = z_range if z_range is not None else auto_bulk_range(p)
    sel = p.where((p["z"] >= z_lo - 1e-9) & (p["z"] <= z_hi + 1e-9), drop=True)
    z = sel["z"].values
    y = sel.values
    good = np.isfinite(y)
    z, y = z[good], y[good]
    if z.size < 3:
        raise ValueError(f"hydrostatic fit needs >= 3 pressure nodes in [{z_lo}, {z_hi}] D")
    # ordinary least squares P = a + b z, with its covariance
    X = np.column_stack([np.ones_like(z), z])
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    a, b = coef
    dof = max(z.size - 2, 1)
    s2 = float(np.sum((y - X @ coef) ** 2) / dof)
    cov = s2 * np.linalg.inv(X.T @ X)
    H_p = -a / b
    jac_h = np.array([-1.0 / b, a / b**2])
    cos_t = math.cos(math.radians(theta_deg(f)))
    rho = grain_density(f)
    nu = -b / (rho * cos_t)
    out = xr.Dataset({
        "H_p": scalar(H_p, "hydrostatic flow height H_p", "D"),
        "H_p_fit_error": scalar(math.sqrt(max(jac_h @ cov @ jac_h, 0.0)),
                                "least-squares standard error of H_p", "D"),
        "nu_bar": scalar(nu, "bulk packing fraction from the hydrostatic fit", "1"),
        "nu_bar_fit_error": scalar(math.sqrt(max(cov[1, 1], 0.0)) / (rho * cos_t),
                                   "least-squares standard error of nu_bar", "1"),
        "fit_z_lo": scalar(z_lo, "bottom of the hydrostatic fit range", "D"),
        "fit_z_hi": scalar(z_hi, "top of the hydrostatic fit range", "D"),
    })
    return out


def normalized_pressure(fields: xr.Dataset) -> xr.DataArray:
    """P(z) scaled so that its value at the base equals the mass holdup (Fig. 10)."""
    f = _w(fields)
    p = f["pressure"]
    p_base = float(p.isel(z=0))
    holdup = float(f.attrs.get("mass_holdup", 1.0))
    return (p * holdup / p_base).assign_attrs(
        attrs("pressure normalised to the mass holdup at the base", "1")).rename("pressure_normalized")


# ---------------------------------------------------------------------------- velocity

def central_velocity_profile(fields: xr.Dataset, central_fraction: float = CENTRAL_FRACTION,
                             min_packing_fraction: float | None = None) -> xr.DataArray:
    """v_x(z) averaged (packing-fraction weighted) over the central part (Fig. 13) [sqrt(g D)].

    With `min_packing_fraction`, heights where the central part's mean packing
    fraction is below it (the dilute top) are NaN."""
    f = _w(fields)
    band = central_band(f, central_fraction)
    vx = f["velocity_x"].where(band, drop=True)
    nu = f["packing_fraction"].where(band, drop=True)
    out = weighted_mean(vx, nu, "y")
    if min_packing_fraction is not None:
        out = out.where(nu.mean("y") >= min_packing_fraction)
    return out.assign_attrs(attrs("streamwise velocity, central part", "sqrt(g D)")).rename(
        "velocity_x_central")


def velocity_height(fields: xr.Dataset, central_fraction: float = CENTRAL_FRACTION,
                    min_packing_fraction: float = DILUTE_PACKING_FRACTION) -> float:
    """H_v [D]: height of the maximum of the central v_x(z) (Fig. 10 inset), refined by
    a parabola through the maximum and its two neighbours.

    Only heights where the central packing fraction is >= `min_packing_fraction`
    count: above, a few ballistic grains give a noisy, often larger, v_x (in the
    demo run the maximum of the unmasked profile sat at nu = 1e-4, 1.5 D above the
    surface). When v_x still grows at the top of the dense flow, H_v is that top."""
    v = central_velocity_profile(fields, central_fraction, min_packing_fraction)
    z = v["z"].values
    a = v.values
    if not np.any(np.isfinite(a)):
        return float("nan")
    i = int(np.nanargmax(a))
    if 0 < i < a.size - 1 and np.all(np.isfinite(a[i - 1:i + 2])):
        ym, y0, yp = a[i - 1], a[i], a[i + 1]
        den = ym - 2 * y0 + yp
        if den < 0:
            dz = z[i + 1] - z[i]
            return float(z[i] + 0.5 * dz * (ym - yp) / den)
    return float(z[i])


def transverse_velocity_profile(fields: xr.Dataset, half_width: float = 2.5) -> xr.DataArray:
    """v_x(y) averaged over z (packing-fraction weighted), smoothed +-half_width [D] in y
    (Fig. 12: +-2.5 D) [sqrt(g D)]."""
    f = _w(fields)
    prof = weighted_mean(f["velocity_x"], f["packing_fraction"], "z")
    return smooth(prof, "y", half_width).assign_attrs(
        attrs(f"streamwise velocity averaged over z, smoothed +-{half_width:g} D", "sqrt(g D)")
    ).rename("velocity_x_transverse")


def wall_shear_layer(fields: xr.Dataset, level: float = SHEAR_LAYER_LEVEL,
                     half_width: float = 2.5, central_fraction: float = CENTRAL_FRACTION) -> xr.Dataset:
    """Width of the wall shear layers.

    Definition: the central value V_c is the mean of the smoothed transverse profile
    v_x(y) (`transverse_velocity_profile`) over the central part; from each wall, the
    layer width is the distance at which v_x(y) first reaches `level` * V_c (linear
    interpolation between nodes). The result is the mean of the two walls.

    Returns:
        Dataset with `wall_shear_layer_width` [D] (mean of both walls),
        `wall_shear_layer_fraction` (width / W), and the per-wall widths.
    """
    f = _w(fields)
    prof = transverse_velocity_profile(f, half_width)
    band = central_band(f, central_fraction)
    vc = float(prof.where(band).mean())
    y = prof["y"].values
    v = prof.values
    y0, W = float(y.min()), width(f)
    target = level * vc

    def first_crossing(yy: np.ndarray, vv: np.ndarray) -> float:
        for k in range(1, yy.size):
            if np.isfinite(vv[k]) and vv[k] >= target:
                if k == 0 or not np.isfinite(vv[k - 1]) or vv[k] == vv[k - 1]:
                    return float(yy[k])
                return float(yy[k - 1] + (target - vv[k - 1]) * (yy[k] - yy[k - 1]) / (vv[k] - vv[k - 1]))
        return float("nan")

    if np.isfinite(v[0]) and v[0] >= target:
        left = 0.0
    else:
        left = first_crossing(y - y0, v)
    rev_y = (y0 + W) - y[::-1]
    if np.isfinite(v[-1]) and v[-1] >= target:
        right = 0.0
    else:
        right = first_crossing(rev_y, v[::-1])
    mean = float(np.nanmean([left, right]))
    return xr.Dataset({
        "wall_shear_layer_width": scalar(mean, f"wall shear layer width (v_x reaches {level:g} of centre)", "D"),
        "wall_shear_layer_fraction": scalar(mean / W, "wall shear layer width / W", "1"),
        "wall_shear_layer_width_left": scalar(left, "shear layer width at y = 0", "D"),
        "wall_shear_layer_width_right": scalar(right, "shear layer width at y = W", "D"),
        "velocity_x_centre": scalar(vc, "streamwise velocity in the central part, z-averaged", "sqrt(g D)"),
    })


# ---------------------------------------------------------------------------- walls

def wall_friction_profile(fields: xr.Dataset, min_normal_stress: float = 1e-6,
                          half_width: float = 0.0, min_relative_normal_stress: float = 0.0) -> xr.DataArray:
    """Local wall friction mu_w(z) = |f_t|(z) / |f_n|(z) (Fig. 9).

    Args:
        fields: one window of fields.nc.
        min_normal_stress: NaN where |f_n| is below this [m g/D^2] (no grains).
        half_width: smooth f_t and f_n over +-half_width in z before the ratio [D]:
            wall contacts come in layers ~1 D apart, so on a 0.25 D grid the raw
            ratio jumps between nodes that hold a layer and nodes that hold almost none.
        min_relative_normal_stress: also NaN where |f_n| is below this fraction of
            its maximum (the dilute top, where a few contacts make mu_w noise).
    """
    f = _w(fields)
    if "wall_shear_stress" in f:
        ft = f["wall_shear_stress"]
    else:
        ft = np.hypot(f["wall_shear_stress_x"], f["wall_shear_stress_z"])
    fn = np.abs(f["wall_normal_stress"])
    ft = np.abs(ft)
    if half_width > 0:
        ft, fn = smooth(ft, "z", half_width), smooth(fn, "z", half_width)
    floor = max(min_normal_stress, min_relative_normal_stress * float(fn.max()))
    mu = (ft / fn).where(fn > floor)
    return mu.assign_attrs(attrs("local wall friction |f_t|/|f_n|", "1")).rename("wall_friction_profile")


def global_wall_friction(fields: xr.Dataset) -> float:
    """Global wall friction mu_w_hat = |F_t| / |F_n| over both walls (Table II).

    Uses `wall_friction` when present, else the total forces."""
    f = _w(fields)
    if "wall_friction" in f:
        return float(f["wall_friction"])
    ft = math.hypot(float(f["wall_shear_force_x"]), float(f["wall_shear_force_z"]))
    return ft / abs(float(f["wall_normal_force"]))


def wall_share_of_vertical_balance(fields: xr.Dataset) -> float:
    """|vertical wall friction| / (weight cos theta): the walls' share of the z force
    balance (Sec. V B: "of the order of one percent")."""
    f = _w(fields)
    cos_t = math.cos(math.radians(theta_deg(f)))
    return abs(float(f["wall_shear_force_z"])) / (float(f["weight"]) * cos_t)


def force_balance(fields: xr.Dataset) -> dict[str, float]:
    """Newton on the whole flowing mass, from the wall fixes' per-contact forces alone:
    x = (base shear + side-wall shear along x) / (weight sin theta) and z = (base normal
    force + the walls' upward friction) / (weight cos theta). Both are 1 in a steady flow
    (no net acceleration along the slope, no lift-off): an independent check of every
    steady state, of the contact binning and of the sign conventions. Measured on the
    committed steady states of the paper's scene: within 1.5 % of 1 (13-23 deg).
    The forces are the grains' on the base and the walls (docs/output-format.md): down
    the slope along x, and the walls' upward friction on the grains is -wall_shear_force_z.
    With periodic y (attribute side_walls = 0) there are no walls: their forces (NaN in
    fields.nc) count 0, and the base alone carries the flow."""
    f = _w(fields)
    th = math.radians(theta_deg(f))
    w = float(f["weight"])
    walls = int(fields.attrs.get("side_walls", 1)) != 0
    wx = float(f["wall_shear_force_x"]) if walls else 0.0
    wz = float(f["wall_shear_force_z"]) if walls else 0.0
    return {"force_balance_x": (float(f["base_shear_force_x"]) + wx) / (w * math.sin(th)),
            "force_balance_z": (float(f["base_normal_force"]) - wz) / (w * math.cos(th))}


# ---------------------------------------------------------------------------- base

def base_pressure_profile(fields: xr.Dataset, half_width: float = 1.0) -> xr.DataArray:
    """Base pressure P_B(y), smoothed +-half_width [D], scaled so its mean over y equals
    the mass holdup (Fig. 11)."""
    f = _w(fields)
    pb = smooth(f["base_normal_stress"], "y", half_width)
    holdup = float(f.attrs.get("mass_holdup", 1.0))
    return (pb * holdup / float(cell_mean(pb, "y"))).assign_attrs(
        attrs("base pressure normalised to the mass holdup", "1")).rename("base_pressure_normalized")


# ---------------------------------------------------------------------------- temperature

def temperature_profile(fields: xr.Dataset, z0: float = Z0,
                        min_packing_fraction: float | None = None) -> xr.DataArray:
    """T(z) averaged over the width (packing-fraction weighted), for z >= z0 (Fig. 15) [g D].

    With `min_packing_fraction`, heights whose y-averaged packing fraction is below
    it (the dilute top) are NaN."""
    f = _w(fields)
    t = weighted_mean(f["granular_temperature"], f["packing_fraction"], "y")
    if min_packing_fraction is not None:
        t = t.where(cell_mean(f["packing_fraction"], "y") >= min_packing_fraction)
    t = t.where(t["z"] >= z0 - 1e-9, drop=True)
    return t.assign_attrs(attrs("granular temperature averaged over y", "g D")).rename(
        "granular_temperature_bulk")


def basal_temperature(fields: xr.Dataset, z_top: float = BASAL_LAYER_TOP) -> float:
    """Temperature of the basal rolling layer: packing-fraction weighted mean of T over
    the width and 0 <= z <= z_top [g D] (the separate points of Fig. 15)."""
    f = _w(fields)
    sub = f.where(f["z"] <= z_top + 1e-9, drop=True)
    return float(weighted_mean(sub["granular_temperature"], sub["packing_fraction"], ["y", "z"]))


def base_temperature_profile(fields: xr.Dataset, z_top: float = BASAL_LAYER_TOP,
                             half_width: float = 2.5) -> xr.DataArray:
    """T at the base vs y: weighted mean over 0 <= z <= z_top, smoothed +-half_width
    (Fig. 16) [g D]."""
    f = _w(fields)
    sub = f.where(f["z"] <= z_top + 1e-9, drop=True)
    t = weighted_mean(sub["granular_temperature"], sub["packing_fraction"], "z")
    return smooth(t, "y", half_width).assign_attrs(
        attrs("granular temperature in the basal layer", "g D")).rename("granular_temperature_base")


# ---------------------------------------------------------------------------- surface

def bulk_packing_fraction_profile(fields: xr.Dataset) -> float:
    """Mean of the y-averaged packing fraction over `SURFACE_BULK_RANGE`."""
    f = _w(fields)
    nu = cell_mean(f["packing_fraction"], "y")
    lo, hi = SURFACE_BULK_RANGE
    return float(nu.where((nu["z"] >= lo) & (nu["z"] <= hi)).mean())


def surface_height(fields: xr.Dataset, level: float = SURFACE_LEVEL, *,
                   nu_level: float | None = None) -> xr.DataArray:
    """Free-surface height h(y) [D]: the highest z where nu(y, z) >= level * nu_bulk
    (linear interpolation to the crossing), nu_bulk from `bulk_packing_fraction_profile`;
    or, given `nu_level`, where nu(y, z) >= nu_level (an absolute packing fraction, e.g.
    ENVELOPE_PACKING_FRACTION for the envelope of the outermost grains)."""
    f = _w(fields)
    nu = f["packing_fraction"].transpose("y", "z")
    target = level * bulk_packing_fraction_profile(f) if nu_level is None else nu_level
    z = nu["z"].values
    h = np.full(nu.sizes["y"], np.nan)
    for j, col in enumerate(np.nan_to_num(nu.values)):
        k = np.nonzero(col >= target)[0]
        if k.size == 0:
            continue
        k = k[-1]
        if k + 1 < z.size and col[k] != col[k + 1]:
            h[j] = z[k] + (col[k] - target) * (z[k + 1] - z[k]) / (col[k] - col[k + 1])
        else:
            h[j] = z[k]
    what = f"nu = {level:g} nu_bulk" if nu_level is None else f"nu = {nu_level:g}"
    return xr.DataArray(h, coords={"y": nu["y"]}, dims="y", name="surface_height",
                        attrs=attrs(f"free-surface height ({what})", "D"))


def surface_shape(fields: xr.Dataset, central_fraction: float = CENTRAL_FRACTION,
                  wall_band: tuple[float, float] = SURFACE_WALL_BAND,
                  tolerance: float = SURFACE_FLAT_TOLERANCE, *,
                  nu_level: float | None = None) -> xr.Dataset:
    """Shape of the free surface: centre vs near-wall height (of the dense surface, or
    with `nu_level` of the height where nu falls below it: `surface_height`).

    h_centre: mean of `surface_height` over the central part; h_wall: mean over the
    bands wall_band[0] <= distance to a wall <= wall_band[1]. curvature =
    h_centre - h_wall; "convex" if > tolerance, "concave" if < -tolerance, else "flat"
    (Sec. IV B: unidirectional flows convex, convective concave).
    The shape string is the attribute `shape` of `surface_curvature` and the
    variable `surface_convex` is +1 / 0 / -1.
    """
    f = _w(fields)
    h = surface_height(f, nu_level=nu_level)
    y = h["y"]
    W = width(f)
    y0 = float(y.min())
    dist = np.minimum(y - y0, y0 + W - y)
    hc = float(h.where(central_band(f, central_fraction)).mean())
    hw = float(h.where((dist >= wall_band[0]) & (dist <= wall_band[1])).mean())
    curv = hc - hw
    shape = "convex" if curv > tolerance else ("concave" if curv < -tolerance else "flat")
    return xr.Dataset({
        "surface_height_centre": scalar(hc, "free-surface height, central part", "D"),
        "surface_height_wall": scalar(hw, "free-surface height near the walls", "D"),
        "surface_height_mean": scalar(float(h.mean()), "free-surface height, mean over y", "D"),
        "surface_curvature": scalar(curv, "surface height centre minus near-wall", "D", shape=shape),
        "surface_convex": scalar({"convex": 1, "flat": 0, "concave": -1}[shape],
                                 "surface shape (+1 convex, 0 flat, -1 concave)", "1"),
    })


def flow_rate(fields: xr.Dataset) -> float:
    """Volume flow rate of grains per unit width, Q = (1/W) integral of nu v_x dy dz
    [D sqrt(g D)] (times the grains' density: the mass flow rate per unit width), over
    the steady mean (`one_window`): the y mean (`cell_mean`, as `mass_holdup`) of nu v_x,
    integrated over z. It is the product of the averaged nu and v_x (v_x the kernel-
    weighted mean grain velocity of a node), which differs from the mean of nu v_x by
    their correlation between samples and from the mass flux by the polydispersity's
    weighting (small in a steady flow; not measured here). A plug of nu 0.6 moving at v
    over a height h gives 0.6 v h (tests/test_phase_map.py)."""
    f = _w(fields)
    q = cell_mean((f["packing_fraction"] * f["velocity_x"]).fillna(0.0), "y")
    return float(np.trapezoid(q.values, q["z"].values))


def mass_holdup(fields: xr.Dataset) -> float:
    """Measured mass holdup H~ = integral of the y-averaged packing fraction over z / D
    (trapezoidal mean over y: see `cell_mean`)."""
    f = _w(fields)
    nu = cell_mean(f["packing_fraction"].fillna(0.0), "y")
    return float(np.trapezoid(nu.values, nu["z"].values))
