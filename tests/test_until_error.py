"""run.until = "error": average after the detection until the target errors are met
(study.workflow.runner._average_to_target), and the statistics behind it (study.workflow.steady:
statistical_inefficiency, mean_error, window_mean_error, trend_check) on synthetic
series with known answers and on the committed 16 deg run at the paper's settings."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import ROOT
from study import load_scene
from study.workflow import runner, steady
from study.errors import SceneError

PAPER_16 = ROOT / "results" / "brodu2013" / "theta_deg=16" / "timeseries.nc"


# -- the statistics -----------------------------------------------------------------------

def _ar1(phi: float, n: int, rng) -> np.ndarray:
    e = rng.normal(size=n)
    x = np.empty(n)
    x[0] = e[0] / math.sqrt(1 - phi * phi)
    for i in range(1, n):
        x[i] = phi * x[i - 1] + e[i]
    return x


def test_statistical_inefficiency_of_ar1_series():
    """AR(1) with coefficient phi: g = (1 + phi) / (1 - phi) exactly."""
    rng = np.random.default_rng(7)
    for phi in (0.0, 0.5, 0.9):
        g = steady.statistical_inefficiency(_ar1(phi, 100_000, rng))
        assert g == pytest.approx((1 + phi) / (1 - phi), rel=0.1), phi
    assert steady.statistical_inefficiency(np.full(100, 3.0)) == 1.0
    assert steady.statistical_inefficiency([1.0, 2.0]) == 1.0


def test_statistical_inefficiency_is_pymbars():
    pt = pytest.importorskip("pymbar.timeseries")
    rng = np.random.default_rng(3)
    for phi in (0.3, 0.95):
        x = _ar1(phi, 5000, rng) + 10.0
        assert steady.statistical_inefficiency(x) == pytest.approx(
            float(pt.statistical_inefficiency(x, fast=False)), rel=1e-9)


def test_the_error_of_an_ar1_mean_is_within_25_percent_of_the_truth():
    """Integrated correlation time tau_int = 20 samples (phi = 39/41, g = 2 tau_int = 40):
    the standard error of the mean of 4000 samples predicted from one series, against
    the truth sqrt(g / n) times the process's standard deviation (and the scatter of 400
    such means)."""
    tau = 20.0
    phi = (2 * tau - 1) / (2 * tau + 1)
    g_true = (1 + phi) / (1 - phi)  # = 2 tau
    n = 4000
    sd = 1 / math.sqrt(1 - phi * phi)
    truth = sd * math.sqrt(g_true / n)
    rng = np.random.default_rng(11)
    predicted, means = [], []
    for _ in range(400):
        x = _ar1(phi, n, rng)
        predicted.append(steady.mean_error(x).error)
        means.append(x.mean())
    rms = float(np.sqrt(np.mean(np.square(predicted))))
    assert rms == pytest.approx(truth, rel=0.25)
    assert float(np.std(means, ddof=1)) == pytest.approx(truth, rel=0.15)  # the check's check
    # a short average inside a longer stationary context: same truth for its n
    x = _ar1(phi, 3 * n, rng)
    e = steady.mean_error(x[-n // 2:], context=x)
    assert e.error == pytest.approx(sd * math.sqrt(g_true / (n // 2)), rel=0.25)


def test_window_errors_count_the_correlation_between_windows():
    """Means of windows of 10 samples of an AR(1) with g = 40: consecutive windows are
    correlated, and a handful of them cannot show it: the floor min_g (the samples' g
    in windows) keeps the error honest."""
    phi = 39.0 / 41.0
    g = (1 + phi) / (1 - phi)
    rng = np.random.default_rng(5)
    sd = 1 / math.sqrt(1 - phi * phi)
    n_win, w = 40, 10
    errs, means = [], []
    for _ in range(300):
        x = _ar1(phi, n_win * w, rng)
        errs.append(steady.window_mean_error(x.reshape(n_win, w).mean(axis=1), min_g=g / w).error)
        means.append(x.mean())
    assert float(np.sqrt(np.mean(np.square(errs)))) == pytest.approx(np.std(means, ddof=1), rel=0.25)
    assert float(np.std(means, ddof=1)) == pytest.approx(sd * math.sqrt(g / (n_win * w)), rel=0.2)
    # too few windows, or too few independent ones: no error yet
    assert steady.window_mean_error([1.0, 2.0, 3.0]).error == math.inf
    assert steady.window_mean_error(np.arange(8.0), min_g=5.0).error == math.inf


def test_the_trend_check_fails_a_significant_drift_beyond_the_tolerance():
    t = np.arange(0.1, 1000.0, 0.1)
    rng = np.random.default_rng(2)
    flat = 10 + rng.normal(0, 0.5, t.size)
    assert not steady.trend_check(t, flat, 500.0).fails
    falling = flat * np.where(t < 500, 1.0, 1 - 0.2 * (t - 500) / 500)
    c = steady.trend_check(t, falling, 500.0)
    assert c.fails and c.relative_drift < -0.15 and c.test.significant
    # significant but within the 5 %: kept
    small = flat * np.where(t < 500, 1.0, 1 - 0.03 * (t - 500) / 500)
    c = steady.trend_check(t, small, 500.0)
    assert c.test.significant and not c.fails
    assert not steady.trend_check(t, flat, 2000.0).fails  # nothing to test: passes


@pytest.mark.skipif(not PAPER_16.is_file(), reason="no committed 16 deg run")
def test_the_paper_16deg_average_is_rejected_by_the_trend_check():
    """The committed 16 deg run (the paper's settings) averaged t = 1721.9-2221.9 while
    its kinetic energy fell from 1.02 to 0.63 (fit): -48 % at 2.98 standard errors,
    held by the 3 sigma rule, rejected at 2 (the run would have detected again)."""
    import xarray as xr

    with xr.open_dataset(PAPER_16) as ts:
        t, ke = ts["t"].values.astype(float), ts["kinetic_energy"].values.astype(float)
    c = steady.trend_check(t, ke, 1721.9)
    assert c.fails and c.relative_drift == pytest.approx(-0.476, abs=0.01)
    assert 2.0 < abs(c.test.t) < steady.DRIFT_K
    assert runner._drift_since(t, ke, 1721.9, float(t[-1]))[0]


# -- the scene ------------------------------------------------------------------------------

def test_the_scene_takes_and_checks_the_targets():
    s = load_scene(None, ['run.until="error"'])
    assert s.run.steady_window == 25.0 and s.run.min_average == 100.0
    assert s.run.target_error.targets() == {"mu_w": 0.003, "kinetic_energy": 0.02,
                                            "V_s": 0.01, "H_p": 0.05}
    s = load_scene(None, ['run.until="error"', "run.target_error.H_p=none",
                          "run.steady_window=50"])
    assert "H_p" not in s.run.target_error.targets() and s.run.steady_window == 50.0
    assert load_scene(None, []).run.steady_window is None  # until = "time": unchanged
    from study.scene import Scene
    import tomllib

    assert Scene.from_dict(tomllib.loads(s.to_toml())).run == s.run  # none is kept as 0
    for sets, key in ((["run.target_error.mu_w=-0.1"], "run.target_error.mu_w"),
                      (["run.target_error.tau=1"], "run.target_error.tau"),
                      (['run.until="error"', "run.min_average=5000"], "run.min_average"),
                      (['run.until="error"'] + [f"run.target_error.{k}=0" for k in
                                                ("mu_w", "kinetic_energy", "V_s", "H_p")],
                       "run.target_error"),
                      (['run.until="errors"'], "run.until")):
        with pytest.raises(SceneError, match=key.replace(".", r"\.")):
            load_scene(None, sets)


# -- the loop, with LAMMPS ----------------------------------------------------------------

# ~600 grains flowing from the drop; samples every 50 steps; detection forced at t = 1.5
SETS = ["channel.W=8", "sampling.every=50", "sampling.window=1.0", 'run.until="error"',
        "run.checkpoint_every=0.5", "run.steady_window=0.1", "run.steady_span=1.0",
        "run.min_average=1.0"]


def _forced(monkeypatch):
    monkeypatch.setattr(steady, "is_steady", lambda t, ke, **kw: float(t[-1]) >= 1.4)
    # a flow seconds after the drop drifts: the trend check would drop the average
    monkeypatch.setattr(runner, "_drift_since", lambda *a, **k: (False, float("nan")))


@pytest.mark.lammps
def test_until_error_stops_when_its_targets_are_met(tmp_path, monkeypatch):
    _forced(monkeypatch)
    s = load_scene(None, SETS + ["run.duration=6.0", "run.target_error.mu_w=1.0",
                                 "run.target_error.kinetic_energy=1.0",
                                 "run.target_error.V_s=1.0", "run.target_error.H_p=10.0"])
    out = tmp_path / "run"
    rec = runner.run_scene(s, out, progress=False)
    assert rec["averaging_stop"] == "target errors met"
    assert rec["time"] < s.run.duration - 0.5
    errs = rec["target_errors"]
    assert set(errs) == {"mu_w", "kinetic_energy", "V_s", "H_p"}
    for name in ("mu_w", "kinetic_energy", "V_s"):
        e = errs[name]
        assert e["measured"] and e["met"] and e["error"] is not None and e["n"] >= 4
        assert e["achieved"] <= e["target"]
    info = json.loads((out / "run_info.json").read_text())
    assert info["target_errors"] == errs and info["averaging_stop"] == "target errors met"
    import xarray as xr

    with xr.open_dataset(out / "fields.nc") as f:
        assert json.loads(f.attrs["target_errors"]) == errs
        t0 = float(f.attrs["steady_since"])
        assert t0 == pytest.approx(1.5, abs=s.sampling.every * s.dt + 1e-9)
        avg = f.window_start.values >= t0 - 1e-9
        # the average ends at the end of a window, at least run.min_average after t0
        assert float(f.window_end.values[-1]) == pytest.approx(rec["time"], abs=1e-9)
        assert rec["time"] - t0 >= s.run.min_average - 1e-9
        assert int(avg.sum()) == errs["mu_w"]["n"]
        np.testing.assert_allclose(f.wall_friction.values[avg].mean(), errs["mu_w"]["value"], rtol=1e-6)


@pytest.mark.lammps
def test_until_error_stops_at_its_ceiling_when_the_targets_are_out_of_reach(tmp_path, monkeypatch):
    _forced(monkeypatch)
    s = load_scene(None, SETS + ["run.duration=3.0", "run.target_error.mu_w=1e-9"])
    rec = runner.run_scene(s, tmp_path / "run", progress=False)
    assert rec["averaging_stop"] == "run.duration reached"
    assert rec["time"] == pytest.approx(s.steps(3.0) * s.dt, abs=1e-9)
    e = rec["target_errors"]["mu_w"]
    assert not e["met"] and e["target"] == 1e-9
    assert json.loads((tmp_path / "run" / "run_info.json").read_text())["averaging_stop"] == \
        "run.duration reached"


# -- the loop, scripted (no LAMMPS): the trend check ends an average to target errors too --

def _error_sim(ke, duration=3000.0, target=0.005):
    from test_steady_premature import FakeSim, _Sampler
    from study.scene import TargetError

    sim = FakeSim(duration=duration)
    sim.scene.run.until = "error"
    sim.scene.run.min_average = 100.0
    sim.scene.run.target_error = TargetError(mu_w=0, V_s=0, H_p=0, kinetic_energy=target)
    sim.samplers = [_Sampler(sim, ke)]
    sim.out_dir = None
    return sim


def _noisy(t):
    return 1 + 0.05 * np.sin(1.7 * t) + 0.05 * np.sin(0.31 * t)


def test_an_average_to_target_errors_stops_once_they_are_met():
    # flat (with wiggles of periods 4 and 20) from t = 300: found steady at 500, the KE
    # error reaches 0.5 % after run.min_average, at a checkpoint; then on to the end of
    # the window in progress (windows of 100 from t = 500)
    sim = _error_sim(lambda t: 6.0 * np.minimum(t / 300, 1.0) * _noisy(t))
    runner._run_until_steady(sim)
    assert sim.rebased == [500.0] and sim.steady_at == 500.0
    assert 600.0 <= sim.time < 3000.0 and (sim.time - 500.0) % 100.0 == pytest.approx(0.0, abs=1e-6)
    from study.workflow.target_errors import target_errors

    errs = target_errors(sim)
    assert set(errs) == {"kinetic_energy"} and errs["kinetic_energy"]["met"]


def test_an_average_to_target_errors_with_a_trend_is_dropped_and_detected_again(capsys):
    # the plateau of tests/test_steady_premature.py (flat 400-600, down 15 % by 800, flat
    # after): the target is met on the plateau, the trend check then drops the average
    from test_steady_premature import _ke

    sim = _error_sim(lambda t: _ke(t) * _noisy(t), target=0.05)
    runner._run_until_steady(sim)
    assert sim.rebased[0] == 600.0 and len(sim.rebased) >= 2
    assert sim.steady_at >= 800.0
    assert "not steady after all" in capsys.readouterr().out


@pytest.mark.lammps
def test_until_error_resumed_while_averaging_goes_on_to_its_targets(tmp_path, monkeypatch):
    """A run stopped in the middle of its average to target errors resumes averaging
    (no new detection) and stops once they are met, as an uninterrupted run does."""
    from study import Simulation

    _forced(monkeypatch)
    sets = SETS + ["run.duration=6.0", "run.target_error.mu_w=1.0", "run.target_error.V_s=1.0",
                   "run.target_error.kinetic_energy=1.0", "run.target_error.H_p=0"]
    s = load_scene(None, sets)
    out = tmp_path / "run"
    every = s.sampling.every
    sim = Simulation(s, out, progress=False)
    try:
        sim.run(1.5)  # what _run_until_steady does up to the detection, by hand
        base = (sim.step // every) * every
        sim.rebase_windows(base, window_steps=sim.steady_window_steps)
        sim.steady_at, sim.steady_end_step = base * s.dt, s.steps(s.run.duration)
        sim.run(0.5)  # averaging: then the machine goes down
        sim.checkpoint()
    finally:
        sim.close()
    rebased = []
    real = Simulation.rebase_windows
    monkeypatch.setattr(Simulation, "rebase_windows",
                        lambda self, *a, **k: (rebased.append(a), real(self, *a, **k))[1])
    rec = runner.run_scene(s, out, resume=True, progress=False)
    assert rebased == []  # no second detection
    assert rec["averaging_stop"] == "target errors met" and rec["time"] < s.run.duration - 0.5
    assert rec["time"] - base * s.dt >= s.run.min_average - 1e-9
    assert set(rec["target_errors"]) == {"mu_w", "kinetic_energy", "V_s"}
    import xarray as xr

    with xr.open_dataset(out / "fields.nc") as f:
        assert float(f.attrs["steady_since"]) == pytest.approx(base * s.dt, abs=1e-9)
        assert float(f.window_end.values[-1]) == pytest.approx(rec["time"], abs=1e-9)


def _fields_file(d, mu, restored=None):
    import xarray as xr

    n = len(mu)
    ds = xr.Dataset({"wall_friction": ("window", np.asarray(mu, dtype=float))},
                    coords={"window": np.arange(n), "window_start": ("window", 25.0 * np.arange(n)),
                            "window_end": ("window", 25.0 * np.arange(1, n + 1))})
    if restored is not None:
        ds.attrs["restored_without_fields"] = restored
    d.mkdir(parents=True, exist_ok=True)
    ds.to_netcdf(d / "fields.nc")
    from types import SimpleNamespace

    return SimpleNamespace(steady_window_steps=250, scene=SimpleNamespace(dt=0.1), out_dir=d)


def test_windows_restored_without_fields_are_waited_for_not_taken_as_unmeasured(tmp_path):
    """A point restored from its compact state (`chute restore`) has the windows closed
    before the export in fields.nc with their fields NaN (`restored_without_fields`).
    Session 31's 21.5 deg run, restored at t = 1,850 with its average in progress, stopped
    at once: mu_w, V_s and H_p all-NaN read as "not measured", the targets as met. The
    restored windows are left out; those recorded since are the average's."""
    from study.workflow.target_errors import window_values

    sim = _fields_file(tmp_path / "a", [np.nan] * 4 + [0.37, 0.38], restored="0-3")
    vals, length = window_values(sim, t0=25.0)
    assert length == pytest.approx(25.0)
    np.testing.assert_array_equal(vals["mu_w"], [0.37, 0.38])  # windows 4, 5 (1-3 restored)
    sim = _fields_file(tmp_path / "b", [np.nan] * 4, restored="0-3")
    vals, _ = window_values(sim, t0=25.0)
    assert vals["mu_w"].size == 0  # nothing yet: window_mean_error's inf, not met
    assert not math.isfinite(steady.window_mean_error(vals["mu_w"]).error)
    # a scene without side walls: every window NaN and none restored -> not measured
    sim = _fields_file(tmp_path / "c", [np.nan] * 4)
    vals, _ = window_values(sim, t0=25.0)
    assert vals["mu_w"].size == 3 and not np.isfinite(vals["mu_w"]).any()
