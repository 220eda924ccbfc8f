"""`mpirun -np 2 chute run` writes the same outputs as a serial run.

Up to ~2 sqrt(D/g) of the dropped assembly's landing, trajectories on 1 and 2 ranks agree
to rounding (chaos has not amplified it yet), so the netCDF outputs must agree to float
reduction error: this checks the per-rank binning + MPI reduction and that only rank 0
writes, on the real pipeline.
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
import xarray as xr

from conftest import ROOT, VENV_BIN, mpirun

pytestmark = [pytest.mark.lammps, pytest.mark.mpi]
DEMO = ROOT / "study" / "scenes" / "demo.toml"
SETS = ["channel.W=8", "run.duration=1.8", "sampling.window=0.6", "sampling.every=50",
        "run.checkpoint_every=10.0",  # no restart mid-run: write_restart re-sorts atoms
        'numerics.pair_model="granular"']  # the stress's contact source needs it
#: The stress fields: contacts straddling the two ranks must count once.
STRESS = ("stress_zz", "stress_xz", "stress_zx", "stress_yy", "stress_xx", "kinetic_stress_xx")


def test_two_ranks_write_the_serial_outputs(tmp_path):
    mp = mpirun()
    if mp is None:
        pytest.skip("no mpirun")
    outs = {}
    for n in (1, 2):
        out = tmp_path / f"np{n}"
        cmd = [mp, "-np", str(n), str(VENV_BIN / "chute"), "run", str(DEMO), "--out", str(out), "--quiet"]
        for s in SETS:
            cmd += ["--set", s]
        subprocess.run(cmd, check=True, timeout=600, cwd=ROOT, capture_output=True)
        outs[n] = out
    with xr.open_dataset(outs[1] / "fields.nc") as a, xr.open_dataset(outs[2] / "fields.nc") as b:
        assert a.sizes["window"] == b.sizes["window"] >= 2
        assert int(b.attrs["mpi_ranks"]) == 2
        for v in ("packing_fraction", "velocity_x", "granular_temperature", "pressure",
                  "base_normal_force", "wall_shear_force_x", "wall_friction") + STRESS:
            # float reduction order only: relative 1e-9 of the field's scale
            scale = float(np.nanmax(np.abs(a[v].values))) or 1.0
            np.testing.assert_allclose(a[v].values, b[v].values, rtol=0, atol=1e-9 * scale, err_msg=v)
        # the landing has happened: contacts, hence a contact stress, exist
        assert float(a.stress_zz.isel(window=-1).max()) > 1.0
    with xr.open_dataset(outs[1] / "timeseries.nc") as a, xr.open_dataset(outs[2] / "timeseries.nc") as b:
        np.testing.assert_array_equal(a.step.values, b.step.values)
        np.testing.assert_allclose(a.kinetic_energy.values, b.kinetic_energy.values, rtol=1e-9)
        np.testing.assert_array_equal(a.n_base_contacts.values, b.n_base_contacts.values)
