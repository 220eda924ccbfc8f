"""The averaged windows restart when the flow is found steady (FieldSampler.rebase), so a
steady run records its windows from the detection instead of from the next multiple of
the window length; a run resumed after the detection goes on to the same end."""

from __future__ import annotations

import numpy as np
import pytest

from study import Simulation, load_scene
from study import runner, steady

pytestmark = pytest.mark.lammps

# ~600 grains flowing from the drop; samples every 50 steps, windows of 1 sqrt(D/g)
SETS = ["channel.W=8", "sampling.every=50", "sampling.window=1.0"]


def _scene(*extra):
    return load_scene(None, SETS + list(extra))


def test_rebase_closes_the_window_in_progress_and_restarts_the_windows():
    s = _scene()
    with Simulation(s, None, progress=False) as a:
        nw = a.window_steps
        a.run(steps=3 * nw)
        fa, ta = a.samplers[1].to_dataset(), a.samplers[0].to_dataset()
    every = s.sampling.every
    rebase_step = (3 * nw // 2 // every) * every  # a sampling step half-way through window 1
    with Simulation(s, None, progress=False) as b:
        b.run(steps=rebase_step)
        b.rebase_windows(rebase_step)
        b.run(steps=3 * nw - rebase_step)
        fb = b.samplers[1].to_dataset()
    dt = s.dt
    np.testing.assert_allclose(fa.window_start.values, np.arange(3) * nw * dt, rtol=1e-12)
    # B: [0, nw] as A's, [nw, rebase] cut short, then [rebase, rebase + nw]; then open
    np.testing.assert_allclose(fb.window_start.values, [0.0, nw * dt, rebase_step * dt], rtol=1e-12)
    np.testing.assert_allclose(fb.window_end.values, [nw * dt, rebase_step * dt,
                                                      (rebase_step + nw) * dt], rtol=1e-12)
    # the same trajectory (1 rank, same seed): the first window is A's, bit for bit
    assert float(fb.kinetic_energy[0]) == float(fa.kinetic_energy[0])
    assert int(fb.n_samples[1]) == (rebase_step - nw) // every
    assert int(fb.n_samples[2]) == int(fa.n_samples[0]) == nw // every
    # each window's kinetic energy is the mean of the time-series samples it holds
    st, ke = ta["step"].values, ta["kinetic_energy"].values
    for i, (lo, hi) in enumerate([(nw, rebase_step), (rebase_step, rebase_step + nw)], start=1):
        sel = (st > lo) & (st <= hi)
        assert sel.sum() == int(fb.n_samples[i])
        assert float(fb.kinetic_energy[i]) == pytest.approx(ke[sel].mean(), rel=1e-12)


def test_until_steady_records_its_windows_from_the_detection(tmp_path, monkeypatch):
    """The detector is forced to fire at the checkpoint at t = 1.5 (a real steady
    flow takes hundreds of sqrt(D/g)); then one window of 1.0 is recorded from there."""
    fired = []

    def fake_is_steady(t, ke, **kw):
        fired.append(float(t[-1]))
        return float(t[-1]) >= 1.4  # the first checkpoint after t = 1.4: t = 1.5

    monkeypatch.setattr(steady, "is_steady", fake_is_steady)
    s = _scene('run.until="steady"', "run.duration=10.0", "run.checkpoint_every=0.5",
               "run.windows_after_steady=1")
    rec = runner.run_scene(s, tmp_path / "run", progress=False)
    import xarray as xr

    with xr.open_dataset(tmp_path / "run" / "fields.nc") as f:
        t_re = float(f.attrs["steady_since"])
        assert 1.5 - s.sampling.every * s.dt - 1e-9 <= t_re <= 1.5 + 1e-9
        starts, ends = f.window_start.values, f.window_end.values
        w = (s.steps(1.0) // s.sampling.every) * s.sampling.every * s.dt  # a window's length
        np.testing.assert_allclose(starts, [0.0, w, t_re], atol=1e-9)
        assert ends[1] == pytest.approx(t_re, abs=1e-9)
        assert ends[2] - starts[2] == pytest.approx(w, abs=1e-9)
    # it stopped at the end of the one window after the detection, not at t = 3
    assert rec["time"] == pytest.approx(float(ends[2]), abs=1e-9)
    from analysis.summary import load_run
    from analysis._common import steady_windows

    assert steady_windows(load_run(tmp_path / "run").fields) == [2]


def test_a_run_resumed_after_the_detection_goes_on_to_the_same_end(tmp_path, monkeypatch):
    monkeypatch.setattr(steady, "is_steady", lambda t, ke, **kw: float(t[-1]) >= 1.4)
    s = _scene('run.until="steady"', "run.duration=10.0", "run.checkpoint_every=0.5",
               "run.windows_after_steady=2")
    out = tmp_path / "run"
    sim = Simulation(s, out, progress=False)
    try:
        sim.run(1.5)  # what _run_until_steady does up to the detection, by hand
        base = (sim.step // s.sampling.every) * s.sampling.every
        sim.rebase_windows(base)
        sim.steady_at, sim.steady_end_step = base * s.dt, base + 2 * sim.window_steps
        sim.run(0.6)  # mid-window: then the machine goes down
        sim.checkpoint()
    finally:
        sim.close()

    def must_not_detect(*a, **k):
        raise AssertionError("the resumed run ran the detector again")

    monkeypatch.setattr(steady, "is_steady", must_not_detect)
    rec = runner.run_scene(s, out, resume=True, progress=False)
    assert rec["step"] == base + 2 * sim.window_steps
    import xarray as xr

    with xr.open_dataset(out / "fields.nc") as f:
        np.testing.assert_allclose(f.window_start.values[-2:],
                                   [base * s.dt, (base + sim.window_steps) * s.dt], atol=1e-9)
        assert float(f.attrs["steady_since"]) == pytest.approx(base * s.dt)
