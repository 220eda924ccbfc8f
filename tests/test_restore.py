"""A run directory rebuilt from its export (`chute restore`) continues the lost run.

The lost run is stopped at a checkpoint mid-window, exported (`study.workflow.export`), deleted,
restored and resumed to the end; it is compared with the same run uninterrupted. Up to
the checkpoint the restored outputs are the lost run's (float32 rounding of the export);
after it the contact histories restart from zero, so the rows agree statistically only.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from study import Simulation, load_scene
from study.errors import SceneError
from study.workflow.export import SAMPLER_STATE, export_point
from study.workflow.restore import RESTORED, restore_point, restore_sweep
from study.workflow.runner import run_scene
from study.engine.simulation import latest_checkpoint
from study.engine.state import compact_run, load_state

from conftest import ROOT, VENV_BIN

pytestmark = pytest.mark.lammps

DEMO = ROOT / "study" / "scenes" / "demo.toml"
# ~600 grains; windows of 2 sqrt(D/g), sampling every 50 steps
SETS = ["channel.W=8", "run.duration=6.0", "run.checkpoint_every=1.0", "sampling.window=2.0",
        "sampling.every=50"]


def _scene():
    return load_scene(DEMO, SETS)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """(reference run, export of the lost run, restore step) for the module's tests."""
    root = tmp_path_factory.mktemp("restore")
    scene = _scene()
    ref = root / "ref"
    run_scene(scene, ref, progress=False)
    lost, export = root / "lost", root / "export"
    every = scene.sampling.every
    stop = (scene.steps(3.0) // every) * every  # mid-window (windows of 2.0), a sampling step
    with Simulation(scene, lost, progress=False) as sim:
        sim.run(steps=stop)
        sim.checkpoint()
    export_point(lost, export)
    shutil.rmtree(lost)
    return ref, export, stop


def _restore_and_finish(export, out):
    info = restore_point(export, out)
    run_scene(_scene(), out, resume=True, progress=False)
    return info


def test_export_keeps_the_samplers_state(runs):
    _, export, stop = runs
    assert (export / SAMPLER_STATE).is_file()
    with np.load(export / SAMPLER_STATE) as z:
        assert int(z["0:ts_step"][-1]) == stop      # every row up to the checkpoint
        assert int(z["1:fs_acc_n"]) > 0             # and the window in progress


def test_restored_run_continues_the_lost_one(runs, tmp_path):
    ref, export, stop = runs
    out = tmp_path / "restored"
    info = _restore_and_finish(export, out)
    assert info["samplers"] == "exact" and json.loads((out / RESTORED).read_text()) == info
    scene = _scene()
    t_stop = stop * scene.dt
    with xr.open_dataset(ref / "timeseries.nc") as a, xr.open_dataset(out / "timeseries.nc") as b:
        # one row per sampling step from 0 to the end: no gap, no duplicate at the restore
        np.testing.assert_array_equal(a.step.values, b.step.values)
        np.testing.assert_allclose(b["t"].values, b.step.values * scene.dt, rtol=1e-12)
        before = a.step.values <= stop
        after = ~before
        # up to the checkpoint the rows are the lost run's (the export is float32)
        for name in ("kinetic_energy", "velocity_x", "distance", "n_base_contacts"):
            np.testing.assert_allclose(b[name].values[before], a[name].values[before],
                                       rtol=2e-6, atol=1e-6, err_msg=name)
        # the first row after the restore continues the flow: the contact histories
        # restart from zero, a perturbation well below the flow's own energy
        i = int(np.argmax(after))
        ke_a, ke_b = a.kinetic_energy.values, b.kinetic_energy.values
        assert abs(ke_b[i] - ke_a[i]) < 0.02 * ke_a[i]
        # distance goes on from where it was (the compact state's wrapped positions are
        # re-anchored): its step across the restore is the mean velocity times the interval
        d_a, d_b = a.distance.values, b.distance.values
        dt_s = scene.sampling.every * scene.dt
        expected = b.velocity_x.values[i - 1] * dt_s
        assert abs((d_b[i] - d_b[i - 1]) - expected) < 0.05 * expected
        # and over the 3 sqrt(D/g) after it (the flow decelerates from KE 3.7 to 0.4 as
        # the dropped layer lands) the mean flow agrees with the uninterrupted run: measured
        # 2.0 % in distance travelled and 0.9 % in mean KE (an exact LAMMPS-restart resume:
        # 0.3 % and 0.1 %; chaos amplifies any perturbation in this landing)
        assert abs(d_b[-1] - d_a[-1]) < 0.05 * (d_a[-1] - d_a[i - 1])
        assert abs(ke_b[after].mean() - ke_a[after].mean()) < 0.03 * ke_a[after].mean()
        assert b["t"].values[i] > t_stop
    with xr.open_dataset(ref / "fields.nc") as a, xr.open_dataset(out / "fields.nc") as b:
        # the window in progress at the restore (window 1, t = 2-4) kept its samples
        np.testing.assert_array_equal(a.window_start.values, b.window_start.values)
        np.testing.assert_array_equal(a.n_samples.values, b.n_samples.values)
        np.testing.assert_allclose(b.kinetic_energy.values[0], a.kinetic_energy.values[0], rtol=1e-6)
        np.testing.assert_allclose(b.kinetic_energy.values[1:], a.kinetic_energy.values[1:], rtol=0.05)
    # costs carry over
    rec = json.loads((export / "state.json").read_text())
    assert json.loads((out / "run_info.json").read_text())["cpu_seconds"] > rec["cpu_seconds"]


def test_a_compact_only_point_restores_and_resumes(runs, tmp_path):
    """A running point as results/ commits it (results/README.md, Policy: its compact
    state and the samplers' state, no timeseries.nc, no fields.nc) restores to a run
    directory that --resume continues to its end: the window closed before the export
    (window 0) is in fields.nc with its fields NaN (`restored_without_fields`) and its
    bounds and scalars rebuilt, the time series is the samplers' rows, and the resumed
    run appends the windows after it."""
    from analysis.summary import is_compact_point

    ref, export, stop = runs
    compact = tmp_path / "compact"
    shutil.copytree(export, compact)
    for name in ("timeseries.nc", "fields.nc"):
        (compact / name).unlink()
    assert is_compact_point(compact)
    out = tmp_path / "restored"
    info = restore_point(compact, out)
    assert info["samplers"] == "exact" and set(info["outputs"]) == {"timeseries.nc", "fields.nc"}
    with np.load(compact / SAMPLER_STATE) as z:
        rows = {k: z[f"0:ts_{k}"] for k in ("step", "t", "kinetic_energy", "distance", "velocity_x")}
    assert int(rows["step"][-1]) == stop
    with xr.open_dataset(ref / "fields.nc") as a, xr.open_dataset(out / "fields.nc") as f:
        assert f.attrs["restored_without_fields"] == "0" and f.sizes["window"] == 1
        assert f.packing_fraction.isnull().all() and f.wall_friction.isnull().all()
        for key in ("window", "window_start", "window_end", "n_samples"):
            np.testing.assert_array_equal(f[key].values, a[key].values[:1], err_msg=key)
        for key in ("kinetic_energy", "weight"):
            np.testing.assert_allclose(f[key].values, a[key].values[:1], rtol=1e-9, err_msg=key)
    run_scene(_scene(), out, resume=True, progress=False)
    n = rows["step"].size
    with xr.open_dataset(ref / "timeseries.nc") as a, xr.open_dataset(out / "timeseries.nc") as b:
        # every row from t = 0 to the end, once: the samplers' rows, then the resumed run's
        np.testing.assert_array_equal(b.step.values, a.step.values)
        for key, values in rows.items():
            np.testing.assert_array_equal(b[key].values[:n], values, err_msg=key)
        assert b.step.values[n] == stop + _scene().sampling.every
        assert b.step.values[-1] == a.step.values[-1] > stop
    with xr.open_dataset(ref / "fields.nc") as a, xr.open_dataset(out / "fields.nc") as b:
        # the windows of the uninterrupted run, window 0 without its fields, and the
        # attribute kept through the resumed run's appends
        assert b.attrs["restored_without_fields"] == "0" and a.sizes["window"] == 3
        for key in ("window", "window_start", "window_end", "n_samples"):
            np.testing.assert_array_equal(b[key].values, a[key].values, err_msg=key)
        assert b.packing_fraction.isel(window=0).isnull().all()
        assert np.isfinite(b.packing_fraction.isel(window=slice(1, None))).any(dim=("z", "y")).all()
        # window 1 (t = 2-4) kept its samples before the export (the samplers' state)
        np.testing.assert_allclose(b.kinetic_energy.values[1:], a.kinetic_energy.values[1:], rtol=0.05)
        assert b.attrs["outcome"] == a.attrs["outcome"]


def test_a_complete_point_exports_once(runs, tmp_path):
    """Re-exporting a complete point (from its run, or from a run directory `chute
    restore` rebuilt from the export) leaves its committed state files as they were:
    the campaign's complete points are not rewritten, byte for byte, every session."""
    ref, _, _ = runs
    export = tmp_path / "export"
    export_point(ref, export)
    names = ("state.npz", "state.json")
    def files():
        return {n: ((export / n).read_bytes(), (export / n).stat().st_mtime_ns) for n in names}

    first = files()
    restored = tmp_path / "restored"
    info = restore_point(export, restored)
    export_point(restored, export)
    export_point(ref, export)
    assert files() == first  # not rewritten (same bytes and same modification time)
    assert (export / "complete.json").is_file()
    # a complete point commits no samplers' state (results/README.md, Policy): the restore
    # rebuilds them from the netCDF files, with every row and every closed window
    assert not (export / SAMPLER_STATE).exists()
    assert "a complete point commits no" in info["samplers"]
    with xr.open_dataset(ref / "timeseries.nc") as a, xr.open_dataset(restored / "timeseries.nc") as b:
        np.testing.assert_array_equal(a.step.values, b.step.values)
    with xr.open_dataset(ref / "fields.nc") as a, xr.open_dataset(restored / "fields.nc") as b:
        np.testing.assert_array_equal(a.window.values, b.window.values)
        np.testing.assert_allclose(b.kinetic_energy.values, a.kinetic_energy.values, rtol=1e-6)


def test_a_complete_point_drops_the_samplers_state_of_its_running_export(runs, tmp_path):
    """A point exported while it ran (with its samplers' state) and again once complete
    loses the samplers' state: the policy's complete point has none."""
    ref, export0, _ = runs
    export = tmp_path / "export"
    shutil.copytree(export0, export)
    assert (export / SAMPLER_STATE).is_file()
    export_point(ref, export)
    assert (export / "complete.json").is_file() and not (export / SAMPLER_STATE).exists()


def test_a_partial_point_that_has_not_run_since_is_not_rewritten(runs, tmp_path):
    """A point restored but not yet resumed (the campaign's waiting runs) exports as it
    was; once it runs on, its newer checkpoint is exported."""
    _, export0, _ = runs
    export = tmp_path / "export"
    shutil.copytree(export0, export)
    names = ("state.npz", "state.json", SAMPLER_STATE)
    first = {n: (export / n).stat().st_mtime_ns for n in names}
    restored = tmp_path / "restored"
    restore_point(export, restored)
    export_point(restored, export)
    assert {n: (export / n).stat().st_mtime_ns for n in names} == first
    step = json.loads((export / "state.json").read_text())["step"]
    run_scene(_scene(), restored, resume=True, progress=False)  # to the end
    export_point(restored, export)
    assert json.loads((export / "state.json").read_text())["step"] > step


def test_restore_without_sampler_state_restarts_the_windows(runs, tmp_path):
    ref, export, stop = runs
    old = tmp_path / "old-export"
    shutil.copytree(export, old)
    (old / SAMPLER_STATE).unlink()  # an export written before it existed
    out = tmp_path / "restored"
    info = _restore_and_finish(old, out)
    assert "lost" in info["samplers"]
    scene = _scene()
    with xr.open_dataset(ref / "timeseries.nc") as a, xr.open_dataset(out / "timeseries.nc") as b:
        np.testing.assert_array_equal(a.step.values, b.step.values)  # the rows are all there
        before = a.step.values <= stop
        np.testing.assert_allclose(b.kinetic_energy.values[before], a.kinetic_energy.values[before],
                                   rtol=2e-6)
    with xr.open_dataset(ref / "fields.nc") as a, xr.open_dataset(out / "fields.nc") as b:
        # window 0 (t = 0-2) was closed and kept; window 1's samples before t = 3 are
        # lost, so the next window starts at the restore and runs a full 2.0
        np.testing.assert_allclose(b.kinetic_energy.values[0], a.kinetic_energy.values[0], rtol=1e-6)
        np.testing.assert_allclose(b.window_start.values[1], stop * scene.dt, rtol=1e-12)
        nw = (scene.steps(2.0) // scene.sampling.every) * scene.sampling.every  # whole intervals
        np.testing.assert_allclose(b.window_end.values[1] - b.window_start.values[1], nw * scene.dt,
                                   rtol=1e-9)
        assert b.n_samples.values[1] == a.n_samples.values[0]


def test_restored_checkpoint_holds_the_exported_state(runs, tmp_path):
    _, export, stop = runs
    out = tmp_path / "restored"
    restore_point(export, out)
    ck = latest_checkpoint(out)
    assert ck is not None and ck["step"] == stop
    compact_run(out, tmp_path / "again.npz")
    a, b = load_state(export / "state.npz"), load_state(tmp_path / "again.npz")
    assert int(b["step"]) == stop
    np.testing.assert_array_equal(a["ids"], b["ids"])
    # positions within LAMMPS's data-file round trip (%.17g text): exact to 1e-12 D
    np.testing.assert_allclose(a["x"], b["x"], atol=1e-12)
    np.testing.assert_array_equal(a["v"], b["v"])
    np.testing.assert_array_equal(a["diameter"], b["diameter"])


def test_restore_refuses_a_live_run_directory(runs, tmp_path):
    _, export, _ = runs
    out = tmp_path / "restored"
    restore_point(export, out)
    with pytest.raises(SceneError, match="already holds a run"):
        restore_point(export, out)
    # a sweep restore keeps it and says so
    sweep_export = tmp_path / "sweep"
    shutil.copytree(export, sweep_export / "theta_deg=20")
    (tmp_path / "sweep-runs").mkdir()
    shutil.copytree(out, tmp_path / "sweep-runs" / "theta_deg=20")
    assert restore_sweep(sweep_export, tmp_path / "sweep-runs") == [
        ("theta_deg=20", "kept: already holds a run")]


def test_restore_refuses_a_steady_window_it_cannot_continue(runs, tmp_path):
    _, export, _ = runs
    old = tmp_path / "old-export"
    shutil.copytree(export, old)
    (old / SAMPLER_STATE).unlink()
    rec = json.loads((old / "state.json").read_text())
    rec["steady_at"] = 2.0
    (old / "state.json").write_text(json.dumps(rec))
    with pytest.raises(SceneError, match="window in progress cannot be restored"):
        restore_point(old, tmp_path / "restored")


def test_restore_names_what_is_missing(tmp_path):
    with pytest.raises(SceneError, match="has no scene.toml"):
        restore_point(tmp_path, tmp_path / "out")


def _chute(*args):
    exe = VENV_BIN / "chute"
    base = [str(exe)] if exe.exists() else [sys.executable, "-m", "study.cli"]
    return subprocess.run(base + list(args), capture_output=True, text=True, timeout=300)


def test_cli_restores_a_sweep_export(runs, tmp_path):
    _, export, stop = runs
    sweep = tmp_path / "export"
    shutil.copytree(export, sweep / "theta_deg=20")
    (sweep / "points.txt").write_text("theta_deg=20\n")
    r = _chute("restore", str(sweep), "--out", str(tmp_path / "runs"))
    assert r.returncode == 0, r.stderr
    assert "theta_deg=20: restored at t = " in r.stdout
    assert latest_checkpoint(tmp_path / "runs" / "theta_deg=20")["step"] == stop
    assert (tmp_path / "runs" / "points.txt").read_text() == "theta_deg=20\n"
    r = _chute("restore", str(tmp_path / "nowhere"), "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "no export directory" in r.stderr
