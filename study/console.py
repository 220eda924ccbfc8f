"""Printing under MPI: only rank 0 speaks (every rank runs the same command)."""

from __future__ import annotations

import os


def rank() -> int:
    """This process's MPI rank from the launcher's environment (0 when not under mpirun)."""
    for var in ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK"):
        if var in os.environ:
            return int(os.environ[var])
    return 0


def say(*args, **kwargs) -> None:
    """print() on rank 0 only, flushed."""
    if rank() == 0:
        print(*args, flush=True, **kwargs)
