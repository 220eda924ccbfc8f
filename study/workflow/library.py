"""`--start-from library:THETA`: the nearest committed steady state of a scene's channel.

results/library.toml (written by `chute library --write`, analysis/reporting/library.py) lists the
committed steady states with their channel, angle, numerics level, regime and state file.
`pick_state` takes the state of the scene's channel (the same W, L, mass holdup, base and
side walls) nearest to the angle asked (`library:16`) or to the scene's own
(`library:nearest`); among states equally near it prefers the lower angle (the lower
energy: the paper's criterion for a start), then the scene's own grain-grain friction,
the scene's own numerics level (`study.engine.levels.level_name`), the report's selected
run at that angle, the paper's numerics, then the path.
A third field picks the branch where the channel holds two at one angle: a regime
(`library:16:unidirectional`) or how the state's history began (`library:16:from-above`,
`library:16:drop`, `library:16:from-below`): only states that match are considered.
Only tomllib and the fidelity rules are read here: `chute run` loads no analysis code.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

#: the prefix of a --start-from that names a library state
PREFIX = "library:"
#: results/library.toml, relative to a checkout
LIBRARY = Path("results") / "library.toml"


def find_library() -> Path | None:
    """results/library.toml of the working directory, else of the checkout this package
    runs from (an editable install); None when neither exists (an installed wheel)."""
    for cand in (LIBRARY, Path(__file__).resolve().parents[2] / LIBRARY):
        if cand.is_file():
            return cand
    return None


def _channel_key(scene) -> tuple:
    c = scene.channel
    return (float(c.W), float(c.L), float(c.mass_holdup), str(c.base), bool(c.side_walls))


def _entry_key(e: dict) -> tuple | None:
    try:
        return (float(e["W"]), float(e["L"]), float(e["mass_holdup"]), str(e["base"]), bool(e["side_walls"]))
    except (KeyError, TypeError, ValueError):
        return None


#: how a state's history began (library.toml's `origin`), as a --start-from branch word
ORIGINS = ("drop", "from-above", "from-below")


def _origin(e: dict) -> str | None:
    """The entry's origin as a branch word ("from above" -> "from-above")."""
    o = e.get("origin") or (e.get("reached") if e.get("reached") == "drop" else None)
    return o.replace(" ", "-") if o else None


def _same(a: tuple | None, b: tuple) -> bool:
    return a is not None and all(abs(x - y) < 1e-9 if isinstance(x, float) else x == y for x, y in zip(a, b))


def pick_state(spec: str, scene, library: str | Path | None = None) -> tuple[Path, dict]:
    """(state file, library entry) for `spec` = "library:THETA" or "library:nearest"
    (the scene's own angle). Raises StartError when the library is missing, `spec` is not
    understood or the library has no state of the scene's channel."""
    from ..errors import StartError

    what = spec[len(PREFIX):] if spec.startswith(PREFIX) else spec
    what, _, branch = what.partition(":")
    path = Path(library) if library is not None else find_library()
    if path is None or not path.is_file():
        raise StartError(f"--start-from {spec}: no library of states ({LIBRARY}: run from a checkout, "
                         f"or make it with chute library --write)")
    if what == "nearest":
        theta = float(scene.channel.theta_deg)
    else:
        try:
            theta = float(what)
        except ValueError:
            raise StartError(f"--start-from {spec}: give library:THETA (an angle in degrees) or "
                             f"library:nearest (the scene's own angle), optionally :BRANCH "
                             f"(a regime or {', '.join(ORIGINS)})") from None
    entries = tomllib.loads(path.read_text()).get("state", [])
    key = _channel_key(scene)
    same = [e for e in entries if _same(_entry_key(e), key)]
    if not same:
        W, L, H, base, walls = key
        raise StartError(f"--start-from {spec}: {path} has no state of this channel (W {W:g}, L {L:g}, "
                         f"mass_holdup {H:g}, base {base}, {'side walls' if walls else 'periodic y'}); "
                         f"`chute library` lists the {len(entries)} it has")
    if branch:
        on = [e for e in same if branch in (e.get("regime"), _origin(e))]
        if not on:
            have = sorted({x for e in same for x in (e.get("regime"), _origin(e)) if x})
            raise StartError(f"--start-from {spec}: no state of this channel on branch {branch!r}; "
                             f"the library has {', '.join(have)}")
        same = on
    mu = float(scene.material.grain_grain.mu)
    from ..engine.levels import level_name

    own = level_name(scene)

    def rank(e: dict):
        # at equal distance the lower angle, whose steady state has the lower energy: the
        # paper's final states are "robust to variations of the initial conditions provided
        # these induce an initial energy smaller than the energy of the final SFD state"
        # (before session 31 the path's spelling broke the tie: 21.5 took 22 over 21)
        # then the scene's own numerics level: a steady state of the same discrete model
        # (one from another level must first relax to this level's state)
        t = float(e["theta_deg"])
        return (round(abs(t - theta), 9), t > theta, abs(float(e.get("mu_gg", mu)) - mu) > 1e-9,
                e.get("level") != own, not e.get("selected", False), e.get("level") != "paper",
                str(e["path"]))

    best = min(same, key=rank)
    return path.resolve().parent.parent / best["state"], best


def describe(entry: dict) -> str:
    """One line on a library entry: where, what and how it was reached."""
    ke, mu = entry.get("kinetic_energy"), entry.get("mu_w")
    how = ("from the drop" if entry.get("reached") == "drop" else
           f"from {entry.get('from', entry.get('from_record', 'another state'))} (began: {entry.get('origin', '?')})")
    nums = ", ".join(x for x in (f"KE {ke:.4g}" if ke is not None else "",
                                 f"mu_w {mu:.4g}" if mu is not None else "") if x)
    return (f"{entry['path']} (theta {float(entry['theta_deg']):g} deg, level {entry.get('level', '?')}, "
            f"{entry.get('regime', '?')}, {how}" + (f"; {nums}" if nums else "")
            + (f"; state at t = {float(entry['state_time']):g}" if "state_time" in entry else "") + ")")
