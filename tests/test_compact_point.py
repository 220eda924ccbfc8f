"""A running point as results/ commits it (results/README.md, Policy): scene.toml,
run_info.json, state.npz, state.json and sampler_state.npz, no fields.nc or
timeseries.nc. The analysis reads it as a run (`analysis.summary.is_compact_point`,
`compact_timeseries`): its time series is the time-series sampler's rows in the samplers'
state, rounded to float32 as the export rounds timeseries.nc, so the campaign table reads
the same kinetic energy from it as from the series it replaces; it has no fields."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from analysis.summary import (compact_timeseries, find_runs, is_compact_point, is_run_dir, load_run,
                              measure_run)
from analysis.synthetic import SyntheticFlow, make_timeseries, write_run
from study.engine.records import samplers_state
from study.engine.samplers.timeseries import TimeSeriesSampler
from study.rundir import RunDir


class _Saved:
    """A sampler whose state_dict() is given (the keys of the real samplers)."""

    def __init__(self, state):
        self.state = state

    def state_dict(self):
        return self.state


def _export_running_point(src, dst, *, steady_at=None):
    """`dst`: run `src` exported as a running point that commits its compact state only:
    its scene and run_info, a state.json and a sampler_state.npz holding the time series'
    rows as the samplers' state does (float64, keys "0:ts_COLUMN"; "1:fs_..." the window
    in progress), and a stand-in state.npz."""
    src, dst = RunDir(src), RunDir(dst)
    dst.path.mkdir(parents=True)
    shutil.copy(src.scene, dst.scene)
    ts = make_timeseries(SyntheticFlow.unidirectional(16.0, seed=3, noise=0.003))
    rows = {f"ts_{c}": np.asarray(ts[c].values, dtype=np.int64 if c in ("step", "n_base_contacts",
                                                                         "n_wall_contacts") else float)
            for c in TimeSeriesSampler._columns()}
    rows.update(ts_x0=np.float64(10.0), ts_flushed_step=np.int64(ts["step"].values[-1]))
    np.savez_compressed(dst.sampler_state, **samplers_state(
        [_Saved(rows), _Saved({"fs_acc": np.zeros(7, np.float32), "fs_acc_n": np.int64(3)})]))
    t, step = float(ts["t"].values[-1]), int(ts["step"].values[-1])
    dst.write(RunDir.STATE_RECORD, {"step": step, "time": t, "outcome": "running",
                                    "steady_at": steady_at, "steady_end_step": None})
    dst.write(RunDir.RUN_INFO, {"step": step, "time": t, "n_grains": 10287, "mpi_ranks": 1,
                                "cpu_seconds": 3600.0, "outcome": "running", "chute_study": "0.1.0",
                                "lammps": "20250722", "fidelity_level": "paper"})
    dst.state.write_bytes(b"PK")  # not read by the analysis
    return ts


def test_a_compact_running_point_reads_its_series_from_the_samplers_state(tmp_path):
    run = write_run(tmp_path / "runs" / "sweep" / "theta_deg=16", SyntheticFlow.unidirectional(16.0, seed=3))
    point = tmp_path / "results" / "sweep" / "theta_deg=16"
    ts = _export_running_point(run, point)
    assert is_compact_point(point) and is_run_dir(point)
    assert find_runs(point.parent) == [point]
    loaded = load_run(point)
    assert loaded.fields is None
    got = loaded.timeseries
    np.testing.assert_array_equal(got["t"].values, ts["t"].values)
    np.testing.assert_array_equal(got["step"].values, ts["step"].values)
    for name in ("kinetic_energy", "velocity_x", "distance"):
        assert got[name].dtype == np.float32  # as timeseries.nc is exported
        np.testing.assert_array_equal(got[name].values, ts[name].values.astype(np.float32))
    assert got["n_base_contacts"].dtype.kind == "i"
    a = loaded.attrs
    assert (a["theta_deg"], a["W"], a["side_walls"], a["n_grains"], a["outcome"]) == (16.0, 68.0, 1, 10287, "running")
    assert a["source"] == "chute-study 0.1.0; LAMMPS 20250722"
    assert "steady_since" not in a  # state.json: no average in progress
    # the kinetic energy it reports is the series' (here the exported float32 series')
    exported = tmp_path / "exported"
    exported.mkdir()
    ts32 = ts.copy()
    for name in ts32.data_vars:
        if ts32[name].dtype.kind == "f":
            ts32[name] = ts32[name].astype(np.float32)
    ts32.to_netcdf(exported / RunDir.TIMESERIES)
    shutil.copy(point / RunDir.SCENE, exported / RunDir.SCENE)
    want = measure_run(load_run(exported)).estimates["kinetic_energy"]
    assert measure_run(loaded).estimates["kinetic_energy"] == want


def test_the_average_in_progress_sets_steady_since_and_the_table_row_has_no_fields(tmp_path):
    from analysis.reporting.campaign import campaign_rows

    run = write_run(tmp_path / "runs" / "sweep" / "theta_deg=16", SyntheticFlow.unidirectional(16.0, seed=3))
    point = tmp_path / "results" / "sweep" / "theta_deg=16"
    ts = _export_running_point(run, point, steady_at=1500.0)
    loaded = load_run(point)
    assert loaded.attrs["steady_since"] == 1500.0
    ke = measure_run(loaded).estimates["kinetic_energy"]
    tail = ts["kinetic_energy"].values[ts["t"].values >= 1500.0].astype(np.float32)
    assert ke.value == pytest.approx(float(np.mean(tail.astype(float))), rel=1e-6)
    (row,) = campaign_rows([point.parent])
    assert (row["state"], row["outcome"], row["run"]) == ("partial", "running", "sweep/theta_deg=16")
    assert row["kinetic_energy"] and row["cpu_h"] == "1.00"
    assert row["wall_friction"] == row["H_p"] == row["averaging_time"] == row["regime"] == ""


def test_a_state_without_the_samplers_state_is_not_a_run(tmp_path):
    # results/launch-wip/: a scene, run_info.json and state.npz to start from, no samplers' state
    d = tmp_path / "launch-wip" / "fast16-long"
    d.mkdir(parents=True)
    (d / RunDir.SCENE).write_text("[channel]\ntheta_deg = 16.0\n")
    (d / RunDir.RUN_INFO).write_text("{}")
    (d / RunDir.STATE).write_bytes(b"PK")
    assert not is_compact_point(d) and not is_run_dir(d)
    assert find_runs(d.parent) == []
    # a samplers' state without time-series rows: a run without a series
    (d / RunDir.STATE_RECORD).write_text(json.dumps({"step": 1, "time": 0.1}))
    np.savez(d / RunDir.SAMPLER_STATE, **{"1:fs_acc": np.zeros(3)})
    assert is_compact_point(d) and compact_timeseries(d) is None
    assert load_run(d).timeseries is None
