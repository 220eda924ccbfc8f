"""analysis.structure on grains whose answers are known: a triangular monolayer (|psi6| = 1)
rolling without sliding on the base, a simple cubic stack (packing fraction pi/6 in the
bulk, layers one diameter apart), and a random layer (no hexatic order)."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.structure import Grains, basal_motion, describe, hexatic_order, packing_fraction_profile


def triangular_layer(nx=20, ny=12, z=0.5):
    """nx x ny unit grains on a triangular lattice of spacing 1, periodic in x (L = nx)."""
    rows = [[i + 0.5 * (j % 2), 0.5 + j * np.sqrt(3) / 2, z] for j in range(ny) for i in range(nx)]
    return np.array(rows), float(nx), 0.5 + ny * np.sqrt(3) / 2


def test_rolling_triangular_monolayer():
    x, L, W = triangular_layer()
    n = len(x)
    r = np.full(n, 0.5)
    v = np.zeros((n, 3))
    v[:, 0] = 2.0
    omega = np.zeros((n, 3))
    omega[:, 1] = v[:, 0] / r  # rolling: the contact point is at rest
    g = Grains(x=x, v=v, omega=omega, radius=r, L=L, W=W)
    psi, count = hexatic_order(g, 0.0, 1.0)
    # the 10 inner rows of 12 have |psi6| = 1; the two at the walls lack two neighbours
    assert count == n and 10 / 12 < psi < 1.0
    m = basal_motion(g)
    assert m["n_basal"] == n and m["basal_vx"] == pytest.approx(2.0)
    assert m["basal_slip"] == pytest.approx(0.0, abs=1e-12) and m["rolling_fraction"] == 1.0
    sliding = Grains(x=x, v=v, omega=np.zeros((n, 3)), radius=r, L=L, W=W)
    assert basal_motion(sliding)["slip_ratio"] == pytest.approx(1.0)
    assert basal_motion(sliding)["rolling_fraction"] == 0.0


def test_simple_cubic_stack_packing_fraction_and_layers():
    nx, ny, nz = 10, 8, 6
    x = np.array([[i + 0.5, j + 0.5, k + 0.5] for i in range(nx) for j in range(ny) for k in range(nz)])
    n = len(x)
    g = Grains(x=x, v=np.zeros((n, 3)), omega=np.zeros((n, 3)), radius=np.full(n, 0.5), L=nx, W=ny)
    z, nu = packing_fraction_profile(g, dz=0.05)
    # every unit slab of the stack holds one sphere per unit area: mean pi/6 over a layer
    inner = (z > 1.0) & (z < 5.0)
    assert nu[inner].mean() == pytest.approx(np.pi / 6, rel=1e-3)
    d = describe(g)
    assert d["n_layers"] == nz and d["layer_spacing"] == pytest.approx(1.0, abs=0.05)
    assert d["bulk_packing_fraction"] == pytest.approx(np.pi / 6, rel=0.05)
    assert d["psi6_layers"] < 0.3  # a square lattice has no six-fold order


def test_random_layer_has_little_hexatic_order():
    rng = np.random.default_rng(3)
    n = 400
    x = np.column_stack([rng.uniform(0, 20, n), rng.uniform(0.5, 19.5, n), np.full(n, 0.5)])
    g = Grains(x=x, v=np.zeros((n, 3)), omega=np.zeros((n, 3)), radius=np.full(n, 0.5), L=20.0, W=20.0)
    psi, _ = hexatic_order(g, 0.0, 1.0)
    assert psi < 0.5
