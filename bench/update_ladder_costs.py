"""Write the ladder costs measured with the plugin step into inputs/fidelity/rules.toml.

The fidelity ladders (bench/results/ladder-*) measured each level's accuracy and its cost
with LAMMPS's own contact styles. A faster implementation of the same law changes the
costs, not the accuracy, so the costs are re-measured from the same developed states by
`bench/contact_speed.py RUN --levels ...` (chute with samplers, best of N short runs) and
written here: each level's `speedup` (paper-level cost / level cost, both with the new
step) and the class's `cost_paper` [CPU-s per sqrt(D/g)]; the old values stay beside
them as `speedup_lammps_styles`.

    .venv/bin/python bench/update_ladder_costs.py unidirectional=bench/results/contact_speed-16deg.json \
        convective=bench/results/contact_speed-21deg.json
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RULES = ROOT / "inputs" / "fidelity" / "rules.toml"


def costs_from(path: Path) -> dict[str, float]:
    """{level: CPU-s per sqrt(D/g)} from a contact_speed JSON with a ':levels' entry."""
    data = json.loads(Path(path).read_text())
    key = next(k for k in data if k.endswith(":levels"))
    return {lv: v["cpu_per_step"] / v["dt"] for lv, v in data[key].items()}


def update(text: str, cls: str, costs: dict[str, float], source: str) -> str:
    paper = costs["paper"]
    head = f"[classes.{cls}]"
    i = text.index(head)
    j = text.index("\n", i)
    block_end = text.find(f"[classes.{cls}.levels", j)
    block = text[j:block_end]
    block = re.sub(r"\ncost_paper = .*", "", block)
    block = re.sub(r"\ncost_measured_on = .*", "", block)
    block = (f"\ncost_paper = {paper:.4g}  # CPU-s per sqrt(D/g), plugin step, chute with samplers"
             f"\ncost_measured_on = \"{source}\"" + block)
    text = text[:j] + block + text[block_end:]
    for lv, c in costs.items():
        if lv == "paper":
            continue
        h = f'[classes.{cls}.levels."{lv}"]'
        if h not in text:
            continue
        a = text.index(h)
        b = text.find("\n[", a + 1)
        b = len(text) if b < 0 else b
        seg = text[a:b]
        old = re.search(r"\nspeedup = ([0-9.eE+-]+)", seg)
        seg = re.sub(r"\nspeedup_lammps_styles = .*", "", seg)
        if old:
            seg = seg.replace(old.group(0), f"\nspeedup = {paper / c:.4g}"
                                             f"\nspeedup_lammps_styles = {old.group(1)}", 1)
        text = text[:a] + seg + text[b:]
    return text


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = RULES.read_text()
    for arg in argv:
        cls, path = arg.split("=", 1)
        text = update(text, cls, costs_from(Path(path)), f"bench/contact_speed.py --levels, {path}")
    RULES.write_text(text)
    print(f"updated {RULES}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
