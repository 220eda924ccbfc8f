"""inputs/fidelity/rules.toml states only what its ladder's fidelity.nc measured."""

from __future__ import annotations

import tomllib

import pytest
import xarray as xr

from conftest import ROOT

RULES = ROOT / "inputs" / "fidelity" / "rules.toml"


def test_rules_match_their_measured_ladders():
    data = tomllib.loads(RULES.read_text())
    assert data["classes"], "no class"
    for cname, cls in data["classes"].items():
        with xr.open_dataset(ROOT / cls["ladder"]) as ds:
            for name, lv in cls["levels"].items():
                got = ds.sel(level=name)
                # rules quote the ladder rounded to 2-3 significant digits
                assert lv["max_relative_error"] == pytest.approx(float(got.max_relative_error), rel=0.01), name
                assert lv["speedup"] == pytest.approx(float(got.speedup), rel=0.01), name


def test_describe_quotes_the_matching_level():
    from study import load_scene
    from study.fidelity import describe

    s = load_scene(ROOT / "inputs/brodu2013/reference.toml",
                   ["material.grain_grain.k_n=2e4", "material.grain_wall.k_n=2e4",
                    "numerics.dt=none", "numerics.steps_per_contact=49.675"])
    assert "level 'kn2e4'" in describe(s)
