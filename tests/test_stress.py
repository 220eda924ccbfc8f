"""The coarse-grained stress tensor on small LAMMPS scenes (a few hundred grains).

Scenes: L = 6, W = 8, holdup 3 (272 grains), pair_model "granular" (the contact source
reads pair granular's single(), study/contacts.py), sampled every 100 steps:
  - a pile at 10 deg, arrested after ~5 sqrt(D/g), windows of 5 sqrt(D/g);
  - a flow at 24 deg, windows of 10 sqrt(D/g) (KE ~1 m g D per grain, fluctuating by
    ~20 % between windows: not a paper-scale steady state).
Every check states its tolerance and where it comes from; the measured numbers are in the
issue-11 report.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from study import Simulation, load_scene
from study.build import gravity_vector

pytestmark = pytest.mark.lammps

SMALL = ["channel.L=6", "channel.W=8", "channel.mass_holdup=3", 'numerics.pair_model="granular"',
         "sampling.every=100"]
#: Half-width of the z running mean [D] before comparing the point-particle stress with
#: the cap-volume pressure (the two differ at the scale of one layer of grains).
SMOOTH = 0.5


def _run(theta, duration, window, contacts_check=False):
    s = load_scene(None, SMALL + [f"channel.theta_deg={theta}", f"sampling.window={window}"])
    with Simulation(s, None, progress=False) as sim:
        sim.run(duration)
        err = _force_sum_error(sim) if contacts_check else None
        return sim.samplers[1].to_dataset(), err


def _force_sum_error(sim):
    """max |f_LAMMPS - (sum of contact forces + wall forces + gravity)| / max |contact force|."""
    lmp = sim.lmp
    snap = sim.snapshot(pair_contacts=True)
    nlocal = int(lmp.extract_setting("nlocal"))
    ids = np.asarray(lmp.numpy.extract_atom("id")[:nlocal]).astype(np.int64)
    f = np.array(lmp.numpy.extract_atom("f")[:nlocal])
    m = np.asarray(lmp.numpy.extract_atom("rmass")[:nlocal])
    order = np.argsort(ids)
    pc = snap.pair_contact
    i = order[np.searchsorted(ids[order], pc.ids[:, 0])]
    j = order[np.searchsorted(ids[order], pc.ids[:, 1])]
    total = m[:, None] * np.array(gravity_vector(sim.scene.channel.theta_deg))
    np.add.at(total, i, pc.force)
    np.add.at(total, j, -pc.force)
    from study.build import wall_contact_source

    for fix, col in wall_contact_source(sim.scene).values():
        w = sim._fix_array(fix, col, nlocal)
        total += w[:, 1:4] * (w[:, :1] > 0.5)
    return float(np.abs(total - f).max() / np.abs(pc.force).max()), len(pc)


@pytest.fixture(scope="module")
def pile():
    ds, _ = _run(10.0, 30.0, 5.0)  # settled by the last window (25-30)
    return ds.isel(window=-1)


@pytest.fixture(scope="module")
def flow():
    return _run(24.0, 30.0, 10.0, contacts_check=True)


def yavg(ds, name):
    wy = np.full(ds.sizes["y"], float(ds.y[1] - ds.y[0]))
    wy[0] = wy[-1] = wy[0] / 2
    return np.tensordot(wy, ds[name].transpose(..., "y", "z").values, axes=([0], [-2])) / ds.attrs["W"]


def zsmooth(ds, prof):
    z = ds.z.values
    S = (np.abs(z[:, None] - z[None, :]) <= SMOOTH + 1e-9).astype(float)
    return (prof @ S.T) / S.sum(axis=1)


def contact_part(ds, ab):
    a, b = sorted(ab)
    return ds[f"stress_{ab}"] - ds[f"kinetic_stress_{a}{b}"]


def boundary_errors(ds):
    """Contact stress at the boundary nodes minus the measured wall stresses, relative."""
    base_n = contact_part(ds, "zz").isel(z=0) - ds.base_normal_stress
    base_t = contact_part(ds, "xz").isel(z=0) + ds.base_shear_stress_x
    walls = 0.5 * (contact_part(ds, "yy").isel(y=0) + contact_part(ds, "yy").isel(y=-1))
    wall_n = walls - ds.wall_normal_stress
    return (float(np.abs(base_n).max() / np.abs(ds.base_normal_stress).max()),
            float(np.abs(base_t).max() / np.abs(ds.base_shear_stress_x).max()),
            float(np.abs(wall_n).max() / np.abs(ds.wall_normal_stress).max()))


# -- the contact source ------------------------------------------------------------------

def test_contact_forces_add_up_to_lammps_per_atom_forces(flow):
    _, (err, n_pairs) = flow
    assert n_pairs > 50
    # rounding only: the half-step velocities make single() repeat the step's own forces
    # (without them the error is ~2e-2, the dashpots at v(t) instead of v(t - dt/2))
    assert err < 1e-10


# -- static pile ---------------------------------------------------------------------------

def test_static_pile_sigma_zz_is_hydrostatic(pile):
    assert float(pile.kinetic_energy) < 1e-3          # arrested (README's threshold)
    szz, P = yavg(pile, "stress_zz"), pile.pressure.values
    p0 = P[0]
    # Smoothed +-0.5 D: 2 % of P(0). The stress counts grains as points at their centres,
    # the pressure cuts them by cap volume; after smoothing over a diameter what is left
    # is the layering of the basal layers (measured 1.0 %).
    assert np.abs(zsmooth(pile, szz) - zsmooth(pile, P)).max() < 0.02 * p0
    # Node by node the layer-scale difference remains: 4 % of P(0) (measured 2.2 %).
    assert np.abs(szz - P).max() < 0.04 * p0


def test_static_pile_kinetic_stress_vanishes(pile):
    kin = max(float(np.abs(pile[k]).max()) for k in pile.data_vars if k.startswith("kinetic_stress"))
    # KE < 1e-3 m g D per grain (arrested) allows rho_g nu <v'^2> ~ 2e-3 m g/D^2 on
    # average, 4e-4 P(0); 1e-3 P(0) leaves room for the largest node (measured 1.6e-4)
    assert kin < 1e-3 * float(pile.pressure[0])


def test_static_pile_boundary_stress_is_the_measured_wall_stress(pile):
    # the grain/wall branches are the only ones in the boundary cells: identical sums
    for err in boundary_errors(pile):
        assert err < 1e-12


def test_static_pile_antisymmetric_part_is_small_in_the_bulk(pile):
    _assert_small_antisymmetric_part(pile, tol=0.03)


def _assert_small_antisymmetric_part(ds, tol):
    """Bulk (z0 = 1.5 D to 1 D below the top of the pile): y-averaged, smoothed
    |sigma_xz - sigma_zx| and |sigma_yz - sigma_zy| below tol * P(0). At the base the
    friction torque makes it as large as sigma_xz itself (couple stress of the basal
    layer): that is expected and not tested."""
    z = ds.z.values
    P = ds.pressure.values
    top = z[P > 0.05 * P[0]].max()
    bulk = (z >= 1.5) & (z <= top - 1.0)
    for a, b in (("xz", "zx"), ("yz", "zy"), ("xy", "yx")):
        anti = zsmooth(ds, yavg(ds, f"stress_{a}") - yavg(ds, f"stress_{b}"))
        assert np.abs(anti[bulk]).max() < tol * P[0], (a, np.abs(anti[bulk]).max() / P[0])


# -- flowing ------------------------------------------------------------------------------

def test_flow_sigma_zz_matches_the_force_balance_pressure(flow):
    ds, _ = flow
    for w in range(1, ds.sizes["window"]):
        f = ds.isel(window=w)
        szz, P = yavg(f, "stress_zz"), f.pressure.values
        # 4 % of P(0): the pile's 2 % (point vs cap grains) plus the unsteadiness of this
        # small flow: P(0) and the base normal stress differ by up to 2 % per window (the
        # slab's vertical acceleration; the force-balance test's tolerance)
        assert np.abs(zsmooth(f, szz) - zsmooth(f, P)).max() < 0.04 * P[0], w


def test_flow_boundary_stress_is_the_measured_wall_stress(flow):
    ds, _ = flow
    for w in range(ds.sizes["window"]):
        for err in boundary_errors(ds.isel(window=w)):
            assert err < 1e-12


def test_flow_shear_stress_balances_gravity_minus_the_side_walls(flow):
    """x balance of the slab above z: -<sigma_xz>_y L W = M(z) sin(theta) - F_wx(z), with
    M(z) cos(theta) = P L W - F_wz(z) (the pressure's own definition) and F_w.(z) the
    force of the grains on the walls above z: -sigma_xz / sigma_zz is tan(theta) minus
    the side-wall term. Needs a steady flow: only on the mean of the windows after the
    first (~20 % KE fluctuations between windows)."""
    ds, _ = flow
    f = ds.isel(window=slice(1, None)).mean("window")
    f.attrs = ds.attrs
    z = f.z.values
    dz = float(z[1] - z[0])
    L, W = ds.attrs["L"], ds.attrs["W"]
    tan = math.tan(math.radians(ds.attrs["theta_deg"]))
    # both walls, per unit length L: 2 L sum over nodes above z of stress dz
    above = lambda s: 2 * L * dz * (np.cumsum(s[::-1])[::-1] - s)   # noqa: E731
    fwx, fwz = above(f.wall_shear_stress_x.values), above(f.wall_shear_stress_z.values)
    expected = (tan * (f.pressure.values * L * W - fwz) - fwx) / (L * W)
    got = -zsmooth(f, yavg(f, "stress_xz"))
    expected = zsmooth(f, expected)
    P = f.pressure.values
    bulk = (z >= 1.5) & (P > 0.2 * P[0])
    # 15 % of the basal value: this flow is not steady in x (per window the base shear
    # stress differs from gravity minus wall friction by up to 12 %, 4.5 % on the mean
    # of the two windows), plus the nearest-node binning of the wall stresses (+-dz/2
    # in "above z"). Measured 9.2 %.
    assert np.abs(got[bulk] - expected[bulk]).max() < 0.15 * expected[0]
    ratio = got[bulk] / zsmooth(f, yavg(f, "stress_zz"))[bulk]
    assert np.all(ratio < tan)   # the side walls take a share: below tan(theta)


def test_flow_antisymmetric_part_is_small_in_the_bulk(flow):
    ds, _ = flow
    _assert_small_antisymmetric_part(ds.isel(window=slice(1, None)).mean("window")
                                     .assign_attrs(ds.attrs), tol=0.03)
