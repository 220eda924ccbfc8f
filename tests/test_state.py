"""Compact states (.npz): what `chute state` writes, `chute run --start-from` reads."""

from __future__ import annotations

import numpy as np
import pytest

from study import Simulation, load_scene
from study.errors import SceneError
from study.state import compact_run, load_state

from conftest import ROOT

pytestmark = pytest.mark.lammps

def _same_positions(a, b, L):
    d = a - b
    d[:, 0] -= L * np.round(d[:, 0] / L)  # x is periodic: a grain at x = L is at x = 0
    return np.abs(d).max() < 1e-12


SMALL = ["channel.L=6", "channel.W=8", "channel.theta_deg=22", "sampling.every=100",
         "sampling.window=1.0", "run.checkpoint_every=1.0", "initial.drop_height=0.6"]


def test_compact_state_round_trip(tmp_path):
    """The state written from a checkpoint is the checkpoint's grains (positions exact,
    velocities and spins to float32), small, and a new run starts from it with the same
    grains, kinetic energy to float32 rounding, and runs on."""
    s = load_scene(None, SMALL)
    run = tmp_path / "run"
    sim = Simulation(s, out_dir=run)
    sim.run(2.0)
    want = sim.state()
    ke = sim.kinetic_energy()
    sim.finish()
    sim.close()
    path = compact_run(run)
    assert path.stat().st_size < 60 * s.n_grains  # bytes: ~40 per grain compressed
    st = load_state(path)
    assert np.array_equal(st["ids"], want["ids"])
    assert _same_positions(st["x"], want["x"], s.channel.L)
    assert np.allclose(st["v"], want["v"], rtol=1e-6, atol=1e-7)
    assert np.allclose(st["omega"], want["omega"], rtol=1e-6, atol=1e-6)
    assert np.allclose(st["diameter"] / 2, want["radius"], rtol=0, atol=1e-15)
    again = Simulation(s, out_dir=tmp_path / "again", start_from=path)
    try:
        got = again.state()
        ke_got = 0.5 * float(np.mean(got["mass"] * (got["v"] ** 2).sum(axis=1)))
        assert ke_got == pytest.approx(ke, rel=1e-6)
        assert _same_positions(got["x"], want["x"], s.channel.L)
        assert np.allclose(got["mass"], want["mass"], rtol=1e-12)
        again.run(steps=200)
        assert np.isfinite(again.kinetic_energy())
    finally:
        again.close()


def test_state_of_another_channel_is_refused(tmp_path):
    s = load_scene(None, SMALL)
    sim = Simulation(s, out_dir=tmp_path / "run")
    sim.run(1.0)
    sim.finish()
    sim.close()
    path = compact_run(tmp_path / "run")
    with pytest.raises(SceneError, match="same channel"):
        Simulation(load_scene(None, SMALL + ["channel.W=10"]), out_dir=None, start_from=path)


# the main sweep and its companions (the fast-forward stages): every committed state
COMMITTED = sorted((ROOT / "results").glob("brodu2013*/*/state.npz"))


@pytest.mark.skipif(not COMMITTED, reason="no committed campaign state in results/brodu2013/")
@pytest.mark.parametrize("path", COMMITTED, ids=[f"{p.parent.parent.name}/{p.parent.name}" for p in COMMITTED])
def test_committed_campaign_states_start_the_paper_scene(path):
    """Every committed state of the campaign (what `make demo-paper` starts from) is a
    state of the paper's scene, or of the variant channel it carries (periodic y, another
    holdup or cell): the scene loads, a run starts from it with the state's kinetic
    energy, and 100 steps later (1e-2 sqrt(D/g)) its energy has moved by less than 1 % (a
    flowing state, not a pile re-settling); a pile that had arrested stays at rest
    (below the arrest threshold, 1e-3 m g D per grain) with its contact histories rebuilt."""
    st = load_state(path)
    import tomllib

    channel = tomllib.loads(str(st["scene"]))["channel"]
    keys = ("theta_deg", "W", "L", "mass_holdup", "side_walls", "base")
    scene = load_scene(ROOT / "inputs" / "brodu2013" / "reference.toml",
                       {f"channel.{k}": channel[k] for k in keys if k in channel})
    ke_state = 0.5 * float(np.mean(st["diameter"] ** 3
                                   * (st["v"].astype(float) ** 2).sum(axis=1)))
    sim = Simulation(scene, out_dir=None, start_from=path)
    try:
        assert sim.n_flowing == st["ids"].size == scene.n_grains
        got = sim.state()
        assert 0.5 * float(np.mean(got["mass"] * (got["v"] ** 2).sum(axis=1))) == pytest.approx(
            ke_state, rel=1e-5)
        sim.run(steps=100)
        if ke_state < 1e-3:  # arrested: the pile must not start moving
            assert sim.kinetic_energy() < 1e-3
        else:
            assert sim.kinetic_energy() == pytest.approx(ke_state, rel=0.01)
    finally:
        sim.close()
