"""chute compare: (b) - (a) of every steady observable with errors, on synthetic runs whose
differences are known, and the cost of a run that started from another."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from analysis.reporting.compare import compare_runs, markdown
from analysis.summary import load_run
from analysis.synthetic import SyntheticFlow, replace, write_run

from conftest import VENV_BIN


def _flow(**kw):
    return SyntheticFlow.unidirectional(16.0, noise=0.003, **kw)


def test_two_seeds_agree_and_a_changed_wall_friction_is_found(tmp_path):
    a = write_run(tmp_path / "a", _flow(seed=1), cost_core_hours=2.0)
    b = write_run(tmp_path / "b", _flow(seed=2), cost_core_hours=1.0)
    ds = compare_runs(a, b)
    q = list(ds.quantity.values)
    for key in ("wall_friction", "nu_bar", "H_p", "V_s_fit"):
        i = q.index(key)
        assert int(ds.agrees[i]) == 1, (key, float(ds.z[i]))
        # two seeds of one flow: the difference is noise, a few of its standard errors at most
        assert abs(float(ds.z[i])) < 3.0
    c = write_run(tmp_path / "c", replace(_flow(seed=2), wall_friction=0.35), cost_core_hours=1.0)
    ds = compare_runs(a, c)
    i = list(ds.quantity.values).index("wall_friction")
    assert float(ds.difference[i]) == pytest.approx(0.04, abs=0.005)  # 0.35 - 0.31
    assert int(ds.agrees[i]) == 0 and float(ds.z[i]) > 5
    text = markdown(ds)
    assert "| wall_friction |" in text and "**no**" in text


def test_cost_of_a_fast_forward_counts_the_run_it_started_from(tmp_path):
    cheap = write_run(tmp_path / "cheap", _flow(seed=3), cost_core_hours=0.5)
    b = write_run(tmp_path / "b", _flow(seed=4), cost_core_hours=1.0)
    (b / "start_source.json").write_text(json.dumps(
        {"directory": str(cheap.resolve()), "time": 1200.0, "step": 1, "outcome": "steady"}))
    a = write_run(tmp_path / "a", _flow(seed=5), cost_core_hours=4.0)
    ds = compare_runs(a, b)
    from analysis.reporting.compare import _chain, plot_histories

    assert [(r.path.name, t0) for r, t0 in _chain(load_run(b))] == [("cheap", 0.0), ("b", 1200.0)]
    assert plot_histories(a, b, tmp_path / "ke.png").stat().st_size > 10_000
    # synthetic runs received 80 % of their wall time as CPU (analysis.synthetic.write_run)
    assert ds.attrs["candidate_cpu_hours"] == pytest.approx(0.8 * (1.0 + 0.5))
    assert ds.attrs["reference_cpu_hours"] == pytest.approx(0.8 * 4.0)
    assert "at t = 1200 (steady)" in ds.attrs["candidate_start"]
    # the source gone (another machine): its cost is unknown and said to be
    (b / "start_source.json").write_text(json.dumps(
        {"directory": str(tmp_path / "gone"), "time": 1200.0, "step": 1, "outcome": "steady"}))
    ds = compare_runs(a, b)
    assert np.isfinite(ds.attrs["candidate_cpu_hours"])  # its own cost only ...
    assert "not counted" in ds.attrs["candidate_start"]  # ... and the table says so


def test_an_export_finds_its_source_beside_it_when_the_recorded_path_is_gone(tmp_path):
    # results/cheap/theta_deg=16 and results/ff/theta_deg=16, the source recorded as the
    # run directory of the machine that ran it
    cheap = write_run(tmp_path / "results" / "cheap" / "theta_deg=16", _flow(seed=6), cost_core_hours=0.5)
    b = write_run(tmp_path / "results" / "ff" / "theta_deg=16", _flow(seed=7), cost_core_hours=1.0)
    (b / "start_source.json").write_text(json.dumps(
        {"directory": "/elsewhere/runs/cheap/theta_deg=16", "time": 900.0, "step": 1, "outcome": "steady"}))
    a = write_run(tmp_path / "a", _flow(seed=8), cost_core_hours=4.0)
    ds = compare_runs(a, b)
    assert ds.attrs["candidate_cpu_hours"] == pytest.approx(0.8 * (1.0 + 0.5))
    assert "not counted" not in ds.attrs["candidate_start"]
    assert cheap.is_dir()


def test_cli_refuses_a_run_without_a_steady_window(tmp_path):
    a = write_run(tmp_path / "a", _flow(seed=1))
    empty = tmp_path / "empty"
    empty.mkdir()
    r = subprocess.run([str(VENV_BIN / "chute"), "compare", str(a), str(empty)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "no completed averaging window" in r.stderr, r.stderr
    r = subprocess.run([str(VENV_BIN / "chute"), "compare", str(a), str(tmp_path / "typo")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "typo: no such run directory" in r.stderr, r.stderr
    r = subprocess.run([str(VENV_BIN / "chute"), "compare", str(a), str(a), "--out",
                        str(tmp_path / "t.md"), "--nc", str(tmp_path / "t.nc")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "steady observables agree" in (tmp_path / "t.md").read_text()


def test_report_names_the_run_a_point_started_from(tmp_path):
    from analysis.reporting.report import write_report

    b = write_run(tmp_path / "sweep" / "theta_deg=16", _flow(seed=4), cost_core_hours=1.0)
    (b / "start_source.json").write_text(json.dumps(
        {"directory": "/runs/cheap/theta_deg=16", "time": 1234.5, "step": 1, "outcome": "steady"}))
    text = write_report(tmp_path / "sweep").read_text()
    assert "- started from: `/runs/cheap/theta_deg=16` at its t = 1234.5 (steady)" in text


def test_a_single_window_run_borrows_the_other_runs_error(tmp_path):
    # the reference averaged in one window (no block error), the candidate in 4: each
    # window-scatter error is the candidate's, taken for both and flagged; agreement is
    # then told as for two runs with errors (two seeds agree, a changed friction does not)
    a = write_run(tmp_path / "a", _flow(seed=1, n_windows=1))
    b = write_run(tmp_path / "b", _flow(seed=2))
    ds = compare_runs(a, b)
    q = list(ds.quantity.values)
    i = q.index("wall_friction")
    assert not np.isfinite(float(ds.reference_error[i])) and int(ds.error_one_sided[i]) == 1
    assert float(ds.difference_error[i]) == pytest.approx(np.sqrt(2) * float(ds.candidate_error[i]))
    assert int(ds.agrees[i]) == 1
    c = write_run(tmp_path / "c", replace(_flow(seed=2), wall_friction=0.35))
    ds = compare_runs(a, c)
    assert int(ds.agrees[list(ds.quantity.values).index("wall_friction")]) == 0
    assert "its error is taken for both" in markdown(ds)
    # neither run with an error: not told (-1, "n/a"), unless the values are equal
    d = write_run(tmp_path / "d", _flow(seed=3, n_windows=1))
    ds = compare_runs(a, d)
    i = list(ds.quantity.values).index("wall_friction")
    assert int(ds.agrees[i]) == -1 and "n/a" in markdown(ds)
    # ... and it has no z-score (not an infinite one): "—" in the table
    assert np.isnan(float(ds.z[i])) and float(ds.difference[i]) != 0
    row = next(r for r in markdown(ds).splitlines() if r.startswith("| wall_friction |"))
    assert row.split("|")[7].strip() == "—", row


def test_profiles_of_two_states_show_where_they_differ(tmp_path):
    """--profiles draws each run's steady-averaged profiles; the curves it draws are the
    fields' own: the bulk of the y-averaged packing fraction is the flow's nu_bar, and a
    flow sliding 3 sqrt(gD) faster (V_s, the same Bagnold shape and shear layers) sits
    3 x (central / y-averaged v_x) higher at every height of the central v_x(z). A run
    without averaged fields is refused."""
    from analysis.reporting.compare import plot_profiles, profile_curves
    from analysis.synthetic import bagnold_profile

    flows = {"slow": _flow(seed=1, V_s=4.0), "fast": _flow(seed=1, V_s=7.0),
             "loose": _flow(seed=2, nu_bar=0.54)}
    dirs = {k: write_run(tmp_path / k, f) for k, f in flows.items()}
    c = {k: profile_curves(load_run(d).fields) for k, d in dirs.items()}
    for k in ("slow", "loose"):
        bulk = c[k]["packing_fraction"].sel(z=slice(2.0, 5.0)).mean()
        assert float(bulk) == pytest.approx(flows[k].nu_bar, abs=0.02)
    slow = c["slow"]["velocity_x_central"].sel(z=slice(1.5, 6.0))
    shift = c["fast"]["velocity_x_central"].sel(z=slice(1.5, 6.0)) - slow
    centre_share = slow / bagnold_profile(flows["slow"], slow["z"].values)  # > 1: the walls shear
    assert float(centre_share.min()) > 1.0
    np.testing.assert_allclose(shift, 3.0 * centre_share, rtol=0.02)
    png = tmp_path / "p.png"
    r = subprocess.run([str(VENV_BIN / "chute"), "compare", str(dirs["slow"]), str(dirs["fast"]),
                        "--out", str(tmp_path / "t.md"), "--profiles", str(png)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert png.stat().st_size > 20_000
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="no fields.nc with packing_fraction"):
        plot_profiles(dirs["slow"], empty, png)


def test_a_span_averages_only_the_windows_within_it(tmp_path):
    """A flow whose KE grows linearly, 1 + 0.001 t, over six windows of 100 from t = 2000
    (its rise, time scale 300, long over): over all of them it averages 3.3, over the last
    two (t = 2400-2600, `T0:` to the last window) 3.5;
    the table says which span each run was averaged over. A span with T1 <= T0 is refused
    with the form it wants."""
    from analysis.reporting.compare import main

    flow = replace(_flow(seed=6), n_windows=6, window=100.0, t_steady=2000.0, kinetic_energy=1.0,
                   ke_growth=0.001)
    run = write_run(tmp_path / "grow", flow, cost_core_hours=1.0)
    ds = compare_runs(run, run, reference_span=(2000.0, 2600.0), candidate_span=(2400.0, None))
    i = list(ds.quantity.values).index("kinetic_energy")
    assert float(ds.reference[i]) == pytest.approx(3.3, rel=0.01)
    assert float(ds.candidate[i]) == pytest.approx(3.5, rel=0.01)
    assert float(ds.difference[i]) == pytest.approx(0.2, rel=0.05) and int(ds.agrees[i]) == 0
    assert ds.attrs["candidate_averaged_over"] == "its windows within t = 2400-2600"
    assert compare_runs(run, run).attrs["reference_averaged_over"] == "its steady windows"
    assert "averaged over its windows within t = 2400-2600" in markdown(ds)
    with pytest.raises(SystemExit) as exc:
        main([str(run), str(run), "--candidate-span", "500:300"])
    assert exc.value.code == 2


def test_the_table_links_its_figures_and_names_no_absolute_path(tmp_path):
    """With --out, the table links the figures drawn (relative to it: a figure is
    committed only where a markdown file links it) and names runs given by an absolute
    path by their place in their tree (runs:SWEEP/POINT, results:SWEEP/POINT), never by
    the machine's path; a path given relative is named as given."""
    from analysis.reporting.compare import run_name

    a = write_run(tmp_path / "runs" / "sweep" / "theta_deg=16", _flow(seed=1), cost_core_hours=1.0)
    b = write_run(tmp_path / "main" / "results" / "other" / "theta_deg=16", _flow(seed=2), cost_core_hours=1.0)
    out = tmp_path / "main" / "results" / "compare" / "t.md"
    out.parent.mkdir(parents=True)
    figs = tmp_path / "main" / "results" / "figures"
    figs.mkdir()
    r = subprocess.run([str(VENV_BIN / "chute"), "compare", str(a), str(b), "--out", str(out),
                        "--plot", str(figs / "ke.png"), "--profiles", str(figs / "profiles.png")],
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    assert str(tmp_path) not in text, text[:600]
    assert text.startswith("Reference: `runs:sweep/theta_deg=16` (started from the drop;"), text[:200]
    assert "Candidate: `results:other/theta_deg=16` (" in text
    assert text.endswith("\n![kinetic-energy histories](../figures/ke.png)\n"
                         "\n![steady-averaged profiles](../figures/profiles.png)\n"), text[-300:]
    assert (figs / "ke.png").is_file() and (figs / "profiles.png").is_file()
    assert run_name("results/other/theta_deg=16") == "results/other/theta_deg=16"
