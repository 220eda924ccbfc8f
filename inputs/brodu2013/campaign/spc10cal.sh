#!/bin/bash
# (b) stage 1 (issue 10): the calibrated 10-steps-per-contact level from the drop
# (inputs/fidelity/spc10-cal.toml's dashpots, from `chute contact --calibrate`), 16 and 21
# deg two at a time. ONLY="17" runs just those angles (from the drop), one at a time;
# WAIT=POINT_DIR first waits for that point's complete.json (the run on the core it takes);
# OUT=DIR writes elsewhere (e.g. OUT=$RUNS/brodu2013-spc10cal-drop ONLY=19: 19 from the drop
# beside the 19 reached by continuation).
cd "$(dirname "$0")/../../.."
source inputs/brodu2013/campaign/lib.sh  # wait_for, run_child
RUNS=${RUNS:-/root/chute-runs}
source inputs/brodu2013/campaign/cal.sh  # CAL: the spc10-cal overrides
SWEEP=(inputs/brodu2013/reference.toml "${CAL[@]}"
    --out "${OUT:-$RUNS/brodu2013-spc10cal}" --quiet)
wait_for "${WAIT:-}"
[ -n "${ONLY:-}" ] || exec nice -n 5 .venv/bin/chute sweep "${SWEEP[@]}" --set channel.theta_deg=16,21 --jobs 2
for theta in $ONLY; do
    echo "$(date -Is) theta_deg=$theta: spc10-cal from the drop"
    run_child nice -n 5 .venv/bin/chute sweep "${SWEEP[@]}" --set channel.theta_deg=$theta --jobs 1
done
