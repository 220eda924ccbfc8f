"""Faults survived: kill -9 anywhere, damaged checkpoints and files, a full disk.

The fault table of docs/faults.md points here. One tiny run (the demo channel at W = 8,
~600 grains, 2 sqrt(D/g), checkpoints every 0.4, windows of 0.75) is the uninterrupted
reference of every test.

The random kills are seeded: FAULTS_SEED=N (default 2013) replays a failure, and
FAULTS_TRIALS sets their number (default 30). "Equal" is checked three ways: the rows
and windows are the reference's, one for one (no duplicate, no missing row); everything
up to the checkpoint the resume started from is the reference's bit for bit; and the
whole result is bit for bit that of any other trial that resumed from the same
checkpoint (a resume from a restart file is not the uninterrupted run to the bit: LAMMPS
rebuilds its neighbour lists, so the rows after it agree with the reference only to
rounding, amplified by the flow; they are compared with a tolerance).
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from study.engine import checkpoints
from study import files
from study.cli import main as chute_main
from study.cli import WRITE_FAILED

from conftest import ROOT, VENV_BIN

pytestmark = pytest.mark.lammps

DEMO = ROOT / "study" / "scenes" / "demo.toml"
SETS = ["channel.W=8", "run.duration=2.0", "run.checkpoint_every=0.4", "sampling.window=0.75",
        "sampling.every=50"]
SEED = int(os.environ.get("FAULTS_SEED", "2013"))
TRIALS = int(os.environ.get("FAULTS_TRIALS", "30"))
#: a committed complete point in the lean form (windows, which `chute restore` appends to;
#: an averaged point is refused before any damaged file is read): keep it lean
#: (results/README.md; brodu2013/theta_deg=21, used before session 34, is averaged now)
COMMITTED = ROOT / "results" / "brodu2013-spc10cal" / "theta_deg=16"


def chute_exe() -> list[str]:
    exe = VENV_BIN / "chute"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "study.cli"]


def run_cmd(out, *extra, sets=SETS):
    cmd = chute_exe() + ["run", str(DEMO), "--out", str(out), "--quiet"]
    for s in sets:
        cmd += ["--set", s]
    return cmd + list(extra)


def chute(*args, env=None, timeout=300):
    return subprocess.run(chute_exe() + [str(a) for a in args], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, **(env or {})})


def run(out, *extra, env=None):
    return subprocess.run(run_cmd(out, *extra), capture_output=True, text=True, timeout=300,
                          env={**os.environ, **(env or {})})


def outputs(d: Path) -> tuple[xr.Dataset, xr.Dataset]:
    return xr.load_dataset(d / "timeseries.nc"), xr.load_dataset(d / "fields.nc")


def cli(argv: list[str]) -> int:
    """`chute ARGV` in this process (analysis' parsers exit through SystemExit)."""
    try:
        return chute_main(argv)
    except SystemExit as exc:
        return exc.code


def complaint(stderr: str) -> str:
    """The one line a failing command prints (no traceback)."""
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert "Traceback" not in stderr, stderr
    assert len(lines) == 1, stderr
    return lines[0]


def tree(d: Path) -> dict:
    """Every file under `d` with its size and mtime: what 'nothing written' compares."""
    return {str(p.relative_to(d)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in sorted(Path(d).rglob("*")) if p.is_file()}


def leftovers(d: Path) -> list[str]:
    return [str(p) for p in Path(d).rglob(".*tmp*")]


def assert_same_rows(ref: Path, got: Path) -> None:
    """The reference's rows and windows, one for one: no duplicate, no missing row."""
    (ta, fa), (tb, fb) = outputs(ref), outputs(got)
    np.testing.assert_array_equal(ta.step.values, tb.step.values)
    assert np.all(np.diff(tb.step.values) > 0)
    for c in ("window", "window_start", "window_end", "n_samples"):
        np.testing.assert_array_equal(fa[c].values, fb[c].values, err_msg=c)


def assert_bitwise(a: Path, b: Path, through_step: int | None = None) -> None:
    """Every variable equal to the bit (up to `through_step`: the rows of steps <= it and
    the windows that ended by then)."""
    (ta, fa), (tb, fb) = outputs(a), outputs(b)
    if through_step is not None:
        dt = float(ta.t.values[1] - ta.t.values[0]) / float(ta.step.values[1] - ta.step.values[0])
        ta, tb = (ds.isel(t=ds.step.values <= through_step) for ds in (ta, tb))
        fa, fb = (ds.isel(window=ds.window_end.values <= through_step * dt * (1 + 1e-12))
                  for ds in (fa, fb))
    for x, y in ((ta, tb), (fa, fb)):
        assert set(x.data_vars) == set(y.data_vars)
        for v in list(x.data_vars) + list(x.coords):
            np.testing.assert_array_equal(x[v].values, y[v].values, err_msg=v)


def assert_close(ref: Path, got: Path, rtol: float = 0.1) -> None:
    """After a resume from a restart: the reference up to the flow's amplified rounding."""
    (ta, fa), (tb, fb) = outputs(ref), outputs(got)
    np.testing.assert_allclose(ta.kinetic_energy.values, tb.kinetic_energy.values, rtol=rtol)
    np.testing.assert_allclose(fa.kinetic_energy.values, fb.kinetic_energy.values, rtol=rtol)


def newest(d: Path) -> dict | None:
    return checkpoints.latest_checkpoint(d)


def _first_record(d: Path, p: subprocess.Popen) -> bool:
    """Wait until the run `p` in `d` has written its first checkpoint record (False: it
    ended first)."""
    while p.poll() is None:
        if any((d / "checkpoints").glob("ck.*.json")):
            return True
        time.sleep(0.005)
    return False


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run, and how long it took (wall clock, with the start-up), and
    how long from its first checkpoint record to its end."""
    d = tmp_path_factory.mktemp("faults") / "ref"
    t0 = time.monotonic()
    p = subprocess.Popen(run_cmd(d), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    assert _first_record(d, p)
    t1 = time.monotonic()
    _, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    t2 = time.monotonic()
    return d, t2 - t0, t2 - t1


def copy_run(ref: Path, dst: Path) -> Path:
    shutil.copytree(ref, dst)
    (dst / "complete.json").unlink()
    return dst


def drop_newest(d: Path) -> dict:
    """Remove the newest checkpoint (as if the run had been killed just before it)."""
    recs = checkpoints.records(d)
    ck = d / checkpoints.CHECKPOINT_DIR
    for name in (recs[0]["restart"], recs[0]["sampler"], recs[0]["_record"]):
        (ck / name).unlink()
    checkpoints.rewrite_latest(d, recs[1])
    return recs[1]


EXPORT = ("import sys; from pathlib import Path; from study.workflow.export import export_sweep; "
          "export_sweep(Path(sys.argv[1]), Path(sys.argv[2]), ['point'])")


def _sweep_of(ref: Path, tmp_path: Path) -> Path:
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    shutil.copytree(ref, sweep / "point")
    (sweep / "points.txt").write_text("point\n")
    return sweep


# -- a damaged checkpoint ----------------------------------------------------------------

@pytest.mark.parametrize("what", ["restart", "sampler"])
def test_a_truncated_newest_checkpoint_is_set_aside_and_the_run_resumes_from_the_one_before(
        reference, tmp_path, what):
    ref, *_ = reference
    control = copy_run(ref, tmp_path / "control")
    previous = drop_newest(control)
    assert run(control, "--resume").returncode == 0

    d = copy_run(ref, tmp_path / "damaged")
    rec = newest(d)
    victim = Path(rec[what])
    os.truncate(victim, victim.stat().st_size // (2 if what == "restart" else 3))
    r = run(d, "--resume")
    assert r.returncode == 0, r.stderr
    said = [ln for ln in r.stdout.splitlines() if "is damaged" in ln]
    assert len(said) == 1 and "truncated" in said[0] and f"t = {previous['time']:g}" in said[0], r.stdout
    assert (victim.parent / (victim.name + ".damaged")).is_file()  # set aside, not deleted
    assert_same_rows(ref, d)
    assert_bitwise(control, d)  # exactly a resume from the one before


def test_a_restart_that_lammps_refuses_is_set_aside_too(reference, tmp_path):
    # a record without sizes and checksums (as older versions wrote them): the header
    # looks right, LAMMPS finds the file incomplete; the one before is used
    ref, *_ = reference
    d = copy_run(ref, tmp_path / "d")
    rec = checkpoints.records(d)[0]
    path = d / "checkpoints" / rec["_record"]
    plain = {k: v for k, v in json.loads(path.read_text()).items() if k != "files"}
    path.write_text(json.dumps(plain))
    restart = Path(newest(d)["restart"])
    os.truncate(restart, restart.stat().st_size // 2)
    r = run(d, "--resume")
    assert r.returncode == 0, r.stderr
    assert "LAMMPS cannot read it" in r.stdout and "restart" in r.stdout
    assert (restart.parent / (restart.name + ".damaged")).is_file()
    assert_same_rows(ref, d)


def test_no_intact_checkpoint_stops_the_resume_and_it_never_starts_afresh(reference, tmp_path):
    ref, *_ = reference
    d = copy_run(ref, tmp_path / "d")
    for p in (d / "checkpoints").glob("restart.*"):
        os.truncate(p, 100)
    before = outputs(d)[0].sizes["t"]
    for _ in range(2):  # the second --resume finds only set-aside files
        r = run(d, "--resume")
        assert r.returncode == 2
        line = complaint(r.stderr)
        assert "no intact checkpoint" in line and "another --out" in line, line
    assert outputs(d)[0].sizes["t"] == before  # the outputs were not started afresh


def test_a_lost_or_damaged_timeseries_is_rewritten_from_the_checkpoint(reference, tmp_path):
    ref, *_ = reference
    d = copy_run(ref, tmp_path / "d")
    os.truncate(d / "timeseries.nc", 3000)
    r = run(d, "--resume")
    assert r.returncode == 0, r.stderr
    assert "rewritten from the checkpoint's rows" in r.stdout
    assert (d / "timeseries.nc.damaged").is_file()
    assert_bitwise(ref, d)  # resumed at its end: nothing recomputed


def test_a_damaged_fields_file_stops_the_resume_in_one_line_and_writes_nothing(reference, tmp_path):
    ref, *_ = reference
    d = copy_run(ref, tmp_path / "d")
    os.truncate(d / "fields.nc", 5000)
    before = tree(d)
    r = run(d, "--resume")
    assert r.returncode == 2
    line = complaint(r.stderr)
    assert "fields.nc" in line and "not a readable netCDF file" in line, line
    assert tree(d) == before


def test_a_checkpoint_whose_rows_are_missing_from_the_outputs_gives_way_to_an_older_one(
        reference, tmp_path):
    # fields.nc put back from before the last two checkpoints (only its first window):
    # they expect windows the file lacks, the one before them does not
    ref, *_ = reference
    control = copy_run(ref, tmp_path / "control")
    drop_newest(control)
    kept = drop_newest(control)
    assert run(control, "--resume").returncode == 0
    d = copy_run(ref, tmp_path / "d")
    fields = xr.load_dataset(d / "fields.nc")
    fields.isel(window=[0]).to_netcdf(d / "fields.nc")
    r = run(d, "--resume")
    assert r.returncode == 0, r.stderr
    said = [ln for ln in r.stdout.splitlines() if "cannot be used" in ln]
    assert len(said) == 2 and all("fields.nc ends at window 0" in ln for ln in said), r.stdout
    assert f"using the one at t = {kept['time']:g}" in said[-1]
    assert_bitwise(control, d)


# -- a full disk -------------------------------------------------------------------------

#: CHUTE_FAIL_WRITE values failing a write of the second checkpoint (t = 0.8): the
#: restart, the time series (first output), the fields (second), the samplers' state,
#: its ck.STEP.json; latest.json (then ck.STEP.json names a complete checkpoint)
FULL_DISK = ["restart:2", "netcdf:3", "netcdf:4", "sampler:2", "record:3", "record:4"]


def test_a_full_disk_stops_the_run_in_one_line_keeping_the_previous_checkpoint(reference, tmp_path):
    ref, *_ = reference
    results = {}
    for fault in FULL_DISK:
        d = tmp_path / fault.replace(":", "-")
        r = run(d, env={files.FAULT_ENV: fault})
        assert r.returncode == WRITE_FAILED, (fault, r.stderr)
        line = complaint(r.stderr)
        assert "No space left on device" in line and "intact" in line and "--resume" in line, line
        assert not leftovers(d), (fault, leftovers(d))
        rec = checkpoints.select(d, read_only=True, say=print)
        assert checkpoints.check_outputs(d, rec) is None  # the outputs hold what it expects
        kept = rec["step"]
        assert kept == (1300 if fault == "record:4" else 650), (fault, kept)
        r = run(d, "--resume")
        assert r.returncode == 0, (fault, r.stderr)
        assert "damaged" not in r.stdout
        assert_same_rows(ref, d)
        assert_bitwise(ref, d, through_step=kept)
        results.setdefault(kept, []).append(d)
    for same in results.values():  # one checkpoint resumed from, one result
        for d in same[1:]:
            assert_bitwise(same[0], d)
    assert_close(ref, results[650][0])


def test_a_full_disk_during_an_export_keeps_the_previous_export(reference, tmp_path, monkeypatch,
                                                                capsys):
    from study.workflow.export import export_sweep

    ref, *_ = reference
    sweep = _sweep_of(ref, tmp_path)
    out = tmp_path / "export"
    export_sweep(sweep, out, ["point"])
    before = {p: p.read_bytes() for p in (out / "point").iterdir()}
    monkeypatch.setenv(files.FAULT_ENV, "export:3")
    monkeypatch.setattr(files, "_writes", {})
    assert cli(["sweep", "--collect", str(sweep), "--export", str(out)]) == WRITE_FAILED
    line = complaint(capsys.readouterr().err)
    assert "No space left on device" in line and "intact" in line, line
    assert not leftovers(out)
    for p, data in before.items():  # each file is the previous export's, whole
        assert p.read_bytes() == data, p
    monkeypatch.delenv(files.FAULT_ENV)
    export_sweep(sweep, out, ["point"])
    assert not leftovers(out)


# -- damaged or foreign files given to the CLI ----------------------------------------------

def _cut(path: Path, frac: float = 1 / 3) -> None:
    os.truncate(path, int(path.stat().st_size * frac))


def _export_copy(tmp_path: Path, damage: str | None) -> Path:
    root = tmp_path / "export"
    shutil.copytree(COMMITTED, root / COMMITTED.name)
    (root / "points.txt").write_text(COMMITTED.name + "\n")
    if damage:
        victim = root / COMMITTED.name / damage
        if damage == "sampler_state.npz" and not victim.exists():
            # a complete point commits none (results/README.md): one exported while the point
            # ran, as an export that still has one (restore reads it whenever it is there)
            import numpy as np
            np.savez_compressed(victim, **{"0:ts_t": np.arange(1000.0), "1:fs_acc_n": np.int64(0)})
        _cut(victim)
    return root


CLI_CASES = [
    # (command with {point} / {root} / {out} / {ref}, the file to damage, a word of the line)
    ("figures {point} --out {out}", "fields.nc", "not a readable netCDF file"),
    ("figures {point} --out {out}", "timeseries.nc", "not a readable netCDF file"),
    ("report {root}", "fields.nc", "not a readable netCDF file"),
    ("compare {ref} {point}", "timeseries.nc", "not a readable netCDF file"),
    ("campaign {root}", "fields.nc", "not a readable netCDF file"),
    ("history {point}", "timeseries.nc", "not a readable netCDF file"),
    ("sweep --collect {root}", "timeseries.nc", "not a readable netCDF file"),
    ("sweep --collect {root} --export {out}", "fields.nc", "not a readable netCDF file"),
    ("restore {point} --out {out}", "state.npz", "compact state"),
    ("restore {point} --out {out}", "state.json", "not valid JSON"),
    ("restore {point} --out {out}", "sampler_state.npz", "not a readable samplers' state"),
    ("restore {point} --out {out}", "fields.nc", "not a readable netCDF file"),
    ("state {point}/state.npz --length 40 --out {out}/s.npz", "state.npz", "compact state"),
]


@pytest.mark.parametrize("cmd,damage,word", CLI_CASES, ids=[f"{c.split()[0]}-{d}" for c, d, _ in CLI_CASES])
def test_a_damaged_file_gets_one_line_exit_2_and_nothing_written(tmp_path, capsys, cmd, damage, word):
    root = _export_copy(tmp_path, damage)
    point = root / COMMITTED.name
    out = tmp_path / "out"
    before = tree(tmp_path)
    argv = cmd.format(point=point, root=root, out=out, ref=COMMITTED).split()
    assert cli(argv) == 2
    err = capsys.readouterr().err
    line = complaint(err)
    assert damage in line and word in line, line
    assert tree(tmp_path) == before, "something was written"


def test_a_foreign_file_in_place_of_a_state_or_a_scene(tmp_path, capsys):
    foreign = tmp_path / "state.npz"
    shutil.copy(COMMITTED / "fields.nc", foreign)
    assert cli(["state", str(foreign), "--length", "40"]) == 2
    assert "no zip header" in complaint(capsys.readouterr().err)
    scene = tmp_path / "scene.toml"
    shutil.copy(COMMITTED / "state.npz", scene)
    r = chute("run", scene, "--out", tmp_path / "r")
    assert r.returncode == 2 and "scene.toml" in complaint(r.stderr)
    assert not (tmp_path / "r").exists()


def test_a_truncated_restart_to_start_from_is_refused_before_anything_is_written(reference, tmp_path):
    ref, *_ = reference
    restart = tmp_path / "restart.3183"
    restart.write_bytes(Path(newest(ref)["restart"]).read_bytes())
    os.truncate(restart, restart.stat().st_size // 2)
    out = tmp_path / "r"
    r = run(out, "--start-from", restart)
    assert r.returncode == 2
    line = complaint(r.stderr)
    assert line.startswith(f"chute run: --start-from {restart}") and "LAMMPS cannot read it" in line, line
    assert not out.exists()


def test_a_damaged_newest_checkpoint_is_passed_over_by_state_and_export(reference, tmp_path, capsys):
    ref, *_ = reference
    d = copy_run(ref, tmp_path / "d")
    before = tree(d)
    rec = newest(d)
    os.truncate(rec["restart"], 1000)
    assert cli(["state", str(d), "--out", str(tmp_path / "s.npz")]) == 0
    said = capsys.readouterr().out
    assert "is damaged" in said and "using the one at" in said
    assert set(tree(d)) == set(before)  # read only: nothing set aside by `chute state`


# -- kill -9 anywhere ------------------------------------------------------------------

def _mid_write(d: Path) -> bool:
    """Whether a kill left a checkpoint half written: a temporary file, or a restart that
    no record names yet."""
    named = {r["restart"] for r in checkpoints.records(d)}
    return bool(leftovers(d)) or any(p.name not in named for p in (d / "checkpoints").glob("restart.*"))


def _kill_and_resume(d: Path, kill: tuple[str, float]):
    """Start the run in `d`, SIGKILL it `delay` s after its start ("start") or after its
    first checkpoint record ("record"), resume it to its end. Returns the step the
    resume started from (None: no checkpoint yet), whether the kill fell inside a
    checkpoint's writes, and the resume's result."""
    after, delay = kill
    p = subprocess.Popen(run_cmd(d), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    if after == "record":
        _first_record(d, p)
    time.sleep(delay)
    p.send_signal(signal.SIGKILL)
    p.wait()
    ck = newest(d)
    return (None if ck is None else ck["step"]), _mid_write(d), run(d, "--resume")


def test_kill_9_at_random_moments_then_resume_gives_the_uninterrupted_run(reference, tmp_path):
    # two trials at a time (each one process); the delays come from the seed
    from concurrent.futures import ThreadPoolExecutor

    ref, t_ref, t_run = reference
    final = newest(ref)["step"]
    rng = random.Random(SEED)
    # one kill in five during the start-up (before any checkpoint, as a rule), the others
    # over the run from its first checkpoint on (two runs at once run slower than the
    # reference: the kills fall on its first three quarters or so)
    kills = [("start", rng.uniform(0.0, t_ref - t_run)) if rng.random() < 0.2 else
             ("record", rng.uniform(0.0, 1.1 * t_run)) for _ in range(TRIALS)]
    dirs = [tmp_path / f"trial{i}" for i in range(TRIALS)]
    with ThreadPoolExecutor(max_workers=2) as pool:
        done = list(pool.map(_kill_and_resume, dirs, kills))
    by_start: dict[int | None, Path] = {None: ref, final: ref}
    identical = 0
    for trial, (d, (after, delay), (start, _, r)) in enumerate(zip(dirs, kills, done)):
        where = (f"trial {trial} (FAULTS_SEED={SEED}, killed {delay:.3f} s after its {after}, "
                 f"resumed from step {start})")
        assert r.returncode == 0, f"{where}: {r.stderr}"
        assert not any(w in r.stdout for w in ("damaged", "cannot be used", "rewritten")), \
            f"{where}: a kill damaged something: {r.stdout}"
        assert not leftovers(d), f"{where}: {leftovers(d)}"
        assert_same_rows(ref, d)
        if start is not None:
            assert_bitwise(ref, d, through_step=start)
        if start in by_start:
            assert_bitwise(by_start[start], d)
        else:  # the first resume from this checkpoint: the others must be it to the bit
            by_start[start] = d
            assert_close(ref, d)
        identical += 1
    starts = [start for start, _, _ in done]
    print(f"{TRIALS} kills (FAULTS_SEED={SEED}), {sum(m for _, m, _ in done)} inside a "
          f"checkpoint's writes, resumed from steps {starts}: {identical} with the reference's "
          f"rows, each bit for bit any other resume from its checkpoint")
    assert len(set(starts)) >= 4  # the kills spread over the run


def test_kill_9_of_a_parallel_sweep_then_the_same_command_completes_it(reference, tmp_path):
    cmd = chute_exe() + ["sweep", str(DEMO), "--jobs", "2", "--quiet",
                         "--set", "channel.theta_deg=20,21"]
    for s in SETS:
        cmd += ["--set", s]
    t0 = time.monotonic()
    r = subprocess.run(cmd + ["--out", str(tmp_path / "ref")], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    t_sweep = time.monotonic() - t0
    rng = random.Random(SEED + 1)
    delay = rng.uniform(0.4, 0.8) * t_sweep
    p = subprocess.Popen(cmd + ["--out", str(tmp_path / "killed")], stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True)
    time.sleep(delay)
    os.killpg(p.pid, signal.SIGKILL)  # the sweep and both of its runs at once
    p.wait()
    time.sleep(0.2)
    starts = {n: (newest(tmp_path / "killed" / n) or {}).get("step")
              for n in ("theta_deg=20", "theta_deg=21")}
    r = subprocess.run(cmd + ["--out", str(tmp_path / "killed")], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, f"kill {delay:.2f} s after the start: {r.stdout}{r.stderr}"
    for name, start in starts.items():
        a, b = tmp_path / "ref" / name, tmp_path / "killed" / name
        assert (b / "complete.json").is_file()
        assert_same_rows(a, b)
        if start is not None:
            assert_bitwise(a, b, through_step=start)
        assert_close(a, b)
        assert not leftovers(b)


def test_kill_9_during_an_export_then_the_export_again_is_the_clean_one(reference, tmp_path):
    # the export of `chute sweep --collect --export` (study.workflow.export.export_sweep, without
    # the report it then writes), killed at random moments, then run again
    from study.workflow.export import export_sweep

    ref, *_ = reference
    # a running point (a complete one commits no samplers' state: the kill between the
    # state and the samplers' state is the moment to cover)
    sweep = _sweep_of(copy_run(ref, tmp_path / "running"), tmp_path)
    t0 = time.monotonic()
    assert subprocess.run([sys.executable, "-c", EXPORT, sweep, tmp_path / "clean"],
                          timeout=300).returncode == 0
    t_export = time.monotonic() - t0
    rng = random.Random(SEED + 2)
    for trial in range(4):
        out = tmp_path / f"export{trial}"
        delay = rng.uniform(0.3, 1.0) * t_export
        p = subprocess.Popen([sys.executable, "-c", EXPORT, str(sweep), str(out)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(delay)
        p.send_signal(signal.SIGKILL)
        p.wait()
        export_sweep(sweep, out, ["point"])
        where = f"export trial {trial} (FAULTS_SEED={SEED}, killed at {delay:.2f} s)"
        assert not leftovers(out), where
        a, b = tmp_path / "clean" / "point", out / "point"
        assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir()), where
        assert_bitwise(a, b)
        for name in ("state.npz", "sampler_state.npz"):
            x, y = files.load_npz(a / name), files.load_npz(b / name)
            assert x.keys() == y.keys()
            for k in x:
                np.testing.assert_array_equal(x[k], y[k], err_msg=f"{where}: {name}:{k}")
        for name in ("state.json", "scene.toml", "run_info.json"):
            assert (a / name).read_text() == (b / name).read_text(), f"{where}: {name}"


def test_an_export_killed_between_the_state_and_the_samplers_state_is_completed(reference, tmp_path):
    # the moment the random kills above hit only sometimes (CI, session 27: killed at 2.09 s,
    # state.json written, sampler_state.npz not yet): the next export must write the
    # samplers' state of the checkpoint state.json names, not take the point as exported
    import shutil

    from study.workflow.export import export_sweep

    ref, *_ = reference
    sweep = _sweep_of(copy_run(ref, tmp_path / "running"), tmp_path)  # a running point
    assert subprocess.run([sys.executable, "-c", EXPORT, sweep, tmp_path / "clean"],
                          timeout=300).returncode == 0
    out = tmp_path / "killed"
    shutil.copytree(tmp_path / "clean", out)
    (out / "point" / "sampler_state.npz").unlink()
    export_sweep(sweep, out, ["point"])
    a, b = tmp_path / "clean" / "point", out / "point"
    assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir())
    x, y = files.load_npz(a / "sampler_state.npz"), files.load_npz(b / "sampler_state.npz")
    assert x.keys() == y.keys()
    for k in x:
        np.testing.assert_array_equal(x[k], y[k], err_msg=k)


def test_stale_temporaries_of_a_killed_writer_go_even_while_it_is_a_zombie(tmp_path):
    """A run killed by `killpg` can stay a zombie (its parent died with it and nobody has
    reaped it yet) and still answer kill(pid, 0): its temporary files are stale all the
    same. Under the run lock (exclusive) every temporary file but this process's is stale;
    without it, a live writer's file stays."""
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:  # until it has exited (unreaped: a zombie)
        try:
            if Path(f"/proc/{child.pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z":
                break
        except OSError:
            break
        time.sleep(0.01)
    zombie = tmp_path / f".timeseries.nc.tmp-{child.pid}"
    zombie.write_text("x")
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        time.sleep(0.2)
        writing = tmp_path / f".fields.nc.tmp-{live.pid}"
        writing.write_text("y")
        mine = tmp_path / f".run_info.json.tmp-{os.getpid()}"
        mine.write_text("z")
        assert files.remove_stale(tmp_path) == [zombie]
        assert files.remove_stale(tmp_path, exclusive=True) == [writing]
        assert mine.exists()
    finally:
        live.kill()
        live.wait()
        child.wait()
