#!/bin/bash
# Rebuild every campaign run directory missing from $RUNS from its committed export
# (results/brodu2013*/, `chute restore`), so that the jobs here resume where the last
# session's export stopped. Directories (and points) already in $RUNS are kept.
set -eu
cd "$(dirname "$0")/../../.."
RUNS=${RUNS:-/root/chute-runs}
mkdir -p "$RUNS"
for exp in results/brodu2013*/; do
    exp=${exp%/}
    ls "$exp"/*/state.npz >/dev/null 2>&1 || continue
    .venv/bin/chute restore "$exp" --out "$RUNS/$(basename "$exp")"
done
