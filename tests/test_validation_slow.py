"""Opt-in validation on the paper's reference scene (10,287 grains): `pytest -m slow`.

Minutes of CPU, not part of `make test`. Conservation checks at full scale: the dropped
assembly lands and flows; along z the base and the walls carry the weight.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from study import Simulation, load_scene

from conftest import REFERENCE

pytestmark = [pytest.mark.slow, pytest.mark.lammps]


def test_reference_scene_landing_and_normal_balance():
    theta = 21.0
    s = load_scene(REFERENCE, [f"channel.theta_deg={theta}", "sampling.window=5.0",
                               "sampling.every=500"])
    with Simulation(s, None, progress=False) as sim:
        sim.run(20.0)
        f = sim.samplers[1].to_dataset()
        ts = sim.samplers[0].to_dataset()
    c = math.cos(math.radians(theta))
    ratio = ((f.base_normal_force - f.wall_shear_force_z) / (f.weight * c)).values
    # From t = 10 on, the weight is carried within 2 % (issue 3 tolerance). Before that
    # the landed assembly still dilates (its centre of mass accelerates along z: the
    # balance then includes M dv_z/dt): measured 0.976 in 0-5 and 1.026 in 5-10, then
    # 1.004 and 1.008 (2026-12-14).
    assert np.all(np.abs(ratio[2:] - 1) < 0.02), ratio
    # the flow accelerates from rest: kinetic energy grows (Fig. 5's early part)
    assert ts.kinetic_energy.values[-1] > ts.kinetic_energy.values[ts.sizes["t"] // 2]
    # packing fraction integral = holdup (the kernel conserves volume)
    nu = f.packing_fraction.isel(window=-1)
    holdup = float(nu.integrate("z").mean("y"))
    assert holdup == pytest.approx(4.0, rel=0.03)  # wall-edge nodes see half grains
