"""The plans of the 2015 (theta, holdup) map (inputs/brodu2015/campaign/, issue 41): both
load from their package path; the coarse grid is the 36 distinct points of theta 20-45 by 5
x holdup 2-12 by 2 from the drop, at one level whose name its run directory carries,
cheapest holdup first; the corners run each corner at the paper's settings and at
spc10-cal, from the drop, until steady with a ceiling and checkpoints every 50, and their
runs at a level are the coarse map's points at that level (same directory, same scene).
Loads plans and scenes only: runs nothing."""

from __future__ import annotations

import itertools

import pytest

from study.scene import load_scene
from study.workflow.plan import load_plan

from conftest import ROOT

CAMPAIGN = ROOT / "inputs" / "brodu2015" / "campaign"
THETAS = (20, 25, 30, 35, 40, 45)
HOLDUPS = (2, 4, 6, 8, 10, 12)
CORNERS = {(20, 12), (40, 6), (40, 2)}


def _scene(job):
    return load_scene(job.scene, list(job.overrides))


def _level(scene) -> str:
    """The fidelity level a resolved scene is at: the paper's dt, or spc10-cal's."""
    n, gg = scene.numerics, scene.material.grain_grain
    if n.steps_per_contact is None and n.dt == pytest.approx(1.0e-4):
        return "paper"
    if n.steps_per_contact == 10.0 and gg.dashpot_e_n is not None:
        return "spc10-cal"
    return f"other (dt {scene.dt:.3g})"


def _point(scene) -> tuple[int, int]:
    return round(scene.channel.theta_deg), round(scene.channel.mass_holdup)


@pytest.fixture(scope="module")
def coarse():
    return load_plan("brodu2015/campaign/coarse.toml")


@pytest.fixture(scope="module")
def corners():
    return load_plan("brodu2015/campaign/corners.toml")


def test_both_plans_are_found_by_their_package_path():
    for name in ("coarse", "corners"):
        assert load_plan(f"brodu2015/campaign/{name}.toml").path.resolve() == \
            (CAMPAIGN / f"{name}.toml").resolve()


def test_the_coarse_grid_is_36_distinct_points_from_the_drop_at_one_level(coarse):
    scenes = [_scene(j) for j in coarse.jobs]
    points = [_point(s) for s in scenes]
    assert len(points) == 36 and set(points) == set(itertools.product(THETAS, HOLDUPS))
    assert all(j.start is None for j in coarse.jobs), "every coarse point starts from the drop"
    levels = {_level(s) for s in scenes}
    assert len(levels) == 1, f"the map is at one level, got {levels}"
    level = levels.pop()
    group = {j.name.split("/")[0] for j in coarse.jobs}
    assert group == {f"brodu2015-map-{level.replace('-', '')}"}, (
        f"coarse.toml's run directory {group} does not carry its level {level!r}: change the "
        f"name with the level (brodu2015-map-<level without '-'>)")
    # the cheapest first: the holdup (the grain count) never decreases along the plan
    holdups = [p[1] for p in points]
    assert holdups == sorted(holdups)
    for s in scenes:
        assert s.run.until == "steady" and s.run.duration == 3000.0
        assert s.run.steady_window == 25.0 and s.run.windows_after_steady == 20
        assert s.channel.W == 68.0 and s.channel.L == 20.0 and s.channel.base == "flat"
        assert s.channel.side_walls


def test_each_corner_runs_at_the_papers_settings_and_at_spc10cal_from_the_drop(corners):
    seen = {}
    for j in corners.jobs:
        s = _scene(j)
        seen.setdefault(_point(s), set()).add(_level(s))
        assert j.start is None, f"{j.name}: a corner starts from the drop"
        assert s.run.until == "steady" and s.run.duration == 3000.0 and s.run.checkpoint_every == 50.0
        assert j.name.split("/")[0] == f"brodu2015-map-{_level(s).replace('-', '')}"
    assert set(seen) == CORNERS
    for point, levels in seen.items():
        assert levels == {"paper", "spc10-cal"}, (point, levels)


def test_a_corner_at_the_maps_level_is_the_maps_point(coarse, corners):
    """Same run directory and same physics: the coarse plan skips a complete corner run
    instead of running the point twice, and would resume a partial one."""
    by_name = {j.name: j for j in coarse.jobs}
    shared = [j for j in corners.jobs if j.name in by_name]
    assert len(shared) == 3  # the three corners at the default level, spc10-cal
    for j in shared:
        a, b = _scene(j).to_dict(), _scene(by_name[j.name]).to_dict()
        assert a == b, j.name
