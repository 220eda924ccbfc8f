"""Rebuild run directories from their committed export (`chute restore EXPORT --out DIR`).

A campaign runs outside the checkout and what it produced is safe only once exported
(`study.workflow.export`): per point `scene.toml`, `timeseries.nc`, `fields.nc` (float32),
`state.npz` (the newest checkpoint as a compact state), `state.json` (its record) and
`sampler_state.npz` (the samplers' state at that checkpoint). When the run directory
is lost, `restore_point` makes a new one that `chute run --resume` (and a `chute sweep`
over it) continues as if it were the lost run at its last exported checkpoint:

- the same step and clock (time = step x dt goes on from the exported time), the
  CPU and wall seconds so far, the outcome and the steady-state detection;
- every time-series row and every closed window (on disk as float64 again, with the
  values of the float32 export), and, with `sampler_state.npz`, the window in progress
  (its sums rounded to float32 in the export);
- `distance` continues (the compact state is wrapped into the box: its reference is
  moved by the grains' mean x, `TimeSeriesSampler.reanchor_distance`).

What differs from the lost run: the contact histories (tangential springs) start from
zero and rebuild within one contact time, so the trajectory is not the lost run's to
the bit; float32 rounding of the exported velocities (7 digits). An export written
before `sampler_state.npz` existed restores with its rows and closed windows, but the
window in progress is lost: the windows restart at the restored step (`restored.json`
says so); a point whose steady-state window was in progress refuses that (it would
average less than its window). A complete point restores the same way: it commits no
`sampler_state.npz` (results/README.md, Policy), since its rows are all in
timeseries.nc and every window it averaged is closed; only a part-window after its last
window, which no result reads, is not restored.

A running point committed as its compact state only (results/README.md, Policy: no
timeseries.nc, no fields.nc) restores too: timeseries.nc is rewritten from the rows of
`sampler_state.npz`, and fields.nc holds the windows closed before the export with
their fields NaN and the global attribute `restored_without_fields` naming them (their
bounds, n_samples, kinetic_energy and weight are rebuilt: `_rebuild_outputs`); the
resumed run appends its windows after them.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from .. import files
from ..engine import checkpoints, netcdf
from ..engine.samplers.fields import RESTORED_WITHOUT_FIELDS
from ..errors import SceneError
from ..rundir import RunDir, SweepDir
from .export import COMPRESSED, COPIED, SAMPLER_STATE, public_record

#: provenance of a restored run directory
RESTORED = RunDir.RESTORED


def _holds_run(d: Path) -> bool:
    """A run directory already there: a checkpoint record or a finished run."""
    run = RunDir(d)
    return run.latest.is_file() or run.is_complete()


def _widened(src: Path):
    """A float32 export file back as float64 data (the schema a live run appends to)."""
    ds = netcdf.read(src).load()
    for name, var in ds.data_vars.items():
        if var.dtype == np.float32:
            ds[name] = var.astype(np.float64)
    return ds


def _is_averaged(path: Path) -> bool:
    """Whether fields.nc `path` is in the averaged form (study.workflow.lean); False when
    the netCDF library cannot read it (`_widened` then names it as damaged)."""
    from .lean import is_averaged

    try:
        return is_averaged(path)
    except Exception as exc:  # noqa: BLE001 - the library's errors only
        if not files.is_netcdf_error(exc):
            raise
        return False


def _load_point(src: Path) -> dict[str, Any]:
    """Everything `restore_point` needs from export point `src`, read and checked before
    anything is written: SceneError or DamagedFile naming a missing or damaged file."""
    from ..errors import DamagedFile
    from ..scene import load_scene
    from ..engine.state import load_state

    run = RunDir(src)
    for name in (RunDir.SCENE, RunDir.STATE, RunDir.STATE_RECORD):
        if not (src / name).is_file():
            raise SceneError(f"chute restore: {src} has no {name}: restore from a point of a "
                             f"`chute sweep --collect DIR --export OUT` directory")
    if run.fields.is_file() and _is_averaged(run.fields):
        raise SceneError(f"chute restore: {run.fields} is in the averaged form (results/README.md): one "
                         f"average, no windows a resumed run could append to. Start a new run from "
                         f"its state instead: chute run {run.scene} --start-from {run.state}")
    record = run.read_checked(RunDir.STATE_RECORD)
    if not isinstance(record, dict) or "step" not in record or "time" not in record:
        raise DamagedFile(run.state_record, "not a checkpoint record (no step or time)")
    scene = load_scene(run.scene)
    try:
        state = load_state(run.state)
    except ValueError as exc:
        raise DamagedFile(run.state, str(exc).replace(f"{run.state} ", "", 1)) from None
    saved = (files.load_npz(run.sampler_state, "samplers' state")
             if run.sampler_state.is_file() else None)
    if saved is None and not (src / RunDir.TIMESERIES).is_file():
        raise SceneError(f"chute restore: {src} has neither {RunDir.TIMESERIES} nor {SAMPLER_STATE}: "
                         f"its time series cannot be rebuilt. Start a new run from its state "
                         f"instead: chute run {run.scene} --start-from {run.state}")
    outputs = {name: _widened(src / name) for name in COMPRESSED if (src / name).is_file()}
    return {"record": record, "scene": scene, "state": state, "saved": saved, "outputs": outputs}


def restore_point(src: str | Path, dst: str | Path) -> dict[str, Any]:
    """Make run directory `dst` from export point `src`; returns the `restored.json` record.

    Raises:
        SceneError: `src` is not an export point with a state, or `dst` already holds a
            run, or a steady-state window in progress cannot be restored.
    """
    from ..engine.build import FLOWING
    from ..engine.simulation import Simulation, sampler_state_of, samplers_state

    src, dst = Path(src), Path(dst)
    source, run = RunDir(src), RunDir(dst)
    if _holds_run(dst):
        raise SceneError(f"chute restore: {dst} already holds a run; continue it with "
                         f"`chute run --resume`, or restore into another directory")
    point = _load_point(src)
    record, scene, state, saved = point["record"], point["scene"], point["state"], point["saved"]
    step = int(record["step"])
    exact = saved is not None
    if not exact and record.get("steady_at") is not None and not source.is_complete():
        raise SceneError(f"chute restore: {src} was averaging its steady-state window at "
                         f"t = {record['time']:g} and its export has no {SAMPLER_STATE} (exported "
                         f"before chute-study kept it): the window in progress cannot be restored. "
                         f"Start a new run from its state instead: chute run {source.scene} "
                         f"--start-from {source.state}")
    if int(state["step"]) != step:
        raise SceneError(f"chute restore: {source.state} is at step {int(state['step'])} but "
                         f"{RunDir.STATE_RECORD} says {step}: re-export the point")
    mean_x = float(np.mean(np.asarray(state["x"])[np.asarray(state["type"]) == FLOWING, 0]))

    ck = run.checkpoints
    ck.mkdir(parents=True, exist_ok=True)
    for name in COPIED:
        if (src / name).is_file():
            files.atomic_write_bytes(dst / name, (src / name).read_bytes())
            shutil.copystat(src / name, dst / name)
    for name, ds in point["outputs"].items():
        netcdf.write_atomic(ds, dst / name)

    with Simulation(scene, out_dir=None, start_from=source.state, progress=False) as sim:
        sim.command(f"reset_timestep {step}")
        sim.step = step
        ts, fs = sim.samplers
        if exact:
            for i, smp in enumerate(sim.samplers):
                smp.load_state_dict(sampler_state_of(saved, i))
            rebuilt = _rebuild_outputs(record, point["outputs"], ts, fs, dst)
        else:
            ts.load_rows(point["outputs"][RunDir.TIMESERIES], through_step=step)
            flushed = -1
            if RunDir.FIELDS in point["outputs"]:
                windows = point["outputs"][RunDir.FIELDS]["window"].values
                flushed = int(windows.max()) if windows.size else -1
            fs.continue_after(flushed, step)
        ts.reanchor_distance(mean_x)
        out = samplers_state(sim.samplers)
        outputs = {}
        for smp in sim.samplers:
            name, exp = smp.output_record()
            outputs[name] = {**exp, "size": (dst / name).stat().st_size if (dst / name).is_file() else None}
        restart, sampler = RunDir.checkpoint_names(str(step))
        tmp = ck / f".{restart}.tmp"
        sim.command(f"write_restart {tmp}")
    files.finish(tmp, "restart")
    files.publish(tmp, ck / restart)
    files.atomic_savez(ck / sampler, out, site="sampler")
    rec = dict(public_record(record), restart=restart, sampler=sampler,
               files={restart: files.digest(ck / restart), sampler: files.digest(ck / sampler)},
               outputs=outputs)
    checkpoints.write_record(dst, rec)
    info = {"from": str(src.resolve()), "time": record.get("time"), "step": step,
            "samplers": "exact" if exact else
            (f"rebuilt from the export's netCDF files: a complete point commits no "
             f"{SAMPLER_STATE} (results/README.md, Policy); every window it averaged is "
             f"closed, the windows restart at this step and a part-window after its last "
             f"one, never averaged, is not restored") if source.is_complete() else
            f"rebuilt from the export's netCDF files (no {SAMPLER_STATE}): the window in "
            f"progress was lost and the windows restart at this step",
            "contact_histories": "rebuilt (start from zero)"}
    if exact and rebuilt:
        info["outputs"] = rebuilt
    run.write(RunDir.RESTORED, info)
    return info


def _rebuild_outputs(record: dict, outputs: dict, ts, fs, dst: Path) -> dict[str, str]:
    """Write the outputs a compact-only point (results/README.md: a running point commits
    its compact state, not its netCDF files) lacks, from the samplers' state just loaded:
    timeseries.nc from its rows (all of them, float64 as the run wrote them), fields.nc
    with the windows closed before the export, their fields NaN
    (`FieldSampler.windows_without_fields`), so that the checkpoint's check of the
    windows it expects on disk passes and the resumed run appends the next ones.
    Returns what was rebuilt, by file name, in words (for `restored.json`)."""
    steady_at = record.get("steady_at")
    attrs = {"outcome": record.get("outcome", "running"),
             "steady_since": -1.0 if steady_at is None else float(steady_at)}
    done = {}
    if RunDir.TIMESERIES not in outputs:
        ts.set_attrs(attrs)
        ts.rewrite_output()
        ts.flush(dst)
        done[RunDir.TIMESERIES] = (f"rebuilt from the rows of {SAMPLER_STATE} (every sample to "
                                   f"the checkpoint)")
    if RunDir.FIELDS not in outputs:
        rows = ts.state_dict()
        fs.set_attrs(attrs)
        ds = fs.windows_without_fields(rows["ts_step"], rows["ts_kinetic_energy"])
        if ds is not None:
            netcdf.write_atomic(ds, dst / RunDir.FIELDS)
            which = ds.attrs[RESTORED_WITHOUT_FIELDS]
            done[RunDir.FIELDS] = (
                f"windows {which} were closed before the export, which kept no {RunDir.FIELDS}: "
                f"their fields are NaN (global attribute {RESTORED_WITHOUT_FIELDS}); "
                f"window bounds, n_samples, kinetic_energy (the mean of their time-series "
                f"rows) and weight rebuilt from {SAMPLER_STATE} and the state")
    return done


def restore_sweep(src: str | Path, dst: str | Path) -> list[tuple[str, str]]:
    """Restore every point of export `src` that has a state into `dst/POINT`; points
    already in `dst` are kept. Returns (point, what was done) pairs."""
    src, dst = Path(src), Path(dst)
    if not src.is_dir():
        raise SceneError(f"chute restore: no export directory {src}")
    points = sorted(p for p in src.iterdir() if p.is_dir() and RunDir(p).state.is_file())
    if not points:
        raise SceneError(f"chute restore: {src} holds no exported point (no */{RunDir.STATE})")
    for p in points:  # a damaged point stops the restore before anything is written
        if not _holds_run(dst / p.name):
            _load_point(p)
    dst.mkdir(parents=True, exist_ok=True)
    done = []
    for p in points:
        d = dst / p.name
        if _holds_run(d):
            done.append((p.name, "kept: already holds a run"))
            continue
        info = restore_point(p, d)
        done.append((p.name, f"restored at t = {float(info['time']):g}"))
    listed, there = SweepDir(src).points, SweepDir(dst).points
    if listed.is_file() and not there.is_file():
        files.atomic_write_bytes(there, listed.read_bytes())
    return done


def is_export_point(path: str | Path) -> bool:
    run = RunDir(path)
    return run.state.is_file() and run.state_record.is_file()
