#!/bin/bash
# Does a steady state still drift? At 19 deg (spc10-cal) three starts passed the drift test
# (5 % at 3 sigma over run.steady_span) with three energies: from 18 KE 18.81, still rising
# (+4.5 % over its average, 6.8 sigma of its growth rate); from the drop 25.55 (-0.8 %,
# 0.3 sigma); from 20 37.96, falling (-4.7 %, 3.5 sigma). Are the first and last on their
# way to the drop's state? The paper finds its final states robust to starts below the
# final energy. Each committed final state of SRCS (results/SWEEP/theta_deg=X) goes on at
# its angle and level for DURATION (1000) as windows of 100, every one kept
# (--steady-since 0), into $RUNS/SWEEP-creep/theta_deg=X; each window's KE shows whether
# it moves on. LEVEL=paper runs at the paper's settings instead of spc10-cal (e.g.
# SRCS=results/brodu2013/theta_deg=16: does (a) 16 move on to where (b) 16 sits?).
# WAIT=POINT_DIR first waits for that point's complete.json.
cd "$(dirname "$0")/../../.."
source inputs/brodu2013/campaign/lib.sh  # wait_for, run_child
RUNS=${RUNS:-/root/chute-runs}
source inputs/brodu2013/campaign/cal.sh  # CAL: the spc10-cal overrides
NUM=("${CAL[@]}"); level=spc10-cal
if [ "${LEVEL:-spc10-cal}" = paper ]; then NUM=(); level="the paper's settings"; fi
SRCS=${SRCS:-results/brodu2013-spc10cal/theta_deg=19 results/brodu2013-spc10cal-down/theta_deg=19}
wait_for "${WAIT:-}"
for src in $SRCS; do
    point=$(basename "$src"); theta=${point#theta_deg=}
    out=$RUNS/$(basename "$(dirname "$src")")-creep/$point
    mkdir -p "$(dirname "$out")"
    [ -f "$out/complete.json" ] && { echo "creep.sh: $out complete"; continue; }
    echo "$(date -Is) $level $theta deg: continued from $src for ${DURATION:-1000}"
    run_child nice -n 5 .venv/bin/chute run inputs/brodu2013/reference.toml --set channel.theta_deg=$theta "${NUM[@]}" \
        --set run.until=time --set run.duration=${DURATION:-1000} --set sampling.window=100 --steady-since 0 \
        --start-from "$src/state.npz" --out "$out" --resume --quiet
done
