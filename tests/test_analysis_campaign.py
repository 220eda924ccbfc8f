"""chute campaign: one table of every run of several sweep directories, on synthetic runs
whose wall friction and costs are known."""

from __future__ import annotations

import json
import math
import re
import subprocess

import numpy as np

import pytest

from analysis.reporting.campaign import campaign_rows, campaign_table
from analysis.reporting.starts import load_campaign
from analysis.targets import load_targets
from analysis.synthetic import SyntheticFlow, replace, write_run

from conftest import VENV_BIN, write_arrested_run


def test_rows_sorted_by_angle_with_start_cost_and_table_ii(tmp_path):
    cheap = write_run(tmp_path / "cheap" / "theta_deg=16",
                      replace(SyntheticFlow.unidirectional(16.0, noise=0.003, seed=1), wall_friction=0.30),
                      cost_core_hours=0.5)
    ff = write_run(tmp_path / "ff" / "theta_deg=16", SyntheticFlow.unidirectional(16.0, noise=0.003, seed=2),
                   cost_core_hours=1.0)
    (ff / "start_source.json").write_text(json.dumps(
        {"directory": str(cheap.resolve()), "time": 900.0, "step": 1, "outcome": "steady"}))
    write_run(tmp_path / "cheap" / "theta_deg=14", SyntheticFlow.unidirectional(14.0, noise=0.003, seed=3),
              cost_core_hours=0.25)
    rows = campaign_rows([tmp_path / "cheap", tmp_path / "ff"])
    assert [(r["theta"], r["run"]) for r in rows] == [
        (14.0, "cheap/theta_deg=14"), (16.0, "cheap/theta_deg=16"), (16.0, "ff/theta_deg=16")]
    r14, r16, rff = rows
    # Table II's global wall friction at the run's angle, beside ours
    assert r14["table_II"] == "0.27" and r16["table_II"] == "0.31"
    assert float(r16["wall_friction"].split(" ")[0]) == pytest.approx(0.30, abs=0.005)
    assert rff["start"] == "cheap/theta_deg=16 at t = 900" and r16["start"] == "drop"
    # synthetic runs received 80 % of their wall time as CPU (analysis.synthetic.write_run)
    assert float(rff["cpu_h"]) == pytest.approx(0.8, abs=0.01)
    assert float(rff["cpu_h_chain"]) == pytest.approx(0.8 * 1.5, abs=0.01)
    text = campaign_table(rows)
    assert text.count("\n") == 2 + len(rows) and "| Table II |" in text


def test_cli_writes_the_table_and_refuses_an_empty_directory(tmp_path):
    write_run(tmp_path / "s" / "theta_deg=20", SyntheticFlow.unidirectional(20.0, noise=0.003, seed=4),
              cost_core_hours=0.1)
    out = tmp_path / "campaign.md"
    done = subprocess.run([str(VENV_BIN / "chute"), "campaign", str(tmp_path / "s"), "--out", str(out)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "`s/theta_deg=20`" in out.read_text() and "CPU hours received by these 1 runs" in done.stdout
    (tmp_path / "empty").mkdir()
    done = subprocess.run([str(VENV_BIN / "chute"), "campaign", str(tmp_path / "empty")],
                          capture_output=True, text=True)
    assert done.returncode == 2 and "no run directory" in done.stderr


def test_report_and_campaign_name_the_numerics_a_run_used(tmp_path):
    from analysis.reporting.comparison import comparison_rows
    from analysis.reporting.sections import scene_caveats
    from analysis.summary import load_runs, measure_run

    for theta, level in ((20.0, "spc10-cal"), (21.0, "spc10-cal"), (22.0, "paper")):
        d = write_run(tmp_path / "s" / f"theta_deg={theta:g}",
                      SyntheticFlow.unidirectional(theta, noise=0.003, seed=int(theta)), cost_core_hours=0.1)
        info = json.loads((d / "run_info.json").read_text())
        info.update(fidelity_level=level, fidelity_note="largest error 5% (kinetic_energy +4.5%)")
        (d / "run_info.json").write_text(json.dumps(info))
    ss = [measure_run(r) for r in load_runs(tmp_path / "s")]
    lines = [x for x in scene_caveats(ss, comparison_rows(ss)) if "numerics not the paper's" in x]
    # the paper-settings run is not named; the two others in one line with their measured error
    assert lines == ["- numerics not the paper's at θ = 20, 21°: level `spc10-cal`; "
                     "largest error 5% (kinetic_energy +4.5%)."]
    assert [r["level"] for r in campaign_rows([tmp_path / "s"])] == ["spc10-cal", "spc10-cal", "paper"]


def test_table_ii_only_beside_the_papers_channel_and_an_arrest_without_fields(tmp_path):
    import numpy as np
    import xarray as xr

    ref = write_run(tmp_path / "s" / "theta_deg=21", SyntheticFlow.unidirectional(21.0, noise=0.003, seed=5),
                    cost_core_hours=0.1)
    thin = write_run(tmp_path / "h" / "mass_holdup=1", SyntheticFlow.unidirectional(21.0, noise=0.003, seed=6),
                     cost_core_hours=0.1)
    scene = (thin / "scene.toml").read_text()
    (thin / "scene.toml").write_text(scene.replace("mass_holdup = 4.0", "mass_holdup = 1.0"))
    # a periodic-y pile that stopped 20 sqrt(D/g) after the drop: a time series, no fields
    pile = write_run(tmp_path / "p" / "theta_deg=8", SyntheticFlow.unidirectional(8.0, noise=0.003, seed=7),
                     cost_core_hours=0.1)
    (pile / "fields.nc").unlink()
    scene = (pile / "scene.toml").read_text()
    (pile / "scene.toml").write_text(scene.replace("side_walls = true", "side_walls = false"))
    t = np.arange(1, 1001) * 0.1
    xr.Dataset({"kinetic_energy": ("t", 0.5 * np.exp(-t))}, coords={"t": t}).to_netcdf(pile / "timeseries.nc")
    rows = {r["run"]: r for r in campaign_rows([tmp_path / "s", tmp_path / "h", tmp_path / "p"])}
    assert rows["s/theta_deg=21"]["table_II"] == "0.37"
    assert rows["h/mass_holdup=1"]["table_II"] == "— (holdup 1)"  # not the paper's channel
    assert rows["p/theta_deg=8"]["table_II"].endswith("(periodic y)")
    assert rows["p/theta_deg=8"]["regime"] == "arrested"


def test_ke_figure_puts_each_run_on_the_clock_of_its_drop(tmp_path):
    """A fast-forward chain drop -> cheap (from the drop) -> cheap2 (started_from.txt, a
    restart file of step 600000 = t 60) -> ff (start_source.json, t = 30 of cheap2): the
    figure's x of each run is its own t plus where its sources were, 60 + 30 for ff."""
    from analysis.reporting.campaign_figures import plot_ke_histories
    from analysis.reporting.starts import chain_offset
    from analysis.summary import load_run

    cheap = write_run(tmp_path / "cheap" / "theta_deg=16", SyntheticFlow.unidirectional(16.0, noise=0.003, seed=1))
    cheap2 = write_run(tmp_path / "cheap2" / "theta_deg=16", SyntheticFlow.unidirectional(16.0, noise=0.003, seed=2))
    (cheap2 / "started_from.txt").write_text(str(cheap / "checkpoints" / "restart.600000") + "\n")
    ff = write_run(tmp_path / "ff" / "theta_deg=16", SyntheticFlow.unidirectional(16.0, noise=0.003, seed=3))
    (ff / "start_source.json").write_text(json.dumps(
        {"directory": str(cheap2.resolve()), "time": 30.0, "step": 1, "outcome": "steady"}))
    lost = write_run(tmp_path / "lost" / "theta_deg=16", SyntheticFlow.unidirectional(16.0, noise=0.003, seed=4))
    (lost / "start_source.json").write_text(json.dumps(
        {"directory": "/elsewhere/gone/theta_deg=16", "time": 5.0, "step": 1, "outcome": "steady"}))
    runs = [load_run(p) for p in (cheap, cheap2, ff, lost)]
    by_name = {f"{p.parent.name}/{p.name}": r for p, r in zip((cheap, cheap2, ff, lost), runs)}
    assert [chain_offset(r, by_name) for r in runs] == [0.0, pytest.approx(60.0), pytest.approx(90.0), None]
    # chute compare --plot follows the same chain from the records on disk: one clock
    # (it raised on the started_from.txt link before the walkers were one)
    from analysis.reporting.compare import _chain, cost_chain
    assert [(r.path.parent.name, t0) for r, t0 in _chain(runs[2])] == [
        ("cheap", 0.0), ("cheap2", pytest.approx(60.0)), ("ff", pytest.approx(90.0))]
    assert [d for d, _ in cost_chain(runs[2])] == [str(ff), str(cheap2), str(cheap)]
    fig = plot_ke_histories(runs, load_targets()["setup"])
    (ax,) = [a for a in fig.axes if a.get_visible()]  # one angle: one panel
    starts = sorted(line.get_xdata()[0] for line in ax.get_lines())
    t0 = float(runs[0].timeseries["t"][0])
    assert starts == [pytest.approx(t0), pytest.approx(t0), pytest.approx(t0 + 60.0), pytest.approx(t0 + 90.0)]
    assert any("own clock" in t.get_text() for t in ax.get_legend().get_texts())


def test_a_run_that_ended_arrested_is_labelled_arrested_despite_its_windows(tmp_path):
    """spc10-cal 13 deg: an average begun on a plateau, then the pile stopped; its
    windows alone read 'oscillating', the run's outcome says arrested."""
    write_arrested_run(tmp_path / "s" / "theta_deg=13")
    (row,) = campaign_rows([tmp_path / "s"])
    assert row["outcome"] == "arrested" and row["regime"] == "arrested"


def test_a_run_with_no_steady_state_has_its_fallback_average_parenthesised(tmp_path):
    """(a) 16 deg at the paper's settings: its average was dropped (drifted -32 %); the
    second half of its record (which holds that average) is not a steady average."""
    import xarray as xr

    steady = write_run(tmp_path / "s" / "theta_deg=16", SyntheticFlow.unidirectional(16.0, noise=0.003, seed=9),
                       cost_core_hours=0.1)
    running = write_run(tmp_path / "s" / "theta_deg=17", SyntheticFlow.unidirectional(17.0, noise=0.003, seed=10),
                        cost_core_hours=0.1)
    for d, outcome, since in ((steady, "steady", 0.0), (running, "running", -1.0)):
        for name in ("fields.nc", "timeseries.nc"):
            with xr.open_dataset(d / name) as ds:
                ds = ds.load()
            ds.attrs.update(outcome=outcome, steady_since=since)
            ds.to_netcdf(d / name)
    r16, r17 = campaign_rows([tmp_path / "s"])
    assert r16["averaging_time"][0].isdigit() and r16["regime"] == "unidirectional"
    assert r17["averaging_time"].startswith("(") and r17["regime"] == "(unidirectional)"
    done = subprocess.run([str(VENV_BIN / "chute"), "campaign", str(tmp_path / "s")],
                          capture_output=True, text=True)
    assert done.returncode == 0 and "Parentheses in \"regime\"" in done.stdout


def _finished(d, level, complete=True, outcome="steady"):
    info = json.loads((d / "run_info.json").read_text())
    info["fidelity_level"] = level
    (d / "run_info.json").write_text(json.dumps(info))
    if complete:
        (d / "complete.json").write_text(json.dumps({"outcome": outcome}))
    return d


def test_best_run_per_angle_prefers_the_papers_settings_then_the_drop(tmp_path):
    from analysis.reporting.selection import best_runs, write_best
    from analysis.reporting.starts import load_campaign

    def run(sweep, theta, seed, **kw):
        return write_run(tmp_path / sweep / f"theta_deg={theta:g}",
                         SyntheticFlow.unidirectional(theta, noise=0.003, seed=seed), cost_core_hours=0.1)

    # 16: the paper's settings from the drop beat the cheap level
    a16 = _finished(run("paper", 16.0, 1), "paper")
    _finished(run("cheap", 16.0, 2), "spc10-cal")
    # 17: a fast-forward at the paper's settings beats the cheap level from the drop
    ff17 = _finished(run("ff", 17.0, 3), "paper")
    (ff17 / "start_source.json").write_text(json.dumps(
        {"directory": str(tmp_path / "cheap" / "theta_deg=17"), "time": 900.0, "step": 1, "outcome": "steady"}))
    _finished(run("cheap", 17.0, 4), "spc10-cal")
    # 18: only an unfinished run; and a physical variant (mu_gg = 0.4) is never chosen
    _finished(run("paper", 18.0, 5), "paper", complete=False)
    mu = _finished(run("mu04", 18.0, 6), "paper")
    (mu / "scene.toml").write_text((mu / "scene.toml").read_text().replace("mu = 0.33", "mu = 0.4"))
    dirs = [tmp_path / n for n in ("paper", "cheap", "ff", "mu04")]
    best, why = best_runs(load_campaign(dirs))
    assert best[16.0].path == a16 and best[17.0].path == ff17 and 18.0 not in best
    assert "no complete run" in why[18.0] and "mu04" not in why[18.0]
    assert "passed over: `cheap/theta_deg=17`" in why[17.0]
    out = write_best(dirs, tmp_path / "best")
    links = sorted(p.name for p in out.glob("theta_deg=*"))
    assert links == ["theta_deg=16", "theta_deg=17"]
    assert (out / "theta_deg=16").resolve() == a16.resolve() and not (out / "theta_deg=16").readlink().is_absolute()
    sel = (out / "selection.md").read_text()
    assert "| 18 | no complete run" in sel
    # the variant's sweep is named, with how it differs and a link to its own report
    assert "- [`mu04`](../mu04/report.md): grain_grain.mu 0.4" in sel
    done = subprocess.run([str(VENV_BIN / "chute"), "campaign", *map(str, dirs), "--best", str(out)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (out / "report.md").is_file() and "best complete run per angle" in done.stdout


def _with_attrs(d, **attrs):
    """Rewrite fields.nc of run directory `d` with these global attributes."""
    import xarray as xr

    with xr.open_dataset(d / "fields.nc") as f:
        ds = f.load()
    ds.attrs.update(attrs)
    ds.to_netcdf(d / "fields.nc")
    return d


def test_cost_against_the_papers_settings_from_the_drop(tmp_path):
    """Estimate = (time to steady from the drop + time averaged) x the paper's settings'
    CPU-s per sqrt(D/g) at the nearest angle; an angle reached by continuation takes its
    branch's measured time from the drop; the spent cost counts each start once."""
    from analysis.reporting.cost import paper_cost_rows, paper_cost_section
    from analysis.reporting.starts import load_campaign

    def run(sweep, flow, level, rate, steady_at=None, **kw):
        d = write_run(tmp_path / sweep / f"theta_deg={flow.theta_deg:g}", flow, cost_core_hours=1.0)
        info = json.loads((d / "run_info.json").read_text())
        info.update(fidelity_level=level, cpu_seconds_per_time=rate, time=1000.0)
        (d / "run_info.json").write_text(json.dumps(info))
        (d / "scene.toml").write_text((d / "scene.toml").read_text() + "\n[run]\nsteady_span = 200.0\n")
        (d / "complete.json").write_text(json.dumps({"outcome": "steady"}))
        return _with_attrs(d, outcome="steady", steady_detected_at=steady_at if steady_at else -1.0)

    conv = dict(noise=0.003, n_windows=5, window=100.0)
    a21 = run("paper", SyntheticFlow.convective(21.0, seed=1, **conv), "paper", 10.0, steady_at=700.0)
    c23 = run("cheap", SyntheticFlow.convective(23.0, seed=2, **conv), "spc10-cal", 3.0, steady_at=400.0)
    (c23 / "start_source.json").write_text(json.dumps(
        {"directory": str(a21.resolve()), "time": 1000.0, "step": 1, "outcome": "steady"}))
    # a cheap run from the drop at 16 gives its angle's time; the rate is the nearest
    # paper-settings angle's (21)
    run("cheap", SyntheticFlow.unidirectional(16.0, seed=3, **conv), "spc10-cal", 3.0, steady_at=1500.0)
    dirs = [tmp_path / "paper", tmp_path / "cheap"]
    loaded = load_campaign(dirs)
    rows = {r["theta"]: r for r in paper_cost_rows(loaded, campaign_rows(dirs, loaded))}
    assert sorted(rows) == [16.0, 21.0, 23.0]
    r16, r21, r23 = rows[16.0], rows[21.0], rows[23.0]
    assert r21["t_drop"] == pytest.approx(500.0) and r21["t_avg"] == pytest.approx(500.0)
    assert r21["estimate"] == pytest.approx(1000.0 * 10.0 / 3600.0)
    # 23 started from 21: no drop there; the convective branch's mean (21's 500) stands in
    assert r23["t_drop"] == pytest.approx(500.0) and "mean of 1 convective" in r23["t_drop_from"]
    assert r16["t_drop"] == pytest.approx(1300.0) and r16["rate_at"] == 21.0
    # synthetic runs received 0.8 of their wall hour; 23's chain adds 21's
    assert r23["spent"] == pytest.approx(1.6) and r21["spent"] == pytest.approx(0.8)
    text = paper_cost_section(list(rows.values()), 2.4)
    # 21 counted once although 23's chain holds it too
    assert "received 2.4 CPU-h (a run shared by two chains counted once)" in text
    assert f"about {(1000 + 1000 + 1800) * 10 / 3600:.1f} CPU-h" in text


def test_best_run_takes_the_reference_seed_before_a_second_one(tmp_path):
    """A second realisation (seed.sh) with a longer average does not displace the
    reference seed's run; REFERENCE_SEED is the reference scene's."""
    import tomllib

    from analysis.reporting.selection import REFERENCE_SEED, best_runs
    from analysis.reporting.starts import load_campaign
    from conftest import ROOT

    ref = tomllib.loads((ROOT / "inputs" / "brodu2013" / "reference.toml").read_text())
    assert ref["numerics"]["seed"] == REFERENCE_SEED
    a = _finished(write_run(tmp_path / "a" / "theta_deg=16", SyntheticFlow.unidirectional(
        16.0, noise=0.003, seed=1, n_windows=3), cost_core_hours=0.1), "spc10-cal")
    b = _finished(write_run(tmp_path / "b" / "theta_deg=16", SyntheticFlow.unidirectional(
        16.0, noise=0.003, seed=2, n_windows=5), cost_core_hours=0.1), "spc10-cal")
    for d, seed in ((a, REFERENCE_SEED), (b, 7)):
        _with_attrs(d, seed=seed)
    best, why = best_runs(load_campaign([tmp_path / "a", tmp_path / "b"]))
    assert best[16.0].path == a and "passed over: `b/theta_deg=16`" in why[16.0]
    _with_attrs(a, seed=11)  # neither is the reference: the longer average wins
    best, _ = best_runs(load_campaign([tmp_path / "a", tmp_path / "b"]))
    assert best[16.0].path == b


def test_best_run_takes_a_continuation_from_below_before_one_from_above(tmp_path):
    """Two continuations at 20 deg at the same level, one from 19's state (upwards, the
    paper's robust direction: less energy than the final state) and one from 21's: the
    upward one is chosen even with the shorter average; a fast-forward from the same
    angle is not "from above"."""
    from analysis.reporting.selection import best_runs
    from analysis.reporting.starts import _from_above, load_campaign

    def run(sweep, src_theta, n_windows):
        d = _finished(write_run(tmp_path / sweep / "theta_deg=20", SyntheticFlow.unidirectional(
            20.0, noise=0.003, seed=int(src_theta), n_windows=n_windows), cost_core_hours=0.1), "spc10-cal")
        (d / "started_from.txt").write_text(
            f"/runs/cal/theta_deg={src_theta:g}/checkpoints/restart.1000\n")
        return d

    up = run("up", 19.0, 3)
    down = run("down", 21.0, 5)
    best, why = best_runs(load_campaign([tmp_path / "down", tmp_path / "up"]))
    assert best[20.0].path == up and "passed over: `down/theta_deg=20`" in why[20.0]
    loaded = dict((r.path, r) for _, r in load_campaign([tmp_path / "down", tmp_path / "up"]))
    assert _from_above(loaded[down], 20.0) and not _from_above(loaded[up], 20.0)
    (up / "started_from.txt").write_text("/runs/cal/theta_deg=20/checkpoints/restart.1000\n")
    assert not _from_above(load_campaign([tmp_path / "up"])[0][1], 20.0)


def test_best_run_ranks_a_fast_forward_by_where_its_source_began(tmp_path):
    """Two fast-forwards at the paper's settings at 20 deg, each from a cheap level's state
    at 20: one whose source came from the drop, one whose source came down from 21. Both
    start "at the same angle"; the one descending from the drop is chosen although the
    other has the longer average (`start_origin`), and the reason names the other."""
    from analysis.reporting.selection import best_runs
    from analysis.reporting.starts import _run_of, load_campaign, start_origin

    def run(sweep, level, started_from, n_windows, seed):
        d = _finished(write_run(tmp_path / sweep / "theta_deg=20", SyntheticFlow.unidirectional(
            20.0, noise=0.003, seed=seed, n_windows=n_windows), cost_core_hours=0.1), level)
        if started_from:
            (d / "started_from.txt").write_text(f"/runs/{started_from}/checkpoints/restart.1000\n")
        return d

    run("drop", "spc10-cal", None, 3, 1)
    run("down", "spc10-cal", "cal/theta_deg=21", 3, 2)
    from_drop = run("ffa", "paper", "drop/theta_deg=20", 3, 3)
    from_above = run("ffb", "paper", "down/theta_deg=20", 5, 4)
    dirs = [tmp_path / n for n in ("drop", "down", "ffa", "ffb")]
    loaded = load_campaign(dirs)
    by_name = {_run_of(r.path): r for _, r in loaded}
    assert start_origin(by_name["ffa/theta_deg=20"], by_name) == "drop"
    assert start_origin(by_name["ffb/theta_deg=20"], by_name) == "from above"
    best, why = best_runs(loaded)
    assert best[20.0].path == from_drop and "`ffb/theta_deg=20`" in why[20.0]
    # without the drop's fast-forward the one from above is the paper's settings' only run
    best, _ = best_runs(load_campaign([tmp_path / n for n in ("drop", "down", "ffb")]))
    assert best[20.0].path == from_above


def test_history_section_names_an_angle_whose_state_depends_on_its_start(tmp_path):
    """19 deg reached upwards from 18 (unidirectional) and downwards from 20 (convective):
    'differs'; a second average continued from the same run is not another start; one
    start per angle gives no section."""
    from analysis.reporting.campaign import campaign_rows
    from analysis.reporting.start_dependence import history_section
    from analysis.reporting.starts import load_campaign

    def run(sweep, flow, src):
        d = _finished(write_run(tmp_path / sweep / f"theta_deg={flow.theta_deg:g}", flow,
                                cost_core_hours=0.1), "spc10-cal")
        if src:
            (d / "started_from.txt").write_text(f"/runs/{src}/checkpoints/restart.1000\n")
        return d

    run("up", SyntheticFlow.unidirectional(19.0, noise=0.003, seed=1), "cal/theta_deg=18")
    run("down", SyntheticFlow.convective(19.0, noise=0.003, seed=2), "cal/theta_deg=20")
    run("avg", SyntheticFlow.convective(19.0, noise=0.003, seed=3), "down/theta_deg=19")
    dirs = [tmp_path / n for n in ("up", "down", "avg")]
    text = history_section(campaign_rows(dirs, load_campaign(dirs)))
    assert "| layering | KE drift | verdict |" in text
    rows = [line for line in text.splitlines() if line.startswith("| 19 |")]
    assert len(rows) == 2 and all("**differs**: convective and unidirectional" in r for r in rows)
    assert "avg/theta_deg=19" not in text
    one = [tmp_path / "up"]
    assert history_section(campaign_rows(one, load_campaign(one))) == ""
    # chute campaign --best puts the section in selection.md too
    done = subprocess.run([str(VENV_BIN / "chute"), "campaign", *map(str, dirs), "--best",
                           str(tmp_path / "best")], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    sel = (tmp_path / "best" / "selection.md").read_text()
    assert "## Does the final state depend on the start?" in sel and "**differs**" in sel
    # and in report.md, beside the comparison with Table II: each state's wall friction
    # with the paper's at 19 deg
    rep = (tmp_path / "best" / "report.md").read_text()
    assert rep.index("## Comparison with the paper") < rep.index(
        "## Does the final state depend on the start?") < rep.index("## Measured quantities per run")
    assert "| μ_w | Table II | bulk ν | <I> | μ_eff | layering |" in rep
    # and "How this sweep differs from the paper" names the angle before any number
    assert rep.index("- the steady state depends on the start at 19° (spc10-cal: 2 states") < rep.index("## Runs")
    table2 = dict(zip(load_targets()["walls"]["theta_deg"], load_targets()["walls"]["global_wall_friction"]))
    for line in rows:
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert 0.0 < float(cells[7].split(" ± ")[0]) < 1.0 and cells[8] == f"{table2[19]:g}"
    # the layering column is the regime classifier's measurement: the synthetic
    # unidirectional flow is layered (amplitude 0.06 prescribed, read through the
    # classifier's smoothing), the convective one is not (0 prescribed)
    lay = {c[3]: float(c[12]) for c in ([x.strip() for x in line.strip("|").split("|")]
                                        for line in rows)}
    assert lay["`up/theta_deg=19`"] == pytest.approx(0.06, abs=0.01)
    assert lay["`down/theta_deg=19`"] < 0.005
    # KE drift: the synthetic flows are stationary, so neither drifts measurably
    for line in rows:
        drift = [x.strip() for x in line.strip("|").split("|")][13]
        pct, z = drift.split(" % (")
        assert abs(float(pct)) < 2.0 and abs(float(z.rstrip(" σ)"))) < 4.0, drift


def test_cost_chain_follows_an_older_started_from_txt_in_an_export(tmp_path):
    """Runs started before start_source.json record the restart file in started_from.txt,
    on the machine that ran them: in an export the same SWEEP/POINT beside the run's
    sweep is its source, and its cost counts."""
    from analysis.reporting.compare import cost_chain
    from analysis.summary import load_run

    src = write_run(tmp_path / "results" / "cal" / "theta_deg=21",
                    SyntheticFlow.unidirectional(21.0, noise=0.003, seed=1), cost_core_hours=1.0)
    run = write_run(tmp_path / "results" / "cal" / "theta_deg=20",
                    SyntheticFlow.unidirectional(20.0, noise=0.003, seed=2), cost_core_hours=0.5)
    (run / "started_from.txt").write_text("/root/elsewhere/cal/theta_deg=21/checkpoints/restart.2981000\n")
    chain = cost_chain(load_run(run))
    assert [p for p, _ in chain] == [str(run), str(src)]
    assert sum(h for _, h in chain) == pytest.approx(0.8 * 1.5)


def test_cost_chain_reads_its_sources_records_only_and_names_a_damaged_one(tmp_path):
    """A cost chain needs each source's path and run_info.json, not its netCDF files (the
    report's regeneration spent 59 of 485 s loading them, session 37): a source whose
    fields.nc is unreadable still gives its cost; a damaged scene.toml is named, as
    load_run names it."""
    from analysis._common import DamagedFile
    from analysis.reporting.compare import cost_chain
    from analysis.summary import load_run

    src = write_run(tmp_path / "results" / "cal" / "theta_deg=21",
                    SyntheticFlow.unidirectional(21.0, noise=0.003, seed=1), cost_core_hours=1.0)
    run = write_run(tmp_path / "results" / "cal" / "theta_deg=20",
                    SyntheticFlow.unidirectional(20.0, noise=0.003, seed=2), cost_core_hours=0.5)
    (run / "started_from.txt").write_text("/root/elsewhere/cal/theta_deg=21/checkpoints/restart.2981000\n")
    (src / "fields.nc").write_bytes(b"not a netCDF file")
    chain = cost_chain(load_run(run))
    assert [p for p, _ in chain] == [str(run), str(src)]
    assert sum(h for _, h in chain) == pytest.approx(0.8 * 1.5)
    (src / "scene.toml").write_text("[channel\n")
    with pytest.raises(DamagedFile, match="scene.toml"):
        cost_chain(load_run(run))


def test_table_entries_are_rounded_to_their_errors_second_digit():
    """A value is printed to the decimal of its error's second significant digit (the
    trailing zeros of 0.3000 are kept: they are measured); an error far below the value's
    scale falls back to the column's significant digits."""
    from types import SimpleNamespace

    from analysis.reporting.campaign import _fmt

    def fmt(v, e, digits=3):
        return _fmt(SimpleNamespace(value=v, error=e), digits)

    assert fmt(0.3, 0.0022) == "0.3000 ± 0.0022"
    assert fmt(101.04, 17.66, 4) == "101 ± 18"
    assert fmt(30.634, 0.6, 4) == "30.63 ± 0.60"
    assert fmt(0.36, 2.3e-17) == "0.36 ± 2.3e-17"
    assert fmt(1.0, float("nan")) == "1 (one window)"
    assert fmt(float("nan"), 0.1) == ""


def test_ke_drift_reads_a_creeping_state_from_its_growth_rate(tmp_path):
    """The drift column is the fitted growth rate d ln KE/dt times the averaged span: a
    synthetic state whose KE rises linearly by 5 % of its level over its 500 reads
    +5 %, many errors from zero; the same state without the rise reads ~0."""
    from analysis.reporting.campaign import _drift

    flow = SyntheticFlow.unidirectional(19.0, noise=0.003, seed=1, n_windows=5, window=100.0)
    creeping = replace(flow, ke_growth=0.05 * flow.kinetic_energy / 500.0)
    for name, f in (("flat", flow), ("creep", creeping)):
        _finished(write_run(tmp_path / name / "theta_deg=19", f, cost_core_hours=0.1), "spc10-cal")
    dirs = [tmp_path / "flat", tmp_path / "creep"]
    rows = {r["run"].split("/")[0]: r for r in campaign_rows(dirs, load_campaign(dirs))}
    pct, z = (float(x.rstrip(" σ)")) for x in rows["creep"]["ke_drift"].split(" % ("))
    assert pct == pytest.approx(5.0, abs=0.5) and z > 5.0
    pct, _ = (float(x.rstrip(" σ)")) for x in rows["flat"]["ke_drift"].split(" % ("))
    assert abs(pct) < 1.0
    assert _drift(None, None) == ""


def test_states_figure_places_each_start_at_its_angle_and_energy(tmp_path):
    """--states: each complete steady run is one point at (θ, KE) and (θ, μ_w), marked by
    its start: the drop (o), a lower angle (^), a higher (v); Table II is the line."""
    from analysis.reporting.campaign_figures import DIRECTION_MARKERS, plot_states

    def run(sweep, flow, src):
        d = _finished(write_run(tmp_path / sweep / f"theta_deg={flow.theta_deg:g}", flow,
                                cost_core_hours=0.1), "spc10-cal")
        if src:
            (d / "started_from.txt").write_text(f"/runs/{src}/checkpoints/restart.1000\n")

    run("drop", SyntheticFlow.unidirectional(18.0, noise=0.003, seed=1, kinetic_energy=7.0), "")
    run("up", SyntheticFlow.unidirectional(19.0, noise=0.003, seed=2, kinetic_energy=19.0), "drop/theta_deg=18")
    run("down", SyntheticFlow.convective(19.0, noise=0.003, seed=3, kinetic_energy=38.0,
                                         wall_friction=0.364), "cal/theta_deg=20")
    dirs = [tmp_path / n for n in ("drop", "up", "down")]
    rows = campaign_rows(dirs, load_campaign(dirs))
    assert {r["run"]: r["_direction"] for r in rows} == {
        "drop/theta_deg=18": "drop", "up/theta_deg=19": "from below", "down/theta_deg=19": "from above"}
    rheology = load_targets()["rheology"]
    fig = plot_states(rows, {18.0: 0.35, 19.0: 0.36}, rheology)
    a_ke, a_mu, a_mi = fig.axes
    points = {(line.get_marker(), float(line.get_xdata()[0])): float(line.get_ydata()[0])
              for line in a_ke.get_lines() if line.get_marker() in DIRECTION_MARKERS.values()}
    assert points[("o", 18.0)] == pytest.approx(7.0, rel=0.05)
    assert points[("^", 19.0)] == pytest.approx(19.0, rel=0.05)
    assert points[("v", 19.0)] == pytest.approx(38.0, rel=0.05)
    mus = {float(line.get_xdata()[0]): float(line.get_ydata()[0]) for line in a_mu.get_lines()
           if line.get_marker() == "v"}
    assert mus[19.0] == pytest.approx(0.364, abs=0.005)
    table = [line for line in a_mu.get_lines() if line.get_label() == "Table II (the paper)"]
    assert list(table[0].get_ydata()) == [0.35, 0.36]
    # the third panel: each state at (<I>, mu_eff), mu_eff = tan(theta) - mu_w (H_p - z0)/W
    # from the state's own wall friction and surface height (W = 68 D, z0 = Z0)
    from analysis.summary import Z0
    for r in rows:
        mu_w, h_p = (float(r[k].split(" ± ")[0]) for k in ("wall_friction", "H_p"))
        expect = math.tan(math.radians(r["theta"])) - mu_w * (h_p - Z0) / 68.0
        assert r["_mu_eff"].value == pytest.approx(expect, abs=2e-3)
        assert float(r["mu_eff"].split(" ± ")[0]) == pytest.approx(expect, abs=2e-3)
    pts = sorted((float(line.get_xdata()[0]), float(line.get_ydata()[0])) for line in a_mi.get_lines()
                 if line.get_marker() in DIRECTION_MARKERS.values())
    np.testing.assert_allclose(pts, sorted((r["_inertial"].value, r["_mu_eff"].value) for r in rows))
    # and the paper's curve of each branch, mu_s + (mu_2 - mu_s) I / (I + I_0), spans the states
    for branch in ("convective", "unidirectional"):
        p = rheology[branch]
        curve = next(line for line in a_mi.get_lines() if line.get_label().endswith(branch))
        x, y = np.asarray(curve.get_xdata()), np.asarray(curve.get_ydata())
        np.testing.assert_allclose(y, p["mu_s"] + (p["mu_2"] - p["mu_s"]) * x / (x + p["I_0"]), rtol=1e-12)
        assert x.min() <= min(i for i, _ in pts) and x.max() >= max(i for i, _ in pts)
    assert plot_states([], {}) is None
    # an arrested run (no energy for the log axis) is a hollow marker of its start at the
    # floor ARRESTED_FLOOR x the lowest flowing state's energy, under the line of that floor
    from analysis.reporting.campaign_figures import ARRESTED_FLOOR

    d = _finished(write_arrested_run(tmp_path / "stop" / "theta_deg=17", theta_deg=17.0),
                  "spc10-cal", outcome="arrested")
    dirs.append(d.parent)
    rows = campaign_rows(dirs, load_campaign(dirs))
    assert {r["run"]: r["outcome"] for r in rows}["stop/theta_deg=17"] == "arrested"
    a_ke = plot_states(rows, {18.0: 0.35, 19.0: 0.36}, rheology).axes[0]
    floor = ARRESTED_FLOOR * min(r["_kinetic_energy"].value for r in rows if r["outcome"] != "arrested")
    hollow = [(float(line.get_xdata()[0]), float(line.get_ydata()[0])) for line in a_ke.get_lines()
              if line.get_marker() == "o" and line.get_markerfacecolor() == "none"]
    assert hollow == [(17.0, pytest.approx(floor))]
    assert any(line.get_label().startswith("arrested") for line in a_ke.get_lines())
    assert floor < min(float(line.get_ydata()[0]) for line in a_ke.get_lines()
                       if line.get_marker() in "o^v" and line.get_markerfacecolor() != "none")


def test_two_starts_differ_only_beyond_errors_and_the_drift_a_steady_state_may_have(tmp_path):
    """One angle, one regime, two starts: KE 1 % apart reads 'the same state' however small
    the errors (the drift test lets a steady KE move 5 % over its average); 40 % apart
    reads 'the energies differ', and the report's caveat then names the angle with the
    spread of its wall friction beside Table II's."""
    from analysis.reporting.start_dependence import start_dependence_caveat, start_groups

    def run(sweep, ke, mu, src):
        flow = SyntheticFlow.unidirectional(18.0, noise=0.001, seed=len(sweep), kinetic_energy=ke,
                                            wall_friction=mu)
        d = _finished(write_run(tmp_path / sweep / "theta_deg=18", flow, cost_core_hours=0.1), "spc10-cal")
        if src:
            (d / "started_from.txt").write_text(f"/runs/{src}/checkpoints/restart.1000\n")

    run("drop", 10.0, 0.31, "")
    run("up", 10.1, 0.31, "cal/theta_deg=17")
    run("down", 14.0, 0.35, "cal/theta_deg=19")
    near = [tmp_path / n for n in ("drop", "up")]
    rows = campaign_rows(near, load_campaign(near))
    (group,) = start_groups(rows).values()
    assert len(group) == 2
    from analysis.reporting.start_dependence import _verdict
    differ, words = _verdict(group)
    z = float(words.split("(")[1].split(" σ")[0])
    assert not differ and "the same state" in words and z > 2.0, words
    assert start_dependence_caveat(rows) == ""
    far = [tmp_path / n for n in ("drop", "down")]
    rows = campaign_rows(far, load_campaign(far))
    differ, words = _verdict(next(iter(start_groups(rows).values())))
    assert differ and "the energies differ" in words
    caveat = start_dependence_caveat(rows)
    assert caveat.startswith("- the steady state depends on the start at 18° (spc10-cal: 2 states, μ_w ")
    lo, hi = (float(x) for x in caveat.split("μ_w ")[1].split(",")[0].split("-"))
    assert lo == pytest.approx(0.31, abs=0.01) and hi == pytest.approx(0.35, abs=0.01)
    assert "Table II 0.35" in caveat
    # a pile arrested from the drop beside a flow from above: the wall friction quoted is
    # the flow's alone (the pile's is the static friction it mobilises) and the pile is
    # counted as arrested
    d = _finished(write_arrested_run(tmp_path / "stop" / "theta_deg=18", theta_deg=18.0),
                  "spc10-cal", outcome="arrested")
    mixed = [tmp_path / "down", d.parent]
    caveat = start_dependence_caveat(campaign_rows(mixed, load_campaign(mixed)))
    assert caveat.startswith("- the steady state depends on the start at 18° (spc10-cal: 2 states, "
                             "1 flowing, μ_w "), caveat
    mu = float(caveat.split("μ_w ")[1].split(",")[0])
    assert mu == pytest.approx(0.35, abs=0.01) and ", 1 arrested, Table II 0.35)" in caveat


def test_the_report_names_each_selected_run_not_from_the_drop_with_its_chain(tmp_path):
    """The selected 18 deg run is the paper's settings from a cheap 18 that came down from
    a cheap 19 dropped at 19: the caveat gives that chain back to the drop and calls it
    'from above'; a run from the drop gets no line, and a chain from a lower angle reads
    'from below'."""
    from analysis.reporting.selection import best_runs
    from analysis.reporting.start_dependence import selected_start_caveat
    from analysis.reporting.starts import lineage, _run_of

    def run(sweep, theta, level, src=None, seed=1):
        d = _finished(write_run(tmp_path / sweep / f"theta_deg={theta:g}",
                                SyntheticFlow.unidirectional(theta, noise=0.003, seed=seed),
                                cost_core_hours=0.1), level)
        if src:
            (d / "start_source.json").write_text(json.dumps(
                {"directory": str(tmp_path / src), "time": 500.0, "step": 1, "outcome": "steady"}))
        return d

    run("cheap", 19.0, "spc10-cal", seed=2)
    run("down", 18.0, "spc10-cal", src="cheap/theta_deg=19", seed=3)
    run("paper", 18.0, "paper", src="down/theta_deg=18", seed=4)
    run("cheap", 16.0, "spc10-cal", seed=5)
    run("up", 17.0, "spc10-cal", src="cheap/theta_deg=16", seed=6)
    dirs = [tmp_path / n for n in ("cheap", "down", "paper", "up")]
    loaded = load_campaign(dirs)
    best, _ = best_runs(loaded)
    by_name = {_run_of(r.path): r for _, r in loaded}
    assert [_run_of(r.path) for r in lineage(best[18.0], by_name)] == ["down/theta_deg=18", "cheap/theta_deg=19"]
    caveat = selected_start_caveat(best, by_name)
    assert "18° (paper ← spc10-cal 18° ← spc10-cal 19° ← the drop: from above)" in caveat
    assert "17° (spc10-cal ← spc10-cal 16° ← the drop: from below)" in caveat
    assert re.findall(r"(\d+)° \(", caveat) == ["17", "18"]  # 16 and 19 are from the drop
    assert selected_start_caveat({16.0: best[16.0]}, by_name) == ""


def test_a_run_started_from_a_state_file_names_the_file(tmp_path):
    """A run started from a state file made apart from a run (a cut, a perturbed copy)
    names that file, and its angle makes it a start at the same angle; one started from a
    run's own state.npz names the run."""
    from analysis.reporting.starts import _direction, _start

    d = _finished(write_run(tmp_path / "L10" / "theta_deg=21", SyntheticFlow.convective(21.0, noise=0.003, seed=1),
                            cost_core_hours=0.1), "spc10-cal")
    (d / "started_from.txt").write_text("/runs/brodu2013-spc10cal-L10/cut-theta_deg=21.npz\n")
    run = load_campaign([tmp_path / "L10"])[0][1]
    assert _start(run) == "brodu2013-spc10cal-L10/cut-theta_deg=21.npz" and _direction(run) == "same angle"
    (d / "started_from.txt").write_text("/runs/brodu2013-spc10cal/theta_deg=20/state.npz\n")
    run = load_campaign([tmp_path / "L10"])[0][1]
    assert _start(run) == "brodu2013-spc10cal/theta_deg=20" and _direction(run) == "from below"


def test_the_report_lists_differences_beyond_the_errors_with_the_other_starts_state(tmp_path):
    """At 18 deg the drop reaches μ_w 0.31 and a start from 19 reaches 0.35 (Table II's):
    the selected run is the drop's, its μ_w is many σ below Table II's, and "Differences
    beyond the errors" lists it with the other start's state, which reaches Table II's;
    a row within its errors is not listed, and without another state the row says so."""
    from analysis.reporting.rows import Ours, Row, row_sigma
    from analysis.reporting.tables import differences_section

    def run(sweep, mu, src):
        flow = SyntheticFlow.unidirectional(18.0, noise=0.001, seed=len(sweep), wall_friction=mu,
                                            kinetic_energy=10.0 if src else 14.0)
        d = _finished(write_run(tmp_path / sweep / "theta_deg=18", flow, cost_core_hours=0.1), "spc10-cal")
        if src:
            (d / "started_from.txt").write_text(f"/runs/{src}/checkpoints/restart.1000\n")

    run("drop", 0.31, "")
    run("down", 0.35, "cal/theta_deg=19")
    dirs = [tmp_path / n for n in ("drop", "down")]
    done = subprocess.run([str(VENV_BIN / "chute"), "campaign", *map(str, dirs), "--best",
                           str(tmp_path / "best")], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    rep = (tmp_path / "best" / "report.md").read_text()
    section = rep[rep.index("## Differences beyond the errors"):]
    section = section[:section.index("\n## ", 4)]
    (line,) = [x for x in section.splitlines() if x.startswith("| `walls.global_wall_friction[θ=18]`")]
    assert "the state another start reached gives Table II's (within 2 σ): `down/theta_deg=18`" in line
    mu = float(line.split("μ_w ")[1].split(" ± ")[0])
    assert mu == pytest.approx(0.35, abs=0.005)
    assert rep.index("## Comparison with the paper") < rep.index("## Differences beyond the errors")
    # the bare section: a row at 1 σ is not listed, one at 10 σ is, unexplained
    near = Row(key="walls.global_wall_friction[θ=18]", paper=0.35, ours=Ours(value=0.353, error=0.003))
    far = Row(key="walls.global_wall_friction[θ=19]", paper=0.36, ours=Ours(value=0.26, error=0.01))
    assert differences_section([near]) == []
    lines = differences_section([near, far])
    assert len([x for x in lines if x.startswith("| `walls")]) == 1
    assert "θ=19" in lines[-2] and "no measurement here explains it" in lines[-2]
    # an upper bound (the paper's "at most 0.0035") is met by any value below it, however
    # many sigma below: only a value above it is listed
    below = Row(key="rheology.deviator_norm_difference_max", paper=0.0035, ours=Ours(value=0.0004, error=0.0004))
    above = Row(key="rheology.deviator_norm_difference_max", paper=0.0035, ours=Ours(value=0.006, error=0.004))
    assert row_sigma(below.paper, below.ours) < -3 and differences_section([below]) == []
    assert len([x for x in differences_section([above]) if x.startswith("| `rheology")]) == 1


def test_differences_beyond_the_errors_say_what_the_runs_show():
    """Without a campaign's explanation: an upper bound names the flowing runs above it
    (an arrested pile's creep is not a flow the bound is about), a fit that misses its own
    points says so, and the convective surface gives the outermost grains' envelope."""
    from types import SimpleNamespace

    from analysis.reporting.regime_rows import _shape
    from analysis.reporting.rows import FitQuality, Ours, Row
    from analysis.reporting.tables import differences_section

    def s(theta, regime, err):
        return SimpleNamespace(run=SimpleNamespace(theta_deg=theta, attr=lambda key, default=None: default),
                               regime=regime,
                               estimates={"bagnold_max_relative_error": SimpleNamespace(value=err)})

    runs = [s(13.0, "arrested", 0.14), s(16.0, "oscillating", 0.058), s(21.0, "convective", 0.016)]
    # the surface row's own handler, over two convective runs whose dense surface is convex
    # and whose outermost grains' envelope is convex at 20 and concave at 22
    convective = SimpleNamespace(branch=lambda regime: [
        SimpleNamespace(run=SimpleNamespace(theta_deg=th), regime="convective", surface_shape="convex",
                        envelope_shape=env) for th, env in ((22.0, "concave"), (20.0, "convex"))])
    rows = [Row(key="velocity.bagnold_fit_worst_error", paper=0.05, ours=Ours(value=0.058, error=0.004)),
            Row(key="rheology.convective.mu_s", paper=0.0046,
                ours=Ours(value=0.23, error=0.006, note="curve_fit over 4 runs; 1 degree(s) of freedom, "
                                                         "chi²/dof = 102 (the curve misses the points)",
                          fit=FitQuality(chi2_per_dof=102.0, dof=1, p=1.3e-23))),
            Row(key="regimes.surface_convective", paper="concave", ours=_shape(convective, "convective"))]
    text = "\n".join(differences_section(rows, None, runs))
    assert "above 0.05 at 16° (oscillating, 0.058); within it at 1 of 2 angles" in text
    assert "13°" not in text
    assert "misses its own points (chi²/dof = 102)" in text
    assert "the outermost grains' envelope: 20° convex, 22° concave |" in text


def test_a_branch_mean_beyond_the_errors_gets_the_other_states_mean():
    """The unidirectional branch's wall shear layer, averaged over the selected runs at 15
    and 16, is explained by the same quantity of the other states at those angles (on the
    same branch: a convective state at 16 is left out), with their mean's distance."""
    from types import SimpleNamespace

    from analysis.reporting.start_dependence import friction_explainer
    from pathlib import Path

    from analysis.reporting.rows import Ours, Row
    from analysis.stats import Estimate

    def row(run, th, value, regime="unidirectional"):
        return {"theta": th, "run": run, "state": "complete", "_reference_scene": True,
                "outcome": "steady", "regime": regime, "start": "x/theta_deg=17", "_direction": "from above",
                "_estimates": {"wall_shear_layer_fraction": Estimate(value=value, error=0.003, method="")}}

    rows = [row("drop/theta_deg=15", 15.0, 0.26), row("drop/theta_deg=16", 16.0, 0.26),
            row("down/theta_deg=15", 15.0, 0.32), row("down/theta_deg=16", 16.0, 0.34),
            row("conv/theta_deg=16", 16.0, 0.5, regime="convective")]
    selected = {15.0: SimpleNamespace(path=Path("/r/drop/theta_deg=15")),
                16.0: SimpleNamespace(path=Path("/r/drop/theta_deg=16"))}
    explain = friction_explainer(rows, selected)
    got = explain(Row(key="velocity.wall_shear_layer_fraction", paper=0.333,
                      ours=Ours(value=0.26, error=0.003, note="mean over θ = 15, 16; incl. oscillating θ = 16")))
    assert got.startswith("the other states at these angles: 15° 0.320 (`down/theta_deg=15`, from above); "
                          "16° 0.340 (`down/theta_deg=16`, from above)"), got
    assert "their mean by start: from above 0.330 over 2 (" in got and "conv/" not in got
    assert explain(Row(key="setup.L", paper=20, ours=Ours(value=20))) is None


def test_mu_of_I_is_fitted_per_start_one_state_per_angle(tmp_path):
    """Each branch's stationary states are grouped by where their chain of states began
    (the drop, directly or by a fast-forward at the same angle; from above; from below)
    and fitted when a group has 4 angles: states on one mu(I) give back its parameters,
    states that are not (a non-monotonic mu_eff against <I>) read a chi² far above 1; at an
    angle with two states of a group the paper's settings and then the drop itself are
    taken; an off-branch state, a partial run and a variant are left out."""
    from types import SimpleNamespace

    from analysis.reporting.start_dependence import (MU_FIT_ROWS, mu_fit_explainer, mu_fits_by_start,
                                                     mu_fits_section)
    from analysis.reporting.starts import start_origin
    from analysis.reporting.rows import Ours, Row
    from analysis.rheology import mu_of_I
    from analysis.stats import Estimate

    true = dict(mu_s=0.15, mu_2=0.37, I_0=0.16)
    runs, rows = {}, []

    def state(sweep, th, inertial, mu, src=None, level="spc10-cal", branch="unidirectional",
              complete=True, reference=True):
        d = tmp_path / sweep / f"theta_deg={th:g}"
        d.mkdir(parents=True)
        if src:
            (d / "started_from.txt").write_text(f"/runs/{src}\n")
        run = SimpleNamespace(path=d, theta_deg=th, scene={}, info={}, timeseries=None,
                              attr=lambda key, default=None: {"outcome": "steady", "seed": 2013}.get(key, default))
        runs[f"{sweep}/theta_deg={th:g}"] = run
        est = {"mean_inertial_number": Estimate(value=inertial, error=0.01 * inertial, method=""),
               "mu_eff": Estimate(value=mu, error=1e-4, method="")}
        summary = SimpleNamespace(run=run, regime=branch, classification=SimpleNamespace(branch=branch),
                                  estimates=est)
        rows.append({"theta": th, "run": f"{sweep}/theta_deg={th:g}", "level": level,
                     "start": src or "drop",
                     "state": "complete" if complete else "partial", "outcome": "steady",
                     "_reference_scene": reference, "_summary": summary,
                     "_inertial": est["mean_inertial_number"], "_mu_eff": est["mu_eff"]})

    for th, i in zip((15.0, 16.0, 17.0, 18.0, 19.0), (0.14, 0.2, 0.28, 0.38, 0.47)):
        state("drop", th, i, float(mu_of_I(i, **true)))
    # a second state of the drop's family at 16: the paper's settings by a fast-forward (taken)
    state("ff", 16.0, 0.2, float(mu_of_I(0.2, **true)), src="drop/theta_deg=16", level="paper")
    # and one off the curve at a cheaper level (passed over), a partial run, a variant
    state("drop2", 17.0, 0.1, 0.5)
    state("part", 17.5, 0.1, 0.5, complete=False)
    state("mugg", 17.5, 0.1, 0.5, reference=False)
    # from above: a chain 19 -> 18 -> ... -> 14 whose mu_eff falls where <I> rises
    for th, i, mu in ((18.0, 0.23, 0.29), (17.0, 0.25, 0.27), (16.0, 0.28, 0.26), (15.0, 0.24, 0.24),
                      (14.0, 0.13, 0.23)):
        state("down", th, i, mu, src=f"{'down' if th < 18 else 'cheap'}/theta_deg={th + 1:g}")
    state("up", 20.0, 0.30, 0.33, src="drop/theta_deg=19", branch="convective")
    state("conv", 21.0, 0.36, 0.345, branch="convective")
    by_name = {k: r for k, r in runs.items()}
    assert start_origin(runs["ff/theta_deg=16"], by_name) == "drop"
    assert start_origin(runs["down/theta_deg=14"], by_name) == "from above"
    assert start_origin(runs["down/theta_deg=18"], by_name) == "from above"  # source not loaded
    assert start_origin(runs["up/theta_deg=20"], by_name) == "from below"

    fits = {(f["branch"], f["origin"]): f for f in mu_fits_by_start(rows, by_name)}
    assert set(fits) == {("unidirectional", "drop"), ("unidirectional", "from above"),
                         ("convective", "drop"), ("convective", "from below")}
    drop = fits["unidirectional", "drop"]
    assert [r["run"] for r in drop["rows"]] == ["drop/theta_deg=15", "ff/theta_deg=16", "drop/theta_deg=17",
                                               "drop/theta_deg=18", "drop/theta_deg=19"]
    for k, v in true.items():  # exact points: the curve itself
        assert float(drop["fit"][k]) == pytest.approx(v, rel=1e-3)
    assert float(drop["fit"]["chi2_per_dof"]) < 1e-3
    assert float(fits["unidirectional", "from above"]["fit"]["chi2_per_dof"]) > 100
    assert fits["convective", "drop"]["fit"] is None

    paper = {"unidirectional": {"mu_s": 0.16, "mu_2": 1.02, "I_0": 2.06},
             "convective": {"mu_s": 0.0046, "mu_2": 0.479, "I_0": 0.13}}
    text = mu_fits_section(list(fits.values()), paper)
    assert "| unidirectional | drop | 15 (spc10-cal), 16, 17 (spc10-cal), 18 (spc10-cal), 19 (spc10-cal) | 5 |" in text
    assert "| convective | from below | 20 (spc10-cal) | 1 | not fitted (3 parameters need 4 angles) |" in text
    explain = mu_fit_explainer(list(fits.values()), paper)
    got = explain(Row(key="rheology.unidirectional.mu_2", paper=1.02, ours=Ours(value=0.35, error=0.001)))
    assert "drop (θ = 15, 16, 17, 18, 19): mu_2 = 0.37 ± " in got and "from above (θ = 14, 15, 16, 17, 18)" in got
    # the offset from the paper's curve at the drop's states, by hand
    d = [float(mu_of_I(i, **true) - mu_of_I(i, 0.16, 1.02, 2.06)) for i in (0.14, 0.2, 0.28, 0.38, 0.47)]
    assert f"μ_eff − paper's μ(<I>) {np.mean(d):+.4f} ({min(d):+.4f} to {max(d):+.4f})" in got
    assert "not fitted: μ_eff − paper's μ(<I>)" in explain(
        Row(key="rheology.convective.I_0", paper=0.13, ours=Ours(value=0.3, error=0.03)))
    assert explain(Row(key="setup.L", paper=20, ours=Ours(value=20))) is None
    assert len(MU_FIT_ROWS) == 6


def test_a_mu_fit_row_says_how_far_its_curve_is_from_the_papers_over_its_own_range():
    """The convective case: 4 states over <I> = 0.30-0.52 fitted with chi²/dof 0.2 give
    parameters many errors from the paper's, while the two curves stay close over that
    range: the row's note gives the largest distance (by hand on a fine grid), and the
    explanation says the parameters trade off; a fit that misses its points says so first."""
    from analysis.reporting.comparison import _curve_gap, mu_fit_note
    from analysis.reporting.rows import FitQuality, Ours
    from analysis.rheology import mu_of_I

    paper = {"mu_s": 0.0046, "mu_2": 0.479, "I_0": 0.13}
    ours = {"mu_s": 0.1696, "mu_2": 0.5198, "I_0": 0.3607}
    grid = np.linspace(0.30, 0.52, 5001)
    by_hand = np.max(np.abs(mu_of_I(grid, **ours) - mu_of_I(grid, **paper)))
    text = _curve_gap(ours, paper, 0.30, 0.52)
    assert text == f"over <I> = 0.3-0.52 the fitted curve lies within {by_hand:.2g} of the paper's"
    assert by_hand < 0.02  # the two curves agree to ~0.01 where our states are
    passes = Ours(value=0.17, fit=FitQuality(chi2_per_dof=0.219, dof=1, p=0.64, curve_gap=text))
    got = mu_fit_note(passes)
    assert got.startswith(text + ": over that range the 3 parameters trade off along the curve")
    misses = Ours(value=0.17, fit=FitQuality(chi2_per_dof=1660.0, dof=1, p=0.0, curve_gap=text))
    got = mu_fit_note(misses)
    assert got.startswith("the 3-parameter fit misses its own points (chi²/dof = 1.66e+03)") and f"({text})" in got
    assert mu_fit_note(Ours(value=0.3, note="mean over θ = 16")) == ""


def test_a_mu_fit_misses_its_points_by_its_p_value():
    """chi²/dof 5.7 on 1 degree of freedom (the convective fit over 20-23: p = 0.017) is not
    a miss at FIT_MISS_P = 0.01; 131 on 2 is; the p-values are the chi² distribution's."""
    from scipy.stats import chi2

    from analysis.reporting.comparison import mu_fit_note
    from analysis.reporting.rows import FIT_MISS_P, FitQuality, Ours

    p1, p2 = chi2.sf(5.68 * 1, 1), chi2.sf(131 * 2, 2)
    assert p1 == pytest.approx(0.0172, abs=2e-4) and p1 > FIT_MISS_P and p2 < 1e-50
    gap = "over <I> = 0.307-0.522 the fitted curve lies within 0.01 of the paper's"
    one = FitQuality(chi2_per_dof=5.68, dof=1, p=p1, curve_gap=gap)
    assert not one.misses and mu_fit_note(Ours(value=0.0, fit=one)).startswith(
        gap + ": over that range the 3 parameters trade off")
    two = FitQuality(chi2_per_dof=131.0, dof=2, p=p2, curve_gap=gap)
    assert two.misses and mu_fit_note(Ours(value=0.0, fit=two)).startswith(
        "the 3-parameter fit misses its own points (chi²/dof = 131)")
