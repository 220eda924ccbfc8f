"""Overlaps of a grain assembly, for the benchmarks (periodic x, walls at z = 0, y = 0, W)."""

from __future__ import annotations

import numpy as np


def contact_overlaps(x: np.ndarray, r: np.ndarray, L: float, W: float) -> tuple[np.ndarray, np.ndarray]:
    """(grain/grain, grain/wall) positive overlaps [D]; x (n, 3) centres, r (n,) radii."""
    from scipy.spatial import cKDTree

    pts = x.copy()
    pts[:, 0] %= L
    tree = cKDTree(pts, boxsize=[L, 1e9, 1e9])
    pairs = tree.query_pairs(2.0 * r.max(), output_type="ndarray")
    d = pts[pairs[:, 0]] - pts[pairs[:, 1]]
    d[:, 0] -= L * np.round(d[:, 0] / L)
    gg = r[pairs[:, 0]] + r[pairs[:, 1]] - np.linalg.norm(d, axis=1)
    gw = np.concatenate([r - x[:, 2], r - x[:, 1], r - (W - x[:, 1])])
    return gg[gg > 0], gw[gw > 0]
