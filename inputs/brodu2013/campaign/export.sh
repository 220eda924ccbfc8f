#!/bin/bash
# End of a session: export every campaign directory of $RUNS into results/ (newest
# checkpoint of each unfinished point as a compact state, finished points whole), then
# write results/brodu2013/campaign.md over all of them and results/reproduction/ (the best
# complete run per angle, with its report.md). Commit results/ afterwards.
# Stop the runs first (kill -TERM $(cat $RUNS/NAME.pid)): a checkpoint is written then.
# JOBS=N sweeps are exported at a time (default 2: the runs are stopped, both cores are
# free; JOBS=1 beside running jobs). A sweep whose export fails is named at the end and
# the script exits 1 (campaign.md is still written over the others).
set -eu
cd "$(dirname "$0")/../../.."
RUNS=${RUNS:-/root/chute-runs}
JOBS=${JOBS:-2}
failed=$(mktemp)
trap 'rm -f "$failed"' EXIT
export_one() {  # NAME DIR: one sweep, its output printed in one piece
    local out rc=0
    out=$(.venv/bin/chute sweep --collect "$2" --export "results/$1" 2>&1) || rc=$?
    if [ "$rc" -le 1 ]; then  # 1: some points unfinished (exported as compact states)
        printf 'export.sh: %s\n%s\n' "$1" "$(tail -n 3 <<< "$out")"
    else
        printf 'export.sh: %s FAILED (exit code %s)\n%s\n' "$1" "$rc" "$(tail -n 10 <<< "$out")"
        echo "$1" >> "$failed"
    fi
}
dirs=()
for d in "$RUNS"/brodu2013*/; do
    d=${d%/}; name=$(basename "$d")
    ls "$d"/*/scene.toml > /dev/null 2>&1 || continue  # a sweep (or a directory of runs)
    while [ "$(jobs -rp | wc -l)" -ge "$JOBS" ]; do wait -n || true; done
    export_one "$name" "$d" &
    dirs+=("results/$name")
done
wait
# --best: results/reproduction/, the best complete run per angle and its report.md
.venv/bin/chute campaign "${dirs[@]}" --out results/brodu2013/campaign.md \
    --figure results/brodu2013/figures/campaign_ke.png --states results/brodu2013/figures/campaign_states.png \
    --best results/reproduction > /dev/null
echo "export.sh: results/brodu2013/campaign.md over ${#dirs[@]} sweep(s)"
if [ -s "$failed" ]; then
    echo "export.sh: export failed for: $(tr '\n' ' ' < "$failed")(see its output above; re-run after the fix)" >&2
    exit 1
fi
