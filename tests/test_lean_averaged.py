"""The averaged form of fields.nc (`chute lean --averaged`, study/workflow/lean.py;
contents: analysis/averaged.py): the analysis reads it as it reads the windows.

On a synthetic run (analysis.synthetic: six windows, the first outside the steady span)
and on a committed point: every estimate of `measure_run` (value, error, n, method), the
regime and its measurements, the surface shapes, the pooled fields and `chute history`'s
windows are the same from the run's own file, its lean form and its averaged form, to
the bit. Converting again leaves the file as it is; either route (whole -> averaged, or
whole -> lean -> averaged) writes the same bytes. What the averaged form cannot give
(another set of windows, each window's fields, a measurement changed since) raises
`AveragedFormError`; `chute restore` refuses such a point.

No LAMMPS; ~10 s.
"""

from __future__ import annotations

import math
import shutil
import sys

import numpy as np
import pytest
import xarray as xr

from conftest import ROOT

sys.path.insert(0, str(ROOT))

from analysis import synthetic  # noqa: E402
from analysis._common import AveragedFormError, is_averaged, steady_mean, steady_windows  # noqa: E402
from analysis.patterns import core_motion  # noqa: E402
from analysis.reporting.history import window_rows  # noqa: E402
from analysis.stats import window_estimates  # noqa: E402
from analysis.summary import _per_window, load_run, measure_run  # noqa: E402
from study.rundir import RunDir  # noqa: E402
from study.workflow.lean import UNREAD, make_lean  # noqa: E402


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """(whole, lean, averaged) copies of one synthetic run directory."""
    root = tmp_path_factory.mktemp("averaged")
    flow = synthetic.SyntheticFlow.unidirectional(16.0, n_windows=6, noise=0.003, seed=7)
    whole = synthetic.write_run(root / "whole", flow)
    lean, averaged = root / "lean", root / "averaged"
    shutil.copytree(whole, lean)
    shutil.copytree(whole, averaged)
    assert make_lean(lean).action == "rewritten"
    r = make_lean(averaged, form="averaged")
    assert r.action == "averaged" and r.kept_windows == (1, 2, 3, 4, 5) and r.dropped_windows == (0,)
    return whole, lean, averaged


def _same_summary(a, b):
    sa, sb = measure_run(load_run(a)), measure_run(load_run(b))
    assert list(sa.estimates) == list(sb.estimates)
    for k in sa.estimates:
        assert sa.estimates[k] == sb.estimates[k], (k, sa.estimates[k], sb.estimates[k])
    assert sa.classification == sb.classification
    assert (sa.surface_shape, sa.envelope_shape) == (sb.surface_shape, sb.envelope_shape)
    return sa


def _pooled(path):
    ds = steady_mean(load_run(path).fields)
    ds.attrs = {}
    return ds


def test_the_averaged_form_gives_the_summary_of_the_windows(runs):
    whole, lean, averaged = runs
    s = _same_summary(whole, averaged)
    _same_summary(lean, averaged)
    # block errors over the 5 steady windows, as from the windows themselves
    assert s.estimates["H_p"].method == "block average over 5 windows" and s.estimates["H_p"].error > 0
    assert s.estimates["V_s_measured"].n == 5
    xr.testing.assert_identical(_pooled(lean), _pooled(averaged))
    # the whole file's too, but for the kinetic stress both forms drop (read by no report)
    xr.testing.assert_identical(_pooled(whole).drop_vars(UNREAD), _pooled(averaged).drop_vars(UNREAD))


def test_the_averaged_file_holds_one_average_and_every_windows_scalars(runs):
    whole, _, averaged = runs
    with xr.open_dataset(whole / RunDir.FIELDS) as w, xr.open_dataset(averaged / RunDir.FIELDS) as a:
        assert is_averaged(a) and not is_averaged(w)
        assert a.sizes["window"] == 6 and a["packing_fraction"].dims == ("z", "y")
        assert a["packing_fraction"].dtype == np.float64
        # the mean and its standard error over the steady windows, node by node
        steady = w["packing_fraction"].isel(window=[1, 2, 3, 4, 5])
        np.testing.assert_allclose(a["packing_fraction"], steady.mean("window"), rtol=1e-12)
        se = steady.std("window", ddof=1) / math.sqrt(5)
        np.testing.assert_allclose(a["packing_fraction_standard_error"], se, rtol=2e-3, atol=1e-12)
        assert a["packing_fraction"].attrs["ancillary_variables"] == "packing_fraction_standard_error"
        assert a["packing_fraction"].attrs["cell_methods"].startswith("time: mean (comment: windows 1-5 of 6")
        # every window's scalars, bit for bit; the kinetic stress dropped
        for name in ("kinetic_energy", "wall_friction", "n_samples", "window_start", "window_end"):
            np.testing.assert_array_equal(a[name].values, w[name].values)
        assert np.isnan(a["kinetic_stress_xx"]).all()
        # what _per_window measured on each steady window; nothing in window 0
        hp = a["per_window_H_p"]
        assert hp.attrs["measured_by"] == "analysis.summary._per_window" and np.isnan(hp[0])
        for i in range(1, 6):
            one = w.isel(window=i).load().drop_vars(["window", "window_start", "window_end"])
            assert float(hp[i]) == _per_window(one)["H_p"]
        assert a.attrs["averaged_windows"] == "1-5" and a.attrs["lean_dropped_windows"] == "0"
        assert a.attrs["averaged_source_sha256"] != a.attrs["lean_source_sha256"]


def test_converting_again_changes_nothing_and_both_routes_write_the_same_bytes(runs, tmp_path):
    whole, lean, averaged = runs
    before = (averaged / RunDir.FIELDS).read_bytes()
    assert make_lean(averaged, form="averaged").action == "already averaged"
    assert make_lean(averaged).action == "already lean"  # the lean form of it is itself
    assert (averaged / RunDir.FIELDS).read_bytes() == before
    # whole -> averaged (lean first, inside) and lean -> averaged: the same file
    via_lean = tmp_path / "via_lean"
    shutil.copytree(lean, via_lean)
    assert make_lean(via_lean, form="averaged").action == "averaged"
    assert (via_lean / RunDir.FIELDS).read_bytes() == before
    # and again from the whole file: deterministic
    again = tmp_path / "again"
    shutil.copytree(whole, again)
    make_lean(again, form="averaged")
    assert (again / RunDir.FIELDS).read_bytes() == before


def test_history_reads_each_averaged_windows_surface(runs):
    whole, _, averaged = runs
    a, b = window_rows(load_run(whole), rows=0), window_rows(load_run(averaged), rows=0)
    assert [r["steady"] for r in b] == [False, True, True, True, True, True]
    for ra, rb in zip(a, b):
        if rb["steady"]:
            assert ra == rb
        else:  # its fields are not in the averaged file
            assert math.isnan(rb["surface_curvature"]) and rb["kinetic_energy"] == ra["kinetic_energy"]


def test_what_the_averaged_form_cannot_give_is_refused(runs):
    _, _, averaged = runs
    run = load_run(averaged)
    with pytest.raises(AveragedFormError, match="windows 1-5 only"):
        measure_run(run, windows=[4, 5])  # e.g. chute compare --reference-span
    # the core's offset is stored per averaged window (patterns.core_offset): core_motion
    # reads those windows (1-5) as the whole file's, not the one average
    whole_off = core_motion(load_run(runs[0]).fields).offset[1:]
    np.testing.assert_allclose(core_motion(run.fields).offset, whole_off, rtol=1e-6)
    f = run.fields.drop_vars("per_window_core_offset")  # a file averaged before it was stored
    with pytest.raises(AveragedFormError, match="core_offset on each window"):
        core_motion(f)
    f = run.fields.copy()
    f["per_window_H_p"] = f["per_window_H_p"].copy()
    f["per_window_H_p"].attrs["value_of_average"] = 1.0  # as if H_p had been measured otherwise
    with pytest.raises(AveragedFormError, match="H_p on the average"):
        window_estimates(_per_window, f)


def test_restore_refuses_an_averaged_point(runs, tmp_path):
    from study.errors import SceneError
    from study.workflow.restore import restore_point

    _, _, averaged = runs
    point = tmp_path / "point"
    shutil.copytree(averaged, point)
    for name in (RunDir.STATE, RunDir.STATE_RECORD):
        (point / name).write_bytes(b"{}")
    with pytest.raises(SceneError, match="averaged form"):
        restore_point(point, tmp_path / "restored")


def test_cli_averages(runs, tmp_path, capsys):
    from study.cli import main

    whole, _, averaged = runs
    d = tmp_path / "cli"
    shutil.copytree(whole, d)
    assert main(["lean", "--averaged", "--dry-run", str(d)]) == 0
    assert "would average" in capsys.readouterr().out
    assert main(["lean", "--averaged", str(d)]) == 0
    assert "averaged, " in capsys.readouterr().out
    assert (d / RunDir.FIELDS).read_bytes() == (averaged / RunDir.FIELDS).read_bytes()


POINT = ROOT / "results" / "brodu2013-spc10cal" / "theta_deg=16"  # kept lean (results/README.md)


@pytest.mark.skipif(not (POINT / RunDir.FIELDS).is_file(), reason="no committed 16 deg point")
def test_a_committed_point_reads_the_same_averaged(tmp_path):
    """A committed 16 deg point (lean: its steady windows, W = 68): the same summary
    averaged, in a file half the size."""
    d = tmp_path / "theta_deg=16"
    shutil.copytree(POINT, d)
    r = make_lean(d, form="averaged")
    assert r.action == "averaged" and r.bytes_after < 0.7 * r.bytes_before
    with xr.open_dataset(d / RunDir.FIELDS) as ds:
        assert steady_windows(ds) == list(r.kept_windows)
    _same_summary(POINT, d)
    xr.testing.assert_identical(_pooled(POINT), _pooled(d))


def test_a_chosen_final_span_is_averaged_and_read_as_the_span_of_the_whole_file(runs, tmp_path):
    """`chute lean --averaged --last T` (the launch map's final span): the averaged file
    holds the windows of the final T, records where they start (averaged_since), and the
    analysis takes that span as the file's own: the same summary as the whole file over
    those windows, bit for bit."""
    from study.workflow.lean import last_span_start, run as lean_run, add_arguments
    import argparse

    whole, lean, _ = runs
    with xr.open_dataset(whole / RunDir.FIELDS) as w:
        start, end = w["window_start"].values, w["window_end"].values
        t1 = float(end[-1])
    (whole_ts := whole / RunDir.TIMESERIES).is_file()
    w_len = float(np.median(end - start))
    since = last_span_start(whole / RunDir.FIELDS, 3 * w_len)  # the last three windows
    assert since == pytest.approx(float(start[-3]))
    chosen = tmp_path / "chosen"
    shutil.copytree(lean, chosen)
    r = make_lean(chosen, form="averaged", since=since)
    assert r.kept_windows == (3, 4, 5) and r.dropped_windows == (0, 1, 2)
    run = load_run(chosen)
    assert steady_windows(run.fields) == [3, 4, 5] and float(run.fields.attrs["averaged_since"]) == since
    a = measure_run(run)
    b = measure_run(load_run(whole), windows=[3, 4, 5])
    for k in b.estimates:
        assert a.estimates[k] == b.estimates[k], k
    # a span that reaches into windows a lean file dropped is refused; --since needs --averaged
    with pytest.raises(ValueError, match="whose fields its lean form dropped"):
        make_lean(tmp_path / "x" if False else _copy(lean, tmp_path / "early"), form="averaged",
                  since=float(start[0]))
    ap = add_arguments(argparse.ArgumentParser())
    assert lean_run(ap.parse_args([str(chosen), "--since", "1"])) == 2
    assert t1 > since


def _copy(src, dst):
    shutil.copytree(src, dst)
    return dst
