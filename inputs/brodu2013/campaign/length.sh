#!/bin/bash
# Optional (issue 10, protocol item 3): L = 10 D against L = 20 D at each angle of THETA
# ("21 19"), from a state cut in half. The committed spc10-cal steady state
# results/brodu2013-spc10cal/theta_deg=THETA/state.npz is cut to L = 10 (`chute state --length 10`: the holdup's
# 5,143 grains, those overlapping across the new period moved above the surface), then
# runs at spc10-cal by the campaign's protocol (until the drift test passes, then 500
# averaged) into $RUNS/brodu2013-spc10cal-L10/theta_deg=THETA. The L = 20 reference is
# the same state continued at L = 20: at 21 results/brodu2013-spc10cal-avg/theta_deg=21
# (the second average), at 19 (the slow state, from 18) results/brodu2013-spc10cal-creep/
# theta_deg=19 (1000 more); compare with `chute compare REF CAND` once complete. Resumes
# where it stopped. WAIT=POINT_DIR first waits for that point's complete.json.
cd "$(dirname "$0")/../../.."
RUNS=${RUNS:-/root/chute-runs}
source inputs/brodu2013/campaign/cal.sh  # CAL: the spc10-cal overrides
if [ -n "${WAIT:-}" ]; then while [ ! -f "$WAIT/complete.json" ]; do sleep 60; done; fi
for theta in ${THETA:-21 19}; do
    out=$RUNS/brodu2013-spc10cal-L10/theta_deg=$theta
    [ -f "$out/complete.json" ] && { echo "length.sh: $out complete"; continue; }
    mkdir -p "$out"
    cut=$RUNS/brodu2013-spc10cal-L10/cut-theta_deg=$theta.npz
    [ -f "$cut" ] || .venv/bin/chute state "results/brodu2013-spc10cal/theta_deg=$theta/state.npz" \
        --length 10 --out "$cut" || exit
    echo "$(date -Is) spc10-cal $theta deg at L = 10 from $cut"
    nice -n 5 .venv/bin/chute run inputs/brodu2013/reference.toml --set channel.theta_deg=$theta \
        --set channel.L=10 "${CAL[@]}" --start-from "$cut" --out "$out" --resume --quiet &
    child=$!
    trap 'kill -TERM $child 2>/dev/null; wait $child; exit 5' TERM INT
    wait $child || exit
done
