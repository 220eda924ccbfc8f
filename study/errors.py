"""Errors raised by chute-study.

`SceneError` is bad input, found before LAMMPS starts: its message names the key, the
value and what is allowed. `LammpsError` carries the LAMMPS command that failed.
`RunError` stops a run that went physically or numerically wrong (lost atoms,
non-finite values) with what happened and what to try.
"""

from __future__ import annotations


class SceneError(ValueError):
    """A scene (TOML file or override) that cannot be run."""


class StartError(SceneError):
    """A `--start-from` file that cannot be started from (missing, damaged, foreign, or of
    another channel), found before anything is written."""


class RunDirectoryBusy(SceneError):
    """The run directory is being run by another process (`study.lock.run_lock`)."""


class LammpsError(RuntimeError):
    """LAMMPS refused a command.

    Attributes:
        command (str): the failing LAMMPS command.
        message (str): LAMMPS's own error message.
    """

    def __init__(self, command: str, message: str):
        self.command = command
        self.message = message
        super().__init__(f"LAMMPS failed on command:\n    {command}\n{message}")


class RunError(RuntimeError):
    """A run that must stop: lost grains, non-finite values, exploded overlaps."""


class RunInterrupted(RuntimeError):
    """A run stopped on a signal (SIGTERM, SIGUSR1, SIGINT) after writing a checkpoint.

    Not a failure: `--resume` continues it from that checkpoint.

    Attributes:
        signal_name (str): e.g. "SIGTERM".
        time (float): simulated time of the checkpoint [sqrt(D/g)].
    """

    def __init__(self, signal_name: str, time: float):
        self.signal_name = signal_name
        self.time = time
        super().__init__(f"stopped by {signal_name} at t = {time:g} sqrt(D/g) after writing a "
                         f"checkpoint; continue with --resume")
