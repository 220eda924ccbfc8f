"""A sweep's results in a form small enough to commit (`chute sweep --collect DIR --export OUT`).

Long campaigns run outside the checkout (their restarts are ~10 MB per state point and
per checkpoint); what they produced is safe only once committed. `export_sweep` writes,
for every point of a sweep directory, what a reader of the results and a user who wants
to continue or start from them need:

- `scene.toml`, `run_info.json` (cost), `complete.json` (outcome) and, in a point started
  from another sweep, `start_source.json` (where it started; `started_from.txt` for a run
  given `--start-from`), its start relative to a tree (`rundir.StartRef.portable`: never
  an absolute path; a start outside both trees keeps its file name only);
- `timeseries.nc` and `fields.nc` with their data variables as float32, zlib-compressed
  (coordinates keep their type): the schema of docs/output-format.md, so `chute report`,
  `chute figures` and `analysis` read the export as they read a run;
- `state.npz`, the compact state (`study.engine.state`) of the newest checkpoint, which
  `chute run --start-from` accepts, `state.json`, that checkpoint's record (time,
  step, CPU seconds), and, for a running point, `sampler_state.npz`, the samplers' state
  there (rows, window in progress), with which `chute restore` (`study.workflow.restore`)
  rebuilds a lost run directory that `--resume` continues exactly. A complete point has
  none (results/README.md, Policy): its rows are all in `timeseries.nc`, every window it
  averaged is closed, and a part-window after its last one was never averaged; `chute
  restore` rebuilds its samplers from the netCDF files;
- `OUT/status.md`, one line per point: where it stands; its header names the sweep in
  its runs directory (`runs:SWEEP`), never by the machine's path.

Nothing is written for a point that has no run yet. An export is idempotent: running it
again replaces each point's files with the newest ones, except the state files of a point
whose exported state is already of its newest step (complete, or not run since), which
stay byte for byte as they were.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from .. import files
from ..console import say
from ..engine import netcdf
from ..rundir import RunDir, StartRef, SweepDir, finished_outcome, read_started_from

#: files copied as they are (the provenance files in their portable form)
COPIED = (RunDir.SCENE, RunDir.RUN_INFO, RunDir.COMPLETE, RunDir.START_SOURCE, RunDir.STARTED_FROM)
#: where a point started, written relative to a tree (`rundir.StartRef.portable`)
PROVENANCE = (RunDir.START_SOURCE, RunDir.STARTED_FROM)
#: the samplers' state of the newest checkpoint (`chute restore` continues from it)
SAMPLER_STATE = RunDir.SAMPLER_STATE
#: netCDF outputs rewritten as float32 + zlib
COMPRESSED = RunDir.OUTPUTS
STATUS_FILE = SweepDir.STATUS


def compact_netcdf(src: Path, dst: Path, *, complevel: int = 4) -> Path:
    """Rewrite a chute netCDF file with float32, zlib-compressed data variables.

    Coordinates keep their type (float64 times stay exact). Values are rounded to float32
    (7 significant digits), well below the statistical errors of any averaged quantity.
    """
    ds = netcdf.cf_order(netcdf.read(src))
    enc = netcdf.cf_encoding(ds)
    for name, var in ds.data_vars.items():
        e = enc.setdefault(name, {})
        if var.dtype.kind == "f":
            e["dtype"] = "float32"
        if var.ndim:
            e.update(zlib=True, complevel=complevel, shuffle=True)
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = files.tmp_path(dst)
    try:
        ds.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=enc)
        files.finish(tmp, "export")
        files.publish(tmp, dst)
    except OSError as exc:  # e.g. a full disk; the netCDF library names no file
        raise files.naming(exc, dst) from None
    finally:
        if tmp.exists():
            tmp.unlink()
    return dst


def _copy(src: Path, dst: Path) -> None:
    """shutil.copy2, durably and atomically (an interrupted export leaves no half file)."""
    files.atomic_write_bytes(dst, src.read_bytes(), site="export")
    shutil.copystat(src, dst)


#: keys of a checkpoint record that describe the run directory's own files (sizes,
#: checksums, the outputs' rows): not exported (state.json describes the state)
LOCAL_KEYS = ("files", "outputs", "_record")


def _export_provenance(src: Path, dst: Path, name: str) -> None:
    """`name` (start_source.json or started_from.txt) of run `src` into `dst` with its
    start relative to a tree (`StartRef.portable`): an absolute path (a run started before
    the relative form, or from a file outside both trees) is never exported; a start
    outside both trees keeps only its file name, flagged outside."""
    here = src.resolve()
    if name == RunDir.STARTED_FROM:
        ref = read_started_from(src)
        if ref is None:
            _copy(src / name, dst / name)
            return
        files.atomic_write_text(dst / name, ref.portable(here).text() + "\n")
        return
    rec = RunDir(src).read(name)
    if rec is None or "directory" not in rec:
        _copy(src / name, dst / name)
        return
    ref = StartRef.from_record(rec).portable(here)
    rest = {k: v for k, v in rec.items() if k not in ("directory", "root", "outside")}
    RunDir(dst).write(name, {**ref.fields(), **rest})


def public_record(rec: dict) -> dict:
    """A checkpoint record as state.json keeps it: file names relative, no local keys."""
    out = {k: v for k, v in rec.items() if k not in LOCAL_KEYS}
    for key in ("restart", "sampler"):
        if out.get(key):
            out[key] = Path(out[key]).name
    return out


def check_point(src: Path) -> None:
    """Read what `export_point` will export from run directory `src`, raising
    DamagedFile (or SceneError) for a damaged file before anything is written."""
    from ..engine.checkpoints import records, select
    from ..scene import load_scene

    src = Path(src)
    run = RunDir(src)
    if not run.scene.is_file():
        return
    load_scene(run.scene)
    for name in COMPRESSED:
        if (src / name).is_file():
            netcdf.read(src / name)
    if records(src):
        rec = select(src, read_only=True, say=lambda _line: None)
        if rec.get("sampler"):
            files.load_npz(rec["sampler"], "samplers' state")


def export_point(src: Path, dst: Path) -> dict[str, Any]:
    """Export one run directory `src` into `dst`; returns its status row."""
    from ..scene import load_scene
    from ..engine.state import compact_from_restart, newest_restart

    src, dst = Path(src), Path(dst)
    from ..engine.checkpoints import latest_checkpoint

    run, out = RunDir(src), RunDir(dst)
    row: dict[str, Any] = {"name": src.name, "files": []}
    ck = latest_checkpoint(src)  # the newest record (its files are checked below)
    done = run.completion()
    if not run.scene.is_file() or (ck is None and done is None):
        row["state"] = "not started"
        return row
    dst.mkdir(parents=True, exist_ok=True)
    files.remove_stale(dst)  # left by an export that was killed
    # a state exported before at the same step stays as it is: a complete point, or one
    # that has not run since (a run directory rebuilt by `chute restore` gives the same
    # grains, but its rebuilt box and samplers' x reference differ in the last digits, and
    # a rewritten npz is new bytes to commit)
    before = out.read(RunDir.STATE_RECORD) if out.state.is_file() else None
    if done is not None:
        final = before is not None and out.completion() == done
    else:
        final = before is not None and ck is not None and before.get("step") == ck.get("step")
    for name in COPIED:
        if (src / name).is_file():
            if name in PROVENANCE:
                _export_provenance(src, dst, name)
            else:
                _copy(src / name, dst / name)
            row["files"].append(name)
    _add_fidelity(dst)
    for name in COMPRESSED:
        if (src / name).is_file():
            compact_netcdf(src / name, dst / name)
            row["files"].append(name)
    if done is not None and out.sampler_state.is_file():
        # a complete point commits no samplers' state (an export of it while it ran did)
        out.sampler_state.unlink()
    if final:
        # an export killed between state.json and sampler_state.npz left the state without
        # the samplers' state of the same checkpoint (state.json names it): write it now
        if done is None and not out.sampler_state.is_file() and before.get("sampler"):
            _export_sampler_state(src, before, out.sampler_state)
        row["files"] += ([RunDir.STATE, RunDir.STATE_RECORD]
                         + ([SAMPLER_STATE] if out.sampler_state.is_file() else []))
    elif ck is not None:
        # the newest intact checkpoint (a damaged newer one is passed over, saying so)
        restart, ck = newest_restart(src, say=say)
        ck = public_record(ck)
        compact_from_restart(restart, load_scene(run.scene), out.state,
                             time=ck.get("time"), step=ck.get("step"), site="export")
        out.write(RunDir.STATE_RECORD, ck, site="export")
        row["files"] += [RunDir.STATE, RunDir.STATE_RECORD]
        if done is None and _export_sampler_state(src, ck, out.sampler_state):
            row["files"].append(SAMPLER_STATE)
    info = run.read(RunDir.RUN_INFO) or {}
    row["state"] = "complete" if done else ("partial" if ck else "not started")
    row["time"] = (done or ck or {}).get("time")
    row["outcome"] = (done or ck or {}).get("outcome")
    row["cpu_seconds"] = info.get("cpu_seconds")
    row["kinetic_energy"] = _last_kinetic_energy(run.timeseries)
    if not done:
        row["drift"] = steady_note(ck) or drift_note(src)
    return row


def steady_note(ck: dict[str, Any] | None) -> str | None:
    """For a checkpoint taken after the run found its steady state (`steady_at` set by
    the until = "steady" loop): "steady since t = 833.3 (drift test); averaging to
    t = 1333.3"; None before (or without a checkpoint)."""
    at = (ck or {}).get("steady_at")
    if at is None:
        return None
    note = f"steady since t = {at:g} (drift test)"
    end, step, time = ck.get("steady_end_step"), ck.get("step"), ck.get("time")
    if end is not None and step and time is not None:
        note += f"; averaging to t = {end * (time / step):.6g}"
    return note


def _add_fidelity(dst: Path) -> None:
    """`fidelity_level` and `fidelity_note` of run_info.json from its scene
    (`simulation.fidelity_info`) under today's inputs/fidelity/rules.toml: added to a run
    written before it recorded them, and brought up to date when the rules have changed
    since the run printed its note (a new steady ladder, a moved class boundary), the
    note it printed then kept as `fidelity_note_at_run`; the report quotes the note."""
    from ..scene import load_scene
    from ..engine.simulation import fidelity_info

    out = RunDir(dst)
    info = out.read(RunDir.RUN_INFO)
    if info is None or not out.scene.is_file():
        return
    now = fidelity_info(load_scene(out.scene))
    if all(info.get(k) == v for k, v in now.items()):
        return
    if "fidelity_note" in info and info["fidelity_note"] != now["fidelity_note"]:
        now = {"fidelity_note_at_run": info.get("fidelity_note_at_run", info["fidelity_note"]), **now}
    out.update_info(now, site="export")


def _export_sampler_state(src: Path, ck: dict, out: Path) -> bool:
    """The samplers' state of the checkpoint `ck` (compressed), so that `chute restore`
    continues the window in progress; False (and no file) if the checkpoint has none."""
    name = ck.get("sampler")
    path = RunDir(src).checkpoints / Path(name).name if name else None
    if path is None or not path.is_file():
        if out.exists():
            out.unlink()
        return False
    arrays = files.load_npz(path, "samplers' state")
    # the partial window's sums (4.4 MB for the paper's grid) as float32, like the
    # exported fields: 7 digits, far below the statistical error of a window's mean
    arrays = {k: v.astype(np.float32) if k.endswith(":fs_acc") else v for k, v in arrays.items()}
    files.atomic_savez(out, arrays, compressed=True, site="export")
    return True


def _last_kinetic_energy(path: Path) -> tuple[float, float] | None:
    """(time, mean KE per grain) over the last 10 sqrt(D/g) of a time series, or None."""
    if not path.is_file():
        return None
    ds = netcdf.read(path)
    if "kinetic_energy" not in ds or ds["kinetic_energy"].size == 0:
        return None
    ke = ds["kinetic_energy"]
    dim = ke.dims[0]
    t = np.asarray(ds[dim].values, dtype=float)
    sel = t >= t[-1] - 10.0
    return float(t[-1]), float(np.asarray(ke.values)[sel].mean())


def drift_note(run_dir: Path) -> str | None:
    """The steady-state test (`study.workflow.steady.drift_test` over the scene's run.steady_span) on
    the run's kinetic energy as it stands, in words, e.g. "drift over the last 200: +4.1 %
    (3.2 sigma): not steady yet (needs |drift| <= 5 % and <= 3 sigma)"; None without data."""
    from . import steady
    from ..scene import load_scene

    run = RunDir(run_dir)
    path = run.timeseries
    if not path.is_file() or not run.scene.is_file():
        return None
    try:
        scene = load_scene(run.scene)
        span = float(scene.run.steady_span)
    except Exception:  # noqa: BLE001 - an unreadable scene: no note
        return None
    ds = netcdf.read(path)
    if "kinetic_energy" not in ds or ds["kinetic_energy"].size == 0:
        return None
    t = np.asarray(ds[ds["kinetic_energy"].dims[0]].values, dtype=float)
    ke = np.asarray(ds["kinetic_energy"].values, dtype=float)
    r = steady.drift_test(t, ke, span=span)
    if not r.enough:
        return f"drift test needs {span:g} of series (has {t[-1] - t[0]:.0f})"
    rel = r.drift / abs(r.mean) if r.mean else float("nan")
    averaging = _averaging(run, scene.dt)
    if averaging is not None:
        verdict = f"averaging since t = {averaging[0]:g}, to t = {averaging[1]:g}"
    elif r.steady:
        verdict = "passes"
    elif steady.persistently_oscillating(t, ke, span=span):
        verdict = "oscillating about a level with no drift: the next check averages it"
    else:
        lo, hi = r.rel_std_halves
        verdict = (f"not steady yet (needs |drift| <= {steady.DRIFT_REL_TOL:.0%} and <= "
                   f"{steady.DRIFT_K:g} sigma, or block scatter > "
                   f"{steady.OSCILLATION_REL_STD:.0%} in both halves with no drift: "
                   f"{lo:.0%}, {hi:.0%})")
    return (f"drift over the last {span:g}: {rel:+.1%} ({abs(r.t):.1f} sigma) of "
            f"{r.mean:.3g}: {verdict}")


def _averaging(run: RunDir, dt: float) -> tuple[float, float] | None:
    """(start, end) time of the average the run's newest checkpoint is recording, or None
    (`dt`: the scene's time step, to turn the end step into a time)."""
    try:
        rec = run.latest_record() or {}
        if rec.get("steady_at") is None or rec.get("steady_end_step") is None:
            return None
        return float(rec["steady_at"]), float(rec["steady_end_step"]) * float(dt)
    except (OSError, ValueError, KeyError, TypeError):
        return None


def status_table(rows: list[dict[str, Any]]) -> str:
    """The markdown table of status.md."""
    lines = ["| point | state | t reached [sqrt(D/g)] | outcome | KE per grain, last 10 [m g D] "
             "| steady-state test | CPU-s | files |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        t = "" if r.get("time") is None else f"{r['time']:g}"
        ke = r.get("kinetic_energy")
        ke = "" if ke is None else f"{ke[1]:.3g} (to t = {ke[0]:g})"
        cpu = "" if r.get("cpu_seconds") is None else f"{r['cpu_seconds']:,.0f}"
        outcome = (finished_outcome(r.get("outcome")) if r["state"] == "complete"
                   else r.get("outcome") or "")
        lines.append(f"| `{r['name']}` | {r['state']} | {t} | {outcome} | {ke} "
                     f"| {r.get('drift') or ''} | {cpu} | {', '.join(r.get('files', []))} |")
    return "\n".join(lines) + "\n"


def export_sweep(root: Path, out: Path, names: list[str]) -> list[dict[str, Any]]:
    """Export every point `names` of sweep directory `root` into `out` (see module doc)."""
    root, out = Path(root), Path(out)
    if root.resolve() == out.resolve():
        raise ValueError(f"--export {out}: the export directory must differ from the sweep's")
    for n in names:  # a damaged file stops the export before anything is written
        check_point(root / n)
    out.mkdir(parents=True, exist_ok=True)
    files.remove_stale(out)
    rows = [export_point(root / n, out / n) for n in names]
    kept = [r["name"] for r in rows if r["state"] != "not started"]
    SweepDir(out).write_points(kept, site="export")
    files.atomic_write_text(SweepDir(out).status,
        f"# Status of the sweep exported from `runs:{root.resolve().name}`\n\n"
        f"Written by `chute sweep --collect DIR --export OUT`; `{RunDir.STATE}` is each point's "
        "newest checkpoint as a compact state (`chute run --start-from`).\n\n"
        + status_table(rows), site="export")
    return rows
