"""Rewrite the committed provenance files (start_source.json, started_from.txt) of an
export in the relative form (`study.rundir.StartRef`; docs/output-format.md,
"Provenance"), once: the files written before it record an absolute path of the machine
that ran the campaign.

    .venv/bin/python -m study.workflow.migrate_provenance results [--dry-run]

Where each run lived is its sweep's `status.md` header as the export wrote it before the
relative form ("exported from `/root/chute-runs/SWEEP`": the run was
/root/chute-runs/SWEEP/POINT; the committed headers now say `runs:SWEEP`, and a point
whose provenance is already relative needs none), so a recorded
/root/chute-runs/OTHER/POINT/... becomes `runs:OTHER/POINT/...` and
/work/main/results/SWEEP/POINT/state.npz `results:SWEEP/POINT/state.npz`; a path
outside both trees keeps its file name only (`outside:NAME`). The absolute value is not
kept (the policy forbids it; the analysis needs only SWEEP/POINT). Deterministic: the
same bytes on every rerun, and a file already relative is left as it is. Symbolic links
(`reproduction/theta_deg=*`) and `launch-wip/` are not followed.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from .. import files
from ..rundir import RunDir, StartRef, SweepDir, read_started_from

#: sweeps of results/ that are not exports (work in progress, left to its owner)
SKIPPED = ("launch-wip",)
_EXPORTED_FROM = re.compile(r"^# Status of the sweep exported from `([^`]+)`")


def _ran_in(sweep: Path) -> Path | None:
    """The directory the sweep ran in, from its status.md header; None when not absolute."""
    try:
        first = SweepDir(sweep).status.read_text().splitlines()[0]
    except (OSError, IndexError):
        return None
    m = _EXPORTED_FROM.match(first)
    return Path(m.group(1)) if m and m.group(1).startswith("/") else None


def _absolute_provenance(point: Path) -> bool:
    """Whether a provenance file of `point` still records an absolute path (legacy)."""
    ref = read_started_from(point)
    rec = RunDir(point).read(RunDir.START_SOURCE)
    return ((ref is not None and ref.root is None)
            or (rec is not None and "directory" in rec and StartRef.from_record(rec).root is None))


def migrate_point(point: Path, ran_as: Path, dry_run: bool = False) -> list[tuple[Path, str, str]]:
    """(file, old, new) of each provenance file of `point` rewritten (a run that lived in
    `ran_as`)."""
    out = []
    ref = read_started_from(point)
    if ref is not None and ref.root is None:
        new = ref.portable(ran_as)
        out.append((RunDir(point).started_from, ref.text(), new.text()))
        if not dry_run:
            files.atomic_write_text(RunDir(point).started_from, new.text() + "\n")
    rec = RunDir(point).read(RunDir.START_SOURCE)
    if rec is not None and "directory" in rec:
        old = StartRef.from_record(rec)
        if old.root is None:
            new = old.portable(ran_as)
            rest = {k: v for k, v in rec.items() if k not in ("directory", "root", "outside")}
            out.append((RunDir(point).start_source, old.text(), new.text()))
            if not dry_run:
                RunDir(point).write(RunDir.START_SOURCE, {**new.fields(), **rest})
    return out


def migrate(results: Path, dry_run: bool = False) -> list[tuple[Path, str, str]]:
    done = []
    for sweep in sorted(p for p in Path(results).iterdir() if p.is_dir() and not p.is_symlink()):
        if sweep.name in SKIPPED:
            continue
        ran = _ran_in(sweep)
        for point in sorted(p for p in sweep.iterdir() if p.is_dir() and not p.is_symlink()):
            if ran is None:
                if _absolute_provenance(point):
                    print(f"{point}: no absolute {SweepDir.STATUS} header: left as it is", file=sys.stderr)
                continue
            done += migrate_point(point, ran / point.name, dry_run)
    return done


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", nargs="?", default="results")
    ap.add_argument("--dry-run", action="store_true", help="say what would be rewritten")
    args = ap.parse_args(argv)
    for f, old, new in migrate(Path(args.results), args.dry_run):
        print(f"{f}: {old} -> {new}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
