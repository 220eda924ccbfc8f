#!/bin/bash
# Variant 1, the stopping angle with periodic y (session 8): the small periodic cell
# (W = L = 10 D) at lower angles started from its flowing 13 deg state (t = 195.7,
# KE 4.7 m g D per grain, the state committed in 9e88f82), against the drop (which
# arrests at <= 12 deg). ANGLES="9 7" by default, 200 sqrt(D/g) each, one core.
cd "$(dirname "$0")/../../.."
RUNS=${RUNS:-/root/chute-runs}
OUT=${OUT:-$RUNS/brodu2013-periodic-from13}
mkdir -p "$OUT"
src=$OUT/source-13deg-t195.7.npz
[ -f "$src" ] || git show 9e88f82:results/brodu2013-periodic/theta_deg=13/state.npz > "$src"
for th in ${ANGLES:-9 7}; do
    if [ -f "$OUT/theta_deg=$th/complete.json" ]; then continue; fi
    resume=(); [ -d "$OUT/theta_deg=$th/checkpoints" ] && resume=(--resume)
    nice -n 5 .venv/bin/chute run inputs/brodu2013/reference.toml --set channel.side_walls=false \
        --set channel.W=10 --set channel.L=10 --set channel.theta_deg=$th \
        --set run.duration=${DURATION:-200} --start-from "$src" "${resume[@]}" \
        --out "$OUT/theta_deg=$th" --quiet || exit
done
