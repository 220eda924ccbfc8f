"""One grain on the flat frictional incline: free fall, rolling, sliding, weight on the base.

Analytic references: free fall z = z0 - g cos(theta) t^2/2; a solid sphere rolls
without slipping with a = (5/7) g sin(theta) while tan(theta) < (7/2) mu_gw, else it
slides with a = g (sin(theta) - mu_gw cos(theta)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from study import Simulation, load_scene

from conftest import REFERENCE, single_grain_overrides

pytestmark = pytest.mark.lammps
MU_GW = 0.596


def one_grain(theta, z0=0.5):
    scene = load_scene(REFERENCE).replace(**single_grain_overrides(theta, drop_height=z0))
    sim = Simulation(scene, samplers=[], progress=False)
    assert sim.n_flowing == 1
    return sim


def test_free_fall():
    theta = 20.0
    with one_grain(theta, z0=5.0) as sim:
        t = 1.0
        sim.run(t)
        st = sim.state()
        z = st["x"][0, 2]
        c = math.cos(math.radians(theta))
        # velocity Verlet is exact for constant force: only rounding remains
        assert z == pytest.approx(5.0 - c * sim.time**2 / 2, abs=1e-9)
        assert st["v"][0, 0] == pytest.approx(math.sin(math.radians(theta)) * sim.time, rel=1e-9)


def _acceleration(sim, t_settle=0.2, t_end=1.2):
    sim.run(t_settle)
    ts, vs = [], []
    for _ in range(10):
        sim.run((t_end - t_settle) / 10)
        ts.append(sim.time)
        vs.append(sim.state()["v"][0, 0])
    return np.polyfit(ts, vs, 1)[0]


@pytest.mark.parametrize("theta", [10.0, 30.0, 60.0])  # tan(theta) < 7/2 * 0.596 = 2.086
def test_rolls_without_slipping(theta):
    with one_grain(theta) as sim:
        a = _acceleration(sim)
    assert a == pytest.approx(5 / 7 * math.sin(math.radians(theta)), rel=1e-2)  # issue: 1 %


@pytest.mark.parametrize("theta", [70.0, 80.0])
def test_slides_above_the_rolling_limit(theta):
    t = math.radians(theta)
    with one_grain(theta) as sim:
        a = _acceleration(sim)
    assert a == pytest.approx(math.sin(t) - MU_GW * math.cos(t), rel=1e-2)  # issue: 1 %


def test_resting_grain_weight_on_base():
    theta = 10.0
    with one_grain(theta) as sim:
        sim.run(0.5)  # normal oscillation damped (e_n = 0.8: ~1e-40 left after 0.5)
        c = sim.snapshot().base_contact
        mass = sim.state()["mass"][0]
    assert c[0, 0] == 1.0  # in contact
    # the wall's force on the grain carries its weight m g cos(theta)
    assert c[0, 3] == pytest.approx(mass * math.cos(math.radians(theta)), rel=1e-3)
