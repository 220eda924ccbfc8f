#!/bin/bash
# End of a session: export every campaign directory of $RUNS into results/ (newest
# checkpoint of each unfinished point as a compact state, finished points whole), then
# write results/brodu2013/campaign.md over all of them and results/reproduction/ (the best
# complete run per angle, with its report.md). Commit results/ afterwards.
# Stop the runs first (kill -TERM $(cat $RUNS/NAME.pid)): a checkpoint is written then.
set -eu
cd "$(dirname "$0")/../../.."
RUNS=${RUNS:-/root/chute-runs}
dirs=()
for d in "$RUNS"/brodu2013*/; do
    d=${d%/}; name=$(basename "$d")
    ls "$d"/*/scene.toml > /dev/null 2>&1 || continue  # a sweep (or a directory of runs)
    echo "export.sh: $name"
    .venv/bin/chute sweep --collect "$d" --export "results/$name" | tail -n 3
    dirs+=("results/$name")
done
# --best: results/reproduction/, the best complete run per angle and its report.md
.venv/bin/chute campaign "${dirs[@]}" --out results/brodu2013/campaign.md \
    --figure results/brodu2013/figures/campaign_ke.png --states results/brodu2013/figures/campaign_states.png \
    --best results/reproduction > /dev/null
echo "export.sh: results/brodu2013/campaign.md over ${#dirs[@]} sweep(s)"
