"""Cost chains of the committed runs, walked two ways in one invocation (session 37): with
each source loaded (`on_disk_source`: its netCDF files too) and from its records only
(`recorded_cost_source`, what `cost_chain` uses). Prints both times and whether the
chains are equal.

    .venv/bin/python bench/cost_chain_walk.py      # ~30 s, no simulation
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analysis.reporting.compare import ancestry, on_disk_source, recorded_cost_source  # noqa: E402
from analysis.reporting.starts import load_campaign  # noqa: E402
from analysis.summary import run_cpu_hours  # noqa: E402


def main() -> int:
    dirs = sorted(p for p in (ROOT / "results").glob("brodu2013*") if p.is_dir())
    runs = [r for _, r in load_campaign(dirs)]

    def walk(source_of):
        t = time.perf_counter()
        chains = [[(str(r.path), run_cpu_hours(r)) for r, _ in ancestry(x, source_of)] for x in runs]
        return chains, time.perf_counter() - t

    new, t_new = walk(recorded_cost_source)
    old, t_old = walk(on_disk_source)
    print(f"{len(runs)} runs: cost chains with the netCDF loaded {t_old:.1f} s, records only "
          f"{t_new:.2f} s; equal: {old == new}; sources walked: {sum(len(c) - 1 for c in new)}")
    return 0 if old == new else 1


if __name__ == "__main__":
    sys.exit(main())
