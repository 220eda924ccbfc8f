"""The errors of a run's average against run.target_error (`run.until = "error"`).

`target_errors` gives, for every observable the scene targets (the kinetic energy, mu_w,
V_s, H_p), the standard error of its mean over the average in progress and whether the
target is met; the runner stops averaging once `all_met`. The kinetic energy's error
comes from its samples (`steady.mean_error`), the others' from their per-window values
in fields.nc (`steady.window_mean_error`), whose statistical inefficiency is floored by
the kinetic energy's; mu_w's by its own, from the per-sample wall forces of the time
series, where the run records them (`analysis.stats.wall_friction_inefficiency`: the
kinetic energy's g overstates mu_w's error ~2.3x at 21.5 deg with windows of 25).

Imports the base layer, `study.workflow.steady` and pure analysis (`analysis.profiles`,
`analysis._common`); must not import the runner, analysis's reporting or the CLI.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ..rundir import RunDir

if TYPE_CHECKING:
    from ..engine.simulation import Simulation


def ke_series(sim: Simulation):
    """(t, kinetic energy) of the first sampler that records it, None without one."""
    for smp in sim.samplers:
        if hasattr(smp, "kinetic_energy_series"):
            return smp.kinetic_energy_series()
    return None


def wall_force_series(sim: Simulation):
    """(t, F_n, F_x, F_z) per sample of the first sampler that records the wall forces,
    None without one."""
    for smp in sim.samplers:
        if hasattr(smp, "wall_force_series"):
            return smp.wall_force_series()
    return None


def wall_friction_g_windows(sim: Simulation, t0: float, length: float) -> float | None:
    """mu_w's statistical inefficiency in windows of `length` over the average from t0,
    from the per-sample wall forces (`analysis.stats.wall_friction_influence`: the
    correlation of mu_w's ratio-of-means estimator); None when fewer than
    MIN_WALL_SAMPLES are finite (periodic y, a run resumed from before the time series
    had them)."""
    import numpy as np

    from analysis.stats import MIN_WALL_SAMPLES, wall_friction_influence

    from . import steady

    series = wall_force_series(sim)
    if series is None:
        return None
    t, fn, fx, fz = series
    after = t > t0 + 1e-9
    u = wall_friction_influence(fn[after], fx[after], fz[after])
    u = u[np.isfinite(u)]
    if u.size < MIN_WALL_SAMPLES:
        return None
    spacing = sim.scene.sampling.every * sim.scene.dt
    return max(1.0, float(steady.statistical_inefficiency(u)) * spacing / length)


def window_values(sim: Simulation, t0: float) -> tuple[dict, float]:
    """Per-window mu_w (wall_friction), V_s (v_x of the y-averaged profile at z0 = 1.5 D:
    the sliding velocity of Table II, `analysis.bagnold.sliding_velocity`) and H_p
    (`analysis.profiles.hydrostatic_fit`) of the windows of fields.nc that start at t0
    or later, and the window length [sqrt(D/g)]; ({}, length) when there is no file yet.
    The windows a restore rebuilt without their fields (the global attribute
    `restored_without_fields`, `study.workflow.restore`) are left out: their NaN is a
    value not kept, not an observable the scene lacks, so the average waits for the
    windows recorded since. Rank 0 (reads the file: three variables of it)."""
    length = sim.steady_window_steps * sim.scene.dt
    out_dir = getattr(sim, "out_dir", None)
    path = None if out_dir is None else RunDir(out_dir).fields
    if path is None or not path.is_file():
        return {}, length
    import numpy as np
    import xarray as xr

    from analysis._common import Z0, parse_ranges
    from analysis.profiles import hydrostatic_fit

    from ..engine.samplers.fields import RESTORED_WITHOUT_FIELDS

    with xr.open_dataset(path) as ds:
        lost = set(parse_ranges(ds.attrs.get(RESTORED_WITHOUT_FIELDS, "")))
        keep = np.array([i for i in np.flatnonzero(ds["window_start"].values >= t0 - 1e-6 * max(1.0, abs(t0)))
                         if int(i) not in lost], dtype=int)
        names = [n for n in ("wall_friction", "pressure", "velocity_x_profile") if n in ds]
        sub = ds[names].isel(window=keep).load()
    out = {}
    if "wall_friction" in sub:
        out["mu_w"] = np.asarray(sub["wall_friction"].values, dtype=float)
    if "velocity_x_profile" in sub:
        prof = sub["velocity_x_profile"]
        z = prof["z"].values
        out["V_s"] = np.array([np.interp(Z0, z, prof.isel(window=i).values)
                               for i in range(prof.sizes["window"])], dtype=float)
    if "pressure" in sub:
        hp = []
        for i in range(sub.sizes["window"]):
            try:
                hp.append(float(hydrostatic_fit(sub[["pressure"]].isel(window=i))["H_p"]))
            except (ValueError, KeyError, np.linalg.LinAlgError, ZeroDivisionError):
                hp.append(float("nan"))
        out["H_p"] = np.array(hp, dtype=float)
    return out, length


def target_errors(sim: Simulation) -> dict[str, dict]:
    """The standard error of each observable of run.target_error over the average from
    sim.steady_at (rank 0): the kinetic energy's from its samples, variance and
    correlation taken over [steady_at - run.steady_span, now] (`steady.mean_error`; the
    drift test found that span steady); mu_w, V_s and H_p from their per-window values
    (`steady.window_mean_error`), their statistical inefficiency at least the kinetic
    energy's in windows (mu_w's: at least its own from the per-sample wall forces, where
    the time series has them, `wall_friction_g_windows`). {name: {target, relative, measured, value, error, achieved,
    met, n, n_effective}}; an observable the files do not have (mu_w without side walls,
    H_p where no window's pressure fits) is measured = false and not waited for."""
    import numpy as np

    from . import steady
    from ..scene import RELATIVE_TARGETS

    s = sim.scene
    r = s.run
    t0 = sim.steady_at
    out: dict[str, dict] = {}
    series = ke_series(sim)
    if series is None or t0 is None:
        return out
    t, ke = series
    ke_err = steady.mean_error(ke[t > t0 + 1e-9], context=ke[t > t0 - r.steady_span])
    spacing = s.sampling.every * s.dt
    targets = r.target_error.targets()
    windows, length = ({}, 1.0)
    if set(targets) - {"kinetic_energy"}:
        windows, length = window_values(sim, t0)
    g_windows = ke_err.g * spacing / length if math.isfinite(ke_err.g) else 1.0
    g_mu = wall_friction_g_windows(sim, t0, length) if "mu_w" in targets else None
    for name, target in targets.items():
        relative = name in RELATIVE_TARGETS
        entry = {"target": target, "relative": relative}
        if name == "kinetic_energy":
            e = ke_err
        else:
            vals = windows.get(name)
            if vals is not None and vals.size and not np.isfinite(vals).any():
                out[name] = {**entry, "measured": False, "met": True}
                continue
            floor = g_mu if name == "mu_w" and g_mu is not None else g_windows
            e = steady.window_mean_error(np.array([]) if vals is None else vals, min_g=floor)
        achieved = e.error / abs(e.mean) if relative and e.mean else e.error
        out[name] = {**entry, "measured": True, "value": finite(e.mean), "error": finite(e.error),
                     "achieved": finite(achieved), "met": bool(achieved <= target),
                     "n": int(e.n), "n_effective": finite(e.n_effective)}
    return out


def finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def all_met(errors: dict[str, dict]) -> bool:
    return bool(errors) and all(e["met"] for e in errors.values())


def errors_line(errors: dict[str, dict]) -> str:
    parts = []
    for name, e in errors.items():
        if not e.get("measured", True):
            parts.append(f"{name} not measured")
            continue
        a = e.get("achieved")
        shown = "inf" if a is None else (f"{a:.2%}" if e["relative"] else f"{a:.3g}")
        goal = f"{e['target']:.2%}" if e["relative"] else f"{e['target']:g}"
        parts.append(f"{name} {shown} {'<=' if e['met'] else '>'} {goal}")
    return ", ".join(parts)
