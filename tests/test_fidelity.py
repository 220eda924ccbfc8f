"""The fidelity ladder machinery on a tiny scene: levels run, compile and chart."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from conftest import ROOT, VENV_BIN

pytestmark = pytest.mark.lammps
DEMO = ROOT / "study" / "scenes" / "demo.toml"


def test_ladder_runs_compiles_and_charts(tmp_path):
    lv = tmp_path / "levels"
    lv.mkdir()
    (lv / "hooke.toml").write_text('[numerics]\npair_model = "hooke/history"\n')
    (lv / "spc12.toml").write_text('[numerics]\nsteps_per_contact = 12.0\n')
    (lv / "window1.toml").write_text('[sampling]\nwindow = 1.0\n')  # post-processing only
    exe = VENV_BIN / "chute"
    out = tmp_path / "ladder"
    cmd = [str(exe), "fidelity", str(DEMO), "--set", "channel.W=8", "--set", "sampling.every=50",
           "--out", str(out), "--levels", *map(str, sorted(lv.iterdir())),
           "--settle", "1.0", "--measure", "3.0", "--windows", "3", "--quiet"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr + r.stdout
    assert "post-processing level" in r.stdout
    ds = xr.open_dataset(out / "fidelity.nc")
    assert list(ds.level.values) == ["paper", "hooke", "spc12"]
    assert (out / "fidelity.png").stat().st_size > 1000
    # the paper level is the reference: zero relative error by construction
    assert ds.kinetic_energy_relative_error.sel(level="paper") == 0.0
    # cost is measured for every level; 12 steps per contact is cheaper than 25
    assert np.all(np.isfinite(ds.cost.values))
    assert ds.cost.sel(level="spc12") < ds.cost.sel(level="paper")
    # a rerun skips complete levels
    r2 = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r2.stdout.count("complete, skipped") == 3


def test_figures_on_a_ladder_dir_draw_the_speed_accuracy_chart():
    """`chute figures` on a ladder directory adds the speed/accuracy chart (no LAMMPS)."""
    import shutil
    import tempfile
    from pathlib import Path

    from analysis.figures import draw_figures
    from analysis.synthetic import write_sweep  # synthetic run dirs with the schema

    src = ROOT / "bench" / "results" / "mini-ladder-18p5deg" / "fidelity.nc"
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        write_sweep(d, thetas=(18.0,))
        shutil.copy(src, d / "fidelity.nc")
        drawn = draw_figures(d)
        assert d / "figures" / "speed_accuracy.png" in drawn
