"""The 2015 regimes (Brodu, Delannay, Valance & Richard, J. Fluid Mech. 769, 218): each
order parameter of analysis.regimes on a synthetic field that has the pattern and on one
that does not, and the committed 2013 flows, which have none of them."""

from pathlib import Path

import numpy as np
import pytest

from analysis import patterns as regimes
from analysis.synthetic import SyntheticFlow, basal_grains, make_fields, make_timeseries


def classify(flow, grains=None):
    return regimes.classify_2015(make_fields(flow), make_timeseries(flow), grains=grains)


# ---------------------------------------------------------------------- superposed rolls

def test_two_layers_of_cells_are_superposed_rolls():
    flow = SyntheticFlow.superposed(n_windows=1)
    res = classify(flow)
    assert res.regime == "superposed_rolls"
    # 2 x 2 cells, each column holding as much of either sign: balance 1 (up to the
    # cells' edges at half the threshold, which cut the same area from each)
    assert len(res.rolls.cells) == 4 and res.rolls.n_layers == 2
    assert res.rolls.vertical_balance == pytest.approx(1.0, abs=0.01)
    # each cell's peak is the prescribed roll_strength (0.6), on the grid to 0.5 %
    assert res.rolls.stacked_strength == pytest.approx(flow.roll_strength, rel=0.005)
    # the 2013 classifier averages psi over the depth, where the two layers cancel
    assert res.base.n_rolls == 0


def test_a_single_pair_across_the_depth_is_not_superposed():
    res = classify(SyntheticFlow.superposed(n_windows=1, roll_layers=1))
    assert res.regime == "rolls" and res.base.regime == "convective"
    assert res.rolls.n_layers == 1 and res.rolls.vertical_balance == pytest.approx(0.0, abs=1e-9)


def test_stacked_cells_weaker_than_a_roll_are_not_counted():
    # |psi| 0.01, half the roll threshold: neither the cells nor the superposition exist
    res = classify(SyntheticFlow.superposed(n_windows=1, roll_strength=0.01))
    assert res.rolls.cells == () and not res.rolls.superposed


def test_an_upper_layer_at_a_third_of_the_lower_sits_on_the_threshold():
    """vertical_balance = 2 r / (1 + r) for an upper layer r times the lower: 0.5 at r = 1/3
    (the threshold's stated meaning), measured on a field built with those two layers."""
    import xarray as xr

    f = make_fields(SyntheticFlow.superposed(n_windows=1)).isel(window=0)
    z = f["z"]
    mid = 1.5 + 0.5 * (14.0 - 1.5)  # the zero line between the two layers (z0 + H'/2)
    scale = xr.where(z > mid, 1.0 / 3.0, 1.0)
    # scaling v_z scales the upper cells of psi = -int nu v_z dy alone
    f = f.assign(velocity_z=f["velocity_z"] * scale)
    rl = regimes.roll_layers(f)
    assert rl.vertical_balance == pytest.approx(0.5, abs=0.03)  # 2 grid rows at the cut


# ---------------------------------------------------------------------- supported flows

def test_a_dense_core_on_a_gas_is_supported():
    flow = SyntheticFlow.supported(n_windows=1)
    res = classify(flow)
    assert res.regime == "supported"
    s = res.support
    # smoothed +-0.5 D, the profile at z = 1-2 D is the gas alone and the core's top
    # is flat: the contrast is 1 - 0.1 / 0.47 to the grid's precision
    assert s.gas_packing_fraction == pytest.approx(0.1, rel=0.01)
    assert s.core_packing_fraction == pytest.approx(0.47, rel=0.01)
    assert s.contrast == pytest.approx(1 - 0.1 / 0.47, abs=0.01)
    # the core's base is the tanh centre, gas_height = 3 D, within one node (0.25 D)
    assert s.core_base == pytest.approx(3.0, abs=0.25)


def test_a_flow_whose_density_rises_from_the_base_is_not_supported():
    # the 2013 convective preset: a loose basal layer, then the bulk, no dip
    res = classify(SyntheticFlow.convective(n_windows=1))
    assert not res.support.supported and res.support.contrast < 0.05
    assert res.regime == "rolls"


def test_a_dip_under_a_dilute_core_is_not_a_supported_flow():
    # the same shape at a third of the density: a gas over a gas (core 0.16 < 0.35)
    res = classify(SyntheticFlow.supported(n_windows=1, nu_bar=0.16, gas_packing_fraction=0.034))
    assert res.support.contrast > regimes.SUPPORT_MIN_CONTRAST
    assert not res.support.supported and res.regime != "supported"


# ---------------------------------------------------------------------- symmetry breaking

def test_a_swaying_core_breaks_the_symmetry_with_its_period():
    # the core (half-width 12 D) sways by 8 D (0.118 W) with period 100; 40 windows of 10
    flow = SyntheticFlow.supported(n_windows=40, window=10.0, core_half_width=12.0, core_sway=8.0,
                                   core_period=100.0, noise=0.02)
    res = classify(flow)
    assert res.regime == "supported_oscillating"
    c = res.core
    # four whole periods sampled 10 times each: sqrt(2) std is the amplitude; the 2 %
    # noise on nu moves the centre of mass by ~1e-3 W
    assert c.amplitude == pytest.approx(8.0 / 68.0, rel=0.03)
    assert abs(c.mean_offset) < 0.005
    # upward crossings interpolated between windows 10 apart: the period to 2 %; the
    # windows' middles span 2005-2395, the series starts above the mean (phase 0.05),
    # so it crosses upward at 2100, 2200 and 2300: two whole cycles
    assert c.period == pytest.approx(100.0, rel=0.02) and c.n_cycles == 2


def test_a_core_sitting_off_the_mid_plane_is_asymmetric_without_a_period():
    flow = SyntheticFlow.supported(n_windows=6, window=50.0, core_half_width=12.0, core_offset=6.0)
    res = classify(flow)
    assert res.regime == "supported_asymmetric"
    assert res.core.mean_offset == pytest.approx(6.0 / 68.0, rel=0.01)
    assert res.core.amplitude < 1e-6 and np.isnan(res.core.period)


def test_a_centred_core_keeps_the_symmetry():
    flow = SyntheticFlow.supported(n_windows=20, window=10.0, core_half_width=12.0, noise=0.02)
    res = classify(flow)
    assert res.regime == "supported"
    assert not res.core.broken
    assert abs(res.core.mean_offset) < 0.005 and res.core.amplitude < 0.005


# ---------------------------------------------------------------------- basal ordered layer

def test_an_ordered_basal_layer_under_rolls():
    res = classify(SyntheticFlow.convective(n_windows=1), grains=basal_grains(ordered=True))
    assert res.regime == "basal_ordered_layer"
    # a triangular lattice jittered by 0.05 D; the two rows along the walls lack two
    # neighbours each (2 of 79 rows), hence above 0.9 rather than 1
    assert res.basal.psi6 > 0.9
    assert res.basal.secondary_flow == pytest.approx(0.6, rel=0.005)  # the rolls' psi peak


def test_a_disordered_basal_layer_under_rolls_is_a_pair_of_rolls():
    res = classify(SyntheticFlow.convective(n_windows=1), grains=basal_grains(ordered=False))
    # random sequential adsorption at half the base's area: |psi6| of random points
    assert res.basal.psi6 < 0.5 and not res.basal.ordered
    assert res.regime == "rolls"


def test_an_ordered_basal_layer_without_secondary_flow_is_unidirectional():
    # the layered 2013 flows at 15-18 deg: ordered base (0.76-0.84), no rolls
    res = classify(SyntheticFlow.unidirectional(n_windows=1), grains=basal_grains(ordered=True))
    assert res.basal.ordered and not res.basal.topped_by_secondary_flow
    assert res.regime == "unidirectional"


def test_order_parameters_export_with_units():
    res = classify(SyntheticFlow.supported(n_windows=4, window=25.0, core_half_width=12.0),
                   grains=basal_grains(ordered=True))
    ds = res.to_dataset()
    assert ds.attrs["regime"] == res.regime and ds.attrs["regime_2013"] == res.base.regime
    assert ds["core_offset"].sizes["window"] == 4
    assert ds["support_contrast"].item() == pytest.approx(res.support.contrast)
    for v in ds.data_vars.values():
        assert v.attrs["units"] == "1" and "reduced_units" in v.attrs


# ---------------------------------------------------------------------- the 2013 flows

_RESULTS = Path(__file__).resolve().parents[1] / "results"
#: `supported_flow` and `core_motion` read each window: from a lean file its fields, from a
#: file averaged since session 34 the per-window support and core offset it stores (the
#: four averaged in session 34 gave every order parameter of the lean file, rtol 1e-6;
#: brodu2013-spc10cal/theta_deg=16 stays lean for tests/test_lean_averaged.py). The
#: weakest roll pair is the 20 deg spc10-cal state reached from 19 deg (`-up`), the same
#: state as brodu2013-spc10cal/theta_deg=20 (KE 48.5 against 48.8, reproduction/report.md),
#: whose fields.nc was averaged in session 32's batch 3, before the per-window support.
_RUNS = ("brodu2013-spc10cal/theta_deg=16", "brodu2013-spc10cal-up/theta_deg=20",
         "brodu2013-spc10cal/theta_deg=23", "brodu2013/theta_deg=21", "brodu2013-holdup/mass_holdup=1")


@pytest.mark.skipif(not all((_RESULTS / r / "fields.nc").is_file() for r in _RUNS),
                    reason="the committed campaign states are not in this checkout")
@pytest.mark.parametrize("run", _RUNS)
def test_the_committed_2013_flows_have_none_of_the_2015_patterns(run):
    """The thresholds against the paper's scene at its extremes (the layered 16 deg, the
    weakest and strongest roll pairs, the reference 21 deg, the dilute holdup 1): each
    order parameter at most half its threshold (their largest over the 56 committed
    steady means: balance 0.07, contrast 0.24, sway 0.015; psi6 0.36 under rolls)."""
    from analysis.structure import Grains
    from analysis.summary import load_run

    r = load_run(_RESULTS / run)
    g = Grains.from_state(dict(np.load(_RESULTS / run / "state.npz", allow_pickle=True)))
    res = regimes.classify_2015(r.fields, r.timeseries, grains=g)
    # each window's support and core offset were read (an averaged file without them would
    # give the mean's support and no core motion: not this test's measurement)
    assert res.core.measured and "from the steady mean" not in res.reason
    assert regimes.supported_flow(r.fields).contrast == res.support.contrast
    assert res.regime in ("rolls", "unidirectional", "unclassified")
    assert res.rolls.vertical_balance < 0.5 * regimes.SUPERPOSED_MIN_BALANCE
    assert res.support.contrast < 0.5 * regimes.SUPPORT_MIN_CONTRAST
    assert max(abs(res.core.mean_offset), res.core.amplitude) < 0.5 * regimes.CORE_MIN_OFFSET
    if res.rolls.cells:  # under rolls the basal layer is dilute and disordered
        assert res.basal.psi6 < 0.6 * regimes.BASAL_MIN_HEXATIC


def test_the_averaged_form_keeps_the_cores_sway_window_by_window(tmp_path):
    """A map point is committed averaged (results policy); its symmetry breaking needs each
    window's core offset, which the averaged form stores (per_window_core_offset, measured by
    patterns.core_offset). core_motion on the averaged file gives the window file's
    amplitude, mean offset and period over the same windows, to float rounding; a file
    averaged without them is refused by name, not read as one window."""
    from analysis._common import AveragedFormError, open_netcdf
    from study.workflow.lean import make_lean

    flow = SyntheticFlow.supported(n_windows=40, window=10.0, core_half_width=12.0, core_sway=8.0,
                                   core_period=100.0, noise=0.02)
    ds = make_fields(flow)
    ds.attrs["steady_since"] = float(ds["window_start"].values[0])  # every window steady
    path = tmp_path / "fields.nc"
    ds.to_netcdf(path)
    with open_netcdf(path) as f:
        whole = regimes.core_motion(f.load())
        whole_support = regimes.supported_flow(f.load())
    assert make_lean(path, form="averaged").action == "averaged"
    with open_netcdf(path) as f:
        avg = f.load()
        assert "per_window_core_offset" in avg and "window" not in avg["packing_fraction"].dims
        got = regimes.core_motion(avg)
        support = regimes.supported_flow(avg)  # each window's support, stored, not the mean's
    assert support.supported and support.contrast == pytest.approx(whole_support.contrast, rel=1e-9)
    assert support.core_base == pytest.approx(whole_support.core_base, rel=1e-9)
    np.testing.assert_allclose(got.offset, whole.offset, rtol=1e-6, atol=1e-9)
    assert got.amplitude == pytest.approx(whole.amplitude, rel=1e-6)
    assert got.amplitude == pytest.approx(8.0 / 68.0, rel=0.03)
    assert got.period == pytest.approx(whole.period, rel=1e-6) and got.n_cycles == whole.n_cycles == 2
    assert got.oscillating
    with open_netcdf(path) as f:
        old = f.load().drop_vars("per_window_core_offset")  # averaged before the offset was stored
    with pytest.raises(AveragedFormError, match="core_offset"):
        regimes.core_motion(old)
