"""Run a scene for a number of steps and save the gathered grain state (rank 0).

Usage: [mpirun -np N] python run_state.py SCENE.toml OUT.npz STEPS [key=value ...]
Used by tests to compare serial and MPI runs of the same scene.
"""

import sys

import numpy as np

from study import Simulation, load_scene


def main():
    scene_path, out, steps = sys.argv[1], sys.argv[2], int(sys.argv[3])
    scene = load_scene(scene_path, sys.argv[4:])
    with Simulation(scene, samplers=[], progress=False) as sim:
        sim.run(steps=steps)
        state = sim.state()
        ke = sim.kinetic_energy()
        if sim.rank == 0:
            np.savez(out, ke=ke, size=sim.size, step=sim.step, **state)


if __name__ == "__main__":
    main()
