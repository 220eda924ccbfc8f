"""`chute`: the command line.

    chute run [SCENE.toml] [--out DIR] [--set key=value ...] [--resume] [--start-from STATE]
    chute contact SCENE.toml [--measure] [--json]
    chute figures RUN_OR_SWEEP_DIR
    chute render RUN_DIR [--frame N] [--out PNG] [--color vx|vy|vz|speed]
    chute report SWEEP_DIR
    chute campaign DIR [DIR ...] [--out TABLE.md]
    chute campaign run|status PLAN.toml [--runs DIR]
    chute library [--theta T] [--level L] [--write]
    chute launch-map RUN_DIRS... --out DIR [--library FILE] [--states DIR]
    chute phase-map RUN_DIRS... --out DIR [--open]
    chute sweep SCENE.toml --set channel.theta_deg=13:23:1 --out DIR [--jobs N | --slurm ...]
    chute sweep --collect DIR
    chute fidelity SCENE.toml --out DIR [--start-from RESTART]

`chute run` with no scene runs the packaged demo. Under `mpirun -np 2 chute run ...`
every rank runs the same command; only rank 0 prints.

One module a little over ~500 lines: the parsers of every subcommand in one place (the
CLI table of README.md), each handing over to its room at once (docs/architecture.md);
nothing imports it.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from .console import say
from .engine import signals
from .resources import DataFileMissing
from .rundir import RunDir, SweepDir
from .errors import (DamagedFile, LammpsError, RunDirectoryBusy, RunError, RunInterrupted, SceneError,
                     StartError, WriteFailed)
from .files import is_write_failure

#: exit code of a write the filesystem refused (full disk, quota, I/O error): what was
#: written before (the previous checkpoint, completed outputs) is intact
WRITE_FAILED = 7


_print = say


def _version() -> str:
    """The installed distribution's version (the package's own where it is not installed)."""
    from importlib import metadata

    try:
        return metadata.version("chute-study")
    except metadata.PackageNotFoundError:
        from ._version import __version__

        return __version__


def _image_size(text: str) -> tuple[int, int]:
    """'800x600' -> (800, 600), for argparse."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels, got {text!r}")
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"image size must be positive, got {text!r}")
    return w, h


def _add_scene_args(p: argparse.ArgumentParser, optional: bool = False) -> None:
    if optional:
        p.add_argument("scene", nargs="?", default=None,
                       help="scene TOML file (default: the packaged demo scene)")
    else:
        p.add_argument("scene", help="scene TOML file")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key, e.g. --set channel.theta_deg=18 (repeatable)")


def cmd_run(args) -> int:
    from .workflow.runner import run_scene

    from .scene import load_scene

    scene = load_scene(args.scene, args.overrides)
    out = Path(args.out) if args.out else Path("runs") / scene.name
    if args.start_from and args.start_from.startswith("library:"):  # results/library.toml
        from .workflow.library import describe, pick_state

        state, entry = pick_state(args.start_from, scene)
        _print(f"--start-from {args.start_from}: {describe(entry)}")
        args.start_from = str(state)
    if args.start_from:
        from .engine.simulation import latest_checkpoint
        from .engine.state import check_start

        if not args.resume or latest_checkpoint(out) is None:  # the start will be used
            check_start(args.start_from, scene)  # before the run directory is made
    signals.install()
    result = run_scene(scene, out, resume=args.resume, echo=args.echo,
                       progress=None if not args.quiet else False, status_file=args.status,
                       start_from=args.start_from, steady_since=args.steady_since)
    _print(f"outcome: {result['outcome']}")
    _print(f"outputs in {out.resolve()}:")
    for name in (RunDir.SCENE, RunDir.LOG, RunDir.TIMESERIES, RunDir.FIELDS, RunDir.RUN_INFO):
        if (out / name).exists():
            _print(f"  {out / name}")
    return 0


def cmd_state(args) -> int:
    from .engine.state import compact_run, load_state, resize_state, save_state

    from .engine.checkpoints import records

    src = Path(args.run_dir)
    if src.suffix != ".npz" and not records(src):
        run = RunDir(src)
        hint = (f"; its {run.state} is a compact state already (an export point)"
                if run.state.is_file() else
                ": give a run directory (a run writes one every run.checkpoint_every) or a .npz state")
        print(f"chute state: {src} has no checkpoint ({RunDir.CHECKPOINTS}/{RunDir.LATEST}){hint}",
              file=sys.stderr)
        return 2
    if args.length is None:
        if src.suffix == ".npz":
            print(f"chute state: {src} is a compact state already; give --length L to resize it",
                  file=sys.stderr)
            return 2
        out = compact_run(src, Path(args.out) if args.out else None)
        _print(f"compact state: {out} ({out.stat().st_size / 1e6:.2f} MB)")
        return 0
    if src.suffix == ".npz":
        try:
            state = load_state(src)
        except ValueError as err:  # missing, damaged or not a compact state
            print(f"chute state: {err}", file=sys.stderr)
            return 2
        default = src.with_name(f"{src.stem}-L{args.length:g}.npz")
    else:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            state = load_state(compact_run(src, Path(tmp) / RunDir.STATE))
        default = src / f"state-L{args.length:g}.npz"
    try:
        resized = resize_state(state, args.length)
    except ValueError as err:
        print(f"chute state: {err}", file=sys.stderr)
        return 2
    out = save_state(resized, Path(args.out) if args.out else default)
    L0 = float(resized["resized_from"])
    how = (f"{args.length / L0:g} copies along x" if args.length > L0 else
           f"a window of it; {int(resized['reinserted'])} grains that overlapped across the new "
           f"period were moved above the free surface")
    _print(f"compact state: {out}: L = {L0:g} -> {args.length:g} D, {resized['ids'].size} grains ({how}); "
           f"start from it with --set channel.L={args.length:g} --start-from {out}")
    return 0


def cmd_restore(args) -> int:
    from .workflow.restore import is_export_point, restore_point, restore_sweep

    src, out = Path(args.export), Path(args.out)
    if is_export_point(src):
        info = restore_point(src, out)
        _print(f"chute restore: {out} restored at t = {float(info['time']):g} ({info['samplers']}); "
               f"continue it with: chute run {RunDir(out).scene} --out {out} --resume")
        return 0
    for name, what in restore_sweep(src, out):
        _print(f"chute restore: {out / name}: {what}")
    _print(f"continue with the sweep's own command and --out {out} (it resumes every point)")
    return 0


def cmd_contact(args) -> int:
    from .contact import m_eff
    from .scene import load_scene

    scene = load_scene(args.scene, args.overrides)
    if args.calibrate:
        from .engine.calibrate import calibrate, report

        try:
            cal = calibrate(scene, reference_dt=args.reference_dt)
        except (ValueError, RuntimeError) as exc:
            raise SceneError(f"chute contact --calibrate: {exc}") from None
        if args.json:
            _print(json.dumps({"dt": cal.dt, "reference_dt": cal.reference_dt,
                               "overrides": cal.overrides, "target": cal.target,
                               "plain_law": cal.before, "calibrated": cal.after,
                               "spread": cal.spread}, indent=1))
        else:
            _print(report(cal))
        return 0
    gg = scene.material.grain_grain.law()
    gw = scene.material.grain_wall.law()
    out = {
        "k_n_grain_grain": gg.k_n, "k_t_grain_grain": gg.k_t,
        "k_n_grain_wall": gw.k_n, "k_t_grain_wall": gw.k_t,
        "xgammat_grain_grain": gg.xgammat, "xgammat_grain_wall": gw.xgammat,
        "gamma_n_grain_grain_mean_pair": gg.gamma_n(m_eff(1.0, 1.0)),
        "gamma_n_grain_wall_mean_grain": gw.gamma_n(1.0),
        "dt": scene.dt,
        "contact_time": scene.mean_contact_time,
        "contact_time_grain_wall": gw.contact_time(1.0),
        "contact_time_shortest": scene.shortest_contact_time,
        "steps_per_contact": scene.mean_contact_time / scene.dt,
        "steps_per_contact_shortest": scene.shortest_contact_time / scene.dt,
        "pair_model": scene.numerics.pair_model,
    }
    targets = {"e_n_grain_grain": gg.e_n, "e_t_grain_grain": gg.e_t,
               "e_n_grain_wall": gw.e_n, "e_t_grain_wall": gw.e_t}
    if args.measure:
        from .engine import collide

        m = collide.measure(scene)
        out.update({k: m[k] for k in targets})
        if args.dt:
            out["dt_scan"] = [{"dt": dt, **{k: v for k, v in collide.measure(scene, dt=dt).items()
                                            if k in targets}} for dt in args.dt]
        out["measured_with"] = ("grain/grain: D = 0.9 and 1.1 head-on and oblique; grain/wall: "
                                "D = 1 on the base; oblique at v_t/v_n = "
                                f"{collide.STICKING_FRACTION:g} of the sticking limit")
    if args.json:
        _print(json.dumps(out, indent=1))
        return 0
    _print(f"scene {scene.name}: pair model {scene.numerics.pair_model}")
    for kind, law in (("grain/grain", gg), ("grain/wall", gw)):
        _print(f"  {kind:12s} e_n = {law.e_n:g}  e_t = {law.e_t:g}  mu = {law.mu:g}  "
               f"k_n = {law.k_n:g}  k_t = {law.k_t:.6g} m g/D  xgammat = {law.xgammat:.6g}")
    _print(f"  contact time (two mean grains) = {out['contact_time']:.5g} sqrt(D/g); "
           f"grain/wall = {out['contact_time_grain_wall']:.5g}; shortest = {out['contact_time_shortest']:.5g}")
    _print(f"  dt = {scene.dt:.4g} sqrt(D/g): {out['steps_per_contact']:.1f} steps per contact "
           f"({out['steps_per_contact_shortest']:.1f} in the shortest)")
    if args.measure:
        _print("  measured in LAMMPS (binary collisions) vs target:")
        for k, t in targets.items():
            _print(f"    {k:16s} {out[k]:.5f}  target {t:g}  ({100 * (out[k] / t - 1):+.2f}%)")
        if args.dt:
            _print("  convergence with dt (steps per contact = contact time / dt):")
            _print("    " + f"{'dt':>9s} " + " ".join(f"{k:>16s}" for k in targets))
            for row in out["dt_scan"]:
                _print("    " + f"{row['dt']:9.2e} " + " ".join(f"{row[k]:16.5f}" for k in targets))
    return 0


def _delegate(module: str, name: str = "main"):
    """A subcommand that hands its arguments on to `module.name(argv)`, one of analysis'
    own parsers (imported when the subcommand runs: `chute run` never loads them)."""
    def cmd(args) -> int:
        import importlib

        from analysis._common import DamagedFile

        try:
            return getattr(importlib.import_module(module), name)(args.rest)
        except DamagedFile as exc:  # a run's damaged file: one line (main prints it)
            print(f"chute {args.command}: {exc}", file=sys.stderr)
            return 2
    return cmd


cmd_figures = _delegate("analysis.reporting.cli", "figures_main")


def cmd_render(args) -> int:
    from analysis.reporting.render import ViewerMissing, render

    try:
        png = render(args.run_dir, out=args.out, frame=args.frame, size=args.size,
                     color=args.color)
    except ViewerMissing as exc:
        print(f"chute render: {exc}", file=sys.stderr)
        return 6
    except (FileNotFoundError, IndexError) as exc:
        print(f"chute render: {exc}", file=sys.stderr)
        return 1
    _print(f"wrote {png}")
    return 0


cmd_report = _delegate("analysis.reporting.cli", "report_main")
cmd_compare = _delegate("analysis.reporting.compare")
cmd_campaign = _delegate("analysis.reporting.campaign")
cmd_history = _delegate("analysis.reporting.history")
cmd_library = _delegate("analysis.reporting.library")
cmd_launch_map = _delegate("analysis.reporting.launch_map")
cmd_phase_map = _delegate("analysis.reporting.phase_map")


def cmd_lean(args) -> int:
    from .workflow.lean import main

    return main(args.rest)


def cmd_plan(args) -> int:
    from .workflow.driver import main

    return main(args.rest)


def cmd_sweep(args) -> int:
    from .workflow.sweep import run_sweep

    return run_sweep(args, report=_sweep_report)


def _sweep_report(where: Path) -> Path:
    """`chute sweep --collect`'s report of a sweep directory: analysis's reporting is
    called from the CLI, so that the workflow never imports it."""
    from analysis.reporting.report import write_report

    return write_report(where)


def cmd_fidelity(args) -> int:
    from .workflow.fidelity import run_ladder

    return run_ladder(args)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="chute", description=__doc__.split("\n\n")[0])
    p.add_argument("--version", action="version", version=f"chute-study {_version()}")
    sub = p.add_subparsers(dest="command")

    r = sub.add_parser("run", help="run a chute scene (default: the packaged demo)")
    _add_scene_args(r, optional=True)
    r.add_argument("--out", help="run directory (default runs/<scene name>)")
    r.add_argument("--resume", action="store_true", help="continue from the newest checkpoint in --out")
    r.add_argument("--echo", action="store_true", help="show LAMMPS's screen output")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--start-from", default=None, metavar="STATE",
                   help=f"start from a compact state (.npz, e.g. results/brodu2013/*/{RunDir.STATE}) or a "
                        "LAMMPS restart file of the same channel instead of the paper's drop; "
                        "library:THETA (or library:nearest) takes the committed steady state of the "
                        "scene's channel nearest to THETA (its own angle) from results/library.toml; "
                        "library:THETA:BRANCH keeps to a regime or an origin (drop, from-above, "
                        "from-below), e.g. library:16:from-above")
    r.add_argument("--steady-since", type=float, default=None, metavar="T",
                   help="with run.until = \"time\": count the windows from T [sqrt(D/g)] on as "
                        "steady (e.g. 0 when --start-from is a steady state); pass it again on "
                        "--resume")
    r.add_argument("--status", metavar="FILE",
                   help="also write the progress numbers to FILE as JSON (chute sweep --jobs reads it)")
    r.set_defaults(func=cmd_run)
    st = sub.add_parser("state", help="write a run's newest checkpoint as a compact state (.npz), "
                                      "or give a state another periodic length (--length)")
    st.add_argument("run_dir", help="a run directory, or a compact state (.npz) with --length")
    st.add_argument("--out", default=None, help=f"output file (default RUN_DIR/{RunDir.STATE}; with "
                                                "--length, STATE-L<L>.npz)")
    st.add_argument("--length", type=float, default=None, metavar="L",
                    help="resize to periodic length L [D]: a whole multiple tiles copies along x, a "
                         "shorter L cuts a window holding the holdup's grains (study/engine/state.py)")
    st.set_defaults(func=cmd_state)

    rs = sub.add_parser("restore", help="rebuild lost run directories from their export "
                                         "(chute sweep --collect DIR --export OUT) to --resume")
    rs.add_argument("export", help="an export directory (e.g. results/brodu2013) or one of its points")
    rs.add_argument("--out", required=True, help="the run directory (or sweep directory) to make")
    rs.set_defaults(func=cmd_restore)

    c = sub.add_parser("contact", help="contact-law coefficients; --measure runs binary collisions")
    _add_scene_args(c, optional=True)
    c.add_argument("--measure", action="store_true", help="measure e_n, e_t in LAMMPS collisions")
    c.add_argument("--json", action="store_true", help="print JSON")
    c.add_argument("--dt", type=lambda v: [float(x) for x in v.split(",")], default=None,
                   help="with --measure: also measure at these time steps, e.g. 1e-4,2.5e-5,1e-5")
    c.add_argument("--calibrate", action="store_true",
                   help="choose the dashpots (material.*.dashpot_e_n, dashpot_xgammat) that make "
                        "collisions at the scene's dt reproduce the paper's law at --reference-dt; "
                        "prints the scene keys (study/engine/calibrate.py)")
    c.add_argument("--reference-dt", type=float, default=1.0e-4, metavar="DT",
                   help="with --calibrate: the time step whose collisions are reproduced "
                        "(default 1e-4, the paper's)")
    c.set_defaults(func=cmd_contact)

    f = sub.add_parser("figures", help="draw the paper's figures from a run or sweep directory")
    f.add_argument("rest", nargs=argparse.REMAINDER)
    f.set_defaults(func=cmd_figures)
    rd = sub.add_parser("render", help="picture of the grains from a run's dump series (OVITO), "
                                       "seen along the flow, coloured by velocity")
    rd.add_argument("run_dir", help="run directory with a dump/ series (output.dump_every > 0)")
    rd.add_argument("--frame", type=int, default=-1,
                    help="index into the dump series (default -1: the last)")
    rd.add_argument("--out", help="PNG file (default RUN_DIR/figures/grains.<step>.png)")
    rd.add_argument("--color", choices=("vx", "vy", "vz", "speed"), default="vx",
                    help="colour by this velocity component (default vx, downslope)")
    rd.add_argument("--size", type=_image_size, default=(800, 600),
                    help="image size in pixels, WxH (default 800x600)")
    rd.set_defaults(func=cmd_render)
    rp = sub.add_parser("report", help="write report.md comparing a sweep with the paper")
    rp.add_argument("rest", nargs=argparse.REMAINDER)
    rp.set_defaults(func=cmd_report)

    cp = sub.add_parser("compare", help="every steady observable of a run against a reference "
                                        "run, with errors (e.g. a fast-forward against the paper's settings)")
    cp.add_argument("rest", nargs=argparse.REMAINDER)
    cp.set_defaults(func=cmd_compare)

    cg = sub.add_parser("campaign", help="one table of every run of several sweep directories "
                                         "(numerics, start, outcome, time to steady, observables, cost); "
                                         "campaign run|status PLAN.toml: run a campaign plan, or "
                                         "where each of its jobs stands")
    cg.add_argument("rest", nargs=argparse.REMAINDER)
    cg.set_defaults(func=cmd_campaign)

    ch = sub.add_parser("history", help="a run's kinetic energy by time and its averaging windows "
                                        "(KE, wall friction, surface curvature): is it still moving?")
    ch.add_argument("rest", nargs=argparse.REMAINDER)
    ch.set_defaults(func=cmd_history)

    lb = sub.add_parser("library", help="the committed steady states (results/library.toml): list, "
                                        "filter (--theta, --level), regenerate (--write)")
    lb.add_argument("rest", nargs=argparse.REMAINDER)
    lb.set_defaults(func=cmd_library)

    lm = sub.add_parser("launch-map", help="the branch map of launched starts (issue 36): per run the start's "
                                           "and the final KE, trend and branch verdict; U_c brackets; "
                                           "writes launch_map.md, .png, .nc")
    lm.add_argument("rest", nargs=argparse.REMAINDER)
    lm.set_defaults(func=cmd_launch_map)

    pm = sub.add_parser("phase-map", help="the (theta, holdup) phase diagram (issue 41): each complete run of "
                                          "the 2013 channel with its 2015 regime and flow rate, the flow-rate "
                                          "law; writes phase_map.md, .png, .nc (--open: one state per regime)")
    pm.add_argument("rest", nargs=argparse.REMAINDER)
    pm.set_defaults(func=cmd_phase_map)

    ln = sub.add_parser("lean", help=f"rewrite committed {RunDir.FIELDS} in the results policy's lean form "
                                     "(results/README.md): the steady windows' fields, every window's scalars")
    ln.add_argument("rest", nargs=argparse.REMAINDER)
    ln.set_defaults(func=cmd_lean)

    s = sub.add_parser("sweep", help="one run per state point, e.g. --set channel.theta_deg=13:23:1")
    _add_scene_args(s, optional=True)
    s.set_defaults(scene=None)
    s.add_argument("--out", help="sweep directory (one subdirectory per state point)")
    s.add_argument("--chain", action="store_true",
                   help="start each angle from the final state of the previous, lower one")
    s.add_argument("--chain-from", metavar="POINT_DIR",
                   help="with --chain: the first point starts from the newest state of this run "
                        "directory (e.g. the top angle of another sweep's chain) instead of the drop")
    s.add_argument("--start-from", metavar="SRC",
                   help="start each point from the newest state of the point of the same name "
                        "in sweep directory SRC (e.g. the same angles at a cheaper fidelity "
                        "level), instead of the dropped assembly; the run's clock starts at 0")
    s.add_argument("--only", action="append", default=[], metavar="POINT",
                   help="run only this point of the sweep, e.g. --only theta_deg=21 (repeatable)")
    s.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="run N state points at once on this machine, one MPI rank each (default: "
                        "one per core, up to the number of points; 1 with --chain or under mpirun. "
                        "Measured: two 1-rank points at once finish 1.4-1.9x sooner than one "
                        "after the other on 2 ranks, bench/sweep_parallel.py)")
    s.add_argument("--quiet", action="store_true")
    s.add_argument("--collect", metavar="DIR",
                   help="say which points of sweep DIR are finished and write DIR/report.md")
    s.add_argument("--export", metavar="OUT",
                   help="with --collect: write every point's results in a committable form to OUT "
                        "(netCDF as float32+zlib, run_info, compact state of the newest "
                        f"checkpoint, OUT/{SweepDir.STATUS}) and the report there instead of in DIR")
    sl = s.add_argument_group(f"Slurm (--slurm writes DIR/{SweepDir.SLURM_SCRIPT}, a job array; "
                              "submits nothing)")
    sl.add_argument("--slurm", action="store_true",
                    help="write a job-array script, one task per state point, and print the sbatch command")
    sl.add_argument("--ranks", type=int, default=1, help="MPI ranks per task (default 1)")
    sl.add_argument("--time", help="time limit per task, HH:MM:SS (default: the partition's)")
    sl.add_argument("--partition", help="Slurm partition")
    sl.add_argument("--account", help="Slurm account")
    sl.add_argument("--signal-lead", type=int, default=300, metavar="SECONDS",
                    help="checkpoint and requeue this long before the time limit (default 300; "
                         "Slurm's timer has a 60 s resolution)")
    sl.add_argument("--sbatch", action="append", default=[], metavar="OPTION",
                    help="extra #SBATCH line, e.g. --sbatch=--qos=short (repeatable)")
    s.set_defaults(func=cmd_sweep)
    fl = sub.add_parser("fidelity", help="run the fidelity ladder of a scene (cost vs accuracy)")
    _add_scene_args(fl)
    fl.add_argument("--out", required=True, help="ladder directory (one subdirectory per level)")
    fl.add_argument("--levels", nargs="*", help="level TOML files (default: inputs/fidelity/*.toml)")
    fl.add_argument("--start-from", help="restart file of a developed flow of the same channel")
    fl.add_argument("--settle", type=float, default=20.0,
                    help="re-equilibration time of each level [sqrt(D/g)] (default 20)")
    fl.add_argument("--measure", type=float, default=100.0,
                    help="measured time after settling [sqrt(D/g)] (default 100)")
    fl.add_argument("--windows", type=int, default=5, help="averaging windows in --measure")
    fl.add_argument("--until-steady", type=float, metavar="MAX",
                    help="run each level until its kinetic energy is steady (at most MAX "
                         "sqrt(D/g); --settle is then unused), recording its time to steady, "
                         "then --measure in --windows windows")
    fl.add_argument("--quiet", action="store_true")
    fl.set_defaults(func=cmd_fidelity)
    return p


#: subcommands that hand their arguments on to analysis' own parsers (so that `chute
#: compare --help` lists compare's options, not just "rest")
DELEGATED = {"figures": cmd_figures, "report": cmd_report, "compare": cmd_compare,
             "campaign": cmd_campaign, "history": cmd_history, "library": cmd_library,
             "launch-map": cmd_launch_map, "phase-map": cmd_phase_map, "lean": cmd_lean}


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["campaign"] and argv[1:2] in (["run"], ["status"]):
        # a plan (study/workflow/plan.py); `chute campaign DIR ...` stays the table
        args = argparse.Namespace(command="campaign", rest=argv[1:], func=cmd_plan)
    elif argv and argv[0] in DELEGATED:
        args = argparse.Namespace(command=argv[0], rest=argv[1:], func=DELEGATED[argv[0]])
    else:
        args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        # `chute` alone: the demo
        args = parser.parse_args(["run"] + (argv or []))
    try:
        return int(args.func(args) or 0)
    except (RunDirectoryBusy, StartError, DamagedFile) as exc:
        print(f"chute {args.command}: {exc}", file=sys.stderr)
        return 2
    except WriteFailed as exc:
        print(f"chute {args.command}: {exc}", file=sys.stderr)
        return WRITE_FAILED
    except DataFileMissing as exc:  # a broken or partial install
        print(f"chute: {exc}", file=sys.stderr)
        return 2
    except SceneError as exc:
        print(f"chute: bad scene: {exc}", file=sys.stderr)
        return 2
    except LammpsError as exc:
        print(f"chute: {exc}", file=sys.stderr)
        return 3
    except RunError as exc:
        print(f"chute: run stopped: {exc}", file=sys.stderr)
        return 4
    except RunInterrupted as exc:
        print(f"chute: {exc}", file=sys.stderr)
        return signals.EXIT_CODE
    except KeyboardInterrupt:  # a second Ctrl-C (study.engine.signals), or one before the run
        print("chute: aborted; --resume continues from the last periodic checkpoint",
              file=sys.stderr)
        return 130
    except BrokenPipeError:  # `chute history RUN | head`: the reader has what it wanted
        _silence_stdout()
        return 141  # 128 + SIGPIPE, what the shell reports for a tool killed by the pipe
    except OSError as exc:
        if not is_write_failure(exc):
            raise
        # a write refused outside a run's checkpoint (an export, a report, a state)
        print(f"chute {args.command}: cannot write {exc.filename or 'a file'} ({exc.strerror}); "
              f"the files written before are intact: free space and run the command again",
              file=sys.stderr)
        return WRITE_FAILED
    except Exception as exc:  # analysis' twin of DamagedFile (analysis imports no study)
        if not _analysis_damaged(exc):
            raise
        print(f"chute {args.command}: {exc}", file=sys.stderr)
        return 2


def _analysis_damaged(exc: BaseException) -> bool:
    """`exc` is analysis._common.DamagedFile (only if analysis was loaded: it raises it)."""
    common = sys.modules.get("analysis._common")
    return common is not None and isinstance(exc, getattr(common, "DamagedFile", ()))


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's flush at exit does not raise
    BrokenPipeError a second time (the recipe of Python's signal documentation)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # stdout without a file descriptor
        pass


if __name__ == "__main__":
    sys.exit(main())
