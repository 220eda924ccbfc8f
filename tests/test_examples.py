"""The scripts in examples/ run as a user would run them, so they cannot rot."""

from __future__ import annotations

import subprocess
import sys

import pytest

from conftest import ROOT

pytestmark = pytest.mark.lammps


def test_quickstart_runs_and_writes_its_figure(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "quickstart.py"), str(tmp_path)],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    png = tmp_path / "quickstart.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "windows: 4" in r.stdout  # 8 sqrt(D/g) in windows of 2: the sampled fields came out
    assert "kernel-weighted mean velocity along x" in r.stdout  # xarray shows the CF attributes
