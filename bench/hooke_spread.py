"""Spread of e_n and e_t across a +-10 % polydisperse population: `gran/hooke/history`
(damping proportional to m_eff, exact only for two mean grains) against the exact law
(`pair chute/granular`, = `pair granular ... damping coeff_restitution`).

    .venv/bin/python bench/hooke_spread.py     # ~10 s; prints a table and the spread
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from study import collide, load_scene  # noqa: E402

DIAMETERS = (0.9, 1.0, 1.1)  # the ends and the middle of the population


def main() -> int:
    ref = ROOT / "inputs" / "brodu2013" / "reference.toml"
    print(f"{'pair model':16s} {'d1':>4s} {'d2':>4s} {'e_n':>8s} {'e_t':>8s}")
    spread = {}
    for model in ("granular", "hooke/history"):
        s = load_scene(ref, [f'numerics.pair_model="{model}"'])
        ratio = collide.sticking_ratio(s, "grain_grain")
        ens, ets = [], []
        for d1, d2 in itertools.combinations_with_replacement(DIAMETERS, 2):
            en = collide.grain_grain(s, d1=d1, d2=d2).e_n
            et = collide.grain_grain(s, d1=d1, d2=d2, tangential=ratio).e_t
            ens.append(en)
            ets.append(et)
            print(f"{model:16s} {d1:4.2f} {d2:4.2f} {en:8.4f} {et:8.4f}")
        spread[model] = (min(ens), max(ens), min(ets), max(ets))
    for model, (a, b, c, d) in spread.items():
        print(f"{model}: e_n in [{a:.4f}, {b:.4f}] (spread {b - a:.4f}), "
              f"e_t in [{c:.4f}, {d:.4f}] (spread {d - c:.4f}); target e_n 0.972, e_t 0.25")
    return 0


if __name__ == "__main__":
    sys.exit(main())
