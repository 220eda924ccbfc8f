"""chute's own 2-rank efficiency, samplers included, against bare LAMMPS's on the same
states; and one point on 2 ranks against two points at once on 1 rank each.

Issue 37 item 4 asks for `chute` on 2 ranks within 5 % of bare `lmp`'s parallel
efficiency, and for the README to say when a user should run one point on 2 ranks and
when two points at once. Both are measured here in ONE invocation, from committed
compact states (default: the paper's settings at 16 deg, the dense slow flow, and at
21 deg, the convective one), on the paper's scene (inputs/brodu2013/reference.toml at
the state's own angle, from the scene.toml beside the state). The variants, each its
own process (mpirun -np 2 for the 2-rank ones), same state, same numerics:

    chute1   chute's `Simulation` as `chute run` builds it (a run directory, the default
             samplers, sampling.every as the scene says), one rank
    chute2   the same on 2 ranks (the samplers' reductions included)
    lmp1     bare LAMMPS: the package's setup commands from the same state
             (`state.write_data_from_state` + `build.setup_commands`), one `run`, one rank
    lmp2     the same on 2 ranks
    pair     two chute1 processes at once (the same state), one rank each: what
             `chute sweep --jobs 2` does with two points on 2 cores

Each process builds its model and runs WARMUP steps (a compact state's contact springs
start at zero; chute's first chunk runs its `pre yes` setup and first sample), then
waits; the parent releases it (both at once for `pair`) and it times STEPS steps in
Python wall time (chute: `Simulation.run(steps=STEPS)`, chunked at the sampling interval
with its samplers and health checks; bare: `run STEPS pre no post yes`). Rounds are
interleaved (the variants' order rotates each round); the fastest of --rounds counts.

Printed per state:

    efficiency = t1 / (2 t2)        for chute and for bare lmp, and their difference
                                    (target: chute's within 5 % of lmp's, i.e.
                                    eff_chute / eff_lmp >= 0.95)
    chute / lmp                     time ratios on 1 and on 2 ranks (what the driver and
                                    its samplers add)
    throughput                      simulated time per wall second of the whole machine:
                                    one point on 2 ranks (STEPS dt / t2) against two
                                    points at once on 1 rank each (2 STEPS dt / t_pair,
                                    t_pair the slower of the two), and each of the pair's
                                    slowdown against a solo 1-rank run

The machine must be idle for the numbers to mean anything (the background campaign
paused). The 1-min load average is recorded before and after the invocation and at each
measurement, and each measurement's window is checked against /proc/stat: a measurement
is flagged CONTENDED when its ranks received less than 90 % of a core each (CPU/wall), or
other processes used more than 5 % of the machine's CPU during its window (busy CPU of
all cores minus this benchmark's own), or the host stole more than 2 %; the invocation is
flagged when the load before it exceeded 0.5 (something else was running) or when any
best-of measurement is contended.

    .venv/bin/python bench/chute_parallel.py                       # both states, defaults
    .venv/bin/python bench/chute_parallel.py --quick               # 1,000 steps, 1 round
    .venv/bin/python bench/chute_parallel.py STATE.npz --level spc10-cal --rounds 2 --json out.json

Defaults: --steps 5000 --warmup 1000 --rounds 3: 30 measurements, ~3-5 min for both states
on an idle 2-core machine (~0.7-1.2 ms per step on one rank at the paper's settings).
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

STATES = [ROOT / "results/brodu2013/theta_deg=16/state.npz",
          ROOT / "results/brodu2013/theta_deg=21/state.npz"]
SCENE = ROOT / "inputs" / "brodu2013" / "reference.toml"
VARIANTS = ("chute1", "chute2", "lmp1", "lmp2", "pair")
RANKS = {"chute1": 1, "chute2": 2, "lmp1": 1, "lmp2": 2, "pair": 1}
#: per rank, CPU received / wall below which a measurement is contended (study.engine.accounting)
MIN_CPU_RECEIVED = 0.9
#: share of the machine's CPU (all cores) used by other processes in a window: contended above
MAX_OTHERS_SHARE = 0.05
#: share of the CPU time stolen by the hypervisor in a window: contended above
MAX_STEAL_SHARE = 0.02
#: 1-min load average before the invocation above which the machine was not idle
IDLE_LOAD = 0.5
#: the efficiency target of issue 37: eff_chute / eff_lmp >= 1 - TARGET
TARGET = 0.05
CORES = os.cpu_count() or 1
HZ = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
LOOP_RE = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
SECTION_RE = re.compile(r"^(Pair|Neigh|Comm|Output|Modify|Other)\s*\|[^|\n]*\|\s*([0-9.eE+-]+)\s*\|", re.M)


# -- the scene ---------------------------------------------------------------------------
def scene_for(state: Path, scene_path: Path, sets: list[str], level: str | None):
    """The paper's scene at the state's own angle (the scene.toml beside it, if any),
    with --set overrides and a fidelity level (inputs/fidelity/LEVEL.toml) on top."""
    import tomllib

    from study import load_scene

    over: list[str] = []
    beside = state.parent / "scene.toml"
    if beside.is_file():
        theta = tomllib.loads(beside.read_text())["channel"]["theta_deg"]
        over.append(f"channel.theta_deg={theta}")
    scene = load_scene(scene_path, [*over, *sets])
    if level:
        from study.engine.levels import load_level

        d = load_level(ROOT / "inputs" / "fidelity" / f"{level}.toml")
        if "numerics.steps_per_contact" in d and "numerics.dt" not in d:
            d["numerics.dt"] = None
        if "numerics.dt" in d and "numerics.steps_per_contact" not in d:
            d["numerics.steps_per_contact"] = None
        d["numerics.skin"] = None  # automatic for the level's dt, as a ladder run
        scene = scene.replace(**d)
    return scene


# -- machine counters --------------------------------------------------------------------
def cpu_ticks() -> dict | None:
    """All CPUs' jiffies from /proc/stat: used (user + nice + system + irq + softirq: what
    the guest's processes ran), steal and total; None off Linux."""
    try:
        f = Path("/proc/stat").read_text().split("\n", 1)[0].split()
    except OSError:
        return None
    user, nice, system, idle, iowait, irq, softirq, steal = (int(x) for x in f[1:9])
    used = user + nice + system + irq + softirq
    return {"used": used, "steal": steal, "total": used + idle + iowait + steal}


def load1() -> float:
    try:
        return os.getloadavg()[0]
    except (AttributeError, OSError):
        return float("nan")


# -- workers -----------------------------------------------------------------------------
def _wait_for(path: Path, poll: float = 0.002) -> None:
    while not path.exists():
        time.sleep(poll)


def _timed(comm, fn, sync: Path, tag: str, extra: dict, after=None) -> None:
    """Say ready, wait for the parent's go, time fn() on every rank, call after() (not
    timed), report, wait for the parent's exit."""
    if comm.rank == 0:
        (sync / f"{tag}.ready").write_text(json.dumps(extra))
        _wait_for(sync / "go")
    comm.Barrier()
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    comm.Barrier()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    cpus = comm.gather(cpu, root=0)
    if after is not None:
        after()
    if comm.rank == 0:
        res = {**extra, "wall": wall, "cpu_total": sum(cpus), "cpu_min_rank": min(cpus), "ranks": comm.size}
        tmp = sync / f"{tag}.done.tmp"
        tmp.write_text(json.dumps(res))
        tmp.rename(sync / f"{tag}.done")
        _wait_for(sync / "exit", 0.01)
    comm.Barrier()


def worker(kind: str, state: Path, scene, warmup: int, steps: int, sync: Path, tag: str, work: Path) -> None:
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    t0 = time.perf_counter()
    if kind == "chute":
        from study import Simulation

        sim = Simulation(scene, out_dir=work / "run", start_from=state, progress=False)
        setup = time.perf_counter() - t0
        t0 = time.perf_counter()
        sim.run(steps=warmup)
        warm = time.perf_counter() - t0
        every = scene.sampling.every if scene.sampling.enabled else 0
        extra = {"kind": kind, "atoms": sim.natoms, "steps": steps, "warmup": warmup, "dt": scene.dt,
                 "samplers": [type(s).__name__ for s in sim.samplers], "setup_s": setup, "warmup_s": warm,
                 "samples": ((warmup + steps) // every - warmup // every) if every else 0,
                 "lammps_version": sim.lammps_version}
        _timed(comm, lambda: sim.run(steps=steps), sync, tag, extra)
        sim.close()
        return
    from study.engine import _lammps, build
    from study.engine.state import load_state, write_data_from_state

    data = None
    if comm.rank == 0:
        data = str(write_data_from_state(load_state(state), work / "grains.data", scene))
    data = comm.bcast(data, root=0)
    log = work / "log.lammps"
    lmp = _lammps.lammps(cmdargs=["-nocite", "-log", str(log), "-screen", "none"], comm=comm)
    for c in build.setup_commands(scene, data):
        lmp.command(c)
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    lmp.command(f"run {warmup}")
    warm = time.perf_counter() - t0
    extra = {"kind": kind, "atoms": int(lmp.get_natoms()), "steps": steps, "warmup": warmup, "dt": scene.dt,
             "setup_s": setup, "warmup_s": warm, "samples": 0, "lammps_version": str(lmp.version())}

    def breakdown():  # LAMMPS's own account of the timed steps
        if comm.rank == 0:
            text = log.read_text()
            last = text[text.rindex("Loop time"):]
            extra["loop_s"] = float(LOOP_RE.search(last).group(1))
            extra["sections_s"] = {k: float(v) for k, v in SECTION_RE.findall(last)}

    _timed(comm, lambda: lmp.command(f"run {steps} pre no post yes"), sync, tag, extra, breakdown)
    lmp.close()


# -- the parent --------------------------------------------------------------------------
def _worker_cmd(a, variant: str, state: Path, sync: Path, tag: str, work: Path) -> list[str]:
    kind = "lmp" if variant.startswith("lmp") else "chute"
    pre = [str(Path(sys.executable).parent / "mpirun"), "-np", "2"] if RANKS[variant] == 2 else []
    cmd = [*pre, sys.executable, __file__, "--worker", kind, str(state), str(sync), tag, str(work),
           "--steps", str(a.steps), "--warmup", str(a.warmup), "--scene", str(a.scene),
           *(f"--set={kv}" for kv in a.set)]
    if a.level:
        cmd += ["--level", a.level]
    return cmd


def measure(a, variant: str, state: Path, tmp: Path, n: int) -> dict:
    """One measurement: its process(es) built and warmed up, released together, timed."""
    sync = tmp / f"m{n}"
    sync.mkdir()
    tags = ["a", "b"] if variant == "pair" else ["a"]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    procs = []
    for tag in tags:
        work = sync / f"work-{tag}"
        work.mkdir()
        out = open(sync / f"{tag}.out", "w")
        procs.append((tag, subprocess.Popen(_worker_cmd(a, variant, state, sync, tag, work), stdout=out,
                                            stderr=subprocess.STDOUT, env=env, cwd=ROOT), out))

    def check_alive(done_ok: bool = False):
        for tag, p, out in procs:
            ended = p.poll() is not None
            if ended and (p.returncode != 0 or not (done_ok or (sync / f"{tag}.done").exists())):
                out.flush()
                sys.stderr.write((sync / f"{tag}.out").read_text()[-4000:])
                for _, q, _ in procs:
                    if q.poll() is None:
                        q.kill()
                raise SystemExit(f"{variant} worker failed (exit {p.returncode}) on {state}")

    while not all((sync / f"{t}.ready").exists() for t in tags):
        check_alive()
        time.sleep(0.01)
    load_go, ticks0, c0, w0 = load1(), cpu_ticks(), time.process_time(), time.perf_counter()
    (sync / "go").touch()
    while not all((sync / f"{t}.done").exists() for t in tags):
        check_alive()
        time.sleep(0.005)
    window, ticks1, mine = time.perf_counter() - w0, cpu_ticks(), time.process_time() - c0
    load_done = load1()
    (sync / "exit").touch()
    for tag, p, out in procs:
        p.wait()
        check_alive(done_ok=True)
        out.close()
    runs = [json.loads((sync / f"{t}.done").read_text()) for t in tags]
    ours = sum(r["cpu_total"] for r in runs) + mine
    r0 = runs[0]
    rec = {"variant": variant, "ranks": RANKS[variant], "processes": len(runs), "wall": max(r["wall"] for r in runs),
           "walls": [r["wall"] for r in runs], "atoms": r0["atoms"], "steps": r0["steps"], "dt": r0["dt"],
           "samples": r0["samples"], "setup_s": r0["setup_s"], "warmup_s": r0["warmup_s"],
           "cpu_over_wall_per_rank": min(r["cpu_min_rank"] / r["wall"] for r in runs),
           "load_at_go": load_go, "load_at_done": load_done, "window_s": window,
           "lammps_version": r0["lammps_version"]}
    for k in ("samplers", "loop_s", "sections_s"):
        if k in r0:
            rec[k] = r0[k]
    if ticks0 and ticks1 and ticks1["total"] > ticks0["total"]:
        used = (ticks1["used"] - ticks0["used"]) / HZ
        rec["others_share"] = max(used - ours, 0.0) / (window * CORES)
        rec["steal_share"] = (ticks1["steal"] - ticks0["steal"]) / (ticks1["total"] - ticks0["total"])
    else:
        rec["others_share"] = rec["steal_share"] = float("nan")
    rec["contended"] = bool(rec["cpu_over_wall_per_rank"] < MIN_CPU_RECEIVED
                            or rec["others_share"] > MAX_OTHERS_SHARE
                            or rec["steal_share"] > MAX_STEAL_SHARE)
    if a.verbose:
        print(f"  {variant:7s} {rec['wall']:8.3f} s  CPU/wall/rank {rec['cpu_over_wall_per_rank']:.2f}  "
              f"others {100 * rec['others_share']:.1f} %  steal {100 * rec['steal_share']:.1f} %  "
              f"load {load_done:.2f}{'  CONTENDED' if rec['contended'] else ''}", file=sys.stderr, flush=True)
    return rec


def ratios(best: dict[str, dict]) -> dict:
    t = {v: r["wall"] for v, r in best.items()}
    nan = float("nan")
    out: dict = {}
    for k in ("chute", "lmp"):
        out[f"efficiency_{k}"] = t[f"{k}1"] / (2 * t[f"{k}2"]) if f"{k}1" in t and f"{k}2" in t else nan
    out["efficiency_difference"] = out["efficiency_chute"] - out["efficiency_lmp"]
    out["efficiency_ratio"] = out["efficiency_chute"] / out["efficiency_lmp"]
    out["chute_over_lmp_1rank"] = t["chute1"] / t["lmp1"] if "chute1" in t and "lmp1" in t else nan
    out["chute_over_lmp_2ranks"] = t["chute2"] / t["lmp2"] if "chute2" in t and "lmp2" in t else nan
    any_r = next(iter(best.values()))
    sim = any_r["steps"] * any_r["dt"]  # simulated time per point per measurement [sqrt(D/g)]
    out["throughput_1point_1rank"] = sim / t["chute1"] if "chute1" in t else nan
    out["throughput_1point_2ranks"] = sim / t["chute2"] if "chute2" in t else nan
    out["throughput_2points_1rank_each"] = 2 * sim / t["pair"] if "pair" in t else nan
    out["pair_over_2ranks"] = out["throughput_2points_1rank_each"] / out["throughput_1point_2ranks"]
    out["pair_slowdown"] = t["pair"] / t["chute1"] if "pair" in t and "chute1" in t else nan
    out["speedup_2ranks"] = t["chute1"] / t["chute2"] if "chute1" in t and "chute2" in t else nan
    return out


def report(state: Path, scene, best: dict[str, dict], rat: dict, a) -> str:
    name = state.relative_to(ROOT) if state.is_relative_to(ROOT) else state
    r0 = next(iter(best.values()))
    samples = next((r["samples"] for v, r in best.items() if not v.startswith("lmp")), 0)
    lines = [f"{name}: theta {scene.channel.theta_deg:g} deg, {r0['atoms']} grains, dt {scene.dt:.4g}, "
             f"{a.steps} steps after {a.warmup} ({samples} samples by chute's samplers), fastest of "
             f"{a.rounds} round(s)" + (f", level {a.level}" if a.level else ""),
             f"{'variant':8s}{'wall s':>9s}{'ms/step':>9s}{'Matom-step/s':>13s}{'sim/wall':>10s}"
             f"{'setup s':>9s}{'CPU/wall':>9s}{'others':>8s}{'steal':>7s}{'load':>6s}  contended"]
    for v, r in best.items():
        sim = r["steps"] * r["dt"] * r["processes"]
        lines.append(f"{v:8s}{r['wall']:9.3f}{1e3 * r['wall'] / r['steps']:9.3f}"
                     f"{r['atoms'] * r['steps'] * r['processes'] / r['wall'] / 1e6:13.2f}{sim / r['wall']:10.4f}"
                     f"{r['setup_s']:9.1f}{r['cpu_over_wall_per_rank']:9.2f}{100 * r['others_share']:7.1f}%"
                     f"{100 * r['steal_share']:6.1f}%{r['load_at_done']:6.2f}  {'YES' if r['contended'] else 'no'}")
    for v in ("lmp1", "lmp2"):
        if v in best and "sections_s" in best[v]:
            s = best[v]["sections_s"]
            lines.append(f"{v} LAMMPS Loop {best[v]['loop_s']:.3f} s: "
                         + ", ".join(f"{k} {x:.3f}" for k, x in s.items()))
    have = set(best)
    if {"chute1", "chute2", "lmp1", "lmp2"} <= have:
        verdict = "met" if rat["efficiency_ratio"] >= 1 - TARGET else "NOT met"
        if any(best[v]["contended"] for v in ("chute1", "chute2", "lmp1", "lmp2")):
            verdict += ", but contended: no verdict"
        lines.append(f"2-rank efficiency t1/(2 t2): chute {rat['efficiency_chute']:.3f}, bare lmp "
                     f"{rat['efficiency_lmp']:.3f}; chute - lmp {rat['efficiency_difference']:+.3f} "
                     f"(chute/lmp {rat['efficiency_ratio']:.3f}; target >= {1 - TARGET:.2f}: {verdict})")
    if {"chute1", "lmp1"} <= have or {"chute2", "lmp2"} <= have:
        lines.append(f"chute / bare lmp time: 1 rank {rat['chute_over_lmp_1rank']:.3f}, 2 ranks "
                     f"{rat['chute_over_lmp_2ranks']:.3f} (what the driver, its chunks and samplers add)")
    if {"chute1", "chute2", "pair"} <= have:
        lines.append(f"machine throughput [sqrt(D/g) per wall s]: one point on 1 rank "
                     f"{rat['throughput_1point_1rank']:.4f}, one point on 2 ranks "
                     f"{rat['throughput_1point_2ranks']:.4f}, two points at once on 1 rank each "
                     f"{rat['throughput_2points_1rank_each']:.4f}: two at once = {rat['pair_over_2ranks']:.2f}x "
                     f"one on 2 ranks (each of the pair {rat['pair_slowdown']:.2f}x slower than alone; "
                     f"one point's speed-up on 2 ranks t1/t2 = {rat['speedup_2ranks']:.2f})")
    flagged = [v for v, r in best.items() if r["contended"]]
    if flagged:
        lines.append(f"CONTENDED: {', '.join(flagged)} (CPU/wall per rank < {MIN_CPU_RECEIVED}, other "
                     f"processes > {100 * MAX_OTHERS_SHARE:.0f} % of the CPU, or steal > "
                     f"{100 * MAX_STEAL_SHARE:.0f} %): these numbers do not measure the decomposition")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("states", nargs="*", type=Path, help="compact states (.npz); default: "
                    "results/brodu2013/theta_deg=16 and =21")
    ap.add_argument("--scene", type=Path, default=SCENE, help="scene TOML (default the paper's); its "
                    "channel.theta_deg is the state's own (scene.toml beside it) unless --set")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scene override")
    ap.add_argument("--level", default=None, help="fidelity level, inputs/fidelity/LEVEL.toml (e.g. spc10-cal)")
    ap.add_argument("--steps", type=int, default=None, help="timed steps (default 5000; --quick 1000)")
    ap.add_argument("--warmup", type=int, default=None, help="steps before timing (default 1000; --quick 100)")
    ap.add_argument("--rounds", type=int, default=None, help="interleaved rounds, fastest counts "
                    "(default 3; --quick 1)")
    ap.add_argument("--quick", action="store_true", help="a smoke test: 1,000 steps, 100 warm-up, 1 round")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--json", type=Path, help="write every measurement and the ratios here")
    ap.add_argument("-v", "--verbose", action="store_true", help="each measurement as it is taken (stderr)")
    ap.add_argument("--worker", nargs=5, metavar=("KIND", "STATE", "SYNC", "TAG", "WORK"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    a.steps = a.steps if a.steps is not None else (1000 if a.quick else 5000)
    a.warmup = a.warmup if a.warmup is not None else (100 if a.quick else 1000)
    a.rounds = a.rounds if a.rounds is not None else (1 if a.quick else 3)
    if a.worker:
        kind, state, sync, tag, work = a.worker
        state = Path(state)
        worker(kind, state, scene_for(state, a.scene, a.set, a.level), a.warmup, a.steps, Path(sync), tag,
               Path(work))
        return 0
    variants = [v for v in a.variants.split(",") if v]
    bad = [v for v in variants if v not in VARIANTS]
    if bad:
        ap.error(f"unknown variant(s) {bad}; choose from {','.join(VARIANTS)}")
    states = [s.resolve() for s in (a.states or STATES)]
    from study.engine.state import check_start

    for st in states:
        check_start(st, scene_for(st, a.scene, a.set, a.level))
    load_before = load1()
    rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                         text=True).stdout.strip()
    print(f"chute_parallel: {CORES} cores, load average before {load_before:.2f}"
          + (f" (> {IDLE_LOAD}: the machine is NOT idle)" if load_before > IDLE_LOAD else " (idle)")
          + f"; git {rev}; {a.steps} steps after {a.warmup}, {a.rounds} round(s)", flush=True)
    out = {"invocation": {"argv": sys.argv[1:] if argv is None else list(argv), "git": rev, "cores": CORES,
                          "load_before": load_before, "steps": a.steps, "warmup": a.warmup, "rounds": a.rounds,
                          "level": a.level, "sets": a.set},
           "states": {}}
    any_contended = load_before > IDLE_LOAD
    n = 0
    with tempfile.TemporaryDirectory(prefix="chute-parallel-") as tmp:
        for st in states:
            scene = scene_for(st, a.scene, a.set, a.level)
            allm: list[dict] = []
            best: dict[str, dict] = {}
            for rnd in range(a.rounds):
                order = variants[rnd % len(variants):] + variants[:rnd % len(variants)]
                for v in order:
                    n += 1
                    r = measure(a, v, st, Path(tmp), n)
                    r["round"] = rnd
                    allm.append(r)
                    if v not in best or r["wall"] < best[v]["wall"]:
                        best[v] = r
            best = {v: best[v] for v in variants}
            rat = ratios(best)
            print("\n" + report(st, scene, best, rat, a), flush=True)
            any_contended |= any(r["contended"] for r in best.values())
            key = str(st.relative_to(ROOT) if st.is_relative_to(ROOT) else st)
            out["states"][key] = {"theta_deg": scene.channel.theta_deg, "measurements": allm,
                                  "best": best, "ratios": rat}
    load_after = load1()
    out["invocation"]["load_after"] = load_after
    out["invocation"]["contended"] = any_contended
    print(f"\nload average after {load_after:.2f}; "
          + ("CONTENDED invocation: rerun on an idle machine before quoting these numbers" if any_contended
             else "no measurement contended"))
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
