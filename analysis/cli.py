"""Command-line entry points: `chute figures RUN_OR_SWEEP_DIR` and `chute report SWEEP_DIR`
(wired into study/cli.py by its owners; these signatures are the contract)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path


def figures_main(argv: Sequence[str] | None = None) -> int:
    """`chute figures PATH [--out DIR]`: draw the paper's figures that the data supports."""
    ap = argparse.ArgumentParser(prog="chute figures", description=(
        "Draw Figs 5-20 of Brodu et al. (2013) from a run or sweep directory."))
    ap.add_argument("path", type=Path, help="run directory (fields.nc, timeseries.nc) or sweep directory")
    ap.add_argument("--out", type=Path, default=None, help="output directory (default PATH/figures)")
    args = ap.parse_args(argv)
    from .figures import draw_figures
    try:
        figs = draw_figures(args.path, args.out)
    except FileNotFoundError as exc:
        print(f"chute figures: {exc}", file=sys.stderr)
        return 2
    for p in figs:
        print(p)
    for name, why in figs.skipped.items():
        print(f"skipped {name}: {why}", file=sys.stderr)
    return 0


def report_main(argv: Sequence[str] | None = None) -> int:
    """`chute report SWEEP_DIR`: write SWEEP_DIR/report.md comparing with the paper."""
    ap = argparse.ArgumentParser(prog="chute report", description=(
        "Write report.md: every number of the paper (targets.toml) beside ours, with errors."))
    ap.add_argument("sweep_dir", type=Path, help="sweep directory (or a single run directory)")
    args = ap.parse_args(argv)
    from .report import write_report
    try:
        path = write_report(args.sweep_dir)
    except FileNotFoundError as exc:
        print(f"chute report: {exc}", file=sys.stderr)
        return 2
    print(path)
    return 0
