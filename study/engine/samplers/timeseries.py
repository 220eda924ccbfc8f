"""The scalar time series of a run (timeseries.nc): one row per sample.

Owns: `TimeSeriesSampler` (registered as "timeseries"), the rows the steady-state
detector reads (`kinetic_energy_series`) and that `chute restore` reloads (`load_rows`).

Must not import: study.workflow, analysis, lammps.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .. import kernels, netcdf
from ...rundir import RunDir
from ..snapshot import SamplingContext, Snapshot
from .base import FileSampler, _scalar, register_sampler


@register_sampler("timeseries")
class TimeSeriesSampler(FileSampler):
    """Scalar time series of timeseries.nc (one row per sample).

    Rows: t [sqrt(D/g)], step, kinetic_energy = sum m v^2/2 / N and rotational_energy =
    sum I w^2/2 / N with I = 2/5 m r^2 (solid spheres) [m g D]; velocity_x/y/z = the
    number mean of the grain velocities [sqrt(g D)]; distance = the time integral of
    velocity_x since the first sample (trapezoids between samples) [D], the grains' mean
    displacement along x: not the mean of x + image_x L, because LAMMPS's image flags have
    10 bits here and wrap after 511 box lengths (10,220 D in the paper's 20 D box), and a
    compact state has none; max_overlap = the largest
    grain/grain (owned/owned and owned/ghost pairs) or grain/wall (flat base if the
    snapshot has base_contact, side walls if ctx.side_walls) overlap, 0 if none [D];
    n_base_contacts, n_wall_contacts = grains with the contact flag set;
    wall_normal_force, wall_shear_force_x, wall_shear_force_z = the forces of the grains
    on both side walls in this sample (`kernels.wall_force_totals`, the sums fields.nc
    averages per window into its wall forces and wall_friction) [m g], NaN with periodic
    y: the fast series whose correlation gives mu_w's own statistical inefficiency
    (`analysis.stats.wall_friction_inefficiency`), where the kinetic energy's would
    overstate mu_w's error (bench/results/mu-w-inefficiency.txt). A state or file written before
    these columns existed loads with NaN in their rows (`netcdf.TIMESERIES_ADDED`).

    All rows are kept in memory (a few floats per sample) and in `state_dict()`, so a
    resumed run has the whole history for `to_dataset()` and the steady-state detector.

    Args:
        filename (str): file name in the output directory.
        overlaps (bool): compute max_overlap (a cKDTree per sample; NaN when off).
    """

    can_rewrite = True

    def __init__(self, *, filename: str = RunDir.TIMESERIES, overlaps: bool = True):
        self.filename = filename
        self.overlaps = overlaps
        self._ctx: SamplingContext | None = None

    @classmethod
    def from_config(cls, cfg=None) -> TimeSeriesSampler:
        """Options read from a sampling config: timeseries_file, overlaps."""
        return cls(filename=getattr(cfg, "timeseries_file", RunDir.TIMESERIES),
                   overlaps=bool(getattr(cfg, "overlaps", True)))

    # -- life cycle ---------------------------------------------------------------------

    def prepare(self, ctx: SamplingContext) -> TimeSeriesSampler:
        """Bind to a run (collective). Resets all rows."""
        self._bind(ctx)
        self._rows: dict[str, list] = {k: [] for k in self._columns()}
        self._x0: float | None = None
        self._n_written = 0          # rows of self._rows already in the file
        return self

    @staticmethod
    def _columns() -> tuple[str, ...]:
        return (netcdf.TIME, "step") + tuple(netcdf.TIMESERIES_VARIABLES)

    def sample(self, snap: Snapshot) -> TimeSeriesSampler:
        """Add one row (collective: one Allreduce of 11 numbers and one max)."""
        ctx = self._require()
        v = np.asarray(snap.v, dtype=float).reshape(-1, 3)
        omega = np.asarray(snap.omega, dtype=float).reshape(-1, 3)
        m = np.asarray(snap.mass, dtype=float)
        r = np.asarray(snap.radius, dtype=float)
        x = np.asarray(snap.x, dtype=float).reshape(-1, 3)
        local = np.array([
            m.size,
            0.5 * np.dot(m, np.einsum("ij,ij->i", v, v)),
            0.5 * np.dot(0.4 * m * r * r, np.einsum("ij,ij->i", omega, omega)),
            *v.sum(axis=0),
            _n_touching(snap.base_contact),
            _n_touching(snap.wall_contact),
            *kernels.wall_force_totals(snap.wall_contact, ctx.W),
        ])
        tot = self._comm.sum(local)
        if self.overlaps:
            pair = snap.pair_overlap
            if pair is None:  # not reported by the pair style: search the pairs
                pair = kernels.max_pair_overlap(snap.x_ghost, snap.radius_ghost,
                                                snap.n_local_ghost_owned)
            ov = max(pair, kernels.max_wall_overlap(x, r, base=snap.base_contact is not None,
                                                    W=ctx.W if ctx.side_walls else None))
            ov = self._comm.max(ov)
        else:
            ov = np.nan
        n = tot[0]
        vx = tot[3] / n if n else np.nan
        if self._rows["distance"]:
            t_prev, vx_prev = self._rows[netcdf.TIME][-1], self._rows["velocity_x"][-1]
            distance = self._rows["distance"][-1] + 0.5 * (vx + vx_prev) * (float(snap.time) - t_prev)
        else:
            distance = 0.0
        row = {netcdf.TIME: float(snap.time), "step": int(snap.step),
               "kinetic_energy": tot[1] / n if n else np.nan,
               "rotational_energy": tot[2] / n if n else np.nan,
               "velocity_x": tot[3] / n if n else np.nan,
               "velocity_y": tot[4] / n if n else np.nan,
               "velocity_z": tot[5] / n if n else np.nan,
               "distance": distance, "max_overlap": ov,
               "n_base_contacts": int(round(tot[6])), "n_wall_contacts": int(round(tot[7])),
               **dict(zip(netcdf.TIMESERIES_ADDED,
                          tot[8:11] if ctx.side_walls else (np.nan,) * 3))}
        for key, value in row.items():
            self._rows[key].append(value)
        return self

    def flush(self, out_dir: str | Path | None) -> Path | None:
        """Write the rows not yet on disk to out_dir/filename (rank 0 writes; collective).

        The first write of a fresh run replaces any stale file; the first write after
        `load_state_dict` first truncates the file to the rows that were on disk when the
        state was taken (unless `truncate_outputs` did it), so that no row is duplicated
        or lost. out_dir None (interactive run) writes nothing.

        Returns:
            Path or None: the file on rank 0, None on the other ranks or without out_dir.
        """
        self._require()
        if out_dir is None:
            return None
        n_new = len(self._rows["step"]) - self._n_written
        path = self._write(out_dir, self._dataset(self._n_written), n_new)
        self._n_written = len(self._rows["step"])
        if self._n_written:
            self._marker = int(self._rows["step"][-1])
        return path

    def output_record(self) -> tuple[str, dict[str, Any]]:
        """As `FileSampler.output_record`, with the number of rows on disk (`records`), and
        `rebuild`: every row is in the state, so `rewrite_output` can rewrite the file."""
        name, exp = super().output_record()
        return name, {**exp, "records": int(self._n_written) if exp["last"] >= 0 else 0,
                      "rebuild": True}

    def rewrite_output(self) -> TimeSeriesSampler:
        """After `load_state_dict`, when the file is lost or damaged: the next `flush()`
        writes every row anew (all are in the state). Not collective; call it on every rank."""
        self._require()
        self._n_written = 0
        self._marker, self._resumed, self._fresh = None, False, True
        return self

    def state_dict(self) -> dict[str, Any]:
        """All rows, the x reference and what is on disk; keys start with "ts_"."""
        self._require()
        d: dict[str, Any] = {f"ts_{k}": np.asarray(v) for k, v in self._rows.items()}
        d["ts_x0"] = np.nan if self._x0 is None else self._x0
        d["ts_flushed_step"] = -1 if self._marker is None else self._marker
        return d

    def load_state_dict(self, d: dict[str, Any]) -> TimeSeriesSampler:
        """Restore `state_dict()` output (from rank 0; broadcast here). Call after prepare.

        A state saved before the time column was renamed to `t` (key "ts_time") loads too,
        and one saved before the columns of `netcdf.TIMESERIES_ADDED` existed: NaN rows.
        """
        self._require()
        d = self._comm.bcast({k: v for k, v in d.items() if k.startswith("ts_")}
                             if self._comm.rank == 0 else None)
        legacy = f"ts_{netcdf.LEGACY_TIME}"
        if f"ts_{netcdf.TIME}" not in d and legacy in d:
            d[f"ts_{netcdf.TIME}"] = d.pop(legacy)
        n_rows = len(np.asarray(d[f"ts_{netcdf.TIME}"]))
        for key in self._columns():
            name = f"ts_{key}"
            if name not in d and key in netcdf.TIMESERIES_ADDED:  # a state from before them
                self._rows[key] = [float("nan")] * n_rows
                continue
            self._rows[key] = list(np.asarray(d[name]).tolist())
        x0 = float(_scalar(d["ts_x0"]))
        self._x0 = None if np.isnan(x0) else x0
        flushed = int(_scalar(d["ts_flushed_step"]))
        steps = np.asarray(self._rows["step"], dtype=np.int64)
        self._restore_marker(flushed)
        self._n_written = int((steps <= flushed).sum()) if flushed >= 0 else 0
        return self

    def load_rows(self, ds: xr.Dataset, *, through_step: int) -> TimeSeriesSampler:
        """Take the rows of a timeseries.nc Dataset up to `through_step` as sampled and on
        disk: `chute restore` of an export without the samplers' state. Call after prepare.

        The x reference is left unset; `reanchor_distance` sets it.
        """
        self._require()
        keep = np.asarray(ds["step"].values, dtype=np.int64) <= int(through_step)
        for key in self._columns():
            if key not in ds and key in netcdf.TIMESERIES_ADDED:  # an older file
                self._rows[key] = [float("nan")] * int(keep.sum())
                continue
            self._rows[key] = np.asarray(ds[key].values)[keep].tolist()
        self._x0 = None
        steps = self._rows["step"]
        self._restore_marker(int(steps[-1]) if steps else -1)
        self._n_written = len(steps)
        return self

    def reanchor_distance(self, mean_x: float) -> TimeSeriesSampler:
        """Kept for callers of a restore: `distance` integrates velocity_x from the last
        row, so it continues across any restart by itself; `mean_x` is only recorded."""
        self._require()
        last = self._rows["distance"][-1] if self._rows["distance"] else 0.0
        self._x0 = float(mean_x) - float(last)
        return self

    # -- results ------------------------------------------------------------------------

    def kinetic_energy_series(self) -> tuple[np.ndarray, np.ndarray]:
        """(t [sqrt(D/g)], kinetic_energy per grain [m g D]) of all rows so far.

        Identical on every rank (Allreduced), including the rows before a resume.
        """
        self._require()
        return (np.asarray(self._rows[netcdf.TIME], dtype=float),
                np.asarray(self._rows["kinetic_energy"], dtype=float))

    def wall_force_series(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(t [sqrt(D/g)], wall_normal_force, wall_shear_force_x, wall_shear_force_z [m g])
        of all rows so far: NaN where a sample has none (periodic y, rows from before the
        columns existed). Identical on every rank."""
        self._require()
        return (np.asarray(self._rows[netcdf.TIME], dtype=float),
                *(np.asarray(self._rows[c], dtype=float) for c in netcdf.TIMESERIES_ADDED))

    def to_dataset(self) -> xr.Dataset:
        """All rows so far as the timeseries.nc Dataset."""
        self._require()
        return self._dataset(0)

    def _dataset(self, first: int) -> xr.Dataset:
        rows = {k: v[first:] for k, v in self._rows.items()}
        ints = {"step", "n_base_contacts", "n_wall_contacts"}
        arr = {k: np.asarray(v, dtype=np.int64 if k in ints else np.float64)
               for k, v in rows.items()}
        t = netcdf.TIME
        ds = xr.Dataset(
            {k: (t, arr[k]) for k in netcdf.TIMESERIES_VARIABLES},
            coords={t: (t, arr[t]), "step": (t, arr["step"])},
            attrs=self._global_attrs())
        return netcdf.annotate(ds, netcdf.TIMESERIES_VARIABLES)


def _n_touching(contacts: np.ndarray | None) -> int:
    if contacts is None or len(contacts) == 0:
        return 0
    return int((np.asarray(contacts)[:, 0] > 0.5).sum())

