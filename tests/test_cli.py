"""The `chute` command line, run as a user would (subprocess)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from conftest import REFERENCE, ROOT, VENV_BIN


def chute(*args, timeout=600):
    exe = VENV_BIN / "chute"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "study.cli"]
    return subprocess.run(cmd + list(args), capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def test_contact_json_keys_and_values():
    r = chute("contact", str(REFERENCE), "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for k in ("k_t_grain_grain", "k_t_grain_wall", "contact_time", "steps_per_contact"):
        assert k in d
    # contact time of two mean grains: pi sqrt(m_eff / k_n) / sqrt(1 - zeta^2) ~ 4.97e-3
    assert d["contact_time"] == pytest.approx(4.9675e-3, rel=1e-3)
    assert d["steps_per_contact"] == pytest.approx(49.7, rel=1e-2)


def test_closed_pipe_is_quiet():
    """`chute contact | head -0`: a reader that has gone before the output comes is
    no error of ours: exit 141 (128 + SIGPIPE) without a traceback."""
    exe = VENV_BIN / "chute"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "study.cli"]
    p = subprocess.Popen(cmd + ["contact", str(REFERENCE)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=ROOT)
    p.stdout.close()  # before the interpreter has started: every write finds no reader
    err = p.stderr.read()
    assert p.wait(timeout=120) == 141, err
    assert "Traceback" not in err and "BrokenPipeError" not in err, err


@pytest.mark.lammps
def test_contact_measure_json():
    r = chute("contact", str(REFERENCE), "--measure", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["e_n_grain_grain"] == pytest.approx(0.972, rel=5e-3)
    assert d["e_n_grain_wall"] == pytest.approx(0.8, rel=1e-2)
    # e_t at dt = 1e-4: within 5 % of the targets (convergence is tested in test_contact)
    assert d["e_t_grain_grain"] == pytest.approx(0.25, rel=5e-2)
    assert d["e_t_grain_wall"] == pytest.approx(0.35, rel=5e-2)


def test_bad_override_exit_code_and_message(tmp_path):
    r = chute("run", str(REFERENCE), "--out", str(tmp_path / "x"), "--set", "channel.theta_deg=95")
    assert r.returncode == 2
    assert "channel.theta_deg" in r.stderr and "0 < theta_deg < 90" in r.stderr


def test_unknown_key_lists_allowed(tmp_path):
    r = chute("run", "--out", str(tmp_path / "x"), "--set", "channel.angle=20")
    assert r.returncode == 2
    assert "channel.angle" in r.stderr and "theta_deg" in r.stderr


@pytest.mark.lammps
def test_steady_since_zero_counts_every_window(tmp_path):
    # a run started from a state known to be steady: --steady-since 0 makes all its
    # windows the steady ones (by default an until = "time" run uses its second half)
    out = tmp_path / "r"
    r = chute("run", "--out", str(out), "--quiet", "--set", "channel.W=8", "--set", "run.duration=2.0",
              "--set", "sampling.window=0.5", "--set", "sampling.every=50", "--steady-since", "0")
    assert r.returncode == 0, r.stderr
    import xarray as xr
    from analysis._common import steady_windows

    with xr.open_dataset(out / "fields.nc") as f:
        assert float(f.attrs["steady_since"]) == 0.0
        assert steady_windows(f) == list(range(f.sizes["window"])) and f.sizes["window"] == 4


@pytest.mark.parametrize("command, option", [("compare", "--profiles"), ("campaign", "--best"),
                                             ("report", "sweep_dir"), ("figures", "--out"),
                                             ("history", "--chain"), ("launch-map", "--states")])
def test_delegated_subcommands_show_their_own_options_on_help(command, option):
    """`chute compare --help` (and the other subcommands handed on to analysis' parsers)
    lists that command's options, not a bare `rest`, and exits 0."""
    r = chute(command, "--help")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"usage: chute {command}") and option in r.stdout, r.stdout


def test_state_of_a_directory_without_a_checkpoint_says_so(tmp_path):
    """`chute state DIR` with no checkpoint: exit 2 naming the missing file and what to give
    (not a traceback); an export point is told its state.npz is a compact state already."""
    r = chute("state", str(tmp_path))
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert "has no checkpoint (checkpoints/latest.json)" in r.stderr and ".npz state" in r.stderr
    (tmp_path / "state.npz").write_bytes(b"")
    r = chute("state", str(tmp_path))
    assert r.returncode == 2 and "is a compact state already" in r.stderr, r.stderr
