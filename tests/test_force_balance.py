"""Conservation checks of the wall-force measurement in a real (small) chute flow.

Newton on the whole flowing mass, time-averaged over windows:
  along z: base normal force + upward friction of the side walls = weight cos(theta)
           (the flow neither lifts off nor sinks on average);
  along x: base shear + side-wall shear = weight sin(theta) once the flow is steady.
Both use only the wall fixes' per-contact forces, so they test the contact binning,
the sign conventions and the MPI-free reduction end to end.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from study import Simulation, load_scene

pytestmark = pytest.mark.lammps

THETA = 18.0  # W = 16 D: a slow steady flow (17 deg decays towards arrest in some realisations)


@pytest.fixture(scope="module")
def flow():
    s = load_scene(None, [f"channel.theta_deg={THETA}", "sampling.window=10.0", "sampling.every=100"])
    with Simulation(s, None, progress=False) as sim:
        sim.run(70.0)
        ts, fs = sim.samplers
        return ts.to_dataset(), fs.to_dataset()


def test_normal_force_balance_every_window(flow):
    _, f = flow
    c = math.cos(math.radians(THETA))
    ratio = (f.base_normal_force - f.wall_shear_force_z) / (f.weight * c)
    # windows after the landing transient; the tolerance: 2 %
    assert np.all(np.abs(ratio.values[1:] - 1) < 0.02), ratio.values


def test_flow_is_steady_and_flowing(flow):
    _, f = flow
    ke = f.kinetic_energy.values[1:]
    assert ke.min() > 0.05  # flowing, not arrested (arrest threshold 1e-3 m g D)
    half = len(ke) // 2
    # no drift: the two halves agree within their window-to-window scatter
    err = ke.std(ddof=1) * math.sqrt(1 / half + 1 / (len(ke) - half))
    assert abs(ke[:half].mean() - ke[half:].mean()) < 3 * err


def test_shear_force_balance_in_steady_flow(flow):
    _, f = flow
    s = math.sin(math.radians(THETA))
    ratio = ((f.base_shear_force_x + f.wall_shear_force_x) / (f.weight * s)).values[1:]
    assert abs(ratio.mean() - 1) < 0.03, ratio  # the tolerance: 3 %


def test_the_summary_reports_the_same_balances_over_the_steady_windows(flow):
    """analysis.profiles.force_balance (the summary's force_balance_x, _z and the
    campaign column) on the steady mean of the windows after the landing: 1 within the
    tolerances above, and equal to the window ratios' mean to within their spread
    (the mean of ratios vs the ratio of means: the weight is one number per window)."""
    from analysis import profiles
    from analysis._common import steady_mean

    _, f = flow
    got = profiles.force_balance(steady_mean(f, list(range(1, f.sizes["window"]))))
    assert abs(got["force_balance_x"] - 1) < 0.03 and abs(got["force_balance_z"] - 1) < 0.02
    s = math.sin(math.radians(THETA))
    direct = ((f.base_shear_force_x + f.wall_shear_force_x) / (f.weight * s)).values[1:]
    assert got["force_balance_x"] == pytest.approx(direct.mean(), abs=max(3 * direct.std(), 1e-3))


@pytest.mark.parametrize("base", ["bumpy", "rough"])
def test_a_glued_base_carries_the_weight_of_a_pile_at_rest(base):
    """On a bumpy or rough base the flow rests on glued grains, whose forces no wall fix
    sees: the samplers take them from `fix store/force` (Snapshot.glued_contact). A pile
    at rest at 10 deg (below any flow) must then weigh on the base: (base normal + side
    walls' upward friction) / weight cos(theta) = 1 within 2 %, and base + wall shear /
    weight sin(theta) = 1 within 3 % (static: nothing accelerates); without the glued
    grains' forces the base would read a small fraction of it."""
    th = 10.0
    s = load_scene(None, [f"channel.base=\"{base}\"", f"channel.theta_deg={th}", "channel.W=8",
                          "sampling.window=5.0", "sampling.every=100"])
    with Simulation(s, None, progress=False) as sim:
        sim.run(30.0)
        ts, fs = sim.samplers
        f = fs.to_dataset().isel(window=-1)
    assert float(ts.to_dataset().kinetic_energy.values[-1]) < 1e-3  # at rest
    c, sn = math.cos(math.radians(th)), math.sin(math.radians(th))
    z = float((f.base_normal_force - f.wall_shear_force_z) / (f.weight * c))
    x = float((f.base_shear_force_x + f.wall_shear_force_x) / (f.weight * sn))
    assert abs(z - 1) < 0.02 and abs(x - 1) < 0.03, (z, x)
    # the base pressure profile integrates to the base normal force over the width
    pb = f.base_normal_stress.values
    y = f.y.values
    assert float(np.trapezoid(pb, y)) * s.channel.L == pytest.approx(float(f.base_normal_force), rel=0.05)


def test_with_periodic_y_the_base_alone_carries_the_pile():
    """Periodic y (no side walls): a pile at rest at 5 deg weighs on the base alone, base
    normal force / weight cos(theta) = 1 within 2 % and base shear / weight sin(theta) = 1
    within 3 % (static); the summary's force balance reads the same with the walls' NaN
    forces counted as 0 (before, it was not measured without walls)."""
    from analysis import profiles

    th = 5.0
    s = load_scene(None, ["channel.side_walls=false", f"channel.theta_deg={th}",
                          "sampling.window=5.0", "sampling.every=100"])
    with Simulation(s, None, progress=False) as sim:
        sim.run(30.0)
        ts, fs = sim.samplers
        f = fs.to_dataset()
    assert float(ts.to_dataset().kinetic_energy.values[-1]) < 1e-3  # at rest
    last = f.isel(window=-1)
    assert np.isnan(float(last.wall_shear_force_x))  # no walls: nothing measured there
    c, sn = math.cos(math.radians(th)), math.sin(math.radians(th))
    z = float(last.base_normal_force / (last.weight * c))
    x = float(last.base_shear_force_x / (last.weight * sn))
    assert abs(z - 1) < 0.02 and abs(x - 1) < 0.03, (z, x)
    got = profiles.force_balance(f.isel(window=slice(-1, None)))
    assert got["force_balance_x"] == pytest.approx(x, rel=1e-9)
    assert got["force_balance_z"] == pytest.approx(z, rel=1e-9)
