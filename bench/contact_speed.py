"""Cost of one step of a developed paper-scale flow: the plugin against LAMMPS's own styles.

One invocation, one restart file of a flowing state, every variant in its own process
(one at a time, on one rank), rounds interleaved so that the machine's load hits every
variant alike; best of --rounds. The variants (same state, same dt, same skin):

    old       `pair granular` + two `fix wall/gran granular ... contacts`  (before the plugin)
    new       `pair chute/granular` + one `fix chute/walls`                (the default)
    hooke     `pair gran/hooke/history` + `fix chute/walls`                (cheaper pair, e spread)
    floor     `pair gran/hooke/history` + frictionless `fix wall/reflect`  (wrong physics: the
              cheapest step LAMMPS itself offers for this scene, as a yardstick)
    ours      chute's `Simulation` (new commands) with its default samplers, for the
              sampling overhead: ours / new at the same steps
    chunked   `new` run in sampling-interval chunks (`run 1000 pre no post no`), as chute
              runs it: separates the cost of chunking from that of the samplers
    new2      `new` under `mpirun -np 2` (x/y decomposition): 2-rank efficiency
              rate(new2) / (2 rate(new))

Throughput is N_atoms * steps / LAMMPS "Loop time" in Matom-step/s (ours: the Python
wall time of Simulation.run, and its process CPU time to catch extra threads).

    .venv/bin/python bench/contact_speed.py RUN_DIR [RUN_DIR ...] [--steps 4000] [--rounds 3]

RUN_DIR is any run directory with checkpoints (its newest restart is the state).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

LOOP_RE = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
MODIFY_RE = re.compile(r"^Modify\s*\|.*\|\s*([0-9.]+)\s*$", re.M)
PAIR_RE = re.compile(r"^Pair\s*\|.*\|\s*([0-9.]+)\s*$", re.M)
VARIANTS = ("old", "new", "hooke", "floor", "chunked", "ours", "new2")


def newest_restart(run_dir: Path) -> Path:
    from study.engine.state import newest_restart as newest

    return newest(run_dir)[0]


def commands(variant: str, scene, restart: Path) -> list[str]:
    from study.engine import build

    if variant == "old":
        s = scene.replace(**{"numerics.contacts": "lammps"})
        return build.resume_commands(s, restart)
    if variant in ("new", "new2", "chunked"):
        return build.resume_commands(scene, restart)
    if variant in ("hooke", "floor"):
        s = scene.replace(**{"numerics.pair_model": "hooke/history"})
        cmds = build.resume_commands(s, restart)
        if variant == "floor":
            out = []
            for c in cmds:
                if "chute/walls" in c:
                    out.append(f"fix {build.WALLS_FIX} flowing wall/reflect zlo EDGE")
                else:
                    out.append(c)
            cmds = out
        return cmds
    raise ValueError(variant)


def worker(variant: str, run_dir: Path, steps: int, log: Path, level: str | None = None) -> dict:
    from study import load_scene

    scene = load_scene(run_dir / "scene.toml")
    if level:
        from study.workflow.fidelity import load_level

        d = load_level(ROOT / "inputs" / "fidelity" / f"{level}.toml")
        if "numerics.steps_per_contact" in d and "numerics.dt" not in d:
            d["numerics.dt"] = None
        if "numerics.dt" in d and "numerics.steps_per_contact" not in d:
            d["numerics.steps_per_contact"] = None
        d["numerics.skin"] = None  # automatic for the level's dt, as a ladder run
        scene = scene.replace(**d)
    restart = newest_restart(run_dir)
    if variant == "ours":
        from study import Simulation

        sim = Simulation(scene, out_dir=None, start_from=restart, progress=False)
        n = sim.n_flowing
        sim.run(steps=200)
        t0, c0 = time.perf_counter(), time.process_time()
        sim.run(steps=steps)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        sim.close()
        return {"atoms": n, "steps": steps, "seconds": wall, "cpu": cpu, "dt": scene.dt}
    from study.engine import _lammps

    cmds = commands(variant, scene, restart)
    if variant == "floor":
        # wall/reflect takes a side-wall pair of its own
        if scene.channel.side_walls:
            cmds.append("fix side_reflect flowing wall/reflect ylo EDGE yhi EDGE")
    from mpi4py import MPI

    lmp = _lammps.lammps(cmdargs=["-nocite", "-log", str(log), "-screen", "none"],
                         comm=MPI.COMM_WORLD if variant == "new2" else MPI.COMM_SELF)
    for c in cmds:
        lmp.command(c)
    lmp.command("run 200")
    c0 = time.process_time()
    if variant == "chunked":
        every = scene.sampling.every
        t0 = time.perf_counter()
        for _ in range(steps // every):
            lmp.command(f"run {every} pre no post no")
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
        lmp.close()
        return {"atoms": int(scene.n_grains), "steps": steps // every * every, "seconds": wall, "cpu": cpu}
    lmp.command(f"run {steps}")
    cpu = time.process_time() - c0
    lmp.close()
    if MPI.COMM_WORLD.rank != 0:
        return {}
    text = log.read_text()
    loops = LOOP_RE.findall(text)
    secs, _, nsteps, atoms = loops[-1]
    last = text[text.rindex("Loop time"):]
    mod = MODIFY_RE.search(last)
    pair = PAIR_RE.search(last)
    return {"atoms": int(atoms), "steps": int(nsteps), "seconds": float(secs), "cpu": cpu,
            "modify_pct": float(mod.group(1)) if mod else None,
            "pair_pct": float(pair.group(1)) if pair else None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="*", type=Path)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--levels", default="", help="fidelity ladder levels (inputs/fidelity/NAME.toml, "
                    "comma-separated): their CPU-s per sqrt(D/g) with the new step, chute with samplers")
    ap.add_argument("--worker", nargs=3, metavar=("VARIANT", "RUN_DIR", "LOG"), help=argparse.SUPPRESS)
    ap.add_argument("--level", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        res = worker(a.worker[0], Path(a.worker[1]), a.steps, Path(a.worker[2]), a.level)
        if res:
            print("RESULT " + json.dumps(res))
        return 0
    variants = a.variants.split(",")
    all_res = {}
    for run in a.runs:
        best: dict[str, dict] = {}
        with tempfile.TemporaryDirectory() as tmp:
            for rnd in range(a.rounds):
                for v in variants:
                    log = Path(tmp) / f"{v}.{rnd}.log"
                    pre = [str(Path(sys.executable).parent / "mpirun"), "-np", "2"] if v == "new2" else []
                    out = subprocess.run([*pre, sys.executable, __file__, "--steps", str(a.steps), "--worker", v,
                                          str(run), str(log)], capture_output=True, text=True,
                                         env={**os.environ, "OMP_NUM_THREADS": "1"})
                    line = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")]
                    if not line:
                        print(out.stdout[-2000:], out.stderr[-3000:], file=sys.stderr)
                        return 1
                    r = json.loads(line[0][7:])
                    r["rate"] = r["atoms"] * r["steps"] / r["seconds"] / 1e6
                    if v not in best or r["rate"] > best[v]["rate"]:
                        best[v] = r
        load = os.getloadavg()[0]
        print(f"\n{run} (newest checkpoint; {best[variants[0]]['atoms']} grains, {a.steps} steps, "
              f"best of {a.rounds}; load average {load:.2f})")
        print(f"{'variant':8s} {'Matom-step/s':>13s} {'s/step':>9s} {'CPU/wall':>9s} {'Modify %':>9s} {'Pair %':>7s}")
        for v in variants:
            r = best[v]
            print(f"{v:8s} {r['rate']:13.3f} {r['seconds'] / r['steps']:9.2e} {r['cpu'] / r['seconds']:9.2f} "
                  f"{(r.get('modify_pct') or float('nan')):9.1f} {(r.get('pair_pct') or float('nan')):7.1f}")
        ratio = lambda x, y: best[x]["rate"] / best[y]["rate"] if x in best and y in best else float("nan")  # noqa: E731
        print(f"new/old speedup {ratio('new', 'old'):.2f}x   new/floor {ratio('new', 'floor'):.2f} "
              f"(1 = as cheap as the floor)   hooke/new {ratio('hooke', 'new'):.2f}x   "
              f"sampling overhead (new/ours - 1) {100 * (ratio('new', 'ours') - 1):+.1f} % "
              f"(of which chunking {100 * (ratio('new', 'chunked') - 1):+.1f} %)   "
              f"2-rank efficiency {ratio('new2', 'new') / 2:.2f}")
        all_res[str(run)] = best
        levels = [x for x in a.levels.split(",") if x]
        if levels:
            print(f"ladder levels from the same state (chute with samplers, best of {a.rounds}):")
            print(f"{'level':14s} {'dt':>9s} {'CPU ms/step':>12s} {'CPU-s/sqrt(D/g)':>16s} {'speedup':>8s}")
            costs, bestc = {}, {}
            # rounds interleaved across the levels, as the variants above: a slow phase of
            # the machine then hits every level alike instead of one level's rounds
            for rnd in range(a.rounds):
                for lv in ["paper", *levels]:
                    cmd = [sys.executable, __file__, "--steps", str(a.steps), "--worker", "ours", str(run), "x"]
                    if lv != "paper":
                        cmd += ["--level", lv]
                    out = subprocess.run(cmd, capture_output=True, text=True,
                                         env={**os.environ, "OMP_NUM_THREADS": "1"})
                    line = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")]
                    if not line:
                        print(out.stderr[-3000:], file=sys.stderr)
                        return 1
                    r = json.loads(line[0][7:])
                    c = r["cpu"] / r["steps"]
                    bestc[lv] = min(c, bestc.get(lv, c))
                    costs[lv] = (r["dt"], bestc[lv])
            for lv, (dt, c) in costs.items():
                per_time = c / dt
                print(f"{lv:14s} {dt:9.3g} {1e3 * c:12.3f} {per_time:16.2f} "
                      f"{costs['paper'][1] / costs['paper'][0] / per_time:8.2f}")
            all_res[str(run) + ":levels"] = {k: {"dt": v[0], "cpu_per_step": v[1]} for k, v in costs.items()}
    if a.json:
        a.json.write_text(json.dumps(all_res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
