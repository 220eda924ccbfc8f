"""Independent checks of the coarse-grained stress field (fields.nc `stress_*`).

Each check compares the stress, computed from the contact forces and branches, with
something measured without it: the pressure P(z) (the weight of the grains above z,
from the packing fraction), the side-wall and base stresses (from the wall contacts),
and the symmetry of the Cauchy stress. Used by tests/test_stress.py on small scenes and
by bench/stress_paper_scale.py on the paper's scene. `ds` is one window of fields.nc
(or a mean of windows) with the file's attributes (L, W, theta_deg).
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

#: Half-width of the z running mean [D] before comparing the point-particle stress with
#: the cap-volume pressure (the two differ at the scale of one layer of grains).
SMOOTH = 0.5


def yavg(ds: xr.Dataset, name: str) -> np.ndarray:
    """Trapezoidal mean over y of a (z, y) field: its profile in z."""
    wy = np.full(ds.sizes["y"], float(ds.y[1] - ds.y[0]))
    wy[0] = wy[-1] = wy[0] / 2
    return np.tensordot(wy, ds[name].transpose(..., "y", "z").values, axes=([0], [-2])) / ds.attrs["W"]


def zsmooth(ds: xr.Dataset, prof: np.ndarray, half_width: float = SMOOTH) -> np.ndarray:
    """Running mean of a z profile over +-half_width [D]."""
    z = ds.z.values
    S = (np.abs(z[:, None] - z[None, :]) <= half_width + 1e-9).astype(float)
    return (prof @ S.T) / S.sum(axis=1)


def contact_part(ds: xr.Dataset, ab: str) -> xr.DataArray:
    """stress_ab minus its kinetic part."""
    a, b = sorted(ab)
    return ds[f"stress_{ab}"] - ds[f"kinetic_stress_{a}{b}"]


def boundary_errors(ds: xr.Dataset) -> tuple[float, float, float]:
    """Contact stress at the boundary nodes minus the measured wall stresses, relative
    (base normal, base shear, side-wall normal)."""
    base_n = contact_part(ds, "zz").isel(z=0) - ds.base_normal_stress
    base_t = contact_part(ds, "xz").isel(z=0) + ds.base_shear_stress_x
    walls = 0.5 * (contact_part(ds, "yy").isel(y=0) + contact_part(ds, "yy").isel(y=-1))
    wall_n = walls - ds.wall_normal_stress
    return (float(np.abs(base_n).max() / np.abs(ds.base_normal_stress).max()),
            float(np.abs(base_t).max() / np.abs(ds.base_shear_stress_x).max()),
            float(np.abs(wall_n).max() / np.abs(ds.wall_normal_stress).max()))


def sigma_zz_error(ds: xr.Dataset) -> float:
    """max_z |<sigma_zz>_y - P| (both smoothed over +-SMOOTH) / P(0)."""
    szz, P = yavg(ds, "stress_zz"), ds.pressure.values
    return float(np.abs(zsmooth(ds, szz) - zsmooth(ds, P)).max() / P[0])


def shear_balance(ds: xr.Dataset) -> dict[str, np.ndarray | float]:
    """x balance of the slab above z in a steady flow:

        -<sigma_xz>_y L W = M(z) sin(theta) - F_wx(z),  M(z) cos(theta) = P L W - F_wz(z),

    F_w.(z) the force of the grains on both side walls above z. Returns the smoothed
    profiles `got` (-<sigma_xz>_y) and `expected`, the bulk mask (z >= 1.5 D where
    P > 0.2 P(0)), and `error`: max over the bulk of |got - expected| / expected(0).
    """
    z = ds.z.values
    dz = float(z[1] - z[0])
    L, W = ds.attrs["L"], ds.attrs["W"]
    tan = math.tan(math.radians(ds.attrs["theta_deg"]))

    def above(s):  # both walls, per unit length L: 2 L sum over nodes above z of stress dz
        return 2 * L * dz * (np.cumsum(s[::-1])[::-1] - s)

    fwx, fwz = above(ds.wall_shear_stress_x.values), above(ds.wall_shear_stress_z.values)
    expected = zsmooth(ds, (tan * (ds.pressure.values * L * W - fwz) - fwx) / (L * W))
    got = -zsmooth(ds, yavg(ds, "stress_xz"))
    P = ds.pressure.values
    bulk = (z >= 1.5) & (P > 0.2 * P[0])
    err = float(np.abs(got[bulk] - expected[bulk]).max() / expected[0]) if bulk.any() else math.nan
    return {"got": got, "expected": expected, "bulk": bulk, "error": err,
            "ratio_to_sigma_zz": got[bulk] / zsmooth(ds, yavg(ds, "stress_zz"))[bulk], "tan": tan}


def antisymmetric_max(ds: xr.Dataset) -> dict[str, float]:
    """Bulk (z = 1.5 D to 1 D below the top of the pile) max of the y-averaged, smoothed
    |sigma_ab - sigma_ba| / P(0), per pair. At the base the friction torque makes it as
    large as sigma_xz itself (the basal layer's couple stress): left out."""
    z = ds.z.values
    P = ds.pressure.values
    top = z[P > 0.05 * P[0]].max()
    bulk = (z >= 1.5) & (z <= top - 1.0)
    out = {}
    for a, b in (("xz", "zx"), ("yz", "zy"), ("xy", "yx")):
        anti = zsmooth(ds, yavg(ds, f"stress_{a}") - yavg(ds, f"stress_{b}"))
        out[a] = float(np.abs(anti[bulk]).max() / P[0]) if bulk.any() else math.nan
    return out
