"""bench/dissipation.py's power budget: each contact power against its analytic value on
hand-made grains (a rolling grain dissipates nothing at the base, a sliding one F . v;
meshing counter-rotating grains nothing at their contact), and on a real flow the three
powers measured apart (base and walls from their fix, pairs from compute pair/local)
balance gravity's input."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT

sys.path.insert(0, str(ROOT / "bench"))

from dissipation import sample_powers, scene_budget  # noqa: E402

from study.engine.contacts import PairContacts  # noqa: E402
from study.engine.snapshot import snapshot_from_arrays  # noqa: E402


def _contacts(pairs, x, force):
    """PairContacts of `pairs` (0-based indices) with the forces on their first grain."""
    pairs = np.asarray(pairs)
    return PairContacts(ids=pairs + 1, x_i=x[pairs[:, 0]], branch=x[pairs[:, 0]] - x[pairs[:, 1]],
                        force=np.asarray(force, dtype=float), weight=np.ones(len(pairs)))


def _wall(rows, n):
    """A wall fix's per-atom array: rows {grain: (force, contact point)}."""
    c = np.zeros((n, 8))
    for i, (f, p) in rows.items():
        c[i] = [1.0, *f, *p, 0.5]
    return c


def test_each_power_is_force_times_the_contact_points_velocity():
    r = np.full(4, 0.5)
    x = np.array([[0.0, 5.0, 0.5], [3.0, 5.0, 0.5], [6.0, 5.0, 3.0], [7.0, 5.0, 3.0]])
    v = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    w = np.zeros((4, 3))
    w[0] = [0.0, 2.0, 0.0]            # grain 0 rolls without slip (omega_y r = v_x)
    w[2], w[3] = [0, 0, 3.0], [0, 0, -3.0]  # 2 and 3 counter-rotate: their contact points move together
    f_base = (-0.3, 0.0, 1.0)          # friction against the motion, normal load up
    base = _wall({0: (f_base, (0.0, 5.0, 0.0)), 1: (f_base, (3.0, 5.0, 0.0))}, 4)
    m = np.full(4, 1.0)
    theta = 20.0
    pairs = _contacts([[2, 3]], x, [[-0.7, 0.4, 0.0]])
    snap = snapshot_from_arrays(step=0, time=0.0, x=x, v=v, omega=w, radius=r, mass=m,
                                base_contact=base, pair_contact=pairs)
    p = sample_powers(snap, theta)
    # gravity: m g . v summed, per grain
    assert p["gravity"] == pytest.approx(2 * math.sin(math.radians(theta)) / 4, rel=1e-12)
    # the rolling grain's contact point is at rest: only the sliding one dissipates, F . v
    assert p["base"] == pytest.approx(-0.3 / 4, rel=1e-12)
    # no slip at a meshing contact, whatever the force
    assert p["pairs"] == pytest.approx(0.0, abs=1e-12)
    assert p["side"] == 0.0 and p["n_base"] == 2
    # now grain 3 stops spinning: its contact point (x - r n, n = x_2 - x_3 normalised)
    # moves at omega_2 x (-r n) relative to 3's, and the pair's power is F . that
    snap = snapshot_from_arrays(step=0, time=0.0, x=x, v=v, omega=np.where(np.arange(4)[:, None] == 3, 0.0, w),
                                radius=r, mass=m, base_contact=base, pair_contact=pairs)
    n = (x[2] - x[3]) / np.linalg.norm(x[2] - x[3])
    dvc = np.cross(w[2], -0.5 * n)
    assert sample_powers(snap, theta)["pairs"] == pytest.approx(float(np.dot([-0.7, 0.4, 0.0], dvc)) / 4, rel=1e-12)


@pytest.mark.lammps
def test_the_measured_dissipations_balance_gravitys_input_in_a_steady_flow():
    """The demo channel's packaged steady state at 24 deg (1,210 grains), 5 sqrt(D/g): the
    base, the side walls and the grain/grain contacts, each measured apart, dissipate what
    gravity puts in, up to the change of the kinetic energy and the elastic energy stored
    over the span (measured: 1.5 % of the input; the pairs' own block error is 3 %)."""
    from study import load_scene

    scene = load_scene(None, ["channel.theta_deg=24", "sampling.enabled=false"])
    b = scene_budget(scene, ROOT / "study" / "scenes" / "demo-state.npz", 5.0, 0.05)
    pg = b["gravity"][0]
    closure = (pg + b["base"][0] + b["side"][0] + b["pairs"][0] - b["dE_dt"]) / pg
    assert abs(closure) < 0.06, b
    # every sink dissipates (a sign error in a contact point's velocity would not)
    assert b["base"][0] < 0 and b["side"][0] < 0 and b["pairs"][0] < 0
