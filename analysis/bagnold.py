"""Bagnold profile over the basal rolling layer (Sec. V C, Figs 14 and 19).

With V_s the velocity at z0 = 1.5 D, V'_x = (V_x - V_s)/sqrt(g D), z' = (z - z0)/D and
H' = (H_p - z0)/D, Bagnold's scaling integrated from z0 gives

    V'_x = A [H'^{3/2} - (H' - z')^{3/2}],     0 <= z' <= H'.

`bagnold_fit` fits A and V_s (and H' unless it is given from the hydrostatic H_p) to
the y-averaged profile `velocity_x_profile`(z) by least squares over z0 <= z <= z_top.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr
from scipy.optimize import least_squares

from ._common import Z0, attrs, one_window, scalar


def bagnold_velocity(z: np.ndarray, A: float, H_prime: float, V_s: float, z0: float = Z0) -> np.ndarray:
    """V_x(z) = V_s + A [H'^{3/2} - (H' - z')^{3/2}] (g = D = 1) [sqrt(g D)].

    (H' - z') is clipped at 0, so the profile is flat above H_p."""
    zp = np.asarray(z, dtype=float) - z0
    return V_s + A * (H_prime ** 1.5 - np.clip(H_prime - zp, 0.0, None) ** 1.5)


def sliding_velocity(profile: xr.DataArray, z0: float = Z0) -> float:
    """Measured V_s: v_x(z) linearly interpolated at z0 [sqrt(g D)]."""
    return float(np.interp(z0, profile["z"].values, profile.values))


def bagnold_fit(profile: xr.DataArray | xr.Dataset, H_p: float | None = None, z0: float = Z0,
                z_top: float | None = None) -> xr.Dataset:
    """Fit the Bagnold profile.

    Args:
        profile: v_x(z) [sqrt(g D)], or a fields Dataset (its `velocity_x_profile` is used).
        H_p: hydrostatic height [D]; when given, H' = (H_p - z0) is fixed, otherwise fitted.
        z0: top of the basal layer [D].
        z_top: top of the fit range [D]; default min(H_p, height of the velocity maximum),
            or (height of the maximum - 0.5 D) without H_p (above the maximum the dilute
            ballistic top bends the profile, Fig. 13).

    Returns:
        Dataset of scalars: `A` [1], `H_prime` [1], `V_s_fit` [sqrt(g D)],
        `V_s_measured` (v_x at z0), their least-squares standard errors `*_fit_error`,
        `max_relative_error` = max over the fit range of |V_fit - V_x| / |V_x| (the
        quantity of Fig. 19), and the profile `relative_error`(z).
    """
    if isinstance(profile, xr.Dataset):
        profile = one_window(profile)["velocity_x_profile"]
    z_all = profile["z"].values
    v_all = profile.values
    finite = np.isfinite(v_all)
    if z_top is None:
        z_max = float(z_all[finite][np.nanargmax(v_all[finite])])
        # without H_p, stop half a grain below the maximum: the node holding the
        # maximum may already lie in the ballistic top
        z_top = z_max - 0.5 if H_p is None else min(H_p, z_max)
    sel = finite & (z_all >= z0 - 1e-9) & (z_all <= z_top + 1e-9)
    z, v = z_all[sel], v_all[sel]
    if z.size < 4:
        raise ValueError(f"Bagnold fit needs >= 4 nodes in [{z0}, {z_top}] D, got {z.size}")
    V_s_meas = sliding_velocity(profile, z0)
    zp_max = float(z.max() - z0)
    if H_p is not None:
        Hp_fixed = (H_p - z0)

        def resid(p):
            return bagnold_velocity(z, p[0], Hp_fixed, p[1], z0) - v
        x0 = [max((v.max() - V_s_meas) / max(Hp_fixed, 1e-3) ** 1.5, 1e-3), V_s_meas]
        res = least_squares(resid, x0, xtol=1e-15, ftol=1e-15, gtol=1e-15, method="lm")
        A, V_s = res.x
        H_prime = Hp_fixed
        names = ["A", "V_s"]
    else:
        def resid(p):
            # (H' - z')^{3/2} is clipped at 0, so any H' > 0 is a valid profile
            return bagnold_velocity(z, p[0], abs(p[1]), p[2], z0) - v
        best = None
        for H0 in (zp_max, 1.1 * zp_max, 1.5 * zp_max):  # a few starts: H' is the nonlinear one
            x0 = [max((v.max() - V_s_meas) / H0 ** 1.5, 1e-3), H0, V_s_meas]
            r = least_squares(resid, x0, xtol=1e-15, ftol=1e-15, gtol=1e-15, method="lm")
            if best is None or r.cost < best.cost:
                best = r
        res = best
        res.x[1] = abs(res.x[1])
        A, H_prime, V_s = res.x
        names = ["A", "H_prime", "V_s"]
    dof = max(z.size - len(res.x), 1)
    s2 = float(np.sum(res.fun ** 2) / dof)
    try:
        cov = s2 * np.linalg.inv(res.jac.T @ res.jac)
        err = dict(zip(names, np.sqrt(np.clip(np.diag(cov), 0.0, None))))
    except np.linalg.LinAlgError:
        err = dict.fromkeys(names, float("nan"))
    fit = bagnold_velocity(z, A, H_prime, V_s, z0)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = (fit - v) / np.abs(v)
    rel_da = xr.DataArray(rel, coords={"z": z}, dims="z",
                          attrs=attrs("relative error of the Bagnold fit (V_fit - V_x)/|V_x|", "1"))
    return xr.Dataset({
        "A": scalar(A, "Bagnold coefficient A", "1"),
        "A_fit_error": scalar(err["A"], "least-squares standard error of A", "1"),
        "H_prime": scalar(H_prime, "Bagnold height H' = (H_p - z0)/D", "1"),
        "H_prime_fit_error": scalar(err.get("H_prime", 0.0), "least-squares standard error of H'", "1",
                                    note="0 when H' is fixed from H_p"),
        "V_s_fit": scalar(V_s, "sliding velocity from the Bagnold fit", "sqrt(g D)"),
        "V_s_fit_error": scalar(err["V_s"], "least-squares standard error of V_s", "sqrt(g D)"),
        "V_s_measured": scalar(V_s_meas, f"velocity at z0 = {z0:g} D", "sqrt(g D)"),
        "max_relative_error": scalar(float(np.nanmax(np.abs(rel))), "worst relative error of the Bagnold fit", "1"),
        "fit_z_top": scalar(z_top, "top of the Bagnold fit range", "D"),
        "relative_error": rel_da.rename({"z": "z_fit"}),
    })


def collapse(profile: xr.DataArray, fit: xr.Dataset, z0: float = Z0) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates of the Bagnold collapse (Fig. 14): (z'/H', V'_x / (A H'^{3/2})), whose
    theory curve is 1 - (1 - zeta)^{3/2}."""
    A, Hp, Vs = float(fit["A"]), float(fit["H_prime"]), float(fit["V_s_fit"])
    z = profile["z"].values
    sel = (z >= z0) & (z <= z0 + Hp)
    zeta = (z[sel] - z0) / Hp
    return zeta, (profile.values[sel] - Vs) / (A * Hp ** 1.5)


def predicted_A(mean_I: float, nu_bar: float, theta: float) -> float:
    """Bagnold coefficient implied by a constant inertial number (theta in degrees).

    Integrating dV/dz = I sqrt(P/rho_g) / D with P = (H_p - z) nu_bar rho_g g cos(theta)
    gives A = (2/3) <I> sqrt(nu_bar cos(theta)). The paper (Sec. VI) prints
    "(2/3) <I> sqrt(nu) cos(theta)"; the derivation puts cos(theta) under the root,
    which is what this returns.
    """
    return 2.0 / 3.0 * mean_I * math.sqrt(nu_bar * math.cos(math.radians(theta)))
