"""The window-averaged (y, z) fields of a run (fields.nc).

Owns: `FieldSampler` (registered as "fields"): the per-sample kernel sums, the windows
and their restart (`rebase`), the fields of a closed window; the contact stress is
computed by study/engine/samplers/stress.py.

Windows: with s0 = ctx.start_step and Nw = ctx.window_steps, window w holds the samples
taken at steps s0 + w Nw < s <= s0 + (w+1) Nw (a sample at s0 itself belongs to no window;
it still makes a time-series row). A window is closed (its fields computed, reduced and
appended to the output) when its last step is sampled, or, if the sampling interval does
not divide Nw, when the first sample of a later window arrives. Window times are
window_start = w Nw dt and window_end = (w+1) Nw dt [sqrt(D/g)].

`FieldSampler.rebase(step)` restarts the windows at `step` (the steady-state detector's
step, so that the averaged windows begin when the flow is found steady instead of at the
next multiple of Nw): the window in progress is closed there, shorter than Nw (its
window_end is `step` dt, its n_samples what it holds), and window b = (its index + 1)
then starts at `step`: window w >= b holds step + (w - b) Nw < s <= step + (w - b + 1) Nw
(times, as above, count from s0).

Per-rank sums are accumulated over the samples of a window without communication and
reduced once when the window closes (or in `state_dict()`).

Must not import: study.workflow, analysis, lammps.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .. import kernels, netcdf
from ..kernels import NodeGrid
from ...rundir import RunDir
from ..snapshot import SamplingContext, Snapshot
from . import stress
from .base import OUTCOMES, FileSampler, _scalar, register_sampler
from .window import FIELD_DIMS, ROW_DIMS, SCALARS, window_fields  # noqa: F401 (FIELD_DIMS: API)

#: global attribute of a fields.nc whose first windows `chute restore` rebuilt without
#: their fields (a running point committed as its compact state, results/README.md): those
#: windows, as ranges ("0-1"; `FieldSampler.windows_without_fields`). Kept in the
#: samplers' state, so that every later write of the resumed run keeps it.
RESTORED_WITHOUT_FIELDS = "restored_without_fields"


@register_sampler("fields")
class FieldSampler(FileSampler):
    """Window-averaged fields of fields.nc on the (y, z) node grid.

    Per sample, each rank adds its grains' kernel sums (`kernels.chord_sums`), the binned
    forces on the base (by contact y) and side walls (by contact z), the slab mass above
    each z node (cap volumes), the z force on the walls from contacts above each node, and
    scalar totals. At the end of a window the sums are Allreduced and turned into
    time-averaged fields (every average is a ratio of time-summed numerator and
    denominator, as in the paper: v = <sum c v> / <sum c>):

    - packing_fraction = <sum c>, velocity = <sum c v>/<sum c>, granular_temperature =
      (<sum c |v|^2>/<sum c> - |v|^2)/2 (NaN where no grain ever covered the node);
    - profiles: y-averages with trapezoid weights over [0, W], then a running mean over the
      z nodes within +-`smoothing` (truncated at the grid ends); velocity_x_profile
      smooths numerator (sum c v_x) and denominator (sum c) separately (mass weighting),
      granular_temperature_profile weighs T by nu over y and z;
    - wall stresses: (sum over both walls) / (2 L dz) per z bin, base stresses
      sum / (L dy) per y bin, with the sign conventions of docs/output-format.md
      (forces of the grains ON the walls); NaN when the run has no such wall;
    - pressure(z) = (cos(theta) * slab mass above z + z force of the grains on the side
      walls from contacts above z) / (L W): the grains drag the walls down (negative) in
      a pile, so P(0) is the weight cos(theta) / (L W) minus the walls' share;
    - wall_friction = hypot(wall_shear_force_x, wall_shear_force_z) / wall_normal_force;
    - totals are window means; kinetic_energy = window mean of sum m v^2/2 / N;
    - stress (when `stress`): sigma = kinetic + contact, compressive positive (minus the
      Cauchy stress). Kinetic: rho_g (<sum c v_a v_b> - <sum c v_a><sum c v_b>/<sum c>),
      i.e. the chord-kernel sum of m v'_a v'_b with v' the fluctuation about the
      window's local mean velocity (0 where no grain ever covered the node). Contact:
      each grain/grain contact's f_a b_b (f on grain I, b = x_I - x_J) and each
      grain/wall contact's F_a b_b (F wall on grain, b = centre - contact point),
      spread along the branch over the node cells it crosses
      (`kernels.branch_stress_sums`), divided by the cell volumes. stress_ab is the a
      force component on planes normal to b, so stress_zz(y, 0) is the base normal
      stress, stress_xz(y, 0) = -base_shear_stress_x. NaN in a window with a sample
      that had no per-contact data (`Snapshot.pair_contact` None).

    Completed windows stay in memory for `to_dataset()` (unless keep_windows is False, in
    which case only windows not yet flushed are kept); `state_dict()` holds the partial
    window and the windows not yet on disk.

    Args:
        filename (str): file name in the output directory.
        smoothing (float): half-width of the z running mean of the profiles [D].
        keep_windows (bool): keep flushed windows in memory for `to_dataset()`.
        stress (bool): compute the stress tensor fields (asks the driver for per-contact
            data through `needs_pair_contacts`); False writes them as NaN.
    """

    def __init__(self, *, filename: str = RunDir.FIELDS, smoothing: float = 0.5,
                 keep_windows: bool = True, stress: bool = True):
        self.filename = filename
        self.smoothing = float(smoothing)
        self.keep_windows = keep_windows
        self.stress = bool(stress)
        self._ctx: SamplingContext | None = None
        #: CPU seconds this rank spent binning the contact stress (`Simulation` reports
        #: it in run_info.json as the stress sampling's cost)
        self.stress_cpu_seconds = 0.0

    @classmethod
    def from_config(cls, cfg=None) -> FieldSampler:
        """Options read from a sampling config: fields_file, smoothing, stress."""
        return cls(filename=getattr(cfg, "fields_file", RunDir.FIELDS),
                   smoothing=float(getattr(cfg, "smoothing", 0.5)),
                   stress=bool(getattr(cfg, "stress", True)))

    @property
    def needs_pair_contacts(self) -> bool:
        """The driver should fill `Snapshot.pair_contact` (read by `Simulation`)."""
        return self.stress

    # -- life cycle ---------------------------------------------------------------------

    def prepare(self, ctx: SamplingContext) -> FieldSampler:
        """Bind to a run (collective): build the grid and zero the accumulators."""
        if ctx.window_steps <= 0 or ctx.every <= 0:
            raise ValueError(f"FieldSampler: window_steps ({ctx.window_steps}) and every "
                             f"({ctx.every}) must be positive")
        self._bind(ctx)
        self._attrs["outcome"] = "running"
        self.grid = NodeGrid.make(L=ctx.L, W=ctx.W, grid=ctx.grid, z_max=ctx.z_max,
                                  periodic_y=not ctx.side_walls)
        g = self.grid
        self._shapes = {"chord": (kernels.N_CHORD_SUMS, g.ny, g.nz), "base": (3, g.ny),
                        "wall": (3, g.nz), "slab_mass": (g.nz,), "wall_fz_above": (g.nz,),
                        "scalars": (len(SCALARS),),
                        # last, so that a state saved before they existed still loads
                        "moments": (len(kernels.MOMENT_COMPONENTS), g.ny, g.nz),
                        "contact_stress": (9, g.ny, g.nz),
                        # samples without per-contact data (stress NaN if > 0)
                        "stress_missing": (1,)}
        size = sum(int(np.prod(s)) for s in self._shapes.values())
        self._acc = np.zeros(size)
        self._views: dict[str, np.ndarray] = {}
        off = 0
        for key, shape in self._shapes.items():
            n = int(np.prod(shape))
            self._views[key] = self._acc[off:off + n].reshape(shape)
            off += n
        zz = g.z
        self._smooth = (np.abs(zz[:, None] - zz[None, :])
                        <= self.smoothing * (1 + 1e-9) + 1e-12).astype(float)
        self._cos = float(np.cos(np.radians(ctx.theta_deg)))
        self._cell_volumes = kernels.cell_volumes(g)
        self._acc_window = -1        # window being accumulated, -1 = none
        self._acc_n = 0              # samples in it
        self._windows: list[dict[str, Any]] = []   # completed windows, in order
        # windows w >= _base_window start at _base_step + (w - _base_window) Nw (rebase)
        self._base_step = int(ctx.start_step)
        self._base_window = 0
        self._nw = int(ctx.window_steps)  # window length [steps] (rebase may change it)
        return self

    _coord = "window"

    @property
    def outcome(self) -> str:
        """Global attribute `outcome` of fields.nc (default "running"); checked here.

        `set_attrs({"outcome": ...})` sets it too, unchecked.
        """
        self._require()
        return self._attrs["outcome"]

    @outcome.setter
    def outcome(self, value: str) -> None:
        self._require()
        if value not in OUTCOMES:
            raise ValueError(f"outcome must be one of {OUTCOMES}, got {value!r}")
        self._attrs["outcome"] = value

    @property
    def _flushed_window(self) -> int:
        return -1 if self._marker is None else self._marker

    def window_of(self, step: int) -> int:
        """Window index of a sample at `step` (-1 for steps <= start_step, and for steps
        before the latest `rebase`, whose windows are closed)."""
        self._require()
        rel = int(step) - self._base_step
        return -1 if rel <= 0 else self._base_window + (rel - 1) // self._nw

    def _window_start_step(self, w: int) -> int:
        return self._base_step + (int(w) - self._base_window) * self._nw

    def rebase(self, step: int, window_steps: int | None = None) -> FieldSampler:
        """Restart the windows at `step` (collective; see the module docstring): close the
        window in progress there (shorter than a window), and start the next one at
        `step`, `window_steps` long from then on if given (the steady-state windows'
        length, or a new sampling.window on resume). Call at a sampling step, after that
        step's sample."""
        self._require()
        step = int(step)
        if self._acc_window >= 0 and self._acc_n > 0:
            w = self._acc_window
            self._close_window(end_step=step)
        else:
            w = self.window_of(step)  # the last window that ended at or before `step`
        self._base_window = max(w + 1, self._base_window)
        self._base_step = step
        if window_steps is not None:
            if int(window_steps) <= 0:
                raise ValueError(f"FieldSampler.rebase: window_steps {window_steps} must be > 0")
            self._nw = int(window_steps)
        return self

    @property
    def window_steps(self) -> int:
        """The current window length [steps] (ctx.window_steps until a rebase changes it)."""
        self._require()
        return self._nw

    def continue_after(self, flushed_window: int, step: int) -> FieldSampler:
        """Windows after a lost partial window (`chute restore` of an export without the
        samplers' state): windows up to `flushed_window` (-1: none) are on disk, nothing
        is accumulated, and the next window starts at `step`. Call after prepare."""
        self._require()
        self._restore_marker(int(flushed_window))
        self._acc[:] = 0.0
        self._acc_window, self._acc_n, self._windows = -1, 0, []
        self._base_window = int(flushed_window) + 1
        self._base_step = int(step)
        return self

    def windows_without_fields(self, steps, kinetic_energy) -> xr.Dataset | None:
        """The windows the samplers' state says are on disk (to the last flushed one) as
        fields.nc holds them, with every field NaN (_FillValue): `chute restore` of a
        running point committed as its compact state, without its fields.nc
        (results/README.md, Policy). None when no window was on disk. Call after
        `load_state_dict`; not collective.

        Rebuilt exactly from the state and the time-series rows (`steps` and
        `kinetic_energy`: every sample to the checkpoint, the time-series sampler's state):
        `window`, `window_start`, `window_end` (the layout: windows of the state's length
        from its latest rebase on; before that, windows of ctx.window_steps from
        ctx.start_step, the last one ending at the rebase step), `n_samples` (the rows in
        each window), `kinetic_energy` (their mean, which is the window's value to rounding
        while the number of grains does not change) and `weight` (ctx.total_mass; g = 1).
        A window without a sample was never closed, so never on disk: it is left out.
        Windows before the rebase that do not fit that layout (an earlier rebase: the
        sampling window changed on a resume, or an average dropped after a drift) are
        written with NaN bounds, n_samples 0 and kinetic_energy NaN. The global attribute
        `RESTORED_WITHOUT_FIELDS` lists the windows, as ranges ("0-1"); it is set on this
        sampler too, so its state (the restored checkpoint's) carries it to the resumed
        run's writes.
        """
        self._require()
        last = self._flushed_window
        if last < 0:
            return None
        ctx = self._ctx
        s0, nw0, dt = int(ctx.start_step), int(ctx.window_steps), float(ctx.dt)
        steps = np.asarray(steps, dtype=np.int64)
        ke = np.asarray(kinetic_energy, dtype=float)
        b, base = self._base_window, self._base_step
        before_fits = b == 0 or s0 + (b - 1) * nw0 < base <= s0 + b * nw0
        nan = {key: np.full(self._shape(key), np.nan) for key in netcdf.FIELDS_VARIABLES}
        rows = []
        for w in range(last + 1):
            if w >= b:
                lo, hi = self._window_start_step(w), self._window_start_step(w + 1)
            elif before_fits:
                lo, hi = s0 + w * nw0, (base if w == b - 1 else s0 + (w + 1) * nw0)
            else:
                lo = hi = None
            row = dict(nan, window=w)
            if lo is None:
                row.update(window_start=np.nan, window_end=np.nan, n_samples=0)
            else:
                sel = (steps > lo) & (steps <= hi)
                n = int(sel.sum())
                if n == 0:
                    continue
                row.update(window_start=(lo - s0) * dt, window_end=(hi - s0) * dt, n_samples=n,
                           kinetic_energy=float(ke[sel].mean()), weight=float(ctx.total_mass))
            rows.append(row)
        if not rows:
            return None
        self._attrs[RESTORED_WITHOUT_FIELDS] = _ranges(r["window"] for r in rows)
        return self._dataset(rows)

    def sample(self, snap: Snapshot) -> FieldSampler:
        """Accumulate one sample (collective only when it closes a window)."""
        self._require()
        w = self.window_of(snap.step)
        if w < 0:
            return self
        if self._acc_window >= 0 and w != self._acc_window:
            self._close_window()
        self._acc_window = w
        self._accumulate(snap)
        self._acc_n += 1
        if int(snap.step) == self._window_start_step(w + 1):
            self._close_window()
        return self

    def _accumulate(self, snap: Snapshot) -> None:
        ctx, g, acc = self._ctx, self.grid, self._views
        x = np.asarray(snap.x, dtype=float).reshape(-1, 3)
        v = np.asarray(snap.v, dtype=float).reshape(-1, 3)
        r = np.asarray(snap.radius, dtype=float)
        m = np.asarray(snap.mass, dtype=float)
        if self.stress:
            ch = kernels.chord_sums(g, x[:, 1], x[:, 2], r, v, moments=True)
            acc["chord"] += ch[:kernels.N_CHORD_SUMS]
            acc["moments"] += ch[kernels.N_CHORD_SUMS:]
            c0 = time.process_time()
            self._accumulate_contact_stress(snap, x)
            self.stress_cpu_seconds += time.process_time() - c0
        else:
            acc["chord"] += kernels.chord_sums(g, x[:, 1], x[:, 2], r, v)
            acc["stress_missing"] += 1
        acc["slab_mass"] += kernels.slab_mass_above(g.z, x[:, 2], r, m)
        sc = acc["scalars"]
        sc[0] += m.size
        sc[1] += m.sum()
        sc[2] += 0.5 * np.dot(m, np.einsum("ij,ij->i", v, v))
        if snap.base_contact is not None:
            base = kernels.bin_base_contacts(g, snap.base_contact)
            acc["base"] += base.bins
            sc[3:6] += base.totals
            sc[9] += 1
        if snap.glued_contact is not None:  # a bumpy or rough base carries the rest
            glued = kernels.bin_base_contacts(g, snap.glued_contact)
            acc["base"] += glued.bins
            sc[3:6] += glued.totals
        if snap.wall_contact is not None:
            wall = kernels.bin_wall_contacts(g, snap.wall_contact, ctx.W)
            acc["wall"] += wall.bins
            acc["wall_fz_above"] += wall.fz_above
            sc[6:9] += wall.totals
            sc[10] += 1

    def _accumulate_contact_stress(self, snap: Snapshot, x: np.ndarray) -> None:
        sums = stress.contact_stress_sums(self.grid, snap, x)
        if sums is None:
            self._views["stress_missing"] += 1
        else:
            self._views["contact_stress"] += sums

    def _close_window(self, end_step: int | None = None) -> None:
        ctx = self._ctx
        tot = self._comm.sum(self._acc)
        t = {}
        off = 0
        for key, shape in self._shapes.items():
            n = int(np.prod(shape))
            t[key] = tot[off:off + n].reshape(shape)
            off += n
        n = self._acc_n
        w = self._acc_window
        row = self._fields(t, n)
        end = self._window_start_step(w + 1) if end_step is None else int(end_step)
        s0 = int(ctx.start_step)  # window times count from the measured run's start
        row.update(window=w, window_start=(self._window_start_step(w) - s0) * ctx.dt,
                   window_end=(end - s0) * ctx.dt, n_samples=n)
        self._windows.append(row)
        self._acc[:] = 0.0
        self._acc_n = 0
        self._acc_window = -1

    def _fields(self, t: dict[str, np.ndarray], n: int) -> dict[str, Any]:
        return window_fields(self.grid, self._ctx, t, n, smooth=self._smooth, cos=self._cos,
                             cell_volumes=self._cell_volumes, with_stress=self.stress)

    def flush(self, out_dir: str | Path | None) -> Path | None:
        """Append the completed windows not yet on disk to out_dir/filename (rank 0).

        Collective call. Also rewrites the file when only the attributes (outcome)
        changed. The partial window is not written (it is in `state_dict()`). Resume and
        out_dir None as in TimeSeriesSampler.flush.

        Returns:
            Path or None: the file on rank 0, None on the other ranks or without out_dir.
        """
        self._require()
        if out_dir is None:
            return None
        pending = [row for row in self._windows if row["window"] > self._flushed_window]
        path = self._write(out_dir, self._dataset(pending), len(pending))
        if pending:
            self._marker = int(pending[-1]["window"])
        if not self.keep_windows:
            self._windows = [r for r in self._windows if r["window"] > self._flushed_window]
        return path

    def state_dict(self) -> dict[str, Any]:
        """Partial window sums (Allreduced: collective), pending windows; keys "fs_"."""
        self._require()
        g = self.grid
        d: dict[str, Any] = {
            "fs_grid": np.array([g.ny, g.nz, g.dy, g.dz], dtype=float),
            "fs_acc": self._comm.sum(self._acc),
            "fs_acc_window": self._acc_window,
            "fs_acc_n": self._acc_n,
            "fs_flushed_window": self._flushed_window,
            "fs_base": np.array([self._base_step, self._base_window], dtype=np.int64),
            "fs_nw": np.int64(self._nw),
        }
        if RESTORED_WITHOUT_FIELDS in self._attrs:
            d[f"fs_{RESTORED_WITHOUT_FIELDS}"] = np.str_(self._attrs[RESTORED_WITHOUT_FIELDS])
        pending = [row for row in self._windows if row["window"] > self._flushed_window]
        keys = ("window", "window_start", "window_end") + tuple(netcdf.FIELDS_VARIABLES)
        for key in keys:
            shape = self._shape(key)
            d[f"fs_pending_{key}"] = (np.stack([np.asarray(r[key]) for r in pending])
                                      if pending else np.zeros((0,) + shape))
        return d

    def _shape(self, key: str) -> tuple[int, ...]:
        """Shape of one window's value of `key` (a variable or window coordinate)."""
        size = {"y": self.grid.ny, "z": self.grid.nz}
        return tuple(size[d] for d in ROW_DIMS.get(key, ()))

    def load_state_dict(self, d: dict[str, Any]) -> FieldSampler:
        """Restore `state_dict()` output (rank 0's copy is used). Call after prepare.

        Raises:
            ValueError: the state was taken on a different grid.
        """
        self._require()
        d = self._comm.bcast({k: v for k, v in d.items() if k.startswith("fs_")}
                             if self._comm.rank == 0 else None)
        g = self.grid
        if not np.allclose(np.asarray(d["fs_grid"]), [g.ny, g.nz, g.dy, g.dz]):
            raise ValueError(f"FieldSampler.load_state_dict: saved grid {d['fs_grid']} "
                             f"differs from this run's {[g.ny, g.nz, g.dy, g.dz]}")
        # The saved sums are global: keep them on one rank only, or they count size times.
        saved = np.asarray(d["fs_acc"], dtype=float)
        self._acc[:] = 0.0
        if saved.size == self._acc.size:
            if self._comm.rank == 0:
                self._acc[:] = saved
        else:
            # A state saved before the stress accumulators existed holds the leading
            # blocks only: load them, and mark the partial window's stress as missing.
            head = sum(int(np.prod(self._shapes[k])) for k in
                       ("chord", "base", "wall", "slab_mass", "wall_fz_above", "scalars"))
            if saved.size != head:
                raise ValueError(f"FieldSampler.load_state_dict: saved sums have {saved.size} "
                                 f"values, this sampler {self._acc.size} (or {head} without "
                                 f"the stress)")
            if self._comm.rank == 0:
                self._acc[:head] = saved
                self._views["stress_missing"] += 1
        self._acc_window = int(_scalar(d["fs_acc_window"]))
        self._acc_n = int(_scalar(d["fs_acc_n"]))
        if "fs_base" in d:  # saved before rebase existed: the windows never moved
            self._base_step, self._base_window = (int(v) for v in np.asarray(d["fs_base"]))
        # saved before the length was kept: the run's sampling.window (Simulation fills it in)
        self._nw = int(_scalar(d["fs_nw"])) if "fs_nw" in d else int(self._ctx.window_steps)
        if f"fs_{RESTORED_WITHOUT_FIELDS}" in d:  # the windows `chute restore` left without fields
            self._attrs[RESTORED_WITHOUT_FIELDS] = str(_scalar(d[f"fs_{RESTORED_WITHOUT_FIELDS}"]))
        flushed = int(_scalar(d["fs_flushed_window"]))
        keys = ("window", "window_start", "window_end") + tuple(netcdf.FIELDS_VARIABLES)
        n_pending = len(np.asarray(d["fs_pending_window"]))
        self._windows = []
        for i in range(n_pending):
            row = {}
            for key in keys:
                if f"fs_pending_{key}" not in d:      # saved before the variable existed
                    row[key] = np.full(self._shape(key), np.nan)
                    continue
                val = np.asarray(d[f"fs_pending_{key}"])[i]
                row[key] = val.item() if val.ndim == 0 else val.copy()
            self._windows.append(row)
        self._restore_marker(flushed)
        return self

    def complete_state(self, d: dict[str, Any], *, window_steps: int | None) -> dict[str, Any]:
        """A state saved before the window length was kept ("fs_nw") gets the length the
        saved run used (`window_steps`, from its scene.toml)."""
        if "fs_nw" not in d and window_steps is not None:
            d["fs_nw"] = window_steps
        return d

    # -- results ------------------------------------------------------------------------

    @property
    def n_windows(self) -> int:
        """Number of completed windows held in memory."""
        self._require()
        return len(self._windows)

    def to_dataset(self) -> xr.Dataset:
        """The completed windows held in memory as the fields.nc Dataset."""
        self._require()
        return self._dataset(self._windows)

    def _dataset(self, rows: list[dict[str, Any]]) -> xr.Dataset:
        g = self.grid
        data = {}
        for key in netcdf.FIELDS_VARIABLES:
            dtype = np.int64 if key == "n_samples" else np.float64
            arr = (np.stack([np.asarray(r[key], dtype=dtype) for r in rows]) if rows
                   else np.zeros((0,) + self._shape(key), dtype=dtype))
            data[key] = (("window",) + ROW_DIMS.get(key, ()), arr)
        coords = {
            "window": ("window", np.array([r["window"] for r in rows], dtype=np.int64)),
            "window_start": ("window", np.array([r["window_start"] for r in rows], float)),
            "window_end": ("window", np.array([r["window_end"] for r in rows], float)),
            "y": ("y", g.y), "z": ("z", g.z),
        }
        ds = xr.Dataset(data, coords=coords,
                        attrs=self._global_attrs())
        return netcdf.annotate(netcdf.cf_order(ds), netcdf.FIELDS_VARIABLES)


def _ranges(idx) -> str:
    """'0-9, 12' for window indices [0, ..., 9, 12] (as study.workflow.lean writes them)."""
    idx = sorted(int(i) for i in idx)
    out, i = [], 0
    while i < len(idx):
        j = i
        while j + 1 < len(idx) and idx[j + 1] == idx[j] + 1:
            j += 1
        out.append(f"{idx[i]}" if i == j else f"{idx[i]}-{idx[j]}")
        i = j + 1
    return ", ".join(out)
