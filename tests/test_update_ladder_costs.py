"""bench/update_ladder_costs.py on a copy of inputs/fidelity/rules.toml with fake measured
costs: every field it writes (cost_paper, cost_measured_on, speedup,
speedup_lammps_styles), nothing else changed, the ladder's own speed-up kept as
speedup_lammps_styles on a second update (it was overwritten by the first update's
re-measured speedup), and the run picked from a JSON of several runs (the first one was
taken for every class). No LAMMPS, no timing."""

import importlib.util
import json
import shutil
import tomllib
from pathlib import Path

import pytest
import xarray as xr

from conftest import ROOT

_PATH = ROOT / "bench" / "update_ladder_costs.py"
_spec = importlib.util.spec_from_file_location("update_ladder_costs", _PATH)
ulc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ulc)

RULES = ROOT / "inputs" / "fidelity" / "rules.toml"
WRITTEN_CLASS = ("cost_paper", "cost_measured_on")
WRITTEN_LEVEL = ("speedup", "speedup_lammps_styles")


def _fake_json(path: Path, runs: dict[str, dict[str, float]]) -> Path:
    """A contact_speed --levels JSON: {run: {level: CPU-s per sqrt(D/g)}}, as
    cpu_per_step and dt (a level's dt differs from the paper's, as a ladder's does)."""
    data = {}
    for run, costs in runs.items():
        data[run] = {"new": {"rate": 1.0}}  # the variants' entry, ignored
        levels = {}
        for i, (lv, c) in enumerate(costs.items()):
            dt = 1e-4 * (1 + i)
            levels[lv] = {"dt": dt, "cpu_per_step": c * dt}
        data[run + ":levels"] = levels
    path.write_text(json.dumps(data))
    return path


def _strip(d: dict, keys) -> dict:
    return {k: v for k, v in d.items() if k not in keys}


def _ladder_speedups(cls: dict) -> dict[str, float]:
    with xr.open_dataset(ROOT / cls["ladder"]) as ds:
        return {name: float(ds.sel(level=name).speedup) for name in cls["levels"]}


COSTS16 = {"paper": 12.0, "kn2e4": 4.0, "kn5e3": 3.0, "kn5e3-spc25": 1.5, "kn5e4": 6.0,
           "spc10": 2.4, "spc25": 8.0, "spc10-cal": 2.5, "hooke": 11.0}
COSTS21 = {"paper": 9.0, "hooke": 5.0, "kn2e4": 3.0, "kn5e3": 2.0, "kn5e3-spc25": 1.2,
           "kn5e4": 6.0, "spc10": 1.5, "spc25": 4.5, "spc10-cal": 1.4}


@pytest.fixture
def rules(tmp_path):
    p = tmp_path / "rules.toml"
    shutil.copy(RULES, p)
    return p


def _check(before: dict, after: dict, cls: str, costs: dict[str, float], json_path: Path, run: str,
           ladder: dict[str, float]) -> None:
    b, a = before["classes"][cls], after["classes"][cls]
    assert a["cost_paper"] == pytest.approx(costs["paper"], rel=5e-4)
    assert str(json_path) in a["cost_measured_on"] and run in a["cost_measured_on"]
    assert _strip(a, (*WRITTEN_CLASS, "levels")) == _strip(b, (*WRITTEN_CLASS, "levels"))
    assert set(a["levels"]) == set(b["levels"])
    for name, lv in a["levels"].items():
        old = b["levels"][name]
        assert _strip(lv, WRITTEN_LEVEL) == _strip(old, WRITTEN_LEVEL), name
        if name in costs:
            assert lv["speedup"] == pytest.approx(costs["paper"] / costs[name], rel=5e-4), name
            # the ladder's own speed-up, whatever updates came before
            assert lv["speedup_lammps_styles"] == pytest.approx(ladder[name], rel=1e-3), name
        else:  # not re-measured: as it was
            assert lv == old, name
            assert lv.get("speedup_lammps_styles", lv["speedup"]) == pytest.approx(ladder[name], rel=1e-3), name


def test_update_writes_every_field_and_keeps_the_ladders_speedup(rules, tmp_path):
    before = tomllib.loads(rules.read_text())
    ladders = {c: _ladder_speedups(before["classes"][c]) for c in ("unidirectional", "convective", "narrow_channel")}
    one = _fake_json(tmp_path / "one.json", {"/x/cost/16": COSTS16, "/x/cost/21": COSTS21})
    # narrow_channel has never been updated (no speedup_lammps_styles yet); spc25 not measured
    narrow = {k: v for k, v in COSTS16.items() if k != "spc25"}
    other = _fake_json(tmp_path / "narrow.json", {"/x/narrow": narrow})
    args = [f"unidirectional={one}@16", f"convective={one}@21", f"narrow_channel={other}", "--rules", str(rules)]
    assert ulc.main(args) == 0
    first = tomllib.loads(rules.read_text())
    _check(before, first, "unidirectional", COSTS16, one, "/x/cost/16", ladders["unidirectional"])
    _check(before, first, "convective", COSTS21, one, "/x/cost/21", ladders["convective"])
    _check(before, first, "narrow_channel", narrow, other, "/x/narrow", ladders["narrow_channel"])
    assert "speedup_lammps_styles" not in first["classes"]["narrow_channel"]["levels"]["spc25"]
    for c in before["classes"]:  # the other classes and every steady table untouched
        if c not in ladders:
            assert first["classes"][c] == before["classes"][c], c
        if "steady" in before["classes"][c]:
            assert first["classes"][c]["steady"] == before["classes"][c]["steady"], c

    # a second update with other costs: speedup_lammps_styles stays the ladder's (it took
    # the first update's speedup before the fix)
    halved = {k: (v if k == "paper" else v / 2) for k, v in COSTS16.items()}
    two = _fake_json(tmp_path / "two.json", {"/y/16": halved})
    assert ulc.main([f"unidirectional={two}", "--rules", str(rules)]) == 0
    second = tomllib.loads(rules.read_text())
    _check(before, second, "unidirectional", halved, two, "/y/16", ladders["unidirectional"])
    assert second["classes"]["convective"] == first["classes"]["convective"]

    # the same costs again: the file does not change
    text = rules.read_text()
    assert ulc.main([f"unidirectional={two}", "--rules", str(rules)]) == 0
    assert rules.read_text() == text


def test_the_committed_rules_keep_the_ladders_speedup():
    """What tests/test_fidelity_rules.py checks, for the updated classes: the committed
    speedup_lammps_styles are the ladders' (no earlier run overwrote them)."""
    data = tomllib.loads(RULES.read_text())
    for c in ("unidirectional", "convective"):
        ladder = _ladder_speedups(data["classes"][c])
        for name, lv in data["classes"][c]["levels"].items():
            assert lv.get("speedup_lammps_styles", lv["speedup"]) == pytest.approx(ladder[name], rel=1e-3)


def test_a_json_of_several_runs_needs_the_run(rules, tmp_path, capsys):
    text = rules.read_text()
    both = _fake_json(tmp_path / "both.json", {"/x/cost/16": COSTS16, "/x/cost/21": COSTS21})
    assert ulc.main([f"unidirectional={both}", "--rules", str(rules)]) == 2
    assert "2 runs match" in capsys.readouterr().err
    assert ulc.main([f"unidirectional={both}@6", "--rules", str(rules)]) == 2  # not a path's end
    assert ulc.main([f"nonsense={both}@16", "--rules", str(rules)]) == 2
    assert ulc.main([f"unidirectional={both}@16", "--rules", str(rules), "--dry-run"]) == 0
    assert rules.read_text() == text
    with pytest.raises(ValueError, match="paper"):
        ulc.update(text, "unidirectional", {"kn2e4": 1.0}, "x")
