"""Synthetic `fields.nc` / `timeseries.nc` datasets with known answers.

They follow docs/output-format.md (names, dims, attributes) and are built from closed
forms, so the analysis can be checked against the numbers that went in:

* pressure exactly hydrostatic, P = (H_p - z) nu_bar rho_g cos(theta), up to H_p - 1 D,
  then decaying exponentially (the dilute top);
* the y-averaged (packing-fraction weighted) v_x(z) is exactly the Bagnold profile
  V_s + A [H'^{3/2} - (H' - z')^{3/2}] above z0 (before the +-0.5 D smoothing of
  `velocity_x_profile`), and a wall shear layer exp(-d / shear_length) across y;
* layering: nu += layering_amplitude cos(2 pi (z - 0.5) / layer_spacing) in the bulk;
* rolls: the in-plane mass flux (nu v_y, nu v_z) derives from the streamfunction
  psi = roll_strength sin(n_rolls pi y / W) sin(roll_layers pi (z - z0) / (H_p - z0))
  (roll_layers = 2: two pairs of cells stacked in z, the superposed rolls of Brodu et al.
  2015);
* a supported flow (gas_height > 0): packing fraction gas_packing_fraction below
  z = gas_height, the dense core (and its surface) lifted by gas_height above it;
* a dense core of finite width (core_half_width > 0): nu_bar within core_half_width of
  its centre y_c, gas_packing_fraction outside (tanh edges of width 0.5 D); y_c = W/2 +
  core_offset + core_sway sin(2 pi t / core_period), t the window's middle;
* wall friction mu_w(z) = wall_friction at every height;
* stress tensor (`stress_ab`, kinetic part 0): sigma = P(z) I + mu(I) P dev(gamma_dot) /
  |dev gamma_dot|, the local mu(I) law of Jop et al. with `local_mu` = (mu_s, mu_2, I_0),
  gamma_dot from the velocity field, I = |dev gamma_dot| D / sqrt(P / rho_g).

`write_run` / `write_sweep` put them on disk as a run / sweep directory; `basal_grains`
makes a snapshot of grains whose basal layer is ordered (a jittered triangular lattice) or
not (placed at random), for the basal order of `analysis.patterns.basal_order`.

One module over ~500 lines on purpose: one generator (`SyntheticFlow`) whose closed forms
must stay consistent with each other (the fields, the time series and the grains of one
flow). Imports only pure analysis; never study's engine or workflow.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from study.rundir import RunDir

from ._common import DEFAULT_GRAIN_DENSITY, TIME, Z0, attrs, smooth, weighted_mean


@dataclass(frozen=True, kw_only=True)
class SyntheticFlow:
    """Parameters of a synthetic steady flow (reduced units).

    Attributes:
        theta_deg (float): inclination [deg].
        L, W (float): periodic length and width [D].
        grid (float): node spacing [D]; z_top (float): top of the grid [D].
        H_p (float): hydrostatic height [D]; nu_bar (float): bulk packing fraction.
        A (float): Bagnold coefficient; V_s (float): sliding velocity [sqrt(g D)].
        wall_friction (float): mu_w, local and global.
        shear_length (float): decay length of the wall shear layer [D].
        wall_slip (float): v_x at the wall / v_x in the centre.
        layering_amplitude (float), layer_spacing (float) [D].
        n_rolls (int), roll_strength (float) [sqrt(g D) D]: in-plane streamfunction.
        roll_layers (int): cells of the streamfunction stacked in z (1: one pair across
            the depth; 2: superposed rolls).
        gas_height (float): thickness of the dilute basal layer under a supported core
            [D] (0: none); gas_packing_fraction (float): its packing fraction.
        core_half_width (float): half-width of a laterally confined dense core [D]
            (0: the dense phase fills the width); core_offset (float): its mean offset
            from y = W/2 [D]; core_sway (float) [D], core_period (float) [sqrt(D/g)]:
            amplitude and period of its lateral oscillation.
        surface_curvature (float): centre minus wall surface height [D] (> 0 convex).
        T_base, T_bulk (float): granular temperatures [g D].
        kinetic_energy (float): steady kinetic energy per grain [m g D].
        ke_oscillation (float): relative amplitude of a KE oscillation of period
            `ke_period` [sqrt(D/g)]; ke_noise (float): relative AR(1) noise.
        ke_growth (float): linear KE growth rate [m g D / sqrt(D/g)] (accelerating).
        n_windows (int), window (float) [sqrt(D/g)], t_steady (float): first window start.
        noise (float): relative Gaussian noise on each window's fields.
        local_mu (tuple): (mu_s, mu_2, I_0) of the local law in the stress tensor.
        seed (int).
    """

    theta_deg: float = 16.0
    L: float = 20.0
    W: float = 68.0
    grid: float = 0.25
    z_top: float = 14.0
    H_p: float = 6.8
    nu_bar: float = 0.59
    A: float = 0.8
    V_s: float = 8.0
    wall_friction: float = 0.31
    shear_length: float = 6.0
    wall_slip: float = 0.4
    layering_amplitude: float = 0.06
    layer_spacing: float = 0.85
    n_rolls: int = 0
    roll_strength: float = 0.0
    roll_layers: int = 1
    gas_height: float = 0.0
    gas_packing_fraction: float = 0.1
    core_half_width: float = 0.0
    core_offset: float = 0.0
    core_sway: float = 0.0
    core_period: float = 100.0
    surface_curvature: float = 0.5
    T_base: float = 0.5
    T_bulk: float = 0.05
    kinetic_energy: float = 60.0
    ke_oscillation: float = 0.0
    ke_period: float = 150.0
    ke_noise: float = 0.005
    ke_growth: float = 0.0
    n_windows: int = 4
    window: float = 500.0
    t_steady: float = 2000.0
    noise: float = 0.0
    local_mu: tuple = (0.16, 1.02, 2.06)
    seed: int = 2013

    # ---------------------------------------------------------------- presets
    @classmethod
    def unidirectional(cls, theta_deg: float = 16.0, **kw) -> "SyntheticFlow":
        """Layered, convex surface, no rolls, steady KE."""
        return cls(theta_deg=theta_deg, **kw)

    @classmethod
    def oscillating(cls, theta_deg: float = 18.0, **kw) -> "SyntheticFlow":
        """Weakly layered, large KE oscillations (Fig. 5 at 18 deg)."""
        base = dict(theta_deg=theta_deg, H_p=7.5, nu_bar=0.53, layering_amplitude=0.01,
                    surface_curvature=0.0, ke_oscillation=0.2, kinetic_energy=80.0,
                    wall_friction=0.35, A=0.6, V_s=9.5)
        base.update(kw)
        return cls(**base)

    @classmethod
    def convective(cls, theta_deg: float = 20.0, **kw) -> "SyntheticFlow":
        """Two counter-rotating rolls, no layering, concave surface."""
        base = dict(theta_deg=theta_deg, H_p=8.5, nu_bar=0.47, layering_amplitude=0.0,
                    n_rolls=2, roll_strength=0.6, surface_curvature=-0.6, kinetic_energy=100.0,
                    wall_friction=0.36, A=0.45, V_s=11.0, shear_length=15.0)
        base.update(kw)
        return cls(**base)

    @classmethod
    def superposed(cls, theta_deg: float = 30.0, **kw) -> "SyntheticFlow":
        """Two pairs of counter-rotating rolls, one above the other, in a deep flow."""
        base = dict(theta_deg=theta_deg, H_p=14.0, z_top=20.0, nu_bar=0.47, layering_amplitude=0.0,
                    n_rolls=2, roll_layers=2, roll_strength=0.6, surface_curvature=-0.6,
                    kinetic_energy=150.0, shear_length=15.0)
        base.update(kw)
        return cls(**base)

    @classmethod
    def supported(cls, theta_deg: float = 35.0, **kw) -> "SyntheticFlow":
        """A dense core (nu 0.47) on a 3 D thick granular gas (nu 0.1), a pair of rolls."""
        base = dict(theta_deg=theta_deg, H_p=8.5, z_top=16.0, nu_bar=0.47, layering_amplitude=0.0,
                    gas_height=3.0, gas_packing_fraction=0.1, n_rolls=2, roll_strength=0.3,
                    surface_curvature=0.0, kinetic_energy=300.0, shear_length=15.0)
        base.update(kw)
        return cls(**base)

    @property
    def H_prime(self) -> float:
        return self.H_p - Z0


def _coords(flow: SyntheticFlow) -> tuple[np.ndarray, np.ndarray]:
    ny = int(round(flow.W / flow.grid)) + 1
    nz = int(round(flow.z_top / flow.grid)) + 1
    return np.linspace(0.0, flow.W, ny), np.linspace(0.0, flow.z_top, nz)


def bagnold_profile(flow: SyntheticFlow, z: np.ndarray) -> np.ndarray:
    """The prescribed y-averaged v_x(z) [sqrt(g D)]: linear in the basal layer from
    0.6 V_s, Bagnold from z0 to H_p, then decreasing (ballistic top)."""
    z = np.asarray(z, dtype=float)
    Hp = flow.H_prime
    zp = z - Z0
    bag = flow.V_s + flow.A * (Hp ** 1.5 - np.clip(Hp - zp, 0.0, None) ** 1.5)
    v_top = flow.V_s + flow.A * Hp ** 1.5
    basal = flow.V_s * (0.6 + 0.4 * z / Z0)
    return np.where(z < Z0, basal, np.where(z <= flow.H_p, bag, v_top - 0.5 * (z - flow.H_p)))


def hydrostatic_pressure(flow: SyntheticFlow, z: np.ndarray, rho: float = DEFAULT_GRAIN_DENSITY) -> np.ndarray:
    """P(z): exactly (H_p - z) nu_bar rho cos(theta) below H_p - 1 D, then
    c exp(-(z - (H_p - 1))) with value and slope continuous [m g/D^2]."""
    c = flow.nu_bar * rho * math.cos(math.radians(flow.theta_deg))
    z_lin = flow.H_p - 1.0
    return np.where(z <= z_lin, c * (flow.H_p - z), c * np.exp(-(z - z_lin)))


def _one_window(flow: SyntheticFlow, rng: np.random.Generator, rho: float,
                t_mid: float = 0.0) -> dict[str, np.ndarray]:
    y, z = _coords(flow)
    Y, Z = np.meshgrid(y, z, indexing="ij")
    W = flow.W
    u = (Y - W / 2) / (W / 2)  # -1 .. 1 across the width
    h = flow.H_p + flow.surface_curvature * (2.0 / 3.0 - u ** 2)  # centre - wall ~ curvature
    h = h + flow.gas_height
    # packing fraction: basal layer, bulk (+ layering), tanh surface
    surf = 0.5 * (1.0 - np.tanh((Z - h) / 0.35))
    nu = flow.nu_bar * surf
    if flow.gas_height > 0:  # a supported core: dilute gas below, the dense core above
        core = 0.5 * (1.0 + np.tanh((Z - flow.gas_height) / 0.35))
        nu = flow.gas_packing_fraction * surf + (flow.nu_bar - flow.gas_packing_fraction) * surf * core
    else:
        nu = np.where(Z < 1.0, 0.5 * surf, nu)  # looser basal rolling layer
    if flow.core_half_width > 0:  # the dense phase confined around y_c, gas beside it
        y_c = W / 2 + flow.core_offset + flow.core_sway * math.sin(2 * np.pi * t_mid / flow.core_period)
        inside = 0.5 * (1.0 - np.tanh((np.abs(Y - y_c) - flow.core_half_width) / 0.5))
        gas = np.minimum(nu, flow.gas_packing_fraction * surf)
        nu = gas + (nu - gas) * inside
    layer_zone = (Z > Z0 + flow.gas_height) & (Z < h - 0.5)
    nu = nu + np.where(layer_zone, flow.layering_amplitude * np.cos(2 * np.pi * (Z - 0.5) / flow.layer_spacing), 0.0)
    nu = np.clip(nu, 0.0, 0.74)
    nu = np.where(nu < 1e-4, 0.0, nu)
    filled = nu > 0

    # velocity: Bagnold in z times a wall shear layer in y, normalised so that the
    # nu-weighted y mean at each z is exactly the Bagnold profile
    d = np.minimum(Y, W - Y)
    g = 1.0 - (1.0 - flow.wall_slip) * np.exp(-d / flow.shear_length)
    gbar = (nu * g).sum(axis=0) / np.where(nu.sum(axis=0) > 0, nu.sum(axis=0), 1.0)
    vx = bagnold_profile(flow, z)[None, :] * g / np.where(gbar > 0, gbar, 1.0)[None, :]

    # rolls: mass-flux streamfunction psi(y, z); q_y = dpsi/dz, q_z = -dpsi/dy
    zb, zt = Z0, flow.H_p
    in_roll = (Z > zb) & (Z < zt)
    kz = flow.roll_layers * np.pi / (zt - zb)
    ky = flow.n_rolls * np.pi / W
    sy, cy = np.sin(ky * Y), np.cos(ky * Y)
    sz, cz = np.sin(kz * (Z - zb)), np.cos(kz * (Z - zb))
    qy = np.where(in_roll, flow.roll_strength * sy * kz * cz, 0.0)
    qz = np.where(in_roll, -flow.roll_strength * ky * cy * sz, 0.0)
    safe = np.where(filled, nu, 1.0)
    vy = np.where(filled, qy / safe, np.nan)
    vz = np.where(filled, qz / safe, np.nan)
    vx = np.where(filled, vx, np.nan)

    # temperature: hot basal layer, hottest in the centre
    T = flow.T_bulk + (flow.T_base - flow.T_bulk) * np.exp(-np.clip(Z - 0.5, 0, None) / 0.7)
    T = T * (1.0 + 0.2 * np.cos(np.pi * u))
    T = np.where(filled, T, np.nan)

    if flow.noise > 0:
        nu = nu * (1 + flow.noise * rng.standard_normal(nu.shape))
        vx = vx * (1 + flow.noise * rng.standard_normal(vx.shape))
        T = T * (1 + flow.noise * rng.standard_normal(T.shape))

    P = hydrostatic_pressure(flow, z, rho)
    if flow.noise > 0:
        P = P * (1 + flow.noise * rng.standard_normal(P.shape))
    f_n = 0.5 * P  # Janssen-like wall normal stress
    phi = 0.05      # the wall drag points slightly downward (grains drag the wall down)
    f_t = flow.wall_friction * f_n
    f_tx, f_tz = f_t * math.cos(phi), -f_t * math.sin(phi)
    F_n = 2 * flow.L * np.trapezoid(f_n, z)
    F_tx = 2 * flow.L * np.trapezoid(f_tx, z)
    F_tz = 2 * flow.L * np.trapezoid(f_tz, z)
    base_ns = P[0] * (1.0 + 0.1 * np.cos(np.pi * (y - W / 2) / (W / 2)))
    if flow.noise > 0:
        base_ns = base_ns * (1 + 5 * flow.noise * rng.standard_normal(base_ns.shape))
    holdup = np.trapezoid(nu.mean(axis=0), z)
    weight = rho * flow.L * W * holdup
    return dict(nu=nu, vx=vx, vy=vy, vz=vz, T=T, P=P, f_n=f_n, f_tx=f_tx, f_tz=f_tz,
                F_n=F_n, F_tx=F_tx, F_tz=F_tz, base_ns=base_ns, weight=weight, holdup=holdup,
                mu_w=math.hypot(F_tx, F_tz) / F_n)


def _global_attrs(flow: SyntheticFlow, outcome: str | None = None) -> dict:
    a = {
        "Conventions": "CF-1.8",
        "title": f"synthetic chute flow, theta = {flow.theta_deg:g} deg",
        "source": "chute-study analysis.synthetic (no LAMMPS)",
        "history": "built by analysis.synthetic",
        "references": "doi:10.1103/PhysRevE.87.022202",
        "seed": flow.seed,
        "scene": scene_toml(flow),
        "theta_deg": float(flow.theta_deg),
        "L": flow.L,
        "W": flow.W,
        "mass_holdup": 4.0,
        "grain_density": DEFAULT_GRAIN_DENSITY,
        "n_grains": int(round(4.0 * flow.L * flow.W / (math.pi / 6))),
        "side_walls": 1,
        "base": "flat",
        "dt": 1.0e-4,
    }
    if outcome is not None:
        a["outcome"] = outcome
    return a


def scene_toml(flow: SyntheticFlow) -> str:
    """A resolved scene in the study/scene.py layout, for this synthetic flow."""
    return f"""[material.grain_grain]
e_n = 0.972
e_t = 0.25
mu = 0.33
k_n = 200000.0

[material.grain_wall]
e_n = 0.8
e_t = 0.35
mu = 0.596
k_n = 200000.0

[grains]
polydispersity = 0.1
distribution = "uniform"

[channel]
L = {flow.L}
W = {flow.W}
mass_holdup = 4.0
theta_deg = {float(flow.theta_deg)}
base = "flat"
side_walls = true

[initial]
drop_height = 2.0

[numerics]
dt = 0.0001
seed = {flow.seed}

[sampling]
window = {flow.window}
grid = {flow.grid}
z_max = {flow.z_top}
"""


def make_fields(flow: SyntheticFlow) -> xr.Dataset:
    """A fields.nc-schema Dataset (dims window, z, y: the file's CF order) for `flow`."""
    rng = np.random.default_rng(flow.seed)
    rho = DEFAULT_GRAIN_DENSITY
    y, z = _coords(flow)
    start = flow.t_steady + flow.window * np.arange(flow.n_windows)
    wins = [_one_window(flow, rng, rho, t_mid=t0 + flow.window / 2) for t0 in start]

    def stack(key):
        return np.stack([w[key] for w in wins])

    wyz, wz, wy, w_ = ("window", "y", "z"), ("window", "z"), ("window", "y"), ("window",)
    coords = {
        "window": ("window", np.arange(flow.n_windows), attrs("averaging window index", "1", cartesian_axis="T")),
        "window_start": ("window", start, attrs("start of the averaging window", "sqrt(D/g)")),
        "window_end": ("window", start + flow.window, attrs("end of the averaging window", "sqrt(D/g)")),
        "y": ("y", y, attrs("transverse position", "D", axis="Y")),
        "z": ("z", z, attrs("height above the base", "D", axis="Z", positive="up")),
    }
    ke = flow.kinetic_energy + flow.ke_growth * (start + flow.window / 2)
    data = {
        "packing_fraction": (wyz, stack("nu"), attrs("packing fraction", "1")),
        "velocity_x": (wyz, stack("vx"), attrs("mean velocity along x", "sqrt(g D)")),
        "velocity_y": (wyz, stack("vy"), attrs("mean velocity along y", "sqrt(g D)")),
        "velocity_z": (wyz, stack("vz"), attrs("mean velocity along z", "sqrt(g D)")),
        "granular_temperature": (wyz, stack("T"), attrs("granular temperature", "g D")),
        "pressure": (wz, stack("P"), attrs("pressure from the vertical force balance", "m g/D^2")),
        "wall_normal_stress": (wz, stack("f_n"), attrs("normal stress on a side wall", "m g/D^2")),
        "wall_shear_stress_x": (wz, stack("f_tx"), attrs("x tangential stress on the side walls", "m g/D^2")),
        "wall_shear_stress_z": (wz, stack("f_tz"), attrs("z tangential stress on the side walls", "m g/D^2")),
        "wall_shear_stress": (wz, np.hypot(stack("f_tx"), stack("f_tz")), attrs("tangential stress magnitude on the side walls", "m g/D^2")),
        "base_normal_stress": (wy, stack("base_ns"), attrs("normal stress on the base", "m g/D^2")),
        "base_shear_stress_x": (wy, 0.3 * stack("base_ns"), attrs("x tangential stress on the base", "m g/D^2")),
        "base_shear_stress_y": (wy, 0.0 * stack("base_ns"), attrs("y tangential stress on the base", "m g/D^2")),
        "wall_friction": (w_, stack("mu_w"), attrs("global wall friction |F_t|/|F_n|", "1")),
        "base_normal_force": (w_, np.array([flow.L * np.trapezoid(w["base_ns"], y) for w in wins]), attrs("normal force on the base", "m g")),
        "base_shear_force_x": (w_, np.array([0.3 * flow.L * np.trapezoid(w["base_ns"], y) for w in wins]), attrs("x force on the base", "m g")),
        "wall_normal_force": (w_, stack("F_n"), attrs("normal force on both side walls", "m g")),
        "wall_shear_force_x": (w_, stack("F_tx"), attrs("x shear force on both side walls", "m g")),
        "wall_shear_force_z": (w_, stack("F_tz"), attrs("z shear force on both side walls", "m g")),
        "weight": (w_, stack("weight"), attrs("weight of the flowing grains", "m g")),
        "kinetic_energy": (w_, ke, attrs("kinetic energy per grain", "m g D")),
        "n_samples": (w_, np.full(flow.n_windows, 500), attrs("samples in the window", "1")),
    }
    ds = xr.Dataset(data, coords=coords, attrs=_global_attrs(flow, outcome="steady"))
    nu = ds["packing_fraction"]
    ds["packing_fraction_profile"] = smooth(nu.mean("y"), "z", 0.5).assign_attrs(
        attrs("packing fraction averaged over y, smoothed +-0.5 D", "1"))
    ds["velocity_x_profile"] = smooth(weighted_mean(ds["velocity_x"], nu, "y"), "z", 0.5).assign_attrs(
        attrs("mass-weighted v_x averaged over y, smoothed +-0.5 D", "sqrt(g D)"))
    ds["granular_temperature_profile"] = smooth(weighted_mean(ds["granular_temperature"], nu, "y"), "z", 0.5).assign_attrs(
        attrs("granular temperature averaged over y, smoothed +-0.5 D", "g D"))
    _add_stress(ds, flow, rho)
    return ds.transpose(..., "window", "z", "y")


def _add_stress(ds: xr.Dataset, flow: SyntheticFlow, rho: float) -> None:
    """stress_ab and kinetic_stress_ab (zero) of the local mu(I) law (module docstring)."""
    from . import rheology

    comps = rheology.COMPONENTS
    nw, ny, nz = ds.sizes["window"], ds.sizes["y"], ds.sizes["z"]
    sig = np.zeros((nw, 3, 3, ny, nz))
    for w in range(nw):
        dev = rheology.deviator(rheology.strain_rate_tensor(ds.isel(window=w)))
        norm = rheology.tensor_norm(dev).transpose("y", "z").values
        P = np.broadcast_to(ds["pressure"].isel(window=w).values[None, :], (ny, nz))
        with np.errstate(invalid="ignore", divide="ignore"):
            inertial = norm / np.sqrt(np.where(P > 0, P, np.nan) / rho)
            mu = np.nan_to_num(rheology.mu_of_I(inertial, *flow.local_mu))
            scale = np.where(norm > 0, mu * P / np.where(norm > 0, norm, 1.0), 0.0)
        for a, ca in enumerate(comps):
            for b, cb in enumerate(comps):
                sig[w, a, b] = scale * dev.sel(i=ca, j=cb).transpose("y", "z").values
            sig[w, a, a] += P
    for a, ca in enumerate(comps):
        for b, cb in enumerate(comps):
            ds[f"stress_{ca}{cb}"] = (("window", "y", "z"), sig[:, a, b],
                                      attrs(f"coarse-grained stress {ca}{cb}, compressive positive", "m g/D^2"))
    for ab in ("xx", "yy", "zz", "xy", "xz", "yz"):
        ds[f"kinetic_stress_{ab}"] = (("window", "y", "z"), np.zeros((nw, ny, nz)),
                                      attrs(f"kinetic stress {ab}", "m g/D^2"))


def make_timeseries(flow: SyntheticFlow, dt_sample: float = 1.0) -> xr.Dataset:
    """A timeseries.nc-schema Dataset: KE rises to `kinetic_energy` (time scale 300),
    plus oscillation, AR(1) noise (correlation time 5 samples) and linear growth."""
    rng = np.random.default_rng(flow.seed + 1)
    t_end = flow.t_steady + flow.n_windows * flow.window
    t = np.arange(0.0, t_end + dt_sample / 2, dt_sample)
    phi = math.exp(-1.0 / 5.0)
    e = rng.standard_normal(t.size)
    ar = np.empty_like(e)
    ar[0] = e[0]
    for k in range(1, t.size):
        ar[k] = phi * ar[k - 1] + math.sqrt(1 - phi ** 2) * e[k]
    ke = flow.kinetic_energy * (1 - np.exp(-t / 300.0)) * (
        1 + flow.ke_oscillation * np.sin(2 * np.pi * t / flow.ke_period) + flow.ke_noise * ar)
    ke = ke + flow.ke_growth * t + 1e-7  # a settled pile still jiggles a little
    v = np.sqrt(2 * ke)
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    data = {
        "kinetic_energy": (TIME, ke, attrs("translational kinetic energy per grain", "m g D")),
        "rotational_energy": (TIME, 0.1 * ke, attrs("rotational kinetic energy per grain", "m g D")),
        "velocity_x": (TIME, v, attrs("mean grain velocity along x", "sqrt(g D)")),
        "velocity_y": (TIME, 0.0 * v, attrs("mean grain velocity along y", "sqrt(g D)")),
        "velocity_z": (TIME, 0.0 * v, attrs("mean grain velocity along z", "sqrt(g D)")),
        "distance": (TIME, dist, attrs("mean distance travelled along x", "D")),
        "max_overlap": (TIME, np.full(t.size, 2e-3), attrs("largest overlap", "D")),
        "n_base_contacts": (TIME, np.full(t.size, 900), attrs("grains touching the base", "1")),
        "n_wall_contacts": (TIME, np.full(t.size, 100), attrs("grains touching a side wall", "1")),
        # the per-sample wall forces are not modelled: NaN, as in the rows of runs made before
        # the columns existed, so the analysis floors mu_w's error by the KE's g as there
        **{name: (TIME, np.full(t.size, np.nan), attrs(f"{name.replace('_', ' ')} on both side walls", "m g"))
           for name in ("wall_normal_force", "wall_shear_force_x", "wall_shear_force_z")},
    }
    coords = {TIME: (TIME, t, attrs("time", "sqrt(D/g)", cartesian_axis="T")),
              "step": (TIME, np.round(t / 1e-4).astype(np.int64), attrs("time step", "1"))}
    return xr.Dataset(data, coords=coords, attrs=_global_attrs(flow))


def write_run(run_dir: str | Path, flow: SyntheticFlow, cost_core_hours: float | None = None) -> Path:
    """Write scene.toml, fields.nc, timeseries.nc (and run_info.json if a cost is given)."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    run = RunDir(run_dir)
    run.scene.write_text(scene_toml(flow))
    make_fields(flow).to_netcdf(run.fields)
    make_timeseries(flow).to_netcdf(run.timeseries)
    if cost_core_hours is not None:
        import json
        run.run_info.write_text(json.dumps(
            {"core_hours": cost_core_hours, "n_procs": 1, "wall_seconds": cost_core_hours * 3600,
             # a shared host: the ranks received 80 % of the wall time
             "cpu_seconds": 0.8 * cost_core_hours * 3600}))
    return run_dir


def write_sweep(sweep_dir: str | Path, thetas=(16.0, 18.0, 20.0), **kw) -> Path:
    """A three-regime synthetic sweep: theta < 18 unidirectional, 18 <= theta < 19
    oscillating, theta >= 19 convective; one `theta_deg=<value>` directory each."""
    sweep_dir = Path(sweep_dir)
    kw.setdefault("noise", 0.003)  # so that the window-to-window errors are not zero
    for k, th in enumerate(thetas):
        if th < 18:
            flow = SyntheticFlow.unidirectional(th, seed=2013 + k, **kw)
        elif th < 19:
            flow = SyntheticFlow.oscillating(th, seed=2013 + k, **kw)
        else:
            flow = SyntheticFlow.convective(th, seed=2013 + k, **kw)
        write_run(sweep_dir / f"theta_deg={th:g}", flow, cost_core_hours=1.5)
    return sweep_dir


def replace(flow: SyntheticFlow, **kw) -> SyntheticFlow:
    """dataclasses.replace, re-exported for convenience."""
    return dataclasses.replace(flow, **kw)


def basal_grains(L: float = 20.0, W: float = 68.0, *, ordered: bool = True, jitter: float = 0.05,
                 area_fraction: float = 0.5, layers_above: int = 2, seed: int = 2013):
    """A snapshot (`analysis.structure.Grains`, unit diameters, at rest) whose basal layer
    has a known order: on a triangular lattice of spacing 1 D (rows along x, L a whole
    number of spacings), each grain moved by up to +- `jitter` in x and y (`ordered`), or
    placed one by one at random without overlap up to `area_fraction` of the base (random
    sequential adsorption, which jams at 0.547). `layers_above` loose layers at z = 1.5,
    2.5, ... at half the lattice's density do not touch the base.
    """
    from .structure import Grains

    rng = np.random.default_rng(seed)
    if ordered:
        dy = math.sqrt(3.0) / 2.0
        rows = int((W - 1.0) // dy) + 1
        xy = np.array([[i + 0.5 * (j % 2), 0.5 + j * dy] for j in range(rows) for i in range(int(round(L)))])
        xy = xy + rng.uniform(-jitter, jitter, xy.shape)
        xy[:, 0] %= L
        xy[:, 1] = np.clip(xy[:, 1], 0.5, W - 0.5)
    else:
        target = int(area_fraction * L * W / (math.pi / 4.0))
        pts = np.empty((target, 2))
        n, tries = 0, 0
        while n < target and tries < 200 * target:
            tries += 1
            p = np.array([rng.uniform(0.0, L), rng.uniform(0.5, W - 0.5)])
            d = pts[:n] - p
            d[:, 0] -= L * np.round(d[:, 0] / L)
            if n == 0 or np.min(np.einsum("ij,ij->i", d, d)) >= 1.0:
                pts[n] = p
                n += 1
        xy = pts[:n]
    base = np.column_stack([xy, np.full(len(xy), 0.5)])
    n_up = len(xy) // 2
    above = [np.column_stack([rng.uniform(0.0, L, n_up), rng.uniform(0.5, W - 0.5, n_up), np.full(n_up, 1.5 + k)])
             for k in range(layers_above)]
    x = np.concatenate([base] + above)
    n_all = len(x)
    return Grains(x=x, v=np.zeros((n_all, 3)), omega=np.zeros((n_all, 3)), radius=np.full(n_all, 0.5), L=L, W=W)
