"""Stop a run cleanly on a signal: write a checkpoint at the next sampling step, then exit.

`chute run` and `chute sweep` call `install()`; a `Simulation` then looks at the
record after every sampling step (all MPI ranks agree through one reduction) and, when
a signal came, writes a checkpoint and raises `RunInterrupted`; `chute` exits with code
5 and `--resume` continues from that checkpoint. The handlers only record the signal,
because LAMMPS is in the middle of a `run` command when it arrives.

Signals:
    SIGTERM: kill, `scancel`, `scontrol requeue`, and Slurm at a job's time limit (sent
        to every process of the job, so an MPI rank may get it twice: once from Slurm,
        once forwarded by mpirun; a repeat changes nothing).
    SIGUSR1: Slurm's early warning (`#SBATCH --signal=B:USR1@secs`, forwarded by the
        job script), so the task checkpoints before its time limit.
    SIGINT: Ctrl-C. A second Ctrl-C aborts at once (the run stays resumable from its
        last periodic checkpoint, as after `kill -9`).

Library use (notebooks) installs nothing, and Ctrl-C keeps raising KeyboardInterrupt.
"""

from __future__ import annotations

import signal

STOP_SIGNALS = (signal.SIGTERM, signal.SIGUSR1, signal.SIGINT)
#: `chute`'s exit code for a run stopped by one of them after writing its checkpoint.
EXIT_CODE = 5

_installed = False
_received: int | None = None


def _handler(signum, frame):
    global _received
    if signum == signal.SIGINT and _received == signal.SIGINT:
        raise KeyboardInterrupt  # second Ctrl-C: abort now
    if _received is None or signum == signal.SIGINT:
        _received = signum


def install() -> None:
    """Record SIGTERM, SIGUSR1 and SIGINT instead of dying on them (main thread only)."""
    global _installed
    for s in STOP_SIGNALS:
        signal.signal(s, _handler)
    _installed = True


def ignore() -> None:
    """Ignore further stop signals: called once the run has written its checkpoint and
    is on its way out, so that a repeat (Slurm and mpirun both send SIGTERM; a sweep
    passes one on) cannot kill it while it closes. SIG_IGN, unlike a Python handler,
    survives interpreter shutdown."""
    if _installed:
        for s in STOP_SIGNALS:
            signal.signal(s, signal.SIG_IGN)


def installed() -> bool:
    return _installed


def received() -> int | None:
    """The first stop signal received since `install()` (or `clear()`), else None."""
    return _received


def name(signum: int) -> str:
    return signal.Signals(signum).name


def clear() -> None:
    global _received
    _received = None
