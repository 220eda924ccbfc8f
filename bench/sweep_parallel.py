"""Two state points on 2 cores: one after the other on 2 MPI ranks each, or both at once
on 1 rank each (what `chute sweep --jobs 2` does)? Measured side by side in one run.

From one flowing state (a run directory's newest checkpoint), each state point runs
--steps steps with chute's Simulation (default samplers), as a sweep would:

    ranks2   point A on `mpirun -np 2`, then point B on `mpirun -np 2`   (wall time of both)
    jobs2    A and B at the same time, one rank each                     (wall time of both)

The ratio ranks2 / jobs2 > 1 means two single-rank jobs at once finish the sweep sooner.
Run it on an otherwise idle machine (it needs both cores).

    .venv/bin/python bench/sweep_parallel.py RUN_DIR [--steps 2000]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def worker(run_dir: Path, theta: float, steps: int) -> None:
    sys.path.insert(0, str(ROOT))
    from study import Simulation, load_scene
    from bench.contact_speed import newest_restart

    scene = load_scene(run_dir / "scene.toml", [f"channel.theta_deg={theta}"])
    sim = Simulation(scene, out_dir=None, start_from=newest_restart(run_dir), progress=False)
    sim.run(steps=steps)
    sim.close()


def _cmd(run_dir, theta, steps):
    return [sys.executable, __file__, str(run_dir), "--steps", str(steps), "--worker", str(theta)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", type=Path)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--worker", type=float, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker is not None:
        worker(a.run, a.worker, a.steps)
        return 0
    thetas = (20.0, 22.0)
    t0 = time.perf_counter()
    for th in thetas:
        subprocess.run([str(BIN / "mpirun"), "-np", "2", *_cmd(a.run, th, a.steps)], check=True)
    ranks2 = time.perf_counter() - t0
    t0 = time.perf_counter()
    procs = [subprocess.Popen(_cmd(a.run, th, a.steps)) for th in thetas]
    for p in procs:
        if p.wait() != 0:
            return 1
    jobs2 = time.perf_counter() - t0
    res = {"steps": a.steps, "ranks2_seconds": ranks2, "jobs2_seconds": jobs2, "ratio": ranks2 / jobs2}
    print(json.dumps(res))
    print(f"two points, {a.steps} steps each: 2 ranks one after the other {ranks2:.1f} s, "
          f"1 rank each at once {jobs2:.1f} s: jobs2 is {ranks2 / jobs2:.2f}x faster")
    return 0


if __name__ == "__main__":
    sys.exit(main())
