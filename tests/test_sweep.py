"""chute sweep: range expansion, one directory per point, skip/resume, --chain."""

from __future__ import annotations

import subprocess

import pytest

from study.errors import SceneError
from study.sweep import expand, plan

from conftest import ROOT, VENV_BIN

DEMO = ROOT / "study" / "scenes" / "demo.toml"


def test_expand_ranges_and_lists():
    assert expand("13:23:1") == [float(t) for t in range(13, 24)]
    assert expand("0.1:0.3:0.1") == [0.1, 0.2, 0.3]
    assert expand("13,16,21") == [13, 16, 21]
    assert expand("18") == [18]
    with pytest.raises(SceneError, match="start:stop:step"):
        expand("1:2")


def test_plan_cartesian_product_with_fixed_overrides():
    pts = plan(DEMO, ["channel.theta_deg=18,20", "grains.polydispersity=0.1,0.2", "channel.W=8"])
    assert [n for n, _ in pts] == ["theta_deg=18,polydispersity=0.1", "theta_deg=18,polydispersity=0.2",
                                   "theta_deg=20,polydispersity=0.1", "theta_deg=20,polydispersity=0.2"]
    assert all(s.channel.W == 8.0 for _, s in pts)


@pytest.mark.lammps
def test_chain_starts_each_point_from_the_previous(tmp_path):
    out = tmp_path / "sw"
    cmd = [str(VENV_BIN / "chute"), "sweep", str(DEMO), "--set", "channel.theta_deg=20,22",
           "--set", "channel.W=8", "--set", "run.duration=2.0", "--set", "sampling.window=1.0",
           "--set", "sampling.every=50", "--out", str(out), "--chain", "--quiet"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert not (out / "theta_deg=20" / "started_from.txt").exists()
    started = (out / "theta_deg=22" / "started_from.txt").read_text()
    assert "theta_deg=20" in started
    assert (out / "theta_deg=22" / "complete.json").exists()
    # a second call skips both complete points
    r2 = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r2.stdout.count("complete, skipped") == 2
