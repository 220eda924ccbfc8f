"""Failures surface clearly: LAMMPS errors carry the command; blow-ups stop the run."""

from __future__ import annotations

import pytest

from study import LammpsError, RunError, Simulation, load_scene

from conftest import ROOT

pytestmark = pytest.mark.lammps
DEMO = ROOT / "study" / "scenes" / "demo.toml"


def small(*extra):
    return load_scene(DEMO, ["channel.W=8", *extra])


def test_lammps_error_carries_the_command():
    with Simulation(small(), samplers=[], progress=False) as sim:
        with pytest.raises(LammpsError) as exc:
            sim.command("fix broken all wall/gran nonsense")
        assert exc.value.command == "fix broken all wall/gran nonsense"
        assert "ERROR" in exc.value.message


def test_blow_up_past_the_stability_bound_stops_with_run_error():
    # dt = 0.02 is ~5x the contact time of k_n = 2e4: grains tunnel, LAMMPS loses them
    s = small("numerics.steps_per_contact=none", "numerics.dt=0.02", "numerics.allow_unsafe_dt=true",
              "sampling.every=10")
    with Simulation(s, samplers=[], progress=False) as sim:
        with pytest.raises(RunError, match="lower numerics.dt"):
            sim.run(20.0)


def test_run_needs_duration_or_steps():
    with Simulation(small(), samplers=[], progress=False) as sim:
        with pytest.raises(ValueError):
            sim.run()
