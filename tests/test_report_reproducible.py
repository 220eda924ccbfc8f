"""The committed report, selection and campaign table regenerate byte for byte from the
committed results alone (no LAMMPS; ~1 min): provenance is resolved in the results tree
(`analysis._common.start_source_dir`), never through the absolute paths of the machine
that ran the campaign, and every listing is sorted.

The regeneration runs on a mirror of results/ in tmp_path (real directories, the run
directories' files as symlinks to the committed ones), so that every file it writes --
campaign.md, the figures, reproduction/ -- lands in tmp_path and never in the checkout."""

from __future__ import annotations

import difflib
import json
import subprocess
from pathlib import Path

import pytest

from analysis._common import start_source_dir
from analysis.summary import find_runs

from conftest import ROOT, VENV_BIN

RESULTS = ROOT / "results"
#: the regenerated text files, relative to results/ (README.md's regeneration command)
REGENERATED = ("brodu2013/campaign.md", "reproduction/report.md", "reproduction/selection.md")


def _mirror(dst: Path) -> list[Path]:
    """dst/SWEEP/POINT for every run directory of results/brodu2013* and of results/launch
    (its long runs, map/ and map-long/), each a real directory of symlinks to the committed
    files, dst/library.toml and dst/branches/structure.md; returns the brodu2013* sweep
    directories."""
    sweeps = sorted(p for p in RESULTS.glob("brodu2013*") if p.is_dir())
    launch = RESULTS / "launch"
    groups = sweeps + ([launch] + [launch / g for g in ("map", "map-long")] if launch.is_dir() else [])
    for sweep in groups:
        if not sweep.is_dir():
            continue
        for run in find_runs(sweep):
            d = dst / run.relative_to(RESULTS)
            d.mkdir(parents=True)
            for f in sorted(run.iterdir()):
                (d / f.name).symlink_to(f.resolve())
    (dst / "library.toml").symlink_to((RESULTS / "library.toml").resolve())
    structure = RESULTS / "branches" / "structure.md"  # linked from the report's launch section
    if structure.is_file():
        (dst / "branches").mkdir()
        (dst / "branches" / "structure.md").symlink_to(structure.resolve())
    return [Path("results") / s.name for s in sweeps]


def test_committed_report_selection_and_campaign_regenerate_identically(tmp_path):
    if not (RESULTS / "reproduction" / "report.md").is_file():
        pytest.skip("no committed results/ (an installed wheel's tests)")
    sweeps = _mirror(tmp_path / "results")
    cmd = [str(VENV_BIN / "chute"), "campaign", *map(str, sweeps),
           "--out", "results/brodu2013/campaign.md",
           "--figure", "results/brodu2013/figures/campaign_ke.png",
           "--states", "results/brodu2013/figures/campaign_states.png",
           "--best", "results/reproduction", "--launch", "results/launch"]
    done = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    diffs = []
    for rel in REGENERATED:
        new = tmp_path / "results" / rel
        assert new.is_file() and not new.is_symlink(), rel  # written in tmp_path, not through a link
        old = (RESULTS / rel).read_text().splitlines(keepends=True)
        diffs += difflib.unified_diff(old, new.read_text().splitlines(keepends=True),
                                      f"committed/{rel}", f"regenerated/{rel}", n=0)
    assert not diffs, ("regenerated text differs from the committed (regenerate with README's "
                       "command and commit, or fix the cause):\n" + "".join(diffs)[:6000])
    for png in ("brodu2013/figures/campaign_ke.png", "brodu2013/figures/campaign_states.png"):
        assert not (tmp_path / "results" / png).is_symlink()


def _run(d: Path, step: int | None = None) -> Path:
    d.mkdir(parents=True)
    (d / "scene.toml").write_text("[channel]\ntheta_deg = 16.0\n")
    if step is not None:
        (d / "run_info.json").write_text(json.dumps({"step": step}))
    return d


def test_a_recorded_start_maps_onto_the_sweep_it_names_in_the_runs_own_tree(tmp_path):
    tree = tmp_path / "results"
    src = _run(tree / "cal-down" / "theta_deg=17", step=1_910_000)
    run = _run(tree / "cal-down" / "theta_deg=16")
    # an older started_from.txt: a checkpoint on the machine that ran it
    (run / "started_from.txt").write_text("/root/chute-runs/cal-down/theta_deg=17/checkpoints/restart.1910000\n")
    assert start_source_dir(run) == src
    # a compact state under another checkout's results/
    (run / "started_from.txt").write_text("/work/main/results/cal-down/theta_deg=17/state.npz\n")
    assert start_source_dir(run) == src
    # start_source.json (chute sweep --start-from) wins over started_from.txt
    other = _run(tree / "cal" / "theta_deg=16", step=100)
    (run / "start_source.json").write_text(json.dumps(
        {"directory": "/root/chute-runs/cal/theta_deg=16", "time": 5.0, "step": 100, "outcome": "steady"}))
    assert start_source_dir(run) == other


def test_a_start_not_in_the_tree_is_not_found_even_where_the_recorded_path_exists(tmp_path):
    tree = tmp_path / "results"
    outside = _run(tmp_path / "elsewhere" / "cal" / "theta_deg=17")  # the recorded path: exists
    run = _run(tree / "ff" / "theta_deg=17")
    (run / "start_source.json").write_text(json.dumps(
        {"directory": str(outside), "time": 5.0, "step": 1, "outcome": "steady"}))
    assert start_source_dir(run) is None  # results/cal/theta_deg=17 is not committed
    # a state file made apart from a run (chute state --length): no run to follow
    _run(tree / "L10" / "theta_deg=19")
    cut = _run(tree / "L10b" / "theta_deg=19")
    (cut / "started_from.txt").write_text("/root/chute-runs/L10/cut-theta_deg=19.npz\n")
    assert start_source_dir(cut) is None
    # a directory of that name whose record ends before the recorded step: not its source
    _run(tree / "short" / "theta_deg=20", step=1000)
    late = _run(tree / "up" / "theta_deg=20")
    (late / "started_from.txt").write_text("/root/chute-runs/short/theta_deg=20/checkpoints/restart.5000\n")
    assert start_source_dir(late) is None
    # the drop
    assert start_source_dir(_run(tree / "drop" / "theta_deg=20")) is None
