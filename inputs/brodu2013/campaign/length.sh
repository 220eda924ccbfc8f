#!/bin/bash
# Optional (issue 10, protocol item 3): L = 10 D against L = 20 D at each angle of THETA
# ("21 19"), from a state cut in half. The committed spc10-cal steady state
# results/brodu2013-spc10cal/theta_deg=THETA/state.npz is cut to L = 10 (`chute state --length 10`: the holdup's
# 5,143 grains, those overlapping across the new period moved above the surface), then
# runs at spc10-cal by the campaign's protocol (until the drift test passes, then 500
# averaged) into $RUNS/brodu2013-spc10cal-L10/theta_deg=THETA. FROM=drop starts each
# angle from its own L = 10 drop instead (no cut, so no grain is moved: the slow states
# are fragile to that, perturb.sh), into $RUNS/brodu2013-spc10cal-L10-drop/theta_deg=THETA,
# against the L = 20 drop results/brodu2013-spc10cal/theta_deg=THETA. The L = 20 reference is
# the same state continued at L = 20: at 21 results/brodu2013-spc10cal-avg/theta_deg=21
# (the second average), at 19 (the slow state, from 18) results/brodu2013-spc10cal-creep/
# theta_deg=19 (1000 more); compare with `chute compare REF CAND` once complete. Resumes
# where it stopped. WAIT=POINT_DIR first waits for that point's complete.json.
cd "$(dirname "$0")/../../.."
source inputs/brodu2013/campaign/lib.sh  # wait_for, run_child
RUNS=${RUNS:-/root/chute-runs}
source inputs/brodu2013/campaign/cal.sh  # CAL: the spc10-cal overrides
wait_for "${WAIT:-}"
for theta in ${THETA:-21 19}; do
    if [ "${FROM:-cut}" = drop ]; then
        out=$RUNS/brodu2013-spc10cal-L10-drop/theta_deg=$theta; start=()
    else
        out=$RUNS/brodu2013-spc10cal-L10/theta_deg=$theta
        cut=$RUNS/brodu2013-spc10cal-L10/cut-theta_deg=$theta.npz; start=(--start-from "$cut")
    fi
    [ -f "$out/complete.json" ] && { echo "length.sh: $out complete"; continue; }
    mkdir -p "$out"
    [ "${FROM:-cut}" = drop ] || [ -f "$cut" ] || .venv/bin/chute state \
        "results/brodu2013-spc10cal/theta_deg=$theta/state.npz" --length 10 --out "$cut" || exit
    echo "$(date -Is) spc10-cal $theta deg at L = 10 from ${cut:-the drop}"
    run_child nice -n 5 .venv/bin/chute run inputs/brodu2013/reference.toml --set channel.theta_deg=$theta \
        --set channel.L=10 "${CAL[@]}" "${start[@]}" --out "$out" --resume --quiet
done
