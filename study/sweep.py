"""`chute sweep`: one run directory per state point.

    chute sweep SCENE.toml --set channel.theta_deg=13:23:1 --out DIR [--chain]

A value `a:b:step` expands to a, a+step, ..., b (inclusive); a comma list `13,16,21` is
taken as is; several swept keys make the Cartesian product. Each state point runs in
`DIR/<key>=<value>[,<key>=<value>]/`: its resolved scene is written first, a complete
run (complete.json) is skipped, a partial one resumes from its newest checkpoint.
With --chain, each point (in sweep order) starts from the final state of the previous
one instead of the dropped assembly (the paper notes final states are robust to
initial conditions of lower energy): sweep angles upwards.
"""

from __future__ import annotations

import itertools
from pathlib import Path

from .console import say
from .errors import SceneError
from .scene import load_scene, parse_value


def expand(value: str) -> list:
    """'13:23:1' -> [13.0, ..., 23.0]; '13,16' -> [13, 16]; '18' -> [18]."""
    if ":" in value:
        parts = value.split(":")
        if len(parts) != 3:
            raise SceneError(f"sweep range {value!r} must be start:stop:step, e.g. 13:23:1")
        a, b, step = (float(p) for p in parts)
        if step <= 0 or b < a:
            raise SceneError(f"sweep range {value!r}: need step > 0 and stop >= start")
        n = int(round((b - a) / step)) + 1
        return [round(a + i * step, 10) for i in range(n)]
    if "," in value:
        return [parse_value(v.strip()) for v in value.split(",")]
    return [parse_value(value)]


def point_name(point: dict) -> str:
    def fmt(v):
        return f"{v:g}" if isinstance(v, float) else str(v)

    return ",".join(f"{k.split('.')[-1]}={fmt(v)}" for k, v in point.items())


def plan(scene_path, overrides: list[str]) -> list[tuple[str, object]]:
    """[(directory name, scene)] for every state point."""
    fixed, swept = [], {}
    for item in overrides:
        key, _, raw = item.partition("=")
        vals = expand(raw.strip())
        if len(vals) > 1:
            swept[key.strip()] = vals
        else:
            fixed.append(item)
    keys = list(swept)
    points = [dict(zip(keys, combo)) for combo in itertools.product(*swept.values())] or [{}]
    out = []
    for p in points:
        scene = load_scene(scene_path, fixed + [f"{k}={v!r}" if isinstance(v, str) else f"{k}={v}"
                                                 for k, v in p.items()])
        out.append((point_name(p) or "point", scene))
    return out


def run_sweep(args) -> int:
    from .runner import is_complete, run_scene
    from .simulation import latest_checkpoint

    root = Path(args.out)
    points = plan(args.scene, args.overrides)
    previous = None
    for name, scene in points:
        d = root / name
        if is_complete(d):
            say(f"chute sweep: {name}: complete, skipped")
            previous = d
            continue
        resume = latest_checkpoint(d) is not None
        start = None
        if args.chain and previous is not None and not resume:
            ck = latest_checkpoint(previous)
            start = ck["restart"] if ck else None
        say(f"chute sweep: {name}: {'resuming' if resume else 'starting'}"
            f"{' from ' + str(previous) if start else ''}")
        run_scene(scene, d, resume=resume, start_from=start,
                  progress=None if not args.quiet else False)
        previous = d
    return 0
