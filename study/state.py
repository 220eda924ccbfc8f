"""Compact states: a run's grains in a small .npz that `chute run --start-from` accepts.

A LAMMPS restart of the paper's scene is ~10 MB and tied to the styles that wrote it; a
compact state keeps only what defines the flow (positions, velocities, spins,
diameters, types, box), ~0.5 MB for 10,287 grains, so steady states can be committed
and started from. Contact histories are not kept: they rebuild within one contact time
(5e-3 to 2e-2 sqrt(D/g)).

Arrays (all sorted by atom id): ids (int32), type (int8), x (float64 [D], wrapped into
the box), v (float32 [sqrt(gD)]), omega (float32 [1/sqrt(D/g)]), diameter (float64
[D]); scalars box (6,) [D], time [sqrt(D/g)] of the run when saved, step; and `scene`,
the resolved scene TOML of the run.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .build import FLOWING, Grains, preamble_commands, write_data
from .scene import Scene, load_scene

FORMAT = "chute-study compact state 1"


def newest_restart(run_dir: Path) -> tuple[Path, dict]:
    """The newest checkpoint restart of a run directory and its record."""
    rec = json.loads((Path(run_dir) / "checkpoints" / "latest.json").read_text())
    return Path(run_dir) / "checkpoints" / rec["restart"], rec


def compact_from_restart(restart: Path, scene: Scene, out: Path, *, time: float | None = None,
                         step: int | None = None) -> Path:
    """Read a restart file in a serial LAMMPS and write its grains as a compact state."""
    from . import _lammps
    from mpi4py import MPI

    lmp = _lammps.lammps(cmdargs=["-nocite", "-log", "none", "-screen", "none"], comm=MPI.COMM_SELF)
    try:
        for c in preamble_commands(scene) + [f"read_restart {restart}"]:
            lmp.command(c)
        n = int(lmp.extract_setting("nlocal"))
        get = lambda k: np.array(lmp.numpy.extract_atom(k)[:n], copy=True)  # noqa: E731
        ids, typ, x, v, w, r = (get(k) for k in ("id", "type", "x", "v", "omega", "radius"))
        boxlo, boxhi = lmp.extract_box()[:2]
    finally:
        lmp.close()
    order = np.argsort(ids)
    box = np.array([boxlo[0], boxhi[0], boxlo[1], boxhi[1], boxlo[2], boxhi[2]], dtype=float)
    out = Path(out)
    np.savez_compressed(out, format=FORMAT, ids=ids[order].astype(np.int32),
                        type=typ[order].astype(np.int8), x=x[order], v=v[order].astype(np.float32),
                        omega=w[order].astype(np.float32), diameter=2.0 * r[order], box=box,
                        time=np.float64(time if time is not None else np.nan),
                        step=np.int64(step if step is not None else -1), scene=scene.to_toml())
    return out


def compact_run(run_dir: Path, out: Path | None = None) -> Path:
    """Compact state of a run directory's newest checkpoint (default DIR/state.npz)."""
    run_dir = Path(run_dir)
    restart, rec = newest_restart(run_dir)
    scene = load_scene(run_dir / "scene.toml")
    return compact_from_restart(restart, scene, out or run_dir / "state.npz",
                                time=rec.get("time"), step=rec.get("step"))


def load_state(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        d = {k: z[k] for k in z.files}
    if str(d.get("format", "")) != FORMAT:
        raise ValueError(f"{path} is not a chute-study compact state (format {d.get('format')!r})")
    return d


def write_data_from_state(state: dict, path: Path, scene: Scene) -> Path:
    """A LAMMPS data file (atom_style sphere) of a compact state, spins included."""
    box = tuple(float(b) for b in state["box"])
    c = scene.channel
    if abs(box[1] - box[0] - c.L) > 1e-9 or abs(box[3] - box[2] - c.W) > 1e-9:
        raise ValueError(f"the state's box is {box[1] - box[0]:g} x {box[3] - box[2]:g} D but the "
                         f"scene's channel is L = {c.L:g} x W = {c.W:g}: start only from a state "
                         f"of the same channel")
    n_flow = int(np.count_nonzero(state["type"] == FLOWING))
    if n_flow != scene.n_grains:
        raise ValueError(f"the state holds {n_flow} grains but the scene makes {scene.n_grains}: "
                         f"start only from a state of the same channel and holdup")
    grains = Grains(x=np.asarray(state["x"], float), v=np.asarray(state["v"], float),
                    diameter=np.asarray(state["diameter"], float), type=np.asarray(state["type"], int),
                    box=box)
    write_data(grains, path, title="chute-study compact state", omega=np.asarray(state["omega"], float))
    return Path(path)
