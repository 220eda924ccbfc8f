"""chute-study: granular flows down flat frictional channels with LAMMPS in-process.

    from study import load_scene, Simulation
    scene = load_scene("inputs/brodu2013/reference.toml", ["channel.theta_deg=18"])
    with Simulation(scene, out_dir="runs/t18") as sim:
        sim.run(100.0)

Importing `study` does not load LAMMPS; `Simulation` does, on first use.
"""

__version__ = "0.1.0"

from .errors import LammpsError, RunError, SceneError  # noqa: E402
from .scene import Scene, load_scene  # noqa: E402


def __getattr__(name):
    # Lazy: importing study must not need LAMMPS (analysis and scene checks don't).
    if name == "Simulation":
        from .simulation import Simulation

        return Simulation
    raise AttributeError(name)


__all__ = ["Scene", "load_scene", "Simulation", "SceneError", "LammpsError", "RunError", "__version__"]
