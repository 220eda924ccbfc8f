"""Pure-numpy binning kernels behind the samplers (no LAMMPS, no MPI).

Everything here works on one rank's arrays and returns *sums* (never means), so that the
per-rank results of `chord_sums`, `bin_base_contacts`, ... can be added across ranks and
over the samples of a window before anything is divided.

Geometry: the field grid has nodes y_j = j dy (j = 0..ny-1, y_{ny-1} = W) and
z_k = k dz (k = 0..nz-1, z_0 = 0 is the base). With periodic y (no side walls) the nodes
y = 0 and y = W are the same point and carry the same value.

The x-averaged uniform-sphere kernel (Serero et al. 2008): grain i of radius r_i centred
at (y_i, z_i) contributes at node (y, z) its chord c_i = 2 sqrt(r_i^2 - (y-y_i)^2 -
(z-z_i)^2) / L (0 outside the sphere), i.e. the fraction of the line x in [0, L) at (y, z)
that lies inside the grain. The packing fraction at a node is sum_i c_i, and
sum_i c_i dy dz = volume_i / L for one grain in the continuum limit.

One module over ~500 lines on purpose: every binning kernel shares this geometry and
the sums-not-means rule above, and tests/test_samplers_kernels.py tests them together.
Imports numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

# Rows of the array returned by `chord_sums`.
SUM_C, SUM_CVX, SUM_CVY, SUM_CVZ, SUM_CV2 = range(5)
N_CHORD_SUMS = 5
# Extra rows with moments=True: sum c_i v_a v_b for the kinetic stress.
SUM_CVXVX, SUM_CVYVY, SUM_CVZVZ, SUM_CVXVY, SUM_CVXVZ, SUM_CVYVZ = range(5, 11)
N_CHORD_MOMENT_SUMS = 11
#: (a, b) velocity components of the moment rows SUM_CVXVX..SUM_CVYVZ.
MOMENT_COMPONENTS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))

#: Stress tensor components in the order of `branch_stress_sums` rows: (a, b) with a the
#: force component and b the branch (plane normal) component.
TENSOR_COMPONENTS = tuple((a, b) for a in range(3) for b in range(3))
AXES = "xyz"

# Rows of the arrays returned by `bin_base_contacts` / `bin_wall_contacts`.
NORMAL, SHEAR_X, SHEAR_YZ = range(3)

# Columns of Snapshot.base_contact / wall_contact.
_FLAG, _FX, _FY, _FZ, _CX, _CY, _CZ, _R = range(8)


@dataclass(frozen=True, kw_only=True)
class NodeGrid:
    """The (y, z) node grid of the fields.

    Attributes:
        ny (int): number of y nodes, y_j = j * dy, j = 0..ny-1 (y_{ny-1} = W).
        nz (int): number of z nodes, z_k = k * dz, k = 0..nz-1.
        dy (float): y node spacing [D] (W / (ny - 1), equal to `grid` when W/grid is whole).
        dz (float): z node spacing [D].
        L (float): periodic length along x [D] (the chord is divided by it).
        periodic_y (bool): y is periodic with period W (no side walls).
    """

    ny: int
    nz: int
    dy: float
    dz: float
    L: float
    periodic_y: bool

    @classmethod
    def make(cls, *, L: float, W: float, grid: float, z_max: float,
             periodic_y: bool) -> NodeGrid:
        """Grid with spacing ~`grid` covering y in [0, W] and z in [0, z_max].

        Args:
            L (float): periodic length [D].
            W (float): channel width [D]; y nodes are linspace(0, W, round(W/grid)+1).
            grid (float): nominal spacing [D].
            z_max (float): top of the grid [D]; the last node is the largest k*grid <= z_max.
            periodic_y (bool): wrap contributions across y = 0 / W.
        """
        if grid <= 0 or W <= 0 or L <= 0 or z_max <= 0:
            raise ValueError(f"NodeGrid needs positive L, W, grid, z_max; got L={L}, W={W}, "
                             f"grid={grid}, z_max={z_max}")
        ny = max(int(round(W / grid)), 1) + 1
        # 1e-9 so that z_max = 20, grid = 0.25 gives the node z = 20 despite rounding.
        nz = int(np.floor(z_max / grid + 1e-9)) + 1
        return cls(ny=ny, nz=nz, dy=W / (ny - 1), dz=float(grid), L=float(L),
                   periodic_y=bool(periodic_y))

    @property
    def W(self) -> float:
        """Width [D] spanned by the y nodes."""
        return (self.ny - 1) * self.dy

    @property
    def y(self) -> np.ndarray:
        """Node positions along y [D], shape (ny,)."""
        return np.arange(self.ny) * self.dy

    @property
    def z(self) -> np.ndarray:
        """Node positions along z [D], shape (nz,)."""
        return np.arange(self.nz) * self.dz

    @property
    def y_weights(self) -> np.ndarray:
        """Trapezoid weights along y [D], shape (ny,), summing to W.

        The trapezoid rule makes a y-average the integral over [0, W] / W, and with periodic y
        it counts the duplicated node y = 0 = W once in total.
        """
        w = np.full(self.ny, self.dy)
        w[0] = w[-1] = 0.5 * self.dy
        return w


def _offset_nodes(centre: np.ndarray, radius: np.ndarray, spacing: float,
                  r_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Node indices within +-radius of each centre, as a small dense block.

    Returns (index (k, n) int, squared distance (k, n)), grains along the last (long) axis
    so that numpy's inner loops run over grains. k = floor(2 r_max / spacing) + 1 is the
    largest number of nodes an open interval of length 2 r_max holds; entries beyond the
    sphere have d^2 >= r^2 and are discarded by the caller.
    """
    n_off = int(np.floor(2.0 * r_max / spacing)) + 1
    first = np.floor((centre - radius) / spacing).astype(np.int64) + 1
    index = first[None, :] + np.arange(n_off)[:, None]
    d2 = (index * spacing - centre[None, :]) ** 2
    return index, d2


def chord_sums(grid: NodeGrid, y: np.ndarray, z: np.ndarray, radius: np.ndarray,
               v: np.ndarray, *, moments: bool = False) -> np.ndarray:
    """Kernel sums of one set of grains on the node grid.

    Loops over the few node offsets within r_max of each grain (a dense (a, b, n) block,
    a, b = floor(2 r_max / spacing) + 1) rather than over grains, keeps the entries inside
    the spheres and scatters them with `bincount`.

    Args:
        grid (NodeGrid): the node grid.
        y, z (ndarray (n,)): grain centres [D] (y is wrapped into [0, W) when periodic).
        radius (ndarray (n,)): radii [D].
        v (ndarray (n, 3)): velocities [sqrt(g D)].
        moments (bool): also the second moments sum c_i v_a v_b (kinetic stress).

    Returns:
        ndarray (5, ny, nz): rows SUM_C = sum c_i [1], SUM_CVX/CVY/CVZ = sum c_i v_i
        [sqrt(g D)], SUM_CV2 = sum c_i |v_i|^2 [g D], with c_i the chord / L; with
        moments, (11, ny, nz) with rows SUM_CVXVX..SUM_CVYVZ = sum c_i v_a v_b [g D]
        (MOMENT_COMPONENTS gives (a, b)).
    """
    size = grid.ny * grid.nz
    nrows = N_CHORD_MOMENT_SUMS if moments else N_CHORD_SUMS
    out = np.zeros((nrows, size))
    y = np.asarray(y, dtype=float)
    z = np.asarray(z, dtype=float)
    radius = np.asarray(radius, dtype=float)
    v = np.asarray(v, dtype=float).reshape(-1, 3)
    # Grains entirely above the grid do not touch any node.
    keep = z - radius < (grid.nz - 1) * grid.dz
    if not keep.all():
        y, z, radius, v = y[keep], z[keep], radius[keep], v[keep]
    n = y.size
    if n == 0:
        return out.reshape(nrows, grid.ny, grid.nz)
    if grid.periodic_y:
        y = np.mod(y, grid.W)
    r_max = float(radius.max())
    jj, dy2 = _offset_nodes(y, radius, grid.dy, r_max)
    kk, dz2 = _offset_nodes(z, radius, grid.dz, r_max)
    # Nodes off the grid get an infinite distance, hence no contribution.
    dz2[(kk < 0) | (kk >= grid.nz)] = np.inf
    if grid.periodic_y:
        # ny-1 distinct nodes; node ny-1 is node 0 again (copied below).
        jj = np.mod(jj, grid.ny - 1)
    else:
        dy2[(jj < 0) | (jj >= grid.ny)] = np.inf
    q = ((radius * radius)[None, :] - dy2)[:, None, :] - dz2[None, :, :]
    flat = np.flatnonzero(q > 0.0)
    c = np.sqrt(q.ravel()[flat])
    c *= 2.0 / grid.L
    node = ((jj * grid.nz)[:, None, :] + kk[None, :, :]).ravel()[flat]
    i = flat % n
    out[SUM_C] = np.bincount(node, weights=c, minlength=size)
    # Contiguous per-component rows: gathering from strided columns is ~2x slower.
    vt = np.empty((4, n))
    vt[:3] = v.T
    vt[3] = np.einsum("ij,ij->i", v, v)
    for row, comp in zip((SUM_CVX, SUM_CVY, SUM_CVZ, SUM_CV2), vt):
        out[row] = np.bincount(node, weights=c * comp[i], minlength=size)
    if moments:
        for row, (a, b) in zip(range(SUM_CVXVX, N_CHORD_MOMENT_SUMS), MOMENT_COMPONENTS):
            out[row] = np.bincount(node, weights=c * (vt[a] * vt[b])[i], minlength=size)
    out = out.reshape(nrows, grid.ny, grid.nz)
    if grid.periodic_y:
        out[:, -1, :] = out[:, 0, :]
    return out


def contact_tensor(force: np.ndarray, branch: np.ndarray) -> np.ndarray:
    """f_a b_b per contact, rows in TENSOR_COMPONENTS order.

    Args:
        force (ndarray (n, 3)): force on the grain at the branch's head [m g].
        branch (ndarray (n, 3)): branch vector from the partner (or the wall contact
            point) to that grain's centre [D].

    Returns:
        ndarray (n, 9): f_a b_b [m g D]; for a repulsive contact the diagonal is >= 0
        (compressive positive).
    """
    force = np.asarray(force, dtype=float).reshape(-1, 3)
    branch = np.asarray(branch, dtype=float).reshape(-1, 3)
    return (force[:, :, None] * branch[:, None, :]).reshape(-1, 9)


def wall_segments(contacts: np.ndarray | None, centres: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Segments and tensors of the touching grain/wall contacts.

    Args:
        contacts (ndarray (n, 8) or None): Snapshot.base_contact / wall_contact rows
            [flag, Fx, Fy, Fz, cx, cy, cz, r], F the force of the wall ON the grain.
        centres (ndarray (n, 3)): the grains' centres (same rows) [D].

    Returns:
        (start (k, 2), end (k, 2), tensor (k, 9)): (y, z) of the contact point and of the
        grain centre [D], and F_a b_b with b = centre - contact point [m g D].
    """
    if contacts is None or len(contacts) == 0:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 9))
    contacts = np.asarray(contacts, dtype=float)
    on = contacts[:, _FLAG] > 0.5
    c = contacts[on]
    x = np.asarray(centres, dtype=float).reshape(-1, 3)[on]
    point = c[:, _CX:_CZ + 1]
    return point[:, 1:], x[:, 1:], contact_tensor(c[:, _FX:_FZ + 1], x - point)


def cell_volumes(grid: NodeGrid) -> np.ndarray:
    """Volume L dy_j dz_k of each node's cell [D^3], shape (ny, nz).

    The cell of node (j, k) is [y_j - dy/2, y_j + dy/2] x [z_k - dz/2, z_k + dz/2] cut to
    the channel: half width at the side walls (y = 0, W) and half height at the base
    (z = 0), full elsewhere (also at the top node, and all along y when y is periodic).
    """
    wy = np.full(grid.ny, grid.dy) if grid.periodic_y else grid.y_weights
    wz = np.full(grid.nz, grid.dz)
    wz[0] = 0.5 * grid.dz
    return grid.L * wy[:, None] * wz[None, :]


def branch_stress_sums(grid: NodeGrid, start: np.ndarray, end: np.ndarray, tensor: np.ndarray,
                       weight: np.ndarray | None = None) -> np.ndarray:
    """Spread each contact's tensor along its branch over the node cells it crosses.

    The x-averaged Goldhirsch / Weinhart contact stress with a cell (box) kernel: a
    segment from `start` to `end` in the (y, z) plane gives each node cell the fraction
    of its length inside the cell times the contact's tensor. Dividing the (time-summed)
    result by `cell_volumes(grid)` gives the contact stress [m g/D^2]; the sum over all
    nodes is sum weight * tensor exactly (the fractions of a segment add up to 1) when
    the segment lies inside the grid. Parts above the top cell are dropped; with
    periodic y the cells wrap and node ny-1 repeats node 0.

    Args:
        grid (NodeGrid): the node grid.
        start, end (ndarray (n, 2)): (y, z) of the segment ends [D].
        tensor (ndarray (n, 9)): per-contact f_a b_b (`contact_tensor`) [m g D].
        weight (ndarray (n,) or None): multiplicity weights (default 1).

    Returns:
        ndarray (9, ny, nz): summed fraction * weight * tensor per node [m g D].
    """
    size = grid.ny * grid.nz
    out = np.zeros((9, size))
    start = np.asarray(start, dtype=float).reshape(-1, 2)
    end = np.asarray(end, dtype=float).reshape(-1, 2)
    tensor = np.asarray(tensor, dtype=float).reshape(-1, 9)
    n = len(start)
    if n == 0:
        return out.reshape(9, grid.ny, grid.nz)
    w = np.ones(n) if weight is None else np.asarray(weight, dtype=float)
    # Cell coordinates: node j's cell is floor(u) == j, faces at integer u.
    u0, u1 = start[:, 0] / grid.dy + 0.5, end[:, 0] / grid.dy + 0.5
    w0, w1 = start[:, 1] / grid.dz + 0.5, end[:, 1] / grid.dz + 0.5

    def crossings(a0, a1):
        lo, hi = np.minimum(a0, a1), np.maximum(a0, a1)
        k = int(np.ceil(float((hi - lo).max()))) + 1
        faces = (np.floor(lo) + 1.0)[:, None] + np.arange(k)[None, :]
        da = (a1 - a0)[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (faces - a0[:, None]) / da
        return np.where((faces < hi[:, None]) & (da != 0.0), s, 1.0)

    s = np.concatenate([np.zeros((n, 1)), crossings(u0, u1), crossings(w0, w1),
                        np.ones((n, 1))], axis=1)
    s.sort(axis=1)
    ds = np.diff(s, axis=1)
    mid = 0.5 * (s[:, 1:] + s[:, :-1])
    j = np.floor(u0[:, None] + mid * (u1 - u0)[:, None]).astype(np.int64)
    k = np.floor(w0[:, None] + mid * (w1 - w0)[:, None]).astype(np.int64)
    keep = (ds > 0.0) & (k >= 0) & (k < grid.nz)
    if grid.periodic_y:
        j = np.mod(j, grid.ny - 1)
    else:
        keep &= (j >= 0) & (j < grid.ny)
    node = (j * grid.nz + k)[keep]
    frac = (ds * w[:, None])[keep]
    row = np.broadcast_to(np.arange(n)[:, None], ds.shape)[keep]
    for comp in range(9):
        out[comp] = np.bincount(node, weights=frac * tensor[row, comp], minlength=size)
    out = out.reshape(9, grid.ny, grid.nz)
    if grid.periodic_y:
        out[:, -1, :] = out[:, 0, :]
    return out


def cap_fraction_above(z, zc, radius):
    """Fraction of a sphere's volume above the plane at height z (broadcasts).

    With h = clip(zc + r - z, 0, 2r) the height of the cap above z, the cap volume is
    pi h^2 (3r - h) / 3, i.e. a fraction h^2 (3r - h) / (4 r^3) of the sphere.

    Args:
        z: plane height(s) [D].
        zc: sphere centre height(s) [D].
        radius: sphere radius (radii) [D].

    Returns:
        ndarray in [0, 1] [1].
    """
    radius = np.asarray(radius, dtype=float)
    h = np.clip(np.asarray(zc, dtype=float) + radius - np.asarray(z, dtype=float),
                0.0, 2.0 * radius)
    return h * h * (3.0 * radius - h) / (4.0 * radius ** 3)


def slab_mass_above(z_nodes: np.ndarray, zc: np.ndarray, radius: np.ndarray,
                    mass: np.ndarray) -> np.ndarray:
    """Mass above each plane z = z_k, counting the cut grains by their cap volume.

    Args:
        z_nodes (ndarray (nz,)): increasing plane heights [D].
        zc, radius, mass (ndarray (n,)): grain heights [D], radii [D], masses [m].

    Returns:
        ndarray (nz,): sum_i m_i cap_fraction_above(z_k, zc_i, r_i) [m].
    """
    z_nodes = np.asarray(z_nodes, dtype=float)
    nz = z_nodes.size
    zc = np.asarray(zc, dtype=float)
    radius = np.asarray(radius, dtype=float)
    mass = np.asarray(mass, dtype=float)
    if zc.size == 0:
        return np.zeros(nz)
    # Planes k < n_full[i] lie at or below the grain's bottom: the whole grain is above.
    n_full = np.searchsorted(z_nodes, zc - radius, side="right")
    # Planes k < n_top[i] lie strictly below the grain's top.
    n_top = np.searchsorted(z_nodes, zc + radius, side="left")
    h = np.bincount(n_full, weights=mass, minlength=nz + 1)
    out = np.cumsum(h[::-1])[::-1][1:nz + 1].copy()
    n_cut = int((n_top - n_full).max()) if zc.size else 0
    for o in range(max(n_cut, 0)):
        k = n_full + o
        sel = k < np.minimum(n_top, nz)
        if not sel.any():
            continue
        ks = k[sel]
        f = cap_fraction_above(z_nodes[ks], zc[sel], radius[sel])
        out += np.bincount(ks, weights=mass[sel] * f, minlength=nz)[:nz]
    return out


def force_above(z_nodes: np.ndarray, zc: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Sum of f over the contacts strictly above each plane z_k.

    Args:
        z_nodes (ndarray (nz,)): increasing plane heights [D].
        zc (ndarray (n,)): contact heights [D].
        f (ndarray (n,)): force component per contact [m g].

    Returns:
        ndarray (nz,): sum over contacts with zc > z_k of f [m g].
    """
    z_nodes = np.asarray(z_nodes, dtype=float)
    nz = z_nodes.size
    # idx = number of planes strictly below the contact; it is above planes k < idx.
    idx = np.searchsorted(z_nodes, np.asarray(zc, dtype=float), side="left")
    h = np.bincount(idx, weights=np.asarray(f, dtype=float), minlength=nz + 1)
    return np.cumsum(h[::-1])[::-1][1:nz + 1].copy()


def _touching(contacts: np.ndarray | None) -> np.ndarray:
    if contacts is None or len(contacts) == 0:
        return np.zeros((0, 8))
    contacts = np.asarray(contacts, dtype=float)
    return contacts[contacts[:, _FLAG] > 0.5]


@dataclass(frozen=True, kw_only=True)
class WallBins:
    """Binned forces the grains exert on one kind of wall (sums, not means).

    Attributes:
        bins (ndarray (3, n)): rows NORMAL (compressive, >= 0 for repulsive contacts),
            SHEAR_X (x part), SHEAR_YZ (y part on the base, z part on the side walls),
            summed per node bin (base: y bins; side walls: z bins, both walls together)
            [m g]. Contacts outside the grid are left out of `bins` only.
        totals (ndarray (3,)): the same three sums over all touching contacts [m g].
        n_contacts (int): number of touching grains.
        fz_above (ndarray (nz,) or None): side walls only: z force the grains exert on
            the walls from contacts strictly above each z node (for the slab balance) [m g].
    """

    bins: np.ndarray
    totals: np.ndarray
    n_contacts: int
    fz_above: np.ndarray | None = None


def bin_base_contacts(grid: NodeGrid, contacts: np.ndarray | None) -> WallBins:
    """Forces the grains exert on the flat base, binned by contact y (nearest node).

    Args:
        grid (NodeGrid): the node grid.
        contacts (ndarray (n, 8) or None): Snapshot.base_contact rows
            [flag, Fx, Fy, Fz, cx, cy, cz, r] with F the force of the wall ON the grain.

    Returns:
        WallBins: NORMAL = Fz (the base pushes the grain up, the grain pushes the base
        down: compressive positive), SHEAR_X = -Fx, SHEAR_YZ = -Fy (grains on base).
        With periodic y, bins wrap and bin ny-1 repeats bin 0; the distinct bins are
        [:ny-1]. With walls, bins 0 and ny-1 cover only dy/2 inside [0, W].
    """
    c = _touching(contacts)
    f = np.stack([c[:, _FZ], -c[:, _FX], -c[:, _FY]]) if len(c) else np.zeros((3, 0))
    j = np.rint(c[:, _CY] / grid.dy).astype(np.int64)
    bins = np.zeros((3, grid.ny))
    if grid.periodic_y:
        j = np.mod(j, grid.ny - 1)
    else:
        j = np.clip(j, 0, grid.ny - 1)
    for row in range(3):
        bins[row] = np.bincount(j, weights=f[row], minlength=grid.ny)[:grid.ny]
    if grid.periodic_y:
        bins[:, -1] = bins[:, 0]
    return WallBins(bins=bins, totals=f.sum(axis=1), n_contacts=len(c))


def wall_force_totals(contacts: np.ndarray | None, W: float) -> np.ndarray:
    """The forces the grains exert on both side walls, summed over all touching contacts:
    [normal, shear_x, shear_z] [m g], as `bin_wall_contacts`'s `totals` (NORMAL = Fy at
    y = 0 and -Fy at y = W, SHEAR_X = -Fx, SHEAR_YZ = -Fz; F the force of the wall ON the
    grain) without the binning: the time series' per-sample wall forces."""
    return _wall_forces(_touching(contacts), W).sum(axis=1)


def _wall_forces(c: np.ndarray, W: float) -> np.ndarray:
    """(3, n) [NORMAL, SHEAR_X, SHEAR_YZ] of the grains on the side walls per touching
    contact row of `c` (see `bin_wall_contacts`)."""
    if not len(c):
        return np.zeros((3, 0))
    normal = np.where(c[:, _CY] < 0.5 * W, c[:, _FY], -c[:, _FY])
    return np.stack([normal, -c[:, _FX], -c[:, _FZ]])


def bin_wall_contacts(grid: NodeGrid, contacts: np.ndarray | None, W: float) -> WallBins:
    """Forces the grains exert on both side walls, binned by contact z (nearest node).

    Args:
        grid (NodeGrid): the node grid.
        contacts (ndarray (n, 8) or None): Snapshot.wall_contact rows (F = force of the
            wall ON the grain); a contact with cy < W/2 is on the wall y = 0.
        W (float): channel width [D].

    Returns:
        WallBins: NORMAL = compressive normal force (Fy at y = 0, -Fy at y = W: the
        grains push the walls outward), SHEAR_X = -Fx, SHEAR_YZ = -Fz (grains on walls,
        > 0 = dragging the wall up), all summed over both walls; contacts above the top
        node are in `totals` and `fz_above` but not in `bins`.
    """
    c = _touching(contacts)
    f = _wall_forces(c, W)
    k = np.rint(c[:, _CZ] / grid.dz).astype(np.int64)
    inside = (k >= 0) & (k < grid.nz)
    bins = np.zeros((3, grid.nz))
    for row in range(3):
        bins[row] = np.bincount(k[inside], weights=f[row][inside], minlength=grid.nz)
    return WallBins(bins=bins, totals=f.sum(axis=1), n_contacts=len(c),
                    fz_above=force_above(grid.z, c[:, _CZ], f[SHEAR_YZ]))


def max_pair_overlap(x_ghost: np.ndarray, radius_ghost: np.ndarray, n_owned: int) -> float:
    """Largest grain/grain overlap r_i + r_j - |x_i - x_j| over pairs with an owned atom.

    Args:
        x_ghost (ndarray (m, 3)): owned atoms first, then ghosts (incl. periodic images) [D].
        radius_ghost (ndarray (m,)): radii [D].
        n_owned (int): the first n_owned rows are this rank's atoms.

    Returns:
        float: the largest overlap [D], 0 when no pair touches.
    """
    x_ghost = np.asarray(x_ghost, dtype=float)
    radius_ghost = np.asarray(radius_ghost, dtype=float)
    if n_owned == 0 or len(x_ghost) < 2:
        return 0.0
    tree = cKDTree(x_ghost)
    pairs = tree.query_pairs(2.0 * float(radius_ghost.max()), output_type="ndarray")
    if len(pairs) == 0:
        return 0.0
    pairs = pairs[np.minimum(pairs[:, 0], pairs[:, 1]) < n_owned]
    if len(pairs) == 0:
        return 0.0
    i, j = pairs[:, 0], pairs[:, 1]
    d = np.linalg.norm(x_ghost[i] - x_ghost[j], axis=1)
    return max(0.0, float((radius_ghost[i] + radius_ghost[j] - d).max()))


def max_wall_overlap(x: np.ndarray, radius: np.ndarray, *, base: bool,
                     W: float | None) -> float:
    """Largest grain/wall overlap: r - z (flat base at z = 0), r - y and r - (W - y).

    Args:
        x (ndarray (n, 3)): grain positions [D].
        radius (ndarray (n,)): radii [D].
        base (bool): there is a flat base wall at z = 0.
        W (float or None): side walls at y = 0 and y = W, or None for periodic y.

    Returns:
        float: the largest overlap [D], 0 when no grain touches a wall.
    """
    best = 0.0
    if len(radius) == 0:
        return best
    x = np.asarray(x, dtype=float)
    radius = np.asarray(radius, dtype=float)
    if base:
        best = max(best, float((radius - x[:, 2]).max()))
    if W is not None:
        best = max(best, float((radius - x[:, 1]).max()),
                   float((radius - (W - x[:, 1])).max()))
    return best


def _benchmark(n: int = 10_000, repeat: int = 50) -> dict[str, float]:
    """Median wall time [ms] of the per-sample kernels for n grains on the paper's grid.

    Reproduce with `python -m study.engine.kernels` (L = 20, W = 68, grid 0.25 D, z_max = 20 D:
    273 x 81 nodes; radii 0.45..0.55 D; a jittered simple-cubic packing, no overlaps).
    """
    import time

    rng = np.random.default_rng(0)
    L, W = 20.0, 68.0
    grid = NodeGrid.make(L=L, W=W, grid=0.25, z_max=20.0, periodic_y=False)
    g = np.arange(0.5, 100.0, 1.0)
    layers = int(np.ceil(n / (L * W)))
    X, Y, Z = np.meshgrid(g[:int(L)], g[:int(W)], g[:layers], indexing="ij")
    x = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])[:n]
    x += rng.uniform(-0.02, 0.02, x.shape)
    r = rng.uniform(0.45, 0.48, len(x))
    v = rng.normal(size=x.shape)
    m = np.ones(len(x))
    contacts = np.zeros((len(x), 8))
    contacts[:, 0] = x[:, 2] < 0.6
    contacts[:, 4:7] = x
    timings = {}
    for name, fn in {
        "chord_sums": lambda: chord_sums(grid, x[:, 1], x[:, 2], r, v),
        "slab_mass_above": lambda: slab_mass_above(grid.z, x[:, 2], r, m),
        "bin_base_contacts": lambda: bin_base_contacts(grid, contacts),
        "max_pair_overlap": lambda: max_pair_overlap(x, r, len(x)),
    }.items():
        fn()
        ts = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        timings[name] = 1e3 * float(np.median(ts))
    return timings


if __name__ == "__main__":
    for key, ms in _benchmark().items():
        print(f"{key:20s} {ms:7.2f} ms  (10,000 grains, 273 x 81 nodes)")
