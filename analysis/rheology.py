"""Averaged viscoplastic rheology (Sec. VI, Figs 18 and 20).

* strain-rate tensor of the x-averaged velocity field (d/dx = 0):
  gamma_dot_ij = d_i v_j + d_j v_i, then averaged over y at each z (the paper's
  <gamma_dot>(z) = (1/LW) int int gamma_dot dx dy);
* tensor norm |a| = sqrt(sum_ij a_ij^2 / 2) (Jop et al. 2006), which is dv_x/dz for a
  simple shear; the deviator is a - tr(a) I / 3;
* I(z) = |<gamma_dot>|(z) D / sqrt(P(z)/rho_g), <I> its mean over 1.5 < z/D < 6.5;
* mu = tan(theta) - mu_w_hat (H_p - z0) / W, fitted by
  mu(I) = mu_s + (mu_2 - mu_s) / (1 + I_0 / I).
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr
from scipy.optimize import curve_fit

from ._common import Z0, attrs, grain_density, one_window, scalar

#: z range [D] over which <I> is averaged (Sec. VI).
I_AVERAGE_RANGE = (1.5, 6.5)
COMPONENTS = ("x", "y", "z")


def strain_rate_tensor(fields: xr.Dataset) -> xr.DataArray:
    """gamma_dot_ij(y, z) = d_i v_j + d_j v_i with d/dx = 0 [1/sqrt(D/g)].

    Returns a DataArray with dims (i, j, y, z), i, j in ("x", "y", "z"). Derivatives are
    centred differences on the node grid (one-sided at the edges); empty nodes (NaN
    velocity) give NaN.
    """
    f = one_window(fields)
    v = {c: np.asarray(f[f"velocity_{c}"].transpose("y", "z").values, dtype=float) for c in COMPONENTS}
    y = np.asarray(f["y"].values, dtype=float)
    z = np.asarray(f["z"].values, dtype=float)
    grad = {}  # grad[(i, j)] = d_i v_j
    for j in COMPONENTS:
        grad[("x", j)] = np.zeros_like(v[j])
        grad[("y", j)] = np.gradient(v[j], y, axis=0)
        grad[("z", j)] = np.gradient(v[j], z, axis=1)
    arr = np.array([[grad[(i, j)] + grad[(j, i)] for j in COMPONENTS] for i in COMPONENTS])
    out = xr.DataArray(arr, dims=("i", "j", "y", "z"),
                       coords={"i": list(COMPONENTS), "j": list(COMPONENTS), "y": f["y"], "z": f["z"]})
    out.attrs = attrs("strain-rate tensor d_i v_j + d_j v_i", "1/sqrt(D/g)")
    return out.rename("strain_rate")


def tensor_norm(a: xr.DataArray) -> xr.DataArray:
    """|a| = sqrt(sum_ij a_ij^2 / 2) over dims (i, j)."""
    return np.sqrt((a ** 2).sum(("i", "j"), skipna=False) / 2.0)


def deviator(a: xr.DataArray) -> xr.DataArray:
    """a - tr(a) I / 3 over dims (i, j)."""
    tr = sum(a.sel(i=c, j=c) for c in COMPONENTS)
    eye = xr.DataArray(np.eye(3), coords={"i": list(COMPONENTS), "j": list(COMPONENTS)}, dims=("i", "j"))
    return a - tr * eye / 3.0


def mean_strain_rate(fields: xr.Dataset) -> xr.DataArray:
    """<gamma_dot>(i, j, z): the strain-rate tensor averaged over y (plain mean over the
    nodes holding grains) [1/sqrt(D/g)]."""
    return strain_rate_tensor(fields).mean("y", skipna=True).assign_attrs(
        attrs("strain-rate tensor averaged over y", "1/sqrt(D/g)"))


def strain_rate_norms(fields: xr.Dataset) -> xr.Dataset:
    """Profiles (z) of |<gamma_dot>|, |dev <gamma_dot>| and their relative difference
    (|a| - |dev a|) / |a| (Sec. VI: < 0.35 % in the paper)."""
    g = mean_strain_rate(fields)
    n = tensor_norm(g)
    d = tensor_norm(deviator(g))
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = (n - d) / n
    return xr.Dataset({
        "strain_rate_norm": n.assign_attrs(attrs("norm of the y-averaged strain rate", "1/sqrt(D/g)")),
        "deviator_norm": d.assign_attrs(attrs("norm of its deviator", "1/sqrt(D/g)")),
        "deviator_norm_difference": rel.assign_attrs(attrs("(|a| - |dev a|) / |a|", "1")),
    })


def inertial_number_profile(fields: xr.Dataset) -> xr.DataArray:
    """I(z) = |<gamma_dot>|(z) D / sqrt(P(z)/rho_g) (Fig. 18); NaN where P <= 0."""
    f = one_window(fields)
    n = strain_rate_norms(f)["strain_rate_norm"]
    p = f["pressure"]
    rho = grain_density(f)
    inertial = n / np.sqrt(p.where(p > 0) / rho)
    return inertial.assign_attrs(attrs("inertial number", "1")).rename("inertial_number")


def mean_inertial_number(fields: xr.Dataset, z_range: tuple[float, float] = I_AVERAGE_RANGE) -> float:
    """<I>: mean of I(z) over z_range[0] < z < z_range[1] (open interval, Sec. VI)."""
    i_z = inertial_number_profile(fields)
    z = i_z["z"]
    return float(i_z.where((z > z_range[0]) & (z < z_range[1])).mean())


def max_deviator_difference(fields: xr.Dataset, z_range: tuple[float, float] = I_AVERAGE_RANGE) -> float:
    """Largest |(|a| - |dev a|)/|a|| of <gamma_dot>(z) over z_range."""
    rel = strain_rate_norms(fields)["deviator_norm_difference"]
    z = rel["z"]
    return float(np.abs(rel.where((z > z_range[0]) & (z < z_range[1]))).max())


def effective_friction(theta: float, mu_w_hat: float, H_p: float, W: float, z0: float = Z0) -> float:
    """mu = tan(theta) - mu_w_hat (H_p - z0) / W (theta in degrees; lengths in D)."""
    return math.tan(math.radians(theta)) - mu_w_hat * (H_p - z0) / W


def mu_of_I(inertial, mu_s: float, mu_2: float, I_0: float):
    """mu(I) = mu_s + (mu_2 - mu_s) / (1 + I_0 / I)."""
    return mu_s + (mu_2 - mu_s) / (1.0 + I_0 / np.asarray(inertial, dtype=float))


def offset_from_curve(inertial, mu, curve) -> float | np.ndarray:
    """mu - mu(I) of a fitted curve (a mapping with mu_s, mu_2, I_0, e.g. targets.toml
    [rheology.BRANCH]): how far points (I, mu) lie above the curve."""
    out = np.asarray(mu, dtype=float) - mu_of_I(inertial, curve["mu_s"], curve["mu_2"], curve["I_0"])
    return float(out) if out.ndim == 0 else out


def inertial_number_of_mu(mu, mu_s: float, mu_2: float, I_0: float):
    """The inverse of `mu_of_I`: I = I_0 (mu - mu_s) / (mu_2 - mu); NaN where no I > 0
    gives `mu` (mu <= mu_s or mu >= mu_2)."""
    mu = np.asarray(mu, dtype=float)
    inside = (mu > mu_s) & (mu < mu_2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(inside, I_0 * (mu - mu_s) / (mu_2 - mu), np.nan)


def dmu_dI(inertial, mu_s: float, mu_2: float, I_0: float):
    """The slope of `mu_of_I`: (mu_2 - mu_s) I_0 / (I + I_0)^2."""
    x = np.asarray(inertial, dtype=float)
    return (mu_2 - mu_s) * I_0 / (x + I_0) ** 2


#: Refits of the effective variance (`fit_mu_of_I` with `inertial_error`), each with the
#: slope of the previous fit, until no parameter moves by more than
#: EFFECTIVE_VARIANCE_TOL of its error, at most this many. On the campaign's points
#: (session 22) the convective branch (20-23, chi²/dof 2.5) settles to 6e-5 of its errors
#: in 3 refits; the unidirectional states from the drop (15-19, chi²/dof 37) to 8e-4 in 6
EFFECTIVE_VARIANCE_REFITS = 20
EFFECTIVE_VARIANCE_TOL = 1e-3


def fit_mu_of_I(inertial, mu, mu_error=None, p0=None, inertial_error=None) -> xr.Dataset:
    """Least-squares fit of mu(I) (scipy curve_fit), bounded to mu_s, mu_2 >= 0, I_0 > 0.

    Args:
        inertial: <I> of each run.
        mu: effective friction of each run.
        mu_error: standard errors of mu (absolute_sigma); None: errors from the scatter.
        p0: initial (mu_s, mu_2, I_0); default from the data range.
        inertial_error: standard errors of <I>, with `mu_error`: each point then weighs
            by its effective variance mu_error^2 + (dmu/dI inertial_error)^2 (the error
            of I moved onto mu along the fitted curve; refitted until the parameters
            settle, `EFFECTIVE_VARIANCE_TOL`). Without it the errors of I count as none: a steady flow's mu_eff is
            set by theta to ~1e-4, its <I> only to ~1 %, so with a curve of slope 0.1-0.3
            the error of I is the larger one and chi^2 would read the curve as missing
            points it passes through.

    Returns:
        Dataset with `mu_s`, `mu_2`, `I_0`, their `*_error` (sqrt of the covariance
        diagonal) and `covariance` (dims param, param2).
    """
    x = np.asarray(inertial, dtype=float)
    y = np.asarray(mu, dtype=float)
    good = np.isfinite(x) & np.isfinite(y) & (x > 0)
    sig = sig_x = None
    if mu_error is not None:
        sig = np.asarray(mu_error, dtype=float)
        good &= np.isfinite(sig) & (sig > 0)
        if inertial_error is not None:
            sig_x = np.asarray(inertial_error, dtype=float)
            good &= np.isfinite(sig_x) & (sig_x >= 0)
            sig_x = sig_x[good]
        sig = sig[good]
    x, y = x[good], y[good]
    if x.size < 4:
        raise ValueError(f"mu(I) fit needs >= 4 points (3 parameters + 1), got {x.size}")
    if p0 is None:
        p0 = (max(float(y.min()) * 0.9, 0.0), max(float(y.max()) * 1.1, 1e-3), float(np.median(x)))

    def fit(sigma, start):
        # the physical branch: mu_s, mu_2 >= 0 and I_0 > 0 (unbounded, a narrow range of I
        # can also be fitted by I_0 < 0 with mu_s > mu_2, a curve with a pole at I = -I_0)
        return curve_fit(mu_of_I, x, y, p0=start, sigma=sigma, absolute_sigma=sigma is not None,
                         bounds=([0.0, 0.0, 1e-9], [np.inf, np.inf, np.inf]), max_nfev=20_000)

    popt, pcov = fit(sig, p0)
    if sig_x is not None:
        mu_only = sig
        for _ in range(EFFECTIVE_VARIANCE_REFITS):
            sig = np.hypot(mu_only, dmu_dI(x, *popt) * sig_x)
            last = popt
            popt, pcov = fit(sig, popt)
            scale = np.sqrt(np.clip(np.diag(pcov), 1e-300, None))
            if np.all(np.abs(popt - last) <= EFFECTIVE_VARIANCE_TOL * scale):
                break
    err = np.sqrt(np.clip(np.diag(pcov), 0.0, None))
    names = ["mu_s", "mu_2", "I_0"]
    out = {
        "mu_s": scalar(popt[0], "static friction mu_s of mu(I)", "1"),
        "mu_2": scalar(popt[1], "limiting friction mu_2 of mu(I)", "1"),
        "I_0": scalar(popt[2], "inertial-number scale I_0 of mu(I)", "1"),
    }
    for k, n in enumerate(names):
        out[f"{n}_error"] = scalar(err[k], f"standard error of {n} (fit covariance)", "1")
    out["covariance"] = xr.DataArray(pcov, dims=("param", "param2"),
                                     coords={"param": names, "param2": names},
                                     attrs=attrs("covariance of (mu_s, mu_2, I_0)", "1"))
    out["n_points"] = scalar(x.size, "number of points in the fit", "1")
    # with 4 points for 3 parameters one degree of freedom is left: chi^2 per dof (with
    # the points' errors) says whether the curve passes through them within their errors
    res = (y - mu_of_I(x, *popt)) / (sig if sig is not None else 1.0)
    chi2 = float(np.dot(res, res)) / (x.size - 3)
    out["chi2_per_dof"] = scalar(chi2 if sig is not None else float("nan"),
                                 "chi^2 per degree of freedom (nan without point errors)", "1")
    out["chi2_per_dof"].attrs["point_errors"] = ("mu and I (effective variance)" if sig_x is not None
                                                 else "mu only" if sig is not None else "none")
    return xr.Dataset(out)
