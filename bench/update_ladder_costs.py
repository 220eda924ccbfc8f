"""Write the ladder costs measured with the plugin step into inputs/fidelity/rules.toml.

The fidelity ladders (bench/results/ladder-*) measured each level's accuracy and its cost
with LAMMPS's own contact styles. A faster implementation of the same law changes the
costs, not the accuracy, so the costs are re-measured from the same developed states by
`bench/contact_speed.py RUN --levels ...` (chute with samplers, best of N short runs) and
written here, for each class given:

    [classes.CLASS]                 cost_paper (the paper level's CPU-s per sqrt(D/g)) and
                                    cost_measured_on (the JSON file and run it came from)
    [classes.CLASS.levels."LEVEL"]  speedup = cost_paper / the level's cost (both measured
                                    in the same invocation), for every level of the class
                                    that the JSON measured; speedup_lammps_styles = the
                                    ladder's own speedup (what fidelity.nc holds)

The ladder's speedup is moved to `speedup_lammps_styles` the first time a level's cost is
re-measured, and kept there on every later update: `speedup` then already holds a
re-measured value, which must not be taken for the ladder's (tests/test_fidelity_rules.py
checks speedup_lammps_styles against fidelity.nc). Levels of the class that the JSON did
not measure keep the ladder's speedup and are named on stdout; so are measured levels the
class has no entry for. The `[classes.CLASS.steady]` tables (costs from the campaign's own
runs) and the `verdict`/`relaxed` texts (the ladder's speedups, as its tool wrote them)
are not touched.

A contact_speed JSON of one invocation over several run directories holds one ":levels"
entry per run: pick the run with @RUN (the end of its run directory's path, e.g. @16),
required when the file holds more than one.

    .venv/bin/python bench/update_ladder_costs.py \\
        unidirectional=bench/results/cost-idle/run2-idle.json@16 \\
        convective=bench/results/cost-idle/run2-idle.json@21 [--rules PATH] [--dry-run]
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RULES = ROOT / "inputs" / "fidelity" / "rules.toml"
LEVELS = ":levels"


def costs_from(path: Path, run: str | None = None) -> tuple[dict[str, float], str]:
    """({level: CPU-s per sqrt(D/g)}, the run's key) from a contact_speed JSON's ':levels'
    entry: the only one, or the one whose run directory is `run` or ends with /`run`."""
    data = json.loads(Path(path).read_text())
    keys = [k for k in data if k.endswith(LEVELS)]
    if run is not None:
        run = run.rstrip("/")
        keys = [k for k in keys if (d := k[: -len(LEVELS)].rstrip("/")) == run or d.endswith("/" + run)]
    if len(keys) != 1:
        runs = ", ".join(k[: -len(LEVELS)] for k in data if k.endswith(LEVELS)) or "none"
        what = f"no run ending with {run!r}" if run is not None and not keys else \
            f"{len(keys)} runs match" if keys else "no ':levels' entry"
        raise ValueError(f"{path}: {what} (its runs with level costs: {runs}); "
                         f"name one as {path}@RUN")
    key = keys[0]
    return {lv: v["cpu_per_step"] / v["dt"] for lv, v in data[key].items()}, key[: -len(LEVELS)]


def _table(text: str, header: str) -> tuple[int, int]:
    """Start and end of the table `header` (up to the next table header or the end)."""
    a = text.index("\n" + header + "\n") + 1
    b = text.find("\n[", a + len(header))
    return a, (len(text) if b < 0 else b)


def update(text: str, cls: str, costs: dict[str, float], source: str) -> tuple[str, dict]:
    """rules.toml's text with class `cls`'s costs replaced by `costs` ({level: CPU-s per
    sqrt(D/g)}, "paper" included); and what was done: {"updated": levels written,
    "not_measured": the class's levels `costs` lacks, "not_in_class": measured levels the
    class has no entry for}."""
    if "paper" not in costs:
        raise ValueError(f"{source}: no cost for the paper level, so no speed-up")
    paper = costs["paper"]
    head = f"[classes.{cls}]"
    if "\n" + head + "\n" not in text:
        raise ValueError(f"no table {head} in the rules")
    a, b = _table(text, head)
    j = text.index("\n", a)
    block = text[j:b]
    block = re.sub(r"\ncost_paper = .*", "", block)
    block = re.sub(r"\ncost_measured_on = .*", "", block)
    block = (f"\ncost_paper = {paper:.4g}  # CPU-s per sqrt(D/g), plugin step, chute with samplers"
             f"\ncost_measured_on = {json.dumps(source)}" + block)
    text = text[:j] + block + text[b:]
    prefix = f'[classes.{cls}.levels."'
    in_class = re.findall(r'^' + re.escape(prefix) + r'([^"]+)"\]$', text, re.M)
    done = {"updated": [], "not_measured": [lv for lv in in_class if lv not in costs],
            "not_in_class": [lv for lv in costs if lv != "paper" and lv not in in_class]}
    for lv in in_class:
        if lv not in costs:
            continue
        a, b = _table(text, f'{prefix}{lv}"]')
        seg = text[a:b]
        cur = re.search(r"\nspeedup = ([0-9.eE+-]+)", seg)
        if cur is None:
            raise ValueError(f"{prefix}{lv}\"] has no speedup")
        kept = re.search(r"\nspeedup_lammps_styles = ([0-9.eE+-]+)", seg)
        # the ladder's own speed-up: kept once moved; the current speedup only before that
        ladder = kept.group(1) if kept else cur.group(1)
        seg = re.sub(r"\nspeedup_lammps_styles = .*", "", seg)
        seg = seg.replace(cur.group(0), f"\nspeedup = {paper / costs[lv]:.4g}"
                                         f"\nspeedup_lammps_styles = {ladder}", 1)
        text = text[:a] + seg + text[b:]
        done["updated"].append(lv)
    return text, done


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("updates", nargs="+", metavar="CLASS=JSON[@RUN]")
    ap.add_argument("--rules", type=Path, default=RULES, help="the rules file (default inputs/fidelity/rules.toml)")
    ap.add_argument("--dry-run", action="store_true", help="say what would change, write nothing")
    a = ap.parse_args(sys.argv[1:] if argv is None else argv)
    text = a.rules.read_text()
    for arg in a.updates:
        cls, _, spec = arg.partition("=")
        if not spec:
            ap.error(f"{arg!r}: give CLASS=JSON[@RUN]")
        path, _, run = spec.partition("@")
        try:
            costs, key = costs_from(Path(path), run or None)
            text, done = update(text, cls, costs, f"bench/contact_speed.py --levels, {path}, run {key}")
        except (OSError, ValueError) as err:
            print(f"update_ladder_costs: {err}; {a.rules} not written", file=sys.stderr)
            return 2
        print(f"{cls}: cost_paper {costs['paper']:.4g} CPU-s per sqrt(D/g) (run {key}); speedup of "
              f"{', '.join(done['updated']) or 'no level'}"
              + (f"; not measured, left at the ladder's: {', '.join(done['not_measured'])}"
                 if done["not_measured"] else "")
              + (f"; measured but not a level of the class: {', '.join(done['not_in_class'])}"
                 if done["not_in_class"] else ""))
    if a.dry_run:
        print(f"--dry-run: {a.rules} not written")
        return 0
    a.rules.write_text(text)
    print(f"updated {a.rules}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
