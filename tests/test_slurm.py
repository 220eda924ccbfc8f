"""`chute sweep --slurm` on a real Slurm: a two-point job array, one task requeued mid-run,
collected, and compared with a local `chute sweep` of the same points.

The fixture starts Debian's slurm-wlm on this machine with tests/scripts/slurm_up.sh
(installing it with apt when missing; root only) and stops its daemons afterwards; where
that cannot be done the test is skipped with the script's reason. About a
minute here (2 cores), a third of it the report that --collect writes.

What "equal" means here: a point that ran uninterrupted is bitwise identical to the
local sweep's (same single-rank LAMMPS, same commands). The requeued point is bitwise
identical up to the checkpoint written when it was requeued; after that, its resumed
trajectory differs from the uninterrupted one by rounding (LAMMPS rebuilds its neighbour
lists on resume and sums forces in another order), which the chaotic grain dynamics
amplifies, as in tests/test_resume.py: its later windows agree statistically only.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

from conftest import ROOT, VENV_BIN

pytestmark = [pytest.mark.slurm, pytest.mark.lammps]

DEMO = ROOT / "study" / "scenes" / "demo.toml"
UP = ROOT / "tests" / "scripts" / "slurm_up.sh"
DOWN = ROOT / "tests" / "scripts" / "slurm_down.sh"
# ~230 grains, 8 sqrt(D/g) (~13,000 steps, ~5 s a point with both running), four windows,
# a checkpoint every 1: the requeue lands mid-run and loses at most one interval
SETS = ["channel.W=6", "channel.mass_holdup=2", "run.duration=8", "run.checkpoint_every=1",
        "sampling.window=2", "sampling.every=50"]
POINTS = "channel.theta_deg=20,22"
REQUEUED, UNTOUCHED = "theta_deg=20", "theta_deg=22"  # array tasks 0 and 1
REQUEUE_AFTER = 3.0  # requeue task 0 once its checkpoint passes this time [sqrt(D/g)]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def slurm(tmp_path_factory):
    """Environment (SLURM_CONF set) of a one-node Slurm running for this module."""
    if sys.platform != "linux" or not hasattr(os, "geteuid") or os.geteuid() != 0:
        pytest.skip("the Slurm test starts slurmctld and slurmd, which needs root on Linux")
    state = tmp_path_factory.mktemp("slurm")
    env = dict(os.environ, CHUTE_SLURMCTLD_PORT=str(_free_port()),
               CHUTE_SLURMD_PORT=str(_free_port()))
    try:
        r = subprocess.run(["bash", str(UP), str(state)], env=env, capture_output=True, text=True,
                           timeout=900)
        if r.returncode == 77:
            pytest.skip(f"Slurm cannot run here: {r.stderr.strip().splitlines()[-1]}")
        assert r.returncode == 0, r.stderr
        env["SLURM_CONF"] = str(state / "slurm.conf")
        yield env
    finally:
        subprocess.run(["bash", str(DOWN), str(state)], timeout=120)
        for pidfile in ("slurmd.pid", "slurmctld.pid", "munge/munged.pid"):
            p = state / pidfile
            if p.is_file():
                pid = int(p.read_text().split()[0])
                assert not os.path.exists(f"/proc/{pid}"), f"{pidfile}: daemon {pid} still running"


def _chute(*args, env=None, timeout=600):
    return subprocess.run([str(VENV_BIN / "chute"), *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT, env=env)


def _sweep_args(out):
    args = ["sweep", DEMO, "--set", POINTS]
    for s in SETS:
        args += ["--set", s]
    return args + ["--out", out]


def _checkpoint_time(d) -> float:
    try:
        return json.loads((d / "checkpoints" / "latest.json").read_text())["time"]
    except (OSError, ValueError, KeyError):
        return -1.0


def _queue(env, job) -> str:
    r = subprocess.run(["squeue", "-h", "-j", job, "-o", "%i %T %r"], capture_output=True,
                       text=True, env=env)
    return r.stdout.strip()


def _wait(predicate, timeout, what):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if predicate():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def test_job_array_requeued_mid_run_matches_local_sweep(slurm, tmp_path):
    env = slurm
    local, remote = tmp_path / "local", tmp_path / "slurm"

    # the reference: the same two points run here, one after the other, in one process
    r = _chute(*_sweep_args(local), "--quiet")
    assert r.returncode == 0, r.stderr

    r = _chute(*_sweep_args(remote), "--slurm", "--ranks", "1", "--time", "00:10:00", env=env)
    assert r.returncode == 0, r.stderr
    submit = next(ln.strip() for ln in r.stdout.splitlines() if ln.strip().startswith("sbatch "))
    cmd = shlex.split(submit)
    s = subprocess.run(cmd[:1] + ["--parsable"] + cmd[1:], capture_output=True, text=True,
                       env=env, timeout=60)
    assert s.returncode == 0, s.stderr
    job = s.stdout.strip().split(";")[0]
    print(f"\nsubmitted: {submit} -> job array {job}")

    point = remote / REQUEUED
    _wait(lambda: _checkpoint_time(point) >= REQUEUE_AFTER, 300, f"a checkpoint of {REQUEUED}")
    assert not (point / "complete.json").exists(), "the point finished before it was requeued"
    rq = subprocess.run(["scontrol", "requeue", f"{job}_0"], capture_output=True, text=True, env=env)
    assert rq.returncode == 0, rq.stderr
    print(f"scontrol requeue {job}_0 at checkpoint t = {_checkpoint_time(point):g}")
    # Slurm holds a requeued batch job for ~2 minutes before it is eligible again; release
    # it now (on a cluster the wait does no harm)
    _wait(lambda: "PENDING" in _queue(env, f"{job}_0"), 120, "the requeued task to be pending")
    subprocess.run(["scontrol", "update", f"jobid={job}_0", "StartTime=now"], check=True, env=env)
    _wait(lambda: _queue(env, job) == "", 300, f"job array {job} to finish")

    log0 = "\n".join(p.read_text() for p in sorted((remote / "slurm").glob(f"{job}_0.out")))
    assert "start 2)" in log0, log0  # the task ran twice
    stop = re.search(r"stopped by SIGTERM at t = ([0-9.eE+-]+)", log0)
    assert stop, f"the requeued run did not checkpoint on SIGTERM:\n{log0}"
    stopped_at = float(stop.group(1))
    print(f"task 0 checkpointed at t = {stopped_at:g} on the requeue's SIGTERM, then resumed")

    c = _chute("sweep", "--collect", remote)
    assert c.returncode == 0, c.stdout + c.stderr
    assert "all 2 point(s) complete" in c.stdout
    assert (remote / "report.md").is_file()

    # the uninterrupted point: bitwise the local one
    for name in ("timeseries.nc", "fields.nc"):
        with xr.open_dataset(local / UNTOUCHED / name) as a, xr.open_dataset(remote / UNTOUCHED / name) as b:
            assert set(a.data_vars) == set(b.data_vars)
            for v in a.data_vars:
                np.testing.assert_array_equal(a[v].values, b[v].values, err_msg=f"{name}:{v}")

    # the requeued point: same steps and windows (no gap, no duplicate), bitwise up to
    # the requeue's checkpoint, then statistically close
    with xr.open_dataset(local / REQUEUED / "timeseries.nc") as a, \
            xr.open_dataset(remote / REQUEUED / "timeseries.nc") as b:
        np.testing.assert_array_equal(a.step.values, b.step.values)
        before = a["t"].values <= stopped_at + 1e-9
        for v in ("kinetic_energy", "velocity_x", "max_overlap"):
            np.testing.assert_array_equal(a[v].values[before], b[v].values[before])
        after = ~before
        ke_a, ke_b = a.kinetic_energy.values[after], b.kinetic_energy.values[after]
        print(f"after the requeue: timeseries KE differs by up to "
              f"{np.max(np.abs(ke_a - ke_b) / ke_a):.3g} (relative), "
              f"mean KE {ke_a.mean():.4g} (local) vs {ke_b.mean():.4g} (requeued)")
    with xr.open_dataset(local / REQUEUED / "fields.nc") as a, \
            xr.open_dataset(remote / REQUEUED / "fields.nc") as b:
        np.testing.assert_array_equal(a.window_start.values, b.window_start.values)
        np.testing.assert_array_equal(a.n_samples.values, b.n_samples.values)
        done = a.window_end.values <= stopped_at + 1e-9
        np.testing.assert_array_equal(a.kinetic_energy.values[done], b.kinetic_energy.values[done])
        print("window KE local    ", np.array2string(a.kinetic_energy.values, precision=4))
        print("window KE requeued ", np.array2string(b.kinetic_energy.values, precision=4))
        # after the resume only statistics agree (chaos amplifies rounding): within 5
        # sqrt(D/g) of the requeue the window KE differed by 0.01 %, 0.5 % and 7 % in
        # trial runs of this decelerating 230-grain flow (and by 20 % 10 units later)
        np.testing.assert_allclose(a.kinetic_energy.values, b.kinetic_energy.values, rtol=0.25)
