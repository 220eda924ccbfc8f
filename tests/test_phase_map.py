"""The (theta, holdup) phase diagram of issue 41 (analysis/phase_map.py, `chute phase-map`):
the flow rate against a plug whose flux is known, the flow-rate law against points of a
known power law, which runs are points of the map, and the command's outputs. No LAMMPS."""

from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pytest
import xarray as xr

from conftest import VENV_BIN
from analysis import profiles
from analysis.phase_map import FIT_MIN_HOLDUPS, MapPoint, flow_rate_law, map_points
from analysis.synthetic import SyntheticFlow, write_run
from study.rundir import RunDir


def _plug(nu=0.6, v=5.0, h=3.0, W=20.0, dz=0.25, dy=0.5) -> xr.Dataset:
    z = np.arange(0.0, 10.0 + dz / 2, dz)
    y = np.arange(0.0, W + dy / 2, dy)
    inside = (z <= h)[:, None] & np.ones(y.size, bool)[None, :]
    ds = xr.Dataset({"packing_fraction": (("z", "y"), np.where(inside, nu, 0.0)),
                     "velocity_x": (("z", "y"), np.where(inside, v, np.nan))},
                    coords={"z": z, "y": y}, attrs={"W": W})
    return ds


def test_the_flow_rate_of_a_plug_is_nu_v_h():
    # nu 0.6 at v = 5 up to h = 3 (a node at z = 3, then nothing): the trapezoid over z adds
    # half a cell above the plug's last node, dz / 2 = 0.125 of h = 3: 4 %, stated
    q = profiles.flow_rate(_plug())
    assert q == pytest.approx(0.6 * 5.0 * 3.0 * (1 + 0.125 / 3.0), rel=1e-9)
    # and the holdup of the same plug by the same rule, so that Q / H is the mean speed 5
    assert q / profiles.mass_holdup(_plug()) == pytest.approx(5.0, rel=1e-9)
    # twice the speed, twice the flux; empty (NaN velocity) nodes count as no flux
    assert profiles.flow_rate(_plug(v=10.0)) == pytest.approx(2 * q, rel=1e-12)


def _pt(theta, H, Q, regime="rolls"):
    return MapPoint(path=f"x/{theta}-{H}", theta_deg=theta, holdup=H, holdup_measured=H, regime=regime,
                    reason="", core_measured=True, flow_rate=Q, level="paper", start="drop", state="")


def test_the_flow_rate_law_recovers_a_power_law_and_needs_three_holdups():
    rng = np.random.default_rng(3)
    pts = [_pt(30.0, H, 2.0 * H ** 1.5 * math.exp(rng.normal(0, 0.01))) for H in (2, 4, 6, 8, 10, 12)]
    pts += [_pt(30.0, 14.0, float("nan"), regime="accelerating")]  # not a flow: not fitted
    pts += [_pt(35.0, 2, 5.0), _pt(35.0, 4, 9.0), _pt(35.0, 4, 9.5)]  # two holdups only
    laws = flow_rate_law(pts)
    assert [law.theta_deg for law in laws] == [30.0]
    law = laws[0]
    assert law.n == 6 and law.holdups == (2, 4, 6, 8, 10, 12)
    # 1 % scatter in Q: b within 3 of its standard error of 1.5, which is ~0.01
    assert abs(law.exponent - 1.5) < 3 * law.exponent_error and law.exponent_error < 0.02
    assert law.prefactor == pytest.approx(2.0, rel=0.05)
    assert FIT_MIN_HOLDUPS == 3


def _complete(run, outcome="steady"):
    r = RunDir(run)
    r.complete.write_text(json.dumps({"outcome": outcome}))
    info = json.loads(r.run_info.read_text()) if r.run_info.is_file() else {}
    r.run_info.write_text(json.dumps({**info, "outcome": outcome, "fidelity_level": "paper"}))
    return run


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp("map")
    _complete(write_run(root / "theta_deg=16", SyntheticFlow.unidirectional(16.0)))
    _complete(write_run(root / "theta_deg=21", SyntheticFlow.convective(21.0)))
    _complete(write_run(root / "theta_deg=35", SyntheticFlow.supported(35.0, n_windows=6, window=50.0,
                                                                       core_half_width=12.0, core_offset=6.0)))
    _complete(write_run(root / "theta_deg=12", SyntheticFlow.unidirectional(12.0)), outcome="arrested")
    write_run(root / "running" / "theta_deg=18", SyntheticFlow.unidirectional(18.0))  # not complete
    _complete(write_run(root / "narrow" / "theta_deg=17", SyntheticFlow.unidirectional(17.0, W=30.0)))
    return root


def test_the_map_takes_complete_runs_of_the_2013_channel_with_their_regime(sweep):
    pts = map_points([sweep])
    by = {p.theta_deg: p for p in pts}
    assert sorted(by) == [12.0, 16.0, 21.0, 35.0]  # not the running 18, not the W = 30 channel
    assert by[16.0].regime == "unidirectional" and by[21.0].regime == "rolls"
    assert by[35.0].regime == "supported_asymmetric" and by[35.0].core_measured
    assert by[12.0].regime == "arrested" and math.isnan(by[12.0].flow_rate)
    assert by[21.0].flow_rate > by[16.0].flow_rate > 0
    assert all(p.holdup == 4.0 and abs(p.holdup_measured - 4.0) < 0.4 for p in pts if p.theta_deg != 35.0)


def test_chute_phase_map_writes_the_table_figures_and_netcdf_and_opens_each_regime(sweep, tmp_path):
    out = tmp_path / "pm"
    done = subprocess.run([str(VENV_BIN / "chute"), "phase-map", str(sweep), "--out", str(out), "--open"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    md = (out / "phase_map.md").read_text()
    assert md.count("\n| ") >= 5 and "supported_asymmetric" in md and "No angle has 3 holdups" in md
    for f in ("phase_map.png", "flow_rate.png"):
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with xr.open_dataset(out / "phase_map.nc") as ds:
        assert ds.sizes["point"] == 4 and set(ds["regime"].values) == {
            "arrested", "unidirectional", "rolls", "supported_asymmetric"}
        assert ds["flow_rate"].attrs["reduced_units"] == "sqrt(g D) D"
    for r in ("unidirectional", "rolls", "supported_asymmetric", "arrested"):
        assert (out / "regimes" / r / "overview.png").is_file(), r
    bad = subprocess.run([str(VENV_BIN / "chute"), "phase-map", str(tmp_path / "none"), "--out", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "no such directory" in bad.stderr
    empty = subprocess.run([str(VENV_BIN / "chute"), "phase-map", str(sweep / "narrow"), "--out", str(out)],
                           capture_output=True, text=True, timeout=120)  # only a W = 30 channel
    assert empty.returncode == 2 and "no complete run of the 2013 channel" in empty.stderr


def test_each_point_carries_its_order_parameters(sweep):
    by = {p.theta_deg: p for p in map_points([sweep])}
    # the synthetic core sits 6 D off the mid-plane of W = 68: offset 6/68, no sway
    assert by[35.0].core_mean_offset == pytest.approx(6.0 / 68.0, rel=0.01)
    assert by[35.0].support_contrast >= 0.5 and by[16.0].support_contrast < 0.5
    assert by[21.0].strongest_cell >= 0.02 > by[16.0].strongest_cell
