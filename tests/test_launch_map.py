"""The branch map of launched starts (analysis/launch_map.py, `chute launch-map`) on
synthetic runs with known answers: a fast-side run whose KE still falls is undecided, not
fast; the critical launch velocity is bracketed between the largest U0 ending slow and the
smallest ending fast; an angle where every run ends slow gives a bracket open above; the
start's KE is read from the run's initial data file; the branches' states are those of the
run's own channel and numerics. No LAMMPS."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
import xarray as xr

from analysis.launch_map import (Branches, Reference, branch_references, branch_verdict, brackets,
                                 data_file_kinetic_energy, ke_trend, map_dataset, map_row)
from analysis.stats import Estimate
from analysis.summary import RunData
from analysis.synthetic import SyntheticFlow, make_fields, scene_toml
from study.rundir import RunDir

T_END = 1500.0
FLOW = SyntheticFlow.unidirectional(theta_deg=16.0, W=12.0, grid=0.5, n_windows=15, window=100.0,
                                    t_steady=0.0, kinetic_energy=5.0)
SLOW_KE, FAST_KE = 0.6, 26.0  # the midpoint is 13.3


def _library(theta: float = 16.0) -> list[dict]:
    common = dict(theta_deg=theta, W=FLOW.W, L=FLOW.L, mass_holdup=4.0, base="flat", side_walls=True,
                  mu_gg=0.33, level="spc10-cal")
    return [
        dict(common, origin="drop", reached="drop", kinetic_energy=SLOW_KE, kinetic_energy_error=0.05,
             mu_w=0.23, path="results/slow/theta_deg=16", regime="oscillating", averaging_time=500.0),
        dict(common, origin="from above", reached="state", kinetic_energy=FAST_KE, kinetic_energy_error=0.2,
             mu_w=0.32, path="results/fast/theta_deg=16", regime="unidirectional", averaging_time=500.0),
        # not this run's: other numerics, other grain-grain friction
        dict(common, level="paper", origin="drop", reached="drop", kinetic_energy=9.0, path="results/paper"),
        dict(common, mu_gg=0.4, origin="from above", reached="drop", kinetic_energy=40.0, path="results/mu04"),
    ]


@pytest.fixture(scope="module")
def fields():
    return make_fields(FLOW)


def _scene(U0: float, arrangement: str = "random", seed: int = 1, duration: float = T_END) -> dict:
    scene = tomllib.loads(scene_toml(FLOW))
    scene["initial"].update(launch_velocity=float(U0), arrangement=arrangement, velocity=0.1)
    scene["numerics"]["seed"] = seed
    scene["run"] = {"duration": duration}
    return scene


def _series(ke_of_t, t_end: float = T_END, noise: float = 0.01, seed: int = 0) -> xr.Dataset:
    t = np.arange(0.5, t_end + 0.25, 0.5)
    rng = np.random.default_rng(seed)
    ke = ke_of_t(t) * (1.0 + noise * rng.standard_normal(t.size))
    return xr.Dataset({"kinetic_energy": ("t", ke)}, coords={"t": t}, attrs={"theta_deg": FLOW.theta_deg})


def _run(tmp_path, fields, U0, ke_of_t, *, t_end=T_END, name=None, **scene_kw) -> RunData:
    path = tmp_path / (name or f"theta=16_U0={U0:g}")
    return RunData(path=path, fields=fields, timeseries=_series(ke_of_t, t_end), scene=_scene(U0, **scene_kw),
                   info={"fidelity_level": "spc10-cal"})


def _flat(level):
    return lambda t: np.full(t.size, float(level))


def _row(tmp_path, fields, U0, ke_of_t, **kw):
    run = _run(tmp_path, fields, U0, ke_of_t, **kw)
    return map_row(run, branch_references(_library(), run))


def test_a_fast_side_run_that_still_falls_is_undecided_not_fast(tmp_path, fields):
    # KE 25 at t = 1000 falling to 17.5 at 1500: above the midpoint 13.3 all along
    falling = _row(tmp_path, fields, 6, lambda t: 40.0 - 0.015 * t)
    assert falling.ke.value > 13.3 and falling.trend.moving and falling.trend.direction == "falling"
    assert falling.verdict == "undecided"
    assert "falling towards the slow branch" in falling.reason
    steady = _row(tmp_path, fields, 6, _flat(25.0))
    assert steady.verdict == "fast" and not steady.trend.moving
    assert steady.position == pytest.approx((25.0 - SLOW_KE) / (FAST_KE - SLOW_KE), abs=0.01)


def test_a_slow_side_run_falling_further_is_slow_and_one_rising_towards_fast_is_not(tmp_path, fields):
    down = _row(tmp_path, fields, 4, lambda t: 10.0 - 0.005 * t)
    assert down.verdict == "slow" and "away from the fast branch" in down.reason
    up = _row(tmp_path, fields, 4, lambda t: 0.01 * t - 3.0)
    assert up.ke.value < 13.3 and up.verdict == "undecided" and "towards the fast branch" in up.reason


def _mid_library(mu_slow: float | None = 0.27, mu_fast: float | None = 0.35) -> list[dict]:
    """The branches of `_library` with committed mu_w placing the synthetic run's 0.31 at
    the middle (position 0.5), or without mu_w (None)."""
    lib = _library()[:2]
    lib[0], lib[1] = dict(lib[0], mu_w=mu_slow), dict(lib[1], mu_w=mu_fast)
    return [{k: v for k, v in e.items() if v is not None} for e in lib]


def test_a_flat_state_in_the_middle_of_both_scales_is_between_not_slow(tmp_path, fields):
    # slow 0.6, fast 26: the middle third of the log scale is KE 2.1-7.4; flat KE 4 is 0.50
    run = _run(tmp_path, fields, 4, _flat(4.0))
    row = map_row(run, branch_references(_mid_library(), run))
    assert row.mu_w.value == pytest.approx(0.31)
    assert row.log_position == pytest.approx(np.log(4.0 / 0.6) / np.log(26.0 / 0.6), abs=0.01)
    assert row.mu_w_position == pytest.approx(0.5, abs=0.01)
    assert row.position == pytest.approx((4.0 - 0.6) / 25.4, abs=0.01)  # the linear scale says slow side
    assert row.verdict == "between" and "a steady level on neither branch" in row.reason
    # the same KE falling is not a level: the side rule, away from the fast branch
    falling = map_row(r := _run(tmp_path, fields, 4, lambda t: 12.0 - 0.0055 * t), branch_references(_mid_library(), r))
    assert 2.1 < falling.ke.value < 7.4 and falling.trend.moving and falling.verdict == "slow"
    # mu_w on a branch vetoes (the default library: 0.31 sits at 0.89 between 0.23 and 0.32)
    on_branch = _row(tmp_path, fields, 4, _flat(4.0))
    assert on_branch.mu_w_position == pytest.approx(0.89, abs=0.01) and on_branch.verdict == "slow"
    # no committed mu_w: the KE alone decides; outside the band the side rule stays
    bare = map_row(run, branch_references(_mid_library(None, None), run))
    assert np.isnan(bare.mu_w_position) and bare.verdict == "between" and "no μ_w to compare" in bare.reason
    low = map_row(r := _run(tmp_path, fields, 2, _flat(1.5)), branch_references(_mid_library(), r))
    assert low.log_position < 1 / 3 and low.verdict == "slow"
    (b,) = brackets([row, low])
    assert b.between == (4.0,) and b.slow_below == 2.0
    assert b.text == "U_c > 2 (open above: no run ended fast); between the branches at U0 = 4"
    ds = map_dataset([row, low], [b])
    assert list(ds["verdict"].values) == ["between", "slow"]
    assert float(ds["branch_mu_w_position"][0]) == pytest.approx(0.5, abs=0.01)


def test_the_critical_launch_velocity_is_bracketed(tmp_path, fields):
    rows = [_row(tmp_path, fields, 0, _flat(0.8)), _row(tmp_path, fields, 2, _flat(1.5)),
            _row(tmp_path, fields, 4, lambda t: 40.0 - 0.015 * t),  # fast side, still falling
            _row(tmp_path, fields, 6, _flat(24.0)), _row(tmp_path, fields, 8, _flat(27.0))]
    assert [r.verdict for r in rows] == ["slow", "slow", "undecided", "fast", "fast"]
    (b,) = brackets(rows)
    assert (b.theta, b.arrangement, b.seed, b.runs) == (16.0, "random", 1, 5)
    assert b.slow_below == 2.0 and b.fast_above == 6.0 and b.monotonic
    assert b.undecided == (4.0,)
    assert b.text == "2 < U_c ≤ 6; undecided at U0 = 4"
    ds = map_dataset(rows, [b])
    assert float(ds["U_c_above"][0]) == 2.0 and float(ds["U_c_at_most"][0]) == 6.0
    assert list(ds["verdict"].values) == ["slow", "slow", "undecided", "fast", "fast"]


def test_an_angle_where_every_run_ends_slow_has_a_bracket_open_above(tmp_path, fields):
    rows = [_row(tmp_path, fields, u, _flat(k)) for u, k in ((0, 0.7), (2, 1.1), (4, 3.5))]
    assert {r.verdict for r in rows} == {"slow"}
    (b,) = brackets(rows)
    assert b.slow_below == 4.0 and b.fast_above is None
    assert b.text == "U_c > 4 (open above: no run ended fast)"
    assert np.isnan(float(map_dataset(rows, [b])["U_c_at_most"][0]))


def test_brackets_are_per_arrangement_and_seed_and_say_when_not_monotonic(tmp_path, fields):
    rows = [_row(tmp_path, fields, 2, _flat(25.0), name="a"), _row(tmp_path, fields, 4, _flat(0.9), name="b"),
            _row(tmp_path, fields, 4, _flat(25.0), name="c", arrangement="lattice", seed=2013)]
    lattice, random = brackets(rows)
    assert lattice.arrangement == "lattice" and lattice.text == "U_c ≤ 4 (open below: no run ended slow)"
    assert not random.monotonic and random.text.startswith("not monotonic: slow at U0 = 4, fast at 2")


def test_in_progress_arrested_and_unreferenced_runs(tmp_path, fields):
    short = _row(tmp_path, fields, 6, _flat(25.0), t_end=800.0)
    assert not short.complete and short.verdict == "undecided"
    assert short.reason.startswith("in progress (t = 800 of 1500); so far: fast")
    arrested = _run(tmp_path, fields.assign_attrs(outcome="arrested"), 0, _flat(1e-5))
    row = map_row(arrested, branch_references(_library(), arrested))
    assert row.regime == "arrested" and row.verdict == "slow"
    lone = _run(tmp_path, fields, 6, _flat(25.0))
    row = map_row(lone, branch_references(_library(theta=17.0), lone))
    assert row.verdict == "undecided" and "no committed state from the drop at 16 deg" in row.reason


def test_the_branches_are_the_runs_own_channel_and_numerics(tmp_path, fields):
    b = branch_references(_library(), _run(tmp_path, fields, 0, _flat(1.0)))
    assert b.slow.path == "results/slow/theta_deg=16" and b.fast.path == "results/fast/theta_deg=16"
    assert b.distinct and b.midpoint == pytest.approx(13.3)
    same = Branches(theta=20.0, slow=Reference(48.5, 0.1, 0.36, "s", "drop", "convective"),
                    fast=Reference(48.8, 0.1, 0.37, "f", "from above", "convective"))
    verdict, why = branch_verdict(Estimate(value=48.0, error=0.1), None, same)
    assert not same.distinct and verdict == "undecided" and why.startswith("no two branches")


def test_the_start_kinetic_energy_is_read_from_the_initial_data_file(tmp_path, fields):
    run = _run(tmp_path, fields, 4, _flat(1.0))
    run.path.mkdir(parents=True)
    # two flowing grains (d = 1 and 2, density 6/pi: m = d^3) and a fixed one (type 2)
    RunDir(run.path).initial_data.write_text(
        "test\n\n3 atoms\n2 atom types\n\nAtoms # sphere\n\n"
        "1 1 1.0 1.909859317102744 0 0 1\n2 1 2.0 1.909859317102744 1 0 1\n3 2 1.0 1.909859317102744 2 0 0\n"
        "\nVelocities\n\n1 4 0 0 0 0 0\n2 3 0 4 0 0 0\n3 9 9 9 0 0 0\n")
    ke, n = data_file_kinetic_energy(RunDir(run.path).initial_data)
    assert n == 2 and ke == pytest.approx((0.5 * 1 * 16 + 0.5 * 8 * 25) / 2)
    row = map_row(run, branch_references(_library(), run))
    assert row.ke0_source == "initial data" and row.ke0 == pytest.approx(ke)
    no_file = map_row(_run(tmp_path, fields, 4, _flat(1.0), name="elsewhere"))
    assert no_file.ke0_source.startswith("scene") and no_file.ke0 == pytest.approx(0.5 * 16 + 1.5 * 0.01)


def test_the_trend_rule_is_the_reports(tmp_path, fields):
    ts = _series(lambda t: 10.0 - 0.001 * t)  # -5.3 % over 1000-1500: moving, just
    tr = ke_trend(ts, 1000.0, 1500.0)
    assert tr.relative_drift == pytest.approx(-0.5 / 9.25, rel=0.1) and tr.moving
    assert not ke_trend(_series(_flat(10.0)), 1000.0, 1500.0).moving


def test_chute_launch_map_writes_table_figure_and_netcdf(tmp_path):
    """The writer on run directories on disk and a library file: one row per run, the
    bracket, the figure byte for byte the same when redrawn."""
    from analysis.reporting.launch_map import main
    from analysis.reporting.library import library_toml
    from analysis.synthetic import make_timeseries

    small = SyntheticFlow.unidirectional(theta_deg=16.0, W=12.0, grid=0.5, n_windows=10, window=100.0,
                                         t_steady=500.0, kinetic_energy=5.0)
    f = make_fields(small)
    base = make_timeseries(small, dt_sample=0.5)
    maps = tmp_path / "map"
    for U0, level in ((0, 0.8), (4, 2.0), (6, 25.0)):
        d = maps / f"theta=16_U0={U0}_random_seed=1"
        d.mkdir(parents=True)
        run = RunDir(d)
        run.scene.write_text(scene_toml(small).replace(
            "[initial]\ndrop_height = 2.0\n",
            f"[initial]\ndrop_height = 2.0\nvelocity = 0.1\nlaunch_velocity = {U0}.0\narrangement = \"random\"\n")
            .replace("seed = 2013", "seed = 1") + "\n[run]\nduration = 1500.0\n")
        f.to_netcdf(run.fields)
        ts = base.copy()
        ts["kinetic_energy"] = ("t", np.full(ts.sizes["t"], level))
        ts.to_netcdf(run.timeseries)
        run.run_info.write_text('{"fidelity_level": "spc10-cal"}')
    lib = tmp_path / "library.toml"
    lib.write_text(library_toml([{k: v for k, v in e.items()} for e in _library()[:2]]))
    out = tmp_path / "out"
    assert main([str(maps), "--out", str(out), "--library", str(lib)]) == 0
    md = (out / "launch_map.md").read_text()
    assert md.count("\n| 16 | ") == 3 + 1  # three runs and one bracket
    assert "| 16 | random | 1 | 3 | 4 | 6 | 4 < U_c ≤ 6 |" in md
    assert "Snapshot: none given" in md
    png = (out / "launch_map.png").read_bytes()
    with xr.open_dataset(out / "launch_map.nc") as ds:
        assert list(ds["verdict"].values) == ["slow", "slow", "fast"]
        assert [str(v) for v in ds["run"].values][0] == "map/theta=16_U0=0_random_seed=1"
    assert main([str(maps), "--out", str(out), "--library", str(lib)]) == 0
    assert (out / "launch_map.png").read_bytes() == png
    assert main([str(tmp_path / "nothing"), "--out", str(out), "--library", str(lib)]) == 2


def _long_run(d, ke_of_t, t_end=3600.0, started_from=None):
    d.mkdir(parents=True)
    run = RunDir(d)
    run.scene.write_text(scene_toml(FLOW))
    _series(ke_of_t, t_end).to_netcdf(run.timeseries)
    if started_from:
        run.started_from.write_text(started_from + "\n")
    return d


def test_long_runs_are_judged_on_their_whole_record_and_its_late_half(tmp_path):
    """Issue 36 item 2: steady (flat over the record and its late half), a long transient
    (falls, then flat over the late half: what it settled to), still moving late."""
    from analysis.reporting.launch_map import long_run

    steady = long_run(_long_run(tmp_path / "fast16-long", _flat(28.0),
                                started_from="results:brodu2013-spc10cal-down/theta_deg=16/state.npz"))
    assert steady.verdict.startswith("**steady**") and not steady.whole.moving
    assert steady.start == "results:brodu2013-spc10cal-down/theta_deg=16/state.npz"
    assert len(steady.blocks) == 17 and steady.blocks[0] == pytest.approx(28.0, rel=0.01)
    # 18.5 falling to 13 by t = 1,600, then flat: the whole record moves, its late half does not
    transient = long_run(_long_run(tmp_path / "fast15-long",
                                   lambda t: np.where(t < 1600.0, 18.5 - 5.5 * t / 1600.0, 13.0)))
    assert transient.whole.moving and transient.whole.direction == "falling" and not transient.late.moving
    assert "long transient" in transient.verdict and "at KE 13" in transient.verdict
    assert transient.start == "the drop"
    # flat, then rising by 20 % over the late half: not steady, whatever the whole says
    rising = long_run(_long_run(tmp_path / "rising",
                                lambda t: 20.0 * (1.0 + 0.2 * np.clip(t - 1800.0, 0.0, None) / 1800.0)))
    assert rising.late.moving and rising.verdict.startswith("**still rising**")


def test_the_reports_section_holds_the_long_runs_and_the_map(tmp_path, fields):
    from analysis.reporting.launch_map import report_section
    from analysis.reporting.library import library_toml

    launch = tmp_path / "results" / "launch"
    _long_run(launch / "fast16-long", _flat(28.0))
    _long_run(launch / "map-long" / "theta=16_U0=6_random_seed=1", _flat(8.0), t_end=3500.0)
    d = launch / "map" / "theta=16_U0=4_random_seed=1"
    d.mkdir(parents=True)
    run = RunDir(d)
    run.scene.write_text(scene_toml(FLOW).replace(
        "[initial]\ndrop_height = 2.0\n",
        "[initial]\ndrop_height = 2.0\nvelocity = 0.1\nlaunch_velocity = 4.0\narrangement = \"random\"\n")
        .replace("seed = 2013", "seed = 1") + "\n[run]\nduration = 1500.0\n")
    fields.to_netcdf(run.fields)
    _series(_flat(2.0)).to_netcdf(run.timeseries)
    run.run_info.write_text('{"fidelity_level": "spc10-cal"}')
    (tmp_path / "results" / "library.toml").write_text(library_toml(_library()[:2]))
    md = report_section(launch, link="../launch/launch_map.md")
    assert md.startswith("## Which start leads where")
    assert "[launch_map.md](../launch/launch_map.md)" in md
    assert md.count("| **steady** over its whole record") == 2  # the two long runs
    assert "| 16 | 4 | random | 1 | 8.02* | 2 ± " in md and "| **slow** |" in md  # design KE: 8 + 0.015
    assert "| 16 | random | 1 | 1 | U_c > 4" in md
    assert "branches/structure.md" not in md  # no structure file beside launch/: no link
    (tmp_path / "results" / "branches").mkdir()
    (tmp_path / "results" / "branches" / "structure.md").write_text("# structure\n")
    md = report_section(launch, link="../launch/launch_map.md")
    assert "[branches/structure.md](../branches/structure.md)" in md
    assert report_section(tmp_path / "nothing") == ""


def test_a_fast_end_from_a_start_above_the_fast_state_is_marked_outside_the_criterion(tmp_path, fields):
    # U0 = 8: design KE 32 > the fast state's 26 (the paper's criterion excludes it)
    slow = _row(tmp_path, fields, 4, _flat(1.0))
    fast = _row(tmp_path, fields, 8, _flat(26.0), name="theta=16_U0=8")
    assert slow.within_criterion is True and fast.within_criterion is False and fast.verdict == "fast"
    (b,) = brackets([slow, fast])
    assert b.text.startswith("4 < U_c ≤ 8; the smallest fast start (U0 = 8, KE 32) starts above")
    assert "outside the paper's criterion" in b.text
