"""Shared fixtures: tiny scenes for LAMMPS tests (a few hundred grains at most)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "inputs" / "brodu2013" / "reference.toml"
VENV_BIN = Path(__import__("sys").executable).parent


#: The longest test files (~2.5 min down to ~45 s each on an idle core), started first:
#: `make test` runs the suite on two pytest-xdist workers a file at a time (--dist
#: loadfile), and a long file collected last would keep one worker busy alone at the end.
SLOW_FILES_FIRST = ("test_demo.py", "test_report_reproducible.py", "test_faults.py",
                    "test_library.py", "test_wheel.py")


def pytest_collection_modifyitems(config, items):
    """Move the items of SLOW_FILES_FIRST to the front, keeping every other order."""
    rank = {name: i for i, name in enumerate(SLOW_FILES_FIRST)}
    items.sort(key=lambda item: rank.get(Path(str(item.fspath)).name, len(rank)))


def mpirun() -> str | None:
    """The venv's mpirun (mpich wheel), else one on PATH."""
    for cand in (VENV_BIN / "mpirun", shutil.which("mpirun")):
        if cand and Path(cand).exists():
            return str(cand)
    return None


def single_grain_overrides(theta_deg: float, drop_height: float = 0.5) -> dict:
    """One mono grain (D = 1, m = 1) in a 4 x 4 channel, released at rest."""
    L = W = 4.0
    return {
        "channel.L": L, "channel.W": W, "channel.theta_deg": theta_deg,
        "channel.mass_holdup": (math.pi / 6) / (L * W),
        "grains.distribution": "mono", "grains.polydispersity": 0.0,
        "initial.drop_height": drop_height, "initial.velocity": 0.0, "initial.jitter": 0.0,
        "sampling.enabled": False,
    }


def two_tones(t):
    """Relative fluctuations of +-40 % at periods 60 and 170 sqrt(D/g), no trend: blocks
    of a tenth of a 200 span scatter by ~25 % of the mean, like spc10-cal 16 deg's (23 %)."""
    import numpy as np

    return 0.4 * np.sin(2 * np.pi * t / 60.0) + 0.4 * np.sin(2 * np.pi * t / 170.0 + 1.0)


def write_arrested_run(run_dir: Path, theta_deg: float = 13.0, creep: bool = False) -> Path:
    """A synthetic layered run whose outcome says arrested (spc10-cal 13 deg: it recorded
    windows on a plateau before its pile stopped). `creep`: its v_x is a stopping pile's
    creep, 1e-3 of the flow's and not of Bagnold's shape (x (1 + 0.5 sin z))."""
    import xarray as xr

    from analysis.synthetic import SyntheticFlow, write_run

    d = write_run(run_dir, SyntheticFlow.unidirectional(theta_deg, noise=0.003, seed=8),
                  cost_core_hours=0.1)
    for name in ("fields.nc", "timeseries.nc"):
        with xr.open_dataset(d / name) as ds:
            ds = ds.load()
        ds.attrs["outcome"] = "arrested"
        if creep and name == "fields.nc":
            for v in ("velocity_x", "velocity_x_profile"):
                ds[v] = ds[v] * 1e-3 * (1 + 0.5 * np.sin(ds["z"]))
        ds.to_netcdf(d / name)
    return d


@pytest.fixture
def reference_path() -> Path:
    return REFERENCE
