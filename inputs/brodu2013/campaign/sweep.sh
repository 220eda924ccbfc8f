#!/bin/bash
# (a) The main sweep (issue 10): the paper's settings, one rank per point, 2 at a time.
# ONLY="13 14" runs just those angles, one after another on one core (e.g. the low
# angles, which arrest within ~200 sqrt(D/g) and are cheap at the paper's settings);
# WAIT=DIR waits for DIR/complete.json first (a point running on the core this one takes).
cd "$(dirname "$0")/../../.."
source inputs/brodu2013/campaign/lib.sh  # wait_for, run_child
RUNS=${RUNS:-/root/chute-runs}
SWEEP=(inputs/brodu2013/reference.toml --set channel.theta_deg=16,21,13,14,18,23,20,15,17,19,22
       --out "$RUNS/brodu2013" --quiet)
wait_for "${WAIT:-}"
if [ -z "${ONLY:-}" ]; then exec nice -n 5 .venv/bin/chute sweep "${SWEEP[@]}" --jobs 2; fi
for theta in $ONLY; do
    echo "$(date -Is) theta_deg=$theta: (a) the paper's settings from the drop"
    run_child nice -n 5 .venv/bin/chute sweep "${SWEEP[@]}" --only theta_deg=$theta --jobs 1
done
