"""Where the energy goes (issue 36, item 6: the base's share of the dissipation): the
power budget of committed steady states at 16-18 deg, slow against fast, with the
convective 21 deg state as a control. Writes results/branches/dissipation.md.

    .venv/bin/python bench/dissipation.py                 # every state of STATES (~30 CPU-min)
    .venv/bin/python bench/dissipation.py --only 16 --time 5 --out /tmp/d.md   # a quick look

Each state runs on from its compact state (`state.npz`) with the scene it ran
(`scene.toml`: its angle, channel and numerics), one rank, no samplers, for --time
sqrt(D/g); every --every sqrt(D/g) one snapshot (`Simulation.snapshot(pair_contacts=True)`)
gives, per grain [m g D per sqrt(D/g)]:

- the power of gravity, P_g = sum m (sin(theta) v_x - cos(theta) v_z) / N;
- the power of the base's and of the side walls' contact forces on the grains,
  P_w = sum F . (v + omega x (p - x)) / N over the grains touching that wall (the wall
  fix's per-atom force F on the grain and contact point p: the contact point's velocity,
  the wall being at rest);
- the power of the grain/grain contact forces, P_gg = sum F_IJ . dv_c / N over the
  touching pairs (compute pair/local: F_IJ the force J exerts on I, n = (x_I - x_J) / |x_I - x_J|,
  dv_c = v_I - v_J - (r_I omega_I + r_J omega_J) x n the contact points' relative velocity).

Averaged over the samples, -P_w and -P_gg are the dissipation at the walls and between
grains (the elastic energy stored in the springs is stationary in a steady flow: its
rate averages to zero, up to its fluctuation over the span). The three are measured
apart (gravity from the velocities, the walls from their fix, the pairs from their
compute), so their sum against gravity's input is a check: in a steady state
P_g + P_base + P_side + P_gg = d(KE + KE_rot)/dt, the closure column (the residual over
P_g, after the measured change of the kinetic energy over the span). Errors: the
standard error of the mean over 10 blocks of samples.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: (angle, branch, numerics, how reached, run directory): the states of
#: bench/branch_structure.py's table at 16-18 deg, and the 21 deg control
STATES = [
    (16, "slow", "spc10-cal", "from the drop", "results/brodu2013-spc10cal/theta_deg=16"),
    (16, "fast", "spc10-cal", "from above", "results/brodu2013-spc10cal-down/theta_deg=16"),
    (17, "slow", "spc10-cal", "from the drop (lattice, seed 2013)", "results/brodu2013-spc10cal/theta_deg=17"),
    (17, "between", "spc10-cal", "from the drop (random, seed 1, U0 = 0)",
     "results/launch/map/theta=17_U0=0_random_seed=1"),
    (17, "fast", "spc10-cal", "from above", "results/brodu2013-spc10cal-down/theta_deg=17"),
    (16, "slow", "paper", "from the drop", "results/brodu2013/theta_deg=16"),
    (18, "slow", "paper", "from below (spc10-cal 18 from 17)", "results/brodu2013-ff/theta_deg=18"),
    (18, "fast", "paper", "from above", "results/brodu2013-ff-down/theta_deg=18"),
    (21, "convective", "paper", "from the drop", "results/brodu2013/theta_deg=21"),
]
#: the order of the budget's terms (keys of `budget`)
TERMS = ("gravity", "base", "side", "pairs")
BLOCKS = 10
_INERTIA = 0.4  # solid spheres


def sample_powers(snap, theta_deg: float) -> dict[str, float]:
    """The powers of one snapshot (one rank holding every grain), per grain."""
    n = len(snap.ids)
    th = math.radians(theta_deg)
    v, w, x, r, m = snap.v, snap.omega, snap.x, snap.radius, snap.mass
    out = {"gravity": float(np.sum(m * (math.sin(th) * v[:, 0] - math.cos(th) * v[:, 2]))) / n}
    for key, c in (("base", snap.base_contact), ("side", snap.wall_contact)):
        if c is None:
            out[key] = 0.0
            continue
        on = c[:, 0] > 0
        f, p = c[on, 1:4], c[on, 4:7]
        vc = v[on] + np.cross(w[on], p - x[on])
        out[key] = float(np.sum(f * vc)) / n
    pc = snap.pair_contact
    index = np.full(int(snap.ids.max()) + 1, -1)
    index[snap.ids] = np.arange(n)
    i, j = index[pc.ids[:, 0]], index[pc.ids[:, 1]]
    if np.any(i < 0) or np.any(j < 0):
        raise RuntimeError("a contact names a grain this rank does not own: run on one rank")
    nrm = pc.branch / np.linalg.norm(pc.branch, axis=1)[:, None]
    dvc = v[i] - v[j] - np.cross(r[i, None] * w[i] + r[j, None] * w[j], nrm)
    out["pairs"] = float(np.sum(pc.weight * np.sum(pc.force * dvc, axis=1))) / n
    out["ke"] = float(np.sum(0.5 * m * np.sum(v * v, axis=1))) / n
    out["ke_rot"] = float(np.sum(0.5 * _INERTIA * m * r * r * np.sum(w * w, axis=1))) / n
    out["n_pairs"] = float(len(pc)) / n
    out["n_base"] = float(np.count_nonzero(snap.base_contact[:, 0] > 0)) if snap.base_contact is not None else 0.0
    return out


def budget(run_dir: Path, duration: float, every: float) -> dict:
    """The power budget of one committed state (`run_dir`'s state.npz and scene.toml) run
    on for `duration` [sqrt(D/g)]."""
    from study import load_scene

    scene = load_scene(run_dir / "scene.toml", ["sampling.enabled=false"])
    return scene_budget(scene, run_dir / "state.npz", duration, every)


def scene_budget(scene, state: Path, duration: float, every: float) -> dict:
    """The power budget of `scene` started from the compact state `state`, over
    `duration` [sqrt(D/g)] sampled every `every`: {term: (mean, standard error)} per
    grain for TERMS, "ke", "ke_rot", "n_pairs", "n_base"; "dE_dt", the change of the
    kinetic energy (translational and rotational) from the first to the last sample over
    their span; "samples", "span", "cpu_s", "dt", "grains"."""
    from study import Simulation

    steps = max(1, round(every / scene.dt))
    sim = Simulation(scene, out_dir=None, start_from=state, samplers=[], progress=False)
    rows = []
    grains = sim.n_flowing
    try:
        t0 = time.process_time()
        sim.run(steps=steps)  # the first chunk sets the run up
        while len(rows) * steps * scene.dt < duration:
            sim.run(steps=steps)
            rows.append(sample_powers(sim.snapshot(pair_contacts=True), scene.channel.theta_deg))
        cpu = time.process_time() - t0
    finally:
        sim.close()
    span = len(rows) * steps * scene.dt
    keys = rows[0].keys()
    series = {k: np.array([row[k] for row in rows]) for k in keys}
    out = {"samples": len(rows), "span": span, "cpu_s": cpu, "dt": scene.dt, "grains": grains}
    for k, s in series.items():
        blocks = np.array([b.mean() for b in np.array_split(s, BLOCKS)])
        out[k] = (float(s.mean()), float(blocks.std(ddof=1) / math.sqrt(BLOCKS)))
    e = series["ke"] + series["ke_rot"]
    # the change of the kinetic energy over the sampled span: first to last sample
    out["dE_dt"] = float((e[-1] - e[0]) / ((len(e) - 1) * steps * scene.dt)) if len(e) > 1 else 0.0
    return out


def _pm(v: tuple[float, float], scale: float = 1.0, fmt: str = "{:.3f}") -> str:
    return f"{fmt.format(v[0] * scale)} ± {fmt.format(v[1] * abs(scale))}"


def table(results: list[tuple[tuple, dict]], duration: float, every: float) -> str:
    lines = ["# Where the energy goes: the power budget of the branches at 16-18 deg", "",
             "Written by `bench/dissipation.py` (its docstring gives the method): each committed state "
             f"run on for {duration:g} √(D/g) from its `state.npz` with its own scene (one rank, no "
             f"samplers), a snapshot every {every:g} √(D/g). Powers per grain [m g D per √(D/g)]; the "
             "shares are each dissipation over gravity's input P_g; errors: standard error over "
             f"{BLOCKS} blocks of samples. Closure: (P_g + P_base + P_side + P_gg - dE/dt) / P_g, the "
             "three contact powers measured apart (wall fix, pair compute) against gravity's input "
             "and the measured change of the translational and rotational KE (dE/dt) over the span.",
             "", "| θ | branch | numerics | reached | KE | P_g | base share | side walls share | "
             "grain/grain share | dE/dt / P_g | closure | contacts per grain | basal contacts | "
             "CPU-s |", "|---" * 14 + "|"]
    for (theta, branch, level, how, run), b in results:
        pg = b["gravity"][0]
        share = {k: (-b[k][0] / pg, b[k][1] / pg) for k in ("base", "side", "pairs")}
        closure = (pg + b["base"][0] + b["side"][0] + b["pairs"][0] - b["dE_dt"]) / pg
        lines.append(
            f"| {theta} | {branch} | {level} | {how} ([state]({Path('..') / '..' / run}/)) | "
            f"{b['ke'][0]:.2f} | {_pm(b['gravity'])} | {_pm(share['base'], fmt='{:.2f}')} | "
            f"{_pm(share['side'], fmt='{:.2f}')} | {_pm(share['pairs'], fmt='{:.2f}')} | "
            f"{b['dE_dt'] / pg:+.3f} | {closure:+.3f} | {b['n_pairs'][0]:.2f} | {b['n_base'][0]:.0f} | "
            f"{b['cpu_s']:.0f} |")
    lines += ["", f"Machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the end "
              "(the CPU-s are of this process; the other core ran a campaign).", "",
              "What it says about the branches: [structure.md](structure.md)'s Reading."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--time", type=float, default=20.0, help="simulated span per state [sqrt(D/g)]")
    ap.add_argument("--every", type=float, default=0.05, help="sampling interval [sqrt(D/g)]")
    ap.add_argument("--only", type=float, action="append", default=None, help="only these angles")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "branches" / "dissipation.md")
    a = ap.parse_args(argv)
    results = []
    for st in STATES:
        if a.only and st[0] not in a.only:
            continue
        b = budget(ROOT / st[4], a.time, a.every)
        results.append((st, b))
        print(f"{st[0]} {st[1]} {st[2]}: " + ", ".join(
            f"{k} {b[k][0]:+.4f}" for k in TERMS) + f", dE/dt {b['dE_dt']:+.4f}, {b['cpu_s']:.0f} CPU-s",
            flush=True)
    text = table(results, a.time, a.every)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(text)
    # the measurements themselves beside the table (re-rendering needs no rerun)
    a.out.with_suffix(".json").write_text(json.dumps(
        [{"state": list(st), **b} for st, b in results], indent=1) + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
