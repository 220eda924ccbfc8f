#!/bin/bash
# Does a steady state still drift? The spc10-cal 19 deg state reached upwards from 18
# passed the drift test (KE 18.81 averaged over 1604-2104) but its KE was still rising:
# 17.7, 18.4, 18.8, 19.1 over t = 1600-2300 in steps of 200. The same angle from the drop
# settled higher, at 25.6 (its KE 23.4 at t = 1000, 25.2 at 2700). The paper finds its final
# states robust to starts below the final energy: both starts are below. This continues the
# committed final state (results/brodu2013-spc10cal/theta_deg=19/state.npz) at the same
# angle and level for DURATION (1000) as windows of 100, every one kept (--steady-since 0),
# so each window's KE shows whether it moves on towards the drop's state.
# SRC, THETA, DURATION, OUT choose another point; WAIT=POINT_DIR waits for its complete.json.
cd "$(dirname "$0")/../../.."
RUNS=${RUNS:-/root/chute-runs}
source inputs/brodu2013/campaign/cal.sh  # CAL: the spc10-cal overrides
THETA=${THETA:-19}
SRC=${SRC:-results/brodu2013-spc10cal/theta_deg=$THETA}
OUT=${OUT:-$RUNS/brodu2013-spc10cal-creep/theta_deg=$THETA}
if [ -n "${WAIT:-}" ]; then while [ ! -f "$WAIT/complete.json" ]; do sleep 60; done; fi
mkdir -p "$(dirname "$OUT")"
[ -f "$OUT/complete.json" ] && { echo "creep.sh: $OUT complete"; exit 0; }
echo "$(date -Is) spc10-cal $THETA deg: continued from $SRC for ${DURATION:-1000}"
nice -n 5 .venv/bin/chute run inputs/brodu2013/reference.toml --set channel.theta_deg=$THETA "${CAL[@]}" \
    --set run.until=time --set run.duration=${DURATION:-1000} --set sampling.window=100 --steady-since 0 \
    --start-from "$SRC/state.npz" --out "$OUT" --resume --quiet &
child=$!
trap 'kill -TERM $child 2>/dev/null; wait $child; exit 5' TERM INT
wait $child
