"""Where a run started is recorded relative to a tree, never as an absolute path
(issue 40; docs/output-format.md, "Provenance"; `study.rundir.StartRef`). No LAMMPS: the
run's writer is stopped before it loads the state; ~1 s."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from study.rundir import RunDir, StartRef, record_start
from study.scene import load_scene

from conftest import REFERENCE

from analysis._common import start_path, start_source_dir


class _Stop(Exception):
    pass


class _Sim:
    """What `_StartFrom.begin` uses of a Simulation before it loads the state."""

    def __init__(self, out_dir: Path):
        self.out_dir, self.rank, self.scene = out_dir, 0, load_scene(REFERENCE)


def _started(start: Path, out: Path) -> str:
    from study.engine.starts import FromState

    class Recorded(FromState):
        def load(self, sim):  # stop once the provenance is written
            raise _Stop

    out.mkdir(parents=True)
    with pytest.raises(_Stop):
        Recorded(start).begin(_Sim(out))
    return RunDir(out).started_from.read_text()


def _state(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"npz")
    return path


def test_a_run_started_from_a_results_state_records_it_relative_to_the_results_tree(tmp_path):
    state = _state(tmp_path / "main" / "results" / "brodu2013-spc10cal-down" / "theta_deg=16" / "state.npz")
    line = _started(state, tmp_path / "runs" / "creep" / "theta_deg=16")
    assert line == "results:brodu2013-spc10cal-down/theta_deg=16/state.npz\n"
    assert str(tmp_path) not in line


def test_a_start_in_the_runs_own_runs_directory_is_relative_to_it(tmp_path):
    ck = _state(tmp_path / "runs" / "cal" / "theta_deg=17" / "checkpoints" / "restart.3619000")
    line = _started(ck, tmp_path / "runs" / "cal" / "theta_deg=18")
    assert line == "runs:cal/theta_deg=17/checkpoints/restart.3619000\n"
    own = _state(tmp_path / "runs" / "ff" / "theta_deg=15" / "start_state.npz")
    assert record_start(own, own.parent).text() == "runs:ff/theta_deg=15/start_state.npz"


def test_a_start_outside_both_trees_is_flagged_and_a_library_spec_kept_as_given(tmp_path):
    far = _state(tmp_path / "elsewhere" / "cut.npz")
    ref = record_start(far, tmp_path / "runs" / "cal" / "theta_deg=18")
    assert ref.outside and ref.fields() == {"directory": str(far.resolve()), "outside": True}
    assert ref.portable(tmp_path / "runs" / "cal" / "theta_deg=18").text() == "outside:cut.npz"
    assert record_start("library:16", tmp_path).text() == "library:16"
    assert StartRef.parse("library:16") == StartRef("library", "16")


def test_the_analysis_finds_a_relative_start_in_the_runs_own_tree(tmp_path):
    tree = tmp_path / "results"
    src = tree / "cal" / "theta_deg=17"
    src.mkdir(parents=True)
    (src / "scene.toml").write_text("[channel]\ntheta_deg = 17.0\n")
    run = tree / "cal-down" / "theta_deg=16"
    run.mkdir(parents=True)
    (run / "start_source.json").write_text(json.dumps(
        {"directory": "cal/theta_deg=17", "root": "runs", "time": 5.0, "step": 10, "outcome": "steady"}))
    assert start_source_dir(run) == src
    assert start_path(run) == src
    (run / "start_source.json").unlink()
    (run / "started_from.txt").write_text("results:cal/theta_deg=17/state.npz\n")
    assert start_source_dir(run) == src
    (run / "started_from.txt").write_text("outside:cut.npz\n")
    assert start_source_dir(run) is None and start_path(run) is not None  # not the drop


def _point(d: Path, provenance: dict[str, str]) -> None:
    d.mkdir(parents=True)
    (d / "scene.toml").write_text(load_scene(REFERENCE).to_toml())
    (d / "run_info.json").write_text(json.dumps({"step": 100, "cpu_seconds": 1.0}))
    (d / "complete.json").write_text(json.dumps({"outcome": "steady", "time": 1.0, "step": 100}))
    for name, text in provenance.items():
        (d / name).write_text(text)


def test_an_export_of_a_sweep_writes_no_absolute_path(tmp_path):
    from study.workflow.export import export_sweep

    runs = tmp_path / "runs"
    sweep = runs / "cal-down"
    results = tmp_path / "main" / "results"
    _point(sweep / "theta_deg=13", {  # written before the relative form: an absolute path
        "started_from.txt": f"{runs}/cal-down/theta_deg=14/checkpoints/restart.5433000\n"})
    _point(sweep / "theta_deg=14", {
        "started_from.txt": f"{results}/cal/theta_deg=14/state.npz\n"})
    _point(sweep / "theta_deg=15", {"started_from.txt": f"{tmp_path}/elsewhere/cut-15.npz\n"})
    _point(sweep / "theta_deg=16", {"start_source.json": json.dumps(
        {"directory": f"{runs}/cal/theta_deg=16", "time": 2.5, "step": 5000, "outcome": "steady"})})
    _point(sweep / "theta_deg=17", {"start_source.json": json.dumps(
        {"directory": "cal/theta_deg=17", "root": "runs", "time": 2.5, "step": 5000, "outcome": "steady"})})
    names = [f"theta_deg={t}" for t in range(13, 18)]
    out = results / "cal-down"
    export_sweep(sweep, out, names)
    written = sorted(p for p in out.rglob("*") if p.is_file())
    for p in written:
        text = p.read_text(errors="replace")
        assert str(tmp_path) not in text, (p, text)
    assert (out / "theta_deg=13" / "started_from.txt").read_text() == \
        "runs:cal-down/theta_deg=14/checkpoints/restart.5433000\n"
    assert (out / "theta_deg=14" / "started_from.txt").read_text() == "results:cal/theta_deg=14/state.npz\n"
    assert (out / "theta_deg=15" / "started_from.txt").read_text() == "outside:cut-15.npz\n"
    assert json.loads((out / "theta_deg=16" / "start_source.json").read_text()) == {
        "directory": "cal/theta_deg=16", "root": "runs", "time": 2.5, "step": 5000, "outcome": "steady"}
    assert json.loads((out / "theta_deg=17" / "start_source.json").read_text())["directory"] == "cal/theta_deg=17"
    # status.md names the sweep in its runs directory, not by the machine's path
    assert (out / "status.md").read_text().startswith("# Status of the sweep exported from `runs:cal-down`\n")


def test_the_committed_provenance_holds_no_absolute_path():
    from conftest import ROOT

    results = ROOT / "results"
    if not results.is_dir():
        pytest.skip("no committed results/")
    found = sorted(p for name in (RunDir.START_SOURCE, RunDir.STARTED_FROM) for p in results.glob(f"*/*/{name}")
                   if "launch-wip" not in p.parts)
    bad = [str(p.relative_to(results)) for p in found if "/" in p.read_text()[:2] or '"/' in p.read_text()]
    assert not bad, bad
