"""results/library.toml, the library of committed steady states (analysis/reporting/library.py,
`chute library`), and `chute run --start-from library:THETA` (study/workflow/library.py). No LAMMPS:
the run is refused before it starts, or only its state is picked."""

from __future__ import annotations

import json
import subprocess
import tomllib
from pathlib import Path

import pytest

from conftest import REFERENCE, ROOT, VENV_BIN

RESULTS = ROOT / "results"
LIBRARY = RESULTS / "library.toml"

needs_results = pytest.mark.skipif(not LIBRARY.is_file(), reason="no committed results/library.toml")


@needs_results
def test_the_committed_library_is_what_the_committed_results_give():
    """~40 s: every steady run measured again, as the report measures it."""
    from analysis.reporting.library import catalogue_toml

    fresh = catalogue_toml(RESULTS)
    assert fresh == LIBRARY.read_text(), "regenerate it: chute library --write"


@needs_results
def test_every_entry_points_at_a_committed_steady_run_and_its_state():
    entries = tomllib.loads(LIBRARY.read_text())["state"]
    assert len(entries) >= 40
    paths = [e["path"] for e in entries]
    assert len(set(paths)) == len(paths)
    for e in entries:
        run = ROOT / e["path"]
        assert run.is_dir() and not run.is_symlink(), e["path"]
        assert (ROOT / e["state"]).is_file() and e["state"] == f"{e['path']}/state.npz"
        info = json.loads((run / "run_info.json").read_text())
        assert e["outcome"] in ("steady", "oscillating") and info.get("outcome") == e["outcome"]
        assert e["level"] == info.get("fidelity_level", "?")
        scene = tomllib.loads((run / "scene.toml").read_text())
        assert e["theta_deg"] == scene["channel"]["theta_deg"] and e["W"] == scene["channel"]["W"]
        if e["reached"] == "state" and "from" in e:
            assert (ROOT / e["from"]).is_dir()
    # the report's selection: one per angle where it chose a steady run
    sel = [e for e in entries if e["selected"]]
    assert len({e["theta_deg"] for e in sel}) == len(sel) >= 8


@needs_results
def test_cli_lists_and_filters():
    done = subprocess.run([str(VENV_BIN / "chute"), "library", "--theta", "16", "--level", "paper",
                           "--library", str(LIBRARY)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].split()[:2] == ["θ", "level"]
    body = [x for x in lines[1:-1]]
    assert body and all(x.startswith("16 ") and " paper " in x for x in body)
    assert "results/brodu2013/theta_deg=16/state.npz" in done.stdout


def _library(tmp_path: Path) -> Path:
    def entry(path, theta, W=68.0, level="paper", selected=False, mu_gg=0.33, side_walls=True,
              origin="drop"):
        return "\n".join([
            "[[state]]", f'origin = "{origin}"', f'path = "results/{path}"', f"theta_deg = {theta}", "mass_holdup = 4.0",
            'base = "flat"', f"side_walls = {str(side_walls).lower()}", f"W = {W}", "L = 20.0",
            f"mu_gg = {mu_gg}", f'level = "{level}"', 'regime = "unidirectional"', 'reached = "drop"',
            f"selected = {str(selected).lower()}", f'state = "results/{path}/state.npz"', ""])
    lib = tmp_path / "results" / "library.toml"
    lib.parent.mkdir()
    lib.write_text("\n".join([
        entry("cheap/theta_deg=16", 16.0, level="spc10-cal"),
        entry("paper/theta_deg=16", 16.0, selected=True),
        entry("mugg/theta_deg=16", 16.0, mu_gg=0.4),
        entry("paper/theta_deg=18", 18.0),
        entry("narrow/theta_deg=17", 17.0, W=30.0),
        entry("periodic/theta_deg=17", 17.0, side_walls=False),
        entry("down/theta_deg=15", 15.0, level="spc10-cal", origin="from above")]))
    return lib


def test_pick_state_takes_the_nearest_state_of_the_scenes_channel(tmp_path):
    from study.errors import StartError
    from study.workflow.library import pick_state
    from study.scene import load_scene

    lib = _library(tmp_path)
    scene = load_scene(REFERENCE, ["channel.theta_deg=17.2"])
    state, e = pick_state("library:16", scene, lib)
    # the report's run before the cheaper level and the other grain friction at one angle
    assert e["path"] == "results/paper/theta_deg=16"
    assert state == (tmp_path / "results" / "paper" / "theta_deg=16" / "state.npz").resolve()
    # nearest to the scene's own 17.2: 18 (the W 30 and periodic 17s are other channels)
    assert pick_state("library:nearest", scene, lib)[1]["path"] == "results/paper/theta_deg=18"
    # a scene at spc10-cal takes the state of its own level before the report's paper run
    cheap = load_scene(ROOT / "inputs" / "brodu2013" / "launch-base.toml", ["channel.theta_deg=16"])
    assert pick_state("library:nearest", cheap, lib)[1]["path"] == "results/cheap/theta_deg=16"
    assert pick_state("library:17", load_scene(REFERENCE, ["channel.W=30"]), lib)[1]["path"] == \
        "results/narrow/theta_deg=17"
    with pytest.raises(StartError, match="no state of this channel"):
        pick_state("library:16", load_scene(REFERENCE, ["channel.L=10"]), lib)
    with pytest.raises(StartError, match="library:THETA"):
        pick_state("library:sixteen", scene, lib)
    with pytest.raises(StartError, match="no library"):
        pick_state("library:16", scene, tmp_path / "none.toml")


def test_pick_state_keeps_to_the_branch_asked(tmp_path):
    from study.errors import StartError
    from study.workflow.library import pick_state
    from study.scene import load_scene

    lib = _library(tmp_path)
    scene = load_scene(REFERENCE, ["channel.theta_deg=16"])
    # without a branch the 16 deg drop state; on the branch from above the 15 deg one, the
    # only state of this channel whose history began above, although 1 deg further away
    assert pick_state("library:nearest", scene, lib)[1]["path"] == "results/paper/theta_deg=16"
    assert pick_state("library:nearest:from-above", scene, lib)[1]["path"] == "results/down/theta_deg=15"
    assert pick_state("library:18:drop", scene, lib)[1]["path"] == "results/paper/theta_deg=18"
    assert pick_state("library:16:unidirectional", scene, lib)[1]["path"] == "results/paper/theta_deg=16"
    with pytest.raises(StartError, match="no state of this channel on branch 'convective'.*drop, from-above"):
        pick_state("library:16:convective", scene, lib)


@needs_results
def test_chute_run_refuses_a_library_start_it_cannot_resolve_before_writing(tmp_path):
    out = tmp_path / "run"
    done = subprocess.run([str(VENV_BIN / "chute"), "run", str(REFERENCE), "--set", "channel.W=30",
                           "--start-from", "library:16", "--out", str(out)],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 2 and "no state of this channel" in done.stderr, done.stderr
    assert not out.exists()


def test_a_tie_in_angle_goes_to_the_lower_angle_not_to_the_path_spelling(tmp_path):
    """21.5 deg is 0.5 from both 21 and 22: the lower angle's state (lower energy, inside
    the paper's criterion for a start) whatever the paths, which used to decide (session
    30's library example took results/brodu2013-ff/theta_deg=22 by string order)."""
    from study.workflow.library import pick_state
    from study.scene import load_scene

    lib = tmp_path / "results" / "library.toml"
    lib.parent.mkdir()
    rows = []
    for path, theta in (("a/theta_deg=22", 22.0), ("b/theta_deg=21", 21.0), ("c/theta_deg=23", 23.0)):
        rows += ["[[state]]", f'path = "results/{path}"', f"theta_deg = {theta}", "mass_holdup = 4.0",
                 'base = "flat"', "side_walls = true", "W = 68.0", "L = 20.0", "mu_gg = 0.33",
                 'level = "paper"', 'regime = "convective"', 'reached = "drop"', 'origin = "drop"',
                 "selected = true", f'state = "results/{path}/state.npz"', ""]
    lib.write_text("\n".join(rows))
    assert pick_state("library:nearest", load_scene(REFERENCE, ["channel.theta_deg=21.5"]), lib)[1]["path"] \
        == "results/b/theta_deg=21"
    assert pick_state("library:22.5", load_scene(REFERENCE, []), lib)[1]["path"] == "results/a/theta_deg=22"
    assert pick_state("library:22.2", load_scene(REFERENCE, []), lib)[1]["path"] == "results/a/theta_deg=22"


def test_the_sweep_catalogue_names_every_directory_says_what_it_varies_and_refuses_gaps(tmp_path):
    """library.toml's [[sweep]] entries: the hand-written role and purpose (results/sweeps.toml)
    beside what the points say. A sweep of W = 30 at two angles reads `channel.W = 30.0`
    and both angles; the paper's own scene varies nothing; a directory without an entry,
    an entry without a directory and an unknown role each stop the catalogue, named."""
    import shutil

    from analysis.reporting.library import ROLES, catalogue_toml, read_sweeps, sweep_entries
    from analysis.synthetic import SyntheticFlow, write_run

    root = tmp_path
    (root / "inputs" / "brodu2013").mkdir(parents=True)
    shutil.copy(ROOT / "inputs" / "brodu2013" / "reference.toml", root / "inputs" / "brodu2013")
    results = root / "results"
    write_run(results / "paper" / "theta_deg=16", SyntheticFlow.unidirectional(16.0))
    for th in (17.0, 19.0):
        write_run(results / "narrow" / f"theta_deg={th:g}", SyntheticFlow.unidirectional(th, W=30.0))
    (results / "notes").mkdir()
    (results / "reproduction").mkdir()  # the selection: not a sweep
    cat = results / "sweeps.toml"
    cat.write_text('[[sweep]]\nname = "paper"\nrole = "report"\npurpose = "the paper\'s scene"\n\n'
                   '[[sweep]]\nname = "narrow"\nrole = "variant"\npurpose = "W = 30"\n\n'
                   '[[sweep]]\nname = "notes"\nrole = "notes"\npurpose = "a note"\n')
    by = {e["name"]: e for e in sweep_entries(results, states=[])}
    assert list(by) == ["narrow", "notes", "paper"]
    assert by["narrow"]["points"] == 2 and by["narrow"]["theta_deg"] == [17.0, 19.0]
    assert "channel.W = 30.0" in by["narrow"]["varies"]
    assert not any(v.startswith("channel.W") for v in by["paper"]["varies"])
    assert by["notes"]["points"] == 0 and "theta_deg" not in by["notes"]
    text = catalogue_toml(results)
    (results / "library.toml").write_text(text)
    assert [e["role"] for e in read_sweeps(results / "library.toml")] == ["variant", "notes", "report"]
    assert all(e["role"] in ROLES for e in read_sweeps(results / "library.toml"))
    (results / "new").mkdir()
    with pytest.raises(ValueError, match="no entry for new"):
        sweep_entries(results, states=[])
    shutil.rmtree(results / "new")
    shutil.rmtree(results / "notes")
    with pytest.raises(ValueError, match="entries without a directory: notes"):
        sweep_entries(results, states=[])
    cat.write_text(cat.read_text().replace('"variant"', '"interesting"').replace(
        '[[sweep]]\nname = "notes"\nrole = "notes"\npurpose = "a note"\n', ""))
    with pytest.raises(ValueError, match="role 'interesting'; one of report"):
        sweep_entries(results, states=[])
